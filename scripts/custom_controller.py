#!/usr/bin/env python3
"""Your own controller against RefrigerationPlant.fmu, in Python with fmpy; then score the run.

    python scripts/custom_controller.py --out my_run.csv
    target/release/harness score my_run.csv          # IAE, ITAE, IAVU, J against C1

The controller here is a plain decentralized PI (TSH with the valve, Tsec_evap_out with the
compressor) to replace with yours: `MyController.step` gets the time, the references and the
measurements every Ts = 1 s and returns the valve opening (%) and the compressor speed (Hz). The
loop samples and holds as the benchmark does: at t_k it reads the plant, computes u(t_k), and
holds it over [t_k, t_k + Ts). The references are the scenario's offsets plus the plant's
steady outputs at t = 0 (spec benchmark.md §2); the run is written in fmpy's CSV format with
the references, which `harness score` reads.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.simulation import Input
from fmpy.util import read_csv, write_csv

ROOT = Path(__file__).resolve().parent.parent
TS = 1.0
AV_LIMITS, N_LIMITS = (10.0, 100.0), (30.0, 50.0)


class MyController:
    """Decentralized PI with clamping anti-windup. Signs: opening the valve lowers TSH, speeding
    up the compressor lowers Tsec_evap_out, so both gains are negative on e = r - y."""

    def __init__(self, av0: float, n0: float):
        self.u0 = (av0, n0)
        self.kp = (-2.0, -15.0)  # %/K for TSH, Hz/K for Tsec_evap_out
        self.ti = (30.0, 300.0)  # s
        self.integral = [0.0, 0.0]

    def step(self, t: float, r: dict, y: dict) -> tuple[float, float]:
        e = (r["TSH_ref"] - y["TSH"], r["Tsec_evap_out_ref"] - y["Tsec_evap_out"])
        u = []
        for k, limits in enumerate((AV_LIMITS, N_LIMITS)):
            trial = self.integral[k] + e[k] * TS / self.ti[k]
            v = self.u0[k] + self.kp[k] * (e[k] + trial)
            # integrate only while the command is inside its limits
            if limits[0] < v < limits[1]:
                self.integral[k] = trial
            v = self.u0[k] + self.kp[k] * (e[k] + self.integral[k])
            u.append(min(max(v, limits[0]), limits[1]))
        return u[0], u[1]


class BadInput(Exception):
    """Input the script refuses: said in one line, exit 1, nothing written."""


def run(plant_fmu: Path, scenario_csv: Path, out: Path, stop: float | None) -> None:
    for what, p in (("--plant", plant_fmu), ("--scenario", scenario_csv)):
        if not p.is_file():
            raise BadInput(f"{what} {p}: no such file")
    try:
        md = read_model_description(str(plant_fmu))
    except Exception as e:  # fmpy raises zip, XML and its own errors alike
        raise BadInput(f"--plant {plant_fmu}: not an FMU ({e})") from e
    if md.coSimulation is None:
        raise BadInput(f"--plant {plant_fmu}: not a co-simulation FMU")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    causality = {v.name: v.causality for v in md.modelVariables}
    need = {"Tsec_evap_out": "output", "TSH": "output", "Av": "input", "N": "input"}
    missing = [f"{n} ({c})" for n, c in need.items() if causality.get(n) != c]
    if missing:
        raise BadInput(f"--plant {plant_fmu}: no {', '.join(missing)}; is it the plant?")
    try:
        scenario = read_csv(str(scenario_csv))
    except Exception as e:
        raise BadInput(f"--scenario {scenario_csv}: not a CSV scenario ({e})") from e
    refs = ("Tsec_evap_out_ref", "TSH_ref")
    names = list(scenario.dtype.names or ())
    if not names or names[0] != "time" or len(scenario["time"]) == 0:
        raise BadInput(f"--scenario {scenario_csv}: needs a first column `time` and rows")
    lacking = [r for r in refs if r not in names]
    if lacking:
        raise BadInput(f"--scenario {scenario_csv}: no column(s) {lacking} (reference offsets)")
    stop = float(scenario["time"][-1]) if stop is None else stop
    if not (np.isfinite(stop) and stop > 0):
        raise BadInput(f"--stop {stop}: must be a positive number of seconds")
    names = [n for n in names if n != "time"]
    disturbances = [n for n in names if n not in refs]
    unknown = [n for n in disturbances if n not in vr]
    if unknown:
        raise BadInput(f"--scenario {scenario_csv}: columns {unknown} are not plant inputs")

    def value(n: str, t: float) -> float:
        table = np.asarray(scenario[n], float).reshape(1, -1)
        v, _ = Input.interpolate(time=t, t=scenario["time"], table=table, after_event=True)
        return float(v[0])

    unzipdir = tempfile.mkdtemp(prefix="custom-controller-")
    plant = None
    try:
        unzipdir = extract(str(plant_fmu), unzipdir=unzipdir)
        plant = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
        plant.instantiate()
        plant.setupExperiment(startTime=0.0, stopTime=stop)
        plant.enterInitializationMode()  # FMI 2.0 lets a master set inputs from here on
        for n in disturbances:
            plant.setReal([vr[n]], [value(n, 0.0)])
        plant.exitInitializationMode()  # the plant starts at the steady state of its inputs

        outputs = ("Tsec_evap_out", "TSH")

        def measure() -> dict:
            return dict(zip(outputs, plant.getReal([vr[n] for n in outputs]), strict=True))

        y0 = measure()
        # offsets start at 0; a start nearer the steady output is an absolute reference, which
        # added to the steady output would ask for twice the temperature
        for ref in refs:
            r0, steady = value(ref, 0.0), y0[ref[:-4]]
            if r0 != 0.0 and abs(r0 - steady) < abs(r0):
                raise BadInput(
                    f"--scenario {scenario_csv}: `{ref}` starts at {r0}, near the plant's steady "
                    f"{ref[:-4]} = {steady:.3f}: it looks like an absolute reference, and this "
                    "script wants offsets (0 at t = 0, as in scenarios/standard.csv)")
        av0, n0 = plant.getReal([vr["Av"], vr["N"]])  # the inputs' start values: the nominal point
        controller = MyController(av0, n0)
        steps = int(round(stop / TS))
        rows = []
        stopped = None
        for k in range(steps + 1):
            t = k * TS
            y = measure()
            r = {ref: y0[ref[:-4]] + value(ref, t) for ref in refs}
            av, n = controller.step(t, r, y)
            rows.append((t, y["Tsec_evap_out"], y["TSH"], av, n, r[refs[0]], r[refs[1]]))
            if k == steps:
                break
            plant.setReal([vr["Av"], vr["N"]] + [vr[d] for d in disturbances],
                          [av, n] + [value(d, t) for d in disturbances])
            try:
                plant.doStep(currentCommunicationPoint=t, communicationStepSize=TS)
            except FMICallException as e:
                # Discard: the plant left its region of validity (its log says what and when)
                stopped = f"the plant ended the run in the step from t = {t} s ({e})"
                break
        if stopped is None:
            plant.terminate()
        result = np.array(rows, dtype=[(c, float) for c in
                                       ("time", "Tsec_evap_out", "TSH", "Av", "N", *refs)])
        write_csv(str(out), result)
        if stopped:
            sys.exit(f"{stopped}; wrote the {len(rows)} rows before it to {out}")
        print(f"wrote {out} ({len(rows)} rows); score it with: target/release/harness score {out}")
    finally:
        if plant is not None:
            plant.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plant", type=Path, default=ROOT / "target/fmu/RefrigerationPlant.fmu")
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios/standard.csv",
                    help="disturbances and reference offsets (default: the standard scenario)")
    ap.add_argument("--stop", type=float, default=None, help="stop time, s (default: the scenario's end)")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    try:
        run(a.plant, a.scenario, a.out, a.stop)
    except BadInput as e:
        sys.exit(f"error: {e}")
    except FMICallException as e:
        sys.exit(f"error: the plant FMU failed: {' '.join(str(e).split())}")


if __name__ == "__main__":
    main()
