//! Calibration (benchmark.md §1, revision 2): Newton with finite-difference sensitivities on
//! (evaporator glycol-side conductance, valve coefficient, compressor displacement, charge)
//! around the steady-state solver, until the steady state at the nominal inputs gives
//! Tsec_evap_out = -22.18 °C, TSH = 14.65 K, Pe = 1.0 bar and 3 K of subcooling. Prints the
//! values to put into `params.rs` (the condensing pressure follows; see `params.rs`).
//!
//! Why -22.18 °C and not Table 4's -22.15: with CoolProp's MPG 60 % cp (3.155 kJ/(kg K)) the
//! glycol's 2.15 K give 437 W, under the 440-470 W the revision asks for; -22.18 lies inside
//! both bands (443 W).
use fmu_plant::cycle::{Mode, StateVector};
use fmu_plant::fluid;
use fmu_plant::params::{Inputs, Params, T_ZERO_CELSIUS};
use fmu_plant::plant::{design_guess, steady_state};
use nalgebra::{SMatrix, SVector};

const TARGET_TSEC: f64 = -22.18 + T_ZERO_CELSIUS;
const TARGET_TSH: f64 = 14.65;
const TARGET_PE: f64 = 1.0e5;
const TARGET_SUBCOOLING: f64 = 5.0;

type Theta = SVector<f64, 4>;

fn with(p: &Params, theta: &Theta) -> Params {
    let mut p = *p;
    p.evap.ua_sec = theta[0];
    p.valve.cv = theta[1];
    p.comp.displacement = theta[2];
    p.charge = theta[3];
    p
}

/// Parameters a fraction `l` of the way from `a` to `b` in the calibrated values and the air
/// conductance (the easy start has a larger one).
fn blend(a: &Params, b: &Params, l: f64) -> Params {
    let m = |x: f64, y: f64| x + l * (y - x);
    let mut p = *b;
    p.evap.ua_sec = m(a.evap.ua_sec, b.evap.ua_sec);
    p.valve.cv = m(a.valve.cv, b.valve.cv);
    p.cond.ua_sec = m(a.cond.ua_sec, b.cond.ua_sec);
    p.comp.displacement = m(a.comp.displacement, b.comp.displacement);
    p.charge = m(a.charge, b.charge);
    p
}

/// The last solved (parameters, steady state): each new solve is warm-started there and, if
/// Newton fails, reached by continuation in the parameters.
struct Solved(Params, StateVector);

fn solve(last: &mut Solved, p: &Params, u: &Inputs) -> Result<StateVector, String> {
    if let Ok(x) = steady_state(p, u, &last.1) {
        *last = Solved(*p, x);
        return Ok(x);
    }
    let (start, mut x) = (last.0, last.1);
    let (mut l, mut dl) = (0.0f64, 0.125f64);
    while l < 1.0 {
        let next = (l + dl).min(1.0);
        match steady_state(&blend(&start, p, next), u, &x) {
            Ok(xn) => {
                x = xn;
                l = next;
            }
            Err(e) => {
                dl *= 0.5;
                if dl < 1e-3 {
                    return Err(format!("continuation stopped at {l:.3}: {e}"));
                }
            }
        }
    }
    *last = Solved(*p, x);
    Ok(x)
}

fn residual(p: &Params, u: &Inputs, last: &mut Solved) -> Result<Theta, String> {
    let x = solve(last, p, u)?;
    let e = fmu_plant::cycle::evaluate(p, u, &x, Mode::default()).map_err(|e| e.to_string())?;
    let o = fmu_plant::cycle::outputs(&e);
    let h_out = x[fmu_plant::cycle::ix::C_H];
    let t_out = fluid::liquid(o.pc, h_out).map_err(|e| e.to_string())?.t;
    let subcooling = e.cond.sat.t_f - t_out;
    // Pressures in bar so that all residuals are of order one.
    Ok(Theta::from_column_slice(&[
        o.tsec_evap_out - TARGET_TSEC,
        o.tsh - TARGET_TSH,
        (o.pe - TARGET_PE) / 1e4,
        subcooling - TARGET_SUBCOOLING,
    ]))
}

fn main() -> Result<(), String> {
    let u = Inputs::nominal();
    let base = Params::nominal();
    // An easy start: generous conductances, solved from the design guess, then continued.
    let mut easy = base;
    easy.evap.ua_sec = 100.0;
    easy.cond.ua_sec = 3000.0;
    easy.charge = 0.32;
    // (continuation then brings ua_cond from 3000 W/K to the chosen value)
    let g = design_guess(&easy, &u).map_err(|e| e.to_string())?;
    let mut last = Solved(easy, steady_state(&easy, &u, &g)?);
    let mut theta = Theta::from_column_slice(&[
        base.evap.ua_sec,
        base.valve.cv,
        base.comp.displacement,
        base.charge,
    ]);
    for it in 0..120 {
        let p = with(&base, &theta);
        let r = residual(&p, &u, &mut last)?;
        println!(
            "iteration {it}: ua_evap {:.6e} W/K, cv {:.6e} m², V_d {:.6e} m³, charge {:.6e} kg; \
             residual Tsec {:+.1e} K, TSH {:+.1e} K, Pe {:+.1e} (0.1 bar), subcooling {:+.1e} K",
            theta[0], theta[1], theta[2], theta[3], r[0], r[1], r[2], r[3]
        );
        if r.amax() < 1e-9 {
            println!("CALIBRATED_EVAP_UA_SEC = {:?}", theta[0]);
            println!("CALIBRATED_VALVE_CV = {:?}", theta[1]);
            println!("CALIBRATED_DISPLACEMENT = {:?}", theta[2]);
            println!("CALIBRATED_CHARGE = {:?}", theta[3]);
            println!("steady state {:?}", last.1.as_slice());
            return Ok(());
        }
        let mut jac = SMatrix::<f64, 4, 4>::zeros();
        for k in 0..4 {
            let mut tp = theta;
            tp[k] *= 1.0 + 1e-6;
            let mut probe = Solved(last.0, last.1);
            let rp = residual(&with(&base, &tp), &u, &mut probe)?;
            jac.set_column(k, &((rp - r) / (tp[k] - theta[k])));
        }
        let d = jac.lu().solve(&(-r)).ok_or("singular sensitivity matrix")?;
        // Keep each move within ±5 %: larger ones cross states where the subcooled zone vanishes.
        for k in 0..4 {
            theta[k] += d[k].clamp(-0.05 * theta[k], 0.05 * theta[k]);
        }
    }
    Err("calibration did not converge".into())
}
