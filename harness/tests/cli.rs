//! The `harness` binary on the fmi2 crate's FirstOrderLag.fmu (dy/dt = (k u - y)/T, stepped
//! with its exact solution): coupled loops checked against hand recursions and the analytic
//! solution, and every error path checked for a clear message and a non-zero exit.

mod common;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use harness::cosim::ssp::{
    self, Component, Connection, Connector, Endpoint, Kind, Parameter, System, Type, Value,
};

fn lag_fmu() -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmu/FirstOrderLag.fmu");
    assert!(
        p.exists(),
        "{} is missing: run scripts/build-fmus.sh first",
        p.display()
    );
    p
}

fn harness(args: &[&str]) -> (bool, String, String) {
    common::harness(args)
}

fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let names = lines
        .next()
        .unwrap()
        .split(',')
        .map(|s| s.trim_matches('"').to_string())
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    (names, rows)
}

fn col(names: &[String], rows: &[Vec<f64>], name: &str) -> Vec<f64> {
    let i = names
        .iter()
        .position(|n| n == name)
        .unwrap_or_else(|| panic!("{name} not in {names:?}"));
    rows.iter().map(|r| r[i]).collect()
}

fn real(name: &str, kind: Kind) -> Connector {
    Connector {
        name: name.into(),
        kind,
        ty: Some(Type::Real),
        unit: None,
    }
}

/// a.u = 1 - b.y, b.u = a.y; k = 1, T = 1 in both.
fn loop_system() -> System {
    let comp = |n: &str| Component {
        name: n.into(),
        source: "resources/FirstOrderLag.fmu".into(),
        connectors: vec![
            real("u", Kind::Input),
            real("y", Kind::Output),
            real("k", Kind::Parameter),
            real("T", Kind::Parameter),
        ],
    };
    let p = |n: &str, v: f64| Parameter {
        target: Endpoint::parse(n),
        value: Value::Real(v),
        unit: None,
    };
    System {
        name: "LagLoop".into(),
        connectors: vec![],
        components: vec![comp("a"), comp("b")],
        connections: vec![
            Connection {
                start: Endpoint::parse("b.y"),
                end: Endpoint::parse("a.u"),
                factor: -1.0,
                offset: 1.0,
                suppress_unit_conversion: false,
            },
            Connection {
                start: Endpoint::parse("a.y"),
                end: Endpoint::parse("b.u"),
                factor: 1.0,
                offset: 0.0,
                suppress_unit_conversion: false,
            },
        ],
        parameters: vec![p("a.k", 1.0), p("a.T", 1.0), p("b.k", 1.0), p("b.T", 1.0)],
        start_time: Some(0.0),
        stop_time: Some(5.0),
    }
}

fn write_ssp(dir: &Path, sys: &System) -> PathBuf {
    let p = dir.join(format!("{}.ssp", sys.name));
    // both components share one FMU file: ssp::write stores it once per component
    let fmus = vec![lag_fmu(); sys.components.len()];
    let mut s = sys.clone();
    for (i, c) in s.components.iter_mut().enumerate() {
        c.source = format!("resources/lag{i}.fmu");
    }
    ssp::write(&p, &s, &fmus).unwrap();
    p
}

fn lag(y: f64, u: f64, h: f64) -> f64 {
    u + (y - u) * (-h).exp()
}

#[test]
fn lag_loop_from_an_ssp_matches_gauss_seidel_by_hand_and_the_analytic_solution() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = write_ssp(dir.path(), &loop_system());
    let out = dir.path().join("gs.csv");
    let (ok, _, err) = harness(&[
        "simulate",
        ssp.to_str().unwrap(),
        "--step",
        "0.01",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (names, rows) = read_csv(&out);
    assert_eq!(names[0], "time");
    let t = col(&names, &rows, "time");
    let ya = col(&names, &rows, "a.y");
    let yb = col(&names, &rows, "b.y");
    assert_eq!(t.len(), 501, "stop time from the SSD's DefaultExperiment");
    // a steps first (declaration order; neither output feeds through), b sees a's new output
    let (mut a, mut b) = (0.0, 0.0);
    for k in 0..500 {
        let h = t[k + 1] - t[k];
        a = lag(a, 1.0 - b, h);
        b = lag(b, a, h);
        assert!(
            (ya[k + 1] - a).abs() < 1e-12 && (yb[k + 1] - b).abs() < 1e-12,
            "k = {k}"
        );
    }
    // continuous solution: x - 1/2 rotates and decays with rate 1
    let tt: f64 = 5.0;
    let (c, s) = (tt.cos(), tt.sin());
    let za = (-tt).exp() * (-0.5 * c + 0.5 * s);
    let zb = (-tt).exp() * (-0.5 * s - 0.5 * c);
    assert!(
        (ya[500] - (0.5 + za)).abs() < 5e-3,
        "{} vs {}",
        ya[500],
        0.5 + za
    );
    assert!(
        (yb[500] - (0.5 + zb)).abs() < 5e-3,
        "{} vs {}",
        yb[500],
        0.5 + zb
    );
}

#[test]
fn jacobi_option_uses_start_of_step_values() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = write_ssp(dir.path(), &loop_system());
    let out = dir.path().join("j.csv");
    let (ok, _, err) = harness(&[
        "simulate",
        ssp.to_str().unwrap(),
        "--step",
        "0.5",
        "--stop",
        "3",
        "--algorithm",
        "jacobi",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (names, rows) = read_csv(&out);
    let ya = col(&names, &rows, "a.y");
    let yb = col(&names, &rows, "b.y");
    let (mut a, mut b) = (0.0, 0.0);
    for k in 0..6 {
        (a, b) = (lag(a, 1.0 - b, 0.5), lag(b, a, 0.5));
        assert!(
            (ya[k + 1] - a).abs() < 1e-14 && (yb[k + 1] - b).abs() < 1e-14,
            "k = {k}"
        );
    }
}

#[test]
fn single_fmu_with_input_file_and_set() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.csv");
    std::fs::write(&input, "time,u\n0,0\n1,0\n1,1\n2,1\n").unwrap();
    let out = dir.path().join("o.csv");
    let (ok, _, err) = harness(&[
        "simulate",
        lag_fmu().to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
        "--set",
        "k=3",
        "--set",
        "T=0.5",
        "--stop",
        "2",
        "--step",
        "0.25",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (names, rows) = read_csv(&out);
    let y = col(&names, &rows, "y");
    // u = 0 until the step at 1, then k u = 3 through T = 0.5
    assert_eq!(y[4], 0.0);
    let expect = 3.0 * (1.0 - (-1.0f64 / 0.5).exp());
    assert!((y[8] - expect).abs() < 1e-12, "{} vs {expect}", y[8]);
}

/// FirstOrderLag's Boolean `hold` (a tunable parameter: an input file drives it) from an input
/// file in words: y rises as k u (1 - exp(-t / T)) until `hold` turns TRUE at t = 1 s, then
/// stays. A Boolean column takes nothing but true, false, 1 and 0, a Real one no words.
#[test]
fn an_input_file_drives_a_boolean_with_true_and_false() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.csv");
    std::fs::write(
        &input,
        "time,u,hold\n0,1,false\n1,1,False\n1,1,TRUE\n2,1,true\n",
    )
    .unwrap();
    let out = dir.path().join("o.csv");
    let lag = lag_fmu();
    let sim = |input: &Path| {
        harness(&[
            "simulate",
            lag.to_str().unwrap(),
            "--input",
            input.to_str().unwrap(),
            "--stop",
            "2",
            "--step",
            "0.5",
            "-o",
            out.to_str().unwrap(),
        ])
    };
    let (ok, _, err) = sim(&input);
    assert!(ok, "{err}");
    let (names, rows) = read_csv(&out);
    let y = col(&names, &rows, "y");
    // k = 2, T = 0.5 s
    let rise = |t: f64| 2.0 * (1.0 - (-t / 0.5f64).exp());
    for (i, want) in [0.0, rise(0.5), rise(1.0), rise(1.0), rise(1.0)]
        .into_iter()
        .enumerate()
    {
        assert!(
            (y[i] - want).abs() < 1e-12,
            "y at {} s: {} vs {want}",
            i as f64 * 0.5,
            y[i]
        );
    }
    std::fs::remove_file(&out).unwrap();
    for (text, needle) in [
        (
            "time,u,hold\n0,1,0\n1,1,yes\n",
            "row 3, column `hold`: `yes` is not a finite number",
        ),
        (
            "time,u,hold\n0,1,0\n1,1,2\n",
            "row 3, column `hold`: `2` is not a boolean (true, false, 1 or 0)",
        ),
        (
            "time,u,hold\n0,true,0\n",
            "row 2, column `u`: `true` is not a finite number (true and false are for Boolean",
        ),
    ] {
        let bad = dir.path().join("bad.csv");
        std::fs::write(&bad, text).unwrap();
        let (ok, _, err) = sim(&bad);
        assert!(!ok && err.contains(needle), "{text:?}: {err}");
        assert!(!out.exists(), "{text:?} wrote {}", out.display());
    }
}

#[test]
fn fmu_failing_mid_run_stops_with_name_time_and_log() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("fault.csv");
    std::fs::write(&input, "time,fault_injection\n0,0\n0.5,0\n0.5,1\n1,1\n").unwrap();
    let out = dir.path().join("never.csv");
    let (ok, _, err) = harness(&[
        "simulate",
        lag_fmu().to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
        "--stop",
        "1",
        "--step",
        "0.1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(!ok);
    let last = err.trim().lines().last().unwrap();
    assert!(
        last.starts_with("error: FMU `FirstOrderLag` failed at t = 0.5 s"),
        "{err}"
    );
    assert!(
        last.contains("fmi2DoStep") && last.contains("panic"),
        "{err}"
    );
    // Every row up to the failure is kept: t = 0, 0.1, ..., 0.5.
    let (names, rows) = read_csv(&out);
    let t = col(&names, &rows, "time");
    assert_eq!(t.len(), 6, "{t:?}");
    assert!((t[5] - 0.5).abs() < 1e-12);
}

/// FirstOrderLag's fault injection from t = 0.5 s, run by the harness CLI: (exit ok, stderr,
/// rows of the output CSV).
fn faulty_run(code: i32) -> (bool, String, Vec<f64>) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("f.csv");
    let fault = format!("fault_injection={code}");
    let (ok, _, err) = harness(&[
        "simulate",
        lag_fmu().to_str().unwrap(),
        "--set",
        &fault,
        "--set",
        "fault_time=0.5",
        "--stop",
        "1",
        "--step",
        "0.1",
        "-o",
        out.to_str().unwrap(),
    ]);
    let t = if out.exists() {
        let (names, rows) = read_csv(&out);
        col(&names, &rows, "time")
    } else {
        vec![]
    };
    (ok, err, t)
}

#[test]
fn injected_failures_name_unit_time_status_and_message_and_keep_the_rows() {
    // (code, time, call and status, the FMU's message); the NaN is read after the step from
    // 0.5 s, at the master's 0.5 + 0.1 = 0.6000000000000001 s
    let cases = [
        (
            1,
            "t = 0.5 s",
            "fmi2DoStep returned fmi2Error",
            "panic: fault injection requested at t = 0.5",
        ),
        (
            2,
            "t = 0.6",
            "fmi2GetReal returned fmi2Error",
            "the model computed NaN for \"y\"",
        ),
        (
            5,
            "t = 0.5 s",
            "fmi2DoStep returned fmi2Error",
            "fault injection: error at t = 0.5",
        ),
        (
            6,
            "t = 0.5 s",
            "fmi2DoStep returned fmi2Fatal",
            "fault injection: fatal at t = 0.5",
        ),
    ];
    for (code, at, status, message) in cases {
        let (ok, err, t) = faulty_run(code);
        assert!(!ok, "fault {code} must exit non-zero: {err}");
        let last = err.trim().lines().last().unwrap();
        for needle in ["error: FMU `FirstOrderLag` failed at", at, status, message] {
            assert!(
                last.contains(needle),
                "fault {code}: `{needle}` not in {last}"
            );
        }
        // Rows at 0, 0.1, ..., 0.5: the steps before the failure.
        assert_eq!(t.len(), 6, "fault {code}: {t:?}");
        assert!((t[5] - 0.5).abs() < 1e-12, "fault {code}: {t:?}");
    }
    // fmi2Discard with terminated = true: the FMU ends the run at 0.5 s, before its stop time:
    // the run failed (non-zero exit, issues 14 and 15), and the rows are kept.
    let (ok, err, t) = faulty_run(4);
    assert!(!ok, "{err}");
    assert!(err.contains("ended the simulation at t = 0.5 s, before the stop time 1 s: fmi2DoStep: step discarded at t = 0.5: fault injection: discard"), "{err}");
    assert_eq!(t.len(), 6, "{t:?}");
}

#[test]
fn a_warning_repeated_every_step_is_shown_once_and_counted() {
    let (ok, err, t) = faulty_run(3);
    assert!(ok, "{err}");
    assert_eq!(t.len(), 11);
    let line = "warning: `FirstOrderLag` at t = 0.5 s (fmi2DoStep): fault injection: a warning, the step is computed";
    let shown: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("fault injection"))
        .collect();
    assert_eq!(shown, vec![line], "{err}");
    // steps from 0.5, 0.6, ..., 0.9 warn: 5 times, 1 distinct
    assert!(
        err.lines()
            .any(|l| l
                .starts_with("warning: `FirstOrderLag` warned 5 times in this run (1 distinct")),
        "{err}"
    );
}

#[test]
fn terminated_discard_keeps_results_up_to_the_last_successful_time() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d.csv");
    // k u = 2 through T = 0.5: y crosses 1 at t = 0.5 ln 2 = 0.347 s
    let (ok, _, err) = harness(&[
        "simulate",
        lag_fmu().to_str().unwrap(),
        "--set",
        "y_limit=1",
        "--stop",
        "2",
        "--step",
        "0.1",
        "-o",
        out.to_str().unwrap(),
    ]);
    // an early end is a failure, with when and why; the rows up to it are kept
    assert!(!ok, "{err}");
    let last = err.trim().lines().last().unwrap();
    assert!(
        last.starts_with("error: `FirstOrderLag` ended the simulation at t = 0.3")
            && last.contains("before the stop time 2 s")
            && last.contains("4 points"),
        "{err}"
    );
    let (names, rows) = read_csv(&out);
    let t = col(&names, &rows, "time");
    assert_eq!(t.len(), 4);
    assert!(col(&names, &rows, "y").iter().all(|y| *y <= 1.0));
}

fn assert_fails(args: &[&str], needles: &[&str]) {
    let (ok, _, err) = harness(args);
    assert!(!ok, "expected failure for {args:?}");
    // our message is one line, the last; an FMU may print its own lines before it
    let last = err.trim().lines().last().unwrap_or_default();
    assert!(last.starts_with("error: "), "{err}");
    for n in needles {
        assert!(last.contains(n), "`{n}` not in: {last}");
    }
}

#[test]
fn bad_ssps_are_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("o.csv");
    let o = out.to_str().unwrap();
    let missing = d.join("missing.ssp");
    assert_fails(
        &["simulate", missing.to_str().unwrap(), "-o", o],
        &["missing.ssp"],
    );
    let notzip = d.join("notzip.ssp");
    std::fs::write(&notzip, "not a zip").unwrap();
    assert_fails(
        &["simulate", notzip.to_str().unwrap(), "-o", o],
        &["not a zip"],
    );

    // a connector that the FMU does not have
    let mut sys = loop_system();
    sys.components[1].connectors.push(real("nope", Kind::Input));
    sys.connections[1].end = Endpoint::parse("b.nope");
    let bad = write_ssp(d, &sys);
    assert_fails(&["simulate", bad.to_str().unwrap(), "-o", o], &["nope"]);

    // hand-made SSD: connection to an undeclared connector, FMU file absent
    let zipped = |name: &str, ssd: &str, with_fmu: bool| {
        let p = d.join(name);
        let mut z = zip::ZipWriter::new(std::fs::File::create(&p).unwrap());
        let opts = zip::write::SimpleFileOptions::default();
        z.start_file("SystemStructure.ssd", opts).unwrap();
        z.write_all(ssd.as_bytes()).unwrap();
        if with_fmu {
            z.start_file("resources/lag.fmu", opts).unwrap();
            z.write_all(&std::fs::read(lag_fmu()).unwrap()).unwrap();
        }
        z.finish().unwrap();
        p
    };
    let ssd = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" version="1.0" name="S">
  <ssd:System name="S">
    <ssd:Elements>
      <ssd:Component name="a" source="resources/lag.fmu">
        <ssd:Connectors><ssd:Connector name="y" kind="output"/></ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="y" endElement="a" endConnector="ghost"/>
    </ssd:Connections>
  </ssd:System>
</ssd:SystemStructureDescription>"#;
    let p = zipped("undeclared.ssp", ssd, true);
    assert_fails(&["simulate", p.to_str().unwrap(), "-o", o], &["a.ghost"]);
    let p = zipped("nofmu.ssp", ssd, false);
    assert_fails(
        &["simulate", p.to_str().unwrap(), "-o", o],
        &["resources/lag.fmu"],
    );
    let p = zipped("badxml.ssp", "<ssd:System", true);
    assert_fails(
        &["simulate", p.to_str().unwrap(), "-o", o],
        &["SystemStructure.ssd"],
    );
    assert!(!out.exists());
}

#[test]
fn bad_scenarios_and_settings_are_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("o.csv");
    let o = out.to_str().unwrap();
    let fmu = lag_fmu();
    let f = fmu.to_str().unwrap();
    let unknown = d.join("unknown.csv");
    std::fs::write(&unknown, "time,u,w\n0,1,2\n").unwrap();
    assert_fails(
        &["simulate", f, "--input", unknown.to_str().unwrap(), "-o", o],
        &["`w`"],
    );
    let unsorted = d.join("unsorted.csv");
    std::fs::write(&unsorted, "time,u\n0,1\n2,1\n1,1\n").unwrap();
    assert_fails(
        &[
            "simulate",
            f,
            "--input",
            unsorted.to_str().unwrap(),
            "-o",
            o,
        ],
        &["not sorted", "row 4"],
    );
    let text = d.join("text.csv");
    std::fs::write(&text, "time,u\n0,one\n").unwrap();
    assert_fails(
        &["simulate", f, "--input", text.to_str().unwrap(), "-o", o],
        &["`one`"],
    );
    assert_fails(
        &["simulate", f, "--set", "nothing=1", "-o", o],
        &["nothing"],
    );
    assert_fails(
        &["simulate", f, "--set", "y=1", "-o", o],
        &["cannot be set"],
    );
    assert_fails(&["simulate", f, "--set", "k=fast", "-o", o], &["fast"]);
    assert_fails(&["learn", "--weights", "1,2,3"], &["8 values", "3"]);
    assert_fails(&["tune", "--weights", "1,1,1,1,1,1,1,x"], &["`x`"]);
    assert_fails(
        &["benchmark", "--weights", "0,0,0,0,0,0,0,0", "--out", o],
        &["weights"],
    );
    assert!(!out.exists());
}

#[test]
fn score_refuses_malformed_weights_and_soak_and_bench_which_use_none_refuse_any() {
    for (w, needle) in [
        ("1,2", "8 values needed, got 2"),
        ("0,0,0,0,0,0,0,0", "not all zero"),
    ] {
        assert_fails(&["score", "nowhere.csv", "--weights", w], &[needle]);
    }
    // well-formed weights too: bench times trials and soak scores none (one short trial each,
    // so that a run that takes the weights ends soon)
    for w in ["1,1,1,1,1,1,1,1", "1,2", "2,1,1,1,1,1,1,1"] {
        for (cmd, needle) in [
            (
                &["soak", "--trials", "1", "--length", "10"][..],
                "`harness soak` uses no weights (it scores no trial)",
            ),
            (
                &["bench", "--repeat", "1"],
                "`harness bench` uses no weights (it times trials and scores none)",
            ),
        ] {
            let mut args = cmd.to_vec();
            args.extend(["--weights", w]);
            assert_fails(&args, &[&format!("--weights {w}: "), needle]);
        }
    }
}

#[test]
fn info_lists_variables_and_refuses_malformed_fmus() {
    let (ok, stdout, err) = harness(&["info", lag_fmu().to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(stdout.contains("FirstOrderLag") && stdout.contains("get/set state yes"));
    let line = stdout.lines().find(|l| l.starts_with("T ")).unwrap();
    assert!(line.contains("parameter") && line.contains("tunable") && line.contains(" s "));
    assert!(line.trim_end().ends_with("0.5"), "{line}");

    let dir = tempfile::tempdir().unwrap();
    let bogus = dir.path().join("bogus.fmu");
    std::fs::write(&bogus, "definitely not a zip").unwrap();
    let before: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_fails(&["info", bogus.to_str().unwrap()], &["bogus.fmu"]);
    let nomd = dir.path().join("nomd.fmu");
    let mut z = zip::ZipWriter::new(std::fs::File::create(&nomd).unwrap());
    z.start_file("readme.txt", zip::write::SimpleFileOptions::default())
        .unwrap();
    z.write_all(b"x").unwrap();
    z.finish().unwrap();
    assert_fails(&["info", nomd.to_str().unwrap()], &["modelDescription"]);
    let after: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(
        after.len(),
        before.len() + 1,
        "nothing written beside the FMU"
    );
}

#[test]
fn ssp_pack_builds_a_system_the_master_runs() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = dir.path().join("chain.ssp");
    let f = lag_fmu();
    let f = f.to_str().unwrap();
    let (ok, _, err) = harness(&[
        "ssp-pack",
        "-o",
        ssp.to_str().unwrap(),
        "--name",
        "Chain",
        "--fmu",
        &format!("first={f}"),
        "--connect",
        "r=first.u",
        "--param",
        "first.k=1",
        "--param",
        "first.T=2",
        "--stop",
        "4",
    ]);
    assert!(ok, "{err}");
    let opened = ssp::Ssp::open(&ssp).unwrap();
    assert_eq!(opened.system.components.len(), 1);
    assert_eq!(opened.system.parameters.len(), 2);
    let input = dir.path().join("r.csv");
    std::fs::write(&input, "time,r\n0,1\n4,1\n").unwrap();
    let out = dir.path().join("o.csv");
    let (ok, _, err) = harness(&[
        "simulate",
        ssp.to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
        "--step",
        "1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (names, rows) = read_csv(&out);
    let y = col(&names, &rows, "first.y");
    assert_eq!(y.len(), 5);
    assert!((y[4] - (1.0 - (-2.0f64).exp())).abs() < 1e-12, "{}", y[4]);
    // a connection to a variable that does not exist is refused before anything is written
    let bad = dir.path().join("bad.ssp");
    assert_fails(
        &[
            "ssp-pack",
            "-o",
            bad.to_str().unwrap(),
            "--fmu",
            &format!("first={f}"),
            "--connect",
            "r=first.zzz",
        ],
        &["zzz"],
    );
    assert!(!bad.exists());
}

/// `harness score` on two hand-made runs: e1 = 0.5 from t = 1 s against 0.25, the valve moving
/// 2 against 1, and otherwise equal, so RIAE1 = RIAVU1 = 2, RITAE1 = 2 (both zero-weighted
/// windows would divide by zero, so the reference has errors there too).
#[test]
fn score_a_recorded_run_against_a_recorded_reference() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, e1: f64, du: f64| {
        let mut text = String::from(
            "\"time\",\"plant.Tsec_evap_out\",\"plant.TSH\",\"ctl.Av\",\"ctl.N\",\"Tsec_evap_out_ref\",\"TSH_ref\"\n",
        );
        for k in 0..=1200 {
            let y1 = if k >= 1 { e1 } else { 0.0 };
            let av = if k >= 1 { du } else { 0.0 };
            // the same TSH error and compressor motion in both runs
            let y2 = if k % 2 == 0 { 1.0 } else { 0.0 };
            let n = if k % 3 == 0 { 30.0 } else { 31.0 };
            text.push_str(&format!("{k},{y1},{y2},{av},{n},0,0\n"));
        }
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let run = write("run.csv", 0.5, 2.0);
    let reference = write("c1.csv", 0.25, 1.0);
    let json = dir.path().join("score.json");
    let (ok, out, err) = harness(&[
        "score",
        run.to_str().unwrap(),
        "--reference-run",
        reference.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(
        out.contains("y1 = plant.Tsec_evap_out") && out.contains("u1 = ctl.Av"),
        "{out}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let ix = &v["indices"];
    for (name, expect) in [
        ("RIAE1", 2.0),
        ("RIAE2", 1.0),
        ("RITAE1_100_200", 2.0),
        ("RITAE2_300_150", 1.0),
        ("RIAVU1", 2.0),
        ("RIAVU2", 1.0),
    ] {
        assert_eq!(ix[name].as_f64(), Some(expect), "{name}: {ix}");
    }
    // IAE1 = 1200 samples of 0.5
    assert_eq!(v["run"]["IAE1"].as_f64(), Some(600.0));
    // J = (2 + 1 + 2 + 1 + 1 + 1 + 2 + 1) / 8
    assert_eq!(v["J"].as_f64(), Some(11.0 / 8.0));
    assert!(out.contains("J = 1.375000"), "{out}");

    // bad input: a clear message and a non-zero exit
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    std::fs::write(p("no_n.csv"), "time,TSH,Tsec_evap_out,Av\n0,1,2,3\n").unwrap();
    std::fs::write(
        p("coarse.csv"),
        "time,TSH,Tsec_evap_out,Av,N\n0,1,2,3,4\n2,1,2,3,4\n",
    )
    .unwrap();
    let r = reference.to_str().unwrap();
    assert_fails(
        &["score", &p("no_n.csv"), "--reference-run", r],
        &["no column for u2", "--column u2=NAME"],
    );
    assert_fails(
        &["score", &p("coarse.csv"), "--reference-run", r],
        &["no row at t = 1 s"],
    );
    assert_fails(
        &["score", &p("missing.csv"), "--reference-run", r],
        &["cannot read", "missing.csv"],
    );
    assert_fails(
        &[
            "score",
            run.to_str().unwrap(),
            "--reference-run",
            r,
            "--column",
            "u9=x",
        ],
        &["expected ROLE=NAME"],
    );
    assert_fails(
        &[
            "score",
            run.to_str().unwrap(),
            "--reference-run",
            r,
            "--ts",
            "0",
        ],
        &["Ts must be a positive"],
    );
    // a run that stopped before the last ITAE window ends (TSH's from 900 s for 300 s) is not
    // scored: its window would be summed over 100 s only, and J come out plausible but wrong
    let cut = |from: &std::path::Path, name: &str, end: usize| {
        let text = std::fs::read_to_string(from).unwrap();
        let kept: Vec<&str> = text.lines().take(end + 2).collect();
        std::fs::write(p(name), kept.join("\n") + "\n").unwrap();
        p(name)
    };
    let (run_1000, ref_1000) = (
        cut(&run, "run_1000.csv", 1000),
        cut(&reference, "c1_1000.csv", 1000),
    );
    assert_fails(
        &["score", &run_1000, "--reference-run", &ref_1000],
        &[
            "run_1000.csv",
            "ends at t = 1000 s",
            "1200 s",
            "ITAE2(900, 300)",
        ],
    );
    assert_fails(
        &["score", run.to_str().unwrap(), "--reference-run", &ref_1000],
        &["c1_1000.csv", "ends at t = 1000 s"],
    );
    // one sample short of 1200 s is short too (IAE sums to 1200 s)
    let run_1199 = cut(&run, "run_1199.csv", 1199);
    assert_fails(
        &["score", &run_1199, "--reference-run", r],
        &["ends at t = 1199 s"],
    );
    // C1 run now samples every 1 s: another --ts needs a recorded reference
    assert_fails(
        &["score", run.to_str().unwrap(), "--ts", "2"],
        &["--ts 2", "--reference-run"],
    );
    // a cause is printed once, not once per wrapper
    let (_, _, err) = harness(&["score", &p("missing.csv"), "--reference-run", r]);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    // the run's columns and the reference run's are named separately
    let renamed = std::fs::read_to_string(&run)
        .unwrap()
        .replacen("\"ctl.Av\"", "\"valve_cmd\"", 1);
    std::fs::write(p("renamed.csv"), renamed).unwrap();
    let (ok, out, err) = harness(&[
        "score",
        &p("renamed.csv"),
        "--column",
        "u1=valve_cmd",
        "--reference-run",
        r,
    ]);
    assert!(ok && out.contains("J = 1.375000"), "{out}{err}");
    assert_fails(
        &[
            "score",
            &p("renamed.csv"),
            "--reference-run",
            r,
            "--reference-column",
            "u1=valve_cmd",
        ],
        &["renamed.csv", "no column for u1"],
    );
}

/// Output into a pipe that is already closed (`harness info X | head -0`) ends the process
/// quietly, without a panic message.
#[test]
fn a_closed_stdout_pipe_ends_quietly() {
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_harness"))
        .args(["info", lag_fmu().to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_stop_time_needing_too_many_steps_or_too_much_memory_is_refused_before_the_first_step() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("long.csv");
    let o = out.to_str().unwrap();
    let lag = lag_fmu();
    let l = lag.to_str().unwrap();
    let args = ["simulate", l, "--stop", "1e12", "--step", "1", "-o", o];
    assert_fails(
        &args,
        &["1000000000000 steps", "more than 1000000", "--long-run"],
    );
    // asked for: the rows stream to the file, but 1e12 of them (12 TB at the least) fit on no
    // disk this runs on, so still refused
    let mut long = args.to_vec();
    long.push("--long-run");
    let t0 = std::time::Instant::now();
    assert_fails(&long, &["need at least", "GB for", "free there"]);
    assert!(t0.elapsed().as_secs() < 10, "refused only after running");
    assert!(!out.exists());
    // just under the limit runs
    let (ok, _, err) = harness(&["simulate", l, "--stop", "5e5", "--step", "0.5", "-o", o]);
    assert!(ok, "{err}");
    assert_eq!(read_csv(&out).1.len(), 1_000_001);
}

/// Peak resident size (kB) of one `harness` run, as the kernel accounts that child alone.
// reaped by wait4, which std's wait does not replace (it gives no rusage)
#[allow(clippy::zombie_processes)]
fn peak_rss_kb(args: &[&str]) -> u64 {
    use std::process::Stdio;
    let child = Command::new(env!("CARGO_BIN_EXE_harness"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let (mut status, pid) = (0, child.id() as i32);
    // SAFETY: waits for our own child; rusage is plain data for the kernel to fill.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut ru) };
    assert_eq!(r, pid);
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "{args:?}: status {status}"
    );
    ru.ru_maxrss as u64
}

#[test]
fn a_long_run_streams_its_rows_so_its_memory_does_not_grow_with_the_steps() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("long.csv");
    let (lag, o) = (lag_fmu(), out.to_str().unwrap().to_string());
    let run = |stop: &str| {
        let args = [
            "simulate",
            lag.to_str().unwrap(),
            "--stop",
            stop,
            "--step",
            "1",
            "-o",
            &o,
        ];
        peak_rss_kb(&args)
    };
    let short = run("1e5");
    let long = run("1e6");
    // held in memory, the 900 000 more rows of time and y would be 14 MB (and up to twice that
    // while the vectors grow); streamed, the peak is the same within allocator noise
    assert!(
        long < short + 2048,
        "peak RSS {short} kB for 1e5 steps, {long} kB for 1e6"
    );
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text.lines().count(), 1 + 1_000_001);
    assert!(
        text.ends_with("1000000.0,2.0\n"),
        "{}",
        &text[text.len() - 40..]
    );
}

#[test]
fn the_streamed_csv_is_the_in_memory_table_byte_for_byte() {
    use harness::cosim::{Options, Scenario, system};
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.csv");
    std::fs::write(&input, "time,u\n0,0\n0.5,0\n0.5,1\n2,-0.25\n3,-0.25\n").unwrap();
    let out = dir.path().join("out.csv");
    let lag = lag_fmu();
    let (ok, _, err) = harness(&[
        "simulate",
        lag.to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
        "--stop",
        "3",
        "--step",
        "0.1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let mut loaded = system::load(&lag, Some(Scenario::read(&input).unwrap())).unwrap();
    let opts = Options {
        stop: 3.0,
        step: 0.1,
        print_warnings: false,
        ..Default::default()
    };
    let r = loaded.master.run(&opts).unwrap();
    assert_eq!(r.table.time.len(), 31);
    assert_eq!(std::fs::read_to_string(&out).unwrap(), r.table.to_csv());
}

/// The controller alone, as fmpy 0.3.32 writes it (`simulate_fmu(..., stop_time=3,
/// output_interval=1)` then `write_csv`: these bytes): its Integer output `iteration` is `1`,
/// not `1.0`.
#[test]
fn simulate_writes_an_integer_output_as_fmpy_does() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ctl.csv");
    let controller = common::fmus().controller;
    let (ok, _, err) = harness(&[
        "simulate",
        controller.to_str().unwrap(),
        "--stop",
        "3",
        "--step",
        "1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let fmpy = "\"time\",\"Av\",\"N\",\"Av_fb\",\"N_fb\",\"Av_ff\",\"N_ff\",\"iteration\"\n\
                0.0,48.79,36.45,0.0,0.0,0.0,0.0,1\n\
                1.0,48.79,36.45,0.0,0.0,0.0,0.0,1\n\
                2.0,48.79,36.45,0.0,0.0,0.0,0.0,1\n\
                3.0,48.79,36.45,0.0,0.0,0.0,0.0,1\n";
    assert_eq!(std::fs::read_to_string(&out).unwrap(), fmpy);
}

#[test]
fn an_interrupted_simulate_leaves_the_previous_file_and_nothing_beside_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.csv");
    std::fs::write(&out, "previous\n").unwrap();
    let lag = lag_fmu();
    let args = [
        "simulate",
        lag.to_str().unwrap(),
        "--stop",
        "1e6",
        "--step",
        "1",
    ];
    let child = Command::new(env!("CARGO_BIN_EXE_harness"))
        .args(args)
        .args(["-o", out.to_str().unwrap()])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // interrupted while its rows stream into the temporary file beside the output
    let t0 = std::time::Instant::now();
    let partial = loop {
        let tmp = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().path())
            .find(|p| p != &out && std::fs::metadata(p).is_ok_and(|m| m.len() > 1 << 16));
        if let Some(p) = tmp {
            break p;
        }
        assert!(t0.elapsed().as_secs() < 20, "no temporary file appeared");
        std::thread::sleep(std::time::Duration::from_millis(2));
    };
    // SAFETY: a signal to our own child.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let status = child.wait_with_output().unwrap();
    assert_eq!(status.status.code(), Some(128 + libc::SIGINT), "{status:?}");
    assert!(!partial.exists(), "{} left behind", partial.display());
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(left.len(), 1, "{left:?}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "previous\n");
}

#[test]
fn learn_refuses_controller_numbers_out_of_range() {
    for (args, needle) in [
        (["learn", "--base", "4"], "4 is not in 1..=3"),
        (["learn", "--lffc", "5"], "5 is not in 0..=4"),
        (["learn", "--reference", "3"], "3 is not in 1..=2"),
        (["score", "--reference", "0"], "0 is not in 1..=2"),
    ] {
        let (ok, _, err) = harness(&args);
        assert!(!ok && err.contains(needle), "{args:?}: {err}");
    }
}

/// A plant input the loop drives would be overwritten in the trial while it moved the steady
/// state the references start from; a nominal input on a grid would give the combinations one
/// shared start that is not theirs.
#[test]
fn settings_that_would_move_the_start_off_its_steady_state_are_refused() {
    for (args, needle) in [
        (
            vec!["learn", "-n", "1", "--set", "plant.Av=55"],
            "`plant.Av` is driven by `controller.Av` in the loop; set `Av_nominal`",
        ),
        (
            vec!["tune", "--set", "plant.N=40"],
            "`plant.N` is driven by `controller.N`",
        ),
        (
            vec!["learn", "-n", "1", "--set", "plant.Tc_sec_in=25"],
            "driven by the scenario's `Tc_sec_in` column",
        ),
        (
            vec!["sweep", "-n", "1", "--grid", "Av_nominal=50,55"],
            "--grid Av_nominal: `Av_nominal` moves the steady state",
        ),
    ] {
        let (ok, _, err) = harness(&args);
        assert!(!ok && err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn robust_refuses_what_it_sets_itself_and_levels_outside_the_plants_range() {
    for (args, needle) in [
        (
            vec!["robust", "--set", "plant.factor_valve_cv=1.1"],
            "`plant.factor_valve_cv` is set by --levels",
        ),
        (
            vec!["robust", "--set", "lffc=2"],
            "`lffc` is set by the campaign",
        ),
        (
            vec!["robust", "--levels", "0.1"],
            "--levels 0.1: each level must lie in [0.2, 5]",
        ),
        (vec!["robust", "--levels", "nan"], "each level must lie in"),
        (
            vec!["robust", "--levels", "0.8,1.2,0.8"],
            "--levels 0.8: the level is given twice",
        ),
        (
            vec!["robust", "-n", "1"],
            "-n 1: convergence needs at least two iterations",
        ),
        // every factor at 1 is the nominal plant, which the study runs anyway
        (
            vec!["robust", "-n", "2", "--levels", "0.8,1"],
            "--levels 1: a factor at 1 is the nominal plant",
        ),
    ] {
        let (ok, out, err) = harness(&args);
        assert!(!ok && err.contains(needle), "{args:?}: {err}");
        // refused before any trial: nothing printed but the error
        assert!(out.is_empty(), "{args:?}: {out}");
    }
}

#[test]
fn an_output_that_is_an_input_is_refused_and_a_link_or_device_is_written_through() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = dir.path().join("lag.fmu");
    std::fs::copy(lag_fmu(), &fmu).unwrap();
    let fmu_bytes = std::fs::read(&fmu).unwrap();
    let input = dir.path().join("in.csv");
    let in_text = "time,u\n0,0\n1,1\n";
    std::fs::write(&input, in_text).unwrap();
    let sim = |out: &str| {
        harness(&[
            "simulate",
            fmu.to_str().unwrap(),
            "--input",
            input.to_str().unwrap(),
            "--stop",
            "1",
            "-o",
            out,
        ])
    };
    // the FMU and the input, also through `..`: refused, untouched
    let via_dots = dir.path().join("sub/../lag.fmu");
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    for out in [fmu.clone(), via_dots, input.clone()] {
        let (ok, _, err) = sim(out.to_str().unwrap());
        assert!(!ok && err.contains("is the input"), "{err}");
    }
    assert_eq!(std::fs::read(&fmu).unwrap(), fmu_bytes);
    assert_eq!(std::fs::read_to_string(&input).unwrap(), in_text);
    // a link: its target gets the result, the link stays
    let real = dir.path().join("real.csv");
    std::fs::write(&real, "old").unwrap();
    let link = dir.path().join("link.csv");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let (ok, _, err) = sim(link.to_str().unwrap());
    assert!(ok, "{err}");
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(
        std::fs::read_to_string(&real)
            .unwrap()
            .starts_with("\"time\"")
    );
    // a full device: an error naming it, and it stays a device
    let (ok, _, err) = sim("/dev/full");
    assert!(!ok && err.contains("/dev/full"), "{err}");
    assert!(!std::fs::metadata("/dev/full").unwrap().is_file());
    // /dev/stdout: into the pipe the result is read from, and, with stdout appended to a
    // file (a shell's `>>`), after what the file held (its target is a /proc link, no path)
    let (ok, out, err) = sim("/dev/stdout");
    assert!(ok, "{err}");
    assert!(out.contains("\"time\""), "{out}");
    let log = dir.path().join("log.txt");
    std::fs::write(&log, "before\n").unwrap();
    let appended = std::fs::OpenOptions::new().append(true).open(&log).unwrap();
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_harness"))
        .args(["simulate", fmu.to_str().unwrap()])
        .args(["--input", input.to_str().unwrap(), "--stop", "1"])
        .args(["-o", "/dev/stdout"])
        .stdout(appended)
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.starts_with("before\n\"time\""), "{text}");
}

#[test]
fn a_failed_simulate_says_the_previous_file_is_not_its_result() {
    let dir = tempfile::tempdir().unwrap();
    let stale = dir.path().join("stale.csv");
    std::fs::write(&stale, "previous\n").unwrap();
    let lag = lag_fmu();
    let sim = |out: &Path| {
        harness(&[
            "simulate",
            lag.to_str().unwrap(),
            "--set",
            "T=0",
            "-o",
            out.to_str().unwrap(),
        ])
    };
    let (ok, _, err) = sim(&stale);
    assert!(!ok);
    let note = format!(
        "(nothing written: {} is as it was before this run)",
        stale.display()
    );
    assert!(err.trim_end().ends_with(&note), "{err}");
    assert_eq!(std::fs::read_to_string(&stale).unwrap(), "previous\n");
    // no file there: nothing to warn about, nothing written
    let fresh = dir.path().join("fresh.csv");
    let (ok, _, err) = sim(&fresh);
    assert!(!ok && !err.contains("nothing written"), "{err}");
    assert!(!fresh.exists());
}

#[test]
fn ssp_pack_refuses_what_it_would_write_wrong_or_drop() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s.ssp");
    let o = out.to_str().unwrap();
    let lag = format!("a={}", lag_fmu().display());
    let bare = format!("={}", lag_fmu().display());
    let dotted = format!("a.b={}", lag_fmu().display());
    for (args, needle) in [
        (
            vec!["--pid2018", "--stop", "600"],
            "cannot be used with '--stop",
        ),
        (
            vec!["--pid2018", "--fmu", &lag],
            "cannot be used with '--fmu",
        ),
        (
            vec!["--pid2018", "--name", "X"],
            "cannot be used with '--name",
        ),
        (
            vec!["--fmu", &lag, "--stop", "nan"],
            "--stop NaN: the stop time must be",
        ),
        (
            vec!["--fmu", &lag, "--stop=-3"],
            "--stop -3: the stop time must be",
        ),
        (vec!["--fmu", &bare], "the component name must be non-empty"),
        (vec!["--fmu", &dotted], "without `.`"),
        (
            vec!["--fmu", &lag, "--fmu", &lag],
            "the component `a` is given twice",
        ),
        (
            vec!["--fmu", &lag, "--param", "a.y=3"],
            "--param a.y: `y` (Output",
        ),
    ] {
        let mut a = vec!["ssp-pack", "-o", o];
        a.extend(args.iter().copied());
        let (ok, _, err) = harness(&a);
        assert!(!ok && err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote {o}");
    }
}

/// ssp-pack refuses, before writing anything, a connection `simulate` would not run, and for
/// the reason `simulate` gives when it meets the same connection in an SSP made by hand: an
/// end that is a parameter, an Integer output into a Real input, a system input into a fixed
/// String parameter.
#[test]
fn ssp_pack_refuses_the_connections_simulate_refuses_for_simulates_reason() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let lag = lag_fmu();
    let controller = common::fmus().controller;
    let out = d.join("s.ssp");
    let csv = d.join("o.csv");
    let input = d.join("r.csv");
    std::fs::write(&input, "time,r\n0,1\n1,1\n").unwrap();
    let conn = |ty: Type, name: &str, kind: Kind| Connector {
        name: name.into(),
        kind,
        ty: Some(ty),
        unit: None,
    };
    let comp = |name: &str, src: &str, connectors: Vec<Connector>| Component {
        name: name.into(),
        source: format!("resources/{src}"),
        connectors,
    };
    let link = |a: &str, b: &str| Connection {
        start: Endpoint::parse(a),
        end: Endpoint::parse(b),
        factor: 1.0,
        offset: 0.0,
        suppress_unit_conversion: false,
    };
    let system = |connectors, components, connections| System {
        name: "S".into(),
        connectors,
        components,
        connections,
        parameters: vec![],
        start_time: Some(0.0),
        stop_time: Some(1.0),
    };
    let lag_comp = |n: &str, cs| comp(n, "FirstOrderLag.fmu", cs);
    let cases: Vec<(Vec<String>, System, Vec<PathBuf>, &str)> = vec![
        (
            vec![
                format!("a={}", lag.display()),
                format!("b={}", lag.display()),
                "a.y=b.k".into(),
            ],
            system(
                vec![],
                vec![
                    lag_comp("a", vec![real("y", Kind::Output)]),
                    lag_comp("b", vec![real("k", Kind::Parameter)]),
                ],
                vec![link("a.y", "b.k")],
            ),
            vec![lag.clone(), lag.clone()],
            "connection a.y -> b.k: `b.k` is not an input (its causality is Parameter)",
        ),
        (
            vec![
                format!("c={}", controller.display()),
                format!("a={}", lag.display()),
                "c.iteration=a.u".into(),
            ],
            system(
                vec![],
                vec![
                    comp(
                        "c",
                        "PidLffcController.fmu",
                        vec![conn(Type::Integer, "iteration", Kind::Output)],
                    ),
                    lag_comp("a", vec![real("u", Kind::Input)]),
                ],
                vec![link("c.iteration", "a.u")],
            ),
            vec![controller.clone(), lag.clone()],
            "connection c.iteration -> a.u: types Integer and Real do not match",
        ),
        (
            vec![format!("a={}", lag.display()), "r=a.label".into()],
            system(
                vec![conn(Type::String, "r", Kind::Input)],
                vec![lag_comp(
                    "a",
                    vec![conn(Type::String, "label", Kind::Parameter)],
                )],
                vec![link("r", "a.label")],
            ),
            vec![lag.clone()],
            "`a.label` is not an input (its causality is Parameter, variability Fixed",
        ),
    ];
    for (args, sys, fmus, needle) in cases {
        let mut a = vec![
            "ssp-pack".to_string(),
            "-o".into(),
            out.display().to_string(),
        ];
        for x in &args {
            let opt = if x.contains("=") && !x.contains(".fmu") {
                "--connect"
            } else {
                "--fmu"
            };
            a.push(opt.into());
            a.push(x.clone());
        }
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        assert_fails(&a, &[needle]);
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
        // the same system in an SSP made without the FMUs at hand: simulate refuses it for the
        // same reason
        let hand = d.join("hand.ssp");
        ssp::write(&hand, &sys, &fmus).unwrap();
        let (h, c, i) = (
            hand.to_str().unwrap(),
            csv.to_str().unwrap(),
            input.to_str().unwrap(),
        );
        // the system input acts once an input file drives it
        let mut sim = vec!["simulate", h, "-o", c];
        if !sys.connectors.is_empty() {
            sim.extend(["--input", i]);
        }
        assert_fails(&sim, &[needle]);
        assert!(!csv.exists());
    }
}

#[test]
fn simulate_times_that_are_not_finite_unrepresentable_or_inconsistent_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.csv");
    let lag = lag_fmu();
    for (args, needle) in [
        (
            &["--stop", "nan"][..],
            "--stop NaN: not a finite number of seconds",
        ),
        (&["--start", "inf"], "--start inf: not a finite number"),
        (&["--step", "0"], "--step 0.0: the step must be > 0 s"),
        (
            &["--stop=-1"],
            "--stop -1.0: the stop time is before the start time 0.0 s",
        ),
        (
            &["--stop", "1e308"],
            "--stop 1e308: times near 1e308 s cannot advance",
        ),
        (
            &["--stop", "1e308", "--step", "1", "--long-run"],
            "cannot advance by a step of 1.0 s",
        ),
        (
            &["--min-step", "0"],
            "--min-step 0.0: the smallest retry step must be",
        ),
        (&["--min-step", "nan"], "--min-step NaN"),
        (
            &["--min-step", "10"],
            "--min-step 10.0: the smallest retry step is larger than the step",
        ),
    ] {
        let mut a = vec!["simulate", lag.to_str().unwrap()];
        a.extend(args);
        a.extend(["-o", out.to_str().unwrap()]);
        let (ok, _, err) = harness(&a);
        assert!(!ok && err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists());
    }
    // a step below the default smallest retry step, which the user did not give, runs
    let (ok, _, err) = harness(&[
        "simulate",
        lag.to_str().unwrap(),
        "--step",
        "1e-7",
        "--stop",
        "1e-6",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
}

#[test]
fn learn_help_states_the_defaults_learn_uses() {
    use harness::pid2018::learning::{DEFAULT_BSN_M, DEFAULT_GAMMA, DEFAULT_TAU};
    let (ok, out, err) = harness(&["learn", "--help"]);
    assert!(ok, "{err}");
    // clap rewraps the text: compare on words
    let text = out.split_whitespace().collect::<Vec<_>>().join(" ");
    for (option, default) in [
        ("--gamma", DEFAULT_GAMMA.to_string()),
        ("--tau", DEFAULT_TAU.to_string()),
        ("--bsn-m", DEFAULT_BSN_M.to_string()),
    ] {
        let from = text.find(&format!("{option} <")).expect(option);
        // the first default stated after the option is its own
        let tail = &text[from..];
        let at = tail.find("[default: ").expect("a default") + "[default: ".len();
        let stated = &tail[at..at + tail[at..].find(']').unwrap()];
        assert_eq!(stated, default, "{option}: {tail:.200}");
    }
}

#[test]
fn simulate_refuses_a_set_on_an_input_the_run_drives() {
    // The run overwrites a driven input at once: a value set on it only changes the
    // initialization (a plant starting off its steady state), so it is refused.
    let dir = tempfile::tempdir().unwrap();
    let ssp = write_ssp(dir.path(), &loop_system());
    let input = dir.path().join("u.csv");
    std::fs::write(&input, "time,u\n0,0\n1,1\n").unwrap();
    let out = dir.path().join("out.csv");
    let lag = lag_fmu();
    let (s, i, o) = (
        ssp.to_str().unwrap(),
        input.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    let lag = lag.to_str().unwrap();
    for (args, by) in [
        (vec![s, "--set", "b.u=3"], "driven by a.y"),
        (
            vec![lag, "--input", i, "--set", "u=5"],
            "the input file's column `u`",
        ),
    ] {
        let mut all = vec!["simulate", "--stop", "1", "-o", o];
        all.extend(&args);
        let (ok, _, err) = harness(&all);
        assert!(
            !ok && err.contains(by) && err.contains("only change the initialization"),
            "{args:?}: {err}"
        );
        assert!(!out.exists());
    }
    // an input nothing drives, and a parameter, are set as before
    for args in [vec![lag, "--set", "u=5"], vec![s, "--set", "b.k=2"]] {
        let mut all = vec!["simulate", "--stop", "1", "-o", o];
        all.extend(&args);
        let (ok, _, err) = harness(&all);
        assert!(ok, "{args:?}: {err}");
    }
}

/// A run made on a perturbed plant, scored against C1 run now. On the nominal plant the two
/// start from other steady states, so their references differ, which is refused with the way
/// out; with the plant's setting given to the reference run, C1's own run scores every index 1
/// (a run against itself). The reference controller's own settings are refused.
#[test]
fn score_runs_the_reference_on_the_perturbed_plant_the_run_used() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c1");
    let factor = "plant.factor_evap_heat_transfer=0.8";
    let (ok, _, err) = harness(&[
        "learn",
        "--lffc",
        "0",
        "-n",
        "1",
        "--set",
        factor,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let run = out.join("iteration_01.csv");
    let run = run.to_str().unwrap();
    let json = |name: &str| dir.path().join(name);
    let read = |p: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
    };
    assert_fails(
        &["score", run],
        &[
            "Tsec_evap_out_ref differs from the reference run's",
            "--set plant.NAME=VALUE",
        ],
    );
    let (ok, stdout, err) = harness(&[
        "score",
        run,
        "--set",
        factor,
        "--json",
        json("same.json").to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains(&format!("with {factor}")), "{stdout}");
    let v = read(&json("same.json"));
    let ix = v["indices"].as_object().unwrap();
    assert_eq!(ix.len(), 8, "{ix:?}");
    for (name, x) in ix {
        assert!((x.as_f64().unwrap() - 1.0).abs() < 1e-9, "{name}: {x}");
    }
    for bad in ["controller.C1_TSH_Kp=1", "C1_TSH_Kp=1"] {
        assert_fails(
            &["score", run, "--set", bad],
            &["score sets only the plant's parameters", "--reference-run"],
        );
    }
}

/// A zip of `entries` (name, bytes) at `path`.
fn zip_to(path: &Path, entries: &[(String, Vec<u8>)]) {
    let mut z = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    for (n, b) in entries {
        z.start_file(n.as_str(), zip::write::SimpleFileOptions::default())
            .unwrap();
        z.write_all(b).unwrap();
    }
    z.finish().unwrap();
}

/// FirstOrderLag.fmu (same binary and GUID) whose gain `k` has the unit K.
fn lag_with_k_in_kelvin() -> Vec<u8> {
    let mut src = zip::ZipArchive::new(std::fs::File::open(lag_fmu()).unwrap()).unwrap();
    let mut entries = Vec::new();
    for i in 0..src.len() {
        let mut f = src.by_index(i).unwrap();
        if f.is_dir() {
            continue;
        }
        let name = f.name().unwrap().to_string();
        let mut b = Vec::new();
        std::io::Read::read_to_end(&mut f, &mut b).unwrap();
        if name == "modelDescription.xml" {
            let md = String::from_utf8(b).unwrap();
            let edited = md
                .replace(
                    "  </UnitDefinitions>",
                    "    <Unit name=\"K\"><BaseUnit K=\"1\"/></Unit>\n  </UnitDefinitions>",
                )
                .replace(
                    "description=\"Static gain\">\n      <Real start=\"2\"/>",
                    "description=\"Static gain\">\n      <Real unit=\"K\" start=\"2\"/>",
                );
            assert_eq!(edited.matches("unit=\"K\"").count(), 1, "{edited}");
            assert!(edited.contains("<Unit name=\"K\">"));
            b = edited.into_bytes();
        }
        entries.push((name, b));
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("lagK.fmu");
    zip_to(&p, &entries);
    std::fs::read(p).unwrap()
}

/// A hand-written SSP of one component `lag` (`fmu`), the binding `inline` (an ssv:Parameters
/// body) in the SSD with `ssd_units` (ssc:Unit elements) in its ssd:Units, and
/// `resources/lag.ssv` holding `ssv`.
fn unit_ssp(
    dir: &Path,
    name: &str,
    fmu: &[u8],
    inline: &str,
    ssd_units: &str,
    ssv: &str,
) -> PathBuf {
    let (d, c, v) = (ssp::NS_SSD, ssp::NS_SSC, ssp::NS_SSV);
    let ssd = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="{d}" xmlns:ssc="{c}" xmlns:ssv="{v}" version="1.0" name="Units">
  <ssd:System name="Units">
    <ssd:Elements>
      <ssd:Component name="lag" type="application/x-fmu-sharedlibrary" source="resources/lag.fmu">
        <ssd:ParameterBindings>
          <ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="inline"><ssv:Parameters>{inline}</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>
          <ssd:ParameterBinding source="resources/lag.ssv"/>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:Units>{ssd_units}</ssd:Units>
  <ssd:DefaultExperiment startTime="0" stopTime="2"/>
</ssd:SystemStructureDescription>"#
    );
    let p = dir.join(name);
    zip_to(
        &p,
        &[
            ("SystemStructure.ssd".into(), ssd.into_bytes()),
            ("resources/lag.fmu".into(), fmu.to_vec()),
            ("resources/lag.ssv".into(), ssv.as_bytes().to_vec()),
        ],
    );
    p
}

fn ssv_with_units(body: &str, units: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet xmlns:ssv="{}" xmlns:ssc="{}" version="1.0" name="lag"><ssv:Parameters>{body}</ssv:Parameters><ssv:Units>{units}</ssv:Units></ssv:ParameterSet>"#,
        ssp::NS_SSV,
        ssp::NS_SSC
    )
}

fn real_in(name: &str, value: &str, unit: &str) -> String {
    format!(
        r#"<ssv:Parameter name="{name}"><ssv:Real value="{value}" unit="{unit}"/></ssv:Parameter>"#
    )
}

const DEGC: &str = r#"<ssc:Unit name="degC"><ssc:BaseUnit K="1" offset="273.15"/></ssc:Unit>"#;

/// SSP 1.0 units on bindings: the value is factor * v + offset in SI base units, then in the
/// variable's unit. k = 25 degC for a gain in K is 298.15, T = 0.01 min for a time constant
/// in s is 0.6 s: the run is y(t) = k u (1 - exp(-t/T)) with u = 1 (its start value).
#[test]
fn a_binding_in_degc_for_a_kelvin_parameter_runs_in_kelvin() {
    let dir = tempfile::tempdir().unwrap();
    let min = r#"<ssc:Unit name="min"><ssc:BaseUnit s="1" factor="60"/></ssc:Unit>"#;
    let ssp = unit_ssp(
        dir.path(),
        "degc.ssp",
        &lag_with_k_in_kelvin(),
        &real_in("k", "25", "degC"),
        DEGC,
        &ssv_with_units(&real_in("T", "0.01", "min"), min),
    );
    let out = dir.path().join("degc.csv");
    let (ok, _, err) = harness(&[
        "simulate",
        ssp.to_str().unwrap(),
        "--step",
        "0.1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (names, rows) = read_csv(&out);
    let t = col(&names, &rows, "time");
    let y = col(&names, &rows, "lag.y");
    assert_eq!(t.len(), 21);
    for (t, y) in t.iter().zip(&y) {
        let want = 298.15 * (1.0 - (-t / 0.6).exp());
        assert!((y - want).abs() < 1e-9, "t = {t}: y = {y}, want {want}");
    }
}

#[test]
fn a_binding_in_a_unit_of_other_dimensions_or_undefined_is_refused_and_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = lag_with_k_in_kelvin();
    let pa = r#"<ssc:Unit name="Pa"><ssc:BaseUnit kg="1" m="-1" s="-2"/></ssc:Unit>"#;
    let no_ssv = ssv_with_units("", DEGC);
    for (name, inline, ssv, needles) in [
        (
            "pa.ssp",
            real_in("k", "101325", "Pa"),
            no_ssv.clone(),
            &[
                "pa.ssp",
                "parameter `lag.k` = 101325 Pa in SystemStructure.ssd",
                "`Pa` (kg.m-1.s-2)",
                "the variable's unit `K` (K)",
                "different dimensions",
            ][..],
        ),
        (
            "degf.ssp",
            real_in("k", "77", "degF"),
            no_ssv.clone(),
            &[
                "degf.ssp",
                "parameter `lag.k` = 77 degF in SystemStructure.ssd",
                "unit `degF` is not defined in the Units of SystemStructure.ssd",
                "the variable's unit is `K`",
            ],
        ),
        (
            // `u` has no unit to convert into
            "nounit.ssp",
            String::new(),
            ssv_with_units(&real_in("u", "25", "degC"), DEGC),
            &[
                "nounit.ssp",
                "parameter `lag.u` = 25 degC in resources/lag.ssv",
                "`u` has no unit",
            ],
        ),
    ] {
        let ssp = unit_ssp(dir.path(), name, &fmu, &inline, pa, &ssv);
        let out = dir.path().join("refused.csv");
        assert_fails(
            &[
                "simulate",
                ssp.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
            ],
            needles,
        );
        assert!(!out.exists(), "{name}");
    }
}

/// A negative number after a space is the option's value (clap took `-1` for a flag): a run
/// from t0 = -1 s is y = k u (1 - exp(-(t - t0)/T)) with k = 2, u = 1, T = 0.5 (the start
/// values), and a value out of range meets the command's own check, not clap's "unexpected
/// argument".
#[test]
fn a_negative_value_after_a_space_reaches_the_command() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("neg.csv");
    let lag = lag_fmu();
    let (ok, _, err) = harness(&[
        "simulate",
        lag.to_str().unwrap(),
        "--start",
        "-1",
        "--stop",
        "1",
        "--step",
        "0.5",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (names, rows) = read_csv(&out);
    let t = col(&names, &rows, "time");
    assert_eq!(t, [-1.0, -0.5, 0.0, 0.5, 1.0]);
    for (t, y) in t.iter().zip(col(&names, &rows, "y")) {
        let want = 2.0 * (1.0 - (-(t + 1.0) / 0.5).exp());
        assert!((y - want).abs() < 1e-12, "t = {t}: y = {y}, want {want}");
    }
    let refused = dir.path().join("refused.csv");
    let o = refused.to_str().unwrap();
    for (args, needle) in [
        (
            &["robust", "--levels", "-0.5"][..],
            "--levels -0.5: each level must lie in [0.2, 5]",
        ),
        (
            &["robust", "--levels", "-0.5,1.2"],
            "--levels -0.5: each level must lie in [0.2, 5]",
        ),
        (
            &["soak", "--length", "-5"],
            "--length -5: the trial length must be",
        ),
        (
            &["learn", "--gamma", "-0.1"],
            "the learning gain must lie in 0 < gamma <= 1",
        ),
        (
            &["learn", "--weights", "-1,1,1,1,1,1,1,1"],
            "weights must be finite, non-negative",
        ),
        (
            &["simulate", lag.to_str().unwrap(), "--step", "-0.1", "-o", o],
            "--step -0.1",
        ),
    ] {
        assert_fails(args, &[needle]);
    }
    assert!(!refused.exists());
}

/// A hand-written SSP of two FirstOrderLag components `a` (k = 300) and `b` (k = 1), both with
/// T = 1 s: `connectors` are the ssd:Connector elements of the system, of `a` and of `b`,
/// `connections` the ssd:Connection elements and `ssd_units` the ssc:Unit elements of the SSD's
/// ssd:Units.
fn two_lags_ssp(
    dir: &Path,
    name: &str,
    connectors: [&str; 3],
    connections: &str,
    ssd_units: &str,
) -> PathBuf {
    let (d, c, v) = (ssp::NS_SSD, ssp::NS_SSC, ssp::NS_SSV);
    let bind = |k: f64| {
        format!(
            r#"<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="p"><ssv:Parameters><ssv:Parameter name="k"><ssv:Real value="{k}"/></ssv:Parameter><ssv:Parameter name="T"><ssv:Real value="1"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"#
        )
    };
    let [sys, a, b] = connectors;
    let ssd = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="{d}" xmlns:ssc="{c}" xmlns:ssv="{v}" version="1.0" name="Lags">
  <ssd:System name="Lags">
    <ssd:Connectors>{sys}</ssd:Connectors>
    <ssd:Elements>
      <ssd:Component name="a" type="application/x-fmu-sharedlibrary" source="resources/lag.fmu">
        <ssd:Connectors>{a}</ssd:Connectors>{}
      </ssd:Component>
      <ssd:Component name="b" type="application/x-fmu-sharedlibrary" source="resources/lag.fmu">
        <ssd:Connectors>{b}</ssd:Connectors>{}
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>{connections}</ssd:Connections>
  </ssd:System>
  <ssd:Units>{ssd_units}</ssd:Units>
  <ssd:DefaultExperiment startTime="0" stopTime="2"/>
</ssd:SystemStructureDescription>"#,
        bind(300.0),
        bind(1.0)
    );
    let p = dir.join(name);
    zip_to(
        &p,
        &[
            ("SystemStructure.ssd".into(), ssd.into_bytes()),
            (
                "resources/lag.fmu".into(),
                std::fs::read(lag_fmu()).unwrap(),
            ),
        ],
    );
    p
}

/// SSP 1.0's BooleanMappingTransformation maps a connection's values (here true -> false on
/// the system input driving b.hold); read past, `hold` would get them unmapped. Refused, naming
/// the connection and the element, and nothing is written.
#[test]
fn a_boolean_mapping_transformation_is_refused_naming_the_connection() {
    let dir = tempfile::tempdir().unwrap();
    let hold = |kind: &str| {
        format!(r#"<ssd:Connector name="hold" kind="{kind}"><ssc:Boolean/></ssd:Connector>"#)
    };
    let map = r#"<ssd:Connection startConnector="hold" endElement="b" endConnector="hold"><ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/></ssc:BooleanMappingTransformation></ssd:Connection>"#;
    let ssp = two_lags_ssp(
        dir.path(),
        "map.ssp",
        [&hold("input"), "", &hold("parameter")],
        map,
        "",
    );
    let out = dir.path().join("map.csv");
    assert_fails(
        &[
            "simulate",
            ssp.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ],
        &[
            "map.ssp",
            "connection hold -> b.hold: <ssc:BooleanMappingTransformation> is not supported",
        ],
    );
    assert!(!out.exists());
    // without the mapping the same system runs
    let plain = two_lags_ssp(
        dir.path(),
        "plain.ssp",
        [&hold("input"), "", &hold("parameter")],
        r#"<ssd:Connection startConnector="hold" endElement="b" endConnector="hold"/>"#,
        "",
    );
    let (ok, _, err) = harness(&[
        "simulate",
        plain.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
}

const K_DEGC_PA: &str = r#"<ssc:Unit name="K"><ssc:BaseUnit K="1"/></ssc:Unit><ssc:Unit name="degC"><ssc:BaseUnit K="1" offset="273.15"/></ssc:Unit><ssc:Unit name="Pa"><ssc:BaseUnit kg="1" m="-1" s="-2"/></ssc:Unit>"#;

fn real_in_unit(name: &str, kind: &str, unit: &str) -> String {
    format!(
        r#"<ssd:Connector name="{name}" kind="{kind}"><ssc:Real unit="{unit}"/></ssd:Connector>"#
    )
}

/// The rows of time, a.y and b.y.
type LagRows = (Vec<f64>, Vec<f64>, Vec<f64>);

/// `a.y` (connector in `from`) -> `b.u` (connector in `to`), with `attrs` on the connection and
/// `inner` inside it, simulated at 0.1 s steps: the rows of time, a.y and b.y.
fn run_lag_link(
    dir: &Path,
    name: &str,
    (from, to): (&str, &str),
    attrs: &str,
    inner: &str,
) -> Result<LagRows, String> {
    let link = format!(
        r#"<ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"{attrs}>{inner}</ssd:Connection>"#
    );
    let ssp = two_lags_ssp(
        dir,
        &format!("{name}.ssp"),
        [
            "",
            &real_in_unit("y", "output", from),
            &real_in_unit("u", "input", to),
        ],
        &link,
        K_DEGC_PA,
    );
    let out = dir.join(format!("{name}.csv"));
    let (ok, _, err) = harness(&[
        "simulate",
        ssp.to_str().unwrap(),
        "--step",
        "0.1",
        "-o",
        out.to_str().unwrap(),
    ]);
    if !ok {
        assert!(!out.exists());
        return Err(err);
    }
    let (names, rows) = read_csv(&out);
    Ok((
        col(&names, &rows, "time"),
        col(&names, &rows, "a.y"),
        col(&names, &rows, "b.y"),
    ))
}

/// b's response to what it sees of a's output, `seen(a.y)`, by hand: a (k = 300, u = 1) steps
/// first and b (k = 1) takes a's new output, as in the Gauss-Seidel test above (T = 1 s).
fn check_lag_link(rows: &LagRows, seen: impl Fn(f64) -> f64) {
    let (t, ya, yb) = rows;
    assert_eq!(t.len(), 21, "stop 2 s from the SSD, 0.1 s steps");
    let (mut a, mut b) = (0.0, 0.0);
    for k in 0..20 {
        let h = t[k + 1] - t[k];
        a = lag(a, 300.0, h);
        b = lag(b, seen(a), h);
        assert!(
            (ya[k + 1] - a).abs() < 1e-9 && (yb[k + 1] - b).abs() < 1e-9,
            "k = {k}: a.y = {} (want {a}), b.y = {} (want {b})",
            ya[k + 1],
            yb[k + 1]
        );
    }
}

/// SSP 1.0: a connection between connectors in K and degC converts (x K = x - 273.15 degC),
/// and a LinearTransformation then acts on the converted value (2 (x - 273.15) + 1); a system
/// input in degC reaches an input in K as x + 273.15 (20 degC: a.y = 300 * 293.15 (1 - e^-t)).
#[test]
fn a_connection_from_kelvin_to_celsius_converts() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rows = run_lag_link(d, "k2c", ("K", "degC"), "", "").unwrap();
    check_lag_link(&rows, |a| a - 273.15);
    let lin = r#"<ssc:LinearTransformation factor="2" offset="1"/>"#;
    let rows = run_lag_link(d, "k2c_lin", ("K", "degC"), "", lin).unwrap();
    check_lag_link(&rows, |a| 2.0 * (a - 273.15) + 1.0);
    // a system input in degC for a.u in K, from an input file
    let ssp = two_lags_ssp(
        d,
        "in.ssp",
        [
            &real_in_unit("T", "input", "degC"),
            &real_in_unit("u", "input", "K"),
            "",
        ],
        r#"<ssd:Connection startConnector="T" endElement="a" endConnector="u"/>"#,
        K_DEGC_PA,
    );
    let input = d.join("in.csv");
    std::fs::write(&input, "time,T\n0,20\n2,20\n").unwrap();
    let out = d.join("in.csv.out");
    let (ok, _, err) = harness(&[
        "simulate",
        ssp.to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
        "--step",
        "0.1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (names, rows) = read_csv(&out);
    for (t, y) in col(&names, &rows, "time")
        .iter()
        .zip(col(&names, &rows, "a.y"))
    {
        let want = 300.0 * 293.15 * (1.0 - (-t).exp());
        assert!(
            (y - want).abs() < 1e-9 * want.max(1.0),
            "t = {t}: {y}, want {want}"
        );
    }
}

/// Units of different dimensions are refused naming both ends and units, and nothing is
/// written; suppressUnitConversion="true" takes the values as they are, through the
/// LinearTransformation only (SSP 1.0: "performed instead of any unit conversions").
#[test]
fn a_kelvin_to_pascal_connection_is_refused_unless_unit_conversion_is_suppressed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let err = run_lag_link(d, "k2pa", ("K", "Pa"), "", "").unwrap_err();
    let last = err.trim().lines().last().unwrap_or_default();
    for n in [
        "k2pa.ssp",
        "connection a.y -> b.u: `a.y` is in `K` and `b.u` in `Pa`",
        "units of different dimensions (K and kg.m-1.s-2)",
    ] {
        assert!(
            last.starts_with("error: ") && last.contains(n),
            "`{n}` not in: {err}"
        );
    }
    let suppress = r#" suppressUnitConversion="true""#;
    let rows = run_lag_link(d, "k2pa_s", ("K", "Pa"), suppress, "").unwrap();
    check_lag_link(&rows, |a| a);
    let lin = r#"<ssc:LinearTransformation factor="0.5"/>"#;
    let rows = run_lag_link(d, "k2c_s", ("K", "degC"), suppress, lin).unwrap();
    check_lag_link(&rows, |a| 0.5 * a);
}
