"""Benchmark: integrators on the paper's stable x2 perturbation (§7: ρ = 1, α = 0, β = π,
α' = 0.01, β' = −0.01, ν' = 1.0000375, ε = 0.005), with the printed metric and with the
physical metric plus a hinge mass 0.1 m. All figures in one run, side by side.

    .venv/bin/python bench/bench_integrators.py [--million]

* cost per orbit at matched accuracy (state error ≤ 1e-10 after 100 orbits against a
  tight reference): routhlab's best method against SciPy DOP853 on the full equations, once
  with routhlab's compiled right-hand side (the strongest SciPy set-up) and once on the
  SymPy-lambdified equations (what one writes without routhlab); heyoka, the way its users
  write it (``hy.lagrangian``), is in ``bench/bench_heyoka.py``;
* the million-orbit run (with --million; otherwise extrapolated from 10⁴ orbits);
* the cost of one compiled DiscreteRouth / Midpoint step;
* ensemble throughput (10⁴ trajectories × 1000 steps, numba prange on all cores).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

import routhlab as rl
from routhlab.integrators import simulate, simulate_ensemble

X0, XD0, ND0 = [1.0, 0.0, math.pi], [0.0, 0.01, -0.01], 1.0000375
ORBIT = 2 * math.pi
MODELS = {
    "paper metric": rl.models.hinged_pair(length=0.005, metric="paper"),
    "physical + hinge mass 0.1": rl.models.hinged_pair(length=0.005, hinge_mass=0.1),
}


def state_error(a, b):
    return float(max(np.abs(a.x[-1] - b.x[-1]).max(), abs(a.nu[-1] - b.nu[-1])))


def timed(f):
    t = time.perf_counter()
    out = f()
    return time.perf_counter() - t, out


def matched_accuracy(model, orbits=100):
    T = orbits * ORBIT
    # truth: composition8 at a small step, checked against a second, smaller one and against gauss16
    truth = simulate(model, X0, XD0, nu_dot0=ND0, t_end=T, dt=T / 40000, method="composition8", save_every=40000)
    check = simulate(model, X0, XD0, nu_dot0=ND0, t_end=T, dt=T / 60000, method="composition8", save_every=60000)
    g16 = simulate(model, X0, XD0, nu_dot0=ND0, t_end=T, dt=T / 4000, method="gauss16", save_every=4000)
    floor = max(state_error(truth, check), state_error(truth, g16))
    rows = []
    grids = {"gauss": [300, 350, 400, 450, 500, 600, 700, 800, 1000, 1200, 1400, 1700, 2000, 2400, 2800, 3400, 4000],
             "composition": [1000, 1400, 2000, 2800, 4000, 5600, 8000, 11300, 16000, 22600, 32000],
             "midpoint": [16000, 32000, 64000, 128000]}
    for method in ("gauss8", "gauss12", "gauss16", "composition6", "composition8", "midpoint"):
        for nstep in grids["composition" if method.startswith("comp") else method.rstrip("0123456789")]:
            dt = T / nstep
            tr = simulate(model, X0, XD0, nu_dot0=ND0, t_end=T, dt=dt, method=method, save_every=nstep)
            if tr.ok and state_error(tr, truth) <= 1e-10:
                t = min(timed(lambda: simulate(model, X0, XD0, nu_dot0=ND0, t_end=T, dt=dt, method=method,
                                                save_every=nstep))[0] for _ in range(3))
                rows.append((t / orbits, method, dt, state_error(tr, truth)))
                break
    best = min(rows)
    # DOP853 on the full Euler–Lagrange equations: the loosest rtol that meets the accuracy
    mech = rl.mechanics(model)
    k, P = mech.kernels, mech.P
    out = np.empty(4)

    def rhs(t, z):
        q, qd = z[:4], z[4:]
        k.full_accel(np.array([q[0], q[2], q[3]]), P, qd, out, 1e-12)
        return np.concatenate([qd, out])

    q0 = np.array([1.0, 0.0, 0.0, math.pi])
    qd0 = np.array([0.0, ND0, 0.01, -0.01])
    dop = _dop853(rhs, T, q0, qd0, truth, orbits)
    dopl = _dop853(_lambdified_rhs(model), T, q0, qd0, truth, orbits)
    return best, rows, dop, dopl, floor


def _lambdified_rhs(model):
    """The full Euler–Lagrange equations as a user would write them without routhlab's
    kernels: SymPy → lambdify (NumPy) for M(q), ∂M/∂q_k and ∇V, then M q̈ = ½[q̇ᵀ∂_kM q̇] − Ṁq̇ − ∇V
    by numpy.linalg.solve."""
    import sympy as sp

    S = rl.mechanics(model).symbolic
    qs = sp.symbols("q0:4")
    sub = {**S.params, S.x[0]: qs[0], S.x[1]: qs[2], S.x[2]: qs[3]}
    M = S.numeric(S.M).xreplace(sub)
    V = S.numeric(S.V).xreplace(sub)
    fM = sp.lambdify(qs, M, "numpy")
    fdM = sp.lambdify(qs, [sp.diff(M, q) for q in qs], "numpy")
    fdV = sp.lambdify(qs, [sp.diff(V, q) for q in qs], "numpy")

    def rhs(t, z):
        q, qd = z[:4], z[4:]
        Mq = np.array(fM(*q), dtype=float)
        dM = [np.array(d, dtype=float) for d in fdM(*q)]
        quad = np.array([qd @ d @ qd for d in dM])
        Md = sum(d * v for d, v in zip(dM, qd))
        acc = np.linalg.solve(Mq, 0.5 * quad - Md @ qd - np.array(fdV(*q), dtype=float))
        return np.concatenate([qd, acc])
    return rhs


def _dop853(rhs, T, q0, qd0, truth, orbits):
    """DOP853 at the loosest rtol that meets the accuracy: (s/orbit, rtol, error, nfev)."""
    from scipy.integrate import solve_ivp

    for rtol in (1e-10, 1e-11, 1e-12, 1e-13, 3e-14):
        t, sol = timed(lambda: solve_ivp(rhs, (0, T), np.concatenate([q0, qd0]), method="DOP853", rtol=rtol,
                                         atol=rtol * 1e-2))
        err = float(max(np.abs(sol.y[[0, 2, 3], -1] - truth.x[-1]).max(), abs(sol.y[1, -1] - truth.nu[-1])))
        if err <= 1e-10:
            return t / orbits, rtol, err, sol.nfev
    return None


def main():
    million = "--million" in sys.argv
    for name, model in MODELS.items():
        for meth in ("composition4", "composition6", "composition8", "midpoint", "discrete_routh", "trapezoid", "gauss8",
                     "gauss12", "gauss16"):
            simulate(model, X0, XD0, nu_dot0=ND0, t_end=0.1, dt=0.01, method=meth)  # compile / load
        best, rows, dop, dopl, floor = matched_accuracy(model)
        print(f"== {name}: cost per orbit at state error ≤ 1e-10 after 100 orbits (truth floor {floor:.1e})")
        for cost, method, dt, err in sorted(rows):
            print(f"   routhlab {method:13s} dt={dt:.4g}: {cost * 1e3:8.3f} ms/orbit (error {err:.1e})")
        for label, d in (("routhlab's compiled full RHS", dop), ("SymPy-lambdified full equations", dopl)):
            if d:
                print(f"   SciPy DOP853 ({label}) rtol={d[1]:g}: {d[0] * 1e3:8.3f} ms/orbit (error {d[2]:.1e}, "
                      f"{d[3]} RHS evaluations); ratio DOP853 / routhlab best ({best[1]}): {d[0] / best[0]:.1f}x")
            else:
                print(f"   SciPy DOP853 ({label}) did not reach 1e-10 at any tolerance tried")
    print("   heyoka (hy.lagrangian on the same T and V): bench/bench_heyoka.py")
    # long runs
    model = MODELS["paper metric"]
    orbits = 1_000_000 if million else 10_000
    dt = ORBIT / 32
    spo = 32
    t, tr = timed(lambda: simulate(model, X0, XD0, nu_dot0=ND0, t_end=orbits * spo * dt, dt=dt,
                                   method="composition6", save_every=spo * max(1, orbits // 10000)))
    e = np.abs(tr.energy - tr.energy[0]) / abs(tr.energy[0])
    print(f"== {orbits} orbits, composition6, dt = T_orbit/32: {t:.1f} s on one core "
          f"({'measured' if million else f'1e6 orbits extrapolated: {t * 1e6 / orbits / 60:.1f} min'}); "
          f"max |ΔE/E| = {e.max():.2e}; status {tr.status}")
    half = len(e) // 2
    print(f"   energy error growth: max over first half {e[:half].max():.2e}, second half {e[half:].max():.2e}")
    spo = 8
    dt = ORBIT / spo
    t, tr = timed(lambda: simulate(model, X0, XD0, nu_dot0=ND0, t_end=orbits * spo * dt, dt=dt, method="gauss12",
                                   save_every=spo * max(1, orbits // 10000)))
    e = np.abs(tr.energy - tr.energy[0]) / abs(tr.energy[0])
    half = len(e) // 2
    print(f"== {orbits} orbits, gauss12, dt = T_orbit/8: {t:.1f} s on one core "
          f"({'measured' if million else f'1e6 orbits extrapolated: {t * 1e6 / orbits / 60:.1f} min'}); "
          f"max |ΔE/E| = {e.max():.2e} (first half {e[:half].max():.2e}, second half {e[half:].max():.2e}); "
          f"status {tr.status}")
    # one compiled step
    mech = rl.mechanics(model)
    k = mech.kernels
    none = rl.integrators.Force(3)
    frc = none.data(1)
    for m in (rl.integrators.DiscreteRouth, rl.integrators.Midpoint, rl.integrators.Trapezoid):
        x = np.array(X0)
        p = mech.momentum(np.insert(x, 1, 0), np.insert(np.array(XD0), 1, ND0))
        y = mech.reduce(p).canonical_momentum(x, np.array(XD0))
        nst = 200000
        Xs, Ys, NU, W = np.empty((2, 3)), np.empty((2, 3)), np.empty(2), np.empty(2)
        w = np.array(XD0)
        run, co = m.entry(k), m.coefficients
        run(co, x.copy(), y.copy(), np.zeros(1), np.zeros(1), mech.P, p, 0, 1e-3, 10, nst, Xs, Ys, NU, W, 1e-15, 30,
            w.copy(), frc)
        t, _ = timed(lambda: run(co, x.copy(), y.copy(), np.zeros(1), np.zeros(1), mech.P, p, 0, 1e-3, nst, nst, Xs, Ys,
                                 NU, W, 1e-15, 30, w.copy(), frc))
        print(f"== compiled {m.title} step (dt = 1e-3): {t / nst * 1e9:.0f} ns")
    # the forced path: the generic scheme pages with a feedback torque (zero gain: the same motion)
    zero = rl.integrators.forces.feedback(np.zeros((3, 3)))
    for m in (rl.integrators.DiscreteRouth, rl.integrators.Midpoint):
        x = np.array(X0)
        p = mech.momentum(np.insert(x, 1, 0), np.insert(np.array(XD0), 1, ND0))
        y = mech.reduce(p).canonical_momentum(x, np.array(XD0))
        run, co = m.entry(k, forced=True), m.coefficients
        args = lambda n: (co, x.copy(), y.copy(), np.zeros(1), np.zeros(1), mech.P, p, 0, 1e-3, n, n,  # noqa: E731
                          np.empty((2, 3)), np.empty((2, 3)), np.empty(2), np.empty(2), 1e-15, 30, np.array(XD0),
                          zero.data(1))
        run(*args(10))
        t, _ = timed(lambda: run(*args(200000)))
        print(f"   {m.title} step through its generic page with a feedback force: {t / 200000 * 1e9:.0f} ns")
    # ensembles
    K = 10_000
    rng = np.random.default_rng(0)
    xs = np.tile(X0, (K, 1))
    xds = np.column_stack([np.zeros(K), rng.normal(0, 0.01, K), rng.normal(0, 0.01, K)])
    simulate_ensemble(model, xs[:4], xds[:4], nu_dot0=ND0, t_end=0.01, dt=0.01, method="discrete_routh")
    simulate_ensemble(model, xs[:4], xds[:4], nu_dot0=ND0, t_end=0.01, dt=0.01, method="midpoint")
    for method in ("discrete_routh", "midpoint"):
        t, ens = timed(lambda: simulate_ensemble(model, xs, xds, nu_dot0=ND0, t_end=10.0, dt=0.01, method=method))
        print(f"== ensemble {K} × 1000 steps, {method}: {t:.2f} s, {K * 1000 / t:.3g} trajectory-steps/s "
              f"(all {np.sum(ens.ok)} ok; set-up and final energies included)")


if __name__ == "__main__":
    main()
