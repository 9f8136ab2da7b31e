//! A general FMI 2.0 co-simulation master.

pub mod master;
#[cfg(test)]
mod master_tests;
pub mod scenario;
pub mod ssp;
pub mod system;
pub mod util;
