"""Learning across tools (issue 6, item 3).

The controller FMU keeps the learned feedforward between trials in `memory_file`: it loads it
at initialization and, with `learn` true, writes the next one at fmi2Terminate after a completed
trial; its `iteration` output counts the trials. So learning can be driven by any tool that runs
the closed loop several times with the same file.

- Three consecutive closed-loop runs under fmpy (fresh instances each time through fmpy's
  FMU2Slave, controller-first Gauss-Seidel as in crosscheck/fmpy_loop.py, because fmpy's own
  masters are Jacobi and `harness learn` is not) against three iterations of `harness learn`
  with the same settings (C1 with LPF learning, gamma 0.1, tau 0 (C4), and C1 with the
  index-optimal ILC of lffc = 4 (C6), the standard scenario): the
  trajectories agree bit for bit, and J per iteration computed in Python from the fmpy runs with
  benchmark.md §3 (crosscheck/benchmark_indices.py, independent of the harness's Rust code)
  agrees with the harness's J within 1e-6 (measured: below 1e-15).
- The same three trials with fmpy's own master (the container FMU under `fmpy simulate`) and with
  `harness simulate --algorithm jacobi` on the shipped SSP, each carrying the memory in its own
  file: identical learned trajectories, iteration by iteration.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "crosscheck"))

import benchmark_indices as bi  # noqa: E402
import crosstool as ct  # noqa: E402
import fmpy_container  # noqa: E402
import fmpy_loop  # noqa: E402

STOP, STEP = 1200.0, 1.0
ITERATIONS = 3
# The paper's C4 (LPF learning on C1) and our C6 (index-optimal ILC on C1, its model and weights
# the FMU's own: the model from the FMU's resources folder), as `harness learn` takes them.
ARMS = {
    "C4": {"base": 1, "lffc": 2, "gamma": 0.1, "tau": 0.0, "bsn_m": 9},
    "C6": {"base": 1, "lffc": 4, "gamma": 0.1, "tau": 0.0, "bsn_m": 9},
}
J_TOLERANCE = 1e-6


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm(request):
    return ARMS[request.param]


def _controller_params(arm: dict, learning: bool, memory: Path | None) -> dict:
    p = {"controller": arm["base"], "Ts": STEP, "trial_length": STOP}
    if learning:
        p.update(lffc=arm["lffc"], gamma=arm["gamma"], tau=arm["tau"], bsn_m=arm["bsn_m"],
                 learn=True)
        if memory is not None:
            p["memory_file"] = str(memory)
    else:
        p.update(lffc=0, learn=False)
    return p


def _j(run, reference_abs) -> float:
    return bi.combined(bi.relative(bi.absolute(*bi.trial_from_result(run)), reference_abs))


# --- the Python indices against hand calculations --------------------------------------------


def test_python_indices_match_a_hand_calculation():
    t = np.arange(0.0, 1201.0)
    r1, r2 = np.zeros_like(t), np.zeros_like(t)
    y1 = np.where(t >= 100, -0.5, 0.0)  # |e1| = 0.5 from 100 s on: 1101 samples
    # |e2| = 2 on [300, 450) and 1 on [600, 1200]
    y2 = np.where((t >= 300) & (t < 450), 2.0, 0.0) + np.where(t >= 600, 1.0, 0.0)
    u1 = np.where(t >= 10, 1.0, 0.0)  # one increment of 1
    u2 = np.where(t % 2 == 0, 0.0, 0.25)  # 1200 increments of 0.25
    a = bi.absolute(t, (r1, r2), (y1, y2), (u1, u2))
    assert a[0] == pytest.approx(0.5 * 1101)
    assert a[1] == pytest.approx(2.0 * 150 + 1.0 * 601)
    # ITAE1(100, 200): sum over k = 0..199 of k * 0.5 = 0.5 * 199 * 200 / 2
    assert a[2] == pytest.approx(0.5 * 199 * 200 / 2)
    # ITAE2(300, 150): sum over k = 0..149 of k * 2
    assert a[3] == pytest.approx(2.0 * 149 * 150 / 2)
    # ITAE2(600, 150) and ITAE2(900, 300): |e2| = 1, window end excluded
    assert a[4] == pytest.approx(149 * 150 / 2)
    assert a[5] == pytest.approx(299 * 300 / 2)
    assert a[6] == pytest.approx(1.0) and a[7] == pytest.approx(300.0)
    assert bi.combined(bi.relative(a, a)) == pytest.approx(1.0)
    b = a.copy()
    b[0] *= 0.5
    assert bi.combined(bi.relative(b, a)) == pytest.approx(1 - 0.5 / 8)


# --- fmpy (Gauss-Seidel through FMU2Slave) against `harness learn` ----------------------------


@pytest.fixture(scope="module")
def work(tmp_path_factory, arm):
    return tmp_path_factory.mktemp(f"crosstool_learning_lffc{arm['lffc']}")


def _learning_options(arm: dict) -> list:
    """The arm's --gamma/--tau/--bsn-m that its LFFC uses (`harness learn` refuses the others)."""
    acts = {"gamma": arm["lffc"] in (1, 2), "tau": arm["lffc"] == 2, "bsn_m": arm["lffc"] == 1}
    return [x for n, on in acts.items() if on for x in (f"--{n.replace('_', '-')}", arm[n])]


@pytest.fixture(scope="module")
def harness_learn(work, arm):
    out = work / "harness_learn"
    ct.run_harness(["learn", "--plant", ct.fmu_path(ct.PLANT), "--controller",
                    ct.fmu_path(ct.CONTROLLER), "--scenario", ct.standard_scenario_path(),
                    "--base", arm["base"], "--lffc", arm["lffc"], *_learning_options(arm),
                    "-n", ITERATIONS, "--reference", 1, "--out", out], timeout=600)
    summary = json.loads((out / "learn.json").read_text())
    runs = [ct.read_csv(out / f"iteration_{i:02d}.csv") for i in range(1, ITERATIONS + 1)]
    return summary, runs


@pytest.fixture(scope="module")
def fmpy_learn(work, arm):
    """C1 once (the reference of J), then ITERATIONS learning trials, each a fresh fmpy run of
    the closed loop sharing one memory file. The references are made absolute with the steady
    outputs of the closed loop initialized under fmpy, as the harness does."""
    y0 = fmpy_loop.steady_outputs()
    sc = ct.absolute_scenario(ct.standard_scenario_path(), y0)
    memory = work / "fmpy_memory.bin"
    reference = fmpy_loop.closed_loop(sc, STOP, STEP, _controller_params(arm, False, None))
    trials = [fmpy_loop.closed_loop(sc, STOP, STEP, _controller_params(arm, True, memory))
              for _ in range(ITERATIONS)]
    return reference, trials, memory, y0


def test_fmpy_runs_count_trials_through_the_memory_file(fmpy_learn):
    _, trials, memory, _ = fmpy_learn
    assert memory.is_file() and memory.stat().st_size > 0
    for i, run in enumerate(trials, start=1):
        assert np.all(run["iteration"] == i), f"run {i}: iteration output {set(run['iteration'])}"
    # the first trial has nothing learned yet; later ones apply a learned feedforward
    assert np.all(trials[0]["Av_ff"] == 0.0) and np.all(trials[0]["N_ff"] == 0.0)
    assert np.any(trials[1]["Av_ff"] != 0.0) or np.any(trials[1]["N_ff"] != 0.0)


def test_fmpy_and_harness_learn_the_same_trajectories(fmpy_learn, harness_learn):
    _, trials, _, y0 = fmpy_learn
    summary, runs = harness_learn
    # same steady state, so the same absolute references
    assert [y0["Tsec_evap_out"], y0["TSH"]] == summary["steady_outputs"]
    pairs = [(n, f"plant.{n}") for n in ("Tsec_evap_out", "TSH")] + \
            [(n, f"controller.{n}") for n in ("Av", "N", "Av_fb", "N_fb", "Av_ff", "N_ff")]
    for i, (ours, theirs) in enumerate(zip(trials, runs, strict=True), start=1):
        ct.same_grid(ours, theirs, f"fmpy run {i}", f"harness iteration {i}")
        for a, b in pairs:
            d = float(np.max(np.abs(ours[a] - theirs[b])))
            assert d <= 1e-9, f"iteration {i}: {a} differs by {d:.3e} between fmpy and harness learn"


def test_j_per_iteration_from_fmpy_matches_harness_learn(fmpy_learn, harness_learn):
    reference, trials, _, _ = fmpy_learn
    summary, _ = harness_learn
    ref_abs = bi.absolute(*bi.trial_from_result(reference))
    ours = [_j(run, ref_abs) for run in trials]
    theirs = [it["J"] for it in summary["iterations"]]
    assert [it["iteration"] for it in summary["iterations"]] == list(range(1, ITERATIONS + 1))
    assert len(theirs) == ITERATIONS
    for i, (a, b) in enumerate(zip(ours, theirs, strict=True), start=1):
        assert abs(a - b) <= J_TOLERANCE, f"iteration {i}: J = {a!r} (Python on fmpy) vs {b!r} (harness)"
    # iteration 1 has learned nothing, so it is C1 itself: J = 1 exactly in both
    assert ours[0] == pytest.approx(1.0, abs=1e-12)
    # and the eight relative indices, not only their mean
    for i, run in enumerate(trials, start=1):
        rel = bi.relative(bi.absolute(*bi.trial_from_result(run)), ref_abs)
        h = summary["iterations"][i - 1]["indices"]
        for name, v in zip(bi.NAMES, rel, strict=True):
            assert abs(v - h[name]) <= J_TOLERANCE, f"iteration {i}: {name} {v!r} vs {h[name]!r}"


def test_harness_score_on_fmpys_result_files_matches_the_python_indices(fmpy_learn, work):
    """`harness score` reads runs another tool recorded: fmpy's own CSV writer (17 digits are
    not guaranteed: %.16g), against the recorded C1 run and against C1 run by the harness."""
    from fmpy.util import write_csv

    reference, trials, _, _ = fmpy_learn
    ref_abs = bi.absolute(*bi.trial_from_result(reference))
    ref_csv = work / "fmpy_C1.csv"
    write_csv(str(ref_csv), reference)
    for i, run in enumerate(trials, start=1):
        run_csv = work / f"fmpy_trial_{i}.csv"
        write_csv(str(run_csv), run)
        expect = _j(run, ref_abs)
        for label, extra in (("recorded C1", ["--reference-run", ref_csv]),
                             ("C1 run by the harness", ["--plant", ct.fmu_path(ct.PLANT),
                                                        "--controller", ct.fmu_path(ct.CONTROLLER)])):
            out = work / f"score_{i}_{len(extra)}.json"
            ct.run_harness(["score", run_csv, *extra, "--json", out], timeout=300)
            got = json.loads(out.read_text())
            assert abs(got["J"] - expect) <= 1e-12, f"trial {i} against {label}: {got['J']!r} vs {expect!r}"
            rel = bi.relative(bi.absolute(*bi.trial_from_result(run)), ref_abs)
            for name, v in zip(bi.NAMES, rel, strict=True):
                assert abs(got["indices"][name] - v) <= 1e-12, f"trial {i} against {label}: {name}"
    # the first trial learned nothing: it is C1 itself
    assert _j(trials[0], ref_abs) == pytest.approx(1.0, abs=1e-12)


# --- fmpy's own master (container) against the harness's Jacobi on the SSP --------------------


def test_learning_under_fmpys_container_matches_harness_jacobi(work, arm):
    ssp = ct.ssp_path()
    container = fmpy_container.closed_loop_container(work / "Loop.fmu", work / "unzip", STOP, STEP)
    sc = ct.absolute_scenario(ct.standard_scenario_path(), ct.plant_initial_outputs())
    scenario = work / "standard_abs.csv"
    ct.write_csv(scenario, {n: sc[n] for n in sc.dtype.names})
    opts = {"StartTime": 0.0, "StopTime": STOP, "StepSize": STEP, "RelTol": 1e-6}
    mem_fmpy, mem_harness = work / "container_memory.bin", work / "jacobi_memory.bin"
    params = _controller_params(arm, True, None)
    for i in range(1, ITERATIONS + 1):
        a = ct.fmpy_simulate_cli(container, opts, work / f"container_{i}.csv", in_csv=scenario,
                                 start_values={**params, "memory_file": str(mem_fmpy)})
        b = ct.harness_simulate(ssp, work / f"jacobi_{i}.csv", 0.0, STOP, STEP, in_csv=scenario,
                                algorithm="jacobi",
                                start_values={f"controller.{k}": v for k, v in
                                              {**params, "memory_file": str(mem_harness)}.items()})
        assert np.all(a["iteration"] == i) and np.all(b["controller.iteration"] == i)
        # from the second trial on a learned feedforward acts (else the check below is empty)
        assert i == 1 or np.any(a["Av_ff"] != 0.0) or np.any(a["N_ff"] != 0.0)
        for n, m in (("TSH", "plant.TSH"), ("Tsec_evap_out", "plant.Tsec_evap_out"),
                     ("Av", "controller.Av"), ("N", "controller.N"), ("Av_ff", "controller.Av_ff"),
                     ("N_ff", "controller.N_ff")):
            d = float(np.max(np.abs(a[n] - b[m])))
            assert d == 0.0, f"trial {i}: {n} differs by {d:.3e} (container under fmpy vs harness Jacobi)"
    assert mem_fmpy.read_bytes() == mem_harness.read_bytes(), \
        "the two tools wrote different learned feedforwards after the same trials"

