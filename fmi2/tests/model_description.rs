//! modelDescription parsing, defaults, writing and the rules of `check()`, each against a small
//! hand-written XML whose verdict follows from the FMI 2.0 standard's tables.

use fmi2::codegen;
use fmi2::export::{escape_message, resource_dir_from_uri};
use fmi2::model_description::{Causality, Initial, ModelDescription, Variability};
use std::path::PathBuf;

const GOOD: &str = include_str!("data/FirstOrderLag.xml");

/// A minimal valid description with the given CoSimulation attributes, variables and structure.
fn md(cs_attrs: &str, vars: &str, structure: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{{1}}">
  <CoSimulation modelIdentifier="M" {cs_attrs}/>
  <UnitDefinitions><Unit name="s"><BaseUnit s="1"/></Unit><Unit name="K"><BaseUnit K="1"/></Unit></UnitDefinitions>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="0" causality="output" variability="continuous" initial="exact"><Real start="1" unit="K"/></ScalarVariable>
    {vars}
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1" dependencies=""/></Outputs>{structure}</ModelStructure>
</fmiModelDescription>"#
    )
}

fn problems(xml: &str) -> Vec<String> {
    match ModelDescription::parse(xml).expect("parses").check() {
        Ok(()) => vec![],
        Err(p) => p,
    }
}

fn assert_problem(xml: &str, needle: &str) {
    let p = problems(xml);
    assert!(
        p.iter().any(|m| m.contains(needle)),
        "expected \"{needle}\" in {p:#?}"
    );
}

#[test]
fn the_test_model_passes_and_defaults_follow_the_standard() {
    let m = ModelDescription::parse(GOOD).unwrap();
    assert_eq!(m.check(), Ok(()));
    assert_eq!(m.model_identifier(), Some("FirstOrderLag"));
    assert!(m.can_get_and_set_fmu_state() && m.can_serialize_fmu_state());
    let y = m.variable("y").unwrap();
    assert_eq!(
        (y.causality(), y.initial()),
        (Causality::Output, Some(Initial::Exact))
    );
    // parameter + tunable, no initial attribute: default initial is exact.
    assert_eq!(m.variable("k").unwrap().initial, None);
    assert_eq!(m.variable("k").unwrap().initial(), Some(Initial::Exact));
    // input: no initial at all.
    assert_eq!(m.variable("u").unwrap().initial(), None);
    // local + discrete: calculated.
    assert_eq!(
        m.variable("steps").unwrap().initial(),
        Some(Initial::Calculated)
    );

    let bare = md(
        "",
        r#"<ScalarVariable name="v" valueReference="1"><Real/></ScalarVariable>"#,
        "",
    );
    let b = ModelDescription::parse(&bare).unwrap();
    let v = b.variable("v").unwrap();
    assert_eq!(
        (v.causality(), v.variability(), v.initial()),
        (
            Causality::Local,
            Variability::Continuous,
            Some(Initial::Calculated)
        )
    );
    assert!(!b.can_get_and_set_fmu_state());
}

#[test]
fn xs_boolean_accepts_one_and_zero() {
    let x = md(
        r#"canGetAndSetFMUstate="1" canSerializeFMUstate="0""#,
        "",
        "",
    );
    let m = ModelDescription::parse(&x).unwrap();
    assert!(m.can_get_and_set_fmu_state());
    assert!(!m.can_serialize_fmu_state());
}

#[test]
fn writing_round_trips_in_xsd_order() {
    let m = ModelDescription::parse(GOOD).unwrap();
    let xml = m.to_xml().unwrap();
    assert!(xml.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiModelDescription"));
    let order = [
        "<CoSimulation",
        "<UnitDefinitions",
        "<LogCategories",
        "<DefaultExperiment",
        "<ModelVariables",
        "<ModelStructure",
    ];
    let pos: Vec<usize> = order.iter().map(|t| xml.find(t).unwrap()).collect();
    assert!(pos.windows(2).all(|w| w[0] < w[1]), "{xml}");
    assert_eq!(ModelDescription::parse(&xml).unwrap(), m);
    // Absent optional attributes stay absent (no invented defaults).
    assert!(!xml.contains("needsExecutionTool"));
}

#[test]
fn version_identifier_and_capabilities() {
    assert_problem(
        &md("", "", "").replace("fmiVersion=\"2.0\"", "fmiVersion=\"2.0.4\""),
        "must be exactly \"2.0\"",
    );
    assert_problem(
        &md("", "", "").replace("modelIdentifier=\"M\"", "modelIdentifier=\"my-model\""),
        "not a C identifier",
    );
    assert_problem(
        &md("", "", "").replace("modelIdentifier=\"M\"", "modelIdentifier=\"1M\""),
        "not a C identifier",
    );
    assert_problem(
        &md(r#"canSerializeFMUstate="true""#, "", ""),
        "requires canGetAndSetFMUstate",
    );
    assert_eq!(
        problems(&md(
            r#"canGetAndSetFMUstate="true" canSerializeFMUstate="true""#,
            "",
            ""
        )),
        Vec::<String>::new()
    );
}

#[test]
fn causality_variability_initial_and_start_rules() {
    let cases = [
        (
            r#"<ScalarVariable name="u" valueReference="1" causality="input" initial="exact"><Real start="0"/></ScalarVariable>"#,
            "initial must not be given",
        ),
        (
            r#"<ScalarVariable name="u" valueReference="1" causality="input"><Real/></ScalarVariable>"#,
            "start value is required",
        ),
        (
            r#"<ScalarVariable name="T" valueReference="1" causality="output"><Real start="1"/></ScalarVariable>"#,
            "provides a start value",
        ),
        (
            r#"<ScalarVariable name="p" valueReference="1" causality="parameter" variability="fixed"><Real/></ScalarVariable>"#,
            "start value is required",
        ),
        (
            r#"<ScalarVariable name="p" valueReference="1" causality="parameter" variability="continuous"><Real start="1"/></ScalarVariable>"#,
            "not a legal combination",
        ),
        (
            r#"<ScalarVariable name="p" valueReference="1" causality="parameter" variability="fixed" initial="approx"><Real start="1"/></ScalarVariable>"#,
            "initial Approx is not allowed",
        ),
        (
            r#"<ScalarVariable name="n" valueReference="1" causality="parameter"><Integer start="1"/></ScalarVariable>"#,
            "needs an explicit variability",
        ),
        (
            r#"<ScalarVariable name="time" valueReference="1" causality="independent"><Real start="0"/></ScalarVariable>"#,
            "provides a start value",
        ),
        (
            r#"<ScalarVariable name="x" valueReference="9" causality="local"><Real/></ScalarVariable>"#,
            "name \"x\" is used twice",
        ),
        (
            r#"<ScalarVariable name="v" valueReference="1" causality="parameter" variability="fixed"><Real start="5" min="0" max="2"/></ScalarVariable>"#,
            "above max",
        ),
    ];
    for (var, needle) in cases {
        assert_problem(&md("", var, ""), needle);
    }
}

#[test]
fn value_references_and_units() {
    let dup = r#"<ScalarVariable name="a" valueReference="5" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
        <ScalarVariable name="b" valueReference="5" causality="input"><Real start="1"/></ScalarVariable>"#;
    assert_problem(&md("", dup, ""), "share Real valueReference 5");
    // The same number in another base type is not a clash.
    let other_type = r#"<ScalarVariable name="a" valueReference="5" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
        <ScalarVariable name="b" valueReference="5" causality="parameter" variability="fixed"><Integer start="1"/></ScalarVariable>"#;
    assert_eq!(problems(&md("", other_type, "")), Vec::<String>::new());
    let unit = r#"<ScalarVariable name="p" valueReference="1" causality="parameter" variability="fixed"><Real start="1" unit="bar"/></ScalarVariable>"#;
    assert_problem(&md("", unit, ""), "unit \"bar\" is not defined");
}

/// The unit of a Real variable, resolved through its declaredType as FMI 2.0 §2.2.7 says, and
/// its conversions by §2.2.2's BaseUnit (value in SI = factor * value + offset).
#[test]
fn a_variables_unit_comes_from_it_or_its_type_with_its_base_unit() {
    let xml = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{1}">
  <CoSimulation modelIdentifier="M"/>
  <UnitDefinitions>
    <Unit name="K"><BaseUnit K="1"/></Unit>
    <Unit name="degC"><BaseUnit K="1" offset="273.15"/></Unit>
    <Unit name="bar"><BaseUnit kg="1" m="-1" s="-2" factor="100000"/></Unit>
    <Unit name="label"/>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Temperature"><Real unit="degC"/></SimpleType>
    <SimpleType name="Difference"><Real unit="K" relativeQuantity="true"/></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="t" valueReference="0" causality="parameter" variability="fixed"><Real declaredType="Temperature" start="1"/></ScalarVariable>
    <ScalarVariable name="d" valueReference="1" causality="parameter" variability="fixed"><Real declaredType="Difference" unit="degC" start="1"/></ScalarVariable>
    <ScalarVariable name="p" valueReference="2" causality="parameter" variability="fixed"><Real unit="bar" relativeQuantity="false" start="1"/></ScalarVariable>
    <ScalarVariable name="l" valueReference="3" causality="parameter" variability="fixed"><Real unit="label" start="1"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="4" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="0" causality="parameter" variability="fixed"><Integer start="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure/>
</fmiModelDescription>"#;
    let m = ModelDescription::parse(xml).unwrap();
    let unit = |n: &str| m.unit_of(m.variable(n).unwrap());
    // the type's unit
    let t = unit("t").unwrap();
    assert_eq!((t.name, t.relative_quantity), ("degC", false));
    let degc = t.base_unit.unwrap();
    assert_eq!(degc.exponents(), [0, 0, 0, 0, 1, 0, 0, 0]);
    assert_eq!(degc.dimension(), "K");
    // 25 degC = 298.15 K, and back
    assert_eq!(degc.to_base(25.0, false), 298.15);
    assert!((degc.from_base(298.15, false) - 25.0).abs() < 1e-12);
    // the variable's own unit over its type's, the type's relativeQuantity kept: a difference of
    // 10 degC is 10 K
    let d = unit("d").unwrap();
    assert_eq!((d.name, d.relative_quantity), ("degC", true));
    assert_eq!(d.base_unit.unwrap().to_base(10.0, true), 10.0);
    let p = unit("p").unwrap();
    assert_eq!(p.base_unit.unwrap().dimension(), "kg.m-1.s-2");
    // 2 bar = 200 000 Pa
    assert_eq!(p.base_unit.unwrap().to_base(2.0, false), 200_000.0);
    // a unit without a BaseUnit; no unit; not a Real
    assert_eq!(unit("l").unwrap().base_unit, None);
    assert_eq!(unit("k"), None);
    assert_eq!(unit("n"), None);
}

#[test]
fn model_structure_rules() {
    let out2 = r#"<ScalarVariable name="y" valueReference="1" causality="output"><Real/></ScalarVariable>
        <ScalarVariable name="u" valueReference="2" causality="input"><Real start="0"/></ScalarVariable>"#;
    // y (index 2) is an output with initial calculated: it must be in Outputs and InitialUnknowns.
    let missing = md("", out2, "");
    assert_problem(&missing, "Outputs must list exactly the outputs {1, 2}");
    assert_problem(&missing, "InitialUnknowns must be exactly {2}");
    let fixed = md(
        "",
        out2,
        r#"<InitialUnknowns><Unknown index="2" dependencies="3"/></InitialUnknowns>"#,
    )
    .replace(
        r#"<Unknown index="1" dependencies=""/></Outputs>"#,
        r#"<Unknown index="1" dependencies=""/><Unknown index="2" dependencies="3"/></Outputs>"#,
    );
    assert_eq!(problems(&fixed), Vec::<String>::new());
    assert_problem(
        &fixed.replace(
            "dependencies=\"3\"/></Outputs>",
            "dependencies=\"3 1\"/></Outputs>",
        ),
        "strictly ascending",
    );
    assert_problem(
        &fixed.replace(
            "dependencies=\"3\"/></Outputs>",
            "dependencies=\"7\"/></Outputs>",
        ),
        "out of range",
    );
    assert_problem(
        &fixed.replace(
            r#"<InitialUnknowns><Unknown index="2" dependencies="3"/></InitialUnknowns>"#,
            "<InitialUnknowns></InitialUnknowns>",
        ),
        "present but empty",
    );
    let three = md(
        "",
        r#"<ScalarVariable name="y" valueReference="1" causality="output"><Real/></ScalarVariable>
        <ScalarVariable name="z" valueReference="2" causality="output"><Real/></ScalarVariable>"#,
        r#"<InitialUnknowns><Unknown index="3"/><Unknown index="2"/></InitialUnknowns>"#,
    )
    .replace(
        r#"<Unknown index="1" dependencies=""/></Outputs>"#,
        r#"<Unknown index="1" dependencies=""/><Unknown index="2"/><Unknown index="3"/></Outputs>"#,
    );
    assert_problem(&three, "must be sorted");
}

#[test]
fn malformed_xml_is_a_parse_error() {
    let e = ModelDescription::parse("<fmiModelDescription fmiVersion=\"2.0\"").unwrap_err();
    assert!(e.0.starts_with("malformed modelDescription.xml"), "{e}");
}

#[test]
fn codegen_writes_guid_and_value_references_and_refuses_bad_xml() {
    assert_eq!(codegen::const_name("cabinet.T"), "CABINET_T");
    assert_eq!(codegen::const_name("der(x)"), "DER_X_");
    assert_eq!(codegen::const_name("2nd"), "_2ND");
    let src = codegen::source(&ModelDescription::parse(GOOD).unwrap()).unwrap();
    assert!(src.contains("pub const GUID: &str = \"{8c4e810f-3df3-4a00-8276-176fa3c9f000}\";"));
    assert!(src.contains("pub const Y: u32 = 4;"));
    assert!(src.contains("pub const Y_LIMIT: u32 = 5;"));
    let d = tempfile::tempdir().unwrap();
    let bad = d.path().join("bad.xml");
    std::fs::write(&bad, md(r#"canSerializeFMUstate="true""#, "", "")).unwrap();
    let out = d.path().join("vr.rs");
    let e = codegen::generate(&bad, &out).unwrap_err();
    assert!(e.contains("requires canGetAndSetFMUstate"), "{e}");
    assert!(!out.exists());
    let clash = md(
        "",
        r#"<ScalarVariable name="a.b" valueReference="1"><Real/></ScalarVariable>
           <ScalarVariable name="a_b" valueReference="2"><Real/></ScalarVariable>"#,
        "",
    );
    assert!(
        codegen::source(&ModelDescription::parse(&clash).unwrap())
            .unwrap_err()
            .contains("both map to")
    );
}

#[test]
fn log_messages_are_escaped_for_printf_and_fmi() {
    assert_eq!(escape_message("100% #r1# ok"), "100%% ##r1## ok");
    assert_eq!(escape_message("%s%d"), "%%s%%d");
    assert_eq!(escape_message("a\0b"), "a b");
}

#[test]
fn resource_locations_are_file_uris() {
    let p = |s: &str| resource_dir_from_uri(Some(s));
    assert_eq!(
        p("file:///tmp/a%20b/resources"),
        Ok(Some(PathBuf::from("/tmp/a b/resources")))
    );
    assert_eq!(p("file:/tmp/x"), Ok(Some(PathBuf::from("/tmp/x"))));
    assert_eq!(
        p("file://localhost/tmp/x/"),
        Ok(Some(PathBuf::from("/tmp/x/")))
    );
    assert_eq!(p("/plain/path"), Ok(Some(PathBuf::from("/plain/path"))));
    assert_eq!(p(""), Ok(None));
    assert_eq!(resource_dir_from_uri(None), Ok(None));
    assert!(
        p("http://example.com/r")
            .unwrap_err()
            .contains("not a file URI")
    );
    assert!(p("::not a uri").is_err());
}

#[test]
fn vendor_annotations_are_tolerated() {
    let x = md(
        "",
        r#"<ScalarVariable name="v" valueReference="1"><Real/><Annotations><Tool name="t"><a b="c"/></Tool></Annotations></ScalarVariable>"#,
        "",
    )
    .replace(
        "<ModelVariables>",
        r#"<VendorAnnotations><Tool name="t"><x/></Tool></VendorAnnotations><ModelVariables>"#,
    );
    let m = ModelDescription::parse(&x).unwrap();
    assert_eq!(m.variables().len(), 2);
    assert!(m.variable("v").unwrap().annotations.is_some());
    assert_eq!(m.check(), Ok(()));
}
