"""Discrete mechanics and optimal control (DMOC; Ober-Blöbaum, Junge & Marsden 2011): the forced
discrete Euler–Lagrange equations of Gauss–Legendre collocation as the equality constraints of a
nonlinear program, solved by IPOPT through CasADi with exact sparse derivatives.

The discretisation is the one ``simulate(method="gauss2s")`` runs (integrators/kernels/gauss.py),
with a piecewise-constant input u_k on step k (Q = G u_k at every stage): stage velocities V_i,
X_i = x_k + Δt Σ_j a_ij V_j,

    ∂R/∂v(X_i, V_i) − y_k − Δt Σ_j a_ij (∂R/∂x(X_j, V_j) + G u_k) = 0,
    x_{k+1} = x_k + Δt Σ b_i V_i,   y_{k+1} = y_k + Δt Σ b_i (∂R/∂x(X_i, V_i) + G u_k),

so a plan replayed by that scheme at the same step retraces the program's solution to the Newton
tolerance. R(x, v) is the Routhian ½vᵀh v + pA·v − V_p, written into CasADi from the model's SymPy
derivation (:func:`routhian`) or given directly (the tests' linear-quadratic problems). Variables
are scaled to O(1) (positions by 1, velocities by the orbital rate, momenta by h_aa·ω, inputs by
their scale) — IPOPT's tolerances are then relative.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

__all__ = ["casadi", "routhian", "Transcription", "Solution"]

#: threads that evaluate the program's steps (CasADi ``map(..., "thread")``)
THREADS = max(1, min(os.cpu_count() or 1, 8))


def casadi():
    """The casadi module (its wheels bundle IPOPT), or an error that names the extra to install."""
    from ..extras import require
    return require("casadi", "optimal control (routhlab.control.transfer)")


_CASADI_FUNCS = ("sin", "cos", "tan", "sqrt", "exp", "log", "atan2", "asin", "acos", "atan", "sinh", "cosh", "tanh",
                 "atanh")


def _to_casadi(exprs, symbols, args):
    """SymPy expressions of ``symbols`` as CasADi expressions of ``args`` (same order)."""
    import sympy as sp
    ca = casadi()
    mods = [{name: getattr(ca, name) for name in _CASADI_FUNCS} | {"Abs": ca.fabs, "pi": np.pi}]
    out = []
    for e in exprs:
        e = sp.sympify(e)
        if e.is_number:
            out.append(ca.SX(float(e)))
            continue
        f = sp.lambdify(symbols, e, modules=mods)
        out.append(f(*args))
    return out


def routhian(model, p: float):
    """The model's Routhian at momentum p as a CasADi function ``R(x, v)``, from its SymPy derivation,
    with the ν rate ``nu_rate(x, v)``, the centre of mass ``com(x, v)`` → (position, inertial velocity)
    in orbit-frame components, and the point masses (``masses``), as a dict."""
    from ..mechanics import mechanics
    ca = casadi()
    S = mechanics(model).symbolic
    n = model.n
    x = ca.SX.sym("x", n)
    v = ca.SX.sym("v", n)
    syms = list(S.x)
    args = [x[i] for i in range(n)]
    num = S.numeric
    gxx = _to_casadi([num(S.gxx[i, j]) for i in range(n) for j in range(n)], syms, args)
    gxn = _to_casadi([num(S.gxn[i]) for i in range(n)], syms, args)
    gnn, V = _to_casadi([num(S.gnn), num(S.V)], syms, args)
    Gxx = ca.reshape(ca.vertcat(*gxx), n, n)
    Gxn = ca.vertcat(*gxn)
    h = Gxx - Gxn @ Gxn.T / gnn
    A = Gxn / gnn
    Vp = V + p * p / (2 * gnn)
    R = 0.5 * ca.dot(v, h @ v) + p * ca.dot(A, v) - Vp
    masses = np.array([pm.mass for pm in model.masses], float)
    # the centre of mass in the orbit frame, and the ν rate: for targets on the inertial orbit (the apse)
    pos = _to_casadi([num(c) for X, Y in S.positions for c in (X, Y)], syms, args)
    yc = sum((float(mk) * ca.vertcat(pos[2 * k], pos[2 * k + 1]) for k, mk in enumerate(masses)),
             ca.SX.zeros(2)) / float(masses.sum())
    nud = (p - ca.dot(Gxn, v)) / gnn                       # ν̇ = (p − g_xν·ẋ)/g_νν
    vc = ca.jacobian(yc, x) @ v + nud * ca.vertcat(-yc[1], yc[0])     # ẏ_C + ν̇ J y_C (orbit-frame components)
    return {"R": ca.Function("R", [x, v], [R]),
            "nu_rate": ca.Function("nu_rate", [x, v], [nud]),
            "com": ca.Function("com", [x, v], [yc, vc]),
            "masses": masses}


@dataclass
class Solution:
    """What IPOPT returned: the node states x_k, y_k (n × N+1), stage velocities (N, s, n), inputs
    u_k (m × N), the end velocity, the cost Σ Δt uᵀWu, IPOPT's status, iterations and time."""

    x: np.ndarray
    y: np.ndarray
    stages: np.ndarray
    u: np.ndarray
    v_end: np.ndarray
    cost: float
    status: str
    success: bool
    iterations: int
    seconds: float
    constraint_violation: float
    nu_end: float = float("nan")      # ν at the last node (when the transcription carries ν)


class Transcription:
    """The forced discrete Euler–Lagrange equations over N steps as an NLP.

    R: CasADi Function R(x, v); G (n × m) the input matrix; x0, y0 the fixed start; dt, N, stages;
    scales: v_scale (n), y_scale (n), u_scale (m); ``jit``: compile the step function in C. ``nu_rate``
    (a CasADi Function ν̇(x, v)) carries the cyclic angle as a quadrature, ν_{k+1} = ν_k + Δt Σ b_i ν̇(X_i, V_i)
    from ``nu0`` — what ``simulate``'s Gauss schemes do — for targets on the inertial orbit. Constraints
    on the end state are added with :meth:`end` (functions of (x_N, v_N), or of (x_N, v_N, ν_N) with
    ``nu=True``; v_N the end velocity with ∂R/∂v(x_N, v_N) = y_N);
    the objective is Σ_k Δt u_kᵀ W u_k (+ optional ``stage_cost(x, y, u)`` and ``end_cost(x, y)``).
    """

    def __init__(self, R, G, x0, y0, dt, N, stages, *, v_scale=None, y_scale=None, u_scale=None, W=None, jit=False,
                 nu_rate=None, nu0=0.0):
        from ..integrators.methods import gauss_legendre_tableau
        ca = casadi()
        self.ca = ca
        G = np.atleast_2d(np.asarray(G, float))
        n, m = G.shape
        self.n, self.m, self.N, self.s, self.dt = n, m, int(N), int(stages), float(dt)
        self.G = G
        c, a, b, _, _ = gauss_legendre_tableau(self.s)
        self.x0, self.y0 = np.asarray(x0, float), np.asarray(y0, float)
        self.vs = np.ones(n) if v_scale is None else np.asarray(v_scale, float)
        self.ys = np.ones(n) if y_scale is None else np.asarray(y_scale, float)
        self.us = np.ones(m) if u_scale is None else np.asarray(u_scale, float)
        self.W = np.eye(m) if W is None else np.asarray(W, float)
        self.R = R
        x, v = ca.SX.sym("x", n), ca.SX.sym("v", n)
        Rv, Rx = ca.gradient(R(x, v), v), ca.gradient(R(x, v), x)
        self.Rv = ca.Function("Rv", [x, v], [Rv])
        self.Rx = ca.Function("Rx", [x, v], [Rx])
        # one step: scaled unknowns -> scaled residuals
        xk, yk = ca.SX.sym("xk", n), ca.SX.sym("yk", n)
        Vk = ca.SX.sym("Vk", n, self.s)
        uk = ca.SX.sym("uk", m)
        ys, vs = ca.DM(self.ys), ca.DM(self.vs)
        V = [Vk[:, i] * vs for i in range(self.s)]
        Y = yk * ys
        Q = ca.DM(G) @ (uk * ca.DM(self.us))
        X = [xk + self.dt * sum(a[i, j] * V[j] for j in range(self.s)) for i in range(self.s)]
        RX = [self.Rx(X[i], V[i]) + Q for i in range(self.s)]
        res = [(self.Rv(X[i], V[i]) - Y - self.dt * sum(a[i, j] * RX[j] for j in range(self.s))) / ys
               for i in range(self.s)]
        x1 = xk + self.dt * sum(b[i] * V[i] for i in range(self.s))
        y1 = (Y + self.dt * sum(b[i] * RX[i] for i in range(self.s))) / ys
        # jit: the step and its derivatives compiled by the system C compiler (≈ 50 s once; Hessians 8×
        # faster: 17 ms against 147 ms for 400 gauss8 steps of the hinged pair)
        jopts = {"jit": True, "compiler": "shell", "jit_cleanup": True, "jit_options": {"flags": ["-O2"]}} \
            if jit else {}
        self.step = ca.Function("step", [xk, yk, Vk, uk], [ca.vertcat(*res), x1, y1], jopts)
        self.nu0 = float(nu0)
        self.nu_step = None if nu_rate is None else ca.Function(
            "nu_step", [xk, Vk], [self.dt * sum(b[i] * nu_rate(X[i], V[i]) for i in range(self.s))])
        self._end: list = []
        self._end_cost = None
        self._stage_cost = None

    def end(self, fn, value, scale=1.0, nu=False):
        """Require fn(x_N, v_N) = value, or fn(x_N, v_N, ν_N) = value with ``nu`` (CasADi expression
        builder; ``scale``: its natural size)."""
        if nu and self.nu_step is None:
            raise ValueError("Transcription.end(nu=True): the transcription carries no ν (give nu_rate)")
        self._end.append((fn, np.atleast_1d(np.asarray(value, float)), float(scale), bool(nu)))

    def costs(self, stage=None, end=None):
        """Extra terms: ``stage(x_k, y_k, u_k)`` summed with Δt over k < N, ``end(x_N, y_N)``."""
        self._stage_cost, self._end_cost = stage, end

    def solve(self, bounds=None, guess=None, tol=1e-8, feasibility_tol=1e-10, max_iter=3000,
              print_level=0) -> Solution:
        """Solve with IPOPT. ``bounds``: |u_j| ≤ bounds[j] (None: unbounded); ``guess``: a Solution or
        dict with x, y, stages, u (default: the start held, u = 0). ``tol``: IPOPT's optimality
        tolerance (scaled NLP error); ``feasibility_tol``: the (scaled) constraint violation allowed —
        what the replay's agreement with the target rests on. The optimality test is the looser: near
        a target of 1e-9 the Lagrangian's gradient carries the rounding of O(1) energies times a large
        multiplier, and a 1e-10 dual tolerance sent IPOPT into restoration at a feasible optimum."""
        ca = self.ca
        n, m, N, s = self.n, self.m, self.N, self.s
        opti_x = ca.MX.sym("X", n, N + 1)
        opti_y = ca.MX.sym("Y", n, N + 1)
        opti_v = ca.MX.sym("V", n * s, N)
        opti_u = ca.MX.sym("U", m, N)
        v_end = ca.MX.sym("vN", n)
        # the steps evaluated on threads (their derivatives too): 400 gauss8 steps of the bent pair took
        # 90 s serial, 55 s on 2 threads (casadi 3.8.2, this machine; the same iterations and result)
        def mapped(f):
            return f.map(N, "thread", THREADS) if THREADS > 1 else f.map(N, "serial")
        Fm = mapped(self.step)
        Vr = ca.reshape(opti_v, n, s * N)         # columns (step k, stage i) -> reshape per step inside map
        res, x1, y1 = Fm(opti_x[:, :N], opti_y[:, :N], Vr, opti_u)
        g = [ca.vec(res), ca.vec(opti_x[:, 1:] - x1), ca.vec(opti_y[:, 1:] - y1)]
        lbg, ubg = [np.zeros(n * s * N), np.zeros(n * N), np.zeros(n * N)], None
        xN, yN = opti_x[:, N], opti_y[:, N] * ca.DM(self.ys)
        vN = v_end * ca.DM(self.vs)
        nuN = None
        if self.nu_step is not None:     # ν at the nodes as unknowns, tied step by step (a banded Jacobian: the
            opti_nu = ca.MX.sym("NU", 1, N + 1)   # sum Σ_k Δν_k written into the end target made its Hessian dense)
            g.append(ca.vec(opti_nu[:, 1:] - opti_nu[:, :N] - mapped(self.nu_step)(opti_x[:, :N], Vr)))
            lbg.append(np.zeros(N))
            nuN = opti_nu[0, N]
        g.append((self.Rv(xN, vN) - yN) / ca.DM(self.ys))
        lbg.append(np.zeros(n))
        for fn, val, sc, with_nu in self._end:
            g.append(((fn(xN, vN, nuN) if with_nu else fn(xN, vN)) - ca.DM(val)) / sc)
            lbg.append(np.zeros(val.size))
        lbg = np.concatenate(lbg)
        ubg = lbg.copy()
        U = opti_u * ca.DM(self.us)
        uscale = self.us
        DWD = self.W * np.outer(uscale, uscale)            # W in the scaled inputs, normalised to O(1)
        self._jscale = float(np.abs(np.diag(DWD)).max()) * N * self.dt
        J = self.dt * ca.sum2(ca.sum1(opti_u * (ca.DM(DWD / self._jscale) @ opti_u)))
        if self._stage_cost is not None:
            for k in range(N):
                J += self.dt * self._stage_cost(opti_x[:, k], opti_y[:, k] * ca.DM(self.ys), U[:, k]) / self._jscale
        if self._end_cost is not None:
            J += self._end_cost(xN, yN) / self._jscale
        w = ca.vertcat(ca.vec(opti_x), ca.vec(opti_y), ca.vec(opti_v), ca.vec(opti_u), v_end,
                       *([] if nuN is None else [ca.vec(opti_nu)]))
        nw = w.shape[0]
        lbw, ubw = -np.inf * np.ones(nw), np.inf * np.ones(nw)
        # the start is fixed
        lbw[:n] = ubw[:n] = self.x0
        if nuN is not None:
            lbw[nw - N - 1] = ubw[nw - N - 1] = self.nu0
        off = n * (N + 1)
        lbw[off:off + n] = ubw[off:off + n] = self.y0 / self.ys
        if bounds is not None:
            bnd = np.asarray(bounds, float) / uscale
            o = n * (N + 1) * 2 + n * s * N
            for j in range(m):
                if np.isfinite(bnd[j]):
                    lbw[o + j: o + m * N: m] = -bnd[j]
                    ubw[o + j: o + m * N: m] = bnd[j]
        w0 = self._guess(guess)
        opts = {"ipopt.print_level": print_level, "print_time": print_level > 0, "ipopt.sb": "yes",
                "ipopt.tol": tol, "ipopt.constr_viol_tol": feasibility_tol, "ipopt.max_iter": int(max_iter),
                "ipopt.mu_strategy": "adaptive", "ipopt.acceptable_tol": 100 * tol,
                "ipopt.acceptable_constr_viol_tol": 10 * feasibility_tol, "ipopt.acceptable_iter": 10}
        solver = ca.nlpsol("dmoc", "ipopt", {"x": w, "f": J, "g": ca.vertcat(*g)}, opts)
        t0 = time.perf_counter()
        r = solver(x0=w0, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
        secs = time.perf_counter() - t0
        st = solver.stats()
        wv = np.asarray(r["x"]).ravel()
        gv = np.asarray(r["g"]).ravel()
        sol = self._unpack(wv, float(r["f"]), st, secs, float(np.abs(gv - lbg).max()))
        if nuN is not None:
            sol.nu_end = float(wv[-1])
        return sol

    def simulate(self, u) -> dict:
        """The discrete motion under inputs u (m × N) from the start — the same equations, solved step
        by step by Newton (CasADi rootfinder); for initial guesses. Returns x, y, stages, u, v_end
        (None entries after a Newton failure)."""
        ca = self.ca
        n, m, N, s = self.n, self.m, self.N, self.s
        if not hasattr(self, "_rf"):
            Vk = ca.SX.sym("V", n, s)
            par = ca.SX.sym("par", 2 * n + m)
            res, x1, y1 = self.step(par[:n], par[n:2 * n], Vk, par[2 * n:])
            self._rf = ca.rootfinder("rf", "newton", ca.Function("g", [ca.vec(Vk), par], [res]),
                                     {"abstol": 1e-14, "max_iter": 50, "error_on_fail": False})
            self._adv = ca.Function("adv", [ca.vec(Vk), par], [x1, y1])
            vN = ca.SX.sym("vN", n)
            xy = ca.SX.sym("xy", 2 * n)
            self._vend = ca.rootfinder("rv", "newton", ca.Function("h", [vN, xy], [(self.Rv(xy[:n], vN * ca.DM(self.vs))
                                       - xy[n:]) / ca.DM(self.ys)]), {"abstol": 1e-14, "error_on_fail": False})
        us = np.asarray(u, float) / self.us[:, None]
        X = np.empty((n, N + 1)); Y = np.empty((n, N + 1)); V = np.zeros((N, s, n))
        X[:, 0], Y[:, 0] = self.x0, self.y0 / self.ys
        v = np.zeros(n * s)
        NU = np.full(N + 1, self.nu0)
        for k in range(N):
            par = np.concatenate([X[:, k], Y[:, k], us[:, k]])
            v = np.asarray(self._rf(v, par)).ravel()
            x1, y1 = self._adv(v, par)
            if self.nu_step is not None:
                NU[k + 1] = NU[k] + float(self.nu_step(X[:, k], v.reshape(s, n).T))
            X[:, k + 1], Y[:, k + 1] = np.asarray(x1).ravel(), np.asarray(y1).ravel()
            V[k] = v.reshape(s, n) * self.vs
            if not np.all(np.isfinite(X[:, k + 1])):
                return None
        vend = np.asarray(self._vend(np.zeros(n), np.concatenate([X[:, N], Y[:, N] * self.ys]))).ravel() * self.vs
        return {"x": X, "y": Y * self.ys[:, None], "stages": V, "u": np.asarray(u, float), "v_end": vend,
                "nu": NU, "nu_end": float(NU[-1]) if self.nu_step is not None else float("nan")}

    def _guess(self, guess):
        n, m, N, s = self.n, self.m, self.N, self.s
        if guess is None:
            X = np.tile(self.x0[:, None], (1, N + 1))
            Y = np.tile((self.y0 / self.ys)[:, None], (1, N + 1))
            V = np.zeros((n * s, N))
            U = np.zeros((m, N))
            vN = np.zeros(n)
        else:
            gx = guess if isinstance(guess, dict) else guess.__dict__
            X, Y = np.asarray(gx["x"]), np.asarray(gx["y"]) / self.ys[:, None]
            V = np.stack([(np.asarray(gx["stages"])[k] / self.vs).ravel() for k in range(N)], axis=1)
            U = np.asarray(gx["u"]) / self.us[:, None]
            vN = np.asarray(gx.get("v_end", np.zeros(n))) / self.vs
        parts = [X.ravel(order="F"), Y.ravel(order="F"), V.ravel(order="F"), U.ravel(order="F"), vN]
        if self.nu_step is not None:
            nu = None if guess is None else (guess.get("nu") if isinstance(guess, dict) else getattr(guess, "nu", None))
            parts.append(np.full(N + 1, self.nu0) if nu is None else np.asarray(nu, float))
        return np.concatenate(parts)

    def _unpack(self, wv, cost, st, secs, viol) -> Solution:
        n, m, N, s = self.n, self.m, self.N, self.s
        o = 0
        X = wv[o:o + n * (N + 1)].reshape(n, N + 1, order="F"); o += n * (N + 1)
        Y = wv[o:o + n * (N + 1)].reshape(n, N + 1, order="F") * self.ys[:, None]; o += n * (N + 1)
        V = wv[o:o + n * s * N].reshape(n * s, N, order="F"); o += n * s * N
        U = wv[o:o + m * N].reshape(m, N, order="F") * self.us[:, None]; o += m * N
        vN = wv[o:o + n] * self.vs
        stages = np.stack([V[:, k].reshape(n, s, order="F").T * self.vs for k in range(N)])   # (N, s, n)
        true_cost = float(cost * self._jscale)
        status = str(st.get("return_status", "unknown"))
        return Solution(X, Y, stages, U, vN, true_cost, status, bool(st.get("success", False)),
                        int(st.get("iter_count", -1)), secs, viol)
