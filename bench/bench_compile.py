"""Session 14's compile and Python-path figures, each with its baseline in the same run.

* first ``simulate`` from an empty kernel cache (a fresh process each), with Numba's typing memo
  (mechanics/typing_memo.py) and without it: midpoint and gauss8 on the hinge-mass pair;
* a compiled callable force (a kernel variant): a first process against a second one on the same cache;
* the reference integrator's right-hand side: one ``full_accel_q`` call against the former Python sum
  (np.delete, ``full_accel``, ``inertia`` and a second solve for M⁻¹Q), per call on the same states;
* Corollary 1's sphere search: the complexification inverted once per normal form against every call.

Run: ``.venv/bin/python bench/bench_compile.py`` (about 3 minutes on 2 cores; it compiles five times).
"""

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

FIRST_RUN = """
import time, sys
from routhlab.mechanics import typing_memo
if {off}:
    typing_memo.uninstall()
import routhlab as rl
t = time.perf_counter()
rl.simulate(rl.models.hinged_pair(length=0.005, hinge_mass=0.1), [1.0, 0.0, 3.141592653589793], [0.0, 0.01, -0.01],
            nu_dot0=1.0000375, t_end=6.5, dt=0.5, method="{method}")
print(time.perf_counter() - t)
"""

VARIANT = """
import time, numpy as np, routhlab as rl
from numba import njit
from routhlab.integrators import forces
G = np.array([0.3])
@njit
def pull(t, x, v, out):
    out[0] = -G[0] * (x[0] - 1.0)
t = time.perf_counter()
rl.simulate(rl.models.point_mass(), [1.05], [0.0], nu_dot0=1.0, t_end=6.0, dt=0.05, method="midpoint",
            force=forces.compiled(pull, 1))
print(time.perf_counter() - t)
"""


def fresh(code, cache):
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True, text=True,
                         env={**os.environ, "ROUTHLAB_CACHE": cache}, check=True)
    return float(out.stdout.split()[-1])


def first_runs():
    print("== first simulate from an empty kernel cache (hinge-mass pair, a fresh process each)")
    for method in ("midpoint", "gauss8"):
        t = {}
        for off in (True, False):
            with tempfile.TemporaryDirectory() as cache:
                t[off] = fresh(FIRST_RUN.format(off=off, method=method), cache)
        print(f"   {method:9s} without the typing memo {t[True]:6.1f} s, with it {t[False]:6.1f} s: "
              f"ratio {t[True] / t[False]:.2f}")


def variant():
    with tempfile.TemporaryDirectory() as cache:
        a, b = fresh(VARIANT, cache), fresh(VARIANT, cache)
    print(f"== a compiled callable force (point mass, midpoint): first process {a:.2f} s, second {b:.2f} s "
          f"(the variant from the disk cache): ratio {a / b:.1f}")


def reference_rhs():
    import routhlab as rl
    from routhlab.integrators import forces
    mech = rl.mechanics(rl.models.hinged_pair(length=0.005, hinge_mass=0.1))
    k, P, n = mech.kernels, mech.P, 3
    f = forces.feedback(np.diag([0.0, 1e-6, 2e-6]), [0.0, 0.0, np.pi], damping=[0.0, 1e-7, 1e-7])
    frc, kf = f.data(1), forces.kernels_for(mech, f)
    xq = np.array([0, 2, 3])
    rng = np.random.default_rng(1)
    zs = [np.concatenate([[1.0 + 0.01 * rng.normal(), rng.normal(), 3.0 + rng.normal(), 0.2 * rng.normal()],
                          0.1 * rng.normal(size=4), [0.0]]) for _ in range(200)]
    Qrow, XDrow, Trow, out, dz = np.empty((1, n)), np.empty((1, n)), np.empty(1), np.empty(n + 1), np.empty(2 * n + 3)
    Q = Qrow[0]

    def former(t, z):               # session 13's reference.rhs, forced
        q, qd = z[: n + 1], z[n + 1: 2 * n + 2]
        x = np.ascontiguousarray(np.delete(q, 1))
        k.full_accel(x, P, qd, out, mech.singular_tol)
        acc = out.copy()
        Trow[0] = t
        XDrow[0] = qd[xq]
        kf.force_rows(frc, 0, Trow, x[None, :], XDrow, Qrow)
        Qq = np.zeros(n + 1)
        Qq[xq] = Qrow[0]
        acc += np.linalg.solve(mech.inertia(q), Qq)
        return np.concatenate([qd, acc, [float(Qrow[0] @ qd[xq])]])

    def now(t, z):                  # reference.rhs today
        qd = z[n + 1: 2 * n + 2]
        x = z[xq]
        Trow[0] = t
        XDrow[0] = qd[xq]
        kf.force_rows(frc, 0, Trow, x[None, :], XDrow, Qrow)
        k.full_accel_q(x, P, qd, Q, dz[n + 1: 2 * n + 2], mech.singular_tol)
        dz[: n + 1] = qd
        dz[-1] = Q @ XDrow[0]
        return dz.copy()

    diff = max(np.abs(former(0.1, z) - now(0.1, z)).max() for z in zs)
    t = {}
    for name, fn in (("former", former), ("now", now)):
        best = np.inf
        for _ in range(5):
            t0 = time.perf_counter()
            for z in zs:
                fn(0.1, z)
            best = min(best, (time.perf_counter() - t0) / len(zs))
        t[name] = best
    print(f"== reference right-hand side with a feedback force: former {t['former'] * 1e6:.1f} µs per call, now "
          f"{t['now'] * 1e6:.1f}: ratio {t['former'] / t['now']:.2f} (max difference {diff:.1e})")


def sphere_search():
    import routhlab as rl
    from routhlab.normalform import core
    from routhlab.normalform.linear import pair_complexification
    from routhlab.normalform.stability import nonlinear_stability
    model = rl.models.hinged_pair(length=0.005, metric="paper")
    eqs = rl.relative_equilibria(model, radius=1.0, samples=2)
    pts = [eqs.by_family(lab)[0] for lab in ("x1", "x3")]

    def run():
        t0 = time.perf_counter()
        verdicts = [nonlinear_stability(model, e.x, e.momentum, 4).verdict for e in pts]
        return time.perf_counter() - t0, verdicts
    run()                                   # warm (kernels, imports)
    now, v1 = run()
    cached = core.NormalForm.real_to_complex
    core.NormalForm.real_to_complex = lambda self, w: np.asarray(w, dtype=complex) @ \
        np.linalg.inv(pair_complexification(self.kinds)).T           # session 13's: inverted every call
    try:
        former, v2 = run()
    finally:
        core.NormalForm.real_to_complex = cached
    print(f"== nonlinear_stability at x1 and x3 (printed metric): former {former:.2f} s, now {now:.2f} s: ratio "
          f"{former / now:.2f}; verdicts {'the same' if v1 == v2 else 'DIFFER'} ({v1[0]})")


if __name__ == "__main__":
    reference_rhs()
    sphere_search()
    variant()
    first_runs()
