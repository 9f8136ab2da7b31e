//! The campaign's files (CSVs, `summary.json`, figures, `report.md`) and the figures of one
//! learning arm, which `harness learn --out` writes too. [`plots`] draws the SVGs.

use std::path::Path;

use crate::cosim::util::write_atomic;
use crate::pid2018::campaign::{C5_GAMMA, C5_TAU, Campaign, PAPER};
use crate::pid2018::indices;
use crate::pid2018::learning::TrialResult;
use crate::pid2018::report::plots::{Panel, Series, panels};
use crate::pid2018::sweep::{Combination, Record};

pub mod plots;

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
    panels(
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
    panels(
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
    panels(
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
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;

    let c1 = &c.by_label("C1")[0];
    if let Some(learned) = showcase(c) {
        write_trial_plots(dir, c1, "C1", learned, label_of(c, learned))?;
    }
    // C6's own figures beside the paper's (issue 13, step 5)
    let c6 = c.by_label("C6");
    if !c6.is_empty() {
        let sub = dir.join("C6");
        std::fs::create_dir_all(&sub)?;
        write_trial_plots(&sub, c1, "C1", c6, "C6")?;
    }

    let mut jseries = Vec::new();
    for (label, what, reference) in [
        ("C3", "C3 (BSN)", "C1"),
        ("C4", "C4 (LPF)", "C1"),
        ("C5", "C5 (PI*+LPF)", "C1"),
        ("C5", "C5 (PI*+LPF)", "C2"),
        ("C6", "C6 (C1+ILC)", "C1"),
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
        panels(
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
    if let Some(r) = &c.robust {
        r.write(dir)?;
    }
    write_atomic(&dir.join("report.md"), report(c)?.as_bytes())?;
    Ok(())
}

/// A table row: `first` (one or more cells), J, then the eight relative indices.
fn indices_row(
    s: &mut String,
    first: &str,
    rel: &indices::Relative,
    w: &indices::Weights,
) -> std::fmt::Result {
    use std::fmt::Write;
    write!(s, "| {first} | {:.4} |", indices::combined(rel, w))?;
    for v in rel.0 {
        write!(s, " {v:.4} |")?;
    }
    writeln!(s)
}

/// The learning arms the per-iteration tables show, with the reference of their J.
const PER_ITERATION: [(&str, &str); 4] = [("C3", "C1"), ("C4", "C1"), ("C5", "C2"), ("C6", "C1")];

/// Per iteration of each learning arm: J and the eight relative indices; the tracking errors'
/// 2-norms, the seconds on a limit and the learned feedforward's size at each reference step.
fn per_iteration(c: &Campaign, s: &mut String) -> anyhow::Result<()> {
    use std::fmt::Write;
    writeln!(s, "## Per iteration\n")?;
    writeln!(
        s,
        "For each learning arm: J and the eight relative indices; then the 2-norm of each \
         tracking error, sqrt(Ts sum e^2) in K s^0.5, the seconds each input spends on a limit, \
         and the learned feedforward's size at each reference step (max - min of Av_ff, N_ff \
         within {} s either side of it: the kick build-up).\n",
        crate::pid2018::learning::KICK_WINDOW
    )?;
    for (label, reference) in PER_ITERATION {
        let trials = c.by_label(label);
        let Some(first) = trials.first() else {
            continue;
        };
        let r = c.reference(reference);
        writeln!(s, "### {label} (J against {reference})\n")?;
        write!(s, "| iteration | J |")?;
        for n in indices::RELATIVE_NAMES {
            write!(s, " {n} |")?;
        }
        writeln!(s, "\n|---|---|{}", "---|".repeat(8))?;
        for t in trials {
            indices_row(s, &t.iteration.to_string(), &t.relative(&r)?, &c.weights)?;
        }
        let steps = first.reference_steps();
        write!(s, "\n| iteration | ‖e1‖ | ‖e2‖ | s on a limit (Av, N) |")?;
        for t in &steps {
            write!(s, " Av_ff at {t:.0} s |")?;
        }
        for t in &steps {
            write!(s, " N_ff at {t:.0} s |")?;
        }
        writeln!(s, "\n|---|---|---|---|{}", "---|".repeat(2 * steps.len()))?;
        for t in trials {
            let e = t.signals.error_norms();
            let lim = t.signals.seconds_on_limits(&crate::pid2018::INPUT_LIMITS);
            write!(
                s,
                "| {} | {:.4} | {:.4} | {:.0}, {:.0} |",
                t.iteration, e[0], e[1], lim[0], lim[1]
            )?;
            let kicks: Vec<[f64; 2]> = steps.iter().map(|at| t.kick(*at)).collect();
            for k in &kicks {
                write!(s, " {:.3} |", k[0])?;
            }
            for k in &kicks {
                write!(s, " {:.3} |", k[1])?;
            }
            writeln!(s)?;
        }
        writeln!(s)?;
    }
    Ok(())
}

/// The C4 variants: one `harness sweep` per option, each row against C4 itself.
fn variants(c: &Campaign, s: &mut String) -> anyhow::Result<()> {
    use std::fmt::Write;
    if c.variants.is_empty() {
        return Ok(());
    }
    writeln!(s, "## Variants of C4 (`harness sweep`)\n")?;
    writeln!(
        s,
        "The learning options that are not the paper's, each swept alone from C4 (gamma 0.1, tau \
         0, 20 iterations); J against C1. They are not defaults of C3-C5. Each block is \
         `harness sweep --base 1 --lffc 2 -n 20 --grid NAME=VALUES`.\n"
    )?;
    writeln!(
        s,
        "| option | value | J it 1 | J it 10 | J last | best J (iteration) | falls every iteration | RIAVU1, RIAVU2 last |"
    )?;
    writeln!(s, "|---|---|---|---|---|---|---|---|")?;
    // C4 itself as the first row, through the sweep's own record of a combination
    let c1 = c.reference("C1");
    if let Some(arm) = c.arms.iter().find(|a| a.label == "C4") {
        let records = c
            .by_label("C4")
            .iter()
            .map(|t| {
                let relative = t.relative(&c1)?;
                Ok(Record {
                    iteration: t.iteration,
                    j: indices::combined(&relative, &c.weights),
                    relative,
                })
            })
            .collect::<Result<Vec<_>, indices::IndexError>>()?;
        let c4 = Combination {
            combo: Vec::new(),
            arm: arm.clone(),
            records,
            failure: None,
        };
        variant_row(s, "(C4)", "defaults", &c4)?;
    }
    for sw in &c.variants {
        let axis = &sw.grid.axes[0];
        for comb in &sw.combinations {
            variant_row(s, &axis.name, &axis.texts[comb.combo[0]], comb)?;
        }
    }
    writeln!(s)?;
    Ok(())
}

/// One row of the variant table.
fn variant_row(s: &mut String, option: &str, value: &str, comb: &Combination) -> std::fmt::Result {
    use std::fmt::Write;
    let Some(last) = comb.records.last() else {
        return writeln!(
            s,
            "| {option} | {value} | failed: {} | | | | | |",
            comb.failure.clone().unwrap_or_default()
        );
    };
    let at10 = comb
        .records
        .iter()
        .find(|r| r.iteration == 10)
        .map_or("-".into(), |r| format!("{:.4}", r.j));
    let (best, at) = comb.best().unwrap_or((f64::NAN, 0));
    let failed = comb
        .failure
        .as_ref()
        .map_or(String::new(), |f| format!(" (stopped: {f})"));
    writeln!(
        s,
        "| {option} | {value} | {:.4} | {at10} | {:.4}{failed} | {best:.4} ({at}) | {} | {:.4}, {:.4} |",
        comb.records[0].j,
        last.j,
        if comb.falls() { "yes" } else { "no" },
        last.relative.0[6],
        last.relative.0[7]
    )
}

/// C6 on perturbed plants.
fn robustness(c: &Campaign, s: &mut String) -> anyhow::Result<()> {
    use std::fmt::Write;
    let Some(r) = &c.robust else { return Ok(()) };
    use crate::pid2018::robust::{J_TARGET, MAX_LAST_SHARE, MAX_RISE, Study};
    writeln!(
        s,
        "## Robustness: C6 on perturbed plants (`harness robust`)\n"
    )?;
    let (pass, stacked) = r.passing();
    writeln!(
        s,
        "C6's closed-loop model is the nominal plant's (the FMU's resource); each plant sets the \
         plant FMU's uncertainty factors named in its label (start 1) and starts from its own \
         steady state at the nominal inputs, its references offsets from its own steady \
         outputs (the lowest TSH reference column: what the scenario asks of it; at or below \
         0 K no superheat meets it); C1 runs once on it as the reference, and C6 learns {} \
         iterations. A plant passes when every iteration \
         completed, neither tracking error's 2-norm rose by more than {:.0} % from one \
         iteration to the next, both ended below {MAX_LAST_SHARE} of their first, and the \
         last J is at most {J_TARGET}. **C6 passes on {pass} of {n} plants.** With both \
         outputs' errors stacked into one 2-norm ||e|| (both in K; TSH's are about 13 times \
         Tsec_evap_out's, so ||e|| is almost all TSH's) it passes on {stacked} of {n} (the \
         last column). C6's settings were chosen on the nominal plant and the standard scenario \
         only, by the rule in `campaign.rs` (`C6_ITERATIONS`), which also says what this study \
         was run with before. Whether each level of the scenario is within a plant's reach \
         at steady state (inputs inside the limits meeting both references) is measured on \
         the plant's side: `cargo run --release -p fmu-plant --example scenario_reach -- \
         --robustness` (a test holds its verdicts on the standard scenario's plants).\n",
        r.iterations,
        (MAX_RISE - 1.0) * 100.0,
        n = r.outcomes.len()
    )?;
    s.push_str(&r.table());
    writeln!(s, "\n![C6 J by iteration on every plant](robust_j.svg)\n")?;
    let links: Vec<String> = r
        .outcomes
        .iter()
        .filter(|o| !o.iterations.is_empty())
        .map(|o| {
            format!(
                "[{}](robust/{}.svg)",
                o.perturbation.label,
                Study::file_stem(&o.perturbation.label)
            )
        })
        .collect();
    writeln!(
        s,
        "J and the error norms by iteration, one figure per plant: {}. Every iteration's \
         figures are in `robust.json`.\n",
        links.join(", ")
    )?;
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
        "| controller | against | paper's J | paper's indices, our weights | our J | our iteration |"
    )?;
    writeln!(s, "|---|---|---|---|---|---|")?;
    let desc = |l: &str| match l {
        "C3" => "C3 = C1 + BSN LFFC (m 9, gamma 0.1), iteration 10".to_string(),
        "C4" => "C4 = C1 + LPF LFFC (gamma 0.1, tau 0), iteration 20".to_string(),
        _ => format!(
            "C5 = PI* + LPF LFFC (gamma {C5_GAMMA}, tau {C5_TAU} s, our search), last iteration"
        ),
    };
    for (ctl, r, pj, tables) in PAPER {
        let pw = indices::combined(&indices::Relative(tables), &c.weights);
        let it = c
            .by_label(ctl)
            .last()
            .map_or("-".into(), |t| t.iteration.to_string());
        writeln!(
            s,
            "| {} | {r} | {pj:.4} | {pw:.4} | {} | {it} |",
            desc(ctl),
            fmt_j(c.j(ctl, r, None))
        )?;
    }
    writeln!(
        s,
        "| C2 (multivariable PID) | C1 | - | - | {} | - |",
        fmt_j(c.j("C2", "C1", None))
    )?;
    writeln!(
        s,
        "| PI* alone (C5 iteration 1, nothing learned yet) | C1 | - | - | {} | 1 |",
        fmt_j(c.j("C5", "C1", Some(1)))
    )?;
    let c6_it = c
        .by_label("C6")
        .last()
        .map_or("-".into(), |t| t.iteration.to_string());
    writeln!(
        s,
        "| C6 = C1 + index-optimal ILC (ours; target J <= 0.30 by iteration 10), iteration 10 | C1 \
         | - | - | {} | 10 |",
        fmt_j(c.j("C6", "C1", Some(10)))
    )?;
    writeln!(
        s,
        "| C6, last iteration | C1 | - | - | {} | {c6_it} |\n",
        fmt_j(c.j("C6", "C1", None))
    )?;
    writeln!(
        s,
        "The paper's J is the one it quotes; it does not follow from the paper's own eight \
         relative indices (its tables 1-3) with equal weights, and no one set of weights gives \
         all four. \"Paper's indices, our weights\" combines those tables with the weights \
         used here (above), as our J is combined: the like-for-like figure.\n"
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
            let first = format!("{} (it {}) | {reference}", arm.label, t.iteration);
            indices_row(&mut s, &first, &rel, &c.weights)?;
        }
    }
    writeln!(s, "\n## The shape of the paper's results\n")?;
    // C5 is the paper's comparison with C2 (its table 3 and convergence figure), and with C1.
    for (l, reference) in [
        ("C3", "C1"),
        ("C4", "C1"),
        ("C5", "C2"),
        ("C5", "C1"),
        ("C6", "C1"),
    ] {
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
        // the kick build-up, largest over the reference steps, at iteration 2 and the last
        if reference == "C1" && t.len() > 2 {
            let largest = |tr: &TrialResult| -> [f64; 2] {
                tr.reference_steps()
                    .iter()
                    .map(|at| tr.kick(*at))
                    .fold([0.0f64; 2], |m, k| [m[0].max(k[0]), m[1].max(k[1])])
            };
            let (a, b) = (largest(&t[1]), largest(&t[t.len() - 1]));
            let e = |tr: &TrialResult| tr.signals.error_norms();
            let (e1, el) = (e(&t[0]), e(&t[t.len() - 1]));
            writeln!(
                s,
                "  - its largest learned kick at a reference step: Av_ff {:.3} -> {:.3} %, N_ff \
                 {:.3} -> {:.3} Hz (iteration {} -> {}); tracking-error 2-norms ‖e1‖ {:.4} -> \
                 {:.4}, ‖e2‖ {:.4} -> {:.4} (iteration {} -> {})",
                a[0],
                b[0],
                a[1],
                b[1],
                t[1].iteration,
                t[t.len() - 1].iteration,
                e1[0],
                el[0],
                e1[1],
                el[1],
                t[0].iteration,
                t[t.len() - 1].iteration
            )?;
        }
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
        if !c.by_label("C6").is_empty() {
            writeln!(s, "C6 (C1 + index-optimal ILC), the same figures:\n")?;
            writeln!(s, "![C6 tracking](C6/tracking.svg)\n")?;
            writeln!(s, "![C6 feedback over iterations](C6/feedback.svg)\n")?;
            writeln!(s, "![C6 inputs](C6/inputs.svg)\n")?;
        }
    }
    per_iteration(c, &mut s)?;
    variants(c, &mut s)?;
    robustness(c, &mut s)?;
    writeln!(
        s,
        "Per-trial results: `C1.csv`, `C2.csv`, `C3_iterNN.csv`, `C4_iterNN.csv`, `C5_iterNN.csv`, `C6_iterNN.csv` \
         (fmpy's CSV format, with the references); every record in `summary.json`."
    )?;
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pid2018::campaign::tests::campaign;

    #[test]
    fn report_and_plots_are_written_with_the_paper_numbers() {
        let c = campaign();
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), &c).unwrap();
        let report = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
        for (_, _, pj, _) in PAPER {
            assert!(report.contains(&format!("{pj:.4}")), "{pj}");
        }
        // The paper's tables 1-3 with equal weights, by hand: C3 6.0762 / 8, C4 4.9207 / 8,
        // C5 against C2 5.8909 / 8 and against C1 4.0734 / 8.
        for (ctl, r, pj, pw) in [
            ("C3", "C1", 0.6536, "0.7595"),
            ("C4", "C1", 0.4902, "0.6151"),
            ("C5", "C2", 0.6947, "0.7364"),
            ("C5", "C1", 0.3744, "0.5092"),
        ] {
            assert!(
                report.lines().any(|l| l.starts_with(&format!("| {ctl} "))
                    && l.contains(&format!("| {r} | {pj:.4} | {pw} |"))),
                "{ctl} against {r}: {pw}"
            );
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
            "C6/tracking.svg",
            "C6/inputs.svg",
            "C1.csv",
            "C4_iter20.csv",
            "C3_iter04.csv",
        ] {
            assert!(dir.path().join(f).is_file(), "{f}");
        }
        assert!(!dir.path().join("C3_iter05.csv").exists());
        // per iteration: the synthetic trials step at 100, 300, 600 and 900 s
        assert!(report.contains("## Per iteration"));
        for t in [100, 300, 600, 900] {
            assert!(report.contains(&format!("Av_ff at {t} s")), "{t}");
        }
        assert!(!report.contains("Av_ff at 101 s"));
        let t4 = &c.by_label("C4")[19];
        let e = t4.signals.error_norms();
        assert!(
            report.contains(&format!("| 20 | {:.4} | {:.4} | 0, 0 |", e[0], e[1])),
            "{e:?}"
        );
    }
}
