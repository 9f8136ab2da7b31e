//! FMI 2.0 co-simulation master and the PID2018 benchmark campaign, in two rooms:
//!
//! - [`cosim`]: a general co-simulation master for any FMUs (and SSPs), over `fmi2::import`;
//!   it knows nothing of the benchmark.
//! - [`pid2018`]: the PID2018 refrigeration benchmark on top of it: the closed loop's wiring,
//!   indices and J, learning, PI* tuning, sweeps, the campaign and its report.
//!
//! `pid2018` uses `cosim`, never the other way; `tests/module_graph.rs` checks that and that no
//! module reaches itself through others.

pub mod cosim;
pub mod pid2018;
