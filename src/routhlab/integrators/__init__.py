"""Discrete variational integrators (the paper's scheme and better ones), one simulation loop,
reference integrators."""

from .base import STATUS, Method
from .methods import (METHODS, Composition, DiscreteRouth, GaussLegendre, Midpoint, Reference, UnreducedMidpoint,
                      get_method)
from .ensemble import Ensemble, simulate_ensemble
from .simulate import SimulationError, simulate
from .trajectory import Trajectory, load_trajectory

__all__ = ["STATUS", "Method", "METHODS", "Composition", "DiscreteRouth", "GaussLegendre", "Midpoint", "Reference",
           "UnreducedMidpoint", "get_method", "SimulationError", "simulate", "Trajectory", "load_trajectory",
           "Ensemble", "simulate_ensemble"]
