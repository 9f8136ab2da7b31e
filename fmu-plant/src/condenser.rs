//! Three-zone moving-boundary condenser: superheated (L1), two-phase (L2), subcooled
//! (L3 = L - L1 - L2), states [L1, L2, Pc, h_out, Tw1, Tw2, Tw3].
//!
//! Zone energy in enthalpy form, E_k = dH_k - A L_k dP with H_k = A L_k ρh̄_k (the boundary work
//! included, see `evaporator`). With internal flows ṁ12 (at h_g) and ṁ23 (at h_f) eliminated from
//! the six zone balances:
//!   E1 - h_g dM1                 = ṁ_in (h_in - h_g) + Q1
//!   E2 + h_g dM1 + h_f dM3       = ṁ_in h_g - ṁ_out h_f + Q2
//!   E3 - h_f dM3                 = ṁ_out (h_f - h_out) + Q3
//!   dM1 + dM2 + dM3              = ṁ_in - ṁ_out
//! (from ṁ12 = ṁ_in - dM1/dt and ṁ23 = ṁ_out + dM3/dt). Columns [L1, L2, P, h_out, h_in]: the
//! superheated zone's mean enthalpy (h_in + h_g)/2 uses the inlet enthalpy, a state of the cycle.

use crate::fluid::{FluidError, Saturation};
use crate::params::Exchanger;
use crate::zone::{
    Carrier, TwoPhaseStorage, mean_void_fraction, secondary_cross_flow, single_phase_heat,
    two_phase_temperature, wall_rates, zivi_c,
};

pub const COL_L1: usize = 0;
pub const COL_L2: usize = 1;
pub const COL_P: usize = 2;
pub const COL_H_OUT: usize = 3;
pub const COL_H_IN: usize = 4;

#[derive(Debug, Clone, Copy)]
pub struct CondState {
    pub l1: f64,
    pub l2: f64,
    pub p: f64,
    pub h_out: f64,
    pub tw: [f64; 3],
}

#[derive(Debug, Clone, Copy)]
pub struct CondInlet {
    pub m_in: f64,
    pub h_in: f64,
    pub m_out: f64,
    pub t_sec_in: f64,
    pub m_sec: f64,
    pub cp_sec: f64,
}

#[derive(Debug, Clone)]
pub struct CondBalance {
    pub z: [[f64; 5]; 4],
    pub f: [f64; 4],
    pub q_ref: [f64; 3],
    pub q_sec: [f64; 3],
    pub t_sec_out: f64,
    pub mass: f64,
    /// Refrigerant internal energy Σ A L_k (ρh - P), J.
    pub energy: f64,
    /// Per zone: mass A L ρ̄ (kg) and enthalpy content A L ρh̄ (J).
    pub zone_mass: [f64; 3],
    pub zone_enthalpy: [f64; 3],
    pub lengths: [f64; 3],
    pub sat: Saturation,
    pub t_zone: [f64; 3],
    /// Outlet density (valve inlet), kg/m³.
    pub rho_out: f64,
    /// Outlet quality: 0 while the outlet is subcooled, above 0 while it flashes.
    pub x_out: f64,
}

/// `z3` is `outlet_zone(&sat, s.h_out)`, which the caller needs first for the valve.
pub fn evaluate(
    hx: &Exchanger,
    s: &CondState,
    bc: &CondInlet,
    sat: &Saturation,
    z3: &OutletZone,
) -> Result<CondBalance, FluidError> {
    let a = hx.area();
    let (l1, l2) = (s.l1, s.l2);
    let l3 = hx.length - l1 - l2;
    let p = s.p;

    // Zone 1: superheated vapour at (h_in + h_g)/2.
    let h1 = 0.5 * (bc.h_in + sat.h_g);
    let v1 = sat.vapour(h1)?;
    let drho1_dp = v1.drho_dp_h + v1.drho_dh_p * 0.5 * sat.dh_g_dp;
    let drho1_dhin = v1.drho_dh_p * 0.5;
    let m1 = [a * v1.rho, 0.0, a * l1 * drho1_dp, 0.0, a * l1 * drho1_dhin];
    let u1 = [
        a * v1.rho * h1,
        0.0,
        a * l1 * (h1 * drho1_dp + v1.rho * 0.5 * sat.dh_g_dp - 1.0),
        0.0,
        a * l1 * (h1 * drho1_dhin + v1.rho * 0.5),
    ];

    // Zone 2: two-phase over the whole quality range, so γ̄ depends on P only.
    let (c, dc_dp) = zivi_c(sat);
    let (g, dg_dc, _, _) = mean_void_fraction(c, 0.0, 1.0);
    let dg_dp = dg_dc * dc_dp;
    let tp = TwoPhaseStorage::new(sat, g);
    let m2 = [
        0.0,
        a * tp.rho,
        a * l2 * (tp.drho_dp + tp.drho_dgamma * dg_dp),
        0.0,
        0.0,
    ];
    let u2 = [
        0.0,
        a * tp.rho_h,
        a * l2 * (tp.drho_h_dp + tp.drho_h_dgamma * dg_dp - 1.0),
        0.0,
        0.0,
    ];

    // Zone 3: subcooled liquid at (h_f + h_out)/2, or, once the outlet reaches the bubble
    // point, its flashing continuation (see `outlet_zone`).
    let m3 = [
        -a * z3.rho,
        -a * z3.rho,
        a * l3 * z3.drho_dp,
        a * l3 * z3.drho_dh,
        0.0,
    ];
    let rh3 = z3.rho_h;
    let u3 = [
        -a * rh3,
        -a * rh3,
        a * l3 * (z3.drho_h_dp - 1.0),
        a * l3 * z3.drho_h_dh,
        0.0,
    ];
    let t_zone = [v1.t, two_phase_temperature(sat), z3.t];
    // Single-phase zones as ε-NTU exchanges of their through-flow: the vapour enters at the
    // discharge-line temperature, the liquid at the bubble temperature.
    let t_in = sat.vapour_t(bc.h_in)?;
    let q_ref = [
        single_phase_heat(
            hx.ua_per_length(hx.alpha_sh) * l1,
            bc.m_in,
            v1.cp,
            t_in,
            s.tw[0],
        ),
        hx.ua_per_length(hx.alpha_tp) * l2 * (s.tw[1] - t_zone[1]),
        single_phase_heat(
            hx.ua_per_length(hx.alpha_sc) * l3,
            bc.m_out,
            z3.cp,
            sat.t_f,
            s.tw[2],
        ),
    ];

    let mut z = [[0.0; 5]; 4];
    for j in 0..5 {
        z[0][j] = u1[j] - sat.h_g * m1[j];
        z[1][j] = u2[j] + sat.h_g * m1[j] + sat.h_f * m3[j];
        z[2][j] = u3[j] - sat.h_f * m3[j];
        z[3][j] = m1[j] + m2[j] + m3[j];
    }
    let f = [
        bc.m_in * (bc.h_in - sat.h_g) + q_ref[0],
        bc.m_in * sat.h_g - bc.m_out * sat.h_f + q_ref[1],
        bc.m_out * (sat.h_f - s.h_out) + q_ref[2],
        bc.m_in - bc.m_out,
    ];

    // Air crosses the coil once: each zone gets its length share of the stream at the inlet.
    let cap = bc.m_sec * bc.cp_sec;
    let fractions = [l1 / hx.length, l2 / hx.length, l3 / hx.length];
    let (q_sec, t_sec_out) =
        secondary_cross_flow(bc.t_sec_in, cap, hx.ua_secondary(), fractions, s.tw);

    Ok(CondBalance {
        z,
        f,
        q_ref,
        q_sec,
        t_sec_out,
        mass: a * (l1 * v1.rho + l2 * tp.rho + l3 * z3.rho),
        energy: a * (l1 * (v1.rho * h1 - p) + l2 * (tp.rho_h - p) + l3 * (rh3 - p)),
        zone_mass: [a * l1 * v1.rho, a * l2 * tp.rho, a * l3 * z3.rho],
        zone_enthalpy: [a * l1 * v1.rho * h1, a * l2 * tp.rho_h, a * l3 * rh3],
        lengths: [l1, l2, l3],
        sat: *sat,
        t_zone,
        rho_out: z3.rho_out,
        x_out: z3.x_out,
    })
}

/// Largest outlet quality of the flashing continuation; past it the step ends with Discard.
pub const FLASH_X_MAX: f64 = 0.2;

/// Storage per unit volume of the condenser's outlet zone (ρ̄, ρh̄ and their partial
/// derivatives in P and h_out), its temperature, the cp of its ε-NTU exchange, and the outlet
/// (valve inlet) density and quality.
#[derive(Debug, Clone, Copy)]
pub struct OutletZone {
    pub rho: f64,
    pub drho_dp: f64,
    pub drho_dh: f64,
    pub rho_h: f64,
    pub drho_h_dp: f64,
    pub drho_h_dh: f64,
    pub t: f64,
    pub cp: f64,
    pub rho_out: f64,
    /// Outlet quality, 0 while subcooled.
    pub x_out: f64,
}

/// Half-width of the enthalpy band over which the outlet zone blends from the liquid to the
/// flashing form, J/kg (about 0.3 K of subcooling). The two forms meet at h_f with different
/// slopes (the compressibility jumps at the bubble line); with that kink in the storage, the
/// step across it escaped the error control and lost 2e-6 kg (6e-6 of the charge) at each
/// crossing. Blended (C1), the charge error is the integrator's and scales with its tolerance.
pub const FLASH_BLEND: f64 = 500.0;

/// The outlet zone: subcooled liquid at the mean enthalpy (h_f + h_out)/2 while h_out < h_f;
/// beyond, the liquid flashing (the condensing pressure fell faster than the liquid cooled:
/// with 30 °C water the subcooling is only about 4 K, a 1 bar fall uses it up) as a two-phase
/// zone from x = 0 to x_out with the Zivi mean void fraction. Both forms hold saturated liquid
/// at h_out = h_f (ρ̄ → ρ_f, ρh̄ → ρ_f h_f) and are blended over ±`FLASH_BLEND`, so storage and
/// its partials are continuous and mass and energy stay exact through the change. The heat
/// exchange keeps the liquid's ε-NTU form with the saturated-liquid cp: at these small
/// qualities the flow is mostly liquid, and the form stays continuous, so nothing chatters
/// across the bubble line. The valve sees the homogeneous outlet density. Up to
/// `FLASH_X_MAX`, where the mostly-liquid picture ends.
pub fn outlet_zone(sat: &Saturation, h_out: f64) -> Result<OutletZone, FluidError> {
    let s = (h_out - (sat.h_f - FLASH_BLEND)) / (2.0 * FLASH_BLEND);
    if s <= 0.0 {
        return liquid_form(sat, h_out);
    }
    if s >= 1.0 {
        return flash_form(sat, h_out);
    }
    let (l, f) = (liquid_form(sat, h_out)?, flash_form(sat, h_out)?);
    // Smoothstep weight w(s), s = (h_out - h_f + δ) / 2δ, so ∂w/∂P = -w'(s) (dh_f/dP) / 2δ.
    let w = s * s * (3.0 - 2.0 * s);
    let dw_dh = 6.0 * s * (1.0 - s) / (2.0 * FLASH_BLEND);
    let dw_dp = -dw_dh * sat.dh_f_dp;
    let mix = |a: f64, b: f64| a + w * (b - a);
    Ok(OutletZone {
        rho: mix(l.rho, f.rho),
        drho_dp: mix(l.drho_dp, f.drho_dp) + dw_dp * (f.rho - l.rho),
        drho_dh: mix(l.drho_dh, f.drho_dh) + dw_dh * (f.rho - l.rho),
        rho_h: mix(l.rho_h, f.rho_h),
        drho_h_dp: mix(l.drho_h_dp, f.drho_h_dp) + dw_dp * (f.rho_h - l.rho_h),
        drho_h_dh: mix(l.drho_h_dh, f.drho_h_dh) + dw_dh * (f.rho_h - l.rho_h),
        t: mix(l.t, f.t),
        cp: mix(l.cp, f.cp),
        rho_out: mix(l.rho_out, f.rho_out),
        x_out: f.x_out.max(0.0),
    })
}

fn liquid_form(sat: &Saturation, h_out: f64) -> Result<OutletZone, FluidError> {
    let h3 = 0.5 * (sat.h_f + h_out);
    let v3 = sat.liquid(h3)?;
    let drho_dp = v3.drho_dp_h + v3.drho_dh_p * 0.5 * sat.dh_f_dp;
    let drho_dh = v3.drho_dh_p * 0.5;
    Ok(OutletZone {
        rho: v3.rho,
        drho_dp,
        drho_dh,
        rho_h: v3.rho * h3,
        drho_h_dp: h3 * drho_dp + v3.rho * 0.5 * sat.dh_f_dp,
        drho_h_dh: h3 * drho_dh + v3.rho * 0.5,
        t: v3.t,
        cp: v3.cp,
        rho_out: sat.liquid_rho(h_out)?,
        x_out: 0.0,
    })
}

/// The flashing form; inside the blend band it is also evaluated a little below h_f (x < 0),
/// where its formulas continue smoothly.
fn flash_form(sat: &Saturation, h_out: f64) -> Result<OutletZone, FluidError> {
    let hfg = sat.h_g - sat.h_f;
    let x = (h_out - sat.h_f) / hfg;
    if x > FLASH_X_MAX {
        return Err(FluidError {
            function: "condenser outlet",
            message: format!(
                "flashing condenser outlet at quality {x:.4} above the modelled {FLASH_X_MAX}"
            ),
        });
    }
    let dx_dp = -(sat.dh_f_dp + x * (sat.dh_g_dp - sat.dh_f_dp)) / hfg;
    let dx_dh = 1.0 / hfg;
    let (c, dc_dp) = zivi_c(sat);
    let (g, dg_dc, dg_dx) = mean_void_fraction_from_zero(c, x);
    let dg_dp = dg_dc * dc_dp + dg_dx * dx_dp;
    let tp = TwoPhaseStorage::new(sat, g);
    let sat_liquid = sat.liquid(sat.h_f)?;
    Ok(OutletZone {
        rho: tp.rho,
        drho_dp: tp.drho_dp + tp.drho_dgamma * dg_dp,
        drho_dh: tp.drho_dgamma * dg_dx * dx_dh,
        rho_h: tp.rho_h,
        drho_h_dp: tp.drho_h_dp + tp.drho_h_dgamma * dg_dp,
        drho_h_dh: tp.drho_h_dgamma * dg_dx * dx_dh,
        t: sat.t_f,
        cp: sat_liquid.cp,
        rho_out: 1.0 / (x / sat.rho_g + (1.0 - x) / sat.rho_f),
        x_out: x,
    })
}

/// Mean Zivi void fraction over [0, x] and its derivatives (γ̄, ∂γ̄/∂c, ∂γ̄/∂x). The closed
/// form divides by x, so for |x| < 1e-4 the series γ̄ = x/(2c) - a x²/(3c²) + a² x³/(4c³)
/// (a = 1 - c, relative error below (a x / c)³) replaces it.
fn mean_void_fraction_from_zero(c: f64, x: f64) -> (f64, f64, f64) {
    if x.abs() >= 1.0e-4 {
        let (g, dg_dc, _, dg_dx) = mean_void_fraction(c, 0.0, x);
        return (g, dg_dc, dg_dx);
    }
    let a = 1.0 - c;
    let g = x / (2.0 * c) - a * x * x / (3.0 * c * c) + a * a * x.powi(3) / (4.0 * c.powi(3));
    let dg_dx =
        1.0 / (2.0 * c) - 2.0 * a * x / (3.0 * c * c) + 3.0 * a * a * x * x / (4.0 * c.powi(3));
    let dg_dc = -x / (2.0 * c * c) + x * x * (c + 2.0 * a) / (3.0 * c.powi(3))
        - x.powi(3) * (2.0 * a * c + 3.0 * a * a) / (4.0 * c.powi(4));
    (g, dg_dc, dg_dx)
}

/// Wall temperature rates once dL1/dt and dL2/dt are known. Both boundaries book the crossing
/// wall at the single-phase neighbour's temperature (see `zone::wall_rates`).
pub fn wall_derivatives(
    hx: &Exchanger,
    s: &CondState,
    b: &CondBalance,
    dl1: f64,
    dl2: f64,
) -> [f64; 3] {
    let q_net = [
        b.q_sec[0] - b.q_ref[0],
        b.q_sec[1] - b.q_ref[1],
        b.q_sec[2] - b.q_ref[2],
    ];
    wall_rates(
        hx.wall_capacity,
        hx.length,
        b.lengths,
        s.tw,
        q_net,
        [dl1, dl1 + dl2],
        [Carrier::Before, Carrier::After],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fluid;

    #[test]
    fn void_fraction_series_meets_the_closed_form_and_its_small_quality_limit() {
        let c = 0.2;
        // At the switch-over point the series and the closed form agree.
        let x = 1.0e-4;
        // Just below the switch-over: the series.
        let (gs, gcs, gxs) = mean_void_fraction_from_zero(c, x * (1.0 - 1e-12));
        let (g, gc, _, gx) = mean_void_fraction(c, 0.0, x);
        assert!((gs - g).abs() < 1e-9 * g.max(1e-12) + 1e-12, "{gs} {g}");
        assert!((gcs - gc).abs() < 1e-5 * gc.abs(), "{gcs} {gc}");
        assert!((gxs - gx).abs() < 1e-5 * gx.abs(), "{gxs} {gx}");
        // Small x: γ ≈ x / c near the bubble line, so the mean over [0, x] is x / (2c).
        let (g, _, _) = mean_void_fraction_from_zero(c, 1e-7);
        assert!((g - 1e-7 / (2.0 * c)).abs() < 1e-6 * g);
        // Series derivatives against central differences.
        let (x, e) = (5.0e-5, 1.0e-9);
        let (_, gc, gx) = mean_void_fraction_from_zero(c, x);
        let fd_x = (mean_void_fraction_from_zero(c, x + e).0
            - mean_void_fraction_from_zero(c, x - e).0)
            / (2.0 * e);
        let fd_c = (mean_void_fraction_from_zero(c + 1e-6, x).0
            - mean_void_fraction_from_zero(c - 1e-6, x).0)
            / 2e-6;
        assert!((gx - fd_x).abs() < 1e-6 * gx, "{gx} {fd_x}");
        assert!((gc - fd_c).abs() < 1e-6 * gc.abs(), "{gc} {fd_c}");
    }

    #[test]
    fn outlet_zone_is_continuous_at_the_bubble_line_and_its_partials_are_right() {
        let sat = fluid::saturation(15.0e5).unwrap();
        // The two forms at the bubble line, and the blend on either side of its band.
        let below = liquid_form(&sat, sat.h_f).unwrap();
        let above = flash_form(&sat, sat.h_f + 1e-3).unwrap();
        // Both forms hold saturated liquid there: storage and valve density continuous.
        assert!(
            (below.rho - sat.rho_f).abs() < 1e-3 * sat.rho_f,
            "{}",
            below.rho
        );
        assert!((above.rho - below.rho).abs() < 1e-3 * sat.rho_f);
        assert!((above.rho_h - below.rho_h).abs() < 1e-3 * (sat.rho_f * sat.h_f).abs());
        assert!((above.rho_out - below.rho_out).abs() < 1e-3 * sat.rho_f);
        assert_eq!(below.x_out, 0.0);
        assert!(above.x_out > 0.0);
        for (h, expect) in [
            (
                sat.h_f - FLASH_BLEND - 1.0,
                liquid_form(&sat, sat.h_f - FLASH_BLEND - 1.0),
            ),
            (
                sat.h_f + FLASH_BLEND + 1.0,
                flash_form(&sat, sat.h_f + FLASH_BLEND + 1.0),
            ),
        ] {
            assert_eq!(outlet_zone(&sat, h).unwrap().rho, expect.unwrap().rho);
        }
        // Inside the band: partials of the blend against differences, in h and in P.
        for h in [sat.h_f - 300.0, sat.h_f, sat.h_f + 250.0] {
            let z = outlet_zone(&sat, h).unwrap();
            let (zp, zm) = (
                outlet_zone(&sat, h + 1.0).unwrap(),
                outlet_zone(&sat, h - 1.0).unwrap(),
            );
            let fd = (zp.rho - zm.rho) / 2.0;
            assert!(
                (z.drho_dh - fd).abs() < 1e-3 * fd.abs(),
                "{h}: {} {fd}",
                z.drho_dh
            );
            let fd = (zp.rho_h - zm.rho_h) / 2.0;
            assert!(
                (z.drho_h_dh - fd).abs() < 1e-3 * fd.abs(),
                "{h}: {} {fd}",
                z.drho_h_dh
            );
            let zp = outlet_zone(&fluid::saturation(15.0e5 + 20.0).unwrap(), h).unwrap();
            let zm = outlet_zone(&fluid::saturation(15.0e5 - 20.0).unwrap(), h).unwrap();
            let fd = (zp.rho - zm.rho) / 40.0;
            assert!(
                (z.drho_dp - fd).abs() < 2e-3 * fd.abs(),
                "{h}: {} {fd}",
                z.drho_dp
            );
            let fd = (zp.rho_h - zm.rho_h) / 40.0;
            assert!(
                (z.drho_h_dp - fd).abs() < 2e-3 * fd.abs(),
                "{h}: {} {fd}",
                z.drho_h_dp
            );
        }
        // Flashing: less dense than saturated liquid, and the partials match differences.
        let h = sat.h_f + 0.05 * (sat.h_g - sat.h_f);
        let z = outlet_zone(&sat, h).unwrap();
        assert!(z.rho < sat.rho_f && z.rho > sat.rho_g);
        assert!(z.rho_out < sat.rho_f);
        let dh = 1.0;
        let zp = outlet_zone(&sat, h + dh).unwrap();
        let zm = outlet_zone(&sat, h - dh).unwrap();
        let fd = (zp.rho - zm.rho) / (2.0 * dh);
        assert!(
            (z.drho_dh - fd).abs() < 1e-4 * fd.abs(),
            "{} {fd}",
            z.drho_dh
        );
        let fd = (zp.rho_h - zm.rho_h) / (2.0 * dh);
        assert!(
            (z.drho_h_dh - fd).abs() < 1e-4 * fd.abs(),
            "{} {fd}",
            z.drho_h_dh
        );
        // In P at fixed h_out (through the saturation properties and the quality).
        let dp = 50.0;
        let zp = outlet_zone(&fluid::saturation(15.0e5 + dp).unwrap(), h).unwrap();
        let zm = outlet_zone(&fluid::saturation(15.0e5 - dp).unwrap(), h).unwrap();
        let fd = (zp.rho - zm.rho) / (2.0 * dp);
        assert!(
            (z.drho_dp - fd).abs() < 1e-3 * fd.abs(),
            "{} {fd}",
            z.drho_dp
        );
        let fd = (zp.rho_h - zm.rho_h) / (2.0 * dp);
        assert!(
            (z.drho_h_dp - fd).abs() < 1e-3 * fd.abs(),
            "{} {fd}",
            z.drho_h_dp
        );
        // Beyond the modelled quality: an error, not a number.
        assert!(outlet_zone(&sat, sat.h_f + 0.3 * (sat.h_g - sat.h_f)).is_err());
    }
}
