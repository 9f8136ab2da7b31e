//! The committed default gains are what SIMC gives on the committed `IDENTIFIED_MODELS`, and the
//! XML that other tools read carries them. The expected values are recomputed here from the
//! formulas in `tuning`'s doc (PI, `tau_c = max(theta, 4 tau)` and `b = 1` for C1, Tsec loop on
//! `K / lambda` with the dynamics of the path carrying the larger share, C2 loops `tau_c =
//! max(theta, 3 tau)`, `b = 1`, on the channel with the larger relative gain), independently of
//! the crate's own functions. PI* is not a formula: the XML must carry `OPTIMIZED_PI_STAR`.

use fmi2::model_description::{ModelDescription, VariableType};
use fmu_controller::operating_point::{AV, N, TSEC, TSH};
use fmu_controller::tuning::{IDENTIFIED_MODELS, OPTIMIZED_PI_STAR, default_tuning};

const XML: &str = include_str!("../../modelDescription/PidLffcController.xml");

fn simc_pi(factor: f64, k: f64, tau: f64, theta: f64) -> (f64, f64) {
    let tau_c = theta.max(factor * tau);
    (tau / (k * (tau_c + theta)), tau.min(4.0 * (tau_c + theta)))
}

/// `NAME -> value` of every gain and decoupler entry, by hand.
fn expected() -> Vec<(String, f64)> {
    let c = &IDENTIFIED_MODELS.channel;
    let g = |o: usize, i: usize| c[o][i].k;
    let det = g(TSEC, AV) * g(TSH, N) - g(TSEC, N) * g(TSH, AV);
    let lambda = g(TSEC, N) * g(TSH, AV) / -det;
    // D = G^-1 [input][loop]
    let d = [
        [g(TSH, N) / det, -g(TSEC, N) / det],
        [-g(TSH, AV) / det, g(TSEC, AV) / det],
    ];
    // With the TSH loop closed the valve path carries 1 - lambda of the Tsec loop's gain.
    let dynamics = if 1.0 - lambda > lambda {
        c[TSEC][AV]
    } else {
        c[TSEC][N]
    };
    let tsh = c[TSH][AV];
    let c1_tsec = simc_pi(4.0, g(TSEC, N) / lambda, dynamics.tau, dynamics.theta);
    let c1_tsh = simc_pi(4.0, tsh.k, tsh.tau, tsh.theta);
    let pick = |o: usize| {
        let share_av = g(o, AV) * d[AV][o];
        let share_n = g(o, N) * d[N][o];
        assert!((share_av + share_n - 1.0).abs() < 1e-9, "shares sum to 1");
        let m = if share_av >= share_n {
            c[o][AV]
        } else {
            c[o][N]
        };
        simc_pi(3.0, 1.0, m.tau, m.theta)
    };
    let (c2_tsec, c2_tsh) = (pick(TSEC), pick(TSH));
    let mut v = Vec::new();
    let pi_star = match OPTIMIZED_PI_STAR {
        Some(p) => [(p[TSEC].kp, p[TSEC].ti), (p[TSH].kp, p[TSH].ti)],
        None => [c1_tsec, c1_tsh],
    };
    for (ctl, loops, b) in [
        ("C1", [c1_tsec, c1_tsh], 1.0),
        ("C2", [c2_tsec, c2_tsh], 1.0),
        ("PIstar", pi_star, 1.0),
    ] {
        for (name, (kp, ti)) in [("Tsec", loops[0]), ("TSH", loops[1])] {
            v.push((format!("{ctl}_{name}_Kp"), kp));
            v.push((format!("{ctl}_{name}_Ti"), ti));
            v.push((format!("{ctl}_{name}_b"), b));
            if ctl != "PIstar" {
                v.push((format!("{ctl}_{name}_Td"), 0.0));
            }
        }
    }
    v.push(("C2_D_Av_Tsec".into(), d[AV][TSEC]));
    v.push(("C2_D_Av_TSH".into(), d[AV][TSH]));
    v.push(("C2_D_N_Tsec".into(), d[N][TSEC]));
    v.push(("C2_D_N_TSH".into(), d[N][TSH]));
    v
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn default_tuning_of_the_identified_models_is_the_hand_calculation() {
    let t = default_tuning(&IDENTIFIED_MODELS).unwrap();
    let got = [
        ("C1_Tsec_Kp", t.c1[TSEC].kp),
        ("C1_Tsec_Ti", t.c1[TSEC].ti),
        ("C1_TSH_Kp", t.c1[TSH].kp),
        ("C1_TSH_Ti", t.c1[TSH].ti),
        ("C1_Tsec_b", t.c1[TSEC].b),
        ("C1_TSH_b", t.c1[TSH].b),
        ("C2_Tsec_b", t.c2[TSEC].b),
        ("PIstar_Tsec_Kp", t.pi_star[TSEC].kp),
        ("PIstar_TSH_Ti", t.pi_star[TSH].ti),
        ("C2_Tsec_Kp", t.c2[TSEC].kp),
        ("C2_Tsec_Ti", t.c2[TSEC].ti),
        ("C2_TSH_Kp", t.c2[TSH].kp),
        ("C2_TSH_Ti", t.c2[TSH].ti),
        ("C2_D_Av_Tsec", t.c2_decoupler[AV][TSEC]),
        ("C2_D_N_TSH", t.c2_decoupler[N][TSH]),
    ];
    let want = expected();
    for (name, v) in got {
        let w = want.iter().find(|(n, _)| n == name).unwrap().1;
        assert!(close(v, w), "{name}: default_tuning {v}, by hand {w}");
    }
    // Physics of the signs: raising N lowers Tsec_evap_out and opening Av lowers TSH, so both
    // C1 gains are negative; the decoupled loops see +1 and get positive gains.
    assert!(t.c1[TSEC].kp < 0.0 && t.c1[TSH].kp < 0.0);
    assert!(t.c2[TSEC].kp > 0.0 && t.c2[TSH].kp > 0.0);
}

#[test]
fn xml_start_values_are_the_hand_calculated_gains() {
    let md = ModelDescription::parse(XML).unwrap();
    let mut wrong = Vec::new();
    for (name, want) in expected() {
        let v = md
            .variable(&name)
            .unwrap_or_else(|| panic!("XML has no `{name}`"));
        let start = match &v.kind {
            VariableType::Real(a) => a.start.unwrap(),
            other => panic!("`{name}` is {other:?}"),
        };
        if !close(start, want) {
            wrong.push(format!("{name}: XML start {start}, by hand {want}"));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}
