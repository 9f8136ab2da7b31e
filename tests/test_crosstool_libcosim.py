"""A second, independent importer: the Open Simulation Platform's libcosim (over the FMI Library),
through libcosimpy (pinned in tests/requirements.txt), on every FMU we ship (issue 15, item 6).

Each FMU runs on its cross-check inputs (tests/crosscheck/<Model>/<Model>_in.csv) under
libcosim's fixed-step master: start values as initial values, the inputs through an override
manipulator before each step (libcosim applies manipulators when a step commences, so the input
held over the step t -> t + h is the value at t, as fmpy and the harness hold it), the outputs
from a time-series observer. libcosim keeps time in integer nanoseconds, so its step sizes are
exact where fmpy's `t0 + n h` rounds: the results may differ by round-off only, and must agree
with the committed reference (made by the harness, reproduced by fmpy) to 1e-9.

The rows compared are those after each step (t = h .. stop): libcosimpy 0.0.6 trims a
time-series read by counting zero step numbers, so a read that includes step 0 (the values
after initialization) silently loses its last sample; steps 1..n are read instead.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "crosscheck"))

import crosstool as ct  # noqa: E402
from cases import CASES  # noqa: E402

import libcosimpy  # noqa: E402,F401  (a missing package is a failure, never a skip)

from libcosimpy.CosimEnums import CosimVariableType  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimManipulator import CosimManipulator  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

MODELS = list(CASES)
ATOL = RTOL = 1e-9


def _value_at(table: np.ndarray, name: str, t: float) -> float:
    """The input held from t on: the last row at or before t (the later of two rows at one time)."""
    i = np.searchsorted(table["time"], t + 1e-9, side="right") - 1
    return float(table[name][max(i, 0)])


def run_libcosim(model: str) -> np.ndarray:
    from fmpy import read_model_description
    from fmpy.util import read_ref_opt_file

    log_output_level(CosimLogLevel.ERROR)
    case = CASES[model]
    files = ct.case_files(model)
    opts = read_ref_opt_file(str(files["opt"]))
    step, stop = opts["StepSize"], opts["StopTime"]
    n = int(round(stop / step))
    fmu = ct.fmu_path(model)
    md = read_model_description(str(fmu))
    var = {v.name: v for v in md.modelVariables}
    inputs = ct.read_csv(files["in"])
    in_names = [c for c in inputs.dtype.names if c != "time"]
    outputs = ct.output_names(md)

    ex = CosimExecution.from_step_size(step_size=int(round(step * 1e9)))
    slave = CosimLocalSlave(fmu_path=str(fmu), instance_name=model)
    i = ex.add_local_slave(local_slave=slave)
    assert i >= 0, f"libcosim cannot load {fmu}"
    manip = CosimManipulator.create_override()
    assert ex.add_manipulator(manipulator=manip)
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    assert ex.add_observer(observer=obs)
    for name, value in case.start_values.items():
        v = var[name]
        if v.type == "Real":
            ex.real_initial_value(i, v.valueReference, float(value))
        elif v.type in ("Integer", "Enumeration"):
            ex.integer_initial_value(i, v.valueReference, int(value))
        elif v.type == "Boolean":
            ex.boolean_initial_value(i, v.valueReference, bool(value))
        else:
            ex.string_initial_value(i, v.valueReference, str(value))
    for name in in_names:
        ex.real_initial_value(i, var[name].valueReference, _value_at(inputs, name, 0.0))
    def is_int(name):
        return var[name].type in ("Integer", "Enumeration")

    for name in outputs:
        kind = CosimVariableType.INTEGER if is_int(name) else CosimVariableType.REAL
        obs.start_time_series(i, value_reference=var[name].valueReference, variable_type=kind)
    in_vrs = [var[name].valueReference for name in in_names]
    for k in range(n):
        t = k * step
        if in_vrs:
            manip.slave_real_values(i, in_vrs, [_value_at(inputs, name, t) for name in in_names])
        assert ex.step(step_count=1), f"libcosim step {k} (t = {t}) failed"
    rows: dict[int, dict[str, float]] = {}
    for name in outputs:
        read = obs.time_series_integer_samples if is_int(name) else obs.time_series_real_samples
        times, steps, values = read(
            i, value_reference=var[name].valueReference, from_step=1, sample_count=n)
        for s, tns, y in zip(steps, times, values):
            assert abs(tns * 1e-9 - s * step) < 1e-9, (s, tns)
            rows.setdefault(s, {})[name] = y
    have = sorted(s for s in rows if len(rows[s]) == len(outputs))
    assert have == list(range(1, n + 1)), f"libcosim recorded steps {have[:3]}..{have[-3:]}"
    out = np.zeros(len(have), dtype=[("time", np.float64), *[(o, np.float64) for o in outputs]])
    for j, s in enumerate(have):
        out["time"][j] = s * step
        for o in outputs:
            out[o][j] = rows[s][o]
    return out


_RUNS: dict = {}


def _run(model):
    if model not in _RUNS:
        _RUNS[model] = run_libcosim(model)
    return _RUNS[model]


@pytest.mark.parametrize("model", MODELS)
def test_libcosim_reproduces_the_crosscheck_reference(model):
    from fmpy import read_model_description

    res = _run(model)
    ref = ct.read_csv(ct.case_files(model)["ref"])
    outputs = ct.output_names(read_model_description(str(ct.fmu_path(model))))
    # the rows libcosim recorded (every step from the first on)
    keep = np.isin(np.round(ref["time"], 9), np.round(res["time"], 9))
    assert keep.sum() == len(res) == len(ref) - 1, (keep.sum(), len(res), len(ref))
    c = ct.assert_close(res, ct.columns_of(ref[keep], outputs), outputs, ATOL, RTOL,
                        "libcosim", f"{model}_ref.csv")
    print(f"{model}: libcosim vs reference, max |diff| {c.max_abs}")


def test_libcosim_first_order_lag_matches_the_closed_form():
    """An expectation from neither tool: dy/dt = (k u - y)/T with u piecewise constant."""
    case = CASES["FirstOrderLag"]
    res = _run("FirstOrderLag")
    k, T = case.start_values["k"], case.start_values["T"]
    bps = case.inputs["u"]
    y, t_prev, expect = 0.0, 0.0, {}
    grid = np.round(np.arange(0, case.stop + 1e-9, case.step), 9)
    for t in grid[1:]:
        u = [v for (tb, v) in bps if tb <= t_prev + 1e-9][-1]
        y = k * u + (y - k * u) * np.exp(-(t - t_prev) / T)
        expect[t] = y
        t_prev = t
    for t, yv in zip(np.round(res["time"], 9), res["y"]):
        if t in expect:
            assert abs(yv - expect[t]) < 1e-9, (t, yv, expect[t])
