"""Normal forms (issue 4): Hénon–Heiles against Gustavson and an independent SymPy solve,
the O(N+1) residual, canonicity, near-conservation of the actions, the paper's x₁ and x₃."""

from fractions import Fraction as F

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import routhlab as rl
from routhlab.normalform import NormalFormError, Poly, compose_linear, normal_form, ring
from routhlab.normalform.expansion import canonical_equilibrium, hamiltonian_series, hessian_from_series
from routhlab.normalform.core import equilibrium_normal_form
from routhlab.normalform.birkhoff import birkhoff
from routhlab.normalform.linear import J_matrix, linear_normal_form
from routhlab.normalform.poly import QI
from routhlab.normalform.stability import centre_potential, corollary1
from conftest import envelope


def henon_heiles(order, exact=True, w2=1):
    """H = ½(p₁² + p₂² + q₁² + w2·q₂²) + q₁²q₂ − q₂³/3 in variables (q₁, q₂, p₁, p₂)."""
    c = F if exact else float
    R = ring(4, order)
    return Poly.from_terms(R, {(2, 0, 0, 0): c(1, 2) if exact else 0.5, (0, 2, 0, 0): (F(w2, 2) if exact else w2 / 2),
                               (0, 0, 2, 0): c(1, 2) if exact else 0.5, (0, 0, 0, 2): c(1, 2) if exact else 0.5,
                               (2, 1, 0, 0): c(1) if exact else 1.0, (0, 3, 0, 0): (F(-1, 3) if exact else -1 / 3)})


# ----------------------------------------------------------------------------- polynomials
def test_poly_arithmetic_and_series_functions():
    R = ring(3, 6)
    x, y, z = (Poly.variable(R, v) for v in range(3))
    f = (x + 2 * y) * (x - z) + 3
    pt = np.array([0.1, -0.2, 0.05])
    assert f(pt) == pytest.approx((0.1 - 0.4) * (0.1 - 0.05) + 3, rel=1e-14)
    g = rl.normalform.poly.sin(x + 0.3) * rl.normalform.poly.sqrt(1 + y) / (2 + z)
    exact = np.sin(0.1 + 0.3) * np.sqrt(1 - 0.2) / (2.05)
    assert abs(g(pt) - exact) < 1e-5                       # truncation O(|pt|^7)
    # {q, p} = 1 and the Jacobi identity on random cubic polynomials (exact)
    R4 = ring(4, 7)
    q1, q2, p1, p2 = (Poly.variable(R4, v, object) for v in range(4))
    assert q1.bracket(p1).terms() == {(0, 0, 0, 0): 1}
    a, b, c = q1 * q1 * p2 + q2, p1 * p1 * q2 - q1 * p2, q1 * q2 * p1 + p2 * p2 * p2
    jac = a.bracket(b.bracket(c)) + b.bracket(c.bracket(a)) + c.bracket(a.bracket(b))
    assert jac.terms() == {}


def test_compose_linear_matches_evaluation():
    rng = np.random.default_rng(3)
    R = ring(4, 5)
    f = Poly.from_terms(R, {tuple(rng.integers(0, 3, 4)): rng.normal() for _ in range(25)})
    L = rng.normal(size=(4, 4))
    w = 0.3 * rng.normal(size=4)
    assert compose_linear(f, L)(w) == pytest.approx(f(L @ w), rel=1e-12)


# ----------------------------------------------------------------------------- Hénon–Heiles
def _gustavson_z4():
    """Gustavson (1966): Z₄ = −5/12 (I₁² + I₂²) + 1/3 I₁I₂ − 7/6 I₁I₂ cos 2(φ₁ − φ₂), in (q, p):
    I = ½(q² + p²), I₁I₂ cos 2(φ₁−φ₂) = ¼[(q₁q₂ + p₁p₂)² − (q₁p₂ − p₁q₂)²]."""
    R = ring(4, 4)
    q1, q2, p1, p2 = (Poly.variable(R, v, object) for v in range(4))
    I1 = (q1 * q1 + p1 * p1) * F(1, 2)
    I2 = (q2 * q2 + p2 * p2) * F(1, 2)
    a, b = q1 * q2 + p1 * p2, q1 * p2 - p1 * q2
    res = (a * a - b * b) * F(1, 4)
    return (I1 * I1 + I2 * I2) * F(-5, 12) + I1 * I2 * F(1, 3) + res * F(-7, 6)


def _sympy_z4(w2):
    """Independent route: solve the homological equations in the real (q, p) with SymPy linsolve."""
    q1, q2, p1, p2 = sp.symbols("q1 q2 p1 p2")
    V = [q1, q2, p1, p2]

    def pb(f, g):
        return sp.expand(sum(sp.diff(f, V[j]) * sp.diff(g, V[2 + j]) - sp.diff(f, V[2 + j]) * sp.diff(g, V[j])
                             for j in range(2)))
    H2 = sp.Rational(1, 2) * (p1**2 + p2**2 + q1**2 + w2 * q2**2)
    H3 = q1**2 * q2 - q2**3 / 3
    mons = lambda d: sorted(sp.itermonomials(V, d, d), key=sp.default_sort_key)
    a = sp.symbols(f"a0:{len(mons(3))}")
    chi3 = sum(c * m for c, m in zip(a, mons(3)))
    sol = sp.solve(sp.Poly(H3 + pb(H2, chi3), *V).coeffs(), a, dict=True)[0]
    chi3 = chi3.subs(sol).subs({s: 0 for s in a})
    F4 = sp.expand(pb(H3, chi3) / 2)                      # H₄ + {H₃,χ₃} + ½{{H₂,χ₃},χ₃}, {H₂,χ₃} = −H₃
    b = sp.symbols(f"b0:{len(mons(4))}")
    c = sp.symbols(f"c0:{len(mons(4))}")
    Z4 = sum(s * m for s, m in zip(c, mons(4)))
    chi4 = sum(s * m for s, m in zip(b, mons(4)))
    eqs = sp.Poly(Z4 - F4 - pb(H2, chi4), *V).coeffs() + sp.Poly(pb(H2, Z4), *V).coeffs()
    sol = sp.solve(eqs, list(b) + list(c), dict=True)[0]
    return sp.expand(Z4.subs(sol).subs({s: 0 for s in b}))


def test_henon_heiles_order4_reproduces_gustavson_exactly():
    nf = normal_form(henon_heiles(4))
    assert nf.Z.dtype == object                            # exact Gaussian-rational arithmetic
    Z = nf.real_form()
    Z4 = {e: c for e, c in Z.terms().items() if sum(e) == 4}
    assert Z4 == {e: c for e, c in _gustavson_z4().terms().items()}
    # and an independent SymPy solve of the same homological equations
    q1, q2, p1, p2 = sp.symbols("q1 q2 p1 p2")
    ref = sp.Poly(_sympy_z4(1), q1, q2, p1, p2).as_dict()
    assert {e: sp.Rational(c.numerator, c.denominator) for e, c in Z4.items()} == ref
    assert nf.resonances() == [(2, -2)]                   # the 1:1 resonant term e^{2i(φ₁−φ₂)}
    assert nf.degree_of_resonance() == 1


def test_henon_heiles_nonresonant_variant_twist_matches_sympy():
    w2 = 2                                                 # frequencies 1 and √2
    nf = normal_form(henon_heiles(6, exact=False, w2=w2))
    assert sorted(nf.frequencies) == pytest.approx([1.0, np.sqrt(2)], rel=1e-12)
    assert nf.resonances() == [] and nf.degree_of_resonance() == 0
    assert all(not any(t["angles"]) for t in nf.action_terms(1e-10))   # pure action polynomial
    # SymPy: Z₄ = a J₁² + b J₁J₂ + c J₂², J₁ = ½(p₁²+q₁²) = I₁, J₂ = ½(p₂²+2q₂²) = √2 I₂
    q1, q2, p1, p2 = sp.symbols("q1 q2 p1 p2")
    J1, J2 = (p1**2 + q1**2) / 2, (p2**2 + w2 * q2**2) / 2
    Z4 = _sympy_z4(w2)
    A, B, C = sp.symbols("A B C")
    sol = sp.solve(sp.Poly(sp.expand(Z4 - A * J1**2 - B * J1 * J2 - C * J2**2), q1, q2, p1, p2).coeffs(), [A, B, C])
    s2 = np.sqrt(2.0)
    tau_ref = np.array([[2 * float(sol[A]), s2 * float(sol[B])], [s2 * float(sol[B]), 4 * float(sol[C])]])
    order = np.argsort(nf.frequencies)                     # pair order → (ω = 1, ω = √2)
    tau = nf.twist()[np.ix_(order, order)]
    assert tau == pytest.approx(tau_ref, rel=1e-10, abs=1e-12)


# ----------------------------------------------------------------------------- residuals, canonicity
def _slope(r, v):
    return np.polyfit(np.log(r), np.log(v), 1)[0]


@pytest.mark.parametrize("N", [4, 6])
def test_residual_is_order_N_plus_1_polynomial(N):
    nf = normal_form(henon_heiles(N, exact=False, w2=2))
    r = np.array([0.01, 0.02, 0.04])
    rem = [nf.remainder(x, samples=40) for x in r]
    assert _slope(r, rem) > N + 1 - 0.3


def test_residual_is_order_N_plus_1_hinged_pair():
    model = rl.models.hinged_pair(length=0.005, metric="paper")
    e = [q for q in rl.relative_equilibria(model, radius=1.0) if q.family == "x2"][0]
    nf = equilibrium_normal_form(model, e.x, e.momentum, 4)
    r = np.array([1e-4, 2e-4, 4e-4])
    rem = [nf.remainder(x, samples=20) for x in r]
    assert _slope(r, rem) > 5 - 0.3


def test_transformation_is_canonical_exact():
    """{Tᵢ, Tⱼ} = Jᵢⱼ through degree N−2 exactly (Hénon–Heiles, order 6, Gaussian rationals)."""
    N = 6
    nf = normal_form(henon_heiles(N))
    T = nf.result.transformation()
    J = J_matrix(2)
    for i in range(4):
        for j in range(4):
            b = T[i].bracket(T[j])
            low = {e: c for e, c in b.terms().items() if sum(e) <= N - 2}
            want = {(0, 0, 0, 0): J[i, j]} if J[i, j] else {}
            assert {e: complex(c) for e, c in low.items()} == {e: complex(v) for e, v in want.items()}
    # T⁻¹ ∘ T = id + O(N)
    Ti = nf.result.inverse_transformation()
    zeta = nf.real_to_complex(np.array([[0.01, -0.02, 0.015, 0.01]]))
    back = np.array([t(nf.transform(zeta)) for t in Ti]).ravel()
    assert np.max(np.abs(back - zeta.ravel())) < 1e-10


def test_model_transformation_symplectic_jacobian():
    model = rl.models.hinged_pair(length=0.005, hinge_mass=0.1)
    e = [q for q in rl.relative_equilibria(model, radius=1.0) if q.family == "x2"][0]
    nf = equilibrium_normal_form(model, e.x, e.momentum, 5)
    assert np.max(np.abs(nf.linear.T.T @ J_matrix(3) @ nf.linear.T - J_matrix(3))) < 1e-9
    T = nf.result.transformation()
    w0 = 5e-6 * np.array([1, -2, 1.5, 1, 2, -1])          # the shape modes' nonlinear scale is tiny (ε = 0.005)
    errs = []
    for s in (1.0, 0.5):
        z = nf.real_to_complex(s * w0[None, :])[0]
        D = np.array([[T[i].diff(j)(z) for j in range(6)] for i in range(6)])
        errs.append(np.max(np.abs(D.T @ J_matrix(3) @ D - J_matrix(3))))
    assert errs[0] < 1e-5 and errs[1] < errs[0] / 2 ** 3   # O(|ζ|^{N−1})


def test_actions_drift_scales_with_order():
    """Relative drift of the order-N actions over a fixed time ∝ distance^{N−1} (non-resonant HH)."""
    w2 = 2

    def rhs(t, z):
        q1, q2, p1, p2 = z
        return [p1, p2, -q1 - 2 * q1 * q2, -w2 * q2 - q1**2 + q2**2]
    slopes = {}
    for N in (4, 6):
        nf = normal_form(henon_heiles(N, exact=False, w2=w2))
        Ti = nf.result.inverse_transformation()
        drift = []
        dists = np.array([0.02, 0.04])
        for r in dists:
            z0 = r * np.array([0.8, 0.6, 0.0, 0.5])
            sol = solve_ivp(rhs, (0, 40), z0, method="DOP853", rtol=1e-13, atol=1e-16, dense_output=True)
            zs = sol.sol(np.linspace(0, 40, 400)).T
            new = np.array([[t(nf.from_physical(z)) for t in Ti] for z in zs])
            I = np.stack([(-1j * new[:, j] * new[:, 2 + j]).real for j in range(2)], axis=1)
            drift.append(np.max(np.abs(I - I[0])) / np.max(np.abs(I[0])))
        slopes[N] = _slope(dists, drift)
    assert abs(slopes[4] - 3) < 0.5 and abs(slopes[6] - 5) < 0.5


# ----------------------------------------------------------------------------- the generator itself
def _exact(c):
    """A Fraction or QI coefficient as a SymPy number (exact)."""
    if isinstance(c, QI):
        return sp.Rational(c.re.numerator, c.re.denominator) + sp.I * sp.Rational(c.im.numerator, c.im.denominator)
    return sp.Rational(c.numerator, c.denominator) if isinstance(c, F) else sp.nsimplify(c)


def test_nilpotent_homological_solve_against_an_independent_sympy_normalisation():
    """A hyperbolic pair (λ = 2) and a nilpotent pair (N₂ = ½η₂²), cubic and quartic terms that the
    nilpotent part chains (η₂ ∂/∂ξ₂ reaches ξ₂³ → ξ₂²η₂ → …): every generator χ₃, χ₄, χ₅ and Z
    equal, coefficient by coefficient and exactly, a normalisation written here from scratch in
    SymPy — at each degree the linear system {H₂, χ} = −(non-resonant part) solved with χ
    supported on the non-resonant monomials, then H ← exp(L_χ)H with SymPy's own bracket. This
    pins the nilpotent Neumann series (a sign flip there leaves |H∘T − Z| small)."""
    import itertools
    N = 5
    R = ring(4, N)
    X = sp.symbols("xi1 xi2 eta1 eta2")
    x1, x2, y1, y2 = X
    H2 = 2 * x1 * y1 + sp.Rational(1, 2) * y2**2
    H = sp.expand(H2 + x1 * x2**2 + 3 * y1 * x2 * y2 - sp.Rational(2, 3) * x1**2 * x2 + x2**3 + x1 * y1 * x2
                  + sp.Rational(1, 5) * y1 * x2**2 + sp.Rational(1, 7) * x1 * x2**3 + y1**2 * x2**2
                  + x1 * y1 * x2 * y2 - x2**4)
    terms = {tuple(m): F(int(c.p), int(c.q)) for m, c in sp.Poly(H, *X).terms()}
    res = birkhoff(Poly.from_terms(R, terms, object), (QI(2), QI(0)), ("hyperbolic", "nilpotent"), signs=(1, 1))

    def br(f, g):
        return sp.expand(sum(sp.diff(f, X[j]) * sp.diff(g, X[2 + j]) - sp.diff(f, X[2 + j]) * sp.diff(g, X[j])
                             for j in range(2)))

    def part(f, keep):
        return sp.expand(sum(c * sp.prod([v**e for v, e in zip(X, m)])
                             for m, c in sp.Poly(f, *X).terms() if keep(m))) if f != 0 else sp.Integer(0)

    def mu(m):                                    # λ(b − a) on the hyperbolic pair; the nilpotent λ is 0
        return 2 * (m[2] - m[0])

    cur, gens = H, []
    for s in range(3, N + 1):
        mons = [m for m in itertools.product(range(s + 1), repeat=4) if sum(m) == s and mu(m) != 0]
        cs = sp.symbols(f"c0:{len(mons)}")
        chi = sum(c * sp.prod([v**e for v, e in zip(X, m)]) for c, m in zip(cs, mons))
        eq = sp.Poly(part(cur, lambda m: sum(m) == s) + br(H2, chi), *X)
        chi = sp.expand(chi.subs(sp.solve([c for m, c in eq.terms() if mu(m) != 0], cs, dict=True)[0]))
        gens.append(chi)
        out, term, k = cur, cur, 1                # exp(L_χ) cur, truncated at degree N
        while True:
            term = part(br(term, chi) / k, lambda m: sum(m) <= N)
            if term == 0:
                break
            out, k = out + term, k + 1
        cur = sp.expand(out)

    def same(poly, expr):
        mine = {tuple(m): c for m, c in sp.Poly(expr, *X).terms()} if expr != 0 else {}
        theirs = {e: _exact(c) for e, c in poly.terms().items()}
        assert set(mine) == set(theirs)
        assert all(sp.simplify(mine[e] - theirs[e]) == 0 for e in mine)
    for g, want in zip(res.generators, gens):
        same(g, want)
    same(res.Z, cur)
    # the nilpotent chain is exercised: a generator with ξ₂-degree 3 and one reached from it by η₂∂/∂ξ₂
    assert any(e[1] == 3 for e in res.generators[1].terms()) and any(e[3] >= 1 for e in res.generators[0].terms())


def _non_resonant_size(res):
    """max |coefficient| of Z over monomials with divisor μ = λ·(b − a) ≠ 0, degrees 3…N (recomputed here
    from the exponents and λ, not with birkhoff's own resonance mask)."""
    R = res.Z.ring
    n = R.nv // 2
    lam = np.array([complex(l) if k in ("elliptic", "hyperbolic") else 0.0 for l, k in zip(res.lam, res.kinds)])
    worst = 0.0
    for d in range(3, R.order + 1):
        if res.Z.parts[d] is None:
            continue
        mu = (R.exps[d][:, n:] - R.exps[d][:, :n]) @ lam
        worst = max(worst, float(np.abs(np.asarray(res.Z.parts[d], complex)[np.abs(mu) > 1e-9 * np.abs(lam).max()]).max(initial=0)))
    return worst


def test_z_is_in_normal_form_and_generators_solve_the_homological_equation_at_x1_x3():
    """The paper's x₁ and x₃ (printed metric; elliptic + two nilpotent pairs, the nilpotent branch):
    Z has no non-resonant monomial (measured 1.7e-16 and 3.7e-16 of H's largest coefficient, 2e8;
    the sign-flipped Neumann term gives 1e5) and the order-4 remainder at radius 1e-4 is ≈ 9.5e-12
    (5.6e-3 with the flip). Each χₛ solves its homological equation term by term: replaying the
    Lie series, {H₂, χₛ} + Hₛ⁽ˢ⁻¹⁾ keeps only resonant monomials and χₛ has none."""
    from routhlab.report.propositions import props_7_8
    for row in props_7_8():
        nf = row["result"].normal_form
        res = nf.result
        scale = max(float(np.abs(np.asarray(res.H.parts[d], complex)).max())
                    for d in range(2, res.H.ring.order + 1) if res.H.parts[d] is not None)
        assert _non_resonant_size(res) <= 3e-15 * scale, row["label"]
        assert nf.remainder(1e-4) <= 5e-11, row["label"]
        R, n = res.H.ring, res.n
        lam = np.array([complex(l) if k != "nilpotent" else 0.0 for l, k in zip(res.lam, res.kinds)])
        H2 = res.H.homogeneous(2)
        cur = res.H
        for s, chi in zip(range(3, R.order + 1), res.generators):
            mu = (R.exps[s][:, n:] - R.exps[s][:, :n]) @ lam
            nonres = np.abs(mu) > 1e-9 * np.abs(lam).max()
            lhs = np.asarray(H2.bracket(chi).parts[s], complex) + np.asarray(cur.parts[s], complex)
            size = max(float(np.abs(np.asarray(cur.parts[s], complex)).max()), 1e-300)
            assert np.abs(lhs[nonres]).max() <= 1e-13 * size, (row["label"], s)
            assert np.abs(np.asarray(chi.parts[s], complex)[~nonres]).max(initial=0) == 0.0
            cur = cur.lie_series(chi)


# ----------------------------------------------------------------------------- expansion
def test_taylor_expansion_against_compiled_kernels():
    model = rl.models.hinged_pair(length=0.005, hinge_mass=0.1)
    e = [q for q in rl.relative_equilibria(model, radius=1.0) if q.family == "x1"][0]
    red = rl.mechanics(model).reduce(e.momentum)
    z_e = canonical_equilibrium(model, e.x, e.momentum)
    S = hessian_from_series(hamiltonian_series(model, e.x, e.momentum, 2)).real
    h = 1e-4 * np.array([1, 1, 1, 1e-2, 1e-2, 1e-2])       # y is ε² smaller than x
    Hf = lambda z: red.hamiltonian(z[:3], z[3:])
    fd = np.zeros((6, 6))
    for i in range(6):
        for j in range(6):
            ei, ej = np.eye(6)[i] * h[i], np.eye(6)[j] * h[j]
            fd[i, j] = (Hf(z_e + ei + ej) - Hf(z_e + ei - ej) - Hf(z_e - ei + ej) + Hf(z_e - ei - ej)) / (4 * h[i] * h[j])
    assert np.allclose(S, fd, rtol=1e-4, atol=1e-6 * np.max(np.abs(S)))
    H4 = hamiltonian_series(model, e.x, e.momentum, 4)
    d = np.array([1e-3, 2e-3, -1e-3, 1e-5, 3e-6, -2e-6])
    errs = [abs(H4(s * d) - Hf(z_e + s * d)) for s in (1.0, 0.5)]
    assert errs[1] < errs[0] / 2 ** 4.5


# ----------------------------------------------------------------------------- the paper's cases
def test_props_7_8_derived():
    from routhlab.report.propositions import props_7_8
    rows = props_7_8()
    for r in rows:
        assert r["kinds"] == ["elliptic", "nilpotent", "nilpotent"]
        assert r["degree_of_resonance"] == 2                # paper §6.3.2: d_r = 2
        assert r["verdict"] == "unstable (suggested)" and r["proved"] is False
        assert r["corollary1_holds"]                       # the paper's hypothesis is met ...
        c = r["result"].centre
        assert c.kind == "negative semidefinite" and c.leading_degree == 4
        # ... and V_p's quartic vanishes on the two family directions δα = ±δβ (x4 and x5)
        for u in ([1, 1], [1, -1]):
            assert abs(c.leading(np.array(u, float))) < 1e-9 * c.leading.norm()
        assert c.leading(np.array([1.0, 0.0])) < 0


def test_centre_potential_against_direct_minimisation():
    """V_c(c) = min over the eliminated direction (r) of V_p, at x₁, paper metric. The reference is the
    printed amended potential (69) minimised in 40-digit mpmath (in double, V_p(r*) − V₀ ≈ 7e-13 loses
    ten digits to cancellation). Measured: 1.9e-9 and 6.6e-10 relative — the order-6 truncation."""
    import mpmath as mp
    model = rl.models.hinged_pair(length=0.005, metric="paper")
    e = [q for q in rl.relative_equilibria(model, radius=1.0) if q.family == "x1"][0]
    c = centre_potential(model, e.x, e.momentum, 6)
    with mp.workdps(40):
        l, p = mp.mpf(1) / 200, mp.mpf(e.momentum)

        def Vp(r, a, b):                                   # (69), μ = m = 1
            return (-1 / mp.sqrt(r**2 + l**2 + 2 * r * l * mp.cos(a)) - 1 / mp.sqrt(r**2 + l**2 + 2 * r * l * mp.cos(b))
                    + p**2 / (4 * (r**2 + l**2 + l * r * mp.cos(a) + l * r * mp.cos(b))))

        def minimum(a, b):
            r = mp.findroot(lambda r: mp.diff(lambda rr: Vp(rr, a, b), r), mp.mpf(e.x[0]))
            return Vp(r, a, b)
        V0 = minimum(mp.mpf(e.x[1]), mp.mpf(e.x[2]))
        for cc in ([0.02, 0.0], [0.015, -0.005]):
            d = c.basis @ np.array(cc)
            # r is the eliminated coordinate here: the centre basis has no r part beyond rounding (measured 0 and
            # 3.3e-20 with different numpy/LAPACK builds)
            assert abs(d[0]) <= 1e-15 * np.abs(d).max()
            ref = float(minimum(mp.mpf(e.x[1]) + mp.mpf(d[1]), mp.mpf(e.x[2]) + mp.mpf(d[2])) - V0)
            assert c.series(np.array(cc)) == pytest.approx(ref, rel=1e-8)


def test_elimination_of_the_non_kernel_directions_against_sympy():
    """The centre potential's elimination on a toy with strong couplings (at x₁ the r-coupling moves V_c
    by less than 1e-8, so the model test cannot see a skipped elimination — a mutation run):
    V = ½s₁² + s₂² + c₁²s₁ + c₁c₂s₂ + s₁³ + c₂⁴ + c₁⁴, eliminated in SymPy by solving ∂V/∂s = 0 as
    power series, to order 6, coefficient by coefficient."""
    from routhlab.normalform.stability import eliminate
    c1, c2, s1, s2, t = sp.symbols("c1 c2 s1 s2 t")
    V = s1**2 / 2 + s2**2 + c1**2 * s1 + c1 * c2 * s2 + s1**3 + c2**4 + c1**4
    R = ring(4, 6)
    P = Poly.from_terms(R, {tuple(m): float(c) for m, c in sp.Poly(V, c1, c2, s1, s2).terms()}, float)
    Vc = eliminate(P, 2, np.diag([1.0, 0.5]), 6)
    # independent: s(c) by fixed-point iteration in SymPy on the scaled variables c → t·c, truncated
    sol = {s1: 0, s2: 0}
    for _ in range(6):
        sol = {s1: sp.series(-(c1**2 + 3 * sol[s1]**2).subs({c1: t * c1, c2: t * c2}), t, 0, 7).removeO().subs(t, 1),
               s2: sp.series((-c1 * c2 / 2).subs({c1: t * c1, c2: t * c2}), t, 0, 7).removeO().subs(t, 1)}
    ref = sp.expand(sp.series(V.subs(sol).subs({c1: t * c1, c2: t * c2}), t, 0, 7).removeO().subs(t, 1))
    want = {tuple(m): float(c) for m, c in sp.Poly(ref, c1, c2).terms()}
    got = {e: complex(c).real for e, c in Vc.terms().items() if abs(complex(c)) > 1e-15}
    assert set(got) == set(want), (got, want)
    for e in want:
        assert got[e] == pytest.approx(want[e], rel=1e-13), e
    assert want[(4, 0)] == pytest.approx(0.5)              # c₁⁴ − ½c₁⁴ from s₁ = −c₁²: the coupling matters


def test_hinge_mass_limit_is_stable_with_vanishing_frequency():
    from routhlab.report.propositions import hinge_mass_limit
    rows = hinge_mass_limit(masses=(1e-2, 1e-3))
    assert all(r["verdict"] == "nonlinearly stable" and r["proved"] for r in rows)
    x1 = [r["shape_frequency"] for r in rows if r["label"] == "x1"]
    assert _slope([1e-2, 1e-3], x1) == pytest.approx(0.5, abs=0.05)   # ω_shape ∝ √m_h


def test_corollary1_is_met_at_a_stable_equilibrium():
    """The paper's Corollary 1 'proves' the Hénon–Heiles origin unstable, yet H is positive
    definite there (a Lyapunov function): its hypothesis is not sufficient."""
    nf = normal_form(henon_heiles(4, exact=False))
    c = corollary1(nf, 0)
    assert c.hypothesis_holds and 0 < c.positive_fraction < 1
    assert np.all(np.linalg.eigvalsh(hessian_from_series(henon_heiles(4, exact=False))) > 0)


def test_errors_are_explained():
    R = ring(2, 4)
    with pytest.raises(NormalFormError, match="not an equilibrium"):
        normal_form(Poly.from_terms(R, {(1, 0): 1.0, (2, 0): 0.5, (0, 2): 0.5}))
    with pytest.raises(NormalFormError, match="expected a routhlab Poly"):
        normal_form({"q": 1})
    # a complex quadruplet: H₂ = q₁p₂ − q₂p₁ + q₁p₁ + q₂p₂ (eigenvalues ±1 ± i)
    R4 = ring(4, 3)
    H = Poly.from_terms(R4, {(1, 0, 0, 1): 1.0, (0, 1, 1, 0): -1.0, (1, 0, 1, 0): 1.0, (0, 1, 0, 1): 1.0})
    with pytest.raises(NormalFormError, match="complex quadruplet"):
        normal_form(H)
    model = rl.models.hinged_pair(length=0.005, metric="paper")
    with pytest.raises(NormalFormError, match="not an equilibrium"):
        equilibrium_normal_form(model, [1.0, 0.3, 0.1], 2.0, 4)


def test_cli_normal_form_json():
    from typer.testing import CliRunner
    from routhlab.cli import app
    r = CliRunner().invoke(app, ["normal-form", "hinged-pair", "--length", "0.005", "--metric", "paper",
                                 "--radius", "1", "--equilibrium", "x3", "--order", "4", "--json"])
    assert r.exit_code == 0, r.output
    doc = envelope(r.stdout, "normal-form")
    for k in ("order", "frequencies", "resonances", "terms", "verdict", "reason"):
        assert k in doc
    assert doc["verdict"] == "unstable (suggested)" and doc["degree_of_resonance"] == 2
    bad = CliRunner().invoke(app, ["normal-form", "hinged-pair", "--radius", "1", "--equilibrium", "x9"])
    assert bad.exit_code == 2 and "no such equilibrium" in bad.output


def test_linear_normalisation_errors_name_the_case():
    with pytest.raises(NormalFormError, match="square 2n×2n"):
        linear_normal_form(np.eye(3))
    with pytest.raises(NormalFormError, match="non-finite"):
        linear_normal_form(np.full((2, 2), np.nan))
    # opposite Krein signatures at one frequency: ½(q₁²+p₁²) − ½(q₂²+p₂²) is fine (semisimple) ...
    lin = linear_normal_form(np.diag([1.0, -1.0, 1.0, -1.0]))
    assert sorted(lin.signs) == [-1.0, 1.0]
    # ... a nilpotent chain of length 4 (H₂ = p₁q₂ + ½p₂²: p₁ → p₂ → q₂ → q₁) is refused
    S = np.zeros((4, 4))
    S[2, 1] = S[1, 2] = 1.0
    S[3, 3] = 1.0
    with pytest.raises(NormalFormError, match="zero eigenvalue"):
        linear_normal_form(S)
