"""Linear control at a relative equilibrium: inputs, controllability (Kalman and PBH, mode by
mode and input by input), LQR, the closed loop as a force for the variational integrators.

The linearisation at x_e with inputs is the gyroscopic system

    h δẍ + pB δẋ + K δx = G u        (h, B, K = ∇²V_p at x_e; docs/mechanics.md, Conventions)

and its first-order form ż = A z + B_u u with z = (δx, δẋ),
A = [[0, I], [−h⁻¹K, −h⁻¹pB]], B_u = [[0], [h⁻¹G]]. A column of G is the generalised force of one
unit input. An input is a hinge of the model (``model.hinges``; a momentum wheel, ``wheel=J`` in
the builders, is one between the wheel and its body): a torque τ between the two bodies it joins
does virtual work τ δθ on the hinge angle θ = Σ c_k x_k, so its column is c.
Such a torque is internal: it has no component on ν, the total angular momentum p stays exactly
conserved, and the energy changes by the actuator's work (``Trajectory.work``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

__all__ = ["ControlError", "Mode", "LinearControl", "input_matrix", "first_order", "modes", "kalman_rank",
           "controllability", "lqr", "PBH_TOL", "Attraction", "region_of_attraction", "feedback_from_data"]


class ControlError(ValueError):
    """A control request that cannot be met (unknown input, an unstable mode no input reaches,
    a singular chart), with what to do instead."""


def input_matrix(model, inputs) -> tuple[np.ndarray, tuple[str, ...]]:
    """G (n × m): one column per named input, the generalised force of a unit input on the
    reduced coordinates. ``inputs``: hinge names of the model (``model.hinges``), or "hinges"
    for all of them (all its declared actuators, when it declares any: ``model.actuators``)."""
    hinges = dict(model.hinges)
    if inputs is None or not (isinstance(inputs, str) or all(isinstance(i, str) for i in inputs)):
        raise ControlError(f"inputs={inputs!r}: name the actuated hinges, e.g. 'hinge', ['hinge', 'wheel'] or "
                           f"'hinges' for all of {sorted(hinges)}")
    if isinstance(inputs, str):
        allowed = list(model.actuators) if model.actuators else list(hinges)
        inputs = allowed if inputs == "hinges" else [inputs]
    inputs = tuple(inputs)
    if not hinges:
        raise ControlError(f"inputs={list(inputs)!r}: the model {model.name!r} has no hinge to actuate; for an "
                           f"attitude torque give it a momentum wheel (wheel=J in dumbbell(...) or hinged_pair(...))")
    if not inputs:
        raise ControlError(f"inputs=[]: name at least one actuated hinge of the model ({sorted(hinges)})")
    G = np.zeros((model.n, len(inputs)))
    for j, name in enumerate(inputs):
        if name not in hinges:
            raise ControlError(f"inputs={list(inputs)!r}: {name!r} is not a hinge of the model {model.name!r}; the "
                               f"actuated joints can be {sorted(hinges)} (an attitude torque needs a momentum "
                               f"wheel: wheel=J in the builder)")
        if model.actuators and name not in model.actuators:
            raise ControlError(f"inputs={list(inputs)!r}: the hinge {name!r} carries no actuator in the model "
                               f"{model.name!r}; its actuators are {sorted(model.actuators)} (declare more with "
                               f"actuators=... in the builder or [actuators] in the model file)")
        for coord, c in hinges[name].coefficients.items():
            G[model.coordinates.index(coord), j] = c
    if len(set(inputs)) != len(inputs):
        raise ControlError(f"inputs={list(inputs)!r}: an input is named twice")
    return G, inputs


def first_order(h, pB, K, G) -> tuple[np.ndarray, np.ndarray]:
    """(A, B_u) of the first-order form of h δẍ + pB δẋ + K δx = G u."""
    n = h.shape[0]
    hi = np.linalg.inv(h)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-hi @ K, -hi @ pB]])
    Bu = np.vstack([np.zeros((n, G.shape[1])), hi @ G])
    return A, Bu


#: a mode counts as uncontrollable when the PBH index (below) is under this: above the rounding level
#: of exact zeros (1e-16 … 2e-14 measured), below weak but real couplings (the orbital mode of the
#: paper's hinged pair is reached by the hinge torque with index 1.2e-6 = O(ε²) at ε = 0.005, through
#: the mass quadrupole: 1e-12 is reached at ε ≈ 5e-6)
PBH_TOL = 1e-12
#: eigenvalues within this (relative to |A|) are one mode: a Jordan block (the zero pair of a family of
#: equilibria, a wheel's angle and spin) splits by ~√ε_machine·|A| in floating point (2e-7 measured)
CLUSTER_TOL = 1e-6


@dataclass(frozen=True)
class Mode:
    """One eigenvalue s of the open loop (a cluster of equal ones, with its multiplicity) and how
    the inputs reach it. ``index``: the PBH controllability index σ_min[A − sI, B̂]/|A| (B̂: each
    input column scaled to |A|; for a simple eigenvalue ≈ the cosine between its left eigenvector
    and the inputs: 0 exactly when no input reaches it); ``uncontrollable``: the PBH rank deficiency
    2n − rank [A − sI, B̂], the number of independent eigenvectors at s that no input reaches (a Jordan
    block counts once; the dimension of the unreachable subspace is 2n − the Kalman rank);
    ``reach``: the index of each input alone."""

    eigenvalue: complex
    multiplicity: int
    uncontrollable: int
    index: float
    reach: dict

    @property
    def controllable(self) -> bool:
        return self.uncontrollable == 0

    @property
    def reached_by(self) -> tuple[str, ...]:
        return tuple(k for k, v in self.reach.items() if v > PBH_TOL)

    def to_data(self) -> dict:
        return {"eigenvalue": [self.eigenvalue.real, self.eigenvalue.imag], "multiplicity": self.multiplicity,
                "uncontrollable": self.uncontrollable, "index": self.index, "reach": dict(self.reach)}


def _balanced(A, B):
    a = max(np.linalg.norm(A, 2), 1e-300)
    cols = np.linalg.norm(B, axis=0)
    if np.any(cols == 0):
        raise ControlError("an input column is zero: that input has no generalised force on the coordinates")
    return a, B * (a / cols)


def _pbh(A, Bh, s, a):
    sv = np.linalg.svd(np.hstack([A - s * np.eye(A.shape[0]), Bh]), compute_uv=False)
    return int(np.sum(sv <= PBH_TOL * a)), float(sv[-1] / a)


def modes(A, B, names, cluster_tol=CLUSTER_TOL) -> list[Mode]:
    """The PBH test at every distinct eigenvalue of A (clusters within cluster_tol·|A|), for all
    inputs together and for each input alone."""
    a, Bh = _balanced(A, B)
    ev = np.linalg.eigvals(A)
    out, used = [], np.zeros(len(ev), bool)
    for i in np.lexsort((ev.imag, -ev.real)):
        if used[i]:
            continue
        near = np.abs(ev - ev[i]) <= cluster_tol * a
        used |= near
        s = complex(np.mean(ev[near]))
        unc, idx = _pbh(A, Bh, s, a)
        reach = {nm: _pbh(A, Bh[:, [j]], s, a)[1] for j, nm in enumerate(names)}
        out.append(Mode(s, int(near.sum()), unc, idx, reach))
    return out


def controllable_subspace(A, B) -> np.ndarray:
    """An orthonormal basis (2n × r) of the controllable subspace, A-invariant; r = 2n when the pair is
    controllable. It is the orthogonal complement of the left vectors no input reaches: at each
    eigenvalue s the PBH test finds unreached (wᴴ(A − sI) = 0, wᴴB = 0), then the generalised ones of a
    Jordan block (wᴴ(A − sI) in the span of those found, wᴴB = 0), to PBH_TOL·|A| — so the subspace and
    the PBH verdicts agree by construction. Not the SVD of the Krylov matrix [B, AB, …]: with a spread
    spectrum its columns lose the slow modes as (|s|/|A|)^k — on the 3-link chain (modes 1 … 11.6) it
    counted the weakly reached orbital mode (index 4.8e-7) out, and an LQR built on that subspace left
    the mode unstable (Re s = +0.012)."""
    a, Bh = _balanced(A, B)
    N = A.shape[0]
    I = np.eye(N)
    left = []
    for m in modes(A, B, [f"u{j}" for j in range(B.shape[1])]):
        if m.controllable:
            continue
        W = np.zeros((N, 0), complex)
        while True:
            P = I - W @ W.conj().T
            U, sv, _ = np.linalg.svd(np.hstack([(A - m.eigenvalue * I) @ P, Bh]))
            k = int(np.sum(sv[:N] <= PBH_TOL * a)) + max(0, N - len(sv))
            if k <= W.shape[1]:
                break
            W, _ = np.linalg.qr(U[:, N - k:])
        left.append(W)
    if not left:
        return np.eye(N)
    L = np.hstack([np.hstack([w.real, w.imag]) for w in left])
    U, sv, _ = np.linalg.svd(L, full_matrices=True)
    rank = int(np.sum(sv > 1e-8 * sv[0]))
    return U[:, rank:]


def kalman_rank(A, B) -> int:
    """The dimension of the controllable subspace (the Kalman rank)."""
    return controllable_subspace(A, B).shape[1]


@dataclass(frozen=True)
class LinearControl:
    """The linear control problem at one relative equilibrium and, after :func:`lqr`, its gain.

    ``gain`` (m × 2n) acts on z = (x − x_e, ẋ): u = −gain·z. ``as_force()`` (also what
    ``simulate(..., force=ctl)`` uses) is the closed loop as a generalised force,
    Q = G u = −G K_x (x − x_e) − G K_v ẋ.
    """

    model: object
    x: np.ndarray
    momentum: float
    orbital_rate: float
    label: str
    inputs: tuple[str, ...]
    G: np.ndarray
    A: np.ndarray
    B: np.ndarray
    open_loop_spectrum: np.ndarray
    modes: tuple[Mode, ...]
    kalman_rank: int
    gain: np.ndarray | None = None
    Q: np.ndarray | None = None
    R: np.ndarray | None = None
    closed_loop_spectrum: np.ndarray | None = None
    details: dict = field(default_factory=dict)

    @property
    def controllable(self) -> bool:
        return all(m.controllable for m in self.modes)

    @property
    def uncontrollable_modes(self) -> list[Mode]:
        return [m for m in self.modes if not m.controllable]

    @property
    def stabilisable(self) -> bool:
        """No mode that the inputs cannot reach is unstable (Re s > 0): what :func:`lqr` needs — it
        stabilises the reachable modes and leaves the others (stable or neutral) as they are."""
        tol = CLUSTER_TOL * np.linalg.norm(self.A, 2)
        return all(m.eigenvalue.real <= tol for m in self.uncontrollable_modes)

    def as_force(self, bounds=None, saturate: bool = True):
        """The closed loop u = −gain·(x − x_e, ẋ) as a Force on the model's coordinates, saturated at
        the actuators' torque bounds: ``bounds`` {input: bound}, default the model's
        (``model.actuators``); none finite: the plain linear feedback. Saturation is the linear
        feedback plus a compiled correction G(clip(u) − u), zero while no input saturates — so the
        Newton matrix keeps the feedback's exact derivatives there (the integrators are compiled
        again with the correction bound: 20–30 s once per controller, kept on disk for the next
        process: integrators/forces.fingerprint). ``saturate=False``:
        the linear feedback whatever the bounds."""
        if self.gain is None:
            raise ControlError("as_force(): no gain yet; use routhlab.control.lqr(...) for a stabilising feedback")
        return feedback_from_data(self.model, self.to_data(), bounds, saturate)

    def saturated(self, bounds=None) -> bool:
        """Whether :meth:`as_force` saturates (some input has a finite bound)."""
        return bool(np.any(np.isfinite(actuator_bounds(self.model, self.inputs, bounds, "saturated"))))

    def to_data(self) -> dict:
        pair = lambda s: [[float(np.real(v)), float(np.imag(v))] for v in s]  # noqa: E731
        d = {"model": self.model.name, "model_key": self.model.key, "equilibrium": self.label, "x": self.x.tolist(),
             "momentum": self.momentum,
             "orbital_rate": self.orbital_rate, "inputs": list(self.inputs), "controllable": self.controllable,
             "kalman_rank": self.kalman_rank, "state_dimension": int(self.A.shape[0]),
             "open_loop_spectrum": pair(self.open_loop_spectrum),
             "uncontrollable_modes": [m.to_data() for m in self.uncontrollable_modes],
             "modes": [m.to_data() for m in self.modes]}
        if self.gain is not None:
            d.update(gain=self.gain.tolist(), closed_loop_spectrum=pair(self.closed_loop_spectrum))
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_data(), indent=1)


_SATURATION: dict = {}


def actuator_bounds(model, names, bounds, where: str) -> np.ndarray:
    """The torque bound of each input: the model's (``model.actuators``; inf where none), replaced by
    ``bounds`` {input: bound > 0} where given."""
    b = np.array([float(dict(model.actuators).get(nm, np.inf)) for nm in names])
    for k, v in dict(bounds or {}).items():
        if k not in names:
            raise ControlError(f"{where}(bounds={{{k!r}: ...}}): {k!r} is not one of the inputs {list(names)}")
        try:
            v = float(v)
        except (TypeError, ValueError):
            v = float("nan")
        if not v > 0:
            raise ControlError(f"{where}(bounds={{{k!r}: {v!r}}}): a torque bound must be > 0 (infinite: no bound)")
        b[list(names).index(k)] = v
    return b


def _saturation(G, gain, xe, bounds):
    """The compiled correction G(clip(u, ±b) − u), u = −gain·(x − x_e, ẋ)."""
    from numba import njit

    from ..integrators.forces import compiled
    G, K, XE = (np.ascontiguousarray(a, dtype=float) for a in (G, gain, xe))
    B = np.ascontiguousarray(np.where(np.isfinite(bounds), bounds, 1e300), dtype=float)
    n, m = G.shape

    @njit(cache=False, nogil=True)
    def saturation(t, x, v, out):
        for a in range(n):
            out[a] = 0.0
        for j in range(m):
            u = 0.0
            for a in range(n):
                u -= K[j, a] * (x[a] - XE[a]) + K[j, n + a] * v[a]
            c = 0.0
            if u > B[j]:
                c = B[j] - u
            elif u < -B[j]:
                c = -B[j] - u
            if c != 0.0:
                for a in range(n):
                    out[a] += G[a, j] * c

    return compiled(saturation, n)


@dataclass(frozen=True)
class _Point:
    x: np.ndarray
    momentum: float
    orbital_rate: float
    family: str
    reason: str


def _equilibrium(model, equilibrium) -> _Point:
    """A RelativeEquilibrium, or a pair (x, p) checked to be one (∇V_p = 0 to 1e-9 of μM/r²)."""
    from ..mechanics import mechanics
    if hasattr(equilibrium, "x") and hasattr(equilibrium, "momentum"):
        reason = equilibrium.stability.reason if hasattr(equilibrium, "stability") else ""
        x = np.asarray(equilibrium.x, float)
        if x.shape != (model.n,) or (hasattr(equilibrium, "model") and equilibrium.model.key != model.key):
            raise ControlError(f"equilibrium: found for another model ({getattr(equilibrium.model, 'name', '?')!r}, "
                               f"x of {x.size} entries); this model is {model.name!r} with coordinates "
                               f"{model.coordinates} — solve its own with rl.relative_equilibria(model, ...)")
        return _Point(x, float(equilibrium.momentum), float(equilibrium.orbital_rate),
                      str(getattr(equilibrium, "family", "equilibrium")), reason)
    try:
        x, p = equilibrium
        x = np.asarray(x, dtype=float)
        p = float(p)
    except (TypeError, ValueError):
        raise ControlError(f"equilibrium={equilibrium!r}: expected a RelativeEquilibrium or a pair (x, p)") from None
    if x.shape != (model.n,) or not np.all(np.isfinite(x)):
        raise ControlError(f"equilibrium=(x, p): x must have {model.n} finite entries {model.coordinates} (got {x.tolist()})")
    mech = mechanics(model)
    try:
        mech.check_configuration("equilibrium=(x, p)", x)
    except ValueError as exc:
        raise ControlError(str(exc)) from None
    red = mech.reduce(p)
    g = red.amended_potential_gradient(x)
    step = np.linalg.lstsq(red.amended_potential_hessian(x), g, rcond=1e-10)[0]     # the Newton step to V_p's
    if np.abs(step).max() > 1e-9 * max(1.0, abs(x[0])):                            # critical point (flat ones: 0)
        raise ControlError(f"equilibrium=(x, p): not a relative equilibrium at momentum p={p:g} (a Newton step of "
                           f"{np.abs(step).max():.3g} from x to a critical point of V_p); solve for one with "
                           f"rl.relative_equilibria")
    return _Point(x, p, float(red.orbital_rate(x)), "equilibrium", "")


def _linearisation(model, e: _Point):
    from ..mechanics import mechanics
    x, p = e.x, e.momentum
    red = mechanics(model).reduce(p)
    h = red.metric(x)
    if np.linalg.matrix_rank(h, tol=1e-10 * np.abs(h).max()) < h.shape[0]:
        raise ControlError(f"equilibrium {e.family} at x={np.round(x, 12).tolist()}: the reduced metric h is "
                           f"singular there (a singular chart: {e.reason}); the linearisation "
                           f"is not defined — use a regular model (a hinge mass, massive links) or the locked one")
    return x, p, h, p * red.curvature(x), red.amended_potential_hessian(x)


def controllability(model, equilibrium, inputs="hinges") -> LinearControl:
    """The controllability of the linearisation at ``equilibrium`` (a RelativeEquilibrium of
    ``model``, or a pair (x, p) checked to be one) from ``inputs``: mode by mode (PBH), with which
    inputs reach each one, and the Kalman rank as a check."""
    G, names = input_matrix(model, inputs)
    e = _equilibrium(model, equilibrium)
    x, p, h, pB, K = _linearisation(model, e)
    A, B = first_order(h, pB, K, G)
    ms = modes(A, B, names)
    return LinearControl(model, x, p, e.orbital_rate, e.family, names, G, A, B,
                         np.linalg.eigvals(A), tuple(ms), kalman_rank(A, B), details={"h": h, "pB": pB, "K": K})


def lqr(model, equilibrium, inputs="hinges", Q=None, R=None) -> LinearControl:
    """The LQR feedback u = −gain·z minimising ∫ zᵀQz + uᵀRu dt for the linearisation at
    ``equilibrium`` (SciPy ``solve_continuous_are``).

    Default weights: the energy norm of the linear oscillator at the orbital rate ω,
    Q = diag(ω²h, h), and R = Gᵀh⁻¹G/ω² (a unit-less trade: an input that moves δx by its own
    size in a time 1/ω costs as much as that deviation). The Riccati equation is solved on the
    controllable subspace: the modes the inputs reach are made asymptotically stable, the others
    keep their eigenvalues (``details["asymptotically_stable"]`` says whether any neutral one is
    left). Raises ControlError when an unstable mode is reached by no input (naming it)."""
    base = controllability(model, equilibrium, inputs)
    n = model.n
    w = abs(base.orbital_rate)      # retrograde orbits: p < 0, ω < 0
    h = base.details["h"]
    tol = CLUSTER_TOL * np.linalg.norm(base.A, 2)
    bad = [m for m in base.uncontrollable_modes if m.eigenvalue.real > tol]
    if bad:
        desc = "; ".join(f"s = {m.eigenvalue.real:.4g}{m.eigenvalue.imag:+.4g}i ({m.uncontrollable} of "
                         f"{m.multiplicity} not reached)" for m in bad)
        raise ControlError(f"lqr(inputs={list(base.inputs)!r}) at {base.label}: unstable modes that no input reaches "
                           f"({desc}); no feedback from these inputs can stabilise them — add an input that reaches "
                           f"them (controllability(...).modes says which input reaches which mode; an attitude "
                           f"torque needs a momentum wheel: wheel=J in the builder)")
    Qw = np.block([[w * w * h, np.zeros((n, n))], [np.zeros((n, n)), h]]) if Q is None else np.asarray(Q, float)
    Rw = base.G.T @ np.linalg.solve(h, base.G) / (w * w) if R is None else np.atleast_2d(np.asarray(R, float))
    m = base.G.shape[1]
    if Qw.shape != (2 * n, 2 * n) or not np.allclose(Qw, Qw.T) or \
            np.min(np.linalg.eigvalsh(Qw)) < -1e-12 * max(np.abs(Qw).max(), 1e-300):
        raise ControlError(f"lqr(Q=...): Q must be a symmetric positive semi-definite ({2 * n}, {2 * n}) matrix on "
                           f"z = (δx, δẋ) (got shape {Qw.shape})")
    if Rw.shape != (m, m) or not np.allclose(Rw, Rw.T) or np.min(np.linalg.eigvalsh(Rw)) <= 0:
        raise ControlError(f"lqr(R=...): R must be a symmetric positive definite ({m}, {m}) matrix on the inputs "
                           f"{list(base.inputs)} (got shape {Rw.shape})")
    # the Riccati equation on the controllable subspace (A-invariant: the modes outside it keep their
    # eigenvalues, here on the imaginary axis — neutral, as they are without control)
    U = controllable_subspace(base.A, base.B)
    Ac, Bc, Qc = U.T @ base.A @ U, U.T @ base.B, U.T @ Qw @ U
    try:
        X = scipy.linalg.solve_continuous_are(Ac, Bc, Qc, Rw)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ControlError(f"lqr at {base.label}: the Riccati equation has no stabilising solution ({exc}); the "
                           f"modes with Re s = 0 that Q does not weigh need a weight") from None
    gain = np.linalg.solve(Rw, Bc.T @ X) @ U.T
    cl = np.linalg.eigvals(base.A - base.B @ gain)
    ccl = np.linalg.eigvals(Ac - Bc @ gain @ U)
    if not np.all(ccl.real < 0):
        raise ControlError(f"lqr at {base.label}: the closed loop is not stable on the controllable modes (max Re s = "
                           f"{ccl.real.max():.3g}); choose Q positive definite")
    details = {**base.details, "controllable_dimension": U.shape[1],
               "asymptotically_stable": bool(np.all(cl.real < 0))}
    return LinearControl(**{**base.__dict__, "gain": gain, "Q": Qw, "R": Rw, "closed_loop_spectrum": cl,
                            "details": details})


@dataclass(frozen=True)
class Attraction:
    """Sampled estimate of the region of attraction of a closed loop: for each perturbation
    amplitude A, the share of members that ran to the end (status ok) with their final deviation
    (max |x − x_e| and |ẋ|/ω over the perturbed coordinates) at most ``decay``·A — "held" for
    decay = 1, "attracted by that factor" below 1 (weakly controllable modes decay slowly: x₄'s
    orbital mode at 3.4e-4 ω). ``radius``: the largest amplitude up to which every member did."""

    amplitudes: np.ndarray
    fraction: np.ndarray
    final_deviation: np.ndarray      # (amplitudes, members)
    coordinates: tuple[str, ...]
    orbits: float
    members: int
    decay: float = 1.0

    @property
    def radius(self) -> float:
        order = np.argsort(self.amplitudes)
        r = 0.0
        for i in order:
            if self.fraction[i] < 1.0:
                break
            r = float(self.amplitudes[i])
        return r


def region_of_attraction(ctl: LinearControl, amplitudes=(1e-3, 3e-3, 1e-2, 3e-2, 0.1), *, members: int = 32,
                         orbits: float = 10.0, steps_per_orbit: int = 64, method: str = "midpoint",
                         coordinates=None, decay: float = 1.0, seed: int = 0) -> Attraction:
    """Estimate the region of attraction of the closed loop ``ctl`` (from :func:`lqr`) by sampled
    perturbations: at each amplitude A, ``members`` random states with every perturbed coordinate
    and its rate/ω uniform in [−A, A] (default: the attitude and shape coordinates; r is the orbit,
    reached by the hinges only through the quadrupole), run for ``orbits`` orbits as one ensemble
    (the forced variational integrator, p exact); a member counts when it ends within decay·A
    (:class:`Attraction`). Members are independent of the amplitude grid (one seed, scaled)."""
    from ..integrators import simulate_ensemble
    from ..mechanics import mechanics
    if ctl.gain is None:
        raise ControlError("region_of_attraction(ctl): needs a closed loop; use routhlab.control.lqr(...)")
    model = ctl.model
    if isinstance(coordinates, str):
        coordinates = [coordinates]
    coords = tuple(model.coordinates[1:]) if coordinates is None else tuple(coordinates)
    bad = [c for c in coords if c not in model.coordinates]
    if bad or not coords:
        raise ControlError(f"region_of_attraction(coordinates={list(coords)!r}): choose among {model.coordinates}")
    amps = np.asarray(amplitudes, dtype=float).ravel()
    if not (0 < float(decay) <= 10):
        raise ControlError(f"region_of_attraction(decay={decay!r}): expected a factor in (0, 10]")
    if amps.size == 0 or not np.all((amps > 0) & np.isfinite(amps)):
        raise ControlError(f"region_of_attraction(amplitudes={amplitudes!r}): expected positive amplitudes")
    if not (isinstance(members, (int, np.integer)) and members >= 1 and isinstance(steps_per_orbit, (int, np.integer))
            and steps_per_orbit >= 1 and float(orbits) > 0):
        raise ControlError(f"region_of_attraction(members={members!r}, orbits={orbits!r}, steps_per_orbit="
                           f"{steps_per_orbit!r}): members and steps_per_orbit are positive integers, orbits > 0")
    idx = [model.coordinates.index(c) for c in coords]
    w = abs(ctl.orbital_rate)
    T = 2 * np.pi / w
    rng = np.random.default_rng(seed)
    unit = rng.uniform(-1.0, 1.0, (int(members), 2, len(idx)))
    red = mechanics(model).reduce(ctl.momentum)
    frac, dev = [], []
    n = model.n
    for A in amps:
        X0 = np.tile(ctl.x, (members, 1))
        XD0 = np.zeros((members, n))
        X0[:, idx] += A * unit[:, 0]
        XD0[:, idx] += A * w * unit[:, 1]
        ens = simulate_ensemble(model, X0, XD0, momentum=ctl.momentum, t_end=orbits * T, dt=T / steps_per_orbit,
                                method=method, force=ctl)
        d = np.full(members, np.inf)
        for k in range(members):
            if ens.ok[k]:
                xd = red.velocity(ens.x[k], ens.y[k])
                d[k] = max(np.abs(ens.x[k, idx] - ctl.x[idx]).max(), np.abs(xd[idx]).max() / w)
        dev.append(d)
        frac.append(float(np.mean(d <= decay * A)))
    return Attraction(amps, np.array(frac), np.array(dev), coords, float(orbits), int(members), float(decay))


def feedback_from_data(model, data: dict, bounds=None, saturate: bool = True):
    """The closed loop of an LQR document (``LinearControl.to_data()``, ``routhlab control lqr --json``)
    as a Force on ``model``: Q = −G K_x (x − x_e) − G K_v ẋ, G from the document's inputs, each input
    saturated at its bound (``bounds``, default the model's actuators; see ``LinearControl.as_force``)."""
    from ..integrators.forces import feedback
    if isinstance(data, dict) and "schema" in data and "result" in data:    # the --json envelope (docs/cli.md)
        data = data["result"]
    if not isinstance(data, dict) or data.get("gain") is None:
        raise ControlError("feedback: the document has no gain (write it with `routhlab control lqr ... --json` "
                           "for an equilibrium the inputs can stabilise)")
    if data.get("model_key") not in (None, model.key):
        raise ControlError(f"feedback: the document was written for another model ({data.get('model')!r}, key "
                           f"{data.get('model_key')}), not this {model.name!r} (key {model.key}); design the "
                           f"feedback for this model with `routhlab control lqr`")
    names = list(data.get("inputs", []))
    G, _ = input_matrix(model, names)
    gain = np.asarray(data["gain"], dtype=float)
    x = np.asarray(data.get("x", []), dtype=float)
    n = model.n
    if gain.shape != (G.shape[1], 2 * n) or x.shape != (n,):
        raise ControlError(f"feedback: the document's gain {gain.shape} and x {x.shape} do not fit this model "
                           f"({G.shape[1]} inputs, {n} coordinates {model.coordinates}); was it written for "
                           f"{data.get('model')!r}?")
    lin = feedback(G @ gain[:, :n], reference=x, damping=G @ gain[:, n:])
    if not saturate:
        return lin
    b = actuator_bounds(model, names, bounds, "feedback")
    if not np.any(np.isfinite(b)):
        return lin
    key = (gain.tobytes(), x.tobytes(), b.tobytes(), G.tobytes())
    if key not in _SATURATION:
        _SATURATION[key] = _saturation(G, gain, x, b)
    return lin + _SATURATION[key]
