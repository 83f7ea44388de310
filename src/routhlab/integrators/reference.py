"""The test oracle: SciPy DOP853 on the unreduced Euler–Lagrange equations at tight tolerance,
with the same generalised force as the variational schemes (the same compiled force kernel)."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from .methods import Reference

__all__ = ["integrate_reference"]


#: the most evaluations of the equations a reference run may take: EVALS_BASE + EVALS_PER_STEP per step of
#: the fixed grid (a smooth run takes ~10–30 per step; near a singular chart DOP853's steps shrink without
#: end — the issue's run at the collinear chart went past 400 s)
EVALS_BASE = 200_000
EVALS_PER_STEP = 2_000


def integrate_reference(mech, x0, xd0, nu0, nud0, p, dt, nsteps, save_every, rtol=1e-13, atol=1e-15, force=None,
                        check=None, collision_radius=None):
    """DOP853 on M q̈ = f(q, q̇) + Q(t, x, ẋ) from (q₀, q̇₀), output at the saved times of the
    fixed-step grid; Q acts on the reduced coordinates (q without ν). The work ∫Q·ẋ dt is
    integrated along as one more state. A DOP853 failure (step size too small) returns status
    ``"reference failed"`` with its message; a singular inertia matrix, ``"singular metric"``; more
    than EVALS_BASE + EVALS_PER_STEP·nsteps evaluations, ``"reference failed"`` saying so. Every
    saved row before a failure is kept. ``check(piece)`` (simulate's checks of the saved rows:
    collision, energy) may stop the run at a row: (row, status code, reason) or None. With
    ``collision_radius``, a mass that comes that close to the centre stops the integration there (a
    terminal event) with status ``"collision"``."""
    from .trajectory import Trajectory

    n = mech.model.n
    q0 = np.insert(np.asarray(x0, float), 1, nu0)
    qd0 = np.insert(np.asarray(xd0, float), 1, nud0)
    k, P = mech.kernels, mech.P
    dz = np.empty(2 * n + 3)            # the derivative, filled in place (copied out: solve_ivp keeps it)
    Q = np.zeros(n)                     # the generalised force (zero without one)
    xq = k.XQ                           # q's entries without ν: the reduced coordinates
    if force is not None:
        from .forces import kernels_for
        frc, kf = force.data(1), kernels_for(mech, force)
        Qrow, XDrow, Trow = np.empty((1, n)), np.empty((1, n)), np.empty(1)
        Q = Qrow[0]                     # a view: force_rows fills it

    budget = EVALS_BASE + EVALS_PER_STEP * max(int(nsteps), 1)
    seen = {"evals": 0, "singular": None, "over": False}

    class _Stop(Exception):
        pass

    def rhs(t, z):
        # M q̈ = f + Q in one compiled call (full_accel_q). A failure is a NaN derivative, not an exception:
        # DOP853 rejects the step, shrinks it to nothing and stops, returning every saved row it had reached
        seen["evals"] += 1
        if seen["evals"] > budget:
            seen["over"] = True
            if seen["evals"] > budget + 10_000:     # DOP853 did not stop on NaN derivatives: stop it
                raise _Stop
            return np.full_like(z, np.nan)
        qd = z[n + 1: 2 * n + 2]
        x = z[xq]
        if force is not None:
            Trow[0] = t
            XDrow[0] = qd[xq]
            kf.force_rows(frc, 0, Trow, x[None, :], XDrow, Qrow)
        if not k.full_accel_q(x, P, qd, Q, dz[n + 1: 2 * n + 2], mech.singular_tol):
            seen["singular"] = t if seen["singular"] is None else seen["singular"]
            return np.full_like(z, np.nan)
        dz[: n + 1] = qd
        dz[-1] = Q @ XDrow[0] if force is not None else 0.0
        return dz.copy()

    times = np.arange(0, nsteps // save_every + 1) * (save_every * dt)
    z0 = np.concatenate([q0, qd0, [0.0]])
    scale = np.abs(z0).max()
    status, msg = "ok", ""
    events = None
    if collision_radius is not None:
        from .simulate import _body_name, _reaches
        reach = _reaches(mech.model)
        r2 = np.empty(k.NMASS)

        def close(t, z):            # the smallest distance of a mass (its reach for a body) from the centre
            x = np.ascontiguousarray(np.delete(z[: n + 1], 1))
            if not x[0] > 0:
                return -1.0
            k.radii2(x, P, r2)
            return float(np.min(np.sqrt(np.maximum(r2, 0.0)) - reach)) - collision_radius
        close.terminal = True
        close.direction = -1
        events = [close]
    if not np.all(np.isfinite(rhs(0.0, z0))):
        # a singular start: DOP853 would choose a NaN first step and never stop (measured: > 170 s)
        Z = z0[None, :]
        sol = None
    else:
        try:
            sol = solve_ivp(rhs, (0.0, times[-1]), z0, method="DOP853", t_eval=times, rtol=rtol,
                            atol=atol * scale, events=events)
            Z = sol.y.T
        except _Stop:
            sol, Z = None, z0[None, :]
    if sol is None:
        status, msg = ("singular metric", "singular inertia matrix at the start of the reference path") \
            if not seen["over"] else ("reference failed", f"more than {budget} evaluations of the equations; "
                                      "DOP853 made no progress — use a variational method")
    elif sol.status == 1 and events is not None and len(sol.t_events[0]):
        tc = float(sol.t_events[0][0])
        xc = np.ascontiguousarray(np.delete(sol.y_events[0][0][: n + 1], 1))
        k.radii2(xc, P, r2)
        j = int(np.argmin(np.sqrt(np.maximum(r2, 0.0)) - reach))
        status, msg = "collision", (f"{_body_name(mech.model, j, reach[j])} reached {collision_radius:.3g} of the "
                                    f"centre (collision_radius) at t={tc:.6g}; the motion passes through or into the "
                                    "centre of attraction, which the model cannot continue")
    elif not sol.success or len(Z) < len(times):
        if seen["over"]:
            status, msg = "reference failed", (
                f"more than {budget} evaluations of the equations (DOP853 at rtol={rtol:g} needs ever smaller "
                "steps here, as near a singular chart): stopped instead of running for hours — use a variational "
                "method, or lock the joint (routhlab simulate --lock hinge; Model.locked)")
        elif seen["singular"] is not None:
            status, msg = "singular metric", (f"singular inertia matrix on the reference path near t="
                                              f"{seen['singular']:.6g}")
        else:
            status, msg = "reference failed", f"DOP853 stopped: {sol.message}"
    Q, QD = Z[:, : n + 1], Z[:, n + 1: 2 * n + 2]
    PI = np.array([mech.inertia(q) @ qd for q, qd in zip(Q, QD)]).reshape(-1, n + 1)
    meta = dict(dt=dt, p=p, save_every=save_every, nsteps=nsteps, force=force)
    cat = {"time": times[: len(Q)], "q": Q, "pi": PI, "work": Z[:, -1]}
    if check is not None and len(Q):
        piece = Trajectory.derive(mech, meta, cat)
        bad = check(piece)
        if bad is not None:         # a collision or an energy error at row j: the rows before it, and why
            from .base import STATUS
            j, code, why = bad
            cat = {key: v[:j] for key, v in cat.items()}
            Q = Q[:j]
            status, msg = STATUS[code], why
    done = nsteps if status == "ok" else max(len(Q) - 1, 0) * save_every      # the last saved row's step
    if status != "ok":
        msg = f"{msg} (at t={done * dt:.6g}, after {done} of {nsteps} steps' worth; every row before is kept)"
    return Trajectory.from_states(mech, Reference, meta, cat, status, msg or f"DOP853 rtol={rtol:g}", done, {})
