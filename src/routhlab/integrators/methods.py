"""The methods: the paper's discrete Routh scheme, the variational midpoint rule, its
symmetric compositions of orders 4, 6 and 8, Gauss–Legendre variational collocation (order
2s), the trapezoidal (Lobatto IIIA–IIIB) discrete Routhian, the unreduced midpoint, and the
reference. Each is a scheme page in ``kernels/`` plus its coefficients."""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache, partial

import numpy as np

from .base import Coefficients, Method

__all__ = ["DiscreteRouth", "Midpoint", "Composition", "GaussLegendre", "gauss_legendre_tableau",
           "Trapezoid", "UnreducedMidpoint", "Reference", "METHODS", "get_method"]

#: The paper's scheme (eqs. 38–45, 83): R_d(x_n, x_{n+1}) = Δt[½vᵀh(x_n)v + pA(x_n)·v − V_p(x_n)],
#: v = (x_{n+1} − x_n)/Δt. Symplectic, first order, not symmetric.
DiscreteRouth = Method("discrete_routh", "DiscreteRouth", "reduced", "discrete_routh", 1, False, True,
                       "Sanyal, Bloch & McClamroch 2004, eqs. (38)-(45), (83)")

#: L_d = Δt R((x₀+x₁)/2, (x₁−x₀)/Δt): symmetric, symplectic, order 2.
Midpoint = Method("midpoint", "Midpoint", "reduced", "midpoint", 2, True, True, "Marsden & West 2001, §2.6")

#: L_d = ½Δt [R(x₀, v) + R(x₁, v)]: the Lobatto IIIA–IIIB pair (Störmer–Verlet for separable
#: systems); symmetric, symplectic, order 2; Newton on first derivatives only.
Trapezoid = Method("trapezoid", "Trapezoid", "reduced", "trapezoid", 2, True, True,
                   "Marsden & West 2001, §2.6.5; Hairer, Lubich & Wanner 2006, §VI.6.3 (Lobatto IIIA–IIIB)")

_TRIPLE = 1.0 / (2.0 - 2.0 ** (1.0 / 3.0))
#: Symmetric compositions of the midpoint rule. Order 4: the triple jump (Yoshida 1990,
#: Suzuki 1990); orders 6 and 8: Kahan & Li 1997, as tabulated in Hairer, Lubich & Wanner,
#: Geometric Numerical Integration (2006), §V.3.2, eqs. (3.11) (p6s9) and (3.12) (p8s15).
_P6S9 = (0.39216144400731413928, 0.33259913678935943860, -0.70624617255763935981, 0.08221359629355080023,
         0.79854399093482996340)
_P8S15 = (0.74167036435061295345, -0.40910082580003159400, 0.19075471029623837995, -0.57386247111608226666,
          0.29906418130365592384, 0.33462491824529818378, 0.31529309239676659663, -0.79688793935291635402)


def _sym(half):
    return tuple(half) + tuple(reversed(half[:-1]))


COMPOSITIONS = {
    4: ((_TRIPLE, -(2.0 ** (1.0 / 3.0)) * _TRIPLE, _TRIPLE), "Yoshida 1990 / Suzuki 1990 (triple jump)"),
    6: (_sym(_P6S9), "Kahan & Li 1997, p6s9 (HLW §V.3.2, eq. 3.11)"),
    8: (_sym(_P8S15), "Kahan & Li 1997, p8s15 (HLW §V.3.2, eq. 3.12)"),
}


def Composition(order: int = 4) -> Method:
    """The symmetric composition of :data:`Midpoint` of the given order (4, 6 or 8)."""
    if order not in COMPOSITIONS:
        raise ValueError(f"Composition(order={order!r}): order must be 4, 6 or 8")
    g, ref = COMPOSITIONS[order]
    return Method(f"composition{order}", f"Composition{order}", "reduced", "midpoint", order, True, True, ref,
                  Coefficients.composition(g))


def legendre_nodes(s: int, coef):
    """The zeros of P_s(2t − 1) (``coef``: its coefficients, highest degree first) at the working
    precision: Newton's method from NumPy's double-precision Gauss nodes, three or four steps each.
    mpmath's ``polyroots`` gave the same doubles but took 0.2 s of every import for seven methods
    (tests/test_integrators.py compares the two)."""
    import mpmath as mp

    out = []
    for t0 in sorted((np.polynomial.legendre.leggauss(s)[0] + 1.0) / 2.0):
        t = mp.mpf(float(t0))
        for _ in range(60):
            p, dp = mp.polyval(coef, t, derivative=True)
            d = p / dp
            t -= d
            if abs(d) <= mp.mpf(10) ** (8 - mp.mp.dps):
                break
        out.append(t)
    return out


@lru_cache(maxsize=None)
def gauss_legendre_tableau(s: int):
    """(c, A, b, A², E) of the s-stage Gauss–Legendre collocation method (Butcher 1964; Hairer,
    Lubich & Wanner, GNI §II.1.3), computed in 50-digit arithmetic (mpmath) and rounded once: c
    the zeros of the shifted Legendre polynomial P_s(2t − 1), a_ij = ∫₀^{c_i} ℓ_j, b_j = ∫₀¹ ℓ_j;
    A² for the Newton matrix, E_ji = ℓ_i(1 + c_j) for the next step's start. Cached: do not modify."""
    import mpmath as mp

    with mp.workdps(50):
        # P_s(2t − 1) = Σ_k (−1)^{s+k} C(s, k) C(s+k, k) t^k (Rodrigues), highest degree first
        coef = [(-1) ** (s + k) * mp.binomial(s, k) * mp.binomial(s + k, k) for k in range(s, -1, -1)]
        c = legendre_nodes(s, coef)
        A = [[None] * s for _ in range(s)]
        b = [None] * s
        for j in range(s):
            lj = [mp.mpf(1)]                      # ℓ_j, ascending coefficients
            for m in range(s):
                if m != j:
                    d = c[j] - c[m]
                    lj = [(lj[k - 1] if k > 0 else 0) / d - (lj[k] * c[m] / d if k < len(lj) else 0)
                          for k in range(len(lj) + 1)]
            def integral(t):
                return sum(a * t ** (k + 1) / (k + 1) for k, a in enumerate(lj))
            b[j] = integral(mp.mpf(1))
            for i in range(s):
                A[i][j] = integral(c[i])
        # the Newton start: the stage polynomial through (c_i, V_i) at the next step's nodes 1 + c_j
        E = [[mp.fprod((1 + c[j] - c[m]) / (c[i] - c[m]) for m in range(s) if m != i) for i in range(s)]
             for j in range(s)]
        A2 = [[mp.fsum(A[i][k] * A[k][j] for k in range(s)) for j in range(s)] for i in range(s)]
        f = lambda rows: np.array([[float(v) for v in r] for r in rows])
        return np.array([float(v) for v in c]), f(A), np.array([float(v) for v in b]), f(A2), f(E)


def _eigen_blocks(A):
    """The Newton matrix I⊗h + dt A⊗K − dt² A²⊗S is block-diagonalised by the eigenvectors of
    A = TΛT⁻¹ (Butcher 1976; Hairer & Wanner, Solving ODEs II §IV.8): one complex N×N block
    h + dt λK − dt²λ²S per eigenvalue, and one per conjugate pair suffices for a real residual.
    Returns lam (m, 3) and t (m, 4, s) of :class:`Coefficients`."""
    lam, T = np.linalg.eig(A)
    Ti = np.linalg.inv(T)
    keep = [k for k in range(len(lam)) if lam[k].imag > 1e-14 or abs(lam[k].imag) <= 1e-14]
    rows, blocks = [], []
    for k in keep:
        real = abs(lam[k].imag) <= 1e-14
        rows.append([lam[k].real, 0.0 if real else lam[k].imag, 1.0 if real else 2.0])
        blocks.append([T[:, k].real, T[:, k].imag, Ti[k, :].real, Ti[k, :].imag])
    return np.ascontiguousarray(rows, dtype=float), np.ascontiguousarray(blocks, dtype=float)


def GaussLegendre(stages: int = 4) -> Method:
    """s-stage Gauss–Legendre variational collocation of the Routhian: symmetric, symplectic,
    order 2s (Marsden & West 2001, §2.6.6; Hairer, Lubich & Wanner, GNI §VI.6.3: the
    variational form of the symplectic Gauss collocation). Stage equations solved by
    simplified Newton (one Jacobian per step); started from the previous step's collocation
    polynomial (GNI §VIII.6.1)."""
    if not (isinstance(stages, (int, np.integer)) and 1 <= stages <= 12):
        raise ValueError(f"GaussLegendre(stages={stages!r}): stages must be an integer from 1 to 12")
    s = int(stages)
    c, A, b, A2, E = gauss_legendre_tableau(s)
    co = Coefficients(np.ones(1), c.copy(), b.copy(), A.copy(), E.copy(), *_eigen_blocks(A))
    return Method(f"gauss{2 * s}", f"Gauss{2 * s}", "reduced", "gauss", 2 * s, True, True,
                  f"{s}-stage Gauss–Legendre collocation (order {2 * s}): Marsden & West 2001 §2.6.6; "
                  "Hairer, Lubich & Wanner 2006 §VI.6.3", co)


#: The variational midpoint of the unreduced Lagrangian in q = (r, ν, attitude, shape…): an
#: independent cross-check of the reduced methods (it conserves p = π_ν to rounding).
UnreducedMidpoint = Method("unreduced_midpoint", "UnreducedMidpoint", "full", "unreduced", 2, True, True,
                           "Marsden & West 2001; Noether: the ν-momentum is an exact invariant")

#: SciPy DOP853 on the unreduced Euler–Lagrange equations (test oracle).
Reference = Method("reference", "Reference", "reference", "", 8, False, False, "Hairer, Nørsett & Wanner, DOP853")

class _Registry(Mapping):
    """Name → Method, each built on first use: a Gauss tableau is computed in 50-digit arithmetic
    (mpmath), which a process that uses no Gauss method should not pay for at import (issue 15)."""

    def __init__(self, makers: dict):
        self._makers, self._made = makers, {}

    def __getitem__(self, name: str) -> Method:
        if name not in self._made:
            self._made[name] = self._makers[name]()
        return self._made[name]

    def __contains__(self, name) -> bool:
        return name in self._makers

    def __iter__(self):
        return iter(self._makers)

    def __len__(self) -> int:
        return len(self._makers)

    def __repr__(self) -> str:
        return f"METHODS({', '.join(self._makers)})"


METHODS = _Registry({
    "discrete_routh": lambda: DiscreteRouth, "paper": lambda: DiscreteRouth,
    "midpoint": lambda: Midpoint,
    "trapezoid": lambda: Trapezoid,
    **{f"composition{k}": partial(Composition, k) for k in (4, 6, 8)},
    # named by order, as the compositions: gaussN has N/2 stages (gauss2 is the midpoint rule)
    **{f"gauss{2 * s}": partial(GaussLegendre, s) for s in (1, 2, 3, 4, 5, 6, 8)},
    "unreduced_midpoint": lambda: UnreducedMidpoint,
    "reference": lambda: Reference,
})


def get_method(method) -> Method:
    """A :class:`Method` from itself or its name (case and '-' insensitive)."""
    if isinstance(method, Method):
        return method
    key = str(method).lower().replace("-", "_")
    if key not in METHODS:
        raise ValueError(f"simulate(method={method!r}): unknown method; expected one of {sorted(METHODS)}")
    return METHODS[key]
