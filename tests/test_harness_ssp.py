"""The harness against fmpy: the SSPs it writes validate against fmpy's bundled SSP schemas and
run in fmpy's SSP simulator, its single-FMU results equal fmpy's simulate_fmu on the same input
file, and the standard scenario is a valid fmpy input file."""

from __future__ import annotations

import os
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

import fmpy
from fmpy import simulate_fmu
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd, read_ssv
from fmpy.util import read_csv

from conftest import ROOT, require_fmu

SCHEMA = Path(fmpy.__file__).parent / "ssp" / "schema"


def harness_bin() -> Path:
    env = os.environ.get("HARNESS_BIN")
    candidates = [Path(env)] if env else []
    candidates += [ROOT / "target" / "release" / "harness", ROOT / "target" / "debug" / "harness"]
    for c in candidates:
        if c.is_file():
            return c
    pytest.fail("no harness binary: run `cargo build --release -p harness` (or set HARNESS_BIN)")


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(harness_bin()), *args], capture_output=True, text=True, cwd=ROOT)


def validate(xml: bytes, xsd: str) -> None:
    schema = etree.XMLSchema(etree.parse(str(SCHEMA / xsd)))
    doc = etree.fromstring(xml)
    assert schema.validate(doc), "\n".join(str(e) for e in schema.error_log)


@pytest.fixture(scope="module")
def pid_ssp(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ssp") / "PID2018.ssp"
    r = run(
        "ssp-pack", "--pid2018",
        "--plant", str(require_fmu("RefrigerationPlant")),
        "--controller", str(require_fmu("PidLffcController")),
        "-o", str(out),
    )
    assert r.returncode == 0, r.stderr
    return out


def test_pid2018_ssp_validates_and_fmpy_reads_the_benchmark_wiring(pid_ssp: Path):
    with zipfile.ZipFile(pid_ssp) as z:
        names = set(z.namelist())
        assert {"SystemStructure.ssd", "resources/PID2018.ssv",
                "resources/RefrigerationPlant.fmu", "resources/PidLffcController.fmu"} <= names
        validate(z.read("SystemStructure.ssd"), "SystemStructureDescription.xsd")
        validate(z.read("resources/PID2018.ssv"), "SystemStructureParameterValues.xsd")
    ssd = read_ssd(str(pid_ssp), validate=True)
    links = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
             for c in ssd.system.connections}
    expected = {
        ("plant", "Tsec_evap_out", "controller", "Tsec_evap_out"),
        ("plant", "TSH", "controller", "TSH"),
        ("controller", "Av", "plant", "Av"),
        ("controller", "N", "plant", "N"),
        (None, "Tsec_evap_out_ref", "controller", "Tsec_evap_out_ref"),
        (None, "TSH_ref", "controller", "TSH_ref"),
        (None, "Tc_sec_in", "plant", "Tc_sec_in"),
        (None, "Te_sec_in", "plant", "Te_sec_in"),
    }
    assert expected <= links
    params = {p.name: p.value for p in read_ssv(str(pid_ssp), "resources/PID2018.ssv").parameters}
    assert params["controller.controller"] == "1"
    assert params["controller.lffc"] == "0"
    assert float(params["controller.Ts"]) == 1.0


@pytest.fixture(scope="module")
def chain_ssp(tmp_path_factory) -> Path:
    lag = require_fmu("FirstOrderLag")
    out = tmp_path_factory.mktemp("chain") / "Chain.ssp"
    r = run(
        "ssp-pack", "-o", str(out), "--name", "Chain",
        "--fmu", f"first={lag}", "--fmu", f"second={lag}",
        "--connect", "r=first.u", "--connect", "first.y=second.u",
        "--connect", "second.y=out",
        "--param", "first.k=1", "--param", "first.T=0.5",
        "--param", "second.k=2", "--param", "second.T=1",
        "--stop", "2",
    )
    assert r.returncode == 0, r.stderr
    return out


def test_fmpy_runs_our_ssp_and_agrees_with_our_jacobi_master(chain_ssp: Path, tmp_path: Path):
    with zipfile.ZipFile(chain_ssp) as z:
        validate(z.read("SystemStructure.ssd"), "SystemStructureDescription.xsd")
    pset = read_ssv(str(chain_ssp), "resources/Chain.ssv")
    theirs = simulate_ssp(str(chain_ssp), stop_time=2.0, step_size=0.1,
                          parameter_set=pset, input={"r": lambda t: 1.0})
    inp = tmp_path / "r.csv"
    inp.write_text("time,r\n0,1\n2,1\n")
    out = tmp_path / "ours.csv"
    r = run("simulate", str(chain_ssp), "--input", str(inp), "--step", "0.1",
            "--algorithm", "jacobi", "-o", str(out))
    assert r.returncode == 0, r.stderr
    ours = read_csv(str(out))
    # fmpy's simulate_ssp moves every connection after all steps (a Jacobi master whose system
    # input reaches the FMU one step late) and records the end-of-step values under the step's
    # start time; the two shifts cancel, so rows of the same time hold the same numbers.
    n = len(theirs)
    for name in ("first.y", "second.y"):
        np.testing.assert_allclose(theirs[name][:n], ours[name][:n], rtol=0, atol=1e-12)
    # and the numbers are the chain's: first.y = 1 - exp(-t/0.5) sampled at the steps
    t = ours["time"]
    np.testing.assert_allclose(ours["first.y"], 1 - np.exp(-t / 0.5), atol=1e-12)


def test_single_fmu_matches_fmpy_simulate_fmu_on_the_same_input_file(tmp_path: Path):
    lag = require_fmu("FirstOrderLag")
    inp = tmp_path / "in.csv"
    # a ramp, a step at 1 s and a hold: linear interpolation and the value after the event
    inp.write_text("time,u\n0,0\n0.5,1\n1,1\n1,-2\n1.55,0.5\n3,0.5\n")
    out = tmp_path / "ours.csv"
    r = run("simulate", str(lag), "--input", str(inp), "--set", "k=1.5", "--set", "T=0.3",
            "--stop", "3", "--step", "0.05", "-o", str(out))
    assert r.returncode == 0, r.stderr
    ours = read_csv(str(out))
    theirs = simulate_fmu(str(lag), stop_time=3.0, output_interval=0.05,
                          input=read_csv(str(inp)), start_values={"k": 1.5, "T": 0.3},
                          output=["y"])
    assert len(ours) == len(theirs)
    np.testing.assert_allclose(ours["time"], theirs["time"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours["y"], theirs["y"], rtol=0, atol=1e-12)


def test_standard_scenario_is_an_fmpy_input_file_with_the_spec_events():
    s = read_csv(str(ROOT / "scenarios" / "standard.csv"))
    assert s.dtype.names == ("time", "Tc_sec_in", "Te_sec_in", "Tsec_evap_out_ref", "TSH_ref")
    assert s["time"][0] == 0 and s["time"][-1] == 1200
    assert np.all(np.diff(s["time"]) >= 0)
    steps = {float(t) for t, dt in zip(s["time"][1:], np.diff(s["time"])) if dt == 0}
    assert steps == {100.0, 300.0, 450.0, 600.0, 750.0, 900.0}
    last = s[-1]
    assert (last["Tc_sec_in"], last["Te_sec_in"]) == (28.0, -19.8)
    assert (last["Tsec_evap_out_ref"], last["TSH_ref"]) == (-0.1, -2.5)
