"""The test oracle: SciPy DOP853 on the unreduced Euler–Lagrange equations at tight tolerance,
with the same generalised force as the variational schemes (the same compiled force kernel)."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from .methods import Reference

__all__ = ["integrate_reference"]


def integrate_reference(mech, x0, xd0, nu0, nud0, p, dt, nsteps, save_every, rtol=1e-13, atol=1e-15, force=None):
    """DOP853 on M q̈ = f(q, q̇) + Q(t, x, ẋ) from (q₀, q̇₀), output at the saved times of the
    fixed-step grid; Q acts on the reduced coordinates (q without ν). The work ∫Q·ẋ dt is
    integrated along as one more state. A DOP853 failure (step size too small) returns status
    ``"reference failed"`` with its message; a singular inertia matrix, ``"singular metric"``."""
    from .trajectory import Trajectory

    n = mech.model.n
    q0 = np.insert(np.asarray(x0, float), 1, nu0)
    qd0 = np.insert(np.asarray(xd0, float), 1, nud0)
    k, P = mech.kernels, mech.P
    out = np.empty(n + 1)
    xq = np.array([0] + list(range(2, n + 1)))
    if force is not None:
        from .forces import kernels_for
        frc, kf = force.data(1), kernels_for(mech, force)
        Qrow, XDrow, Trow = np.empty((1, n)), np.empty((1, n)), np.empty(1)

    def rhs(t, z):
        q, qd = z[: n + 1], z[n + 1: 2 * n + 2]
        x = np.ascontiguousarray(np.delete(q, 1))
        if not k.full_accel(x, P, qd, out, mech.singular_tol):
            raise FloatingPointError("singular inertia matrix on the reference path")
        acc = out.copy()
        w = 0.0
        if force is not None:
            Trow[0] = t
            XDrow[0] = qd[xq]
            kf.force_rows(frc, 0, Trow, x[None, :], XDrow, Qrow)
            # M q̈ = … + Q on the reduced rows: q̈ += M⁻¹ Q
            Qq = np.zeros(n + 1)
            Qq[xq] = Qrow[0]
            acc += np.linalg.solve(mech.inertia(q), Qq)
            w = float(Qrow[0] @ qd[xq])
        return np.concatenate([qd, acc, [w]])

    times = np.arange(0, nsteps // save_every + 1) * (save_every * dt)
    z0 = np.concatenate([q0, qd0, [0.0]])
    scale = np.abs(z0).max()
    status, msg = "ok", ""
    try:
        sol = solve_ivp(rhs, (0.0, times[-1]), z0, method="DOP853", t_eval=times, rtol=rtol, atol=atol * scale)
        Z = sol.y.T
        if not sol.success:
            status, msg = "reference failed", f"DOP853 stopped: {sol.message}"
    except FloatingPointError as exc:
        Z = np.empty((0, 2 * n + 3))
        status, msg = "singular metric", str(exc)
    Q, QD = Z[:, : n + 1], Z[:, n + 1: 2 * n + 2]
    PI = np.array([mech.inertia(q) @ qd for q, qd in zip(Q, QD)]).reshape(-1, n + 1)
    meta = dict(dt=dt, p=p, save_every=save_every, nsteps=nsteps, force=force)
    cat = {"time": times[: len(Q)], "q": Q, "pi": PI, "work": Z[:, -1]}
    done = nsteps if status == "ok" else max(len(Q) - 1, 0) * save_every      # the last saved row's step
    if status != "ok":
        msg = f"{msg} (at t={done * dt:.6g}, after {done} of {nsteps} steps' worth; every row before is kept)"
    return Trajectory.from_states(mech, Reference, meta, cat, status, msg or f"DOP853 rtol={rtol:g}", done, {})
