//! Performance indices of the PID2018 benchmark (spec `benchmark.md` §3).
//!
//! e = r - y sampled every `Ts`; IAE and ITAE are rectangle sums (the benchmark's discrete
//! definition, not a trapezoid), IAVU sums the absolute input increments. The relative indices
//! are ratios against a reference controller run on the same scenario, and J is their weighted
//! mean. The arithmetic is a handful of sums, so no numerics crate is used.

use serde::{Deserialize, Serialize};

/// Tolerance when matching sample times to window bounds (times are `k * Ts`).
const TIME_EPS: f64 = 1e-9;

/// Names of the eight relative indices in the paper's order (also the JSON keys).
pub const RELATIVE_NAMES: [&str; 8] = [
    "RIAE1",
    "RIAE2",
    "RITAE1_100_200",
    "RITAE2_300_150",
    "RITAE2_600_150",
    "RITAE2_900_300",
    "RIAVU1",
    "RIAVU2",
];

/// Names of the absolute indices, in the order of [`Absolute::as_array`].
pub const ABSOLUTE_NAMES: [&str; 8] = [
    "IAE1",
    "IAE2",
    "ITAE1_100_200",
    "ITAE2_300_150",
    "ITAE2_600_150",
    "ITAE2_900_300",
    "IAVU1",
    "IAVU2",
];

/// ITAE windows `(output 1|2, tc, ts)` of the standard scenario, in the paper's order. The
/// controller FMU's index-optimal law (C6) minimises the same indices with its own copy (this
/// crate talks to it through FMI only); a test keeps the two equal.
pub const STANDARD_WINDOWS: [(usize, f64, f64); 4] = [
    (1, 100.0, 200.0),
    (2, 300.0, 150.0),
    (2, 600.0, 150.0),
    (2, 900.0, 300.0),
];

/// The time a trial must reach for every ITAE window to lie in it, s (1200 s: TSH's from
/// 900 s for 300 s), and the window that ends last.
pub fn windows_end() -> (f64, (usize, f64, f64)) {
    let last = STANDARD_WINDOWS
        .into_iter()
        .max_by(|a, b| (a.1 + a.2).total_cmp(&(b.1 + b.2)))
        .expect("four windows");
    (last.1 + last.2, last)
}

/// For a trial or scenario ending at `end` s: None when it reaches [`windows_end`] (to within
/// `eps` s), else the time it must reach and the window that ends there, named
/// (`ITAE2(900, 300)`).
pub fn short_of_windows(end: f64, eps: f64) -> Option<(f64, String)> {
    let (need, (output, tc, tw)) = windows_end();
    (end < need - eps).then(|| (need, format!("ITAE{output}({tc}, {tw})")))
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum IndexError {
    #[error("signals have different lengths ({0})")]
    Length(String),
    #[error("need at least two samples to compute indices, got {0}")]
    TooShort(usize),
    #[error("time is not sampled every Ts = {ts} s: sample {k} is at t = {t} s")]
    Sampling { ts: f64, k: usize, t: f64 },
    #[error("non-finite value in signal {name} at t = {t} s")]
    NonFinite { name: &'static str, t: f64 },
    #[error(
        "reference index {name} is {value:.1e}, zero to within rounding (below {NOISE_FLOOR:e}): \
         the relative index is undefined (does the scenario move the references?)"
    )]
    ZeroReference { name: &'static str, value: f64 },
    #[error("weights must be finite, non-negative and not all zero")]
    Weights,
}

/// One closed-loop trial sampled every `ts`: references, outputs (1 = Tsec_evap_out, 2 = TSH)
/// and plant inputs (1 = Av, 2 = N).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Trial {
    pub ts: f64,
    pub time: Vec<f64>,
    pub r: [Vec<f64>; 2],
    pub y: [Vec<f64>; 2],
    pub u: [Vec<f64>; 2],
}

/// Absolute indices of one trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Absolute {
    pub iae: [f64; 2],
    /// ITAE over [`STANDARD_WINDOWS`], same order.
    pub itae: [f64; 4],
    pub iavu: [f64; 2],
}

impl Absolute {
    /// The eight values in the paper's order.
    pub fn as_array(&self) -> [f64; 8] {
        [
            self.iae[0],
            self.iae[1],
            self.itae[0],
            self.itae[1],
            self.itae[2],
            self.itae[3],
            self.iavu[0],
            self.iavu[1],
        ]
    }

    /// Keyed map for JSON output (see [`ABSOLUTE_NAMES`]).
    pub fn to_map(&self) -> serde_json::Map<String, serde_json::Value> {
        ABSOLUTE_NAMES
            .iter()
            .zip(self.as_array())
            .map(|(n, v)| (n.to_string(), serde_json::json!(v)))
            .collect()
    }
}

/// The eight relative indices, in the paper's order (see [`RELATIVE_NAMES`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Relative(pub [f64; 8]);

impl Relative {
    pub fn get(&self, name: &str) -> Option<f64> {
        RELATIVE_NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| self.0[i])
    }

    /// Keyed map for JSON output.
    pub fn to_map(&self) -> serde_json::Map<String, serde_json::Value> {
        RELATIVE_NAMES
            .iter()
            .zip(self.0)
            .map(|(n, v)| (n.to_string(), serde_json::json!(v)))
            .collect()
    }
}

/// Weights of J, one per relative index; all 1 by default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Weights(pub [f64; 8]);

impl Default for Weights {
    fn default() -> Self {
        Weights([1.0; 8])
    }
}

impl Weights {
    pub fn new(w: [f64; 8]) -> Result<Self, IndexError> {
        let ok = w.iter().all(|x| x.is_finite() && *x >= 0.0) && w.iter().sum::<f64>() > 0.0;
        if ok {
            Ok(Weights(w))
        } else {
            Err(IndexError::Weights)
        }
    }
}

/// IAE = sum |e| Ts over all samples.
pub fn iae(r: &[f64], y: &[f64], ts: f64) -> f64 {
    r.iter().zip(y).map(|(r, y)| (r - y).abs()).sum::<f64>() * ts
}

/// ITAE(tc, tw) = sum over tc <= t < tc + tw of (t - tc)|e(t)| Ts.
pub fn itae(time: &[f64], r: &[f64], y: &[f64], ts: f64, tc: f64, tw: f64) -> f64 {
    time.iter()
        .zip(r.iter().zip(y))
        .filter(|(t, _)| **t >= tc - TIME_EPS && **t < tc + tw - TIME_EPS)
        .map(|(t, (r, y))| (t - tc) * (r - y).abs())
        .sum::<f64>()
        * ts
}

/// IAVU = sum |u(k) - u(k-1)|.
pub fn iavu(u: &[f64]) -> f64 {
    u.windows(2).map(|w| (w[1] - w[0]).abs()).sum()
}

impl Trial {
    fn check(&self) -> Result<(), IndexError> {
        let n = self.time.len();
        let lens = [
            self.r[0].len(),
            self.r[1].len(),
            self.y[0].len(),
            self.y[1].len(),
            self.u[0].len(),
            self.u[1].len(),
        ];
        if lens.iter().any(|l| *l != n) {
            return Err(IndexError::Length(format!("time {n}, r/y/u {lens:?}")));
        }
        if n < 2 {
            return Err(IndexError::TooShort(n));
        }
        if !(self.ts.is_finite() && self.ts > 0.0) {
            return Err(IndexError::Sampling {
                ts: self.ts,
                k: 0,
                t: self.time[0],
            });
        }
        let t0 = self.time[0];
        for (k, t) in self.time.iter().enumerate() {
            let expect = t0 + k as f64 * self.ts;
            if (t - expect).abs() > 1e-6 * self.ts.max(1.0) {
                return Err(IndexError::Sampling {
                    ts: self.ts,
                    k,
                    t: *t,
                });
            }
        }
        let named: [(&'static str, &Vec<f64>); 6] = [
            ("r1", &self.r[0]),
            ("r2", &self.r[1]),
            ("y1", &self.y[0]),
            ("y2", &self.y[1]),
            ("u1", &self.u[0]),
            ("u2", &self.u[1]),
        ];
        for (name, v) in named {
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                return Err(IndexError::NonFinite {
                    name,
                    t: self.time[k],
                });
            }
        }
        Ok(())
    }

    /// The absolute indices with the standard ITAE windows.
    pub fn absolute(&self) -> Result<Absolute, IndexError> {
        self.check()?;
        let ts = self.ts;
        let mut itae_v = [0.0; 4];
        for (slot, (i, tc, tw)) in itae_v.iter_mut().zip(STANDARD_WINDOWS) {
            *slot = itae(&self.time, &self.r[i - 1], &self.y[i - 1], ts, tc, tw);
        }
        Ok(Absolute {
            iae: [
                iae(&self.r[0], &self.y[0], ts),
                iae(&self.r[1], &self.y[1], ts),
            ],
            itae: itae_v,
            iavu: [iavu(&self.u[0]), iavu(&self.u[1])],
        })
    }

    /// 2-norm of each tracking error over the trial, sqrt(Ts Σ (r - y)²), in K s^0.5
    /// (ILC's convergence measure; issue 13).
    pub fn error_norms(&self) -> [f64; 2] {
        [0, 1].map(|i| {
            let s: f64 = self.r[i]
                .iter()
                .zip(&self.y[i])
                .map(|(r, y)| (r - y) * (r - y))
                .sum();
            (self.ts * s).sqrt()
        })
    }

    /// Seconds each input spends on one of its `limits` (within 1e-9): the samples on a limit
    /// times Ts.
    pub fn seconds_on_limits(&self, limits: &[(f64, f64); 2]) -> [f64; 2] {
        [0, 1].map(|i| {
            let (lo, hi) = limits[i];
            let on = self.u[i]
                .iter()
                .filter(|u| **u <= lo + 1e-9 || **u >= hi - 1e-9)
                .count();
            on as f64 * self.ts
        })
    }
}

/// Ratios of a controller's indices to a reference controller's.
/// Below this a reference index (K s, K s², % s or Hz s) is rounding, not a response: a flat
/// scenario gives errors of 1e-13 K, whose ratios mean nothing. A real response is many orders
/// above it (a 1 mK error held for 1 ms is 1e-6 K s).
pub const NOISE_FLOOR: f64 = 1e-9;

pub fn relative(ctrl: &Absolute, reference: &Absolute) -> Result<Relative, IndexError> {
    let c = ctrl.as_array();
    let r = reference.as_array();
    let mut out = [0.0; 8];
    for k in 0..8 {
        if r[k].is_nan() || r[k].abs() < NOISE_FLOOR {
            return Err(IndexError::ZeroReference {
                name: RELATIVE_NAMES[k],
                value: r[k],
            });
        }
        out[k] = c[k] / r[k];
    }
    Ok(Relative(out))
}

/// J = sum w_k R_k / sum w_k.
pub fn combined(rel: &Relative, w: &Weights) -> f64 {
    let num: f64 = rel.0.iter().zip(w.0).map(|(r, w)| r * w).sum();
    num / w.0.iter().sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Five samples, Ts = 2: hand sums below.
    fn small() -> Trial {
        Trial {
            ts: 2.0,
            time: vec![0.0, 2.0, 4.0, 6.0, 8.0],
            r: [vec![1.0; 5], vec![0.0, 0.0, -1.0, -1.0, -1.0]],
            y: [
                vec![1.0, 0.5, 2.0, 1.0, 1.25],
                vec![0.0, 0.0, 0.0, -0.5, -1.0],
            ],
            u: [vec![10.0, 12.0, 11.0, 11.0, 15.0], vec![30.0; 5]],
        }
    }

    #[test]
    fn error_norms_and_limit_time_by_hand() {
        let t = small();
        // e1² = 0, .25, 1, 0, .0625 -> 1.3125 * Ts 2 = 2.625; e2² = 0, 0, 1, .25, 0 -> 2.5
        let n = t.error_norms();
        assert!((n[0] - 2.625f64.sqrt()).abs() < 1e-12, "{n:?}");
        assert!((n[1] - 2.5f64.sqrt()).abs() < 1e-12, "{n:?}");
        // Av on 10 once (t = 0) and on 15 (the upper limit here) once; N on 30 all five.
        let on = t.seconds_on_limits(&[(10.0, 15.0), (30.0, 50.0)]);
        assert_eq!(on, [4.0, 10.0]);
        assert_eq!(
            t.seconds_on_limits(&[(0.0, 100.0), (0.0, 100.0)]),
            [0.0, 0.0]
        );
    }

    #[test]
    fn hand_computed_values() {
        let t = small();
        // |e1| = 0, .5, 1, 0, .25 -> sum 1.75, times Ts = 3.5
        assert!((iae(&t.r[0], &t.y[0], t.ts) - 3.5).abs() < 1e-12);
        // |e2| = 0, 0, 1, .5, 0 -> 1.5 * 2 = 3
        assert!((iae(&t.r[1], &t.y[1], t.ts) - 3.0).abs() < 1e-12);
        // window [2, 6): t = 2 (0 * .5), t = 4 (2 * 1) -> 2 * Ts = 4; t = 6 excluded
        assert!((itae(&t.time, &t.r[0], &t.y[0], t.ts, 2.0, 4.0) - 4.0).abs() < 1e-12);
        // window [4, 10) on e2: t=4: 0*1, t=6: 2*.5, t=8: 4*0 -> 1 * 2 = 2
        assert!((itae(&t.time, &t.r[1], &t.y[1], t.ts, 4.0, 6.0) - 2.0).abs() < 1e-12);
        // |du| = 2 + 1 + 0 + 4 = 7
        assert_eq!(iavu(&t.u[0]), 7.0);
        assert_eq!(iavu(&t.u[1]), 0.0);
    }

    fn scenario_like(gain: f64) -> Trial {
        let n = 1201;
        let time: Vec<f64> = (0..n).map(|k| k as f64).collect();
        let r1: Vec<f64> = time
            .iter()
            .map(|t| if *t >= 100.0 { -0.3 } else { 0.0 })
            .collect();
        let r2: Vec<f64> = time
            .iter()
            .map(|t| match *t {
                t if t >= 900.0 => -2.5,
                t if t >= 600.0 => -5.0,
                t if t >= 300.0 => -2.5,
                _ => 0.0,
            })
            .collect();
        // first-order responses with time constant `gain`
        let lag = |r: &Vec<f64>| {
            let mut y = vec![0.0; n];
            for k in 1..n {
                y[k] = y[k - 1] + (r[k - 1] - y[k - 1]) / gain;
            }
            y
        };
        let y1 = lag(&r1);
        let y2 = lag(&r2);
        let u1 = y2.iter().map(|v| 48.79 - 3.0 * v).collect();
        let u2 = y1.iter().map(|v| 36.45 - 5.0 * v).collect();
        Trial {
            ts: 1.0,
            time,
            r: [r1, r2],
            y: [y1, y2],
            u: [u1, u2],
        }
    }

    #[test]
    fn itae_windows_by_hand_on_a_step() {
        // e1 after the step at 100 under the lag: 0.3 (1 - 1/tau)^(k) ... closed form sum
        let t = scenario_like(10.0);
        let a = t.absolute().unwrap();
        let q: f64 = 0.9;
        // at t = 100 + k: y lags r by one sample, e(100 + k) = -0.3 q^k
        let expect: f64 = (0..200).map(|k| k as f64 * 0.3 * q.powi(k)).sum();
        assert!(
            (a.itae[0] - expect).abs() < 1e-9,
            "{} {}",
            a.itae[0],
            expect
        );
    }

    #[test]
    fn controller_against_itself_is_one() {
        let a = scenario_like(20.0).absolute().unwrap();
        let rel = relative(&a, &a).unwrap();
        assert!(rel.0.iter().all(|v| *v == 1.0));
        assert_eq!(combined(&rel, &Weights::default()), 1.0);
        let w = Weights::new([1.0, 2.0, 0.0, 0.5, 1.0, 1.0, 3.0, 1.0]).unwrap();
        assert!((combined(&rel, &w) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn faster_controller_scores_below_one_and_weights_act() {
        let fast = scenario_like(5.0).absolute().unwrap();
        let slow = scenario_like(20.0).absolute().unwrap();
        let rel = relative(&fast, &slow).unwrap();
        for (name, v) in RELATIVE_NAMES.iter().zip(rel.0).take(6) {
            assert!(v < 1.0, "{name} = {v}");
        }
        let j = combined(&rel, &Weights::default());
        assert!((j - rel.0.iter().sum::<f64>() / 8.0).abs() < 1e-15);
        let mut only_iae1 = [0.0; 8];
        only_iae1[0] = 4.0;
        let w = Weights::new(only_iae1).unwrap();
        assert_eq!(combined(&rel, &w), rel.0[0]);
        assert_eq!(rel.get("RIAE1"), Some(rel.0[0]));
    }

    #[test]
    fn zero_reference_is_an_error() {
        let mut t = scenario_like(10.0);
        let a = t.absolute().unwrap();
        t.u[1] = vec![36.45; t.time.len()];
        let flat = t.absolute().unwrap();
        assert_eq!(
            relative(&a, &flat),
            Err(IndexError::ZeroReference {
                name: "RIAVU2",
                value: 0.0
            })
        );
        let msg = relative(&a, &flat).unwrap_err().to_string();
        assert!(msg.contains("RIAVU2"), "{msg}");
        // moves of 1e-14 Hz, rounding: as zero
        for (k, u) in t.u[1].iter_mut().enumerate() {
            *u += 1e-14 * (k % 2) as f64;
        }
        let noise = t.absolute().unwrap();
        assert!(noise.as_array()[7] > 0.0);
        let msg = relative(&a, &noise).unwrap_err().to_string();
        assert!(
            msg.contains("RIAVU2 is") && msg.contains("zero to within rounding"),
            "{msg}"
        );
    }

    #[test]
    fn bad_input_is_rejected() {
        let mut t = small();
        t.y[1][2] = f64::NAN;
        assert!(matches!(
            t.absolute(),
            Err(IndexError::NonFinite { name: "y2", .. })
        ));
        let mut t = small();
        t.time[3] = 6.5;
        assert!(matches!(
            t.absolute(),
            Err(IndexError::Sampling { k: 3, .. })
        ));
        let mut t = small();
        t.u[0].pop();
        assert!(matches!(t.absolute(), Err(IndexError::Length(_))));
        assert_eq!(Weights::new([0.0; 8]), Err(IndexError::Weights));
        assert_eq!(
            Weights::new([1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]),
            Err(IndexError::Weights)
        );
    }
}
