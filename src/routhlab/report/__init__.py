"""Figures, tables, reports: the paper reproduction."""

from .sanyal2004 import Erratum, errata, reproduce

__all__ = ["Erratum", "errata", "reproduce"]
