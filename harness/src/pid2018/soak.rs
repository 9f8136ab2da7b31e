//! `harness soak`: many closed-loop trials (C1 with learning, one memory file) in one process,
//! watching the resident size and the open file descriptors.

use anyhow::{Context, Result, anyhow, bail};

use crate::cosim::master::{MasterError, Options, Recorder};
use crate::cosim::scenario::Scenario;
use crate::pid2018::{self, Loop};

/// Resident set size (kB) and open file descriptors of this process, from /proc.
fn rss_kb_and_fds() -> Result<(u64, usize)> {
    let status = std::fs::read_to_string("/proc/self/status")?;
    let rss = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .ok_or_else(|| anyhow!("no VmRSS in /proc/self/status"))?;
    let fds = std::fs::read_dir("/proc/self/fd")?.count();
    Ok((rss, fds))
}

/// Soak trials keep no rows, only their count: memory must not depend on the trial length.
struct Count(u64);

impl Recorder for Count {
    fn record(&mut self, _t: f64, _values: &[f64]) -> Result<(), MasterError> {
        self.0 += 1;
        Ok(())
    }
}

/// Trials after which the resident size and the descriptors are the checks' baseline.
const WARM_UP: usize = 100;

/// `trials` trials of `length` s (the scenario's end by default) with LFFC `lffc` (learning
/// into one memory file unless 0); prints the resident size and the open descriptors, and fails
/// when the resident size grows by more than `max_growth_mb` after the first 100 trials or a
/// descriptor leaks.
pub fn cli_soak(
    f: &pid2018::Fmus,
    offsets: &Scenario,
    trials: usize,
    length: Option<f64>,
    lffc: i32,
    max_growth_mb: f64,
) -> Result<()> {
    if trials == 0 {
        bail!("--trials 0: give at least one trial");
    }
    if let Some(l) = length.filter(|l| !(l.is_finite() && *l > 0.0)) {
        bail!("--length {l}: the trial length must be a finite number of seconds > 0");
    }
    if !(max_growth_mb.is_finite() && max_growth_mb >= 0.0) {
        bail!("--max-rss-growth-mb {max_growth_mb}: the limit must be a finite number of MB >= 0");
    }
    let lp = Loop::open(f)?;
    let (sc, _) = lp.scenario_for(offsets, &[])?;
    let dir = tempfile::tempdir()?;
    let memory = dir.path().join("soak-memory.bin");
    let stop = length.unwrap_or(*sc.time.last().expect("a scenario has rows"));
    let mut m = lp.trial_master("-soak", sc, &[])?;
    let c = |n: &str| format!("{}.{n}", pid2018::CONTROLLER);
    m.set_text(&c("lffc"), &lffc.to_string())?;
    if length.is_some() {
        m.set_text(&c("trial_length"), &format!("{stop:?}"))?;
    }
    if lffc != 0 {
        m.set_text(&c("learn"), "true")?;
        m.set_text(&c("memory_file"), &memory.to_string_lossy())?;
    } else {
        m.set_text(&c("learn"), "false")?;
    }
    let opts = Options {
        start: 0.0,
        stop,
        step: pid2018::TS,
        print_warnings: false,
        ..Default::default()
    };
    let expected = m.points(&opts)?;
    let (rss_start, fds_start) = rss_kb_and_fds()?;
    let t0 = std::time::Instant::now();
    let mut base = None;
    let mut peak = 0;
    for k in 1..=trials {
        let mut points = Count(0);
        let r = m
            .run_into(&opts, &mut points)
            .with_context(|| format!("soak trial {k}"))?;
        if let Some((unit, t)) = r.terminated_early {
            bail!("soak trial {k}: `{unit}` ended it early at t = {t} s");
        }
        if points.0 != expected {
            bail!(
                "soak trial {k}: {} points recorded, not {expected}",
                points.0
            );
        }
        let (rss, fds) = rss_kb_and_fds()?;
        peak = peak.max(rss);
        if k == WARM_UP.min(trials) {
            base = Some((rss, fds));
        }
        if k % 1000 == 0 || k == trials {
            eprintln!(
                "soak: trial {k}: RSS {:.1} MB, {fds} fds, {:.0} s",
                rss as f64 / 1024.0,
                t0.elapsed().as_secs_f64()
            );
        }
    }
    let (rss_end, fds_end) = rss_kb_and_fds()?;
    let (rss_100, fds_100) = base.unwrap_or((rss_start, fds_start));
    let growth_mb = (rss_end as f64 - rss_100 as f64) / 1024.0;
    println!(
        "soak: {trials} trials of {stop} s in {:.0} s; RSS {:.1} MB at start, {:.1} MB after trial {}, {:.1} MB at the end (growth {growth_mb:+.2} MB, peak {:.1} MB); open fds {fds_start} at start, {fds_100} after trial {}, {fds_end} at the end",
        t0.elapsed().as_secs_f64(),
        rss_start as f64 / 1024.0,
        rss_100 as f64 / 1024.0,
        WARM_UP.min(trials),
        rss_end as f64 / 1024.0,
        peak as f64 / 1024.0,
        WARM_UP.min(trials),
    );
    // both checks compare the end with trial 100, after the warm-up: fewer trials check nothing
    if trials <= WARM_UP {
        eprintln!(
            "soak: no check ran: the resident-size and descriptor checks compare the end with \
             trial {WARM_UP}, and --trials {trials} does not run past it (give more than \
             {WARM_UP})"
        );
        return Ok(());
    }
    if growth_mb > max_growth_mb {
        bail!(
            "resident size grew by {growth_mb:.2} MB after trial {WARM_UP} (limit {max_growth_mb} \
             MB)"
        );
    }
    if fds_end > fds_100 {
        bail!(
            "{} file descriptors leaked after trial {WARM_UP}",
            fds_end - fds_100
        );
    }
    Ok(())
}
