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

The closed loop of plant and controller runs from the shipped target/fmu/PID2018.ssp: libcosim
reads its components, their four loop connections and its parameter bindings; the scenario's
references and disturbances reach the system inputs' destinations through the override
manipulator. libcosim's fixed-step algorithm steps every simulator with the values of the previous
communication point (Jacobi), so it is compared with `harness simulate --algorithm jacobi` and
with the Jacobi loop stepped from Python over fmpy (tests/crosscheck/fmpy_loop.py), exactly, not
with the harness's Gauss-Seidel default (a different closed loop: test_crosstool_ssp.py).
Agreement of tools on the same binaries shows that they run the FMUs alike, not that the plant
is right.
"""

from __future__ import annotations

import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "crosscheck"))

import crosstool as ct  # noqa: E402
import fmpy_loop  # noqa: E402
from cases import CASES  # noqa: E402

import libcosimpy  # noqa: E402,F401  (a missing package is a failure, never a skip)

from libcosimpy.CosimEnums import CosimVariableType, CosimVariableVariability  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimManipulator import CosimManipulator  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402
from libcosimpy._internal import get_last_error_message  # noqa: E402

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


# --- the closed loop ------------------------------------------------------------------------

STOP, STEP = 1200.0, 1.0
LOOP_SIGNALS = ["plant.Tsec_evap_out", "plant.TSH", "controller.Av", "controller.N"]
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}


def libcosim_readable(ssp: Path, out: Path, move_bindings: bool = True) -> dict:
    """A copy of `ssp` that libcosim 0.0.6 reads as the system it is: without the connections
    to and from system connectors (its SSD parser requires startElement and endElement on every
    connection), and with the system's parameter bindings (names `component.variable`) moved to
    their components (libcosim applies bindings of components only and ignores the system's).
    Returns where each system input went: {input: (component, variable)}."""
    for prefix, uri in NS.items():
        ET.register_namespace(prefix, uri)
    with zipfile.ZipFile(ssp) as z:
        files = {n: z.read(n) for n in z.namelist()}
    root = ET.fromstring(files["SystemStructure.ssd"])
    q = lambda tag: f"{{{NS[tag.split(':')[0]]}}}{tag.split(':')[1]}"  # noqa: E731
    system = root.find(q("ssd:System"))
    routes = {}
    conns = system.find(q("ssd:Connections"))
    for c in list(conns):
        if c.get("startElement") is None:
            routes[c.get("startConnector")] = (c.get("endElement"), c.get("endConnector"))
        if c.get("startElement") is None or c.get("endElement") is None:
            conns.remove(c)
    bindings = system.find(q("ssd:ParameterBindings"))
    if move_bindings and bindings is not None:
        per_component: dict[str, list] = {}
        for b in bindings:
            assert b.get("source"), "only bindings to .ssv files are moved"
            ssv = ET.fromstring(files[b.get("source")])
            for p in ssv.iter(q("ssv:Parameter")):
                comp, _, name = p.get("name").partition(".")
                p.set("name", name)
                per_component.setdefault(comp, []).append(p)
        system.remove(bindings)
        for comp in system.find(q("ssd:Elements")):
            params = per_component.pop(comp.get("name"), [])
            if not params:
                continue
            pset = ET.Element(q("ssv:ParameterSet"), version="1.0", name=comp.get("name"))
            ET.SubElement(pset, q("ssv:Parameters")).extend(params)
            source = f"resources/libcosim_{comp.get('name')}.ssv"
            files[source] = ET.tostring(pset, xml_declaration=True, encoding="UTF-8")
            binding = ET.Element(q("ssd:ParameterBindings"))
            ET.SubElement(binding, q("ssd:ParameterBinding"), source=source)
            # after the component's Connectors, as the SSD schema orders them
            comp.insert(1, binding)
        assert not per_component, f"parameters of no component: {per_component}"
    files["SystemStructure.ssd"] = ET.tostring(root, xml_declaration=True, encoding="UTF-8")
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for n, b in files.items():
            z.writestr(n, b)
    return routes


def run_libcosim_loop(ssp: Path, scenario: np.ndarray, work: Path,
                      measurements: dict | None = None, move_bindings: bool = True) -> np.ndarray:
    """The closed loop of `ssp` under libcosim from 0 to STOP; rows at steps 0..n. External
    inputs are read as fmpy and the harness read them (linear for continuous inputs, the last
    row for discrete ones, the value after an event). `measurements` gives the controller's
    measurement inputs initial values (default: their start values); `move_bindings` as in
    libcosim_readable."""
    from fmpy.simulation import Input

    log_output_level(CosimLogLevel.ERROR)
    copy = work / f"libcosim_{ssp.stem}.ssp"
    routes = libcosim_readable(ssp, copy, move_bindings)
    ex = CosimExecution.from_ssp_file(str(copy), step_size=int(round(STEP * 1e9)))
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    var = {(c, v.name.decode()): v for c, i in idx.items() for v in ex.slave_variables(i)}
    # as the harness reads a column: discrete when the input it feeds is
    discrete = {n for n, dest in routes.items()
                if var[dest].variability == CosimVariableVariability.DISCRETE.value}
    n = int(round(STOP / STEP))
    manip = CosimManipulator.create_override()
    assert ex.add_manipulator(manipulator=manip)
    obs = CosimObserver.create_time_series(buffer_size=n + 10)
    assert ex.add_observer(observer=obs)

    def value(name, t, after_event):
        table = np.asarray(scenario[name], float).reshape(1, -1)
        v, _ = Input.interpolate(time=t, t=scenario["time"], table=table,
                                 discrete=name in discrete, after_event=after_event)
        return float(v[0])

    def ref(comp, name):
        return idx[comp], var[(comp, name)].reference

    for name, dest in routes.items():
        ex.real_initial_value(*ref(*dest), value(name, 0.0, False))
    for name, v in (measurements or {}).items():
        ex.real_initial_value(*ref("controller", name), v)
    for sig in LOOP_SIGNALS:
        obs.start_time_series(*ref(*sig.split(".")), variable_type=CosimVariableType.REAL)
    for k in range(n):
        for name, dest in routes.items():
            i, vr = ref(*dest)
            manip.slave_real_values(i, [vr], [value(name, k * STEP, True)])
        assert ex.step(step_count=1), f"libcosim step {k} failed: {get_last_error_message()}"
    out = np.zeros(n + 1, dtype=[("time", np.float64), *[(s, np.float64) for s in LOOP_SIGNALS]])
    out["time"] = np.arange(n + 1) * STEP
    for sig in LOOP_SIGNALS:
        i, vr = ref(*sig.split("."))
        _, steps, values = obs.time_series_real_samples(i, value_reference=vr, from_step=1,
                                                       sample_count=n)
        assert list(steps) == list(range(1, n + 1)), f"{sig}: steps {steps[:3]}..{steps[-3:]}"
        out[sig][1:] = values
        # step 0 alone (a read from step 0 loses its last sample: ask for one more)
        _, steps, values = obs.time_series_real_samples(i, value_reference=vr, from_step=0,
                                                       sample_count=2)
        assert list(steps)[:1] == [0], f"{sig}: no sample of step 0 ({steps})"
        out[sig][0] = values[0]
    return out


@pytest.fixture(scope="module")
def loop_work(tmp_path_factory):
    return tmp_path_factory.mktemp("libcosim_loop")


@pytest.fixture(scope="module")
def loop_scenario(loop_work):
    return ct.write_absolute_standard_scenario(loop_work / "standard_abs.csv")


def _measurements_at_plant_start() -> dict:
    y0 = ct.plant_initial_outputs()
    return {n: y0[n] for n in ("Tsec_evap_out", "TSH")}


@pytest.fixture(scope="module")
def harness_jacobi_loop(loop_scenario, loop_work):
    return ct.harness_simulate(ct.ssp_path(), loop_work / "jacobi.csv", 0.0, STOP, STEP,
                               in_csv=loop_scenario, algorithm="jacobi")


def test_libcosim_cannot_read_the_shipped_ssp_as_it_is():
    """libcosim's SSD parser wants startElement and endElement on every connection, so the
    shipped system (connections to and from its system connectors) needs the copy the loop
    tests make. If a later libcosim reads it, this test says so and the copy can go."""
    with pytest.raises(AssertionError):
        CosimExecution.from_ssp_file(str(ct.ssp_path()), step_size=int(STEP * 1e9))
    assert "startElement" in get_last_error_message()


def test_libcosim_closed_loop_is_the_jacobi_loop_of_harness_and_fmpy(
        loop_scenario, loop_work, harness_jacobi_loop):
    """With the controller's measurements starting at the plant's initial outputs (so that
    initialization has nothing to settle, see the next test), libcosim's closed loop is the
    harness's Jacobi loop and the Jacobi loop over fmpy's binding, bit for bit."""
    sc = ct.read_csv(loop_scenario)
    lc = run_libcosim_loop(ct.ssp_path(), sc, loop_work, _measurements_at_plant_start())
    c = ct.assert_close(lc, harness_jacobi_loop, LOOP_SIGNALS, 0.0, 0.0, "libcosim",
                        "harness --algorithm jacobi")
    assert max(c.max_abs.values()) == 0.0
    fl = fmpy_loop.closed_loop(sc, STOP, STEP, {}, algorithm="jacobi")
    for sig in LOOP_SIGNALS:
        assert np.array_equal(lc[sig], fl[sig.split(".")[1]]), f"libcosim vs fmpy loop: {sig}"
    # the loop ran: the references moved and the commands followed
    assert np.ptp(lc["controller.N"]) > 0.1 and np.ptp(lc["plant.TSH"]) > 1.0
    print(f"libcosim closed loop vs harness --algorithm jacobi: max |diff| {c.max_abs}")


def test_libcosim_closed_loop_as_given_differs_by_its_initialization_only(
        loop_scenario, loop_work, harness_jacobi_loop):
    """Run as a user would (only the scenario's initial values), libcosim's loop starts from
    another point. Its initialization is a fixed number of set-inputs, get-outputs passes in
    Initialization Mode; the harness's follows the InitialUnknowns dependencies (plant outputs
    to the controller, then its commands to the plant). With the controller's measurements at
    their start values (-22.18 degC, 14.65 K, 1e-13 from the plant's initial outputs) libcosim's
    passes end with other commands after initialization (4e-13 off in Av here), so the runs
    differ by round-off; with the measurements starting at the plant's initial outputs the
    passes have nothing to settle and the runs are identical (previous test)."""
    sc = ct.read_csv(loop_scenario)
    lc = run_libcosim_loop(ct.ssp_path(), sc, loop_work)
    hj = harness_jacobi_loop
    # different from the start: the commands after initialization
    assert lc["controller.Av"][0] != hj["controller.Av"][0]
    assert not np.array_equal(lc["plant.TSH"][:3], hj["plant.TSH"][:3])
    c = ct.assert_close(lc, hj, LOOP_SIGNALS, ATOL, RTOL, "libcosim (as given)",
                        "harness --algorithm jacobi")
    print(f"libcosim as given vs harness --algorithm jacobi: max |diff| {c.max_abs}")
    # and far from the harness's default, Gauss-Seidel (one step less command delay)
    gs = ct.harness_simulate(ct.ssp_path(), loop_work / "gs.csv", 0.0, STOP, STEP,
                             in_csv=loop_scenario)
    assert not np.allclose(lc["plant.TSH"], gs["plant.TSH"], rtol=0, atol=1e-3)


def test_libcosim_applies_the_ssps_parameter_bindings_once_moved_to_their_components(
        loop_scenario, loop_work):
    """An SSP whose bindings select C2 (harness ssp-pack --param controller.controller=2): with
    the bindings moved to the controller component, libcosim's loop is the harness's Jacobi loop
    of that SSP; left on the system, as shipped, libcosim ignores them and runs C1."""
    c2 = loop_work / "PID2018_C2.ssp"
    ct.run_harness(["ssp-pack", "--pid2018", "--plant", ct.fmu_path(ct.PLANT),
                    "--controller", ct.fmu_path(ct.CONTROLLER), "--output", c2,
                    "--param", "controller.controller=2"])
    sc = ct.read_csv(loop_scenario)
    y0 = _measurements_at_plant_start()
    hj = ct.harness_simulate(c2, loop_work / "jacobi_c2.csv", 0.0, STOP, STEP,
                             in_csv=loop_scenario, algorithm="jacobi")
    lc = run_libcosim_loop(c2, sc, loop_work, y0)
    c = ct.assert_close(lc, hj, LOOP_SIGNALS, 0.0, 0.0, "libcosim (C2)",
                        "harness --algorithm jacobi (C2)")
    assert max(c.max_abs.values()) == 0.0
    c1 = ct.read_csv(loop_work / "jacobi.csv")
    assert not np.allclose(hj["controller.N"], c1["controller.N"], rtol=0, atol=1e-3)
    ignored = run_libcosim_loop(c2, sc, loop_work, y0, move_bindings=False)
    for sig in LOOP_SIGNALS:
        assert np.array_equal(ignored[sig], c1[sig]), f"system-level bindings applied? {sig}"
