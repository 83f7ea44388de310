"""What a normal form proves about a degenerate equilibrium, and what it only suggests.

Three tools:

- :func:`centre_potential` — V_p restricted to the kernel of K = ∇²V_p with the other
  directions eliminated (∂V_p/∂s = 0 solved as a power series s(c)), and its leading form.
  A positive definite leading form is a strict minimum of V_p: with h definite the reduced
  energy is a Lyapunov function, so the equilibrium is nonlinearly stable (a proof). A leading
  form that takes negative values (or has odd degree) means V_p has no minimum there.
- :func:`corollary1` — the paper's Theorem 1 / Corollary 1 test: the lowest-degree part of
  {I_j, Z⁽ᵒ⁾} and the cone where it is positive, found by sampling the unit sphere and local
  optimisation. The hypothesis holds whenever that form takes positive values; it does not
  prove instability (the cone need not be invariant; the paper's corollary has no boundary
  condition) — :func:`corollary1` on the Hénon–Heiles origin, which is Lyapunov stable, shows it.
- :func:`nonlinear_stability` — the verdict for an equilibrium combining both with the linear
  normal form, and saying which part is proved.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .core import NormalForm, equilibrium_normal_form
from .poly import Poly, compose, ring


# ------------------------------------------------------------------ centre potential
@dataclass
class CentrePotential:
    """V_p on the centre directions: V_c(c) = V_p(x_e + C c + S s(c)) − V_p(x_e)."""

    basis: np.ndarray
    series: Poly
    leading_degree: int | None
    leading: Poly | None
    minimum: float
    maximum: float
    argmin: np.ndarray
    kind: str   # positive definite | indefinite | negative (semi)definite | positive semidefinite | vanishes | none
    scale: float
    names: tuple = ()

    def format(self, names=None, tol: float = 1e-12) -> str:
        if self.leading is None:
            return "0"
        k = self.basis.shape[1]
        names = names or [f"δ{c}" for c in self.names] or [f"c{j + 1}" for j in range(k)]
        parts = []
        for e, c in sorted(self.leading.terms().items()):
            if abs(c) <= tol * max(self.leading.norm(), 1e-300):
                continue
            mon = "·".join(f"{names[v]}^{p}" if p > 1 else names[v] for v, p in enumerate(e) if p)
            parts.append(f"{c:+.6g}·{mon}")
        return " ".join(parts)


def _sphere_extrema(f, k, samples=4000, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.normal(size=(samples, k))
    pts /= np.linalg.norm(pts, axis=1, keepdims=True)
    vals = f(pts)
    out = []
    for sign in (+1, -1):
        i = int(np.argmin(sign * vals))

        def obj(u, sign=sign):
            u = u / np.linalg.norm(u)
            return sign * float(f(u[None, :])[0])
        r = minimize(obj, pts[i], method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 4000})
        u = r.x / np.linalg.norm(r.x)
        out.append((sign * r.fun, u))
    (vmin, umin), (vmax, umax) = out[0], out[1]
    return vmin, umin, vmax, umax, float(np.mean(vals > 0))


def eliminate(V: Poly, k: int, Kinv, order: int) -> Poly:
    """V restricted to its critical set in the last variables: V_c(c) = V(c, s(c)) with
    ∂V/∂s(c, s(c)) = 0, s(0) = 0, to ``order`` — for V whose Hessian in s is K_ss (``Kinv`` its
    inverse) and whose mixed quadratic terms vanish. Iterates s ← s − K_ss⁻¹ ∂V/∂s(c, s) (each
    sweep gains one degree). Returns V_c on a ring of the first k variables."""
    R = V.ring
    n = R.nv
    cvars = [Poly.variable(R, j) for j in range(k)]
    s = [Poly.zero(R) for _ in range(n - k)]
    dV = [V.diff(k + j) for j in range(n - k)]
    for _ in range(order):
        g = [compose(dv, cvars + s) for dv in dV]
        s = [s[i] - sum((g[j].scale(Kinv[i, j]) for j in range(n - k)), Poly.zero(R)) for i in range(n - k)]
        s = [si.truncate(order - 1) for si in s]
    Vc = compose(V, cvars + s)
    # V_c lives on the first k variables; move it to a k-variable ring
    Rk = ring(k, order)
    terms = {e[:k]: c for e, c in Vc.terms().items() if not any(e[k:])}
    return Poly.from_terms(Rk, terms, float) if terms else Poly.zero(Rk)


def centre_potential(model, x_e, p: float, order: int = 6, kernel_tol: float = 1e-6,
                     zero_tol: float = 1e-9, resolution: float = 1e-6) -> CentrePotential:
    """V_p on the kernel of K (Jacobi-scaled), other directions eliminated, to ``order``.

    A degree-d part is the leading form only if it dominates the next one beyond
    ``resolution`` (|V_d| > resolution·|V_{d+1}| in Jacobi-scaled units): an equilibrium
    located to δ ≈ 1e-7 (Newton at a degenerate root) leaves spurious lower-degree terms of
    that relative size.
    """
    from ..mechanics import mechanics
    from .expansion import amended_potential_series
    red = mechanics(model).reduce(p)
    x_e = np.asarray(x_e, float)
    K = red.amended_potential_hessian(x_e)
    h = red.metric(x_e)
    d = 1.0 / np.sqrt(np.abs(np.diag(h)))
    Ks = d[:, None] * K * d[None, :]
    w, U = np.linalg.eigh(Ks)
    scale = max(np.max(np.abs(w)), 1e-300)
    ker = np.abs(w) <= kernel_tol * scale
    k = int(ker.sum())
    n = model.n
    if k == 0:
        C = np.zeros((n, 0))
        return CentrePotential(C, Poly.zero(ring(1, 1)), None, None, 0.0, 0.0, np.zeros(0), "none", scale)
    # coordinates: x = x_e + D U (c, s) (c on the kernel); the kernel basis is rotated so that
    # c_j is the displacement of one model coordinate (pivoted QR picks which), in x units
    import scipy.linalg as sla
    Ck = d[:, None] * U[:, ker]
    _, _, piv = sla.qr(Ck.T, pivoting=True)
    idx = np.sort(piv[:k])
    Ck = Ck @ np.linalg.inv(Ck[idx, :])
    B = np.concatenate([Ck, d[:, None] * U[:, ~ker]], axis=1)
    V = amended_potential_series(model, x_e, p, order, B)
    V = V - V.constant_term()
    Kinv = np.linalg.inv(np.diag(w[~ker]))
    Vc = eliminate(V, k, Kinv, order)
    ref = scale * float(np.max(d ** -2))            # |K| in x units: the size of a quadratic coefficient
    lead = None
    for deg in range(2, order + 1):
        part = Vc.homogeneous(deg)
        nxt = max((Vc.homogeneous(e).norm() for e in range(deg + 1, order + 1)), default=0.0)
        if part.norm() > zero_tol * ref and part.norm() > resolution * nxt:
            lead = part
            break
    if lead is None:
        return CentrePotential(B[:, :k], Vc, None, None, 0.0, 0.0, np.zeros(k), "vanishes", ref,
                               tuple(model.coordinates[i] for i in idx))
    deg = lead.low_degree()
    f = lambda pts: lead(pts).real
    vmin, umin, vmax, umax, frac = _sphere_extrema(f, k)
    tiny = zero_tol * lead.norm() * 10
    if deg % 2 == 1 or (vmin < -tiny and vmax > tiny):
        kind = "indefinite"
    elif vmin > tiny:
        kind = "positive definite"
    elif vmax < -tiny:
        kind = "negative definite"
    elif vmin < -tiny:
        kind = "negative semidefinite"
    else:
        kind = "positive semidefinite"
    return CentrePotential(B[:, :k], Vc, deg, lead, vmin, vmax, umin, kind, ref,
                           tuple(model.coordinates[i] for i in idx))


# ------------------------------------------------------------------ Corollary 1
@dataclass
class Corollary1:
    """The bracket G = {I_j, Z⁽ᵒ⁾} for one pair and where its leading form is positive."""

    pair: int
    kind: str
    bracket: Poly
    leading_degree: int | None
    positive_fraction: float
    maximum: float
    argmax: np.ndarray
    minimum: float
    hypothesis_holds: bool
    statement: str = ""


def _action(nf: NormalForm, j: int) -> Poly:
    R = nf.Z.ring
    n = nf.n
    e = [0] * (2 * n)
    k = nf.kinds[j]
    if k == "elliptic":               # I = ½(Q² + P²) = −iξη
        e[j] = e[n + j] = 1
        return Poly.from_terms(R, {tuple(e): -1j}, complex)
    if k == "nilpotent":              # the pair's share of H₂: ½σP²
        e[n + j] = 2
        return Poly.from_terms(R, {tuple(e): 0.5 * nf.linear.signs[j] + 0j}, complex)
    e[j] = e[n + j] = 1               # hyperbolic / zero: Q P
    return Poly.from_terms(R, {tuple(e): 1.0 + 0j}, complex)


def corollary1(nf: NormalForm, pair: int, order: int | None = None) -> Corollary1:
    """Evaluate {I_pair, Z⁽ᵒ⁾} (o = ``order`` ≤ the normal form's) on the unit sphere of (Q, P)."""
    o = nf.order if order is None else order
    Z = nf.Z.truncate(o)
    G = _action(nf, pair).bracket(Z)
    deg = G.low_degree()
    tiny = 1e-12 * max(Z.norm(), 1e-300)
    while deg is not None and G.homogeneous(deg).norm() <= tiny:
        G = G.truncate(nf.order, deg + 1)
        deg = G.low_degree()
    if deg is None:
        return Corollary1(pair, nf.kinds[pair], G, None, 0.0, 0.0, np.zeros(2 * nf.n), 0.0, False,
                          f"{{I_{pair + 1}, Z^({o})}} vanishes identically: I_{pair + 1} is an integral of the "
                          f"truncated normal form (no growth at this order)")
    lead = G.homogeneous(deg)
    f = lambda w: lead(nf.real_to_complex(w)).real
    vmin, umin, vmax, umax, frac = _sphere_extrema(f, 2 * nf.n)
    holds = vmax > 1e-9 * lead.norm()
    st = (f"{{I_{pair + 1}, Z^({o})}} starts at degree {deg} and is positive on {100 * frac:.1f}% of the unit sphere "
          f"(max {vmax:.4g}, min {vmin:.4g}): Corollary 1's hypothesis "
          f"{'holds on that cone' if holds else 'fails'}")
    return Corollary1(pair, nf.kinds[pair], G, deg, frac, vmax, umax, vmin, holds, st)


# ------------------------------------------------------------------ verdict
@dataclass
class NonlinearStability:
    verdict: str
    reason: str
    proved: bool
    normal_form: NormalForm
    centre: CentrePotential | None = None
    corollary1: list = field(default_factory=list)

    def to_dict(self) -> dict:
        nf = self.normal_form
        return {
            "verdict": self.verdict, "reason": self.reason, "proved": bool(self.proved),
            "order": nf.order, "kinds": list(nf.kinds), "frequencies": nf.frequencies.tolist(),
            "krein": nf.krein.tolist(), "resonances": [list(k) for k in nf.resonances()],
            "degree_of_resonance": nf.degree_of_resonance(),
            "centre_potential": None if self.centre is None else {
                "leading_degree": self.centre.leading_degree, "kind": self.centre.kind,
                "minimum_on_sphere": float(self.centre.minimum), "maximum_on_sphere": float(self.centre.maximum),
                "leading_form": self.centre.format()},
            "corollary1": [{"pair": c.pair + 1, "kind": c.kind, "leading_degree": c.leading_degree,
                            "positive_fraction": c.positive_fraction, "maximum": c.maximum,
                            "hypothesis_holds": bool(c.hypothesis_holds), "statement": c.statement}
                           for c in self.corollary1],
        }


def nonlinear_stability(model, x_e, p: float, order: int = 4, centre_order: int | None = None) -> NonlinearStability:
    """Normal form, centre potential and Corollary-1 test at an equilibrium, with a verdict.

    The verdict says what is proved (``proved=True``: linear instability from a hyperbolic
    pair, or a strict minimum of V_p by the energy) and what is only suggested.
    """
    nf = equilibrium_normal_form(model, x_e, p, order)
    kinds = nf.kinds
    cors = [corollary1(nf, j) for j, k in enumerate(kinds) if k != "elliptic" or "nilpotent" in kinds]
    if "hyperbolic" in kinds:
        lam = max(nf.frequencies[[k == "hyperbolic" for k in kinds]])
        return NonlinearStability("unstable", f"a real pair ±{lam:.6g} (hyperbolic block): linearly unstable", True,
                                  nf, None, cors)
    centre = centre_potential(model, x_e, p, max(centre_order or order + 2, 4))
    if centre.kind == "none":
        return NonlinearStability("nonlinearly stable" if all(k == "elliptic" for k in kinds) and
                                  np.all(nf.linear.signs > 0) else "spectrally stable",
                                  "K is non-degenerate; " + ("V_p has a strict minimum (energy)" if np.all(nf.linear.signs > 0)
                                                             else "Krein signatures mixed: Lyapunov stability not decided "
                                                             "by the energy"),
                                  bool(np.all(nf.linear.signs > 0)), nf, centre, cors)
    lead = centre.format()
    if centre.kind == "positive definite" and centre.leading_degree % 2 == 0:
        return NonlinearStability(
            "nonlinearly stable",
            f"V_p restricted to the {centre.basis.shape[1]} centre direction(s) has the positive definite leading form "
            f"{lead} (degree {centre.leading_degree}): a strict minimum, so the reduced energy is a Lyapunov function",
            True, nf, centre, cors)
    if centre.kind in ("indefinite", "negative definite", "negative semidefinite"):
        c1 = [c for c in cors if c.hypothesis_holds]
        extra = ("; Corollary 1's hypothesis holds (" + "; ".join(c.statement for c in c1) + ")") if c1 else ""
        return NonlinearStability(
            "unstable (suggested)",
            f"V_p has no minimum: on the centre directions its leading form {lead} (degree {centre.leading_degree}) "
            f"takes values down to {centre.minimum:.4g} on the unit sphere{extra}. Not a proof: the gyroscopic "
            f"coupling pB keeps Lyapunov's instability theorems from applying, and Corollary 1 as printed is not "
            f"sufficient",
            False, nf, centre, cors)
    return NonlinearStability(
        "degenerate (undecided)",
        f"V_p on the centre directions is {centre.kind} to degree {centre.leading_degree or centre.series.ring.order} "
        f"({lead or '0'}): higher order or a family of equilibria decides",
        False, nf, centre, cors)
