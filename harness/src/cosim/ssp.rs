//! System Structure and Parameterization (SSP 1.0) packages: read and write.
//!
//! An `.ssp` is a zip holding `SystemStructure.ssd`, the FMUs under `resources/` and optional
//! parameter files (`.ssv`). We support the subset fmpy 0.3.32's `fmpy.ssp` reads, which is what
//! our users check systems with: one flat system of FMU components, connectors (a Real's
//! `unit` naming an `ssc:Unit` of the SSD), connections (with an optional linear
//! transformation, after the conversion between the units of their ends, which
//! [`System::connections_in_variable_units`] folds in; `suppressUnitConversion`), parameter
//! bindings inline or in an `.ssv` (with an optional prefix, and units: a Real's `unit` names
//! an `ssc:Unit` of its file, converted into the variable's unit by
//! [`Parameter::in_variable_unit`]), and a `DefaultExperiment`. Nested systems, signal
//! dictionaries and the mapping transformations are refused with a clear error rather than
//! half-read.
//!
//! `roxmltree` reads (a small, strict, namespace-aware DOM, enough for documents of this size);
//! the writer emits the few elements by hand with `quick_xml::escape`, which keeps the element
//! order the XSD demands obvious. `zip` (the same crate and version `fmi2` uses) unpacks with
//! `enclosed_name` so no entry can escape the temporary directory.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use fmi2::model_description::{BaseUnit, ModelDescription};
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
    /// `<ssc:Real unit="..."/>`: the unit of the connector's values, an ssc:Unit of the SSD's
    /// ssd:Units (SSP 1.0). None: a component's connector is in its FMU variable's unit, a
    /// system's has none. [`System::connections_in_variable_units`] converts between the ends
    /// of a connection.
    pub unit: Option<ValueUnit>,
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
    /// end = factor * start + offset (SSP LinearTransformation), with the start's value already
    /// in the end's unit (SSP 1.0 converts units first);
    /// [`System::connections_in_variable_units`] folds that conversion in.
    pub factor: f64,
    pub offset: f64,
    /// `suppressUnitConversion="true"`: the values go across in whatever units the ends have,
    /// through the linear transformation only.
    pub suppress_unit_conversion: bool,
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

/// The unit a binding's value is given in: ssv:Real's `unit`, which SSP 1.0 makes a reference
/// to an ssc:Unit in the Units of the file that holds the binding (an `.ssv`'s ssv:Units; for
/// values inline in the SSD, the parameter set's own ssv:Units or the SSD's ssd:Units). Also a
/// connector's (ssc:Real's `unit`, an ssc:Unit of the SSD's ssd:Units).
#[derive(Debug, Clone, PartialEq)]
pub struct ValueUnit {
    pub name: String,
    /// Its ssc:BaseUnit there (the exponents of kg m s A K mol cd rad, factor and offset, as
    /// FMI's UnitDefinitions give them); None when the file defines no unit of that name.
    pub definition: Option<BaseUnit>,
    /// The file: `SystemStructure.ssd` or the `.ssv`'s path in the package.
    pub file: String,
}

/// One end's unit, as [`System::connections_in_variable_units`] finds it.
struct EndUnit {
    name: String,
    /// None: an FMU's unit without a BaseUnit.
    definition: Option<BaseUnit>,
    /// The FMU variable's relativeQuantity; None for a system connector.
    relative: Option<bool>,
}

/// Two definitions of one unit: the same exponents, factor and offset (absent ones 0, 1, 0).
fn same_unit(a: &BaseUnit, b: &BaseUnit) -> bool {
    a.exponents() == b.exponents()
        && a.factor.unwrap_or(1.0) == b.factor.unwrap_or(1.0)
        && a.offset.unwrap_or(0.0) == b.offset.unwrap_or(0.0)
}

/// A parameter value for `element.name` (element None: a system parameter).
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    pub target: Endpoint,
    pub value: Value,
    /// The unit `value` is given in, when the binding names one; None: the variable's own unit,
    /// the value applied as it is. [`Parameter::in_variable_unit`] converts.
    pub unit: Option<ValueUnit>,
}

impl Parameter {
    /// This binding with its value in the unit of the variable it sets (a variable of `md`,
    /// the target component's modelDescription) and no unit; a binding without a unit as it
    /// is. The value goes to SI base units by its unit's definition (`factor * v + offset`) and
    /// from them into the variable's unit (FMI 2.0 §2.2.2; without offsets for a
    /// `relativeQuantity`). Refused, naming the parameter, both units and the file: a unit the
    /// file does not define, a variable without a unit (or whose unit has no BaseUnit) to
    /// compare with, and units of different dimensions (base-unit exponents).
    pub fn in_variable_unit(&self, md: &ModelDescription) -> Result<Parameter, String> {
        let Some(u) = &self.unit else {
            return Ok(self.clone());
        };
        let given = format!(
            "parameter `{}` = {} {} in {}",
            self.target, self.value, u.name, u.file
        );
        let Value::Real(v) = self.value else {
            return Err(format!("{given}: only a Real value takes a unit"));
        };
        let var = md.variable(&self.target.connector).ok_or_else(|| {
            format!(
                "{given}: the FMU has no variable `{}`",
                self.target.connector
            )
        })?;
        let to = md.unit_of(var);
        let to_name = to.map_or("none".to_string(), |t| format!("`{}`", t.name));
        let Some(from) = &u.definition else {
            return Err(format!(
                "{given}: unit `{}` is not defined in the Units of {} (the variable's unit is \
                 {to_name})",
                u.name, u.file
            ));
        };
        let Some((to, base)) = to.and_then(|t| Some((t, t.base_unit?))) else {
            return Err(format!(
                "{given}: the variable `{}` has {}, so `{}` cannot be converted into it (leave \
                 out the binding's unit to apply the value as it is)",
                var.name,
                match to {
                    Some(t) => format!(
                        "the unit `{}` without a BaseUnit in the FMU's UnitDefinitions",
                        t.name
                    ),
                    None => "no unit".to_string(),
                },
                u.name
            ));
        };
        if from.exponents() != base.exponents() {
            return Err(format!(
                "{given}: its unit `{}` ({}) and the variable's unit `{}` ({}) are of different \
                 dimensions",
                u.name,
                from.dimension(),
                to.name,
                base.dimension()
            ));
        }
        let rel = to.relative_quantity;
        let out = base.from_base(from.to_base(v, rel), rel);
        if !out.is_finite() {
            return Err(format!(
                "{given}: is {out} in the variable's unit `{}`",
                to.name
            ));
        }
        Ok(Parameter {
            target: self.target.clone(),
            value: Value::Real(out),
            unit: None,
        })
    }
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

    /// The parameters, each value in the unit of the variable it sets
    /// ([`Parameter::in_variable_unit`]); `md` gives a component's modelDescription and is
    /// asked only for the components of bindings that name a unit.
    pub fn parameters_in_variable_units<'m>(
        &self,
        md: impl Fn(&str) -> Option<&'m ModelDescription>,
    ) -> Result<Vec<Parameter>, String> {
        self.parameters
            .iter()
            .map(|p| match (&p.unit, &p.target.element) {
                (None, _) => Ok(p.clone()),
                (Some(u), None) => Err(format!(
                    "parameter `{}` = {} {} in {}: a system parameter has no variable whose \
                     unit it could be converted into",
                    p.target, p.value, u.name, u.file
                )),
                (Some(_), Some(e)) => p.in_variable_unit(
                    md(e).ok_or_else(|| format!("parameter `{}` for unknown element", p.target))?,
                ),
            })
            .collect()
    }

    /// The connections, each with its ends' unit conversion folded into its factor and offset:
    /// the master's `end = factor * start + offset` takes the start's value in its unit to the
    /// end's unit and through the connection's LinearTransformation. SSP 1.0's
    /// ssc:LinearTransformation: "conversions based on different units are performed, unless
    /// prevented by suppressUnitConversion, prior to the application of the linear
    /// transformation, i.e. the value of source is already converted to the target unit"; so
    /// with the conversion `c(v) = cf * v + co` the connection is `lf * c(v) + lo`.
    ///
    /// An end's unit is its connector's (`<ssc:Real unit=".."/>`, defined in the SSD's
    /// ssd:Units), else its FMU variable's (the modelDescription's UnitDefinitions); `md` gives
    /// a component's modelDescription. Refused, naming both ends and units: units of different
    /// dimensions, a unit without a definition to convert by, a relativeQuantity (a difference)
    /// across to an absolute value where the units' offsets differ; and a connector's unit that
    /// contradicts its FMU variable's, or that the SSD does not define. `suppressUnitConversion
    /// ="true"` takes the values as they are (the linear transformation only).
    pub fn connections_in_variable_units<'m>(
        &self,
        md: impl Fn(&str) -> Option<&'m ModelDescription>,
    ) -> Result<Vec<Connection>, String> {
        self.connections
            .iter()
            .map(|c| self.connection_in_variable_units(c, &md))
            .collect()
    }

    fn connection_in_variable_units<'m>(
        &self,
        c: &Connection,
        md: &dyn Fn(&str) -> Option<&'m ModelDescription>,
    ) -> Result<Connection, String> {
        let here = format!("connection {} -> {}", c.start, c.end);
        let start = self
            .end_unit(&c.start, md)
            .map_err(|e| format!("{here}: {e}"))?;
        let end = self
            .end_unit(&c.end, md)
            .map_err(|e| format!("{here}: {e}"))?;
        if c.suppress_unit_conversion {
            // SSP 1.0, ssd:Connection: "If this attribute is supplied and its value is true,
            // then the environment will not perform any automatic unit conversions"
            return Ok(c.clone());
        }
        let (Some(s), Some(e)) = (start, end) else {
            // An end without a unit takes the values as they are: SSP 1.0 converts "using unit
            // information potentially available for both start and end definitions"
            // (suppressUnitConversion), and for a connector without a unit "the unit of the
            // underlying variable would be used, or no unit, if no unit is specified ... unitless
            // variables of type Real are supported" (ssc:Real's unit); a system connector takes
            // the unit of what it connects to. One end's unit alone converts to nothing.
            return Ok(c.clone());
        };
        let both = format!(
            "`{}` is in `{}` and `{}` in `{}`",
            c.start, s.name, c.end, e.name
        );
        let (from, to) = match (&s.definition, &e.definition) {
            (Some(f), Some(t)) => (f, t),
            // the same unit of FMUs that do not define it
            _ if s.name == e.name => return Ok(c.clone()),
            _ => {
                let (ep, u) = if s.definition.is_none() {
                    (&c.start, &s)
                } else {
                    (&c.end, &e)
                };
                return Err(format!(
                    "{here}: {both}, and `{}` of `{ep}` has no BaseUnit in its FMU's \
                     UnitDefinitions to convert by (suppressUnitConversion=\"true\" takes the \
                     values as they are)",
                    u.name
                ));
            }
        };
        if same_unit(from, to) {
            return Ok(c.clone());
        }
        if from.exponents() != to.exponents() {
            return Err(format!(
                "{here}: {both}, units of different dimensions ({} and {}); \
                 suppressUnitConversion=\"true\" takes the values as they are",
                from.dimension(),
                to.dimension()
            ));
        }
        let (fs, os) = (from.factor.unwrap_or(1.0), from.offset.unwrap_or(0.0));
        let (fe, oe) = (to.factor.unwrap_or(1.0), to.offset.unwrap_or(0.0));
        // a difference (FMI 2.0 relativeQuantity) converts without offsets, a value with them:
        // one of each is only well defined where the offsets are the same
        if let (Some(a), Some(b)) = (s.relative, e.relative)
            && a != b
            && os != oe
        {
            let (rel, abs) = if a {
                (&c.start, &c.end)
            } else {
                (&c.end, &c.start)
            };
            return Err(format!(
                "{here}: {both}; `{rel}` is a relativeQuantity (a difference) and `{abs}` is \
                 not, and a difference has no value in a unit of another offset"
            ));
        }
        let relative = s.relative == Some(true) || e.relative == Some(true);
        // from SI base units into the end's unit: (fs * v + os - oe) / fe (FMI 2.0 §2.2.2)
        let cf = fs / fe;
        let co = if relative { 0.0 } else { (os - oe) / fe };
        let factor = c.factor * cf;
        let offset = c.factor * co + c.offset;
        if !(factor.is_finite() && offset.is_finite()) {
            return Err(format!(
                "{here}: {both}, and the conversion with its transformation is \
                 {factor} * v + {offset}"
            ));
        }
        Ok(Connection {
            factor,
            offset,
            ..c.clone()
        })
    }

    /// The unit of one end of a connection: its connector's, else its FMU variable's; None
    /// when neither has one (or the connector is not a Real).
    fn end_unit<'m>(
        &self,
        ep: &Endpoint,
        md: &dyn Fn(&str) -> Option<&'m ModelDescription>,
    ) -> Result<Option<EndUnit>, String> {
        let (connectors, variable) = match &ep.element {
            None => (&self.connectors, None),
            Some(e) => {
                let comp = self
                    .component(e)
                    .ok_or_else(|| format!("unknown element `{e}`"))?;
                let md = md(e).ok_or_else(|| format!("no modelDescription for `{e}`"))?;
                let v = md.variable(&ep.connector).ok_or_else(|| {
                    format!("the FMU of `{e}` has no variable `{}`", ep.connector)
                })?;
                (&comp.connectors, Some(md.unit_of(v)))
            }
        };
        let connector = connectors
            .iter()
            .find(|k| k.name == ep.connector)
            .ok_or_else(|| format!("undeclared connector `{ep}`"))?;
        if connector.ty.is_some_and(|t| t != Type::Real) {
            return Ok(None);
        }
        let var = variable.flatten();
        let Some(u) = &connector.unit else {
            return Ok(var.map(|v| EndUnit {
                name: v.name.to_string(),
                definition: v.base_unit.cloned(),
                relative: Some(v.relative_quantity),
            }));
        };
        let def = u.definition.as_ref().ok_or_else(|| {
            format!(
                "the connector `{ep}`'s unit `{}` is not defined in the Units of {}",
                u.name, u.file
            )
        })?;
        if let Some(v) = var {
            let agrees = match v.base_unit {
                Some(b) => same_unit(b, def),
                None => v.name == u.name,
            };
            if !agrees {
                return Err(format!(
                    "the connector `{ep}` is in `{}` and its FMU variable in `{}`: SSP converts \
                     between the ends of a connection, not between a connector and its variable \
                     (declare the connector in `{}`, or without a unit)",
                    u.name, v.name, v.name
                ));
            }
        }
        Ok(Some(EndUnit {
            name: u.name.clone(),
            definition: Some(def.clone()),
            relative: var.map(|v| v.relative_quantity),
        }))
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

/// The connectors of `n`; a Real's unit refers to `ssd_units` (the SSD's ssd:Units).
fn parse_connectors(
    n: roxmltree::Node,
    ssd_units: &[(String, BaseUnit)],
) -> Result<Vec<Connector>, String> {
    let mut out = Vec::new();
    for cs in children(n, NS_SSD, "Connectors") {
        for c in children(cs, NS_SSD, "Connector") {
            let name = attr(c, "name")?.to_string();
            let kind_s = attr(c, "kind")?;
            let kind = Kind::parse(kind_s)
                .ok_or_else(|| format!("connector `{name}`: kind `{kind_s}`"))?;
            let typed = c
                .children()
                .filter(|t| t.is_element() && t.tag_name().namespace() == Some(NS_SSC))
                .find_map(|t| Type::parse(t.tag_name().name()).map(|ty| (t, ty)));
            let ty = typed.map(|(_, ty)| ty);
            // SSP 1.0 gives only ssc:Real a unit
            let unit = match typed {
                Some((t, Type::Real)) => t.attribute("unit").map(|u| ValueUnit {
                    name: u.to_string(),
                    definition: ssd_units
                        .iter()
                        .find(|(n, _)| n == u)
                        .map(|(_, d)| d.clone()),
                    file: SSD_FILE.to_string(),
                }),
                _ => None,
            };
            out.push(Connector {
                name,
                kind,
                ty,
                unit,
            });
        }
    }
    Ok(out)
}

/// The ssc:Unit definitions of `n`'s `<Units>` element in namespace `ns` (ssd:Units, ssv:Units),
/// by name; `file` names the file in messages.
fn parse_units(
    n: roxmltree::Node,
    ns: &'static str,
    file: &str,
) -> Result<Vec<(String, BaseUnit)>, String> {
    let mut out: Vec<(String, BaseUnit)> = Vec::new();
    for us in children(n, ns, "Units") {
        for u in children(us, NS_SSC, "Unit") {
            let name = attr(u, "name")?.to_string();
            if out.iter().any(|(o, _)| *o == name) {
                return Err(format!("{file}: unit `{name}` is defined twice"));
            }
            let b = children(u, NS_SSC, "BaseUnit")
                .next()
                .ok_or_else(|| format!("{file}: unit `{name}` has no ssc:BaseUnit"))?;
            let exp = |a: &str| -> Result<Option<i32>, String> {
                b.attribute(a)
                    .map(|t| {
                        t.trim().parse().map_err(|_| {
                            format!("{file}: unit `{name}`: exponent {a} `{t}` is not an integer")
                        })
                    })
                    .transpose()
            };
            let num = |a: &str| -> Result<Option<f64>, String> {
                b.attribute(a)
                    .map(|t| {
                        t.trim()
                            .parse::<f64>()
                            .ok()
                            .filter(|x| x.is_finite() && (a != "factor" || *x != 0.0))
                            .ok_or_else(|| {
                                format!(
                                    "{file}: unit `{name}`: {a} `{t}` is not a finite number{}",
                                    if a == "factor" { " other than 0" } else { "" }
                                )
                            })
                    })
                    .transpose()
            };
            let def = BaseUnit {
                kg: exp("kg")?,
                m: exp("m")?,
                s: exp("s")?,
                a: exp("A")?,
                k: exp("K")?,
                mol: exp("mol")?,
                cd: exp("cd")?,
                rad: exp("rad")?,
                factor: num("factor")?,
                offset: num("offset")?,
            };
            out.push((name, def));
        }
    }
    Ok(out)
}

/// Parameters of an `ssv:ParameterSet` node; names are made absolute with `prefix`. `file` is
/// the file the set is in, `outer` the Units a unit may also refer to (the SSD's, for a set
/// inline in it).
fn parse_parameter_set(
    set: roxmltree::Node,
    element: Option<&str>,
    prefix: &str,
    file: &str,
    outer: &[(String, BaseUnit)],
) -> Result<Vec<Parameter>, String> {
    let units = parse_units(set, NS_SSV, file)?;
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
            // SSP 1.0 gives only ssv:Real a unit
            let unit = match (ty, v.attribute("unit")) {
                (Type::Real, Some(u)) => Some(ValueUnit {
                    name: u.to_string(),
                    definition: units
                        .iter()
                        .chain(outer)
                        .find(|(n, _)| n == u)
                        .map(|(_, d)| d.clone()),
                    file: file.to_string(),
                }),
                _ => None,
            };
            let target = match element {
                Some(e) => Endpoint {
                    element: Some(e.to_string()),
                    connector: name,
                },
                None => Endpoint::parse(&name),
            };
            out.push(Parameter {
                target,
                value,
                unit,
            });
        }
    }
    Ok(out)
}

/// The SSD's name in messages about where a value or unit is.
const SSD_FILE: &str = "SystemStructure.ssd";

fn parse_bindings(
    n: roxmltree::Node,
    element: Option<&str>,
    load: &dyn Fn(&str) -> Result<String, String>,
    ssd_units: &[(String, BaseUnit)],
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
                // an .ssv is the enclosing file of its units: the SSD's do not reach into it
                out.extend(parse_parameter_set(root, element, prefix, src, &[])?);
            }
            for pv in children(b, NS_SSD, "ParameterValues") {
                for set in children(pv, NS_SSV, "ParameterSet") {
                    out.extend(parse_parameter_set(
                        set, element, prefix, SSD_FILE, ssd_units,
                    )?);
                }
            }
        }
    }
    Ok(out)
}

/// The ssc:LinearTransformation of an ssd:Connection, if any (the draft's ssd: spelling too).
/// The other transformations SSP 1.0 gives a connection (ssc:BooleanMappingTransformation,
/// IntegerMappingTransformation, EnumerationMappingTransformation) and any other child in the
/// ssc or ssd namespaces we do not know are refused, naming the connection and the element:
/// read past, their values would pass unmapped. ConnectionGeometry and Annotations change no
/// value; children in other namespaces are not SSP's and are left alone.
fn connection_transformation<'a, 'i>(
    c: roxmltree::Node<'a, 'i>,
    conn: &Connection,
) -> Result<Option<roxmltree::Node<'a, 'i>>, String> {
    let mut linear = None;
    for t in c.children().filter(|t| t.is_element()) {
        let prefix = match t.tag_name().namespace() {
            Some(NS_SSC) => "ssc",
            Some(NS_SSD) => "ssd",
            _ => continue,
        };
        let name = t.tag_name().name();
        match name {
            "ConnectionGeometry" | "Annotations" => {}
            "LinearTransformation" if linear.is_none() => linear = Some(t),
            // SSP 1.0: "If any, exactly one of these elements must be present"
            "LinearTransformation" => {
                return Err(format!(
                    "connection {} -> {}: two <{prefix}:LinearTransformation> elements (a \
                     connection takes one transformation)",
                    conn.start, conn.end
                ));
            }
            _ => {
                return Err(format!(
                    "connection {} -> {}: <{prefix}:{name}> is not supported (of the \
                     transformations only ssc:LinearTransformation is; read past, its values \
                     would pass unchanged)",
                    conn.start, conn.end
                ));
            }
        }
    }
    Ok(linear)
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
    let ssd_units = parse_units(root, NS_SSD, SSD_FILE)?;
    let mut system = System {
        name: attr(sys, "name")?.to_string(),
        connectors: parse_connectors(sys, &ssd_units)?,
        ..Default::default()
    };
    system.parameters = parse_bindings(sys, None, &load, &ssd_units)?;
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
                        .extend(parse_bindings(e, Some(&name), &load, &ssd_units)?);
                    system.components.push(Component {
                        connectors: parse_connectors(e, &ssd_units)?,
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
                suppress_unit_conversion: false,
            };
            conn.suppress_unit_conversion = match c.attribute("suppressUnitConversion") {
                None => false,
                // xs:boolean
                Some(t) => match t.trim() {
                    "true" | "1" => true,
                    "false" | "0" => false,
                    _ => {
                        return Err(format!(
                            "connection {} -> {}: suppressUnitConversion `{t}` is not a boolean \
                             (true/false/1/0)",
                            conn.start, conn.end
                        ));
                    }
                },
            };
            if let Some(t) = connection_transformation(c, &conn)? {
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
/// `simulate_ssp(parameter_set=read_ssv(...))` expects them). A value with a unit carries it,
/// and the units' definitions follow in ssv:Units (the first of each name; [`write`] refuses
/// one name with two definitions).
pub fn write_ssv(name: &str, params: &[Parameter]) -> String {
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    // the ssc namespace only where a unit is defined: a set without units is written as before
    let ssc = if params
        .iter()
        .any(|p| p.unit.as_ref().is_some_and(|u| u.definition.is_some()))
    {
        format!(" xmlns:ssc=\"{NS_SSC}\"")
    } else {
        String::new()
    };
    s.push_str(&format!(
        "<ssv:ParameterSet xmlns:ssv=\"{NS_SSV}\"{ssc} version=\"1.0\" name=\"{}\">\n  <ssv:Parameters>\n",
        escape(name)
    ));
    let mut units: Vec<(&str, &BaseUnit)> = Vec::new();
    for p in params {
        let (ty, v) = fmt_value(&p.value);
        let unit = match &p.unit {
            Some(u) => {
                if let Some(d) = &u.definition
                    && !units.iter().any(|(n, _)| *n == u.name)
                {
                    units.push((&u.name, d));
                }
                format!(" unit=\"{}\"", escape(&u.name))
            }
            None => String::new(),
        };
        s.push_str(&format!(
            "    <ssv:Parameter name=\"{}\"><ssv:{ty} value=\"{}\"{unit}/></ssv:Parameter>\n",
            escape(p.target.to_string()),
            escape(v)
        ));
    }
    s.push_str("  </ssv:Parameters>\n");
    write_units(&mut s, "  ", "ssv", &units);
    s.push_str("</ssv:ParameterSet>\n");
    s
}

/// `<{ns}:Units>` of these definitions at `indent`, nothing when there are none.
fn write_units(s: &mut String, indent: &str, ns: &str, units: &[(&str, &BaseUnit)]) {
    if units.is_empty() {
        return;
    }
    s.push_str(&format!("{indent}<{ns}:Units>\n"));
    for (n, d) in units {
        let mut a = String::new();
        for (k, e) in ["kg", "m", "s", "A", "K", "mol", "cd", "rad"]
            .iter()
            .zip([d.kg, d.m, d.s, d.a, d.k, d.mol, d.cd, d.rad])
        {
            if let Some(e) = e {
                a.push_str(&format!(" {k}=\"{e}\""));
            }
        }
        for (k, x) in [("factor", d.factor), ("offset", d.offset)] {
            if let Some(x) = x {
                a.push_str(&format!(" {k}=\"{x:?}\""));
            }
        }
        s.push_str(&format!(
            "{indent}  <ssc:Unit name=\"{}\"><ssc:BaseUnit{a}/></ssc:Unit>\n",
            escape(*n)
        ));
    }
    s.push_str(&format!("{indent}</{ns}:Units>\n"));
}

/// The connectors' units with a definition, the first of each name (for the SSD's ssd:Units;
/// [`write`] refuses one name with two definitions).
fn connector_units(system: &System) -> Vec<(&str, &BaseUnit)> {
    let mut units: Vec<(&str, &BaseUnit)> = Vec::new();
    let all = system
        .connectors
        .iter()
        .chain(system.components.iter().flat_map(|c| &c.connectors));
    for u in all.filter_map(|k| k.unit.as_ref()) {
        if let Some(d) = &u.definition
            && !units.iter().any(|(n, _)| *n == u.name)
        {
            units.push((&u.name, d));
        }
    }
    units
}

fn write_connectors(s: &mut String, indent: &str, cs: &[Connector]) {
    if cs.is_empty() {
        return;
    }
    s.push_str(&format!("{indent}<ssd:Connectors>\n"));
    for c in cs {
        let unit = match &c.unit {
            Some(u) => format!(" unit=\"{}\"", escape(&u.name)),
            None => String::new(),
        };
        match c.ty {
            Some(t) => s.push_str(&format!(
                "{indent}  <ssd:Connector name=\"{}\" kind=\"{}\"><ssc:{}{unit}/></ssd:Connector>\n",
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
            if c.suppress_unit_conversion {
                a.push_str(" suppressUnitConversion=\"true\"");
            }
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
    write_units(&mut s, "  ", "ssd", &connector_units(system));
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
    // the parameters go into one .ssv and the connectors' units into the SSD, where a unit's
    // name has one definition
    let connectors = system
        .connectors
        .iter()
        .chain(system.components.iter().flat_map(|c| &c.connectors));
    for units in [
        system
            .parameters
            .iter()
            .filter_map(|p| p.unit.as_ref())
            .collect::<Vec<_>>(),
        connectors.filter_map(|k| k.unit.as_ref()).collect(),
    ] {
        for (i, u) in units.iter().enumerate() {
            if let Some(o) = units[..i]
                .iter()
                .find(|o| o.name == u.name && o.definition != u.definition)
            {
                return Err(err(format!(
                    "unit `{}` has two definitions (from {} and {})",
                    u.name, o.file, u.file
                )));
            }
        }
    }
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
            unit: None,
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
                            unit: None,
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
                    suppress_unit_conversion: false,
                },
                Connection {
                    start: Endpoint::parse("b.y"),
                    end: Endpoint::parse("a.u"),
                    factor: 1.0,
                    offset: 0.0,
                    suppress_unit_conversion: false,
                },
                Connection {
                    start: Endpoint::parse("a.y"),
                    end: Endpoint::parse("y"),
                    factor: 1.0,
                    offset: 0.0,
                    suppress_unit_conversion: false,
                },
            ],
            parameters: vec![
                Parameter {
                    target: Endpoint::parse("a.k"),
                    value: Value::Real(0.1),
                    unit: None,
                },
                Parameter {
                    target: Endpoint::parse("b.file"),
                    value: Value::String("a<&>\"b".into()),
                    unit: None,
                },
                Parameter {
                    target: Endpoint::parse("b.on"),
                    value: Value::Boolean(true),
                    unit: None,
                },
                Parameter {
                    target: Endpoint::parse("b.n"),
                    value: Value::Integer(-3),
                    unit: None,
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

    /// The loop's SSD with `body` inside its connection b.y -> a.u.
    fn loop_ssd_with(body: &str) -> String {
        let plain = r#"<ssd:Connection startElement="b" startConnector="y" endElement="a" endConnector="u"/>"#;
        let ssd = write_ssd(&loop_system(), None);
        assert!(ssd.contains(plain), "{ssd}");
        ssd.replace(
            plain,
            &plain.replace("/>", &format!(">{body}</ssd:Connection>")),
        )
    }

    /// SSP 1.0 gives a connection one of four transformations; we implement the linear one.
    /// The others, read past, would pass the values unmapped: refused naming the connection
    /// and the element.
    #[test]
    fn transformations_we_do_not_implement_are_refused_naming_the_connection() {
        let parse = |body: &str| parse_ssd(&loop_ssd_with(body), |_| Err("no files".into()));
        for (body, element) in [
            (
                r#"<ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/></ssc:BooleanMappingTransformation>"#,
                "ssc:BooleanMappingTransformation",
            ),
            (
                r#"<ssc:IntegerMappingTransformation><ssc:MapEntry source="1" target="2"/></ssc:IntegerMappingTransformation>"#,
                "ssc:IntegerMappingTransformation",
            ),
            (
                r#"<ssc:EnumerationMappingTransformation><ssc:MapEntry source="a" target="b"/></ssc:EnumerationMappingTransformation>"#,
                "ssc:EnumerationMappingTransformation",
            ),
            (r#"<ssd:SomethingNew/>"#, "ssd:SomethingNew"),
        ] {
            let e = parse(body).unwrap_err();
            assert!(
                e.contains(&format!(
                    "connection b.y -> a.u: <{element}> is not supported"
                )),
                "{e}"
            );
        }
        let e = parse(
            r#"<ssc:LinearTransformation factor="2"/><ssc:LinearTransformation factor="3"/>"#,
        )
        .unwrap_err();
        assert!(
            e.contains("connection b.y -> a.u: two <ssc:LinearTransformation>"),
            "{e}"
        );
        // geometry and annotations change no value; a linear transformation is read
        let sys = parse(
            r#"<ssc:LinearTransformation factor="2" offset="1"/><ssd:ConnectionGeometry pointsX="1" pointsY="2"/><ssd:Annotations/>"#,
        )
        .unwrap();
        let c = &sys.connections[1];
        assert_eq!((c.factor, c.offset), (2.0, 1.0));
    }

    /// A component with a K parameter `t`, a relative K parameter `dt` (a temperature
    /// difference), a parameter `time` in s, one without unit (`k`) and one whose unit has no
    /// BaseUnit (`l`).
    fn units_md() -> ModelDescription {
        ModelDescription::parse(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{1}">
  <CoSimulation modelIdentifier="M"/>
  <UnitDefinitions>
    <Unit name="K"><BaseUnit K="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="label"/>
  </UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="t" valueReference="0" causality="parameter" variability="fixed"><Real unit="K" start="300"/></ScalarVariable>
    <ScalarVariable name="dt" valueReference="1" causality="parameter" variability="fixed"><Real unit="K" relativeQuantity="true" start="1"/></ScalarVariable>
    <ScalarVariable name="time" valueReference="2" causality="parameter" variability="fixed"><Real unit="s" start="1"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="3" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="l" valueReference="4" causality="parameter" variability="fixed"><Real unit="label" start="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>"#,
        )
        .unwrap()
    }

    /// An SSD of one component `c` whose bindings are `inline` (an ssv:Parameters body) and
    /// the file `resources/c.ssv`, with `ssd_units` (ssc:Unit elements) in ssd:Units.
    fn ssd_with_units(inline: &str, ssd_units: &str) -> String {
        format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="{NS_SSD}" xmlns:ssc="{NS_SSC}" xmlns:ssv="{NS_SSV}" version="1.0" name="U">
  <ssd:System name="U">
    <ssd:Elements>
      <ssd:Component name="c" source="resources/c.fmu">
        <ssd:ParameterBindings>
          <ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="inline">{inline}</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>
          <ssd:ParameterBinding source="resources/c.ssv"/>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:Units>{ssd_units}</ssd:Units>
</ssd:SystemStructureDescription>"#
        )
    }

    const DEGC: &str = r#"<ssc:Unit name="degC"><ssc:BaseUnit K="1" offset="273.15"/></ssc:Unit>"#;
    const PA: &str = r#"<ssc:Unit name="Pa"><ssc:BaseUnit kg="1" m="-1" s="-2"/></ssc:Unit>"#;
    const MIN: &str = r#"<ssc:Unit name="min"><ssc:BaseUnit s="1" factor="60"/></ssc:Unit>"#;

    fn real(name: &str, value: &str, unit: &str) -> String {
        format!(
            r#"<ssv:Parameter name="{name}"><ssv:Real value="{value}" unit="{unit}"/></ssv:Parameter>"#
        )
    }

    /// The component's bindings in its variables' units.
    fn converted(ssd: &str, ssv: &str) -> Result<Vec<(String, f64)>, String> {
        let sys = parse_ssd(ssd, |src| {
            assert_eq!(src, "resources/c.ssv");
            Ok(ssv.to_string())
        })?;
        let md = units_md();
        let ps = sys.parameters_in_variable_units(|c| (c == "c").then_some(&md))?;
        Ok(ps
            .into_iter()
            .map(|p| match p.value {
                Value::Real(v) => (p.target.connector, v),
                other => panic!("{other:?}"),
            })
            .collect())
    }

    fn ssv_of(body: &str, units: &str) -> String {
        format!(
            r#"<ssv:ParameterSet xmlns:ssv="{NS_SSV}" xmlns:ssc="{NS_SSC}" version="1.0" name="c"><ssv:Parameters>{body}</ssv:Parameters><ssv:Units>{units}</ssv:Units></ssv:ParameterSet>"#
        )
    }

    /// SSP 1.0: ssv:Real's `unit` names an ssc:Unit of the enclosing file; the value is
    /// factor * v + offset in SI base units (the BaseUnit of FMI 2.0 §2.2.2), which go into the
    /// variable's unit. Hand values: 25 degC = 298.15 K, 0.5 min = 30 s, a difference of
    /// 10 degC = 10 K.
    #[test]
    fn a_binding_in_another_unit_is_converted_into_the_variables() {
        // `t` in a unit of the SSD's Units (the enclosing file of a set inline in it), `time` in
        // one of the inline set's own ssv:Units (which follow its ssv:Parameters)
        let inline = format!(
            "<ssv:Parameters>{}{}</ssv:Parameters><ssv:Units>{MIN}</ssv:Units>",
            real("t", "25", "degC"),
            real("time", "0.5", "min"),
        );
        let ssv = ssv_of(
            &[
                real("dt", "10", "degC"),
                // a binding without a unit is applied as it is
                r#"<ssv:Parameter name="k"><ssv:Real value="25"/></ssv:Parameter>"#.into(),
            ]
            .concat(),
            DEGC,
        );
        let got = converted(&ssd_with_units(&inline, DEGC), &ssv).unwrap();
        let want = [("t", 298.15), ("time", 30.0), ("dt", 10.0), ("k", 25.0)];
        assert_eq!(got.len(), want.len(), "{got:?}");
        for ((n, v), (wn, wv)) in got.iter().zip(want) {
            assert_eq!(n, wn);
            assert!((v - wv).abs() < 1e-9, "{n}: {v}, want {wv}");
        }
    }

    #[test]
    fn a_binding_in_a_unit_that_cannot_be_converted_is_refused_naming_both_units_and_the_file() {
        let empty = ssv_of("", "");
        let in_ssv = |body: String, units: &str| {
            converted(&ssd_with_units("", DEGC), &ssv_of(&body, units)).unwrap_err()
        };
        let inline = |body: String| {
            converted(
                &ssd_with_units(&format!("<ssv:Parameters>{body}</ssv:Parameters>"), PA),
                &empty,
            )
            .unwrap_err()
        };
        for (e, needles) in [
            // other dimensions: a pressure for a temperature
            (
                inline(real("t", "1e5", "Pa")),
                &[
                    "`c.t` = 100000 Pa in SystemStructure.ssd",
                    "`Pa` (kg.m-1.s-2)",
                    "`K` (K)",
                    "different dimensions",
                ][..],
            ),
            (
                in_ssv(real("time", "2", "degC"), DEGC),
                &[
                    "`c.time` = 2 degC in resources/c.ssv",
                    "`degC` (K)",
                    "`s` (s)",
                    "different dimensions",
                ],
            ),
            // not defined in the file: an .ssv's units are its own, the SSD's do not reach it
            (
                in_ssv(real("t", "25", "degC"), ""),
                &[
                    "`c.t` = 25 degC in resources/c.ssv",
                    "unit `degC` is not defined in the Units of resources/c.ssv",
                    "the variable's unit is `K`",
                ],
            ),
            (
                inline(real("t", "25", "degF")),
                &["unit `degF` is not defined in the Units of SystemStructure.ssd"],
            ),
            // nothing to compare with: no unit, a unit without BaseUnit, no such variable
            (
                in_ssv(real("k", "25", "degC"), DEGC),
                &[
                    "`c.k` = 25 degC",
                    "`k` has no unit",
                    "leave out the binding's unit",
                ],
            ),
            (
                in_ssv(real("l", "25", "degC"), DEGC),
                &["the unit `label` without a BaseUnit"],
            ),
            (
                in_ssv(real("nothing", "25", "degC"), DEGC),
                &["no variable `nothing`"],
            ),
        ] {
            for n in needles {
                assert!(e.contains(n), "`{n}` not in: {e}");
            }
        }
        // a malformed definition is refused where it is read
        let bad = r#"<ssc:Unit name="x"><ssc:BaseUnit K="one"/></ssc:Unit>"#;
        let e = parse_ssd(&ssd_with_units("", bad), |_| Ok(empty.clone())).unwrap_err();
        assert!(
            e.contains("SystemStructure.ssd: unit `x`: exponent K `one`"),
            "{e}"
        );
        let zero = r#"<ssc:Unit name="x"><ssc:BaseUnit factor="0"/></ssc:Unit>"#;
        let e = parse_ssd(&ssd_with_units("", ""), |_| Ok(ssv_of("", zero))).unwrap_err();
        assert!(e.contains("resources/c.ssv: unit `x`: factor `0`"), "{e}");
    }

    #[test]
    fn units_round_trip_through_the_ssv_and_one_name_with_two_definitions_is_not_written() {
        let degc = BaseUnit {
            k: Some(1),
            offset: Some(273.15),
            ..Default::default()
        };
        let mut sys = loop_system();
        sys.parameters[0].unit = Some(ValueUnit {
            name: "degC".into(),
            definition: Some(degc.clone()),
            file: "resources/Loop.ssv".into(),
        });
        let ssv = write_ssv("Loop", &sys.parameters);
        let back = parse_ssd(&write_ssd(&sys, Some("resources/Loop.ssv")), |_| {
            Ok(ssv.clone())
        })
        .unwrap();
        assert_eq!(back, sys);
        // two definitions of one name cannot go into one file
        let mut other = degc;
        other.offset = Some(0.0);
        sys.parameters[2] = Parameter {
            target: Endpoint::parse("a.T"),
            value: Value::Real(1.0),
            unit: Some(ValueUnit {
                name: "degC".into(),
                definition: Some(other),
                file: "resources/other.ssv".into(),
            }),
        };
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("two.ssp");
        let e = write(&out, &sys, &[]).unwrap_err().to_string();
        assert!(e.contains("unit `degC` has two definitions"), "{e}");
        assert!(!out.exists());
    }

    /// Two components' FMU: `y`, `u` without a unit, `tk` (out) in K, `tc` (in) in degC, `dk`
    /// (out) and `dc` (in) differences in K and degC, `l` (in) in a unit without BaseUnit,
    /// `p` (in) in bar.
    fn connection_md() -> ModelDescription {
        let v = |name: &str, vr: u32, causality: &str, real: &str| {
            format!(
                r#"<ScalarVariable name="{name}" valueReference="{vr}" causality="{causality}"><Real {real}/></ScalarVariable>"#
            )
        };
        let vars = [
            v("y", 0, "output", ""),
            v("u", 1, "input", r#"start="0""#),
            v("tk", 2, "output", r#"unit="K""#),
            v("tc", 3, "input", r#"unit="degC" start="0""#),
            v("dk", 4, "output", r#"unit="K" relativeQuantity="true""#),
            v(
                "dc",
                5,
                "input",
                r#"unit="degC" relativeQuantity="true" start="0""#,
            ),
            v("l", 6, "input", r#"unit="label" start="0""#),
            v("p", 7, "input", r#"unit="bar" start="0""#),
        ]
        .concat();
        ModelDescription::parse(&format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{{1}}">
  <CoSimulation modelIdentifier="M"/>
  <UnitDefinitions>
    <Unit name="K"><BaseUnit K="1"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
    <Unit name="bar"><BaseUnit kg="1" m="-1" s="-2" factor="100000"/></Unit>
    <Unit name="label"/>
  </UnitDefinitions>
  <ModelVariables>{vars}</ModelVariables>
  <ModelStructure><Outputs><Unknown index="1"/><Unknown index="3"/><Unknown index="5"/></Outputs></ModelStructure>
</fmiModelDescription>"#
        ))
        .unwrap()
    }

    const CONNECTION_UNITS: &str = r#"<ssc:Unit name="K"><ssc:BaseUnit K="1"/></ssc:Unit><ssc:Unit name="degC"><ssc:BaseUnit K="1" offset="273.15"/></ssc:Unit><ssc:Unit name="degF"><ssc:BaseUnit K="1" factor="0.5555555555555556" offset="255.3722222222222"/></ssc:Unit><ssc:Unit name="Pa"><ssc:BaseUnit kg="1" m="-1" s="-2"/></ssc:Unit><ssc:Unit name="mbar"><ssc:BaseUnit kg="1" m="-1" s="-2" factor="100"/></ssc:Unit>"#;

    /// The connection `a.{from}` -> `b.{to}` (connector units `from_unit`, `to_unit`: "" for
    /// none; `inner` inside the connection, `attrs` on it) in the units of its FMUs
    /// ([`connection_md`]), the SSD's Units [`CONNECTION_UNITS`].
    fn connected(
        from: (&str, &str),
        to: (&str, &str),
        attrs: &str,
        inner: &str,
    ) -> Result<Connection, String> {
        let connector = |name: &str, kind: &str, unit: &str| {
            let unit = if unit.is_empty() {
                String::new()
            } else {
                format!(r#" unit="{unit}""#)
            };
            format!(
                r#"<ssd:Connectors><ssd:Connector name="{name}" kind="{kind}"><ssc:Real{unit}/></ssd:Connector></ssd:Connectors>"#
            )
        };
        let ssd = format!(
            r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="{NS_SSD}" xmlns:ssc="{NS_SSC}" version="1.0" name="C">
  <ssd:System name="C">
    <ssd:Elements>
      <ssd:Component name="a" source="resources/m.fmu">{}</ssd:Component>
      <ssd:Component name="b" source="resources/m.fmu">{}</ssd:Component>
    </ssd:Elements>
    <ssd:Connections><ssd:Connection startElement="a" startConnector="{}" endElement="b" endConnector="{}"{attrs}>{inner}</ssd:Connection></ssd:Connections>
  </ssd:System>
  <ssd:Units>{CONNECTION_UNITS}</ssd:Units>
</ssd:SystemStructureDescription>"#,
            connector(from.0, "output", from.1),
            connector(to.0, "input", to.1),
            from.0,
            to.0,
        );
        let sys = parse_ssd(&ssd, |_| Err("no files".into()))?;
        sys.check()?;
        let md = connection_md();
        let mut cs = sys.connections_in_variable_units(|_| Some(&md))?;
        Ok(cs.remove(0))
    }

    /// SSP 1.0: the ends' units are converted first, through SI base units (FMI 2.0 §2.2.2:
    /// SI = factor * v + offset), then the LinearTransformation acts on the value in the end's
    /// unit. Hand values: x K = x - 273.15 degC; x degC = x + 273.15 K, so with factor 2 and
    /// offset 1 the connection is 2 x + 547.3; x degF = (x + 459.67) 5/9 K; 1 mbar = 0.001 bar;
    /// a difference of x K is x degC.
    #[test]
    fn a_connection_between_units_converts_then_transforms() {
        let lin =
            |f: f64, o: f64| format!(r#"<ssc:LinearTransformation factor="{f}" offset="{o}"/>"#);
        for (from, to, inner, want) in [
            // connectors' units over FMU variables without one
            (("y", "K"), ("u", "degC"), String::new(), (1.0, -273.15)),
            (("y", "degC"), ("u", "K"), lin(2.0, 1.0), (2.0, 547.3)),
            (
                ("y", "degF"),
                ("u", "K"),
                String::new(),
                (5.0 / 9.0, 459.67 * 5.0 / 9.0),
            ),
            // the FMU variable's unit where the connector gives none
            (("tk", ""), ("tc", ""), String::new(), (1.0, -273.15)),
            (("y", "mbar"), ("p", ""), lin(1.0, 2.0), (0.001, 2.0)),
            // a connector in its variable's unit
            (("tk", "K"), ("u", "degC"), String::new(), (1.0, -273.15)),
            // differences: no offsets
            (("dk", ""), ("dc", ""), String::new(), (1.0, 0.0)),
            // one unit is no conversion: the transformation only
            (("y", "K"), ("u", ""), lin(3.0, 4.0), (3.0, 4.0)),
            (("y", ""), ("tc", ""), String::new(), (1.0, 0.0)),
            // the same unit
            (("tk", ""), ("u", "K"), lin(3.0, 4.0), (3.0, 4.0)),
        ] {
            let c = connected(from, to, "", &inner).unwrap();
            assert!(
                (c.factor - want.0).abs() < 1e-12 && (c.offset - want.1).abs() < 1e-9,
                "{from:?} -> {to:?} {inner}: {} v + {}, want {want:?}",
                c.factor,
                c.offset
            );
        }
        // suppressUnitConversion="true": the values as they are, through the transformation
        for attrs in [
            r#" suppressUnitConversion="true""#,
            r#" suppressUnitConversion="1""#,
        ] {
            for to in [("u", "degC"), ("u", "Pa")] {
                let c = connected(("y", "K"), to, attrs, &lin(0.5, 0.0)).unwrap();
                assert_eq!((c.factor, c.offset), (0.5, 0.0), "{to:?}");
                assert!(c.suppress_unit_conversion);
            }
        }
        let c = connected(
            ("y", "K"),
            ("u", "degC"),
            r#" suppressUnitConversion="false""#,
            "",
        )
        .unwrap();
        assert_eq!((c.factor, c.offset), (1.0, -273.15));
    }

    #[test]
    fn a_connection_between_units_that_cannot_be_converted_is_refused_naming_both_ends() {
        for (from, to, attrs, needles) in [
            (
                ("y", "K"),
                ("u", "Pa"),
                "",
                &[
                    "connection a.y -> b.u: `a.y` is in `K` and `b.u` in `Pa`",
                    "units of different dimensions (K and kg.m-1.s-2)",
                    "suppressUnitConversion=\"true\"",
                ][..],
            ),
            (
                ("tk", ""),
                ("p", ""),
                "",
                &["`a.tk` is in `K` and `b.p` in `bar`", "(K and kg.m-1.s-2)"],
            ),
            // a unit the SSD does not define
            (
                ("y", "degR"),
                ("u", "K"),
                "",
                &[
                    "connection a.y -> b.u: the connector `a.y`'s unit `degR` is not defined in \
                   the Units of SystemStructure.ssd",
                ],
            ),
            // a connector that says another unit than its variable
            (
                ("tk", "degC"),
                ("u", "K"),
                "",
                &["the connector `a.tk` is in `degC` and its FMU variable in `K`"],
            ),
            (
                ("y", "K"),
                ("l", "degC"),
                "",
                &["the connector `b.l` is in `degC` and its FMU variable in `label`"],
            ),
            // nothing to convert by
            (
                ("tk", ""),
                ("l", ""),
                "",
                &[
                    "`a.tk` is in `K` and `b.l` in `label`",
                    "`label` of `b.l` has no BaseUnit",
                ],
            ),
            // a difference for a temperature
            (
                ("dk", ""),
                ("tc", ""),
                "",
                &["`a.dk` is a relativeQuantity (a difference) and `b.tc` is not"],
            ),
            (
                ("y", "K"),
                ("u", "degC"),
                r#" suppressUnitConversion="yes""#,
                &["suppressUnitConversion `yes` is not a boolean"],
            ),
        ] {
            let e = connected(from, to, attrs, "").unwrap_err();
            for n in needles {
                assert!(e.contains(n), "`{n}` not in: {e}");
            }
        }
        // a connector's unit the SSD does not define is refused under suppressUnitConversion
        // too: the file is wrong
        let e = connected(
            ("y", "degR"),
            ("u", "K"),
            r#" suppressUnitConversion="true""#,
            "",
        )
        .unwrap_err();
        assert!(e.contains("`degR` is not defined"), "{e}");
    }

    /// Connector units (with their definitions in ssd:Units) and suppressUnitConversion are
    /// written and read back as they were, in the SSD and the package; a unit name with two
    /// definitions is not written.
    #[test]
    fn connector_units_and_suppress_unit_conversion_round_trip() {
        let unit = |name: &str, k: i32, offset: Option<f64>| ValueUnit {
            name: name.into(),
            definition: Some(BaseUnit {
                k: Some(k),
                offset,
                ..Default::default()
            }),
            file: SSD_FILE.into(),
        };
        let mut sys = loop_system();
        sys.components[0].connectors[1].unit = Some(unit("K", 1, None));
        sys.components[1].connectors[0].unit = Some(unit("degC", 1, Some(273.15)));
        sys.connectors[1].unit = Some(unit("K", 1, None));
        sys.connections[1].suppress_unit_conversion = true;
        // a unit the file does not define keeps its name
        sys.components[1].connectors[1].unit = Some(ValueUnit {
            name: "degR".into(),
            definition: None,
            file: SSD_FILE.into(),
        });
        let ssd = write_ssd(&sys, None);
        assert!(ssd.contains(r#"<ssc:Real unit="degC"/>"#), "{ssd}");
        assert!(ssd.contains(r#"suppressUnitConversion="true""#), "{ssd}");
        assert_eq!(ssd.matches("<ssc:Unit name=").count(), 2, "{ssd}");
        let back = parse_ssd(&ssd, |_| Err("no files".into())).unwrap();
        assert_eq!(back, sys);
        // the package
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("A.fmu"), dir.path().join("B.fmu"));
        std::fs::write(&a, b"a").unwrap();
        std::fs::write(&b, b"b").unwrap();
        let out = dir.path().join("units.ssp");
        write(&out, &sys, &[a.clone(), b.clone()]).unwrap();
        assert_eq!(Ssp::open(&out).unwrap().system, sys);
        // one name, two definitions
        sys.components[1].connectors[1].unit = Some(unit("K", 2, None));
        let two = dir.path().join("two.ssp");
        let e = write(&two, &sys, &[a, b]).unwrap_err().to_string();
        assert!(e.contains("unit `K` has two definitions"), "{e}");
        assert!(!two.exists());
        // a system without units is written as before: no ssd:Units, no attribute
        let plain = write_ssd(&loop_system(), None);
        assert!(!plain.contains("Units") && !plain.contains("suppressUnitConversion"));
    }
}
