//! Wall time of the plant's integration over 1200 s with 1 s communication steps.
//!
//! Open loop (default): the standard scenario's disturbances (`Tc_sec_in`, `Te_sec_in` of
//! `scenarios/standard.csv`, or of `--scenario FILE`), nominal inputs. With `--replay FILE` the
//! same scenario, but Av and N
//! each second from a recorded closed-loop run (a harness CSV with the columns `controller.Av`
//! and `controller.N`, one row per second), so the inputs jump at every communication point.
//! Prints wall time, RHS evaluations, steps, rejected steps, Jacobians (full and single
//! columns), steps per communication step and the final outputs.
//!
//! Options: the tolerance (default the parameter's, 1e-6); `--repeat K` runs the 1200 s K times
//! from the same initial plant and reports the fastest and the median wall time (the counters
//! are the same each time), for timing on a loaded machine; `--check` also runs at a 1e-4 times
//! tighter tolerance and prints the largest deviation of Tsec_evap_out and TSH from it over the
//! 1200 s (the accuracy actually reached).
//!
//! `cargo run --release -p fmu-plant --example plant_bench -- [--scenario FILE] [--replay FILE]
//! [--repeat K] [--check] [TOL]`
use std::time::Instant;

use fmu_plant::params::{Inputs, Params, T_ZERO_CELSIUS};
use fmu_plant::plant::Plant;

/// The named columns of a CSV with a header line (quoted names allowed), one row per line.
fn read_columns<const K: usize>(path: &str, names: [&str; K]) -> Vec<[f64; K]> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut lines = text.lines();
    let head: Vec<&str> = lines
        .next()
        .expect("header line")
        .split(',')
        .map(|s| s.trim().trim_matches('"'))
        .collect();
    let at = names.map(|name| {
        head.iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("{path}: no column {name}"))
    });
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|v| v.trim().parse().expect("number"))
                .collect();
            at.map(|i| v[i])
        })
        .collect()
}

/// Av and N per second from a harness CSV.
fn read_replay(path: &str) -> Vec<(f64, f64)> {
    read_columns(path, ["controller.Av", "controller.N"])
        .into_iter()
        .map(|[a, n]| (a, n))
        .collect()
}

/// The scenario's disturbances: rows of (t, Tc_sec_in, Te_sec_in), °C.
type Disturbances = Vec<(f64, f64, f64)>;

/// `Tc_sec_in` and `Te_sec_in` of a scenario CSV (the harness's format: a `time` column, steps
/// as two rows at the same time).
fn read_disturbances(path: &str) -> Disturbances {
    read_columns(path, ["time", "Tc_sec_in", "Te_sec_in"])
        .into_iter()
        .map(|[t, c, e]| (t, c, e))
        .collect()
}

/// The disturbances in force over a step from `t`: the last row at or before it (after a step at
/// `t`, as the harness applies it); the scenario holds piecewise-constant values.
fn disturbances_at(d: &Disturbances, t: f64) -> (f64, f64) {
    let row = d.iter().rev().find(|r| r.0 <= t).unwrap_or(&d[0]);
    (row.1, row.2)
}

/// The inputs of communication step k: the scenario's disturbances, and the replayed Av, N.
fn set_inputs(plant: &mut Plant, k: usize, d: &Disturbances, replay: Option<&[(f64, f64)]>) {
    let (tc, te) = disturbances_at(d, k as f64);
    plant.inputs.tc_sec_in = tc + T_ZERO_CELSIUS;
    plant.inputs.te_sec_in = te + T_ZERO_CELSIUS;
    // A harness row at t_k holds the command sampled at t_(k-1): the one applied over
    // [t_(k-1), t_k). So step k (over [t_k, t_(k+1))) takes row k + 1.
    if let Some(r) = replay {
        (plant.inputs.av, plant.inputs.n) = r[(k + 1).min(r.len() - 1)];
    }
}

/// 1200 communication steps from `plant`; how many took 0, 1, ..., 7+ internal steps.
fn run(plant: &mut Plant, d: &Disturbances, replay: Option<&[(f64, f64)]>) -> [u32; 8] {
    let mut per_step = [0u32; 8];
    for k in 0..1200 {
        set_inputs(plant, k, d, replay);
        let steps = plant.stats.steps;
        plant.step(1.0).expect("scenario step");
        per_step[((plant.stats.steps - steps) as usize).min(7)] += 1;
    }
    per_step
}

/// Like `run`, reading the outputs after each step (not timed).
fn run_recorded(
    plant: &mut Plant,
    d: &Disturbances,
    replay: Option<&[(f64, f64)]>,
) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(1200);
    for k in 0..1200 {
        set_inputs(plant, k, d, replay);
        plant.step(1.0).expect("scenario step");
        let o = plant.outputs().expect("outputs");
        out.push((o.tsec_evap_out, o.tsh));
    }
    out
}

fn main() {
    let mut params = Params::nominal();
    let mut replay = None;
    let mut repeat = 1usize;
    let mut check = false;
    let mut scenario =
        concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/standard.csv").to_string();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--scenario" {
            scenario = args.next().expect("--scenario FILE");
        } else if a == "--replay" {
            replay = Some(read_replay(&args.next().expect("--replay FILE")));
        } else if a == "--repeat" {
            repeat = args
                .next()
                .and_then(|k| k.parse::<usize>().ok())
                .expect("--repeat K")
                .max(1);
        } else if a == "--check" {
            check = true;
        } else if let Ok(t) = a.parse() {
            params.numerics.tol = t;
        } else {
            panic!("unknown argument {a}");
        }
    }
    if let Some(r) = &replay {
        assert!(
            r.len() >= 1200,
            "replay file has {} rows, needs 1200",
            r.len()
        );
    }
    let replay = replay.as_deref();
    let d = read_disturbances(&scenario);
    let mut plant = Plant::new(params, Inputs::nominal());
    let t0 = Instant::now();
    plant.initialize().expect("steady state");
    let t_init = t0.elapsed();
    let start = plant.clone();
    let mut walls = Vec::new();
    let mut per_step = [0u32; 8];
    for _ in 0..repeat {
        plant = start.clone();
        let t1 = Instant::now();
        per_step = run(&mut plant, &d, replay);
        walls.push(t1.elapsed().as_secs_f64() * 1e3);
    }
    walls.sort_by(f64::total_cmp);
    let s0 = start.stats;
    let s = plant.stats;
    let o = plant.outputs().expect("outputs");
    let what = if replay.is_some() {
        "closed-loop replay"
    } else {
        "open-loop scenario"
    };
    println!("tolerance            {:e}", plant.params.numerics.tol);
    println!("initialisation       {:.3} ms", t_init.as_secs_f64() * 1e3);
    if repeat == 1 {
        println!("1200 s {what}  {:.3} ms wall", walls[0]);
    } else {
        println!(
            "1200 s {what}  {:.3} ms wall (fastest of {repeat}, median {:.3} ms)",
            walls[0],
            walls[repeat / 2]
        );
    }
    println!(
        "rhs evaluations      {} (steps {}, rejected {}, Jacobians {} + {} columns)",
        s.rhs - s0.rhs,
        s.steps - s0.steps,
        s.rejected - s0.rejected,
        s.jacobians - s0.jacobians,
        s.columns - s0.columns
    );
    println!("steps per comm. step {per_step:?} (0, 1, ..., 7+)");
    println!(
        "final Tsec_evap_out  {:.4} °C, TSH {:.4} K, charge {:.12} kg",
        o.tsec_evap_out - T_ZERO_CELSIUS,
        o.tsh,
        o.charge
    );
    if check {
        let mut a = start.clone();
        let ya = run_recorded(&mut a, &d, replay);
        let mut r = start.clone();
        r.params.numerics.tol *= 1e-4;
        let yr = run_recorded(&mut r, &d, replay);
        let (mut dt, mut ds): (f64, f64) = (0.0, 0.0);
        for (p, q) in ya.iter().zip(&yr) {
            dt = dt.max((p.0 - q.0).abs());
            ds = ds.max((p.1 - q.1).abs());
        }
        println!(
            "largest deviation from tolerance {:e}: Tsec_evap_out {dt:.3e} K, TSH {ds:.3e} K",
            r.params.numerics.tol
        );
    }
}
