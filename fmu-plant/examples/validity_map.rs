//! Region of validity, open loop: from the nominal steady state, every corner and mid-point of
//! Av x N (and the secondary-temperature extremes) is applied as a step and held for 1200 s.
//! Prints, per case, whether the plant got through and, if not, when and why, and the smallest
//! zone-length fractions met on the way.
use fmu_plant::params::{Inputs, Params, T_ZERO_CELSIUS};
use fmu_plant::plant::Plant;

fn main() {
    let avs = [10.0, 25.0, 48.79, 75.0, 100.0];
    let ns = [30.0, 36.45, 50.0];
    let mut cases: Vec<(String, Inputs)> = Vec::new();
    for &av in &avs {
        for &n in &ns {
            let mut u = Inputs::nominal();
            u.av = av;
            u.n = n;
            cases.push((format!("Av {av:6.2} % N {n:5.2} Hz"), u));
        }
    }
    for (name, te, tc) in [
        ("Te_sec_in -25 °C", -25.0, 30.0),
        ("Te_sec_in -15 °C", -15.0, 30.0),
        ("Tc_sec_in 20 °C", -20.0, 20.0),
        ("Tc_sec_in 35 °C", -20.0, 35.0),
    ] {
        let mut u = Inputs::nominal();
        u.te_sec_in = te + T_ZERO_CELSIUS;
        u.tc_sec_in = tc + T_ZERO_CELSIUS;
        cases.push((name.to_string(), u));
    }
    println!(
        "case                          outcome                       min fractions: evap sh, cond sh, tp, sc; switches"
    );
    for (name, u) in cases {
        let params = Params::nominal();
        let mut plant = Plant::new(params, Inputs::nominal());
        plant.initialize().expect("nominal steady state");
        plant.inputs = u;
        let mut mins = [1.0f64; 4];
        let mut outcome = String::from("ok 1200 s");
        for _ in 0..1200 {
            if let Err(e) = plant.step(1.0) {
                outcome = format!("stop {e}");
                break;
            }
            if let Ok(o) = plant.outputs() {
                let le = params.evap.length;
                let lc = params.cond.length;
                mins[0] = mins[0].min(o.evap_lengths[1] / le);
                for k in 0..3 {
                    mins[k + 1] = mins[k + 1].min(o.cond_lengths[k] / lc);
                }
            }
        }
        let tail = match plant.outputs() {
            Ok(o) => format!(
                "TSH {:6.2} K Tsec {:7.2} °C Pc {:5.2} bar",
                o.tsh,
                o.tsec_evap_out - T_ZERO_CELSIUS,
                o.pc / 1e5
            ),
            Err(e) => format!("{e}"),
        };
        println!(
            "{name:29} {outcome}\n{:30}{tail}  mins {:.3} {:.3} {:.3} {:.3}; {}",
            "", mins[0], mins[1], mins[2], mins[3], plant.switches
        );
    }
}
