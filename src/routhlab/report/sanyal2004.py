"""``routhlab reproduce sanyal2004``: the paper's results re-derived, side by side with what the
paper printed, with errata produced by the analysis itself.

Every number in the report is computed here from the library; the only typed-in values are
the paper's own printed formulas and numbers (cited by equation), which are what is checked.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..equilibria import relative_equilibria
from ..integrators import simulate
from ..mechanics.core import mechanics
from ..model.builders import hinged_pair
from ..paper import EPS, PAPER_RATES, SECTION7_CASES, family_closed_forms
from ..paper import NORMAL_FORM_POSITIONS as POSITIONS_NF
from .propositions import hinge_mass_limit, paper_comparison, props_7_8

__all__ = ["reproduce", "errata", "Erratum", "PAPER_RATES"]



@dataclass(frozen=True)
class Erratum:
    """One checked statement of the paper: what it says, what routhlab finds, the evidence
    (numbers computed on the spot) and whether they agree."""

    key: str
    where: str
    paper: str
    routhlab: str
    evidence: dict
    agrees: bool

    def __post_init__(self):
        # one type in errata.json: a numpy bool would be written as 0.0/1.0
        object.__setattr__(self, "agrees", bool(self.agrees))


def _printed_49(r, a, b, m=1.0, l=EPS):
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    return np.array([[2 * m, m * l * (sa - sb), -m * l * sa, -m * l * sb],
                     [m * l * (sa - sb), 2 * m * (r * r + l * l + l * r * ca + l * r * cb), -m * l * (l + r * ca),
                      m * l * (l + r * cb)],
                     [-m * l * sa, -m * l * (l + r * ca), 2 * m * l * l, 0],
                     [-m * l * sb, m * l * (l + r * cb), 0, 2 * m * l * l]])


def _printed_66(r, a, b, m=1.0, l=EPS):
    """The reduced metric h as printed in (66), f = 2(r² + l² + lr cos α + lr cos β)."""
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    f = 2 * (r * r + l * l + l * r * ca + l * r * cb)
    hra = m * l * (-sa + l * (l + r * ca) * (sa - sb) / f)
    hrb = -m * l * (sb + l * (l + r * cb) * (sa - sb) / f)
    hab = m * l * l * (l + r * ca) * (l + r * cb) / f
    return np.array([[m * (2 - l * l * (sa - sb) ** 2 / f), hra, hrb],
                     [hra, m * l * l * (2 - (l + r * ca) ** 2 / f), hab],
                     [hrb, hab, m * l * l * (2 - (l + r * cb) ** 2 / f)]])


def errata(length: float = EPS, metric_model=None, normal_forms=None, comparison=None) -> list[Erratum]:
    """The findings of docs/audit.md, each decided by a computation on the given hinged-pair length.
    ``metric_model`` (a hinged-pair model) replaces the physical model in the metric check
    (``metric_errata``), so that a model for which the printed metric is right yields entries that agree.
    ``normal_forms``, ``comparison``: the rows of ``props_7_8(length)`` and ``paper_comparison(length)``
    when the caller has them already."""
    out = metric_errata(length, metric_model)
    comparison = comparison if comparison is not None else paper_comparison(length=length)
    rows = {r_["equilibrium"]: r_ for r_ in comparison}
    x4 = rows["x4"]["lagrangian"]
    out.append(Erratum("prop1-gyroscopic", "Propositions 1, 5", "x₄ is unstable because K has a negative eigenvalue",
                       f"physical metric: {x4['verdict']} — {x4['why']}",
                       {"hessian_eigenvalues": x4.get("hessian_eigenvalues"), "spectrum": x4.get("spectrum")},
                       x4["verdict"] == "unstable"))
    out += manifold_errata(length)
    out.append(appendix_erratum(length))
    out.append(energy_48_erratum(length))
    out += normal_form_errata(length, rows=normal_forms)
    out += nonintegrability_errata(length)
    out += section7_errata(length)
    return out


def metric_errata(length: float = EPS, metric_model=None) -> list[Erratum]:
    """The six findings decided by the metric alone — (49), (64)/(66), (82), the collinear chart, Prop. 3's
    K_ββ and (68)'s B₂₁ — on the physical hinged pair of the given length, or on ``metric_model`` (a
    hinged-pair model) in its place."""
    out = []
    phys = metric_model if metric_model is not None else hinged_pair(length=length)
    lag = mechanics(phys)
    r, a, b = 1.1, 0.4, 2.1
    M = lag.inertia([r, 0.0, a, b])
    P49 = _printed_49(r, a, b, l=length)
    d = float(np.abs(M - P49).max())
    out.append(Erratum("inertia-factor-2", "eq. (49)", "g_αα = g_ββ = 2ml²",
                       f"Hessian of the kinetic energy (46): g_αα = {M[2, 2]:.6g} (ml² = {length**2:.6g})",
                       {"max |M − (49)|": d, "state": [r, a, b]}, d < 1e-12))
    h = lag.reduce(1.0).metric([r, a, b])
    H66 = _printed_66(r, a, b, l=length)
    hp = mechanics(hinged_pair(length=length, metric="paper")).reduce(1.0).metric([r, a, b])    # the printed metric's h
    d66 = float(np.abs(h - H66).max())
    d66p = float(np.abs(hp - H66).max())
    out.append(Erratum("factor-2-64-66", "eqs. (64), (66)", "the block matrix (64) and the reduced metric (66), "
                       "h_αα = ml²(2 − (l + r cos α)²/f), h_ββ = ml²(2 − (l + r cos β)²/f)",
                       f"(66) is the reduced metric of (49), to {d66p:.1e}, so it carries the factor 2 (as (64), whose "
                       f"entries are those of (49) reordered); the kinetic energy (46) gives h_αα = {h[1, 1]:.6g} where (66) prints "
                       f"{H66[1, 1]:.6g} (ml² = {length**2:.6g} more)",
                       {"max |h − (66)|": d66, "max |h(printed metric) − (66)|": d66p, "state": [r, a, b]},
                       d66 < 1e-12))
    # (82): the scaled M̄ (m = R = 1, l = ε, r = ρ); its entries in the α, β block and M̄₁₁ are legible in
    # the extracted text, the r–angle entries are not (an ε factor is lost), so they are not compared
    sa, sb, ca_, cb_ = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    fbar = 2 * (r * r + length**2 + length * r * ca_ + length * r * cb_)
    M82 = {(0, 0): 2 - length**2 * (sa - sb) ** 2 / fbar, (1, 1): length**2 * (2 - (length + r * ca_) ** 2 / fbar),
           (2, 2): length**2 * (2 - (length + r * cb_) ** 2 / fbar),
           (1, 2): length**2 * (length + r * ca_) * (length + r * cb_) / fbar}
    d82 = max(abs(h[k] - v) for k, v in M82.items())
    d82p = max(abs(hp[k] - v) for k, v in M82.items())
    out.append(Erratum("factor-2-82", "eq. (82)", "the scaled metric M̄ of the discrete Routh equations, "
                       "M̄₁₁ = 2 − ε²(sin α − sin β)²/f, M̄₂₂ = ε²(2 − (ε + ρ cos α)²/f), M̄₃₃ = ε²(2 − (ε + ρ cos β)²/f)",
                       f"(82) is the printed metric's h in scaled variables (to {d82p:.1e} on M̄₁₁, M̄₂₂, M̄₃₃, M̄₂₃), so "
                       f"the simulations of §7 carry the factor 2 too; the physical M̄₂₂ is {h[1, 1]:.6g} where (82) "
                       f"gives {M82[(1, 1)]:.6g} (the r–angle entries are illegible in the extracted text: not compared)",
                       {"max |h − (82)|": d82, "max |h(printed metric) − (82)|": d82p, "state (ρ, α, β)": [r, a, b]},
                       d82 < 1e-12))
    q2 = [1.0, 0.0, 0.0, math.pi]
    dirs = lag.singular_directions(q2)
    det = float(np.linalg.det(lag.inertia(q2)))
    out.append(Erratum("collinear-chart", "§5–6 (x₁, x₂, x₃, x₅)", "the chart (r, ν, α, β) is used at the collinear equilibria",
                       "det M = m⁴l⁴r² sin²(α+β) vanishes there: " + ("; ".join(x.text for x in dirs) or "regular"),
                       {"det M at x2": det, "null directions": [x.vector.tolist() for x in dirs]}, not dirs))
    red = lag.reduce(math.sqrt(4 * (1 + length**2) ** 3 / (1 * (1 - length**2) ** 2)))
    K = red.amended_potential_hessian([1.0, 0.0, math.pi])
    l = length
    kaa_printed = (1 + l * l) * l / (1 - l * l) ** 2 - l / (1 + l) ** 3
    out.append(Erratum("prop3-kbb", "Proposition 3", f"K_ββ = K_αα = {kaa_printed:.10g}",
                       f"K_αα = {K[1, 1]:.10g}, K_ββ = {K[2, 2]:.10g}",
                       {"K_αα": float(K[1, 1]), "K_ββ": float(K[2, 2]), "printed": kaa_printed},
                       abs(K[2, 2] - kaa_printed) < 1e-9 * abs(kaa_printed)))
    B = red.curvature([1.1, 0.4, 2.1])
    f = 2 * (1.21 + l * l + l * 1.1 * (math.cos(0.4) + math.cos(2.1)))
    b12 = (2 * l * l * (l - 1.1 * math.cos(0.4)) * (math.cos(0.4) - math.cos(2.1))
           - 2 * l * l * 1.1 * math.sin(0.4) * (math.sin(0.4) + math.sin(2.1))) / f**2
    out.append(Erratum("curvature-68", "eq. (68)", "B₂₁ printed equal to B₁₂",
                       f"B is antisymmetric: B₁₂ = {B[0, 1]:.6g}, B₂₁ = {B[1, 0]:.6g} (printed B₂₁ = {b12:.6g})",
                       {"B12": float(B[0, 1]), "B21": float(B[1, 0]), "printed B21": b12},
                       abs(B[1, 0] - b12) < 1e-9 * abs(b12)))
    return out


def manifold_errata(length: float = EPS) -> list[Erratum]:
    """Props. 2 and 4: "x₁ (x₃) has non-trivial stable and centre manifolds, but no unstable manifold". The
    linearisation of a Hamiltonian system has a spectrum symmetric under s → −s, so a stable direction
    (Re s < 0) comes with an unstable one; the spectrum computed at x₁, x₃ (printed metric, as the paper)
    decides it."""
    out = []
    eqs = relative_equilibria(hinged_pair(length=length, metric="paper"), radius=1.0, samples=1)
    for label, prop in (("x1", 2), ("x3", 4)):
        (e,) = eqs.by_family(label)
        fin = e.spectrum[np.isfinite(e.spectrum)]
        w = e.orbital_rate
        n_stable = int(np.sum(fin.real < -1e-8 * w))
        n_unstable = int(np.sum(fin.real > 1e-8 * w))
        n_centre = int(np.sum(np.abs(fin.real) <= 1e-8 * w))
        out.append(Erratum(
            f"prop{prop}-manifolds", f"Proposition {prop}",
            f"{label} has non-trivial stable and centre manifolds, but no unstable manifold",
            f"the spectrum at {label} has {n_stable} eigenvalue(s) with Re s < 0, {n_unstable} with Re s > 0 and "
            f"{n_centre} on the imaginary axis: " + ("no stable manifold — only a centre manifold (the spectrum of a "
                                                     "Hamiltonian linearisation is symmetric under s → −s)"
                                                     if n_stable == 0 else "a stable manifold exists"),
            {"spectrum": [[float(v.real), float(v.imag)] for v in fin], "stable": n_stable, "unstable": n_unstable,
             "centre": n_centre},
            n_stable > 0 and n_unstable == 0))
    return out


def appendix_erratum(length: float = EPS) -> Erratum:
    """The Appendix's 24 printed Christoffel symbols (84)–(87) (:mod:`routhlab.report.appendix`)
    against ``christoffel`` of the printed metric, at 4 states for l = ``length`` and 4 for l = 0.3
    (where the l-terms are not negligible), with their printed denominator f."""
    from . import appendix
    rng = np.random.default_rng(84)
    pts = [(l, 1.0 + 0.2 * rng.uniform(-1, 1), rng.uniform(-2.5, 2.5), rng.uniform(-2.5, 2.5))
           for l in (length, 0.3) for _ in range(4)]
    mechs = {(metric, l): mechanics(hinged_pair(length=l, metric=metric))
             for metric in ("paper", "lagrangian") for l in (length, 0.3)}
    diff, ratio112, fdet, phys112, fix112 = {}, [], 0.0, 0.0, 0.0
    for l, r, a, b in pts:
        q = np.array([r, 0.0, a, b])
        G = mechs["paper", l].christoffel(q)
        f = appendix.f_printed(r, a, b, l)
        fdet = max(fdet, abs(2 * np.linalg.det(mechs["paper", l].inertia(q)) / l**4 / f - 1))    # m = 1
        for (i, j, k), N in appendix.PRINTED.items():
            g = G[i - 1, j - 1, k - 1]
            diff[i, j, k] = max(diff.get((i, j, k), 0.0), abs(N(r, a, b, l) / f - g) / abs(g))
        ratio112.append(float(appendix.N112(r, a, b, l) / f / G[0, 0, 1]))
        fix112 = max(fix112, abs(appendix.gamma_1_12_correct(r, a, b, l) / f / G[0, 0, 1] - 1))
        phys112 = max(phys112, abs(mechs["lagrangian", l].christoffel(q)[0, 0, 1]))
    good = {k: v for k, v in diff.items() if v < 1e-9}
    bad = sorted(set(diff) - set(good))
    name = ", ".join(f"Γ{''.join('⁰¹²³⁴'[c] for c in (i,))}{''.join('₀₁₂₃₄'[c] for c in (j, k))}" for i, j, k in bad)
    return Erratum(
        "appendix-84", "Appendix, eqs. (84)–(87)",
        "the 24 non-zero Christoffel symbols of the hinged pair, each a numerator over the common f(r, α, β) = "
        "l²(10 + 3cos 2α + 2cos(α−β) + 3cos 2β − 2cos(α+β)) + 2lr(7(cos α + cos β) + cos(2α+β) + cos(α+2β)) "
        "+ r²(17 − cos 2(α+β)); Γ¹₁₂ = 2l[(4r + l cos α − r cos 2α + cos β(3l + r cos α)) sin α − (α↔β)]/f",
        f"{len(good)} of the {len(diff)} are the printed metric (49)'s symbols (to {max(good.values()):.1e} "
        f"relative; for {len(appendix.UNSURE)} of them the extracted text loses a sign or a bracket, and the "
        "reading kept is the one that agrees), and f = 2 det M₍₄₉₎/(m⁴l⁴) (to "
        f"{fdet:.1e}); {name or 'none'} {'is' if len(bad) == 1 else 'are'} "
        f"not: the printed Γ¹₁₂ (legible, no reading chosen) is {min(ratio112):.3g} … {max(ratio112):.3g} times the computed one over the "
        f"8 states (l = ε and 0.3){', of the opposite sign at each' if max(ratio112) < 0 else ''}; over the same f "
        "the correct numerator is −l[3l(sin 2α − sin 2β) + 2l sin(α−β) + 7r(sin α − sin β) + r(sin(2α+β) − "
        f"sin(α+2β))] (to {fix112:.1e}), and for the physical metric (46) Γ¹₁₂ = 0 (computed: ≤ {phys112:.1e})",
        {"max relative difference per symbol": {f"{i}{j}{k}": float(v) for (i, j, k), v in sorted(diff.items())},
         "printed/computed Γ¹₁₂": ratio112, "max |2 det M/(l⁴ f) − 1|": fdet, "max |Γ¹₁₂| physical": phys112,
         "max relative difference of the correct Γ¹₁₂": fix112,
         "states (l, r, α, β)": [list(p) for p in pts]},
        not bad)


def energy_48_erratum(length: float = EPS, orbits: float = 2.0) -> Erratum:
    """Eq. (48), E = T + V with T of (46), is the energy of the physical model; the printed metric (49) adds
    ½ml²(α̇² + β̇²) to T, so along the printed-metric dynamics (48) is not conserved. Both energies along a
    run of the printed-metric model from a perturbed x₄ (α = π/6)."""
    paper_model, lag_model = hinged_pair(length=length, metric="paper"), hinged_pair(length=length)
    eqs = relative_equilibria(paper_model, radius=1.0, samples=1)
    e = eqs.family("x4").at(alpha=math.pi / 6)
    x0 = np.array(e.x) + np.array([0.0, 0.01, -0.01])
    tr = simulate(paper_model, x0, [0.0, 0.0, 0.0], momentum=e.momentum, t_end=orbits * 2 * math.pi, dt=2 * math.pi / 256,
                  method="gauss8", save_every=8)
    q = np.column_stack([tr.x[:, 0], tr.nu, tr.x[:, 1:]])
    qd = np.column_stack([tr.xdot[:, 0], tr.nu_dot, tr.xdot[:, 1:]])
    e48 = np.array([mechanics(lag_model).energy(a, b) for a, b in zip(q, qd)])
    e49 = np.array([mechanics(paper_model).energy(a, b) for a, b in zip(q, qd)])
    d48 = float(np.abs(e48 - e48[0]).max() / abs(e48[0]))
    d49 = float(np.abs(e49 - e49[0]).max() / abs(e49[0]))
    return Erratum(
        "energy-48", "eq. (48)", "E = T + V (T of (46)) is the conserved energy of the system analysed",
        f"along the printed-metric dynamics (the one the paper simulates) E of (48) varies by {d48:.2e} of itself "
        f"in {orbits:g} orbits from a perturbed x₄, while T of (49) + V is conserved to {d49:.1e}: (48) is the "
        f"physical model's energy, not the printed-metric model's",
        {"relative variation of (48)": d48, "relative variation of (49)-energy": d49, "status": tr.status},
        d48 < 10 * d49)


def ftle_scan(model, rates, orbits: float = 200.0, steps_per_orbit: int = 64, segment_orbits: float = 5.0,
              offset: float = 1e-8, method: str = "gauss8") -> np.ndarray:
    """Finite-time Lyapunov exponents (per orbit) of the hinged pair from the straight configuration
    (r = 1, α = 0, β = π, ν̇ = 1.0000375) with shape rates (α̇, β̇) = (a, −0.7a) for each a in ``rates``:
    Benettin's method on the integrator's map — a twin offset by ``offset`` in α, renormalised every
    ``segment_orbits`` in (x, ẋ). Returns the exponent of each member (NaN where a run failed)."""
    from ..integrators.ensemble import simulate_ensemble
    rates = np.asarray(rates, float)
    K = len(rates)
    mech = mechanics(model)
    X = np.tile([1.0, 0.0, math.pi], (K, 1))
    XD = np.column_stack([np.zeros(K), rates, -0.7 * rates])
    p = np.array([mech.momentum(np.insert(X[k], 1, 0.0), np.insert(XD[k], 1, 1.0000375)) for k in range(K)])
    twin = X.copy()
    twin[:, 1] += offset
    XX, XXD, PP = np.concatenate([X, twin]), np.concatenate([XD, XD]), np.concatenate([p, p])
    orbit = 2 * math.pi
    segments = max(1, int(round(orbits / segment_orbits)))
    logsum, ok = np.zeros(K), np.ones(K, bool)
    for _ in range(segments):
        ens = simulate_ensemble(model, XX, XXD, momentum=PP, t_end=segment_orbits * orbit,
                                dt=orbit / steps_per_orbit, method=method)
        ok &= ens.ok[:K] & ens.ok[K:]
        XX = ens.x.copy()
        XXD = np.array([mech.reduce(PP[k]).velocity(XX[k], ens.y[k]) if ok[k % K] else np.zeros(3)
                        for k in range(2 * K)])
        g = np.linalg.norm(np.concatenate([XX[K:] - XX[:K], XXD[K:] - XXD[:K]], axis=1), axis=1)
        g = np.where(ok & (g > 0), g, offset)
        logsum += np.log(g / offset)
        XX[K:] = XX[:K] + (XX[K:] - XX[:K]) * (offset / g)[:, None]
        XXD[K:] = XXD[:K] + (XXD[K:] - XXD[:K]) * (offset / g)[:, None]
    return np.where(ok, logsum / (segments * segment_orbits), np.nan)


#: shape rates of the non-integrability scan: libration (≤ 1), the layer between (1.5, 2) and rotation (≥ 2.5)
FTLE_RATES = (0.01, 0.3, 1.0, 1.5, 2.0, 2.5, 3.0)


def nonintegrability_errata(length: float = EPS, orbits: float = 200.0) -> list[Erratum]:
    """§6.3.2 and the conclusion: "the system of two connected bodies is non-integrable", argued from the
    divergence of its normal forms. Decided by computation: (1) the printed-metric pair (the system the
    paper analyses) has positive Lyapunov exponents in the layer between libration and rotation of its
    links — evidence of chaos, so of no further analytic integral (evidence, not a proof) — at two step
    sizes, while librating and rotating motions' exponents fall like ln(t)/t; (2) the physical pair with
    massless links and hinge is two free Kepler particles while its links are slack: each tip's energy and
    angular momentum are four integrals in involution (4 degrees of freedom), conserved along its runs."""
    paper_model = hinged_pair(length=length, metric="paper")
    lam64 = ftle_scan(paper_model, FTLE_RATES, orbits=orbits)
    lam128 = ftle_scan(paper_model, FTLE_RATES, orbits=orbits, steps_per_orbit=128)
    lam_half = ftle_scan(paper_model, FTLE_RATES, orbits=orbits / 2)
    rows = [{"shape rate α̇ (β̇ = −0.7 α̇)": a, f"FTLE per orbit, {orbits:g} orbits": float(l1),
             "same, dt halved": float(l2), f"FTLE at {orbits / 2:g} orbits": float(l3)}
            for a, l1, l2, l3 in zip(FTLE_RATES, lam64, lam128, lam_half)]
    chaotic = [a for a, l1, l2 in zip(FTLE_RATES, lam64, lam128) if min(l1, l2) > 0.1]
    regular = [a for a, l1, l3 in zip(FTLE_RATES, lam64, lam_half) if l1 < 0.05 and l1 < l3]
    open_ = [a for a in FTLE_RATES if a not in chaotic and a not in regular]
    out = [Erratum(
        "nonintegrable-printed", "§6.3.2, conclusion", "the two connected bodies are non-integrable (argued from "
        "the divergence of the normal form, 'suggests')",
        f"a positive Lyapunov exponent where the links pass between libration and rotation: shape rates "
        f"{', '.join(f'{a:g}' for a in chaotic) or 'none'} give FTLE ≥ 0.1 per orbit over {orbits:g} orbits at two "
        f"step sizes (largest {np.nanmax(np.minimum(lam64, lam128)):.2f}); librating and rotating motions "
        f"({', '.join(f'{a:g}' for a in regular)}) have exponents below 0.05 that still fall with time"
        + (f" (not decided in {orbits:g} orbits: {', '.join(f'{a:g}' for a in open_)})" if open_ else "")
        + " — chaos, which no analytic integral beyond E and p allows (evidence, not a proof)",
        {"model": "printed metric (49), ε = l/R = " + f"{length:g}", "method": "gauss8, Benettin renormalisation "
         "every 5 orbits, offset 1e-8 in α", "rows": rows, "chaotic rates": chaotic, "regular rates": regular,
         "undecided rates": open_},
        bool(chaotic) and bool(regular))]
    # (2) the physical massless pair: four Kepler integrals along a run (§7 x3, bent and slack)
    import sympy as sp
    phys = hinged_pair(length=length)
    x0, xd0, nd = SECTION7_CASES["x3"]
    tr = simulate(phys, x0, xd0, nu_dot0=nd, t_end=1.0, dt=1 / 128, method="gauss8")
    S = mechanics(phys).symbolic
    Y = sp.Matrix([c for pos in S.positions for c in pos])
    f = sp.lambdify(list(S.x) + list(S.slot_symbols), [Y, Y.jacobian(sp.Matrix(S.x))], modules="numpy")
    P = list(phys.parameter_vector())
    mu = float(P[0])
    ints, seps = [], []
    for x, xd, nu_, nud in zip(tr.x, tr.xdot, tr.nu, tr.nu_dot):
        y, dy = f(*x, *P)
        y, dy = np.asarray(y, float).ravel(), np.asarray(dy, float)
        v = dy @ xd + nud * np.array([-y[1], y[0], -y[3], y[2]])      # in the orbit frame, inertial velocity
        seps.append(math.hypot(y[0] - y[2], y[1] - y[3]) / (2 * phys.extent))
        row = []
        for k in range(2):
            r_, w = y[2 * k:2 * k + 2], v[2 * k:2 * k + 2]
            row += [0.5 * w @ w - mu / np.linalg.norm(r_), r_[0] * w[1] - r_[1] * w[0]]
        ints.append(row)
    ints = np.array(ints)
    drift = float(np.max(np.abs(ints - ints[0]) / np.abs(ints[0])))
    out.append(Erratum(
        "integrable-physical", "§6.3.2, conclusion (physical metric)", "the two connected bodies are non-integrable",
        f"with massless links and hinge (the physical metric of (46)) the system is two free Kepler particles while "
        f"the links are slack: each tip's energy and angular momentum stay constant to {drift:.1e} (relative) along "
        f"the §7 x₃ run ({tr.status}, gauss8) — four integrals in involution for four degrees of freedom, so it is "
        "integrable on the slack set (the links go taut only at |y₁ − y₂| = 2l, the collinear chart); the "
        "non-integrable systems are the printed metric's and those with a hinge or link mass",
        {"run": f"§7 x3, t = 0…1, dt = 1/128, {tr.status}", "max relative change of E₁, L₁, E₂, L₂": drift,
         "max separation / 2l": float(max(seps))},
        drift > 1e-9))
    return out


def _axis_tolerance(label: str) -> float:
    """Half a unit of the last printed decimal of a tick label ("0.9935" → 5e-5; "-5.08e-3" → 5e-6)."""
    mant, _, exp = label.lower().partition("e")
    dec = len(mant.split(".")[1]) if "." in mant else 0
    return 0.5 * 10.0 ** (-dec + (int(exp) if exp else 0))


def section7_figures(length: float = EPS) -> list[dict]:
    """Figures 5–12 against the printed-metric dynamics from §7's initial conditions over the figures' own
    time axes (gauss8 at Δτ = 1e-2, converged: the paper's discrete Routh scheme is first order and at
    Δτ = 1e-3 is 1e-3 rad off in α at τ = 1.5 from x₄): per panel the printed y axis (first and last tick
    label), the computed range, and whether the curve fits the axis within half a unit of the labels' last
    decimal. Repeated tick labels (most panels) mean the axes span less than their labels resolve, so only
    the enclosure is tested, not how much of the axis the curve fills. Angles on the axis's branch."""
    from ..paper import SECTION7_AXES, SECTION7_DURATIONS
    model = hinged_pair(length=length, metric="paper")
    rows = []
    for lab, d in SECTION7_DURATIONS.items():
        x0, xd0, nd = SECTION7_CASES[lab]
        tr = simulate(model, x0, xd0, nu_dot0=nd, t_end=d["axis_tau"], dt=1e-2, method="gauss8")
        series = {"rho": tr.x[:, 0], "nu_dot": tr.nu_dot, "alpha": tr.x[:, 1], "beta": tr.x[:, 2]}
        for (fig, q), (lo_s, hi_s) in SECTION7_AXES.items():
            if fig not in d["figures"]:
                continue
            lo, hi = float(lo_s), float(hi_s)
            tol = min(_axis_tolerance(lo_s), _axis_tolerance(hi_s))   # "1" beside "1.0001": the finer label
            v = series[q]
            if q in ("alpha", "beta"):          # the branch the axis shows (x₃'s α = π + 0.01 is printed −3.1316)
                v = v - 2 * math.pi * np.round((v - 0.5 * (lo + hi)) / (2 * math.pi))
            mn, mx = float(v.min()), float(v.max())
            inside = (v >= lo - tol) & (v <= hi + tol)
            upto = float(tr.time[-1]) if inside.all() else float(tr.time[max(int(np.argmin(inside)) - 1, 0)])
            rows.append({"figure": fig, "case": lab, "quantity": q, "τ axis": d["axis_tau"],
                         "printed axis": f"{lo_s} … {hi_s}", "computed min": mn, "computed max": mx,
                         "fits": bool(inside.all()), "inside the axis up to τ": upto, "status": tr.status})
    return rows


def section7_errata(length: float = EPS) -> list[Erratum]:
    """§7's text against its own figures and computation: the durations it states, figures 5–12 panel by
    panel, and the cross-references that point to the wrong statement."""
    from ..paper import MISCITATIONS, SECTION7_DURATIONS
    orbit = 2 * math.pi
    drows = [{"case": lab, "text says": d["text"], "figures": f"{d['figures'][0]}–{d['figures'][1]}",
              "their τ axis ends at": d["axis_tau"], "orbits": d["axis_tau"] / orbit,
              "text, in τ": d["text_tau"]} for lab, d in SECTION7_DURATIONS.items()]
    wrong = [r["case"] for r in drows if r["their τ axis ends at"] > r["text, in τ"] * 1.05]
    out = [Erratum(
        "section7-durations", "§7 (durations)", "x₂ over 'less than half an orbit', x₄ over '0.5 units', x₁ and x₃ "
        "over '1 unit'",
        f"the figures' own time axes run to τ = 4 (0.64 orbit), 1.5, 1.8 and 1.8: the text's duration is shorter "
        f"than its figure for {', '.join(wrong) or 'none'} (τ is the scaled time, 2π per orbit)",
        {"rows": drows}, not wrong)]
    rows = section7_figures(length)
    bad = [r for r in rows if not r["fits"]]
    out.append(Erratum(
        "section7-figures", "§7 (figures 5–12)", "figures 5–12 show the printed-metric dynamics from the initial "
        "conditions of §7 over the plotted time",
        (f"{len(rows) - len(bad)} of {len(rows)} panels reproduced: the computed curve (printed metric, gauss8) "
         "lies within the printed axis" + (
             "; not reproduced: " + "; ".join(f"figure {r['figure']} {r['quantity']} (axis {r['printed axis']}, "
                                               f"computed {r['computed min']:.6g} … {r['computed max']:.6g}; inside "
                                               f"only up to τ = {r['inside the axis up to τ']:.2f} of "
                                               f"{r['τ axis']:g})" for r in bad) if bad else "")
         + "; figure 11's ν′ panel is missing from the extracted text"),
        {"rows": rows}, not bad))
    out.append(Erratum(
        "cross-references", "§3.4.3, §6.3.1, §7 (cross-references)", "; ".join(f"{w}: '{p}'" for w, p, _ in MISCITATIONS),
        "each points to a statement about another equilibrium (or to none): " + "; ".join(
            f"{w} — should be {s}" for w, _, s in MISCITATIONS),
        {"rows": [{"where": w, "printed": p, "should be": s} for w, p, s in MISCITATIONS]}, False))
    return out


def normal_form_errata(length: float = EPS, hinge_masses=(1e-2, 1e-3, 1e-4), rows=None) -> list[Erratum]:
    """Props. 7–8 and Corollary 1, decided by the normal-form layer (``rows``: props_7_8's, if computed)."""
    from ..normalform import normal_form
    from ..normalform.expansion import hessian_from_series
    from ..normalform.poly import Poly, ring
    from ..normalform.stability import corollary1
    out = []
    for r_ in (rows if rows is not None else props_7_8(length=length)):
        c = r_["result"].centre
        out.append(Erratum(
            f"prop{7 if r_['label'] == 'x1' else 8}-{r_['label']}", f"Proposition {7 if r_['label'] == 'x1' else 8}",
            r_["claim"],
            f"{r_['verdict']} ({'proved' if r_['proved'] else 'not proved'}): V_p on the centre plane is {c.format()} "
            f"({c.kind}); normal form: {', '.join(r_['kinds'])}, d_r = {r_['degree_of_resonance']}",
            {"centre_leading_form": c.format(), "centre_minimum_on_sphere": c.minimum,
             "frequencies": r_["frequencies"], "corollary1": r_["corollary1"]},
            r_["verdict"].startswith("unstable") and r_["proved"]))
    # Corollary 1 against a Lyapunov-stable equilibrium: the Hénon–Heiles origin
    R = ring(4, 4)
    H = Poly.from_terms(R, {(2, 0, 0, 0): 0.5, (0, 2, 0, 0): 0.5, (0, 0, 2, 0): 0.5, (0, 0, 0, 2): 0.5,
                            (2, 1, 0, 0): 1.0, (0, 3, 0, 0): -1 / 3})
    nf = normal_form(H)
    c1 = corollary1(nf, 0)
    lam_min = float(np.min(np.linalg.eigvalsh(hessian_from_series(H).real)))
    out.append(Erratum(
        "corollary1-insufficient", "Theorem 1 / Corollary 1 (§3.4.3)",
        "{I_j, Z⁽ᵒ⁾} > 0 on the interior of a set containing the equilibrium implies instability",
        f"its hypothesis holds at the Hénon–Heiles origin ({c1.statement}), which is Lyapunov stable "
        f"(H is positive definite there: smallest Hessian eigenvalue {lam_min:g}); a positivity cone is not an "
        f"invariant region, so the corollary does not prove Props. 7–8",
        {"positive_fraction": c1.positive_fraction, "bracket_max": c1.maximum, "hessian_min_eigenvalue": lam_min},
        not (c1.hypothesis_holds and lam_min > 0)))
    hm_rows = hinge_mass_limit(masses=hinge_masses, length=length)
    out.append(Erratum(
        "props7-8-hinge-mass", "Propositions 7–8 (physical metric)", "x₁, x₃ are weakly unstable",
        "with a hinge mass m_h the chart is regular and x₁, x₃ are strict minima of V_p (proved stable) for every "
        "m_h tried; the stabilising shape frequency vanishes like √m_h, so m_h → 0 is the singular chart, not the "
        "printed-metric system: " + "; ".join(f"m_h={r['hinge_mass']:g} {r['label']}: {r['verdict']}, "
                                              f"ω_shape={r['shape_frequency']:.4g}" for r in hm_rows),
        {"rows": [{k: v for k, v in r.items()} for r in hm_rows]},
        all(r["verdict"].startswith("unstable") for r in hm_rows)))
    return out


def link_tension(model, tr, hinge_radius_index: int = 0, tips: tuple = (0, 1)) -> np.ndarray:
    """The tension in each massless link along a run of a (locked) hinged pair: tip i's inertial
    acceleration aᵢ (from the saved x, ẋ, ν̇ and the model's q̈) gives the link's force on it,
    Fᵢ = m aᵢ + μ m yᵢ/|yᵢ|³, and the tension is Fᵢ along the link towards the hinge (> 0: pulling).
    In the orbit frame a = ÿ + 2ν̇ Jẏ + ν̈ Jy − ν̇² y. Returns an array (rows, tips)."""
    import sympy as sp

    mech = mechanics(model)
    S = mech.symbolic
    x, xd = list(S.x), list(S.xdot)
    out = []
    fns = []
    for i in tips:
        y = sp.Matrix([S.numeric(c) for c in S.positions[i]])
        Jy = y.jacobian(x)
        d2 = sp.Matrix([sum(sp.diff(y[c], x[a_], x[b_]) * xd[a_] * xd[b_] for a_ in range(len(x)) for b_ in range(len(x)))
                        for c in range(2)])
        fns.append((sp.lambdify([x], y, "numpy"), sp.lambdify([x], Jy, "numpy"), sp.lambdify([x, xd], d2, "numpy"),
                    model.masses[i].mass))
    for k in range(len(tr.time)):
        X, XD, nud = tr.x[k], tr.xdot[k], tr.nu_dot[k]
        q = np.insert(X, 1, tr.nu[k])
        qd = np.insert(XD, 1, nud)
        qdd = mech.accelerations(q, qd)
        xdd, nudd = np.delete(qdd, 1), qdd[1]
        row = []
        for f_y, f_J, f_d2, m in fns:
            y = np.ravel(f_y(X)).astype(float)
            J = np.asarray(f_J(X), float)
            yd = J @ XD
            ydd = J @ xdd + np.ravel(f_d2(X, XD)).astype(float)
            rot = lambda v: np.array([-v[1], v[0]])  # noqa: E731
            acc = ydd + 2 * nud * rot(yd) + nudd * rot(y) - nud**2 * y
            F = m * acc + model.mu * m * y / np.linalg.norm(y) ** 3
            hinge = np.array([X[hinge_radius_index], 0.0])
            e = (hinge - y) / np.linalg.norm(hinge - y)
            row.append(float(F @ e))
        out.append(row)
    return np.array(out)


def taut_x2_tension(length: float = EPS, orbits: float = 5.0) -> dict:
    """The physical taut x₂ as the rigid dumbbell it is (hinge locked at π), perturbed as in §7: the tension of
    both links along the run. It must stay > 0 for massless links to hold the dumbbell (≈ 3mω²l)."""
    model = hinged_pair(length=length).locked("hinge", math.pi)
    x0, xd0, nd = SECTION7_CASES["x2"]
    dt = 2 * math.pi / 64
    tr = simulate(model, x0[:2], xd0[:2], nu_dot0=nd, t_end=orbits * 2 * math.pi, dt=dt, method="gauss8", save_every=4)
    T = link_tension(model, tr)
    return {"orbits": orbits, "status": tr.status, "min": float(T.min()), "max": float(T.max()),
            "min_per_link": T.min(axis=0).tolist(), "max_per_link": T.max(axis=0).tolist(),
            "three_m_omega2_l": 3 * model.masses[0].mass * nd**2 * length}


def kepler_pair(model, x0, xdot0, nu_dot0, t_end, samples=400):
    """The physical bent cases: with massless links and hinge the tip masses are independent
    Kepler particles while |y₁ − y₂| < 2l (slack links carry no tension). Integrates both
    (DOP853, rtol 1e-12) from the state (x0, ẋ0, ν̇0) and returns times, the two radii and the
    separation relative to 2l (≥ 1 would mean the links go taut)."""
    import sympy as sp
    from scipy.integrate import solve_ivp
    sym = mechanics(model).symbolic
    args = list(sym.x) + list(sym.slot_symbols)
    Y = sp.Matrix([c for pos in sym.positions for c in pos])
    f = sp.lambdify(args, [Y, Y.jacobian(sp.Matrix(sym.x))], modules="numpy")
    P = list(model.parameter_vector())
    y, dy = f(*x0, *P)
    y = np.asarray(y, float).ravel()
    v = np.asarray(dy, float) @ np.asarray(xdot0, float)
    Jy = np.array([-y[1], y[0], -y[3], y[2]])
    v = v + nu_dot0 * Jy                        # inertial velocity at ν = 0
    mu = float(P[0])

    def rhs(t, s):
        out = np.empty(8)
        for k in range(2):
            r = s[2 * k:2 * k + 2]
            out[2 * k:2 * k + 2] = s[4 + 2 * k:6 + 2 * k]
            out[4 + 2 * k:6 + 2 * k] = -mu * r / np.linalg.norm(r) ** 3
        return out
    t = np.linspace(0.0, t_end, samples)
    sol = solve_ivp(rhs, (0.0, t_end), np.concatenate([y, v]), method="DOP853", rtol=1e-12, atol=1e-14, t_eval=t)
    s_ = sol.y
    sep = np.hypot(s_[0] - s_[2], s_[1] - s_[3])
    two_l = 2 * model.extent
    return {"time": sol.t, "r1": np.hypot(s_[0], s_[1]), "r2": np.hypot(s_[2], s_[3]), "separation_over_2l": sep / two_l}


def control_table(orbits: int = 20) -> list[dict]:
    """What the paper left for later (§7, conclusion): the unstable x₄ and x₅ of the printed metric
    (α = π/6) held by the hinge torque — controllability mode by mode, the LQR closed loop, and the
    nonlinear closed loop against the free motion from a 1e-3 perturbation."""
    from ..control import lqr
    model = hinged_pair(length=EPS, metric="paper")
    eqs = relative_equilibria(model, radius=1.0)
    rows = []
    for label in ("x4", "x5"):
        e = eqs.family(label).at(alpha=math.pi / 6)
        ctl = lqr(model, e, "hinge")
        T = 2 * math.pi / e.orbital_rate
        x0 = e.x + np.array([0.0, 1e-3, -5e-4])
        run = dict(momentum=e.momentum, t_end=orbits * T, dt=T / 64, method="midpoint")
        closed = simulate(model, x0, np.zeros(3), force=ctl, **run)
        free = simulate(model, x0, np.zeros(3), **run)
        dev = np.abs(closed.x - e.x).max(axis=1)
        rows.append({"equilibrium": label, "x": e.x.tolist(), "controllable": ctl.controllable,
                     "kalman_rank": ctl.kalman_rank, "modes": [m.to_data() for m in ctl.modes],
                     "closed_loop_spectrum": [[float(v.real), float(v.imag)] for v in ctl.closed_loop_spectrum],
                     "gain": ctl.gain.tolist(), "orbits": orbits, "closed_loop_status": closed.status,
                     "deviation_after_5_orbits": float(dev[5 * 64]), "deviation_end": float(dev[-1]),
                     "max_deviation": float(dev.max()), "free_status": free.status,
                     "free_deviation_end": float(np.abs(free.x[-1] - e.x).max())})
    return rows


def manoeuvre(energy: float = 1e-6, orbits: float = 2.0, after: float = 3.0) -> tuple[dict, tuple]:
    """What the paper's §7 only remarks: a fuel-free orbit manoeuvre. The physical hinged pair with a
    hinge mass and a hinge spring (ε = 0.05, k = 1e-2, rest 2π/3), at its stable bent equilibrium E3,
    puts ``energy`` into its orbit in ``orbits`` orbits with the hinge torque alone, at minimum ∫u² (DMOC,
    gauss8), the attitude and the hinge ending at rest where they started; replayed by gauss8 and by
    DOP853 on the unreduced equations, then run ``after`` more orbits without input (the orbit keeps
    it: its mean semi-major axis and energy)."""
    from ..control import orbit_elements, transfer
    from ..integrators.forces import piecewise
    model = hinged_pair(length=0.05, hinge_mass=0.1, hinge_stiffness=1e-2, hinge_rest_angle=2 * math.pi / 3)
    e3 = [e for e in relative_equilibria(model, radius=1.0) if e.family == "E3"][0]
    plan = transfer(model, e3, {"energy": energy}, orbits=orbits, inputs="hinge")
    rep, ref = plan.replay(), plan.replay("reference")
    N = len(plan.u)
    k = int(round(after / orbits * N))
    frc = piecewise(np.append(plan.times[:-1], plan.duration), np.vstack([plan.u @ plan.G.T, np.zeros((1, model.n))]))
    long = simulate(model, plan.x0, np.zeros(model.n), momentum=plan.momentum, t_end=plan.dt * (N + k), dt=plan.dt,
                    method=plan.method, force=frc, max_newton=100)
    el = orbit_elements(model, long)
    row = {"model": "hinged_pair(length=0.05, hinge_mass=0.1, hinge_stiffness=0.01, hinge_rest_angle=2π/3)",
           "start": "E3", "target_energy": energy, "orbits": orbits, "nodes": N, "method": plan.method,
           "converged": plan.converged, "status": plan.status, "iterations": plan.iterations,
           "cost": plan.cost, "max_torque": plan.max_input["hinge"],
           "achieved_replay": rep.achieved["energy"], "achieved_reference": ref.achieved.get("energy", float("nan")),
           "body_rest_error_reference": ref.achieved.get("body_rest_error", float("nan")),
           "deviation_replay": rep.deviation, "deviation_reference": ref.deviation,
           "momentum_error_reference": ref.momentum_error, "work": float(rep.trajectory.work[-1]),
           "after_orbits": after, "after_status": long.status,
           "mean_da_after": float(el.a[N:].mean() - el.a[0]),
           "mean_orbit_energy_after": float(el.orbit_energy[N:].mean() - el.orbit_energy[0]),
           "kepler_da": float(2 * energy * el.a[0] ** 2 / (model.mu * sum(pm.mass for pm in model.masses)))}
    return row, (plan, long, el)


def _fig(fig) -> str:
    """The figure as base64 PNG at 150 dpi, its linear axes without offset tick labels (1.000001, not
    "1e-6 + 9.99999e-1")."""
    for ax in fig.axes:
        for axis in ("x", "y"):
            try:
                ax.ticklabel_format(axis=axis, useOffset=False)
            except AttributeError:      # a log axis: no offset to remove
                pass
    fig.tight_layout()                  # again: the labels without offset are wider
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=150)
    return base64.b64encode(buf.getvalue()).decode()


#: what each figure shows and which figure of the paper it corresponds to (a caption under each)
_PAPER_FIGS = {"x2": "5 and 6", "x4": "7 and 8", "x1": "9 and 10", "x3": "11 and 12"}


def _captions(quick: bool) -> dict:
    c = {}
    for lab, figs in _PAPER_FIGS.items():
        c[f"sim_{lab}"] = (f"The §7 perturbation of {lab} with the printed metric (49): ρ = r/R, ν′, α, β, the "
                           f"relative energy error and the momentum change against scaled time τ, by the paper's "
                           f"discrete Routh scheme (dt = 1e-3) and by composition6 (dt = 1e-2). The paper's figures "
                           f"{figs} (orbital coordinates; attitude and shape).")
    c["sim_x2_physical"] = ("The x₂ perturbation with the physical metric (46): the taut pair is a rigid dumbbell "
                            "(hinge locked), against the printed metric. No figure of the paper: it simulates the "
                            "printed metric only.")
    c["sim_bent_physical"] = ("The x₁ and x₃ perturbations with the physical metric: the links are slack and the two "
                              "masses move as independent Kepler particles (radius change; separation over 2l). No "
                              "figure of the paper.")
    c["long_x2"] = (f"The x₂ perturbation for {50 if quick else 1000} orbits (composition6, dt = T/32): α at each "
                    "orbit and the relative energy error. No figure of the paper (its runs last at most one unit of τ).")
    c["manoeuvre"] = ("A fuel-free orbit-energy manoeuvre by the hinge torque alone (DMOC, gauss8), then free flight: "
                      "the torque, the hinge angle and the energy gained. Not in the paper (its §7 remark and "
                      "conclusion leave control to later work).")
    return c


def _provenance(quick: bool) -> dict:
    """Who made the report, when, how, on what."""
    import datetime
    import os
    import platform
    import shlex
    import subprocess
    import sys

    import numba
    import scipy
    import sympy

    from .. import __version__
    commit = None
    root = Path(__file__).resolve().parents[3]
    if (root / ".git").exists():
        try:
            rev = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                                 text=True, timeout=10)
            dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                                   capture_output=True, text=True, timeout=10)
            if rev.returncode == 0:
                commit = rev.stdout.strip() + (" (with uncommitted changes)" if dirty.stdout.strip() else "")
        except (OSError, subprocess.SubprocessError):
            commit = None
    return {"routhlab": __version__, "commit": commit or "unknown (not a git checkout)",
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "command": shlex.join(["routhlab" if Path(sys.argv[0]).name in ("routhlab", "cli.py", "__main__.py")
                                   else sys.argv[0], *sys.argv[1:]]), "mode": "quick (shorter simulations, same tables)" if quick else "full",
            "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.system()} {platform.release()}",
            "software": f"Python {platform.python_version()}, NumPy {np.__version__}, SciPy {scipy.__version__}, "
                        f"SymPy {sympy.__version__}, Numba {numba.__version__}"}


def _write(path: Path, text: str | bytes) -> None:
    from ..integrity import write_atomic
    write_atomic(path, text)


def reproduce(out: str | Path, quick: bool = False, progress=None) -> dict:
    """Re-derive the paper into ``out``: report.md, report.html (figures embedded), data/.

    quick: shorter simulations (the CI mode); the tables are the same.
    Returns the dict of everything written (tables, errata, simulation summaries).
    """
    from ..extras import pyplot
    plt = pyplot("routhlab reproduce (its figures)")

    out = Path(out)
    (out / "data").mkdir(parents=True, exist_ok=True)
    say = progress or (lambda msg: None)
    say("equilibria")
    result: dict = {"tables": {}, "figures": {}, "provenance": _provenance(quick), "captions": _captions(quick)}
    fam_rows = []
    for metric in ("paper", "lagrangian"):
        eqs = relative_equilibria(hinged_pair(length=EPS, metric=metric), radius=1.0, samples=1)
        # families at the paper's α = π/6 (their midpoint α = π/2 is collinear for x4)
        for e in list(eqs.isolated) + [f.at(alpha=math.pi / 6) for f in eqs.families]:
            w2, p2 = family_closed_forms(e.family, 1.0, EPS, alpha=e.x[1])
            fam_rows.append({"metric": metric, "family": e.family, "x": [round(float(v), 12) for v in e.x],
                             "omega2_paper": w2, "omega2": e.orbital_rate**2, "p2_paper": p2, "p2": e.momentum**2,
                             "hessian_eigenvalues": [float(v) for v in e.hessian_eigenvalues],
                             "spectrum": [[float(s.real), float(s.imag)] for s in e.spectrum if np.isfinite(s)],
                             "infinite_eigenvalues": int(np.sum(np.isinf(e.spectrum.real))),
                             "undetermined_eigenvalues": int(np.sum(np.isnan(e.spectrum.real))),
                             "verdict": e.verdict})
    result["tables"]["families"] = fam_rows
    say("propositions")
    result["tables"]["propositions"] = paper_comparison(length=EPS)
    rates = []
    eqs = relative_equilibria(hinged_pair(length=EPS, metric="paper"), radius=1.0, samples=1)
    for lab, printed in PAPER_RATES.items():
        e = eqs.family("x4").at(alpha=math.pi / 6) if lab == "x4" else eqs.by_family(lab)[0]
        rates.append({"equilibrium": lab, "paper": printed, "routhlab": e.orbital_rate,
                      "difference": e.orbital_rate - printed})
    result["tables"]["rates"] = rates
    say("normal forms")
    nf_rows = props_7_8(length=EPS)
    result["tables"]["normal_forms"] = [{k: v for k, v in r_.items() if k != "result"} for r_ in nf_rows]
    say("errata")
    result["errata"] = [e.__dict__ for e in errata(normal_forms=nf_rows, comparison=result["tables"]["propositions"])]
    say("simulations")
    model = hinged_pair(length=EPS, metric="paper")
    sims = {}
    T = 1.0 if quick else 4.0
    for lab, (x0, xd0, nd) in SECTION7_CASES.items():
        runs = {}
        for meth, dt in (("discrete_routh", 1e-3), ("composition6", 1e-2)):
            tr = simulate(model, x0, xd0, nu_dot0=nd, t_end=T, dt=dt, method=meth, save_every=10 if dt < 1e-2 else 1,
                          out=out / "data" / f"sim_{lab}_{meth}.nc")
            runs[meth] = tr
        fig, ax = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
        for meth, tr in runs.items():
            ax[0, 0].plot(tr.time, tr.x[:, 0], label=meth)
            ax[0, 1].plot(tr.time, tr.nu_dot, label=meth)
            ax[1, 0].plot(tr.time, tr.x[:, 1], label=meth)
            ax[1, 1].plot(tr.time, tr.x[:, 2], label=meth)
            ax[2, 0].semilogy(tr.time, np.abs(tr.energy - tr.energy[0]) / abs(tr.energy[0]) + 1e-18, label=meth)
            ax[2, 1].plot(tr.time, tr.momentum - tr.momentum[0], label=meth)
        for a_, name in zip(ax.ravel(), ("ρ = r/R", "ν′ (rad per unit τ)", "α (rad)", "β (rad)", "|ΔE/E|",
                                         "Δp (scaled)")):
            a_.set_ylabel(name)
        ax[2, 0].set_xlabel("τ (scaled time, 2π per orbit)")
        ax[2, 1].set_xlabel("τ (scaled time, 2π per orbit)")
        ax[0, 0].legend(fontsize=7)
        fig.suptitle(f"§7 perturbation of {lab} (printed metric)")
        fig.tight_layout()
        result["figures"][f"sim_{lab}"] = _fig(fig)
        plt.close(fig)
        sims[lab] = {m: {"status": tr.status, "final_x": tr.x[-1].tolist(),
                         "max_rel_energy_error": float(np.abs(tr.energy - tr.energy[0]).max() / abs(tr.energy[0]))}
                     for m, tr in runs.items()}
    say("physical metric")
    # with the physical metric the taut x2 is singular; §7's x2 perturbation (α' = −β') keeps the hinge
    # angle at π, so the physical motion is the rigid dumbbell of the locked hinge
    x0, xd0, nd = SECTION7_CASES["x2"]
    phys = hinged_pair(length=EPS)
    sing = [d.text for d in mechanics(phys).singular_directions([x0[0], 0.0, x0[1], x0[2]])]
    locked = phys.locked("hinge", x0[1] + x0[2])
    trl = simulate(locked, [x0[0], x0[1]], [xd0[0], xd0[1]], nu_dot0=nd, t_end=T, dt=1e-2, method="composition6",
                   out=out / "data" / "sim_x2_physical_locked.nc")
    trp = simulate(model, x0, xd0, nu_dot0=nd, t_end=T, dt=1e-2, method="composition6")
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    ax[0].plot(trl.time, trl.x[:, 1], label="physical: rigid dumbbell (locked hinge)")
    ax[0].plot(trp.time, trp.x[:, 1], "--", label="printed metric (49)")
    ax[0].set_ylabel("α (rad)")
    ax[0].set_xlabel("τ (scaled time, 2π per orbit)")
    ax[0].legend(fontsize=7)
    ax[1].semilogy(trl.time, np.abs(trl.energy - trl.energy[0]) / abs(trl.energy[0]) + 1e-18)
    ax[1].set_ylabel("|ΔE/E| (locked)")
    ax[1].set_xlabel("τ (scaled time, 2π per orbit)")
    fig.suptitle("x2 perturbation: the physical system is a rigid dumbbell; the printed metric is not")
    fig.tight_layout()
    result["figures"]["sim_x2_physical"] = _fig(fig)
    plt.close(fig)
    sims["x2_physical"] = {"singular_directions": sing, "locked_status": trl.status,
                           "alpha_final_locked": float(trl.x[-1, 1]), "alpha_final_printed": float(trp.x[-1, 1])}
    # the bent cases (x1, x3 folded): independent Kepler particles while the links are slack
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.5))
    for lab in ("x1", "x3"):
        x0, xd0, nd = SECTION7_CASES[lab]
        kp = kepler_pair(phys, x0, xd0, nd, T)
        dirs = [d.text for d in mechanics(phys).singular_directions([x0[0], 0.0, x0[1], x0[2]])]
        ax[0].plot(kp["time"], kp["r1"] - kp["r1"][0], label=f"{lab}: mass 1")
        ax[0].plot(kp["time"], kp["r2"] - kp["r2"][0], "--", label=f"{lab}: mass 2")
        ax[1].plot(kp["time"], kp["separation_over_2l"], label=lab)
        sims[f"{lab}_physical"] = {
            "model": "two independent Kepler particles (massless links and hinge, slack)",
            "singular_at_equilibrium": [d.text for d in mechanics(phys).singular_directions(
                [1.0, 0.0, *(POSITIONS_NF[lab])])],
            "singular_at_initial_state": dirs,
            "max_separation_over_2l": float(np.max(kp["separation_over_2l"])),
            "links_taut": bool(np.max(kp["separation_over_2l"]) >= 1.0),
            "tension": "zero (slack links)" if np.max(kp["separation_over_2l"]) < 1.0 else "links go taut",
            "r1_final": float(kp["r1"][-1]), "r2_final": float(kp["r2"][-1])}
    ax[0].set_ylabel("Δ radius (scaled, r/R)")
    ax[0].set_xlabel("τ (scaled time, 2π per orbit)")
    ax[0].legend(fontsize=7)
    ax[1].set_ylabel("|y₁ − y₂| / 2l")
    ax[1].set_xlabel("τ (scaled time, 2π per orbit)")
    ax[1].legend(fontsize=7)
    fig.suptitle("x1, x3 perturbations with the physical metric: slack links, two Kepler particles")
    fig.tight_layout()
    result["figures"]["sim_bent_physical"] = _fig(fig)
    plt.close(fig)
    say("long run")
    orbits = 50 if quick else 1000
    dt = 2 * math.pi / 32
    x0, xd0, nd = SECTION7_CASES["x2"]
    tr = simulate(model, x0, xd0, nu_dot0=nd, t_end=orbits * 32 * dt, dt=dt, method="composition6", save_every=32,
                  out=out / "data" / "long_x2.nc")
    fig, ax = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    ax[0].plot(tr.time / (2 * math.pi), tr.x[:, 1], ".", ms=1)
    ax[0].set_ylabel("α at each orbit (rad)")
    ax[1].plot(tr.time / (2 * math.pi), (tr.energy - tr.energy[0]) / abs(tr.energy[0]))
    ax[1].set_ylabel("ΔE/E")
    ax[1].set_xlabel("orbits")
    fig.suptitle(f"x2 perturbation for {orbits} orbits (composition6, dt = T/32)")
    fig.tight_layout()
    result["figures"]["long_x2"] = _fig(fig)
    plt.close(fig)
    sims["long_x2"] = {"orbits": orbits, "status": tr.status,
                       "max_rel_energy_error": float(np.abs(tr.energy - tr.energy[0]).max() / abs(tr.energy[0]))}
    result["simulations"] = sims
    say("tension")
    result["tables"]["tension"] = taut_x2_tension(orbits=2.0 if quick else 20.0)
    say("control")
    result["tables"]["control"] = control_table()
    say("manoeuvre")
    row, (plan, mtr, el) = manoeuvre()
    result["tables"]["manoeuvre"] = row
    fig, ax = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    T = 2 * math.pi / plan.orbital_rate
    ax[0].step(plan.times[:-1] / T, plan.u[:, 0], where="post")
    ax[0].set_ylabel("hinge torque u (scaled)")
    ax[1].plot(mtr.time / T, mtr.x[:, 1] + mtr.x[:, 2] - (plan.x0[1] + plan.x0[2]))
    ax[1].set_ylabel("hinge angle − start (rad)")
    ax[2].plot(el.time / T, el.orbit_energy - el.orbit_energy[0], lw=0.6, label="osculating orbit of the centre of mass")
    ax[2].plot(mtr.time / T, mtr.energy - mtr.energy[0], label="energy E − E₀ (the actuator's work)")
    ax[2].axhline(row["target_energy"], ls=":", c="k")
    ax[2].axvline(plan.duration / T, ls="--", c="grey")
    ax[2].set_ylabel("energy gained (scaled)")
    ax[2].legend(fontsize=7)
    ax[2].set_xlabel("orbits")
    fig.suptitle("fuel-free orbit-energy manoeuvre (DMOC, gauss8), then free")
    fig.tight_layout()
    result["figures"]["manoeuvre"] = _fig(fig)
    plt.close(fig)
    say("report")
    _write(out / "data" / "tables.json", json.dumps(result["tables"], indent=1, default=float))
    _write(out / "data" / "errata.json", json.dumps(result["errata"], indent=1, default=float))
    _write(out / "data" / "simulations.json", json.dumps(sims, indent=1))
    _write(out / "data" / "provenance.json", json.dumps(result["provenance"], indent=1))
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["metric", "family", "x", "omega2_paper", "omega2", "p2_paper", "p2", "verdict"])
    for r_ in fam_rows:
        w.writerow([r_["metric"], r_["family"], " ".join(map(repr, r_["x"])), repr(r_["omega2_paper"]),
                    repr(r_["omega2"]), repr(r_["p2_paper"]), repr(r_["p2"]), r_["verdict"]])
    _write(out / "data" / "families.csv", buf.getvalue())
    md, page = _render(result)
    for name, b64 in result["figures"].items():
        _write(out / "data" / f"{name}.png", base64.b64decode(b64))
    _write(out / "report.md", md)
    _write(out / "report.html", page)
    return result


def _inline(text: str) -> str:
    """Markdown's **bold** and `code` as HTML (the rest escaped)."""
    import re

    out = html.escape(text)
    out = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", out)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", out)


def _sentence(text: str) -> str:
    """``text`` ending in one full stop (no "here.." where a sentence already ended)."""
    text = str(text).rstrip()
    return text if text.endswith((".", "!", "?")) else text + "."


def _fmt(v) -> str:
    """A value for a table cell: numbers to 6 significant digits, lists joined, dicts as key = value."""
    if isinstance(v, bool) or isinstance(v, np.bool_):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.6g}"
    if isinstance(v, complex):
        return f"{v.real:.6g}{v.imag:+.6g}i"
    if isinstance(v, dict):
        return "; ".join(f"{k} = {_fmt(x)}" for k, x in v.items())
    if isinstance(v, (list, tuple, np.ndarray)):
        return ", ".join(_fmt(x) for x in v) if all(not isinstance(x, (list, tuple, dict)) for x in v) else \
            "; ".join(f"({_fmt(x)})" for x in v)
    return str(v).replace("|", "/").replace("\n", " ")


def _spectrum(v) -> str:
    return ", ".join(f"{a:.6g}{b:+.6g}i" for a, b in v)


def _kv_table(d, what: str = "quantity") -> list[str]:
    """Small tables (markdown lines) of a dict of evidence: one row per quantity (spectra as complex
    numbers), and a table of its own for a list of records."""
    if not isinstance(d, dict):
        return [f"| {what} | value |", "|---|---|", f"| {what} | {_fmt(d)} |"]
    rows, extra = [f"| {what} | value |", "|---|---|"], []
    for k, v in d.items():
        name = _fmt(str(k)).replace("_", " ")         # "max |M − (49)|": a bar is not a cell border
        if isinstance(v, list) and v and all(isinstance(r, dict) for r in v):
            keys = list(dict.fromkeys(k2 for r in v for k2 in r))
            extra += ["", f"| {' | '.join(_fmt(x).replace('_', ' ') for x in keys)} |", "|" + "---|" * len(keys)]
            extra += [f"| {' | '.join(_fmt(r.get(x, '')) for x in keys)} |" for r in v]
            continue
        if "spectrum" in str(k) and isinstance(v, list) and all(isinstance(x, (list, tuple)) and len(x) == 2 for x in v):
            rows.append(f"| {name} | {_spectrum(v)} |")
        else:
            rows.append(f"| {name} | {_fmt(v)} |")
    return (rows if len(rows) > 2 else []) + extra


def _render(res) -> tuple[str, str]:
    prov = res.get("provenance", {})
    lines = ["# Sanyal, Bloch & McClamroch (2004) re-derived with routhlab", "",
             "Every number below is computed by routhlab; the paper's values are its printed formulas "
             "evaluated at the same point. ε = l/R = 0.005, μ = m = R = 1.", "", "## Provenance", "",
             "| what | value |", "|---|---|",
             *[f"| {k} | {v} |" for k, v in (("routhlab version", prov.get("routhlab")), ("git commit", prov.get("commit")),
                                            ("date", prov.get("date")), ("command", prov.get("command")),
                                            ("mode", prov.get("mode")), ("machine", prov.get("machine")),
                                            ("software", prov.get("software"))) if v],
             "", "## Relative equilibria at ρ = 1", "",
             "| metric | family | x | ω² (paper eqs. 59–63) | ω² (routhlab) | p² (eqs. 77–81) | p² (routhlab) | verdict |",
             "|---|---|---|---|---|---|---|---|"]
    for r_ in res["tables"]["families"]:
        lines.append(f"| {r_['metric']} | {r_['family']} | {', '.join(f'{v:.6g}' for v in r_['x'])} | "
                     f"{r_['omega2_paper']:.12g} | {r_['omega2']:.12g} | {r_['p2_paper']:.12g} | {r_['p2']:.12g} | "
                     f"{r_['verdict']} |")
    pairs = []
    for r_ in res["tables"]["families"]:
        real = sorted(a for a, b in r_["spectrum"] if abs(b) <= 1e-9 * max(1.0, abs(a)) and abs(a) > 1e-8)
        if r_["family"] in ("x4", "x5") and real:
            pairs.append(f"{r_['family']} ({r_['metric']} metric, α = π/6) has the real pair s = ±{real[-1]:.6g} "
                         f"(in units of the orbital rate ω: ±{real[-1] / math.sqrt(r_['omega2']):.6g}): {r_['verdict']}"
                         + (" — the pencil's regular part, in a chart where the linearisation is not the physics"
                            if r_["verdict"] == "singular chart" else ""))
        elif r_["family"] in ("x4", "x5"):
            pairs.append(f"{r_['family']} ({r_['metric']} metric) has no real eigenvalue pair "
                         f"({r_['infinite_eigenvalues']} infinite eigenvalue(s)): {r_['verdict']}")
    if pairs:
        lines += ["", "Spectra of the families (computed above): " + "; ".join(pairs) + "."]
    lines += ["", "## Propositions 2–8 against routhlab", "",
              "| equilibrium | proposition | paper | printed metric | physical metric | hinge mass 0.1 |", "|---|---|---|---|---|---|"]
    for r_ in res["tables"]["propositions"]:
        cells = [f"{r_[k]['verdict']} — {r_[k]['agreement']}" for k in ("paper", "lagrangian", "hinge_mass")]
        lines.append(f"| {r_['equilibrium']} | {r_['proposition']} | {r_['paper_claim']} | " + " | ".join(cells) + " |")
    lines += ["", "## Scaled equilibrium rates of §7", "", "| equilibrium | ν' printed | ν' routhlab | difference |",
              "|---|---|---|---|"]
    for r_ in res["tables"]["rates"]:
        lines.append(f"| {r_['equilibrium']} | {r_['paper']} | {r_['routhlab']:.10f} | {r_['difference']:+.2e} |")
    lines += ["", "## Normal forms at x₁ and x₃ (printed metric, order 4) — Props. 7–8", "",
              "| equilibrium | paper | normal form | d_r | V_p on the centre plane | Corollary 1 | routhlab verdict |",
              "|---|---|---|---|---|---|---|"]
    for r_ in res["tables"].get("normal_forms", []):
        nfd = ", ".join(f"{k} {w:.6g}" for k, w in zip(r_["kinds"], r_["frequencies"]))
        c1 = "hypothesis holds" if r_["corollary1_holds"] else "hypothesis fails"
        lines.append(f"| {r_['label']} | {r_['claim']} | {nfd} | {r_['degree_of_resonance']} | "
                     f"{r_['centre_leading_form']} ({r_['centre_kind']}) | {c1} | {r_['verdict']} "
                     f"({'proved' if r_['proved'] else 'not proved'}) |")
    if res["tables"].get("control"):
        lines += ["", "## What the paper left for later: x₄ and x₅ held by the hinge torque", "",
                  "The paper's conclusion leaves control to later work. Printed metric, α = π/6, the hinge torque "
                  "as the only input (internal: p exact); LQR with energy-norm weights (docs/control.md); 1e-3 "
                  "perturbation, midpoint at T/64.", "",
                  "| equilibrium | controllable (Kalman rank) | modes no input reaches | closed-loop spectrum | "
                  "deviation after 5 orbits / at the end | free motion |", "|---|---|---|---|---|---|"]
        for r_ in res["tables"]["control"]:
            missed = [m for m in r_["modes"] if m["uncontrollable"]]
            miss = ", ".join(f"{m['eigenvalue'][0]:.3g}{m['eigenvalue'][1]:+.4g}i" for m in missed) or "none"
            cl = ", ".join(f"{a:.3g}{b:+.4g}i" for a, b in r_["closed_loop_spectrum"])
            lines.append(f"| {r_['equilibrium']} | {r_['controllable']} ({r_['kalman_rank']}) | {miss} | {cl} | "
                         f"{r_['deviation_after_5_orbits']:.2e} / {r_['deviation_end']:.2e} ({r_['closed_loop_status']}) | "
                         f"{r_['free_status']}, deviation {r_['free_deviation_end']:.3g} |")
    if res["tables"].get("manoeuvre"):
        r_ = res["tables"]["manoeuvre"]
        lines += ["", "## What the paper left for later: an orbit manoeuvre without fuel", "",
                  f"The paper's §7 remarks that shape changes \"may be advantageously used … to affect the overall "
                  f"orbital motion … without using … fuel\". Here the physical {r_['model']}, at its stable bent "
                  f"equilibrium {r_['start']}, puts {r_['target_energy']:g} of energy into its orbit in "
                  f"{r_['orbits']:g} orbits with the hinge torque alone (internal: p exact), at minimum ∫u² dt, the "
                  f"attitude and the hinge ending at rest where they started — so the energy is in the orbit's "
                  f"epicycle and stays there. DMOC: the forced {r_['method']} discrete Euler–Lagrange equations as "
                  f"constraints, {r_['nodes']} steps, IPOPT through CasADi (docs/control.md).", "",
                  "| IPOPT | cost ∫u² dt | max torque | energy gained: plan's scheme | DOP853 replay | body at rest "
                  "(DOP853) | p drift (DOP853) |", "|---|---|---|---|---|---|---|",
                  f"| {r_['status']}, {r_['iterations']} iterations | {r_['cost']:.4g} | "
                  f"{r_['max_torque']:.3g} | {r_['achieved_replay']:.10g} | {r_['achieved_reference']:.10g} | "
                  f"{r_['body_rest_error_reference']:.1e} | {r_['momentum_error_reference']:.1e} |", "",
                  f"Then {r_['after_orbits']:g} orbits without input ({r_['after_status']}): the mean semi-major axis of "
                  f"the centre of mass is up by {r_['mean_da_after']:.3g} (a Kepler orbit of the same mass given that "
                  f"energy: 2ΔE·a²/(μM) = {r_['kepler_da']:.3g}; the difference is the body's O(ε²) share), the mean "
                  f"orbital energy by {r_['mean_orbit_energy_after']:.3g}. The osculating energy of the centre of mass "
                  f"swings by O(ε²e) along the eccentric orbit (figure): a target on its value at one instant would be "
                  f"met by a pitch libration and lost at once."]
        if "manoeuvre" in res["figures"]:
            lines += ["", "![manoeuvre](data/manoeuvre.png)"]
    lines += ["", "## Errata (each decided by the computation shown)", ""]
    for e in res["errata"]:
        mark = "agrees" if e["agrees"] else "**disagrees**"
        lines += [f"### {e['where']}", "",
                  f"Paper: {_sentence(e['paper'])} routhlab: {_sentence(e['routhlab'])} The paper {mark}.", ""]
        lines += _kv_table(e["evidence"], "evidence") + [""]
    if res["tables"].get("tension"):
        t_ = res["tables"]["tension"]
        lines += ["", "## The taut x₂ is a rigid dumbbell", "",
                  f"With the physical metric the chart is singular at x₂ and the links, massless, transmit force only "
                  f"along themselves. Locked at the hinge the pair is a rigid dumbbell; that is the physics as long as "
                  f"both links stay in tension. Along {t_['orbits']:g} orbits of the §7 perturbation ({t_['status']}) "
                  f"the tension stays between {t_['min']:.6g} and {t_['max']:.6g} (3mω²l = "
                  f"{t_['three_m_omega2_l']:.6g}): " + ("always > 0, so the rigid reduction is consistent."
                                                         if t_["min"] > 0 else "it goes slack: the rigid model fails.")]
    lines += ["", "## Simulations of §7 (printed metric)", ""]
    for name in res["figures"]:
        if name == "manoeuvre":
            continue
        lines.append(f"![{name}](data/{name}.png)")
        lines.append("")
    runs = [(lab, m, v) for lab, d in res["simulations"].items() for m, v in d.items()
            if isinstance(v, dict) and "status" in v]
    if runs:
        lines += ["| case | method | status | max relative energy error | final x = (ρ, α, β) |", "|---|---|---|---|---|"]
        lines += [f"| {lab} | {m} | {v['status']} | {v['max_rel_energy_error']:.2e} | "
                  f"{', '.join(f'{x:.8g}' for x in v['final_x'])} |" for lab, m, v in runs]
        lines.append("")
    for lab, d in res["simulations"].items():
        if not any(isinstance(v, dict) and "status" in v for v in d.values()):
            lines += [f"### {lab.replace('_', ' ')}", ""] + _kv_table(d, "quantity") + [""]
    captions = res.get("captions", {})
    with_captions = []
    for ln in lines:
        with_captions.append(ln)
        if ln.startswith("!["):
            name = ln[2:ln.index("]")]
            with_captions += ["", f"*Figure ({name}): {captions.get(name, name)}*"]
    lines = with_captions
    md = "\n".join(lines)
    body = []
    header = False
    for i, ln in enumerate(lines):
        if ln.startswith("!["):
            name = ln[2:ln.index("]")]
            body.append(f'<figure><img alt="{html.escape(name)}" src="data:image/png;base64,{res["figures"][name]}">'
                        f'<figcaption>{_inline(captions.get(name, name))}</figcaption></figure>')
        elif ln.startswith("*Figure ("):
            continue            # the caption, inside the <figure> above
        elif ln.startswith("# "):
            body.append(f"<h1>{html.escape(ln[2:])}</h1>")
        elif ln.startswith("## "):
            body.append(f"<h2>{html.escape(ln[3:])}</h2>")
        elif ln.startswith("### "):
            body.append(f"<h3>{_inline(ln[4:])}</h3>")
        elif ln.startswith("|---"):
            continue
        elif ln.startswith("|"):
            cells = [c.strip() for c in ln.strip("|").split("|")]
            header = i + 1 < len(lines) and lines[i + 1].startswith("|---")
            tag = "th" if header else "td"
            body.append("<tr>" + "".join(f"<{tag}>{_inline(c)}</{tag}>" for c in cells) + "</tr>")
        elif ln.startswith("- "):
            body.append(f"<li>{_inline(ln[2:])}</li>")
        elif ln:
            body.append(f"<p>{_inline(ln)}</p>")
        else:
            body.append("")             # a blank line ends a table: two tables in a row stay two
    page, in_table = [], False
    for b in body:
        if b.startswith("<tr>") and not in_table:
            page.append("<table>")
            in_table = True
        if not b.startswith("<tr>") and in_table:
            page.append("</table>")
            in_table = False
        page.append(b)
    if in_table:
        page.append("</table>")
    style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto}table{border-collapse:collapse;font-size:12px}"
             "td,th{border:1px solid #ccc;padding:2px 6px;text-align:left;vertical-align:top}th{background:#f3f3f3}"
             "img{max-width:100%}figure{margin:1em 0}figcaption{font-size:13px;color:#333;margin-top:4px}")
    return md, (f"<!doctype html><html><head><meta charset='utf-8'><title>routhlab: Sanyal et al. 2004</title>"
                f"<style>{style}</style></head><body>" + "\n".join(page) + "</body></html>")
