//! benchmark.md §2 (revision 2): the standard scenario can be tracked. At every level it passes
//! through (each combination of reference offsets and disturbances, in the order of
//! `scenarios/standard.csv`), the plant's own steady-state solver finds inputs that meet both
//! references with Av and N at least 10 % of their range inside the limits.

use fmu_plant::params::{AV_RANGE, Inputs, N_RANGE, Params, T_ZERO_CELSIUS};
use fmu_plant::plant::{Plant, steady_inputs_for};

/// (Tc_sec_in degC, Te_sec_in degC, Tsec_evap_out offset K, TSH offset K) of each level.
fn levels() -> Vec<[f64; 4]> {
    let text = include_str!("../../scenarios/standard.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(
        header,
        [
            "time",
            "Tc_sec_in",
            "Te_sec_in",
            "Tsec_evap_out_ref",
            "TSH_ref"
        ]
    );
    let mut out: Vec<[f64; 4]> = Vec::new();
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|s| s.trim().parse().unwrap()).collect();
        let level = [v[1], v[2], v[3], v[4]];
        if out.last() != Some(&level) {
            out.push(level);
        }
    }
    out
}

#[test]
fn every_level_of_the_standard_scenario_is_reachable_well_inside_the_limits() {
    let p = Params::nominal();
    let mut plant = Plant::new(p, Inputs::nominal());
    plant.initialize().unwrap();
    let o0 = plant.outputs().unwrap();
    let (r1, r2) = (o0.tsec_evap_out, o0.tsh);
    let margin_av = 0.1 * (AV_RANGE.1 - AV_RANGE.0);
    let margin_n = 0.1 * (N_RANGE.1 - N_RANGE.0);
    let mut x = plant.state();
    let mut u = Inputs::nominal();
    let levels = levels();
    assert!(levels.len() >= 6, "{levels:?}");
    for [tc, te, d1, d2] in levels {
        u.tc_sec_in = tc + T_ZERO_CELSIUS;
        u.te_sec_in = te + T_ZERO_CELSIUS;
        let (ui, xi) = steady_inputs_for(&p, &u, r1 + d1, r2 + d2, &x)
            .unwrap_or_else(|e| panic!("level {tc} {te} {d1} {d2}: {e}"));
        println!(
            "Tc_sec_in {tc:5.1} degC, Te_sec_in {te:6.1} degC, offsets {d1:+.2} K {d2:+.2} K: \
             Av {:6.2} %, N {:6.2} Hz",
            ui.av, ui.n
        );
        assert!(
            ui.av >= AV_RANGE.0 + margin_av && ui.av <= AV_RANGE.1 - margin_av,
            "Av {} at level {tc} {te} {d1} {d2}",
            ui.av
        );
        assert!(
            ui.n >= N_RANGE.0 + margin_n && ui.n <= N_RANGE.1 - margin_n,
            "N {} at level {tc} {te} {d1} {d2}",
            ui.n
        );
        (u, x) = (ui, xi);
    }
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
