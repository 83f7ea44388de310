"""The orbit of the centre of mass along a run: osculating Kepler elements, and the energy and
angular momentum split between the orbit and the body.

The centre of mass C of the masses mᵢ (inertial position R(ν)yᵢ(x), velocity R(ν)(ẏᵢ + ν̇ J yᵢ),
M = Σ mᵢ) has the osculating elements of a Kepler orbit of μ:

    ε = |V|²/2 − μ/|R|,  h = R × V,  a = −μ/(2ε),  e⃗ = ((|V|² − μ/|R|) R − (R·V) V)/μ,
    apse angle ϖ = atan2(e_y, e_x) (inertial; the true anomaly ν is measured from the same axis).

The orbit carries E_orbit = M ε and L_orbit = M h; the body carries the rest, E − E_orbit (its
motion about C and the part of the potential that is not −μM/|R|: the gravity gradient) and
p − L_orbit. For a rigid or slowly changing body the orbit couples to the body only through the mass
quadrupole, so the elements of C vary at O((l/R)²) (Harte & Gaffney 2020; tests/test_control.py).
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np

__all__ = ["OrbitElements", "orbit_elements", "centre_of_mass"]


@dataclass(frozen=True)
class OrbitElements:
    """Per saved row: the semi-major axis, eccentricity, apse angle (rad, inertial, continuous),
    specific orbital energy and angular momentum of the centre of mass; the orbit's and the body's
    shares of the energy and of the angular momentum; C's position and velocity (inertial)."""

    time: np.ndarray
    a: np.ndarray
    e: np.ndarray
    apse: np.ndarray
    specific_energy: np.ndarray
    specific_angular_momentum: np.ndarray
    orbit_energy: np.ndarray
    body_energy: np.ndarray
    orbit_angular_momentum: np.ndarray
    body_angular_momentum: np.ndarray
    position: np.ndarray
    velocity: np.ndarray


_FUNCTIONS: dict = {}


def _position_functions(model):
    """Lambdified orbit-frame positions of the masses and their Jacobian (per model content)."""
    if model.key in _FUNCTIONS:
        return _FUNCTIONS[model.key]
    import sympy as sp

    from ..mechanics import mechanics
    S = mechanics(model).symbolic
    pos = sp.Matrix([[S.numeric(X), S.numeric(Y)] for X, Y in S.positions])      # (masses, 2)
    jac = [pos.diff(s) for s in S.x]
    f = sp.lambdify([S.x], pos, "numpy")
    fj = sp.lambdify([S.x], jac, "numpy")
    masses = np.array([pm.mass for pm in model.masses], dtype=float)
    _FUNCTIONS[model.key] = (f, fj, masses)
    return _FUNCTIONS[model.key]


def centre_of_mass(model, x, xdot, nu, nu_dot):
    """Inertial position and velocity of the centre of mass for rows of (x, ẋ, ν, ν̇): two (rows, 2)
    arrays."""
    f, fj, m = _position_functions(model)
    x = np.atleast_2d(np.asarray(x, float))
    xd = np.atleast_2d(np.asarray(xdot, float))
    nu = np.atleast_1d(np.asarray(nu, float))
    nud = np.atleast_1d(np.asarray(nu_dot, float))
    if not (x.shape == xd.shape and x.shape[1] == model.n and nu.shape == nud.shape == (x.shape[0],)):
        raise ValueError(f"centre_of_mass: expected rows of x and xdot ({model.n} entries {model.coordinates}) and "
                         f"one nu and nu_dot per row (got x {x.shape}, xdot {xd.shape}, nu {nu.shape}, "
                         f"nu_dot {nud.shape})")
    R, V = np.empty((len(x), 2)), np.empty((len(x), 2))
    M = m.sum()
    for k in range(len(x)):
        y = np.asarray(f(x[k]), float)                                      # (masses, 2), orbit frame
        yd = sum(np.asarray(J, float) * v for J, v in zip(fj(x[k]), xd[k]))
        yc = m @ y / M
        vc = m @ yd / M + nud[k] * np.array([-yc[1], yc[0]])             # ẏ + ν̇ J y
        c, s = np.cos(nu[k]), np.sin(nu[k])
        rot = np.array([[c, -s], [s, c]])
        R[k], V[k] = rot @ yc, rot @ vc
    return R, V


def orbit_elements(model, traj) -> OrbitElements:
    """The osculating elements of the centre of mass at every saved row of ``traj`` (a Trajectory
    of ``model``, reduced or unreduced), with the orbit/body split of energy and angular momentum."""
    R, V = centre_of_mass(model, traj.x, traj.xdot, traj.nu, traj.nu_dot)
    mu = model.mu
    M = float(sum(pm.mass for pm in model.masses))
    r = np.linalg.norm(R, axis=1)
    v2 = np.einsum("ij,ij->i", V, V)
    eps = 0.5 * v2 - mu / r
    h = R[:, 0] * V[:, 1] - R[:, 1] * V[:, 0]
    rv = np.einsum("ij,ij->i", R, V)
    evec = ((v2 - mu / r)[:, None] * R - rv[:, None] * V) / mu
    with np.errstate(divide="ignore"):
        a = np.where(eps != 0, -mu / (2 * eps), np.inf)
    apse = np.unwrap(np.arctan2(evec[:, 1], evec[:, 0]))
    return OrbitElements(np.asarray(traj.time, float), a, np.linalg.norm(evec, axis=1), apse, eps, h, M * eps,
                         np.asarray(traj.energy, float) - M * eps, M * h, np.asarray(traj.momentum, float) - M * h,
                         R, V)
