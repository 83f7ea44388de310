"""The variational midpoint rule of the Routhian (Marsden & West 2001, §2.6), with forces.

L_d(x₀, x₁) = Δt R̃((x₀+x₁)/2, (x₁−x₀)/Δt), R̃ = ½ ẋ·h ẋ + pA·ẋ − V_p; forces by the discrete
Lagrange–d'Alembert principle with f⁻ = f⁺ = ½Δt Q(t + Δt/2, m, v). Unknown: v = (x₁ − x₀)/Δt.

    G(v) = h(m)v + pA(m) − ½Δt (R_x(m, v) + Q) − y₀ = 0,   m = x₀ + ½Δt v
    x₁ = x₀ + Δt v,   y₁ = y₀ + Δt (R_x + Q),   ν₁ = ν₀ + Δt ν̇(m, v)

Symmetric, symplectic (unforced), order 2. Newton on the exact Jacobian
h + ½Δt (C − Cᵀ − ∂Q/∂v) − ¼Δt² (∂R_x/∂x + ∂Q/∂x).
"""

from typing import TYPE_CHECKING

from numba import njit

if TYPE_CHECKING:
    from ...mechanics.kernels.linalg import cholesky
    from ...mechanics.kernels.reduced import periodic_reduce, point_terms, rx_jacobian, skew_c
    from ...mechanics.primitives import step_midpoint_s, step_midpoint_fs, N, metric_d2, potential_d2
    from .forces import FORCED, force_at, member
    from .newton import newton_correction, scaled_max
    from .workspace import (AJV, D2V, DV_, FQ, FULL, G_, H_, JM, KC, LUM, MP, NUD0, PT, QV0, QVM, QX, RR, SC_, SJ, XW,
                           geometry)


@njit(cache=True, nogil=True, inline='always')
def midpoint_prepare(co, x, y, t, P, p, dt, v, frc, k, ws):
    if ws.scal[FULL] != 0.0:     # its Newton is full already: no second try (kernels/driver.py)
        return 1
    periodic_reduce(x, ws.vec[XW])
    return 0


@njit(cache=True, nogil=True, inline='always')
def midpoint_residual(co, x, y, t, P, p, dt, v, frc, k, ws):
    c = 0.5 * dt
    xw, m, pt = ws.vec[XW], ws.vec[MP], ws.vec[PT]
    for i in range(N):
        m[i] = xw[i] + c * v[i]
    M, dM, dV, h, dh, A, dA, g = geometry(ws, 1)
    ws.scal[NUD0] = point_terms(m, v, 0, P, p, pt, M, dM, dV, h, dh, A, dA, g)
    if FORCED:
        ws.scal[QV0] = force_at(t + c, x, c, v, 0, *member(frc, k, ws))
    Q, G, sc = ws.fvec[FQ], ws.big[G_], ws.big[SC_]
    for i in range(N):
        G[i] = pt[i] - c * (pt[N + i] + Q[i]) - y[i]
        sc[i] = abs(y[i]) + pt[2 * N + i] + abs(c) * (pt[3 * N + i] + abs(Q[i]))
    return scaled_max(G, sc, N)


@njit(cache=True, nogil=True, inline='always')
def midpoint_correct(co, x, y, t, P, p, dt, v, frc, k, ws):
    M, dM, dV, h, dh, A, dA, g = geometry(ws, 1)
    m = ws.vec[MP]
    S, Kc, J, Qx, Qv = ws.mat[SJ], ws.mat[KC], ws.mat[JM], ws.mat[QX], ws.mat[QVM]
    metric_d2(m, P, ws.d2M)
    potential_d2(m, P, ws.mat[D2V])
    rx_jacobian(M, dM, ws.d2M, ws.mat[D2V], p, v, S, ws.vec[AJV])
    skew_c(p, v, dh, dA, Kc)
    c = 0.5 * dt
    for i in range(N):
        for j in range(N):
            J[i, j] = h[i, j] + c * (Kc[i, j] - Qv[i, j]) - c * c * (S[i, j] + Qx[i, j])
    return newton_correction(J, ws.big[G_], ws.big[DV_], ws.mat[LUM], ws.vec[RR], v, N)


@njit(cache=True, nogil=True, inline='always')
def midpoint_finish(co, x, y, nu, acc, t, P, p, dt, v, frc, k, ws):
    if not cholesky(ws.pmat[1, H_], ws.mat[LUM], 1e-10):     # h at the last midpoint
        return 2
    nu[0] += dt * ws.scal[NUD0]
    acc[0] += dt * ws.scal[QV0]
    pt, Q = ws.vec[PT], ws.fvec[FQ]
    for i in range(N):
        x[i] += dt * v[i]
        y[i] += dt * (pt[N + i] + Q[i])
    return 0


@njit(cache=True, nogil=True, inline='always')
def midpoint_fast(x, y, nu, acc, t, P, p, dt, tol, maxit, work, frc, k, ws, plain):
    """The straight-line version of this page (mechanics/scalarstep.py): unforced (``plain``: also a
    member without force in a forced run), or with the member's force, affine (the driver sends no
    compiled callable here: the generated kernel calls this module's ``force_inline``, which a kernel
    variant does not rebind)."""
    if FORCED and not plain:
        return step_midpoint_fs(x, y, nu, acc, t, P, p, dt, tol, maxit, work, *member(frc, k, ws))
    return step_midpoint_s(x, y, nu, P, p, dt, tol, maxit, work)
