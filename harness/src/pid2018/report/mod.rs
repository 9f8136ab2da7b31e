//! The campaign's and `harness learn --out`'s figures and report.

pub mod plots;
