"""Shared machinery of the cross-tool tests (tests/test_crosstool_*.py) and of
scripts/gen-crosscheck.py: where the artefacts are, how fmpy and the harness are run, how the
cross-check CSV dialect is read and written, and how two results are compared.

Why fmpy's own helpers where they exist: `fmpy.util.read_ref_opt_file`, `fmpy.util.read_csv`
(on the committed files) and `fmpy.util.validate_result` are the FMI cross-check tooling itself,
so the data here is judged the way the cross-check project judges it. The small CSV reader and
writer here exist for what fmpy's do not do: name the file and line of a bad cell when reading
either tool's output, and replace a file atomically, so an interrupted regeneration never
leaves a half-written reference.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
# The same overrides as tests/conftest.py and scripts/build-*.sh.
_TARGET = ROOT / os.environ.get("CARGO_TARGET_DIR", "target")
FMU_DIR = ROOT / os.environ.get("FMU_DIR", _TARGET / "fmu")
# HARNESS overrides the binary (e.g. a debug build while developing).
HARNESS = ROOT / os.environ.get("HARNESS", _TARGET / "release" / "harness")
SSP = FMU_DIR / "PID2018.ssp"
CROSSCHECK = ROOT / "tests" / "crosscheck"
SCENARIOS = ROOT / "scenarios"

# How each missing artefact is made; named in the failure message.
BUILD_HINT = {
    "fmu": "bash scripts/build-fmus.sh",
    "ssp": "bash scripts/build-ssp.sh",
    "harness": "cargo build --release -p harness",
    "scenario": "the scenario files live under scenarios/ (harness owner)",
    "crosscheck": "bash scripts/gen-crosscheck.sh",
}


class ArtefactMissing(Exception):
    pass


class ToolFailed(Exception):
    pass


def require(path: Path, kind: str) -> Path:
    """The artefact at `path`, or ArtefactMissing naming the command that builds it."""
    if not path.exists():
        fail(
            f"missing artefact {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}: "
            f"build it with `{BUILD_HINT[kind]}` (the cross-tool tests never skip on a missing "
            f"artefact)"
        )
    return path


def fail(message: str):
    """Under pytest a failure (never a skip), elsewhere an exception."""
    if "pytest" in sys.modules:
        import pytest

        pytest.fail(message, pytrace=False)
    raise ArtefactMissing(message)


def fmu_path(model: str) -> Path:
    return require(FMU_DIR / f"{model}.fmu", "fmu")


def ssp_path() -> Path:
    """The shipped SSP, checked to carry the very FMUs in FMU_DIR: tests compare runs of the SSP
    with runs of those FMUs, which a stale SSP would make differ for no reason of the tools'."""
    import zipfile

    ssp = require(SSP, "ssp")
    with zipfile.ZipFile(ssp) as z:
        for model in (PLANT, CONTROLLER):
            inner = f"resources/{model}.fmu"
            if inner not in z.namelist():
                fail(f"{ssp} has no {inner}")
            if hashlib.sha256(z.read(inner)).hexdigest() != sha256(fmu_path(model)):
                fail(f"{ssp} is older than {fmu_path(model)} (its {inner} differs): rebuild it "
                     f"with `{BUILD_HINT['ssp']}`")
    return ssp


def harness_path() -> Path:
    return require(HARNESS, "harness")


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def run(cmd: list, timeout: float = 300, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run a tool; a non-zero exit raises ToolFailed with the command and its output."""
    cmd = [str(c) for c in cmd]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=cwd)
    except subprocess.TimeoutExpired as e:
        raise ToolFailed(f"timed out after {timeout} s: {' '.join(cmd)}") from e
    if p.returncode != 0:
        raise ToolFailed(
            f"exit code {p.returncode}: {' '.join(cmd)}\n--- stdout ---\n{p.stdout[-4000:]}"
            f"\n--- stderr ---\n{p.stderr[-4000:]}"
        )
    return p


def run_harness(args: list, timeout: float = 300) -> subprocess.CompletedProcess:
    return run([harness_path(), *args], timeout=timeout, cwd=ROOT)


def run_fmpy_cli(args: list, timeout: float = 300, check: bool = True) -> subprocess.CompletedProcess:
    """The `fmpy` command line of the interpreter running the tests (the pinned fmpy)."""
    cmd = [sys.executable, "-m", "fmpy", *[str(a) for a in args]]
    if check:
        return run(cmd, timeout=timeout, cwd=ROOT)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def tool_versions() -> dict:
    import fmpy
    import scipy

    return {
        "python": sys.version.split()[0],
        "fmpy": fmpy.__version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }


# --- the cross-check CSV dialect -------------------------------------------------------------


def read_csv(path: Path) -> np.ndarray:
    """A CSV in the cross-check dialect (first column time, names optionally in double quotes)
    as a structured float64 array. Booleans written as true/false become 1/0."""
    with open(path) as f:
        lines = [ln.strip() for ln in f if ln.strip()]
    if len(lines) < 2:
        raise ValueError(f"{path}: needs a header and at least one row")
    names = [n.strip().strip('"') for n in lines[0].split(",")]
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: duplicate column names in {names}")
    rows = []
    for i, ln in enumerate(lines[1:], start=2):
        cells = [c.strip() for c in ln.split(",")]
        if len(cells) != len(names):
            raise ValueError(f"{path}:{i}: {len(cells)} cells for {len(names)} columns")
        rows.append(tuple(_cell(c, path, i) for c in cells))
    return np.array(rows, dtype=[(n, np.float64) for n in names])


def _cell(c: str, path: Path, line: int) -> float:
    low = c.lower()
    if low == "true":
        return 1.0
    if low == "false":
        return 0.0
    try:
        return float(c)
    except ValueError:
        raise ValueError(f"{path}:{line}: not a number: {c!r}") from None


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    """Write columns (the first must be "time") with repr() floats, which round-trip exactly."""
    names = list(columns)
    if names[0] != "time":
        raise ValueError("the first column must be time")
    n = len(columns["time"])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w") as f:
        f.write(",".join(f'"{c}"' for c in names) + "\n")
        for k in range(n):
            f.write(",".join(repr(float(columns[c][k])) for c in names) + "\n")
    os.replace(tmp, path)


def steps_to_table(stop: float, signals: dict[str, list[tuple[float, float]]]) -> dict:
    """Piecewise-constant signals given as breakpoints [(t, value), ...] (first at t = 0) as one
    table: a row at 0, two rows (old value, new value) at every switching time, a row at stop.
    fmpy reads two rows with the same time as a step (the value after the step applies from that
    instant on), and any zero-order-hold reader gets the same values at the grid points."""
    times = sorted({t for s in signals.values() for t, _ in s if 0 < t < stop})
    out = {"time": []} | {n: [] for n in signals}

    def value(sig, t, after):
        v = sig[0][1]
        for ts, vs in sig:
            if ts < t or (after and ts == t):
                v = vs
        return v

    def row(t, after):
        out["time"].append(t)
        for n, s in signals.items():
            out[n].append(value(s, t, after))

    row(0.0, True)
    for t in times:
        row(t, False)
        row(t, True)
    row(stop, True)
    return {k: np.array(v, dtype=float) for k, v in out.items()}


def write_ref_opt(path: Path, start: float, stop: float, step: float, rel_tol: float) -> None:
    # The cross-check rules' key order; StepSize 0 would mean "tool's choice", ours is fixed.
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(
        f"StartTime, {start!r}\nStopTime, {stop!r}\nStepSize, {step!r}\nRelTol, {rel_tol!r}\n"
    )
    os.replace(tmp, path)


# --- comparing two results -------------------------------------------------------------------


@dataclass
class Mismatch:
    name: str
    worst: float
    at_time: float
    a: float
    b: float


@dataclass
class Comparison:
    names: list
    mismatches: list = field(default_factory=list)
    max_abs: dict = field(default_factory=dict)

    def report(self, label_a: str, label_b: str, atol: float, rtol: float) -> str:
        lines = [f"{label_a} vs {label_b}: |a - b| <= {atol:g} + {rtol:g} |b| violated"]
        for m in self.mismatches[:12]:
            lines.append(
                f"  {m.name}: worst excess at t = {m.at_time:g}: {label_a} = {m.a!r}, "
                f"{label_b} = {m.b!r} (|diff| = {abs(m.a - m.b):.3e})"
            )
        return "\n".join(lines)


def same_grid(a: np.ndarray, b: np.ndarray, label_a: str, label_b: str) -> None:
    ta, tb = a["time"], b["time"]
    if len(ta) != len(tb) or not np.allclose(ta, tb, rtol=0, atol=1e-9):
        raise AssertionError(
            f"time grids differ: {label_a} has {len(ta)} rows [{ta[0]}..{ta[-1]}], "
            f"{label_b} has {len(tb)} rows [{tb[0]}..{tb[-1]}]"
        )


def compare(a: np.ndarray, b: np.ndarray, names: list, atol: float, rtol: float) -> Comparison:
    """Element-wise |a - b| <= atol + rtol |b| on the named columns (same time grid).
    A NaN anywhere is a mismatch: a silent NaN must never pass as agreement."""
    c = Comparison(names=list(names))
    for n in names:
        x, y = a[n], b[n]
        d = np.abs(x - y)
        c.max_abs[n] = float(np.nanmax(d)) if d.size else 0.0
        bad = ~(d <= atol + rtol * np.abs(y))
        if bad.any():
            excess = np.where(bad, np.nan_to_num(d - atol - rtol * np.abs(y), nan=np.inf), -np.inf)
            k = int(np.argmax(excess))
            c.mismatches.append(Mismatch(n, float(excess[k]), float(a["time"][k]), float(x[k]), float(y[k])))
    return c


def assert_close(a, b, names, atol, rtol, label_a="a", label_b="b") -> Comparison:
    same_grid(a, b, label_a, label_b)
    missing = [n for n in names if n not in (a.dtype.names or ()) or n not in (b.dtype.names or ())]
    if missing:
        raise AssertionError(
            f"columns {missing} missing: {label_a} has {a.dtype.names}, {label_b} has {b.dtype.names}"
        )
    c = compare(a, b, names, atol, rtol)
    if c.mismatches:
        raise AssertionError(c.report(label_a, label_b, atol, rtol))
    return c


def output_names(model_description) -> list:
    return [v.name for v in model_description.modelVariables if v.causality == "output"]


def columns_of(result: np.ndarray, names: list) -> np.ndarray:
    """Select columns (time first) into a float64 structured array."""
    names = ["time", *[n for n in names if n != "time"]]
    out = np.zeros(len(result), dtype=[(n, np.float64) for n in names])
    for n in names:
        out[n] = result[n]
    return out


def write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


# --- the committed cross-check data and the two simulators -----------------------------------


def case_files(model: str) -> dict:
    d = CROSSCHECK / model
    return {
        "dir": d,
        "in": d / f"{model}_in.csv",
        "ref": d / f"{model}_ref.csv",
        "opt": d / f"{model}_ref.opt",
        "provenance": d / "provenance.json",
    }


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def fmpy_simulate_cli(fmu: Path, opts: dict, out: Path, in_csv: Path | None = None,
                      start_values: dict | None = None) -> np.ndarray:
    """`fmpy simulate` with the cross-check options. The output interval is always given:
    fmpy otherwise doubles it while stopTime/interval > 1000. RelTol is not passed: the harness
    sets no tolerance in fmi2SetupExperiment, so both tools leave the FMU at its own default
    (the plant uses a given tolerance for its integrator, which would make the runs differ)."""
    args = ["simulate", fmu, "--start-time", _fmt(opts["StartTime"]), "--stop-time",
            _fmt(opts["StopTime"]), "--output-interval", _fmt(opts["StepSize"]),
            "--output-file", out]
    if in_csv is not None:
        args += ["--input-file", in_csv]
    if start_values:
        args += ["--start-values", *[x for k, v in start_values.items() for x in (k, _fmt(v))]]
    try:
        run_fmpy_cli(args)
    except ToolFailed as e:
        # fmpy prints the FMU's messages only with debug logging on: rerun to say why it failed.
        p = run_fmpy_cli(args + ["--debug-logging"], check=False)
        why = [ln for ln in p.stdout.splitlines()
               if ln.startswith(("[ERROR]", "[DISCARD]", "[WARNING]", "[FATAL]"))]
        raise ToolFailed(f"{e}\n--- the FMU's log (rerun with --debug-logging) ---\n"
                         + "\n".join(why[-20:])) from None
    return read_csv(out)


def harness_simulate(model_file: Path, out: Path, start: float, stop: float, step: float,
                     in_csv: Path | None = None, start_values: dict | None = None,
                     algorithm: str | None = None, timeout: float = 300) -> np.ndarray:
    """`harness simulate` (the CLI contract in the brief of issue 6)."""
    args = ["simulate", model_file, "--start", _fmt(float(start)), "--stop", _fmt(float(stop)),
            "--step", _fmt(float(step)), "--output", out]
    if in_csv is not None:
        args += ["--input", in_csv]
    for k, v in (start_values or {}).items():
        args += ["--set", f"{k}={_fmt(v)}"]
    if algorithm is not None:
        args += ["--algorithm", algorithm]
    p = run_harness(args, timeout=timeout)
    res = read_csv(out)
    # An FMU that ends the run early (Discard with terminated) is not a harness failure, so the
    # harness exits 0 with the rows so far; for a comparison it is one.
    if res["time"][-1] < stop - 1e-9 * max(1.0, abs(stop)):
        raise ToolFailed(f"harness simulate {Path(model_file).name} stopped at t = {res['time'][-1]} "
                         f"of {stop}:\n{p.stderr.strip()}")
    return res


# --- the PID2018 closed loop ------------------------------------------------------------------

PLANT, CONTROLLER = "RefrigerationPlant", "PidLffcController"
# Loop connections in the order the container copies them: measurements first, so that in
# Initialization Mode the controller sees the plant's initial outputs before its commands are read.
LOOP = [
    ("plant", "Tsec_evap_out", "controller", "Tsec_evap_out"),
    ("plant", "TSH", "controller", "TSH"),
    ("controller", "Av", "plant", "Av"),
    ("controller", "N", "plant", "N"),
]
REFERENCES = {"Tsec_evap_out_ref": "Tsec_evap_out", "TSH_ref": "TSH"}
def plant_initial_outputs() -> dict:
    """The plant's outputs at t = 0 with its start values, read through fmpy (no step taken)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    fmu = fmu_path(PLANT)
    md = read_model_description(str(fmu))
    d = extract(str(fmu))
    try:
        s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="plant0")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        outs = {v.name: s.getReal([v.valueReference])[0] for v in md.modelVariables
                if v.causality == "output" and v.type == "Real"}
        s.terminate()
        s.freeInstance()
    finally:
        shutil.rmtree(d, ignore_errors=True)
    return outs


def absolute_scenario(offsets_csv: Path, y0: dict) -> np.ndarray:
    """The standard scenario with its reference columns (offsets from the steady outputs, see
    scenarios/README.md) turned into absolute references."""
    s = read_csv(offsets_csv)
    out = s.copy()
    for ref, y in REFERENCES.items():
        if ref in s.dtype.names:
            out[ref] = s[ref] + y0[y]
    return out


def write_absolute_standard_scenario(path: Path) -> Path:
    """The standard scenario with absolute references for the plant as built, written to path."""
    s = absolute_scenario(standard_scenario_path(), plant_initial_outputs())
    write_csv(path, {n: s[n] for n in s.dtype.names})
    return path


def standard_scenario_path() -> Path:
    return require(SCENARIOS / "standard.csv", "scenario")
