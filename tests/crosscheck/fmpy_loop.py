"""The PID2018 closed loop stepped from Python through fmpy's FMI 2.0 binding (fmpy.fmi2.FMU2Slave),
for checks that need a master fmpy does not ship.

fmpy's own masters for a coupled system are both Jacobi (fmpy.ssp and fmpy's container FMU); the
harness's default is controller-first Gauss-Seidel, and `harness learn` always uses it. This loop
makes the same FMI calls the harness documents in harness/src/cosim/master.rs, written independently:
- SetupExperiment(start, stop), parameters in Instantiated, external inputs at t0 (the value
  before any event at t0, as fmpy applies inputs before initialization);
- Initialization Mode: the plant's outputs (no feedthrough) to the controller's measurements,
  then the controller's commands to the plant; ExitInitializationMode; record t0;
- each step t_k = t0 + k h: Gauss-Seidel sets the controller's inputs (y(t_k), references at
  t_k after an event), steps it, reads u, sets the plant's inputs, steps it, reads y(t_k+1);
  Jacobi sets both units' inputs from the values at t_k, then steps both;
- Terminate (the controller writes its memory there when learning), FreeInstance.
External inputs are read with fmpy's CSV interpolation (fmpy.simulation.Input.interpolate),
linear for continuous inputs and the last row's value for discrete ones, as `fmpy simulate`
feeds them; the recorded scenario columns are the values the FMUs were given.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

import crosstool as ct


class _Unit:
    def __init__(self, fmu: Path, name: str):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.md = read_model_description(str(fmu))
        self.dir = extract(str(fmu))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=name)
        self.slave.instantiate(loggingOn=False)
        # Only the status categories: the FMU then says why a call failed, without a call trace.
        wanted = [c for c in ("logStatusWarning", "logStatusDiscard", "logStatusError")
                  if c in {lc.name for lc in self.md.logCategories}]
        if wanted:
            self.slave.setDebugLogging(True, wanted)
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output"]

    def set(self, name: str, value) -> None:
        v = self.vars[name]
        vr = [v.valueReference]
        if v.type == "Real":
            self.slave.setReal(vr, [float(value)])
        elif v.type in ("Integer", "Enumeration"):
            self.slave.setInteger(vr, [int(value)])
        elif v.type == "Boolean":
            self.slave.setBoolean(vr, [bool(value)])
        elif v.type == "String":
            self.slave.setString(vr, [str(value)])
        else:
            raise ValueError(f"{name}: type {v.type}")

    def get(self, name: str) -> float:
        v = self.vars[name]
        vr = [v.valueReference]
        if v.type == "Real":
            return self.slave.getReal(vr)[0]
        if v.type in ("Integer", "Enumeration"):
            return float(self.slave.getInteger(vr)[0])
        if v.type == "Boolean":
            return float(self.slave.getBoolean(vr)[0])
        raise ValueError(f"{name}: type {v.type}")

    def step(self, t: float, h: float) -> None:
        from fmpy.fmi1 import FMICallException

        try:
            self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        except FMICallException as e:
            # The FMU's own log line (printed by fmpy's logger above) says why.
            raise RuntimeError(f"{self.slave.instanceName}: fmi2DoStep({t}, {h}) returned "
                               f"status {e.status} under fmpy") from None

    def read_outputs(self) -> dict:
        return {v.name: self.get(v.name) for v in self.outputs if v.type != "String"}

    def close(self, terminate: bool = True) -> None:
        try:
            if terminate:
                self.slave.terminate()
            self.slave.freeInstance()
        finally:
            shutil.rmtree(self.dir, ignore_errors=True)


def closed_loop(scenario: np.ndarray, stop: float, step: float, controller_params: dict,
                algorithm: str = "gauss-seidel") -> np.ndarray:
    """One trial; returns time, the scenario columns at each point, and every output of both
    FMUs (controller outputs keep their names, the plant's too: the two sets are disjoint)."""
    from fmpy.simulation import Input

    if algorithm not in ("gauss-seidel", "jacobi"):
        raise ValueError(algorithm)
    t_s = scenario["time"]
    ext = [n for n in scenario.dtype.names if n != "time"]
    tables = {n: np.asarray(scenario[n], float).reshape(1, -1) for n in ext}

    def ext_value(n, t, after_event):
        v, _ = Input.interpolate(time=t, t=t_s, table=tables[n], discrete=n in discrete,
                                 after_event=after_event)
        return float(v[0])

    plant = _Unit(ct.fmu_path(ct.PLANT), "plant")
    ctrl = _Unit(ct.fmu_path(ct.CONTROLLER), "controller")
    units = {"plant": plant, "controller": ctrl}
    dest = {}
    for n in ext:
        owners = [u for u in units.values() if n in u.vars and u.vars[n].causality == "input"]
        if len(owners) != 1:
            raise ValueError(f"scenario column {n!r} is an input of {len(owners)} units")
        dest[n] = owners[0]
    discrete = {n for n, u in dest.items() if u.vars[n].variability == "discrete"}
    ok = False
    try:
        t0 = 0.0
        for u in units.values():
            u.slave.setupExperiment(startTime=t0, stopTime=stop)
        for k, v in controller_params.items():
            ctrl.set(k, v)
        for n, u in dest.items():
            u.set(n, ext_value(n, t0, False))
        for u in units.values():
            u.slave.enterInitializationMode()
        y = plant.read_outputs()
        for s, sv, _, dv in ct.LOOP:
            if s == "plant":
                ctrl.set(dv, y[sv])
        c = ctrl.read_outputs()
        for s, sv, _, dv in ct.LOOP:
            if s == "controller":
                plant.set(dv, c[sv])
        for u in units.values():
            u.slave.exitInitializationMode()
        y, c = plant.read_outputs(), ctrl.read_outputs()
        rows = [(t0, y, c)]
        n_steps = int(round((stop - t0) / step))
        for k in range(n_steps):
            t = t0 + k * step
            refs_and_dist = {n: ext_value(n, t, True) for n in ext}
            if algorithm == "gauss-seidel":
                for _, sv, d, dv in ct.LOOP:
                    if d == "controller":
                        ctrl.set(dv, y[sv])
                for n, u in dest.items():
                    if u is ctrl:
                        ctrl.set(n, refs_and_dist[n])
                ctrl.step(t, step)
                c = ctrl.read_outputs()
                for _, sv, d, dv in ct.LOOP:
                    if d == "plant":
                        plant.set(dv, c[sv])
                for n, u in dest.items():
                    if u is plant:
                        plant.set(n, refs_and_dist[n])
                plant.step(t, step)
                y = plant.read_outputs()
            else:
                for s, sv, d, dv in ct.LOOP:
                    units[d].set(dv, (y if s == "plant" else c)[sv])
                for n, u in dest.items():
                    u.set(n, refs_and_dist[n])
                ctrl.step(t, step)
                plant.step(t, step)
                y, c = plant.read_outputs(), ctrl.read_outputs()
            rows.append((t0 + (k + 1) * step, y, c))
        ok = True
    finally:
        ctrl.close(terminate=ok)
        plant.close(terminate=ok)
    names = ["time", *ext, *rows[0][1], *rows[0][2]]
    out = np.zeros(len(rows), dtype=[(n, np.float64) for n in names])
    for i, (t, yy, cc) in enumerate(rows):
        out["time"][i] = t
        for n in ext:
            out[n][i] = ext_value(n, t, True)
        for n, v in {**yy, **cc}.items():
            out[n][i] = v
    return out


def steady_outputs() -> dict:
    """The plant's outputs after initializing the plant FMU alone, at the controller's nominal
    inputs (the start values of its `Av_nominal`, `N_nominal`) and every other input at its start
    value: the steady state the standard scenario's reference offsets are relative to, as the
    harness takes it (`Loop::steady_outputs_for`; scenarios/README.md)."""
    from fmpy import read_model_description

    ctrl = {v.name: v for v in read_model_description(str(ct.fmu_path(ct.CONTROLLER))).modelVariables}
    plant = _Unit(ct.fmu_path(ct.PLANT), "plant")
    ok = False
    try:
        plant.slave.setupExperiment(startTime=0.0, stopTime=0.0)
        plant.slave.enterInitializationMode()
        for name, nominal in (("Av", "Av_nominal"), ("N", "N_nominal")):
            plant.set(name, float(ctrl[nominal].start))
        y = plant.read_outputs()
        plant.slave.exitInitializationMode()
        ok = True
    finally:
        plant.close(terminate=ok)
    return {n: float(y[n]) for n in ("Tsec_evap_out", "TSH")}
