//! Physics of the calibrated plant: steady state, conservation, signs, time constants, numerics.

use fmu_plant::cycle::{self, Mode, StateVector};
use fmu_plant::fluid;
use fmu_plant::params::{Inputs, Params, T_ZERO_CELSIUS};
use fmu_plant::plant::{ChargeDrift, Plant, design_guess, open_loop_poles, steady_state};

fn nominal_plant() -> Plant {
    let mut p = Plant::new(Params::nominal(), Inputs::nominal());
    p.initialize().expect("steady state at the nominal point");
    p
}

fn steady_outputs(u: &Inputs) -> cycle::Outputs {
    let p = Params::nominal();
    let g = design_guess(&p, u).unwrap();
    let x = steady_state(&p, u, &g).unwrap();
    cycle::outputs(&cycle::evaluate(&p, u, &x, Mode::default()).unwrap())
}

/// Runs the open-loop standard scenario and returns (Tsec_evap_out, TSH, charge) each second.
fn scenario(tol: f64) -> Vec<(f64, f64, f64)> {
    let mut params = Params::nominal();
    params.numerics.tol = tol;
    let mut plant = Plant::new(params, Inputs::nominal());
    plant.initialize().unwrap();
    let mut out = Vec::new();
    let o = plant.outputs().unwrap();
    out.push((o.tsec_evap_out, o.tsh, o.charge));
    for k in 0..1200 {
        let t = k as f64;
        plant.inputs.tc_sec_in = if t >= 450.0 { 28.0 } else { 30.0 } + T_ZERO_CELSIUS;
        plant.inputs.te_sec_in = if t >= 750.0 { -20.5 } else { -20.0 } + T_ZERO_CELSIUS;
        plant.step(1.0).unwrap();
        let o = plant.outputs().unwrap();
        out.push((o.tsec_evap_out, o.tsh, o.charge));
    }
    out
}

#[test]
fn steady_state_at_the_nominal_point_meets_the_published_design_point() {
    // benchmark.md §1, revision 2 (the benchmark's Table 4 and the fitted reconstruction).
    let o = nominal_plant().outputs().unwrap();
    let tsec = o.tsec_evap_out - T_ZERO_CELSIUS;
    assert!((tsec - -22.15).abs() <= 0.05, "Tsec_evap_out {tsec}");
    assert!((o.tsh - 14.65).abs() <= 0.2, "TSH {}", o.tsh);
    assert!((0.8e5..=1.25e5).contains(&o.pe), "Pe {}", o.pe);
    assert!((440.0..=470.0).contains(&o.q_evap), "Q_evap {}", o.q_evap);
    // Refrigerant flow "near 5 g/s": CoolProp's enthalpies give 101 kJ/kg of cooling per kg
    // here, so 444 W take 4.3 g/s (the fitted reconstruction's 5.1 g/s used 87 kJ/kg).
    assert!((4.0e-3..=5.2e-3).contains(&o.m_ref), "m {}", o.m_ref);
    // Condensing: the published 36 °C (16.6 bar) is out of reach of a counter- or cross-flow
    // coil whose air leaves at 35.7 °C (params.rs); the calibrated plant condenses at 17.3 bar.
    assert!((16.6e5..=17.6e5).contains(&o.pc), "Pc {}", o.pc);
    // The air stream carries the condenser heat: ΔT = Q_cond / (ṁ cp), cp of air 1006 J/(kg K).
    let u = Inputs::nominal();
    let rise = o.tc_sec_out - u.tc_sec_in;
    let by_hand = o.q_cond / (0.150 * 1006.0);
    assert!(
        (rise - by_hand).abs() < 0.01 * by_hand,
        "{rise} vs {by_hand}"
    );
    assert!((5.0..=7.0).contains(&rise), "air rise {rise}");
    // Closed cycle in steady state: valve and compressor flows agree.
    assert!((o.m_valve - o.m_ref).abs() < 1e-9 * o.m_ref);
}

#[test]
fn steady_state_energy_balance_closes() {
    let o = nominal_plant().outputs().unwrap();
    let lhs = o.q_evap + o.w_comp;
    let rhs = o.q_cond + o.q_loss;
    assert!((lhs - rhs).abs() < 0.005 * lhs, "{lhs} vs {rhs}");
    // Secondary side by hand: Q_evap = ṁ cp ΔT with the model's own cp.
    let e = nominal_plant().evaluation().unwrap();
    let u = Inputs::nominal();
    let by_hand = u.me_sec * e.cp_evap_sec * (u.te_sec_in - o.tsec_evap_out);
    assert!((by_hand - o.q_evap).abs() < 1e-9 * o.q_evap);
}

#[test]
fn zone_balances_match_finite_differences_of_mass_and_energy() {
    // Independent of how Z was assembled: move the state along dx/dt and difference the
    // exchanger's total mass and internal energy computed from properties directly.
    let plant = nominal_plant();
    let p = plant.params;
    let u = plant.inputs;
    let mut x = plant.state();
    // Off the steady state so that every rate is non-zero.
    x[cycle::ix::E_TW1] += 1.0;
    x[cycle::ix::C_TW2] -= 0.5;
    x[cycle::ix::E_L1] -= 0.2;
    x[cycle::ix::H_DL] += 3000.0;
    let e = cycle::evaluate(&p, &u, &x, Mode::default()).unwrap();
    let dx = cycle::derivatives(&p, &u, &x, Mode::default()).unwrap();
    let eps = 1e-4;
    let ep = cycle::evaluate(&p, &u, &(x + dx * eps), Mode::default()).unwrap();
    let em = cycle::evaluate(&p, &u, &(x - dx * eps), Mode::default()).unwrap();
    let d = |a: f64, b: f64| (a - b) / (2.0 * eps);
    let dm_e = d(ep.evap.mass, em.evap.mass);
    let dm_c = d(ep.cond.mass, em.cond.mass);
    let du_e = d(ep.evap.energy, em.evap.energy);
    let du_c = d(ep.cond.energy, em.cond.energy);
    let h_in_e = x[cycle::ix::C_H];
    let h_out_e = x[cycle::ix::E_H];
    let flux_m_e = e.m_valve - e.comp.m;
    let flux_u_e = e.m_valve * h_in_e - e.comp.m * h_out_e + e.evap.q_ref.iter().sum::<f64>();
    let flux_u_c =
        e.comp.m * x[cycle::ix::H_DL] - e.m_valve * h_in_e + e.cond.q_ref.iter().sum::<f64>();
    let scale_m = e.comp.m;
    assert!(
        (dm_e - flux_m_e).abs() < 1e-6 * scale_m,
        "{dm_e} {flux_m_e}"
    );
    assert!(
        (dm_c + flux_m_e).abs() < 1e-6 * scale_m,
        "{dm_c} {}",
        -flux_m_e
    );
    let scale_u = e.comp.m * 1e5;
    assert!(
        (du_e - flux_u_e).abs() < 1e-5 * scale_u,
        "{du_e} {flux_u_e}"
    );
    assert!(
        (du_c - flux_u_c).abs() < 1e-5 * scale_u,
        "{du_c} {flux_u_c}"
    );
    // Wall energy: d/dt Σ C' L_k T_k = Σ (Q_sec - Q_ref).
    let wall = |ev: &cycle::Evaluation, xs: &StateVector| {
        let ce = p.evap.wall_capacity / p.evap.length;
        let cc = p.cond.wall_capacity / p.cond.length;
        ce * (ev.evap.lengths[0] * xs[3] + ev.evap.lengths[1] * xs[4])
            + cc * (ev.cond.lengths[0] * xs[9]
                + ev.cond.lengths[1] * xs[10]
                + ev.cond.lengths[2] * xs[11])
    };
    let dw = d(wall(&ep, &(x + dx * eps)), wall(&em, &(x - dx * eps)));
    let qw: f64 = (0..2)
        .map(|k| e.evap.q_sec[k] - e.evap.q_ref[k])
        .sum::<f64>()
        + (0..3)
            .map(|k| e.cond.q_sec[k] - e.cond.q_ref[k])
            .sum::<f64>();
    assert!((dw - qw).abs() < 1e-4 * 100.0, "{dw} {qw}");
}

#[test]
fn each_zone_satisfies_its_own_mass_and_enthalpy_balance() {
    // Per zone, with the internal flows recovered from the zone masses:
    // d(A L ρh̄)/dt - A L dP/dt = Σ ṁ h + Q (the energy balance with boundary work P dV/dt).
    let plant = nominal_plant();
    let p = plant.params;
    let u = plant.inputs;
    let mut x = plant.state();
    x[cycle::ix::E_TW2] += 1.5;
    x[cycle::ix::C_TW1] -= 2.0;
    x[cycle::ix::C_L1] += 0.3;
    x[cycle::ix::E_P] += 2000.0;
    let e = cycle::evaluate(&p, &u, &x, Mode::default()).unwrap();
    let dx = cycle::derivatives(&p, &u, &x, Mode::default()).unwrap();
    let eps = 1e-4;
    let ep = cycle::evaluate(&p, &u, &(x + dx * eps), Mode::default()).unwrap();
    let em = cycle::evaluate(&p, &u, &(x - dx * eps), Mode::default()).unwrap();
    let d = |a: f64, b: f64| (a - b) / (2.0 * eps);
    let scale = e.comp.m * 1e5 * 1e-5;
    // Evaporator.
    let (ae, se) = (p.evap.area(), e.evap.sat);
    let dm: Vec<f64> = (0..2)
        .map(|k| d(ep.evap.zone_mass[k], em.evap.zone_mass[k]))
        .collect();
    let dh: Vec<f64> = (0..2)
        .map(|k| d(ep.evap.zone_enthalpy[k], em.evap.zone_enthalpy[k]))
        .collect();
    let dpe = dx[cycle::ix::E_P];
    let m12 = e.m_valve - dm[0];
    let h_in = x[cycle::ix::C_H];
    let lhs1 = dh[0] - ae * e.evap.lengths[0] * dpe;
    let rhs1 = e.m_valve * h_in - m12 * se.h_g + e.evap.q_ref[0];
    let lhs2 = dh[1] - ae * e.evap.lengths[1] * dpe;
    let rhs2 = m12 * se.h_g - e.comp.m * x[cycle::ix::E_H] + e.evap.q_ref[1];
    assert!(
        (lhs1 - rhs1).abs() < scale,
        "evaporator zone 1: {lhs1} vs {rhs1}"
    );
    assert!(
        (lhs2 - rhs2).abs() < scale,
        "evaporator zone 2: {lhs2} vs {rhs2}"
    );
    assert!((dm[1] - (m12 - e.comp.m)).abs() < 1e-6 * e.comp.m);
    // Condenser.
    let (ac, sc) = (p.cond.area(), e.cond.sat);
    let dm: Vec<f64> = (0..3)
        .map(|k| d(ep.cond.zone_mass[k], em.cond.zone_mass[k]))
        .collect();
    let dh: Vec<f64> = (0..3)
        .map(|k| d(ep.cond.zone_enthalpy[k], em.cond.zone_enthalpy[k]))
        .collect();
    let dpc = dx[cycle::ix::C_P];
    let m12 = e.comp.m - dm[0];
    let m23 = e.m_valve + dm[2];
    let w = |k: usize| dh[k] - ac * e.cond.lengths[k] * dpc;
    let r1 = e.comp.m * x[cycle::ix::H_DL] - m12 * sc.h_g + e.cond.q_ref[0];
    let r2 = m12 * sc.h_g - m23 * sc.h_f + e.cond.q_ref[1];
    let r3 = m23 * sc.h_f - e.m_valve * x[cycle::ix::C_H] + e.cond.q_ref[2];
    assert!(
        (w(0) - r1).abs() < scale,
        "condenser zone 1: {} vs {r1}",
        w(0)
    );
    assert!(
        (w(1) - r2).abs() < scale,
        "condenser zone 2: {} vs {r2}",
        w(1)
    );
    assert!(
        (w(2) - r3).abs() < scale,
        "condenser zone 3: {} vs {r3}",
        w(2)
    );
    assert!((dm[1] - (m12 - m23)).abs() < 1e-6 * e.comp.m);
}

#[test]
fn flooded_evaporator_satisfies_its_one_zone_balances() {
    // Flood the evaporator (Av 100 %, N 30 Hz for a few seconds), then check at that state:
    // dM/dt = ṁ_in - ṁ_out and d(A L ρh̄)/dt - A L dP/dt = ṁ_in h_in - ṁ_out h_out + Q.
    let mut plant = nominal_plant();
    plant.inputs.av = 100.0;
    plant.inputs.n = 30.0;
    while !plant.mode.evap_flooded {
        plant.step(0.5).unwrap();
    }
    plant.step(0.5).unwrap();
    let (p, u, x, mode) = (plant.params, plant.inputs, plant.state(), plant.mode);
    let e = cycle::evaluate(&p, &u, &x, mode).unwrap();
    let dx = cycle::derivatives(&p, &u, &x, mode).unwrap();
    assert_eq!(dx[cycle::ix::E_L1], 0.0);
    let eps = 1e-4;
    let ep = cycle::evaluate(&p, &u, &(x + dx * eps), mode).unwrap();
    let em = cycle::evaluate(&p, &u, &(x - dx * eps), mode).unwrap();
    let dm = (ep.evap.mass - em.evap.mass) / (2.0 * eps);
    let dh = (ep.evap.zone_enthalpy[0] - em.evap.zone_enthalpy[0]) / (2.0 * eps);
    let lhs = dh - p.evap.area() * p.evap.length * dx[cycle::ix::E_P];
    let rhs = e.m_valve * x[cycle::ix::C_H] - e.comp.m * x[cycle::ix::E_H] + e.evap.q_ref[0];
    assert!(
        (dm - (e.m_valve - e.comp.m)).abs() < 1e-6 * e.comp.m,
        "{dm}"
    );
    assert!((lhs - rhs).abs() < e.comp.m, "{lhs} vs {rhs}");
    // The pseudo wall temperature relaxes towards the real one.
    let gap = x[cycle::ix::E_TW1] - x[cycle::ix::E_TW2];
    assert!(dx[cycle::ix::E_TW2] * gap >= 0.0);
}

#[test]
fn constant_inputs_hold_the_steady_state() {
    let mut plant = nominal_plant();
    let o0 = plant.outputs().unwrap();
    let mut worst: f64 = 0.0;
    for _ in 0..1200 {
        plant.step(1.0).unwrap();
        let o = plant.outputs().unwrap();
        worst = worst
            .max((o.tsec_evap_out - o0.tsec_evap_out).abs())
            .max((o.tsh - o0.tsh).abs());
    }
    println!("largest drift over 1200 s: {worst:e} K");
    assert!(worst < 0.01, "drift {worst} K");
}

#[test]
fn raising_n_lowers_tsec_and_raises_tsh_opening_av_lowers_tsh() {
    let u0 = Inputs::nominal();
    let o0 = steady_outputs(&u0);
    let mut un = u0;
    un.n += 2.0;
    let on = steady_outputs(&un);
    println!(
        "N +2 Hz: ΔTsec {:+.4} K, ΔTSH {:+.4} K",
        on.tsec_evap_out - o0.tsec_evap_out,
        on.tsh - o0.tsh
    );
    assert!(on.tsec_evap_out < o0.tsec_evap_out);
    assert!(on.tsh > o0.tsh);
    let mut ua = u0;
    ua.av += 5.0;
    let oa = steady_outputs(&ua);
    println!("Av +5 %: ΔTSH {:+.4} K", oa.tsh - o0.tsh);
    assert!(oa.tsh < o0.tsh);
}

#[test]
fn charge_is_conserved_and_halving_the_tolerance_changes_little() {
    let a = scenario(1e-6);
    // Against the parameter (the steady state meets it to Newton's tolerance, and every step
    // ends with the projection onto it).
    let q0 = Params::nominal().charge;
    let drift = a
        .iter()
        .map(|s| ((s.2 - q0) / q0).abs())
        .fold(0.0, f64::max);
    println!("largest relative charge drift: {drift:e}");
    assert!(drift < 1e-9);
    let b = scenario(0.5e-6);
    let mut worst: f64 = 0.0;
    for (sa, sb) in a.iter().zip(&b) {
        worst = worst.max((sa.0 - sb.0).abs()).max((sa.1 - sb.1).abs());
    }
    println!("largest change from halving the tolerance: {worst:e} K");
    assert!(worst < 1e-3);
    // The disturbances act: Te_sec_in down 0.5 K lowers the outlet.
    assert!(a[1200].0 < a[749].0);
}

/// benchmark.md §1: charge conservation measured on the integrator's own results, before
/// `plant::project_charge` puts the state back on the charge (the figures the plant's
/// documentation reports).
#[test]
fn the_integrators_own_charge_drift_is_small_before_the_projection() {
    let mut plant = nominal_plant();
    for k in 0..1200 {
        let t = k as f64;
        plant.inputs.tc_sec_in = if t >= 450.0 { 28.0 } else { 30.0 } + T_ZERO_CELSIUS;
        plant.inputs.te_sec_in = if t >= 750.0 { -20.5 } else { -20.0 } + T_ZERO_CELSIUS;
        plant.inputs.av = 48.79 + if t >= 300.0 { 3.0 } else { 0.0 };
        plant.inputs.n = 36.45 + if t >= 100.0 { 2.0 } else { 0.0 };
        plant.step(1.0).unwrap();
    }
    let d = plant.charge_drift;
    println!(
        "charge drift before the projection: largest per step {:e}, sum over {} steps {:e}",
        d.max_step, d.count, d.sum
    );
    assert_eq!(d.count, 1200);
    assert!(
        d.max_step > 0.0,
        "the measurement sees the integrator's error"
    );
    // Measured: 8.2e-10 per step at most, 1.2e-8 summed; the spec asks below 1e-6 for a run.
    assert!(d.max_step < 1e-8, "per step {:e}", d.max_step);
    assert!(d.sum < 1e-6, "over the run {:e}", d.sum);
}

/// The valve closed from 48.79 % to 10 % in one step: the condenser drains into its flash blend
/// band, where the error control alone let one communication step drift the charge by 8.7e-6.
#[test]
fn a_valve_closing_to_its_limit_keeps_the_charge_drift_inside_the_bound() {
    let mut plant = nominal_plant();
    plant.inputs.av = 10.0;
    for _ in 0..600 {
        plant.step(1.0).unwrap();
    }
    let d = plant.charge_drift;
    println!(
        "valve to 10 %: drift largest per step {:e}, summed {:e}, {} steps retried",
        d.max_step, d.sum, d.retries
    );
    assert!(d.sum < 1e-6, "over the run {:e}", d.sum);
    assert!(d.max_step < 1e-8, "per step {:e}", d.max_step);
    assert!(d.retries > 0);
}

/// benchmark.md revision 2: the published operating envelope runs. 50 seeded random
/// piecewise-constant runs over Av 10-100 %, N 30-50 Hz and Table 1's disturbance ranges
/// (`fmu_plant::envelope`); 95 % must finish their 600 s, none with a non-finite output, and
/// the flooded evaporator's two-phase suction is visited (it is modelled, not refused).
#[test]
fn ninety_five_percent_of_random_runs_over_the_published_envelope_finish() {
    let runs: Vec<_> = (0..50).map(fmu_plant::envelope::run_envelope).collect();
    let finished = runs.iter().filter(|r| r.ended.is_none()).count();
    for (seed, r) in runs.iter().enumerate() {
        if let Some(why) = &r.ended {
            println!("seed {seed} ended at {:.1} s: {why}", r.time);
        }
        assert!(r.all_finite, "seed {seed}: a non-finite output");
    }
    // benchmark.md §1: the charge drift before the projections below 1e-6 over any run. The
    // error control alone let single steps drift by up to 9e-6 here (a condenser outlet in the
    // flash blend band); steps over the budget are taken again at a tighter tolerance.
    for (seed, r) in runs.iter().enumerate() {
        let d = r.charge_drift;
        println!(
            "seed {seed}: charge drift largest per step {:.2e}, summed {:.2e}, {} steps retried",
            d.max_step, d.sum, d.retries
        );
        assert!(d.sum < 1e-6, "seed {seed}: drift {:e} over the run", d.sum);
        // A step the retries could not bring under the budget is kept: none takes a hundredth
        // of the run's bound.
        assert!(
            d.max_step < 1e-8,
            "seed {seed}: {:e} in one step",
            d.max_step
        );
    }
    let retried = runs.iter().filter(|r| r.charge_drift.retries > 0).count();
    assert!(
        retried > 0,
        "no run needed a retry: the test no longer sees the hard steps"
    );
    let wet = runs.iter().filter(|r| r.wet_suction_seconds > 0.0).count();
    println!("{finished} of 50 finished; {wet} visited a two-phase suction");
    assert!(finished >= 48, "{finished} of 50 finished");
    assert!(wet >= 10, "{wet} runs with a wet suction");
}

/// 600 s under a discrete PI pair (TSH by Av, Tsec_evap_out by N, Ts = 1 s) with reference
/// steps: the inputs change at every communication point, as in the benchmark's loops, where
/// the integrator keeps its Jacobian across steps. Returns (Tsec_evap_out, TSH) per second and
/// the charge drift.
fn closed_loop(tol: f64) -> (Vec<(f64, f64)>, ChargeDrift) {
    let mut params = Params::nominal();
    params.numerics.tol = tol;
    let mut plant = Plant::new(params, Inputs::nominal());
    plant.initialize().unwrap();
    let o0 = plant.outputs().unwrap();
    let (u0, y0) = (
        (plant.inputs.av, plant.inputs.n),
        (o0.tsec_evap_out, o0.tsh),
    );
    let (mut i_av, mut i_n) = (0.0, 0.0);
    let mut out = Vec::new();
    for k in 0..600 {
        let t = k as f64;
        let o = plant.outputs().unwrap();
        out.push((o.tsec_evap_out, o.tsh));
        let r_tsec = y0.0 - if t >= 100.0 { 0.3 } else { 0.0 };
        let r_tsh = y0.1 - if t >= 300.0 { 2.5 } else { 0.0 };
        let (e_tsec, e_tsh) = (r_tsec - o.tsec_evap_out, r_tsh - o.tsh);
        i_av += e_tsh / 30.0;
        i_n += e_tsec / 300.0;
        plant.inputs.av = (u0.0 - 1.5 * (e_tsh + i_av)).clamp(10.0, 100.0);
        plant.inputs.n = (u0.1 - 15.0 * (e_tsec + i_n)).clamp(30.0, 50.0);
        plant.step(1.0).unwrap();
    }
    (out, plant.charge_drift)
}

#[test]
fn in_closed_loop_the_outputs_hold_to_a_tight_reference_and_to_a_halved_tolerance() {
    let (a, drift) = closed_loop(1e-6);
    let worst = |b: &[(f64, f64)]| {
        a.iter()
            .zip(b)
            .map(|(p, q)| (p.0 - q.0).abs().max((p.1 - q.1).abs()))
            .fold(0.0, f64::max)
    };
    let halved = worst(&closed_loop(0.5e-6).0);
    let tight = worst(&closed_loop(1e-9).0);
    println!("closed loop: halving the tolerance {halved:e} K, against tol 1e-9 {tight:e} K");
    assert!(halved < 1e-3 && tight < 1e-3);
    // benchmark.md §1 in a loop whose inputs move at every step (many short transients: the
    // error control alone summed 2e-6 over C1's benchmark run).
    println!(
        "closed loop: charge drift largest per step {:e}, summed {:e}, {} steps retried",
        drift.max_step, drift.sum, drift.retries
    );
    assert!(drift.sum < 1e-6, "over the run {:e}", drift.sum);
    // The loops act: TSH follows its reference down.
    assert!((a[599].1 - (a[0].1 - 2.5)).abs() < 0.3, "{}", a[599].1);
}

fn rise_time_63(y: &[f64], y0: f64, y_inf: f64, dt: f64) -> f64 {
    let k = y
        .iter()
        .position(|v| (v - y0) / (y_inf - y0) >= 1.0 - (-1.0f64).exp())
        .expect("response reaches 63 %");
    (k + 1) as f64 * dt
}

#[test]
fn every_channel_settles_within_100_s_and_the_linearised_plant_is_stable() {
    // benchmark.md §1, revision 2: every channel's dominant time constant below 100 s.
    type Change = fn(&mut Inputs);
    let cases: [(&str, Change); 2] = [
        ("Av +5 %", |u: &mut Inputs| u.av += 5.0),
        ("N +2 Hz", |u: &mut Inputs| u.n += 2.0),
    ];
    for (name, change) in cases {
        let mut plant = nominal_plant();
        let o0 = plant.outputs().unwrap();
        change(&mut plant.inputs);
        let o_inf = steady_outputs(&plant.inputs);
        let (mut ys, mut yt) = (Vec::new(), Vec::new());
        for _ in 0..1500 {
            plant.step(1.0).unwrap();
            let o = plant.outputs().unwrap();
            ys.push(o.tsec_evap_out);
            yt.push(o.tsh);
        }
        // The simulated response settles on the steady-state solver's answer.
        assert!((ys[1499] - o_inf.tsec_evap_out).abs() < 2e-3);
        assert!((yt[1499] - o_inf.tsh).abs() < 2e-3);
        let tau_s = rise_time_63(&ys, o0.tsec_evap_out, o_inf.tsec_evap_out, 1.0);
        let tau_t = rise_time_63(&yt, o0.tsh, o_inf.tsh, 1.0);
        println!(
            "{name}: Tsec_evap_out gain {:+.4} K, 63 % at {tau_s} s; TSH gain {:+.4} K, 63 % at \
             {tau_t} s",
            o_inf.tsec_evap_out - o0.tsec_evap_out,
            o_inf.tsh - o0.tsh
        );
        assert!(tau_s <= 100.0, "{name}: Tsec_evap_out 63 % at {tau_s} s");
        assert!(tau_t <= 100.0, "{name}: TSH 63 % at {tau_t} s");
    }
    // One pole is zero (the charge invariant), the rest stable and faster than 100 s.
    let poles = open_loop_poles(&nominal_plant()).unwrap();
    assert_eq!(
        poles.iter().filter(|p| p.0.abs() < 1e-6).count(),
        1,
        "{poles:?}"
    );
    assert!(poles.iter().all(|p| p.0 < 1e-6));
    let slowest = poles.iter().filter(|p| p.0 < -1e-6).map(|p| -1.0 / p.0);
    assert!(slowest.fold(0.0, f64::max) < 100.0, "{poles:?}");
}

#[test]
fn restored_copy_continues_bit_identically() {
    let mut a = nominal_plant();
    a.inputs.n = 40.0;
    for _ in 0..5 {
        a.step(1.0).unwrap();
    }
    let mut b = a.clone();
    for _ in 0..10 {
        a.step(1.0).unwrap();
        b.step(1.0).unwrap();
    }
    assert_eq!(a.x.map(f64::to_bits), b.x.map(f64::to_bits));
    assert_eq!(a.solver.h.to_bits(), b.solver.h.to_bits());
    assert_eq!(a.solver.h_first.to_bits(), b.solver.h_first.to_bits());
    let bits = |p: &Plant| p.solver.jac.map(|j| j.map(f64::to_bits));
    assert_eq!(bits(&a), bits(&b));
    let pending = |p: &Plant| {
        p.solver.pending.map(|q| {
            (
                q.h.to_bits(),
                q.dx.map(f64::to_bits),
                q.residual.map(f64::to_bits),
            )
        })
    };
    assert_eq!(pending(&a), pending(&b));
}

#[test]
fn wide_open_valve_at_low_speed_floods_the_evaporator_and_never_gives_nan() {
    let mut plant = nominal_plant();
    let q0 = plant.params.charge;
    plant.inputs.av = 100.0;
    plant.inputs.n = 30.0;
    let mut failure = None;
    for _ in 0..600 {
        match plant.step(1.0) {
            Ok(()) => {
                let o = plant.outputs().unwrap();
                assert!(o.tsh.is_finite() && o.tsec_evap_out.is_finite());
                assert!(((o.charge - q0) / q0).abs() < 1e-9, "charge {}", o.charge);
            }
            Err(f) => {
                failure = Some(f);
                break;
            }
        }
    }
    // Superheat is lost within seconds: the evaporator must have switched to flooded mode.
    assert!(plant.switches >= 1);
    match failure {
        Some(f) => {
            println!("stopped after {} zone switch(es): {f}", plant.switches);
            // A clear message naming what happened, the time, and a finite state there.
            assert!(
                f.message.contains("compressor") || f.message.contains("zone"),
                "{}",
                f.message
            );
            assert!(plant.x.iter().all(|v| v.is_finite()));
            assert!(f.time > 0.0 && f.time < 600.0);
        }
        None => println!("ran 600 s with {} zone switch(es)", plant.switches),
    }
}

/// The valve almost shut starves the evaporator: Pe falls near 0.45 bar and the superheat
/// climbs; the plant runs on. With 60 °C air as well the condensing pressure leaves the property
/// table: the step ends with a message in words (not a debug dump) that says where and when,
/// from a finite state.
#[test]
fn nearly_shut_valve_runs_and_leaving_the_tables_ends_with_a_readable_message() {
    let mut plant = nominal_plant();
    plant.inputs.av = 10.0;
    plant.inputs.n = 30.0;
    for _ in 0..600 {
        plant.step(1.0).unwrap();
        assert!(plant.outputs().unwrap().tsh.is_finite());
    }
    assert!(plant.outputs().unwrap().tsh > 30.0);
    plant.inputs.n = 50.0;
    plant.inputs.tc_sec_in = 60.0 + T_ZERO_CELSIUS;
    let mut failure = None;
    for _ in 0..600 {
        match plant.step(1.0) {
            Ok(()) => assert!(plant.outputs().unwrap().tsh.is_finite()),
            Err(f) => {
                failure = Some(f);
                break;
            }
        }
    }
    let f = failure.expect("the condensing pressure leaves the tables within 600 s");
    assert!(
        f.message.contains("outside the R404A table range"),
        "{}",
        f.message
    );
    assert!(!f.message.contains("FluidError {"), "{}", f.message);
    assert!(f.time > 600.0, "t = {}", f.time);
    assert!(plant.x.iter().all(|v| v.is_finite()));
}

#[test]
fn evaporator_floods_and_recovers_conserving_charge() {
    // Av 70 % floods the evaporator within about a minute and a half; back at the nominal
    // inputs the superheated zone reappears and the plant returns to its steady state.
    let mut plant = nominal_plant();
    let o0 = plant.outputs().unwrap();
    let q0 = plant.params.charge;
    plant.inputs.av = 70.0;
    let mut flooded_seen = false;
    let mut worst_charge: f64 = 0.0;
    let mut copy_at_flood = None;
    for k in 0..1500 {
        if k == 120 {
            plant.inputs = Inputs::nominal();
        }
        plant.step(1.0).unwrap();
        let o = plant.outputs().unwrap();
        worst_charge = worst_charge.max(((o.charge - q0) / q0).abs());
        if plant.mode.evap_flooded {
            flooded_seen = true;
            // In flooded mode the outlet is at most slightly superheated.
            assert!(o.tsh < 5.0 && o.evap_lengths[1] == 0.0);
            if copy_at_flood.is_none() {
                copy_at_flood = Some(plant.clone());
            }
        }
    }
    println!(
        "switches {}, largest relative charge drift {worst_charge:e}, final TSH {:.3} K",
        plant.switches,
        plant.outputs().unwrap().tsh
    );
    assert!(flooded_seen && !plant.mode.evap_flooded && plant.switches >= 2);
    assert!(worst_charge < 1e-9);
    let o = plant.outputs().unwrap();
    assert!((o.tsh - o0.tsh).abs() < 0.1, "TSH {} vs {}", o.tsh, o0.tsh);
    assert!((o.tsec_evap_out - o0.tsec_evap_out).abs() < 0.01);
    // A copy taken in flooded mode continues bit-identically through the switch back.
    let mut a = copy_at_flood.unwrap();
    let mut b = a.clone();
    let t_switch_back = a.time;
    for k in 0..200 {
        let t = t_switch_back + k as f64;
        for p in [&mut a, &mut b] {
            if t >= 120.0 {
                p.inputs = Inputs::nominal();
            }
            p.step(1.0).unwrap();
        }
    }
    assert!(!a.mode.evap_flooded);
    assert_eq!(a.x.map(f64::to_bits), b.x.map(f64::to_bits));
}

/// A 2 % valve move is a small-signal experiment: the superheat must respond near-linearly,
/// i.e. the normalised responses to +2 % and -2 % agree, and neither starts the wrong way.
/// (The upwind wall-motion term gave an inverse start to -200 % and 150 s of delay on closing
/// only; the physics expectation, Rasmussen 2005 and McKinley & Alleyne 2008, is monotone.)
#[test]
fn small_valve_steps_give_monotone_near_symmetric_superheat_responses() {
    let mut z = Vec::new();
    for sign in [1.0, -1.0] {
        let mut plant = nominal_plant();
        let y0 = plant.outputs().unwrap().tsh;
        plant.inputs.av *= 1.0 + 0.02 * sign;
        let y_inf = steady_outputs(&plant.inputs).tsh;
        // Closing raises the superheat, opening lowers it.
        assert!(sign * (y_inf - y0) < 0.0, "sign {sign}: {y0} -> {y_inf}");
        let mut zs = Vec::new();
        for _ in 0..600 {
            plant.step(1.0).unwrap();
            zs.push((plant.outputs().unwrap().tsh - y0) / (y_inf - y0));
        }
        let worst_inverse = zs.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(
            worst_inverse > -0.05,
            "sign {sign}: inverse start {worst_inverse}"
        );
        // Half the final change within 30 s (it was about 150 s on closing).
        let t50 = zs.iter().position(|v| *v >= 0.5).unwrap() + 1;
        assert!(t50 <= 30, "sign {sign}: 50 % at {t50} s");
        z.push(zs);
    }
    let worst = z[0]
        .iter()
        .zip(&z[1])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!("largest difference of the normalised ±2 % responses: {worst:.4}");
    assert!(worst < 0.1, "asymmetry {worst}");
}

/// Cold air (Tc_sec_in 30 -> 10 °C at once) drops the condensing pressure faster than the
/// 5 K-subcooled liquid cools: the condenser outlet flashes, the valve (two-phase inlet) passes
/// less, and the subcooling comes back. Mass and energy hold through the flashing zone.
#[test]
fn condenser_outlet_flashes_and_recovers_on_a_cold_air_step() {
    let mut plant = nominal_plant();
    let q0 = plant.params.charge;
    let m0 = plant.outputs().unwrap().m_valve;
    plant.inputs.tc_sec_in = 10.0 + T_ZERO_CELSIUS;
    let mut x_max: f64 = 0.0;
    let mut m_min = f64::INFINITY;
    let mut checked = false;
    let mut worst: f64 = 0.0;
    for _ in 0..600 {
        plant.step(1.0).unwrap();
        let e = plant.evaluation().unwrap();
        let o = cycle::outputs(&e);
        assert!(o.tsh.is_finite() && o.pc.is_finite());
        // Flashing liquid's density is steep in h_out (about 4e-6 kg per J/kg over the zone),
        // so the integrator's enthalpy tolerance (0.25 J/kg at tol 1e-6) shows in the charge
        // (up to 1.4e-6 of it within one communication step); the projection at the end of
        // each step puts it back.
        worst = worst.max(((o.charge - q0) / q0).abs());
        x_max = x_max.max(e.cond.x_out);
        m_min = m_min.min(o.m_valve);
        if e.cond.x_out > 0.02 && !checked {
            // Condenser balances at a flashing state, by differences along dx/dt.
            checked = true;
            let (p, u, x) = (plant.params, plant.inputs, plant.state());
            let dx = cycle::derivatives(&p, &u, &x, plant.mode).unwrap();
            let eps = 1e-4;
            let ep = cycle::evaluate(&p, &u, &(x + dx * eps), plant.mode).unwrap();
            let em = cycle::evaluate(&p, &u, &(x - dx * eps), plant.mode).unwrap();
            let dm = (ep.cond.mass - em.cond.mass) / (2.0 * eps);
            let du = (ep.cond.energy - em.cond.energy) / (2.0 * eps);
            let flux_m = e.comp.m - e.m_valve;
            let flux_u = e.comp.m * x[cycle::ix::H_DL] - e.m_valve * x[cycle::ix::C_H]
                + e.cond.q_ref.iter().sum::<f64>();
            assert!((dm - flux_m).abs() < 1e-6 * e.comp.m, "{dm} {flux_m}");
            assert!((du - flux_u).abs() < 1e-5 * e.comp.m * 1e5, "{du} {flux_u}");
        }
    }
    let e = plant.evaluation().unwrap();
    println!(
        "largest outlet quality {x_max:.4}, smallest valve flow {m_min:e} kg/s, largest \
         relative charge drift {worst:e}"
    );
    assert!(worst < 1e-9, "charge drift {worst}");
    assert!(
        checked && x_max > 0.02,
        "the outlet did not flash ({x_max})"
    );
    // A two-phase valve inlet passes less (homogeneous density below the liquid's).
    assert!(m_min < 0.8 * m0);
    // Subcooled again at the end.
    assert_eq!(e.cond.x_out, 0.0);
    assert!(e.cond.sat.h_f - plant.x[cycle::ix::C_H] > 1000.0);
}

/// Runs `plant` for `seconds` in communication steps of `dt` and returns, for the first zone
/// switch on the way, the change of TSH over the step that switched less the mean change over
/// the steps either side of it (what the switch itself adds to the output), and the mode it
/// switched to. None if no switch happened.
fn tsh_jump_at_first_switch(plant: &mut Plant, seconds: f64, dt: f64) -> Option<(f64, bool)> {
    let mut tsh = vec![plant.outputs().unwrap().tsh];
    let mut at = None;
    let n = (seconds / dt).round() as usize;
    for k in 0..n {
        let before = plant.switches;
        plant.step(dt).unwrap();
        tsh.push(plant.outputs().unwrap().tsh);
        if at.is_none() && plant.switches > before {
            at = Some((k + 1, plant.mode.evap_flooded));
        }
        if let Some((i, _)) = at
            && k + 1 > i
        {
            break;
        }
    }
    let (i, to) = at?;
    let d = |j: usize| tsh[j] - tsh[j - 1];
    let trend = 0.5 * (d(i - 1) + d(i + 1));
    println!(
        "switch to flooded {to} at t {:.2} s: TSH {:.4} -> {:.4} K (neighbouring steps {:+.4}, \
         {:+.4} K)",
        plant.time,
        tsh[i - 1],
        tsh[i],
        d(i - 1),
        d(i + 1)
    );
    Some((d(i) - trend, to))
}

/// TSH, the plant's output, is continuous across the evaporator's zone switch in both
/// directions: the switch maps one zone layout onto the other at equal refrigerant mass and
/// energy, and the output must not jump there (the thresholds sit where the two layouts agree
/// to a small fraction of a kelvin). Fine communication steps, so that the change over a step
/// is the switch's plus a small trend.
#[test]
fn tsh_is_continuous_across_the_zone_switch_in_both_directions() {
    let dt = 0.05;
    // Opening: superheat lost slowly, flooding.
    let mut plant = nominal_plant();
    plant.inputs.av = 62.0;
    let (jump, to) = tsh_jump_at_first_switch(&mut plant, 300.0, dt).expect("floods");
    assert!(to, "the first switch floods");
    assert!(
        jump.abs() < 0.1,
        "TSH jumps by {jump:+.4} K at the flooding switch"
    );
    // Closing again from a flooded steady state: the superheated zone reappears.
    for _ in 0..300 {
        plant.step(1.0).unwrap();
    }
    assert!(plant.mode.evap_flooded);
    plant.inputs.av = 61.0;
    let (jump, to) = tsh_jump_at_first_switch(&mut plant, 300.0, dt).expect("dries out");
    assert!(!to, "the switch restores two zones");
    assert!(
        jump.abs() < 0.1,
        "TSH jumps by {jump:+.4} K at the dry-out switch"
    );
}

/// A fast closing from a flooded steady state (65 -> 61 %) dries the evaporator out within
/// seconds, and TSH then rises. The switch is made where the outlet quality reaches
/// `dry_quality` (the integrator locates it), so TSH falls at most by the flooded outlet's
/// superheat at that quality, which the new superheated zone relaxes from. Switching wherever
/// the step past the threshold ended carried the outlet to 0.18 K first (a fall of 0.16 K at
/// 0.05 s communication steps, 0.084 K at 0.01 s).
#[test]
fn a_fast_dry_out_switches_at_the_threshold() {
    for dt in [0.05f64, 0.01] {
        let mut plant = nominal_plant();
        plant.inputs.av = 65.0;
        for _ in 0..600 {
            plant.step(1.0).unwrap();
        }
        assert!(plant.mode.evap_flooded);
        plant.inputs.av = 61.0;
        let dry = plant.params.numerics.dry_quality;
        let (mut prev, mut fall, mut band) = (plant.outputs().unwrap().tsh, 0.0f64, 0.0f64);
        for _ in 0..(5.0 / dt).round() as usize {
            plant.step(dt).unwrap();
            let o = plant.outputs().unwrap();
            let sat = fluid::saturation(o.pe).unwrap();
            let h = sat.h_f + dry * (sat.h_g - sat.h_f);
            band = band.max(sat.vapour_t(h).unwrap() - sat.t);
            fall = fall.max(prev - o.tsh);
            prev = o.tsh;
        }
        println!("dt {dt} s: TSH fell by {fall:.4} K at most, threshold superheat {band:.4} K");
        assert!(!plant.mode.evap_flooded, "dried out within 5 s");
        assert!(
            fall <= band,
            "dt {dt} s: TSH fell by {fall:.4} K, more than the {band:.4} K of the threshold"
        );
    }
}

/// Inside the band where either zone layout could hold, the steady state does not depend on
/// the way in: opening the valve to Av from the nominal point, or closing it to Av from 65 %
/// (flooded), ends at the same TSH.
#[test]
fn the_steady_state_near_the_switch_does_not_depend_on_the_way_in() {
    let settle = |path: &[(f64, usize)]| {
        let mut plant = nominal_plant();
        for &(av, seconds) in path {
            plant.inputs.av = av;
            for _ in 0..seconds {
                plant.step(1.0).unwrap();
            }
        }
        (plant.outputs().unwrap().tsh, plant.mode.evap_flooded)
    };
    for av in [60.5, 61.0, 61.5, 61.7, 62.0] {
        let opened = settle(&[(av, 1200)]);
        let closed = settle(&[(65.0, 600), (av, 1200)]);
        println!("Av {av} %: opened to it {opened:?}, closed to it {closed:?}");
        assert!(
            (opened.0 - closed.0).abs() < 0.1,
            "Av {av} %: TSH {:.4} K opened to it, {:.4} K closed to it",
            opened.0,
            closed.0
        );
    }
}
