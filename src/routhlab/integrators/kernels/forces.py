"""Generalised forces on the reduced coordinates, evaluated inside the schemes (compiled in
each model's module). The data come from ``routhlab.integrators.forces.Force``: per ensemble
member k, open-loop samples (held or linear), linear feedback −K(x − x_ref) − D ẋ, and a
compiled callable, summed.

The callable is the global ``force_callable``: here a placeholder (zero). A run with a user's
callable compiles these kernel files again with ``force_callable`` bound to it (a file of its own
named by the callable's fingerprint, else in the process only: ``mechanics.codegen.kernel_variant``),
so it is a direct, inlinable call — a first-class function argument instead cost ~40 ns on entry
of every function that handed it on (measured: gauss8 twice as slow per orbit)."""

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

if TYPE_CHECKING:
    from ...mechanics.primitives import N
    from .workspace import FQ, FT, FV, FX, QVM, QX

#: Each scheme page and the driver are compiled twice (mechanics/codegen.py): with FORCED False
#: (the unforced kernels: every ``if FORCED:`` block is gone from the bytecode) and with FORCED True
#: (``<scheme>_forced_…``, used by runs with a force). A run-time test instead cost every unforced
#: step: a call that takes the workspace or the force data, written anywhere in a hot function, made
#: it slower even when never taken (gauss8 residual 430 → 750 ns, measured). The name is only a
#: placeholder here.
FORCED = False

HOLD = 1        # piecewise-constant samples
LINEAR = 2      # piecewise-linear samples
FEEDBACK = 4    # −K (x − x_ref) − D ẋ
CALLABLE = 8    # force_callable(t, x, ẋ, out)
#: the kinds whose sum is affine in (x, ẋ) at fixed t, with constant derivatives: the straight-line
#: kernels (mechanics/scalarstep.py) evaluate such a force once per step and carry it exactly
AFFINE = HOLD | LINEAR | FEEDBACK


@njit(cache=True, nogil=True)
def force_callable(t, x, v, out):
    """The placeholder of a user's compiled force (never called: no CALLABLE bit without one)."""
    for i in range(out.shape[0]):
        out[i] = 0.0


@njit(cache=True, nogil=True, _nrt=False)
def force(kind, T, U, K, D, ref, t, x, v, Q, Qx, Qv, tmp):
    """Q(t, x, v) of one member (its arrays: :func:`member`) into Q and its exact derivatives
    ∂Q/∂x, ∂Q/∂v (the callable's are not known: its part enters the residual exactly and the
    Newton matrix not at all)."""
    force_inline(kind, T, U, K, D, ref, t, x, v, Q, Qx, Qv, tmp)


@njit(cache=True, nogil=True, inline='always')
def force_inline(kind, T, U, K, D, ref, t, x, v, Q, Qx, Qv, tmp):
    """:func:`force`, inlined where it is called: in the straight-line forced steps, where the call
    (the member's twelve arrays handed on) cost the discrete Routh step 1.6× its unforced step, and
    inlined 1.2–1.3× (bench/bench_control.py, marginal step costs)."""
    for i in range(N):
        Q[i] = 0.0
        for j in range(N):
            Qx[i, j] = 0.0
            Qv[i, j] = 0.0
    if kind & (HOLD | LINEAR):
        m = T.shape[0]
        if t <= T[0]:
            for i in range(N):
                Q[i] = U[0, i]
        elif t >= T[m - 1]:
            for i in range(N):
                Q[i] = U[m - 1, i]
        else:
            lo = 0
            hi = m - 1
            while hi - lo > 1:          # T[lo] <= t < T[hi]
                mid = (lo + hi) // 2
                if T[mid] <= t:
                    lo = mid
                else:
                    hi = mid
            if kind & HOLD:
                for i in range(N):
                    Q[i] = U[lo, i]
            else:
                w = (t - T[lo]) / (T[hi] - T[lo])
                for i in range(N):
                    Q[i] = (1.0 - w) * U[lo, i] + w * U[hi, i]
    if kind & FEEDBACK:
        for i in range(N):
            s = 0.0
            for j in range(N):
                s += K[i, j] * (x[j] - ref[j]) + D[i, j] * v[j]
                Qx[i, j] = -K[i, j]
                Qv[i, j] = -D[i, j]
            Q[i] -= s
    if kind & CALLABLE:
        force_callable(t, x, v, tmp)
        for i in range(N):
            Q[i] += tmp[i]


@njit(cache=True, nogil=True, inline='always')
def member(frc, k, ws):
    """Member k's force data and the workspace rows :func:`force_at` writes, as plain arrays
    (passed on unpacked: a call that takes the force data or the workspace as a tuple cost
    ~150–250 ns per call site in the hot functions; measured)."""
    return (frc.kind[k], frc.times[k], frc.values[k], frc.gain[k], frc.damping[k], frc.ref[k], ws.fvec[FX],
            ws.fvec[FV], ws.fvec[FQ], ws.mat[QX], ws.mat[QVM], ws.fvec[FT])


@njit(cache=True, nogil=True, _nrt=False)
def force_at(t, x, cv, v, o, kind, T, U, K, D, ref, xf, vf, Q, Qx, Qv, tmp):
    """The force at the point x + cv·v and time t, the velocity v being V[o:o+N], into Q (the row
    FQ of ws.fvec) and Qx, Qv (rows QX, QVM of ws.mat); the unreduced point (angles as stored, not
    reduced modulo 2π), so feedback sees what the trajectory shows. Returns Q·v. The member's
    arrays come from :func:`member`: ``force_at(t, x, cv, v, o, *member(frc, k, ws))``. Without a
    force nothing is written: the force rows of ws were created zero (workspace.workspace)."""
    if kind == 0:
        return 0.0
    for i in range(N):
        xf[i] = x[i] + cv * v[o + i]
        vf[i] = v[o + i]
    force(kind, T, U, K, D, ref, t, xf, vf, Q, Qx, Qv, tmp)
    s = 0.0
    for i in range(N):
        s += Q[i] * v[o + i]
    return s


@njit(cache=True, nogil=True)
def force_rows(frc, k, T, X, XD, out):
    """The force at saved rows (t, x, ẋ), for the run file."""
    Qx = np.empty((N, N))
    Qv = np.empty((N, N))
    tmp = np.empty(N)
    q = np.empty(N)
    kind, times, values = frc.kind[k], frc.times[k], frc.values[k]
    gain, damping, ref = frc.gain[k], frc.damping[k], frc.ref[k]
    for r in range(X.shape[0]):
        force(kind, times, values, gain, damping, ref, T[r], X[r], XD[r], q, Qx, Qv, tmp)
        for i in range(N):
            out[r, i] = q[i]
