//! `documentation/index.html` of an FMU, generated from its modelDescription.
//!
//! FMI 2.0 §2.3 names `documentation/index.html` as the entry point that tools show (Dymola,
//! OMEdit and fmpy's GUI link to it). Generating it from the modelDescription keeps the page and
//! the contract from drifting apart: identity, capabilities and every variable with its
//! causality, type, unit, start, range and description. A hand-written page shipped beside it
//! is linked from the top. Escaping is the five HTML special characters, written here rather
//! than taken from a crate for one function.

use crate::model_description::{
    Causality, ModelDescription, ScalarVariable, Variability, VariableType,
};

/// `&`, `<`, `>`, `"`, `'` as entities.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

fn variability_name(v: Variability) -> &'static str {
    match v {
        Variability::Constant => "constant",
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

/// (type, unit, start, range) as text.
fn attributes(v: &ScalarVariable) -> [String; 4] {
    let opt = |x: Option<String>| x.unwrap_or_default();
    let range = |lo: Option<String>, hi: Option<String>| match (lo, hi) {
        (None, None) => String::new(),
        (lo, hi) => format!("[{}, {}]", opt(lo), opt(hi)),
    };
    match &v.kind {
        VariableType::Real(a) => [
            "Real".into(),
            opt(a.unit.clone()),
            opt(a.start.map(|x| x.to_string())),
            range(a.min.map(|x| x.to_string()), a.max.map(|x| x.to_string())),
        ],
        VariableType::Integer(a) => [
            "Integer".into(),
            String::new(),
            opt(a.start.map(|x| x.to_string())),
            range(a.min.map(|x| x.to_string()), a.max.map(|x| x.to_string())),
        ],
        VariableType::Enumeration(a) => [
            format!("Enumeration {}", opt(a.declared_type.clone())),
            String::new(),
            opt(a.start.map(|x| x.to_string())),
            range(a.min.map(|x| x.to_string()), a.max.map(|x| x.to_string())),
        ],
        VariableType::Boolean(a) => [
            "Boolean".into(),
            String::new(),
            opt(a.start.map(|x| x.to_string())),
            String::new(),
        ],
        VariableType::String(a) => [
            "String".into(),
            String::new(),
            opt(a.start.as_ref().map(|x| format!("\"{x}\""))),
            String::new(),
        ],
    }
}

/// The page; `pages` are hand-written pages in `documentation/` to link from the top.
pub fn index_html(md: &ModelDescription, pages: &[String]) -> String {
    let mut h = String::new();
    let name = escape(&md.model_name);
    h.push_str(&format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{name}</title>\n<style>\n\
         body {{ font-family: sans-serif; margin: 2em; max-width: 70em; }}\n\
         table {{ border-collapse: collapse; }}\n\
         th, td {{ border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: left; vertical-align: top; }}\n\
         th {{ background: #eee; }}\n</style>\n</head>\n<body>\n<h1>{name}</h1>\n"
    ));
    if let Some(d) = &md.description {
        h.push_str(&format!("<p>{}</p>\n", escape(d)));
    }
    if !pages.is_empty() {
        let links: Vec<String> = pages
            .iter()
            .map(|p| format!("<a href=\"{0}\">{0}</a>", escape(p)))
            .collect();
        h.push_str(&format!(
            "<p>How the model works and how to use it: {}.</p>\n",
            links.join(", ")
        ));
    }
    let mut facts: Vec<(&str, String)> = vec![
        ("FMI version", md.fmi_version.clone()),
        ("GUID", md.guid.clone()),
    ];
    for (k, v) in [
        ("version", &md.version),
        ("author", &md.author),
        ("copyright", &md.copyright),
        ("license", &md.license),
        ("generation tool", &md.generation_tool),
    ] {
        if let Some(v) = v {
            facts.push((k, v.clone()));
        }
    }
    if let Some(cs) = &md.co_simulation {
        facts.push((
            "Co-Simulation",
            format!("modelIdentifier {}", cs.model_identifier),
        ));
        let flag = |b: Option<bool>| if b == Some(true) { "yes" } else { "no" };
        facts.push((
            "variable communication step size",
            flag(cs.can_handle_variable_communication_step_size).into(),
        ));
        facts.push((
            "get and set FMU state",
            flag(cs.can_get_and_set_fmu_state).into(),
        ));
        facts.push((
            "serialize FMU state",
            flag(cs.can_serialize_fmu_state).into(),
        ));
    }
    h.push_str("<table>\n");
    for (k, v) in facts {
        h.push_str(&format!("<tr><th>{k}</th><td>{}</td></tr>\n", escape(&v)));
    }
    h.push_str("</table>\n");

    let vars = &md.model_variables.variables;
    let groups = [
        ("Inputs", Causality::Input),
        ("Outputs", Causality::Output),
        ("Parameters", Causality::Parameter),
        ("Calculated parameters", Causality::CalculatedParameter),
        ("Independent variable", Causality::Independent),
        ("Local variables", Causality::Local),
    ];
    for (title, c) in groups {
        // FMI's default causality is local
        let members: Vec<&ScalarVariable> = vars
            .iter()
            .filter(|v| v.causality.unwrap_or(Causality::Local) == c)
            .collect();
        if members.is_empty() {
            continue;
        }
        h.push_str(&format!(
            "<h2>{title} ({})</h2>\n<table>\n<tr><th>name</th><th>type</th><th>unit</th>\
             <th>start</th><th>range</th><th>variability</th><th>description</th></tr>\n",
            members.len()
        ));
        for v in members {
            let [ty, unit, start, range] = attributes(v);
            let var = v.variability.map(variability_name).unwrap_or("continuous");
            h.push_str(&format!(
                "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
                 <td>{var}</td><td>{}</td></tr>\n",
                escape(&v.name),
                escape(&ty),
                escape(&unit),
                escape(&start),
                escape(&range),
                escape(v.description.as_deref().unwrap_or(""))
            ));
        }
        h.push_str("</table>\n");
    }
    h.push_str(&format!(
        "<p>Generated from modelDescription.xml ({} variables) when the FMU was packaged.</p>\n\
         </body>\n</html>\n",
        vars.len()
    ));
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_the_five_special_characters() {
        assert_eq!(
            escape(r#"a<b & "c" > 'd'"#),
            "a&lt;b &amp; &quot;c&quot; &gt; &#39;d&#39;"
        );
    }

    #[test]
    fn lists_variables_by_causality_with_units_and_escaped_descriptions() {
        let xml = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{1}" description="T &lt; 5">
  <CoSimulation modelIdentifier="M" canGetAndSetFMUstate="true"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous">
      <Real start="1.5" unit="degC" min="-10" max="40"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" description="a &amp; b">
      <Real unit="K"/></ScalarVariable>
    <ScalarVariable name="on" valueReference="2" causality="parameter" variability="fixed">
      <Boolean start="true"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="2"/></Outputs></ModelStructure>
</fmiModelDescription>"#;
        let md = ModelDescription::parse(xml).unwrap();
        let h = index_html(&md, &[]);
        assert!(h.contains("<p>T &lt; 5</p>"), "{h}");
        assert!(h.contains("<h2>Inputs (1)</h2>") && h.contains("<h2>Outputs (1)</h2>"));
        assert!(h.contains(
            "<td><code>u</code></td><td>Real</td><td>degC</td><td>1.5</td><td>[-10, 40]</td><td>continuous</td>"
        ), "{h}");
        assert!(h.contains("<td>a &amp; b</td>"), "{h}");
        assert!(h.contains("<td><code>on</code></td><td>Boolean</td><td></td><td>true</td>"));
        assert!(h.contains("<tr><th>get and set FMU state</th><td>yes</td></tr>"));
        assert!(!h.contains("How the model works"));
    }
}
