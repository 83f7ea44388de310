"""Linear stability of an equilibrium of the reduced dynamics, with a verdict and its reason.

The linearisation at x_e is the gyroscopic system h δẍ + pB δẋ + K δx = 0 with K = ∇²V_p
(paper eq. 21). Its spectrum comes from the generalised eigenproblem of the first-order form.
Where h is singular (a singular chart) the pencil is written with the kernel N of h split off —
δx = R a + N b, b without a second derivative — so its infinite eigenvalues are structural zeros
of the leading matrix, not rounding: they are reported as ``inf``, eigenvalues of a singular
pencil (det ≡ 0) as ``nan`` ("undetermined"), and the finite ones are those its regular part defines. The verdict does **not** use the
paper's Proposition 1 ("K has a negative eigenvalue ⇒ unstable"), which is false with
gyroscopic terms (docs/audit.md, the Prop. 1 row).

Verdicts, in the order they are decided:

* ``singular chart`` — h is rank-deficient: the equations are not defined in these coordinates.
* ``unstable`` — an eigenvalue with positive real part.
* ``nonlinearly stable`` — V_p has a strict minimum (Routh / energy–momentum).
* ``stable modulo family`` — V_p has a minimum that is strict transverse to the family of
  equilibria through the point (its kernel is the family tangent).
* ``spectrally stable`` — K indefinite, all eigenvalues on the imaginary axis (gyroscopic
  stabilisation); linear analysis does not decide nonlinear stability.
* ``degenerate`` — zero eigenvalues of K not explained by a family (e.g. a branch point of
  families): the normal-form analysis is needed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

__all__ = ["Stability", "linear_stability", "VERDICTS"]

VERDICTS = ("singular chart", "unstable", "nonlinearly stable", "stable modulo family", "spectrally stable",
            "degenerate")

#: |s| below ZERO_TOL·ω counts as a zero eigenvalue; Re s above UNSTABLE_TOL·ω as unstable.
ZERO_TOL = 1e-6
UNSTABLE_TOL = 1e-8
#: eigenvalues of the Jacobi-scaled K (units of ω²) below this times ω² count as zero.
HESSIAN_ZERO_TOL = 1e-8


@dataclass(frozen=True)
class Stability:
    """The linear spectrum and the stability verdict at one equilibrium.

    spectrum: eigenvalues s of det(s²h + s pB + K) = 0 (complex; ``inf`` for infinite ones where h is
        singular, ``nan`` for undetermined ones of a singular pencil).
    krein: Krein signature of each eigenvalue (+1/−1 for nonzero imaginary ones: the sign of
        the mode energy times the sign of Im s; 0 otherwise).
    hessian_eigenvalues, hessian_eigenvectors: of K (ascending).
    metric_rank: rank of h. verdict: one of :data:`VERDICTS`. reason: why, with the numbers.
    """

    spectrum: np.ndarray
    krein: np.ndarray
    hessian: np.ndarray
    hessian_eigenvalues: np.ndarray
    hessian_eigenvectors: np.ndarray
    metric_rank: int
    verdict: str
    reason: str
    zero_modes: int = 0
    morse_index: int = 0
    details: dict = field(default_factory=dict)


def _fmt(s: complex) -> str:
    return f"{s.real:+.6g}{s.imag:+.6g}i"


def _spectrum(h, G, K, d, lam_scaled, zero_k, w, singular):
    """Eigenvalues s and δx-parts of eigenvectors of s²h + sG + K, sorted.

    In the coordinates of K's Jacobi-scaled eigenvectors, the eigenvalues counted as zero are
    set exactly to zero, so that a kernel of K is exact. A kernel of dimension ≥ 2 (a crossing
    of families) makes s = 0 a defective eigenvalue of high multiplicity whose double-precision
    rounding splits it by ~ε^{1/4}; then the spectrum is computed with 40 digits (mpmath).
    """
    n = K.shape[0]
    _, Q = np.linalg.eigh(K * np.outer(d, d))
    T = d[:, None] * Q
    Kh = np.diag(np.where(zero_k, 0.0, lam_scaled))
    hh = T.T @ h @ T
    Gh = T.T @ G @ T
    I, Z = np.eye(n), np.zeros((n, n))
    if zero_k.sum() >= 2 and not singular:
        import mpmath as mp

        with mp.workdps(40):
            hi = mp.inverse(mp.matrix(hh.tolist()))
            A = mp.zeros(2 * n, 2 * n)
            L1 = -hi * mp.matrix(Kh.tolist())
            L2 = -hi * mp.matrix(Gh.tolist())
            for i in range(n):
                A[i, n + i] = 1
                for j in range(n):
                    A[n + i, j] = L1[i, j]
                    A[n + i, n + j] = L2[i, j]
            ev, ER = mp.eig(A)
            s = np.array([complex(e) for e in ev])
            Vy = np.array([[complex(ER[i, k]) for k in range(2 * n)] for i in range(n)])
    else:
        A = np.block([[Z, I], [-Kh, -Gh]])
        E = np.block([[I, Z], [Z, hh]])
        (al, be), Vz = scipy.linalg.eig(A, E, homogeneous_eigvals=True)
        # rounding leaves the infinite eigenvalues of a singular h near 1/√ε·ω: in a singular
        # chart everything above 1e4·ω is one of them
        inf = np.abs(be) * (1e4 if singular else 1e10) * w <= np.abs(al)
        s = np.where(inf, np.inf + 0j, al / np.where(inf, 1.0, be))
        Vy = Vz[:n]
    # exact zeros for what rounding left of the kernel's eigenvalues
    s = np.where(np.isfinite(s) & (np.abs(s) < 1e-12 * w), 0j, s)
    order = np.lexsort((np.where(np.isfinite(s), s.imag, 0), np.where(np.isfinite(s), s.real, np.inf)))
    return s[order], (T @ Vy)[:, order]


def _singular_spectrum(h, G, K, d, N):
    """Eigenvalues of s²h + sG + K where h N = 0 (N: n×k, the kernel), in Jacobi-scaled coordinates ξ = x/d.

    With ξ = R a + N b (R, N orthonormal, R ⊥ N) the equations are
      s² h_RR a + s (G_RR a + G_RN b) + K_RR a + K_RN b = 0,   s (G_NR a + G_NN b) + K_NR a + K_NN b = 0,
    a first-order pencil in z = (a, b, v = s a) of size 2n − k whose leading matrix has exact zeros
    (h_RN = h_NN = 0 by construction). It has 2n − k eigenvalues; k more (the b-rates that do not exist)
    are appended as inf, so that the spectrum keeps 2n entries. Returns (s, x-parts of eigenvectors)."""
    n = K.shape[0]
    D = np.diag(d)
    hs, Gs, Ks = D @ h @ D, D @ G @ D, D @ K @ D
    hs, Gs, Ks = 0.5 * (hs + hs.T), 0.5 * (Gs - Gs.T), 0.5 * (Ks + Ks.T)   # exact symmetry: G_NN = 0 for k = 1
    k0 = N.shape[1]
    lam, U = np.linalg.eigh(hs)
    if lam[k0 - 1] > 1e-13 * max(abs(lam[-1]), 1e-300):
        # singular to the metric's tolerance but not to rounding: the dropped blocks of h are not negligible
        # against K's, so the structured pencil would not be this one; nothing is determined to any digit
        return np.full(2 * n, np.nan + 0j), np.zeros((n, 2 * n), dtype=complex)
    Ns = U[:, :k0]                                     # h's own (scaled) kernel: |h Ns| at rounding
    # directions in the common kernel of h, G and K make the pencil singular (det ≡ 0): any motion along
    # them solves the linearisation. They are split off first and reported as undetermined (nan, twice each).
    big = max(np.abs(Ks).max(), np.abs(Gs).max(), 1e-300)
    _, sv, Vt = np.linalg.svd(np.vstack([Ks @ Ns, Gs @ Ns]))
    sv = np.concatenate([sv, np.zeros(Ns.shape[1] - len(sv))])
    common = Ns @ Vt[sv <= 1e-9 * big].T
    if common.shape[1]:
        c = common.shape[1]
        Qc, _ = np.linalg.qr(np.hstack([common, np.eye(n)]))
        W = Qc[:, c:n]                                           # orthonormal complement of the common kernel
        rest = Ns @ Vt[sv > 1e-9 * big].T
        s_, V_ = _singular_spectrum(W.T @ hs @ W, W.T @ Gs @ W, W.T @ Ks @ W, np.ones(n - c), W.T @ rest) \
            if rest.shape[1] else _regular(W.T @ hs @ W, W.T @ Gs @ W, W.T @ Ks @ W)
        Vx = D @ np.hstack([W @ V_, common, common])
        return np.concatenate([s_, np.full(2 * c, np.nan + 0j)]), Vx
    k = Ns.shape[1]
    # b is fixed by the N-rows through K_NN (G_NN is skew: 0 for k = 1); where K_NN is within rounding of
    # singular too, the pencil is nearly singular and its eigenvalues are not determined to any digit
    KNN = Ns.T @ Ks @ Ns
    if np.linalg.svd(np.hstack([KNN, Ns.T @ Gs @ Ns]), compute_uv=False).min() <= 1e-8 * big:
        return np.full(2 * n, np.nan + 0j), np.zeros((n, 2 * n), dtype=complex)
    Q, _ = np.linalg.qr(np.hstack([Ns, np.eye(n)]))
    R = Q[:, k:n]
    R = R - Ns @ (Ns.T @ R)
    R, _ = np.linalg.qr(R)
    m = n - k
    hRR = R.T @ hs @ R
    G_ = lambda A, B: A.T @ Gs @ B  # noqa: E731
    K_ = lambda A, B: A.T @ Ks @ B  # noqa: E731
    Z = np.zeros
    E = np.block([[np.eye(m), Z((m, k)), Z((m, m))],
                  [Z((m, m)), G_(R, Ns), hRR],
                  [Z((k, m)), G_(Ns, Ns), Z((k, m))]])
    A = np.block([[Z((m, m)), Z((m, k)), np.eye(m)],
                  [-K_(R, R), -K_(R, Ns), -G_(R, R)],
                  [-K_(Ns, R), -K_(Ns, Ns), -G_(Ns, R)]])
    (al, be), Vz = scipy.linalg.eig(A, E, homogeneous_eigvals=True)
    scale = max(np.abs(A).max(), np.abs(E).max(), 1e-300)
    undetermined = (np.abs(al) <= 1e-10 * scale) & (np.abs(be) <= 1e-10 * scale)
    inf = ~undetermined & (np.abs(be) <= 1e-12 * np.abs(al))
    s = np.where(undetermined, np.nan + 0j, np.where(inf, np.inf + 0j, al / np.where(inf | undetermined, 1.0, be)))
    Vx = D @ (R @ Vz[:m] + Ns @ Vz[m:m + k])
    s = np.concatenate([s, np.full(k, np.inf + 0j)])
    Vx = np.hstack([Vx, np.zeros((n, k))])
    return s, Vx


def _regular(h, G, K):
    """Eigenvalues and eigenvector x-parts of s²h + sG + K with h regular (QZ on the first-order form)."""
    n = K.shape[0]
    I, Z = np.eye(n), np.zeros((n, n))
    (al, be), Vz = scipy.linalg.eig(np.block([[Z, I], [-K, -G]]), np.block([[I, Z], [Z, h]]), homogeneous_eigvals=True)
    inf = np.abs(be) <= 1e-12 * np.abs(al)
    return np.where(inf, np.inf + 0j, al / np.where(inf, 1.0, be)), Vz[:n]


def linear_stability(h: np.ndarray, B: np.ndarray, K: np.ndarray, p: float, omega: float,
                     scale: np.ndarray, tangents=(), branch: bool = False, singular=(),
                     lock_hint: str = "") -> Stability:
    """Spectrum and verdict of h δẍ + pB δẋ + K δx = 0.

    Arguments
    ---------
    h, B, K: reduced metric, curvature and Hessian of V_p at the equilibrium (n×n).
    p, omega: momentum and orbital rate (ω sets the scale of eigenvalue tolerances).
    scale: positive diagonal (the unreduced g_xx diagonal) used to make K's eigenvalues
        comparable with ω² when classifying them as zero.
    tangents: unit tangent vectors of families of equilibria through the point.
    branch: the point is a crossing of families (its zero modes are then not "explained").
    singular: the :class:`~routhlab.mechanics.SingularDirection` list of h (empty when regular).
    lock_hint: which constraint describes the physics at a singular chart.
    """
    n = K.shape[0]
    w = abs(omega) if omega else 1.0
    K = 0.5 * (K + K.T)
    lam, vec = np.linalg.eigh(K)
    d = 1.0 / np.sqrt(np.abs(scale))
    lam_scaled = np.linalg.eigvalsh(K * np.outer(d, d))
    zero_k = np.abs(lam_scaled) <= HESSIAN_ZERO_TOL * w**2
    neg = int(np.sum((lam_scaled < 0) & ~zero_k))
    nzero = int(np.sum(zero_k))
    if singular:
        s, V = _singular_spectrum(h, p * B, K, d, np.array([sd.vector for sd in singular], float).T)
        # a kernel of K of dimension ≥ 2 (x₁, x₃) makes s = 0 defective: rounding splits it by ~1e-7 ω
        s = np.where(np.isfinite(s) & (np.abs(s) < ZERO_TOL * w), 0j, s)
        order = np.lexsort((np.where(np.isfinite(s), s.imag, 0), np.where(np.isfinite(s), s.real, np.inf)))
        s, V = s[order], V[:, order]
    else:
        s, V = _spectrum(h, p * B, K, d, lam_scaled, zero_k, w, False)
    krein = np.zeros(len(s), dtype=int)
    finite = np.isfinite(s)
    for k in range(len(s)):
        if finite[k] and abs(s[k]) > ZERO_TOL * w and abs(s[k].real) <= UNSTABLE_TOL * w * 100:
            v = V[:, k]
            energy = float(np.real(np.conj(v) @ K @ v + abs(s[k]) ** 2 * np.conj(v) @ h @ v))
            krein[k] = int(np.sign(energy) * np.sign(s[k].imag))
    rank = n
    details = {"hessian_scaled_eigenvalues": lam_scaled.tolist()}
    kev = ", ".join(f"{x:.6g}" for x in lam)
    if singular:
        rank = n - len(singular)
        singular_text = "; ".join(d.text for d in singular)
        n_inf = int(np.sum(np.isinf(s.real)))
        n_und = int(np.sum(np.isnan(s.real)))
        fin = s[finite]
        defined = (f"its regular part defines {len(fin)} finite eigenvalue(s) ({', '.join(_fmt(v) for v in fin)})"
                   if len(fin) else "no eigenvalue is finite")
        und = (f", {n_und} undetermined (det(s²h + spB + K) vanishes identically — a motion along the common "
               f"kernel of h, pB and K solves the linearisation whatever its time course — or to within rounding "
               f"next to such a point)") if n_und else ""
        reason = (f"the reduced metric h has rank {rank} of {n} here: the motion {singular_text} carries no kinetic "
                  f"energy (massless links collinear), so the reduced equations and their linearisation are not "
                  f"defined in these coordinates: the pencil s²h + spB + K has {n_inf} infinite eigenvalue(s){und}; "
                  f"{defined}. K has eigenvalues ({kev}).")
        reason += (f" Physically {lock_hint}" if lock_hint else
                   " Regularise the model (hinge or link mass) or lock the joint that carries no kinetic energy.")
        return Stability(s, krein, K, lam, vec, rank, "singular chart", reason, nzero, neg, details)
    fin = s[finite]
    unstable = fin[(fin.real > UNSTABLE_TOL * w) & (np.abs(fin) > ZERO_TOL * w)]
    if unstable.size:
        top = unstable[np.argmax(unstable.real)]
        kind = "a real pair" if abs(top.imag) <= ZERO_TOL * w else "a complex quadruplet"
        reason = (f"the linearisation has {kind} with positive real part: s = {_fmt(top)} "
                  f"(= {top.real / w:.6g} ω); K has eigenvalues ({kev}), Morse index {neg}.")
        return Stability(s, krein, K, lam, vec, rank, "unstable", reason, nzero, neg, details)
    explained = False
    if nzero and not branch and len(tangents) == nzero:
        T = np.array(tangents, dtype=float).reshape(nzero, n)
        explained = bool(np.all(np.abs(K @ T.T) <= 1e-7 * (np.abs(K).max() + 1e-300)))
    if nzero and not explained:
        why = "a branch point where families of equilibria cross" if branch else "not tangent to a family"
        reason = (f"K has {nzero} zero eigenvalue(s) ({why}) and eigenvalues ({kev}); the spectrum has no "
                  f"eigenvalue with positive real part, so linear analysis does not decide stability: use the "
                  f"normal form (routhlab normal-form).")
        return Stability(s, krein, K, lam, vec, rank, "degenerate", reason, nzero, neg, details)
    if neg == 0 and nzero == 0:
        reason = (f"V_p has a strict minimum (K positive definite, eigenvalues {kev}) and h is positive definite: "
                  f"stable by the energy–momentum (Routh) criterion, hence nonlinearly stable.")
        return Stability(s, krein, K, lam, vec, rank, "nonlinearly stable", reason, nzero, neg, details)
    if neg == 0:
        reason = (f"K is positive semi-definite (eigenvalues {kev}) with its kernel tangent to the family of "
                  f"equilibria through this point: V_p has a minimum strict transverse to the family, so nearby "
                  f"motions stay near the family (they may drift along it).")
        return Stability(s, krein, K, lam, vec, rank, "stable modulo family", reason, nzero, neg, details)
    signs = sorted(set(int(k) for k in krein if k))
    krein_txt = "all of one sign" if len(signs) <= 1 else "of both signs: a Krein collision can destabilise it"
    reason = (f"K is indefinite (eigenvalues {kev}, Morse index {neg}) — Proposition 1 of the paper would call "
              f"this unstable — but every eigenvalue of the gyroscopic linearisation lies on the imaginary axis "
              f"(gyroscopic stabilisation; Krein signatures {krein_txt}). Linear analysis does not decide "
              f"nonlinear stability here.")
    return Stability(s, krein, K, lam, vec, rank, "spectrally stable", reason, nzero, neg, details)
