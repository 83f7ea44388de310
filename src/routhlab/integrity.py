"""Checksums of the files routhlab writes and reads back (run files and their parts, sweep chunks
and atlases): a SHA-256 over every variable (name, shape, values) and every attribute, stored as
the attribute ``sha256`` and verified before the data are used — a damaged or edited file is
refused with :class:`CorruptFileError` instead of being resumed or merged as if it were data.

Values are hashed in a form that survives the round trip through netCDF-3 (integers as int64,
floats as float64, text as UTF-8), so the checksum of what was written equals that of what is
read. Files without the attribute (written by older versions) are accepted unverified.
"""

from __future__ import annotations

import hashlib

import numpy as np

__all__ = ["CorruptFileError", "checksum", "stamp", "verify", "array_checksum"]

KEY = "sha256"


class CorruptFileError(ValueError):
    """A file's contents do not match the checksum written with them."""


def _update(h, name: str, a) -> None:
    a = np.asarray(a)
    h.update(f"{name}|{a.shape}|".encode())
    if a.dtype.kind in "iub":
        h.update(np.ascontiguousarray(a, dtype=np.int64).tobytes())
    elif a.dtype.kind in "fc":
        h.update(np.ascontiguousarray(a, dtype=np.complex128 if a.dtype.kind == "c" else np.float64).tobytes())
    else:       # text (bytes or str), object
        h.update("\x1f".join(v.decode() if isinstance(v, bytes) else str(v) for v in a.ravel()).encode())


def _attr(v) -> str:
    if isinstance(v, (bytes, str)):
        return v.decode() if isinstance(v, bytes) else v
    a = np.asarray(v)
    if a.dtype.kind in "iubf":
        return repr(a.astype(float).tolist())
    return str(v)


def checksum(ds) -> str:
    """The checksum of an xarray Dataset's variables, coordinates and attributes (but ``sha256``)."""
    h = hashlib.sha256()
    for name in sorted(ds.variables):
        _update(h, str(name), ds.variables[name].values)
    for k in sorted(ds.attrs):
        if k != KEY:
            h.update(f"@{k}={_attr(ds.attrs[k])}".encode())
    return h.hexdigest()


def array_checksum(arrays: dict) -> str:
    """The checksum of named arrays (an ``.npz`` part)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        if name != KEY:
            _update(h, name, arrays[name])
    return h.hexdigest()


def stamp(ds):
    """Set the dataset's ``sha256`` attribute (in place) and return it."""
    ds.attrs[KEY] = checksum(ds)
    return ds


def verify(ds, path) -> None:
    """Raise :class:`CorruptFileError` when ``ds`` (read from ``path``) does not match its checksum."""
    want = ds.attrs.get(KEY)
    if want is None:
        return
    if checksum(ds) != str(want):
        raise CorruptFileError(f"{path}: its contents do not match the checksum written with them (the file was "
                               "damaged or edited after it was written); it is not used — recompute it (a sweep "
                               "chunk is recomputed by --resume; a run file: start the run again)")
