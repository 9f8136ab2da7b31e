//! Scoring a recorded run in the benchmark's terms, whatever tool recorded it.
//!
//! A user who runs the plant FMU with a controller of their own in Simulink, OpenModelica or
//! fmpy has a CSV of the run; this turns it into the indices of spec §3 against C1 or C2 (run
//! now on the shipped FMUs, or recorded). The CSV is read as fmpy writes results (`time` first,
//! a column per variable, quoted names); columns are found by variable name, with or without a
//! component prefix (`TSH`, `plant.TSH`), or named by the user. The run is sampled on the grid
//! t0 + k Ts: a tool that writes more rows (a finer output interval, two rows at an event) keeps
//! the last row at each grid time, the value after the event, which is the value a sampled
//! controller holds over the following period.

use std::path::Path;

use crate::cosim::scenario::Scenario;
use crate::pid2018::indices::{
    self, ABSOLUTE_NAMES, Absolute, IndexError, Relative, Trial, Weights,
};

/// A signal the indices need.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Y1,
    Y2,
    U1,
    U2,
    R1,
    R2,
}

impl Role {
    pub const ALL: [Role; 6] = [Role::Y1, Role::Y2, Role::U1, Role::U2, Role::R1, Role::R2];

    /// The key users name it by (`--column y1=...`).
    pub fn key(self) -> &'static str {
        match self {
            Role::Y1 => "y1",
            Role::Y2 => "y2",
            Role::U1 => "u1",
            Role::U2 => "u2",
            Role::R1 => "r1",
            Role::R2 => "r2",
        }
    }

    /// The variable it is by default (spec §7 names).
    pub fn variable(self) -> &'static str {
        match self {
            Role::Y1 => "Tsec_evap_out",
            Role::Y2 => "TSH",
            Role::U1 => "Av",
            Role::U2 => "N",
            Role::R1 => "Tsec_evap_out_ref",
            Role::R2 => "TSH_ref",
        }
    }

    fn from_key(key: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.key() == key)
    }

    fn is_reference(self) -> bool {
        matches!(self, Role::R1 | Role::R2)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ScoreError {
    #[error("cannot read {path}: {error}")]
    Io { path: String, error: std::io::Error },
    #[error("{path}: {msg}")]
    Csv { path: String, msg: String },
    #[error("{path}: the first column must be `time`, found `{found}`")]
    NoTime { path: String, found: String },
    #[error(
        "{path}: no column for {role} (`{variable}` or `<component>.{variable}`); give it with --column {role}=NAME"
    )]
    Missing {
        path: String,
        role: &'static str,
        variable: &'static str,
    },
    #[error(
        "{path}: {role} (`{variable}`) could be any of `{}`; choose with --column {role}=NAME", candidates.join("`, `")
    )]
    Ambiguous {
        path: String,
        role: &'static str,
        variable: &'static str,
        candidates: Vec<String>,
    },
    #[error("{path}: --column {role}={name}: the file has no column `{name}`")]
    NoSuchColumn {
        path: String,
        role: &'static str,
        name: String,
    },
    #[error("--column `{0}`: expected ROLE=NAME with ROLE one of y1, y2, u1, u2, r1, r2")]
    BadColumnOption(String),
    #[error("--column {0}: {1}")]
    ColumnOptionClash(String, &'static str),
    #[error("{path}: row {row}, column `{column}`: `{text}` is not a finite number")]
    NotNumeric {
        path: String,
        row: usize,
        column: String,
        text: String,
    },
    #[error("{path}: time is not sorted: row {row} has t = {t} after t = {prev}")]
    Unsorted {
        path: String,
        row: usize,
        t: f64,
        prev: f64,
    },
    #[error("{path}: no data rows")]
    Empty { path: String },
    #[error(
        "{path}: no row at t = {t} s; the indices sample every Ts = {ts} s, so write results at least that often (fmpy: --output-interval {ts})"
    )]
    NoSample { path: String, t: f64, ts: f64 },
    #[error(
        "{path}: no row at t = {t} s, though rows are written often enough (at {before} and {after} s): they are off the grid t0 + k Ts the indices sample, Ts = {ts} s; write results at those instants (fmpy: --output-interval {ts}, with a step that divides it)"
    )]
    OffGrid {
        path: String,
        t: f64,
        ts: f64,
        before: f64,
        after: f64,
    },
    #[error("Ts must be a positive number of seconds, got {0}")]
    BadTs(f64),
    #[error(
        "{path}: the run ends at t = {end} s, and the indices need it to reach {need} s ({window} ends there): a run that stopped early is not scored, since its late windows would be summed over part of their span"
    )]
    EndsEarly {
        path: String,
        end: f64,
        need: f64,
        window: String,
    },
    #[error("the run and the reference run are not sampled alike: {0}")]
    Grid(String),
    #[error(
        "the run's {name} differs from the reference run's at t = {t} s ({run} against {reference}): relative indices compare two runs of the same scenario (did the run start at the nominal steady state, with the same scenario? a run on a perturbed plant needs its reference run on that plant: --set plant.NAME=VALUE, or --reference-run)"
    )]
    References {
        name: &'static str,
        t: f64,
        run: f64,
        reference: f64,
    },
    #[error("{0}")]
    Scenario(String),
    #[error("indices: {0}")]
    Index(IndexError),
    #[error(
        "{which}'s {name} is not finite ({value}): a signal is too large for the sums (check the file's units and values)"
    )]
    NonFiniteIndex {
        which: &'static str,
        name: &'static str,
        value: f64,
    },
    #[error(
        "--ts {0}: C1 and C2 sample every 1 s, so a run sampled otherwise needs a recorded --reference-run with the same sampling"
    )]
    LiveTs(f64),
}

// The index error's text is in the message; no `source`, so an error chain does not print it
// twice.
impl From<IndexError> for ScoreError {
    fn from(e: IndexError) -> Self {
        ScoreError::Index(e)
    }
}

/// A recorded run turned into index signals.
#[derive(Debug, Clone)]
pub struct Run {
    /// Which column each role came from, in [`Role::ALL`] order (`None`: references from the
    /// scenario).
    pub columns: [Option<String>; 6],
    pub trial: Trial,
}

/// Parse `ROLE=NAME` options.
pub fn column_options(opts: &[String]) -> Result<Vec<(Role, String)>, ScoreError> {
    let pairs: Vec<(Role, String)> = opts
        .iter()
        .map(|o| {
            let (k, v) = o
                .split_once('=')
                .ok_or_else(|| ScoreError::BadColumnOption(o.clone()))?;
            let role =
                Role::from_key(k.trim()).ok_or_else(|| ScoreError::BadColumnOption(o.clone()))?;
            if v.trim().is_empty() {
                return Err(ScoreError::BadColumnOption(o.clone()));
            }
            Ok((role, v.trim().to_string()))
        })
        .collect::<Result<_, _>>()?;
    // one column per role and one role per column: either clash would score another signal
    // than the command line says
    for (i, (role, name)) in pairs.iter().enumerate() {
        let shown = || format!("{}={name}", role.key());
        if name == "time" {
            return Err(ScoreError::ColumnOptionClash(
                shown(),
                "`time` is the time axis, not a signal",
            ));
        }
        for (r, n) in &pairs[..i] {
            if r == role {
                return Err(ScoreError::ColumnOptionClash(
                    shown(),
                    "the role is given twice; give each role once",
                ));
            }
            if n == name {
                return Err(ScoreError::ColumnOptionClash(
                    shown(),
                    "the column is given to another role too",
                ));
            }
        }
    }
    Ok(pairs)
}

/// The header column for `role`: the user's choice, else the one named after the variable
/// with or without a component prefix. `Ok(None)` when an optional (reference) role is absent.
fn resolve(
    path: &str,
    header: &[String],
    role: Role,
    overrides: &[(Role, String)],
) -> Result<Option<usize>, ScoreError> {
    if let Some((_, name)) = overrides.iter().rev().find(|(r, _)| *r == role) {
        return header
            .iter()
            .position(|h| h == name)
            .map(Some)
            .ok_or_else(|| ScoreError::NoSuchColumn {
                path: path.into(),
                role: role.key(),
                name: name.clone(),
            });
    }
    let v = role.variable();
    let suffix = format!(".{v}");
    let found: Vec<usize> = header
        .iter()
        .enumerate()
        .skip(1)
        .filter(|(_, h)| *h == v || h.ends_with(&suffix))
        .map(|(i, _)| i)
        .collect();
    match found.as_slice() {
        [] if role.is_reference() => Ok(None),
        [] => Err(ScoreError::Missing {
            path: path.into(),
            role: role.key(),
            variable: v,
        }),
        [one] => Ok(Some(*one)),
        many => Err(ScoreError::Ambiguous {
            path: path.into(),
            role: role.key(),
            variable: v,
            candidates: many.iter().map(|i| header[*i].clone()).collect(),
        }),
    }
}

/// Read a run from CSV text (`path` only names it in messages). References missing from the
/// file come from `offsets` (a scenario with reference offsets, as `scenarios/standard.csv`)
/// added to the run's outputs at its first sample: the benchmark's references start at the
/// steady outputs (spec §2).
pub fn parse_run(
    path: &str,
    text: &str,
    ts: f64,
    overrides: &[(Role, String)],
    offsets: &Scenario,
) -> Result<Run, ScoreError> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(ScoreError::BadTs(ts));
    }
    let csv_err = |e: csv::Error| ScoreError::Csv {
        path: path.into(),
        msg: e.to_string(),
    };
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header: Vec<String> = rdr
        .headers()
        .map_err(csv_err)?
        .iter()
        .map(str::to_string)
        .collect();
    let first = header.first().cloned().unwrap_or_default();
    // `Time`, as Simulink and Dymola write it, is the same axis
    if !first.eq_ignore_ascii_case("time") {
        return Err(ScoreError::NoTime {
            path: path.into(),
            found: first,
        });
    }
    let mut cols = [None; 6];
    for (slot, role) in cols.iter_mut().zip(Role::ALL) {
        *slot = resolve(path, &header, role, overrides)?;
    }
    // Only the needed columns are parsed: other tools' files may hold text or flags elsewhere.
    let mut time: Vec<f64> = Vec::new();
    let mut values: [Vec<f64>; 6] = Default::default();
    for (i, rec) in rdr.records().enumerate() {
        let row = i + 2;
        let rec = rec.map_err(csv_err)?;
        if rec.len() == 1 && rec.get(0) == Some("") {
            continue;
        }
        let field = |j: usize| -> Result<f64, ScoreError> {
            let text = rec.get(j).unwrap_or("");
            text.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| ScoreError::NotNumeric {
                    path: path.into(),
                    row,
                    column: header[j].clone(),
                    text: text.to_string(),
                })
        };
        let t = field(0)?;
        if let Some(&prev) = time.last()
            && t < prev
        {
            return Err(ScoreError::Unsorted {
                path: path.into(),
                row,
                t,
                prev,
            });
        }
        time.push(t);
        for (v, c) in values.iter_mut().zip(cols) {
            if let Some(j) = c {
                v.push(field(j)?);
            }
        }
    }
    if time.is_empty() {
        return Err(ScoreError::Empty { path: path.into() });
    }
    let rows = sample_rows(path, &time, ts)?;
    let pick = |v: &[f64]| -> Vec<f64> { rows.iter().map(|&i| v[i]).collect() };
    let t: Vec<f64> = pick(&time);
    let y = [pick(&values[0]), pick(&values[1])];
    let reference = |k: usize| -> Result<Vec<f64>, ScoreError> {
        if cols[4 + k].is_some() {
            return Ok(pick(&values[4 + k]));
        }
        // as the harness makes them: offsets plus the steady output, then fmpy's lookup
        let name = Role::ALL[4 + k].variable();
        let abs = offsets
            .with_offsets(&[(name, y[k][0])])
            .map_err(|e| ScoreError::Scenario(format!("references from the scenario: {e}")))?;
        let j = abs.column(name).expect("with_offsets checked it");
        Ok(t.iter().map(|&tk| abs.value(j, tk, false, true)).collect())
    };
    let r = [reference(0)?, reference(1)?];
    let trial = Trial {
        ts,
        time: t,
        r,
        y,
        u: [pick(&values[2]), pick(&values[3])],
    };
    Ok(Run {
        columns: std::array::from_fn(|k| cols[k].map(|j| header[j].clone())),
        trial,
    })
}

/// Read a run from a file (see [`parse_run`]).
pub fn read_run(
    path: &Path,
    ts: f64,
    overrides: &[(Role, String)],
    offsets: &Scenario,
) -> Result<Run, ScoreError> {
    let text = std::fs::read_to_string(path).map_err(|error| ScoreError::Io {
        path: path.display().to_string(),
        error,
    })?;
    parse_run(&path.display().to_string(), &text, ts, overrides, offsets)
}

/// For each grid time t0 + k ts up to the last row, the last row at that time.
fn sample_rows(path: &str, time: &[f64], ts: f64) -> Result<Vec<usize>, ScoreError> {
    let tol = 1e-6 * ts;
    let t0 = time[0];
    let last = time[time.len() - 1];
    // Each grid time needs a row of its own, so a grid longer than the file has a hole: looking
    // at one more grid time than there are rows finds it without walking a huge grid.
    let span = ((last - t0) / ts + 1e-6).floor() + 1.0;
    let n = if span.is_finite() && span <= (time.len() + 1) as f64 {
        span as usize
    } else {
        time.len() + 1
    };
    let mut rows = Vec::new();
    let mut i = 0;
    for k in 0..n {
        let tk = t0 + k as f64 * ts;
        while i < time.len() && time[i] < tk - tol {
            i += 1;
        }
        let mut hit = None;
        while i < time.len() && time[i] <= tk + tol {
            hit = Some(i);
            i += 1;
        }
        match hit {
            Some(h) => rows.push(h),
            None => {
                // rows on both sides closer than Ts: the file is dense, just off the grid
                let near = (i.checked_sub(1).map(|b| time[b]), time.get(i).copied());
                return Err(match near {
                    (Some(before), Some(after)) if after - before <= ts + tol => {
                        ScoreError::OffGrid {
                            path: path.into(),
                            t: tk,
                            ts,
                            before,
                            after,
                        }
                    }
                    _ => ScoreError::NoSample {
                        path: path.into(),
                        t: tk,
                        ts,
                    },
                });
            }
        }
    }
    Ok(rows)
}

/// Inputs a run takes outside the plant's limits (Av 10-100 %, N 30-50 Hz), by more than 1 %
/// of the range: most likely a column in other units (a valve fraction, rpm), whose IAVU would
/// score as something it is not.
pub fn off_the_input_limits(trial: &Trial) -> Vec<String> {
    let names = [("u1", "Av", "%"), ("u2", "N", "Hz")];
    trial
        .u
        .iter()
        .zip(crate::pid2018::INPUT_LIMITS)
        .zip(names)
        .filter_map(|((u, (lo, hi)), (role, name, unit))| {
            let margin = 0.01 * (hi - lo);
            let (min, max) = u
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
            (min < lo - margin || max > hi + margin).then(|| {
                format!(
                    "{role} ({name}) runs over [{min}, {max}] {unit}, outside the plant's \
                     {lo}-{hi} {unit}: is the column in other units? IAVU{} would measure it as it is",
                    &role[1..]
                )
            })
        })
        .collect()
}

/// A trial read from a file (or run) reaches the end of the indices' last window.
fn covers_the_windows(path: &str, trial: &Trial) -> Result<(), ScoreError> {
    let end = trial.time.last().copied().unwrap_or(f64::NEG_INFINITY);
    match indices::short_of_windows(end, 1e-6 * trial.ts) {
        Some((need, window)) => Err(ScoreError::EndsEarly {
            path: path.into(),
            end,
            need,
            window,
        }),
        None => Ok(()),
    }
}

/// The run's scores against a reference controller's run of the same scenario.
#[derive(Debug, Clone)]
pub struct Score {
    pub run: Absolute,
    pub reference: Absolute,
    pub relative: Relative,
    pub j: f64,
}

/// Check that the two runs share the sample times and the references, then score.
pub fn score(run: &Trial, reference: &Trial, w: &Weights) -> Result<Score, ScoreError> {
    let fewest = run.time.len().min(reference.time.len());
    if fewest < 2 {
        return Err(IndexError::TooShort(fewest).into());
    }
    if run.time.len() != reference.time.len() {
        return Err(ScoreError::Grid(format!(
            "the run has {} samples ({} to {} s), the reference run {} ({} to {} s)",
            run.time.len(),
            run.time[0],
            run.time[run.time.len() - 1],
            reference.time.len(),
            reference.time[0],
            reference.time[reference.time.len() - 1]
        )));
    }
    let tol = 1e-6 * run.ts.min(reference.ts);
    if let Some((a, b)) = run
        .time
        .iter()
        .zip(&reference.time)
        .find(|(a, b)| (*a - *b).abs() > tol)
    {
        return Err(ScoreError::Grid(format!(
            "a sample of the run is at t = {a} s where the reference run's is at t = {b} s"
        )));
    }
    for k in 0..2 {
        let name = Role::ALL[4 + k].variable();
        let (a, b) = (&run.r[k], &reference.r[k]);
        if let Some(i) = (0..a.len()).find(|&i| (a[i] - b[i]).abs() > 1e-9 * a[i].abs().max(1.0)) {
            return Err(ScoreError::References {
                name,
                t: run.time[i],
                run: a[i],
                reference: b[i],
            });
        }
    }
    let run_abs = run.absolute()?;
    let ref_abs = reference.absolute()?;
    for (which, a) in [("the run", &run_abs), ("the reference run", &ref_abs)] {
        let values = a.as_array();
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(ScoreError::NonFiniteIndex {
                which,
                name: ABSOLUTE_NAMES[k],
                value: values[k],
            });
        }
    }
    let relative = indices::relative(&run_abs, &ref_abs)?;
    Ok(Score {
        run: run_abs,
        reference: ref_abs,
        j: indices::combined(&relative, w),
        relative,
    })
}

impl Score {
    /// A table for the terminal.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<16} {:>14} {:>14}   {:<16} {:>8}\n",
            "index", "run", "reference", "relative", "ratio"
        );
        let (a, b) = (self.run.as_array(), self.reference.as_array());
        for k in 0..8 {
            s.push_str(&format!(
                "{:<16} {:>14.6} {:>14.6}   {:<16} {:>8.4}\n",
                ABSOLUTE_NAMES[k],
                a[k],
                b[k],
                indices::RELATIVE_NAMES[k],
                self.relative.0[k]
            ));
        }
        s.push_str(&format!("J = {:.6}\n", self.j));
        s
    }

    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "J": self.j,
            "indices": self.relative.to_map(),
            "run": self.run.to_map(),
            "reference": self.reference.to_map(),
        })
    }
}

/// Where the reference controller's run comes from.
pub enum ReferenceRun<'a> {
    /// Run controller `1` (C1) or `2` (C2) now on these FMUs (`source` names them), the plant
    /// with `plant_settings` (`plant.NAME`, e.g. the perturbed plant the run used).
    Live {
        fmus: &'a crate::pid2018::Fmus,
        controller: i32,
        source: String,
        plant_settings: &'a [(String, String)],
    },
    /// A recorded run, read like the scored one with its own `ROLE=NAME` column options.
    Recorded {
        path: &'a Path,
        columns: &'a [String],
    },
}

/// `harness score`: write the JSON if asked, then print the run's indices against the reference
/// (files first: a closed stdout ends the process at its first print).
pub fn cli_score(
    run_path: &Path,
    reference: ReferenceRun,
    offsets: &Scenario,
    columns: &[String],
    ts: f64,
    w: Weights,
    json: Option<&Path>,
) -> anyhow::Result<()> {
    let overrides = column_options(columns)?;
    let run = read_run(run_path, ts, &overrides, offsets)?;
    let (ref_trial, ref_label) = match reference {
        ReferenceRun::Recorded { path, columns } => (
            read_run(path, ts, &column_options(columns)?, offsets)?.trial,
            path.display().to_string(),
        ),
        ReferenceRun::Live {
            fmus,
            controller: c,
            source,
            plant_settings,
        } => {
            if !(1..=2).contains(&c) {
                anyhow::bail!("--reference must be 1 (C1) or 2 (C2), got {c}");
            }
            if ts != crate::pid2018::TS {
                return Err(ScoreError::LiveTs(ts).into());
            }
            let lp = crate::pid2018::Loop::open(fmus)?;
            let (sc, _) = lp.scenario_for(offsets, plant_settings)?;
            let arm = crate::pid2018::learning::reference_arm(c, plant_settings);
            let trial = crate::pid2018::learning::run_arm(&lp, &sc, &arm, |_| {})?
                .pop()
                .expect("one trial")
                .signals;
            let with: Vec<String> = plant_settings
                .iter()
                .map(|(n, v)| format!("{n}={v}"))
                .collect();
            let with = if with.is_empty() {
                String::new()
            } else {
                format!(" with {}", with.join(", "))
            };
            (trial, format!("C{c} run now on {source}{with}"))
        }
    };
    covers_the_windows(&run_path.display().to_string(), &run.trial)?;
    covers_the_windows(&ref_label, &ref_trial)?;
    for line in off_the_input_limits(&run.trial) {
        eprintln!("warning: {}: {line}", run_path.display());
    }
    let s = score(&run.trial, &ref_trial, &w)?;
    let used: Vec<String> = Role::ALL
        .iter()
        .zip(&run.columns)
        .map(|(r, c)| match c {
            Some(c) => format!("{} = {c}", r.key()),
            None => format!(
                "{} = scenario + first {}",
                r.key(),
                Role::ALL[*r as usize - 4].variable()
            ),
        })
        .collect();
    if let Some(out) = json {
        let mut v = s.to_json();
        v["run_file"] = serde_json::json!(run_path.display().to_string());
        v["reference_run"] = serde_json::json!(ref_label);
        v["columns"] = serde_json::json!(used);
        v["weights"] = serde_json::json!(w.0);
        v["ts"] = serde_json::json!(ts);
        crate::cosim::util::write_atomic(out, serde_json::to_string_pretty(&v)?.as_bytes())
            .map_err(|e| anyhow::anyhow!("--json {e}"))?;
        eprintln!("wrote {}", out.display());
    }
    let t = &run.trial.time;
    println!(
        "run {} ({} samples, {} to {} s, Ts {} s): {}",
        run_path.display(),
        t.len(),
        t[0],
        t[t.len() - 1],
        ts,
        used.join(", ")
    );
    println!("reference: {ref_label}");
    print!("{}", s.table());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn no_offsets() -> Scenario {
        Scenario::parse("time,Tsec_evap_out_ref,TSH_ref\n0,0,0\n10,0,0\n").unwrap()
    }

    fn run(text: &str) -> Result<Run, ScoreError> {
        parse_run("run.csv", text, 1.0, &[], &no_offsets())
    }

    #[test]
    fn finds_columns_with_or_without_a_component_prefix() {
        let r = run("\"time\",\"plant.Tsec_evap_out\",\"plant.TSH\",\"controller.Av\",\"controller.Av_fb\",\"controller.N\",\"Tsec_evap_out_ref\",\"TSH_ref\"\n\
             0,-22,14,48,0,36,-22,14\n1,-22.5,13,49,1,37,-22.3,14\n")
        .unwrap();
        let names: Vec<_> = r.columns.iter().map(|c| c.clone().unwrap()).collect();
        assert_eq!(
            names,
            [
                "plant.Tsec_evap_out",
                "plant.TSH",
                "controller.Av",
                "controller.N",
                "Tsec_evap_out_ref",
                "TSH_ref"
            ]
        );
        assert_eq!(r.trial.u[0], [48.0, 49.0]);
        assert_eq!(r.trial.r[0], [-22.0, -22.3]);
    }

    #[test]
    fn ambiguous_missing_and_chosen_columns() {
        let text = "time,plant.Av,controller.Av,TSH,Tsec_evap_out,N\n0,1,2,3,4,5\n";
        let e = run(text).unwrap_err().to_string();
        assert!(
            e.contains("`plant.Av`, `controller.Av`") && e.contains("--column u1="),
            "{e}"
        );
        let o = column_options(&["u1=controller.Av".into()]).unwrap();
        let r = parse_run("run.csv", text, 1.0, &o, &no_offsets()).unwrap();
        assert_eq!(r.trial.u[0], [2.0]);
        let e = run("time,TSH,Tsec_evap_out,Av\n0,1,2,3\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("no column for u2 (`N`"), "{e}");
        let o = column_options(&["u2=speed".into()]).unwrap();
        let e = parse_run(
            "run.csv",
            "time,TSH,Tsec_evap_out,Av\n0,1,2,3\n",
            1.0,
            &o,
            &no_offsets(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("no column `speed`"), "{e}");
        for bad in ["u3=x", "u1", "u1="] {
            assert!(column_options(&[bad.into()]).is_err(), "{bad}");
        }
        // the last of two roles won, and one column could feed two roles
        for (pair, why) in [
            (
                ["u1=controller.Av", "u1=controller.N"],
                "the role is given twice",
            ),
            (
                ["u1=controller.N", "u2=controller.N"],
                "given to another role too",
            ),
            (["u1=time", "u2=controller.N"], "the time axis"),
        ] {
            let opts: Vec<String> = pair.iter().map(|s| s.to_string()).collect();
            let e = column_options(&opts).unwrap_err().to_string();
            assert!(e.contains(why), "{pair:?}: {e}");
        }
    }

    #[test]
    fn samples_the_grid_taking_the_row_after_an_event() {
        // rows every 0.5 s, and two rows at t = 2 (an event): the grid keeps t = 0, 1, 2, 3
        let text = "time,Tsec_evap_out,TSH,Av,N\n\
                    0,0,0,10,30\n0.5,9,9,99,99\n1,1,1,11,31\n1.5,9,9,99,99\n\
                    2,2,2,12,32\n2,2,2,13,33\n2.5,9,9,99,99\n3,3,3,14,34\n";
        let r = run(text).unwrap();
        assert_eq!(r.trial.time, [0.0, 1.0, 2.0, 3.0]);
        assert_eq!(r.trial.u[0], [10.0, 11.0, 13.0, 14.0]);
        assert_eq!(r.trial.u[1], [30.0, 31.0, 33.0, 34.0]);
        // a grid time without a row is refused, not interpolated
        let e = run("time,Tsec_evap_out,TSH,Av,N\n0,0,0,0,0\n0.7,0,0,0,0\n2,0,0,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("no row at t = 1 s"), "{e}");
        assert!(e.contains("write results at least that often"), "{e}");
        // rows every 0.3 s are often enough, only off the grid: said so
        let e = run("time,Tsec_evap_out,TSH,Av,N\n0,0,0,0,0\n0.3,0,0,0,0\n0.6,0,0,0,0\n0.9,0,0,0,0\n1.2,0,0,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no row at t = 1 s")
                && e.contains("at 0.9 and 1.2 s")
                && e.contains("off the grid"),
            "{e}"
        );
    }

    #[test]
    fn references_missing_from_the_file_come_from_the_offsets_and_the_first_outputs() {
        let offsets =
            Scenario::parse("time,Tsec_evap_out_ref,TSH_ref\n0,0,0\n2,0,0\n2,-0.5,1\n4,-0.5,1\n")
                .unwrap();
        let text =
            "time,Tsec_evap_out,TSH,Av,N\n0,-22,14,1,1\n1,-23,15,1,1\n2,-24,16,1,1\n3,-25,17,1,1\n";
        let r = parse_run("run.csv", text, 1.0, &[], &offsets).unwrap();
        assert_eq!(r.trial.r[0], [-22.0, -22.0, -22.5, -22.5]);
        assert_eq!(r.trial.r[1], [14.0, 14.0, 15.0, 15.0]);
        assert!(r.columns[4].is_none() && r.columns[5].is_none());
    }

    #[test]
    fn inputs_outside_the_plants_limits_are_named() {
        // a valve as a fraction (0.49 for 49 %), a speed in range
        let r = run("time,Tsec_evap_out,TSH,Av,N\n0,1,1,0.49,36\n1,1,1,0.5,37\n").unwrap();
        let w = off_the_input_limits(&r.trial);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].starts_with("u1 (Av) runs over [0.49, 0.5] %") && w[0].contains("10-100"),
            "{w:?}"
        );
        // on the limits, and within 1 % of the range past them: nothing to say
        let r = run("time,Tsec_evap_out,TSH,Av,N\n0,1,1,10,30\n1,1,1,100.5,50.1\n").unwrap();
        assert!(off_the_input_limits(&r.trial).is_empty());
    }

    #[test]
    fn bad_files_are_refused_with_the_row() {
        let e = run("t,TSH\n0,1\n").unwrap_err().to_string();
        assert!(e.contains("first column must be `time`"), "{e}");
        // Simulink's and Dymola's `Time` is the time axis
        assert!(run("Time,Tsec_evap_out,TSH,Av,N\n0,1,1,1,1\n1,1,1,1,1\n").is_ok());
        let e = run("time,Tsec_evap_out,TSH,Av,N\n0,0,0,0,0\n1,0,nan,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("row 3, column `TSH`: `nan`"), "{e}");
        let e = run("time,Tsec_evap_out,TSH,Av,N\n1,0,0,0,0\n0,0,0,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("not sorted"), "{e}");
        let e = run("time,Tsec_evap_out,TSH,Av,N\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("no data rows"), "{e}");
        // other columns may hold anything
        assert!(run("time,Tsec_evap_out,TSH,Av,N,mode\n0,0,0,0,0,on\n").is_ok());
        assert!(parse_run("r", "time,TSH\n", 0.0, &[], &no_offsets()).is_err());
    }

    #[test]
    fn huge_spans_and_tiny_steps_are_refused_without_walking_the_grid() {
        let e = run("time,Tsec_evap_out,TSH,Av,N\n0,1,1,1,1\n1e300,1,1,1,1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("no row at t = 1 s"), "{e}");
        let text = "time,Tsec_evap_out,TSH,Av,N\n0,1,1,1,1\n1,1,1,1,1\n";
        let e = parse_run("run.csv", text, 1e-12, &[], &no_offsets())
            .unwrap_err()
            .to_string();
        assert!(e.contains("no row at t = 0.000000000001 s"), "{e}");
    }

    #[test]
    fn signals_too_large_for_the_sums_are_refused() {
        let big = |v: f64| Trial {
            ts: 1.0,
            time: (0..=1200).map(f64::from).collect(),
            r: [vec![0.0; 1201], vec![0.0; 1201]],
            y: [vec![1.0; 1201], vec![1.0; 1201]],
            u: [
                (0..=1200)
                    .map(|k| if k % 2 == 0 { v } else { -v })
                    .collect(),
                vec![1.0; 1201],
            ],
        };
        let e = score(&big(1e308), &big(1.0), &Weights::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("the run's IAVU1 is not finite (inf)"), "{e}");
        let e = score(&big(1.0), &big(1e308), &Weights::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("the reference run's IAVU1 is not finite"), "{e}");
        let mut one = big(1.0);
        one.time.truncate(1);
        let e = score(&one, &big(1.0), &Weights::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("at least two samples"), "{e}");
    }

    /// Hand sums over 1201 samples: e1 = 0.5 from t = 1 s against 0.25, u1 moving 2 against 1,
    /// the same TSH error and compressor motion in both.
    #[test]
    fn scores_against_a_reference_run_by_hand() {
        let trial = |e1: f64, du: f64| {
            let k: Vec<f64> = (0..=1200).map(f64::from).collect();
            let step = |v: f64| k.iter().map(|&k| if k >= 1.0 { v } else { 0.0 }).collect();
            Trial {
                ts: 1.0,
                r: [vec![0.0; k.len()], vec![1.0; k.len()]],
                y: [step(e1), k.iter().map(|k| k % 2.0).collect()],
                u: [step(du), k.iter().map(|k| 30.0 + k % 3.0).collect()],
                time: k,
            }
        };
        let mut w = [0.0; 8];
        w[0] = 1.0;
        w[6] = 1.0;
        let s = score(
            &trial(0.5, 2.0),
            &trial(0.25, 1.0),
            &Weights::new(w).unwrap(),
        )
        .unwrap();
        assert_eq!(s.run.iae[0], 600.0);
        assert_eq!(s.reference.iae[0], 300.0);
        assert_eq!(s.relative.0[1..6], [1.0, 2.0, 1.0, 1.0, 1.0]);
        assert_eq!(s.relative.0[0], 2.0);
        assert_eq!(s.relative.0[6], 2.0);
        assert_eq!(s.j, 2.0);
        assert!(s.table().contains("J = 2.000000"));
        assert_eq!(s.to_json()["indices"]["RIAVU1"], 2.0);
        // references that differ, or another grid, are refused
        let mut other = trial(0.25, 1.0);
        other.r[1][2] = 1.5;
        let e = score(&trial(0.5, 2.0), &other, &Weights::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("TSH_ref differs") && e.contains("t = 2 s"),
            "{e}"
        );
        let mut short = trial(0.25, 1.0);
        short.time.pop();
        let [a, b] = &mut short.r;
        a.pop();
        b.pop();
        let e = score(&trial(0.5, 2.0), &short, &Weights::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("1201 samples") && e.contains("1200 (0 to 1199 s)"),
            "{e}"
        );
    }
}
