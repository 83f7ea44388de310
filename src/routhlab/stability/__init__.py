"""Linear spectrum of equilibria of the reduced dynamics and verdicts with reasons."""

from .linear import VERDICTS, Stability, linear_stability

__all__ = ["VERDICTS", "Stability", "linear_stability"]
