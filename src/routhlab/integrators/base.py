"""What an integrator is: a discrete Lagrangian (Routhian) with declared properties and typed
coefficients.

Every method is a :class:`Method`: the scheme it steps with (a page in ``integrators/kernels/``,
compiled into ``advance_<page>`` by ``kernels/driver.py``), its :class:`Coefficients` (composition sub-steps, a
collocation tableau) and its declared order and geometry (tested). One Newton driver and one
loop (compiled with the model's kernels) run them all; :func:`routhlab.integrators.simulate`
owns saving, files and status.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

__all__ = ["Method", "Coefficients", "STATUS"]

_MEMBER0 = np.int64(0)     # a single run is member 0 of its force data

#: Status codes of the compiled loops.
STATUS = {0: "ok", 1: "newton failed", 2: "singular metric", 3: "non-finite state",
          # set by simulate's checks of every chunk's saved rows (not by the loops)
          4: "collision", 5: "energy error",
          # set by simulate when the run file cannot be written (disk full, permissions lost mid-run)
          6: "write failed"}


class Coefficients(NamedTuple):
    """The numbers a scheme takes, as the compiled loop reads them (float arrays, fixed ranks).

    gammas: composition sub-steps γ_c (the step is Σ_c γ_c Δt; (1,) for the base scheme).
    c, b, a: the collocation tableau (nodes, weights, matrix; one node 1/2 otherwise).
    e: E[j, i] = ℓ_i(1 + c_j), the stage polynomial at the next step's nodes (the Newton start).
    lam (m, 3), t (m, 4, s): the eigen-decomposition A = TΛT⁻¹ that block-diagonalises the
    simplified-Newton matrix, one row per eigenvalue kept (one of each conjugate pair): lam[k] =
    (Re λ, Im λ, weight: 2 for a pair, 1 for a real one), t[k] = (Re T[:, k], Im T[:, k],
    Re T⁻¹[k, :], Im T⁻¹[k, :]).
    """

    gammas: np.ndarray
    c: np.ndarray
    b: np.ndarray
    a: np.ndarray
    e: np.ndarray
    lam: np.ndarray
    t: np.ndarray

    @classmethod
    def composition(cls, gammas=(1.0,)) -> "Coefficients":
        return cls(np.array(gammas, dtype=float), np.array([0.5]), np.array([1.0]), np.full((1, 1), 0.5),
                   np.ones((1, 1)), np.array([[0.5, 0.0, 1.0]]), np.array([[[1.0], [0.0], [1.0], [0.0]]]))


@dataclass(frozen=True, eq=False)
class Method:
    """A variational integrator.

    name: the name as the CLI and the run file spell it (``midpoint``, ``gauss12``). title: the
    literature name (``Midpoint``, ``Gauss12``). kind: ``"reduced"`` (on (x, y) at fixed p),
    ``"full"`` (unreduced q, ν included) or ``"reference"`` (adaptive DOP853, not variational).
    scheme: the compiled scheme, the name of its page in ``integrators/kernels/`` (``midpoint``,
    ``discrete_routh``, ``gauss``, ``trapezoid``, ``unreduced``). coefficients: :class:`Coefficients`. order, symmetric, symplectic:
    declared properties (tested). reference: where the scheme and its coefficients come from.
    """

    name: str
    title: str
    kind: str
    scheme: str
    order: int
    symmetric: bool
    symplectic: bool
    reference: str = ""
    coefficients: Coefficients = field(default_factory=Coefficients.composition, repr=False)

    def __post_init__(self):
        g = self.coefficients.gammas
        if abs(float(np.sum(g)) - 1.0) > 1e-14:
            raise ValueError(f"Method({self.name}): composition coefficients must sum to 1 (got {float(np.sum(g))!r})")

    @property
    def gammas(self) -> tuple:
        """Composition sub-steps."""
        return tuple(float(v) for v in self.coefficients.gammas)

    @property
    def stages(self) -> int:
        """Sub-steps (compositions) or collocation stages (Gauss–Legendre)."""
        return int(self.coefficients.b.shape[0]) if self.scheme == "gauss" else len(self.gammas)

    def entry(self, kernels, what: str = "integrate", forced: bool = False):
        """The compiled entry point of this method's scheme in a model's kernel module
        (kernels/driver.py): ``advance_<scheme>`` (the loop, called with a workspace and member 0)
        or ``ensemble_<scheme>``; with ``forced``, the kernels compiled with the force hooks
        (``…_<scheme>_forced``). ``"integrate"`` (a single run): the loop with a workspace of its
        own, ``run(co, x, y, nu, acc, P, p, n0, dt, nsteps, save_every, X, Y, NU, W, tol, maxit,
        work, frc)``, as simulate calls it (a Python wrapper: a compiled one would cost as much
        compilation as the loop, driver.py says why)."""
        tail = f"_{self.scheme}{'_forced' if forced else ''}"
        if what != "integrate":
            return getattr(kernels, what + tail)
        advance, stages = getattr(kernels, "advance" + tail), self.coefficients.b.shape[0]

        def integrate(co, x, y, nu, acc, P, p, n0, dt, nsteps, save_every, X, Y, NU, W, tol, maxit, work, frc):
            return advance(co, x, y, nu, acc, P, p, n0, dt, nsteps, save_every, X, Y, NU, W, tol, maxit, work, frc,
                           _MEMBER0, kernels.workspace(stages))
        return integrate

    def initial_work(self, xdot) -> np.ndarray:
        """The Newton start the loops carry (part of the resumable state): the velocity, or one
        per collocation stage plus the compensations of the update; xdot (n,) or (K, n)."""
        xdot = np.asarray(xdot, dtype=float)
        if self.scheme != "gauss":
            return np.array(xdot, copy=True)
        n = xdot.shape[-1]
        reps = (1,) * (xdot.ndim - 1) + (self.stages,)
        return np.concatenate([np.tile(xdot, reps), np.zeros(xdot.shape[:-1] + (2 * n + 1,))], axis=-1)
