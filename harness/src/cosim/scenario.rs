//! Input scenarios in fmpy's input-file format.
//!
//! A CSV with a `time` column first and one column per input, named after the input. Between
//! rows a Real input is interpolated linearly; two rows at the same time make a step. The
//! lookup reproduces fmpy 0.3.32's `Input.interpolate` (`fmpy/simulation.py`) branch by branch,
//! including its `math.isclose` (relative 1e-9) and its choice of the value after an event in
//! co-simulation, so a scenario gives the same inputs under our master and under fmpy.
//! Discrete and tunable inputs hold the previous row's value, as fmpy does. A Boolean input's
//! column takes `true` and `false` (any case) besides 1 and 0, and nothing else; the words are
//! read as 1 and 0, and refused for any other input once the master knows the inputs' types
//! ([`Scenario::type_refusal`]).
//!
//! The `csv` crate reads the file (quoted headers as fmpy writes them).
//!
//! [`Scenario::with_offsets`] adds constants to columns: a scenario may give references as
//! offsets from a steady state that is known only once the models are loaded.

use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read scenario {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("scenario is empty: {0}")]
    Empty(String),
    #[error("scenario: the first column must be `time`, found `{0}`")]
    NoTime(String),
    #[error("scenario: duplicate column `{0}`")]
    Duplicate(String),
    #[error("scenario: row {row}, column `{column}`: `{text}` is not a finite number")]
    NotNumeric {
        row: usize,
        column: String,
        text: String,
    },
    #[error(
        "scenario: row {row}, column `{column}`: `{text}` is not a finite number (true and false \
         are for Boolean inputs, and `{column}` drives {ty} input)"
    )]
    WordNotBoolean {
        row: usize,
        column: String,
        text: String,
        /// `a Real` or `an Integer`.
        ty: String,
    },
    #[error(
        "scenario: row {row}, column `{column}`: `{text}` is not a boolean (true, false, 1 or \
         0), and `{column}` drives a Boolean input"
    )]
    NotBoolean {
        row: usize,
        column: String,
        text: String,
    },
    #[error("scenario: row {row} has {found} fields, the header has {expected}")]
    Ragged {
        row: usize,
        found: usize,
        expected: usize,
    },
    #[error("scenario: time is not sorted: row {row} has t = {t} after t = {prev}")]
    Unsorted { row: usize, t: f64, prev: f64 },
    #[error("scenario: unknown column(s) `{}`; the inputs are {}", unknown.join("`, `"), known.join(", "))]
    Unknown {
        unknown: Vec<String>,
        known: Vec<String>,
    },
    #[error("scenario: no column `{missing}`; its columns are {}", present.join(", "))]
    Missing {
        missing: String,
        present: Vec<String>,
    },
    #[error("scenario: {0}")]
    Csv(String),
}

/// A table of input signals against time.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Column names without `time`.
    pub names: Vec<String>,
    pub time: Vec<f64>,
    /// `columns[j][i]` = value of `names[j]` at `time[i]`.
    pub columns: Vec<Vec<f64>>,
    /// The row number of each `time[i]` in the file, for messages (empty: not read from a file).
    rows: Vec<usize>,
    /// Per column, the first cell that held `true` or `false` (read as 1 and 0): (its index in
    /// `time`, its text). Only a Boolean input takes them ([`Scenario::type_refusal`]).
    words: Vec<Option<(usize, String)>>,
}

/// Python's `math.isclose` with its defaults (rel_tol 1e-9, abs_tol 0).
fn isclose(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

impl Scenario {
    /// A table made in code (`columns[j][i]` = value of `names[j]` at `time[i]`).
    pub fn new(names: Vec<String>, time: Vec<f64>, columns: Vec<Vec<f64>>) -> Scenario {
        let words = vec![None; names.len()];
        Scenario {
            names,
            time,
            columns,
            rows: Vec::new(),
            words,
        }
    }

    pub fn read(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text).map_err(|e| match e {
            ScenarioError::Empty(_) => ScenarioError::Empty(path.display().to_string()),
            e => e,
        })
    }

    pub fn parse(text: &str) -> Result<Self, ScenarioError> {
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let header = rdr
            .headers()
            .map_err(|e| ScenarioError::Csv(e.to_string()))?
            .clone();
        if header.is_empty() || header.iter().all(str::is_empty) {
            return Err(ScenarioError::Empty("no header".into()));
        }
        let first = header.get(0).unwrap_or_default();
        // `Time`, as Simulink and Dymola write it, is the same axis
        if !first.eq_ignore_ascii_case("time") {
            return Err(ScenarioError::NoTime(first.to_string()));
        }
        let names: Vec<String> = header.iter().skip(1).map(str::to_string).collect();
        for (i, n) in names.iter().enumerate() {
            if n.is_empty() || n.eq_ignore_ascii_case("time") || names[..i].contains(n) {
                return Err(ScenarioError::Duplicate(n.clone()));
            }
        }
        let mut time = Vec::new();
        let mut columns = vec![Vec::new(); names.len()];
        let mut rows = Vec::new();
        let mut words = vec![None; names.len()];
        for (i, rec) in rdr.records().enumerate() {
            let row = i + 2; // 1-based line number, header is line 1
            let rec = rec.map_err(|e| ScenarioError::Csv(e.to_string()))?;
            if rec.len() == 1 && rec.get(0) == Some("") {
                continue; // blank line
            }
            if rec.len() != header.len() {
                return Err(ScenarioError::Ragged {
                    row,
                    found: rec.len(),
                    expected: header.len(),
                });
            }
            let i = time.len();
            for (j, field) in rec.iter().enumerate() {
                let number = field.parse().ok().filter(|v: &f64| v.is_finite());
                // a Boolean's words, kept to refuse them for other inputs
                let word = match field.to_ascii_lowercase().as_str() {
                    _ if j == 0 || number.is_some() => None,
                    "true" => Some(1.0),
                    "false" => Some(0.0),
                    _ => None,
                };
                if word.is_some() && words[j - 1].is_none() {
                    words[j - 1] = Some((i, field.to_string()));
                }
                let v: f64 = number.or(word).ok_or_else(|| ScenarioError::NotNumeric {
                    row,
                    column: header.get(j).unwrap_or_default().to_string(),
                    text: field.to_string(),
                })?;
                if j == 0 {
                    if let Some(prev) = time.last().copied()
                        && v < prev
                    {
                        return Err(ScenarioError::Unsorted { row, t: v, prev });
                    }
                    time.push(v);
                    rows.push(row);
                } else {
                    columns[j - 1].push(v);
                }
            }
        }
        if time.is_empty() {
            return Err(ScenarioError::Empty("no data rows".into()));
        }
        Ok(Scenario {
            names,
            time,
            columns,
            rows,
            words,
        })
    }

    /// Why column `j` cannot drive an input of its type (`boolean`: a Boolean input, else a
    /// Real or Integer one, `integer` saying which): a Boolean takes 0, 1, true and false, the
    /// others numbers only. The error names the column and the first row at fault.
    pub fn type_refusal(&self, j: usize, boolean: bool, integer: bool) -> Option<ScenarioError> {
        let row = |i: usize| self.rows.get(i).copied().unwrap_or(i + 2);
        let column = self.names[j].clone();
        if boolean {
            let i = self.columns[j]
                .iter()
                .position(|v| *v != 0.0 && *v != 1.0)?;
            return Some(ScenarioError::NotBoolean {
                row: row(i),
                column,
                text: self.columns[j][i].to_string(),
            });
        }
        let (i, text) = self.words.get(j)?.clone()?;
        Some(ScenarioError::WordNotBoolean {
            row: row(i),
            column,
            text,
            ty: if integer { "an Integer" } else { "a Real" }.into(),
        })
    }

    /// Refuse columns that are not among `known` (the inputs of the FMU or system).
    pub fn check_columns<S: AsRef<str>>(&self, known: &[S]) -> Result<(), ScenarioError> {
        let unknown: Vec<String> = self
            .names
            .iter()
            .filter(|n| !known.iter().any(|k| k.as_ref() == n.as_str()))
            .cloned()
            .collect();
        if unknown.is_empty() {
            Ok(())
        } else {
            Err(ScenarioError::Unknown {
                unknown,
                known: known.iter().map(|k| k.as_ref().to_string()).collect(),
            })
        }
    }

    pub fn column(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Value of column `j` at `time`, as fmpy's `Input.interpolate(time, t, table, discrete,
    /// after_event)` computes it. fmpy's co-simulation loop uses `after_event = true` before
    /// every DoStep and `false` during initialization.
    pub fn value(&self, j: usize, time: f64, discrete: bool, after_event: bool) -> f64 {
        let t = &self.time;
        let v = &self.columns[j];
        let n = t.len();
        if n < 2 {
            return v[0];
        }
        // numpy searchsorted, side left: first index with t[i] >= time
        let i0 = t.partition_point(|x| *x < time);
        if i0 == 0 {
            return v[0];
        }
        if i0 == n {
            return v[n - 1];
        }
        if discrete {
            let mut i = i0 - 1;
            if after_event {
                while i + 1 < n && (t[i + 1] < time || isclose(time, t[i + 1])) {
                    i += 1;
                }
            }
            return v[i];
        }
        if isclose(time, t[i0]) && i0 < n - 1 && isclose(t[i0], t[i0 + 1]) {
            let mut i = i0;
            if after_event {
                while i < n - 1 && isclose(t[i], t[i + 1]) {
                    i += 1;
                }
            }
            return v[i];
        }
        let (a, b) = (i0 - 1, i0);
        let w0 = (t[b] - time) / (t[b] - t[a]);
        let w1 = 1.0 - w0;
        w0 * v[a] + w1 * v[b]
    }

    /// A copy with `offset` added to each named column (references relative to y(0)).
    pub fn with_offsets(&self, offsets: &[(&str, f64)]) -> Result<Scenario, ScenarioError> {
        let mut s = self.clone();
        for (name, off) in offsets {
            let j = self.column(name).ok_or_else(|| ScenarioError::Missing {
                missing: name.to_string(),
                present: self.names.clone(),
            })?;
            for v in &mut s.columns[j] {
                *v += off;
            }
        }
        Ok(s)
    }

    /// Write in fmpy's format: quoted header, full precision.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let mut out = String::from("\"time\"");
        for n in &self.names {
            out.push_str(&format!(",\"{n}\""));
        }
        out.push('\n');
        for (i, t) in self.time.iter().enumerate() {
            out.push_str(&format!("{t:?}"));
            for c in &self.columns {
                out.push_str(&format!(",{:?}", c[i]));
            }
            out.push('\n');
        }
        crate::cosim::util::write_atomic(path, out.as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STEP: &str = "time,u,d\n0,0,1\n1,0,1\n1,2,3\n3,4,3\n";

    #[test]
    fn linear_between_rows_and_steps_after_event() {
        let s = Scenario::parse(STEP).unwrap();
        assert_eq!(s.names, ["u", "d"]);
        assert_eq!(s.value(0, 0.5, false, true), 0.0);
        // at the step time, co-simulation takes the value after the step
        assert_eq!(s.value(0, 1.0, false, true), 2.0);
        // fmpy without after_event takes the first row at that time
        assert_eq!(s.value(0, 1.0, false, false), 0.0);
        assert_eq!(s.value(0, 2.0, false, true), 3.0);
        assert_eq!(s.value(0, 2.5, false, true), 3.5);
        // hold beyond the ends
        assert_eq!(s.value(0, 10.0, false, true), 4.0);
        assert_eq!(s.value(0, -1.0, false, true), 0.0);
        // discrete: zero-order hold of the previous row
        assert_eq!(s.value(0, 2.5, true, true), 2.0);
        assert_eq!(s.value(1, 1.0, true, true), 3.0);
        assert_eq!(s.value(1, 1.0, true, false), 1.0);
    }

    #[test]
    fn offsets_and_round_trip() {
        let s = Scenario::parse(STEP).unwrap();
        let a = s.with_offsets(&[("u", -22.6)]).unwrap();
        assert_eq!(a.value(0, 0.0, false, true), -22.6);
        assert_eq!(a.value(1, 0.0, false, true), 1.0);
        assert!(s.with_offsets(&[("nope", 1.0)]).is_err());
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.csv");
        let x = Scenario::parse("time,x\n0,0.1\n0.30000000000000004,1e-300\n").unwrap();
        x.write(&p).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with("\"time\",\"x\"\n"));
        assert_eq!(Scenario::read(&p).unwrap(), x);
    }

    #[test]
    fn errors_are_clear() {
        let e = Scenario::parse("time,u\n0,1\n2,1\n1,1\n").unwrap_err();
        assert!(matches!(e, ScenarioError::Unsorted { row: 4, .. }), "{e}");
        let e = Scenario::parse("time,u\n0,1\n1,abc\n").unwrap_err();
        assert!(e.to_string().contains("`abc`"), "{e}");
        assert!(matches!(
            Scenario::parse("time,u\n0,nan\n"),
            Err(ScenarioError::NotNumeric { .. })
        ));
        assert!(matches!(
            Scenario::parse("time,u\n"),
            Err(ScenarioError::Empty(_))
        ));
        assert!(matches!(Scenario::parse(""), Err(ScenarioError::Empty(_))));
        assert!(matches!(
            Scenario::parse("t,u\n0,1\n"),
            Err(ScenarioError::NoTime(_))
        ));
        // Simulink's and Dymola's header
        assert_eq!(Scenario::parse("Time,u\n0,1\n").unwrap().names, ["u"]);
        assert!(matches!(
            Scenario::parse("time,TIME\n0,1\n"),
            Err(ScenarioError::Duplicate(_))
        ));
        assert!(matches!(
            Scenario::parse("time,u,u\n0,1,1\n"),
            Err(ScenarioError::Duplicate(_))
        ));
        assert!(matches!(
            Scenario::parse("time,u\n0,1,2\n"),
            Err(ScenarioError::Ragged { .. })
        ));
        let s = Scenario::parse("time,Av,foo\n0,1,2\n").unwrap();
        let e = s.check_columns(&["Av", "N"]).unwrap_err();
        assert!(e.to_string().contains("foo"), "{e}");
        s.check_columns(&["Av", "foo"]).unwrap();
    }

    #[test]
    fn standard_scenario_matches_the_spec() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/standard.csv");
        let s = Scenario::read(&p).unwrap();
        s.check_columns(&["Tc_sec_in", "Te_sec_in", "Tsec_evap_out_ref", "TSH_ref"])
            .unwrap();
        // fmpy interpolates w0 v + (1 - w0) v, exact only to rounding
        let close = |a: f64, b: f64| assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        let at = |name: &str, t: f64| s.value(s.column(name).unwrap(), t, false, true);
        assert_eq!(*s.time.last().unwrap(), 1200.0);
        for t in [0.0, 50.0, 99.0] {
            close(at("Tsec_evap_out_ref", t), 0.0);
            close(at("TSH_ref", t), 0.0);
            close(at("Tc_sec_in", t), 30.0);
            close(at("Te_sec_in", t), -20.0);
        }
        close(at("Tsec_evap_out_ref", 100.0), -0.1);
        close(at("Tsec_evap_out_ref", 1200.0), -0.1);
        close(at("TSH_ref", 299.0), 0.0);
        close(at("TSH_ref", 300.0), -2.5);
        close(at("TSH_ref", 599.0), -2.5);
        close(at("TSH_ref", 600.0), -5.0);
        close(at("TSH_ref", 899.0), -5.0);
        close(at("TSH_ref", 900.0), -2.5);
        close(at("TSH_ref", 1200.0), -2.5);
        close(at("Tc_sec_in", 449.0), 30.0);
        close(at("Tc_sec_in", 450.0), 28.0);
        close(at("Te_sec_in", 749.0), -20.0);
        close(at("Te_sec_in", 750.0), -19.8);
        close(at("Te_sec_in", 1200.0), -19.8);
    }
}
