//! `harness sweep --shard K/N` and `harness merge` on the packaged FMUs (issue 16): the merged
//! parts are the unsplit sweep's files byte for byte, and bad shards and bad sets of parts are
//! refused with one line and nothing written.

use std::path::{Path, PathBuf};

mod common;

use common::fmus;

const FILES: [&str; 3] = ["sweep.csv", "sweep.json", "j_iterations.svg"];

/// C1 + LPF over 2 x 2 settings, two iterations, weights that are not all 1: five arms.
fn args(tau: &str) -> Vec<String> {
    let f = fmus();
    let mut a: Vec<String> = vec!["sweep".into(), "--plant".into()];
    a.push(f.plant.display().to_string());
    a.push("--controller".into());
    a.push(f.controller.display().to_string());
    for s in [
        "--lffc",
        "2",
        "-n",
        "2",
        "--weights",
        "1,2,1,1,1,1,0.5,0.5",
        "--grid",
        "gamma=0.1,0.2",
        "--grid",
    ] {
        a.push(s.into());
    }
    a.push(tau.into());
    a
}

fn run(args: &[String], extra: &[&str]) -> (bool, String, String) {
    let mut all = args.to_vec();
    all.extend(extra.iter().map(|s| s.to_string()));
    common::harness(&all)
}

/// Shard `k/n` of the sweep with `tau` into `dir/name`.
fn shard(dir: &Path, tau: &str, k: usize, n: usize) -> PathBuf {
    let p = dir.join(format!("{tau}-{k}-of-{n}.json"));
    let (ok, stdout, err) = run(
        &args(tau),
        &["--shard", &format!("{k}/{n}"), "--out", p.to_str().unwrap()],
    );
    assert!(ok, "{err}");
    assert!(stdout.starts_with(&format!("shard {k}/{n}: ")), "{stdout}");
    p
}

fn merge(parts: &[&PathBuf], out: &Path) -> (bool, String, String) {
    let mut a: Vec<String> = vec!["merge".into()];
    a.extend(parts.iter().map(|p| p.display().to_string()));
    a.extend(["--out".into(), out.display().to_string()]);
    common::harness(&a)
}

/// One line on stderr, `error: ...` holding `needle`, and a failure.
fn refused((ok, _, err): (bool, String, String), needle: &str) {
    assert!(!ok, "accepted: {err}");
    let lines: Vec<&str> = err.trim().lines().collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    assert!(lines[0].contains(needle), "`{needle}` not in: {err}");
}

#[test]
fn merged_shards_are_the_unsplit_sweep_and_bad_sets_of_parts_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let whole = d.join("whole");
    let (ok, table, err) = run(&args("tau=0,5"), &["--out", whole.to_str().unwrap()]);
    assert!(ok, "{err}");
    let two = [shard(d, "tau=0,5", 0, 2), shard(d, "tau=0,5", 1, 2)];
    let five: Vec<PathBuf> = (0..5).map(|k| shard(d, "tau=0,5", k, 5)).collect();
    // any order of the parts
    for (name, parts) in [
        ("two", vec![&two[1], &two[0]]),
        ("five", five.iter().rev().collect()),
    ] {
        let out = d.join(name);
        let (ok, merged, err) = merge(&parts, &out);
        assert!(ok, "{err}");
        for f in FILES {
            let (a, b) = (
                std::fs::read(whole.join(f)).unwrap(),
                std::fs::read(out.join(f)).unwrap(),
            );
            assert!(a == b, "{name}: {f} differs from the unsplit sweep's");
        }
        // the same table, only the last line says how the trials ran
        let body = |t: &str| -> Vec<String> {
            let lines: Vec<String> = t.lines().map(String::from).collect();
            lines[..lines.len() - 1].to_vec()
        };
        assert_eq!(body(&table), body(&merged));
        assert!(
            merged
                .lines()
                .last()
                .unwrap()
                .contains(&format!("merged from {} parts", parts.len())),
            "{merged}"
        );
    }
    let out = d.join("refused");
    let other = shard(d, "tau=0,10", 1, 2);
    refused(
        merge(&[&two[0], &other], &out),
        "they differ in `grid[1].texts[1]`: \"5\" against \"10\"",
    );
    // another -n: named as the setting it is, not as all of `base`
    let mut n3 = args("tau=0,5");
    let i = n3.iter().position(|a| a == "-n").unwrap();
    n3[i + 1] = "3".into();
    let longer = d.join("n3.json");
    let (ok, _, err) = run(&n3, &["--shard", "1/2", "--out", longer.to_str().unwrap()]);
    assert!(ok, "{err}");
    refused(
        merge(&[&two[0], &longer], &out),
        "they differ in `base.iterations`: 2 against 3",
    );
    refused(merge(&[&two[0]], &out), "shard 1/2 missing");
    refused(
        merge(&[&five[0], &five[1], &five[3]], &out),
        "shard 2/5, 4/5 missing",
    );
    refused(
        merge(&[&two[0], &two[1], &two[0]], &out),
        "shard 0/2 is given twice",
    );
    refused(merge(&[&two[0], &five[1]], &out), "different splits");
    let not_a_part = whole.join("sweep.json");
    refused(
        merge(&[&two[0], &not_a_part], &out),
        "not a part file of `harness sweep --shard`",
    );
    // a part of the earlier format (its non-learning reference trial numbered 0)
    let old = d.join("old.json");
    let text = std::fs::read_to_string(&two[1]).unwrap();
    assert!(text.contains("\"harness sweep part 2\""));
    std::fs::write(
        &old,
        text.replace("harness sweep part 2", "harness sweep part 1"),
    )
    .unwrap();
    refused(
        merge(&[&two[0], &old], &out),
        "a part file of another version of harness (\"harness sweep part 1\"",
    );
    assert!(!out.exists(), "a refused merge wrote {}", out.display());
    // the same settings and scenario path, but the file changed between the shards
    let steps = d.join("scenario.csv");
    let standard = std::fs::read_to_string(harness::pid2018::standard_scenario_path()).unwrap();
    let mut a = args("tau=0,5");
    a.extend(["--scenario".into(), steps.display().to_string()]);
    let parts: Vec<PathBuf> = [(0, &standard), (1, &standard.replace("-2.5", "-2.0"))]
        .into_iter()
        .map(|(k, text)| {
            std::fs::write(&steps, text).unwrap();
            let p = d.join(format!("edited-{k}.json"));
            let (ok, _, err) = run(
                &a,
                &["--shard", &format!("{k}/2"), "--out", p.to_str().unwrap()],
            );
            assert!(ok, "{err}");
            p
        })
        .collect();
    refused(
        merge(&[&parts[0], &parts[1]], &out),
        "they differ in `inputs.",
    );
    assert!(!out.exists());
}

#[test]
fn bad_shards_are_refused_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let part = dir.path().join("part.json");
    let p = part.to_str().unwrap();
    for (shard, needle) in [
        ("0/0", "--shard 0/0: N must be at least 1"),
        ("3/2", "--shard 3/2: K runs from 0 to N-1"),
        ("2/2", "K runs from 0 to N-1 (0 to 1 here)"),
        ("garbage", "--shard `garbage`: expected K/N"),
        ("1/x", "`x` is not a whole number"),
        (
            "6/9",
            "the sweep has 5 arms (4 combinations and the reference)",
        ),
    ] {
        refused(
            run(&args("tau=0,5"), &["--shard", shard, "--out", p]),
            needle,
        );
        assert!(!part.exists(), "--shard {shard} wrote the part");
    }
    refused(
        run(&args("tau=0,5"), &["--shard", "0/2"]),
        "give --out FILE",
    );
    refused(
        run(
            &args("tau=0,5"),
            &["--shard", "0/2", "--out", dir.path().to_str().unwrap()],
        ),
        "is a folder",
    );
    // the plan, for choosing N
    let (ok, stdout, err) = run(&args("tau=0,5"), &["--dry-run"]);
    assert!(ok, "{err}");
    let plan: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(plan["arms"], 5);
    assert_eq!(plan["trials"], 9);
}

#[test]
fn failed_combinations_are_a_shards_results_and_the_merge_fails_when_none_completed() {
    // As in the unsplit sweep, a failing combination is a result, not the run's failure: a
    // shard writes its part and exits 0 (a Slurm afterok or the Dask driver must not hold
    // back the merge of the shards whose combinations completed), and the merge, like the
    // unsplit sweep, fails when no combination of the whole sweep completed.
    let dir = tempfile::tempdir().unwrap();
    let f = fmus();
    let base: Vec<String> = [
        "sweep",
        "--plant",
        f.plant.to_str().unwrap(),
        "--controller",
        f.controller.to_str().unwrap(),
        "--lffc",
        "1",
        "-n",
        "1",
        "--grid",
        "bsn_dilation=5,7",
    ]
    .map(String::from)
    .to_vec();
    // arms 0 (the reference) and 2 in shard 0/2, arm 1 alone in shard 1/2; both fail
    let mut parts = Vec::new();
    for (k, says) in [(0, "2 of 3 arms, 1 failed"), (1, "1 of 3 arms, 1 failed")] {
        let p = dir.path().join(format!("{k}.json"));
        let (ok, stdout, err) = run(
            &base,
            &["--shard", &format!("{k}/2"), "--out", p.to_str().unwrap()],
        );
        assert!(ok, "{err}");
        assert!(stdout.contains(says), "{stdout}");
        assert!(p.exists(), "the part with the failure is written");
        parts.push(p);
    }
    let out = dir.path().join("merged");
    let (ok, _, err) = merge(&[&parts[0], &parts[1]], &out);
    assert!(!ok, "{err}");
    assert!(err.contains("no combination completed"), "{err}");
    assert!(!out.exists(), "nothing written");
}

#[test]
fn parts_made_with_the_scenario_spelled_two_ways_merge_and_another_scenario_does_not() {
    // Nodes of a cluster may name one file by two paths; the merge compares its checksum.
    let dir = tempfile::tempdir().unwrap();
    let standard = harness::pid2018::standard_scenario_path();
    let copy = dir.path().join("copy.csv");
    std::fs::copy(&standard, &copy).unwrap();
    let part = |k: usize, sc: &Path, name: &str| {
        let p = dir.path().join(name);
        let (ok, _, err) = run(
            &args("tau=0,5"),
            &[
                "--scenario",
                sc.to_str().unwrap(),
                "--shard",
                &format!("{k}/2"),
                "--out",
                p.to_str().unwrap(),
            ],
        );
        assert!(ok, "{err}");
        p
    };
    let a = part(0, &standard, "a.json");
    let b = part(1, &copy, "b.json");
    let (ok, _, err) = merge(&[&a, &b], &dir.path().join("merged"));
    assert!(ok, "{err}");
    // the same path, another file: refused by its checksum
    let mut text = std::fs::read_to_string(&standard).unwrap();
    text = text.replacen("\n1200,", "\n1200.0,", 1);
    std::fs::write(&copy, text).unwrap();
    let c = part(1, &copy, "c.json");
    refused(
        merge(&[&a, &c], &dir.path().join("merged2")),
        "inputs.scenario",
    );
}

#[test]
fn a_merge_into_the_folder_that_holds_its_parts_is_refused_and_the_parts_kept() {
    let dir = tempfile::tempdir().unwrap();
    let a = shard(dir.path(), "tau=0,5", 0, 2);
    let b = shard(dir.path(), "tau=0,5", 1, 2);
    // a previous merge's marker makes the folder replaceable: the parts would go with it
    std::fs::write(dir.path().join("sweep.json"), "{\"combinations\": []}").unwrap();
    refused(
        merge(&[&a, &b], dir.path()),
        "replacing the folder would delete",
    );
    assert!(a.exists() && b.exists());
}

/// A shard's part file may not be the SSP the sweep reads (`--system` unpacks the FMUs to a
/// temporary folder, so the check must see the file as given), in the run and in the dry run.
#[test]
fn a_part_file_that_is_the_swept_ssp_is_refused_and_the_ssp_kept() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = dir.path().join("loop.ssp");
    let (ok, _, err) = common::pack_pid2018(&ssp, &[]);
    assert!(ok, "{err}");
    let packed = std::fs::read(&ssp).unwrap();
    let s = ssp.to_str().unwrap();
    for dry in [false, true] {
        let mut a = vec![
            "sweep",
            "--system",
            s,
            "--lffc",
            "2",
            "-n",
            "2",
            "--grid",
            "gamma=0.1,0.2",
            "--shard",
            "1/2",
            "--out",
            s,
        ];
        if dry {
            a.push("--dry-run");
        }
        let (ok, _, err) = common::harness(&a);
        assert!(!ok, "dry run {dry}: accepted");
        assert!(err.contains("--out") && err.contains("loop.ssp"), "{err}");
        assert_eq!(
            std::fs::read(&ssp).unwrap(),
            packed,
            "dry run {dry}: the SSP changed"
        );
    }
}
