"""The hinged pair's printed formulas (paper §5–6) against routhlab's derivation.

References are the paper's equations, typed in from the text (provenance: equation number).
Where the paper is wrong (docs/audit.md), the printed form is a strict xfail and the corrected
form passes.
"""

import numpy as np
import pytest
import sympy as sp

import routhlab as rl
from conftest import random_hinged_state

L, MASS, MU = 0.05, 1.3, 1.7  # generic values, so that no factor of m, l or μ can hide


def paper_49(r, a, b, m=MASS, l=L):
    """Inertia matrix as printed, eq. (49), q = (r, ν, α, β)."""
    sa, sb, ca, cb = np.sin(a), np.sin(b), np.cos(a), np.cos(b)
    return np.array([
        [2 * m, m * l * (sa - sb), -m * l * sa, -m * l * sb],
        [m * l * (sa - sb), 2 * m * (r**2 + l**2 + l * r * ca + l * r * cb), -m * l * (l + r * ca), m * l * (l + r * cb)],
        [-m * l * sa, -m * l * (l + r * ca), 2 * m * l**2, 0],
        [-m * l * sb, m * l * (l + r * cb), 0, 2 * m * l**2]])


def paper_46_hessian(r, a, b, m=MASS, l=L, mu=MU):
    """Hessian in q̇ of the kinetic energy (46), computed symbolically from the printed T."""
    R, A, Bt, rd, nd, ad, bd = sp.symbols("r a b rd nd ad bd")
    T = m * (rd**2 + R**2 * nd**2 + l**2 / 2 * ((nd - ad) ** 2 + (nd + bd) ** 2)
             + l * R * nd * (nd - ad) * sp.cos(A) + l * rd * (nd - ad) * sp.sin(A)
             + l * R * nd * (nd + bd) * sp.cos(Bt) - l * rd * (nd + bd) * sp.sin(Bt))
    H = sp.hessian(T, (rd, nd, ad, bd)).subs({R: r, A: a, Bt: b})
    return np.array(H, dtype=float)


def paper_47(q, qd, m=MASS, l=L):
    r, _, a, b = q
    rd, nd, ad, bd = qd
    return (2 * m * r**2 * nd + m * l**2 * ((nd - ad) + (nd + bd))
            + m * (l * r * (2 * nd - ad) * np.cos(a) + l * rd * np.sin(a))
            + m * (l * r * (2 * nd + bd) * np.cos(b) - l * rd * np.sin(b)))


def paper_48(q, qd, m=MASS, l=L, mu=MU):
    r, _, a, b = q
    rd, nd, ad, bd = qd
    T = m * (rd**2 + r**2 * nd**2 + l**2 / 2 * ((nd - ad) ** 2 + (nd + bd) ** 2)
             + l * r * nd * (nd - ad) * np.cos(a) + l * rd * (nd - ad) * np.sin(a)
             + l * r * nd * (nd + bd) * np.cos(b) - l * rd * (nd + bd) * np.sin(b))
    V = -mu * m / np.sqrt(r**2 + l**2 + 2 * r * l * np.cos(a)) - mu * m / np.sqrt(r**2 + l**2 + 2 * r * l * np.cos(b))
    return T + V


def paper_50(r, a, b, m=MASS, l=L, mu=MU):
    da = (r**2 + l**2 + 2 * r * l * np.cos(a)) ** 1.5
    db = (r**2 + l**2 + 2 * r * l * np.cos(b)) ** 1.5
    return np.array([mu * m * (r + l * np.cos(a)) / da + mu * m * (r + l * np.cos(b)) / db, 0.0,
                     -mu * m * l * r * np.sin(a) / da, -mu * m * l * r * np.sin(b) / db])


def f_(r, a, b, l=L):
    return 2 * (r**2 + l**2 + l * r * np.cos(a) + l * r * np.cos(b))


def paper_66(r, a, b, m=MASS, l=L, two=2.0):
    """Reduced metric as printed, eq. (66); ``two`` is the printed 2 on the α, β diagonal."""
    f = f_(r, a, b, l)
    sa, sb, ca, cb = np.sin(a), np.sin(b), np.cos(a), np.cos(b)
    h12 = m * l * (-sa + l * (l + r * ca) * (sa - sb) / f)
    h13 = -m * l * (sb + l * (l + r * cb) * (sa - sb) / f)
    return np.array([
        [m * (2 - l**2 * (sa - sb) ** 2 / f), h12, h13],
        [h12, m * l**2 * (two - (l + r * ca) ** 2 / f), m * l**2 * (l + r * ca) * (l + r * cb) / f],
        [h13, m * l**2 * (l + r * ca) * (l + r * cb) / f, m * l**2 * (two - (l + r * cb) ** 2 / f)]])


def paper_67(r, a, b, l=L):
    return l / f_(r, a, b, l) * np.array([np.sin(a) - np.sin(b), -(l + r * np.cos(a)), l + r * np.cos(b)])


def paper_68(r, a, b, l=L):
    """Curvature as printed, eq. (68), entry by entry as it appears on the page."""
    f2 = f_(r, a, b, l) ** 2
    sa, sb, ca, cb = np.sin(a), np.sin(b), np.cos(a), np.cos(b)
    b12 = (2 * l**2 * (l - r * ca) * (ca - cb) - 2 * l**2 * r * sa * (sa + sb)) / f2
    b13 = (2 * l**2 * (l - r * cb) * (ca - cb) + 2 * l**2 * r * sb * (sa + sb)) / f2
    b23 = -2 * l**2 * r * (l * (sa + sb) + r * np.sin(a + b)) / f2
    return np.array([[0, b12, b13], [b12, 0, b23], [b13, -b23, 0]])


def paper_69(r, a, b, p, m=MASS, l=L, mu=MU):
    return (-mu * m / np.sqrt(r**2 + l**2 + 2 * r * l * np.cos(a)) - mu * m / np.sqrt(r**2 + l**2 + 2 * r * l * np.cos(b))
            + p**2 / (2 * m * f_(r, a, b, l)))


def paper_71(r, a, b, p, m=MASS, l=L, mu=MU):
    g = paper_50(r, a, b, m, l, mu)[[0, 2, 3]]
    f2 = f_(r, a, b, l) ** 2
    return g + p**2 * np.array([-(2 * r + l * np.cos(a) + l * np.cos(b)) / (m * f2),
                                l * r * np.sin(a) / (m * f2), l * r * np.sin(b) / (m * f2)])


@pytest.fixture(scope="module")
def lag():
    return rl.mechanics(rl.models.hinged_pair(length=L, mass=MASS, mu=MU, metric="lagrangian"))


@pytest.fixture(scope="module")
def pap():
    return rl.mechanics(rl.models.hinged_pair(length=L, mass=MASS, mu=MU, metric="paper"))


def test_lagrangian_metric_is_hessian_of_46(lag, rng):
    for _ in range(5):
        q, _ = random_hinged_state(rng, L)
        np.testing.assert_allclose(lag.inertia(q), paper_46_hessian(q[0], q[2], q[3]), rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("printed", [
    pytest.param(True, marks=pytest.mark.xfail(strict=True, raises=AssertionError, reason="paper eq. (49) carries 2ml² on the α̇², β̇² "
                                                "entries; the Hessian of its own kinetic energy (46) gives ml² "
                                                "(docs/audit.md, the (49) row)")),
    False])
def test_factor_two_of_49(printed, lag, rng):
    """Eq. (49) as printed against the Hessian of (46): fails; the derived metric passes."""
    q, _ = random_hinged_state(rng, L)
    M = paper_49(q[0], q[2], q[3]) if printed else lag.inertia(q)
    np.testing.assert_allclose(M, paper_46_hessian(q[0], q[2], q[3]), rtol=1e-12, atol=1e-15)


def test_paper_metric_is_49(pap, rng):
    for _ in range(5):
        q, _ = random_hinged_state(rng, L)
        np.testing.assert_allclose(pap.inertia(q), paper_49(q[0], q[2], q[3]), rtol=1e-13, atol=1e-15)


def test_paper_metric_is_46_plus_half_ml2(pap, lag, rng):
    q, qd = random_hinged_state(rng, L)
    extra = 0.5 * MASS * L**2 * (qd[2] ** 2 + qd[3] ** 2)
    assert pap.kinetic_energy(q, qd) - lag.kinetic_energy(q, qd) == pytest.approx(extra, rel=1e-10)


def test_64_is_49_reordered(pap, rng):
    """Eq. (64) is (49) in the order (r, α, β, ν)."""
    q, _ = random_hinged_state(rng, L)
    perm = [0, 2, 3, 1]
    r, a, b = q[0], q[2], q[3]
    sa, sb, ca, cb, m, l = np.sin(a), np.sin(b), np.cos(a), np.cos(b), MASS, L
    printed_64 = np.array([
        [2 * m, -m * l * sa, -m * l * sb, m * l * (sa - sb)],
        [-m * l * sa, 2 * m * l**2, 0, -m * l * (l + r * ca)],
        [-m * l * sb, 0, 2 * m * l**2, m * l * (l + r * cb)],
        [m * l * (sa - sb), -m * l * (l + r * ca), m * l * (l + r * cb), 2 * m * (r**2 + l**2 + l * r * ca + l * r * cb)]])
    np.testing.assert_allclose(pap.inertia(q)[np.ix_(perm, perm)], printed_64, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("which", ["lag", "pap"])
def test_47_48_50(which, lag, pap, rng):
    mech = {"lag": lag, "pap": pap}[which]
    for _ in range(5):
        q, qd = random_hinged_state(rng, L)
        assert mech.momentum(q, qd) == pytest.approx(paper_47(q, qd), rel=1e-13)
        np.testing.assert_allclose(mech.potential_gradient(q), paper_50(q[0], q[2], q[3]), rtol=1e-12, atol=1e-15)
    q, qd = random_hinged_state(rng, L)
    if which == "lag":  # (48) is the energy of (46): it holds for the physical metric only
        assert mech.energy(q, qd) == pytest.approx(paper_48(q, qd), rel=1e-13)
    else:
        assert mech.energy(q, qd) != pytest.approx(paper_48(q, qd), rel=1e-9)


def test_66_67_69_71_paper_metric(pap, rng):
    for _ in range(5):
        q, qd = random_hinged_state(rng, L)
        p = pap.momentum(q, qd)
        red = pap.reduce(p)
        r, a, b = q[0], q[2], q[3]
        x = q[[0, 2, 3]]
        np.testing.assert_allclose(red.metric(x), paper_66(r, a, b), rtol=1e-11, atol=1e-15)
        np.testing.assert_allclose(red.connection(x), paper_67(r, a, b), rtol=1e-12, atol=1e-16)
        assert red.amended_potential(x) == pytest.approx(paper_69(r, a, b, p), rel=1e-13)
        np.testing.assert_allclose(red.amended_potential_gradient(x), paper_71(r, a, b, p), rtol=1e-10, atol=1e-13)


def test_66_with_physical_metric_has_one_not_two(lag, rng):
    q, _ = random_hinged_state(rng, L)
    x = q[[0, 2, 3]]
    h = lag.reduce(1.0).metric(x)
    np.testing.assert_allclose(h, paper_66(q[0], q[2], q[3], two=1.0), rtol=1e-11, atol=1e-15)


def test_68_upper_triangle_matches(pap, rng):
    """The printed (68) agrees with B_ij = ∂A_i/∂x_j − ∂A_j/∂x_i above the diagonal."""
    for _ in range(5):
        q, _ = random_hinged_state(rng, L)
        B = pap.reduce(1.0).curvature(q[[0, 2, 3]])
        iu = np.triu_indices(3, 1)
        np.testing.assert_allclose(B[iu], paper_68(q[0], q[2], q[3])[iu], rtol=1e-10, atol=1e-16)


@pytest.mark.xfail(strict=True, raises=AssertionError, reason="printed eq. (68) has B₂₁ = B₁₂ and B₃₁ = B₁₃ but B₃₂ = −B₂₃: "
                                       "no single sign convention makes it a curvature (docs/audit.md, the (68) row)")
def test_68_printed_is_antisymmetric(rng):
    q, _ = random_hinged_state(rng, L)
    Bp = paper_68(q[0], q[2], q[3])
    np.testing.assert_allclose(Bp, -Bp.T, rtol=1e-12, atol=1e-16)


def test_curvature_is_exterior_derivative_of_connection(lag, rng):
    """Independent route: B from central differences of A."""
    q, _ = random_hinged_state(rng, L)
    x = q[[0, 2, 3]]
    red = lag.reduce(1.0)
    eps = 1e-6
    dA = np.empty((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = eps
        dA[:, j] = (red.connection(x + e) - red.connection(x - e)) / (2 * eps)
    np.testing.assert_allclose(red.curvature(x), dA - dA.T, rtol=1e-6, atol=1e-12)


def _x2_momentum(r, l=L, m=MASS, mu=MU):
    """p² at x₂ (α = 0, β = π), paper eq. (78)."""
    return np.sqrt(4 * mu * m**2 * (r**2 + l**2) ** 3 / (r * (r**2 - l**2) ** 2))


def printed_prop3(r, l=L, m=MASS, mu=MU):
    """Hessian of V_p at x₂ as printed in Proposition 3."""
    krr = 2 * mu * m * (r**4 - 10 * r**2 * l**2 + l**4) / (r * (r**2 - l**2) ** 3)
    kaa = mu * m * (r**2 + l**2) * l / (r**2 - l**2) ** 2 - mu * m * r * l / (r + l) ** 3
    return np.diag([krr, kaa, kaa])


def corrected_prop3(r, l=L, m=MASS, mu=MU):
    """K_ββ corrected (docs/audit.md, the Prop. 3 row): μmrl/(r−l)³ − μm(r²+l²)l/(r²−l²)²."""
    K = printed_prop3(r, l, m, mu)
    K[2, 2] = mu * m * r * l / (r - l) ** 3 - mu * m * (r**2 + l**2) * l / (r**2 - l**2) ** 2
    return K


@pytest.mark.parametrize("printed", [
    pytest.param(True, marks=pytest.mark.xfail(strict=True, raises=AssertionError, reason="Proposition 3 prints K_ββ = K_αα at x₂; "
                                                "they agree to leading order in l/r only (docs/audit.md, the Prop. 3 row)")),
    False])
def test_hessian_at_x2(printed, lag):
    r = 1.0
    red = lag.reduce(_x2_momentum(r))
    x2 = np.array([r, 0.0, np.pi])
    np.testing.assert_allclose(red.amended_potential_gradient(x2), 0.0, atol=1e-12)
    ref = printed_prop3(r) if printed else corrected_prop3(r)
    np.testing.assert_allclose(red.amended_potential_hessian(x2), ref, rtol=1e-9, atol=1e-12)


def test_hessian_is_jacobian_of_gradient(pap, rng):
    q, qd = random_hinged_state(rng, L)
    red = pap.reduce(pap.momentum(q, qd))
    x = q[[0, 2, 3]]
    K = red.amended_potential_hessian(x)
    eps = 1e-6
    J = np.column_stack([(red.amended_potential_gradient(x + e) - red.amended_potential_gradient(x - e)) / (2 * eps)
                         for e in np.eye(3) * eps])
    np.testing.assert_allclose(K, J, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(K, K.T, rtol=1e-12, atol=1e-14)


def _k123(r, a, l=L, m=MASS, mu=MU):
    d2 = r**2 + l**2 + 2 * r * l * np.cos(a)
    k1 = mu * m * (r + l * np.cos(a)) ** 2 / d2**2.5
    k2 = mu * m * r * l * (r + l * np.cos(a)) * np.sin(a) / d2**2.5
    k3 = mu * m * r**2 * l**2 * np.sin(a) ** 2 / d2**2.5
    return k1, k2, k3, d2


@pytest.mark.parametrize("a", [0.3, 0.7, 2.0])
def test_hessians_of_props_5_and_6(lag, a):
    """x4 (α = β) and x5 (β = −α) at p² = 4μm²√(r²+l²+2rl cos α) (eqs. 80–81): K as printed
    in Props. 5 and 6, eigenvalues (−3k₃, 0, 2k₁ + k₃)."""
    r = 1.1
    k1, k2, k3, d2 = _k123(r, a)
    red = lag.reduce(np.sqrt(4 * MU * MASS**2 * np.sqrt(d2)))
    P5 = np.array([[2 * k1, -k2, -k2], [-k2, -k3, 2 * k3], [-k2, 2 * k3, -k3]])
    P6 = np.array([[2 * k1, -k2, k2], [-k2, -k3, -2 * k3], [k2, -2 * k3, -k3]])
    for x, P in ((np.array([r, a, a]), P5), (np.array([r, a, -a]), P6)):
        np.testing.assert_allclose(red.amended_potential_gradient(x), 0.0, atol=1e-13)
        K = red.amended_potential_hessian(x)
        np.testing.assert_allclose(K, P, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(np.linalg.eigvalsh(K), sorted([-3 * k3, 0.0, 2 * k1 + k3]), atol=1e-12)


def test_hessians_of_props_2_and_4(lag):
    """x1 (p² = 4μm²(r+l), eq. 77) and x3 (p² = 4μm²(r−l), eq. 79): K = diag(2μm/(r±l)³, 0, 0)."""
    r = 1.1
    for x, s in ((np.array([r, 0.0, 0.0]), 1), (np.array([r, np.pi, np.pi]), -1)):
        red = lag.reduce(np.sqrt(4 * MU * MASS**2 * (r + s * L)))
        np.testing.assert_allclose(red.amended_potential_gradient(x), 0.0, atol=1e-13)
        np.testing.assert_allclose(red.amended_potential_hessian(x),
                                   np.diag([2 * MU * MASS / (r + s * L) ** 3, 0.0, 0.0]), rtol=1e-11, atol=1e-14)


def _christoffel_of_49(r, a, b, l=L, m=MASS):
    """Γ^i_jk of the printed metric (49), independently of routhlab's mechanics: the first-kind
    symbols differentiated by sympy, raised with numpy's inverse of (49)."""
    R, A, Bt = sp.symbols("r a b")
    q = (R, sp.Symbol("nu"), A, Bt)
    sa, sb, ca, cb = sp.sin(A), sp.sin(Bt), sp.cos(A), sp.cos(Bt)
    M = sp.Matrix([[2 * m, m * l * (sa - sb), -m * l * sa, -m * l * sb],
                   [m * l * (sa - sb), 2 * m * (R**2 + l**2 + l * R * ca + l * R * cb), -m * l * (l + R * ca),
                    m * l * (l + R * cb)],
                   [-m * l * sa, -m * l * (l + R * ca), 2 * m * l**2, 0],
                   [-m * l * sb, m * l * (l + R * cb), 0, 2 * m * l**2]])
    sub = {R: r, A: a, Bt: b}
    low = np.array([[[float((sp.diff(M[s, j], q[k]) + sp.diff(M[s, k], q[j]) - sp.diff(M[j, k], q[s])).subs(sub)) / 2
                      for k in range(4)] for j in range(4)] for s in range(4)])
    return np.einsum("is,sjk->ijk", np.linalg.inv(paper_49(r, a, b, m, l)), low)


@pytest.mark.parametrize("l", [L, 0.3])
def test_appendix_84_87_are_the_printed_metric_but_gamma_1_12(l, rng):
    """Appendix (84)–(87) as transcribed (routhlab.report.appendix) against the Christoffel symbols of (49)
    computed without routhlab: 23 of 24 agree to rounding (measured ≤ 3e-11 relative; the worst is Γ²₂₂,
    a difference of near-equal terms at small l), with the printed common denominator f = 2 det(49)/(m⁴l⁴);
    the printed Γ¹₁₂ does not (ratio −1.0 … −6.3; session 12), and the numerator sympy gives does."""
    from routhlab.report import appendix
    for _ in range(3):
        r, a, b = 1.0 + 0.2 * rng.uniform(-1, 1), rng.uniform(-2.5, 2.5), rng.uniform(-2.5, 2.5)
        G = _christoffel_of_49(r, a, b, l=l)
        f = appendix.f_printed(r, a, b, l)
        assert 2 * np.linalg.det(paper_49(r, a, b, l=l)) / (MASS**4 * l**4) == pytest.approx(f, rel=1e-12)
        for (i, j, k), N in appendix.PRINTED.items():
            g = G[i - 1, j - 1, k - 1]
            assert G[i - 1, k - 1, j - 1] == pytest.approx(g, rel=1e-14, abs=1e-300)
            if (i, j, k) == (1, 1, 2):
                assert abs(N(r, a, b, l) / f / g - 1) > 0.5          # the printed Γ¹₁₂ is wrong
                assert appendix.gamma_1_12_correct(r, a, b, l) / f == pytest.approx(g, rel=1e-9)
            else:
                assert N(r, a, b, l) / f == pytest.approx(g, rel=1e-9), (i, j, k)
