//! Learning experiments: N trials in a row of one controller and LFFC setting (an "arm").
//!
//! Between trials the instances are reset (fmi2Reset) and the controller's learned feedforward
//! is carried by its `memory_file` parameter, exactly as an fmpy user would do it: the
//! controller loads the memory at initialization and writes the next one at fmi2Terminate after
//! a completed trial with `learn` true. Each arm gets its own memory file in its own temporary
//! directory, so arms are independent and run in parallel (rayon) with results identical to a
//! serial run: nothing is shared between arms but the read-only unpacked FMUs.

use rayon::prelude::*;
use serde::Serialize;

use crate::cosim::master::{MasterError, Options, Table};
use crate::cosim::scenario::Scenario;
use crate::pid2018::indices::{self, Absolute, Relative, Trial, Weights};
use crate::pid2018::{self, Loop, TS};

/// The learning settings `learn` and `sweep` start from: the controller FMU's start values of
/// `gamma`, `tau` and `bsn_m` (a test holds them to its modelDescription).
pub const DEFAULT_GAMMA: f64 = 0.1;
pub const DEFAULT_TAU: f64 = 0.0;
pub const DEFAULT_BSN_M: i32 = 9;

/// Why `x` lies outside the range `learn` and `sweep` run `gamma`, `tau` or `bsn_m` in (None
/// when within, and for any other name): one check for `learn`'s options and `sweep`'s
/// `--grid` and `--set` values, narrower than the controller's min (gamma 0 learns nothing).
pub fn out_of_range(name: &str, x: f64) -> Option<&'static str> {
    match name {
        "gamma" if !(x > 0.0 && x <= 1.0) => Some("the learning gain must lie in 0 < gamma <= 1"),
        "tau" if !(x.is_finite() && x >= 0.0) => {
            Some("the low-pass time constant must be a finite number of seconds >= 0")
        }
        "bsn_m" if x < 1.0 => Some("the B-splines' half support must be at least one sample"),
        _ => None,
    }
}

/// One controller and LFFC setting.
#[derive(Debug, Clone, Serialize)]
pub struct Arm {
    pub label: String,
    /// 1 = C1, 2 = C2, 3 = PI*.
    pub controller: i32,
    /// 0 = none, 1 = BSN, 2 = LPF.
    pub lffc: i32,
    pub gamma: f64,
    pub tau: f64,
    pub bsn_m: i32,
    /// Trials to run (1 for a controller that does not learn).
    pub iterations: usize,
    /// More controller parameters as NAME=VALUE text (e.g. PI* gains).
    pub extra: Vec<(String, String)>,
    /// A learning memory to resume from (when it exists) and to write back after the last
    /// trial; without it the arm starts from no memory in a private file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub memory: Option<std::path::PathBuf>,
}

impl Arm {
    pub fn fixed(label: &str, controller: i32) -> Arm {
        Arm {
            label: label.into(),
            controller,
            lffc: 0,
            gamma: 0.0,
            tau: 0.0,
            bsn_m: 9,
            iterations: 1,
            extra: Vec::new(),
            memory: None,
        }
    }
}

/// One trial's record.
#[derive(Debug, Clone)]
pub struct TrialResult {
    /// 1-based, as the controller counts it (a resumed memory's trials + 1); the campaign's
    /// reference controllers (C1, C2) have 0 for their one trial.
    pub iteration: usize,
    /// Recorded outputs plus the scenario's columns (references, disturbances).
    pub table: Table,
    pub signals: Trial,
    pub absolute: Absolute,
    /// 2-norms over the trial of the feedback and learned parts, (Av, N).
    pub fb_norm: [f64; 2],
    pub ff_norm: [f64; 2],
    /// Wall time of the trial.
    pub seconds: f64,
}

impl TrialResult {
    pub fn relative(&self, reference: &Absolute) -> Result<Relative, indices::IndexError> {
        indices::relative(&self.absolute, reference)
    }
    pub fn j(&self, reference: &Absolute, w: &Weights) -> Result<f64, indices::IndexError> {
        Ok(indices::combined(&self.relative(reference)?, w))
    }

    /// Times at which a reference steps (either output's) by more than 1e-6 K, s: the
    /// interpolation between a scenario's rows leaves the last bits of a held value unsteady.
    pub fn reference_steps(&self) -> Vec<f64> {
        let s = &self.signals;
        (1..s.time.len())
            .filter(|&k| (0..2).any(|i| (s.r[i][k] - s.r[i][k - 1]).abs() > 1e-6))
            .map(|k| s.time[k])
            .collect()
    }

    /// The learned feedforward's size at a reference step at `t` (the kick build-up of issue
    /// 13): the range, max - min, of (Av_ff, N_ff) within [`KICK_WINDOW`] s either side of it.
    /// Either side, since a non-causal update (C6) may move before the step.
    pub fn kick(&self, t: f64) -> [f64; 2] {
        ["controller.Av_ff", "controller.N_ff"].map(|name| {
            let Some(u) = self.table.column(name) else {
                return f64::NAN;
            };
            let (lo, hi) = self
                .table
                .time
                .iter()
                .zip(u)
                .filter(|(tk, _)| (**tk - t).abs() <= KICK_WINDOW)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, v)| {
                    (lo.min(*v), hi.max(*v))
                });
            hi - lo
        })
    }
}

/// Half-width of the window around a reference step in which [`TrialResult::kick`] measures
/// the learned input, s: the proportional kick of C1 is over within a few samples, and 10 s
/// stay short of the next step (150 s or more later in the standard scenario).
pub const KICK_WINDOW: f64 = 10.0;

fn column<'a>(t: &'a Table, name: &str) -> Result<&'a [f64], MasterError> {
    t.column(name)
        .ok_or_else(|| MasterError::Config(format!("the trial did not record `{name}`")))
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Turn a recorded closed-loop run into index signals. The references are the values the
/// master gave the controller at each communication point (the scenario after events).
pub fn trial_signals(table: &Table, scenario: &Scenario) -> Result<Trial, MasterError> {
    let r = |name: &str| -> Result<Vec<f64>, MasterError> {
        let j = scenario
            .column(name)
            .ok_or_else(|| MasterError::Config(format!("scenario has no column `{name}`")))?;
        Ok(table
            .time
            .iter()
            .map(|t| scenario.value(j, *t, false, true))
            .collect())
    };
    Ok(Trial {
        ts: TS,
        time: table.time.clone(),
        r: [r("Tsec_evap_out_ref")?, r("TSH_ref")?],
        y: [
            column(table, "plant.Tsec_evap_out")?.to_vec(),
            column(table, "plant.TSH")?.to_vec(),
        ],
        u: [
            column(table, "controller.Av")?.to_vec(),
            column(table, "controller.N")?.to_vec(),
        ],
    })
}

fn idx_err(e: indices::IndexError) -> MasterError {
    MasterError::Config(format!("indices: {e}"))
}

/// Run an arm: `iterations` trials of a scenario with absolute references (to its last time),
/// resetting between trials and carrying the memory through a file in a private temporary directory.
pub fn run_arm(
    lp: &Loop,
    scenario: &Scenario,
    arm: &Arm,
    progress: impl FnMut(usize),
) -> Result<Vec<TrialResult>, MasterError> {
    let (trials, failure) = run_arm_partial(lp, scenario, arm, progress)?;
    match failure {
        None => Ok(trials),
        Some(f) => Err(MasterError::Config(f)),
    }
}

/// As [`run_arm`], but a trial that fails ends the arm without losing the trials before it:
/// (completed trials, why the next one failed). Errors in setting the arm up are still errors.
pub fn run_arm_partial(
    lp: &Loop,
    scenario: &Scenario,
    arm: &Arm,
    mut progress: impl FnMut(usize),
) -> Result<(Vec<TrialResult>, Option<String>), MasterError> {
    let dir = tempfile::Builder::new()
        .prefix("harness-arm-")
        .tempdir()
        .map_err(|e| MasterError::Config(format!("temporary directory: {e}")))?;
    let memory = dir.path().join("lffc-memory.bin");
    // a resumed memory is copied in and written back only after the last trial, so a failed
    // or interrupted run leaves the user's file as it was
    if let Some(p) = arm.memory.as_ref().filter(|p| p.exists()) {
        std::fs::copy(p, &memory)
            .map_err(|e| MasterError::Config(format!("memory file {}: {e}", p.display())))?;
    }
    let mut m = lp.trial_master(
        &format!("-{}", arm.label.replace(' ', "_")),
        scenario.clone(),
        &arm.extra,
    )?;
    let c = |n: &str| format!("{}.{n}", pid2018::CONTROLLER);
    m.set_text(&c("controller"), &arm.controller.to_string())?;
    m.set_text(&c("lffc"), &arm.lffc.to_string())?;
    m.set_text(&c("Ts"), &TS.to_string())?;
    if arm.lffc != 0 {
        m.set_text(&c("gamma"), &arm.gamma.to_string())?;
        m.set_text(&c("tau"), &arm.tau.to_string())?;
        m.set_text(&c("bsn_m"), &arm.bsn_m.to_string())?;
        m.set_text(&c("learn"), "true")?;
        m.set_text(&c("memory_file"), &memory.to_string_lossy())?;
    } else {
        m.set_text(&c("learn"), "false")?;
    }
    for (n, v) in &arm.extra {
        m.set_text(&pid2018::setting_name(n), v)?;
    }
    // the FMUs' warnings are shown once per arm (a trial repeats the last one's), see below
    let opts = Options {
        start: 0.0,
        stop: *scenario.time.last().expect("a scenario has rows"),
        step: TS,
        print_warnings: false,
        ..Default::default()
    };
    let mut out = Vec::with_capacity(arm.iterations);
    let mut warned = ArmWarnings::default();
    let result = run_trials(
        &mut m,
        &opts,
        scenario,
        arm,
        &mut out,
        &mut warned,
        &mut progress,
    );
    // the controller names the private copy of the memory file; the user knows their own
    let theirs = |m: String| match &arm.memory {
        Some(p) => m.replace(&*memory.to_string_lossy(), &p.to_string_lossy()),
        None => m,
    };
    for line in warned.lines(&arm.label) {
        eprintln!("{}", theirs(line));
    }
    let failure = match result {
        Ok(f) => f.map(theirs),
        Err(e) => {
            let m = e.to_string();
            let named = theirs(m.clone());
            return Err(if named == m {
                e
            } else {
                MasterError::Config(named)
            });
        }
    };
    if failure.is_some() {
        return Ok((out, failure));
    }
    if let Some(p) = &arm.memory {
        let bytes = std::fs::read(&memory)
            .map_err(|e| MasterError::Config(format!("learned memory: {e}")))?;
        crate::cosim::util::write_atomic(p, &bytes)
            .map_err(|e| MasterError::Config(format!("memory file {e}")))?;
    }
    Ok((out, None))
}

/// The distinct warnings of an arm's trials, told apart by unit, call and message with its
/// numbers left out (a message that names the time recurs a second later in the next trial):
/// the first one's message, trial and time, and the trials it came in.
#[derive(Default)]
struct ArmWarnings(Vec<ArmWarning>);

struct ArmWarning {
    unit: String,
    call: &'static str,
    shape: String,
    message: String,
    first: usize,
    last: usize,
    time: f64,
    trials: usize,
}

/// A message with every run of digits and points as one `#`.
fn shape(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut in_number = false;
    for c in message.chars() {
        let digit = c.is_ascii_digit() || (in_number && c == '.');
        if digit && !in_number {
            out.push('#');
        } else if !digit {
            out.push(c);
        }
        in_number = digit;
    }
    out
}

impl ArmWarnings {
    fn note(&mut self, trial: usize, w: &crate::cosim::master::Warning) {
        let sh = shape(&w.message);
        match self
            .0
            .iter_mut()
            .find(|a| a.unit == w.unit && a.call == w.call && a.shape == sh)
        {
            Some(seen) if seen.last != trial => {
                seen.trials += 1;
                seen.last = trial;
            }
            Some(_) => {}
            None => self.0.push(ArmWarning {
                unit: w.unit.clone(),
                call: w.call,
                shape: sh,
                message: w.message.clone(),
                first: trial,
                last: trial,
                time: w.time,
                trials: 1,
            }),
        }
    }

    fn lines(&self, arm: &str) -> Vec<String> {
        self.0
            .iter()
            .map(|a| {
                let ArmWarning {
                    unit,
                    call,
                    message,
                    first,
                    time,
                    trials,
                    ..
                } = a;
                format!(
                    "warning: {arm}: `{unit}` ({call}) in {trials} trial(s) from trial {first}, \
                     there at t = {time} s: {message}"
                )
            })
            .collect()
    }
}

/// The trials of [`run_arm_partial`]; `Some(why)` when one failed or ended early.
fn run_trials(
    m: &mut crate::cosim::master::Master,
    opts: &Options,
    scenario: &Scenario,
    arm: &Arm,
    out: &mut Vec<TrialResult>,
    warned: &mut ArmWarnings,
    progress: &mut impl FnMut(usize),
) -> Result<Option<String>, MasterError> {
    for it in 0..arm.iterations.max(1) {
        let r = match m.run(opts) {
            Ok(r) => r,
            Err(e) => return Ok(Some(format!("{}: trial {}: {e}", arm.label, it + 1))),
        };
        for w in &r.warnings {
            warned.note(it + 1, w);
        }
        if let Some((unit, t)) = r.terminated_early {
            let why = format!(
                "{}: `{unit}` ended trial {} early at t = {t} s: {}",
                arm.label,
                it + 1,
                r.end_messages.join(" | ")
            );
            return Ok(Some(why));
        }
        let signals = trial_signals(&r.table, scenario)?;
        let absolute = signals.absolute().map_err(idx_err)?;
        let mut table = r.table;
        // the scenario's inputs (references, disturbances) as the master applied them
        for (j, name) in scenario.names.iter().enumerate() {
            let v = table
                .time
                .iter()
                .map(|t| scenario.value(j, *t, false, true))
                .collect();
            table.names.push(name.clone());
            table.columns.push(v);
        }
        let fb_norm = [
            norm(column(&table, "controller.Av_fb")?),
            norm(column(&table, "controller.N_fb")?),
        ];
        let ff_norm = [
            norm(column(&table, "controller.Av_ff")?),
            norm(column(&table, "controller.N_ff")?),
        ];
        // the controller's own count continues a resumed memory's
        let counted = table
            .column("controller.iteration")
            .and_then(|c| c.first())
            .map(|i| *i as usize);
        out.push(TrialResult {
            // from 1 whether the arm learns or not (the campaign names its references' one
            // trial 0 itself, see `campaign::run`)
            iteration: if arm.lffc != 0 {
                counted.unwrap_or(it + 1)
            } else {
                it + 1
            },
            table,
            signals,
            absolute,
            fb_norm,
            ff_norm,
            seconds: r.wall_time.as_secs_f64(),
        });
        progress(it + 1);
    }
    Ok(None)
}

/// Run arms, in parallel or one after another; results in the arms' order either way.
pub fn run_arms(
    lp: &Loop,
    scenario: &Scenario,
    arms: &[Arm],
    parallel: bool,
    progress: &(dyn Fn(&str, usize) + Sync),
) -> Result<Vec<Vec<TrialResult>>, MasterError> {
    run_arms_partial(lp, scenario, arms, parallel, progress)?
        .into_iter()
        .map(|(t, f)| match f {
            None => Ok(t),
            Some(f) => Err(MasterError::Config(f)),
        })
        .collect()
}

/// Completed trials and failure per arm (see [`run_arm_partial`]), in the arms' order.
pub type ArmOutcome = (Vec<TrialResult>, Option<String>);

/// As [`run_arms`], keeping what each arm completed.
pub fn run_arms_partial(
    lp: &Loop,
    scenario: &Scenario,
    arms: &[Arm],
    parallel: bool,
    progress: &(dyn Fn(&str, usize) + Sync),
) -> Result<Vec<ArmOutcome>, MasterError> {
    run_arms_with(lp, scenario, arms, parallel, progress, &|o| o)
}

/// As [`run_arms_partial`], handing each arm's outcome to `keep` as soon as that arm ends, so
/// that a large batch (a sweep) need not hold every trial's recorded table until the last arm.
pub fn run_arms_with<T: Send>(
    lp: &Loop,
    scenario: &Scenario,
    arms: &[Arm],
    parallel: bool,
    progress: &(dyn Fn(&str, usize) + Sync),
    keep: &(dyn Fn(ArmOutcome) -> T + Sync),
) -> Result<Vec<T>, MasterError> {
    let one = |a: &Arm| run_arm_partial(lp, scenario, a, |i| progress(&a.label, i)).map(keep);
    map_items(arms, parallel, &one)
}

/// `f` on every item, in parallel or one after another; results in the items' order.
pub fn map_items<I: Sync, T: Send>(
    items: &[I],
    parallel: bool,
    f: &(dyn Fn(&I) -> Result<T, MasterError> + Sync),
) -> Result<Vec<T>, MasterError> {
    if !parallel {
        return items.iter().map(f).collect();
    }
    // A scoped pool: its threads are joined before we return, so none outlives the FMUs'
    // libraries (a thread that ran FMU code and exits after the library was unloaded crashes
    // in its thread-local destructors).
    rayon::ThreadPoolBuilder::new()
        .build_scoped(
            |thread| thread.run(),
            |pool| pool.install(|| items.par_iter().map(f).collect()),
        )
        .map_err(|e| MasterError::Config(format!("thread pool: {e}")))?
}

/// The arm of the reference controller (1 = C1, 2 = C2; one trial, no learning) that relative
/// indices are taken against; `common` settings (e.g. C1 gains) apply to it as to the arms it
/// is compared with.
pub fn reference_arm(reference: i32, common: &[(String, String)]) -> Arm {
    let mut arm = Arm::fixed(&format!("C{reference}"), reference);
    arm.extra = common.to_vec();
    arm
}

/// Whether J fell at every iteration (within 1e-9: equal values in the last digits still count
/// as not rising).
pub fn falls_every_iteration(js: &[f64]) -> bool {
    js.windows(2).all(|w| w[1] <= w[0] + 1e-9)
}

/// The progress bar of the commands that run trials (on stderr, hidden when it is no terminal).
pub fn progress_bar(trials: u64) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::new(trials);
    pb.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} trials {elapsed} {msg}")
            .expect("template"),
    );
    pb
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cosim::master::Warning;

    #[test]
    fn the_default_learning_settings_are_the_controllers_start_values() {
        let xml = include_str!("../../../modelDescription/PidLffcController.xml");
        let md = fmi2::model_description::ModelDescription::parse(xml).unwrap();
        let start = |name: &str| match &md.variable(name).unwrap().kind {
            fmi2::model_description::VariableType::Real(a) => a.start.unwrap(),
            fmi2::model_description::VariableType::Integer(a) => a.start.unwrap() as f64,
            other => panic!("{name}: {other:?}"),
        };
        assert_eq!(start("gamma"), DEFAULT_GAMMA);
        assert_eq!(start("tau"), DEFAULT_TAU);
        assert_eq!(start("bsn_m"), f64::from(DEFAULT_BSN_M));
    }

    fn w(message: &str) -> Warning {
        Warning {
            unit: "plant".into(),
            time: 754.0,
            call: "fmi2DoStep",
            message: message.into(),
            count: 1,
        }
    }

    #[test]
    fn an_arms_warnings_are_told_apart_without_their_numbers_and_counted_per_trial() {
        assert_eq!(
            shape("wet from t = 755.0 s, 2 zones"),
            "wet from t = # s, # zones"
        );
        let mut a = ArmWarnings::default();
        a.note(2, &w("liquid from t = 755.0 s"));
        a.note(2, &w("liquid from t = 790.0 s"));
        a.note(3, &w("liquid from t = 756.0 s"));
        a.note(3, &w("zone vanished"));
        let lines = a.lines("C6");
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(
            lines[0].contains(
                "in 2 trial(s) from trial 2, there at t = 754 s: liquid from t = 755.0 s"
            ),
            "{}",
            lines[0]
        );
        assert!(
            lines[1].contains("in 1 trial(s) from trial 3"),
            "{}",
            lines[1]
        );
    }
}
