//! benchmark.md §2 (revision 2): the standard scenario can be tracked. At every level it passes
//! through (each combination of reference offsets and disturbances, in the order of
//! `scenarios/standard.csv`), the plant's own steady-state solver finds inputs that meet both
//! references with Av and N at least 10 % of their range inside the limits.

use fmu_plant::params::{AV_RANGE, Inputs, N_RANGE, Params, UNCERTAINTY_FACTORS};
use fmu_plant::plant::{Plant, steady_valve_for};
use fmu_plant::reach::{Level, Reach, levels, scenario_reach};
use harness::cosim::Scenario;
use harness::pid2018::robust::{FACTORS, LEVELS, perturbations};

/// The standard scenario's levels, read as the harness reads the file.
fn standard() -> Vec<Level> {
    let sc = Scenario::parse(include_str!("../../scenarios/standard.csv")).unwrap();
    levels(&sc.time, |n| sc.column(n).map(|j| &sc.columns[j][..])).unwrap()
}

#[test]
fn every_level_of_the_standard_scenario_is_reachable_well_inside_the_limits() {
    let margin_av = 0.1 * (AV_RANGE.1 - AV_RANGE.0);
    let margin_n = 0.1 * (N_RANGE.1 - N_RANGE.0);
    let reach = scenario_reach(&Params::nominal(), &standard()).unwrap();
    assert!(reach.len() >= 6, "{reach:?}");
    for r in reach {
        println!("{:6.0} s: {}", r.level.time, r.reach.describe());
        let Reach::Within { av, n } = r.reach else {
            panic!("level {:?}: {}", r.level, r.reach.describe());
        };
        assert!(
            av >= AV_RANGE.0 + margin_av && av <= AV_RANGE.1 - margin_av,
            "Av {av} at level {:?}",
            r.level
        );
        assert!(
            n >= N_RANGE.0 + margin_n && n <= N_RANGE.1 - margin_n,
            "N {n} at level {:?}",
            r.level
        );
    }
}

fn perturbed(set: &[(&str, f64)]) -> Params {
    let mut p = Params::nominal();
    for (name, v) in set {
        p.set_uncertainty_factor(name, *v).unwrap();
    }
    p
}

/// The plants of the robustness study (issue 13, step 4): on four the standard scenario asks
/// for levels no input inside the limits gives, on the other eight every level is in reach.
#[test]
fn the_standard_scenario_has_levels_out_of_reach_on_four_perturbed_plants() {
    let lv = standard();
    let time_of = |r: &fmu_plant::reach::LevelReach| r.level.time;
    // The plant's factors are the ones the study sets.
    assert_eq!(FACTORS, UNCERTAINTY_FACTORS);
    let plants = perturbations(&LEVELS);
    assert_eq!(plants.len(), 13);
    let mut out_of_reach = Vec::new();
    for q in plants {
        for r in scenario_reach(&perturbed(&q.factors), &lv).unwrap() {
            match &r.reach {
                Reach::Within { .. } => {}
                Reach::Unsettled { why } => panic!("{} at {} s: {why}", q.label, time_of(&r)),
                other => out_of_reach.push((q.label.clone(), time_of(&r), other.clone())),
            }
        }
    }
    let found: Vec<(&str, f64)> = out_of_reach
        .iter()
        .map(|(l, t, _)| (l.as_str(), *t))
        .collect();
    assert_eq!(
        found,
        [
            ("factor_evap_heat_transfer=0.8", 900.0),
            ("factor_valve_cv=0.8", 600.0),
            ("factor_valve_cv=1.2", 600.0),
            ("factor_valve_cv=1.2", 750.0),
            ("all=0.8", 900.0),
        ],
        "{out_of_reach:#?}"
    );
    // A smaller valve leaves more superheat: at 600 s it needs a speed below the limit; a
    // larger one leaves so little that the -5 K step asks for superheat below 0.
    for (label, _, reach) in &out_of_reach {
        match (label.as_str(), reach) {
            (
                "factor_valve_cv=0.8",
                Reach::PastSpeedLimit {
                    above,
                    tsh_range,
                    tsh_ref,
                    ..
                },
            ) => {
                assert!(!above && tsh_range.0 > *tsh_ref, "{reach:?}")
            }
            ("factor_valve_cv=1.2", Reach::NoSuperheat { tsh_ref }) => assert!(*tsh_ref < 0.0),
            (
                _,
                Reach::PastSpeedLimit {
                    above,
                    tsh_range,
                    tsh_ref,
                    ..
                },
            ) => {
                assert!(*above && tsh_range.1 < *tsh_ref, "{label}: {reach:?}")
            }
            _ => panic!("{label}: {reach:?}"),
        }
    }
}

/// On plant `factors` at the level from `time` s: from the steady state of the level before,
/// the speed on `speed` and the valve the steady-state solver says holds Tsec_evap_out on its
/// reference, integrated in time for 1 200 s. Returns the reference TSH, the solver's static
/// TSH and the integrated one; Tsec_evap_out must have settled on its reference.
fn settle_at_speed(factors: &[(&str, f64)], time: f64, speed: f64) -> (f64, f64, f64) {
    let p = perturbed(factors);
    let reach = scenario_reach(&p, &standard()).unwrap();
    let at = reach.iter().position(|r| r.level.time == time).unwrap();
    let r = &reach[at];
    let Reach::Within { av, n } = reach[at - 1].reach else {
        panic!("{:?}", reach[at - 1]);
    };
    // From the level before, in its steady state, to the disturbances of this one.
    let mut u = Inputs::nominal();
    (u.av, u.n) = (av, n);
    (u.tc_sec_in, u.te_sec_in) = reach[at - 1].level.disturbances();
    let mut plant = Plant::new(p, u);
    plant.initialize().unwrap();
    (u.tc_sec_in, u.te_sec_in) = r.level.disturbances();
    u.n = speed;
    let (us, _, tsh_static) = steady_valve_for(&p, &u, r.tsec_ref, &plant.state()).unwrap();
    plant.inputs = us;
    for _ in 0..1200 {
        plant.step(1.0).unwrap();
    }
    let o = plant.outputs().unwrap();
    assert!(
        (o.tsec_evap_out - r.tsec_ref).abs() < 0.01,
        "{} {}",
        o.tsec_evap_out,
        r.tsec_ref
    );
    (r.tsh_ref, tsh_static, o.tsh)
}

/// The scan's steady state, reached instead by integrating the plant in time: on the smaller
/// valve at 600 s, N on its lower limit and the valve that holds Tsec_evap_out on its
/// reference leave TSH above the reference, as the steady-state solver says.
#[test]
fn the_out_of_reach_level_is_the_steady_state_the_plant_settles_to() {
    let (tsh_ref, tsh_static, tsh) = settle_at_speed(&[("factor_valve_cv", 0.8)], 600.0, N_RANGE.0);
    assert!(tsh_static > tsh_ref + 1.0, "{tsh_static} {tsh_ref}");
    assert!((tsh - tsh_static).abs() < 0.05, "{tsh} {tsh_static}");
}

/// The same on the other side: with the weaker evaporator at 900 s, N on its upper limit
/// leaves TSH below the reference, in time as at steady state.
#[test]
fn a_level_that_needs_more_speed_settles_below_its_reference_at_the_upper_limit() {
    let (tsh_ref, tsh_static, tsh) =
        settle_at_speed(&[("factor_evap_heat_transfer", 0.8)], 900.0, N_RANGE.1);
    assert!(tsh_static < tsh_ref, "{tsh_static} {tsh_ref}");
    assert!((tsh - tsh_static).abs() < 0.05, "{tsh} {tsh_static}");
    assert!(tsh < tsh_ref, "{tsh} {tsh_ref}");
}

/// The parameter table of the plant's documentation page is the one in the code.
#[test]
fn the_documentation_page_carries_the_parameter_table_of_the_code() {
    use fmu_plant::params::{TABLE_BEGIN, TABLE_END};
    let page = include_str!("../../docs/fmu/RefrigerationPlant/overview.html");
    let (a, b) = (page.find(TABLE_BEGIN), page.find(TABLE_END));
    let (Some(a), Some(b)) = (a, b) else {
        panic!("overview.html has no parameter table markers");
    };
    let in_page = &page[a..b + TABLE_END.len()];
    let table = Params::nominal().table_html();
    assert_eq!(
        in_page, table,
        "regenerate it: cargo run -p fmu-plant --example parameter_table"
    );
    // Every parameter has a unit and a stated source.
    for r in Params::nominal().table() {
        assert!(!r.unit.is_empty() && r.source.len() > 10, "{}", r.name);
        assert!(r.value.is_finite(), "{}", r.name);
    }
}
