"""Benchmark: the compiled DiscreteRouth step (Numba) against the same generated code compiled
as C (gcc -O3 -march=native), for the paper's hinged pair; prints both costs and the ratio.

    .venv/bin/python bench/bench_c_step.py

Target (issue 5): Numba within 1.5× of C. The C side is the same generated scalar step
(routhlab.mechanics.scalarstep emits it in Python and in C from one statement list); the former
generic step, ported line by line with SymPy's C printer, is timed too for reference.
"""

from __future__ import annotations

import ctypes
import math
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
import sympy as sp

import routhlab as rl

GENERIC = r"""
static void midpoint_base(const double *M, const double *dM, const double *dV, double p, double *h, double *dh,
                          double *A, double *dA, double *g) {
    double ig = 1.0 / M[1 * NQ + 1], ig2 = ig * ig, c = 0.5 * p * p;
    for (int i = 0; i < N; i++) {
        int qi = XQ[i];
        double ai = M[qi * NQ + 1];
        A[i] = ai * ig;
        g[i] = dV[i] - c * dM[i * NQ * NQ + 1 * NQ + 1] * ig2;
        for (int k = 0; k < N; k++)
            dA[i * N + k] = dM[k * NQ * NQ + qi * NQ + 1] * ig - ai * dM[k * NQ * NQ + NQ + 1] * ig2;
        for (int j = 0; j < N; j++) {
            int qj = XQ[j];
            double aj = M[qj * NQ + 1];
            h[i * N + j] = M[qi * NQ + qj] - ai * aj * ig;
            for (int k = 0; k < N; k++)
                dh[(k * N + i) * N + j] = dM[k * NQ * NQ + qi * NQ + qj]
                    - (dM[k * NQ * NQ + qi * NQ + 1] * aj + ai * dM[k * NQ * NQ + qj * NQ + 1]) * ig
                    + ai * aj * dM[k * NQ * NQ + NQ + 1] * ig2;
        }
    }
}

static void rxf(const double *v, double p, const double *dh, const double *dA, const double *g, double *out) {
    for (int k = 0; k < N; k++) {
        double s = -g[k];
        for (int i = 0; i < N; i++) {
            s += p * dA[i * N + k] * v[i];
            for (int j = 0; j < N; j++) s += 0.5 * dh[(k * N + i) * N + j] * v[i] * v[j];
        }
        out[k] = s;
    }
}

static int lu_solve(const double *J, const double *b, double *out) {
    double A[N * N], r[N];
    for (int i = 0; i < N; i++) { r[i] = b[i]; for (int j = 0; j < N; j++) A[i * N + j] = J[i * N + j]; }
    for (int c = 0; c < N; c++) {
        int piv = c; double big = fabs(A[c * N + c]);
        for (int i = c + 1; i < N; i++) if (fabs(A[i * N + c]) > big) { big = fabs(A[i * N + c]); piv = i; }
        if (!(big > 0.0)) return 0;
        if (piv != c) {
            for (int j = 0; j < N; j++) { double t = A[c * N + j]; A[c * N + j] = A[piv * N + j]; A[piv * N + j] = t; }
            double t = r[c]; r[c] = r[piv]; r[piv] = t;
        }
        for (int i = c + 1; i < N; i++) {
            double f = A[i * N + c] / A[c * N + c];
            for (int j = c; j < N; j++) A[i * N + j] -= f * A[c * N + j];
            r[i] -= f * r[c];
        }
    }
    for (int i = N - 1; i >= 0; i--) {
        double s = r[i];
        for (int j = i + 1; j < N; j++) s -= A[i * N + j] * out[j];
        out[i] = s / A[i * N + i];
    }
    return 1;
}

static int spd(const double *H, double tol) {
    double L[N * N];
    for (int j = 0; j < N; j++) {
        double s = H[j * N + j];
        for (int k = 0; k < j; k++) s -= L[j * N + k] * L[j * N + k];
        if (!(s > tol * fabs(H[j * N + j]))) return 0;
        L[j * N + j] = sqrt(s);
        for (int i = j + 1; i < N; i++) {
            double t = H[i * N + j];
            for (int k = 0; k < j; k++) t -= L[i * N + k] * L[j * N + k];
            L[i * N + j] = t / L[j * N + j];
        }
    }
    return 1;
}

static int step_discrete_routh(double *x, double *y, double *nu, const double *P, double p, double dt, double tol,
                               int maxit, double *v) {
    double M[NQ * NQ], dM[N * NQ * NQ], dV[N], h[N * N], dh[N * N * N], A[N], dA[N * N], g[N], rx[N], G[N],
           dv[N], J[N * N];
    base_terms(x, P, M, dM, dV);
    midpoint_base(M, dM, dV, p, h, dh, A, dA, g);
    double ysc = 0.0;
    for (int i = 0; i < N; i++) ysc = fmax(ysc, fabs(y[i]));
    ysc = fmax(ysc, 1e-300);
    double res = INFINITY, prev = INFINITY;
    int it;
    for (it = 0; it < maxit; it++) {
        rxf(v, p, dh, dA, g, rx);
        res = 0.0;
        for (int i = 0; i < N; i++) {
            double s = p * A[i] - dt * rx[i] - y[i];
            for (int j = 0; j < N; j++) s += h[i * N + j] * v[j];
            G[i] = s;
            res = fmax(res, fabs(s));
        }
        res /= ysc;
        if (!isfinite(res)) return 3;
        if (res <= tol || (res <= 1e3 * tol && res >= 0.5 * prev)) break;
        prev = res;
        for (int k = 0; k < N; k++)
            for (int j = 0; j < N; j++) {
                double c = p * dA[j * N + k];
                for (int l = 0; l < N; l++) c += dh[(k * N + j) * N + l] * v[l];
                J[k * N + j] = h[k * N + j] - dt * c;
            }
        if (!lu_solve(J, G, dv)) return 1;
        for (int i = 0; i < N; i++) v[i] -= dv[i];
    }
    if (it == maxit) return 1;
    if (!spd(h, 1e-10)) return 2;
    double s = p;
    for (int i = 0; i < N; i++) s -= M[XQ[i] * NQ + 1] * v[i];
    nu[0] += dt * s / M[NQ + 1];
    for (int i = 0; i < N; i++) {
        y[i] = p * A[i];
        for (int j = 0; j < N; j++) y[i] += h[i * N + j] * v[j];
        x[i] += dt * v[i];
    }
    return 0;
}

"""

RUN = r"""
int run(long nsteps, double *x, double *y, double *nu, const double *P, double p, double dt, double tol, int maxit,
        double *v) {
    for (long n = 0; n < nsteps; n++) {
        int st = STEP(x, y, nu, P, p, dt, tol, maxit, v);
        if (st) return st;
    }
    return 0;
}
"""


def c_source(model) -> str:
    mech = rl.mechanics(model)
    S = mech.symbolic
    n, nq = model.n, model.n + 1
    M = S.M
    sub = {s: sp.Symbol(f"x{i}") for i, s in enumerate(S.x)}
    sub.update({s: sp.Symbol(f"P{k}") for k, s in enumerate(S.slot_symbols)})
    targets, exprs = [], []
    for i in range(nq):
        for j in range(nq):
            targets.append(f"M[{i * nq + j}]")
            exprs.append(M[min(i, j), max(i, j)])
    for k, sk in enumerate(S.x):
        for i in range(nq):
            for j in range(nq):
                targets.append(f"dM[{(k * nq + i) * nq + j}]")
                exprs.append(sp.diff(M[min(i, j), max(i, j)], sk))
    for i, s in enumerate(S.x):
        targets.append(f"dV[{i}]")
        exprs.append(sp.diff(S.V, s))
    exprs = [e.xreplace(sub) for e in exprs]
    reps, red = sp.cse(exprs, symbols=sp.numbered_symbols("t"), order="none")
    from routhlab.mechanics.scalarstep import _printers
    pr = _printers()[1]   # the C printer of the scalar kernels (half-integer powers as sqrt products)
    body = [f"    const double x{i} = x[{i}];" for i in range(n)]
    body += [f"    const double P{k} = P[{k}];" for k in range(len(S.slot_symbols))]
    body += [f"    const double {s} = {pr.doprint(e)};" for s, e in reps]
    body += [f"    {t} = {pr.doprint(e)};" for t, e in zip(targets, red)]
    head = (f"#include <math.h>\n#define N {n}\n#define NQ {nq}\nstatic const int XQ[N] = {{"
            + ", ".join(str(i) for i in [0] + list(range(2, nq))) + "};\n"
            "static void base_terms(const double *x, const double *P, double *M, double *dM, double *dV) {\n")
    return head + "\n".join(body) + "\n}\n" + GENERIC + RUN.replace("STEP", "step_discrete_routh")


def c_scalar_source(model) -> str:
    """The generated scalar step (routhlab.mechanics.scalarstep) as C — what routhlab now runs."""
    from routhlab.mechanics import scalarstep
    S = rl.mechanics(model).symbolic
    return "#include <math.h>\n" + scalarstep.c_source(S, S.slot_symbols) + RUN.replace("STEP", "step_s")


def main():
    model = rl.models.hinged_pair(length=0.005, metric="paper")
    mech = rl.mechanics(model)
    x0 = np.array([1.0, 0.0, math.pi])
    xd0 = np.array([0.0, 0.01, -0.01])
    p = mech.momentum(np.insert(x0, 1, 0.0), np.insert(xd0, 1, 1.0000375))
    y0 = mech.reduce(p).canonical_momentum(x0, xd0)
    dt, nst = 1e-3, 400_000
    results = {}
    for label, make in (("scalar", c_scalar_source), ("generic", c_source)):
        results[label] = _c_time(make(model), x0, xd0, y0, p, dt, nst, mech)
    tc, stc, xc = results["scalar"]
    tg, stg, xg = results["generic"]
    k = mech.kernels
    X, Y, NU, W = np.empty((2, 3)), np.empty((2, 3)), np.empty(2), np.empty(2)
    m = rl.integrators.DiscreteRouth
    run, co = m.entry(k), m.coefficients
    none = rl.integrators.Force(3)
    frc = none.data(1)

    def nb_run(steps):
        x, y, nu, v = x0.copy(), y0.copy(), np.zeros(1), xd0.copy()
        t = time.perf_counter()
        st, *_ = run(co, x, y, nu, np.zeros(1), mech.P, p, 0, dt, steps, steps, X, Y, NU, W, 1e-15, 30, v, frc)
        return time.perf_counter() - t, st, x

    nb_run(1000)
    tn, stn, xn = min((nb_run(nst) for _ in range(3)), key=lambda r: r[0])
    print(f"DiscreteRouth step, hinged pair (printed metric), dt = {dt}: C {tc / nst * 1e9:.0f} ns, "
          f"Numba {tn / nst * 1e9:.0f} ns, ratio Numba/C {tn / tc:.2f} (target ≤ 1.5); status C {stc}, Numba {stn}; "
          f"max |x_C − x_Numba| after {nst} steps = {np.abs(xc - xn).max():.1e}")
    print(f"   (the former generic step ported to C: {tg / nst * 1e9:.0f} ns, status {stg}, "
          f"max |x − x_Numba| {np.abs(xg - xn).max():.1e})")


def _c_time(source, x0, xd0, y0, p, dt, nst, mech):
    with tempfile.TemporaryDirectory() as d:
        src, lib = Path(d) / "step.c", Path(d) / "step.so"
        src.write_text(source)
        subprocess.run(["cc", "-O3", "-march=native", "-shared", "-fPIC", "-o", str(lib), str(src), "-lm"], check=True)
        so = ctypes.CDLL(str(lib))
        dp = ctypes.POINTER(ctypes.c_double)
        so.run.argtypes = [ctypes.c_long, dp, dp, dp, dp, ctypes.c_double, ctypes.c_double, ctypes.c_double,
                           ctypes.c_int, dp]
        so.run.restype = ctypes.c_int

        def c_run(steps):
            x, y, nu, v = x0.copy(), y0.copy(), np.zeros(1), xd0.copy()
            ptr = lambda a: a.ctypes.data_as(dp)  # noqa: E731
            P = np.ascontiguousarray(mech.P)
            t = time.perf_counter()
            st = so.run(steps, ptr(x), ptr(y), ptr(nu), ptr(P), p, dt, 1e-15, 30, ptr(v))
            return time.perf_counter() - t, st, x

        c_run(1000)
        return min((c_run(nst) for _ in range(3)), key=lambda r: r[0])


if __name__ == "__main__":
    main()
