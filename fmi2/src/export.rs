//! READY: the export contract below (`Model`, `StepOutcome`, `InstanceContext`, `Log`, `Level`,
//! `export_fmu!`) is stable and compiled; model crates may build against it.
//!
//! The FMI 2.0 co-simulation export runtime. A model crate implements [`Model`] and calls
//! [`export_fmu!`](crate::export_fmu); this module does everything FMI: the state machine (a
//! per-function mask of allowed states, as the Modelica Reference FMUs do), pointer and length
//! checks, GUID and fmuType checks, value-reference and NaN checks against the parsed
//! modelDescription, communication-time checks, logging by category, FMU state by `Clone`,
//! versioned serialization, and `catch_unwind` around every entry point. Each instance owns
//! everything it uses; the only global state is the count of live instances, which decides
//! whether the library's unload may free the model's process-wide memory ([`Model::unload`]).

use crate::abi::{self, *};
use crate::model_description::{BaseType, Causality, Initial, ModelDescription, Variability};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::ffi::{CStr, CString, c_char, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

/// Severity of a log message sent through [`Log`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Info,
    Warning,
    Discard,
    Error,
    Fatal,
}

/// Where a model sends log messages; the runtime routes them to the importer's logger.
pub trait Log {
    fn log(&mut self, level: Level, category: &str, message: &str);
}

/// What the runtime knows about an instance when the model is created.
#[derive(Debug, Clone, PartialEq)]
pub struct InstanceContext {
    pub instance_name: String,
    /// The unzipped `resources/` directory, when the importer gave a usable file URI.
    pub resource_dir: Option<PathBuf>,
}

/// The result of [`Model::do_step`].
#[derive(Debug, Clone, PartialEq)]
pub enum StepOutcome {
    Ok,
    /// Only part of the step was computed; the runtime reports fmi2Discard with terminated=true.
    Discard {
        reason: String,
        last_successful_time: f64,
    },
    Error(String),
    /// The model is irreparably broken: fmi2Fatal; the instance then refuses every call but
    /// fmi2FreeInstance.
    Fatal(String),
}

/// A co-simulation model. The runtime calls these only in legal states, with known value
/// references of the right type and finite Reals.
pub trait Model: Clone + Serialize + serde::de::DeserializeOwned + Send + 'static {
    /// The modelDescription.xml text (`include_str!` of `modelDescription/<Name>.xml`).
    const MODEL_DESCRIPTION: &'static str;
    /// Version of the model's serialized state layout (its serde fields). Bump it whenever
    /// the fields change: the GUID hash covers only the variable table, and a blob of another
    /// layout is then refused instead of decoding into wrong values.
    const STATE_LAYOUT_VERSION: u32;
    /// A fresh model with start values. Called by fmi2Instantiate and fmi2Reset.
    fn instantiate(ctx: &InstanceContext) -> Result<Self, String>;
    fn setup_experiment(
        &mut self,
        _start: f64,
        _stop: Option<f64>,
        _tolerance: Option<f64>,
        _log: &mut dyn Log,
    ) -> Result<(), String> {
        Ok(())
    }
    fn enter_initialization_mode(&mut self, _log: &mut dyn Log) -> Result<(), String> {
        Ok(())
    }
    fn exit_initialization_mode(&mut self, log: &mut dyn Log) -> Result<(), String>;
    fn get_real(&mut self, vr: u32) -> Result<f64, String>;
    fn set_real(&mut self, vr: u32, value: f64) -> Result<(), String>;
    fn get_integer(&mut self, _vr: u32) -> Result<i32, String> {
        Err("no Integer variables".into())
    }
    fn set_integer(&mut self, _vr: u32, _value: i32) -> Result<(), String> {
        Err("no Integer variables".into())
    }
    fn get_boolean(&mut self, _vr: u32) -> Result<bool, String> {
        Err("no Boolean variables".into())
    }
    fn set_boolean(&mut self, _vr: u32, _value: bool) -> Result<(), String> {
        Err("no Boolean variables".into())
    }
    fn get_string(&mut self, _vr: u32) -> Result<String, String> {
        Err("no String variables".into())
    }
    fn set_string(&mut self, _vr: u32, _value: &str) -> Result<(), String> {
        Err("no String variables".into())
    }
    fn do_step(&mut self, t: f64, h: f64, log: &mut dyn Log) -> StepOutcome;
    fn terminate(&mut self, _log: &mut dyn Log) -> Result<(), String> {
        Ok(())
    }
    /// Called before fmi2Reset or fmi2FreeInstance drops the model, whether fmi2Terminate
    /// ran or not (FMI 2.0.5 makes it optional), so that the model can say what is lost. It
    /// may run in Error, after a failed or panicking call; a panic in it is ignored.
    fn discard(&mut self, _log: &mut dyn Log) {}
    /// Called when the library is unloaded with no instance alive, to free what the model
    /// keeps for the whole process (tables parsed into statics): the heap keeps it after the
    /// library is gone, and tools that load and unload an FMU's library for every run (fmpy's
    /// `simulate_fmu`) would lose it each time. Not called at a process exit with instances
    /// alive, whose threads may still use it, nor in a program that links the model's crate
    /// and never instantiated it through FMI (its own tests). A panic in it is ignored. Linux
    /// only (the library's `.fini_array`, [`export_fmu!`]; the FMUs ship linux64 binaries):
    /// elsewhere the memory stays, as before.
    fn unload() {}
}

/// States of the FMI 2.0 co-simulation calling sequence, as bits for the allowed-state masks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u16)]
pub enum FmuState {
    Instantiated = 1 << 1,
    InitializationMode = 1 << 2,
    StepComplete = 1 << 3,
    StepInProgress = 1 << 4,
    StepFailed = 1 << 5,
    StepCanceled = 1 << 6,
    Terminated = 1 << 7,
    Error = 1 << 8,
    /// After fmi2Fatal: nothing but fmi2FreeInstance (which only releases memory).
    Fatal = 1 << 9,
    /// fmi2Error before Initialization Mode: as Error, but no get (nothing was computed, and a
    /// get would start the model's lazy initialization from a state that was refused).
    ErrorUninitialized = 1 << 10,
}

mod mask {
    use super::FmuState as S;
    const fn m(states: &[S]) -> u16 {
        let mut r = 0;
        let mut i = 0;
        while i < states.len() {
            r |= states[i] as u16;
            i += 1;
        }
        r
    }
    pub const ANY: u16 = m(&[
        S::Instantiated,
        S::InitializationMode,
        S::StepComplete,
        S::StepInProgress,
        S::StepFailed,
        S::StepCanceled,
        S::Terminated,
        S::Error,
        S::ErrorUninitialized,
    ]);
    pub const FREE: u16 = m(&[
        S::Instantiated,
        S::InitializationMode,
        S::StepComplete,
        S::StepFailed,
        S::StepCanceled,
        S::Terminated,
        S::Error,
        S::ErrorUninitialized,
    ]);
    /// After fmi2Fatal the importer must call nothing; freeing is still accepted so that
    /// importers which free anyway do not leak.
    pub const FREE_INSTANCE: u16 = FREE | S::Fatal as u16;
    pub const RESET: u16 = FREE;
    pub const INSTANTIATED: u16 = S::Instantiated as u16;
    pub const INIT: u16 = S::InitializationMode as u16;
    pub const TERMINATE: u16 = m(&[S::StepComplete, S::StepFailed]);
    /// In Error too: the standard allows reading values there for debugging.
    pub const GET: u16 = m(&[
        S::InitializationMode,
        S::StepComplete,
        S::StepFailed,
        S::StepCanceled,
        S::Terminated,
        S::Error,
    ]);
    pub const SET: u16 = m(&[S::Instantiated, S::InitializationMode, S::StepComplete]);
    /// The FMU-state calls in Error too: restoring a saved (or deserialized) state is the
    /// standard's way out of fmi2Error.
    pub const GET_FMU_STATE: u16 = FREE;
    pub const SET_FMU_STATE: u16 = FREE;
    pub const FREE_FMU_STATE: u16 = FREE;
    pub const SERIALIZE: u16 = FREE;
    pub const SET_INPUT_DERIVATIVES: u16 = SET;
    pub const GET_OUTPUT_DERIVATIVES: u16 = m(&[
        S::StepComplete,
        S::StepFailed,
        S::StepCanceled,
        S::Terminated,
        S::Error,
    ]);
    pub const DO_STEP: u16 = S::StepComplete as u16;
    pub const CANCEL_STEP: u16 = S::StepInProgress as u16;
    pub const STATUS: u16 = m(&[
        S::StepComplete,
        S::StepInProgress,
        S::StepFailed,
        S::Terminated,
        S::Error,
        S::ErrorUninitialized,
    ]);
}

/// Relative/absolute tolerance for communication-time comparisons: fmpy computes points as
/// `t0 + n*h`, so exact comparison fails by rounding at the last step.
const TIME_EPS: f64 = 1e-9;

fn time_close(a: f64, b: f64) -> bool {
    (a - b).abs() <= TIME_EPS * a.abs().max(b.abs()).max(1.0)
}

/// What the runtime needs of one variable.
#[derive(Debug, Clone)]
struct VarInfo {
    name: String,
    causality: Causality,
    variability: Variability,
    initial: Option<Initial>,
}

impl VarInfo {
    fn settable_in(&self, state: FmuState) -> bool {
        use Causality as C;
        if self.variability == Variability::Constant || self.causality == C::Independent {
            return false;
        }
        match state {
            // fmpy sets inputs with start values here, so they are accepted too.
            FmuState::Instantiated => {
                matches!(self.initial, Some(Initial::Exact | Initial::Approx))
                    || self.causality == C::Input
            }
            FmuState::InitializationMode => {
                self.initial == Some(Initial::Exact) || self.causality == C::Input
            }
            FmuState::StepComplete => {
                self.causality == C::Input
                    || (self.causality == C::Parameter && self.variability == Variability::Tunable)
            }
            _ => false,
        }
    }
}

/// The parsed modelDescription as the runtime uses it.
struct Description {
    guid: String,
    categories: Vec<String>,
    vars: HashMap<(BaseType, u32), Vec<VarInfo>>,
    has_co_simulation: bool,
}

impl Description {
    fn parse(xml: &str) -> Result<Self, String> {
        let md = ModelDescription::parse(xml).map_err(|e| e.to_string())?;
        let mut vars: HashMap<(BaseType, u32), Vec<VarInfo>> = HashMap::new();
        for v in md.variables() {
            vars.entry((v.base_type(), v.value_reference))
                .or_default()
                .push(VarInfo {
                    name: v.name.clone(),
                    causality: v.causality(),
                    variability: v.variability(),
                    initial: v.initial(),
                });
        }
        Ok(Description {
            guid: md.guid.clone(),
            categories: md
                .log_category_names()
                .into_iter()
                .map(String::from)
                .collect(),
            vars,
            has_co_simulation: md.co_simulation.is_some(),
        })
    }
}

const CAT_ERROR: &str = "logStatusError";
const CAT_WARNING: &str = "logStatusWarning";
const CAT_DISCARD: &str = "logStatusDiscard";
const CAT_FATAL: &str = "logStatusFatal";
const CAT_ALL: &str = "logAll";
/// Reference-FMU-style trace of the FMI calls, sent only when this category is enabled.
const CAT_CALLS: &str = "logFMICalls";

/// Routes messages to the importer's logger, by category, honouring loggingOn and
/// fmi2SetDebugLogging. Warnings and errors are always sent: the call returns that status and
/// the standard wants its reason logged.
struct Logger {
    callback: Option<Fmi2CallbackLogger>,
    env: Fmi2ComponentEnvironment,
    instance_name: CString,
    categories: Vec<String>,
    /// Per category; enabling logAll enables every category (so each flag alone decides).
    enabled: Vec<bool>,
    /// Positions of logAll and logFMICalls, looked up once (they are checked on every call).
    all_idx: Option<usize>,
    calls_idx: Option<usize>,
    /// Warnings the model logged, sent or not: a call during which the model warned returns
    /// fmi2Warning even when the importer has logging off.
    warnings: std::cell::Cell<u64>,
}

impl Logger {
    fn new(
        functions: &Fmi2CallbackFunctions,
        instance_name: &str,
        categories: Vec<String>,
    ) -> Self {
        let enabled = vec![false; categories.len()];
        let all_idx = categories.iter().position(|c| c == CAT_ALL);
        let calls_idx = categories.iter().position(|c| c == CAT_CALLS);
        Logger {
            all_idx,
            calls_idx,
            callback: functions.logger,
            env: functions.component_environment,
            instance_name: CString::new(instance_name.replace('\0', " ")).unwrap_or_default(),
            categories,
            enabled,
            warnings: std::cell::Cell::new(0),
        }
    }

    fn set_all(&mut self, on: bool) {
        self.enabled.iter_mut().for_each(|e| *e = on);
    }

    fn index(&self, category: &str) -> Option<usize> {
        self.categories.iter().position(|c| c == category)
    }

    /// fmi2SetDebugLogging with a list of categories: `on` enables exactly those (the standard:
    /// "only debug messages according to the categories"), off disables those and keeps the rest.
    fn set_listed(&mut self, on: bool, listed: &[usize]) {
        if on {
            self.set_all(false);
        }
        for &i in listed {
            if Some(i) == self.all_idx {
                self.set_all(on);
            } else {
                self.enabled[i] = on;
            }
        }
    }

    fn is_enabled(&self, category: &str) -> bool {
        self.index(category).is_some_and(|i| self.enabled[i])
    }

    /// A declared category for the message: its own, else the status category, else logAll.
    fn resolve<'a>(&'a self, level: Level, category: &'a str) -> &'a str {
        if self.index(category).is_some() {
            return category;
        }
        let status_cat = match level {
            Level::Info => CAT_ALL,
            Level::Warning => CAT_WARNING,
            Level::Discard => CAT_DISCARD,
            Level::Error => CAT_ERROR,
            Level::Fatal if self.index(CAT_FATAL).is_some() => CAT_FATAL,
            Level::Fatal => CAT_ERROR,
        };
        if self.index(status_cat).is_some() || self.categories.is_empty() {
            return status_cat;
        }
        if self.index(CAT_ALL).is_some() {
            return CAT_ALL;
        }
        &self.categories[0]
    }

    fn send(&self, level: Level, category: &str, message: &str) {
        if level == Level::Warning {
            self.warnings.set(self.warnings.get() + 1);
        }
        let Some(cb) = self.callback else { return };
        let category = self.resolve(level, category);
        // A call that returns fmi2Warning, fmi2Error or fmi2Fatal must have logged why, whatever
        // loggingOn says; info and discard messages follow the enabled categories.
        if matches!(level, Level::Info | Level::Discard) && !self.is_enabled(category) {
            return;
        }
        let status = match level {
            Level::Info => Status::Ok,
            Level::Warning => Status::Warning,
            Level::Discard => Status::Discard,
            Level::Error => Status::Error,
            Level::Fatal => Status::Fatal,
        };
        let cat = CString::new(category.replace('\0', " ")).unwrap_or_default();
        let msg = CString::new(escape_message(message)).unwrap_or_default();
        // SAFETY: the importer gave this logger for the lifetime of the instance; every string
        // is NUL-terminated and outlives the call. The message has no unescaped `%`, so the
        // importer's printf formatting reads no variadic arguments.
        unsafe {
            cb(
                self.env,
                self.instance_name.as_ptr(),
                status as c_int,
                cat.as_ptr(),
                msg.as_ptr(),
            )
        };
    }
}

impl Log for Logger {
    fn log(&mut self, level: Level, category: &str, message: &str) {
        self.send(level, category, message);
    }
}

/// Makes a pre-formatted message safe as a printf format string and as FMI variable-reference
/// syntax: `%` -> `%%`, `#` -> `##`; NULs (which C cannot carry) become spaces.
pub fn escape_message(message: &str) -> String {
    let mut out = String::with_capacity(message.len() + 8);
    for ch in message.chars() {
        match ch {
            '%' => out.push_str("%%"),
            '#' => out.push_str("##"),
            '\0' => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// Everything that a saved FMU state holds besides the model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Clock {
    state: FmuState,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    tolerance: Option<f64>,
    experiment_set_up: bool,
    last_successful_time: f64,
    terminated: bool,
}

impl Clock {
    fn enter_error(&mut self) {
        self.state = match self.state {
            FmuState::Instantiated | FmuState::ErrorUninitialized => FmuState::ErrorUninitialized,
            _ => FmuState::Error,
        };
    }

    fn new() -> Self {
        Clock {
            state: FmuState::Instantiated,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            tolerance: None,
            experiment_set_up: false,
            last_successful_time: 0.0,
            terminated: false,
        }
    }
}

const INSTANCE_MAGIC: u64 = 0x464d_4932_494e_5354; // "FMI2INST"
const STATE_MAGIC: u64 = 0x464d_4932_5354_4154; // "FMI2STAT"

/// A saved FMU state (fmi2FMUstate points to one of these).
#[derive(Clone, Serialize, Deserialize)]
struct SavedState<M> {
    #[serde(skip)]
    magic: u64,
    clock: Clock,
    model: M,
}

/// Serialized FMU state: `MAGIC | FORMAT_VERSION (u16 LE) | crc32(GUID) (u32 LE) |
/// Model::STATE_LAYOUT_VERSION (u32 LE) | payload length (u64 LE) | postcard(SavedState) |
/// crc32 of everything before (u32 LE)`. postcard writes floats as little-endian IEEE bytes,
/// so the blob is endian-stable.
const SERIAL_MAGIC: &[u8; 8] = b"RSFMI2ST";
/// 2: adds the model's state layout version.
const SERIAL_FORMAT_VERSION: u16 = 2;
const SERIAL_HEADER: usize = 8 + 2 + 4 + 4 + 8;

fn serialize_state<M: Model>(guid: &str, s: &SavedState<M>) -> Result<Vec<u8>, String> {
    let payload =
        postcard::to_allocvec(s).map_err(|e| format!("cannot serialize the model state: {e}"))?;
    let mut out = Vec::with_capacity(SERIAL_HEADER + payload.len() + 4);
    out.extend_from_slice(SERIAL_MAGIC);
    out.extend_from_slice(&SERIAL_FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(guid.as_bytes()).to_le_bytes());
    out.extend_from_slice(&M::STATE_LAYOUT_VERSION.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&payload);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

fn deserialize_state<M: Model>(guid: &str, bytes: &[u8]) -> Result<SavedState<M>, String> {
    if bytes.len() < SERIAL_HEADER + 4 || &bytes[..8] != SERIAL_MAGIC {
        return Err("the buffer is not a serialized FMU state of this runtime (bad magic)".into());
    }
    let version = u16::from_le_bytes([bytes[8], bytes[9]]);
    if version != SERIAL_FORMAT_VERSION {
        return Err(format!(
            "serialized FMU state has format version {version}, this FMU reads version {SERIAL_FORMAT_VERSION}"
        ));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 4);
    let crc = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
    if crc32fast::hash(body) != crc {
        return Err("serialized FMU state is corrupted (CRC32 mismatch)".into());
    }
    let guid_hash = u32::from_le_bytes(bytes[10..14].try_into().expect("4 bytes"));
    if guid_hash != crc32fast::hash(guid.as_bytes()) {
        return Err("serialized FMU state belongs to another FMU (GUID hash mismatch)".into());
    }
    let layout = u32::from_le_bytes(bytes[14..18].try_into().expect("4 bytes"));
    if layout != M::STATE_LAYOUT_VERSION {
        return Err(format!(
            "serialized FMU state has model state layout version {layout}, this build of the FMU has layout {}: it was saved by another version of the FMU and cannot be restored",
            M::STATE_LAYOUT_VERSION
        ));
    }
    let len = u64::from_le_bytes(bytes[18..26].try_into().expect("8 bytes"));
    if len != (body.len() - SERIAL_HEADER) as u64 {
        return Err("serialized FMU state has an inconsistent payload length".into());
    }
    let (mut s, rest): (SavedState<M>, &[u8]) =
        postcard::take_from_bytes(&body[SERIAL_HEADER..])
            .map_err(|e| format!("serialized FMU state does not decode: {e}"))?;
    if !rest.is_empty() {
        return Err("serialized FMU state has trailing bytes".into());
    }
    s.magic = STATE_MAGIC;
    Ok(s)
}

/// One FMU instance (fmi2Component points to one of these).
struct Instance<M: Model> {
    magic: u64,
    ctx: InstanceContext,
    desc: Description,
    logger: Logger,
    clock: Clock,
    model: M,
    /// Backing store for the pointers fmi2GetString hands out (valid until the next call).
    strings: Vec<CString>,
}

impl<M: Model> Instance<M> {
    fn state(&self) -> FmuState {
        self.clock.state
    }

    fn trace(&self, what: &dyn Fn() -> String) {
        let l = &self.logger;
        if l.calls_idx.is_some_and(|i| l.enabled[i]) {
            self.logger.send(Level::Info, CAT_CALLS, &what());
        }
    }

    fn var(&self, ty: BaseType, vr: u32) -> Result<&VarInfo, String> {
        self.desc
            .vars
            .get(&(ty, vr))
            .and_then(|v| v.first())
            .ok_or_else(|| format!("unknown {ty} value reference {vr}"))
    }

    fn check_settable(&self, ty: BaseType, vr: u32) -> Result<&VarInfo, String> {
        let infos = self
            .desc
            .vars
            .get(&(ty, vr))
            .ok_or_else(|| format!("unknown {ty} value reference {vr}"))?;
        let state = self.state();
        infos.iter().find(|i| i.settable_in(state)).ok_or_else(|| {
            let i = &infos[0];
            format!(
                "variable \"{}\" (causality {:?}, variability {:?}) cannot be set in state {:?}",
                i.name, i.causality, i.variability, state
            )
        })
    }
}

fn cstr<'a>(p: *const c_char, what: &str) -> Result<&'a str, String> {
    if p.is_null() {
        return Err(format!("{what} is NULL"));
    }
    // SAFETY: non-NULL and, by the FMI contract, NUL-terminated for the duration of the call.
    unsafe { CStr::from_ptr(p) }
        .to_str()
        .map_err(|_| format!("{what} is not valid UTF-8"))
}

/// A slice from a C array, refusing NULL when `n > 0` (`n == 0` with NULL is legal).
unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], String> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(format!("{what} is NULL but nvr = {n}"));
    }
    if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(format!("{what}: length {n} is impossible"));
    }
    // SAFETY: the caller guarantees `n` readable elements at `p` (FMI contract).
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> Result<&'a mut [T], String> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(format!("{what} is NULL but nvr = {n}"));
    }
    if n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(format!("{what}: length {n} is impossible"));
    }
    // SAFETY: the caller guarantees `n` writable elements at `p` (FMI contract).
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".into()
    }
}

/// The common frame of every entry point taking a component: pointer check, state mask,
/// panic catching, error logging and the move to the error state.
///
/// # Safety
/// `c` must be NULL or a pointer returned by `fmi2Instantiate` of this model type.
unsafe fn with_instance<M: Model>(
    c: Fmi2Component,
    func: &'static str,
    allowed: u16,
    body: impl FnOnce(&mut Instance<M>) -> Result<Status, String>,
) -> Fmi2Status {
    if c.is_null() {
        return Status::Error as c_int;
    }
    // SAFETY: per the FMI contract `c` came from our fmi2Instantiate; the magic check catches
    // the commonest misuse (a freed or foreign pointer) before anything else is read.
    let inst = unsafe { &mut *(c as *mut Instance<M>) };
    if inst.magic != INSTANCE_MAGIC {
        return Status::Error as c_int;
    }
    let result = catch_unwind(AssertUnwindSafe(|| {
        if inst.state() as u16 & allowed == 0 {
            let why = match inst.state() {
                FmuState::Error => {
                    " (the instance returned fmi2Error: only fmi2Reset, fmi2FreeInstance, the get, status and log functions and the FMU-state functions, fmi2SetFMUstate to restore a saved state, are allowed)"
                }
                FmuState::ErrorUninitialized => {
                    " (the instance returned fmi2Error before initialization: only fmi2Reset, fmi2FreeInstance, the status and log functions and the FMU-state functions are allowed)"
                }
                FmuState::Fatal => {
                    " (the instance returned fmi2Fatal: only fmi2FreeInstance is allowed)"
                }
                _ => "",
            };
            inst.logger.send(
                Level::Error,
                CAT_ERROR,
                &format!("{func}: Illegal call sequence.{why}"),
            );
            return Err(None::<String>);
        }
        // DoStep traces itself, with its arguments.
        if allowed != mask::DO_STEP {
            inst.trace(&|| func.to_string());
        }
        let warned = inst.logger.warnings.get();
        let status = body(inst).map_err(Some)?;
        // The model warned during an otherwise successful call: the call says so (FMI: a
        // warning is logged and returned).
        Ok(
            if status == Status::Ok && inst.logger.warnings.get() > warned {
                Status::Warning
            } else {
                status
            },
        )
    }));
    match result {
        Ok(Ok(status)) => status as c_int,
        Ok(Err(None)) => Status::Error as c_int,
        Ok(Err(Some(msg))) => {
            inst.clock.enter_error();
            inst.logger
                .send(Level::Error, CAT_ERROR, &format!("{func}: {msg}"));
            Status::Error as c_int
        }
        Err(panic) => {
            inst.clock.enter_error();
            let msg = panic_message(&*panic);
            // Logging itself could panic (a broken logger); never let that escape.
            let _ = catch_unwind(AssertUnwindSafe(|| {
                inst.logger
                    .send(Level::Error, CAT_ERROR, &format!("{func}: panic: {msg}"))
            }));
            Status::Error as c_int
        }
    }
}

/// [`Model::discard`], which may run in Error after a panic left the model inconsistent: a
/// panic there must not keep the instance from being freed or reset.
fn discard_model<M: Model>(inst: &mut Instance<M>) {
    let _ = catch_unwind(AssertUnwindSafe(|| inst.model.discard(&mut inst.logger)));
}

/// Converts a resource location URI to a directory path (`file:///a%20b`, `file:/x`,
/// `file://localhost/x/`, plain absolute paths); `None` for NULL or "".
pub fn resource_dir_from_uri(uri: Option<&str>) -> Result<Option<PathBuf>, String> {
    let Some(uri) = uri.map(str::trim).filter(|s| !s.is_empty()) else {
        return Ok(None);
    };
    if uri.starts_with('/') {
        return Ok(Some(PathBuf::from(uri)));
    }
    let url = url::Url::parse(uri).map_err(|e| format!("\"{uri}\" is not a URI: {e}"))?;
    if url.scheme() != "file" {
        return Err(format!(
            "\"{uri}\" is not a file URI; only file: resource locations are supported"
        ));
    }
    url.to_file_path()
        .map(Some)
        .map_err(|_| format!("\"{uri}\" is not a local file path"))
}

/// The runtime behind [`export_fmu!`](crate::export_fmu): one generic function per FMI symbol.
#[doc(hidden)]
pub mod ffi {
    /// Instances of this library's model being made or alive: the unload hook frees the
    /// model's process-wide memory only at zero ([`Model::unload`]).
    static LIVE: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    /// Whether fmi2Instantiate ever ran: a program that links the model's crate and uses the
    /// model directly (its tests) has LIVE at 0 while its threads may still use it at exit.
    static INSTANTIATED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

    /// The library's unload hook ([`export_fmu!`] registers it).
    pub fn unload<M: Model>() {
        use std::sync::atomic::Ordering::SeqCst;
        if INSTANTIATED.load(SeqCst) && LIVE.load(SeqCst) == 0 {
            let _ = catch_unwind(M::unload);
        }
    }

    use super::*;

    pub fn get_types_platform() -> *const c_char {
        c"default".as_ptr()
    }

    pub fn get_version() -> *const c_char {
        c"2.0".as_ptr()
    }

    /// # Safety
    /// FMI contract for fmi2Instantiate.
    pub unsafe fn instantiate<M: Model>(
        instance_name: Fmi2String,
        fmu_type: Fmi2Type,
        fmu_guid: Fmi2String,
        fmu_resource_location: Fmi2String,
        functions: *const Fmi2CallbackFunctions,
        _visible: Fmi2Boolean,
        logging_on: Fmi2Boolean,
    ) -> Fmi2Component {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-NULL; valid for this call. The struct is copied, as required.
        let functions = unsafe { *functions };
        // counted from here: the model may load its tables below
        INSTANTIATED.store(true, std::sync::atomic::Ordering::SeqCst);
        LIVE.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        let r = catch_unwind(AssertUnwindSafe(|| {
            let name = cstr(instance_name, "instanceName").unwrap_or("");
            let early = Logger::new(&functions, if name.is_empty() { "?" } else { name }, vec![]);
            let fail = |msg: String| {
                early.send(Level::Error, CAT_ERROR, &format!("fmi2Instantiate: {msg}"));
                std::ptr::null_mut()
            };
            if name.is_empty() {
                return fail("instanceName is NULL or empty".into());
            }
            let desc = match Description::parse(M::MODEL_DESCRIPTION) {
                Ok(d) => d,
                Err(e) => return fail(format!("embedded modelDescription: {e}")),
            };
            match abi::FmuType::try_from(fmu_type) {
                Ok(abi::FmuType::CoSimulation) if desc.has_co_simulation => {}
                Ok(abi::FmuType::CoSimulation) => {
                    return fail("this FMU does not support Co-Simulation".into());
                }
                Ok(abi::FmuType::ModelExchange) => {
                    return fail(
                        "this FMU supports Co-Simulation only, fmi2ModelExchange was requested"
                            .into(),
                    );
                }
                Err(v) => return fail(format!("fmuType {v} is not a valid fmi2Type")),
            }
            let guid = match cstr(fmu_guid, "fmuGUID") {
                Ok(g) => g,
                Err(e) => return fail(e),
            };
            if guid != desc.guid {
                return fail(format!(
                    "GUID mismatch: the importer passed \"{guid}\", this FMU is \"{}\"",
                    desc.guid
                ));
            }
            let mut logger = Logger::new(&functions, name, desc.categories.clone());
            logger.set_all(logging_on != 0);
            let location = if fmu_resource_location.is_null() {
                None
            } else {
                match cstr(fmu_resource_location, "fmuResourceLocation") {
                    Ok(s) => Some(s),
                    Err(e) => return fail(e),
                }
            };
            let resource_dir = match resource_dir_from_uri(location) {
                Ok(d) => d,
                Err(e) => {
                    logger.send(
                        Level::Warning,
                        CAT_WARNING,
                        &format!("fmi2Instantiate: fmuResourceLocation ignored: {e}"),
                    );
                    None
                }
            };
            let ctx = InstanceContext {
                instance_name: name.to_string(),
                resource_dir,
            };
            let model = match M::instantiate(&ctx) {
                Ok(m) => m,
                Err(e) => return fail(e),
            };
            let inst = Box::new(Instance {
                magic: INSTANCE_MAGIC,
                ctx,
                desc,
                logger,
                clock: Clock::new(),
                model,
                strings: Vec::new(),
            });
            Box::into_raw(inst) as Fmi2Component
        }));
        if !matches!(r, Ok(p) if !p.is_null()) {
            LIVE.fetch_sub(1, std::sync::atomic::Ordering::SeqCst);
        }
        match r {
            Ok(p) => p,
            Err(panic) => {
                let msg = panic_message(&*panic);
                let _ = catch_unwind(AssertUnwindSafe(|| {
                    Logger::new(&functions, "?", vec![]).send(
                        Level::Error,
                        CAT_ERROR,
                        &format!("fmi2Instantiate: panic: {msg}"),
                    )
                }));
                std::ptr::null_mut()
            }
        }
    }

    /// # Safety
    /// `c` is NULL or from fmi2Instantiate of `M`, not yet freed.
    pub unsafe fn free_instance<M: Model>(c: Fmi2Component) {
        if c.is_null() {
            return;
        }
        let mut ok = false;
        // SAFETY: as above.
        unsafe {
            with_instance::<M>(c, "fmi2FreeInstance", mask::FREE_INSTANCE, |inst| {
                ok = true;
                // After fmi2Fatal nothing of the model may run.
                if inst.state() != FmuState::Fatal {
                    discard_model(inst);
                }
                Ok(Status::Ok)
            })
        };
        if ok {
            // SAFETY: `c` is our Box and the importer promises not to use it again.
            let _ = catch_unwind(|| unsafe {
                let mut b = Box::from_raw(c as *mut Instance<M>);
                b.magic = 0;
                drop(b);
            });
            LIVE.fetch_sub(1, std::sync::atomic::Ordering::SeqCst);
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn set_debug_logging<M: Model>(
        c: Fmi2Component,
        logging_on: Fmi2Boolean,
        n: usize,
        categories: *const Fmi2String,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2SetDebugLogging", mask::ANY, |inst| {
                let cats = slice(categories, n, "categories")?;
                let on = logging_on != 0;
                if cats.is_empty() {
                    inst.logger.set_all(on);
                    return Ok(Status::Ok);
                }
                let mut idx = Vec::with_capacity(cats.len());
                let mut unknown = Vec::new();
                for &p in cats {
                    let name = cstr(p, "category")?;
                    match inst.logger.index(name) {
                        Some(i) => idx.push(i),
                        None => unknown.push(name),
                    }
                }
                // Only undeclared names: the settings stay as they were.
                if !idx.is_empty() {
                    inst.logger.set_listed(on, &idx);
                }
                // An unknown category is the importer's slip, not a reason to lose the instance.
                if !unknown.is_empty() {
                    inst.logger.send(
                        Level::Warning,
                        CAT_WARNING,
                        &format!(
                            "fmi2SetDebugLogging: ignoring undeclared log categories {}; declared: {}",
                            unknown.join(", "),
                            inst.logger.categories.join(", ")
                        ),
                    );
                    return Ok(Status::Warning);
                }
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn setup_experiment<M: Model>(
        c: Fmi2Component,
        tolerance_defined: Fmi2Boolean,
        tolerance: Fmi2Real,
        start_time: Fmi2Real,
        stop_time_defined: Fmi2Boolean,
        stop_time: Fmi2Real,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2SetupExperiment", mask::INSTANTIATED, |inst| {
                if !start_time.is_finite() {
                    return Err(format!("startTime {start_time} is not finite"));
                }
                let stop = (stop_time_defined != 0).then_some(stop_time);
                if let Some(s) = stop
                    && (!s.is_finite() || s < start_time)
                {
                    return Err(format!(
                        "stopTime {s} is not a finite time after startTime {start_time}"
                    ));
                }
                let tol = (tolerance_defined != 0).then_some(tolerance);
                if let Some(t) = tol
                    && !(t.is_finite() && t > 0.0)
                {
                    return Err(format!("tolerance {t} is not a positive finite number"));
                }
                inst.model
                    .setup_experiment(start_time, stop, tol, &mut inst.logger)?;
                let c = &mut inst.clock;
                c.start_time = start_time;
                c.time = start_time;
                c.last_successful_time = start_time;
                c.stop_time = stop;
                c.tolerance = tol;
                c.experiment_set_up = true;
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn enter_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
        unsafe {
            with_instance::<M>(
                c,
                "fmi2EnterInitializationMode",
                mask::INSTANTIATED,
                |inst| {
                    if !inst.clock.experiment_set_up {
                        // The standard requires SetupExperiment first; tools that skip it get t0 = 0.
                        inst.logger.send(
                        Level::Warning,
                        CAT_WARNING,
                        "fmi2EnterInitializationMode: fmi2SetupExperiment was not called; using startTime = 0",
                    );
                        inst.model
                            .setup_experiment(0.0, None, None, &mut inst.logger)?;
                        inst.clock.experiment_set_up = true;
                    }
                    inst.model.enter_initialization_mode(&mut inst.logger)?;
                    inst.clock.state = FmuState::InitializationMode;
                    Ok(Status::Ok)
                },
            )
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn exit_initialization_mode<M: Model>(c: Fmi2Component) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2ExitInitializationMode", mask::INIT, |inst| {
                inst.model.exit_initialization_mode(&mut inst.logger)?;
                inst.clock.state = FmuState::StepComplete;
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn terminate<M: Model>(c: Fmi2Component) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2Terminate", mask::TERMINATE, |inst| {
                let warned = inst.logger.warnings.get();
                inst.model.terminate(&mut inst.logger)?;
                inst.clock.state = FmuState::Terminated;
                Ok(if inst.logger.warnings.get() > warned {
                    Status::Warning
                } else {
                    Status::Ok
                })
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn reset<M: Model>(c: Fmi2Component) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2Reset", mask::RESET, |inst| {
                discard_model(inst);
                inst.model = M::instantiate(&inst.ctx)?;
                inst.clock = Clock::new();
                inst.strings.clear();
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn get_real<M: Model>(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *mut Fmi2Real,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2GetReal", mask::GET, |inst| {
                let vrs = slice(vr, nvr, "vr")?;
                let out = slice_mut(value, nvr, "value")?;
                for (&r, o) in vrs.iter().zip(out.iter_mut()) {
                    // The independent variable is the runtime's clock, not the model's business.
                    if inst.var(BaseType::Real, r)?.causality == Causality::Independent {
                        *o = inst.clock.time;
                        continue;
                    }
                    let x = inst.model.get_real(r)?;
                    if !x.is_finite() {
                        let name = &inst.var(BaseType::Real, r)?.name;
                        return Err(format!("the model computed {x} for \"{name}\""));
                    }
                    *o = x;
                }
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn get_integer<M: Model>(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *mut Fmi2Integer,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2GetInteger", mask::GET, |inst| {
                let vrs = slice(vr, nvr, "vr")?;
                let out = slice_mut(value, nvr, "value")?;
                for (&r, o) in vrs.iter().zip(out.iter_mut()) {
                    inst.var(BaseType::Integer, r)?;
                    *o = inst.model.get_integer(r)?;
                }
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn get_boolean<M: Model>(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *mut Fmi2Boolean,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2GetBoolean", mask::GET, |inst| {
                let vrs = slice(vr, nvr, "vr")?;
                let out = slice_mut(value, nvr, "value")?;
                for (&r, o) in vrs.iter().zip(out.iter_mut()) {
                    inst.var(BaseType::Boolean, r)?;
                    *o = if inst.model.get_boolean(r)? {
                        FMI2_TRUE
                    } else {
                        FMI2_FALSE
                    };
                }
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn get_string<M: Model>(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *mut Fmi2String,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2GetString", mask::GET, |inst| {
                let vrs = slice(vr, nvr, "vr")?;
                let out = slice_mut(value, nvr, "value")?;
                let mut strings = Vec::with_capacity(nvr);
                for &r in vrs {
                    inst.var(BaseType::String, r)?;
                    let s = inst.model.get_string(r)?;
                    strings.push(
                        CString::new(s)
                            .map_err(|_| format!("String value reference {r} contains NUL"))?,
                    );
                }
                for (o, s) in out.iter_mut().zip(&strings) {
                    *o = s.as_ptr();
                }
                inst.strings = strings;
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn set_real<M: Model>(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *const Fmi2Real,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2SetReal", mask::SET, |inst| {
                let vrs = slice(vr, nvr, "vr")?;
                let vals = slice(value, nvr, "value")?;
                // Validate everything first so a refused call changes nothing.
                for (&r, &x) in vrs.iter().zip(vals) {
                    let info = inst.check_settable(BaseType::Real, r)?;
                    if !x.is_finite() {
                        return Err(format!("refusing {x} for \"{}\"", info.name));
                    }
                }
                for (&r, &x) in vrs.iter().zip(vals) {
                    inst.model.set_real(r, x)?;
                }
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn set_integer<M: Model>(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *const Fmi2Integer,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2SetInteger", mask::SET, |inst| {
                let vrs = slice(vr, nvr, "vr")?;
                let vals = slice(value, nvr, "value")?;
                for &r in vrs {
                    inst.check_settable(BaseType::Integer, r)?;
                }
                for (&r, &x) in vrs.iter().zip(vals) {
                    inst.model.set_integer(r, x)?;
                }
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn set_boolean<M: Model>(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *const Fmi2Boolean,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2SetBoolean", mask::SET, |inst| {
                let vrs = slice(vr, nvr, "vr")?;
                let vals = slice(value, nvr, "value")?;
                for &r in vrs {
                    inst.check_settable(BaseType::Boolean, r)?;
                }
                for (&r, &x) in vrs.iter().zip(vals) {
                    inst.model.set_boolean(r, x != 0)?;
                }
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn set_string<M: Model>(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *const Fmi2String,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2SetString", mask::SET, |inst| {
                let vrs = slice(vr, nvr, "vr")?;
                let vals = slice(value, nvr, "value")?;
                let mut strs = Vec::with_capacity(nvr);
                for (&r, &p) in vrs.iter().zip(vals) {
                    inst.check_settable(BaseType::String, r)?;
                    strs.push(cstr(p, "value")?);
                }
                for (&r, s) in vrs.iter().zip(strs) {
                    inst.model.set_string(r, s)?;
                }
                Ok(Status::Ok)
            })
        }
    }

    fn saved<M: Model>(inst: &Instance<M>) -> SavedState<M> {
        SavedState {
            magic: STATE_MAGIC,
            clock: inst.clock,
            model: inst.model.clone(),
        }
    }

    /// # Safety
    /// `s` is NULL or from this runtime for model `M`.
    unsafe fn state_ref<'a, M: Model>(s: Fmi2FmuState) -> Result<&'a mut SavedState<M>, String> {
        if s.is_null() {
            return Err("FMUstate is NULL".into());
        }
        // SAFETY: FMI contract; the magic check catches foreign or freed pointers.
        let st = unsafe { &mut *(s as *mut SavedState<M>) };
        if st.magic != STATE_MAGIC {
            return Err("FMUstate was not created by this FMU or was already freed".into());
        }
        Ok(st)
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn get_fmu_state<M: Model>(
        c: Fmi2Component,
        state: *mut Fmi2FmuState,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2GetFMUstate", mask::GET_FMU_STATE, |inst| {
                if state.is_null() {
                    return Err("FMUstate pointer is NULL".into());
                }
                if (*state).is_null() {
                    *state = Box::into_raw(Box::new(saved(inst))) as Fmi2FmuState;
                } else {
                    *state_ref::<M>(*state)? = saved(inst);
                }
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn set_fmu_state<M: Model>(c: Fmi2Component, state: Fmi2FmuState) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2SetFMUstate", mask::SET_FMU_STATE, |inst| {
                let st = state_ref::<M>(state)?;
                inst.clock = st.clock;
                inst.model = st.model.clone();
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn free_fmu_state<M: Model>(
        c: Fmi2Component,
        state: *mut Fmi2FmuState,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2FreeFMUstate", mask::FREE_FMU_STATE, |_| {
                if state.is_null() || (*state).is_null() {
                    return Ok(Status::Ok);
                }
                state_ref::<M>(*state)?;
                let mut b = Box::from_raw(*state as *mut SavedState<M>);
                b.magic = 0;
                drop(b);
                *state = std::ptr::null_mut();
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn serialized_fmu_state_size<M: Model>(
        c: Fmi2Component,
        state: Fmi2FmuState,
        size: *mut usize,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2SerializedFMUstateSize", mask::SERIALIZE, |inst| {
                if size.is_null() {
                    return Err("size pointer is NULL".into());
                }
                let st = state_ref::<M>(state)?;
                *size = serialize_state(&inst.desc.guid, st)?.len();
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn serialize_fmu_state<M: Model>(
        c: Fmi2Component,
        state: Fmi2FmuState,
        buffer: *mut Fmi2Byte,
        size: usize,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2SerializeFMUstate", mask::SERIALIZE, |inst| {
                let st = state_ref::<M>(state)?;
                let bytes = serialize_state(&inst.desc.guid, st)?;
                if size < bytes.len() {
                    return Err(format!(
                        "buffer of {size} bytes is too small, {} needed (fmi2SerializedFMUstateSize)",
                        bytes.len()
                    ));
                }
                let out = slice_mut(buffer as *mut u8, bytes.len(), "serializedState")?;
                out.copy_from_slice(&bytes);
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn de_serialize_fmu_state<M: Model>(
        c: Fmi2Component,
        buffer: *const Fmi2Byte,
        size: usize,
        state: *mut Fmi2FmuState,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2DeSerializeFMUstate", mask::SERIALIZE, |inst| {
                if state.is_null() {
                    return Err("FMUstate pointer is NULL".into());
                }
                let bytes = slice(buffer as *const u8, size, "serializedState")?;
                let st = deserialize_state::<M>(&inst.desc.guid, bytes)?;
                if (*state).is_null() {
                    *state = Box::into_raw(Box::new(st)) as Fmi2FmuState;
                } else {
                    *state_ref::<M>(*state)? = st;
                }
                Ok(Status::Ok)
            })
        }
    }

    /// An optional function this FMU does not provide: fmi2Error with a message, but the
    /// instance stays usable (the standard requires the symbol, not the capability).
    fn unsupported<M: Model>(inst: &Instance<M>, func: &str, what: &str) -> Result<Status, String> {
        inst.logger.send(
            Level::Error,
            CAT_ERROR,
            &format!(
                "{func}: {what} is not supported by this FMU (see its modelDescription capability flags); the instance is unchanged"
            ),
        );
        Ok(Status::Error)
    }

    /// # Safety
    /// FMI contract.
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn get_directional_derivative<M: Model>(
        c: Fmi2Component,
        _vu: *const Fmi2ValueReference,
        _nu: usize,
        _vk: *const Fmi2ValueReference,
        _nk: usize,
        _dvk: *const Fmi2Real,
        _dvu: *mut Fmi2Real,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2GetDirectionalDerivative", mask::GET, |inst| {
                unsupported(
                    inst,
                    "fmi2GetDirectionalDerivative",
                    "directional derivatives (providesDirectionalDerivative=false)",
                )
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn set_real_input_derivatives<M: Model>(
        c: Fmi2Component,
        _vr: *const Fmi2ValueReference,
        _nvr: usize,
        _order: *const Fmi2Integer,
        _value: *const Fmi2Real,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(
                c,
                "fmi2SetRealInputDerivatives",
                mask::SET_INPUT_DERIVATIVES,
                |inst| {
                    unsupported(
                        inst,
                        "fmi2SetRealInputDerivatives",
                        "input derivatives (canInterpolateInputs=false)",
                    )
                },
            )
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn get_real_output_derivatives<M: Model>(
        c: Fmi2Component,
        _vr: *const Fmi2ValueReference,
        _nvr: usize,
        _order: *const Fmi2Integer,
        _value: *mut Fmi2Real,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(
                c,
                "fmi2GetRealOutputDerivatives",
                mask::GET_OUTPUT_DERIVATIVES,
                |inst| {
                    unsupported(
                        inst,
                        "fmi2GetRealOutputDerivatives",
                        "output derivatives (maxOutputDerivativeOrder=0)",
                    )
                },
            )
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn do_step<M: Model>(
        c: Fmi2Component,
        tc: Fmi2Real,
        h: Fmi2Real,
        _no_set_prior: Fmi2Boolean,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2DoStep", mask::DO_STEP, |inst| {
                // Traced first, so that a refused step is in the trace too.
                inst.trace(&|| format!("fmi2DoStep(tc={tc}, h={h})"));
                if !tc.is_finite() || !h.is_finite() || h <= 0.0 {
                    return Err(format!(
                        "currentCommunicationPoint {tc} and communicationStepSize {h} must be finite with h > 0"
                    ));
                }
                if !time_close(tc, inst.clock.time) {
                    return Err(format!(
                        "currentCommunicationPoint {tc} does not match the FMU time {}",
                        inst.clock.time
                    ));
                }
                let t_end = tc + h;
                // Found by fmi2-fuzz: two steps of 1e308 s made the FMU time infinite.
                if !t_end.is_finite() {
                    return Err(format!(
                        "currentCommunicationPoint {tc} + communicationStepSize {h} is not a finite time"
                    ));
                }
                if let Some(stop) = inst.clock.stop_time
                    && t_end > stop
                    && !time_close(t_end, stop)
                {
                    return Err(format!(
                        "currentCommunicationPoint + communicationStepSize = {t_end} is past stopTime {stop}"
                    ));
                }
                match inst.model.do_step(tc, h, &mut inst.logger) {
                    StepOutcome::Ok => {
                        inst.clock.time = t_end;
                        inst.clock.last_successful_time = t_end;
                        Ok(Status::Ok)
                    }
                    StepOutcome::Discard {
                        reason,
                        last_successful_time,
                    } => {
                        if !(last_successful_time >= tc && last_successful_time <= t_end) {
                            return Err(format!(
                                "the model discarded the step with last_successful_time {last_successful_time} outside [{tc}, {t_end}]"
                            ));
                        }
                        inst.logger.send(
                            Level::Discard,
                            CAT_DISCARD,
                            &format!(
                                "fmi2DoStep: step discarded at t = {last_successful_time}: {reason}"
                            ),
                        );
                        inst.clock.time = last_successful_time;
                        inst.clock.last_successful_time = last_successful_time;
                        inst.clock.terminated = true;
                        inst.clock.state = FmuState::StepFailed;
                        Ok(Status::Discard)
                    }
                    StepOutcome::Error(e) => Err(e),
                    StepOutcome::Fatal(e) => {
                        inst.clock.state = FmuState::Fatal;
                        inst.logger
                            .send(Level::Fatal, CAT_FATAL, &format!("fmi2DoStep: {e}"));
                        Ok(Status::Fatal)
                    }
                }
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn cancel_step<M: Model>(c: Fmi2Component) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, "fmi2CancelStep", mask::CANCEL_STEP, |inst| {
                unsupported(inst, "fmi2CancelStep", "cancelling (DoStep is synchronous)")
            })
        }
    }

    fn status_kind(s: Fmi2StatusKind) -> Result<StatusKind, String> {
        StatusKind::try_from(s).map_err(|v| format!("{v} is not a valid fmi2StatusKind"))
    }

    fn not_available<M: Model>(inst: &Instance<M>, func: &str, kind: StatusKind) -> Status {
        inst.logger.send(
            Level::Discard,
            CAT_DISCARD,
            &format!("{func}: status kind {kind:?} is not available from this FMU"),
        );
        Status::Discard
    }

    /// One fmi2Get*Status: the status kind `answers` is given by `read`, every other kind is
    /// not available (fmi2Discard with a message).
    unsafe fn status_query<M: Model, T>(
        c: Fmi2Component,
        func: &'static str,
        s: Fmi2StatusKind,
        value: *mut T,
        answers: Option<StatusKind>,
        read: fn(&Instance<M>) -> T,
    ) -> Fmi2Status {
        unsafe {
            with_instance::<M>(c, func, mask::STATUS, |inst| {
                let kind = status_kind(s)?;
                if Some(kind) != answers {
                    return Ok(not_available(inst, func, kind));
                }
                if value.is_null() {
                    return Err("value pointer is NULL".into());
                }
                *value = read(inst);
                Ok(Status::Ok)
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn get_status<M: Model>(
        c: Fmi2Component,
        s: Fmi2StatusKind,
        value: *mut Fmi2Status,
    ) -> Fmi2Status {
        unsafe { status_query::<M, _>(c, "fmi2GetStatus", s, value, None, |_| 0) }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn get_real_status<M: Model>(
        c: Fmi2Component,
        s: Fmi2StatusKind,
        value: *mut Fmi2Real,
    ) -> Fmi2Status {
        let kind = Some(StatusKind::LastSuccessfulTime);
        unsafe {
            status_query::<M, _>(c, "fmi2GetRealStatus", s, value, kind, |inst| {
                inst.clock.last_successful_time
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn get_integer_status<M: Model>(
        c: Fmi2Component,
        s: Fmi2StatusKind,
        value: *mut Fmi2Integer,
    ) -> Fmi2Status {
        unsafe { status_query::<M, _>(c, "fmi2GetIntegerStatus", s, value, None, |_| 0) }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn get_boolean_status<M: Model>(
        c: Fmi2Component,
        s: Fmi2StatusKind,
        value: *mut Fmi2Boolean,
    ) -> Fmi2Status {
        let kind = Some(StatusKind::Terminated);
        unsafe {
            status_query::<M, _>(c, "fmi2GetBooleanStatus", s, value, kind, |inst| {
                if inst.clock.terminated {
                    FMI2_TRUE
                } else {
                    FMI2_FALSE
                }
            })
        }
    }

    /// # Safety
    /// FMI contract.
    pub unsafe fn get_string_status<M: Model>(
        c: Fmi2Component,
        s: Fmi2StatusKind,
        value: *mut Fmi2String,
    ) -> Fmi2Status {
        unsafe {
            status_query::<M, _>(c, "fmi2GetStringStatus", s, value, None, |_| {
                std::ptr::null()
            })
        }
    }
}

/// Exports the 34 FMI 2.0 co-simulation functions for a [`Model`] type, with compile-time
/// checks that each has the standard's signature. Use once per cdylib.
#[macro_export]
macro_rules! export_fmu {
    ($model:ty) => {
        const _: () = {
            use $crate::abi::*;
            use $crate::export::ffi;

            // Run at dlclose (and at process exit): see `Model::unload`.
            #[cfg(target_os = "linux")]
            extern "C" fn fmi2_model_unload() {
                ffi::unload::<$model>();
            }
            #[cfg(target_os = "linux")]
            #[used]
            #[unsafe(link_section = ".fini_array")]
            static FMI2_MODEL_UNLOAD: extern "C" fn() = fmi2_model_unload;

            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const ::std::ffi::c_char {
                ffi::get_types_platform()
            }
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetVersion() -> *const ::std::ffi::c_char {
                ffi::get_version()
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: Fmi2Component,
                on: Fmi2Boolean,
                n: usize,
                cats: *const Fmi2String,
            ) -> Fmi2Status {
                unsafe { ffi::set_debug_logging::<$model>(c, on, n, cats) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: Fmi2String,
                ty: Fmi2Type,
                guid: Fmi2String,
                res: Fmi2String,
                f: *const Fmi2CallbackFunctions,
                visible: Fmi2Boolean,
                logging_on: Fmi2Boolean,
            ) -> Fmi2Component {
                unsafe { ffi::instantiate::<$model>(name, ty, guid, res, f, visible, logging_on) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
                unsafe { ffi::free_instance::<$model>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: Fmi2Component,
                td: Fmi2Boolean,
                tol: Fmi2Real,
                t0: Fmi2Real,
                sd: Fmi2Boolean,
                stop: Fmi2Real,
            ) -> Fmi2Status {
                unsafe { ffi::setup_experiment::<$model>(c, td, tol, t0, sd, stop) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
                unsafe { ffi::enter_initialization_mode::<$model>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
                unsafe { ffi::exit_initialization_mode::<$model>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
                unsafe { ffi::terminate::<$model>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
                unsafe { ffi::reset::<$model>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *mut Fmi2Real,
            ) -> Fmi2Status {
                unsafe { ffi::get_real::<$model>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *mut Fmi2Integer,
            ) -> Fmi2Status {
                unsafe { ffi::get_integer::<$model>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { ffi::get_boolean::<$model>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *mut Fmi2String,
            ) -> Fmi2Status {
                unsafe { ffi::get_string::<$model>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *const Fmi2Real,
            ) -> Fmi2Status {
                unsafe { ffi::set_real::<$model>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *const Fmi2Integer,
            ) -> Fmi2Status {
                unsafe { ffi::set_integer::<$model>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *const Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { ffi::set_boolean::<$model>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *const Fmi2String,
            ) -> Fmi2Status {
                unsafe { ffi::set_string::<$model>(c, vr, n, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: Fmi2Component,
                s: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { ffi::get_fmu_state::<$model>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: Fmi2Component,
                s: Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { ffi::set_fmu_state::<$model>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: Fmi2Component,
                s: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { ffi::free_fmu_state::<$model>(c, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: Fmi2Component,
                s: Fmi2FmuState,
                size: *mut usize,
            ) -> Fmi2Status {
                unsafe { ffi::serialized_fmu_state_size::<$model>(c, s, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: Fmi2Component,
                s: Fmi2FmuState,
                buf: *mut Fmi2Byte,
                size: usize,
            ) -> Fmi2Status {
                unsafe { ffi::serialize_fmu_state::<$model>(c, s, buf, size) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: Fmi2Component,
                buf: *const Fmi2Byte,
                size: usize,
                s: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { ffi::de_serialize_fmu_state::<$model>(c, buf, size, s) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: Fmi2Component,
                vu: *const Fmi2ValueReference,
                nu: usize,
                vk: *const Fmi2ValueReference,
                nk: usize,
                dvk: *const Fmi2Real,
                dvu: *mut Fmi2Real,
            ) -> Fmi2Status {
                unsafe { ffi::get_directional_derivative::<$model>(c, vu, nu, vk, nk, dvk, dvu) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                order: *const Fmi2Integer,
                v: *const Fmi2Real,
            ) -> Fmi2Status {
                unsafe { ffi::set_real_input_derivatives::<$model>(c, vr, n, order, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                order: *const Fmi2Integer,
                v: *mut Fmi2Real,
            ) -> Fmi2Status {
                unsafe { ffi::get_real_output_derivatives::<$model>(c, vr, n, order, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DoStep(
                c: Fmi2Component,
                tc: Fmi2Real,
                h: Fmi2Real,
                no_prior: Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { ffi::do_step::<$model>(c, tc, h, no_prior) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
                unsafe { ffi::cancel_step::<$model>(c) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: Fmi2Component,
                s: Fmi2StatusKind,
                v: *mut Fmi2Status,
            ) -> Fmi2Status {
                unsafe { ffi::get_status::<$model>(c, s, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: Fmi2Component,
                s: Fmi2StatusKind,
                v: *mut Fmi2Real,
            ) -> Fmi2Status {
                unsafe { ffi::get_real_status::<$model>(c, s, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: Fmi2Component,
                s: Fmi2StatusKind,
                v: *mut Fmi2Integer,
            ) -> Fmi2Status {
                unsafe { ffi::get_integer_status::<$model>(c, s, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: Fmi2Component,
                s: Fmi2StatusKind,
                v: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { ffi::get_boolean_status::<$model>(c, s, v) }
            }
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: Fmi2Component,
                s: Fmi2StatusKind,
                v: *mut Fmi2String,
            ) -> Fmi2Status {
                unsafe { ffi::get_string_status::<$model>(c, s, v) }
            }

            // Every exported symbol has exactly the standard's signature.
            const _: Fmi2GetTypesPlatformFn = fmi2GetTypesPlatform;
            const _: Fmi2GetVersionFn = fmi2GetVersion;
            const _: Fmi2SetDebugLoggingFn = fmi2SetDebugLogging;
            const _: Fmi2InstantiateFn = fmi2Instantiate;
            const _: Fmi2FreeInstanceFn = fmi2FreeInstance;
            const _: Fmi2SetupExperimentFn = fmi2SetupExperiment;
            const _: Fmi2EnterInitializationModeFn = fmi2EnterInitializationMode;
            const _: Fmi2ExitInitializationModeFn = fmi2ExitInitializationMode;
            const _: Fmi2TerminateFn = fmi2Terminate;
            const _: Fmi2ResetFn = fmi2Reset;
            const _: Fmi2GetRealFn = fmi2GetReal;
            const _: Fmi2GetIntegerFn = fmi2GetInteger;
            const _: Fmi2GetBooleanFn = fmi2GetBoolean;
            const _: Fmi2GetStringFn = fmi2GetString;
            const _: Fmi2SetRealFn = fmi2SetReal;
            const _: Fmi2SetIntegerFn = fmi2SetInteger;
            const _: Fmi2SetBooleanFn = fmi2SetBoolean;
            const _: Fmi2SetStringFn = fmi2SetString;
            const _: Fmi2GetFmuStateFn = fmi2GetFMUstate;
            const _: Fmi2SetFmuStateFn = fmi2SetFMUstate;
            const _: Fmi2FreeFmuStateFn = fmi2FreeFMUstate;
            const _: Fmi2SerializedFmuStateSizeFn = fmi2SerializedFMUstateSize;
            const _: Fmi2SerializeFmuStateFn = fmi2SerializeFMUstate;
            const _: Fmi2DeSerializeFmuStateFn = fmi2DeSerializeFMUstate;
            const _: Fmi2GetDirectionalDerivativeFn = fmi2GetDirectionalDerivative;
            const _: Fmi2SetRealInputDerivativesFn = fmi2SetRealInputDerivatives;
            const _: Fmi2GetRealOutputDerivativesFn = fmi2GetRealOutputDerivatives;
            const _: Fmi2DoStepFn = fmi2DoStep;
            const _: Fmi2CancelStepFn = fmi2CancelStep;
            const _: Fmi2GetStatusFn = fmi2GetStatus;
            const _: Fmi2GetRealStatusFn = fmi2GetRealStatus;
            const _: Fmi2GetIntegerStatusFn = fmi2GetIntegerStatus;
            const _: Fmi2GetBooleanStatusFn = fmi2GetBooleanStatus;
            const _: Fmi2GetStringStatusFn = fmi2GetStringStatus;
        };
    };
}
