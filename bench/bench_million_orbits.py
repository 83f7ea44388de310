"""One million orbits of the paper's stable x2 perturbation (printed metric, ε = 0.005) with
composition6 at dt = T_orbit/32, on one core; prints the wall time and the energy error.

    .venv/bin/python bench/bench_million_orbits.py [ORBITS]

Target (issue 5): 10⁶ orbits ≤ 10 minutes, relative energy error ≤ 1e-12, no secular drift.
"""

import math
import sys
import time

import numpy as np

import routhlab as rl


def main():
    orbits = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
    model = rl.models.hinged_pair(length=0.005, metric="paper")
    dt = 2 * math.pi / 32
    rl.simulate(model, [1, 0, math.pi], [0, 0.01, -0.01], nu_dot0=1.0000375, t_end=dt, dt=dt, method="composition6")
    t = time.perf_counter()
    tr = rl.simulate(model, [1, 0, math.pi], [0, 0.01, -0.01], nu_dot0=1.0000375, t_end=orbits * 32 * dt, dt=dt,
                     method="composition6", save_every=32 * max(1, orbits // 10000))
    wall = time.perf_counter() - t
    e = np.abs(tr.energy - tr.energy[0]) / abs(tr.energy[0])
    q = len(e) // 4
    print(f"{orbits} orbits: {wall:.1f} s ({wall / 60:.2f} min), status {tr.status}; max |ΔE/E| = {e.max():.2e}; "
          f"by quarter: " + ", ".join(f"{e[i * q:(i + 1) * q].max():.2e}" for i in range(4)))
    A = np.column_stack([np.ones_like(tr.time), tr.time])
    coef, res, *_ = np.linalg.lstsq(A, tr.energy - tr.energy[0], rcond=None)
    sigma = math.sqrt(res[0] / (len(e) - 2) / np.sum((tr.time - tr.time.mean()) ** 2)) if len(res) else float("nan")
    print(f"energy drift: slope {coef[1]:.2e} ± {sigma:.1e} per time unit")


if __name__ == "__main__":
    main()
