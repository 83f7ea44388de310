"""Benchmark: the cost of control (issue "Control: steering the orbit…").

    .venv/bin/python bench/bench_control.py

* a forced step against an unforced one, per method, on the printed-metric hinged pair near the
  stable x₂ (the LQR hinge torque at x₂ as the force; the same run without it: both complete), in
  one process — the issue's target is ≤ 1.3×; a step's cost is the slope between runs of 20 and 80
  orbits, so that simulate's fixed cost per call (larger for a forced call) is apart;
* building the controller (equilibria, controllability, LQR) and the closed-loop run;
* the region-of-attraction estimate (16 members × 5 amplitudes × 10 orbits);
* DMOC with 400 nodes (the issue's target: ≤ 60 s on 2 cores): the energy manoeuvre of the bent hinged
  pair (ε = 0.05) over 2 and 4 orbits, and the wheel raising the dumbbell's circular orbit — IPOPT's
  time, the whole call (program built, solved), iterations, and the target reached in the replay;
  and the apse of an eccentric orbit turned by the hinge (the ν-carrying program).
  ``--jit`` adds the 4-orbit case with the step compiled in C (its compile time included).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

import routhlab as rl


def best(f, reps=3):
    t = []
    for _ in range(reps):
        t0 = time.perf_counter()
        f()
        t.append(time.perf_counter() - t0)
    return min(t)


def main():
    paper = rl.models.hinged_pair(length=0.005, metric="paper")
    t0 = time.perf_counter()
    x4 = rl.relative_equilibria(paper, radius=1.0).family("x4").at(alpha=math.pi / 6)
    t_eq = time.perf_counter() - t0
    t0 = time.perf_counter()
    ctl = rl.control.lqr(paper, x4, "hinge")
    t_lqr = time.perf_counter() - t0
    print(f"== equilibria {t_eq:.2f} s; controllability + LQR {t_lqr * 1e3:.1f} ms; closed loop "
          f"{', '.join(f'{s.real:.3g}{s.imag:+.3g}i' for s in ctl.closed_loop_spectrum)}")
    # the step costs on the stable x2 (both runs complete): unforced, and forced by the LQR hinge torque at x2
    x2 = [e for e in rl.relative_equilibria(paper, radius=1.0) if e.family == "x2"][0]
    ctl2 = rl.control.lqr(paper, x2, "hinge")
    T = 2 * math.pi / x2.orbital_rate
    x0 = x2.x + np.array([0.0, 1e-3, -5e-4])
    print("== forced (LQR hinge torque) against unforced step, from a 1e-3 perturbation of x2: the cost of a step is "
          "the slope between runs of 20 and 80 orbits (simulate's fixed cost per call apart; the forced call's is "
          "larger: the force data and the force at the saved rows)")
    for method, spo in (("discrete_routh", 256), ("midpoint", 64), ("trapezoid", 64), ("composition6", 16),
                        ("gauss8", 8), ("gauss12", 8)):
        cost = {}
        for orbits in (20, 80):
            n = orbits * spo
            run = dict(momentum=x2.momentum, t_end=orbits * T, dt=T / spo, method=method, save_every=n)
            a = rl.simulate(paper, x0, np.zeros(3), **run)
            b = rl.simulate(paper, x0, np.zeros(3), force=ctl2, **run)
            cost[orbits] = (n, best(lambda: rl.simulate(paper, x0, np.zeros(3), **run)),
                            best(lambda: rl.simulate(paper, x0, np.zeros(3), force=ctl2, **run)), a.status, b.status)
        (n1, u1, f1, _, _), (n2, u2, f2, sa, sb) = cost[20], cost[80]
        su, sf = (u2 - u1) / (n2 - n1), (f2 - f1) / (n2 - n1)
        print(f"   {method:15s} T/{spo:<4d} unforced {su * 1e6:7.3f} µs/step ({sa}), forced {sf * 1e6:7.3f} µs/step "
              f"({sb}): ratio {sf / su:.2f} (target ≤ 1.3); whole 20-orbit calls {f1 / u1:.2f} "
              f"(fixed cost per call {1e3 * (u1 - su * n1):.2f} / {1e3 * (f1 - sf * n1):.2f} ms)")
    t0 = time.perf_counter()
    ra = rl.control.region_of_attraction(ctl, amplitudes=(1e-3, 1e-2, 3e-2, 0.1, 0.3), members=16, orbits=10)
    print(f"== region of attraction (16 members × 5 amplitudes × 10 orbits): {time.perf_counter() - t0:.1f} s; "
          f"fraction held {ra.fraction.tolist()}; radius {ra.radius:g} rad")

    dmoc(jit="--jit" in sys.argv)


def dmoc(jit=False):
    import warnings
    print("== DMOC, 400 nodes (gauss8), target ≤ 60 s")
    bent = rl.models.hinged_pair(length=0.05, hinge_mass=0.1, hinge_stiffness=1e-2, hinge_rest_angle=2 * math.pi / 3)
    e3 = [e for e in rl.relative_equilibria(bent, radius=1.0) if e.family == "E3"][0]
    wheel = rl.models.dumbbell(length=0.005, wheel=0.01)
    f1 = [e for e in rl.relative_equilibria(wheel, radius=1.0) if e.family == "F1"][0]
    cases = [("bent pair, energy +1e-6, 2 orbits", bent, e3, {"energy": 1e-6}, 2, "hinge", False),
             ("bent pair, energy +1e-6, 4 orbits", bent, e3, {"energy": 1e-6}, 4, "hinge", False),
             ("dumbbell + wheel, radius 1 → 1.0002, 4 orbits", wheel, f1, {"radius": 1.0002}, 4, "wheel", False)]
    cases = [c + (0.0,) for c in cases]
    # the apse of an eccentric orbit (e₀ = 0.05) turned to +0.17 rad in 2 orbits (the free motion: +0.160)
    cases.append(("bent pair, apse +0.17 from e0 = 0.05, 2 orbits", bent, e3, {"apse": 0.17}, 2, "hinge", False, 0.05))
    if jit:
        cases.append(("bent pair, energy +1e-6, 4 orbits, jit", bent, e3, {"energy": 1e-6}, 4, "hinge", True, 0.0))
    for name, model, e, target, orbits, inp, j, ecc in cases:
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            plan = rl.control.transfer(model, e, target, orbits=orbits, inputs=inp, nodes=400, jit=j,
                                       eccentricity=ecc)
        total = time.perf_counter() - t0
        key = next(iter(target))
        got = plan.replay().achieved.get(key, float("nan"))
        print(f"   {name:48s} {plan.status:28s} {plan.iterations:4d} it, IPOPT {plan.solve_seconds:6.1f} s, "
              f"call {total:6.1f} s; replay {key} {got:.12g} (target {target[key]:g})")


if __name__ == "__main__":
    main()
