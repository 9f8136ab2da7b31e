//! End-to-end tests: the FirstOrderLag example cdylib, packaged by `fmi2::package`, driven
//! through `fmi2::import`. Expectations come from the closed-form solution of
//! `dy/dt = (k*u - y)/T` and from the FMI 2.0 rules, not from the implementation.

use fmi2::abi::{Status, StatusKind};
use fmi2::import::{Error, Fmu, StepStatus};
use fmi2::package::{PackageSpec, build_fmu};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const VR_U: u32 = 1;
const VR_K: u32 = 2;
const VR_T: u32 = 3;
const VR_Y: u32 = 4;
const VR_Y_LIMIT: u32 = 5;
const VR_FAULT_TIME: u32 = 6;
const VR_STEPS: u32 = 0;
const VR_FAULT: u32 = 1;
const VR_HOLD: u32 = 0;
const VR_LABEL: u32 = 0;

fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The example cdylib cargo built next to this test binary (`cargo test` builds examples).
fn cdylib() -> PathBuf {
    let exe = std::env::current_exe().expect("test exe");
    let profile_dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("target/<profile>");
    let so = profile_dir.join("examples/libfirst_order_lag.so");
    assert!(
        so.is_file(),
        "{} is missing: run `cargo test -p fmi2` (which builds the examples) or `cargo build -p fmi2 --example first_order_lag`",
        so.display()
    );
    // `cargo test --test first_order_lag` alone does not rebuild examples: refuse a stale one.
    let built = std::fs::metadata(&so).and_then(|m| m.modified()).unwrap();
    let mut sources = vec![
        manifest_dir().join("examples/first_order_lag.rs"),
        manifest_dir().join("tests/data/FirstOrderLag.xml"),
    ];
    for e in std::fs::read_dir(manifest_dir().join("src")).unwrap() {
        sources.push(e.unwrap().path());
    }
    for src in sources.iter().filter(|p| p.is_file()) {
        let changed = std::fs::metadata(src).and_then(|m| m.modified()).unwrap();
        assert!(
            changed <= built,
            "{} is older than {}: run `cargo test -p fmi2` (all targets) to rebuild the example",
            so.display(),
            src.display()
        );
    }
    so
}

fn spec() -> PackageSpec {
    PackageSpec {
        model_description: manifest_dir().join("tests/data/FirstOrderLag.xml"),
        binary: cdylib(),
        resources: None,
        licenses: vec![],
        documentation: None,
    }
}

/// The packaged test FMU, built once per test process.
fn fmu_path() -> &'static Path {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    let (_, p) = DIR.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("FirstOrderLag.fmu");
        build_fmu(&spec(), &p).expect("package");
        (d, p)
    });
    p
}

fn analytic(k: f64, u: f64, t_const: f64, y0: f64, t: f64) -> f64 {
    k * u + (y0 - k * u) * (-t / t_const).exp()
}

fn initialized(fmu: &Fmu, name: &str, u: f64, stop: Option<f64>) -> fmi2::import::Instance {
    let mut inst = fmu.instantiate(name, false).unwrap();
    inst.setup_experiment(None, 0.0, stop).unwrap();
    // Inputs and parameters set in Instantiated, as fmpy does.
    inst.set_real(&[VR_U, VR_K, VR_T], &[u, 2.0, 0.5]).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst
}

/// Instantiated with `logging_on`, fmi2SetDebugLogging(`on`, `categories`) (its own trace, sent
/// before it takes effect, dropped), initialized: the instance and the log of the initialization.
fn initialized_logging(
    fmu: &Fmu,
    name: &str,
    logging_on: bool,
    on: bool,
    categories: &[&str],
) -> (fmi2::import::Instance, Vec<fmi2::import::LogMessage>) {
    let mut inst = fmu.instantiate(name, logging_on).unwrap();
    inst.set_debug_logging(on, categories).unwrap();
    inst.take_log();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let log = inst.take_log();
    (inst, log)
}

fn y(inst: &mut fmi2::import::Instance) -> f64 {
    let mut out = [0.0];
    inst.get_real(&[VR_Y], &mut out).unwrap();
    out[0]
}

fn call_error(e: &Error) -> (&'static str, Option<Status>, String) {
    match e {
        Error::Call {
            function,
            status,
            messages,
        } => (
            function,
            status.ok(),
            messages
                .iter()
                .map(|m| m.message.clone())
                .collect::<Vec<_>>()
                .join("\n"),
        ),
        other => panic!("expected a call error, got {other}"),
    }
}

#[test]
fn steps_match_the_analytic_solution() {
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let mut inst = initialized(&fmu, "a", 1.5, Some(5.0));
    let h = 0.1;
    for n in 0..50 {
        let t = n as f64 * h;
        assert_eq!(inst.do_step(t, h, true).unwrap(), StepStatus::Ok);
        let expect = analytic(2.0, 1.5, 0.5, 0.0, (n + 1) as f64 * h);
        assert!((y(&mut inst) - expect).abs() < 1e-9, "t={t}");
    }
    // An input change at t = 5 restarts the lag from y(5).
    let y5 = y(&mut inst);
    inst.set_real(&[VR_U], &[-1.0]).unwrap();
    let mut steps = [0];
    inst.get_integer(&[VR_STEPS], &mut steps).unwrap();
    assert_eq!(steps[0], 50);
    // stopTime 5 reached: one more step must be refused.
    let e = inst.do_step(5.0, h, true).unwrap_err();
    let (f, s, msg) = call_error(&e);
    assert_eq!((f, s), ("fmi2DoStep", Some(Status::Error)));
    assert!(msg.contains("past stopTime"), "{msg}");
    let _ = y5;
}

#[test]
fn variable_steps_and_input_changes_follow_the_exact_solution() {
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let mut inst = initialized(&fmu, "v", 1.0, None);
    // u = 1 on [0, 0.7), u = -3 on [0.7, 2.0); uneven steps.
    let mut t = 0.0;
    for h in [0.05, 0.15, 0.5] {
        inst.do_step(t, h, false).unwrap();
        t += h;
    }
    let y07 = analytic(2.0, 1.0, 0.5, 0.0, 0.7);
    assert!((y(&mut inst) - y07).abs() < 1e-9);
    inst.set_real(&[VR_U], &[-3.0]).unwrap();
    for h in [0.3, 1.0] {
        inst.do_step(t, h, false).unwrap();
        t += h;
    }
    let expect = analytic(2.0, -3.0, 0.5, y07, 2.0 - 0.7);
    assert!((y(&mut inst) - expect).abs() < 1e-9);
}

#[test]
fn fmu_state_restore_is_bit_identical() {
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let mut inst = initialized(&fmu, "s", 1.0, None);
    let h = 0.01;
    for n in 0..100 {
        inst.do_step(n as f64 * h, h, false).unwrap();
    }
    let saved = inst.get_fmu_state().unwrap();
    let run = |inst: &mut fmi2::import::Instance| -> Vec<u64> {
        (100..200)
            .map(|n| {
                if n == 150 {
                    inst.set_real(&[VR_U], &[0.25]).unwrap();
                }
                inst.do_step(n as f64 * h, h, false).unwrap();
                y(inst).to_bits()
            })
            .collect()
    };
    let first = run(&mut inst);
    inst.set_fmu_state(&saved).unwrap();
    let second = run(&mut inst);
    assert_eq!(first, second);
    // The restored state includes the input: u was 1.0 at the save point.
    inst.set_fmu_state(&saved).unwrap();
    let mut u = [0.0];
    inst.get_real(&[VR_U], &mut u).unwrap();
    assert_eq!(u[0], 1.0);
    inst.free_fmu_state(saved).unwrap();
}

#[test]
fn serialized_state_round_trips_and_rejects_tampering() {
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let mut a = initialized(&fmu, "ser-a", 1.0, None);
    for n in 0..7 {
        a.do_step(n as f64 * 0.1, 0.1, false).unwrap();
    }
    let s = a.get_fmu_state().unwrap();
    let bytes = a.serialize_fmu_state(&s).unwrap();
    assert_eq!(&bytes[..8], b"RSFMI2ST");
    a.do_step(0.7, 0.1, false).unwrap();
    let reference = y(&mut a);

    // Into another instance of the same FMU: continues exactly where `a` was.
    let mut b = fmu.instantiate("ser-b", false).unwrap();
    let s2 = b.deserialize_fmu_state(&bytes).unwrap();
    b.set_fmu_state(&s2).unwrap();
    assert_eq!(b.serialize_fmu_state(&s2).unwrap(), bytes);
    b.do_step(0.7, 0.1, false).unwrap();
    assert_eq!(y(&mut b).to_bits(), reference.to_bits());

    let reseal = |mut v: Vec<u8>| {
        let n = v.len() - 4;
        let crc = crc32fast::hash(&v[..n]);
        v[n..].copy_from_slice(&crc.to_le_bytes());
        v
    };
    let mut corrupt = bytes.clone();
    corrupt[30] ^= 0x40;
    let mut other_guid = bytes.clone();
    other_guid[10] ^= 1;
    let mut version = bytes.clone();
    version[8] = 99;
    // Bytes 14..18: the model's state layout version (FirstOrderLag declares 1).
    assert_eq!(&bytes[14..18], &1u32.to_le_bytes());
    let mut layout = bytes.clone();
    layout[14..18].copy_from_slice(&2u32.to_le_bytes());
    for (blob, expect) in [
        (corrupt, "CRC32"),
        (reseal(other_guid), "GUID"),
        (reseal(version), "format version"),
        (
            reseal(layout),
            "model state layout version 2, this build of the FMU has layout 1",
        ),
        (bytes[..bytes.len() - 9].to_vec(), "CRC32"),
        (b"not a state".to_vec(), "magic"),
    ] {
        let mut c = fmu.instantiate("ser-c", false).unwrap();
        let e = c.deserialize_fmu_state(&blob).unwrap_err();
        let (f, st, msg) = call_error(&e);
        assert_eq!((f, st), ("fmi2DeSerializeFMUstate", Some(Status::Error)));
        assert!(msg.contains(expect), "{msg}");
    }
}

#[test]
fn illegal_call_sequences_are_refused_and_harmless() {
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let mut inst = fmu.instantiate("ill", false).unwrap();
    let checks: Vec<(&str, Error)> = vec![
        ("fmi2DoStep", inst.do_step(0.0, 0.1, true).unwrap_err()),
        (
            "fmi2ExitInitializationMode",
            inst.exit_initialization_mode().unwrap_err(),
        ),
        ("fmi2Terminate", inst.terminate().unwrap_err()),
        (
            "fmi2GetReal",
            inst.get_real(&[VR_Y], &mut [0.0]).unwrap_err(),
        ),
    ];
    for (func, e) in checks {
        let (f, s, msg) = call_error(&e);
        assert_eq!((f, s), (func, Some(Status::Error)));
        // Errors are logged even with loggingOn = false.
        assert_eq!(msg, format!("{func}: Illegal call sequence."));
    }
    // None of that changed the state: the legal sequence still works.
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    let e = inst.setup_experiment(None, 0.0, None).unwrap_err();
    assert!(call_error(&e).2.contains("Illegal call sequence"));
    inst.exit_initialization_mode().unwrap();
    inst.do_step(0.0, 0.1, true).unwrap();
    // A communication point that does not match the FMU time.
    let e = inst.do_step(0.3, 0.1, true).unwrap_err();
    assert!(call_error(&e).2.contains("does not match the FMU time"));
}

#[test]
fn non_finite_reals_unknown_references_and_forbidden_sets_are_refused() {
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let mut inst = initialized(&fmu, "nan", 1.0, None);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut i = initialized(&fmu, "nan2", 1.0, None);
        let e = i.set_real(&[VR_K, VR_U], &[3.0, bad]).unwrap_err();
        let (f, s, msg) = call_error(&e);
        assert_eq!((f, s), ("fmi2SetReal", Some(Status::Error)));
        assert!(msg.contains("refusing") && msg.contains("\"u\""), "{msg}");
        // fmi2Error: the instance takes no further step (only Reset, SetFMUstate, ...).
        let e = i.do_step(0.0, 0.1, true).unwrap_err();
        assert!(call_error(&e).2.contains("Illegal call sequence"), "{e}");
    }
    let e = inst.get_real(&[99], &mut [0.0]).unwrap_err();
    assert!(call_error(&e).2.contains("unknown Real value reference 99"));
    let mut inst = initialized(&fmu, "fixed", 1.0, None);
    let e = inst.set_string(&[VR_LABEL], &["x"]).unwrap_err();
    assert!(call_error(&e).2.contains("cannot be set"), "{e}");
    let mut inst = initialized(&fmu, "out", 1.0, None);
    let e = inst.set_real(&[VR_Y], &[1.0]).unwrap_err();
    assert!(call_error(&e).2.contains("cannot be set"), "{e}");
    // The model's own validation reaches the importer too.
    let mut inst = initialized(&fmu, "neg-T", 1.0, None);
    let e = inst.set_real(&[VR_T], &[-1.0]).unwrap_err();
    assert!(call_error(&e).2.contains("must be > 0"), "{e}");
}

/// The message of a refused call, checked to be fmi2Error from `func`.
fn refused(r: Result<impl std::fmt::Debug, Error>, func: &str) -> String {
    let e = r.expect_err("the call must be refused");
    let (f, st, msg) = call_error(&e);
    assert_eq!((f, st), (func, Some(Status::Error)), "{msg}");
    assert!(!msg.is_empty(), "{func}: a refusal carries a log message");
    msg
}

#[test]
fn after_fmi2_error_only_reset_free_get_fmu_state_status_and_logging_are_accepted() {
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let mut inst = initialized(&fmu, "err", 1.0, None);
    inst.do_step(0.0, 0.1, true).unwrap();
    let saved = inst.get_fmu_state().unwrap();
    // A NaN input is refused with fmi2Error: the instance is now in the error state.
    refused(inst.set_real(&[VR_U], &[f64::NAN]), "fmi2SetReal");
    let illegal = |m: String| {
        assert!(
            m.contains("Illegal call sequence") && m.contains("returned fmi2Error"),
            "{m}"
        )
    };
    illegal(refused(inst.set_real(&[VR_U], &[1.0]), "fmi2SetReal"));
    illegal(refused(inst.do_step(0.1, 0.1, true), "fmi2DoStep"));
    illegal(refused(inst.terminate(), "fmi2Terminate"));
    illegal(refused(
        inst.enter_initialization_mode(),
        "fmi2EnterInitializationMode",
    ));
    // Allowed by the standard's state table in Error: the get functions (for debugging; y is
    // still the value after the step to 0.1)...
    let mut yv = [0.0];
    inst.get_real(&[VR_Y], &mut yv).unwrap();
    assert!((yv[0] - analytic(2.0, 1.0, 0.5, 0.0, 0.1)).abs() < 1e-9);
    let mut steps = [0];
    inst.get_integer(&[VR_STEPS], &mut steps).unwrap();
    assert_eq!(steps[0], 1);
    // ...the FMU-state functions: a state captured in Error restores the Error (it is no
    // checkpoint), one saved before it, serialized and deserialized in Error, is...
    let in_error = inst.get_fmu_state().unwrap();
    inst.set_fmu_state(&in_error).unwrap();
    illegal(refused(inst.do_step(0.1, 0.1, true), "fmi2DoStep"));
    inst.free_fmu_state(in_error).unwrap();
    let bytes = inst.serialize_fmu_state(&saved).unwrap();
    let restored = inst.deserialize_fmu_state(&bytes).unwrap();
    // ...the status and log functions...
    assert_eq!(
        inst.get_real_status(StatusKind::LastSuccessfulTime)
            .unwrap(),
        0.1
    );
    assert!(!inst.get_boolean_status(StatusKind::Terminated).unwrap());
    inst.set_debug_logging(false, &[]).unwrap();
    // ...and fmi2SetFMUstate, which brings the instance back to where it was saved, here
    // from the deserialized copy.
    inst.set_fmu_state(&restored).unwrap();
    inst.do_step(0.1, 0.1, true).unwrap();
    assert!((y(&mut inst) - analytic(2.0, 1.0, 0.5, 0.0, 0.2)).abs() < 1e-9);
    inst.free_fmu_state(saved).unwrap();
    inst.free_fmu_state(restored).unwrap();
    // fmi2Reset after fmi2Error (FMI 2.0.5) gives a fresh instance.
    refused(inst.do_step(0.5, 0.1, true), "fmi2DoStep");
    inst.reset().unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst.do_step(0.0, 0.1, true).unwrap();
    assert!((y(&mut inst) - analytic(2.0, 1.0, 0.5, 0.0, 0.1)).abs() < 1e-9);
}

#[test]
fn an_fmi2_error_before_initialization_allows_no_get() {
    // Nothing was computed yet, and a get would start the model from a refused setting.
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let mut inst = fmu.instantiate("early", false).unwrap();
    refused(inst.set_real(&[VR_T], &[-1.0]), "fmi2SetReal");
    let m = refused(inst.get_real(&[VR_Y], &mut [0.0]), "fmi2GetReal");
    assert!(m.contains("before initialization"), "{m}");
    refused(
        inst.enter_initialization_mode(),
        "fmi2EnterInitializationMode",
    );
    // The ways out stay open.
    let s = inst.get_fmu_state().unwrap();
    inst.free_fmu_state(s).unwrap();
    inst.reset().unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    inst.do_step(0.0, 0.1, true).unwrap();
}

#[test]
fn unsupported_optional_functions_return_error_and_leave_the_instance_working() {
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let mut inst = initialized(&fmu, "opt", 1.0, None);
    let unsupported = |m: String| assert!(m.contains("not supported"), "{m}");
    for n in 0..4 {
        let t = n as f64 * 0.1;
        match n {
            0 => unsupported(refused(
                inst.get_directional_derivative(&[VR_Y], &[VR_U], &[1.0], &mut [0.0]),
                "fmi2GetDirectionalDerivative",
            )),
            1 => unsupported(refused(
                inst.set_real_input_derivatives(&[VR_U], &[1], &[1.0]),
                "fmi2SetRealInputDerivatives",
            )),
            2 => unsupported(refused(
                inst.get_real_output_derivatives(&[VR_Y], &[1], &mut [0.0]),
                "fmi2GetRealOutputDerivatives",
            )),
            // Legal only while an asynchronous step is in progress, which never happens here.
            _ => assert!(
                refused(inst.cancel_step(), "fmi2CancelStep").contains("Illegal call sequence")
            ),
        }
        // Still stepping, reading and terminating normally afterwards.
        inst.do_step(t, 0.1, true).unwrap();
        let expect = analytic(2.0, 1.0, 0.5, 0.0, t + 0.1);
        assert!((y(&mut inst) - expect).abs() < 1e-9);
    }
    inst.terminate().unwrap();
}

#[test]
fn injected_warning_nan_error_and_fatal_reach_the_importer() {
    // Each case gets its own loaded FMU: fmi2Fatal ends all calls into the library.
    let run = |code: i32| {
        let fmu = Fmu::open_strict(fmu_path()).unwrap();
        let mut inst = fmu.instantiate("fault", false).unwrap();
        inst.setup_experiment(None, 0.0, None).unwrap();
        inst.set_integer(&[VR_FAULT], &[code]).unwrap();
        inst.set_real(&[VR_FAULT_TIME], &[0.2]).unwrap();
        inst.enter_initialization_mode().unwrap();
        inst.exit_initialization_mode().unwrap();
        for n in 0..2 {
            assert_eq!(
                inst.do_step(n as f64 * 0.1, 0.1, true).unwrap(),
                StepStatus::Ok
            );
            y(&mut inst);
        }
        let r = inst.do_step(0.2, 0.1, true);
        (fmu, inst, r)
    };
    // 3: fmi2Warning, with its message, even with loggingOn = false.
    let (_f, mut inst, r) = run(3);
    assert_eq!(r.unwrap(), StepStatus::Warning);
    let w = inst.take_warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    assert_eq!(
        (w[0].function, w[0].message.as_str()),
        (
            "fmi2DoStep",
            "fault injection: a warning, the step is computed"
        )
    );
    // 2: the step succeeds but the NaN output is refused, never handed out.
    let (_f, mut inst, r) = run(2);
    r.unwrap();
    let mut out = [0.0];
    let m = refused(inst.get_real(&[VR_Y], &mut out), "fmi2GetReal");
    assert!(m.contains("NaN") && m.contains("\"y\""), "{m}");
    assert_eq!(out[0], 0.0, "nothing written");
    // 5: fmi2Error with the model's message.
    let (_f, _inst, r) = run(5);
    let m = refused(r, "fmi2DoStep");
    assert!(m.contains("fault injection: error at t = 0.2"), "{m}");
    // 6: fmi2Fatal; the importer then refuses to call the FMU at all.
    let (_f, mut inst, r) = run(6);
    let e = r.unwrap_err();
    let (f, st, m) = call_error(&e);
    assert_eq!((f, st), ("fmi2DoStep", Some(Status::Fatal)));
    assert!(m.contains("fault injection: fatal"), "{m}");
    assert!(
        inst.get_real(&[VR_Y], &mut [0.0])
            .unwrap_err()
            .to_string()
            .contains("fmi2Fatal")
    );
}

#[test]
fn two_instances_are_independent() {
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let mut a = initialized(&fmu, "one", 1.0, None);
    let mut b = initialized(&fmu, "two", -4.0, None);
    for n in 0..20 {
        a.do_step(n as f64 * 0.05, 0.05, true).unwrap();
        if n % 2 == 0 {
            b.do_step(n as f64 / 2.0 * 0.1, 0.1, true).unwrap();
        }
    }
    assert!((y(&mut a) - analytic(2.0, 1.0, 0.5, 0.0, 1.0)).abs() < 1e-9);
    assert!((y(&mut b) - analytic(2.0, -4.0, 0.5, 0.0, 1.0)).abs() < 1e-9);
    // A second Fmu of the same file loads its own copy of the library.
    let fmu2 = Fmu::open(fmu_path()).unwrap();
    let mut c = initialized(&fmu2, "three", 0.5, None);
    c.do_step(0.0, 1.0, true).unwrap();
    assert!((y(&mut c) - analytic(2.0, 0.5, 0.5, 0.0, 1.0)).abs() < 1e-9);
}

#[test]
fn guid_mismatch_returns_null_with_a_message() {
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let e = fmu
        .instantiate_with_guid("g", false, Some("{00000000-0000-0000-0000-000000000000}"))
        .unwrap_err();
    let (f, _, msg) = call_error(&e);
    assert_eq!(f, "fmi2Instantiate");
    assert!(msg.contains("GUID mismatch"), "{msg}");
    let e = fmu.instantiate("", false).unwrap_err();
    assert!(call_error(&e).2.contains("instanceName"));
}

#[test]
fn logging_escapes_and_categories() {
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let mut inst = fmu.instantiate("log", true).unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let log = inst.take_log();
    // '%' survives the importer's printf formatting; '#' is written '##' per FMI 2.0.
    assert!(
        log.iter().any(
            |m| m.message == "initialized lag ##1: y = 0 (100% of start)"
                && m.category == "logEvents"
        ),
        "{log:?}"
    );
    // logFMICalls traces the calls when enabled.
    assert!(
        log.iter()
            .any(|m| m.category == "logFMICalls" && m.message == "fmi2ExitInitializationMode")
    );

    // Off for everything: info messages stop, errors still arrive.
    inst.set_debug_logging(false, &[]).unwrap();
    // The trace of the SetDebugLogging call itself was sent before logging went off.
    let before = inst.take_log();
    assert_eq!(
        before.last().map(|m| m.message.as_str()),
        Some("fmi2SetDebugLogging")
    );
    inst.do_step(0.0, 0.1, true).unwrap();
    assert!(inst.take_log().is_empty());
    // An undeclared category: fmi2Warning with a message (the importer sees Ok), state kept.
    inst.set_debug_logging(true, &["noSuchCategory", "logStatusWarning"])
        .unwrap();
    let log = inst.take_log();
    assert!(
        log.iter()
            .any(|m| m.status == Ok(Status::Warning) && m.message.contains("noSuchCategory")),
        "{log:?}"
    );
    inst.do_step(0.1, 0.1, true).unwrap();
    inst.set_debug_logging(false, &[]).unwrap();
    inst.take_log();

    // Only one category on.
    let (_quiet, log) = initialized_logging(&fmu, "log2", false, true, &["logEvents"]);
    assert_eq!(log.len(), 1, "{log:?}");
    assert_eq!(log[0].category, "logEvents");

    // fmi2SetDebugLogging(true, list) prints only the listed categories (FMI 2.0), even after
    // everything was on; (false, list) turns off the listed ones and keeps the rest.
    let (_some, log) = initialized_logging(&fmu, "log3", true, true, &["logEvents"]);
    assert!(
        !log.is_empty() && log.iter().all(|m| m.category == "logEvents"),
        "{log:?}"
    );
    let (mut most, log) = initialized_logging(&fmu, "log4", true, false, &["logFMICalls"]);
    assert!(log.iter().any(|m| m.category == "logEvents"), "{log:?}");
    assert!(log.iter().all(|m| m.category != "logFMICalls"), "{log:?}");
    // A list of undeclared names only changes nothing (a warning says so).
    let mut all = initialized(&fmu, "log5", 1.0, None);
    all.set_debug_logging(true, &[]).unwrap();
    all.set_debug_logging(true, &["noSuchCategory"]).unwrap();
    all.take_log();
    all.get_real(&[VR_Y], &mut [0.0]).unwrap();
    assert!(
        all.take_log().iter().any(|m| m.message == "fmi2GetReal"),
        "the trace stays on"
    );
    most.do_step(0.0, 0.1, true).unwrap();
    most.take_log();
    // logAll named in a list stands for every category.
    most.set_debug_logging(true, &["logAll"]).unwrap();
    most.do_step(0.1, 0.1, true).unwrap();
    let log = most.take_log();
    // One trace line per DoStep, with its arguments.
    let traced: Vec<_> = log
        .iter()
        .filter(|m| m.category == "logFMICalls" && m.message.starts_with("fmi2DoStep"))
        .collect();
    assert_eq!(traced.len(), 1, "{log:?}");
    assert_eq!(traced[0].message, "fmi2DoStep(tc=0.1, h=0.1)");
}

#[test]
fn discard_panic_reset_and_status_kinds() {
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let mut inst = initialized(&fmu, "d", 1.0, None);
    inst.do_step(0.0, 0.5, true).unwrap();
    // y(1.0) = 2(1 - e^-2) = 1.729..., beyond a limit of 1.5: discarded at t = 0.5.
    inst.set_real(&[VR_Y_LIMIT], &[1.5]).unwrap();
    let r = inst.do_step(0.5, 0.5, true).unwrap();
    assert_eq!(
        r,
        StepStatus::Discard {
            terminated: true,
            last_successful_time: 0.5
        }
    );
    let e = inst.get_status(StatusKind::DoStepStatus).unwrap_err();
    assert_eq!(e.status(), Some(Status::Discard));
    inst.terminate().unwrap();

    // A panic inside the model becomes fmi2Error; the process and the instance survive.
    let mut p = initialized(&fmu, "panic", 1.0, None);
    p.set_integer(&[VR_FAULT], &[1]).unwrap();
    let e = p.do_step(0.0, 0.1, true).unwrap_err();
    let (f, s, msg) = call_error(&e);
    assert_eq!((f, s), ("fmi2DoStep", Some(Status::Error)));
    assert!(
        msg.contains("panic") && msg.contains("fault injection"),
        "{msg}"
    );
    // fmi2Error: terminate is illegal, reset is the way back (FMI 2.0.5).
    assert!(p.terminate().is_err());
    p.reset().unwrap();
    p.setup_experiment(None, 0.0, None).unwrap();
    p.enter_initialization_mode().unwrap();
    p.exit_initialization_mode().unwrap();
    let mut fault = [9];
    p.get_integer(&[VR_FAULT], &mut fault).unwrap();
    assert_eq!(fault[0], 0, "reset restores start values");
    p.do_step(0.0, 0.1, true).unwrap();
    assert!((y(&mut p) - analytic(2.0, 1.0, 0.5, 0.0, 0.1)).abs() < 1e-9);
    // The independent variable `time` (vr 0) is the runtime's clock.
    let mut t = [f64::NAN];
    p.get_real(&[0], &mut t).unwrap();
    assert_eq!(t[0], 0.1);
    let mut hold = [true];
    p.get_boolean(&[VR_HOLD], &mut hold).unwrap();
    assert!(!hold[0]);
    assert_eq!(p.get_string(&[VR_LABEL]).unwrap(), vec!["lag".to_string()]);
    assert!(!p.get_boolean_status(StatusKind::Terminated).unwrap());
    assert_eq!(
        p.get_real_status(StatusKind::LastSuccessfulTime).unwrap(),
        0.1
    );
    // Unsupported functions say so.
    let e = p
        .get_directional_derivative(&[VR_Y], &[VR_U], &[1.0], &mut [0.0])
        .unwrap_err();
    assert!(call_error(&e).2.contains("not supported"));
}

// ---- importer refusals -------------------------------------------------------------------

/// The good FMU's entries.
fn entries() -> Vec<(String, Vec<u8>)> {
    let mut z = zip::ZipArchive::new(std::fs::File::open(fmu_path()).unwrap()).unwrap();
    (0..z.len())
        .map(|i| {
            let mut f = z.by_index(i).unwrap();
            let mut v = Vec::new();
            f.read_to_end(&mut v).unwrap();
            (f.name().unwrap().to_string(), v)
        })
        .collect()
}

fn write_zip(path: &Path, files: &[(String, Vec<u8>)], symlink: Option<(&str, &str)>) {
    let mut z = zip::ZipWriter::new(std::fs::File::create(path).unwrap());
    let o = zip::write::SimpleFileOptions::default();
    for (n, d) in files {
        z.start_file(n.as_str(), o).unwrap();
        z.write_all(d).unwrap();
    }
    if let Some((name, target)) = symlink {
        z.add_symlink(name, target, o).unwrap();
    }
    z.finish().unwrap();
}

fn open_err(files: &[(String, Vec<u8>)], symlink: Option<(&str, &str)>) -> String {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("bad.fmu");
    write_zip(&p, files, symlink);
    match Fmu::open(&p) {
        Ok(_) => panic!("a bad FMU was accepted"),
        Err(e) => {
            let msg = e.to_string();
            assert!(!msg.contains('\n'), "one line: {msg}");
            assert!(matches!(e, Error::Open(_)));
            msg
        }
    }
}

fn replace_md(f: impl Fn(&str) -> String) -> Vec<(String, Vec<u8>)> {
    entries()
        .into_iter()
        .map(|(n, d)| {
            if n == "modelDescription.xml" {
                let x = f(std::str::from_utf8(&d).unwrap());
                (n, x.into_bytes())
            } else {
                (n, d)
            }
        })
        .collect()
}

#[test]
fn hostile_paths_are_refused_and_nothing_is_written_outside() {
    let tmp = std::env::temp_dir();
    let tag = format!("fmi2-escape-{}", std::process::id());
    let mut files = entries();
    files.push((format!("../{tag}-dotdot.txt"), b"x".to_vec()));
    let msg = open_err(&files, None);
    assert!(
        msg.contains("'..'") && msg.contains("refusing to unpack"),
        "{msg}"
    );

    let mut files = entries();
    files.push((format!("resources/../../{tag}-nested.txt"), b"x".to_vec()));
    assert!(open_err(&files, None).contains("'..'"));

    let abs = tmp.join(format!("{tag}-abs.txt"));
    let mut files = entries();
    files.push((abs.display().to_string(), b"x".to_vec()));
    assert!(open_err(&files, None).contains("absolute path"));

    let msg = open_err(&entries(), Some(("resources/link", "/etc/passwd")));
    assert!(msg.contains("symbolic link"), "{msg}");

    for name in ["dotdot", "nested", "abs"] {
        let p = tmp.join(format!("{tag}-{name}.txt"));
        assert!(!p.exists(), "{} was written", p.display());
        assert!(
            !tmp.parent()
                .unwrap_or(&tmp)
                .join(format!("{tag}-{name}.txt"))
                .exists()
        );
    }
}

#[test]
fn broken_fmus_get_one_clear_line() {
    let no_md: Vec<_> = entries()
        .into_iter()
        .filter(|(n, _)| n != "modelDescription.xml")
        .collect();
    assert!(open_err(&no_md, None).ends_with("no modelDescription.xml at the archive root"));

    let no_bin: Vec<_> = entries()
        .into_iter()
        .filter(|(n, _)| !n.starts_with("binaries/"))
        .collect();
    assert!(open_err(&no_bin, None).contains("binaries/linux64/FirstOrderLag.so is missing"));

    let v3 = replace_md(|x| x.replace("fmiVersion=\"2.0\"", "fmiVersion=\"3.0\""));
    let msg = open_err(&v3, None);
    assert!(
        msg.contains("fmiVersion is \"3.0\"") && msg.contains("only FMI 2.0"),
        "{msg}"
    );

    // A binary the dynamic loader refuses: the message carries the loader's own reason.
    let not_elf: Vec<_> = entries()
        .into_iter()
        .map(|(n, d)| {
            if n.ends_with(".so") {
                (n, b"not an ELF file".to_vec())
            } else {
                (n, d)
            }
        })
        .collect();
    let msg = open_err(&not_elf, None);
    assert!(
        msg.contains("cannot load binaries/linux64/FirstOrderLag.so")
            && (msg.contains("ELF") || msg.contains("too short")),
        "{msg}"
    );

    let bad_xml = replace_md(|x| x.replace("</ModelVariables>", "</ModelVariable>"));
    assert!(open_err(&bad_xml, None).contains("malformed modelDescription.xml"));

    // A finer rule broken: open() tolerates and reports it, open_strict() refuses.
    let rule = replace_md(|x| {
        x.replace(
            "<Unknown index=\"5\" dependencies=\"\"/>",
            "<Unknown index=\"5\" dependencies=\"3 2\"/>",
        )
    });
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("rule.fmu");
    write_zip(&p, &rule, None);
    let lenient = Fmu::open(&p).unwrap();
    assert_eq!(lenient.problems().len(), 1, "{:?}", lenient.problems());
    assert!(lenient.problems()[0].contains("strictly ascending"));
    let msg = Fmu::open_strict(&p).unwrap_err().to_string();
    assert!(
        msg.contains("breaks 1 FMI 2.0 rule(s)") && msg.contains("strictly ascending"),
        "{msg}"
    );
    assert!(Fmu::open(fmu_path()).unwrap().problems().is_empty());

    // A binary without fmi2CancelStep: rename the dynamic symbol (same length).
    let missing: Vec<_> = entries()
        .into_iter()
        .map(|(n, d)| {
            if n.ends_with(".so") {
                (
                    n,
                    replace_bytes(&d, b"fmi2CancelStep\0", b"fmi2CancelStap\0"),
                )
            } else {
                (n, d)
            }
        })
        .collect();
    let msg = open_err(&missing, None);
    assert!(
        msg.ends_with("does not export the required function fmi2CancelStep"),
        "{msg}"
    );
}

fn replace_bytes(hay: &[u8], from: &[u8], to: &[u8]) -> Vec<u8> {
    let mut out = hay.to_vec();
    let mut i = 0;
    let mut n = 0;
    while i + from.len() <= out.len() {
        if &out[i..i + from.len()] == from {
            out[i..i + from.len()].copy_from_slice(to);
            n += 1;
            i += from.len();
        } else {
            i += 1;
        }
    }
    assert!(n > 0, "symbol not found in the binary");
    out
}

#[test]
fn packaging_is_reproducible_and_well_formed() {
    let d = tempfile::tempdir().unwrap();
    let res = d.path().join("res");
    std::fs::create_dir_all(res.join("sub")).unwrap();
    std::fs::write(res.join("b.txt"), "b").unwrap();
    std::fs::write(res.join("sub/a.csv"), "1,2").unwrap();
    let doc = d.path().join("doc");
    std::fs::create_dir_all(doc.join("img")).unwrap();
    std::fs::write(doc.join("overview.html"), "<p>how</p>").unwrap();
    std::fs::write(doc.join("img/x.svg"), "<svg/>").unwrap();
    let mut s = spec();
    s.resources = Some(res);
    s.licenses = vec![("model-LICENSE.txt".into(), "MIT".into())];
    s.documentation = Some(doc.clone());
    let (p1, p2) = (d.path().join("1.fmu"), d.path().join("2.fmu"));
    build_fmu(&s, &p1).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1100));
    build_fmu(&s, &p2).unwrap();
    assert_eq!(std::fs::read(&p1).unwrap(), std::fs::read(&p2).unwrap());

    let mut z = zip::ZipArchive::new(std::fs::File::open(&p1).unwrap()).unwrap();
    let names: Vec<String> = (0..z.len())
        .map(|i| z.by_index(i).unwrap().name().unwrap().to_string())
        .collect();
    let mut sorted = names.clone();
    sorted.sort();
    assert_eq!(names, sorted);
    assert_eq!(
        names,
        [
            "binaries/linux64/FirstOrderLag.so",
            "documentation/img/x.svg",
            "documentation/index.html",
            "documentation/licenses/fmi2-headers-BSD-2-Clause.txt",
            "documentation/licenses/model-LICENSE.txt",
            "documentation/overview.html",
            "modelDescription.xml",
            "resources/b.txt",
            "resources/sub/a.csv",
        ]
    );
    for i in 0..z.len() {
        let f = z.by_index(i).unwrap();
        assert_eq!(f.compression(), zip::CompressionMethod::Deflated);
        assert!(f.version_needed() <= 20, "no ZIP64");
    }
    // The generated entry page lists every variable of the modelDescription with its unit and
    // links the hand-written page.
    let index = {
        use std::io::Read;
        let mut t = String::new();
        z.by_name("documentation/index.html")
            .unwrap()
            .read_to_string(&mut t)
            .unwrap();
        t
    };
    let md = fmi2::model_description::ModelDescription::parse(
        &std::fs::read_to_string(manifest_dir().join("tests/data/FirstOrderLag.xml")).unwrap(),
    )
    .unwrap();
    for v in &md.model_variables.variables {
        assert!(
            index.contains(&format!("<td><code>{}</code></td>", v.name)),
            "{} missing from index.html",
            v.name
        );
    }
    assert!(index.contains("<a href=\"overview.html\">overview.html</a>"));
    assert!(
        !index.contains("img/x.svg"),
        "only top-level pages are linked"
    );
    // A page named like the generated one is refused.
    std::fs::write(doc.join("index.html"), "mine").unwrap();
    let e = build_fmu(&s, &d.path().join("3.fmu")).unwrap_err();
    assert!(e.contains("written by the packager"), "{e}");
    std::fs::remove_file(doc.join("index.html")).unwrap();

    // The resources arrive where fmuResourceLocation points.
    let fmu = Fmu::open(&p1).unwrap();
    let dir = url::Url::parse(fmu.resource_uri())
        .unwrap()
        .to_file_path()
        .unwrap();
    assert_eq!(
        std::fs::read_to_string(dir.join("sub/a.csv")).unwrap(),
        "1,2"
    );

    // A build that fails leaves no file behind.
    let mut bad = spec();
    bad.binary = manifest_dir().join("Cargo.toml");
    let out = d.path().join("bad.fmu");
    assert!(build_fmu(&bad, &out).unwrap_err().contains("not an ELF"));
    assert!(!out.exists());
}

#[test]
fn instances_on_many_threads_share_one_fmu_safely() {
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..4)
            .map(|i| {
                let fmu = &fmu;
                s.spawn(move || {
                    let u = i as f64 - 1.5;
                    let mut inst = initialized(fmu, &format!("thread-{i}"), u, None);
                    for n in 0..1000 {
                        inst.do_step(n as f64 * 1e-3, 1e-3, true).unwrap();
                    }
                    (u, y(&mut inst))
                })
            })
            .collect();
        for h in handles {
            let (u, y) = h.join().unwrap();
            assert!((y - analytic(2.0, u, 0.5, 0.0, 1.0)).abs() < 1e-9, "u={u}");
        }
    });
}

#[test]
fn dropping_an_fmu_while_a_thread_that_ran_it_lives_on_is_safe() {
    // The worker steps the FMU (the model keeps a thread-local buffer with a destructor inside
    // its library), drops its instance, then waits until the last `Fmu` is gone before it exits
    // and runs its thread-local destructors.
    let (dropped_tx, dropped_rx) = std::sync::mpsc::channel::<()>();
    let (stepped_tx, stepped_rx) = std::sync::mpsc::channel::<()>();
    let fmu = Fmu::open_strict(fmu_path()).unwrap();
    let inst = initialized(&fmu, "tls", 1.0, None);
    let worker = std::thread::spawn(move || {
        let mut i = inst;
        i.do_step(0.0, 0.1, true).unwrap();
        drop(i);
        stepped_tx.send(()).unwrap();
        dropped_rx.recv().unwrap();
    });
    stepped_rx.recv().unwrap();
    drop(fmu);
    dropped_tx.send(()).unwrap();
    assert!(worker.join().is_ok(), "the worker thread must exit cleanly");
}
