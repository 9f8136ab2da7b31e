//! `harness sweep`: a grid of controller and LFFC settings, one learning arm per combination.
//!
//! Every combination of the grid's axes (their cartesian product, the first axis slowest) is
//! one [`Arm`] of N iterations, run with the reference controller through
//! [`learning::run_arms_with`]: each arm carries its own memory file, so the arms run in
//! parallel with records identical to a serial run, and a combination whose trial fails is
//! reported with its message while the others are kept. Of each trial only its iteration and
//! absolute indices are kept, so a large grid does not hold every trial's recorded table.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use anyhow::{Result, anyhow, bail};
use fmi2::model_description::{
    BaseType, Causality, ModelDescription, ScalarVariable, Variability, VariableType,
};
use serde_json::json;

use crate::cosim::scenario::Scenario;
use crate::cosim::ssp::{Type, Value};
use crate::pid2018::indices::{self, Absolute, Relative, Weights};
use crate::pid2018::learning::{self, Arm};
use crate::pid2018::report::plots::{self, Panel, Series};
use crate::pid2018::{self, Loop};

/// Controller parameters that the sweep sets itself, and what sets them.
const RESERVED: [(&str, &str); 6] = [
    ("controller", "--base"),
    ("lffc", "--lffc"),
    ("learn", "--lffc (an arm learns when it is not 0)"),
    ("memory_file", "the sweep (each combination has its own)"),
    ("Ts", "the harness (it steps the loop every Ts = 1 s)"),
    ("trial_length", "the scenario (a trial runs to its end)"),
];

/// One grid axis: a controller parameter and its values (as given, and parsed).
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub name: String,
    pub texts: Vec<String>,
    pub values: Vec<Value>,
}

/// The axes of a sweep; its combinations are their cartesian product.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    pub axes: Vec<Axis>,
}

/// `NAME=V1,V2,...` split into the name and its value texts (syntax only; see [`Grid::new`]).
pub fn parse_axis(spec: &str) -> Result<(String, Vec<String>)> {
    let (name, list) = spec
        .split_once('=')
        .ok_or_else(|| anyhow!("--grid `{spec}`: expected NAME=V1,V2,..."))?;
    let name = name.trim();
    if name.is_empty() {
        bail!("--grid `{spec}`: the parameter name is empty");
    }
    let values: Vec<String> = list.split(',').map(|v| v.trim().to_string()).collect();
    if values.iter().all(String::is_empty) {
        bail!("--grid {name}: no values (give {name}=V1,V2,...)");
    }
    if let Some(k) = values.iter().position(String::is_empty) {
        bail!(
            "--grid {name}: value {} of {} is empty in `{list}`",
            k + 1,
            values.len()
        );
    }
    Ok((name.to_string(), values))
}

/// The controller parameter `name`, if the sweep may set it (`what` names the option).
fn parameter<'a>(md: &'a ModelDescription, what: &str, name: &str) -> Result<&'a ScalarVariable> {
    if let Some((_, by)) = RESERVED.iter().find(|(n, _)| *n == name) {
        bail!("{what} {name}: `{name}` is set by {by}, not by {what}");
    }
    // every combination shares one scenario, its references from one steady state
    if what == "--grid" && pid2018::NOMINAL_INPUTS.iter().any(|(_, n)| *n == name) {
        bail!(
            "--grid {name}: `{name}` moves the steady state the references start from, which all \
             combinations share; give it with --set (one sweep per value)"
        );
    }
    let v = md.variable(name).ok_or_else(|| {
        anyhow!(
            "{what} {name}: the controller FMU ({}) has no parameter `{name}` (`harness info` \
             lists its variables)",
            md.model_name
        )
    })?;
    if v.causality() != Causality::Parameter || v.variability() == Variability::Constant {
        bail!(
            "{what} {name}: `{name}` is not a tunable parameter of the controller (causality \
             {:?}, variability {:?})",
            v.causality(),
            v.variability()
        );
    }
    Ok(v)
}

/// `text` parsed as `v`'s type and checked against its declared min and max.
fn value_of(v: &ScalarVariable, what: &str, text: &str) -> Result<Value> {
    let name = &v.name;
    let ty = match v.base_type() {
        BaseType::Real => Type::Real,
        BaseType::Integer => Type::Integer,
        BaseType::Boolean => Type::Boolean,
        BaseType::String => Type::String,
    };
    let value = Value::parse_as(ty, text).map_err(|m| anyhow!("{what} {name}: {m}"))?;
    let (lo, hi, x) = match (&v.kind, &value) {
        (VariableType::Real(a), Value::Real(x)) => (a.min, a.max, *x),
        (VariableType::Integer(a), Value::Integer(x)) => {
            if i32::try_from(*x).is_err() {
                bail!("{what} {name}: `{text}` does not fit an FMI Integer (32 bits)");
            }
            (a.min.map(f64::from), a.max.map(f64::from), *x as f64)
        }
        _ => return Ok(value),
    };
    if let Some(lo) = lo.filter(|lo| x < *lo) {
        bail!("{what} {name}: `{text}` is below the parameter's minimum {lo}");
    }
    if let Some(hi) = hi.filter(|hi| x > *hi) {
        bail!("{what} {name}: `{text}` is above the parameter's maximum {hi}");
    }
    // as `learn --gamma` etc.: a value learn refuses is no arm of a sweep either
    if let Some(why) = learning::out_of_range(name, x) {
        bail!("{what} {name}: `{text}`: {why}");
    }
    Ok(value)
}

/// Put one setting on an arm: gamma, tau and bsn_m are the arm's own fields (as `harness learn`
/// has them), every other name goes to its extra settings.
fn apply(arm: &mut Arm, name: &str, text: &str, value: &Value) {
    match (name, value) {
        ("gamma", Value::Real(x)) => arm.gamma = *x,
        ("tau", Value::Real(x)) => arm.tau = *x,
        ("bsn_m", Value::Integer(m)) if i32::try_from(*m).is_ok() => arm.bsn_m = *m as i32,
        _ => arm.extra.push((name.to_string(), text.to_string())),
    }
}

/// Refuse what would run identical combinations or iterations: gains of a controller other
/// than `base` on the grid, and several iterations without learning.
pub fn check_base(grid: &Grid, base: i32, lffc: i32, iterations: usize) -> Result<()> {
    for a in &grid.axes {
        if let Some(Acts::Controller(owner)) = acts(&a.name)
            && owner != base
        {
            bail!(
                "--grid {}: a setting of {}, which --base {base} does not run; every \
                 combination would be the same",
                a.name,
                CONTROLLER_NAMES[owner as usize]
            );
        }
    }
    if lffc == 0 && iterations > 1 {
        bail!(
            "-n {iterations}: without learning (--lffc 0) every iteration is the same trial; \
             use -n 1 to sweep feedback settings"
        );
    }
    Ok(())
}

/// What makes a folder a previous `--out` of a sweep (or a merge): its `sweep.json`.
pub const MARKER: crate::cosim::util::Marker = crate::cosim::util::Marker {
    file: "sweep.json",
    holds: "\"combinations\"",
};

/// When a controller parameter changes a run: always, only with some `lffc` values (a learning
/// law's setting), or only with one feedback controller (its gains and C2's decoupler).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Acts {
    Always,
    Lffc(&'static [i32]),
    Controller(i32),
}

/// Every controller parameter (a name ending in `*` is a prefix) and when it acts, as the
/// controller FMU uses them (`Parameters::law` in `fmu-controller/src/fmu.rs`,
/// `LearningMemory::learn_from` in its `memory.rs`): gamma, its factors, `q_tau` and
/// `forgetting` enter only the update of BSN and LPF (the ILCs learn from the error through
/// their model); `trial_length`, `memory_file` and `learn` only a run that learns. A test
/// holds it to the modelDescription: every parameter classified, and the `(lffc = N)` and
/// controller each description names.
pub const ACTS: [(&str, Acts); 25] = [
    ("controller", Acts::Always),
    ("lffc", Acts::Always),
    ("Ts", Acts::Always),
    ("Av_nominal", Acts::Always),
    ("N_nominal", Acts::Always),
    ("trial_length", Acts::Lffc(&[1, 2, 3, 4])),
    ("memory_file", Acts::Lffc(&[1, 2, 3, 4])),
    ("learn", Acts::Lffc(&[1, 2, 3, 4])),
    ("gamma", Acts::Lffc(&[1, 2])),
    ("gamma_Av_factor", Acts::Lffc(&[1, 2])),
    ("gamma_N_factor", Acts::Lffc(&[1, 2])),
    ("q_tau", Acts::Lffc(&[1, 2])),
    ("forgetting", Acts::Lffc(&[1, 2])),
    ("bsn_m", Acts::Lffc(&[1])),
    ("bsn_dilation", Acts::Lffc(&[1])),
    ("tau", Acts::Lffc(&[2])),
    ("model_file", Acts::Lffc(&[3, 4])),
    ("ilc_q_*", Acts::Lffc(&[3])),
    ("ilc_r_*", Acts::Lffc(&[3])),
    ("ilc_s_*", Acts::Lffc(&[3])),
    ("ilc_prox", Acts::Lffc(&[4])),
    ("ilc_index_*", Acts::Lffc(&[4])),
    ("C1_*", Acts::Controller(1)),
    ("C2_*", Acts::Controller(2)),
    ("PIstar_*", Acts::Controller(3)),
];

/// When the controller parameter `name` acts (None for a name [`ACTS`] does not know).
pub fn acts(name: &str) -> Option<Acts> {
    ACTS.iter()
        .find(|(p, _)| match p.strip_suffix('*') {
            Some(prefix) => name.starts_with(prefix),
            None => *p == name,
        })
        .map(|(_, a)| *a)
}

/// The LFFC names of `--lffc`, as the help text gives them.
const LFFC_NAMES: [&str; 5] = [
    "none",
    "BSN",
    "LPF",
    "norm-optimal ILC",
    "index-optimal ILC",
];

/// The base controllers' names, by `controller` value.
const CONTROLLER_NAMES: [&str; 4] = ["", "C1", "C2", "PI*"];

/// For a parameter that runs of `lffcs` with the controllers `controllers` all ignore, what it
/// acts with ("--lffc 1 or 2", "C2 (controller = 2)"): set, it would change nothing they
/// compute.
pub fn needs_other(name: &str, lffcs: &[i32], controllers: &[i32]) -> Option<String> {
    match acts(name)? {
        Acts::Lffc(with) if !lffcs.iter().any(|l| with.contains(l)) => {
            let list: Vec<String> = with.iter().map(i32::to_string).collect();
            Some(match with {
                [one] => format!("--lffc {one} ({})", LFFC_NAMES[*one as usize]),
                [most @ .., last] => format!("--lffc {} or {last}", list[..most.len()].join(", ")),
                [] => unreachable!("ACTS gives every learning parameter an lffc"),
            })
        }
        Acts::Controller(c) if !controllers.contains(&c) => Some(format!(
            "{} (controller = {c})",
            CONTROLLER_NAMES[c as usize]
        )),
        _ => None,
    }
}

/// For a learning parameter that `lffc` ignores, the `--lffc` it acts with: a sweep axis or a
/// `learn` option of it would change nothing.
pub fn needs_other_lffc(name: &str, lffc: i32) -> Option<String> {
    needs_other(name, &[lffc], &[1, 2, 3])
}

/// Refuse a `--set` of a parameter that every run of the command ignores (runs of `lffcs`
/// with the controllers `controllers`; `who` names them): it would be reported as set while
/// nothing it controls ran.
pub fn refuse_ignored_sets(
    set: &[(String, String)],
    lffcs: &[i32],
    controllers: &[i32],
    who: &str,
) -> Result<()> {
    for (n, _) in set {
        let bare = pid2018::bare_name(n);
        if let Some(needs) = needs_other(bare, lffcs, controllers) {
            bail!("--set {n}: `{bare}` only acts with {needs}; {who} it would change nothing");
        }
    }
    Ok(())
}

impl Grid {
    /// Check parsed axes against the controller's modelDescription: known tunable parameters
    /// not set by the sweep itself, each axis once, values of the parameter's type within its
    /// min and max, no value twice, and no LFFC axis that `lffc` ignores.
    pub fn new(axes: Vec<(String, Vec<String>)>, md: &ModelDescription, lffc: i32) -> Result<Grid> {
        if axes.is_empty() {
            bail!("give at least one --grid NAME=V1,V2,...");
        }
        let mut out: Vec<Axis> = Vec::with_capacity(axes.len());
        for (name, texts) in axes {
            if out.iter().any(|a| a.name == name) {
                bail!("--grid {name}: the axis is given twice (one --grid per parameter)");
            }
            if let Some(needs) = needs_other_lffc(&name, lffc) {
                bail!(
                    "--grid {name}: `{name}` only acts with {needs}; with --lffc {lffc} every \
                     combination would be the same"
                );
            }
            let v = parameter(md, "--grid", &name)?;
            let mut values: Vec<Value> = Vec::with_capacity(texts.len());
            for t in &texts {
                let x = value_of(v, "--grid", t)?;
                if let Some(k) = values.iter().position(|y| *y == x) {
                    bail!(
                        "--grid {name}: `{t}` is the same value as `{}`; each value once",
                        texts[k]
                    );
                }
                values.push(x);
            }
            out.push(Axis {
                name,
                texts,
                values,
            });
        }
        Ok(Grid { axes: out })
    }

    /// [`parse_axis`] on every `--grid` text, then [`Grid::new`].
    pub fn parse(specs: &[String], md: &ModelDescription, lffc: i32) -> Result<Grid> {
        let axes = specs
            .iter()
            .map(|s| parse_axis(s))
            .collect::<Result<Vec<_>>>()?;
        Grid::new(axes, md, lffc)
    }

    /// Number of combinations.
    pub fn count(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// Every combination as one value index per axis, the first axis slowest (the order of
    /// nested loops over the axes as given).
    pub fn combinations(&self) -> Vec<Vec<usize>> {
        let mut out: Vec<Vec<usize>> = vec![Vec::new()];
        for a in &self.axes {
            out = out
                .into_iter()
                .flat_map(|c| {
                    (0..a.values.len()).map(move |i| {
                        let mut c = c.clone();
                        c.push(i);
                        c
                    })
                })
                .collect();
        }
        out
    }

    /// `gamma=0.1 tau=10`, with the values as given.
    pub fn label(&self, combo: &[usize]) -> String {
        self.axes
            .iter()
            .zip(combo)
            .map(|(a, i)| format!("{}={}", a.name, a.texts[*i]))
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// The arm of one combination: `base` with the combination's values on it (after the
    /// base's own extra settings, so the grid's value is the one applied).
    pub fn arm(&self, base: &Arm, combo: &[usize]) -> Arm {
        let mut arm = base.clone();
        arm.label = self.label(combo);
        for (a, i) in self.axes.iter().zip(combo) {
            apply(&mut arm, &a.name, &a.texts[*i], &a.values[*i]);
        }
        arm
    }
}

/// The arm every combination starts from: `base` controller, `lffc`, `iterations`, learn's
/// defaults ([`learning::DEFAULT_GAMMA`] and the others) and the `--set` values. A name with a unit
/// (`plant.X`) is passed on to the master as `harness learn` does; `controller.X` is `X`.
pub fn base_arm(
    base: i32,
    lffc: i32,
    iterations: usize,
    set: &[(String, String)],
    md: &ModelDescription,
    grid: &Grid,
) -> Result<Arm> {
    let mut arm = Arm {
        label: "base".into(),
        controller: base,
        lffc,
        gamma: learning::DEFAULT_GAMMA,
        tau: learning::DEFAULT_TAU,
        bsn_m: learning::DEFAULT_BSN_M,
        iterations,
        extra: Vec::new(),
        memory: None,
    };
    for (n, text) in set {
        let name = pid2018::bare_name(n);
        if name.contains('.') {
            arm.extra.push((name.to_string(), text.clone()));
            continue;
        }
        if grid.axes.iter().any(|a| a.name == name) {
            bail!("--set {name}: `{name}` is also a --grid axis; give it once");
        }
        let v = parameter(md, "--set", name)?;
        let value = value_of(v, "--set", text)?;
        apply(&mut arm, name, text, &value);
    }
    Ok(arm)
}

/// What a sweep is run with besides the FMUs, the scenario and the grid.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The arm every combination starts from (see [`base_arm`]).
    pub base: Arm,
    /// Reference controller of the relative indices: 1 = C1, 2 = C2.
    pub reference: i32,
    pub weights: Weights,
}

/// One trial's result in a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub iteration: usize,
    pub j: f64,
    /// The eight relative indices, in [`indices::RELATIVE_NAMES`]' order.
    pub relative: Relative,
}

/// One combination: its value index per axis, its arm, the records of its completed trials and
/// why the next trial failed, if one did.
#[derive(Debug, Clone)]
pub struct Combination {
    pub combo: Vec<usize>,
    pub arm: Arm,
    pub records: Vec<Record>,
    pub failure: Option<String>,
}

impl Combination {
    pub fn last_j(&self) -> Option<f64> {
        self.records.last().map(|r| r.j)
    }
    /// The least J and its iteration (the first such on a tie).
    pub fn best(&self) -> Option<(f64, usize)> {
        self.records
            .iter()
            .fold(None, |b: Option<&Record>, r| match b {
                Some(b) if b.j <= r.j => Some(b),
                _ => Some(r),
            })
            .map(|r| (r.j, r.iteration))
    }
    pub fn falls(&self) -> bool {
        let js: Vec<f64> = self.records.iter().map(|r| r.j).collect();
        learning::falls_every_iteration(&js)
    }
}

/// A sweep's outcome.
pub struct Sweep {
    pub grid: Grid,
    pub setup: Setup,
    /// Steady outputs the scenario's references are offsets from.
    pub steady: (f64, f64),
    pub reference: Absolute,
    /// In the grid's order (see [`Grid::combinations`]).
    pub combinations: Vec<Combination>,
    pub wall_seconds: f64,
}

/// What a sweep keeps of one arm: (iteration, absolute indices) of each completed trial, and
/// why the next trial failed, if one did.
pub type Kept = (Vec<(usize, Absolute)>, Option<String>);

/// The arms of a sweep, in the order shards and outcomes count them: the reference
/// controller's first, then one per combination in the grid's order.
pub fn arms(grid: &Grid, setup: &Setup) -> Vec<Arm> {
    let mut arms = vec![learning::reference_arm(setup.reference, &setup.base.extra)];
    arms.extend(grid.combinations().iter().map(|c| grid.arm(&setup.base, c)));
    arms
}

/// What [`run_arms`] ran: the plant's steady outputs, and each arm's index with what it kept.
pub struct Ran {
    pub steady: (f64, f64),
    pub arms: Vec<(usize, Kept)>,
}

/// Run the arms of [`arms`] whose index `wanted` accepts on the scenario `offsets`
/// (references as offsets from this plant's steady outputs, as `learn` takes them).
pub fn run_arms(
    lp: &Loop,
    offsets: &Scenario,
    grid: &Grid,
    setup: &Setup,
    wanted: impl Fn(usize) -> bool,
    parallel: bool,
    progress: &(dyn Fn(&str, usize) + Sync),
) -> Result<Ran> {
    let (sc, steady) = lp.scenario_for(offsets, &setup.base.extra)?;
    let (index, arms): (Vec<usize>, Vec<Arm>) = arms(grid, setup)
        .into_iter()
        .enumerate()
        .filter(|(i, _)| wanted(*i))
        .unzip();
    let keep = |(trials, failure): learning::ArmOutcome| -> Kept {
        let kept = trials.iter().map(|t| (t.iteration, t.absolute)).collect();
        (kept, failure)
    };
    let outcomes = learning::run_arms_with(lp, &sc, &arms, parallel, progress, &keep)?;
    Ok(Ran {
        steady,
        arms: index.into_iter().zip(outcomes).collect(),
    })
}

/// The sweep from what every arm of [`arms`] kept, in that order: each combination's relative
/// indices and J against the reference's trial.
pub fn assemble(
    grid: Grid,
    setup: Setup,
    steady: (f64, f64),
    mut outcomes: Vec<Kept>,
    wall_seconds: f64,
) -> Result<Sweep> {
    let mut arms = arms(&grid, &setup);
    if outcomes.len() != arms.len() {
        bail!(
            "{} arm outcomes for a sweep of {} arms",
            outcomes.len(),
            arms.len()
        );
    }
    let rest = outcomes.split_off(1);
    let (ref_trials, ref_failure) = outcomes.pop().expect("the reference arm");
    let reference = match (ref_failure, ref_trials.first()) {
        (None, Some((_, a))) => *a,
        (f, _) => bail!(
            "the reference controller failed: {}",
            f.unwrap_or_else(|| "no trial".into())
        ),
    };
    let combos = grid.combinations();
    let mut combinations = Vec::with_capacity(rest.len());
    for ((combo, arm), (trials, failure)) in combos.into_iter().zip(arms.drain(1..)).zip(rest) {
        let records = trials
            .iter()
            .map(|(iteration, abs)| {
                let relative = indices::relative(abs, &reference)?;
                Ok(Record {
                    iteration: *iteration,
                    j: indices::combined(&relative, &setup.weights),
                    relative,
                })
            })
            .collect::<Result<Vec<_>, indices::IndexError>>()?;
        combinations.push(Combination {
            combo,
            arm,
            records,
            failure,
        });
    }
    Ok(Sweep {
        grid,
        setup,
        steady,
        reference,
        combinations,
        wall_seconds,
    })
}

/// Run every combination of `grid` for `setup.base.iterations` trials on the scenario
/// `offsets` (see [`run_arms`]), the reference beside them as one more arm of one trial.
pub fn run(
    lp: &Loop,
    offsets: &Scenario,
    grid: Grid,
    setup: Setup,
    parallel: bool,
    progress: &(dyn Fn(&str, usize) + Sync),
) -> Result<Sweep> {
    let t0 = Instant::now();
    let ran = run_arms(lp, offsets, &grid, &setup, |_| true, parallel, progress)?;
    let kept = ran.arms.into_iter().map(|(_, k)| k).collect();
    assemble(grid, setup, ran.steady, kept, t0.elapsed().as_secs_f64())
}

impl Sweep {
    /// Combinations that completed every iteration, by their last J (grid order on a tie).
    pub fn ranked(&self) -> Vec<&Combination> {
        let mut done: Vec<&Combination> = self
            .combinations
            .iter()
            .filter(|c| c.failure.is_none() && !c.records.is_empty())
            .collect();
        done.sort_by(|a, b| {
            let (x, y) = (
                a.last_j().unwrap_or(f64::NAN),
                b.last_j().unwrap_or(f64::NAN),
            );
            x.total_cmp(&y)
        });
        done
    }

    pub fn failed(&self) -> impl Iterator<Item = &Combination> {
        self.combinations.iter().filter(|c| c.failure.is_some())
    }

    /// The printed table: one row per completed combination sorted by the last iteration's J,
    /// then the failed combinations with their messages.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let axes = &self.grid.axes;
        let widths: Vec<usize> = axes
            .iter()
            .map(|a| {
                a.texts
                    .iter()
                    .map(String::len)
                    .fold(a.name.len(), usize::max)
            })
            .collect();
        let mut s = String::new();
        let _ = writeln!(
            s,
            "J against C{}, {} combinations x {} iterations, sorted by the last iteration's J",
            self.setup.reference,
            self.combinations.len(),
            self.setup.base.iterations
        );
        for (a, w) in axes.iter().zip(&widths) {
            let _ = write!(s, "{:>w$} ", a.name);
        }
        let _ = writeln!(
            s,
            "{:>9} {:>9} {:>9} {:>4} {:>6}",
            "J first", "J last", "best J", "at", "falls"
        );
        for c in self.ranked() {
            for ((a, w), i) in axes.iter().zip(&widths).zip(&c.combo) {
                let _ = write!(s, "{:>w$} ", a.texts[*i]);
            }
            let (best, at) = c.best().unwrap_or((f64::NAN, 0));
            let falls = if c.records.len() < 2 {
                "-"
            } else if c.falls() {
                "yes"
            } else {
                "no"
            };
            let _ = writeln!(
                s,
                "{:>9.4} {:>9.4} {:>9.4} {:>4} {:>6}",
                c.records[0].j,
                c.last_j().unwrap_or(f64::NAN),
                best,
                at,
                falls
            );
        }
        for c in self.failed() {
            let _ = writeln!(
                s,
                "failed: {} after {} of {} iterations: {}",
                c.arm.label,
                c.records.len(),
                c.arm.iterations,
                c.failure.as_deref().unwrap_or_default()
            );
        }
        s
    }

    /// `sweep.csv`: one row per combination and completed iteration.
    pub fn csv(&self) -> Result<String> {
        let mut w = csv::Writer::from_writer(Vec::new());
        let mut header: Vec<&str> = self.grid.axes.iter().map(|a| a.name.as_str()).collect();
        header.extend(["iteration", "J"]);
        header.extend(indices::RELATIVE_NAMES);
        w.write_record(&header)?;
        for c in &self.combinations {
            for r in &c.records {
                let mut row: Vec<String> = self
                    .grid
                    .axes
                    .iter()
                    .zip(&c.combo)
                    .map(|(a, i)| a.texts[*i].clone())
                    .collect();
                row.push(r.iteration.to_string());
                // `{:?}` is the shortest round-trip decimal, as the trial CSVs have it
                row.push(format!("{:?}", r.j));
                row.extend(r.relative.0.iter().map(|v| format!("{v:?}")));
                w.write_record(&row)?;
            }
        }
        let bytes = w.into_inner().map_err(|e| anyhow!("sweep.csv: {e}"))?;
        Ok(String::from_utf8(bytes)?)
    }

    fn values_json(&self, combo: &[usize]) -> serde_json::Value {
        let m: serde_json::Map<String, serde_json::Value> = self
            .grid
            .axes
            .iter()
            .zip(combo)
            .map(|(a, i)| (a.name.clone(), json_value(&a.values[*i])))
            .collect();
        serde_json::Value::Object(m)
    }

    /// `sweep.json`: the settings, every combination's outcome and the CSV's records.
    pub fn summary(&self, scenario: &str) -> serde_json::Value {
        let base = &self.setup.base;
        let axes: Vec<serde_json::Value> = self
            .grid
            .axes
            .iter()
            .map(|a| json!({"name": a.name, "values": a.values.iter().map(json_value).collect::<Vec<_>>()}))
            .collect();
        let combinations: Vec<serde_json::Value> = self
            .combinations
            .iter()
            .map(|c| {
                json!({
                    "values": self.values_json(&c.combo),
                    "arm": c.arm,
                    "completed": c.records.len(),
                    "failure": c.failure,
                })
            })
            .collect();
        let records: Vec<serde_json::Value> = self
            .combinations
            .iter()
            .flat_map(|c| {
                c.records.iter().map(|r| {
                    json!({
                        "values": self.values_json(&c.combo),
                        "iteration": r.iteration,
                        "J": r.j,
                        "indices": r.relative.to_map(),
                    })
                })
            })
            .collect();
        json!({
            "settings": {
                "base": base.controller,
                "lffc": base.lffc,
                "iterations": base.iterations,
                "gamma": base.gamma,
                "tau": base.tau,
                "bsn_m": base.bsn_m,
                "set": base.extra,
                "reference": format!("C{}", self.setup.reference),
                "weights": self.setup.weights.0,
                "grid": axes,
                "scenario": scenario,
                "steady_outputs": {"Tsec_evap_out": self.steady.0, "TSH": self.steady.1},
            },
            "combinations": combinations,
            "records": records,
        })
    }

    /// J against iteration for every combination with a completed trial: with two or more axes
    /// one panel per value of the first, at most one palette of series a panel, all panels on
    /// one J scale.
    pub fn plot(&self, path: &Path) -> Result<()> {
        let grouped = self.grid.axes.len() > 1;
        let mut groups: Vec<(String, Vec<Series>)> = Vec::new();
        for c in &self.combinations {
            if c.records.is_empty() {
                continue;
            }
            let (group, shown) = if grouped {
                let a = &self.grid.axes[0];
                (
                    format!(", {} = {}", a.name, a.texts[c.combo[0]]),
                    &c.combo[1..],
                )
            } else {
                (String::new(), &c.combo[..])
            };
            let mut name = self
                .grid
                .axes
                .iter()
                .skip(usize::from(grouped))
                .zip(shown)
                .map(|(a, i)| format!("{}={}", a.name, a.texts[*i]))
                .collect::<Vec<_>>()
                .join(" ");
            if c.failure.is_some() {
                name.push_str(" (failed)");
            }
            let x: Vec<f64> = c.records.iter().map(|r| r.iteration as f64).collect();
            let y: Vec<f64> = c.records.iter().map(|r| r.j).collect();
            let s = Series::new(name, &x, &y);
            match groups.last_mut() {
                Some((g, series)) if *g == group && series.len() < plots::PALETTE_SIZE => {
                    series.push(s)
                }
                _ => groups.push((group, vec![s])),
            }
        }
        if groups.is_empty() {
            return Ok(());
        }
        // one J scale for every panel, said in the titles: panels are compared by eye
        let shared = if groups.len() > 1 {
            " (J scale shared by the panels)"
        } else {
            ""
        };
        let panels: Vec<Panel> = groups
            .into_iter()
            .map(|(g, series)| Panel {
                title: format!(
                    "J against C{} by iteration{g}{shared}",
                    self.setup.reference
                ),
                x_label: "iteration".into(),
                y_label: "J".into(),
                series,
            })
            .collect();
        plots::panels_one_y_scale(path, &panels).map_err(|e| anyhow!("{}: {e}", path.display()))
    }

    /// `sweep.csv`, the plot and `sweep.json` (last: the record of a complete write) in `dir`,
    /// each written whole through a temporary file.
    pub fn write(&self, dir: &Path, scenario: &str) -> Result<()> {
        std::fs::create_dir_all(dir)?;
        let csv = self.csv()?;
        let json = serde_json::to_string_pretty(&self.summary(scenario))?;
        crate::cosim::util::write_atomic(&dir.join("sweep.csv"), csv.as_bytes())?;
        self.plot(&dir.join("j_iterations.svg"))?;
        crate::cosim::util::write_atomic(&dir.join("sweep.json"), json.as_bytes())?;
        Ok(())
    }
}

fn json_value(v: &Value) -> serde_json::Value {
    match v {
        Value::Real(x) => json!(x),
        Value::Integer(i) => json!(i),
        Value::Boolean(b) => json!(b),
        Value::String(s) => json!(s),
    }
}

/// What `harness sweep` was asked for besides the FMUs and the scenario.
pub struct Request<'a> {
    pub base: i32,
    pub lffc: i32,
    pub iterations: usize,
    pub reference: i32,
    pub grid: &'a [String],
    pub set: &'a [(String, String)],
    pub weights: Weights,
    pub parallel: bool,
    /// The folder of the results, or a shard's part file.
    pub out: Option<&'a Path>,
    /// The command's inputs, which a folder `out` must not hold (it is replaced whole).
    pub keep: &'a [(&'a Path, &'a str)],
}

/// The grid and the setup of a request, checked against the controller of `lp` (PI*'s tuned
/// gains on the base arm for `--base 3`).
pub fn prepare(lp: &Loop, req: &Request) -> Result<(Grid, Setup)> {
    let md = lp.controller.model_description();
    let axes = req
        .grid
        .iter()
        .map(|s| parse_axis(s))
        .collect::<Result<Vec<_>>>()?;
    let grid = Grid::new(axes, md, req.lffc)?;
    check_base(&grid, req.base, req.lffc, req.iterations)?;
    let mut base = base_arm(req.base, req.lffc, req.iterations, req.set, md, &grid)?;
    if req.base == 3 {
        // the same PI* as the campaign's C5; --set values and grid axes still win
        let tuned: Vec<_> = crate::pid2018::tune::pistar_settings()?
            .into_iter()
            .filter(|(n, _)| !grid.axes.iter().any(|a| &a.name == n))
            .collect();
        base.extra.splice(0..0, tuned);
    }
    let setup = Setup {
        base,
        reference: req.reference,
        weights: req.weights,
    };
    Ok((grid, setup))
}

/// Refuse what no sweep can run, before the FMUs are unpacked: no iteration, or a grid of
/// malformed syntax.
pub fn check_request(req: &Request) -> Result<()> {
    if req.iterations == 0 {
        bail!("-n: at least one iteration");
    }
    for s in req.grid {
        parse_axis(s)?;
    }
    // --set values reach the reference controller too (which does not learn)
    refuse_ignored_sets(
        req.set,
        &[req.lffc],
        &[req.base, req.reference],
        &format!(
            "with --base {}, --lffc {} and --reference {}",
            req.base, req.lffc, req.reference
        ),
    )
}

/// `harness sweep`: check the grid, run it, print the table and write the files.
pub fn cli_sweep(
    fmus: &pid2018::Fmus,
    offsets: &Scenario,
    scenario: &str,
    req: Request,
) -> Result<()> {
    check_request(&req)?;
    let lp = Loop::open(fmus)?;
    let (grid, setup) = prepare(&lp, &req)?;
    // the folder is checked before the trials run, and written all-or-nothing after them
    let staged = req
        .out
        .map(|dir| crate::cosim::util::Staged::new(dir, "--out", MARKER, req.keep))
        .transpose()?;
    let pb = crate::pid2018::learning::progress_bar((grid.count() * req.iterations + 1) as u64);
    let tick = |label: &str, i: usize| {
        pb.set_message(format!("{label} it {i}"));
        pb.inc(1);
    };
    let s = run(&lp, offsets, grid, setup, req.parallel, &tick)?;
    pb.finish_and_clear();
    let mode = if req.parallel {
        format!("parallel on {} threads", rayon::current_num_threads())
    } else {
        "serial".into()
    };
    let how = format!("{:.2} s wall ({mode})", s.wall_seconds);
    s.finish(staged, req.out, scenario, &how)
}

impl Sweep {
    /// Trials completed (the reference's included) and trials asked for.
    pub fn trials(&self) -> (usize, usize) {
        let done: usize = self.combinations.iter().map(|c| c.records.len()).sum();
        let n = self.combinations.len();
        (done + 1, n * self.setup.base.iterations + 1)
    }

    /// What `harness sweep` and `harness merge` end with: the files into `staged` (committed
    /// to `out`) when a combination completed, then the table with `how` (how the trials
    /// ran) on stdout; an error when no combination completed.
    pub fn finish(
        &self,
        staged: Option<crate::cosim::util::Staged>,
        out: Option<&Path>,
        scenario: &str,
        how: &str,
    ) -> Result<()> {
        let n = self.combinations.len();
        let (done, total) = self.trials();
        let text = format!(
            "{}{n} combinations, {done} of {total} trials completed, {how}\n",
            self.table()
        );
        let complete = !self.ranked().is_empty();
        // the files before the table: a closed stdout (`| head`) must not cost the results
        let written = match (complete, staged, out) {
            (true, Some(st), Some(dir)) => self
                .write(st.path(), scenario)
                .and_then(|()| Ok(st.commit()?))
                .map(|()| eprintln!("wrote {}", dir.display()))
                .map_err(|e| anyhow!("{}: {e:#}", dir.display())),
            _ => Ok(()),
        };
        // the table even when the files could not be written: the run's work is in it
        std::io::stdout()
            .lock()
            .write_all(text.as_bytes())
            .map_err(|e| anyhow!("stdout: {e}"))?;
        written?;
        if !complete {
            bail!(
                "no combination completed its {} iterations ({} of {n} failed, listed above); \
                 nothing written",
                self.setup.base.iterations,
                self.failed().count()
            );
        }
        let failed = self.failed().count();
        if failed > 0 {
            eprintln!("{failed} of {n} combinations failed (listed above); the others are kept");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gains_of_another_base_and_repeated_trials_without_learning_are_refused() {
        let g = |spec: &str| Grid::parse(&[spec.to_string()], &md(), 0).unwrap();
        let e = check_base(&g("C1_TSH_Kp=-0.5,-1"), 3, 0, 1)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("a setting of C1, which --base 3 does not run"),
            "{e}"
        );
        let e = check_base(&g("C2_D_Av_TSH=1,2"), 1, 0, 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("a setting of C2"), "{e}");
        assert!(check_base(&g("PIstar_TSH_Kp=-0.5,-1"), 3, 0, 1).is_ok());
        assert!(check_base(&g("C1_TSH_Ti=20,40"), 1, 0, 1).is_ok());
        let e = check_base(&g("C1_TSH_Ti=20,40"), 1, 0, 3)
            .unwrap_err()
            .to_string();
        assert!(e.contains("-n 3: without learning"), "{e}");
    }

    #[test]
    fn every_controller_parameter_acts_as_its_description_says() {
        let md = md();
        let params: Vec<&ScalarVariable> = md
            .variables()
            .iter()
            .filter(|v| v.causality() == Causality::Parameter)
            .collect();
        for v in &params {
            let name = &v.name;
            let a = acts(name).unwrap_or_else(|| panic!("`{name}` is not in ACTS"));
            let d = v.description.as_deref().unwrap_or_default();
            // "(lffc = 3, 4)" in a description lists the LFFCs it acts with
            if let Some(i) = d.find("(lffc = ") {
                let rest = &d[i + "(lffc = ".len()..];
                let listed: Vec<i32> = rest[..rest.find(')').unwrap()]
                    .split(", ")
                    .map(|x| x.parse().unwrap())
                    .collect();
                assert!(
                    matches!(a, Acts::Lffc(with) if with == listed.as_slice()),
                    "{name}: {a:?} against {d}"
                );
            }
            // "C2 decoupled loop ..." names the controller of a gain, and only of a gain
            let named = (1..=3).find(|c| d.starts_with(&format!("{} ", CONTROLLER_NAMES[*c])));
            let of = match a {
                Acts::Controller(c) => Some(c as usize),
                _ => None,
            };
            assert_eq!(named, of, "{name}: {d}");
        }
        // and no entry of ACTS matches nothing
        for (p, _) in ACTS {
            let hit = |n: &str| match p.strip_suffix('*') {
                Some(prefix) => n.starts_with(prefix),
                None => n == p,
            };
            assert!(
                params.iter().any(|v| hit(&v.name)),
                "{p} matches no parameter"
            );
        }
    }

    #[test]
    fn a_setting_every_run_ignores_is_refused_naming_what_it_acts_with() {
        let set = |n: &str| vec![(n.to_string(), "1".to_string())];
        // learn --lffc L --base B --reference R: runs of [L] with controllers [B, R]
        for (name, lffc, ctl, needle) in [
            ("ilc_prox", 2, [1, 1], "--lffc 4 (index-optimal ILC)"),
            ("q_tau", 0, [1, 1], "--lffc 1 or 2"),
            ("gamma_Av_factor", 0, [1, 1], "--lffc 1 or 2"),
            ("controller.forgetting", 3, [1, 1], "--lffc 1 or 2"),
            ("ilc_q_TSH", 4, [1, 1], "--lffc 3 (norm-optimal ILC)"),
            ("model_file", 2, [1, 1], "--lffc 3 or 4"),
            ("bsn_dilation", 2, [1, 1], "--lffc 1 (BSN)"),
            ("C2_TSH_Kp", 2, [1, 1], "C2 (controller = 2)"),
            ("C2_D_N_TSH", 2, [3, 1], "C2 (controller = 2)"),
            ("PIstar_Tsec_Ti", 2, [1, 2], "PI* (controller = 3)"),
        ] {
            let e = refuse_ignored_sets(&set(name), &[lffc], &ctl, "here")
                .expect_err(name)
                .to_string();
            assert!(e.contains(&format!("only acts with {needle}; here")), "{e}");
        }
        for (name, lffc, ctl) in [
            ("ilc_prox", 4, [1, 1]),
            ("q_tau", 2, [1, 1]),
            ("gamma_N_factor", 1, [1, 1]),
            ("ilc_r_Av", 3, [1, 1]),
            // the reference runs it
            ("C2_TSH_Kp", 2, [1, 2]),
            ("Av_nominal", 0, [3, 1]),
            ("plant.factor_valve_cv", 0, [1, 1]),
        ] {
            assert!(
                refuse_ignored_sets(&set(name), &[lffc], &ctl, "here").is_ok(),
                "{name}"
            );
        }
        // the grid's own: an LFFC the sweep does not run, a value learn refuses
        refused(&["ilc_prox=1e-6,1e-3"], 2, &["only acts with --lffc 4"]);
        refused(&["q_tau=0,5"], 0, &["only acts with --lffc 1 or 2"]);
        refused(&["ilc_q_Tsec=1,2"], 4, &["only acts with --lffc 3"]);
        assert!(grid(&["ilc_index_q_Tsec=0,0.3"], 4).is_ok());
        let g = |spec: &str| Grid::parse(&[spec.to_string()], &md(), 2).unwrap();
        let e = check_base(&g("PIstar_TSH_b=0.5,1"), 2, 2, 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("a setting of PI*, which --base 2"), "{e}");
    }

    #[test]
    fn grid_and_set_values_are_held_to_learns_ranges() {
        refused(
            &["gamma=0.1,2"],
            2,
            &["--grid gamma: `2`: the learning gain must lie in 0 < gamma <= 1"],
        );
        refused(&["gamma=0,0.1"], 1, &["`0`: the learning gain must lie in"]);
        assert!(grid(&["gamma=0.5,1"], 2).is_ok());
        let g = grid(&["tau=0,5"], 2).unwrap();
        let set = vec![("gamma".to_string(), "1.5".to_string())];
        let e = base_arm(1, 2, 2, &set, &md(), &g).unwrap_err().to_string();
        assert!(
            e.contains("--set gamma: `1.5`: the learning gain must lie in 0 < gamma <= 1"),
            "{e}"
        );
        assert_eq!(
            learning::out_of_range("bsn_m", 0.0),
            Some("the B-splines' half support must be at least one sample")
        );
        assert!(learning::out_of_range("tau", f64::INFINITY).is_some());
        assert_eq!(learning::out_of_range("q_tau", 1e9), None);
    }

    fn md() -> ModelDescription {
        let p =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../modelDescription/PidLffcController.xml");
        ModelDescription::parse(&std::fs::read_to_string(p).unwrap()).unwrap()
    }

    fn grid(specs: &[&str], lffc: i32) -> Result<Grid> {
        let specs: Vec<String> = specs.iter().map(|s| s.to_string()).collect();
        Grid::parse(&specs, &md(), lffc)
    }

    fn refused(specs: &[&str], lffc: i32, needles: &[&str]) {
        let e = grid(specs, lffc)
            .expect_err(&format!("{specs:?} accepted"))
            .to_string();
        for n in needles {
            assert!(e.contains(n), "`{n}` not in: {e}");
        }
    }

    #[test]
    fn the_grid_is_the_cartesian_product_with_the_first_axis_slowest() {
        let g = grid(&["gamma=0.05,0.1,0.2", "tau=0,10", "C1_TSH_Kp=-3,-4"], 2).unwrap();
        assert_eq!(g.count(), 12);
        let combos = g.combinations();
        assert_eq!(combos.len(), 12);
        let mut expect = Vec::new();
        for i in 0..3 {
            for j in 0..2 {
                for k in 0..2 {
                    expect.push(vec![i, j, k]);
                }
            }
        }
        assert_eq!(combos, expect);
        assert_eq!(g.label(&combos[5]), "gamma=0.1 tau=0 C1_TSH_Kp=-4");
        let set = vec![
            ("C1_Tsec_Kp".to_string(), "-20".to_string()),
            ("tau".to_string(), "3".to_string()),
        ];
        // tau is a grid axis here: --set may not give it as well
        let e = base_arm(1, 2, 4, &set, &md(), &g).unwrap_err().to_string();
        assert!(e.contains("also a --grid axis"), "{e}");
        let base = base_arm(1, 2, 4, &set[..1], &md(), &g).unwrap();
        let arm = g.arm(&base, &combos[11]);
        assert_eq!(arm.label, "gamma=0.2 tau=10 C1_TSH_Kp=-4");
        assert_eq!((arm.gamma, arm.tau, arm.bsn_m), (0.2, 10.0, 9));
        assert_eq!((arm.controller, arm.lffc, arm.iterations), (1, 2, 4));
        assert_eq!(
            arm.extra,
            vec![
                ("C1_Tsec_Kp".to_string(), "-20".to_string()),
                ("C1_TSH_Kp".to_string(), "-4".to_string())
            ]
        );
        // one axis of one value is one combination
        let one = grid(&["bsn_m=5"], 1).unwrap();
        assert_eq!(one.combinations(), vec![vec![0]]);
        assert_eq!(one.arm(&base, &[0]).bsn_m, 5);
    }

    #[test]
    fn set_values_go_to_the_arm_fields_and_are_checked_as_grid_values_are() {
        let g = grid(&["C1_TSH_Kp=-3,-4"], 2).unwrap();
        let pairs = |v: &[(&str, &str)]| -> Vec<(String, String)> {
            v.iter()
                .map(|(a, b)| (a.to_string(), b.to_string()))
                .collect()
        };
        let a = base_arm(
            3,
            2,
            2,
            &pairs(&[("gamma", "0.2"), ("controller.tau", "7"), ("plant.x", "1")]),
            &md(),
            &g,
        )
        .unwrap();
        assert_eq!((a.gamma, a.tau), (0.2, 7.0));
        assert_eq!(a.extra, pairs(&[("plant.x", "1")]));
        for (set, needle) in [
            (("nope", "1"), "no parameter `nope`"),
            (("tau", "-1"), "below the parameter's minimum 0"),
            (("lffc", "1"), "set by --lffc"),
            (("gamma", "x"), "`x` is not a finite number"),
        ] {
            let e = base_arm(3, 2, 2, &pairs(&[set]), &md(), &g)
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle), "{set:?}: {e}");
        }
    }

    #[test]
    fn bad_axes_are_refused_with_the_reason() {
        refused(&["gamma"], 2, &["--grid `gamma`", "NAME=V1,V2"]);
        refused(&["=1,2"], 2, &["name is empty"]);
        refused(&["gamma="], 2, &["gamma", "no values"]);
        refused(&["gamma=0.1,,0.2"], 2, &["value 2 of 3 is empty"]);
        refused(
            &["nope=1,2"],
            2,
            &["no parameter `nope`", "PidLffcController"],
        );
        refused(&["gamma=0.1", "tau=1", "gamma=0.2"], 2, &["gamma", "twice"]);
        refused(&["tau=10,10.0"], 2, &["`10.0` is the same value as `10`"]);
        refused(&["tau=fast"], 2, &["tau", "`fast` is not a finite number"]);
        refused(&["tau=inf"], 2, &["`inf` is not a finite number"]);
        refused(&["bsn_m=1.5"], 1, &["bsn_m", "`1.5` is not an integer"]);
        refused(&["bsn_m=9,4294967296"], 1, &["32 bits"]);
        refused(
            &["tau=0,-1"],
            2,
            &["`-1` is below the parameter's minimum 0"],
        );
        refused(
            &["forgetting=0.5,1"],
            2,
            &["`1` is above the parameter's maximum 0.999"],
        );
        refused(&["controller=1,2"], 2, &["set by --base"]);
        refused(
            &["memory_file=a,b"],
            2,
            &["memory_file", "set by the sweep"],
        );
        refused(&["Av=40,50"], 2, &["`Av` is not a tunable parameter"]);
        refused(&["tau=0,10"], 1, &["only acts with --lffc 2"]);
        refused(&["bsn_m=5,9"], 2, &["only acts with --lffc 1"]);
        refused(&["gamma=0.1,0.2"], 0, &["only acts with --lffc 1 or 2"]);
        assert!(Grid::new(Vec::new(), &md(), 2).is_err());
        // spaces around values are dropped; the minimum itself is allowed
        let g = grid(&["tau= 0 , 5", "q_tau=0"], 2).unwrap();
        assert_eq!(g.axes[0].texts, vec!["0", "5"]);
        assert_eq!(g.axes[0].values, vec![Value::Real(0.0), Value::Real(5.0)]);
    }

    fn record(iteration: usize, j: f64) -> Record {
        Record {
            iteration,
            j,
            relative: Relative([j; 8]),
        }
    }

    /// A sweep of three tau values by hand: one falls to 0.5, one ends at 0.7 after a rise,
    /// one failed after a trial.
    fn synthetic() -> Sweep {
        synthetic_on(&["gamma=0.1", "tau=0,5,10"])
    }

    fn synthetic_on(axes: &[&str]) -> Sweep {
        let g = grid(axes, 2).unwrap();
        let base = base_arm(3, 2, 3, &[], &md(), &g).unwrap();
        let combos = g.combinations();
        let c = |i: usize, js: &[f64], failure: Option<&str>| Combination {
            combo: combos[i].clone(),
            arm: g.arm(&base, &combos[i]),
            records: js
                .iter()
                .enumerate()
                .map(|(k, j)| record(k + 1, *j))
                .collect(),
            failure: failure.map(String::from),
        };
        Sweep {
            combinations: vec![
                c(0, &[1.0, 0.6, 0.7], None),
                c(1, &[1.0], Some("tau=5: trial 2: the plant said no")),
                c(2, &[1.0, 0.8, 0.5], None),
            ],
            grid: g,
            setup: Setup {
                base,
                reference: 2,
                weights: Weights::default(),
            },
            steady: (-22.6, 14.7),
            reference: Absolute {
                iae: [1.0; 2],
                itae: [1.0; 4],
                iavu: [1.0; 2],
            },
            wall_seconds: 0.5,
        }
    }

    #[test]
    fn panels_of_the_first_axis_share_one_j_scale_and_say_so() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("j.svg");
        // gamma = 0.1: tau = 0 and 5; gamma = 0.2: tau = 0 (failed after a trial)
        synthetic_on(&["gamma=0.1,0.2", "tau=0,5"])
            .plot(&p)
            .unwrap();
        let svg = std::fs::read_to_string(&p).unwrap();
        assert_eq!(svg.matches("(J scale shared by the panels)").count(), 2);
        // the y tick labels of both panels are the same numbers
        let ticks = |panel: &str| {
            let mut t: Vec<String> = panel
                .split("text-anchor=\"end\"")
                .skip(1)
                .filter_map(|e| {
                    let v = &e[e.find('>')? + 1..];
                    Some(v[..v.find('<')?].trim().to_string())
                })
                .filter(|v| v.parse::<f64>().is_ok())
                .collect();
            t.sort();
            t
        };
        let (a, b) = svg.split_at(svg.find("gamma = 0.2").unwrap());
        assert!(!ticks(a).is_empty());
        assert_eq!(ticks(a), ticks(b));
    }

    #[test]
    fn the_table_ranks_by_the_last_j_and_lists_failures_after() {
        let s = synthetic();
        let t = s.table();
        let lines: Vec<&str> = t.lines().collect();
        assert!(lines[0].starts_with("J against C2, 3 combinations x 3 iterations"));
        let cells = |l: &str| l.split_whitespace().map(String::from).collect::<Vec<_>>();
        assert_eq!(
            cells(lines[1]),
            [
                "gamma", "tau", "J", "first", "J", "last", "best", "J", "at", "falls"
            ]
        );
        assert_eq!(
            cells(lines[2]),
            ["0.1", "10", "1.0000", "0.5000", "0.5000", "3", "yes"]
        );
        assert_eq!(
            cells(lines[3]),
            ["0.1", "0", "1.0000", "0.7000", "0.6000", "2", "no"]
        );
        assert_eq!(
            lines[4],
            "failed: gamma=0.1 tau=5 after 1 of 3 iterations: tau=5: trial 2: the plant said no"
        );
        assert_eq!(lines.len(), 5);
    }

    #[test]
    fn the_files_hold_one_row_per_combination_and_iteration() {
        let s = synthetic();
        let dir = tempfile::tempdir().unwrap();
        s.write(dir.path(), "scenarios/standard.csv").unwrap();
        let csv = std::fs::read_to_string(dir.path().join("sweep.csv")).unwrap();
        let lines: Vec<&str> = csv.lines().collect();
        let mut header = vec!["gamma", "tau", "iteration", "J"];
        header.extend(indices::RELATIVE_NAMES);
        assert_eq!(lines[0], header.join(","));
        // 3 + 1 + 3 completed trials, in the grid's order
        assert_eq!(lines.len(), 1 + 7);
        assert_eq!(lines[1], format!("0.1,0,1,1.0{}", ",1.0".repeat(8)));
        assert_eq!(lines[4], format!("0.1,5,1,1.0{}", ",1.0".repeat(8)));
        assert_eq!(lines[7], format!("0.1,10,3,0.5{}", ",0.5".repeat(8)));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("sweep.json")).unwrap())
                .unwrap();
        assert_eq!(json["settings"]["reference"], "C2");
        assert_eq!(
            json["settings"]["grid"][1]["values"],
            json!([0.0, 5.0, 10.0])
        );
        assert_eq!(json["records"].as_array().unwrap().len(), 7);
        assert_eq!(
            json["records"][6]["values"],
            json!({"gamma": 0.1, "tau": 10.0})
        );
        assert_eq!(json["records"][6]["indices"]["RIAVU2"], 0.5);
        assert_eq!(json["combinations"][1]["completed"], 1);
        assert_eq!(
            json["combinations"][1]["failure"],
            "tau=5: trial 2: the plant said no"
        );
        assert!(json["combinations"][0]["failure"].is_null());
        let svg = std::fs::read_to_string(dir.path().join("j_iterations.svg")).unwrap();
        for w in ["gamma = 0.1", "tau=0", "tau=5 (failed)", "tau=10"] {
            assert!(svg.contains(w), "{w} missing from the plot");
        }
        // nothing but the three files (no temporary file left behind)
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 3);
    }
}
