"""Singular charts and configurations outside the domain: explained errors, never NaN."""

import numpy as np
import pytest

import routhlab as rl
from routhlab import ConfigurationError, SingularConfigurationError

L, MASS = 0.05, 1.3


@pytest.fixture(scope="module")
def lag():
    return rl.mechanics(rl.models.hinged_pair(length=L, mass=MASS))


def test_det_M_closed_form(lag, rng):
    """det M = m⁴l⁴r² sin²(α+β) for the physical hinged pair (docs/audit.md, the det M row)."""
    for _ in range(10):
        r, a, b = rng.uniform(0.8, 1.5), rng.uniform(-3, 3), rng.uniform(-3, 3)
        d = np.linalg.det(lag.inertia([r, 0.0, a, b]))
        assert d == pytest.approx(MASS**4 * L**4 * r**2 * np.sin(a + b) ** 2, rel=1e-13, abs=1e-22)  # measured 1.4e-14


def test_collinear_configuration_is_explained(lag):
    r = 1.0
    q = np.array([r, 0.0, 0.0, np.pi])  # x₂: links opened out along the radial direction
    qd = np.array([0.0, 1.0, 0.01, -0.01])
    with pytest.raises(SingularConfigurationError, match=r"carries no kinetic energy.*collinear.*hinge_mass") as err:
        lag.accelerations(q, qd)
    assert "inertia matrix M is singular" in str(err.value)
    (d,) = err.value.directions
    ref = np.array([0.0, L, r + L, r - L])
    ref /= np.linalg.norm(ref)
    np.testing.assert_allclose(d.vector, ref, atol=1e-9)
    (d2,) = lag.singular_directions(q)
    np.testing.assert_allclose(d2.vector, ref, atol=1e-9)


def test_reduced_metric_singular_at_collinear(lag):
    r = 1.0
    x = np.array([r, 0.0, np.pi])
    red = lag.reduce(2.0)
    with pytest.raises(SingularConfigurationError, match=r"reduced metric h is singular.*carries no kinetic energy"):
        red.accelerations(x, np.array([0.0, 0.01, -0.01]))
    with pytest.raises(SingularConfigurationError, match=r"reduced metric h is singular"):
        red.hamiltonian(x, np.zeros(3))
    (d,) = red.singular_directions(x)
    ref = np.array([0.0, r + L, r - L]) / np.hypot(r + L, r - L)
    np.testing.assert_allclose(d.vector, ref, atol=1e-9)
    # quantities that need no inverse are still available there
    assert np.all(np.isfinite(red.amended_potential_hessian(x)))


@pytest.mark.parametrize("a, b", [(0.0, 0.0), (np.pi, np.pi), (0.3, -0.3), (1.0, 2 * np.pi - 1.0)])
def test_every_collinear_family_is_singular(lag, a, b):
    """x₁, x₃ and the x₅ family (β = 2π − α) are collinear too; x₄ (α = β) generically is not."""
    assert lag.singular_directions([1.0, 0.0, a, b])


def test_regularised_models_are_regular_at_collinear():
    q = np.array([1.0, 0.0, 0.0, np.pi])
    qd = np.array([0.0, 1.0, 0.01, -0.01])
    for model in (rl.models.hinged_pair(length=L, metric="paper"),
                  rl.models.hinged_pair(length=L, hinge_mass=0.1),
                  rl.models.hinged_pair(length=L, link_mass=0.1)):
        mech = rl.mechanics(model)
        assert mech.singular_directions(q) == []
        assert np.all(np.isfinite(mech.accelerations(q, qd)))


def test_near_collinear_is_still_regular(lag):
    q = np.array([1.0, 0.0, 1e-3, np.pi])
    assert lag.singular_directions(q) == []
    assert np.all(np.isfinite(lag.accelerations(q, np.array([0.0, 1.0, 0.0, 0.0]))))


def test_mass_at_centre_and_bad_radius():
    mech = rl.mechanics(rl.models.hinged_pair(length=0.5))
    with pytest.raises(ConfigurationError, match=r"mass 'tip1' sits at the centre of attraction"):
        mech.potential([0.5, 0.0, np.pi, 0.0])
    with pytest.raises(ConfigurationError, match=r"orbit radius r must be > 0 \(got r=-1.0\)"):
        mech.reduce(1.0).amended_potential([-1.0, 0.0, 0.0])


def test_bad_shapes_and_values(lag):
    with pytest.raises(ValueError, match=r"Mechanics.inertia\(q=...\): q must have 4 entries \('r', 'nu', 'alpha', 'beta'\)"):
        lag.inertia([1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"qdot must be finite"):
        lag.accelerations([1.0, 0.0, 0.3, 0.4], [0.0, np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"Reduced.metric\(x=...\): x must have 3 entries"):
        lag.reduce(1.0).metric([1.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"Mechanics.reduce\(p='a'\): p must be a real number"):
        lag.reduce("a")
    with pytest.raises(rl.ModelError, match=r"expected a routhlab Model \(got str\)"):
        rl.mechanics("hinged_pair")


def _bounded(spectrum, limit=50.0):
    b = np.array([s for s in spectrum if np.isfinite(s) and abs(s) < limit])
    return b[np.argsort(b.imag)]          # the real parts are rounding: order by frequency


def test_singular_pencil_spectrum_is_the_limit_of_regularised_ones():
    """At a singular chart the finite eigenvalues are those the regular part of the pencil defines: at the
    physical x₂ they are the limits of the bounded eigenvalues of the model regularised by a hinge mass η → 0
    (the others go to ∞ like η^-½), and those of the rigid dumbbell the locked hinge gives (±0.999887i,
    ±1.732188i). Measured: 6.9e-14 from the locked model; the regularised ones differ by O(η)."""
    eps = 0.005

    def x2(model):
        return [e for e in rl.relative_equilibria(model, radius=1.0) if e.family == "x2"][0]

    sing = x2(rl.models.hinged_pair(length=eps))
    assert sing.verdict == "singular chart"
    s = sing.spectrum
    n_inf = int(np.sum(np.isinf(s.real)))
    assert len(s) == 6 and n_inf >= 2 and not np.any(np.isnan(s.real))
    assert f"{n_inf} infinite eigenvalue(s)" in sing.reason
    fin = _bounded(s)
    assert len(fin) == 6 - n_inf
    diffs = []
    for eta in (1e-5, 1e-6):
        reg = x2(rl.models.hinged_pair(length=eps, hinge_mass=eta))
        assert reg.verdict != "singular chart"
        b = _bounded(reg.spectrum)
        assert len(b) == len(fin), (b, fin)
        diffs.append(np.abs(b - fin).max())
    assert diffs[1] < 0.2 * diffs[0] + 1e-12         # converging ∝ η
    assert diffs[1] < 1e-5
    locked = [e for e in rl.relative_equilibria(rl.models.hinged_pair(length=eps).locked("hinge", np.pi), radius=1.0)
              if abs(np.sin(e.x[1])) < 1e-9 and np.cos(e.x[1]) > 0][0]
    np.testing.assert_allclose(_bounded(locked.spectrum).imag, fin.imag, rtol=1e-11)


def test_singular_pencil_at_folded_links_splits_off_the_undetermined_motion():
    """At the physical x₅ (links folded, tips together, the massless hinge free to swing round them) the swing
    is in the common kernel of h, pB and K: any motion along it solves the linearisation (det ≡ 0), so its two
    eigenvalues are undetermined (nan) — before, rounding made them −0.007 and "0 infinite eigenvalues". The
    regular part keeps the orbital pair ±iω and a real pair (±0.857 at α = π/6, the paper's x₅ value for the
    printed metric is ±0.606); the verdict stays "singular chart"."""
    eqs = rl.relative_equilibria(rl.models.hinged_pair(length=0.005), radius=1.0)
    e = [f for f in eqs.families if f.label == "x5"][0].at(alpha=np.pi / 6)
    assert e.verdict == "singular chart"
    s = e.spectrum
    assert int(np.sum(np.isnan(s.real))) == 2 and "2 undetermined" in e.reason
    fin = s[np.isfinite(s)]
    assert len(fin) == 4 and np.all(np.abs(fin) > 0.5)
    imag = np.sort(np.abs(fin[np.abs(fin.real) < 1e-9].imag))
    np.testing.assert_allclose(imag, [e.orbital_rate] * 2, rtol=1e-9)
    (x1,) = eqs.by_family("x1")
    assert np.count_nonzero(x1.spectrum == 0) == 2      # the defective double zero, not ±1.9e-7


def _kepler_truth(model, x0, xd0, nd, times):
    """The physical bent pair of §7 (massless links and hinge, slack): its two tip masses are free
    Kepler particles. Their inertial positions and velocities at ``times`` (DOP853, rtol 2.3e-14: scipy's floor) and a function giving the same from a
    trajectory's (x, ẋ, ν, ν̇)."""
    import sympy as sp
    from scipy.integrate import solve_ivp
    sym = rl.mechanics(model).symbolic
    Y = sp.Matrix([c for pos in sym.positions for c in pos])
    f = sp.lambdify(list(sym.x) + list(sym.slot_symbols), [Y, Y.jacobian(sp.Matrix(sym.x))], modules="numpy")
    P = list(model.parameter_vector())
    mu = float(P[0])

    def inertial(x, xd, nu, nud):
        """Inertial positions and velocities of the two tips from (x, ẋ, ν, ν̇)."""
        y, dy = f(*x, *P)
        y, dy = np.asarray(y, float).ravel(), np.asarray(dy, float)
        v = dy @ np.asarray(xd, float) + nud * np.array([-y[1], y[0], -y[3], y[2]])
        c, s = np.cos(nu), np.sin(nu)
        R = np.kron(np.eye(2), np.array([[c, -s], [s, c]]))
        return np.concatenate([R @ y, R @ v])
    yv = inertial(x0, xd0, 0.0, nd)

    def rhs(t, s):
        r1, r2 = s[0:2], s[2:4]
        return np.concatenate([s[4:], -mu * r1 / np.linalg.norm(r1) ** 3, -mu * r2 / np.linalg.norm(r2) ** 3])
    sol = solve_ivp(rhs, (0.0, times[-1]), yv, method="DOP853", rtol=2.3e-14, atol=1e-16, t_eval=times)
    return sol.y.T, inertial


def test_gauss_methods_cross_the_near_collinear_stretch_of_section7_x3():
    """§7 case x₃ on the physical pair (sin(α+β) = 0.005, cond h ≈ 1.6e5): the simplified Newton of
    the collocation pages stopped contracting there (h changes across the stages by more than its
    smallest eigenvalue) and every Gauss method stopped at t ≈ 0.4–0.8 with "singular metric"; the
    full-Newton second try (kernels/driver.py) carries them to T = 1 at their own accuracy against
    the two Kepler particles: positions 8.1e-13 gauss4, 7.5e-14 gauss8, 9.5e-14 gauss12, 9.8e-14
    gauss16 (reference 2.2e-14, midpoint at dt/8 6.1e-9); inertial velocities 1.5e-13 … 2.0e-13
    (reference 1.0e-13). The shape rates ẋ themselves are off by 1.6e-8 (reference 8.5e-9): the
    chart's velocity map has condition 1.1e5 there, so an inertial error of 1e-13 is 1e-8 in α̇, β̇
    along its near-null direction — a property of the coordinates, not of the reconstruction."""
    from routhlab.paper import SECTION7_CASES
    x0, xd0, nd = SECTION7_CASES["x3"]
    model = rl.models.hinged_pair(length=0.005)
    truth = None
    for method, tol in (("gauss4", 3e-12), ("gauss8", 4e-13), ("gauss12", 4e-13), ("gauss16", 4e-13)):
        tr = rl.simulate(model, x0, xd0, nu_dot0=nd, t_end=1.0, dt=1 / 128, method=method)
        assert tr.status == "ok" and tr.time[-1] == 1.0, (method, tr.message)
        if truth is None:
            truth, inertial = _kepler_truth(model, x0, xd0, nd, tr.time)
        z = np.array([inertial(*row) for row in zip(tr.x, tr.xdot, tr.nu, tr.nu_dot)])
        err_x, err_v = np.abs(z[:, :4] - truth[:, :4]).max(), np.abs(z[:, 4:] - truth[:, 4:]).max()
        assert err_x < tol and err_v < max(tol, 8e-13), (method, err_x, err_v)


def test_a_scheme_that_steps_across_the_collinear_set_stops_there():
    """Issue 17: discrete_routh stepped across the collinear chart of the massless pair under "ok" (here:
    sin(α+β) from 0.02 to −0.04 in 30 steps, rates up to 371, |ΔE/E| 1.2e-5 inside the energy limit). The
    saved rows are now checked for a hinge angle whose sine changes sign where the metric is nearly
    singular: status "singular metric" at the crossing, the rows before it kept. A hinge mass makes the
    same crossing regular, and it runs."""
    import warnings
    warnings.simplefilter("ignore")
    x0, xd0 = [1.0, 0.0, np.pi - 0.02], [0.0, 0.0, 0.2]           # α + β reaches π at t = 0.1
    tr = rl.simulate(rl.models.hinged_pair(length=0.005), x0, xd0, nu_dot0=1.0, t_end=0.3, dt=0.01,
                     method="discrete_routh")
    assert tr.status == "singular metric" and "stepped across the collinear set of 'hinge'" in tr.message
    s = np.sin(tr.x[:, 1] + tr.x[:, 2])
    assert np.all(s > 0) and 0.05 < tr.time[-1] < 0.2              # every kept row on the starting side
    # a hinge mass makes it regular, however badly conditioned (1e-3: condition 2e3 at the crossing, which
    # a test on the neighbouring rows took for singular — the review of session 12)
    for hm in (0.1, 1e-3):
        reg = rl.simulate(rl.models.hinged_pair(length=0.005, hinge_mass=hm), x0, xd0, nu_dot0=1.0, t_end=0.3,
                          dt=0.01, method="discrete_routh")
        s = np.sin(reg.x[:, 1] + reg.x[:, 2])
        assert reg.status == "ok" and s.min() < 0 < s.max(), (hm, reg.message)      # it does cross
