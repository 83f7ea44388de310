"""What Sanyal, Bloch & McClamroch (2004) printed and how its example is named — the one place
that holds paper-specific knowledge.

Data and pure functions only (no other routhlab module is imported), so every layer may read it:
the labels x1…x5 of the hinged pair's equilibria and the rule that assigns them, the default
equilibrium of the examples (x2), the paper's parameter point (ε = l/R = 0.005), the closed forms of
its five families (eqs. 59–63, 77–81), the claims of Propositions 2–8 and the four §7 simulations.
The computations that check these claims live in :mod:`routhlab.report.propositions`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["EPS", "LABELS", "DEFAULT_EQUILIBRIUM", "PAPER_POINT", "PAPER_RATES", "SECTION7_CASES", "SECTION7_DURATIONS", "SECTION7_AXES", "MISCITATIONS",
           "EQUILIBRIUM_CLAIMS", "NORMAL_FORM_CLAIMS", "NORMAL_FORM_POSITIONS", "uses_paper_labels", "paper_label",
           "family_closed_forms"]

#: the paper's ratio ε = l/R of link length to orbit radius.
EPS = 0.005
#: the labels of the paper's relative equilibria, in the paper's order (atlases store one slot each).
LABELS = ("x1", "x2", "x3", "x4", "x5")
#: the equilibrium the examples, ensembles and CLI perturb unless told otherwise (the taut straight pair).
DEFAULT_EQUILIBRIUM = "x2"
#: the paper's parameter point in builder keywords (equal masses, no hinge mass, spring or link mass).
PAPER_POINT = {"length": EPS, "hinge_mass": 0.0, "hinge_stiffness": 0.0, "link_mass": 0.0, "mass[1]": 1.0,
               "length[1]": EPS, "radius": 1.0, "mu": 1.0}
#: §7's scaled equilibrium rates as printed (ν' at ρ = 1, ε = 0.005).
PAPER_RATES = {"x2": 1.0000375, "x4": 0.9935352, "x1": 0.9925466, "x3": 1.00754715}
#: The four simulations of the paper's §7 (nondimensional, ε = 0.005): x₀, x'₀, ν'₀.
SECTION7_CASES = {
    "x2": ([1.0, 0.0, math.pi], [0.0, 0.01, -0.01], 1.0000375),
    "x4": ([1.0, math.pi / 6, math.pi / 6], [0.0, 0.01, -0.01], 0.9935352),
    "x1": ([1.0, 0.01, -0.005], [0.0, 0.0, 0.0], 0.9925466),
    "x3": ([1.0, math.pi + 0.01, math.pi - 0.005], [0.0, 0.0, 0.0], 1.00754715),
}
#: §7 as printed: the duration its text gives for each simulation (τ, 2π per orbit) and the time axis of
#: its figures (the last tick label of figures 5–12 in the extracted text: 4, 1.5, 1.8, 1.8).
SECTION7_DURATIONS = {
    "x2": {"text": "less than half an orbit", "text_tau": math.pi, "figures": (5, 6), "axis_tau": 4.0},
    "x4": {"text": "the short duration of time (0.5 units)", "text_tau": 0.5, "figures": (7, 8), "axis_tau": 1.5},
    "x1": {"text": "the simulation time (1 unit)", "text_tau": 1.0, "figures": (9, 10), "axis_tau": 1.8},
    "x3": {"text": "the simulation time (1 unit)", "text_tau": 1.0, "figures": (11, 12), "axis_tau": 1.8},
}
#: The y axes of figures 5–12 as printed: first and last tick label of each panel, as strings (their
#: decimals say how they were rounded). Figure 11's ν′ panel is missing from the extracted text.
SECTION7_AXES = {
    (5, "rho"): ("0.9998", "1"), (5, "nu_dot"): ("0.9999", "1.0001"),
    (6, "alpha"): ("-0.01", "0.01"), (6, "beta"): ("3.13", "3.155"),
    (7, "rho"): ("1", "1.0001"), (7, "nu_dot"): ("0.9935", "0.9936"),
    (8, "alpha"): ("0.52", "0.55"), (8, "beta"): ("0.505", "0.53"),
    (9, "rho"): ("0.9999", "1.0001"), (9, "nu_dot"): ("0.9925", "0.9926"),
    (10, "alpha"): ("0.01", "0.0101"), (10, "beta"): ("-5.08e-3", "-4.98e-3"),
    (11, "rho"): ("0.9999", "1.0001"),
    (12, "alpha"): ("-3.1316", "-3.1315"), (12, "beta"): ("3.1365", "3.1366"),
}
#: Cross-references the paper gets wrong (where, as printed, what the statement it leans on is).
MISCITATIONS = (
    ("§3.4.3, before Corollary 1 and in its proof", "Proposition 2",
     "Theorem 1 (growth of an action variable ⇒ growth of the state); Proposition 2 is about x₁'s manifolds"),
    ("proof of Proposition 7 (x₁)", "as mentioned in Proposition 4", "Proposition 2 (x₁); Proposition 4 is about x₃"),
    ("proof of Proposition 8 (x₃)", "according to Proposition 6", "Proposition 4 (x₃); Proposition 6 is about x₅"),
    ("proof of Proposition 8 (x₃)", "{I₂, Z⁽⁴⁾} evaluated on L_b", "{I₃, Z⁽⁴⁾}, the bracket computed just before"),
    ("§7, the x₁ simulation", "according to Proposition 8", "Proposition 7 (x₁); Proposition 8 is about x₃"),
    ("§7, the x₃ simulation", "according to Proposition 9", "Proposition 8 (x₃); there is no Proposition 9"),
)
#: What Propositions 2–6 (and 7–8) claim about x1…x5, with the reason the paper gives.
EQUILIBRIUM_CLAIMS = {
    "x1": ("Prop. 2 / Prop. 7", "degenerate (no unstable manifold); nonlinearly (weakly) unstable by the normal form",
           "K positive semi-definite, Prop. 1 inconclusive"),
    "x2": ("Prop. 3", "stable", "K positive definite (Prop. 1)"),
    "x3": ("Prop. 4 / Prop. 8", "degenerate (no unstable manifold); nonlinearly (weakly) unstable by the normal form",
           "K positive semi-definite, Prop. 1 inconclusive"),
    "x4": ("Prop. 5", "unstable", "K has a negative eigenvalue (Prop. 1)"),
    "x5": ("Prop. 6", "unstable", "K has a negative eigenvalue (Prop. 1)"),
}
#: Propositions 7–8 on the degenerate equilibria, as printed.
NORMAL_FORM_CLAIMS = {
    "x1": "Prop. 7: nonlinearly (weakly) unstable — by Corollary 1, {I₂, Z⁽⁴⁾} > 0 on L_a",
    "x3": "Prop. 8: nonlinearly (weakly) unstable — by Corollary 1, {I₃, Z⁽⁴⁾} > 0 on L_b",
}
#: (α, β) of x1 and x3 (exact by symmetry).
NORMAL_FORM_POSITIONS = {"x1": (0.0, 0.0), "x3": (math.pi, -math.pi)}


def uses_paper_labels(coordinates) -> bool:
    """Whether equilibria of a model with these reduced coordinates are named x1…x5: the paper's
    chart (r, α, β) — two link angles measured from the radial direction (any hinged pair, with or
    without hinge mass, springs or massive links), optionally followed by a momentum wheel's angle."""
    c = tuple(coordinates)
    return c[:3] == ("r", "alpha", "beta") and c[3:] in ((), ("wheel",))


def _wrap(a: float) -> float:
    return float((a + math.pi) % (2 * math.pi) - math.pi)


def paper_label(model, x, tangent, k) -> str:
    """x1 (α=β=0), x2 (α=0, β=π), x2b (α=π, β=0: the mirror of x2, a distinct point of the chart;
    physically the same configuration with the links swapped when they are equal), x3 (α=β=π),
    x4 (family α=β, or an isolated point on that line), x5 (β = −α); E…/F… for anything else."""
    if tangent is None:
        a, b = _wrap(float(x[1])), _wrap(float(x[2]))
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
        if abs(_wrap(a - b)) < 1e-6:      # isolated members of the α = β / α = −β lines (e.g. with
            return "x4"                   # a hinge mass, which breaks the families into points)
        if abs(_wrap(a + b)) < 1e-6:
            return "x5"
        return f"E{k + 1}"
    full = np.asarray(tangent, float)
    t = full[1:3]
    if np.linalg.norm(t) <= 1e-9 * np.linalg.norm(full):   # a family along a wheel's angle only: the point's name
        return paper_label(model, x, None, k)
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
        raise ValueError(f"family_closed_forms(label): unknown label {label!r}; expected one of "
                         f"{LABELS + ('x2b',)}")
    return w2, w2 * g**2
