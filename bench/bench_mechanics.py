"""Benchmark: derivation + code generation + compilation (cold and warm), and the cost of
one compiled evaluation of (h, A, V_p, ∇V_p) against a NumPy/lambdify evaluation of the
same closed forms, in the same run.

    .venv/bin/python bench/bench_mechanics.py

Targets (issue 2): hinged pair cold ≤ 10 s, warm ≤ 1 s; 5-link chain cold ≤ 60 s;
compiled evaluation ≤ 1 µs.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

BUILD = """
import json, sys, time
t0 = time.perf_counter()
import routhlab as rl
t1 = time.perf_counter()
model = {model}
mech = rl.mechanics(model)
mech.reduce(1.0).amended_potential_gradient([1.0] + [0.3] * (model.n - 1))
t2 = time.perf_counter()
print(json.dumps({{"import_s": t1 - t0, "mechanics_s": t2 - t1, "sympy_loaded": "sympy" in sys.modules}}))
"""

MODELS = {
    "hinged pair": "rl.models.hinged_pair(length=0.005)",
    "5-link chain": "rl.models.chain(masses=[1.0, 0.5, 0.8, 1.2, 0.6], lengths=0.01, base_mass=0.2, stiffness=0.01)",
}


def run_build(model: str, cache: str) -> dict:
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", BUILD.format(model=model)], capture_output=True, text=True,
                         env={**os.environ, "ROUTHLAB_CACHE": cache}, check=True)
    d = json.loads(out.stdout)
    d["process_s"] = time.perf_counter() - t
    return d


def main() -> None:
    print("== derive + generate + compile (fresh processes, fresh cache) ==")
    for name, expr in MODELS.items():
        with tempfile.TemporaryDirectory() as cache:
            cold = run_build(expr, cache)
            warm = run_build(expr, cache)
        print(f"{name:13s} cold: rl.mechanics {cold['mechanics_s']:6.2f} s (process {cold['process_s']:5.2f} s)   "
              f"warm: rl.mechanics {warm['mechanics_s']:5.3f} s (process {warm['process_s']:4.2f} s, "
              f"import routhlab {warm['import_s']:4.2f} s, sympy loaded: {warm['sympy_loaded']})")

    print("\n== one evaluation of (h, A, V_p, grad V_p), hinged pair ==")
    import sympy as sp
    from numba import njit

    import routhlab as rl

    mech = rl.mechanics(rl.models.hinged_pair(length=0.005))
    k = mech.kernels
    x = np.array([1.0, 0.1, np.pi - 0.2])
    p = 2.0
    h, A, g = np.empty((3, 3)), np.empty(3), np.empty(3)

    @njit
    def loop(x, P, p, h, A, g, n):
        s = 0.0
        for i in range(n):
            x[0] = 1.0 + 1e-9 * i  # defeat hoisting
            s += k.reduced_basic(x, P, p, h, A, g)
        return s

    P = mech.P
    loop(x, P, p, h, A, g, 10)
    n = 2_000_000
    t = time.perf_counter()
    loop(x, P, p, h, A, g, n)
    compiled = (time.perf_counter() - t) / n
    x[0] = 1.0
    red = mech.reduce(p)
    m = 20000
    t = time.perf_counter()
    for _ in range(m):
        k.reduced_basic(x, P, p, h, A, g)
    from_python = (time.perf_counter() - t) / m

    S = mech.symbolic
    exprs = [S.reduced_metric, S.connection, S.amended_potential, S.amended_potential_gradient]
    f = sp.lambdify([S.x, S.p], [S.numeric(e) for e in exprs], "numpy", cse=True)
    f(x, p)
    m = 5000
    t = time.perf_counter()
    for _ in range(m):
        f(x, p)
    lamb = (time.perf_counter() - t) / m
    hh, AA, Vp, gg = f(x, p)
    err = max(np.abs(np.array(hh, float) - red.metric(x)).max(), abs(float(Vp) - red.amended_potential(x)))
    print(f"compiled kernel, in a compiled loop : {compiled * 1e9:8.1f} ns")
    print(f"compiled kernel, called from Python : {from_python * 1e9:8.1f} ns")
    print(f"NumPy lambdify (CSE) of closed forms: {lamb * 1e9:8.1f} ns   (max |difference| {err:.1e})")
    print(f"ratio lambdify / compiled           : {lamb / compiled:8.0f}x  (from Python: {lamb / from_python:.0f}x)")


if __name__ == "__main__":
    main()
