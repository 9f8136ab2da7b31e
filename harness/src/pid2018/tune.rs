//! PI*: the decentralized PI whose four gains minimise J against C1 on the standard scenario.
//!
//! The optimizer is argmin's Nelder-Mead: the cost is a whole closed-loop simulation, so it is
//! derivative-free and noisy in the last digits, which is what Nelder-Mead is for; argmin is a
//! maintained optimization crate whose solver we would otherwise rewrite. The gains are searched
//! in a scaled space (each gain divided by its starting value) so that one simplex size suits
//! all four; a non-physical point (a non-positive integral time, a gain changing sign) or a
//! failed simulation costs a large finite number instead of a NaN, which Nelder-Mead cannot
//! order.

use std::path::Path;
use std::sync::Mutex;

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use serde::Serialize;

use crate::cosim::scenario::Scenario;
use crate::pid2018::indices::{self, Absolute, Weights};
use crate::pid2018::learning::{Arm, run_arm};
use crate::pid2018::{self, Loop};

/// The four tuned parameters of the controller FMU, in the optimizer's order.
pub const GAINS: [&str; 4] = [
    "PIstar_Tsec_Kp",
    "PIstar_Tsec_Ti",
    "PIstar_TSH_Kp",
    "PIstar_TSH_Ti",
];

/// Cost of an infeasible point: far above any J a working controller gets.
const INFEASIBLE: f64 = 1e3;

/// Where `harness benchmark` looks for the tuned gains by default.
pub const DEFAULT_RESULT: &str = "target/tune/pistar.json";

#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct TuneResult {
    /// Gain name -> value, for the controller's `PIstar_*` parameters.
    pub gains: std::collections::BTreeMap<String, f64>,
    #[serde(rename = "J")]
    pub j: f64,
    /// J of the starting gains.
    pub j_start: f64,
    pub evaluations: usize,
    pub iterations: u64,
}

impl TuneResult {
    pub fn read(path: &Path) -> anyhow::Result<TuneResult> {
        let text = std::fs::read_to_string(path)?;
        Ok(serde_json::from_str(&text)?)
    }
    /// As controller settings for an [`Arm`].
    pub fn extra(&self) -> Vec<(String, String)> {
        self.gains
            .iter()
            .map(|(k, v)| (k.clone(), format!("{v:?}")))
            .collect()
    }
}

struct Cost<'a> {
    lp: &'a Loop,
    scenario: &'a Scenario,
    common: &'a [(String, String)],
    weights: Weights,
    reference: Absolute,
    start: [f64; 4],
    log: Mutex<(usize, f64)>,
}

impl Cost<'_> {
    fn gains(&self, p: &[f64]) -> [f64; 4] {
        [
            p[0] * self.start[0],
            p[1] * self.start[1],
            p[2] * self.start[2],
            p[3] * self.start[3],
        ]
    }

    fn evaluate(&self, g: [f64; 4]) -> f64 {
        // same sign as the starting gains, positive integral times
        let feasible = g[1] > 0.0
            && g[3] > 0.0
            && g[0] * self.start[0] > 0.0
            && g[2] * self.start[2] > 0.0
            && g.iter().all(|x| x.is_finite());
        if !feasible {
            return INFEASIBLE;
        }
        let mut arm = Arm::fixed("PIstar-tune", 3);
        arm.extra = self.common.to_vec();
        arm.extra.extend(
            GAINS
                .iter()
                .zip(g)
                .map(|(n, v)| (n.to_string(), format!("{v:?}"))),
        );
        match run_arm(self.lp, self.scenario, &arm, |_| {}) {
            Ok(t) => indices::relative(&t[0].absolute, &self.reference)
                .map(|r| indices::combined(&r, &self.weights))
                .unwrap_or(INFEASIBLE),
            Err(_) => INFEASIBLE,
        }
    }
}

impl CostFunction for Cost<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        let g = self.gains(p);
        let j = self.evaluate(g);
        let mut log = self.log.lock().expect("log");
        log.0 += 1;
        if j < log.1 {
            log.1 = j;
        }
        eprintln!(
            "eval {:>4}  J {:>9.5}  best {:>8.5}  Kp1 {:>10.4} Ti1 {:>8.3} Kp2 {:>10.4} Ti2 {:>8.3}",
            log.0, j, log.1, g[0], g[1], g[2], g[3]
        );
        Ok(j)
    }
}

/// Tune PI* against C1; `start` are the initial gains (the controller's defaults); `common`
/// controller settings apply to C1 and PI* alike.
pub fn tune(
    lp: &Loop,
    scenario: &Scenario,
    start: [f64; 4],
    max_iters: u64,
    common: &[(String, String)],
    weights: Weights,
) -> anyhow::Result<TuneResult> {
    let mut c1 = Arm::fixed("C1", 1);
    c1.extra = common.to_vec();
    let reference = run_arm(lp, scenario, &c1, |_| {})?[0].absolute;
    let cost = Cost {
        lp,
        scenario,
        common,
        weights,
        reference,
        start,
        log: Mutex::new((0, f64::INFINITY)),
    };
    let j_start = cost.evaluate(start);
    // simplex: the start and +25 % along each axis (scaled space)
    let mut simplex = vec![vec![1.0; 4]];
    for k in 0..4 {
        let mut v = vec![1.0; 4];
        v[k] = 1.25;
        simplex.push(v);
    }
    let solver = NelderMead::new(simplex).with_sd_tolerance(1e-4)?;
    let res = Executor::new(cost, solver)
        .configure(|s| s.max_iters(max_iters))
        .run()?;
    let state = res.state();
    let best = state
        .get_best_param()
        .cloned()
        .ok_or_else(|| anyhow::anyhow!("Nelder-Mead returned no point"))?;
    let j = state.get_best_cost();
    let iterations = state.get_iter();
    let cost = &res.problem;
    let evaluations = cost
        .problem
        .as_ref()
        .map(|c| c.log.lock().map(|l| l.0).unwrap_or(0))
        .unwrap_or(0);
    let g = [
        best[0] * start[0],
        best[1] * start[1],
        best[2] * start[2],
        best[3] * start[3],
    ];
    Ok(TuneResult {
        gains: GAINS.iter().map(|n| n.to_string()).zip(g).collect(),
        j,
        j_start,
        evaluations,
        iterations,
    })
}

/// The controller FMU's start values of the PI* gains.
pub fn default_gains(lp: &Loop) -> anyhow::Result<[f64; 4]> {
    let mut g = [0.0; 4];
    for (slot, n) in g.iter_mut().zip(GAINS) {
        *slot = lp.controller_start(n)?;
    }
    Ok(g)
}

/// PI*'s gains for the arms that run it: the tuned ones in `target/tune/pistar.json` when
/// `harness tune` wrote it, else the controller's defaults; the text says which.
pub fn load_pistar() -> anyhow::Result<(Option<TuneResult>, String)> {
    load_pistar_from(Path::new(DEFAULT_RESULT))
}

/// PI*'s gains as settings for an arm that runs PI* (none: the controller's defaults), after
/// saying on stderr which gains they are.
pub fn pistar_settings() -> anyhow::Result<Vec<(String, String)>> {
    let (pistar, src) = load_pistar()?;
    eprintln!("PI* gains: {src}");
    Ok(pistar.map(|t| t.extra()).unwrap_or_default())
}

/// As [`load_pistar`] from `p`. A file that exists but is not a tune result is an error, not
/// a silent fall back to the defaults.
pub fn load_pistar_from(p: &Path) -> anyhow::Result<(Option<TuneResult>, String)> {
    if !p.exists() {
        return Ok((
            None,
            format!(
                "the controller's PIstar_* defaults ({} not found; run `harness tune`)",
                p.display()
            ),
        ));
    }
    let t = TuneResult::read(p).map_err(|e| {
        anyhow::anyhow!(
            "{}: not a `harness tune` result ({e}); delete it or run `harness tune` again",
            p.display()
        )
    })?;
    Ok((Some(t), format!("tuned, from {}", p.display())))
}

/// `harness tune`: run, print a table and write the JSON.
pub fn cli_tune(
    fmus: &pid2018::Fmus,
    offsets: &Scenario,
    given: &[&Path],
    max_iters: u64,
    out: &Path,
    common: &[(String, String)],
    weights: Weights,
) -> anyhow::Result<()> {
    // the output checked before the search, which it would otherwise be lost after
    if let Some(d) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(|e| anyhow::anyhow!("--out {}: {e}", d.display()))?;
    }
    // the files as given (an SSP's FMUs are unpacked elsewhere) and as opened
    let mut inputs = vec![fmus.plant.as_path(), &fmus.controller];
    inputs.extend(given);
    crate::cosim::util::check_output_file(out, "--out", &inputs)?;
    let lp = Loop::open(fmus)?;
    let (sc, _) = lp.scenario_for(offsets, common)?;
    let start = default_gains(&lp)?;
    let r = tune(&lp, &sc, start, max_iters, common, weights)?;
    // the result first: a closed stdout ends the process at its first print
    crate::cosim::util::write_atomic(out, serde_json::to_string_pretty(&r)?.as_bytes())
        .map_err(|e| anyhow::anyhow!("--out {e}"))?;
    println!("{:<16} {:>14} {:>14}", "parameter", "start", "PI*");
    for (n, s) in GAINS.iter().zip(start) {
        println!("{n:<16} {s:>14.6} {:>14.6}", r.gains[*n]);
    }
    println!(
        "{:<16} {:>14.5} {:>14.5}   ({} evaluations, {} iterations)",
        "J vs C1", r.j_start, r.j, r.evaluations, r.iterations
    );
    eprintln!("wrote {}", out.display());
    if out == Path::new(DEFAULT_RESULT) {
        // this file changes later runs: say so rather than let them change silently
        eprintln!(
            "from now on `harness benchmark` (C5) and `--base 3` use these gains; delete {} to \
             go back to the controller's defaults",
            out.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pistar_gains_come_from_the_tune_file_and_a_broken_file_is_an_error() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("pistar.json");
        let (none, why) = load_pistar_from(&p).unwrap();
        assert!(none.is_none() && why.contains("not found"), "{why}");
        std::fs::write(&p, "{\"gains\": {\"PIstar_TSH_Kp\": -2.5}, \"J\": 0.4, \"j_start\": 0.5, \"evaluations\": 3, \"iterations\": 1}").unwrap();
        let (t, why) = load_pistar_from(&p).unwrap();
        assert_eq!(
            t.unwrap().extra(),
            [("PIstar_TSH_Kp".to_string(), "-2.5".to_string())]
        );
        assert!(why.starts_with("tuned"), "{why}");
        std::fs::write(&p, "{\"gains\": ").unwrap();
        let e = load_pistar_from(&p).unwrap_err().to_string();
        assert!(e.contains("not a `harness tune` result"), "{e}");
    }
}
