//! Every command the documentation shows is run (issue 14): the fenced `sh`, `bash` and
//! `python` blocks and the indented command lines of README.md, harness/README.md,
//! scenarios/README.md and docs/, each in a scratch folder that holds the built FMUs and the
//! scenarios. A command that fails, or that writes neither its output file nor anything on
//! stdout, fails the test; the commands not run are listed with their reason. Every harness
//! subcommand must be among those run (a synopsis with placeholders is not run, so each has an
//! example under it in harness/README.md).

use std::path::{Path, PathBuf};
use std::process::Command;

/// Commands not run, by a part of their text, and why.
const SKIPS: &[(&str, &str)] = &[
    (
        "scripts/run-benchmark.sh",
        "builds the FMUs and runs the whole campaign; scripts/test.sh runs its parts",
    ),
    ("scripts/test.sh", "is the suite that runs this test"),
    ("their_run.csv", "scores a file of the user's own tool"),
];

/// Synopsis lines, with placeholders rather than values: not commands to run as written.
const PLACEHOLDERS: &[&str] = &["[", "FILE", " DIR", "NAME=VALUE", "|", "A.fmu"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// (file, language, text) of every command block; indented blocks count when their first
/// word is a command the project ships or documents.
fn blocks(file: &Path) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(file).unwrap();
    let mut out = Vec::new();
    let mut fence: Option<(String, String)> = None;
    for line in text.lines() {
        if let Some(rest) = line.trim_start().strip_prefix("```") {
            match fence.take() {
                Some((lang, body)) => out.push((lang, body)),
                None => fence = Some((rest.trim().to_string(), String::new())),
            }
            continue;
        }
        if let Some((_, body)) = fence.as_mut() {
            body.push_str(line);
            body.push('\n');
        } else if let Some(cmd) = line.strip_prefix("    ") {
            let first = cmd.split_whitespace().next().unwrap_or_default();
            if [
                "harness",
                "target/release/harness",
                ".venv/bin/python",
                "fmpy",
            ]
            .contains(&first)
                || first.starts_with("scripts/")
            {
                out.push(("sh".into(), format!("{cmd}\n")));
            }
        }
    }
    out.into_iter()
        .filter(|(l, _)| ["sh", "bash", "shell", "python"].contains(&l.as_str()))
        .collect()
}

/// The shell commands of a block: continuation lines joined, comments dropped.
fn commands(body: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    for line in body.lines() {
        let line = match line.find(" #") {
            Some(i) => &line[..i],
            None => line,
        }
        .trim_end();
        if let Some(head) = line.strip_suffix('\\') {
            cur.push_str(head);
            cur.push(' ');
            continue;
        }
        cur.push_str(line);
        if !cur.trim().is_empty() {
            out.push(cur.trim().to_string());
        }
        cur.clear();
    }
    out
}

/// The file a command says it writes (`-o`, `--out`, `--output-file`, `--json`).
fn written(cmd: &str) -> Option<String> {
    let words: Vec<&str> = cmd.split_whitespace().collect();
    words
        .windows(2)
        .find(|w| ["-o", "--out", "--output-file", "--json"].contains(&w[0]))
        .map(|w| w[1].to_string())
}

fn scratch() -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    let fmu = d.path().join("target/fmu");
    std::fs::create_dir_all(&fmu).unwrap();
    // Copies, not links: an output is written through a link, and a documented command
    // rewrites target/fmu/PID2018.ssp, which must be the scratch copy, not the build's.
    for e in std::fs::read_dir(root().join("target/fmu")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, fmu.join(p.file_name().unwrap())).unwrap();
    }
    for dir in ["scenarios", "scripts"] {
        std::os::unix::fs::symlink(root().join(dir), d.path().join(dir)).unwrap();
    }
    d
}

#[test]
fn every_documented_command_runs_and_writes_something() {
    let mut files = vec![
        root().join("README.md"),
        root().join("harness/README.md"),
        root().join("scenarios/README.md"),
    ];
    let mut stack = vec![root().join("docs")];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "md") {
                files.push(p);
            }
        }
    }
    let harness = Path::new(env!("CARGO_BIN_EXE_harness"));
    let bin_dir = harness.parent().unwrap();
    let python = root().join(".venv/bin/python");
    let path = format!("{}:{}", bin_dir.display(), std::env::var("PATH").unwrap());
    let (mut ran, mut skipped, mut failed) = (Vec::new(), Vec::new(), Vec::new());
    for file in &files {
        let name = file.strip_prefix(root()).unwrap().display().to_string();
        // one scratch folder per file: a later command may read what an earlier one wrote
        let dir = scratch();
        // files that a skipped command would have written: a command reading one is skipped too
        let mut missing: Vec<String> = Vec::new();
        for (lang, body) in blocks(file) {
            let runs: Vec<(String, Command)> = if lang == "python" {
                let mut c = Command::new(&python);
                c.arg("-c").arg(&body);
                vec![(
                    format!("python block: {}", body.lines().next().unwrap_or("")),
                    c,
                )]
            } else {
                commands(&body)
                    .into_iter()
                    .map(|cmd| {
                        let line = cmd
                            .replace("target/release/harness", &harness.display().to_string())
                            .replace(".venv/bin/python", &python.display().to_string());
                        let mut c = Command::new("bash");
                        c.arg("-c").arg(&line);
                        (cmd, c)
                    })
                    .collect()
            };
            for (cmd, mut c) in runs {
                let needs_python =
                    lang == "python" || cmd.contains(".venv/bin/python") || cmd.starts_with("fmpy");
                let why = if let Some((_, why)) = SKIPS.iter().find(|(s, _)| cmd.contains(s)) {
                    Some(why.to_string())
                } else if lang != "python" && PLACEHOLDERS.iter().any(|p| cmd.contains(p)) {
                    Some("a synopsis with placeholders".into())
                } else if needs_python && !python.exists() {
                    Some("needs the .venv with fmpy that scripts/test.sh makes".into())
                } else {
                    missing
                        .iter()
                        .find(|f| cmd.split_whitespace().any(|w| w == f.as_str()))
                        .map(|f| format!("reads {f}, which a skipped command writes"))
                };
                if let Some(why) = why {
                    skipped.push(format!("{name}: `{cmd}`: {why}"));
                    missing.extend(written(&cmd));
                    continue;
                }
                let out = c
                    .current_dir(dir.path())
                    .env(
                        "PATH",
                        format!("{}:{path}", root().join(".venv/bin").display()),
                    )
                    .output()
                    .unwrap();
                let stdout = String::from_utf8_lossy(&out.stdout);
                let stderr = String::from_utf8_lossy(&out.stderr);
                let wrote = match written(&cmd) {
                    Some(f) => dir.path().join(&f).exists(),
                    None => !stdout.trim().is_empty(),
                };
                // a `# prints: TEXT` comment states output the reader will see: held to it
                let unprinted: Vec<&str> = if lang == "python" {
                    body.lines()
                        .filter_map(|l| l.split_once("# prints: ").map(|(_, t)| t.trim()))
                        .filter(|t| !stdout.lines().any(|l| l.trim() == *t))
                        .collect()
                } else {
                    Vec::new()
                };
                if !unprinted.is_empty() {
                    failed.push(format!(
                        "{name}: `{cmd}`: printed {:?}, the text says it prints {unprinted:?}",
                        stdout.trim()
                    ));
                } else if !out.status.success() || !wrote {
                    failed.push(format!(
                        "{name}: `{cmd}`: {} {}",
                        if out.status.success() {
                            "wrote nothing"
                        } else {
                            "failed"
                        },
                        stderr.trim().lines().last().unwrap_or_default()
                    ));
                } else {
                    ran.push(format!("{name}: `{cmd}`"));
                }
            }
        }
    }
    eprintln!("ran:\n  {}", ran.join("\n  "));
    eprintln!("skipped:\n  {}", skipped.join("\n  "));
    assert!(
        failed.is_empty(),
        "documented commands that fail:\n  {}",
        failed.join("\n  ")
    );
    assert!(ran.len() >= 3, "too few commands ran: {ran:?}");
    // every subcommand is run by some documented command, not only shown as a synopsis
    let help = Command::new(harness).arg("--help").output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout).to_string();
    let subcommands: Vec<&str> = help
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .collect();
    assert!(subcommands.len() >= 10, "{help}");
    let unrun: Vec<&&str> = subcommands
        .iter()
        .filter(|c| !ran.iter().any(|r| r.contains(&format!("harness {c} "))))
        .collect();
    assert!(
        unrun.is_empty(),
        "subcommands that no documented command runs: {unrun:?}"
    );
}
