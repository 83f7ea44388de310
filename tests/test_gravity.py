"""Extended bodies feel the gravity gradient: exact rods, MacCullagh laminae, bodies as point masses.

References, each independent of routhlab's formulation:
- the rod potential: mpmath quadrature of −(μ m/L) ∫ ds/|R + s u(φ)| at 30 digits;
- the pitch frequencies: the potential as its Legendre series (1/|R − ρ| = Σ ρⁿ Pₙ(cos γ)/Rⁿ⁺¹,
  moments Σ m sⁿ of the two tip masses and the rod) and the 2×2 gyroscopic pencil
  det(s² h + s p B + K) = 0 of the (r, α) motion written by hand (h_rr = M, h_αα = I M r²/(M r² + I),
  B_rα = 2 M r I/(M r² + I)², K the Hessian of V + p²/2(M r² + I)); SymPy, exact arithmetic;
- the classical limit (ω_p/ω)² → 3(B − A)/C of the gravity-gradient pitch libration (e.g. Hughes,
  *Spacecraft Attitude Dynamics*, ch. 9) and √3 for a dumbbell or a rod.
"""

import math

import mpmath
import numpy as np
import pytest
import sympy as sp

import routhlab as rl
from routhlab.model import Angle, Lamina, ModelError, PointMass, Rod, Segment


def _rod_model(L, m=1.0, mu=1.0):
    return rl.Model("rod", ("r", "alpha"), (PointMass(m, (), "rod", shape=Rod(L, Angle({"alpha": 1.0}))),), mu)


def test_rod_potential_and_forces_match_quadrature(rng):
    """The closed form −(2μm/L) atanh(L/(d₁ + d₂)) against 30-digit quadrature, for rods from 1e-3 to 0.9 of
    their distance; potential to 1e-14, force and torque to 1e-13 (measured: ≤ 4.4e-16 and ≤ 6.7e-16)."""
    mpmath.mp.dps = 30
    mu, m = 1.3, 0.7
    for L in (0.005, 0.3, 1.5):
        mech = rl.mechanics(_rod_model(L, m, mu))
        for _ in range(4):
            r, a = rng.uniform(1.7, 2.5) if L > 1 else rng.uniform(0.8, 1.5), rng.uniform(-np.pi, np.pi)
            q = np.array([r, 0.3, a])
            R, A = mpmath.mpf(r), mpmath.mpf(a)
            d = lambda s: mpmath.sqrt(R**2 + 2 * R * s * mpmath.cos(A) + s**2)  # noqa: E731
            ends = [-mpmath.mpf(L) / 2, mpmath.mpf(L) / 2]
            V = -mu * m / L * mpmath.quad(lambda s: 1 / d(s), ends)
            Fr = mu * m / L * mpmath.quad(lambda s: (R + s * mpmath.cos(A)) / d(s) ** 3, ends)
            Fa = mu * m / L * mpmath.quad(lambda s: -R * s * mpmath.sin(A) / d(s) ** 3, ends)
            assert mech.potential(q) == pytest.approx(float(V), rel=1e-14, abs=0)
            g = mech.potential_gradient(q)
            assert g[0] == pytest.approx(float(Fr), rel=1e-13)
            assert g[2] == pytest.approx(float(Fa), rel=1e-13, abs=1e-13 * abs(float(Fr)) * L)


_r, _a, _P2 = sp.symbols("r alpha P2", positive=True)


def _pencil_freqs(V, M, I):
    """|s| of both modes at the relative equilibrium r = 1, α = 0 of a rigid body of mass M and pitch
    inertia I (centre of mass at radius r, attitude α) with potential V(r, α) — the 2×2 gyroscopic pencil
    written by hand; returns (sorted |s|, ω)."""
    s2 = sp.Symbol("s2")   # s², negative on the imaginary axis
    gnn = M * _r**2 + I
    Vp = V + _P2 / (2 * gnn)
    at = {_r: 1, _a: 0}
    p2 = sp.solve(sp.diff(Vp, _r).subs(at), _P2)[0]
    Krr, Kaa = (sp.diff(Vp, v, 2).subs(at).subs(_P2, p2) for v in (_r, _a))
    haa = (I * M * _r**2 / gnn).subs(at)
    B = (2 * M * _r * I / gnn**2).subs(at)
    w = sp.sqrt(p2) / gnn.subs(at)
    roots = sp.solve((M * s2 + Krr) * (haa * s2 + Kaa) + p2 * B**2 * s2, s2)
    return sorted(float(sp.sqrt(-rt).evalf(30)) for rt in roots), float(w.evalf(30))


def _legendre_pitch(eps, m_tip, m_rod, nmax=10):
    """The rod dumbbell at radius 1 (μ = 1), its potential as the Legendre series."""
    e = sp.nsimplify(eps)
    mom = lambda n: 2 * m_tip * (e / 2) ** n + m_rod * (e / 2) ** n / (n + 1)  # noqa: E731  Σ m sⁿ (even n)
    V = -sum(mom(n) / _r ** (n + 1) * sp.legendre(n, sp.cos(_a)) for n in range(0, nmax + 1, 2))
    return _pencil_freqs(V, 2 * m_tip + m_rod, mom(2))


@pytest.mark.parametrize("eps", [0.05, 0.005])
def test_rod_dumbbell_pitch_is_root3_with_its_eps2_correction(eps):
    """A dumbbell whose rod is as heavy as each tip: pitch (ω_p/ω)² = 3 + O(ε²) (the lumped rod gave
    3·I_points/(I_points + m_rod L²/12) = 2.5715 at ε = 0.005), both modes against the Legendre route to
    1e-11 (measured 4.3e-13 and 2.3e-13: the rounding of the equilibrium and the pencil, not of the Legendre series)."""
    model = rl.models.dumbbell(length=eps, masses=1.0, link_mass=1.0)
    eq = [e for e in rl.relative_equilibria(model, radius=1.0) if abs(math.sin(e.x[1])) < 1e-9][0]
    got = sorted({round(abs(s.imag), 12) for s in eq.stability.spectrum})
    ref, w = _legendre_pitch(eps, 1, 1)
    assert eq.orbital_rate == pytest.approx(w, rel=1e-13)
    np.testing.assert_allclose(got, ref, rtol=1e-11)
    pitch2 = (got[1] / eq.orbital_rate) ** 2
    # the O(ε²) correction (measured +2.35 ε² for these masses; its coefficient is tested against the series)
    assert 1.0 * eps**2 < pitch2 - 3 < 4.0 * eps**2


def test_rod_dumbbell_pitch_correction_coefficient():
    """The ε² coefficient of (ω_p/ω)² − 3 from routhlab at ε = 0.02 and 0.01 against its series from the
    Legendre route (SymPy, exact) — agreement to O(ε²) of the coefficient."""
    e, r, a, P2 = sp.symbols("epsilon r alpha P2", positive=True)
    s2 = sp.Symbol("s2")
    mt, mr = 1, 1
    M = 2 * mt + mr
    mom = lambda n: 2 * mt * (e / 2) ** n + sp.Rational(mr, n + 1) * (e / 2) ** n  # noqa: E731
    I = mom(2)
    V = -sum(mom(n) / r ** (n + 1) * sp.legendre(n, sp.cos(a)) for n in (0, 2, 4))
    gnn = M * r**2 + I
    Vp = V + P2 / (2 * gnn)
    at = {r: 1, a: 0}
    p2 = sp.solve(sp.diff(Vp, r).subs(at), P2)[0]
    Krr, Kaa = (sp.diff(Vp, v, 2).subs(at).subs(P2, p2) for v in (r, a))
    haa, B, w2 = (I * M / gnn).subs(at), (2 * M * I / gnn**2).subs(at), p2 / gnn.subs(at) ** 2
    roots = sp.solve((M * s2 + Krr) * (haa * s2 + Kaa) + p2 * B**2 * s2, s2)
    pitch = [rt for rt in roots if abs(float((-rt / w2).subs(e, sp.Rational(1, 100))) - 3) < 0.5][0]
    c2 = float(sp.series(-pitch / w2, e, 0, 4).removeO().coeff(e, 2))
    for eps in (0.02, 0.01):
        model = rl.models.dumbbell(length=eps, masses=1.0, link_mass=1.0)
        eq = [q for q in rl.relative_equilibria(model, radius=1.0) if abs(math.sin(q.x[1])) < 1e-9][0]
        w = max(abs(s.imag) for s in eq.stability.spectrum)
        assert ((w / eq.orbital_rate) ** 2 - 3) / eps**2 == pytest.approx(c2, abs=2 * eps**2)


def _pitch2(model):
    eq = [e for e in rl.relative_equilibria(model, radius=1.0)
          if abs(math.sin(e.x[1])) < 1e-9 and e.stability.verdict != "unstable"][0]
    # the pitch mode: the one that is not the epicyclic (radial) frequency ≈ ω
    return max(((abs(s.imag) / eq.orbital_rate) ** 2 for s in eq.stability.spectrum), key=lambda v: abs(v - 1))


@pytest.mark.parametrize("size", [1e-2, 1e-3])
def test_lamina_pitch_tends_to_3_B_minus_A_over_C(size):
    """A rigid body with A = Jyy, B = Jxx (in-plane principal moments of inertia), C = A + B:
    (ω_p/ω)² = 3(B − A)/C + O(J/(m R²)) (measured deviation 7.0 (Jxx + Jyy)/(m R²)); both modes agree with
    the hand-written pencil of the MacCullagh potential to 1e-11; with order 0 (point mass) there is no
    pitch stiffness at all."""
    Jxx, Jyy = 2.0 * size**2, 0.5 * size**2
    model = rl.models.rigid_body(mass=1.0, moments=(Jxx, Jyy, 0.0))
    eq = [e for e in rl.relative_equilibria(model, radius=1.0) if abs(math.sin(e.x[1])) < 1e-9
          and e.stability.verdict != "unstable"][0]
    got = sorted({round(abs(s.imag), 13) for s in eq.stability.spectrum})
    jx, jy = sp.nsimplify(Jxx), sp.nsimplify(Jyy)
    # MacCullagh for this body: R̂ in body axes is (cos α, −sin α)
    V = -1 / _r - (3 * (jx * sp.cos(_a) ** 2 + jy * sp.sin(_a) ** 2) - (jx + jy)) / (2 * _r**3)
    ref, w = _pencil_freqs(V, 1, jx + jy)
    np.testing.assert_allclose(got, ref, rtol=1e-11)
    limit = 3 * (Jxx - Jyy) / (Jxx + Jyy)
    pitch2 = min(((g / eq.orbital_rate) ** 2 for g in got), key=lambda v: abs(v - limit))
    assert pitch2 == pytest.approx(limit, abs=10 * (Jxx + Jyy))
    lumped = rl.mechanics(rl.models.rigid_body(mass=1.0, moments=(Jxx, Jyy, 0.0), order=0)).reduce(1.0)
    assert abs(lumped.amended_potential_hessian([1.0, 0.3])[1, 1]) < 1e-30


def test_lamina_product_of_inertia_turns_the_stable_attitude():
    """With Jxy ≠ 0 the principal axis of largest second moment (not the ξ axis) points radially (the
    minimum of −(3μ/2R³) R̂ᵀJR̂ over attitude)."""
    J = (2e-6, 0.5e-6, 0.4e-6)
    model = rl.models.rigid_body(mass=1.0, moments=J)
    red = rl.mechanics(model).reduce(1.0)
    # in the body's axes the radial direction is (cos α, −sin α): R̂ᵀJR̂ = Jxx cos²α − 2 Jxy sin α cos α +
    # Jyy sin²α is largest (the torque vanishes, stably) at α = −½ atan2(2 Jxy, Jxx − Jyy)
    alpha = -0.5 * math.atan2(2 * J[2], J[0] - J[1])
    assert red.amended_potential_gradient([1.0, alpha])[1] == pytest.approx(0.0, abs=1e-22)
    assert red.amended_potential_gradient([1.0, alpha + 0.1])[1] > 1e-7     # restoring on both sides
    assert red.amended_potential_gradient([1.0, alpha - 0.1])[1] < -1e-7


def test_body_of_point_masses_agrees_with_its_lamina_to_order_eps2():
    """Four masses m/4 at (±a, 0), (0, ±b): Jxx = m a²/2, Jyy = m b²/2. The exact point-mass body agrees with
    the Legendre series of its potential (n ≤ 10, hand-written pencil) to 1e-11; its MacCullagh lamina differs
    in (ω_p/ω)² by O((a/R)²) (the octupole vanishes by symmetry): the difference falls 100-fold when a does
    10-fold (measured 8.37 a² and 8.37 a²)."""
    diffs = []
    for a in (2e-2, 2e-3):
        b = 0.5 * a
        pts = rl.models.rigid_body(points=[(0.25, a, 0), (0.25, -a, 0), (0.25, 0, b), (0.25, 0, -b)])
        lam = rl.models.rigid_body(mass=1.0, moments=(a**2 / 2, b**2 / 2, 0.0))
        A, Bq = sp.nsimplify(a), sp.nsimplify(b)
        V = -sum(sp.Rational(1, 4) * rho**n / _r ** (n + 1) * sp.legendre(n, sp.cos(_a + th))
                 for rho, th in ((A, 0), (A, sp.pi), (Bq, sp.pi / 2), (Bq, -sp.pi / 2)) for n in range(0, 11, 2))
        ref, _ = _pencil_freqs(V, 1, (A**2 + Bq**2) / 2)
        eq = [e for e in rl.relative_equilibria(pts, radius=1.0) if abs(math.sin(e.x[1])) < 1e-9
              and e.stability.verdict != "unstable"][0]
        np.testing.assert_allclose(sorted({round(abs(s.imag), 13) for s in eq.stability.spectrum}), ref, rtol=1e-11)
        diffs.append(abs(_pitch2(pts) - _pitch2(lam)) / a**2)
    assert 1.0 < diffs[0] < 20.0
    assert diffs[1] == pytest.approx(diffs[0], rel=1e-2)


def test_body_given_as_point_masses_is_exactly_those_point_masses(rng):
    """rigid_body(points=[(1, L/2, 0), (1, −L/2, 0)]) *is* the dumbbell: the same kernels, bit for bit."""
    L = 0.01
    body = rl.mechanics(rl.models.rigid_body(points=[(1.0, L / 2, 0.0), (1.0, -L / 2, 0.0)]))
    bell = rl.mechanics(rl.models.dumbbell(length=L, masses=1.0))
    assert body.model.structure_key == bell.model.structure_key
    for _ in range(3):
        q = np.array([rng.uniform(0.9, 1.1), 0.2, rng.uniform(-3, 3)])
        qd = rng.normal(0, 0.1, 3)
        assert body.potential(q) == bell.potential(q)
        assert np.array_equal(body.inertia(q), bell.inertia(q))
        assert np.array_equal(body.accelerations(q, qd), bell.accelerations(q, qd))


def test_a_rod_whose_end_reaches_the_centre_is_a_collision():
    """A rod falling end first: the collision check looked at its centre only, so the run went on past the
    instant its end reached the centre of attraction (where its potential is singular) and stopped as
    "non-finite" or a failed Newton solve. Its reach counts: the status is "collision", at its end."""
    L = 0.5
    rod = _rod_model(L)
    tr = rl.simulate(rod, [1.0, 0.0], [-0.5, 0.0], nu_dot0=0.0, t_end=3.0, dt=1e-3, method="midpoint",
                     energy_limit=np.inf)
    # the step cannot follow the end into the singular potential (Newton fails within ~0.01 of it) or a
    # saved row finds it inside the collision radius: either way the message names the rod's end
    assert tr.status in ("collision", "newton failed") and "the rod of rod (an end)" in tr.message, tr.message
    assert tr.x[:, 0].min() > L / 2 and tr.x[-1, 0] - L / 2 < 0.05
    with pytest.raises(ValueError, match=r"the rod of rod \(an end\) starts 0 from the centre"):
        rl.simulate(rod, [0.2, 0.0], [0.0, 0.0], nu_dot0=0.0, t_end=1.0, dt=1e-3)


def test_rod_links_keep_momentum_and_energy_in_a_run():
    """The hinged pair with massive links (rods) integrates with p exact and energy bounded (gauss8)."""
    model = rl.models.hinged_pair(length=0.05, link_mass=0.3)
    tr = rl.simulate(model, x0=[1.0, 0.5, 0.7], xdot0=[0.0, 0.01, -0.02], nu_dot0=1.0, t_end=20.0, dt=0.01,
                     method="gauss8")
    assert tr.status == "ok"
    mech = rl.mechanics(model)
    q = np.column_stack([tr.x[:, 0], tr.nu, tr.x[:, 1:]])
    qd = np.column_stack([tr.xdot[:, 0], tr.nu_dot, tr.xdot[:, 1:]])
    p = np.array([mech.momentum(a, b) for a, b in zip(q, qd)])
    E = np.array([mech.energy(a, b) for a, b in zip(q, qd)])
    # recomputed from the saved states with the unreduced formulas (measured: p to 3.2e-16, E to 1.3e-13)
    assert np.abs(p - p[0]).max() < 2e-15 * abs(p[0])
    assert np.abs(E - E[0]).max() < 5e-13 * abs(E[0])


def test_shapes_validate_their_arguments():
    with pytest.raises(ModelError, match=r"Rod\(length\) must be > 0 \(got 0.0\)"):
        Rod(0.0, Angle({"alpha": 1.0}))
    with pytest.raises(ModelError, match=r"three numbers \(Jxx, Jyy, Jxy\)"):
        Lamina((1.0, 2.0), Angle())
    with pytest.raises(ModelError, match=r"Jxy² > Jxx·Jyy"):
        Lamina((1.0, 1.0, 2.0), Angle())
    with pytest.raises(ModelError, match=r"Jxx \+ Jyy \(the moment of inertia\) must be > 0"):
        Lamina((0.0, 0.0, 0.0), Angle())
    with pytest.raises(ModelError, match=r"Lamina\(order=3\)"):
        Lamina((1.0, 1.0, 0.0), Angle(), order=3)
    with pytest.raises(ModelError, match=r"shape\) must be a Rod, a Lamina, a Polygon or None \(got float\)"):
        PointMass(1.0, shape=1.0)
    with pytest.raises(ModelError, match=r"not one of the model's angular coordinates"):
        rl.Model("x", ("r", "alpha"), (PointMass(1.0, shape=Rod(1e-3, Angle({"beta": 1.0}))),))
    with pytest.raises(ModelError, match=r"rigid_body\(points\[0\]=\(1.0, 2.0\)\): each point is \(m, xi, eta\)"):
        rl.models.rigid_body(points=[(1.0, 2.0)])
    with pytest.raises(ModelError, match=r"the points coincide .* no moment of inertia"):
        rl.models.rigid_body(points=[(1.0, 0.1, 0.2), (2.0, 0.1, 0.2)])


def test_shapes_survive_files_locking_and_scaling(tmp_path):
    """to_data/from_data, TOML, Model.locked and Model.scaled carry rods and laminae."""
    from routhlab.model import load_model

    m = rl.models.hinged_pair(length=0.01, link_mass=0.2)
    assert rl.Model.from_data(m.to_data()).key == m.key
    f = tmp_path / "body.toml"
    f.write_text('name = "plate"\ncoordinates = ["r", "alpha"]\n[[masses]]\nmass = 2.0\n'
                 'shape = {kind = "lamina", moments = [2e-6, 5e-7, 0.0], angle = {alpha = 1}}\n'
                 '[[masses]]\nmass = 0.5\npath = [{length = 0.01, angle = {alpha = 1}}]\n'
                 'shape = {kind = "rod", length = 0.004, angle = {alpha = 1}, offset = 1.5707963267948966}\n')
    g = load_model(f)
    assert isinstance(g.masses[0].shape, Lamina) and g.masses[0].shape.moments == (2e-6, 5e-7, 0.0)
    assert isinstance(g.masses[1].shape, Rod) and g.masses[1].shape.angle.offset == pytest.approx(math.pi / 2)
    locked = m.locked("hinge", math.pi)
    assert [pm.shape.angle.coefficients for pm in locked.masses if pm.shape] == [{"alpha": -1.0}, {"alpha": -1.0}]
    s = m.scaled(2.0)
    assert s.masses[2].shape.length == pytest.approx(0.005)
    # a scaled model has the same dynamics in the paper's units: V scales by m μ / R
    q = np.array([0.5, 0.0, 0.4, 0.6])
    assert rl.mechanics(s).potential(q) == pytest.approx(rl.mechanics(m).potential(q * [2, 1, 1, 1]) * 2.0, rel=1e-14)
    bad = tmp_path / "bad.toml"
    bad.write_text('coordinates = ["r"]\n[[masses]]\nmass = 1.0\nshape = {kind = "disc"}\n')
    with pytest.raises(rl.ModelFileError, match=r"masses\[0\]\.shape\.kind must be 'rod', 'lamina' or 'polygon'"):
        load_model(bad)
    bad.write_text('coordinates = ["r", "alpha"]\n[[masses]]\nmass = 1.0\n'
                   'shape = {kind = "lamina", moments = [1e-6, "x", 0.0], angle = {alpha = 1}}\n')
    with pytest.raises(rl.ModelFileError, match=r"masses\[0\]\.shape\.moments\[1\] must be a number \(got 'x'\)"):
        load_model(bad)
    bad.write_text('coordinates = ["r", "alpha"]\n[[masses]]\nmass = 1.0\nshape = {kind = "rod", angle = {alpha = 1}}\n')
    with pytest.raises(rl.ModelFileError, match=r"masses\[0\]\.shape is missing the required key 'length'"):
        load_model(bad)


def test_atanh_series_matches_mpmath_taylor():
    """The truncated-power-series atanh (normal forms expand the rod potential with it) against
    mpmath's Taylor coefficients."""
    from routhlab.normalform.poly import Poly, atanh, ring

    mpmath.mp.dps = 30
    R = ring(1, 7)
    c = 0.3
    f = atanh(Poly.linear(R, [1.0], c))
    ref = mpmath.taylor(mpmath.atanh, c, 7)
    got = [f.constant_term()] + [f.parts[k][0] for k in range(1, 8)]
    np.testing.assert_allclose(got, [float(v) for v in ref], rtol=1e-14)


def test_lumped_models_unchanged_bit_for_bit():
    """The paper's lumped models (point masses, massless links) give the very numbers they gave before
    extended bodies existed: tests/data/lumped_b59296d.json was written by commit b59296d running the
    same calls (potential, inertia, energy, accelerations and a 50-step midpoint run), as float.hex;
    V, M and E must match bit for bit."""
    import json
    from pathlib import Path

    ref = json.loads((Path(__file__).parent / "data" / "lumped_b59296d.json").read_text())
    q = np.array([1.01, 0.3, 0.7, 0.4])
    qd = np.array([0.001, 0.99, 0.02, -0.03])
    models = {"hinged_pair": rl.models.hinged_pair(), "hinged_pair_paper": rl.models.hinged_pair(metric="paper"),
              "hinged_pair_hm": rl.models.hinged_pair(hinge_mass=0.1), "dumbbell": rl.models.dumbbell(masses=(1.0, 2.0))}
    for name, m in models.items():
        mech = rl.mechanics(m)
        n = m.n + 1
        want = ref[name]
        assert mech.potential(q[:n]).hex() == want["V"], name
        assert [float(v).hex() for v in np.ravel(mech.inertia(q[:n]))] == want["M"], name
        assert float(mech.energy(q[:n], qd[:n])).hex() == want["E"], name
        if "acc" in want:
            # these pass through LAPACK, whose kernels are chosen per CPU: equal to 2 ulp here (measured: bitwise)
            unhex = lambda vals: np.array([float.fromhex(v) for v in vals])  # noqa: E731
            np.testing.assert_allclose(mech.accelerations(q[:n], qd[:n]), unhex(want["acc"]), rtol=4.5e-16, atol=0)
            tr = rl.simulate(m, x0=[1.0] + [0.4] * (m.n - 1), xdot0=[0.0] * m.n, nu_dot0=1.0, t_end=0.5, dt=0.01,
                             method="midpoint")
            got = np.concatenate([tr.x[-1], tr.xdot[-1], [tr.nu[-1]]])
            np.testing.assert_allclose(got, unhex(want["sim"]), rtol=4.5e-16, atol=1e-18)


def test_lamina_with_offset_axes_and_product_of_inertia_against_its_point_masses():
    """Three unequal point masses (no symmetry, Jxy ≠ 0) on a body at the end of a segment, body axes turned by
    an offset: the lamina with the same mass and second moments reproduces their quadrupole term, V − V_monopole,
    up to the octupole, a relative error ∝ 1/R (it falls 10-fold for a 10-fold R). A wrong body axis, sign of Jxy or
    factor would leave an O(1) error."""
    pts = [(1.0, 0.004, 0.001), (0.5, -0.006, 0.003), (0.8, 0.001, -0.005)]
    M = sum(m for m, _, _ in pts)
    cx, cy = (sum(m * a for m, a, _ in pts) / M, sum(m * b for m, _, b in pts) / M)
    rel = [(m, a - cx, b - cy) for m, a, b in pts]
    J = (sum(m * a * a for m, a, _ in rel), sum(m * b * b for m, _, b in rel), sum(m * a * b for m, a, b in rel))
    assert abs(J[2]) > 0.1 * J[0]
    arm = Segment(0.3, Angle({"alpha": 1.0}, 0.2))
    body = Angle({"beta": 1.0}, 0.7)
    coords = ("r", "alpha", "beta")
    exact = rl.Model("pts", coords, tuple(PointMass(m, (arm, Segment(math.hypot(a, b), Angle({"beta": 1.0},
                                                                                      0.7 + math.atan2(b, a))))) for m, a, b in rel))
    lam = rl.Model("lam", coords, (PointMass(M, (arm,), shape=Lamina(J, body)),))
    mono = rl.Model("mono", coords, (PointMass(M, (arm,), shape=Lamina(J, body, order=0)),))
    errs = []
    for R in (20.0, 200.0):
        q = [R, 0.0, 0.4, -1.1]
        V0 = rl.mechanics(mono).potential(q)
        quad_exact = rl.mechanics(exact).potential(q) - V0
        quad_lam = rl.mechanics(lam).potential(q) - V0
        errs.append(abs(quad_lam / quad_exact - 1))
    assert errs[0] < 0.05
    assert errs[1] == pytest.approx(errs[0] / 10, rel=0.15)


def test_lamina_with_wheel_survives_data_scaling_and_locking():
    m = rl.models.rigid_body(mass=2.0, moments=(2e-6, 5e-7, -3e-7), wheel=1e-7)
    assert rl.Model.from_data(m.to_data(), hinges={k: a.to_data() for k, a in m.hinges.items()}).key == m.key
    s = m.scaled(2.0)
    assert s.masses[0].shape.moments == pytest.approx((2e-6 / 8, 5e-7 / 8, -3e-7 / 8))
    q = np.array([0.6, 0.0, 0.3, 0.2])
    # the nondimensional form (lengths / R, masses / m₁, μ → 1) has V / (μ m₁ / R): here μ m₁ / R = 1·2/2
    assert rl.mechanics(s).potential(q) == pytest.approx(rl.mechanics(m).potential(q * [2, 1, 1, 1]) / 1.0, rel=1e-13)
    locked = m.locked("wheel", 0.0)
    assert locked.coordinates == ("r", "alpha") and locked.masses[0].shape.angle.coefficients == {"alpha": 1.0}
    assert isinstance(rl.models.rigid_body(mass=1.0, moments=(1e-6, 1e-6, 0.0), order=np.int64(2)).masses[0].shape.order,
                      int)


def _plate_reference(vertices, r, alpha, mass, mu=1.0, degree=4):
    """−μ(m/A)∬ dA/|ρ| of a plate (vertices about its centroid, body ξ axis at α to the radial line), and its
    α-derivative: 30-digit Gauss–Legendre quadrature (3·2^(degree−1) = 24 nodes a side) over the fan of
    triangles from the centroid (the integrand is smooth: the centre of attraction is outside the plate)."""
    mpmath.mp.dps = 30
    from mpmath.calculus.quadrature import GaussLegendre
    # mpmath's own nodes: NumPy's carry 1e-16 errors, which the small torque (a fraction (ρ/R)² of the
    # integrand) would amplify
    xg, wg = zip(*GaussLegendre(mpmath.mp).calc_nodes(degree, mpmath.mp.prec))
    vs = [(mpmath.mpf(x), mpmath.mpf(y)) for x, y in vertices]
    c, s = mpmath.cos(alpha), mpmath.sin(alpha)
    V = dV = A = mpmath.mpf(0)
    for k in range(len(vs)):
        (x1, y1), (x2, y2) = vs[k], vs[(k + 1) % len(vs)]
        J = x1 * y2 - y1 * x2
        A += J / 2
        for xi, wi in zip(xg, wg):
            u = (mpmath.mpf(xi) + 1) / 2
            for xj, wj in zip(xg, wg):
                v = (xj + 1) / 2 * (1 - u)
                px, py = u * x1 + v * x2, u * y1 + v * y2
                wx, wy = c * px - s * py + r, s * px + c * py
                d = mpmath.sqrt(wx * wx + wy * wy)
                w = wi * wj / 4 * (1 - u) * J
                V += w / d
                dV += w * r * wy / d**3          # ∂(1/d)/∂α = −(w·∂w/∂α)/d³, ∂w/∂α = (−wy, wx − r)
    return float(-mu * mass / A * V), float(-mu * mass / A * dV)


# four vertices each (one kernel structure for both and the rectangle below)
PLATES = {"quadrilateral": [(0, 0), (0.004, 0), (0.005, 0.002), (0.001, 0.003)],
          "dart (not convex, clockwise)": [(0, 0), (0.001, 0.002), (0, 0.004), (0.004, 0.002)]}


@pytest.mark.parametrize("name", sorted(PLATES))
def test_polygon_potential_and_torque_match_quadrature(name):
    """A uniform polygonal plate (rigid_body(polygon=...)), convex and not, against 30-digit quadrature from
    1.5 to 3e5 times its size: the potential to 1e-15 relative; the torque to 1e-12 up to 5 sizes (measured
    ≤ 1.7e-13), to 3e-11 at 300 sizes (measured 1.2e-12 and 8.1e-12 for the dart: the edge sum's monopole and
    first moment are taken out analytically; the plain edge sum lost (R/ρ)³ of the tidal part, 1e-8 there)
    and to 3e-8 at 3e5 (measured 1.2e-9 and 5.7e-9: R/ρ·1e-16·C, like a point-mass body)."""
    m = rl.models.rigid_body(mass=1.3, polygon=PLATES[name], mu=0.9)
    mech = rl.mechanics(m)
    verts = m.masses[0].shape.vertices
    for r, a, torque_rel in [(0.0065, -2.0, 1e-12), (0.02, 1.1, 1e-12), (1.0, 0.3, 3e-11), (1e3, 0.7, 3e-8)]:
        V, dV = _plate_reference(verts, r, a, 1.3, mu=0.9)
        q = np.array([r, 0.0, a])
        assert mech.potential(q) == pytest.approx(V, rel=1e-15, abs=0)
        assert mech.potential_gradient(q)[2] == pytest.approx(dV, rel=torque_rel, abs=0)


def test_polygon_plate_pitch_tends_to_3_B_minus_A_over_C_and_to_its_lamina():
    """A uniform 2w × w rectangle: B = Jxx = m w²/3, A = Jyy = m w²/12, (ω_p/ω)² → 3(B − A)/C = 1.8; the
    exact plate and its MacCullagh lamina (same moments) differ by O((w/R)²) — the octupole vanishes by
    symmetry — measured 1.522 w² and 1.525 w² at w = 2e-2, 2e-3; the plate's own deviation from 1.8 is
    4.44 w² and 4.45 w². Radial attitudes are nonlinearly stable, along-track unstable."""
    diffs, devs = [], []
    for w in (2e-2, 2e-3):
        plate = rl.models.rigid_body(mass=1.0, polygon=[(-w, -w / 2), (w, -w / 2), (w, w / 2), (-w, w / 2)])
        J = plate.masses[0].shape.second_moments(1.0)
        assert J[0] == pytest.approx(w**2 / 3, rel=1e-14) and J[1] == pytest.approx(w**2 / 12, rel=1e-14)
        verdicts = {round(abs(e.x[1]) / (math.pi / 2)): e.stability.verdict
                    for e in rl.relative_equilibria(plate, radius=1.0)}
        assert verdicts == {0: "nonlinearly stable", 1: "unstable", 2: "nonlinearly stable"}
        lam = rl.models.rigid_body(mass=1.0, moments=J)
        diffs.append((_pitch2(plate) - _pitch2(lam)) / w**2)
        devs.append((_pitch2(plate) - 1.8) / w**2)
    assert 1.0 < diffs[0] < 2.0 and diffs[1] == pytest.approx(diffs[0], rel=1e-2)
    assert 3.0 < devs[0] < 6.0 and devs[1] == pytest.approx(devs[0], rel=1e-2)


def test_polygon_shapes_are_checked_and_share_kernels(tmp_path):
    """Vertices are validated; a clockwise plate is the same plate; plates that differ only in their vertices'
    values share one kernel module (the vertex count is structure); TOML takes them."""
    from routhlab.model import Polygon
    body = Angle({"alpha": 1.0})
    for bad, msg in [([(0, 0), (1, 0)], "at least 3 vertices"), ([(0, 0), (1, 0), (2, 0)], "no area"),
                     ([(0, 0), (2, 2), (2, 0), (0, 1)], "edges 1 and 3 cross"),
                     ([(0, 0), (1, 0), (0, 1)], r"centre of mass is at \(0.333333, 0.333333\)"),
                     ([(0, 0), (1, 0), ("a", 1)], r"Polygon\(vertices\[2\]\) ξ must be a real number")]:
        with pytest.raises(ModelError, match=msg):
            Polygon(tuple(bad), body)
    with pytest.raises(ModelError, match="give points= or polygon=, not both"):
        rl.models.rigid_body(polygon=[(0, 0), (1, 0), (0, 1)], points=[(1, 0, 0), (1, 1, 0)])
    ccw = rl.models.rigid_body(polygon=[(0, 0), (0.002, 0), (0.002, 0.001)])
    cw = rl.models.rigid_body(polygon=[(0, 0), (0.002, 0.001), (0.002, 0)])
    a, b = ccw.masses[0].shape, cw.masses[0].shape           # the same boundary, counter-clockwise, from
    assert sorted(a.vertices) == sorted(b.vertices) and a.area == b.area > 0     # another vertex
    assert set(zip(a.vertices, a.vertices[1:] + a.vertices[:1])) == set(zip(b.vertices, b.vertices[1:] + b.vertices[:1]))
    big = rl.models.rigid_body(polygon=[(0, 0), (0.02, 0), (0.02, 0.01)])
    assert big.structure_key == ccw.structure_key
    assert rl.Model.from_data(big.to_data()).key == big.key
    np.testing.assert_allclose(big.scaled(2.0).masses[0].shape.vertices, np.array(big.masses[0].shape.vertices) / 2)
    f = tmp_path / "plate.toml"
    f.write_text('name = "plate"\ncoordinates = ["r", "alpha"]\n[[masses]]\nmass = 1.0\n'
                 'shape = { kind = "polygon", vertices = [[-1e-3, -1e-3], [1e-3, -1e-3], [1e-3, 1e-3], [-1e-3, 1e-3]], '
                 'angle = { alpha = 1.0 } }\n')
    m = rl.load_model(f)
    assert m.masses[0].inertia == pytest.approx(2 * (1e-3) ** 2 / 3, rel=1e-14)     # a square: m(a² + a²)/3
    with pytest.raises(ModelError, match=r"vertices\[0\] must be a pair of numbers"):
        f.write_text(f.read_text().replace("[-1e-3, -1e-3]", "[true, -1e-3]"))
        rl.load_model(f)


def test_atanh_minus_has_no_cancellation_in_any_of_its_forms():
    """g(x) = atanh(x) − x, the polygon's edge term: scalar (kernels), NumPy (lambdify), truncated series
    (normal forms) and SymPy (derivative, evalf) against 30-digit mpmath, from x = 1e-8 to 0.99
    (measured ≤ 2.3e-16 relative; the plain difference loses 3/x² ulp: 100% at 1e-8)."""
    from routhlab.mechanics.special import _numpy, atanh_minus, atanh_minus_scalar    # noqa: F401 (PEP 562)
    from routhlab.normalform import poly
    mpmath.mp.dps = 30
    xs = [1e-8, 1e-4, 0.05, 0.3, 0.4999, 0.5, 0.7, 0.99, -0.2]
    ref = [float(mpmath.atanh(mpmath.mpf(x)) - mpmath.mpf(x)) for x in xs]
    for x, r in zip(xs, ref):
        assert atanh_minus_scalar(x) == pytest.approx(r, rel=4e-16 if abs(x) < 0.5 else 2e-15)
    np.testing.assert_allclose(_numpy(np.array(xs)), ref, rtol=2e-15)
    u = sp.Symbol("u")
    assert sp.diff(atanh_minus(u), u) == u**2 / (1 - u**2)
    assert float(atanh_minus(sp.Float(1e-6)).evalf(30)) == pytest.approx(float(mpmath.mpf(1e-6) ** 3 / 3), rel=1e-12)
    # high precision keeps its digits (the review found 12 lost at 1e-6 and a 40-digit Float rounded to double)
    mpmath.mp.dps = 60
    tiny = mpmath.mpf(1) / 10**6
    exact = mpmath.atanh(tiny) - tiny
    assert abs(mpmath.mpf(atanh_minus(sp.Rational(1, 10**6)).evalf(30)._mpf_) / exact - 1) < 1e-28
    assert abs(mpmath.mpf(atanh_minus(sp.Float("0.1", 40))._mpf_) / (mpmath.atanh(mpmath.mpf("0.1")) - mpmath.mpf("0.1"))
               - 1) < 1e-38
    mpmath.mp.dps = 30
    assert atanh_minus(-u) == -atanh_minus(u)
    # the series form: coefficients of g(c + t) = g(c) + c²/(1 − c²) t + … against sympy's Taylor expansion
    ring = poly.Ring(1, 4)
    c = 0.1
    got = poly.atanh_minus(poly.Poly.linear(ring, [1.0], c)).terms()
    t = sp.Symbol("t")
    taylor = sp.series(sp.atanh(sp.Rational(1, 10) + t) - sp.Rational(1, 10) - t, t, 0, 5).removeO()
    for k in range(5):
        assert got[(k,)] == pytest.approx(float(taylor.coeff(t, k)), rel=1e-14)
