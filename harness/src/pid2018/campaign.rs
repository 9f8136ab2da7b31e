//! The PID2018 campaign (C1..C5 on the standard scenario), its summary, report and timings.

use std::path::Path;
use std::time::Instant;

use serde_json::json;

use crate::cosim::master::Options;
use crate::cosim::scenario::Scenario;
use crate::pid2018::indices::{self, Absolute, Weights};
use crate::pid2018::learning::{Arm, TrialResult, run_arm, run_arms_partial};
use crate::pid2018::report::plots::{self, Panel, Series};
use crate::pid2018::tune::{self, TuneResult};
use crate::pid2018::{self, Loop};

/// The paper's J values (spec §6): (controller, reference, J).
pub const PAPER: [(&str, &str, f64); 4] = [
    ("C3", "C1", 0.6536),
    ("C4", "C1", 0.4902),
    ("C5", "C2", 0.6947),
    ("C5", "C1", 0.3744),
];

/// Learning iterations of C5 (the paper does not say; as many as C4).
pub const C5_ITERATIONS: usize = 20;

/// C5's LPF settings. The paper tuned gamma and tau "by trial and error in the direction that
/// reduces the overall index" and does not give them; ours is the same search, J against C2 at
/// iteration 20 over gamma {0.05, 0.1, 0.2} x tau {0, 5, 10, 20, 50, 100} s, then gamma {0.07,
/// 0.1, 0.15} x tau {7, 10, 14} s (`harness learn --base 3 --lffc 2 --reference 2 -n 20`,
/// 2026-12-13): gamma 0.1, tau 10 s gives 0.817 and falls at every iteration. One call runs
/// both grids (their union, 40 combinations; gamma 0.1, tau 10 s ranks first):
/// `harness sweep --base 3 --lffc 2 --reference 2 -n 20 --grid gamma=0.05,0.07,0.1,0.15,0.2
/// --grid tau=0,5,7,10,14,20,50,100`. With C4's tau = 0 the learned valve input gathers the
/// fast PI* TSH loop's motion trial after trial (RIAVU1 2.0 -> 6.2, J 1.045 -> 1.219): the
/// low-pass is the paper's guard against that.
pub const C5_GAMMA: f64 = 0.1;
pub const C5_TAU: f64 = 10.0;

/// C1..C5; C5 uses the tuned PI* gains when given, the controller's defaults otherwise;
/// `common` controller settings go to every arm first.
pub fn arms(pistar: Option<&TuneResult>, common: &[(String, String)]) -> Vec<Arm> {
    let learner = |label: &str, controller, lffc, gamma, tau, iterations| Arm {
        label: label.into(),
        controller,
        lffc,
        gamma,
        tau,
        bsn_m: 9,
        iterations,
        extra: Vec::new(),
    };
    let mut c5 = learner("C5", 3, 2, C5_GAMMA, C5_TAU, C5_ITERATIONS);
    if let Some(t) = pistar {
        c5.extra = t.extra();
    }
    let mut all = vec![
        Arm::fixed("C1", 1),
        Arm::fixed("C2", 2),
        learner("C3", 1, 1, 0.1, 0.0, 10),
        learner("C4", 1, 2, 0.1, 0.0, 20),
        c5,
    ];
    for a in &mut all {
        let own = std::mem::take(&mut a.extra);
        a.extra = common.iter().cloned().chain(own).collect();
    }
    all
}

pub struct Campaign {
    pub steady: (f64, f64),
    pub arms: Vec<Arm>,
    pub results: Vec<Vec<TrialResult>>,
    /// Why an arm stopped before its last iteration (the trials before are kept).
    pub failures: Vec<Option<String>>,
    pub wall_seconds: f64,
    pub pistar_source: String,
    /// Weights of J.
    pub weights: Weights,
}

impl Campaign {
    fn by_label(&self, label: &str) -> &[TrialResult] {
        let i = self
            .arms
            .iter()
            .position(|a| a.label == label)
            .expect("known arm");
        &self.results[i]
    }
    fn failure(&self, label: &str) -> String {
        self.arms
            .iter()
            .position(|a| a.label == label)
            .and_then(|i| self.failures[i].clone())
            .unwrap_or_default()
    }
    pub fn reference(&self, label: &str) -> Absolute {
        self.by_label(label)[0].absolute
    }
    pub fn j(&self, label: &str, reference: &str, iteration: Option<usize>) -> anyhow::Result<f64> {
        let trials = self.by_label(label);
        let t = match iteration {
            Some(i) => trials
                .iter()
                .find(|t| t.iteration == i)
                .ok_or_else(|| anyhow::anyhow!("{label} has no iteration {i}"))?,
            None => trials.last().ok_or_else(|| {
                anyhow::anyhow!("{label} completed no trial: {}", self.failure(label))
            })?,
        };
        Ok(t.j(&self.reference(reference), &self.weights)?)
    }

    /// `summary.json`: one flat record per (controller, reference, iteration).
    pub fn summary(&self) -> anyhow::Result<serde_json::Value> {
        let mut runs = Vec::new();
        for (arm, trials) in self.arms.iter().zip(&self.results) {
            for reference in ["C1", "C2"] {
                let r = self.reference(reference);
                for t in trials {
                    let rel = t.relative(&r)?;
                    runs.push(json!({
                        "controller": arm.label,
                        "reference": reference,
                        "iteration": t.iteration,
                        "J": indices::combined(&rel, &self.weights),
                        "indices": rel.to_map(),
                        "fb_norm": t.fb_norm,
                        "ff_norm": t.ff_norm,
                    }));
                }
            }
        }
        let abs: serde_json::Map<String, serde_json::Value> = self
            .arms
            .iter()
            .zip(&self.results)
            .filter_map(|(a, t)| {
                let last = t.last()?;
                Some((
                    a.label.clone(),
                    json!({
                        "iteration": last.iteration,
                        "IAE": last.absolute.iae,
                        "ITAE": last.absolute.itae,
                        "IAVU": last.absolute.iavu,
                    }),
                ))
            })
            .collect();
        let failures: serde_json::Map<String, serde_json::Value> = self
            .arms
            .iter()
            .zip(&self.failures)
            .filter_map(|(a, f)| f.as_ref().map(|f| (a.label.clone(), json!(f))))
            .collect();
        Ok(json!({
            "scenario": "scenarios/standard.csv",
            "steady_outputs": {"Tsec_evap_out": self.steady.0, "TSH": self.steady.1},
            "weights": self.weights.0,
            "arms": self.arms,
            "pistar": self.pistar_source,
            "absolute_last": abs,
            "failures": failures,
            "wall_seconds": self.wall_seconds,
            "runs": runs,
        }))
    }
}

/// What a campaign is run with besides the FMUs and the scenario.
pub struct Setup<'a> {
    /// Tuned PI* gains, if any, and where they came from (for the report).
    pub pistar: Option<&'a TuneResult>,
    pub pistar_source: String,
    /// Controller settings for every arm.
    pub common: &'a [(String, String)],
    pub weights: Weights,
}

/// Run the campaign on the standard scenario (offsets added to this plant's steady outputs).
pub fn run(
    lp: &Loop,
    offsets: &Scenario,
    setup: Setup,
    parallel: bool,
    progress: &(dyn Fn(&str, usize) + Sync),
) -> anyhow::Result<Campaign> {
    let t0 = Instant::now();
    let steady = lp.steady_outputs()?;
    let sc = pid2018::absolute_scenario(offsets, steady)?;
    let arms = arms(setup.pistar, setup.common);
    let outcomes = run_arms_partial(lp, &sc, &arms, parallel, progress)?;
    let (results, failures): (Vec<_>, Vec<_>) = outcomes.into_iter().unzip();
    // the reference controllers must complete: every index is relative to them
    for (arm, f) in arms.iter().zip(&failures) {
        if let (Some(f), true) = (f, arm.lffc == 0) {
            anyhow::bail!("reference controller failed: {f}");
        }
    }
    Ok(Campaign {
        steady,
        arms,
        results,
        failures,
        wall_seconds: t0.elapsed().as_secs_f64(),
        pistar_source: setup.pistar_source,
        weights: setup.weights,
    })
}

fn series(t: &TrialResult, name: &str, label: &str) -> Series {
    Series::new(label, &t.table.time, t.table.column(name).unwrap_or(&[]))
}

/// The learned controller shown in the tracking and feedback plots: C4, or the first learner
/// that completed trials.
fn showcase(c: &Campaign) -> Option<&[TrialResult]> {
    ["C4", "C3", "C5"]
        .iter()
        .map(|l| c.by_label(l))
        .find(|t| !t.is_empty())
}

fn label_of<'a>(c: &'a Campaign, trials: &[TrialResult]) -> &'a str {
    c.results
        .iter()
        .position(|r| std::ptr::eq(r.as_slice(), trials))
        .map_or("?", |i| c.arms[i].label.as_str())
}

/// The paper's figures of one learning arm: `tracking.svg` (the reference controller against
/// the last iteration), `feedback.svg` (u_C at iterations 1, 2, 5, 10, 20 and the last) and
/// `inputs.svg` (Av and N with the learned part).
pub fn write_trial_plots(
    dir: &Path,
    reference: &TrialResult,
    ref_name: &str,
    learned: &[TrialResult],
    name: &str,
) -> anyhow::Result<()> {
    let Some(last) = learned.last() else {
        return Ok(());
    };
    let panel = |title: &str, y: &str, series: Vec<Series>| Panel {
        title: title.into(),
        x_label: "t (s)".into(),
        y_label: y.into(),
        series,
    };
    let it = |t: &TrialResult| format!("{name} it {}", t.iteration);
    plots::panels(
        &dir.join("tracking.svg"),
        &[
            panel(
                &format!("Tsec_evap_out: {ref_name} and {name} (last iteration)"),
                "degC",
                vec![
                    series(reference, "Tsec_evap_out_ref", "reference"),
                    series(reference, "plant.Tsec_evap_out", ref_name),
                    series(last, "plant.Tsec_evap_out", &it(last)),
                ],
            ),
            panel(
                &format!("TSH: {ref_name} and {name} (last iteration)"),
                "K",
                vec![
                    series(reference, "TSH_ref", "reference"),
                    series(reference, "plant.TSH", ref_name),
                    series(last, "plant.TSH", &it(last)),
                ],
            ),
        ],
    )
    .map_err(|e| anyhow::anyhow!("tracking.svg: {e}"))?;
    let want = [1usize, 2, 5, 10, 20];
    let picks: Vec<&TrialResult> = learned
        .iter()
        .filter(|t| want.contains(&t.iteration) || std::ptr::eq(*t, last))
        .collect();
    plots::panels(
        &dir.join("feedback.svg"),
        &[
            panel(
                &format!("{name}: feedback part of Av (u_C) over iterations"),
                "%",
                picks
                    .iter()
                    .map(|t| series(t, "controller.Av_fb", &format!("it {}", t.iteration)))
                    .collect(),
            ),
            panel(
                &format!("{name}: feedback part of N (u_C) over iterations"),
                "Hz",
                picks
                    .iter()
                    .map(|t| series(t, "controller.N_fb", &format!("it {}", t.iteration)))
                    .collect(),
            ),
        ],
    )
    .map_err(|e| anyhow::anyhow!("feedback.svg: {e}"))?;
    plots::panels(
        &dir.join("inputs.svg"),
        &[
            panel(
                "valve opening Av",
                "%",
                vec![
                    series(reference, "controller.Av", ref_name),
                    series(last, "controller.Av", &it(last)),
                    series(last, "controller.Av_ff", &format!("{name} learned part")),
                ],
            ),
            panel(
                "compressor speed N",
                "Hz",
                vec![
                    series(reference, "controller.N", ref_name),
                    series(last, "controller.N", &it(last)),
                    series(last, "controller.N_ff", &format!("{name} learned part")),
                ],
            ),
        ],
    )
    .map_err(|e| anyhow::anyhow!("inputs.svg: {e}"))
}

/// Write CSVs, summary.json, plots and report.md into `dir`.
pub fn write(dir: &Path, c: &Campaign) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    for (arm, trials) in c.arms.iter().zip(&c.results) {
        for t in trials {
            let name = if t.iteration == 0 {
                format!("{}.csv", arm.label)
            } else {
                format!("{}_iter{:02}.csv", arm.label, t.iteration)
            };
            t.table.write_csv(&dir.join(name))?;
        }
    }
    let summary = c.summary()?;
    crate::cosim::util::write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;

    let c1 = &c.by_label("C1")[0];
    if let Some(learned) = showcase(c) {
        write_trial_plots(dir, c1, "C1", learned, label_of(c, learned))?;
    }

    let mut jseries = Vec::new();
    for (label, what, reference) in [
        ("C3", "C3 (BSN)", "C1"),
        ("C4", "C4 (LPF)", "C1"),
        ("C5", "C5 (PI*+LPF)", "C1"),
        ("C5", "C5 (PI*+LPF)", "C2"),
    ] {
        let trials = c.by_label(label);
        if trials.is_empty() {
            continue;
        }
        let r = c.reference(reference);
        let x: Vec<f64> = trials.iter().map(|t| t.iteration as f64).collect();
        let y = trials
            .iter()
            .map(|t| t.j(&r, &c.weights))
            .collect::<Result<Vec<_>, _>>()?;
        jseries.push(Series::new(format!("{what} vs {reference}"), &x, &y));
    }
    if !jseries.is_empty() {
        plots::panels(
            &dir.join("j_iterations.svg"),
            &[Panel {
                title: "J against iteration".into(),
                x_label: "iteration".into(),
                y_label: "J".into(),
                series: jseries,
            }],
        )
        .map_err(|e| anyhow::anyhow!("j_iterations.svg: {e}"))?;
    }
    crate::cosim::util::write_atomic(&dir.join("report.md"), report(c)?.as_bytes())?;
    Ok(())
}

fn fmt_j(r: anyhow::Result<f64>) -> String {
    match r {
        Ok(j) => format!("{j:.4}"),
        Err(_) => "n/a".into(),
    }
}

fn report(c: &Campaign) -> anyhow::Result<String> {
    use std::fmt::Write;
    let mut s = String::new();
    writeln!(
        s,
        "# PID2018 campaign: learning feedforward control on the rebuilt benchmark\n"
    )?;
    writeln!(
        s,
        "Reconstructed plant and scenario (see `shared/spec/benchmark.md`): the numbers cannot \
         equal the paper's; the shape should hold. Steady outputs at the nominal point: \
         Tsec_evap_out(0) = {:.4} degC, TSH(0) = {:.4} K. Weights of J ({}): {:?}. PI* gains: \
         {}. Campaign wall time {:.1} s.\n",
        c.steady.0,
        c.steady.1,
        indices::RELATIVE_NAMES.join(", "),
        c.weights.0,
        c.pistar_source,
        c.wall_seconds
    )?;
    let common: Vec<String> = c.arms[0]
        .extra
        .iter()
        .map(|(k, v)| format!("`{k} = {v}`"))
        .collect();
    if !common.is_empty() {
        writeln!(
            s,
            "Controller settings given for every arm: {}.\n",
            common.join(", ")
        )?;
    }
    let failed: Vec<String> = c
        .arms
        .iter()
        .zip(&c.failures)
        .filter_map(|(a, f)| {
            f.as_ref().map(|f| {
                let done = c.by_label(&a.label).len();
                format!(
                    "- {} stopped after {done} of {} iterations: {f}",
                    a.label, a.iterations
                )
            })
        })
        .collect();
    if !failed.is_empty() {
        writeln!(
            s,
            "**Arms that did not complete** (their completed trials are used):\n"
        )?;
        for f in failed {
            writeln!(s, "{f}")?;
        }
        writeln!(s)?;
    }
    writeln!(s, "## Replication\n")?;
    writeln!(
        s,
        "| controller | against | paper's J | our J | our iteration |"
    )?;
    writeln!(s, "|---|---|---|---|---|")?;
    let desc = |l: &str| match l {
        "C3" => "C3 = C1 + BSN LFFC (m 9, gamma 0.1), iteration 10".to_string(),
        "C4" => "C4 = C1 + LPF LFFC (gamma 0.1, tau 0), iteration 20".to_string(),
        _ => format!(
            "C5 = PI* + LPF LFFC (gamma {C5_GAMMA}, tau {C5_TAU} s, our search), last iteration"
        ),
    };
    for (ctl, r, pj) in PAPER {
        let it = c
            .by_label(ctl)
            .last()
            .map_or("-".into(), |t| t.iteration.to_string());
        writeln!(
            s,
            "| {} | {r} | {pj:.4} | {} | {it} |",
            desc(ctl),
            fmt_j(c.j(ctl, r, None))
        )?;
    }
    writeln!(
        s,
        "| C2 (multivariable PID) | C1 | - | {} | - |",
        fmt_j(c.j("C2", "C1", None))
    )?;
    writeln!(
        s,
        "| PI* alone (C5 iteration 1, nothing learned yet) | C1 | - | {} | 1 |\n",
        fmt_j(c.j("C5", "C1", Some(1)))
    )?;

    writeln!(s, "## Relative indices of the last iteration\n")?;
    write!(s, "| controller | against | J |")?;
    for n in indices::RELATIVE_NAMES {
        write!(s, " {n} |")?;
    }
    writeln!(s)?;
    writeln!(s, "|---|---|---|{}", "---|".repeat(8))?;
    for (arm, trials) in c.arms.iter().zip(&c.results) {
        let Some(t) = trials.last() else { continue };
        for reference in ["C1", "C2"] {
            let rel = t.relative(&c.reference(reference))?;
            write!(
                s,
                "| {} (it {}) | {reference} | {:.4} |",
                arm.label,
                t.iteration,
                indices::combined(&rel, &c.weights)
            )?;
            for v in rel.0 {
                write!(s, " {v:.4} |")?;
            }
            writeln!(s)?;
        }
    }
    writeln!(s, "\n## The shape of the paper's results\n")?;
    // C5 is the paper's comparison with C2 (its table 3 and convergence figure), and with C1.
    for (l, reference) in [("C3", "C1"), ("C4", "C1"), ("C5", "C2"), ("C5", "C1")] {
        let t = c.by_label(l);
        if t.is_empty() {
            writeln!(s, "- {l}: no completed trial")?;
            continue;
        }
        let rf = c.reference(reference);
        let js = t
            .iter()
            .map(|t| t.j(&rf, &c.weights))
            .collect::<Result<Vec<_>, _>>()?;
        let falls = crate::pid2018::learning::falls_every_iteration(&js);
        writeln!(
            s,
            "- {l}: J vs {reference} from {:.4} (iteration 1) to {:.4} (iteration {}); falls at every iteration: {}",
            js[0],
            js[js.len() - 1],
            t[t.len() - 1].iteration,
            if falls { "yes" } else { "no" }
        )?;
    }
    if let (Ok(j3), Ok(j4)) = (c.j("C3", "C1", None), c.j("C4", "C1", None)) {
        writeln!(
            s,
            "- LPF ends below BSN: {} (C4 {j4:.4}, C3 {j3:.4})",
            if j4 < j3 { "yes" } else { "no" }
        )?;
    }
    if let Some(learned) = showcase(c) {
        let name = label_of(c, learned);
        let (f, l) = (&learned[0], &learned[learned.len() - 1]);
        writeln!(
            s,
            "- the learned feedforward takes over from the feedback ({name}, iteration {} to {}): \
             ||Av_fb|| {:.3} -> {:.3}, ||N_fb|| {:.3} -> {:.3}; ||Av_ff|| {:.3} -> {:.3}, \
             ||N_ff|| {:.3} -> {:.3}",
            f.iteration,
            l.iteration,
            f.fb_norm[0],
            l.fb_norm[0],
            f.fb_norm[1],
            l.fb_norm[1],
            f.ff_norm[0],
            l.ff_norm[0],
            f.ff_norm[1],
            l.ff_norm[1]
        )?;
        let rel = l.relative(&c.reference("C1"))?;
        writeln!(
            s,
            "- RIAVU of {name} (last): RIAVU1 {:.4}, RIAVU2 {:.4}\n",
            rel.0[6], rel.0[7]
        )?;
        writeln!(s, "## Plots\n")?;
        writeln!(s, "![tracking](tracking.svg)\n")?;
        writeln!(s, "![J against iteration](j_iterations.svg)\n")?;
        writeln!(s, "![feedback over iterations](feedback.svg)\n")?;
        writeln!(s, "![inputs](inputs.svg)\n")?;
    }
    writeln!(
        s,
        "Per-trial results: `C1.csv`, `C2.csv`, `C3_iterNN.csv`, `C4_iterNN.csv`, `C5_iterNN.csv` \
         (fmpy's CSV format, with the references); every record in `summary.json`."
    )?;
    Ok(s)
}

/// PI*'s gains for the arms that run it: the tuned ones in `target/tune/pistar.json` when
/// `harness tune` wrote it, else the controller's defaults; the text says which.
pub fn load_pistar() -> anyhow::Result<(Option<TuneResult>, String)> {
    load_pistar_from(Path::new(tune::DEFAULT_RESULT))
}

/// PI*'s gains as settings for an arm that runs PI* (none: the controller's defaults), after
/// saying on stderr which gains they are.
pub fn pistar_settings() -> anyhow::Result<Vec<(String, String)>> {
    let (pistar, src) = load_pistar()?;
    eprintln!("PI* gains: {src}");
    Ok(pistar.map(|t| t.extra()).unwrap_or_default())
}

/// As [`load_pistar`] from `p`. A file that exists but is not a tune result is an error, not
/// a silent fall back to the defaults.
pub fn load_pistar_from(p: &Path) -> anyhow::Result<(Option<TuneResult>, String)> {
    if !p.exists() {
        return Ok((
            None,
            format!(
                "the controller's PIstar_* defaults ({} not found; run `harness tune`)",
                p.display()
            ),
        ));
    }
    let t = TuneResult::read(p).map_err(|e| {
        anyhow::anyhow!(
            "{}: not a `harness tune` result ({e}); delete it or run `harness tune` again",
            p.display()
        )
    })?;
    Ok((Some(t), format!("tuned, from {}", p.display())))
}

/// `harness benchmark`.
pub fn cli_benchmark(
    fmus: &pid2018::Fmus,
    offsets: &Scenario,
    out: &Path,
    parallel: bool,
    common: &[(String, String)],
    weights: Weights,
) -> anyhow::Result<()> {
    let lp = Loop::open(fmus)?;
    let (pistar, src) = load_pistar()?;
    let total: usize = arms(pistar.as_ref(), common)
        .iter()
        .map(|a| a.iterations)
        .sum();
    let pb = crate::cosim::util::progress_bar(total as u64);
    let tick = |label: &str, i: usize| {
        pb.set_message(format!("{label} {i}"));
        pb.inc(1);
    };
    let setup = Setup {
        pistar: pistar.as_ref(),
        pistar_source: src,
        common,
        weights,
    };
    let c = run(&lp, offsets, setup, parallel, &tick)?;
    pb.finish_and_clear();
    write(out, &c)?;
    println!("{:<44} {:>8} {:>8}", "controller", "against", "J");
    for (ctl, r, pj) in PAPER {
        println!(
            "{:<44} {:>8} {:>8.4}   (paper {pj:.4})",
            format!("{ctl} last iteration"),
            r,
            c.j(ctl, r, None)?
        );
    }
    println!("{:<44} {:>8} {:>8.4}", "C2", "C1", c.j("C2", "C1", None)?);
    println!(
        "wrote {} (campaign {:.1} s wall)",
        out.join("report.md").display(),
        c.wall_seconds
    );
    Ok(())
}

/// `harness bench`: figures printed, never asserted.
pub fn cli_bench(
    fmus: &pid2018::Fmus,
    offsets: &Scenario,
    with_campaign: bool,
    repeat: usize,
    common: &[(String, String)],
) -> anyhow::Result<()> {
    let lp = Loop::open(fmus)?;
    let steady = lp.steady_outputs()?;
    let sc = pid2018::absolute_scenario(offsets, steady)?;
    // one C1 trial, profiled: time inside FMU calls vs the whole trial
    let mut m = lp.master("-bench", Some(sc.clone()))?;
    m.set_text("controller.learn", "false")?;
    for (n, v) in common {
        m.set_text(&format!("{}.{n}", pid2018::CONTROLLER), v)?;
    }
    let opts = Options {
        start: 0.0,
        stop: pid2018::DURATION,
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
        "harness, one closed-loop trial (C1, {steps} of 1200 steps, h = 1 s, {} runs): best {:.4} s, mean {:.4} s, {:.1} us per step",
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
    let mut m = lp.master("-bench-lpf", Some(sc.clone()))?;
    for (n, v) in common {
        m.set_text(&format!("{}.{n}", pid2018::CONTROLLER), v)?;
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
        };
        let both = run(&lp, offsets, setup(src.clone()), false, &quiet)
            .and_then(|s| Ok((s, run(&lp, offsets, setup(src), true, &quiet)?)));
        match both {
            Err(e) => println!("(the campaign could not run: {e})"),
            Ok((s, p)) => {
                let same = s
                    .results
                    .iter()
                    .zip(&p.results)
                    .all(|(a, b)| a.iter().zip(b).all(|(x, y)| x.table == y.table));
                let n: usize = s.results.iter().map(Vec::len).sum();
                println!(
                    "campaign ({n} trials): serial {:.2} s, parallel {:.2} s on {} threads, speed-up {:.2}x, results identical: {}",
                    s.wall_seconds,
                    p.wall_seconds,
                    rayon::current_num_threads(),
                    s.wall_seconds / p.wall_seconds,
                    if same { "yes" } else { "NO" }
                );
            }
        }
    }
    let script = Path::new("scripts/bench-fmpy.py");
    let py = Path::new(".venv/bin/python");
    if script.exists() && py.exists() {
        let mut cmd = std::process::Command::new(py);
        cmd.arg(script)
            .arg("--plant")
            .arg(&fmus.plant)
            .arg("--controller")
            .arg(&fmus.controller);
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
    fn pistar_gains_come_from_the_tune_file_and_a_broken_file_is_an_error() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("pistar.json");
        let (none, why) = load_pistar_from(&p).unwrap();
        assert!(none.is_none() && why.contains("not found"), "{why}");
        std::fs::write(&p, "{\"gains\": {\"PIstar_TSH_Kp\": -2.5}, \"J\": 0.4, \"j_start\": 0.5, \"evaluations\": 3, \"iterations\": 1}").unwrap();
        let (t, why) = load_pistar_from(&p).unwrap();
        assert_eq!(
            t.unwrap().extra(),
            [("PIstar_TSH_Kp".to_string(), "-2.5".to_string())]
        );
        assert!(why.starts_with("tuned"), "{why}");
        std::fs::write(&p, "{\"gains\": ").unwrap();
        let e = load_pistar_from(&p).unwrap_err().to_string();
        assert!(e.contains("not a `harness tune` result"), "{e}");
    }

    #[test]
    fn reads_the_fmpy_scripts_best_time() {
        let line = "fmpy loop, one closed-loop trial (C1, 1200 of 1200 steps, h = 1 s, 3 runs): best 0.1343 s, mean 0.1346 s";
        assert_eq!(super::best_seconds(line), Some(0.1343));
        assert_eq!(super::best_seconds("no figure here"), None);
        let split = "fmpy loop, best trial: 0.0158 s inside the two doStep calls, 0.0189 s outside them (15.8 us per step)";
        assert_eq!(super::python_side_seconds(split), Some(0.0189));
        assert_eq!(super::python_side_seconds(line), None);
    }

    use super::*;
    use crate::cosim::master::Table;
    use crate::pid2018::indices::Trial;

    /// A synthetic trial: first-order responses to the standard reference steps with time
    /// constant `tau`, inputs proportional to the outputs.
    fn trial(iteration: usize, tau: f64) -> TrialResult {
        let n = 1201;
        let time: Vec<f64> = (0..n).map(|k| k as f64).collect();
        let step = |t: f64, at: &[(f64, f64)]| {
            at.iter()
                .rev()
                .find(|(s, _)| t >= *s)
                .map_or(0.0, |(_, v)| *v)
        };
        let r1: Vec<f64> = time
            .iter()
            .map(|t| -22.6 + step(*t, &[(100.0, -0.3)]))
            .collect();
        let r2: Vec<f64> = time
            .iter()
            .map(|t| 14.7 + step(*t, &[(300.0, -2.5), (600.0, -5.0), (900.0, -2.5)]))
            .collect();
        let lag = |r: &[f64]| {
            let mut y = vec![r[0]; n];
            for k in 1..n {
                y[k] = y[k - 1] + (r[k - 1] - y[k - 1]) / tau;
            }
            y
        };
        let (y1, y2) = (lag(&r1), lag(&r2));
        let u1: Vec<f64> = y2.iter().map(|v| 48.79 + 2.0 * (v - 14.7)).collect();
        let u2: Vec<f64> = y1.iter().map(|v| 36.45 - 9.0 * (v + 22.6)).collect();
        let signals = Trial {
            ts: 1.0,
            time: time.clone(),
            r: [r1.clone(), r2.clone()],
            y: [y1.clone(), y2.clone()],
            u: [u1.clone(), u2.clone()],
        };
        let absolute = signals.absolute().unwrap();
        let names = [
            "plant.Tsec_evap_out",
            "plant.TSH",
            "controller.Av",
            "controller.N",
            "controller.Av_fb",
            "controller.N_fb",
            "controller.Av_ff",
            "controller.N_ff",
            "Tsec_evap_out_ref",
            "TSH_ref",
        ];
        let zeros = vec![0.0; n];
        let columns = vec![
            y1,
            y2,
            u1.clone(),
            u2.clone(),
            u1,
            u2,
            zeros.clone(),
            zeros,
            r1,
            r2,
        ];
        TrialResult {
            iteration,
            table: Table {
                names: names.iter().map(|s| s.to_string()).collect(),
                time,
                columns,
            },
            signals,
            absolute,
            fb_norm: [1.0 / iteration.max(1) as f64, 1.0],
            ff_norm: [0.0, 0.0],
            seconds: 0.0,
        }
    }

    fn campaign() -> Campaign {
        let arms = arms(None, &[]);
        // learners get faster each iteration; C3 stopped after 4 trials
        let results = vec![
            vec![trial(0, 20.0)],
            vec![trial(0, 10.0)],
            (1..=4).map(|i| trial(i, 20.0 - i as f64)).collect(),
            (1..=20).map(|i| trial(i, 20.0 - 0.5 * i as f64)).collect(),
            (1..=C5_ITERATIONS)
                .map(|i| trial(i, 8.0 - 0.2 * i as f64))
                .collect(),
        ];
        Campaign {
            steady: (-22.6, 14.7),
            arms,
            results,
            failures: vec![None, None, Some("C3: trial 5 failed".into()), None, None],
            wall_seconds: 1.0,
            pistar_source: "test".into(),
            weights: Weights::default(),
        }
    }

    #[test]
    fn summary_has_one_flat_record_per_controller_reference_iteration() {
        let c = campaign();
        let s = c.summary().unwrap();
        let runs = s["runs"].as_array().unwrap();
        // (1 + 1 + 4 + 20 + 20) trials, each against C1 and C2
        assert_eq!(runs.len(), 2 * 46);
        for r in runs {
            let idx = r["indices"].as_object().unwrap();
            assert_eq!(idx.len(), 8);
            for n in indices::RELATIVE_NAMES {
                assert!(idx[n].is_number(), "{n}");
            }
            assert!(["C1", "C2"].contains(&r["reference"].as_str().unwrap()));
            let ctl = r["controller"].as_str().unwrap();
            let it = r["iteration"].as_u64().unwrap();
            assert_eq!(it == 0, ctl == "C1" || ctl == "C2", "{ctl} {it}");
            // J is the plain mean of the eight ratios
            let mean = idx.values().map(|v| v.as_f64().unwrap()).sum::<f64>() / 8.0;
            assert!((r["J"].as_f64().unwrap() - mean).abs() < 1e-12);
        }
        let self_ref = runs
            .iter()
            .find(|r| r["controller"] == "C1" && r["reference"] == "C1")
            .unwrap();
        assert_eq!(self_ref["J"].as_f64().unwrap(), 1.0);
        // a faster controller than the reference scores below 1
        let c2 = runs
            .iter()
            .find(|r| r["controller"] == "C2" && r["reference"] == "C1")
            .unwrap();
        assert!(c2["indices"]["RIAE2"].as_f64().unwrap() < 1.0);
        assert_eq!(s["failures"]["C3"], "C3: trial 5 failed");
    }

    #[test]
    fn report_and_plots_are_written_with_the_paper_numbers() {
        let c = campaign();
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), &c).unwrap();
        let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
        for (_, _, pj) in PAPER {
            assert!(report.contains(&format!("{pj:.4}")), "{pj}");
        }
        assert!(report.contains("C3 stopped after 4 of 10 iterations"));
        assert!(report.contains("falls at every iteration: yes"));
        let j4 = c.j("C4", "C1", None).unwrap();
        assert!(j4 < 1.0);
        assert!(report.contains(&format!("{j4:.4}")));
        for f in [
            "summary.json",
            "tracking.svg",
            "j_iterations.svg",
            "feedback.svg",
            "inputs.svg",
            "C1.csv",
            "C4_iter20.csv",
            "C3_iter04.csv",
        ] {
            assert!(dir.path().join(f).is_file(), "{f}");
        }
        assert!(!dir.path().join("C3_iter05.csv").exists());
    }
}
