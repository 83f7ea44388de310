"""One SymPy derivation per model: metric blocks, potential, Routh-reduced quantities, LaTeX.

The single source of truth for every number routhlab computes about a model. Parameters
(masses, lengths, μ, inertias, stiffnesses) enter as symbols — equal values share one
symbol, so the hinged pair reads in the paper's m, l, μ — and :meth:`Symbolic.numeric`
substitutes their values for code generation.

Planar vectors are kept as sums ``Σ c·u(φ)``; inner products are then
``Σ cₐ c_b cos(φₐ − φ_b)``, which gives the compact trigonometric forms of the paper
directly instead of expanded products of sines and cosines.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import sympy as sp

from ..model.core import Angle, Lamina, Model, Polygon, Rod

__all__ = ["Symbolic", "derive"]

def _display_names(slots: list, symbols: list) -> dict:
    """Substitution slot symbol → display symbol: equal values of a kind share one symbol
    (m, m_2, …; l, l_2, …), rest angles become exact numbers, and a coordinate inertia that
    equals a tip mass times a segment length squared is written m·l² (the paper's print)."""
    by_kind: dict[str, dict[float, sp.Symbol]] = {}
    sub: dict = {}
    for (kind, _, value), sym in zip(slots, symbols):
        if kind == "theta0":
            sub[sym] = _nice(value)
            continue
        if kind == "Ic":
            continue
        table = by_kind.setdefault(kind, {})
        if value not in table:
            base = {"mu": "mu", "m": "m", "l": "l", "I": "I", "k": "k", "J": "J"}[kind]
            table[value] = sp.Symbol(base if not table else f"{base}_{len(table) + 1}", real=True,
                                     positive=kind != "J")
        sub[sym] = table[value]
    for (kind, _, value), sym in zip(slots, symbols):
        if kind != "Ic":
            continue
        match = None
        for mv, ms in by_kind.get("m", {}).items():
            for lv, ls in by_kind.get("l", {}).items():
                if abs(mv * lv**2 - value) <= 1e-15 * value:
                    match = ms * ls**2
        if match is None:
            table = by_kind.setdefault("Ic", {})
            if value not in table:
                table[value] = sp.Symbol("I_c" if not table else f"I_c{len(table) + 1}", positive=True)
            match = table[value]
        sub[sym] = match
    return sub


def _vec_dot(a, b):
    return sp.Add(*[ca * cb * sp.cos(pa - pb) for ca, pa in a for cb, pb in b])


def _vec_diff(a, s):
    out = []
    for c, phi in a:
        dc = sp.diff(c, s)
        if dc != 0:
            out.append((dc, phi))
        dphi = sp.diff(phi, s)
        if dphi != 0:
            out.append((c * dphi, phi + sp.pi / 2))
    return out


def _rot90(a):
    return [(c, phi + sp.pi / 2) for c, phi in a]


@dataclass(frozen=True, eq=False)
class Symbolic:
    """The symbolic mechanics of a model.

    Attributes: ``x`` (reduced coordinate symbols), ``xdot``, ``nu``, ``nudot``, ``p``
    (momentum symbol), ``slot_symbols`` (one symbol per entry of ``model.slots()``; every
    expression below is written in them), ``positions`` (orbit-frame position of each mass,
    as (X, Y)), ``gxx`` (n×n), ``gxn`` (n×1), ``gnn``, ``V``.
    """

    model: Model
    x: tuple
    xdot: tuple
    nu: sp.Symbol
    nudot: sp.Symbol
    p: sp.Symbol
    slot_symbols: tuple
    positions: tuple
    gxx: sp.Matrix
    gxn: sp.Matrix
    gnn: sp.Expr
    V: sp.Expr

    # ----------------------------------------------------------------- full system
    @cached_property
    def q(self) -> tuple:
        return (self.x[0], self.nu) + tuple(self.x[1:])

    @cached_property
    def qdot(self) -> tuple:
        return (self.xdot[0], self.nudot) + tuple(self.xdot[1:])

    @cached_property
    def M(self) -> sp.Matrix:
        """Full inertia matrix in q = (r, ν, attitude, shape…) order (paper eq. 49)."""
        n = len(self.x)
        idx = [0] + list(range(2, n + 1))
        M = sp.zeros(n + 1, n + 1)
        for a, i in enumerate(idx):
            for b, j in enumerate(idx):
                M[i, j] = self.gxx[a, b]
            M[i, 1] = M[1, i] = self.gxn[a]
        M[1, 1] = self.gnn
        return M

    @cached_property
    def kinetic(self) -> sp.Expr:
        qd = sp.Matrix(self.qdot)
        return (qd.T * self.M * qd)[0, 0] / 2

    @cached_property
    def lagrangian(self) -> sp.Expr:
        return self.kinetic - self.V

    @cached_property
    def energy(self) -> sp.Expr:
        """E = T + V (paper eq. 48)."""
        return self.kinetic + self.V

    @cached_property
    def momentum(self) -> sp.Expr:
        """p = ∂L/∂ν̇ (paper eqs. 5, 47)."""
        return sp.expand((self.M[1, :] * sp.Matrix(self.qdot))[0, 0])

    @cached_property
    def grad_V(self) -> sp.Matrix:
        """∂V/∂q (paper eq. 50); the ν entry is zero."""
        return sp.Matrix([sp.diff(self.V, s) for s in self.q])

    # ------------------------------------------------------------- Routh reduction
    @cached_property
    def connection(self) -> sp.Matrix:
        """A = g_xν / g_νν (paper eqs. 11, 67)."""
        return self.gxn / self.gnn

    @cached_property
    def reduced_metric(self) -> sp.Matrix:
        """h = g_xx − g_xν g_xνᵀ / g_νν (paper eqs. 12, 65–66)."""
        return self.gxx - self.gxn * self.gxn.T / self.gnn

    @cached_property
    def curvature(self) -> sp.Matrix:
        """B_ij = ∂A_i/∂x_j − ∂A_j/∂x_i (paper eq. 13)."""
        A = self.connection
        n = len(self.x)
        return sp.Matrix(n, n, lambda i, j: sp.diff(A[i], self.x[j]) - sp.diff(A[j], self.x[i]))

    @cached_property
    def amended_potential(self) -> sp.Expr:
        """V_p = V + p² / (2 g_νν) (paper eq. 69)."""
        return self.V + self.p**2 / (2 * self.gnn)

    @cached_property
    def amended_potential_gradient(self) -> sp.Matrix:
        return sp.Matrix([sp.diff(self.amended_potential, s) for s in self.x])

    @cached_property
    def params(self) -> dict:
        """slot symbol → value."""
        return {s: v for s, (_, _, v) in zip(self.slot_symbols, self.model.slots())}

    @cached_property
    def display(self) -> dict:
        """slot symbol → the symbol shown in closed forms (m, l, μ … shared by equal values)."""
        return _display_names(self.model.slots(), list(self.slot_symbols))

    @cached_property
    def display_values(self) -> dict:
        """display symbol → value, for the symbols that closed forms print."""
        out = {}
        for s, (kind, _, v) in zip(self.slot_symbols, self.model.slots()):
            d = self.display[s]
            if isinstance(d, sp.Symbol):
                out[d] = v
        return out

    def numeric(self, expr):
        """``expr`` with the parameter values substituted."""
        return expr.xreplace(self.params) if hasattr(expr, "xreplace") else expr

    # -------------------------------------------------------------------- printing
    def closed_forms(self, simplify: bool = True) -> dict:
        """The model's closed forms, name → SymPy object.

        Blocks of M, V and g_νν are simplified entry by entry; h, A and V_p are then written
        in the paper's structure (g_xx − g_xν g_xνᵀ/g_νν, g_xν/g_νν, V + p²/2g_νν) from
        those simplified pieces, and B in full (cancelled, trigonometrically simplified).
        ``simplify=False`` (automatic for n > 3) skips the expensive simplifications.
        """
        full = simplify and len(self.x) <= 3
        simp0 = _simplifier(full)
        disp = self.display

        def simp(e):
            return simp0(sp.sympify(e).xreplace(disp))

        M = self.M.applyfunc(simp)
        n = len(self.x)
        idx = [0] + list(range(2, n + 1))
        gxn = sp.Matrix([M[i, 1] for i in idx])
        gnn = M[1, 1]
        h = sp.Matrix(n, n, lambda a, b: sp.factor_terms(M[idx[a], idx[b]] - gxn[a] * gxn[b] / gnn))
        V = simp(self.V)
        return {
            "M": M,
            "V": V,
            "p": simp(self.momentum) if full else self.momentum,
            "g_nunu": gnn,
            "A": gxn / gnn,
            "h": h,
            "B": self.curvature.applyfunc(simp),
            "V_p": V + self.p**2 / (2 * gnn),
        }


def _simplifier(full: bool):
    def simp(e):
        e = sp.sympify(e)
        if full:
            e = sp.factor_terms(sp.trigsimp(sp.cancel(sp.together(e))))
        else:
            e = sp.factor_terms(e)
        return e
    return simp


def derive(model: Model) -> Symbolic:
    """Derive the symbolic mechanics of ``model`` (metric blocks and V), in
    one symbol per parameter slot (``model.slots()``)."""
    names = model.coordinates
    # SymPy's printers turn "alpha" into α and a "dot" suffix into an accent (α̇, \dot{\alpha}).
    x = tuple(sp.Symbol(c, real=True) if c != "r" else sp.Symbol("r", positive=True) for c in names)
    xdot = tuple(sp.Symbol(f"{c}dot", real=True) for c in names)
    sym = dict(zip(names, x))
    nu, nudot, p = sp.Symbol("nu", real=True), sp.Symbol("nudot", real=True), sp.Symbol("p", real=True)
    slots = model.slots()
    slot_syms = tuple(sp.Symbol(f"P_{k}", real=True, positive=kind not in ("theta0", "J", "v"))
                      for k, (kind, _, _) in enumerate(slots))     # a lamina's Jxy, a vertex may be ≤ 0
    it = iter(slot_syms)
    mu = next(it)

    def angle(a: Angle):
        e = sp.Add(*[sp.nsimplify(c) * sym[k] for k, c in a.coefficients.items()])
        return e + _nice(a.offset)

    r = x[0]
    positions = []
    vectors = []
    for pm in model.masses:
        m = next(it)
        if pm.expression is not None:
            X, Y = (sp.sympify(e).xreplace({sp.Symbol(k): sym[k] for k in names}) for e in pm.expression)
            vec = [(r + X, sp.Integer(0)), (Y, sp.pi / 2)]
        else:
            vec = [(r, sp.Integer(0))] + [(next(it), angle(s.angle)) for s in pm.path]
        shape = None
        if isinstance(pm.shape, Rod):
            shape = ("rod", next(it), angle(pm.shape.angle))
        elif isinstance(pm.shape, Lamina):
            shape = ("lamina", (next(it), next(it), next(it)), angle(pm.shape.angle), pm.shape.order)
        elif isinstance(pm.shape, Polygon):
            shape = ("polygon", [(next(it), next(it)) for _ in pm.shape.vertices], angle(pm.shape.angle))
        vectors.append((m, vec, shape))
    n = len(x)
    gxx = sp.zeros(n, n)
    gxn = sp.zeros(n, 1)
    gnn = sp.Integer(0)
    V = sp.Integer(0)
    bodies = []
    for m, vec, shape in vectors:
        dv = [_vec_diff(vec, s) for s in x]
        Jy = _rot90(vec)
        for i in range(n):
            for j in range(i, n):
                gxx[i, j] += m * _vec_dot(dv[i], dv[j])
            gxn[i] += m * _vec_dot(dv[i], Jy)
        y2 = _vec_dot(vec, vec)
        gnn += m * y2
        if shape is None:
            V += -mu * m / sp.sqrt(y2)
        elif shape[0] == "rod":
            V += _rod_potential(mu, m, vec, shape[1], shape[2])
            bodies.append((m * shape[1] ** 2 / 12, shape[2]))
        elif shape[0] == "lamina":
            V += _lamina_potential(mu, m, vec, *shape[1:])
            bodies.append((shape[1][0] + shape[1][1], shape[2]))
        else:
            V += _polygon_potential(mu, m, vec, shape[1], shape[2])
            bodies.append((_polygon_polar_moment(m, shape[1]), shape[2]))
        positions.append((sp.Add(*[c * sp.cos(f) for c, f in vec]), sp.Add(*[c * sp.sin(f) for c, f in vec])))
    for b in model.bodies:
        bodies.append((next(it), angle(b.angle)))
    for inertia, theta in bodies:
        grad = [sp.diff(theta, s) for s in x]
        for i in range(n):
            for j in range(i, n):
                gxx[i, j] += inertia * grad[i] * grad[j]
            gxn[i] += inertia * grad[i]
        gnn += inertia
    for i, c in enumerate(names):
        if c in model.coordinate_inertia:
            gxx[i, i] += next(it)
    for s in model.springs:
        k = next(it)
        th0 = next(it)
        V += k * (angle(s.angle) - th0) ** 2 / 2
    for i in range(n):
        for j in range(i):
            gxx[i, j] = gxx[j, i]
    return Symbolic(model, x, xdot, nu, nudot, p, slot_syms, tuple(positions), gxx, gxn, gnn, V)


def _rod_potential(mu, m, centre, L, phi):
    """A uniform rod of mass m and length L centred at ``centre`` (a Σ c·u(φ) vector) along u(phi):
    −(2μm/L)·atanh(L/(d₁ + d₂)) = −(μm/L)·ln((d₁ + d₂ + L)/(d₁ + d₂ − L)), d₁, d₂ the distances of
    its ends from the centre of attraction (atanh: no cancellation when L ≪ d)."""
    d1 = sp.sqrt(_vec_dot(centre + [(L / 2, phi)], centre + [(L / 2, phi)]))
    d2 = sp.sqrt(_vec_dot(centre + [(L / 2, phi + sp.pi)], centre + [(L / 2, phi + sp.pi)]))
    return -2 * mu * m / L * sp.atanh(L / (d1 + d2))


def _polygon_potential(mu, m, centre, verts, theta):
    """A uniform polygonal plate of mass m, vertices ``verts`` = ((ξ, η), …) counter-clockwise in body
    axes about its centre of mass ``centre`` (a Σ c·u(φ) vector), ξ along u(theta). Exact, with the
    monopole and the first moment taken out analytically (model.core.Polygon, docs/gravity.md):
    ∬ dA/|ρ| = Σₑ hₑ Fₑ, Fₑ = 2 atanh(Lₑ/(d₁ + d₂)) = Lₑ/R − Lₑ R̂·mₑ/R² + Gₑ (mₑ the edge's midpoint), and
    Σ hₑLₑ = 2A, Σ hₑLₑ R̂·mₑ = A R, so V = −μm/R − (μm/A) Σₑ hₑ Gₑ, with
    Gₑ = 2 g(xₑ) + (Lₑ/R)((R̂·mₑ)(δ₁ + δ₂) − R(ε₁ + ε₂))/(R(d₁ + d₂)), g = atanh − id, xₑ = Lₑ/(d₁ + d₂),
    δᵢ = dᵢ − R = (2R·wᵢ + wᵢ²)/(dᵢ + R), εᵢ = δᵢ − R̂·wᵢ = (R wᵢ² − (R·wᵢ)δᵢ)/(R(dᵢ + R)).
    Each term hₑGₑ is of the size of the tidal part times R/ρ, and so is its derivative along the
    attitude: the potential and the torque lose R/ρ of their digits, as the point masses' sums do."""
    from .special import atanh_minus
    a = sp.Add(*[c * sp.cos(f - theta) for c, f in centre])   # the centre along the body's ξ axis
    b = sp.Add(*[c * sp.sin(f - theta) for c, f in centre])   # and along η
    R = sp.sqrt(_vec_dot(centre, centre))
    n = len(verts)
    A2 = sp.Add(*[verts[k][0] * verts[(k + 1) % n][1] - verts[(k + 1) % n][0] * verts[k][1] for k in range(n)])
    d = [sp.sqrt((a + xi) ** 2 + (b + eta) ** 2) for xi, eta in verts]
    Rw = [a * xi + b * eta for xi, eta in verts]
    delta = [(2 * Rw[k] + xi**2 + eta**2) / (d[k] + R) for k, (xi, eta) in enumerate(verts)]
    eps = [(R * (xi**2 + eta**2) - Rw[k] * delta[k]) / (R * (d[k] + R)) for k, (xi, eta) in enumerate(verts)]
    S = sp.Integer(0)
    for k in range(n):
        j = (k + 1) % n
        (x1, y1), (x2, y2) = verts[k], verts[j]
        dx, dy = x2 - x1, y2 - y1
        L = sp.sqrt(dx**2 + dy**2)
        h = ((a + x1) * dy - (b + y1) * dx) / L      # outward normal (dy, −dx)/L of a counter-clockwise boundary
        Rm = (Rw[k] + Rw[j]) / (2 * R)                # R̂·mₑ
        dd = d[k] + d[j]
        G = 2 * atanh_minus(L / dd) + L * (Rm * (delta[k] + delta[j]) - R * (eps[k] + eps[j])) / (R**2 * dd)
        S += h * G
    return -mu * m / R - 2 * mu * m * S / A2


def _polygon_polar_moment(m, verts):
    """m/A ∬ (ξ² + η²) dA of a counter-clockwise polygon."""
    n = len(verts)
    s = sp.Integer(0)
    for k in range(n):
        (x0, y0), (x1, y1) = verts[k], verts[(k + 1) % n]
        s += (x0 * y1 - x1 * y0) * (x0**2 + x0 * x1 + x1**2 + y0**2 + y0 * y1 + y1**2)
    A2 = sp.Add(*[verts[k][0] * verts[(k + 1) % n][1] - verts[(k + 1) % n][0] * verts[k][1] for k in range(n)])
    return m * s / (6 * A2)


def _lamina_potential(mu, m, centre, J, theta, order):
    """MacCullagh: −μm/R − μ(3 R̂ᵀJR̂ − tr J)/(2R³), J = (Jxx, Jyy, Jxy) in body axes at angle theta;
    order 0: the point-mass term alone."""
    R2 = _vec_dot(centre, centre)
    V = -mu * m / sp.sqrt(R2)
    if order == 0:
        return V
    a = sp.Add(*[c * sp.cos(f - theta) for c, f in centre])   # R along the body's ξ axis
    b = sp.Add(*[c * sp.sin(f - theta) for c, f in centre])   # and along η
    Jxx, Jyy, Jxy = J
    quad = Jxx * a**2 + 2 * Jxy * a * b + Jyy * b**2
    return V - mu * (3 * quad - (Jxx + Jyy) * R2) / (2 * R2 ** sp.Rational(5, 2))


def _nice(v: float):
    """π-multiples as exact SymPy numbers (π, π/2 …), other offsets as floats."""
    if v == 0:
        return sp.Integer(0)
    ratio = sp.nsimplify(v / float(sp.pi), rational=True, tolerance=1e-15)
    if ratio.is_Rational and ratio.q <= 12 and abs(float(ratio) * float(sp.pi) - v) < 1e-14:
        return ratio * sp.pi
    return sp.Float(v)
