"""One million orbits of the paper's stable x2 perturbation (printed metric, ε = 0.005) on one
core, with composition6 at dt = T_orbit/32 and with gauss12 (6-stage Gauss–Legendre) at
dt = T_orbit/8; prints the wall time and the energy error by quarter of the run.

    .venv/bin/python bench/bench_million_orbits.py [ORBITS]

Target (issue 5): 10⁶ orbits ≤ 10 minutes, relative energy error ≤ 1e-12, no secular drift.
"""

import math
import sys
import time

import numpy as np

import routhlab as rl


def run(model, orbits, method, spo):
    dt = 2 * math.pi / spo
    rl.simulate(model, [1, 0, math.pi], [0, 0.01, -0.01], nu_dot0=1.0000375, t_end=dt, dt=dt, method=method)
    t = time.perf_counter()
    tr = rl.simulate(model, [1, 0, math.pi], [0, 0.01, -0.01], nu_dot0=1.0000375, t_end=orbits * spo * dt, dt=dt,
                     method=method, save_every=spo * max(1, orbits // 10000))
    wall = time.perf_counter() - t
    e = np.abs(tr.energy - tr.energy[0]) / abs(tr.energy[0])
    q = len(e) // 4
    print(f"{method}, dt = T_orbit/{spo}: {orbits} orbits in {wall:.1f} s ({wall / 60:.2f} min), status {tr.status}; "
          f"max |ΔE/E| = {e.max():.2e}; by quarter: " + ", ".join(f"{e[i * q:(i + 1) * q].max():.2e}" for i in range(4)))
    # the last quarter's maximum over the first's: ≈ 2 (√4) for a round-off random walk, ≈ 4 for a
    # linear drift, ≈ 1 for an error that stays at a few ulps
    print(f"   last/first quarter max ratio {e[3 * q:].max() / max(e[:q].max(), 1e-300):.2f}")


def main():
    orbits = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
    model = rl.models.hinged_pair(length=0.005, metric="paper")
    run(model, orbits, "gauss12", 8)
    run(model, orbits, "composition6", 32)


if __name__ == "__main__":
    main()
