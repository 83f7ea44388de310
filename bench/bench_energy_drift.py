"""Benchmark: is there a systematic energy drift? (issue 12, defect 3)

    .venv/bin/python bench/bench_energy_drift.py [orbits ...]

A 3-link chain with hinge springs near its radial relative equilibrium (r = 1), 16 members with
perturbed shape rates, gauss12 and composition8 at Δt = 0.03 (≈ 209 steps per orbit), run as
ensembles to 250, 1000 and 4000 orbits. Printed per method and horizon: the mean and the spread
of ΔE/E over the members, and the growth exponent of |mean| between horizons (1: a linear drift,
0.5: a random walk of rounding errors, 0: bounded). The issue measured −9.3e-15, −3.4e-14,
−1.2e-13 (exponent ≈ 0.95, all negative) before the Newton and summation changes.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

import routhlab as rl
from routhlab.integrators import simulate_ensemble

CHAIN = rl.models.chain((1.0, 2.0, 1.0), lengths=0.01, base_mass=0.5, stiffness=1e-4)


def main():
    horizons = [int(a) for a in sys.argv[1:]] or [250, 1000, 4000]
    K = 16
    rng = np.random.default_rng(3)
    x0 = np.tile([1.0, 0.0, 0.0, 0.0], (K, 1))
    xd0 = np.column_stack([np.zeros(K), rng.normal(0, 1e-3, (K, 3))])
    dt = 0.03
    for method in ("gauss12", "composition8"):
        simulate_ensemble(CHAIN, x0[:2], xd0[:2], nu_dot0=1.0, t_end=dt, dt=dt, method=method)   # compile
        means = []
        for orbits in horizons:
            steps = int(round(orbits * 2 * math.pi / dt))
            t0 = time.perf_counter()
            ens = simulate_ensemble(CHAIN, x0, xd0, nu_dot0=1.0, t_end=steps * dt, dt=dt, method=method)
            wall = time.perf_counter() - t0
            rel = (ens.energy - ens.energy0) / np.abs(ens.energy0)
            means.append(rel.mean())
            print(f"{method:12s} {orbits:5d} orbits ({steps} steps, {wall:.0f} s): mean ΔE/E {rel.mean():+.2e}, "
                  f"std {rel.std():.2e}, negative {int(np.sum(rel < 0))}/{K}, all ok: {bool(ens.ok.all())}")
        m = np.abs(np.array(means))
        if len(m) > 1 and np.all(m > 0):
            slope = np.polyfit(np.log(horizons), np.log(m), 1)[0]
            print(f"{method:12s} growth exponent of |mean ΔE/E|: {slope:.2f} (1 drift, 0.5 random walk, 0 bounded)")


if __name__ == "__main__":
    main()
