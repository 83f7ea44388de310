"""What an integrator is: a discrete Lagrangian (Routhian) with declared properties.

Every method is a :class:`Method`; the stepping itself lives in compiled kernels generated per
model (``routhlab.mechanics.codegen``), and one loop (:func:`routhlab.integrators.simulate`)
runs them all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Method", "STATUS"]

#: Status codes of the compiled loops.
STATUS = {0: "ok", 1: "newton failed", 2: "singular metric", 3: "non-finite state"}


@dataclass(frozen=True)
class Method:
    """A variational integrator.

    name: literature name. kind: ``"reduced"`` (on (x, y) at fixed p), ``"full"`` (unreduced
    q, ν included) or ``"reference"`` (adaptive DOP853, not variational). lagrangian:
    ``"midpoint"`` or ``"discrete_routh"``. gammas: composition coefficients (sub-steps
    γᵢ·Δt of the base method; (1,) for the base method itself). order, symmetric,
    symplectic: declared properties (tested). reference: where the coefficients come from.
    """

    name: str
    kind: str
    lagrangian: str
    gammas: tuple
    order: int
    symmetric: bool
    symplectic: bool
    reference: str = ""
    #: Gauss–Legendre collocation: the packed tableau [s, c, b, A, A², E] (E: extrapolation of
    #: the stage polynomial to the next step's nodes, the Newton start); empty otherwise
    tableau: tuple = ()

    def __post_init__(self):
        if abs(sum(self.gammas) - 1.0) > 1e-14:
            raise ValueError(f"Method({self.name}): composition coefficients must sum to 1 (got {sum(self.gammas)!r})")

    @property
    def stages(self) -> int:
        """Sub-steps (compositions) or collocation stages (Gauss–Legendre)."""
        return int(self.tableau[0]) if self.tableau else len(self.gammas)

    @property
    def kernel_kind(self) -> int:
        """The compiled loops' switch: 0 midpoint compositions, 1 the paper's scheme, 2 Gauss–Legendre."""
        return {"midpoint": 0, "discrete_routh": 1, "gauss": 2}[self.lagrangian]

    @property
    def coefficients(self) -> np.ndarray:
        """What the compiled loops take: the composition coefficients, or the packed tableau."""
        return np.array(self.tableau if self.tableau else self.gammas, dtype=float)

    def initial_work(self, xdot) -> np.ndarray:
        """The Newton start the loops carry (part of the resumable state): the velocity, or one
        per collocation stage plus the compensations of the update; xdot (n,) or (K, n)."""
        xdot = np.asarray(xdot, dtype=float)
        if not self.tableau:
            return np.array(xdot, copy=True)
        # Gauss–Legendre: the stage velocities, then the compensated-summation terms of x, y, ν
        n = xdot.shape[-1]
        reps = (1,) * (xdot.ndim - 1) + (self.stages,)
        return np.concatenate([np.tile(xdot, reps), np.zeros(xdot.shape[:-1] + (2 * n + 1,))], axis=-1)
