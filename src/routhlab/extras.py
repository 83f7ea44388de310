"""The optional dependencies, by extra: ``plot`` (matplotlib: figures, reports), ``dask``
(dask.distributed: parallel sweeps), ``control`` (CasADi/IPOPT: optimal control), ``zarr`` (atlases as
Zarr stores). A missing one is
named with the extra that brings it, instead of a bare ImportError."""

from __future__ import annotations

import importlib

__all__ = ["MissingExtraError", "pyplot", "require"]

EXTRAS = {"matplotlib": "plot", "dask": "dask", "distributed": "dask", "casadi": "control", "zarr": "zarr"}


class MissingExtraError(ImportError):
    """An optional dependency is not installed."""


def require(module: str, what: str):
    """Import ``module`` (``"dask.distributed"``) for ``what`` ("plotting a run"), or say which extra is missing."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        top = module.split(".")[0]
        extra = EXTRAS.get(top, "all")
        raise MissingExtraError(f"{what} needs {top}, an optional dependency of routhlab that is not installed "
                                f"({exc}); install it with: pip install 'routhlab[{extra}]' (or 'routhlab[all]')") from None


def pyplot(what: str):
    """matplotlib.pyplot for ``what``: on the non-interactive Agg backend, unless pyplot is already in
    use (a notebook's inline backend, a user's choice), which is left as it is."""
    import sys
    mpl = require("matplotlib", what)
    if "matplotlib.pyplot" not in sys.modules:
        mpl.use("Agg")
    return require("matplotlib.pyplot", what)
