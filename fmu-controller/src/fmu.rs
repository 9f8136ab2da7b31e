//! FMI 2.0 Co-Simulation binding: `PidLffcController.fmu`, through the `fmi2::export` contract.
//!
//! Timing semantics (also in the XML's description):
//! - The controller samples at `t_k = startTime + k Ts`.
//! - `fmi2DoStep(t_k, h)` with `h = q Ts` (q >= 1 an integer, checked with a relative tolerance
//!   of 1e-9) takes the q samples `t_k .. t_k + (q-1) Ts` with the inputs held at the values set
//!   before the call; afterwards the outputs are the command of the last of them. A step of `q Ts`
//!   is therefore exactly `q` steps of `Ts` with held inputs. Other `h` are refused (fmi2Error).
//! - With `h = Ts` the outputs after `fmi2DoStep(t_k, Ts)` are `u(t_k)`, computed from `y(t_k)`:
//!   a controller-first Gauss-Seidel master sets `y(t_k)`, steps the controller, reads `u(t_k)`
//!   and holds it on the plant over `[t_k, t_k + Ts)`: sample-and-hold without extra delay.
//! - In Initialization Mode (and before the first step) outputs are computed on demand from the
//!   current inputs, without touching the controller's state: they are what the first
//!   `fmi2DoStep` will output if the inputs do not change.
//!
//! Learning memory (see [`crate::memory`]): with `lffc > 0` and `memory_file` set, the memory is
//! loaded when the run is prepared (first Get in Initialization Mode, or ExitInitializationMode);
//! a missing file is trial 1, a bad one an error there. At `fmi2Terminate` after a completed trial
//! (all `trial_length / Ts` samples taken) with `learn`, the next feedforward is written
//! atomically; an early stop logs a warning and writes nothing. The memory is part of the FMU
//! state, so Get/Set/Serialize FMUstate carry it.
//!
//! A master may save the state before every step, so a copy must be cheap: the memory (read-only
//! during a trial) is shared behind an `Arc`, and the trial's record is a `Record`, whose copies
//! share one append-only buffer. The serialized state is the same as with plain values.
//!
//! Units: temperatures cross the boundary in degC (`TSH` in K) and are held in K inside.

use crate::bspline::BSplineNetwork;
use crate::feedback::{ControllerKind, Feedback};
use crate::ilc::{
    ClosedLoopModel, IlcWeights, IndexOptimalSetup, LiftedModel, ModelUpdate, NormOptimal,
    NormOptimalSetup,
};
use crate::lffc::{LearningFilter, LearningLaw};
use crate::lowpass::ZeroPhaseLowPass;
use crate::memory::{self, LearningMemory, LearningSetup};
use crate::operating_point::{AV, InputLimits, N, NOMINAL_INPUTS, TSEC, TSH, ZERO_CELSIUS_K};
use crate::pid::PidGains;
use crate::tuning::{IDENTIFIED_MODELS, default_tuning};
use fmi2::{InstanceContext, Level, Log, Model, StepOutcome};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};

/// Value references generated from the XML at build time.
#[allow(dead_code)]
pub mod vr {
    include!(concat!(env!("OUT_DIR"), "/vr.rs"));
}

/// Relative tolerance on "h is a multiple of Ts" and on times (fmpy computes `t0 + n h`).
const TIME_RTOL: f64 = 1e-9;

/// Whether a step ending at `end` samples the instant `start + k Ts`: it samples every instant
/// before its end, so the last sample of a step to `stopTime` is the last instant before it.
fn samples_instant(start: f64, ts: f64, k: u64, end: f64) -> bool {
    start + k as f64 * ts < end - TIME_RTOL * end.abs().max(1.0)
}
/// Samples of one learning trial at most (11.6 days at Ts = 1 s; the benchmark's is 1 200).
pub const MAX_TRIAL_SAMPLES: u64 = 1_000_000;
/// What a trial keeps per sample: the memory's feedforward, last feedback and last error and
/// the run's record (2 + 2 + 2 + 4 reals), before the learning law's own work space.
const BYTES_PER_SAMPLE: u64 = 10 * 8;

const CTL_C1: usize = 0;
const CTL_C2: usize = 1;
const CTL_PI: usize = 2;

#[derive(Clone, Copy)]
enum GainField {
    Kp,
    Ti,
    Td,
    N,
    B,
    C,
}

/// Where each tunable gain lives: `(value reference, controller, loop, field)`.
const GAIN_TABLE: [(u32, usize, usize, GainField); 30] = {
    use GainField::*;
    [
        (vr::C1_TSEC_KP, CTL_C1, TSEC, Kp),
        (vr::C1_TSEC_TI, CTL_C1, TSEC, Ti),
        (vr::C1_TSEC_TD, CTL_C1, TSEC, Td),
        (vr::C1_TSEC_N, CTL_C1, TSEC, N),
        (vr::C1_TSEC_B, CTL_C1, TSEC, B),
        (vr::C1_TSEC_C, CTL_C1, TSEC, C),
        (vr::C1_TSH_KP, CTL_C1, TSH, Kp),
        (vr::C1_TSH_TI, CTL_C1, TSH, Ti),
        (vr::C1_TSH_TD, CTL_C1, TSH, Td),
        (vr::C1_TSH_N, CTL_C1, TSH, N),
        (vr::C1_TSH_B, CTL_C1, TSH, B),
        (vr::C1_TSH_C, CTL_C1, TSH, C),
        (vr::C2_TSEC_KP, CTL_C2, TSEC, Kp),
        (vr::C2_TSEC_TI, CTL_C2, TSEC, Ti),
        (vr::C2_TSEC_TD, CTL_C2, TSEC, Td),
        (vr::C2_TSEC_N, CTL_C2, TSEC, N),
        (vr::C2_TSEC_B, CTL_C2, TSEC, B),
        (vr::C2_TSEC_C, CTL_C2, TSEC, C),
        (vr::C2_TSH_KP, CTL_C2, TSH, Kp),
        (vr::C2_TSH_TI, CTL_C2, TSH, Ti),
        (vr::C2_TSH_TD, CTL_C2, TSH, Td),
        (vr::C2_TSH_N, CTL_C2, TSH, N),
        (vr::C2_TSH_B, CTL_C2, TSH, B),
        (vr::C2_TSH_C, CTL_C2, TSH, C),
        (vr::PISTAR_TSEC_KP, CTL_PI, TSEC, Kp),
        (vr::PISTAR_TSEC_TI, CTL_PI, TSEC, Ti),
        (vr::PISTAR_TSEC_B, CTL_PI, TSEC, B),
        (vr::PISTAR_TSH_KP, CTL_PI, TSH, Kp),
        (vr::PISTAR_TSH_TI, CTL_PI, TSH, Ti),
        (vr::PISTAR_TSH_B, CTL_PI, TSH, B),
    ]
};

fn gain_slot(g: &mut PidGains, f: GainField) -> &mut f64 {
    match f {
        GainField::Kp => &mut g.kp,
        GainField::Ti => &mut g.ti,
        GainField::Td => &mut g.td,
        GainField::N => &mut g.n,
        GainField::B => &mut g.b,
        GainField::C => &mut g.c,
    }
}

/// Every parameter as set by the importer; defaults are the XML start values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Parameters {
    pub controller: i32,
    pub lffc: i32,
    pub gamma: f64,
    /// Per-channel factors `[Av, N]` on `gamma`.
    pub gamma_factor: [f64; 2],
    pub tau: f64,
    /// Q-filter time constant (s) of the learning update, 0 = none (the paper's law).
    pub q_tau: f64,
    /// Forgetting factor of the learning update in [0, 1), 0 = none (the paper's law).
    pub forgetting: f64,
    pub bsn_m: i32,
    pub bsn_dilation: i32,
    pub ts: f64,
    pub trial_length: f64,
    /// Shared, not copied, with each saved state.
    pub memory_file: Arc<str>,
    pub learn: bool,
    pub nominal: [f64; 2],
    /// `[C1, C2, PI*][loop TSEC, loop TSH]`.
    pub gains: [[PidGains; 2]; 3],
    /// C2 decoupler `[input][loop]`.
    pub decoupler: [[f64; 2]; 2],
    /// Closed-loop model of the norm-optimal laws (`lffc = 3`, `4`); empty = the FMU's resource.
    pub model_file: Arc<str>,
    /// Weights of the norm-optimal law (`lffc = 3`).
    pub ilc: IlcWeights,
    /// Trial-to-trial weight of the index-optimal law (`lffc = 4`).
    pub ilc_prox: f64,
    /// Its weight of the squared Tsec_evap_out error added to J.
    pub ilc_index_q_tsec: f64,
}

/// The closed-loop model shipped in the FMU's `resources/` (C1 around the nominal plant).
pub const MODEL_RESOURCE: &str = "c1_closed_loop.json";

/// Start values of the norm-optimal weights (the XML's): chosen on the nominal plant and the
/// standard scenario by the rule of `harness/src/pid2018/campaign.rs` (`C6_ITERATIONS`;
/// README, "C6").
pub const DEFAULT_ILC_WEIGHTS: IlcWeights = IlcWeights {
    q: [1.0, 0.1],
    r: [1e-5, 1e-4],
    s: [1.0, 0.3],
};

/// Start values of `ilc_prox` and `ilc_index_q_Tsec` (the XML's), chosen on the nominal plant
/// and the standard scenario by the rule of `harness/src/pid2018/campaign.rs` (`C6_ITERATIONS`).
pub const DEFAULT_ILC_PROX: f64 = 1e-6;
pub const DEFAULT_ILC_INDEX_Q_TSEC: f64 = 0.3;

impl Default for Parameters {
    fn default() -> Self {
        let t = default_tuning(&IDENTIFIED_MODELS).expect("identified models are regular");
        Self {
            controller: 1,
            lffc: 0,
            gamma: 0.1,
            gamma_factor: [1.0, 1.0],
            tau: 0.0,
            q_tau: 0.0,
            forgetting: 0.0,
            bsn_m: 9,
            bsn_dilation: 2,
            ts: 1.0,
            trial_length: 1200.0,
            memory_file: Arc::from(""),
            learn: true,
            nominal: NOMINAL_INPUTS,
            gains: [t.c1, t.c2, t.pi_star],
            decoupler: t.c2_decoupler,
            model_file: Arc::from(""),
            ilc: DEFAULT_ILC_WEIGHTS,
            ilc_prox: DEFAULT_ILC_PROX,
            ilc_index_q_tsec: DEFAULT_ILC_INDEX_Q_TSEC,
        }
    }
}

impl Parameters {
    fn kind(&self) -> Result<ControllerKind, String> {
        ControllerKind::from_code(self.controller)
    }

    fn active_gains(&self) -> Result<[PidGains; 2], String> {
        Ok(self.gains[(self.kind()?.code() - 1) as usize])
    }

    /// The learning law; `model` is the closed-loop model `lffc = 3` learns through.
    fn law(&self, model: Option<&ClosedLoopModel>) -> Result<LearningLaw, String> {
        let filter = match self.lffc {
            0 => LearningFilter::None,
            1 => {
                let m = usize::try_from(self.bsn_m)
                    .map_err(|_| format!("bsn_m must be >= 1, got {}", self.bsn_m))?;
                let d = usize::try_from(self.bsn_dilation)
                    .map_err(|_| format!("bsn_dilation must be >= 2, got {}", self.bsn_dilation))?;
                LearningFilter::Bsn(BSplineNetwork::new(m, d)?)
            }
            2 => LearningFilter::Lpf(ZeroPhaseLowPass::new(self.tau, self.ts)?),
            3 | 4 => {
                let model = model.ok_or_else(|| {
                    format!(
                        "lffc = {} needs a closed-loop model (model_file)",
                        self.lffc
                    )
                })?;
                if model.controller != self.controller {
                    return Err(format!(
                        "the closed-loop model was identified around controller {}, this run \
                         uses controller {} (C6 is C1 + the index-optimal law)",
                        model.controller, self.controller
                    ));
                }
                // checked here, at initialization, not first at the end of a whole trial
                model.check_ts(self.ts)?;
                let itae_end = crate::ilc::ITAE_WINDOWS
                    .iter()
                    .map(|(_, tc, tw)| tc + tw)
                    .fold(0.0, f64::max);
                if self.lffc == 4 && self.trial_length < itae_end {
                    return Err(format!(
                        "lffc = 4 minimises the benchmark's J on the standard scenario's timing, \
                         whose last ITAE window ends at {itae_end} s: trial_length must be at \
                         least that, got {} s",
                        self.trial_length
                    ));
                }
                if self.lffc == 3 {
                    self.ilc.check()?;
                    LearningFilter::NormOptimal(NormOptimalSetup {
                        weights: self.ilc,
                        model: model.fingerprint(),
                    })
                } else {
                    crate::ilc::check_index_weights(self.ilc_prox, self.ilc_index_q_tsec)?;
                    LearningFilter::IndexOptimal(IndexOptimalSetup {
                        prox: self.ilc_prox,
                        q_tsec: self.ilc_index_q_tsec,
                        model: model.fingerprint(),
                    })
                }
            }
            other => {
                return Err(format!(
                    "lffc must be 0 (none), 1 (BSN), 2 (LPF), 3 (norm-optimal ILC) or 4 (index-optimal \
                     ILC), got {other}"
                ));
            }
        };
        LearningLaw::new(
            filter,
            [
                self.gamma * self.gamma_factor[AV],
                self.gamma * self.gamma_factor[N],
            ],
        )?
        .with_q_filter(self.q_tau, self.ts)?
        .with_forgetting(self.forgetting)
    }

    /// Samples per trial; `trial_length` must be a positive multiple of `Ts`.
    fn samples(&self) -> Result<u32, String> {
        let q = self.trial_length / self.ts;
        let n = q.round();
        if !(q.is_finite() && n >= 1.0 && (q - n).abs() <= TIME_RTOL * n) {
            return Err(format!(
                "trial_length {} s must be a positive multiple of Ts = {} s",
                self.trial_length, self.ts
            ));
        }
        // The trial is held in memory whole: an allocation that fails aborts the host process,
        // which no error status could report.
        if n > MAX_TRIAL_SAMPLES as f64 {
            return Err(format!(
                "trial_length {:?} s is {n:e} samples of Ts = {} s; a learning trial has at \
                 most {MAX_TRIAL_SAMPLES} (about {} MB of learning memory)",
                self.trial_length,
                self.ts,
                MAX_TRIAL_SAMPLES * BYTES_PER_SAMPLE / 1_000_000
            ));
        }
        Ok(n as u32)
    }
}

/// Outputs of one sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct Sample {
    command: [f64; 2],
    feedback: [f64; 2],
    feedforward: [f64; 2],
}

/// Channels of a [`Record`].
const REC: usize = 4;

/// Per sample taken, the applied feedback `u_C` `[Av, N]` and the tracking error `r - y` `[Tsec,
/// TSH]` (K), channels in that order ([`REC`]); append-only during a trial.
///
/// Copies share one buffer (a saved FMU state costs a reference count, not the samples): each
/// holder sees the first `len` samples, which never change. A holder appending where the buffer
/// already goes further (a state restored after the step it saved was taken) continues on a copy
/// of its own samples. Serialized as `[Vec<f64>; 4]`.
#[derive(Clone)]
struct Record {
    shared: Arc<Mutex<[Vec<f64>; REC]>>,
    len: usize,
}

impl Record {
    fn with_capacity(n: usize) -> Self {
        Self::from_vecs(std::array::from_fn(|_| Vec::with_capacity(n)))
    }

    fn from_vecs(v: [Vec<f64>; REC]) -> Self {
        let len = v[0].len();
        Record {
            shared: Arc::new(Mutex::new(v)),
            len,
        }
    }

    fn buffer(&self) -> MutexGuard<'_, [Vec<f64>; REC]> {
        self.shared.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn push(&mut self, v: [f64; REC]) {
        let mut buf = self.buffer();
        if buf[0].len() == self.len {
            for (ch, x) in buf.iter_mut().zip(v) {
                ch.push(x);
            }
            drop(buf);
            self.len += 1;
            return;
        }
        let cap = buf[0].capacity().max(self.len + 1);
        let own = std::array::from_fn(|ch| {
            let mut c = Vec::with_capacity(cap);
            c.extend_from_slice(&buf[ch][..self.len]);
            c.push(v[ch]);
            c
        });
        drop(buf);
        *self = Self::from_vecs(own);
    }

    fn to_vecs(&self) -> [Vec<f64>; REC] {
        let buf = self.buffer();
        std::array::from_fn(|ch| buf[ch][..self.len].to_vec())
    }
}

impl PartialEq for Record {
    fn eq(&self, other: &Self) -> bool {
        if Arc::ptr_eq(&self.shared, &other.shared) {
            return self.len == other.len;
        }
        let (a, b) = (self.buffer(), other.buffer());
        self.len == other.len && (0..REC).all(|ch| a[ch][..self.len] == b[ch][..other.len])
    }
}

impl std::fmt::Debug for Record {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.to_vecs().fmt(f)
    }
}

impl Serialize for Record {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let buf = self.buffer();
        let v: [&[f64]; REC] = std::array::from_fn(|ch| &buf[ch][..self.len]);
        v.serialize(s)
    }
}

impl<'de> Deserialize<'de> for Record {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = <[Vec<f64>; REC]>::deserialize(d)?;
        if v.iter().any(|ch| ch.len() != v[0].len()) {
            return Err(serde::de::Error::custom(
                "the record's channels differ in length",
            ));
        }
        Ok(Self::from_vecs(v))
    }
}

/// A prepared run: the controller, the memory in use and the record of this trial.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Run {
    feedback: Feedback,
    /// Present when learning feedforward is on (`lffc > 0`); read-only during the trial.
    memory: Option<Arc<LearningMemory>>,
    memory_path: Option<Arc<Path>>,
    /// The closed-loop model of the norm-optimal laws (`lffc = 3`, `4` only).
    model: Option<Arc<ClosedLoopModel>>,
    /// Applied feedback `u_C` and tracking error per sample taken (learning runs only).
    record: Record,
    /// Index of the next sample.
    k: u64,
    last: Option<Sample>,
    /// The memory after this trial, once learned at terminate.
    learned: Option<Arc<LearningMemory>>,
    /// Messages of the preparation, sent at ExitInitializationMode (a Get may prepare earlier).
    pending_log: Vec<String>,
    /// The off-grid warning was given (once a run; not part of the FMU state).
    #[serde(skip)]
    off_grid_warned: bool,
}

/// The controller FMU's model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PidLffcController {
    params: Parameters,
    /// Measurements `[TSEC, TSH]` in K.
    y: [f64; 2],
    /// References `[TSEC, TSH]` in K.
    r: [f64; 2],
    start_time: f64,
    stop_time: Option<f64>,
    initialized: bool,
    run: Option<Run>,
    /// The unzipped `resources/` folder, where the default closed-loop model lives.
    resources: Option<PathBuf>,
}

impl PidLffcController {
    fn prepare(&mut self) -> Result<&mut Run, String> {
        if self.run.is_none() {
            self.run = Some(self.build_run()?);
        }
        Ok(self.run.as_mut().expect("just built"))
    }

    /// The closed-loop model from `model_file`, or from the FMU's resources when it is empty.
    fn load_model(&self) -> Result<ClosedLoopModel, String> {
        let path = if self.params.model_file.is_empty() {
            match &self.resources {
                Some(dir) => dir.join(MODEL_RESOURCE),
                None => {
                    return Err(format!(
                        "lffc = {}: model_file is empty and the importer gave no resources \
                         folder to find {MODEL_RESOURCE} in; set model_file",
                        self.params.lffc
                    ));
                }
            }
        } else {
            PathBuf::from(&*self.params.model_file)
        };
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("closed-loop model {}: {e}", path.display()))?;
        ClosedLoopModel::from_json(&text)
            .map_err(|e| format!("closed-loop model {}: {e}", path.display()))
    }

    fn build_run(&self) -> Result<Run, String> {
        let p = &self.params;
        if !(p.ts.is_finite() && p.ts > 0.0) {
            return Err(format!("Ts must be > 0 s, got {}", p.ts));
        }
        if p.nominal.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "nominal inputs must be finite, got {:?}",
                p.nominal
            ));
        }
        let limits = InputLimits::default();
        for ch in [AV, N] {
            if p.nominal[ch] < limits.min[ch] || p.nominal[ch] > limits.max[ch] {
                return Err(format!(
                    "nominal input {} = {} lies outside its limits [{}, {}]",
                    ["Av_nominal", "N_nominal"][ch],
                    p.nominal[ch],
                    limits.min[ch],
                    limits.max[ch]
                ));
            }
        }
        let kind = p.kind()?;
        let feedback = Feedback::new(kind, p.active_gains()?, p.decoupler, p.ts, limits)?;
        let model = if matches!(p.lffc, 3 | 4) {
            Some(Arc::new(self.load_model()?))
        } else {
            None
        };
        let law = p.law(model.as_deref())?;
        let path = (!p.memory_file.is_empty()).then(|| PathBuf::from(&*p.memory_file));
        let mut messages = Vec::new();
        let (memory, memory_path) = if law.is_active() {
            let samples = p.samples()?;
            if let Some(stop) = self.stop_time {
                let end = self.start_time + samples as f64 * p.ts;
                if stop > end + TIME_RTOL * end.abs().max(1.0) {
                    return Err(format!(
                        "stopTime {stop} s lies beyond the end of the learning trial at {end} s \
                         (startTime + trial_length)"
                    ));
                }
            }
            let setup = LearningSetup {
                ts: p.ts,
                samples,
                controller: kind,
                law,
                nominal: p.nominal,
            };
            // learn = false replays: say so where the file is named, or a user who meant to
            // learn sees the iteration stay at 1 with no reason given
            let replay = if p.learn {
                ""
            } else {
                "; learn = false: it is only read, and not updated at the trial's end"
            };
            let mem = match &path {
                Some(path) => match memory::load(path, &setup)? {
                    Some(m) => {
                        messages.push(format!(
                            "loaded learning memory {} (trial {}){replay}",
                            path.display(),
                            m.next_trial()
                        ));
                        m
                    }
                    None => {
                        messages.push(format!(
                            "no learning memory at {}: trial 1{replay}",
                            path.display()
                        ));
                        LearningMemory::first(setup)
                    }
                },
                None => LearningMemory::first(setup),
            };
            // After the load (a refused file is left without a new lock beside it), and only
            // for a run that stores: learn = false replays a memory and a stopTime before the
            // last instant stops it early, so neither writes, and a read-only place is fine.
            // The sampler's own rule: a run whose last step samples the trial's last instant
            // completes it, even with stopTime short of startTime + trial_length.
            let completes = self.stop_time.is_none_or(|stop| {
                samples_instant(self.start_time, p.ts, u64::from(samples) - 1, stop)
            });
            if let (Some(path), true) = (&path, p.learn && completes) {
                memory::check_storable(path)?;
            }
            (Some(Arc::new(mem)), path.map(Arc::from))
        } else {
            (None, None)
        };
        let n = memory.as_ref().map_or(0, |m| m.setup.samples as usize);
        Ok(Run {
            feedback,
            memory,
            memory_path,
            model,
            record: Record::with_capacity(n),
            k: 0,
            last: None,
            learned: None,
            pending_log: messages,
            off_grid_warned: false,
        })
    }

    fn feedforward_at(run: &Run, k: u64) -> Result<[f64; 2], String> {
        match &run.memory {
            None => Ok([0.0; 2]),
            Some(m) => {
                let n = m.setup.samples as u64;
                if k >= n {
                    return Err(format!(
                        "sample {k} lies beyond the learning trial of {n} samples \
                         (trial_length); set stopTime <= startTime + trial_length"
                    ));
                }
                Ok([m.feedforward[AV][k as usize], m.feedforward[N][k as usize]])
            }
        }
    }

    fn sample_once(
        run: &mut Run,
        nominal: [f64; 2],
        r: [f64; 2],
        y: [f64; 2],
    ) -> Result<(), String> {
        let ff = Self::feedforward_at(run, run.k)?;
        let s = run
            .feedback
            .step(r, y, [nominal[AV] + ff[AV], nominal[N] + ff[N]]);
        if run.memory.is_some() {
            run.record.push([
                s.feedback[AV],
                s.feedback[N],
                r[TSEC] - y[TSEC],
                r[TSH] - y[TSH],
            ]);
        }
        run.last = Some(Sample {
            command: s.command,
            feedback: s.feedback,
            feedforward: ff,
        });
        run.k += 1;
        Ok(())
    }

    /// The outputs now: the last sample's, or before any sample, what the first would give.
    fn current(&mut self) -> Result<Sample, String> {
        let (nominal, r, y) = (self.params.nominal, self.r, self.y);
        let run = self.prepare()?;
        if let Some(s) = run.last {
            return Ok(s);
        }
        let mut probe = run.clone();
        // Its own record, so the probe's sample does not land in the shared buffer.
        probe.record = Record::with_capacity(1);
        Self::sample_once(&mut probe, nominal, r, y)?;
        Ok(probe.last.expect("sampled"))
    }

    fn set_gain(&mut self, vr: u32, value: f64) -> Option<Result<(), String>> {
        let &(_, ctl, lp, field) = GAIN_TABLE.iter().find(|e| e.0 == vr)?;
        let mut gains = self.params.gains[ctl];
        *gain_slot(&mut gains[lp], field) = value;
        if self.initialized {
            if let Some(run) = &mut self.run
                && run.feedback.kind().code() as usize == ctl + 1
                && let Err(e) = run.feedback.retune(gains)
            {
                return Some(Err(e));
            }
        } else {
            self.run = None;
        }
        self.params.gains[ctl] = gains;
        Some(Ok(()))
    }

    /// Changes before initialization invalidate a prepared run (the memory is reloaded).
    fn changed(&mut self) {
        if !self.initialized {
            self.run = None;
        }
    }
}

/// Samples one fmi2DoStep may take (11.6 days at Ts = 1 s; a PID2018 trial is 1200).
const MAX_SAMPLES_PER_STEP: u64 = 1_000_000;

impl Model for PidLffcController {
    const MODEL_DESCRIPTION: &'static str =
        include_str!("../../modelDescription/PidLffcController.xml");
    // Bump when the serde fields of the struct (or of anything it holds) change.
    const STATE_LAYOUT_VERSION: u32 = 2;

    fn instantiate(ctx: &InstanceContext) -> Result<Self, String> {
        Ok(Self {
            params: Parameters::default(),
            y: [-22.18 + ZERO_CELSIUS_K, 14.65],
            r: [-22.18 + ZERO_CELSIUS_K, 14.65],
            start_time: 0.0,
            stop_time: None,
            initialized: false,
            run: None,
            resources: ctx.resource_dir.clone(),
        })
    }

    fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        _tolerance: Option<f64>,
        _log: &mut dyn Log,
    ) -> Result<(), String> {
        self.start_time = start;
        self.stop_time = stop;
        self.run = None;
        Ok(())
    }

    fn exit_initialization_mode(&mut self, log: &mut dyn Log) -> Result<(), String> {
        for m in std::mem::take(&mut self.prepare()?.pending_log) {
            log.log(Level::Info, "logEvents", &m);
        }
        // Set but never read nor written: most likely a forgotten lffc.
        if self.params.lffc == 0 && !self.params.memory_file.is_empty() {
            log.log(
                Level::Warning,
                "logStatusWarning",
                "memory_file is set but lffc = 0 (no learning): it is neither read nor written",
            );
        }
        self.initialized = true;
        Ok(())
    }

    fn get_real(&mut self, vr: u32) -> Result<f64, String> {
        let p = &self.params;
        let value = match vr {
            vr::TSEC_EVAP_OUT => self.y[TSEC] - ZERO_CELSIUS_K,
            vr::TSH => self.y[TSH],
            vr::TSEC_EVAP_OUT_REF => self.r[TSEC] - ZERO_CELSIUS_K,
            vr::TSH_REF => self.r[TSH],
            vr::GAMMA => p.gamma,
            vr::GAMMA_AV_FACTOR => p.gamma_factor[AV],
            vr::GAMMA_N_FACTOR => p.gamma_factor[N],
            vr::TAU => p.tau,
            vr::Q_TAU => p.q_tau,
            vr::FORGETTING => p.forgetting,
            vr::ILC_Q_TSEC => p.ilc.q[TSEC],
            vr::ILC_Q_TSH => p.ilc.q[TSH],
            vr::ILC_R_AV => p.ilc.r[AV],
            vr::ILC_R_N => p.ilc.r[N],
            vr::ILC_S_AV => p.ilc.s[AV],
            vr::ILC_S_N => p.ilc.s[N],
            vr::ILC_PROX => p.ilc_prox,
            vr::ILC_INDEX_Q_TSEC => p.ilc_index_q_tsec,
            vr::TS => p.ts,
            vr::TRIAL_LENGTH => p.trial_length,
            vr::AV_NOMINAL => p.nominal[AV],
            vr::N_NOMINAL => p.nominal[N],
            vr::C2_D_AV_TSEC => p.decoupler[AV][TSEC],
            vr::C2_D_AV_TSH => p.decoupler[AV][TSH],
            vr::C2_D_N_TSEC => p.decoupler[N][TSEC],
            vr::C2_D_N_TSH => p.decoupler[N][TSH],
            vr::AV | vr::N | vr::AV_FB | vr::N_FB | vr::AV_FF | vr::N_FF => {
                let s = self.current()?;
                match vr {
                    vr::AV => s.command[AV],
                    vr::N => s.command[N],
                    vr::AV_FB => s.feedback[AV],
                    vr::N_FB => s.feedback[N],
                    vr::AV_FF => s.feedforward[AV],
                    _ => s.feedforward[N],
                }
            }
            _ => {
                let &(_, ctl, lp, field) = GAIN_TABLE
                    .iter()
                    .find(|e| e.0 == vr)
                    .ok_or_else(|| format!("no Real variable with value reference {vr}"))?;
                let mut g = p.gains[ctl][lp];
                *gain_slot(&mut g, field)
            }
        };
        Ok(value)
    }

    fn set_real(&mut self, vr: u32, value: f64) -> Result<(), String> {
        // Inputs take effect at the next sample; they never invalidate the run.
        match vr {
            vr::TSEC_EVAP_OUT => self.y[TSEC] = value + ZERO_CELSIUS_K,
            vr::TSH => self.y[TSH] = value,
            vr::TSEC_EVAP_OUT_REF => self.r[TSEC] = value + ZERO_CELSIUS_K,
            vr::TSH_REF => self.r[TSH] = value,
            _ => {
                if let Some(result) = self.set_gain(vr, value) {
                    return result;
                }
                let p = &mut self.params;
                match vr {
                    vr::GAMMA => p.gamma = value,
                    vr::GAMMA_AV_FACTOR => p.gamma_factor[AV] = value,
                    vr::GAMMA_N_FACTOR => p.gamma_factor[N] = value,
                    vr::TAU => p.tau = value,
                    vr::Q_TAU => p.q_tau = value,
                    vr::FORGETTING => p.forgetting = value,
                    vr::ILC_Q_TSEC => p.ilc.q[TSEC] = value,
                    vr::ILC_Q_TSH => p.ilc.q[TSH] = value,
                    vr::ILC_R_AV => p.ilc.r[AV] = value,
                    vr::ILC_R_N => p.ilc.r[N] = value,
                    vr::ILC_S_AV => p.ilc.s[AV] = value,
                    vr::ILC_S_N => p.ilc.s[N] = value,
                    vr::ILC_PROX => p.ilc_prox = value,
                    vr::ILC_INDEX_Q_TSEC => p.ilc_index_q_tsec = value,
                    vr::TS => p.ts = value,
                    vr::TRIAL_LENGTH => p.trial_length = value,
                    vr::AV_NOMINAL => p.nominal[AV] = value,
                    vr::N_NOMINAL => p.nominal[N] = value,
                    vr::C2_D_AV_TSEC => p.decoupler[AV][TSEC] = value,
                    vr::C2_D_AV_TSH => p.decoupler[AV][TSH] = value,
                    vr::C2_D_N_TSEC => p.decoupler[N][TSEC] = value,
                    vr::C2_D_N_TSH => p.decoupler[N][TSH] = value,
                    _ => return Err(format!("Real value reference {vr} cannot be set")),
                }
                self.changed();
            }
        }
        Ok(())
    }

    fn get_integer(&mut self, vr: u32) -> Result<i32, String> {
        let p = &self.params;
        Ok(match vr {
            vr::CONTROLLER => p.controller,
            vr::LFFC => p.lffc,
            vr::BSN_M => p.bsn_m,
            vr::BSN_DILATION => p.bsn_dilation,
            vr::ITERATION => {
                let run = self.prepare()?;
                run.memory.as_ref().map_or(1, |m| m.next_trial() as i32)
            }
            _ => return Err(format!("no Integer variable with value reference {vr}")),
        })
    }

    fn set_integer(&mut self, vr: u32, value: i32) -> Result<(), String> {
        let p = &mut self.params;
        match vr {
            vr::CONTROLLER => p.controller = value,
            vr::LFFC => p.lffc = value,
            vr::BSN_M => p.bsn_m = value,
            vr::BSN_DILATION => p.bsn_dilation = value,
            _ => return Err(format!("Integer value reference {vr} cannot be set")),
        }
        self.changed();
        Ok(())
    }

    fn get_boolean(&mut self, vr: u32) -> Result<bool, String> {
        match vr {
            vr::LEARN => Ok(self.params.learn),
            _ => Err(format!("no Boolean variable with value reference {vr}")),
        }
    }

    fn set_boolean(&mut self, vr: u32, value: bool) -> Result<(), String> {
        match vr {
            vr::LEARN => self.params.learn = value,
            _ => return Err(format!("Boolean value reference {vr} cannot be set")),
        }
        self.changed();
        Ok(())
    }

    fn get_string(&mut self, vr: u32) -> Result<String, String> {
        match vr {
            vr::MEMORY_FILE => Ok(self.params.memory_file.to_string()),
            vr::MODEL_FILE => Ok(self.params.model_file.to_string()),
            _ => Err(format!("no String variable with value reference {vr}")),
        }
    }

    fn set_string(&mut self, vr: u32, value: &str) -> Result<(), String> {
        match vr {
            vr::MEMORY_FILE => self.params.memory_file = Arc::from(value),
            vr::MODEL_FILE => self.params.model_file = Arc::from(value),
            _ => return Err(format!("String value reference {vr} cannot be set")),
        }
        self.changed();
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, log: &mut dyn Log) -> StepOutcome {
        let (ts, nominal, r, y, start) = (
            self.params.ts,
            self.params.nominal,
            self.r,
            self.y,
            self.start_time,
        );
        let run = match self.prepare() {
            Ok(run) => run,
            Err(e) => return StepOutcome::Error(e),
        };
        // A step covering no instant not yet sampled is a no-op by design (README, "FMU timing
        // contract"): the outputs hold and no instant is sampled twice.
        // A sampled controller: one sample at each instant start + k Ts in [t, t + h), with the
        // inputs held over the step as FMI's co-simulation assumes; between instants the
        // outputs hold. Steps need not be multiples of Ts (a master halving a discarded step,
        // a last partial step), but none may skip an instant.
        if !(h.is_finite() && h > 0.0) {
            return StepOutcome::Error(format!("communicationStepSize {h} s must be > 0"));
        }
        let tol = |x: f64| TIME_RTOL * x.abs().max(1.0);
        let next = start + run.k as f64 * ts;
        if t > next + tol(next) {
            return StepOutcome::Error(format!(
                "currentCommunicationPoint {t} s is past the next sample instant {next} s (a \
                 sample would be skipped)"
            ));
        }
        let end = t + h;
        // Found by fmi2-fuzz: h = 1e308 looped here for ever. Bound the work of one step.
        let estimate = ((end - start) / ts).ceil() - run.k as f64;
        if estimate.is_nan() || estimate > MAX_SAMPLES_PER_STEP as f64 {
            return StepOutcome::Error(format!(
                "communicationStepSize {h:?} s covers about {estimate:e} samples of Ts = {ts} s; \
                 at most {MAX_SAMPLES_PER_STEP} per step"
            ));
        }
        let mut samples: u64 = 0;
        while samples_instant(start, ts, run.k + samples, end) {
            samples += 1;
        }
        // An instant strictly inside the step is sampled with the inputs of t, earlier than
        // the instant: say so once, as the communication grid is the master's choice.
        if samples > 0 && next > t + tol(t) && !run.off_grid_warned {
            run.off_grid_warned = true;
            log.log(
                Level::Warning,
                "logStatusWarning",
                &format!(
                    "communication points are off the sample grid start + k Ts (Ts = {ts} s): \
                     the sample at {next} s is taken with the inputs of t = {t} s"
                ),
            );
        }
        // Refuse a step that would run past the trial before taking any of its samples.
        if let Some(m) = &run.memory
            && run.k + samples > m.setup.samples as u64
        {
            return StepOutcome::Error(format!(
                "the step to {end} s runs past the end of the learning trial ({} samples of Ts = \
                 {ts} s); set stopTime <= startTime + trial_length",
                m.setup.samples
            ));
        }
        for _ in 0..samples {
            if let Err(e) = Self::sample_once(run, nominal, r, y) {
                return StepOutcome::Error(e);
            }
        }
        StepOutcome::Ok
    }

    fn terminate(&mut self, log: &mut dyn Log) -> Result<(), String> {
        let learn = self.params.learn;
        let Some(run) = self.run.as_mut() else {
            return Ok(());
        };
        let Some(mem) = &run.memory else {
            return Ok(());
        };
        if !learn {
            return Ok(());
        }
        let n = mem.setup.samples as u64;
        if run.k < n {
            log.log(
                Level::Warning,
                "logStatusWarning",
                &format!(
                    "trial stopped after {} of {n} samples: learning memory not updated",
                    run.k
                ),
            );
            return Ok(());
        }
        let [fb_av, fb_n, e_tsec, e_tsh] = run.record.to_vecs();
        let started = std::time::Instant::now();
        let ilc =
            match &run.model {
                Some(model) if self.params.lffc == 3 => Some(ModelUpdate::Quadratic(
                    NormOptimal::new(model, self.params.ilc, n as usize, mem.setup.ts)?,
                )),
                // lffc 4 uses the model's products only
                Some(model) => Some(ModelUpdate::Index(LiftedModel::new(
                    model,
                    n as usize,
                    mem.setup.ts,
                )?)),
                None => None,
            };
        let next = mem.learn_from(
            [fb_av, fb_n],
            [e_tsec, e_tsh],
            &InputLimits::default(),
            ilc.as_ref(),
        )?;
        if ilc.is_some() {
            log.log(
                Level::Info,
                "logEvents",
                &format!(
                    "ILC update computed in {:.1} ms",
                    started.elapsed().as_secs_f64() * 1e3
                ),
            );
        }
        if let (true, Some(b), Some(now)) = (
            memory::BestTrial::backed_off(&next),
            next.best.as_ref(),
            next.last_objective,
        ) {
            // not a warning: the law's own safeguard, but the user should see it act
            log.log(
                Level::Info,
                "logEvents",
                &format!(
                    "index-optimal ILC: this trial's objective {now:.4} is above the best trial's \
                     {:.4}; the next trial runs the best trial's feedforward plus half the step \
                     just tried",
                    b.objective
                ),
            );
        }
        if let Some(path) = &run.memory_path {
            // Under the file's lock, and only if the file still holds the trial this run read.
            memory::store_checked(path, &next, mem.next_trial())?;
            log.log(
                Level::Info,
                "logEvents",
                &format!(
                    "wrote learning memory {} for trial {}",
                    path.display(),
                    next.next_trial()
                ),
            );
        }
        run.learned = Some(Arc::new(next));
        Ok(())
    }

    fn discard(&mut self, log: &mut dyn Log) {
        let Some(run) = &self.run else { return };
        if let (true, Some(mem), Some(path), None) = (
            self.params.learn,
            &run.memory,
            &run.memory_path,
            &run.learned,
        ) && run.k >= mem.setup.samples as u64
        {
            log.log(
                Level::Warning,
                "logStatusWarning",
                &format!(
                    "the completed learning trial's update is not stored in {}: fmi2Terminate \
                     was not called, or failed (call it before fmi2Reset or fmi2FreeInstance)",
                    path.display()
                ),
            );
        }
    }
}

fmi2::export_fmu!(PidLffcController);

#[cfg(test)]
mod tests {
    use super::*;
    use fmi2::model_description::{ModelDescription, VariableType};

    #[derive(Default)]
    struct Captured(Vec<(Level, String)>);
    impl Log for Captured {
        fn log(&mut self, level: Level, _category: &str, message: &str) {
            self.0.push((level, message.to_string()));
        }
    }

    fn ctx() -> InstanceContext {
        InstanceContext {
            instance_name: "test".into(),
            resource_dir: None,
        }
    }

    /// Instantiated, set up for [0, stop], parameters applied, initialized.
    fn ready(
        stop: f64,
        setup: impl FnOnce(&mut PidLffcController),
    ) -> Result<PidLffcController, String> {
        let mut m = PidLffcController::instantiate(&ctx())?;
        m.setup_experiment(0.0, Some(stop), None, &mut Captured::default())?;
        setup(&mut m);
        m.enter_initialization_mode(&mut Captured::default())?;
        m.exit_initialization_mode(&mut Captured::default())?;
        Ok(m)
    }

    fn learning(path: &std::path::Path, lffc: i32) -> impl FnOnce(&mut PidLffcController) {
        let path = path.to_str().unwrap().to_string();
        move |m| {
            m.set_integer(vr::LFFC, lffc).unwrap();
            m.set_real(vr::TRIAL_LENGTH, 200.0).unwrap();
            m.set_string(vr::MEMORY_FILE, &path).unwrap();
        }
    }

    /// Steps samples `from..to` with a measurement that wanders around the references.
    fn drive(m: &mut PidLffcController, from: u64, to: u64) -> Vec<[f64; 6]> {
        let mut out = Vec::new();
        for k in from..to {
            let t = k as f64;
            m.set_real(vr::TSEC_EVAP_OUT, -22.6 + 0.05 * (t / 17.0).sin())
                .unwrap();
            m.set_real(vr::TSH, 14.7 + 0.8 * (t / 9.0).cos()).unwrap();
            m.set_real(vr::TSH_REF, if k < 50 { 14.7 } else { 12.2 })
                .unwrap();
            assert_eq!(m.do_step(t, 1.0, &mut Captured::default()), StepOutcome::Ok);
            let mut g = |vr| m.get_real(vr).unwrap();
            out.push([
                g(vr::AV),
                g(vr::N),
                g(vr::AV_FB),
                g(vr::N_FB),
                g(vr::AV_FF),
                g(vr::N_FF),
            ]);
        }
        out
    }

    #[test]
    fn the_ilc_laws_refuse_a_mismatched_setup_at_initialization() {
        let model = concat!(env!("CARGO_MANIFEST_DIR"), "/resources/c1_closed_loop.json");
        let with = |lffc: i32, ts: f64, trial: f64| {
            move |m: &mut PidLffcController| {
                m.set_integer(vr::LFFC, lffc).unwrap();
                m.set_real(vr::TS, ts).unwrap();
                m.set_real(vr::TRIAL_LENGTH, trial).unwrap();
                m.set_string(vr::MODEL_FILE, model).unwrap();
            }
        };
        // the benchmark's J needs the standard scenario's 1200 s (its last ITAE window)
        let err = ready(200.0, with(4, 1.0, 200.0)).unwrap_err();
        assert!(
            err.contains("ends at 1200 s: trial_length must be at least"),
            "{err}"
        );
        // the model's sample time is the controller's, for both laws
        for lffc in [3, 4] {
            let err = ready(2400.0, with(lffc, 2.0, 2400.0)).unwrap_err();
            assert!(err.contains("identified at Ts = 1 s"), "lffc {lffc}: {err}");
        }
        assert!(ready(1200.0, with(4, 1.0, 1200.0)).is_ok());
    }

    #[test]
    fn xml_start_values_are_the_model_defaults() {
        let md = ModelDescription::parse(PidLffcController::MODEL_DESCRIPTION).unwrap();
        let mut m = PidLffcController::instantiate(&ctx()).unwrap();
        let mut checked = 0;
        // Collect every disagreement, so that new tuning defaults can be copied into the XML.
        let mut wrong = Vec::new();
        for v in md.variables() {
            let vr = v.value_reference;
            let (ok, model, xml) = match &v.kind {
                VariableType::Real(a) => match a.start {
                    Some(s) => {
                        let x = m.get_real(vr).unwrap();
                        (
                            (x - s).abs() <= 1e-12 * s.abs().max(1.0),
                            format!("{x:?}"),
                            format!("{s:?}"),
                        )
                    }
                    None => continue,
                },
                VariableType::Integer(a) => match a.start {
                    Some(s) => {
                        let x = m.get_integer(vr).unwrap();
                        (x == s, x.to_string(), s.to_string())
                    }
                    None => continue,
                },
                VariableType::Boolean(a) => match a.start {
                    Some(s) => {
                        let x = m.get_boolean(vr).unwrap();
                        (x == s, x.to_string(), s.to_string())
                    }
                    None => continue,
                },
                VariableType::String(a) => match &a.start {
                    Some(s) => {
                        let x = m.get_string(vr).unwrap();
                        (&x == s, x, s.clone())
                    }
                    None => continue,
                },
                VariableType::Enumeration(_) => continue,
            };
            checked += 1;
            if !ok {
                wrong.push(format!("{}: model {model}, XML start {xml}", v.name));
            }
        }
        assert!(
            wrong.is_empty(),
            "XML start values differ:\n{}",
            wrong.join("\n")
        );
        assert_eq!(
            checked,
            md.variables().len() - 7,
            "every non-output has a start"
        );
    }

    #[test]
    fn init_outputs_are_the_first_step_outputs_and_bumpless() {
        let mut m = ready(10.0, |_| {}).unwrap();
        assert_eq!(m.get_real(vr::AV).unwrap(), 48.79);
        assert_eq!(m.get_real(vr::N).unwrap(), 36.45);
        assert_eq!(m.get_integer(vr::ITERATION).unwrap(), 1);
        m.set_real(vr::TSH, 15.65).unwrap();
        let before = m.get_real(vr::AV).unwrap();
        m.do_step(0.0, 1.0, &mut Captured::default());
        assert_eq!(m.get_real(vr::AV).unwrap(), before);
        // Kp e with the SIMC PI gain of the TSH loop by hand from IDENTIFIED_MODELS (K = -0.9611
        // K/%, tau = 9.923 s, theta = 0 s, tau_c = 4 tau = 39.692 s), times e = -1 K; the
        // bumpless start makes v(0) = Kp e(0) whatever b.
        let kp = 9.923 / (-0.9611 * 39.692);
        assert!((before - (48.79 - kp)).abs() < 1e-9, "{before}");
    }

    #[test]
    fn a_step_over_more_samples_than_the_bound_is_refused_at_once() {
        let mut m = ready(10.0, |_| {}).unwrap();
        let before = m.clone();
        let t0 = std::time::Instant::now();
        for h in [1e308, 2e6] {
            match m.do_step(0.0, h, &mut Captured::default()) {
                // the step size in its shortest form (1e308, not 309 digits)
                StepOutcome::Error(e) => assert!(
                    e.contains("at most 1000000 per step")
                        && e.contains(&format!("communicationStepSize {h:?} s"))
                        && e.len() < 150,
                    "{e}"
                ),
                other => panic!("h = {h}: {other:?}"),
            }
        }
        assert!(t0.elapsed().as_secs_f64() < 1.0);
        assert_eq!(m, before, "nothing sampled");
    }

    #[test]
    fn steps_of_any_length_sample_at_the_instants_they_cover_and_none_is_skipped() {
        let mut a = ready(10.0, |_| {}).unwrap();
        let mut b = a.clone();
        let mut c = a.clone();
        for m in [&mut a, &mut b, &mut c] {
            m.set_real(vr::TSH, 15.2).unwrap();
        }
        // One step over four samples, four unit steps, and half steps (a master halving a
        // discarded step): the same samples with the inputs held, so the same controller.
        assert_eq!(
            a.do_step(0.0, 4.0, &mut Captured::default()),
            StepOutcome::Ok
        );
        for k in 0..4 {
            b.do_step(k as f64, 1.0, &mut Captured::default());
        }
        let mut outputs_between = Vec::new();
        for k in 0..8 {
            assert_eq!(
                c.do_step(0.5 * k as f64, 0.5, &mut Captured::default()),
                StepOutcome::Ok
            );
            outputs_between.push(c.get_real(vr::AV).unwrap());
        }
        assert_eq!(a.get_real(vr::AV).unwrap(), b.get_real(vr::AV).unwrap());
        assert_eq!(a, b);
        assert_eq!(a, c);
        // Between instants the output holds: the half step ending on an instant changes nothing.
        for k in 0..4 {
            assert_eq!(outputs_between[2 * k], outputs_between[2 * k + 1]);
        }
        // A step of 1.5 s from 4 s takes the samples at 4 and 5 s; the next one is at 6 s, so a
        // step from 6.5 s would skip it.
        assert_eq!(
            a.do_step(4.0, 1.5, &mut Captured::default()),
            StepOutcome::Ok
        );
        let mut d = a.clone();
        assert_eq!(
            d.do_step(5.5, 0.5, &mut Captured::default()),
            StepOutcome::Ok
        );
        assert_eq!(d, a, "no instant in [5.5, 6): nothing changes");
        match a.do_step(6.5, 1.0, &mut Captured::default()) {
            StepOutcome::Error(e) => assert!(e.contains("skipped"), "{e}"),
            other => panic!("{other:?}"),
        }
        // Half steps on the grid said nothing; a step from 5.5 s over the instant at 6 s warns,
        // once.
        assert!(!c.run.as_ref().unwrap().off_grid_warned);
        let mut log = Captured::default();
        assert_eq!(
            d.do_step(6.0 - 0.5, 0.0, &mut log),
            StepOutcome::Error("communicationStepSize 0 s must be > 0".into())
        );
        let mut e = d.clone();
        assert_eq!(e.do_step(5.5, 1.0, &mut log), StepOutcome::Ok);
        assert_eq!(e.do_step(6.5, 1.0, &mut log), StepOutcome::Ok);
        let warned: Vec<_> = log.0.iter().filter(|m| m.0 == Level::Warning).collect();
        assert_eq!(warned.len(), 1, "{:?}", log.0);
        assert!(
            warned[0].1.contains("off the sample grid"),
            "{}",
            warned[0].1
        );
    }

    #[test]
    fn three_trials_learn_and_restore_mid_trial_two_reproduces_the_rest() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("memory.bin");
        for lffc in [1, 2] {
            let _ = std::fs::remove_file(&path);
            let mut m = ready(200.0, learning(&path, lffc)).unwrap();
            assert_eq!(m.get_integer(vr::ITERATION).unwrap(), 1);
            let trial1 = drive(&mut m, 0, 200);
            m.terminate(&mut Captured::default()).unwrap();
            assert!(trial1.iter().all(|s| s[4] == 0.0 && s[5] == 0.0));

            let mut m = ready(200.0, learning(&path, lffc)).unwrap();
            assert_eq!(m.get_integer(vr::ITERATION).unwrap(), 2);
            drive(&mut m, 0, 120);
            let saved = m.clone();
            let blob = postcard::to_allocvec(&m).unwrap();
            let rest = drive(&mut m, 120, 200);
            m.terminate(&mut Captured::default()).unwrap();
            let file_after = std::fs::read(&path).unwrap();

            for mut restored in [
                saved,
                postcard::from_bytes::<PidLffcController>(&blob).unwrap(),
            ] {
                let again = drive(&mut restored, 120, 200);
                assert_eq!(rest, again, "bit-identical after restore (lffc {lffc})");
                restored.terminate(&mut Captured::default()).unwrap();
                assert_eq!(std::fs::read(&path).unwrap(), file_after);
            }
            let m = ready(200.0, learning(&path, lffc)).unwrap();
            let mut m3 = m;
            assert_eq!(m3.get_integer(vr::ITERATION).unwrap(), 3);
            // The feedforward learned: non-zero somewhere after trial 1's feedback.
            let s = drive(&mut m3, 0, 200);
            assert!(s.iter().any(|s| s[4] != 0.0), "lffc {lffc}");
            // Every command equals nominal + feedback + feedforward, inside the limits.
            for x in &s {
                assert!((x[0] - (48.79 + x[2] + x[4])).abs() < 1e-9);
                assert!((x[1] - (36.45 + x[3] + x[5])).abs() < 1e-9);
                assert!((10.0..=100.0).contains(&x[0]) && (30.0..=50.0).contains(&x[1]));
            }
        }
    }

    #[test]
    fn bad_memory_files_fail_initialization_and_stay_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("memory.bin");
        let mut m = ready(200.0, learning(&path, 2)).unwrap();
        drive(&mut m, 0, 200);
        m.terminate(&mut Captured::default()).unwrap();
        let good = std::fs::read(&path).unwrap();

        let mut bad = good.clone();
        let mid = bad.len() / 2;
        bad[mid] ^= 1;
        for bytes in [bad, good[..good.len() / 3].to_vec()] {
            std::fs::write(&path, &bytes).unwrap();
            let e = ready(200.0, learning(&path, 2)).unwrap_err();
            assert!(e.contains("memory.bin"), "{e}");
            assert_eq!(std::fs::read(&path).unwrap(), bytes);
        }
        // Learned with LPF, loaded with BSN: mismatch.
        std::fs::write(&path, &good).unwrap();
        let e = ready(200.0, learning(&path, 1)).unwrap_err();
        assert!(e.contains("another setup"), "{e}");
        assert_eq!(std::fs::read(&path).unwrap(), good);
    }

    #[test]
    fn a_memory_file_that_could_not_be_stored_fails_initialization_not_the_trial_end() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("no-such-dir").join("memory.bin");
        let e = ready(200.0, learning(&missing, 2)).unwrap_err();
        assert!(
            e.contains("no-such-dir/memory.bin") && e.contains("lock file"),
            "{e}"
        );
        assert!(!missing.parent().unwrap().exists(), "nothing created");
        // Replaying a memory (learn = false) or stopping before the trial's end stores nothing,
        // so neither is checked.
        assert!(
            ready(200.0, |m| {
                learning(&missing, 2)(m);
                m.set_boolean(vr::LEARN, false).unwrap();
            })
            .is_ok()
        );
        assert!(ready(100.0, learning(&missing, 2)).is_ok());
        // A stopTime after the last instant (199 s) but short of the trial's 200 s still ends
        // the trial, and fmi2Terminate stores it: checked up front as well. At 199 s the last
        // instant is not sampled, so nothing is stored and nothing checked.
        let e = ready(199.5, learning(&missing, 2)).unwrap_err();
        assert!(e.contains("no-such-dir/memory.bin"), "{e}");
        assert!(ready(199.0, learning(&missing, 2)).is_ok());
        // A refused memory file gets no lock file beside it.
        let bad = dir.path().join("bad.bin");
        std::fs::write(&bad, b"not a memory").unwrap();
        assert!(ready(200.0, learning(&bad, 2)).is_err());
        assert!(!memory::lock_path(&bad).exists());
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let ro = dir.path().join("ro");
            std::fs::create_dir(&ro).unwrap();
            // The lock file exists (an earlier run made it), the directory is read-only now.
            let path = ro.join("memory.bin");
            std::fs::write(memory::lock_path(&path), b"").unwrap();
            std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
            // root writes anywhere: the check is only meaningful for other users.
            if tempfile::tempfile_in(&ro).is_err() {
                let e = ready(200.0, learning(&path, 2)).unwrap_err();
                assert!(e.contains("takes no new file"), "{e}");
            }
            std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o755)).unwrap();
        }
    }

    #[test]
    fn a_run_stored_exactly_when_its_last_step_samples_the_trials_last_instant() {
        // The up-front storability check assumes this rule; here it is the trial that shows it.
        let dir = tempfile::tempdir().unwrap();
        for (stop, stored) in [(199.5, true), (199.0, false), (200.0, true)] {
            let path = dir.path().join(format!("memory-{stop}.bin"));
            let mut m = ready(stop, learning(&path, 2)).unwrap();
            drive(&mut m, 0, 199);
            let last = stop - 199.0;
            if last > 0.0 {
                assert_eq!(
                    m.do_step(199.0, last, &mut Captured::default()),
                    StepOutcome::Ok
                );
            }
            let mut log = Captured::default();
            m.terminate(&mut log).unwrap();
            assert_eq!(path.exists(), stored, "stopTime {stop}: {:?}", log.0);
        }
    }

    #[test]
    fn a_trial_longer_than_the_memory_bound_is_refused_without_allocating_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("memory.bin");
        // 4e9 samples would ask for 32 GB at once; 1e12 s is also a multiple of Ts.
        for trial in [4e9, 1e12] {
            let e = ready(trial, |m| {
                learning(&path, 2)(m);
                m.set_real(vr::TRIAL_LENGTH, trial).unwrap();
            })
            .unwrap_err();
            assert!(
                e.contains("at most 1000000") && e.contains("samples of Ts = 1 s"),
                "{e}"
            );
        }
        let at_bound = MAX_TRIAL_SAMPLES as f64;
        assert!(
            ready(at_bound, |m| {
                learning(&path, 2)(m);
                m.set_real(vr::TRIAL_LENGTH, at_bound).unwrap();
            })
            .is_ok()
        );
    }

    #[test]
    fn a_memory_file_with_learn_false_is_said_to_be_read_only() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("memory.bin");
        for learn in [false, true] {
            let mut m = PidLffcController::instantiate(&ctx()).unwrap();
            m.setup_experiment(0.0, Some(200.0), None, &mut Captured::default())
                .unwrap();
            learning(&path, 2)(&mut m);
            m.set_boolean(vr::LEARN, learn).unwrap();
            let mut log = Captured::default();
            m.enter_initialization_mode(&mut log).unwrap();
            m.exit_initialization_mode(&mut log).unwrap();
            let said = log.0.iter().any(|(_, s)| {
                s.contains("no learning memory at") && s.contains("learn = false: it is only read")
            });
            assert_eq!(said, !learn, "learn = {learn}: {:?}", log.0);
        }
    }

    #[test]
    fn a_memory_file_without_learning_is_warned_of_and_left_alone() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("memory.bin");
        let mut m = PidLffcController::instantiate(&ctx()).unwrap();
        m.setup_experiment(0.0, Some(200.0), None, &mut Captured::default())
            .unwrap();
        learning(&path, 0)(&mut m);
        let mut log = Captured::default();
        m.exit_initialization_mode(&mut log).unwrap();
        assert!(
            log.0
                .iter()
                .any(|(l, s)| *l == Level::Warning && s.contains("lffc = 0")),
            "{:?}",
            log.0
        );
        drive(&mut m, 0, 200);
        m.terminate(&mut Captured::default()).unwrap();
        assert!(!path.exists());
    }

    #[test]
    fn dropping_a_completed_trial_without_terminate_warns_that_its_update_is_not_stored() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("memory.bin");
        let warned = |m: &mut PidLffcController| {
            let mut log = Captured::default();
            m.discard(&mut log);
            log.0
                .iter()
                .any(|(l, s)| *l == Level::Warning && s.contains("fmi2Terminate was not called"))
        };
        let mut m = ready(200.0, learning(&path, 2)).unwrap();
        drive(&mut m, 0, 199);
        assert!(!warned(&mut m), "an unfinished trial stores nothing anyway");
        drive(&mut m, 199, 200);
        assert!(warned(&mut m));
        m.terminate(&mut Captured::default()).unwrap();
        assert!(path.is_file());
        assert!(!warned(&mut m), "stored");
    }

    #[test]
    fn early_stop_leaves_the_memory_unchanged_with_a_warning() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("memory.bin");
        let mut m = ready(200.0, learning(&path, 2)).unwrap();
        drive(&mut m, 0, 200);
        m.terminate(&mut Captured::default()).unwrap();
        let good = std::fs::read(&path).unwrap();
        let mut m = ready(100.0, learning(&path, 2)).unwrap();
        drive(&mut m, 0, 100);
        let mut log = Captured::default();
        m.terminate(&mut log).unwrap();
        assert!(
            log.0
                .iter()
                .any(|(l, s)| *l == Level::Warning && s.contains("100 of 200"))
        );
        assert_eq!(std::fs::read(&path).unwrap(), good);
        // A stopTime beyond the trial is refused at initialization.
        let e = ready(300.0, learning(&path, 2)).unwrap_err();
        assert!(e.contains("beyond"), "{e}");
        // Without stopTime, a step past the end is refused before it takes any sample.
        let mut m = PidLffcController::instantiate(&ctx()).unwrap();
        m.setup_experiment(0.0, None, None, &mut Captured::default())
            .unwrap();
        learning(&path, 2)(&mut m);
        m.exit_initialization_mode(&mut Captured::default())
            .unwrap();
        drive(&mut m, 0, 198);
        let before = m.clone();
        match m.do_step(198.0, 3.0, &mut Captured::default()) {
            StepOutcome::Error(e) => assert!(e.contains("past the end"), "{e}"),
            other => panic!("{other:?}"),
        }
        assert_eq!(m, before, "nothing taken");
    }

    #[test]
    fn per_channel_factor_scales_the_learning_gain() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("memory.bin");
        let with_factors = |m: &mut PidLffcController| {
            learning(&path, 2)(m);
            m.set_real(vr::GAMMA_AV_FACTOR, 2.0).unwrap();
            m.set_real(vr::GAMMA_N_FACTOR, 0.0).unwrap();
        };
        let mut m = ready(200.0, with_factors).unwrap();
        let trial1 = drive(&mut m, 0, 200);
        m.terminate(&mut Captured::default()).unwrap();
        let mut m = ready(200.0, with_factors).unwrap();
        let trial2 = drive(&mut m, 0, 200);
        // tau = 0: u_F^2 = 0.1 * 2 * u_C^1 on Av, nothing on N.
        for (a, b) in trial1.iter().zip(&trial2) {
            assert!((b[4] - 0.2 * a[2]).abs() < 1e-12, "{} vs {}", b[4], a[2]);
            assert_eq!(b[5], 0.0);
        }
        assert!(
            trial1.iter().any(|s| s[3] != 0.0),
            "N's feedback was active"
        );
    }

    #[test]
    fn forgetting_factor_reaches_the_update_and_bad_guards_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("memory.bin");
        let with_forgetting = |m: &mut PidLffcController| {
            learning(&path, 2)(m);
            m.set_real(vr::FORGETTING, 0.5).unwrap();
        };
        let mut trials = Vec::new();
        for _ in 0..3 {
            let mut m = ready(200.0, with_forgetting).unwrap();
            trials.push(drive(&mut m, 0, 200));
            m.terminate(&mut Captured::default()).unwrap();
        }
        // tau = 0, no Q: u_F^3 = (1 - 0.5) u_F^2 + 0.1 u_C^2, per sample and channel.
        for (b, c) in trials[1].iter().zip(&trials[2]) {
            for ch in 0..2 {
                let want = 0.5 * b[4 + ch] + 0.1 * b[2 + ch];
                assert!((c[4 + ch] - want).abs() < 1e-12, "{} vs {want}", c[4 + ch]);
            }
        }
        assert!(
            trials[1].iter().any(|s| s[4] != 0.0),
            "something was learned"
        );
        for (vr, bad, needle) in [
            (vr::FORGETTING, 1.0, "forgetting"),
            (vr::Q_TAU, -1.0, "Q-filter"),
        ] {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("memory.bin");
            let e = ready(200.0, |m: &mut PidLffcController| {
                learning(&path, 2)(m);
                m.set_real(vr, bad).unwrap();
            })
            .unwrap_err();
            assert!(e.contains(needle), "{e}");
            assert!(!path.exists(), "no memory written");
        }
    }

    #[test]
    fn memory_load_is_logged_even_when_a_get_prepared_the_run_first() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("memory.bin");
        let mut m = ready(200.0, learning(&path, 2)).unwrap();
        drive(&mut m, 0, 200);
        m.terminate(&mut Captured::default()).unwrap();

        let mut m = PidLffcController::instantiate(&ctx()).unwrap();
        m.setup_experiment(0.0, Some(200.0), None, &mut Captured::default())
            .unwrap();
        learning(&path, 2)(&mut m);
        m.enter_initialization_mode(&mut Captured::default())
            .unwrap();
        assert_eq!(m.get_integer(vr::ITERATION).unwrap(), 2);
        let mut log = Captured::default();
        m.exit_initialization_mode(&mut log).unwrap();
        assert!(
            log.0
                .iter()
                .any(|(l, s)| *l == Level::Info && s.contains("loaded") && s.contains("trial 2")),
            "{:?}",
            log.0
        );
    }

    #[test]
    fn record_copies_share_their_samples_and_diverge_on_their_own() {
        let mut a = Record::with_capacity(4);
        a.push([1.0, 10.0, 0.1, 0.01]);
        let b = a.clone();
        assert!(Arc::ptr_eq(&a.shared, &b.shared), "a copy takes no samples");
        a.push([2.0, 20.0, 0.2, 0.02]);
        assert_eq!(
            b.to_vecs(),
            [vec![1.0], vec![10.0], vec![0.1], vec![0.01]],
            "a copy keeps its own length"
        );
        // b appends where a already went further: b continues on its own copy
        let mut b = b;
        b.push([3.0, 30.0, 0.3, 0.03]);
        assert_eq!(
            a.to_vecs(),
            [
                vec![1.0, 2.0],
                vec![10.0, 20.0],
                vec![0.1, 0.2],
                vec![0.01, 0.02]
            ]
        );
        assert_eq!(
            b.to_vecs(),
            [
                vec![1.0, 3.0],
                vec![10.0, 30.0],
                vec![0.1, 0.3],
                vec![0.01, 0.03]
            ]
        );
        assert_ne!(a, b);
        let mut c = a.clone();
        c.push([4.0, 40.0, 0.4, 0.04]);
        assert!(
            Arc::ptr_eq(&a.shared, &c.shared),
            "appending at the end shares"
        );
        assert_eq!(a.to_vecs()[0], [1.0, 2.0]);
    }

    #[test]
    fn a_saved_state_shares_memory_and_record_and_serializes_as_plain_values() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("memory.bin");
        let mut m = ready(200.0, learning(&path, 2)).unwrap();
        drive(&mut m, 0, 50);
        let saved = m.clone();
        let (run, copy) = (m.run.as_ref().unwrap(), saved.run.as_ref().unwrap());
        let (mem, mem_copy) = (run.memory.as_ref().unwrap(), copy.memory.as_ref().unwrap());
        assert!(Arc::ptr_eq(mem, mem_copy));
        assert!(Arc::ptr_eq(&run.record.shared, &copy.record.shared));
        assert_eq!(run.record.len, 50);
        // The layout of the serialized FMU state is that of plain values: states saved by
        // earlier builds (same GUID) still load.
        let plain = postcard::to_allocvec(&run.record.to_vecs()).unwrap();
        assert_eq!(postcard::to_allocvec(&run.record).unwrap(), plain);
        let mem_plain = postcard::to_allocvec(&Some(LearningMemory::clone(mem))).unwrap();
        assert_eq!(postcard::to_allocvec(&run.memory).unwrap(), mem_plain);
        let path_plain = postcard::to_allocvec(&Some(path.clone())).unwrap();
        assert_eq!(postcard::to_allocvec(&run.memory_path).unwrap(), path_plain);
        let file_plain = postcard::to_allocvec(&path.to_str().unwrap().to_string()).unwrap();
        assert_eq!(
            postcard::to_allocvec(&m.params.memory_file).unwrap(),
            file_plain
        );
        let back: PidLffcController =
            postcard::from_bytes(&postcard::to_allocvec(&m).unwrap()).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn tunable_gain_change_keeps_the_loop_state() {
        let mut m = ready(50.0, |_| {}).unwrap();
        m.set_real(vr::TSH, 15.0).unwrap();
        for k in 0..10 {
            m.do_step(k as f64, 1.0, &mut Captured::default());
        }
        let i_before = m.run.as_ref().unwrap().feedback.loops()[TSH].integrator();
        m.set_real(vr::C1_TSH_KP, -5.0).unwrap();
        assert_eq!(m.get_real(vr::C1_TSH_KP).unwrap(), -5.0);
        assert_eq!(
            m.run.as_ref().unwrap().feedback.loops()[TSH].integrator(),
            i_before
        );
        assert_eq!(
            m.run.as_ref().unwrap().feedback.loops()[TSH].gains().kp,
            -5.0
        );
        let ti = m.get_real(vr::C1_TSH_TI).unwrap();
        assert!(
            m.set_real(vr::C1_TSH_TI, 0.0).is_err(),
            "invalid gain refused"
        );
        assert_eq!(m.get_real(vr::C1_TSH_TI).unwrap(), ti, "and not stored");
    }
}
