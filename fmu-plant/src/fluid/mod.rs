//! Fluid properties of the refrigeration plant, from tables generated with CoolProp 8.0.0 by
//! `scripts/gen_fluid_tables.py` and embedded in the crate (no CoolProp at run time).
//!
//! SI units throughout: Pa, K, J/kg, kg/m³, J/(kg K), Pa s, W/(m K). The interpolants are C1 and
//! every derivative returned is the derivative of the interpolant evaluated, so an implicit
//! solver's Jacobian matches its residual. Tables are parsed once into a `OnceLock`; the hot path
//! neither allocates nor locks. Out-of-range or non-finite input gives a [`FluidError`], never NaN.
//!
//! R404A coverage (see [`r404a`]; the grid is `scripts/gen_fluid_tables.py`'s): pressure 0.3 to
//! 33.7 bar; vapour from 2 % of the span below the dew line (extrapolated, room for solver
//! iterates) up to 500 K at every pressure (compressor discharge, near 480 K at a starved
//! evaporator); liquid from 2 % above the bubble line down to 50 K subcooling (floored smoothly at
//! 201 K near CoolProp's Tmin). `Saturation::t` is the dew temperature: CoolProp's pseudo-pure
//! R404A has a small glide (≈ 0.8 K at 0.5 bar, 0.2 K at 30 bar), the bubble one is `t_f`.
//!
//! Measured against 8 000 CoolProp points off the grid (`tests/fluid_accuracy.rs`, 0.8 to 30 bar,
//! 0 to 60 K superheat, 0 to 15 K subcooling): |ΔT| < 4e-5 K, relative h < 2e-7, ρ < 2e-6,
//! ∂ρ/∂p|h and ∂ρ/∂h|p within 7e-5 of CoolProp's analytic derivatives.
//! Cost (`cargo run --release -p fmu-plant --example fluid_bench`): saturation ≈ 40 ns, vapour /
//! liquid ≈ 90 ns, the (p, s) and (p, T) inversions ≈ 200 ns; first use parses ≈ 2.5 ms of tables
//! (call [`preload`] at instantiation to move that off the first step).

pub mod r404a;
pub mod secondary;
mod table;

pub use r404a::{
    Saturation, SinglePhase, h_from_p_s_vapour, h_liquid_from_p_t, h_vapour_from_p_t, liquid,
    liquid_rho, saturation, vapour, vapour_t,
};

/// A property request the tables cannot answer (out of range, non-finite input).
#[derive(Debug, Clone, PartialEq)]
pub struct FluidError {
    /// The fluid function that refused.
    pub function: &'static str,
    /// What was out of range, with the values.
    pub message: String,
}

impl FluidError {
    pub(crate) fn new(function: &'static str, message: String) -> Self {
        Self { function, message }
    }
}

impl std::fmt::Display for FluidError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.function, self.message)
    }
}

impl std::error::Error for FluidError {}

/// Parse all embedded tables now rather than on first use.
pub fn preload() {
    r404a::preload();
    secondary::preload();
}
