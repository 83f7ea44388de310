"""Figures, tables, reports: the paper reproduction."""

from .analyze import analyze
from .sanyal2004 import Erratum, errata, metric_errata, reproduce

__all__ = ["Erratum", "analyze", "errata", "metric_errata", "reproduce"]
