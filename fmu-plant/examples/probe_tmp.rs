use fmu_plant::cycle;
use fmu_plant::params::{Inputs, Params};
use fmu_plant::plant::{design_guess, steady_state};
fn main() {
    let u = Inputs::nominal();
    let a: Vec<f64> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let mut p = Params::nominal();
    p.cond.ua_sec = a[0]; p.charge = a[1];
    let mut easy = p; easy.cond.ua_sec = a[2]; easy.charge = a[3];
    let g = design_guess(&easy, &u).unwrap();
    let mut x = g;
    for k in 0..=20 {
        let l = k as f64 / 20.0;
        let mut q = p;
        q.cond.ua_sec = easy.cond.ua_sec * (1.0 - l) + p.cond.ua_sec * l;
        q.charge = easy.charge * (1.0 - l) + p.charge * l;
        match steady_state(&q, &u, &x) {
            Ok(xn) => { x = xn;
                let o = cycle::outputs(&cycle::evaluate(&q, &u, &x, cycle::Mode::default()).unwrap());
                println!("ua_c {:.0} ch {:.3}: Tsec {:.3} TSH {:.3} Pe {:.3} Pc {:.3} m {:.3} Qe {:.1} Qc {:.1} W {:.1} Tcout {:.2} Le {:.2?} Lc {:.2?}", q.cond.ua_sec, q.charge, o.tsec_evap_out-273.15, o.tsh, o.pe/1e5, o.pc/1e5, o.m_ref*1e3, o.q_evap, o.q_cond, o.w_comp, o.tc_sec_out-273.15, o.evap_lengths, o.cond_lengths); }
            Err(e) => { println!("l {l:.2}: {e}"); }
        }
    }
}
