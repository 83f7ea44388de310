"""The paper's discrete Routh scheme (Sanyal, Bloch & McClamroch 2004, eqs. 38–45, 83), with forces.

R_d(x₀, x₁) = Δt [½ v·h(x₀)v + pA(x₀)·v − V_p(x₀)], v = (x₁ − x₀)/Δt: everything at x₀, so the
geometry is evaluated once per step. Forces by the discrete Lagrange–d'Alembert principle with
the same left-point rule, f⁻ = Δt Q(t, x₀, v), f⁺ = 0:

    G(v) = h(x₀)v + pA(x₀) − Δt (R_x(x₀, v) + Q) − y₀ = 0
    x₁ = x₀ + Δt v,   y₁ = h(x₀)v + pA(x₀),   ν₁ = ν₀ + Δt ν̇(x₀, v)

Symplectic (unforced), first order, not symmetric. Newton on the exact Jacobian
h − Δt (Cᵀ + ∂Q/∂v).
"""

from typing import TYPE_CHECKING

from numba import njit

if TYPE_CHECKING:
    from ...mechanics.kernels.linalg import cholesky
    from ...mechanics.kernels.reduced import periodic_reduce, schur_terms, velocity_terms
    from ...mechanics.primitives import step_discrete_routh_s, step_discrete_routh_fs, N, midpoint_base_terms
    from .forces import FORCED, force_at, member
    from .newton import newton_correction, scaled_max
    from .workspace import DA_, DV_, FQ, FULL, G_, H_, JM, LUM, NUD0, PT, QV0, QVM, RR, SC_, XW, geometry


@njit(cache=True, nogil=True, inline='always')
def discrete_routh_prepare(co, x, y, t, P, p, dt, v, frc, k, ws):
    if ws.scal[FULL] != 0.0:     # its Newton is full already: no second try (kernels/driver.py)
        return 1
    M, dM, dV, h, dh, A, dA, g = geometry(ws, 0)
    xw = ws.vec[XW]
    periodic_reduce(x, xw)
    midpoint_base_terms(xw, P, M, dM, dV)
    schur_terms(M, dM, dV, p, h, dh, A, dA, g)
    return 0


@njit(cache=True, nogil=True, inline='always')
def discrete_routh_residual(co, x, y, t, P, p, dt, v, frc, k, ws):
    pt = ws.vec[PT]
    M, dM, dV, h, dh, A, dA, g = geometry(ws, 0)
    ws.scal[NUD0] = velocity_terms(v, 0, p, M, dM, dV, h, dh, A, dA, g, pt)
    if FORCED:
        ws.scal[QV0] = force_at(t, x, 0.0, v, 0, *member(frc, k, ws))
    Q, G, sc = ws.fvec[FQ], ws.big[G_], ws.big[SC_]
    for i in range(N):
        G[i] = pt[i] - dt * (pt[N + i] + Q[i]) - y[i]
        sc[i] = abs(y[i]) + pt[2 * N + i] + abs(dt) * (pt[3 * N + i] + abs(Q[i]))
    return scaled_max(G, sc, N)


@njit(cache=True, nogil=True, inline='always')
def discrete_routh_correct(co, x, y, t, P, p, dt, v, frc, k, ws):
    h, dh, dA = ws.pmat[0, H_], ws.dh[0], ws.pmat[0, DA_]
    J, Qv = ws.mat[JM], ws.mat[QVM]
    for a in range(N):
        for j in range(N):
            c = p * dA[j, a]
            for l in range(N):
                c += dh[a, j, l] * v[l]
            J[a, j] = h[a, j] - dt * (c + Qv[a, j])
    return newton_correction(J, ws.big[G_], ws.big[DV_], ws.mat[LUM], ws.vec[RR], v, N)


@njit(cache=True, nogil=True, inline='always')
def discrete_routh_finish(co, x, y, nu, acc, t, P, p, dt, v, frc, k, ws):
    if not cholesky(ws.pmat[0, H_], ws.mat[LUM], 1e-10):
        return 2
    nu[0] += dt * ws.scal[NUD0]
    acc[0] += dt * ws.scal[QV0]
    pt = ws.vec[PT]
    for i in range(N):
        y[i] = pt[i]
        x[i] += dt * v[i]
    return 0


@njit(cache=True, nogil=True, inline='always')
def discrete_routh_fast(x, y, nu, acc, t, P, p, dt, tol, maxit, work, frc, k, ws, plain):
    """The straight-line version of this page (mechanics/scalarstep.py): unforced (``plain``: also a
    member without force in a forced run), or with the member's force, affine (the driver sends no
    compiled callable here: the generated kernel calls this module's ``force_inline``, which a kernel
    variant does not rebind)."""
    if FORCED and not plain:
        return step_discrete_routh_fs(x, y, nu, acc, t, P, p, dt, tol, maxit, work, *member(frc, k, ws))
    return step_discrete_routh_s(x, y, nu, P, p, dt, tol, maxit, work)
