"""Optimal orbit manoeuvres by shape and attitude change: the target, the DMOC program (dmoc.py),
the plan, its replay by the ordinary forced simulation, and its file.

A manoeuvre starts at a relative equilibrium (at rest in the orbit frame) and ends, after
``orbits`` orbits of the start, with

* ``{"energy": ΔE}``: the energy raised by ΔE with the attitude and every joint back at their start
  angles and at rest in the orbit frame (wheels free): what the actuators put in is then in the
  orbit's motion (its epicycle: at fixed p a higher energy is a larger and more eccentric orbit),
  and it stays, since E is conserved once the inputs stop. Not the osculating energy of the centre
  of mass, M(|V|²/2 − μ/|R|), at the final instant: for an extended body it oscillates by O(ε²) with
  the attitude and by O(ε²e) along an eccentric orbit, and a program that targeted it "gained" 2e-8
  by exciting a pitch libration that then swung it ±2e-8 forever (measured);
* ``{"radius": R₁}``: a steady motion on a circular orbit of radius R₁ — the configuration at rest
  in the orbit frame with zero acceleration and zero input (wheels spinning at whatever rate takes
  the angular momentum the larger orbit needs: p is conserved, so a larger circle needs a wheel);
* ``{"apse": Δϖ}``: the apse line of the centre of mass's osculating orbit turned by Δϖ (rad,
  counter-clockwise, inertial) from where it starts — the angle between the two lines, in (−π, π)
  (the replay's ``achieved["apse_total"]`` is the cumulative turn, ``achieved["apse"]`` that angle) — the attitude and every joint back at their start
  angles and at rest in the orbit frame, as for the energy. From a circular orbit the apse is
  undefined: this needs an eccentric start (``eccentricity``). The body's quadrupole turns the apse
  by itself (the free precession ω − κ: :func:`routhlab.control.apse_precession`); Δϖ counts from
  the start, and the plan reports what the free motion would have done over the same time
  (``plan.planned["free_apse_change"]``);

at minimum ∫|u|² dt under |u_j| ≤ bound_j. All inputs are internal torques: p is exact.

The start is the relative equilibrium — or, with ``eccentricity=e₀``, its configuration at rest in the
orbit frame at the periapsis of an orbit of eccentricity e₀: the same x, ẋ = 0, and the momentum
p = g_νν(x)·ν̇ with ν̇² = μ(1 + e₀)/|y_C|³ (y_C the centre of mass; at rest in the orbit frame the
centre of mass moves perpendicular to its radius, so the start is an apsis of the osculating orbit,
of eccentricity e₀ exactly).
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from .linear import ControlError, _equilibrium, actuator_bounds, input_matrix

__all__ = ["Plan", "Replay", "transfer", "load_plan", "TARGETS"]

TARGETS = ("energy", "radius", "apse")
#: the largest start eccentricity (the linear-mode checks of the start are made at the equilibrium)
MAX_ECCENTRICITY = 0.5
#: the largest |s|·Δt allowed for the start's fastest linear mode: at 0.5 the gauss8 program's plan
#: reaches its target in the reference replay to 1e-9 (hinged pair, ε = 0.005, 400 nodes over 4 orbits);
#: at 2.5 (400 nodes over 20 orbits) gauss4's plan exploited a discrete resonance the true motion lacks
#: (reference reached 6e-10 of a 1e-6 target)
MAX_PHASE_STEP = 1.0
#: the |s|·Δt that ``nodes=None`` chooses
AUTO_PHASE_STEP = 0.5


def _stages(method: str) -> int:
    from ..integrators.methods import get_method
    try:
        m = get_method(method)
    except ValueError:
        m = None
    if m is None or m.scheme != "gauss" and m.name != "midpoint":
        raise ControlError(f"transfer(method={method!r}): the program is written in a Gauss–Legendre collocation "
                           f"scheme; choose 'midpoint' (= gauss2), 'gauss4', 'gauss6' or 'gauss8'")
    return 1 if m.name == "midpoint" else m.order // 2


def _wheels(model) -> set:
    """Coordinates that are flat (appear in no entry of the metric or the potential): momentum wheels."""
    from ..mechanics import mechanics
    S = mechanics(model).symbolic
    used = set().union(*(e.free_symbols for e in list(S.gxx) + list(S.gxn) + [S.gnn, S.V]))
    return {c for c, s in zip(model.coordinates, S.x) if s not in used}


@dataclass
class Replay:
    """A plan run by ``simulate``: the trajectory, what it achieved (the target's quantity at the
    end), the largest deviation from the plan's node states, and the drift of p recomputed from the
    states (``mech.momentum``; 0 to rounding: the inputs are internal)."""

    method: str
    trajectory: object
    achieved: dict
    deviation: float
    momentum_error: float

    def to_data(self) -> dict:
        return {"method": self.method, "achieved": self.achieved, "deviation_from_plan": self.deviation,
                "momentum_error": self.momentum_error, "status": self.trajectory.status}


@dataclass
class Plan:
    """An optimal manoeuvre: the inputs u (nodes × m, held on [t_k, t_{k+1})), the planned node
    states x (nodes+1 × n), the cost ∫|u|² dt, the solver's verdict. ``replay()`` runs it."""

    model: object
    x0: np.ndarray
    momentum: float
    orbital_rate: float
    inputs: tuple
    G: np.ndarray
    times: np.ndarray
    u: np.ndarray
    x: np.ndarray
    xdot_end: np.ndarray
    method: str
    target: dict
    bounds: dict
    cost: float
    converged: bool
    status: str
    iterations: int
    solve_seconds: float
    constraint_violation: float
    planned: dict = field(default_factory=dict)

    @property
    def dt(self) -> float:
        return float(self.times[1] - self.times[0])

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def max_input(self) -> dict:
        return {nm: float(np.abs(self.u[:, j]).max()) for j, nm in enumerate(self.inputs)}

    def force(self):
        """The plan's inputs as the open-loop force Q = G u_k on [t_k, t_{k+1}) (held)."""
        from ..integrators.forces import piecewise
        return piecewise(self.times[:-1], self.u @ self.G.T, hold="constant")

    def replay(self, method: str | None = None, dt: float | None = None, tol: float = 1e-15,
               max_newton: int = 100) -> Replay:
        """Run the plan with ``simulate`` (default: the program's own scheme and step, which retraces
        it to the Newton tolerance; ``"reference"``: DOP853 on the unreduced equations, which shows
        the program's discretisation error) and measure what it achieved. ``max_newton`` is raised
        from simulate's 30: under strong strokes the simplified Newton of the Gauss schemes contracts
        slowly (0.5–0.8 per pass measured at Ω·Δt ≈ 0.5) and 30 passes can end just above the floor."""
        from ..integrators import simulate
        from ..mechanics import mechanics
        method = self.method if method is None else method
        if not self.converged:
            warnings.warn(f"replay(): the plan did not converge ({self.status}); its replay is not an optimal "
                          f"manoeuvre", RuntimeWarning, stacklevel=2)
        step = self.dt if dt is None else float(dt)
        k = round(self.dt / step)
        if k < 1 or abs(k * step - self.dt) > 1e-12 * self.dt:
            raise ControlError(f"replay(dt={dt!r}): the step must divide the plan's node spacing {self.dt:.17g}")
        tr = simulate(self.model, self.x0, np.zeros(self.model.n), momentum=self.momentum, t_end=self.duration,
                      dt=step, method=method, force=self.force(), tol=tol, save_every=k,
                      max_newton=max_newton)
        n_ok = min(len(tr.time), len(self.times))
        dev = float(np.abs(tr.x[:n_ok] - self.x[:n_ok]).max()) if n_ok else math.inf
        mech = mechanics(self.model)
        q = np.insert(tr.x, 1, tr.nu, axis=1)
        qd = np.insert(tr.xdot, 1, tr.nu_dot, axis=1)
        pm = np.array([mech.momentum(a, b) for a, b in zip(q, qd)])
        merr = float(np.abs(pm - self.momentum).max() / abs(self.momentum))
        if not tr.ok:       # never an empty "achieved" without a word: the run kept what it had
            warnings.warn(f"replay({method!r}): the run stopped early ({tr.status}: {tr.message}); nothing was "
                          f"achieved — Replay.trajectory holds the rows before the failure", RuntimeWarning,
                          stacklevel=2)
        ach = _achieved(self, tr) if tr.ok else {}
        return Replay(tr.method, tr, ach, dev, merr)

    def to_data(self) -> dict:
        return {"model": self.model.name, "model_key": self.model.key, "x0": self.x0.tolist(),
                "momentum": self.momentum, "orbital_rate": self.orbital_rate, "inputs": list(self.inputs),
                "method": self.method, "nodes": int(len(self.u)), "dt": self.dt, "duration": self.duration,
                "target": self.target, "bounds": self.bounds, "converged": self.converged, "status": self.status,
                "cost": self.cost, "iterations": self.iterations, "solve_seconds": self.solve_seconds,
                "constraint_violation": self.constraint_violation, "max_input": self.max_input,
                "planned": self.planned}

    def to_dataset(self):
        """The plan as an xarray Dataset: u(time, input) held on [t_k, t_{k+1}), the generalised force
        Q(time, coord), the planned node states x(node_time, coord); metadata as attributes."""
        import xarray as xr
        t = self.times
        ds = xr.Dataset(
            {"u": (("time", "input"), self.u, {"long_name": "actuator torque, held on [time, time + dt)",
                                               "units": "1", "comment": "in the model's units"}),
             "Q": (("time", "coord"), self.u @ self.G.T, {"long_name": "generalised force on the reduced coordinates",
                                                           "units": "1"}),
             "x": (("node_time", "coord"), self.x, {"long_name": "planned reduced coordinates at the nodes",
                                                    "units": "1", "comment": "r in the model's length unit, angles "
                                                                            "in rad"})},
            coords={"time": ("time", t[:-1], {"long_name": "start of each input interval", "units": "1",
                                              "standard_name": "time"}),
                    "node_time": ("node_time", t, {"long_name": "time of each node", "units": "1"}),
                    "input": list(self.inputs), "coord": list(self.model.coordinates)},
            attrs={"Conventions": "CF-1.10", "title": "routhlab optimal manoeuvre (DMOC)",
                   "routhlab_kind": "plan", "routhlab_plan": json.dumps(self.to_data()),
                   "model": json.dumps(self.model.to_data()), "model_key": self.model.key,
                   "model_hinges": json.dumps({k: a.to_data() for k, a in dict(self.model.hinges).items()}),
                   "model_parameters": json.dumps(dict(self.model.parameters), default=repr),
                   "model_actuators": json.dumps(dict(self.model.actuators)),
                   "G": json.dumps(self.G.tolist()), "xdot_end": json.dumps(self.xdot_end.tolist())})
        return ds

    def to_netcdf(self, path):
        from ..ncfile import write
        return write(path, self.to_dataset())


def load_plan(path, model=None) -> Plan:
    """A plan from its file (``Plan.to_netcdf``, ``routhlab control transfer --out``); ``model``
    (optional) must be the one it was made for (checked by content key)."""
    from pathlib import Path

    from ..model.core import Model
    p = Path(path)
    try:
        from ..ncfile import read
        ds = read(p)
        meta = json.loads(ds.attrs["routhlab_plan"])
        mdl = Model.from_data(json.loads(ds.attrs["model"]), json.loads(ds.attrs.get("model_hinges", "{}")),
                              json.loads(ds.attrs.get("model_parameters", "{}")),
                              json.loads(ds.attrs.get("model_actuators", "{}")))
        if mdl.key != meta["model_key"]:
            raise ValueError("the model stored in the file does not match its key")
    except Exception as exc:
        raise ControlError(f"load_plan({str(path)!r}): not a routhlab plan file ({type(exc).__name__}: {exc}); write one "
                           f"with `routhlab control transfer ... --out plan.nc`") from None
    if model is not None and model.key != meta["model_key"]:
        raise ControlError(f"load_plan({str(path)!r}): the plan was made for another model ({meta['model']!r}, key "
                           f"{meta['model_key']}), not this {model.name!r} (key {model.key}); plan for this model "
                           f"with `routhlab control transfer`")
    times = np.append(ds["time"].values, meta["duration"])
    return Plan(model if model is not None else mdl, np.asarray(meta["x0"]), meta["momentum"], meta["orbital_rate"],
                tuple(meta["inputs"]), np.asarray(json.loads(ds.attrs["G"])), times, ds["u"].values, ds["x"].values,
                np.asarray(json.loads(ds.attrs["xdot_end"])), meta["method"], meta["target"], meta["bounds"],
                meta["cost"], meta["converged"], meta["status"], meta["iterations"], meta["solve_seconds"],
                meta["constraint_violation"], meta.get("planned", {}))


def _orbit_energy(model, x, xdot, nu_dot):
    from .orbit import centre_of_mass
    R, V = centre_of_mass(model, np.atleast_2d(x), np.atleast_2d(xdot), np.zeros(1), np.atleast_1d(nu_dot))
    M = float(sum(pm.mass for pm in model.masses))
    return float(M * (0.5 * V[0] @ V[0] - model.mu / np.linalg.norm(R[0])))


def _achieved(plan: Plan, tr) -> dict:
    key = next(iter(plan.target))
    rest = lambda: float(max(np.abs(tr.x[-1, 1:] - tr.x[0, 1:]).max(),     # noqa: E731
                             np.abs(tr.xdot[-1, 1:]).max() / abs(plan.orbital_rate)))
    if key == "apse":       # the angle between the start's and the end's apse lines, in (−π, π], as the target
        from .orbit import orbit_elements
        el = orbit_elements(plan.model, tr)
        return {"apse": _wrap(el.apse[-1] - el.apse[0]), "apse_total": float(el.apse[-1] - el.apse[0]),
                "eccentricity": float(el.e[-1]),
                "energy": float(tr.energy[-1] - tr.energy[0]), "body_rest_error": rest()}
    if key == "energy":
        e0 = _orbit_energy(plan.model, tr.x[0], tr.xdot[0], tr.nu_dot[0])
        e1 = _orbit_energy(plan.model, tr.x[-1], tr.xdot[-1], tr.nu_dot[-1])
        return {"energy": float(tr.energy[-1] - tr.energy[0]), "orbit_energy": e1 - e0,
                "body_rest_error": rest()}
    return {"radius": float(tr.x[-1, 0]), "radial_rate": float(tr.xdot[-1, 0])}


def _target(target, model, p, wheels, inputs, eccentricity):
    if not isinstance(target, dict) or len(target) != 1 or next(iter(target)) not in TARGETS:
        raise ControlError(f"transfer(target={target!r}): give one target, {{'energy': ΔE}} (raise the orbital energy "
                           f"of the centre of mass by ΔE), {{'radius': R1}} (a circular orbit of radius R1) or "
                           f"{{'apse': Δϖ}} (turn the apse line by Δϖ rad; from an eccentric start)")
    key, val = next(iter(target.items()))
    try:
        val = float(val)
    except (TypeError, ValueError):
        raise ControlError(f"transfer(target={target!r}): the value must be a number") from None
    if not math.isfinite(val) or val == 0 and key in ("energy", "apse"):
        raise ControlError(f"transfer(target={target!r}): the {key} target must be finite and nonzero")
    if key == "apse":
        if not abs(val) < math.pi:
            raise ControlError(f"transfer(target={target!r}): an apse turn must lie in (−π, π) rad (it is the angle "
                               f"between the start's and the end's apse lines)")
        if eccentricity == 0:
            raise ControlError(f"transfer(target={target!r}): a circular orbit has no apse line to turn; start on an "
                               f"eccentric orbit with eccentricity=e0 (e.g. 0.05; the start is then the "
                               f"equilibrium's configuration at rest at periapsis)")
    if key == "radius":
        if not val > 0:
            raise ControlError(f"transfer(target={target!r}): a radius must be > 0")
        if not wheels & set(inputs):
            Lc = float(sum(pm.mass for pm in model.masses)) * math.sqrt(model.mu * val)
            raise ControlError(
                f"transfer(target={{'radius': {val:g}}}): a circular orbit of radius {val:g} carries orbital angular "
                f"momentum ≈ M√(μR₁) = {Lc:.6g}, but the total p = {p:.6g} is conserved exactly by internal "
                f"inputs and the body at rest cannot hold the difference; the momentum must be moved into a momentum "
                f"wheel — give the model wheel=J and name the input 'wheel'")
    return key, val


def _eccentricity(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not 0 <= float(value) <= MAX_ECCENTRICITY:
        raise ControlError(f"transfer(eccentricity={value!r}): expected a number from 0 (the relative equilibrium "
                           f"itself) to {MAX_ECCENTRICITY} (the start at periapsis of an orbit of that eccentricity)")
    return float(value)


def _apse_function(ca, com, mu):
    """e⃗(x, v, ν): the eccentricity vector of the centre of mass, inertial ((|V|² − μ/|R|)R − (R·V)V)/μ
    in the orbit frame, turned by ν."""
    x, v = ca.SX.sym("x", com.size1_in(0)), ca.SX.sym("v", com.size1_in(1))
    nu = ca.SX.sym("nu")
    y, u = com(x, v)
    ev = ((ca.dot(u, u) - mu / ca.norm_2(y)) * y - ca.dot(y, u) * u) / mu
    c, s = ca.cos(nu), ca.sin(nu)
    return ca.Function("apse", [x, v, nu], [ca.vertcat(c * ev[0] - s * ev[1], s * ev[0] + c * ev[1])])


def _turn(ca, ev, ux, uy):
    return ca.atan2(ux * ev[1] - uy * ev[0], ux * ev[0] + uy * ev[1])


def _wrap(a: float) -> float:
    return float((a + math.pi) % (2 * math.pi) - math.pi)


def _end_at_rest(ca, tr, x0, w, wheels):
    """The attitude and every joint (not the wheels) back at their start angles and at rest in the
    orbit frame at the end (the energy and apse targets)."""
    rest = [i for i in range(1, len(x0)) if i not in wheels]
    tr.end(lambda x, v: ca.vertcat(*[x[i] for i in rest], *[v[i] / w for i in rest]),
           [float(x0[i]) for i in rest] + [0.0] * len(rest))


def _resonant_guess(tr, gain, target, w, us, bnd):
    """A start for IPOPT: the energy is stationary at an equilibrium, so from u = 0 the target's
    gradient vanishes (IPOPT stalls at a degenerate point). Instead: a stroke u_j = a sin(ωt) at the
    orbital (epicyclic) frequency, whose energy gain grows as a², run through the discrete equations
    (dmoc.Transcription.simulate) and scaled once to the target (bounds respected)."""
    N, dt = tr.N, tr.dt
    t = (np.arange(N) + 0.5) * dt
    shape = np.minimum(us, bnd)[:, None] * np.sin(w * t)[None, :]
    a0 = 1e-3
    sim = tr.simulate(a0 * shape)
    if sim is None:
        return None
    g = gain(sim["x"][:, -1], sim["v_end"])
    if not g * target > 0:
        return None
    a = min(a0 * math.sqrt(target / g), 0.9)
    sim = tr.simulate(a * shape)
    return sim


def transfer(model, start, target: dict, orbits: float = 20.0, inputs="hinges", bounds: dict | None = None,
             nodes: int | None = None, method: str = "gauss8", weights=None, tol: float = 1e-8,
             feasibility_tol: float = 1e-10, max_iter: int = 3000,
             print_level: int = 0, jit: bool = False, eccentricity: float = 0.0) -> Plan:
    """The minimum-∫|u|² manoeuvre from the relative equilibrium ``start`` to ``target`` within
    ``orbits`` orbits (of the start), by DMOC with ``nodes`` steps (default: |s|·Δt = 0.5 for the
    start's fastest linear mode, at least 50) of ``method`` (a Gauss–Legendre
    scheme: the plan replays exactly by ``simulate(method=...)`` at the same step), inputs held
    constant on each step, |u_j| ≤ ``bounds[j]`` (default: the model's actuator bounds, ``model.actuators``). ``weights``: W of ∫uᵀWu (default I). The step must
    resolve the start's fastest linear mode (|s|·Δt ≤ MAX_PHASE_STEP, else ControlError naming the
    nodes needed). ``jit``: compile the step function with the system C compiler (≈ 50 s, then each
    IPOPT iteration ~5× faster: for large programs). ``eccentricity``: start at the periapsis of an
    orbit of this eccentricity (the equilibrium's configuration at rest in the orbit frame; the module
    says how), 0 ≤ e₀ ≤ MAX_ECCENTRICITY; ``orbits`` then counts the start's osculating Kepler period
    2π√(a³/μ) (for e₀ = 0: the relative equilibrium's period). ``tol``: IPOPT's optimality tolerance;
    ``feasibility_tol``: its constraint tolerance (scaled: the discrete equations relative to their
    terms, the target relative to its size) — the replay reaches the target to this.

    Returns a :class:`Plan`; when IPOPT does not converge, ``plan.converged`` is False and
    ``plan.status`` says why (a RuntimeWarning too) — never a silent result."""
    from ..integrators.methods import get_method
    from ..mechanics import mechanics
    G, names = input_matrix(model, inputs)
    e = _equilibrium(model, start)
    s = _stages(method)
    try:
        orbits = float(orbits)
    except (TypeError, ValueError):
        orbits = math.nan
    if not (orbits > 0 and math.isfinite(orbits)):
        raise ControlError(f"transfer(orbits={orbits!r}): expected a positive number of orbits")
    if nodes is not None and not (isinstance(nodes, (int, np.integer)) and 4 <= nodes <= 100000):
        raise ControlError(f"transfer(nodes={nodes!r}): expected an integer number of steps from 4 to 100000")
    bnd = actuator_bounds(model, names, bounds, "transfer")
    W = np.eye(len(names)) if weights is None else np.atleast_2d(np.asarray(weights, float))
    if W.shape != (len(names),) * 2 or not np.allclose(W, W.T) or np.min(np.linalg.eigvalsh(W)) <= 0:
        raise ControlError(f"transfer(weights=...): W must be a symmetric positive definite {len(names)}×{len(names)} "
                           f"matrix on the inputs {list(names)}")
    wheels = _wheels(model)
    ecc = _eccentricity(eccentricity)
    mech = mechanics(model)
    x0 = e.x
    from .orbit import centre_of_mass
    yc0 = centre_of_mass(model, x0, np.zeros(model.n), np.zeros(1), np.zeros(1))[0][0]
    rc0 = float(np.linalg.norm(yc0))
    if ecc > 0:     # at rest in the orbit frame at periapsis: |V| = ν̇|y_C| ⟂ y_C, so e = ν̇²|y_C|³/μ − 1
        nud0 = math.copysign(math.sqrt(model.mu * (1 + ecc) / rc0 ** 3), e.orbital_rate)
        p_start = float(mech.inertia(np.insert(x0, 1, 0.0))[1, 1] * nud0)
    else:
        p_start = e.momentum
    key, val = _target(target, model, p_start, wheels, names, ecc)
    red = mech.reduce(p_start)
    h0 = red.metric(x0)
    if np.linalg.cond(h0) > 1e10:
        raise ControlError(f"transfer(start=...): the reduced metric is singular at the start (cond {np.linalg.cond(h0):.3g}: "
                           f"a singular chart, e.g. the massless links of the physical hinged pair in line); use a "
                           f"regular model (hinge_mass > 0, massive links)")
    w = abs(e.orbital_rate)
    T = orbits * 2 * math.pi / w if ecc == 0 else orbits * 2 * math.pi * math.sqrt((rc0 / (1 - ecc)) ** 3 / model.mu)
    dt = T / nodes if nodes is not None else math.nan
    from .linear import controllability
    lin = controllability(model, e, names)
    ev = lin.open_loop_spectrum
    fast = max([abs(complex(z)) for z in ev] + [w])
    if nodes is None:
        nodes = max(50, math.ceil(fast * T / AUTO_PHASE_STEP))
        dt = T / nodes
    orbital = [md.index for md in lin.modes if abs(abs(md.eigenvalue.imag) - w) < 1e-3 * w and md.eigenvalue.imag > 0]
    if fast * dt > MAX_PHASE_STEP:
        need = math.ceil(fast * T / MAX_PHASE_STEP)
        raise ControlError(f"transfer(nodes={nodes}, orbits={orbits:g}): a step of {dt:.4g} does not resolve the "
                           f"fastest mode of the start (|s| = {fast:.4g} = {fast / w:.3g} ω: |s|·Δt = {fast * dt:.2f} > "
                           f"{MAX_PHASE_STEP}); the program would steer a motion the true dynamics does not have. Use "
                           f"nodes ≥ {need} or fewer orbits")
    y0 = red.canonical_momentum(x0, np.zeros(model.n))
    from .dmoc import Transcription, casadi, routhian
    ca = casadi()
    fns = routhian(model, p_start)
    eff = 1.0 / np.diag(G.T @ np.linalg.solve(h0, G))               # the inputs' effective inertias
    us = np.where(np.isfinite(bnd), bnd, w * w * eff)
    ys = np.abs(np.diag(h0)) * w + np.abs(y0)
    tr = Transcription(fns["R"], G, x0, y0, dt, nodes, s, v_scale=np.full(model.n, w), y_scale=ys, u_scale=us, W=W, jit=jit,
                       nu_rate=fns["nu_rate"] if key == "apse" else None)
    M = float(fns["masses"].sum())
    mu = model.mu

    xs, vs_ = ca.SX.sym("x", model.n), ca.SX.sym("v", model.n)

    idx_wheel = [model.coordinates.index(c) for c in wheels]
    E0 = _orbit_energy(model, x0, np.zeros(model.n), red.nu_dot(x0, np.zeros(model.n)))
    e_scale = M * mu / x0[0]
    Rexpr = fns["R"](xs, vs_)
    energy = ca.Function("energy", [xs, vs_], [ca.dot(vs_, ca.gradient(Rexpr, vs_)) - Rexpr])   # ½vᵀhv + V_p
    guess = None
    if ecc > 0:     # the start is no equilibrium: begin IPOPT from the free discrete motion, not the start held
        guess = tr.simulate(np.zeros((len(names), nodes)))
    if key == "apse":
        free = guess
        apse = _apse_function(ca, fns["com"], mu)
        pw0 = math.atan2(yc0[1], yc0[0])                        # periapsis: e⃗ along y_C (ν₀ = 0)
        goal = pw0 + val
        ux, uy = math.cos(goal), math.sin(goal)
        # the angle from the goal's direction to e⃗(x_N, v_N, ν_N): atan2(û × e⃗, û · e⃗) = 0 (smooth near 0)
        tr.end(lambda x, v, nu: _turn(ca, apse(x, v, nu), ux, uy), [0.0], nu=True)
        _end_at_rest(ca, tr, x0, w, idx_wheel)
    elif key == "energy":
        # the energy above the start, the body back at rest: what is left is in the orbit, and it stays
        # (E is conserved once the inputs stop). Scaled by ΔE, but never below where E's own rounding
        # (ε_mach·|E|) would reach the tolerance (a 2e-8 target scaled by itself stalled IPOPT at 1.1e-8)
        Es = float(energy(x0, np.zeros(model.n)))
        tr.end(lambda x, v: energy(x, v), Es + val,
               scale=max(abs(val), 100 * np.finfo(float).eps * max(abs(Es), e_scale) / feasibility_tol))
        _end_at_rest(ca, tr, x0, w, idx_wheel)
        guess = _resonant_guess(tr, lambda x, v: float(energy(x, v)) - Es, val, w, us, bnd) or guess
    else:
        keep = [i for i in range(model.n) if i not in idx_wheel]
        Rx = ca.gradient(Rexpr, xs)
        Rvx = ca.jacobian(ca.gradient(Rexpr, vs_), xs)
        steady = ca.Function("steady", [xs, vs_], [Rx - Rvx @ vs_])     # the EL residual at ẍ = 0
        acc_scale = M * mu / x0[0] ** 2
        tr.end(lambda x, v: ca.vertcat(x[0], *[v[i] / w for i in keep[1:]], v[0] / w), [val] + [0.0] * len(keep))
        tr.end(lambda x, v: ca.vertcat(*[steady(x, v)[i] / (acc_scale if i == 0 else w * w * h0[i, i])
                                         for i in keep]), np.zeros(len(keep)))
    sol = tr.solve(bounds=bnd, guess=guess, tol=tol, feasibility_tol=feasibility_tol, max_iter=max_iter, print_level=print_level)
    times = np.arange(nodes + 1) * dt
    times[-1] = T
    planned = {"orbital_mode_index": float(orbital[0]) if orbital else None}
    if key == "energy":
        xN, vN = sol.x[:, -1], sol.v_end
        planned["energy"] = float(energy(xN, vN)) - Es
        planned["orbit_energy"] = _orbit_energy(model, xN, vN, red.nu_dot(xN, vN)) - E0
    elif key == "apse":
        def turned(xN, vN, nuN):
            ev = np.asarray(apse(xN, vN, nuN)).ravel()
            return _wrap(math.atan2(ev[1], ev[0]) - pw0)
        planned["apse"] = turned(sol.x[:, -1], sol.v_end, sol.nu_end)
        planned["free_apse_change"] = turned(free["x"][:, -1], free["v_end"], free["nu_end"]) if free else None
    else:
        planned["radius"] = float(sol.x[0, -1])
    if ecc > 0:
        planned["start_eccentricity"] = ecc
    plan = Plan(model, x0.copy(), p_start, e.orbital_rate, names, G, times, sol.u.T.copy(), sol.x.T.copy(),
                sol.v_end, get_method(method).name, {key: val},
                {nm: float(b) for nm, b in zip(names, bnd) if np.isfinite(b)}, sol.cost, sol.success, sol.status,
                sol.iterations, sol.seconds, sol.constraint_violation, planned)
    if not sol.success:
        hint = (f"; the inputs reach the start's orbital mode (s ≈ ±iω) with PBH index {orbital[0]:.2g} — a weak reach "
                f"(at a symmetric equilibrium the quadrupole changes only at second order in the stroke) asks for "
                f"strokes beyond the linear regime" if orbital and orbital[0] < 1e-8 else "")
        warnings.warn(f"transfer: IPOPT did not converge ({sol.status} after {sol.iterations} iterations); the plan "
                      f"is not a solution (plan.converged is False){hint}", RuntimeWarning, stacklevel=2)
    return plan
