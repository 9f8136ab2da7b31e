"""The user's path for their own controller (README, "Your own controller"): the example
scripts/custom_controller.py runs a Python PI against the plant FMU under fmpy, and
`harness score` scores the file it writes. The scores are checked against the benchmark's
indices computed in Python (crosscheck/benchmark_indices.py, independent of the Rust code) on
that file and on C1's run written by the harness."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent / "crosscheck"))

import benchmark_indices as bi  # noqa: E402
import crosstool as ct  # noqa: E402

SCRIPT = ct.ROOT / "scripts" / "custom_controller.py"


def test_example_controller_runs_and_harness_score_agrees_with_python(tmp_path):
    run_csv = tmp_path / "my_run.csv"
    p = subprocess.run([sys.executable, str(SCRIPT), "--plant", str(ct.fmu_path(ct.PLANT)),
                        "--out", str(run_csv)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    run = ct.read_csv(run_csv)
    t = run["time"]
    assert len(t) == 1201 and t[0] == 0.0 and t[-1] == 1200.0
    # the references start at the plant's steady outputs and follow the scenario's offsets
    assert run["TSH_ref"][0] == run["TSH"][0]
    assert run["TSH_ref"][t == 600.0][0] - run["TSH_ref"][0] == -5.0
    # the example's PI tracks: TSH back within 0.2 K of its reference before each next step
    for t_end in (599.0, 899.0, 1200.0):
        e = abs(run["TSH_ref"][t == t_end][0] - run["TSH"][t == t_end][0])
        assert e < 0.2, f"|e2| = {e} at {t_end} s"
    assert np.all((run["Av"] >= 10.0) & (run["Av"] <= 100.0))
    assert np.all((run["N"] >= 30.0) & (run["N"] <= 50.0))

    # C1's run, written by the harness, is the reference for the Python indices
    out = tmp_path / "c1"
    ct.run_harness(["learn", "--plant", ct.fmu_path(ct.PLANT), "--controller",
                    ct.fmu_path(ct.CONTROLLER), "--lffc", 0, "-n", 1, "--out", out], timeout=300)
    c1 = ct.read_csv(next(out.glob("iteration_*.csv")))
    ref_abs = bi.absolute(*bi.trial_from_result(c1, y1="plant.Tsec_evap_out", y2="plant.TSH",
                                                u1="controller.Av", u2="controller.N"))
    rel = bi.relative(bi.absolute(*bi.trial_from_result(run)), ref_abs)
    expect = bi.combined(rel)

    score = tmp_path / "score.json"
    ct.run_harness(["score", run_csv, "--plant", ct.fmu_path(ct.PLANT), "--controller",
                    ct.fmu_path(ct.CONTROLLER), "--json", score], timeout=300)
    got = json.loads(score.read_text())
    assert abs(got["J"] - expect) <= 1e-12, (got["J"], expect)
    for name, v in zip(bi.NAMES, rel, strict=True):
        assert abs(got["indices"][name] - v) <= 1e-12, name
    assert 0.0 < got["J"] < 10.0


def test_example_reports_a_plant_that_leaves_its_region_and_keeps_the_rows(tmp_path, monkeypatch):
    """A controller that shuts the valve and runs the compressor flat out against 60 degC air
    (from 10 s on) drives the condensing pressure past the property tables (the revision-2 plant runs a starved
    evaporator at 30 degC air): the plant ends the step with fmi2Discard; the example says so,
    exits non-zero, and writes the rows so far."""
    import importlib.util

    import pytest

    spec = importlib.util.spec_from_file_location("custom_controller", SCRIPT)
    cc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(cc)
    pi_step = cc.MyController.step
    del pi_step
    monkeypatch.setattr(cc.MyController, "step", lambda self, t, r, y: (10.0, 50.0))
    hot = tmp_path / "hot_air.csv"
    hot.write_text("time,Tc_sec_in,Te_sec_in,Tsec_evap_out_ref,TSH_ref\n"
                   "0,30,-20,0,0\n10,30,-20,0,0\n10,60,-20,0,0\n1200,60,-20,0,0\n")
    out = tmp_path / "shut.csv"
    with pytest.raises(SystemExit) as e:
        cc.run(ct.fmu_path(ct.PLANT), hot, out, None)
    assert "the plant ended the run" in str(e.value) and "discard" in str(e.value), e.value
    rows = ct.read_csv(out)
    assert 2 < len(rows["time"]) < 1200 and np.all(rows["Av"] == 10.0)


def _run_script(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True,
                          text=True, timeout=300)


def test_an_absolute_scenario_is_refused_in_one_line_and_nothing_is_written(tmp_path):
    # the scenario the harness makes absolute for this plant: what fmpy users would pass
    absolute = tmp_path / "absolute.csv"
    ct.run_harness(["absolute-scenario", "--plant", ct.fmu_path(ct.PLANT), "--controller",
                    ct.fmu_path(ct.CONTROLLER), "-o", absolute], timeout=300)
    out = tmp_path / "run.csv"
    p = _run_script("--plant", ct.fmu_path(ct.PLANT), "--scenario", absolute, "--out", out)
    assert p.returncode == 1, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr
    assert "looks like an absolute reference" in lines[0] and "offsets" in lines[0], lines[0]
    assert not out.exists()


def test_bad_plants_and_scenarios_are_reported_in_one_line(tmp_path):
    not_fmu = tmp_path / "broken.fmu"
    not_fmu.write_text("not a zip")
    bad_cols = tmp_path / "cols.csv"
    bad_cols.write_text("time,Tc_sec_in\n0,30\n10,30\n")
    out = tmp_path / "run.csv"
    for args, needle in [
        (["--plant", tmp_path / "missing.fmu"], "no such file"),
        (["--plant", not_fmu], "not an FMU"),
        (["--plant", ct.fmu_path(ct.CONTROLLER)], "is it the plant?"),
        (["--plant", ct.fmu_path(ct.PLANT), "--scenario", bad_cols], "Tsec_evap_out_ref"),
        (["--plant", ct.fmu_path(ct.PLANT), "--scenario", tmp_path / "none.csv"],
         "no such file"),
    ]:
        p = _run_script(*args, "--out", out)
        lines = p.stderr.strip().splitlines()
        assert p.returncode == 1 and len(lines) == 1, (args, p.stderr)
        assert lines[0].startswith("error: ") and needle in lines[0], (args, lines[0])
        assert not out.exists()
