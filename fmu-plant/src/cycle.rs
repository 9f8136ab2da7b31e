//! The assembled cycle: evaporator, compressor, discharge line, condenser, valve, as the
//! descriptor system Z(x) dx/dt = f(x, u).
//!
//! The refrigerant rows (3 evaporator, 4 condenser, 1 discharge line) involve only the 8
//! refrigerant states; the wall rows involve the wall temperatures and, through the
//! boundary-motion term, the zone-length rates. So the refrigerant block is solved first (an
//! 8x8 system, solved by its block structure), then the walls follow explicitly with the known
//! dL/dt: the same result as one 13x13 solve, with the wall-motion terms kept out of the matrix.

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::compressor::{self, CompressorError, CompressorFlow};
use crate::condenser::{self, CondBalance, CondInlet, CondState};
use crate::evaporator::{self, EvapBalance, EvapError, EvapInlet, EvapState};
use crate::fluid::{self, FluidError, secondary};
use crate::params::{Inputs, Params};
use crate::valve::{self, ValveError};

/// Number of states.
pub const NX: usize = 13;
pub type StateVector = SVector<f64, NX>;

/// State indices.
pub mod ix {
    pub const E_L1: usize = 0;
    pub const E_P: usize = 1;
    pub const E_H: usize = 2;
    pub const E_TW1: usize = 3;
    pub const E_TW2: usize = 4;
    pub const C_L1: usize = 5;
    pub const C_L2: usize = 6;
    pub const C_P: usize = 7;
    pub const C_H: usize = 8;
    pub const C_TW1: usize = 9;
    pub const C_TW2: usize = 10;
    pub const C_TW3: usize = 11;
    /// Enthalpy entering the condenser (after the discharge line), J/kg.
    pub const H_DL: usize = 12;
    /// Refrigerant-block columns, in block order.
    pub const REF: [usize; 8] = [E_L1, E_P, E_H, C_L1, C_L2, C_P, C_H, H_DL];
}

/// Typical magnitudes of the states, for error weights and Newton scaling.
pub fn state_scale(p: &Params) -> StateVector {
    StateVector::from_column_slice(&[
        p.evap.length,
        1.0e5,
        1.0e4,
        1.0,
        1.0,
        p.cond.length,
        p.cond.length,
        1.0e5,
        1.0e4,
        1.0,
        1.0,
        1.0,
        1.0e4,
    ])
}

/// Why the model cannot be evaluated at a state.
#[derive(Debug, Clone, PartialEq)]
pub enum CycleError {
    /// A zone shrank below the allowed fraction: (exchanger, zone, length fraction).
    ZoneVanishing {
        exchanger: &'static str,
        zone: &'static str,
        fraction: f64,
    },
    /// The condenser outlet flashes beyond the quality the outlet zone models (value given):
    /// the condensing pressure fell much faster than the liquid cooled.
    CondenserOutletFlashing {
        quality: f64,
    },
    Fluid(FluidError),
    EvaporatorInlet(f64),
    /// Flooded evaporator with an outlet quality out of its range.
    FloodedOutlet(f64),
    Compressor(CompressorError),
    Valve(ValveError),
    NonFinite(&'static str),
    Singular,
}

impl std::fmt::Display for CycleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CycleError::ZoneVanishing {
                exchanger,
                zone,
                fraction,
            } => write!(
                f,
                "{exchanger} {zone} zone vanishing (length fraction {fraction:.4}); the model \
                 switches only the evaporator's superheated zone"
            ),
            CycleError::CondenserOutletFlashing { quality } => write!(
                f,
                "condenser outlet flashing to quality {quality:.4}, above the modelled {} (the \
                 condensing pressure fell much faster than the liquid cooled)",
                condenser::FLASH_X_MAX
            ),
            CycleError::Fluid(e) => write!(f, "refrigerant property out of range: {e}"),
            CycleError::EvaporatorInlet(x) => {
                write!(f, "evaporator inlet not two-phase (quality {x:.4})")
            }
            CycleError::FloodedOutlet(x) => write!(
                f,
                "flooded evaporator outlet quality {x:.4} out of the modelled range"
            ),
            CycleError::Compressor(e) => write!(f, "compressor {e}"),
            CycleError::Valve(ValveError::ReversePressure { pc, pe }) => write!(
                f,
                "valve: condensing pressure {pc:.0} Pa not above evaporating pressure {pe:.0} Pa"
            ),
            CycleError::NonFinite(what) => write!(f, "non-finite {what}"),
            CycleError::Singular => write!(f, "singular descriptor matrix Z(x)"),
        }
    }
}

impl std::error::Error for CycleError {}

impl From<FluidError> for CycleError {
    fn from(e: FluidError) -> Self {
        CycleError::Fluid(e)
    }
}
impl From<EvapError> for CycleError {
    fn from(e: EvapError) -> Self {
        match e {
            EvapError::Fluid(e) => CycleError::Fluid(e),
            EvapError::InletQuality(x) => CycleError::EvaporatorInlet(x),
            EvapError::OutletQuality(x) => CycleError::FloodedOutlet(x),
        }
    }
}
impl From<CompressorError> for CycleError {
    fn from(e: CompressorError) -> Self {
        CycleError::Compressor(e)
    }
}
impl From<ValveError> for CycleError {
    fn from(e: ValveError) -> Self {
        CycleError::Valve(e)
    }
}

/// Everything computed at one state.
#[derive(Debug, Clone)]
pub struct Evaluation {
    pub evap: EvapBalance,
    pub cond: CondBalance,
    pub comp: CompressorFlow,
    pub m_valve: f64,
    /// Discharge-line row f (Z is the identity there).
    pub f_dl: f64,
    pub h_suc: f64,
    pub t_suc: f64,
    pub cp_evap_sec: f64,
    pub cp_cond_sec: f64,
    pub mode: Mode,
}

impl Evaluation {
    pub fn charge(&self) -> f64 {
        self.evap.mass + self.cond.mass
    }
}

impl Evaluation {
    /// Gradient of the charge with respect to the state, from the mass rows of Z (each row
    /// is the chain rule of a zone mass over its columns). Used to project the state back onto
    /// the charge after integration, as the integrator conserves only linear invariants.
    pub fn charge_gradient(&self) -> StateVector {
        let mut g = StateVector::zeros();
        let evap_row = if self.mode.evap_flooded { 1 } else { 2 };
        for (j, &c) in [ix::E_L1, ix::E_P, ix::E_H, ix::C_H].iter().enumerate() {
            g[c] += self.evap.z[evap_row][j];
        }
        for (j, &c) in [ix::C_L1, ix::C_L2, ix::C_P, ix::C_H, ix::H_DL]
            .iter()
            .enumerate()
        {
            g[c] += self.cond.z[3][j];
        }
        g
    }
}

fn evap_state(x: &StateVector) -> EvapState {
    EvapState {
        l1: x[ix::E_L1],
        p: x[ix::E_P],
        h_out: x[ix::E_H],
        tw: [x[ix::E_TW1], x[ix::E_TW2]],
    }
}

fn cond_state(x: &StateVector) -> CondState {
    CondState {
        l1: x[ix::C_L1],
        l2: x[ix::C_L2],
        p: x[ix::C_P],
        h_out: x[ix::C_H],
        tw: [x[ix::C_TW1], x[ix::C_TW2], x[ix::C_TW3]],
    }
}

/// Which zones exist (McKinley & Alleyne's switched model). Part of the plant state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Mode {
    /// The evaporator is all two-phase (its superheated zone vanished).
    pub evap_flooded: bool,
}

fn check_zones(p: &Params, x: &StateVector, mode: Mode) -> Result<(), CycleError> {
    let min = p.numerics.min_zone_fraction;
    // In flooded mode L1 = L is a pseudo-state and not checked.
    let fe = if mode.evap_flooded {
        0.5
    } else {
        x[ix::E_L1] / p.evap.length
    };
    let f1 = x[ix::C_L1] / p.cond.length;
    let f2 = x[ix::C_L2] / p.cond.length;
    // The evaporator's superheated zone switches away at `flood_fraction`; the two-zone
    // equations hold below it, down to half of it (a step overshooting the switching surface).
    let min_sh = if mode.evap_flooded {
        min
    } else {
        0.5 * p.numerics.flood_fraction
    };
    let checks = [
        ("evaporator", "two-phase", fe, min),
        ("evaporator", "superheated", 1.0 - fe, min_sh),
        ("condenser", "superheated", f1, min),
        ("condenser", "two-phase", f2, min),
        ("condenser", "subcooled", 1.0 - f1 - f2, min),
    ];
    for (exchanger, zone, fraction, min) in checks {
        if fraction.is_nan() || fraction < min {
            return Err(CycleError::ZoneVanishing {
                exchanger,
                zone,
                fraction,
            });
        }
    }
    Ok(())
}

/// Evaluates the balances at x with inputs u (saturation of Av and N applied here).
pub fn evaluate(
    p: &Params,
    u: &Inputs,
    x: &StateVector,
    mode: Mode,
) -> Result<Evaluation, CycleError> {
    if x.iter().any(|v| !v.is_finite()) {
        return Err(CycleError::NonFinite("state"));
    }
    check_zones(p, x, mode)?;
    let es = evap_state(x);
    let cs = cond_state(x);
    let sat_e = fluid::saturation(es.p)?;
    let sat_c = fluid::saturation(cs.p)?;
    // Superheat and subcooling must exist for the zone model to hold.
    if !mode.evap_flooded && es.h_out <= sat_e.h_g {
        return Err(CycleError::ZoneVanishing {
            exchanger: "evaporator",
            zone: "superheated (outlet enthalpy at or below dew)",
            fraction: 1.0 - es.l1 / p.evap.length,
        });
    }
    // The condenser outlet may flash a little (see `condenser::outlet_zone`), no further.
    let x_cond_out = (cs.h_out - sat_c.h_f) / (sat_c.h_g - sat_c.h_f);
    if x_cond_out > condenser::FLASH_X_MAX {
        return Err(CycleError::CondenserOutletFlashing {
            quality: x_cond_out,
        });
    }
    let (suction, t_suc) = if es.h_out > sat_e.h_g {
        let v = sat_e.vapour(es.h_out)?;
        (compressor::Suction::vapour(es.p, es.h_out, v.rho, v.s), v.t)
    } else {
        // Wet suction from a flooded evaporator (see `compressor::Suction::wet`); the
        // temperature lies on the glide between bubble and dew, so TSH floors at 0.
        let x = (es.h_out - sat_e.h_f) / (sat_e.h_g - sat_e.h_f);
        (
            compressor::Suction::wet(&sat_e, es.h_out),
            sat_e.t_f + x * (sat_e.t - sat_e.t_f),
        )
    };
    let comp = compressor::evaluate(&p.comp, u.n_sat(), &suction, &sat_c, u.t_surr)?;
    let outlet = condenser::outlet_zone(&sat_c, cs.h_out)?;
    let m_valve = valve::mass_flow(
        p.valve.cv * p.valve.cv_factor,
        u.av_sat(),
        outlet.rho_out,
        cs.p,
        es.p,
    )?;
    let cp_e = secondary::glycol_cp(u.te_sec_in);
    let cp_c = secondary::air_cp(u.tc_sec_in);
    if !(u.me_sec > 0.0 && u.mc_sec > 0.0) {
        return Err(CycleError::NonFinite("secondary flow (must be positive)"));
    }
    let inlet = EvapInlet {
        m_in: m_valve,
        h_in: cs.h_out,
        m_out: comp.m,
        t_sec_in: u.te_sec_in,
        m_sec: u.me_sec,
        cp_sec: cp_e,
    };
    let evap = if mode.evap_flooded {
        evaporator::evaluate_flooded(&p.evap, &es, &inlet, &sat_e)?
    } else {
        evaporator::evaluate(&p.evap, &es, &inlet, &sat_e)?
    };
    let h_dl = x[ix::H_DL];
    let cond = condenser::evaluate(
        &p.cond,
        &cs,
        &CondInlet {
            m_in: comp.m,
            h_in: h_dl,
            m_out: m_valve,
            t_sec_in: u.tc_sec_in,
            m_sec: u.mc_sec,
            cp_sec: cp_c,
        },
        &sat_c,
        &outlet,
    )?;
    Ok(Evaluation {
        evap,
        cond,
        f_dl: (comp.h_dis - h_dl) / p.comp.tau_discharge,
        comp,
        m_valve,
        h_suc: es.h_out,
        t_suc,
        mode,
        cp_evap_sec: cp_e,
        cp_cond_sec: cp_c,
    })
}

/// The refrigerant block's right-hand side f, in block row order (3 evaporator, 4 condenser,
/// the discharge line).
fn refrigerant_rhs(e: &Evaluation) -> [f64; 8] {
    let (ev, c) = (&e.evap.f, &e.cond.f);
    [ev[0], ev[1], ev[2], c[0], c[1], c[2], c[3], e.f_dl]
}

/// The refrigerant block as one dense system: Z (8x8) and f over the columns `ix::REF`, what
/// [`solve_refrigerant_block`] solves by its structure (the test's reference).
#[cfg(test)]
fn refrigerant_block(e: &Evaluation) -> (nalgebra::SMatrix<f64, 8, 8>, SVector<f64, 8>) {
    let mut z = nalgebra::SMatrix::<f64, 8, 8>::zeros();
    // Block columns: 0 E_L1, 1 E_P, 2 E_H, 3 C_L1, 4 C_L2, 5 C_P, 6 C_H, 7 H_DL.
    let evap_cols = [0, 1, 2, 6];
    let cond_cols = [3, 4, 5, 6, 7];
    for r in 0..3 {
        for (j, &c) in evap_cols.iter().enumerate() {
            z[(r, c)] += e.evap.z[r][j];
        }
    }
    for r in 0..4 {
        for (j, &c) in cond_cols.iter().enumerate() {
            z[(3 + r, c)] += e.cond.z[r][j];
        }
    }
    z[(7, 7)] = 1.0;
    (z, SVector::from(refrigerant_rhs(e)))
}

/// Solves Z d = f for the refrigerant block (block order, as `refrigerant_block`) by its
/// structure: the discharge-line row is d7 = f7, the condenser rows involve columns 3-7 only
/// and the evaporator rows columns 0-2 and 6, so the condenser's 4x4 system follows d7 and the
/// evaporator's 3x3 follows d6. Each is solved with the arithmetic of nalgebra's LU with
/// partial pivoting on the whole 8x8 (its pivots fall in the same rows, and every operation it
/// adds multiplies a structural zero), so the result is the same to the bit (a test compares
/// them) for a tenth of the work. None if singular.
fn solve_refrigerant_block(e: &Evaluation) -> Option<[f64; 8]> {
    // Its pivot is the unit diagonal (x / 1 = x).
    let d7 = e.f_dl;
    let cz = &e.cond.z;
    let c = solve_block::<4, 6>(
        std::array::from_fn(|r| {
            let z = &cz[r];
            [z[0], z[1], z[2], z[3], z[4], e.cond.f[r]]
        }),
        d7,
    )?;
    let ez = &e.evap.z;
    let v = solve_block::<3, 5>(
        std::array::from_fn(|r| {
            let z = &ez[r];
            [z[0], z[1], z[2], z[3], e.evap.f[r]]
        }),
        c[3],
    )?;
    Some([v[0], v[1], v[2], c[0], c[1], c[2], c[3], d7])
}

/// Gaussian elimination with partial pivoting (the first largest pivot, multipliers by the
/// reciprocal pivot, as nalgebra's LU) of the rows [A | b | f], A square (R columns), b the
/// column of one unknown `known` solved before; returns x with A x = f - b known.
fn solve_block<const R: usize, const K: usize>(
    mut a: [[f64; K]; R],
    known: f64,
) -> Option<[f64; R]> {
    for i in 0..R {
        let mut piv = i;
        let mut max = a[i][i].abs();
        for (r, row) in a.iter().enumerate().skip(i + 1) {
            if row[i].abs() > max {
                max = row[i].abs();
                piv = r;
            }
        }
        let diag = a[piv][i];
        if diag == 0.0 {
            return None;
        }
        a.swap(i, piv);
        let inv = 1.0 / diag;
        let (top, below) = a.split_at_mut(i + 1);
        let pivot_row = &top[i];
        for row in below {
            let l = row[i] * inv;
            for c in i + 1..K {
                row[c] -= pivot_row[c] * l;
            }
        }
    }
    // Back substitution column by column, the known unknown's column first (nalgebra's order).
    let mut x: [f64; R] = std::array::from_fn(|r| a[r][K - 1] - known * a[r][R]);
    for i in (0..R).rev() {
        let c = x[i] / a[i][i];
        x[i] = c;
        for r in 0..i {
            x[r] -= c * a[r][i];
        }
    }
    Some(x)
}

/// dx/dt at an evaluated state.
pub fn derivatives_of(
    p: &Params,
    x: &StateVector,
    e: &Evaluation,
) -> Result<StateVector, CycleError> {
    let d = solve_refrigerant_block(e).ok_or(CycleError::Singular)?;
    let mut dx = StateVector::zeros();
    for (k, &i) in ix::REF.iter().enumerate() {
        dx[i] = d[k];
    }
    let tw_e = if e.mode.evap_flooded {
        evaporator::wall_derivatives_flooded(
            &p.evap,
            p.numerics.pseudo_wall_tracking,
            &evap_state(x),
            &e.evap,
        )
    } else {
        evaporator::wall_derivatives(&p.evap, &evap_state(x), &e.evap, dx[ix::E_L1])
    };
    let tw_c =
        condenser::wall_derivatives(&p.cond, &cond_state(x), &e.cond, dx[ix::C_L1], dx[ix::C_L2]);
    dx[ix::E_TW1] = tw_e[0];
    dx[ix::E_TW2] = tw_e[1];
    dx[ix::C_TW1] = tw_c[0];
    dx[ix::C_TW2] = tw_c[1];
    dx[ix::C_TW3] = tw_c[2];
    if dx.iter().any(|v| !v.is_finite()) {
        return Err(CycleError::NonFinite("state derivative"));
    }
    Ok(dx)
}

/// dx/dt = Z(x)^-1 f(x, u).
pub fn derivatives(
    p: &Params,
    u: &Inputs,
    x: &StateVector,
    mode: Mode,
) -> Result<StateVector, CycleError> {
    let e = evaluate(p, u, x, mode)?;
    derivatives_of(p, x, &e)
}

/// Steady-state residual, scaled to order one: f(x, u) with the condenser's total-mass row (which
/// repeats the evaporator's: the cycle is closed) replaced by the charge condition.
pub fn steady_residual(p: &Params, u: &Inputs, x: &StateVector) -> Result<StateVector, CycleError> {
    let e = evaluate(p, u, x, Mode::default())?;
    let f = refrigerant_rhs(&e);
    let (qe, qc) = (100.0, 100.0);
    let ms = 5.0e-3;
    let mut r = StateVector::zeros();
    r[0] = f[0] / qe;
    r[1] = f[1] / qe;
    r[2] = f[2] / ms;
    r[3] = f[3] / qc;
    r[4] = f[4] / qc;
    r[5] = f[5] / qc;
    r[6] = (e.charge() - p.charge) / p.charge * 100.0;
    r[7] = f[7] * p.comp.tau_discharge / 1.0e4;
    for k in 0..2 {
        r[8 + k] = (e.evap.q_sec[k] - e.evap.q_ref[k]) / qe;
    }
    for k in 0..3 {
        r[10 + k] = (e.cond.q_sec[k] - e.cond.q_ref[k]) / qc;
    }
    Ok(r)
}

/// The plant's outputs, SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outputs {
    pub tsec_evap_out: f64,
    pub tsh: f64,
    pub pe: f64,
    pub pc: f64,
    pub m_ref: f64,
    pub m_valve: f64,
    pub q_evap: f64,
    pub q_cond: f64,
    pub w_comp: f64,
    pub q_loss: f64,
    pub cop: f64,
    pub tc_sec_out: f64,
    pub charge: f64,
    pub evap_lengths: [f64; 2],
    pub cond_lengths: [f64; 3],
    pub t_dis: f64,
}

pub fn outputs(e: &Evaluation) -> Outputs {
    let q_evap = e.evap.q_sec[0] + e.evap.q_sec[1];
    let q_cond = -(e.cond.q_sec[0] + e.cond.q_sec[1] + e.cond.q_sec[2]);
    Outputs {
        tsec_evap_out: e.evap.t_sec_out,
        // A two-phase outlet has no superheat (its glide temperature lies below the dew point).
        tsh: (e.t_suc - e.evap.sat.t).max(0.0),
        pe: e.evap.sat.p,
        pc: e.cond.sat.p,
        m_ref: e.comp.m,
        m_valve: e.m_valve,
        q_evap,
        q_cond,
        w_comp: e.comp.power,
        q_loss: e.comp.q_loss,
        cop: q_evap / e.comp.power,
        tc_sec_out: e.cond.t_sec_out,
        charge: e.charge(),
        evap_lengths: e.evap.lengths,
        cond_lengths: e.cond.lengths,
        t_dis: e.comp.t_dis_adiabatic,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::Plant;

    #[test]
    fn charge_gradient_matches_finite_differences_of_the_charge() {
        let mut plant = Plant::new(Params::nominal(), Inputs::nominal());
        plant.initialize().unwrap();
        // Off the steady state too: a moved boundary, pressure and outlet enthalpies.
        let mut x0 = plant.state();
        x0[ix::E_L1] *= 0.97;
        x0[ix::C_P] *= 1.01;
        x0[ix::C_H] += 800.0;
        x0[ix::H_DL] -= 500.0;
        let u = plant.inputs;
        let p = plant.params;
        let e = evaluate(&p, &u, &x0, Mode::default()).unwrap();
        let g = e.charge_gradient();
        let scale = state_scale(&p);
        for c in 0..NX {
            let d = 1e-6 * scale[c];
            let (mut xp, mut xm) = (x0, x0);
            xp[c] += d;
            xm[c] -= d;
            let mp = evaluate(&p, &u, &xp, Mode::default()).unwrap().charge();
            let mm = evaluate(&p, &u, &xm, Mode::default()).unwrap().charge();
            let fd = (mp - mm) / (2.0 * d);
            let tol = 1e-6 * (fd.abs() + g[c].abs()) + 1e-12 / scale[c];
            assert!(
                (fd - g[c]).abs() <= tol,
                "column {c}: fd {fd:e}, analytic {:e}",
                g[c]
            );
        }
    }

    #[test]
    fn structured_block_solve_equals_nalgebras_lu_bit_for_bit() {
        let mut plant = Plant::new(Params::nominal(), Inputs::nominal());
        plant.initialize().unwrap();
        let (p, u) = (plant.params, plant.inputs);
        let e0 = evaluate(&p, &u, &plant.state(), Mode::default()).unwrap();
        let bits =
            |d: Option<Vec<f64>>| d.map(|d| d.iter().map(|v| v.to_bits()).collect::<Vec<_>>());
        let check = |e: &Evaluation| {
            let (z, f) = refrigerant_block(e);
            let full = z.lu().solve(&f).map(|d| d.as_slice().to_vec());
            let ours = solve_refrigerant_block(e).map(|d| d.to_vec());
            assert_eq!(bits(ours), bits(full), "{z}");
        };
        check(&e0);
        let mut rng = crate::envelope::Rng::new(1);
        for trial in 0..5000 {
            let mut e = e0.clone();
            // Rows of very different scales, exact zeros, equal magnitudes (pivot ties).
            for row in e.evap.z.iter_mut() {
                let s = 10f64.powf(6.0 * rng.uniform(-1.0, 1.0));
                row.iter_mut().for_each(|v| *v = s * rng.uniform(-1.0, 1.0));
            }
            for row in e.cond.z.iter_mut() {
                let s = 10f64.powf(6.0 * rng.uniform(-1.0, 1.0));
                row.iter_mut().for_each(|v| *v = s * rng.uniform(-1.0, 1.0));
            }
            e.evap.f = std::array::from_fn(|_| 1e3 * rng.uniform(-1.0, 1.0));
            e.cond.f = std::array::from_fn(|_| 1e3 * rng.uniform(-1.0, 1.0));
            e.f_dl = 1e3 * rng.uniform(-1.0, 1.0);
            match trial % 5 {
                0 => {
                    // The flooded evaporator's rows: L1 held.
                    e.evap.z[0][0] = 0.0;
                    e.evap.z[1][0] = 0.0;
                    e.evap.z[2] = [1.0, 0.0, 0.0, 0.0];
                    e.evap.f[2] = 0.0;
                }
                1 => {
                    let v = e.cond.z[0][1];
                    e.cond.z[2][1] = -v;
                    e.cond.z[3][1] = v;
                    e.evap.z[1][0] = e.evap.z[0][0];
                }
                2 => {
                    e.cond.z[1][2] = 0.0;
                    e.evap.z[2][1] = 0.0;
                    e.cond.z[3][4] = 0.0;
                }
                3 if trial % 50 == 3 => e.cond.z.iter_mut().for_each(|r| r[2] = 0.0),
                _ => {}
            }
            check(&e);
        }
    }
}
