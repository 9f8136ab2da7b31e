//! The work of the general subcommands of the `harness` binary (`info`, `simulate`,
//! `ssp-pack`): the binary only parses its arguments into these calls.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow, bail};
use fmi2::model_description::ModelDescription;

use crate::cosim::describe::{self, describe};
use crate::cosim::master::{Algorithm, CsvStream, Options};
use crate::cosim::scenario::Scenario;
use crate::cosim::ssp::{self, Endpoint, Value};
use crate::cosim::system;
use crate::cosim::util;

/// `NAME=VALUE` split at the first `=`.
pub fn split_eq(s: &str) -> Result<(&str, &str)> {
    s.split_once('=')
        .ok_or_else(|| anyhow!("`{s}`: expected NAME=VALUE"))
}

/// The `--set NAME=VALUE` pairs of a command; a name given twice is refused.
pub fn name_values(set: &[String]) -> Result<Vec<(String, String)>> {
    name_values_by(set, |n| n)
}

/// As [`name_values`], with `same` mapping each name to the parameter it sets (two names of one
/// parameter are that parameter twice).
pub fn name_values_by(set: &[String], same: fn(&str) -> &str) -> Result<Vec<(String, String)>> {
    let pairs: Vec<(String, String)> = set
        .iter()
        .map(|s| split_eq(s).map(|(n, v)| (n.to_string(), v.to_string())))
        .collect::<Result<_>>()?;
    refuse_twice_as("--set", pairs.iter().map(|(n, _)| (same(n), n.as_str())))?;
    Ok(pairs)
}

/// Refuse a parameter that `opt` gives twice: the run would take one of the values without a
/// word, and the command line would say both.
pub fn refuse_twice<S: AsRef<str>>(opt: &str, names: impl IntoIterator<Item = S>) -> Result<()> {
    let names: Vec<S> = names.into_iter().collect();
    refuse_twice_as(opt, names.iter().map(|n| (n.as_ref(), n.as_ref())))
}

/// As [`refuse_twice`], each name given with the variable it sets (`key`): two names of one
/// variable (`X` and `controller.X`, `var` and `Model.var`) are that variable twice, and the
/// message names both spellings.
pub fn refuse_twice_as<'a, K: Eq + std::hash::Hash>(
    opt: &str,
    names: impl IntoIterator<Item = (K, &'a str)>,
) -> Result<()> {
    let mut seen = std::collections::HashMap::new();
    for (key, given) in names {
        match seen.get(&key) {
            Some(&first) if first == given => {
                bail!("{opt} {given}: the parameter is given twice; give each parameter once")
            }
            Some(&first) => bail!(
                "{opt} {first}: the parameter is given twice, as `{first}` and `{given}`, which \
                 set one variable; give each parameter once"
            ),
            None => {
                seen.insert(key, given);
            }
        }
    }
    Ok(())
}

/// `harness info`: identity, capabilities and variables of an FMU, as printed.
pub fn info(path: &Path) -> Result<String> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ssp"))
    {
        bail!(
            "{}: `harness info` takes an FMU, and this is an SSP (`harness simulate` runs it)",
            path.display()
        );
    }
    let fmu = system::open_fmu(path)?;
    let md = fmu.model_description();
    let mut s = String::new();
    writeln!(s, "file            {}", path.display())?;
    writeln!(s, "model name      {}", md.model_name)?;
    writeln!(s, "FMI version     {}", md.fmi_version)?;
    writeln!(s, "GUID            {}", md.guid)?;
    if let Some(d) = &md.description {
        writeln!(s, "description     {d}")?;
    }
    if let Some(t) = &md.generation_tool {
        writeln!(s, "generation tool {t}")?;
    }
    if let Some(cs) = &md.co_simulation {
        writeln!(s, "co-simulation   modelIdentifier {}", cs.model_identifier)?;
        let f = |b: Option<bool>| if b.unwrap_or(false) { "yes" } else { "no" };
        writeln!(
            s,
            "capabilities    variable step {}, get/set state {}, serialize state {}, needs execution tool {}, one instance per process {}",
            f(cs.can_handle_variable_communication_step_size),
            f(cs.can_get_and_set_fmu_state),
            f(cs.can_serialize_fmu_state),
            f(cs.needs_execution_tool),
            f(cs.can_be_instantiated_only_once_per_process),
        )?;
    }
    if md.model_exchange.is_some() {
        writeln!(s, "model exchange  yes")?;
    }
    if let Some(de) = &md.default_experiment {
        let o = |v: Option<f64>| v.map_or("-".to_string(), |x| x.to_string());
        writeln!(
            s,
            "default exp.    start {} stop {} step {} tolerance {}",
            o(de.start_time),
            o(de.stop_time),
            o(de.step_size),
            o(de.tolerance)
        )?;
    }
    writeln!(s)?;
    writeln!(
        s,
        "{:<24} {:<20} {:<11} {:<10} {:<8} {:<8} start",
        "name", "causality", "variability", "type", "unit", "vr"
    )?;
    use fmi2::model_description::VariableType as T;
    for v in md.variables() {
        let (ty, start) = match &v.kind {
            T::Real(a) => ("Real", a.start.map(|x| x.to_string())),
            T::Integer(a) => ("Integer", a.start.map(|x| x.to_string())),
            T::Boolean(a) => ("Boolean", a.start.map(|x| x.to_string())),
            T::String(a) => ("String", a.start.as_ref().map(|s| format!("{s:?}"))),
            T::Enumeration(a) => ("Enum", a.start.map(|x| x.to_string())),
        };
        writeln!(
            s,
            "{:<24} {:<20} {:<11} {:<10} {:<8} {:<8} {}",
            v.name,
            format!("{:?}", v.causality()).to_lowercase(),
            format!("{:?}", v.variability()).to_lowercase(),
            ty,
            v.kind.unit().unwrap_or("-"),
            v.value_reference,
            start.unwrap_or_else(|| "-".into())
        )?;
    }
    Ok(s)
}

/// Default smallest step of a Discard retry, s.
pub const MIN_STEP: f64 = 1e-6;

/// `harness simulate`: an FMU or an SSP, results as CSV in fmpy's format. Unset times come from
/// the file's default experiment, then 0 to 1 s in 500 steps. A run that fails still writes
/// every row up to the failure before it returns the error.
#[derive(Debug, Clone)]
pub struct Simulate {
    /// An .fmu or an .ssp.
    pub file: PathBuf,
    /// Input CSV in fmpy's format (columns named after inputs).
    pub input: Option<PathBuf>,
    /// NAME=VALUE (`var` for one FMU, `component.var` in a system).
    pub set: Vec<String>,
    pub start: Option<f64>,
    pub stop: Option<f64>,
    pub step: Option<f64>,
    pub algorithm: Algorithm,
    /// Smallest step a Discard retry may use (default [`MIN_STEP`], or the step when smaller).
    pub min_step: Option<f64>,
    /// Save states before each step, so that a Discard can be retried.
    pub rollback: bool,
    /// Run even more than [`MAX_STEPS`] steps.
    pub long_run: bool,
    pub output: PathBuf,
}

/// Most communication steps `harness simulate` takes without `--long-run` (a 1 s step covers
/// 11.6 days with them; the PID2018 trial takes 1200).
pub const MAX_STEPS: u64 = 1_000_000;

pub fn simulate(req: &Simulate) -> Result<()> {
    // the previous file is kept on a failure (as on an interrupt): say so, lest it be read as
    // this run's result
    let existed = util::is_file(&req.output);
    let mut wrote = false;
    simulate_into(req, &mut wrote)
        .map_err(|e| util::previous_kept(e, &req.output, existed && !wrote))
}

/// `simulate`'s times as given, before anything is opened: each a finite number, the steps > 0.
fn check_times(req: &Simulate) -> Result<()> {
    for (opt, v) in [
        ("--start", req.start),
        ("--stop", req.stop),
        ("--step", req.step),
    ] {
        if let Some(t) = v.filter(|t| !t.is_finite()) {
            bail!("{opt} {t:?}: not a finite number of seconds");
        }
    }
    if let Some(h) = req.step.filter(|h| *h <= 0.0) {
        bail!("--step {h:?}: the step must be > 0 s");
    }
    if let Some(m) = req.min_step.filter(|m| !(m.is_finite() && *m > 0.0)) {
        bail!("--min-step {m:?}: the smallest retry step must be a finite number of seconds > 0");
    }
    Ok(())
}

fn simulate_into(req: &Simulate, wrote: &mut bool) -> Result<()> {
    check_times(req)?;
    let mut inputs = vec![req.file.as_path()];
    inputs.extend(req.input.as_deref());
    util::check_output_file(&req.output, "--output", &inputs)?;
    let scenario = req.input.as_deref().map(Scenario::read).transpose()?;
    let set = name_values(&req.set)?;
    let mut loaded = system::load(&req.file, scenario.clone())?;
    // `var` and `Model.var` of one FMU (or two aliases) set one variable: given both, it is
    // given twice, and one value would be lost without a word
    let targets = set
        .iter()
        .map(|(n, _)| Ok((loaded.master.setting_target(n)?, n.as_str())))
        .collect::<Result<Vec<_>>>()?;
    refuse_twice_as("--set", targets)?;
    for (n, v) in &set {
        // the run would overwrite it at once; only the initialization would see it
        if let Some(by) = loaded.master.driver(n)? {
            bail!(
                "--set {n}: the input is driven by {by} during the run, so a value here would only \
                 change the initialization; drive it from the input file instead, or set what \
                 drives it"
            );
        }
        loaded.master.set_text(n, v)?;
    }
    let start = req.start.or(loaded.start).unwrap_or(0.0);
    let stop = req.stop.or(loaded.stop).unwrap_or(start + 1.0);
    let step = req
        .step
        .or(loaded.step)
        .unwrap_or(((stop - start) / 500.0).max(1e-9));
    if let Some(sc) = &scenario
        && let Some(t) = off_grid_event(sc, start, stop, step)
    {
        // fmpy shortens its step to meet an event; this master holds its grid
        eprintln!(
            "warning: --input {}: the step at t = {t} s falls between communication points \
             (every {step} s from {start} s), so it takes effect at the next one; give a \
             --step that divides the event times",
            req.input.as_deref().unwrap_or(Path::new("")).display()
        );
    }
    let opts = Options {
        start,
        stop,
        step,
        algorithm: req.algorithm,
        // a default larger than the step (an FMU's sub-microsecond experiment) is the step
        min_step: req.min_step.unwrap_or(MIN_STEP.min(step)),
        rollback: req.rollback,
        progress: true,
        ..Default::default()
    };
    // a stop the user did not give is the file's: say which
    let stop_is = match req.stop {
        Some(_) => format!("--stop {stop:?}"),
        None => format!("the stop {stop:?} s (the file's default experiment)"),
    };
    if stop < start {
        bail!(
            "{}: the stop time is before the start time {start:?} s",
            stop_is
        );
    }
    if let Some(m) = req.min_step.filter(|m| *m > step) {
        bail!("--min-step {m:?}: the smallest retry step is larger than the step of {step:?} s");
    }
    // steps below the resolution of the times would not advance them (1e308 + 1 == 1e308)
    let far = start.abs().max(stop.abs());
    if far + step == far || !(stop - start).is_finite() {
        bail!(
            "{}: times near {far:?} s cannot advance by a step of {step:?} s (beyond f64's \
             resolution); take a larger step or a shorter run",
            stop_is
        );
    }
    // the steps as the master counts them; huge counts are refused before anything runs
    let steps = ((stop - start) / step).ceil();
    if steps > MAX_STEPS as f64 && !req.long_run {
        bail!(
            "{}: {start:?} to {stop:?} s in steps of {step:?} s is {steps:.0} steps, more than \
             {MAX_STEPS}; give --long-run to run it anyway",
            stop_is
        );
    }
    let output = &req.output;
    let names = loaded.master.recorded_names().to_vec();
    // rows stream to the file, so memory stays flat; a file the disk cannot hold is refused
    // before the first step (each value takes at least "0.0" and a separator)
    let points = loaded.master.points(&opts)?;
    let least = points as f64 * (names.len() + 1) as f64 * 4.0;
    if let Some(free) = util::free_space(output).filter(|f| least > *f as f64) {
        bail!(
            "{}: {points} points of {} variables need at least {:.1} GB for {}, more than the \
             {:.1} GB free there: shorten the run or take a larger step",
            stop_is,
            names.len(),
            least / 1e9,
            output.display(),
            free as f64 / 1e9
        );
    }
    let mut csv = CsvStream::create(output, &names, loaded.master.recorded_types())?;
    let r = match loaded.master.run_into(&opts, &mut csv) {
        Ok(r) => r,
        Err(e) => {
            // keep what was computed: every row up to the failure
            let rows = csv.rows();
            if rows > 0 {
                csv.commit()?;
                *wrote = true;
                eprintln!(
                    "wrote {} ({rows} points up to the failure)",
                    output.display()
                );
            }
            return Err(e.into());
        }
    };
    let rows = csv.rows();
    let hint = match (&scenario, csv.first_row()) {
        (Some(s), Some(first)) => offsets_hint(s, &names, first),
        _ => None,
    };
    csv.commit()?;
    *wrote = true;
    if let Some((unit, t)) = r.terminated_early {
        // the rows up to the end are kept (they show what went wrong); the run still failed
        let why = r.end_messages.join(" | ");
        let hint = hint.map(|h| format!("; {h}")).unwrap_or_default();
        bail!(
            "`{unit}` ended the simulation at t = {t} s, before the stop time {stop} s: {why}{hint} \
             (the {rows} points up to t = {t} s are in {})",
            output.display()
        );
    }
    // A run may also finish on references that look like offsets: say so, the numbers are
    // probably not what the user meant.
    if let Some(h) = hint {
        eprintln!("warning: {h}");
    }
    eprintln!(
        "wrote {} ({rows} points, {} variables)",
        output.display(),
        names.len()
    );
    Ok(())
}

/// The first step of `sc` (two rows at one time) inside (start, stop) that is not on the grid
/// start + k step.
fn off_grid_event(sc: &Scenario, start: f64, stop: f64, step: f64) -> Option<f64> {
    sc.time
        .windows(2)
        .filter(|w| w[0] == w[1] && w[0] > start && w[0] < stop)
        .map(|w| w[0])
        .find(|&t| {
            let k = (t - start) / step;
            (k - k.round()).abs() > 1e-9 * k.abs().max(1.0)
        })
}

/// Why an input's references may be wrong, when they look like offsets: a column `X_ref` that
/// is 0 at the start while the recorded output `X` (or `comp.X`) is far from 0 there; `names`
/// are the recorded columns and `first` their values at the start.
pub fn offsets_hint(input: &Scenario, names: &[String], first: &[f64]) -> Option<String> {
    for (j, name) in input.names.iter().enumerate() {
        let Some(out) = name.strip_suffix("_ref") else {
            continue;
        };
        let Some(y) = names
            .iter()
            .position(|n| n == out || n.ends_with(&format!(".{out}")))
            .and_then(|i| first.get(i))
        else {
            continue;
        };
        let r0 = input.value(j, input.time[0], false, false);
        if r0 == 0.0 && y.abs() > 1.0 {
            return Some(format!(
                "the input's `{name}` is 0 at the start while `{out}` is {y}: its references \
                 look like offsets, and this run wants absolute ones (`harness \
                 absolute-scenario` writes them)"
            ));
        }
    }
    None
}

/// `comp.var=VALUE` parameter values, each checked against and typed by its component's
/// variable; `mds` are the components (name, modelDescription).
pub fn parse_parameters(
    mds: &[(String, ModelDescription)],
    params: &[String],
) -> Result<Vec<ssp::Parameter>> {
    let parsed: Vec<ssp::Parameter> = params
        .iter()
        .map(|p| {
            let (n, v) = split_eq(p)?;
            let e = Endpoint::parse(n);
            let comp = e
                .element
                .clone()
                .ok_or_else(|| anyhow!("--param {n}: use comp.var"))?;
            let md = &mds
                .iter()
                .find(|(c, _)| *c == comp)
                .ok_or_else(|| anyhow!("--param {n}: no component `{comp}`"))?
                .1;
            let var = md.variable(&e.connector).ok_or_else(|| {
                anyhow!("--param {n}: `{comp}` has no variable `{}`", e.connector)
            })?;
            // as `simulate --set`: a value an importer may not set would be refused at load
            if !crate::cosim::master::settable(var) {
                bail!(
                    "--param {n}: `{}` ({:?}, {:?}) cannot be set",
                    e.connector,
                    var.causality(),
                    var.variability()
                );
            }
            let ty = describe::ssp_type(var.base_type());
            let value = Value::parse_as(ty, v).map_err(|m| anyhow!("--param {n}: {m}"))?;
            Ok(ssp::Parameter {
                target: e,
                value,
                unit: None,
            })
        })
        .collect::<Result<_>>()?;
    refuse_twice("--param", parsed.iter().map(|p| p.target.to_string()))?;
    Ok(parsed)
}

/// `harness ssp-pack` (generic): an SSP of the FMUs (`NAME=PATH`), connections
/// (`comp.out=comp.in`, `sysinput=comp.in`, `comp.out=sysoutput`) and parameter values.
pub fn ssp_pack(
    output: &Path,
    name: &str,
    fmus: &[String],
    connect: &[String],
    params: &[String],
    stop: Option<f64>,
) -> Result<()> {
    if fmus.is_empty() {
        bail!("a system needs at least one FMU");
    }
    if let Some(t) = stop.filter(|t| !(t.is_finite() && *t > 0.0)) {
        bail!("--stop {t}: the stop time must be a finite number of seconds > 0");
    }
    let mut opened: Vec<(String, ModelDescription)> = Vec::new();
    let mut paths = Vec::new();
    for f in fmus {
        let (n, p) = split_eq(f)?;
        // `comp.var` in --connect and --param splits at the first dot
        if n.is_empty() || n.contains('.') {
            bail!("--fmu {f}: the component name must be non-empty and without `.`");
        }
        if opened.iter().any(|(o, _)| o == n) {
            bail!("--fmu {f}: the component `{n}` is given twice");
        }
        let fmu = system::open_fmu(Path::new(p))?;
        opened.push((n.to_string(), fmu.model_description().clone()));
        paths.push(PathBuf::from(p));
    }
    let given: Vec<&Path> = paths.iter().map(PathBuf::as_path).collect();
    util::check_output_file(output, "--output", &given)?;
    let mut links = Vec::new();
    let mut inputs = Vec::new();
    let mut outputs = Vec::new();
    for c in connect {
        let (a, b) = split_eq(c)?;
        match (a.contains('.'), b.contains('.')) {
            (true, true) => links.push((a.to_string(), b.to_string())),
            (false, true) => inputs.push((a.to_string(), b.to_string())),
            (true, false) => outputs.push((a.to_string(), b.to_string())),
            (false, false) => bail!("--connect {c}: one side must be `component.variable`"),
        }
    }
    let comps: Vec<(String, &ModelDescription, String)> = opened
        .iter()
        .zip(&paths)
        .map(|((n, md), p)| {
            let file = p
                .file_name()
                .map(|f| f.to_string_lossy().to_string())
                .unwrap_or_default();
            (n.clone(), md, format!("resources/{file}"))
        })
        .collect();
    let sys = describe(
        name,
        &comps,
        &links,
        &inputs,
        &outputs,
        parse_parameters(&opened, params)?,
        stop,
    )
    .map_err(|e| anyhow!("{e}"))?;
    ssp::write(output, &sys, &paths)?;
    eprintln!("wrote {}", output.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hint(input: &Scenario, y0: f64) -> Option<String> {
        offsets_hint(input, &["plant.TSH".into()], &[y0])
    }

    #[test]
    fn an_input_step_between_communication_points_is_found() {
        let sc = Scenario::parse("time,u\n0,0\n0.3,0\n0.3,1\n1,1\n1,2\n2,2\n").unwrap();
        assert_eq!(off_grid_event(&sc, 0.0, 2.0, 0.25), Some(0.3));
        // on the grid (0.3 = 3 x 0.1, within rounding), or outside the run
        assert_eq!(off_grid_event(&sc, 0.0, 2.0, 0.1), None);
        assert_eq!(off_grid_event(&sc, 0.5, 2.0, 0.25), None);
    }

    #[test]
    fn references_starting_at_zero_far_from_the_output_are_named_as_offsets() {
        let offsets = Scenario::parse("time,TSH_ref\n0,0\n10,-0.3\n").unwrap();
        let h = hint(&offsets, 9.5).expect("a hint");
        assert!(
            h.contains("`TSH_ref` is 0") && h.contains("look like offsets"),
            "{h}"
        );
        // absolute references, or an output that is itself near 0, give none
        let absolute = Scenario::parse("time,TSH_ref\n0,9.5\n10,9.2\n").unwrap();
        assert_eq!(hint(&absolute, 9.5), None);
        assert_eq!(hint(&offsets, 0.2), None);
        // a column without a recorded output of its name says nothing
        let other = Scenario::parse("time,Av_ref\n0,0\n").unwrap();
        assert_eq!(hint(&other, 9.5), None);
    }
}
