"""Relative equilibria on circular orbits: all of them, isolated and in families, each with its
linear spectrum and a stability verdict with its reason (paper §2.2, §3.2–3.3, §5.2, §6.2–6.3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..mechanics.core import Mechanics, mechanics
from ..model.core import Model, ModelError
from ..paper import paper_label, uses_paper_labels
from ..stability.linear import HESSIAN_ZERO_TOL, Stability, linear_stability
from . import families as fam
from .solve import MomentumSystem, RadiusSystem, newton, polish, symmetries, wrap

__all__ = ["RelativeEquilibrium", "EquilibriumFamily", "EquilibriumSet", "relative_equilibria",
           "analyse_equilibrium", "EquilibriumError"]


class EquilibriumError(ValueError):
    """No relative equilibrium can exist for the given arguments."""


@dataclass(frozen=True, eq=False)
class RelativeEquilibrium:
    """One relative equilibrium: x, ω = p/g_νν, p, its family label and its stability.

    ``stability`` holds K = ∇²V_p with its eigen-decomposition, the rank of h, the spectrum of
    h δẍ + pB δẋ + K δx = 0, Krein signatures and the verdict with its reason. ``locked`` is
    the analysis of the constrained model (``lock=``) at a singular chart.
    """

    model: Model
    x: np.ndarray
    orbital_rate: float
    momentum: float
    family: str
    stability: Stability
    residual: float
    on_family: bool = False
    branch_point: bool = False
    family_tangent: np.ndarray | None = None
    singular_directions: tuple = ()
    locked: "RelativeEquilibrium | None" = None
    lock: str = ""

    @property
    def hessian(self) -> np.ndarray:
        return self.stability.hessian

    @property
    def hessian_eigenvalues(self) -> np.ndarray:
        return self.stability.hessian_eigenvalues

    @property
    def spectrum(self) -> np.ndarray:
        return self.stability.spectrum

    @property
    def krein(self) -> np.ndarray:
        return self.stability.krein

    @property
    def metric_rank(self) -> int:
        return self.stability.metric_rank

    @property
    def verdict(self) -> str:
        return self.stability.verdict

    @property
    def reason(self) -> str:
        return self.stability.reason

    def to_dict(self) -> dict:
        """A JSON-able record (the ``routhlab equilibria --json`` fields)."""
        spec = [[_num(s.real), _num(s.imag)] for s in self.spectrum]
        d = {
            "family": self.family,
            "x": [float(v) for v in self.x],
            "coordinates": list(self.model.coordinates),
            "orbital_rate": float(self.orbital_rate),
            "momentum": float(self.momentum),
            "hessian": np.asarray(self.hessian).tolist(),
            "hessian_eigenvalues": [float(v) for v in self.hessian_eigenvalues],
            "spectrum": spec,
            "krein": [int(k) for k in self.krein],
            "metric_rank": int(self.metric_rank),
            "verdict": self.verdict,
            "reason": self.reason,
            "on_family": self.on_family,
            "branch_point": self.branch_point,
            "residual": float(self.residual),
        }
        if self.locked is not None:
            d["locked"] = {"lock": self.lock, **self.locked.to_dict()}
        return d


def _num(v: float):
    return v if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")


@dataclass(frozen=True, eq=False)
class EquilibriumFamily:
    """A continuous family (one arc between branch points, or a closed loop) of equilibria of
    one problem (fixed radius or fixed momentum). ``points`` are the traced unknowns, ``x``
    the configurations; ``ends`` the branch points that bound the arc (x), if any."""

    label: str
    system: object = field(repr=False)
    points: np.ndarray = field(repr=False)
    ends: tuple
    closed: bool
    lock: str = ""

    @property
    def x(self) -> np.ndarray:
        return np.array([self.system.x(u) for u in self.points])

    @property
    def orbital_rates(self) -> np.ndarray:
        return np.array([self.system.omega(u) for u in self.points])

    @property
    def momenta(self) -> np.ndarray:
        return np.array([self.system.momentum(u) for u in self.points])

    @property
    def arclength(self) -> np.ndarray:
        cs = self.system.col_scale(self.points[0])
        d = np.linalg.norm(np.diff(self.points / cs, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(d)])

    def _equilibrium(self, u, residual) -> RelativeEquilibrium:
        x = np.array(self.system.x(u), float)
        x[1:] = wrap(x[1:])
        return analyse_equilibrium(self.system.mech, x, self.system.momentum(u), self.label,
                                   residual=residual, on_family=True, lock=self.lock)

    def sample(self, count: int = 5) -> list[RelativeEquilibrium]:
        """``count`` equilibria equally spaced in arclength, ends (branch points) excluded."""
        s = self.arclength
        targets = np.linspace(0, s[-1], count + 2)[1:-1] if not self.closed else np.linspace(0, s[-1], count,
                                                                                             endpoint=False)
        out = []
        cs = self.system.col_scale(self.points[0])
        for st in targets:
            i = int(np.clip(np.searchsorted(s, st) - 1, 0, len(s) - 2))
            w = (st - s[i]) / max(s[i + 1] - s[i], 1e-300)
            g = (1 - w) * self.points[i] + w * self.points[i + 1]
            t = (self.points[i + 1] - self.points[i]) / cs
            t /= np.linalg.norm(t)
            res = newton(self.system, g, constraint=(t, float(t @ (g / cs))))
            if res.converged:
                out.append(self._equilibrium(res.u, res.residual))
        return out

    def at(self, **coordinate) -> RelativeEquilibrium:
        """The member with one coordinate at a value, e.g. ``family.at(alpha=np.pi/6)``."""
        if len(coordinate) != 1:
            raise ValueError("EquilibriumFamily.at: give exactly one coordinate=value")
        (name, value), = coordinate.items()
        coords = self.system.mech.model.coordinates
        if name not in coords:
            raise ValueError(f"EquilibriumFamily.at({name}=...): unknown coordinate; expected one of {coords}")
        j = coords.index(name)
        X = self.x
        col = X[:, j]
        angular = j > 0
        target = float(value)
        d = wrap(col - target) if angular else col - target
        idx = np.nonzero(np.sign(d[:-1]) != np.sign(d[1:]))[0]
        idx = [i for i in idx if abs(d[i] - d[i + 1]) < 1.0]
        if not idx:
            raise ValueError(f"EquilibriumFamily.at({name}={value}): the family {self.label} does not reach "
                             f"{name}={value} (range {col.min():.6g} … {col.max():.6g})")
        i = idx[0]
        w = d[i] / (d[i] - d[i + 1])
        g = (1 - w) * self.points[i] + w * self.points[i + 1]
        cs = self.system.col_scale(g)
        # the coordinate x_j is one of the unknowns: fix it with a linear constraint
        uj = _unknown_index(self.system, j)
        t = np.zeros(self.system.n)
        t[uj] = 1.0
        u_target = g.copy()
        u_target[uj] = g[uj] + (wrap(target - g[uj]) if angular else target - g[uj])
        res = newton(self.system, u_target, constraint=(t, u_target[uj] / cs[uj]))
        if not res.converged:
            raise ValueError(f"EquilibriumFamily.at({name}={value}): the corrector did not converge ({res.message})")
        return self._equilibrium(res.u, res.residual)


def _unknown_index(system, j: int) -> int:
    """Index in the unknowns u of reduced coordinate j."""
    if isinstance(system, RadiusSystem):
        if j == 0:
            raise ValueError("the radius is fixed in this family")
        return j - 1
    return j


class EquilibriumSet(Sequence):
    """The relative equilibria of a model at one radius or momentum: isolated ones (branch
    points included) and samples of each family, with the families themselves in
    ``families``. ``status`` is "ok" or "none found"; ``message`` says what happened;
    ``failed_starts`` counts Newton starts that did not converge."""

    def __init__(self, items, families, status, message, failed_starts, problem, value, symmetry_count):
        self._items = tuple(items)
        self.families = tuple(families)
        self.status = status
        self.message = message
        self.failed_starts = failed_starts
        self.problem = problem
        self.value = value
        self.symmetry_count = symmetry_count

    def __getitem__(self, i):
        return self._items[i]

    def __len__(self):
        return len(self._items)

    def __repr__(self):
        labels = ", ".join(e.family for e in self._items)
        return f"EquilibriumSet({self.problem}={self.value}, status={self.status!r}, [{labels}])"

    @property
    def isolated(self) -> list[RelativeEquilibrium]:
        return [e for e in self._items if not e.on_family]

    def by_family(self, label: str) -> list[RelativeEquilibrium]:
        return [e for e in self._items if e.family == label]

    def family(self, label: str) -> EquilibriumFamily:
        for f in self.families:
            if f.label == label:
                return f
        raise KeyError(f"no family {label!r}; families: {[f.label for f in self.families]}")


def _lock_hint(model: Model, x) -> tuple[str, str]:
    """(hint text, hinge name) for a singular chart at x."""
    for name, ang in model.hinges.items():
        val = sum(c * x[model.coordinates.index(k)] for k, c in ang.coefficients.items()) + ang.offset
        w = float(wrap(val))
        if abs(abs(w) - math.pi) < 1e-4:
            return (f"the links at {name!r} are collinear and opened out (hinge angle π): in tension they move as one "
                    f"rigid body, the dumbbell obtained by locking the hinge — analyse it with lock={name!r}.", name)
        if abs(w) < 1e-4:
            return (f"the links at {name!r} are folded onto each other (hinge angle 0): the tip masses move as one "
                    f"body; lock the hinge (lock={name!r}) to analyse that constrained system.", name)
    return "", ""


def analyse_equilibrium(mech: Mechanics, x, p: float, family: str = "", residual: float = 0.0,
                        on_family: bool = False, branch: bool = False, lock: str = "") -> RelativeEquilibrium:
    """Stability analysis of the equilibrium x of the reduced system at momentum p."""
    x = np.asarray(x, float)
    red = mech.reduce(p)
    h = red.metric(x)
    B = red.curvature(x)
    K = red.amended_potential_hessian(x)
    omega = red.orbital_rate(x)
    M = mech.inertia(np.insert(x, 1, 0.0))
    scale = np.abs(np.delete(np.delete(M, 1, 0), 1, 1).diagonal())
    sing = red.singular_directions(x)
    d = 1.0 / np.sqrt(scale)
    lam, V = np.linalg.eigh(0.5 * (K + K.T) * np.outer(d, d))
    zero = np.abs(lam) <= HESSIAN_ZERO_TOL * omega**2
    tangents = []
    if zero.sum() == 1 and not branch:
        k = V[:, zero][:, 0] * d
        k /= np.linalg.norm(k)
        sysm = MomentumSystem(mech, p)
        cs = sysm.col_scale(x)
        if fam.is_family_point(sysm, x, t=(k / cs) / np.linalg.norm(k / cs)):
            tangents = [k]
    hint, hinge = _lock_hint(mech.model, x) if sing else ("", "")
    st = linear_stability(h, B, K, p, omega, scale, tangents, branch, sing, hint)
    locked = None
    if sing and lock:
        lm = mech.model.locked(lock, mech.model.lock_value(lock, x))
        keep = [i for i, c in enumerate(mech.model.coordinates) if c in lm.coordinates]
        locked = analyse_equilibrium(mechanics(lm), x[keep], p, f"{family} locked", residual)
    return RelativeEquilibrium(mech.model, x, omega, p, family, st, residual, on_family, branch,
                               tangents[0] if tangents else None, tuple(sing), locked, lock if locked else "")


def relative_equilibria(model: Model, radius: float | None = None, momentum: float | None = None,
                        lock: str | None = None, starts: int = 64, samples: int = 5, seed: int = 0,
                        labeler=None, max_iterations: int = 60) -> EquilibriumSet:
    """Every relative equilibrium of ``model`` at orbit radius ``radius`` of the base point
    (paper eqs. 8–10) or at momentum ``momentum`` (critical points of V_p).

    Arguments
    ---------
    radius | momentum: exactly one.
    lock: a hinge name or angle combination (``"hinge"``, ``"alpha+beta"``); at a singular
        chart the constrained model is analysed too (``equilibrium.locked``).
    starts: number of Newton starts (a grid over the angles for up to three of them).
    samples: members reported per family (the family objects are in ``.families``).
    labeler: function (model, x, tangent or None) → label; defaults to the paper's x1…x5
        for the hinged pair and E1…/F1… otherwise.
    max_iterations: Newton iterations per start.

    Raises :class:`EquilibriumError` when no circular orbit can exist (radius inside the
    model's extent, momentum too small).
    """
    if not isinstance(model, Model):
        raise ModelError(f"relative_equilibria(model=...): expected a routhlab Model (got {type(model).__name__})")
    if (radius is None) == (momentum is None):
        raise ValueError("relative_equilibria: give exactly one of radius=R or momentum=p")
    for name, v, lo in (("starts", starts, 1), ("samples", samples, 0), ("max_iterations", max_iterations, 1)):
        if isinstance(v, bool) or not float(v).is_integer() or int(v) < lo:
            raise ValueError(f"relative_equilibria({name}={v!r}): {name} must be a whole number >= {lo}")
    starts, samples, max_iterations = int(starts), int(samples), int(max_iterations)
    for name, v, hi in (("starts", starts, 10**6), ("samples", samples, 10**4), ("max_iterations", max_iterations,
                                                                                   10**4)):
        if v > hi:     # --samples 1e5 ran for minutes, 1e30 failed in numpy
            raise ValueError(f"relative_equilibria({name}={v}): at most {hi:.0e}")
    if lock is not None and not isinstance(lock, str):
        raise ValueError(f"relative_equilibria(lock={lock!r}): give a hinge name or an angle combination as text "
                         "('hinge', 'alpha+beta')")
    if labeler is not None and not callable(labeler):
        raise ValueError(f"relative_equilibria(labeler={labeler!r}): a function (model, x, tangent or None) → label")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))):
        raise ValueError(f"relative_equilibria(seed={seed!r}): a whole number")
    mech = mechanics(model)
    if lock is not None:
        model.lock_angle(lock)
    if radius is not None:
        R = _real("radius", radius)
        if not R < 1e100 * max(model.extent, 1.0):
            raise EquilibriumError(
                f"relative_equilibria(radius={radius!r}): the radius is {R / max(model.extent, 1.0):.3g} times the "
                "model's extent (or unit length); beyond 1e100 the orbital terms (r³) overflow — use a smaller radius (the "
                "dynamics depend on extent/radius only through tidal terms that vanish far below rounding anyway)")
        if not R > model.extent:
            raise EquilibriumError(
                f"relative_equilibria(radius={radius!r}): no circular orbit exists at this radius: it is inside the "
                f"model's own extent ({model.extent:g}, the largest distance of a mass from the base point), so a mass "
                f"could reach the centre; choose radius > {model.extent:g}")
        _resolvable(model, R, f"radius={radius!r}")
        system = RadiusSystem(mech, R)
        problem, value = "radius", R
    else:
        p = _real("momentum", momentum)
        system = MomentumSystem(mech, p)
        try:
            r0 = system.kepler_radius()
        except OverflowError:           # p² overflows (p = 1e300)
            r0 = math.inf
        if not r0 < 1e100 * max(model.extent, 1.0):
            raise EquilibriumError(
                f"relative_equilibria(momentum={momentum!r}): a circular orbit with this momentum has radius ≈ "
                f"p²/(μM²) = {r0:.3g}, beyond 1e100 times the model's extent (or unit length), where the orbital terms "
                "(r³) overflow — use a smaller momentum")
        if not r0 > 2 * model.extent:
            raise EquilibriumError(
                f"relative_equilibria(momentum={momentum!r}): the momentum is too small for any relative equilibrium: "
                f"a circular orbit with it would have radius ≈ p²/(μM²) = {r0:.3g}, within the model's extent "
                f"{model.extent:g}; choose |momentum| > {model.total_mass * math.sqrt(model.mu * 2 * model.extent):.3g}")
        _resolvable(model, r0, f"momentum={momentum!r}")
        problem, value = "momentum", p
    rng = np.random.default_rng(seed)
    syms = symmetries(mech)
    labeler = labeler or _default_labeler(model)
    # 1. multistart
    sols, failed = [], 0
    seeds = system.seeds(starts, rng)
    for u0 in seeds:
        res = newton(system, u0, maxit=max_iterations)
        if not (res.converged and system.valid(res.u)):
            failed += 1
            continue
        u = res.u.copy()
        u[system.angle_index] = wrap(u[system.angle_index])
        if not any(_same(system, u, s[0]) for s in sols):
            sols.append((u, res.residual))
    # 2. classify: nullity of the scaled Jacobian
    traces = []
    isolated = []
    for u, resid in sols:
        sv, _ = fam._svd(system, u)
        null = int(np.sum(sv < 1e-7 * sv[0]))
        if null == 1 and fam.is_family_point(system, u):
            if not any(_on_polyline(system, u, tr.points) for tr in traces):
                traces.append(fam.trace(system, u))
            continue
        isolated.append((u, resid, null))
    # 3. families: arcs between branch points, deduplicated under the symmetries
    arcs, cands = [], []
    for tr in traces:
        for i in tr.branch_index:
            b = tr.points[i].copy()
            b[system.angle_index] = wrap(b[system.angle_index])
            cands.append(b)
        for pts, ends in fam.split(tr, system.angle_index):
            if len(pts) < 2:
                continue
            mid = pts[len(pts) // 2]
            if any(_on_polyline(system, _apply(system, S, mid), a[0]) for a in arcs for S in syms):
                continue
            arcs.append((pts, ends, tr.closed and not tr.branch_index))
    # branch points: crossings found by tracing and multistart solutions with a 2-d kernel,
    # merged within 1e-4 (Newton converges only linearly next to a crossing) keeping the best
    cands += [u for u, _, null in isolated if null >= 2 and traces]
    branch_pts = []
    for b in sorted(cands, key=lambda v: fam.indicator(system, v)):
        if not any(_same(system, b, c, 1e-4) for c in branch_pts):
            branch_pts.append(b)
    # crossings of families are found only to ≈ 1e-7: polish them on their symmetry subspace (kept only
    # where the result is still a crossing, a 2-d kernel: not a regular root that sits on the subspace)
    branch_pts = [polish(system, b, syms) for b in branch_pts]
    isolated = [(v, float(np.max(np.abs(system.scaled(v)[0]))), null) if v is not u else (u, r_, null)
                for u, r_, null in isolated for v in [polish(system, u, syms) if null >= 2 else u]]
    isolated = [(u, r_, nl) for u, r_, nl in isolated if not any(_same(system, u, b, 1e-4) for b in branch_pts)]
    isolated += [(b, float(np.max(np.abs(system.scaled(b)[0]))), 2) for b in branch_pts]
    # 4. isolated: drop members of families, mark branch points, deduplicate under symmetries
    reps = []
    for u, resid, null in isolated:
        on = sum(1 for a in arcs if _on_polyline(system, u, a[0], closed=a[2]))
        is_branch = any(b is u for b in branch_pts) or on >= 2
        if on == 1 and not is_branch and null <= 1:
            continue
        reps.append((_canonical(system, u, syms), resid, is_branch))
    unique = []
    for r in reps:
        if not any(_same(system, r[0], q[0], 1e-6) for q in unique):
            unique.append(r)
    reps = unique
    families = []
    for pts, ends, closed in arcs:
        mid = pts[len(pts) // 2]
        t = (pts[min(len(pts) // 2 + 1, len(pts) - 1)] - pts[max(len(pts) // 2 - 1, 0)])
        label = labeler(model, system.x(mid), system.x(t) - system.x(np.zeros_like(t)), len(families))
        end_x = tuple(system.x(_snap(system, pts[i], branch_pts)) for i, isb in zip((0, -1), ends) if isb)
        families.append(EquilibriumFamily(label, system, pts, end_x, closed, lock or ""))
    items = []
    for k, (u, resid, is_branch) in enumerate(sorted(reps, key=lambda r: tuple(np.round(system.x(r[0]), 9)))):
        x = system.x(u)
        label = labeler(model, x, None, k)
        items.append(analyse_equilibrium(mech, x, system.momentum(u), label, resid, False, is_branch, lock or ""))
    items.sort(key=lambda e: e.family)
    for f in families:
        items.extend(f.sample(samples))
    status = "ok" if items else "none found"
    message = (f"{len(reps)} isolated equilibria, {len(families)} families ({len(syms)} symmetries used for "
               f"deduplication); {failed} of {len(seeds)} Newton starts "
               f"did not converge")
    if not items:
        message = "no relative equilibrium found: " + message + "; try more starts (starts=...)"
    return EquilibriumSet(items, families, status, message, failed, problem, value, len(syms))


# extent/radius below which the attitude and shape equations are rounding: their tidal part is a
# fraction extent/radius of each gravity term they are computed from (the first-order pulls cancel
# between the masses), so at 1e-16/ε relative noise spurious roots and flat "families" appear
# (measured, session 12: hinge-mass pair from ε = 5e-10, dumbbell and 3-link chain from 5e-11);
# 1e-8 keeps a factor 20 from the first of them
MIN_EXTENT_RATIO = 1e-8


def _resolvable(model: Model, r: float, given: str) -> None:
    if model.n > 1 and model.extent > 0 and model.extent < MIN_EXTENT_RATIO * r:
        raise EquilibriumError(
            f"relative_equilibria({given}): the orbit radius ≈ {r:.3g} is {r / model.extent:.3g} times the model's "
            f"extent ({model.extent:g}); beyond {1 / MIN_EXTENT_RATIO:.0e} the tidal torques that fix the attitude and "
            "shape are below the rounding of the gravity terms they come from (double precision), and equilibria "
            "found there would be noise. The angles change with extent/radius by O(extent/radius) only: compute them "
            f"at radius ≤ {1 / MIN_EXTENT_RATIO:.0e} × extent (ω and p follow Kepler's ω² = μ/r³ at any radius)")


def _real(name, v) -> float:
    if isinstance(v, (bool, str, bytes)):      # float(True) = 1.0, float("1"): a typo, not a radius
        raise ValueError(f"relative_equilibria({name}={v!r}): {name} must be a real number (got {type(v).__name__})")
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"relative_equilibria({name}={v!r}): {name} must be a real number") from None
    if not math.isfinite(f):
        raise ValueError(f"relative_equilibria({name}={v!r}): {name} must be finite")
    return f


def _same(system, a, b, tol=1e-7) -> bool:
    return fam._wrapped_dist(system, a, b) < tol


def _snap(system, u, points, tol=1e-4):
    """The (polished) branch point within ``tol`` of a traced end u, or u; angles kept on u's branch (the
    traced curve may have left (−π, π])."""
    for b in points:
        if _same(system, u, b, tol):
            out = np.array(b, float)
            idx = system.angle_index
            out[idx] = np.asarray(u, float)[idx] + wrap(out[idx] - np.asarray(u, float)[idx])
            return out
    return u


def _on_polyline(system, u, pts, closed=False, tol=None) -> bool:
    """Whether u lies on the traced curve ``pts`` (distance to a segment below a few steps' sag)."""
    cs = system.col_scale(pts[0])
    idx = system.angle_index
    best = math.inf
    for i in range(len(pts) - 1 + (1 if closed else 0)):
        a, b = pts[i], pts[(i + 1) % len(pts)]
        d0 = np.array(u, float) - a
        d0[idx] = wrap(d0[idx])
        seg = b - a
        seg[idx] = wrap(seg[idx])
        ds, d0s = seg / cs, d0 / cs
        L2 = ds @ ds
        s = 0.0 if L2 == 0 else min(1.0, max(0.0, (d0s @ ds) / L2))
        best = min(best, float(np.linalg.norm(d0s - s * ds)))
    return best < (tol if tol is not None else 2e-3)


def _canonical(system, u, syms):
    """The image of u under the symmetries with the lexicographically smallest angles in [0, 2π)."""
    def key(v):
        a = np.mod(np.round(v[system.angle_index], 9), 2 * np.pi)
        return tuple(np.where(a >= 2 * np.pi - 1e-9, 0.0, a))
    return min((_apply(system, S, u) for S in syms), key=key)


def _apply(system, S, u):
    u = np.array(u, float)
    u[system.angle_index] = S.apply_angles(u[system.angle_index])
    return u


def _default_labeler(model: Model):
    if uses_paper_labels(model.coordinates):
        return paper_label

    def generic(model, x, tangent, k):
        return f"F{k + 1}" if tangent is not None else f"E{k + 1}"

    return generic
