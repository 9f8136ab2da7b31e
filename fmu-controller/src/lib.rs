//! PID2018 controllers (C1, C2, PI*) with learning feedforward (BSN, LPF), and their FMU.
//!
//! Domain modules know nothing of FMI: [`pid`] (one loop), [`feedback`] (C1, C2, PI*),
//! [`tuning`] (SIMC defaults), [`bspline`] and [`lowpass`] (learning filters), [`lffc`] (the
//! trial-to-trial law), [`ilc`] (the model-based norm-optimal law of C6), [`memory`] (what persists between trials), [`analysis`] (filter
//! measurements). The FMI binding is [`fmu`].

pub mod analysis;
pub mod bspline;
pub mod feedback;
pub mod fmu;
pub mod ilc;
pub mod lffc;
pub mod lowpass;
pub mod memory;
pub mod operating_point;
pub mod pid;
pub mod tuning;
