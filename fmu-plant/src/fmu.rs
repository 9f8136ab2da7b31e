//! The FMI 2.0 co-simulation binding of the plant: unit conversion at the boundary (%, Hz,
//! degC, g/s, bar), the variable table generated from modelDescription/RefrigerationPlant.xml,
//! and the mapping of model failures to fmi2Discard (left its region of validity) or fmi2Error.
//! Physics modules never see FMI types.

use serde::{Deserialize, Serialize};

use fmi2::export::{InstanceContext, Level, Log, Model, StepOutcome};

use crate::compressor::CompressorError;
use crate::cycle::{CycleError, Mode, NX, Outputs};
use crate::fluid;
use crate::params::{Inputs, Params, T_ZERO_CELSIUS, TOL_RANGE, UNCERTAINTY_FACTORS};
use crate::plant::Plant;

/// Value references and GUID, generated at build time.
#[allow(dead_code)]
pub mod vr {
    include!(concat!(env!("OUT_DIR"), "/plant_vr.rs"));
}

const G_PER_KG: f64 = 1.0e3;
const PA_PER_BAR: f64 = 1.0e5;
// Conversions divide by an exact power of ten, so a declared start (25 cm³, 0.2468… mm²) maps
// to the very f64 of the Rust default (25.0 * 1e-6 is one ulp off 25.0e-6).
const CM3_PER_M3: f64 = 1.0e6;
const MM2_PER_M2: f64 = 1.0e6;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RefrigerationPlant {
    plant: Plant,
    /// The steady state matches the current inputs and parameters.
    initialized: bool,
    /// Tolerance from fmi2SetupExperiment, used unless `tol` was set.
    setup_tolerance: Option<f64>,
    tol_set: bool,
    /// Initialisation has ended: input changes no longer move the initial state.
    started: bool,
    /// The compressor takes a two-phase suction and this episode has been logged (once per
    /// episode: cleared when the suction is dry again).
    wet_suction_warned: bool,
    /// The outputs last evaluated and what they came from: a master reads the outputs one by
    /// one, and each read would otherwise evaluate the cycle again. Not part of the FMU state.
    #[serde(skip)]
    cache: Option<OutputCache>,
}

#[derive(Debug, Clone)]
struct OutputCache {
    x: [f64; NX],
    inputs: Inputs,
    params: Params,
    mode: Mode,
    outputs: Outputs,
}

impl RefrigerationPlant {
    fn ensure_initialized(&mut self) -> Result<(), String> {
        if !self.initialized {
            if let (Some(t), false) = (self.setup_tolerance, self.tol_set) {
                self.plant.params.numerics.tol = t;
            }
            self.plant.initialize()?;
            self.initialized = true;
        }
        Ok(())
    }

    fn outputs(&mut self) -> Result<Outputs, String> {
        self.ensure_initialized()?;
        let p = &self.plant;
        if let Some(c) = &self.cache
            && c.x == p.x
            && c.inputs == p.inputs
            && c.params == p.params
            && c.mode == p.mode
        {
            return Ok(c.outputs);
        }
        let outputs = p
            .outputs()
            .map_err(|e| format!("outputs at t = {} s: {e}", p.time))?;
        self.cache = Some(OutputCache {
            x: p.x,
            inputs: p.inputs,
            params: p.params,
            mode: p.mode,
            outputs,
        });
        Ok(outputs)
    }
}

fn positive(name: &str, v: f64) -> Result<f64, String> {
    if v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{name} must be positive, got {v}"))
    }
}

/// A table's range (K) in degC, rounded to 1e-9 K so that the declared bounds read as set
/// (-50, not -49.99999999999997).
fn celsius_range(t: (f64, f64)) -> (f64, f64) {
    let c = |k: f64| ((k - T_ZERO_CELSIUS) * 1e9).round() / 1e9;
    (c(t.0), c(t.1))
}

fn in_range(name: &str, v: f64, range: (f64, f64), unit: &str) -> Result<f64, String> {
    if v >= range.0 && v <= range.1 {
        Ok(v)
    } else {
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        Err(format!(
            "{name} = {v}{unit} outside the range the model covers [{}, {}]{unit}",
            range.0, range.1
        ))
    }
}

/// The uncertainty factors' value references, in the order of their names in
/// [`UNCERTAINTY_FACTORS`] (a test holds the order to the modelDescription).
const FACTOR_VRS: [u32; UNCERTAINTY_FACTORS.len()] = [
    vr::FACTOR_EVAP_HEAT_TRANSFER,
    vr::FACTOR_COND_HEAT_TRANSFER,
    vr::FACTOR_VALVE_CV,
    vr::FACTOR_ETA_V,
    vr::FACTOR_ETA_IS,
];

/// The name of the uncertainty factor at value reference `r`, if it is one.
fn factor_name(r: u32) -> Option<&'static str> {
    FACTOR_VRS
        .iter()
        .position(|&f| f == r)
        .map(|i| UNCERTAINTY_FACTORS[i])
}

/// A failure that means "the plant left the region its equations describe" ends the step with
/// Discard; anything else (reverse flow, a singular system) is an Error.
fn is_out_of_validity(c: &Option<CycleError>) -> bool {
    matches!(
        c,
        Some(CycleError::ZoneVanishing { .. })
            | Some(CycleError::CondenserOutletFlashing { .. })
            | Some(CycleError::Fluid(_))
            | Some(CycleError::EvaporatorInlet(_))
            | Some(CycleError::FloodedOutlet(_))
            | Some(CycleError::Compressor(CompressorError::WetDischarge(_)))
            | Some(CycleError::Compressor(CompressorError::Fluid(_)))
            | None
    )
}

impl Model for RefrigerationPlant {
    const MODEL_DESCRIPTION: &'static str =
        include_str!("../../modelDescription/RefrigerationPlant.xml");
    // Bump when the serde fields of the struct (or of anything it holds) change. 2: revision 2
    // (the glycol in transit, the wet-suction warning flag, the exchangers' secondary volume).
    // 3: the uncertainty factors.
    const STATE_LAYOUT_VERSION: u32 = 3;

    fn unload() {
        // SAFETY: the runtime calls it at the library's unload with no instance alive, so no
        // property function runs any more.
        unsafe { fluid::release() }
    }

    fn instantiate(_ctx: &InstanceContext) -> Result<Self, String> {
        fluid::preload();
        Ok(Self {
            plant: Plant::new(Params::nominal(), Inputs::nominal()),
            initialized: false,
            setup_tolerance: None,
            tol_set: false,
            started: false,
            wet_suction_warned: false,
            cache: None,
        })
    }

    fn setup_experiment(
        &mut self,
        start: f64,
        _stop: Option<f64>,
        tolerance: Option<f64>,
        log: &mut dyn Log,
    ) -> Result<(), String> {
        self.plant.time = start;
        // The experiment's tolerance is a hint (the tool's default may be 1e-1 or 1e-14): one
        // the solver does not cover is moved onto its range, not a reason to refuse the run.
        if let Some(t) = tolerance {
            let used = t.clamp(TOL_RANGE.0, TOL_RANGE.1);
            if used != t {
                log.log(
                    Level::Warning,
                    "logStatusWarning",
                    &format!(
                        "tolerance {t} is outside the solver's range [{}, {}]; using {used}",
                        TOL_RANGE.0, TOL_RANGE.1
                    ),
                );
            }
            self.setup_tolerance = Some(used);
        }
        Ok(())
    }

    fn exit_initialization_mode(&mut self, log: &mut dyn Log) -> Result<(), String> {
        // Tools that write every parameter (at its start value) would lose the experiment's
        // tolerance without a word.
        if let (Some(t), true) = (self.setup_tolerance, self.tol_set)
            && t != self.plant.params.numerics.tol
        {
            log.log(
                Level::Warning,
                "logStatusWarning",
                &format!(
                    "the experiment's tolerance {t:e} is not used: the parameter tol was set \
                     ({:e}), and it decides",
                    self.plant.params.numerics.tol
                ),
            );
        }
        self.ensure_initialized()?;
        self.started = true;
        let o = self.plant.outputs().map_err(|e| e.to_string())?;
        log.log(
            Level::Info,
            "logEvents",
            &format!(
                "steady state: Tsec_evap_out {:.3} degC, TSH {:.3} K, Pe {:.4} bar, Pc {:.4} bar",
                o.tsec_evap_out - T_ZERO_CELSIUS,
                o.tsh,
                o.pe / PA_PER_BAR,
                o.pc / PA_PER_BAR
            ),
        );
        Ok(())
    }

    fn get_real(&mut self, r: u32) -> Result<f64, String> {
        if let Some(name) = factor_name(r) {
            return self
                .plant
                .params
                .uncertainty_factor_mut(name)
                .map(|v| *v)
                .ok_or_else(|| format!("{name}: not an uncertainty factor of the model"));
        }
        let u = &self.plant.inputs;
        let p = &self.plant.params;
        let v = match r {
            vr::AV => u.av,
            vr::N => u.n,
            vr::TC_SEC_IN => u.tc_sec_in - T_ZERO_CELSIUS,
            vr::MC_SEC => u.mc_sec * G_PER_KG,
            vr::PC_SEC_IN => u.pc_sec_in / PA_PER_BAR,
            vr::TE_SEC_IN => u.te_sec_in - T_ZERO_CELSIUS,
            vr::ME_SEC => u.me_sec * G_PER_KG,
            vr::PE_SEC_IN => u.pe_sec_in / PA_PER_BAR,
            vr::TSURR => u.t_surr - T_ZERO_CELSIUS,
            vr::UA_EVAP_SEC => p.evap.ua_sec,
            vr::UA_COND_SEC => p.cond.ua_sec,
            vr::ALPHA_EVAP_TP => p.evap.alpha_tp,
            vr::ALPHA_EVAP_SH => p.evap.alpha_sh,
            vr::ALPHA_COND_SH => p.cond.alpha_sh,
            vr::ALPHA_COND_TP => p.cond.alpha_tp,
            vr::ALPHA_COND_SC => p.cond.alpha_sc,
            vr::DISPLACEMENT => p.comp.displacement * CM3_PER_M3,
            vr::VALVE_CV => p.valve.cv * MM2_PER_M2,
            vr::REFRIGERANT_CHARGE => p.charge,
            vr::UA_SHELL => p.comp.ua_shell,
            vr::WALL_CAPACITY_EVAP => p.evap.wall_capacity,
            vr::WALL_CAPACITY_COND => p.cond.wall_capacity,
            vr::TOL => p.numerics.tol,
            _ => {
                let o = self.outputs()?;
                match r {
                    vr::TSEC_EVAP_OUT => o.tsec_evap_out - T_ZERO_CELSIUS,
                    vr::TSH => o.tsh,
                    vr::PE => o.pe / PA_PER_BAR,
                    vr::PC => o.pc / PA_PER_BAR,
                    vr::M_REF => o.m_ref * G_PER_KG,
                    vr::Q_EVAP => o.q_evap,
                    vr::Q_COND => o.q_cond,
                    vr::W_COMP => o.w_comp,
                    vr::Q_LOSS => o.q_loss,
                    vr::COP => o.cop,
                    vr::TC_SEC_OUT => o.tc_sec_out - T_ZERO_CELSIUS,
                    vr::CHARGE => o.charge,
                    vr::L_EVAP_TP => o.evap_lengths[0],
                    vr::L_EVAP_SH => o.evap_lengths[1],
                    vr::L_COND_SH => o.cond_lengths[0],
                    vr::L_COND_TP => o.cond_lengths[1],
                    vr::L_COND_SC => o.cond_lengths[2],
                    vr::M_VALVE => o.m_valve * G_PER_KG,
                    vr::T_DIS => o.t_dis - T_ZERO_CELSIUS,
                    _ => return Err(format!("no Real variable with value reference {r}")),
                }
            }
        };
        Ok(v)
    }

    fn set_real(&mut self, r: u32, v: f64) -> Result<(), String> {
        let (glycol, air) = fluid::secondary::ranges();
        let c = celsius_range;
        let u = &mut self.plant.inputs;
        let p = &mut self.plant.params;
        match r {
            // Av and N are saturated inside the plant, any finite value is accepted.
            vr::AV => u.av = v,
            vr::N => u.n = v,
            vr::TC_SEC_IN => {
                u.tc_sec_in = in_range("Tc_sec_in", v, c(air), "degC")? + T_ZERO_CELSIUS
            }
            vr::MC_SEC => u.mc_sec = positive("mc_sec", v)? / G_PER_KG,
            vr::PC_SEC_IN => u.pc_sec_in = positive("Pc_sec_in", v)? * PA_PER_BAR,
            vr::TE_SEC_IN => {
                u.te_sec_in = in_range("Te_sec_in", v, c(glycol), "degC")? + T_ZERO_CELSIUS
            }
            vr::ME_SEC => u.me_sec = positive("me_sec", v)? / G_PER_KG,
            vr::PE_SEC_IN => u.pe_sec_in = positive("Pe_sec_in", v)? * PA_PER_BAR,
            vr::TSURR => u.t_surr = in_range("Tsurr", v, (-50.0, 80.0), "degC")? + T_ZERO_CELSIUS,
            vr::UA_EVAP_SEC => p.evap.ua_sec = positive("ua_evap_sec", v)?,
            vr::UA_COND_SEC => p.cond.ua_sec = positive("ua_cond_sec", v)?,
            vr::ALPHA_EVAP_TP => p.evap.alpha_tp = positive("alpha_evap_tp", v)?,
            vr::ALPHA_EVAP_SH => p.evap.alpha_sh = positive("alpha_evap_sh", v)?,
            vr::ALPHA_COND_SH => p.cond.alpha_sh = positive("alpha_cond_sh", v)?,
            vr::ALPHA_COND_TP => p.cond.alpha_tp = positive("alpha_cond_tp", v)?,
            vr::ALPHA_COND_SC => p.cond.alpha_sc = positive("alpha_cond_sc", v)?,
            vr::DISPLACEMENT => p.comp.displacement = positive("displacement", v)? / CM3_PER_M3,
            vr::VALVE_CV => p.valve.cv = positive("valve_cv", v)? / MM2_PER_M2,
            vr::REFRIGERANT_CHARGE => p.charge = positive("refrigerant_charge", v)?,
            vr::UA_SHELL => p.comp.ua_shell = positive("ua_shell", v)?,
            vr::WALL_CAPACITY_EVAP => p.evap.wall_capacity = positive("wall_capacity_evap", v)?,
            vr::WALL_CAPACITY_COND => p.cond.wall_capacity = positive("wall_capacity_cond", v)?,
            vr::TOL => {
                p.numerics.tol = in_range("tol", v, TOL_RANGE, "")?;
                self.tol_set = true;
            }
            r => match factor_name(r) {
                Some(name) => p.set_uncertainty_factor(name, v)?,
                None => return Err(format!("Real variable {r} cannot be set")),
            },
        }
        // Until initialisation ends, any change moves the initial steady state; afterwards only
        // inputs can change (the runtime refuses the fixed parameters) and act from then on.
        if !self.started {
            self.initialized = false;
        }
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, log: &mut dyn Log) -> StepOutcome {
        if let Err(e) = self.ensure_initialized() {
            return StepOutcome::Error(e);
        }
        self.plant.time = t;
        match self.plant.step(h) {
            Ok(()) => {
                let wet = self.plant.suction_is_wet();
                if wet && !self.wet_suction_warned {
                    log.log(
                        Level::Warning,
                        "logStatusWarning",
                        &format!(
                            "liquid at the compressor suction from t = {:.1} s (flooded \
                             evaporator; TSH is 0 until it dries out)",
                            t + h
                        ),
                    );
                }
                self.wet_suction_warned = wet;
                StepOutcome::Ok
            }
            Err(f) => {
                let reason = f.to_string();
                if is_out_of_validity(&f.cause) {
                    StepOutcome::Discard {
                        reason,
                        last_successful_time: f.time,
                    }
                } else {
                    StepOutcome::Error(reason)
                }
            }
        }
    }
}

fmi2::export_fmu!(RefrigerationPlant);

#[cfg(test)]
mod tests {
    use super::*;
    use fmi2::model_description::{Causality, ModelDescription, VariableType};

    #[derive(Default)]
    struct Messages(Vec<(Level, String)>);
    impl Log for Messages {
        fn log(&mut self, level: Level, _category: &str, message: &str) {
            self.0.push((level, message.to_string()));
        }
    }

    fn md() -> ModelDescription {
        ModelDescription::parse(RefrigerationPlant::MODEL_DESCRIPTION).unwrap()
    }

    #[test]
    fn each_uncertainty_factor_name_is_its_value_reference_in_the_model_description() {
        let md = md();
        for (name, r) in UNCERTAINTY_FACTORS.iter().zip(FACTOR_VRS) {
            let v = md.variable(name).unwrap_or_else(|| panic!("{name}"));
            assert_eq!(v.value_reference, r, "{name}");
        }
        // and each round-trips through the FMU's own get and set
        let mut m = RefrigerationPlant::instantiate(&ctx()).unwrap();
        for (i, r) in FACTOR_VRS.into_iter().enumerate() {
            let k = 0.5 + 0.1 * i as f64;
            m.set_real(r, k).unwrap();
            assert_eq!(m.get_real(r).unwrap(), k);
        }
        assert!(m.set_real(FACTOR_VRS[0], 0.1).is_err());
        assert!(m.set_real(FACTOR_VRS[0], f64::NAN).is_err());
    }

    fn ctx() -> InstanceContext {
        InstanceContext {
            instance_name: "test".into(),
            resource_dir: None,
        }
    }

    fn initialised() -> RefrigerationPlant {
        let mut m = RefrigerationPlant::instantiate(&ctx()).unwrap();
        m.setup_experiment(0.0, Some(1200.0), None, &mut Messages::default())
            .unwrap();
        m.exit_initialization_mode(&mut Messages::default())
            .unwrap();
        m
    }

    #[test]
    fn xml_start_values_are_the_model_values() {
        let mut m = RefrigerationPlant::instantiate(&ctx()).unwrap();
        let mut n = 0;
        for v in md().variables() {
            if let VariableType::Real(r) = &v.kind
                && let Some(start) = r.start
            {
                let got = m.get_real(v.value_reference).unwrap();
                assert!(
                    (got - start).abs() <= 1e-12 * start.abs().max(1.0),
                    "{}: model {got}, XML {start}",
                    v.name
                );
                n += 1;
            }
        }
        assert_eq!(n, 9 + 14 + 5);
    }

    #[test]
    fn setting_every_declared_parameter_start_changes_no_bit() {
        // Importers (Dymola, Simulink, fmpy's container) set every parameter's start first.
        let fresh = RefrigerationPlant::instantiate(&ctx()).unwrap();
        let mut m = RefrigerationPlant::instantiate(&ctx()).unwrap();
        let mut n = 0;
        for v in md().variables() {
            if let VariableType::Real(r) = &v.kind
                && let Some(start) = r.start
                && v.causality() == Causality::Parameter
            {
                m.set_real(v.value_reference, start).unwrap();
                n += 1;
            }
        }
        assert!(n >= 14);
        // f64 equality: one ulp off (25.0 * 1e-6 against 25.0e-6) fails.
        assert_eq!(m.plant.params, fresh.plant.params);
    }

    #[test]
    fn cached_outputs_follow_inputs_and_state() {
        let mut m = initialised();
        let before = m.get_real(vr::M_VALVE).unwrap();
        assert_eq!(m.get_real(vr::M_VALVE).unwrap(), before);
        // An input acts on the valve flow at once, a step on the state.
        m.set_real(vr::AV, 60.0).unwrap();
        let opened = m.get_real(vr::M_VALVE).unwrap();
        assert!(opened > before * 1.1, "{before} -> {opened}");
        assert_eq!(opened, m.plant.outputs().unwrap().m_valve * 1e3);
        let tsh = m.get_real(vr::TSH).unwrap();
        assert_eq!(
            m.do_step(0.0, 1.0, &mut Messages::default()),
            StepOutcome::Ok
        );
        let later = m.get_real(vr::TSH).unwrap();
        assert_ne!(later, tsh);
        assert_eq!(later, m.plant.outputs().unwrap().tsh);
    }

    /// A step of the smallest double (an importer's sliver) completes and moves nothing
    /// measurably; it had ended with Error (\"step size fell below 1e-7 s\").
    #[test]
    fn a_step_of_the_smallest_double_completes() {
        let mut m = initialised();
        let tsh = m.get_real(vr::TSH).unwrap();
        assert_eq!(
            m.do_step(0.0, 5e-324, &mut Messages::default()),
            StepOutcome::Ok
        );
        assert!((m.get_real(vr::TSH).unwrap() - tsh).abs() < 1e-12);
    }

    #[test]
    fn outputs_in_fmi_units() {
        let mut m = initialised();
        let o = m.plant.outputs().unwrap();
        let tsec = m.get_real(vr::TSEC_EVAP_OUT).unwrap();
        assert!((tsec - (-22.18)).abs() < 1e-4, "{tsec}");
        assert!((m.get_real(vr::TSH).unwrap() - 14.65).abs() < 1e-4);
        assert!((m.get_real(vr::PE).unwrap() - o.pe / 1e5).abs() < 1e-12);
        assert!((m.get_real(vr::M_REF).unwrap() - o.m_ref * 1e3).abs() < 1e-12);
        assert!((m.get_real(vr::TC_SEC_OUT).unwrap() - (o.tc_sec_out - 273.15)).abs() < 1e-12);
        let lengths: f64 = [vr::L_EVAP_TP, vr::L_EVAP_SH]
            .iter()
            .map(|&r| m.get_real(r).unwrap())
            .sum();
        assert!((lengths - m.plant.params.evap.length).abs() < 1e-12);
        let cop = m.get_real(vr::Q_EVAP).unwrap() / m.get_real(vr::W_COMP).unwrap();
        assert!((m.get_real(vr::COP).unwrap() - cop).abs() < 1e-12);
    }

    #[test]
    fn declared_output_dependencies_are_truthful() {
        let md = md();
        let inputs: Vec<(u32, u32)> = md
            .variables()
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality() == Causality::Input)
            .map(|(i, v)| (i as u32 + 1, v.value_reference))
            .collect();
        let mut base = initialised();
        assert_eq!(
            base.do_step(0.0, 1.0, &mut Messages::default()),
            StepOutcome::Ok
        );
        for u in &md.model_structure.outputs.as_ref().unwrap().unknowns {
            let out = md.variable_at(u.index).unwrap().value_reference;
            let deps = u.dependency_indices().unwrap().unwrap();
            let y0 = base.clone().get_real(out).unwrap();
            for &(idx, ivr) in &inputs {
                let mut m = base.clone();
                let v = m.get_real(ivr).unwrap();
                m.set_real(ivr, v * 1.01 + 0.1).unwrap();
                let y = m.get_real(out).unwrap();
                let changed = y != y0;
                // Pressures of the secondary fluxes are declared without effect.
                assert_eq!(
                    changed,
                    deps.contains(&idx),
                    "output vr {out} vs input index {idx}: changed {changed}, declared {deps:?}"
                );
            }
        }
    }

    #[test]
    fn declared_input_ranges_are_the_ones_enforced() {
        // Tools offer what the modelDescription declares: each bound is accepted, a step past
        // it refused, and the temperature inputs the model refuses outside a range declare it.
        let md = md();
        let mut m = initialised();
        let mut n = 0;
        for v in md
            .variables()
            .iter()
            .filter(|v| v.causality() == Causality::Input)
        {
            let VariableType::Real(real) = &v.kind else {
                continue;
            };
            let r = v.value_reference;
            if let (Some(lo), Some(hi)) = (real.min, real.max) {
                for ok in [lo, hi] {
                    m.set_real(r, ok)
                        .unwrap_or_else(|e| panic!("{}: {e}", v.name));
                    assert_eq!(m.get_real(r).unwrap(), ok, "{}", v.name);
                }
                for bad in [lo - 1e-6, hi + 1e-6] {
                    let e = m.set_real(r, bad).unwrap_err();
                    assert!(e.contains(&format!("[{lo}, {hi}] degC")), "{e}");
                }
                n += 1;
            } else {
                assert!(!v.name.starts_with('T'), "{} declares no range", v.name);
            }
        }
        assert_eq!(n, 3, "Tc_sec_in, Te_sec_in, Tsurr");
    }

    #[test]
    fn an_experiment_tolerance_outside_the_solvers_range_is_used_at_its_bound_with_a_warning() {
        for (t, used, warned) in [
            (0.05, 1e-2, true),
            (1e-15, 1e-12, true),
            (1e-6, 1e-6, false),
        ] {
            let mut m = RefrigerationPlant::instantiate(&ctx()).unwrap();
            let mut log = Messages::default();
            m.setup_experiment(0.0, None, Some(t), &mut log).unwrap();
            m.exit_initialization_mode(&mut Messages::default())
                .unwrap();
            assert_eq!(m.plant.params.numerics.tol, used);
            assert_eq!(
                log.0.iter().any(|(l, msg)| *l == Level::Warning
                    && msg.contains(&format!("tolerance {t} is outside"))),
                warned,
                "{:?}",
                log.0
            );
        }
    }

    /// A set `tol` decides over the experiment's tolerance; when the two differ the warning
    /// says the experiment's is not used (tools writing every start value set `tol` always).
    #[test]
    fn an_experiment_tolerance_under_a_set_tol_is_named_in_a_warning() {
        for (given, warned) in [(1e-3, true), (1e-6, false)] {
            let mut m = RefrigerationPlant::instantiate(&ctx()).unwrap();
            m.setup_experiment(0.0, None, Some(given), &mut Messages::default())
                .unwrap();
            m.set_real(vr::TOL, 1e-6).unwrap();
            let mut log = Messages::default();
            m.exit_initialization_mode(&mut log).unwrap();
            assert_eq!(m.plant.params.numerics.tol, 1e-6);
            let named = log.0.iter().any(|(l, msg)| {
                *l == Level::Warning && msg.contains(&format!("tolerance {given:e} is not used"))
            });
            assert_eq!(named, warned, "{:?}", log.0);
        }
    }

    #[test]
    fn bad_inputs_are_refused_and_change_nothing() {
        let mut m = initialised();
        assert!(m.set_real(vr::ME_SEC, -5.0).is_err());
        assert!(m.set_real(vr::MC_SEC, 0.0).is_err());
        assert!(m.set_real(vr::TE_SEC_IN, -80.0).is_err());
        assert_eq!(m.get_real(vr::ME_SEC).unwrap(), 64.503);
        assert_eq!(m.get_real(vr::TE_SEC_IN).unwrap(), -20.0);
        // Av and N outside their ranges are saturated, not refused.
        m.set_real(vr::AV, 150.0).unwrap();
        assert_eq!(m.plant.inputs.av_sat(), 100.0);
    }

    #[test]
    fn parameters_set_before_initialisation_move_the_steady_state() {
        let mut m = RefrigerationPlant::instantiate(&ctx()).unwrap();
        let t_nominal = m.get_real(vr::TSEC_EVAP_OUT).unwrap();
        m.set_real(vr::UA_EVAP_SEC, 80.0).unwrap();
        m.exit_initialization_mode(&mut Messages::default())
            .unwrap();
        // More conductance, more cooling: a colder secondary outlet.
        let t = m.get_real(vr::TSEC_EVAP_OUT).unwrap();
        assert!(t < t_nominal - 0.01, "{t} vs {t_nominal}");
    }

    /// Closed-loop-like inputs: Av and N move at every communication point.
    fn drive(m: &mut RefrigerationPlant, k: usize) {
        let s = (k as f64 / 7.0).sin();
        m.set_real(vr::AV, 48.79 + 1.5 * s).unwrap();
        m.set_real(vr::N, 36.45 - 1.0 * s).unwrap();
    }

    fn state_bits(m: &RefrigerationPlant) -> (Vec<u64>, u64, u64, Option<Vec<u64>>) {
        let p = &m.plant;
        (
            p.x.iter().map(|v| v.to_bits()).collect(),
            p.solver.h.to_bits(),
            p.solver.h_first.to_bits(),
            p.solver
                .jac
                .map(|j| j.iter().map(|v| v.to_bits()).collect()),
        )
    }

    #[test]
    fn a_serialized_and_restored_state_continues_bit_identically() {
        // The integrator's memory (step sizes, the kept Jacobian) is part of the FMU state:
        // k steps, a copy through postcard (what fmi2SerializeFMUstate stores), then both go on.
        let mut a = initialised();
        let mut log = Messages::default();
        for k in 0..8 {
            drive(&mut a, k);
            assert_eq!(a.do_step(k as f64, 1.0, &mut log), StepOutcome::Ok);
        }
        let blob = postcard::to_allocvec(&a).unwrap();
        let mut b: RefrigerationPlant = postcard::from_bytes(&blob).unwrap();
        assert_eq!(state_bits(&a), state_bits(&b));
        assert!(a.plant.solver.jac.is_some());
        // Without the kept Jacobian the continuation differs: the memory matters.
        let mut c = a.clone();
        c.plant.solver.forget_jacobian();
        for k in 8..30 {
            for m in [&mut a, &mut b, &mut c] {
                drive(m, k);
                assert_eq!(m.do_step(k as f64, 1.0, &mut log), StepOutcome::Ok);
            }
        }
        assert_eq!(state_bits(&a), state_bits(&b));
        assert_eq!(
            a.get_real(vr::TSH).unwrap().to_bits(),
            b.get_real(vr::TSH).unwrap().to_bits()
        );
        assert_ne!(state_bits(&a).0, state_bits(&c).0);
    }

    /// Held inputs until the step fails: (reason, last successful time, the step's start).
    fn run_until_discard(av: f64, n: f64, tc: f64) -> (RefrigerationPlant, String, f64, f64) {
        let mut m = initialised();
        m.set_real(vr::AV, av).unwrap();
        m.set_real(vr::N, n).unwrap();
        m.set_real(vr::TC_SEC_IN, tc).unwrap();
        let mut t = 0.0;
        let mut log = Messages::default();
        while t < 600.0 {
            match m.do_step(t, 1.0, &mut log) {
                StepOutcome::Ok => t += 1.0,
                StepOutcome::Discard {
                    reason,
                    last_successful_time,
                } => return (m, reason, last_successful_time, t),
                StepOutcome::Error(e) | StepOutcome::Fatal(e) => {
                    panic!("Av {av} N {n}: expected Discard, got {e}")
                }
            }
        }
        panic!("Av {av} N {n}: no Discard within 600 s");
    }

    /// Held inputs for `seconds`: the messages logged; panics on any outcome but Ok.
    fn run_held(m: &mut RefrigerationPlant, av: f64, n: f64, seconds: usize) -> Messages {
        m.set_real(vr::AV, av).unwrap();
        m.set_real(vr::N, n).unwrap();
        let mut log = Messages::default();
        for k in 0..seconds {
            assert_eq!(
                m.do_step(k as f64, 1.0, &mut log),
                StepOutcome::Ok,
                "t = {k} s"
            );
            for v in [vr::TSH, vr::TSEC_EVAP_OUT, vr::PE, vr::PC, vr::M_REF] {
                assert!(m.get_real(v).unwrap().is_finite(), "vr {v} at t = {k} s");
            }
        }
        log
    }

    #[test]
    fn a_starved_evaporator_runs_and_a_state_beyond_the_tables_ends_with_discard() {
        // A nearly shut valve: Pe falls near 0.45 bar, the superheat rises; the plant runs.
        let mut m = initialised();
        run_held(&mut m, 10.0, 30.0, 600);
        assert!(m.get_real(vr::TSH).unwrap() > 30.0);
        assert!(m.get_real(vr::PE).unwrap() < 0.6);
        // With 60 °C air as well the condensing pressure leaves the property table: Discard.
        let (mut m, reason, last, t) = run_until_discard(10.0, 50.0, 60.0);
        assert!(reason.contains("outside the R404A table range"), "{reason}");
        assert!(reason.contains("t = "), "{reason}");
        assert!(last >= t && last < t + 1.0 && t > 1.0);
        assert!(m.get_real(vr::TSH).unwrap().is_finite());
    }

    #[test]
    fn a_wide_open_valve_floods_the_evaporator_and_warns_once_of_liquid_at_the_suction() {
        let mut m = initialised();
        let log = run_held(&mut m, 100.0, 30.0, 600);
        // The evaporator floods (a zone switch), the compressor takes a two-phase suction
        // (`compressor::Suction::wet`) and the run goes on; one warning for the episode.
        assert!(m.plant.switches >= 1);
        assert!(m.plant.suction_is_wet());
        assert_eq!(m.get_real(vr::TSH).unwrap(), 0.0);
        let warnings: Vec<_> = log.0.iter().filter(|(l, _)| *l == Level::Warning).collect();
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        assert!(warnings[0].1.contains("liquid at the compressor suction"));
        // Back to the nominal inputs the evaporator dries out; a new episode warns again.
        let log = run_held(&mut m, 48.79, 36.45, 300);
        assert!(!m.plant.suction_is_wet());
        assert!(m.get_real(vr::TSH).unwrap() > 5.0);
        assert!(log.0.iter().all(|(l, _)| *l != Level::Warning));
        let log = run_held(&mut m, 100.0, 30.0, 60);
        assert_eq!(
            log.0.iter().filter(|(l, _)| *l == Level::Warning).count(),
            1
        );
    }
}
