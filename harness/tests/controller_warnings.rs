//! The controller FMU's warnings through the master and the importer (they were master unit
//! tests; the master itself knows no FMU).

use std::path::{Path, PathBuf};

use harness::cosim::Options;
use harness::cosim::system;

fn packaged(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../target/fmu/{name}.fmu"))
}

/// The controller logs "trial stopped after k of n samples" (status Warning) at fmi2Terminate
/// when a learning trial ends early; before, the master dropped it.
#[test]
fn the_controllers_early_stop_warning_reaches_the_run_result() {
    let mut loaded = system::load_fmu(&packaged("PidLffcController"), None).unwrap();
    loaded.master.set_text("lffc", "2").unwrap();
    loaded.master.set_text("trial_length", "200").unwrap();
    let r = loaded
        .master
        .run(&Options {
            stop: 100.0,
            step: 1.0,
            print_warnings: false,
            ..Default::default()
        })
        .unwrap();
    assert_eq!(r.warnings.len(), 1, "{:?}", r.warnings);
    let w = &r.warnings[0];
    assert_eq!(
        (w.unit.as_str(), w.call, w.time),
        ("PidLffcController", "fmi2Terminate", 100.0)
    );
    assert!(
        w.message.contains("stopped after 100 of 200 samples"),
        "{}",
        w.message
    );
}

/// With logging off the early-stop message is not sent, but fmi2Terminate still returns
/// fmi2Warning, so the importer still sees a warning.
#[test]
fn a_warning_at_terminate_is_the_calls_status_even_with_logging_off() {
    let fmu = fmi2::import::Fmu::open(packaged("PidLffcController")).unwrap();
    let mut inst = fmu.instantiate("ctl", false).unwrap();
    let vr = |n: &str| fmu.model_description().variable(n).unwrap().value_reference;
    inst.set_integer(&[vr("lffc")], &[2]).unwrap();
    inst.set_real(&[vr("trial_length")], &[200.0]).unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    for k in 0..10 {
        inst.do_step(k as f64, 1.0, true).unwrap();
    }
    assert!(inst.take_warnings().is_empty());
    inst.terminate().unwrap();
    let w = inst.take_warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    assert_eq!(w[0].function, "fmi2Terminate");
    // The FMU logs the warning's reason whatever loggingOn says (the call returns fmi2Warning).
    assert_eq!(
        w[0].message,
        "trial stopped after 10 of 200 samples: learning memory not updated"
    );
}

/// fmi2Reset after a completed learning trial without fmi2Terminate stores nothing: the
/// controller says so, and the call returns fmi2Warning (FMI 2.0.5 makes Terminate optional).
#[test]
fn reset_after_a_completed_trial_without_terminate_warns_that_nothing_was_stored() {
    let dir = tempfile::tempdir().unwrap();
    let memory = dir.path().join("memory.bin");
    let fmu = fmi2::import::Fmu::open(packaged("PidLffcController")).unwrap();
    let mut inst = fmu.instantiate("ctl", false).unwrap();
    let vr = |n: &str| fmu.model_description().variable(n).unwrap().value_reference;
    inst.set_integer(&[vr("lffc")], &[2]).unwrap();
    inst.set_real(&[vr("trial_length")], &[20.0]).unwrap();
    inst.set_string(&[vr("memory_file")], &[memory.to_str().unwrap()])
        .unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    for k in 0..20 {
        inst.do_step(k as f64, 1.0, true).unwrap();
    }
    assert!(inst.take_warnings().is_empty());
    inst.reset().unwrap();
    let w = inst.take_warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    assert_eq!(w[0].function, "fmi2Reset");
    assert!(
        w[0].message.contains("fmi2Terminate was not called"),
        "{}",
        w[0].message
    );
    assert!(!memory.exists(), "nothing stored");
}
