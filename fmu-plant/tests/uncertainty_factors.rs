//! The uncertainty factors (robustness studies, issue 13): each is the same plant as scaling the
//! dimensional parameter it names, and each moves the steady state the way physics says.

use fmu_plant::cycle::{self, Mode, Outputs};
use fmu_plant::params::{Inputs, Params};
use fmu_plant::plant::{design_guess, steady_state};

fn steady(p: &Params) -> Outputs {
    let u = Inputs::nominal();
    let g = design_guess(p, &u).unwrap();
    let x = steady_state(p, &u, &g).unwrap();
    cycle::outputs(&cycle::evaluate(p, &u, &x, Mode::default()).unwrap())
}

#[test]
fn heat_transfer_and_valve_factors_equal_scaling_their_parameters_bit_for_bit() {
    let k = 1.2;
    let mut by_factor = Params::nominal();
    by_factor.evap.heat_transfer_factor = k;
    by_factor.cond.heat_transfer_factor = k;
    by_factor.valve.cv_factor = k;
    let mut by_hand = Params::nominal();
    for hx in [&mut by_hand.evap, &mut by_hand.cond] {
        hx.alpha_tp *= k;
        hx.alpha_sh *= k;
        hx.alpha_sc *= k;
        hx.ua_sec *= k;
    }
    by_hand.valve.cv *= k;
    let (a, b) = (steady(&by_factor), steady(&by_hand));
    assert_eq!(a.tsec_evap_out, b.tsec_evap_out);
    assert_eq!(a.tsh, b.tsh);
    assert_eq!(a.pc, b.pc);
}

#[test]
fn volumetric_efficiency_factor_acts_as_a_larger_displacement() {
    // ṁ = N V_d η_v ρ: a factor on η_v is a factor on V_d (to rounding).
    let mut by_factor = Params::nominal();
    by_factor.comp.eta_v_factor = 0.8;
    let mut by_hand = Params::nominal();
    by_hand.comp.displacement *= 0.8;
    let (a, b) = (steady(&by_factor), steady(&by_hand));
    assert!((a.tsh - b.tsh).abs() < 1e-6, "{} {}", a.tsh, b.tsh);
    assert!((a.m_ref - b.m_ref).abs() < 1e-9, "{} {}", a.m_ref, b.m_ref);
}

#[test]
fn every_factor_moves_the_steady_state_the_way_physics_says() {
    let o = steady(&Params::nominal());
    let with = |f: &dyn Fn(&mut Params)| {
        let mut p = Params::nominal();
        f(&mut p);
        steady(&p)
    };
    // A better evaporator takes more heat from the glycol, which leaves colder.
    let e = with(&|p| p.evap.heat_transfer_factor = 1.2);
    assert!(e.q_evap > o.q_evap && e.tsec_evap_out < o.tsec_evap_out);
    // A better condenser coil condenses at a lower pressure.
    let c = with(&|p| p.cond.heat_transfer_factor = 1.2);
    assert!(c.pc < o.pc, "{} {}", c.pc, o.pc);
    // A larger valve feeds more refrigerant: less superheat.
    let v = with(&|p| p.valve.cv_factor = 1.2);
    assert!(v.tsh < o.tsh, "{} {}", v.tsh, o.tsh);
    // A compressor that pumps more lowers the evaporating pressure.
    let m = with(&|p| p.comp.eta_v_factor = 1.2);
    assert!(m.pe < o.pe, "{} {}", m.pe, o.pe);
    // A more efficient compressor needs less shaft power for nearly the same flow.
    let i = with(&|p| p.comp.eta_is_factor = 1.2);
    assert!(i.w_comp < o.w_comp, "{} {}", i.w_comp, o.w_comp);
    // With all at 1 nothing changes at all.
    let one = with(&|p| {
        p.evap.heat_transfer_factor = 1.0;
        p.valve.cv_factor = 1.0;
    });
    assert_eq!(one.tsh, o.tsh);
}
