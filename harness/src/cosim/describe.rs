//! A system description (SSP) from FMUs and named connections, every name checked against its
//! FMU's modelDescription.

use fmi2::model_description::{BaseType, Causality, ModelDescription};

use crate::cosim::master;
use crate::cosim::ssp::{
    self, Component, Connection, Connector, Endpoint, Kind, Parameter, System,
};

/// The SSP type of a variable of this base type.
pub fn ssp_type(t: BaseType) -> ssp::Type {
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
        // in the variable's unit
        unit: None,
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
    // each end as `add` found it
    let variable = |ep: &Endpoint| {
        comps
            .iter()
            .find(|(n, _, _)| Some(n) == ep.element.as_ref())
            .and_then(|(_, md, _)| md.variable(&ep.connector))
            .expect("added")
    };
    let mut connections = Vec::new();
    let mut sys_connectors = Vec::new();
    for (a, b) in links {
        let (s, e) = (Endpoint::parse(a), Endpoint::parse(b));
        add(&mut components, &s)?;
        add(&mut components, &e)?;
        // the master's rule: what it would refuse to run is not written
        if let Some(why) = master::link_refusal(&s, variable(&s), &e, variable(&e)) {
            return Err(why);
        }
        connections.push(Connection {
            start: s,
            end: e,
            factor: 1.0,
            offset: 0.0,
            suppress_unit_conversion: false,
        });
    }
    for (sys_in, b) in inputs {
        let e = Endpoint::parse(b);
        add(&mut components, &e)?;
        // an input file's column drives it, as the master allows
        if let Some(why) = master::drive_refusal(&e, variable(&e)) {
            return Err(format!("connection {sys_in} -> {e}: {why}"));
        }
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
                unit: None,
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
            suppress_unit_conversion: false,
        });
    }
    for (a, sys_out) in outputs {
        let s = Endpoint::parse(a);
        add(&mut components, &s)?;
        sys_connectors.push(Connector {
            name: sys_out.clone(),
            kind: Kind::Output,
            ty: Some(ssp::Type::Real),
            unit: None,
        });
        connections.push(Connection {
            start: s,
            end: Endpoint {
                element: None,
                connector: sys_out.clone(),
            },
            factor: 1.0,
            offset: 0.0,
            suppress_unit_conversion: false,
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
    // the units `simulate` would refuse to convert between are refused here
    sys.connections_in_variable_units(|n| {
        comps.iter().find(|(c, _, _)| c == n).map(|(_, md, _)| *md)
    })?;
    Ok(sys)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An FMU with an output `t` in K and inputs `c` in degC and `p` in Pa.
    fn md() -> ModelDescription {
        ModelDescription::parse(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{1}">
  <CoSimulation modelIdentifier="M"/>
  <UnitDefinitions>
    <Unit name="K"><BaseUnit K="1"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
    <Unit name="Pa"><BaseUnit kg="1" m="-1" s="-2"/></Unit>
  </UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="t" valueReference="0" causality="output"><Real unit="K"/></ScalarVariable>
    <ScalarVariable name="c" valueReference="1" causality="input"><Real unit="degC" start="0"/></ScalarVariable>
    <ScalarVariable name="p" valueReference="2" causality="input"><Real unit="Pa" start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/></Outputs></ModelStructure>
</fmiModelDescription>"#,
        )
        .unwrap()
    }

    /// `ssp-pack` writes no system that `simulate` would refuse: FMU variables of units of
    /// different dimensions are not connected; units of one dimension are (simulate converts).
    #[test]
    fn a_link_between_units_of_different_dimensions_is_refused() {
        let m = md();
        let comps = [
            ("a".to_string(), &m, "resources/m.fmu".to_string()),
            ("b".to_string(), &m, "resources/m.fmu".to_string()),
        ];
        let link = |to: &str| {
            describe(
                "S",
                &comps,
                &[("a.t".into(), to.into())],
                &[],
                &[],
                vec![],
                None,
            )
        };
        let e = link("b.p").unwrap_err();
        assert!(
            e.contains("connection a.t -> b.p: `a.t` is in `K` and `b.p` in `Pa`"),
            "{e}"
        );
        let sys = link("b.c").unwrap();
        assert_eq!(sys.connections.len(), 1);
    }
}
