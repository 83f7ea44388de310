"""The one simulation driver: initial data, chunked compiled stepping, status, files, resume.

``simulate`` owns stepping, saving and failure handling for every method; methods only declare
their scheme and coefficients (``routhlab.integrators.methods``), and one compiled loop
(``kernels/loop.py``) advances them all. A long run with ``out=`` writes every finished chunk
once (``Trajectory.write_part``) and merges them at the end, so an interrupt (Ctrl-C or kill)
leaves every finished chunk and a checkpoint of the exact integrator state on disk;
``resume=True`` continues from it to a result bitwise identical to an uninterrupted run.
"""

from __future__ import annotations

import json
import math
import os
import time
import warnings
from pathlib import Path

import numpy as np

from ..integrity import output_lock
from ..mechanics.core import mechanics
from ..model.core import Model, ModelError
from .base import STATUS, Method
from .forces import Force, kernels_for
from .methods import get_method
from .trajectory import Trajectory, load_trajectory

__all__ = ["simulate", "SimulationError"]


class StepAdjusted(UserWarning):
    """t_end was not a whole number of steps: dt was shortened to t_end / ceil(t_end / dt)."""


class SimulationError(RuntimeError):
    """A simulation stopped early (raised only with ``raise_on_failure=True``)."""

    def __init__(self, message, trajectory):
        super().__init__(message)
        self.trajectory = trajectory


def _real(name, v) -> float:
    """A real number from ``v``; True and "0.01" are refused (float() would take them as 1.0 and 0.01)."""
    if isinstance(v, (bool, str, bytes)) or v is None:
        raise ValueError(f"simulate({name}={v!r}): {name} must be a real number (got {type(v).__name__})")
    try:
        return float(v)
    except (TypeError, ValueError):
        raise ValueError(f"simulate({name}={v!r}): {name} must be a real number (got {type(v).__name__})") from None


def _vec(name, v, n, names):
    if v is None or isinstance(v, (str, bytes, bool)):
        raise ValueError(f"simulate({name}={v!r}): {name} must be {n} number{'s' if n != 1 else ''} {names} (a list or array)")
    try:
        raw = np.asarray(v)
        if raw.dtype.kind not in "fiu":     # [True], [1+2j], ['1.0'] were taken as numbers (the imaginary part dropped)
            raise TypeError
        a = raw.astype(float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"simulate({name}={v!r}): {name} must be {n} number{'s' if n != 1 else ''} {names} (a list or array of reals)") from None
    if a.shape != (n,):
        raise ValueError(f"simulate({name}=...): {name} must have {n} entries {names} (got {a.size})")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"simulate({name}={a.tolist()}): {name} must be finite")
    return a


def check_force(force, model: Model, where: str = "simulate") -> Force | None:
    """``force`` as a :class:`Force` on the model's coordinates (None: no force)."""
    if force is None:
        return None
    if hasattr(force, "as_force"):      # a controller (routhlab.control): its closed loop as a force
        force = force.as_force()
    if not isinstance(force, Force):
        raise ValueError(f"{where}(force=...): expected a routhlab.integrators.forces.Force (piecewise, feedback, "
                         f"damper, compiled) (got {type(force).__name__})")
    if force.n != model.n:
        raise ValueError(f"{where}(force=...): the force acts on {force.n} coordinates, the model has {model.n} "
                         f"{model.coordinates!r}")
    return force


def simulate(model: Model, x0, xdot0, nu_dot0: float | None = None, momentum: float | None = None, *,
             t_end: float, dt: float, method="midpoint", force: Force | None = None, save_every: int = 1,
             nu0: float = 0.0, tol: float = 1e-15, max_newton: int = 30, out: str | Path | None = None,
             resume: bool = False, chunk_steps: int | None = None, raise_on_failure: bool = False,
             progress=None, collision_radius: float | None = None, energy_limit: float = 0.1) -> Trajectory:
    """Integrate the reduced (or, for the unreduced methods, the full) dynamics.

    Arguments
    ---------
    model: the system. x0, xdot0: reduced coordinates and their rates (model order
        (r, attitude, shape…)); nu_dot0 (paper §7: the momentum follows from eq. 47) or
        momentum p (then ν̇₀ follows from the reconstruction). t_end, dt: in the model's time unit.
    method: a :class:`Method` or its name: ``discrete_routh`` (the paper's scheme), ``midpoint``,
        ``trapezoid``, ``composition4/6/8``, ``gauss2/4/6/8/10/12/16``, ``unreduced_midpoint``,
        ``reference`` (DOP853).
    force: a generalised force on the reduced coordinates (:mod:`routhlab.integrators.forces`:
        ``piecewise``, ``feedback``, ``damper``, ``compiled``, summed with ``+``), applied by the
        discrete Lagrange–d'Alembert principle; p stays exact, the energy changes by the work.
    save_every: keep every k-th step. tol, max_newton: the Newton stopping rule (residual scaled
        per component by the sizes of its terms; kernels/newton.py).
    out: netCDF file written chunk by chunk; resume: continue the run stored in ``out``.
    raise_on_failure: raise :class:`SimulationError` instead of returning a failed status.
    progress: a callable (done_steps, total_steps) called after each chunk.
    collision_radius: a saved state with a mass this close to the centre (or r ≤ 0) stops the
        run with status ``"collision"`` (default: 1e-3 of the smallest starting distance).
    energy_limit: a saved state whose energy balance |E − E₀ − W| is off by more than this
        fraction of the energy scale max(|E₀|, |V₀|) stops the run with status
        ``"energy error"`` (the step does not resolve the motion; default 0.1 — a coarse but
        stable symplectic run stays well inside it: discrete_routh at 24 steps per orbit of an
        e = 0.4 Kepler ellipse is off by 0.084 of E, i.e. 0.025 of the scale |V₀| — while a step that
        jumps the dynamics (dt=10: E from −1 to +269) is stopped; ``inf``: off).

    Returns a :class:`Trajectory`; a failed Newton solve, a singular metric, a collision or an
    energy error stops the run with its status, step, time and reason, keeping everything
    computed before. ``resume=True`` checks that every argument that defines the run (x0,
    xdot0, nu_dot0 or momentum, nu0, method, dt, save_every, tol, max_newton, force, the two
    limits) is the stored one: only ``t_end`` may grow.
    """
    if not isinstance(model, Model):
        raise ModelError(f"simulate(model=...): expected a routhlab Model (got {type(model).__name__})")
    for name, v in (("resume", resume), ("raise_on_failure", raise_on_failure)):
        if not isinstance(v, (bool, np.bool_)):
            raise ValueError(f"simulate({name}={v!r}): True or False")
    if out is not None and not isinstance(out, (str, os.PathLike)):
        raise ValueError(f"simulate(out={out!r}): a file name (str or Path), or None for no file")
    m = get_method(method)
    force = check_force(force, model)
    mech = mechanics(model)
    n = model.n
    dt = _real("dt", dt)
    t_end = _real("t_end", t_end)
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"simulate(dt={dt!r}): dt must be > 0")
    if not (t_end >= 0 and math.isfinite(t_end)):
        raise ValueError(f"simulate(t_end={t_end!r}): t_end must be >= 0")
    if isinstance(save_every, bool) or not float(save_every).is_integer() or not 1 <= int(save_every) <= 2**62:
        raise ValueError(f"simulate(save_every={save_every!r}): save_every must be a whole number from 1 to 2**62")
    save_every = int(save_every)
    if chunk_steps is not None:
        if (isinstance(chunk_steps, bool) or not isinstance(chunk_steps, (int, float, np.integer, np.floating))
                or not float(chunk_steps).is_integer() or not 1 <= chunk_steps <= 2**62):
            raise ValueError(f"simulate(chunk_steps={chunk_steps!r}): chunk_steps must be a whole number >= 1 "
                             "(None: chosen for you)")
        chunk_steps = int(chunk_steps)
    if isinstance(max_newton, bool) or not float(max_newton).is_integer() or int(max_newton) < 1:
        raise ValueError(f"simulate(max_newton={max_newton!r}): max_newton must be a whole number >= 1")
    max_newton = int(max_newton)
    tol = _real("tol", tol)
    if not (tol > 0 and math.isfinite(tol)):
        raise ValueError(f"simulate(tol={tol!r}): tol must be a finite number > 0")
    nu0 = _real("nu0", nu0)
    if not math.isfinite(nu0):
        raise ValueError(f"simulate(nu0={nu0!r}): nu0 (the true anomaly at t = 0) must be finite")
    energy_limit = _real("energy_limit", energy_limit)
    if not energy_limit > 0:
        raise ValueError(f"simulate(energy_limit={energy_limit!r}): energy_limit must be > 0 (inf: no check)")
    if not t_end / dt <= 1e15:       # inf (dt 1e-320) raised an OverflowError below
        raise ValueError(f"simulate(dt={dt!r}): t_end/dt = {t_end / dt:.3g} steps; choose a larger dt")
    nsteps = int(round(t_end / dt))
    dt_requested = dt
    if (abs(nsteps * dt - t_end) > 1e-9 * max(1.0, t_end) or (nsteps == 0 and t_end > 0)) and not resume:
        # not a whole number of steps: the next whole number, each step a little shorter than asked
        # (never longer: no less accurate), with a notice; a resumed run keeps its stored dt (_resume)
        nsteps = max(math.ceil(t_end / dt - 1e-9), 1)      # dt ≫ t_end: one step of t_end (was 1/0)
        dt = t_end / nsteps
        warnings.warn(f"simulate: t_end={t_end!r} is not a whole number of steps of dt={dt_requested!r} "
                      f"(t_end/dt = {t_end / dt_requested:.6g}); integrating {nsteps} steps of dt={dt!r} instead "
                      "— give t_end = k·dt to keep dt exactly", StepAdjusted, stacklevel=2)
    x0 = _vec("x0", x0, n, model.coordinates)
    xd0 = _vec("xdot0", xdot0, n, model.coordinates)
    big = np.abs(x0[1:]) > 1e7      # the tally's α = 1e300 stayed frozen under "ok" (α + δ == α)
    if big.any():
        i = int(np.argmax(big)) + 1
        raise ValueError(f"simulate(x0=...): the angle {model.coordinates[i]} = {x0[i]:.6g} rad is so large that a "
                         "step's change of it rounds away (beyond 1e7 rad its spacing is 2e-9); give it modulo 2π")
    if (nu_dot0 is None) == (momentum is None):
        raise ValueError("simulate: give exactly one of nu_dot0= or momentum=")
    given = ("nu_dot0", nu_dot0) if nu_dot0 is not None else ("momentum", momentum)
    if not math.isfinite(_real(*given)):
        raise ValueError(f"simulate({given[0]}={given[1]!r}): {given[0]} must be finite")
    mech.check_configuration("simulate(x0=...)", x0)
    rad0 = np.empty(mech.kernels.NMASS)
    mech.kernels.radii2(np.ascontiguousarray(x0), mech.P, rad0)
    rad0 = np.sqrt(np.maximum(rad0, 0.0))
    if collision_radius is None:
        collision_radius = 1e-3 * float(rad0.min())
    collision_radius = _real("collision_radius", collision_radius)
    if not (collision_radius >= 0 and collision_radius < rad0.min()):
        raise ValueError(f"simulate(collision_radius={collision_radius!r}): must be >= 0 and below the smallest "
                         f"starting distance of a mass from the centre ({rad0.min():.6g})")
    reach0 = _reaches(model)
    gap = rad0 - reach0
    if gap.min() <= collision_radius:
        j = int(np.argmin(gap))
        raise ValueError(f"simulate(x0={x0.tolist()}): {_body_name(model, j, reach0[j])} starts "
                         f"{max(gap[j], 0.0):.3g} from the centre of attraction (collision_radius {collision_radius:.3g}); "
                         "start it farther out")
    definition = {"x0": x0.tolist(), "xdot0": xd0.tolist(), given[0]: float(given[1]), "nu0": nu0,
                  "method": m.name, "dt": dt, "save_every": save_every, "tol": tol, "max_newton": max_newton,
                  "collision_radius": collision_radius, "energy_limit": energy_limit}
    if dt != dt_requested:
        definition["dt_requested"] = dt_requested
    if resume:
        if out is None or not (Path(out).is_file() or Trajectory.parts_dir(out).is_dir()):
            raise ValueError(f"simulate(resume=True): needs an existing out= file (got {out!r})")
        with output_lock(out, "simulate"):
            return _resume(mech, m, Path(out), t_end, definition, force, chunk_steps, progress, raise_on_failure)
    y0 = np.empty(n)
    if nu_dot0 is not None:   # p by eq. (47), in the kernel simulate_ensemble uses (bitwise the same runs)
        p, _ = mech.kernels.reduced_initial(x0, xd0, mech.P, float(nu_dot0), 0.0, True, y0)
    else:
        p, _ = mech.kernels.reduced_initial(x0, xd0, mech.P, 0.0, float(momentum), False, y0)
    p = float(p)
    red = mech.reduce(p)
    nud0 = red.nu_dot(x0, xd0)
    e0 = red.energy(x0, xd0) if math.isfinite(p) else math.nan
    if not (math.isfinite(p) and math.isfinite(nud0) and math.isfinite(e0)):
        raise ValueError(f"simulate({given[0]}={given[1]!r}): the initial state has momentum p={p:.6g}, "
                         f"nu_dot0={nud0:.6g}, energy {e0:.6g} — not finite; give a momentum or rate of the "
                         "size of the orbit's (p ≈ M r² ω)")
    meta = dict(model=model, method=m, dt=dt, p=p, save_every=save_every, nsteps=nsteps, tol=tol,
                max_newton=max_newton, force=force, definition=definition,
                energy_scale=max(abs(e0), abs(mech.potential(np.insert(x0, 1, 0.0)))), start_radius=float(gap.min()))
    if out is None:
        return _start(mech, m, meta, x0, xd0, y0, nu0, nud0, p, dt, nsteps, save_every, force, None, chunk_steps,
                      progress, raise_on_failure)
    with output_lock(out, "simulate"):
        import shutil

        from ..integrity import check_replaceable
        # an explicit out= replaces an earlier run, never another file, nor an unfinished run (resume that)
        check_replaceable("simulate(out=...)", out, {"trajectory"}, "a run")
        if Trajectory.parts_dir(out).is_dir() and any(Trajectory.parts_dir(out).iterdir()):
            raise ValueError(f"simulate(out={str(out)!r}): {Trajectory.parts_dir(out).name}/ holds the chunks of an "
                             "unfinished run; continue it with resume=True (routhlab simulate ... --resume), or delete "
                             "both to start again")
        shutil.rmtree(Trajectory.parts_dir(out), ignore_errors=True)     # a fresh run: no parts of an older one
        return _start(mech, m, meta, x0, xd0, y0, nu0, nud0, p, dt, nsteps, save_every, force, out, chunk_steps,
                      progress, raise_on_failure)


def _start(mech, m, meta, x0, xd0, y0, nu0, nud0, p, dt, nsteps, save_every, force, out, chunk_steps, progress,
           raise_on_failure):
    if m.kind == "reference":
        from .reference import integrate_reference

        traj = integrate_reference(mech, x0, xd0, nu0, nud0, p, dt, nsteps, save_every, force=force,
                                   check=lambda piece: _check_rows(mech, meta, piece),
                                   collision_radius=meta["definition"]["collision_radius"])
        if out is not None:
            try:
                traj.to_netcdf(out)
            except OSError as exc:      # disk full: the run is in memory, nothing on disk
                import dataclasses
                traj = dataclasses.replace(traj, status="write failed", message=(
                    f"{STATUS[6]}: {_write_failure(out, exc, saved=False)}"))
        return traj
    if m.kind == "reduced":
        state = {"x": x0.copy(), "y": y0, "nu": np.array([float(nu0)]), "work": m.initial_work(xd0),
                 "acc": np.zeros(1)}
    else:
        q0 = np.insert(x0, 1, float(nu0))
        qd = np.insert(xd0, 1, nud0)
        state = {"q": q0, "pi": mech.inertia(q0) @ qd, "work": qd.copy(), "acc": np.zeros(1)}
    return _run(mech, m, meta, state, 0, None, 0, out, chunk_steps, progress, raise_on_failure)


def _run(mech, m: Method, meta, state, done: int, previous, parts: int, out, chunk_steps, progress,
         raise_on_failure):
    """Advance from step ``done``; ``previous``: the derived pieces of the rows already saved
    (a resumed run), ``parts``: how many chunk files the run file already has."""
    k = kernels_for(mech, meta["force"])
    n = mech.model.n
    nsteps, save_every, dt = meta["nsteps"], meta["save_every"], meta["dt"]
    adaptive = chunk_steps is None and progress is not None
    if chunk_steps is None:     # chunks also without a file: the checks of the saved rows stop a bad run early
        chunk_steps = max(save_every, (200_000 // save_every) * save_every)
    # with a progress callback, a chunk is at most 1 % of the run and sized to take ~0.5 s (a bar moves
    # at least every second); chunk boundaries do not change the result (the exact state is carried)
    largest = min(chunk_steps, max(save_every, nsteps // 100)) if adaptive else chunk_steps
    chunk_steps = max(save_every, (int(min(chunk_steps, largest)) // save_every) * save_every)
    pieces = [] if previous is None else [previous]
    integrate = m.entry(k, forced=meta["force"] is not None)
    co = m.coefficients
    force = meta["force"]
    frc = force.data(1) if force is not None else Force(n).data(1)
    nx = n if m.kind == "reduced" else n + 1
    xk, yk = ("x", "y") if m.kind == "reduced" else ("q", "pi")
    nu = state.get("nu", np.zeros(1))
    status, fail_step, residual, reason = 0, None, 0.0, ""
    first = previous is None
    fresh_file = previous is None       # a fresh run writes the run file itself after its first chunk
    while done < nsteps or first:
        steps = min(chunk_steps, nsteps - done)
        nrow = steps // save_every + 1
        X, Y, NU, W = np.empty((nrow, nx)), np.empty((nrow, nx)), np.empty(nrow), np.empty(nrow)
        t_chunk = time.perf_counter()
        st, step, res, written = integrate(co, state[xk], state[yk], nu, state["acc"], mech.P, meta["p"], done,
                                             dt, steps, save_every, X, Y, NU, W, meta["tol"], meta["max_newton"],
                                             state["work"], frc)
        if adaptive and steps:
            took = max(time.perf_counter() - t_chunk, 1e-6)
            want = min(largest, 4 * steps, int(steps * 0.5 / took))
            chunk_steps = max(save_every, (want // save_every) * save_every)
        chunk = {xk: X[:written], yk: Y[:written], "work": W[:written]}
        if m.kind == "reduced":
            chunk["nu"] = NU[:written]
        # row j of the chunk is step done + j·save_every (a resumed run may start off the first run's grid)
        chunk["time"] = (done + save_every * np.arange(written)) * dt
        if st == 0 and done + steps == nsteps and steps % save_every:
            # the run's last state is always a row (t_end), also when nsteps is not a multiple of save_every
            chunk = {key: np.concatenate([v, [state[key if key != "work" else "acc"][0]]
                                          if np.ndim(v) == 1 else state[key][None, :]])
                     if key != "time" else np.append(v, nsteps * dt) for key, v in chunk.items()}
        if not first:  # row 0 of a chunk repeats the last saved state
            chunk = {key: v[1:] for key, v in chunk.items()}
        piece = Trajectory.derive(mech, meta, chunk)
        bad = _check_rows(mech, meta, piece)
        if bad is not None:         # a collision or an energy error: keep the rows before it, stop there
            j, status, reason = bad
            piece = _cut(piece, j)
            fail_step = int(round(float(chunk["time"][j]) / dt))
            done = fail_step
            pieces.append(piece)
            break
        pieces.append(piece)
        first = False
        if st != 0:
            status, fail_step, residual = st, done + step, res
            done += step
            break
        done += steps
        if out is not None and done < nsteps:
            ck = {key: np.array(v, copy=True) for key, v in state.items()}
            try:
                if fresh_file:      # the run file exists from the first chunk on
                    _traj(mech, m, meta, pieces, done, ck, status, fail_step, residual,
                          partial=True).write_merged(out, 0)
                    fresh_file = False
                else:
                    _traj(mech, m, meta, [piece], done, ck, status, fail_step, residual,
                          partial=True).write_part(out, parts + 1)
                    parts += 1
            except OSError as exc:  # disk full, a folder made read-only: stop, keep what is on disk and in memory
                status, fail_step = 6, done
                reason = _write_failure(out, exc, saved=not fresh_file)
                break
        if progress is not None:
            progress(done, nsteps)
        if steps == 0:
            break
    if status == 1:
        status, reason = _explain_newton_failure(mech, m, meta, state)
    traj = _traj(mech, m, meta, pieces, done, {key: np.array(v, copy=True) for key, v in state.items()}, status,
                 fail_step, residual, reason=reason)
    if out is not None and status != 6:
        try:
            traj.write_merged(out, parts)
        except OSError as exc:
            reason = _write_failure(out, exc, saved=not fresh_file or parts > 0)
            traj = _traj(mech, m, meta, pieces, done, {key: np.array(v, copy=True) for key, v in state.items()}, 6,
                         done, residual, reason=reason)
    if status != 0 and raise_on_failure:
        raise SimulationError(traj.message, traj)
    return traj


def _write_failure(out, exc: OSError, saved: bool) -> str:
    """Why a run stopped when its file could not be written, and what is left."""
    left = (f"{out} (with {Trajectory.parts_dir(out).name}/) holds every chunk written before; free space and "
            "continue with resume=True (routhlab simulate ... --resume)" if saved else
            f"nothing was written to {out}")
    return (f"cannot write the run file ({type(exc).__name__}: {exc.strerror or exc}); the returned trajectory "
            f"holds everything computed, and {left}")


def _cut(piece: dict, j: int) -> dict:
    """The first j rows of a derived piece."""
    out = {key: (v[:j] if key != "rows" else {r: a[:j] for r, a in v.items()}) for key, v in piece.items()}
    return out


def _check_rows(mech, meta, piece):
    """(row, status, reason) of the first saved row with a mass at the centre (or r ≤ 0: the chart
    ends there), or with an energy balance off by more than energy_limit; None if all are fine."""
    X = piece["x"]
    if not len(X):
        return None
    d = meta.get("definition", {})
    rc = d.get("collision_radius", 0.0)
    bad = np.zeros(len(X), dtype=bool)
    body = {}
    k = mech.kernels
    extent = mech.model.extent
    near = np.nonzero((X[:, 0] <= rc + extent) | ~np.isfinite(X[:, 0]))[0]     # only these can have a mass near 0
    out = np.empty(k.NMASS)
    reach = _reaches(mech.model)
    for i in near:
        if not X[i, 0] > 0:
            bad[i], body[i] = True, ("the reference point", float(X[i, 0]))
            continue
        k.radii2(np.ascontiguousarray(X[i]), mech.P, out)
        dist = np.sqrt(np.maximum(out, 0.0)) - reach     # an extended body: its centre's distance less its reach
        j = int(np.argmin(dist))
        if dist[j] <= rc:
            bad[i], body[i] = True, (_body_name(mech.model, j, reach[j]), float(max(dist[j], 0.0)))
    limit = d.get("energy_limit", math.inf)
    scale = meta.get("energy_scale")
    e_bad = np.zeros(len(X), dtype=bool)
    if math.isfinite(limit) and scale:
        E, W = piece["energy"], piece["work"]
        e0 = meta.setdefault("energy_start", float(E[0] - W[0]))
        err = np.abs(E - W - e0) / scale
        e_bad = ~(err <= limit)
    first_c = int(np.argmax(bad)) if bad.any() else None
    first_e = int(np.argmax(e_bad)) if e_bad.any() else None
    cross = _hinge_crossing(mech, meta, piece)
    if cross is not None and all(f is None or cross[0] <= f for f in (first_c, first_e)):
        return cross
    if first_c is None and first_e is None:
        meta["last_x"] = np.array(X[-1], float)     # the next piece's crossing test starts from it
        return None
    if first_c is not None and (first_e is None or first_c <= first_e):
        who, r = body[first_c]
        what = f"r = {r:.3g} ≤ 0 (the chart's r > 0 ends)" if who == "the reference point" else \
            f"{who} at {r:.3g} from the centre (collision_radius {rc:.3g})"
        cond = _scaled_condition(mech, meta, X[max(first_c - 1, 0)])
        if cond > SINGULAR_CONDITION:   # a solve that left a (nearly) singular chart, not a fall into the centre
            return first_c, 2, (f"the step from a nearly singular metric (Jacobi-scaled condition number {cond:.2g}) "
                                f"ended at {what}: the solve failed there — massless links nearly collinear or a "
                                "similar singular chart; regularise the model (hinge_mass, link_mass) or lock the "
                                "joint (routhlab simulate --lock hinge; Model.locked), or reduce dt")
        return first_c, 4, (f"{what}; the motion passes through or into the centre of attraction, which the "
                            "model cannot continue")
    err = float(np.abs(piece["energy"][first_e] - piece["work"][first_e] - meta["energy_start"]) / scale)
    cond = _scaled_condition(mech, meta, X[max(first_e - 1, 0)])         # at the last good row
    if cond > SINGULAR_CONDITION:          # the energy broke down at a (nearly) singular chart: say that, not "reduce dt"
        return first_e, 2, (f"the metric is nearly singular here (Jacobi-scaled condition number {cond:.2g}) and "
                            f"the energy balance is off by {err:.3g} of the energy scale; "
                            "massless links nearly collinear or a similar singular chart — regularise the model "
                            "(hinge_mass, link_mass) or lock the joint (routhlab simulate --lock hinge; "
                            "Model.locked), or reduce dt")
    near_centre = _near_centre(mech, meta, X[max(first_e - 1, 0)])
    return first_e, 5, (f"|E − E₀ − W| = {err:.3g} of the energy scale "
                        f"{scale:.3g} > energy_limit {limit:g}; the step dt={meta['dt']:g} does not resolve the motion "
                        f"(reduce dt, or use a higher-order method; energy_limit=inf turns the check off){near_centre}")


def _hinge_crossing(mech, meta, piece):
    """(row, 2, reason) where the saved rows step across a hinge's collinear set (the sine of the
    hinge angle changes sign) and the metric is singular *there* (massless links: det h ∝ sin²): the
    reduced equations are singular at the crossing and a scheme that steps across (discrete_routh did,
    status ok, rates 371) follows no motion. The condition number is taken at the crossing itself
    (linear interpolation of the angle between the two rows): a regular hinge — a hinge mass, massive
    links, even one whose metric is badly conditioned there (hinge_mass = 1e-3: 2e3) — crosses freely."""
    model, X = mech.model, piece["x"]
    prev = meta.get("last_x")
    rows = np.vstack([prev[None, :], X]) if prev is not None else X
    if len(rows) < 2 or not model.hinges:
        return None
    names = list(model.coordinates)
    best = None
    for hinge, ang in model.hinges.items():
        c = np.zeros(len(names))
        for k, v in ang.coefficients.items():
            c[names.index(k)] = v
        th = rows @ c + ang.offset
        s = np.sin(th)
        for i in np.nonzero(s[:-1] * s[1:] < 0)[0]:
            if best is not None and i >= best[0]:
                break
            k = np.floor(max(th[i], th[i + 1]) / np.pi)        # the multiple of π between them
            t = float(np.clip((k * np.pi - th[i]) / (th[i + 1] - th[i]), 0.0, 1.0))
            cond = _scaled_condition(mech, meta, rows[i] + t * (rows[i + 1] - rows[i]))
            if cond > SINGULAR_AT_CROSSING:
                best = (int(i), hinge, ang, cond)
                break
    if best is None:
        return None
    i, hinge, ang, cond = best
    what = " + ".join(f"{v:g}·{k}" for k, v in ang.coefficients.items())
    return int(i + 1 - (prev is not None)), 2, (
        f"the run stepped across the collinear set of {hinge!r} (sin({what}) changed sign between two saved "
        f"states), where the metric is singular (Jacobi-scaled condition number {cond:.2g} at the crossing): "
        "massless links there are taut or folded, and the chart's equations follow no motion across it; "
        "regularise the model (hinge_mass, link_mass) or lock the joint (routhlab simulate --lock hinge; "
        "Model.locked)")


#: the condition number at a hinge's collinear crossing above which the metric counts as singular
#: there (massless links: ∞ or rounding-limited ~1e16; a hinge mass of 1e-3 gives 2e3)
SINGULAR_AT_CROSSING = 1e10


#: a failure (Newton, energy) where the unit-diagonal reduced metric has a larger condition number is
#: reported as a singular chart: the physical hinged pair reaches it at |sin(α+β)| ≈ 0.06
SINGULAR_CONDITION = 1e3


def _scaled_condition(mech, meta, x) -> float:
    """The condition number of the reduced metric h(x) scaled to a unit diagonal (D^-½ h D^-½):
    ≈ 1/sin²(α+β) for the massless hinged pair; inf where h is singular or not finite."""
    try:
        G = mech.reduce(meta["p"]).metric(np.asarray(x, float))
        d = 1.0 / np.sqrt(np.abs(np.diag(G)))
        c = float(np.linalg.cond(G * d[:, None] * d[None, :]))
        return c if math.isfinite(c) else math.inf
    except Exception:       # an exactly singular or non-finite metric
        return math.inf


def _explain_newton_failure(mech, m, meta, state):
    """A Newton failure at a nearly singular metric is reported as what it is: the status
    "singular metric" with the metric's (Jacobi-scaled) condition number and the remedy."""
    x = state["x"] if m.kind == "reduced" else np.delete(np.asarray(state["q"], float), 1)
    cond = _scaled_condition(mech, meta, x)
    if cond > SINGULAR_CONDITION:
        return 2, (f"the metric is nearly singular here (Jacobi-scaled condition number {cond:.2g}): massless "
                   "links nearly collinear or a similar singular chart; regularise the model (hinge_mass, "
                   "link_mass) or lock the joint (routhlab simulate --lock hinge; Model.locked), or reduce dt")
    near = _near_centre(mech, meta, x)
    return 1, (f"Newton's iteration did not converge; reduce dt or use a higher-order method{near}" if near else "")


def _reaches(model) -> np.ndarray:
    """How far each point mass's body reaches beyond its centre: half a rod; a lamina's radius of
    gyration (where its expansion stops meaning anything); 0 for a point mass."""
    from ..model.core import _reach
    return np.array([_reach(pm) for pm in model.masses])


def _body_name(model, j: int, reach: float) -> str:
    pm = model.masses[j]
    name = pm.name or f"mass {j}"
    if not reach:
        return name
    from ..model.core import Rod
    return f"the rod of {name} (an end)" if isinstance(pm.shape, Rod) else \
        f"the body {name} (its radius of gyration {reach:.3g})"


def _near_centre(mech, meta, x) -> str:
    """A phrase for a failure close to the centre of attraction ("" when every mass is at more than
    half its starting distance)."""
    out = np.empty(mech.kernels.NMASS)
    mech.kernels.radii2(np.ascontiguousarray(x, dtype=float), mech.P, out)
    reach = _reaches(mech.model)
    gap = np.sqrt(np.maximum(out, 0.0)) - reach
    j = int(np.argmin(gap))
    r_near, r_start = float(max(gap[j], 0.0)), meta.get("start_radius", math.inf)
    if not r_near < 0.5 * r_start:
        return ""
    who = "a mass" if not reach[j] else _body_name(mech.model, j, reach[j])
    return (f" — {who} is at {r_near:.3g} from the centre (it started at {r_start:.3g}): a close approach or a "
            "fall into the centre that the step cannot resolve")


def _traj(mech, m, meta, pieces, done, checkpoint, status, fail_step, residual, partial=False, reason="") -> Trajectory:
    dt = meta["dt"]
    if partial:
        msg = (f"partial: {done} of {meta['nsteps']} steps done (t = {done * dt:.6g}); continue with "
               f"resume=True (routhlab simulate ... --resume)")
        return Trajectory.build(mech, m, meta, pieces, "partial", msg, done, checkpoint)
    if status == 0:
        msg = f"completed {done} steps (t = {done * dt:.6g})"
    elif reason:
        msg = f"{STATUS[status]} at step {fail_step}, t={fail_step * dt:.6g}: {reason}. Everything before is kept ({done} steps)."
    else:
        t = fail_step * dt
        hint = {1: "reduce dt or use a higher-order method",
                2: ("the metric is singular here (massless links collinear): regularise the model "
                    "(hinge_mass, link_mass) or lock the joint (routhlab simulate --lock hinge; Model.locked)"),
                3: "the state became non-finite"}[status]
        msg = (f"{STATUS[status]} at step {fail_step}, t={t:.6g}, |residual|={residual:.1e}; {hint}. "
               f"Everything before is kept ({done} steps).")
    return Trajectory.build(mech, m, meta, pieces, STATUS[status], msg, done, checkpoint)


#: what a resumed run must share with the stored one (t_end may grow)
_DEFINITION = ("x0", "xdot0", "nu_dot0", "momentum", "nu0", "method", "dt", "save_every", "tol", "max_newton",
               "collision_radius", "energy_limit")


def _resume(mech, m, path, t_end, definition, force, chunk_steps, progress, raise_on_failure):
    try:
        prev = load_trajectory(path)
    except Exception as exc:        # not a run file: random bytes, another program's netCDF, a cut file
        raise ValueError(f"simulate(resume=True): cannot read {path} as a routhlab run file "
                         f"({type(exc).__name__}: {exc}); start a new run without --resume") from None
    a = prev.attrs
    if "model_key" not in a or "steps_done" not in a:
        raise ValueError(f"simulate(resume=True): {path} is not a routhlab run file (no run attributes)")
    if a["model_key"] != mech.model.key:
        raise ValueError(f"simulate(resume=True): {path} holds a run of another model (key {a['model_key']})")
    if not prev.checkpoint:
        raise ValueError(f"simulate(resume=True): {path} has no integrator checkpoint (a 'reference' run, or written "
                         "by to_netcdf): it cannot continue; start a new run")
    stored = json.loads(a["definition"]) if "definition" in a else \
        {"method": a["method"], "dt": float(a["dt"]), "save_every": int(a["save_every"]), "tol": float(a["tol"])}
    if "dt_requested" in stored and definition["dt"] == stored["dt_requested"]:
        definition = {**definition, "dt": stored["dt"], "dt_requested": stored["dt_requested"]}   # the dt it used
    nsteps = int(round(t_end / definition["dt"]))
    if abs(nsteps * definition["dt"] - t_end) > 1e-9 * max(1.0, t_end):
        d = definition["dt"]
        raise ValueError(f"simulate(resume=True): the run continues at its own dt={d!r}, and t_end={t_end!r} is not "
                         f"a whole number of those steps (t_end/dt = {t_end / d:.6g}); give t_end = k·dt, e.g. "
                         f"{math.ceil(t_end / d) * d!r}")
    for key in _DEFINITION:
        if key in stored or key in definition:
            if stored.get(key) != definition.get(key):
                raise ValueError(f"simulate(resume=True): {path} was run with {key}={stored.get(key)!r}, this call "
                                 f"gives {key}={definition.get(key)!r}; a resumed run must be the same run (only "
                                 "t_end may grow) — give the stored value or start a new run")
    from .forces import describe
    if a.get("force", "{}") != describe(force):
        raise ValueError(f"simulate(resume=True): {path} was run with force={a.get('force', '{}')}; "
                         f"resume with the same force (got {describe(force)})")
    if prev.status not in ("ok", "partial"):
        raise ValueError(f"simulate(resume=True): the stored run ended with status {prev.status!r}; it cannot continue")
    done = int(a["steps_done"])
    if done > nsteps:
        raise ValueError(f"simulate(resume=True): {path} already holds {done} steps (t = {done * prev.dt:.6g}), beyond "
                         f"this t_end = {nsteps * prev.dt:.6g}; give a t_end at or after the stored end")
    meta = dict(model=mech.model, method=m, dt=prev.dt, p=float(a["p"]), save_every=definition["save_every"],
                last_x=np.array(prev.x[-1], float) if len(prev.x) else None,
                nsteps=nsteps, tol=definition["tol"], max_newton=definition["max_newton"], force=force,
                definition=definition)
    for key in ("energy_scale", "energy_start", "start_radius"):
        if key in a:
            meta[key] = float(a[key])
    state = {k: np.array(v, dtype=float) for k, v in prev.checkpoint.items()}
    state.setdefault("acc", np.zeros(1))
    if done == nsteps:
        return prev
    piece = {"time": prev.time, "x": prev.x, "xdot": prev.xdot, "nu": prev.nu, "nu_dot": prev.nu_dot,
             "energy": prev.energy, "momentum": prev.momentum, "work": prev.work, "force": prev.force,
             "rows": prev.raw_rows()}
    parts_dir = Trajectory.parts_dir(path)
    parts = max([int(p.name.split("-")[1].split(".")[0]) for p in parts_dir.glob("part-*.npz")], default=0) \
        if parts_dir.is_dir() else 0
    parts = max(parts, int(a.get("parts_merged", 0)))
    return _run(mech, m, meta, state, done, piece, parts, path, chunk_steps, progress, raise_on_failure)
