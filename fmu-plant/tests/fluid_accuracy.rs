//! R404A tables against CoolProp 8.0.0 reference points (written by scripts/gen_fluid_tables.py
//! from its own random seed, off the table grid), plus the interpolant's own consistency:
//! derivatives against finite differences, continuity across cells, errors outside the range.
//! Run with `--nocapture` to see the measured maxima.

use fmu_plant::fluid::{self, r404a, secondary};

fn csv(name: &str) -> Vec<Vec<f64>> {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let rows: Vec<Vec<f64>> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1) // column names
        .map(|l| l.split(',').map(|w| w.parse().unwrap()).collect())
        .collect();
    assert!(rows.len() >= 1000, "{name}: only {} rows", rows.len());
    rows
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

#[derive(Default)]
struct Max(f64, String);
impl Max {
    fn put(&mut self, v: f64, at: impl FnOnce() -> String) {
        assert!(v.is_finite(), "non-finite error at {}", at());
        if v > self.0 {
            *self = Max(v, at());
        }
    }
    fn check(&self, what: &str, limit: f64) {
        println!(
            "max {what}: {:.3e} (limit {limit:.1e}) at {}",
            self.0, self.1
        );
        assert!(
            self.0 < limit,
            "{what}: {} >= {limit} at {}",
            self.0,
            self.1
        );
    }
}

#[test]
fn saturation_matches_coolprop() {
    let rows = csv("r404a_sat_ref.csv");
    let (mut t, mut h, mut rho, mut s) = (
        Max::default(),
        Max::default(),
        Max::default(),
        Max::default(),
    );
    for r in &rows {
        let &[p, tf, tg, rf, rg, hf, hg, sg] = r.as_slice() else {
            panic!("row")
        };
        let at = || format!("p = {p:.0} Pa");
        let sat = fluid::saturation(p).unwrap();
        t.put((sat.t - tg).abs().max((sat.t_f - tf).abs()), at);
        h.put(rel(sat.h_f, hf).max(rel(sat.h_g, hg)), at);
        rho.put(rel(sat.rho_f, rf).max(rel(sat.rho_g, rg)), at);
        s.put(rel(sat.s_g, sg), at);
    }
    println!("saturation: {} points", rows.len());
    t.check("|dT| K", 0.02);
    h.check("rel h", 5e-4);
    rho.check("rel rho", 1e-3);
    s.check("rel s_g", 5e-4);
}

#[test]
fn single_phase_matches_coolprop() {
    let rows = csv("r404a_single_ref.csv");
    let mut m: [Max; 6] = Default::default();
    for r in &rows {
        let &[phase, p, t, h, rho, s, cp, drho_dp, drho_dh] = r.as_slice() else {
            panic!("row")
        };
        let vap = phase == 1.0;
        let at = || {
            format!(
                "{} p = {p:.0} Pa, T = {t:.3} K",
                if vap { "vapour" } else { "liquid" }
            )
        };
        let st = if vap {
            fluid::vapour(p, h)
        } else {
            fluid::liquid(p, h)
        }
        .unwrap();
        let h_t = if vap {
            fluid::h_vapour_from_p_t(p, t)
        } else {
            fluid::h_liquid_from_p_t(p, t)
        }
        .unwrap();
        m[0].put((st.t - t).abs(), at);
        m[1].put(rel(h_t, h), at);
        m[2].put(rel(st.rho, rho), at);
        m[3].put(rel(st.s, s), at);
        m[4].put(rel(st.cp, cp), at);
        // Derivatives against CoolProp's analytic d(D)/d(P)|H and d(D)/d(H)|P, scaled by the
        // larger of the two terms a density change sees over 1 bar and 10 kJ/kg.
        let scale = (drho_dp * 1e5).abs().max((drho_dh * 1e4).abs());
        m[5].put(
            ((st.drho_dp_h - drho_dp) * 1e5)
                .abs()
                .max(((st.drho_dh_p - drho_dh) * 1e4).abs())
                / scale,
            at,
        );
    }
    println!("single phase: {} points", rows.len());
    m[0].check("|dT| K at (p, h)", 0.02);
    m[1].check("rel h at (p, T)", 5e-4);
    m[2].check("rel rho", 1e-3);
    m[3].check("rel s", 5e-4);
    m[4].check("rel cp", 1e-2);
    m[5].check("rel drho (p|h, h|p)", 1e-2);
}

#[test]
fn isentropic_discharge_matches_coolprop() {
    let rows = csv("r404a_isentropic_ref.csv");
    let (mut h, mut t, mut s) = (Max::default(), Max::default(), Max::default());
    for r in &rows {
        let &[ps, ts, s_ref, pd, h_is, t_is] = r.as_slice() else {
            panic!("row")
        };
        let at = || format!("{ps:.0} Pa, {ts:.2} K -> {pd:.0} Pa");
        // Suction entropy from the tables, then the discharge from the reference entropy.
        let suc = fluid::vapour(ps, fluid::h_vapour_from_p_t(ps, ts).unwrap()).unwrap();
        s.put(rel(suc.s, s_ref), at);
        let hd = fluid::h_from_p_s_vapour(pd, s_ref).unwrap();
        h.put(rel(hd, h_is), at);
        t.put((fluid::vapour(pd, hd).unwrap().t - t_is).abs(), at);
    }
    println!("isentropic: {} points", rows.len());
    s.check("rel s suction", 5e-4);
    h.check("rel h_is", 5e-4);
    t.check("|dT_is| K", 0.02);
}

/// Deterministic points over the whole table, including the margins.
fn sweep(mut f: impl FnMut(f64, f64, bool)) {
    let (p_lo, p_hi) = r404a::pressure_range();
    let mut seed = 0x9e3779b97f4a7c15u64;
    let mut u = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for k in 0..4000 {
        let p = p_lo * (p_hi / p_lo).powf(0.001 + 0.998 * u());
        let sat = fluid::saturation(p).unwrap();
        let vap = k % 2 == 0;
        let h = if vap {
            let top = fluid::h_vapour_from_p_t(p, 479.0).unwrap();
            sat.h_g + (top - sat.h_g) * (-0.015 + 1.01 * u())
        } else {
            // Up to 15 K below the bubble line and a little into the margin above it.
            let lo = fluid::h_liquid_from_p_t(p, (sat.t_f - 15.0).max(202.0)).unwrap();
            lo + (sat.h_f - lo) * (1.0 + 0.015) * u()
        };
        f(p, h, vap);
    }
}

#[test]
fn derivatives_are_those_of_the_values() {
    let (mut dp, mut dh, mut sat_d) = (Max::default(), Max::default(), Max::default());
    sweep(|p, h, vap| {
        let eval = |p: f64, h: f64| {
            if vap {
                fluid::vapour(p, h)
            } else {
                fluid::liquid(p, h)
            }
            .unwrap()
        };
        let st = eval(p, h);
        let (ep, eh) = (p * 1e-7, 1e-3);
        let (a, b) = (eval(p + ep, h), eval(p - ep, h));
        let (c, d) = (eval(p, h + eh), eval(p, h - eh));
        let at = || format!("vap {vap} p = {p:.1}, h = {h:.1}");
        // Relative to the size of the change over 1 bar / 1 kJ/kg so near-zero slopes are fair.
        let fd =
            |x: f64, y: f64, e: f64, an: f64, scale: f64| ((x - y) / (2.0 * e) - an).abs() / scale;
        let s_rho_p = st.drho_dp_h.abs().max(st.drho_dh_p.abs() * 1e3 / 1e5);
        dp.put(
            fd(a.rho, b.rho, ep, st.drho_dp_h, s_rho_p).max(fd(
                a.t,
                b.t,
                ep,
                st.dt_dp_h,
                st.dt_dp_h.abs().max(st.dt_dh_p * 1e-2),
            )),
            at,
        );
        dh.put(
            fd(
                c.rho,
                d.rho,
                eh,
                st.drho_dh_p,
                st.drho_dh_p.abs().max(st.drho_dp_h.abs() * 1e2),
            )
            .max(fd(c.t, d.t, eh, st.dt_dh_p, st.dt_dh_p)),
            at,
        );
        let (s, sa, sb) = (
            fluid::saturation(p).unwrap(),
            fluid::saturation(p + ep).unwrap(),
            fluid::saturation(p - ep).unwrap(),
        );
        let e = [
            fd(sa.t, sb.t, ep, s.dt_dp, s.dt_dp),
            fd(sa.t_f, sb.t_f, ep, s.dt_f_dp, s.dt_f_dp),
            fd(sa.h_f, sb.h_f, ep, s.dh_f_dp, s.dh_f_dp),
            fd(sa.h_g, sb.h_g, ep, s.dh_g_dp, s.dh_f_dp.abs()),
            fd(
                sa.rho_f,
                sb.rho_f,
                ep,
                s.drho_f_dp,
                s.drho_f_dp.abs().max(s.drho_g_dp),
            ),
            fd(sa.rho_g, sb.rho_g, ep, s.drho_g_dp, s.drho_g_dp),
        ];
        sat_d.put(e.into_iter().fold(0.0, f64::max), at);
    });
    dp.check("FD vs d/dp|h (T, rho)", 1e-4);
    dh.check("FD vs d/dh|p (T, rho)", 1e-4);
    sat_d.check("FD vs saturation d/dp", 1e-4);
}

#[test]
fn continuous_across_grid_cells() {
    // Step across every x-node of the 2-D grid (every 4th saturation node, ln p step 0.02) and
    // across y-nodes at one pressure: values and slopes must not jump.
    let (p_lo, p_hi) = r404a::pressure_range();
    let (mut jump_v, mut jump_d) = (Max::default(), Max::default());
    let eps = 1e-9;
    let dx = r404a::grid().0;
    let mut x = p_lo.ln() + dx;
    while x < p_hi.ln() - 0.01 {
        for vap in [true, false] {
            let (a, b) = ((x - eps).exp(), (x + eps).exp());
            let sat = fluid::saturation(a).unwrap();
            let h = if vap { sat.h_g + 20e3 } else { sat.h_f - 5e3 };
            let f = |p: f64| {
                if vap {
                    fluid::vapour(p, h)
                } else {
                    fluid::liquid(p, h)
                }
                .unwrap()
            };
            let (l, r) = (f(a), f(b));
            let at = || format!("vap {vap} ln p = {x:.3}");
            jump_v.put((l.t - r.t).abs().max(rel(l.rho, r.rho)), at);
            jump_d.put(
                rel(l.drho_dp_h, r.drho_dp_h)
                    .max(rel(l.dt_dh_p, r.dt_dh_p))
                    .max(rel(l.drho_dh_p, r.drho_dh_p)),
                at,
            );
            let (sl, sr) = (fluid::saturation(a).unwrap(), fluid::saturation(b).unwrap());
            jump_d.put(
                rel(sl.dh_g_dp, sr.dh_g_dp)
                    .max(rel(sl.drho_g_dp, sr.drho_g_dp))
                    .max(rel(sl.dt_dp, sr.dt_dp)),
                at,
            );
        }
        x += dx;
    }
    // Across every y-node at a few x-node pressures (where the spans are the node values).
    let (dx, ny_v, ny_l) = r404a::grid();
    let nx = ((p_hi.ln() - p_lo.ln()) / dx).round() as usize + 1;
    for k in [1, nx / 5, nx / 2, 3 * nx / 4, nx - 2] {
        let p = (p_lo.ln() + k as f64 * dx).exp();
        let sat = fluid::saturation(p).unwrap();
        let (span_v, span_l) = r404a::spans(p).unwrap();
        for (vap, ny) in [(true, ny_v), (false, ny_l)] {
            for j in 1..ny - 1 {
                let y = j as f64 / (ny - 1) as f64;
                let h = if vap {
                    sat.h_g + y * span_v
                } else {
                    sat.h_f - y * span_l
                };
                let f = |h: f64| {
                    if vap {
                        fluid::vapour(p, h)
                    } else {
                        fluid::liquid(p, h)
                    }
                    .unwrap()
                };
                let (l, r) = (f(h - 1e-6), f(h + 1e-6));
                let at = || format!("vap {vap} p = {p:.0}, y-node {j}");
                jump_v.put((l.t - r.t).abs().max(rel(l.rho, r.rho)), at);
                jump_d.put(
                    rel(l.drho_dp_h, r.drho_dp_h)
                        .max(rel(l.dt_dh_p, r.dt_dh_p))
                        .max(rel(l.drho_dh_p, r.drho_dh_p)),
                    at,
                );
            }
        }
    }
    jump_v.check("value jump at cell faces", 1e-6);
    jump_d.check("slope jump at cell faces", 1e-5);
}

#[test]
fn errors_outside_the_envelope_never_nan() {
    for p in [0.0, -1e5, 0.2e5, 40e5, f64::NAN, f64::INFINITY] {
        let e = fluid::saturation(p).unwrap_err();
        assert!(e.to_string().contains("pressure"), "{e}");
        assert!(fluid::vapour(p, 4e5).is_err() && fluid::liquid(p, 2e5).is_err());
        assert!(fluid::h_from_p_s_vapour(p, 1700.0).is_err());
    }
    let p = 2e5;
    let sat = fluid::saturation(p).unwrap();
    // Well inside the dome, far above the table, NaN enthalpy.
    for h in [0.5 * (sat.h_f + sat.h_g), 9e5, f64::NAN] {
        let e = fluid::vapour(p, h).unwrap_err();
        println!("{e}");
        assert!(fluid::liquid(p, h).is_err());
    }
    assert!(fluid::h_vapour_from_p_t(p, sat.t - 20.0).is_err());
    assert!(fluid::h_vapour_from_p_t(p, 700.0).is_err());
    assert!(fluid::h_liquid_from_p_t(p, sat.t_f + 5.0).is_err());
    assert!(fluid::h_from_p_s_vapour(p, sat.s_g - 100.0).is_err());
    // Everything that succeeds is finite, over the whole table and its margins.
    let mut n = 0;
    sweep(|p, h, vap| {
        let st = if vap {
            fluid::vapour(p, h)
        } else {
            fluid::liquid(p, h)
        }
        .unwrap();
        for v in [
            st.t,
            st.rho,
            st.drho_dp_h,
            st.drho_dh_p,
            st.dt_dp_h,
            st.dt_dh_p,
            st.s,
            st.cp,
        ] {
            assert!(v.is_finite(), "{p} {h} {st:?}");
        }
        assert!(st.cp > 0.0 && st.rho > 0.0 && st.dt_dh_p > 0.0);
        n += 1;
    });
    assert_eq!(n, 4000);
}

#[test]
fn compressor_discharge_is_inside_the_vapour_table() {
    // 1 bar, 60 K superheat -> 25 bar: CoolProp 8.0.0 gives h_is = 475932.3 J/kg (399.00 K);
    // with isentropic efficiency 0.7 h = 513133.5 J/kg (430.654 K), with 0.5 562735.1 J/kg
    // (472.362 K). The table reaches 480 K at every pressure.
    let t_suc = fluid::saturation(1e5).unwrap().t + 60.0;
    let suc = fluid::vapour(1e5, fluid::h_vapour_from_p_t(1e5, t_suc).unwrap()).unwrap();
    let h_is = fluid::h_from_p_s_vapour(25e5, suc.s).unwrap();
    assert!(rel(h_is, 475932.3320798437) < 1e-6, "{h_is}");
    for (h, t) in [
        (513133.502547717, 430.65442935555035),
        (562735.0631715481, 472.361914590923),
    ] {
        let d = fluid::vapour(25e5, h).unwrap();
        assert!((d.t - t).abs() < 1e-3, "{} vs {t}", d.t);
    }
}

#[test]
fn physics_signs() {
    // Higher pressure: higher saturation temperature, denser vapour, lighter liquid.
    let (a, b) = (
        fluid::saturation(2e5).unwrap(),
        fluid::saturation(15e5).unwrap(),
    );
    assert!(b.t > a.t && b.rho_g > a.rho_g && b.rho_f < a.rho_f);
    assert!(a.dt_dp > 0.0 && a.drho_g_dp > 0.0 && a.drho_f_dp < 0.0 && a.dh_g_dp > 0.0);
    // Latent heat positive; dew point above bubble point (CoolProp's pseudo-pure glide).
    assert!(a.h_g > a.h_f && a.t >= a.t_f);
    // Superheated vapour: density falls with h, rises with p; second law: s_is > s_g at h > h_g.
    let v = fluid::vapour(2e5, a.h_g + 30e3).unwrap();
    assert!(v.drho_dh_p < 0.0 && v.drho_dp_h > 0.0 && v.s > a.s_g && v.t > a.t);
    // Clausius-Clapeyron: dT/dp = T (v_g - v_f) / (h_g - h_f) (pure-fluid relation; within 2 %
    // for the small glide).
    let cc = a.t * (1.0 / a.rho_g - 1.0 / a.rho_f) / (a.h_g - a.h_f);
    assert!(rel(a.dt_dp, cc) < 0.02, "{} vs {cc}", a.dt_dp);
    let g = secondary::glycol(253.15).unwrap();
    assert!(g.cp > 2500.0 && g.cp < 4200.0 && g.rho > 1000.0);
}

#[test]
fn secondary_fluids_match_coolprop() {
    let rows = csv("secondary_ref.csv");
    let mut m: [Max; 4] = Default::default();
    for r in &rows {
        let &[fl, t, cp, rho, mu, k] = r.as_slice() else {
            panic!("row")
        };
        let at = || format!("{} T = {t:.3} K", if fl == 1.0 { "air" } else { "glycol" });
        let s = if fl == 1.0 {
            secondary::air(t)
        } else {
            secondary::glycol(t)
        }
        .unwrap();
        m[0].put(rel(s.cp, cp), at);
        m[1].put(rel(s.rho, rho), at);
        m[2].put(rel(s.mu, mu), at);
        m[3].put(rel(s.k, k), at);
        // The shorthands agree with the full evaluation inside the range.
        let short = if fl == 1.0 {
            secondary::air_cp(t)
        } else {
            secondary::glycol_cp(t)
        };
        assert_eq!(short, s.cp);
    }
    m[0].check("rel cp secondary", 5e-4);
    m[1].check("rel rho secondary", 1e-3);
    m[2].check("rel mu secondary", 1e-2);
    m[3].check("rel k secondary", 1e-3);
}
