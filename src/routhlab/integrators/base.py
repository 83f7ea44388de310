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

    def __post_init__(self):
        if abs(sum(self.gammas) - 1.0) > 1e-14:
            raise ValueError(f"Method({self.name}): composition coefficients must sum to 1 (got {sum(self.gammas)!r})")

    @property
    def gamma_array(self) -> np.ndarray:
        return np.array(self.gammas, dtype=float)

    @property
    def stages(self) -> int:
        return len(self.gammas)
