//! The learning memory carried from trial to trial, and its file.
//!
//! The memory holds the feedforward to apply in the next trial and the feedback of the last
//! completed trial, with the setup they were learned under. It is plain data (Clone + serde), so
//! it is also part of the FMU state.
//!
//! File layout (little-endian): `magic "PLFFCMEM"`, `u32 format version`, `u64 payload length`,
//! payload (postcard encoding of [`LearningMemory`]), `u32 CRC-32` (crc32fast, IEEE) of all bytes
//! before it. postcard is the compact, stable serde format the FMI runtime already uses for states;
//! the explicit header lets a reader tell "not ours", "newer format", "truncated" and "corrupt"
//! apart before decoding. Writes are atomic: temp file in the same directory, fsync, rename, fsync
//! of the directory, via `tempfile`, so a reader sees the old file or the new one, never a mix.
//!
//! A learning run writes its next memory with [`store_checked`]: under an OS lock on
//! `<memory file>.lock`, held from reading the file again to the rename of the new one, and only
//! if the file still holds the trial the run started from. Two runs learning from one memory file
//! at once therefore never lose a trial silently: the first to finish writes, the second is
//! refused with a message that says why. The lock is never held across FMI calls (a trial can
//! last long, and two instances of one process would block each other for ever).

use crate::feedback::ControllerKind;
use crate::ilc::{IndexOptimalSetup, LiftedModel, ModelUpdate};
use crate::lffc::{LearningFilter, LearningLaw};
use crate::operating_point::InputLimits;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"PLFFCMEM";
/// Version of the file layout and payload written by this build.
pub const FORMAT_VERSION: u32 = 5;
const HEADER_LEN: usize = 8 + 4 + 8;

/// What a memory was learned with; a file learned under another setup is refused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LearningSetup {
    /// Sample time (s).
    pub ts: f64,
    /// Samples per trial (trial length / Ts).
    pub samples: u32,
    pub controller: ControllerKind,
    pub law: LearningLaw,
    /// Nominal inputs `[Av %, N Hz]` the deviations refer to.
    pub nominal: [f64; 2],
}

impl LearningSetup {
    /// Human-readable list of the fields that differ, empty when equal.
    pub fn differences(&self, other: &Self) -> Vec<String> {
        let mut d = Vec::new();
        if self.ts != other.ts {
            d.push(format!("Ts {} s vs {} s", self.ts, other.ts));
        }
        if self.samples != other.samples {
            d.push(format!(
                "trial of {} samples vs {}",
                self.samples, other.samples
            ));
        }
        if self.controller != other.controller {
            d.push(format!(
                "controller {} vs {}",
                self.controller.code(),
                other.controller.code()
            ));
        }
        if self.law != other.law {
            d.push(format!(
                "learning law {} vs {}",
                self.law.describe(),
                other.law.describe()
            ));
        }
        if self.nominal != other.nominal {
            d.push(format!(
                "nominal inputs {:?} vs {:?}",
                self.nominal, other.nominal
            ));
        }
        d
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LearningMemory {
    pub setup: LearningSetup,
    /// Trials completed and learned from; the next trial is number `completed_trials + 1`.
    pub completed_trials: u32,
    /// Feedforward `u_F` `[Av, N]` (deviation) for the next trial, one value per sample.
    pub feedforward: [Vec<f64>; 2],
    /// Applied feedback `u_C` of the last completed trial (zeros before the first).
    pub last_feedback: [Vec<f64>; 2],
    /// Tracking error `r - y` `[Tsec, TSH]` (K) of the last completed trial (zeros before the
    /// first): what the norm-optimal laws (`lffc = 3`, `4`) learn from.
    pub last_error: [Vec<f64>; 2],
    /// The first trial's eight absolute indices ([`crate::ilc::trial_indices`]), the reference
    /// of the index-optimal law's `J` (`lffc = 4`; `None` before the first trial and for the
    /// other laws).
    pub reference: Option<[f64; 8]>,
    /// The index-optimal law's best trial so far (`lffc = 4`, its safeguard: `crate::ilc` module
    /// doc); `None` before the first trial and for the other laws.
    pub best: Option<BestTrial>,
    /// The index-optimal law's objective ([`crate::ilc::index_objective`]) of the last completed
    /// trial.
    pub last_objective: Option<f64>,
}

/// The best trial of the index-optimal law so far and the step the next trial takes from it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BestTrial {
    /// Its objective ([`crate::ilc::index_objective`]).
    pub objective: f64,
    /// The feedforward it ran.
    pub feedforward: [Vec<f64>; 2],
    /// The next trial's feedforward minus `feedforward`.
    pub step: [Vec<f64>; 2],
}

impl BestTrial {
    /// Whether the last trial's objective rose above the best one, so that the next trial backs
    /// off along the step.
    pub fn backed_off(memory: &LearningMemory) -> bool {
        match (&memory.best, memory.last_objective) {
            (Some(b), Some(last)) => last > b.objective,
            _ => false,
        }
    }
}

impl LearningMemory {
    /// The memory before the first trial: no feedforward.
    pub fn first(setup: LearningSetup) -> Self {
        let n = setup.samples as usize;
        Self {
            setup,
            completed_trials: 0,
            feedforward: [vec![0.0; n], vec![0.0; n]],
            last_feedback: [vec![0.0; n], vec![0.0; n]],
            last_error: [vec![0.0; n], vec![0.0; n]],
            reference: None,
            best: None,
            last_objective: None,
        }
    }

    /// Trial number the memory prepares (1 for the first).
    pub fn next_trial(&self) -> u32 {
        self.completed_trials + 1
    }

    /// The memory after a completed trial whose applied feedback was `feedback` (a law that
    /// learns from `u_C` only; the error is not recorded).
    pub fn learn(&self, feedback: [Vec<f64>; 2], limits: &InputLimits) -> Result<Self, String> {
        let n = self.setup.samples as usize;
        self.learn_from(feedback, [vec![0.0; n], vec![0.0; n]], limits, None)
    }

    /// The memory after a completed trial with applied feedback `feedback` and tracking error
    /// `error`; `ilc` is the norm-optimal update the law `lffc = 3` needs.
    pub fn learn_from(
        &self,
        feedback: [Vec<f64>; 2],
        error: [Vec<f64>; 2],
        limits: &InputLimits,
        ilc: Option<&ModelUpdate>,
    ) -> Result<Self, String> {
        let n = self.setup.samples as usize;
        if feedback.iter().chain(&error).any(|c| c.len() != n) {
            return Err(format!(
                "a completed trial has {n} samples, got {} and {} (feedback), {} and {} (error)",
                feedback[0].len(),
                feedback[1].len(),
                error[0].len(),
                error[1].len()
            ));
        }
        let mut reference = self.reference;
        let (mut best, mut last_objective) = (None, None);
        let feedforward = match (&self.setup.law.filter, ilc) {
            (LearningFilter::NormOptimal(_), Some(ModelUpdate::Quadratic(ilc))) => {
                ilc.next_feedforward(&self.feedforward, &error, self.setup.nominal, limits)?
            }
            (LearningFilter::IndexOptimal(s), Some(ModelUpdate::Index(ilc))) => {
                // the plant inputs as applied: feedback + feedforward, within the limits
                let v: [Vec<f64>; 2] = std::array::from_fn(|j| {
                    let nom = self.setup.nominal[j];
                    (0..n)
                        .map(|k| {
                            (nom + feedback[j][k] + self.feedforward[j][k])
                                .clamp(limits.min[j], limits.max[j])
                                - nom
                        })
                        .collect()
                });
                let r = *reference
                    .get_or_insert_with(|| crate::ilc::trial_indices(&error, &v, self.setup.ts));
                let (next, b, now) = self.index_optimal_step(s, ilc, &v, &error, &r, limits)?;
                last_objective = Some(now);
                best = Some(b);
                next
            }
            (LearningFilter::NormOptimal(_) | LearningFilter::IndexOptimal(_), _) => {
                return Err(format!(
                    "the norm-optimal law (lffc = {}) needs its closed-loop model",
                    self.setup.law.filter.code()
                ));
            }
            _ => self.setup.law.next_feedforward(
                &self.feedforward,
                &feedback,
                self.setup.nominal,
                limits,
            )?,
        };
        Ok(Self {
            setup: self.setup.clone(),
            completed_trials: self.completed_trials + 1,
            feedforward,
            last_feedback: feedback,
            last_error: error,
            reference,
            best,
            last_objective,
        })
    }

    /// The index-optimal law's next feedforward with its safeguard (`crate::ilc` module doc),
    /// from this trial's plant inputs `v`, errors and first-trial indices `r`: the feedforward,
    /// the best trial after this one, and this trial's objective.
    fn index_optimal_step(
        &self,
        s: &IndexOptimalSetup,
        ilc: &LiftedModel,
        v: &[Vec<f64>; 2],
        error: &[Vec<f64>; 2],
        r: &[f64; 8],
        limits: &InputLimits,
    ) -> Result<([Vec<f64>; 2], BestTrial, f64), String> {
        let n = self.setup.samples as usize;
        let now = crate::ilc::index_objective(error, v, r, s.q_tsec, self.setup.ts);
        let (next, best) = match self.best.as_ref().filter(|b| now > b.objective) {
            // it rose: back to the best trial, half the step just tried
            Some(b) => {
                let step: [Vec<f64>; 2] =
                    b.step.clone().map(|c| c.iter().map(|x| 0.5 * x).collect());
                let next = std::array::from_fn(|j| {
                    (0..n).map(|k| b.feedforward[j][k] + step[j][k]).collect()
                });
                let b = BestTrial {
                    objective: b.objective,
                    feedforward: b.feedforward.clone(),
                    step,
                };
                (next, b)
            }
            None => {
                let next: [Vec<f64>; 2] = ilc.next_feedforward_index(
                    &self.feedforward,
                    v,
                    error,
                    r,
                    s.prox,
                    s.q_tsec,
                    self.setup.nominal,
                    limits,
                )?;
                let step = std::array::from_fn(|j| {
                    (0..n)
                        .map(|k| next[j][k] - self.feedforward[j][k])
                        .collect()
                });
                let b = BestTrial {
                    objective: now,
                    feedforward: self.feedforward.clone(),
                    step,
                };
                (next, b)
            }
        };
        Ok((next, best, now))
    }

    fn check_shape(&self) -> Result<(), String> {
        let n = self.setup.samples as usize;
        let mut signals = vec![
            ("feedforward", &self.feedforward),
            ("feedback", &self.last_feedback),
            ("error", &self.last_error),
        ];
        if let Some(b) = &self.best {
            signals.push(("best trial's feedforward", &b.feedforward));
            signals.push(("best trial's step", &b.step));
            if !b.objective.is_finite() {
                return Err("the best trial's objective is not finite".into());
            }
        }
        for (name, sig) in signals {
            for ch in sig {
                if ch.len() != n {
                    return Err(format!("{name} has {} samples, setup says {n}", ch.len()));
                }
                if ch.iter().any(|v| !v.is_finite()) {
                    return Err(format!("{name} holds a non-finite value"));
                }
            }
        }
        Ok(())
    }

    pub fn to_bytes(&self) -> Result<Vec<u8>, String> {
        let payload = postcard::to_allocvec(self).map_err(|e| format!("encoding memory: {e}"))?;
        let mut out = Vec::with_capacity(HEADER_LEN + payload.len() + 4);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&payload);
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        Ok(out)
    }

    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err("not a learning memory file (bad magic)".into());
        }
        if bytes.len() < HEADER_LEN + 4 {
            return Err(format!(
                "truncated: {} bytes, header alone needs {}",
                bytes.len(),
                HEADER_LEN + 4
            ));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if version != FORMAT_VERSION {
            return Err(format!(
                "format version {version}, this build reads version {FORMAT_VERSION}"
            ));
        }
        let len = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
        let expected = (HEADER_LEN as u64).saturating_add(len).saturating_add(4);
        if bytes.len() as u64 != expected {
            return Err(format!(
                "truncated or padded: {} bytes, header says {expected}",
                bytes.len()
            ));
        }
        let body = &bytes[..bytes.len() - 4];
        let stored = u32::from_le_bytes(bytes[bytes.len() - 4..].try_into().expect("4 bytes"));
        let actual = crc32fast::hash(body);
        if stored != actual {
            return Err(format!(
                "corrupt: checksum {actual:08x} does not match the stored {stored:08x}"
            ));
        }
        let mem: Self = postcard::from_bytes(&body[HEADER_LEN..])
            .map_err(|e| format!("corrupt payload: {e}"))?;
        mem.check_shape()?;
        Ok(mem)
    }
}

/// Loads the memory at `path` for `setup`. A missing file is the first trial (`Ok(None)`);
/// anything unreadable, corrupt, truncated or learned under another setup is an error, and the
/// file is left as it is.
pub fn load(path: &Path, setup: &LearningSetup) -> Result<Option<LearningMemory>, String> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("memory file {}: {e}", path.display())),
    };
    let mem = LearningMemory::from_bytes(&bytes)
        .map_err(|e| format!("memory file {}: {e}", path.display()))?;
    let diff = mem.setup.differences(setup);
    if !diff.is_empty() {
        return Err(format!(
            "memory file {} was learned under another setup (file vs now: {}); \
             delete it or restore the parameters",
            path.display(),
            diff.join("; ")
        ));
    }
    Ok(Some(mem))
}

/// The exclusive right to update one memory file: an OS lock (flock on Linux, through std's
/// `File::try_lock`, so no extra crate) on `<memory file>.lock`, released when dropped or when
/// the process dies. The lock file is never deleted: removing it would let two processes lock
/// two different inodes.
#[derive(Debug)]
pub struct MemoryLock {
    _file: std::fs::File,
    path: PathBuf,
}

/// The lock file next to a memory file.
pub fn lock_path(memory: &Path) -> PathBuf {
    let mut name = memory.as_os_str().to_owned();
    name.push(".lock");
    PathBuf::from(name)
}

fn open_lock_file(memory: &Path) -> Result<(std::fs::File, PathBuf), String> {
    let path = lock_path(memory);
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(|e| {
            format!(
                "memory file {}: cannot open its lock file {}: {e}",
                memory.display(),
                path.display()
            )
        })?;
    Ok((file, path))
}

/// The directory a file at `path` is written in.
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// The temporary file a store writes before renaming it over `path`, beside it.
fn temp_beside(path: &Path) -> std::io::Result<tempfile::NamedTempFile> {
    tempfile::Builder::new()
        .prefix(".lffc-memory-")
        .suffix(".tmp")
        .tempfile_in(parent_dir(path))
}

/// Checks, when a run starts, that [`store_checked`] will be able to write `path` at its end
/// (its lock file opens and its directory takes a new file), so that a trial's learning is not
/// lost when it completes. Leaves the lock file, as a store does, and nothing else.
pub fn check_storable(path: &Path) -> Result<(), String> {
    open_lock_file(path)?;
    temp_beside(path).map(drop).map_err(|e| {
        format!(
            "memory file {}: its directory takes no new file, so the trial's learning could \
                 not be stored: {e}",
            path.display()
        )
    })
}

impl MemoryLock {
    /// Waits for the lock: another process holds it only for the few milliseconds of a store.
    pub fn acquire(memory: &Path) -> Result<MemoryLock, String> {
        let (file, path) = open_lock_file(memory)?;
        match file.lock() {
            Ok(()) => Ok(MemoryLock { _file: file, path }),
            Err(e) => Err(format!(
                "memory file {}: cannot lock {}: {e}",
                memory.display(),
                path.display()
            )),
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// The trial a memory file at `path` holds now (1 when there is none), to check under the lock
/// that nobody wrote it since it was read.
fn trial_on_disk(path: &Path) -> Result<u32, String> {
    match std::fs::read(path) {
        Ok(b) => LearningMemory::from_bytes(&b)
            .map(|m| m.next_trial())
            .map_err(|e| format!("memory file {}: {e}", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(1),
        Err(e) => Err(format!("memory file {}: {e}", path.display())),
    }
}

/// [`store`] for a run that started from trial `read_trial` of `path`: under the file's lock,
/// and refused (nothing written) when the file no longer holds that trial, because another run
/// stored its trial meanwhile.
pub fn store_checked(path: &Path, mem: &LearningMemory, read_trial: u32) -> Result<(), String> {
    let lock = MemoryLock::acquire(path)?;
    let now = trial_on_disk(path)?;
    // The same trial stored again (a run restored from an FMU state and terminated once more)
    // loses nothing: the file already holds exactly this memory.
    if now != read_trial && std::fs::read(path).ok() == Some(mem.to_bytes()?) {
        return Ok(());
    }
    if now != read_trial {
        return Err(format!(
            "memory file {} was updated by another run while this one learned (this run started \
             from trial {read_trial}, the file now prepares trial {now}): not overwriting it; \
             run learning trials on one memory file one at a time (lock {})",
            path.display(),
            lock.path().display()
        ));
    }
    store(path, mem)
}

/// Writes `mem` to `path` atomically (temp file in the same directory, fsync, rename).
pub fn store(path: &Path, mem: &LearningMemory) -> Result<(), String> {
    let bytes = mem.to_bytes()?;
    let dir = parent_dir(path);
    let ctx = |e: std::io::Error| format!("writing memory file {}: {e}", path.display());
    let mut tmp = temp_beside(path).map_err(ctx)?;
    tmp.write_all(&bytes).map_err(ctx)?;
    // tempfile creates 0600; keep the old file's mode, or the usual 0644 for a new one.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(path).map_or(0o644, |m| m.permissions().mode());
        std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(mode)).map_err(ctx)?;
    }
    tmp.as_file().sync_all().map_err(ctx)?;
    tmp.persist(path).map_err(|e| ctx(e.error))?;
    // Make the rename itself durable.
    std::fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(ctx)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bspline::BSplineNetwork;
    use crate::lffc::LearningFilter;
    use crate::operating_point::NOMINAL_INPUTS;

    fn setup() -> LearningSetup {
        LearningSetup {
            ts: 1.0,
            samples: 100,
            controller: ControllerKind::C1,
            law: LearningLaw::new(
                LearningFilter::Bsn(BSplineNetwork::new(9, 2).unwrap()),
                [0.1, 0.1],
            )
            .unwrap(),
            nominal: NOMINAL_INPUTS,
        }
    }

    fn learned() -> LearningMemory {
        let fb = [
            (0..100).map(|k| (k as f64 * 0.1).sin()).collect(),
            vec![0.5; 100],
        ];
        LearningMemory::first(setup())
            .learn(fb, &InputLimits::default())
            .unwrap()
    }

    #[test]
    fn round_trip_through_a_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mem.bin");
        assert_eq!(
            load(&path, &setup()).unwrap(),
            None,
            "missing = first trial"
        );
        let mem = learned();
        assert_eq!(mem.next_trial(), 2);
        store(&path, &mem).unwrap();
        assert_eq!(load(&path, &setup()).unwrap(), Some(mem.clone()));
        // Overwrite in place leaves no temp files behind.
        store(
            &path,
            &mem.learn(mem.last_feedback.clone(), &InputLimits::default())
                .unwrap(),
        )
        .unwrap();
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1);
        assert_eq!(load(&path, &setup()).unwrap().unwrap().next_trial(), 3);
    }

    #[test]
    fn two_runs_from_one_trial_store_once_and_the_second_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mem.bin");
        // Both runs start from "no memory" (trial 1) and learn different things.
        let a = learned();
        let b = LearningMemory::first(setup())
            .learn([vec![-1.0; 100], vec![2.0; 100]], &InputLimits::default())
            .unwrap();
        assert_ne!(a, b);
        store_checked(&path, &a, 1).unwrap();
        let e = store_checked(&path, &b, 1).unwrap_err();
        assert!(
            e.contains("updated by another run") && e.contains("started from trial 1"),
            "{e}"
        );
        assert_eq!(
            load(&path, &setup()).unwrap(),
            Some(a.clone()),
            "a's trial kept"
        );
        // A run that started from what a stored goes on.
        let c = a
            .learn(a.last_feedback.clone(), &InputLimits::default())
            .unwrap();
        store_checked(&path, &c, 2).unwrap();
        assert_eq!(load(&path, &setup()).unwrap().unwrap().next_trial(), 3);
    }

    #[test]
    fn a_store_waits_for_the_lock_another_holder_has() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mem.bin");
        let held = MemoryLock::acquire(&path).unwrap();
        let p2 = path.clone();
        let t0 = std::time::Instant::now();
        let writer = std::thread::spawn(move || {
            store_checked(&p2, &learned(), 1).unwrap();
            t0.elapsed()
        });
        std::thread::sleep(std::time::Duration::from_millis(300));
        assert!(!path.exists(), "nothing written while the lock is held");
        drop(held);
        let waited = writer.join().unwrap();
        assert!(waited.as_millis() >= 300, "{waited:?}");
        assert_eq!(load(&path, &setup()).unwrap().unwrap().next_trial(), 2);
        assert!(lock_path(&path).exists(), "the lock file stays");
    }

    /// In a child process (this test binary re-run): store trial after trial until killed.
    #[test]
    fn sigkill_in_the_middle_of_writing_leaves_the_previous_memory_loadable() {
        if let Some(p) = std::env::var_os("LFFC_MEMORY_WRITER") {
            let path = PathBuf::from(p);
            // from what the last (killed) writer left, so the trials only go up
            let mut mem = load(&path, &setup()).unwrap().unwrap();
            loop {
                mem = mem
                    .learn(mem.last_feedback.clone(), &InputLimits::default())
                    .unwrap();
                store(&path, &mem).unwrap();
            }
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mem.bin");
        store(&path, &learned()).unwrap();
        let exe = std::env::current_exe().unwrap();
        let mut last = 2;
        for round in 0..12u64 {
            let mut child = std::process::Command::new(&exe)
                .args(["--exact", "memory::tests::sigkill_in_the_middle_of_writing_leaves_the_previous_memory_loadable", "--nocapture", "--test-threads=1"])
                .env("LFFC_MEMORY_WRITER", &path)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap();
            // a different moment of the write cycle each round
            std::thread::sleep(std::time::Duration::from_millis(40 + 17 * round));
            child.kill().unwrap(); // SIGKILL on Unix
            child.wait().unwrap();
            let mem = load(&path, &setup())
                .unwrap_or_else(|e| panic!("round {round}: {e}"))
                .expect("the memory is still there");
            assert!(mem.next_trial() >= last, "round {round}: went back");
            last = mem.next_trial();
        }
        assert!(last > 2, "the writer wrote at all");
    }

    fn assert_refused(bytes: &[u8], needle: &str) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mem.bin");
        std::fs::write(&path, bytes).unwrap();
        let e = load(&path, &setup()).unwrap_err();
        assert!(e.contains(needle), "{e}");
        assert!(e.contains("mem.bin"), "names the file: {e}");
        assert_eq!(std::fs::read(&path).unwrap(), bytes, "file untouched");
    }

    #[test]
    fn corrupt_truncated_foreign_and_newer_files_are_refused_untouched() {
        let good = learned().to_bytes().unwrap();
        let mut flipped = good.clone();
        flipped[HEADER_LEN + 40] ^= 0x10;
        assert_refused(&flipped, "checksum");
        assert_refused(&good[..good.len() - 7], "truncated");
        assert_refused(&good[..10], "truncated");
        assert_refused(b"hello world, not a memory", "magic");
        let mut newer = good.clone();
        newer[8] = (FORMAT_VERSION + 1) as u8;
        assert_refused(&newer, &format!("version {}", FORMAT_VERSION + 1));
    }

    #[test]
    fn mismatched_setup_is_refused_with_the_difference_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mem.bin");
        store(&path, &learned()).unwrap();
        let before = std::fs::read(&path).unwrap();
        let mut other = setup();
        other.ts = 2.0;
        other.controller = ControllerKind::C2;
        let e = load(&path, &other).unwrap_err();
        assert!(
            e.contains("Ts 1 s vs 2 s") && e.contains("controller 1 vs 2"),
            "{e}"
        );
        assert_eq!(std::fs::read(&path).unwrap(), before);
    }

    #[test]
    fn shape_errors_in_a_valid_checksum_are_refused() {
        let mut mem = learned();
        mem.feedforward[0].pop();
        let e = LearningMemory::from_bytes(&mem.to_bytes().unwrap()).unwrap_err();
        assert!(e.contains("samples"), "{e}");
    }

    /// The index-optimal law's safeguard (`crate::ilc` module doc) on C1's recorded standard
    /// trial and the shipped model: a trial whose objective rose sends the next one back to the
    /// best trial's feedforward plus exactly half the step just tried; a trial that beats the
    /// best becomes the best and the law steps afresh from it.
    #[test]
    fn the_index_law_backs_off_half_the_step_when_the_objective_rises() {
        use crate::ilc::{ClosedLoopModel, IndexOptimalSetup, LiftedModel, Trial, index_objective};
        let (e1, v1) = crate::ilc::parse_trial_csv(include_str!(
            "../../tests/data/controller/c1_standard_trial.csv"
        ))
        .unwrap();
        let n = e1[0].len();
        let model =
            ClosedLoopModel::from_json(include_str!("../resources/c1_closed_loop.json")).unwrap();
        let q = crate::fmu::DEFAULT_ILC_INDEX_Q_TSEC;
        let law = LearningLaw::new(
            LearningFilter::IndexOptimal(IndexOptimalSetup {
                prox: crate::fmu::DEFAULT_ILC_PROX,
                q_tsec: q,
                model: model.fingerprint(),
            }),
            [0.0, 0.0],
        )
        .unwrap();
        let setup = LearningSetup {
            samples: n as u32,
            law,
            ..setup()
        };
        let lifted = LiftedModel::new(&model, n, 1.0).unwrap();
        let ilc = ModelUpdate::Index(LiftedModel::new(&model, n, 1.0).unwrap());
        let limits = InputLimits::default();
        let scaled =
            |x: &Trial, f: f64| -> Trial { x.clone().map(|c| c.iter().map(|v| v * f).collect()) };
        // the feedback that, with the feedforward in force, gives C1's plant inputs again
        let feedback = |m: &LearningMemory| -> Trial {
            std::array::from_fn(|j| (0..n).map(|k| v1[j][k] - m.feedforward[j][k]).collect())
        };
        let m1 = LearningMemory::first(setup)
            .learn_from(v1.clone(), e1.clone(), &limits, Some(&ilc))
            .unwrap();
        let b1 = m1.best.clone().unwrap();
        let reference = m1.reference.unwrap();
        assert_eq!(b1.objective, index_objective(&e1, &v1, &reference, q, 1.0));
        assert!(
            (b1.objective - (1.0 + q / 2.0 * e1[0].iter().map(|x| x * x).sum::<f64>())).abs()
                < 1e-12
        );
        assert_eq!(
            b1.step, m1.feedforward,
            "the first step is from no feedforward"
        );
        assert!(!BestTrial::backed_off(&m1));
        // worse errors at the same inputs: the objective rose
        let m2 = m1
            .learn_from(feedback(&m1), scaled(&e1, 1.5), &limits, Some(&ilc))
            .unwrap();
        assert!(BestTrial::backed_off(&m2) && m2.last_objective.unwrap() > b1.objective);
        assert_eq!(m2.feedforward, scaled(&m1.feedforward, 0.5));
        let b2 = m2.best.clone().unwrap();
        assert_eq!(
            (b2.objective, &b2.feedforward),
            (b1.objective, &b1.feedforward)
        );
        // it rises again: a quarter of the first step
        let m3 = m2
            .learn_from(feedback(&m2), scaled(&e1, 1.2), &limits, Some(&ilc))
            .unwrap();
        assert_eq!(m3.feedforward, scaled(&m1.feedforward, 0.25));
        // better errors: this trial is the best, and the law steps from its feedforward
        let m4 = m3
            .learn_from(feedback(&m3), scaled(&e1, 0.5), &limits, Some(&ilc))
            .unwrap();
        let b4 = m4.best.clone().unwrap();
        assert!(!BestTrial::backed_off(&m4) && b4.objective < b1.objective);
        assert_eq!(b4.feedforward, m3.feedforward);
        let expect: Trial = std::array::from_fn(|j| {
            (0..n)
                .map(|k| m4.feedforward[j][k] - m3.feedforward[j][k])
                .collect()
        });
        assert_eq!(b4.step, expect);
        // a fresh step: the law's own from m3's feedforward, the plant inputs as the memory
        // forms them (nominal + feedback + feedforward, within the limits) and m4's errors
        let fb3 = feedback(&m3);
        let v4: Trial = std::array::from_fn(|j| {
            let nom = NOMINAL_INPUTS[j];
            (0..n)
                .map(|k| {
                    (nom + fb3[j][k] + m3.feedforward[j][k]).clamp(limits.min[j], limits.max[j])
                        - nom
                })
                .collect()
        });
        let direct = lifted
            .next_feedforward_index(
                &m3.feedforward,
                &v4,
                &scaled(&e1, 0.5),
                &reference,
                crate::fmu::DEFAULT_ILC_PROX,
                q,
                NOMINAL_INPUTS,
                &limits,
            )
            .unwrap();
        assert_eq!(m4.feedforward, direct);
        // a rise from a best trial that has a feedforward: back to it, half its step
        let m5 = m4
            .learn_from(feedback(&m4), scaled(&e1, 0.9), &limits, Some(&ilc))
            .unwrap();
        assert!(BestTrial::backed_off(&m5));
        let half: Trial = std::array::from_fn(|j| {
            (0..n)
                .map(|k| b4.feedforward[j][k] + 0.5 * b4.step[j][k])
                .collect()
        });
        assert_eq!(m5.feedforward, half);
        assert_ne!(m5.feedforward, scaled(&m4.feedforward, 0.5));
        // the memory round-trips its safeguard; a short best trial in a file is refused
        assert_eq!(
            LearningMemory::from_bytes(&m5.to_bytes().unwrap()).unwrap(),
            m5
        );
        let mut bad = m5.clone();
        bad.best.as_mut().unwrap().step[1].pop();
        let err = LearningMemory::from_bytes(&bad.to_bytes().unwrap()).unwrap_err();
        assert!(err.contains("best trial's step"), "{err}");
        // the other laws keep no best trial
        let other = learned();
        assert!(other.best.is_none() && other.last_objective.is_none());
    }
}
