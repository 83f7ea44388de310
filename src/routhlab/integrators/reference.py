"""The test oracle: SciPy DOP853 on the unreduced Euler–Lagrange equations at tight tolerance."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from .methods import Reference

__all__ = ["integrate_reference"]


def integrate_reference(mech, x0, xd0, nu0, nud0, p, dt, nsteps, save_every, rtol=1e-13, atol=1e-15):
    """DOP853 on q̈ = f(q, q̇) from (q₀, q̇₀), output at the saved times of the fixed-step grid."""
    from .trajectory import Trajectory

    n = mech.model.n
    q0 = np.insert(np.asarray(x0, float), 1, nu0)
    qd0 = np.insert(np.asarray(xd0, float), 1, nud0)
    k, P = mech.kernels, mech.P
    out = np.empty(n + 1)

    def rhs(t, z):
        q, qd = z[: n + 1], z[n + 1:]
        x = np.ascontiguousarray(np.delete(q, 1))
        if not k.full_accel(x, P, qd, out, mech.singular_tol):
            raise FloatingPointError("singular inertia matrix on the reference path")
        return np.concatenate([qd, out])

    times = np.arange(0, nsteps // save_every + 1) * (save_every * dt)
    scale = np.abs(np.concatenate([q0, qd0])).max()
    status, msg = "ok", ""
    try:
        sol = solve_ivp(rhs, (0.0, times[-1]), np.concatenate([q0, qd0]), method="DOP853", t_eval=times,
                        rtol=rtol, atol=atol * scale)
        Z = sol.y.T
        if not sol.success:
            status, msg = "newton failed", f"DOP853 stopped: {sol.message}"
    except FloatingPointError as exc:
        Z = np.empty((0, 2 * n + 2))
        status, msg = "singular metric", str(exc)
    Q, QD = Z[:, : n + 1], Z[:, n + 1:]
    PI = np.array([mech.inertia(q) @ qd for q, qd in zip(Q, QD)]).reshape(-1, n + 1)
    meta = dict(dt=dt, p=p, save_every=save_every, nsteps=nsteps)
    cat = {"time": times[: len(Q)], "q": Q, "pi": PI}
    return Trajectory.from_states(mech, Reference, meta, cat, status, msg or f"DOP853 rtol={rtol:g}", nsteps, {})
