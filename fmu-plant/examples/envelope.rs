//! Random piecewise-constant runs over the published operating envelope (benchmark.md
//! revision 2): Av 10-100 %, N 30-50 Hz, Tc_sec_in 27-33 °C, mc_sec 125-175 g/s, Te_sec_in -22
//! to -18 °C, me_sec 55-75 g/s, Tsurr 20-30 °C, from the nominal steady state. Prints how many
//! finish and why the others ended: `cargo run --release -p fmu-plant --example envelope -- [RUNS]`.
use fmu_plant::envelope::{EnvelopeRun, run_envelope};

fn main() {
    let runs: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(50);
    let mut finished = 0;
    for seed in 0..runs {
        let r: EnvelopeRun = run_envelope(seed);
        match &r.ended {
            None => finished += 1,
            Some(why) => println!(
                "seed {seed}: ended at {:.1} s with Av {:.1} %, N {:.1} Hz (last Pe, Pc, condenser \
                 zones {:.3?}): {why}",
                r.time, r.inputs.av, r.inputs.n, r.last
            ),
        }
        if r.wet_suction_seconds > 0.0 {
            println!(
                "seed {seed}: {:.0} s with liquid at the suction",
                r.wet_suction_seconds
            );
        }
    }
    println!("{finished} of {runs} runs finished");
}
