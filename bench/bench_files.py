"""Benchmark: output that scales with the run (issue 12). All figures in one run, side by side.

    .venv/bin/python bench/bench_files.py [--million]

* a file-backed run against the same run in memory: the paper's §7 x2 perturbation, gauss12 at
  8 steps per orbit, one saved row per orbit, 10⁵ orbits (10⁶ with --million; the issue's
  target: within 10 %);
* the issue's small-chunk measurement: 200 000 midpoint steps saved every step, in 10 000
  chunks of 20 steps, file-backed against in memory (the former whole-file rewrite per chunk
  took 39 s against 3 s);
* the derived quantities of the saved rows (ẋ, ν̇, energy, momentum): the compiled kernel
  against the former per-row Python loop (one small solve per row), in this process.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import routhlab as rl
from routhlab.integrators import simulate

X0, XD0, ND0 = [1.0, 0.0, math.pi], [0.0, 0.01, -0.01], 1.0000375
MODEL = rl.models.hinged_pair(length=0.005, metric="paper")


def timed(f):
    t = time.perf_counter()
    out = f()
    return time.perf_counter() - t, out


def python_rows(mech, p, X, Y):
    """The former Trajectory.from_states: one solve per saved row, in Python (the baseline)."""
    k, P = mech.kernels, mech.P
    n = mech.model.n
    XD, NUD, E = np.empty((len(X), n)), np.empty(len(X)), np.empty(len(X))
    h, A, g, M = np.empty((n, n)), np.empty(n), np.empty(n), np.empty((n + 1, n + 1))
    for i in range(len(X)):
        xi = np.ascontiguousarray(X[i])
        Vp = k.reduced_basic(xi, P, p, h, A, g)
        z = Y[i] - p * A
        XD[i] = np.linalg.solve(h, z)
        E[i] = 0.5 * z @ XD[i] + Vp
        k.metric(xi, P, M)
        NUD[i] = (p - np.delete(M[:, 1], 1) @ XD[i]) / M[1, 1]
    return XD, NUD, E


def main():
    orbits = 1_000_000 if "--million" in sys.argv else 100_000
    spo = 8
    dt = 2 * math.pi / spo
    simulate(MODEL, X0, XD0, nu_dot0=ND0, t_end=10 * dt, dt=dt, method="gauss12")        # compile / load
    simulate(MODEL, X0, XD0, nu_dot0=ND0, t_end=10 * dt, dt=dt, method="midpoint")
    with tempfile.TemporaryDirectory() as d:
        # a first file written in the process imports xarray (~1.2 s, once): not a cost of the run
        simulate(MODEL, X0, XD0, nu_dot0=ND0, t_end=10 * dt, dt=dt, method="gauss12", out=Path(d) / "warm.nc")
        kw = dict(nu_dot0=ND0, t_end=orbits * spo * dt, dt=dt, method="gauss12", save_every=spo)
        tm, mem = timed(lambda: simulate(MODEL, X0, XD0, **kw))
        tf, fil = timed(lambda: simulate(MODEL, X0, XD0, out=Path(d) / "long.nc", **kw))
        size = (Path(d) / "long.nc").stat().st_size
        same = np.array_equal(mem.x, fil.x)
        print(f"== {orbits} orbits, gauss12, 8 steps/orbit, a row per orbit: in memory {tm:.2f} s, file-backed "
              f"{tf:.2f} s ({size / 1e6:.0f} MB); file/memory {tf / tm:.3f} (target ≤ 1.10); rows identical: {same}")
        kw = dict(nu_dot0=ND0, t_end=200_000 * 1e-3, dt=1e-3, method="midpoint", save_every=1)
        tm, mem = timed(lambda: simulate(MODEL, X0, XD0, **kw))
        tf, fil = timed(lambda: simulate(MODEL, X0, XD0, out=Path(d) / "small.nc", chunk_steps=20, **kw))
        print(f"== 200000 midpoint steps saved every step: in memory {tm:.2f} s; file-backed in 10000 chunks of "
              f"20 steps {tf:.2f} s; file/memory {tf / tm:.2f} (before: 39 s against 3 s, a whole-file rewrite per chunk)")
        mech = rl.mechanics(MODEL)
        p = float(mem.attrs["p"])
        X, Y = mem.rows["x"], mem.rows["y"]
        tc, _ = timed(lambda: rl.integrators.Trajectory.derive(mech, {"p": p}, {"time": mem.time, "x": X, "y": Y,
                                                                               "nu": mem.nu}))
        m = 20_000
        tp, (XD, _, E) = timed(lambda: python_rows(mech, p, X[:m], Y[:m]))
        tp *= len(X) / m
        print(f"== derived rows (ẋ, ν̇, E, momentum) of {len(X)} saved states: compiled {tc:.3f} s, former per-row "
              f"Python loop {tp:.2f} s (extrapolated from {m} rows); ratio {tp / tc:.0f}×; max |Δẋ| "
              f"{np.abs(XD - mem.xdot[:m]).max():.1e}, max |ΔE| {np.abs(E - mem.energy[:m]).max():.1e}")


if __name__ == "__main__":
    main()
