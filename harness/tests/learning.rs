//! Learning arms on the real plant and controller FMUs, over a short scenario (150 s, one small
//! TSH reference step) with gentle PI gains so that every trial completes.

mod common;

use common::{fmus, with_loop};
use harness::cosim::scenario::Scenario;
use harness::pid2018::Loop;
use harness::pid2018::learning::{Arm, run_arm, run_arms};

fn short_scenario(lp: &Loop) -> Scenario {
    let (y1, y2) = lp.steady_outputs().unwrap();
    let text = format!(
        "time,Tc_sec_in,Te_sec_in,Tsec_evap_out_ref,TSH_ref\n0,30,-20,{y1},{y2}\n20,30,-20,{y1},{y2}\n20,30,-20,{y1},{}\n150,30,-20,{y1},{}\n",
        y2 - 0.3,
        y2 - 0.3
    );
    Scenario::parse(&text).unwrap()
}

fn arm(label: &str, lffc: i32) -> Arm {
    Arm {
        label: label.into(),
        controller: 1,
        lffc,
        gamma: 0.1,
        tau: 0.0,
        bsn_m: 9,
        iterations: 3,
        extra: vec![
            ("C1_TSH_Kp".into(), "-3".into()),
            ("C1_Tsec_Kp".into(), "-20".into()),
        ],
        memory: None,
    }
}

#[test]
fn parallel_arms_equal_serial_and_memory_carries_between_trials() {
    with_loop(check_arms);
}

fn check_arms(lp: &Loop) {
    let sc = short_scenario(lp);
    let arms = [arm("LPF", 2), arm("BSN", 1)];
    let quiet = |_: &str, _: usize| {};
    let serial = run_arms(lp, &sc, &arms, false, &quiet).unwrap();
    let parallel = run_arms(lp, &sc, &arms, true, &quiet).unwrap();
    for (s, p) in serial.iter().zip(&parallel) {
        assert_eq!(s.len(), 3);
        for (a, b) in s.iter().zip(p) {
            assert_eq!(a.table, b.table, "iteration {}", a.iteration);
        }
    }
    for trials in &serial {
        let first = &trials[0];
        assert_eq!(first.iteration, 1);
        // nothing learned before the first trial
        assert_eq!(first.ff_norm, [0.0, 0.0]);
        // the second trial starts from the memory the first one wrote
        assert!(trials[1].ff_norm[0] > 0.0, "{:?}", trials[1].ff_norm);
        // trial-to-trial learning lowers the TSH tracking error
        assert!(
            trials[2].absolute.iae[1] < first.absolute.iae[1],
            "IAE2 {} -> {}",
            first.absolute.iae[1],
            trials[2].absolute.iae[1]
        );
    }
    // before anything is learned, a learning arm is its feedback controller
    let mut plain = arm("C1", 0);
    plain.iterations = 1;
    let c1 = run_arm(lp, &sc, &plain, |_| {}).unwrap();
    assert_eq!(c1[0].iteration, 1);
    for name in [
        "plant.TSH",
        "plant.Tsec_evap_out",
        "controller.Av",
        "controller.N",
    ] {
        assert_eq!(
            c1[0].table.column(name),
            serial[0][0].table.column(name),
            "{name}"
        );
    }
    // an arm run again starts from an empty memory of its own
    let again = run_arm(lp, &sc, &arms[0], |_| {}).unwrap();
    assert_eq!(again[2].table, serial[0][2].table);
}

/// `score` reads a run back from its CSV: the indices of the recorded learning trials against
/// the recorded C1 run equal, bit for bit, those the learning loop computed in memory, with the
/// references read from the file or rebuilt from the scenario's offsets and the first outputs.
#[test]
fn scoring_recorded_runs_reproduces_the_learning_loops_indices() {
    with_loop(check_scores);
}

fn check_scores(lp: &Loop) {
    use harness::pid2018::indices::Weights;
    use harness::pid2018::score::{self, Role};
    // the standard scenario: every ITAE window has errors in it
    let offsets = Scenario::read(&harness::pid2018::standard_scenario_path()).unwrap();
    let (y1, y2) = lp.steady_outputs().unwrap();
    let sc = harness::pid2018::absolute_scenario(&offsets, (y1, y2)).unwrap();
    let c1 = run_arm(lp, &sc, &Arm::fixed("C1", 1), |_| {})
        .unwrap()
        .pop()
        .unwrap();
    let mut lpf = Arm::fixed("C4", 1);
    lpf.lffc = 2;
    lpf.gamma = 0.1;
    lpf.iterations = 2;
    let trials = run_arm(lp, &sc, &lpf, |_| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let w = Weights::new([1.0, 2.0, 0.5, 1.0, 1.0, 3.0, 1.0, 0.25]).unwrap();
    let ref_path = dir.path().join("c1.csv");
    c1.table.write_csv(&ref_path).unwrap();
    let reference = score::read_run(&ref_path, 1.0, &[], &offsets).unwrap();
    assert_eq!(reference.columns[4].as_deref(), Some("Tsec_evap_out_ref"));
    for t in &trials {
        let path = dir.path().join(format!("it{}.csv", t.iteration));
        t.table.write_csv(&path).unwrap();
        let run = score::read_run(&path, 1.0, &[], &offsets).unwrap();
        let s = score::score(&run.trial, &reference.trial, &w).unwrap();
        assert_eq!(s.run, t.absolute, "iteration {}", t.iteration);
        assert_eq!(s.reference, c1.absolute);
        assert_eq!(
            s.j,
            t.j(&c1.absolute, &w).unwrap(),
            "iteration {}",
            t.iteration
        );
        // the same file without its reference columns, pointed at the offsets instead
        let text = std::fs::read_to_string(&path).unwrap();
        let without = strip_columns(&text, &["Tsec_evap_out_ref", "TSH_ref"]);
        let bare = score::parse_run("bare.csv", &without, 1.0, &[], &offsets).unwrap();
        assert!(bare.columns[Role::R1 as usize].is_none());
        // r(0) = y(0) of the run here; the learning loop takes the steady-state solve's
        // outputs, which differ from the trial's first outputs by about 3e-13
        for k in 0..2 {
            let d = bare.trial.r[k]
                .iter()
                .zip(&run.trial.r[k])
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                d < 1e-11,
                "iteration {}: r{} differs by {d:e}",
                t.iteration,
                k + 1
            );
        }
        let s2 = score::score(&bare.trial, &reference.trial, &w).unwrap();
        assert!(
            (s2.j - s.j).abs() < 1e-9 * s.j,
            "J {} against {}",
            s2.j,
            s.j
        );
    }
    // the first trial has learned nothing: it is C1, so J = 1 exactly
    let first = score::read_run(&dir.path().join("it1.csv"), 1.0, &[], &offsets).unwrap();
    let s = score::score(&first.trial, &reference.trial, &w).unwrap();
    assert_eq!(s.relative.0, [1.0; 8]);
    assert_eq!(s.j, 1.0);
}

/// The CSV text without the named columns (the harness writes quoted names).
fn strip_columns(text: &str, names: &[&str]) -> String {
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let header = rdr.headers().unwrap().clone();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !names.contains(&&header[i]))
        .collect();
    assert_eq!(keep.len() + names.len(), header.len(), "columns to strip");
    let mut out = csv::Writer::from_writer(Vec::new());
    out.write_record(keep.iter().map(|&i| &header[i])).unwrap();
    for rec in rdr.records() {
        let rec = rec.unwrap();
        out.write_record(keep.iter().map(|&i| &rec[i])).unwrap();
    }
    String::from_utf8(out.into_inner().unwrap()).unwrap()
}

/// `harness learn --out` writes, beside the CSVs and learn.json, the paper's figures of the
/// arm: J by iteration, tracking against the reference controller, feedback and inputs.
#[test]
fn learn_writes_its_figures_with_every_iteration() {
    let dir = tempfile::tempdir().unwrap();
    let offsets = Scenario::read(&harness::pid2018::standard_scenario_path()).unwrap();
    let mut lpf = Arm::fixed("C1 + LPF", 1);
    lpf.lffc = 2;
    lpf.gamma = 0.1;
    lpf.iterations = 3;
    harness::pid2018::commands::run_learn(
        &fmus(),
        &offsets,
        &lpf,
        1,
        Some((dir.path(), &[])),
        harness::pid2018::indices::Weights::default(),
    )
    .unwrap();
    let read = |n: &str| std::fs::read_to_string(dir.path().join(n)).unwrap();
    let summary: serde_json::Value = serde_json::from_str(&read("learn.json")).unwrap();
    assert_eq!(summary["iterations"].as_array().unwrap().len(), 3);
    let j = read("j_iterations.svg");
    assert!(j.contains("J against C1 by iteration: C1 + LPF"), "{j}");
    let tracking = read("tracking.svg");
    // legend entries are text elements of their own
    for label in ["reference", "C1", "C1 + LPF it 3"] {
        assert!(
            tracking.contains(&format!("\n{label}\n</text>")),
            "tracking.svg lacks the series {label}"
        );
    }
    let feedback = read("feedback.svg");
    for label in ["it 1", "it 2", "it 3"] {
        assert!(
            feedback.contains(&format!("\n{label}\n</text>")),
            "feedback.svg lacks {label}"
        );
    }
    assert!(read("inputs.svg").contains("\nC1 + LPF learned part\n</text>"));
}

/// With stdout closed (`harness learn --out DIR | head -0`) the files are all there: the
/// command writes them before it prints.
#[test]
fn learn_writes_every_file_before_printing() {
    use std::process::{Command, Stdio};
    let dir = tempfile::tempdir().unwrap();
    let f = fmus();
    let mut child = Command::new(env!("CARGO_BIN_EXE_harness"))
        .args(["learn", "-n", "2", "--plant"])
        .arg(&f.plant)
        .arg("--controller")
        .arg(&f.controller)
        .arg("--out")
        .arg(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    child.wait().unwrap();
    for name in [
        "iteration_01.csv",
        "iteration_02.csv",
        "learn.json",
        "j_iterations.svg",
        "tracking.svg",
        "feedback.svg",
        "inputs.svg",
    ] {
        assert!(dir.path().join(name).is_file(), "{name} missing");
    }
}

/// `harness learn --set plant.X=..` runs the changed plant on its own references: the scenario's
/// offsets are taken from that plant's steady outputs (as `harness robust` takes them), so the
/// trial starts on its reference, not on the nominal plant's. The same for another nominal
/// input (`Av_nominal`): the plant starts from the steady state there.
#[test]
fn learn_on_a_changed_plant_or_nominal_input_starts_on_its_reference() {
    let offsets = Scenario::read(&harness::pid2018::standard_scenario_path()).unwrap();
    let f = fmus();
    let nominal = Loop::open(&f).unwrap().steady_outputs().unwrap();
    let cases: [(&[(&str, &str)], f64); 2] = [
        (
            &[
                ("plant.factor_valve_cv", "1.2"),
                // a controller setting is not the plant's: left out of the steady outputs
                ("C1_TSH_Kp", "-3"),
            ],
            48.79,
        ),
        (&[("controller.Av_nominal", "55")], 55.0),
    ];
    for (set, av0) in cases {
        let dir = tempfile::tempdir().unwrap();
        let mut c1 = Arm::fixed("C1", 1);
        c1.iterations = 1;
        c1.extra = set
            .iter()
            .map(|(n, v)| (n.to_string(), v.to_string()))
            .collect();
        harness::pid2018::commands::run_learn(
            &f,
            &offsets,
            &c1,
            1,
            Some((dir.path(), &[])),
            harness::pid2018::indices::Weights::default(),
        )
        .unwrap();
        // learn numbers a fixed arm's one trial 1, as the controller counts it
        let csv = Scenario::read(&dir.path().join("iteration_01.csv")).unwrap();
        let at0 = |name: &str| {
            let j = csv.column(name).unwrap_or_else(|| panic!("{name} missing"));
            csv.value(j, 0.0, false, false)
        };
        for (output, reference) in [
            ("plant.TSH", "TSH_ref"),
            ("plant.Tsec_evap_out", "Tsec_evap_out_ref"),
        ] {
            assert!(
                (at0(output) - at0(reference)).abs() < 1e-9,
                "{set:?}: {output} {} against {reference} {}",
                at0(output),
                at0(reference)
            );
        }
        // on its reference, C1 holds the nominal input
        assert!((at0("controller.Av") - av0).abs() < 1e-9, "{set:?}");
        // and that plant or point is not the nominal one: a larger valve or a wider opening
        // leaves less superheat
        assert!(
            at0("plant.TSH") < nominal.1 - 1.0,
            "{set:?}: {} {nominal:?}",
            at0("plant.TSH")
        );
    }
}
