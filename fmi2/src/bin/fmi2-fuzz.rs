//! Seeded, reproducible fuzzing of FMI 2.0 co-simulation FMUs and of the fmi2 importer.
//!
//! `fmi2-fuzz [--sequences N] [--seed S] [--only K] [--time-limit SECS] [--archives M] FMU...`
//!
//! Per FMU, N random call sequences (arbitrary order; extreme reals, huge and empty strings;
//! FMU states got, set, freed, serialized, and deserialized from truncated, bit-flipped and
//! random buffers). Every call must return OK, Warning, Discard (where FMI allows it), or
//! fmi2Error with a log message; every Real read must be finite; no sequence may take longer
//! than the time limit (a watchdog exits with code 3 and the sequence's seed). `--only K`
//! replays sequence K alone with its call trace. With `--archives M`, M mutated copies of each
//! FMU (archive bytes, modelDescription.xml, entry names) must each be opened with one clear
//! line or accepted, without a panic and without a file written outside the importer's
//! temporary folder. Exit code 0 when all is well, 1 on findings.
//!
//! The generator is a 64-bit SplitMix, written out here so that a seed means the same sequence
//! on every machine and every version of any crate.

use fmi2::abi::{Status, StatusKind};
use fmi2::import::{Error, Fmu, FmuState, Instance, StepStatus};
use fmi2::model_description::{BaseType, Causality, VariableType};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(seed)
    }
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn chance(&mut self, p: f64) -> bool {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64 <= p
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn pick<'a, T>(&mut self, v: &'a [T]) -> &'a T {
        &v[self.below(v.len())]
    }
}

/// A seed per (run seed, FMU, sequence), independent of how many calls other sequences made.
fn sequence_seed(seed: u64, fmu: usize, k: u64) -> u64 {
    let mut r = Rng::new(seed ^ (fmu as u64).wrapping_mul(0x0100_0000_01b3) ^ k.rotate_left(17));
    r.next()
}

fn real_value(rng: &mut Rng, start: f64) -> f64 {
    match rng.below(14) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => 1e308,
        4 => -1e308,
        5 => f64::MIN_POSITIVE / 3.0, // subnormal
        6 => -5e-324,
        7 => -0.0,
        8 => f64::from_bits(rng.next()),
        9 => (rng.unit() - 0.5) * 2e3,
        _ => start * (0.5 + rng.unit()) + (rng.unit() - 0.5),
    }
}

fn step_size(rng: &mut Rng) -> f64 {
    match rng.below(16) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => 1e308,
        3 => 5e-324,
        4 => 0.0,
        5 => -1.0,
        6 => 1e-9,
        7 => 1e4,
        8 => rng.unit() * 100.0,
        9 => 0.5,
        _ => 1.0,
    }
}

fn string_value(rng: &mut Rng) -> String {
    match rng.below(7) {
        0 => String::new(),
        1 => "a".repeat(1 << 20),
        2 => "/nonexistent/dir/memory.json".into(),
        3 => "mémoire ✓ 100% #1".into(),
        4 => "fuzz-memory.json".into(),
        5 => (0..rng.below(64))
            .map(|_| char::from(b' ' + (rng.below(95) as u8)))
            .collect(),
        _ => "x".into(),
    }
}

#[derive(Clone)]
struct Var {
    ty: BaseType,
    vr: u32,
    start: f64,
}

/// What a sequence may find wrong.
struct Finding(String);

struct Seq<'a> {
    rng: Rng,
    inst: Instance,
    vars: &'a [Var],
    categories: &'a [String],
    states: Vec<FmuState>,
    blobs: Vec<Vec<u8>>,
    t: f64,
    trace: Vec<String>,
    verbose: bool,
}

impl Seq<'_> {
    fn note(&mut self, what: String) {
        if self.verbose {
            eprintln!("  {what}");
        }
        if self.trace.len() < 200 {
            self.trace.push(what);
        }
    }

    /// The rules every call result obeys; Some(value) when the call succeeded.
    fn check<T>(
        &mut self,
        call: &str,
        r: fmi2::import::Result<T>,
        discard_ok: bool,
    ) -> Result<Option<T>, Finding> {
        match r {
            Ok(v) => Ok(Some(v)),
            Err(Error::Call {
                function,
                status,
                messages,
            }) => {
                let ok_status = match status {
                    Ok(Status::Error) => true,
                    Ok(Status::Discard) => discard_ok,
                    _ => false,
                };
                if !ok_status {
                    return Err(Finding(format!(
                        "{call}: {function} returned {status:?} ({messages:?})"
                    )));
                }
                // fmi2Discard is logged only when logging is on (FMI 2.0 2.1.3); a refusal always.
                if status == Ok(Status::Error)
                    && messages.iter().all(|m| m.message.trim().is_empty())
                {
                    return Err(Finding(format!(
                        "{call}: {function} returned {status:?} without a log message"
                    )));
                }
                let first = messages.first().map(|m| m.message.as_str()).unwrap_or("");
                self.note(format!(
                    "    -> {status:?}: {}",
                    first.chars().take(160).collect::<String>()
                ));
                Ok(None)
            }
            Err(e) => Err(Finding(format!("{call}: {e}"))),
        }
    }

    fn pick_vars(&mut self, ty: BaseType) -> Vec<Var> {
        let of_type: Vec<&Var> = self.vars.iter().filter(|v| v.ty == ty).collect();
        let n = self.rng.below(4);
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            if of_type.is_empty() || self.rng.chance(0.05) {
                // an unknown value reference
                out.push(Var {
                    ty,
                    vr: 1_000_000 + self.rng.below(10) as u32,
                    start: 0.0,
                });
            } else {
                out.push((*self.rng.pick(&of_type)).clone());
            }
        }
        out
    }

    fn op(&mut self) -> Result<(), Finding> {
        let k = self.rng.below(30);
        match k {
            0 => {
                let tol = self
                    .rng
                    .chance(0.3)
                    .then(|| real_value(&mut self.rng, 1e-6));
                let t0 = if self.rng.chance(0.8) {
                    0.0
                } else {
                    real_value(&mut self.rng, 10.0)
                };
                let stop = self
                    .rng
                    .chance(0.4)
                    .then(|| real_value(&mut self.rng, 100.0));
                self.note(format!("setup_experiment({tol:?}, {t0}, {stop:?})"));
                let r = self.inst.setup_experiment(tol, t0, stop);
                if self.check("setup_experiment", r, false)?.is_some() {
                    self.t = t0;
                }
            }
            1 => {
                self.note("enter_initialization_mode".into());
                let r = self.inst.enter_initialization_mode();
                self.check("enter_initialization_mode", r, false)?;
            }
            2 => {
                self.note("exit_initialization_mode".into());
                let r = self.inst.exit_initialization_mode();
                self.check("exit_initialization_mode", r, false)?;
            }
            3 => {
                self.note("terminate".into());
                let r = self.inst.terminate();
                self.check("terminate", r, false)?;
            }
            4 if self.rng.chance(0.3) => {
                self.note("reset".into());
                let r = self.inst.reset();
                if self.check("reset", r, false)?.is_some() {
                    self.t = 0.0;
                }
            }
            5..=7 => {
                let vars = self.pick_vars(BaseType::Real);
                let vrs: Vec<u32> = vars.iter().map(|v| v.vr).collect();
                let vals: Vec<f64> = vars
                    .iter()
                    .map(|v| {
                        if self.rng.chance(0.7) {
                            v.start
                        } else {
                            real_value(&mut self.rng, v.start)
                        }
                    })
                    .collect();
                self.note(format!("set_real({vrs:?}, {vals:?})"));
                let r = self.inst.set_real(&vrs, &vals);
                self.check("set_real", r, false)?;
            }
            8..=9 => {
                let vrs: Vec<u32> = self
                    .pick_vars(BaseType::Real)
                    .iter()
                    .map(|v| v.vr)
                    .collect();
                let mut out = vec![0.0; vrs.len()];
                self.note(format!("get_real({vrs:?})"));
                let r = self.inst.get_real(&vrs, &mut out);
                if self.check("get_real", r, false)?.is_some()
                    && let Some(x) = out.iter().find(|x| !x.is_finite())
                {
                    return Err(Finding(format!("get_real({vrs:?}) gave {x}")));
                }
            }
            10 => {
                let vars = self.pick_vars(BaseType::Integer);
                let vrs: Vec<u32> = vars.iter().map(|v| v.vr).collect();
                let vals: Vec<i32> = vars
                    .iter()
                    .map(|v| match self.rng.below(4) {
                        0 => i32::MIN,
                        1 => i32::MAX,
                        2 => self.rng.next() as i32,
                        _ => v.start as i32,
                    })
                    .collect();
                self.note(format!("set_integer({vrs:?}, {vals:?})"));
                let r = self.inst.set_integer(&vrs, &vals);
                self.check("set_integer", r, false)?;
                let mut out = vec![0; vrs.len()];
                let r = self.inst.get_integer(&vrs, &mut out);
                self.check("get_integer", r, false)?;
            }
            11 => {
                let vars = self.pick_vars(BaseType::Boolean);
                let vrs: Vec<u32> = vars.iter().map(|v| v.vr).collect();
                let vals: Vec<bool> = vars.iter().map(|_| self.rng.chance(0.5)).collect();
                self.note(format!("set_boolean({vrs:?}, {vals:?})"));
                let r = self.inst.set_boolean(&vrs, &vals);
                self.check("set_boolean", r, false)?;
                let mut out = vec![false; vrs.len()];
                let r = self.inst.get_boolean(&vrs, &mut out);
                self.check("get_boolean", r, false)?;
            }
            12 => {
                let vars = self.pick_vars(BaseType::String);
                let vrs: Vec<u32> = vars.iter().map(|v| v.vr).collect();
                let vals: Vec<String> = vars.iter().map(|_| string_value(&mut self.rng)).collect();
                let refs: Vec<&str> = vals.iter().map(String::as_str).collect();
                self.note(format!(
                    "set_string({vrs:?}, lengths {:?})",
                    vals.iter().map(String::len).collect::<Vec<_>>()
                ));
                let r = self.inst.set_string(&vrs, &refs);
                self.check("set_string", r, false)?;
                let r = self.inst.get_string(&vrs);
                self.check("get_string", r, false)?;
            }
            13..=20 => {
                let tc = if self.rng.chance(0.9) {
                    self.t
                } else {
                    real_value(&mut self.rng, self.t)
                };
                let h = step_size(&mut self.rng);
                self.note(format!("do_step({tc}, {h})"));
                let r = self.inst.do_step(tc, h, self.rng.chance(0.5));
                match self.check("do_step", r, false)? {
                    Some(StepStatus::Ok | StepStatus::Warning) => self.t = tc + h,
                    Some(StepStatus::Discard {
                        last_successful_time,
                        ..
                    }) => {
                        if !last_successful_time.is_finite() {
                            return Err(Finding(format!(
                                "do_step Discard with last_successful_time {last_successful_time}"
                            )));
                        }
                        self.t = last_successful_time;
                    }
                    None => {}
                }
            }
            21 => {
                self.note("get_fmu_state".into());
                let r = self.inst.get_fmu_state();
                if let Some(s) = self.check("get_fmu_state", r, false)? {
                    self.states.push(s);
                }
            }
            22 if !self.states.is_empty() => {
                let i = self.rng.below(self.states.len());
                self.note(format!("set_fmu_state(#{i})"));
                let r = self.inst.set_fmu_state(&self.states[i]);
                if self.check("set_fmu_state", r, false)?.is_some() {
                    self.resync();
                }
            }
            23 if !self.states.is_empty() => {
                let i = self.rng.below(self.states.len());
                let s = self.states.swap_remove(i);
                self.note(format!("free_fmu_state(#{i})"));
                let r = self.inst.free_fmu_state(s);
                self.check("free_fmu_state", r, false)?;
            }
            24 if !self.states.is_empty() => {
                let i = self.rng.below(self.states.len());
                self.note(format!("serialize_fmu_state(#{i})"));
                let r = self.inst.serialize_fmu_state(&self.states[i]);
                if let Some(b) = self.check("serialize_fmu_state", r, false)? {
                    self.blobs.push(b);
                }
            }
            25 => {
                let blob = self.mutated_blob();
                self.note(format!("deserialize_fmu_state({} bytes)", blob.len()));
                let r = self.inst.deserialize_fmu_state(&blob);
                if let Some(s) = self.check("deserialize_fmu_state", r, false)? {
                    if self.rng.chance(0.5) {
                        let r = self.inst.set_fmu_state(&s);
                        self.note("  set_fmu_state(deserialized)".into());
                        if self.check("set_fmu_state", r, false)?.is_some() {
                            self.resync();
                        }
                    }
                    self.states.push(s);
                }
            }
            26 => {
                let kind = *self.rng.pick(&[
                    StatusKind::DoStepStatus,
                    StatusKind::PendingStatus,
                    StatusKind::LastSuccessfulTime,
                    StatusKind::Terminated,
                ]);
                self.note(format!("get_*_status({kind:?})"));
                let r = self.inst.get_real_status(kind);
                if let Some(x) = self.check("get_real_status", r, true)?
                    && !x.is_finite()
                {
                    return Err(Finding(format!("get_real_status gave {x}")));
                }
                let r = self.inst.get_boolean_status(kind);
                self.check("get_boolean_status", r, true)?;
                let r = self.inst.get_integer_status(kind);
                self.check("get_integer_status", r, true)?;
                let r = self.inst.get_string_status(kind);
                self.check("get_string_status", r, true)?;
                let r = self.inst.get_status(kind);
                self.check("get_status", r, true)?;
            }
            27 => {
                let n = self.rng.below(3);
                let mut cats: Vec<String> = (0..n)
                    .map(|_| {
                        if self.categories.is_empty() || self.rng.chance(0.2) {
                            "noSuchCategory".to_string()
                        } else {
                            self.rng.pick(self.categories).clone()
                        }
                    })
                    .collect();
                if self.rng.chance(0.05) {
                    cats.push(String::new());
                }
                let refs: Vec<&str> = cats.iter().map(String::as_str).collect();
                let on = self.rng.chance(0.5);
                self.note(format!("set_debug_logging({on}, {cats:?})"));
                let r = self.inst.set_debug_logging(on, &refs);
                self.check("set_debug_logging", r, false)?;
            }
            28 => {
                self.note("optional functions".into());
                let vrs: Vec<u32> = self
                    .pick_vars(BaseType::Real)
                    .iter()
                    .map(|v| v.vr)
                    .collect();
                let mut out = vec![0.0; vrs.len()];
                let order = vec![1; vrs.len()];
                let dv = vec![1.0; vrs.len()];
                let r = self
                    .inst
                    .get_directional_derivative(&vrs, &vrs, &dv, &mut out);
                self.check("get_directional_derivative", r, false)?;
                let r = self.inst.set_real_input_derivatives(&vrs, &order, &dv);
                self.check("set_real_input_derivatives", r, false)?;
                let r = self
                    .inst
                    .get_real_output_derivatives(&vrs, &order, &mut out);
                self.check("get_real_output_derivatives", r, false)?;
                let r = self.inst.cancel_step();
                self.check("cancel_step", r, false)?;
            }
            _ => {
                // the legal prelude, so that sequences reach the stepping states often
                self.note("prelude".into());
                let r = self.inst.setup_experiment(None, 0.0, None);
                if self.check("setup_experiment", r, false)?.is_some() {
                    self.t = 0.0;
                }
                let r = self.inst.enter_initialization_mode();
                self.check("enter_initialization_mode", r, false)?;
                let r = self.inst.exit_initialization_mode();
                self.check("exit_initialization_mode", r, false)?;
            }
        }
        Ok(())
    }

    /// The FMU time after a state change, from fmi2LastSuccessfulTime when it answers.
    fn resync(&mut self) {
        if let Ok(t) = self.inst.get_real_status(StatusKind::LastSuccessfulTime) {
            self.t = t;
        }
    }

    /// A serialized state as a hostile importer might pass it.
    fn mutated_blob(&mut self) -> Vec<u8> {
        let base = if self.blobs.is_empty() {
            Vec::new()
        } else {
            self.blobs[self.rng.below(self.blobs.len())].clone()
        };
        let mut b = base;
        match self.rng.below(6) {
            0 => {} // intact
            1 if !b.is_empty() => {
                let n = self.rng.below(b.len());
                b.truncate(n);
            }
            2 if !b.is_empty() => {
                for _ in 0..1 + self.rng.below(4) {
                    let i = self.rng.below(b.len());
                    b[i] ^= 1 << self.rng.below(8);
                }
            }
            3 => {
                let n = self.rng.below(4096);
                b = (0..n).map(|_| self.rng.next() as u8).collect();
            }
            4 if b.len() > 26 => {
                // header intact, payload random: only the CRC protects
                for x in b[26..].iter_mut() {
                    *x = self.rng.next() as u8;
                }
            }
            _ => b.extend((0..self.rng.below(64)).map(|_| self.rng.next() as u8)),
        }
        b
    }
}

struct Target {
    path: PathBuf,
    fmu: Fmu,
    vars: Vec<Var>,
    categories: Vec<String>,
}

fn target(path: &Path) -> Result<Target, String> {
    let fmu = Fmu::open(path).map_err(|e| e.to_string())?;
    let md = fmu.model_description();
    let vars = md
        .variables()
        .iter()
        // Deliberate failure switches (FirstOrderLag's fault_injection) have their own tests.
        .filter(|v| !v.name.starts_with("fault"))
        .filter(|v| v.causality() != Causality::Independent || v.base_type() == BaseType::Real)
        .map(|v| Var {
            ty: v.base_type(),
            vr: v.value_reference,
            start: match &v.kind {
                VariableType::Real(a) => a.start.unwrap_or(1.0),
                VariableType::Integer(a) => a.start.unwrap_or(0) as f64,
                VariableType::Enumeration(a) => a.start.unwrap_or(1) as f64,
                _ => 0.0,
            },
        })
        .collect();
    let categories = md
        .log_category_names()
        .into_iter()
        .map(String::from)
        .collect();
    Ok(Target {
        path: path.to_path_buf(),
        fmu,
        vars,
        categories,
    })
}

fn run_sequence(t: &Target, seed: u64, calls: usize, verbose: bool) -> Result<(), Finding> {
    let mut rng = Rng::new(seed);
    let logging = rng.chance(0.3);
    let inst = t
        .fmu
        .instantiate(&format!("fuzz{seed:x}"), logging)
        .map_err(|e| Finding(format!("instantiate: {e}")))?;
    let mut s = Seq {
        rng,
        inst,
        vars: &t.vars,
        categories: &t.categories,
        states: Vec::new(),
        blobs: Vec::new(),
        t: 0.0,
        trace: Vec::new(),
        verbose,
    };
    let n = 5 + s.rng.below(calls);
    for _ in 0..n {
        if let Err(Finding(f)) = s.op() {
            let trace = s.trace.join("\n  ");
            return Err(Finding(format!("{f}\n  trace:\n  {trace}")));
        }
        // the log is only evidence; keep memory flat
        s.inst.take_log();
        s.inst.take_warnings();
    }
    // The importer frees the states and the instance on drop.
    Ok(())
}

// ---- importer fuzzing ----------------------------------------------------------------------

fn read_entries(path: &Path) -> Vec<(String, Vec<u8>)> {
    let f = std::fs::File::open(path).expect("open fmu");
    let mut z = zip::ZipArchive::new(f).expect("the shipped FMU is a zip");
    let mut out = Vec::new();
    for i in 0..z.len() {
        let mut e = z.by_index(i).expect("entry");
        if e.is_dir() {
            continue;
        }
        let mut b = Vec::new();
        e.read_to_end(&mut b).expect("read entry");
        out.push((e.name().expect("entry name").to_string(), b));
    }
    out
}

fn write_zip(files: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    for (n, b) in files {
        // duplicate or odd names may be refused by the writer: that case is then skipped
        if w.start_file(n.as_str(), opts).is_ok() {
            let _ = w.write_all(b);
        }
    }
    w.finish().map(|c| c.into_inner()).unwrap_or_default()
}

fn mutate_text(rng: &mut Rng, xml: &[u8]) -> Vec<u8> {
    let mut b = xml.to_vec();
    for _ in 0..1 + rng.below(3) {
        if b.is_empty() {
            break;
        }
        let i = rng.below(b.len());
        match rng.below(7) {
            0 => b[i] ^= 1 << rng.below(8),
            1 => b.truncate(i),
            2 => {
                let j = (i + rng.below(200)).min(b.len());
                b.drain(i..j);
            }
            3 => {
                let j = (i + rng.below(400)).min(b.len());
                let dup = b[i..j].to_vec();
                b.splice(i..i, dup);
            }
            4 => {
                let tok: &[u8] = rng.pick::<&[u8]>(&[
                    b"<".as_slice(),
                    b"&",
                    b"\"",
                    b"\xef\xbb\xbf",
                    b"\xff\xfe",
                    b"-1",
                    b"1e999",
                    b"NaN",
                    b"\0",
                    b"4294967296",
                    b"</fmiModelDescription>",
                    b"<ScalarVariable name=\"x\" valueReference=\"0\"><Real/></ScalarVariable>",
                ]);
                b.splice(i..i, tok.iter().copied());
            }
            5 => {
                // replace the next quoted attribute value
                if let Some(q) = b[i..].iter().position(|&c| c == b'"') {
                    let s = i + q + 1;
                    if let Some(e) = b[s..].iter().position(|&c| c == b'"') {
                        let val: &[u8] = rng.pick::<&[u8]>(&[
                            b"".as_slice(),
                            b"x",
                            b"-1",
                            b"1e308",
                            b"true",
                            b"2.0",
                        ]);
                        b.splice(s..s + e, val.iter().copied());
                    }
                }
            }
            _ => b[i] = rng.next() as u8,
        }
    }
    b
}

fn list_tree(root: &Path, out: &mut Vec<PathBuf>) {
    if let Ok(rd) = std::fs::read_dir(root) {
        for e in rd.flatten() {
            let p = e.path();
            out.push(p.clone());
            if p.is_dir() && !p.is_symlink() {
                list_tree(&p, out);
            }
        }
    }
}

/// One mutated archive; Err describes a finding.
fn archive_case(
    before: &[PathBuf],
    rng: &mut Rng,
    entries: &[(String, Vec<u8>)],
    good: &[u8],
    root: &Path,
) -> Result<(), String> {
    let bytes = match rng.below(5) {
        0 => {
            let mut b = good.to_vec();
            for _ in 0..1 + rng.below(8) {
                let i = rng.below(b.len());
                b[i] ^= 1 << rng.below(8);
            }
            b
        }
        1 => good[..rng.below(good.len())].to_vec(),
        2 => {
            // entry names
            let mut e = entries.to_vec();
            let i = rng.below(e.len());
            let name: &str = rng.pick::<&str>(&[
                "../outside.txt",
                "/tmp/fmi2-fuzz-absolute.txt",
                "binaries\\linux64\\x.so",
                "",
                "modelDescription.xml",
                "a/../../outside.txt",
                "resources/../../outside.txt",
            ]);
            if rng.chance(0.5) {
                e[i].0 = name.to_string();
            } else {
                e.push((name.to_string(), b"x".to_vec()));
            }
            write_zip(&e)
        }
        _ => {
            let mut e = entries.to_vec();
            if let Some(md) = e.iter_mut().find(|(n, _)| n == "modelDescription.xml") {
                md.1 = mutate_text(rng, &md.1);
            }
            write_zip(&e)
        }
    };
    let case = root.join("in").join("case.fmu");
    std::fs::write(&case, &bytes).map_err(|e| e.to_string())?;
    let r = std::panic::catch_unwind(|| match Fmu::open(&case) {
        Ok(fmu) => {
            // An FMU that still opens is instantiated and freed once (GUID and all checked).
            let _ = fmu.instantiate("fuzz", false);
            Ok(())
        }
        Err(e) => Err(e.to_string()),
    });
    match r {
        Err(_) => return Err("the importer panicked".into()),
        Ok(Err(line)) => {
            if line.trim().is_empty() || line.contains('\n') {
                return Err(format!("the error is not one clear line: {line:?}"));
            }
        }
        Ok(Ok(())) => {}
    }
    // Nothing outside the importer's temporary folder, and that folder cleaned up.
    let mut seen = Vec::new();
    list_tree(root, &mut seen);
    // Only what was there before (the FMU under test, unpacked once) and the case itself.
    if let Some(p) = seen.iter().find(|p| !before.contains(p) && **p != case) {
        return Err(format!("{} was written", p.display()));
    }
    for p in ["/tmp/fmi2-fuzz-absolute.txt"] {
        if Path::new(p).exists() {
            return Err(format!("{p} was written"));
        }
    }
    Ok(())
}

fn fuzz_archives(t: &Target, seed: u64, n: u64, fmu_index: usize, root: &Path) -> u64 {
    let entries = read_entries(&t.path);
    let good = std::fs::read(&t.path).expect("read fmu");
    let mut findings = 0;
    let mut before = Vec::new();
    list_tree(root, &mut before);
    for k in 0..n {
        let mut rng = Rng::new(sequence_seed(seed ^ 0xa5a5, fmu_index, k));
        if std::env::var_os("FMI2_FUZZ_TRACE").is_some() {
            eprintln!("archive case {k}");
        }
        if let Err(f) = archive_case(&before, &mut rng, &entries, &good, root) {
            findings += 1;
            println!("FINDING {} archive {k}: {f}", t.path.display());
        }
    }
    findings
}

fn arg_value<T: std::str::FromStr>(args: &[String], name: &str, default: T) -> T {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name}: cannot parse {v}"))
        })
        .unwrap_or(default)
}

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let sequences: u64 = arg_value(&args, "--sequences", 2000);
    let seed: u64 = arg_value(&args, "--seed", 1);
    let calls: usize = arg_value(&args, "--calls", 60);
    let only: Option<u64> = args
        .iter()
        .position(|a| a == "--only")
        .map(|_| arg_value(&args, "--only", 0));
    let limit = Duration::from_secs_f64(arg_value(&args, "--time-limit", 10.0));
    let archives: u64 = arg_value(&args, "--archives", 0);
    let mut fmus = Vec::new();
    let mut i = 0;
    while i < args.len() {
        if args[i].starts_with("--") {
            i += 2;
        } else {
            fmus.push(PathBuf::from(&args[i]));
            i += 1;
        }
    }
    if fmus.is_empty() {
        eprintln!(
            "usage: fmi2-fuzz [--sequences N] [--seed S] [--only K] [--time-limit SECS] [--archives M] FMU..."
        );
        return std::process::ExitCode::from(2);
    }
    let fmus: Vec<PathBuf> = fmus
        .into_iter()
        .map(|p| std::fs::canonicalize(&p).unwrap_or(p))
        .collect();
    // Everything the FMUs or the importer write goes below one scratch folder: the importer's
    // temporary folders (TMPDIR) and the FMUs' relative paths (the current directory).
    let scratch = tempfile::tempdir().expect("scratch folder");
    let tmp = scratch.path().join("tmp");
    let cwd = scratch.path().join("cwd");
    std::fs::create_dir_all(&tmp).unwrap();
    std::fs::create_dir_all(&cwd).unwrap();
    std::fs::create_dir_all(scratch.path().join("in")).unwrap();
    // SAFETY: no other thread exists yet.
    unsafe { std::env::set_var("TMPDIR", &tmp) };
    std::env::set_current_dir(&cwd).unwrap();

    // The watchdog: a sequence running longer than the limit is a hang.
    let started = Instant::now();
    let current = Arc::new((AtomicU64::new(u64::MAX), AtomicU64::new(0)));
    {
        let current = current.clone();
        std::thread::spawn(move || {
            loop {
                std::thread::sleep(Duration::from_millis(100));
                let since = current.0.load(Ordering::Relaxed);
                if since != u64::MAX {
                    let now = started.elapsed().as_millis() as u64;
                    if now.saturating_sub(since) > limit.as_millis() as u64 {
                        println!(
                            "HANG: sequence --only {} ran longer than {limit:?}",
                            current.1.load(Ordering::Relaxed)
                        );
                        let _ = std::io::stdout().flush();
                        std::process::exit(3);
                    }
                }
            }
        });
    }

    let mut findings = 0u64;
    for (fi, path) in fmus.iter().enumerate() {
        let t = match target(path) {
            Ok(t) => t,
            Err(e) => {
                println!("FINDING {}: cannot open: {e}", path.display());
                findings += 1;
                continue;
            }
        };
        let t0 = Instant::now();
        let range = match only {
            Some(k) => k..k + 1,
            None => 0..sequences,
        };
        let mut n = 0;
        let mut found_here = 0;
        for k in range {
            let s = sequence_seed(seed, fi, k);
            current.1.store(k, Ordering::Relaxed);
            current
                .0
                .store(started.elapsed().as_millis() as u64, Ordering::Relaxed);
            if only.is_some() {
                eprintln!("sequence {k} (seed {s:#x}):");
            }
            if let Err(Finding(f)) = run_sequence(&t, s, calls, only.is_some()) {
                found_here += 1;
                if found_here <= 5 {
                    println!("FINDING {} sequence {k} (--only {k}): {f}", path.display());
                }
            }
            current.0.store(u64::MAX, Ordering::Relaxed);
            n += 1;
        }
        findings += found_here;
        println!(
            "{}: {n} sequences in {:.1} s, {found_here} findings",
            path.file_name().unwrap_or_default().to_string_lossy(),
            t0.elapsed().as_secs_f64()
        );
        if archives > 0 {
            let t1 = Instant::now();
            let f = fuzz_archives(&t, seed, archives, fi, scratch.path());
            findings += f;
            println!(
                "{}: {archives} mutated archives in {:.1} s, {f} findings",
                path.file_name().unwrap_or_default().to_string_lossy(),
                t1.elapsed().as_secs_f64()
            );
        }
    }
    if findings > 0 {
        println!("{findings} findings");
        std::process::ExitCode::from(1)
    } else {
        std::process::ExitCode::SUCCESS
    }
}
