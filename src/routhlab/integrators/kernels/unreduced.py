"""The variational midpoint rule of the unreduced Lagrangian ½ q̇·M q̇ − V in q = (r, ν, attitude,
shape…), with forces: the independent cross-check of the reduced schemes (Marsden & West 2001).

State (q, π = M q̇), unknown w = (q₁ − q₀)/Δt; at the midpoint m = q₀ + ½Δt w:

    G(w) = M(m)w − ½Δt (∂L/∂q(m, w) + Q) − π₀ = 0,   q₁ = q₀ + Δt w,   π₁ = π₀ + Δt (∂L/∂q + Q)

Q acts on the reduced coordinates only (internal torques, thrust along r): ∂L/∂ν = 0 and Q_ν = 0,
so π_ν = p is updated by exactly zero. Newton on the exact Jacobian.
"""

from typing import TYPE_CHECKING

from numba import njit

if TYPE_CHECKING:
    from ...mechanics.kernels.reduced import periodic_reduce
    from ...mechanics.primitives import NQ, XQ, N, metric, metric_d1, metric_d2, potential_d1, potential_d2
    from .forces import FORCED, force_at, member
    from .newton import newton_correction, scaled_max
    from .workspace import D2V, DV_, DVP, FQ, FULL, G_, LQ, LQS, MP, QV0, QVM, QX, RR, SC_, SJ, WX, XR, XW


@njit(cache=True, nogil=True, inline='always')
def unreduced_prepare(co, q, pi, t, P, p, dt, w, frc, k, ws):
    if ws.scal[FULL] != 0.0:     # its Newton is full already: no second try (kernels/driver.py)
        return 1
    xq = ws.vec[XR]
    for i in range(N):
        xq[i] = q[XQ[i]]          # the reduced part of q as stored (for the force)
    periodic_reduce(xq, ws.vec[XW])
    return 0


@njit(cache=True, nogil=True, inline='always')
def unreduced_residual(co, q, pi, t, P, p, dt, w, frc, k, ws):
    M, dM, dV = ws.M[1], ws.dM[1], ws.pvec[1, DVP]
    xw, m, wx, lq, lqs = ws.vec[XW], ws.vec[MP], ws.vec[WX], ws.vec[LQ], ws.vec[LQS]
    c = 0.5 * dt
    for i in range(N):
        wx[i] = w[XQ[i]]
        m[i] = xw[i] + c * wx[i]
    metric(m, P, M)
    metric_d1(m, P, dM)
    potential_d1(m, P, dV)
    if FORCED:
        ws.scal[QV0] = force_at(t + c, ws.vec[XR], c, wx, 0, *member(frc, k, ws))
    Q, G, sc = ws.fvec[FQ], ws.big[G_], ws.big[SC_]
    for i in range(NQ):
        lq[i] = 0.0
        lqs[i] = 0.0
    for kx in range(N):
        s = 0.0
        for i in range(NQ):
            for j in range(NQ):
                s += 0.5 * dM[kx, i, j] * w[i] * w[j]
        lq[XQ[kx]] = s - dV[kx] + Q[kx]
        lqs[XQ[kx]] = abs(s) + abs(dV[kx]) + abs(Q[kx])
    for i in range(NQ):
        s = -c * lq[i] - pi[i]
        sci = abs(pi[i]) + abs(c) * lqs[i]
        for j in range(NQ):
            s += M[i, j] * w[j]
            sci += abs(M[i, j] * w[j])
        G[i] = s
        sc[i] = sci
    return scaled_max(G, sc, NQ)


@njit(cache=True, nogil=True, inline='always')
def unreduced_correct(co, q, pi, t, P, p, dt, w, frc, k, ws):
    M, dM = ws.M[1], ws.dM[1]
    m, H, S, Qx, Qv = ws.vec[MP], ws.mat[D2V], ws.mat[SJ], ws.mat[QX], ws.mat[QVM]
    potential_d2(m, P, H)
    metric_d2(m, P, ws.d2M)
    J = ws.matq[0]
    c = 0.5 * dt
    for a in range(N):
        for b in range(N):
            s2 = -H[a, b]
            for i in range(NQ):
                for j in range(NQ):
                    s2 += 0.5 * ws.d2M[a, b, i, j] * w[i] * w[j]
            S[a, b] = s2
    for i in range(NQ):
        for j in range(NQ):
            J[i, j] = M[i, j]
    for kx in range(N):
        kq = XQ[kx]
        for i in range(NQ):
            cik = 0.0
            for j in range(NQ):
                cik += dM[kx, i, j] * w[j]
            J[i, kq] += c * cik
            J[kq, i] -= c * cik
    for a in range(N):
        for b in range(N):
            J[XQ[a], XQ[b]] -= c * (Qv[a, b] + c * (S[a, b] + Qx[a, b]))
    return newton_correction(J, ws.big[G_], ws.big[DV_], ws.matq[1], ws.vec[RR], w, NQ)


@njit(cache=True, nogil=True, inline='always')
def unreduced_finish(co, q, pi, nu, acc, t, P, p, dt, w, frc, k, ws):
    acc[0] += dt * ws.scal[QV0]
    lq = ws.vec[LQ]
    for i in range(NQ):
        q[i] += dt * w[i]
        pi[i] += dt * lq[i]
    return 0


@njit(cache=True, nogil=True, inline='always')
def unreduced_fast(x, y, nu, acc, t, P, p, dt, tol, maxit, work, frc, k, ws, plain):
    """No straight-line version: the driver runs the page (−1 defers)."""
    return -1, 0, 0.0
