//! Whether a scenario is within a plant's reach at steady state, level by level
//! (`fmu_plant::reach`; benchmark.md §2's rule on any plant):
//!
//!     cargo run --release -p fmu-plant --example scenario_reach -- [--scenario FILE] [NAME=VALUE ...]
//!     cargo run --release -p fmu-plant --example scenario_reach -- --robustness [--scenario FILE]
//!
//! NAME is an uncertainty factor by its FMU name (`factor_valve_cv=0.8`); `--robustness` takes
//! the plants of `harness robust`: each factor at 0.8 and at 1.2 alone, then all at each.
use fmu_plant::params::{Params, UNCERTAINTY_FACTOR_RANGE, UNCERTAINTY_FACTORS};
use fmu_plant::reach::{Reach, levels, scenario_reach};

fn plant(set: &[(String, f64)]) -> Result<Params, String> {
    let mut p = Params::nominal();
    for (name, v) in set {
        let (lo, hi) = UNCERTAINTY_FACTOR_RANGE;
        if !(lo..=hi).contains(v) {
            return Err(format!("{name}={v}: a factor is in [{lo}, {hi}]"));
        }
        *p.uncertainty_factor_mut(name).ok_or(format!(
            "{name}: not an uncertainty factor (one of {})",
            UNCERTAINTY_FACTORS.join(", ")
        ))? = *v;
    }
    Ok(p)
}

fn run() -> Result<bool, String> {
    let mut scenario = "scenarios/standard.csv".to_string();
    let (mut robustness, mut set) = (false, Vec::new());
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--scenario" => scenario = args.next().ok_or("--scenario needs a file")?,
            "--robustness" => robustness = true,
            _ => {
                let (n, v) = a.split_once('=').ok_or(format!(
                    "{a}: expected NAME=VALUE, --scenario or --robustness"
                ))?;
                let v: f64 = v.parse().map_err(|_| format!("{a}: not a number"))?;
                set.push((n.to_string(), v));
            }
        }
    }
    let text = std::fs::read_to_string(&scenario).map_err(|e| format!("{scenario}: {e}"))?;
    let lv = levels(&text).map_err(|e| format!("{scenario}: {e}"))?;
    let mut plants: Vec<(String, Vec<(String, f64)>)> = Vec::new();
    if robustness {
        plants.push(("nominal".into(), Vec::new()));
        for name in UNCERTAINTY_FACTORS {
            for k in [0.8, 1.2] {
                plants.push((format!("{name}={k}"), vec![(name.to_string(), k)]));
            }
        }
        for k in [0.8, 1.2] {
            let all = UNCERTAINTY_FACTORS.iter().map(|n| (n.to_string(), k));
            plants.push((format!("all={k}"), all.collect()));
        }
    } else {
        let label = set
            .iter()
            .map(|(n, v)| format!("{n}={v}"))
            .collect::<Vec<_>>();
        plants.push((
            if set.is_empty() {
                "nominal".into()
            } else {
                label.join(" ")
            },
            set,
        ));
    }
    let mut all_within = true;
    for (label, set) in plants {
        println!("{label}");
        for r in scenario_reach(&plant(&set)?, &lv)? {
            all_within &= matches!(r.reach, Reach::Within { .. });
            println!(
                "  from {:6.0} s (Tsec_evap_out {:7.2} °C, TSH {:6.2} K): {}",
                r.level.time,
                r.tsec_ref - fmu_plant::params::T_ZERO_CELSIUS,
                r.tsh_ref,
                r.reach.describe()
            );
        }
    }
    Ok(all_within)
}

fn main() {
    match run() {
        Ok(true) => {}
        // Some level is out of reach or unsettled: a script can tell.
        Ok(false) => std::process::exit(1),
        Err(e) => {
            eprintln!("scenario_reach: {e}");
            std::process::exit(2);
        }
    }
}
