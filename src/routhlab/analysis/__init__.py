"""Parameter sweeps and ensembles at scale (Dask), stability atlases and their figures."""

from ..paper import LABELS
from ..stability.linear import VERDICTS
from .sweep import Param, SweepError, grid_of, load_atlas, merge, sweep

__all__ = ["Param", "SweepError", "sweep", "merge", "load_atlas", "grid_of", "VERDICTS", "LABELS"]
