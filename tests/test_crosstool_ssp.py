"""The shipped SSP (target/fmu/PID2018.ssp) under fmpy's SSP master and the harness (issue 6,
item 2a).

fmpy 0.3.32's fmpy.ssp.simulation.simulate_ssp is a Jacobi scheme: every component steps with
the connector values of the previous step, then all connections are copied. It differs from
`harness simulate --algorithm jacobi` in three ways that are not numerical noise, each checked
or cancelled here:
1. Initialization: fmpy sets every connector to 0.0, leaves Initialization Mode without setting
   any input and applies those zeros at the first step. On our system that sends
   Tc_sec_in = 0 degC to the plant, which refuses it (outside its property tables), so the shipped
   SSP cannot run under fmpy's master as it is (test_fmpy_ssp_master_zeroes_the_connectors).
   The harness initializes consistently (external inputs at t0, then outputs to inputs in the
   order of the InitialUnknowns dependencies).
2. External inputs reach a component through a connection copied after the step: one step late.
3. fmpy labels the values after the step t -> t + h with t.
fmpy also ignores the SSP's ParameterBindings (it applies only a parameter set passed by hand).
With 1 to 3 removed and the bindings applied, fmpy's own stepping code (its do_step and its
connection update, in its order) gives the harness's Jacobi results bit for bit:
test_fmpy_ssp_stepping_is_the_harness_jacobi_step. Why both differ from the harness's default
(Gauss-Seidel) is shown exactly in test_gauss_seidel_and_jacobi_differ_by_one_step_of_command_delay.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "crosscheck"))

import crosstool as ct  # noqa: E402
import ssp_master  # noqa: E402

STOP, STEP = 1200.0, 1.0
LOOP_SIGNALS = ["plant.Tsec_evap_out", "plant.TSH", "controller.Av", "controller.N"]


@pytest.fixture(scope="module")
def ssp():
    return ct.ssp_path()


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    return tmp_path_factory.mktemp("crosstool_ssp")


@pytest.fixture(scope="module")
def scenario(work):
    return ct.write_absolute_standard_scenario(work / "standard_abs.csv")


@pytest.fixture(scope="module")
def harness_jacobi(ssp, scenario, work):
    return ct.harness_simulate(ssp, work / "jacobi.csv", 0.0, STOP, STEP, in_csv=scenario,
                               algorithm="jacobi")


def test_the_ssp_passes_fmpys_ssd_schema(ssp):
    from fmpy.ssp.ssd import read_ssd

    # read_ssd validates against the SSD schema fmpy bundles and raises on a violation.
    ssd = read_ssd(str(ssp), validate=True)
    names = {c.name for c in ssd.system.connectors}
    assert {"Tsec_evap_out_ref", "TSH_ref", "Tc_sec_in", "Te_sec_in"} <= names


def test_fmpy_ssp_master_zeroes_the_connectors(ssp, scenario, capfd, monkeypatch):
    """Difference 1, as fmpy does it: its first step sets 0.0 on every connected input,
    whatever the scenario says. Recorded by spying on fmpy's own set_value; our plant refuses
    the first value outside its tables (Tc_sec_in = 0 degC), which ends fmpy's run there."""
    from fmpy.fmi1 import FMICallException
    from fmpy.ssp import simulation as fs

    calls = []
    original = fs.set_value

    def spy(component, name, value):
        calls.append((component.name, name, value))
        return original(component, name, value)

    monkeypatch.setattr(fs, "set_value", spy)
    refused = None
    try:
        ssp_master.fmpy_simulate_ssp(ssp, ct.read_csv(scenario), STEP, STEP)
    except FMICallException as e:
        refused = e
    assert calls, "fmpy set no input at its first step"
    assert all(v == 0.0 for _, _, v in calls), f"first-step inputs were not all zero: {calls}"
    # the scenario's own values at t = 0 are far from zero (e.g. Tc_sec_in = 30 degC)
    sc = ct.read_csv(scenario)
    assert sc["Tc_sec_in"][0] == 30.0 and sc["TSH_ref"][0] > 10.0
    if refused is not None:
        assert refused.function == "fmi2SetReal"
        log = capfd.readouterr().out
        comp, name, _ = calls[-1]
        assert name in log, f"the {comp} refused {name} = 0 without saying so; log:\n{log}"


def test_fmpy_ssp_stepping_is_the_harness_jacobi_step(ssp, scenario, harness_jacobi):
    ours = ssp_master.fmpy_ssp_consistent(ssp, ct.read_csv(scenario), STOP, STEP)
    c = ct.assert_close(ours, harness_jacobi, LOOP_SIGNALS, 0.0, 0.0,
                        "fmpy SSP stepping (consistent init)", "harness --algorithm jacobi")
    assert max(c.max_abs.values()) == 0.0
    # The run exercised the loop: the references move and the commands follow.
    assert np.ptp(harness_jacobi["controller.N"]) > 0.1


def _replay_plant(work, name, run, scenario_csv, shift):
    """Feed the plant alone, through `fmpy simulate`, with the commands a closed-loop run
    recorded, held over each step: the command applied over [t_k, t_k+1) is the one recorded
    at row k + shift. Returns the plant's outputs."""
    t = run["time"]
    sc = ct.read_csv(scenario_csv)
    cmds = {n: run[f"controller.{n}"] for n in ("Av", "N")}
    dist = {n: np.interp(t, sc["time"], sc[n]) for n in ("Tc_sec_in", "Te_sec_in")}
    for n, v in dist.items():
        # the scenario's disturbance steps sit on the grid: take the value after each step
        for ts, vs in zip(sc["time"], sc[n], strict=True):
            v[t >= ts] = vs
    table = {"time": [], "Av": [], "N": [], "Tc_sec_in": [], "Te_sec_in": []}
    for k in range(len(t) - 1):
        for tt in (t[k], t[k + 1]):  # two rows per step: a held value, steps on the grid
            table["time"].append(tt)
            for n in ("Av", "N"):
                table[n].append(cmds[n][k + shift])
            for n in dist:
                table[n].append(dist[n][k])
    path = work / f"replay_{name}.csv"
    ct.write_csv(path, {n: np.array(v) for n, v in table.items()})
    opts = {"StartTime": 0.0, "StopTime": float(t[-1]), "StepSize": STEP, "RelTol": 1e-6}
    return ct.fmpy_simulate_cli(ct.fmu_path(ct.PLANT), opts, work / f"replay_{name}_out.csv", in_csv=path)


def test_gauss_seidel_and_jacobi_differ_by_one_step_of_command_delay(ssp, scenario, work, harness_jacobi):
    """Why fmpy's masters (both Jacobi) and the harness's default (Gauss-Seidel, controller
    first) give different closed loops, shown exactly: replaying each run's recorded commands
    into the plant alone reproduces that run's plant outputs bit for bit when the plant gets,
    over [t_k, t_k+1), the command recorded at t_k+1 (Gauss-Seidel: computed from y(t_k) in the
    same step) or the one recorded at t_k (Jacobi: the previous step's, one step late)."""
    gs = ct.harness_simulate(ssp, work / "gs.csv", 0.0, STOP, STEP, in_csv=scenario)
    for name, run, shift in (("gauss_seidel", gs, 1), ("jacobi", harness_jacobi, 0)):
        replay = _replay_plant(work, name, run, scenario, shift)
        for n in ("Tsec_evap_out", "TSH"):
            assert np.array_equal(replay[n], run[f"plant.{n}"]), (
                f"{name}: the plant fed the commands of row k + {shift} does not reproduce "
                f"plant.{n} (max diff {np.max(np.abs(replay[n] - run[f'plant.{n}'])):.3e})"
            )
    # and the two runs are different closed loops
    assert not np.allclose(gs["plant.TSH"], harness_jacobi["plant.TSH"], rtol=0, atol=1e-6)
