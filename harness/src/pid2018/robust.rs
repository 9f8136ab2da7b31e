//! Robustness of C6 (issue 13, step 4): C1 + index-optimal ILC, its closed-loop model identified
//! on the nominal plant, learning on perturbed plants.
//!
//! A perturbed plant is the plant FMU with some of its uncertainty factors (`factor_*`, start
//! value 1) set to 0.8 or 1.2. On each, C1 runs once (the reference of its relative indices:
//! the same perturbed plant) and C6 learns for N iterations; the references are offsets from
//! that plant's own steady outputs, as for the nominal plant.
//!
//! Acceptance, from the issue: it converges (no iteration raises ||e|| by more than 5 %, and the
//! last is below half the first) and the last J against C1 is at most 0.40, with ||e|| read as
//! each output's tracking error alone ([`Outcome::passes`]). The issue writes ||e|| without
//! "each" for this step, so the other reading, both outputs stacked into one 2-norm (both in K),
//! is reported beside it ([`Outcome::passes_stacked`]); TSH's errors are about 13 times
//! Tsec_evap_out's, so the stacked norm is almost all TSH's.

use std::path::Path;

use serde_json::json;

use crate::cosim::master::MasterError;
use crate::cosim::scenario::Scenario;
use crate::pid2018::indices::{self, Relative, Weights};
use crate::pid2018::learning::{self, Arm, TrialResult};
use crate::pid2018::report::plots::{PALETTE_SIZE, Panel, Series, panels, panels_one_y_scale};
use crate::pid2018::{self, INPUT_LIMITS, Loop};

/// The plant FMU's uncertainty factors (its documentation page says what each scales).
pub const FACTORS: [&str; 5] = [
    "factor_evap_heat_transfer",
    "factor_cond_heat_transfer",
    "factor_valve_cv",
    "factor_eta_v",
    "factor_eta_is",
];

/// The levels each factor takes, one at a time and all together.
pub const LEVELS: [f64; 2] = [0.8, 1.2];

/// No iteration may raise a tracking error's 2-norm by more than this factor.
pub const MAX_RISE: f64 = 1.05;
/// The last iteration's 2-norm must be below this share of the first's.
pub const MAX_LAST_SHARE: f64 = 0.5;
/// The last J against C1 on the same plant must not exceed this.
pub const J_TARGET: f64 = 0.40;

/// One plant: a label and the factors set on it (none: the nominal plant).
#[derive(Debug, Clone, PartialEq)]
pub struct Perturbation {
    pub label: String,
    pub factors: Vec<(&'static str, f64)>,
}

impl Perturbation {
    /// The plant parameters as the master takes them.
    pub fn settings(&self) -> Vec<(String, String)> {
        self.factors
            .iter()
            .map(|(n, v)| (format!("{}.{n}", pid2018::PLANT), format!("{v:?}")))
            .collect()
    }
}

/// The nominal plant, then each factor at each level alone, then all factors at each level.
pub fn perturbations(levels: &[f64]) -> Vec<Perturbation> {
    let mut out = vec![Perturbation {
        label: "nominal".into(),
        factors: Vec::new(),
    }];
    for name in FACTORS {
        for &k in levels {
            out.push(Perturbation {
                label: format!("{name}={k}"),
                factors: vec![(name, k)],
            });
        }
    }
    for &k in levels {
        out.push(Perturbation {
            label: format!("all={k}"),
            factors: FACTORS.iter().map(|n| (*n, k)).collect(),
        });
    }
    out
}

/// One C6 iteration on one plant.
#[derive(Debug, Clone, PartialEq)]
pub struct Iteration {
    pub iteration: usize,
    pub j: f64,
    pub relative: Relative,
    /// 2-norms of the two tracking errors, K s^0.5.
    pub e_norm: [f64; 2],
    /// Seconds each input spent on a limit.
    pub on_limits: [f64; 2],
}

impl Iteration {
    fn of(t: &TrialResult, c1: &TrialResult, w: &Weights) -> Result<Iteration, MasterError> {
        let relative = t
            .relative(&c1.absolute)
            .map_err(|e| MasterError::Config(format!("indices: {e}")))?;
        Ok(Iteration {
            iteration: t.iteration,
            j: indices::combined(&relative, w),
            relative,
            e_norm: t.signals.error_norms(),
            on_limits: t.signals.seconds_on_limits(&INPUT_LIMITS),
        })
    }
}

/// A plant's steady state at the nominal inputs and what the scenario asks of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Steady {
    /// The steady outputs (Tsec_evap_out in degC, TSH in K).
    pub outputs: (f64, f64),
    /// The lowest TSH reference the scenario asks of this plant (its steady TSH plus the
    /// scenario's lowest offset), K: at or below 0 no superheat meets it.
    pub lowest_tsh_reference: f64,
}

/// C1's run on a plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct C1Run {
    /// Its tracking-error 2-norms.
    pub e_norm: [f64; 2],
    /// Seconds its inputs spent on a limit (saturation that is the plant's and the scenario's,
    /// not the learning's).
    pub on_limits: [f64; 2],
}

/// What one plant gave.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub perturbation: Perturbation,
    /// None: the plant has no steady state at the nominal inputs (or refused the scenario).
    pub steady: Option<Steady>,
    /// None: C1 completed no trial (or never ran).
    pub c1: Option<C1Run>,
    pub iterations: Vec<Iteration>,
    /// Why the plant's run stopped early (it has no steady state, C1 failed, or a C6 trial
    /// did).
    pub failure: Option<String>,
}

impl Outcome {
    /// A plant whose study could not start (no steady state): `why`, and no figures.
    fn failed(p: &Perturbation, why: String) -> Outcome {
        Outcome {
            perturbation: p.clone(),
            steady: None,
            c1: None,
            iterations: Vec::new(),
            failure: Some(why),
        }
    }

    /// `[||e1||, ||e2||, ||e||]` of one iteration, `||e||` both outputs stacked.
    fn norms(i: &Iteration) -> [f64; 3] {
        let [a, b] = i.e_norm;
        [a, b, a.hypot(b)]
    }

    /// The largest ratio of one iteration's error 2-norm to the one before: `[e1, e2, e]`
    /// (None with fewer than two iterations).
    pub fn max_rise(&self) -> Option<[f64; 3]> {
        (self.iterations.len() >= 2).then(|| {
            [0, 1, 2].map(|c| {
                self.iterations
                    .windows(2)
                    .map(|w| Self::norms(&w[1])[c] / Self::norms(&w[0])[c])
                    .fold(f64::NEG_INFINITY, f64::max)
            })
        })
    }

    /// The last iteration's error 2-norm over the first's: `[e1, e2, e]` (None without
    /// iterations).
    pub fn last_share(&self) -> Option<[f64; 3]> {
        let (f, l) = (self.iterations.first()?, self.iterations.last()?);
        Some([0, 1, 2].map(|c| Self::norms(l)[c] / Self::norms(f)[c]))
    }

    /// Whether the scenario asks this plant for a superheat no steady state has (at or below 0).
    pub fn reference_unreachable(&self) -> bool {
        self.steady.is_some_and(|s| s.lowest_tsh_reference <= 0.0)
    }

    pub fn last_j(&self) -> Option<f64> {
        self.iterations.last().map(|i| i.j)
    }

    /// The issue's test on the norms `channels` (indices into `[e1, e2, e]`): every iteration
    /// completed, each norm never rose by more than [`MAX_RISE`] and ended below
    /// [`MAX_LAST_SHARE`] of its first, J <= [`J_TARGET`].
    fn passes_on(&self, iterations: usize, channels: &[usize]) -> bool {
        let (Some(r), Some(l)) = (self.max_rise(), self.last_share()) else {
            return false;
        };
        self.failure.is_none()
            && self.iterations.len() == iterations
            && channels
                .iter()
                .all(|&c| r[c] <= MAX_RISE && l[c] < MAX_LAST_SHARE)
            && self.last_j().is_some_and(|j| j <= J_TARGET)
    }

    /// The issue's test on each output's error alone.
    pub fn passes(&self, iterations: usize) -> bool {
        self.passes_on(iterations, &[0, 1])
    }

    /// The looser reading: the test on both outputs' errors stacked (mostly TSH's).
    pub fn passes_stacked(&self, iterations: usize) -> bool {
        self.passes_on(iterations, &[2])
    }
}

/// The lowest TSH reference of the absolute scenario `sc` (its steady value `steady_tsh` when
/// the scenario holds no TSH reference): a scenario holds piecewise-constant rows, so the lowest
/// row is the lowest value.
pub fn lowest_tsh_reference(sc: &Scenario, steady_tsh: f64) -> f64 {
    sc.column(pid2018::REFERENCE_OFFSETS[1].0)
        .map_or(steady_tsh, |j| {
            sc.columns[j].iter().copied().fold(f64::INFINITY, f64::min)
        })
}

/// The study's result.
pub struct Study {
    pub iterations: usize,
    pub outcomes: Vec<Outcome>,
    pub wall_seconds: f64,
}

/// Run C1 once and `c6` (its `iterations`) on each plant of `plants`, in parallel over plants
/// or one after another (identical results). `offsets` is the scenario with references as
/// offsets from the steady outputs.
pub fn run(
    lp: &Loop,
    offsets: &Scenario,
    plants: &[Perturbation],
    c6: &Arm,
    weights: &Weights,
    parallel: bool,
    progress: &(dyn Fn(&str, usize) + Sync),
) -> Result<Study, MasterError> {
    let t0 = std::time::Instant::now();
    let one = |p: &Perturbation| -> Result<Outcome, MasterError> {
        let settings = p.settings();
        // the plant's factors and the user's settings, as the arms get them (`with`)
        let all: Vec<(String, String)> = settings.iter().chain(&c6.extra).cloned().collect();
        // a perturbed plant without a steady state (or whose scenario it refuses) is that
        // plant's result, as a failed trial is; the nominal plant's is the inputs' error
        let (sc, steady) = match lp.scenario_for(offsets, &all) {
            Ok(s) => s,
            Err(e) if !p.factors.is_empty() => return Ok(Outcome::failed(p, e.to_string())),
            Err(e) => return Err(e),
        };
        // both arms' own settings are c6's
        let with = |arm: &Arm, label: &str| {
            let mut a = arm.clone();
            a.label = format!("{label} {}", p.label);
            a.extra = all.clone();
            a
        };
        let c1_arm = with(&learning::reference_arm(1, &c6.extra), "C1");
        let (c1, f1) = learning::run_arm_partial(lp, &sc, &c1_arm, |_| {})?;
        let mut out = Outcome {
            perturbation: p.clone(),
            steady: Some(Steady {
                outputs: steady,
                lowest_tsh_reference: lowest_tsh_reference(&sc, steady.1),
            }),
            c1: None,
            iterations: Vec::new(),
            failure: None,
        };
        let Some(c1) = c1.first() else {
            out.failure = Some(f1.unwrap_or_else(|| "C1 completed no trial".into()));
            return Ok(out);
        };
        out.c1 = Some(C1Run {
            e_norm: c1.signals.error_norms(),
            on_limits: c1.signals.seconds_on_limits(&INPUT_LIMITS),
        });
        let arm = with(c6, "C6");
        let (trials, failure) =
            learning::run_arm_partial(lp, &sc, &arm, |i| progress(&p.label, i))?;
        out.iterations = trials
            .iter()
            .map(|t| Iteration::of(t, c1, weights))
            .collect::<Result<_, _>>()?;
        out.failure = failure;
        Ok(out)
    };
    // an error (a setting refused, the nominal plant without a steady state) names the plant
    // it came from
    let named = |p: &Perturbation| {
        one(p).map_err(|e| MasterError::Config(format!("plant {}: {e}", p.label)))
    };
    let outcomes = learning::map_items(plants, parallel, &named)?;
    Ok(Study {
        iterations: c6.iterations,
        outcomes,
        wall_seconds: t0.elapsed().as_secs_f64(),
    })
}

impl Study {
    /// How many plants pass [`Outcome::passes`] and [`Outcome::passes_stacked`].
    pub fn passing(&self) -> (usize, usize) {
        let count = |f: &dyn Fn(&Outcome) -> bool| self.outcomes.iter().filter(|o| f(o)).count();
        (
            count(&|o| o.passes(self.iterations)),
            count(&|o| o.passes_stacked(self.iterations)),
        )
    }

    /// The table, as Markdown.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "| plant | steady Tsec_evap_out, TSH | lowest TSH reference | J it 1 | J it 10 | J last | max rise of ‖e1‖, ‖e2‖, ‖e‖ | last/first ‖e1‖, ‖e2‖, ‖e‖ | s on a limit: C1, C6 (worst iteration) | passes (each error) | passes (‖e‖ stacked) |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
        for o in &self.outcomes {
            let j_at = |k: usize| {
                o.iterations
                    .iter()
                    .find(|i| i.iteration == k)
                    .map_or("-".into(), |i| format!("{:.4}", i.j))
            };
            let last = o.last_j().map_or("-".into(), |j| format!("{j:.4}"));
            // what a plant without a steady state, C1 or iterations lacks is shown as "-"
            let three = |v: Option<[f64; 3]>| {
                v.map_or("-".into(), |v| {
                    format!("{:.3}, {:.3}, {:.3}", v[0], v[1], v[2])
                })
            };
            let unreachable = match o.steady {
                Some(st) if o.reference_unreachable() => format!(
                    " (the scenario asks TSH {:.2} K of this plant: no superheat at or below 0 K \
                     exists)",
                    st.lowest_tsh_reference
                ),
                _ => String::new(),
            };
            let verdict = |ok: bool| match (&o.failure, ok) {
                (Some(f), _) => format!("no{unreachable}: {f}"),
                (None, true) => "yes".to_string(),
                (None, false) => format!("no{unreachable}"),
            };
            let (steady, lowest) = o.steady.map_or(("-".into(), "-".into()), |st| {
                (
                    format!("{:.3} degC, {:.3} K", st.outputs.0, st.outputs.1),
                    format!("{:.2} K", st.lowest_tsh_reference),
                )
            });
            let c1_limit = o.c1.map_or("-".into(), |c| {
                format!("{:.0}", c.on_limits[0] + c.on_limits[1])
            });
            let limit = o
                .iterations
                .iter()
                .map(|i| i.on_limits[0] + i.on_limits[1])
                .fold(0.0, f64::max);
            let _ = writeln!(
                s,
                "| {} | {steady} | {lowest} | {} | {} | {last} | {} | {} | {c1_limit}, {limit:.0} | {} | {} |",
                o.perturbation.label,
                j_at(1),
                j_at(10),
                three(o.max_rise()),
                three(o.last_share()),
                verdict(o.passes(self.iterations)),
                verdict(o.passes_stacked(self.iterations)),
            );
        }
        s
    }

    /// `robust.json`: every plant's factors and every iteration's figures.
    pub fn json(&self) -> serde_json::Value {
        let plants: Vec<serde_json::Value> = self
            .outcomes
            .iter()
            .map(|o| {
                json!({
                    "plant": o.perturbation.label,
                    "factors": o.perturbation.factors.iter()
                        .map(|(n, v)| (n.to_string(), json!(v)))
                        .collect::<serde_json::Map<_, _>>(),
                    "steady_outputs": o.steady.map(|st| {
                        json!({"Tsec_evap_out": st.outputs.0, "TSH": st.outputs.1})
                    }),
                    "lowest_tsh_reference": o.steady.map(|st| st.lowest_tsh_reference),
                    "reference_unreachable": o.reference_unreachable(),
                    "c1_e_norm": o.c1.map(|c| c.e_norm),
                    "c1_seconds_on_limits": o.c1.map(|c| c.on_limits),
                    "failure": o.failure,
                    "max_rise": o.max_rise(),
                    "last_share": o.last_share(),
                    "passes": o.passes(self.iterations),
                    "passes_stacked": o.passes_stacked(self.iterations),
                    "iterations": o.iterations.iter().map(|i| json!({
                        "iteration": i.iteration,
                        "J": i.j,
                        "indices": i.relative.to_map(),
                        "e_norm": i.e_norm,
                        "seconds_on_limits": i.on_limits,
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
        json!({
            "controller": "C6",
            "reference": "C1 on the same plant",
            "iterations": self.iterations,
            "criteria": {"max_rise": MAX_RISE, "max_last_share": MAX_LAST_SHARE, "j_target": J_TARGET},
            "plants": plants,
        })
    }

    /// A file-name form of a plant's label.
    pub fn file_stem(label: &str) -> String {
        label
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '.' {
                    c
                } else {
                    '_'
                }
            })
            .collect()
    }

    /// `robust.json`, `robust.md` (the table), `robust_j.svg` (J by iteration of every plant,
    /// one J scale) and `robust/<plant>.svg` (J and both error norms, relative to the first
    /// iteration, with the targets) in `dir`.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        use crate::cosim::util::write_atomic;
        let sub = dir.join("robust");
        std::fs::create_dir_all(&sub)?;
        let line = |name: &str, y: f64| Series::new(name, &[1.0, self.iterations as f64], &[y, y]);
        let mut overview: Vec<Series> = Vec::new();
        for o in &self.outcomes {
            if o.iterations.is_empty() {
                continue;
            }
            let x: Vec<f64> = o.iterations.iter().map(|i| i.iteration as f64).collect();
            let j: Vec<f64> = o.iterations.iter().map(|i| i.j).collect();
            let share = |c: usize| -> Vec<f64> {
                let first = o.iterations[0].e_norm[c];
                o.iterations.iter().map(|i| i.e_norm[c] / first).collect()
            };
            let panel = |title: String, y: &str, series| Panel {
                title,
                x_label: "iteration".into(),
                y_label: y.into(),
                series,
            };
            let path = sub.join(format!("{}.svg", Self::file_stem(&o.perturbation.label)));
            panels(
                &path,
                &[
                    panel(
                        format!(
                            "C6 on {}: J against C1 on the same plant",
                            o.perturbation.label
                        ),
                        "J",
                        vec![Series::new("C6", &x, &j), line("target 0.40", J_TARGET)],
                    ),
                    panel(
                        "tracking-error 2-norms over the first iteration's".into(),
                        "||e|| / ||e|| it 1",
                        vec![
                            Series::new("Tsec_evap_out", &x, &share(0)),
                            Series::new("TSH", &x, &share(1)),
                            line("target 0.5", MAX_LAST_SHARE),
                        ],
                    ),
                ],
            )
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            overview.push(Series::new(o.perturbation.label.clone(), &x, &j));
        }
        let groups: Vec<Panel> = overview
            .chunks(PALETTE_SIZE - 1)
            .map(|c| {
                let mut series: Vec<Series> = c
                    .iter()
                    .map(|s| Series::new(s.name.clone(), &s.x, &s.y))
                    .collect();
                series.push(line("target 0.40", J_TARGET));
                Panel {
                    title: "C6 J against C1 on the same plant, by iteration (one J scale)".into(),
                    x_label: "iteration".into(),
                    y_label: "J".into(),
                    series,
                }
            })
            .collect();
        if !groups.is_empty() {
            let path = dir.join("robust_j.svg");
            panels_one_y_scale(&path, &groups)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        }
        write_atomic(&dir.join("robust.md"), self.table().as_bytes())?;
        write_atomic(
            &dir.join("robust.json"),
            serde_json::to_string_pretty(&self.json())?.as_bytes(),
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iteration(k: usize, j: f64, e: [f64; 2]) -> Iteration {
        Iteration {
            iteration: k,
            j,
            relative: Relative([j; 8]),
            e_norm: e,
            on_limits: [0.0; 2],
        }
    }

    fn outcome(e: &[[f64; 2]], j_last: f64) -> Outcome {
        let n = e.len();
        Outcome {
            perturbation: perturbations(&LEVELS)[1].clone(),
            steady: Some(Steady {
                outputs: (-22.0, 14.0),
                lowest_tsh_reference: 9.0,
            }),
            c1: Some(C1Run {
                e_norm: [1.0, 1.0],
                on_limits: [0.0, 0.0],
            }),
            iterations: e
                .iter()
                .enumerate()
                .map(|(k, e)| iteration(k + 1, if k + 1 == n { j_last } else { 0.9 }, *e))
                .collect(),
            failure: None,
        }
    }

    #[test]
    fn a_plant_without_a_steady_state_is_a_row_of_dashes_and_nulls_not_nan() {
        let p = &perturbations(&LEVELS)[1];
        let failed = Outcome::failed(p, "Newton: no steady state".into());
        assert!(failed.max_rise().is_none() && failed.last_share().is_none());
        assert!(!failed.reference_unreachable() && !failed.passes(2));
        // one iteration: a last share (1.0) but no rise
        let one = outcome(&[[4.0, 2.0]], 0.3);
        assert!(one.max_rise().is_none() && one.last_share() == Some([1.0; 3]));
        let study = Study {
            iterations: 2,
            outcomes: vec![failed, one],
            wall_seconds: 0.0,
        };
        let table = study.table();
        assert!(!table.contains("NaN"), "{table}");
        let row = table
            .lines()
            .find(|l| l.starts_with(&format!("| {} |", p.label)))
            .unwrap();
        assert!(
            row.starts_with(&format!(
                "| {} | - | - | - | - | - | - | - | -, 0 | no: Newton",
                p.label
            )),
            "{row}"
        );
        let json = study.json();
        let failed = &json["plants"][0];
        for key in [
            "steady_outputs",
            "lowest_tsh_reference",
            "c1_e_norm",
            "max_rise",
        ] {
            assert!(failed[key].is_null(), "{key}: {failed}");
        }
        assert_eq!(
            json["plants"][1]["last_share"],
            serde_json::json!([1.0, 1.0, 1.0])
        );
    }

    #[test]
    fn the_lowest_tsh_reference_is_the_steady_tsh_plus_the_lowest_offset() {
        let offsets = Scenario::parse(
            "time,Tsec_evap_out_ref,TSH_ref\n0,0,0\n300,0,-2.5\n600,0,-5\n900,0,-2.5\n",
        )
        .unwrap();
        let sc = pid2018::absolute_scenario(&offsets, (-22.4, 3.93)).unwrap();
        assert!((lowest_tsh_reference(&sc, 3.93) - (3.93 - 5.0)).abs() < 1e-12);
        let none = Scenario::parse("time,Tc_sec_in\n0,30\n").unwrap();
        assert_eq!(lowest_tsh_reference(&none, 3.93), 3.93);
    }

    #[test]
    fn plants_are_nominal_each_factor_at_each_level_and_all_together() {
        let p = perturbations(&LEVELS);
        assert_eq!(p.len(), 1 + FACTORS.len() * 2 + 2);
        assert!(p[0].factors.is_empty());
        assert_eq!(p[1].factors, vec![("factor_evap_heat_transfer", 0.8)]);
        assert_eq!(p[2].factors, vec![("factor_evap_heat_transfer", 1.2)]);
        assert_eq!(p[11].factors.len(), 5);
        assert!(p[12].factors.iter().all(|(_, k)| *k == 1.2));
        assert_eq!(
            p[1].settings(),
            vec![(
                "plant.factor_evap_heat_transfer".to_string(),
                "0.8".to_string()
            )]
        );
    }

    #[test]
    fn the_criteria_are_the_issues() {
        // falls by half and more, never rises: passes with J 0.39, not with 0.41
        let good = [[4.0, 2.0], [3.0, 1.5], [1.9, 0.9]];
        assert!(outcome(&good, 0.39).passes(3) && outcome(&good, 0.39).passes_stacked(3));
        assert!(!outcome(&good, 0.41).passes(3));
        // one iteration 6 % up (both errors, so ||e|| too) fails, 4 % passes
        let up6 = [[4.0, 2.0], [3.0, 1.5], [3.18, 1.59], [1.0, 0.5]];
        let up4 = [[4.0, 2.0], [3.0, 1.5], [3.12, 1.56], [1.0, 0.5]];
        assert!((outcome(&up6, 0.3).max_rise().unwrap()[2] - 1.06).abs() < 1e-12);
        assert!(!outcome(&up6, 0.3).passes(4) && !outcome(&up6, 0.3).passes_stacked(4));
        assert!(outcome(&up4, 0.3).passes(4) && outcome(&up4, 0.3).passes_stacked(4));
        // the second error ends at 0.6 of its first: not converged enough
        let slow = [[4.0, 2.0], [3.0, 1.5], [1.9, 1.2]];
        assert!((outcome(&slow, 0.3).last_share().unwrap()[1] - 0.6).abs() < 1e-12);
        assert!(!outcome(&slow, 0.3).passes(3));
        assert!(!outcome(&slow, 0.3).passes_stacked(3));
        // the stacked ||e||: e1 ending at 0.6 of its first under an e2 that falls to a tenth
        // passes stacked (0.110: sqrt(0.36 + 1.69) / sqrt(1 + 169)) but not on each error
        let e1_slow = [[1.0, 13.0], [0.8, 5.0], [0.6, 1.3]];
        let o = outcome(&e1_slow, 0.3);
        assert!((o.last_share().unwrap()[2] - (2.05f64 / 170.0).sqrt()).abs() < 1e-12);
        assert!(!o.passes(3) && o.passes_stacked(3));
        // a rise of 6 % in e1 alone is hidden in the stacked norm by e2's fall
        let e1_up = [[1.0, 13.0], [1.06, 5.0], [0.4, 1.3]];
        assert!(!outcome(&e1_up, 0.3).passes(3) && outcome(&e1_up, 0.3).passes_stacked(3));
        // fewer iterations than asked, or a failure, never passes
        assert!(!outcome(&good, 0.3).passes(4));
        let mut failed = outcome(&good, 0.3);
        failed.failure = Some("C6 trial 4: Discard".into());
        assert!(!failed.passes(3));
        // a plant asked for a superheat below zero fails with that said
        let mut flooded = outcome(&[[4.0, 2.0], [5.0, 3.0]], 3.0);
        flooded.steady.as_mut().unwrap().lowest_tsh_reference = -1.07;
        assert!(flooded.reference_unreachable() && !outcome(&good, 0.3).reference_unreachable());
        let table = Study {
            iterations: 3,
            outcomes: vec![outcome(&good, 0.39), failed, flooded],
            wall_seconds: 0.0,
        }
        .table();
        assert!(
            table.contains("| 9.00 K |") && table.contains("| yes | yes |"),
            "{table}"
        );
        assert!(table.contains("no: C6 trial 4: Discard"), "{table}");
        assert!(
            table.contains("no (the scenario asks TSH -1.07 K of this plant"),
            "{table}"
        );
    }
}
