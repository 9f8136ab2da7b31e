//! A general FMI 2.0 co-simulation master: any FMUs, wired by name, driven by an input table.
//! It depends on `fmi2` only and knows nothing of the models it runs.
//!
//! - [`master`]: the [`Master`] over [`master::Slave`] units (stepping, initialization order,
//!   Discard retries, warnings) and its result [`Table`].
//! - [`system`]: units from FMUs over `fmi2::import`, and whole systems from an `.fmu` or `.ssp`.
//! - [`scenario`]: input tables in fmpy's CSV format; [`ssp`]: SSP 1.0 read and write;
//!   [`describe`]: an SSP system description checked against the FMUs' variables.
//! - [`commands`]: the work of `harness info`, `simulate` and `ssp-pack`; [`util`]: atomic writes.
//!
//! Two instances of one FMU in series, the first driven by a scenario column:
//!
//! ```
//! use harness::cosim::{Endpoint, InputRoute, Link, Master, Options, Scenario, system};
//! # let lag = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fmu/FirstOrderLag.fmu");
//! // FirstOrderLag: dy/dt = (k u - y) / T with k = 2, T = 0.5 s by default
//! let fmu = system::open_fmu(&lag)?;
//! let units = vec![system::unit(&fmu, "a")?, system::unit(&fmu, "b")?];
//! let links = [Link::new("a.y", "b.u")];
//! let routes = [InputRoute {
//!     column: "u".into(),
//!     to: Endpoint::parse("a.u"),
//!     factor: 1.0,
//!     offset: 0.0,
//! }];
//! // u steps from 0 to 1 at t = 1 s (two rows at one time make a step)
//! let scenario = Scenario::parse("time,u\n0,0\n1,0\n1,1\n5,1\n")?;
//! let mut master = Master::new(units, &links, &routes, Some(scenario))?;
//! let r = master.run(&Options { stop: 5.0, step: 0.1, ..Default::default() })?;
//! assert_eq!(r.table.time.len(), 51);
//! let y = r.table.column("b.y").expect("every output is recorded");
//! assert_eq!(y[10], 0.0); // nothing moves before the step
//! assert!((y[50] - 4.0).abs() < 0.05); // settled near k * k * u = 4
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod commands;
pub mod describe;
pub mod master;
#[cfg(test)]
mod master_tests;
pub mod scenario;
pub mod ssp;
pub mod system;
pub mod util;

pub use master::{
    Algorithm, CsvStream, InputRoute, Link, Master, MasterError, Options, Recorder, RunResult,
    Table,
};
pub use scenario::Scenario;
pub use ssp::{Endpoint, Value};
