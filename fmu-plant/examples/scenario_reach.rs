//! Whether a scenario is within a plant's reach at steady state, level by level
//! (`fmu_plant::reach`; benchmark.md §2's rule on any plant):
//!
//!     cargo run --release -p fmu-plant --example scenario_reach -- [--scenario FILE] [NAME=VALUE ...]
//!     cargo run --release -p fmu-plant --example scenario_reach -- --robustness [--scenario FILE]
//!
//! NAME is an uncertainty factor by its FMU name (`factor_valve_cv=0.8`); `--robustness` takes
//! the plants `harness robust` runs by default (`robust::perturbations(&LEVELS)`). The scenario
//! is read by the harness's reader, as `harness learn` reads it.
use fmu_plant::params::{Params, T_ZERO_CELSIUS};
use fmu_plant::reach::{Reach, levels, scenario_reach};
use harness::cosim::Scenario;
use harness::pid2018::robust::{LEVELS, perturbations};

fn plant<S: AsRef<str>>(set: &[(S, f64)]) -> Result<Params, String> {
    let mut p = Params::nominal();
    for (name, v) in set {
        p.set_uncertainty_factor(name.as_ref(), *v)?;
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
    let sc = Scenario::read(std::path::Path::new(&scenario)).map_err(|e| e.to_string())?;
    let lv = levels(&sc.time, |n| sc.column(n).map(|j| &sc.columns[j][..]))
        .map_err(|e| format!("{scenario}: {e}"))?;
    let plants: Vec<(String, Params)> = if robustness {
        perturbations(&LEVELS)
            .into_iter()
            .map(|q| Ok((q.label, plant(&q.factors)?)))
            .collect::<Result<_, String>>()?
    } else {
        let label: Vec<String> = set.iter().map(|(n, v)| format!("{n}={v}")).collect();
        let label = if set.is_empty() {
            "nominal".into()
        } else {
            label.join(" ")
        };
        vec![(label, plant(&set)?)]
    };
    let mut all_within = true;
    for (label, p) in plants {
        println!("{label}");
        for r in scenario_reach(&p, &lv)? {
            all_within &= matches!(r.reach, Reach::Within { .. });
            println!(
                "  from {:6.0} s (Tsec_evap_out {:7.2} °C, TSH {:6.2} K): {}",
                r.level.time,
                r.tsec_ref - T_ZERO_CELSIUS,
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
