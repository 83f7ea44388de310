"""Symbolic derivation (SymPy) of M, V, p, E, EOM and the Routh reduction; compiled kernels."""

from .core import (ConfigurationError, Mechanics, Reduced, SingularConfigurationError, SingularDirection,
                   mechanics)

__all__ = ["ConfigurationError", "Mechanics", "Reduced", "SingularConfigurationError", "SingularDirection",
           "mechanics"]
