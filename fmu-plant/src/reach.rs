//! Whether a scenario is within a plant's reach at steady state (benchmark.md §2's rule, applied
//! to any plant, for example a perturbed one of a robustness study): at each level the scenario
//! passes through, in order, do inputs inside the limits exist whose steady state meets both
//! references? Where the two-input solve fails, the level is scanned along the curve of steady
//! states that meet the `Tsec_evap_out` reference over the whole speed range; TSH on one side
//! of its reference all along that curve shows the level needs a speed past a limit.

use crate::cycle::StateVector;
use crate::params::{AV_RANGE, Inputs, N_RANGE, Params, T_ZERO_CELSIUS};
use crate::plant::{Plant, steady_inputs_for, steady_valve_for};

/// One level of a scenario: the disturbances and reference offsets held from `time` on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Level {
    /// s.
    pub time: f64,
    /// °C.
    pub tc_sec_in: f64,
    /// °C.
    pub te_sec_in: f64,
    /// Offsets of the references from the plant's steady outputs, K.
    pub d_tsec: f64,
    pub d_tsh: f64,
}

/// The scenario's columns a level is made of, after `time`: disturbances in °C, reference
/// offsets in K (the columns of `scenarios/standard.csv`).
pub const COLUMNS: [&str; 4] = ["Tc_sec_in", "Te_sec_in", "Tsec_evap_out_ref", "TSH_ref"];

/// The levels of a scenario read by the harness's reader (its `time` and the column of a name,
/// which it has checked to be finite numbers in time order): each row that differs from the
/// one before in any of [`COLUMNS`].
pub fn levels<'a>(
    time: &[f64],
    column: impl Fn(&str) -> Option<&'a [f64]>,
) -> Result<Vec<Level>, String> {
    let mut cols = Vec::with_capacity(COLUMNS.len());
    for name in COLUMNS {
        let c = column(name).ok_or(format!("scenario has no column {name}"))?;
        if c.len() != time.len() {
            return Err(format!(
                "column {name} has {} rows, time {}",
                c.len(),
                time.len()
            ));
        }
        cols.push(c);
    }
    let mut out: Vec<Level> = Vec::new();
    for (i, &t) in time.iter().enumerate() {
        let level = Level {
            time: t,
            tc_sec_in: cols[0][i],
            te_sec_in: cols[1][i],
            d_tsec: cols[2][i],
            d_tsh: cols[3][i],
        };
        if !out.last().is_some_and(|l| l.values() == level.values()) {
            out.push(level);
        }
    }
    Ok(out)
}

impl Level {
    /// Everything but the time.
    fn values(&self) -> [f64; 4] {
        [self.tc_sec_in, self.te_sec_in, self.d_tsec, self.d_tsh]
    }

    /// (Tc_sec_in, Te_sec_in) in K.
    pub fn disturbances(&self) -> (f64, f64) {
        (
            self.tc_sec_in + T_ZERO_CELSIUS,
            self.te_sec_in + T_ZERO_CELSIUS,
        )
    }
}

/// Speeds of the scan along the curve that meets the `Tsec_evap_out` reference, Hz.
const SCAN_STEP_HZ: f64 = 2.5;

/// What a level asks of the plant.
#[derive(Debug, Clone, PartialEq)]
pub enum Reach {
    /// Inputs inside the limits meet both references.
    Within { av: f64, n: f64 },
    /// The TSH reference is at or below 0 K: no superheat meets it.
    NoSuperheat { tsh_ref: f64 },
    /// Along the steady states that meet the `Tsec_evap_out` reference, TSH rises with N and
    /// stays on one side of its reference (between `tsh_range`, K) up to a speed limit: the
    /// level needs a speed below (`above` false) or above the limits.
    PastSpeedLimit {
        above: bool,
        tsh_range: (f64, f64),
        /// The speeds the scan settled, Hz (it reaches the limit the level needs to pass).
        speeds: (f64, f64),
        tsh_ref: f64,
    },
    /// Neither a solution nor a scan that rules one out (for example a zone at the model's
    /// switching threshold on the way).
    Unsettled { why: String },
}

/// One level and what it asks.
#[derive(Debug, Clone, PartialEq)]
pub struct LevelReach {
    pub level: Level,
    /// The references at this level, K.
    pub tsec_ref: f64,
    pub tsh_ref: f64,
    pub reach: Reach,
}

/// The reach of every level of `levels` on the plant `p`, from its steady state at the nominal
/// inputs and the first level's disturbances; the references are offsets from its steady
/// outputs there, as the harness makes them. Each level's solve starts from the last level
/// within reach.
pub fn scenario_reach(p: &Params, levels: &[Level]) -> Result<Vec<LevelReach>, String> {
    let first = levels.first().ok_or("a scenario without levels")?;
    let mut u = Inputs::nominal();
    (u.tc_sec_in, u.te_sec_in) = first.disturbances();
    let mut plant = Plant::new(*p, u);
    plant.initialize()?;
    let o = plant.outputs().map_err(|e| e.to_string())?;
    let (r1, r2) = (o.tsec_evap_out, o.tsh);
    // The last level within reach: its inputs and disturbances, steady state and references.
    let mut good = Solved {
        u,
        x: plant.state(),
        refs: (r1, r2),
    };
    let mut out = Vec::new();
    for &level in levels {
        let refs = (r1 + level.d_tsec, r2 + level.d_tsh);
        let mut at = good.u;
        (at.tc_sec_in, at.te_sec_in) = level.disturbances();
        let reach = if refs.1 <= 0.0 {
            Reach::NoSuperheat { tsh_ref: refs.1 }
        } else {
            match continued(p, &good, &at, refs) {
                Ok(s) if within(&s.u) => {
                    let (av, n) = (s.u.av, s.u.n);
                    good = s;
                    Reach::Within { av, n }
                }
                Ok(s) => Reach::Unsettled {
                    why: format!(
                        "solved at inputs past a limit (Av {:.2} %, N {:.2} Hz)",
                        s.u.av, s.u.n
                    ),
                },
                Err(e) => speed_scan(p, &at, refs, &good.x, e),
            }
        };
        out.push(LevelReach {
            level,
            tsec_ref: refs.0,
            tsh_ref: refs.1,
            reach,
        });
    }
    Ok(out)
}

fn within(u: &Inputs) -> bool {
    (AV_RANGE.0..=AV_RANGE.1).contains(&u.av) && (N_RANGE.0..=N_RANGE.1).contains(&u.n)
}

/// A steady state meeting references `refs` (K) at inputs `u`.
#[derive(Debug, Clone, Copy)]
struct Solved {
    u: Inputs,
    x: StateVector,
    refs: (f64, f64),
}

/// The inputs meeting `refs` at the disturbances of `at` (whose inputs start the solve), from
/// the solved level `from`. Where the direct solve fails, by continuation: disturbances and
/// references walked from `from`'s to these, since a Newton iterate can cross a zone's
/// switching threshold that the solution itself is clear of.
fn continued(p: &Params, from: &Solved, at: &Inputs, refs: (f64, f64)) -> Result<Solved, String> {
    let direct = match steady_inputs_for(p, at, refs.0, refs.1, &from.x) {
        Ok((u, x)) => return Ok(Solved { u, x, refs }),
        Err(e) => e,
    };
    let mix = |a: f64, b: f64, l: f64| a + l * (b - a);
    let (mut cur, mut lambda, mut dl) = (*from, 0.0f64, 0.5f64);
    while lambda < 1.0 {
        let next = (lambda + dl).min(1.0);
        let mut u = cur.u;
        u.tc_sec_in = mix(from.u.tc_sec_in, at.tc_sec_in, next);
        u.te_sec_in = mix(from.u.te_sec_in, at.te_sec_in, next);
        let r = (
            mix(from.refs.0, refs.0, next),
            mix(from.refs.1, refs.1, next),
        );
        match steady_inputs_for(p, &u, r.0, r.1, &cur.x) {
            Ok((u, x)) => {
                (cur, lambda) = (Solved { u, x, refs: r }, next);
                dl = (dl * 2.0).min(0.5);
            }
            Err(_) if dl > 1.0 / 32.0 => dl *= 0.5,
            Err(e) => {
                return Err(format!(
                    "{direct}; continuation from the last level stopped at {:.0} % of the way: {e}",
                    100.0 * lambda
                ));
            }
        }
    }
    Ok(cur)
}

/// The scan of a level the two-input solve failed on (`why`).
fn speed_scan(p: &Params, u: &Inputs, refs: (f64, f64), x: &StateVector, why: String) -> Reach {
    let (tsec_ref, tsh_ref) = refs;
    let steps = ((N_RANGE.1 - N_RANGE.0) / SCAN_STEP_HZ).round() as usize;
    let speed = |k: usize| N_RANGE.0 + k as f64 * SCAN_STEP_HZ;
    // From the speed nearest the last level's, up to the top, then down to the bottom, each
    // solve warm-started from its neighbour; a sweep ends where no steady state is found.
    let k0 = ((u.n.clamp(N_RANGE.0, N_RANGE.1) - N_RANGE.0) / SCAN_STEP_HZ).round() as usize;
    let mut settled: Vec<(f64, f64)> = Vec::with_capacity(steps + 1);
    let (mut failure, mut at_k0) = (None, None);
    for sweep in [(k0..=steps).collect::<Vec<_>>(), (0..k0).rev().collect()] {
        let mut start = at_k0.unwrap_or((*u, *x));
        for k in sweep {
            let mut ui = start.0;
            ui.n = speed(k);
            match steady_valve_for(p, &ui, tsec_ref, &start.1) {
                Ok((uk, xk, t)) if within(&uk) => {
                    start = (uk, xk);
                    if k == k0 {
                        at_k0 = Some(start);
                    }
                    settled.push((speed(k), t));
                }
                Ok((uk, _, _)) => {
                    failure = Some(format!(
                        "at N {:.1} Hz the valve is past a limit ({:.1} %)",
                        speed(k),
                        uk.av
                    ));
                    break;
                }
                Err(e) => {
                    failure = Some(format!("at N {:.1} Hz: {e}", speed(k)));
                    break;
                }
            }
        }
    }
    settled.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (Some(&(n_lo, _)), Some(&(n_hi, _))) = (settled.first(), settled.last()) else {
        return Reach::Unsettled {
            why: format!("{why}; scan: {}", failure.unwrap_or_default()),
        };
    };
    let lo = settled.iter().map(|s| s.1).fold(f64::INFINITY, f64::min);
    let hi = settled
        .iter()
        .map(|s| s.1)
        .fold(f64::NEG_INFINITY, f64::max);
    // TSH rising with N along the curve (the plant's sign) and on one side of its reference:
    // the reference lies past the limit at the end the scan reached.
    let rising = settled.windows(2).all(|w| w[1].1 > w[0].1);
    let below = lo > tsh_ref && n_lo == N_RANGE.0;
    let above = hi < tsh_ref && n_hi == N_RANGE.1;
    if rising && (below || above) {
        Reach::PastSpeedLimit {
            above,
            tsh_range: (lo, hi),
            speeds: (n_lo, n_hi),
            tsh_ref,
        }
    } else {
        Reach::Unsettled {
            why: format!(
                "{why}; scan over N {n_lo:.1}-{n_hi:.1} Hz: TSH {lo:.2}-{hi:.2} K{}",
                failure.map(|f| format!(", {f}")).unwrap_or_default()
            ),
        }
    }
}

impl Reach {
    /// A line for a table.
    pub fn describe(&self) -> String {
        match self {
            Reach::Within { av, n } => format!("within reach: Av {av:.1} %, N {n:.1} Hz"),
            Reach::NoSuperheat { tsh_ref } => {
                format!("out of reach: TSH reference {tsh_ref:.2} K, no superheat at or below 0")
            }
            Reach::PastSpeedLimit {
                above,
                tsh_range: (lo, hi),
                speeds: (n_lo, n_hi),
                tsh_ref,
            } => format!(
                "out of reach: needs N {} {} Hz (meeting Tsec_evap_out, TSH rises {lo:.2}-{hi:.2} K \
                 over N {n_lo:.1}-{n_hi:.1} Hz; reference {tsh_ref:.2} K)",
                if *above { "above" } else { "below" },
                if *above { N_RANGE.1 } else { N_RANGE.0 },
            ),
            Reach::Unsettled { why } => format!("not settled: {why}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_are_the_rows_that_change_in_any_column() {
        let time = [0.0, 100.0, 100.0, 400.0];
        let data: [(&str, [f64; 4]); 4] = [
            ("Tc_sec_in", [30.0, 30.0, 30.0, 27.0]),
            ("Te_sec_in", [-20.0, -20.0, -20.0, -18.0]),
            ("Tsec_evap_out_ref", [0.0, 0.0, -0.1, -0.1]),
            ("TSH_ref", [0.0, 0.0, 0.0, -5.0]),
        ];
        let col = |n: &str| data.iter().find(|d| d.0 == n).map(|d| &d.1[..]);
        let lv = levels(&time, col).unwrap();
        assert_eq!(lv.len(), 3, "{lv:?}");
        assert_eq!(
            lv[1],
            Level {
                time: 100.0,
                tc_sec_in: 30.0,
                te_sec_in: -20.0,
                d_tsec: -0.1,
                d_tsh: 0.0
            }
        );
        assert_eq!(
            (lv[2].time, lv[2].d_tsh, lv[2].tc_sec_in),
            (400.0, -5.0, 27.0)
        );
        let (tc, te) = lv[2].disturbances();
        assert!(
            (tc - 300.15).abs() < 1e-9 && (te - 255.15).abs() < 1e-9,
            "{tc} {te}"
        );
    }

    #[test]
    fn a_scenario_without_a_level_column_or_levels_is_an_error() {
        let e = levels(&[0.0], |n| (n != "Tsec_evap_out_ref").then_some(&[0.0][..])).unwrap_err();
        assert!(e.contains("Tsec_evap_out_ref"), "{e}");
        let e = levels(&[0.0, 1.0], |_| Some(&[0.0][..])).unwrap_err();
        assert!(e.contains("rows"), "{e}");
        assert!(scenario_reach(&Params::nominal(), &[]).is_err());
    }
}
