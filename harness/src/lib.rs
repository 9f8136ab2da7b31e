//! FMI 2.0 co-simulation master and the PID2018 benchmark campaign.
//!
//! - [`master`]: a general co-simulation master over [`master::Slave`] units;
//!   [`system`] builds one from an FMU or an SSP over `fmi2::import`.
//! - [`scenario`]: input CSVs in fmpy's format; [`ssp`]: SSP 1.0 read and write.
//! - [`indices`]: the benchmark's performance indices and J; [`score`]: indices of a recorded run.
//! - [`pid2018`]: the closed loop's wiring; [`learning`]: trials and arms; [`tune`]: PI*;
//!   [`campaign`]: C1..C5, summary, report; [`sweep`]: grids of learning settings;
//!   [`plots`]: SVG figures.

pub mod campaign;
pub mod indices;
pub mod learning;
pub mod master;
#[cfg(test)]
mod master_tests;
pub mod pid2018;
pub mod plots;
pub mod scenario;
pub mod score;
pub mod ssp;
pub mod sweep;
pub mod system;
pub mod tune;
pub mod util;
