"""Prescribed shape motion: what the attitude and the orbit do when shape coordinates are driven —
reorientation by shape loops against the geometric phase, and orbit pumping by shape oscillations
against the averaged resonant theory.

Split x = (q, s): q the coordinates left free (r and the attitude), s two shape coordinates driven
round a loop. Over a loop much faster than the orbit the momenta y_q = h_qq q̇ + h_qs ṡ + pA_q barely
change, so q̇ = −𝒜(q, s)ṡ + (slow terms) with the connection 𝒜 = h_qq⁻¹h_qs, and a closed loop
moves q by the holonomy of the horizontal lift dq = −𝒜 ds — in the limit of fast loops, whatever
their speed. For a small loop of oriented area a it is −a·F at its centre, with the curvature

    F = ∂₁𝒜₂ − ∂₂𝒜₁ − (∂_q𝒜₂)𝒜₁ + (∂_q𝒜₁)𝒜₂      (𝒜_i the column of ∂/∂s_i; ∂_q its q-Jacobian)

(the second pair because 𝒜 depends on q: the attitude is no symmetry in a central field). The
motion itself — the Lagrange–Routh equations of q with s(t), ṡ, s̈ prescribed (the hinge torques
whatever they must be), DOP853 — shows it, plus a dynamic phase that vanishes as the loop period
τ → 0 (∝ τ), until O(ε³/τ) terms of the kinetic energy's q-dependence take over (Δy_α ∝ ṡ²τ).

Pumping (:func:`pumping`): one shape coordinate oscillated as s_e + A sin Ωt over many orbits. The
orbit's eccentricity grows secularly only where a harmonic of the shape's force on the free
coordinates meets the orbital (epicyclic) mode κ: Ω = κ at a bent equilibrium (the mass quadrupole
varies at Ω, first order in A), Ω = κ/2 at a symmetric one (it varies at 2Ω, ∝ A²; Harte & Gaffney
2020 on orbits of shape-changing bodies: the orbit feels the body through its quadrupole). The
averaged prediction projects that harmonic on the mode (:func:`_resonant_rate`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .linear import ControlError, _equilibrium

__all__ = ["ShapeLoop", "connection_and_curvature", "shape_loop", "Pumping", "pumping"]


def _split(model, shape):
    shape = tuple(shape)
    if len(shape) != 2 or len(set(shape)) != 2 or any(c not in model.coordinates[1:] for c in shape):
        raise ControlError(f"shape={list(shape)!r}: name two distinct attitude/shape coordinates of the model "
                           f"{model.coordinates[1:]} to drive round the loop (e.g. ('s1', 's2') for a 3-link chain)")
    si = [model.coordinates.index(c) for c in shape]
    qi = [i for i in range(model.n) if i not in si]
    return qi, si


def connection_and_curvature(model, p: float, x, shape=("s1", "s2")):
    """The connection 𝒜 = h_qq⁻¹h_qs (rows: the free coordinates q, in model order; columns: the two
    shape coordinates) and the curvature F (one entry per q) at x, from the reduced metric and its
    exact derivatives (``Reduced.metric_derivatives``)."""
    from ..mechanics import mechanics
    qi, si = _split(model, shape)
    red = mechanics(model).reduce(p)
    x = np.asarray(x, float)
    h, dh = red.metric(x), red.metric_derivatives(x)
    hqq, hqs = h[np.ix_(qi, qi)], h[np.ix_(qi, si)]
    A = np.linalg.solve(hqq, hqs)
    # ∂_k 𝒜 = h_qq⁻¹ (∂_k h_qs − ∂_k h_qq 𝒜) for every coordinate k
    dA = np.array([np.linalg.solve(hqq, dh[k][np.ix_(qi, si)] - dh[k][np.ix_(qi, qi)] @ A) for k in range(model.n)])
    d1A2, d2A1 = dA[si[0]][:, 1], dA[si[1]][:, 0]
    dq = lambda j: np.column_stack([dA[k][:, j] for k in qi])        # noqa: E731  ∂_q 𝒜_j (q × q)
    F = d1A2 - d2A1 - dq(1) @ A[:, 0] + dq(0) @ A[:, 1]
    return A, F


@dataclass(frozen=True)
class ShapeLoop:
    """A circular shape loop of radius ``radius`` (counter-clockwise in the plane of ``shape``, through
    the start's shape) run ``loops`` times in ``period`` each: the change of every free coordinate
    per loop from the prescribed-shape motion (``change``), the holonomy of the horizontal lift (the
    fast-loop limit, ``holonomy``), and −area·F at the loop's centre (``curvature_estimate``)."""

    coordinates: tuple
    shape: tuple
    radius: float
    period: float
    loops: int
    change: np.ndarray
    holonomy: np.ndarray
    curvature_estimate: np.ndarray
    curvature: np.ndarray
    time: np.ndarray
    q: np.ndarray

    def attitude(self, name="alpha") -> tuple[float, float, float]:
        """(simulated, holonomy, curvature estimate) per loop for one free coordinate."""
        i = self.coordinates.index(name)
        return float(self.change[i]), float(self.holonomy[i]), float(self.curvature_estimate[i])


def shape_loop(model, equilibrium, shape=("s1", "s2"), radius: float = 0.05, period: float = 0.05,
               loops: int = 1, rtol: float = 1e-12) -> ShapeLoop:
    """Drive the two ``shape`` coordinates round a circle of ``radius`` (rad) in ``period`` (model time),
    ``loops`` times, from the relative equilibrium ``equilibrium`` (at rest), the rest of the system
    free; compare the attitude (and r) change per loop with the geometric phase."""
    from scipy.integrate import solve_ivp

    from ..mechanics import mechanics
    e = _equilibrium(model, equilibrium)
    qi, si = _split(model, shape)
    for name, v in (("radius", radius), ("period", period)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ControlError(f"shape_loop({name}={v!r}): expected a positive number")
    if not (isinstance(loops, (int, np.integer)) and loops >= 1):
        raise ControlError(f"shape_loop(loops={loops!r}): expected a positive integer")
    red = mechanics(model).reduce(e.momentum)
    x0 = e.x.copy()
    w = 2 * math.pi / period
    centre = x0[si] - np.array([radius, 0.0])

    def s_of(t):
        c, sn = math.cos(w * t), math.sin(w * t)
        return (centre + radius * np.array([c, sn]), radius * w * np.array([-sn, c]),
                -radius * w * w * np.array([c, sn]))

    def full(q, s):
        x = np.empty(model.n)
        x[qi], x[si] = q, s
        return x

    T = loops * period
    t, X, _, _, _ = _prescribed_motion(model, red, x0, qi, si, s_of, T, np.linspace(0.0, T, 16 * loops + 1), rtol)
    change = (X[-1, qi] - x0[qi]) / loops

    # the horizontal lift: dq/dθ = −𝒜(q, s(θ)) s'(θ), one loop
    def lift(th, q):
        x = full(q, centre + radius * np.array([math.cos(th), math.sin(th)]))
        A, _ = connection_and_curvature(model, e.momentum, x, shape)
        return -A @ (radius * np.array([-math.sin(th), math.cos(th)]))

    hol = solve_ivp(lift, (0.0, 2 * math.pi), x0[qi], method="DOP853", rtol=1e-12, atol=1e-15)
    _, Fc = connection_and_curvature(model, e.momentum, full(x0[qi], centre), shape)
    return ShapeLoop(tuple(model.coordinates[i] for i in qi), tuple(shape), float(radius), float(period), int(loops),
                     change, hol.y[:, -1] - x0[qi], -math.pi * radius ** 2 * Fc, Fc, t, X[:, qi])


def _prescribed_motion(model, red, x0, qi, si, s_of, T, t_eval, rtol):
    """The Lagrange–Routh equations of the free coordinates q with s(t), ṡ, s̈ prescribed (DOP853),
    started at rest with y_q continuous; ν integrated along. Returns (t, x, ẋ, ν, ν̇) at t_eval."""
    from scipy.integrate import solve_ivp
    nq = len(qi)

    def full(q, s):
        x = np.empty(model.n)
        x[qi], x[si] = q, s
        return x

    def rhs(t, z):
        s, sd, sdd = s_of(t)
        x, xd = full(z[:nq], s), full(z[nq:2 * nq], sd)
        h = red.metric(x)
        F = h @ red.accelerations(x, xd)
        qdd = np.linalg.solve(h[np.ix_(qi, qi)], F[qi] - h[np.ix_(qi, si)] @ sdd)
        return np.concatenate([z[nq:2 * nq], qdd, [red.nu_dot(x, xd)]])

    s, sd, _ = s_of(0.0)
    h = red.metric(x0)
    qd0 = np.linalg.solve(h[np.ix_(qi, qi)], -h[np.ix_(qi, si)] @ sd)
    sol = solve_ivp(rhs, (0.0, T), np.concatenate([x0[qi], qd0, [0.0]]), method="DOP853", rtol=rtol, atol=1e-14,
                    t_eval=t_eval)
    if not sol.success:
        raise ControlError(f"the prescribed-shape motion failed ({sol.message})")
    S = np.array([s_of(t) for t in sol.t])
    X = np.empty((len(sol.t), model.n))
    XD = np.empty_like(X)
    X[:, qi], X[:, si] = sol.y[:nq].T, S[:, 0]
    XD[:, qi], XD[:, si] = sol.y[nq:2 * nq].T, S[:, 1]
    nud = np.array([red.nu_dot(a, b) for a, b in zip(X, XD)])
    return sol.t, X, XD, sol.y[-1], nud


@dataclass(frozen=True)
class Pumping:
    """A shape coordinate driven as s(t) = s_e + A sin Ωt from a relative equilibrium, the rest free,
    for ``orbits`` orbits: the centre of mass's eccentricity vector averaged over each orbit (the
    rotating extended-body offset averages out), its secular growth rate ``rate`` (a fit), and the
    averaged (linear, resonant) prediction ``predicted`` with the orbital mode's frequency κ."""

    coordinate: str
    amplitude: float
    frequency: float
    orbital_frequency: float
    orbits: int
    time: np.ndarray              # the mid-time of each orbit
    eccentricity: np.ndarray      # |⟨e⃗⟩| over each orbit
    apse: np.ndarray              # the angle of ⟨e⃗⟩ (inertial)
    semi_major_axis: np.ndarray   # ⟨a⟩ over each orbit
    rate: float
    predicted: float
    coupling: float
    apse_rate: float = math.nan           # dϖ/dt of ⟨e⃗⟩ fitted over the second half (rad per time unit)
    predicted_apse_rate: float = math.nan  # ω − kΩ at a resonance kΩ = κ (NaN elsewhere; see :func:`pumping`)


@dataclass(frozen=True)
class ApsePrecession:
    """The free precession of the apse line of a slightly eccentric orbit about a relative
    equilibrium: ``rate`` = ω − κ (rad per time unit, inertial), ``per_orbit`` = 2π·rate/|ω|, with ω
    the equilibrium's orbital rate and κ its orbital (epicyclic) mode — the linearisation's frequency
    nearest ω, every coordinate free."""

    rate: float
    per_orbit: float
    kappa: float
    orbital_rate: float


def apse_precession(model, equilibrium) -> ApsePrecession:
    """How fast the apse line of a near-circular orbit turns by itself, the body's mass quadrupole
    and its attitude response included: an epicycle of frequency κ in the orbit frame (rotating at
    ω) reaches periapsis every 2π/κ, each time 2π·ω/κ further on in inertial angle, so the apse
    turns at ω − κ (to O(e²)). Evaluate it at the relative equilibrium of the orbit's own momentum p
    (its guiding circle, radius ≈ a(1 − e²)), not at its periapsis radius: the rate scales as R^-3.5,
    and the equilibrium at the periapsis radius of an e = 0.05 orbit overstates it by 16 % (measured,
    dumbbell; (1 + e)^3.5 − 1 = 19 % to first order). For a point mass κ = ω and the orbit is a fixed ellipse; a rigid
    dumbbell of length l, free to pitch, has κ = ω₀(1 − 9l²/(8R²)) and ω = ω₀(1 + 3l²/(8R²)), so the
    apse advances at 3ω₀l²/(2R²) (docs/control.md derives it; tests/test_transfer.py checks both
    against a simulated eccentric orbit)."""
    e = _equilibrium(model, equilibrium)
    kappa = _orbital_mode(model, e, list(range(model.n)))[0]
    w = float(e.orbital_rate)
    rate = math.copysign(abs(w) - kappa, w)
    return ApsePrecession(rate, 2 * math.pi * rate / abs(w), kappa, w)


def _orbital_mode(model, e, qi):
    """κ, the right and left eigenvectors of the free coordinates' orbital (epicyclic) mode near +iω
    in the linearisation h δq̈ + pB δq̇ + K δq = (forcing), the shape held; and h_qq⁻¹."""
    from .linear import _linearisation
    x, p, h, pB, K = _linearisation(model, e)
    hq, Bq, Kq = h[np.ix_(qi, qi)], pB[np.ix_(qi, qi)], K[np.ix_(qi, qi)]
    nq = len(qi)
    A = np.block([[np.zeros((nq, nq)), np.eye(nq)], [-np.linalg.solve(hq, Kq), -np.linalg.solve(hq, Bq)]])
    ev, V = np.linalg.eig(A)
    k = int(np.argmin(np.abs(ev - 1j * abs(e.orbital_rate))))
    return float(ev[k].imag), V[:, k], np.linalg.inv(V)[k], hq


def _resonant_rate(model, red, e, qi, si, s_of, Omega, samples=256):
    """The averaged prediction of de/dt: the generalised force that the prescribed shape exerts on the
    free coordinates held at the equilibrium, f(t) = F_q(x_e, s(t); ṡ) − h_qs s̈ (F the Lagrange–Routh
    forces; every order in the stroke), has a harmonic at κ when κ = kΩ (k = 1: the linear coupling;
    k = 2 at a symmetric equilibrium, where the quadrupole varies at 2Ω); projected on the orbital mode
    (η̇ = iκη + wᴴb̂ e^{iκt}) it grows the mode's amplitude as |wᴴb̂| t, and the epicycle
    δr = 2|η||v_r| is R e. Zero when κ is no multiple of Ω (no secular growth at first order)."""
    kappa, v, w, hq = _orbital_mode(model, e, qi)
    k = round(kappa / Omega)
    if k < 1 or abs(k * Omega - kappa) > 1e-3 * kappa:
        return kappa, 0.0, 0.0
    nq = len(qi)
    Tf = 2 * math.pi / Omega
    ts = (np.arange(samples) + 0.5) * (Tf / samples)

    def harmonic(freq, dq=None):
        """The e^{i·freq·t} part of the q-residual along x = (q_e + δq₁(t), s(t))."""
        out = np.zeros(nq, complex)
        for t in ts:
            s, sd, sdd = s_of(t)
            x, xd, qdd = e.x.copy(), np.zeros(model.n), np.zeros(nq)
            x[si], xd[si] = s, sd
            if dq is not None:
                ph = np.exp(1j * Omega * t)
                x[qi] += 2 * (dq * ph).real
                xd[qi] = 2 * (1j * Omega * dq * ph).real
                qdd = 2 * (-Omega ** 2 * dq * ph).real
            h = red.metric(x)
            f = (h @ red.accelerations(x, xd))[qi] - h[np.ix_(qi, si)] @ sdd - h[np.ix_(qi, qi)] @ qdd
            out += f * np.exp(-1j * freq * t) / samples
        return out

    if k == 1:
        rh = harmonic(kappa)
    else:
        # the free coordinates' own first-order response at Ω (steady, off resonance) feeds the kΩ
        # harmonic too (the attitude's swing times the stroke): without it the κ/2 prediction of the
        # straight chain was 1.8× the measurement
        from .linear import _linearisation
        _, _, h, pB, K = _linearisation(model, e)
        Z = K[np.ix_(qi, qi)] - Omega ** 2 * h[np.ix_(qi, qi)] + 1j * Omega * pB[np.ix_(qi, qi)]
        rh = harmonic(kappa, np.linalg.solve(Z, harmonic(Omega)))
    bh = np.linalg.solve(hq, rh)
    coupling = abs(w @ np.concatenate([np.zeros(nq), bh]))
    v_r = abs(v[qi.index(0)])
    return kappa, 2 * coupling * v_r / e.x[0], coupling


def pumping(model, equilibrium, coordinate: str = "s1", amplitude: float = 0.01, frequency: float | None = None,
            orbits: int = 10, samples_per_orbit: int = 64, rtol: float = 1e-11) -> Pumping:
    """Pump the orbit by oscillating one shape coordinate: s(t) = s_e + A sin Ωt (``frequency`` Ω;
    default: κ, the orbital mode's frequency of the linearisation with the shape held), the attitude
    and r free, from the relative equilibrium ``equilibrium`` at rest. Measures the secular growth of
    the eccentricity of the centre of mass (the orbit-averaged eccentricity vector) and compares it
    with the averaged resonant prediction (:func:`_resonant_rate`): at a bent equilibrium the stroke
    pumps at Ω = κ (first order in A); at a symmetric one its quadrupole varies at 2Ω and it pumps at
    Ω = κ/2 (∝ A²); elsewhere the eccentricity only oscillates. The pumped epicycle has the resonant
    harmonic's frequency kΩ (= κ: k = 1 bent, 2 symmetric) in the orbit frame, so its apse line turns at
    ω − kΩ (``predicted_apse_rate``; as in :func:`apse_precession`), against ``apse_rate`` fitted to
    the orbit-averaged eccentricity vector over the second half of the run. Off resonance the small
    eccentricity is the sum of the forced epicycle (turning at ω − Ω) and the free one (ω − κ), of
    comparable sizes, and has no single apse rate: ``predicted_apse_rate`` is NaN there."""
    from ..mechanics import mechanics
    from .orbit import centre_of_mass
    e = _equilibrium(model, equilibrium)
    if coordinate not in model.coordinates[2:]:
        raise ControlError(f"pumping(coordinate={coordinate!r}): name a shape coordinate of the model "
                           f"{model.coordinates[2:]}")
    if not (isinstance(amplitude, (int, float)) and math.isfinite(amplitude) and amplitude > 0):
        raise ControlError(f"pumping(amplitude={amplitude!r}): expected a positive number (rad)")
    if not (isinstance(orbits, (int, np.integer)) and orbits >= 3):
        raise ControlError(f"pumping(orbits={orbits!r}): expected an integer ≥ 3 (the rate is fitted to the "
                           f"orbit averages after the first)")
    si = [model.coordinates.index(coordinate)]
    qi = [i for i in range(model.n) if i not in si]
    red = mechanics(model).reduce(e.momentum)
    x0 = e.x.copy()
    s0 = x0[si[0]]
    Om = _orbital_mode(model, e, qi)[0] if frequency is None else float(frequency)
    if not (math.isfinite(Om) and Om > 0):
        raise ControlError(f"pumping(frequency={frequency!r}): expected a positive frequency")

    def s_of(t):
        return (np.array([s0 + amplitude * math.sin(Om * t)]), np.array([amplitude * Om * math.cos(Om * t)]),
                np.array([-amplitude * Om * Om * math.sin(Om * t)]))

    kappa, predicted, coupling = _resonant_rate(model, red, e, qi, si, s_of, Om)
    T = 2 * math.pi / abs(e.orbital_rate)
    n = orbits * samples_per_orbit
    t_eval = np.arange(n + 1) * (T / samples_per_orbit)
    t, X, XD, nu, nud = _prescribed_motion(model, red, x0, qi, si, s_of, orbits * T, t_eval, rtol)
    R, V = centre_of_mass(model, X, XD, nu, nud)
    mu = model.mu
    r = np.linalg.norm(R, axis=1)
    v2 = np.einsum("ij,ij->i", V, V)
    rv = np.einsum("ij,ij->i", R, V)
    evec = ((v2 - mu / r)[:, None] * R - rv[:, None] * V) / mu
    a = -mu / (2 * (0.5 * v2 - mu / r))
    m = samples_per_orbit
    emean = np.array([evec[k * m:(k + 1) * m].mean(axis=0) for k in range(orbits)])
    ebar = np.linalg.norm(emean, axis=1)
    abar = np.array([a[k * m:(k + 1) * m].mean() for k in range(orbits)])
    tm = (np.arange(orbits) + 0.5) * T
    rate = float(np.polyfit(tm[1:] - tm[1:].mean(), ebar[1:], 1)[0])
    apse = np.unwrap(np.arctan2(emean[:, 1], emean[:, 0]))
    h = orbits // 2
    apse_rate = float(np.polyfit(tm[h:] - tm[h:].mean(), apse[h:], 1)[0])
    w = float(e.orbital_rate)
    return Pumping(coordinate, float(amplitude), Om, kappa, int(orbits), tm, ebar, apse, abar, rate, float(predicted),
                   float(coupling), apse_rate, math.copysign(abs(w) - round(kappa / Om) * Om, w) if predicted
                   else math.nan)
