"""Each FMU on its own under fmpy (issue 6, item 1).

For every case in tests/crosscheck/cases.py:
- `fmpy validate` finds 0 problems;
- the committed cross-check files are well formed (fmpy's own readers accept them and they name
  every input and output of the FMU);
- `fmpy simulate` with <Model>_in.csv and the options of <Model>_ref.opt reproduces
  <Model>_ref.csv (made by `harness simulate`, see scripts/gen-crosscheck.py) within the case's
  tolerance, and fmpy.util.validate_result finds no sample outside its band;
- `harness simulate` on the same files reproduces it too, and fmpy and the harness agree with
  each other run by run (both feed the same inputs at the same communication points to the same
  deterministic FMU, so they must agree to round-off: 1e-9; measured: bit-identical);
- setting every declared parameter start value, as many importers do, changes nothing.
Physics checks on the fmpy run, and the closed form for FirstOrderLag, give expectations that
come from neither tool.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "crosscheck"))

import crosstool as ct  # noqa: E402
from cases import CASES, NOMINAL_PLANT_INPUTS  # noqa: E402

MODELS = list(CASES)

# fmpy and the harness run one FMU with identical call sequences: any difference beyond
# round-off means one tool sets, steps or records differently.
TOOLS_ATOL = 1e-9
TOOLS_RTOL = 1e-9


def _md(model):
    from fmpy import read_model_description

    return read_model_description(str(ct.fmu_path(model)))


def _opts(model):
    from fmpy.util import read_ref_opt_file

    files = ct.case_files(model)
    ct.require(files["opt"], "crosscheck")
    return read_ref_opt_file(str(files["opt"]))


_RUNS: dict = {}


def _run(model: str, tool: str, tmp_root: Path) -> np.ndarray:
    """One run per tool and model per session (the plant run is the slow part)."""
    key = (model, tool)
    if key not in _RUNS:
        case = CASES[model]
        files = ct.case_files(model)
        ct.require(files["in"], "crosscheck")
        out = tmp_root / f"{model}_{tool}.csv"
        opts = _opts(model)
        if tool == "fmpy":
            _RUNS[key] = ct.fmpy_simulate_cli(ct.fmu_path(model), opts, out, in_csv=files["in"],
                                              start_values=case.start_values)
        else:
            _RUNS[key] = ct.harness_simulate(ct.fmu_path(model), out, opts["StartTime"],
                                             opts["StopTime"], opts["StepSize"],
                                             in_csv=files["in"], start_values=case.start_values)
    return _RUNS[key]


@pytest.fixture(scope="module")
def runs_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("crosstool_fmus")


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_validate_finds_no_problem(model):
    p = ct.run_fmpy_cli(["validate", ct.fmu_path(model)], check=False)
    # fmpy's exit code is the number of problems.
    assert p.returncode == 0 and "No problems found" in p.stdout, (
        f"fmpy validate {model}.fmu (exit {p.returncode}):\n{p.stdout}\n{p.stderr}"
    )


@pytest.mark.parametrize("model", MODELS)
def test_crosscheck_files_are_well_formed(model):
    from fmpy.util import read_csv as fmpy_read_csv

    md = _md(model)
    files = ct.case_files(model)
    opts = _opts(model)
    case = CASES[model]
    assert (opts["StartTime"], opts["StopTime"], opts["StepSize"]) == (0.0, case.stop, case.step)
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = ct.output_names(md)
    # fmpy's reader with variable names raises if a column is missing.
    if inputs:
        traj_in = fmpy_read_csv(str(files["in"]), variable_names=inputs)
        t = traj_in["time"]
        assert t[0] == opts["StartTime"] and t[-1] == opts["StopTime"] and np.all(np.diff(t) >= 0)
    ref = fmpy_read_csv(str(files["ref"]), variable_names=outputs)
    n = round((opts["StopTime"] - opts["StartTime"]) / opts["StepSize"]) + 1
    assert len(ref) == n, f"{model}_ref.csv has {len(ref)} rows, the options give {n}"
    for name in outputs:
        assert np.all(np.isfinite(ref[name])), f"{model}_ref.csv: non-finite {name}"


def _against_reference(model, res, ref, outputs, tool):
    case = CASES[model]
    try:
        ct.assert_close(res, ref, outputs, case.atol, case.rtol, tool, f"{model}_ref.csv")
    except AssertionError as e:
        import json

        prov = ct.case_files(model)["provenance"]
        hint = ""
        if prov.exists() and json.loads(prov.read_text()).get("fmu_sha256") != ct.sha256(ct.fmu_path(model)):
            hint = ("\n(the FMU differs from the one the reference was made with: if the change is"
                    " intended, rerun scripts/gen-crosscheck.sh and review the diff)")
        raise AssertionError(f"{e}{hint}") from None


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_simulate_reproduces_the_reference(model, runs_dir):
    from fmpy.util import validate_result

    case = CASES[model]
    md = _md(model)
    outputs = ct.output_names(md)
    ref = ct.read_csv(ct.case_files(model)["ref"])
    res = ct.columns_of(_run(model, "fmpy", runs_dir), outputs)
    _against_reference(model, res, ref, outputs, "fmpy")
    # fmpy's band is built from each signal's own range: a conserved quantity (the plant's
    # charge, constant to 1e-16) gives a zero-width band that flags identical samples, so such
    # signals are left to the exact comparison above.
    banded = [n for n in outputs if np.ptp(ref[n]) > 1e-12 * max(1.0, float(np.max(np.abs(ref[n]))))]
    rel_out = validate_result(ct.columns_of(res, banded), ct.columns_of(ref, banded),
                              stop_time=case.stop)
    assert rel_out <= case.max_outlier_fraction, (
        f"fmpy.util.validate_result: {rel_out:.3%} of the samples of the worst signal lie outside "
        f"the band around {model}_ref.csv"
    )


@pytest.mark.parametrize("model", MODELS)
def test_harness_simulate_reproduces_the_reference(model, runs_dir):
    outputs = ct.output_names(_md(model))
    ref = ct.read_csv(ct.case_files(model)["ref"])
    res = ct.columns_of(_run(model, "harness", runs_dir), outputs)
    _against_reference(model, res, ref, outputs, "harness")


@pytest.mark.parametrize("model", MODELS)
def test_fmpy_and_harness_agree_on_one_fmu(model, runs_dir):
    outputs = ct.output_names(_md(model))
    a = ct.columns_of(_run(model, "fmpy", runs_dir), outputs)
    b = ct.columns_of(_run(model, "harness", runs_dir), outputs)
    ct.assert_close(a, b, outputs, TOOLS_ATOL, TOOLS_RTOL, "fmpy", "harness")


@pytest.mark.parametrize("model", MODELS)
def test_applying_the_declared_start_values_changes_nothing(model, runs_dir):
    """Many importers (Dymola, OMSimulator, Simulink's FMU import, fmpy's container) set every
    parameter's declared start value before initialization. The FMU must then behave exactly as
    with its built-in defaults: each start in modelDescription.xml must be the FMU's default to
    the last bit, and setting a parameter to its current value must not change anything."""
    case = CASES[model]
    files = ct.case_files(model)
    md = _md(model)
    outputs = ct.output_names(md)
    declared = {v.name: v.start for v in md.modelVariables
                if v.causality == "parameter" and v.start is not None}
    plain = ct.columns_of(_run(model, "fmpy", runs_dir), outputs)
    applied = ct.columns_of(
        ct.fmpy_simulate_cli(ct.fmu_path(model), _opts(model), runs_dir / f"{model}_starts.csv",
                             in_csv=files["in"], start_values={**declared, **case.start_values}),
        outputs)
    ct.assert_close(applied, plain, outputs, 0.0, 0.0, "with every declared start value set",
                    "with the FMU's defaults")


# --- expectations from physics and the spec, on the fmpy run ---------------------------------


def _at(res, name, t):
    k = int(np.argmin(np.abs(res["time"] - t)))
    assert abs(res["time"][k] - t) < 1e-9, f"no sample at t = {t}"
    return float(res[name][k])


def test_plant_under_fmpy_starts_at_the_calibrated_point_and_responds_with_the_right_signs(runs_dir):
    res = _run("RefrigerationPlant", "fmpy", runs_dir)
    # benchmark.md §1, revision 2: the published Table 4 point and design point.
    assert abs(_at(res, "Tsec_evap_out", 0.0) - (-22.15)) <= 0.05
    assert abs(_at(res, "TSH", 0.0) - 14.65) <= 0.2
    assert 0.8 <= _at(res, "Pe", 0.0) <= 1.25
    # Condensing: 17.3 bar, the published 16.6 bar plus what an air coil needs (params.rs).
    assert 16.6 <= _at(res, "Pc", 0.0) <= 17.6
    assert 440.0 <= _at(res, "Q_evap", 0.0) <= 470.0
    # The air stream carries the condenser heat: rise = Q_cond / (0.150 kg/s * 1006 J/(kg K)).
    rise = _at(res, "Tc_sec_out", 0.0) - 30.0
    assert rise == pytest.approx(_at(res, "Q_cond", 0.0) / (0.150 * 1006.0), rel=0.01)
    # Started in steady state with nominal inputs: nothing moves before the first step at 50 s.
    for name in ("Tsec_evap_out", "TSH", "Pe", "Pc"):
        assert abs(_at(res, name, 48.0) - _at(res, name, 0.0)) < 1e-6 * max(1.0, abs(_at(res, name, 0.0)))
    # Raising N (50 s) lowers Tsec_evap_out and raises TSH; opening Av (650 s) lowers TSH.
    assert _at(res, "Tsec_evap_out", 648.0) < _at(res, "Tsec_evap_out", 48.0)
    assert _at(res, "TSH", 648.0) > _at(res, "TSH", 48.0)
    assert _at(res, "TSH", 1098.0) < _at(res, "TSH", 648.0)
    # Refrigerant charge is conserved over the run (relative drift below 1e-6).
    q = res["charge"]
    assert np.max(np.abs(q - q[0])) / q[0] < 1e-6
    # (the premise: the run started at the nominal inputs of benchmark.md §1)
    in_csv = ct.read_csv(ct.case_files("RefrigerationPlant")["in"])
    assert {n: in_csv[n][0] for n in NOMINAL_PLANT_INPUTS} == NOMINAL_PLANT_INPUTS


def test_controller_under_fmpy_is_bumpless_and_acts_in_the_right_direction(runs_dir):
    res = _run("PidLffcController", "fmpy", runs_dir)
    # e = 0 until the first reference step at 10 s: the commands stay at the nominal inputs.
    for t in np.arange(0.0, 10.0):
        assert _at(res, "Av", t) == pytest.approx(48.79, abs=1e-9)
        assert _at(res, "N", t) == pytest.approx(36.45, abs=1e-9)
    # TSH reference lowered at 10 s: opening the valve lowers TSH, so Av rises.
    assert _at(res, "Av", 12.0) > 48.79
    # Tsec_evap_out reference lowered at 40 s: raising N lowers it, so N rises.
    assert _at(res, "N", 42.0) > _at(res, "N", 39.0)
    # No learning in this case: the learned part stays zero and the trial counter at 1.
    assert np.all(res["Av_ff"] == 0.0) and np.all(res["N_ff"] == 0.0)
    assert np.all(res["iteration"] == 1)


def first_order_lag_exact(t, breakpoints, k, T, y0=0.0):
    """y(t) of dy/dt = (k u - y)/T for a piecewise-constant u, from the closed form
    y(t) = k u + (y(t0) - k u) exp(-(t - t0)/T) on each constant piece."""
    out = []
    for ti in t:
        y = y0
        for j, (tb, u) in enumerate(breakpoints):
            if tb >= ti:
                break
            t1 = min(breakpoints[j + 1][0], ti) if j + 1 < len(breakpoints) else ti
            y = k * u + (y - k * u) * np.exp(-(t1 - tb) / T)
        out.append(y)
    return np.array(out)


def test_first_order_lag_under_fmpy_matches_the_closed_form(runs_dir):
    case = CASES["FirstOrderLag"]
    res = _run("FirstOrderLag", "fmpy", runs_dir)
    sv = case.start_values
    y = first_order_lag_exact(res["time"], case.inputs["u"], sv["k"], sv["T"])
    # The FMU steps with the exact solution, so only round-off separates it from the closed form;
    # fmpy's grid times start + n h differ from n h by at most an ulp.
    assert np.max(np.abs(res["y"] - y)) < 1e-12
    # And the values are the ones a hand calculation gives: step response 1.5 (1 - e^{-1/0.8}) at 1 s.
    assert _at(res, "y", 1.0) == pytest.approx(1.5 * (1 - np.exp(-1 / 0.8)), rel=1e-12)


@pytest.mark.parametrize("model", MODELS)
def test_documentation_page_lists_every_variable_fmpy_reads(model):
    """documentation/index.html (FMI 2.0 §2.3, what tools show as the FMU's documentation) is
    generated from the modelDescription: every variable fmpy reads is on it with its unit."""
    import html
    import re
    import zipfile

    from fmpy import read_model_description

    path = ct.fmu_path(model)
    md = read_model_description(str(path))
    with zipfile.ZipFile(path) as z:
        page = z.read("documentation/index.html").decode()
        names = set(z.namelist())
    rows = {html.unescape(m[0]): html.unescape(m[2])
            for m in re.findall(r"<tr><td><code>(.*?)</code></td><td>(.*?)</td><td>(.*?)</td>", page)}
    assert set(rows) == {v.name for v in md.modelVariables}
    for v in md.modelVariables:
        assert rows[v.name] == (v.unit or ""), f"{v.name}: unit {rows[v.name]!r} vs {v.unit!r}"
    # every page linked from it is in the FMU
    for href in re.findall(r'href="([^"]+)"', page):
        assert f"documentation/{href}" in names, href


@pytest.mark.parametrize("model", MODELS)
def test_binaries_need_no_glibc_newer_than_2_17(model, tmp_path):
    """The FMUs load on any x86-64 Linux with glibc 2.17 or newer (RHEL 7 and later, Ubuntu
    14.04 and later), so in the FMI tools installed there: every versioned symbol the binary
    needs from glibc is at most GLIBC_2.17 (read with binutils' objdump, which the loader's
    version check matches)."""
    import re
    import subprocess
    import zipfile

    with zipfile.ZipFile(ct.fmu_path(model)) as z:
        so = tmp_path / f"{model}.so"
        so.write_bytes(z.read(f"binaries/linux64/{model}.so"))
    dyn = subprocess.run(["objdump", "-T", str(so)], capture_output=True, text=True, check=True).stdout
    versions = {tuple(int(x) for x in v.split(".")) for v in re.findall(r"\bGLIBC_([0-9.]+)\b", dyn)}
    assert versions, "no versioned glibc symbols found: is this the packaged shared object?"
    assert max(versions) <= (2, 17), f"{model} needs GLIBC_{'.'.join(map(str, max(versions)))}"


@pytest.mark.parametrize("model", ["RefrigerationPlant", "PidLffcController"])
def test_loading_and_unloading_an_fmu_many_times_keeps_no_memory(model):
    """fmpy loads an FMU's library for every simulate_fmu and unloads it after: whatever the
    model keeps for the process (the plant's parsed property tables, 1.6 MB) must go with the
    library, or a sweep in Python grows without bound (the plant took 200 calls from 30 to
    353 MB before its tables were freed at unload). Not FirstOrderLag: the test fixture keeps a
    thread-local buffer with a destructor on purpose, which makes glibc keep each loaded copy
    mapped until the thread ends (1 MB a call here)."""
    from fmpy import simulate_fmu

    def rss_mb():
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * 4096 / 1e6

    fmu = str(ct.fmu_path(model))
    for _ in range(10):
        simulate_fmu(fmu, stop_time=10)
    before = rss_mb()
    for _ in range(100):
        simulate_fmu(fmu, stop_time=10)
    grown = rss_mb() - before
    assert grown < 10.0, f"{model}: 100 load-run-unload cycles grew the process by {grown:.1f} MB"
