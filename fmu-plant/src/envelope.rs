//! Seeded random runs over the published operating envelope (benchmark.md revision 2, Table 1
//! of the benchmark): the inputs and disturbances held piecewise constant for 30-120 s each,
//! from the nominal steady state, for 600 s. Used by a test (95 % must finish) and by
//! `examples/envelope.rs`.

use crate::params::{Inputs, T_ZERO_CELSIUS};
use crate::plant::{ChargeDrift, Plant};

/// One run's outcome.
#[derive(Debug, Clone)]
pub struct EnvelopeRun {
    /// Time reached, s.
    pub time: f64,
    /// Why the run ended early (None: it reached the end).
    pub ended: Option<String>,
    /// Every output finite at every second reached.
    pub all_finite: bool,
    /// Seconds with a two-phase compressor suction.
    pub wet_suction_seconds: f64,
    /// The inputs held when the run ended (or at its end).
    pub inputs: Inputs,
    /// The outputs at the last second reached: (Pe, Pc) in Pa and the condenser zone lengths.
    pub last: Option<(f64, f64, [f64; 3])>,
    /// The integrator's charge drift over the run, before the projections.
    pub charge_drift: ChargeDrift,
}

/// Duration of one run, s.
pub const RUN_LENGTH: f64 = 600.0;

/// xorshift64*: a seeded generator, so that every run can be repeated (the crate's tests use it
/// too).
pub(crate) struct Rng(u64);

impl Rng {
    pub(crate) fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub(crate) fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        lo + (hi - lo) * (r as f64 / (1u64 << 53) as f64)
    }
}

fn random_inputs(rng: &mut Rng) -> Inputs {
    Inputs {
        av: rng.uniform(10.0, 100.0),
        n: rng.uniform(30.0, 50.0),
        tc_sec_in: rng.uniform(27.0, 33.0) + T_ZERO_CELSIUS,
        mc_sec: rng.uniform(0.125, 0.175),
        pc_sec_in: 1.0e5,
        te_sec_in: rng.uniform(-22.0, -18.0) + T_ZERO_CELSIUS,
        me_sec: rng.uniform(0.055, 0.075),
        pe_sec_in: 1.0e5,
        t_surr: rng.uniform(20.0, 30.0) + T_ZERO_CELSIUS,
    }
}

/// Runs seed `seed`'s random sequence on the nominal plant, one-second steps.
pub fn run_envelope(seed: u64) -> EnvelopeRun {
    let mut rng = Rng::new(seed);
    let mut plant = Plant::new(Default::default(), Inputs::nominal());
    if let Err(e) = plant.initialize() {
        return EnvelopeRun {
            time: 0.0,
            ended: Some(format!("initialisation: {e}")),
            all_finite: true,
            wet_suction_seconds: 0.0,
            inputs: plant.inputs,
            last: None,
            charge_drift: ChargeDrift::default(),
        };
    }
    let mut next_change = 0.0;
    let mut run = EnvelopeRun {
        time: 0.0,
        ended: None,
        all_finite: true,
        wet_suction_seconds: 0.0,
        inputs: plant.inputs,
        last: None,
        charge_drift: ChargeDrift::default(),
    };
    while plant.time < RUN_LENGTH - 1e-9 {
        if plant.time >= next_change - 1e-9 {
            plant.inputs = random_inputs(&mut rng);
            next_change = plant.time + rng.uniform(30.0, 120.0).round();
            run.inputs = plant.inputs;
        }
        let stepped = plant.step(1.0);
        run.charge_drift = plant.charge_drift;
        if let Err(f) = stepped {
            run.time = f.time;
            run.ended = Some(f.message);
            return run;
        }
        run.time = plant.time;
        match plant.outputs() {
            Ok(o) => {
                let values = [
                    o.tsec_evap_out,
                    o.tsh,
                    o.pe,
                    o.pc,
                    o.m_ref,
                    o.q_evap,
                    o.q_cond,
                ];
                run.all_finite &= values.iter().all(|v| v.is_finite());
                run.last = Some((o.pe, o.pc, o.cond_lengths));
            }
            Err(e) => {
                run.ended = Some(format!("outputs: {e}"));
                return run;
            }
        }
        if plant.suction_is_wet() {
            run.wet_suction_seconds += 1.0;
        }
    }
    run
}
