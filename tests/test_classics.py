"""Textbook systems derived by routhlab: Kepler and the rigid dumbbell (closed forms)."""

import math

import numpy as np
import pytest

import routhlab as rl


def test_kepler_energy_momentum_circular_rate(rng):
    m, mu = 2.5, 3.0
    mech = rl.mechanics(rl.models.point_mass(mass=m, mu=mu))
    for _ in range(5):
        r, rd, nd = rng.uniform(0.5, 2), rng.normal(), rng.normal()
        q, qd = np.array([r, 0.7]), np.array([rd, nd])
        assert mech.energy(q, qd) == pytest.approx(0.5 * m * (rd**2 + r**2 * nd**2) - mu * m / r, rel=1e-14)
        assert mech.momentum(q, qd) == pytest.approx(m * r**2 * nd, rel=1e-14)
        # r̈ = r ν̇² − μ/r², ν̈ = −2ṙν̇/r
        np.testing.assert_allclose(mech.accelerations(q, qd), [r * nd**2 - mu / r**2, -2 * rd * nd / r], rtol=1e-13)
    R = 1.7
    p = m * math.sqrt(mu * R)  # circular orbit: ω² = μ/R³
    red = mech.reduce(p)
    assert red.amended_potential_gradient([R])[0] == pytest.approx(0.0, abs=1e-13)
    assert red.orbital_rate([R]) == pytest.approx(math.sqrt(mu / R**3), rel=1e-14)
    # epicyclic frequency: K/h = ω²
    assert red.amended_potential_hessian([R])[0, 0] / red.metric([R])[0, 0] == pytest.approx(mu / R**3, rel=1e-12)


def test_dumbbell_locked_inertia(rng):
    m1, m2, L = 1.0, 3.0, 0.2
    mech = rl.mechanics(rl.models.dumbbell(length=L, masses=(m1, m2)))
    for _ in range(3):
        r, a = rng.uniform(0.8, 1.2), rng.uniform(-3, 3)
        red = mech.reduce(1.0)
        # centre-of-mass base point: g_νν = (m₁ + m₂) r² + m₁m₂/(m₁ + m₂) L²
        assert red.locked_inertia([r, a]) == pytest.approx((m1 + m2) * r**2 + m1 * m2 / (m1 + m2) * L**2, rel=1e-14)
        M = mech.inertia([r, 0, a])
        assert M[0, 2] == pytest.approx(0.0, abs=1e-15)  # the centre of mass decouples radial and pitch motion
        assert M[2, 2] == pytest.approx(m1 * m2 / (m1 + m2) * L**2, rel=1e-14)


def test_dumbbell_with_rod_inertia():
    m, lm, L = 1.0, 0.6, 0.3
    mech = rl.mechanics(rl.models.dumbbell(length=L, masses=m, link_mass=lm))
    # symmetric: pitch inertia about the centre = 2 m (L/2)² + lm L²/12
    assert mech.inertia([1.0, 0, 0.4])[2, 2] == pytest.approx(2 * m * (L / 2) ** 2 + lm * L**2 / 12, rel=1e-14)
