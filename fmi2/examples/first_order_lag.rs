//! A first-order lag `dy/dt = (k*u - y)/T` as an FMI 2.0 co-simulation FMU: the fmi2 crate's
//! end-to-end test model. It is stepped with the exact solution for a held input,
//! `y(t+h) = k*u + (y - k*u)*exp(-h/T)`, so results can be checked against the analytic answer.

use fmi2::{InstanceContext, Level, Log, Model, StepOutcome};
use serde::{Deserialize, Serialize};

// Value references, as in tests/data/FirstOrderLag.xml.
const VR_U: u32 = 1;
const VR_K: u32 = 2;
const VR_T: u32 = 3;
const VR_Y: u32 = 4;
const VR_Y_LIMIT: u32 = 5;
const VR_FAULT_TIME: u32 = 6;
const VR_STEPS: u32 = 0;
const VR_FAULT: u32 = 1;
const VR_HOLD: u32 = 0;
const VR_LABEL: u32 = 0;

#[derive(Clone, Serialize, Deserialize)]
struct FirstOrderLag {
    u: f64,
    k: f64,
    t_const: f64,
    y: f64,
    y_limit: f64,
    fault_time: f64,
    steps: i32,
    fault: i32,
    hold: bool,
    label: String,
}

impl Model for FirstOrderLag {
    const MODEL_DESCRIPTION: &'static str = include_str!("../tests/data/FirstOrderLag.xml");
    // Bump when the serde fields of the struct (or of anything it holds) change.
    const STATE_LAYOUT_VERSION: u32 = 1;

    fn instantiate(_ctx: &InstanceContext) -> Result<Self, String> {
        Ok(FirstOrderLag {
            u: 1.0,
            k: 2.0,
            t_const: 0.5,
            y: 0.0,
            y_limit: 1e6,
            fault_time: 0.0,
            steps: 0,
            fault: 0,
            hold: false,
            label: "lag".into(),
        })
    }

    fn exit_initialization_mode(&mut self, log: &mut dyn Log) -> Result<(), String> {
        // The '%' and '#' here test the runtime's printf/FMI escaping end to end.
        log.log(
            Level::Info,
            "logEvents",
            &format!(
                "initialized {} #1: y = {} (100% of start)",
                self.label, self.y
            ),
        );
        Ok(())
    }

    fn get_real(&mut self, vr: u32) -> Result<f64, String> {
        match vr {
            VR_U => Ok(self.u),
            VR_K => Ok(self.k),
            VR_T => Ok(self.t_const),
            VR_Y => Ok(self.y),
            VR_Y_LIMIT => Ok(self.y_limit),
            VR_FAULT_TIME => Ok(self.fault_time),
            _ => Err(format!("no Real variable {vr}")),
        }
    }

    fn set_real(&mut self, vr: u32, value: f64) -> Result<(), String> {
        match vr {
            VR_U => self.u = value,
            VR_K => self.k = value,
            VR_T if value > 0.0 => self.t_const = value,
            VR_T => return Err(format!("T = {value} s: the time constant must be > 0")),
            VR_Y => self.y = value,
            VR_Y_LIMIT => self.y_limit = value,
            VR_FAULT_TIME => self.fault_time = value,
            _ => return Err(format!("no Real variable {vr}")),
        }
        Ok(())
    }

    fn get_integer(&mut self, vr: u32) -> Result<i32, String> {
        match vr {
            VR_STEPS => Ok(self.steps),
            VR_FAULT => Ok(self.fault),
            _ => Err(format!("no Integer variable {vr}")),
        }
    }

    fn set_integer(&mut self, vr: u32, value: i32) -> Result<(), String> {
        match vr {
            VR_FAULT => self.fault = value,
            _ => return Err(format!("Integer variable {vr} cannot be set")),
        }
        Ok(())
    }

    fn get_boolean(&mut self, vr: u32) -> Result<bool, String> {
        match vr {
            VR_HOLD => Ok(self.hold),
            _ => Err(format!("no Boolean variable {vr}")),
        }
    }

    fn set_boolean(&mut self, vr: u32, value: bool) -> Result<(), String> {
        match vr {
            VR_HOLD => self.hold = value,
            _ => return Err(format!("no Boolean variable {vr}")),
        }
        Ok(())
    }

    fn get_string(&mut self, vr: u32) -> Result<String, String> {
        match vr {
            VR_LABEL => Ok(self.label.clone()),
            _ => Err(format!("no String variable {vr}")),
        }
    }

    fn set_string(&mut self, vr: u32, value: &str) -> Result<(), String> {
        match vr {
            VR_LABEL => self.label = value.to_string(),
            _ => return Err(format!("no String variable {vr}")),
        }
        Ok(())
    }

    fn do_step(&mut self, t: f64, h: f64, log: &mut dyn Log) -> StepOutcome {
        // Fault injection for the runtime's and the masters' tests, from fault_time on.
        let fault = if t >= self.fault_time { self.fault } else { 0 };
        match fault {
            1 => panic!("fault injection requested at t = {t}"),
            3 => log.log(
                Level::Warning,
                "logStatusWarning",
                "fault injection: a warning, the step is computed",
            ),
            4 => {
                return StepOutcome::Discard {
                    reason: "fault injection: discard".into(),
                    last_successful_time: t,
                };
            }
            5 => return StepOutcome::Error(format!("fault injection: error at t = {t}")),
            6 => return StepOutcome::Fatal(format!("fault injection: fatal at t = {t}")),
            _ => {}
        }
        if !self.hold {
            let target = self.k * self.u;
            // expm1 keeps full precision for h << T.
            let y = self.y + (target - self.y) * -(-h / self.t_const).exp_m1();
            if y.abs() > self.y_limit {
                return StepOutcome::Discard {
                    reason: format!("|y| = {} would exceed y_limit = {}", y.abs(), self.y_limit),
                    last_successful_time: t,
                };
            }
            // Fault 2: a NaN output, which the runtime must refuse at fmi2GetReal.
            self.y = if fault == 2 { f64::NAN } else { y };
        }
        self.steps += 1;
        // A per-thread buffer with a destructor, as real models keep for scratch space: it makes
        // the importer's tests cover threads that outlive the loaded library. Bounded, as
        // scratch space is: the harness's long-run test measures that memory stays flat.
        STEP_TRACE.with(|trace| {
            let mut trace = trace.borrow_mut();
            if trace.len() == 1024 {
                trace.clear();
            }
            trace.push(t);
        });
        StepOutcome::Ok
    }
}

fmi2::export_fmu!(FirstOrderLag);

thread_local! {
    static STEP_TRACE: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}
