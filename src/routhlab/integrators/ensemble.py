"""Ensembles: many independent trajectories of one model structure, integrated in parallel
(numba prange) by the same compiled loop as a single run, with a status per trajectory."""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np

from ..mechanics.core import mechanics
from ..model.core import Model
from .base import STATUS
from .forces import kernels_for, stack
from .methods import get_method
from .simulate import check_force

__all__ = ["Ensemble", "simulate_ensemble"]


@dataclass(frozen=True)
class Ensemble:
    """Final states of an ensemble: x, y (canonical momenta), nu, energy at the start and the
    end, the work of each member's force, status per trajectory (strings) and the step where
    each one stopped. A member that failed holds its last good state."""

    x: np.ndarray
    y: np.ndarray
    nu: np.ndarray
    work: np.ndarray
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
                      method="midpoint", parameters=None, force=None, tol: float = 1e-15,
                      max_newton: int = 30) -> Ensemble:
    """Integrate K trajectories: x0, xdot0 of shape (K, n); nu_dot0 or momentum of shape (K,)
    (or scalars); ``parameters``: optional (K, len(model.slots())) parameter vectors (one model
    structure, different values: a parameter ensemble); ``force``: one :class:`Force` for all
    members, or a list of K (None for an unforced member; sample grids of one length, at most
    one compiled callable). Reduced methods only. Each member is bitwise the single run."""
    m = get_method(method)
    if m.kind != "reduced":
        raise ValueError(f"simulate_ensemble(method={method!r}): ensembles run the reduced methods "
                         f"(discrete_routh, midpoint, compositionN, gaussN)")
    base = mechanics(model)
    X0 = np.atleast_2d(np.asarray(x0, float)).copy()
    XD0 = np.atleast_2d(np.asarray(xdot0, float))
    K, n = X0.shape
    if n != model.n or XD0.shape != (K, n):
        raise ValueError(f"simulate_ensemble: x0 and xdot0 must have shape (K, {model.n}) (got {X0.shape}, {XD0.shape})")
    PP = np.tile(base.P, (K, 1)) if parameters is None else np.array(parameters, dtype=float, order="C")
    if PP.shape != (K, len(base.P)):
        raise ValueError(f"simulate_ensemble(parameters=...): expected shape ({K}, {len(base.P)}) (got {PP.shape})")
    if (nu_dot0 is None) == (momentum is None):
        raise ValueError("simulate_ensemble: give exactly one of nu_dot0= or momentum=")
    if not np.all(np.isfinite(X0)) or not np.all(np.isfinite(XD0)):
        raise ValueError("simulate_ensemble: x0 and xdot0 must be finite")
    k_ = base.kernels
    nud = None if nu_dot0 is None else np.broadcast_to(np.asarray(nu_dot0, float), (K,))
    mom = None if momentum is None else np.broadcast_to(np.asarray(momentum, float), (K,))
    Y0, ps, E0, rmin = np.empty((K, n)), np.empty(K), np.empty(K), np.empty(K)
    bad = np.nonzero(~(X0[:, 0] > 0))[0]
    if bad.size:
        base.check_configuration(f"simulate_ensemble(x0[{int(bad[0])}])", X0[int(bad[0])])
    use_nud = nud is not None
    k_.ensemble_initial(X0, np.ascontiguousarray(XD0), PP, np.ascontiguousarray(nud if use_nud else np.zeros(K)),
                        np.ascontiguousarray(mom if not use_nud else np.zeros(K)), use_nud, Y0, ps, E0, rmin)
    scale = X0[:, 0] ** 2 + model.extent ** 2
    bad = np.nonzero(~(rmin > 1e-20 * scale))[0]
    if bad.size:                              # the same message as a single run
        base.check_configuration(f"simulate_ensemble(x0[{int(bad[0])}])", X0[int(bad[0])])
    if isinstance(force, (list, tuple)):
        if len(force) != K:
            raise ValueError(f"simulate_ensemble(force=[...]): expected {K} forces, one per member (got {len(force)})")
        forces = [check_force(f, model, "simulate_ensemble") for f in force]
    else:
        forces = [check_force(force, model, "simulate_ensemble")] * K
    frc = stack(forces, n)
    with_fn = [f for f in forces if f is not None and f.function is not None]
    kern = kernels_for(base, with_fn[0]) if with_fn else k_
    nsteps = int(round(t_end / dt))
    if abs(nsteps * dt - t_end) > 1e-9 * max(1.0, t_end):     # the rule of simulate: a little shorter steps
        import warnings

        from .simulate import StepAdjusted
        asked, nsteps = dt, math.ceil(t_end / dt - 1e-9)
        dt = t_end / nsteps
        warnings.warn(f"simulate_ensemble: t_end={t_end!r} is not a whole number of steps of dt={asked!r}; "
                      f"integrating {nsteps} steps of dt={dt!r} instead — give t_end = k·dt to keep dt exactly",
                      StepAdjusted, stacklevel=2)
    X, Y, NU, ACC = X0.copy(), Y0.copy(), np.zeros((K, 1)), np.zeros((K, 1))
    PP.flags.writeable = False          # as a single run's mech.P: one compiled loop serves both
    W = np.ascontiguousarray(m.initial_work(XD0))
    status = np.zeros(K, dtype=np.int64)
    fail = np.zeros(K, dtype=np.int64)
    m.entry(kern, "ensemble", forced=any(f is not None for f in forces))(m.coefficients, X, Y, NU, ACC, PP, ps, float(dt), nsteps, tol, max_newton, W, frc,
                              status, fail)
    # a failed member keeps its last good state (steps only commit on success): its energy is
    # that state's; only where h itself is singular there is none (NaN, and the status says why)
    E = np.full(K, np.nan)
    k_.ensemble_energy(X, Y, PP, ps, E)
    return Ensemble(X, Y, NU[:, 0], ACC[:, 0], E0, E, ps, np.array([STATUS[int(s)] for s in status]), fail, m.name, float(dt))
