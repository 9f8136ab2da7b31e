//! The PID2018 campaign: C1..C6 on the standard scenario and its summary. [`crate::pid2018::report`]
//! writes its files; [`crate::pid2018::bench`] times it.

use std::time::Instant;

use serde_json::json;

use crate::cosim::scenario::Scenario;
use crate::pid2018::Loop;
use crate::pid2018::indices::{self, Absolute, Weights};
use crate::pid2018::learning::{Arm, TrialResult, run_arms_partial};
use crate::pid2018::robust::{self, Study};
use crate::pid2018::sweep::{self, Grid, Sweep};
use crate::pid2018::tune::TuneResult;

/// The paper's results (spec §6; its tables 1-3): (controller, reference, the J it quotes, its
/// eight relative indices in `indices::RELATIVE_NAMES`' order). The quoted J does not follow
/// from the paper's own indices with equal weights (C3: their mean is 0.7595), and no one set
/// of weights gives all four, so the report also combines the paper's indices with the weights
/// used here: that is the figure to set beside ours.
pub const PAPER: [(&str, &str, f64, [f64; 8]); 4] = [
    (
        "C3",
        "C1",
        0.6536,
        [
            0.5389, 0.6068, 0.6915, 0.9157, 0.5753, 0.6583, 1.0383, 1.0514,
        ],
    ),
    (
        "C4",
        "C1",
        0.4902,
        [
            0.4417, 0.4880, 0.3170, 0.3832, 0.2558, 0.7937, 1.0782, 1.1631,
        ],
    ),
    (
        "C5",
        "C2",
        0.6947,
        [
            1.2542, 0.7397, 0.2221, 0.4441, 0.3472, 0.7822, 0.9517, 1.1497,
        ],
    ),
    (
        "C5",
        "C1",
        0.3744,
        [
            0.4403, 0.3297, 0.3577, 0.0812, 0.1110, 0.1001, 1.0738, 1.5796,
        ],
    ),
];

/// Learning iterations of C5 (the paper does not say; as many as C4).
pub const C5_ITERATIONS: usize = 20;

/// C5's LPF settings. The paper tuned gamma and tau "by trial and error in the direction that
/// reduces the overall index" and does not give them; ours is the same search, lowest J against
/// C2 at iteration 20, on the revision-2 plant (2026-12-18):
/// `harness sweep --base 3 --lffc 2 --reference 2 -n 20 --grid gamma=0.02,0.05,0.1,0.2
/// --grid tau=0,5,10,20,50,100`. PI* alone starts at J 1.639 against C2, and every setting of
/// revision 1's grid (gamma 0.05 to 0.2) ends above that (1.666 to 4.204): the learned input
/// gathers variation faster than it removes error. The axis was extended down to gamma 0.02,
/// where tau 0 ends lowest (1.5005; tau 5 s: 1.5199, the only one falling at every iteration).
/// Revision 1's search gave gamma 0.1, tau 10 s (now 2.078).
pub const C5_GAMMA: f64 = 0.02;
pub const C5_TAU: f64 = 0.0;

/// Learning iterations of C6 (C1 + index-optimal ILC, `lffc = 4`, ours, not the paper's): issue
/// 13 asks for J by iteration 10 and every iteration to 20. Its two weights, `ilc_prox` and
/// `ilc_index_q_Tsec` (the controller FMU's start values), are chosen on the nominal plant and
/// the standard scenario by one rule: the lowest J at iteration 10 among the settings that, at
/// every iteration to 20, meet issue 13's step-3 conditions (RIAVU1, RIAVU2 <= 1.2; each error's
/// 2-norm falling; at most 20 s on a limit) and, on this nominal plant, step 4's convergence
/// test (each error's 2-norm ending below half its first). Grid `ilc_prox` 1e-6, 3e-6, 1e-5,
/// 3e-5, 1e-4 by `ilc_index_q_Tsec` 0, 0.01, 0.03, 0.1, 0.3, 1 (`harness sweep --base 1 --lffc
/// 4 -n 20 --grid ilc_prox=1e-6,3e-6,1e-5,3e-5,1e-4 --grid
/// ilc_index_q_Tsec=0,0.01,0.03,0.1,0.3,1`, the 2-norms from `harness learn --out`),
/// 2026-12-18: prox 1e-6, q 0.3 (J 0.2567 at iteration 10); with q 0 no prox passes (||e1||
/// ends at 0.55 to 0.71 of its first), with q 1 ||e2|| rises at some iteration. The choice lies
/// on the prox axis's edge; prox 3e-7 and 1e-7 (q 0.1, 0.3, 1) give J 0.2566 at iteration 10, the
/// same to 1e-4, so 1e-6 is kept (a smaller prox only stiffens the solve). The floors of |e| and
/// |du| (1e-3) are a free choice, not swept.
///
/// History, said plainly: this law first ran with q 0 (J alone) and prox 1e-5, picked from a
/// Python prototype's nominal runs, and the robustness study was run with that setting (J <= 0.40
/// on all 13 plants, but ||e1|| below half its first on 1 of 13); `ilc_index_q_Tsec` and the
/// step-4 term of the rule were added after seeing that. Before this law, the quadratic law
/// (`lffc = 3`, C6 until 2026-12-18) was chosen by the lowest J at iteration 10 with RIAVU <= 1.2
/// (q_TSH 0.1, s_Av 1, s_N 0.3 from a 36-point grid, J 0.3467), and the study was run with it
/// twice (README, "C6"). The law's safeguard (back to the best trial with half the step when the
/// objective rises; `fmu_controller::ilc` module doc) came after the study too, once a plant
/// asked for a negative superheat (`factor_valve_cv=1.2`) had made C6 run away; it has no
/// setting and never acts on the chosen setting's nominal run, which is bit for bit as before;
/// the rule's other grid points were not run again with it.
pub const C6_ITERATIONS: usize = 20;

/// The learning options that are not the paper's (Q-filter, forgetting, per-channel gains),
/// each as a one-axis `harness sweep` from C4's arm: the report's variant table (issue 13),
/// not new defaults. The default of each (q_tau 0, forgetting 0, factors 1) is C4 itself.
pub const VARIANTS: [(&str, &str); 4] = [
    ("q_tau", "5,20,50"),
    ("forgetting", "0.01,0.05"),
    ("gamma_Av_factor", "0.5"),
    ("gamma_N_factor", "0.5,0"),
];

/// C1..C6; C5 uses the tuned PI* gains when given, the controller's defaults otherwise;
/// `common` controller settings go to every arm first.
pub fn arms(pistar: Option<&TuneResult>, common: &[(String, String)]) -> Vec<Arm> {
    let learner = |label: &str, controller, lffc, gamma, tau, iterations| Arm {
        label: label.into(),
        controller,
        lffc,
        gamma,
        tau,
        bsn_m: 9,
        iterations,
        extra: Vec::new(),
        memory: None,
    };
    let mut c5 = learner("C5", 3, 2, C5_GAMMA, C5_TAU, C5_ITERATIONS);
    if let Some(t) = pistar {
        c5.extra = t.extra();
    }
    let mut all = vec![
        Arm::fixed("C1", 1),
        Arm::fixed("C2", 2),
        learner("C3", 1, 1, 0.1, 0.0, 10),
        learner("C4", 1, 2, 0.1, 0.0, 20),
        c5,
        learner("C6", 1, 4, 0.0, 0.0, C6_ITERATIONS),
    ];
    for a in &mut all {
        let own = std::mem::take(&mut a.extra);
        a.extra = common.iter().cloned().chain(own).collect();
    }
    all
}

pub struct Campaign {
    pub steady: (f64, f64),
    /// The C4 variants of [`VARIANTS`], one sweep per option (empty when not run).
    pub variants: Vec<Sweep>,
    /// C6 on perturbed plants (when run).
    pub robust: Option<Study>,
    pub arms: Vec<Arm>,
    pub results: Vec<Vec<TrialResult>>,
    /// Why an arm stopped before its last iteration (the trials before are kept).
    pub failures: Vec<Option<String>>,
    pub wall_seconds: f64,
    pub pistar_source: String,
    /// Weights of J.
    pub weights: Weights,
}

impl Campaign {
    pub fn by_label(&self, label: &str) -> &[TrialResult] {
        let i = self
            .arms
            .iter()
            .position(|a| a.label == label)
            .expect("known arm");
        &self.results[i]
    }
    pub fn failure(&self, label: &str) -> String {
        self.arms
            .iter()
            .position(|a| a.label == label)
            .and_then(|i| self.failures[i].clone())
            .unwrap_or_default()
    }
    pub fn reference(&self, label: &str) -> Absolute {
        self.by_label(label)[0].absolute
    }
    pub fn j(&self, label: &str, reference: &str, iteration: Option<usize>) -> anyhow::Result<f64> {
        let trials = self.by_label(label);
        let t = match iteration {
            Some(i) => trials
                .iter()
                .find(|t| t.iteration == i)
                .ok_or_else(|| anyhow::anyhow!("{label} has no iteration {i}"))?,
            None => trials.last().ok_or_else(|| {
                anyhow::anyhow!("{label} completed no trial: {}", self.failure(label))
            })?,
        };
        Ok(t.j(&self.reference(reference), &self.weights)?)
    }

    /// `summary.json`: one flat record per (controller, reference, iteration).
    pub fn summary(&self) -> anyhow::Result<serde_json::Value> {
        let mut runs = Vec::new();
        for (arm, trials) in self.arms.iter().zip(&self.results) {
            for reference in ["C1", "C2"] {
                let r = self.reference(reference);
                for t in trials {
                    let rel = t.relative(&r)?;
                    runs.push(json!({
                        "controller": arm.label,
                        "reference": reference,
                        "iteration": t.iteration,
                        "J": indices::combined(&rel, &self.weights),
                        "indices": rel.to_map(),
                        "fb_norm": t.fb_norm,
                        "ff_norm": t.ff_norm,
                    }));
                }
            }
        }
        let abs: serde_json::Map<String, serde_json::Value> = self
            .arms
            .iter()
            .zip(&self.results)
            .filter_map(|(a, t)| {
                let last = t.last()?;
                Some((
                    a.label.clone(),
                    json!({
                        "iteration": last.iteration,
                        "IAE": last.absolute.iae,
                        "ITAE": last.absolute.itae,
                        "IAVU": last.absolute.iavu,
                    }),
                ))
            })
            .collect();
        let failures: serde_json::Map<String, serde_json::Value> = self
            .arms
            .iter()
            .zip(&self.failures)
            .filter_map(|(a, f)| f.as_ref().map(|f| (a.label.clone(), json!(f))))
            .collect();
        Ok(json!({
            "scenario": "scenarios/standard.csv",
            "steady_outputs": {"Tsec_evap_out": self.steady.0, "TSH": self.steady.1},
            "weights": self.weights.0,
            "arms": self.arms,
            "pistar": self.pistar_source,
            "absolute_last": abs,
            "failures": failures,
            "wall_seconds": self.wall_seconds,
            "runs": runs,
        }))
    }
}

/// What a campaign is run with besides the FMUs and the scenario.
pub struct Setup<'a> {
    /// Tuned PI* gains, if any, and where they came from (for the report).
    pub pistar: Option<&'a TuneResult>,
    pub pistar_source: String,
    /// Controller settings for every arm.
    pub common: &'a [(String, String)],
    pub weights: Weights,
    /// Also run the variant table and the robustness study (the README's run does).
    pub extended: bool,
}

/// The number of trials [`run`] runs, for a progress bar.
pub fn trial_count(arms: &[Arm], extended: bool) -> usize {
    let own: usize = arms.iter().map(|a| a.iterations).sum();
    if !extended {
        return own;
    }
    let c4 = arms
        .iter()
        .find(|a| a.label == "C4")
        .map_or(0, |a| a.iterations);
    let variants: usize = VARIANTS
        .iter()
        .map(|(_, v)| 1 + c4 * v.split(',').count())
        .sum();
    let plants = robust::perturbations(&robust::LEVELS).len();
    own + variants + plants * (1 + C6_ITERATIONS)
}

/// Run the campaign on the standard scenario (offsets added to this plant's steady outputs).
pub fn run(
    lp: &Loop,
    offsets: &Scenario,
    setup: Setup,
    parallel: bool,
    progress: &(dyn Fn(&str, usize) + Sync),
) -> anyhow::Result<Campaign> {
    let t0 = Instant::now();
    let (sc, steady) = lp.scenario_for(offsets, setup.common)?;
    let arms = arms(setup.pistar, setup.common);
    let outcomes = run_arms_partial(lp, &sc, &arms, parallel, progress)?;
    let (mut results, failures): (Vec<Vec<TrialResult>>, Vec<_>) = outcomes.into_iter().unzip();
    // the campaign numbers a controller that does not learn 0 (its trial is `C1.csv`, and
    // `summary.json` says iteration 0), its learners from 1
    for (arm, trials) in arms.iter().zip(&mut results) {
        if arm.lffc == 0 {
            trials.iter_mut().for_each(|t| t.iteration = 0);
        }
    }
    // the reference controllers must complete: every index is relative to them
    for (arm, f) in arms.iter().zip(&failures) {
        if let (Some(f), true) = (f, arm.lffc == 0) {
            anyhow::bail!("reference controller failed: {f}");
        }
    }
    let (mut variants, mut robust) = (Vec::new(), None);
    // a campaign with a failed arm is refused by its callers: no use running the rest
    if setup.extended && failures.iter().all(Option::is_none) {
        let by = |l: &str| arms.iter().find(|a| a.label == l).expect("known arm");
        let md = lp.controller.model_description();
        for (name, values) in VARIANTS {
            let axis = (
                name.to_string(),
                values.split(',').map(String::from).collect(),
            );
            let grid = Grid::new(vec![axis], md, by("C4").lffc)?;
            let base = Arm {
                label: "C4".into(),
                ..by("C4").clone()
            };
            let s = sweep::Setup {
                base,
                reference: 1,
                weights: setup.weights,
            };
            variants.push(sweep::run(lp, offsets, grid, s, parallel, progress)?);
        }
        let plants = robust::perturbations(&robust::LEVELS);
        robust = Some(robust::run(
            lp,
            offsets,
            &plants,
            by("C6"),
            &setup.weights,
            parallel,
            progress,
        )?);
    }
    Ok(Campaign {
        steady,
        variants,
        robust,
        arms,
        results,
        failures,
        wall_seconds: t0.elapsed().as_secs_f64(),
        pistar_source: setup.pistar_source,
        weights: setup.weights,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::cosim::master::Table;
    use crate::pid2018::indices::Trial;

    /// A synthetic trial: first-order responses to the standard reference steps with time
    /// constant `tau`, inputs proportional to the outputs.
    pub(crate) fn trial(iteration: usize, tau: f64) -> TrialResult {
        let n = 1201;
        let time: Vec<f64> = (0..n).map(|k| k as f64).collect();
        let step = |t: f64, at: &[(f64, f64)]| {
            at.iter()
                .rev()
                .find(|(s, _)| t >= *s)
                .map_or(0.0, |(_, v)| *v)
        };
        let r1: Vec<f64> = time
            .iter()
            .map(|t| -22.6 + step(*t, &[(100.0, -0.3)]))
            .collect();
        let r2: Vec<f64> = time
            .iter()
            .map(|t| 14.7 + step(*t, &[(300.0, -2.5), (600.0, -5.0), (900.0, -2.5)]))
            .collect();
        let lag = |r: &[f64]| {
            let mut y = vec![r[0]; n];
            for k in 1..n {
                y[k] = y[k - 1] + (r[k - 1] - y[k - 1]) / tau;
            }
            y
        };
        let (y1, y2) = (lag(&r1), lag(&r2));
        let u1: Vec<f64> = y2.iter().map(|v| 48.79 + 2.0 * (v - 14.7)).collect();
        let u2: Vec<f64> = y1.iter().map(|v| 36.45 - 9.0 * (v + 22.6)).collect();
        let signals = Trial {
            ts: 1.0,
            time: time.clone(),
            r: [r1.clone(), r2.clone()],
            y: [y1.clone(), y2.clone()],
            u: [u1.clone(), u2.clone()],
        };
        let absolute = signals.absolute().unwrap();
        let names = [
            "plant.Tsec_evap_out",
            "plant.TSH",
            "controller.Av",
            "controller.N",
            "controller.Av_fb",
            "controller.N_fb",
            "controller.Av_ff",
            "controller.N_ff",
            "Tsec_evap_out_ref",
            "TSH_ref",
        ];
        let zeros = vec![0.0; n];
        let columns = vec![
            y1,
            y2,
            u1.clone(),
            u2.clone(),
            u1,
            u2,
            zeros.clone(),
            zeros,
            r1,
            r2,
        ];
        TrialResult {
            iteration,
            table: Table {
                names: names.iter().map(|s| s.to_string()).collect(),
                time,
                columns,
                types: Vec::new(),
            },
            signals,
            absolute,
            fb_norm: [1.0 / iteration.max(1) as f64, 1.0],
            ff_norm: [0.0, 0.0],
            seconds: 0.0,
        }
    }

    pub(crate) fn campaign() -> Campaign {
        let arms = arms(None, &[]);
        // learners get faster each iteration; C3 stopped after 4 trials
        let results = vec![
            vec![trial(0, 20.0)],
            vec![trial(0, 10.0)],
            (1..=4).map(|i| trial(i, 20.0 - i as f64)).collect(),
            (1..=20).map(|i| trial(i, 20.0 - 0.5 * i as f64)).collect(),
            (1..=C5_ITERATIONS)
                .map(|i| trial(i, 8.0 - 0.2 * i as f64))
                .collect(),
            (1..=C6_ITERATIONS)
                .map(|i| trial(i, 12.0 - 0.4 * i as f64))
                .collect(),
        ];
        Campaign {
            steady: (-22.6, 14.7),
            variants: Vec::new(),
            robust: None,
            arms,
            results,
            failures: vec![
                None,
                None,
                Some("C3: trial 5 failed".into()),
                None,
                None,
                None,
            ],
            wall_seconds: 1.0,
            pistar_source: "test".into(),
            weights: Weights::default(),
        }
    }

    #[test]
    fn summary_has_one_flat_record_per_controller_reference_iteration() {
        let c = campaign();
        let s = c.summary().unwrap();
        let runs = s["runs"].as_array().unwrap();
        // (1 + 1 + 4 + 20 + 20 + 20) trials, each against C1 and C2
        assert_eq!(runs.len(), 2 * 66);
        for r in runs {
            let idx = r["indices"].as_object().unwrap();
            assert_eq!(idx.len(), 8);
            for n in indices::RELATIVE_NAMES {
                assert!(idx[n].is_number(), "{n}");
            }
            assert!(["C1", "C2"].contains(&r["reference"].as_str().unwrap()));
            let ctl = r["controller"].as_str().unwrap();
            let it = r["iteration"].as_u64().unwrap();
            assert_eq!(it == 0, ctl == "C1" || ctl == "C2", "{ctl} {it}");
            // J is the plain mean of the eight ratios
            let mean = idx.values().map(|v| v.as_f64().unwrap()).sum::<f64>() / 8.0;
            assert!((r["J"].as_f64().unwrap() - mean).abs() < 1e-12);
        }
        let self_ref = runs
            .iter()
            .find(|r| r["controller"] == "C1" && r["reference"] == "C1")
            .unwrap();
        assert_eq!(self_ref["J"].as_f64().unwrap(), 1.0);
        // a faster controller than the reference scores below 1
        let c2 = runs
            .iter()
            .find(|r| r["controller"] == "C2" && r["reference"] == "C1")
            .unwrap();
        assert!(c2["indices"]["RIAE2"].as_f64().unwrap() < 1.0);
        assert_eq!(s["failures"]["C3"], "C3: trial 5 failed");
    }
}
