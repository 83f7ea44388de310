"""The interface of a model's generated kernel module (documentation and linter stub).

``mechanics/codegen.py`` writes, for each model structure, a module of scalar Numba kernels
computed from the symbolic derivation; the generic kernel sources in ``mechanics/kernels/`` and
``integrators/kernels/`` are compiled together with it and use exactly these names. Every
kernel takes ``x`` (reduced coordinates, model order) and ``P`` (the parameter values of
``Model.slots()``, in order). Nothing here is called: the generated module defines the real
ones.
"""

import numpy as np

#: number of reduced coordinates x = (r, attitude, shape…)
N = 0
#: number of full coordinates q = (r, ν, attitude, shape…)
NQ = 1
#: number of point masses
NMASS = 0
#: number of parameter slots
NP = 0
#: index of each reduced coordinate in q
XQ = np.zeros(0, dtype=np.int64)
#: whether the scalar (straight-line) kernels below exist for this model (N ≤ 4)
SCALAR = False
#: per reduced coordinate: is the model 2π-periodic in it (then evaluation points are reduced)
PERIODIC = np.zeros(0, dtype=np.bool_)


def metric(x, P, M):
    """M (NQ×NQ), the full inertia matrix in q order."""


def metric_d1(x, P, dM):
    """dM[k] = ∂M/∂x_k."""


def metric_d2(x, P, d2M):
    """d2M[k, l] = ∂²M/∂x_k∂x_l."""


def midpoint_base_terms(x, P, M, dM, dV):
    """M, ∂M and ∇V in one CSE."""


def basic(x, P, M, dV, dg):
    """M, ∇V, ∇g_νν; returns V."""


def potential(x, P):
    """V."""


def potential_d1(x, P, g):
    """∇V."""


def potential_d2(x, P, H):
    """∇²V."""


def gnn_d2(x, P, G):
    """∇²g_νν."""


def radii2(x, P, out):
    """Squared distance of every point mass from the centre."""


def point_terms_s(X, V, i, P, p, out):
    """Straight-line version of ``point_terms`` (mechanics/kernels/reduced.py) for N ≤ 4."""


def step_discrete_routh_s(x, y, nu, P, p, dt, tol, maxit, work):
    """The paper's scheme, unforced, as straight-line code (mechanics/scalarstep.py)."""


def step_midpoint_s(x, y, nu, P, p, dt, tol, maxit, work):
    """The variational midpoint rule, unforced, as straight-line code (mechanics/scalarstep.py)."""


def step_discrete_routh_fs(x, y, nu, acc, t, P, p, dt, tol, maxit, work, kind, T, U, K, D, ref, xf, vf, Q, Qx, Qv,
                           tmp):
    """The paper's scheme with a force (one member's data, ``kernels/forces.member``), straight-line."""


def step_midpoint_fs(x, y, nu, acc, t, P, p, dt, tol, maxit, work, kind, T, U, K, D, ref, xf, vf, Q, Qx, Qv, tmp):
    """The variational midpoint rule with a force, as straight-line code (mechanics/scalarstep.py)."""
