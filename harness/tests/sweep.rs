//! `harness sweep` on the real plant and controller FMUs and the standard scenario (every
//! relative index needs the scenario's full 1200 s): small grids of two iterations.

use std::path::PathBuf;

mod common;

use common::{fmus, with_loop};
use harness::cosim::scenario::Scenario;
use harness::pid2018::indices::Weights;
use harness::pid2018::learning::{Arm, run_arm};
use harness::pid2018::sweep::{self, Grid, Setup, Sweep};
use harness::pid2018::{self, Loop};

fn offsets() -> Scenario {
    Scenario::read(&pid2018::standard_scenario_path()).unwrap()
}

/// Weights that are not all 1, so that a sweep that ignored them would differ.
fn weights() -> Weights {
    Weights::new([1.0, 2.0, 1.0, 1.0, 1.0, 1.0, 0.5, 0.5]).unwrap()
}

/// C1 + LPF, gamma 0.1 and 0.2 at tau 5 s, two iterations.
fn lpf_sweep(lp: &Loop, parallel: bool) -> Sweep {
    let md = lp.controller.model_description();
    let specs = ["gamma=0.1,0.2".to_string(), "tau=5".to_string()];
    let grid = Grid::parse(&specs, md, 2).unwrap();
    let base = sweep::base_arm(1, 2, 2, &[], md, &grid).unwrap();
    let setup = Setup {
        base,
        reference: 1,
        weights: weights(),
    };
    sweep::run(lp, &offsets(), grid, setup, parallel, &|_, _| {}).unwrap()
}

#[test]
fn a_sweeps_j_per_iteration_is_run_arms_bit_for_bit() {
    with_loop(|lp| {
        let s = lpf_sweep(lp, true);
        // the expectation by the learn path: absolute scenario, C1 reference, one arm each
        let sc = pid2018::absolute_scenario(&offsets(), lp.steady_outputs().unwrap()).unwrap();
        let reference = run_arm(lp, &sc, &Arm::fixed("C1", 1), |_| {}).unwrap()[0].absolute;
        assert_eq!(s.reference, reference);
        assert_eq!(s.combinations.len(), 2);
        let mut last = Vec::new();
        for (c, gamma) in s.combinations.iter().zip([0.1, 0.2]) {
            assert_eq!(c.failure, None);
            let arm = Arm {
                label: format!("gamma {gamma}"),
                controller: 1,
                lffc: 2,
                gamma,
                tau: 5.0,
                bsn_m: 9,
                iterations: 2,
                extra: Vec::new(),
                memory: None,
            };
            let trials = run_arm(lp, &sc, &arm, |_| {}).unwrap();
            assert_eq!(c.records.len(), 2);
            for (r, t) in c.records.iter().zip(&trials) {
                let rel = t.relative(&reference).unwrap();
                let j = t.j(&reference, &weights()).unwrap();
                assert_eq!(r.iteration, t.iteration);
                assert_eq!(
                    r.j.to_bits(),
                    j.to_bits(),
                    "gamma {gamma} it {}",
                    r.iteration
                );
                assert_eq!(r.relative.0.map(f64::to_bits), rel.0.map(f64::to_bits));
            }
            last.push(c.records[1].j);
        }
        // the grid's value reached the controller: the two gammas learned differently
        assert_ne!(last[0], last[1]);
        // and the weights were used: J is not the plain mean of the indices
        let r = &s.combinations[0].records[1];
        assert_ne!(r.j, r.relative.0.iter().sum::<f64>() / 8.0);
    });
}

#[test]
fn serial_and_parallel_sweeps_give_identical_records() {
    with_loop(|lp| {
        let serial = lpf_sweep(lp, false);
        let parallel = lpf_sweep(lp, true);
        assert_eq!(serial.reference, parallel.reference);
        assert_eq!(serial.combinations.len(), parallel.combinations.len());
        for (a, b) in serial.combinations.iter().zip(&parallel.combinations) {
            assert_eq!(a.arm.label, b.arm.label);
            assert_eq!(a.failure, b.failure);
            assert_eq!(a.records.len(), 2);
            let bits = |c: &sweep::Combination| -> Vec<(usize, u64, [u64; 8])> {
                c.records
                    .iter()
                    .map(|r| (r.iteration, r.j.to_bits(), r.relative.0.map(f64::to_bits)))
                    .collect()
            };
            assert_eq!(bits(a), bits(b), "{}", a.arm.label);
        }
        assert_eq!(serial.csv().unwrap(), parallel.csv().unwrap());
    });
}

#[test]
fn a_failing_combination_is_reported_and_the_others_are_kept() {
    with_loop(|lp| {
        let md = lp.controller.model_description();
        // BSN with bsn_m 9: a dilation of 5 does not divide 18, the controller refuses it
        let grid = Grid::parse(&["bsn_dilation=2,5".to_string()], md, 1).unwrap();
        let base = sweep::base_arm(1, 1, 2, &[], md, &grid).unwrap();
        let setup = Setup {
            base,
            reference: 1,
            weights: Weights::default(),
        };
        let s = sweep::run(lp, &offsets(), grid, setup, true, &|_, _| {}).unwrap();
        let (good, bad) = (&s.combinations[0], &s.combinations[1]);
        assert_eq!(good.failure, None);
        assert_eq!(good.records.len(), 2);
        assert!(good.records[1].j < good.records[0].j, "BSN learns");
        assert!(bad.records.is_empty());
        let why = bad.failure.as_deref().unwrap();
        assert!(
            why.starts_with("bsn_dilation=5: trial 1:") && why.contains("must divide"),
            "{why}"
        );
        assert_eq!(s.ranked().len(), 1);
        assert!(
            s.table()
                .contains("failed: bsn_dilation=5 after 0 of 2 iterations")
        );
    });
}

/// `harness sweep` on the packaged FMUs with `args`.
fn harness(args: &[&str]) -> (bool, String, String) {
    let f = fmus();
    let mut all: Vec<std::ffi::OsString> = vec!["sweep".into(), "--plant".into()];
    all.push(f.plant.into());
    all.push("--controller".into());
    all.push(f.controller.into());
    all.extend(args.iter().map(Into::into));
    common::harness(&all)
}

#[test]
fn the_cli_refuses_bad_grids_and_keeps_the_combinations_that_run() {
    let dir = tempfile::tempdir().unwrap();
    let out: PathBuf = dir.path().join("sweep");
    let o = out.to_str().unwrap();
    for (args, needle) in [
        (&["--grid", "nope=1,2"][..], "no parameter `nope`"),
        (&["--grid", "gamma="], "--grid gamma: no values"),
        (&["--grid", "tau=0,fast"], "`fast` is not a finite number"),
        (&["--grid", "tau=0", "--grid", "tau=5"], "given twice"),
        (&["--grid", "gamma=0.1", "--lffc", "0"], "only acts with"),
        // every combination failing is an error, and nothing is written
        (
            &["--lffc", "1", "-n", "1", "--grid", "bsn_dilation=5,7"],
            "no combination completed",
        ),
    ] {
        let mut a = args.to_vec();
        a.extend(["--out", o]);
        let (ok, _, err) = harness(&a);
        assert!(!ok, "{args:?} accepted");
        let last = err.trim().lines().last().unwrap_or_default();
        assert!(last.starts_with("error: "), "{err}");
        assert!(last.contains(needle), "`{needle}` not in: {last}");
        assert!(!out.exists(), "{args:?} wrote {o}");
    }
    // an --out that cannot be a directory is refused before anything runs
    let file = dir.path().join("a_file");
    std::fs::write(&file, "x").unwrap();
    let (ok, stdout, err) = harness(&[
        "-n",
        "1",
        "--grid",
        "tau=0,10",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert!(
        !ok && err.contains("is not a folder") && stdout.is_empty(),
        "{err}"
    );
    let (ok, stdout, err) = harness(&[
        "--lffc",
        "1",
        "-n",
        "2",
        "--grid",
        "bsn_dilation=5,2",
        "--out",
        o,
    ]);
    assert!(ok, "{err}");
    assert!(err.contains("1 of 2 combinations failed"), "{err}");
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(lines[2].trim_start().starts_with("2 "), "{stdout}");
    assert!(lines[3].starts_with("failed: bsn_dilation=5"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2, "{csv}");
    assert!(csv.lines().skip(1).all(|l| l.starts_with("2,")), "{csv}");
    assert!(out.join("sweep.json").is_file() && out.join("j_iterations.svg").is_file());
}
