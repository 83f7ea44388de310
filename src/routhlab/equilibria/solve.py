"""The algebraic systems of relative equilibria, a scaled Gauss–Newton solver, and symmetries.

Two problems (paper §2.2 and §3.2):

* at given radius R of the base point (eqs. 8–10): unknowns u = (angles, w = ω²),
  F = ∇V − (w/2)∇g_νν = 0 with x = (R, angles);
* at given momentum p: unknowns u = x, F = ∇V_p = 0.

Both are square; along a continuous family of equilibria their Jacobian loses rank, so the
solver takes minimum-norm (least-squares) steps in scaled variables.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..mechanics.core import ConfigurationError, Mechanics

__all__ = ["RadiusSystem", "MomentumSystem", "newton", "symmetries", "wrap"]


def wrap(a):
    """Angles into (−π, π]."""
    b = np.mod(np.asarray(a, float) + np.pi, 2 * np.pi) - np.pi
    return np.where(b <= -np.pi + 1e-15, np.pi, b)


class _System:
    mech: Mechanics
    n: int

    def row_scale(self, x) -> np.ndarray:
        """The size of each equation's terms, so that a scaled residual at rounding means a root: the
        gravity terms (√(g_ii M)·μ/r², a mass's pull times its lever arm) plus the springs' torques on
        that coordinate (|k·c|·π: a spring-dominated shape row rounds relative to k, not to gravity)."""
        M = np.empty((self.n + 1, self.n + 1))
        self.mech.kernels.metric(x, self.mech.P, M)
        gxx = np.abs(M.diagonal()[self.mech.kernels.XQ])     # the diagonal without ν's entry
        return np.sqrt(np.maximum(gxx, 1e-300) * self._total_mass) * self.mech.model.mu / x[0] ** 2 + self._spring_scale

    @functools.cached_property
    def _total_mass(self) -> float:
        return self.mech.model.total_mass

    @functools.cached_property
    def _spring_scale(self) -> np.ndarray:
        model = self.mech.model
        out = np.zeros(self.n)
        for sp in model.springs:
            for c, a in sp.angle.coefficients.items():
                out[model.coordinates.index(c)] += abs(float(sp.stiffness) * float(a)) * math.pi
        return out

    def scaled(self, u):
        F, J = self.residual(u)
        rs = self.row_scale(self.x(u))
        return F / rs, (J / rs[:, None]) * self.col_scale(u)[None, :]


@dataclass(eq=False)
class RadiusSystem(_System):
    """u = (angles…, w): the radius R is fixed."""

    mech: Mechanics
    radius: float

    def __post_init__(self):
        self.n = self.mech.model.n
        self.angle_index = np.arange(self.n - 1)

    def x(self, u):
        return np.concatenate([[self.radius], u[:-1]])

    def residual(self, u):
        x = self.mech.check_configuration("relative_equilibria", np.ascontiguousarray(self.x(u)))
        F, J = np.empty(self.n), np.empty((self.n, self.n))
        self.mech.kernels.radius_system(x, self.mech.P, float(u[-1]), F, J)
        return F, J

    def col_scale(self, u):
        c = np.ones(self.n)
        c[-1] = self.mech.model.mu / self.radius**3
        return c

    def omega(self, u):
        return math.sqrt(max(u[-1], 0.0))

    def momentum(self, u):
        M = np.empty((self.n + 1, self.n + 1))
        self.mech.kernels.metric(np.ascontiguousarray(self.x(u)), self.mech.P, M)
        return self.omega(u) * M[1, 1]

    def seeds(self, count: int, rng) -> list[np.ndarray]:
        w0 = self.mech.model.mu / self.radius**3
        return [np.concatenate([a, [w0]]) for a in _angle_seeds(self.n - 1, count, rng)]

    def valid(self, u) -> bool:
        return u[-1] > 0


@dataclass(eq=False)
class MomentumSystem(_System):
    """u = x: the momentum p is fixed."""

    mech: Mechanics
    p: float

    def __post_init__(self):
        self.n = self.mech.model.n
        self.angle_index = np.arange(1, self.n)

    def x(self, u):
        return np.asarray(u, float)

    def residual(self, u):
        x = self.mech.check_configuration("relative_equilibria", np.ascontiguousarray(u, dtype=float))
        F, J = np.empty(self.n), np.empty((self.n, self.n))
        self.mech.kernels.momentum_system(x, self.mech.P, self.p, F, J)
        return F, J

    def col_scale(self, u):
        c = np.ones(self.n)
        c[0] = max(abs(u[0]), 1e-300)
        return c

    def omega(self, u):
        M = np.empty((self.n + 1, self.n + 1))
        self.mech.kernels.metric(np.ascontiguousarray(u, dtype=float), self.mech.P, M)
        return self.p / M[1, 1]

    def momentum(self, u):
        return self.p

    def kepler_radius(self) -> float:
        mt, mu = self.mech.model.total_mass, self.mech.model.mu
        return self.p**2 / (mu * mt**2)

    def seeds(self, count: int, rng) -> list[np.ndarray]:
        r0 = self.kepler_radius()
        return [np.concatenate([[r0], a]) for a in _angle_seeds(self.n - 1, count, rng)]

    def valid(self, u) -> bool:
        return u[0] > self.mech.model.extent


def _angle_seeds(k: int, count: int, rng) -> list[np.ndarray]:
    if k == 0:
        return [np.zeros(0)]
    per = max(2, int(round(count ** (1.0 / k))))
    if per**k <= 4 * count:
        grid = np.linspace(-np.pi, np.pi, per, endpoint=False)
        return [np.array(c) for c in itertools.product(grid, repeat=k)]
    return [rng.uniform(-np.pi, np.pi, k) for _ in range(count)]


@dataclass(frozen=True)
class NewtonResult:
    u: np.ndarray
    converged: bool
    residual: float
    iterations: int
    message: str = ""


def newton(system, u0, tol: float = 1e-13, maxit: int = 60, constraint=None, floor: float = 1e-12,
           step_tol: float = 1e-9) -> NewtonResult:
    """Damped Gauss–Newton with minimum-norm steps in scaled variables.

    ``constraint`` = (t, c): add the equation t·(u/col_scale) = c (pseudo-arclength).
    Converged when the scaled residual is below ``tol`` (∞-norm), or when it stagnates below
    ``floor`` (the rounding floor of the residual, reached by quadratic convergence), and the
    Newton correction (the last one taken or the next one) is below ``step_tol`` in scaled
    variables (radians for angles).
    """
    u = np.array(u0, dtype=float)
    try:
        F, J = system.scaled(u)
    except ConfigurationError as exc:
        return NewtonResult(u, False, math.inf, 0, str(exc))
    cs = system.col_scale(u)

    def full(F, u):
        if constraint is None:
            return F
        t, c = constraint
        return np.concatenate([F, [t @ (u / cs) - c]])

    r = full(F, u)
    nr = np.max(np.abs(r))
    n2 = np.linalg.norm(r)
    stall = 0
    moved = math.inf
    for it in range(1, maxit + 1):
        Jf = J if constraint is None else np.vstack([J, constraint[0]])
        step = np.linalg.lstsq(Jf, -r, rcond=1e-14)[0] * cs
        # converged: a small residual *and* a small correction. The residual alone is not enough
        # where the equations are small differences of large terms (the attitude and shape rows at
        # extent/radius ≪ 1: their tidal part is a fraction extent/radius of each term), where a
        # point 1e-6 away from the root can already sit below the residual's floor.
        if (nr < tol or (stall >= 2 and nr < floor)) and min(moved, np.max(np.abs(step / cs))) < step_tol:
            return NewtonResult(u, True, float(nr), it - 1)
        lam = 1.0
        while True:
            un = u + lam * step
            try:
                Fn, Jn = system.scaled(un)
                rn = full(Fn, un)
                nrn = np.max(np.abs(rn))
                n2n = np.linalg.norm(rn)
            except ConfigurationError:
                nrn = n2n = math.inf
            # Gauss–Newton steps descend the 2-norm (not necessarily the max-norm)
            if n2n < (1 - 1e-4 * lam) * n2 or (nrn < floor and nrn <= 2 * nr):
                break
            lam *= 0.5
            if lam < 1e-6:
                ok = nr < floor and np.max(np.abs(step / cs)) < step_tol
                return NewtonResult(u, ok, float(nr), it, "" if ok else "line search failed")
        stall = stall + 1 if nrn > 0.25 * nr else 0
        moved = np.max(np.abs(lam * step / cs))
        small = moved < 1e-15
        u, F, J, r, nr, n2 = un, Fn, Jn, rn, nrn, n2n
        if small:
            break
    ok = (nr < tol or nr < floor) and moved < step_tol
    return NewtonResult(u, bool(ok), float(nr), maxit, "" if ok else "did not converge")


@dataclass(frozen=True)
class Symmetry:
    """x ↦ (r, S·angles), ν ↦ σν: a linear isometry of the model that preserves V."""

    S: np.ndarray
    sigma: int

    def apply_angles(self, a):
        return wrap(self.S @ np.asarray(a, float))

    def apply_x(self, x):
        return np.concatenate([[x[0]], self.apply_angles(x[1:])])


def symmetries(mech: Mechanics, rng=None) -> list[Symmetry]:
    """The signed permutations of the angular coordinates (with ν ↦ ±ν) under which V and M
    are invariant, found by testing at random configurations (≤ 4 angles; identity otherwise)."""
    k = mech.model.n - 1
    ident = Symmetry(np.eye(k), 1)
    if k == 0 or k > 4:
        return [ident]
    rng = rng or np.random.default_rng(7)
    R = 1.0 + 3.0 * mech.model.extent
    pts = [np.concatenate([[R * rng.uniform(1.0, 1.5)], rng.uniform(-np.pi, np.pi, k)]) for _ in range(3)]
    base = []
    for x in pts:
        q = np.insert(x, 1, 0.0)
        base.append((mech.inertia(q), mech.potential(q)))
    out = []
    for perm in itertools.permutations(range(k)):
        for signs in itertools.product((1.0, -1.0), repeat=k):
            S = np.zeros((k, k))
            for i, j in enumerate(perm):
                S[i, j] = signs[i]
            for sigma in (1, -1):
                D = np.diag(np.concatenate([[1.0, sigma], np.diag(S) * 0]))
                D[2:, 2:] = S
                ok = True
                for x, (M0, V0) in zip(pts, base):
                    xs = np.concatenate([[x[0]], S @ x[1:]])
                    q = np.insert(xs, 1, 0.0)
                    if not (np.allclose(mech.inertia(q), D @ M0 @ D.T, rtol=1e-11, atol=1e-14 * np.abs(M0).max())
                            and math.isclose(mech.potential(q), V0, rel_tol=1e-12)):
                        ok = False
                        break
                if ok:
                    out.append(Symmetry(S, sigma))
                    break
    return out or [ident]


def polish(system, u, syms, near: float = 1e-4, maxit: int = 30, min_null: int = 2) -> np.ndarray:
    """A degenerate root (a crossing of families, where Newton converges only linearly, to ≈ 1e-7) made
    exact by Newton on the fixed-point subspace of the symmetries that nearly fix it: there the root is
    usually regular. Angles a with S·a ≈ a (mod 2π) for the model's symmetries S are projected onto
    {a : S·a = a + 2πk} and Gauss–Newton runs in the remaining unknowns. Returns u unchanged when no
    symmetry fixes it, the restricted solve does not improve the residual, or the result is not a crossing
    (its scaled Jacobian has fewer than ``min_null`` singular values below 1e-7 of the largest) — a regular
    root that sits on the subspace next to u is another root, not u made exact."""
    ia = np.asarray(system.angle_index)
    k = len(ia)
    if k == 0:
        return u
    a = np.asarray(u, float)[ia]
    rows, rhs = [], []
    for S in syms:
        D = S.S - np.eye(k)
        if not np.any(D):
            continue
        diff = S.S @ a - a
        kint = np.round(diff / (2 * np.pi))
        if np.max(np.abs(diff - 2 * np.pi * kint)) < near:
            rows.append(D)
            rhs.append(2 * np.pi * kint)
    if not rows:
        return u
    C, c = np.vstack(rows), np.concatenate(rhs)
    a0 = a - np.linalg.pinv(C) @ (C @ a - c)
    _, sv, Vt = np.linalg.svd(C)
    rank = int(np.sum(sv > 1e-12 * sv[0]))
    P = Vt[rank:].T                                         # k × f: free directions inside the fixed set
    other = np.array([i for i in range(len(u)) if i not in set(ia.tolist())], dtype=int)
    U = np.zeros((len(u), P.shape[1] + len(other)))        # du/dv
    U[ia, :P.shape[1]] = P
    U[other, P.shape[1]:] = np.eye(len(other))

    def at(v):
        w = np.array(u, float)
        w[ia] = a0 + P @ v[:P.shape[1]]
        w[other] = v[P.shape[1]:]
        return w

    try:
        r_in = float(np.max(np.abs(system.scaled(np.asarray(u, float))[0])))
    except ConfigurationError:
        return u
    v = np.concatenate([np.zeros(P.shape[1]), np.asarray(u, float)[other]])
    best, r_best = None, math.inf
    for _ in range(maxit):
        w = at(v)
        try:
            F, J = system.scaled(w)
        except ConfigurationError:
            break
        r = float(np.max(np.abs(F)))
        if r < r_best:
            best, r_best = w, r
        elif r >= r_best and best is not None and r_best < 1e-13:
            break
        if v.size == 0:                                     # the fixed set is a point: nothing to solve for
            break
        cs = system.col_scale(w)
        Jv = (J / cs[None, :]) @ U                          # scaled J is per unit of u/cs
        step = np.linalg.lstsq(Jv, -F, rcond=1e-14)[0]
        if not np.all(np.isfinite(step)):
            break
        v = v + step
        if np.max(np.abs(step)) < 1e-16 * max(1.0, np.max(np.abs(v))):
            break
    if best is None or not r_best <= r_in:
        return u
    sv = np.linalg.svd(system.scaled(best)[1], compute_uv=False)
    if int(np.sum(sv < 1e-7 * sv[0])) < min_null:
        return u
    return best
