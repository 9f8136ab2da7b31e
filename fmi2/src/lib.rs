//! FMI 2.0 Co-Simulation layer: the C ABI ([`abi`]), the modelDescription model
//! ([`model_description`]), the export runtime ([`export`], with [`export_fmu!`]), the importer
//! ([`import`]), packaging ([`package`]) and build-time code generation ([`codegen`]).

pub mod abi;
pub mod codegen;
pub mod documentation;
pub mod export;
pub mod import;
pub mod model_description;
pub mod package;

pub use export::{InstanceContext, Level, Log, Model, StepOutcome};
