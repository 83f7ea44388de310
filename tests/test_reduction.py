"""Routh reduction against the unreduced Euler–Lagrange equations (docs/mechanics.md, Conventions: the arbiter).

The Lagrange–Routh accelerations at p = p(q, q̇) must equal the x-part of the full
accelerations; this also fixes the sign convention of B (a flipped B fails at 1e-3).
"""

import numpy as np
import pytest

import routhlab as rl

MODELS = {
    "pair-lagrangian": lambda: rl.models.hinged_pair(length=0.05, mass=1.0),
    "pair-paper": lambda: rl.models.hinged_pair(length=0.005, mass=1.0, metric="paper"),
    "pair-hinge-mass": lambda: rl.models.hinged_pair(length=0.005, mass=(1.0, 0.6), hinge_mass=0.1,
                                                     hinge_stiffness=0.003),
    "chain3-springs": lambda: rl.models.chain(masses=[1.0, 0.7, 1.4], lengths=[0.05, 0.08, 0.04], base_mass=0.3,
                                              link_masses=[0.0, 0.2, 0.0], stiffness=[0.02, 0.05],
                                              rest_angles=[0.1, -0.2]),
}


def random_state(model, rng):
    n = model.n
    while True:
        q = np.concatenate([[rng.uniform(0.8, 1.4), rng.uniform(0, 6.3)], rng.uniform(-np.pi, np.pi, n - 1)])
        qd = np.concatenate([[rng.normal(0, 0.05), 1 + rng.normal(0, 0.1)], rng.normal(0, 0.5, n - 1)])
        if model.name != "hinged_pair" or abs(np.sin(q[2] + q[3])) > 0.2:
            return q, qd


@pytest.fixture(scope="module", params=sorted(MODELS))
def case(request):
    model = MODELS[request.param]()
    return model, rl.mechanics(model)


def test_lagrange_routh_equals_euler_lagrange(case, rng):
    model, mech = case
    worst = 0.0
    for _ in range(20):
        q, qd = random_state(model, rng)
        full = mech.accelerations(q, qd)
        p = mech.momentum(q, qd)
        red = mech.reduce(p).accelerations(np.delete(q, 1), np.delete(qd, 1))
        ref = np.delete(full, 1)
        worst = max(worst, np.max(np.abs(red - ref)) / np.max(np.abs(ref)))
    assert worst < 1e-11


def test_flipped_curvature_sign_is_detected(case, rng):
    """With B → −B the reduced equations disagree: the test above really pins the sign."""
    model, mech = case
    q, qd = random_state(model, rng)
    p = mech.momentum(q, qd)
    red = mech.reduce(p)
    x, xd = np.delete(q, 1), np.delete(qd, 1)
    h = red.metric(x)
    a = red.accelerations(x, xd)
    flipped = a + np.linalg.solve(h, 2 * p * red.curvature(x) @ xd)
    ref = np.delete(mech.accelerations(q, qd), 1)
    assert np.max(np.abs(flipped - ref)) / np.max(np.abs(ref)) > 1e-6


def test_reconstruction_energy_routhian(case, rng):
    model, mech = case
    q, qd = random_state(model, rng)
    p = mech.momentum(q, qd)
    red = mech.reduce(p)
    x, xd = np.delete(q, 1), np.delete(qd, 1)
    assert red.nu_dot(x, xd) == pytest.approx(qd[1], rel=1e-12)
    assert red.energy(x, xd) == pytest.approx(mech.energy(q, qd), rel=1e-12)
    assert red.routhian(x, xd) == pytest.approx(mech.lagrangian(q, qd) - p * qd[1], rel=1e-9, abs=1e-12)
    y = red.canonical_momentum(x, xd)
    assert red.hamiltonian(x, y) == pytest.approx(mech.energy(q, qd), rel=1e-12)
    np.testing.assert_allclose(red.velocity(x, y), xd, rtol=1e-9, atol=1e-12)


def test_hamilton_equations_of_reduced_hamiltonian(case, rng):
    """ẋ = ∂H/∂y and ẏ = −∂H/∂x with y = hẋ + pA (paper eqs. 15–19), by central differences."""
    model, mech = case
    q, qd = random_state(model, rng)
    p = mech.momentum(q, qd)
    red = mech.reduce(p)
    x, xd = np.delete(q, 1), np.delete(qd, 1)
    y = red.canonical_momentum(x, xd)
    n = model.n
    eps = 1e-6
    dHdy = np.array([(red.hamiltonian(x, y + e) - red.hamiltonian(x, y - e)) / (2 * eps) for e in np.eye(n) * eps])
    dHdx = np.array([(red.hamiltonian(x + e, y) - red.hamiltonian(x - e, y)) / (2 * eps) for e in np.eye(n) * eps])
    np.testing.assert_allclose(dHdy, xd, rtol=1e-5, atol=1e-7)
    # ẏ from the Lagrange–Routh flow, by differencing y along a short exact step of the full flow
    dt = 1e-5
    xdd = red.accelerations(x, xd)
    y_plus = red.canonical_momentum(x + dt * xd + 0.5 * dt**2 * xdd, xd + dt * xdd)
    y_minus = red.canonical_momentum(x - dt * xd + 0.5 * dt**2 * xdd, xd - dt * xdd)
    ydot = (y_plus - y_minus) / (2 * dt)
    np.testing.assert_allclose(ydot, -dHdx, rtol=1e-4, atol=1e-6 * max(1.0, np.max(np.abs(dHdx))))


def test_christoffel_form_of_equations(case, rng):
    """ẍ = −Γ(ẋ, ẋ) − h⁻¹(pBẋ + ∇V_p) (paper eq. 14) and q̈ = −Γ(q̇, q̇) − M⁻¹∇V (eq. 51)."""
    model, mech = case
    q, qd = random_state(model, rng)
    full = mech.accelerations(q, qd)
    G = mech.christoffel(q)
    alt = -np.einsum("ijk,j,k->i", G, qd, qd) - np.linalg.solve(mech.inertia(q), mech.potential_gradient(q))
    np.testing.assert_allclose(alt, full, rtol=1e-9, atol=1e-12 * np.max(np.abs(full)))
    p = mech.momentum(q, qd)
    red = mech.reduce(p)
    x, xd = np.delete(q, 1), np.delete(qd, 1)
    h = red.metric(x)
    alt_r = (-np.einsum("ijk,j,k->i", red.christoffel(x), xd, xd)
             - np.linalg.solve(h, p * red.curvature(x) @ xd + red.amended_potential_gradient(x)))
    np.testing.assert_allclose(alt_r, red.accelerations(x, xd), rtol=1e-8, atol=1e-11 * np.max(np.abs(alt_r)))


def test_momentum_and_energy_are_conserved_by_full_equations(case, rng):
    """ṗ = 0 and Ė = 0 along the flow (paper eqs. 4, 48), with the time derivatives formed
    exactly from ∂M/∂q: ṗ = (Ṁq̇ + Mq̈)_ν, Ė = q̇ᵀMq̈ + ½q̇ᵀṀq̇ + ∇V·q̇."""
    model, mech = case
    for _ in range(5):
        q, qd = random_state(model, rng)
        qdd = mech.accelerations(q, qd)
        M = mech.inertia(q)
        Mdot = np.einsum("kij,k->ij", mech.inertia_derivatives(q), np.delete(qd, 1))
        pdot = (Mdot @ qd + M @ qdd)[1]
        Edot = qd @ M @ qdd + 0.5 * qd @ Mdot @ qd + mech.potential_gradient(q) @ qd
        scale = np.abs(M @ qdd).max() + np.abs(Mdot @ qd).max()
        assert abs(pdot) < 1e-12 * scale
        assert abs(Edot) < 1e-12 * scale * np.abs(qd).max()
