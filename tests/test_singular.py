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
