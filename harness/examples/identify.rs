//! Identify the plant: open-loop steps from the nominal steady state, one FOPDT model per channel,
//! the SIMC gains they give, and the feasibility of the standard scenario under C1 and C2.
//!
//! ```text
//! cargo run --release -p harness --example identify -- [--plant P.fmu] [--controller C.fmu]
//!     [--out target/identify.json] [--check] [--candidate]
//! ```
//!
//! Everything goes through `fmi2::import`, as any FMI master would see the FMUs.
//!
//! Fit: least squares on the normalised step response `z(t) = (y(t) - y_base(t)) / (K du)`, with
//! `K` the settled gain (mean of the last 5 % of the record) and `(tau, theta)` minimised by
//! Nelder-Mead (argmin, already the harness's optimiser) from the two-point estimate
//! (28.3 % / 63.2 %). Least squares uses every sample, so a response with two time scales (a fast
//! part and a slow creep, as the moving-boundary evaporator gives) is averaged over, not judged by
//! two points that each fall in one scale. An inverse start (z < 0) is set to 0 in the target:
//! it is treated as dead time, as Skogestad's half rule adds an inverse-response time constant
//! to the effective delay. Overshoot is kept in the target; the shape is reported either way.
//!
//! Both signs are stepped. The model committed for tuning is the fit of the odd part
//! `(z+ + z-)/2` of the two normalised responses (the central difference): it cancels the
//! even-order part of the nonlinearity, so it is the best linear estimate at the nominal point.
//! The asymmetry is reported as the relative difference of the two signs' K, tau and theta.
//!
//! Closed-loop model of C6 (`lffc = 3`, `fmu_controller::ilc`): C1 around the plant, references and
//! disturbances held at the nominal point, each plant input moved by `±STEP` from t = 0 on top of
//! C1's command (where C6's feedforward acts: before the saturation the two are the same in a
//! linear loop); the step response is the central difference `(y+ - y-) / (2 du)` at every sample
//! over one trial. `--loop-model FILE` writes it (the committed one is
//! `fmu-controller/resources/c1_closed_loop.json`); `--check` compares it with the committed file.
//!
//! `--check` exits non-zero if a committed model (`fmu_controller::tuning::IDENTIFIED_MODELS`)
//! differs from the one identified now by more than 5 % (K and tau relative; theta relative to
//! `tau + theta`, since theta may be near 0), if the committed gains are not what SIMC gives on
//! the committed models, or if the standard scenario fails its feasibility rule under C1 or C2 does
//! not beat C1. `--candidate` runs the scenario with the gains tuned on the models identified now
//! (linked from the `fmu_controller` rlib) instead of the controller FMU's start values.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, anyhow, bail};
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use fmi2::import::{Fmu, Instance, StepStatus};
use fmi2::model_description::{ModelDescription, VariableType};
use fmu_controller::ilc::{ClosedLoopModel, MODEL_FORMAT, MODEL_VERSION};
use fmu_controller::operating_point::{AV, INPUT_MAX, INPUT_MIN, N, NOMINAL_INPUTS, TSEC, TSH};
use fmu_controller::pid::PidGains;
use fmu_controller::tuning::{
    DefaultTuning, Fopdt, IDENTIFIED_MODELS, PlantModels, TauCRule, default_tuning,
    default_tuning_with,
};
use harness::cosim::scenario::Scenario;
use harness::pid2018;
use harness::pid2018::indices::{self, Trial, Weights};
use serde_json::json;

/// Recording (communication) step of the open-loop experiments (s).
const H: f64 = 0.5;
/// Length of each open-loop experiment (s); the slowest channel settles within about 1200 s.
const DURATION: f64 = 2400.0;
/// Step sizes: Av by 2 % of its nominal value, N by 1 Hz (small enough to stay near linear).
const STEP: [f64; 2] = [0.02 * NOMINAL_INPUTS[AV], 1.0];
/// The closed-loop model committed with the controller FMU.
const LOOP_MODEL: &str = "fmu-controller/resources/c1_closed_loop.json";

/// Tolerance of `--check`.
const CHECK_TOL: f64 = 0.05;
/// "Under C1 no input may sit on a limit at all" (benchmark.md §2, revision 2).
const LIMIT_BUDGET_S: f64 = 0.0;

const INPUTS: [&str; 2] = ["Av", "N"];
const OUTPUTS: [&str; 2] = ["Tsec_evap_out", "TSH"];

fn vr(md: &ModelDescription, name: &str) -> Result<u32> {
    md.variable(name)
        .map(|v| v.value_reference)
        .ok_or_else(|| anyhow!("the FMU has no variable `{name}`"))
}

fn real_start(md: &ModelDescription, name: &str) -> Result<f64> {
    match md.variable(name).map(|v| &v.kind) {
        Some(VariableType::Real(a)) => a.start.ok_or_else(|| anyhow!("`{name}` has no start")),
        _ => bail!("`{name}` is not a Real variable"),
    }
}

/// A plant instance initialised at the nominal point (its start values).
fn nominal_plant(fmu: &Fmu, name: &str, stop: f64) -> Result<Instance> {
    let mut p = fmu.instantiate(name, true)?;
    p.setup_experiment(None, 0.0, Some(stop))?;
    p.enter_initialization_mode()?;
    p.exit_initialization_mode()?;
    Ok(p)
}

fn step(inst: &mut Instance, who: &str, t: f64, h: f64) -> Result<()> {
    match inst.do_step(t, h, true)? {
        StepStatus::Ok | StepStatus::Warning => Ok(()),
        StepStatus::Discard {
            last_successful_time,
            ..
        } => {
            let log: Vec<String> = inst
                .take_log()
                .into_iter()
                .filter(|m| m.status != Ok(fmi2::abi::Status::Ok))
                .map(|m| m.message)
                .collect();
            bail!(
                "{who}: DoStep at t = {t} s discarded (last successful t = {last_successful_time} s): {}",
                log.join("; ")
            )
        }
    }
}

/// Outputs `[Tsec_evap_out, TSH]` every `H` from t = 0 with input `input` moved by `du` at t = 0.
fn open_loop(fmu: &Fmu, input: Option<(usize, f64)>) -> Result<Vec<[f64; 2]>> {
    let md = fmu.model_description();
    let y_vr = [vr(md, OUTPUTS[0])?, vr(md, OUTPUTS[1])?];
    let mut p = nominal_plant(fmu, "identify", DURATION)?;
    let mut y = [0.0; 2];
    p.get_real(&y_vr, &mut y)?;
    if let Some((j, du)) = input {
        let v = real_start(md, INPUTS[j])? + du;
        p.set_real(&[vr(md, INPUTS[j])?], &[v])?;
    }
    let n = (DURATION / H).round() as usize;
    let mut rec = Vec::with_capacity(n + 1);
    rec.push(y);
    for k in 0..n {
        let t = k as f64 * H;
        step(&mut p, "plant", t, H)?;
        p.take_log();
        p.get_real(&y_vr, &mut y)?;
        rec.push(y);
    }
    p.terminate()?;
    Ok(rec)
}

#[derive(Clone, Copy, Debug, serde::Serialize)]
struct Shape {
    /// Lowest normalised value (< 0: inverse response).
    min: f64,
    /// Highest normalised value (> 1: overshoot).
    max: f64,
    /// Change of the normalised response over the last 10 % of the record (settling check).
    drift_end: f64,
}

#[derive(Clone, Copy, Debug, serde::Serialize)]
struct Fit {
    k: f64,
    tau: f64,
    theta: f64,
    two_point_tau: f64,
    two_point_theta: f64,
    /// RMS of the normalised residual of the least-squares fit (1 = the whole step).
    rms: f64,
    shape: Shape,
}

impl Fit {
    fn model(&self) -> Fopdt {
        Fopdt {
            k: self.k,
            tau: self.tau,
            theta: self.theta,
        }
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// First time the normalised response reaches `level`, linearly interpolated.
fn crossing(z: &[f64], level: f64) -> Result<f64> {
    let i = z.iter().position(|v| *v >= level).ok_or_else(|| {
        anyhow!(
            "the response never reaches {:.1} % of its final value",
            100.0 * level
        )
    })?;
    if i == 0 {
        return Ok(0.0);
    }
    let (a, b) = (z[i - 1], z[i]);
    Ok(((i - 1) as f64 + (level - a) / (b - a)) * H)
}

fn fopdt_unit(t: f64, tau: f64, theta: f64) -> f64 {
    if t > theta {
        1.0 - (-(t - theta) / tau).exp()
    } else {
        0.0
    }
}

/// Least-squares cost of `(ln tau, theta)` against the clipped normalised response.
struct LsCost<'a> {
    target: &'a [f64],
}

impl CostFunction for LsCost<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let (tau, theta) = (p[0].exp(), p[1]);
        if !(tau.is_finite() && tau > 0.0) || theta < 0.0 {
            // Nelder-Mead needs an ordered finite value outside the feasible set.
            return Ok(1e6 + theta.abs());
        }
        Ok(self
            .target
            .iter()
            .enumerate()
            .map(|(k, z)| (z - fopdt_unit(k as f64 * H, tau, theta)).powi(2))
            .sum())
    }
}

/// Fits one gain-per-unit-input response `g(t)` (already divided by the signed step).
fn fit(g: &[f64]) -> Result<Fit> {
    let n = g.len();
    let tail = &g[n - n / 20..];
    let k = mean(tail);
    if !(k.is_finite() && k != 0.0) {
        bail!("the response has no settled gain (K = {k})");
    }
    let z: Vec<f64> = g.iter().map(|v| v / k).collect();
    let shape = Shape {
        min: z.iter().cloned().fold(f64::INFINITY, f64::min),
        max: z.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        drift_end: z[n - 1] - z[n - 1 - n / 10],
    };
    let t28 = crossing(&z, 0.283)?;
    let t63 = crossing(&z, 0.632)?;
    let tau0 = (1.5 * (t63 - t28)).max(H);
    let theta0 = (t63 - tau0).max(0.0);
    let target: Vec<f64> = z.iter().map(|v| v.max(0.0)).collect();
    let start = vec![tau0.ln(), theta0];
    let simplex = vec![
        start.clone(),
        vec![start[0] + 0.3, start[1]],
        vec![start[0], start[1] + 2.0],
    ];
    let solver = NelderMead::new(simplex).with_sd_tolerance(1e-12)?;
    let res = Executor::new(LsCost { target: &target }, solver)
        .configure(|s| s.max_iters(2000))
        .run()?;
    let best = res
        .state()
        .get_best_param()
        .cloned()
        .ok_or_else(|| anyhow!("Nelder-Mead returned no point"))?;
    let rms = (res.state().get_best_cost() / n as f64).sqrt();
    Ok(Fit {
        k,
        tau: best[0].exp(),
        theta: best[1],
        two_point_tau: tau0,
        two_point_theta: theta0,
        rms,
        shape,
    })
}

struct Channel {
    plus: Fit,
    minus: Fit,
    odd: Fit,
}

struct Identified {
    y0: [f64; 2],
    baseline_drift: [f64; 2],
    channels: [[Channel; 2]; 2],
}

impl Identified {
    fn models(&self) -> PlantModels {
        let m = |o: usize, i: usize| self.channels[o][i].odd.model();
        PlantModels {
            channel: [[m(0, 0), m(0, 1)], [m(1, 0), m(1, 1)]],
        }
    }
}

fn identify(fmu: &Fmu) -> Result<Identified> {
    let base = open_loop(fmu, None)?;
    let y0 = base[0];
    let mut drift = [0.0f64; 2];
    for y in &base {
        for o in 0..2 {
            drift[o] = drift[o].max((y[o] - y0[o]).abs());
        }
    }
    // [input][sign] -> per-unit responses [output][sample]
    let mut per_unit = Vec::new();
    for (j, step) in STEP.iter().enumerate() {
        let mut signs = Vec::new();
        for du in [*step, -*step] {
            let rec = open_loop(fmu, Some((j, du)))?;
            let g: [Vec<f64>; 2] = std::array::from_fn(|o| {
                rec.iter()
                    .zip(&base)
                    .map(|(y, b)| (y[o] - b[o]) / du)
                    .collect()
            });
            signs.push(g);
        }
        per_unit.push(signs);
    }
    let chan = |o: usize, j: usize| -> Result<Channel> {
        let (gp, gm) = (&per_unit[j][0][o], &per_unit[j][1][o]);
        let odd: Vec<f64> = gp.iter().zip(gm).map(|(a, b)| 0.5 * (a + b)).collect();
        let name = format!("{} <- {}", OUTPUTS[o], INPUTS[j]);
        Ok(Channel {
            plus: fit(gp).with_context(|| format!("{name}, + step"))?,
            minus: fit(gm).with_context(|| format!("{name}, - step"))?,
            odd: fit(&odd).with_context(|| format!("{name}, odd part"))?,
        })
    };
    Ok(Identified {
        y0,
        baseline_drift: drift,
        channels: [[chan(0, 0)?, chan(0, 1)?], [chan(1, 0)?, chan(1, 1)?]],
    })
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b) / b.abs().max(f64::MIN_POSITIVE)
}

fn shape_word(s: &Shape) -> String {
    let mut w = Vec::new();
    if s.min < -0.05 {
        w.push(format!("inverse to {:.0} %", 100.0 * s.min));
    }
    if s.max > 1.05 {
        w.push(format!("overshoot to {:.0} %", 100.0 * s.max));
    }
    if s.drift_end.abs() > 0.02 {
        w.push(format!(
            "NOT settled ({:+.1} % in last 10 %)",
            100.0 * s.drift_end
        ));
    }
    if w.is_empty() {
        "monotone".into()
    } else {
        w.join(", ")
    }
}

fn print_models(id: &Identified) {
    println!(
        "nominal steady state: Tsec_evap_out = {:.4} degC, TSH = {:.4} K (drift without a step: {:.2e} K, {:.2e} K)",
        id.y0[0], id.y0[1], id.baseline_drift[0], id.baseline_drift[1]
    );
    println!(
        "steps: Av {:+.4} % / {:+.4} %, N {:+.1} Hz / {:+.1} Hz, record every {H} s for {DURATION} s",
        STEP[0], -STEP[0], STEP[1], -STEP[1]
    );
    println!(
        "{:<24} {:>5} {:>11} {:>8} {:>7} {:>8} {:>7} {:>7}  shape",
        "channel", "sign", "K", "tau s", "theta", "2pt tau", "2pt th", "rms"
    );
    for (row, out_name) in id.channels.iter().zip(OUTPUTS) {
        for (j, (c, in_name)) in row.iter().zip(INPUTS).enumerate() {
            let unit = if j == AV { "/%" } else { "/Hz" };
            for (sign, f) in [("+", &c.plus), ("-", &c.minus), ("odd", &c.odd)] {
                println!(
                    "{:<24} {:>5} {:>9.5}{:<3} {:>8.2} {:>7.2} {:>8.2} {:>7.2} {:>7.4}  {}",
                    format!("{out_name} <- {in_name}"),
                    sign,
                    f.k,
                    unit,
                    f.tau,
                    f.theta,
                    f.two_point_tau,
                    f.two_point_theta,
                    f.rms,
                    shape_word(&f.shape)
                );
            }
            println!(
                "{:<24} asymmetry (+ vs -): K {:+.1} %, tau {:+.1} %, theta {:+.2} s",
                "",
                100.0 * rel(c.plus.k, c.minus.k),
                100.0 * rel(c.plus.tau, c.minus.tau),
                c.plus.theta - c.minus.theta
            );
        }
    }
}

fn gains_json(g: &PidGains) -> serde_json::Value {
    json!({"kp": g.kp, "ti": g.ti, "td": g.td, "n": g.n, "b": g.b, "c": g.c})
}

fn print_tuning(t: &DefaultTuning, rule: &TauCRule) {
    println!("SIMC tau_c rule: {}", rule.describe());
    let row = |name: &str, g: &PidGains| {
        println!(
            "  {name:<14} Kp {:>10.4}  Ti {:>8.2} s  Td {:>6.3} s",
            g.kp, g.ti, g.td
        )
    };
    row("C1 Tsec<-N", &t.c1[TSEC]);
    row("C1 TSH<-Av", &t.c1[TSH]);
    row("C2 Tsec", &t.c2[TSEC]);
    row("C2 TSH", &t.c2[TSH]);
    row("PI* Tsec<-N", &t.pi_star[TSEC]);
    row("PI* TSH<-Av", &t.pi_star[TSH]);
    let d = &t.c2_decoupler;
    println!(
        "  C2 decoupler   [Av <- Tsec, Av <- TSH; N <- Tsec, N <- TSH] = [{:.4}, {:.4}; {:.4}, {:.4}]",
        d[AV][TSEC], d[AV][TSH], d[N][TSEC], d[N][TSH]
    );
}

/// The controller parameters that carry a tuning, by FMU name.
fn tuning_parameters(t: &DefaultTuning) -> Vec<(String, f64)> {
    let mut v = Vec::new();
    let loops = [
        ("C1", &t.c1, true),
        ("C2", &t.c2, true),
        ("PIstar", &t.pi_star, false),
    ];
    for (ctl, g, pid) in loops {
        for (l, name) in [(TSEC, "Tsec"), (TSH, "TSH")] {
            let g = &g[l];
            let mut f = vec![("Kp", g.kp), ("Ti", g.ti), ("b", g.b)];
            if pid {
                f.extend([("Td", g.td), ("N", g.n), ("c", g.c)]);
            }
            for (field, value) in f {
                v.push((format!("{ctl}_{name}_{field}"), value));
            }
        }
    }
    let d = &t.c2_decoupler;
    v.push(("C2_D_Av_Tsec".into(), d[AV][TSEC]));
    v.push(("C2_D_Av_TSH".into(), d[AV][TSH]));
    v.push(("C2_D_N_Tsec".into(), d[N][TSEC]));
    v.push(("C2_D_N_TSH".into(), d[N][TSH]));
    v
}

/// One closed-loop run of the standard scenario, controller-first Gauss-Seidel at Ts.
fn closed_loop(
    plant_fmu: &Fmu,
    ctl_fmu: &Fmu,
    scenario: &Scenario,
    controller: i32,
    params: &[(String, f64)],
    trace_dir: &Path,
) -> Result<Trial> {
    let ts = pid2018::TS;
    let steps = (pid2018::DURATION / ts).round() as usize;
    let (pmd, cmd) = (plant_fmu.model_description(), ctl_fmu.model_description());
    let mut p = nominal_plant(plant_fmu, "plant", pid2018::DURATION)?;
    let mut c = ctl_fmu.instantiate("controller", false)?;
    c.setup_experiment(None, 0.0, Some(pid2018::DURATION))?;
    c.enter_initialization_mode()?;
    c.set_integer(
        &[vr(cmd, "controller")?, vr(cmd, "lffc")?],
        &[controller, 0],
    )?;
    c.set_boolean(&[vr(cmd, "learn")?], &[false])?;
    c.set_real(
        &[vr(cmd, "Ts")?, vr(cmd, "trial_length")?],
        &[ts, pid2018::DURATION],
    )?;
    for (name, value) in params {
        c.set_real(&[vr(cmd, name)?], &[*value])?;
    }
    c.exit_initialization_mode()?;

    let y_vr = [vr(pmd, OUTPUTS[0])?, vr(pmd, OUTPUTS[1])?];
    let u_vr_p = [vr(pmd, INPUTS[0])?, vr(pmd, INPUTS[1])?];
    let u_vr_c = [vr(cmd, INPUTS[0])?, vr(cmd, INPUTS[1])?];
    let ym_vr_c = [vr(cmd, OUTPUTS[0])?, vr(cmd, OUTPUTS[1])?];
    let r_vr_c = [vr(cmd, "Tsec_evap_out_ref")?, vr(cmd, "TSH_ref")?];
    let mut y = [0.0; 2];
    p.get_real(&y_vr, &mut y)?;
    let abs = pid2018::absolute_scenario(scenario, (y[0], y[1]))?;
    let col = |n: &str| {
        abs.column(n)
            .ok_or_else(|| anyhow!("scenario has no column `{n}`"))
    };
    let r_col = [col("Tsec_evap_out_ref")?, col("TSH_ref")?];
    let d_names = ["Tc_sec_in", "Te_sec_in"];
    let d_col = [col(d_names[0])?, col(d_names[1])?];
    let d_vr = [vr(pmd, d_names[0])?, vr(pmd, d_names[1])?];

    let mut tr = Trial {
        ts,
        ..Default::default()
    };
    let mut u = [0.0; 2];
    for k in 0..steps {
        let t = k as f64 * ts;
        let r = [
            abs.value(r_col[0], t, false, true),
            abs.value(r_col[1], t, false, true),
        ];
        let d = [
            abs.value(d_col[0], t, false, true),
            abs.value(d_col[1], t, false, true),
        ];
        c.set_real(&ym_vr_c, &y)?;
        c.set_real(&r_vr_c, &r)?;
        step(&mut c, "controller", t, ts)?;
        c.get_real(&u_vr_c, &mut u)?;
        p.set_real(&u_vr_p, &u)?;
        p.set_real(&d_vr, &d)?;
        tr.time.push(t);
        for i in 0..2 {
            tr.r[i].push(r[i]);
            tr.y[i].push(y[i]);
            tr.u[i].push(u[i]);
        }
        if let Err(e) = step(&mut p, "plant", t, ts) {
            write_trace(&tr, controller, trace_dir);
            return Err(e);
        }
        p.take_log();
        p.get_real(&y_vr, &mut y)?;
    }
    p.terminate()?;
    c.terminate()?;
    write_trace(&tr, controller, trace_dir);
    Ok(tr)
}

/// C1 around the nominal plant at constant references for one trial, plant input `input` moved by
/// `du` from t = 0 on top of C1's command: `[Tsec_evap_out, TSH]` (degC, K) at each sample, and
/// the plant inputs `[Av, N]` applied from it.
type LoopSample = ([f64; 2], [f64; 2]);
type LoopResponse = Vec<LoopSample>;
fn loop_response(plant_fmu: &Fmu, ctl_fmu: &Fmu, input: usize, du: f64) -> Result<LoopResponse> {
    let ts = pid2018::TS;
    let steps = (pid2018::DURATION / ts).round() as usize;
    let (pmd, cmd) = (plant_fmu.model_description(), ctl_fmu.model_description());
    let mut p = nominal_plant(plant_fmu, "plant", pid2018::DURATION)?;
    let mut c = ctl_fmu.instantiate("controller", false)?;
    c.setup_experiment(None, 0.0, Some(pid2018::DURATION))?;
    c.enter_initialization_mode()?;
    c.set_integer(&[vr(cmd, "controller")?, vr(cmd, "lffc")?], &[1, 0])?;
    c.set_real(&[vr(cmd, "Ts")?], &[ts])?;
    c.exit_initialization_mode()?;
    let y_vr = [vr(pmd, OUTPUTS[0])?, vr(pmd, OUTPUTS[1])?];
    let u_vr_p = [vr(pmd, INPUTS[0])?, vr(pmd, INPUTS[1])?];
    let u_vr_c = [vr(cmd, INPUTS[0])?, vr(cmd, INPUTS[1])?];
    let ym_vr_c = [vr(cmd, OUTPUTS[0])?, vr(cmd, OUTPUTS[1])?];
    let r_vr_c = [vr(cmd, "Tsec_evap_out_ref")?, vr(cmd, "TSH_ref")?];
    let mut y = [0.0; 2];
    p.get_real(&y_vr, &mut y)?;
    let r = y;
    let mut out = Vec::with_capacity(steps);
    let mut u = [0.0; 2];
    for k in 0..steps {
        let t = k as f64 * ts;
        out.push((y, [0.0; 2]));
        c.set_real(&ym_vr_c, &y)?;
        c.set_real(&r_vr_c, &r)?;
        step(&mut c, "controller", t, ts)?;
        c.get_real(&u_vr_c, &mut u)?;
        u[input] += du;
        out.last_mut().expect("pushed").1 = u;
        p.set_real(&u_vr_p, &u)?;
        step(&mut p, "plant", t, ts)?;
        p.get_real(&y_vr, &mut y)?;
    }
    p.terminate()?;
    c.terminate()?;
    Ok(out)
}

/// The closed-loop model of C1 around the plant (module doc).
fn loop_model(plant_fmu: &Fmu, ctl_fmu: &Fmu, plant_path: &Path) -> Result<ClosedLoopModel> {
    let mut step_resp: [[Vec<f64>; 2]; 2] = Default::default();
    let mut input_step: [[Vec<f64>; 2]; 2] = Default::default();
    for j in [AV, N] {
        let plus = loop_response(plant_fmu, ctl_fmu, j, STEP[j])?;
        let minus = loop_response(plant_fmu, ctl_fmu, j, -STEP[j])?;
        let diff = |f: &dyn Fn(&LoopSample) -> f64| -> Vec<f64> {
            plus.iter()
                .zip(&minus)
                .map(|(a, b)| (f(a) - f(b)) / (2.0 * STEP[j]))
                .collect()
        };
        for i in [TSEC, TSH] {
            step_resp[i][j] = diff(&|s| s.0[i]);
        }
        for i in [AV, N] {
            input_step[i][j] = diff(&|s| s.1[i]);
        }
    }
    Ok(ClosedLoopModel {
        format: MODEL_FORMAT.into(),
        version: MODEL_VERSION,
        description: format!(
            "C1 (controller FMU start values) around {} at its nominal point, references and \
             disturbances held; plant inputs Av and N each moved by +-{} % / +-{} Hz from t = 0 \
             on top of C1's command; outputs and plant inputs (step and C1's reaction); central \
             difference per unit input; by `cargo run --release -p harness --example identify -- \
             --loop-model FILE`",
            plant_path.display(),
            STEP[AV],
            STEP[N]
        ),
        controller: 1,
        ts: pid2018::TS,
        step: step_resp,
        input_step,
    })
}

/// Largest difference of two models' step responses, relative to each channel's peak.
fn loop_model_differences(now: &ClosedLoopModel, committed: &ClosedLoopModel) -> Vec<String> {
    let mut bad = Vec::new();
    let sets = [
        (&now.step, &committed.step, OUTPUTS),
        (&now.input_step, &committed.input_step, INPUTS),
    ];
    for (a_set, b_set, names) in sets {
        for i in 0..2 {
            for j in [AV, N] {
                let (a, b) = (&a_set[i][j], &b_set[i][j]);
                let peak = b.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                let diff = a
                    .iter()
                    .zip(b)
                    .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()));
                if a.len() != b.len() || diff > CHECK_TOL * peak {
                    bad.push(format!(
                        "closed-loop model {}<-{}: differs from {LOOP_MODEL} by {:.1} % of its peak",
                        names[i],
                        INPUTS[j],
                        100.0 * diff / peak
                    ));
                }
            }
        }
    }
    bad
}

/// The closed-loop record as CSV beside the JSON, for plots and for a failed run's post-mortem.
fn write_trace(tr: &Trial, controller: i32, dir: &Path) {
    let mut out = String::from("time,Tsec_evap_out_ref,Tsec_evap_out,TSH_ref,TSH,Av,N\n");
    for k in 0..tr.time.len() {
        out.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            tr.time[k], tr.r[0][k], tr.y[0][k], tr.r[1][k], tr.y[1][k], tr.u[0][k], tr.u[1][k]
        ));
    }
    let path = dir.join(format!("identify_C{controller}.csv"));
    if let Err(e) = harness::cosim::util::write_atomic(&path, out.as_bytes()) {
        eprintln!("identify: could not write {}: {e}", path.display());
    }
}

#[derive(Debug, serde::Serialize)]
struct LimitUse {
    /// Seconds on a limit in all, per input `[Av, N]`.
    total_s: [f64; 2],
    /// Longest uninterrupted stretch on a limit, per input (s).
    longest_s: [f64; 2],
    /// Input range used `[[Av min, Av max], [N min, N max]]`.
    range: [[f64; 2]; 2],
}

fn limit_use(tr: &Trial) -> LimitUse {
    let mut out = LimitUse {
        total_s: [0.0; 2],
        longest_s: [0.0; 2],
        range: [[f64::INFINITY, f64::NEG_INFINITY]; 2],
    };
    for j in 0..2 {
        let mut run = 0.0f64;
        for &u in &tr.u[j] {
            let on = u <= INPUT_MIN[j] + 1e-9 || u >= INPUT_MAX[j] - 1e-9;
            run = if on { run + tr.ts } else { 0.0 };
            if on {
                out.total_s[j] += tr.ts;
            }
            out.longest_s[j] = out.longest_s[j].max(run);
            out.range[j] = [out.range[j][0].min(u), out.range[j][1].max(u)];
        }
    }
    out
}

struct Feasibility {
    json: serde_json::Value,
    c1_within_limits: bool,
    j_c2: f64,
}

fn feasibility(
    plant: &Fmu,
    ctl: &Fmu,
    path: &Path,
    scenario: &Scenario,
    params: &[(String, f64)],
    trace_dir: &Path,
) -> Result<Feasibility> {
    let c1 = closed_loop(plant, ctl, scenario, 1, params, trace_dir)?;
    let c2 = closed_loop(plant, ctl, scenario, 2, params, trace_dir)?;
    let a1 = c1.absolute()?;
    let a2 = c2.absolute()?;
    let rel = indices::relative(&a2, &a1)?;
    let j = indices::combined(&rel, &Weights::default());
    let (l1, l2) = (limit_use(&c1), limit_use(&c2));
    let names = [
        "IAE1",
        "IAE2",
        "ITAE1(100,200)",
        "ITAE2(300,150)",
        "ITAE2(600,150)",
        "ITAE2(900,300)",
        "IAVU1 Av",
        "IAVU2 N",
    ];
    println!(
        "\nscenario {}, controller-first Gauss-Seidel, Ts = 1 s",
        path.display()
    );
    println!("{:<16} {:>12} {:>12} {:>8}", "index", "C1", "C2", "C2/C1");
    for (k, n) in names.iter().enumerate() {
        println!(
            "{n:<16} {:>12.4} {:>12.4} {:>8.4}",
            a1.as_array()[k],
            a2.as_array()[k],
            rel.0[k]
        );
    }
    println!("{:<16} {:>12} {:>12} {:>8.4}", "J (C2 vs C1)", "1", "", j);
    for (name, l) in [("C1", &l1), ("C2", &l2)] {
        println!(
            "{name}: on a limit Av {:.0} s (longest {:.0} s), N {:.0} s (longest {:.0} s); Av in [{:.2}, {:.2}] %, N in [{:.2}, {:.2}] Hz",
            l.total_s[0],
            l.longest_s[0],
            l.total_s[1],
            l.longest_s[1],
            l.range[0][0],
            l.range[0][1],
            l.range[1][0],
            l.range[1][1]
        );
    }
    let within = l1.total_s.iter().all(|s| *s <= LIMIT_BUDGET_S);
    println!(
        "feasibility (C1 on a limit <= {LIMIT_BUDGET_S} s in all, per input): {}",
        if within { "met" } else { "NOT met" }
    );
    println!(
        "C2 beats C1 (J < 1): {}",
        if j < 1.0 { "yes" } else { "NO" }
    );
    Ok(Feasibility {
        json: json!({
            "c1": {"absolute": a1, "limits": l1},
            "c2": {"absolute": a2, "limits": l2},
            "relative_c2_vs_c1": rel.to_map(),
            "j_c2_vs_c1": j,
            "c1_within_limit_budget": within,
        }),
        c1_within_limits: within,
        j_c2: j,
    })
}

/// `--check`: the committed models against the identified ones.
fn check_models(id: &PlantModels) -> Vec<String> {
    let mut bad = Vec::new();
    for (o, out_name) in OUTPUTS.iter().enumerate() {
        for (j, in_name) in INPUTS.iter().enumerate() {
            let (c, n) = (&IDENTIFIED_MODELS.channel[o][j], &id.channel[o][j]);
            let name = format!("{out_name} <- {in_name}");
            let mut cmp = |what: &str, committed: f64, now: f64, scale: f64| {
                if (committed - now).abs() > CHECK_TOL * scale {
                    bad.push(format!(
                        "{name} {what}: committed {committed:.6}, identified {now:.6}"
                    ));
                }
            };
            cmp("K", c.k, n.k, c.k.abs());
            cmp("tau", c.tau, n.tau, c.tau);
            cmp("theta", c.theta, n.theta, c.tau + c.theta);
        }
    }
    bad
}

/// `--check`: the controller FMU's start values are SIMC on the committed models.
fn check_start_values(ctl: &Fmu, t: &DefaultTuning) -> Result<Vec<String>> {
    let md = ctl.model_description();
    let mut bad = Vec::new();
    for (name, want) in tuning_parameters(t) {
        let got = real_start(md, &name)?;
        if (got - want).abs() > 1e-9 * want.abs().max(1.0) {
            bad.push(format!(
                "{name}: FMU start {got}, SIMC on IDENTIFIED_MODELS {want}"
            ));
        }
    }
    Ok(bad)
}

struct Args {
    plant: PathBuf,
    controller: PathBuf,
    out: PathBuf,
    scenario: PathBuf,
    check: bool,
    candidate: bool,
    /// Where to write the closed-loop model (C6), if asked.
    loop_model: Option<PathBuf>,
    rule: TauCRule,
    /// Extra controller parameters `NAME=VALUE` applied after the tuning (experiments).
    set: Vec<(String, f64)>,
}

fn args() -> Result<Args> {
    let mut a = Args {
        plant: PathBuf::from("target/fmu/RefrigerationPlant.fmu"),
        controller: PathBuf::from("target/fmu/PidLffcController.fmu"),
        out: PathBuf::from("target/identify.json"),
        scenario: pid2018::standard_scenario_path(),
        check: false,
        candidate: false,
        loop_model: None,
        rule: TauCRule::default(),
        set: Vec::new(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = || it.next().ok_or_else(|| anyhow!("{arg} needs a value"));
        match arg.as_str() {
            "--plant" => a.plant = value()?.into(),
            "--controller" => a.controller = value()?.into(),
            "--out" => a.out = value()?.into(),
            "--scenario" => a.scenario = value()?.into(),
            "--check" => a.check = true,
            "--loop-model" => a.loop_model = Some(value()?.into()),
            "--set" => {
                let v = value()?;
                let (n, x) = v
                    .split_once('=')
                    .ok_or_else(|| anyhow!("--set {v}: want NAME=VALUE"))?;
                let x: f64 = x.parse().with_context(|| format!("--set {v}"))?;
                a.set.push((n.to_string(), x));
            }
            "--candidate" => a.candidate = true,
            "--tau-c" => {
                // "DECENTRALIZED,DECOUPLED" factors: try another rule without rebuilding.
                let v = value()?;
                let f: Vec<f64> = v
                    .split(',')
                    .map(|x| x.trim().parse::<f64>())
                    .collect::<Result<_, _>>()
                    .with_context(|| format!("--tau-c {v}: want two numbers"))?;
                if f.len() != 2 || f.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
                    bail!("--tau-c {v}: want two positive factors");
                }
                a.rule = TauCRule {
                    decentralized: f[0],
                    decoupled: f[1],
                };
                a.candidate = true;
            }
            "-h" | "--help" => {
                println!(
                    "identify [--plant P.fmu] [--controller C.fmu] [--scenario S.csv] [--out J.json] [--check] [--candidate] [--loop-model FILE]"
                );
                std::process::exit(0);
            }
            other => bail!("unknown argument `{other}` (see --help)"),
        }
    }
    if a.check && (a.candidate || a.rule != TauCRule::default() || !a.set.is_empty()) {
        bail!("--check tests the committed gains; --candidate replaces them: choose one");
    }
    Ok(a)
}

fn run() -> Result<bool> {
    let a = args()?;
    let plant = Fmu::open(&a.plant).with_context(|| format!("opening {}", a.plant.display()))?;
    let ctl =
        Fmu::open(&a.controller).with_context(|| format!("opening {}", a.controller.display()))?;
    let scenario = Scenario::read(&a.scenario)?;

    let id = identify(&plant)?;
    print_models(&id);
    let models = id.models();
    let rule = a.rule;
    let now = default_tuning_with(&models, &rule).map_err(|e| anyhow!(e))?;
    println!("\ngains SIMC gives on the models identified now:");
    print_tuning(&now, &rule);

    let committed = default_tuning(&IDENTIFIED_MODELS).map_err(|e| anyhow!(e))?;
    let mut params = if a.candidate {
        tuning_parameters(&now)
    } else {
        Vec::new()
    };
    params.extend(a.set.iter().cloned());
    println!(
        "\nclosed loop with {}{}",
        if a.candidate {
            "the gains above (--candidate)"
        } else {
            "the controller FMU's start values"
        },
        if a.set.is_empty() {
            ""
        } else {
            ", changed by --set"
        }
    );
    let trace_dir = match a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(d) => d.to_path_buf(),
        None => PathBuf::from("."),
    };
    std::fs::create_dir_all(&trace_dir)?;
    let feas = feasibility(&plant, &ctl, &a.scenario, &scenario, &params, &trace_dir)?;

    let ch = |c: &Channel| json!({"plus": c.plus, "minus": c.minus, "model": c.odd});
    let tuning_json = |t: &DefaultTuning| {
        json!({
            "c1": [gains_json(&t.c1[TSEC]), gains_json(&t.c1[TSH])],
            "c2": [gains_json(&t.c2[TSEC]), gains_json(&t.c2[TSH])],
            "pi_star": [gains_json(&t.pi_star[TSEC]), gains_json(&t.pi_star[TSH])],
            "c2_decoupler_input_by_loop": t.c2_decoupler,
        })
    };
    let report = json!({
        "plant": a.plant.display().to_string(),
        "method": "FOPDT, K = settled gain, (tau, theta) least squares (Nelder-Mead from the 28.3/63.2 % two-point estimate); inverse start clipped to 0 (dead time); model = odd part (z+ + z-)/2",
        "record_step_s": H,
        "duration_s": DURATION,
        "steps": {"Av_percent": STEP[AV], "N_Hz": STEP[N]},
        "nominal_outputs": {"Tsec_evap_out_degC": id.y0[0], "TSH_K": id.y0[1]},
        "baseline_drift": id.baseline_drift,
        "channels": {
            "Tsec_evap_out<-Av": ch(&id.channels[TSEC][AV]),
            "Tsec_evap_out<-N": ch(&id.channels[TSEC][N]),
            "TSH<-Av": ch(&id.channels[TSH][AV]),
            "TSH<-N": ch(&id.channels[TSH][N]),
        },
        "tau_c_rule": rule.describe(),
        "simc_gains": tuning_json(&now),
        "feasibility": feas.json,
        "closed_loop_gains": if a.candidate { "identified now" } else { "controller FMU start values" },
    });
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    harness::cosim::util::write_atomic(&a.out, serde_json::to_string_pretty(&report)?.as_bytes())?;
    println!("\nwrote {}", a.out.display());

    let lm = if a.check || a.loop_model.is_some() {
        Some(loop_model(&plant, &ctl, &a.plant)?)
    } else {
        None
    };
    if let (Some(path), Some(lm)) = (&a.loop_model, &lm) {
        harness::cosim::util::write_atomic(path, lm.to_json().as_bytes())?;
        println!("wrote the closed-loop model {}", path.display());
    }
    if !a.check {
        return Ok(true);
    }
    let mut bad = check_models(&models);
    if let Some(lm) = &lm {
        let text = std::fs::read_to_string(LOOP_MODEL).with_context(|| LOOP_MODEL.to_string())?;
        let committed =
            ClosedLoopModel::from_json(&text).map_err(|e| anyhow!("{LOOP_MODEL}: {e}"))?;
        bad.extend(loop_model_differences(lm, &committed));
    }
    bad.extend(check_start_values(&ctl, &committed)?);
    if !feas.c1_within_limits {
        bad.push("C1 sits on an input limit for more than 20 s".into());
    }
    if feas.j_c2 >= 1.0 {
        bad.push(format!("C2 does not beat C1: J = {:.4}", feas.j_c2));
    }
    if bad.is_empty() {
        println!(
            "check: committed models, gains and feasibility hold (tolerance {:.0} %)",
            100.0 * CHECK_TOL
        );
        Ok(true)
    } else {
        eprintln!("check FAILED:\n  {}", bad.join("\n  "));
        Ok(false)
    }
}

fn main() -> ExitCode {
    match run() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("identify: {e:#}");
            ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(f: impl Fn(f64) -> f64) -> Vec<f64> {
        let n = (DURATION / H).round() as usize;
        (0..=n).map(|k| f(k as f64 * H)).collect()
    }

    #[test]
    fn fit_recovers_an_exact_fopdt_response() {
        let (k, tau, theta) = (-0.4, 80.0, 12.3);
        let g = samples(|t| k * fopdt_unit(t, tau, theta));
        let f = fit(&g).unwrap();
        assert!((f.k - k).abs() < 1e-9 * k.abs(), "{f:?}");
        assert!((f.tau - tau).abs() < 1e-3 * tau, "{f:?}");
        assert!((f.theta - theta).abs() < 1e-2, "{f:?}");
        assert!(f.rms < 1e-4, "{f:?}");
        // The two-point rule is exact on a FOPDT up to the sampling of the crossings.
        assert!((f.two_point_tau - tau).abs() < 1.0 && (f.two_point_theta - theta).abs() < 1.0);
        assert!(shape_word(&f.shape) == "monotone");
    }

    #[test]
    fn inverse_start_counts_as_dead_time() {
        // K (1 + T0 s)/((tau1 s + 1)(tau2 s + 1)) with a negative zero: y dips before rising.
        // Step response with T0 = -20, tau1 = 60, tau2 = 10 (partial fractions).
        let (t0, t1, t2) = (-20.0f64, 60.0f64, 10.0f64);
        let y = |t: f64| {
            1.0 - (t1 - t0) / (t1 - t2) * (-t / t1).exp() + (t2 - t0) / (t1 - t2) * (-t / t2).exp()
        };
        let f = fit(&samples(y)).unwrap();
        assert!(f.shape.min < -0.05, "{f:?}");
        assert!(shape_word(&f.shape).contains("inverse"));
        // Skogestad's half rule: theta ~ -T0 + tau2/2 = 25 s, tau ~ tau1 + tau2/2 = 65 s; the
        // least-squares fit lands near it.
        assert!((f.theta - 25.0).abs() < 10.0, "{f:?}");
        assert!((f.tau - 65.0).abs() < 15.0, "{f:?}");
    }

    #[test]
    fn a_response_that_never_settles_is_refused_or_flagged() {
        assert!(fit(&samples(|_| 0.0)).is_err());
        let f = fit(&samples(|t| t / DURATION)).unwrap();
        assert!(shape_word(&f.shape).contains("NOT settled"), "{f:?}");
    }
}
