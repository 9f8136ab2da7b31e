//! Norm-optimal iterative learning control: the quadratic law (`lffc = 3`) and the
//! index-optimal law (`lffc = 4`; C6 = C1 + this law).
//!
//! The closed loop (the feedback controller around the plant) is taken as a linear map from the
//! feedforward `u_F` (`[Av %, N Hz]`, one value per sample) to the outputs `y` over the whole trial:
//! the lifted, block lower-triangular Toeplitz matrix `G` of its step responses, identified from
//! the plant FMU (`harness` example `identify_loop`) and read from a [`ClosedLoopModel`] file.
//! With the tracking error `e = r - y` of the last trial, the next feedforward is `u + Δu` with
//!
//! `Δu = argmin ||e - G Δu||²_Q + ||Δu||²_R + ||D (u + Δu)||²_S`,
//!
//! `Q`, `R`, `S` diagonal per channel and `D` the first difference (from 0 before the trial), that
//! is `(GᵀQG + R + DᵀSD) Δu = GᵀQ e - DᵀSD u`, solved by preconditioned conjugate gradients with
//! `G` and `Gᵀ` applied by FFT (`rustfft`). The update is non-causal in time (the whole last trial
//! is known: `u_F` may move before a reference step) and causal across trials.
//!
//! Convergence (Amann, Owens & Rogers, IEE Proc. D 143 (1996) 217-224, for `S = 0`): on the model,
//! `e_k = e_0 - G u_k`, so `u_(k+1) = T u_k + A⁻¹ GᵀQ e_0` with `A = B + R`, `B = GᵀQG + DᵀSD`,
//! `T = I - A⁻¹ B`. `A⁻¹B` is similar to the symmetric `A^(-1/2) B A^(-1/2)`, whose eigenvalues lie
//! in `[0, 1)` for `R > 0`, so the spectral radius of `T` is below 1 whenever `B` is positive definite
//! (`S > 0` makes it so) and the iteration converges monotonically in the `A`-norm to the minimiser
//! of `||e_0 - G u||²_Q + ||D u||²_S`. [`NormOptimal::spectral_radius`] measures it on the identified
//! model (a test checks it); `R` sets the speed, `S` the smoothness the fixed point keeps (input
//! variation, IAVU).
//!
//! The first sample's feedforward stays 0 (`Δu[0] = -u[0]`, the CG runs on the other samples): a
//! master initialises the plant at a steady state of the inputs at t = 0, so `u_F[0]` would move
//! the trial's starting point, which the model (deviations from a steady start) does not see.
//! Measured before this rule: `u_F[0]` of Av went -0.6, 1.2, -3.7, 9.5, -29 % over trials 2-6.
//!
//! **Index-optimal law (`lffc = 4`, C6).** The quadratic law's `||·||²` only stands in for the
//! benchmark's index: `J` is the mean of eight ratios of L1 sums (IAE, ITAE over fixed windows,
//! IAVU of the plant inputs) against C1, and the quadratic's fixed point trades error for
//! variation at another rate (it stalled at J 0.33 on the standard trial, every setting of a
//! 63-point grid below 0.339 at iteration 10). This law minimises `J` itself, against the first
//! trial (C1's own when the memory starts empty; [`trial_indices`] of it are kept with the
//! memory), through the model of both the outputs (`G`) and the plant inputs (`H`: the
//! feedforward plus the feedback's reaction, `ClosedLoopModel::input_step`). Each trial takes one
//! majorize-minimize step: with `|z| <= z²/(2c) + c/2`, `c = max(|z₀|, ε)` at this trial's
//! errors and input moves `z₀`,
//!
//! `Δu = argmin Σ a_k (e_k - (G Δu)_k)²/(2 c_k) + Σ b_k (d_k + (D H Δu)_k)²/(2 c_k)
//!        + q/2 Σ (e1_k - (G Δu)1_k)² + prox/2 ||Δu||²`
//!
//! (`a_k` the sample's weight in `J`, `b` that of an input move, `d = D v` this trial's moves,
//! `ε` = [`INDEX_FLOOR_ERROR`], [`INDEX_FLOOR_INPUT`]), solved by CG with a circulant
//! preconditioner (the same normal equations with each channel's weights averaged over the
//! trial, diagonal in frequency). The floor makes the bound touch, at `Δu = 0`, not `J` but its
//! Huber-smoothed form `J_ε` (each `|z|` below `ε` counted as `z²/(2ε) + ε/2`; `J <= J_ε <= J +
//! ε/2 Σ weights`: 0.013 on the standard trial). So on the model, with no limit active,
//! `J_ε + q/2 ||e1||² + prox/2 ||Δu||²` never rises from trial to trial, for any `prox > 0` and
//! also for a CG stopped early (every CG iterate from 0 lowers the quadratic). A test checks it
//! on the shipped model from C1's recorded standard trial. `prox` (`ilc_prox`) sets the
//! learning speed; `q` (`ilc_index_q_Tsec`) adds `Tsec_evap_out`'s squared error to J: J alone left its 2-norm at
//! 0.55 of C1's, pricing that error at the input variation removing it would cost.
//!
//! Safeguard (index-optimal law): the model is not the plant, so a step that lowers the objective
//! on the model may raise it on the plant. After each trial the law compares that trial's
//! objective ([`index_objective`], measured) with the best trial's so far. When it did not rise,
//! that trial becomes the best and the law takes a new step from it; when it rose, the next trial
//! runs the best trial's feedforward plus half of the step that was just tried (a bisection along
//! it, halving again at every further rise). So the feedforward never moves away from the best
//! trial by more than a step that has not yet failed, and learning on a plant the model misjudges,
//! or asked for what it cannot do, backs off instead of running away; where every fresh step
//! fails, it stays near the best trial instead of converging anywhere else. It watches `J`, not
//! the smoothed `J_ε` the steps descend on the model, so even on an exact model it may act once
//! `J` is within the floors' gap (at most 0.013) of its limit. While the objective falls at
//! every trial, as on the nominal plant, it never acts. The midpoint of two feedforwards within
//! the limits (both with the first sample at 0) is within them, so a back-off needs no clamp.
//!
//! Input limits: the new `u_F` is clamped per sample so that `nominal + u_F` lies within the
//! limits, and the update is taken from the feedforward actually in force, so while an input
//! saturates the learned signal stays at the limit instead of winding up beyond it.

use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use serde::{Deserialize, Serialize};

use crate::operating_point::InputLimits;

/// `format` field of a closed-loop model file.
pub const MODEL_FORMAT: &str = "pid2018-closed-loop-model";
/// Version of the model file layout this build reads and writes.
pub const MODEL_VERSION: u32 = 2;

/// Step responses of the closed loop, the contents of a model file (JSON).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopModel {
    /// Always [`MODEL_FORMAT`].
    pub format: String,
    /// Always [`MODEL_VERSION`] for this build.
    pub version: u32,
    /// What was identified, how and from which FMUs (free text).
    pub description: String,
    /// The feedback controller closed around the plant (1 = C1).
    pub controller: i32,
    /// Sample time (s).
    pub ts: f64,
    /// `step[i][j][k]`: output `i` (`Tsec_evap_out` K, `TSH` K) at `t = k Ts` after a unit step
    /// of feedforward input `j` (`Av` 1 %, `N` 1 Hz) applied from `t = 0` (central difference of
    /// a step up and a step down, per unit).
    pub step: [[Vec<f64>; 2]; 2],
    /// `input_step[i][j][k]`: plant input `i` (`Av` %, `N` Hz: the step itself plus the feedback
    /// controller's reaction to it) over `[k Ts, (k + 1) Ts)` after the same unit step of input `j`
    /// (version 2; the index-optimal law, `lffc = 4`, charges the input variation through it).
    pub input_step: [[Vec<f64>; 2]; 2],
}

impl ClosedLoopModel {
    /// Parses and checks a model file's text.
    pub fn from_json(text: &str) -> Result<Self, String> {
        // format and version first: an older file lacks fields, and should be told so
        #[derive(Deserialize)]
        struct Header {
            format: String,
            version: u32,
        }
        let h: Header = serde_json::from_str(text).map_err(|e| format!("not a model file: {e}"))?;
        if h.format == MODEL_FORMAT && h.version != MODEL_VERSION {
            return Err(format!(
                "model file version {} (this build reads version {MODEL_VERSION}; \
                 regenerate it with `identify --loop-model`)",
                h.version
            ));
        }
        let m: Self = serde_json::from_str(text).map_err(|e| format!("not a model file: {e}"))?;
        if m.format != MODEL_FORMAT {
            return Err(format!(
                "format is {:?}, expected {MODEL_FORMAT:?}",
                m.format
            ));
        }
        if m.version != MODEL_VERSION {
            return Err(format!(
                "model file version {} (this build reads version {MODEL_VERSION})",
                m.version
            ));
        }
        if !(m.ts.is_finite() && m.ts > 0.0) {
            return Err(format!("ts must be > 0 s, got {}", m.ts));
        }
        let len = m.step[0][0].len();
        if len < 2 {
            return Err("step responses need at least 2 samples".into());
        }
        for (name, set) in [("step", &m.step), ("input_step", &m.input_step)] {
            for (i, row) in set.iter().enumerate() {
                for (j, s) in row.iter().enumerate() {
                    if s.len() != len {
                        return Err(format!(
                            "{name}[{i}][{j}] has {} samples, step[0][0] {len}",
                            s.len()
                        ));
                    }
                    if s.iter().any(|v| !v.is_finite()) {
                        return Err(format!("{name}[{i}][{j}] holds a non-finite value"));
                    }
                }
            }
        }
        Ok(m)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain data serializes")
    }

    /// CRC-32 of the step responses: a memory learned with one model is not reused with another.
    pub fn fingerprint(&self) -> u32 {
        let mut h = crc32fast::Hasher::new();
        h.update(&self.ts.to_le_bytes());
        for row in self.step.iter().chain(&self.input_step) {
            for s in row {
                for v in s {
                    h.update(&v.to_le_bytes());
                }
            }
        }
        h.finalize()
    }

    /// Refuses a controller sample time `ts` other than the one the model was identified at.
    pub fn check_ts(&self, ts: f64) -> Result<(), String> {
        if (self.ts - ts).abs() > 1e-9 * ts {
            return Err(format!(
                "the closed-loop model was identified at Ts = {} s, the controller samples at \
                 Ts = {ts} s",
                self.ts
            ));
        }
        Ok(())
    }

    /// Impulse (pulse) responses `h[i][j][k] = step[k] - step[k - 1]`, `step[-1] = 0`, extended
    /// with the last value's change of 0 (settled) up to `n` samples.
    fn pulses(&self, n: usize) -> [[Vec<f64>; 2]; 2] {
        pulses_of(&self.step, n)
    }
}

fn pulses_of(step: &[[Vec<f64>; 2]; 2], n: usize) -> [[Vec<f64>; 2]; 2] {
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let s = &step[i][j];
            (0..n)
                .map(|k| match k {
                    0 => s[0],
                    k if k < s.len() => s[k] - s[k - 1],
                    _ => 0.0,
                })
                .collect()
        })
    })
}

/// Sample-to-sample differences, from 0 before the first sample: `D v`.
fn differences(v: &[f64]) -> Vec<f64> {
    (0..v.len())
        .map(|k| v[k] - if k > 0 { v[k - 1] } else { 0.0 })
        .collect()
}

/// The transpose of [`differences`]: `(Dᵀ w)[k] = w[k] - w[k + 1]`, `w[n] = 0`.
fn differences_transposed(w: &[f64]) -> Vec<f64> {
    let n = w.len();
    (0..n)
        .map(|k| w[k] - if k + 1 < n { w[k + 1] } else { 0.0 })
        .collect()
}

/// `x + sign y`, channel by channel.
fn plus(mut x: Trial, y: &Trial, sign: f64) -> Trial {
    for (a, b) in x.iter_mut().zip(y) {
        a.iter_mut().zip(b).for_each(|(a, b)| *a += sign * b);
    }
    x
}

/// Checks the index-optimal law's weights (`ilc_prox`, `ilc_index_q_Tsec`).
pub fn check_index_weights(prox: f64, q_tsec: f64) -> Result<(), String> {
    if !(prox.is_finite() && prox > 0.0) {
        return Err(format!("ilc_prox must be finite and > 0, got {prox}"));
    }
    if !(q_tsec.is_finite() && q_tsec >= 0.0) {
        return Err(format!(
            "ilc_index_q_Tsec must be finite and >= 0, got {q_tsec}"
        ));
    }
    Ok(())
}

/// ITAE windows `(output 1|2, tc, tw)` (s) of the benchmark's standard scenario, in the paper's
/// order (benchmark.md §3); the harness's indices use these.
pub const ITAE_WINDOWS: [(usize, f64, f64); 4] = [
    (1, 100.0, 200.0),
    (2, 300.0, 150.0),
    (2, 600.0, 150.0),
    (2, 900.0, 300.0),
];

/// The eight absolute indices in the order of [`trial_indices`].
pub const INDEX_NAMES: [&str; 8] = [
    "IAE1",
    "IAE2",
    "ITAE1(100, 200)",
    "ITAE2(300, 150)",
    "ITAE2(600, 150)",
    "ITAE2(900, 300)",
    "IAVU1",
    "IAVU2",
];

/// Floors of `|e|` (K) and `|Δu|` (%, Hz) in the majorizer's weights `1/|z|` (`lffc = 4`): below
/// them a term is charged quadratically, which keeps the normal equations bounded. Both lie far
/// below what the indices resolve (C1's IAE1 is about 47 K s over 1200 samples).
pub const INDEX_FLOOR_ERROR: f64 = 1e-3;
pub const INDEX_FLOOR_INPUT: f64 = 1e-3;
/// CG limits of the index-optimal update. Its weights span three decades: with a Jacobi
/// preconditioner it took about 1 900 iterations on the standard trial, with the circulant one
/// ([`LiftedModel::circulant_inverse`]) a tenth of that.
const INDEX_CG_MAX_ITER: usize = 5000;
const INDEX_CG_RTOL: f64 = 1e-6;

/// Two channels over a trial, one value per sample.
pub type Trial = [Vec<f64>; 2];

/// A trial as the controller samples it, from CSV text with the header `k,e_Tsec_evap_out,e_TSH,
/// v_Av,v_N` (as `tests/data/controller/c1_standard_trial.csv`): the tracking errors (K) and the
/// plant inputs' deviation from the nominal ones (%, Hz), one row per sample.
pub fn parse_trial_csv(text: &str) -> Result<(Trial, Trial), String> {
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default().trim();
    if header != "k,e_Tsec_evap_out,e_TSH,v_Av,v_N" {
        return Err(format!("not a trial CSV: header {header:?}"));
    }
    let mut cols: [Vec<f64>; 4] = Default::default();
    for (row, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("row {}: {e}", row + 1))?;
        if v.len() != 5 || v.iter().any(|x| !x.is_finite()) {
            return Err(format!("row {}: expected 5 finite numbers", row + 1));
        }
        for (c, x) in cols.iter_mut().zip(&v[1..]) {
            c.push(*x);
        }
    }
    let [e1, e2, v1, v2] = cols;
    Ok(([e1, e2], [v1, v2]))
}

/// The benchmark's eight absolute indices (benchmark.md §3, [`INDEX_NAMES`]) of one trial as the
/// controller sees it: errors `e = r - y` at the samples `t = k Ts` and the plant inputs'
/// deviation `v` from the nominal inputs (from 0 before the trial: the first sample's move counts).
pub fn trial_indices(e: &[Vec<f64>; 2], v: &[Vec<f64>; 2], ts: f64) -> [f64; 8] {
    let mut out = [0.0; 8];
    for i in 0..2 {
        out[i] = e[i].iter().map(|x| x.abs()).sum::<f64>() * ts;
        out[6 + i] = differences(&v[i]).iter().map(|x| x.abs()).sum();
    }
    for (w, (o, tc, tw)) in ITAE_WINDOWS.iter().enumerate() {
        out[2 + w] = e[o - 1]
            .iter()
            .enumerate()
            .map(|(k, x)| (k as f64 * ts, x))
            .filter(|(t, _)| *t >= *tc && *t < tc + tw)
            .map(|(t, x)| (t - tc) * x.abs())
            .sum::<f64>()
            * ts;
    }
    out
}

/// The index-optimal law's objective for one trial: `J` against `reference` (the mean of the
/// eight ratios, [`trial_indices`]) plus `q_tsec/2 Σ e1²`, what each of its steps descends on
/// the model and what its safeguard watches on the plant (module doc).
pub fn index_objective(
    e: &[Vec<f64>; 2],
    v: &[Vec<f64>; 2],
    reference: &[f64; 8],
    q_tsec: f64,
    ts: f64,
) -> f64 {
    index_j(&trial_indices(e, v, ts), reference)
        + q_tsec / 2.0 * e[0].iter().map(|x| x * x).sum::<f64>()
}

/// `J` with equal weights: the mean of the eight indices' ratios to `reference`'s.
pub fn index_j(indices: &[f64; 8], reference: &[f64; 8]) -> f64 {
    indices
        .iter()
        .zip(reference)
        .map(|(a, r)| a / r)
        .sum::<f64>()
        / 8.0
}

/// Weights of the norm-optimal update, per channel.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct IlcWeights {
    /// Tracking error weights `[Tsec_evap_out, TSH]`, 1/K².
    pub q: [f64; 2],
    /// Weights on the change of feedforward between trials `[Av, N]`, 1/%² and 1/Hz².
    pub r: [f64; 2],
    /// Weights on the sample-to-sample variation of the feedforward `[Av, N]`, 1/%² and 1/Hz².
    pub s: [f64; 2],
}

impl IlcWeights {
    pub fn check(&self) -> Result<(), String> {
        let ok = |v: &[f64; 2]| v.iter().all(|x| x.is_finite() && *x >= 0.0);
        if !ok(&self.q) || !ok(&self.s) {
            return Err(format!(
                "ILC weights q and s must be finite and >= 0, got {:?} and {:?}",
                self.q, self.s
            ));
        }
        if !self.r.iter().all(|x| x.is_finite() && *x > 0.0) {
            return Err(format!(
                "ILC weights r must be finite and > 0, got {:?}",
                self.r
            ));
        }
        Ok(())
    }
}

/// The learning law's setup as stored with a memory: weights and the model it was built on.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NormOptimalSetup {
    pub weights: IlcWeights,
    /// [`ClosedLoopModel::fingerprint`].
    pub model: u32,
}

/// The index-optimal law's setup as stored with a memory (`lffc = 4`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct IndexOptimalSetup {
    /// Weight of the trial-to-trial change of the feedforward (`ilc_prox`), in units of `J`
    /// per %² and per Hz².
    pub prox: f64,
    /// Weight `q` of the squared `Tsec_evap_out` error added to J (`ilc_index_q_Tsec`): the law
    /// minimises `J + q/2 Σ e1²` (J per K² and sample).
    pub q_tsec: f64,
    /// [`ClosedLoopModel::fingerprint`].
    pub model: u32,
}

/// A linear map on a two-channel trial signal.
type Operator<'a> = dyn Fn(&[Vec<f64>; 2]) -> [Vec<f64>; 2] + 'a;

/// FFTs of zero-padded pulse responses, `[output][input]`.
type Spectra = [[Vec<Complex<f64>>; 2]; 2];

/// The closed-loop model lifted over trials of `n` samples: `G`, `Gᵀ`, `H` in the frequency
/// domain, and the index-optimal law (`lffc = 4`), which needs nothing else.
pub struct LiftedModel {
    n: usize,
    ts: f64,
    /// FFT of the zero-padded pulse responses, `[output][input]`.
    h: Spectra,
    /// The same of the plant inputs' pulse responses, `[plant input][feedforward input]`.
    h_in: Spectra,
    /// The same of the differenced plant-input pulses (`D H`).
    h_in_d: Spectra,
    fft: Arc<dyn Fft<f64>>,
    ifft: Arc<dyn Fft<f64>>,
}

impl std::fmt::Debug for LiftedModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiftedModel")
            .field("n", &self.n)
            .field("ts", &self.ts)
            .finish_non_exhaustive()
    }
}

/// What a model-based law needs at the end of a trial: the quadratic law (`lffc = 3`) its
/// weights and preconditioner, the index-optimal law (`lffc = 4`) the lifted model alone.
#[derive(Debug)]
pub enum ModelUpdate {
    Quadratic(NormOptimal),
    Index(LiftedModel),
}

/// The quadratic norm-optimal law (`lffc = 3`): the lifted model with its weights and the Jacobi
/// preconditioner they give. It reaches the model's products through `Deref`.
pub struct NormOptimal {
    lifted: LiftedModel,
    weights: IlcWeights,
    /// Diagonal of `A` per input and sample (the preconditioner).
    diag: [Vec<f64>; 2],
}

impl std::ops::Deref for NormOptimal {
    type Target = LiftedModel;
    fn deref(&self) -> &LiftedModel {
        &self.lifted
    }
}

impl std::fmt::Debug for NormOptimal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NormOptimal")
            .field("lifted", &self.lifted)
            .field("weights", &self.weights)
            .finish_non_exhaustive()
    }
}

/// Iteration cap and relative residual of the conjugate-gradient solve.
const CG_MAX_ITER: usize = 400;
const CG_RTOL: f64 = 1e-9;

impl NormOptimal {
    /// The quadratic law for trials of `n` samples at sample time `ts`.
    pub fn new(
        model: &ClosedLoopModel,
        weights: IlcWeights,
        n: usize,
        ts: f64,
    ) -> Result<Self, String> {
        weights.check()?;
        let lifted = LiftedModel::new(model, n, ts)?;
        let pulses = model.pulses(n);
        // diag(GᵀQG)_j[k] = Σ_i q_i Σ_(m < n - k) h_ij[m]² (suffix sums); diag(DᵀD) = 2 (1 at
        // the end).
        let diag = std::array::from_fn(|j| {
            let mut tail = vec![0.0; n + 1];
            for k in (0..n).rev() {
                let m = n - 1 - k;
                tail[k] = tail[k + 1]
                    + (0..2)
                        .map(|i| weights.q[i] * pulses[i][j][m] * pulses[i][j][m])
                        .sum::<f64>();
            }
            (0..n)
                .map(|k| {
                    let d = if k + 1 < n { 2.0 } else { 1.0 };
                    tail[k] + weights.r[j] + weights.s[j] * d
                })
                .collect()
        });
        Ok(Self {
            lifted,
            weights,
            diag,
        })
    }

    /// `S Dᵀ D v` per channel.
    fn variation(&self, v: &[Vec<f64>; 2]) -> [Vec<f64>; 2] {
        std::array::from_fn(|j| {
            differences_transposed(&differences(&v[j]))
                .into_iter()
                .map(|x| self.weights.s[j] * x)
                .collect()
        })
    }

    /// `Q x` (the output weights per channel).
    fn q_weighted(&self, mut x: Trial) -> Trial {
        for (i, ch) in x.iter_mut().enumerate() {
            ch.iter_mut().for_each(|x| *x *= self.weights.q[i]);
        }
        x
    }

    /// `B v = GᵀQG v + SDᵀD v` and `A v = B v + R v`.
    fn apply_b(&self, v: &[Vec<f64>; 2]) -> [Vec<f64>; 2] {
        let out = self.apply_gt(&self.q_weighted(self.apply_g(v)));
        plus(out, &self.variation(v), 1.0)
    }

    fn apply_a(&self, v: &[Vec<f64>; 2]) -> [Vec<f64>; 2] {
        let mut out = self.apply_b(v);
        for (j, ch) in out.iter_mut().enumerate() {
            for (o, x) in ch.iter_mut().zip(&v[j]) {
                *o += self.weights.r[j] * x;
            }
        }
        out
    }

    /// Solves `A x = b` (preconditioned CG); the iterations used.
    fn solve(&self, b: &[Vec<f64>; 2]) -> Result<([Vec<f64>; 2], usize), String> {
        let jacobi = |r: &[Vec<f64>; 2]| -> [Vec<f64>; 2] {
            std::array::from_fn(|j| r[j].iter().zip(&self.diag[j]).map(|(r, d)| r / d).collect())
        };
        self.pcg(&|v| self.apply_a(v), &jacobi, b, CG_MAX_ITER, CG_RTOL)
    }

    /// The next trial's feedforward from this trial's feedforward in force `u` and tracking
    /// error `e = r - y` (`[Tsec, TSH]`, K), clamped so that `nominal + u_F` is within limits.
    pub fn next_feedforward(
        &self,
        u: &[Vec<f64>; 2],
        e: &[Vec<f64>; 2],
        nominal: [f64; 2],
        limits: &InputLimits,
    ) -> Result<[Vec<f64>; 2], String> {
        self.check_signals(&[("feedforward", u), ("tracking error", e)])?;
        let b = self.apply_gt(&self.q_weighted(e.clone()));
        let b = plus(b, &self.variation(u), -1.0);
        let (du, _) = self.solve(&b)?;
        Ok(self.clamped(u, &du, nominal, limits))
    }

    /// Spectral radius of the trial-to-trial map `T = I - A⁻¹B` on the model (power iteration
    /// from a fixed start), the convergence condition of the module doc: below 1 converges.
    pub fn spectral_radius(&self, iterations: usize) -> Result<f64, String> {
        let n = self.n;
        // A deterministic start with every frequency in it.
        let mut v: [Vec<f64>; 2] = std::array::from_fn(|j| {
            (0..n)
                .map(|k| match k {
                    // the held first sample is not part of the iteration
                    0 => 0.0,
                    _ => ((k * 7919 + j * 104_729) % 1000) as f64 / 1000.0 - 0.5,
                })
                .collect()
        });
        let norm = |v: &[Vec<f64>; 2]| v.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
        let mut rho = 0.0;
        for _ in 0..iterations {
            let bv = self.apply_b(&v);
            let (abv, _) = self.solve(&bv)?;
            let tv: [Vec<f64>; 2] =
                std::array::from_fn(|j| (0..n).map(|k| v[j][k] - abv[j][k]).collect());
            let nv = norm(&v);
            let nt = norm(&tv);
            rho = nt / nv;
            v = tv.map(|ch| ch.into_iter().map(|x| x / nt).collect());
        }
        Ok(rho)
    }
}

impl LiftedModel {
    /// The model lifted over trials of `n` samples at sample time `ts`.
    pub fn new(model: &ClosedLoopModel, n: usize, ts: f64) -> Result<Self, String> {
        model.check_ts(ts)?;
        if n == 0 {
            return Err("a trial needs at least one sample".into());
        }
        let len = 2 * n;
        let mut planner = FftPlanner::new();
        let fft = planner.plan_fft_forward(len);
        let ifft = planner.plan_fft_inverse(len);
        let pulses = model.pulses(n);
        let spectra = |p: &[[Vec<f64>; 2]; 2], f: &dyn Fn(&[f64]) -> Vec<f64>| {
            std::array::from_fn(|i| {
                std::array::from_fn(|j| {
                    let mut buf: Vec<Complex<f64>> = f(&p[i][j])
                        .into_iter()
                        .map(|v| Complex::new(v, 0.0))
                        .chain(std::iter::repeat(Complex::new(0.0, 0.0)))
                        .take(len)
                        .collect();
                    fft.process(&mut buf);
                    buf
                })
            })
        };
        let in_pulses = pulses_of(&model.input_step, n);
        let h = spectra(&pulses, &|p| p.to_vec());
        let h_in = spectra(&in_pulses, &|p| p.to_vec());
        let h_in_d = spectra(&in_pulses, &differences);
        Ok(Self {
            n,
            ts,
            h,
            h_in,
            h_in_d,
            fft,
            ifft,
        })
    }

    /// `G v`: the outputs' response to the feedforward `v`.
    pub fn apply_g(&self, v: &[Vec<f64>; 2]) -> [Vec<f64>; 2] {
        self.product(&self.h, v, false)
    }

    /// `Gᵀ w`: `(Gᵀ w)_j[k] = Σ_i Σ_m h_ij[m] w_i[k + m]`, by convolving the reversed signal.
    pub fn apply_gt(&self, w: &[Vec<f64>; 2]) -> [Vec<f64>; 2] {
        self.product(&self.h, w, true)
    }

    /// `H v`: the plant inputs' response (feedforward and feedback's reaction) to `v`.
    pub fn apply_h(&self, v: &[Vec<f64>; 2]) -> [Vec<f64>; 2] {
        self.product(&self.h_in, v, false)
    }

    /// `M v` for the lifted Toeplitz `M` of `spectra`, or `Mᵀ v` when `transposed` (blocks
    /// swapped, signal reversed in and out).
    fn product(&self, spectra: &Spectra, v: &[Vec<f64>; 2], transposed: bool) -> [Vec<f64>; 2] {
        self.combine(&[(spectra, &self.spectra(v, transposed))], transposed)
    }

    /// `Σ M_t v_t` over the terms `(spectra of M_t, spectra of v_t)`, transposed or not, with one
    /// inverse FFT: both outputs are real, so they travel as the real and imaginary part.
    fn combine(
        &self,
        terms: &[(&Spectra, &[Vec<Complex<f64>>; 2])],
        transposed: bool,
    ) -> [Vec<f64>; 2] {
        let len = 2 * self.n;
        let mut acc = vec![Complex::new(0.0, 0.0); len];
        for (m, v) in terms {
            let h = |out: usize, inp: usize| {
                if transposed {
                    &m[inp][out]
                } else {
                    &m[out][inp]
                }
            };
            let (h00, h01, h10, h11) = (h(0, 0), h(0, 1), h(1, 0), h(1, 1));
            for f in 0..len {
                let y0 = h00[f] * v[0][f] + h01[f] * v[1][f];
                let y1 = h10[f] * v[0][f] + h11[f] * v[1][f];
                acc[f] += y0 + Complex::new(-y1.im, y1.re);
            }
        }
        self.two_signals(acc, transposed)
    }

    /// The inverse FFT of `s_0 + i s_1`, two real signals' spectra: the signals (the first
    /// `n` samples, reversed if asked).
    fn two_signals(&self, mut acc: Vec<Complex<f64>>, reversed: bool) -> Trial {
        self.ifft.process(&mut acc);
        let scale = 1.0 / acc.len() as f64;
        let at = |k: usize| if reversed { self.n - 1 - k } else { k };
        [
            (0..self.n).map(|k| acc[at(k)].re * scale).collect(),
            (0..self.n).map(|k| acc[at(k)].im * scale).collect(),
        ]
    }

    /// The spectra of both channels of `v` (zero-padded, reversed if asked) from one FFT of
    /// `v_0 + i v_1`, split by conjugate symmetry.
    fn spectra(&self, v: &[Vec<f64>; 2], reversed: bool) -> [Vec<Complex<f64>>; 2] {
        let len = 2 * self.n;
        let mut buf = vec![Complex::new(0.0, 0.0); len];
        for (k, (a, b)) in v[0].iter().zip(&v[1]).enumerate() {
            let at = if reversed { self.n - 1 - k } else { k };
            buf[at] = Complex::new(*a, *b);
        }
        self.fft.process(&mut buf);
        let mut a = vec![Complex::new(0.0, 0.0); len];
        let mut b = vec![Complex::new(0.0, 0.0); len];
        for f in 0..len {
            let z = buf[f];
            let zc = buf[(len - f) % len].conj();
            a[f] = (z + zc) * 0.5;
            // (z - zc) / 2i
            let d = (z - zc) * 0.5;
            b[f] = Complex::new(d.im, -d.re);
        }
        [a, b]
    }

    /// Refuses signals that are not one finite value per sample of the trial.
    fn check_signals(&self, signals: &[(&str, &Trial)]) -> Result<(), String> {
        for (name, sig) in signals {
            for ch in sig.iter() {
                if ch.len() != self.n {
                    return Err(format!(
                        "ILC update: {name} has {} samples, the trial {}",
                        ch.len(),
                        self.n
                    ));
                }
                if ch.iter().any(|v| !v.is_finite()) {
                    return Err(format!("ILC update: {name} holds a non-finite value"));
                }
            }
        }
        Ok(())
    }

    /// `u + du` clamped so that `nominal + u_F` lies within the limits, the first sample held
    /// at 0 (module doc).
    fn clamped(&self, u: &Trial, du: &Trial, nominal: [f64; 2], limits: &InputLimits) -> Trial {
        std::array::from_fn(|j| {
            let (lo, hi) = (limits.min[j] - nominal[j], limits.max[j] - nominal[j]);
            (0..self.n)
                .map(|k| {
                    if k == 0 {
                        0.0
                    } else {
                        (u[j][k] + du[j][k]).clamp(lo, hi)
                    }
                })
                .collect()
        })
    }

    /// The circulant preconditioner of the index-optimal update: `Gᵀ W̄_e G + (DH)ᵀ W̄_u (DH) +
    /// prox I` with each channel's weights replaced by their mean over the trial, diagonal in
    /// frequency (a 2x2 block per frequency of the zero-padded transform), applied as
    /// `Eᵀ C⁻¹ E` (`E` the zero padding), symmetric positive definite. Its inverse blocks.
    fn circulant_inverse(
        &self,
        we: [f64; 2],
        wu: [f64; 2],
        prox: f64,
    ) -> Vec<[[Complex<f64>; 2]; 2]> {
        (0..2 * self.n)
            .map(|f| {
                // P = Σ_i w_i conj(g_i)ᵀ g_i over the rows g_i = [m[i][0][f], m[i][1][f]]
                let mut p = [[Complex::new(0.0, 0.0); 2]; 2];
                for (m, w) in [(&self.h, we), (&self.h_in_d, wu)] {
                    for i in 0..2 {
                        for a in 0..2 {
                            for b in 0..2 {
                                p[a][b] += m[i][a][f].conj() * m[i][b][f] * w[i];
                            }
                        }
                    }
                }
                p[0][0] += prox;
                p[1][1] += prox;
                let det = p[0][0] * p[1][1] - p[0][1] * p[1][0];
                [
                    [p[1][1] / det, -p[0][1] / det],
                    [-p[1][0] / det, p[0][0] / det],
                ]
            })
            .collect()
    }

    /// `Eᵀ C⁻¹ E r` for the blocks of [`Self::circulant_inverse`].
    fn apply_circulant(&self, inv: &[[[Complex<f64>; 2]; 2]], r: &[Vec<f64>; 2]) -> [Vec<f64>; 2] {
        let rs = self.spectra(r, false);
        let acc: Vec<Complex<f64>> = inv
            .iter()
            .enumerate()
            .map(|(f, m)| {
                let z0 = m[0][0] * rs[0][f] + m[0][1] * rs[1][f];
                let z1 = m[1][0] * rs[0][f] + m[1][1] * rs[1][f];
                z0 + Complex::new(-z1.im, z1.re)
            })
            .collect();
        self.two_signals(acc, false)
    }

    /// Preconditioned CG on `apply x = b` (symmetric positive definite, as is the
    /// `preconditioner`), the first sample held at 0. From `x = 0` every iterate lowers the quadratic
    /// `x'Ax/2 - b'x`, so a solve stopped at `max_iter` is still a descent step.
    fn pcg(
        &self,
        apply: &Operator,
        preconditioner: &Operator,
        b: &[Vec<f64>; 2],
        max_iter: usize,
        rtol: f64,
    ) -> Result<([Vec<f64>; 2], usize), String> {
        let n = self.n;
        let dot = |a: &[Vec<f64>; 2], b: &[Vec<f64>; 2]| -> f64 {
            (0..2)
                .map(|j| a[j].iter().zip(&b[j]).map(|(x, y)| x * y).sum::<f64>())
                .sum()
        };
        // The first sample is held (module doc): CG on the others.
        let precond = |r: &[Vec<f64>; 2]| -> [Vec<f64>; 2] {
            let mut z = preconditioner(r);
            z[0][0] = 0.0;
            z[1][0] = 0.0;
            z
        };
        let mut x: [Vec<f64>; 2] = [vec![0.0; n], vec![0.0; n]];
        let mut r = b.clone();
        r[0][0] = 0.0;
        r[1][0] = 0.0;
        let b_norm = dot(&r, &r).sqrt();
        if b_norm == 0.0 {
            return Ok((x, 0));
        }
        let mut z = precond(&r);
        let mut p = z.clone();
        let mut rz = dot(&r, &z);
        for it in 1..=max_iter {
            let mut ap = apply(&p);
            ap[0][0] = 0.0;
            ap[1][0] = 0.0;
            let pap = dot(&p, &ap);
            if !(pap > 0.0 && pap.is_finite()) {
                return Err(format!(
                    "ILC update: the normal equations are not positive definite (p'Ap = {pap})"
                ));
            }
            let alpha = rz / pap;
            for j in 0..2 {
                for k in 0..n {
                    x[j][k] += alpha * p[j][k];
                    r[j][k] -= alpha * ap[j][k];
                }
            }
            if dot(&r, &r).sqrt() <= rtol * b_norm {
                return Ok((x, it));
            }
            z = precond(&r);
            let rz_new = dot(&r, &z);
            let beta = rz_new / rz;
            rz = rz_new;
            for j in 0..2 {
                for k in 0..n {
                    p[j][k] = z[j][k] + beta * p[j][k];
                }
            }
        }
        Ok((x, max_iter))
    }

    /// The index-optimal law's next feedforward (`lffc = 4`, module doc): one majorize-minimize
    /// step of the benchmark's `J` against `reference` (the first trial's [`trial_indices`]) on
    /// the model around this trial, with `ff` the feedforward in force, `v` the plant inputs'
    /// deviation from `nominal` (feedback + feedforward as applied) and `e = r - y`.
    #[allow(clippy::too_many_arguments)]
    pub fn next_feedforward_index(
        &self,
        ff: &[Vec<f64>; 2],
        v: &[Vec<f64>; 2],
        e: &[Vec<f64>; 2],
        reference: &[f64; 8],
        prox: f64,
        q_tsec: f64,
        nominal: [f64; 2],
        limits: &InputLimits,
    ) -> Result<[Vec<f64>; 2], String> {
        let n = self.n;
        self.check_signals(&[
            ("feedforward", ff),
            ("plant input", v),
            ("tracking error", e),
        ])?;
        check_index_weights(prox, q_tsec)?;
        if let Some(k) = reference.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
            return Err(format!(
                "ILC update: the reference trial's {} is {}: J against it is undefined",
                INDEX_NAMES[k], reference[k]
            ));
        }
        let ts = self.ts;
        // J = Σ R / 8: per-sample weight of |e_i[k]| and of |Δv_j[k]|.
        let a: [Vec<f64>; 2] = std::array::from_fn(|i| {
            (0..n)
                .map(|k| {
                    let t = k as f64 * ts;
                    let itae: f64 = ITAE_WINDOWS
                        .iter()
                        .zip(&reference[2..6])
                        .filter(|((out, tc, tw), _)| *out == i + 1 && t >= *tc && t < tc + tw)
                        .map(|((_, tc, _), r)| (t - tc) * ts / r)
                        .sum();
                    (ts / reference[i] + itae) / 8.0
                })
                .collect()
        });
        let b = [1.0 / (8.0 * reference[6]), 1.0 / (8.0 * reference[7])];
        let d = [differences(&v[0]), differences(&v[1])];
        // |z| <= z²/(2|z0|) + |z0|/2: the weights of the quadratic that majorizes J at this trial.
        // plus q/2 e1², its own quadratic
        let we: [Vec<f64>; 2] = std::array::from_fn(|i| {
            let q = if i == 0 { q_tsec } else { 0.0 };
            (0..n)
                .map(|k| a[i][k] / e[i][k].abs().max(INDEX_FLOOR_ERROR) + q)
                .collect()
        });
        let wu: [Vec<f64>; 2] = std::array::from_fn(|j| {
            (0..n)
                .map(|k| b[j] / d[j][k].abs().max(INDEX_FLOOR_INPUT))
                .collect()
        });
        let weigh = |w: &[Vec<f64>; 2], x: [Vec<f64>; 2]| -> [Vec<f64>; 2] {
            std::array::from_fn(|i| x[i].iter().zip(&w[i]).map(|(x, w)| x * w).collect())
        };
        let dt = |x: Trial| -> Trial { x.map(|c| differences_transposed(&c)) };

        // Gᵀ W_e G x + (DH)ᵀ W_u (DH) x + prox x, sharing x's spectra and one inverse FFT
        let apply = |x: &[Vec<f64>; 2]| -> [Vec<f64>; 2] {
            let xs = self.spectra(x, false);
            let gx = self.combine(&[(&self.h, &xs)], false);
            let hx = self.combine(&[(&self.h_in, &xs)], false);
            let w1 = self.spectra(&weigh(&we, gx), true);
            let dhx = [differences(&hx[0]), differences(&hx[1])];
            let w2 = self.spectra(&dt(weigh(&wu, dhx)), true);
            let mut out = self.combine(&[(&self.h, &w1), (&self.h_in, &w2)], true);
            for i in 0..2 {
                out[i]
                    .iter_mut()
                    .zip(&x[i])
                    .for_each(|(o, x)| *o += prox * x);
            }
            out
        };
        let rhs = plus(
            self.apply_gt(&weigh(&we, e.clone())),
            &self.product(&self.h_in, &dt(weigh(&wu, d)), true),
            -1.0,
        );
        let mean = |w: &Trial| [0, 1].map(|i| w[i].iter().sum::<f64>() / n as f64);
        let inv = self.circulant_inverse(mean(&we), mean(&wu), prox);
        let circulant = |r: &[Vec<f64>; 2]| self.apply_circulant(&inv, r);
        let (dx, _) = self.pcg(&apply, &circulant, &rhs, INDEX_CG_MAX_ITER, INDEX_CG_RTOL)?;
        Ok(self.clamped(ff, &dx, nominal, limits))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2x2 closed loop: first-order steps with gains `k`, time constants `tau` (samples) and
    /// one sample of delay, the shape C1 gives (a step in u moves y from the next sample on).
    fn model(k: [[f64; 2]; 2], tau: [[f64; 2]; 2], len: usize) -> ClosedLoopModel {
        ClosedLoopModel {
            format: MODEL_FORMAT.into(),
            version: MODEL_VERSION,
            description: "test".into(),
            controller: 1,
            ts: 1.0,
            step: std::array::from_fn(|i| {
                std::array::from_fn(|j| {
                    (0..len)
                        .map(|t| {
                            if t == 0 {
                                0.0
                            } else {
                                k[i][j] * (1.0 - (-((t - 1) as f64 + 1.0) / tau[i][j]).exp())
                            }
                        })
                        .collect()
                })
            }),
            // the feedforward alone moves the plant inputs (no feedback reaction)
            input_step: std::array::from_fn(|i| {
                std::array::from_fn(|j| vec![if i == j { 1.0 } else { 0.0 }; len])
            }),
        }
    }

    fn weights() -> IlcWeights {
        IlcWeights {
            q: [1.0, 1.0],
            r: [1e-3, 1e-3],
            s: [1e-3, 1e-3],
        }
    }

    fn test_model() -> ClosedLoopModel {
        model([[-0.5, 0.1], [0.3, 2.0]], [[8.0, 5.0], [3.0, 4.0]], 60)
    }

    /// Direct lifted product: y_i[k] = Σ_j Σ_(m <= k) h_ij[m] v_j[k - m].
    fn direct_g(m: &ClosedLoopModel, v: &[Vec<f64>; 2]) -> [Vec<f64>; 2] {
        let n = v[0].len();
        let h = m.pulses(n);
        std::array::from_fn(|i| {
            (0..n)
                .map(|k| {
                    (0..2)
                        .map(|j| (0..=k).map(|mm| h[i][j][mm] * v[j][k - mm]).sum::<f64>())
                        .sum()
                })
                .collect()
        })
    }

    fn signal(n: usize, seed: usize) -> [Vec<f64>; 2] {
        std::array::from_fn(|j| {
            (0..n)
                .map(|k| (((k + 3) * (seed + 11) * (j + 5)) % 97) as f64 / 97.0 - 0.5)
                .collect()
        })
    }

    fn dot(a: &[Vec<f64>; 2], b: &[Vec<f64>; 2]) -> f64 {
        (0..2)
            .map(|j| a[j].iter().zip(&b[j]).map(|(x, y)| x * y).sum::<f64>())
            .sum()
    }

    #[test]
    fn fft_products_equal_the_lifted_matrix_and_its_transpose() {
        let m = test_model();
        let n = 150;
        let ilc = NormOptimal::new(&m, weights(), n, 1.0).unwrap();
        let v = signal(n, 1);
        let w = signal(n, 2);
        // the FFT product against the direct one, and <M v, w> = <v, Mᵀ w>
        let same = |got: &Trial, want: &Trial, mt_w: &Trial, what: &str| {
            for i in 0..2 {
                for k in 0..n {
                    assert!((got[i][k] - want[i][k]).abs() < 1e-12, "{what} {i} {k}");
                }
            }
            let (lhs, rhs) = (dot(got, &w), dot(&v, mt_w));
            assert!(
                (lhs - rhs).abs() < 1e-10 * lhs.abs().max(1.0),
                "{what}: {lhs} {rhs}"
            );
        };
        let gv = ilc.apply_g(&v);
        same(&gv, &direct_g(&m, &v), &ilc.apply_gt(&w), "G");
        // Causal: the response at k does not see inputs after k (h[0] = 0 here: none at k).
        let mut v2 = v.clone();
        v2[0][100] += 1.0;
        let gv2 = ilc.apply_g(&v2);
        assert!((0..=100).all(|k| (gv2[0][k] - gv[0][k]).abs() < 1e-12));
        assert!((gv2[0][101] - gv[0][101]).abs() > 0.01);
        // H (the plant inputs' model) by the same products: a model whose input responses are
        // other step responses, against the direct lifted product, and its transpose
        let mut mh = m.clone();
        mh.input_step = m.step.clone();
        mh.input_step[1][0].iter_mut().for_each(|x| *x *= -3.0);
        let ilc_h = NormOptimal::new(&mh, weights(), n, 1.0).unwrap();
        let as_outputs = ClosedLoopModel {
            step: mh.input_step.clone(),
            ..mh.clone()
        };
        let hv = ilc_h.apply_h(&v);
        same(
            &hv,
            &direct_g(&as_outputs, &v),
            &ilc_h.product(&ilc_h.h_in, &w, true),
            "H",
        );
    }

    #[test]
    fn learning_on_the_model_converges_monotonically_and_moves_before_the_step() {
        let m = test_model();
        let n = 200;
        let ilc = NormOptimal::new(&m, weights(), n, 1.0).unwrap();
        let rho = ilc.spectral_radius(30).unwrap();
        assert!(rho < 1.0, "spectral radius {rho}");
        // The reference steps at sample 100; the error the loop leaves is what a feedforward
        // must cancel: e_0 = r filtered by a slow first order (the loop's lag).
        let e0: [Vec<f64>; 2] = std::array::from_fn(|i| {
            (0..n)
                .map(|k| {
                    if k < 100 {
                        0.0
                    } else {
                        [0.2, 1.0][i] * (-((k - 100) as f64) / 10.0).exp()
                    }
                })
                .collect()
        });
        let limits = InputLimits::default();
        let nominal = [50.0, 40.0];
        let mut u: [Vec<f64>; 2] = [vec![0.0; n], vec![0.0; n]];
        let norm = |e: &[Vec<f64>; 2]| dot(e, e).sqrt();
        let mut last = norm(&e0);
        let first = last;
        for _ in 0..10 {
            let gu = ilc.apply_g(&u);
            let e: [Vec<f64>; 2] =
                std::array::from_fn(|i| (0..n).map(|k| e0[i][k] - gu[i][k]).collect());
            let now = norm(&e);
            assert!(now <= last * (1.0 + 1e-9), "{now} > {last}");
            last = now;
            u = ilc.next_feedforward(&u, &e, nominal, &limits).unwrap();
        }
        assert!(last < 0.2 * first, "{last} vs {first}");
        // Non-causal: with one sample of delay the input must move at 99 to act at 100.
        assert!(
            u[0][99].abs() > 1e-3 || u[1][99].abs() > 1e-3,
            "{} {}",
            u[0][99],
            u[1][99]
        );
    }

    #[test]
    fn model_files_round_trip_and_bad_ones_are_refused() {
        let m = test_model();
        let back = ClosedLoopModel::from_json(&m.to_json()).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.fingerprint(), m.fingerprint());
        let mut other = m.clone();
        other.step[1][1][5] += 1e-9;
        assert_ne!(other.fingerprint(), m.fingerprint());
        let mut bad = m.clone();
        bad.version = 9;
        assert!(
            ClosedLoopModel::from_json(&bad.to_json())
                .unwrap_err()
                .contains("version 9")
        );
        // a version-1 file (no input responses) is told its version, not a missing field
        let v1 = m
            .to_json()
            .replace("\"version\": 2", "\"version\": 1")
            .replace("\"input_step\"", "\"ignored\"");
        let err = ClosedLoopModel::from_json(&v1).unwrap_err();
        assert!(
            err.contains("version 1") && err.contains("--loop-model"),
            "{err}"
        );
        let mut bad = m.clone();
        bad.step[0][1].pop();
        assert!(
            ClosedLoopModel::from_json(&bad.to_json())
                .unwrap_err()
                .contains("step[0][1]")
        );
        assert!(ClosedLoopModel::from_json("{}").is_err());
        let text = m.to_json().replace("\"ts\": 1.0", "\"ts\": -1.0");
        assert!(
            ClosedLoopModel::from_json(&text)
                .unwrap_err()
                .contains("ts")
        );
        assert!(
            NormOptimal::new(&m, weights(), 10, 2.0)
                .unwrap_err()
                .contains("Ts")
        );
        let mut w = weights();
        w.r[0] = 0.0;
        assert!(NormOptimal::new(&m, w, 10, 1.0).is_err());
    }

    #[test]
    fn trial_indices_by_hand() {
        // e1 = 1 K from t = 150 s on, e2 = -2 K over [300, 310) s, Av steps by 3 % at t = 5 s
        let n = 1000;
        let e = [
            (0..n).map(|k| if k >= 150 { 1.0 } else { 0.0 }).collect(),
            (0..n)
                .map(|k| if (300..310).contains(&k) { -2.0 } else { 0.0 })
                .collect(),
        ];
        let v = [
            (0..n).map(|k| if k >= 5 { 3.0 } else { 0.0 }).collect(),
            vec![0.5; n],
        ];
        let x = trial_indices(&e, &v, 1.0);
        assert_eq!(x[0], 850.0);
        assert_eq!(x[1], 20.0);
        // ITAE1(100, 200): Σ_(t = 150..299) (t - 100) = Σ_(50..199) = 150 · 249 / 2 = 18 675
        assert_eq!(x[2], 18_675.0);
        // ITAE2(300, 150): Σ_(t = 300..309) 2 (t - 300) = 90; the other windows see nothing
        assert_eq!(x[3], 90.0);
        assert_eq!((x[4], x[5]), (0.0, 0.0));
        // IAVU counts the first sample's move from 0 (N's 0.5 at t = 0)
        assert_eq!((x[6], x[7]), (3.0, 0.5));
    }

    fn c1_standard_trial() -> (Trial, Trial) {
        parse_trial_csv(include_str!(
            "../../tests/data/controller/c1_standard_trial.csv"
        ))
        .unwrap()
    }

    /// `trial_indices` with each `|z|` below the floor `eps` counted as `z²/(2 eps) + eps/2`.
    fn huber_indices(e: &Trial, v: &Trial, ts: f64) -> [f64; 8] {
        let h = |z: f64, eps: f64| {
            if z.abs() >= eps {
                z.abs()
            } else {
                z * z / (2.0 * eps) + eps / 2.0
            }
        };
        let he: Trial = e
            .clone()
            .map(|c| c.iter().map(|z| h(*z, INDEX_FLOOR_ERROR)).collect());
        // the moves' Huber values, as a signal whose moves from 0 are them (all >= 0)
        let hv: Trial = v.clone().map(|c| {
            let mut acc = 0.0;
            differences(&c)
                .iter()
                .map(|d| {
                    acc += h(*d, INDEX_FLOOR_INPUT);
                    acc
                })
                .collect()
        });
        trial_indices(&he, &hv, ts)
    }

    #[test]
    fn index_law_lowers_j_at_every_trial_on_the_identified_model() {
        // The convergence condition of the module doc, checked on the shipped model: with the
        // model as the plant (e and v move by -G Δ and H Δ) and no limit active, J_ε against the
        // first trial (C1's recorded standard trial) plus q/2 ||e1||² plus prox/2 ||Δ||² never
        // rises from trial to trial; J <= J_ε <= J + ε/2 Σ weights. At Ts = 2 s too (the weights carry Ts).
        let (e1, v1) = c1_standard_trial();
        for (ts, trials) in [(1.0, 20), (2.0, 4)] {
            let mut model =
                ClosedLoopModel::from_json(include_str!("../resources/c1_closed_loop.json"))
                    .unwrap();
            model.ts = ts;
            let (mut e, mut v) = (e1.clone(), v1.clone());
            let n = e[0].len();
            let ilc = LiftedModel::new(&model, n, ts).unwrap();
            let reference = trial_indices(&e, &v, ts);
            let (prox, q) = (
                crate::fmu::DEFAULT_ILC_PROX,
                crate::fmu::DEFAULT_ILC_INDEX_Q_TSEC,
            );
            let mean_ratio = |x: [f64; 8]| index_j(&x, &reference);
            let (nominal, limits) = ([48.79, 36.45], InputLimits::default());
            let mut ff = [vec![0.0; n], vec![0.0; n]];
            let mut last = mean_ratio(huber_indices(&e, &v, ts));
            let mut last_sq = q / 2.0 * e[0].iter().map(|x| x * x).sum::<f64>();
            let mut js = vec![mean_ratio(trial_indices(&e, &v, ts))];
            // J_ε - J <= ε/2 per term: J of errors of ε_e/2 and moves of ε_u/2 everywhere
            let gap_bound = mean_ratio(trial_indices(
                &[
                    vec![INDEX_FLOOR_ERROR / 2.0; n],
                    vec![INDEX_FLOOR_ERROR / 2.0; n],
                ],
                &std::array::from_fn(|_| {
                    (1..=n)
                        .map(|k| k as f64 * INDEX_FLOOR_INPUT / 2.0)
                        .collect()
                }),
                ts,
            ));
            let mut gap: f64 = 0.0;
            for _ in 0..trials {
                let next = ilc
                    .next_feedforward_index(&ff, &v, &e, &reference, prox, q, nominal, &limits)
                    .unwrap();
                for j in 0..2 {
                    let (lo, hi) = (limits.min[j] - nominal[j], limits.max[j] - nominal[j]);
                    assert!(
                        next[j].iter().all(|x| *x > lo && *x < hi),
                        "a limit is active"
                    );
                }
                let d: Trial =
                    std::array::from_fn(|i| (0..n).map(|k| next[i][k] - ff[i][k]).collect());
                let (gd, hd) = (ilc.apply_g(&d), ilc.apply_h(&d));
                for i in 0..2 {
                    for k in 0..n {
                        e[i][k] -= gd[i][k];
                        v[i][k] += hd[i][k];
                    }
                }
                let now = mean_ratio(huber_indices(&e, &v, ts));
                let j = mean_ratio(trial_indices(&e, &v, ts));
                let step = prox / 2.0 * dot(&d, &d);
                let sq = q / 2.0 * e[0].iter().map(|x| x * x).sum::<f64>();
                assert!(
                    now + sq + step <= last + last_sq + 1e-12,
                    "Ts {ts}: J_ε {now} + q/2 ||e1||² {sq} + {step} after {last} + {last_sq}"
                );
                last_sq = sq;
                assert!(
                    j <= now && now <= j + gap_bound,
                    "Ts {ts}: J {j}, J_ε {now}"
                );
                gap = gap.max(now - j);
                (last, ff) = (now, next);
                js.push(j);
            }
            println!(
                "Ts {ts}: J on the model {js:.4?}; J_ε - J at most {gap:.2e} (bound {gap_bound:.2e})"
            );
            assert!(js[0] == 1.0 && js[trials] < 0.5, "{js:?}");
        }
    }

    #[test]
    fn both_laws_hold_the_limits_and_do_not_wind_up() {
        let m = test_model();
        let n = 100;
        let ilc = NormOptimal::new(&m, weights(), n, 1.0).unwrap();
        let (nominal, limits) = ([50.0, 40.0], InputLimits::default());
        let reference = [10.0; 8];
        // the test model's plant inputs are the feedforward itself (no feedback reaction)
        type Law<'a> = &'a dyn Fn(&Trial, &Trial) -> Trial;
        let laws: [Law; 2] = [
            &|u, e| ilc.next_feedforward(u, e, nominal, &limits).unwrap(),
            &|u, e| {
                ilc.next_feedforward_index(u, u, e, &reference, 1e-3, 0.1, nominal, &limits)
                    .unwrap()
            },
        ];
        for (law, next) in laws.iter().enumerate() {
            // An error no input within limits can remove: 1000 K on TSH for the whole trial.
            let e = [vec![0.0; n], vec![1000.0; n]];
            let mut u: [Vec<f64>; 2] = [vec![0.0; n], vec![0.0; n]];
            for _ in 0..5 {
                u = next(&u, &e);
                for j in 0..2 {
                    for v in &u[j] {
                        assert!(nominal[j] + v >= limits.min[j] - 1e-12, "law {law}");
                        assert!(nominal[j] + v <= limits.max[j] + 1e-12, "law {law}");
                    }
                }
            }
            let at_limit = |u: &[Vec<f64>; 2]| {
                u[1].iter()
                    .filter(|v| (nominal[1] + **v - limits.max[1]).abs() < 1e-9)
                    .count()
            };
            assert!(at_limit(&u) > 0, "law {law}: the demand saturates N");
            // Once the demand goes (the error is the one the learned input makes), the learned
            // input comes back inside within a few trials.
            let mut back = u.clone();
            for _ in 0..3 {
                let gu = ilc.apply_g(&back);
                let e: [Vec<f64>; 2] = std::array::from_fn(|i| gu[i].iter().map(|v| -v).collect());
                back = next(&back, &e);
            }
            assert_eq!(
                at_limit(&back),
                0,
                "law {law}: still at the limit, wound up"
            );
        }
        // a reference index of 0 makes J undefined: refused, not a NaN
        let mut zero = reference;
        zero[6] = 0.0;
        let u = [vec![0.0; n], vec![0.0; n]];
        let err = ilc
            .next_feedforward_index(&u, &u, &u, &zero, 1e-3, 0.1, nominal, &limits)
            .unwrap_err();
        assert!(err.contains("IAVU1"), "{err}");
    }
}
