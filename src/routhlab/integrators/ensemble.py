"""Ensembles: many independent trajectories of one model structure, integrated in parallel by
one compiled loop (numba prange), with a status per trajectory."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mechanics.core import Mechanics, mechanics
from ..model.core import Model
from .base import STATUS
from .methods import get_method

__all__ = ["Ensemble", "simulate_ensemble"]


@dataclass(frozen=True)
class Ensemble:
    """Final states of an ensemble: x, y (canonical momenta), nu, energy at the start and the
    end, status per trajectory (strings) and the step where each one stopped. A member that
    failed holds its last good state."""

    x: np.ndarray
    y: np.ndarray
    nu: np.ndarray
    energy0: np.ndarray
    energy: np.ndarray
    momentum: np.ndarray
    status: np.ndarray
    steps: np.ndarray
    method: str
    dt: float

    @property
    def ok(self) -> np.ndarray:
        return self.status == "ok"


def simulate_ensemble(model: Model, x0, xdot0, nu_dot0=None, momentum=None, *, t_end: float, dt: float,
                      method="midpoint", parameters=None, tol: float = 1e-15, max_newton: int = 30) -> Ensemble:
    """Integrate K trajectories: x0, xdot0 of shape (K, n); nu_dot0 or momentum of shape (K,)
    (or scalars); ``parameters``: optional (K, len(model.slots())) parameter vectors (one model
    structure, different values: a parameter ensemble). Reduced methods only."""
    m = get_method(method)
    if m.kind != "reduced":
        raise ValueError(f"simulate_ensemble(method={method!r}): ensembles run the reduced methods "
                         f"(discrete_routh, midpoint, compositionN)")
    base = mechanics(model)
    X0 = np.atleast_2d(np.asarray(x0, float)).copy()
    XD0 = np.atleast_2d(np.asarray(xdot0, float))
    K, n = X0.shape
    if n != model.n or XD0.shape != (K, n):
        raise ValueError(f"simulate_ensemble: x0 and xdot0 must have shape (K, {model.n}) (got {X0.shape}, {XD0.shape})")
    PP = np.tile(base.P, (K, 1)) if parameters is None else np.ascontiguousarray(parameters, dtype=float)
    if PP.shape != (K, len(base.P)):
        raise ValueError(f"simulate_ensemble(parameters=...): expected shape ({K}, {len(base.P)}) (got {PP.shape})")
    if (nu_dot0 is None) == (momentum is None):
        raise ValueError("simulate_ensemble: give exactly one of nu_dot0= or momentum=")
    Y0 = np.empty((K, n))
    ps = np.empty(K)
    E0 = np.empty(K)
    for k in range(K):
        mech = Mechanics(model, base.kernels) if parameters is None else _with_params(base, PP[k])
        if nu_dot0 is not None:
            nd = float(np.broadcast_to(nu_dot0, (K,))[k])
            ps[k] = mech.momentum(np.insert(X0[k], 1, 0.0), np.insert(XD0[k], 1, nd))
        else:
            ps[k] = float(np.broadcast_to(momentum, (K,))[k])
        red = mech.reduce(ps[k])
        Y0[k] = red.canonical_momentum(X0[k], XD0[k])
        E0[k] = red.energy(X0[k], XD0[k])
    nsteps = int(round(t_end / dt))
    X, Y, NU, W = X0.copy(), Y0.copy(), np.zeros(K), XD0.copy()
    status = np.zeros(K, dtype=np.int64)
    fail = np.zeros(K, dtype=np.int64)
    base.kernels.ensemble_reduced(0 if m.lagrangian == "midpoint" else 1, m.gamma_array, X, Y, NU, PP, ps, float(dt),
                                  nsteps, tol, max_newton, W, status, fail)
    # a failed member keeps its last good state (steps only commit on success): its energy is
    # that state's; only where h itself is singular there is none (NaN, and the status says why)
    E = np.full(K, np.nan)
    for k in range(K):
        mech = Mechanics(model, base.kernels) if parameters is None else _with_params(base, PP[k])
        try:
            E[k] = mech.reduce(ps[k]).hamiltonian(X[k], Y[k])
        except ValueError:
            pass
    return Ensemble(X, Y, NU, E0, E, ps, np.array([STATUS[int(s)] for s in status]), fail, m.name, float(dt))


def _with_params(base: Mechanics, P) -> Mechanics:
    mech = Mechanics(base.model, base.kernels)
    object.__setattr__(mech, "P", np.array(P, dtype=float))
    return mech
