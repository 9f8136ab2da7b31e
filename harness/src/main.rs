//! `harness`: inspect and simulate FMUs and SSPs, and run the PID2018 campaign. This file only
//! parses arguments; the work is in the library (`cosim::commands`, `pid2018::commands`).
//!
//! A negative number after a space (`--start -1`) would be a flag to clap: every numeric option
//! (and number list) sets `allow_hyphen_values`, per argument (clap 4's place for it; the
//! command-wide setting is deprecated and would reach paths and names too). Not
//! `allow_negative_numbers`: clap's test of "a number" takes neither a negative exponent nor a
//! leading dot (`-1e-3`, `-.5`) nor a list (`-0.5,1.2`), which would stay "unexpected
//! argument". The value goes to the option's own parser instead, and as no number parser takes
//! a flag, a flag given where the value belongs is refused, never read as a number (`--stop
//! --no-rollback`: an invalid value for --stop; `--stop --step 1`: `1` is unexpected); a value
//! out of range is refused by its parser or the command.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::{Parser, Subcommand, ValueEnum};

use harness::cosim::{self, Algorithm};
use harness::pid2018::{self, commands};

/// Where scripts/build-fmus.sh puts the FMUs (relative to the repository).
const PLANT_FMU: &str = "target/fmu/RefrigerationPlant.fmu";
const CONTROLLER_FMU: &str = "target/fmu/PidLffcController.fmu";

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
    Info {
        /// The .fmu file.
        fmu: PathBuf,
    },
    /// Simulate an FMU or an SSP and write the results as CSV (fmpy's format).
    Simulate {
        /// An .fmu or an .ssp.
        file: PathBuf,
        /// Input CSV in fmpy's format (columns named after inputs; default: none, inputs keep
        /// their start values).
        #[arg(long)]
        input: Option<PathBuf>,
        /// NAME=VALUE (NAME is `var` for one FMU, `component.var` in a system); repeatable, each
        /// variable once (one FMU's `var` and `Model.var` are one).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Start time, s [default: the file's default experiment, else 0].
        #[arg(long, allow_hyphen_values = true)]
        start: Option<f64>,
        /// Stop time, s [default: the file's default experiment, else start + 1].
        #[arg(long, allow_hyphen_values = true)]
        stop: Option<f64>,
        /// Communication step size, s [default: the FMU's default experiment (for an SSP, the
        /// smallest of its FMUs' default steps), else (stop - start) / 500].
        #[arg(long, allow_hyphen_values = true)]
        step: Option<f64>,
        /// Master algorithm: each FMU sees its inputs of this step (gauss-seidel) or of the
        /// step before (jacobi).
        #[arg(long, value_enum, default_value = "gauss-seidel")]
        algorithm: Alg,
        /// Smallest step a Discard retry may use, s [default: 1e-6, or the step when smaller].
        #[arg(long, allow_hyphen_values = true)]
        min_step: Option<f64>,
        /// Do not save states before each step (faster; a Discard then ends the run).
        #[arg(long)]
        no_rollback: bool,
        /// Allow more than 1000000 communication steps (rows stream to the output file, so
        /// memory stays flat; a file the disk could not hold is refused either way).
        #[arg(long)]
        long_run: bool,
        /// Result CSV (fmpy's format).
        #[arg(long, short)]
        output: PathBuf,
    },
    /// Write an SSP from FMUs, connections and parameter values.
    SspPack {
        /// The .ssp file to write.
        #[arg(long, short)]
        output: PathBuf,
        /// The PID2018 loop: components `plant` and `controller` with the benchmark's wiring
        /// and its 1200 s stop time (the generic mode's options do not apply).
        #[arg(long, conflicts_with_all = ["name", "fmus", "connect", "stop"])]
        pid2018: bool,
        /// Plant FMU (--pid2018 mode).
        #[arg(long, default_value = PLANT_FMU)]
        plant: PathBuf,
        /// Controller FMU (--pid2018 mode).
        #[arg(long, default_value = CONTROLLER_FMU)]
        controller: PathBuf,
        /// System name (generic mode).
        #[arg(long, default_value = "System")]
        name: String,
        /// NAME=PATH of a component FMU (generic mode); repeatable.
        #[arg(long = "fmu", value_name = "NAME=PATH")]
        fmus: Vec<String>,
        /// FROM=TO: `comp.out=comp.in`, `sysinput=comp.in` or `comp.out=sysoutput` (generic
        /// mode); repeatable. Checked as `simulate` checks them: an output into an input of
        /// its type, a system input into an input or a tunable parameter.
        #[arg(long = "connect", value_name = "FROM=TO")]
        connect: Vec<String>,
        /// comp.var=VALUE parameter values; repeatable (added to the preset's).
        #[arg(long = "param", value_name = "NAME=VALUE")]
        params: Vec<String>,
        /// Stop time of the system's default experiment, s (default: none written).
        #[arg(long, allow_hyphen_values = true)]
        stop: Option<f64>,
    },
    /// Turn a scenario with reference offsets into absolute references for this plant.
    AbsoluteScenario {
        /// Plant FMU whose steady outputs are added to the offsets.
        #[arg(long, default_value = PLANT_FMU)]
        plant: PathBuf,
        /// Controller FMU that holds the plant at its operating point.
        #[arg(long, default_value = CONTROLLER_FMU)]
        controller: PathBuf,
        /// Scenario with offsets, running to 1200 s at least as scored trials must (default
        /// scenarios/standard.csv).
        scenario: Option<PathBuf>,
        /// The scenario CSV with absolute references to write.
        #[arg(long, short)]
        output: PathBuf,
    },
    /// One controller and LFFC setting over N iterations, per-iteration indices.
    Learn {
        #[command(flatten)]
        fmus: FmuArgs,
        #[command(flatten)]
        arm: ArmArgs,
        /// Learning gain of the LFFC (dimensionless, 0 < gamma <= 1; --lffc 1 or 2 only)
        /// [default: 0.1].
        #[arg(long, allow_hyphen_values = true)]
        gamma: Option<f64>,
        /// Time constant of the LPF's zero-phase low-pass, s; 0 = no filtering (--lffc 2 only)
        /// [default: 0].
        #[arg(long, allow_hyphen_values = true)]
        tau: Option<f64>,
        /// Half support of the BSN's B-splines in samples: support 2 m Ts (--lffc 1 only)
        /// [default: 9].
        #[arg(long, allow_hyphen_values = true)]
        bsn_m: Option<i32>,
        /// Extra controller parameters NAME=VALUE; repeatable, each NAME once (one that neither
        /// the arm nor the reference uses is refused).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Learning memory: resume from FILE when it exists and write the learned memory back
        /// to it after the last iteration (default: start from nothing, keep nothing).
        #[arg(long, value_name = "FILE")]
        memory: Option<PathBuf>,
        /// Write per-iteration CSVs, learn.json and the figures (SVG) here (default: print
        /// only; an existing folder is replaced as a whole, so one holding an input is refused).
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
        /// Controller parameters NAME=VALUE for every combination and the reference; repeatable,
        /// each NAME once.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Write sweep.csv, sweep.json and j_iterations.svg here (default: print only); with
        /// --shard, the part file to write.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run the combinations one after another (results are identical either way).
        #[arg(long)]
        serial: bool,
        /// Run only shard K of N (K from 0 to N-1: the arms whose index is K modulo N) and
        /// write a part file to --out for `harness merge` (default: the whole sweep).
        #[arg(long, value_name = "K/N")]
        shard: Option<String>,
        /// Check the arguments, the FMUs and --out, run nothing, and print the number of
        /// combinations, arms and trials as JSON.
        #[arg(long)]
        dry_run: bool,
    },
    /// Merge the part files of `harness sweep --shard K/N` into the unsplit sweep's files.
    Merge {
        /// The part files, every shard of one sweep once.
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        /// Write sweep.csv, sweep.json and j_iterations.svg here (default: print only).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Nelder-Mead over the four PI gains minimising J against C1.
    Tune {
        #[command(flatten)]
        fmus: FmuArgs,
        /// Most Nelder-Mead iterations (each a few trials).
        #[arg(long, default_value_t = 60, allow_hyphen_values = true)]
        max_iters: u64,
        /// Where to write the gains (JSON); `benchmark` and `--base 3` read the default one.
        #[arg(long, default_value = "target/tune/pistar.json")]
        out: PathBuf,
        /// Controller parameters NAME=VALUE for C1 and PI* alike; repeatable.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
    },
    /// C6 (C1 + index-optimal ILC, its model from the nominal plant) learning on perturbed
    /// plants: each uncertainty factor of the plant alone at each level, then all together.
    Robust {
        #[command(flatten)]
        fmus: FmuArgs,
        /// C6's learning iterations on each plant.
        #[arg(long, short = 'n', default_value_t = 20, allow_hyphen_values = true)]
        iterations: usize,
        /// Factor levels, comma-separated (each in [0.2, 5], each once, not 1: the nominal
        /// plant, which the study always runs).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "0.8,1.2",
            allow_hyphen_values = true
        )]
        levels: Vec<f64>,
        /// Controller parameters NAME=VALUE for C6 and its C1 reference (e.g. ilc_prox);
        /// repeatable.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<String>,
        /// Write robust.md, robust.json and the plots here (default: print only; an existing
        /// folder is replaced as a whole, so one holding an input is refused).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run the plants one after another (results are identical either way).
        #[arg(long)]
        serial: bool,
    },
    /// The whole campaign: C1..C6, the C4 variant table and C6 on perturbed plants; CSVs,
    /// summary.json, report.md and plots.
    Benchmark {
        #[command(flatten)]
        fmus: FmuArgs,
        /// Folder for the CSVs, summary.json, report.md and plots (replaced as a whole).
        #[arg(long, default_value = "target/benchmark")]
        out: PathBuf,
        /// Run the trials one after another (results are identical either way).
        #[arg(long)]
        serial: bool,
        /// Only the C1-C6 arms: no C4 variant table and no robustness study (about a tenth of
        /// the time: 3 s against 25 s on a 2-core machine).
        #[arg(long)]
        quick: bool,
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
              value_parser = clap::value_parser!(i32).range(1..=2), allow_hyphen_values = true)]
        reference: i32,
        /// A recorded run of the reference controller instead, read like RUN (default: none,
        /// the reference runs now).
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
        #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
        ts: f64,
        /// Also write the scores as JSON here (default: print only).
        #[arg(long)]
        json: Option<PathBuf>,
        /// A plant parameter plant.NAME=VALUE for the reference run now, e.g. the perturbed
        /// plant the run was made on (plant.factor_valve_cv=1.2); repeatable. The reference
        /// controller itself is the benchmark's.
        #[arg(
            long = "set",
            value_name = "NAME=VALUE",
            conflicts_with = "reference_run"
        )]
        set: Vec<String>,
        #[command(flatten)]
        fmus: FmuArgs,
    },
    /// Soak: many closed-loop trials (C1 with learning, one memory file) in this one process;
    /// prints the resident size and the open file descriptors, and fails when the resident size
    /// grows by more than --max-rss-growth-mb after the first 100 trials or a descriptor leaks.
    Soak {
        #[command(flatten)]
        fmus: FmuArgs,
        /// Closed-loop trials to run.
        #[arg(long, default_value_t = 10_000, allow_hyphen_values = true)]
        trials: usize,
        /// Trial length, s (the standard scenario's 1200 s by default).
        #[arg(long, allow_hyphen_values = true)]
        length: Option<f64>,
        /// 0 = no learning, 1 = BSN, 2 = LPF, 3 = quadratic norm-optimal ILC, 4 = index-optimal
        /// ILC (C6).
        #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(i32).range(0..=4),
              allow_hyphen_values = true)]
        lffc: i32,
        /// Largest allowed growth of the resident size after the first 100 trials, MB.
        #[arg(long, default_value_t = 5.0, allow_hyphen_values = true)]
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
        #[arg(long, default_value_t = 5, allow_hyphen_values = true)]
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
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(i32).range(1..=3),
          allow_hyphen_values = true)]
    base: i32,
    /// 0 = none, 1 = BSN, 2 = LPF, 3 = quadratic norm-optimal ILC (weights --set ilc_q_Tsec=..
    /// etc.), 4 = index-optimal ILC (C6 with --base 1; --set ilc_prox=..); the ILC's model by
    /// --set model_file=PATH, the FMU's own by default.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(i32).range(0..=4),
          allow_hyphen_values = true)]
    lffc: i32,
    /// Trials (iterations) of the arm, at least 1.
    #[arg(long, short = 'n', default_value_t = 10, allow_hyphen_values = true)]
    iterations: usize,
    /// Reference controller for the relative indices (1 = C1, 2 = C2).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(i32).range(1..=2),
          allow_hyphen_values = true)]
    reference: i32,
}

#[derive(clap::Args, Clone)]
struct FmuArgs {
    /// Plant FMU (the default is found from any folder of the repository's build).
    #[arg(long, default_value = PLANT_FMU)]
    plant: PathBuf,
    /// Controller FMU (the default is found as the plant's).
    #[arg(long, default_value = CONTROLLER_FMU)]
    controller: PathBuf,
    /// Take the plant and controller FMUs from this SSP (components `plant`, `controller`;
    /// default: --plant and --controller, which it excludes). Only the FMUs: an SSP whose
    /// components, wiring or bindings differ from ssp-pack --pid2018's is refused.
    #[arg(long, conflicts_with_all = ["plant", "controller"])]
    system: Option<PathBuf>,
    /// Scenario with reference offsets (default scenarios/standard.csv).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Weights of J, eight comma-separated numbers in the paper's order (default all 1; bench
    /// and soak, which compute no J, refuse it).
    #[arg(long, value_name = "W1,...,W8", allow_hyphen_values = true)]
    weights: Option<String>,
}

/// A default FMU path that is not there from the current folder, taken from the repository
/// this binary was built in, so that the defaults work from any folder.
fn found(p: &std::path::Path, default: &str) -> PathBuf {
    if p == std::path::Path::new(default) && !p.exists() {
        let built = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join(p);
        if built.exists() {
            return built;
        }
    }
    p.to_path_buf()
}

impl FmuArgs {
    fn inputs(&self) -> commands::Inputs {
        commands::Inputs {
            plant: found(&self.plant, PLANT_FMU),
            controller: found(&self.controller, CONTROLLER_FMU),
            system: self.system.clone(),
            scenario: self.scenario.clone(),
            weights: self.weights.clone(),
        }
    }
}

impl ArmArgs {
    fn choice(&self) -> commands::ArmChoice {
        commands::ArmChoice {
            base: self.base,
            lffc: self.lffc,
            iterations: self.iterations,
            reference: self.reference,
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::Info { fmu } => {
            print!("{}", cosim::commands::info(&fmu)?);
            Ok(())
        }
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
            long_run,
            output,
        } => cosim::commands::simulate(&cosim::commands::Simulate {
            file,
            input,
            set,
            start,
            stop,
            step,
            algorithm: match algorithm {
                Alg::GaussSeidel => Algorithm::GaussSeidel,
                Alg::Jacobi => Algorithm::Jacobi,
            },
            min_step,
            rollback: !no_rollback,
            long_run,
            output,
        }),
        Cmd::SspPack {
            output,
            pid2018: true,
            plant,
            controller,
            params,
            ..
        } => commands::ssp_pack(&output, &plant, &controller, &params),
        Cmd::SspPack { fmus, .. } if fmus.is_empty() => {
            bail!("give --pid2018 or at least one --fmu NAME=PATH")
        }
        Cmd::SspPack {
            output,
            name,
            fmus,
            connect,
            params,
            stop,
            ..
        } => cosim::commands::ssp_pack(&output, &name, &fmus, &connect, &params, stop),
        Cmd::AbsoluteScenario {
            plant,
            controller,
            scenario,
            output,
        } => commands::absolute_scenario(
            &pid2018::Fmus {
                plant: found(&plant, PLANT_FMU),
                controller: found(&controller, CONTROLLER_FMU),
            },
            scenario.as_deref(),
            &output,
        ),
        Cmd::Learn {
            fmus,
            arm,
            gamma,
            tau,
            bsn_m,
            set,
            memory,
            out,
        } => commands::learn(
            &fmus.inputs(),
            &commands::Learn {
                arm: arm.choice(),
                gamma,
                tau,
                bsn_m,
                set,
                memory,
                out,
            },
        ),
        Cmd::Sweep {
            fmus,
            arm,
            grid,
            set,
            out,
            serial,
            shard,
            dry_run,
        } => commands::sweep(
            &fmus.inputs(),
            arm.choice(),
            &grid,
            &set,
            out.as_deref(),
            !serial,
            &commands::SweepMode { shard, dry_run },
        ),
        Cmd::Merge { parts, out } => commands::merge(&parts, out.as_deref()),
        Cmd::Tune {
            fmus,
            max_iters,
            out,
            set,
        } => commands::tune(&fmus.inputs(), max_iters, &out, &set),
        Cmd::Robust {
            fmus,
            iterations,
            levels,
            set,
            out,
            serial,
        } => commands::robust(
            &fmus.inputs(),
            &commands::Robust {
                iterations,
                levels,
                set,
                out,
                parallel: !serial,
            },
        ),
        Cmd::Benchmark {
            fmus,
            out,
            serial,
            quick,
            set,
        } => commands::benchmark(&fmus.inputs(), &out, !serial, !quick, &set),
        Cmd::Score {
            run,
            reference,
            reference_run,
            columns,
            reference_columns,
            ts,
            json,
            set,
            fmus,
        } => commands::score(
            &fmus.inputs(),
            &commands::Score {
                run,
                reference,
                reference_run,
                columns,
                reference_columns,
                ts,
                json,
                set,
            },
        ),
        Cmd::Soak {
            fmus,
            trials,
            length,
            lffc,
            max_rss_growth_mb,
        } => commands::soak(
            &fmus.inputs(),
            &commands::Soak {
                trials,
                length,
                lffc,
                max_rss_growth_mb,
            },
        ),
        Cmd::Bench {
            fmus,
            campaign,
            repeat,
            set,
        } => commands::bench(&fmus.inputs(), campaign, repeat, &set),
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
    // an interrupted run removes what it was writing, leaving the previous results as they were
    harness::cosim::util::remove_partial_output_on_interrupt();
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

    fn parse(args: &[&str]) -> Result<super::Cmd, clap::Error> {
        use clap::Parser;
        super::Cli::try_parse_from(std::iter::once("harness").chain(args.iter().copied()))
            .map(|c| c.cmd)
    }

    /// A negative number after a space is the option's value (clap takes `-1` for a flag
    /// unless told), and a flag after an option is still not its value.
    #[test]
    fn a_negative_number_after_a_space_is_the_options_value() {
        use super::Cmd;
        let sim = ["simulate", "x.fmu", "-o", "o.csv"];
        let with = |extra: &[&'static str]| -> Vec<&'static str> {
            sim.iter().copied().chain(extra.iter().copied()).collect()
        };
        match parse(&with(&[
            "--start", "-1", "--stop", "-.5", "--step", "-1e-3",
        ]))
        .unwrap()
        {
            Cmd::Simulate {
                start, stop, step, ..
            } => assert_eq!((start, stop, step), (Some(-1.0), Some(-0.5), Some(-1e-3))),
            _ => unreachable!(),
        }
        match parse(&with(&["--min-step", "-2"])).unwrap() {
            Cmd::Simulate { min_step, .. } => assert_eq!(min_step, Some(-2.0)),
            _ => unreachable!(),
        }
        match parse(&[
            "ssp-pack", "-o", "s.ssp", "--fmu", "a=A.fmu", "--stop", "-3",
        ])
        .unwrap()
        {
            Cmd::SspPack { stop, .. } => assert_eq!(stop, Some(-3.0)),
            _ => unreachable!(),
        }
        let learn = ["learn", "--gamma", "-0.1", "--tau", "-5", "--bsn-m", "-2"];
        let weights = ["--weights", "-1,1,1,1,1,1,1,1"];
        match parse(&[&learn[..], &weights].concat()).unwrap() {
            Cmd::Learn {
                gamma,
                tau,
                bsn_m,
                fmus,
                ..
            } => {
                assert_eq!((gamma, tau, bsn_m), (Some(-0.1), Some(-5.0), Some(-2)));
                assert_eq!(fmus.weights.as_deref(), Some("-1,1,1,1,1,1,1,1"));
            }
            _ => unreachable!(),
        }
        match parse(&["robust", "--levels", "-0.5,1.2"]).unwrap() {
            Cmd::Robust { levels, .. } => assert_eq!(levels, [-0.5, 1.2]),
            _ => unreachable!(),
        }
        match parse(&["robust", "--levels", "-0.5"]).unwrap() {
            Cmd::Robust { levels, .. } => assert_eq!(levels, [-0.5]),
            _ => unreachable!(),
        }
        match parse(&["soak", "--length", "-5", "--max-rss-growth-mb", "-1"]).unwrap() {
            Cmd::Soak {
                length,
                max_rss_growth_mb,
                ..
            } => assert_eq!((length, max_rss_growth_mb), (Some(-5.0), -1.0)),
            _ => unreachable!(),
        }
        match parse(&["score", "run.csv", "--ts", "-1"]).unwrap() {
            Cmd::Score { ts, .. } => assert_eq!(ts, -1.0),
            _ => unreachable!(),
        }
        // out of range or unsigned: the value's parser refuses the value, no unknown flag
        for args in [
            &["learn", "--base", "-1"][..],
            &["learn", "-n", "-1"],
            &["learn", "--lffc", "-2"],
            &["score", "r.csv", "--reference", "-1"],
            &["tune", "--max-iters", "-1"],
            &["soak", "--trials", "-1"],
            &["soak", "--lffc", "-1"],
            &["bench", "--repeat", "-1"],
            &["robust", "-n", "-1"],
        ] {
            let e = parse(args)
                .err()
                .unwrap_or_else(|| panic!("{args:?} parsed"));
            assert_eq!(
                e.kind(),
                clap::error::ErrorKind::ValueValidation,
                "{args:?}: {e}"
            );
            assert!(
                e.to_string().contains("'-1'") || e.to_string().contains("'-2'"),
                "{e}"
            );
        }
        // a flag where the number belongs is refused, never read as one: as the option's value,
        // or its own value left over
        let e = parse(&with(&["--stop", "--no-rollback"])).err().unwrap();
        assert_eq!(e.kind(), clap::error::ErrorKind::ValueValidation, "{e}");
        assert!(e.to_string().contains("'--no-rollback' for '--stop"), "{e}");
        let e = parse(&with(&["--stop", "--step", "1"])).err().unwrap();
        assert_eq!(e.kind(), clap::error::ErrorKind::UnknownArgument, "{e}");
    }

    /// Every numeric option takes a value with a leading hyphen (an option added later too).
    #[test]
    fn every_numeric_option_takes_a_negative_value() {
        use clap::CommandFactory;
        use std::any::TypeId;
        let numeric = [
            TypeId::of::<f64>(),
            TypeId::of::<i32>(),
            TypeId::of::<i64>(),
            TypeId::of::<u64>(),
            TypeId::of::<usize>(),
        ];
        let mut missing = Vec::new();
        let mut seen = 0;
        for sub in super::Cli::command().get_subcommands() {
            for a in sub.get_arguments() {
                let id = a.get_value_parser().type_id();
                if numeric.iter().any(|t| id == *t) {
                    seen += 1;
                    if !a.is_allow_hyphen_values_set() {
                        missing.push(format!("{} --{}", sub.get_name(), a.get_id()));
                    }
                }
            }
        }
        assert!(seen > 20, "{seen}");
        assert!(missing.is_empty(), "{}", missing.join("\n"));
    }

    /// Every option says what it is, and, when it may be left out, what it is then.
    #[test]
    fn every_option_has_a_description_and_a_default() {
        use clap::CommandFactory;
        let mut missing = Vec::new();
        for sub in super::Cli::command().get_subcommands() {
            for a in sub.get_arguments() {
                let id = a.get_id().as_str();
                if id == "help" || id == "version" {
                    continue;
                }
                let help = a.get_help().map(|h| h.to_string()).unwrap_or_default();
                let takes_value = a.get_action().takes_values();
                let optional = !a.is_required_set() && a.get_default_values().is_empty();
                if help.is_empty() {
                    missing.push(format!("{} {id}: no description", sub.get_name()));
                } else if takes_value
                    && optional
                    && !help.contains("default")
                    && !help.contains("repeatable")
                {
                    missing.push(format!("{} {id}: no default in `{help}`", sub.get_name()));
                }
            }
        }
        assert!(missing.is_empty(), "{}", missing.join("\n"));
    }
}
