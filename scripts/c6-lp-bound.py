#!/usr/bin/env python3
"""The lowest J against C1 that any feedforward added to C1 reaches on the identified linear
closed-loop model: a linear program over the whole trial (README, "C6").

On the model C6 learns through (`fmu-controller/resources/c1_closed_loop.json`: the step responses
of both outputs and both plant inputs to a feedforward step), a feedforward x moves C1's recorded
standard trial (`tests/data/controller/c1_standard_trial.csv`) to e = e0 - G x and v = v0 + H x.
J (benchmark.md §3, as the controller samples the trial: IAE, the four standard ITAE windows and
IAVU, each against C1's) is then a weighted sum of absolute values of affine functions of x, so
its minimum over x (the first sample held at 0, as C6 holds it) is an LP, solved by scipy's
HiGHS. The result is a figure of the linear model, not of the plant: C6's own learned inputs
score differently on the model than on the plant.

    .venv/bin/python scripts/c6-lp-bound.py      (about 4 minutes on this project's machine)
    .venv/bin/python scripts/c6-lp-bound.py --score FILE.csv
        J on the model of the feedforward a harness trial CSV recorded (`controller.Av_ff`,
        `controller.N_ff`; row k + 1 holds sample k's), instead of the LP: how far the model is
        from the plant for that input.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

ROOT = Path(__file__).resolve().parents[1]
WINDOWS = [(0, 100, 200), (1, 300, 150), (1, 600, 150), (1, 900, 300)]  # (output, tc, tw)
TRUNC = 1e-6  # pulse entries below this share of the peak are dropped (settled responses)


def pulses(step, n):
    s = np.asarray(step, dtype=float)
    s = np.concatenate([s, np.full(max(0, n - len(s)), s[-1])])[:n]
    return np.diff(np.concatenate([[0.0], s]))


def toeplitz(h):
    """Sparse lower-triangular Toeplitz of the pulse h: [k, l] = h[k - l]."""
    n, big = len(h), np.abs(h).max()
    rows, cols, vals = [], [], []
    for lag in np.flatnonzero(np.abs(h) > TRUNC * big):
        k = np.arange(lag, n)
        rows.append(k)
        cols.append(k - lag)
        vals.append(np.full(len(k), h[lag]))
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(n, n))


def main():
    model = json.loads((ROOT / "fmu-controller/resources/c1_closed_loop.json").read_text())
    data = np.loadtxt(ROOT / "tests/data/controller/c1_standard_trial.csv", delimiter=",",
                      skiprows=1)
    e0, v0 = data[:, 1:3].T, data[:, 3:5].T
    n = e0.shape[1]
    t = np.arange(n, dtype=float)
    d0 = np.diff(np.concatenate([np.zeros((2, 1)), v0], axis=1), axis=1)

    def indices(e, d):
        itae = [((t - tc) * np.abs(e[i]))[(t >= tc) & (t < tc + tw)].sum() for i, tc, tw in WINDOWS]
        return [np.abs(e[0]).sum(), np.abs(e[1]).sum(), *itae, np.abs(d[0]).sum(), np.abs(d[1]).sum()]

    ref = indices(e0, d0)
    G = sp.bmat([[toeplitz(pulses(model["step"][i][j], n)) for j in range(2)] for i in range(2)])
    # the moves D v of the plant inputs: the differenced input pulses
    DH = sp.bmat([[toeplitz(np.diff(np.concatenate([[0.0], pulses(model["input_step"][i][j], n)])))
                   for j in range(2)] for i in range(2)])
    # variables: x (2n), |e| bounds (2n), |d| bounds (2n)
    w_e = np.zeros(2 * n)
    for i in range(2):
        w = np.full(n, 1.0 / ref[i])
        for k, (ii, tc, tw) in enumerate(WINDOWS):
            if ii == i:
                m = (t >= tc) & (t < tc + tw)
                w[m] += (t[m] - tc) / ref[2 + k]
        w_e[i * n:(i + 1) * n] = w / 8
    w_d = np.concatenate([np.full(n, 1.0 / ref[6]), np.full(n, 1.0 / ref[7])]) / 8
    cost = np.concatenate([np.zeros(2 * n), w_e, w_d])
    eye, zero = sp.identity(2 * n, format="csr"), sp.csr_matrix((2 * n, 2 * n))
    ev, dv = e0.reshape(-1), d0.reshape(-1)
    a = sp.vstack([
        sp.hstack([-G, -eye, zero]),  # e0 - G x <= s_e
        sp.hstack([G, -eye, zero]),  # -(e0 - G x) <= s_e
        sp.hstack([DH, zero, -eye]),  # d0 + DH x <= s_d
        sp.hstack([-DH, zero, -eye]),  # -(d0 + DH x) <= s_d
    ]).tocsc()
    b = np.concatenate([-ev, ev, -dv, dv])
    names = ["RIAE1", "RIAE2", "RITAE1", "RITAE2(300)", "RITAE2(600)", "RITAE2(900)", "RIAVU1", "RIAVU2"]

    def report(label, x):
        e, d = (ev - G @ x).reshape(2, n), (dv + DH @ x).reshape(2, n)
        rel = [v / r for v, r in zip(indices(e, d), ref)]
        print(f"{label}: {np.mean(rel):.4f}")
        print("  " + ", ".join(f"{k} {v:.3f}" for k, v in zip(names, rel)))

    if len(sys.argv) == 3 and sys.argv[1] == "--score":
        import csv
        rows = list(csv.DictReader(open(sys.argv[2])))
        x = np.array([[float(r[c]) for r in rows[1:n + 1]] for c in ("controller.Av_ff", "controller.N_ff")])
        report(f"J on the linear model of the feedforward in {sys.argv[2]}", x.reshape(-1))
        return
    bounds = [(None, None)] * (2 * n) + [(0, None)] * (4 * n)
    bounds[0] = bounds[n] = (0.0, 0.0)
    print(f"LP: {a.shape[1]} variables, {a.shape[0]} rows, {a.nnz} nonzeros", flush=True)
    t0 = time.time()
    res = linprog(cost, A_ub=a, b_ub=b, bounds=bounds, method="highs-ipm")
    if res.status != 0:
        sys.exit(f"LP not solved: {res.message}")
    print(f"solved in {time.time() - t0:.0f} s")
    report("lowest J on the linear model", res.x[:2 * n])


if __name__ == "__main__":
    main()
