#!/usr/bin/env python3
"""Time one PID2018 closed-loop trial (C1, standard scenario, 1200 s at h = 1 s) driven from
Python through fmpy's FMU2Slave, with the same controller-first Gauss-Seidel loop as
`harness`. Prints the wall time of the trial (best of --repeat) for comparison with
`harness bench`. Needs fmpy (the project's .venv)."""

from __future__ import annotations

import argparse
import csv
import shutil
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

ROOT = Path(__file__).resolve().parents[1]


def open_slave(path: Path, name: str):
    md = read_model_description(str(path))
    unzip = extract(str(path))
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzip,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, vrs, unzip


def read_scenario(path: Path):
    with open(path) as f:
        rows = list(csv.reader(f))
    names = [n.strip('"') for n in rows[0]]
    data = [[float(x) for x in r] for r in rows[1:] if r]
    return names, data


def value_at(names, data, col, t):
    """fmpy's co-simulation input semantics: linear between rows, value after a step."""
    j = names.index(col)
    times = [r[0] for r in data]
    if t <= times[0]:
        return data[0][j] if t < times[0] else data[max(i for i, x in enumerate(times) if x == times[0])][j]
    if t >= times[-1]:
        return data[-1][j]
    i = max(i for i, x in enumerate(times) if x <= t)
    if times[i] == t:
        return data[i][j]
    t0, t1 = times[i], times[i + 1]
    w0 = (t1 - t) / (t1 - t0)
    return w0 * data[i][j] + (1 - w0) * data[i + 1][j]


def trial(plant_path: Path, ctl_path: Path, scenario: Path, sets: dict[str, float]) -> tuple[float, int, float]:
    p, pv, pdir = open_slave(plant_path, "plant")
    c, cv, cdir = open_slave(ctl_path, "controller")
    try:
        for f in (p, c):
            f.instantiate()
            f.setupExperiment(startTime=0.0, stopTime=1200.0)
        c.setInteger([cv["controller"]], [1])
        c.setInteger([cv["lffc"]], [0])
        c.setBoolean([cv["learn"]], [False])
        for name, value in sets.items():
            c.setReal([cv[name]], [value])
        for f in (p, c):
            f.enterInitializationMode()
        y_vr = [pv["Tsec_evap_out"], pv["TSH"]]
        y0 = p.getReal(y_vr)
        c.setReal([cv["Tsec_evap_out"], cv["TSH"]], y0)
        names, data = read_scenario(scenario)
        refs = [cv["Tsec_evap_out_ref"], cv["TSH_ref"]]
        dist = [pv["Tc_sec_in"], pv["Te_sec_in"]]
        for f in (p, c):
            f.exitInitializationMode()
        u_vr = [cv["Av"], cv["N"]]
        # The scenario's values at each communication point, looked up before the timed loop
        # (the harness, too, resolves its scenario outside the FMU calls it times).
        refs_at = [[value_at(names, data, "Tsec_evap_out_ref", k) + y0[0],
                    value_at(names, data, "TSH_ref", k) + y0[1]] for k in range(1200)]
        dist_at = [[value_at(names, data, "Tc_sec_in", k), value_at(names, data, "Te_sec_in", k)]
                   for k in range(1200)]
        y = y0
        start = time.perf_counter()
        steps = 0
        in_step = 0.0  # time inside the two fmi2DoStep calls
        clock = time.perf_counter
        for k in range(1200):
            t = k * 1.0
            c.setReal([cv["Tsec_evap_out"], cv["TSH"]], y)
            c.setReal(refs, refs_at[k])
            t0 = clock()
            c.doStep(t, 1.0)
            in_step += clock() - t0
            u = c.getReal(u_vr)
            p.setReal([pv["Av"], pv["N"]], u)
            p.setReal(dist, dist_at[k])
            try:
                t0 = clock()
                p.doStep(t, 1.0)
                in_step += clock() - t0
            except FMICallException:
                break  # the plant ended the trial (Discard); time what was done
            y = p.getReal(y_vr)
            steps += 1
        elapsed = time.perf_counter() - start
        for f in (p, c):
            f.terminate()
            f.freeInstance()
        return elapsed, steps, in_step
    finally:
        shutil.rmtree(pdir, ignore_errors=True)
        shutil.rmtree(cdir, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--plant", default=str(ROOT / "target/fmu/RefrigerationPlant.fmu"))
    ap.add_argument("--controller", default=str(ROOT / "target/fmu/PidLffcController.fmu"))
    ap.add_argument("--scenario", default=str(ROOT / "scenarios/standard.csv"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a Real controller parameter, as for `harness bench --set`")
    a = ap.parse_args()
    sets = {k: float(v) for k, v in (s.split("=", 1) for s in a.set)}
    runs = [trial(Path(a.plant), Path(a.controller), Path(a.scenario), sets) for _ in range(a.repeat)]
    times = [r[0] for r in runs]
    steps = runs[0][1]
    best = min(runs, key=lambda r: r[0])
    print(f"fmpy loop, one closed-loop trial (C1, {steps} of 1200 steps, h = 1 s, {a.repeat} runs): "
          f"best {min(times):.4f} s, mean {sum(times) / len(times):.4f} s, "
          f"{1e6 * min(times) / max(steps, 1):.1f} us per step")
    # Where the loop's time goes: the FMUs' doStep against Python and fmpy's ctypes wrappers
    # (set/get, scenario lookup), which no faster FMU removes.
    outside = best[0] - best[2]
    print(f"fmpy loop, best trial: {best[2]:.4f} s inside the two doStep calls, {outside:.4f} s outside "
          f"them ({1e6 * outside / max(steps, 1):.1f} us per step of Python loop, set/get through fmpy)")


if __name__ == "__main__":
    main()
