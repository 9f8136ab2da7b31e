//! A sweep split into shards, and their merge: `harness sweep --shard K/N` and `harness merge`.
//!
//! A sweep's arms are counted as [`sweep::arms`] lists them (the reference controller's first,
//! then the combinations in the grid's order); shard K of N runs the arms whose index is K
//! modulo N, so every shard gets a share of every region of the grid. A part file holds what
//! [`sweep::run_arms`] kept of each of its arms (absolute indices only: J needs the reference,
//! which only shard 0 runs) and the sweep's identity: the settings, the steady outputs and
//! checksums of the FMUs and the scenario. `harness merge` checks that the parts are of one
//! sweep and together hold every shard once, then builds the [`Sweep`] with
//! [`sweep::assemble`] and writes it as the unsplit sweep does, so the files are the same bytes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use serde::{Deserialize, Serialize};

use crate::cosim::scenario::Scenario;
use crate::cosim::ssp::{Type, Value};
use crate::cosim::util::{Staged, write_atomic};
use crate::pid2018::indices::{Absolute, Weights};
use crate::pid2018::learning::{Arm, progress_bar};
use crate::pid2018::sweep::{self, Axis, Grid, Kept, Request, Setup, Sweep};
use crate::pid2018::{Fmus, Loop};

/// What a part file says it is; a file without it is refused. Part 2: a reference arm that
/// does not learn numbers its one trial 1 (part 1 numbered it 0), so parts of the two kinds do
/// not merge.
const FORMAT: &str = "harness sweep part 2";

/// Shard `index` of `count` (0 <= index < count).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// `K/N`, K from 0 to N-1 (a Slurm array's task id runs from 0 too).
    pub fn parse(text: &str) -> Result<Shard> {
        let usage = "expected K/N with 0 <= K < N, e.g. 0/4";
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| anyhow!("--shard `{text}`: {usage}"))?;
        let num = |s: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| anyhow!("--shard `{text}`: `{s}` is not a whole number; {usage}"))
        };
        let (index, count) = (num(k)?, num(n)?);
        if count == 0 {
            bail!("--shard {text}: N must be at least 1");
        }
        if index >= count {
            bail!(
                "--shard {text}: K runs from 0 to N-1 (0 to {} here)",
                count - 1
            );
        }
        Ok(Shard { index, count })
    }

    /// Whether arm `arm` (an index into [`sweep::arms`]) is this shard's.
    pub fn holds(&self, arm: usize) -> bool {
        arm % self.count == self.index
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// An f64 written as its shortest round-trip text, so that a part read back holds the very
/// bits that were run (JSON numbers parse to the nearest double only at best effort).
#[derive(Debug, Clone, Copy)]
struct Exact(f64);

impl PartialEq for Exact {
    fn eq(&self, o: &Exact) -> bool {
        self.0.to_bits() == o.0.to_bits()
    }
}

impl Serialize for Exact {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&format!("{:?}", self.0))
    }
}

impl<'de> Deserialize<'de> for Exact {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Exact, D::Error> {
        let t = String::deserialize(d)?;
        t.parse()
            .map(Exact)
            .map_err(|_| serde::de::Error::custom(format!("`{t}` is not a number")))
    }
}

fn exact<const N: usize>(v: [f64; N]) -> [Exact; N] {
    v.map(Exact)
}

fn inexact<const N: usize>(v: [Exact; N]) -> [f64; N] {
    v.map(|x| x.0)
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct AxisSpec {
    name: String,
    #[serde(rename = "type")]
    ty: String,
    texts: Vec<String>,
}

/// The base arm of a sweep as a part holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ArmSpec {
    label: String,
    controller: i32,
    lffc: i32,
    gamma: Exact,
    tau: Exact,
    bsn_m: i32,
    iterations: usize,
    extra: Vec<(String, String)>,
}

/// Everything that decides a sweep's results: parts that differ in any of it are not merged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Identity {
    grid: Vec<AxisSpec>,
    base: ArmSpec,
    reference: i32,
    weights: [Exact; 8],
    /// The scenario as `sweep.json` names it.
    scenario: String,
    steady_outputs: [Exact; 2],
    /// CRC-32 of the plant FMU, the controller FMU and the scenario file.
    inputs: BTreeMap<String, String>,
}

fn type_name(t: Type) -> &'static str {
    match t {
        Type::Real => "Real",
        Type::Integer => "Integer",
        Type::Boolean => "Boolean",
        Type::String => "String",
    }
}

impl Identity {
    fn new(
        grid: &Grid,
        setup: &Setup,
        scenario: &str,
        steady: (f64, f64),
        inputs: &Inputs,
    ) -> Result<Self> {
        let b = &setup.base;
        Ok(Identity {
            grid: grid
                .axes
                .iter()
                .map(|a| AxisSpec {
                    name: a.name.clone(),
                    ty: type_name(a.values[0].ty()).into(),
                    texts: a.texts.clone(),
                })
                .collect(),
            base: ArmSpec {
                label: b.label.clone(),
                controller: b.controller,
                lffc: b.lffc,
                gamma: Exact(b.gamma),
                tau: Exact(b.tau),
                bsn_m: b.bsn_m,
                iterations: b.iterations,
                extra: b.extra.clone(),
            },
            reference: setup.reference,
            weights: exact(setup.weights.0),
            scenario: scenario.into(),
            steady_outputs: exact([steady.0, steady.1]),
            inputs: inputs.checksums()?,
        })
    }

    /// The grid and the setup back; the values parse as they did when the part was written.
    fn grid_and_setup(&self) -> Result<(Grid, Setup)> {
        let axes = self
            .grid
            .iter()
            .map(|a| {
                let ty = [Type::Real, Type::Integer, Type::Boolean, Type::String]
                    .into_iter()
                    .find(|t| type_name(*t) == a.ty)
                    .ok_or_else(|| anyhow!("axis {}: unknown type `{}`", a.name, a.ty))?;
                let values = a
                    .texts
                    .iter()
                    .map(|t| Value::parse_as(ty, t).map_err(|m| anyhow!("axis {}: {m}", a.name)))
                    .collect::<Result<Vec<_>>>()?;
                Ok(Axis {
                    name: a.name.clone(),
                    texts: a.texts.clone(),
                    values,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        let b = &self.base;
        let base = Arm {
            label: b.label.clone(),
            controller: b.controller,
            lffc: b.lffc,
            gamma: b.gamma.0,
            tau: b.tau.0,
            bsn_m: b.bsn_m,
            iterations: b.iterations,
            extra: b.extra.clone(),
            memory: None,
        };
        let setup = Setup {
            base,
            reference: self.reference,
            weights: Weights(inexact(self.weights)),
        };
        Ok((Grid { axes }, setup))
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct TrialPart {
    iteration: usize,
    /// IAE1, IAE2, ITAE1..4, IAVU1, IAVU2.
    absolute: [Exact; 8],
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct ArmPart {
    arm: usize,
    trials: Vec<TrialPart>,
    failure: Option<String>,
}

/// A part file.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Part {
    format: String,
    shard: usize,
    shards: usize,
    /// Arms of the whole sweep.
    arms: usize,
    sweep: Identity,
    outcomes: Vec<ArmPart>,
    /// The shard's own run, for the merge's report.
    wall_seconds: f64,
}

fn to_part((arm, (trials, failure)): (usize, Kept)) -> ArmPart {
    ArmPart {
        arm,
        trials: trials
            .into_iter()
            .map(|(iteration, a)| TrialPart {
                iteration,
                absolute: exact(a.as_array()),
            })
            .collect(),
        failure,
    }
}

fn from_part(p: ArmPart) -> Kept {
    let trials = p
        .trials
        .into_iter()
        .map(|t| {
            let a = inexact(t.absolute);
            let absolute = Absolute {
                iae: [a[0], a[1]],
                itae: [a[2], a[3], a[4], a[5]],
                iavu: [a[6], a[7]],
            };
            (t.iteration, absolute)
        })
        .collect();
    (trials, p.failure)
}

/// The files a sweep reads, for the checksums in its parts.
pub struct Inputs<'a> {
    pub fmus: &'a Fmus,
    pub scenario: &'a Path,
}

impl Inputs<'_> {
    fn checksums(&self) -> Result<BTreeMap<String, String>> {
        [
            ("plant", self.fmus.plant.as_path()),
            ("controller", self.fmus.controller.as_path()),
            ("scenario", self.scenario),
        ]
        .into_iter()
        .map(|(k, p)| {
            let b = std::fs::read(p).with_context(|| p.display().to_string())?;
            Ok((k.to_string(), format!("{:08x}", crc32fast::hash(&b))))
        })
        .collect()
    }
}

/// `harness sweep --dry-run`: check everything a run would (the grid, the FMUs, `--out`, the
/// shard), run nothing, and print the plan as one line of JSON.
pub fn cli_plan(inputs: Inputs, req: Request, shard: Option<Shard>) -> Result<()> {
    sweep::check_request(&req)?;
    let fmus = inputs.fmus;
    let lp = Loop::open(fmus)?;
    let (grid, setup) = sweep::prepare(&lp, &req)?;
    let arms = sweep::arms(&grid, &setup).len();
    // as the run checks them, without making the folders the run would make
    let made_by_the_run = |p: &Path| {
        p.parent()
            .is_some_and(|d| !d.as_os_str().is_empty() && !d.exists())
    };
    match (shard, req.out) {
        (Some(s), out) => {
            check_count(s, arms, grid.count())?;
            let out =
                out.ok_or_else(|| anyhow!("--shard {s}: give --out FILE for the part file"))?;
            if !made_by_the_run(out) {
                part_target(out, &inputs, req.keep)?;
            }
        }
        (None, Some(dir)) if made_by_the_run(dir) => {}
        (None, Some(dir)) => drop(Staged::new(dir, "--out", sweep::MARKER, req.keep)?),
        (None, None) => {}
    }
    let n = grid.count();
    println!(
        "{}",
        serde_json::json!({
            "combinations": n,
            "iterations": req.iterations,
            "arms": arms,
            "trials": n * req.iterations + 1,
        })
    );
    Ok(())
}

fn check_count(s: Shard, arms: usize, combinations: usize) -> Result<()> {
    if s.count > arms {
        bail!(
            "--shard {s}: the sweep has {arms} arms ({combinations} combinations and the \
             reference); give N of at most {arms}"
        );
    }
    Ok(())
}

/// The part file `--out` names: not a folder, none of the FMUs as opened nor the files the
/// command was given (`keep`; an SSP is unpacked to a temporary folder), its folder made.
fn part_target(out: &Path, opened: &Inputs, keep: &[(&Path, &str)]) -> Result<()> {
    let inputs: Vec<&Path> = [
        opened.fmus.plant.as_path(),
        opened.fmus.controller.as_path(),
        opened.scenario,
    ]
    .into_iter()
    .chain(keep.iter().map(|(p, _)| *p))
    .collect();
    if out.is_dir() {
        bail!(
            "--out {}: is a folder; with --shard, --out names the part file",
            out.display()
        );
    }
    if let Some(d) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(|e| anyhow!("--out {}: {e}", d.display()))?;
    }
    crate::cosim::util::check_output_file(out, "--out", &inputs)
}

/// `harness sweep --shard K/N --out FILE`: run the shard's arms and write the part file.
pub fn cli_shard(
    inputs: Inputs,
    offsets: &Scenario,
    scenario: &str,
    req: Request,
    shard: Shard,
) -> Result<()> {
    sweep::check_request(&req)?;
    let out = req
        .out
        .ok_or_else(|| anyhow!("--shard {shard}: give --out FILE for the part file"))?;
    let t0 = Instant::now();
    let lp = Loop::open(inputs.fmus)?;
    let (grid, setup) = sweep::prepare(&lp, &req)?;
    let arms = sweep::arms(&grid, &setup);
    check_count(shard, arms.len(), grid.count())?;
    part_target(out, &inputs, req.keep)?;
    let trials: usize = (0..arms.len())
        .filter(|i| shard.holds(*i))
        .map(|i| arms[i].iterations)
        .sum();
    let pb = progress_bar(trials as u64);
    let tick = |label: &str, i: usize| {
        pb.set_message(format!("{label} it {i}"));
        pb.inc(1);
    };
    let sweep::Ran {
        steady,
        arms: outcomes,
    } = sweep::run_arms(
        &lp,
        offsets,
        &grid,
        &setup,
        |i| shard.holds(i),
        req.parallel,
        &tick,
    )?;
    pb.finish_and_clear();
    // the reference fails the shard that runs it, as it fails the unsplit sweep
    if let Some((_, (_, Some(why)))) = outcomes.iter().find(|(i, _)| *i == 0) {
        bail!("the reference controller failed: {why}");
    }
    let done: usize = outcomes.iter().map(|(_, (t, _))| t.len()).sum();
    let ran = outcomes.len();
    let failed = outcomes.iter().filter(|(_, (_, f))| f.is_some()).count();
    let part = Part {
        format: FORMAT.into(),
        shard: shard.index,
        shards: shard.count,
        arms: arms.len(),
        sweep: Identity::new(&grid, &setup, scenario, steady, &inputs)?,
        outcomes: outcomes.into_iter().map(to_part).collect(),
        wall_seconds: t0.elapsed().as_secs_f64(),
    };
    let text = serde_json::to_string_pretty(&part)?;
    write_atomic(out, text.as_bytes()).map_err(|e| anyhow!("--out {e}"))?;
    eprintln!("wrote {}", out.display());
    println!(
        "shard {shard}: {ran} of {} arms, {} failed, {done} of {trials} trials completed, {:.2} s \
         wall",
        arms.len(),
        failed,
        part.wall_seconds
    );
    // Failed combinations are results (in the part and above), as in the unsplit sweep; the
    // merge fails when no combination of the whole sweep completed.
    Ok(())
}

fn read_part(p: &Path) -> Result<Part> {
    let text = std::fs::read_to_string(p).with_context(|| p.display().to_string())?;
    let not = |e: String| {
        anyhow!(
            "{}: not a part file of `harness sweep --shard` ({e})",
            p.display()
        )
    };
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| not(e.to_string()))?;
    match v.get("format").and_then(|f| f.as_str()) {
        Some(FORMAT) => {}
        Some(f) if f.starts_with("harness sweep part ") => bail!(
            "{}: a part file of another version of harness (\"{f}\", this one reads \
             \"{FORMAT}\"); run its shard again with this harness",
            p.display()
        ),
        _ => return Err(not(format!("no \"format\": \"{FORMAT}\""))),
    }
    serde_json::from_value(v).map_err(|e| not(e.to_string()))
}

/// The first field of the identities that differs.
fn differing(a: &Identity, b: &Identity) -> String {
    use serde_json::Value;
    /// Down to the first differing leaf: `base` alone would hide which setting (`-n` is
    /// `base.iterations`).
    fn first(path: String, a: &Value, b: &Value) -> Option<String> {
        match (a, b) {
            _ if a == b => None,
            (Value::Object(x), Value::Object(y)) => x.iter().find_map(|(k, v)| {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                first(p, v, y.get(k).unwrap_or(&Value::Null))
            }),
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
                .iter()
                .zip(y)
                .enumerate()
                .find_map(|(i, (v, w))| first(format!("{path}[{i}]"), v, w)),
            _ => Some(format!("`{path}`: {a} against {b}")),
        }
    }
    match (serde_json::to_value(a), serde_json::to_value(b)) {
        (Ok(x), Ok(y)) => first(String::new(), &x, &y).unwrap_or_else(|| "settings".into()),
        _ => "settings".into(),
    }
}

/// The sweep the parts make together, after checking that they are of one sweep and hold
/// every shard once; and the sum of the shards' wall times.
fn merge(paths: &[PathBuf]) -> Result<(Sweep, String, f64)> {
    let parts: Vec<Part> = paths.iter().map(|p| read_part(p)).collect::<Result<_>>()?;
    let (first, name) = (&parts[0], paths[0].display());
    for (p, path) in parts.iter().zip(paths).skip(1) {
        // the scenario is compared by its checksum: the path may be spelled another way on
        // another node (absolute, relative), the file being the same
        let theirs = Identity {
            scenario: first.sweep.scenario.clone(),
            ..p.sweep.clone()
        };
        if theirs != first.sweep {
            bail!(
                "{}: a part of another sweep than {name} (they differ in {})",
                path.display(),
                differing(&first.sweep, &theirs)
            );
        }
        if (p.shards, p.arms) != (first.shards, first.arms) {
            bail!(
                "{}: shard {}/{} of {} arms, but {name} is shard {}/{} of {} arms: parts of \
                 different splits",
                path.display(),
                p.shard,
                p.shards,
                p.arms,
                first.shard,
                first.shards,
                first.arms
            );
        }
    }
    let n = first.shards;
    let mut by_shard: Vec<Option<usize>> = vec![None; n];
    for (i, p) in parts.iter().enumerate() {
        let slot = by_shard.get_mut(p.shard).ok_or_else(|| {
            anyhow!(
                "{}: shard {}/{n} is out of range",
                paths[i].display(),
                p.shard
            )
        })?;
        if let Some(j) = slot {
            bail!(
                "shard {}/{n} is given twice: {} and {}",
                p.shard,
                paths[*j].display(),
                paths[i].display()
            );
        }
        *slot = Some(i);
    }
    let missing: Vec<String> = (0..n)
        .filter(|k| by_shard[*k].is_none())
        .map(|k| format!("{k}/{n}"))
        .collect();
    if !missing.is_empty() {
        bail!(
            "shard {} missing: the merge needs all {n} parts of the sweep",
            missing.join(", ")
        );
    }
    let (grid, setup) = first
        .sweep
        .grid_and_setup()
        .with_context(|| format!("{name}"))?;
    let arms = sweep::arms(&grid, &setup).len();
    if arms != first.arms {
        bail!("{name}: says {} arms, its grid has {arms}", first.arms);
    }
    let scenario = first.sweep.scenario.clone();
    let steady = inexact(first.sweep.steady_outputs);
    let mut kept: Vec<Option<Kept>> = vec![None; arms];
    let mut wall = 0.0;
    for (p, path) in parts.into_iter().zip(paths) {
        let shard = Shard {
            index: p.shard,
            count: n,
        };
        let held: Vec<usize> = p.outcomes.iter().map(|o| o.arm).collect();
        let want: Vec<usize> = (0..arms).filter(|i| shard.holds(*i)).collect();
        if held != want {
            bail!(
                "{}: holds arms {held:?}, not shard {shard}'s {want:?} (a damaged part?)",
                path.display()
            );
        }
        wall += p.wall_seconds;
        for o in p.outcomes {
            let i = o.arm;
            kept[i] = Some(from_part(o));
        }
    }
    let kept = kept
        .into_iter()
        .map(|k| k.expect("every arm checked"))
        .collect();
    let s = sweep::assemble(grid, setup, (steady[0], steady[1]), kept, wall)?;
    Ok((s, scenario, wall))
}

/// `harness merge PART... [--out DIR]`: the sweep the parts make, printed and written as
/// `harness sweep` does.
pub fn cli_merge(parts: &[PathBuf], out: Option<&Path>) -> Result<()> {
    if parts.is_empty() {
        bail!("give the part files (harness sweep --shard K/N --out FILE writes them)");
    }
    // replacing the folder would delete parts kept in it
    let given: Vec<(&Path, &str)> = parts.iter().map(|p| (p.as_path(), "the part")).collect();
    let staged = out
        .map(|dir| Staged::new(dir, "--out", sweep::MARKER, &given))
        .transpose()?;
    let (s, scenario, wall) = merge(parts)?;
    let how = format!(
        "merged from {} parts ({wall:.2} s wall in the shards)",
        parts.len()
    );
    s.finish(staged, out, &scenario, &how)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_as_k_of_n_from_zero_and_split_the_arms_round_robin() {
        let s = Shard::parse("1/3").unwrap();
        assert_eq!((s.index, s.count), (1, 3));
        assert_eq!(s.to_string(), "1/3");
        let held: Vec<usize> = (0..8).filter(|i| s.holds(*i)).collect();
        assert_eq!(held, [1, 4, 7]);
        for (text, needle) in [
            ("0/0", "N must be at least 1"),
            ("3/2", "K runs from 0 to N-1 (0 to 1 here)"),
            ("2/2", "K runs from 0 to N-1"),
            ("x", "expected K/N"),
            ("1/two", "`two` is not a whole number"),
            ("-1/2", "`-1` is not a whole number"),
            ("", "expected K/N"),
        ] {
            let e = Shard::parse(text).unwrap_err().to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
    }

    #[test]
    fn exact_numbers_keep_their_bits_through_json() {
        for x in [
            0.1 + 0.2,
            1.0 / 3.0,
            5e-324,
            -2.2250738585072014e-308,
            1e300,
        ] {
            let t = serde_json::to_string(&Exact(x)).unwrap();
            let y: Exact = serde_json::from_str(&t).unwrap();
            assert_eq!(y.0.to_bits(), x.to_bits(), "{t}");
        }
    }
}
