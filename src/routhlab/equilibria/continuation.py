"""Pseudo-arclength continuation of relative equilibria in a model parameter (or in the radius
or momentum itself), with folds, branch points and changes of the stability verdict reported.

The parameter is a keyword of the model's builder (``length``, ``mass``, ``hinge_mass``,
``hinge_stiffness`` …) or the problem's own ``radius`` / ``momentum``. Kernels take the
parameter values at run time, so a continuation compiles nothing.
"""

from __future__ import annotations

import csv
import inspect
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..mechanics.core import ConfigurationError, Mechanics, mechanics
from ..model.builders import builder_of, rebuild
from ..model.core import Model, ModelError
from .core import RelativeEquilibrium, analyse_equilibrium, relative_equilibria
from .solve import MomentumSystem, RadiusSystem

__all__ = ["ContinuationPoint", "Continuation", "continue_equilibria", "continuation_parameters"]


@dataclass(frozen=True)
class ContinuationPoint:
    value: float
    x: np.ndarray
    orbital_rate: float
    momentum: float
    verdict: str


@dataclass(frozen=True)
class Continuation:
    """One branch of equilibria followed in ``parameter`` from the equilibrium ``label``.

    ``events``: dicts with ``kind`` ("verdict change", "fold", "branch point", "end"),
    ``value`` and ``x`` (and ``from``/``to`` verdicts for a verdict change).
    """

    label: str
    parameter: str
    points: list
    events: list
    status: str
    message: str

    @property
    def values(self) -> np.ndarray:
        return np.array([p.value for p in self.points])

    @property
    def x(self) -> np.ndarray:
        return np.array([p.x for p in self.points])


def continuation_parameters(model: Model) -> list[str]:
    """Names that ``continue_equilibria`` accepts for this model: ``radius``, ``momentum``, the
    numeric builder keywords, and ``name[i]`` for one entry of a pair or list (``mass[1]``: the
    mass ratio of the hinged pair at fixed ``mass[0]``)."""
    names = ["radius", "momentum"]
    fn = builder_of(model)
    if fn is not None:
        for k in inspect.signature(fn).parameters:
            if k == "metric":
                continue
            names.append(k)
            v = model.parameters.get(k)
            if isinstance(v, (list, tuple)):
                names += [f"{k}[{i}]" for i in range(len(v))]
    return names


class _Family:
    """λ ↦ (system at λ): rebuilds the parameter vector through the model's builder."""

    def __init__(self, model: Model, parameter: str, problem: str, value: float):
        self.model, self.parameter, self.problem, self.value = model, parameter, problem, value
        self.base = mechanics(model)
        self._cache: dict[float, Mechanics] = {}

    def system(self, lam: float):
        if self.parameter == self.problem:
            mech, val = self.base, lam
        else:
            mech, val = self._mech(lam), self.value
        return RadiusSystem(mech, val) if self.problem == "radius" else MomentumSystem(mech, val)

    def _mech(self, lam: float) -> Mechanics:
        if lam not in self._cache:
            m = rebuild(self.model, self.parameter, lam)
            if m.structure_key != self.model.structure_key:
                raise ModelError(f"{self.parameter}={lam:g} changes the model's structure (a part appears or "
                                 f"disappears, e.g. a mass or spring that is zero); continue within one structure")
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[lam] = Mechanics(m, self.base.kernels)
        return self._cache[lam]


def _augmented(fam: _Family, z, lam_scale):
    """G(z) = F(u; λ) (scaled) and its Jacobian [J_u, ∂F/∂λ] in scaled variables."""
    u, lam = z[:-1], z[-1] * lam_scale
    sysm = fam.system(lam)
    F, J = sysm.scaled(u)
    h = 1e-6 * max(1.0, abs(lam))
    Fp, _ = fam.system(lam + h).scaled(u)
    Fm, _ = fam.system(lam - h).scaled(u)
    Fl = (Fp - Fm) / (2 * h) * lam_scale
    return F, np.column_stack([J, Fl]), sysm


def _correct(fam, zp, t, lam_scale, cs, maxit=30, tol=1e-12):
    """Gauss–Newton on [G(z); t·(z − zp)] = 0 in scaled unknowns (u/cs, λ/lam_scale)."""
    z = zp.copy()
    for _ in range(maxit):
        try:
            F, Ja, _ = _augmented(fam, np.concatenate([z[:-1] * cs, z[-1:]]), lam_scale)
        except (ConfigurationError, ModelError):
            return None
        Js = Ja.copy()
        Js[:, :-1] *= cs
        r = np.concatenate([F, [t @ (z - zp)]])
        if np.max(np.abs(r)) < tol:
            return z
        step = np.linalg.lstsq(np.vstack([Js, t]), -r, rcond=1e-14)[0]
        z = z + step
        if np.max(np.abs(step)) < 1e-15:
            return z if np.max(np.abs(r)) < 1e-10 else None
    return None


def _tangent(fam, z, lam_scale, cs, prev=None):
    F, Ja, _ = _augmented(fam, np.concatenate([z[:-1] * cs, z[-1:]]), lam_scale)
    Js = Ja.copy()
    Js[:, :-1] *= cs
    t = np.linalg.svd(Js)[2][-1]
    if prev is not None and t @ prev < 0:
        t = -t
    return t, Js


def continue_equilibria(model: Model, parameter: str, start: float, stop: float, radius: float | None = None,
                        momentum: float | None = None, steps: int = 200, equilibrium: str | None = None,
                        refine: bool = True) -> list[Continuation]:
    """Follow each isolated relative equilibrium (at ``radius`` or ``momentum``) while
    ``parameter`` goes from ``start`` to ``stop``.

    Arguments
    ---------
    parameter: a builder keyword of the model (see :func:`continuation_parameters`) or the
        problem's own ``radius``/``momentum``.
    steps: nominal number of points (the step adapts; folds are followed round).
    equilibrium: only the equilibrium with this label (e.g. ``"x2"``).
    refine: locate verdict changes by bisection.
    """
    names = continuation_parameters(model)
    if parameter not in names:
        raise ValueError(f"continue_equilibria(parameter={parameter!r}): unknown parameter for model "
                         f"{model.name!r}; expected one of {names}")
    for name, v in (("start", start), ("stop", stop)):     # --to inf read "r must be > 0 (got r=nan)"
        if isinstance(v, (bool, str)) or not isinstance(v, (int, float, np.floating, np.integer)) \
                or not math.isfinite(v) or abs(v) > 1e100:
            raise ValueError(f"continue_equilibria({name}={v!r}): {name} must be a finite number (|value| ≤ 1e100)")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or not 1 <= steps <= 10**6:
        raise ValueError(f"continue_equilibria(steps={steps!r}): a whole number from 1 to 1e6")
    if (radius is None) == (momentum is None):
        if parameter in ("radius", "momentum") and radius is None and momentum is None:
            radius, momentum = (start, None) if parameter == "radius" else (None, start)
        else:
            raise ValueError("continue_equilibria: give exactly one of radius=R or momentum=p")
    problem = "radius" if radius is not None else "momentum"
    if parameter in ("radius", "momentum") and parameter != problem:
        raise ValueError(f"continue_equilibria(parameter={parameter!r}): at fixed {problem} continue in "
                         f"{problem} or in a model parameter")
    value = radius if radius is not None else momentum
    if parameter == problem:
        value = start
    a0 = start
    base_model = model
    if parameter not in ("radius", "momentum"):
        base_model = rebuild(model, parameter, a0)
    eqs = relative_equilibria(base_model, **{problem: value})
    fam = _Family(base_model, parameter, problem, value)
    out = []
    for e in eqs.isolated:
        if equilibrium is not None and e.family != equilibrium:
            continue
        out.append(_follow(fam, e, a0, stop, steps, refine))
    if equilibrium is not None and not out:
        raise ValueError(f"continue_equilibria(equilibrium={equilibrium!r}): no isolated equilibrium with that "
                         f"label; found {[e.family for e in eqs.isolated]}")
    return out


def _unknowns(sysm, e: RelativeEquilibrium):
    if isinstance(sysm, RadiusSystem):
        return np.concatenate([e.x[1:], [e.orbital_rate**2]])
    return np.array(e.x, float)


def _follow(fam: _Family, e: RelativeEquilibrium, a0: float, a1: float, steps: int, refine: bool) -> Continuation:
    sys0 = fam.system(a0)
    u0 = _unknowns(sys0, e)
    cs = sys0.col_scale(u0)
    lam_scale = abs(a1 - a0) if a1 != a0 else 1.0
    z = np.concatenate([u0 / cs, [a0 / lam_scale]])
    sv = np.linalg.svd(sys0.scaled(u0)[1])[1]
    if sv[-1] < 1e-7 * sv[0]:
        return Continuation(e.family, fam.parameter, [], [], "not continued",
                            f"{e.family} is degenerate (singular Jacobian: on a family or a branch point); "
                            f"continuation needs a regular equilibrium")
    t, Js = _tangent(fam, z, lam_scale, cs)
    if t[-1] * np.sign(a1 - a0) < 0:
        t = -t
    ds = 1.0 / steps
    pts, events = [], []
    prev_det = None

    def record(z):
        lam = z[-1] * lam_scale
        sysm = fam.system(lam)
        u = z[:-1] * cs
        x = sysm.x(u)
        eq = analyse_equilibrium(sysm.mech, x, sysm.momentum(u), e.family)
        return ContinuationPoint(lam, x, eq.orbital_rate, eq.momentum, eq.verdict)

    pts.append(record(z))
    status, message = "ok", f"reached {fam.parameter}={a1:g}"
    h = ds
    for _ in range(20 * steps):
        lam = z[-1] * lam_scale
        if (lam - a1) * np.sign(a1 - a0) >= 0:
            break
        zp = z + h * t
        zn = _correct(fam, zp, t, lam_scale, cs)
        if zn is None or np.linalg.norm(zn - z) > 3 * h:
            h *= 0.5
            if h < 1e-6 * ds:
                status, message = "stopped", f"continuation failed at {fam.parameter}={lam:.6g}"
                events.append({"kind": "end", "value": lam, "x": pts[-1].x.tolist(), "detail": message})
                break
            continue
        tn, Js = _tangent(fam, zn, lam_scale, cs, t)
        det = np.linalg.det(np.vstack([Js, tn]))
        p_new = record(zn)
        if tn[-1] * t[-1] < 0:
            events.append({"kind": "fold", "value": p_new.value, "x": p_new.x.tolist()})
        elif prev_det is not None and np.sign(det) != np.sign(prev_det):
            events.append({"kind": "branch point", "value": p_new.value, "x": p_new.x.tolist()})
        if p_new.verdict != pts[-1].verdict:
            ev = {"kind": "verdict change", "from": pts[-1].verdict, "to": p_new.verdict,
                  "value": p_new.value, "x": p_new.x.tolist()}
            if refine:
                ev.update(_bisect(fam, z, zn, t, lam_scale, cs, pts[-1].verdict, record))
            events.append(ev)
        prev_det = det
        pts.append(p_new)
        z, t = zn, tn
        h = min(ds, 1.5 * h)
    # land exactly on the end value
    if status == "ok" and len(pts) > 1 and abs(pts[-1].value - a1) > 1e-12 * max(1.0, abs(a1)):
        e_t = np.zeros(len(z))
        e_t[-1] = 1.0
        zn = _correct(fam, np.concatenate([z[:-1], [a1 / lam_scale]]), e_t, lam_scale, cs)
        if zn is not None:
            pts[-1] = record(zn)
    return Continuation(e.family, fam.parameter, pts, events, status, message)


def _bisect(fam, za, zb, t, lam_scale, cs, verdict_a, record, iters=30):
    """Locate a verdict change between two continuation points (λ to ~1e-9 of the step)."""
    lo, hi = 0.0, 1.0
    best = None
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        zg = za + mid * (zb - za)
        tt = (zb - za) / np.linalg.norm(zb - za)
        zm = _correct(fam, zg, tt, lam_scale, cs)
        if zm is None:
            break
        pm = record(zm)
        if pm.verdict == verdict_a:
            lo = mid
        else:
            hi, best = mid, pm
    return {"value": best.value, "x": best.x.tolist()} if best is not None else {}


def write_csv(branches: list[Continuation], path: str | Path, coordinates) -> None:
    """One row per point: label, parameter value, x…, ω, p, verdict (written atomically)."""
    import io

    from ..integrity import write_atomic

    f = io.StringIO(newline="")
    w = csv.writer(f)
    if branches:
        w.writerow(["equilibrium", branches[0].parameter, *coordinates, "orbital_rate", "momentum", "verdict"])
    for b in branches:
        for p in b.points:
            w.writerow([b.label, repr(float(p.value)), *[repr(float(v)) for v in p.x], repr(float(p.orbital_rate)),
                        repr(float(p.momentum)), p.verdict])
    write_atomic(Path(path), f.getvalue())
