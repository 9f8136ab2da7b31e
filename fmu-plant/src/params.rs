//! Every parameter of the plant, in one place, with its value, unit and source (SI units).
//!
//! The original PID2018 plant parameters could not be obtained (`shared/spec/benchmark.md`).
//! Revision 2 re-bases the reconstruction on the published facts: the benchmark's Table 4
//! nominal point (Tsec_evap_out -22.15 °C, TSH 14.65 K at Av 48.79 %, N 36.45 Hz), an
//! air-cooled condenser (150 g/s of air at 30 °C), evaporation near 1 bar and condensing near
//! 36 °C. [`PARAMETER_TABLE`] lists every value with its unit and its source or reason; the
//! plant's documentation page prints the same table (a test keeps the two equal).
//!
//! Four values are calibrated, not chosen (`cargo run --release -p fmu-plant --example
//! calibrate`, Newton with finite-difference sensitivities around the steady-state solver):
//! the evaporator's glycol-side conductance (to Tsec_evap_out), the valve coefficient (to TSH),
//! the compressor displacement (to Pe 1.0 bar) and the charge (to 5 K of subcooling). The
//! constants below are the example's printed result, unrounded: the controller's default
//! references are the nominal outputs, and a rounded calibration would start every run with an
//! error of some 1e-6 K (the valve coefficient and the displacement are written in the FMU's
//! units, mm² and cm³, so that the declared start values map to the very same f64).
//!
//! The condensing pressure is not a target: it comes out at 17.3 bar (bubble point about
//! 37.7 °C, the published 36 °C plus 1.7 K). The air carries Q_cond / (ṁ cp) = 5.7 K away, so
//! it leaves at 35.7 °C on average, and no zone's air leaves warmer than that zone's wall,
//! which for the condensing and desuperheating zones must sit below the dew point: a dew point
//! of 36.35 °C (16.6 bar) would leave the coil an approach of 0.6 K. Measured: the condensing
//! pressure stays at 17.07 bar with 3 K of subcooling whatever the air-side conductance (800 or
//! 1100 W/K) or the tube length (12 or 16 m); the 5 K of subcooling the envelope needs adds the
//! rest.

use serde::{Deserialize, Serialize};

/// Geometry, wall and heat-transfer data of one heat exchanger.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Exchanger {
    /// Refrigerant channel length, m.
    pub length: f64,
    /// Inner diameter of the refrigerant tube, m.
    pub d_i: f64,
    /// Heat capacity of the whole wall (tube + secondary held in the annulus), J/K.
    pub wall_capacity: f64,
    /// Refrigerant-side coefficient, two-phase zone, W/(m² K).
    pub alpha_tp: f64,
    /// Refrigerant-side coefficient, superheated vapour zone, W/(m² K).
    pub alpha_sh: f64,
    /// Refrigerant-side coefficient, subcooled liquid zone (condenser only), W/(m² K).
    pub alpha_sc: f64,
    /// Secondary-side conductance of the whole length, W/K (a zone gets its share L_k / L).
    pub ua_sec: f64,
    /// Secondary fluid held in the exchanger, m³: its residence is a transport delay of the
    /// outlet temperature (0: none).
    pub sec_volume: f64,
    /// Uncertainty factor on every conductance of the exchanger (both refrigerant-side
    /// coefficients and the secondary side), 1 = the calibrated plant: a robustness study's
    /// handle on the least certain physics (issue 13), not a design value.
    pub heat_transfer_factor: f64,
}

impl Exchanger {
    /// Refrigerant cross-section, m².
    pub fn area(&self) -> f64 {
        std::f64::consts::FRAC_PI_4 * self.d_i * self.d_i
    }
    /// Refrigerant-side wetted perimeter, m.
    pub fn perimeter(&self) -> f64 {
        std::f64::consts::PI * self.d_i
    }
    /// Refrigerant-side conductance per metre of a zone of coefficient `alpha`, W/(m K).
    pub fn ua_per_length(&self, alpha: f64) -> f64 {
        self.heat_transfer_factor * alpha * self.perimeter()
    }
    /// Secondary-side conductance of the whole length, W/K.
    pub fn ua_secondary(&self) -> f64 {
        self.heat_transfer_factor * self.ua_sec
    }
}

/// Reciprocating compressor data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Compressor {
    /// Displacement per revolution, m³.
    pub displacement: f64,
    /// Relative clearance volume of the clearance law η_v = 1 - c ((Pc/Pe)^(1/κ) - 1).
    pub clearance: f64,
    /// Polytropic exponent of the re-expansion in the clearance law.
    pub kappa: f64,
    /// Isentropic efficiency η_is(π) = eta_is_max - eta_is_curv ln²(π / pi_opt): a fit in ln π
    /// stays positive over the envelope's pressure ratios (8 to 35).
    pub eta_is_max: f64,
    pub eta_is_curv: f64,
    pub pi_opt: f64,
    /// Shell-to-surroundings conductance, W/K.
    pub ua_shell: f64,
    /// Time constant of the discharge line and compressor head, s: the condenser inlet enthalpy
    /// follows the compressor discharge enthalpy with this lag. It keeps every refrigerant storage
    /// a function of the state alone (not of N), so the charge is an exact invariant.
    pub tau_discharge: f64,
    /// Uncertainty factors on the volumetric efficiency η_v (the flow at a given speed and
    /// pressure ratio) and on the isentropic efficiency η_is; 1 = the calibrated plant.
    pub eta_v_factor: f64,
    pub eta_is_factor: f64,
}

/// Expansion valve data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Valve {
    /// Flow coefficient of ṁ = cv (Av/100) sqrt(ρ_in (Pc - Pe)), m².
    pub cv: f64,
    /// Uncertainty factor on `cv`, 1 = the calibrated plant.
    pub cv_factor: f64,
}

/// Range of every uncertainty factor the FMU accepts: beyond a factor of 5 either way the
/// calibrated nominal point is no longer near the plant's.
pub const UNCERTAINTY_FACTOR_RANGE: (f64, f64) = (0.2, 5.0);

/// The relative tolerances the plant accepts (`Numerics::tol`: the FMU's parameter `tol` and
/// the experiment's tolerance).
pub const TOL_RANGE: (f64, f64) = (1e-12, 1e-2);

/// Integrator settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Numerics {
    /// Relative tolerance of the error control inside a communication step.
    pub tol: f64,
    /// Smallest zone length allowed, as a fraction of the exchanger length; below it the zone is
    /// said to vanish and the step ends with Discard.
    pub min_zone_fraction: f64,
    /// Time constant with which a vanished zone's wall temperature (a pseudo-state) follows
    /// its neighbour's, s.
    pub pseudo_wall_tracking: f64,
    /// Zone switching: the evaporator floods when its superheated zone is shorter than
    /// `flood_fraction` of the length, and returns to two zones when the outlet quality reaches
    /// `dry_quality` (the superheated zone then starts with the length share the flooded quality
    /// profile spends beyond x = 1, about 0.04 %: above `flood_fraction`, so the switches do not
    /// chatter). Both sit at the dew point, as in McKinley & Alleyne's switching (the superheated
    /// zone goes when its length does, and comes back when the outlet reaches x = 1): the
    /// two-zone model carries the superheat nearly to zero (0.015 K at the switch), the flooded
    /// zone at most the last 0.08 K (x 1.0003 at 1 bar). What a switch changes scales with that
    /// band: mapped at equal mass and energy onto the flooded zone's linear quality profile, a
    /// superheated zone reads about twice its superheat, and the flooded zone's superheat is
    /// more than a vapour zone of its share of the length holds. With the earlier 1.5 % and
    /// 1.015, TSH jumped by 0.89 K at flooding and the steady state in the band depended on
    /// the way in by 0.6 K. The superheated zone's own floor (where the two-zone equations
    /// refuse) is half of `flood_fraction`, below `min_zone_fraction`, which the other zones keep.
    pub flood_fraction: f64,
    pub dry_quality: f64,
    /// How far past a switching threshold a step may end before the integrator takes it back
    /// and shortens it to land on the threshold, as a share of the threshold's distance from
    /// the dew point (0.1: outlet quality within 3e-5 of `dry_quality`, about 0.005 K). Without
    /// it the switch came wherever the step past the threshold ended: a fast closing (65 -> 61 %)
    /// carried the flooded outlet to 0.18 K, which the new superheated zone took back in 0.05 s.
    pub switch_overshoot: f64,
}

/// All parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Params {
    pub evap: Exchanger,
    pub cond: Exchanger,
    pub comp: Compressor,
    pub valve: Valve,
    /// Refrigerant charge in the two exchangers, kg (lines and receiver are not modelled).
    pub charge: f64,
    pub numerics: Numerics,
}

/// Copper: density 8900 kg/m³ times specific heat 385 J/(kg K).
const COPPER_RHO_C: f64 = 8900.0 * 385.0;

/// Evaporator: a concentric-tube counter-flow exchanger, refrigerant in the copper tube,
/// glycol in the annulus.
pub const EVAP_LENGTH: f64 = 5.0;
pub const EVAP_D_I: f64 = 0.012;
/// Tube wall thickness, m (both exchangers).
pub const TUBE_WALL: f64 = 1.0e-3;
/// Outer diameter of the glycol annulus, m.
pub const EVAP_ANNULUS_D_O: f64 = 0.018;
/// Glycol hold-up of the evaporator, m³: the annulus, π/4 (d_o² - (d_i + 2 t)²) L.
pub fn evap_glycol_volume() -> f64 {
    std::f64::consts::FRAC_PI_4
        * (EVAP_ANNULUS_D_O.powi(2) - (EVAP_D_I + 2.0 * TUBE_WALL).powi(2))
        * EVAP_LENGTH
}

/// Heat capacity of a copper tube of inner diameter d_i and length l, J/K.
fn copper_tube(d_i: f64, l: f64) -> f64 {
    std::f64::consts::PI * (d_i + TUBE_WALL) * TUBE_WALL * COPPER_RHO_C * l
}

/// One row of the parameter table: name, value, unit, source or reason.
pub struct ParameterRow {
    pub name: &'static str,
    pub value: f64,
    pub unit: &'static str,
    pub source: &'static str,
}

impl Default for Params {
    fn default() -> Self {
        Self::nominal()
    }
}

/// The uncertainty factors by their FMU names (the plant's documentation page says what each
/// scales).
pub const UNCERTAINTY_FACTORS: [&str; 5] = [
    "factor_evap_heat_transfer",
    "factor_cond_heat_transfer",
    "factor_valve_cv",
    "factor_eta_v",
    "factor_eta_is",
];

impl Params {
    /// The uncertainty factor of FMU name `name` (one of [`UNCERTAINTY_FACTORS`]).
    pub fn uncertainty_factor_mut(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "factor_evap_heat_transfer" => &mut self.evap.heat_transfer_factor,
            "factor_cond_heat_transfer" => &mut self.cond.heat_transfer_factor,
            "factor_valve_cv" => &mut self.valve.cv_factor,
            "factor_eta_v" => &mut self.comp.eta_v_factor,
            "factor_eta_is" => &mut self.comp.eta_is_factor,
            _ => return None,
        })
    }

    /// Sets the uncertainty factor of FMU name `name` to `v`, refused outside
    /// [`UNCERTAINTY_FACTOR_RANGE`] (the FMU and the tools take the same rule).
    pub fn set_uncertainty_factor(&mut self, name: &str, v: f64) -> Result<(), String> {
        let (lo, hi) = UNCERTAINTY_FACTOR_RANGE;
        if !(lo..=hi).contains(&v) {
            return Err(format!(
                "{name} = {v} outside the range the model covers [{lo}, {hi}]"
            ));
        }
        let slot = self.uncertainty_factor_mut(name).ok_or_else(|| {
            format!(
                "{name}: not an uncertainty factor (one of {})",
                UNCERTAINTY_FACTORS.join(", ")
            )
        })?;
        *slot = v;
        Ok(())
    }

    /// The calibrated reconstruction.
    pub fn nominal() -> Self {
        let evap = Exchanger {
            length: EVAP_LENGTH,
            d_i: EVAP_D_I,
            wall_capacity: copper_tube(EVAP_D_I, EVAP_LENGTH),
            alpha_tp: 1500.0,
            alpha_sh: 100.0,
            // No subcooled zone in the evaporator; kept for a uniform exchanger description.
            alpha_sc: 300.0,
            ua_sec: CALIBRATED_EVAP_UA_SEC,
            sec_volume: evap_glycol_volume(),
            heat_transfer_factor: 1.0,
        };
        let cond = Exchanger {
            length: 12.0,
            d_i: 0.010,
            wall_capacity: COND_WALL_CAPACITY,
            alpha_tp: 2000.0,
            alpha_sh: 160.0,
            alpha_sc: 300.0,
            ua_sec: COND_UA_AIR,
            // About 1.5 L of air in the coil: 12 ms of residence, negligible.
            sec_volume: 0.0,
            heat_transfer_factor: 1.0,
        };
        let comp = Compressor {
            displacement: CALIBRATED_DISPLACEMENT,
            clearance: 0.030,
            kappa: 1.1,
            eta_is_max: 0.70,
            eta_is_curv: 0.05,
            pi_opt: 5.0,
            ua_shell: 0.3,
            tau_discharge: 5.0,
            eta_v_factor: 1.0,
            eta_is_factor: 1.0,
        };
        Self {
            evap,
            cond,
            comp,
            valve: Valve {
                cv: CALIBRATED_VALVE_CV,
                cv_factor: 1.0,
            },
            charge: CALIBRATED_CHARGE,
            numerics: Numerics {
                tol: 1.0e-6,
                min_zone_fraction: 0.01,
                pseudo_wall_tracking: 2.0,
                flood_fraction: 0.0002,
                dry_quality: 1.0003,
                switch_overshoot: 0.1,
            },
        }
    }

    /// Every parameter with its unit and its source or reason (the plant's documentation page
    /// prints this table).
    pub fn table(&self) -> Vec<ParameterRow> {
        let r = |name, value, unit, source| ParameterRow {
            name,
            value,
            unit,
            source,
        };
        let (e, c, k) = (&self.evap, &self.cond, &self.comp);
        vec![
            r(
                "evap.length",
                e.length,
                "m",
                "free choice: a compact coaxial evaporator; with the calibrated conductance it gives the 440 W duty",
            ),
            r(
                "evap.d_i",
                e.d_i,
                "m",
                "free choice: 12 mm copper tube, mass flux about 38 kg/(m² s) at 4.3 g/s",
            ),
            r(
                "evap.annulus_d_o",
                EVAP_ANNULUS_D_O,
                "m",
                "free choice: 2 mm glycol gap; sets the glycol hold-up (0.50 L, 8 s of plug flow at 64.5 g/s)",
            ),
            r(
                "evap.wall_capacity",
                e.wall_capacity,
                "J/K",
                "copper tube, 1 mm wall (8900 kg/m³, 385 J/(kg K)); the glycol is transport, not wall",
            ),
            r(
                "evap.alpha_tp",
                e.alpha_tp,
                "W/(m² K)",
                "textbook order of flow boiling at about 40 kg/(m² s)",
            ),
            r(
                "evap.alpha_sh",
                e.alpha_sh,
                "W/(m² K)",
                "Dittus-Boelter for the vapour, Re about 5e4",
            ),
            r(
                "evap.ua_sec",
                e.ua_sec,
                "W/K",
                "calibrated to Tsec_evap_out -22.18 °C (Table 4's -22.15 ± 0.05; with CoolProp's MPG 60 % cp that gives 444 W, inside 440-470 W); 4.8 W/(m K): laminar 60 % glycol at -20 °C",
            ),
            r(
                "evap.sec_volume",
                e.sec_volume,
                "m³",
                "the glycol annulus; its residence (8 s at 64.5 g/s) delays Tsec_evap_out as plug flow",
            ),
            r(
                "cond.length",
                c.length,
                "m",
                "free choice: 12 m of tube in a finned coil (desuperheating takes a third of it)",
            ),
            r("cond.d_i", c.d_i, "m", "free choice: 10 mm copper tube"),
            r(
                "cond.wall_capacity",
                c.wall_capacity,
                "J/K",
                "the fitted reconstruction's condenser wall (spec revision 2): copper tube plus aluminium fins of a finned coil",
            ),
            r(
                "cond.alpha_tp",
                c.alpha_tp,
                "W/(m² K)",
                "textbook order of in-tube condensation",
            ),
            r(
                "cond.alpha_sh",
                c.alpha_sh,
                "W/(m² K)",
                "Dittus-Boelter for the discharge vapour: G 56 kg/(m² s), Re 4e4, Nu 100, k 0.016 W/(m K)",
            ),
            r(
                "cond.alpha_sc",
                c.alpha_sc,
                "W/(m² K)",
                "laminar-to-transitional subcooled liquid",
            ),
            r(
                "cond.ua_sec",
                c.ua_sec,
                "W/K",
                "free choice: effective air-side conductance of the finned coil, about 14 m² at 60 W/(m² K), surface efficiency 0.95; counter-cross-flow circuiting",
            ),
            r(
                "comp.displacement",
                k.displacement,
                "m³",
                "calibrated to Pe 1.0 bar at N 36.45 Hz (37 cm³: a small hermetic reciprocating compressor)",
            ),
            r(
                "comp.clearance",
                k.clearance,
                "1",
                "free choice: 3 % clearance, η_v 0.63 at the nominal π 17.3",
            ),
            r(
                "comp.kappa",
                k.kappa,
                "1",
                "polytropic re-expansion of R404A vapour",
            ),
            r(
                "comp.eta_is_max",
                k.eta_is_max,
                "1",
                "free choice: catalogue order for small reciprocating compressors",
            ),
            r(
                "comp.eta_is_curv",
                k.eta_is_curv,
                "1",
                "free choice: η_is 0.62 at π 17.3, 431 W shaft power (the fitted reconstruction: 485 W); flat enough that a starved evaporator (π near 40) stays inside the vapour table",
            ),
            r(
                "comp.pi_opt",
                k.pi_opt,
                "1",
                "free choice: efficiency peak at a pressure ratio of 5",
            ),
            r(
                "comp.ua_shell",
                k.ua_shell,
                "W/K",
                "free choice: about 22 W lost from a shell near 100 °C",
            ),
            r(
                "comp.tau_discharge",
                k.tau_discharge,
                "s",
                "free choice: discharge line and head lag; keeps the charge an exact invariant",
            ),
            r(
                "valve.cv",
                self.valve.cv,
                "m²",
                "calibrated to TSH 14.65 K (Table 4)",
            ),
            r(
                "charge",
                self.charge,
                "kg",
                "calibrated to 5 K of subcooling at the nominal point: with 3 K the subcooled zone is 0.5 m and a flooding evaporator drains it (the commonest end of the envelope runs then)",
            ),
            r(
                "evap.heat_transfer_factor",
                e.heat_transfer_factor,
                "1",
                "uncertainty factor on every evaporator conductance (alpha_tp, alpha_sh, ua_sec): 1; robustness studies set 0.8 or 1.2",
            ),
            r(
                "cond.heat_transfer_factor",
                c.heat_transfer_factor,
                "1",
                "uncertainty factor on every condenser conductance (alpha_sh, alpha_tp, alpha_sc, ua_sec): 1",
            ),
            r(
                "comp.eta_v_factor",
                k.eta_v_factor,
                "1",
                "uncertainty factor on the volumetric efficiency (the flow at a given N and pressure ratio): 1",
            ),
            r(
                "comp.eta_is_factor",
                k.eta_is_factor,
                "1",
                "uncertainty factor on the isentropic efficiency (the shaft power and discharge enthalpy): 1",
            ),
            r(
                "valve.cv_factor",
                self.valve.cv_factor,
                "1",
                "uncertainty factor on the valve coefficient: 1",
            ),
            r(
                "numerics.tol",
                self.numerics.tol,
                "1",
                "integrator tolerance (relative)",
            ),
            r(
                "numerics.min_zone_fraction",
                self.numerics.min_zone_fraction,
                "1",
                "smallest zone before the model switches or refuses",
            ),
            r(
                "numerics.pseudo_wall_tracking",
                self.numerics.pseudo_wall_tracking,
                "s",
                "pseudo-state tracking of a vanished zone's wall (McKinley & Alleyne)",
            ),
            r(
                "numerics.flood_fraction",
                self.numerics.flood_fraction,
                "1",
                "the evaporator floods below this superheated-zone share (half of it is the zone's floor)",
            ),
            r(
                "numerics.dry_quality",
                self.numerics.dry_quality,
                "1",
                "a flooded evaporator dries out above this outlet quality (hysteresis, near the dew point)",
            ),
            r(
                "numerics.switch_overshoot",
                self.numerics.switch_overshoot,
                "1",
                "a switch is located to within this share of its threshold's distance from the dew point",
            ),
        ]
    }
}

/// Markers around the parameter table in the plant's documentation page.
pub const TABLE_BEGIN: &str =
    "<!-- parameter table: generated by `cargo run -p fmu-plant --example parameter_table` -->";
pub const TABLE_END: &str = "<!-- end of parameter table -->";

/// A value as the table prints it: six significant digits, no trailing zeros.
fn table_value(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e6).contains(&a) {
        let digits = (5 - a.log10().floor() as i32).max(0) as usize;
        let t = format!("{v:.digits$}");
        if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            t
        }
    } else {
        format!("{v:.5e}")
    }
}

impl Params {
    /// The parameter table as HTML, between [`TABLE_BEGIN`] and [`TABLE_END`].
    pub fn table_html(&self) -> String {
        let mut h = format!(
            "{TABLE_BEGIN}\n<table>\n<tr><th>parameter</th><th>value</th><th>unit</th><th>source or reason</th></tr>\n"
        );
        for r in self.table() {
            h += &format!(
                "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
                r.name,
                table_value(r.value),
                r.unit,
                r.source
            );
        }
        h + "</table>\n" + TABLE_END
    }
}

/// Condenser wall (coil) heat capacity, J/K: the fitted reconstruction's figure.
pub const COND_WALL_CAPACITY: f64 = 5400.0;

/// Result of `examples/calibrate.rs`.
pub const CALIBRATED_EVAP_UA_SEC: f64 = 24.0977716636921;
/// Result of `examples/calibrate.rs`.
pub const CALIBRATED_VALVE_CV: f64 = 0.2169669722786503 / 1.0e6; // written in mm², as the FMU declares it
/// Effective air-side conductance of the condenser coil, W/K: about 14 m² of finned air-side
/// surface at 60 W/(m² K) with a surface efficiency of 0.95 (a 1 kW coil at a face velocity
/// near 1.5 m/s). A choice, not a calibration: the condensing pressure hardly depends on it
/// here (17.07 bar at 800 W/K, 17.07 at 1100), since the air leaves below the desuperheating
/// wall, which stays below the dew point (see `plant` docs).
pub const COND_UA_AIR: f64 = 800.0;
/// Result of `examples/calibrate.rs`.
pub const CALIBRATED_DISPLACEMENT: f64 = 37.17083879426605 / 1.0e6; // written in cm³, as the FMU declares it
/// Result of `examples/calibrate.rs`.
pub const CALIBRATED_CHARGE: f64 = 0.3134631837554777;

/// Plant inputs in SI units (the FMU binding converts from %, Hz, degC, g/s, bar).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// Valve opening, % (saturated to [10, 100] inside the plant).
    pub av: f64,
    /// Compressor speed, Hz = rev/s (saturated to [30, 50] inside the plant).
    pub n: f64,
    pub tc_sec_in: f64,
    pub mc_sec: f64,
    pub pc_sec_in: f64,
    pub te_sec_in: f64,
    pub me_sec: f64,
    pub pe_sec_in: f64,
    pub t_surr: f64,
}

/// 0 °C in K.
pub const T_ZERO_CELSIUS: f64 = 273.15;

pub const AV_RANGE: (f64, f64) = (10.0, 100.0);
pub const N_RANGE: (f64, f64) = (30.0, 50.0);

impl Inputs {
    /// The nominal point of benchmark.md §1.
    pub fn nominal() -> Self {
        Self {
            av: 48.79,
            n: 36.45,
            tc_sec_in: 30.0 + T_ZERO_CELSIUS,
            mc_sec: 0.150,
            pc_sec_in: 1.0e5,
            te_sec_in: -20.0 + T_ZERO_CELSIUS,
            me_sec: 0.064503,
            pe_sec_in: 1.0e5,
            t_surr: 25.0 + T_ZERO_CELSIUS,
        }
    }

    /// Valve opening after the plant's saturation.
    pub fn av_sat(&self) -> f64 {
        self.av.clamp(AV_RANGE.0, AV_RANGE.1)
    }

    /// Compressor speed after the plant's saturation.
    pub fn n_sat(&self) -> f64 {
        self.n.clamp(N_RANGE.0, N_RANGE.1)
    }
}

impl Default for Inputs {
    fn default() -> Self {
        Self::nominal()
    }
}
