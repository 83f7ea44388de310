"""The paper's example (§5–6): labels x1…x5, closed forms of the five families, and the
comparison of Propositions 2–6 with routhlab's verdicts."""

from __future__ import annotations

import math

import numpy as np

from .solve import wrap

__all__ = ["paper_label", "family_closed_forms", "PAPER_CLAIMS"]


def paper_label(model, x, tangent, k) -> str:
    """x1 (α=β=0), x2 (α=0, β=π; x2b for α=π, β=0 when the links differ), x3 (α=β=π),
    x4 (family α=β), x5 (family β=2π−α); E…/F… for anything else (springs, unequal links)."""
    if tangent is None:
        a, b = float(wrap(x[1])), float(wrap(x[2]))
        z = lambda v: abs(v) < 1e-6  # noqa: E731
        pi = lambda v: abs(abs(v) - math.pi) < 1e-6  # noqa: E731
        if z(a) and z(b):
            return "x1"
        if z(a) and pi(b):
            return "x2"
        if pi(a) and z(b):
            return "x2b"
        if pi(a) and pi(b):
            return "x3"
        return f"E{k + 1}"
    t = np.asarray(tangent, float)[1:3]
    t = t / np.linalg.norm(t)
    if abs(t[0] - t[1]) < 1e-3:
        return "x4"
    if abs(t[0] + t[1]) < 1e-3:
        return "x5"
    return f"F{k + 1}"


def family_closed_forms(label: str, r: float, l: float, m: float = 1.0, mu: float = 1.0, alpha: float = 0.0):
    """(ω², p²) of the paper's families at hinge radius r (eqs. 59–63 and 77–81), equal tip
    masses m, massless links of length l, no hinge mass or spring."""
    if label == "x1":
        w2 = mu / (r + l) ** 3
        g = 2 * m * (r + l) ** 2
    elif label in ("x2", "x2b"):
        w2 = mu / (2 * r) * (1 / (r + l) ** 2 + 1 / (r - l) ** 2)
        g = 2 * m * (r**2 + l**2)
    elif label == "x3":
        w2 = mu / (r - l) ** 3
        g = 2 * m * (r - l) ** 2
    elif label in ("x4", "x5"):
        d2 = r**2 + l**2 + 2 * r * l * math.cos(alpha)
        w2 = mu / d2**1.5
        g = 2 * m * d2
    else:
        raise ValueError(f"family_closed_forms: unknown label {label!r}")
    return w2, w2 * g**2


#: What Propositions 2–6 (and 7–8) of the paper claim, with the reason the paper gives.
PAPER_CLAIMS = {
    "x1": ("Prop. 2 / Prop. 7", "degenerate (no unstable manifold); nonlinearly (weakly) unstable by the normal form",
           "K positive semi-definite, Prop. 1 inconclusive"),
    "x2": ("Prop. 3", "stable", "K positive definite (Prop. 1)"),
    "x3": ("Prop. 4 / Prop. 8", "degenerate (no unstable manifold); nonlinearly (weakly) unstable by the normal form",
           "K positive semi-definite, Prop. 1 inconclusive"),
    "x4": ("Prop. 5", "unstable", "K has a negative eigenvalue (Prop. 1)"),
    "x5": ("Prop. 6", "unstable", "K has a negative eigenvalue (Prop. 1)"),
}
