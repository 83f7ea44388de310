"""The model's reduced mechanics in compiled form, generic in the model.

Compiled inside every model's kernel module (mechanics/codegen.py assembles it) from the
generated primitives (mechanics/primitives.py names them): the Routh-reduced quantities h, A,
B, V_p and their derivatives, both equations of motion, the equilibrium systems, the terms of
the reduced Lagrangian at one point that every integrator is built from, and the quantities a
trajectory derives from its saved states.
"""

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit, prange

if TYPE_CHECKING:   # supplied by the generated module
    from ..primitives import (N, NMASS, NQ, PERIODIC, XQ, basic, gnn_d2, metric, metric_d1, midpoint_base_terms,
                              potential, potential_d1, potential_d2, radii2)
    from .linalg import chol_solve, lu_solve




@njit(cache=True, nogil=True)
def reduced_basic(x, P, p, h, A, g):
    """h, A and grad V_p into the given arrays; returns V_p."""
    M = np.empty((NQ, NQ))
    dV = np.empty(N)
    dg = np.empty(N)
    V = basic(x, P, M, dV, dg)
    gnn = M[1, 1]
    for i in range(N):
        qi = XQ[i]
        A[i] = M[qi, 1] / gnn
        g[i] = dV[i] - 0.5 * p * p * dg[i] / (gnn * gnn)
        for j in range(N):
            h[i, j] = M[qi, XQ[j]] - M[qi, 1] * M[XQ[j], 1] / gnn
    return V + 0.5 * p * p / gnn


@njit(cache=True, nogil=True)
def reduced_geometry(x, P, h, dh, A, B):
    """Reduced metric h, its derivatives dh[k] = dh/dx_k, connection A, curvature B."""
    M = np.empty((NQ, NQ))
    dM = np.empty((N, NQ, NQ))
    metric(x, P, M)
    metric_d1(x, P, dM)
    gnn = M[1, 1]
    dA = np.empty((N, N))
    for i in range(N):
        qi = XQ[i]
        A[i] = M[qi, 1] / gnn
        for k in range(N):
            dA[i, k] = dM[k, qi, 1] / gnn - M[qi, 1] * dM[k, 1, 1] / (gnn * gnn)
        for j in range(N):
            qj = XQ[j]
            h[i, j] = M[qi, qj] - M[qi, 1] * M[qj, 1] / gnn
            for k in range(N):
                dh[k, i, j] = (dM[k, qi, qj] - (dM[k, qi, 1] * M[qj, 1] + M[qi, 1] * dM[k, qj, 1]) / gnn
                               + M[qi, 1] * M[qj, 1] * dM[k, 1, 1] / (gnn * gnn))
    for i in range(N):
        for j in range(N):
            B[i, j] = dA[i, j] - dA[j, i]


@njit(cache=True, nogil=True)
def amended_hessian(x, P, p, K):
    """K = Hessian of V_p = V + p^2 / (2 g_nunu)."""
    M = np.empty((NQ, NQ))
    dV = np.empty(N)
    dg = np.empty(N)
    basic(x, P, M, dV, dg)
    gnn = M[1, 1]
    G = np.empty((N, N))
    gnn_d2(x, P, G)
    potential_d2(x, P, K)
    c = 0.5 * p * p
    for i in range(N):
        for j in range(N):
            K[i, j] += c * (2.0 * dg[i] * dg[j] / gnn**3 - G[i, j] / gnn**2)


@njit(cache=True, nogil=True)
def routh_accel(x, P, xdot, p, out, tol):
    """Lagrange-Routh accelerations: h xdd = -hdot xd + 1/2 d_x(xd h xd) - grad V_p - p B xd.
    Returns False when h is singular (relative pivot tolerance tol)."""
    h = np.empty((N, N))
    dh = np.empty((N, N, N))
    A = np.empty(N)
    B = np.empty((N, N))
    reduced_geometry(x, P, h, dh, A, B)
    hh = np.empty((N, N))
    AA = np.empty(N)
    g = np.empty(N)
    reduced_basic(x, P, p, hh, AA, g)
    rhs = np.empty(N)
    for i in range(N):
        s = -g[i]
        for j in range(N):
            s -= p * B[i, j] * xdot[j]
            for k in range(N):
                s += (0.5 * dh[i, j, k] - dh[k, i, j]) * xdot[j] * xdot[k]
        rhs[i] = s
    return chol_solve(h, rhs, out, tol)


@njit(cache=True, nogil=True)
def full_accel(x, P, qdot, out, tol):
    """Euler-Lagrange accelerations of the unreduced system, q = (r, nu, attitude, shape...):
    M qdd = -Mdot qd + 1/2 d_q(qd M qd) - grad V. Returns False when M is singular."""
    return full_accel_q(x, P, qdot, np.zeros(N), out, tol)


@njit(cache=True, nogil=True)
def full_accel_q(x, P, qdot, Q, out, tol):
    """:func:`full_accel` with a generalised force Q on the reduced coordinates (q without ν):
    M qdd = -Mdot qd + 1/2 d_q(qd M qd) - grad V + Q (the reference integrator's right-hand side,
    one call where a Python sum of three took 95 µs)."""
    M = np.empty((NQ, NQ))
    dM = np.empty((N, NQ, NQ))
    metric(x, P, M)
    metric_d1(x, P, dM)
    dV = np.empty(N)
    potential_d1(x, P, dV)
    rhs = np.zeros(NQ)
    for i in range(NQ):
        s = 0.0
        for k in range(N):
            vk = qdot[XQ[k]]
            for j in range(NQ):
                s -= dM[k, i, j] * vk * qdot[j]
        rhs[i] = s
    for k in range(N):
        qk = XQ[k]
        s = 0.0
        for i in range(NQ):
            for j in range(NQ):
                s += dM[k, i, j] * qdot[i] * qdot[j]
        rhs[qk] += 0.5 * s - dV[k] + Q[k]
    return chol_solve(M, rhs, out, tol)


@njit(cache=True, nogil=True)
def radius_system(x, P, w, F, J):
    """Relative equilibria at given radius (paper eqs. 8-10): F = grad V - (w/2) grad g_nunu
    with w = omega^2; J = dF/d(angles, w) (the radius x[0] is held fixed)."""
    M = np.empty((NQ, NQ))
    dV = np.empty(N)
    dg = np.empty(N)
    basic(x, P, M, dV, dg)
    H = np.empty((N, N))
    G = np.empty((N, N))
    potential_d2(x, P, H)
    gnn_d2(x, P, G)
    for i in range(N):
        F[i] = dV[i] - 0.5 * w * dg[i]
        for j in range(1, N):
            J[i, j - 1] = H[i, j] - 0.5 * w * G[i, j]
        J[i, N - 1] = -0.5 * dg[i]
    return M[1, 1]


@njit(cache=True, nogil=True)
def momentum_system(x, P, p, F, J):
    """Relative equilibria at given momentum: F = grad V_p, J = Hessian of V_p."""
    h = np.empty((N, N))
    A = np.empty(N)
    reduced_basic(x, P, p, h, A, F)
    amended_hessian(x, P, p, J)


# ----------------------------------------------------------------------------- integrators
# Status codes shared with routhlab.integrators: 0 ok, 1 Newton did not converge,
# 2 singular metric, 3 non-finite state.


@njit(cache=True, nogil=True, inline='always')
def schur_terms(M, dM, dV, p, h, dh, A, dA, g):
    """From M, its first derivatives and grad V at one point: h, dh[k] = ∂h/∂x_k, A,
    dA[i, k] = ∂A_i/∂x_k and grad V_p (the Schur complement of M in g_νν and its derivatives)."""
    ig = 1.0 / M[1, 1]          # reciprocals: one division instead of ~N³ (2× faster)
    ig2 = ig * ig
    c = 0.5 * p * p
    for i in range(N):
        qi = XQ[i]
        ai = M[qi, 1]
        A[i] = ai * ig
        g[i] = dV[i] - c * dM[i, 1, 1] * ig2
        for k in range(N):
            dA[i, k] = dM[k, qi, 1] * ig - ai * dM[k, 1, 1] * ig2
        for j in range(N):
            qj = XQ[j]
            aj = M[qj, 1]
            h[i, j] = M[qi, qj] - ai * aj * ig
            for k in range(N):
                dh[k, i, j] = (dM[k, qi, qj] - (dM[k, qi, 1] * aj + ai * dM[k, qj, 1]) * ig
                               + ai * aj * dM[k, 1, 1] * ig2)


@njit(cache=True, nogil=True)
def rx_terms(v, p, dh, dA, g, out):
    """R_x(m, v)_k = 1/2 v.dh[k].v + p sum_i dA[i,k] v_i - dVp_k."""
    for k in range(N):
        s = -g[k]
        for i in range(N):
            s += p * dA[i, k] * v[i]
            for j in range(N):
                s += 0.5 * dh[k, i, j] * v[i] * v[j]
        out[k] = s


@njit(cache=True, nogil=True)
def rx_jacobian(M, dM, d2M, d2V, p, v, S, ajv):
    """S = dR_x/dx for velocity v: 1/2 v.(d_jk h).v + p v.(d_jk A) - d_jk V_p."""
    ig = 1.0 / M[1, 1]          # reciprocals instead of ~9N² divisions
    ig2 = ig * ig
    ig3 = ig2 * ig
    c = 0.5 * p * p
    av = 0.0
    for i in range(N):
        av += M[XQ[i], 1] * v[i]
    for k in range(N):
        ajv[k] = 0.0
        for i in range(N):
            ajv[k] += dM[k, XQ[i], 1] * v[i]
    for kk in range(N):
        gk = dM[kk, 1, 1]
        for jj in range(N):
            gj = dM[jj, 1, 1]
            gjk = d2M[jj, kk, 1, 1]
            ajkv = 0.0
            Gjk = 0.0
            for i in range(N):
                ajkv += d2M[jj, kk, XQ[i], 1] * v[i]
                for l in range(N):
                    Gjk += d2M[jj, kk, XQ[i], XQ[l]] * v[i] * v[l]
            hv = (0.5 * Gjk - (ajkv * av + ajv[kk] * ajv[jj]) * ig
                  + (ajv[kk] * av * gj + ajv[jj] * av * gk + 0.5 * av * av * gjk) * ig2 - av * av * gj * gk * ig3)
            Av = ajkv * ig - (ajv[kk] * gj + ajv[jj] * gk + av * gjk) * ig2 + 2.0 * av * gj * gk * ig3
            Kkj = d2V[kk, jj] + c * (2.0 * gk * gj * ig3 - gjk * ig2)
            S[kk, jj] = hv + p * Av - Kkj


@njit(cache=True, nogil=True)
def skew_c(p, v, dh, dA, Kc):
    """Kc = C − Cᵀ, C[a, k] = ∂(h v + pA)_a/∂x_k = p ∂A[a, k] + Σ_j ∂h[k, a, j] v_j (the
    gyroscopic part of both Newton matrices)."""
    for a in range(N):
        for k in range(N):
            cak = p * dA[a, k]
            cka = p * dA[k, a]
            for j in range(N):
                cak += dh[k, a, j] * v[j]
                cka += dh[a, k, j] * v[j]
            Kc[a, k] = cak - cka


@njit(cache=True, nogil=True)
def nu_rate(M, v, p):
    """Reconstruction (p - g_xnu . v) / g_nunu."""
    s = p
    for i in range(N):
        s -= M[XQ[i], 1] * v[i]
    return s / M[1, 1]


@njit(cache=True, nogil=True)
def reduced_initial(x, xd, P, nud, mom, use_nud, y):
    """Initial data of a reduced run: p (from ν̇ by eq. 47 when use_nud, else mom) and
    y = h ẋ + pA into y; returns (p, E₀). One kernel for simulate and simulate_ensemble, so an
    ensemble member is bitwise the single run."""
    M = np.empty((NQ, NQ))
    metric(x, P, M)
    if use_nud:
        p = M[1, 1] * nud
        for i in range(N):
            p += M[1, XQ[i]] * xd[i]
    else:
        p = mom
    h = np.empty((N, N))
    A = np.empty(N)
    g = np.empty(N)
    Vp = reduced_basic(x, P, p, h, A, g)
    e = 0.0
    for i in range(N):
        s = 0.0
        for j in range(N):
            s += h[i, j] * xd[j]
        y[i] = s + p * A[i]
        e += xd[i] * s
    return p, 0.5 * e + Vp


@njit(cache=True, parallel=True)
def ensemble_initial(X0, XD0, PP, nud, mom, use_nud, Y0, ps, E0, rad_min):
    """reduced_initial for every member (prange); rad_min[k] = min squared mass radius."""
    K = X0.shape[0]
    for k in prange(K):
        rad = np.empty(NMASS)
        radii2(X0[k], PP[k], rad)
        r = rad[0]
        for i in range(NMASS):
            r = min(r, rad[i])
        rad_min[k] = r
        p, e = reduced_initial(X0[k], XD0[k], PP[k], nud[k], mom[k], use_nud, Y0[k])
        ps[k] = p
        E0[k] = e


@njit(cache=True, parallel=True)
def ensemble_energy(X, Y, PP, ps, E):
    """E[k] = ½ zᵀh⁻¹z + V_p, z = y − pA, for every member (NaN where h is singular): the
    arithmetic of :func:`derived_rows`, one member per prange iteration."""
    K = X.shape[0]
    for k in prange(K):
        XD = np.empty((1, N))
        NUD = np.empty(1)
        MOM = np.empty(1)
        derived_rows(X[k:k + 1], Y[k:k + 1], PP[k], ps[k], XD, NUD, E[k:k + 1], MOM)


@njit(cache=True, nogil=True, inline='always')
def periodic_reduce(x, out):
    """out = x with every angle in which the model is 2π-periodic brought back to [−2π, 2π]
    when it left it: an evaluation point x + Δx formed from a large angle (a tumbling body,
    α ≈ 555 rad) would carry the rounding of ulp(x) ≈ 1e-13 into every residual. Unchanged
    (bitwise) inside the interval."""
    for i in range(N):
        xi = x[i]
        if PERIODIC[i] and abs(xi) > 2.0 * math.pi:
            xi -= 2.0 * math.pi * np.round(xi / (2.0 * math.pi))
        out[i] = xi


@njit(cache=True, nogil=True, inline='always')
def point_terms(X, V, i, P, p, out, M, dM, dV, h, dh, A, dA, g):
    """The terms of the reduced Lagrangian at one point X with velocity v = V[i·N:(i+1)·N]
    (see :func:`velocity_terms`); fills M, ∂M, ∇V, h, ∂h, A, ∂A, ∇V_p at X. Returns the
    reconstructed rate ν̇ = (p − g_xν·v)/g_νν."""
    midpoint_base_terms(X, P, M, dM, dV)
    schur_terms(M, dM, dV, p, h, dh, A, dA, g)
    return velocity_terms(V, i * N, p, M, dM, dV, h, dh, A, dA, g, out)


@njit(cache=True, nogil=True, inline='always')
def velocity_terms(V, o, p, M, dM, dV, h, dh, A, dA, g, out):
    """From the geometry at one point and the velocity v = V[o:o+N], what every reduced scheme
    builds its residual from: out[:N] = h v + pA (the momentum), out[N:2N] = R_x = ½ v·∂h·v +
    p ∂A·v − ∇V_p, and the sizes of their terms for the residual scale, out[2N:3N] = |pA| +
    Σ_j |h_ij v_j|, out[3N:4N] = |∇V| + |p²∇g_νν/(2g_νν²)| + |p ∂A·v| + ½|v·∂h·v|. Returns ν̇."""
    c = 0.5 * p * p / (M[1, 1] * M[1, 1])
    for k in range(N):
        s1 = 0.0
        s2 = 0.0
        for a in range(N):
            s1 += p * dA[a, k] * V[o + a]
            for b in range(N):
                s2 += 0.5 * dh[k, a, b] * V[o + a] * V[o + b]
        out[N + k] = s1 + s2 - g[k]
        out[3 * N + k] = abs(dV[k]) + abs(c * dM[k, 1, 1]) + abs(s1) + abs(s2)
    for a in range(N):
        s = p * A[a]
        sc = abs(s)
        for b in range(N):
            t = h[a, b] * V[o + b]
            s += t
            sc += abs(t)
        out[a] = s
        out[2 * N + a] = sc
    s = p
    for a in range(N):
        s -= M[XQ[a], 1] * V[o + a]
    return s / M[1, 1]


@njit(cache=True, nogil=True)
def derived_rows(X, Y, P, p, XD, NUD, E, MOM):
    """For saved reduced states (x, y): ẋ = h⁻¹(y − pA), ν̇ by the reconstruction,
    E = ½ ẋ·h ẋ + V_p and the momentum recomputed from them, g_νν ν̇ + g_xν·ẋ (a check of the
    reconstruction, not the parameter p), row by row (NaN only where h is exactly singular)."""
    h = np.empty((N, N))
    A = np.empty(N)
    g = np.empty(N)
    z = np.empty(N)
    w = np.empty(N)
    LU = np.empty((N, N))
    rr = np.empty(N)
    M = np.empty((NQ, NQ))
    for r in range(X.shape[0]):
        Vp = reduced_basic(X[r], P, p, h, A, g)
        for i in range(N):
            z[i] = Y[r, i] - p * A[i]
        if not lu_solve(h, z, w, LU, rr):
            XD[r, :] = np.nan
            NUD[r] = np.nan
            E[r] = np.nan
            MOM[r] = np.nan
            continue
        metric(X[r], P, M)
        e = 0.0
        s = p
        for i in range(N):
            XD[r, i] = w[i]
            e += z[i] * w[i]
            s -= M[XQ[i], 1] * w[i]
        NUD[r] = s / M[1, 1]
        E[r] = 0.5 * e + Vp
        s = M[1, 1] * NUD[r]
        for i in range(N):
            s += M[1, XQ[i]] * w[i]
        MOM[r] = s


@njit(cache=True, nogil=True)
def derived_rows_full(Q, PI, P, XD, NUD, E):
    """For saved unreduced states (q, π = M q̇): ẋ, ν̇ and E = ½ π·q̇ + V, row by row."""
    M = np.empty((NQ, NQ))
    qd = np.empty(NQ)
    LU = np.empty((NQ, NQ))
    rr = np.empty(NQ)
    x = np.empty(N)
    for r in range(Q.shape[0]):
        for i in range(N):
            x[i] = Q[r, XQ[i]]
        metric(x, P, M)
        if not lu_solve(M, PI[r], qd, LU, rr):
            XD[r, :] = np.nan
            NUD[r] = np.nan
            E[r] = np.nan
            continue
        e = 0.0
        for i in range(NQ):
            e += PI[r, i] * qd[i]
        for i in range(N):
            XD[r, i] = qd[XQ[i]]
        NUD[r] = qd[1]
        E[r] = 0.5 * e + potential(x, P)
