"""The fmi2 crate's FMI layer under fmpy 0.3.32, on the FirstOrderLag test FMU
(dy/dt = (k*u - y)/T; fmi2/examples/first_order_lag.rs).

Expectations are independent of the implementation: the closed-form solution
y(t) = k*u + (y0 - k*u)*exp(-t/T), the FMI 2.0 rules (status codes, NULL on GUID mismatch),
fmpy's own validator and the XSD that fmpy bundles.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess
import sys
from pathlib import Path

import fmpy
import fmpy.validation
import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from lxml import etree

from conftest import FMU_DIR, ROOT, require_fmu

K, T_CONST, U_START = 2.0, 0.5, 1.0
VR = {"u": 1, "k": 2, "T": 3, "y": 4, "y_limit": 5}
FMI2_ERROR = 3
FMI2_DISCARD = 2


def analytic(t, u=U_START, k=K, tc=T_CONST, y0=0.0):
    return k * u + (y0 - k * u) * np.exp(-np.asarray(t) / tc)


@pytest.fixture(scope="module")
def lag_fmu() -> Path:
    return require_fmu("FirstOrderLag")


@pytest.fixture(scope="module")
def unzipped(lag_fmu, tmp_path_factory):
    d = tmp_path_factory.mktemp("lag")
    extract(str(lag_fmu), str(d))
    return d


class Captured:
    """fmpy callbacks whose logger (behind fmpy's vsnprintf proxy) records messages."""

    def __init__(self):
        self.messages: list[tuple[int, str, str]] = []

        def log(env, instance, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(log)
        libc = ctypes.CDLL(None)
        libc.calloc.restype = ctypes.c_void_p
        libc.free.argtypes = [ctypes.c_void_p]
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(
            lambda n, s: libc.calloc(n, s)
        )
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(lambda p: libc.free(p))
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(self.callbacks))
        self._keep = log

    def texts(self):
        return [m for _, _, m in self.messages]


def slave(unzipped, name="lag", guid=None):
    md = read_model_description(str(unzipped))
    return FMU2Slave(
        guid=guid or md.guid,
        unzipDirectory=str(unzipped),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )


def started(unzipped, name="lag", logging_on=False, u=U_START):
    cap = Captured()
    s = slave(unzipped, name)
    s.instantiate(callbacks=cap.callbacks, loggingOn=logging_on)
    s.setupExperiment(startTime=0.0)
    s.setReal([VR["u"]], [u])
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s, cap


def all_fmus():
    return sorted(FMU_DIR.glob("*.fmu"))


def test_fmpy_validate_reports_no_problem_for_every_fmu(lag_fmu):
    fmus = all_fmus()
    assert lag_fmu in fmus
    for f in fmus:
        problems = fmpy.validation.validate_fmu(str(f))
        assert problems == [], f"{f.name}: {problems}"
        cli = subprocess.run(
            [sys.executable, "-c", "from fmpy.cli import main; main()", "validate", str(f)],
            capture_output=True,
            text=True,
        )
        assert cli.returncode == 0, cli.stdout + cli.stderr


def model_description_files():
    files = [ROOT / "fmi2" / "tests" / "data" / "FirstOrderLag.xml"]
    files += sorted((ROOT / "modelDescription").glob("*.xml"))
    return files


@pytest.mark.parametrize("xml", model_description_files(), ids=lambda p: p.name)
def test_model_description_matches_the_fmi2_xsd(xml):
    xsd = Path(fmpy.__file__).parent / "schema" / "fmi2" / "fmi2ModelDescription.xsd"
    schema = etree.XMLSchema(etree.parse(str(xsd)))
    doc = etree.parse(str(xml))
    assert schema.validate(doc), str(schema.error_log)


@pytest.mark.parametrize("fmu", all_fmus(), ids=lambda p: p.name)
def test_packaged_model_description_matches_the_fmi2_xsd(fmu, tmp_path):
    xsd = Path(fmpy.__file__).parent / "schema" / "fmi2" / "fmi2ModelDescription.xsd"
    schema = etree.XMLSchema(etree.parse(str(xsd)))
    import zipfile

    with zipfile.ZipFile(fmu) as z:
        names = z.namelist()
        assert "modelDescription.xml" in names
        assert all("\\" not in n for n in names)
        for info in z.infolist():
            assert info.compress_type in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED)
            assert info.create_version <= 63 and info.extract_version <= 20
        doc = etree.fromstring(z.read("modelDescription.xml"))
    assert schema.validate(doc), str(schema.error_log)


def test_fmpy_simulate_gives_the_analytic_answer(lag_fmu):
    r = simulate_fmu(str(lag_fmu), stop_time=3.0, output_interval=0.1)
    t = r["time"]
    assert len(t) == 31 and t[-1] == pytest.approx(3.0)
    np.testing.assert_allclose(r["y"], analytic(t), rtol=0, atol=1e-9)


def test_fmpy_simulate_with_start_values_and_an_input_file(lag_fmu, tmp_path):
    # u steps from 1 to -2 at t = 1; fmpy sets u before each step (zero-order hold on the grid).
    inp = np.array([(0.0, 1.0), (0.999, 1.0), (1.0, -2.0), (2.0, -2.0)], dtype=[("time", float), ("u", float)])
    r = simulate_fmu(
        str(lag_fmu),
        stop_time=2.0,
        output_interval=0.05,
        input=inp,
        start_values={"k": 3.0, "T": 0.25},
    )
    t = r["time"]
    y1 = analytic(1.0, u=1.0, k=3.0, tc=0.25)
    expect = np.where(
        t <= 1.0 + 1e-12,
        analytic(t, u=1.0, k=3.0, tc=0.25),
        analytic(t - 1.0, u=-2.0, k=3.0, tc=0.25, y0=y1),
    )
    np.testing.assert_allclose(r["y"], expect, rtol=0, atol=1e-9)


def test_fmpy_cli_simulate_writes_the_analytic_answer(lag_fmu, tmp_path):
    out = tmp_path / "out.csv"
    p = subprocess.run(
        [
            sys.executable, "-c", "from fmpy.cli import main; main()",
            "simulate", str(lag_fmu), "--stop-time", "2", "--output-interval", "0.25",
            "--output-file", str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    data = np.genfromtxt(out, delimiter=",", names=True)
    np.testing.assert_allclose(data["y"], analytic(data["time"]), rtol=0, atol=1e-9)


def test_illegal_call_sequences_return_error_with_a_message(unzipped):
    cap = Captured()
    s = slave(unzipped, "illegal")
    s.instantiate(callbacks=cap.callbacks, loggingOn=False)
    for call, name in [
        (lambda: s.doStep(0.0, 0.1), "fmi2DoStep"),
        (lambda: s.exitInitializationMode(), "fmi2ExitInitializationMode"),
        (lambda: s.terminate(), "fmi2Terminate"),
        (lambda: s.getReal([VR["y"]]), "fmi2GetReal"),
    ]:
        with pytest.raises(FMICallException) as e:
            call()
        assert e.value.status == FMI2_ERROR
        assert cap.texts()[-1] == f"{name}: Illegal call sequence."
    # The instance is still usable through the legal sequence.
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 0.1)
    assert s.getReal([VR["y"]])[0] == pytest.approx(analytic(0.1), abs=1e-12)
    s.terminate()
    s.freeInstance()


def test_guid_mismatch_returns_null(unzipped):
    cap = Captured()
    s = slave(unzipped, "guid", guid="{00000000-0000-0000-0000-000000000000}")
    with pytest.raises(Exception, match="Failed to instantiate"):
        s.instantiate(callbacks=cap.callbacks)
    assert any("GUID mismatch" in m for m in cap.texts()), cap.messages
    s.freeLibrary()


def test_nan_inputs_are_refused_with_error(unzipped):
    for bad in (math.nan, math.inf, -math.inf):
        s, cap = started(unzipped, "nan")
        with pytest.raises(FMICallException) as e:
            s.setReal([VR["u"]], [bad])
        assert e.value.status == FMI2_ERROR
        assert "refusing" in cap.texts()[-1] and '"u"' in cap.texts()[-1]
        # fmi2Error puts the instance in the error state: stepping and setting are refused,
        # reading is allowed (FMI 2.0's state table: for debugging), reset brings it back.
        with pytest.raises(FMICallException) as e:
            s.doStep(0.0, 0.5)
        assert e.value.status == FMI2_ERROR
        assert "Illegal call sequence" in cap.texts()[-1] and "fmi2Error" in cap.texts()[-1]
        with pytest.raises(FMICallException):
            s.setReal([VR["u"]], [1.0])
        assert s.getReal([VR["y"]]) == [0.0]
        s.freeInstance()
    s, cap = started(unzipped, "nan-reset")
    with pytest.raises(FMICallException):
        s.setReal([VR["u"]], [math.nan])
    s.reset()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 0.5)
    assert s.getReal([VR["y"]])[0] == pytest.approx(float(analytic(0.5)), abs=1e-12)
    s.freeInstance()


def test_two_instances_in_one_process_keep_independent_state(unzipped, tmp_path):
    # fmpy's FMU2Slave loads the library per instance; a second unzip dir forces a second copy,
    # the same directory shares one library: both must stay independent.
    a, _ = started(unzipped, "one", u=1.0)
    b, _ = started(unzipped, "two", u=-3.0)
    for n in range(10):
        a.doStep(n * 0.1, 0.1)
        if n % 2 == 0:
            b.doStep(n / 2 * 0.2, 0.2)
    assert a.getReal([VR["y"]])[0] == pytest.approx(float(analytic(1.0, u=1.0)), abs=1e-9)
    assert b.getReal([VR["y"]])[0] == pytest.approx(float(analytic(1.0, u=-3.0)), abs=1e-9)
    a.freeInstance()
    b.freeInstance()


def test_fmu_state_and_serialization_round_trip_exactly(unzipped):
    s, _ = started(unzipped, "state")
    for n in range(5):
        s.doStep(n * 0.1, 0.1)
    state = s.getFMUstate()
    blob = s.serializeFMUstate(state)

    def run():
        out = []
        for n in range(5, 15):
            s.doStep(n * 0.1, 0.1)
            out.append(s.getReal([VR["y"]])[0])
        return out

    first = run()
    s.setFMUstate(state)
    assert run() == first  # bit-identical floats
    restored = s.deSerializeFMUstate(blob)
    s.setFMUstate(restored)
    assert run() == first
    assert bytes(s.serializeFMUstate(restored)) == bytes(blob)
    s.freeFMUstate(state)
    s.freeFMUstate(restored)
    # A corrupted blob is refused, not loaded.
    bad = bytearray(blob)
    bad[len(bad) // 2] ^= 0xFF
    with pytest.raises(FMICallException) as e:
        s.deSerializeFMUstate(bytes(bad))
    assert e.value.status == FMI2_ERROR
    s.freeInstance()


def test_percent_and_hash_in_log_messages_arrive_intact(unzipped):
    s, cap = started(unzipped, "percent", logging_on=True)
    assert "initialized lag ##1: y = 0 (100% of start)" in cap.texts(), cap.messages
    s.freeInstance()


def test_discard_reports_terminated_and_last_successful_time(unzipped):
    s, _ = started(unzipped, "discard")
    s.doStep(0.0, 0.5)
    s.setReal([VR["y_limit"]], [1.5])
    with pytest.raises(FMICallException) as e:
        s.doStep(0.5, 0.5)
    assert e.value.status == FMI2_DISCARD
    assert s.getBooleanStatus(3)  # fmi2Terminated
    assert s.getRealStatus(2) == 0.5  # fmi2LastSuccessfulTime
    s.terminate()
    s.freeInstance()


def test_fmpy_stops_cleanly_on_a_discarded_step(lag_fmu):
    # With y_limit 1.5 the step that would take y past 1.5 is discarded; fmpy records up to the
    # last successful time and stops (it loops forever if terminated is not reported).
    r = simulate_fmu(str(lag_fmu), stop_time=5.0, output_interval=0.1, start_values={"y_limit": 1.5})
    y_cross = 1.5
    t_cross = -T_CONST * math.log(1 - y_cross / (K * U_START))  # y(t) = 2(1 - e^{-2t})
    assert r["time"][-1] < 5.0
    assert r["time"][-1] == pytest.approx(math.floor(t_cross / 0.1) * 0.1, abs=1e-9)
    assert np.all(r["y"] <= y_cross)


@pytest.mark.parametrize("fmu", all_fmus(), ids=lambda p: p.name)
def test_binary_exports_exactly_the_34_co_simulation_functions(fmu, tmp_path):
    import inspect
    import zipfile

    expected = {m for m, _ in inspect.getmembers(FMU2Slave) if m.startswith("fmi2")}
    assert len(expected) == 34
    md = read_model_description(str(fmu))
    so = f"binaries/linux64/{md.coSimulation.modelIdentifier}.so"
    with zipfile.ZipFile(fmu) as z:
        z.extract(so, tmp_path)
    nm = shutil.which("nm")
    assert nm, "binutils nm is needed for this check"
    out = subprocess.run(
        [nm, "-D", "--defined-only", str(tmp_path / so)], capture_output=True, text=True, check=True
    ).stdout
    exported = {line.split()[-1] for line in out.splitlines() if line.strip()}
    assert exported == expected


@pytest.mark.parametrize("xml", model_description_files(), ids=lambda p: p.name)
def test_rust_writer_output_matches_the_xsd_and_reads_the_same_in_fmpy(xml, tmp_path):
    tool = ROOT / "target" / "release" / "fmi2-md"
    assert tool.is_file(), f"{tool} is missing: run scripts/build-fmus.sh first"
    checked = subprocess.run([str(tool), "check", str(xml)], capture_output=True, text=True)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    out = subprocess.run([str(tool), "normalize", str(xml)], capture_output=True, text=True, check=True)
    written = tmp_path / "modelDescription.xml"
    written.write_text(out.stdout, encoding="utf-8")
    xsd = Path(fmpy.__file__).parent / "schema" / "fmi2" / "fmi2ModelDescription.xsd"
    schema = etree.XMLSchema(etree.parse(str(xsd)))
    assert schema.validate(etree.parse(str(written))), str(schema.error_log)

    def summary(path):
        md = read_model_description(str(path), validate=False)
        def start(v):
            # Numbers compare by value: the writer prints the shortest round-trip form.
            if v.start is None or v.type == "String":
                return v.start
            if v.type == "Boolean":
                return v.start in ("true", "1")
            return float(v.start)

        variables = [
            (v.name, v.valueReference, v.type, v.causality, v.variability, v.initial, start(v), v.unit)
            for v in md.modelVariables
        ]
        outputs = [(u.variable.name, [d.name for d in (u.dependencies or [])]) for u in md.outputs]
        initial = [u.variable.name for u in md.initialUnknowns]
        cs = md.coSimulation
        flags = (cs.modelIdentifier, cs.canGetAndSetFMUstate, cs.canSerializeFMUstate,
                 cs.canHandleVariableCommunicationStepSize)
        return md.guid, md.fmiVersion, variables, outputs, initial, flags

    assert summary(written) == summary(xml)
