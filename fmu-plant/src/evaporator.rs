//! Two-zone moving-boundary evaporator: two-phase zone (length L1) then superheated vapour,
//! states [L1, Pe, h_out, Tw1, Tw2].
//!
//! Zone balances (A cross-section, M = A L ρ̄ mass, U = A L (ρh̄ - P) internal energy, V = A L):
//!   dM1/dt = ṁ_in - ṁ12,  dU1/dt = ṁ_in h_in - ṁ12 h_g + Q1 - P dV1/dt,
//!   dM2/dt = ṁ12 - ṁ_out, dU2/dt = ṁ12 h_g - ṁ_out h_out + Q2 - P dV2/dt.
//! The boundary work P dV/dt (zero for the whole exchanger, not for a zone) is what the spec's
//! form d/dt[A L (ρh̄ - P)] = flows + Q leaves out; with it the energy rows are the enthalpy form
//! d/dt[A L ρh̄] - A L dP/dt = flows + Q. (Without it the coefficient of dL1/dt in the condenser's
//! superheated row, A (ρ (h̄ - h_g) - P), passes through zero and Z turns singular.)
//! Eliminating the internal flow ṁ12 leaves three rows, with H = A L ρh̄:
//!   dH1 - A L1 dP - h_g dM1 = ṁ_in (h_in - h_g) + Q1
//!   dH2 - A L2 dP - h_g dM2 = ṁ_out (h_g - h_out) + Q2
//!   dM1 + dM2               = ṁ_in - ṁ_out
//! Each dM, dU is expanded by the chain rule over the columns [L1, P, h_out, h_in]: the inlet
//! enthalpy (the condenser outlet, a state of the cycle) moves the inlet quality and with it the
//! mean void fraction, so it stays a column and the charge is an exact invariant.
//!
//! Flooded mode (McKinley & Alleyne 2008): when the superheated zone vanishes the whole length
//! is two-phase, the outlet quality x_out = (h_out - h_f)/h_fg < 1 follows from h_out, and the
//! balances are one zone's: dM = ṁ_in - ṁ_out, dH - A L dP = ṁ_in h_in - ṁ_out h_out + Q.
//! L1 = L is a pseudo-state held still, and the second wall temperature a pseudo-state tracking
//! the first, so that the superheated zone can reappear from a consistent state.

use crate::fluid::{FluidError, Saturation};
use crate::params::Exchanger;
use crate::zone::{
    Carrier, TwoPhaseStorage, mean_void_fraction, secondary_counter_flow, single_phase_heat,
    two_phase_temperature, wall_rates, zivi_c,
};

/// Local columns of the refrigerant rows.
pub const COL_L1: usize = 0;
pub const COL_P: usize = 1;
pub const COL_H_OUT: usize = 2;
pub const COL_H_IN: usize = 3;

/// The evaporator's state.
#[derive(Debug, Clone, Copy)]
pub struct EvapState {
    pub l1: f64,
    pub p: f64,
    pub h_out: f64,
    pub tw: [f64; 2],
}

/// Boundary conditions.
#[derive(Debug, Clone, Copy)]
pub struct EvapInlet {
    pub m_in: f64,
    pub h_in: f64,
    pub m_out: f64,
    pub t_sec_in: f64,
    pub m_sec: f64,
    pub cp_sec: f64,
}

/// The evaluated balances.
#[derive(Debug, Clone)]
pub struct EvapBalance {
    /// Z rows over [L1, P, h_out, h_in].
    pub z: [[f64; 4]; 3],
    pub f: [f64; 3],
    /// Heat into the refrigerant per zone, W.
    pub q_ref: [f64; 2],
    /// Heat from the secondary into each wall, W.
    pub q_sec: [f64; 2],
    pub t_sec_out: f64,
    /// Refrigerant mass, kg.
    pub mass: f64,
    /// Refrigerant internal energy Σ A L_k (ρh - P), J.
    pub energy: f64,
    /// Per zone: mass A L ρ̄ (kg) and enthalpy content A L ρh̄ (J).
    pub zone_mass: [f64; 2],
    pub zone_enthalpy: [f64; 2],
    pub lengths: [f64; 2],
    pub sat: Saturation,
    pub x_in: f64,
    pub t_zone: [f64; 2],
}

#[derive(Debug, Clone, PartialEq)]
pub enum EvapError {
    Fluid(FluidError),
    /// Inlet not two-phase (quality given).
    InletQuality(f64),
    /// Flooded mode: outlet quality outside (inlet quality, upper bound) (value given).
    OutletQuality(f64),
}

/// Upper bound of the outlet quality the flooded mode extends to (a few kelvin of superheat
/// from the Zivi void-fraction formula continued past x = 1) before the two-zone form takes over.
pub const FLOODED_X_MAX: f64 = 1.03;

impl From<FluidError> for EvapError {
    fn from(e: FluidError) -> Self {
        EvapError::Fluid(e)
    }
}

pub fn evaluate(
    hx: &Exchanger,
    s: &EvapState,
    bc: &EvapInlet,
    sat: &Saturation,
) -> Result<EvapBalance, EvapError> {
    let a = hx.area();
    let l1 = s.l1;
    let l2 = hx.length - l1;
    let p = s.p;
    let hfg = sat.h_g - sat.h_f;

    // Zone 1, two-phase from the inlet quality to x = 1.
    let x_in = (bc.h_in - sat.h_f) / hfg;
    if !(x_in > 0.0 && x_in < 1.0) {
        return Err(EvapError::InletQuality(x_in));
    }
    let dx_dp = -(sat.dh_f_dp + x_in * (sat.dh_g_dp - sat.dh_f_dp)) / hfg;
    let dx_dh = 1.0 / hfg;
    let (c, dc_dp) = zivi_c(sat);
    let (g, dg_dc, dg_dx, _) = mean_void_fraction(c, x_in, 1.0);
    let dg_dp = dg_dc * dc_dp + dg_dx * dx_dp;
    let dg_dh = dg_dx * dx_dh;
    let tp = TwoPhaseStorage::new(sat, g);
    let drho1_dp = tp.drho_dp + tp.drho_dgamma * dg_dp;
    let drh1_dp = tp.drho_h_dp + tp.drho_h_dgamma * dg_dp;
    let m1 = [
        a * tp.rho,
        a * l1 * drho1_dp,
        0.0,
        a * l1 * tp.drho_dgamma * dg_dh,
    ];
    let u1 = [
        a * tp.rho_h,
        a * l1 * (drh1_dp - 1.0),
        0.0,
        a * l1 * tp.drho_h_dgamma * dg_dh,
    ];

    // Zone 2, superheated vapour at the mean enthalpy (h_g + h_out)/2.
    let h2 = 0.5 * (sat.h_g + s.h_out);
    let v2 = sat.vapour(h2)?;
    let drho2_dp = v2.drho_dp_h + v2.drho_dh_p * 0.5 * sat.dh_g_dp;
    let drho2_dh = v2.drho_dh_p * 0.5;
    let m2 = [-a * v2.rho, a * l2 * drho2_dp, a * l2 * drho2_dh, 0.0];
    let u2 = [
        -a * v2.rho * h2,
        a * l2 * (h2 * drho2_dp + v2.rho * 0.5 * sat.dh_g_dp - 1.0),
        a * l2 * (h2 * drho2_dh + v2.rho * 0.5),
        0.0,
    ];

    let t1 = two_phase_temperature(sat);
    let t2 = v2.t;
    // The vapour enters its zone at the dew temperature.
    let q_ref = [
        hx.ua_per_length(hx.alpha_tp) * l1 * (s.tw[0] - t1),
        single_phase_heat(
            hx.ua_per_length(hx.alpha_sh) * l2,
            bc.m_out,
            v2.cp,
            sat.t,
            s.tw[1],
        ),
    ];

    let mut z = [[0.0; 4]; 3];
    for j in 0..4 {
        z[0][j] = u1[j] - sat.h_g * m1[j];
        z[1][j] = u2[j] - sat.h_g * m2[j];
        z[2][j] = m1[j] + m2[j];
    }
    let f = [
        bc.m_in * (bc.h_in - sat.h_g) + q_ref[0],
        bc.m_out * (sat.h_g - s.h_out) + q_ref[1],
        bc.m_in - bc.m_out,
    ];

    // Secondary enters at the refrigerant outlet end: zone 2 first.
    let cap = bc.m_sec * bc.cp_sec;
    let ua = hx.ua_secondary();
    let share = [ua * l1 / hx.length, ua * l2 / hx.length];
    let (q_sec, t_sec_out) = secondary_counter_flow(bc.t_sec_in, cap, share, s.tw, [1, 0]);

    Ok(EvapBalance {
        z,
        f,
        q_ref,
        q_sec,
        t_sec_out,
        mass: a * (l1 * tp.rho + l2 * v2.rho),
        energy: a * (l1 * (tp.rho_h - p) + l2 * (v2.rho * h2 - p)),
        zone_mass: [a * l1 * tp.rho, a * l2 * v2.rho],
        zone_enthalpy: [a * l1 * tp.rho_h, a * l2 * v2.rho * h2],
        lengths: [l1, l2],
        sat: *sat,
        x_in,
        t_zone: [t1, t2],
    })
}

/// Wall temperature rates once dL1/dt is known. The wall crossing the boundary is booked at
/// the superheated zone's temperature (see `zone::wall_rates`).
pub fn wall_derivatives(hx: &Exchanger, s: &EvapState, b: &EvapBalance, dl1: f64) -> [f64; 2] {
    let q_net = [b.q_sec[0] - b.q_ref[0], b.q_sec[1] - b.q_ref[1]];
    wall_rates(
        hx.wall_capacity,
        hx.length,
        b.lengths,
        s.tw,
        q_net,
        [dl1],
        [Carrier::After],
    )
}

/// Balances of the flooded (all two-phase) evaporator, rows over [L1, P, h_out, h_in]:
/// energy, mass, and L1 held.
pub fn evaluate_flooded(
    hx: &Exchanger,
    s: &EvapState,
    bc: &EvapInlet,
    sat: &Saturation,
) -> Result<EvapBalance, EvapError> {
    let a = hx.area();
    let l = hx.length;
    let p = s.p;
    let hfg = sat.h_g - sat.h_f;
    let x_in = (bc.h_in - sat.h_f) / hfg;
    if !(x_in > 0.0 && x_in < 1.0) {
        return Err(EvapError::InletQuality(x_in));
    }
    let x_out = (s.h_out - sat.h_f) / hfg;
    if !(x_out > x_in + 1e-3 && x_out < FLOODED_X_MAX) {
        return Err(EvapError::OutletQuality(x_out));
    }
    let dxi_dp = -(sat.dh_f_dp + x_in * (sat.dh_g_dp - sat.dh_f_dp)) / hfg;
    let dxo_dp = -(sat.dh_f_dp + x_out * (sat.dh_g_dp - sat.dh_f_dp)) / hfg;
    let (c, dc_dp) = zivi_c(sat);
    let (g, dg_dc, dg_dx1, dg_dx2) = mean_void_fraction(c, x_in, x_out);
    let dg_dp = dg_dc * dc_dp + dg_dx1 * dxi_dp + dg_dx2 * dxo_dp;
    let tp = TwoPhaseStorage::new(sat, g);
    let m = [
        0.0,
        a * l * (tp.drho_dp + tp.drho_dgamma * dg_dp),
        a * l * tp.drho_dgamma * dg_dx2 / hfg,
        a * l * tp.drho_dgamma * dg_dx1 / hfg,
    ];
    let u = [
        0.0,
        a * l * (tp.drho_h_dp + tp.drho_h_dgamma * dg_dp - 1.0),
        a * l * tp.drho_h_dgamma * dg_dx2 / hfg,
        a * l * tp.drho_h_dgamma * dg_dx1 / hfg,
    ];
    let t1 = two_phase_temperature(sat);
    let q1 = hx.ua_per_length(hx.alpha_tp) * l * (s.tw[0] - t1);
    let z = [u, m, [1.0, 0.0, 0.0, 0.0]];
    let f = [
        bc.m_in * bc.h_in - bc.m_out * s.h_out + q1,
        bc.m_in - bc.m_out,
        0.0,
    ];
    let cap = bc.m_sec * bc.cp_sec;
    let (q_sec, t_sec_out) =
        secondary_counter_flow(bc.t_sec_in, cap, [hx.ua_secondary(), 0.0], s.tw, [1, 0]);
    Ok(EvapBalance {
        z,
        f,
        q_ref: [q1, 0.0],
        q_sec,
        t_sec_out,
        mass: a * l * tp.rho,
        energy: a * l * (tp.rho_h - p),
        zone_mass: [a * l * tp.rho, 0.0],
        zone_enthalpy: [a * l * tp.rho_h, 0.0],
        lengths: [l, 0.0],
        sat: *sat,
        x_in,
        t_zone: [t1, sat.t_f + x_out.min(1.0) * (sat.t - sat.t_f)],
    })
}

/// Wall rates in flooded mode: one wall over the whole length; the second wall temperature is a
/// pseudo-state following the first with time constant `tau_track`.
pub fn wall_derivatives_flooded(
    hx: &Exchanger,
    tau_track: f64,
    s: &EvapState,
    b: &EvapBalance,
) -> [f64; 2] {
    [
        (b.q_sec[0] - b.q_ref[0]) / hx.wall_capacity,
        (s.tw[0] - s.tw[1]) / tau_track,
    ]
}
