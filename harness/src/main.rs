//! `harness`: inspect and simulate FMUs and SSPs, and run the PID2018 campaign.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, anyhow, bail};
use clap::{Parser, Subcommand, ValueEnum};

use harness::indices::Weights;
use harness::master::{Algorithm, Options};
use harness::scenario::Scenario;
use harness::ssp::{Endpoint, Value};
use harness::{campaign, learning, pid2018, score, ssp, sweep, system, tune};

#[derive(Parser)]
#[command(
    name = "harness",
    version,
    about = "FMI 2.0 co-simulation master and the PID2018 campaign"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Clone, Copy, ValueEnum)]
enum Alg {
    GaussSeidel,
    Jacobi,
}

#[derive(Subcommand)]
enum Cmd {
    /// Identity, capabilities and variables of an FMU.
    Info { fmu: PathBuf },
    /// Simulate an FMU or an SSP and write the results as CSV (fmpy's format).
    Simulate {
        /// An .fmu or an .ssp.
        file: PathBuf,
        /// Input CSV in fmpy's format (columns named after inputs).
        #[arg(long)]
        input: Option<PathBuf>,
        /// NAME=VALUE (NAME is `var` for one FMU, `component.var` in a system); repeatable.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        #[arg(long)]
        start: Option<f64>,
        #[arg(long)]
        stop: Option<f64>,
        /// Communication step size.
        #[arg(long)]
        step: Option<f64>,
        #[arg(long, value_enum, default_value = "gauss-seidel")]
        algorithm: Alg,
        /// Smallest step a Discard retry may use.
        #[arg(long, default_value_t = 1e-6)]
        min_step: f64,
        /// Do not save states before each step (faster; a Discard then ends the run).
        #[arg(long)]
        no_rollback: bool,
        #[arg(long, short)]
        output: PathBuf,
    },
    /// Write an SSP from FMUs, connections and parameter values.
    SspPack {
        #[arg(long, short)]
        output: PathBuf,
        /// The PID2018 loop: components `plant` and `controller` with the benchmark's wiring.
        #[arg(long)]
        pid2018: bool,
        #[arg(long, default_value = "target/fmu/RefrigerationPlant.fmu")]
        plant: PathBuf,
        #[arg(long, default_value = "target/fmu/PidLffcController.fmu")]
        controller: PathBuf,
        /// System name (generic mode).
        #[arg(long, default_value = "System")]
        name: String,
        /// NAME=PATH of a component FMU (generic mode); repeatable.
        #[arg(long = "fmu", value_name = "NAME=PATH")]
        fmus: Vec<String>,
        /// FROM=TO: `comp.out=comp.in`, `sysinput=comp.in` or `comp.out=sysoutput` (generic
        /// mode); repeatable.
        #[arg(long = "connect", value_name = "FROM=TO")]
        connect: Vec<String>,
        /// comp.var=VALUE parameter values; repeatable (added to the preset's).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        #[arg(long)]
        stop: Option<f64>,
    },
    /// Turn a scenario with reference offsets into absolute references for this plant.
    AbsoluteScenario {
        #[arg(long, default_value = "target/fmu/RefrigerationPlant.fmu")]
        plant: PathBuf,
        #[arg(long, default_value = "target/fmu/PidLffcController.fmu")]
        controller: PathBuf,
        /// Scenario with offsets (default scenarios/standard.csv).
        scenario: Option<PathBuf>,
        #[arg(long, short)]
        output: PathBuf,
    },
    /// One controller and LFFC setting over N iterations, per-iteration indices.
    Learn {
        #[command(flatten)]
        fmus: FmuArgs,
        #[command(flatten)]
        arm: ArmArgs,
        #[arg(long, default_value_t = 0.1)]
        gamma: f64,
        #[arg(long, default_value_t = 0.0)]
        tau: f64,
        #[arg(long, default_value_t = 9)]
        bsn_m: i32,
        /// Extra controller parameters NAME=VALUE; repeatable.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Write per-iteration CSVs, learn.json and the figures (SVG) here.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// A grid of learning settings: every combination N iterations, ranked by the last J.
    Sweep {
        #[command(flatten)]
        fmus: FmuArgs,
        #[command(flatten)]
        arm: ArmArgs,
        /// A controller parameter (gamma, tau, bsn_m or any other) and its values; repeatable,
        /// the combinations are the cartesian product.
        #[arg(long = "grid", value_name = "NAME=V1,V2,...", required = true)]
        grid: Vec<String>,
        /// Controller parameters NAME=VALUE for every combination and the reference; repeatable.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Write sweep.csv, sweep.json and j_iterations.svg here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run the combinations one after another (results are identical either way).
        #[arg(long)]
        serial: bool,
    },
    /// Nelder-Mead over the four PI gains minimising J against C1.
    Tune {
        #[command(flatten)]
        fmus: FmuArgs,
        #[arg(long, default_value_t = 60)]
        max_iters: u64,
        #[arg(long, default_value = "target/tune/pistar.json")]
        out: PathBuf,
        /// Controller parameters NAME=VALUE for C1 and PI* alike; repeatable.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
    },
    /// The whole campaign: C1..C5, CSVs, summary.json, report.md and plots.
    Benchmark {
        #[command(flatten)]
        fmus: FmuArgs,
        #[arg(long, default_value = "target/benchmark")]
        out: PathBuf,
        /// Run the trials one after another (results are identical either way).
        #[arg(long)]
        serial: bool,
        /// Controller parameters NAME=VALUE for every arm (e.g. C1 gains); repeatable.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
    },
    /// The benchmark's indices of a recorded run (any tool's CSV) against C1 or C2.
    Score {
        /// The run: a CSV with `time` first and the outputs, inputs and (optionally)
        /// references as columns, as fmpy or the harness write results.
        run: PathBuf,
        /// Reference controller, run now on the FMUs (1 = C1, 2 = C2).
        #[arg(long, default_value_t = 1, conflicts_with = "reference_run",
              value_parser = clap::value_parser!(i32).range(1..=2))]
        reference: i32,
        /// A recorded run of the reference controller instead, read like RUN.
        #[arg(long, value_name = "CSV")]
        reference_run: Option<PathBuf>,
        /// ROLE=COLUMN where the defaults do not find a column: y1 (Tsec_evap_out), y2 (TSH),
        /// u1 (Av), u2 (N), r1 (Tsec_evap_out_ref), r2 (TSH_ref); repeatable. Without
        /// reference columns the references are the scenario's offsets plus the first outputs.
        #[arg(long = "column", value_name = "ROLE=COLUMN")]
        columns: Vec<String>,
        /// As --column, for the --reference-run file; repeatable.
        #[arg(
            long = "reference-column",
            value_name = "ROLE=COLUMN",
            requires = "reference_run"
        )]
        reference_columns: Vec<String>,
        /// Sampling time of the indices, s.
        #[arg(long, default_value_t = 1.0)]
        ts: f64,
        /// Also write the scores as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        #[command(flatten)]
        fmus: FmuArgs,
    },
    /// Soak: many closed-loop trials (C1 with learning, one memory file) in this one process;
    /// prints the resident size and the open file descriptors, and fails when the resident size
    /// grows by more than --max-rss-growth-mb after the first 100 trials or a descriptor leaks.
    Soak {
        #[command(flatten)]
        fmus: FmuArgs,
        #[arg(long, default_value_t = 10_000)]
        trials: usize,
        /// Trial length, s (the standard scenario's 1200 s by default).
        #[arg(long)]
        length: Option<f64>,
        /// 0 = no learning, 1 = BSN, 2 = LPF.
        #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(i32).range(0..=2))]
        lffc: i32,
        #[arg(long, default_value_t = 5.0)]
        max_rss_growth_mb: f64,
    },
    /// Timing: one closed-loop trial, the master's overhead, the campaign serial and parallel.
    Bench {
        #[command(flatten)]
        fmus: FmuArgs,
        /// Also time the campaign (serial and parallel).
        #[arg(long)]
        campaign: bool,
        /// Trials to average over.
        #[arg(long, default_value_t = 5)]
        repeat: usize,
        /// Controller parameters NAME=VALUE for every trial; repeatable.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
    },
}

/// The learning arm's controller, LFFC, iterations and the reference controller of J.
#[derive(clap::Args, Clone)]
struct ArmArgs {
    /// Base controller: 1 = C1, 2 = C2, 3 = PI*.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(i32).range(1..=3))]
    base: i32,
    /// 0 = none, 1 = BSN, 2 = LPF.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(i32).range(0..=2))]
    lffc: i32,
    #[arg(long, short = 'n', default_value_t = 10)]
    iterations: usize,
    /// Reference controller for the relative indices (1 = C1, 2 = C2).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(i32).range(1..=2))]
    reference: i32,
}

#[derive(clap::Args, Clone)]
struct FmuArgs {
    #[arg(long, default_value = "target/fmu/RefrigerationPlant.fmu")]
    plant: PathBuf,
    #[arg(long, default_value = "target/fmu/PidLffcController.fmu")]
    controller: PathBuf,
    /// Take the plant and controller FMUs from this SSP (components `plant`, `controller`).
    #[arg(long)]
    system: Option<PathBuf>,
    /// Scenario with reference offsets (default scenarios/standard.csv).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Weights of J, eight comma-separated numbers in the paper's order (default all 1).
    #[arg(long, value_name = "W1,...,W8")]
    weights: Option<String>,
}

impl FmuArgs {
    /// The FMU files, and the unpacked SSP that holds them when `--system` is given.
    fn fmus(&self) -> Result<(pid2018::Fmus, Option<ssp::Ssp>)> {
        let Some(sys) = &self.system else {
            return Ok((
                pid2018::Fmus {
                    plant: self.plant.clone(),
                    controller: self.controller.clone(),
                },
                None,
            ));
        };
        let s = ssp::Ssp::open(sys)?;
        let path = |name: &str| -> Result<PathBuf> {
            let c = s
                .system
                .component(name)
                .ok_or_else(|| anyhow!("{}: no component `{name}`", sys.display()))?;
            Ok(s.fmu_path(c))
        };
        let f = pid2018::Fmus {
            plant: path(pid2018::PLANT)?,
            controller: path(pid2018::CONTROLLER)?,
        };
        Ok((f, Some(s)))
    }
    fn weights(&self) -> Result<Weights> {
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
    fn scenario(&self) -> Result<Scenario> {
        let p = self
            .scenario
            .clone()
            .unwrap_or_else(pid2018::standard_scenario_path);
        Ok(Scenario::read(&p)?)
    }
}

/// Resident set size (kB) and open file descriptors of this process, from /proc.
fn rss_kb_and_fds() -> Result<(u64, usize)> {
    let status = std::fs::read_to_string("/proc/self/status")?;
    let rss = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .ok_or_else(|| anyhow!("no VmRSS in /proc/self/status"))?;
    let fds = std::fs::read_dir("/proc/self/fd")?.count();
    Ok((rss, fds))
}

fn soak(
    f: &pid2018::Fmus,
    offsets: &Scenario,
    trials: usize,
    length: Option<f64>,
    lffc: i32,
    max_growth_mb: f64,
) -> Result<()> {
    let lp = pid2018::Loop::open(f)?;
    let sc = pid2018::absolute_scenario(offsets, lp.steady_outputs()?)?;
    let dir = tempfile::tempdir()?;
    let memory = dir.path().join("soak-memory.bin");
    let stop = length.unwrap_or(*sc.time.last().expect("a scenario has rows"));
    let mut m = lp.master("-soak", Some(sc))?;
    let c = |n: &str| format!("{}.{n}", pid2018::CONTROLLER);
    m.set_text(&c("lffc"), &lffc.to_string())?;
    m.set_text(&c("trial_length"), &format!("{stop:?}"))?;
    if lffc != 0 {
        m.set_text(&c("learn"), "true")?;
        m.set_text(&c("memory_file"), &memory.to_string_lossy())?;
    } else {
        m.set_text(&c("learn"), "false")?;
    }
    let opts = Options {
        start: 0.0,
        stop,
        step: pid2018::TS,
        print_warnings: false,
        ..Default::default()
    };
    let (rss_start, fds_start) = rss_kb_and_fds()?;
    let t0 = std::time::Instant::now();
    let mut base = None;
    let mut peak = 0;
    for k in 1..=trials {
        let r = m.run(&opts).with_context(|| format!("soak trial {k}"))?;
        if let Some((unit, t)) = r.terminated_early {
            bail!("soak trial {k}: `{unit}` ended it early at t = {t} s");
        }
        let (rss, fds) = rss_kb_and_fds()?;
        peak = peak.max(rss);
        if k == 100.min(trials) {
            base = Some((rss, fds));
        }
        if k % 1000 == 0 || k == trials {
            eprintln!(
                "soak: trial {k}: RSS {:.1} MB, {fds} fds, {:.0} s",
                rss as f64 / 1024.0,
                t0.elapsed().as_secs_f64()
            );
        }
    }
    let (rss_end, fds_end) = rss_kb_and_fds()?;
    let (rss_100, fds_100) = base.unwrap_or((rss_start, fds_start));
    let growth_mb = (rss_end as f64 - rss_100 as f64) / 1024.0;
    println!(
        "soak: {trials} trials of {stop} s in {:.0} s; RSS {:.1} MB at start, {:.1} MB after trial {}, {:.1} MB at the end (growth {growth_mb:+.2} MB, peak {:.1} MB); open fds {fds_start} at start, {fds_100} after trial {}, {fds_end} at the end",
        t0.elapsed().as_secs_f64(),
        rss_start as f64 / 1024.0,
        rss_100 as f64 / 1024.0,
        100.min(trials),
        rss_end as f64 / 1024.0,
        peak as f64 / 1024.0,
        100.min(trials),
    );
    if growth_mb > max_growth_mb {
        bail!("resident size grew by {growth_mb:.2} MB after trial 100 (limit {max_growth_mb} MB)");
    }
    if fds_end > fds_100 {
        bail!(
            "{} file descriptors leaked after trial 100",
            fds_end - fds_100
        );
    }
    Ok(())
}

fn split_eq(s: &str) -> Result<(&str, &str)> {
    s.split_once('=')
        .ok_or_else(|| anyhow!("`{s}`: expected NAME=VALUE"))
}

/// The `--set NAME=VALUE` pairs of a command.
fn name_values(set: &[String]) -> Result<Vec<(String, String)>> {
    set.iter()
        .map(|s| split_eq(s).map(|(n, v)| (n.to_string(), v.to_string())))
        .collect()
}

fn info(path: &Path) -> Result<()> {
    let fmu = system::open_fmu(path)?;
    let md = fmu.model_description();
    println!("file            {}", path.display());
    println!("model name      {}", md.model_name);
    println!("FMI version     {}", md.fmi_version);
    println!("GUID            {}", md.guid);
    if let Some(d) = &md.description {
        println!("description     {d}");
    }
    if let Some(t) = &md.generation_tool {
        println!("generation tool {t}");
    }
    if let Some(cs) = &md.co_simulation {
        println!("co-simulation   modelIdentifier {}", cs.model_identifier);
        let f = |b: Option<bool>| if b.unwrap_or(false) { "yes" } else { "no" };
        println!(
            "capabilities    variable step {}, get/set state {}, serialize state {}, needs execution tool {}, one instance per process {}",
            f(cs.can_handle_variable_communication_step_size),
            f(cs.can_get_and_set_fmu_state),
            f(cs.can_serialize_fmu_state),
            f(cs.needs_execution_tool),
            f(cs.can_be_instantiated_only_once_per_process),
        );
    }
    if md.model_exchange.is_some() {
        println!("model exchange  yes");
    }
    if let Some(de) = &md.default_experiment {
        let o = |v: Option<f64>| v.map_or("-".to_string(), |x| x.to_string());
        println!(
            "default exp.    start {} stop {} step {} tolerance {}",
            o(de.start_time),
            o(de.stop_time),
            o(de.step_size),
            o(de.tolerance)
        );
    }
    println!();
    println!(
        "{:<24} {:<20} {:<11} {:<10} {:<8} {:<8} start",
        "name", "causality", "variability", "type", "unit", "vr"
    );
    use fmi2::model_description::VariableType as T;
    for v in md.variables() {
        let (ty, start) = match &v.kind {
            T::Real(a) => ("Real", a.start.map(|x| x.to_string())),
            T::Integer(a) => ("Integer", a.start.map(|x| x.to_string())),
            T::Boolean(a) => ("Boolean", a.start.map(|x| x.to_string())),
            T::String(a) => ("String", a.start.as_ref().map(|s| format!("{s:?}"))),
            T::Enumeration(a) => ("Enum", a.start.map(|x| x.to_string())),
        };
        println!(
            "{:<24} {:<20} {:<11} {:<10} {:<8} {:<8} {}",
            v.name,
            format!("{:?}", v.causality()).to_lowercase(),
            format!("{:?}", v.variability()).to_lowercase(),
            ty,
            v.kind.unit().unwrap_or("-"),
            v.value_reference,
            start.unwrap_or_else(|| "-".into())
        );
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn simulate(
    file: &Path,
    input: Option<&Path>,
    set: &[String],
    start: Option<f64>,
    stop: Option<f64>,
    step: Option<f64>,
    alg: Alg,
    min_step: f64,
    rollback: bool,
    output: &Path,
) -> Result<()> {
    let scenario = input.map(Scenario::read).transpose()?;
    let mut loaded = system::load(file, scenario)?;
    for s in set {
        let (n, v) = split_eq(s)?;
        loaded.master.set_text(n, v)?;
    }
    let start = start.or(loaded.start).unwrap_or(0.0);
    let stop = stop.or(loaded.stop).unwrap_or(start + 1.0);
    let step = step
        .or(loaded.step)
        .unwrap_or(((stop - start) / 500.0).max(1e-9));
    let opts = Options {
        start,
        stop,
        step,
        algorithm: match alg {
            Alg::GaussSeidel => Algorithm::GaussSeidel,
            Alg::Jacobi => Algorithm::Jacobi,
        },
        min_step,
        rollback,
        ..Default::default()
    };
    let r = match loaded.master.run(&opts) {
        Ok(r) => r,
        Err(e) => {
            // keep what was computed: every row up to the failure
            if let Some(rows) = loaded.master.take_failed_rows() {
                rows.write_csv(output)?;
                eprintln!(
                    "wrote {} ({} points up to the failure)",
                    output.display(),
                    rows.time.len()
                );
            }
            return Err(e.into());
        }
    };
    r.table.write_csv(output)?;
    if let Some((unit, t)) = r.terminated_early {
        let why = r.end_messages.join(" | ");
        eprintln!("note: `{unit}` ended the simulation at t = {t} s: {why}");
    }
    eprintln!(
        "wrote {} ({} points, {} variables)",
        output.display(),
        r.table.time.len(),
        r.table.names.len()
    );
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn ssp_pack(
    output: &Path,
    pid: bool,
    plant: &Path,
    controller: &Path,
    name: &str,
    fmus: &[String],
    connect: &[String],
    params: &[String],
    stop: Option<f64>,
) -> Result<()> {
    let parse_params = |mds: &[(String, fmi2::model_description::ModelDescription)]| {
        params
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
                use fmi2::model_description::BaseType as B;
                let ty = match var.base_type() {
                    B::Real => ssp::Type::Real,
                    B::Integer => ssp::Type::Integer,
                    B::Boolean => ssp::Type::Boolean,
                    B::String => ssp::Type::String,
                };
                let value = Value::parse_as(ty, v).map_err(|m| anyhow!("--param {n}: {m}"))?;
                Ok(ssp::Parameter { target: e, value })
            })
            .collect::<Result<Vec<_>>>()
    };
    if pid {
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
        for extra in parse_params(&mds)? {
            parameters.retain(|q| q.target != extra.target);
            parameters.push(extra);
        }
        let sys = pid2018::system_description(&mds[0].1, &mds[1].1, parameters)
            .map_err(|e| anyhow!("{e}"))?;
        ssp::write(
            output,
            &sys,
            &[plant.to_path_buf(), controller.to_path_buf()],
        )?;
    } else {
        if fmus.is_empty() {
            bail!("give --pid2018 or at least one --fmu NAME=PATH");
        }
        let mut opened = Vec::new();
        let mut paths = Vec::new();
        for f in fmus {
            let (n, p) = split_eq(f)?;
            let fmu = system::open_fmu(Path::new(p))?;
            opened.push((n.to_string(), fmu.model_description().clone()));
            paths.push(PathBuf::from(p));
        }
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
        let comps: Vec<(String, &fmi2::model_description::ModelDescription, String)> = opened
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
        let sys = pid2018::describe(
            name,
            &comps,
            &links,
            &inputs,
            &outputs,
            parse_params(&opened)?,
            stop,
        )
        .map_err(|e| anyhow!("{e}"))?;
        ssp::write(output, &sys, &paths)?;
    }
    eprintln!("wrote {}", output.display());
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Info { fmu } => info(&fmu),
        Cmd::Simulate {
            file,
            input,
            set,
            start,
            stop,
            step,
            algorithm,
            min_step,
            no_rollback,
            output,
        } => simulate(
            &file,
            input.as_deref(),
            &set,
            start,
            stop,
            step,
            algorithm,
            min_step,
            !no_rollback,
            &output,
        ),
        Cmd::SspPack {
            output,
            pid2018,
            plant,
            controller,
            name,
            fmus,
            connect,
            params,
            stop,
        } => ssp_pack(
            &output,
            pid2018,
            &plant,
            &controller,
            &name,
            &fmus,
            &connect,
            &params,
            stop,
        ),
        Cmd::AbsoluteScenario {
            plant,
            controller,
            scenario,
            output,
        } => {
            let lp = pid2018::Loop::open(&pid2018::Fmus { plant, controller })?;
            let y0 = lp.steady_outputs()?;
            let p = scenario.unwrap_or_else(pid2018::standard_scenario_path);
            let abs = pid2018::absolute_scenario(&Scenario::read(&p)?, y0)?;
            abs.write(&output)
                .with_context(|| format!("cannot write {}", output.display()))?;
            eprintln!(
                "wrote {} (Tsec_evap_out(0) = {} degC, TSH(0) = {} K)",
                output.display(),
                y0.0,
                y0.1
            );
            Ok(())
        }
        Cmd::Learn {
            fmus,
            arm:
                ArmArgs {
                    base: controller,
                    lffc,
                    iterations,
                    reference,
                },
            gamma,
            tau,
            bsn_m,
            set,
            out,
        } => {
            let mut extra = name_values(&set)?;
            if controller == 3 {
                // the same PI* as the campaign's C5; --set values still win
                extra.splice(0..0, campaign::pistar_settings()?);
            }
            let arm = learning::Arm {
                label: format!("controller {controller} lffc {lffc}"),
                controller,
                lffc,
                gamma,
                tau,
                bsn_m,
                iterations,
                extra,
            };
            let (f, _keep) = fmus.fmus()?;
            learning::cli_learn(
                &f,
                &fmus.scenario()?,
                &arm,
                reference,
                out.as_deref(),
                fmus.weights()?,
            )
        }
        Cmd::Sweep {
            fmus,
            arm:
                ArmArgs {
                    base,
                    lffc,
                    iterations,
                    reference,
                },
            grid,
            set,
            out,
            serial,
        } => {
            let set = name_values(&set)?;
            let weights = fmus.weights()?;
            let offsets = fmus.scenario()?;
            let scenario = fmus
                .scenario
                .clone()
                .unwrap_or_else(pid2018::standard_scenario_path);
            let (f, _keep) = fmus.fmus()?;
            sweep::cli_sweep(
                &f,
                &offsets,
                &scenario.display().to_string(),
                sweep::Request {
                    base,
                    lffc,
                    iterations,
                    reference,
                    grid: &grid,
                    set: &set,
                    weights,
                    parallel: !serial,
                    out: out.as_deref(),
                },
            )
        }
        Cmd::Tune {
            fmus,
            max_iters,
            out,
            set,
        } => {
            let (f, _keep) = fmus.fmus()?;
            let common = name_values(&set)?;
            tune::cli_tune(
                &f,
                &fmus.scenario()?,
                max_iters,
                &out,
                &common,
                fmus.weights()?,
            )
        }
        Cmd::Benchmark {
            fmus,
            out,
            serial,
            set,
        } => {
            let (f, _keep) = fmus.fmus()?;
            let common = name_values(&set)?;
            campaign::cli_benchmark(
                &f,
                &fmus.scenario()?,
                &out,
                !serial,
                &common,
                fmus.weights()?,
            )
        }
        Cmd::Score {
            run,
            reference,
            reference_run,
            columns,
            reference_columns,
            ts,
            json,
            fmus,
        } => {
            let (f, _keep) = fmus.fmus()?;
            let source = match &reference_run {
                Some(path) => score::ReferenceRun::Recorded {
                    path,
                    columns: &reference_columns,
                },
                None => score::ReferenceRun::Live {
                    fmus: &f,
                    controller: reference,
                    // an SSP is unpacked to a temporary directory: name the file the user gave
                    source: match &fmus.system {
                        Some(sys) => sys.display().to_string(),
                        None => f.plant.display().to_string(),
                    },
                },
            };
            score::cli_score(
                &run,
                source,
                &fmus.scenario()?,
                &columns,
                ts,
                fmus.weights()?,
                json.as_deref(),
            )
        }
        Cmd::Soak {
            fmus,
            trials,
            length,
            lffc,
            max_rss_growth_mb,
        } => {
            let (f, _keep) = fmus.fmus()?;
            soak(
                &f,
                &fmus.scenario()?,
                trials,
                length,
                lffc,
                max_rss_growth_mb,
            )
        }
        Cmd::Bench {
            fmus,
            campaign: with_campaign,
            repeat,
            set,
        } => {
            let (f, _keep) = fmus.fmus()?;
            let common = name_values(&set)?;
            campaign::cli_bench(&f, &fmus.scenario()?, with_campaign, repeat, &common)
        }
    }
}

fn main() -> ExitCode {
    // A closed pipe (`harness learn | head`) ends the process quietly, as it does other Unix
    // tools; Rust's default turns it into a panic in println!. Every command writes its files
    // (each through a temporary file renamed into place) before it prints its table.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of one signal before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // one line: the whole cause chain, without a cause its wrapper already printed
            let mut msg: Vec<String> = Vec::new();
            for c in e.chain() {
                let t = c.to_string();
                if !msg.last().is_some_and(|m| m.contains(&t)) {
                    msg.push(t);
                }
            }
            eprintln!("error: {}", msg.join(": ").replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn cli_definition_is_consistent() {
        use clap::CommandFactory;
        super::Cli::command().debug_assert();
    }
}
