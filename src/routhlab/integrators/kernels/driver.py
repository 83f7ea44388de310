"""The Newton driver and the advance loop, for single runs and ensembles — one source for every
scheme (compiled in each model's module).

# routhlab: instantiated per scheme
mechanics/codegen.py compiles this file once per scheme page: every ``SCHEME`` in it becomes the
page's name (``midpoint``, ``gauss``…; a page is a kernel file that defines ``<name>_prepare``,
``<name>_residual``, ``<name>_correct``, ``<name>_finish`` and ``<name>_fast``). So each scheme
gets its own ``advance_<name>`` (a single run: called from Python with a workspace, by
``Method.entry``) and ``ensemble_<name>`` with its functions called directly: no run-time
dispatch, and a model compiles only the schemes it runs (a cached module holds all). Each is
instantiated twice: unforced, and with the force hooks of the pages (``FORCED`` True:
``advance_<name>_forced``; kernels/forces.py says why the flag is fixed at compile time).

Two layers only (the loop and Newton), on purpose: Numba links every callee's code into each
caller's module and optimises and emits it again, so a thin compiled wrapper costs as much
compilation as what it wraps. A ``step_<name>`` (Newton + finish) and an ``integrate_<name>``
(the workspace + the loop) cost 2.7 s and 4 s of the 27 s that gauss8's first run of the hinged
pair compiled (session 14, measured); the loop calls Newton and ``finish`` itself, and Python
allocates the workspace.

A scheme page supplies ``prepare`` (what is fixed during the step: a geometry, a factored
simplified-Newton matrix; returns a status), ``residual`` (fills ws.big[G_] and ws.big[SC_],
returns the scaled residual), ``correct`` (one Newton correction of the unknowns; False if its
matrix is singular), ``finish`` (the update of the state; returns a status) and ``fast`` (the
straight-line generated step for N ≤ 4, unforced or forced, or −1: none). Compositions
are sub-steps γ_c·Δt of the base scheme. Status codes (routhlab.integrators.base.STATUS): 0 ok,
1 Newton did not converge, 2 singular metric, 3 non-finite state.
"""

from typing import TYPE_CHECKING

import numpy as np
from numba import njit, prange

if TYPE_CHECKING:   # the template is read against the midpoint page
    from ...mechanics.primitives import SCALAR
    from .midpoint import midpoint_correct as SCHEME_correct
    from .midpoint import midpoint_fast as SCHEME_fast
    from .midpoint import midpoint_finish as SCHEME_finish
    from .midpoint import midpoint_prepare as SCHEME_prepare
    from .midpoint import midpoint_residual as SCHEME_residual
    from .forces import AFFINE, FORCED
    from .newton import converged
    from .workspace import DV_, FRESH, FULL, NV, workspace


@njit(cache=True, nogil=True, _nrt=False)
def newton_SCHEME(co, x, y, t, P, p, dt, tol, maxit, v, frc, k, ws):
    """Solve the scheme's discrete Euler–Lagrange equations for its unknowns v (updated in
    place; on entry the start). Returns (status, iterations, residual): status 0 converged,
    1 no convergence in maxit iterations (or a singular Newton matrix), 2 singular metric,
    3 non-finite residual. On success ws holds the terms at the solution (for ``finish``).

    A page whose iteration is not full Newton (the collocation pages' simplified Newton) gets a
    second try when the first does not converge: ``prepare`` is called again with ws.scal[FULL]
    set and, if it returns 0, the iteration restarts from the start with the page's full Newton
    (iterations counted together). A page that has no second method returns non-zero there. The
    second try backtracks: a correction that does not lower the residual (or makes it NaN) is
    halved, up to 10 times (its prepare puts the number of unknowns in ws.scal[NV], its correct
    the step in ws.big[DV_]); undamped, full Newton oscillated at 1e-5 on 15 of 1000 hinge-mass
    ensemble members where the damped iteration converges in 8 (gauss16, 10 steps per orbit)."""
    total = 0
    res = np.inf
    fail = 1
    for attempt in range(2):
        ws.scal[FRESH] = 1.0
        ws.scal[FULL] = float(attempt)
        st = SCHEME_prepare(co, x, y, t, P, p, dt, v, frc, k, ws)
        if st == 1 and attempt == 0:    # a singular simplified matrix: the second try
            continue
        if st != 0:
            if attempt == 0:
                return st, 0, np.inf
            return fail, total, res     # no second method: the first try's outcome
        prev = np.inf
        fail = 1
        lam = 1.0
        dv = ws.big[DV_]
        for it in range(maxit):
            res = SCHEME_residual(co, x, y, t, P, p, dt, v, frc, k, ws)
            total += 1
            if attempt == 1 and it > 0 and lam > 1e-3 and (res != res or (res >= prev and
                                                             not converged(res, prev, tol))):
                lam *= 0.5              # back to v_prev − lam·δ (v is at v_prev − 2·lam·δ)
                for q in range(int(ws.scal[NV])):
                    v[q] += lam * dv[q]
                continue
            if not np.isfinite(res):
                fail = 3
                break
            if converged(res, prev, tol):
                ws.scal[FULL] = 0.0
                return 0, total - 1, res
            prev = res
            lam = 1.0
            if not SCHEME_correct(co, x, y, t, P, p, dt, v, frc, k, ws):
                break
    ws.scal[FULL] = 0.0
    return fail, total, res


@njit(cache=True, nogil=True, _nrt=False)
def advance_SCHEME(co, x, y, nu, acc, P, p, n0, dt, nsteps, save_every, X, Y, NU, W, tol, maxit, work, frc, k, ws):
    """nsteps steps from step number n0 (time n0·Δt), saving every save_every steps into X, Y,
    NU, W (row 0: the initial state). Returns (status, steps done, residual, rows written); on
    failure the state and the rows before the failing step are kept. With N ≤ 4, a step is first
    tried by the straight-line kernel (``SCHEME_fast``: unforced, or with the member's force when
    it is affine (forces.AFFINE: no compiled callable); −1: none, or a small pivot in its unpivoted
    elimination) — called here, in the loop: through a step function's entry (a dozen work arrays
    handed on) the same kernel cost 560 ns instead of 156 (measured); otherwise Newton on the page,
    then its ``finish`` (the state is updated only on success). ``k`` is the member of ``frc``
    (0 for a single run), ``ws`` a workspace (``workspace(stages)``)."""
    plain = not FORCED or frc.kind[k] == 0      # a member without force: as an unforced run
    fast = SCALAR and (plain or (frc.kind[k] & ~AFFINE) == 0)     # a compiled callable: the page (forces.py)
    gammas = co.gammas
    for a in range(x.shape[0]):
        X[0, a] = x[a]
        Y[0, a] = y[a]
    NU[0] = nu[0]
    W[0] = acc[0]
    row = 1
    left = save_every          # a countdown, not (n + 1) % save_every: an integer division per step
    for n in range(nsteps):
        t = (n0 + n) * dt
        for c in range(gammas.shape[0]):
            h = gammas[c] * dt
            st = -1
            if fast:
                st, it, res = SCHEME_fast(x, y, nu, acc, t, P, p, h, tol, maxit, work, frc, k, ws, plain)
            if st < 0:
                st, it, res = newton_SCHEME(co, x, y, t, P, p, h, tol, maxit, work, frc, k, ws)
                if st == 0:
                    st = SCHEME_finish(co, x, y, nu, acc, t, P, p, h, work, frc, k, ws)
            if st != 0:
                return st, n, res, row
            t += h
        left -= 1
        if left == 0:
            left = save_every
            for a in range(x.shape[0]):
                X[row, a] = x[a]
                Y[row, a] = y[a]
            NU[row] = nu[0]
            W[row] = acc[0]
            row += 1
    return 0, nsteps, 0.0, row


@njit(cache=True, parallel=True)
def ensemble_SCHEME(co, X, Y, NU, ACC, PP, ps, dt, nsteps, tol, maxit, WK, frc, status, fail_step):
    """K independent runs in parallel (numba prange), each by :func:`advance_SCHEME` exactly as
    a single run: row k of X, Y, NU (K, 1), ACC (K, 1), WK holds member k's state (updated in
    place), PP[k] its parameters (read-only, as a single run's), ps[k] its momentum, member k of
    frc its force; status[k] and fail_step[k] report how each one ended. The arguments of
    advance_SCHEME have the single run's types exactly (one compilation serves both)."""
    K = X.shape[0]
    nx = X.shape[1]
    for j in prange(K):
        k = np.int64(j)
        ws = workspace(co.b.shape[0])
        Xs = np.empty((1, nx))
        Ys = np.empty((1, nx))
        NUs = np.empty(1)
        Ws = np.empty(1)
        st, n, res, row = advance_SCHEME(co, X[k], Y[k], NU[k], ACC[k], PP[k], ps[k], np.int64(0), dt, nsteps,
                                         nsteps + 1, Xs, Ys, NUs, Ws, tol, maxit, WK[k], frc, k, ws)
        status[k] = st
        fail_step[k] = n
