"""Small dense linear algebra for the compiled kernels: one LU, one Cholesky, one complex inverse.

Compiled inside every model's kernel module (mechanics/codegen.py assembles it); sizes are the
model's N or NQ (a handful), so plain loops on caller-provided work arrays beat LAPACK calls.
"""

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def lu_solve(J, b, out, A, r):
    """Solve J out = b by Gaussian elimination with partial pivoting, on work arrays A (n×n)
    and r (n); J and b are left unchanged. Returns False if J is singular."""
    n = J.shape[0]
    for i in range(n):
        r[i] = b[i]
        for j in range(n):
            A[i, j] = J[i, j]
    for c in range(n):
        piv = c
        big = abs(A[c, c])
        for i in range(c + 1, n):
            if abs(A[i, c]) > big:
                big = abs(A[i, c])
                piv = i
        if not (big > 0.0):
            return False
        if piv != c:
            for j in range(n):
                t = A[c, j]
                A[c, j] = A[piv, j]
                A[piv, j] = t
            t = r[c]
            r[c] = r[piv]
            r[piv] = t
        for i in range(c + 1, n):
            f = A[i, c] / A[c, c]
            for j in range(c, n):
                A[i, j] -= f * A[c, j]
            r[i] -= f * r[c]
    for i in range(n - 1, -1, -1):
        s = r[i]
        for j in range(i + 1, n):
            s -= A[i, j] * out[j]
        out[i] = s / A[i, i]
    return True


@njit(cache=True, nogil=True)
def cholesky(H, L, tol):
    """Cholesky factor of H into L; False when a pivot falls to tol times its diagonal entry
    (H is not positive definite to that relative tolerance: the singular-metric test)."""
    n = H.shape[0]
    for j in range(n):
        s = H[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not (s > tol * abs(H[j, j])):
            return False
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = H[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    return True


@njit(cache=True, nogil=True)
def chol_solve(A, b, out, tol):
    """Solve A out = b for symmetric positive-definite A; False (out undefined) when
    :func:`cholesky` finds A singular to the relative tolerance tol."""
    n = A.shape[0]
    L = np.zeros((n, n))
    if not cholesky(A, L, tol):
        return False
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]
    return True


@njit(cache=True, nogil=True)
def complex_inverse(Ar, Ai, q, Rr, Ri):
    """Rr[q] + i Ri[q] = (Ar + i Ai)⁻¹ by Gauss–Jordan elimination with partial pivoting, in
    real arithmetic (Ar, Ai are destroyed); False if singular. Numba's complex division and
    abs cost more than the whole small solve, hence the split form."""
    n = Ar.shape[0]
    for i in range(n):
        for j in range(n):
            Rr[q, i, j] = 1.0 if i == j else 0.0
            Ri[q, i, j] = 0.0
    for c in range(n):
        pv = c
        big = abs(Ar[c, c]) + abs(Ai[c, c])
        for i in range(c + 1, n):
            t = abs(Ar[i, c]) + abs(Ai[i, c])
            if t > big:
                big = t
                pv = i
        if not (big > 0.0):
            return False
        if pv != c:
            for j in range(n):
                t = Ar[c, j]
                Ar[c, j] = Ar[pv, j]
                Ar[pv, j] = t
                t = Ai[c, j]
                Ai[c, j] = Ai[pv, j]
                Ai[pv, j] = t
                t = Rr[q, c, j]
                Rr[q, c, j] = Rr[q, pv, j]
                Rr[q, pv, j] = t
                t = Ri[q, c, j]
                Ri[q, c, j] = Ri[q, pv, j]
                Ri[q, pv, j] = t
        d = Ar[c, c] * Ar[c, c] + Ai[c, c] * Ai[c, c]
        ir = Ar[c, c] / d                   # 1 / pivot
        ii = -Ai[c, c] / d
        for j in range(n):
            xr, xi = Ar[c, j], Ai[c, j]
            Ar[c, j] = xr * ir - xi * ii
            Ai[c, j] = xr * ii + xi * ir
            xr, xi = Rr[q, c, j], Ri[q, c, j]
            Rr[q, c, j] = xr * ir - xi * ii
            Ri[q, c, j] = xr * ii + xi * ir
        for i in range(n):
            if i == c:
                continue
            fr, fi = Ar[i, c], Ai[i, c]
            for j in range(n):
                Ar[i, j] -= fr * Ar[c, j] - fi * Ai[c, j]
                Ai[i, j] -= fr * Ai[c, j] + fi * Ar[c, j]
                Rr[q, i, j] -= fr * Rr[q, c, j] - fi * Ri[q, c, j]
                Ri[q, i, j] -= fr * Ri[q, c, j] + fi * Rr[q, c, j]
    return True
