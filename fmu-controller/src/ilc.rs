//! Norm-optimal iterative learning control (C6 = C1 + this law, `lffc = 3`).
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
pub const MODEL_VERSION: u32 = 1;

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
    /// of feedforward input `j` (`Av` 1 %, `N` 1 Hz) applied from `t = 0`, minus the unstepped run.
    pub step: [[Vec<f64>; 2]; 2],
}

impl ClosedLoopModel {
    /// Parses and checks a model file's text.
    pub fn from_json(text: &str) -> Result<Self, String> {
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
        for (i, row) in m.step.iter().enumerate() {
            for (j, s) in row.iter().enumerate() {
                if s.len() != len {
                    return Err(format!(
                        "step[{i}][{j}] has {} samples, step[0][0] {len}",
                        s.len()
                    ));
                }
                if s.iter().any(|v| !v.is_finite()) {
                    return Err(format!("step[{i}][{j}] holds a non-finite value"));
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
        for row in &self.step {
            for s in row {
                for v in s {
                    h.update(&v.to_le_bytes());
                }
            }
        }
        h.finalize()
    }

    /// Impulse (pulse) responses `h[i][j][k] = step[k] - step[k - 1]`, `step[-1] = 0`, extended
    /// with the last value's change of 0 (settled) up to `n` samples.
    fn pulses(&self, n: usize) -> [[Vec<f64>; 2]; 2] {
        std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let s = &self.step[i][j];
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

/// The update over trials of `n` samples, with `G` and `Gᵀ` in the frequency domain.
pub struct NormOptimal {
    n: usize,
    weights: IlcWeights,
    /// FFT of the zero-padded pulse responses, `[output][input]`.
    h: [[Vec<Complex<f64>>; 2]; 2],
    fft: Arc<dyn Fft<f64>>,
    ifft: Arc<dyn Fft<f64>>,
    /// Diagonal of `A` per input and sample (the preconditioner).
    diag: [Vec<f64>; 2],
}

impl std::fmt::Debug for NormOptimal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NormOptimal")
            .field("n", &self.n)
            .field("weights", &self.weights)
            .finish_non_exhaustive()
    }
}

/// Iteration cap and relative residual of the conjugate-gradient solve.
const CG_MAX_ITER: usize = 400;
const CG_RTOL: f64 = 1e-9;

impl NormOptimal {
    /// The update for trials of `n` samples at sample time `ts`.
    pub fn new(
        model: &ClosedLoopModel,
        weights: IlcWeights,
        n: usize,
        ts: f64,
    ) -> Result<Self, String> {
        weights.check()?;
        if (model.ts - ts).abs() > 1e-9 * ts {
            return Err(format!(
                "the model was identified at Ts = {} s, the controller samples at {ts} s",
                model.ts
            ));
        }
        if n == 0 {
            return Err("a trial needs at least one sample".into());
        }
        let len = 2 * n;
        let mut planner = FftPlanner::new();
        let fft = planner.plan_fft_forward(len);
        let ifft = planner.plan_fft_inverse(len);
        let pulses = model.pulses(n);
        let h = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let mut buf: Vec<Complex<f64>> = pulses[i][j]
                    .iter()
                    .map(|&v| Complex::new(v, 0.0))
                    .chain(std::iter::repeat(Complex::new(0.0, 0.0)))
                    .take(len)
                    .collect();
                fft.process(&mut buf);
                buf
            })
        });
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
            n,
            weights,
            h,
            fft,
            ifft,
            diag,
        })
    }

    /// `G v`: the outputs' response to the feedforward `v`.
    pub fn apply_g(&self, v: &[Vec<f64>; 2]) -> [Vec<f64>; 2] {
        self.product(v, false)
    }

    /// `Gᵀ w`: `(Gᵀ w)_j[k] = Σ_i Σ_m h_ij[m] w_i[k + m]`, by convolving the reversed signal.
    pub fn apply_gt(&self, w: &[Vec<f64>; 2]) -> [Vec<f64>; 2] {
        self.product(w, true)
    }

    /// `G v`, or `Gᵀ v` when `transposed` (blocks swapped, signal reversed in and out).
    fn product(&self, v: &[Vec<f64>; 2], transposed: bool) -> [Vec<f64>; 2] {
        let vh = [
            self.spectrum(&v[0], transposed),
            self.spectrum(&v[1], transposed),
        ];
        let h = |out: usize, inp: usize| {
            if transposed {
                &self.h[inp][out]
            } else {
                &self.h[out][inp]
            }
        };
        std::array::from_fn(|o| {
            let (h0, h1) = (h(o, 0), h(o, 1));
            let mut acc: Vec<Complex<f64>> = (0..2 * self.n)
                .map(|f| h0[f] * vh[0][f] + h1[f] * vh[1][f])
                .collect();
            self.ifft.process(&mut acc);
            let scale = 1.0 / acc.len() as f64;
            (0..self.n)
                .map(|k| acc[if transposed { self.n - 1 - k } else { k }].re * scale)
                .collect()
        })
    }

    fn spectrum(&self, v: &[f64], reversed: bool) -> Vec<Complex<f64>> {
        let mut buf = vec![Complex::new(0.0, 0.0); 2 * self.n];
        for (k, &x) in v.iter().enumerate() {
            let at = if reversed { self.n - 1 - k } else { k };
            buf[at] = Complex::new(x, 0.0);
        }
        self.fft.process(&mut buf);
        buf
    }

    /// `S Dᵀ D v` per channel.
    fn variation(&self, v: &[Vec<f64>; 2]) -> [Vec<f64>; 2] {
        std::array::from_fn(|j| {
            let n = self.n;
            let d: Vec<f64> = (0..n)
                .map(|k| v[j][k] - if k > 0 { v[j][k - 1] } else { 0.0 })
                .collect();
            (0..n)
                .map(|k| self.weights.s[j] * (d[k] - if k + 1 < n { d[k + 1] } else { 0.0 }))
                .collect()
        })
    }

    /// `B v = GᵀQG v + SDᵀD v` and `A v = B v + R v`.
    fn apply_b(&self, v: &[Vec<f64>; 2]) -> [Vec<f64>; 2] {
        let mut gv = self.apply_g(v);
        for (i, ch) in gv.iter_mut().enumerate() {
            ch.iter_mut().for_each(|x| *x *= self.weights.q[i]);
        }
        let mut out = self.apply_gt(&gv);
        let var = self.variation(v);
        for j in 0..2 {
            for k in 0..self.n {
                out[j][k] += var[j][k];
            }
        }
        out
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
        let n = self.n;
        let dot = |a: &[Vec<f64>; 2], b: &[Vec<f64>; 2]| -> f64 {
            (0..2)
                .map(|j| a[j].iter().zip(&b[j]).map(|(x, y)| x * y).sum::<f64>())
                .sum()
        };
        // The first sample is held (module doc): CG on the others.
        let precond = |r: &[Vec<f64>; 2]| -> [Vec<f64>; 2] {
            std::array::from_fn(|j| {
                (0..n)
                    .map(|k| {
                        if k == 0 {
                            0.0
                        } else {
                            r[j][k] / self.diag[j][k]
                        }
                    })
                    .collect()
            })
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
        for it in 1..=CG_MAX_ITER {
            let mut ap = self.apply_a(&p);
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
            if dot(&r, &r).sqrt() <= CG_RTOL * b_norm {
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
        Ok((x, CG_MAX_ITER))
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
        for (name, sig) in [("feedforward", u), ("tracking error", e)] {
            for ch in sig {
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
        let mut qe = e.clone();
        for (i, ch) in qe.iter_mut().enumerate() {
            ch.iter_mut().for_each(|x| *x *= self.weights.q[i]);
        }
        let mut b = self.apply_gt(&qe);
        let su = self.variation(u);
        for j in 0..2 {
            for k in 0..self.n {
                b[j][k] -= su[j][k];
            }
        }
        let (du, _) = self.solve(&b)?;
        Ok(std::array::from_fn(|j| {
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
        }))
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
        let gv = ilc.apply_g(&v);
        let want = direct_g(&m, &v);
        for i in 0..2 {
            for k in 0..n {
                assert!((gv[i][k] - want[i][k]).abs() < 1e-12, "{i} {k}");
            }
        }
        // <G v, w> = <v, Gᵀ w>
        let lhs = dot(&gv, &w);
        let rhs = dot(&v, &ilc.apply_gt(&w));
        assert!(
            (lhs - rhs).abs() < 1e-10 * lhs.abs().max(1.0),
            "{lhs} {rhs}"
        );
        // Causal: the response at k does not see inputs after k (h[0] = 0 here: none at k).
        let mut v2 = v.clone();
        v2[0][100] += 1.0;
        let gv2 = ilc.apply_g(&v2);
        assert!((0..=100).all(|k| (gv2[0][k] - gv[0][k]).abs() < 1e-12));
        assert!((gv2[0][101] - gv[0][101]).abs() > 0.01);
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
    fn limits_hold_and_a_saturated_demand_does_not_wind_up() {
        let m = test_model();
        let n = 100;
        let ilc = NormOptimal::new(&m, weights(), n, 1.0).unwrap();
        // An error no input within limits can remove: 1000 K on TSH for the whole trial.
        let e = [vec![0.0; n], vec![1000.0; n]];
        let nominal = [50.0, 40.0];
        let limits = InputLimits::default();
        let mut u: [Vec<f64>; 2] = [vec![0.0; n], vec![0.0; n]];
        for _ in 0..5 {
            u = ilc.next_feedforward(&u, &e, nominal, &limits).unwrap();
            for j in 0..2 {
                for v in &u[j] {
                    assert!(nominal[j] + v >= limits.min[j] - 1e-12);
                    assert!(nominal[j] + v <= limits.max[j] + 1e-12);
                }
            }
        }
        // Once the demand goes, the learned input comes back inside within a few trials.
        let at_limit = |u: &[Vec<f64>; 2]| {
            u[1].iter()
                .filter(|v| (nominal[1] + **v - limits.max[1]).abs() < 1e-9)
                .count()
        };
        assert!(at_limit(&u) > 0, "the demand saturates N");
        let mut back = u.clone();
        for _ in 0..3 {
            let gu = ilc.apply_g(&back);
            let e: [Vec<f64>; 2] = std::array::from_fn(|i| gu[i].iter().map(|v| -v).collect());
            back = ilc.next_feedforward(&back, &e, nominal, &limits).unwrap();
        }
        assert_eq!(at_limit(&back), 0, "still at the limit: wound up");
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
}
