"""The one simulation driver: initial data, chunked compiled stepping, status, files, resume.

``simulate`` owns stepping, saving and failure handling for every method; methods only declare
their scheme and coefficients (``routhlab.integrators.methods``), and one compiled loop
(``kernels/loop.py``) advances them all. A long run with ``out=`` writes every finished chunk
once (``Trajectory.write_part``) and merges them at the end, so an interrupt (Ctrl-C or kill)
leaves every finished chunk and a checkpoint of the exact integrator state on disk;
``resume=True`` continues from it to a result bitwise identical to an uninterrupted run.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..mechanics.core import mechanics
from ..model.core import Model, ModelError
from .base import STATUS, Method
from .forces import Force, kernels_for
from .methods import get_method
from .trajectory import Trajectory, load_trajectory

__all__ = ["simulate", "SimulationError"]


class SimulationError(RuntimeError):
    """A simulation stopped early (raised only with ``raise_on_failure=True``)."""

    def __init__(self, message, trajectory):
        super().__init__(message)
        self.trajectory = trajectory


def _vec(name, v, n, names):
    a = np.asarray(v, dtype=float).ravel()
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
             progress=None) -> Trajectory:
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

    Returns a :class:`Trajectory`; a failed Newton solve or a singular metric stops the run
    with its status, step, time and residual, keeping everything computed before.
    """
    if not isinstance(model, Model):
        raise ModelError(f"simulate(model=...): expected a routhlab Model (got {type(model).__name__})")
    m = get_method(method)
    force = check_force(force, model)
    mech = mechanics(model)
    n = model.n
    dt = float(dt)
    t_end = float(t_end)
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"simulate(dt={dt!r}): dt must be > 0")
    if not (t_end >= 0 and math.isfinite(t_end)):
        raise ValueError(f"simulate(t_end={t_end!r}): t_end must be >= 0")
    save_every = int(save_every)
    if save_every < 1:
        raise ValueError(f"simulate(save_every={save_every!r}): save_every must be >= 1")
    nsteps = int(round(t_end / dt))
    if abs(nsteps * dt - t_end) > 1e-9 * max(1.0, t_end):
        raise ValueError(f"simulate(t_end={t_end}, dt={dt}): t_end must be a whole number of steps "
                         f"(t_end/dt = {t_end / dt:.6g})")
    if resume:
        if out is None or not (Path(out).is_file() or Trajectory.parts_dir(out).is_dir()):
            raise ValueError(f"simulate(resume=True): needs an existing out= file (got {out!r})")
        return _resume(mech, m, Path(out), nsteps, save_every, tol, max_newton, force, chunk_steps, progress,
                       raise_on_failure)
    x0 = _vec("x0", x0, n, model.coordinates)
    xd0 = _vec("xdot0", xdot0, n, model.coordinates)
    if (nu_dot0 is None) == (momentum is None):
        raise ValueError("simulate: give exactly one of nu_dot0= or momentum=")
    mech.check_configuration("simulate(x0=...)", x0)
    y0 = np.empty(n)
    if nu_dot0 is not None:   # p by eq. (47), in the kernel simulate_ensemble uses (bitwise the same runs)
        p, _ = mech.kernels.reduced_initial(x0, xd0, mech.P, float(nu_dot0), 0.0, True, y0)
    else:
        p, _ = mech.kernels.reduced_initial(x0, xd0, mech.P, 0.0, float(momentum), False, y0)
    p = float(p)
    red = mech.reduce(p)
    nud0 = red.nu_dot(x0, xd0)
    meta = dict(model=model, method=m, dt=dt, p=p, save_every=save_every, nsteps=nsteps, tol=tol,
                max_newton=max_newton, force=force)
    if out is not None:     # a fresh run: no parts of an older one
        import shutil
        shutil.rmtree(Trajectory.parts_dir(out), ignore_errors=True)
    if m.kind == "reference":
        from .reference import integrate_reference

        traj = integrate_reference(mech, x0, xd0, nu0, nud0, p, dt, nsteps, save_every, force=force)
        if out is not None:
            traj.to_netcdf(out)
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
    if chunk_steps is None:
        chunk_steps = nsteps if out is None else max(save_every, (200_000 // save_every) * save_every)
    chunk_steps = max(save_every, (int(chunk_steps) // save_every) * save_every)
    pieces = [] if previous is None else [previous]
    integrate = m.entry(k, forced=meta["force"] is not None)
    co = m.coefficients
    force = meta["force"]
    frc = force.data(1) if force is not None else Force(n).data(1)
    nx = n if m.kind == "reduced" else n + 1
    xk, yk = ("x", "y") if m.kind == "reduced" else ("q", "pi")
    nu = state.get("nu", np.zeros(1))
    status, fail_step, residual = 0, None, 0.0
    first = previous is None
    fresh_file = previous is None       # a fresh run writes the run file itself after its first chunk
    while done < nsteps or first:
        steps = min(chunk_steps, nsteps - done)
        nrow = steps // save_every + 1
        X, Y, NU, W = np.empty((nrow, nx)), np.empty((nrow, nx)), np.empty(nrow), np.empty(nrow)
        st, step, res, written = integrate(co, state[xk], state[yk], nu, state["acc"], mech.P, meta["p"], done,
                                             dt, steps, save_every, X, Y, NU, W, meta["tol"], meta["max_newton"],
                                             state["work"], frc)
        chunk = {xk: X[:written], yk: Y[:written], "work": W[:written]}
        if m.kind == "reduced":
            chunk["nu"] = NU[:written]
        chunk["time"] = (done // save_every + np.arange(written)) * (save_every * dt)
        if not first:  # row 0 of a chunk repeats the last saved state
            chunk = {key: v[1:] for key, v in chunk.items()}
        piece = Trajectory.derive(mech, meta, chunk)
        pieces.append(piece)
        first = False
        if st != 0:
            status, fail_step, residual = st, done + step, res
            done += step
            break
        done += steps
        if out is not None and done < nsteps:
            ck = {key: np.array(v, copy=True) for key, v in state.items()}
            if fresh_file:      # the run file exists from the first chunk on
                fresh_file = False
                _traj(mech, m, meta, pieces, done, ck, status, fail_step, residual, partial=True).write_merged(out, 0)
            else:
                parts += 1
                _traj(mech, m, meta, [piece], done, ck, status, fail_step, residual, partial=True).write_part(out, parts)
        if progress is not None:
            progress(done, nsteps)
        if steps == 0:
            break
    traj = _traj(mech, m, meta, pieces, done, {key: np.array(v, copy=True) for key, v in state.items()}, status,
                 fail_step, residual)
    if out is not None:
        traj.write_merged(out, parts)
    if status != 0 and raise_on_failure:
        raise SimulationError(traj.message, traj)
    return traj


def _traj(mech, m, meta, pieces, done, checkpoint, status, fail_step, residual, partial=False) -> Trajectory:
    dt = meta["dt"]
    if partial:
        msg = (f"partial: {done} of {meta['nsteps']} steps done (t = {done * dt:.6g}); continue with "
               f"resume=True (routhlab simulate ... --resume)")
        return Trajectory.build(mech, m, meta, pieces, "partial", msg, done, checkpoint)
    if status == 0:
        msg = f"completed {done} steps (t = {done * dt:.6g})"
    else:
        t = fail_step * dt
        hint = {1: "reduce dt or use a higher-order method",
                2: "the metric is singular here (massless links collinear): regularise the model "
                   "(hinge_mass, link_mass) or treat the configuration as locked",
                3: "the state became non-finite"}[status]
        msg = (f"{STATUS[status]} at step {fail_step}, t={t:.6g}, |residual|={residual:.1e}; {hint}. "
               f"Everything before is kept ({done} steps).")
    return Trajectory.build(mech, m, meta, pieces, STATUS[status], msg, done, checkpoint)


def _resume(mech, m, path, nsteps, save_every, tol, max_newton, force, chunk_steps, progress, raise_on_failure):
    prev = load_trajectory(path)
    a = prev.attrs
    if a["model_key"] != mech.model.key:
        raise ValueError(f"simulate(resume=True): {path} holds a run of another model (key {a['model_key']})")
    if a["method"] != m.name or float(a["dt"]) != prev.dt or int(a["save_every"]) != save_every:
        raise ValueError(f"simulate(resume=True): {path} was run with method={a['method']}, dt={a['dt']}, "
                         f"save_every={a['save_every']}; resume with the same settings")
    from .forces import describe
    if a.get("force", "{}") != describe(force):
        raise ValueError(f"simulate(resume=True): {path} was run with force={a.get('force', '{}')}; "
                         f"resume with the same force (got {describe(force)})")
    if prev.status not in ("ok", "partial"):
        raise ValueError(f"simulate(resume=True): the stored run ended with status {prev.status!r}; it cannot continue")
    done = int(a["steps_done"])
    meta = dict(model=mech.model, method=m, dt=prev.dt, p=float(a["p"]), save_every=save_every, nsteps=nsteps,
                tol=tol, max_newton=max_newton, force=force)
    state = {k: np.array(v, dtype=float) for k, v in prev.checkpoint.items()}
    state.setdefault("acc", np.zeros(1))
    if done >= nsteps:
        return prev
    piece = {"time": prev.time, "x": prev.x, "xdot": prev.xdot, "nu": prev.nu, "nu_dot": prev.nu_dot,
             "energy": prev.energy, "momentum": prev.momentum, "work": prev.work, "force": prev.force,
             "rows": prev.raw_rows()}
    parts_dir = Trajectory.parts_dir(path)
    parts = max([int(p.name.split("-")[1].split(".")[0]) for p in parts_dir.glob("part-*.npz")], default=0) \
        if parts_dir.is_dir() else 0
    parts = max(parts, int(a.get("parts_merged", 0)))
    return _run(mech, m, meta, state, done, piece, parts, path, chunk_steps, progress, raise_on_failure)
