//! The norm-optimal law (C6) on the closed-loop model the FMU ships: its convergence condition
//! (`ilc` module doc: spectral radius of the trial-to-trial map below 1) measured on the
//! identified model with the FMU's start weights, and the XML carries those weights.

use fmi2::model_description::{ModelDescription, VariableType};
use fmu_controller::fmu::{DEFAULT_ILC_WEIGHTS, MODEL_RESOURCE};
use fmu_controller::ilc::{ClosedLoopModel, NormOptimal};

const XML: &str = include_str!("../../modelDescription/PidLffcController.xml");

fn committed() -> ClosedLoopModel {
    let path = format!("{}/resources/{MODEL_RESOURCE}", env!("CARGO_MANIFEST_DIR"));
    ClosedLoopModel::from_json(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

#[test]
fn the_update_converges_on_the_identified_model() {
    let m = committed();
    assert_eq!(m.controller, 1, "C6 is C1 + the law");
    let ilc = NormOptimal::new(&m, DEFAULT_ILC_WEIGHTS, 1200, m.ts).unwrap();
    let rho = ilc.spectral_radius(40).unwrap();
    eprintln!("spectral radius of the trial-to-trial map: {rho:.6}");
    assert!(
        rho < 1.0,
        "spectral radius {rho}: the update would not converge"
    );
    assert!(
        rho > 0.0,
        "a map that learns everything in one trial is not what R > 0 gives"
    );
}

#[test]
fn the_xml_start_values_are_the_default_weights() {
    let md = ModelDescription::parse(XML).unwrap();
    let start = |name: &str| match md.variable(name).map(|v| &v.kind) {
        Some(VariableType::Real(a)) => a.start.unwrap(),
        _ => panic!("{name}"),
    };
    let w = DEFAULT_ILC_WEIGHTS;
    assert_eq!(start("ilc_q_Tsec"), w.q[0]);
    assert_eq!(start("ilc_q_TSH"), w.q[1]);
    assert_eq!(start("ilc_r_Av"), w.r[0]);
    assert_eq!(start("ilc_r_N"), w.r[1]);
    assert_eq!(start("ilc_s_Av"), w.s[0]);
    assert_eq!(start("ilc_s_N"), w.s[1]);
}
