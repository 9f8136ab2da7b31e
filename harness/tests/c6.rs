//! C6 (C1 + index-optimal ILC) on the real FMUs and the standard scenario, against the targets
//! of issue 13 (README, "C6"), and the plant's uncertainty factors as the robustness study sets
//! them.

mod common;

use common::with_loop;
use harness::pid2018::campaign::{self, C6_ITERATIONS};
use harness::pid2018::indices::Weights;
use harness::pid2018::learning::{self, Arm, TrialResult, run_arm};
use harness::pid2018::robust::{self, Perturbation};
use harness::pid2018::{self, INPUT_LIMITS, Loop};

fn arm(label: &str) -> Arm {
    campaign::arms(None, &[])
        .into_iter()
        .find(|a| a.label == label)
        .unwrap()
}

fn standard(lp: &Loop, set: &[(String, String)]) -> harness::cosim::scenario::Scenario {
    let offsets =
        harness::cosim::scenario::Scenario::read(&pid2018::standard_scenario_path()).unwrap();
    lp.scenario_for(&offsets, set).unwrap().0
}

#[test]
fn c6_keeps_riavu_and_limits_and_its_j_and_error_norms_fall() {
    with_loop(|lp| {
        let sc = standard(lp, &[]);
        let c1 = run_arm(lp, &sc, &arm("C1"), |_| {}).unwrap().remove(0);
        let c6 = run_arm(lp, &sc, &arm("C6"), |_| {}).unwrap();
        assert_eq!(c6.len(), C6_ITERATIONS);
        let w = Weights::default();
        for t in &c6 {
            let rel = t.relative(&c1.absolute).unwrap();
            let on = t.signals.seconds_on_limits(&INPUT_LIMITS);
            println!(
                "it {:2}: J {:.4} RIAVU {:.3} {:.3} |e| {:.4} {:.4} on limits {:?} s",
                t.iteration,
                t.j(&c1.absolute, &w).unwrap(),
                rel.0[6],
                rel.0[7],
                t.signals.error_norms()[0],
                t.signals.error_norms()[1],
                on
            );
            // issue 13, step 3: every RIAVU <= 1.2, no input on a limit for more than 20 s
            assert!(
                rel.0[6] <= 1.2 && rel.0[7] <= 1.2,
                "iteration {}",
                t.iteration
            );
            assert!(on[0] + on[1] <= 20.0, "iteration {}: {on:?}", t.iteration);
        }
        // issue 13, step 3: J <= 0.30 by iteration 10; J and both errors' 2-norms fall at
        // every iteration
        let js: Vec<f64> = c6.iter().map(|t| t.j(&c1.absolute, &w).unwrap()).collect();
        assert!(js[9] <= 0.30, "J at iteration 10: {}", js[9]);
        assert!(learning::falls_every_iteration(&js), "J: {js:?}");
        let e: Vec<[f64; 2]> = c6.iter().map(|t| t.signals.error_norms()).collect();
        for k in 1..e.len() {
            assert!(e[k][0] < e[k - 1][0], "||e1||: {e:?}");
            assert!(e[k][1] < e[k - 1][1], "||e2||: {e:?}");
        }
        // and each ends below half its first (issue 13, step 4's test, on the nominal plant)
        for i in 0..2 {
            assert!(e[e.len() - 1][i] < 0.5 * e[0][i], "||e{}||: {e:?}", i + 1);
        }
        // the learning works on the errors C1 leaves: the first trial is C1's own
        assert_eq!(c6[0].absolute, c1.absolute);
    });
}

fn c1_trial(lp: &Loop, set: &[(String, String)]) -> TrialResult {
    let sc = standard(lp, set);
    let mut a = learning::reference_arm(1, set);
    a.label = "C1".into();
    run_arm(lp, &sc, &a, |_| {}).unwrap().remove(0)
}

#[test]
fn plant_factors_reach_the_plant_through_the_master_and_one_changes_nothing() {
    with_loop(|lp| {
        let nominal = c1_trial(lp, &[]);
        let one = Perturbation {
            label: "ones".into(),
            factors: robust::FACTORS.iter().map(|n| (*n, 1.0)).collect(),
        };
        assert_eq!(c1_trial(lp, &one.settings()).table, nominal.table);
        let valve = Perturbation {
            label: "valve".into(),
            factors: vec![("factor_valve_cv", 1.2)],
        };
        // a larger valve: less superheat at the same (nominal) inputs
        let (y0, y1) = (
            lp.steady_outputs().unwrap(),
            lp.steady_outputs_for(&valve.settings()).unwrap(),
        );
        assert!(y1.1 < y0.1 - 0.5, "{y0:?} -> {y1:?}");
        assert_ne!(c1_trial(lp, &valve.settings()).absolute, nominal.absolute);
    });
}

#[test]
fn the_studys_nominal_plant_is_the_campaigns_c6() {
    with_loop(|lp| {
        let offsets =
            harness::cosim::scenario::Scenario::read(&pid2018::standard_scenario_path()).unwrap();
        let mut c6 = arm("C6");
        c6.iterations = 3;
        let plants = &robust::perturbations(&[0.8])[..1];
        let study = robust::run(
            lp,
            &offsets,
            plants,
            &c6,
            &Weights::default(),
            false,
            &|_, _| {},
        )
        .unwrap();
        let sc = standard(lp, &[]);
        let c1 = run_arm(lp, &sc, &arm("C1"), |_| {}).unwrap().remove(0);
        let direct = run_arm(lp, &sc, &c6, |_| {}).unwrap();
        let o = &study.outcomes[0];
        assert!(o.failure.is_none());
        for (a, b) in o.iterations.iter().zip(&direct) {
            assert_eq!(a.j, b.j(&c1.absolute, &Weights::default()).unwrap());
            assert_eq!(a.e_norm, b.signals.error_norms());
        }
    });
}

#[test]
fn the_harness_input_limits_are_the_controllers() {
    use fmu_controller::operating_point::{INPUT_MAX, INPUT_MIN};
    for i in 0..2 {
        assert_eq!(INPUT_LIMITS[i], (INPUT_MIN[i], INPUT_MAX[i]));
    }
}

#[test]
fn the_harness_itae_windows_are_the_controllers() {
    assert_eq!(
        harness::pid2018::indices::STANDARD_WINDOWS,
        fmu_controller::ilc::ITAE_WINDOWS
    );
}
