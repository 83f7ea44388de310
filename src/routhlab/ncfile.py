"""How routhlab writes and reads its netCDF files: netCDF-4 (HDF5, through h5netcdf), compressed,
chunked, CF-1.10 attributes, each file written whole under a temporary name and renamed; the
netCDF-3 files of routhlab 0.1 still read.

- :func:`write` writes a root dataset and named groups (the integrator's own variables and the
  resume checkpoint of a run file live in groups, apart from the data); every variable is
  zlib-compressed with the shuffle and Fletcher-32 filters (HDF5 verifies each chunk's checksum
  when it reads it), chunked along its first dimension, and each group carries the SHA-256 of
  :mod:`routhlab.integrity` over its variables and attributes.
- :func:`read` reads a root dataset or a group of either format, verifies the SHA-256 and turns a
  damaged file (an HDF5 chunk whose checksum fails, a header that does not parse) into
  :class:`~routhlab.integrity.CorruptFileError`.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from .integrity import CorruptFileError, stamp, umask_mode, verify

__all__ = ["write", "read", "groups", "is_netcdf3", "kind", "cf", "CONVENTIONS", "TIME_CHUNK"]

CONVENTIONS = "CF-1.10"
#: rows per HDF5 chunk along time (a chunk is the unit HDF5 compresses, checksums and reads)
TIME_CHUNK = 4096


def cf(long_name: str, units: str | None = None, standard_name: str | None = None, **more) -> dict:
    """CF attributes of one variable (``units`` "1" for nondimensional quantities)."""
    a = {"long_name": long_name}
    if units is not None:
        a["units"] = units
    if standard_name is not None:
        a["standard_name"] = standard_name
    return a | more


def _encoding(ds) -> dict:
    enc = {}
    for name, v in ds.variables.items():
        if v.dtype.kind in "OUS" or v.ndim == 0:    # strings (coordinate names) and scalars: stored as they are
            continue
        chunks = tuple(max(1, min(n, TIME_CHUNK if i == 0 else n)) for i, n in enumerate(v.shape))
        enc[name] = {"zlib": True, "complevel": 4, "shuffle": True, "fletcher32": True, "chunksizes": chunks}
    return enc


def write(path, ds, groups: dict | None = None) -> Path:
    """Write ``ds`` (root) and ``groups`` ({name: Dataset}) to ``path`` as one netCDF-4 file, all at
    once (a temporary file beside it, renamed over it), with the permissions a plain open() gives."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    os.close(fd)
    try:
        stamp(ds).to_netcdf(tmp, engine="h5netcdf", encoding=_encoding(ds))
        for name, g in (groups or {}).items():
            stamp(g).to_netcdf(tmp, mode="a", group=name, engine="h5netcdf", encoding=_encoding(g))
        umask_mode(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    return path


def is_netcdf3(path) -> bool:
    if Path(path).is_dir():     # a Zarr store
        return False
    with open(path, "rb") as f:
        return f.read(3) == b"CDF"


def groups(path) -> list[str]:
    """The names of the groups under the root of a netCDF-4 file ([] for netCDF-3)."""
    if is_netcdf3(path):
        return []
    import h5netcdf
    try:
        with h5netcdf.File(path, "r") as f:
            return list(f.groups)
    except Exception as exc:
        raise CorruptFileError(f"{path}: cannot be read as netCDF ({type(exc).__name__}: {exc}); the file is "
                               "damaged") from None


def read(path, group: str | None = None, *, check: bool = True):
    """The root dataset (or ``group``) of ``path``, loaded, its checksum verified."""
    import xarray as xr
    path = Path(path)
    engine = "scipy" if is_netcdf3(path) else "h5netcdf"
    try:
        with xr.open_dataset(path, engine=engine, group=group) as ds:
            ds = ds.load()
    except (OSError, ValueError, KeyError, RuntimeError) as exc:
        if engine == "scipy":
            raise
        # an HDF5 chunk whose Fletcher-32 checksum fails, a damaged B-tree or header
        raise CorruptFileError(f"{path}: cannot be read ({type(exc).__name__}: {exc}); its contents do not match "
                               "the checksum written with them — the file is damaged") from None
    if check:
        verify(ds, path)
    return ds


def attributes(path) -> dict:
    """The global attributes of a netCDF file (netCDF-3 or -4) or a Zarr store, without reading its data."""
    import xarray as xr
    engine = "scipy" if is_netcdf3(path) else "h5netcdf"
    if Path(path).is_dir():
        engine = "zarr"
    with xr.open_dataset(path, engine=engine) as ds:
        return dict(ds.attrs)


def kind(path) -> str:
    """The ``routhlab_kind`` attribute of a file ("trajectory", "atlas-equilibria", …; "" if none),
    without reading its data."""
    return str(attributes(path).get("routhlab_kind", ""))


def decode_strings(ds):
    """Byte-string variables (netCDF-3, fixed-width) as ``str``."""
    for v in list(ds.data_vars):
        if ds[v].dtype.kind == "S":
            ds[v] = ds[v].astype(str)
    return ds


def as_text(a) -> np.ndarray:
    """An array of names (bytes or str) as ``str``."""
    return np.array([v.decode() if isinstance(v, bytes) else str(v) for v in np.asarray(a).ravel()])
