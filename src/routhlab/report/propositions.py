"""The paper's propositions checked by the library: Props. 2–6 (the verdicts of x1…x5 for the
printed metric, the physical metric and a hinge-mass regularisation) and Props. 7–8 (the normal
forms at the degenerate x1, x3) — derived here, with only the paper's claims typed in
(:mod:`routhlab.paper`).
"""

from __future__ import annotations

import math

import numpy as np

from ..equilibria import relative_equilibria
from ..mechanics import mechanics
from ..model.builders import hinged_pair
from ..normalform.stability import nonlinear_stability
from ..paper import EPS, EQUILIBRIUM_CLAIMS, NORMAL_FORM_CLAIMS, NORMAL_FORM_POSITIONS

__all__ = ["paper_comparison", "props_7_8", "hinge_mass_limit"]


def _category(verdict: str) -> str:
    return {"nonlinearly stable": "stable", "stable modulo family": "stable", "spectrally stable": "stable (linear)",
            "unstable": "unstable", "degenerate": "degenerate", "singular chart": "undefined"}[verdict]


def paper_comparison(radius: float = 1.0, length: float = EPS, hinge_mass: float = 0.1, alpha: float = math.pi / 6):
    """Propositions 2–6 against routhlab's verdicts for the paper's metric, the physical metric
    (with the locked rigid model where the chart is singular) and a hinge-mass regularisation.

    Returns a list of dicts, one per family label x1…x5, each with the paper's claim and
    reason, routhlab's verdict, reason and spectrum per model, and ``agreement`` per model:
    ``agree``, ``agree (other reason)``, ``disagree`` or ``undefined``, with ``why``.
    Every entry is computed here; nothing is typed in except the paper's claims.
    """
    models = {
        "paper": hinged_pair(length=length, metric="paper"),
        "lagrangian": hinged_pair(length=length),
        "hinge_mass": hinged_pair(length=length, hinge_mass=hinge_mass),
    }
    found = {}
    for key, m in models.items():
        eqs = relative_equilibria(m, radius=radius, lock="hinge", samples=1)
        found[key] = {}
        for e in eqs.isolated:
            found[key].setdefault(e.family, e)
        for f in eqs.families:
            found[key][f.label] = f.at(alpha=alpha)
    rows = []
    for label, (prop, claim, claim_reason) in EQUILIBRIUM_CLAIMS.items():
        row = {"equilibrium": label, "proposition": prop, "paper_claim": claim, "paper_reason": claim_reason}
        for key in models:
            e = found[key].get(label)
            if e is None:
                row[key] = {"verdict": "absent", "reason": f"no equilibrium {label} in this model at radius {radius}",
                            "agreement": "undefined", "why": "the family does not exist for this model"}
                continue
            rec = {"x": [float(v) for v in e.x], "verdict": e.verdict, "reason": e.reason,
                   "hessian_eigenvalues": [float(v) for v in e.hessian_eigenvalues],
                   "spectrum": [[float(s.real), float(s.imag)] for s in e.spectrum if np.isfinite(s)]}
            cat = _category(e.verdict)
            want = "degenerate" if claim.startswith("degenerate") else claim
            if cat == "undefined":
                rec["agreement"] = "undefined"
                rec["why"] = "the paper's chart is singular here (massless links collinear)"
                if e.locked is not None:
                    rec["locked"] = {"verdict": e.locked.verdict, "reason": e.locked.reason,
                                     "spectrum": [[float(s.real), float(s.imag)] for s in e.locked.spectrum]}
                    rec["why"] += f"; the locked rigid model is {e.locked.verdict}"
            elif cat == want or (want == "stable" and cat.startswith("stable")):
                if want == "unstable" and e.stability.morse_index > 0:
                    fin = [s for s in e.spectrum if np.isfinite(s)]
                    top = max(fin, key=lambda s: s.real)
                    rec["agreement"] = "agree (other reason)"
                    rec["why"] = (f"unstable through a real pair s = ±{top.real:.4g} of the gyroscopic linearisation; "
                                  f"a negative eigenvalue of K alone (Prop. 1) would not prove it")
                else:
                    rec["agreement"] = "agree"
                    rec["why"] = e.reason
            else:
                rec["agreement"] = "disagree"
                rec["why"] = e.reason
            row[key] = rec
        rows.append(row)
    return rows


def _momentum(model, x):
    """p = ω g_νν at the equilibrium x, ω² = 2 ∂V/∂r / ∂g_νν/∂r (the radial eq. 8)."""
    mech = mechanics(model)
    q = np.array([x[0], 0.0, *x[1:]])
    dV = mech.potential_gradient(q)
    dM = mech.inertia_derivatives(q)
    gr = np.array([dV[0]] + list(dV[2:]))
    gg = dM[:, 1, 1]
    w2 = 2 * float(gr @ gg) / float(gg @ gg)
    return math.sqrt(w2) * mech.inertia(q)[1, 1]


def props_7_8(radius: float = 1.0, length: float = EPS, order: int = 4) -> list[dict]:
    """Rows for x₁ and x₃ (paper metric): claim, derived verdict, what is proved, evidence."""
    model = hinged_pair(length=length, metric="paper")
    rows = []
    for label in ("x1", "x3"):
        x = np.array([radius, *NORMAL_FORM_POSITIONS[label]])
        p = _momentum(model, x)
        ns = nonlinear_stability(model, x, p, order)
        nf = ns.normal_form
        agree = ns.verdict.startswith("unstable")
        rows.append({
            "label": label, "x": x.tolist(), "momentum": p, "claim": NORMAL_FORM_CLAIMS[label],
            "verdict": ns.verdict, "proved": ns.proved, "reason": ns.reason,
            "kinds": list(nf.kinds), "frequencies": nf.frequencies.tolist(),
            "degree_of_resonance": nf.degree_of_resonance(),
            "centre_leading_form": ns.centre.format() if ns.centre else "",
            "centre_kind": ns.centre.kind if ns.centre else "",
            "corollary1": [c.statement for c in ns.corollary1],
            "corollary1_holds": any(c.hypothesis_holds for c in ns.corollary1),
            "agreement": ("agree (conclusion), disagree (proof)" if agree else "disagree"),
            "result": ns,
        })
    return rows


def hinge_mass_limit(masses=(0.1, 0.01, 1e-3, 1e-4), radius: float = 1.0, length: float = EPS,
                     order: int = 4) -> list[dict]:
    """x₁, x₃ of the physical hinged pair with a hinge mass m_h → 0: verdicts and frequencies."""
    rows = []
    for mh in masses:
        model = hinged_pair(length=length, hinge_mass=mh)
        eqs = relative_equilibria(model, radius=radius)
        for label in ("x1", "x3"):
            e = [q for q in eqs if q.family == label][0]
            ns = nonlinear_stability(model, e.x, e.momentum, order)
            rows.append({"hinge_mass": mh, "label": label, "verdict": ns.verdict, "proved": ns.proved,
                         "frequencies": ns.normal_form.frequencies.tolist(),
                         "shape_frequency": float(np.min(ns.normal_form.frequencies)),
                         "linear_verdict": e.verdict})
    return rows
