"""Discrete variational integrators (the paper's scheme and better ones), with generalised
forces; one compiled loop; reference integrators."""

from .base import STATUS, Coefficients, Method
from .methods import (METHODS, Composition, DiscreteRouth, GaussLegendre, Midpoint, Reference, Trapezoid,
                      UnreducedMidpoint, get_method)
from . import forces
from .forces import Force
from .ensemble import Ensemble, simulate_ensemble
from .simulate import SimulationError, StepAdjusted, simulate
from .trajectory import Trajectory, load_trajectory

__all__ = ["STATUS", "Coefficients", "Method", "METHODS", "Composition", "DiscreteRouth", "GaussLegendre", "Midpoint",
           "Reference", "Trapezoid", "UnreducedMidpoint", "get_method", "forces", "Force", "SimulationError",
           "StepAdjusted", "simulate", "Trajectory", "load_trajectory", "Ensemble", "simulate_ensemble"]
