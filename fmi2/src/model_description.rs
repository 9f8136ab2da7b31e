//! The FMI 2.0 `modelDescription.xml`, read and written with serde + quick-xml.
//!
//! serde derive keeps the XML schema in one declarative place, and quick-xml's serde support
//! handles attributes (`@name`) and the type-element choice (`$value`) without a DOM. Optional
//! attributes stay `Option` so a file round-trips as written; the standard's defaults are applied
//! by accessor methods ([`ScalarVariable::causality`], [`ScalarVariable::initial`], ...). Fields
//! are declared in XSD sequence order, so serialization writes the order the schema requires.
//! [`ModelDescription::check`] enforces the rules fmpy's validator does not.

use serde::{Deserialize, Serialize};
use std::collections::{BTreeSet, HashMap, HashSet};
use std::fmt;

/// A parse or rule error in a modelDescription.
#[derive(Debug, Clone, PartialEq)]
pub struct Error(pub String);

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename = "fmiModelDescription")]
pub struct ModelDescription {
    #[serde(rename = "@fmiVersion")]
    pub fmi_version: String,
    #[serde(rename = "@modelName")]
    pub model_name: String,
    #[serde(rename = "@guid")]
    pub guid: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(rename = "@author", default, skip_serializing_if = "Option::is_none")]
    pub author: Option<String>,
    #[serde(rename = "@version", default, skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    #[serde(
        rename = "@copyright",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub copyright: Option<String>,
    #[serde(rename = "@license", default, skip_serializing_if = "Option::is_none")]
    pub license: Option<String>,
    #[serde(
        rename = "@generationTool",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub generation_tool: Option<String>,
    #[serde(
        rename = "@generationDateAndTime",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub generation_date_and_time: Option<String>,
    #[serde(
        rename = "@variableNamingConvention",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub variable_naming_convention: Option<String>,
    #[serde(
        rename = "@numberOfEventIndicators",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub number_of_event_indicators: Option<u32>,
    #[serde(
        rename = "ModelExchange",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub model_exchange: Option<ModelExchange>,
    #[serde(
        rename = "CoSimulation",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub co_simulation: Option<CoSimulation>,
    #[serde(
        rename = "UnitDefinitions",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub unit_definitions: Option<UnitDefinitions>,
    #[serde(
        rename = "TypeDefinitions",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub type_definitions: Option<TypeDefinitions>,
    #[serde(
        rename = "LogCategories",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub log_categories: Option<LogCategories>,
    #[serde(
        rename = "DefaultExperiment",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub default_experiment: Option<DefaultExperiment>,
    #[serde(rename = "ModelVariables")]
    pub model_variables: ModelVariables,
    #[serde(rename = "ModelStructure")]
    pub model_structure: ModelStructure,
}

/// Only the identifier is kept: this project builds co-simulation FMUs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelExchange {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CoSimulation {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    #[serde(
        rename = "@needsExecutionTool",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub needs_execution_tool: Option<bool>,
    #[serde(
        rename = "@canHandleVariableCommunicationStepSize",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_handle_variable_communication_step_size: Option<bool>,
    #[serde(
        rename = "@canInterpolateInputs",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_interpolate_inputs: Option<bool>,
    #[serde(
        rename = "@maxOutputDerivativeOrder",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub max_output_derivative_order: Option<u32>,
    #[serde(
        rename = "@canRunAsynchronuously",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_run_asynchronuously: Option<bool>,
    #[serde(
        rename = "@canBeInstantiatedOnlyOncePerProcess",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_be_instantiated_only_once_per_process: Option<bool>,
    #[serde(
        rename = "@canNotUseMemoryManagementFunctions",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_not_use_memory_management_functions: Option<bool>,
    #[serde(
        rename = "@canGetAndSetFMUstate",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_get_and_set_fmu_state: Option<bool>,
    #[serde(
        rename = "@canSerializeFMUstate",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_serialize_fmu_state: Option<bool>,
    #[serde(
        rename = "@providesDirectionalDerivative",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub provides_directional_derivative: Option<bool>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnitDefinitions {
    #[serde(rename = "Unit", default)]
    pub units: Vec<Unit>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unit {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "BaseUnit", default, skip_serializing_if = "Option::is_none")]
    pub base_unit: Option<BaseUnit>,
    #[serde(rename = "DisplayUnit", default, skip_serializing_if = "Vec::is_empty")]
    pub display_units: Vec<DisplayUnit>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BaseUnit {
    #[serde(rename = "@kg", default, skip_serializing_if = "Option::is_none")]
    pub kg: Option<i32>,
    #[serde(rename = "@m", default, skip_serializing_if = "Option::is_none")]
    pub m: Option<i32>,
    #[serde(rename = "@s", default, skip_serializing_if = "Option::is_none")]
    pub s: Option<i32>,
    #[serde(rename = "@A", default, skip_serializing_if = "Option::is_none")]
    pub a: Option<i32>,
    #[serde(rename = "@K", default, skip_serializing_if = "Option::is_none")]
    pub k: Option<i32>,
    #[serde(rename = "@mol", default, skip_serializing_if = "Option::is_none")]
    pub mol: Option<i32>,
    #[serde(rename = "@cd", default, skip_serializing_if = "Option::is_none")]
    pub cd: Option<i32>,
    #[serde(rename = "@rad", default, skip_serializing_if = "Option::is_none")]
    pub rad: Option<i32>,
    #[serde(rename = "@factor", default, skip_serializing_if = "Option::is_none")]
    pub factor: Option<f64>,
    #[serde(rename = "@offset", default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
}

impl BaseUnit {
    /// The exponents of kg, m, s, A, K, mol, cd and rad, in that order (an absent one is 0).
    pub fn exponents(&self) -> [i32; 8] {
        [
            self.kg, self.m, self.s, self.a, self.k, self.mol, self.cd, self.rad,
        ]
        .map(|e| e.unwrap_or(0))
    }

    /// A value in this unit in SI base units: `factor * value + offset` (FMI 2.0 §2.2.2; factor
    /// 1 and offset 0 when absent). A `relative` quantity (a difference, `relativeQuantity`)
    /// takes no offset: 10 degC of difference are 10 K.
    pub fn to_base(&self, value: f64, relative: bool) -> f64 {
        let offset = if relative {
            0.0
        } else {
            self.offset.unwrap_or(0.0)
        };
        self.factor.unwrap_or(1.0) * value + offset
    }

    /// The inverse of [`BaseUnit::to_base`]: a value in SI base units in this unit.
    pub fn from_base(&self, value: f64, relative: bool) -> f64 {
        let offset = if relative {
            0.0
        } else {
            self.offset.unwrap_or(0.0)
        };
        (value - offset) / self.factor.unwrap_or(1.0)
    }

    /// The exponents as a product, e.g. `kg.m-1.s-2`, or `1` for a dimensionless unit.
    pub fn dimension(&self) -> String {
        const NAMES: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];
        let parts: Vec<String> = NAMES
            .iter()
            .zip(self.exponents())
            .filter(|(_, e)| *e != 0)
            .map(|(n, e)| {
                if e == 1 {
                    n.to_string()
                } else {
                    format!("{n}{e}")
                }
            })
            .collect();
        if parts.is_empty() {
            "1".into()
        } else {
            parts.join(".")
        }
    }
}

/// The unit of a Real variable, as [`ModelDescription::unit_of`] resolves it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VariableUnit<'a> {
    pub name: &'a str,
    /// Its BaseUnit in UnitDefinitions; None when UnitDefinitions has no such unit or gives it
    /// no BaseUnit.
    pub base_unit: Option<&'a BaseUnit>,
    /// `relativeQuantity` (a difference, whose conversions take no offset).
    pub relative_quantity: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DisplayUnit {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@factor", default, skip_serializing_if = "Option::is_none")]
    pub factor: Option<f64>,
    #[serde(rename = "@offset", default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TypeDefinitions {
    #[serde(rename = "SimpleType", default)]
    pub simple_types: Vec<SimpleType>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimpleType {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(rename = "$value")]
    pub kind: VariableType,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogCategories {
    #[serde(rename = "Category", default)]
    pub categories: Vec<Category>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Category {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct DefaultExperiment {
    #[serde(
        rename = "@startTime",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub start_time: Option<f64>,
    #[serde(rename = "@stopTime", default, skip_serializing_if = "Option::is_none")]
    pub stop_time: Option<f64>,
    #[serde(
        rename = "@tolerance",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub tolerance: Option<f64>,
    #[serde(rename = "@stepSize", default, skip_serializing_if = "Option::is_none")]
    pub step_size: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelVariables {
    #[serde(rename = "ScalarVariable", default)]
    pub variables: Vec<ScalarVariable>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScalarVariable {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@valueReference")]
    pub value_reference: u32,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
    #[serde(
        rename = "@causality",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub causality: Option<Causality>,
    #[serde(
        rename = "@variability",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub variability: Option<Variability>,
    #[serde(rename = "@initial", default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<Initial>,
    #[serde(
        rename = "@canHandleMultipleSetPerTimeInstant",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub can_handle_multiple_set_per_time_instant: Option<bool>,
    #[serde(rename = "$value")]
    pub kind: VariableType,
    /// Tool-specific `<Annotations>`: accepted on read so third-party FMUs parse, not written.
    #[serde(rename = "Annotations", default, skip_serializing)]
    pub annotations: Option<serde::de::IgnoredAny>,
}

/// The one type element of a ScalarVariable (or SimpleType).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum VariableType {
    Real(RealAttributes),
    Integer(IntegerAttributes),
    Boolean(BooleanAttributes),
    String(StringAttributes),
    Enumeration(EnumerationAttributes),
}

/// The base type of a variable, as the FMI get/set functions see it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum BaseType {
    Real,
    /// Integer and Enumeration (both go through fmi2Get/SetInteger).
    Integer,
    Boolean,
    String,
}

impl fmt::Display for BaseType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            BaseType::Real => "Real",
            BaseType::Integer => "Integer",
            BaseType::Boolean => "Boolean",
            BaseType::String => "String",
        })
    }
}

impl VariableType {
    pub fn base_type(&self) -> BaseType {
        match self {
            VariableType::Real(_) => BaseType::Real,
            VariableType::Integer(_) | VariableType::Enumeration(_) => BaseType::Integer,
            VariableType::Boolean(_) => BaseType::Boolean,
            VariableType::String(_) => BaseType::String,
        }
    }

    /// Whether a `start` attribute is present.
    pub fn has_start(&self) -> bool {
        match self {
            VariableType::Real(a) => a.start.is_some(),
            VariableType::Integer(a) => a.start.is_some(),
            VariableType::Boolean(a) => a.start.is_some(),
            VariableType::String(a) => a.start.is_some(),
            VariableType::Enumeration(a) => a.start.is_some(),
        }
    }

    pub fn unit(&self) -> Option<&str> {
        match self {
            VariableType::Real(a) => a.unit.as_deref(),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RealAttributes {
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "@unit", default, skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    #[serde(
        rename = "@displayUnit",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub display_unit: Option<String>,
    #[serde(
        rename = "@relativeQuantity",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub relative_quantity: Option<bool>,
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    #[serde(rename = "@nominal", default, skip_serializing_if = "Option::is_none")]
    pub nominal: Option<f64>,
    #[serde(
        rename = "@unbounded",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub unbounded: Option<bool>,
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
    #[serde(
        rename = "@derivative",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub derivative: Option<u32>,
    #[serde(rename = "@reinit", default, skip_serializing_if = "Option::is_none")]
    pub reinit: Option<bool>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct IntegerAttributes {
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<i32>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct BooleanAttributes {
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<bool>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StringAttributes {
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EnumerationAttributes {
    #[serde(
        rename = "@declaredType",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub declared_type: Option<String>,
    #[serde(rename = "@quantity", default, skip_serializing_if = "Option::is_none")]
    pub quantity: Option<String>,
    #[serde(rename = "@min", default, skip_serializing_if = "Option::is_none")]
    pub min: Option<i32>,
    #[serde(rename = "@max", default, skip_serializing_if = "Option::is_none")]
    pub max: Option<i32>,
    #[serde(rename = "@start", default, skip_serializing_if = "Option::is_none")]
    pub start: Option<i32>,
    #[serde(rename = "Item", default, skip_serializing_if = "Vec::is_empty")]
    pub items: Vec<EnumerationItem>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnumerationItem {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@value")]
    pub value: i32,
    #[serde(
        rename = "@description",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub description: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ModelStructure {
    #[serde(rename = "Outputs", default, skip_serializing_if = "Option::is_none")]
    pub outputs: Option<UnknownList>,
    #[serde(
        rename = "Derivatives",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub derivatives: Option<UnknownList>,
    #[serde(
        rename = "InitialUnknowns",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub initial_unknowns: Option<UnknownList>,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct UnknownList {
    #[serde(rename = "Unknown", default)]
    pub unknowns: Vec<Unknown>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unknown {
    /// 1-based position in ModelVariables.
    #[serde(rename = "@index")]
    pub index: u32,
    /// Space-separated 1-based indices; absent = depends on all knowns, "" = on none.
    #[serde(
        rename = "@dependencies",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub dependencies: Option<String>,
    #[serde(
        rename = "@dependenciesKind",
        default,
        skip_serializing_if = "Option::is_none"
    )]
    pub dependencies_kind: Option<String>,
}

impl Unknown {
    /// The parsed dependency list: `Ok(None)` means "depends on all knowns".
    pub fn dependency_indices(&self) -> Result<Option<Vec<u32>>, Error> {
        match &self.dependencies {
            None => Ok(None),
            Some(s) => s
                .split_ascii_whitespace()
                .map(|t| {
                    t.parse::<u32>().map_err(|_| {
                        Error(format!(
                            "Unknown index {}: dependency '{t}' is not an index",
                            self.index
                        ))
                    })
                })
                .collect::<Result<Vec<_>, _>>()
                .map(Some),
        }
    }
}

impl ScalarVariable {
    pub fn causality(&self) -> Causality {
        self.causality.unwrap_or(Causality::Local)
    }

    pub fn variability(&self) -> Variability {
        self.variability.unwrap_or(Variability::Continuous)
    }

    /// `initial` as written, or the standard's default for the causality/variability pair
    /// (`None` where `initial` is not allowed: inputs and the independent variable).
    pub fn initial(&self) -> Option<Initial> {
        self.initial
            .or_else(|| default_initial(self.causality(), self.variability()))
    }

    pub fn base_type(&self) -> BaseType {
        self.kind.base_type()
    }
}

/// The default `initial` of FMI 2.0 table 2_2 "ScalarVariable", or `None` where it must be absent.
pub fn default_initial(c: Causality, v: Variability) -> Option<Initial> {
    use Causality as C;
    use Variability as V;
    match (c, v) {
        (C::Parameter, V::Fixed | V::Tunable) => Some(Initial::Exact),
        (C::CalculatedParameter, V::Fixed | V::Tunable) => Some(Initial::Calculated),
        (C::Local, V::Fixed | V::Tunable) => Some(Initial::Calculated),
        (C::Output | C::Local, V::Constant) => Some(Initial::Exact),
        (C::Output | C::Local, V::Discrete | V::Continuous) => Some(Initial::Calculated),
        _ => None,
    }
}

/// The `initial` values the standard allows for a causality/variability pair; empty where the
/// pair itself is illegal (or, for inputs and the independent variable, `initial` must be absent).
fn allowed_initials(c: Causality, v: Variability) -> Option<&'static [Initial]> {
    use Causality as C;
    use Initial as I;
    use Variability as V;
    match (c, v) {
        (C::Output | C::Local, V::Constant) => Some(&[I::Exact]),
        (C::Parameter, V::Fixed | V::Tunable) => Some(&[I::Exact]),
        (C::CalculatedParameter | C::Local, V::Fixed | V::Tunable) => {
            Some(&[I::Calculated, I::Approx])
        }
        (C::Output | C::Local, V::Discrete | V::Continuous) => {
            Some(&[I::Calculated, I::Exact, I::Approx])
        }
        (C::Input, V::Discrete | V::Continuous) | (C::Independent, V::Continuous) => Some(&[]),
        _ => None,
    }
}

impl ModelDescription {
    /// Parse modelDescription.xml text. Structural errors only; see [`Self::check`] for rules.
    pub fn parse(xml: &str) -> Result<Self, Error> {
        quick_xml::de::from_str(xml)
            .map_err(|e| Error(format!("malformed modelDescription.xml: {e}")))
    }

    /// Write the XML (UTF-8 declaration, XSD element order, 2-space indentation).
    pub fn to_xml(&self) -> Result<String, Error> {
        let mut body = String::new();
        let mut ser = quick_xml::se::Serializer::new(&mut body);
        ser.indent(' ', 2);
        self.serialize(ser)
            .map_err(|e| Error(format!("cannot write modelDescription.xml: {e}")))?;
        Ok(format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{body}\n"
        ))
    }

    pub fn model_identifier(&self) -> Option<&str> {
        self.co_simulation
            .as_ref()
            .map(|c| c.model_identifier.as_str())
    }

    pub fn variables(&self) -> &[ScalarVariable] {
        &self.model_variables.variables
    }

    /// The variable with this name.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.variables().iter().find(|v| v.name == name)
    }

    /// The variable at a 1-based ModelStructure index.
    pub fn variable_at(&self, index: u32) -> Option<&ScalarVariable> {
        (index as usize)
            .checked_sub(1)
            .and_then(|i| self.variables().get(i))
    }

    /// The unit of a Real variable: its own `unit` attribute, else its declaredType's (FMI 2.0
    /// §2.2.7: a type's attributes are defaults that the variable's own override), with that unit's BaseUnit from
    /// UnitDefinitions and `relativeQuantity` resolved the same way (default false). None for a
    /// variable of another type or without a unit.
    pub fn unit_of<'a>(&'a self, v: &'a ScalarVariable) -> Option<VariableUnit<'a>> {
        let VariableType::Real(own) = &v.kind else {
            return None;
        };
        let ty = own.declared_type.as_deref().and_then(|t| {
            self.type_definitions
                .as_ref()?
                .simple_types
                .iter()
                .find(|s| s.name == t)
                .and_then(|s| match &s.kind {
                    VariableType::Real(a) => Some(a),
                    _ => None,
                })
        });
        let name = own
            .unit
            .as_deref()
            .or_else(|| ty.and_then(|t| t.unit.as_deref()))?;
        let base_unit = self
            .unit_definitions
            .as_ref()
            .and_then(|u| u.units.iter().find(|u| u.name == name))
            .and_then(|u| u.base_unit.as_ref());
        let relative_quantity = own
            .relative_quantity
            .or_else(|| ty.and_then(|t| t.relative_quantity))
            .unwrap_or(false);
        Some(VariableUnit {
            name,
            base_unit,
            relative_quantity,
        })
    }

    pub fn log_category_names(&self) -> Vec<&str> {
        self.log_categories
            .as_ref()
            .map(|l| l.categories.iter().map(|c| c.name.as_str()).collect())
            .unwrap_or_default()
    }

    fn flag(&self, f: impl Fn(&CoSimulation) -> Option<bool>) -> bool {
        self.co_simulation.as_ref().and_then(f).unwrap_or(false)
    }

    pub fn can_get_and_set_fmu_state(&self) -> bool {
        self.flag(|c| c.can_get_and_set_fmu_state)
    }

    pub fn can_serialize_fmu_state(&self) -> bool {
        self.flag(|c| c.can_serialize_fmu_state)
    }

    pub fn can_handle_variable_communication_step_size(&self) -> bool {
        self.flag(|c| c.can_handle_variable_communication_step_size)
    }

    /// The 1-based indices that must form InitialUnknowns, sorted (CS: no Derivatives unless
    /// listed): outputs with initial approx/calculated, calculated parameters, and listed
    /// derivatives (and their states) with initial approx/calculated.
    pub fn required_initial_unknowns(&self) -> BTreeSet<u32> {
        let vars = self.variables();
        let mut set = BTreeSet::new();
        let not_exact = |v: &ScalarVariable| {
            matches!(
                v.initial(),
                Some(Initial::Approx) | Some(Initial::Calculated)
            )
        };
        for (i, v) in vars.iter().enumerate() {
            let idx = i as u32 + 1;
            if (v.causality() == Causality::Output && not_exact(v))
                || v.causality() == Causality::CalculatedParameter
            {
                set.insert(idx);
            }
        }
        if let Some(ders) = &self.model_structure.derivatives {
            for d in &ders.unknowns {
                if let Some(dv) = self.variable_at(d.index) {
                    if not_exact(dv) {
                        set.insert(d.index);
                    }
                    if let VariableType::Real(RealAttributes {
                        derivative: Some(s),
                        ..
                    }) = &dv.kind
                        && let Some(sv) = self.variable_at(*s)
                        && not_exact(sv)
                    {
                        set.insert(*s);
                    }
                }
            }
        }
        set
    }

    /// The rules of FMI 2.0 that fmpy's validator does not enforce (and a few it does, so that a
    /// build fails before packaging). Returns every problem found, one line each.
    pub fn check(&self) -> Result<(), Vec<String>> {
        let mut p: Vec<String> = Vec::new();
        if self.fmi_version != "2.0" {
            p.push(format!(
                "fmiVersion is \"{}\"; it must be exactly \"2.0\" for every FMI 2.0.x FMU",
                self.fmi_version
            ));
        }
        if self.guid.trim().is_empty() {
            p.push("guid is empty".into());
        }
        match &self.co_simulation {
            None => p.push("no CoSimulation element".into()),
            Some(cs) => {
                if !is_c_identifier(&cs.model_identifier) {
                    p.push(format!(
                        "modelIdentifier \"{}\" is not a C identifier",
                        cs.model_identifier
                    ));
                }
                if cs.can_serialize_fmu_state == Some(true)
                    && cs.can_get_and_set_fmu_state != Some(true)
                {
                    p.push(
                        "canSerializeFMUstate=\"true\" requires canGetAndSetFMUstate=\"true\""
                            .into(),
                    );
                }
            }
        }
        if let Some(me) = &self.model_exchange
            && !is_c_identifier(&me.model_identifier)
        {
            p.push(format!(
                "ModelExchange modelIdentifier \"{}\" is not a C identifier",
                me.model_identifier
            ));
        }
        for (list, what) in [
            (
                self.unit_definitions.as_ref().map(|u| u.units.len()),
                "UnitDefinitions",
            ),
            (
                self.type_definitions.as_ref().map(|u| u.simple_types.len()),
                "TypeDefinitions",
            ),
            (
                self.log_categories.as_ref().map(|u| u.categories.len()),
                "LogCategories",
            ),
            (
                self.model_structure
                    .outputs
                    .as_ref()
                    .map(|u| u.unknowns.len()),
                "Outputs",
            ),
            (
                self.model_structure
                    .derivatives
                    .as_ref()
                    .map(|u| u.unknowns.len()),
                "Derivatives",
            ),
            (
                self.model_structure
                    .initial_unknowns
                    .as_ref()
                    .map(|u| u.unknowns.len()),
                "InitialUnknowns",
            ),
        ] {
            if list == Some(0) {
                p.push(format!(
                    "<{what}> is present but empty; the XSD requires at least one entry"
                ));
            }
        }
        if let Some(de) = &self.default_experiment {
            for (name, v) in [
                ("startTime", de.start_time),
                ("stopTime", de.stop_time),
                ("tolerance", de.tolerance),
                ("stepSize", de.step_size),
            ] {
                if let Some(x) = v
                    && !x.is_finite()
                {
                    p.push(format!("DefaultExperiment {name} is not finite"));
                }
            }
            if let Some(h) = de.step_size
                && h <= 0.0
            {
                p.push("DefaultExperiment stepSize must be > 0".into());
            }
            if let (Some(a), Some(b)) = (de.start_time, de.stop_time)
                && b < a
            {
                p.push("DefaultExperiment stopTime is before startTime".into());
            }
        }
        self.check_variables(&mut p);
        self.check_structure(&mut p);
        if p.is_empty() { Ok(()) } else { Err(p) }
    }

    fn check_variables(&self, p: &mut Vec<String>) {
        let units: HashSet<&str> = self
            .unit_definitions
            .iter()
            .flat_map(|u| u.units.iter().map(|u| u.name.as_str()))
            .collect();
        let display_units: HashSet<&str> = self
            .unit_definitions
            .iter()
            .flat_map(|u| u.units.iter())
            .flat_map(|u| u.display_units.iter().map(|d| d.name.as_str()))
            .collect();
        let types: HashMap<&str, &SimpleType> = self
            .type_definitions
            .iter()
            .flat_map(|t| t.simple_types.iter().map(|s| (s.name.as_str(), s)))
            .collect();
        for st in types.values() {
            if let Some(u) = st.kind.unit()
                && !units.contains(u)
            {
                p.push(format!(
                    "SimpleType \"{}\": unit \"{u}\" is not defined in UnitDefinitions",
                    st.name
                ));
            }
        }
        let mut names = HashSet::new();
        let mut settable_vrs: HashMap<(BaseType, u32), &str> = HashMap::new();
        let mut independents = 0;
        for v in self.variables() {
            let n = &v.name;
            if !names.insert(n.as_str()) {
                p.push(format!("variable name \"{n}\" is used twice"));
            }
            if n.contains(['\r', '\n', '\t']) {
                p.push(format!("variable name {n:?} contains CR, LF or TAB"));
            }
            let c = v.causality();
            if c == Causality::Independent {
                independents += 1;
            }
            if v.base_type() != BaseType::Real && v.variability.is_none() {
                p.push(format!(
                    "variable \"{n}\": a {} variable needs an explicit variability (the default continuous is only legal for Real)",
                    v.base_type()
                ));
            }
            let var = v.variability();
            if var == Variability::Continuous && v.base_type() != BaseType::Real {
                p.push(format!(
                    "variable \"{n}\": only Real variables can be continuous"
                ));
            }
            match allowed_initials(c, var) {
                None => p.push(format!(
                    "variable \"{n}\": causality {c:?} with variability {var:?} is not a legal combination"
                )),
                Some(allowed) => {
                    if let Some(i) = v.initial {
                        if allowed.is_empty() {
                            p.push(format!(
                                "variable \"{n}\": initial must not be given for causality {c:?}"
                            ));
                        } else if !allowed.contains(&i) {
                            p.push(format!(
                                "variable \"{n}\": initial {i:?} is not allowed for causality {c:?} / variability {var:?}"
                            ));
                        }
                    }
                }
            }
            let has_start = v.kind.has_start();
            let needs_start = matches!(v.initial(), Some(Initial::Exact | Initial::Approx))
                || c == Causality::Input;
            let forbids_start =
                v.initial() == Some(Initial::Calculated) || c == Causality::Independent;
            if needs_start && !has_start {
                p.push(format!("variable \"{n}\": a start value is required"));
            }
            if forbids_start && has_start {
                p.push(format!(
                    "variable \"{n}\": has initial=\"calculated\" (or is independent) but provides a start value"
                ));
            }
            if c == Causality::Independent && v.base_type() != BaseType::Real {
                p.push(format!(
                    "variable \"{n}\": the independent variable must be Real"
                ));
            }
            if v.can_handle_multiple_set_per_time_instant.is_some() && self.model_exchange.is_none()
            {
                p.push(format!(
                    "variable \"{n}\": canHandleMultipleSetPerTimeInstant is for Model Exchange only"
                ));
            }
            if let VariableType::Real(r) = &v.kind {
                if let Some(u) = &r.unit
                    && !units.contains(u.as_str())
                {
                    p.push(format!(
                        "variable \"{n}\": unit \"{u}\" is not defined in UnitDefinitions"
                    ));
                }
                if let Some(d) = &r.display_unit
                    && !display_units.contains(d.as_str())
                {
                    p.push(format!(
                        "variable \"{n}\": displayUnit \"{d}\" is not defined in UnitDefinitions"
                    ));
                }
                for (what, x) in [
                    ("start", r.start),
                    ("min", r.min),
                    ("max", r.max),
                    ("nominal", r.nominal),
                ] {
                    if let Some(x) = x
                        && !x.is_finite()
                    {
                        p.push(format!("variable \"{n}\": {what} is not finite"));
                    }
                }
                if let (Some(lo), Some(hi)) = (r.min, r.max)
                    && lo > hi
                {
                    p.push(format!("variable \"{n}\": min > max"));
                }
                if let (Some(s), Some(lo)) = (r.start, r.min)
                    && s < lo
                {
                    p.push(format!("variable \"{n}\": start {s} is below min {lo}"));
                }
                if let (Some(s), Some(hi)) = (r.start, r.max)
                    && s > hi
                {
                    p.push(format!("variable \"{n}\": start {s} is above max {hi}"));
                }
                if let Some(d) = r.derivative
                    && self
                        .variable_at(d)
                        .is_none_or(|s| s.base_type() != BaseType::Real)
                {
                    p.push(format!(
                        "variable \"{n}\": derivative=\"{d}\" is not the index of a Real variable"
                    ));
                }
            }
            let declared = match &v.kind {
                VariableType::Real(a) => a.declared_type.as_deref(),
                VariableType::Integer(a) => a.declared_type.as_deref(),
                VariableType::Boolean(a) => a.declared_type.as_deref(),
                VariableType::String(a) => a.declared_type.as_deref(),
                VariableType::Enumeration(a) => a.declared_type.as_deref(),
            };
            match declared {
                Some(t) => match types.get(t) {
                    None => p.push(format!(
                        "variable \"{n}\": declaredType \"{t}\" is not defined"
                    )),
                    Some(st)
                        if std::mem::discriminant(&st.kind) != std::mem::discriminant(&v.kind) =>
                    {
                        p.push(format!(
                            "variable \"{n}\": declaredType \"{t}\" has a different type"
                        ))
                    }
                    _ => {}
                },
                None if matches!(v.kind, VariableType::Enumeration(_)) => p.push(format!(
                    "variable \"{n}\": an Enumeration needs a declaredType"
                )),
                None => {}
            }
            let settable = matches!(c, Causality::Parameter | Causality::Input);
            if settable
                && let Some(other) = settable_vrs.insert((v.base_type(), v.value_reference), n)
            {
                p.push(format!(
                    "variables \"{other}\" and \"{n}\" are settable and share {} valueReference {}",
                    v.base_type(),
                    v.value_reference
                ));
            }
        }
        if independents > 1 {
            p.push("more than one independent variable".into());
        }
        // A settable variable must not alias any other variable of its type either.
        let mut by_vr: HashMap<(BaseType, u32), Vec<&ScalarVariable>> = HashMap::new();
        for v in self.variables() {
            by_vr
                .entry((v.base_type(), v.value_reference))
                .or_default()
                .push(v);
        }
        let mut keys: Vec<_> = by_vr.keys().copied().collect();
        keys.sort();
        for k in keys {
            let group = &by_vr[&k];
            if group.len() > 1 {
                if group
                    .iter()
                    .any(|v| matches!(v.causality(), Causality::Parameter | Causality::Input))
                {
                    let names: Vec<&str> = group.iter().map(|v| v.name.as_str()).collect();
                    if group
                        .iter()
                        .filter(|v| {
                            matches!(v.causality(), Causality::Parameter | Causality::Input)
                        })
                        .count()
                        == 1
                    {
                        p.push(format!(
                            "{} valueReference {} is shared by a settable variable and others: {}",
                            k.0,
                            k.1,
                            names.join(", ")
                        ));
                    }
                }
                if group.iter().filter(|v| v.kind.has_start()).count() > 1 {
                    p.push(format!(
                        "{} valueReference {}: more than one alias has a start value",
                        k.0, k.1
                    ));
                }
            }
        }
    }

    fn check_structure(&self, p: &mut Vec<String>) {
        let n = self.variables().len() as u32;
        let ms = &self.model_structure;
        let check_list = |p: &mut Vec<String>, list: &UnknownList, what: &str| {
            for u in &list.unknowns {
                if u.index == 0 || u.index > n {
                    p.push(format!("{what}: index {} is out of range 1..={n}", u.index));
                }
                match u.dependency_indices() {
                    Err(e) => p.push(format!("{what}: {e}")),
                    Ok(Some(deps)) => {
                        if deps.windows(2).any(|w| w[0] >= w[1]) {
                            p.push(format!(
                                "{what}: Unknown index {}: dependencies must be strictly ascending",
                                u.index
                            ));
                        }
                        if let Some(d) = deps.iter().find(|&&d| d == 0 || d > n) {
                            p.push(format!(
                                "{what}: Unknown index {}: dependency {d} is out of range 1..={n}",
                                u.index
                            ));
                        }
                        if let Some(kinds) = &u.dependencies_kind
                            && kinds.split_ascii_whitespace().count() != deps.len()
                        {
                            p.push(format!(
                                "{what}: Unknown index {}: dependenciesKind and dependencies differ in length",
                                u.index
                            ));
                        }
                    }
                    Ok(None) => {
                        if u.dependencies_kind.is_some() {
                            p.push(format!(
                                "{what}: Unknown index {}: dependenciesKind without dependencies",
                                u.index
                            ));
                        }
                    }
                }
            }
        };
        // Outputs: exactly one entry per output variable.
        let outputs: BTreeSet<u32> = self
            .variables()
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality() == Causality::Output)
            .map(|(i, _)| i as u32 + 1)
            .collect();
        let listed: Vec<u32> = ms
            .outputs
            .as_ref()
            .map(|l| l.unknowns.iter().map(|u| u.index).collect())
            .unwrap_or_default();
        let listed_set: BTreeSet<u32> = listed.iter().copied().collect();
        if listed_set.len() != listed.len() {
            p.push("Outputs lists an index twice".into());
        }
        if listed_set != outputs {
            p.push(format!(
                "Outputs must list exactly the outputs {:?}, it lists {:?}",
                outputs, listed_set
            ));
        }
        if let Some(l) = &ms.outputs {
            check_list(p, l, "Outputs");
        }
        if let Some(l) = &ms.derivatives {
            check_list(p, l, "Derivatives");
        }
        let required = self.required_initial_unknowns();
        let iu: Vec<u32> = ms
            .initial_unknowns
            .as_ref()
            .map(|l| l.unknowns.iter().map(|u| u.index).collect())
            .unwrap_or_default();
        if iu.windows(2).any(|w| w[0] >= w[1]) {
            p.push("InitialUnknowns must be sorted by index without duplicates".into());
        }
        let iu_set: BTreeSet<u32> = iu.iter().copied().collect();
        if iu_set != required {
            p.push(format!(
                "InitialUnknowns must be exactly {:?}, it is {:?}",
                required, iu_set
            ));
        }
        if let Some(l) = &ms.initial_unknowns {
            check_list(p, l, "InitialUnknowns");
            for u in &l.unknowns {
                if let Some(k) = &u.dependencies_kind
                    && k.split_ascii_whitespace()
                        .any(|k| k != "dependent" && k != "constant")
                {
                    p.push(format!(
                        "InitialUnknowns: Unknown index {}: dependenciesKind allows only dependent and constant",
                        u.index
                    ));
                }
            }
        }
    }
}

/// Letters, digits and underscore, not starting with a digit.
pub fn is_c_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}
