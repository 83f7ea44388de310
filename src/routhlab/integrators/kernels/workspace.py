"""The work arrays every scheme shares, allocated once per loop (compiled in each model's module)."""

from collections import namedtuple
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

if TYPE_CHECKING:
    from ...mechanics.primitives import NQ, N

# The workspace: a few arrays, named rows (numba passes a tuple by value, flattened, into every
# call: fifty small arrays cost a minute of compilation per model; a dozen, seconds)
Workspace = namedtuple("Workspace", [
    "M", "dM", "dh", "pmat", "pvec",    # the geometry at two points (0: x₀, 1: the moving point)
    "vec", "fvec", "scal", "mat", "matq", "big", "d2M", "stage", "sv", "blocks", "jac",
])
# rows of vec (length max(4N, NQ))
XW, MP, PT, PT0, AJV, VM, GZ, LQ, LQS, XR, WX, RR = range(12)
# rows of fvec (length N): the force's point, velocity, value, and the callable's output
FX, FV, FQ, FT = range(4)
# entries of scal
NUD0, NUD1, QV0, FRESH, FULL, NV = range(6)
# rows of mat (N×N)
JM, LUM, D2V, SJ, KC, QX, QVM, BS0, BS1 = range(9)
# rows of big (length max(sN, NQ)), stage (s×N), sv (s), pmat, pvec; jac (sN×sN: the full Newton
# matrix of a collocation page and its factors)
G_, SC_, DV_, VN_, V0_ = range(5)
RX_, RS_, QS0, XS0, VS0 = range(5)      # stage terms and sizes; an affine force's first stage values (gauss_forces)
NUDS, QVS = range(2)
H_, DA_ = range(2)
DVP, A_, GP = range(3)


@njit(cache=True, nogil=True)
def workspace(s):
    """Work arrays of every scheme for s collocation stages (1 otherwise), allocated once per
    loop (per ensemble member). The force rows start at zero and stay so without a force."""
    m = (s + 1) // 2
    ng = max(s * N, NQ)
    nv = max(4 * N, NQ)
    scal = np.zeros(6)
    return Workspace(np.empty((2, NQ, NQ)), np.empty((2, N, NQ, NQ)), np.empty((2, N, N, N)), np.empty((2, 2, N, N)),
                     np.empty((2, 3, N)), np.zeros((12, nv)), np.zeros((4, N)), scal, np.zeros((9, N, N)), np.empty((2, NQ, NQ)),
                     np.empty((5, ng)), np.empty((N, N, NQ, NQ)), np.zeros((5, s, N)), np.zeros((2, s)),
                     np.empty((2, m, N, N)), np.empty((2, s * N, s * N)))


@njit(cache=True, nogil=True, inline='always')
def geometry(ws, j):
    """(M, ∂M, ∇V, h, ∂h, A, ∂A, ∇V_p) at point j: the arguments of point_terms / schur_terms."""
    return (ws.M[j], ws.dM[j], ws.pvec[j, DVP], ws.pmat[j, H_], ws.dh[j], ws.pvec[j, A_], ws.pmat[j, DA_],
            ws.pvec[j, GP])
