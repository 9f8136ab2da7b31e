//! Learning feedforward in closed loop on a linear stand-in plant: the 2x2 FOPDT models of
//! `tuning::IDENTIFIED_MODELS`, discretised exactly under zero-order hold, run trial after trial
//! with a repeated reference and disturbance pattern. The expectations are the paper's shape:
//! the error falls from trial to trial and the feedforward takes over from the feedback, also
//! when the feedback saturates. Measured (10 trials, gamma 0.1, default C1 from the identified
//! models of the revision-2 plant, N limits narrowed to [33, 37.5] Hz, where N saturates in about
//! 160 of the 400 samples of every trial): IAE falls by 33 % (LPF, tau 0; BSN, m 9 alike) while
//! the feedback's share falls by 65 %.

use fmu_controller::bspline::BSplineNetwork;
use fmu_controller::feedback::{ControllerKind, Feedback};
use fmu_controller::lffc::{LearningFilter, LearningLaw};
use fmu_controller::lowpass::ZeroPhaseLowPass;
use fmu_controller::memory::{LearningMemory, LearningSetup};
use fmu_controller::operating_point::{AV, InputLimits, N, NOMINAL_INPUTS, TSEC, TSH};
use fmu_controller::tuning::{IDENTIFIED_MODELS, default_tuning};

const SAMPLES: usize = 400;
const Y0: [f64; 2] = [250.97, 14.65];
/// Narrower than the plant's limits so that the default C1 saturates N in the transient after the
/// Tsec_evap_out step (a kick of b Kp 0.1 K = 1.09 Hz, then the integral) and the saturated case
/// is exercised.
const LIMITS: InputLimits = InputLimits {
    min: [30.0, 33.0],
    max: [70.0, 37.5],
};

/// Exact ZOH discretisation of the four channels with integer-sample dead times.
struct Plant {
    x: [[f64; 2]; 2],
    history: [Vec<f64>; 2],
}

impl Plant {
    fn new() -> Self {
        Self {
            x: [[0.0; 2]; 2],
            history: [Vec::new(), Vec::new()],
        }
    }

    fn output(&self, k: usize) -> [f64; 2] {
        // Repeated disturbance: superheat rises 0.5 K at k = 250 (e.g. a secondary inlet step).
        let d = if k >= 250 { 0.5 } else { 0.0 };
        [
            Y0[TSEC] + self.x[TSEC][AV] + self.x[TSEC][N],
            Y0[TSH] + self.x[TSH][AV] + self.x[TSH][N] + d,
        ]
    }

    fn advance(&mut self, u: [f64; 2]) {
        for j in 0..2 {
            self.history[j].push(u[j] - NOMINAL_INPUTS[j]);
        }
        for (i, row) in self.x.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                let m = IDENTIFIED_MODELS.channel[i][j];
                let a = (-1.0 / m.tau).exp();
                let h = &self.history[j];
                let delayed = h
                    .len()
                    .checked_sub(1 + m.theta as usize)
                    .map_or(0.0, |k| h[k]);
                *x = a * *x + (1.0 - a) * m.k * delayed;
            }
        }
    }
}

/// Feasible at steady state: through G(0)^-1 the final inputs are about Av 52.1 %, N 36.9 Hz.
fn reference(k: usize) -> [f64; 2] {
    [
        Y0[TSEC] - if k >= 50 { 0.1 } else { 0.0 },
        Y0[TSH] - if k >= 100 { 2.5 } else { 0.0 },
    ]
}

struct Trial {
    iae: f64,
    feedback_norm: f64,
    saturated_samples: usize,
    feedback: [Vec<f64>; 2],
}

fn run_trial(mem: &LearningMemory) -> Trial {
    let t = default_tuning(&IDENTIFIED_MODELS).unwrap();
    let limits = LIMITS;
    let mut fb = Feedback::new(ControllerKind::C1, t.c1, t.c2_decoupler, 1.0, limits).unwrap();
    let mut plant = Plant::new();
    let mut trial = Trial {
        iae: 0.0,
        feedback_norm: 0.0,
        saturated_samples: 0,
        feedback: [Vec::new(), Vec::new()],
    };
    for k in 0..SAMPLES {
        let y = plant.output(k);
        let r = reference(k);
        let offset = [
            NOMINAL_INPUTS[AV] + mem.feedforward[AV][k],
            NOMINAL_INPUTS[N] + mem.feedforward[N][k],
        ];
        let s = fb.step(r, y, offset);
        for (ch, &off) in offset.iter().enumerate() {
            assert!(s.command[ch] >= limits.min[ch] && s.command[ch] <= limits.max[ch]);
            assert!((s.command[ch] - off - s.feedback[ch]).abs() < 1e-9);
            trial.feedback[ch].push(s.feedback[ch]);
            trial.feedback_norm += s.feedback[ch].abs() / (limits.max[ch] - limits.min[ch]);
        }
        if (0..2).any(|ch| s.command[ch] == limits.min[ch] || s.command[ch] == limits.max[ch]) {
            trial.saturated_samples += 1;
        }
        // Both errors weighed so that the small Tsec_evap_out step counts as much as TSH's.
        trial.iae += (r[TSEC] - y[TSEC]).abs() / 0.2 + (r[TSH] - y[TSH]).abs() / 2.5;
        plant.advance(s.command);
    }
    trial
}

fn learn(filter: LearningFilter, trials: usize) -> Vec<Trial> {
    let setup = LearningSetup {
        ts: 1.0,
        samples: SAMPLES as u32,
        controller: ControllerKind::C1,
        law: LearningLaw::new(filter, [0.1, 0.1]).unwrap(),
        nominal: NOMINAL_INPUTS,
    };
    let mut mem = LearningMemory::first(setup);
    let mut out = Vec::new();
    for _ in 0..trials {
        let tr = run_trial(&mem);
        mem = mem.learn(tr.feedback.clone(), &LIMITS).unwrap();
        for (ch, nominal) in NOMINAL_INPUTS.iter().enumerate() {
            let lo = LIMITS.min[ch] - nominal;
            let hi = LIMITS.max[ch] - nominal;
            assert!(mem.feedforward[ch].iter().all(|v| (lo..=hi).contains(v)));
        }
        out.push(tr);
    }
    out
}

fn check_learning(trials: &[Trial], ratio: f64) {
    let iae: Vec<f64> = trials.iter().map(|t| t.iae).collect();
    let fb: Vec<f64> = trials.iter().map(|t| t.feedback_norm).collect();
    let sat: Vec<usize> = trials.iter().map(|t| t.saturated_samples).collect();
    eprintln!("IAE {iae:?}\nfeedback {fb:?}\nsaturated {sat:?}");
    // The feedback saturates in the first trial (N on the narrowed limit after the Tsec step).
    assert!(
        trials[0].saturated_samples > 0,
        "no saturation: the case is not exercised"
    );
    for w in iae.windows(2) {
        assert!(w[1] < w[0], "error must fall from trial to trial: {iae:?}");
    }
    assert!(iae.last().unwrap() < &(ratio * iae[0]), "{iae:?}");
    assert!(
        fb.last().unwrap() < &(0.6 * fb[0]),
        "feedforward takes over: {fb:?}"
    );
}

#[test]
fn lpf_learning_lowers_the_error_trial_after_trial() {
    let trials = learn(
        LearningFilter::Lpf(ZeroPhaseLowPass::new(0.0, 1.0).unwrap()),
        10,
    );
    check_learning(&trials, 0.9);
}

#[test]
fn bsn_learning_lowers_the_error_trial_after_trial() {
    let trials = learn(LearningFilter::Bsn(BSplineNetwork::new(9, 2).unwrap()), 10);
    check_learning(&trials, 0.85);
}
