"""Numerical mechanics of a model: full Lagrangian system and its Routh reduction at momentum p.

``mechanics(model)`` returns a complete object (kernels generated, cached and compiled on
construction); ``Mechanics.reduce(p)`` the reduced system of paper §3 at fixed momentum.
Every call that needs an inverse metric checks its rank first and raises
:class:`SingularConfigurationError` with the direction that carries no kinetic energy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from types import ModuleType

import numpy as np

from ..model.core import Model, ModelError
from .codegen import kernel_module

__all__ = ["Mechanics", "Reduced", "mechanics", "SingularConfigurationError", "ConfigurationError",
           "SingularDirection"]

#: Relative pivot tolerance below which a metric counts as singular (Jacobi-scaled).
SINGULAR_TOL = 1e-12


class ConfigurationError(ValueError):
    """A configuration is outside the model's domain (r ≤ 0, a mass at the centre…)."""


@dataclass(frozen=True)
class SingularDirection:
    """A velocity direction that carries no kinetic energy: ``vector`` in the given
    coordinates (unit length), ``eigenvalue`` of the Jacobi-scaled metric, ``text``."""

    coordinates: tuple[str, ...]
    vector: np.ndarray
    eigenvalue: float
    text: str


class SingularConfigurationError(ValueError):
    """The metric (inertia matrix or reduced metric) is rank-deficient at a configuration."""

    def __init__(self, message: str, directions: list[SingularDirection]):
        super().__init__(message)
        self.directions = directions


def _combination(names, v) -> str:
    dots = {"r": "ṙ", "nu": "ν̇", "alpha": "α̇", "beta": "β̇"}
    terms = []
    for name, c in zip(names, v):
        if abs(c) < 1e-9:
            continue
        sym = dots.get(name, f"d{name}/dt")
        terms.append(f"{c:+.4g}·{sym}")
    return " ".join(terms) if terms else "0"


def _null_directions(G: np.ndarray, names, tol: float) -> list[SingularDirection]:
    d = np.sqrt(np.abs(np.diag(G)))
    d[d == 0] = 1.0
    S = G / np.outer(d, d)
    w, U = np.linalg.eigh(S)
    out = []
    for k in range(len(w)):
        if w[k] <= tol * max(1.0, np.max(np.abs(w))):
            v = U[:, k] / d
            v /= np.linalg.norm(v)
            i = int(np.argmax(np.abs(v)))
            v = v * np.sign(v[i])
            out.append(SingularDirection(tuple(names), v, float(w[k]), _combination(names, v)))
    return out


_REMEDY = ("regularise the model — give the links mass (link_mass=…) or put a point mass at the hinge "
           "(hinge_mass=…) — or lock that motion (a rigid model such as rl.models.dumbbell for the "
           "taut straight hinged pair)")


@dataclass(frozen=True, eq=False)
class Mechanics:
    """The mechanics of ``model`` in full coordinates q = (r, ν, attitude, shape…).

    Methods take ``q`` (length n+1; ν is cyclic and never changes a result) and ``qdot``.
    """

    model: Model
    kernels: ModuleType = field(repr=False)
    singular_tol: float = SINGULAR_TOL
    P: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        P = np.array(self.model.parameter_vector(), dtype=float)
        P.setflags(write=False)
        object.__setattr__(self, "P", P)

    # ------------------------------------------------------------- input checks
    def _q(self, fn: str, name: str, value) -> np.ndarray:
        a = np.asarray(value, dtype=float)
        nq = self.model.n + 1
        if a.shape != (nq,):
            raise ValueError(f"{fn}({name}=...): {name} must have {nq} entries {self.model.q_names} (got shape {a.shape})")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{fn}({name}={a.tolist()}): {name} must be finite")
        return a

    def _x(self, fn: str, name: str, value) -> np.ndarray:
        a = np.asarray(value, dtype=float)
        n = self.model.n
        if a.shape != (n,):
            raise ValueError(f"{fn}({name}=...): {name} must have {n} entries {self.model.coordinates} (got shape {a.shape})")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{fn}({name}={a.tolist()}): {name} must be finite")
        return a

    def check_configuration(self, fn: str, x: np.ndarray) -> np.ndarray:
        """x, checked to lie in the model's domain (r > 0, no mass at the centre); ``fn`` names the caller
        in the ConfigurationError raised otherwise."""
        if not x[0] > 0:
            raise ConfigurationError(f"{fn}: the orbit radius r must be > 0 (got r={float(x[0])!r})")
        if not x[0] < 1e100 * max(self.model.extent, 1.0):
            raise ConfigurationError(f"{fn}: the orbit radius r={float(x[0])!r} is too large to compute with (r², r³ "
                                     "overflow beyond ~1e100 times the model's size); use a radius of the orbit's "
                                     "order in the model's units")
        rad2 = np.empty(self.kernels.NMASS)
        self.kernels.radii2(x, self.P, rad2)
        scale = x[0] ** 2 + self.model.extent ** 2
        bad = np.nonzero(~(rad2 > 1e-20 * scale))[0]
        if bad.size:
            i = int(bad[0])
            label = self.model.masses[i].name or f"masses[{i}]"
            raise ConfigurationError(
                f"{fn}: mass {label!r} sits at the centre of attraction (|y| = {np.sqrt(max(rad2[i], 0.0)):.3g}) "
                f"at x={x.tolist()}; the potential is not defined there — choose a configuration with every mass "
                f"away from the centre (r larger than the model's extent {self.model.extent:g})")
        return x

    def _xq(self, q: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(np.delete(q, 1))

    # ------------------------------------------------------------ full system
    def inertia(self, q) -> np.ndarray:
        """The inertia matrix M(q), (n+1)×(n+1), q order (paper eq. 49)."""
        q = self._q("Mechanics.inertia", "q", q)
        M = np.empty((self.model.n + 1,) * 2)
        self.kernels.metric(self._xq(q), self.P, M)
        return M

    def inertia_derivatives(self, q) -> np.ndarray:
        """dM[k] = ∂M/∂x_k for each reduced coordinate x_k (ν is cyclic: ∂M/∂ν = 0)."""
        q = self._q("Mechanics.inertia_derivatives", "q", q)
        n = self.model.n
        dM = np.empty((n, n + 1, n + 1))
        self.kernels.metric_d1(self._xq(q), self.P, dM)
        return dM

    def potential(self, q) -> float:
        """V(q) = −μ Σ mᵢ/|yᵢ| + V_s."""
        x = self.check_configuration("Mechanics.potential", self._xq(self._q("Mechanics.potential", "q", q)))
        return float(self.kernels.potential(x, self.P))

    def potential_gradient(self, q) -> np.ndarray:
        """∂V/∂q (paper eq. 50), length n+1 with a zero ν entry."""
        x = self.check_configuration("Mechanics.potential_gradient", self._xq(self._q("Mechanics.potential_gradient", "q", q)))
        g = np.empty(self.model.n)
        self.kernels.potential_d1(x, self.P, g)
        return np.insert(g, 1, 0.0)

    def momentum(self, q, qdot) -> float:
        """The conserved momentum p = ∂L/∂ν̇ (paper eqs. 5, 47)."""
        M = self.inertia(q)
        qd = self._q("Mechanics.momentum", "qdot", qdot)
        return float(M[1] @ qd)

    def kinetic_energy(self, q, qdot) -> float:
        M = self.inertia(q)
        qd = self._q("Mechanics.kinetic_energy", "qdot", qdot)
        return float(0.5 * qd @ M @ qd)

    def energy(self, q, qdot) -> float:
        """E = T + V (paper eq. 48)."""
        return self.kinetic_energy(q, qdot) + self.potential(q)

    def lagrangian(self, q, qdot) -> float:
        return self.kinetic_energy(q, qdot) - self.potential(q)

    def hamiltonian(self, q, momenta) -> float:
        """H(q, p_q) = ½ p_qᵀ M⁻¹ p_q + V."""
        M = self._regular_inertia("Mechanics.hamiltonian", q)
        pq = self._q("Mechanics.hamiltonian", "momenta", momenta)
        return float(0.5 * pq @ np.linalg.solve(M, pq)) + self.potential(q)

    def singular_directions(self, q) -> list[SingularDirection]:
        """Velocity directions in q that carry no kinetic energy (empty when M is regular)."""
        return _null_directions(self.inertia(q), self.model.q_names, self.singular_tol)

    def _regular_inertia(self, fn: str, q) -> np.ndarray:
        M = self.inertia(q)
        dirs = _null_directions(M, self.model.q_names, self.singular_tol)
        if dirs:
            raise self._singular_error(fn, "inertia matrix M", np.asarray(q, float), dirs)
        return M

    def _singular_error(self, fn, what, at, dirs) -> SingularConfigurationError:
        motions = "; ".join(d.text for d in dirs)
        return SingularConfigurationError(
            f"{fn}: the {what} is singular at {np.round(at, 12).tolist()} (rank {len(at) - len(dirs)} of {len(at)}): "
            f"the motion {motions} carries no kinetic energy, so the equations of motion do not determine it "
            f"(for massless links: the links are collinear). To proceed, {_REMEDY}.", dirs)

    def christoffel(self, q) -> np.ndarray:
        """Christoffel symbols Γ[i, j, k] = Γⁱ_jk of M (paper eq. 52), q order."""
        M = self._regular_inertia("Mechanics.christoffel", q)
        n = self.model.n
        dMx = self.inertia_derivatives(q)
        dM = np.insert(dMx, 1, 0.0, axis=0)  # ∂/∂ν = 0
        # first kind: [l, j, k] = ½(∂_k M_lj + ∂_j M_lk − ∂_l M_jk)
        first = 0.5 * (np.einsum("klj->ljk", dM) + np.einsum("jlk->ljk", dM) - dM)
        return np.einsum("il,ljk->ijk", np.linalg.inv(M), first).reshape(n + 1, n + 1, n + 1)

    def accelerations(self, q, qdot) -> np.ndarray:
        """q̈ from the Euler–Lagrange equations (paper eqs. 3–4, 51)."""
        fn = "Mechanics.accelerations"
        q = self._q(fn, "q", q)
        qd = self._q(fn, "qdot", qdot)
        x = self.check_configuration(fn, self._xq(q))
        out = np.empty(self.model.n + 1)
        if not self.kernels.full_accel(x, self.P, qd, out, self.singular_tol):
            self._regular_inertia(fn, q)
            raise SingularConfigurationError(f"{fn}: the inertia matrix is numerically singular at q={q.tolist()}", [])
        return out

    # ------------------------------------------------------------- reduction
    def reduce(self, p: float) -> "Reduced":
        """The Routh-reduced system at momentum ``p`` (paper §3)."""
        try:
            pv = float(p)
        except (TypeError, ValueError):
            raise ValueError(f"Mechanics.reduce(p={p!r}): p must be a real number") from None
        if not np.isfinite(pv):
            raise ValueError(f"Mechanics.reduce(p={p!r}): p must be finite")
        return Reduced(self, pv)

    @cached_property
    def symbolic(self):
        """The SymPy derivation (imports SymPy on first use)."""
        from .symbolic import derive

        return derive(self.model)


@dataclass(frozen=True, eq=False)
class Reduced:
    """The reduced system on x = (r, attitude, shape…) at fixed momentum p (paper §3).

    Conventions (docs/mechanics.md, Conventions): A = g_xν/g_νν, h = g_xx − g_xν g_xνᵀ/g_νν,
    V_p = V + p²/(2g_νν), B_ij = ∂A_i/∂x_j − ∂A_j/∂x_i, and
    d/dt(∂R̃/∂ẋ) − ∂R̃/∂x = −pBẋ with R̃ = ½ẋᵀhẋ − V_p.
    """

    mechanics: Mechanics
    p: float

    @property
    def model(self) -> Model:
        return self.mechanics.model

    def _xin(self, fn, x):
        return self.mechanics.check_configuration(f"Reduced.{fn}", self.mechanics._x(f"Reduced.{fn}", "x", x))

    def _basic(self, fn, x):
        x = self._xin(fn, x)
        n = self.model.n
        h, A, g = np.empty((n, n)), np.empty(n), np.empty(n)
        Vp = self.mechanics.kernels.reduced_basic(x, self.mechanics.P, self.p, h, A, g)
        return h, A, g, float(Vp)

    def _geometry(self, fn, x):
        x = self._xin(fn, x)
        n = self.model.n
        h, dh, A, B = np.empty((n, n)), np.empty((n, n, n)), np.empty(n), np.empty((n, n))
        self.mechanics.kernels.reduced_geometry(x, self.mechanics.P, h, dh, A, B)
        return h, dh, A, B

    def metric(self, x) -> np.ndarray:
        """Reduced metric h(x) (paper eqs. 12, 65–66)."""
        return self._basic("metric", x)[0]

    def metric_derivatives(self, x) -> np.ndarray:
        """dh[k] = ∂h/∂x_k."""
        return self._geometry("metric_derivatives", x)[1]

    def connection(self, x) -> np.ndarray:
        """Connection A(x) (paper eq. 67)."""
        return self._basic("connection", x)[1]

    def curvature(self, x) -> np.ndarray:
        """Curvature B(x), antisymmetric (paper eq. 68; see docs/audit.md on its print)."""
        return self._geometry("curvature", x)[3]

    def amended_potential(self, x) -> float:
        """V_p(x) (paper eq. 69)."""
        return self._basic("amended_potential", x)[3]

    def amended_potential_gradient(self, x) -> np.ndarray:
        """∇V_p(x) (paper eq. 71)."""
        return self._basic("amended_potential_gradient", x)[2]

    def amended_potential_hessian(self, x) -> np.ndarray:
        """K = ∇²V_p(x) (paper §3.2)."""
        x = self._xin("amended_potential_hessian", x)
        n = self.model.n
        K = np.empty((n, n))
        self.mechanics.kernels.amended_hessian(x, self.mechanics.P, self.p, K)
        return K

    def locked_inertia(self, x) -> float:
        """g_νν(x), the locked inertia about the centre."""
        x = self._xin("locked_inertia", x)
        M = np.empty((self.model.n + 1,) * 2)
        self.mechanics.kernels.metric(x, self.mechanics.P, M)
        return float(M[1, 1])

    def orbital_rate(self, x) -> float:
        """ω = p / g_νν at zero shape velocity."""
        return self.p / self.locked_inertia(x)

    def singular_directions(self, x) -> list[SingularDirection]:
        """Directions of ẋ that carry no kinetic energy at fixed p (empty when h is regular).

        Decided on the full inertia matrix M (h is its Schur complement, singular exactly when
        M is, since g_νν > 0): forming h cancels digits, M keeps them. The directions are the
        x-parts of M's null vectors."""
        x = self._xin("singular_directions", x)
        M = np.empty((self.model.n + 1,) * 2)
        self.mechanics.kernels.metric(x, self.mechanics.P, M)
        out = []
        for d in _null_directions(M, self.model.q_names, self.mechanics.singular_tol):
            v = np.delete(d.vector, 1)
            nv = np.linalg.norm(v)
            if nv == 0:
                continue
            v = v / nv
            out.append(SingularDirection(self.model.coordinates, v, d.eigenvalue,
                                         _combination(self.model.coordinates, v)))
        return out

    def _regular_metric(self, fn, x):
        h = self.metric(x)
        dirs = self.singular_directions(x)
        if dirs:
            raise self.mechanics._singular_error(f"Reduced.{fn}", "reduced metric h", np.asarray(x, float), dirs)
        return h

    def christoffel(self, x) -> np.ndarray:
        """Christoffel symbols of h (paper eq. 14)."""
        h = self._regular_metric("christoffel", x)
        dh = self.metric_derivatives(x)
        first = 0.5 * (np.einsum("klj->ljk", dh) + np.einsum("jlk->ljk", dh) - dh)
        return np.einsum("il,ljk->ijk", np.linalg.inv(h), first)

    def accelerations(self, x, xdot) -> np.ndarray:
        """ẍ from the Lagrange–Routh equations (paper eqs. 13–14, 70)."""
        fn = "Reduced.accelerations"
        x = self._xin("accelerations", x)
        xd = self.mechanics._x(fn, "xdot", xdot)
        out = np.empty(self.model.n)
        # h is formed by cancellation (digits lost ~ its condition): a looser pivot test
        if not self.mechanics.kernels.routh_accel(x, self.mechanics.P, xd, self.p, out, 100 * self.mechanics.singular_tol):
            self._regular_metric("accelerations", x)
            raise SingularConfigurationError(f"{fn}: the reduced metric is numerically singular at x={x.tolist()}", [])
        return out

    def nu_dot(self, x, xdot) -> float:
        """Reconstruction ν̇ = (p − g_xν·ẋ)/g_νν."""
        x = self._xin("nu_dot", x)
        xd = self.mechanics._x("Reduced.nu_dot", "xdot", xdot)
        M = np.empty((self.model.n + 1,) * 2)
        self.mechanics.kernels.metric(x, self.mechanics.P, M)
        gxn = np.delete(M[:, 1], 1)
        return float((self.p - gxn @ xd) / M[1, 1])

    def canonical_momentum(self, x, xdot) -> np.ndarray:
        """y = hẋ + pA (paper eq. 15), canonically conjugate to x."""
        h, A, _, _ = self._basic("canonical_momentum", x)
        return h @ self.mechanics._x("Reduced.canonical_momentum", "xdot", xdot) + self.p * A

    def velocity(self, x, y) -> np.ndarray:
        """ẋ = h⁻¹(y − pA) (paper eq. 18)."""
        h = self._regular_metric("velocity", x)
        A = self.connection(x)
        return np.linalg.solve(h, self.mechanics._x("Reduced.velocity", "y", y) - self.p * A)

    def hamiltonian(self, x, y) -> float:
        """H(x, y) = ½(y − pA)ᵀh⁻¹(y − pA) + V_p (paper eqs. 16–17)."""
        h = self._regular_metric("hamiltonian", x)
        _, A, _, Vp = self._basic("hamiltonian", x)
        z = self.mechanics._x("Reduced.hamiltonian", "y", y) - self.p * A
        return float(0.5 * z @ np.linalg.solve(h, z) + Vp)

    def energy(self, x, xdot) -> float:
        """½ẋᵀhẋ + V_p, equal to the full energy E on the momentum level p."""
        h, _, _, Vp = self._basic("energy", x)
        xd = self.mechanics._x("Reduced.energy", "xdot", xdot)
        return float(0.5 * xd @ h @ xd + Vp)

    def routhian(self, x, xdot) -> float:
        """R(x, ẋ) = ½ẋᵀhẋ + pA·ẋ − V_p (paper eq. 11)."""
        h, A, _, Vp = self._basic("routhian", x)
        xd = self.mechanics._x("Reduced.routhian", "xdot", xdot)
        return float(0.5 * xd @ h @ xd + self.p * A @ xd - Vp)


_CACHE: dict[str, Mechanics] = {}


def mechanics(model: Model) -> Mechanics:
    """Derive (or load from the disk cache) and compile the mechanics of ``model``."""
    if not isinstance(model, Model):
        raise ModelError(f"mechanics(model=...): expected a routhlab Model (got {type(model).__name__}); "
                         f"build one with rl.models.hinged_pair(...) or rl.load_model(path)")
    key = model.key
    if key not in _CACHE:
        # the kernels compile (or load their cached machine code) on first use, each one: a
        # model used only for its potential or its equilibria compiles only those (compiling all
        # thirteen entry points up front cost the hinged pair 8 s before its first result)
        mech = Mechanics(model, kernel_module(model))
        if len(_CACHE) > 256:  # sweeps build many models; keep memory bounded
            _CACHE.clear()
        _CACHE[key] = mech
    return _CACHE[key]
