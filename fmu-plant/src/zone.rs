//! Pieces shared by the moving-boundary exchangers: the mean void fraction of a two-phase zone,
//! the counter-flow secondary chain (ε-NTU per zone) and the lumped walls with the term that
//! carries wall energy across a moving zone boundary.

use crate::fluid::Saturation;

/// Zivi's slip-ratio void fraction γ(x) = x / (x + (1 - x) c) with c = (ρ_g/ρ_f)^(2/3), averaged
/// over a quality interval that varies linearly along the zone (the standard moving-boundary
/// assumption). Returns (γ̄, ∂γ̄/∂c, ∂γ̄/∂x1, ∂γ̄/∂x2) for the interval [x1, x2].
///
/// Closed form: ∫ γ dx = F(x) = x/(1-c) - c/(1-c)² ln(c + (1-c) x).
pub fn mean_void_fraction(c: f64, x1: f64, x2: f64) -> (f64, f64, f64, f64) {
    let a = 1.0 - c;
    let f = |x: f64| x / a - c / (a * a) * (c + a * x).ln();
    let df_dc = |x: f64| {
        let q = c + a * x;
        x / (a * a) - (1.0 + c) / (a * a * a) * q.ln() - c * (1.0 - x) / (a * a * q)
    };
    let gamma = |x: f64| x / (x + (1.0 - x) * c);
    let dx = x2 - x1;
    let g = (f(x2) - f(x1)) / dx;
    let dg_dc = (df_dc(x2) - df_dc(x1)) / dx;
    // d/dx1 [(F(x2) - F(x1)) / (x2 - x1)] = (γ̄ - γ(x1)) / (x2 - x1).
    let dg_dx1 = (g - gamma(x1)) / dx;
    let dg_dx2 = (gamma(x2) - g) / dx;
    (g, dg_dc, dg_dx1, dg_dx2)
}

/// Slip parameter c = (ρ_g/ρ_f)^(2/3) of Zivi's correlation and dc/dP.
pub fn zivi_c(sat: &Saturation) -> (f64, f64) {
    let c = (sat.rho_g / sat.rho_f).powf(2.0 / 3.0);
    let dc = c * (2.0 / 3.0) * (sat.drho_g_dp / sat.rho_g - sat.drho_f_dp / sat.rho_f);
    (c, dc)
}

/// Storage of a two-phase zone per unit volume: mean density ρ̄, mean ρh, and their
/// derivatives with respect to P (through the saturation properties and c) and γ̄.
pub struct TwoPhaseStorage {
    pub rho: f64,
    pub rho_h: f64,
    /// ∂ρ̄/∂P with γ̄ held.
    pub drho_dp: f64,
    pub drho_h_dp: f64,
    /// ∂ρ̄/∂γ̄ = ρ_g - ρ_f.
    pub drho_dgamma: f64,
    pub drho_h_dgamma: f64,
}

impl TwoPhaseStorage {
    pub fn new(sat: &Saturation, gamma: f64) -> Self {
        let rf_hf = sat.rho_f * sat.h_f;
        let rg_hg = sat.rho_g * sat.h_g;
        Self {
            rho: sat.rho_f + gamma * (sat.rho_g - sat.rho_f),
            rho_h: rf_hf + gamma * (rg_hg - rf_hf),
            drho_dp: sat.drho_f_dp * (1.0 - gamma) + sat.drho_g_dp * gamma,
            drho_h_dp: (sat.drho_f_dp * sat.h_f + sat.rho_f * sat.dh_f_dp) * (1.0 - gamma)
                + (sat.drho_g_dp * sat.h_g + sat.rho_g * sat.dh_g_dp) * gamma,
            drho_dgamma: sat.rho_g - sat.rho_f,
            drho_h_dgamma: rg_hg - rf_hf,
        }
    }
}

/// Mean refrigerant temperature of a two-phase zone: the mean of bubble and dew temperature
/// (R404A glides by about 0.4-0.7 K).
pub fn two_phase_temperature(sat: &Saturation) -> f64 {
    0.5 * (sat.t + sat.t_f)
}

/// Heat into a single-phase refrigerant zone from its wall, W, as an ε-NTU exchange of the
/// zone's through-flow `m` (heat capacity rate m cp) entering at `t_in` against the wall at
/// `t_wall` with conductance `ua`. The mean-temperature form α A (T_w - T̄) lets the outlet cross
/// the wall temperature once the refrigerant-side NTU exceeds 2 (it does here: about 3 in the
/// superheated evaporator zone), which breaks the second law; this form keeps the outlet between
/// inlet and wall.
pub fn single_phase_heat(ua: f64, m: f64, cp: f64, t_in: f64, t_wall: f64) -> f64 {
    let c = m * cp;
    if c <= 0.0 {
        return 0.0;
    }
    c * (1.0 - (-ua / c).exp()) * (t_wall - t_in)
}

/// A secondary flux visiting zones in the given order (counter-flow: the reverse of the
/// refrigerant's), each zone an ε-NTU exchange with its wall. `ua_share[k]` is the zone's
/// conductance UA_sec L_k / L. Returns the heat into each wall (W, same indexing as the inputs)
/// and the outlet temperature.
pub fn secondary_counter_flow<const Z: usize>(
    t_in: f64,
    capacity_rate: f64,
    ua_share: [f64; Z],
    t_wall: [f64; Z],
    order: [usize; Z],
) -> ([f64; Z], f64) {
    let mut q = [0.0; Z];
    let mut t = t_in;
    for &k in &order {
        let eps = 1.0 - (-ua_share[k] / capacity_rate).exp();
        q[k] = eps * capacity_rate * (t - t_wall[k]);
        t -= q[k] / capacity_rate;
    }
    (q, t)
}

/// A secondary stream crossing the zones side by side (an air-cooled finned coil: the air passes
/// the coil once, and each zone gets the share `fraction[k]` = L_k / L of the stream and of the
/// conductance `ua`, all at the inlet temperature). Every zone then has the same NTU = ua / C,
/// so ε = 1 - exp(-ua / C). Returns the heat into each wall (W) and the mixed outlet temperature.
///
/// Why not counter-flow as for the glycol: a zone's lumped wall is one temperature, and a
/// desuperheating zone's wall must stay below the dew point for its vapour to reach saturation;
/// visited last by air already warmed by the condensing zone it could shed its heat only across
/// a fraction of a kelvin, and took two thirds of the coil (measured: 8.2 of 12 m).
pub fn secondary_cross_flow<const Z: usize>(
    t_in: f64,
    capacity_rate: f64,
    ua: f64,
    fraction: [f64; Z],
    t_wall: [f64; Z],
) -> ([f64; Z], f64) {
    let eps = 1.0 - (-ua / capacity_rate).exp();
    let mut q = [0.0; Z];
    let mut total = 0.0;
    for k in 0..Z {
        q[k] = eps * capacity_rate * fraction[k] * (t_in - t_wall[k]);
        total += q[k];
    }
    (q, t_in - total / capacity_rate)
}

/// Which neighbour's lumped wall temperature the wall material crossing a moving zone boundary
/// is booked at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Carrier {
    /// The zone before the boundary (refrigerant-flow order).
    Before,
    /// The zone after the boundary.
    After,
}

/// Wall temperature rates of Z lumped wall zones on a tube of total heat capacity `capacity` and
/// length `length`. `q_net[k]` is the heat into wall k (secondary in minus refrigerant out);
/// `s_dot[b]` the velocity of the boundary between zones b and b+1. The wall material crossing
/// boundary b is booked at the wall temperature of zone `carrier[b]`, in both directions, so the
/// total wall energy Σ C' L_k T_w,k changes only by Σ q_net and only the other zone's temperature
/// carries the motion term.
///
/// Why a fixed carrier and not upwind (the spec's starting point, used here before): the lumped
/// wall of a single-phase zone stands for a profile that runs from about the saturation
/// temperature at the boundary to near the secondary inlet temperature at the far end, and the
/// zone's outlet temperature (at NTU ≈ 3 it is within 5 % of the wall) is set by the far end.
/// Upwind booking mixed the cold wall a retreating two-phase zone leaves behind into the mean
/// of the whole superheated zone, so the outlet superheat first fell when the valve closed
/// (inverse start to -200 % and 150 s of effective delay, while opening gave a 16 s monotone
/// response). In the distributed wall that cold section sits upstream, where the vapour is near
/// saturation and exchanges little. Booking the crossing at the single-phase zone's temperature
/// puts the imbalance into the two-phase wall, whose refrigerant-side conductance is 15 to 20
/// times the vapour's, so it relaxes in seconds; the scheme is linear in ṡ (the same response
/// to either sign of a small step) and has no switch in the Jacobian. (Rasmussen's and McKinley
/// & Alleyne's wall equations, as we recall them, also put the boundary terms into the
/// two-phase walls only; not re-checked against the papers.)
pub fn wall_rates<const Z: usize, const B: usize>(
    capacity: f64,
    length: f64,
    lengths: [f64; Z],
    t_wall: [f64; Z],
    q_net: [f64; Z],
    s_dot: [f64; B],
    carrier: [Carrier; B],
) -> [f64; Z] {
    let c = capacity / length;
    let t_b = |b: usize| match carrier[b] {
        Carrier::Before => t_wall[b],
        Carrier::After => t_wall[b + 1],
    };
    let mut rate = [0.0; Z];
    for k in 0..Z {
        let mut e = q_net[k];
        // Right boundary of zone k (b = k), left boundary (b = k - 1).
        if k < B {
            e += c * (t_b(k) - t_wall[k]) * s_dot[k];
        }
        if k >= 1 {
            e -= c * (t_b(k - 1) - t_wall[k]) * s_dot[k - 1];
        }
        rate[k] = e / (c * lengths[k]);
    }
    rate
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gamma_bar_by_quadrature(c: f64, x1: f64, x2: f64) -> f64 {
        // Composite Simpson, independent of the closed form.
        let n = 2000;
        let hq = (x2 - x1) / n as f64;
        let g = |x: f64| x / (x + (1.0 - x) * c);
        let mut s = g(x1) + g(x2);
        for i in 1..n {
            let x = x1 + i as f64 * hq;
            s += if i % 2 == 1 { 4.0 } else { 2.0 } * g(x);
        }
        s * hq / 3.0 / (x2 - x1)
    }

    #[test]
    fn mean_void_fraction_matches_quadrature_and_its_derivatives() {
        for &(c, x1, x2) in &[
            (0.034, 0.3, 1.0),
            (0.2, 0.0, 1.0),
            (0.05, 0.6, 1.0),
            (0.034, 0.3, 0.85),
        ] {
            let (g, gc, gx, gx2) = mean_void_fraction(c, x1, x2);
            assert!((g - gamma_bar_by_quadrature(c, x1, x2)).abs() < 1e-9, "{g}");
            assert!(g > 0.0 && g < 1.0);
            let e = 1e-6;
            let fd_c = (mean_void_fraction(c + e, x1, x2).0 - mean_void_fraction(c - e, x1, x2).0)
                / (2.0 * e);
            assert!(
                (gc - fd_c).abs() < 1e-6 * fd_c.abs().max(1.0),
                "{gc} {fd_c}"
            );
            if x1 > 0.0 {
                let fd_x = (mean_void_fraction(c, x1 + e, x2).0
                    - mean_void_fraction(c, x1 - e, x2).0)
                    / (2.0 * e);
                assert!((gx - fd_x).abs() < 1e-6, "{gx} {fd_x}");
                // More vapour at the inlet, more void.
                assert!(gx > 0.0);
            }
            let fd_x2 = (mean_void_fraction(c, x1, x2 + e).0 - mean_void_fraction(c, x1, x2 - e).0)
                / (2.0 * e);
            assert!((gx2 - fd_x2).abs() < 1e-6, "{gx2} {fd_x2}");
            assert!(gx2 > 0.0);
            // Denser vapour relative to liquid (larger c) means less void at equal quality.
            assert!(gc < 0.0);
        }
    }

    #[test]
    fn counter_flow_conserves_energy_and_visits_in_order() {
        let (q, t_out) =
            secondary_counter_flow(253.15, 200.0, [40.0, 20.0], [240.0, 250.0], [1, 0]);
        // Energy: the flux loses exactly what the walls get.
        assert!(((253.15 - t_out) * 200.0 - (q[0] + q[1])).abs() < 1e-9);
        // Zone 1 first: its inlet is the flux inlet.
        let eps1 = 1.0 - (-20.0f64 / 200.0).exp();
        assert!((q[1] - eps1 * 200.0 * (253.15 - 250.0)).abs() < 1e-12);
        assert!(q[0] > 0.0 && q[1] > 0.0);
    }

    #[test]
    fn single_phase_outlet_stays_between_inlet_and_wall() {
        // 4.6 g/s of vapour (cp 800) entering at 236 K against a 251 K wall, NTU from 0.1 to 20.
        for ua in [0.37, 3.7, 11.0, 74.0] {
            let q = single_phase_heat(ua, 4.6e-3, 800.0, 236.0, 251.0);
            let t_out = 236.0 + q / (4.6e-3 * 800.0);
            assert!(q > 0.0 && t_out < 251.0 && t_out > 236.0, "{ua}: {t_out}");
        }
        // Small NTU: the mean-temperature limit ua (T_w - T_in).
        let q = single_phase_heat(1e-3, 4.6e-3, 800.0, 236.0, 251.0);
        assert!((q - 1e-3 * 15.0).abs() < 1e-3 * 15.0 * 2e-3);
        assert_eq!(single_phase_heat(1.0, 0.0, 800.0, 236.0, 251.0), 0.0);
    }

    #[test]
    fn wall_motion_term_conserves_wall_energy() {
        let cap = 1000.0;
        let len = 10.0;
        let lengths = [2.0, 5.0, 3.0];
        let tw = [320.0, 308.0, 304.0];
        let q = [5.0, -7.0, 1.0];
        let carriers = [
            [Carrier::Before, Carrier::After],
            [Carrier::After, Carrier::Before],
        ];
        for (s_dot, carrier) in [[0.1, -0.05], [-0.1, 0.2], [0.0, 0.0]]
            .into_iter()
            .flat_map(|s| carriers.map(|c| (s, c)))
        {
            let r = wall_rates(cap, len, lengths, tw, q, s_dot, carrier);
            // d/dt Σ C' L_k T_k = Σ C' (L_k dT_k + T_k dL_k), dL = [s1, s2 - s1, -s2].
            let dl = [s_dot[0], s_dot[1] - s_dot[0], -s_dot[1]];
            let c = cap / len;
            let de: f64 = (0..3)
                .map(|k| c * (lengths[k] * r[k] + tw[k] * dl[k]))
                .sum();
            assert!((de - (q[0] + q[1] + q[2])).abs() < 1e-9, "{de}");
        }
    }

    #[test]
    fn wall_motion_leaves_the_carrier_zone_alone_and_is_linear() {
        // Evaporator layout: two-phase (cold) then superheated, crossing booked at the latter.
        let (cap, len) = (9000.0, 10.0);
        let lengths = [5.0, 5.0];
        let tw = [237.6, 251.2];
        let q = [0.0, 0.0];
        let c = cap / len;
        for s in [0.02, -0.02] {
            let r = wall_rates(cap, len, lengths, tw, q, [s], [Carrier::After]);
            // The superheated wall does not see the motion ...
            assert_eq!(r[1], 0.0);
            // ... and the two-phase wall takes (T_w2 - T_w1) ṡ / L1, by hand.
            let expect = (tw[1] - tw[0]) * s / lengths[0];
            assert!((r[0] - expect).abs() < 1e-12, "{} {expect}", r[0]);
            // Wall energy: C' (L1 dTw1 + L2 dTw2 + (Tw1 - Tw2) ṡ) = 0 with no heat.
            let de = c * (lengths[0] * r[0] + lengths[1] * r[1] + (tw[0] - tw[1]) * s);
            assert!(de.abs() < 1e-9);
        }
        let up = wall_rates(cap, len, lengths, tw, q, [0.02], [Carrier::After]);
        let down = wall_rates(cap, len, lengths, tw, q, [-0.02], [Carrier::After]);
        // Odd in ṡ: opening and closing move the walls by the same amount, opposite signs.
        assert!((up[0] + down[0]).abs() < 1e-12);
    }
}
