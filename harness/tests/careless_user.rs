//! The command line as a careless user meets it (issue 14): labels that match what ran, output
//! folders written all-or-nothing, resumed learning numbered on, long and early-ended runs.

mod common;

use std::collections::BTreeMap;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::fmus;

/// The harness with `cmd`, the packaged FMUs and `args`.
fn run(cmd: &str, args: &[&str]) -> (bool, String, String) {
    let f = fmus();
    let mut all: Vec<OsString> = vec![cmd.into(), "--plant".into()];
    all.push(f.plant.into());
    all.push("--controller".into());
    all.push(f.controller.into());
    all.extend(args.iter().map(Into::into));
    common::harness(&all)
}

/// The last stderr line: our one-line message (an FMU may log lines before it).
fn last_line(err: &str) -> &str {
    err.trim().lines().last().unwrap_or_default()
}

/// Every file under `dir` with its bytes, by relative path.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut m = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                m.insert(
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    m
}

/// `dir` holds exactly the files of `before`, byte for byte (named, not dumped, when not).
fn assert_unchanged(dir: &Path, before: &BTreeMap<PathBuf, Vec<u8>>) {
    let now = snapshot(dir);
    let keys = |m: &BTreeMap<PathBuf, Vec<u8>>| m.keys().cloned().collect::<Vec<_>>();
    assert_eq!(
        keys(&now),
        keys(before),
        "the previous folder's files changed"
    );
    for (k, v) in before {
        assert!(now[k] == *v, "{} changed", k.display());
    }
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    v.sort();
    v
}

/// A previous result of a command: its marker file and others, as a user's folder would hold.
fn previous_result(parent: &Path, marker: &str) -> PathBuf {
    let out = parent.join("out");
    std::fs::create_dir(&out).unwrap();
    // as the command wrote it: the key or title by which it knows its own folder
    let text = match marker {
        "learn.json" => "{\"steady_outputs\": [0, 0], \"previous\": \"run\"}\n",
        "report.md" => "# PID2018 campaign: a previous run\n",
        "sweep.json" => "{\"combinations\": [], \"previous\": \"run\"}\n",
        "robust.json" => "{\"plants\": [], \"previous\": \"run\"}\n",
        m => panic!("no previous result with marker {m}"),
    };
    std::fs::write(out.join(marker), text).unwrap();
    std::fs::write(out.join("C1.csv"), "time,x\n0,1\n").unwrap();
    std::fs::create_dir(out.join("sub")).unwrap();
    std::fs::write(out.join("sub/kept.txt"), "kept\n").unwrap();
    out
}

#[test]
fn a_set_of_what_the_command_decides_is_refused_naming_the_option_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let cases: &[(&str, &str, &[&str])] = &[
        ("learn", "controller=2", &["`controller`", "--base"]),
        (
            "learn",
            "controller.controller=2",
            &["`controller`", "--base"],
        ),
        ("learn", "lffc=1", &["--lffc"]),
        ("learn", "learn=false", &["--lffc"]),
        ("learn", "memory_file=", &["--memory FILE"]),
        ("learn", "gamma=0.2", &["--gamma"]),
        ("learn", "bsn_m=5", &["--bsn-m"]),
        ("learn", "Ts=2", &["Ts = 1 s"]),
        ("learn", "trial_length=10", &["the scenario"]),
        ("benchmark", "controller=2", &["the campaign"]),
        ("benchmark", "memory_file=x.bin", &["each arm has its own"]),
        ("benchmark", "tau=5", &["harness learn --tau"]),
        ("benchmark", "PIstar_TSH_Kp=-1", &["harness tune"]),
        ("tune", "controller=2", &["tune (it runs C1 and PI*)"]),
        ("tune", "PIstar_TSH_Kp=-1", &["the gains it tunes"]),
        ("bench", "lffc=2", &["bench"]),
        ("bench", "memory_file=x.bin", &["each arm has its own"]),
    ];
    for (cmd, set, needles) in cases {
        let mut args = vec!["--set", set];
        match *cmd {
            "learn" | "benchmark" => args.extend(["--out", o]),
            "tune" => args.extend(["--out", o]),
            _ => {}
        }
        let (ok, stdout, err) = run(cmd, &args);
        assert!(!ok, "{cmd} --set {set} accepted");
        assert_eq!(err.trim().lines().count(), 1, "{cmd} --set {set}: {err}");
        let last = last_line(&err);
        assert!(last.starts_with("error: --set "), "{last}");
        for n in *needles {
            assert!(last.contains(n), "{cmd} --set {set}: `{n}` not in: {last}");
        }
        assert!(stdout.is_empty(), "{stdout}");
        assert!(!out.exists(), "{cmd} --set {set} wrote {o}");
    }
}

#[test]
fn learn_with_zero_iterations_or_memory_without_learning_is_refused() {
    for (args, needle) in [
        (&["-n", "0"][..], "-n 0"),
        (
            &["--lffc", "0", "--memory", "m.bin"],
            "--memory: only an arm that learns",
        ),
    ] {
        let (ok, _, err) = run("learn", args);
        assert!(!ok && last_line(&err).contains(needle), "{args:?}: {err}");
    }
}

/// The iteration column of a recorded CSV, as the controller counted.
fn controller_iterations(csv: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let j = head
        .iter()
        .position(|h| h.trim_matches('"') == "controller.iteration")
        .unwrap_or_else(|| panic!("no controller.iteration in {}", csv.display()));
    lines
        .map(|l| l.split(',').nth(j).unwrap().parse().unwrap())
        .collect()
}

/// The numbers in the first column of the printed table (after its header).
fn printed_iterations(stdout: &str) -> Vec<usize> {
    stdout
        .lines()
        .skip(1)
        .map(|l| l.split_whitespace().next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn resumed_learning_numbers_its_iterations_on_from_the_memory_file() {
    let dir = tempfile::tempdir().unwrap();
    let mem = dir.path().join("memory.bin");
    let m = mem.to_str().unwrap();
    let first = dir.path().join("first");
    let (ok, stdout, err) = run(
        "learn",
        &["-n", "2", "--memory", m, "--out", first.to_str().unwrap()],
    );
    assert!(ok, "{err}");
    assert_eq!(printed_iterations(&stdout), [1, 2], "{stdout}");
    assert!(mem.is_file(), "the learned memory is written back");
    let after_first = std::fs::read(&mem).unwrap();

    let second = dir.path().join("second");
    let (ok, stdout, err) = run(
        "learn",
        &["-n", "2", "--memory", m, "--out", second.to_str().unwrap()],
    );
    assert!(ok, "{err}");
    assert_eq!(printed_iterations(&stdout), [3, 4], "{stdout}");
    let files = names(&second);
    assert!(
        files.contains(&"iteration_03.csv".to_string())
            && files.contains(&"iteration_04.csv".to_string())
            && !files.iter().any(|f| f == "iteration_01.csv"),
        "{files:?}"
    );
    for k in [3usize, 4] {
        let it = controller_iterations(&second.join(format!("iteration_{k:02}.csv")));
        assert!(it.iter().all(|i| *i == k as f64), "iteration {k}: {it:?}");
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(second.join("learn.json")).unwrap()).unwrap();
    let its: Vec<u64> = json["iterations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["iteration"].as_u64().unwrap())
        .collect();
    assert_eq!(its, [3, 4]);
    assert_eq!(json["arm"]["memory"].as_str(), Some(m));
    assert_ne!(
        std::fs::read(&mem).unwrap(),
        after_first,
        "the memory learned on"
    );
}

#[test]
fn a_failing_controller_leaves_the_previous_folder_and_the_memory_file_as_they_were() {
    let dir = tempfile::tempdir().unwrap();
    let out = previous_result(dir.path(), "learn.json");
    let before = snapshot(&out);
    // not a memory the controller wrote: its initialization fails after the reference ran
    let mem = dir.path().join("memory.bin");
    std::fs::write(&mem, b"not a memory").unwrap();
    let (ok, _, err) = run(
        "learn",
        &[
            "-n",
            "2",
            "--memory",
            mem.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(!ok, "a broken memory file was accepted");
    assert!(last_line(&err).starts_with("error: "), "{err}");
    assert_unchanged(&out, &before);
    assert_eq!(names(dir.path()), ["memory.bin", "out"], "stray files");
    assert_eq!(std::fs::read(&mem).unwrap(), b"not a memory");
}

#[test]
fn a_failing_trial_in_the_campaign_leaves_the_previous_report_folder_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let out = previous_result(dir.path(), "report.md");
    let before = snapshot(&out);
    // C3 learns with BSN; a dilation below the support makes its controller fail
    let (ok, _, err) = run(
        "benchmark",
        &[
            "--serial",
            "--set",
            "bsn_dilation=5",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(!ok, "the campaign passed with a failing C3");
    assert!(last_line(&err).contains("C3"), "{err}");
    assert_unchanged(&out, &before);
    assert_eq!(names(dir.path()), ["out"], "stray files");
}

#[test]
fn an_interrupted_campaign_leaves_the_previous_folder_as_it_was_and_no_stray_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = previous_result(dir.path(), "report.md");
    let before = snapshot(&out);
    // the standard scenario stretched tenfold: a campaign that is sure to be running at 1.4 s
    let standard = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/standard.csv");
    let text = std::fs::read_to_string(standard).unwrap();
    let mut lines = text.lines();
    let mut slow = format!("{}\n", lines.next().unwrap());
    for l in lines {
        let (t, rest) = l.split_once(',').unwrap();
        slow += &format!("{},{rest}\n", t.parse::<f64>().unwrap() * 10.0);
    }
    let scenarios = tempfile::tempdir().unwrap();
    let sc = scenarios.path().join("slow.csv");
    std::fs::write(&sc, slow).unwrap();
    let f = fmus();
    let mut child = Command::new(env!("CARGO_BIN_EXE_harness"))
        .arg("benchmark")
        .arg("--scenario")
        .arg(&sc)
        .arg("--plant")
        .arg(&f.plant)
        .arg("--controller")
        .arg(&f.controller)
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // interrupt once the run has begun writing beside the folder, as a user's Ctrl-C would
    let t0 = Instant::now();
    while names(dir.path()).len() < 2 {
        assert!(t0.elapsed() < Duration::from_secs(60), "no staging folder");
        assert!(
            child.try_wait().unwrap().is_none(),
            "ended before the interrupt"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(1400));
    // SAFETY: a signal to our own child.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let status = child.wait_with_output().unwrap();
    assert_eq!(status.status.code(), Some(128 + libc::SIGINT), "{status:?}");
    assert_unchanged(&out, &before);
    assert_eq!(names(dir.path()), ["out"], "stray files");
}

#[test]
fn an_absolute_scenario_where_offsets_are_wanted_is_refused_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let abs = dir.path().join("abs.csv");
    let f = fmus();
    let (ok, _, err) = common::harness(&[
        OsString::from("absolute-scenario"),
        "--plant".into(),
        f.plant.clone().into(),
        "--controller".into(),
        f.controller.clone().into(),
        "-o".into(),
        abs.clone().into(),
    ]);
    assert!(ok, "{err}");
    let out = dir.path().join("out");
    let (ok, stdout, err) = run(
        "learn",
        &[
            "--scenario",
            abs.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(!ok && stdout.is_empty());
    let last = last_line(&err);
    assert!(
        last.contains("looks like an absolute reference") && last.contains("offsets"),
        "{last}"
    );
    assert!(!out.exists());
}

#[test]
fn an_ssp_run_on_offsets_says_the_references_look_like_offsets_and_fails_if_it_ends_early() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = dir.path().join("PID2018.ssp");
    let f = fmus();
    let (ok, _, err) = common::harness(&[
        OsString::from("ssp-pack"),
        "--pid2018".into(),
        "--plant".into(),
        f.plant.clone().into(),
        "--controller".into(),
        f.controller.clone().into(),
        "-o".into(),
        ssp.clone().into(),
    ]);
    assert!(ok, "{err}");
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/standard.csv");
    let csv = dir.path().join("run.csv");
    let (ok, _, err) = common::harness(&[
        OsString::from("simulate"),
        ssp.into(),
        "--input".into(),
        scenario.into(),
        "-o".into(),
        csv.clone().into(),
    ]);
    // Offsets given as absolute references (TSH 0 K, Tsec_evap_out 0 degC): the controller
    // drives the plant to a wide-open valve and its lowest speed. The revision-2 plant runs
    // through that (a flooded evaporator is modelled): the run finishes with a warning; should
    // a plant end it early, the run fails and the error says the same.
    if !ok {
        assert!(last_line(&err).contains("before the stop time"), "{err}");
    }
    let said = err
        .lines()
        .find(|l| l.contains("look like offsets"))
        .unwrap_or_else(|| panic!("no offsets hint: {err}"));
    assert!(said.contains("absolute-scenario"), "{said}");
}

#[test]
fn info_of_an_ssp_says_it_takes_an_fmu() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = dir.path().join("PID2018.ssp");
    std::fs::write(&ssp, "not read").unwrap();
    let (ok, _, err) = common::harness(&[OsString::from("info"), ssp.into()]);
    assert!(!ok);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        last_line(&err).contains("takes an FMU, and this is an SSP"),
        "{err}"
    );
}

#[test]
fn a_scenario_without_a_reference_column_is_named_as_missing_not_unknown() {
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("bogus.csv");
    std::fs::write(&sc, "time,Tc_sec_in,Bogus,TSH_ref\n0,30,1,0\n1200,30,1,0\n").unwrap();
    let (ok, _, err) = run("learn", &["-n", "1", "--scenario", sc.to_str().unwrap()]);
    assert!(!ok);
    let last = last_line(&err);
    assert!(
        last.contains("no column `Tsec_evap_out_ref`") && last.contains("its columns are"),
        "{last}"
    );
    assert!(!last.contains("unknown column"), "{last}");
}

#[test]
fn a_missing_fmu_is_named_once() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nowhere.fmu");
    let m = missing.to_str().unwrap();
    let (ok, _, err) = common::harness(&["learn", "--plant", m]);
    let last = last_line(&err);
    assert!(!ok && last.contains("cannot open"), "{last}");
    assert_eq!(last.matches(m).count(), 1, "{last}");
}

#[test]
fn robust_with_failing_runs_exits_non_zero() {
    // every C6 run refused by the controller: the table is printed, the exit says it failed
    let (ok, out, err) = run(
        "robust",
        &[
            "--serial",
            "-n",
            "2",
            "--levels",
            "0.8",
            "--set",
            "ilc_prox=-1",
        ],
    );
    assert!(!ok, "{out}");
    assert!(
        last_line(&err).contains("the runs failed on 7 of 7 plants"),
        "{err}"
    );
}

#[test]
fn robust_lists_a_plant_without_a_steady_state_and_keeps_the_others() {
    // at 0.2 the weaker evaporator has no steady state at the nominal inputs: that plant is a
    // failed row, the others run, the files are written and the exit is 0 (not every plant
    // failed)
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r02");
    let (ok, stdout, err) = run(
        "robust",
        &["-n", "2", "--levels", "0.2", "--out", out.to_str().unwrap()],
    );
    assert!(ok, "{err}");
    let row = stdout
        .lines()
        .find(|l| l.starts_with("| factor_evap_heat_transfer=0.2 |"))
        .unwrap_or_else(|| panic!("no row: {stdout}"));
    assert!(
        row.contains("| - | - |") && row.contains("no: ") && row.contains("Newton"),
        "{row}"
    );
    assert!(stdout.contains("| nominal | -22."), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("robust.json")).unwrap()).unwrap();
    let plants = json["plants"].as_array().unwrap();
    assert_eq!(plants.len(), 7);
    let plant = |label: &str| plants.iter().find(|p| p["plant"] == label).unwrap();
    let failed = plant("factor_evap_heat_transfer=0.2");
    assert!(
        failed["failure"].as_str().unwrap().contains("Newton"),
        "{failed}"
    );
    assert!(failed["iterations"].as_array().unwrap().is_empty());
    let nominal = plant("nominal");
    assert!(nominal["failure"].is_null(), "{nominal}");
    assert_eq!(nominal["iterations"].as_array().unwrap().len(), 2);
    assert!(out.join("robust.md").exists() && out.join("robust/nominal.svg").exists());
}

#[test]
fn a_scenario_column_the_loop_does_not_take_is_refused_by_absolute_scenario_as_by_learn() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("abs.csv");
    for extra in ["mc_sec", "foo"] {
        let sc = dir.path().join(format!("{extra}.csv"));
        std::fs::write(
            &sc,
            format!(
                "time,Tc_sec_in,Te_sec_in,Tsec_evap_out_ref,TSH_ref,{extra}\n0,30,-20,0,0,120\n\
                 1200,30,-20,0,0,120\n"
            ),
        )
        .unwrap();
        let (ok, _, err) = run(
            "absolute-scenario",
            &[sc.to_str().unwrap(), "-o", out.to_str().unwrap()],
        );
        assert!(!ok);
        let needle = format!("unknown column(s) `{extra}`");
        assert!(last_line(&err).contains(&needle), "{err}");
        assert!(!out.exists());
        let (ok, _, err) = run("learn", &["-n", "1", "--scenario", sc.to_str().unwrap()]);
        assert!(!ok && last_line(&err).contains(&needle), "{err}");
        // refused before the warning that its constant references miss the ITAE windows
        assert!(!err.contains("warning:"), "{err}");
    }
}

#[test]
fn a_bad_or_foreign_memory_file_is_named_as_the_user_gave_it() {
    let dir = tempfile::tempdir().unwrap();
    let garbage = dir.path().join("garbage.bin");
    std::fs::write(&garbage, b"not a memory at all").unwrap();
    let g = garbage.to_str().unwrap();
    let (ok, _, err) = run("learn", &["-n", "1", "--memory", g]);
    assert!(!ok);
    let last = last_line(&err);
    assert!(
        last.contains(&format!("memory file {g}: not a learning memory file")),
        "{last}"
    );
    assert!(!last.contains("harness-arm-"), "{last}");
    assert_eq!(std::fs::read(&garbage).unwrap(), b"not a memory at all");
    // learned under LPF, resumed under BSN: the setup mismatch names the user's file
    let mem = dir.path().join("mem.bin");
    let m = mem.to_str().unwrap();
    let (ok, _, err) = run("learn", &["-n", "1", "--memory", m]);
    assert!(ok, "{err}");
    let (ok, _, err) = run("learn", &["-n", "1", "--lffc", "1", "--memory", m]);
    assert!(!ok);
    let last = last_line(&err);
    assert!(
        last.contains(&format!("memory file {m} was learned under another setup")),
        "{last}"
    );
    assert!(!last.contains("harness-arm-"), "{last}");
}

#[test]
fn learning_options_out_of_range_or_ignored_by_the_lffc_and_plant_with_system_are_refused() {
    for (cmd, args, needle) in [
        (
            "learn",
            &["--gamma", "0"][..],
            "--gamma 0: the learning gain must lie in 0 < gamma <= 1",
        ),
        ("learn", &["--gamma", "2"], "must lie in 0 < gamma <= 1"),
        ("learn", &["--gamma", "nan"], "must lie in 0 < gamma <= 1"),
        (
            "learn",
            &["--tau=-1"],
            "--tau -1: the low-pass time constant must be",
        ),
        (
            "learn",
            &["--lffc", "1", "--tau", "5"],
            "--tau: `tau` only acts with --lffc 2",
        ),
        (
            "learn",
            &["--lffc", "2", "--bsn-m", "5"],
            "--bsn-m: `bsn_m` only acts with --lffc 1",
        ),
        (
            "learn",
            &["--lffc", "0", "--gamma", "0.2"],
            "--gamma: `gamma` only acts with --lffc 1 or 2",
        ),
        (
            "learn",
            &["--lffc", "4", "--gamma", "0.2"],
            "only acts with --lffc 1 or 2",
        ),
        (
            "sweep",
            &[
                "--lffc",
                "1",
                "--grid",
                "gamma=0.1,0.2",
                "--set",
                "tau=5",
                "--dry-run",
            ],
            "--set tau: `tau` only acts with --lffc 2",
        ),
        (
            "tune",
            &["--set", "gamma=0.2"],
            "--set gamma: `gamma` only acts with",
        ),
    ] {
        let (ok, out, err) = run(cmd, args);
        assert!(!ok, "{cmd} {args:?}: {out}");
        assert!(last_line(&err).contains(needle), "{cmd} {args:?}: {err}");
    }
    // --system replaces both FMUs: one given beside it is refused, not dropped
    let (ok, _, err) = run("learn", &["--system", "x.ssp"]);
    assert!(!ok);
    assert!(err.contains("cannot be used with"), "{err}");
}

/// Each command refuses its case, with `needle` in the message, and runs and writes nothing.
fn refused_before_anything_runs(cases: &[(&str, &[&str], &str)]) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    for (cmd, args, needle) in cases {
        let mut a = args.to_vec();
        if matches!(*cmd, "learn" | "tune" | "benchmark") {
            a.extend(["--out", o]);
        }
        let (ok, stdout, err) = run(cmd, &a);
        assert!(!ok, "{cmd} {args:?} accepted: {stdout}");
        assert!(last_line(&err).contains(needle), "{cmd} {args:?}: {err}");
        assert!(stdout.is_empty(), "{cmd} {args:?} ran: {stdout}");
        assert!(!out.exists(), "{cmd} {args:?} wrote {o}");
    }
}

#[test]
fn a_setting_that_no_run_of_the_command_uses_is_refused_naming_what_it_acts_with() {
    refused_before_anything_runs(&[
        (
            "learn",
            &["--lffc", "2", "--set", "ilc_prox=1e-3"],
            "--set ilc_prox: `ilc_prox` only acts with --lffc 4 (index-optimal ILC); with \
             --base 1, --lffc 2 and --reference 1 it would change nothing",
        ),
        (
            "learn",
            &["--lffc", "0", "--set", "q_tau=5"],
            "--set q_tau: `q_tau` only acts with --lffc 1 or 2",
        ),
        (
            "learn",
            &["--lffc", "0", "--set", "gamma_Av_factor=3"],
            "`gamma_Av_factor` only acts with --lffc 1 or 2",
        ),
        (
            "learn",
            &["--base", "1", "--set", "C2_TSH_Kp=5"],
            "--set C2_TSH_Kp: `C2_TSH_Kp` only acts with C2 (controller = 2)",
        ),
        (
            "sweep",
            &["-n", "2", "--grid", "ilc_prox=1e-6,1e-3", "--dry-run"],
            "--grid ilc_prox: `ilc_prox` only acts with --lffc 4",
        ),
        (
            "sweep",
            &[
                "--grid",
                "tau=0,5",
                "--set",
                "PIstar_TSH_Kp=-1",
                "--dry-run",
            ],
            "--set PIstar_TSH_Kp: `PIstar_TSH_Kp` only acts with PI* (controller = 3)",
        ),
        (
            "tune",
            &["--set", "C2_TSH_Kp=5"],
            "only acts with C2 (controller = 2); in `harness tune`",
        ),
        (
            "robust",
            &["--set", "ilc_q_TSH=1"],
            "--set ilc_q_TSH: `ilc_q_TSH` only acts with --lffc 3 (norm-optimal ILC); in \
             `harness robust`",
        ),
    ]);
}

#[test]
fn grid_and_set_values_outside_learns_ranges_are_refused() {
    refused_before_anything_runs(&[
        (
            "sweep",
            &["--grid", "gamma=0.1,2", "--dry-run"],
            "--grid gamma: `2`: the learning gain must lie in 0 < gamma <= 1",
        ),
        (
            "sweep",
            &["--grid", "gamma=0,0.1", "--dry-run"],
            "--grid gamma: `0`: the learning gain must lie in",
        ),
        (
            "sweep",
            &["--grid", "tau=0,5", "--set", "gamma=1.5", "--dry-run"],
            "--set gamma: `1.5`: the learning gain must lie in",
        ),
    ]);
}

#[test]
fn a_parameter_given_twice_is_refused_naming_it() {
    refused_before_anything_runs(&[
        (
            "learn",
            &["--set", "C1_TSH_Kp=-1", "--set", "C1_TSH_Kp=-2"],
            "--set C1_TSH_Kp: the parameter is given twice",
        ),
        (
            "learn",
            &["--set", "C1_TSH_Ti=9", "--set", "controller.C1_TSH_Ti=9"],
            "--set C1_TSH_Ti: the parameter is given twice",
        ),
        (
            "sweep",
            &[
                "--grid",
                "tau=0,5",
                "--set",
                "q_tau=1",
                "--set",
                "q_tau=2",
                "--dry-run",
            ],
            "--set q_tau: the parameter is given twice",
        ),
        (
            "benchmark",
            &["--quick", "--set", "C1_TSH_Kp=-1", "--set", "C1_TSH_Kp=-2"],
            "--set C1_TSH_Kp: the parameter is given twice",
        ),
    ]);
    // simulate and ssp-pack take no --plant/--controller options
    let dir = tempfile::tempdir().unwrap();
    let f = fmus();
    let (plant, controller) = (f.plant.to_str().unwrap(), f.controller.to_str().unwrap());
    let lag = f.plant.with_file_name("FirstOrderLag.fmu");
    let lag = lag.to_str().unwrap();
    let csv = dir.path().join("o.csv");
    let ssp = dir.path().join("o.ssp");
    for (args, target, needle) in [
        (
            vec!["simulate", plant, "--set", "Av=55", "--set", "Av=60", "-o"],
            &csv,
            "--set Av: the parameter is given twice",
        ),
        // one FMU's `var` and `Model.var` are one parameter
        (
            vec![
                "simulate",
                lag,
                "--set",
                "k=1",
                "--set",
                "FirstOrderLag.k=2",
                "-o",
            ],
            &csv,
            "--set k: the parameter is given twice, as `k` and `FirstOrderLag.k`, which set one \
             variable; give each parameter once",
        ),
        (
            vec![
                "simulate",
                lag,
                "--set",
                "FirstOrderLag.T=1",
                "--set",
                "T=2",
                "-o",
            ],
            &csv,
            "--set FirstOrderLag.T: the parameter is given twice, as `FirstOrderLag.T` and `T`",
        ),
        (
            vec![
                "ssp-pack",
                "--pid2018",
                "--plant",
                plant,
                "--controller",
                controller,
                "--param",
                "controller.gamma=0.2",
                "--param",
                "controller.gamma=0.3",
                "-o",
            ],
            &ssp,
            "--param controller.gamma: the parameter is given twice",
        ),
    ] {
        let mut all = args.clone();
        all.push(target.to_str().unwrap());
        let (ok, _, err) = common::harness(&all);
        assert!(!ok, "{args:?} accepted");
        assert!(last_line(&err).contains(needle), "{args:?}: {err}");
        assert!(!target.exists(), "{args:?} wrote {}", target.display());
    }
}

#[test]
fn learn_without_learning_numbers_its_one_trial_1() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let (ok, stdout, err) = run(
        "learn",
        &["--lffc", "0", "-n", "1", "--out", out.to_str().unwrap()],
    );
    assert!(ok, "{err}");
    assert_eq!(printed_iterations(&stdout), [1], "{stdout}");
    let files = names(&out);
    assert!(
        files.contains(&"iteration_01.csv".to_string())
            && !files.contains(&"iteration_00.csv".to_string()),
        "{files:?}"
    );
    // as the controller counts its trial
    let it = controller_iterations(&out.join("iteration_01.csv"));
    assert!(it.iter().all(|i| *i == 1.0), "{it:?}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("learn.json")).unwrap()).unwrap();
    assert_eq!(json["iterations"][0]["iteration"], 1);
}

#[test]
fn the_campaign_numbers_its_reference_controllers_0_and_its_learners_from_1() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let (ok, _, err) = run("benchmark", &["--quick", "--out", out.to_str().unwrap()]);
    assert!(ok, "{err}");
    let files = names(&out);
    for f in ["C1.csv", "C2.csv", "C3_iter01.csv", "C6_iter20.csv"] {
        assert!(files.contains(&f.to_string()), "{f} not in {files:?}");
    }
    assert!(!files.iter().any(|f| f.starts_with("C1_iter")), "{files:?}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for r in json["runs"].as_array().unwrap() {
        let (ctl, it) = (
            r["controller"].as_str().unwrap(),
            r["iteration"].as_u64().unwrap(),
        );
        assert_eq!(it == 0, ctl == "C1" || ctl == "C2", "{ctl} iteration {it}");
    }
}

#[test]
fn a_scenario_shorter_than_the_index_windows_is_refused_before_any_trial() {
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("sc50.csv");
    std::fs::write(
        &sc,
        "time,Tc_sec_in,Te_sec_in,Tsec_evap_out_ref,TSH_ref\n0,30,-20,0,0\n50,30,-20,0,0\n",
    )
    .unwrap();
    let s = sc.to_str().unwrap();
    let needle = "the scenario ends at 50 s, and the indices need it to run to 1200 s";
    for (cmd, args) in [
        ("learn", &["-n", "1"][..]),
        ("sweep", &["--grid", "gamma=0.1,0.2", "--dry-run"]),
        ("tune", &["--max-iters", "1"]),
        ("robust", &["-n", "2"]),
        (
            "benchmark",
            &["--quick", "--out", dir.path().join("b").to_str().unwrap()],
        ),
    ] {
        let mut a = args.to_vec();
        a.extend(["--scenario", s]);
        let (ok, out, err) = run(cmd, &a);
        assert!(!ok, "{cmd}: {out}");
        assert!(last_line(&err).contains(needle), "{cmd}: {err}");
        assert!(out.is_empty(), "{cmd} ran: {out}");
    }
    // absolute-scenario makes the scenario of scored trials: refused alike, nothing written
    let abs = dir.path().join("abs.csv");
    let (ok, _, err) = run("absolute-scenario", &[s, "-o", abs.to_str().unwrap()]);
    assert!(!ok && last_line(&err).contains(needle), "{err}");
    assert!(!abs.exists());
}

#[test]
fn soak_refuses_bad_numbers_and_says_when_its_checks_did_not_run() {
    for (args, needle) in [
        (
            &["--length=-5"][..],
            "--length -5: the trial length must be",
        ),
        (
            &["--length", "nan"],
            "--length NaN: the trial length must be",
        ),
        (
            &["--max-rss-growth-mb", "nan"],
            "--max-rss-growth-mb NaN: the limit",
        ),
        (
            &["--max-rss-growth-mb=-1"],
            "--max-rss-growth-mb -1: the limit",
        ),
        (&["--trials", "0"], "--trials 0"),
    ] {
        let (ok, _, err) = run("soak", args);
        assert!(!ok && last_line(&err).contains(needle), "{args:?}: {err}");
    }
    let (ok, _, err) = run("soak", &["--trials", "3", "--length", "30"]);
    assert!(ok, "{err}");
    assert!(
        err.contains("no check ran") && err.contains("--trials 3"),
        "{err}"
    );
}

#[test]
fn bench_takes_a_plant_setting_times_the_scenario_given_and_refuses_no_runs() {
    let (ok, _, err) = run("bench", &["--repeat", "0"]);
    assert!(!ok && last_line(&err).contains("--repeat 0"), "{err}");
    let (ok, out, err) = run(
        "bench",
        &["--repeat", "1", "--set", "plant.factor_eta_v=1.1"],
    );
    assert!(ok, "{err}");
    assert!(out.contains("1200 steps of h = 1 s to 1200 s"), "{out}");
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("sc50.csv");
    std::fs::write(
        &sc,
        "time,Tc_sec_in,Te_sec_in,Tsec_evap_out_ref,TSH_ref\n0,30,-20,0,0\n50,30,-20,0,0\n",
    )
    .unwrap();
    let (ok, out, err) = run(
        "bench",
        &["--repeat", "1", "--scenario", sc.to_str().unwrap()],
    );
    assert!(ok, "{err}");
    assert!(out.contains("50 steps of h = 1 s to 50 s"), "{out}");
}

#[test]
fn an_out_folder_whose_marker_is_not_the_commands_own_is_refused_and_kept() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("learn.json"), "{}").unwrap();
    std::fs::write(out.join("precious.txt"), "mine\n").unwrap();
    let before = snapshot(&out);
    let (ok, stdout, err) = run("learn", &["-n", "1", "--out", out.to_str().unwrap()]);
    assert!(!ok && stdout.is_empty(), "{stdout}");
    assert!(
        last_line(&err).contains("holds other files (no learn.json of a previous run)"),
        "{err}"
    );
    assert_unchanged(&out, &before);
    // a real previous result is replaced
    let real = dir.path().join("real");
    for _ in 0..2 {
        let (ok, _, err) = run("learn", &["-n", "1", "--out", real.to_str().unwrap()]);
        assert!(ok, "{err}");
    }
}

#[test]
fn an_output_file_that_is_an_input_is_refused_before_the_work() {
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("sc.csv");
    let standard = std::fs::read(harness::pid2018::standard_scenario_path()).unwrap();
    std::fs::write(&sc, &standard).unwrap();
    let s = sc.to_str().unwrap();
    for (cmd, args) in [
        ("tune", vec!["--scenario", s, "--out", s]),
        ("absolute-scenario", vec![s, "-o", s]),
    ] {
        let (ok, out, err) = if cmd == "tune" {
            run(cmd, &args)
        } else {
            let mut a = vec![cmd];
            a.extend(args);
            common::harness(&a)
        };
        assert!(!ok, "{cmd}: {out}");
        assert!(last_line(&err).contains("is the input"), "{cmd}: {err}");
        assert_eq!(
            std::fs::read(&sc).unwrap(),
            standard,
            "{cmd} destroyed its input"
        );
    }
    // the SSP of --system (its FMUs are unpacked elsewhere, the file itself is the input) and
    // a shard's part file over the scenario
    let ssp = dir.path().join("sys.ssp");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    std::fs::copy(root.join("target/fmu/PID2018.ssp"), &ssp).unwrap();
    let ssp_bytes = std::fs::read(&ssp).unwrap();
    let p = ssp.to_str().unwrap();
    for args in [
        vec!["tune", "--system", p, "--max-iters", "1", "--out", p],
        vec!["score", s, "--system", p, "--json", p],
    ] {
        let (ok, out, err) = common::harness(&args);
        assert!(!ok, "{args:?}: {out}");
        assert!(last_line(&err).contains("is the input"), "{args:?}: {err}");
    }
    assert_eq!(std::fs::read(&ssp).unwrap(), ssp_bytes);
    let shard = [
        "--lffc",
        "2",
        "-n",
        "1",
        "--grid",
        "gamma=0.1,0.2",
        "--scenario",
        s,
        "--shard",
        "0/2",
        "--out",
        s,
    ];
    let (ok, out, err) = run("sweep", &shard);
    assert!(!ok, "{out}");
    assert!(last_line(&err).contains("is the input"), "{err}");
    assert_eq!(std::fs::read(&sc).unwrap(), standard);
}

#[test]
fn an_out_folder_holding_one_of_the_commands_inputs_is_refused_and_kept() {
    // Replacing the folder would delete the input: a memory learned over many trials, the
    // user's scenario, an FMU.
    let dir = tempfile::tempdir().unwrap();
    let standard = std::fs::read(harness::pid2018::standard_scenario_path()).unwrap();
    for (cmd, marker, given) in [
        ("learn", "learn.json", "--memory"),
        ("learn", "learn.json", "--scenario"),
        ("robust", "robust.json", "--scenario"),
        ("sweep", "sweep.json", "--scenario"),
        ("benchmark", "report.md", "--scenario"),
    ] {
        let parent = dir.path().join(format!("{cmd}{given}"));
        std::fs::create_dir(&parent).unwrap();
        let out = previous_result(&parent, marker);
        let input = out.join("mine.bin");
        std::fs::write(&input, &standard).unwrap();
        let before = snapshot(&out);
        // through `..`: the paths are compared resolved
        let shown = out.join("..").join("out");
        let mut args = vec!["-n", "2", "--out", shown.to_str().unwrap()];
        let lffc = ["--lffc", "2"];
        match given {
            "--memory" => args.extend(lffc.iter().chain(&["--memory", input.to_str().unwrap()])),
            _ => args.extend(["--scenario", input.to_str().unwrap()]),
        }
        if cmd == "benchmark" {
            args.retain(|a| *a != "-n" && *a != "2");
            args.push("--quick");
        }
        if cmd == "sweep" {
            args.extend(["--grid", "gamma=0.1,0.2"]);
        }
        let (ok, stdout, err) = run(cmd, &args);
        assert!(!ok, "{cmd} {given}: {stdout}");
        assert!(
            last_line(&err).contains(&format!("holds {given} "))
                && last_line(&err).contains("replacing the folder would delete"),
            "{cmd} {given}: {err}"
        );
        assert_unchanged(&out, &before);
    }
    // a memory outside the folder is fine, one inside a new folder is not (the run writes it)
    let fresh = dir.path().join("fresh");
    let memory = fresh.join("m.bin");
    let (ok, _, err) = run(
        "learn",
        &[
            "-n",
            "1",
            "--lffc",
            "2",
            "--memory",
            memory.to_str().unwrap(),
            "--out",
            fresh.to_str().unwrap(),
        ],
    );
    assert!(!ok && last_line(&err).contains("holds --memory"), "{err}");
}

#[test]
fn an_ssp_binding_the_scoring_commands_would_not_apply_is_refused_and_a_driven_input_is_not_bound()
{
    let dir = tempfile::tempdir().unwrap();
    let f = fmus();
    let pack = |name: &str, param: &str| {
        let ssp = dir.path().join(name);
        let (ok, _, err) = common::pack_pid2018(&ssp, &[param]);
        (ssp, ok, err)
    };
    // a perturbed plant packed into the SSP: learn took only its FMUs and ran the nominal plant
    let (ssp, ok, err) = pack("cv.ssp", "plant.factor_valve_cv=1.2");
    assert!(ok, "{err}");
    let s = ssp.to_str().unwrap();
    for args in [
        &["learn", "--system", s, "-n", "2"][..],
        &["benchmark", "--system", s, "--quick"],
        &["robust", "--system", s, "-n", "2"],
    ] {
        let cmd = args[0];
        let (ok, out, err) = common::harness(args);
        assert!(!ok, "{cmd}: {out}");
        assert!(
            last_line(&err).contains("binds plant.factor_valve_cv = 1.2")
                && last_line(&err).contains("--set plant.factor_valve_cv=1.2"),
            "{cmd}: {err}"
        );
    }
    // the defaults alone pass
    let (ssp, ok, err) = pack("c1.ssp", "controller.controller=1");
    assert!(ok, "{err}");
    let (ok, _, err) = common::harness(&["learn", "--system", ssp.to_str().unwrap(), "-n", "1"]);
    assert!(ok, "{err}");
    // other wiring, or a third component: learn ran the standard loop without a word
    let lag = f.plant.with_file_name("FirstOrderLag.fmu");
    let (p, c, l) = (
        format!("plant={}", f.plant.display()),
        format!("controller={}", f.controller.display()),
        format!("sensor={}", lag.display()),
    );
    let loop_links = [
        "Tsec_evap_out_ref=controller.Tsec_evap_out_ref",
        "TSH_ref=controller.TSH_ref",
        "plant.Tsec_evap_out=controller.Tsec_evap_out",
    ];
    // the condenser's and the evaporator's inlet temperatures swapped (both in degC)
    let swapped = [
        "Tc_sec_in=plant.Te_sec_in",
        "Te_sec_in=plant.Tc_sec_in",
        "controller.Av=plant.Av",
        "controller.N=plant.N",
        "plant.TSH=controller.TSH",
    ];
    let sensed = [
        "Tc_sec_in=plant.Tc_sec_in",
        "Te_sec_in=plant.Te_sec_in",
        "controller.Av=plant.Av",
        "controller.N=plant.N",
        "plant.TSH=sensor.u",
        "sensor.y=controller.TSH",
    ];
    // the valve opening (%) into the compressor speed (Hz) is not even written: simulate would
    // refuse units of different dimensions
    let mut args = vec!["ssp-pack".to_string(), "-o".into()];
    args.push(dir.path().join("crossed.ssp").display().to_string());
    for f in [&p, &c] {
        args.extend(["--fmu".to_string(), f.clone()]);
    }
    for link in ["controller.Av=plant.N", "controller.N=plant.Av"] {
        args.extend(["--connect".to_string(), link.to_string()]);
    }
    let (ok, _, err) = common::harness(&args);
    assert!(
        !ok && last_line(&err).contains(
            "connection controller.Av -> plant.N: `controller.Av` is in `%` and `plant.N` in `Hz`"
        ),
        "{err}"
    );
    assert!(!dir.path().join("crossed.ssp").exists());
    for (name, fmus, links, why) in [
        (
            "swapped.ssp",
            vec![&p, &c],
            &swapped[..],
            "connects Tc_sec_in -> plant.Te_sec_in",
        ),
        (
            "sensed.ssp",
            vec![&p, &c, &l],
            &sensed[..],
            "components are [controller, plant, sensor]",
        ),
    ] {
        let ssp = dir.path().join(name);
        let mut args = vec![
            "ssp-pack".to_string(),
            "-o".into(),
            ssp.display().to_string(),
        ];
        for f in fmus {
            args.extend(["--fmu".to_string(), f.clone()]);
        }
        for link in loop_links.iter().chain(links) {
            args.extend(["--connect".to_string(), link.to_string()]);
        }
        let (ok, _, err) = common::harness(&args);
        assert!(ok, "{name}: {err}");
        let (ok, _, err) =
            common::harness(&["learn", "--system", ssp.to_str().unwrap(), "-n", "1"]);
        assert!(!ok && last_line(&err).contains(why), "{name}: {err}");
    }
    // inputs a connection drives: a binding would only set a start value
    for (param, by) in [
        ("plant.Av=50", "driven by controller.Av"),
        ("plant.Tc_sec_in=30", "driven by the system input Tc_sec_in"),
    ] {
        let (ssp, ok, err) = pack("driven.ssp", param);
        assert!(!ok && last_line(&err).contains(by), "{param}: {err}");
        assert!(!ssp.exists());
    }
}

#[test]
fn a_sweep_dry_run_refuses_what_the_run_would_and_makes_no_folder() {
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("sc.csv");
    std::fs::write(
        &sc,
        std::fs::read(harness::pid2018::standard_scenario_path()).unwrap(),
    )
    .unwrap();
    let s = sc.to_str().unwrap();
    let grid = ["-n", "2", "--grid", "gamma=0.05,0.1", "--dry-run"];
    for (more, why) in [
        (vec!["--shard", "0/2"], "give --out FILE for the part file"),
        (
            vec!["--shard", "0/2", "--scenario", s, "--out", s],
            "is the input",
        ),
    ] {
        let mut args = grid.to_vec();
        args.extend(more);
        let (ok, out, err) = run("sweep", &args);
        assert!(
            !ok && last_line(&err).contains(why),
            "{args:?}: {out} {err}"
        );
    }
    // a folder the run would make is not made by the dry run
    let part = dir.path().join("new/sub/p.json");
    let folder = dir.path().join("new2/sub");
    for more in [
        vec!["--shard", "0/2", "--out", part.to_str().unwrap()],
        vec!["--out", folder.to_str().unwrap()],
    ] {
        let mut args = grid.to_vec();
        args.extend(more);
        let (ok, _, err) = run("sweep", &args);
        assert!(ok, "{args:?}: {err}");
    }
    assert!(!dir.path().join("new").exists() && !dir.path().join("new2").exists());
}

/// `ssp` with its entry `name` replaced by `edit` of it.
fn rewrite_entry(ssp: &Path, name: &str, edit: impl Fn(&str) -> String) {
    use std::io::{Read, Write};
    let mut src = zip::ZipArchive::new(std::fs::File::open(ssp).unwrap()).unwrap();
    let mut entries = Vec::new();
    for i in 0..src.len() {
        let mut f = src.by_index(i).unwrap();
        let n = f.name().unwrap().to_string();
        let mut b = Vec::new();
        f.read_to_end(&mut b).unwrap();
        if n == name {
            b = edit(&String::from_utf8(b).unwrap()).into_bytes();
        }
        entries.push((n, b));
    }
    drop(src);
    let mut z = zip::ZipWriter::new(std::fs::File::create(ssp).unwrap());
    for (n, b) in entries {
        z.start_file(n, zip::write::SimpleFileOptions::default())
            .unwrap();
        z.write_all(&b).unwrap();
    }
    z.finish().unwrap();
}

/// The PID2018 commands compare an SSP's bindings with `ssp-pack --pid2018`'s defaults in the
/// variables' units, as `simulate` would apply them: Ts = 1000 ms and trial_length = 20 min
/// are the defaults 1 s and 1200 s; 2000 ms is not, and a length for a time is no time.
#[test]
fn the_scoring_commands_compare_an_ssps_bindings_in_the_variables_units() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = dir.path().join("units.ssp");
    let pack = || {
        let (ok, _, err) = common::pack_pid2018(&ssp, &[]);
        assert!(ok, "{err}");
    };
    let with_units = |ts: &str, ts_unit: &str| {
        pack();
        rewrite_entry(&ssp, "resources/PID2018.ssv", |ssv| {
            let edited = ssv
                .replace(
                    "xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\"",
                    "xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\" \
                     xmlns:ssc=\"http://ssp-standard.org/SSP1/SystemStructureCommon\"",
                )
                .replace(
                    "<ssv:Real value=\"1.0\"/>",
                    &format!("<ssv:Real value=\"{ts}\" unit=\"{ts_unit}\"/>"),
                )
                .replace(
                    "<ssv:Real value=\"1200.0\"/>",
                    "<ssv:Real value=\"20\" unit=\"min\"/>",
                )
                .replace(
                    "</ssv:Parameters>",
                    "</ssv:Parameters><ssv:Units>\
                     <ssc:Unit name=\"ms\"><ssc:BaseUnit s=\"1\" factor=\"0.001\"/></ssc:Unit>\
                     <ssc:Unit name=\"min\"><ssc:BaseUnit s=\"1\" factor=\"60\"/></ssc:Unit>\
                     <ssc:Unit name=\"mm\"><ssc:BaseUnit m=\"1\" factor=\"0.001\"/></ssc:Unit>\
                     </ssv:Units>",
                );
            assert_eq!(edited.matches(" unit=").count(), 2, "{edited}");
            edited
        });
    };
    let s = ssp.to_str().unwrap();
    // the defaults, in other units
    with_units("1000", "ms");
    let (ok, _, err) = common::harness(&["learn", "--system", s, "-n", "1"]);
    assert!(ok, "{err}");
    // another sampling time: refused with its value in the variable's unit
    with_units("2000", "ms");
    let (ok, _, err) = common::harness(&["learn", "--system", s, "-n", "1"]);
    assert!(!ok);
    let last = last_line(&err);
    for n in [
        "binds controller.Ts = 2 (given as 2000 ms in resources/PID2018.ssv)",
        "--set controller.Ts=2",
    ] {
        assert!(last.contains(n), "`{n}` not in: {err}");
    }
    // a length for a time
    with_units("1000", "mm");
    let (ok, _, err) = common::harness(&["learn", "--system", s, "-n", "1"]);
    assert!(!ok);
    let last = last_line(&err);
    for n in [
        "units.ssp",
        "parameter `controller.Ts` = 1000 mm in resources/PID2018.ssv",
        "`mm` (m) and the variable's unit `s` (s) are of different dimensions",
    ] {
        assert!(last.contains(n), "`{n}` not in: {err}");
    }
}

/// The PID2018 commands run the loop with the SSP's FMUs and their values as they are: an SSP
/// whose connector units convert a connection (the system input TSH_ref in mK for the
/// controller's TSH_ref in K: 0.001 v) is refused, where `simulate` would convert; a connector
/// in its variable's own unit converts nothing and passes.
#[test]
fn the_scoring_commands_refuse_an_ssp_whose_connector_units_convert() {
    let dir = tempfile::tempdir().unwrap();
    let f = fmus();
    let ssp = dir.path().join("mk.ssp");
    let plain = r#"<ssd:Connector name="TSH_ref" kind="input"><ssc:Real/></ssd:Connector>"#;
    for (unit, def, refused) in [
        ("mK", r#"<ssc:BaseUnit K="1" factor="0.001"/>"#, true),
        ("K", r#"<ssc:BaseUnit K="1"/>"#, false),
    ] {
        let (ok, _, err) = common::harness(&[
            "ssp-pack".as_ref(),
            "--pid2018".as_ref(),
            "-o".as_ref(),
            ssp.as_os_str(),
            "--plant".as_ref(),
            f.plant.as_os_str(),
            "--controller".as_ref(),
            f.controller.as_os_str(),
        ]);
        assert!(ok, "{err}");
        rewrite_entry(&ssp, "SystemStructure.ssd", |ssd| {
            // the first is the system's connector, the second the controller's
            assert_eq!(ssd.matches(plain).count(), 2, "{ssd}");
            ssd.replacen(
                plain,
                &plain.replace("<ssc:Real/>", &format!(r#"<ssc:Real unit="{unit}"/>"#)),
                1,
            )
            .replace(
                "  </ssd:System>\n",
                &format!(
                    "  </ssd:System>\n  <ssd:Units><ssc:Unit name=\"{unit}\">{def}</ssc:Unit></ssd:Units>\n"
                ),
            )
        });
        let (ok, _, err) =
            common::harness(&["learn", "--system", ssp.to_str().unwrap(), "-n", "1"]);
        if refused {
            assert!(
                !ok && last_line(&err)
                    .contains("make the connection TSH_ref -> controller.TSH_ref 0.001 * v + 0")
                    && last_line(&err).contains("harness simulate"),
                "{err}"
            );
        } else {
            assert!(ok, "{err}");
        }
    }
}
