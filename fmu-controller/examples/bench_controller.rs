//! Speed figures of the controller's domain code:
//! `cargo run --release -p fmu-controller --example bench_controller`.
//! Prints the cost of one controller sample (C1, C2), one learning update of a 1200-sample trial
//! (BSN, LPF, the quadratic and C6's index-optimal ILC on the committed closed-loop model) and
//! one memory file store + load.

use fmu_controller::bspline::BSplineNetwork;
use fmu_controller::feedback::{ControllerKind, Feedback};
use fmu_controller::ilc::{ClosedLoopModel, LiftedModel, NormOptimal};
use fmu_controller::lffc::{LearningFilter, LearningLaw};
use fmu_controller::lowpass::ZeroPhaseLowPass;
use fmu_controller::memory::{self, LearningMemory, LearningSetup};
use fmu_controller::operating_point::{InputLimits, NOMINAL_INPUTS};
use fmu_controller::tuning::{IDENTIFIED_MODELS, default_tuning};
use std::hint::black_box;
use std::time::Instant;

fn per_call(label: &str, unit_count: u64, mut f: impl FnMut()) {
    f();
    let mut reps = 1u64;
    loop {
        let t = Instant::now();
        for _ in 0..reps {
            f();
        }
        let dt = t.elapsed().as_secs_f64();
        if dt > 0.3 {
            let each = dt / (reps * unit_count) as f64;
            println!("{label:<44} {:>12.1} ns  ({reps} runs)", each * 1e9);
            return;
        }
        reps *= 2;
    }
}

fn main() {
    let t = default_tuning(&IDENTIFIED_MODELS).unwrap();
    let limits = InputLimits::default();
    for (kind, gains) in [(ControllerKind::C1, t.c1), (ControllerKind::C2, t.c2)] {
        let mut fb = Feedback::new(kind, gains, t.c2_decoupler, 1.0, limits).unwrap();
        let mut k = 0u64;
        per_call(&format!("controller sample {kind:?}"), 1, || {
            k += 1;
            let y = [
                250.55 + 1e-3 * (k % 17) as f64,
                14.7 - 1e-2 * (k % 13) as f64,
            ];
            black_box(fb.step([250.55, 14.7], black_box(y), NOMINAL_INPUTS));
        });
    }
    let n = 1200;
    let u_c = [
        (0..n).map(|k| (k as f64 / 37.0).sin()).collect::<Vec<_>>(),
        (0..n).map(|k| (k as f64 / 23.0).cos()).collect::<Vec<_>>(),
    ];
    let u_f = [vec![0.0; n], vec![0.0; n]];
    for (label, filter) in [
        (
            "learning update 1200 samples, BSN m=9",
            LearningFilter::Bsn(BSplineNetwork::new(9, 2).unwrap()),
        ),
        (
            "learning update 1200 samples, LPF tau=20 s",
            LearningFilter::Lpf(ZeroPhaseLowPass::new(20.0, 1.0).unwrap()),
        ),
    ] {
        let law = LearningLaw::new(filter, [0.1, 0.1]).unwrap();
        per_call(label, 1, || {
            black_box(
                law.next_feedforward(&u_f, &u_c, NOMINAL_INPUTS, &limits)
                    .unwrap(),
            );
        });
    }
    // The quadratic norm-optimal update (lffc 3) on the committed closed-loop model, planning
    // included (as the FMU does it at fmi2Terminate), on an error shaped like the loop's own
    // responses.
    let path = format!(
        "{}/resources/{}",
        env!("CARGO_MANIFEST_DIR"),
        fmu_controller::fmu::MODEL_RESOURCE
    );
    let model = ClosedLoopModel::from_json(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let e = [model.step[0][0].clone(), model.step[1][1].clone()];
    let u0 = [vec![0.0; n], vec![0.0; n]];
    per_call(
        "quadratic norm-optimal ILC update 1200 samples (lffc 3)",
        1,
        || {
            let ilc =
                NormOptimal::new(&model, fmu_controller::fmu::DEFAULT_ILC_WEIGHTS, n, 1.0).unwrap();
            black_box(
                ilc.next_feedforward(&u0, &e, NOMINAL_INPUTS, &limits)
                    .unwrap(),
            );
        },
    );
    // C6's index-optimal update on the same model, from C1's recorded standard trial: what
    // the FMU computes at the end of trial 1 (its CG iterations depend on the trial's errors).
    let trial = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../tests/data/controller/c1_standard_trial.csv"
    );
    let (e1, v1) =
        fmu_controller::ilc::parse_trial_csv(&std::fs::read_to_string(trial).unwrap()).unwrap();
    let reference = fmu_controller::ilc::trial_indices(&e1, &v1, 1.0);
    per_call("index-optimal ILC update 1200 samples (C6)", 1, || {
        let ilc = LiftedModel::new(&model, n, 1.0).unwrap();
        black_box(
            ilc.next_feedforward_index(
                &u0,
                &v1,
                &e1,
                &reference,
                fmu_controller::fmu::DEFAULT_ILC_PROX,
                fmu_controller::fmu::DEFAULT_ILC_INDEX_Q_TSEC,
                NOMINAL_INPUTS,
                &limits,
            )
            .unwrap(),
        );
    });
    let setup = LearningSetup {
        ts: 1.0,
        samples: n as u32,
        controller: ControllerKind::C1,
        law: LearningLaw::new(
            LearningFilter::Bsn(BSplineNetwork::new(9, 2).unwrap()),
            [0.1, 0.1],
        )
        .unwrap(),
        nominal: NOMINAL_INPUTS,
    };
    let mem = LearningMemory::first(setup.clone())
        .learn(u_c.clone(), &limits)
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("memory.bin");
    per_call("memory file store (fsync) + load, 1200 samples", 1, || {
        memory::store(&path, &mem).unwrap();
        black_box(memory::load(&path, &setup).unwrap());
    });
    println!(
        "memory file size                              {:>12} bytes",
        std::fs::metadata(&path).unwrap().len()
    );
}
