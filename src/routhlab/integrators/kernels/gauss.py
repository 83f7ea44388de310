"""s-stage Gauss–Legendre variational collocation of the Routhian (order 2s), with forces.

Marsden & West 2001 §2.6.6; Hairer, Lubich & Wanner, GNI §VI.6.3. Unknowns: the stage
velocities V_i (i = 1…s). With X_i = x₀ + Δt Σ_j a_ij V_j, t_i = t + c_i Δt and the forces
Q_i = Q(t_i, X_i, V_i) (discrete Lagrange–d'Alembert with the collocation weights):

    G_i = h(X_i)V_i + pA(X_i) − y₀ − Δt Σ_j a_ij (R_x(X_j, V_j) + Q_j) = 0
    x₁ = x₀ + Δt Σ b_i V_i,   y₁ = y₀ + Δt Σ b_i (R_x,i + Q_i),   ν₁ = ν₀ + Δt Σ b_i ν̇_i

Simplified Newton: one matrix per step, I⊗h + Δt A⊗(C − Cᵀ − ∂Q/∂v) − Δt² A²⊗(S + ∂Q/∂x) at
the predicted mean stage point, block-diagonalised by the eigenvectors of A (Butcher 1976):
⌈s/2⌉ complex N×N blocks h + Δtλ(…) − Δt²λ²(…), inverted once per step in real arithmetic.
Where that does not converge — near a singular chart h changes across the stages by more than its
smallest eigenvalue (massless links nearly collinear: λ_min(h) ≈ 3e-10, Δt|∂h||ẋ| ≈ 4e-10) and
the simplified iteration stops contracting — the step is solved again from its start by full
Newton on the sN×sN stage system with a backtracking line search (the driver's second try;
:func:`gauss_jacobian`).
The start is the previous step's collocation polynomial extrapolated to the new nodes; x, y, ν
are summed with Kahan compensation (their rounding carried in the work vector after the
stages: ν grows without bound, 2π per orbit). Coefficients: ``co`` (base.Coefficients).
"""

from typing import TYPE_CHECKING

from numba import njit

if TYPE_CHECKING:
    from ...mechanics.kernels.linalg import cholesky, complex_inverse
    from ...mechanics.kernels.reduced import periodic_reduce, point_terms, rx_jacobian, schur_terms, skew_c
    from ...mechanics.primitives import SCALAR, N, metric_d2, midpoint_base_terms, point_terms_s, potential_d2
    from .forces import AFFINE, FORCED, force_at, member
    from .newton import newton_correction, scaled_max
    from .workspace import (AJV, BS0, BS1, D2V, DV_, FQ, FRESH, FULL, G_, GZ, KC, LUM, MP, NUDS, PT, QVM, QVS, QX,
                           NV, QS0, RS_, RX_, SC_, SJ, V0_, VM, VN_, VS0, XS0, XW, geometry)


@njit(cache=True, nogil=True, inline='always')
def gauss_prepare(co, x, y, t, P, p, dt, v, frc, k, ws):
    """The simplified-Newton blocks at the predicted mean stage point; the metric test. On the
    driver's second try (ws.scal[FULL]) the start is restored and the matrix is left to
    :func:`gauss_correct` (full Newton)."""
    bw, lam = co.b, co.lam
    s = bw.shape[0]
    M, dM, dV, h, dh, A, dA, g = geometry(ws, 1)
    xw, m, vm, v0 = ws.vec[XW], ws.vec[MP], ws.vec[VM], ws.big[V0_]
    periodic_reduce(x, xw)
    if ws.scal[FULL] != 0.0:
        for q in range(s * N):
            v[q] = v0[q]
        ws.scal[NV] = float(s * N)      # the driver's line search: the unknowns, their step in big[DV_]
        return 0
    for q in range(s * N):
        v0[q] = v[q]
    for a in range(N):
        sv = 0.0
        for i in range(s):
            sv += bw[i] * v[i * N + a]
        vm[a] = sv
        m[a] = xw[a] + 0.5 * dt * sv
    midpoint_base_terms(m, P, M, dM, dV)
    schur_terms(M, dM, dV, p, h, dh, A, dA, g)
    if not cholesky(h, ws.mat[LUM], 1e-10):
        return 2
    S, Kc, Qx, Qv, B0, B1 = ws.mat[SJ], ws.mat[KC], ws.mat[QX], ws.mat[QVM], ws.mat[BS0], ws.mat[BS1]
    metric_d2(m, P, ws.d2M)
    potential_d2(m, P, ws.mat[D2V])
    rx_jacobian(M, dM, ws.d2M, ws.mat[D2V], p, vm, S, ws.vec[AJV])
    skew_c(p, vm, dh, dA, Kc)
    if FORCED:
        force_at(t + 0.5 * dt, x, 0.5 * dt, vm, 0, *member(frc, k, ws))
    BR, BI = ws.blocks[0], ws.blocks[1]
    for q in range(lam.shape[0]):     # the inverse of each block h + dt λK − dt²λ²S
        lr = dt * lam[q, 0]
        li = dt * lam[q, 1]
        l2r = lr * lr - li * li
        l2i = 2.0 * lr * li
        for a in range(N):
            for b in range(N):
                kc = Kc[a, b] - Qv[a, b]
                sb = S[a, b] + Qx[a, b]
                B0[a, b] = h[a, b] + lr * kc - l2r * sb
                B1[a, b] = li * kc - l2i * sb
        if not complex_inverse(B0, B1, q, BR, BI):
            return 1
    return 0


@njit(cache=True, nogil=True, inline='always')
def gauss_forces(co, x, t, dt, v, frc, k, fresh, ws):
    """The stage forces Q_i = Q(t_i, X_i, V_i), added to the stage terms R_x,i (and their sizes
    when ``fresh``), with Q_i·V_i in ws.sv[QVS]. A force of the kinds forces.AFFINE (samples,
    linear feedback: affine in (x, v) at fixed t, constant derivatives) is evaluated at the step's
    first pass and carried exactly after, Q_i = Q_i⁰ + ∂Q/∂x (X_i − X_i⁰) + ∂Q/∂v (V_i − V_i⁰):
    evaluated in every pass, it cost a gauss8 step 1.55× the unforced one, carried 1.41×, and inlined
    into the residual (as a call, the workspace handed on cost ~200 ns a pass) 1.18× (bench/bench_control.py)."""
    a_, c_ = co.a, co.c
    s = a_.shape[0]
    xs, Q, RX, RS, qv = ws.vec[MP], ws.fvec[FQ], ws.stage[RX_], ws.stage[RS_], ws.sv[QVS]
    Q0, X0, V0, Qx, Qv = ws.stage[QS0], ws.stage[XS0], ws.stage[VS0], ws.mat[QX], ws.mat[QVM]
    again = not fresh and (frc.kind[k] & ~AFFINE) == 0
    fm = member(frc, k, ws)
    for i in range(s):
        for a in range(N):      # the stage point with the angles as stored (not reduced), for the force
            acc = 0.0
            for j in range(s):
                acc += a_[i, j] * v[j * N + a]
            xs[a] = x[a] + dt * acc
        if again:
            w = 0.0
            for a in range(N):
                q = Q0[i, a]
                for b in range(N):
                    q += Qx[a, b] * (xs[b] - X0[i, b]) + Qv[a, b] * (v[i * N + b] - V0[i, b])
                Q[a] = q
                w += q * v[i * N + a]
            qv[i] = w
        else:
            qv[i] = force_at(t + c_[i] * dt, xs, 0.0, v, i * N, *fm)
            for a in range(N):
                Q0[i, a] = Q[a]
                X0[i, a] = xs[a]
                V0[i, a] = v[i * N + a]
        for a in range(N):
            RX[i, a] += Q[a]
            if fresh:
                RS[i, a] += abs(Q[a])


@njit(cache=True, nogil=True, inline='always')
def gauss_residual(co, x, y, t, P, p, dt, v, frc, k, ws):
    a_ = co.a
    s = a_.shape[0]
    st, xw, m = ws.vec[PT], ws.vec[XW], ws.vec[MP]
    G, sc, RX, RS = ws.big[G_], ws.big[SC_], ws.stage[RX_], ws.stage[RS_]
    nud, scal = ws.sv[NUDS], ws.scal
    gM, gdM, gdV, gh, gdh, gA, gdA, gg = geometry(ws, 0)     # the generic stage's work arrays (N > 4)
    fresh = scal[FRESH] != 0.0
    for i in range(s):
        for a in range(N):
            acc = 0.0
            for j in range(s):
                acc += a_[i, j] * v[j * N + a]
            m[a] = xw[a] + dt * acc
        if SCALAR:      # the straight-line stage for N ≤ 4 (a constant: the other branch is compiled away)
            nud[i] = point_terms_s(m, v, i, P, p, st)
        else:
            nud[i] = point_terms(m, v, i, P, p, st, gM, gdM, gdV, gh, gdh, gA, gdA, gg)
        for a in range(N):
            G[i * N + a] = st[a] - y[a]
            RX[i, a] = st[N + a]
        if fresh:
            for a in range(N):
                sc[i * N + a] = abs(y[a]) + st[2 * N + a]
                RS[i, a] = st[3 * N + a]
    if FORCED:
        gauss_forces(co, x, t, dt, v, frc, k, fresh, ws)
    for i in range(s):
        for a in range(N):
            acc = 0.0
            for j in range(s):
                acc += a_[i, j] * RX[j, a]
            G[i * N + a] -= dt * acc
    if fresh:     # the scale, from the terms at the start of the step
        scal[FRESH] = 0.0
        for i in range(s):
            for a in range(N):
                sca = 0.0
                for j in range(s):
                    sca += abs(a_[i, j]) * RS[j, a]
                sc[i * N + a] += abs(dt) * sca
    return scaled_max(G, sc, s * N)


@njit(cache=True, nogil=True, _nrt=False)
def gauss_jacobian(co, x, t, P, p, dt, v, frc, k, ws):
    """The full Newton matrix of the stage system at the current stage velocities, into ws.jac[0]:
    J[i, l] = δ_il h_i + Δt a_il (C_i − C_lᵀ − ∂Q_l/∂v) − Δt² Σ_j a_ij a_jl (S_j + ∂Q_j/∂x), C_j =
    ∂(h v + pA)/∂x and S_j = ∂R_x/∂x at stage j (R_x's v-derivative is Cᵀ). Assembled stage by
    stage: each stage's terms enter its row block, its column block and every block through A²."""
    a_, c_ = co.a, co.c
    s = a_.shape[0]
    J = ws.jac[0]
    M, dM, dV, h, dh, A, dA, g = geometry(ws, 1)
    xw, m, vj = ws.vec[XW], ws.vec[MP], ws.vec[VM]
    C, S, Qx, Qv = ws.mat[KC], ws.mat[SJ], ws.mat[QX], ws.mat[QVM]
    for q in range(s * N):
        for r in range(s * N):
            J[q, r] = 0.0
    for j in range(s):
        if FORCED:      # the stage point with the angles as stored, for the force (as gauss_forces)
            for a in range(N):
                acc = 0.0
                for l in range(s):
                    acc += a_[j, l] * v[l * N + a]
                m[a] = x[a] + dt * acc
            force_at(t + c_[j] * dt, m, 0.0, v, j * N, *member(frc, k, ws))
        for a in range(N):
            acc = 0.0
            for l in range(s):
                acc += a_[j, l] * v[l * N + a]
            m[a] = xw[a] + dt * acc
            vj[a] = v[j * N + a]
        midpoint_base_terms(m, P, M, dM, dV)
        schur_terms(M, dM, dV, p, h, dh, A, dA, g)
        metric_d2(m, P, ws.d2M)
        potential_d2(m, P, ws.mat[D2V])
        rx_jacobian(M, dM, ws.d2M, ws.mat[D2V], p, vj, S, ws.vec[AJV])
        for a in range(N):      # C[a, b] = ∂(h v + pA)_a/∂x_b
            for b in range(N):
                cab = p * dA[a, b]
                for e in range(N):
                    cab += dh[b, a, e] * vj[e]
                C[a, b] = cab
        for a in range(N):
            for b in range(N):
                J[j * N + a, j * N + b] += h[a, b]
                sb = S[a, b] + Qx[a, b]
                cv = C[b, a] + Qv[a, b]
                for i in range(s):
                    J[j * N + a, i * N + b] += dt * a_[j, i] * C[a, b]
                    J[i * N + a, j * N + b] -= dt * a_[i, j] * cv
                    for l in range(s):
                        J[i * N + a, l * N + b] -= dt * dt * a_[i, j] * a_[j, l] * sb


@njit(cache=True, nogil=True, inline='always')
def gauss_correct(co, x, y, t, P, p, dt, v, frc, k, ws):
    """δ = Σ_blocks w Re(T[:, k] ⊗ B_k⁻¹ Σ_i T⁻¹[k, i] F_i); on the second try (ws.scal[FULL])
    δ = J⁻¹F with the full matrix at the current iterate."""
    if ws.scal[FULL] != 0.0:
        gauss_jacobian(co, x, t, P, p, dt, v, frc, k, ws)
        return newton_correction(ws.jac[0], ws.big[G_], ws.big[DV_], ws.jac[1], ws.big[VN_], v, co.a.shape[0] * N)
    T, lam = co.t, co.lam
    s = T.shape[2]
    F = ws.big[G_]
    gz = ws.vec[GZ]
    BR, BI = ws.blocks[0], ws.blocks[1]
    for q in range(lam.shape[0]):
        w = lam[q, 2]
        for a in range(N):          # g = Σ_i T⁻¹[k, i] F_i
            gr = 0.0
            gi = 0.0
            for i in range(s):
                gr += T[q, 2, i] * F[i * N + a]
                gi += T[q, 3, i] * F[i * N + a]
            gz[a] = gr
            gz[N + a] = gi
        for a in range(N):          # z = B_k⁻¹ g
            zr = 0.0
            zi = 0.0
            for b in range(N):
                zr += BR[q, a, b] * gz[b] - BI[q, a, b] * gz[N + b]
                zi += BR[q, a, b] * gz[N + b] + BI[q, a, b] * gz[b]
            gz[2 * N + a] = zr
            gz[3 * N + a] = zi
        for i in range(s):          # δ_i += w Re(T[i, k] z)
            tr = T[q, 0, i] * w
            ti = T[q, 1, i] * w
            for a in range(N):
                v[i * N + a] -= tr * gz[2 * N + a] - ti * gz[3 * N + a]
    return True


@njit(cache=True, nogil=True, inline='always')
def gauss_finish(co, x, y, nu, acc, t, P, p, dt, v, frc, k, ws):
    """The compensated update (Kahan; Hairer, McLachlan & Razakarivony 2008) and the next
    start: the stage polynomial extrapolated to the next nodes."""
    bw, e_ = co.b, co.e
    s = bw.shape[0]
    oc = s * N
    RX, Vn = ws.stage[RX_], ws.big[VN_]
    nud, qv = ws.sv[NUDS], ws.sv[QVS]
    snu = 0.0
    sw = 0.0
    for i in range(s):
        snu += bw[i] * nud[i]
        sw += bw[i] * qv[i]
    acc[0] += dt * sw
    d = dt * snu + v[oc + 2 * N]
    t_ = nu[0] + d
    v[oc + 2 * N] = (nu[0] - t_) + d
    nu[0] = t_
    for a in range(N):
        sx = 0.0
        sy = 0.0
        for i in range(s):
            sx += bw[i] * v[i * N + a]
            sy += bw[i] * RX[i, a]
        d = dt * sx + v[oc + a]
        t_ = x[a] + d
        v[oc + a] = (x[a] - t_) + d
        x[a] = t_
        d = dt * sy + v[oc + N + a]
        t_ = y[a] + d
        v[oc + N + a] = (y[a] - t_) + d
        y[a] = t_
    for j in range(s):
        for a in range(N):
            e = 0.0
            for i in range(s):
                e += e_[j, i] * v[i * N + a]
            Vn[j * N + a] = e
    for q in range(s * N):
        v[q] = Vn[q]
    return 0


@njit(cache=True, nogil=True, inline='always')
def gauss_fast(x, y, nu, acc, t, P, p, dt, tol, maxit, work, frc, k, ws, plain):
    """No straight-line version: the driver runs the page (−1 defers)."""
    return -1, 0, 0.0
