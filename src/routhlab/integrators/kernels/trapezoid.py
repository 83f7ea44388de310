"""The trapezoidal discrete Routhian: the Lobatto IIIA–IIIB pair of two stages (Störmer–Verlet
for separable systems), with forces. Marsden & West 2001 §2.6.5; Hairer, Lubich & Wanner GNI
§VI.6.3 (eq. 6.13).

L_d(x₀, x₁) = ½Δt [R̃(x₀, v) + R̃(x₁, v)], v = (x₁ − x₀)/Δt; forces with the same rule,
f⁻ = ½Δt Q(t, x₀, v), f⁺ = ½Δt Q(t + Δt, x₁, v). With P(x, v) = h(x)v + pA(x):

    G(v) = ½ (P(x₀, v) + P(x₁, v)) − ½Δt (R_x(x₀, v) + Q₀) − y₀ = 0,   x₁ = x₀ + Δt v
    y₁ = ½ (P(x₀, v) + P(x₁, v)) + ½Δt (R_x(x₁, v) + Q₁),   ν₁ = ν₀ + ½Δt (ν̇(x₀, v) + ν̇(x₁, v))

Symmetric, symplectic (unforced), order 2. Newton on the exact Jacobian, first derivatives
only: ½ (h₀ + h₁ + Δt C₁) − ½Δt (C₀ᵀ + ∂Q₀/∂v), C[a, k] = ∂P_a/∂x_k.
"""

from typing import TYPE_CHECKING

from numba import njit

if TYPE_CHECKING:
    from ...mechanics.kernels.linalg import cholesky
    from ...mechanics.kernels.reduced import periodic_reduce, point_terms, schur_terms, velocity_terms
    from ...mechanics.primitives import N, midpoint_base_terms
    from .forces import FORCED, force_at, member
    from .newton import newton_correction, scaled_max
    from .workspace import DA_, DV_, FQ, FULL, G_, H_, JM, LUM, MP, NUD0, NUD1, PT, PT0, QV0, QVM, RR, SC_, XW, geometry


@njit(cache=True, nogil=True, inline='always')
def trapezoid_prepare(co, x, y, t, P, p, dt, v, frc, k, ws):
    if ws.scal[FULL] != 0.0:     # its Newton is full already: no second try (kernels/driver.py)
        return 1
    M, dM, dV, h, dh, A, dA, g = geometry(ws, 0)
    xw = ws.vec[XW]
    periodic_reduce(x, xw)
    midpoint_base_terms(xw, P, M, dM, dV)
    schur_terms(M, dM, dV, p, h, dh, A, dA, g)
    return 0 if cholesky(h, ws.mat[LUM], 1e-10) else 2


@njit(cache=True, nogil=True, inline='always')
def trapezoid_residual(co, x, y, t, P, p, dt, v, frc, k, ws):
    a, b, xw, m = ws.vec[PT0], ws.vec[PT], ws.vec[XW], ws.vec[MP]
    M, dM, dV, h, dh, A, dA, g = geometry(ws, 0)
    ws.scal[NUD0] = velocity_terms(v, 0, p, M, dM, dV, h, dh, A, dA, g, a)
    if FORCED:
        ws.scal[QV0] = force_at(t, x, 0.0, v, 0, *member(frc, k, ws))
    for i in range(N):
        m[i] = xw[i] + dt * v[i]
    M, dM, dV, h, dh, A, dA, g = geometry(ws, 1)
    ws.scal[NUD1] = point_terms(m, v, 0, P, p, b, M, dM, dV, h, dh, A, dA, g)
    Q, G, sc = ws.fvec[FQ], ws.big[G_], ws.big[SC_]
    for i in range(N):
        G[i] = 0.5 * (a[i] + b[i]) - 0.5 * dt * (a[N + i] + Q[i]) - y[i]
        sc[i] = abs(y[i]) + 0.5 * (a[2 * N + i] + b[2 * N + i]) + 0.5 * abs(dt) * (a[3 * N + i] + abs(Q[i]))
    return scaled_max(G, sc, N)


@njit(cache=True, nogil=True, inline='always')
def trapezoid_correct(co, x, y, t, P, p, dt, v, frc, k, ws):
    h0, dh0, dA0 = ws.pmat[0, H_], ws.dh[0], ws.pmat[0, DA_]
    h1, dh1, dA1 = ws.pmat[1, H_], ws.dh[1], ws.pmat[1, DA_]
    J, Qv = ws.mat[JM], ws.mat[QVM]
    for a in range(N):
        for kk in range(N):
            c1 = p * dA1[a, kk]         # C₁[a, k] = ∂P_a/∂x_k at x₁
            c0 = p * dA0[kk, a]         # C₀[k, a]
            for j in range(N):
                c1 += dh1[kk, a, j] * v[j]
                c0 += dh0[a, kk, j] * v[j]
            J[a, kk] = 0.5 * (h0[a, kk] + h1[a, kk] + dt * c1) - 0.5 * dt * (c0 + Qv[a, kk])
    return newton_correction(J, ws.big[G_], ws.big[DV_], ws.mat[LUM], ws.vec[RR], v, N)


@njit(cache=True, nogil=True, inline='always')
def trapezoid_finish(co, x, y, nu, acc, t, P, p, dt, v, frc, k, ws):
    if not cholesky(ws.pmat[1, H_], ws.mat[LUM], 1e-10):      # h at x₁
        return 2
    q1v = 0.0
    if FORCED:
        q1v = force_at(t + dt, x, dt, v, 0, *member(frc, k, ws))    # Q₁ replaces Q₀ in the force row
    nu[0] += 0.5 * dt * (ws.scal[NUD0] + ws.scal[NUD1])
    acc[0] += 0.5 * dt * (ws.scal[QV0] + q1v)
    a, b, Q = ws.vec[PT0], ws.vec[PT], ws.fvec[FQ]
    for i in range(N):
        y[i] = 0.5 * (a[i] + b[i]) + 0.5 * dt * (b[N + i] + Q[i])
        x[i] += dt * v[i]
    return 0


@njit(cache=True, nogil=True, inline='always')
def trapezoid_fast(x, y, nu, acc, t, P, p, dt, tol, maxit, work, frc, k, ws, plain):
    """No straight-line version: the driver runs the page (−1 defers)."""
    return -1, 0, 0.0
