//! Helpers shared by the harness's integration tests (each test file uses a subset).
#![allow(dead_code)]

use std::path::Path;
use std::process::Command;

use harness::pid2018::{Fmus, Loop};

/// The packaged plant and controller FMUs (scripts/build-fmus.sh makes them).
pub fn fmus() -> Fmus {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let f = Fmus {
        plant: root.join("target/fmu/RefrigerationPlant.fmu"),
        controller: root.join("target/fmu/PidLffcController.fmu"),
    };
    for p in [&f.plant, &f.controller] {
        assert!(
            p.exists(),
            "{} is missing: run scripts/build-fmus.sh first",
            p.display()
        );
    }
    f
}

/// Run FMU work on a thread that ends before the FMUs are dropped: a thread that ran code of a
/// Rust FMU and outlives the unloading of its library crashes in its thread-local destructors
/// (the importer unloads with dlclose).
pub fn with_loop(f: impl FnOnce(&Loop) + Send) {
    let lp = Loop::open(&fmus()).unwrap();
    std::thread::scope(|s| s.spawn(|| f(&lp)).join().unwrap());
    drop(lp);
}

/// Run the harness binary: (success, stdout, stderr).
pub fn harness<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_harness"))
        .args(args)
        .output()
        .expect("run harness");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).to_string(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// `harness ssp-pack --pid2018 -o ssp` on the packaged FMUs, with `--param` for each of
/// `params`: (success, stdout, stderr).
#[allow(dead_code)]
pub fn pack_pid2018(ssp: &std::path::Path, params: &[&str]) -> (bool, String, String) {
    let f = fmus();
    let mut a: Vec<&std::ffi::OsStr> = vec![
        "ssp-pack".as_ref(),
        "--pid2018".as_ref(),
        "-o".as_ref(),
        ssp.as_os_str(),
        "--plant".as_ref(),
        f.plant.as_os_str(),
        "--controller".as_ref(),
        f.controller.as_os_str(),
    ];
    for p in params {
        a.push("--param".as_ref());
        a.push(p.as_ref());
    }
    harness(&a)
}
