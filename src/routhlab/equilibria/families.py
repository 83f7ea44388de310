"""Continuous families of relative equilibria: detection, pseudo-arclength tracing, branch points.

A solution u* of F(u) = 0 whose Jacobian has a one-dimensional kernel lies on a family when
the kernel direction extends to a curve of solutions (a constrained solve a small step along
it converges). The family is traced by predictor–corrector continuation; the indicator
ι = σ_{n−1}/σ_1 of the scaled Jacobian vanishes where two families cross (a branch point,
kernel of dimension 2) and is minimised there by golden-section search. Traced loops are
split at branch points into arcs, one family each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .solve import newton, wrap

__all__ = ["Trace", "is_family_point", "trace", "split"]

STEP = 0.05


def _svd(system, u):
    _, J = system.scaled(u)
    _, sv, Vt = np.linalg.svd(J)
    return sv, Vt


def tangent(system, u, previous=None):
    """Unit kernel direction of the scaled Jacobian at u (continuing ``previous``)."""
    sv, Vt = _svd(system, u)
    t = Vt[-1]
    if previous is not None:
        if len(sv) >= 2 and sv[-2] < 1e-3 * sv[0]:
            # near a crossing the kernel is two-dimensional: go straight on
            Q = Vt[-2:]
            t = Q.T @ (Q @ previous)
            t /= np.linalg.norm(t)
        if t @ previous < 0:
            t = -t
    return t


def indicator(system, u) -> float:
    sv, _ = _svd(system, u)
    return float(sv[-2] / sv[0]) if len(sv) >= 2 else 1.0


def is_family_point(system, u, t=None, delta: float = 1e-3) -> bool:
    """Whether the kernel direction at u extends to a curve of solutions."""
    cs = system.col_scale(u)
    v = u / cs
    if t is None:
        t = tangent(system, u)
    for sgn in (1.0, -1.0):
        vp = v + sgn * delta * t
        res = newton(system, vp * cs, constraint=(t, float(t @ vp)), maxit=30)
        if not (res.converged and np.linalg.norm(res.u / cs - vp) < 0.1 * delta):
            return False
    return True


@dataclass(frozen=True)
class Trace:
    """A traced curve of equilibria: points u (k×n, unwrapped), closed loop or open."""

    points: np.ndarray
    closed: bool
    indicators: np.ndarray
    branch_index: tuple
    message: str


def _wrapped_dist(system, a, b):
    d = np.array(a, float) - np.array(b, float)
    idx = system.angle_index
    d[idx] = wrap(d[idx])
    return float(np.linalg.norm(d / system.col_scale(a)))


def trace(system, u0, step: float = STEP, max_steps: int = 4000) -> Trace:
    """Pseudo-arclength continuation of the family through u0, both ways until it closes."""
    cs = system.col_scale(u0)
    t0 = tangent(system, u0)
    branches = []
    closed = False
    message = "closed loop"
    for sgn in (1.0, -1.0):
        pts = [np.array(u0, float)]
        t = sgn * t0
        h = step
        while len(pts) < max_steps:
            v = pts[-1] / cs
            vp = v + h * t
            res = newton(system, vp * cs, constraint=(t, float(t @ vp)), maxit=30)
            if not res.converged or np.linalg.norm(res.u / cs - v) > 2.5 * h:
                h *= 0.5
                if h < 1e-6:
                    message = f"family ends (continuation failed: {res.message or 'no solution'})"
                    break
                continue
            pts.append(res.u)
            t = tangent(system, res.u, t)
            h = min(step, 1.5 * h)
            if len(pts) > 4 and _wrapped_dist(system, res.u, u0) < 0.75 * step:
                closed = True
                break
        branches.append(pts)
        if closed:
            break
    if closed:
        pts = branches[0][:-1]
    else:
        message = message if len(branches[0]) < max_steps else "stopped after max_steps"
        pts = branches[1][:0:-1] + branches[0]
    P = np.array(pts)
    ind = np.array([indicator(system, u) for u in P])
    bidx = []
    k = len(P)
    rng = range(k) if closed else range(1, k - 1)
    for i in rng:
        a, b = ind[(i - 1) % k], ind[(i + 1) % k]
        if ind[i] <= a and ind[i] <= b and ind[i] < 0.05 * np.median(ind):
            bidx.append(i)
    refined = list(P)
    keep = []
    for i in bidx:
        u, val = _refine_branch(system, P, i, closed, cs)
        if val < 1e-6:
            refined[i] = u
            keep.append(i)
    return Trace(np.array(refined), closed, ind, tuple(keep), message)


def _refine_branch(system, P, i, closed, cs):
    """Golden-section search for the minimum of the indicator near P[i] along the curve."""
    k = len(P)
    a, c = P[(i - 1) % k].copy(), P[(i + 1) % k].copy()
    b = P[i]
    # unwrap neighbours onto b
    for q in (a, c):
        q[system.angle_index] = b[system.angle_index] + wrap(q[system.angle_index] - b[system.angle_index])

    def point(s):
        g = b + s * (c - b) if s >= 0 else b + (-s) * (a - b)
        t = (c - a) / cs
        t /= np.linalg.norm(t)
        res = newton(system, g, constraint=(t, float(t @ (g / cs))), maxit=30)
        return res.u if res.converged else g

    def f(s):
        return indicator(system, point(s))

    lo, hi = -1.0, 1.0
    gr = (math.sqrt(5) - 1) / 2
    x1, x2 = hi - gr * (hi - lo), lo + gr * (hi - lo)
    f1, f2 = f(x1), f(x2)
    for _ in range(60):
        if f1 < f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - gr * (hi - lo)
            f1 = f(x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + gr * (hi - lo)
            f2 = f(x2)
        if hi - lo < 1e-12:
            break
    s = 0.5 * (lo + hi)
    u = point(s)
    return u, indicator(system, u)


def split(tr: Trace, angle_index) -> list[tuple[np.ndarray, tuple]]:
    """Arcs of a trace between branch points: list of (points with continuous angles,
    (start_is_branch, end_is_branch))."""
    return [(_unwrap(P, angle_index), ends) for P, ends in _split(tr)]


def _unwrap(P, idx):
    P = np.array(P, float)
    if len(idx):
        P[:, idx] = np.unwrap(P[:, idx], axis=0)
    return P


def _split(tr: Trace):
    P = tr.points
    b = list(tr.branch_index)
    if not b:
        return [(P, (False, False))]
    arcs = []
    if tr.closed:
        k = len(P)
        for j in range(len(b)):
            i0, i1 = b[j], b[(j + 1) % len(b)]
            idx = list(range(i0, i1 + 1)) if i1 > i0 else list(range(i0, k)) + list(range(0, i1 + 1))
            arcs.append((P[idx], (True, True)))
        return arcs
    edges = [0] + b + [len(P) - 1]
    for j in range(len(edges) - 1):
        i0, i1 = edges[j], edges[j + 1]
        if i1 - i0 >= 1:
            arcs.append((P[i0:i1 + 1], (i0 in b, i1 in b)))
    return arcs
