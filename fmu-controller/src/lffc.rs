//! Learning feedforward: the trial-to-trial update `u_F^j = u_F^(j-1) + γ H(u_C^(j-1))`.
//!
//! `H` acts on the whole stored trial (non-causal, zero-phase): the BSN of [`crate::bspline`] or
//! the forward-backward low-pass of [`crate::lowpass`]. `u_C` is the applied feedback share (see
//! [`crate::feedback`]), so when the feedback saturates the learning still sees the part of the
//! effort the plant received and moves `u_F` toward it. The new `u_F` is clamped per sample so that
//! `nominal + u_F` lies within the input limits: the feedforward alone never asks for more than
//! the actuator can give, and the feedback's conditional integration handles the rest.
//!
//! Guards (additions to the paper, both off by default): forgetting factor `phi` and Q-filter,
//! `u_F^j = Q[(1 - phi) u_F^(j-1) + γ H(u_C^(j-1))]`
//! with `Q` the zero-phase first-order low-pass of [`crate::lowpass`]. Learning converges where
//! `|Q (1 - γ H T)| < 1`; where the loop lags by more than 90° (`Re T < 0`) `|1 - γ H T| > 1` and,
//! without `Q`, `u_F` grows there trial after trial (Bristow, Tharayil & Alleyne, IEEE Control
//! Syst. Mag. 26(3) (2006) 96-114, §"Robustness"). Measured (`harness learn --base 3`, PI* + LPF,
//! gamma 0.1, tau 0, 20 trials, 2026-12-13): RIAVU of Av grows to 2.97 without `Q`, stays at 1.02
//! with `q_tau = 10 s`. Both trade a low-frequency bias for that guard: at a frequency
//! where `T = 1` the fixed point learns `γ/(γ + phi)` of the needed input. `Q` also smears `u_F`
//! in time (applied every trial, it diffuses: after `j` trials like one pass of `sqrt(j) q_tau`);
//! forgetting does not.

use crate::bspline::BSplineNetwork;
use crate::ilc::{IndexOptimalSetup, NormOptimalSetup};
use crate::lowpass::ZeroPhaseLowPass;
use crate::operating_point::InputLimits;
use serde::{Deserialize, Serialize};

/// The learning filter `H` (the FMU's `lffc` parameter: 0 to 4).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum LearningFilter {
    /// No learning feedforward.
    None,
    /// B-spline network (`lffc = 1`).
    Bsn(BSplineNetwork),
    /// Zero-phase first-order low-pass (`lffc = 2`).
    Lpf(ZeroPhaseLowPass),
    /// Norm-optimal ILC through a closed-loop model (`lffc = 3`, see [`crate::ilc`]): learns from
    /// the tracking error, not from `u_C`; `gamma` and the Q-filter do not apply.
    NormOptimal(NormOptimalSetup),
    /// Index-optimal ILC (`lffc = 4`, C6, see [`crate::ilc`]): minimises the benchmark's `J`
    /// against the first trial through the closed-loop model; learns from the tracking error and
    /// the plant inputs; `gamma` and the Q-filter do not apply.
    IndexOptimal(IndexOptimalSetup),
}

impl LearningFilter {
    pub fn code(&self) -> i32 {
        match self {
            Self::None => 0,
            Self::Bsn(_) => 1,
            Self::Lpf(_) => 2,
            Self::NormOptimal(_) => 3,
            Self::IndexOptimal(_) => 4,
        }
    }

    pub fn apply(&self, u: &[f64]) -> Vec<f64> {
        match self {
            Self::None => vec![0.0; u.len()],
            Self::Bsn(b) => b.filter(u),
            Self::Lpf(l) => l.filter(u),
            // Learns through `ilc::NormOptimal` from the errors; never filters u_C.
            Self::NormOptimal(_) | Self::IndexOptimal(_) => vec![0.0; u.len()],
        }
    }
}

/// The learning law: filter, per-channel learning gains `[Av, N]`, and the Q-filter.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LearningLaw {
    pub filter: LearningFilter,
    pub gamma: [f64; 2],
    /// Robustness filter on the whole update; `tau = 0` is the identity (the paper's law).
    pub q_filter: ZeroPhaseLowPass,
    /// Forgetting factor `phi` in [0, 1): `u_F^j = Q[(1 - phi) u_F^(j-1) + γ H(u_C^(j-1))]`;
    /// 0 is the paper's law.
    pub forgetting: f64,
}

impl LearningLaw {
    pub fn new(filter: LearningFilter, gamma: [f64; 2]) -> Result<Self, String> {
        if gamma.iter().any(|g| !g.is_finite() || *g < 0.0) {
            return Err(format!(
                "learning gains must be finite and >= 0, got {gamma:?}"
            ));
        }
        Ok(Self {
            filter,
            gamma,
            q_filter: ZeroPhaseLowPass::identity(),
            forgetting: 0.0,
        })
    }

    /// The same law with forgetting factor `phi` in [0, 1) (0 = none).
    pub fn with_forgetting(self, phi: f64) -> Result<Self, String> {
        if !(phi.is_finite() && (0.0..1.0).contains(&phi)) {
            return Err(format!("forgetting factor must be in [0, 1), got {phi}"));
        }
        Ok(Self {
            forgetting: phi,
            ..self
        })
    }

    /// The same law with a Q-filter of time constant `q_tau` (s, 0 = none) at sample time `ts`.
    pub fn with_q_filter(self, q_tau: f64, ts: f64) -> Result<Self, String> {
        let q_filter = ZeroPhaseLowPass::new(q_tau, ts).map_err(|e| format!("Q-filter: {e}"))?;
        Ok(Self { q_filter, ..self })
    }

    /// Short human-readable form, e.g. "BSN (m 9, dilation 2), gamma Av 0.1 N 0.1".
    pub fn describe(&self) -> String {
        let f = match self.filter {
            LearningFilter::None => "none".to_string(),
            LearningFilter::Bsn(b) => format!("BSN (m {}, dilation {})", b.m(), b.dilation()),
            LearningFilter::Lpf(l) => format!("LPF (tau {} s)", l.tau()),
            LearningFilter::NormOptimal(n) => {
                let w = n.weights;
                return format!(
                    "norm-optimal ILC (q {:?}, r {:?}, s {:?}, model {:08x})",
                    w.q, w.r, w.s, n.model
                );
            }
            LearningFilter::IndexOptimal(n) => {
                return format!(
                    "index-optimal ILC (prox {}, q_Tsec {}, model {:08x})",
                    n.prox, n.q_tsec, n.model
                );
            }
        };
        let mut q = if self.q_filter.tau() > 0.0 {
            format!(", Q-filter tau {} s", self.q_filter.tau())
        } else {
            String::new()
        };
        if self.forgetting > 0.0 {
            q += &format!(", forgetting {}", self.forgetting);
        }
        format!("{f}, gamma Av {} N {}{q}", self.gamma[0], self.gamma[1])
    }

    pub fn is_active(&self) -> bool {
        !matches!(self.filter, LearningFilter::None)
    }

    /// Next trial's feedforward from this trial's feedforward `u_f` and feedback `u_c`
    /// (deviations, `[Av, N]`, one value per sample), clamped so `nominal + u_F` is within limits.
    pub fn next_feedforward(
        &self,
        u_f: &[Vec<f64>; 2],
        u_c: &[Vec<f64>; 2],
        nominal: [f64; 2],
        limits: &InputLimits,
    ) -> Result<[Vec<f64>; 2], String> {
        let mut next = [Vec::new(), Vec::new()];
        for ch in 0..2 {
            if u_f[ch].len() != u_c[ch].len() {
                return Err(format!(
                    "channel {ch}: feedforward has {} samples but feedback {}",
                    u_f[ch].len(),
                    u_c[ch].len()
                ));
            }
            if u_c[ch].iter().chain(&u_f[ch]).any(|v| !v.is_finite()) {
                return Err(format!(
                    "channel {ch}: stored trial holds a non-finite value"
                ));
            }
            let lo = limits.min[ch] - nominal[ch];
            let hi = limits.max[ch] - nominal[ch];
            let h = self.filter.apply(&u_c[ch]);
            let raw: Vec<f64> = u_f[ch]
                .iter()
                .zip(&h)
                .map(|(f, hc)| (1.0 - self.forgetting) * f + self.gamma[ch] * hc)
                .collect();
            next[ch] = self
                .q_filter
                .filter(&raw)
                .into_iter()
                .map(|v| v.clamp(lo, hi))
                .collect();
        }
        Ok(next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::operating_point::{AV, N, NOMINAL_INPUTS};

    fn lpf(tau: f64) -> LearningFilter {
        LearningFilter::Lpf(ZeroPhaseLowPass::new(tau, 1.0).unwrap())
    }

    #[test]
    fn constant_feedback_adds_gamma_times_it_each_trial() {
        // u_C = 2 % and 0.5 Hz constant, γ = 0.1 and 0.2: u_F grows by 0.2 and 0.1 per trial.
        let law = LearningLaw::new(lpf(5.0), [0.1, 0.2]).unwrap();
        let mut u_f = [vec![0.0; 50], vec![0.0; 50]];
        let u_c = [vec![2.0; 50], vec![0.5; 50]];
        for j in 1..=3 {
            u_f = law
                .next_feedforward(&u_f, &u_c, NOMINAL_INPUTS, &InputLimits::default())
                .unwrap();
            assert!(u_f[AV].iter().all(|v| (v - 0.2 * j as f64).abs() < 1e-12));
            assert!(u_f[N].iter().all(|v| (v - 0.1 * j as f64).abs() < 1e-12));
        }
    }

    #[test]
    fn q_filter_bounds_the_learned_signal_where_plain_learning_grows() {
        // A feedback that always returns the feedforward's alternating part with the opposite
        // sign of its lag (u_C = +u_F at the Nyquist frequency, the Re T < 0 case) makes plain
        // learning grow by (1 + γ) per trial. The Q-filter (tau 2 s, Ts 1 s) has at Nyquist
        // |Q| = 1/(1 + sin²(π/2)/sinh²(1/4)) = 0.0588 (lowpass module doc), so
        // Q (1 + γ) = 0.0647: the alternating part dies out instead.
        let n = 200;
        let alt: Vec<f64> = (0..n)
            .map(|k| if k % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let plain = LearningLaw::new(lpf(0.0), [0.1, 0.1]).unwrap();
        let guarded = plain.with_q_filter(2.0, 1.0).unwrap();
        let run = |law: &LearningLaw| {
            let mut u_f = [alt.clone(), vec![0.0; n]];
            for _ in 0..5 {
                let u_c = [u_f[AV].clone(), vec![0.0; n]];
                u_f = law
                    .next_feedforward(&u_f, &u_c, NOMINAL_INPUTS, &InputLimits::default())
                    .unwrap();
            }
            u_f[AV][n / 2].abs()
        };
        assert!((run(&plain) - 1.1f64.powi(5)).abs() < 1e-9);
        let s = (0.25f64).sinh();
        let q = 1.0 / (1.0 + 1.0 / (s * s));
        // Away from the ends the forward-backward filter acts as its frequency response.
        let want = (q * 1.1).powi(5);
        assert!(
            (run(&guarded) - want).abs() < 0.05 * want,
            "{}",
            run(&guarded)
        );
        // A constant passes Q unchanged: the learned static part is not biased.
        let mut u_f = [vec![0.0; n], vec![0.0; n]];
        u_f = guarded
            .next_feedforward(
                &u_f,
                &[vec![2.0; n], vec![0.0; n]],
                NOMINAL_INPUTS,
                &InputLimits::default(),
            )
            .unwrap();
        assert!(u_f[AV].iter().all(|v| (v - 0.2).abs() < 1e-12));
        assert!(
            plain
                .with_q_filter(-1.0, 1.0)
                .unwrap_err()
                .contains("Q-filter")
        );
    }

    #[test]
    fn forgetting_converges_to_the_biased_fixed_point() {
        // Constant u_C = 1 each trial, γ = 0.1, phi = 0.1: u_F^j = 0.9 u_F^(j-1) + 0.1, so
        // u_F^j = 1 - 0.9^j by hand (fixed point γ/phi = 1); without forgetting it grows as 0.1 j.
        let law = LearningLaw::new(lpf(0.0), [0.1, 0.1])
            .unwrap()
            .with_forgetting(0.1)
            .unwrap();
        let mut u_f = [vec![0.0; 10], vec![0.0; 10]];
        for j in 1..=30 {
            u_f = law
                .next_feedforward(
                    &u_f,
                    &[vec![1.0; 10], vec![0.0; 10]],
                    NOMINAL_INPUTS,
                    &InputLimits::default(),
                )
                .unwrap();
            let want = 1.0 - 0.9f64.powi(j);
            assert!(
                u_f[AV].iter().all(|v| (v - want).abs() < 1e-12),
                "trial {j}"
            );
        }
        for bad in [-0.1, 1.0, f64::NAN] {
            assert!(law.with_forgetting(bad).is_err());
        }
    }

    #[test]
    fn learned_signal_is_saturated_to_the_input_range() {
        let law = LearningLaw::new(lpf(0.0), [1.0, 1.0]).unwrap();
        let u_f = [vec![0.0; 4], vec![0.0; 4]];
        let u_c = [vec![80.0, -80.0, 1.0, 0.0], vec![30.0, -30.0, 0.0, 0.0]];
        let next = law
            .next_feedforward(&u_f, &u_c, NOMINAL_INPUTS, &InputLimits::default())
            .unwrap();
        assert_eq!(next[AV][0], 100.0 - 48.79);
        assert_eq!(next[AV][1], 10.0 - 48.79);
        assert_eq!(next[AV][2], 1.0);
        assert_eq!(next[N][0], 50.0 - 36.45);
        assert_eq!(next[N][1], 30.0 - 36.45);
    }

    #[test]
    fn none_learns_nothing_and_bad_input_is_an_error() {
        let law = LearningLaw::new(LearningFilter::None, [0.1, 0.1]).unwrap();
        let u_f = [vec![1.0; 3], vec![0.0; 3]];
        let next = law
            .next_feedforward(
                &u_f,
                &[vec![5.0; 3], vec![5.0; 3]],
                NOMINAL_INPUTS,
                &InputLimits::default(),
            )
            .unwrap();
        assert_eq!(next[AV], vec![1.0; 3]);
        let law = LearningLaw::new(lpf(1.0), [0.1, 0.1]).unwrap();
        assert!(
            law.next_feedforward(
                &u_f,
                &[vec![5.0; 2], vec![5.0; 3]],
                NOMINAL_INPUTS,
                &InputLimits::default()
            )
            .is_err()
        );
        assert!(
            law.next_feedforward(
                &u_f,
                &[vec![f64::NAN; 3], vec![5.0; 3]],
                NOMINAL_INPUTS,
                &InputLimits::default()
            )
            .is_err()
        );
        assert!(LearningLaw::new(lpf(1.0), [-0.1, 0.1]).is_err());
    }
}
