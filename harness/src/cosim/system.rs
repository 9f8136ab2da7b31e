//! Building a [`Master`] from FMU files or an SSP, over `fmi2::import`.

use std::path::Path;
use std::sync::Arc;

use fmi2::import::{Fmu, FmuState, Instance};
use fmi2::model_description::{Causality, ModelDescription, Variability};

use crate::cosim::master::{
    InputRoute, Link, Master, MasterError, Slave, SlaveWarning, StepStatus, Unit,
};
use crate::cosim::scenario::Scenario;
use crate::cosim::ssp::{Endpoint, Ssp};

/// A [`Slave`] over an imported FMU instance, with one saved-state slot for rollback.
pub struct FmuSlave {
    inst: Instance,
    state: Option<OwnedState>,
}

/// A saved state that moves with its instance.
struct OwnedState(FmuState);

// SAFETY: the state is only ever passed back to the instance that made it, which lives in the
// same `FmuSlave` and is Send; FMI allows any thread as long as calls do not overlap, which
// `&mut self` guarantees.
unsafe impl Send for OwnedState {}

impl FmuSlave {
    pub fn new(inst: Instance) -> FmuSlave {
        FmuSlave { inst, state: None }
    }
    pub fn instance(&mut self) -> &mut Instance {
        &mut self.inst
    }
}

fn s<T>(r: fmi2::import::Result<T>) -> Result<T, String> {
    r.map_err(|e| e.to_string())
}

impl Slave for FmuSlave {
    fn setup_experiment(
        &mut self,
        tol: Option<f64>,
        t0: f64,
        stop: Option<f64>,
    ) -> Result<(), String> {
        s(self.inst.setup_experiment(tol, t0, stop))
    }
    fn enter_initialization_mode(&mut self) -> Result<(), String> {
        s(self.inst.enter_initialization_mode())
    }
    fn exit_initialization_mode(&mut self) -> Result<(), String> {
        s(self.inst.exit_initialization_mode())
    }
    fn set_real(&mut self, vr: &[u32], v: &[f64]) -> Result<(), String> {
        s(self.inst.set_real(vr, v))
    }
    fn get_real(&mut self, vr: &[u32], v: &mut [f64]) -> Result<(), String> {
        s(self.inst.get_real(vr, v))
    }
    fn set_integer(&mut self, vr: &[u32], v: &[i32]) -> Result<(), String> {
        s(self.inst.set_integer(vr, v))
    }
    fn get_integer(&mut self, vr: &[u32], v: &mut [i32]) -> Result<(), String> {
        s(self.inst.get_integer(vr, v))
    }
    fn set_boolean(&mut self, vr: &[u32], v: &[bool]) -> Result<(), String> {
        s(self.inst.set_boolean(vr, v))
    }
    fn get_boolean(&mut self, vr: &[u32], v: &mut [bool]) -> Result<(), String> {
        s(self.inst.get_boolean(vr, v))
    }
    fn set_string(&mut self, vr: &[u32], v: &[&str]) -> Result<(), String> {
        s(self.inst.set_string(vr, v))
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepStatus, String> {
        // a state may be restored to t, never before: promise it to the FMU
        Ok(match s(self.inst.do_step(t, h, true))? {
            fmi2::import::StepStatus::Ok | fmi2::import::StepStatus::Warning => StepStatus::Ok,
            fmi2::import::StepStatus::Discard {
                terminated,
                last_successful_time,
            } => StepStatus::Discard {
                terminated,
                last_successful_time,
            },
        })
    }
    fn save_state(&mut self) -> Result<(), String> {
        match &mut self.state {
            Some(st) => s(self.inst.update_fmu_state(&mut st.0)),
            None => {
                self.state = Some(OwnedState(s(self.inst.get_fmu_state())?));
                Ok(())
            }
        }
    }
    fn restore_state(&mut self) -> Result<(), String> {
        match &self.state {
            Some(st) => s(self.inst.set_fmu_state(&st.0)),
            None => Err("no saved FMU state to restore".into()),
        }
    }
    fn terminate(&mut self) -> Result<(), String> {
        s(self.inst.terminate())
    }
    fn reset(&mut self) -> Result<(), String> {
        s(self.inst.reset())
    }
    fn take_messages(&mut self) -> Vec<String> {
        // the reasons only: messages sent with a status other than OK, the last few
        let mut v: Vec<String> = self
            .inst
            .take_log()
            .into_iter()
            .filter(|m| !matches!(m.status, Ok(fmi2::abi::Status::Ok)))
            .map(|m| m.message)
            .collect();
        let keep = v.len().saturating_sub(3);
        v.drain(..keep);
        v
    }
    fn take_warnings(&mut self) -> Vec<SlaveWarning> {
        if !self.inst.has_warnings() {
            return Vec::new();
        }
        self.inst
            .take_warnings()
            .into_iter()
            .map(|w| SlaveWarning {
                call: w.function,
                message: w.message,
            })
            .collect()
    }
}

/// Log categories for status messages only (Discard reasons, warnings, errors), when declared.
const STATUS_CATEGORIES: [&str; 3] = ["logStatusWarning", "logStatusDiscard", "logStatusError"];

/// Open an FMU with a one-line error naming the file.
pub fn open_fmu(path: &Path) -> Result<Fmu, MasterError> {
    Fmu::open(path).map_err(|e| {
        // fmi2's messages mostly name the file already: name it once
        let (p, m) = (path.display().to_string(), e.to_string());
        MasterError::Config(if m.contains(&p) {
            m
        } else {
            format!("{p}: {m}")
        })
    })
}

/// A unit instantiated from an opened FMU.
pub fn unit(fmu: &Fmu, name: &str) -> Result<Unit, MasterError> {
    let md = fmu.model_description();
    let declared = md.log_category_names();
    let cats: Vec<&str> = STATUS_CATEGORIES
        .iter()
        .copied()
        .filter(|c| declared.contains(c))
        .collect();
    let mut inst = fmu
        .instantiate(name, !cats.is_empty())
        .map_err(|e| MasterError::Config(format!("cannot instantiate `{name}`: {e}")))?;
    if !cats.is_empty() {
        // All off first: an FMU may take loggingOn = true as every category on, and tracing
        // every call (logFMICalls) costs more than some FMU calls do.
        let cfg = |e: fmi2::import::Error| MasterError::Config(format!("`{name}`: {e}"));
        inst.set_debug_logging(false, &[]).map_err(cfg)?;
        inst.set_debug_logging(true, &cats).map_err(cfg)?;
    }
    Ok(Unit {
        name: name.to_string(),
        md: Arc::new(fmu.model_description().clone()),
        slave: Box::new(FmuSlave::new(inst)),
    })
}

/// Routes for every input of every unit: `var` for a single unit, `unit.var` always.
fn all_input_routes(units: &[Unit]) -> Vec<InputRoute> {
    let mut routes = Vec::new();
    let single = units.len() == 1;
    for u in units {
        for v in u.md.variables() {
            if v.causality() == Causality::Input
                || (v.causality() == Causality::Parameter
                    && v.variability() == Variability::Tunable)
            {
                let to = Endpoint {
                    element: Some(u.name.clone()),
                    connector: v.name.clone(),
                };
                if single {
                    routes.push(InputRoute {
                        column: v.name.clone(),
                        to: to.clone(),
                        factor: 1.0,
                        offset: 0.0,
                    });
                }
                routes.push(InputRoute {
                    column: format!("{}.{}", u.name, v.name),
                    to,
                    factor: 1.0,
                    offset: 0.0,
                });
            }
        }
    }
    routes
}

/// A loaded system: the master plus what keeps its files alive.
pub struct Loaded {
    pub master: Master,
    /// The opened FMUs (their unpacked folders live as long as this).
    pub fmus: Vec<Fmu>,
    /// Default start and stop time (from the SSD or the modelDescription).
    pub start: Option<f64>,
    pub stop: Option<f64>,
    pub step: Option<f64>,
}

fn default_experiment(md: &ModelDescription) -> (Option<f64>, Option<f64>, Option<f64>) {
    md.default_experiment
        .as_ref()
        .map(|d| (d.start_time, d.stop_time, d.step_size))
        .unwrap_or_default()
}

/// One FMU as a system; scenario columns are its input names.
pub fn load_fmu(path: &Path, scenario: Option<Scenario>) -> Result<Loaded, MasterError> {
    let fmu = open_fmu(path)?;
    let name = fmu.model_description().model_name.clone();
    let units = vec![unit(&fmu, &name)?];
    let routes = all_input_routes(&units);
    if let Some(sc) = &scenario {
        // plain input names (the `Model.var` spelling is accepted too)
        let known: Vec<&str> = routes
            .iter()
            .filter(|r| !r.column.contains('.'))
            .map(|r| r.column.as_str())
            .collect();
        let qualified: Vec<&str> = routes.iter().map(|r| r.column.as_str()).collect();
        if sc.check_columns(&qualified).is_err() {
            sc.check_columns(&known)
                .map_err(|e| MasterError::Config(e.to_string()))?;
        }
    }
    let (start, stop, step) = default_experiment(fmu.model_description());
    let master = Master::new(units, &[], &routes, scenario)?;
    Ok(Loaded {
        master,
        fmus: vec![fmu],
        start,
        stop,
        step,
    })
}

/// An SSP as a system: components, connections, parameter values, and scenario columns named
/// after the system's input connectors (or `component.input` for unconnected inputs).
pub fn load_ssp(path: &Path, scenario: Option<Scenario>) -> Result<Loaded, MasterError> {
    let ssp = Ssp::open(path).map_err(|e| MasterError::Config(e.to_string()))?;
    let sys = &ssp.system;
    let mut fmus = Vec::new();
    let mut units = Vec::new();
    let mut step = None;
    for c in &sys.components {
        let fmu = open_fmu(&ssp.fmu_path(c))
            .map_err(|e| MasterError::Config(format!("component `{}`: {e}", c.name)))?;
        // each declared connector must exist in the FMU
        for k in &c.connectors {
            if fmu.model_description().variable(&k.name).is_none() {
                return Err(MasterError::Config(format!(
                    "{}: component `{}` declares connector `{}`, which its FMU does not have",
                    path.display(),
                    c.name,
                    k.name
                )));
            }
        }
        let (_, _, st) = default_experiment(fmu.model_description());
        step = match (step, st) {
            (Some(a), Some(b)) => Some(f64::min(a, b)),
            (a, b) => a.or(b),
        };
        units.push(unit(&fmu, &c.name)?);
        fmus.push(fmu);
    }
    // each connection's factor and offset with its ends' unit conversion (or refused)
    let connections = sys
        .connections_in_variable_units(|name| {
            sys.components
                .iter()
                .position(|c| c.name == name)
                .map(|i| fmus[i].model_description())
        })
        .map_err(|e| MasterError::Config(format!("{}: {e}", path.display())))?;
    let mut links = Vec::new();
    let mut routes = all_input_routes(&units);
    routes.retain(|r| r.column.contains('.'));
    for c in &connections {
        match (&c.start.element, &c.end.element) {
            (Some(_), Some(_)) => links.push(Link {
                from: c.start.clone(),
                to: c.end.clone(),
                factor: c.factor,
                offset: c.offset,
            }),
            (None, Some(_)) => routes.push(InputRoute {
                column: c.start.connector.clone(),
                to: c.end.clone(),
                factor: c.factor,
                offset: c.offset,
            }),
            // component -> system output: recorded as component.var anyway
            (_, None) => {}
        }
    }
    if let Some(sc) = &scenario {
        let known: Vec<&str> = routes.iter().map(|r| r.column.as_str()).collect();
        sc.check_columns(&known)
            .map_err(|e| MasterError::Config(format!("{}: {e}", path.display())))?;
    }
    let mut master = Master::new(units, &links, &routes, scenario)
        .map_err(|e| MasterError::Config(format!("{}: {e}", path.display())))?;
    master.qualify_names();
    // a value given in another unit, converted into its variable's (or refused)
    let parameters = sys
        .parameters_in_variable_units(|name| {
            sys.components
                .iter()
                .position(|c| c.name == name)
                .map(|i| fmus[i].model_description())
        })
        .map_err(|e| MasterError::Config(format!("{}: {e}", path.display())))?;
    for p in &parameters {
        master
            .set(&p.target.to_string(), p.value.clone())
            .map_err(|e| MasterError::Config(format!("{}: parameter: {e}", path.display())))?;
    }
    Ok(Loaded {
        master,
        fmus,
        start: sys.start_time,
        stop: sys.stop_time,
        step,
    })
}

/// Load by extension: `.ssp` as a system, anything else as one FMU.
pub fn load(path: &Path, scenario: Option<Scenario>) -> Result<Loaded, MasterError> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ssp"))
    {
        load_ssp(path, scenario)
    } else {
        load_fmu(path, scenario)
    }
}
