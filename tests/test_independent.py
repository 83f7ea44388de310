"""An independent derivation: sympy.physics.mechanics (LagrangesMethod) in the inertial frame.

A 3-link chain with unequal masses and lengths, a base (hinge) mass, a massive link (a uniform
rod: rigid body with the segment's exact potential) and hinge springs in central gravity is built from points, particles and a rigid body
in inertial Cartesian coordinates — nothing of routhlab's orbit-frame formulation is reused
— and its mass matrix, potential and accelerations are compared at random states.
"""

import numpy as np
import pytest
import sympy as sp
from sympy.physics.mechanics import (LagrangesMethod, Lagrangian, Particle, Point, ReferenceFrame, RigidBody,
                                     dynamicsymbols, inertia)

import routhlab as rl

TIPS = [1.0, 0.7, 1.4]
LENGTHS = [0.05, 0.08, 0.04]
BASE = 0.3
LINK2 = 0.2
K = [0.02, 0.05]
REST = [0.1, -0.2]
MU = 1.3


@pytest.fixture(scope="module")
def reference():
    t = sp.Symbol("t")
    q = dynamicsymbols("r nu alpha s1 s2")
    r, nu, a, s1, s2 = q
    N = ReferenceFrame("N")
    O = Point("O")
    O.set_vel(N, 0)
    u = lambda ang: sp.cos(ang) * N.x + sp.sin(ang) * N.y  # noqa: E731
    phis = [nu + a, nu + a + s1, nu + a + s1 + s2]
    base = O.locatenew("B", r * u(nu))
    bodies = []

    def particle(name, P, m):
        P.set_vel(N, P.pos_from(O).dt(N))
        pa = Particle(name, P, m)
        d = P.pos_from(O).magnitude()
        pa.potential_energy = -MU * m / d
        bodies.append(pa)

    particle("base", base, BASE)
    prev = base
    for k in range(3):
        tip = prev.locatenew(f"T{k}", LENGTHS[k] * u(phis[k]))
        particle(f"tip{k}", tip, TIPS[k])
        if k == 1:
            mid = prev.locatenew("C2", LENGTHS[k] / 2 * u(phis[k]))
            mid.set_vel(N, mid.pos_from(O).dt(N))
            F = N.orientnew("F2", "Axis", [phis[k], N.z])
            body = RigidBody("link2", mid, F, LINK2, (inertia(F, 0, 0, LINK2 * LENGTHS[k] ** 2 / 12), mid))
            # a uniform segment's potential in a point-mass field (textbook closed form, from the
            # inertial end points): −(μ m/L) ln((d₁ + d₂ + L)/(d₁ + d₂ − L))
            d1, d2, Lk = prev.pos_from(O).magnitude(), tip.pos_from(O).magnitude(), LENGTHS[k]
            body.potential_energy = -MU * LINK2 / Lk * sp.log((d1 + d2 + Lk) / (d1 + d2 - Lk))
            bodies.append(body)
        prev = tip
    L = Lagrangian(N, *bodies) - sum(K[j] * ([s1, s2][j] - REST[j]) ** 2 / 2 for j in range(2))
    LM = LagrangesMethod(L, q)
    LM.form_lagranges_equations()
    qd = [qi.diff(t) for qi in q]
    Qs = sp.symbols("Q0:5")
    Us = sp.symbols("U0:5")
    sub = dict(zip(qd, Us)) | dict(zip(q, Qs))
    M = sp.lambdify([Qs, Us], LM.mass_matrix.xreplace(sub), "numpy")
    Fz = sp.lambdify([Qs, Us], LM.forcing.xreplace(sub), "numpy")
    Vsym = sum(b.potential_energy for b in bodies) + sum(K[j] * ([s1, s2][j] - REST[j]) ** 2 / 2 for j in range(2))
    Vf = sp.lambdify([Qs], Vsym.xreplace(sub), "numpy")
    return M, Fz, Vf


@pytest.fixture(scope="module")
def mech():
    return rl.mechanics(rl.models.chain(masses=TIPS, lengths=LENGTHS, mu=MU, base_mass=BASE,
                                        link_masses=[0.0, LINK2, 0.0], stiffness=K, rest_angles=REST))


def test_chain_matches_sympy_physics_mechanics(reference, mech, rng):
    Mref, Fref, Vref = reference
    for _ in range(10):
        q = np.concatenate([[rng.uniform(0.8, 1.4), rng.uniform(0, 6.3)], rng.uniform(-np.pi, np.pi, 3)])
        qd = np.concatenate([[rng.normal(0, 0.05), 1 + rng.normal(0, 0.1)], rng.normal(0, 0.5, 3)])
        M0 = np.array(Mref(q, qd), dtype=float)
        np.testing.assert_allclose(mech.inertia(q), M0, rtol=1e-12, atol=1e-15)
        assert mech.potential(q) == pytest.approx(float(Vref(q)), rel=1e-13)
        acc = np.linalg.solve(M0, np.array(Fref(q, qd), dtype=float).ravel())
        np.testing.assert_allclose(mech.accelerations(q, qd), acc, rtol=1e-9, atol=1e-11 * np.abs(acc).max())
