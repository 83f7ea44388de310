"""Compiled kernels generated from the symbolic derivation, cached on disk keyed by the model.

For each model a self-contained Python module of scalar Numba kernels is written into the
cache directory (``$ROUTHLAB_CACHE``, else ``$XDG_CACHE_HOME/routhlab``, else
``~/.cache/routhlab``): the model-specific primitives (metric blocks and their first
derivatives, V and its derivatives, ∂²g_νν, squared radii), each CSE'd, followed by generic
kernels that assemble from them the Routh-reduced quantities and both equations of motion.
Numba's own cache (``cache=True``) stores the machine code beside it, so a second process
neither derives nor compiles. Files are written atomically (temporary file + rename).

Reduced quantities are assembled numerically from exact primitives rather than derived as
closed rational functions: the result is the same to rounding, derivation stays cheap for
long chains, and the reduced metric is never differentiated symbolically as a whole.
"""

from __future__ import annotations

import importlib.util
import json
import os
import sys
import tempfile
from pathlib import Path
from types import ModuleType

from ..model.core import Model

__all__ = ["cache_dir", "kernel_module", "generate_source", "CODEGEN_VERSION"]

CODEGEN_VERSION = "28"


def cache_dir() -> Path:
    """Where generated kernels live."""
    root = os.environ.get("ROUTHLAB_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "routhlab"


def _module_key(model: Model) -> str:
    """Structure, generator version and a hash of the generic kernels' source (an edit of
    _GENERIC must never load a stale cached module)."""
    import hashlib

    from .. import __version__

    gen = hashlib.sha256(_GENERIC.encode()).hexdigest()[:8]
    return f"{model.structure_key}-{CODEGEN_VERSION}-{gen}-{__version__.replace('.', '_')}"


def _printer():
    """SymPy's Python printer, with half-integer powers as products of sqrt (x**(3/2) is a
    generic pow call: ~30 ns; x*sqrt(x) is 4 ns) — the gravity terms of every model."""
    import sympy as sp
    from sympy.printing.pycode import PythonCodePrinter

    class P(PythonCodePrinter):
        def _print_Pow(self, expr, rational=False):
            b, e = expr.base, expr.exp
            if isinstance(e, sp.Rational) and e.q == 2 and abs(e.p) in (1, 3, 5):
                base = self.parenthesize(b, 100)
                root = f"math.sqrt({self._print(b)})"
                k = (abs(e.p) - 1) // 2
                pos = "*".join([base] * k + [root])
                return f"(1.0/({pos}))" if e.p < 0 else f"({pos})"
            return super()._print_Pow(expr, rational=rational)
    return P({"fully_qualified_modules": True, "standard": "python3"})


def _fn(name: str, args: str, targets: list[str], exprs: list, sub: dict, ret: str | None = None) -> str:
    import sympy as sp

    printer = _printer()
    exprs = [sp.sympify(e).xreplace(sub) for e in exprs]
    reps, red = sp.cse(exprs, symbols=sp.numbered_symbols("_t"), order="none")
    lines = ["@njit(cache=True, nogil=True)", f"def {name}({args}):"]
    body = []
    for s, e in reps:
        body.append(f"    {s} = {printer.doprint(e)}")
    for t, e in zip(targets, red):
        body.append(f"    {t} = {printer.doprint(e)}")
    if ret is not None:
        body.append(f"    return {ret}")
    if not body:
        body.append("    pass")
    return "\n".join(lines + ["{unpack}"] + body) + "\n"


#: the largest model size (number of reduced coordinates) given the scalar step kernels
SCALAR_MAX_N = 4

_SCALAR_FALLBACK = """@njit(cache=True, nogil=True)
def step_discrete_routh_s(x, y, nu, P, p, dt, tol, maxit, work):
    # not used by the loops (SCALAR is False): the generic step with a fresh workspace
    return _step_dr_generic(x, y, nu, P, p, dt, tol, maxit, work, midpoint_workspace())


@njit(cache=True, nogil=True)
def step_midpoint_s(x, y, nu, P, p, dt, tol, maxit, work):
    return _step_midpoint_generic(x, y, nu, P, p, dt, tol, maxit, work, midpoint_workspace())


@njit(cache=True, nogil=True)
def gauss_stage_s(X, V, i, P, p, out):
    return _gauss_stage_generic(X, V, i, P, p, out, midpoint_workspace())
"""


def generate_source(model: Model, symbolic=None) -> str:
    """The Python source of the kernel module for ``model``."""
    import sympy as sp

    from .symbolic import derive

    S = symbolic if symbolic is not None else derive(model)
    n = len(S.x)
    xs = [sp.Symbol(f"_x{i}") for i in range(n)]
    sub = dict(zip(S.x, xs))
    for k, sym in enumerate(S.slot_symbols):
        sub[sym] = sp.Symbol(f"_P{k}")
    labels = [f"#   P[{k}]: {label}" for k, (_, label, _) in enumerate(model.slots())]
    M = S.M
    nq = n + 1
    unpack = "\n".join([f"    _x{i} = x[{i}]" for i in range(n)] + [f"    _P{k} = P[{k}]" for k in range(len(S.slot_symbols))])
    V = S.V
    gnn = S.gnn
    dV = [sp.diff(V, s) for s in S.x]
    dg = [sp.diff(gnn, s) for s in S.x]
    parts = []

    def add(name, args, targets, exprs, ret=None):
        parts.append(_fn(name, args, targets, exprs, sub, ret).replace("{unpack}", unpack))

    # metric: full M in q order
    tg, ex = [], []
    for i in range(nq):
        for j in range(nq):
            tg.append(f"M[{i}, {j}]")
            ex.append(M[min(i, j), max(i, j)])
    add("metric", "x, P, M", tg, ex)
    tg, ex = [], []
    for k, s in enumerate(S.x):
        for i in range(nq):
            for j in range(nq):
                tg.append(f"dM[{k}, {i}, {j}]")
                ex.append(sp.diff(M[min(i, j), max(i, j)], s))
    add("metric_d1", "x, P, dM", tg, ex)
    tg, ex = [], []
    for k in range(n):
        for l in range(k, n):
            for i in range(nq):
                for j in range(i, nq):
                    e = sp.diff(M[i, j], S.x[k], S.x[l])
                    for (a, b, c, d) in {(k, l, i, j), (l, k, i, j), (k, l, j, i), (l, k, j, i)}:
                        tg.append(f"d2M[{a}, {b}, {c}, {d}]")
                        ex.append(e)
    add("metric_d2", "x, P, d2M", tg, ex)
    # what every Newton iteration of the variational midpoint needs (M, dM, grad V), in one CSE
    tg2 = [f"M[{i}, {j}]" for i in range(nq) for j in range(nq)]
    ex2 = [M[min(i, j), max(i, j)] for i in range(nq) for j in range(nq)]
    for k, sk in enumerate(S.x):
        for i in range(nq):
            for j in range(nq):
                tg2.append(f"dM[{k}, {i}, {j}]")
                ex2.append(sp.diff(M[min(i, j), max(i, j)], sk))
    nb = len(tg2)
    add("midpoint_base_terms", "x, P, M, dM, dV", tg2[:nb] + [f"dV[{i}]" for i in range(n)], ex2[:nb] + dV)
    # the paper's scheme as one straight-line scalar kernel (mechanics/scalarstep.py)
    from . import scalarstep
    if n <= SCALAR_MAX_N:
        parts.append(scalarstep.python_source(S, S.slot_symbols))
        parts.append(scalarstep.midpoint_python_source(S, S.slot_symbols))
        parts.append(scalarstep.gauss_stage_python_source(S, S.slot_symbols))
    else:   # the straight-line code grows like n⁴ (∂²M) and compiles for minutes at n = 6
        parts.append(_SCALAR_FALLBACK)
    # basic: M, ∇V, ∇g_νν and V in one CSE (the hot path of the reduced quantities)
    tg = [f"M[{i}, {j}]" for i in range(nq) for j in range(nq)] + [f"dV[{i}]" for i in range(n)] + \
         [f"dg[{i}]" for i in range(n)] + ["_V"]
    ex = [M[min(i, j), max(i, j)] for i in range(nq) for j in range(nq)] + dV + dg + [V]
    add("basic", "x, P, M, dV, dg", tg, ex, ret="_V")
    add("potential", "x, P", ["_V"], [V], ret="_V")
    add("potential_d1", "x, P, g", [f"g[{i}]" for i in range(n)], dV)
    add("potential_d2", "x, P, H", [f"H[{i}, {j}]" for i in range(n) for j in range(n)],
        [sp.diff(dV[min(i, j)], S.x[max(i, j)]) for i in range(n) for j in range(n)])
    add("gnn_d2", "x, P, G", [f"G[{i}, {j}]" for i in range(n) for j in range(n)],
        [sp.diff(dg[min(i, j)], S.x[max(i, j)]) for i in range(n) for j in range(n)])
    add("radii2", "x, P, out", [f"out[{i}]" for i in range(len(S.positions))],
        [X**2 + Y**2 for X, Y in S.positions])
    header = [
        f"# Generated by routhlab (codegen {CODEGEN_VERSION}) for models of structure {model.structure_key}",
        f"# (first generated for {model.name!r}). Do not edit: regenerated from the symbolic derivation.",
        "# Every kernel takes x (reduced coordinates) and P (parameter values, in this order):",
        *labels,
        "import math",
        "import numpy as np",
        "from numba import njit, prange",
        "",
        f"N = {n}",
        f"NQ = {nq}",
        f"NMASS = {len(S.positions)}",
        f"XQ = np.array({[0] + list(range(2, nq))}, dtype=np.int64)",
        f"NP = {len(S.slot_symbols)}",
        f"SCALAR = {n <= SCALAR_MAX_N}   # the loops run the scalar step kernels (mechanics/scalarstep.py)",
        "",
    ]
    return "\n".join(header) + "\n\n".join(parts) + "\n" + _GENERIC


def kernel_module(model: Model, symbolic=None) -> ModuleType:
    """Import (generating first if needed) the compiled-kernel module of ``model``."""
    key = _module_key(model)
    modname = f"routhlab_kernels_{key.replace('-', '_')}"
    if modname in sys.modules:
        return sys.modules[modname]
    d = cache_dir() / "kernels"
    path = d / f"{modname}.py"
    if not path.is_file():
        src = generate_source(model, symbolic)
        d.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write(src)
        os.replace(tmp, path)
        meta = d / f"{modname}.json"
        fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump(model.to_data(), f, indent=1, default=repr)
        os.replace(tmp, meta)
    spec = importlib.util.spec_from_file_location(modname, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod
    try:
        spec.loader.exec_module(mod)
    except Exception:
        del sys.modules[modname]
        raise
    return mod


# Generic kernels, appended to every generated module. They use only the primitives above.
_GENERIC = r'''

@njit(cache=True, nogil=True)
def chol_solve(A, b, out, tol):
    """Solve A out = b for symmetric positive-definite A by Cholesky. Returns False (and
    leaves out undefined) when a pivot falls to tol times its diagonal entry: A is singular
    to that relative tolerance."""
    n = A.shape[0]
    L = np.zeros((n, n))
    if not _spd(A, L, tol):
        return False
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]
    return True


@njit(cache=True, nogil=True)
def reduced_basic(x, P, p, h, A, g):
    """h, A and grad V_p into the given arrays; returns V_p."""
    M = np.empty((NQ, NQ))
    dV = np.empty(N)
    dg = np.empty(N)
    V = basic(x, P, M, dV, dg)
    gnn = M[1, 1]
    for i in range(N):
        qi = XQ[i]
        A[i] = M[qi, 1] / gnn
        g[i] = dV[i] - 0.5 * p * p * dg[i] / (gnn * gnn)
        for j in range(N):
            h[i, j] = M[qi, XQ[j]] - M[qi, 1] * M[XQ[j], 1] / gnn
    return V + 0.5 * p * p / gnn


@njit(cache=True, nogil=True)
def reduced_geometry(x, P, h, dh, A, B):
    """Reduced metric h, its derivatives dh[k] = dh/dx_k, connection A, curvature B."""
    M = np.empty((NQ, NQ))
    dM = np.empty((N, NQ, NQ))
    metric(x, P, M)
    metric_d1(x, P, dM)
    gnn = M[1, 1]
    dA = np.empty((N, N))
    for i in range(N):
        qi = XQ[i]
        A[i] = M[qi, 1] / gnn
        for k in range(N):
            dA[i, k] = dM[k, qi, 1] / gnn - M[qi, 1] * dM[k, 1, 1] / (gnn * gnn)
        for j in range(N):
            qj = XQ[j]
            h[i, j] = M[qi, qj] - M[qi, 1] * M[qj, 1] / gnn
            for k in range(N):
                dh[k, i, j] = (dM[k, qi, qj] - (dM[k, qi, 1] * M[qj, 1] + M[qi, 1] * dM[k, qj, 1]) / gnn
                               + M[qi, 1] * M[qj, 1] * dM[k, 1, 1] / (gnn * gnn))
    for i in range(N):
        for j in range(N):
            B[i, j] = dA[i, j] - dA[j, i]


@njit(cache=True, nogil=True)
def amended_hessian(x, P, p, K):
    """K = Hessian of V_p = V + p^2 / (2 g_nunu)."""
    M = np.empty((NQ, NQ))
    dV = np.empty(N)
    dg = np.empty(N)
    basic(x, P, M, dV, dg)
    gnn = M[1, 1]
    G = np.empty((N, N))
    gnn_d2(x, P, G)
    potential_d2(x, P, K)
    c = 0.5 * p * p
    for i in range(N):
        for j in range(N):
            K[i, j] += c * (2.0 * dg[i] * dg[j] / gnn**3 - G[i, j] / gnn**2)


@njit(cache=True, nogil=True)
def routh_accel(x, P, xdot, p, out, tol):
    """Lagrange-Routh accelerations: h xdd = -hdot xd + 1/2 d_x(xd h xd) - grad V_p - p B xd.
    Returns False when h is singular (relative pivot tolerance tol)."""
    h = np.empty((N, N))
    dh = np.empty((N, N, N))
    A = np.empty(N)
    B = np.empty((N, N))
    reduced_geometry(x, P, h, dh, A, B)
    hh = np.empty((N, N))
    AA = np.empty(N)
    g = np.empty(N)
    reduced_basic(x, P, p, hh, AA, g)
    rhs = np.empty(N)
    for i in range(N):
        s = -g[i]
        for j in range(N):
            s -= p * B[i, j] * xdot[j]
            for k in range(N):
                s += (0.5 * dh[i, j, k] - dh[k, i, j]) * xdot[j] * xdot[k]
        rhs[i] = s
    return chol_solve(h, rhs, out, tol)


@njit(cache=True, nogil=True)
def full_accel(x, P, qdot, out, tol):
    """Euler-Lagrange accelerations of the unreduced system, q = (r, nu, attitude, shape...):
    M qdd = -Mdot qd + 1/2 d_q(qd M qd) - grad V. Returns False when M is singular."""
    M = np.empty((NQ, NQ))
    dM = np.empty((N, NQ, NQ))
    metric(x, P, M)
    metric_d1(x, P, dM)
    dV = np.empty(N)
    potential_d1(x, P, dV)
    rhs = np.zeros(NQ)
    for i in range(NQ):
        s = 0.0
        for k in range(N):
            vk = qdot[XQ[k]]
            for j in range(NQ):
                s -= dM[k, i, j] * vk * qdot[j]
        rhs[i] = s
    for k in range(N):
        qk = XQ[k]
        s = 0.0
        for i in range(NQ):
            for j in range(NQ):
                s += dM[k, i, j] * qdot[i] * qdot[j]
        rhs[qk] += 0.5 * s - dV[k]
    return chol_solve(M, rhs, out, tol)


@njit(cache=True, nogil=True)
def radius_system(x, P, w, F, J):
    """Relative equilibria at given radius (paper eqs. 8-10): F = grad V - (w/2) grad g_nunu
    with w = omega^2; J = dF/d(angles, w) (the radius x[0] is held fixed)."""
    M = np.empty((NQ, NQ))
    dV = np.empty(N)
    dg = np.empty(N)
    basic(x, P, M, dV, dg)
    H = np.empty((N, N))
    G = np.empty((N, N))
    potential_d2(x, P, H)
    gnn_d2(x, P, G)
    for i in range(N):
        F[i] = dV[i] - 0.5 * w * dg[i]
        for j in range(1, N):
            J[i, j - 1] = H[i, j] - 0.5 * w * G[i, j]
        J[i, N - 1] = -0.5 * dg[i]
    return M[1, 1]


@njit(cache=True, nogil=True)
def momentum_system(x, P, p, F, J):
    """Relative equilibria at given momentum: F = grad V_p, J = Hessian of V_p."""
    h = np.empty((N, N))
    A = np.empty(N)
    reduced_basic(x, P, p, h, A, F)
    amended_hessian(x, P, p, J)


# ----------------------------------------------------------------------------- integrators
# Status codes shared with routhlab.integrators: 0 ok, 1 Newton did not converge,
# 2 singular metric, 3 non-finite state.

@njit(cache=True, nogil=True)
def reduced_all(x, P, p, h, dh, A, dA, g):
    """h, dh[k] = dh/dx_k, A, dA[i, k] = dA_i/dx_k and grad V_p at x; returns V_p."""
    M = np.empty((NQ, NQ))
    dM = np.empty((N, NQ, NQ))
    dV = np.empty(N)
    dg = np.empty(N)
    V = basic(x, P, M, dV, dg)
    metric_d1(x, P, dM)
    gnn = M[1, 1]
    for i in range(N):
        qi = XQ[i]
        A[i] = M[qi, 1] / gnn
        g[i] = dV[i] - 0.5 * p * p * dg[i] / (gnn * gnn)
        for k in range(N):
            dA[i, k] = dM[k, qi, 1] / gnn - M[qi, 1] * dM[k, 1, 1] / (gnn * gnn)
        for j in range(N):
            qj = XQ[j]
            h[i, j] = M[qi, qj] - M[qi, 1] * M[qj, 1] / gnn
            for k in range(N):
                dh[k, i, j] = (dM[k, qi, qj] - (dM[k, qi, 1] * M[qj, 1] + M[qi, 1] * dM[k, qj, 1]) / gnn
                               + M[qi, 1] * M[qj, 1] * dM[k, 1, 1] / (gnn * gnn))
    return V + 0.5 * p * p / gnn


@njit(cache=True, nogil=True)
def _rx(v, p, dh, dA, g, out):
    """R_x(m, v)_k = 1/2 v.dh[k].v + p sum_i dA[i,k] v_i - dVp_k."""
    for k in range(N):
        s = -g[k]
        for i in range(N):
            s += p * dA[i, k] * v[i]
            for j in range(N):
                s += 0.5 * dh[k, i, j] * v[i] * v[j]
        out[k] = s


@njit(cache=True, nogil=True)
def _lu_solve(J, b, out):
    """Solve J out = b by Gaussian elimination with partial pivoting; False if singular."""
    return _lu_solve_ws(J, b, out, np.empty_like(J), np.empty_like(b))


@njit(cache=True, nogil=True)
def _midpoint_base(M, dM, dV, p, h, dh, A, dA, g):
    """From M, its first derivatives and grad V at one point: h, dh, A, dA, grad V_p."""
    ig = 1.0 / M[1, 1]          # reciprocals: one division instead of ~N³ (2× faster)
    ig2 = ig * ig
    c = 0.5 * p * p
    for i in range(N):
        qi = XQ[i]
        ai = M[qi, 1]
        A[i] = ai * ig
        g[i] = dV[i] - c * dM[i, 1, 1] * ig2
        for k in range(N):
            dA[i, k] = dM[k, qi, 1] * ig - ai * dM[k, 1, 1] * ig2
        for j in range(N):
            qj = XQ[j]
            aj = M[qj, 1]
            h[i, j] = M[qi, qj] - ai * aj * ig
            for k in range(N):
                dh[k, i, j] = (dM[k, qi, qj] - (dM[k, qi, 1] * aj + ai * dM[k, qj, 1]) * ig
                               + ai * aj * dM[k, 1, 1] * ig2)


@njit(cache=True, nogil=True)
def _midpoint_jac(M, dM, d2M, d2V, p, v, S, ajv):
    """S = dR_x/dx for velocity v: 1/2 v.(d_jk h).v + p v.(d_jk A) - d_jk V_p."""
    ig = 1.0 / M[1, 1]          # reciprocals instead of ~9N² divisions
    ig2 = ig * ig
    ig3 = ig2 * ig
    c = 0.5 * p * p
    av = 0.0
    for i in range(N):
        av += M[XQ[i], 1] * v[i]
    for k in range(N):
        ajv[k] = 0.0
        for i in range(N):
            ajv[k] += dM[k, XQ[i], 1] * v[i]
    for kk in range(N):
        gk = dM[kk, 1, 1]
        for jj in range(N):
            gj = dM[jj, 1, 1]
            gjk = d2M[jj, kk, 1, 1]
            ajkv = 0.0
            Gjk = 0.0
            for i in range(N):
                ajkv += d2M[jj, kk, XQ[i], 1] * v[i]
                for l in range(N):
                    Gjk += d2M[jj, kk, XQ[i], XQ[l]] * v[i] * v[l]
            hv = (0.5 * Gjk - (ajkv * av + ajv[kk] * ajv[jj]) * ig
                  + (ajv[kk] * av * gj + ajv[jj] * av * gk + 0.5 * av * av * gjk) * ig2 - av * av * gj * gk * ig3)
            Av = ajkv * ig - (ajv[kk] * gj + ajv[jj] * gk + av * gjk) * ig2 + 2.0 * av * gj * gk * ig3
            Kkj = d2V[kk, jj] + c * (2.0 * gk * gj * ig3 - gjk * ig2)
            S[kk, jj] = hv + p * Av - Kkj


@njit(cache=True, nogil=True)
def _skew_c(p, v, dh, dA, Kc):
    """Kc = C − Cᵀ, C[a, k] = ∂(h v + pA)_a/∂x_k = p ∂A[a, k] + Σ_j ∂h[k, a, j] v_j (the
    gyroscopic part of both Newton matrices)."""
    for a in range(N):
        for k in range(N):
            cak = p * dA[a, k]
            cka = p * dA[k, a]
            for j in range(N):
                cak += dh[k, a, j] * v[j]
                cka += dh[a, k, j] * v[j]
            Kc[a, k] = cak - cka


@njit(cache=True, nogil=True)
def midpoint_workspace():
    """Work arrays of step_midpoint, allocated once per loop."""
    return (np.empty((NQ, NQ)), np.empty((N, NQ, NQ)), np.empty((N, N, NQ, NQ)), np.empty(N), np.empty((N, N)),
            np.empty((N, N)), np.empty((N, N, N)), np.empty(N), np.empty((N, N)), np.empty(N), np.empty((N, N)),
            np.empty(N), np.empty(N), np.empty(N), np.empty((N, N)), np.empty(N), np.empty(N), np.empty((N, N)),
            np.empty((N, N)), np.empty(N))


@njit(cache=True, nogil=True)
def _routh_residual(h, A, rx, y, v, p, cdt, G):
    """G = h v + p A - cdt R_x - y, the discrete Legendre residual of both reduced schemes
    (cdt = dt/2 for the midpoint rule, dt for the paper's scheme); returns max|G| / max|y|."""
    ysc = 1e-300
    for i in range(N):
        ysc = max(ysc, abs(y[i]))
    res = 0.0
    for i in range(N):
        s = p * A[i] - cdt * rx[i] - y[i]
        for j in range(N):
            s += h[i, j] * v[j]
        G[i] = s
        res = max(res, abs(s))
    return res / ysc


@njit(cache=True, nogil=True)
def _nu_rate(M, v, p):
    """Reconstruction (p - g_xnu . v) / g_nunu."""
    s = p
    for i in range(N):
        s -= M[XQ[i], 1] * v[i]
    return s / M[1, 1]


@njit(cache=True, nogil=True)
def _step_midpoint_generic(x, y, nu, P, p, dt, tol, maxit, work, ws):
    """One step of the variational midpoint rule for the Routhian
    R = 1/2 xd.h.xd + p A.xd - V_p: L_d = dt R((x0+x1)/2, (x1-x0)/dt), in position-momentum
    form, Newton on the exact Jacobian. Updates x, y, nu in place; returns (status,
    iterations, residual). ws: midpoint_workspace()."""
    M, dM, d2M, dV, d2V, h, dh, A, dA, g, S, rx, G, dv, J, m, ajv, hc, LU, rr = ws
    v = work  # start from the previous step's velocity
    res = np.inf
    prev = np.inf
    for it in range(maxit):
        for i in range(N):
            m[i] = x[i] + 0.5 * dt * v[i]
        midpoint_base_terms(m, P, M, dM, dV)
        _midpoint_base(M, dM, dV, p, h, dh, A, dA, g)
        _rx(v, p, dh, dA, g, rx)
        res = _routh_residual(h, A, rx, y, v, p, 0.5 * dt, G)
        if not np.isfinite(res):
            return 3, it, res
        # converged, or stalled at the rounding floor of the residual
        if res <= tol or (res <= 1e3 * tol and res >= 0.5 * prev):
            break
        prev = res
        metric_d2(m, P, d2M)
        potential_d2(m, P, d2V)
        _midpoint_jac(M, dM, d2M, d2V, p, v, S, ajv)
        _skew_c(p, v, dh, dA, hc)
        for i in range(N):
            for k in range(N):
                J[i, k] = h[i, k] + 0.5 * dt * hc[i, k] - 0.25 * dt * dt * S[i, k]
        if not _lu_solve_ws(J, G, dv, LU, rr):
            return 1, it, res
        for i in range(N):
            v[i] -= dv[i]
    else:
        return 1, maxit, res
    # singular metric on the path: h must stay positive definite (relative pivots)
    if not _spd(h, LU, 1e-10):
        return 2, it, res
    nu[0] += dt * _nu_rate(M, v, p)
    for i in range(N):
        x[i] += dt * v[i]
        y[i] += dt * rx[i]
    return 0, it, res


@njit(cache=True, nogil=True)
def _lu_solve_ws(J, b, out, A, r):
    """_lu_solve with caller-provided work arrays A (n x n) and r (n)."""
    n = J.shape[0]
    for i in range(n):
        r[i] = b[i]
        for j in range(n):
            A[i, j] = J[i, j]
    for c in range(n):
        piv = c
        big = abs(A[c, c])
        for i in range(c + 1, n):
            if abs(A[i, c]) > big:
                big = abs(A[i, c])
                piv = i
        if not (big > 0.0):
            return False
        if piv != c:
            for j in range(n):
                t = A[c, j]
                A[c, j] = A[piv, j]
                A[piv, j] = t
            t = r[c]
            r[c] = r[piv]
            r[piv] = t
        for i in range(c + 1, n):
            f = A[i, c] / A[c, c]
            for j in range(c, n):
                A[i, j] -= f * A[c, j]
            r[i] -= f * r[c]
    for i in range(n - 1, -1, -1):
        s = r[i]
        for j in range(i + 1, n):
            s -= A[i, j] * out[j]
        out[i] = s / A[i, i]
    return True


@njit(cache=True, nogil=True)
def _spd(H, L, tol):
    """Cholesky factor of H into L; False when a pivot falls to tol times its diagonal entry
    (H is not positive definite to that relative tolerance)."""
    n = H.shape[0]
    for j in range(n):
        s = H[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not (s > tol * abs(H[j, j])):
            return False
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = H[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    return True


@njit(cache=True, nogil=True)
def _step_dr_generic(x, y, nu, P, p, dt, tol, maxit, work, ws):
    """One step of the paper's discrete Routh scheme (eqs. 38-45): R_d(x_n, x_n+1) =
    dt [1/2 v.h(x_n).v + p A(x_n).v - V_p(x_n)], v = (x_n+1 - x_n)/dt (first order).
    Newton on the exact Jacobian (everything is evaluated at x_n once per step). Updates
    x, y, nu in place. ws: midpoint_workspace()."""
    M, dM, d2M, dV, d2V, h, dh, A, dA, g, S, rx, G, dv, J, m, ajv, hc, LU, rr = ws
    v = work
    midpoint_base_terms(x, P, M, dM, dV)
    _midpoint_base(M, dM, dV, p, h, dh, A, dA, g)
    res = np.inf
    prev = np.inf
    for it in range(maxit):
        _rx(v, p, dh, dA, g, rx)
        res = _routh_residual(h, A, rx, y, v, p, dt, G)
        if not np.isfinite(res):
            return 3, it, res
        # converged, or stalled at the rounding floor of the residual
        if res <= tol or (res <= 1e3 * tol and res >= 0.5 * prev):
            break
        prev = res
        for k in range(N):
            for j in range(N):
                c = p * dA[j, k]
                for l in range(N):
                    c += dh[k, j, l] * v[l]
                J[k, j] = h[k, j] - dt * c
        if not _lu_solve_ws(J, G, dv, LU, rr):
            return 1, it, res
        for i in range(N):
            v[i] -= dv[i]
    else:
        return 1, maxit, res
    if not _spd(h, LU, 1e-10):
        return 2, it, res
    nu[0] += dt * _nu_rate(M, v, p)
    for i in range(N):
        y[i] = p * A[i]
        for j in range(N):
            y[i] += h[i, j] * v[j]
        x[i] += dt * v[i]
    return 0, it, res


@njit(cache=True, nogil=True)
def _cinv(Ar, Ai, q, Rr, Ri):
    """Rr[q] + i Ri[q] = (Ar + i Ai)⁻¹ by Gauss–Jordan elimination with partial pivoting, in
    real arithmetic (Ar, Ai are destroyed); False if singular. Numba's complex division and
    abs cost more than the whole small solve, hence the split form."""
    n = Ar.shape[0]
    for i in range(n):
        for j in range(n):
            Rr[q, i, j] = 1.0 if i == j else 0.0
            Ri[q, i, j] = 0.0
    for c in range(n):
        pv = c
        big = abs(Ar[c, c]) + abs(Ai[c, c])
        for i in range(c + 1, n):
            t = abs(Ar[i, c]) + abs(Ai[i, c])
            if t > big:
                big = t
                pv = i
        if not (big > 0.0):
            return False
        if pv != c:
            for j in range(n):
                t = Ar[c, j]
                Ar[c, j] = Ar[pv, j]
                Ar[pv, j] = t
                t = Ai[c, j]
                Ai[c, j] = Ai[pv, j]
                Ai[pv, j] = t
                t = Rr[q, c, j]
                Rr[q, c, j] = Rr[q, pv, j]
                Rr[q, pv, j] = t
                t = Ri[q, c, j]
                Ri[q, c, j] = Ri[q, pv, j]
                Ri[q, pv, j] = t
        d = Ar[c, c] * Ar[c, c] + Ai[c, c] * Ai[c, c]
        ir = Ar[c, c] / d                   # 1 / pivot
        ii = -Ai[c, c] / d
        for j in range(n):
            xr, xi = Ar[c, j], Ai[c, j]
            Ar[c, j] = xr * ir - xi * ii
            Ai[c, j] = xr * ii + xi * ir
            xr, xi = Rr[q, c, j], Ri[q, c, j]
            Rr[q, c, j] = xr * ir - xi * ii
            Ri[q, c, j] = xr * ii + xi * ir
        for i in range(n):
            if i == c:
                continue
            fr, fi = Ar[i, c], Ai[i, c]
            for j in range(n):
                Ar[i, j] -= fr * Ar[c, j] - fi * Ai[c, j]
                Ai[i, j] -= fr * Ai[c, j] + fi * Ar[c, j]
                Rr[q, i, j] -= fr * Rr[q, c, j] - fi * Ri[q, c, j]
                Ri[q, i, j] -= fr * Ri[q, c, j] + fi * Rr[q, c, j]
    return True


@njit(cache=True, nogil=True)
def _gauss_stage_generic(X, V, i, P, p, out, ws):
    """One collocation stage at the point X with velocity V[i·N:(i+1)·N]: out[:N] = h v + pA
    (the stage momentum), out[N:2N] = R_x(X, v); returns the reconstructed ν rate."""
    M, dM, d2M, dV, d2V, h, dh, A, dA, g, S, rx, G, dv, J, m, ajv, hc, LU, rr = ws
    midpoint_base_terms(X, P, M, dM, dV)
    _midpoint_base(M, dM, dV, p, h, dh, A, dA, g)
    for k in range(N):
        dv[k] = V[i * N + k]
    _rx(dv, p, dh, dA, g, rx)
    for a in range(N):
        s = p * A[a]
        for b in range(N):
            s += h[a, b] * dv[b]
        out[a] = s
        out[N + a] = rx[a]
    return _nu_rate(M, dv, p)


@njit(cache=True, nogil=True)
def gauss_workspace(s):
    """Work arrays of _step_gauss for s stages, allocated once per loop."""
    m = (s + 1) // 2
    return (np.empty((s, N)), np.empty(s), np.empty((m, N, N)), np.empty((m, N, N)), np.empty(s * N),
            np.empty(4 * N), np.empty(N), np.empty(N), np.empty(s * N), np.empty(2 * N), np.empty((N, N)),
            np.empty((2, N, N)))


@njit(cache=True, nogil=True)
def _step_gauss(x, y, nu, P, p, dt, tol, maxit, work, tab, gw, ws):
    """One step of s-stage Gauss–Legendre variational collocation (order 2s) for the Routhian:
    stage velocities V_i, X_i = x + dt Σ a_ij V_j, stage momenta h(X_i)V_i + pA(X_i) =
    y + dt Σ a_ij R_x(X_j, V_j), then x' = x + dt Σ b_i V_i, y' = y + dt Σ b_i R_x(X_i, V_i).
    Simplified Newton: one Jacobian per step, I⊗h + dt A⊗(C − Cᵀ) − dt² A²⊗S at the mean stage
    point, block-diagonalised by the eigenvectors of A (complex N×N blocks, inverted once).
    work holds the stage velocities (s·N): on entry the start, on exit the next step's start
    (the collocation polynomial extrapolated), then the compensations of x, y, ν (2N + 1). tab: the packed tableau (methods.GaussLegendre).
    Returns (status, iterations, residual)."""
    s = int(tab[0])
    oc = 1
    ob = oc + s
    oa = ob + s
    oa2 = oa + s * s
    oe = oa2 + s * s
    ow = oe + s * s
    nb = int(tab[ow])
    bw = 3 + 4 * s
    RX, NUD, BR, BI, F, gz, X, vm, Vn, st, Kc, Bs = gw
    M, dM, d2M, dV, d2V, h, dh, A, dA, g, S, rx, G, dv, Jn, m, ajv, hc, LU, rr = ws
    V = work
    # 1. the Jacobian at the mean stage point (predicted), and the metric test on the path
    for k in range(N):
        sv = 0.0
        for i in range(s):
            sv += tab[ob + i] * V[i * N + k]
        vm[k] = sv
        X[k] = x[k] + 0.5 * dt * sv
    midpoint_base_terms(X, P, M, dM, dV)
    _midpoint_base(M, dM, dV, p, h, dh, A, dA, g)
    if not _spd(h, LU, 1e-10):
        return 2, 0, np.inf
    metric_d2(X, P, d2M)
    potential_d2(X, P, d2V)
    _midpoint_jac(M, dM, d2M, d2V, p, vm, S, ajv)
    _skew_c(p, vm, dh, dA, Kc)
    for q in range(nb):     # the inverse of each block h + dt λK − dt²λ²S
        o = ow + 1 + q * bw
        lr = dt * tab[o]
        li = dt * tab[o + 1]
        l2r = lr * lr - li * li
        l2i = 2.0 * lr * li
        for a in range(N):
            for b in range(N):
                Bs[0, a, b] = h[a, b] + lr * Kc[a, b] - l2r * S[a, b]
                Bs[1, a, b] = li * Kc[a, b] - l2i * S[a, b]
        if not _cinv(Bs[0], Bs[1], q, BR, BI):
            return 1, 0, np.inf
    ysc = 1e-300
    for a in range(N):
        ysc = max(ysc, abs(y[a]))
    # 2. simplified Newton on the stage momenta
    res = np.inf
    prev = np.inf
    it = 0
    converged = False
    while it < maxit:
        for i in range(s):
            for k in range(N):
                acc = 0.0
                for j in range(s):
                    acc += tab[oa + i * s + j] * V[j * N + k]
                X[k] = x[k] + dt * acc
            if SCALAR:
                NUD[i] = gauss_stage_s(X, V, i, P, p, st)
            else:
                NUD[i] = _gauss_stage_generic(X, V, i, P, p, st, ws)
            for a in range(N):
                F[i * N + a] = st[a] - y[a]
                RX[i, a] = st[N + a]
        res = 0.0
        for i in range(s):
            for a in range(N):
                acc = 0.0
                for j in range(s):
                    acc += tab[oa + i * s + j] * RX[j, a]
                f = F[i * N + a] - dt * acc
                F[i * N + a] = f
                res = max(res, abs(f))
        res /= ysc
        if not np.isfinite(res):
            return 3, it, res
        # below tol/4, or at the rounding floor (the residual stops falling by 10 %): stopping at
        # tol or at a 2× stall leaves a correlated error — the energy drifted ~1 ulp per 10⁵ orbits
        # (measured, bench/bench_million_orbits.py)
        if res <= 0.25 * tol or (res <= 1e3 * tol and res >= 0.9 * prev):
            converged = True
            break
        prev = res
        # the correction: δ = Σ_blocks w Re(T[:, k] ⊗ B_k⁻¹ Σ_i T⁻¹[k, i] F_i)
        for q in range(nb):
            o = ow + 1 + q * bw
            w = tab[o + 2]
            for a in range(N):          # g = Σ_i T⁻¹[k, i] F_i
                gr = 0.0
                gi = 0.0
                for i in range(s):
                    gr += tab[o + 3 + 2 * s + i] * F[i * N + a]
                    gi += tab[o + 3 + 3 * s + i] * F[i * N + a]
                gz[a] = gr
                gz[N + a] = gi
            for a in range(N):          # z = B_k⁻¹ g
                zr = 0.0
                zi = 0.0
                for b in range(N):
                    zr += BR[q, a, b] * gz[b] - BI[q, a, b] * gz[N + b]
                    zi += BR[q, a, b] * gz[N + b] + BI[q, a, b] * gz[b]
                gz[2 * N + a] = zr
                gz[3 * N + a] = zi
            for i in range(s):          # δ_i += w Re(T[i, k] z)
                tr = tab[o + 3 + i] * w
                ti = tab[o + 3 + s + i] * w
                for a in range(N):
                    V[i * N + a] -= tr * gz[2 * N + a] - ti * gz[3 * N + a]
        it += 1
    if not converged:
        return 1, maxit, res
    # 3. update, and the next start: the stage polynomial extrapolated to the next nodes
    # compensated sums (Kahan; Hairer, McLachlan & Razakarivony 2008): the rounding of x + Δx is
    # carried in work[s·N:]; ν grows without bound (2π per orbit) and would lose ~1e-16 ν per step
    oc = s * N
    snu = 0.0
    for i in range(s):
        snu += tab[ob + i] * NUD[i]
    d = dt * snu + V[oc + 2 * N]
    t = nu[0] + d
    V[oc + 2 * N] = (nu[0] - t) + d
    nu[0] = t
    for k in range(N):
        sx = 0.0
        sy = 0.0
        for i in range(s):
            sx += tab[ob + i] * V[i * N + k]
            sy += tab[ob + i] * RX[i, k]
        d = dt * sx + V[oc + k]
        t = x[k] + d
        V[oc + k] = (x[k] - t) + d
        x[k] = t
        d = dt * sy + V[oc + N + k]
        t = y[k] + d
        V[oc + N + k] = (y[k] - t) + d
        y[k] = t
    for j in range(s):
        for k in range(N):
            acc = 0.0
            for i in range(s):
                acc += tab[oe + j * s + i] * V[i * N + k]
            Vn[j * N + k] = acc
    for q in range(s * N):
        V[q] = Vn[q]
    return 0, it, res


@njit(cache=True, nogil=True)
def integrate_reduced(kind, gammas, x, y, nu, P, p, dt, nsteps, save_every, X, Y, NU, tol, maxit, work):
    """The one loop: nsteps steps of a method (kind 0: composition of midpoint steps with
    coefficients gammas; kind 1: the paper's discrete Routh scheme; kind 2: Gauss–Legendre
    collocation, gammas the packed tableau), saving every save_every
    steps into X, Y, NU (row 0 is the initial state). Returns (status, step, residual,
    rows written); on failure the state and rows before the failing step are kept. work holds
    the Newton start (the last velocity) and is updated: it is part of the state for resuming."""
    X[0, :] = x
    Y[0, :] = y
    NU[0] = nu[0]
    row = 1
    ws = midpoint_workspace()
    gw = gauss_workspace(int(gammas[0]) if kind == 2 else 1)
    for n in range(nsteps):
        if kind == 2:
            st, it, res = _step_gauss(x, y, nu, P, p, dt, tol, maxit, work, gammas, gw, ws)
            if st != 0:
                return st, n, res, row
        elif kind == 0:
            for c in range(gammas.shape[0]):
                if SCALAR:
                    st, it, res = step_midpoint_s(x, y, nu, P, p, gammas[c] * dt, tol, maxit, work)
                else:
                    st, it, res = _step_midpoint_generic(x, y, nu, P, p, gammas[c] * dt, tol, maxit, work, ws)
                if st != 0:
                    return st, n, res, row
        else:
            if SCALAR:
                st, it, res = step_discrete_routh_s(x, y, nu, P, p, dt, tol, maxit, work)
            else:
                st, it, res = _step_dr_generic(x, y, nu, P, p, dt, tol, maxit, work, ws)
            if st != 0:
                return st, n, res, row
        if (n + 1) % save_every == 0:
            X[row, :] = x
            Y[row, :] = y
            NU[row] = nu[0]
            row += 1
    return 0, nsteps, 0.0, row


@njit(cache=True, nogil=True)
def step_full_midpoint(q, pi, P, dt, tol, maxit, work):
    """Variational midpoint for the unreduced Lagrangian 1/2 qd.M.qd - V in q = (r, nu, ...):
    pi = M qd. The nu-momentum pi[1] is updated by dt * dL/dnu = 0 exactly."""
    M = np.empty((NQ, NQ))
    dM = np.empty((N, NQ, NQ))
    dV = np.empty(N)
    H = np.empty((N, N))
    G = np.empty(NQ)
    J = np.empty((NQ, NQ))
    dw = np.empty(NQ)
    lq = np.empty(NQ)
    mx = np.empty(N)
    d2M = np.empty((N, N, NQ, NQ))
    w = work
    sc = 0.0
    for i in range(NQ):
        sc = max(sc, abs(pi[i]))
    sc = max(sc, 1e-300)
    res = np.inf
    prev = np.inf
    for it in range(maxit):
        for i in range(N):
            mx[i] = q[XQ[i]] + 0.5 * dt * w[XQ[i]]
        metric(mx, P, M)
        metric_d1(mx, P, dM)
        potential_d1(mx, P, dV)
        for i in range(NQ):
            lq[i] = 0.0
        for k in range(N):
            s = -dV[k]
            for i in range(NQ):
                for j in range(NQ):
                    s += 0.5 * dM[k, i, j] * w[i] * w[j]
            lq[XQ[k]] = s
        res = 0.0
        for i in range(NQ):
            s = -0.5 * dt * lq[i] - pi[i]
            for j in range(NQ):
                s += M[i, j] * w[j]
            G[i] = s
            res = max(res, abs(s))
        res /= sc
        if not np.isfinite(res):
            return 3, it, res
        # converged, or stalled at the rounding floor of the residual
        if res <= tol or (res <= 1e3 * tol and res >= 0.5 * prev):
            break
        prev = res
        potential_d2(mx, P, H)
        metric_d2(mx, P, d2M)
        for a in range(N):
            for b in range(N):
                s2 = -H[a, b]
                for i in range(NQ):
                    for j in range(NQ):
                        s2 += 0.5 * d2M[a, b, i, j] * w[i] * w[j]
                H[a, b] = s2
        for i in range(NQ):
            for j in range(NQ):
                J[i, j] = M[i, j]
        for kx in range(N):
            k = XQ[kx]
            for i in range(NQ):
                cik = 0.0
                for j in range(NQ):
                    cik += dM[kx, i, j] * w[j]
                J[i, k] += 0.5 * dt * cik
                J[k, i] -= 0.5 * dt * cik
        for a in range(N):
            for b in range(N):
                J[XQ[a], XQ[b]] -= 0.25 * dt * dt * H[a, b]
        if not _lu_solve(J, G, dw):
            return 1, it, res
        for i in range(NQ):
            w[i] -= dw[i]
    else:
        return 1, maxit, res
    for i in range(NQ):
        q[i] += dt * w[i]
        pi[i] += dt * lq[i]
    return 0, it, res


@njit(cache=True, nogil=True)
def integrate_full(gammas, q, pi, P, dt, nsteps, save_every, Q, PI, tol, maxit, work):
    """The loop for the unreduced midpoint (composed with gammas)."""
    Q[0, :] = q
    PI[0, :] = pi
    row = 1
    for n in range(nsteps):
        for c in range(gammas.shape[0]):
            st, it, res = step_full_midpoint(q, pi, P, gammas[c] * dt, tol, maxit, work)
            if st != 0:
                return st, n, res, row
        if (n + 1) % save_every == 0:
            Q[row, :] = q
            PI[row, :] = pi
            row += 1
    return 0, nsteps, 0.0, row


@njit(cache=True, parallel=True)
def ensemble_reduced(kind, gammas, X, Y, NU, PP, ps, dt, nsteps, tol, maxit, W, status, fail_step):
    """Integrate K independent trajectories in parallel (numba prange): row k of X, Y, NU, W
    holds trajectory k's state (updated in place), PP[k] its parameter vector and ps[k] its
    momentum; status[k] and fail_step[k] report how each one ended."""
    K = X.shape[0]
    for k in prange(K):
        x = X[k]
        y = Y[k]
        nu = NU[k:k + 1]
        work = W[k]
        P = PP[k]
        p = ps[k]
        st = 0
        n = 0
        ws = midpoint_workspace()
        gw = gauss_workspace(int(gammas[0]) if kind == 2 else 1)
        while n < nsteps:
            if kind == 2:
                st, it, res = _step_gauss(x, y, nu, P, p, dt, tol, maxit, work, gammas, gw, ws)
            elif kind == 0:
                for c in range(gammas.shape[0]):
                    if SCALAR:
                        st, it, res = step_midpoint_s(x, y, nu, P, p, gammas[c] * dt, tol, maxit, work)
                    else:
                        st, it, res = _step_midpoint_generic(x, y, nu, P, p, gammas[c] * dt, tol, maxit, work, ws)
                    if st != 0:
                        break
            else:
                if SCALAR:
                    st, it, res = step_discrete_routh_s(x, y, nu, P, p, dt, tol, maxit, work)
                else:
                    st, it, res = _step_dr_generic(x, y, nu, P, p, dt, tol, maxit, work, ws)
            if st != 0:
                break
            n += 1
        status[k] = st
        fail_step[k] = n


@njit(cache=True, nogil=True)
def reduced_initial(x, xd, P, nud, mom, use_nud, y):
    """Initial data of a reduced run: p (from ν̇ by eq. 47 when use_nud, else mom) and
    y = h ẋ + pA into y; returns (p, E₀). One kernel for simulate and simulate_ensemble, so an
    ensemble member is bitwise the single run."""
    M = np.empty((NQ, NQ))
    metric(x, P, M)
    if use_nud:
        p = M[1, 1] * nud
        for i in range(N):
            p += M[1, XQ[i]] * xd[i]
    else:
        p = mom
    h = np.empty((N, N))
    A = np.empty(N)
    g = np.empty(N)
    Vp = reduced_basic(x, P, p, h, A, g)
    e = 0.0
    for i in range(N):
        s = 0.0
        for j in range(N):
            s += h[i, j] * xd[j]
        y[i] = s + p * A[i]
        e += xd[i] * s
    return p, 0.5 * e + Vp


@njit(cache=True, parallel=True)
def ensemble_initial(X0, XD0, PP, nud, mom, use_nud, Y0, ps, E0, rad_min):
    """reduced_initial for every member (prange); rad_min[k] = min squared mass radius."""
    K = X0.shape[0]
    for k in prange(K):
        rad = np.empty(NMASS)
        radii2(X0[k], PP[k], rad)
        r = rad[0]
        for i in range(NMASS):
            r = min(r, rad[i])
        rad_min[k] = r
        p, e = reduced_initial(X0[k], XD0[k], PP[k], nud[k], mom[k], use_nud, Y0[k])
        ps[k] = p
        E0[k] = e


@njit(cache=True, parallel=True)
def ensemble_energy(X, Y, PP, ps, E):
    """E[k] = ½ zᵀh⁻¹z + V_p, z = y − pA, for every member (NaN where h is singular)."""
    K = X.shape[0]
    for k in prange(K):
        h = np.empty((N, N))
        A = np.empty(N)
        g = np.empty(N)
        z = np.empty(N)
        w = np.empty(N)
        LU = np.empty((N, N))
        rr = np.empty(N)
        Vp = reduced_basic(X[k], PP[k], ps[k], h, A, g)
        for i in range(N):
            z[i] = Y[k, i] - ps[k] * A[i]
        if _lu_solve_ws(h, z, w, LU, rr):
            s = 0.0
            for i in range(N):
                s += z[i] * w[i]
            E[k] = 0.5 * s + Vp
        else:
            E[k] = np.nan
'''
