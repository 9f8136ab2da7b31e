//! `fmi2-package --model-description X.xml --binary libY.so [--resources DIR]
//! [--documentation DIR] [--license FILE]... --out Z.fmu`: builds a reproducible FMU (see `fmi2::package`).

use fmi2::package::{PackageSpec, build_fmu};
use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str = "usage: fmi2-package --model-description X.xml --binary libY.so [--resources DIR] [--documentation DIR] [--license FILE]... --out Z.fmu";

fn parse(args: &[String]) -> Result<(PackageSpec, PathBuf), String> {
    let (mut md, mut bin, mut res, mut doc, mut out) = (None, None, None, None, None);
    let mut licenses = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || {
            it.next()
                .cloned()
                .ok_or_else(|| format!("{a} needs a value\n{USAGE}"))
        };
        match a.as_str() {
            "--model-description" => md = Some(PathBuf::from(value()?)),
            "--binary" => bin = Some(PathBuf::from(value()?)),
            "--resources" => res = Some(PathBuf::from(value()?)),
            "--documentation" => doc = Some(PathBuf::from(value()?)),
            "--out" => out = Some(PathBuf::from(value()?)),
            "--license" => {
                let p = PathBuf::from(value()?);
                let name = p
                    .file_name()
                    .and_then(|n| n.to_str())
                    .ok_or_else(|| format!("{}: not a file name", p.display()))?
                    .to_string();
                let text =
                    std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
                licenses.push((name, text));
            }
            "-h" | "--help" => return Err(USAGE.into()),
            other => return Err(format!("unknown argument \"{other}\"\n{USAGE}")),
        }
    }
    let need = |o: Option<PathBuf>, what: &str| o.ok_or_else(|| format!("missing {what}\n{USAGE}"));
    Ok((
        PackageSpec {
            model_description: need(md, "--model-description")?,
            binary: need(bin, "--binary")?,
            resources: res,
            licenses,
            documentation: doc,
        },
        need(out, "--out")?,
    ))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (spec, out) = match parse(&args) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("fmi2-package: {e}");
            return ExitCode::from(2);
        }
    };
    match build_fmu(&spec, &out) {
        Ok(id) => {
            println!("fmi2-package: wrote {} ({id})", out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("fmi2-package: {e}");
            ExitCode::FAILURE
        }
    }
}
