//! R404A vapour-compression refrigeration plant of the rebuilt PID2018 benchmark: moving-boundary
//! evaporator and condenser, static compressor and valve, as the descriptor system
//! Z(x) dx/dt = f(x, u), integrated by a stiff Rosenbrock method, and its FMI 2.0 CS binding.
pub mod fluid;

pub mod compressor;
pub mod condenser;
pub mod cycle;
pub mod envelope;
pub mod evaporator;
pub mod fmu;
pub mod params;
pub mod plant;
pub mod reach;
pub mod solver;
pub mod valve;
pub mod zone;
