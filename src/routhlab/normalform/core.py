"""Normal forms of polynomial Hamiltonians and of the reduced Hamiltonian at a relative equilibrium.

``normal_form(H)`` takes a Poly in real canonical variables (q, p) with an equilibrium at the
origin; ``equilibrium_normal_form(model, x_e, p, order)`` expands the model's reduced
Hamiltonian in canonical (x, y) about x_e (:mod:`.expansion`) and normalises it. Both return a
:class:`NormalForm`: Z in complex normal coordinates (ξ, η on elliptic pairs, (Q, P) on the
others), its real and action–angle forms, the generators, the near-identity map and its
inverse, the resonances, the degree of resonance (Def. 1) and residual / remainder checks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property
from typing import Callable

import numpy as np

from .birkhoff import BirkhoffResult, birkhoff
from .linear import LinearNormalForm, NormalFormError, linear_normal_form, pair_complexification
from .poly import QI, Poly, compose_linear, ring


@dataclass
class NormalForm:
    """A computed normal form (see the module docstring); ``L`` maps ζ (complex normal) to z − z_e."""

    order: int
    linear: LinearNormalForm
    result: BirkhoffResult
    z_e: np.ndarray
    L: np.ndarray
    hamiltonian: Callable | None = None
    names: tuple = ()
    meta: dict = field(default_factory=dict)

    # ----- basic facts
    @property
    def n(self) -> int:
        return self.linear.n

    @property
    def Z(self) -> Poly:
        return self.result.Z

    @property
    def kinds(self) -> tuple:
        return self.linear.kinds

    @property
    def frequencies(self) -> np.ndarray:
        return self.linear.frequencies

    @property
    def krein(self) -> np.ndarray:
        return np.array([s if k == "elliptic" else 0.0 for k, s in zip(self.kinds, self.linear.signs)])

    def resonances(self) -> list[tuple]:
        return self.result.resonances()

    def degree_of_resonance(self, order: int | None = None) -> int:
        return self.result.degree_of_resonance(order)

    # ----- coordinates
    def to_physical(self, zeta) -> np.ndarray:
        """z = z_e + L ζ (real part; ζ complex normal coordinates, C-real)."""
        z = np.asarray(zeta) @ self.L.T
        return self.z_e + z.real

    def from_physical(self, z) -> np.ndarray:
        return (np.asarray(z, float) - self.z_e) @ np.linalg.inv(self.L).T

    def real_to_complex(self, w) -> np.ndarray:
        """Real normal coordinates (Q, P) → ζ."""
        return np.asarray(w, dtype=complex) @ self._complexify

    @cached_property
    def _complexify(self):
        """inv(C)ᵀ of :func:`pair_complexification` (built and inverted once: Corollary 1's sphere search
        calls real_to_complex ~10⁴ times, and the inversion was half its time)."""
        return np.linalg.inv(pair_complexification(self.kinds)).T

    @cached_property
    def _T(self):
        return self.result.transformation()

    @cached_property
    def _Tinv(self):
        return self.result.inverse_transformation()

    def transform(self, zeta_new) -> np.ndarray:
        """ζ_old = T(ζ_new): Z(ζ_new) = H(ζ_old) + O(order+1)."""
        z = np.asarray(zeta_new, dtype=complex)
        return np.stack([t(z) for t in self._T], axis=-1)

    def inverse(self, zeta_old) -> np.ndarray:
        z = np.asarray(zeta_old, dtype=complex)
        return np.stack([t(z) for t in self._Tinv], axis=-1)

    # ----- checks
    def residual(self, w_real) -> np.ndarray:
        """H(T(ζ)) − Z(ζ) at real normal-form points w = (Q, P) (ζ = their complexification)."""
        if self.hamiltonian is None:
            raise NormalFormError("NormalForm.residual: no Hamiltonian function was attached")
        zeta = self.real_to_complex(np.atleast_2d(w_real))
        z = self.to_physical(self.transform(zeta))
        Hz = np.array([self.hamiltonian(v) for v in z])
        return Hz - self.Z(zeta).real

    def remainder(self, radius: float, samples: int = 200, seed: int = 0) -> float:
        """max |H ∘ T − Z| over random points of the polydisc |(Qⱼ, Pⱼ)| = radius (its boundary)."""
        rng = np.random.default_rng(seed)
        n = self.n
        ang = rng.uniform(0, 2 * np.pi, size=(samples, n))
        rad = radius * np.ones((samples, n))
        w = np.concatenate([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
        return float(np.max(np.abs(self.residual(w))))

    # ----- presentations
    def real_form(self) -> Poly:
        """Z in real normal coordinates (Q, P) (imaginary rounding removed)."""
        C = pair_complexification(self.kinds)
        Cinv = np.linalg.inv(C)
        exact = self.Z.dtype == object
        if exact:
            Cinv = _exact_complexification(self.kinds, inverse=True)
        Zr = compose_linear(self.Z, Cinv)
        if exact:
            for d, p in enumerate(Zr.parts):
                if p is not None:
                    if any(c.im for c in p if isinstance(c, QI)):
                        raise NormalFormError("real_form: the normal form is not C-real (a bug)")
                    Zr.parts[d] = np.array([c.re if isinstance(c, QI) else Fraction(c) for c in p], dtype=object)
            return Zr
        return Zr.astype(complex).real()

    def action_terms(self, tol: float = 1e-12) -> list[dict]:
        """Z as Σ c · Πⱼ Iⱼ^{(aⱼ+bⱼ)/2} e^{i k·φ} on elliptic pairs (ξ = √(2I)e^{iφ}, η = (i/2)√(2I)e^{−iφ}).

        Each entry: ``actions`` (the half-integer powers of I per elliptic pair), ``angles`` k,
        ``other`` (the exponents of the non-elliptic variables) and ``coefficient``.
        """
        n = self.n
        ell = [j for j, k in enumerate(self.kinds) if k == "elliptic"]
        out = []
        for e, c in self.Z.terms(tol).items():
            c = complex(c)
            powers, kvec = [], []
            for j in ell:
                a, b = e[j], e[n + j]
                c *= 2 ** ((a + b) / 2) * (0.5j) ** b
                powers.append((a + b) / 2)
                kvec.append(a - b)
            other = tuple(e[j] for j in range(n) if j not in ell) + tuple(e[n + j] for j in range(n) if j not in ell)
            out.append({"actions": tuple(powers), "angles": tuple(kvec), "other": other, "coefficient": c})
        return out

    def action_polynomial(self, tol: float = 1e-12) -> dict:
        """The angle-free part restricted to elliptic pairs: {I-exponents: real coefficient}."""
        poly = {}
        for t in self.action_terms(tol):
            if any(t["angles"]) or any(t["other"]):
                continue
            key = tuple(int(round(a)) for a in t["actions"])
            poly[key] = poly.get(key, 0.0) + t["coefficient"].real
        return poly

    def twist(self) -> np.ndarray:
        """∂²Z/∂Iⱼ∂Iₖ at I = 0 (the quadratic part of the action polynomial; elliptic pairs)."""
        ell = [j for j, k in enumerate(self.kinds) if k == "elliptic"]
        m = len(ell)
        A = np.zeros((m, m))
        for e, c in self.action_polynomial().items():
            if sum(e) != 2:
                continue
            idx = [i for i, k in enumerate(e) for _ in range(k)]
            if idx[0] == idx[1]:
                A[idx[0], idx[0]] = 2 * c
            else:
                A[idx[0], idx[1]] = A[idx[1], idx[0]] = c
        return A

    def terms(self, tol: float = 1e-12) -> list[dict]:
        """Z's real normal-form terms as JSON-able records {exponents, coefficient}."""
        Zr = self.real_form()
        out = []
        for e, c in Zr.terms().items():
            v = float(c)
            if abs(v) > tol or Zr.dtype == object:
                out.append({"exponents": list(e), "coefficient": v if Zr.dtype != object else str(c)})
        return out

    def format(self, tol: float = 1e-9, max_terms: int = 60) -> str:
        """Z as a readable polynomial in (Q₁…, P₁…); terms below ``tol`` × the largest of their degree are hidden."""
        n = self.n
        names = [f"Q{j + 1}" for j in range(n)] + [f"P{j + 1}" for j in range(n)]
        Zr = self.real_form()
        parts = []
        big = {d: Zr.norm(d) for d in Zr.degrees()}
        for e, c in sorted(Zr.terms().items(), key=lambda kv: (sum(kv[0]), kv[0])):
            if sum(e) == 0 or (Zr.dtype != object and abs(float(c)) <= tol * big.get(sum(e), 0.0)):
                continue
            mon = "·".join(f"{names[v]}^{k}" if k > 1 else names[v] for v, k in enumerate(e) if k)
            parts.append(f"{float(c):+.6g}·{mon}" if Zr.dtype != object else f"+({c})·{mon}")
        more = f" … ({len(parts) - max_terms} more)" if len(parts) > max_terms else ""
        return " ".join(parts[:max_terms]) + more


def _exact_complexification(kinds, inverse: bool = False):
    """pair_complexification as an exact object matrix: (Q, P) = C (ξ, η) with Q = ξ/2 − iη,
    P = η − iξ/2; inverse: ξ = Q + iP, η = (i/2)Q + ½P. Identity on non-elliptic pairs."""
    n = len(kinds)
    half = Fraction(1, 2)
    block = ((QI(1), QI(0, 1), QI(0, half), QI(half)) if inverse else
             (QI(half), QI(0, -1), QI(0, -half), QI(1)))
    C = np.empty((2 * n, 2 * n), dtype=object)
    C[:] = QI(0)
    for j, k in enumerate(kinds):
        if k == "elliptic":
            C[j, j], C[j, n + j], C[n + j, j], C[n + j, n + j] = block
        else:
            C[j, j] = C[n + j, n + j] = QI(1)
    return C


def _lam(linear: LinearNormalForm, exact: bool):
    lam = []
    for k, w, s in zip(linear.kinds, linear.frequencies, linear.signs):
        if k == "elliptic":
            lam.append(QI(0, -Fraction(w) * int(s)) if exact else -1j * s * w)
        elif k == "hyperbolic":
            lam.append(QI(Fraction(w)) if exact else complex(w))
        else:
            lam.append(QI(0) if exact else 0j)
    return lam


def normal_form(H: Poly, order: int | None = None, tol: float = 1e-5, resonance_tol: float = 1e-9) -> NormalForm:
    """The Birkhoff(–Gustavson) normal form of a polynomial Hamiltonian with an equilibrium at 0.

    ``H`` is a Poly in real canonical variables (q₁…qₙ, p₁…pₙ). Exact (Fraction) coefficients
    whose quadratic part is already Σ ½ωⱼ(qⱼ² + pⱼ²) with rational ωⱼ are normalised in exact
    Gaussian-rational arithmetic; anything else in floating point.
    """
    if not isinstance(H, Poly):
        raise NormalFormError(f"normal_form(H=...): expected a routhlab Poly (got {type(H).__name__}); "
                              f"build it with Poly.from_terms(ring(2n, order), {{exponents: coefficient}})")
    if H.ring.nv % 2:
        raise NormalFormError(f"normal_form(H=...): need an even number of canonical variables (got {H.ring.nv})")
    N = H.ring.order if order is None else order
    if N < 2 or N > H.ring.order:
        raise NormalFormError(f"normal_form(order={order}): the order must be between 2 and the ring's {H.ring.order}")
    from .expansion import gradient_from_series, hessian_from_series
    g = gradient_from_series(H)
    if np.max(np.abs(g)) > 1e-10 * max(1.0, H.norm()):
        raise NormalFormError(f"normal_form(H=...): the origin is not an equilibrium (gradient {np.round(g.real, 12).tolist()}); "
                              f"shift the variables to the equilibrium first")
    S = hessian_from_series(H).real
    n = H.ring.nv // 2
    exact = H.dtype == object and _exact_diagonal(H, n)
    if exact:
        diag = [Fraction(_coef(H, _unit2(n, j))) * 2 for j in range(n)]
        lin = LinearNormalForm(np.eye(2 * n), tuple("elliptic" for _ in range(n)), np.array([float(d) for d in diag]),
                               np.ones(n), np.linalg.eigvals(np.array([[0, 1], [-1, 0]])))
        Hc = compose_linear(H, _exact_complexification(lin.kinds))
        lam = [QI(0, -d) for d in diag]
        L = pair_complexification(lin.kinds)
    else:
        lin = linear_normal_form(S, tol)
        L = lin.T @ pair_complexification(lin.kinds)
        Hc = compose_linear(H.astype(float) if H.dtype == object else H, L)
        lam = _lam(lin, False)
    R2 = H.ring if N == H.ring.order else ring(H.ring.nv, N)
    if R2 is not H.ring:
        Hc = Poly(R2, Hc.parts[:N + 1], Hc.dtype)
    res = birkhoff(Hc, lam, lin.kinds, lin.signs, resonance_tol)
    Hf = H.astype(float) if H.dtype == object else H
    return NormalForm(N, lin, res, np.zeros(2 * n), L, hamiltonian=lambda z: float(np.real(Hf(z))))


def _unit2(n, j):
    e = [0] * (2 * n)
    e[j] = 2
    return tuple(e)


def _coef(H, e):
    return H.terms().get(tuple(e), 0)


def _exact_diagonal(H, n) -> bool:
    t = H.parts[2]
    if t is None:
        return False
    terms = {e: c for e, c in H.terms().items() if sum(e) == 2}
    for e, c in terms.items():
        idx = [v for v, k in enumerate(e) if k]
        if len(idx) != 1:
            return False
    for j in range(n):
        a = terms.get(_unit2(n, j), 0)
        b = terms.get(_unit2(n, n + j), 0)
        if a != b or not a or Fraction(a) < 0:
            return False
    return True


def equilibrium_normal_form(model, x_e, p: float, order: int = 4, tol: float = 1e-5,
                            resonance_tol: float = 1e-9) -> NormalForm:
    """Normal form of the reduced Hamiltonian H(x, y) (canonical, docs/mechanics.md) about x_e at momentum p."""
    from .expansion import canonical_equilibrium, gradient_from_series, hamiltonian_series, hessian_from_series
    from ..mechanics import mechanics
    if not isinstance(order, int) or order < 2:
        raise NormalFormError(f"equilibrium_normal_form(order={order!r}): the order must be an integer ≥ 2")
    x_e = np.asarray(x_e, float)
    n = model.n
    dirs = mechanics(model).reduce(p).singular_directions(x_e)
    if dirs:        # the Hamiltonian H(x, y) needs h⁻¹: explain the chart as relative_equilibria does
        d = dirs[0]
        raise NormalFormError(
            f"equilibrium_normal_form(x_e={x_e.tolist()}): the reduced metric h is singular here (null direction "
            f"{np.round(d.vector, 6).tolist()}: {d.text}); the reduced Hamiltonian is not defined, so there is "
            "no normal form — regularise the model (hinge_mass, link_mass) or lock the hinge "
            "(relative_equilibria(..., lock='hinge') gives the rigid model there)")
    H2 = hamiltonian_series(model, x_e, p, 2)
    g = gradient_from_series(H2).real
    S = hessian_from_series(H2).real
    scale = max(np.max(np.abs(S)), 1e-300)
    if np.max(np.abs(g)) > 1e-7 * scale:
        raise NormalFormError(f"equilibrium_normal_form(x_e={x_e.tolist()}, p={p}): not an equilibrium of the reduced "
                              f"dynamics (∇H = {g.tolist()}); pass an x from rl.relative_equilibria")
    lin = linear_normal_form(S, tol)
    L = lin.T @ pair_complexification(lin.kinds)
    Hc = hamiltonian_series(model, x_e, p, order, L)
    res = birkhoff(Hc, _lam(lin, False), lin.kinds, lin.signs, resonance_tol)
    red = mechanics(model).reduce(p)
    z_e = canonical_equilibrium(model, x_e, p)
    return NormalForm(order, lin, res, z_e, L, hamiltonian=lambda z: red.hamiltonian(z[:n], z[n:]),
                      names=tuple(model.coordinates), meta={"p": p, "x_e": x_e, "gradient": g})
