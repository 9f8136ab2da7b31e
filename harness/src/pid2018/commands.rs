//! The work of the benchmark's subcommands of the `harness` binary (`learn`, `sweep`, `merge`, `tune`,
//! `benchmark`, `score`, `bench`, `soak`, `absolute-scenario`, `ssp-pack --pid2018`): the binary only
//! parses its arguments into these calls.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use serde::Serialize;

use crate::cosim::commands::{name_values_by, parse_parameters};
use crate::cosim::scenario::Scenario;
use crate::cosim::ssp;
use crate::cosim::system;
use crate::cosim::util::{keeping_previous, write_atomic};
use crate::pid2018::bench;
use crate::pid2018::campaign::{self, PAPER, Setup};
use crate::pid2018::indices::{self, Weights};
use crate::pid2018::learning::{self, Arm, progress_bar, reference_arm, run_arms};
use crate::pid2018::report;
use crate::pid2018::report::plots::{self, Panel, Series};
use crate::pid2018::score;
use crate::pid2018::shard;
use crate::pid2018::soak;
use crate::pid2018::sweep;
use crate::pid2018::tune::{self, load_pistar};
use crate::pid2018::{self, Fmus, Loop};

/// Where the FMUs, the scenario and the weights of J come from: the options every benchmark
/// command shares.
#[derive(Debug, Clone)]
pub struct Inputs {
    pub plant: PathBuf,
    pub controller: PathBuf,
    /// Take the plant and controller FMUs from this SSP (components `plant`, `controller`).
    pub system: Option<PathBuf>,
    /// Scenario with reference offsets (default scenarios/standard.csv).
    pub scenario: Option<PathBuf>,
    /// Weights of J, eight comma-separated numbers in the paper's order (default all 1).
    pub weights: Option<String>,
}

impl Inputs {
    /// The FMU files, and the unpacked SSP that holds them when `system` is given (keep it while
    /// the files are used).
    pub fn fmus(&self) -> Result<(Fmus, Option<ssp::Ssp>)> {
        let Some(sys) = &self.system else {
            return Ok((
                Fmus {
                    plant: self.plant.clone(),
                    controller: self.controller.clone(),
                },
                None,
            ));
        };
        let s = ssp::Ssp::open(sys)?;
        // These commands run the PID2018 loop with the SSP's FMUs and set the parameters
        // themselves: other wiring, another component or a binding beyond the shipped defaults
        // would be ignored without a word.
        if let Some(why) = not_the_pid2018_loop(&s.system) {
            bail!(
                "--system {}: {why}; this command runs the PID2018 loop of `ssp-pack --pid2018` \
                 with the SSP's two FMUs only (run this system with `harness simulate`)",
                sys.display()
            );
        }
        let path = |name: &str| -> Result<PathBuf> {
            let c = s
                .system
                .component(name)
                .ok_or_else(|| anyhow!("{}: no component `{name}`", sys.display()))?;
            Ok(s.fmu_path(c))
        };
        let f = Fmus {
            plant: path(pid2018::PLANT)?,
            controller: path(pid2018::CONTROLLER)?,
        };
        // the bindings in their variables' units, as `simulate` would apply them, against the
        // defaults; the connections likewise (the FMUs' descriptions are read only when a
        // binding or a connector names a unit)
        let connector_units = s
            .system
            .connectors
            .iter()
            .chain(s.system.components.iter().flat_map(|c| &c.connectors))
            .any(|k| k.unit.is_some());
        let mds = if connector_units || s.system.parameters.iter().any(|p| p.unit.is_some()) {
            vec![
                (pid2018::PLANT, system::open_fmu(&f.plant)?),
                (pid2018::CONTROLLER, system::open_fmu(&f.controller)?),
            ]
        } else {
            Vec::new()
        };
        let bound = s
            .system
            .parameters_in_variable_units(|name| {
                mds.iter()
                    .find(|(n, _)| *n == name)
                    .map(|(_, fmu)| fmu.model_description())
            })
            .map_err(|e| anyhow!("--system {}: {e}", sys.display()))?;
        // the loop these commands run connects the FMUs' values as they are: a connection
        // that converts between its connectors' units would be run unconverted
        if connector_units {
            let converted = s
                .system
                .connections_in_variable_units(|name| {
                    mds.iter()
                        .find(|(n, _)| *n == name)
                        .map(|(_, fmu)| fmu.model_description())
                })
                .map_err(|e| anyhow!("--system {}: {e}", sys.display()))?;
            if let Some(c) = converted
                .iter()
                .find(|c| c.factor != 1.0 || c.offset != 0.0)
            {
                bail!(
                    "--system {}: its connectors' units make the connection {} -> {} \
                     {} * v + {}, which this command does not apply (it runs the PID2018 loop \
                     with the FMUs' values as they are); run the SSP with `harness simulate`, \
                     which converts",
                    sys.display(),
                    c.start,
                    c.end,
                    c.factor,
                    c.offset
                );
            }
        }
        let defaults = pid2018::default_parameters();
        if let Some((given, b)) = s
            .system
            .parameters
            .iter()
            .zip(&bound)
            .find(|(_, b)| !defaults.contains(b))
        {
            let as_given = match &given.unit {
                Some(u) => format!(" (given as {} {} in {})", given.value, u.name, u.file),
                None => String::new(),
            };
            bail!(
                "--system {}: binds {} = {}{as_given}, which this command does not apply (it \
                 takes the FMUs from the SSP and sets their parameters itself); give it on the \
                 command line instead (--set {}={}, or the option that decides it, such as \
                 --base or --lffc), or run the SSP with `harness simulate`, which applies its \
                 bindings",
                sys.display(),
                b.target,
                b.value,
                b.target,
                b.value
            );
        }
        Ok((f, Some(s)))
    }

    pub fn weights(&self) -> Result<Weights> {
        let Some(text) = &self.weights else {
            return Ok(Weights::default());
        };
        let v: Vec<f64> = text
            .split(',')
            .map(|x| {
                x.trim()
                    .parse::<f64>()
                    .map_err(|_| anyhow!("--weights: `{x}` is not a number"))
            })
            .collect::<Result<_>>()?;
        let w: [f64; 8] = v
            .try_into()
            .map_err(|v: Vec<f64>| anyhow!("--weights: 8 values needed, got {}", v.len()))?;
        Ok(Weights::new(w)?)
    }

    /// The files the command reads, as given (an output there would destroy one).
    pub fn paths(&self) -> Vec<PathBuf> {
        self.named_paths().into_iter().map(|(p, _)| p).collect()
    }

    /// [`Inputs::paths`] with the option each comes from.
    fn named_paths(&self) -> Vec<(PathBuf, &'static str)> {
        let fmus = match &self.system {
            Some(s) => vec![(s.clone(), "--system")],
            None => vec![
                (self.plant.clone(), "--plant"),
                (self.controller.clone(), "--controller"),
            ],
        };
        fmus.into_iter()
            .chain([(self.scenario_path(), "--scenario")])
            .collect()
    }

    /// What an `--out` folder must not hold: these inputs and `more` (see
    /// `check_output_folder` in `cosim::util`), borrowed as [`Staged::new`] takes them.
    ///
    /// [`Staged::new`]: crate::cosim::util::Staged::new
    fn kept<'a>(
        named: &'a [(PathBuf, &'a str)],
        more: &[(&'a Path, &'a str)],
    ) -> Vec<(&'a Path, &'a str)> {
        named
            .iter()
            .map(|(p, o)| (p.as_path(), *o))
            .chain(more.iter().copied())
            .collect()
    }

    pub fn scenario_path(&self) -> PathBuf {
        self.scenario
            .clone()
            .unwrap_or_else(pid2018::standard_scenario_path)
    }

    pub fn scenario(&self) -> Result<Scenario> {
        Ok(Scenario::read(&self.scenario_path())?)
    }

    /// [`Inputs::scenario`] for a command that scores its trials: refused up front when it ends
    /// before the indices' windows do, which the trials would only find out at their end.
    pub fn scored_scenario(&self) -> Result<Scenario> {
        scored(
            self.scenario()?,
            &format!("--scenario {}", self.scenario_path().display()),
        )
    }
}

/// The scenario `sc` (named `given` in messages) for scored trials: refused when it ends before
/// the indices' windows do, with a warning when its steps miss the windows.
fn scored(sc: Scenario, given: &str) -> Result<Scenario> {
    let end = *sc.time.last().expect("a scenario has rows");
    if let Some((need, window)) = indices::short_of_windows(end, 1e-9) {
        bail!(
            "{given}: the scenario ends at {end} s, and the indices need it to run to {need} s \
             at least ({window} ends there)"
        );
    }
    // the loop's refusals of a missing reference and of a column it does not take, in that
    // order, come before any warning about the scenario
    let refs = pid2018::REFERENCE_OFFSETS.map(|(name, _)| (name, 0.0));
    sc.with_offsets(&refs).map_err(|e| anyhow!("{e}"))?;
    sc.check_columns(&pid2018::SYSTEM_INPUTS.map(|(c, _)| c))
        .map_err(|e| anyhow!("{e}"))?;
    if let Some(why) = windows_off_the_steps(&sc) {
        eprintln!("warning: {given}: {why}");
    }
    Ok(sc)
}

/// How `system` differs from the loop `ssp-pack --pid2018` writes (its two components and
/// their connections, unscaled), None when it is that loop.
fn not_the_pid2018_loop(system: &ssp::System) -> Option<String> {
    let mut names: Vec<&str> = system.components.iter().map(|c| c.name.as_str()).collect();
    names.sort_unstable();
    if names != [pid2018::CONTROLLER, pid2018::PLANT] {
        return Some(format!(
            "its components are [{}], not `{}` and `{}`",
            names.join(", "),
            pid2018::PLANT,
            pid2018::CONTROLLER
        ));
    }
    let mut want: Vec<(String, String)> = pid2018::LINKS
        .iter()
        .chain(&pid2018::SYSTEM_INPUTS)
        .chain(&pid2018::SYSTEM_OUTPUTS)
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    for c in &system.connections {
        let pair = (c.start.to_string(), c.end.to_string());
        match want.iter().position(|w| *w == pair) {
            Some(i) if c.factor == 1.0 && c.offset == 0.0 => {
                want.swap_remove(i);
            }
            Some(_) => return Some(format!("it scales the connection {} -> {}", pair.0, pair.1)),
            None => {
                return Some(format!(
                    "it connects {} -> {}, which the loop does not",
                    pair.0, pair.1
                ));
            }
        }
    }
    want.first()
        .map(|(a, b)| format!("it lacks the connection {a} -> {b}"))
}

/// Where a scenario's reference steps are not where the indices' ITAE windows start (spec §3
/// fixes the windows: `Tsec_evap_out` from 100 s, TSH from 300, 600 and 900 s), what a user
/// should know before reading RITAE and J of it; None for the standard scenario's steps.
fn windows_off_the_steps(sc: &Scenario) -> Option<String> {
    let steps = |name: &str| -> Vec<f64> {
        let Some(j) = sc.column(name) else {
            return Vec::new();
        };
        let (t, v) = (&sc.time, &sc.columns[j]);
        (1..t.len())
            .filter(|&i| v[i] != v[i - 1])
            .map(|i| t[i])
            .collect()
    };
    let mut found = Vec::new();
    let mut off = false;
    for (output, name) in [(1, "Tsec_evap_out_ref"), (2, "TSH_ref")] {
        let at = steps(name);
        let starts: Vec<f64> = crate::pid2018::indices::STANDARD_WINDOWS
            .iter()
            .filter(|w| w.0 == output)
            .map(|w| w.1)
            .collect();
        off |=
            at.len() != starts.len() || at.iter().zip(&starts).any(|(a, b)| (a - b).abs() > 1e-9);
        let list: Vec<String> = at.iter().map(|t| format!("{t}")).collect();
        found.push(if list.is_empty() {
            format!("{name} nowhere (it is constant)")
        } else {
            format!("{name} at [{}] s", list.join(", "))
        });
    }
    off.then(|| {
        format!(
            "its references change {} (ramps count at each row), but the ITAE indices keep the \
             benchmark's windows (ITAE1 from 100 s for 200 s, ITAE2 from 300, 600 and 900 s for \
             150, 150 and 300 s): RITAE and J weigh the errors there, not after this scenario's \
             steps",
            found.join(" and ")
        )
    })
}

/// Controller parameters that every benchmark command sets itself, and what sets them.
const HARNESS_SETS: [(&str, &str); 2] = [
    ("Ts", "the harness (it steps the loop every Ts = 1 s)"),
    ("trial_length", "the scenario (a trial runs to its end)"),
];

/// `set` without the controller parameters that `command` decides itself (`reserved`, with the
/// option that sets each): a `--set` of one would run something other than the labels say.
fn refuse_reserved(
    command: &str,
    set: &[String],
    reserved: &[(&str, &str)],
) -> Result<Vec<(String, String)>> {
    // `controller.X` reaches the same parameter as `X` (given both, it is given twice)
    let pairs = name_values_by(set, pid2018::bare_name)?;
    for (n, _) in &pairs {
        let bare = pid2018::bare_name(n);
        let by = reserved
            .iter()
            .chain(&HARNESS_SETS)
            .find(|(r, _)| *r == bare || (r.ends_with('*') && bare.starts_with(&r[..r.len() - 1])));
        if let Some((_, by)) = by {
            bail!("--set {n}: `{bare}` is set by {by} in `harness {command}`, not by --set");
        }
    }
    Ok(pairs)
}

/// What `harness learn` sets itself.
const LEARN_SETS: [(&str, &str); 7] = [
    ("controller", "--base"),
    ("lffc", "--lffc"),
    ("learn", "--lffc (the arm learns when it is not 0)"),
    ("memory_file", "--memory FILE"),
    ("gamma", "--gamma"),
    ("tau", "--tau"),
    ("bsn_m", "--bsn-m"),
];

/// What the campaign (`harness benchmark`) sets per arm.
const CAMPAIGN_SETS: [(&str, &str); 8] = [
    ("controller", "the campaign (each of C1..C6 is its own arm)"),
    ("lffc", "the campaign (each of C1..C6 is its own arm)"),
    ("learn", "the campaign (each of C1..C6 is its own arm)"),
    ("memory_file", "the campaign (each arm has its own)"),
    (
        "gamma",
        "the campaign (the paper's settings per arm; `harness learn --gamma` runs others)",
    ),
    (
        "tau",
        "the campaign (the paper's settings per arm; `harness learn --tau` runs others)",
    ),
    (
        "bsn_m",
        "the campaign (the paper's settings per arm; `harness learn --bsn-m` runs others)",
    ),
    (
        "PIstar_*",
        "`harness tune` (C5 runs the gains in target/tune/pistar.json)",
    ),
];

/// What `harness tune` sets itself.
const TUNE_SETS: [(&str, &str); 5] = [
    ("controller", "tune (it runs C1 and PI*)"),
    ("lffc", "tune (it tunes PI* without LFFC)"),
    ("learn", "tune (it tunes PI* without learning)"),
    ("memory_file", "tune (it does not learn)"),
    ("PIstar_*", "tune (these are the gains it tunes)"),
];

/// What `harness bench` sets itself.
const BENCH_SETS: [(&str, &str); 4] = [
    ("controller", "bench (it times C1 and the campaign)"),
    ("lffc", "bench (it times C1 and the campaign)"),
    ("learn", "bench (it times C1 and the campaign)"),
    ("memory_file", "bench (each arm has its own)"),
];

/// What makes a folder a previous `--out` of `learn`, `benchmark` and `robust`: the file each
/// writes, holding a key (or title) only it writes.
const LEARN_MARKER: crate::cosim::util::Marker = crate::cosim::util::Marker {
    file: "learn.json",
    holds: "\"steady_outputs\"",
};
const REPORT_MARKER: crate::cosim::util::Marker = crate::cosim::util::Marker {
    file: "report.md",
    holds: "# PID2018 campaign",
};
const ROBUST_MARKER: crate::cosim::util::Marker = crate::cosim::util::Marker {
    file: "robust.json",
    holds: "\"plants\"",
};

/// The learning arm of `harness learn` and `harness sweep`.
#[derive(Debug, Clone, Copy)]
pub struct ArmChoice {
    /// Base controller: 1 = C1, 2 = C2, 3 = PI*.
    pub base: i32,
    /// 0 = none, 1 = BSN, 2 = LPF.
    pub lffc: i32,
    pub iterations: usize,
    /// Reference controller of the relative indices (1 = C1, 2 = C2).
    pub reference: i32,
}

/// `harness learn`.
#[derive(Debug, Clone)]
pub struct Learn {
    pub arm: ArmChoice,
    /// The LFFC's gain, low-pass time constant and B-spline half support; `None` is the
    /// default (0.1, 0 s, 9 samples).
    pub gamma: Option<f64>,
    pub tau: Option<f64>,
    pub bsn_m: Option<i32>,
    /// Extra controller parameters NAME=VALUE.
    pub set: Vec<String>,
    /// Learning memory to resume from (if it exists) and to update at the end.
    pub memory: Option<PathBuf>,
    pub out: Option<PathBuf>,
}

/// `harness learn`: one arm of N iterations against its reference controller.
pub fn learn(inputs: &Inputs, req: &Learn) -> Result<()> {
    let ArmChoice {
        base: controller,
        lffc,
        iterations,
        reference,
    } = req.arm;
    let mut extra = refuse_reserved("learn", &req.set, &LEARN_SETS)?;
    // --set values reach the reference controller too (which does not learn)
    sweep::refuse_ignored_sets(
        &extra,
        &[lffc],
        &[controller, reference],
        &format!("with --base {controller}, --lffc {lffc} and --reference {reference}"),
    )?;
    if iterations == 0 {
        bail!("-n 0: learning needs at least one iteration");
    }
    if req.memory.is_some() && lffc == 0 {
        bail!("--memory: only an arm that learns (--lffc 1 to 4) has a memory");
    }
    // as sweep's --grid: an option the chosen LFFC ignores would label a run it did not make
    let given = [
        ("gamma", req.gamma.is_some()),
        ("tau", req.tau.is_some()),
        ("bsn_m", req.bsn_m.is_some()),
    ];
    for (name, _) in given.iter().filter(|(_, g)| *g) {
        if let Some(needs) = sweep::needs_other_lffc(name, lffc) {
            bail!(
                "--{}: `{name}` only acts with {needs}; with --lffc {lffc} it would change nothing",
                name.replace('_', "-")
            );
        }
    }
    let gamma = req.gamma.unwrap_or(learning::DEFAULT_GAMMA);
    let tau = req.tau.unwrap_or(learning::DEFAULT_TAU);
    let bsn_m = req.bsn_m.unwrap_or(learning::DEFAULT_BSN_M);
    for (opt, name, x) in [
        ("--gamma", "gamma", gamma),
        ("--tau", "tau", tau),
        ("--bsn-m", "bsn_m", f64::from(bsn_m)),
    ] {
        if let Some(why) = learning::out_of_range(name, x) {
            bail!("{opt} {x}: {why}");
        }
    }
    if controller == 3 {
        // the same PI* as the campaign's C5; --set values still win
        extra.splice(0..0, tune::pistar_settings()?);
    }
    let arm = Arm {
        label: format!("controller {controller} lffc {lffc}"),
        controller,
        lffc,
        gamma,
        tau,
        bsn_m,
        iterations,
        extra,
        memory: req.memory.clone(),
    };
    let named = inputs.named_paths();
    let memory: Vec<(&Path, &str)> = req
        .memory
        .iter()
        .map(|m| (m.as_path(), "--memory"))
        .collect();
    let keep = Inputs::kept(&named, &memory);
    let (f, _keep) = inputs.fmus()?;
    run_learn(
        &f,
        &inputs.scored_scenario()?,
        &arm,
        reference,
        req.out.as_deref().map(|o| (o, keep.as_slice())),
        inputs.weights()?,
    )
}

#[derive(Serialize)]
struct IterRecord {
    iteration: usize,
    #[serde(rename = "J")]
    j: f64,
    indices: serde_json::Map<String, serde_json::Value>,
    fb_norm: [f64; 2],
    ff_norm: [f64; 2],
}

/// `harness learn` on opened inputs: print one line per iteration with J and the eight
/// relative indices; with `out`, write the CSVs, `learn.json` and the figures there.
pub fn run_learn(
    fmus: &pid2018::Fmus,
    offsets: &Scenario,
    arm: &Arm,
    reference: i32,
    out: Option<(&Path, &[(&Path, &str)])>,
    w: Weights,
) -> anyhow::Result<()> {
    // checked before the trials run (not holding one of `out`'s inputs), written
    // all-or-nothing after them
    let staged = out
        .map(|(d, keep)| crate::cosim::util::Staged::new(d, "--out", LEARN_MARKER, keep))
        .transpose()?;
    let out = out.map(|(d, _)| d);
    let lp = Loop::open(fmus)?;
    let (sc, y0) = lp.scenario_for(offsets, &arm.extra)?;
    // extra settings (e.g. C1 gains) apply to the reference controller as well
    let ref_arm = reference_arm(reference, &arm.extra);
    let pb = progress_bar(arm.iterations as u64 + 1);
    let tick = |_: &str, _: usize| pb.inc(1);
    let mut res = run_arms(&lp, &sc, &[ref_arm, arm.clone()], true, &tick)?;
    pb.finish_and_clear();
    let trials = res.pop().expect("two arms");
    let reference_trial = res.pop().expect("two arms").remove(0);
    let reference_abs = reference_trial.absolute;
    let mut recs = Vec::new();
    let mut lines = Vec::new();
    for t in &trials {
        let rel = t.relative(&reference_abs)?;
        let j = indices::combined(&rel, &w);
        lines.push(format!(
            "{:>4} {:>8.4} {}",
            t.iteration,
            j,
            rel.0
                .iter()
                .map(|v| format!("{v:>15.4}"))
                .collect::<String>()
        ));
        recs.push(IterRecord {
            iteration: t.iteration,
            j,
            indices: rel.to_map(),
            fb_norm: t.fb_norm,
            ff_norm: t.ff_norm,
        });
        if let Some(st) = &staged {
            let dir = st.path();
            t.table
                .write_csv(&dir.join(format!("iteration_{:02}.csv", t.iteration)))?;
        }
    }
    if let (Some(st), Some(target)) = (staged, out) {
        let dir = st.path();
        let ref_name = format!("C{reference}");
        let base = match arm.controller {
            1 => "C1",
            2 => "C2",
            _ => "PI*",
        };
        let lffc = match arm.lffc {
            1 => " + BSN",
            2 => " + LPF",
            _ => "",
        };
        let name = format!("{base}{lffc}");
        report::write_trial_plots(dir, &reference_trial, &ref_name, &trials, &name)?;
        let x: Vec<f64> = recs.iter().map(|r| r.iteration as f64).collect();
        let y: Vec<f64> = recs.iter().map(|r| r.j).collect();
        plots::panels(
            &dir.join("j_iterations.svg"),
            &[Panel {
                title: format!("J against {ref_name} by iteration: {}", arm.label),
                x_label: "iteration".into(),
                y_label: "J".into(),
                series: vec![Series::new("J", &x, &y)],
            }],
        )
        .map_err(|e| anyhow::anyhow!("j_iterations.svg: {e}"))?;
        let json = serde_json::json!({
            "arm": arm,
            "reference": format!("C{reference}"),
            "weights": w.0,
            "steady_outputs": [y0.0, y0.1],
            "iterations": recs,
        });
        write_atomic(
            &dir.join("learn.json"),
            serde_json::to_string_pretty(&json)?.as_bytes(),
        )?;
        st.commit()
            .with_context(|| format!("--out {}", target.display()))?;
        eprintln!("wrote {}", target.display());
    }
    // the files first: a closed stdout ends the process at its first print
    println!(
        "{:>4} {:>8} {}",
        "iter",
        "J",
        indices::RELATIVE_NAMES
            .iter()
            .map(|n| format!("{n:>15}"))
            .collect::<String>()
    );
    for l in lines {
        println!("{l}");
    }
    Ok(())
}

/// How `harness sweep` runs: whole, one shard (`--shard K/N`), or not at all (`--dry-run`).
#[derive(Debug, Clone, Default)]
pub struct SweepMode {
    /// `K/N` as given.
    pub shard: Option<String>,
    pub dry_run: bool,
}

/// `harness sweep`: every combination of the `grid` axes (`NAME=V1,V2,...`) over the arm.
pub fn sweep(
    inputs: &Inputs,
    arm: ArmChoice,
    grid: &[String],
    set: &[String],
    out: Option<&Path>,
    parallel: bool,
    mode: &SweepMode,
) -> Result<()> {
    let shard = mode.shard.as_deref().map(shard::Shard::parse).transpose()?;
    let named = inputs.named_paths();
    let keep = Inputs::kept(&named, &[]);
    let set = name_values_by(set, pid2018::bare_name)?;
    let weights = inputs.weights()?;
    let offsets = inputs.scored_scenario()?;
    let scenario = inputs.scenario_path();
    let (f, _keep) = inputs.fmus()?;
    let req = sweep::Request {
        base: arm.base,
        lffc: arm.lffc,
        iterations: arm.iterations,
        reference: arm.reference,
        grid,
        set: &set,
        weights,
        parallel,
        out,
        keep: &keep,
    };
    let label = scenario.display().to_string();
    match shard {
        _ if mode.dry_run => shard::cli_plan(
            shard::Inputs {
                fmus: &f,
                scenario: &scenario,
            },
            req,
            shard,
        ),
        Some(s) => {
            let files = shard::Inputs {
                fmus: &f,
                scenario: &scenario,
            };
            shard::cli_shard(files, &offsets, &label, req, s)
        }
        None => sweep::cli_sweep(&f, &offsets, &label, req),
    }
}

/// `harness merge`: the parts of a sharded sweep as the unsplit sweep's files.
pub fn merge(parts: &[PathBuf], out: Option<&Path>) -> Result<()> {
    shard::cli_merge(parts, out)
}

/// `harness tune`: PI*'s gains into `out`.
pub fn tune(inputs: &Inputs, max_iters: u64, out: &Path, set: &[String]) -> Result<()> {
    keeping_previous(out, || tune_into(inputs, max_iters, out, set))
}

fn tune_into(inputs: &Inputs, max_iters: u64, out: &Path, set: &[String]) -> Result<()> {
    let common = refuse_reserved("tune", set, &TUNE_SETS)?;
    sweep::refuse_ignored_sets(
        &common,
        &[0],
        &[1, 3],
        "in `harness tune` (C1 and PI*, no LFFC)",
    )?;
    let given = inputs.paths();
    let given: Vec<&Path> = given.iter().map(PathBuf::as_path).collect();
    let (f, _keep) = inputs.fmus()?;
    tune::cli_tune(
        &f,
        &inputs.scored_scenario()?,
        &given,
        max_iters,
        out,
        &common,
        inputs.weights()?,
    )
}

/// `harness benchmark`: the campaign into `out`.
pub fn benchmark(
    inputs: &Inputs,
    out: &Path,
    parallel: bool,
    extended: bool,
    set: &[String],
) -> Result<()> {
    let common = refuse_reserved("benchmark", set, &CAMPAIGN_SETS)?;
    let named = inputs.named_paths();
    let (f, _keep) = inputs.fmus()?;
    run_benchmark(
        &f,
        &inputs.scored_scenario()?,
        (out, &Inputs::kept(&named, &[])),
        &Run { parallel, extended },
        &common,
        inputs.weights()?,
    )
}

/// How a campaign runs: in parallel or not; with the variant table and robustness study or
/// only the C1-C6 arms.
#[derive(Debug, Clone, Copy)]
pub struct Run {
    pub parallel: bool,
    pub extended: bool,
}

/// `harness benchmark` on opened inputs: run the campaign, write its files, print the J table.
/// `out` is the folder and the inputs it must not hold.
pub fn run_benchmark(
    fmus: &pid2018::Fmus,
    offsets: &Scenario,
    (out, keep): (&Path, &[(&Path, &str)]),
    how: &Run,
    common: &[(String, String)],
    weights: Weights,
) -> anyhow::Result<()> {
    let staged = crate::cosim::util::Staged::new(out, "--out", REPORT_MARKER, keep)?;
    let lp = Loop::open(fmus)?;
    let (pistar, src) = load_pistar()?;
    let total = campaign::trial_count(&campaign::arms(pistar.as_ref(), common), how.extended);
    let pb = crate::pid2018::learning::progress_bar(total as u64);
    let tick = |label: &str, i: usize| {
        pb.set_message(format!("{label} {i}"));
        pb.inc(1);
    };
    let setup = Setup {
        pistar: pistar.as_ref(),
        pistar_source: src,
        common,
        weights,
        extended: how.extended,
    };
    let c = campaign::run(&lp, offsets, setup, how.parallel, &tick)?;
    pb.finish_and_clear();
    // a campaign with a failed arm is not a result: the previous folder stays as it was
    let failed: Vec<&str> = c.failures.iter().flatten().map(String::as_str).collect();
    if !failed.is_empty() {
        bail!(
            "{} (nothing written; {} is as it was)",
            failed.join("; "),
            out.display()
        );
    }
    report::write(staged.path(), &c)?;
    staged
        .commit()
        .with_context(|| format!("--out {}", out.display()))?;
    println!("{:<44} {:>8} {:>8}", "controller", "against", "J");
    for (ctl, r, pj, tables) in PAPER {
        let pw = indices::combined(&indices::Relative(tables), &c.weights);
        println!(
            "{:<44} {:>8} {:>8.4}   (paper {pj:.4}; its indices, these weights {pw:.4})",
            format!("{ctl} last iteration"),
            r,
            c.j(ctl, r, None)?
        );
    }
    println!("{:<44} {:>8} {:>8.4}", "C2", "C1", c.j("C2", "C1", None)?);
    println!(
        "{:<44} {:>8} {:>8.4}   (target 0.30)",
        "C6 iteration 10",
        "C1",
        c.j("C6", "C1", Some(10))?
    );
    println!(
        "{:<44} {:>8} {:>8.4}",
        "C6 last iteration",
        "C1",
        c.j("C6", "C1", None)?
    );
    if let Some(r) = &c.robust {
        let (pass, stacked) = r.passing();
        println!(
            "robustness: C6 passes on {pass} of {} plants (J <= {} against C1 on the same plant, \
             each error's 2-norm converging), on {stacked} with both errors stacked (mostly \
             TSH's); table in report.md",
            r.outcomes.len(),
            crate::pid2018::robust::J_TARGET
        );
    }
    println!(
        "wrote {} (campaign {:.1} s wall)",
        out.join("report.md").display(),
        c.wall_seconds
    );
    Ok(())
}

/// `harness robust`.
#[derive(Debug, Clone)]
pub struct Robust {
    /// C6's learning iterations on each plant.
    pub iterations: usize,
    /// The factor levels: each factor alone at each, then all at each.
    pub levels: Vec<f64>,
    /// Controller parameters NAME=VALUE for C6 and its C1 reference.
    pub set: Vec<String>,
    pub out: Option<PathBuf>,
    pub parallel: bool,
}

/// What `harness robust` sets itself, besides the campaign's.
const ROBUST_SETS: [(&str, &str); 1] = [(
    "plant.factor_*",
    "--levels (each plant of the study has its own factors)",
)];

pub fn robust(inputs: &Inputs, req: &Robust) -> Result<()> {
    let reserved: Vec<(&str, &str)> = CAMPAIGN_SETS.iter().chain(&ROBUST_SETS).copied().collect();
    let common = refuse_reserved("robust", &req.set, &reserved)?;
    sweep::refuse_ignored_sets(
        &common,
        &[4],
        &[1],
        "in `harness robust` (C6: C1 with the index-optimal ILC, and C1)",
    )?;
    if req.iterations < 2 {
        bail!(
            "-n {}: convergence needs at least two iterations",
            req.iterations
        );
    }
    if req.levels.is_empty() {
        bail!("--levels: give at least one factor level, e.g. 0.8,1.2");
    }
    // as sweep's --grid: a level twice would run every plant twice
    for (i, k) in req.levels.iter().enumerate() {
        if req.levels[..i].contains(k) {
            bail!("--levels {k}: the level is given twice; each level once");
        }
    }
    // level 1 is every factor's start value: six more runs of the nominal plant under other names
    if req.levels.contains(&1.0) {
        bail!(
            "--levels 1: a factor at 1 is the nominal plant, which the study always runs (its \
             `nominal` row); give levels other than 1"
        );
    }
    let named = inputs.named_paths();
    let staged = req
        .out
        .as_deref()
        .map(|d| {
            crate::cosim::util::Staged::new(d, "--out", ROBUST_MARKER, &Inputs::kept(&named, &[]))
        })
        .transpose()?;
    let (f, _keep) = inputs.fmus()?;
    let offsets = inputs.scored_scenario()?;
    let weights = inputs.weights()?;
    let lp = Loop::open(&f)?;
    // every level within each factor's declared range, as the plant FMU states it
    let md = lp.plant.model_description();
    for name in crate::pid2018::robust::FACTORS {
        let Some(fmi2::model_description::VariableType::Real(a)) =
            md.variable(name).map(|v| &v.kind)
        else {
            bail!(
                "the plant FMU ({}) has no Real parameter `{name}`: `harness robust` needs a \
                 plant with the uncertainty factors",
                md.model_name
            );
        };
        let (lo, hi) = (
            a.min.unwrap_or(f64::NEG_INFINITY),
            a.max.unwrap_or(f64::INFINITY),
        );
        if let Some(k) = req.levels.iter().find(|k| !(lo..=hi).contains(*k)) {
            bail!(
                "--levels {k}: each level must lie in [{lo}, {hi}] (the plant's range of `{name}`)"
            );
        }
    }
    let mut c6 = campaign::arms(None, &common)
        .into_iter()
        .find(|a| a.label == "C6")
        .expect("the campaign has C6");
    c6.iterations = req.iterations;
    let plants = crate::pid2018::robust::perturbations(&req.levels);
    let pb = progress_bar((plants.len() * req.iterations) as u64);
    let tick = |label: &str, i: usize| {
        pb.set_message(format!("{label} {i}"));
        pb.inc(1);
    };
    let study =
        crate::pid2018::robust::run(&lp, &offsets, &plants, &c6, &weights, req.parallel, &tick)?;
    pb.finish_and_clear();
    print!("{}", study.table());
    let (pass, stacked) = study.passing();
    println!(
        "C6 passes on {pass} of {} plants (converging: no rise of either error's 2-norm above {} \
         x, the last below {} of the first; J <= {} against C1 on the same plant), on {stacked} \
         with both outputs' errors stacked into one norm (mostly TSH's); {:.1} s wall",
        study.outcomes.len(),
        crate::pid2018::robust::MAX_RISE,
        crate::pid2018::robust::MAX_LAST_SHARE,
        crate::pid2018::robust::J_TARGET,
        study.wall_seconds
    );
    if let (Some(staged), Some(out)) = (staged, &req.out) {
        study.write(staged.path())?;
        staged
            .commit()
            .with_context(|| format!("--out {}", out.display()))?;
        println!("wrote {}", out.join("robust.md").display());
    }
    // A plant that misses the test, has no steady state, or whose trial C6 drives to a failure,
    // is a result, as a failed combination is in a sweep; every plant failing (a setting every
    // run refuses) is the command's failure.
    let failed: Vec<String> = study
        .outcomes
        .iter()
        .filter_map(|o| {
            o.failure
                .as_ref()
                .map(|f| format!("{}: {f}", o.perturbation.label))
        })
        .collect();
    if failed.len() == study.outcomes.len() {
        bail!(
            "the runs failed on {} of {} plants (their rows are incomplete): {}",
            failed.len(),
            study.outcomes.len(),
            failed.join("; ")
        );
    }
    Ok(())
}

/// `harness score`.
#[derive(Debug, Clone)]
pub struct Score {
    /// The run: a CSV with `time` first.
    pub run: PathBuf,
    /// Reference controller run now on the FMUs (1 = C1, 2 = C2), unless `reference_run`.
    pub reference: i32,
    /// A recorded run of the reference controller.
    pub reference_run: Option<PathBuf>,
    /// ROLE=COLUMN options for the run and for the reference run.
    pub columns: Vec<String>,
    pub reference_columns: Vec<String>,
    /// Sampling time of the indices, s.
    pub ts: f64,
    /// Also write the scores as JSON here.
    pub json: Option<PathBuf>,
    /// `plant.NAME=VALUE` for the reference run now.
    pub set: Vec<String>,
}

/// `harness score`: the indices of a recorded run against C1 or C2.
pub fn score(inputs: &Inputs, req: &Score) -> Result<()> {
    // the file is written after the scores: a failure wrote nothing
    match &req.json {
        Some(j) => keeping_previous(j, || score_into(inputs, req)),
        None => score_into(inputs, req),
    }
}

fn score_into(inputs: &Inputs, req: &Score) -> Result<()> {
    if let Some(j) = &req.json {
        let given = inputs.paths();
        let mut inputs: Vec<&Path> = given.iter().map(PathBuf::as_path).collect();
        inputs.push(req.run.as_path());
        inputs.extend(req.reference_run.as_deref());
        crate::cosim::util::check_output_file(j, "--json", &inputs)?;
    }
    let set = name_values_by(&req.set, pid2018::bare_name)?;
    let prefix = format!("{}.", pid2018::PLANT);
    if let Some((n, _)) = set.iter().find(|(n, _)| !n.starts_with(&prefix)) {
        bail!(
            "--set {n}: score sets only the plant's parameters ({prefix}NAME) for the reference \
             run; the reference controller is the benchmark's C1 or C2 (for another baseline, \
             record it and give --reference-run)"
        );
    }
    let (f, _keep) = inputs.fmus()?;
    let source = match &req.reference_run {
        Some(path) => score::ReferenceRun::Recorded {
            path,
            columns: &req.reference_columns,
        },
        None => score::ReferenceRun::Live {
            fmus: &f,
            controller: req.reference,
            // an SSP is unpacked to a temporary directory: name the file the user gave
            source: match &inputs.system {
                Some(sys) => sys.display().to_string(),
                None => f.plant.display().to_string(),
            },
            plant_settings: &set,
        },
    };
    score::cli_score(
        &req.run,
        source,
        &inputs.scored_scenario()?,
        &req.columns,
        req.ts,
        inputs.weights()?,
        req.json.as_deref(),
    )
}

/// Refuses `--weights` for `cmd`, which uses no weights (`why`): the option is shared with the
/// commands that compute J, and taking it without a word would suggest it acted.
fn refuse_weights(inputs: &Inputs, cmd: &str, why: &str) -> Result<()> {
    match &inputs.weights {
        Some(w) => {
            bail!("--weights {w}: `harness {cmd}` uses no weights ({why}); leave the option out")
        }
        None => Ok(()),
    }
}

/// `harness bench`: timings, printed.
pub fn bench(inputs: &Inputs, with_campaign: bool, repeat: usize, set: &[String]) -> Result<()> {
    let common = refuse_reserved("bench", set, &BENCH_SETS)?;
    refuse_weights(inputs, "bench", "it times trials and scores none")?;
    let (f, _keep) = inputs.fmus()?;
    bench::cli_bench(
        &f,
        &inputs.scenario()?,
        &inputs.scenario_path(),
        with_campaign,
        repeat,
        &common,
    )
}

/// `harness soak`.
#[derive(Debug, Clone, Copy)]
pub struct Soak {
    pub trials: usize,
    /// Trial length, s (the scenario's end by default).
    pub length: Option<f64>,
    /// 0 = no learning, 1 = BSN, 2 = LPF.
    pub lffc: i32,
    /// The largest growth of the resident size after trial 100, MB.
    pub max_rss_growth_mb: f64,
}

/// `harness soak`: many closed-loop trials in this process; fails on memory growth or a leaked
/// file descriptor.
pub fn soak(inputs: &Inputs, req: &Soak) -> Result<()> {
    refuse_weights(inputs, "soak", "it scores no trial")?;
    let (f, _keep) = inputs.fmus()?;
    soak::cli_soak(
        &f,
        &inputs.scenario()?,
        req.trials,
        req.length,
        req.lffc,
        req.max_rss_growth_mb,
    )
}

/// `harness absolute-scenario`: the scenario's reference offsets plus this plant's steady
/// outputs, written to `output`.
pub fn absolute_scenario(fmus: &Fmus, scenario: Option<&Path>, output: &Path) -> Result<()> {
    keeping_previous(output, || absolute_scenario_into(fmus, scenario, output))
}

fn absolute_scenario_into(fmus: &Fmus, scenario: Option<&Path>, output: &Path) -> Result<()> {
    let p = scenario.map_or_else(pid2018::standard_scenario_path, Path::to_path_buf);
    crate::cosim::util::check_output_file(
        output,
        "--output",
        &[&p, &fmus.plant, &fmus.controller],
    )?;
    // its result is the scenario of trials that are scored, refused as the commands that score
    // refuse it
    let offsets = scored(Scenario::read(&p)?, &format!("scenario {}", p.display()))?;
    let lp = Loop::open(fmus)?;
    let (abs, y0) = lp.scenario_for(&offsets, &[])?;
    abs.write(output).map_err(|e| anyhow!("--output {e}"))?;
    eprintln!(
        "wrote {} (Tsec_evap_out(0) = {} degC, TSH(0) = {} K)",
        output.display(),
        y0.0,
        y0.1
    );
    Ok(())
}

/// `harness ssp-pack --pid2018`: the benchmark's system with its default parameters, `params`
/// (`comp.var=VALUE`) added or replacing them.
pub fn ssp_pack(output: &Path, plant: &Path, controller: &Path, params: &[String]) -> Result<()> {
    crate::cosim::util::check_output_file(output, "--output", &[plant, controller])?;
    let p = system::open_fmu(plant)?;
    let c = system::open_fmu(controller)?;
    let mds = vec![
        (pid2018::PLANT.to_string(), p.model_description().clone()),
        (
            pid2018::CONTROLLER.to_string(),
            c.model_description().clone(),
        ),
    ];
    let mut parameters = pid2018::default_parameters();
    for extra in parse_parameters(&mds, params)? {
        parameters.retain(|q| q.target != extra.target);
        parameters.push(extra);
    }
    let sys = pid2018::system_description(&mds[0].1, &mds[1].1, parameters)
        .map_err(|e| anyhow!("{e}"))?;
    // a binding only sets a start value, which the connection driving the input overrides
    if let Some((b, c)) = sys.parameters.iter().find_map(|b| {
        sys.connections
            .iter()
            .find(|c| c.end == b.target)
            .map(|c| (b, c))
    }) {
        let by = match &c.start.element {
            Some(_) => c.start.to_string(),
            None => format!("the system input {} (the scenario)", c.start),
        };
        bail!(
            "--param {}: the input is driven by {by}; a binding would only set its start value, \
             which the connection overrides",
            b.target
        );
    }
    ssp::write(
        output,
        &sys,
        &[plant.to_path_buf(), controller.to_path_buf()],
    )?;
    eprintln!("wrote {}", output.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scenario_whose_steps_miss_the_itae_windows_is_named() {
        let standard = Scenario::read(&pid2018::standard_scenario_path()).unwrap();
        assert_eq!(windows_off_the_steps(&standard), None);
        // TSH's second step moved from 600 to 650 s
        let moved = Scenario::parse(
            "time,Tsec_evap_out_ref,TSH_ref\n0,0,0\n100,0,0\n100,-0.1,0\n300,-0.1,0\n\
             300,-0.1,-2.5\n650,-0.1,-2.5\n650,-0.1,-5\n900,-0.1,-5\n900,-0.1,-2.5\n\
             1200,-0.1,-2.5\n",
        )
        .unwrap();
        let why = windows_off_the_steps(&moved).expect("named");
        assert!(
            why.contains("Tsec_evap_out_ref at [100] s")
                && why.contains("TSH_ref at [300, 650, 900] s"),
            "{why}"
        );
        // no reference columns: no steps at all
        let flat = Scenario::parse("time,Tc_sec_in\n0,30\n1200,30\n").unwrap();
        let why = windows_off_the_steps(&flat).expect("named");
        assert!(why.contains("TSH_ref nowhere (it is constant)"), "{why}");
    }
}
