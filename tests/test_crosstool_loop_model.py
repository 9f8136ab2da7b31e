"""The closed-loop model C6 learns through, identified a second way (issue 13).

`fmu-controller/resources/c1_closed_loop.json` holds the step responses of C1 around the plant:
both outputs and both plant inputs after a unit step of Av (1 %) or N (1 Hz) added to C1's command
from t = 0, by central differences of +-2 % of the nominal Av and +-1 Hz (`harness/examples/
identify.rs`, `loop_model`). Here the same experiment is stepped from Python through fmpy's FMI
binding, written from that description: the responses must equal the committed file bit for bit.
This shows that the file is what these two FMUs give under another importer (agreement of tools
on the same binaries), not that the plant is right.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent / "crosscheck"))

import crosstool as ct  # noqa: E402
from fmpy import read_model_description  # noqa: E402
from fmpy_loop import _Unit  # noqa: E402


def _controller_nominal():
    # The experiment's step sizes come from the controller's declared start values, the ones a
    # user of any tool sees, not from a copy of them here.
    md = read_model_description(str(ct.fmu_path("PidLffcController")))
    start = {v.name: float(v.start) for v in md.modelVariables if v.name in ("Av_nominal", "N_nominal")}
    return start["Av_nominal"], start["N_nominal"]


SAMPLES = 1200


def _response(j: int, du: float):
    plant = _Unit(ct.fmu_path("RefrigerationPlant"), "plant")
    ctrl = _Unit(ct.fmu_path("PidLffcController"), "controller")
    for u in (plant, ctrl):
        u.slave.setupExperiment(startTime=0.0, stopTime=float(SAMPLES))
    ctrl.set("controller", 1)
    ctrl.set("lffc", 0)
    ctrl.set("Ts", 1.0)
    for u in (plant, ctrl):
        u.slave.enterInitializationMode()
        u.slave.exitInitializationMode()
    y = [plant.get("Tsec_evap_out"), plant.get("TSH")]
    r = list(y)
    ys, us = [], []
    for k in range(SAMPLES):
        ys.append(list(y))
        ctrl.set("Tsec_evap_out", y[0])
        ctrl.set("TSH", y[1])
        ctrl.set("Tsec_evap_out_ref", r[0])
        ctrl.set("TSH_ref", r[1])
        ctrl.step(float(k), 1.0)
        u = [ctrl.get("Av"), ctrl.get("N")]
        u[j] += du
        us.append(u)
        plant.set("Av", u[0])
        plant.set("N", u[1])
        plant.step(float(k), 1.0)
        y = [plant.get("Tsec_evap_out"), plant.get("TSH")]
    ctrl.close()
    plant.close()
    return ys, us


def test_fmpy_gives_the_committed_closed_loop_model_bit_for_bit():
    committed = json.loads((ct.ROOT / "fmu-controller" / "resources" / "c1_closed_loop.json").read_text())
    assert committed["version"] == 2
    av_nominal, _ = _controller_nominal()
    step_size = (0.02 * av_nominal, 1.0)
    for j in range(2):
        (yp, up), (ym, um) = _response(j, step_size[j]), _response(j, -step_size[j])
        for i in range(2):
            step = [(a[i] - b[i]) / (2 * step_size[j]) for a, b in zip(yp, ym)]
            input_step = [(a[i] - b[i]) / (2 * step_size[j]) for a, b in zip(up, um)]
            assert step == committed["step"][i][j], f"step[{i}][{j}]"
            assert input_step == committed["input_step"][i][j], f"input_step[{i}][{j}]"
        # physics of the shape: a step of a plant input moves that input by exactly 1 at t = 0
        # (C1 reacts from the next sample on), and C1's integrators take it back by the end
        own = committed["input_step"][j][j]
        assert abs(own[0] - 1.0) < 1e-12 and abs(own[-1]) < 1e-3, (own[0], own[-1])
