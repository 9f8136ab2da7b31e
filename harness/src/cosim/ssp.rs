//! System Structure and Parameterization (SSP 1.0) packages: read and write.
//!
//! An `.ssp` is a zip holding `SystemStructure.ssd`, the FMUs under `resources/` and optional
//! parameter files (`.ssv`). We support the subset fmpy 0.3.32's `fmpy.ssp` reads, which is what
//! our users check systems with: one flat system of FMU components, connectors, connections
//! (with an optional linear transformation), parameter bindings inline or in an `.ssv` (with an
//! optional prefix), and a `DefaultExperiment`. Nested systems and signal dictionaries are
//! refused with a clear error rather than half-read.
//!
//! `roxmltree` reads (a small, strict, namespace-aware DOM, enough for documents of this size);
//! the writer emits the few elements by hand with `quick_xml::escape`, which keeps the element
//! order the XSD demands obvious. `zip` (the same crate and version `fmi2` uses) unpacks with
//! `enclosed_name` so no entry can escape the temporary directory.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use quick_xml::escape::escape;

pub const NS_SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
pub const NS_SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
pub const NS_SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";

#[derive(Debug, thiserror::Error)]
pub enum SspError {
    #[error("cannot open SSP {path}: {msg}")]
    Open { path: String, msg: String },
    #[error("SSP {path}: {msg}")]
    Malformed { path: String, msg: String },
    #[error("cannot write SSP {path}: {msg}")]
    Write { path: String, msg: String },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Input,
    Output,
    Parameter,
    CalculatedParameter,
    Inout,
}

impl Kind {
    fn parse(s: &str) -> Option<Kind> {
        Some(match s {
            "input" => Kind::Input,
            "output" => Kind::Output,
            "parameter" => Kind::Parameter,
            "calculatedParameter" => Kind::CalculatedParameter,
            "inout" => Kind::Inout,
            _ => return None,
        })
    }
    fn as_str(self) -> &'static str {
        match self {
            Kind::Input => "input",
            Kind::Output => "output",
            Kind::Parameter => "parameter",
            Kind::CalculatedParameter => "calculatedParameter",
            Kind::Inout => "inout",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Type {
    Real,
    Integer,
    Boolean,
    String,
}

impl Type {
    fn parse(s: &str) -> Option<Type> {
        Some(match s {
            "Real" => Type::Real,
            "Integer" | "Enumeration" => Type::Integer,
            "Boolean" => Type::Boolean,
            "String" => Type::String,
            _ => return None,
        })
    }
    fn as_str(self) -> &'static str {
        match self {
            Type::Real => "Real",
            Type::Integer => "Integer",
            Type::Boolean => "Boolean",
            Type::String => "String",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Connector {
    pub name: String,
    pub kind: Kind,
    pub ty: Option<Type>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    pub name: String,
    /// Path inside the SSP, e.g. `resources/RefrigerationPlant.fmu`.
    pub source: String,
    pub connectors: Vec<Connector>,
}

/// One end of a connection; `element` None is the system's own connector.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Endpoint {
    pub element: Option<String>,
    pub connector: String,
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.element {
            Some(e) => write!(f, "{e}.{}", self.connector),
            None => write!(f, "{}", self.connector),
        }
    }
}

impl Endpoint {
    /// `comp.var` or `var` (a system connector).
    pub fn parse(s: &str) -> Endpoint {
        match s.split_once('.') {
            Some((e, c)) => Endpoint {
                element: Some(e.to_string()),
                connector: c.to_string(),
            },
            None => Endpoint {
                element: None,
                connector: s.to_string(),
            },
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Connection {
    pub start: Endpoint,
    pub end: Endpoint,
    /// end = factor * start + offset (SSP LinearTransformation).
    pub factor: f64,
    pub offset: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i64),
    Boolean(bool),
    String(String),
}

impl Value {
    /// Parse `--set`-style text against a known type.
    pub fn parse_as(ty: Type, text: &str) -> Result<Value, String> {
        Ok(match ty {
            Type::Real => Value::Real(
                text.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| format!("`{text}` is not a finite number"))?,
            ),
            Type::Integer => Value::Integer(
                text.parse()
                    .map_err(|_| format!("`{text}` is not an integer"))?,
            ),
            Type::Boolean => Value::Boolean(match text {
                "true" | "1" => true,
                "false" | "0" => false,
                _ => return Err(format!("`{text}` is not a boolean (true/false/1/0)")),
            }),
            Type::String => Value::String(text.to_string()),
        })
    }
    pub fn ty(&self) -> Type {
        match self {
            Value::Real(_) => Type::Real,
            Value::Integer(_) => Type::Integer,
            Value::Boolean(_) => Type::Boolean,
            Value::String(_) => Type::String,
        }
    }
}

/// As `--set` takes it.
impl std::fmt::Display for Value {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Value::Real(v) => write!(f, "{v}"),
            Value::Integer(v) => write!(f, "{v}"),
            Value::Boolean(v) => write!(f, "{v}"),
            Value::String(v) => write!(f, "{v}"),
        }
    }
}

/// A parameter value for `element.name` (element None: a system parameter).
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    pub target: Endpoint,
    pub value: Value,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct System {
    pub name: String,
    pub connectors: Vec<Connector>,
    pub components: Vec<Component>,
    pub connections: Vec<Connection>,
    pub parameters: Vec<Parameter>,
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
}

impl System {
    pub fn component(&self, name: &str) -> Option<&Component> {
        self.components.iter().find(|c| c.name == name)
    }

    /// Structural checks: unique names, connections between declared connectors, a start that
    /// can drive and an end that can be driven, no input driven twice.
    pub fn check(&self) -> Result<(), String> {
        for (i, c) in self.components.iter().enumerate() {
            if self.components[..i].iter().any(|o| o.name == c.name) {
                return Err(format!("two components named `{}`", c.name));
            }
        }
        let find = |e: &Endpoint| -> Result<&Connector, String> {
            let list = match &e.element {
                None => &self.connectors,
                Some(name) => {
                    &self
                        .component(name)
                        .ok_or_else(|| format!("connection to unknown element `{name}`"))?
                        .connectors
                }
            };
            list.iter()
                .find(|c| c.name == e.connector)
                .ok_or_else(|| format!("connection to undeclared connector `{e}`"))
        };
        let mut driven: Vec<&Endpoint> = Vec::new();
        for c in &self.connections {
            let s = find(&c.start)?;
            let e = find(&c.end)?;
            let system_side = |ep: &Endpoint| ep.element.is_none();
            let start_ok = if system_side(&c.start) {
                matches!(s.kind, Kind::Input | Kind::Parameter | Kind::Inout)
            } else {
                matches!(
                    s.kind,
                    Kind::Output | Kind::CalculatedParameter | Kind::Inout
                )
            };
            let end_ok = if system_side(&c.end) {
                matches!(e.kind, Kind::Output | Kind::Inout)
            } else {
                matches!(e.kind, Kind::Input | Kind::Parameter | Kind::Inout)
            };
            if !start_ok {
                return Err(format!(
                    "connection {} -> {}: `{}` is a {} and cannot drive a connection",
                    c.start,
                    c.end,
                    c.start,
                    s.kind.as_str()
                ));
            }
            if !end_ok {
                return Err(format!(
                    "connection {} -> {}: `{}` is a {} and cannot be driven",
                    c.start,
                    c.end,
                    c.end,
                    e.kind.as_str()
                ));
            }
            if driven.contains(&&c.end) {
                return Err(format!("`{}` is driven by two connections", c.end));
            }
            driven.push(&c.end);
            if !(c.factor.is_finite() && c.offset.is_finite()) {
                return Err(format!(
                    "connection {} -> {}: non-finite transformation",
                    c.start, c.end
                ));
            }
        }
        for p in &self.parameters {
            if let Some(e) = &p.target.element
                && self.component(e).is_none()
            {
                return Err(format!("parameter `{}` for unknown element", p.target));
            }
        }
        Ok(())
    }
}

/// An opened SSP: the system and the folder it was unpacked into (deleted on drop).
#[derive(Debug)]
pub struct Ssp {
    pub system: System,
    dir: tempfile::TempDir,
}

impl Ssp {
    pub fn open(path: &Path) -> Result<Ssp, SspError> {
        let p = path.display().to_string();
        let open_err = |msg: String| SspError::Open {
            path: p.clone(),
            msg,
        };
        let file = std::fs::File::open(path).map_err(|e| open_err(e.to_string()))?;
        let mut zip =
            zip::ZipArchive::new(file).map_err(|e| open_err(format!("not a zip archive: {e}")))?;
        let dir = tempfile::Builder::new()
            .prefix("harness-ssp-")
            .tempdir()
            .map_err(|e| open_err(e.to_string()))?;
        for i in 0..zip.len() {
            let mut f = zip
                .by_index(i)
                .map_err(|e| open_err(format!("entry {i}: {e}")))?;
            let Some(rel) = f.enclosed_name() else {
                return Err(open_err(format!("entry {i} has an unsafe path")));
            };
            if f.is_symlink() {
                return Err(open_err(format!("entry {} is a symlink", rel.display())));
            }
            let out = dir.path().join(&rel);
            if f.is_dir() {
                std::fs::create_dir_all(&out).map_err(|e| open_err(e.to_string()))?;
                continue;
            }
            if let Some(parent) = out.parent() {
                std::fs::create_dir_all(parent).map_err(|e| open_err(e.to_string()))?;
            }
            let mut buf = Vec::new();
            f.read_to_end(&mut buf)
                .map_err(|e| open_err(format!("{}: {e}", rel.display())))?;
            std::fs::write(&out, buf).map_err(|e| open_err(e.to_string()))?;
        }
        let ssd_path = dir.path().join("SystemStructure.ssd");
        let ssd = std::fs::read_to_string(&ssd_path)
            .map_err(|_| open_err("no SystemStructure.ssd at the root".into()))?;
        let mut system = parse_ssd(&ssd, |src| {
            std::fs::read_to_string(dir.path().join(src))
                .map_err(|e| format!("parameter file `{src}`: {e}"))
        })
        .map_err(|msg| SspError::Malformed {
            path: p.clone(),
            msg,
        })?;
        for c in &mut system.components {
            let f = dir.path().join(&c.source);
            if !f.is_file() {
                return Err(SspError::Malformed {
                    path: p.clone(),
                    msg: format!(
                        "component `{}`: source `{}` is not in the archive",
                        c.name, c.source
                    ),
                });
            }
        }
        system.check().map_err(|msg| SspError::Malformed {
            path: p.clone(),
            msg,
        })?;
        Ok(Ssp { system, dir })
    }

    /// Where a component's FMU was unpacked.
    pub fn fmu_path(&self, component: &Component) -> PathBuf {
        self.dir.path().join(&component.source)
    }
}

fn attr<'a>(n: roxmltree::Node<'a, '_>, name: &str) -> Result<&'a str, String> {
    n.attribute(name).ok_or_else(|| {
        format!(
            "<{}> (line {}) lacks attribute `{name}`",
            n.tag_name().name(),
            n.document().text_pos_at(n.range().start).row
        )
    })
}

fn children<'a, 'i>(
    n: roxmltree::Node<'a, 'i>,
    ns: &'static str,
    name: &'static str,
) -> impl Iterator<Item = roxmltree::Node<'a, 'i>> {
    n.children()
        .filter(move |c| c.is_element() && c.has_tag_name((ns, name)))
}

fn parse_connectors(n: roxmltree::Node) -> Result<Vec<Connector>, String> {
    let mut out = Vec::new();
    for cs in children(n, NS_SSD, "Connectors") {
        for c in children(cs, NS_SSD, "Connector") {
            let name = attr(c, "name")?.to_string();
            let kind_s = attr(c, "kind")?;
            let kind = Kind::parse(kind_s)
                .ok_or_else(|| format!("connector `{name}`: kind `{kind_s}`"))?;
            let ty = c
                .children()
                .filter(|t| t.is_element() && t.tag_name().namespace() == Some(NS_SSC))
                .find_map(|t| Type::parse(t.tag_name().name()));
            out.push(Connector { name, kind, ty });
        }
    }
    Ok(out)
}

/// Parameters of an `ssv:ParameterSet` node; names are made absolute with `prefix`.
fn parse_parameter_set(
    set: roxmltree::Node,
    element: Option<&str>,
    prefix: &str,
) -> Result<Vec<Parameter>, String> {
    let mut out = Vec::new();
    for ps in children(set, NS_SSV, "Parameters") {
        for p in children(ps, NS_SSV, "Parameter") {
            let name = format!("{prefix}{}", attr(p, "name")?);
            let v = p
                .children()
                .find(|c| c.is_element() && c.tag_name().namespace() == Some(NS_SSV))
                .ok_or_else(|| format!("parameter `{name}` has no value element"))?;
            let ty = Type::parse(v.tag_name().name())
                .ok_or_else(|| format!("parameter `{name}`: unsupported type"))?;
            let text = attr(v, "value")?;
            let value =
                Value::parse_as(ty, text).map_err(|e| format!("parameter `{name}`: {e}"))?;
            let target = match element {
                Some(e) => Endpoint {
                    element: Some(e.to_string()),
                    connector: name,
                },
                None => Endpoint::parse(&name),
            };
            out.push(Parameter { target, value });
        }
    }
    Ok(out)
}

fn parse_bindings(
    n: roxmltree::Node,
    element: Option<&str>,
    load: &dyn Fn(&str) -> Result<String, String>,
) -> Result<Vec<Parameter>, String> {
    let mut out = Vec::new();
    for bs in children(n, NS_SSD, "ParameterBindings") {
        for b in children(bs, NS_SSD, "ParameterBinding") {
            let prefix = b.attribute("prefix").unwrap_or("");
            if let Some(t) = b.attribute("type")
                && t != "application/x-ssp-parameter-set"
            {
                return Err(format!("parameter binding of unsupported type `{t}`"));
            }
            if let Some(src) = b.attribute("source") {
                let text = load(src)?;
                let doc = roxmltree::Document::parse(&text)
                    .map_err(|e| format!("parameter file `{src}`: {e}"))?;
                let root = doc.root_element();
                if !root.has_tag_name((NS_SSV, "ParameterSet")) {
                    return Err(format!("parameter file `{src}` is not an ssv:ParameterSet"));
                }
                out.extend(parse_parameter_set(root, element, prefix)?);
            }
            for pv in children(b, NS_SSD, "ParameterValues") {
                for set in children(pv, NS_SSV, "ParameterSet") {
                    out.extend(parse_parameter_set(set, element, prefix)?);
                }
            }
        }
    }
    Ok(out)
}

/// Parse `SystemStructure.ssd`; `load` reads a file referenced inside the package.
pub fn parse_ssd(
    text: &str,
    load: impl Fn(&str) -> Result<String, String>,
) -> Result<System, String> {
    let doc = roxmltree::Document::parse(text).map_err(|e| format!("SystemStructure.ssd: {e}"))?;
    let root = doc.root_element();
    if !root.has_tag_name((NS_SSD, "SystemStructureDescription")) {
        return Err(format!(
            "root element is <{}>, expected ssd:SystemStructureDescription",
            root.tag_name().name()
        ));
    }
    let sys = children(root, NS_SSD, "System")
        .next()
        .ok_or("no <ssd:System>")?;
    let mut system = System {
        name: attr(sys, "name")?.to_string(),
        connectors: parse_connectors(sys)?,
        ..Default::default()
    };
    system.parameters = parse_bindings(sys, None, &load)?;
    for els in children(sys, NS_SSD, "Elements") {
        for e in els.children().filter(|c| c.is_element()) {
            match e.tag_name().name() {
                "Component" => {
                    let name = attr(e, "name")?.to_string();
                    if let Some(t) = e.attribute("type")
                        && t != "application/x-fmu-sharedlibrary"
                    {
                        return Err(format!("component `{name}` of unsupported type `{t}`"));
                    }
                    let source = attr(e, "source")?.trim_start_matches("./").to_string();
                    system
                        .parameters
                        .extend(parse_bindings(e, Some(&name), &load)?);
                    system.components.push(Component {
                        connectors: parse_connectors(e)?,
                        name,
                        source,
                    });
                }
                other => return Err(format!("<ssd:{other}> elements are not supported")),
            }
        }
    }
    for cs in children(sys, NS_SSD, "Connections") {
        for c in children(cs, NS_SSD, "Connection") {
            let ep = |el: &str, co: &str| -> Result<Endpoint, String> {
                Ok(Endpoint {
                    element: c.attribute(el).map(str::to_string),
                    connector: attr(c, co)?.to_string(),
                })
            };
            let mut conn = Connection {
                start: ep("startElement", "startConnector")?,
                end: ep("endElement", "endConnector")?,
                factor: 1.0,
                offset: 0.0,
            };
            if let Some(t) = children(c, NS_SSC, "LinearTransformation")
                .chain(children(c, NS_SSD, "LinearTransformation"))
                .next()
            {
                let num = |a: &str, d: f64| -> Result<f64, String> {
                    t.attribute(a).map_or(Ok(d), |s| {
                        s.parse()
                            .map_err(|_| format!("LinearTransformation {a} `{s}`"))
                    })
                };
                conn.factor = num("factor", 1.0)?;
                conn.offset = num("offset", 0.0)?;
            }
            system.connections.push(conn);
        }
    }
    if let Some(de) = children(root, NS_SSD, "DefaultExperiment").next() {
        let num = |a: &str| -> Result<Option<f64>, String> {
            de.attribute(a)
                .map(|s| {
                    s.parse()
                        .map_err(|_| format!("DefaultExperiment {a} `{s}`"))
                })
                .transpose()
        };
        system.start_time = num("startTime")?;
        system.stop_time = num("stopTime")?;
    }
    Ok(system)
}

fn fmt_value(v: &Value) -> (&'static str, String) {
    match v {
        Value::Real(x) => ("Real", format!("{x:?}")),
        Value::Integer(i) => ("Integer", i.to_string()),
        Value::Boolean(b) => ("Boolean", b.to_string()),
        Value::String(s) => ("String", s.clone()),
    }
}

/// The parameter set as an `.ssv` document, names `element.variable` (as fmpy's
/// `simulate_ssp(parameter_set=read_ssv(...))` expects them).
pub fn write_ssv(name: &str, params: &[Parameter]) -> String {
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    s.push_str(&format!(
        "<ssv:ParameterSet xmlns:ssv=\"{NS_SSV}\" version=\"1.0\" name=\"{}\">\n  <ssv:Parameters>\n",
        escape(name)
    ));
    for p in params {
        let (ty, v) = fmt_value(&p.value);
        s.push_str(&format!(
            "    <ssv:Parameter name=\"{}\"><ssv:{ty} value=\"{}\"/></ssv:Parameter>\n",
            escape(p.target.to_string()),
            escape(v)
        ));
    }
    s.push_str("  </ssv:Parameters>\n</ssv:ParameterSet>\n");
    s
}

fn write_connectors(s: &mut String, indent: &str, cs: &[Connector]) {
    if cs.is_empty() {
        return;
    }
    s.push_str(&format!("{indent}<ssd:Connectors>\n"));
    for c in cs {
        match c.ty {
            Some(t) => s.push_str(&format!(
                "{indent}  <ssd:Connector name=\"{}\" kind=\"{}\"><ssc:{}/></ssd:Connector>\n",
                escape(&c.name),
                c.kind.as_str(),
                t.as_str()
            )),
            None => s.push_str(&format!(
                "{indent}  <ssd:Connector name=\"{}\" kind=\"{}\"/>\n",
                escape(&c.name),
                c.kind.as_str()
            )),
        }
    }
    s.push_str(&format!("{indent}</ssd:Connectors>\n"));
}

/// The `SystemStructure.ssd` text; parameters go to `ssv_source` (inside the package) when
/// given and there are any.
pub fn write_ssd(system: &System, ssv_source: Option<&str>) -> String {
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    s.push_str(&format!(
        "<ssd:SystemStructureDescription xmlns:ssd=\"{NS_SSD}\" xmlns:ssc=\"{NS_SSC}\" \
         xmlns:ssv=\"{NS_SSV}\" version=\"1.0\" name=\"{}\" generationTool=\"harness {}\">\n",
        escape(&system.name),
        env!("CARGO_PKG_VERSION")
    ));
    s.push_str(&format!(
        "  <ssd:System name=\"{}\">\n",
        escape(&system.name)
    ));
    write_connectors(&mut s, "    ", &system.connectors);
    if let (Some(src), false) = (ssv_source, system.parameters.is_empty()) {
        s.push_str(&format!(
            "    <ssd:ParameterBindings>\n      <ssd:ParameterBinding source=\"{}\"/>\n    </ssd:ParameterBindings>\n",
            escape(src)
        ));
    } else if !system.parameters.is_empty() {
        s.push_str("    <ssd:ParameterBindings>\n      <ssd:ParameterBinding>\n        <ssd:ParameterValues>\n");
        let inner = write_ssv(&system.name, &system.parameters);
        for line in inner.lines().skip(1) {
            s.push_str("          ");
            s.push_str(line);
            s.push('\n');
        }
        s.push_str("        </ssd:ParameterValues>\n      </ssd:ParameterBinding>\n    </ssd:ParameterBindings>\n");
    }
    if !system.components.is_empty() {
        s.push_str("    <ssd:Elements>\n");
        for c in &system.components {
            s.push_str(&format!(
                "      <ssd:Component name=\"{}\" type=\"application/x-fmu-sharedlibrary\" source=\"{}\">\n",
                escape(&c.name),
                escape(&c.source)
            ));
            write_connectors(&mut s, "        ", &c.connectors);
            s.push_str("      </ssd:Component>\n");
        }
        s.push_str("    </ssd:Elements>\n");
    }
    if !system.connections.is_empty() {
        s.push_str("    <ssd:Connections>\n");
        for c in &system.connections {
            let mut a = String::new();
            if let Some(e) = &c.start.element {
                a.push_str(&format!(" startElement=\"{}\"", escape(e)));
            }
            a.push_str(&format!(
                " startConnector=\"{}\"",
                escape(&c.start.connector)
            ));
            if let Some(e) = &c.end.element {
                a.push_str(&format!(" endElement=\"{}\"", escape(e)));
            }
            a.push_str(&format!(" endConnector=\"{}\"", escape(&c.end.connector)));
            if c.factor != 1.0 || c.offset != 0.0 {
                s.push_str(&format!(
                    "      <ssd:Connection{a}><ssc:LinearTransformation factor=\"{:?}\" offset=\"{:?}\"/></ssd:Connection>\n",
                    c.factor, c.offset
                ));
            } else {
                s.push_str(&format!("      <ssd:Connection{a}/>\n"));
            }
        }
        s.push_str("    </ssd:Connections>\n");
    }
    s.push_str("  </ssd:System>\n");
    if system.start_time.is_some() || system.stop_time.is_some() {
        s.push_str("  <ssd:DefaultExperiment");
        if let Some(t) = system.start_time {
            s.push_str(&format!(" startTime=\"{t:?}\""));
        }
        if let Some(t) = system.stop_time {
            s.push_str(&format!(" stopTime=\"{t:?}\""));
        }
        s.push_str("/>\n");
    }
    s.push_str("</ssd:SystemStructureDescription>\n");
    s
}

/// Write an SSP: the SSD, the parameter file `resources/<system>.ssv` and each component's FMU
/// copied from `fmus[i]` (same order as `system.components`) to its `source`. The archive is
/// built in a temporary file and renamed, so a failure leaves no partial `.ssp`.
pub fn write(path: &Path, system: &System, fmus: &[PathBuf]) -> Result<(), SspError> {
    let err = |msg: String| SspError::Write {
        path: path.display().to_string(),
        msg,
    };
    system.check().map_err(&err)?;
    if fmus.len() != system.components.len() {
        return Err(err("one FMU file per component is needed".into()));
    }
    let ssv_source = format!("resources/{}.ssv", system.name);
    // built in memory (a zip needs to seek, a device does not), then written as every result
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut zip = zip::ZipWriter::new(&mut buf);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        let mut add = |name: &str, bytes: &[u8]| -> Result<(), SspError> {
            zip.start_file(name, opts).map_err(|e| err(e.to_string()))?;
            zip.write_all(bytes).map_err(|e| err(e.to_string()))
        };
        add(
            "SystemStructure.ssd",
            write_ssd(system, Some(&ssv_source)).as_bytes(),
        )?;
        if !system.parameters.is_empty() {
            add(
                &ssv_source,
                write_ssv(&system.name, &system.parameters).as_bytes(),
            )?;
        }
        // components may share one FMU file (one source, several instances)
        let mut written: Vec<(&str, &PathBuf)> = Vec::new();
        for (c, f) in system.components.iter().zip(fmus) {
            if let Some((_, prev)) = written.iter().find(|(s, _)| *s == c.source) {
                if *prev != f {
                    return Err(err(format!(
                        "source `{}` is given two files, {} and {}",
                        c.source,
                        prev.display(),
                        f.display()
                    )));
                }
                continue;
            }
            let bytes = std::fs::read(f).map_err(|e| err(format!("FMU {}: {e}", f.display())))?;
            add(&c.source, &bytes)?;
            written.push((&c.source, f));
        }
        zip.finish().map_err(|e| err(e.to_string()))?;
    }
    crate::cosim::util::write_atomic(path, buf.get_ref()).map_err(|e| {
        // the message names the path already
        let m = e.to_string();
        let prefix = format!("{}: ", path.display());
        err(m.strip_prefix(&prefix).unwrap_or(&m).to_string())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn loop_system() -> System {
        let r = |n: &str, k| Connector {
            name: n.into(),
            kind: k,
            ty: Some(Type::Real),
        };
        System {
            name: "Loop".into(),
            connectors: vec![r("ref", Kind::Input), r("y", Kind::Output)],
            components: vec![
                Component {
                    name: "a".into(),
                    source: "resources/A.fmu".into(),
                    connectors: vec![r("u", Kind::Input), r("y", Kind::Output)],
                },
                Component {
                    name: "b".into(),
                    source: "resources/B.fmu".into(),
                    connectors: vec![
                        r("u", Kind::Input),
                        r("y", Kind::Output),
                        Connector {
                            name: "file".into(),
                            kind: Kind::Parameter,
                            ty: Some(Type::String),
                        },
                    ],
                },
            ],
            connections: vec![
                Connection {
                    start: Endpoint::parse("a.y"),
                    end: Endpoint::parse("b.u"),
                    factor: 2.0,
                    offset: -1.5,
                },
                Connection {
                    start: Endpoint::parse("b.y"),
                    end: Endpoint::parse("a.u"),
                    factor: 1.0,
                    offset: 0.0,
                },
                Connection {
                    start: Endpoint::parse("a.y"),
                    end: Endpoint::parse("y"),
                    factor: 1.0,
                    offset: 0.0,
                },
            ],
            parameters: vec![
                Parameter {
                    target: Endpoint::parse("a.k"),
                    value: Value::Real(0.1),
                },
                Parameter {
                    target: Endpoint::parse("b.file"),
                    value: Value::String("a<&>\"b".into()),
                },
                Parameter {
                    target: Endpoint::parse("b.on"),
                    value: Value::Boolean(true),
                },
                Parameter {
                    target: Endpoint::parse("b.n"),
                    value: Value::Integer(-3),
                },
            ],
            start_time: Some(0.0),
            stop_time: Some(12.5),
        }
    }

    #[test]
    fn ssd_round_trips_inline_and_through_ssv() {
        let sys = loop_system();
        let inline = write_ssd(&sys, None);
        let back = parse_ssd(&inline, |_| Err("no files".into())).unwrap();
        assert_eq!(back, sys);
        let ssv = write_ssv("Loop", &sys.parameters);
        let back = parse_ssd(&write_ssd(&sys, Some("resources/Loop.ssv")), |src| {
            assert_eq!(src, "resources/Loop.ssv");
            Ok(ssv.clone())
        })
        .unwrap();
        assert_eq!(back, sys);
    }

    #[test]
    fn package_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("A.fmu");
        let b = dir.path().join("B.fmu");
        std::fs::write(&a, b"fmu a bytes").unwrap();
        std::fs::write(&b, b"fmu b bytes").unwrap();
        let out = dir.path().join("loop.ssp");
        let sys = loop_system();
        write(&out, &sys, &[a, b]).unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&out).unwrap().permissions().mode();
            assert_eq!(
                mode & 0o777,
                0o644,
                "an ordinary file, not the temp file's 0600"
            );
        }
        let ssp = Ssp::open(&out).unwrap();
        assert_eq!(ssp.system, sys);
        let fb = ssp.fmu_path(ssp.system.component("b").unwrap());
        assert_eq!(std::fs::read(fb).unwrap(), b"fmu b bytes");
    }

    #[test]
    fn structural_errors_are_named() {
        let mut sys = loop_system();
        sys.connections[1].start = Endpoint::parse("b.nothing");
        let e = sys.check().unwrap_err();
        assert!(e.contains("b.nothing"), "{e}");
        let mut sys = loop_system();
        sys.connections[1].start = Endpoint::parse("a.u");
        let e = sys.check().unwrap_err();
        assert!(e.contains("cannot drive"), "{e}");
        let mut sys = loop_system();
        sys.connections[2].end = Endpoint::parse("b.u");
        let e = sys.check().unwrap_err();
        assert!(e.contains("driven by two"), "{e}");
        let mut sys = loop_system();
        sys.connections[0].end = Endpoint::parse("c.u");
        assert!(sys.check().unwrap_err().contains("unknown element `c`"));
        // a bad system is never written
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("bad.ssp");
        assert!(write(&out, &sys, &[]).is_err());
        assert!(!out.exists());
    }

    #[test]
    fn malformed_packages_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("missing.ssp");
        let e = Ssp::open(&missing).unwrap_err().to_string();
        assert!(e.contains("missing.ssp"), "{e}");

        let notzip = dir.path().join("notzip.ssp");
        std::fs::write(&notzip, b"hello").unwrap();
        let e = Ssp::open(&notzip).unwrap_err().to_string();
        assert!(e.contains("not a zip"), "{e}");

        let mk = |name: &str, entries: &[(&str, &str)]| {
            let p = dir.path().join(name);
            let f = std::fs::File::create(&p).unwrap();
            let mut z = zip::ZipWriter::new(f);
            for (n, t) in entries {
                z.start_file(*n, zip::write::SimpleFileOptions::default())
                    .unwrap();
                z.write_all(t.as_bytes()).unwrap();
            }
            z.finish().unwrap();
            p
        };
        let e = Ssp::open(&mk("nossd.ssp", &[("x.txt", "x")]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("no SystemStructure.ssd"), "{e}");
        let e = Ssp::open(&mk("badxml.ssp", &[("SystemStructure.ssd", "<a><b></a>")]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("SystemStructure.ssd"), "{e}");
        let sys = loop_system();
        let ssd = write_ssd(&sys, None);
        let e = Ssp::open(&mk("nofmu.ssp", &[("SystemStructure.ssd", &ssd)]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("resources/A.fmu"), "{e}");
        let e = Ssp::open(&mk(
            "escape.ssp",
            &[("../evil.txt", "x"), ("SystemStructure.ssd", &ssd)],
        ))
        .unwrap_err()
        .to_string();
        assert!(e.contains("unsafe path"), "{e}");
        assert!(!dir.path().join("evil.txt").exists());
        let bad_param = ssd.replace("value=\"0.1\"", "value=\"zero\"");
        let e = Ssp::open(&mk(
            "badparam.ssp",
            &[
                ("SystemStructure.ssd", &bad_param),
                ("resources/A.fmu", "a"),
                ("resources/B.fmu", "b"),
            ],
        ))
        .unwrap_err()
        .to_string();
        assert!(e.contains("a.k") && e.contains("zero"), "{e}");
    }
}
