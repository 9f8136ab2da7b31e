//! The PID2018 refrigeration benchmark on the [`crate::cosim`] master.
//!
//! This module holds the closed loop: the component and scenario names, the wiring, the SSP
//! system description (`harness ssp-pack --pid2018`) and [`Loop`], which the rest builds on:
//!
//! - [`indices`]: the performance indices and J; [`score`]: the indices of a recorded run.
//! - [`learning`]: trials and arms (N iterations of one controller and LFFC setting).
//! - [`tune`]: PI*'s gains by Nelder-Mead; [`sweep`]: grids of learning settings; [`shard`]:
//!   a sweep split into shards and merged again.
//! - [`campaign`]: C1..C6 and `summary.json`; [`report`]: its files and figures (and those of
//!   `harness learn --out`); [`bench`]: timings; [`soak`]: many trials in one process, watching
//!   memory and file descriptors.
//! - [`commands`]: the work of each benchmark subcommand of the `harness` binary.
//!
//! Dependencies run one way, down this list (`tests/module_graph.rs` checks there is no circle):
//! `commands` uses everything, `report` the campaign, the campaign `tune` and `learning`.

pub mod bench;
pub mod campaign;
pub mod commands;
pub mod indices;
pub mod learning;
pub mod report;
pub mod robust;
pub mod score;
pub mod shard;
pub mod soak;
pub mod sweep;
pub mod tune;

use std::path::{Path, PathBuf};

use fmi2::model_description::ModelDescription;

use crate::cosim::describe;
use crate::cosim::master::{InputRoute, Link, Master, MasterError};
use crate::cosim::scenario::Scenario;
use crate::cosim::ssp::{Endpoint, Parameter, System, Value};
use crate::cosim::system;

pub const PLANT: &str = "plant";
pub const CONTROLLER: &str = "controller";

/// Feedback wiring: measurements to the controller, commands to the plant.
pub const LINKS: [(&str, &str); 4] = [
    ("plant.Tsec_evap_out", "controller.Tsec_evap_out"),
    ("plant.TSH", "controller.TSH"),
    ("controller.Av", "plant.Av"),
    ("controller.N", "plant.N"),
];

/// The plant's command inputs and the controller parameters that hold their nominal values
/// (the steady state the scenario starts from).
pub const NOMINAL_INPUTS: [(&str, &str); 2] = [("Av", "Av_nominal"), ("N", "N_nominal")];

/// System inputs (scenario columns) and where they go.
pub const SYSTEM_INPUTS: [(&str, &str); 4] = [
    ("Tsec_evap_out_ref", "controller.Tsec_evap_out_ref"),
    ("TSH_ref", "controller.TSH_ref"),
    ("Tc_sec_in", "plant.Tc_sec_in"),
    ("Te_sec_in", "plant.Te_sec_in"),
];

/// System outputs and where they come from.
pub const SYSTEM_OUTPUTS: [(&str, &str); 4] = [
    ("plant.Tsec_evap_out", "Tsec_evap_out"),
    ("plant.TSH", "TSH"),
    ("controller.Av", "Av"),
    ("controller.N", "N"),
];

/// Reference columns of the standard scenario, given as offsets from the steady outputs.
pub const REFERENCE_OFFSETS: [(&str, &str); 2] = [
    ("Tsec_evap_out_ref", "plant.Tsec_evap_out"),
    ("TSH_ref", "plant.TSH"),
];

/// The benchmark's input limits, (low, high) for Av (%) and N (Hz) (benchmark.md §1): the
/// controller saturates its commands to them (a test checks these against the controller's
/// own constants).
pub const INPUT_LIMITS: [(f64, f64); 2] = [(10.0, 100.0), (30.0, 50.0)];

pub const TS: f64 = 1.0;
pub const DURATION: f64 = 1200.0;

/// The default parameter values the SSP carries: C1, no learning, Ts = 1 s. `learn` keeps the
/// controller's default (true), so that a user who turns on an LFFC and gives a memory_file
/// learns, as the FMU's documentation says.
pub fn default_parameters() -> Vec<Parameter> {
    let p = |n: &str, v: Value| Parameter {
        target: Endpoint::parse(n),
        value: v,
        unit: None,
    };
    vec![
        p("controller.controller", Value::Integer(1)),
        p("controller.lffc", Value::Integer(0)),
        p("controller.Ts", Value::Real(TS)),
        p("controller.trial_length", Value::Real(DURATION)),
    ]
}

/// The PID2018 system description for the given plant and controller FMUs.
pub fn system_description(
    plant: &ModelDescription,
    controller: &ModelDescription,
    parameters: Vec<Parameter>,
) -> Result<System, String> {
    let own = |v: &[(&str, &str)]| -> Vec<(String, String)> {
        v.iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect()
    };
    describe::describe(
        "PID2018",
        &[
            (
                PLANT.to_string(),
                plant,
                "resources/RefrigerationPlant.fmu".to_string(),
            ),
            (
                CONTROLLER.to_string(),
                controller,
                "resources/PidLffcController.fmu".to_string(),
            ),
        ],
        &own(&LINKS),
        &own(&SYSTEM_INPUTS),
        &own(&SYSTEM_OUTPUTS),
        parameters,
        Some(DURATION),
    )
}

/// The master's name of a `--set NAME`: `plant.X` (or another `unit.X`) as given, a bare name
/// the controller's.
pub fn setting_name(n: &str) -> String {
    if n.contains('.') {
        n.to_string()
    } else {
        format!("{CONTROLLER}.{n}")
    }
}

/// The controller's parameter a `--set NAME` reaches: `controller.X` and `X` are the same; other
/// names (`plant.X`) are returned as given.
pub fn bare_name(n: &str) -> &str {
    n.strip_prefix(CONTROLLER)
        .and_then(|r| r.strip_prefix('.'))
        .unwrap_or(n)
}

/// Paths of the two FMUs.
#[derive(Debug, Clone)]
pub struct Fmus {
    pub plant: PathBuf,
    pub controller: PathBuf,
}

impl Default for Fmus {
    fn default() -> Self {
        Fmus {
            plant: PathBuf::from("target/fmu/RefrigerationPlant.fmu"),
            controller: PathBuf::from("target/fmu/PidLffcController.fmu"),
        }
    }
}

/// The opened FMUs of the loop; instantiate as many closed loops from them as needed.
pub struct Loop {
    pub plant: fmi2::import::Fmu,
    pub controller: fmi2::import::Fmu,
}

impl Loop {
    pub fn open(f: &Fmus) -> Result<Loop, MasterError> {
        Ok(Loop {
            plant: system::open_fmu(&f.plant)?,
            controller: system::open_fmu(&f.controller)?,
        })
    }

    /// A wired master over fresh instances; `scenario` columns are [`SYSTEM_INPUTS`].
    pub fn master(&self, tag: &str, scenario: Option<Scenario>) -> Result<Master, MasterError> {
        let units = vec![
            system::unit(&self.plant, &format!("{PLANT}{tag}"))?,
            system::unit(&self.controller, &format!("{CONTROLLER}{tag}"))?,
        ];
        // unit names carry the tag for the FMUs' logs; the wiring uses the plain names
        let mut units = units;
        units[0].name = PLANT.into();
        units[1].name = CONTROLLER.into();
        let links: Vec<Link> = LINKS.iter().map(|(a, b)| Link::new(a, b)).collect();
        let routes: Vec<InputRoute> = SYSTEM_INPUTS
            .iter()
            .map(|(c, to)| InputRoute {
                column: c.to_string(),
                to: Endpoint::parse(to),
                factor: 1.0,
                offset: 0.0,
            })
            .collect();
        Master::new(units, &links, &routes, scenario)
    }

    /// A loop master (as [`Loop::master`]) whose plant initializes at the nominal inputs of the
    /// settings `extra` ([`Loop::nominal_inputs`]): a trial's, starting on its references.
    /// Its controller's `trial_length` is the scenario's end.
    pub fn trial_master(
        &self,
        tag: &str,
        scenario: Scenario,
        extra: &[(String, String)],
    ) -> Result<Master, MasterError> {
        let end = *scenario.time.last().expect("a scenario has rows");
        let mut m = self.master(tag, Some(scenario))?;
        for (name, value) in self.nominal_inputs(extra)? {
            m.set_text(&name, &value)?;
        }
        // a trial runs to the scenario's end (1200 s for the standard one)
        m.set_text(&format!("{CONTROLLER}.trial_length"), &format!("{end:?}"))?;
        Ok(m)
    }

    /// The controller FMU's start value of its Real parameter `name`.
    pub fn controller_start(&self, name: &str) -> Result<f64, MasterError> {
        let md = self.controller.model_description();
        md.variable(name)
            .and_then(|v| match &v.kind {
                fmi2::model_description::VariableType::Real(a) => a.start,
                _ => None,
            })
            .ok_or_else(|| {
                MasterError::Config(format!(
                    "the controller FMU has no Real parameter `{name}` with a start value"
                ))
            })
    }

    /// `plant.Av` and `plant.N` at the controller's nominal inputs (`Av_nominal`, `N_nominal`,
    /// from `extra` when it sets them, else the controller's start values): the inputs a trial
    /// starts from. Set on a closed loop they seed its initialization, which then starts from
    /// the steady state at them, as the references do.
    pub fn nominal_inputs(
        &self,
        extra: &[(String, String)],
    ) -> Result<Vec<(String, String)>, MasterError> {
        let mut set = Vec::new();
        for (input, nominal) in NOMINAL_INPUTS {
            let own = format!("{CONTROLLER}.{nominal}");
            let given = extra
                .iter()
                .rev()
                .find(|(n, _)| *n == own || n == nominal)
                .map(|(_, v)| v.clone());
            let text = match given {
                Some(v) => v,
                None => format!("{:?}", self.controller_start(nominal)?),
            };
            set.push((format!("{PLANT}.{input}"), text));
        }
        Ok(set)
    }

    /// The steady outputs of the plant an arm with settings `extra` runs on: the plant's
    /// outputs after initialization at the controller's nominal inputs (`Av_nominal`,
    /// `N_nominal`, from `extra` when it sets them), with its `plant.X` settings (a perturbed
    /// plant's factors, say). A scenario's references are offsets from these, so a changed
    /// plant starts on its own reference.
    pub fn steady_outputs_for(
        &self,
        extra: &[(String, String)],
    ) -> Result<(f64, f64), MasterError> {
        self.steady_outputs_in(extra, None)
    }

    /// The scenario `offsets` made absolute for the plant an arm with settings `extra` runs on,
    /// and that plant's steady outputs: at the nominal inputs and the disturbances of the
    /// scenario's first row, the trial's start.
    pub fn scenario_for(
        &self,
        offsets: &Scenario,
        extra: &[(String, String)],
    ) -> Result<(Scenario, (f64, f64)), MasterError> {
        let y0 = self.steady_outputs_in(extra, Some(offsets))?;
        Ok((absolute_scenario(offsets, y0)?, y0))
    }

    /// [`Loop::steady_outputs_for`], the plant's scenario-driven inputs at `scenario`'s first
    /// row when given (the plant's start values otherwise).
    fn steady_outputs_in(
        &self,
        extra: &[(String, String)],
        scenario: Option<&Scenario>,
    ) -> Result<(f64, f64), MasterError> {
        refuse_driven_inputs(extra).map_err(MasterError::Config)?;
        let prefix = format!("{PLANT}.");
        let mut set = self.nominal_inputs(extra)?;
        if let Some(sc) = scenario {
            for (column, to) in SYSTEM_INPUTS {
                if let (true, Some(j)) = (to.starts_with(&prefix), sc.column(column)) {
                    // the value before any event at t0, as the master sets it
                    let v = sc.value(j, sc.time[0], false, false);
                    set.push((to.to_string(), format!("{v:?}")));
                }
            }
        }
        set.extend(
            extra
                .iter()
                .filter(|(n, _)| n.starts_with(&prefix))
                .cloned(),
        );
        self.steady_outputs_with(&set)
    }

    /// Steady outputs at the nominal point: the plant's outputs after initialization.
    pub fn steady_outputs(&self) -> Result<(f64, f64), MasterError> {
        self.steady_outputs_for(&[])
    }

    /// The plant alone, initialized with parameters and inputs `plant.NAME = VALUE` (the
    /// others at their start values): its outputs at t0.
    fn steady_outputs_with(&self, set: &[(String, String)]) -> Result<(f64, f64), MasterError> {
        let mut plant = system::unit(&self.plant, &format!("{PLANT}-steady"))?;
        plant.name = PLANT.into();
        let mut m = Master::new(vec![plant], &[], &[], None)?;
        for (name, value) in set {
            m.set_text(name, value)?;
        }
        let r = m.run(&crate::cosim::master::Options {
            start: 0.0,
            stop: 0.0,
            step: TS,
            ..Default::default()
        })?;
        // one unit: its columns are named without the unit
        let y1 = r.table.column("Tsec_evap_out").expect("an output")[0];
        let y2 = r.table.column("TSH").expect("an output")[0];
        Ok((y1, y2))
    }
}

/// Refuses a setting of a plant input that the loop drives (the controller's commands, the
/// scenario's disturbances): the trial would overwrite it, its steady state would not be the
/// trial's start.
pub fn refuse_driven_inputs(extra: &[(String, String)]) -> Result<(), String> {
    for (name, _) in extra {
        if let Some((from, _)) = LINKS.iter().find(|(_, to)| to == name) {
            let hint = NOMINAL_INPUTS
                .iter()
                .find(|(input, _)| format!("{PLANT}.{input}") == *name)
                .map_or(String::new(), |(_, nominal)| {
                    format!("; set `{nominal}` for another nominal input")
                });
            return Err(format!(
                "--set {name}: `{name}` is driven by `{from}` in the loop{hint}"
            ));
        }
        if let Some((column, _)) = SYSTEM_INPUTS.iter().find(|(_, to)| to == name) {
            return Err(format!(
                "--set {name}: `{name}` is driven by the scenario's `{column}` column; change \
                 it in the scenario file"
            ));
        }
    }
    Ok(())
}

/// The standard scenario with absolute references: offsets plus the steady outputs.
///
/// The standard scenario (`scenarios/standard.csv`) holds the disturbances in absolute values
/// and the references as OFFSETS from the steady outputs (`Tsec_evap_out_ref`, `TSH_ref`, zero
/// at t = 0): the steady outputs depend on the plant, so they are added here at run time;
/// `harness absolute-scenario` writes the absolute file for fmpy.
pub fn absolute_scenario(offsets: &Scenario, y0: (f64, f64)) -> Result<Scenario, MasterError> {
    // a start nearer the steady output than 0 is an absolute reference, which added to the
    // steady output would ask for twice the temperature
    for ((name, _), y) in REFERENCE_OFFSETS.iter().zip([y0.0, y0.1]) {
        if let Some(j) = offsets.column(name) {
            let r0 = offsets.value(j, offsets.time[0], false, false);
            if r0 != 0.0 && (r0 - y).abs() < r0.abs() {
                return Err(MasterError::Config(format!(
                    "scenario: `{name}` starts at {r0}, near the steady output {y:.3}: it looks \
                     like an absolute reference, and this command wants offsets from the steady \
                     outputs (0 at t = 0, as in scenarios/standard.csv)"
                )));
            }
        }
    }
    let abs = offsets
        .with_offsets(&[
            (REFERENCE_OFFSETS[0].0, y0.0),
            (REFERENCE_OFFSETS[1].0, y0.1),
        ])
        .map_err(|e| MasterError::Config(e.to_string()))?;
    // a column the loop does not take (a disturbance such as `mc_sec`) would be ignored by the
    // steady state above: refused here, for every command alike
    abs.check_columns(&SYSTEM_INPUTS.map(|(c, _)| c))
        .map_err(|e| MasterError::Config(e.to_string()))?;
    Ok(abs)
}

/// The standard scenario shipped with the repository.
pub fn standard_scenario_path() -> PathBuf {
    let local = Path::new("scenarios/standard.csv");
    if local.exists() {
        local.to_path_buf()
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/standard.csv")
    }
}
