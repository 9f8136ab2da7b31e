//! The plant as a stepping object: parameters, inputs, state, time and the integrator's
//! memory (step-size guess, Jacobian approximation), all serialisable, so that a restored copy
//! continues bit-identically.

use serde::{Deserialize, Serialize};

use crate::cycle::{self, CycleError, Mode, NX, Outputs, StateVector, ix};
use crate::fluid;
use crate::params::{Inputs, Params};
use crate::solver::{self, Stats, Tolerance};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plant {
    pub params: Params,
    pub inputs: Inputs,
    pub x: [f64; NX],
    pub time: f64,
    /// The integrator's memory across communication steps: step-size guesses and the Jacobian
    /// approximation (see `solver::Memory`).
    pub solver: solver::Memory<NX>,
    /// Which zones exist.
    pub mode: Mode,
    /// Number of zone switches so far.
    pub switches: u64,
    /// The glycol on its way through the evaporator (plug flow).
    pub glycol: Transport,
    #[serde(skip)]
    pub stats: Stats,
    /// Charge drift of the integrator's own results, before `project_charge` corrects it.
    #[serde(skip)]
    pub charge_drift: ChargeDrift,
    /// The cycle evaluated at the end of the last step, for the outputs read after it (the
    /// glycol transport and the FMU's getters would otherwise evaluate the same state twice).
    #[serde(skip)]
    last: Option<Box<EvaluatedAt>>,
}

/// An evaluation and everything it depends on.
#[derive(Debug, Clone)]
struct EvaluatedAt {
    x: [f64; NX],
    inputs: Inputs,
    params: Params,
    mode: Mode,
    evaluation: cycle::Evaluation,
}

/// Relative charge error (charge(x) - charge) / charge of each state the integrator returns at
/// the end of a communication step or before a zone switch, before the projection: what the
/// integrator alone would let accumulate.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ChargeDrift {
    /// Largest |error| of one communication step.
    pub max_step: f64,
    /// Sum of |error| over the steps: the drift without any projection, at worst.
    pub sum: f64,
    /// Communication steps (and switches) measured.
    pub count: u64,
    /// Steps taken again at a tighter tolerance because their drift exceeded
    /// `CHARGE_DRIFT_BUDGET` (the drift of the discarded tries is not in the figures above).
    pub retries: u64,
}

/// Largest relative charge drift of one communication step that `Plant::step` accepts without
/// a retry: about a thousandth of benchmark.md §1's bound for a whole run, since a loop whose
/// inputs move at every step drifts at every step (measured on C1's inputs from the benchmark
/// run, replayed: summed over the 1200 steps 3.6e-6 without retries, 3.0e-7 with this budget,
/// at 3.5 % of the steps retried).
pub const CHARGE_DRIFT_BUDGET: f64 = 1.0e-9;
/// Tries of a step after the first, each at a tenth of the last one's tolerance: from the
/// default 1e-6 down to 1e-10. With three (to 1e-9) one step of the envelope runs, a valve
/// opened from 20 to 90 % (seed 25, once its switches were located), kept 1.6e-8; at 1e-10 it
/// keeps 9.9e-10.
const CHARGE_RETRIES: u32 = 4;
/// The tightest tolerance a retry goes to.
const TOL_MIN: f64 = crate::params::TOL_RANGE.0;

/// What one try of `Plant::step` changes, for a retry to start again from.
#[derive(Debug, Clone)]
struct TryState {
    x: [f64; NX],
    time: f64,
    solver: solver::Memory<NX>,
    mode: Mode,
    switches: u64,
    charge_drift: ChargeDrift,
}

/// A step that did not reach its end.
#[derive(Debug, Clone, PartialEq)]
pub struct StepFailure {
    /// Time reached (the state is the one there).
    pub time: f64,
    pub cause: Option<CycleError>,
    pub message: String,
}

impl std::fmt::Display for StepFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "at t = {:.6} s: {}", self.time, self.message)
    }
}

/// The design-point guess of benchmark.md §1, revision 2 (Pe 1.0 bar, 14.65 K superheat, 5 K
/// subcooling; Pc 17.3 bar, the calibrated plant's, see `params`).
pub fn design_guess(p: &Params, u: &Inputs) -> Result<StateVector, CycleError> {
    let pe = 1.0e5;
    let pc = 17.3e5;
    let se = fluid::saturation(pe)?;
    let sc = fluid::saturation(pc)?;
    let mut x = StateVector::zeros();
    x[ix::E_L1] = 0.7 * p.evap.length;
    x[ix::E_P] = pe;
    x[ix::E_H] = fluid::h_vapour_from_p_t(pe, se.t + 14.65)?;
    x[ix::E_TW1] = se.t + 1.5;
    x[ix::E_TW2] = u.te_sec_in - 7.0;
    x[ix::C_L1] = 0.34 * p.cond.length;
    x[ix::C_L2] = 0.54 * p.cond.length;
    x[ix::C_P] = pc;
    x[ix::C_H] = fluid::h_liquid_from_p_t(pc, sc.t_f - 5.0)?;
    x[ix::C_TW1] = sc.t - 2.3;
    x[ix::C_TW2] = sc.t - 1.5;
    x[ix::C_TW3] = u.tc_sec_in + 2.9;
    let suc = fluid::vapour(pe, x[ix::E_H])?;
    let suction = crate::compressor::Suction::vapour(pe, x[ix::E_H], suc.rho, suc.s);
    let c = crate::compressor::evaluate(&p.comp, u.n_sat(), &suction, &sc, u.t_surr)?;
    x[ix::H_DL] = c.h_dis;
    Ok(x)
}

/// Steady state at inputs u, by damped Newton from `guess`.
pub fn steady_state(p: &Params, u: &Inputs, guess: &StateVector) -> Result<StateVector, String> {
    let scale = cycle::state_scale(p);
    let (x, _) = solver::newton(
        |x: &StateVector| cycle::steady_residual(p, u, x),
        *guess,
        &scale,
        1e-10,
        60,
    )?;
    Ok(x)
}

/// The steady outputs (Tsec_evap_out, TSH) in K at inputs `u`, the steady state warm-started
/// from `x` and left in it.
fn steady_outputs_at(p: &Params, u: &Inputs, x: &mut StateVector) -> Result<[f64; 2], String> {
    *x = steady_state(p, u, x)?;
    let e = cycle::evaluate(p, u, x, Mode::default()).map_err(|e| e.to_string())?;
    let o = cycle::outputs(&e);
    Ok([o.tsec_evap_out, o.tsh])
}

/// A failure names the inputs it was reached at: past a limit means out of reach.
fn at_inputs(u: &Inputs, e: impl std::fmt::Display) -> String {
    format!("{e} (at Av {:.2} %, N {:.2} Hz)", u.av, u.n)
}

/// Newton on the inputs `free` selects (Av, N) until the steady outputs `targets` picks meet
/// their values, with finite-difference sensitivities; a step whose steady state cannot be
/// solved (a zone vanishing on the way) is halved, up to four times, before giving up. Returns
/// the inputs, the steady state and its outputs (Tsec_evap_out, TSH) in K.
fn steady_newton(
    p: &Params,
    u: &Inputs,
    targets: &[(usize, f64)],
    free: &[usize],
    guess: &StateVector,
) -> Result<(Inputs, StateVector, [f64; 2]), String> {
    // Input 0 is Av (%), 1 is N (Hz): perturbation, largest move per iteration.
    const DU: [f64; 2] = [0.05, 0.02];
    const MOVE: [f64; 2] = [5.0, 2.0];
    const TOL: [f64; 2] = [1e-7, 1e-6];
    let get = |u: &Inputs, i: usize| if i == 0 { u.av } else { u.n };
    let set = |u: &mut Inputs, i: usize, v: f64| if i == 0 { u.av = v } else { u.n = v };
    let n = free.len();
    let (mut u, mut x) = (*u, *guess);
    let residual = |o: [f64; 2]| -> Vec<f64> { targets.iter().map(|&(k, v)| o[k] - v).collect() };
    let mut o = steady_outputs_at(p, &u, &mut x).map_err(|e| at_inputs(&u, e))?;
    let mut r = residual(o);
    for _ in 0..30 {
        if targets
            .iter()
            .zip(&r)
            .all(|(&(k, _), ri)| ri.abs() < TOL[k])
        {
            return Ok((u, x, o));
        }
        let mut jac = nalgebra::DMatrix::zeros(n, n);
        for (c, &i) in free.iter().enumerate() {
            let (mut ui, mut xi) = (u, x);
            set(&mut ui, i, get(&u, i) + DU[i]);
            let ri = residual(steady_outputs_at(p, &ui, &mut xi).map_err(|e| at_inputs(&ui, e))?);
            for row in 0..n {
                jac[(row, c)] = (ri[row] - r[row]) / DU[i];
            }
        }
        let d = jac
            .lu()
            .solve(&nalgebra::DVector::from_iterator(n, r.iter().map(|v| -v)))
            .ok_or_else(|| at_inputs(&u, "singular input sensitivity"))?;
        let mut scale = 1.0;
        loop {
            let mut un = u;
            for (c, &i) in free.iter().enumerate() {
                set(
                    &mut un,
                    i,
                    get(&u, i) + scale * d[c].clamp(-MOVE[i], MOVE[i]),
                );
            }
            let mut xn = x;
            match steady_outputs_at(p, &un, &mut xn) {
                Ok(on) => {
                    (u, x, o, r) = (un, xn, on, residual(on));
                    break;
                }
                Err(_) if scale > 0.1 => scale *= 0.5,
                Err(e) => return Err(at_inputs(&un, e)),
            }
        }
    }
    let wanted: Vec<String> = targets
        .iter()
        .map(|&(k, v)| format!("{} {v:.3} K", ["Tsec_evap_out", "TSH"][k]))
        .collect();
    Err(at_inputs(
        &u,
        format!("no inputs found for {}", wanted.join(", ")),
    ))
}

/// The inputs (Av, N) whose steady state meets the outputs `tsec` (K) and `tsh` (K) at the
/// disturbances of `u` (its Av and N are the starting guess), each evaluation a steady state
/// warm-started from the last. The plant saturates Av and N, so a target that needs inputs
/// beyond the limits ends with an error naming where it got to (the sensitivity vanishes
/// there). Returns the inputs and the steady state.
pub fn steady_inputs_for(
    p: &Params,
    u: &Inputs,
    tsec: f64,
    tsh: f64,
    guess: &StateVector,
) -> Result<(Inputs, StateVector), String> {
    steady_newton(p, u, &[(0, tsec), (1, tsh)], &[0, 1], guess).map(|(u, x, _)| (u, x))
}

/// The valve opening whose steady state meets `tsec` (K) at the speed and disturbances of `u`,
/// with the steady TSH there (K): where a pair of references is out of reach, the TSH an input
/// on its limit leaves.
pub fn steady_valve_for(
    p: &Params,
    u: &Inputs,
    tsec: f64,
    guess: &StateVector,
) -> Result<(Inputs, StateVector, f64), String> {
    steady_newton(p, u, &[(0, tsec)], &[0], guess).map(|(u, x, o)| (u, x, o[1]))
}

impl Plant {
    /// Plant at the nominal parameters and inputs, not yet initialised.
    pub fn new(params: Params, inputs: Inputs) -> Self {
        Self {
            params,
            inputs,
            x: [0.0; NX],
            time: 0.0,
            solver: solver::Memory::new(0.1),
            mode: Mode::default(),
            switches: 0,
            glycol: Transport::default(),
            stats: Stats::default(),
            charge_drift: ChargeDrift::default(),
            last: None,
        }
    }

    pub fn state(&self) -> StateVector {
        StateVector::from_column_slice(&self.x)
    }

    /// Steady state at the current inputs and parameters: Newton from the design-point guess,
    /// and if that fails, continuation from the nominal inputs to the requested ones (halving
    /// the move on failure), each solve warm-started from the last.
    pub fn initialize(&mut self) -> Result<(), String> {
        let p = self.params;
        let target = self.inputs;
        let guess = design_guess(&p, &target).map_err(|e| format!("design-point guess: {e}"))?;
        let x = match steady_state(&p, &target, &guess) {
            Ok(x) => x,
            Err(direct) => {
                let start = Inputs::nominal();
                let g0 =
                    design_guess(&p, &start).map_err(|e| format!("design-point guess: {e}"))?;
                let mut x = steady_state(&p, &start, &g0).map_err(|e| {
                    format!("steady-state initialisation: {direct}; at the nominal inputs: {e}")
                })?;
                let (mut lambda, mut dl) = (0.0f64, 0.25f64);
                while lambda < 1.0 {
                    let next = (lambda + dl).min(1.0);
                    let u = blend(&start, &target, next);
                    match steady_state(&p, &u, &x) {
                        Ok(xn) => {
                            x = xn;
                            lambda = next;
                            dl = (dl * 2.0).min(0.5);
                        }
                        Err(e) => {
                            dl *= 0.5;
                            if dl < 1.0 / 256.0 {
                                return Err(format!(
                                    "no steady state at these inputs (continuation from the \
                                     nominal point stopped at {:.1} % of the way): {e}",
                                    100.0 * lambda
                                ));
                            }
                        }
                    }
                }
                x
            }
        };
        self.x.copy_from_slice(x.as_slice());
        self.solver = solver::Memory::new(0.1);
        self.mode = Mode::default();
        let t_out = self.evaluation().map_err(|e| e.to_string())?.evap.t_sec_out;
        self.glycol = Transport::steady(t_out);
        Ok(())
    }

    fn tolerance(&self, tol: f64) -> Tolerance<NX> {
        Tolerance {
            rtol: tol,
            atol: cycle::state_scale(&self.params) * tol,
            h_min: 1.0e-7,
        }
    }

    /// Advances by `dt` seconds with the current inputs, switching evaporator zones on the way,
    /// and projects the state back onto the charge at the end (see `project_charge`).
    ///
    /// The error control bounds the states' local errors, not the charge's: where the storage
    /// bends sharply (a condenser outlet in the flash blend band) the charge can drift by more
    /// than benchmark.md §1 allows while every state is within tolerance. So a step whose
    /// drift exceeds `CHARGE_DRIFT_BUDGET` is taken again from its start at a tenth of the
    /// tolerance, up to `CHARGE_RETRIES` times; the last try that succeeded is kept.
    pub fn step(&mut self, dt: f64) -> Result<(), StepFailure> {
        let mut tol = self.params.numerics.tol;
        let start = self.try_state();
        let mut kept: Option<TryState> = None;
        let mut retry = 0;
        loop {
            match self.advance(dt, tol) {
                Ok(drift)
                    if drift > CHARGE_DRIFT_BUDGET && retry < CHARGE_RETRIES && tol > TOL_MIN =>
                {
                    kept = Some(self.try_state());
                    self.restore(&start);
                    self.charge_drift.retries += 1;
                    tol = (tol / 10.0).max(TOL_MIN);
                    retry += 1;
                }
                Ok(_) => break,
                Err(f) => {
                    // A tighter try that fails falls back on the looser one that succeeded.
                    let Some(k) = kept else {
                        return Err(f);
                    };
                    self.restore(&k);
                    break;
                }
            }
        }
        self.advance_glycol(dt);
        Ok(())
    }

    fn try_state(&self) -> TryState {
        TryState {
            x: self.x,
            time: self.time,
            solver: self.solver.clone(),
            mode: self.mode,
            switches: self.switches,
            charge_drift: self.charge_drift,
        }
    }

    /// Back to `s`, keeping the work counted in `stats` and the retries (a discarded try's
    /// drift is not counted, its work is).
    fn restore(&mut self, s: &TryState) {
        let retries = self.charge_drift.retries;
        self.x = s.x;
        self.time = s.time;
        self.solver = s.solver.clone();
        self.mode = s.mode;
        self.switches = s.switches;
        self.charge_drift = s.charge_drift;
        self.charge_drift.retries = retries;
    }

    /// One try of `step` at relative tolerance `tol` (all but the glycol's advance, which `step`
    /// makes once for the try it keeps); the largest relative charge drift it measured before a
    /// projection.
    fn advance(&mut self, dt: f64, tol: f64) -> Result<f64, StepFailure> {
        let p = self.params;
        let u = self.inputs;
        let tol = self.tolerance(tol);
        let mut worst_drift = 0.0f64;
        let scale = cycle::state_scale(&p);
        let mut x = self.state();
        let mut done = 0.0;
        let mut switches_here = 0;
        let t0 = self.time;
        loop {
            let mode = self.mode;
            // Charge and its gradient at the last state f was evaluated at: the solver's last
            // evaluation is at the state it returns, which the projection then needs.
            let mut last_eval: Option<(StateVector, f64, StateVector)> = None;
            let r = solver::ros34pw2(
                |x: &StateVector| {
                    let e = cycle::evaluate(&p, &u, x, mode)?;
                    let d = cycle::derivatives_of(&p, x, &e)?;
                    last_eval = Some((*x, e.charge(), e.charge_gradient()));
                    Ok(d)
                },
                |x: &StateVector| switch_function(&p, x, mode),
                &mut x,
                dt - done,
                &mut self.solver,
                &tol,
                &scale,
                &mut self.stats,
            );
            self.x.copy_from_slice(x.as_slice());
            match r {
                Ok(t) => {
                    done = if t >= dt - done { dt } else { done + t };
                    self.time = t0 + done;
                }
                Err(f) => {
                    let time = t0 + done + f.t_reached;
                    self.time = time;
                    let message = match &f.error {
                        Some(e) => format!("{e} ({})", f.message),
                        None => f.message.clone(),
                    };
                    return Err(StepFailure {
                        time,
                        cause: f.error,
                        message,
                    });
                }
            }
            let mut known = last_eval
                .filter(|(xe, _, _)| xe == &x)
                .map(|(_, c, g)| (c, g));
            let mut switched = false;
            if switch_due(&p, &x, self.mode) {
                match switch_zones(&p, &u, &x, self.mode) {
                    Ok(Some((xn, mode))) => {
                        switches_here += 1;
                        if switches_here > 8 {
                            return Err(StepFailure {
                                time: self.time,
                                cause: None,
                                message: "evaporator zones switching back and forth (more than \
                                          8 switches in one communication step)"
                                    .into(),
                            });
                        }
                        x = xn;
                        self.x.copy_from_slice(x.as_slice());
                        known = None;
                        switched = true;
                        self.mode = mode;
                        self.switches += 1;
                        // A new zone layout: other equations, so a new Jacobian, and restart the
                        // step-size search small.
                        self.solver.forget_jacobian();
                        self.solver.h = self.solver.h.min(0.05);
                        self.solver.h_first = self.solver.h;
                    }
                    Ok(None) => {}
                    Err(message) => {
                        return Err(StepFailure {
                            time: self.time,
                            cause: None,
                            message,
                        });
                    }
                }
            }
            if done >= dt || switched {
                let charge = match known {
                    Some((c, _)) => Ok(c),
                    None => cycle::evaluate(&p, &u, &x, self.mode).map(|e| e.charge()),
                };
                if let Ok(c) = charge {
                    let d = ((c - p.charge) / p.charge).abs();
                    worst_drift = worst_drift.max(d);
                    let cd = &mut self.charge_drift;
                    cd.max_step = cd.max_step.max(d);
                    cd.sum += d;
                    cd.count += 1;
                }
                // The accepted state is valid; should the projection's nudge (about 1e-9 of the
                // charge) leave the region of validity, keep the state unprojected rather than
                // fail a step that succeeded.
                if project_charge(&p, &u, &mut x, self.mode, known).is_ok() {
                    self.x.copy_from_slice(x.as_slice());
                } else {
                    x = self.state();
                }
            }
            if done >= dt {
                return Ok(worst_drift);
            }
        }
    }

    /// The compressor takes a two-phase suction (a flooded evaporator with outlet quality below 1).
    pub fn suction_is_wet(&self) -> bool {
        self.mode.evap_flooded
            && fluid::saturation(self.x[ix::E_P]).is_ok_and(|s| self.x[ix::E_H] < s.h_g)
    }

    pub fn evaluation(&self) -> Result<cycle::Evaluation, CycleError> {
        if let Some(l) = &self.last
            && l.x == self.x
            && l.inputs == self.inputs
            && l.params == self.params
            && l.mode == self.mode
        {
            return Ok(l.evaluation.clone());
        }
        cycle::evaluate(&self.params, &self.inputs, &self.state(), self.mode)
    }

    /// Outputs at the current state; `tsec_evap_out` is the glycol reaching the outlet now.
    pub fn outputs(&self) -> Result<Outputs, CycleError> {
        let mut o = cycle::outputs(&self.evaluation()?);
        if let Some(t) = self.glycol.outlet(self.params.evap.sec_volume) {
            o.tsec_evap_out = t;
        }
        Ok(o)
    }

    /// Books `dt` seconds of glycol flow and the temperature leaving the heat exchange now.
    fn advance_glycol(&mut self, dt: f64) {
        let u = &self.inputs;
        let flow = u.me_sec / fluid::secondary::glycol_rho(u.te_sec_in);
        if let Ok(e) = self.evaluation() {
            let v = self.params.evap.sec_volume;
            self.glycol.push(flow * dt, e.evap.t_sec_out, v);
            self.last = Some(Box::new(EvaluatedAt {
                x: self.x,
                inputs: self.inputs,
                params: self.params,
                mode: self.mode,
                evaluation: e,
            }));
        }
    }
}

/// Plug flow of a secondary fluid through an exchanger: the temperature each parcel had when it
/// left the heat exchange, by the volume that had passed then. The outlet shows the parcel that
/// left one hold-up volume ago: a transport delay of ρ V / ṁ, which follows the flow when it
/// changes. The heat exchange itself stays the static ε-NTU of the walls (the glycol's heat
/// capacity in the annulus is transport, not storage). Samples are taken at communication
/// points and interpolated linearly in volume.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Transport {
    /// Volume passed since initialisation, m³.
    passed: f64,
    /// (volume passed, temperature) at each sample, oldest first.
    history: std::collections::VecDeque<(f64, f64)>,
}

impl Transport {
    /// At rest: every parcel in the exchanger left at `t`.
    pub fn steady(t: f64) -> Self {
        let mut history = std::collections::VecDeque::new();
        history.push_back((0.0, t));
        Self {
            passed: 0.0,
            history,
        }
    }

    /// `dv` more volume passed; the parcel leaving the exchange now has temperature `t`.
    pub fn push(&mut self, dv: f64, t: f64, hold_up: f64) {
        self.passed += dv;
        self.history.push_back((self.passed, t));
        // Keep one sample at or before the parcel now at the outlet.
        while self.history.len() > 2 && self.history[1].0 <= self.passed - hold_up {
            self.history.pop_front();
        }
    }

    /// Temperature at the outlet of a hold-up `hold_up` (m³); None before any sample.
    pub fn outlet(&self, hold_up: f64) -> Option<f64> {
        let at = self.passed - hold_up;
        let h = &self.history;
        let &(v0, t0) = h.front()?;
        if at <= v0 {
            return Some(t0);
        }
        for (&(va, ta), &(vb, tb)) in h.iter().zip(h.iter().skip(1)) {
            if at <= vb {
                return Some(ta + (tb - ta) * (at - va) / (vb - va));
            }
        }
        h.back().map(|&(_, t)| t)
    }
}

/// Inputs a fraction `l` of the way from `a` to `b`, with Av and N saturated first.
fn blend(a: &Inputs, b: &Inputs, l: f64) -> Inputs {
    let m = |x: f64, y: f64| x + l * (y - x);
    Inputs {
        av: m(a.av_sat(), b.av_sat()),
        n: m(a.n_sat(), b.n_sat()),
        tc_sec_in: m(a.tc_sec_in, b.tc_sec_in),
        mc_sec: m(a.mc_sec, b.mc_sec),
        pc_sec_in: m(a.pc_sec_in, b.pc_sec_in),
        te_sec_in: m(a.te_sec_in, b.te_sec_in),
        me_sec: m(a.me_sec, b.me_sec),
        pe_sec_in: m(a.pe_sec_in, b.pe_sec_in),
        t_surr: m(a.t_surr, b.t_surr),
    }
}

/// Projects x onto the charge manifold {charge(x) = params.charge}: with c = charge(x) - charge,
/// g its gradient and W = diag(state_scale²) (the scales of the error weights),
/// x -= c W g / (gᵀ W g), one Newton step of the scalar condition along the weighted
/// least-squares direction. The integrator conserves only linear invariants, and the charge to
/// its tolerance (≈ 3e-8 of it per communication step, 1.4e-6 while the condenser outlet
/// flashes). The step is repeated once, after evaluating again, when |c| was above
/// `RECHECK` of the charge: the residual after one step measured ≤ 0.1 c² (relative), so below
/// that it is under 1e-15, far inside the 1e-12 aimed at. `known` is the charge and its
/// gradient at x if already evaluated.
pub fn project_charge(
    p: &Params,
    u: &Inputs,
    x: &mut StateVector,
    mode: Mode,
    known: Option<(f64, StateVector)>,
) -> Result<(), CycleError> {
    const RECHECK: f64 = 1e-7;
    let w = cycle::state_scale(p).map(|s| s * s);
    let mut known = known;
    for _ in 0..2 {
        let (charge, g) = match known.take() {
            Some(k) => k,
            None => {
                let e = cycle::evaluate(p, u, x, mode)?;
                (e.charge(), e.charge_gradient())
            }
        };
        let c = charge - p.charge;
        if c.abs() <= 1e-12 * p.charge {
            return Ok(());
        }
        let wg = w.component_mul(&g);
        let gwg = g.dot(&wg);
        if !(gwg > 0.0 && gwg.is_finite()) {
            return Err(CycleError::NonFinite("charge gradient"));
        }
        *x -= wg * (c / gwg);
        if c.abs() <= RECHECK * p.charge {
            return Ok(());
        }
    }
    Ok(())
}

/// The zone-switching function of the state's mode: >= 0 where a switch is due, 1 at the
/// overshoot the integrator accepts (`switch_overshoot`), NaN where it cannot be evaluated (no
/// switch then).
fn switch_function(p: &Params, x: &StateVector, mode: Mode) -> f64 {
    let n = &p.numerics;
    if mode.evap_flooded {
        match fluid::saturation(x[ix::E_P]) {
            Ok(sat) => {
                let quality = (x[ix::E_H] - sat.h_f) / (sat.h_g - sat.h_f);
                (quality - n.dry_quality) / (n.switch_overshoot * (n.dry_quality - 1.0))
            }
            Err(_) => f64::NAN,
        }
    } else {
        let share = 1.0 - x[ix::E_L1] / p.evap.length;
        (n.flood_fraction - share) / (n.switch_overshoot * n.flood_fraction)
    }
}

/// Whether the state has reached a zone-switching surface of its mode.
fn switch_due(p: &Params, x: &StateVector, mode: Mode) -> bool {
    switch_function(p, x, mode) >= 0.0
}

/// Evaporator mass and internal energy at a state.
fn evap_storage(
    p: &Params,
    u: &Inputs,
    x: &StateVector,
    mode: Mode,
) -> Result<(f64, f64), CycleError> {
    let e = cycle::evaluate(p, u, x, mode)?;
    Ok((e.evap.mass, e.evap.energy))
}

/// The state in the other evaporator mode holding the same refrigerant mass and internal energy
/// in the evaporator (so the charge is conserved across the switch) and the same wall energy, by
/// Newton on two states of the new zone layout. None when the other mode has no consistent
/// state here yet (the switch is tried again after the next step).
fn switch_zones(
    p: &Params,
    u: &Inputs,
    x: &StateVector,
    mode: Mode,
) -> Result<Option<(StateVector, Mode)>, String> {
    let (m0, u0) = evap_storage(p, u, x, mode)
        .map_err(|e| format!("zone switch: storage at the switching state: {e}"))?;
    let l = p.evap.length;
    let target = Mode {
        evap_flooded: !mode.evap_flooded,
    };
    let mut xn = *x;
    if target.evap_flooded {
        // Wall energy C'(L1 Tw1 + L2 Tw2) moves into the single wall.
        let l1 = x[ix::E_L1];
        xn[ix::E_TW1] = (l1 * x[ix::E_TW1] + (l - l1) * x[ix::E_TW2]) / l;
        xn[ix::E_L1] = l;
    } else {
        // The superheated zone reappears with the share of the length that the linear quality
        // profile of the flooded zone spends beyond x = 1. The tracked pseudo wall temperature
        // becomes the new zone's, set equal to keep the wall energy exact.
        let sat = fluid::saturation(x[ix::E_P])
            .map_err(|e| format!("zone switch: saturation at the switching state: {e}"))?;
        let q = |h: f64| (h - sat.h_f) / (sat.h_g - sat.h_f);
        let (x_in, x_out) = (q(x[ix::C_H]), q(x[ix::E_H]));
        xn[ix::E_TW2] = x[ix::E_TW1];
        xn[ix::E_L1] = l * (1.0 - (x_out - 1.0) / (x_out - x_in));
    }
    // Unknowns: (Pe, h_out) when flooding (L1 = L is fixed), (Pe, L1) when the superheated zone
    // reappears (h_out kept, so the superheat is continuous).
    let cols = if target.evap_flooded {
        [ix::E_P, ix::E_H]
    } else {
        [ix::E_P, ix::E_L1]
    };
    let residual = |v: &nalgebra::SVector<f64, 2>| {
        let mut xt = xn;
        xt[cols[0]] = v[0];
        xt[cols[1]] = v[1];
        let (m, e) = evap_storage(p, u, &xt, target)?;
        Ok::<_, CycleError>(nalgebra::SVector::<f64, 2>::new(
            (m - m0) / m0,
            (e - u0) / (m0 * 1.0e5),
        ))
    };
    let v0 = nalgebra::SVector::<f64, 2>::new(xn[cols[0]], xn[cols[1]]);
    let second = if target.evap_flooded { 1.0e3 } else { 0.1 };
    let scale = nalgebra::SVector::<f64, 2>::new(1.0e4, second);
    let Ok((v, _)) = solver::newton(residual, v0, &scale, 1e-12, 40) else {
        return Ok(None);
    };
    xn[cols[0]] = v[0];
    xn[cols[1]] = v[1];
    // Accept only a state that does not call for the opposite switch at once.
    if switch_due(p, &xn, target) || cycle::derivatives(p, u, &xn, target).is_err() {
        return Ok(None);
    }
    Ok(Some((xn, target)))
}

/// Eigenvalues (re, im) of the Jacobian of dx/dt at the plant's state and inputs, by central
/// differences, slowest first.
pub fn open_loop_poles(plant: &Plant) -> Result<Vec<(f64, f64)>, CycleError> {
    let (p, u, x0) = (plant.params, plant.inputs, plant.state());
    let scale = cycle::state_scale(&p);
    let mut j = nalgebra::SMatrix::<f64, NX, NX>::zeros();
    for c in 0..NX {
        let d = 1e-6 * scale[c];
        let (mut xp, mut xm) = (x0, x0);
        xp[c] += d;
        xm[c] -= d;
        let fp = cycle::derivatives(&p, &u, &xp, plant.mode)?;
        let fm = cycle::derivatives(&p, &u, &xm, plant.mode)?;
        j.set_column(c, &((fp - fm) / (2.0 * d)));
    }
    let mut poles: Vec<(f64, f64)> = j
        .complex_eigenvalues()
        .iter()
        .map(|e| (e.re, e.im))
        .collect();
    poles.sort_by(|a, b| b.0.total_cmp(&a.0));
    Ok(poles)
}

#[cfg(test)]
mod transport_tests {
    use super::Transport;

    #[test]
    fn plug_flow_delays_by_the_hold_up_and_follows_the_flow() {
        // 0.5 L at 0.1 L/s: a step at the inlet of the outlet path shows 5 s later.
        let v = 0.5e-3;
        let mut tr = Transport::steady(250.0);
        let mut seen = Vec::new();
        for k in 1..=10 {
            let t = if k >= 2 { 251.0 } else { 250.0 };
            tr.push(0.1e-3, t, v);
            seen.push(tr.outlet(v).unwrap());
        }
        // The 251 K parcel left at k = 2 (volume 0.2 L); it is out at volume 0.7 L: k = 7.
        assert_eq!(&seen[..6], &[250.0; 6]);
        assert!((seen[6] - 251.0).abs() < 1e-12, "{seen:?}");
        // Halving the flow doubles the delay: after a new step, 10 samples for 0.5 L.
        let mut tr = Transport::steady(250.0);
        let mut k_out = None;
        for k in 1..=20 {
            tr.push(0.05e-3, if k >= 2 { 251.0 } else { 250.0 }, v);
            if k_out.is_none() && tr.outlet(v).unwrap() > 250.999 {
                k_out = Some(k);
            }
        }
        assert_eq!(k_out, Some(12));
        // Bounded memory: only what the hold-up needs is kept.
        assert!(tr.history.len() <= 12, "{}", tr.history.len());
        assert_eq!(Transport::default().outlet(v), None);
    }
}

#[cfg(test)]
mod evaluation_cache_tests {
    use super::*;

    /// What the cache must return: the cycle evaluated afresh at the plant's state.
    fn fresh(pl: &Plant) -> (f64, f64, f64) {
        let e = cycle::evaluate(&pl.params, &pl.inputs, &pl.state(), pl.mode).unwrap();
        (e.charge(), e.evap.t_sec_out, e.m_valve)
    }

    fn cached(pl: &Plant) -> (f64, f64, f64) {
        let e = pl.evaluation().unwrap();
        (e.charge(), e.evap.t_sec_out, e.m_valve)
    }

    #[test]
    fn the_cached_evaluation_follows_state_inputs_and_parameters() {
        let mut pl = Plant::new(Params::default(), Inputs::default());
        pl.initialize().unwrap();
        pl.step(1.0).unwrap();
        assert!(pl.last.is_some(), "a step leaves its end evaluation");
        assert_eq!(cached(&pl), fresh(&pl));
        pl.inputs.av += 5.0;
        assert!(
            cached(&pl).2 > fresh_before_change(&pl),
            "a new valve opening is seen"
        );
        assert_eq!(cached(&pl), fresh(&pl));
        pl.params.valve.cv *= 1.1;
        assert_eq!(cached(&pl), fresh(&pl));
        pl.x[ix::E_P] *= 1.0 + 1e-6;
        assert_eq!(cached(&pl), fresh(&pl));
    }

    /// Valve flow at the state with the valve as it was before the change above.
    fn fresh_before_change(pl: &Plant) -> f64 {
        let mut u = pl.inputs;
        u.av -= 5.0;
        cycle::evaluate(&pl.params, &u, &pl.state(), pl.mode)
            .unwrap()
            .m_valve
    }
}
