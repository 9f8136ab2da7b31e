//! A general FMI 2.0 co-simulation master.
//!
//! Units are FMU instances behind the [`Slave`] trait (implemented over `fmi2::import` in
//! [`crate::cosim::system`], and by plain Rust models in tests); the master knows each unit's
//! modelDescription, the connections and the external inputs (a [`Scenario`]).
//!
//! - Communication points are `t_k = t0 + k h` (multiplied, never accumulated), recorded at every
//!   point; a last partial step reaches `stop` when every unit accepts variable steps, and a run
//!   that would need one otherwise is refused before any FMU call.
//! - Gauss-Seidel (default): a unit whose connected outputs depend directly on inputs that other
//!   units drive (per `ModelStructure/Outputs` dependencies) steps before the units it feeds,
//!   which then see its new outputs; connections out of units without feedthrough carry the
//!   value at `t_k`, which is exact for the start of the step. For a plant and a controller
//!   with feedthrough this is controller first: y(t_k) into the controller, DoStep, u into the
//!   plant, DoStep. A cycle of feedthrough is an algebraic loop and is refused. Jacobi (option)
//!   sets every input from the values at `t_k`.
//! - Initialization follows `InitialUnknowns` dependencies: outputs and inputs are visited in
//!   topological order, each input set from its source once that source is known; nodes on a
//!   cycle get their outputs seeded from the inputs' start values and then one sweep in step
//!   order (a fixed-point iteration would diverge on loops with static gain above one).
//! - DoStep Discard: when every unit can get and set its state, the states saved at `t_k` are
//!   restored and the step is retried as two halves, down to `min_step`; a Discard with
//!   `terminated` ends the run early and keeps the results so far. Any error stops the run with
//!   the unit's name, the time and the FMU's message (which carries its log).
//! - Warnings (a call returning fmi2Warning, or a message logged with status Warning) go to
//!   stderr as `warning: `unit` at t = ...`, each distinct one once per run and at most a few per
//!   unit, and all of them into [`RunResult::warnings`].

use std::collections::HashMap;
use std::fmt::Write as _;
use std::sync::Arc;
use std::time::{Duration, Instant};

use fmi2::model_description::{BaseType, Causality, ModelDescription, Variability};

use crate::cosim::scenario::Scenario;
use crate::cosim::ssp::{Endpoint, Value};

/// Outcome of a DoStep that did not fail.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepStatus {
    Ok,
    Discard {
        terminated: bool,
        last_successful_time: f64,
    },
}

/// The FMI calls the master makes on one instance. Errors are the FMU's messages.
pub trait Slave: Send {
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), String>;
    fn enter_initialization_mode(&mut self) -> Result<(), String>;
    fn exit_initialization_mode(&mut self) -> Result<(), String>;
    fn set_real(&mut self, vr: &[u32], v: &[f64]) -> Result<(), String>;
    fn get_real(&mut self, vr: &[u32], v: &mut [f64]) -> Result<(), String>;
    fn set_integer(&mut self, vr: &[u32], v: &[i32]) -> Result<(), String>;
    fn get_integer(&mut self, vr: &[u32], v: &mut [i32]) -> Result<(), String>;
    fn set_boolean(&mut self, vr: &[u32], v: &[bool]) -> Result<(), String>;
    fn get_boolean(&mut self, vr: &[u32], v: &mut [bool]) -> Result<(), String>;
    fn set_string(&mut self, vr: &[u32], v: &[&str]) -> Result<(), String>;
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepStatus, String>;
    /// Keep a copy of the complete state (one slot, overwritten).
    fn save_state(&mut self) -> Result<(), String>;
    /// Go back to the saved copy.
    fn restore_state(&mut self) -> Result<(), String>;
    fn terminate(&mut self) -> Result<(), String>;
    fn reset(&mut self) -> Result<(), String>;
    /// Log messages the FMU sent since the last call (for a Discard, which is no error).
    fn take_messages(&mut self) -> Vec<String> {
        Vec::new()
    }
    /// Warnings since the last call: calls that returned fmi2Warning and messages logged with
    /// status Warning. Polled every step: return an empty `Vec` (no allocation) when none.
    fn take_warnings(&mut self) -> Vec<SlaveWarning> {
        Vec::new()
    }
}

/// One warning a slave reports: the FMI function and what the FMU said.
#[derive(Debug, Clone, PartialEq)]
pub struct SlaveWarning {
    pub call: &'static str,
    pub message: String,
}

/// A warning of a run: the first time a unit gave it, and how often.
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    pub unit: String,
    /// Communication point (start of the step) of the first occurrence.
    pub time: f64,
    pub call: &'static str,
    pub message: String,
    pub count: usize,
}

/// One FMU instance in the system.
pub struct Unit {
    pub name: String,
    pub md: Arc<ModelDescription>,
    pub slave: Box<dyn Slave>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Algorithm {
    #[default]
    GaussSeidel,
    Jacobi,
}

#[derive(Debug, Clone)]
pub struct Options {
    pub start: f64,
    pub stop: f64,
    pub step: f64,
    pub algorithm: Algorithm,
    /// Smallest step a Discard retry may use.
    pub min_step: f64,
    pub tolerance: Option<f64>,
    /// Measure the time spent inside FMU calls.
    pub profile: bool,
    /// Save every unit's state before each step, so that a Discard can be retried (when all
    /// units can save state). Costs a state copy per unit and step.
    pub rollback: bool,
    /// Show the FMUs' warnings on stderr as they come (rate-limited); they are in the result
    /// either way.
    pub print_warnings: bool,
    /// Show a progress bar of the steps and the time left on stderr (when it is a terminal).
    pub progress: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            start: 0.0,
            stop: 1.0,
            step: 1e-2,
            algorithm: Algorithm::GaussSeidel,
            min_step: 1e-6,
            tolerance: None,
            profile: false,
            rollback: true,
            print_warnings: true,
            progress: false,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    #[error("{0}")]
    Config(String),
    #[error("algebraic loop: {0}")]
    AlgebraicLoop(String),
    #[error("FMU `{unit}` failed at t = {time} s in {call}: {message}")]
    Fmu {
        unit: String,
        time: f64,
        call: &'static str,
        message: String,
    },
    #[error("FMU `{unit}` discarded the step at t = {time} s and {why}")]
    Discard {
        unit: String,
        time: f64,
        why: String,
    },
    #[error("cannot write {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
}

/// Whether FMI 2 lets an importer set `v` before initialization (a parameter that is not
/// constant, an input, or another variable with an exact or approximate start, not an output).
pub fn settable(v: &fmi2::model_description::ScalarVariable) -> bool {
    match v.causality() {
        Causality::Parameter => v.variability() != Variability::Constant,
        Causality::Input => true,
        _ => {
            matches!(
                v.initial(),
                Some(fmi2::model_description::Initial::Exact)
                    | Some(fmi2::model_description::Initial::Approx)
            ) && v.causality() != Causality::Output
                && v.variability() != Variability::Constant
        }
    }
}

/// Whether the master runs a connection from `fv` (`from`) to `tv` (`to`) between units: an
/// output to an input of the same type, not String. `None`, or the reason, which names the
/// connection. `ssp-pack` applies the same rule, so that it writes no system `simulate` refuses.
pub fn link_refusal(
    from: &Endpoint,
    fv: &fmi2::model_description::ScalarVariable,
    to: &Endpoint,
    tv: &fmi2::model_description::ScalarVariable,
) -> Option<String> {
    let why = if fv.causality() != Causality::Output {
        format!(
            "`{from}` is not an output (its causality is {:?})",
            fv.causality()
        )
    } else if tv.causality() != Causality::Input {
        format!(
            "`{to}` is not an input (its causality is {:?})",
            tv.causality()
        )
    } else if fv.base_type() != tv.base_type() || fv.base_type() == BaseType::String {
        format!(
            "types {} and {} do not match (a connection joins an output and an input of one \
             type, not String)",
            fv.base_type(),
            tv.base_type()
        )
    } else {
        return None;
    };
    Some(format!("connection {from} -> {to}: {why}"))
}

/// Whether an input file's column may drive `tv` (`to`) during the run: an input or a tunable
/// parameter (FMI 2.0 lets a master set nothing else while stepping), not String. `None`, or
/// the reason. `ssp-pack` applies it to the system's inputs.
pub fn drive_refusal(
    to: &Endpoint,
    tv: &fmi2::model_description::ScalarVariable,
) -> Option<String> {
    let drivable = tv.causality() == Causality::Input
        || (tv.causality() == Causality::Parameter && tv.variability() == Variability::Tunable);
    if !drivable {
        Some(format!(
            "`{to}` is not an input (its causality is {:?}, variability {:?}; an input file \
             drives inputs and tunable parameters)",
            tv.causality(),
            tv.variability()
        ))
    } else if tv.base_type() == BaseType::String {
        Some(format!(
            "`{to}` is a String input, which an input file cannot drive"
        ))
    } else {
        None
    }
}

/// Why column `j` of `sc` cannot drive an input of type `ty` (true/false in a column of a Real
/// or Integer input, anything but 0, 1, true and false in a Boolean one's).
fn column_type_refusal(
    sc: &Scenario,
    j: usize,
    ty: BaseType,
) -> Option<crate::cosim::scenario::ScenarioError> {
    sc.type_refusal(j, ty == BaseType::Boolean, ty == BaseType::Integer)
}

/// Recorded results: `time` and one column per recorded variable.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    pub names: Vec<String>,
    pub time: Vec<f64>,
    pub columns: Vec<Vec<f64>>,
    /// Each column's type, for the CSV (an Integer is written `1`, a Boolean `True`); a column
    /// beyond the list is Real.
    pub types: Vec<BaseType>,
}

impl Table {
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.columns[i].as_slice())
    }

    /// CSV as fmpy's `write_csv` writes it: quoted names, `time` first, a Real as the shortest
    /// round-trip decimal, an Integer without a fraction, a Boolean `True` or `False`.
    pub fn to_csv(&self) -> String {
        let mut s = String::with_capacity(self.time.len() * (self.names.len() + 1) * 20);
        csv_header(&self.names, &mut s);
        let types = column_types(&self.types, self.columns.len());
        for (i, t) in self.time.iter().enumerate() {
            csv_row(*t, self.columns.iter().map(|c| c[i]), &types, &mut s);
        }
        s
    }

    pub fn write_csv(&self, path: &std::path::Path) -> Result<(), MasterError> {
        crate::cosim::util::write_atomic(path, self.to_csv().as_bytes())
            .map_err(|e| io_error(path, e))
    }
}

fn io_error(path: &std::path::Path, source: std::io::Error) -> MasterError {
    MasterError::Io {
        path: path.display().to_string(),
        source,
    }
}

fn csv_header(names: &[String], s: &mut String) {
    s.push_str("\"time\"");
    for n in names {
        s.push_str(",\"");
        s.push_str(n);
        s.push('"');
    }
    s.push('\n');
}

/// `types` for `n` columns, Real beyond the list.
fn column_types(types: &[BaseType], n: usize) -> Vec<BaseType> {
    (0..n)
        .map(|j| types.get(j).copied().unwrap_or(BaseType::Real))
        .collect()
}

/// A row as fmpy's `write_csv` writes it, which is Python's `str` of each NumPy value: the
/// shortest round-trip decimal of a float64 (`{:?}`), an int32 as an integer, a bool as `True`
/// or `False`.
fn csv_row(t: f64, values: impl Iterator<Item = f64>, types: &[BaseType], s: &mut String) {
    let _ = write!(s, "{t:?}");
    for (v, ty) in values.zip(types) {
        let _ = match ty {
            // the value of an fmi2Integer: exact in an f64
            BaseType::Integer if v.is_finite() => write!(s, ",{}", v as i64),
            BaseType::Boolean => write!(s, ",{}", if v != 0.0 { "True" } else { "False" }),
            _ => write!(s, ",{v:?}"),
        };
    }
    s.push('\n');
}

/// Where a run's rows go as they are made (see [`Master::run_into`]).
pub trait Recorder {
    fn record(&mut self, t: f64, values: &[f64]) -> Result<(), MasterError>;
}

impl Recorder for Table {
    fn record(&mut self, t: f64, values: &[f64]) -> Result<(), MasterError> {
        self.time.push(t);
        for (c, v) in self.columns.iter_mut().zip(values) {
            c.push(*v);
        }
        Ok(())
    }
}

/// Rows written to a CSV file as they come, in [`Table::to_csv`]'s format, so that memory does
/// not grow with the run. The file is all-or-nothing: written beside `path` and renamed into
/// place by [`CsvStream::commit`]; dropped without a commit, or interrupted, it leaves nothing.
pub struct CsvStream {
    out: std::io::BufWriter<crate::cosim::util::AtomicFile>,
    path: std::path::PathBuf,
    types: Vec<BaseType>,
    line: String,
    rows: u64,
    first: Option<Vec<f64>>,
}

impl CsvStream {
    /// `types` are the columns' types (see [`Table::types`]; [`Master::recorded_types`]).
    pub fn create(
        path: &std::path::Path,
        names: &[String],
        types: &[BaseType],
    ) -> Result<CsvStream, MasterError> {
        let file = crate::cosim::util::AtomicFile::create(path).map_err(|e| io_error(path, e))?;
        let mut s = CsvStream {
            out: std::io::BufWriter::with_capacity(1 << 16, file),
            path: path.to_path_buf(),
            types: column_types(types, names.len()),
            line: String::new(),
            rows: 0,
            first: None,
        };
        csv_header(names, &mut s.line);
        s.write_line()?;
        Ok(s)
    }

    fn write_line(&mut self) -> Result<(), MasterError> {
        use std::io::Write as _;
        let r = self.out.write_all(self.line.as_bytes());
        self.line.clear();
        r.map_err(|e| io_error(&self.path, e))
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The values of the first row (time not included).
    pub fn first_row(&self) -> Option<&[f64]> {
        self.first.as_deref()
    }

    /// Put the file in place.
    pub fn commit(self) -> Result<(), MasterError> {
        let path = self.path;
        self.out
            .into_inner()
            .map_err(|e| io_error(&path, e.into_error()))?
            .commit()
            .map_err(|e| io_error(&path, e))
    }
}

impl Recorder for CsvStream {
    fn record(&mut self, t: f64, values: &[f64]) -> Result<(), MasterError> {
        if self.first.is_none() {
            self.first = Some(values.to_vec());
        }
        csv_row(t, values.iter().copied(), &self.types, &mut self.line);
        self.rows += 1;
        self.write_line()
    }
}

/// Where an input takes its value from.
#[derive(Debug, Clone, Copy)]
enum Source {
    /// Slot in the value table, with end = factor * start + offset.
    Slot {
        slot: usize,
        factor: f64,
        offset: f64,
    },
    /// A scenario column.
    External {
        column: usize,
        discrete: bool,
        factor: f64,
        offset: f64,
    },
}

#[derive(Debug, Clone)]
struct Port {
    vr: u32,
    ty: BaseType,
    /// 1-based index in ModelVariables.
    index: u32,
}

#[derive(Debug, Default)]
struct Wiring {
    // inputs, split by type; Real is the hot path
    in_real_vr: Vec<u32>,
    in_real_src: Vec<Source>,
    in_real_buf: Vec<f64>,
    in_other: Vec<(Port, Source)>,
    // outputs read after each step
    out_real_vr: Vec<u32>,
    out_real_slot: Vec<usize>,
    out_real_buf: Vec<f64>,
    out_other: Vec<(Port, usize)>,
    /// Input ports, for initialization ordering.
    in_ports: Vec<(Port, Source)>,
    /// Output ports with their slot.
    out_ports: Vec<(Port, usize)>,
}

/// A parameter or start value to set before initialization.
#[derive(Debug, Clone)]
struct Setting {
    unit: usize,
    vr: u32,
    value: Value,
    /// An input's start value: settable from Initialization Mode on only.
    input: bool,
}

/// A configured co-simulation.
pub struct Master {
    units: Vec<Unit>,
    wiring: Vec<Wiring>,
    settings: Vec<Setting>,
    /// Names of the recorded slots (all outputs of all units).
    slot_names: Vec<String>,
    /// Their types.
    slot_types: Vec<BaseType>,
    values: Vec<f64>,
    scenario: Option<Scenario>,
    order: Vec<usize>,
    used: bool,
    can_rollback: bool,
    variable_step: bool,
    prof: Prof,
    /// `values` at the start of the step being tried, for a Discard retry.
    saved_values: Vec<f64>,
    warnings: Warnings,
    /// The rows recorded before the last run failed (see [`Master::take_failed_rows`]).
    failed_rows: Option<Table>,
}

/// A connection between `unit.variable` names.
#[derive(Debug, Clone)]
pub struct Link {
    pub from: Endpoint,
    pub to: Endpoint,
    pub factor: f64,
    pub offset: f64,
}

impl Link {
    pub fn new(from: &str, to: &str) -> Link {
        Link {
            from: Endpoint::parse(from),
            to: Endpoint::parse(to),
            factor: 1.0,
            offset: 0.0,
        }
    }
}

/// Where a scenario column goes: `unit.variable`, with a transformation.
#[derive(Debug, Clone)]
pub struct InputRoute {
    pub column: String,
    pub to: Endpoint,
    pub factor: f64,
    pub offset: f64,
}

fn base_type_of(v: &fmi2::model_description::ScalarVariable) -> BaseType {
    v.base_type()
}

/// Outcome of a completed or early-terminated run; `table` holds its rows ([`Master::run`]), or
/// is `()` when a [`Recorder`] took them ([`Master::run_into`]).
#[derive(Debug, Clone)]
pub struct RunResult<T = Table> {
    pub table: T,
    /// Set when a unit ended the run early (Discard with terminated): (unit, time).
    pub terminated_early: Option<(String, f64)>,
    /// What that unit logged about it.
    pub end_messages: Vec<String>,
    /// The units' warnings, each distinct one once with its count.
    pub warnings: Vec<Warning>,
    /// Wall time spent inside FMU calls (when profiling).
    pub fmu_time: Duration,
    pub wall_time: Duration,
}

impl Master {
    /// Check and wire a system. `inputs` routes scenario columns; `scenario` columns that no
    /// route names are an error.
    pub fn new(
        units: Vec<Unit>,
        links: &[Link],
        inputs: &[InputRoute],
        scenario: Option<Scenario>,
    ) -> Result<Master, MasterError> {
        let cfg = |s: String| MasterError::Config(s);
        let unit_index: HashMap<&str, usize> = units
            .iter()
            .enumerate()
            .map(|(i, u)| (u.name.as_str(), i))
            .collect();
        if unit_index.len() != units.len() {
            return Err(cfg("two units have the same name".into()));
        }
        let single = units.len() == 1;
        let find = |e: &Endpoint| -> Result<
            (usize, Port, &fmi2::model_description::ScalarVariable),
            MasterError,
        > {
            let ui = match &e.element {
                Some(n) => *unit_index
                    .get(n.as_str())
                    .ok_or_else(|| cfg(format!("`{e}`: no unit named `{n}`")))?,
                None if single => 0,
                None => {
                    return Err(cfg(format!(
                        "`{e}`: name the unit as `unit.{}`",
                        e.connector
                    )));
                }
            };
            let md = &units[ui].md;
            let (i, v) = md
                .variables()
                .iter()
                .enumerate()
                .find(|(_, v)| v.name == e.connector)
                .ok_or_else(|| {
                    cfg(format!(
                        "`{e}`: unit `{}` has no variable `{}`",
                        units[ui].name, e.connector
                    ))
                })?;
            Ok((
                ui,
                Port {
                    vr: v.value_reference,
                    ty: base_type_of(v),
                    index: i as u32 + 1,
                },
                v,
            ))
        };
        // one slot per output of every unit (Real, Integer, Boolean)
        let mut wiring: Vec<Wiring> = units.iter().map(|_| Wiring::default()).collect();
        let mut slot_names = Vec::new();
        let mut slot_types = Vec::new();
        let mut slot_of: HashMap<(usize, u32), usize> = HashMap::new();
        for (ui, u) in units.iter().enumerate() {
            for (i, v) in u.md.variables().iter().enumerate() {
                let ty = base_type_of(v);
                if v.causality() != Causality::Output || ty == BaseType::String {
                    continue;
                }
                let slot = slot_names.len();
                slot_types.push(ty);
                slot_names.push(if single {
                    v.name.clone()
                } else {
                    format!("{}.{}", u.name, v.name)
                });
                slot_of.insert((ui, i as u32 + 1), slot);
                let port = Port {
                    vr: v.value_reference,
                    ty,
                    index: i as u32 + 1,
                };
                let w = &mut wiring[ui];
                if ty == BaseType::Real {
                    w.out_real_vr.push(port.vr);
                    w.out_real_slot.push(slot);
                    w.out_real_buf.push(0.0);
                } else {
                    w.out_other.push((port.clone(), slot));
                }
                w.out_ports.push((port, slot));
            }
        }
        let mut driven: HashMap<(usize, u32), String> = HashMap::new();
        let mut add_input = |ui: usize,
                             port: Port,
                             src: Source,
                             what: String,
                             wiring: &mut Vec<Wiring>|
         -> Result<(), MasterError> {
            if let Some(prev) = driven.insert((ui, port.index), what.clone()) {
                return Err(cfg(format!(
                    "`{}` is driven twice ({prev} and {what})",
                    units[ui].md.variables()[port.index as usize - 1].name
                )));
            }
            let w = &mut wiring[ui];
            if port.ty == BaseType::Real {
                w.in_real_vr.push(port.vr);
                w.in_real_src.push(src);
                w.in_real_buf.push(0.0);
            } else {
                w.in_other.push((port.clone(), src));
            }
            w.in_ports.push((port, src));
            Ok(())
        };
        for l in links {
            let (fu, fp, fv) = find(&l.from)?;
            let (tu, tp, tv) = find(&l.to)?;
            if let Some(why) = link_refusal(&l.from, fv, &l.to, tv) {
                return Err(cfg(why));
            }
            let slot = slot_of[&(fu, fp.index)];
            add_input(
                tu,
                tp,
                Source::Slot {
                    slot,
                    factor: l.factor,
                    offset: l.offset,
                },
                format!("{}", l.from),
                &mut wiring,
            )?;
        }
        if let Some(sc) = &scenario {
            for name in &sc.names {
                if !inputs.iter().any(|r| &r.column == name) {
                    let known: Vec<&str> = inputs.iter().map(|r| r.column.as_str()).collect();
                    return Err(cfg(format!(
                        "scenario column `{name}` is not an input of the system (inputs: {})",
                        known.join(", ")
                    )));
                }
            }
            for r in inputs {
                let Some(column) = sc.column(&r.column) else {
                    continue;
                };
                let (ui, port, v) = find(&r.to)?;
                if let Some(why) = drive_refusal(&r.to, v) {
                    return Err(cfg(format!("scenario column `{}`: {why}", r.column)));
                }
                if let Some(e) = column_type_refusal(sc, column, port.ty) {
                    return Err(cfg(e.to_string()));
                }
                let discrete = port.ty != BaseType::Real
                    || matches!(
                        v.variability(),
                        Variability::Discrete | Variability::Tunable
                    );
                add_input(
                    ui,
                    port,
                    Source::External {
                        column,
                        discrete,
                        factor: r.factor,
                        offset: r.offset,
                    },
                    format!("scenario column `{}`", r.column),
                    &mut wiring,
                )?;
            }
        }
        let can_rollback = units.iter().all(|u| u.md.can_get_and_set_fmu_state());
        let variable_step = units
            .iter()
            .all(|u| u.md.can_handle_variable_communication_step_size());
        let n_slots = slot_names.len();
        let mut m = Master {
            units,
            wiring,
            settings: Vec::new(),
            slot_names,
            slot_types,
            values: vec![0.0; n_slots],
            scenario,
            order: Vec::new(),
            used: false,
            can_rollback,
            variable_step,
            prof: Prof::default(),
            saved_values: vec![0.0; n_slots],
            warnings: Warnings::default(),
            failed_rows: None,
        };
        m.order = m.step_order()?;
        Ok(m)
    }

    /// After [`Master::run`] failed: every row recorded up to the failure, so that a caller can
    /// keep them ([`Master::run_into`] hands them over as they come instead).
    pub fn take_failed_rows(&mut self) -> Option<Table> {
        self.failed_rows.take()
    }

    pub fn units(&self) -> &[Unit] {
        &self.units
    }

    pub fn unit_mut(&mut self, name: &str) -> Option<&mut Unit> {
        self.units.iter_mut().find(|u| u.name == name)
    }

    /// Record as `unit.var` even when there is a single unit (systems from an SSP).
    pub fn qualify_names(&mut self) {
        let mut k = 0;
        for (ui, w) in self.wiring.iter().enumerate() {
            for (p, slot) in &w.out_ports {
                let v = &self.units[ui].md.variables()[p.index as usize - 1];
                self.slot_names[*slot] = format!("{}.{}", self.units[ui].name, v.name);
                k += 1;
            }
        }
        debug_assert_eq!(k, self.slot_names.len());
    }

    /// Names of the recorded variables, in column order.
    pub fn recorded_names(&self) -> &[String] {
        &self.slot_names
    }

    /// Types of the recorded variables, in column order.
    pub fn recorded_types(&self) -> &[BaseType] {
        &self.slot_types
    }

    /// The Gauss-Seidel order (unit names).
    pub fn order(&self) -> Vec<&str> {
        self.order
            .iter()
            .map(|i| self.units[*i].name.as_str())
            .collect()
    }

    /// Replace the scenario (same columns as the routes allow).
    pub fn set_scenario(&mut self, scenario: Scenario) -> Result<(), MasterError> {
        if let Some(old) = &self.scenario
            && old.names != scenario.names
        {
            return Err(MasterError::Config(format!(
                "new scenario has columns {:?}, the master was wired for {:?}",
                scenario.names, old.names
            )));
        }
        for w in &self.wiring {
            for (p, src) in &w.in_ports {
                if let Source::External { column, .. } = src
                    && let Some(e) = column_type_refusal(&scenario, *column, p.ty)
                {
                    return Err(MasterError::Config(e.to_string()));
                }
            }
        }
        self.scenario = Some(scenario);
        Ok(())
    }

    /// Set `unit.var` (or `var` for a single unit) to a value parsed from text, before the run.
    pub fn set_text(&mut self, name: &str, text: &str) -> Result<(), MasterError> {
        let e = Endpoint::parse(name);
        let (ui, v) = self.lookup_settable(&e)?;
        let ty = match base_type_of(v) {
            BaseType::Real => crate::cosim::ssp::Type::Real,
            BaseType::Integer => crate::cosim::ssp::Type::Integer,
            BaseType::Boolean => crate::cosim::ssp::Type::Boolean,
            BaseType::String => crate::cosim::ssp::Type::String,
        };
        let value = Value::parse_as(ty, text)
            .map_err(|m| MasterError::Config(format!("--set {name}: {m}")))?;
        self.set_value_at(ui, e, value)
    }

    /// What drives the input `unit.var` during the run (`other.y`, or the scenario column
    /// `X`), None for a variable nothing drives. A value set on a driven input only seeds the
    /// initialization, which the harness uses on purpose (a trial's nominal inputs).
    pub fn driver(&self, name: &str) -> Result<Option<String>, MasterError> {
        let e = Endpoint::parse(name);
        let (ui, v) = self.lookup_settable(&e)?;
        let index = self.units[ui]
            .md
            .variables()
            .iter()
            .position(|x| std::ptr::eq(x, v))
            .map_or(0, |i| i as u32 + 1);
        Ok(self.wiring[ui]
            .in_ports
            .iter()
            .find(|(p, _)| p.index == index)
            .map(|(_, src)| match src {
                Source::Slot { slot, .. } => self.slot_names[*slot].clone(),
                Source::External { column, .. } => match &self.scenario {
                    Some(sc) => format!("the input file's column `{}`", sc.names[*column]),
                    None => "the input file".to_string(),
                },
            }))
    }

    /// The variable a setting of `unit.var` (or `var` for a single unit) reaches: (unit, base
    /// type, value reference), which two names share when they set one variable (`var` and
    /// `Model.var` of a single unit, or aliases). An error for a name that cannot be set.
    pub fn setting_target(&self, name: &str) -> Result<(usize, BaseType, u32), MasterError> {
        let (ui, v) = self.lookup_settable(&Endpoint::parse(name))?;
        Ok((ui, base_type_of(v), v.value_reference))
    }

    /// Set `unit.var` to a typed value before the run (replaces an earlier setting).
    pub fn set(&mut self, name: &str, value: Value) -> Result<(), MasterError> {
        let e = Endpoint::parse(name);
        let (ui, _) = self.lookup_settable(&e)?;
        self.set_value_at(ui, e, value)
    }

    fn set_value_at(&mut self, ui: usize, e: Endpoint, value: Value) -> Result<(), MasterError> {
        let v = self.units[ui].md.variable(&e.connector).expect("looked up");
        let ok = matches!(
            (base_type_of(v), &value),
            (BaseType::Real, Value::Real(_))
                | (BaseType::Integer, Value::Integer(_))
                | (BaseType::Boolean, Value::Boolean(_))
                | (BaseType::String, Value::String(_))
        );
        // an integer literal for a Real is fine
        let value = match (base_type_of(v), value) {
            (BaseType::Real, Value::Integer(i)) => Value::Real(i as f64),
            (_, value) if ok => value,
            (t, value) => {
                return Err(MasterError::Config(format!(
                    "`{e}` is {t}, the value {value:?} is not"
                )));
            }
        };
        let vr = v.value_reference;
        let input = v.causality() == Causality::Input;
        // Value references are unique per base type only: the type is part of the key.
        let kind = std::mem::discriminant(&value);
        self.settings
            .retain(|s| !(s.unit == ui && s.vr == vr && std::mem::discriminant(&s.value) == kind));
        self.settings.push(Setting {
            unit: ui,
            vr,
            value,
            input,
        });
        Ok(())
    }

    fn lookup_settable(
        &self,
        e: &Endpoint,
    ) -> Result<(usize, &fmi2::model_description::ScalarVariable), MasterError> {
        let ui = match &e.element {
            Some(n) => self
                .units
                .iter()
                .position(|u| &u.name == n)
                .ok_or_else(|| MasterError::Config(format!("`{e}`: no unit named `{n}`")))?,
            None if self.units.len() == 1 => 0,
            None => {
                return Err(MasterError::Config(format!(
                    "`{e}`: name the unit as `unit.{}`",
                    e.connector
                )));
            }
        };
        let v = self.units[ui].md.variable(&e.connector).ok_or_else(|| {
            MasterError::Config(format!(
                "`{e}`: unit `{}` has no variable `{}`",
                self.units[ui].name, e.connector
            ))
        })?;
        if !settable(v) {
            return Err(MasterError::Config(format!(
                "`{e}` ({:?}, {:?}) cannot be set",
                v.causality(),
                v.variability()
            )));
        }
        Ok((ui, v))
    }

    /// Unit order for Gauss-Seidel: A before B when an output of A that depends directly on
    /// A's inputs feeds B; ties keep declaration order.
    fn step_order(&self) -> Result<Vec<usize>, MasterError> {
        let n = self.units.len();
        let mut slot_owner = vec![(0usize, 0u32); self.slot_names.len()];
        for (ui, w) in self.wiring.iter().enumerate() {
            for (p, s) in &w.out_ports {
                slot_owner[*s] = (ui, p.index);
            }
        }
        let mut edges = vec![Vec::new(); n];
        let mut indeg = vec![0usize; n];
        for (to, w) in self.wiring.iter().enumerate() {
            for (_, src) in &w.in_ports {
                if let Source::Slot { slot, .. } = src {
                    let (from, out_index) = slot_owner[*slot];
                    if from != to && self.feedthrough(from, out_index) && !edges[from].contains(&to)
                    {
                        edges[from].push(to);
                        indeg[to] += 1;
                    }
                    if from == to && self.feedthrough(from, out_index) {
                        return Err(MasterError::AlgebraicLoop(format!(
                            "unit `{}` feeds its own direct-feedthrough input",
                            self.units[from].name
                        )));
                    }
                }
            }
        }
        let mut order = Vec::with_capacity(n);
        let mut done = vec![false; n];
        while order.len() < n {
            let next = (0..n).find(|i| !done[*i] && indeg[*i] == 0);
            let Some(i) = next else {
                let rest: Vec<&str> = (0..n)
                    .filter(|i| !done[*i])
                    .map(|i| self.units[i].name.as_str())
                    .collect();
                return Err(MasterError::AlgebraicLoop(format!(
                    "direct feedthrough around units {}",
                    rest.join(", ")
                )));
            };
            done[i] = true;
            order.push(i);
            for &j in &edges[i] {
                indeg[j] -= 1;
            }
        }
        Ok(order)
    }

    /// Does output `index` of unit `ui` depend directly (step mode) on an input that another
    /// unit drives? Dependencies on external or undriven inputs cannot form a loop.
    fn feedthrough(&self, ui: usize, index: u32) -> bool {
        let md = &self.units[ui].md;
        let linked = |d: u32| {
            self.wiring[ui]
                .in_ports
                .iter()
                .any(|(p, src)| p.index == d && matches!(src, Source::Slot { .. }))
        };
        let deps = md
            .model_structure
            .outputs
            .as_ref()
            .and_then(|o| o.unknowns.iter().find(|u| u.index == index))
            .map(|u| u.dependency_indices());
        match deps {
            // not listed or dependencies absent: assume it depends on every input
            None | Some(Ok(None)) | Some(Err(_)) => self.wiring[ui]
                .in_ports
                .iter()
                .any(|(_, src)| matches!(src, Source::Slot { .. })),
            Some(Ok(Some(list))) => list.iter().any(|d| linked(*d)),
        }
    }

    /// Inputs that output `index` depends on during initialization: None = all inputs.
    fn init_deps(&self, ui: usize, index: u32) -> Option<Vec<u32>> {
        let md = &self.units[ui].md;
        match md
            .model_structure
            .initial_unknowns
            .as_ref()
            .and_then(|o| o.unknowns.iter().find(|u| u.index == index))
        {
            // an output with an exact start value is known without inputs
            None => Some(Vec::new()),
            Some(u) => u.dependency_indices().ok().flatten(),
        }
    }

    /// One FMU call on unit `ui`, timed when profiling; a failure names the unit, the time and
    /// the call (the error is built only then).
    fn call<T>(
        &mut self,
        ui: usize,
        t: f64,
        call: &'static str,
        f: impl FnOnce(&mut dyn Slave) -> Result<T, String>,
    ) -> Result<T, MasterError> {
        let unit = &mut self.units[ui];
        let slave = unit.slave.as_mut();
        self.prof
            .time(|| f(slave))
            .map_err(|m| fmu_error(unit, t, call, m))
    }

    fn set_port(&mut self, ui: usize, port: &Port, v: f64, t: f64) -> Result<(), MasterError> {
        set_port(&mut self.prof, &mut self.units[ui], port, v, t)
    }

    fn get_port(&mut self, ui: usize, port: &Port, t: f64) -> Result<f64, MasterError> {
        get_port(&mut self.prof, &mut self.units[ui], port, t)
    }

    /// The settings of inputs (`inputs`) or of everything else.
    fn apply_settings(&mut self, t: f64, inputs: bool) -> Result<(), MasterError> {
        let Master {
            settings,
            units,
            prof,
            ..
        } = self;
        let call = if inputs {
            "fmi2Set (start value)"
        } else {
            "fmi2Set (parameter)"
        };
        for s in settings.iter().filter(|s| s.input == inputs) {
            let unit = &mut units[s.unit];
            let sl = &mut unit.slave;
            prof.time(|| match &s.value {
                Value::Real(v) => sl.set_real(&[s.vr], &[*v]),
                Value::Integer(v) => sl.set_integer(&[s.vr], &[*v as i32]),
                Value::Boolean(v) => sl.set_boolean(&[s.vr], &[*v]),
                Value::String(v) => sl.set_string(&[s.vr], &[v.as_str()]),
            })
            .map_err(|m| fmu_error(unit, t, call, m))?;
        }
        Ok(())
    }

    /// Instantiated -> initialized, inputs and outputs consistent at `t0`.
    fn initialize(&mut self, opts: &Options) -> Result<(), MasterError> {
        let t0 = opts.start;
        if self.used {
            for ui in 0..self.units.len() {
                self.call(ui, t0, "fmi2Reset", |s| s.reset())?;
            }
        }
        self.used = true;
        for ui in 0..self.units.len() {
            self.call(ui, t0, "fmi2SetupExperiment", |s| {
                s.setup_experiment(opts.tolerance, t0, Some(opts.stop))
            })?;
        }
        // FMI 2.0 lets Instantiated take only variables with initial exact or approx; inputs
        // are settable from Initialization Mode on (state machine of 4.2.4, footnotes 1 and 3).
        self.apply_settings(t0, false)?;
        for ui in 0..self.units.len() {
            self.call(ui, t0, "fmi2EnterInitializationMode", |s| {
                s.enter_initialization_mode()
            })?;
        }
        self.apply_settings(t0, true)?;
        // external inputs before any output is read, as fmpy does (value before any event at t0)
        for ui in 0..self.units.len() {
            for k in 0..self.wiring[ui].in_ports.len() {
                let (p, src) = self.wiring[ui].in_ports[k].clone();
                if let Source::External { .. } = src {
                    let v = source_value(&self.values, self.scenario.as_ref(), src, t0, false);
                    self.set_port(ui, &p, v, t0)?;
                }
            }
        }
        self.propagate_initial(t0)?;
        for ui in 0..self.units.len() {
            self.call(ui, t0, "fmi2ExitInitializationMode", |s| {
                s.exit_initialization_mode()
            })?;
        }
        // outputs after initialization, for the record at t0
        for ui in 0..self.units.len() {
            self.read_outputs(ui, t0)?;
        }
        Ok(())
    }

    /// Visit (unit, output) and (unit, connected input) nodes in dependency order.
    fn propagate_initial(&mut self, t0: f64) -> Result<(), MasterError> {
        #[derive(Clone, Copy, PartialEq)]
        enum Node {
            In(usize, usize),
            Out(usize, usize),
        }
        let mut nodes = Vec::new();
        for (ui, w) in self.wiring.iter().enumerate() {
            for k in 0..w.in_ports.len() {
                nodes.push(Node::In(ui, k));
            }
            for k in 0..w.out_ports.len() {
                nodes.push(Node::Out(ui, k));
            }
        }
        let pos = |n: Node| nodes.iter().position(|m| *m == n).expect("node");
        let mut slot_node = vec![usize::MAX; self.slot_names.len()];
        for (ui, w) in self.wiring.iter().enumerate() {
            for (k, (_, s)) in w.out_ports.iter().enumerate() {
                slot_node[*s] = pos(Node::Out(ui, k));
            }
        }
        let mut edges = vec![Vec::new(); nodes.len()];
        let mut indeg = vec![0usize; nodes.len()];
        for (ni, n) in nodes.iter().enumerate() {
            match *n {
                Node::In(ui, k) => {
                    if let Source::Slot { slot, .. } = self.wiring[ui].in_ports[k].1 {
                        edges[slot_node[slot]].push(ni);
                        indeg[ni] += 1;
                    }
                }
                Node::Out(ui, k) => {
                    let idx = self.wiring[ui].out_ports[k].0.index;
                    let deps = self.init_deps(ui, idx);
                    for (j, (p, _)) in self.wiring[ui].in_ports.iter().enumerate() {
                        let depends = deps.as_ref().is_none_or(|d| d.contains(&p.index));
                        if depends {
                            edges[pos(Node::In(ui, j))].push(ni);
                            indeg[ni] += 1;
                        }
                    }
                }
            }
        }
        let mut queue: Vec<usize> = (0..nodes.len()).filter(|i| indeg[*i] == 0).collect();
        let mut visited = 0;
        while let Some(ni) = queue.pop() {
            visited += 1;
            match nodes[ni] {
                Node::In(ui, k) => {
                    let (p, src) = self.wiring[ui].in_ports[k].clone();
                    let v = source_value(&self.values, self.scenario.as_ref(), src, t0, false);
                    self.set_port(ui, &p, v, t0)?;
                }
                Node::Out(ui, k) => {
                    let (p, slot) = self.wiring[ui].out_ports[k].clone();
                    self.values[slot] = self.get_port(ui, &p, t0)?;
                }
            }
            for &m in &edges[ni] {
                indeg[m] -= 1;
                if indeg[m] == 0 {
                    queue.push(m);
                }
            }
        }
        if visited == nodes.len() {
            return Ok(());
        }
        // A cycle (absent dependencies mean "all inputs", so declared structures often claim
        // one): seed the cycle's outputs from the inputs' start values, then one Gauss-Seidel
        // sweep in step order. Iterating to a fixed point would diverge whenever the static
        // loop gain exceeds one, as a plant's steady state under P action often does.
        let mut rest: Vec<Node> = Vec::new();
        for &ui in &self.order {
            for (ni, n) in nodes.iter().enumerate() {
                let mine = matches!(*n, Node::In(u, _) | Node::Out(u, _) if u == ui);
                if mine && indeg[ni] > 0 {
                    rest.push(*n);
                }
            }
        }
        for n in &rest {
            if let Node::Out(ui, k) = *n {
                let (p, slot) = self.wiring[ui].out_ports[k].clone();
                self.values[slot] = self.get_port(ui, &p, t0)?;
            }
        }
        for n in &rest {
            match *n {
                Node::In(ui, k) => {
                    let (p, src) = self.wiring[ui].in_ports[k].clone();
                    let v = source_value(&self.values, self.scenario.as_ref(), src, t0, false);
                    self.set_port(ui, &p, v, t0)?;
                }
                Node::Out(ui, k) => {
                    let (p, slot) = self.wiring[ui].out_ports[k].clone();
                    self.values[slot] = self.get_port(ui, &p, t0)?;
                }
            }
        }
        Ok(())
    }

    // The stepping path below runs every communication step: it borrows the master's fields
    // apart instead of cloning or taking them, and allocates nothing.

    fn write_inputs(&mut self, ui: usize, t: f64) -> Result<(), MasterError> {
        let Master {
            units,
            wiring,
            values,
            scenario,
            prof,
            ..
        } = self;
        let (w, unit) = (&mut wiring[ui], &mut units[ui]);
        let sc = scenario.as_ref();
        for (b, src) in w.in_real_buf.iter_mut().zip(&w.in_real_src) {
            *b = source_value(values, sc, *src, t, true);
        }
        if !w.in_real_vr.is_empty() {
            let s = &mut unit.slave;
            prof.time(|| s.set_real(&w.in_real_vr, &w.in_real_buf))
                .map_err(|m| fmu_error(unit, t, "fmi2SetReal", m))?;
        }
        for (p, src) in &w.in_other {
            let v = source_value(values, sc, *src, t, true);
            set_port(prof, unit, p, v, t)?;
        }
        Ok(())
    }

    fn read_outputs(&mut self, ui: usize, t: f64) -> Result<(), MasterError> {
        let Master {
            units,
            wiring,
            values,
            prof,
            slot_names,
            ..
        } = self;
        let (w, unit) = (&mut wiring[ui], &mut units[ui]);
        if !w.out_real_vr.is_empty() {
            let s = &mut unit.slave;
            let (vr, buf) = (&w.out_real_vr, &mut w.out_real_buf);
            prof.time(|| s.get_real(vr, buf))
                .map_err(|m| fmu_error(unit, t, "fmi2GetReal", m))?;
            for (s, v) in w.out_real_slot.iter().zip(&w.out_real_buf) {
                if !v.is_finite() {
                    return Err(fmu_error(
                        unit,
                        t,
                        "fmi2GetReal",
                        format!("`{}` is {v}", slot_names[*s]),
                    ));
                }
                values[*s] = *v;
            }
        }
        for (p, s) in &w.out_other {
            values[*s] = get_port(prof, unit, p, t)?;
        }
        Ok(())
    }

    fn do_step(&mut self, ui: usize, t: f64, h: f64) -> Result<StepStatus, MasterError> {
        self.call(ui, t, "fmi2DoStep", |s| s.do_step(t, h))
    }

    /// Pass on what unit `ui` warned about since the last look (none: no allocation).
    fn poll_warnings(&mut self, ui: usize, t: f64) {
        for w in self.units[ui].slave.take_warnings() {
            if let Some(line) = self.warnings.note(ui, t, w)
                && self.warnings.print
            {
                eprintln!("{line}");
            }
        }
    }

    /// One communication step from `t` to `t + h` with the chosen algorithm. Returns the first
    /// Discard met (unit, status) without stepping further units.
    fn try_step(
        &mut self,
        t: f64,
        h: f64,
        alg: Algorithm,
    ) -> Result<Option<(usize, StepStatus)>, MasterError> {
        match alg {
            Algorithm::GaussSeidel => {
                for k in 0..self.order.len() {
                    let ui = self.order[k];
                    self.write_inputs(ui, t)?;
                    let st = self.do_step(ui, t, h)?;
                    if st != StepStatus::Ok {
                        self.poll_warnings(ui, t);
                        return Ok(Some((ui, st)));
                    }
                    self.read_outputs(ui, t + h)?;
                    self.poll_warnings(ui, t);
                }
            }
            Algorithm::Jacobi => {
                for k in 0..self.order.len() {
                    self.write_inputs(self.order[k], t)?;
                }
                for k in 0..self.order.len() {
                    let ui = self.order[k];
                    let st = self.do_step(ui, t, h)?;
                    if st != StepStatus::Ok {
                        self.poll_warnings(ui, t);
                        return Ok(Some((ui, st)));
                    }
                }
                for k in 0..self.order.len() {
                    let ui = self.order[k];
                    self.read_outputs(ui, t + h)?;
                    self.poll_warnings(ui, t);
                }
            }
        }
        Ok(None)
    }

    /// Advance from `t` by `h`, retrying Discards on halves. Ok(Some) = terminated early.
    fn advance(
        &mut self,
        t: f64,
        h: f64,
        opts: &Options,
    ) -> Result<Option<(usize, f64)>, MasterError> {
        let saved = self.can_rollback && opts.rollback;
        if saved {
            for ui in 0..self.units.len() {
                self.call(ui, t, "fmi2GetFMUstate", |s| s.save_state())?;
            }
            // one buffer serves every level of halving: a level is done with it once it has
            // restored from it
            self.saved_values.copy_from_slice(&self.values);
        }
        match self.try_step(t, h, opts.algorithm)? {
            None => Ok(None),
            Some((
                ui,
                StepStatus::Discard {
                    terminated: true,
                    last_successful_time,
                },
            )) => Ok(Some((ui, last_successful_time))),
            Some((ui, _)) => {
                let unit = self.units[ui].name.clone();
                let said = self.units[ui].slave.take_messages().join(" | ");
                let said = if said.is_empty() {
                    String::new()
                } else {
                    format!(" (it said: {said})")
                };
                if !saved {
                    return Err(MasterError::Discard {
                        unit,
                        time: t,
                        why: format!(
                            "the units cannot save their state, so the step cannot be retried{said}"
                        ),
                    });
                }
                let half = h / 2.0;
                if !self.variable_step || half < opts.min_step {
                    return Err(MasterError::Discard {
                        unit,
                        time: t,
                        why: if self.variable_step {
                            format!(
                                "the retry step {half} s would be below the minimum {} s",
                                opts.min_step
                            )
                        } else {
                            "not every unit accepts a smaller communication step".into()
                        },
                    });
                }
                for uj in 0..self.units.len() {
                    self.call(uj, t, "fmi2SetFMUstate", |s| s.restore_state())?;
                }
                self.values.copy_from_slice(&self.saved_values);
                if let Some(done) = self.advance(t, half, opts)? {
                    return Ok(Some(done));
                }
                self.advance(t + half, half, opts)
            }
        }
    }

    /// Full steps from `opts.start` and whether a last, shorter step reaches `opts.stop`.
    /// A last step that some unit cannot take is refused here, before any FMU call.
    fn plan(&self, opts: &Options) -> Result<(u64, bool), MasterError> {
        let ratio = (opts.stop - opts.start) / opts.step;
        let close = (ratio - ratio.round()).abs() <= 1e-9 * ratio.abs().max(1.0);
        if close {
            return Ok((ratio.round() as u64, false));
        }
        let n_full = (ratio + 1e-9).floor() as u64;
        let fixed: Vec<String> = self
            .units
            .iter()
            .filter(|u| !u.md.can_handle_variable_communication_step_size())
            .map(|u| format!("`{}`", u.name))
            .collect();
        if fixed.is_empty() {
            return Ok((n_full, true));
        }
        let at = |k: u64| opts.start + k as f64 * opts.step;
        Err(MasterError::Config(format!(
            "stop time {} s is not a whole number of communication steps of {} s from {} s: the \
             last step would be {} s, and {} {} not declare canHandleVariableCommunicationStepSize; \
             stop at {} s or {} s",
            secs(opts.stop),
            secs(opts.step),
            secs(opts.start),
            secs(opts.stop - at(n_full)),
            fixed.join(", "),
            if fixed.len() == 1 { "does" } else { "do" },
            secs(at(n_full)),
            secs(at(n_full + 1)),
        )))
    }

    /// Run from `opts.start` to `opts.stop`: initialize (resetting first when this master ran
    /// before), step, record every communication point in the result's table, terminate.
    pub fn run(&mut self, opts: &Options) -> Result<RunResult, MasterError> {
        let n_points = self.points(opts)?;
        // the table is held in memory: a run whose table could not be is refused before its
        // first step, not killed by the allocator hours into it
        let bytes = n_points as f64 * (self.slot_names.len() + 1) as f64 * 8.0;
        if let Some(avail) = available_memory().filter(|a| bytes > *a as f64) {
            return Err(MasterError::Config(format!(
                "{n_points} points of {} variables need {:.1} GB for the recorded table, more \
                 than the {:.1} GB of memory available: shorten the run or take a larger step",
                self.slot_names.len(),
                bytes / 1e9,
                avail as f64 / 1e9
            )));
        }
        // grown as the run goes, so memory follows the points actually recorded
        let cap = n_points.min(1 << 16) as usize;
        let mut table = Table {
            names: self.slot_names.clone(),
            time: Vec::with_capacity(cap),
            columns: vec![Vec::with_capacity(cap); self.slot_names.len()],
            types: self.slot_types.clone(),
        };
        match self.run_into(opts, &mut table) {
            Ok(r) => Ok(RunResult {
                table,
                terminated_early: r.terminated_early,
                end_messages: r.end_messages,
                warnings: r.warnings,
                fmu_time: r.fmu_time,
                wall_time: r.wall_time,
            }),
            Err(e) => {
                self.failed_rows = Some(table);
                Err(e)
            }
        }
    }

    /// The points a run of `opts` records (the start and every communication point), after the
    /// checks [`Master::run`] makes before any FMU call.
    pub fn points(&self, opts: &Options) -> Result<u64, MasterError> {
        let (n_full, partial) = self.checked_plan(opts)?;
        Ok(n_full.saturating_add(1 + partial as u64))
    }

    /// [`Master::plan`] of times that make sense.
    fn checked_plan(&self, opts: &Options) -> Result<(u64, bool), MasterError> {
        if !(opts.step.is_finite() && opts.step > 0.0) {
            return Err(MasterError::Config(format!(
                "step size must be positive, got {}",
                opts.step
            )));
        }
        if !(opts.stop.is_finite() && opts.start.is_finite() && opts.stop >= opts.start) {
            return Err(MasterError::Config(format!(
                "stop time {} is before start time {}",
                opts.stop, opts.start
            )));
        }
        self.plan(opts)
    }

    /// As [`Master::run`], each point handed to `rec` as it is reached, so that memory does not
    /// grow with the run (a [`CsvStream`] writes them out). On an error the points up to the
    /// failure have been handed over.
    pub fn run_into(
        &mut self,
        opts: &Options,
        rec: &mut dyn Recorder,
    ) -> Result<RunResult<()>, MasterError> {
        let wall = Instant::now();
        let (n_full, partial) = self.checked_plan(opts)?;
        self.failed_rows = None;
        self.prof = Prof {
            on: opts.profile,
            inside: Duration::ZERO,
        };
        let names = self.units.iter().map(|u| u.name.clone()).collect();
        self.warnings = Warnings::new(names, opts.print_warnings);
        // a Discard's reasons are the messages since the last look: not an earlier run's
        for u in &mut self.units {
            u.slave.take_messages();
        }
        let mut t = opts.start;
        let outcome = self.simulate(opts, n_full, partial, &mut t, rec);
        // warnings of the calls before a failure are shown too
        for ui in 0..self.units.len() {
            self.poll_warnings(ui, t);
        }
        let warnings = std::mem::take(&mut self.warnings);
        if warnings.print {
            for line in warnings.summary() {
                eprintln!("{line}");
            }
        }
        let Ending {
            terminated_early,
            end_messages,
        } = outcome?;
        Ok(RunResult {
            table: (),
            terminated_early,
            end_messages,
            warnings: warnings.into_list(),
            fmu_time: self.prof.inside,
            wall_time: wall.elapsed(),
        })
    }

    /// Initialize, take `n_full` steps and the `partial` one to `opts.stop`, recording each
    /// point, terminate. `t` follows the communication point reached.
    fn simulate(
        &mut self,
        opts: &Options,
        n_full: u64,
        partial: bool,
        t: &mut f64,
        rec: &mut dyn Recorder,
    ) -> Result<Ending, MasterError> {
        self.initialize(opts)?;
        for ui in 0..self.units.len() {
            self.poll_warnings(ui, opts.start);
        }
        rec.record(opts.start, &self.values)?;
        let mut terminated_early = None;
        let mut end_messages = Vec::new();
        let pb = if opts.progress {
            let pb = indicatif::ProgressBar::new(n_full + partial as u64);
            pb.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} steps, {elapsed} elapsed, {eta} left",
                )
                .expect("template"),
            );
            pb
        } else {
            indicatif::ProgressBar::hidden()
        };
        for k in 0..n_full + partial as u64 {
            pb.inc(1);
            let next = if k < n_full {
                opts.start + (k + 1) as f64 * opts.step
            } else {
                opts.stop
            };
            let h = next - *t;
            if let Some((ui, t_end)) = self.advance(*t, h, opts)? {
                terminated_early = Some((self.units[ui].name.clone(), t_end));
                end_messages = self.units[ui].slave.take_messages();
                break;
            }
            *t = next;
            rec.record(*t, &self.values)?;
        }
        pb.finish_and_clear();
        for ui in 0..self.units.len() {
            self.call(ui, *t, "fmi2Terminate", |s| s.terminate())?;
        }
        Ok(Ending {
            terminated_early,
            end_messages,
        })
    }
}

/// How [`Master::simulate`] ended: as [`RunResult::terminated_early`] and
/// [`RunResult::end_messages`] say.
struct Ending {
    terminated_early: Option<(String, f64)>,
    end_messages: Vec<String>,
}

/// Bytes of memory the system can still give (Linux's MemAvailable), if known.
fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Seconds for a message: a few significant decimals, without float noise.
fn secs(x: f64) -> String {
    let s = format!("{x:.9}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

/// Wall time inside FMU calls, when profiling.
#[derive(Debug, Default)]
struct Prof {
    on: bool,
    inside: Duration,
}

impl Prof {
    #[inline]
    fn time<T>(&mut self, f: impl FnOnce() -> T) -> T {
        if self.on {
            let t0 = Instant::now();
            let r = f();
            self.inside += t0.elapsed();
            r
        } else {
            f()
        }
    }
}

fn fmu_error(unit: &Unit, time: f64, call: &'static str, message: String) -> MasterError {
    MasterError::Fmu {
        unit: unit.name.clone(),
        time,
        call,
        message,
    }
}

fn source_value(
    values: &[f64],
    scenario: Option<&Scenario>,
    src: Source,
    t: f64,
    after_event: bool,
) -> f64 {
    match src {
        Source::Slot {
            slot,
            factor,
            offset,
        } => factor * values[slot] + offset,
        Source::External {
            column,
            discrete,
            factor,
            offset,
        } => {
            let sc = scenario.expect("external input without scenario");
            factor * sc.value(column, t, discrete, after_event) + offset
        }
    }
}

fn set_port(
    prof: &mut Prof,
    unit: &mut Unit,
    port: &Port,
    v: f64,
    t: f64,
) -> Result<(), MasterError> {
    let s = &mut unit.slave;
    prof.time(|| match port.ty {
        BaseType::Real => s.set_real(&[port.vr], &[v]),
        // a CSV holds reals: take the nearest integer, not the truncation
        BaseType::Integer => s.set_integer(&[port.vr], &[v.round() as i32]),
        BaseType::Boolean => s.set_boolean(&[port.vr], &[v != 0.0]),
        BaseType::String => Ok(()),
    })
    .map_err(|m| fmu_error(unit, t, "fmi2Set", m))
}

fn get_port(prof: &mut Prof, unit: &mut Unit, port: &Port, t: f64) -> Result<f64, MasterError> {
    let s = &mut unit.slave;
    prof.time(|| match port.ty {
        BaseType::Real => {
            let mut v = [0.0];
            s.get_real(&[port.vr], &mut v).map(|_| v[0])
        }
        BaseType::Integer => {
            let mut v = [0];
            s.get_integer(&[port.vr], &mut v).map(|_| v[0] as f64)
        }
        BaseType::Boolean => {
            let mut v = [false];
            s.get_boolean(&[port.vr], &mut v)
                .map(|_| if v[0] { 1.0 } else { 0.0 })
        }
        BaseType::String => Ok(f64::NAN),
    })
    .map_err(|m| fmu_error(unit, t, "fmi2Get", m))
}

/// Distinct warnings shown on stderr per unit and run; the rest are counted and kept.
const WARNINGS_SHOWN: usize = 5;
/// Distinct warnings kept per unit and run (a unit that warns with a new text every step stays
/// bounded, and cannot crowd out another unit's warnings).
const WARNINGS_KEPT: usize = 1000;
/// Distinct texts recognised as repeats per unit, kept or not.
const WARNINGS_INDEXED: usize = 10 * WARNINGS_KEPT;

/// The warnings of one run: each distinct (unit, call, message) once, with a count.
#[derive(Debug, Default)]
pub(crate) struct Warnings {
    print: bool,
    list: Vec<Warning>,
    /// Position in `list`, or None for a warning seen but not kept.
    index: HashMap<(usize, &'static str, String), Option<usize>>,
    names: Vec<String>,
    /// Per unit: (warnings, distinct, shown); the first `WARNINGS_KEPT` distinct are in `list`.
    per_unit: Vec<(usize, usize, usize)>,
}

impl Warnings {
    pub(crate) fn new(names: Vec<String>, print: bool) -> Warnings {
        Warnings {
            print,
            per_unit: vec![(0, 0, 0); names.len()],
            names,
            ..Default::default()
        }
    }

    /// Record one; the line to show now, if any.
    pub(crate) fn note(&mut self, ui: usize, time: f64, w: SlaveWarning) -> Option<String> {
        let unit = &self.names[ui];
        let (total, distinct, shown) = &mut self.per_unit[ui];
        *total += 1;
        let key = (ui, w.call, w.message);
        if let Some(&seen) = self.index.get(&key) {
            if let Some(i) = seen {
                self.list[i].count += 1;
            }
            return None;
        }
        *distinct += 1;
        let (_, call, message) = key;
        let line = if *shown < WARNINGS_SHOWN {
            *shown += 1;
            Some(format!(
                "warning: `{unit}` at t = {time} s ({call}): {message}"
            ))
        } else if *distinct == WARNINGS_SHOWN + 1 {
            Some(format!(
                "warning: `{unit}` warns more; further warnings are not shown (the run result keeps them)"
            ))
        } else {
            None
        };
        if *distinct <= WARNINGS_KEPT {
            self.index
                .insert((ui, call, message.clone()), Some(self.list.len()));
            self.list.push(Warning {
                unit: unit.clone(),
                time,
                call,
                message,
                count: 1,
            });
        } else if *distinct <= WARNINGS_INDEXED {
            self.index.insert((ui, call, message), None);
        }
        line
    }

    /// A line per unit whose warnings were not all shown (repeats or beyond the limit).
    pub(crate) fn summary(&self) -> Vec<String> {
        self.per_unit
            .iter()
            .zip(&self.names)
            .filter(|((total, _, shown), _)| total > shown)
            .map(|((total, distinct, shown), name)| {
                format!(
                    "warning: `{name}` warned {total} times in this run ({distinct} distinct, {shown} shown)"
                )
            })
            .collect()
    }

    pub(crate) fn into_list(self) -> Vec<Warning> {
        self.list
    }
}
