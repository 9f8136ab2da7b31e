//! The FMI 2.0 co-simulation importer: open an `.fmu`, load its binary, drive instances through
//! a typed API in which every non-OK status is a Rust `Err` carrying the function name, the
//! status and the log messages the FMU sent during the call.
//!
//! Archives are read with the `zip` crate and unpacked into a `tempfile::TempDir` after every
//! entry has been checked (no absolute paths, no `..`, no symlinks), so a hostile archive writes
//! nothing at all. Binaries are loaded with `libloading`; the `Library` lives in an `Arc` shared by
//! the [`Fmu`] and all its instances, so it is unloaded only after the last instance is freed.
//! The logger is a small C shim (csrc/logger.c) because stable Rust cannot define C-variadic
//! functions.

use crate::abi::{self, *};
use crate::model_description::ModelDescription;
use std::collections::VecDeque;
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::fmt;
use std::io::Read;
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// One message an FMU sent to the logger.
#[derive(Debug, Clone, PartialEq)]
pub struct LogMessage {
    /// The fmi2Status the FMU attached; `Err(raw)` if it was out of range.
    pub status: Result<Status, c_int>,
    pub category: String,
    pub message: String,
}

impl fmt::Display for LogMessage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.status {
            Ok(s) => write!(f, "[{s}] [{}] {}", self.category, self.message),
            Err(v) => write!(f, "[status {v}] [{}] {}", self.category, self.message),
        }
    }
}

/// Everything that can go wrong when importing or driving an FMU.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// The archive, modelDescription or binary was refused. One line.
    Open(String),
    /// An FMI function returned a status other than fmi2OK / fmi2Warning (or Discard where
    /// Discard is a result, as in DoStep).
    Call {
        function: &'static str,
        status: Result<Status, c_int>,
        messages: Vec<LogMessage>,
    },
    /// The caller misused the API (length mismatch, NUL in a string, a state of another
    /// instance, calls after fmi2Fatal).
    Usage(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Open(m) | Error::Usage(m) => f.write_str(m),
            Error::Call {
                function,
                status,
                messages,
            } => {
                match status {
                    Ok(s) => write!(f, "{function} returned {s}")?,
                    Err(v) => write!(f, "{function} returned the invalid status {v}")?,
                }
                if !messages.is_empty() {
                    let texts: Vec<&str> = messages.iter().map(|m| m.message.as_str()).collect();
                    write!(f, ": {}", texts.join(" | "))?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for Error {}

impl Error {
    /// The status of a failed call, if this is one.
    pub fn status(&self) -> Option<Status> {
        match self {
            Error::Call { status, .. } => status.ok(),
            _ => None,
        }
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The result of a successful (OK, Warning or Discard) fmi2DoStep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepStatus {
    Ok,
    Warning,
    /// Only part of the step was computed; queried from fmi2GetBooleanStatus(fmi2Terminated)
    /// and fmi2GetRealStatus(fmi2LastSuccessfulTime).
    Discard {
        terminated: bool,
        last_successful_time: f64,
    },
}

/// Largest total uncompressed size accepted when unpacking (a zip-bomb guard).
const MAX_UNPACKED_BYTES: u64 = 4 << 30;

/// All 34 functions, resolved once per loaded binary.
struct Functions {
    get_types_platform: Fmi2GetTypesPlatformFn,
    get_version: Fmi2GetVersionFn,
    set_debug_logging: Fmi2SetDebugLoggingFn,
    instantiate: Fmi2InstantiateFn,
    free_instance: Fmi2FreeInstanceFn,
    setup_experiment: Fmi2SetupExperimentFn,
    enter_initialization_mode: Fmi2EnterInitializationModeFn,
    exit_initialization_mode: Fmi2ExitInitializationModeFn,
    terminate: Fmi2TerminateFn,
    reset: Fmi2ResetFn,
    get_real: Fmi2GetRealFn,
    get_integer: Fmi2GetIntegerFn,
    get_boolean: Fmi2GetBooleanFn,
    get_string: Fmi2GetStringFn,
    set_real: Fmi2SetRealFn,
    set_integer: Fmi2SetIntegerFn,
    set_boolean: Fmi2SetBooleanFn,
    set_string: Fmi2SetStringFn,
    get_fmu_state: Fmi2GetFmuStateFn,
    set_fmu_state: Fmi2SetFmuStateFn,
    free_fmu_state: Fmi2FreeFmuStateFn,
    serialized_fmu_state_size: Fmi2SerializedFmuStateSizeFn,
    serialize_fmu_state: Fmi2SerializeFmuStateFn,
    de_serialize_fmu_state: Fmi2DeSerializeFmuStateFn,
    get_directional_derivative: Fmi2GetDirectionalDerivativeFn,
    set_real_input_derivatives: Fmi2SetRealInputDerivativesFn,
    get_real_output_derivatives: Fmi2GetRealOutputDerivativesFn,
    do_step: Fmi2DoStepFn,
    cancel_step: Fmi2CancelStepFn,
    get_status: Fmi2GetStatusFn,
    get_real_status: Fmi2GetRealStatusFn,
    get_integer_status: Fmi2GetIntegerStatusFn,
    get_boolean_status: Fmi2GetBooleanStatusFn,
    get_string_status: Fmi2GetStringStatusFn,
}

impl Functions {
    /// # Safety
    /// `lib` must be an FMI 2.0 binary: the symbols are cast to the standard's signatures.
    unsafe fn resolve(lib: &libloading::Library, label: &str) -> Result<Self> {
        macro_rules! sym {
            ($name:literal) => {{
                // SAFETY: the FMI standard fixes the symbol's type; the caller vouches for it.
                match unsafe { lib.get::<_>(concat!($name, "\0").as_bytes()) } {
                    Ok(s) => *s,
                    Err(_) => {
                        return Err(Error::Open(format!(
                            "{label} does not export the required function {}",
                            $name
                        )));
                    }
                }
            }};
        }
        Ok(Functions {
            get_types_platform: sym!("fmi2GetTypesPlatform"),
            get_version: sym!("fmi2GetVersion"),
            set_debug_logging: sym!("fmi2SetDebugLogging"),
            instantiate: sym!("fmi2Instantiate"),
            free_instance: sym!("fmi2FreeInstance"),
            setup_experiment: sym!("fmi2SetupExperiment"),
            enter_initialization_mode: sym!("fmi2EnterInitializationMode"),
            exit_initialization_mode: sym!("fmi2ExitInitializationMode"),
            terminate: sym!("fmi2Terminate"),
            reset: sym!("fmi2Reset"),
            get_real: sym!("fmi2GetReal"),
            get_integer: sym!("fmi2GetInteger"),
            get_boolean: sym!("fmi2GetBoolean"),
            get_string: sym!("fmi2GetString"),
            set_real: sym!("fmi2SetReal"),
            set_integer: sym!("fmi2SetInteger"),
            set_boolean: sym!("fmi2SetBoolean"),
            set_string: sym!("fmi2SetString"),
            get_fmu_state: sym!("fmi2GetFMUstate"),
            set_fmu_state: sym!("fmi2SetFMUstate"),
            free_fmu_state: sym!("fmi2FreeFMUstate"),
            serialized_fmu_state_size: sym!("fmi2SerializedFMUstateSize"),
            serialize_fmu_state: sym!("fmi2SerializeFMUstate"),
            de_serialize_fmu_state: sym!("fmi2DeSerializeFMUstate"),
            get_directional_derivative: sym!("fmi2GetDirectionalDerivative"),
            set_real_input_derivatives: sym!("fmi2SetRealInputDerivatives"),
            get_real_output_derivatives: sym!("fmi2GetRealOutputDerivatives"),
            do_step: sym!("fmi2DoStep"),
            cancel_step: sym!("fmi2CancelStep"),
            get_status: sym!("fmi2GetStatus"),
            get_real_status: sym!("fmi2GetRealStatus"),
            get_integer_status: sym!("fmi2GetIntegerStatus"),
            get_boolean_status: sym!("fmi2GetBooleanStatus"),
            get_string_status: sym!("fmi2GetStringStatus"),
        })
    }
}

/// Shared by an [`Fmu`] and its instances. Field order is drop order: the library is unloaded
/// before the directory holding it is removed.
struct Loaded {
    fns: Functions,
    fatal: AtomicBool,
    _lib: libloading::Library,
    md: ModelDescription,
    guid: CString,
    resource_uri: CString,
    dir: tempfile::TempDir,
}

/// An opened FMU: unpacked, checked and loaded.
pub struct Fmu {
    loaded: Arc<Loaded>,
    problems: Vec<String>,
}

impl fmt::Debug for Fmu {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Fmu")
            .field("model", &self.loaded.md.model_name)
            .field("dir", &self.loaded.dir.path())
            .finish()
    }
}

/// An error and its sources: libloading keeps dlerror()'s reason (an undefined symbol, a
/// missing dependency) in `source()`, and that reason is what a user needs.
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Checks every entry's path; returns (relative path, is_dir) per entry or the first refusal.
fn checked_entries(
    archive: &mut zip::ZipArchive<std::fs::File>,
    label: &str,
) -> Result<Vec<(PathBuf, bool)>> {
    let mut out = Vec::with_capacity(archive.len());
    let mut total: u64 = 0;
    for i in 0..archive.len() {
        let f = archive
            .by_index_raw(i)
            .map_err(|e| Error::Open(format!("{label}: cannot read archive entry {i}: {e}")))?;
        let name = f
            .name()
            .map_err(|e| {
                Error::Open(format!(
                    "{label}: archive entry {i} has an unreadable name: {e}"
                ))
            })?
            .to_string();
        let refuse = |why: &str| {
            Error::Open(format!(
                "{label}: archive entry \"{name}\" {why}; refusing to unpack"
            ))
        };
        if name.contains('\\') {
            return Err(refuse(
                "uses a backslash (the FMI standard requires forward slashes)",
            ));
        }
        if name.starts_with('/') || Path::new(&name).is_absolute() {
            return Err(refuse("is an absolute path"));
        }
        if Path::new(&name)
            .components()
            .any(|c| matches!(c, Component::ParentDir))
        {
            return Err(refuse(
                "contains '..' and would escape the extraction directory",
            ));
        }
        if f.is_symlink() {
            return Err(refuse("is a symbolic link (not allowed in an FMU)"));
        }
        let Some(rel) = f.enclosed_name() else {
            return Err(refuse("escapes the extraction directory"));
        };
        total = total.saturating_add(f.size());
        if total > MAX_UNPACKED_BYTES {
            return Err(Error::Open(format!(
                "{label}: archive unpacks to more than {MAX_UNPACKED_BYTES} bytes; refusing"
            )));
        }
        out.push((rel, f.is_dir()));
    }
    Ok(out)
}

/// A writer that keeps the CRC-32 of what passes through.
struct Crc32Writer<W> {
    inner: W,
    crc: crc32fast::Hasher,
}

impl<W: std::io::Write> std::io::Write for Crc32Writer<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.crc.update(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

fn unpack(path: &Path, label: &str) -> Result<tempfile::TempDir> {
    let file =
        std::fs::File::open(path).map_err(|e| Error::Open(format!("{label}: cannot open: {e}")))?;
    let mut archive = zip::ZipArchive::new(file)
        .map_err(|e| Error::Open(format!("{label}: not a readable zip archive: {e}")))?;
    let entries = checked_entries(&mut archive, label)?;
    let dir = tempfile::Builder::new()
        .prefix("fmi2-import-")
        .tempdir()
        .map_err(|e| Error::Open(format!("{label}: cannot create a temporary directory: {e}")))?;
    for (i, (rel, is_dir)) in entries.iter().enumerate() {
        let target = dir.path().join(rel);
        let io = |e: std::io::Error| {
            Error::Open(format!("{label}: cannot unpack \"{}\": {e}", rel.display()))
        };
        if *is_dir {
            std::fs::create_dir_all(&target).map_err(io)?;
            continue;
        }
        if let Some(parent) = target.parent() {
            std::fs::create_dir_all(parent).map_err(io)?;
        }
        let mut f = archive
            .by_index(i)
            .map_err(|e| Error::Open(format!("{label}: cannot read \"{}\": {e}", rel.display())))?;
        let declared = f.size();
        let mut out = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&target)
            .map_err(io)?;
        // Never trust the declared size more than the guard.
        let mut hashed = Crc32Writer {
            inner: &mut out,
            crc: crc32fast::Hasher::new(),
        };
        let copied = std::io::copy(
            &mut (&mut f).take(declared.min(MAX_UNPACKED_BYTES)),
            &mut hashed,
        )
        .map_err(io)?;
        // The zip reader checks the CRC only on a read past the end, which `take` never does:
        // found by fmi2-fuzz, a bit flip in a deflated binary then reached dlopen and crashed.
        let crc = hashed.crc.finalize();
        if copied != declared || crc != f.crc32() {
            return Err(Error::Open(format!(
                "{label}: entry \"{}\" is truncated or corrupt (size or CRC-32 mismatch)",
                rel.display()
            )));
        }
    }
    Ok(dir)
}

impl Fmu {
    /// Unpacks, parses and loads an FMU. Refuses what makes it unusable (unsafe archive, no or
    /// malformed modelDescription.xml, fmiVersion other than "2.0", no CoSimulation element,
    /// missing binary or function); breaches of the finer rules of [`ModelDescription::check`]
    /// (which many third-party FMUs have, harmlessly) are kept in [`Fmu::problems`].
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        Self::open_impl(path.as_ref(), false)
    }

    /// As [`Fmu::open`], but any [`ModelDescription::check`] problem is a refusal (for our own
    /// FMUs, and in CI).
    pub fn open_strict(path: impl AsRef<Path>) -> Result<Self> {
        Self::open_impl(path.as_ref(), true)
    }

    fn open_impl(path: &Path, strict: bool) -> Result<Self> {
        let label = path.display().to_string();
        let dir = unpack(path, &label)?;
        let md_path = dir.path().join("modelDescription.xml");
        if !md_path.is_file() {
            return Err(Error::Open(format!(
                "{label}: no modelDescription.xml at the archive root"
            )));
        }
        let xml = std::fs::read_to_string(&md_path)
            .map_err(|e| Error::Open(format!("{label}: cannot read modelDescription.xml: {e}")))?;
        // Version first: an FMI 1.0 or 3.0 description may not even parse as 2.0.
        if let Some(v) = sniff_fmi_version(&xml)
            && v != abi::VERSION
        {
            return Err(Error::Open(format!(
                "{label}: fmiVersion is \"{v}\"; only FMI 2.0 (fmiVersion=\"2.0\") is supported"
            )));
        }
        let md = ModelDescription::parse(&xml)
            .map_err(|e| Error::Open(format!("{label}: {}", one_line(&e.0))))?;
        if md.fmi_version != abi::VERSION {
            return Err(Error::Open(format!(
                "{label}: fmiVersion is \"{}\"; only FMI 2.0 (fmiVersion=\"2.0\") is supported",
                md.fmi_version
            )));
        }
        let Some(id) = md.model_identifier().map(str::to_string) else {
            return Err(Error::Open(format!(
                "{label}: modelDescription.xml has no CoSimulation element (a Model Exchange only FMU)"
            )));
        };
        let problems = md.check().err().unwrap_or_default();
        if strict && !problems.is_empty() {
            return Err(Error::Open(format!(
                "{label}: modelDescription.xml breaks {} FMI 2.0 rule(s): {}",
                problems.len(),
                problems.join("; ")
            )));
        }
        if !crate::model_description::is_c_identifier(&id) {
            return Err(Error::Open(format!(
                "{label}: modelIdentifier \"{id}\" is not a C identifier"
            )));
        }
        let rel = format!("binaries/linux64/{id}.so");
        let so = dir.path().join(&rel);
        if !so.is_file() {
            return Err(Error::Open(format!(
                "{label}: {rel} is missing (no binary for linux64)"
            )));
        }
        // RTLD_NODELETE: a Rust FMU registers thread-local destructors inside its library; if
        // the library were unmapped while a thread that called it lives on, that thread would
        // jump into unmapped code when it exits. Keeping the mapping is what makes dropping an
        // `Fmu` safe whatever threads ran it.
        // SAFETY: loading runs the library's initialisers; that is what opening an FMU means.
        let lib = unsafe {
            libloading::os::unix::Library::open(
                Some(&so),
                libloading::os::unix::RTLD_NOW | libloading::os::unix::RTLD_LOCAL | RTLD_NODELETE,
            )
        }
        .map(libloading::Library::from)
        .map_err(|e| {
            Error::Open(format!(
                "{label}: cannot load {rel}: {}",
                one_line(&error_chain(&e))
            ))
        })?;
        let what = format!("{label}: {rel}");
        // SAFETY: an FMI 2.0 binary (its modelDescription says so); signatures per the standard.
        let fns = unsafe { Functions::resolve(&lib, &what)? };
        // SAFETY: both return static NUL-terminated strings.
        let version = unsafe { c_str_lossy((fns.get_version)()) };
        if version != abi::VERSION {
            return Err(Error::Open(format!(
                "{what}: fmi2GetVersion returned \"{version}\", expected \"2.0\""
            )));
        }
        let platform = unsafe { c_str_lossy((fns.get_types_platform)()) };
        if platform != abi::TYPES_PLATFORM {
            return Err(Error::Open(format!(
                "{what}: fmi2GetTypesPlatform returned \"{platform}\", expected \"default\""
            )));
        }
        let guid = CString::new(md.guid.clone())
            .map_err(|_| Error::Open(format!("{label}: the guid contains NUL")))?;
        let resources = dir.path().join("resources");
        let uri = url::Url::from_directory_path(&resources).map_err(|_| {
            Error::Open(format!(
                "{label}: cannot build a file URI for {}",
                resources.display()
            ))
        })?;
        let resource_uri = CString::new(uri.as_str())
            .map_err(|_| Error::Open(format!("{label}: the resource URI contains NUL")))?;
        Ok(Fmu {
            problems,
            loaded: Arc::new(Loaded {
                fns,
                fatal: AtomicBool::new(false),
                _lib: lib,
                md,
                guid,
                resource_uri,
                dir,
            }),
        })
    }

    pub fn model_description(&self) -> &ModelDescription {
        &self.loaded.md
    }

    /// The [`ModelDescription::check`] problems [`Fmu::open`] tolerated (empty for a clean FMU).
    pub fn problems(&self) -> &[String] {
        &self.problems
    }

    /// The directory the FMU was unpacked into (removed when the Fmu and its instances are gone).
    pub fn unpacked_dir(&self) -> &Path {
        self.loaded.dir.path()
    }

    /// The `file:` URI passed as fmuResourceLocation.
    pub fn resource_uri(&self) -> &str {
        self.loaded.resource_uri.to_str().unwrap_or("")
    }

    /// A new co-simulation instance. `name` must be non-empty and should be unique.
    pub fn instantiate(&self, name: &str, logging_on: bool) -> Result<Instance> {
        self.instantiate_with_guid(name, logging_on, None)
    }

    /// As [`Fmu::instantiate`] with a chosen GUID (for testing an FMU's GUID check).
    pub fn instantiate_with_guid(
        &self,
        name: &str,
        logging_on: bool,
        guid: Option<&str>,
    ) -> Result<Instance> {
        let l = &self.loaded;
        if l.fatal.load(Ordering::Relaxed) {
            return Err(fatal_error());
        }
        let cname =
            CString::new(name).map_err(|_| Error::Usage("instance name contains NUL".into()))?;
        let guid = match guid {
            Some(g) => CString::new(g).map_err(|_| Error::Usage("GUID contains NUL".into()))?,
            None => l.guid.clone(),
        };
        let ctx = Box::new(LogContext {
            sink: log_sink,
            messages: Mutex::new(Vec::new()),
            pending: AtomicBool::new(false),
        });
        // Boxed and kept in the Instance: the standard lets an FMU use the struct only during
        // fmi2Instantiate, but some FMUs keep the pointer, and it must not dangle for them.
        let callbacks = Box::new(Fmi2CallbackFunctions {
            logger: Some(fmi2rs_import_logger),
            allocate_memory: Some(calloc_cb),
            free_memory: Some(free_cb),
            step_finished: None,
            component_environment: &*ctx as *const LogContext as *mut c_void,
        });
        // SAFETY: all strings are NUL-terminated and live across the call; the callbacks and
        // ctx (boxed, so its address is stable) outlive the instance.
        let c = unsafe {
            (l.fns.instantiate)(
                cname.as_ptr(),
                FmuType::CoSimulation as c_int,
                guid.as_ptr(),
                l.resource_uri.as_ptr(),
                &*callbacks,
                FMI2_FALSE,
                if logging_on { FMI2_TRUE } else { FMI2_FALSE },
            )
        };
        if c.is_null() {
            return Err(Error::Call {
                function: "fmi2Instantiate",
                status: Ok(Status::Error),
                messages: ctx.take(),
            });
        }
        Ok(Instance {
            loaded: Arc::clone(&self.loaded),
            c,
            ctx,
            _callbacks: callbacks,
            name: name.to_string(),
            states: Vec::new(),
            history: VecDeque::new(),
            warnings: VecDeque::new(),
        })
    }
}

fn sniff_fmi_version(xml: &str) -> Option<String> {
    let start = xml.find("fmiVersion")?;
    let rest = xml[start + "fmiVersion".len()..].trim_start();
    let rest = rest.strip_prefix('=')?.trim_start();
    let quote = rest.chars().next().filter(|c| *c == '"' || *c == '\'')?;
    let rest = &rest[1..];
    Some(rest[..rest.find(quote)?].to_string())
}

unsafe fn c_str_lossy(p: *const c_char) -> String {
    if p.is_null() {
        return "(NULL)".into();
    }
    // SAFETY: non-NULL and NUL-terminated per the caller.
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

fn fatal_error() -> Error {
    Error::Usage(
        "an earlier call returned fmi2Fatal: no further calls to this FMU are allowed".into(),
    )
}

unsafe extern "C" {
    /// csrc/logger.c
    fn fmi2rs_import_logger(
        env: Fmi2ComponentEnvironment,
        instance_name: Fmi2String,
        status: Fmi2Status,
        category: Fmi2String,
        message: Fmi2String,
        ...
    );
}

unsafe extern "C" fn calloc_cb(nobj: usize, size: usize) -> *mut c_void {
    // SAFETY: plain libc allocation, as FMI's allocateMemory specifies (zeroed).
    unsafe { calloc(nobj, size) }
}

unsafe extern "C" fn free_cb(p: *mut c_void) {
    // SAFETY: `p` came from calloc_cb (FMI contract) or is NULL.
    unsafe { free(p) }
}

/// glibc's `RTLD_NODELETE` (dlfcn.h); libloading exposes only the POSIX flags.
const RTLD_NODELETE: std::os::raw::c_int = 0x1000;

unsafe extern "C" {
    fn calloc(nobj: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}

/// The per-instance componentEnvironment. `repr(C)` with `sink` first: the C shim reads it.
#[repr(C)]
struct LogContext {
    sink: unsafe extern "C" fn(
        env: *mut c_void,
        instance_name: *const c_char,
        status: c_int,
        category: *const c_char,
        message: *const c_char,
    ),
    messages: Mutex<Vec<LogMessage>>,
    /// Set after each push: every call checks for messages, and most have none, so they skip
    /// the lock.
    pending: AtomicBool,
}

impl LogContext {
    fn take(&self) -> Vec<LogMessage> {
        if !self.pending.load(Ordering::Relaxed) {
            return Vec::new();
        }
        // cleared before taking: a message pushed meanwhile is taken now or flagged again
        self.pending.swap(false, Ordering::Acquire);
        std::mem::take(&mut *self.messages.lock().unwrap_or_else(|p| p.into_inner()))
    }
}

unsafe extern "C" fn log_sink(
    env: *mut c_void,
    _instance_name: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    let _ = std::panic::catch_unwind(|| {
        if env.is_null() {
            return;
        }
        // SAFETY: env is the LogContext we passed as componentEnvironment; strings are valid
        // for the duration of the call and copied here.
        let ctx = unsafe { &*(env as *const LogContext) };
        let msg = LogMessage {
            status: Status::try_from(status),
            category: unsafe { c_str_lossy(category) },
            message: unsafe { c_str_lossy(message) },
        };
        ctx.messages
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(msg);
        ctx.pending.store(true, Ordering::Release);
    });
}

/// A saved FMU state, owned by the instance that made it.
#[derive(Debug)]
pub struct FmuState {
    ptr: Fmi2FmuState,
    owner: Fmi2Component,
}

/// Messages kept from OK calls, oldest dropped first.
const HISTORY_LIMIT: usize = 10_000;
/// Warnings kept until taken, oldest dropped first.
const WARNINGS_LIMIT: usize = 10_000;

/// A warning from a successful call: the call returned fmi2Warning, or the FMU logged the
/// message with status fmi2Warning.
#[derive(Debug, Clone, PartialEq)]
pub struct Warning {
    pub function: &'static str,
    pub message: String,
}

/// One co-simulation instance. Freed (fmi2FreeInstance) on drop unless fmi2Fatal occurred.
pub struct Instance {
    loaded: Arc<Loaded>,
    c: Fmi2Component,
    ctx: Box<LogContext>,
    _callbacks: Box<Fmi2CallbackFunctions>,
    name: String,
    states: Vec<Fmi2FmuState>,
    history: VecDeque<LogMessage>,
    warnings: VecDeque<Warning>,
}

// SAFETY: FMI allows calling an instance from any thread as long as calls do not overlap, which
// `&mut self` on every call guarantees; the instance is not Sync.
unsafe impl Send for Instance {}

impl fmt::Debug for Instance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Instance")
            .field("name", &self.name)
            .finish()
    }
}

impl Instance {
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn model_description(&self) -> &ModelDescription {
        &self.loaded.md
    }

    /// Log messages of successful calls since the last take (failed calls put theirs in the
    /// error instead).
    pub fn take_log(&mut self) -> Vec<LogMessage> {
        let mut h = Vec::from(std::mem::take(&mut self.history));
        h.extend(self.ctx.take());
        h
    }

    /// Whether [`Instance::take_warnings`] has anything (cheap; a master asks every step).
    pub fn has_warnings(&self) -> bool {
        !self.warnings.is_empty()
    }

    /// Warnings of successful calls since the last take, oldest first. The messages stay in
    /// [`Instance::take_log`] too.
    pub fn take_warnings(&mut self) -> Vec<Warning> {
        Vec::from(std::mem::take(&mut self.warnings))
    }

    fn fns(&self) -> Result<&Functions> {
        if self.loaded.fatal.load(Ordering::Relaxed) {
            return Err(fatal_error());
        }
        Ok(&self.loaded.fns)
    }

    /// Turns a raw status into `Ok(status)` for OK/Warning (and Discard if `discard_ok`).
    fn check(
        &mut self,
        function: &'static str,
        raw: Fmi2Status,
        discard_ok: bool,
    ) -> Result<Status> {
        let messages = self.ctx.take();
        let status = Status::try_from(raw);
        match status {
            Ok(s @ (Status::Ok | Status::Warning)) => {
                self.note_warnings(function, s, &messages);
                self.keep(messages);
                Ok(s)
            }
            Ok(Status::Discard) if discard_ok => {
                self.note_warnings(function, Status::Discard, &messages);
                self.keep(messages);
                Ok(Status::Discard)
            }
            _ => {
                if status == Ok(Status::Fatal) {
                    self.loaded.fatal.store(true, Ordering::Relaxed);
                }
                Err(Error::Call {
                    function,
                    status,
                    messages,
                })
            }
        }
    }

    fn keep(&mut self, messages: Vec<LogMessage>) {
        if messages.is_empty() {
            return;
        }
        self.history.extend(messages);
        // a deque: dropping the oldest is O(1), not a shift of the whole history per call
        let excess = self.history.len().saturating_sub(HISTORY_LIMIT);
        self.history.drain(..excess);
    }

    /// A call that returned fmi2Warning warns with all its messages (or says it gave none);
    /// any other successful call with the messages it logged as fmi2Warning.
    fn note_warnings(&mut self, function: &'static str, status: Status, messages: &[LogMessage]) {
        let returned = status == Status::Warning;
        if messages.is_empty() && !returned {
            return;
        }
        let before = self.warnings.len();
        for m in messages {
            if returned || m.status == Ok(Status::Warning) {
                self.warnings.push_back(Warning {
                    function,
                    message: m.message.clone(),
                });
            }
        }
        if returned && self.warnings.len() == before {
            self.warnings.push_back(Warning {
                function,
                message: "returned fmi2Warning without a message".into(),
            });
        }
        let excess = self.warnings.len().saturating_sub(WARNINGS_LIMIT);
        self.warnings.drain(..excess);
    }

    pub fn set_debug_logging(&mut self, logging_on: bool, categories: &[&str]) -> Result<()> {
        let f = self.fns()?.set_debug_logging;
        let owned: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c))
            .collect::<Result<_, _>>()
            .map_err(|_| Error::Usage("category contains NUL".into()))?;
        let ptrs: Vec<Fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: valid instance and arrays of the given length.
        let r = unsafe { f(self.c, logging_on as Fmi2Boolean, ptrs.len(), ptrs.as_ptr()) };
        self.check("fmi2SetDebugLogging", r, false).map(drop)
    }

    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> Result<()> {
        let f = self.fns()?.setup_experiment;
        // SAFETY: valid instance.
        let r = unsafe {
            f(
                self.c,
                tolerance.is_some() as Fmi2Boolean,
                tolerance.unwrap_or(0.0),
                start_time,
                stop_time.is_some() as Fmi2Boolean,
                stop_time.unwrap_or(0.0),
            )
        };
        self.check("fmi2SetupExperiment", r, false).map(drop)
    }

    pub fn enter_initialization_mode(&mut self) -> Result<()> {
        let f = self.fns()?.enter_initialization_mode;
        // SAFETY: valid instance.
        let r = unsafe { f(self.c) };
        self.check("fmi2EnterInitializationMode", r, false)
            .map(drop)
    }

    pub fn exit_initialization_mode(&mut self) -> Result<()> {
        let f = self.fns()?.exit_initialization_mode;
        // SAFETY: valid instance.
        let r = unsafe { f(self.c) };
        self.check("fmi2ExitInitializationMode", r, false).map(drop)
    }

    pub fn terminate(&mut self) -> Result<()> {
        let f = self.fns()?.terminate;
        // SAFETY: valid instance.
        let r = unsafe { f(self.c) };
        self.check("fmi2Terminate", r, false).map(drop)
    }

    /// fmi2Reset: back to the instantiated state with start values.
    pub fn reset(&mut self) -> Result<()> {
        let f = self.fns()?.reset;
        // SAFETY: valid instance.
        let r = unsafe { f(self.c) };
        self.check("fmi2Reset", r, false).map(drop)
    }

    fn lengths(function: &str, a: usize, b: usize) -> Result<()> {
        if a != b {
            return Err(Error::Usage(format!(
                "{function}: {a} value references but {b} values"
            )));
        }
        Ok(())
    }

    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<()> {
        Self::lengths("fmi2GetReal", vrs.len(), out.len())?;
        let f = self.fns()?.get_real;
        // SAFETY: arrays of equal, given length.
        let r = unsafe { f(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        self.check("fmi2GetReal", r, false).map(drop)
    }

    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<()> {
        Self::lengths("fmi2SetReal", vrs.len(), values.len())?;
        let f = self.fns()?.set_real;
        // SAFETY: arrays of equal, given length.
        let r = unsafe { f(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
        self.check("fmi2SetReal", r, false).map(drop)
    }

    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<()> {
        Self::lengths("fmi2GetInteger", vrs.len(), out.len())?;
        let f = self.fns()?.get_integer;
        // SAFETY: arrays of equal, given length.
        let r = unsafe { f(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        self.check("fmi2GetInteger", r, false).map(drop)
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<()> {
        Self::lengths("fmi2SetInteger", vrs.len(), values.len())?;
        let f = self.fns()?.set_integer;
        // SAFETY: arrays of equal, given length.
        let r = unsafe { f(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
        self.check("fmi2SetInteger", r, false).map(drop)
    }

    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> Result<()> {
        Self::lengths("fmi2GetBoolean", vrs.len(), out.len())?;
        let f = self.fns()?.get_boolean;
        let mut raw = vec![FMI2_FALSE; vrs.len()];
        // SAFETY: arrays of equal, given length.
        let r = unsafe { f(self.c, vrs.as_ptr(), vrs.len(), raw.as_mut_ptr()) };
        self.check("fmi2GetBoolean", r, false)?;
        for (o, b) in out.iter_mut().zip(raw) {
            *o = b != FMI2_FALSE;
        }
        Ok(())
    }

    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<()> {
        Self::lengths("fmi2SetBoolean", vrs.len(), values.len())?;
        let f = self.fns()?.set_boolean;
        let raw: Vec<Fmi2Boolean> = values.iter().map(|&b| b as Fmi2Boolean).collect();
        // SAFETY: arrays of equal, given length.
        let r = unsafe { f(self.c, vrs.as_ptr(), vrs.len(), raw.as_ptr()) };
        self.check("fmi2SetBoolean", r, false).map(drop)
    }

    pub fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>> {
        let f = self.fns()?.get_string;
        let mut raw: Vec<Fmi2String> = vec![std::ptr::null(); vrs.len()];
        // SAFETY: arrays of the given length.
        let r = unsafe { f(self.c, vrs.as_ptr(), vrs.len(), raw.as_mut_ptr()) };
        self.check("fmi2GetString", r, false)?;
        // SAFETY: the FMU's strings are valid until its next call; copied now.
        Ok(raw.into_iter().map(|p| unsafe { c_str_lossy(p) }).collect())
    }

    pub fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<()> {
        Self::lengths("fmi2SetString", vrs.len(), values.len())?;
        let f = self.fns()?.set_string;
        let owned: Vec<CString> = values
            .iter()
            .map(|s| CString::new(*s))
            .collect::<Result<_, _>>()
            .map_err(|_| Error::Usage("fmi2SetString: a value contains NUL".into()))?;
        let ptrs: Vec<Fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: arrays of equal, given length; strings live across the call.
        let r = unsafe { f(self.c, vrs.as_ptr(), vrs.len(), ptrs.as_ptr()) };
        self.check("fmi2SetString", r, false).map(drop)
    }

    /// fmi2DoStep; a Discard is a result (with the status kinds queried), not an error.
    pub fn do_step(
        &mut self,
        current_communication_point: f64,
        communication_step_size: f64,
        no_set_fmu_state_prior_to_current_point: bool,
    ) -> Result<StepStatus> {
        let f = self.fns()?.do_step;
        // SAFETY: valid instance.
        let r = unsafe {
            f(
                self.c,
                current_communication_point,
                communication_step_size,
                no_set_fmu_state_prior_to_current_point as Fmi2Boolean,
            )
        };
        match self.check("fmi2DoStep", r, true)? {
            Status::Ok => Ok(StepStatus::Ok),
            Status::Warning => Ok(StepStatus::Warning),
            _ => {
                // An FMU may answer fmi2Discard to a status query it cannot serve: then it is
                // not known to have terminated, and nothing after tc is known to be computed.
                let unknown = |e: &Error| e.status() == Some(Status::Discard);
                let terminated = match self.get_boolean_status(StatusKind::Terminated) {
                    Err(e) if unknown(&e) => false,
                    other => other?,
                };
                let last_successful_time =
                    match self.get_real_status(StatusKind::LastSuccessfulTime) {
                        Err(e) if unknown(&e) => current_communication_point,
                        other => other?,
                    };
                Ok(StepStatus::Discard {
                    terminated,
                    last_successful_time,
                })
            }
        }
    }

    /// fmi2CancelStep (for asynchronous FMUs; ours return fmi2Error).
    pub fn cancel_step(&mut self) -> Result<()> {
        let f = self.fns()?.cancel_step;
        // SAFETY: valid instance.
        let r = unsafe { f(self.c) };
        self.check("fmi2CancelStep", r, false).map(drop)
    }

    pub fn get_status(&mut self, kind: StatusKind) -> Result<Result<Status, c_int>> {
        let f = self.fns()?.get_status;
        let mut v: Fmi2Status = 0;
        // SAFETY: valid instance and out pointer.
        let r = unsafe { f(self.c, kind as c_int, &mut v) };
        self.check("fmi2GetStatus", r, false)?;
        Ok(Status::try_from(v))
    }

    pub fn get_real_status(&mut self, kind: StatusKind) -> Result<f64> {
        let f = self.fns()?.get_real_status;
        let mut v = 0.0;
        // SAFETY: valid instance and out pointer.
        let r = unsafe { f(self.c, kind as c_int, &mut v) };
        self.check("fmi2GetRealStatus", r, false)?;
        Ok(v)
    }

    pub fn get_integer_status(&mut self, kind: StatusKind) -> Result<i32> {
        let f = self.fns()?.get_integer_status;
        let mut v = 0;
        // SAFETY: valid instance and out pointer.
        let r = unsafe { f(self.c, kind as c_int, &mut v) };
        self.check("fmi2GetIntegerStatus", r, false)?;
        Ok(v)
    }

    pub fn get_boolean_status(&mut self, kind: StatusKind) -> Result<bool> {
        let f = self.fns()?.get_boolean_status;
        let mut v = FMI2_FALSE;
        // SAFETY: valid instance and out pointer.
        let r = unsafe { f(self.c, kind as c_int, &mut v) };
        self.check("fmi2GetBooleanStatus", r, false)?;
        Ok(v != FMI2_FALSE)
    }

    pub fn get_string_status(&mut self, kind: StatusKind) -> Result<String> {
        let f = self.fns()?.get_string_status;
        let mut v: Fmi2String = std::ptr::null();
        // SAFETY: valid instance and out pointer.
        let r = unsafe { f(self.c, kind as c_int, &mut v) };
        self.check("fmi2GetStringStatus", r, false)?;
        // SAFETY: valid until the next call; copied now.
        Ok(unsafe { c_str_lossy(v) })
    }

    /// fmi2GetDirectionalDerivative (our FMUs do not provide it and return fmi2Error).
    pub fn get_directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> Result<()> {
        Self::lengths("fmi2GetDirectionalDerivative", knowns.len(), dv_known.len())?;
        Self::lengths(
            "fmi2GetDirectionalDerivative",
            unknowns.len(),
            dv_unknown.len(),
        )?;
        let f = self.fns()?.get_directional_derivative;
        // SAFETY: arrays of the given lengths.
        let r = unsafe {
            f(
                self.c,
                unknowns.as_ptr(),
                unknowns.len(),
                knowns.as_ptr(),
                knowns.len(),
                dv_known.as_ptr(),
                dv_unknown.as_mut_ptr(),
            )
        };
        self.check("fmi2GetDirectionalDerivative", r, false)
            .map(drop)
    }

    /// fmi2SetRealInputDerivatives.
    pub fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        order: &[i32],
        values: &[f64],
    ) -> Result<()> {
        Self::lengths("fmi2SetRealInputDerivatives", vrs.len(), values.len())?;
        Self::lengths("fmi2SetRealInputDerivatives", vrs.len(), order.len())?;
        let f = self.fns()?.set_real_input_derivatives;
        // SAFETY: arrays of equal, given length.
        let r = unsafe {
            f(
                self.c,
                vrs.as_ptr(),
                vrs.len(),
                order.as_ptr(),
                values.as_ptr(),
            )
        };
        self.check("fmi2SetRealInputDerivatives", r, false)
            .map(drop)
    }

    /// fmi2GetRealOutputDerivatives.
    pub fn get_real_output_derivatives(
        &mut self,
        vrs: &[u32],
        order: &[i32],
        out: &mut [f64],
    ) -> Result<()> {
        Self::lengths("fmi2GetRealOutputDerivatives", vrs.len(), out.len())?;
        Self::lengths("fmi2GetRealOutputDerivatives", vrs.len(), order.len())?;
        let f = self.fns()?.get_real_output_derivatives;
        // SAFETY: arrays of equal, given length.
        let r = unsafe {
            f(
                self.c,
                vrs.as_ptr(),
                vrs.len(),
                order.as_ptr(),
                out.as_mut_ptr(),
            )
        };
        self.check("fmi2GetRealOutputDerivatives", r, false)
            .map(drop)
    }

    fn own(&self, s: &FmuState) -> Result<()> {
        if s.owner != self.c || !self.states.contains(&s.ptr) {
            return Err(Error::Usage(
                "the FMU state belongs to another instance or was freed".into(),
            ));
        }
        Ok(())
    }

    /// fmi2GetFMUstate into a new state.
    pub fn get_fmu_state(&mut self) -> Result<FmuState> {
        let f = self.fns()?.get_fmu_state;
        let mut p: Fmi2FmuState = std::ptr::null_mut();
        // SAFETY: valid instance; *p == NULL asks for a new state.
        let r = unsafe { f(self.c, &mut p) };
        self.check("fmi2GetFMUstate", r, false)?;
        if p.is_null() {
            return Err(Error::Usage(
                "fmi2GetFMUstate returned OK but no state".into(),
            ));
        }
        self.states.push(p);
        Ok(FmuState {
            ptr: p,
            owner: self.c,
        })
    }

    /// fmi2GetFMUstate overwriting an existing state (no allocation).
    pub fn update_fmu_state(&mut self, s: &mut FmuState) -> Result<()> {
        self.own(s)?;
        let f = self.fns()?.get_fmu_state;
        let mut p = s.ptr;
        // SAFETY: valid instance; *p is a live state of this instance.
        let r = unsafe { f(self.c, &mut p) };
        self.check("fmi2GetFMUstate", r, false)?;
        if p != s.ptr {
            // The FMU reallocated: track the new pointer.
            self.states.retain(|&q| q != s.ptr);
            self.states.push(p);
            s.ptr = p;
        }
        Ok(())
    }

    pub fn set_fmu_state(&mut self, s: &FmuState) -> Result<()> {
        self.own(s)?;
        let f = self.fns()?.set_fmu_state;
        // SAFETY: a live state of this instance.
        let r = unsafe { f(self.c, s.ptr) };
        self.check("fmi2SetFMUstate", r, false).map(drop)
    }

    pub fn free_fmu_state(&mut self, s: FmuState) -> Result<()> {
        self.own(&s)?;
        let f = self.fns()?.free_fmu_state;
        let mut p = s.ptr;
        // SAFETY: a live state of this instance.
        let r = unsafe { f(self.c, &mut p) };
        self.states.retain(|&q| q != s.ptr);
        self.check("fmi2FreeFMUstate", r, false).map(drop)
    }

    pub fn serialize_fmu_state(&mut self, s: &FmuState) -> Result<Vec<u8>> {
        self.own(s)?;
        let size_fn = self.fns()?.serialized_fmu_state_size;
        let ser_fn = self.fns()?.serialize_fmu_state;
        let mut size = 0usize;
        // SAFETY: a live state of this instance.
        let r = unsafe { size_fn(self.c, s.ptr, &mut size) };
        self.check("fmi2SerializedFMUstateSize", r, false)?;
        let mut buf = vec![0u8; size];
        // SAFETY: a buffer of `size` bytes.
        let r = unsafe { ser_fn(self.c, s.ptr, buf.as_mut_ptr() as *mut Fmi2Byte, size) };
        self.check("fmi2SerializeFMUstate", r, false)?;
        Ok(buf)
    }

    pub fn deserialize_fmu_state(&mut self, bytes: &[u8]) -> Result<FmuState> {
        let f = self.fns()?.de_serialize_fmu_state;
        let mut p: Fmi2FmuState = std::ptr::null_mut();
        // SAFETY: a buffer of the given length; *p == NULL asks for a new state.
        let r = unsafe {
            f(
                self.c,
                bytes.as_ptr() as *const Fmi2Byte,
                bytes.len(),
                &mut p,
            )
        };
        self.check("fmi2DeSerializeFMUstate", r, false)?;
        if p.is_null() {
            return Err(Error::Usage(
                "fmi2DeSerializeFMUstate returned OK but no state".into(),
            ));
        }
        self.states.push(p);
        Ok(FmuState {
            ptr: p,
            owner: self.c,
        })
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if self.loaded.fatal.load(Ordering::Relaxed) {
            return;
        }
        let fns = &self.loaded.fns;
        for mut p in std::mem::take(&mut self.states) {
            // SAFETY: live states of this instance.
            unsafe { (fns.free_fmu_state)(self.c, &mut p) };
        }
        // SAFETY: the instance is freed once, here.
        unsafe { (fns.free_instance)(self.c) };
    }
}
