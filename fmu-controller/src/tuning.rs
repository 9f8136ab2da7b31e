//! Default gains by a stated, reproducible rule: SIMC on FOPDT models identified from the plant.
//!
//! SIMC (Skogestad, J. Process Control 13 (2003) 291-309), for `G(s) = K e^(-theta s)/(tau s + 1)`
//! and a closed-loop time constant `tau_c`:
//!
//! ```text
//! PI:  Kc = tau / (K (tau_c + theta)),  tau_I = min(tau, 4 (tau_c + theta))
//! ```
//!
//! [`simc_pid`] adds the improved-SIMC derivative `tau_D = theta / 3` (Grimholt & Skogestad,
//! J. Process Control 70 (2018) 36-46) but the defaults are PI on every loop: on the plant of
//! 20:33 UTC, whose `theta` was the effective delay of an inverse start, `tau_D = theta/3` moved
//! the inputs more for no gain (C1: IAVU of Av 40.5 against 16.7 with PI, same IAE) and C2's N
//! chattered on its 30 Hz limit; on the revision-2 plant `theta` is below 1 s on three channels,
//! so `tau_D = theta/3` is below one sample and would do nothing at Ts = 1 s.

//! Choices on top of SIMC, each for this plant:
//! - `tau_c = max(theta, 4 tau)` on both C1 (and default PI*) loops ([`TauCRule`]). Tight SIMC
//!   (`tau_c = theta`) asks for an arbitrarily fast loop when `theta` is near zero, as it is for
//!   TSH <- Av. The factor was fixed by C1's own closed-loop behaviour alone, as the smallest
//!   that kept C1 off the input limits (revision 1: factor 3 held N on 30 Hz for 47 s, 4 for
//!   0 s), and kept for revision 2, where it is re-checked (`identify --check`: C1 never on a
//!   limit; measured N within [33.4, 45.7] Hz, Av within [48.8, 56.6] %).
//! - C1 and PI* are tuned sequentially, fast loop first: TSH on its channel, Tsec_evap_out with
//!   the TSH loop closed. With that loop closed, a step in N reaches Tsec_evap_out directly
//!   (static share `lambda`, [`pairing_rga`]) and through the valve the TSH loop moves (share
//!   `1 - lambda`); the model of the closed channel has gain `K / lambda` and the `tau`, `theta`
//!   of the path carrying the larger share (here Tsec_evap_out <- Av, `1 - lambda` = 0.68), as for
//!   C2's decoupled loops. Tuned on the direct path's `tau` (5 s) the integral time was 30 times
//!   shorter than the response the loop actually sees.
//! - Set-point weights `b = 1`, `c = 0` on the C1 and PI* loops ([`DECENTRALIZED_B`]): plain
//!   SIMC, fixed before any learning result (benchmark.md §4, revision 2). Revision 1 chose
//!   b = 0.6 by the learning controllers' J, which made C1 a baseline tuned on the outcome it is
//!   compared with; that choice is withdrawn.
//! - C2 tunes each decoupled loop with unit gain (the static decoupler `G(0)^-1` makes every
//!   decoupled channel's static gain 1) on the `tau` and `theta` of the channel that carries the
//!   larger share of it (the larger relative gain of its row), `tau_c = max(theta, 3 tau)`, `b = 1`.

use crate::operating_point::{AV, N, TSEC, TSH};
use crate::pid::PidGains;
use serde::{Deserialize, Serialize};

/// First-order-plus-dead-time model `K e^(-theta s)/(tau s + 1)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fopdt {
    /// Steady-state gain (output unit per input unit, e.g. K/Hz).
    pub k: f64,
    /// Time constant (s).
    pub tau: f64,
    /// Dead time (s).
    pub theta: f64,
}

/// The four FOPDT channels of the plant at the nominal point, indexed `[output][input]`
/// with outputs `[TSEC, TSH]` and inputs `[AV, N]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlantModels {
    pub channel: [[Fopdt; 2]; 2],
}

/// Plant models identified from the plant's own open-loop steps at the nominal point, produced
/// on 2026-12-18 from `target/fmu/RefrigerationPlant.fmu` (revision 2: air-cooled condenser,
/// glycol transport) by
///
/// ```text
/// cargo run --release -p harness --example identify
/// ```
///
/// (steps Av +-2 % of nominal, N +-1 Hz; FOPDT least-squares fit of the odd part of the two
/// signs' responses; rounded to 4 significant digits). `identify -- --check` (run by
/// `scripts/test.sh`) fails when the plant no longer matches them within 5 %. Tsec_evap_out <- Av
/// carries the glycol's 8 s of plug flow in its dead time; TSH <- N starts inverse (-10 %) and
/// overshoots to 115 % (the evaporating pressure's fast mode); the two signs differ by less than
/// 6 % in gain and 7 % in `tau`.
pub const IDENTIFIED_MODELS: PlantModels = PlantModels {
    channel: [
        // Tsec_evap_out <- [Av, N]
        [
            Fopdt {
                k: -0.02909,
                tau: 20.17,
                theta: 13.33,
            },
            Fopdt {
                k: -0.006327,
                tau: 20.92,
                theta: 0.0,
            },
        ],
        // TSH <- [Av, N]
        [
            Fopdt {
                k: -0.9611,
                tau: 9.923,
                theta: 0.0,
            },
            Fopdt {
                k: 0.4393,
                tau: 1.139,
                theta: 0.7719,
            },
        ],
    ],
};

/// How the SIMC closed-loop time constant `tau_c` is chosen for each loop.
///
/// `tau_c = max(theta, factor tau)`: never faster than the dead time allows, and never faster
/// than `factor` times the open loop's own time constant, which bounds the proportional kick for
/// an error `e` to `Kc e = tau e / (K (tau_c + theta)) <= e / (K factor)`, `1/factor` of the
/// static move. The default factors (4 decentralized, 3 decoupled) are the measured choices
/// explained in the module doc.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TauCRule {
    /// Factor on `tau` of the C1 and PI* loops.
    pub decentralized: f64,
    /// Factor on `tau` of C2's decoupled loops.
    pub decoupled: f64,
}

impl Default for TauCRule {
    fn default() -> Self {
        Self {
            decentralized: 4.0,
            decoupled: 3.0,
        }
    }
}

impl TauCRule {
    /// `tau_c = max(theta, factor tau)`.
    pub fn tau_c(factor: f64, model: &Fopdt) -> f64 {
        model.theta.max(factor * model.tau)
    }

    pub fn describe(&self) -> String {
        format!(
            "tau_c = max(theta, {} tau) for C1 and PI*, max(theta, {} tau) for C2's decoupled loops",
            self.decentralized, self.decoupled
        )
    }
}

/// Default derivative filter factor and set-point weights of every default loop.
pub const DEFAULT_FILTER_N: f64 = 10.0;
/// Proportional set-point weight of the defaults (1: full proportional response to r).
pub const DEFAULT_B: f64 = 1.0;
/// Derivative set-point weight of the defaults (0: derivative on measurement, no kick).
pub const DEFAULT_C: f64 = 0.0;
/// Proportional set-point weight of the C1 and PI* loops: plain SIMC (module doc).
pub const DECENTRALIZED_B: f64 = 1.0;

fn check(model: &Fopdt, tau_c: f64) -> Result<(), String> {
    let ok = model.k.is_finite()
        && model.k != 0.0
        && model.tau.is_finite()
        && model.tau > 0.0
        && model.theta.is_finite()
        && model.theta >= 0.0
        && tau_c.is_finite()
        && tau_c + model.theta > 0.0;
    if ok {
        Ok(())
    } else {
        Err(format!(
            "SIMC needs K != 0, tau > 0, theta >= 0 and tau_c + theta > 0; got {model:?}, tau_c = {tau_c}"
        ))
    }
}

/// SIMC PI settings `(Kc, tau_I)`.
pub fn simc_pi_settings(model: &Fopdt, tau_c: f64) -> Result<(f64, f64), String> {
    check(model, tau_c)?;
    let kc = model.tau / (model.k * (tau_c + model.theta));
    let tau_i = model.tau.min(4.0 * (tau_c + model.theta));
    Ok((kc, tau_i))
}

/// SIMC PI as ideal-form gains.
pub fn simc_pi(model: &Fopdt, tau_c: f64) -> Result<PidGains, String> {
    let (kc, tau_i) = simc_pi_settings(model, tau_c)?;
    Ok(PidGains {
        kp: kc,
        ti: tau_i,
        td: 0.0,
        n: DEFAULT_FILTER_N,
        b: DEFAULT_B,
        c: DEFAULT_C,
    })
}

/// Improved-SIMC PID (series `tau_D = theta/3`) converted to ideal-form gains.
pub fn simc_pid(model: &Fopdt, tau_c: f64) -> Result<PidGains, String> {
    let (kc, tau_i) = simc_pi_settings(model, tau_c)?;
    let tau_d = model.theta / 3.0;
    let f = 1.0 + tau_d / tau_i;
    Ok(PidGains {
        kp: kc * f,
        ti: tau_i * f,
        td: tau_d / f,
        n: DEFAULT_FILTER_N,
        b: DEFAULT_B,
        c: DEFAULT_C,
    })
}

/// Steady-state gain matrix `[output][input]` of the models.
pub fn steady_state_gains(models: &PlantModels) -> [[f64; 2]; 2] {
    let c = &models.channel;
    [[c[0][0].k, c[0][1].k], [c[1][0].k, c[1][1].k]]
}

/// Static decoupler `D = G(0)^-1`, indexed `[input][output]`.
pub fn static_decoupler(g0: &[[f64; 2]; 2]) -> Result<[[f64; 2]; 2], String> {
    let det = g0[0][0] * g0[1][1] - g0[0][1] * g0[1][0];
    let scale = g0.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    if !det.is_finite() || det.abs() <= 1e-9 * scale * scale {
        return Err(format!(
            "steady-state gain matrix {g0:?} is singular (det = {det}): no static decoupler"
        ));
    }
    Ok([
        [g0[1][1] / det, -g0[0][1] / det],
        [-g0[1][0] / det, g0[0][0] / det],
    ])
}

/// Default gains of all three controllers, from the models by the SIMC rule with `tau_c` from
/// [`TauCRule::default`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DefaultTuning {
    /// C1 loops `[TSEC with N, TSH with Av]`, SIMC PI (a PID with `Td = 0`; see the module doc).
    pub c1: [PidGains; 2],
    /// C2 decoupled loops `[TSEC, TSH]`, SIMC PI on unit-gain channels.
    pub c2: [PidGains; 2],
    /// C2 static decoupler `[input][output]`.
    pub c2_decoupler: [[f64; 2]; 2],
    /// PI* loops: from [`default_tuning_with`] the C1 gains (the optimiser's start); from
    /// [`default_tuning`] on [`IDENTIFIED_MODELS`], [`OPTIMIZED_PI_STAR`].
    pub pi_star: [PidGains; 2],
}

/// [`default_tuning_with`] the default [`TauCRule`]; on [`IDENTIFIED_MODELS`] PI* is
/// [`OPTIMIZED_PI_STAR`] (optimised on the plant those models come from).
pub fn default_tuning(models: &PlantModels) -> Result<DefaultTuning, String> {
    let mut t = default_tuning_with(models, &TauCRule::default())?;
    if *models == IDENTIFIED_MODELS
        && let Some(p) = OPTIMIZED_PI_STAR
    {
        t.pi_star = p;
    }
    Ok(t)
}

/// PI* as `harness tune` found it on the plant of [`IDENTIFIED_MODELS`] (2026-12-18 00:42 UTC):
///
/// ```text
/// harness tune --max-iters 200   # from the PIstar start values = the C1 gains: J 1 -> 0.53536
///                                # (168 evaluations, 99 iterations: Nelder-Mead converged)
/// ```
///
/// J is against C1 with the default C1 gains, on the feasible standard scenario of revision 2.
/// `b` stays [`DECENTRALIZED_B`] (the optimiser varies Kp and Ti only). Both loops end stiffer
/// than C1's: the Tsec_evap_out loop by 1.4 in Kp and 1.6 in integral action, the TSH loop by
/// 4.7 in Kp with a third of the integral time.
pub const OPTIMIZED_PI_STAR: Option<[PidGains; 2]> = Some([
    PidGains {
        kp: -15.08522262030711,
        ti: 12.866836427444774,
        td: 0.0,
        n: DEFAULT_FILTER_N,
        b: DECENTRALIZED_B,
        c: DEFAULT_C,
    },
    PidGains {
        kp: -1.2183331548768823,
        ti: 3.072103568753986,
        td: 0.0,
        n: DEFAULT_FILTER_N,
        b: DECENTRALIZED_B,
        c: DEFAULT_C,
    },
]);

/// Relative gain `lambda` of the C1 pairing (Tsec_evap_out with N, TSH with Av) at steady state:
/// `g_TN g_HA / (g_TN g_HA - g_TA g_HN)`. Below 1 the loops help each other at steady state: with
/// the TSH loop closed, the Tsec_evap_out channel's gain is `g_TN / lambda` (Skogestad &
/// Postlethwaite, "Multivariable Feedback Control", 2nd ed. (2005), §10.6).
pub fn pairing_rga(models: &PlantModels) -> Result<f64, String> {
    let g = steady_state_gains(models);
    let diag = g[TSEC][N] * g[TSH][AV];
    let den = diag - g[TSEC][AV] * g[TSH][N];
    let lambda = diag / den;
    if !(lambda.is_finite() && lambda > 0.0) {
        return Err(format!(
            "the C1 pairing has relative gain {lambda} (gains {g:?}): decentralized integral \
             control on it is not stable"
        ));
    }
    Ok(lambda)
}

/// The default tuning with a given [`TauCRule`].
///
/// C1 and PI* are tuned sequentially, fast loop first: the TSH loop on its own channel; the slow
/// Tsec_evap_out loop on its channel with the TSH loop closed, whose steady-state gain is
/// `K / lambda` ([`pairing_rga`]). Tuning it on the open-loop `K` would make it `1/lambda` times
/// more aggressive than its `tau_c` says once the TSH loop acts.
pub fn default_tuning_with(models: &PlantModels, rule: &TauCRule) -> Result<DefaultTuning, String> {
    let lambda = pairing_rga(models)?;
    let tsec_n = &models.channel[TSEC][N];
    // With the TSH loop closed, N reaches Tsec_evap_out directly (share lambda) and through the
    // valve (share 1 - lambda): the larger share sets the dynamics.
    let carrier = if 1.0 - lambda > lambda {
        &models.channel[TSEC][AV]
    } else {
        tsec_n
    };
    let tsec_closed = Fopdt {
        k: tsec_n.k / lambda,
        ..*carrier
    };
    let tsh_av = &models.channel[TSH][AV];
    let decoupler = static_decoupler(&steady_state_gains(models))?;
    // Decoupled loop i reaches output i through every input j with static share
    // g_ij D_ji (the relative gain lambda_ij; the shares sum to 1): its dynamics are those of
    // the channel carrying the larger share.
    let decoupled = |i: usize| -> Fopdt {
        let share = |j: usize| models.channel[i][j].k * decoupler[j][i];
        let j = if share(AV) >= share(N) { AV } else { N };
        Fopdt {
            k: 1.0,
            ..models.channel[i][j]
        }
    };
    let (c2_tsec, c2_tsh) = (decoupled(TSEC), decoupled(TSH));
    let (dc, dd) = (rule.decentralized, rule.decoupled);
    let tc = TauCRule::tau_c;
    let decentralized = |m: &Fopdt| -> Result<PidGains, String> {
        Ok(PidGains {
            b: DECENTRALIZED_B,
            ..simc_pi(m, tc(dc, m))?
        })
    };
    let c1 = [decentralized(&tsec_closed)?, decentralized(tsh_av)?];
    Ok(DefaultTuning {
        c1,
        c2: [
            simc_pi(&c2_tsec, tc(dd, &c2_tsec))?,
            simc_pi(&c2_tsh, tc(dd, &c2_tsh))?,
        ],
        c2_decoupler: decoupler,
        pi_star: c1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simc_pi_matches_the_formulas_by_hand() {
        // K = -0.03 K/Hz, tau = 60 s, theta = 5 s, tau_c = 5 s:
        // Kc = 60 / (-0.03 * 10) = -200 Hz/K, tau_I = min(60, 40) = 40 s.
        let m = Fopdt {
            k: -0.03,
            tau: 60.0,
            theta: 5.0,
        };
        let g = simc_pi(&m, 5.0).unwrap();
        assert!((g.kp + 200.0).abs() < 1e-9, "{g:?}");
        assert!((g.ti - 40.0).abs() < 1e-12);
        assert_eq!(g.td, 0.0);
        // Slow loop: tau = 30, theta = 3, tau_c = 20: tau_I = min(30, 92) = 30, Kc = 30/(K 23).
        let m = Fopdt {
            k: -0.25,
            tau: 30.0,
            theta: 3.0,
        };
        let g = simc_pi(&m, 20.0).unwrap();
        assert!((g.kp - 30.0 / (-0.25 * 23.0)).abs() < 1e-9);
        assert!((g.ti - 30.0).abs() < 1e-12);
    }

    #[test]
    fn simc_pid_series_to_ideal_conversion_by_hand() {
        // TSH/Av: K = -0.25, tau = 30, theta = 3, tau_c = 3: Kc = 30 / (-0.25 * 6) = -20,
        // tau_I = min(30, 24) = 24, tau_D = 1. Ideal: f = 1 + 1/24 = 25/24,
        // Kp = -20 * 25/24 = -20.8333, Ti = 25, Td = 24/25 = 0.96.
        let m = Fopdt {
            k: -0.25,
            tau: 30.0,
            theta: 3.0,
        };
        let g = simc_pid(&m, 3.0).unwrap();
        assert!((g.kp + 20.0 * 25.0 / 24.0).abs() < 1e-9, "{g:?}");
        assert!((g.ti - 25.0).abs() < 1e-12);
        assert!((g.td - 0.96).abs() < 1e-12);
        // The ideal form reproduces the series form's polynomial: Kc (1 + s tau_D)(tau_I s + 1)
        // = Kp (Ti Td s^2 + Ti s + 1) with Kc/tau_I = Kp/Ti (same integral gain).
        assert!((-20.0 / 24.0 - g.kp / g.ti).abs() < 1e-12);
        assert!((-20.0 * 1.0 - g.kp * g.td).abs() < 1e-12);
    }

    #[test]
    fn decoupler_inverts_the_gain_matrix_and_signs_follow_physics() {
        let g0 = steady_state_gains(&IDENTIFIED_MODELS);
        let d = static_decoupler(&g0).unwrap();
        for (i, row) in g0.iter().enumerate() {
            for j in 0..2 {
                let prod: f64 = row.iter().zip(&d).map(|(g, dk)| g * dk[j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((prod - want).abs() < 1e-12, "G D = I fails at {i}{j}");
            }
        }
        let t = default_tuning(&IDENTIFIED_MODELS).unwrap();
        // Negative process gains -> negative controller gains on both C1 loops.
        assert!(t.c1[0].kp < 0.0 && t.c1[1].kp < 0.0);
        // Unit decoupled gains -> positive C2 loop gains.
        assert!(t.c2[0].kp > 0.0 && t.c2[1].kp > 0.0);
        assert_eq!(t.pi_star[0].td, 0.0);
        assert!(static_decoupler(&[[1.0, 2.0], [2.0, 4.0]]).is_err());
    }

    /// A plant with round numbers for the hand calculations below.
    fn round_models() -> PlantModels {
        let m = |k: f64, tau: f64, theta: f64| Fopdt { k, tau, theta };
        PlantModels {
            // g = [[-0.05, -0.01], [-0.5, 0.4]] ([TSEC, TSH] x [AV, N])
            channel: [
                [m(-0.05, 100.0, 4.0), m(-0.01, 200.0, 0.0)],
                [m(-0.5, 120.0, 80.0), m(0.4, 50.0, 60.0)],
            ],
        }
    }

    #[test]
    fn pairing_rga_by_hand_and_unstable_pairing_refused() {
        // lambda = g_TN g_HA / (g_TN g_HA - g_TA g_HN) = 0.005 / (0.005 - (-0.02)) = 0.2
        let lambda = pairing_rga(&round_models()).unwrap();
        assert!((lambda - 0.2).abs() < 1e-12, "{lambda}");
        // Flip g_TA: g_TN g_HA - g_TA g_HN = 0.005 - 0.02 < 0, lambda < 0: refused.
        let mut m = round_models();
        m.channel[TSEC][AV].k = 0.05;
        assert!(pairing_rga(&m).unwrap_err().contains("not stable"));
    }

    #[test]
    fn default_rule_by_hand_on_round_models() {
        let t = default_tuning(&round_models()).unwrap();
        // C1 TSH <- Av: K = -0.5, tau = 120, theta = 80, tau_c = max(80, 4 * 120) = 480:
        // Kc = 120 / (-0.5 * 560) = -0.42857, tau_I = min(120, 2240) = 120.
        assert!(
            (t.c1[TSH].kp + 120.0 / 280.0).abs() < 1e-12,
            "{:?}",
            t.c1[TSH]
        );
        assert!((t.c1[TSH].ti - 120.0).abs() < 1e-12);
        // C1 Tsec <- N with the TSH loop closed: K = -0.01 / 0.2 = -0.05; the valve path carries
        // 1 - 0.2 = 0.8 of it, so Tsec <- Av's tau = 100, theta = 4; tau_c = max(4, 400) = 400:
        // Kc = 100 / (-0.05 * 404) = -4.9505, tau_I = min(100, 1616) = 100.
        assert!(
            (t.c1[TSEC].kp + 100.0 / 20.2).abs() < 1e-9,
            "{:?}",
            t.c1[TSEC]
        );
        assert!((t.c1[TSEC].ti - 100.0).abs() < 1e-12);
        // Full proportional response to the reference on every loop (module doc).
        assert_eq!(
            [t.c1[0].b, t.c1[1].b, t.c2[0].b, t.c2[1].b],
            [1.0, 1.0, 1.0, 1.0]
        );
        assert_eq!([t.c1[0].td, t.c1[1].td, t.c2[0].td, t.c2[1].td], [0.0; 4]);
        assert_eq!(t.pi_star, t.c1);
        // C2: shares of row TSEC are the relative gains 0.8 (Av) and 0.2 (N): the Tsec loop uses
        // Tsec <- Av's tau = 100, theta = 4 with unit gain, tau_c = 300: Kc = 100/304, tau_I = 100.
        assert!(
            (t.c2[TSEC].kp - 100.0 / 304.0).abs() < 1e-12,
            "{:?}",
            t.c2[TSEC]
        );
        assert!((t.c2[TSEC].ti - 100.0).abs() < 1e-12);
        // Row TSH: shares 0.2 (Av) and 0.8 (N): TSH <- N's tau = 50, theta = 60, tau_c = 150:
        // Kc = 50/210, tau_I = min(50, 840) = 50.
        assert!(
            (t.c2[TSH].kp - 50.0 / 210.0).abs() < 1e-12,
            "{:?}",
            t.c2[TSH]
        );
        assert!((t.c2[TSH].ti - 50.0).abs() < 1e-12);
    }

    #[test]
    fn tau_c_rule_takes_the_larger_bound() {
        let m = Fopdt {
            k: 1.0,
            tau: 10.0,
            theta: 50.0,
        };
        assert_eq!(TauCRule::tau_c(3.0, &m), 50.0);
        assert_eq!(TauCRule::tau_c(3.0, &Fopdt { theta: 0.0, ..m }), 30.0);
        assert_eq!(TauCRule::default().decentralized, 4.0);
        // A near-zero dead time no longer gives an unbounded gain: Kc <= 1 / (K factor).
        let (kc, _) = simc_pi_settings(&Fopdt { theta: 1e-12, ..m }, 30.0).unwrap();
        assert!(kc <= 1.0 / 3.0 + 1e-12, "{kc}");
    }
}
