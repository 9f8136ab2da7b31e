"""PidLffcController.fmu under fmpy (issue 4): validation, learning across `fmpy simulate` runs
through a memory file, refusal of bad memory files, early stop, and FMU-state restore.

Expected values are derived by hand (see tests/data/controller/README.md): with TSH held 1 K above
its reference, and C1's TSH loop set by the test to Kp = -20 * 25/24 %/K and Ti = 25 s (so the
expectation does not move when the defaults are retuned), the derivative sees a constant
measurement and stays 0, so the valve command of trial j at sample k is

    Av^j(k) = min(100, 48.79 + u_F^j(k) + (125/6)(1 + k/25))

(the integrator holds once the command saturates and u_F^j never decreases in k), and the LPF
learning law with tau = 0, gamma = 0.1 gives u_F^(j+1) = u_F^j + 0.1 (Av^j - 48.79 - u_F^j); on the
saturated tail u_F^j = 51.21 (1 - 0.9^(j-1)).

The FMU is target/fmu/PidLffcController.fmu (scripts/build-fmus.sh), or $CONTROLLER_FMU. A missing
FMU is a failure, never a skip.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "controller"
INPUT = DATA / "constant_error_in.csv"

AV_NOM, N_NOM = 48.79, 36.45
KP_E = 20.0 * 25.0 / 24.0  # Kp * e with Kp = -20 * 25/24 %/K and e = -1 K
TI = 25.0
# The test's own TSH-loop gains (start values), independent of the shipped defaults.
GAINS = ("C1_TSH_Kp", repr(-KP_E), "C1_TSH_Ti", repr(TI))
GAMMA = 0.1
TOL = 1e-9


@pytest.fixture(scope="module")
def fmu() -> str:
    path = Path(os.environ.get("CONTROLLER_FMU", ROOT / "target" / "fmu" / "PidLffcController.fmu"))
    if not path.exists():
        pytest.fail(f"missing {path}: build it with scripts/build-fmus.sh (or set CONTROLLER_FMU)")
    return str(path)


def fmpy_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fmpy.cli", *args], capture_output=True, text=True, timeout=300
    )


def simulate_cli(fmu: str, memory: Path, out: Path, *extra: str) -> np.ndarray:
    r = fmpy_cli(
        "simulate", fmu,
        "--input-file", str(INPUT),
        "--output-interval", "1",
        "--start-values", "lffc", "2", "tau", "0", "gamma", str(GAMMA), "memory_file", str(memory),
        *GAINS,
        "--output-file", str(out),
        *extra,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    from fmpy.util import read_csv

    return read_csv(str(out))


def samples(result: np.ndarray, name: str) -> np.ndarray:
    """Per-sample values: fmpy's row at t = k+1 holds the output of DoStep(k, 1), i.e. u(k)."""
    return np.asarray(result[name][1:], dtype=float)


def test_fmpy_validate_finds_no_problem(fmu):
    r = fmpy_cli("validate", fmu)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "No problems found" in r.stdout


def test_three_trials_learn_as_the_update_law_predicts(fmu, tmp_path):
    memory = tmp_path / "memory.bin"
    k = np.arange(1200, dtype=float)
    u_f = np.zeros(1200)
    runs = []
    for j in (1, 2, 3):
        res = simulate_cli(fmu, memory, tmp_path / f"trial{j}.csv")
        assert memory.exists()
        assert np.all(res["iteration"] == j)
        # The value fmpy reads in Initialization Mode is the first step's output u(0).
        for name in ("Av", "Av_fb", "Av_ff", "N"):
            assert res[name][0] == res[name][1], name
        av = np.minimum(100.0, AV_NOM + u_f + KP_E * (1.0 + k / TI))
        np.testing.assert_allclose(samples(res, "Av_ff"), u_f, atol=TOL)
        np.testing.assert_allclose(samples(res, "Av"), av, atol=TOL)
        np.testing.assert_allclose(samples(res, "Av_fb"), av - AV_NOM - u_f, atol=TOL)
        # No Tsec_evap_out error: the compressor stays at nominal and nothing is learned there.
        assert np.all(samples(res, "N") == N_NOM)
        assert np.all(samples(res, "N_fb") == 0.0) and np.all(samples(res, "N_ff") == 0.0)
        # Saturated tail in closed form.
        assert math.isclose(samples(res, "Av_ff")[-1], 51.21 * (1 - 0.9 ** (j - 1)), abs_tol=TOL)
        runs.append(res)
        u_f = u_f + GAMMA * (av - AV_NOM - u_f)
    # The feedforward takes over: the feedback's share falls from trial to trial.
    fb = [np.abs(samples(r, "Av_fb")).sum() for r in runs]
    assert fb[0] > fb[1] > fb[2]


def _first_trial(fmu, tmp_path) -> Path:
    memory = tmp_path / "memory.bin"
    simulate_cli(fmu, memory, tmp_path / "trial1.csv")
    return memory


def simulate_cli_fails(fmu: str, memory: Path, lffc: int) -> str:
    """An `fmpy simulate` run that must fail; returns its output. Run in a subprocess: fmpy's
    native log proxy keeps a process-wide callback, so in-process failures can outlive a test."""
    r = fmpy_cli(
        "simulate", fmu, "--input-file", str(INPUT), "--output-interval", "1",
        "--start-values", "lffc", str(lffc), "tau", "0", "memory_file", str(memory),
        "--output-file", str(memory.parent / "failed.csv"),
    )
    assert r.returncode != 0, "simulation must fail"
    return r.stdout + r.stderr


@pytest.mark.parametrize("damage", ["flip", "truncate"])
def test_bad_memory_file_is_an_error_at_initialization_and_left_unchanged(fmu, tmp_path, damage):
    memory = _first_trial(fmu, tmp_path)
    data = bytearray(memory.read_bytes())
    if damage == "flip":
        data[len(data) // 2] ^= 0x01
    else:
        data = data[: len(data) // 2]
    memory.write_bytes(bytes(data))
    out = simulate_cli_fails(fmu, memory, lffc=2)
    assert "fmi2ExitInitializationMode" in out and "memory.bin" in out, out
    assert ("checksum" if damage == "flip" else "truncated") in out, out
    assert memory.read_bytes() == bytes(data)


def test_a_trial_too_long_to_hold_and_an_unwritable_memory_file_fail_at_initialization(
    fmu, tmp_path
):
    # 4e9 samples once aborted the host process (a 32 GB allocation); the unwritable memory file
    # once failed only at fmi2Terminate, after the trial, losing its update.
    for extra, expect in [
        (("trial_length", "4e9", "memory_file", str(tmp_path / "m.bin")), "at most 1000000"),
        (("memory_file", str(tmp_path / "no-dir" / "m.bin")), "lock file"),
    ]:
        r = fmpy_cli(
            "simulate", fmu, "--input-file", str(INPUT), "--output-interval", "1",
            "--start-values", "lffc", "2", "tau", "0", *extra,
            "--output-file", str(tmp_path / "failed.csv"),
        )
        out = r.stdout + r.stderr
        # fmpy reports the FMU's error (exit 1), not a signal (negative: the process died)
        assert r.returncode == 1, out
        assert "fmi2ExitInitializationMode" in out and expect in out, out
    assert not (tmp_path / "no-dir").exists()


def test_mismatched_memory_file_is_refused(fmu, tmp_path):
    memory = _first_trial(fmu, tmp_path)
    before = memory.read_bytes()
    out = simulate_cli_fails(fmu, memory, lffc=1)  # learned with LPF, loaded for BSN
    assert "another setup" in out, out
    assert memory.read_bytes() == before


def test_trial_stopped_at_half_time_leaves_the_memory_unchanged(fmu, tmp_path):
    memory = _first_trial(fmu, tmp_path)
    before = memory.read_bytes()
    res = simulate_cli(fmu, memory, tmp_path / "half.csv", "--stop-time", "600")
    assert res["time"][-1] == pytest.approx(600.0)
    assert np.all(res["iteration"] == 2)
    assert memory.read_bytes() == before
    # The next complete run is still trial 2.
    res = simulate_cli(fmu, memory, tmp_path / "trial2.csv")
    assert np.all(res["iteration"] == 2)
    assert memory.read_bytes() != before


def test_state_restore_mid_trial_two_reproduces_the_rest_exactly(fmu, tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    memory = _first_trial(fmu, tmp_path)
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [vr[n] for n in ("Av", "N", "Av_fb", "N_fb", "Av_ff", "N_ff")]
    unzipped = extract(fmu)

    def instance(name):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        s.instantiate()
        return s

    def step(s, k):
        t = float(k)
        s.setReal([vr["Tsec_evap_out"], vr["TSH"]],
                  [-22.6 + 0.05 * math.sin(t / 40.0), 14.7 + 0.6 * math.sin(t / 25.0)])
        s.setReal([vr["TSH_ref"]], [14.7 if k < 300 else 12.2])
        s.doStep(currentCommunicationPoint=t, communicationStepSize=1.0)
        return s.getReal(outs)

    a = instance("a")
    a.setupExperiment(startTime=0.0, stopTime=1200.0)
    a.setInteger([vr["lffc"]], [2])
    a.setReal([vr["tau"]], [0.0])  # as learned in trial 1
    a.setString([vr["memory_file"]], [str(memory)])
    a.enterInitializationMode()
    a.exitInitializationMode()
    assert a.getInteger([vr["iteration"]]) == [2]
    for k in range(600):
        step(a, k)
    state = a.getFMUstate()
    blob = a.serializeFMUstate(state)
    rest = [step(a, k) for k in range(600, 1200)]
    assert any(r[4] != 0.0 for r in rest), "trial 2 applies a learned feedforward"

    a.setFMUstate(state)
    assert [step(a, k) for k in range(600, 1200)] == rest
    a.terminate()
    learned_a = memory.read_bytes()

    b = instance("b")
    b.setFMUstate(b.deSerializeFMUstate(blob))
    assert [step(b, k) for k in range(600, 1200)] == rest
    b.terminate()
    # The restored run learns the same trial-3 memory, byte for byte.
    assert memory.read_bytes() == learned_a
    for s in (a, b):
        s.freeInstance()


def test_steps_of_two_samples_equal_single_samples_and_complete_the_trial(fmu, tmp_path):
    """Without --output-interval fmpy steps 2 s here (stopTime/stepSize > 1000): each step takes
    two samples with held inputs; the output after DoStep(t, 2) is u(t + 1)."""
    single = simulate_cli(fmu, tmp_path / "a.bin", tmp_path / "single.csv")
    memory = tmp_path / "b.bin"
    r = fmpy_cli(
        "simulate", fmu, "--input-file", str(INPUT),
        "--start-values", "lffc", "2", "tau", "0", "memory_file", str(memory), *GAINS,
        "--output-file", str(tmp_path / "double.csv"),
    )
    assert r.returncode == 0, r.stdout + r.stderr
    from fmpy.util import read_csv

    double = read_csv(str(tmp_path / "double.csv"))
    assert double["time"][1] == pytest.approx(2.0)
    # Row at t = 2 m holds u(2 m - 1), the same as the single-step run's row at t = 2 m.
    np.testing.assert_array_equal(double["Av"][1:], single["Av"][2::2])
    # A complete trial: the memory is written and learned the same as with single steps.
    assert memory.read_bytes() == (tmp_path / "a.bin").read_bytes()


def test_half_steps_sample_once_per_ts_and_hold_between(fmu, tmp_path):
    """Steps of Ts/2 (a master halving a discarded step): one sample per instant, with the output
    held in between. The step [k, k + 1/2) takes the sample at k, the row at k + 1/2 shows
    Av(k) = min(100, 48.79 + (125/6)(1 + k/25)) (module doc), and [k + 1/2, k + 1) changes
    nothing."""
    out = tmp_path / "half.csv"
    r = fmpy_cli(
        "simulate", fmu, "--input-file", str(INPUT), "--output-interval", "0.5",
        "--start-values", *GAINS, "--output-file", str(out),
    )
    assert r.returncode == 0, r.stdout + r.stderr
    from fmpy.util import read_csv

    res = read_csv(str(out))
    t, av = res["time"], res["Av"]
    checked = 0
    for i in range(1, len(t) - 1, 2):
        k = t[i] - 0.5
        assert k == pytest.approx(round(k))
        expected = min(100.0, AV_NOM + (125.0 / 6.0) * (1.0 + round(k) / 25.0))
        assert av[i] == pytest.approx(expected, abs=TOL), (t[i], av[i], expected)
        assert av[i + 1] == av[i], "the output holds between sample instants"
        checked += 1
    assert checked >= 20


def test_bsn_learning_from_fmpy_runs(fmu, tmp_path):
    """lffc = 1 (m = 9, dilation 2): where trial 1's valve feedback is constant (saturated tail,
    from k = 37 on) the BSN reproduces it exactly once the nodes' supports lie inside the tail
    (k >= 37 + 18), so there u_F^2 = 0.1 * 51.21; and the first sample's command is bumpless."""
    memory = tmp_path / "bsn.bin"
    runs = []
    for j in (1, 2):
        out = tmp_path / f"bsn{j}.csv"
        r = fmpy_cli(
            "simulate", fmu, "--input-file", str(INPUT), "--output-interval", "1",
            "--start-values", "lffc", "1", "memory_file", str(memory), *GAINS,
            "--output-file", str(out),
        )
        assert r.returncode == 0, r.stdout + r.stderr
        from fmpy.util import read_csv

        runs.append(read_csv(str(out)))
    assert np.all(runs[1]["iteration"] == 2)
    tail = samples(runs[1], "Av_ff")[37 + 18:]
    np.testing.assert_allclose(tail, GAMMA * (100.0 - AV_NOM), atol=TOL)
    ramp_ff = samples(runs[1], "Av_ff")[:37]
    assert np.all(ramp_ff > 0.0) and np.all(ramp_ff < GAMMA * (100.0 - AV_NOM))


def test_two_concurrent_fmpy_learning_runs_never_lose_a_trial(fmu, tmp_path):
    """Two `fmpy simulate` processes learning from one memory file at once, several times.
    Either they happen to run one after the other (trials n and n+1), or they overlap and read
    the same trial n: then the first to finish stores n+1 and the other is refused with a clear
    message. A lost update would show as two successful runs of the same trial. The two runs see
    different TSH errors (1 K and 1.5 K), so their memories differ: two identical memories would
    make the second store a harmless no-op (what a restored, re-terminated run does)."""
    from fmpy.util import read_csv

    memory = tmp_path / "memory.bin"
    other = tmp_path / "error_1_5K_in.csv"
    other.write_text(INPUT.read_text().replace(",15.7,", ",16.2,"))
    assert other.read_text() != INPUT.read_text()
    expected_next = 1
    overlapped = 0
    for rnd in range(4):
        procs = []
        for i in range(2):
            out = tmp_path / f"r{rnd}_{i}.csv"
            cmd = [
                sys.executable, "-m", "fmpy.cli", "simulate", fmu,
                "--input-file", str(INPUT if i == 0 else other), "--output-interval", "1",
                "--start-values", "lffc", "2", "tau", "0", "gamma", str(GAMMA),
                "memory_file", str(memory), *GAINS,
                "--output-file", str(out),
            ]
            p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            procs.append((p, out))
        trials = []
        for p, out in procs:
            text, _ = p.communicate(timeout=300)
            if p.returncode == 0:
                trials.append(int(read_csv(str(out))["iteration"][0]))
            else:
                assert "was updated by another run while this one learned" in text, text
                overlapped += 1
        assert trials, "at least one run of the pair stores its trial"
        assert sorted(trials) == list(range(expected_next, expected_next + len(trials))), (rnd, trials)
        expected_next += len(trials)
    # The memory holds every stored trial: the next run prepares the one after them.
    res = simulate_cli(fmu, memory, tmp_path / "after.csv")
    assert int(res["iteration"][0]) == expected_next
    print(f"{overlapped} of 4 pairs overlapped")
