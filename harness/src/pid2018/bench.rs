//! `harness bench`: timings of one closed-loop trial, the master's own cost and the campaign.

use std::path::Path;
use std::time::Instant;

use crate::cosim::master::Options;
use crate::cosim::scenario::Scenario;
use crate::pid2018::campaign::{Setup, run};
use crate::pid2018::indices::Weights;
use crate::pid2018::learning::{Arm, run_arm};
use crate::pid2018::tune::load_pistar;
use crate::pid2018::{self, Loop};

/// `harness bench`: figures printed, never asserted.
pub fn cli_bench(
    fmus: &pid2018::Fmus,
    offsets: &Scenario,
    scenario: &Path,
    with_campaign: bool,
    repeat: usize,
    common: &[(String, String)],
) -> anyhow::Result<()> {
    if repeat == 0 {
        anyhow::bail!("--repeat 0: give at least one run to time");
    }
    let lp = Loop::open(fmus)?;
    let (sc, _) = lp.scenario_for(offsets, common)?;
    // a trial runs to the scenario's end, as in `learn` (1200 s for the standard one)
    let stop = *sc.time.last().expect("a scenario has rows");
    // timings mean nothing without the machine they were taken on
    println!("machine: {}", machine());
    // one C1 trial, profiled: time inside FMU calls vs the whole trial
    let mut m = lp.trial_master("-bench", sc.clone(), common)?;
    m.set_text("controller.learn", "false")?;
    for (n, v) in common {
        m.set_text(&pid2018::setting_name(n), v)?;
    }
    let opts = Options {
        start: 0.0,
        stop,
        step: pid2018::TS,
        profile: true,
        ..Default::default()
    };
    let mut walls = Vec::new();
    let mut inside = Vec::new();
    let mut steps = 0;
    for _ in 0..repeat.max(1) {
        let r = m.run(&opts)?;
        walls.push(r.wall_time.as_secs_f64());
        inside.push(r.fmu_time.as_secs_f64());
        steps = r.table.time.len() - 1;
    }
    // the least time outside FMU calls of any run: the master's own cost, least disturbed
    let outside = walls
        .iter()
        .zip(&inside)
        .map(|(w, i)| w - i)
        .fold(f64::INFINITY, f64::min);
    let best = walls.iter().cloned().fold(f64::INFINITY, f64::min);
    let mean = walls.iter().sum::<f64>() / walls.len() as f64;
    let share: f64 = walls
        .iter()
        .zip(&inside)
        .map(|(w, i)| (w - i) / w)
        .sum::<f64>()
        / walls.len() as f64;
    println!(
        "harness, one closed-loop trial (C1, {steps} steps of h = 1 s to {stop} s, {} runs): best {:.4} s, mean {:.4} s, {:.1} us per step",
        walls.len(),
        best,
        mean,
        1e6 * best / steps.max(1) as f64
    );
    println!(
        "master overhead (time outside FMU calls, incl. recording): {:.2} % of the trial, {:.2} us per step (least of the runs)",
        share * 100.0,
        1e6 * outside / steps.max(1) as f64
    );
    let quick = Options {
        rollback: false,
        ..opts.clone()
    };
    let mut no_rb = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        no_rb = no_rb.min(m.run(&quick)?.wall_time.as_secs_f64());
    }
    println!(
        "the same trial without saving states for Discard retries: best {no_rb:.4} s ({:+.1} %)",
        100.0 * (no_rb - best) / best
    );
    // a learning trial (LPF, C4's law) carries the memory and the record in the controller state
    let mut m = lp.trial_master("-bench-lpf", sc.clone(), common)?;
    for (n, v) in common {
        m.set_text(&pid2018::setting_name(n), v)?;
    }
    m.set_text("controller.lffc", "2")?;
    m.set_text("controller.learn", "false")?;
    let (mut with_rb, mut without_rb) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..repeat.max(1) {
        with_rb = with_rb.min(m.run(&opts)?.wall_time.as_secs_f64());
        without_rb = without_rb.min(m.run(&quick)?.wall_time.as_secs_f64());
    }
    println!(
        "an LPF learning trial: best {with_rb:.4} s, without saving states {without_rb:.4} s ({:+.1} %)",
        100.0 * (without_rb - with_rb) / with_rb
    );
    match controller_state_cost(&lp.controller) {
        Ok((get, set, bytes)) => println!(
            "controller state mid-trial (LPF learning, 600 of 1200 samples, {bytes} bytes serialized): fmi2GetFMUstate {:.3} us, fmi2SetFMUstate {:.3} us",
            get * 1e6,
            set * 1e6
        ),
        Err(e) => println!("(the controller state could not be timed: {e})"),
    }
    // without profiling, to see the cost of the timers themselves
    let t = Instant::now();
    let mut c1 = Arm::fixed("C1", 1);
    c1.extra = common.to_vec();
    match run_arm(&lp, &sc, &c1, |_| {}) {
        Ok(_) => println!(
            "one trial through the learning path (unprofiled, with index computation): {:.4} s",
            t.elapsed().as_secs_f64()
        ),
        Err(e) => println!("(the learning path could not complete a trial: {e})"),
    }
    if with_campaign {
        let (pistar, src) = load_pistar()?;
        let quiet = |_: &str, _: usize| {};
        let setup = |src: String| Setup {
            pistar: pistar.as_ref(),
            pistar_source: src,
            common,
            weights: Weights::default(),
            // the C1-C6 arms, as timed before the variant table and robustness study existed
            extended: false,
        };
        // best of `repeat` of each: one run of each reads noise as a speed-up
        let mut best = [f64::INFINITY; 2];
        let mut first: [Option<crate::pid2018::campaign::Campaign>; 2] = [None, None];
        let mut failed = None;
        'runs: for _ in 0..repeat.max(1) {
            for (k, parallel) in [false, true].into_iter().enumerate() {
                match run(&lp, offsets, setup(src.clone()), parallel, &quiet) {
                    Ok(c) => {
                        best[k] = best[k].min(c.wall_seconds);
                        first[k].get_or_insert(c);
                    }
                    Err(e) => {
                        failed = Some(e);
                        break 'runs;
                    }
                }
            }
        }
        match (failed, first) {
            (Some(e), _) => println!("(the campaign could not run: {e})"),
            (None, [Some(s), Some(p)]) => {
                let same = s
                    .results
                    .iter()
                    .zip(&p.results)
                    .all(|(a, b)| a.iter().zip(b).all(|(x, y)| x.table == y.table));
                let n: usize = s.results.iter().map(Vec::len).sum();
                println!(
                    "campaign ({n} trials, best of {} each): serial {:.2} s, parallel {:.2} s on {} threads, speed-up {:.2}x, results identical: {}",
                    repeat.max(1),
                    best[0],
                    best[1],
                    rayon::current_num_threads(),
                    best[0] / best[1],
                    if same { "yes" } else { "NO" }
                );
            }
            (None, _) => unreachable!("every run either completed or failed"),
        }
    }
    let script = Path::new("scripts/bench-fmpy.py");
    let py = Path::new(".venv/bin/python");
    // the fmpy loop sets controller parameters only: with a plant's it would time another loop
    let plant_set = common.iter().find(|(n, _)| n.contains('.'));
    if let (Some((n, _)), true) = (plant_set, script.exists() && py.exists()) {
        println!("(the fmpy loop is not timed: it takes no `--set {n}`)");
    } else if script.exists() && py.exists() {
        let mut cmd = std::process::Command::new(py);
        cmd.arg(script)
            .arg("--plant")
            .arg(&fmus.plant)
            .arg("--controller")
            .arg(&fmus.controller)
            .arg("--scenario")
            .arg(scenario);
        for (n, v) in common {
            cmd.arg("--set").arg(format!("{n}={v}"));
        }
        let out = cmd.output()?;
        let text = String::from_utf8_lossy(&out.stdout);
        print!("{text}");
        if let Some(fmpy_best) = best_seconds(&text) {
            println!(
                "ratio fmpy loop / harness (best trial): {:.2}x (target 20x)",
                fmpy_best / best
            );
            // The fmpy loop costs its Python side plus the same FMUs, so the ratio is bounded by
            // what the Python side alone costs against the harness's whole step.
            if let Some(py) = python_side_seconds(&text) {
                let n = steps.max(1) as f64;
                let fmus = best - outside;
                println!(
                    "  the Python side alone: {:.1} us a step; 20x needs the harness step (now {:.1} \
                     us, {:.1} us of it in the FMUs) below {:.2} us",
                    1e6 * py / n,
                    1e6 * best / n,
                    1e6 * fmus / n,
                    1e6 * py / 19.0 / n
                );
            }
        }
        if !out.status.success() {
            eprintln!(
                "bench-fmpy.py failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            );
        }
    } else {
        println!("(fmpy comparison: run scripts/bench-fmpy.py with the project's .venv)");
    }
    Ok(())
}

/// Seconds per fmi2GetFMUstate (into the saved slot, as the master does every step) and per
/// fmi2SetFMUstate of the controller half-way through an LPF learning trial, and the size of
/// the serialized state.
fn controller_state_cost(fmu: &fmi2::import::Fmu) -> anyhow::Result<(f64, f64, usize)> {
    let md = fmu.model_description();
    let vr = |n: &str| {
        md.variable(n)
            .map(|v| v.value_reference)
            .ok_or_else(|| anyhow::anyhow!("the controller has no `{n}`"))
    };
    let mut c = fmu.instantiate("bench-state", false)?;
    c.setup_experiment(None, 0.0, Some(pid2018::DURATION))?;
    c.set_integer(&[vr("lffc")?], &[2])?;
    c.enter_initialization_mode()?;
    c.exit_initialization_mode()?;
    let tsh = vr("TSH")?;
    for k in 0..600 {
        c.set_real(&[tsh], &[14.7 + 0.5 * (k as f64 / 9.0).sin()])?;
        c.do_step(k as f64 * pid2018::TS, pid2018::TS, true)?;
    }
    let mut s = c.get_fmu_state()?;
    let bytes = c.serialize_fmu_state(&s)?.len();
    let n = 20_000;
    let t = Instant::now();
    for _ in 0..n {
        c.update_fmu_state(&mut s)?;
    }
    let get = t.elapsed().as_secs_f64() / n as f64;
    let t = Instant::now();
    for _ in 0..n {
        c.set_fmu_state(&s)?;
    }
    let set = t.elapsed().as_secs_f64() / n as f64;
    c.free_fmu_state(s)?;
    Ok((get, set, bytes))
}

/// The CPU model, its logical CPUs and the system, as far as Linux says.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let n = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cpu}, {n} logical CPUs, {}", std::env::consts::OS)
}

/// Seconds of the best fmpy trial spent outside the FMUs' doStep (bench-fmpy.py's second line).
fn python_side_seconds(report: &str) -> Option<f64> {
    let at = report.find(" s outside")?;
    let head = &report[..at];
    head[head.rfind(", ")? + 2..].trim().parse().ok()
}

/// The `best X s` figure of bench-fmpy.py's report line.
fn best_seconds(report: &str) -> Option<f64> {
    let rest = &report[report.find("best ")? + 5..];
    rest[..rest.find(" s")?].trim().parse().ok()
}

#[cfg(test)]
mod tests {
    #[test]
    fn reads_the_fmpy_scripts_best_time() {
        let line = "fmpy loop, one closed-loop trial (C1, 1200 of 1200 steps, h = 1 s, 3 runs): best 0.1343 s, mean 0.1346 s";
        assert_eq!(super::best_seconds(line), Some(0.1343));
        assert_eq!(super::best_seconds("no figure here"), None);
        let split = "fmpy loop, best trial: 0.0158 s inside the two doStep calls, 0.0189 s outside them (15.8 us per step)";
        assert_eq!(super::python_side_seconds(split), Some(0.0189));
        assert_eq!(super::python_side_seconds(line), None);
    }
}
