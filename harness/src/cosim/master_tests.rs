//! Master tests on small Rust slaves with known discrete solutions.

use std::sync::{Arc, Mutex};

use fmi2::model_description::ModelDescription;

use crate::cosim::master::*;
use crate::cosim::scenario::Scenario;
use crate::cosim::ssp::Value;

const LAG_XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Lag" guid="{lag}">
  <CoSimulation modelIdentifier="Lag" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="T" valueReference="3" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="y0" valueReference="4" causality="parameter" variability="fixed"><Real start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies="4"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"#;

const GAIN_XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Gain" guid="{gain}">
  <CoSimulation modelIdentifier="Gain" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="3" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies="1"/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies="1"/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"#;

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Lag,
    Gain,
}

#[derive(Clone)]
struct Mock {
    kind: Kind,
    u: f64,
    y: f64,
    p: f64,
    y0: f64,
    t: f64,
    saved: Option<(f64, f64, f64)>,
    /// Discard any step longer than this.
    max_h: f64,
    terminate_at: Option<f64>,
    fail_at: Option<f64>,
    /// From this time on every step warns (fmi2Warning), with the time in the text when
    /// `warn_distinct`.
    warn_from: Option<f64>,
    warn_distinct: bool,
    warnings: Vec<SlaveWarning>,
    trace: Arc<Mutex<Vec<String>>>,
    name: &'static str,
}

impl Mock {
    fn new(kind: Kind, name: &'static str, trace: &Arc<Mutex<Vec<String>>>) -> Mock {
        Mock {
            kind,
            u: 0.0,
            y: 0.0,
            p: 1.0,
            y0: 0.0,
            t: 0.0,
            saved: None,
            max_h: f64::INFINITY,
            terminate_at: None,
            fail_at: None,
            warn_from: None,
            warn_distinct: false,
            warnings: Vec::new(),
            trace: trace.clone(),
            name,
        }
    }
    fn log(&self, s: String) {
        self.trace
            .lock()
            .unwrap()
            .push(format!("{}:{s}", self.name));
    }
    fn output(&self) -> f64 {
        self.y
    }
}

impl Slave for Mock {
    fn setup_experiment(
        &mut self,
        _: Option<f64>,
        start: f64,
        _: Option<f64>,
    ) -> Result<(), String> {
        self.t = start;
        Ok(())
    }
    fn enter_initialization_mode(&mut self) -> Result<(), String> {
        self.log("enter".into());
        if self.kind == Kind::Lag {
            self.y = self.y0;
        }
        Ok(())
    }
    fn exit_initialization_mode(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn set_real(&mut self, vr: &[u32], v: &[f64]) -> Result<(), String> {
        for (r, x) in vr.iter().zip(v) {
            match r {
                1 => {
                    self.u = *x;
                    if self.kind == Kind::Gain {
                        self.y = self.p * self.u;
                    }
                }
                3 => self.p = *x,
                4 => self.y0 = *x,
                _ => return Err(format!("unknown vr {r}")),
            }
        }
        Ok(())
    }
    fn get_real(&mut self, vr: &[u32], v: &mut [f64]) -> Result<(), String> {
        for (r, x) in vr.iter().zip(v.iter_mut()) {
            *x = match r {
                1 => self.u,
                2 => self.output(),
                _ => return Err(format!("unknown vr {r}")),
            };
        }
        Ok(())
    }
    fn set_integer(&mut self, _: &[u32], _: &[i32]) -> Result<(), String> {
        Err("no integers".into())
    }
    fn get_integer(&mut self, _: &[u32], _: &mut [i32]) -> Result<(), String> {
        Err("no integers".into())
    }
    fn set_boolean(&mut self, _: &[u32], _: &[bool]) -> Result<(), String> {
        Err("no booleans".into())
    }
    fn get_boolean(&mut self, _: &[u32], _: &mut [bool]) -> Result<(), String> {
        Err("no booleans".into())
    }
    fn set_string(&mut self, _: &[u32], _: &[&str]) -> Result<(), String> {
        Err("no strings".into())
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<StepStatus, String> {
        self.log(format!("step {t} {h}"));
        if (t - self.t).abs() > 1e-9 {
            return Err(format!("time mismatch: {t} vs {}", self.t));
        }
        if self.fail_at.is_some_and(|f| t >= f) {
            return Err(format!("fmi2DoStep: Error: boom at {t}"));
        }
        if let Some(te) = self.terminate_at
            && t + h > te
        {
            return Ok(StepStatus::Discard {
                terminated: true,
                last_successful_time: t,
            });
        }
        if h > self.max_h {
            return Ok(StepStatus::Discard {
                terminated: false,
                last_successful_time: t,
            });
        }
        if self.warn_from.is_some_and(|w| t >= w) {
            self.warnings.push(SlaveWarning {
                call: "fmi2DoStep",
                message: if self.warn_distinct {
                    format!("input clipped at t = {t}")
                } else {
                    "input clipped".into()
                },
            });
        }
        match self.kind {
            Kind::Lag => {
                let a = (-h / self.p).exp();
                self.y = a * self.y + (1.0 - a) * self.u;
            }
            Kind::Gain => self.y = self.p * self.u,
        }
        self.t = t + h;
        Ok(StepStatus::Ok)
    }
    fn save_state(&mut self) -> Result<(), String> {
        self.saved = Some((self.u, self.y, self.t));
        Ok(())
    }
    fn restore_state(&mut self) -> Result<(), String> {
        let (u, y, t) = self.saved.ok_or("no saved state")?;
        (self.u, self.y, self.t) = (u, y, t);
        self.log(format!("restore {t}"));
        Ok(())
    }
    fn terminate(&mut self) -> Result<(), String> {
        self.log("terminate".into());
        Ok(())
    }
    fn reset(&mut self) -> Result<(), String> {
        let (kind, name, trace) = (self.kind, self.name, self.trace.clone());
        let (max_h, term, fail) = (self.max_h, self.terminate_at, self.fail_at);
        let (warn_from, warn_distinct) = (self.warn_from, self.warn_distinct);
        *self = Mock::new(kind, name, &trace);
        (self.max_h, self.terminate_at, self.fail_at) = (max_h, term, fail);
        (self.warn_from, self.warn_distinct) = (warn_from, warn_distinct);
        self.log("reset".into());
        Ok(())
    }
    fn take_warnings(&mut self) -> Vec<SlaveWarning> {
        std::mem::take(&mut self.warnings)
    }
}

fn md(xml: &str) -> Arc<ModelDescription> {
    Arc::new(ModelDescription::parse(xml).unwrap())
}

fn unit(name: &'static str, m: Mock) -> Unit {
    let xml = if m.kind == Kind::Lag {
        LAG_XML
    } else {
        GAIN_XML
    };
    Unit {
        name: name.to_string(),
        md: md(xml),
        slave: Box::new(m),
    }
}

/// A unit whose modelDescription does not declare canHandleVariableCommunicationStepSize.
fn fixed_step_unit(name: &'static str, m: Mock) -> Unit {
    let mut u = unit(name, m);
    let xml = LAG_XML.replace(
        r#"canHandleVariableCommunicationStepSize="true""#,
        r#"canHandleVariableCommunicationStepSize="false""#,
    );
    u.md = md(&xml);
    u
}

fn trace() -> Arc<Mutex<Vec<String>>> {
    Arc::new(Mutex::new(Vec::new()))
}

/// A unit `s` of the given model description whose calls are written to `tr`.
fn recorded(xml: &str, tr: &Arc<Mutex<Vec<String>>>) -> Unit {
    Unit {
        name: "s".to_string(),
        md: md(xml),
        slave: Box::new(Recorder(tr.clone())),
    }
}

/// a.u = 1 - b.y, b.u = a.y: two unit lags in negative feedback.
fn feedback_loop(_tr: &Arc<Mutex<Vec<String>>>, a: Mock, b: Mock) -> Master {
    let mut back = Link::new("b.y", "a.u");
    back.factor = -1.0;
    back.offset = 1.0;
    Master::new(
        vec![unit("a", a), unit("b", b)],
        &[back, Link::new("a.y", "b.u")],
        &[],
        None,
    )
    .unwrap()
}

fn lag_step(y: f64, u: f64, h: f64) -> f64 {
    let a = (-h).exp();
    a * y + (1.0 - a) * u
}

#[test]
fn gauss_seidel_matches_the_hand_recursion_and_the_analytic_solution() {
    let tr = trace();
    let mut m = feedback_loop(
        &tr,
        Mock::new(Kind::Lag, "a", &tr),
        Mock::new(Kind::Lag, "b", &tr),
    );
    assert_eq!(m.order(), ["a", "b"]);
    let h = 0.01;
    let opts = Options {
        stop: 5.0,
        step: h,
        ..Default::default()
    };
    let r = m.run(&opts).unwrap();
    assert_eq!(r.table.time.len(), 501);
    // GS: a uses b(t_k), b uses the new a(t_k+1)
    let (mut ya, mut yb) = (0.0, 0.0);
    for _ in 0..500 {
        ya = lag_step(ya, 1.0 - yb, h);
        yb = lag_step(yb, ya, h);
    }
    let got_a = *r.table.column("a.y").unwrap().last().unwrap();
    let got_b = *r.table.column("b.y").unwrap().last().unwrap();
    // h = t_k+1 - t_k differs from 0.01 in the last bits
    assert!((got_a - ya).abs() < 1e-12 && (got_b - yb).abs() < 1e-12);
    // continuous: z = x - 1/2 rotates and decays: z(t) = e^-t R(t) z0, z0 = (-1/2, -1/2)
    let t: f64 = 5.0;
    let (c, s) = (t.cos(), t.sin());
    let za = (-t).exp() * (c * -0.5 - s * -0.5);
    let zb = (-t).exp() * (s * -0.5 + c * -0.5);
    assert!((got_a - (0.5 + za)).abs() < 0.01, "{got_a} vs {}", 0.5 + za);
    assert!((got_b - (0.5 + zb)).abs() < 0.01, "{got_b} vs {}", 0.5 + zb);
}

#[test]
fn jacobi_uses_the_values_at_the_start_of_the_step() {
    let tr = trace();
    let mut m = feedback_loop(
        &tr,
        Mock::new(Kind::Lag, "a", &tr),
        Mock::new(Kind::Lag, "b", &tr),
    );
    let h = 0.5;
    let opts = Options {
        stop: 3.0,
        step: h,
        algorithm: Algorithm::Jacobi,
        ..Default::default()
    };
    let r = m.run(&opts).unwrap();
    let (mut ya, mut yb) = (0.0, 0.0);
    let mut expect = vec![(0.0, 0.0)];
    for _ in 0..6 {
        (ya, yb) = (lag_step(ya, 1.0 - yb, h), lag_step(yb, ya, h));
        expect.push((ya, yb));
    }
    let a = r.table.column("a.y").unwrap();
    let b = r.table.column("b.y").unwrap();
    for (k, (ea, eb)) in expect.iter().enumerate() {
        assert_eq!((a[k], b[k]), (*ea, *eb), "k = {k}");
    }
}

#[test]
fn communication_points_are_multiplied_not_accumulated() {
    let tr = trace();
    let mut m = feedback_loop(
        &tr,
        Mock::new(Kind::Lag, "a", &tr),
        Mock::new(Kind::Lag, "b", &tr),
    );
    let opts = Options {
        start: 0.0,
        stop: 0.3,
        step: 0.1,
        ..Default::default()
    };
    let r = m.run(&opts).unwrap();
    let expect: Vec<f64> = (0..4).map(|k| k as f64 * 0.1).collect();
    assert_eq!(r.table.time, expect);
    // a final partial step reaches stop when the units accept variable steps
    let opts = Options {
        stop: 0.25,
        step: 0.1,
        ..Default::default()
    };
    let r = m.run(&opts).unwrap();
    assert_eq!(r.table.time.len(), 4);
    assert_eq!(*r.table.time.last().unwrap(), 0.25);
}

#[test]
fn feedthrough_unit_steps_first_and_initialization_follows_dependencies() {
    let tr = trace();
    let mut lag = Mock::new(Kind::Lag, "lag", &tr);
    lag.y0 = 0.0;
    let gain = Mock::new(Kind::Gain, "ctl", &tr);
    // ctl.u = 1 - lag.y; lag.u = ctl.y
    let mut err = Link::new("lag.y", "ctl.u");
    err.factor = -1.0;
    err.offset = 1.0;
    let mut m = Master::new(
        vec![unit("lag", lag), unit("ctl", gain)],
        &[err, Link::new("ctl.y", "lag.u")],
        &[],
        None,
    )
    .unwrap();
    assert_eq!(m.order(), ["ctl", "lag"]);
    m.set("lag.y0", Value::Real(0.25)).unwrap();
    m.set_text("ctl.k", "2").unwrap();
    let h = 0.1;
    let r = m
        .run(&Options {
            stop: 1.0,
            step: h,
            ..Default::default()
        })
        .unwrap();
    // at t0 the gain output follows the lag's initial value: 2 (1 - 0.25)
    assert_eq!(r.table.column("ctl.y").unwrap()[0], 1.5);
    assert_eq!(r.table.column("lag.y").unwrap()[0], 0.25);
    // controller first: u_k = k (1 - y_k) acts during [t_k, t_k+1) with no delay
    let mut y: f64 = 0.25;
    for _ in 0..10 {
        let u = 2.0 * (1.0 - y);
        y = lag_step(y, u, h);
    }
    assert_eq!(*r.table.column("lag.y").unwrap().last().unwrap(), y);
    let steps: Vec<String> = tr
        .lock()
        .unwrap()
        .iter()
        .filter(|s| s.contains("step 0 "))
        .cloned()
        .collect();
    assert_eq!(steps, ["ctl:step 0 0.1", "lag:step 0 0.1"]);
}

#[test]
fn algebraic_loop_is_refused() {
    let tr = trace();
    let e = Master::new(
        vec![
            unit("g1", Mock::new(Kind::Gain, "g1", &tr)),
            unit("g2", Mock::new(Kind::Gain, "g2", &tr)),
        ],
        &[Link::new("g1.y", "g2.u"), Link::new("g2.y", "g1.u")],
        &[],
        None,
    )
    .err()
    .unwrap();
    assert!(matches!(e, MasterError::AlgebraicLoop(_)), "{e}");
    assert!(e.to_string().contains("g1"), "{e}");
}

#[test]
fn discard_is_retried_on_halves_from_the_saved_state() {
    let tr = trace();
    let mut a = Mock::new(Kind::Lag, "a", &tr);
    a.max_h = 0.3;
    let mut m = feedback_loop(&tr, a, Mock::new(Kind::Lag, "b", &tr));
    let r = m
        .run(&Options {
            stop: 2.0,
            step: 1.0,
            ..Default::default()
        })
        .unwrap();
    assert_eq!(r.table.time, [0.0, 1.0, 2.0]);
    // four quarter steps per macro step, GS in each
    let (mut ya, mut yb) = (0.0, 0.0);
    for _ in 0..8 {
        ya = lag_step(ya, 1.0 - yb, 0.25);
        yb = lag_step(yb, ya, 0.25);
    }
    assert!((r.table.column("a.y").unwrap()[2] - ya).abs() < 1e-15);
    assert!((r.table.column("b.y").unwrap()[2] - yb).abs() < 1e-15);
    let t = tr.lock().unwrap();
    assert!(t.iter().any(|s| s == "a:restore 0"));
    assert!(t.iter().any(|s| s == "b:step 0.75 0.25"));
}

#[test]
fn discard_below_the_minimum_step_is_an_error() {
    let tr = trace();
    let mut a = Mock::new(Kind::Lag, "a", &tr);
    a.max_h = 0.3;
    let mut m = feedback_loop(&tr, a, Mock::new(Kind::Lag, "b", &tr));
    let e = m
        .run(&Options {
            stop: 1.0,
            step: 1.0,
            min_step: 0.4,
            ..Default::default()
        })
        .unwrap_err();
    assert!(matches!(e, MasterError::Discard { .. }), "{e}");
    assert!(e.to_string().contains("`a`"), "{e}");
}

#[test]
fn terminated_discard_ends_the_run_early_and_keeps_results() {
    let tr = trace();
    let mut b = Mock::new(Kind::Lag, "b", &tr);
    b.terminate_at = Some(0.35);
    let mut m = feedback_loop(&tr, Mock::new(Kind::Lag, "a", &tr), b);
    let r = m
        .run(&Options {
            stop: 1.0,
            step: 0.1,
            ..Default::default()
        })
        .unwrap();
    assert_eq!(r.table.time.len(), 4);
    let (who, t) = r.terminated_early.unwrap();
    assert_eq!(who, "b");
    assert!((t - 0.3).abs() < 1e-12);
}

#[test]
fn fmu_error_names_unit_time_and_message() {
    let tr = trace();
    let mut b = Mock::new(Kind::Lag, "b", &tr);
    b.fail_at = Some(0.5);
    let mut m = feedback_loop(&tr, Mock::new(Kind::Lag, "a", &tr), b);
    let e = m
        .run(&Options {
            stop: 1.0,
            step: 0.25,
            ..Default::default()
        })
        .unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("`b`") && s.contains("t = 0.5") && s.contains("boom"),
        "{s}"
    );
    // never Terminate after an error
    assert!(!tr.lock().unwrap().iter().any(|s| s == "b:terminate"));
}

#[test]
fn configuration_errors_name_the_culprit() {
    let tr = trace();
    let mk = |links: &[Link]| {
        Master::new(
            vec![
                unit("a", Mock::new(Kind::Lag, "a", &tr)),
                unit("b", Mock::new(Kind::Lag, "b", &tr)),
            ],
            links,
            &[],
            None,
        )
        .err()
        .unwrap()
        .to_string()
    };
    let e = mk(&[Link::new("a.nope", "b.u")]);
    assert!(e.contains("no variable `nope`"), "{e}");
    let e = mk(&[Link::new("c.y", "b.u")]);
    assert!(e.contains("no unit named `c`"), "{e}");
    let e = mk(&[Link::new("a.u", "b.u")]);
    assert!(e.contains("not an output"), "{e}");
    let e = mk(&[Link::new("a.y", "b.y")]);
    assert!(e.contains("not an input"), "{e}");
    let e = mk(&[Link::new("a.y", "b.u"), Link::new("b.y", "b.u")]);
    assert!(e.contains("driven twice"), "{e}");
    let mut m = feedback_loop(
        &tr,
        Mock::new(Kind::Lag, "a", &tr),
        Mock::new(Kind::Lag, "b", &tr),
    );
    assert!(m.set("a.y", Value::Real(1.0)).is_err());
    assert!(
        m.set_text("a.T", "fast")
            .unwrap_err()
            .to_string()
            .contains("fast")
    );
}

#[test]
fn scenario_drives_inputs_like_fmpy_and_unknown_columns_fail() {
    let tr = trace();
    let sc = Scenario::parse("time,u\n0,0\n1,0\n1,1\n3,1\n").unwrap();
    let routes = [InputRoute {
        column: "u".into(),
        to: crate::cosim::ssp::Endpoint::parse("u"),
        factor: 1.0,
        offset: 0.0,
    }];
    let mut m = Master::new(
        vec![unit("lag", Mock::new(Kind::Lag, "lag", &tr))],
        &[],
        &routes,
        Some(sc.clone()),
    )
    .unwrap();
    assert_eq!(m.recorded_names(), ["y"]);
    let r = m
        .run(&Options {
            stop: 3.0,
            step: 0.5,
            ..Default::default()
        })
        .unwrap();
    // the step at t = 1 is seen from the step starting at 1 (value after the event)
    let y = r.table.column("y").unwrap();
    assert_eq!(y[2], 0.0);
    assert_eq!(y[3], lag_step(0.0, 1.0, 0.5));
    let bad = Scenario::parse("time,u,w\n0,0,0\n").unwrap();
    let e = Master::new(
        vec![unit("lag", Mock::new(Kind::Lag, "lag", &tr))],
        &[],
        &routes,
        Some(bad),
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("`w`"), "{e}");
}

#[test]
fn a_second_run_resets_and_repeats_bit_for_bit() {
    let tr = trace();
    let mut m = feedback_loop(
        &tr,
        Mock::new(Kind::Lag, "a", &tr),
        Mock::new(Kind::Lag, "b", &tr),
    );
    let opts = Options {
        stop: 2.0,
        step: 0.1,
        ..Default::default()
    };
    let r1 = m.run(&opts).unwrap();
    let r2 = m.run(&opts).unwrap();
    assert_eq!(r1.table, r2.table);
    assert!(tr.lock().unwrap().iter().any(|s| s == "a:reset"));
    let csv = r1.table.to_csv();
    assert!(
        csv.starts_with("\"time\",\"a.y\",\"b.y\"\n0.0,0.0,0.0\n"),
        "{csv}"
    );
}

#[test]
fn a_non_finite_output_stops_the_run() {
    let tr = trace();
    let mut m = Master::new(
        vec![unit("lag", Mock::new(Kind::Lag, "lag", &tr))],
        &[],
        &[InputRoute {
            column: "u".into(),
            to: crate::cosim::ssp::Endpoint::parse("u"),
            factor: 1.0,
            offset: 0.0,
        }],
        // an infinite input gives an infinite output after the first step
        Some(Scenario::new(
            vec!["u".into()],
            vec![0.0, 1.0],
            vec![vec![f64::INFINITY, f64::INFINITY]],
        )),
    )
    .unwrap();
    let e = m
        .run(&Options {
            stop: 1.0,
            step: 0.5,
            ..Default::default()
        })
        .unwrap_err();
    let s = e.to_string();
    assert!(
        s.contains("`lag`") && s.contains("t = 0.5") && s.contains("`y` is inf"),
        "{s}"
    );
}

/// A slave that records every set call as "type vr value".
struct Recorder(Arc<Mutex<Vec<String>>>);

impl Recorder {
    fn note<T: std::fmt::Display>(&self, ty: &str, vr: &[u32], v: &[T]) -> Result<(), String> {
        let mut seen = self.0.lock().unwrap();
        seen.extend(vr.iter().zip(v).map(|(r, x)| format!("{ty} {r} {x}")));
        Ok(())
    }
}

impl Slave for Recorder {
    fn setup_experiment(&mut self, _: Option<f64>, _: f64, _: Option<f64>) -> Result<(), String> {
        Ok(())
    }
    fn enter_initialization_mode(&mut self) -> Result<(), String> {
        self.0.lock().unwrap().push("enter".into());
        Ok(())
    }
    fn exit_initialization_mode(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn set_real(&mut self, vr: &[u32], v: &[f64]) -> Result<(), String> {
        self.note("Real", vr, v)
    }
    fn get_real(&mut self, _: &[u32], v: &mut [f64]) -> Result<(), String> {
        v.fill(0.0);
        Ok(())
    }
    fn set_integer(&mut self, vr: &[u32], v: &[i32]) -> Result<(), String> {
        self.note("Integer", vr, v)
    }
    fn get_integer(&mut self, _: &[u32], v: &mut [i32]) -> Result<(), String> {
        v.fill(0);
        Ok(())
    }
    fn set_boolean(&mut self, vr: &[u32], v: &[bool]) -> Result<(), String> {
        self.note("Boolean", vr, v)
    }
    fn get_boolean(&mut self, _: &[u32], v: &mut [bool]) -> Result<(), String> {
        v.fill(false);
        Ok(())
    }
    fn set_string(&mut self, vr: &[u32], v: &[&str]) -> Result<(), String> {
        self.note("String", vr, v)
    }
    fn do_step(&mut self, _: f64, _: f64) -> Result<StepStatus, String> {
        Ok(StepStatus::Ok)
    }
    fn save_state(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn restore_state(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn terminate(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn reset(&mut self) -> Result<(), String> {
        Ok(())
    }
}

/// Value references are unique per base type only (the controller FMU has a Real, an Integer,
/// a Boolean and a String at value reference 1): settings of different types must all apply.
#[test]
fn settings_of_different_types_sharing_a_value_reference_all_apply() {
    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Shared" guid="{shared}">
  <CoSimulation modelIdentifier="Shared"/>
  <ModelVariables>
    <ScalarVariable name="k" valueReference="1" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="1" causality="parameter" variability="fixed"><Integer start="1"/></ScalarVariable>
    <ScalarVariable name="flag" valueReference="1" causality="parameter" variability="fixed"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="file" valueReference="1" causality="parameter" variability="fixed"><String start=""/></ScalarVariable>
    <ScalarVariable name="y" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="5" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="5" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"#;
    let tr = trace();
    let u = recorded(XML, &tr);
    let mut m = Master::new(vec![u], &[], &[], None).unwrap();
    m.set("s.file", Value::String("memory.bin".into())).unwrap();
    m.set("s.flag", Value::Boolean(false)).unwrap();
    m.set("s.n", Value::Integer(3)).unwrap();
    m.set("s.k", Value::Real(2.5)).unwrap();
    // A second setting of the same variable replaces the first.
    m.set("s.k", Value::Real(4.0)).unwrap();
    let opts = Options {
        stop: 1.0,
        step: 1.0,
        ..Default::default()
    };
    m.run(&opts).unwrap();
    let seen = tr.lock().unwrap().clone();
    for want in [
        "String 1 memory.bin",
        "Boolean 1 false",
        "Integer 1 3",
        "Real 1 4",
    ] {
        assert!(
            seen.iter().any(|s| s == want),
            "{want} not applied: {seen:?}"
        );
    }
    assert!(!seen.iter().any(|s| s == "Real 1 2.5"), "{seen:?}");
}

/// Only inputs and tunable parameters may follow a scenario (FMI 2.0 allows nothing else to be
/// set during stepping); Integer inputs take the nearest integer, as a CSV holds reals.
#[test]
fn scenarios_drive_inputs_and_tunable_parameters_only() {
    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Routes" guid="{routes}">
  <CoSimulation modelIdentifier="Routes"/>
  <ModelVariables>
    <ScalarVariable name="n" valueReference="1" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="2" causality="parameter" variability="tunable"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="z" valueReference="3" causality="local" variability="tunable" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="4" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="4" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="4" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"#;
    let route = |c: &str| InputRoute {
        column: c.into(),
        to: crate::cosim::ssp::Endpoint::parse(c),
        factor: 1.0,
        offset: 0.0,
    };
    let tr = trace();
    let sc = Scenario::parse("time,n,k\n0,2.9999999,3\n1,2.9999999,3\n").unwrap();
    let mut m = Master::new(
        vec![recorded(XML, &tr)],
        &[],
        &[route("n"), route("k")],
        Some(sc),
    )
    .unwrap();
    m.run(&Options {
        stop: 1.0,
        step: 1.0,
        ..Default::default()
    })
    .unwrap();
    let seen = tr.lock().unwrap().clone();
    assert!(seen.iter().any(|s| s == "Integer 1 3"), "{seen:?}");
    assert!(seen.iter().any(|s| s == "Real 2 3"), "{seen:?}");
    let sc = Scenario::parse("time,z\n0,1\n1,1\n").unwrap();
    let e = Master::new(vec![recorded(XML, &trace())], &[], &[route("z")], Some(sc))
        .err()
        .expect("a tunable local is refused");
    assert!(e.to_string().contains("`z` is not an input"), "{e}");
}

/// FMI 2.0 (state machine of 4.2.4): in Instantiated only variables with initial exact or
/// approx may be set; inputs (which have no initial) only from Initialization Mode on.
#[test]
fn inputs_are_set_in_initialization_mode_and_parameters_before() {
    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Ins" guid="{ins}">
  <CoSimulation modelIdentifier="Ins"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="w" valueReference="2" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="3" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="4" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="4" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="4" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"#;
    let tr = trace();
    let u = recorded(XML, &tr);
    let route = InputRoute {
        column: "u".into(),
        to: crate::cosim::ssp::Endpoint::parse("u"),
        factor: 1.0,
        offset: 0.0,
    };
    let sc = Scenario::parse("time,u\n0,5\n1,5\n").unwrap();
    let mut m = Master::new(vec![u], &[], &[route], Some(sc)).unwrap();
    m.set("s.k", Value::Real(2.0)).unwrap();
    m.set("s.w", Value::Real(7.0)).unwrap();
    m.run(&Options {
        stop: 1.0,
        step: 1.0,
        ..Default::default()
    })
    .unwrap();
    let seen = tr.lock().unwrap().clone();
    let at = |s: &str| {
        seen.iter()
            .position(|x| x == s)
            .unwrap_or_else(|| panic!("{s}: {seen:?}"))
    };
    let enter = at("enter");
    assert!(at("Real 3 2") < enter, "parameter before: {seen:?}");
    let inputs: Vec<usize> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.starts_with("Real 1 ") || s.starts_with("Real 2 "))
        .map(|(i, _)| i)
        .collect();
    assert!(
        !inputs.is_empty() && inputs.iter().all(|&i| i > enter),
        "{seen:?}"
    );
    // the --set start value of the undriven input and the scenario's value both arrive
    assert!(at("Real 2 7") > enter && at("Real 1 5") > enter);
}

#[test]
fn a_last_partial_step_is_taken_when_every_unit_accepts_variable_steps() {
    let tr = trace();
    let mut m = feedback_loop(
        &tr,
        Mock::new(Kind::Lag, "a", &tr),
        Mock::new(Kind::Lag, "b", &tr),
    );
    let r = m
        .run(&Options {
            stop: 0.25,
            step: 0.1,
            ..Default::default()
        })
        .unwrap();
    assert_eq!(r.table.time, [0.0, 0.1, 0.2, 0.25]);
    let steps: Vec<String> = tr
        .lock()
        .unwrap()
        .iter()
        .filter(|s| s.starts_with("a:step"))
        .cloned()
        .collect();
    assert_eq!(steps.len(), 3);
    assert_eq!(steps[2], format!("a:step 0.2 {}", 0.25 - 0.2));
}

#[test]
fn a_last_partial_step_a_unit_cannot_take_is_refused_before_anything_runs() {
    let tr = trace();
    let mut back = Link::new("b.y", "a.u");
    back.factor = -1.0;
    back.offset = 1.0;
    let mut m = Master::new(
        vec![
            unit("a", Mock::new(Kind::Lag, "a", &tr)),
            fixed_step_unit("b", Mock::new(Kind::Lag, "b", &tr)),
        ],
        &[back, Link::new("a.y", "b.u")],
        &[],
        None,
    )
    .unwrap();
    let e = m
        .run(&Options {
            stop: 0.25,
            step: 0.1,
            ..Default::default()
        })
        .unwrap_err();
    let s = e.to_string();
    assert!(matches!(e, MasterError::Config(_)), "{s}");
    assert!(
        s.contains("`b`")
            && !s.contains("`a`")
            && s.contains("canHandleVariableCommunicationStepSize")
            && s.contains("0.05 s")
            && s.contains("0.1 s")
            && s.contains("stop at 0.2 s or 0.3 s"),
        "{s}"
    );
    assert!(
        tr.lock().unwrap().is_empty(),
        "no FMU call: {:?}",
        tr.lock().unwrap()
    );
    // a whole number of steps still runs
    let r = m
        .run(&Options {
            stop: 0.3,
            step: 0.1,
            ..Default::default()
        })
        .unwrap();
    assert_eq!(r.table.time.len(), 4);
}

#[test]
fn warnings_reach_the_result_once_each_with_their_count() {
    let tr = trace();
    let mut a = Mock::new(Kind::Lag, "a", &tr);
    a.warn_from = Some(0.5);
    let mut m = feedback_loop(&tr, a, Mock::new(Kind::Lag, "b", &tr));
    let opts = Options {
        stop: 1.0,
        step: 0.1,
        print_warnings: false,
        ..Default::default()
    };
    let r = m.run(&opts).unwrap();
    assert_eq!(
        r.warnings,
        [Warning {
            unit: "a".into(),
            time: 0.5,
            call: "fmi2DoStep",
            message: "input clipped".into(),
            count: 5,
        }]
    );
    // per run: a second run starts counting again
    assert_eq!(m.run(&opts).unwrap().warnings[0].count, 5);
}

#[test]
fn warnings_on_stderr_are_rate_limited_and_all_are_kept() {
    let mut w = Warnings::new(vec!["plant".into(), "controller".into()], true);
    let mut lines = Vec::new();
    for k in 0..1200 {
        let sw = SlaveWarning {
            call: "fmi2DoStep",
            message: format!("zone vanished at step {k}"),
        };
        lines.extend(w.note(0, k as f64, sw));
        let same = SlaveWarning {
            call: "fmi2GetReal",
            message: "same every step".into(),
        };
        lines.extend(w.note(1, k as f64, same));
    }
    lines.extend(w.summary());
    assert!(lines.len() <= 10, "{lines:#?}");
    assert!(lines[0].starts_with("warning: `plant` at t = 0 s (fmi2DoStep): zone vanished"));
    assert!(lines.iter().any(|l| l.contains("not shown")));
    assert!(
        lines
            .iter()
            .any(|l| l.contains("`plant` warned 1200 times"))
    );
    assert!(
        lines
            .iter()
            .any(|l| l.contains("`controller` warned 1200 times in this run (1 distinct"))
    );
    let kept = w.into_list();
    assert_eq!(kept.iter().filter(|k| k.unit == "controller").count(), 1);
    assert_eq!(
        kept.iter().find(|k| k.unit == "controller").unwrap().count,
        1200
    );
    assert_eq!(kept.iter().filter(|k| k.unit == "plant").count(), 1000);
}

/// A unit past its limit of kept warnings neither crowds out another unit's nor has its own
/// repeats counted as new ones.
#[test]
fn a_flood_of_warnings_from_one_unit_leaves_the_others_and_repeats_intact() {
    let mut w = Warnings::new(vec!["plant".into(), "controller".into()], true);
    let mut lines = Vec::new();
    for k in 0..1100 {
        let sw = SlaveWarning {
            call: "fmi2DoStep",
            message: format!("new text {k}"),
        };
        lines.extend(w.note(0, k as f64, sw));
    }
    for k in 0..50 {
        for (ui, text) in [(0, "new text 1050"), (1, "controller says")] {
            let sw = SlaveWarning {
                call: "fmi2DoStep",
                message: text.into(),
            };
            lines.extend(w.note(ui, k as f64, sw));
        }
    }
    lines.extend(w.summary());
    let said = |s: &str| lines.iter().filter(|l| l.contains(s)).count();
    assert_eq!(said("controller says"), 1, "{lines:#?}");
    assert!(said("(1 distinct") == 1, "{lines:#?}");
    assert!(
        said("`plant` warned 1150 times in this run (1100 distinct") == 1,
        "{lines:#?}"
    );
    let kept = w.into_list();
    let c = kept.iter().find(|k| k.unit == "controller").expect("kept");
    assert_eq!(c.count, 50);
}

fn packaged(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../target/fmu/{name}.fmu"))
}

/// A call that returns fmi2Warning (FirstOrderLag's SetDebugLogging of an undeclared category)
/// is a warning of the slave, with the FMU's message.
#[test]
fn a_call_returning_fmi2_warning_is_a_slave_warning() {
    let fmu = fmi2::import::Fmu::open(packaged("FirstOrderLag")).unwrap();
    let mut inst = fmu.instantiate("lag", false).unwrap();
    inst.set_debug_logging(true, &["noSuchCategory", "logStatusWarning"])
        .unwrap();
    let mut s = crate::cosim::system::FmuSlave::new(inst);
    let w = s.take_warnings();
    assert_eq!(w.len(), 1, "{w:?}");
    assert_eq!(w[0].call, "fmi2SetDebugLogging");
    assert!(w[0].message.contains("noSuchCategory"), "{}", w[0].message);
    assert!(s.take_warnings().is_empty(), "taken once");
}

/// A slave whose outputs count the steps: an Integer `n` (0, 1, 2, ...), a Boolean `odd`
/// (n odd) and a Real `half` (n / 2).
struct Counter(i32);

impl Slave for Counter {
    fn setup_experiment(&mut self, _: Option<f64>, _: f64, _: Option<f64>) -> Result<(), String> {
        Ok(())
    }
    fn enter_initialization_mode(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn exit_initialization_mode(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn set_real(&mut self, _: &[u32], _: &[f64]) -> Result<(), String> {
        Ok(())
    }
    fn get_real(&mut self, _: &[u32], v: &mut [f64]) -> Result<(), String> {
        v.fill(self.0 as f64 / 2.0);
        Ok(())
    }
    fn set_integer(&mut self, _: &[u32], _: &[i32]) -> Result<(), String> {
        Ok(())
    }
    fn get_integer(&mut self, _: &[u32], v: &mut [i32]) -> Result<(), String> {
        v.fill(self.0 - 1);
        Ok(())
    }
    fn set_boolean(&mut self, _: &[u32], _: &[bool]) -> Result<(), String> {
        Ok(())
    }
    fn get_boolean(&mut self, _: &[u32], v: &mut [bool]) -> Result<(), String> {
        v.fill(self.0 % 2 == 1);
        Ok(())
    }
    fn set_string(&mut self, _: &[u32], _: &[&str]) -> Result<(), String> {
        Ok(())
    }
    fn do_step(&mut self, _: f64, _: f64) -> Result<StepStatus, String> {
        self.0 += 1;
        Ok(StepStatus::Ok)
    }
    fn save_state(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn restore_state(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn terminate(&mut self) -> Result<(), String> {
        Ok(())
    }
    fn reset(&mut self) -> Result<(), String> {
        Ok(())
    }
}

/// fmpy 0.3.32's `write_csv` writes `str()` of each NumPy value: an int32 as `1`, a bool as
/// `True`/`False` (its output for these values, checked with fmpy: `0.0,1,True`); the file
/// and the in-memory table say the same.
#[test]
fn integer_and_boolean_outputs_are_written_as_fmpy_writes_them() {
    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Counter" guid="{counter}">
  <CoSimulation modelIdentifier="Counter" canHandleVariableCommunicationStepSize="true"/>
  <TypeDefinitions>
    <SimpleType name="Mode"><Enumeration><Item name="a" value="-1"/><Item name="b" value="0"/><Item name="c" value="1"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <ModelVariables>
    <ScalarVariable name="n" valueReference="1" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="odd" valueReference="1" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
    <ScalarVariable name="half" valueReference="1" causality="output" variability="discrete" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="2" causality="output" variability="discrete" initial="calculated"><Enumeration declaredType="Mode"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="1" dependencies=""/><Unknown index="2" dependencies=""/><Unknown index="3" dependencies=""/><Unknown index="4" dependencies=""/></Outputs>
  </ModelStructure>
</fmiModelDescription>"#;
    let unit = || Unit {
        name: "c".into(),
        md: md(XML),
        slave: Box::new(Counter(0)),
    };
    let opts = Options {
        stop: 2.0,
        step: 1.0,
        ..Default::default()
    };
    let want = "\"time\",\"n\",\"odd\",\"half\",\"mode\"\n\
                0.0,-1,False,0.0,-1\n\
                1.0,0,True,0.5,0\n\
                2.0,1,False,1.0,1\n";
    let r = Master::new(vec![unit()], &[], &[], None)
        .unwrap()
        .run(&opts)
        .unwrap();
    assert_eq!(r.table.to_csv(), want);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("out.csv");
    let mut m = Master::new(vec![unit()], &[], &[], None).unwrap();
    let mut csv = CsvStream::create(&p, m.recorded_names(), m.recorded_types()).unwrap();
    m.run_into(&opts, &mut csv).unwrap();
    csv.commit().unwrap();
    assert_eq!(std::fs::read_to_string(&p).unwrap(), want);
}

/// A Boolean input's column takes true/false in any case besides 1/0, and nothing else; the
/// words are refused for a Real or Integer input. Each refusal names the column and the row.
#[test]
fn a_boolean_input_takes_true_and_false_and_other_inputs_refuse_them() {
    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Flags" guid="{flags}">
  <CoSimulation modelIdentifier="Flags"/>
  <ModelVariables>
    <ScalarVariable name="on" valueReference="1" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="2" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="3" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="4" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="4" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="4" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>"#;
    let route = |c: &str| InputRoute {
        column: c.into(),
        to: crate::cosim::ssp::Endpoint::parse(c),
        factor: 1.0,
        offset: 0.0,
    };
    let master = |text: &str, tr: &Arc<Mutex<Vec<String>>>| {
        let sc = Scenario::parse(text).unwrap();
        let routes: Vec<InputRoute> = sc.names.iter().map(|n| route(n)).collect();
        Master::new(vec![recorded(XML, tr)], &[], &routes, Some(sc))
    };
    let tr = trace();
    let mut m = master("time,on\n0,TRUE\n1,true\n1,False\n2,0\n3,1\n", &tr).unwrap();
    m.run(&Options {
        stop: 4.0,
        step: 1.0,
        ..Default::default()
    })
    .unwrap();
    let seen: Vec<String> = tr
        .lock()
        .unwrap()
        .iter()
        .filter(|s| s.starts_with("Boolean 1 "))
        .cloned()
        .collect();
    // twice in the initialization (t = 0), then before the steps at t = 0, 1 (the value after
    // the event), 2 and 3
    let (t, f) = ("Boolean 1 true", "Boolean 1 false");
    assert_eq!(seen, [t, t, t, f, f, t]);
    for (text, needle) in [
        (
            "time,on\n0,1\n1,2\n",
            "row 3, column `on`: `2` is not a boolean (true, false, 1 or 0)",
        ),
        (
            "time,on\n0,0.5\n",
            "row 2, column `on`: `0.5` is not a boolean",
        ),
        (
            "time,u\n0,0\n1,true\n",
            "row 3, column `u`: `true` is not a finite number (true and false are for Boolean \
             inputs, and `u` drives a Real input)",
        ),
        (
            "time,n\n0,FALSE\n",
            "row 2, column `n`: `FALSE` is not a finite number (true and false are for Boolean \
             inputs, and `n` drives an Integer input)",
        ),
    ] {
        let e = master(text, &trace()).err().expect(text).to_string();
        assert!(e.contains(needle), "{text:?}: {e}");
    }
    // nor in a scenario that replaces the first
    let mut m = master("time,u\n0,0\n", &trace()).unwrap();
    let e = m
        .set_scenario(Scenario::parse("time,u\n0,True\n").unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("row 2, column `u`: `True` is not a finite number"),
        "{e}"
    );
    // anything else is no number or boolean when read
    let e = Scenario::parse("time,on\n0,yes\n").unwrap_err().to_string();
    assert!(e.contains("row 2, column `on`: `yes`"), "{e}");
}
