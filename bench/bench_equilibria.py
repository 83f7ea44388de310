"""Benchmark: all relative equilibria of the hinged pair at one radius (warm), and the cost of
continuation points.

    .venv/bin/python bench/bench_equilibria.py

Targets (issue 3): all equilibria at one radius ≤ 0.5 s warm; 1000 continuation points ≤ 5 s.
"""

import time

import routhlab as rl
from routhlab.equilibria import relative_equilibria
from routhlab.equilibria.continuation import continue_equilibria


def best(f, repeat=3):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t)
    return min(ts), out


def main():
    for metric in ("lagrangian", "paper"):
        model = rl.models.hinged_pair(length=0.005, metric=metric)
        relative_equilibria(model, radius=1.0)  # warm: kernels compiled or loaded
        t, eqs = best(lambda: relative_equilibria(model, radius=1.0))
        print(f"hinged pair ({metric:10s}) all equilibria at radius 1: {t:6.3f} s warm "
              f"({len(eqs.isolated)} isolated, {len(eqs.families)} families, {len(eqs)} reported)")
    model = rl.models.hinged_pair(length=0.005, metric="paper")
    continue_equilibria(model, "length", 0.005, 0.006, radius=1.0, steps=5, equilibrium="x2")
    t, br = best(lambda: continue_equilibria(model, "length", 0.005, 0.05, radius=1.0, steps=1000,
                                             equilibrium="x2"), repeat=1)
    npts = sum(len(b.points) for b in br)
    print(f"continuation of x2 in length: {npts} points in {t:.2f} s ({t / npts * 1e3:.2f} ms per point, "
          f"each with its stability verdict); 1000 points: {1000 * t / npts:.2f} s")


if __name__ == "__main__":
    main()
