"""Relative equilibria: solvers, families, continuation."""

from .core import (EquilibriumError, EquilibriumFamily, EquilibriumSet, RelativeEquilibrium, analyse_equilibrium,
                   relative_equilibria)

__all__ = ["EquilibriumError", "EquilibriumFamily", "EquilibriumSet", "RelativeEquilibrium", "analyse_equilibrium",
           "relative_equilibria"]
