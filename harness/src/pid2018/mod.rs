//! The PID2018 closed loop: names, wiring and the system description, in one place that the
//! campaign and `harness ssp-pack --pid2018` both use.

pub mod campaign;
pub mod indices;
pub mod learning;
pub mod report;
pub mod score;
pub mod sweep;
pub mod tune;

use std::path::{Path, PathBuf};

use fmi2::model_description::{BaseType, Causality, ModelDescription};

use crate::cosim::master::{InputRoute, Link, Master, MasterError};
use crate::cosim::scenario::Scenario;
use crate::cosim::ssp::{
    self, Component, Connection, Connector, Endpoint, Kind, Parameter, System, Value,
};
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

pub const TS: f64 = 1.0;
pub const DURATION: f64 = 1200.0;

/// The default parameter values the SSP carries: C1, no learning, Ts = 1 s.
pub fn default_parameters() -> Vec<Parameter> {
    let p = |n: &str, v: Value| Parameter {
        target: Endpoint::parse(n),
        value: v,
    };
    vec![
        p("controller.controller", Value::Integer(1)),
        p("controller.lffc", Value::Integer(0)),
        p("controller.Ts", Value::Real(TS)),
        p("controller.trial_length", Value::Real(DURATION)),
        p("controller.learn", Value::Boolean(false)),
    ]
}

fn ssp_type(t: BaseType) -> ssp::Type {
    match t {
        BaseType::Real => ssp::Type::Real,
        BaseType::Integer => ssp::Type::Integer,
        BaseType::Boolean => ssp::Type::Boolean,
        BaseType::String => ssp::Type::String,
    }
}

fn connector_for(md: &ModelDescription, comp: &str, name: &str) -> Result<Connector, String> {
    let v = md
        .variable(name)
        .ok_or_else(|| format!("component `{comp}` has no variable `{name}`"))?;
    let kind = match v.causality() {
        Causality::Input => Kind::Input,
        Causality::Output => Kind::Output,
        Causality::Parameter => Kind::Parameter,
        Causality::CalculatedParameter => Kind::CalculatedParameter,
        c => {
            return Err(format!(
                "`{comp}.{name}` has causality {c:?}; it cannot be a connector"
            ));
        }
    };
    Ok(Connector {
        name: name.to_string(),
        kind,
        ty: Some(ssp_type(v.base_type())),
    })
}

/// Build a system description from components (name, modelDescription), component-to-component
/// links, system inputs and outputs, and parameters; every named variable is checked against
/// its FMU and becomes a typed connector.
pub fn describe(
    name: &str,
    comps: &[(String, &ModelDescription, String)],
    links: &[(String, String)],
    inputs: &[(String, String)],
    outputs: &[(String, String)],
    parameters: Vec<Parameter>,
    stop: Option<f64>,
) -> Result<System, String> {
    let mut components: Vec<Component> = comps
        .iter()
        .map(|(n, _, src)| Component {
            name: n.clone(),
            source: src.clone(),
            connectors: Vec::new(),
        })
        .collect();
    let add = |components: &mut Vec<Component>, ep: &Endpoint| -> Result<(), String> {
        let comp = ep
            .element
            .as_deref()
            .ok_or_else(|| format!("`{ep}` must be `component.variable`"))?;
        let i = comps
            .iter()
            .position(|(n, _, _)| n == comp)
            .ok_or_else(|| format!("`{ep}`: no component `{comp}`"))?;
        if components[i]
            .connectors
            .iter()
            .any(|c| c.name == ep.connector)
        {
            return Ok(());
        }
        let c = connector_for(comps[i].1, comp, &ep.connector)?;
        components[i].connectors.push(c);
        Ok(())
    };
    let mut connections = Vec::new();
    let mut sys_connectors = Vec::new();
    for (a, b) in links {
        let (s, e) = (Endpoint::parse(a), Endpoint::parse(b));
        add(&mut components, &s)?;
        add(&mut components, &e)?;
        connections.push(Connection {
            start: s,
            end: e,
            factor: 1.0,
            offset: 0.0,
        });
    }
    for (sys_in, b) in inputs {
        let e = Endpoint::parse(b);
        add(&mut components, &e)?;
        let ty = components
            .iter()
            .flat_map(|c| c.connectors.iter().map(move |k| (c, k)))
            .find(|(c, k)| Some(&c.name) == e.element.as_ref() && k.name == e.connector)
            .and_then(|(_, k)| k.ty);
        if !sys_connectors.iter().any(|c: &Connector| &c.name == sys_in) {
            sys_connectors.push(Connector {
                name: sys_in.clone(),
                kind: Kind::Input,
                ty,
            });
        }
        connections.push(Connection {
            start: Endpoint {
                element: None,
                connector: sys_in.clone(),
            },
            end: e,
            factor: 1.0,
            offset: 0.0,
        });
    }
    for (a, sys_out) in outputs {
        let s = Endpoint::parse(a);
        add(&mut components, &s)?;
        sys_connectors.push(Connector {
            name: sys_out.clone(),
            kind: Kind::Output,
            ty: Some(ssp::Type::Real),
        });
        connections.push(Connection {
            start: s,
            end: Endpoint {
                element: None,
                connector: sys_out.clone(),
            },
            factor: 1.0,
            offset: 0.0,
        });
    }
    for p in &parameters {
        add(&mut components, &p.target)?;
        let i = comps
            .iter()
            .position(|(n, _, _)| Some(n) == p.target.element.as_ref())
            .expect("added above");
        let k = components[i]
            .connectors
            .iter()
            .find(|c| c.name == p.target.connector)
            .expect("added above");
        if k.ty != Some(p.value.ty()) {
            return Err(format!(
                "parameter `{}`: the FMU variable is {:?}, the value is {:?}",
                p.target,
                k.ty,
                p.value.ty()
            ));
        }
    }
    let sys = System {
        name: name.to_string(),
        connectors: sys_connectors,
        components,
        connections,
        parameters,
        start_time: Some(0.0),
        stop_time: stop,
    };
    sys.check()?;
    Ok(sys)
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
    describe(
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

    /// Steady outputs at the nominal point: the plant's outputs after initialization.
    pub fn steady_outputs(&self) -> Result<(f64, f64), MasterError> {
        let mut m = self.master("-steady", None)?;
        let r = m.run(&crate::cosim::master::Options {
            start: 0.0,
            stop: 0.0,
            step: TS,
            ..Default::default()
        })?;
        let y1 = r.table.column("plant.Tsec_evap_out").expect("wired")[0];
        let y2 = r.table.column("plant.TSH").expect("wired")[0];
        Ok((y1, y2))
    }
}

/// The standard scenario with absolute references: offsets plus the steady outputs.
pub fn absolute_scenario(offsets: &Scenario, y0: (f64, f64)) -> Result<Scenario, MasterError> {
    offsets
        .with_offsets(&[
            (REFERENCE_OFFSETS[0].0, y0.0),
            (REFERENCE_OFFSETS[1].0, y0.1),
        ])
        .map_err(|e| MasterError::Config(e.to_string()))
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
