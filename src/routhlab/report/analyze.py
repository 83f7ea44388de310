"""``routhlab analyze MODEL``: the paper's study in general form for any model — summary, closed
forms, every relative equilibrium with its verdict, normal forms where degenerate, and a
simulation near each stable one."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..equilibria import relative_equilibria
from ..integrators import simulate
from ..mechanics.core import mechanics
from ..model.core import Model
from .sanyal2004 import _fig, _write

__all__ = ["analyze"]


def analyze(model: Model, out: str | Path, radius: float = 1.0, orbits: float = 2.0, perturbation: float = 1e-3,
            progress=None, normal_form_order: int = 4) -> dict:
    """Analyse ``model`` at orbit radius ``radius`` into ``out`` (report.md, analysis.json, figures).

    Each equilibrium whose verdict is stable (nonlinearly, modulo family or spectrally) is
    simulated for ``orbits`` orbits from a perturbation of its shape rates by ``perturbation``
    (composition6, 64 steps per orbit), and the deviation and energy error are reported. Each
    degenerate one gets its normal form, centre potential and nonlinear verdict (order
    ``normal_form_order``).
    """
    from ..extras import pyplot
    plt = pyplot("routhlab analyze (its figures)")

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda msg: None)
    say("equilibria")
    mech = mechanics(model)
    eqs = relative_equilibria(model, radius=radius, samples=2)
    say("closed forms")
    forms = {k: str(v) for k, v in mech.symbolic.closed_forms(simplify=model.n <= 3).items()}
    rows, figs, sims = [], {}, {}
    for e in eqs:
        rows.append({**e.to_dict(), "hessian": None})
    stable = [e for e in eqs if e.verdict in ("nonlinearly stable", "stable modulo family", "spectrally stable")]
    for k, e in enumerate(stable):
        say(f"simulation {k + 1}/{len(stable)}")
        w = e.orbital_rate
        T_orbit = 2 * math.pi / abs(w)
        xd0 = np.zeros(model.n)
        xd0[1:] = perturbation * w
        steps = max(1, int(round(64 * orbits)))
        dt = orbits * T_orbit / steps
        tr = simulate(model, e.x, xd0, momentum=e.momentum, t_end=steps * dt, dt=dt, method="composition6")
        dev = float(np.abs(tr.x - e.x).max()) if tr.ok else float("nan")
        sims[f"{e.family}#{k}"] = {"x": e.x.tolist(), "verdict": e.verdict, "status": tr.status,
                                   "max_deviation": dev,
                                   "max_rel_energy_error": float(np.abs(tr.energy - tr.energy[0]).max()
                                                                 / abs(tr.energy[0]))}
        fig, ax = plt.subplots(1, 1, figsize=(8, 3))
        for i, c in enumerate(model.coordinates[1:], start=1):
            ax.plot(tr.time / T_orbit, tr.x[:, i] - e.x[i], label=c)
        ax.set_xlabel("orbits")
        ax.set_ylabel("deviation")
        ax.legend(fontsize=7)
        ax.set_title(f"{e.family}: {e.verdict}")
        fig.tight_layout()
        figs[f"sim_{k}"] = _fig(fig)
        plt.close(fig)
    say("normal forms")
    from ..normalform import NormalFormError
    from ..normalform.stability import nonlinear_stability
    nforms = {}
    for e in eqs:
        if e.verdict != "degenerate" or e.family in nforms:
            continue
        try:
            nforms[e.family] = nonlinear_stability(model, e.x, e.momentum, normal_form_order).to_dict()
        except (NormalFormError, ValueError) as exc:
            nforms[e.family] = {"verdict": "not computed", "reason": str(exc)}
    doc = {"model": model.to_data(), "parameters": dict(model.parameters), "radius": radius,
           "message": eqs.message, "equilibria": rows, "normal_forms": nforms,
           "families": [{"label": f.label, "ends": [list(map(float, x)) for x in f.ends], "points": len(f.points)}
                        for f in eqs.families],
           "simulations": sims, "closed_forms": forms}
    _write(out / "analysis.json", json.dumps(doc, indent=1, default=str))
    lines = [f"# routhlab analysis of {model.name}", "",
             f"Coordinates x = ({', '.join(model.coordinates)}); μ = {model.mu:g}; radius {radius:g}.", "",
             f"{eqs.message}.", "", "| family | x | ω | verdict | reason |", "|---|---|---|---|---|"]
    for e in eqs:
        lines.append(f"| {e.family} | {', '.join(f'{v:.6g}' for v in e.x)} | {e.orbital_rate:.10g} | {e.verdict} | "
                     f"{e.reason.replace('|', '/')} |")
    if nforms:
        lines += ["", f"## Normal forms at the degenerate equilibria (order {normal_form_order})", "",
                  "| family | kinds | frequencies | d_r | V_p on the centre directions | verdict |", "|---|---|---|---|---|---|"]
        for lab, d in nforms.items():
            cp = d.get("centre_potential") or {}
            lines.append(f"| {lab} | {', '.join(d.get('kinds', []))} | "
                         f"{', '.join(f'{w:.6g}' for w in d.get('frequencies', []))} | {d.get('degree_of_resonance', '')} | "
                         f"{cp.get('leading_form', '')} ({cp.get('kind', '')}) | {d['verdict']}"
                         f"{' (proved)' if d.get('proved') else ''}: {d['reason'].replace('|', '/')} |")
    lines += ["", "## Simulations near the stable equilibria", ""]
    for name, s in sims.items():
        lines.append(f"- {name}: {json.dumps(s)}")
    for name, b64 in figs.items():
        import base64

        _write(out / f"{name}.png", base64.b64decode(b64))
        lines.append(f"![{name}]({name}.png)")
    _write(out / "report.md", "\n".join(lines) + "\n")
    return doc
