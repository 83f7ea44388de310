"""Benchmark: routhlab against heyoka used the way heyoka's own users write it — ``hy.lagrangian()``
on the same T and V (routhlab's symbolic Lagrangian in the full coordinates q = (r, ν, …), parameters
substituted, converted by ``hy.from_sympy``) and ``hy.taylor_adaptive`` — on three problems, side by
side in one process, on one core. heyoka is a benchmark-only extra (``pip install 'routhlab[bench]'``).

    .venv/bin/python bench/bench_heyoka.py [--quick]

Problems (issue 15's table): the physical hinged pair with a hinge mass 0.1, the printed metric, and
the rigid dumbbell (the locked hinge), each from the paper's stable x₂ perturbation (§7: ρ = 1, α̇ =
0.01, β̇ = −0.01, ν̇ = 1.0000375, ε = 0.005; the dumbbell with α̇ = 0.01).

Printed, per problem:
* the truth (heyoka in 80-bit long double) and, for each target error after 100 orbits (1e-10, 1e-13),
  of the state (x and ν) and of x alone (ν ≈ 628 there: its rounding unit is 1.1e-13, and routhlab sums
  it compensated, heyoka does not), the cheapest routhlab setting (gauss8/12/16 over a grid of steps per
  orbit) and the cheapest heyoka tolerance that reach it; cost per orbit, best of 5 (``simulate`` as a
  user calls it — its fixed cost per call is printed apart — and ``ta.propagate_until`` on a built
  integrator; heyoka's own repeats vary up to 2× at tight tolerances), and the ratio routhlab/heyoka;
* the work–precision table behind it (error and cost per orbit of every setting tried);
* energy over 10⁴ orbits at the 1e-10 settings: max |ΔE/E| and the log–log slope of its running
  maximum from orbit 100 on (0: bounded, 0.5: a random walk);
* ensembles (``--quick``: 100, else 1000 trajectories × 100 orbits, velocities perturbed): routhlab's
  ``simulate_ensemble`` on one thread against heyoka's ``taylor_adaptive_batch`` at its recommended SIMD
  width, per trajectory-orbit, with the count of failed members;
* cold and warm start: a fresh process from ``import`` to the first orbit computed, routhlab with an
  empty and with a warm kernel cache, heyoka building its integrator (its JIT) each time.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

QUICK = "--quick" in sys.argv
ORBIT = 2 * math.pi
ND0 = 1.0000375
TARGETS = (1e-10, 1e-13)


def problems():
    import routhlab as rl
    pair = ([1.0, 0.0, math.pi], [0.0, 0.01, -0.01])
    return {
        "hinge mass 0.1": (rl.models.hinged_pair(length=0.005, hinge_mass=0.1), *pair),
        "printed metric": (rl.models.hinged_pair(length=0.005, metric="paper"), *pair),
        "rigid dumbbell": (rl.models.dumbbell(length=0.005), [1.0, 0.0], [0.0, 0.01]),
    }


def timed(f, repeat=1):
    best, out = math.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t)
    return best, out


def err_routhlab(tr, truth):
    return float(max(np.abs(tr.x[-1] - truth.x[-1]).max(), abs(tr.nu[-1] - truth.nu[-1])))


def full_state(model, x0, xd0):
    """(q0, q̇0) in the full coordinates (r, ν, x₁, …) at ν = 0."""
    return np.insert(np.asarray(x0, float), 1, 0.0), np.insert(np.asarray(xd0, float), 1, ND0)


def err_parts(x, nu, truth):
    """(error of the shape and radius x, error of the orbital angle ν) at the end: after 100 orbits ν ≈ 628,
    whose rounding unit is 1.1e-13, so ν's error is where an uncompensated sum shows first."""
    return float(np.abs(np.asarray(x) - truth.x[-1]).max()), float(abs(nu - truth.nu[-1]))


def heyoka_system(model):
    """hy.lagrangian on routhlab's L = T − V (full coordinates, numbers substituted), and the
    energy T + V as a compiled function of the state."""
    import heyoka as hy
    import routhlab as rl
    S = rl.mechanics(model).symbolic
    n = len(S.q)
    qs = [hy.make_vars(f"q{i}") for i in range(n)]
    qd = [hy.make_vars(f"qd{i}") for i in range(n)]
    mapping = {**{S.q[i]: qs[i] for i in range(n)}, **{S.qdot[i]: qd[i] for i in range(n)}}
    L = hy.from_sympy(S.numeric(S.lagrangian), mapping)
    E = hy.from_sympy(S.numeric(S.energy), mapping)
    return hy.lagrangian(L, qs, qd), hy.cfunc([E], qs + qd), n


def newton_corrections(model, x0, xd0, method, spo, orbits=20):
    """Mean (and max) Newton corrections per step of a Gauss method, by its compiled Newton driver and
    update called step by step (the loops do not report them), at the default tol 1e-15, max_newton 30."""
    import routhlab as rl
    from routhlab.integrators import get_method
    mech, m = rl.mechanics(model), get_method(method)
    k, co = mech.kernels, m.coefficients
    x, xd = np.array(x0, float), np.array(xd0, float)
    p = mech.momentum(np.insert(x, 1, 0.0), np.insert(xd, 1, ND0))
    y = mech.reduce(p).canonical_momentum(x, xd)
    nu, acc, work, ws = np.zeros(1), np.zeros(1), m.initial_work(xd), k.workspace(m.stages)
    frc = rl.integrators.Force(len(x)).data(1)
    dt, its = ORBIT / spo, []
    for n in range(orbits * spo):
        st, it, _ = k.newton_gauss(co, x, y, n * dt, mech.P, p, dt, 1e-15, 30, work, frc, 0, ws)
        if st == 0:
            st = k.gauss_finish(co, x, y, nu, acc, n * dt, mech.P, p, dt, work, frc, 0, ws)
        if st != 0:
            break
        its.append(it)
    return float(np.mean(its)), int(np.max(its))


class _State:
    """The end state of a run in routhlab's layout (x = q without ν; ν) for err_routhlab."""

    def __init__(self, q, n):
        q = np.asarray(q[:n], dtype=float)
        self.x, self.nu = np.delete(q, 1)[None, :], np.array([q[1]])


def long_double_truth(system, q0, qd0, T):
    """The state at T by heyoka in 80-bit long double (tol 1e-19, its epsilon), and its distance
    from the same at tol 1e-17: the truth and its floor, independent of routhlab's schemes."""
    import heyoka as hy
    out = []
    for tol in (1e-19, 1e-17):
        ta = hy.taylor_adaptive(system, np.array(list(q0) + list(qd0), dtype=np.longdouble), tol=np.longdouble(tol),
                                fp_type=np.longdouble)
        ta.propagate_until(np.longdouble(T))
        out.append(_State(ta.state, len(q0)))
    return out[0], err_routhlab(out[1], out[0])


def main():
    import heyoka as hy
    import numba

    import routhlab as rl
    from routhlab.integrators import simulate, simulate_ensemble
    numba.set_num_threads(1)
    print(f"heyoka {hy.__version__}, routhlab {rl.__version__}, numba {numba.__version__}; one thread each; "
          f"heyoka SIMD width {hy.recommended_simd_size()}")
    summary = []
    for name, (model, x0, xd0) in problems().items():
        orbits = 100
        T = orbits * ORBIT
        kw = dict(nu_dot0=ND0, t_end=T)
        simulate(model, x0, xd0, nu_dot0=ND0, t_end=0.1, dt=0.01, method="gauss8")       # compile / load
        system, energy, nq = heyoka_system(model)
        q0, qd0 = full_state(model, x0, xd0)
        truth, floor = long_double_truth(system, q0, qd0, T)
        c8 = simulate(model, x0, xd0, dt=T / 40000, method="composition8", save_every=40000, **kw)
        overhead, _ = timed(lambda: simulate(model, x0, xd0, nu_dot0=ND0, t_end=0.01, dt=0.01, method="gauss8"), 5)
        print(f"\n== {name} (truth: heyoka in 80-bit long double at tol 1e-19, within {floor:.1e} of tol 1e-17; "
              f"routhlab composition8 at 400 steps/orbit is {err_routhlab(c8, truth):.1e} from it; simulate's "
              f"fixed cost per call {overhead * 1e3:.2f} ms, included below)")
        table = []      # (method, steps per orbit, (error of x, of ν), s/orbit, status)
        for method in ("gauss8", "gauss12", "gauss16"):
            for spo in (2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 24, 32, 40, 48, 64):
                n = spo * orbits
                run = lambda: simulate(model, x0, xd0, dt=T / n, method=method, save_every=n, **kw)  # noqa: E731
                tr = run()
                if not tr.ok:
                    table.append((method, spo, (math.inf, math.inf), math.nan, tr.status))
                    continue
                e = err_parts(tr.x[-1], tr.nu[-1], truth)
                t, _ = timed(run, 5)
                table.append((method, spo, e, t / orbits, "ok"))
                if max(e) <= min(TARGETS) / 3:
                    break
        htable = []     # (setting, error, s/orbit, tol): high_accuracy is heyoka's mode for tight tolerances
        for tol, ha in [(t, False) for t in (1e-9, 1e-10, 1e-11, 1e-12, 1e-13, 1e-14, 1e-15, 1e-16)] + \
                [(t, True) for t in (1e-13, 1e-14, 1e-15, 1e-16)]:
            ta = hy.taylor_adaptive(system, list(q0) + list(qd0), tol=tol, high_accuracy=ha)

            def prop(ta=ta):
                ta.time = 0.0
                ta.state[:] = list(q0) + list(qd0)
                ta.propagate_until(T)
                return ta.state.copy()
            st = prop()
            t, _ = timed(prop, 5)
            htable.append((f"{tol:g}{' high_accuracy' if ha else ''}", err_parts(np.delete(st[:nq], 1), st[1], truth),
                           t / orbits, tol, ha))
        print("   routhlab work–precision (steps/orbit: error of x / of ν after 100 orbits, ms/orbit):")
        for method in ("gauss8", "gauss12", "gauss16"):
            cells = [f"{spo}: {e[0]:.1e}/{e[1]:.1e}, {c * 1e3:.3f}" if st == "ok" else f"{spo}: {st}"
                     for m, spo, e, c, st in table if m == method]
            print(f"     {method:8s} " + " | ".join(cells))
        print("   heyoka work–precision (tol: error of x / of ν, ms/orbit): " +
              " | ".join(f"{lab}: {e[0]:.1e}/{e[1]:.1e}, {c * 1e3:.3f}" for lab, e, c, _, _ in htable))
        picks = {}
        for crit, part in (("state", max), ("x only", lambda e: e[0])):
            for target in TARGETS:
                r = min(((c, m, spo, part(e)) for m, spo, e, c, st in table if st == "ok" and part(e) <= target),
                        default=None)
                h = min(((c, lab, part(e), tol, ha) for lab, e, c, tol, ha in htable if part(e) <= target),
                        default=None)
                if crit == "state":
                    picks[target] = (r, h)
                rs = (f"routhlab {r[1]} {r[2]} steps/orbit {r[0] * 1e3:.3f} ms/orbit ({(r[0] - overhead / orbits) * 1e3:.3f} "
                      f"without simulate's fixed cost; error {r[3]:.1e})") if r else "routhlab: not reached"
                hs = f"heyoka tol {h[1]} {h[0] * 1e3:.3f} ms/orbit (error {h[2]:.1e})" if h else \
                    "heyoka: not reached at any tolerance tried"
                ratio = f"{r[0] / h[0]:.2f}" if r and h else ("routhlab only" if r else ("heyoka only" if h else
                                                                                        "neither"))
                print(f"   {crit}, at ≤ {target:g}: {rs}; {hs}; routhlab/heyoka {ratio}")
                summary.append((name, f"{crit} ≤ {target:g}", ratio))
        # energy over 10⁴ orbits at the 1e-10 settings
        r, h = picks[1e-10]
        if r:
            mean, mx = newton_corrections(model, x0, xd0, r[1], r[2])
            print(f"   Newton corrections per step, {r[1]} at {r[2]} steps/orbit: mean {mean:.2f}, max {mx} (goal ≤ 4 "
                  "on average)")
        if r and h:
            N = 1000 if QUICK else 10000
            Tl = N * ORBIT
            tr = simulate(model, x0, xd0, nu_dot0=ND0, t_end=Tl, dt=ORBIT / r[2], method=r[1], save_every=r[2])
            er = np.abs(tr.energy - tr.energy[0]) / abs(tr.energy[0])
            ta = hy.taylor_adaptive(system, list(q0) + list(qd0), tol=h[3], high_accuracy=h[4])
            grid = np.arange(N + 1) * ORBIT
            out = ta.propagate_grid(grid)[5]
            E = energy(out.T.copy()).ravel()
            eh = np.abs(E - E[0]) / abs(E[0])

            def slope(e):
                run = np.maximum.accumulate(np.maximum(e[1:], 1e-300))
                k = np.arange(1, len(e))
                sel = k >= 100
                return float(np.polyfit(np.log(k[sel]), np.log(run[sel]), 1)[0])
            print(f"   energy over {N} orbits: routhlab {r[1]} max |ΔE/E| {er.max():.1e} (slope {slope(er):.2f}, "
                  f"status {tr.status}); heyoka tol {h[1]} max {eh.max():.1e} (slope {slope(eh):.2f})")
            # ensembles, per core
            K = 100 if QUICK else 1000
            rng = np.random.default_rng(1)
            XD = np.tile(np.asarray(xd0, float), (K, 1))
            XD[:, 1:] += rng.normal(0.0, 1e-3, (K, XD.shape[1] - 1))
            X = np.tile(np.asarray(x0, float), (K, 1))
            simulate_ensemble(model, X[:2], XD[:2], nu_dot0=ND0, t_end=2 * ORBIT / r[2], dt=ORBIT / r[2], method=r[1])
            t_r, ens = timed(lambda: simulate_ensemble(model, X, XD, nu_dot0=ND0, t_end=T, dt=ORBIT / r[2],
                                                       method=r[1]))
            B = hy.recommended_simd_size()
            Kb = (K // B) * B
            st0 = np.column_stack([np.insert(X[j], 1, 0.0).tolist() + np.insert(XD[j], 1, ND0).tolist()
                                   for j in range(Kb)])
            tb = hy.taylor_adaptive_batch(system, st0[:, :B].copy(), tol=h[3], high_accuracy=h[4])

            def batch():
                for j in range(0, Kb, B):
                    tb.set_time(0.0)
                    tb.state[:] = st0[:, j:j + B]
                    tb.propagate_until(T)
            t_h, _ = timed(batch)
            per_r, per_h = t_r / (K * orbits), t_h / (Kb * orbits)
            # the members' own single runs (the perturbed members take more Newton passes than the x₂ start:
            # session 15 measured 148 µs per orbit for them against 88 for the start, and 142 in the ensemble)
            good = np.nonzero(np.asarray(ens.ok))[0][:20]
            t_s, _ = timed(lambda: [simulate(model, X[j], XD[j], nu_dot0=ND0, t_end=T, dt=ORBIT / r[2], method=r[1],
                                             save_every=10**6) for j in good])
            per_s = t_s / (len(good) * orbits)
            print(f"   ensemble {K} × {orbits} orbits, one core: routhlab {per_r * 1e6:.1f} µs per trajectory-orbit "
                  f"({int(np.sum(~ens.ok))} of {K} failed; single runs of {len(good)} members {per_s * 1e6:.1f}, of "
                  f"the unperturbed start {r[0] * 1e6:.1f}), heyoka batch ({B} lanes) "
                  f"{per_h * 1e6:.1f} (single {h[0] * 1e6:.1f}); routhlab/heyoka {per_r / per_h:.2f}")
    print("\n== summary: routhlab/heyoka cost per orbit at matched accuracy (goal ≤ 0.5)")
    for name, target, ratio in summary:
        print(f"   {name:15s} {target:16s}: {ratio}")
    start_times()


def start_times():
    """A fresh process from import to one orbit computed (the hinged pair with a hinge mass, gauss8)."""
    rl_code = ("import time; t=time.perf_counter(); import routhlab as rl; "
               "rl.simulate(rl.models.hinged_pair(length=0.005, hinge_mass=0.1), [1.0, 0.0, 3.141592653589793], "
               "[0.0, 0.01, -0.01], nu_dot0=1.0000375, t_end=6.283185307179586, dt=0.5, method='gauss8'); "
               "print(time.perf_counter()-t)")
    hy_code = ("import time; t=time.perf_counter(); import heyoka as hy, sys; sys.path.insert(0, 'bench'); "
               "import bench_heyoka as b, numpy as np; m, x0, xd0 = b.problems()['hinge mass 0.1']; "
               "s, e, n = b.heyoka_system(m); q0, qd0 = b.full_state(m, x0, xd0); "
               "ta = hy.taylor_adaptive(s, list(q0) + list(qd0), tol=1e-12); ta.propagate_until(6.283185307179586); "
               "print(time.perf_counter()-t)")
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "ROUTHLAB_CACHE": cache}
        cold = float(subprocess.run([sys.executable, "-c", rl_code], env=env, capture_output=True, text=True,
                                    check=True).stdout.split()[-1])
        warm = float(subprocess.run([sys.executable, "-c", rl_code], env=env, capture_output=True, text=True,
                                    check=True).stdout.split()[-1])
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    hyt = float(subprocess.run([sys.executable, "-c", hy_code], cwd=here, capture_output=True, text=True,
                               check=True).stdout.split()[-1])
    print(f"\n== start, fresh process to the first orbit (hinge-mass pair): routhlab cold {cold:.1f} s (empty kernel "
          f"cache; goal ≤ 5), warm {warm:.2f} s (goal ≤ 0.5); heyoka {hyt:.1f} s (its JIT, every time)")


if __name__ == "__main__":
    main()
