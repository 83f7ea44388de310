"""Checksums of the files routhlab writes and reads back (run files and their parts, sweep chunks
and atlases): a SHA-256 over every variable (name, shape, values) and every attribute, stored as
the attribute ``sha256`` and verified before the data are used — a damaged or edited file is
refused with :class:`CorruptFileError` instead of being resumed or merged as if it were data.

:class:`output_lock` keeps a second writer off a file being written (``<out>.lock``).

Values are hashed in a form that survives the round trip through netCDF-3 (integers as int64,
floats as float64, text as UTF-8), so the checksum of what was written equals that of what is
read. Files without the attribute (written by older versions) are accepted unverified.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

__all__ = ["CorruptFileError", "what_is_there", "check_replaceable", "checksum", "stamp", "verify", "array_checksum", "output_lock", "umask_mode",
           "write_atomic"]

KEY = "sha256"


class CorruptFileError(ValueError):
    """A file's contents do not match the checksum written with them."""


def what_is_there(path) -> str | None:
    """What an existing output path holds, without trusting it: None (nothing), "empty", "folder",
    a routhlab netCDF kind ("trajectory", "trajectory-partial", "atlas-equilibria", "plan", …),
    "png", "continuation-csv", or a description of a file routhlab did not write."""
    p = Path(path)
    if not p.exists() and not p.is_symlink():
        return None
    if p.is_dir():
        return "folder"
    try:
        with open(p, "rb") as f:
            head = f.read(64)
    except OSError as exc:
        return f"an unreadable file ({exc.strerror or exc})"
    if not head:
        return "empty"
    if head.startswith(b"\x89HDF") or head.startswith(b"CDF"):
        try:
            from .ncfile import attributes
            a = attributes(p)
        except Exception:
            return "a damaged or foreign netCDF/HDF5 file"
        kind = str(a.get("routhlab_kind", ""))
        if not kind:        # files of routhlab 0.1 (netCDF-3 runs, plans) have no routhlab_kind
            kind = "trajectory" if "model_key" in a and "steps_done" in a else "plan" if "routhlab_plan" in a else ""
        if kind == "trajectory" and str(a.get("status", "")) == "partial":
            return "trajectory-partial"
        return kind or "a netCDF file routhlab did not write"
    if head.startswith(b"\x89PNG"):
        return "png"
    if head.startswith(b"equilibrium,"):
        return "continuation-csv"
    return "a file routhlab did not write"


_WORDS = {"trajectory": "a routhlab run", "trajectory-partial": "an unfinished routhlab run",
          "atlas-equilibria": "a routhlab atlas", "atlas-ensemble": "a routhlab ensemble atlas",
          "plan": "a routhlab manoeuvre plan", "png": "a PNG image", "continuation-csv": "a continuation table",
          "folder": "a folder"}


def check_replaceable(where: str, path, allowed, what: str) -> None:
    """Refuse to replace an existing ``path`` unless it holds one of the ``allowed`` kinds (the
    command's own output: an explicit --out may overwrite a previous result of the same command) or
    nothing (an empty file). Raises ValueError naming what is there and what to do."""
    there = what_is_there(path)
    if there is None or there == "empty" or there in allowed:
        return
    desc = _WORDS.get(there, there)
    if there == "trajectory-partial":
        raise ValueError(f"{where} {path}: holds an unfinished run; continue it with resume=True (routhlab simulate "
                         "... --resume), or delete it to start again")
    raise ValueError(f"{where} {path}: the file exists and holds {desc}, not {what}; an output replaces only a "
                     "file of its own kind — choose another name or remove the file")


def umask_mode(path) -> None:
    """Give ``path`` the permissions a plain open() would (mkstemp makes 0600)."""
    import os
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(path, 0o666 & ~mask)


def write_atomic(path, data: str | bytes) -> None:
    """Write ``data`` to ``path`` all at once: a temporary file beside it, renamed over it (no half-written
    file survives a crash), with the permissions a plain open() would give."""
    import os
    import tempfile
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data if isinstance(data, bytes) else data.encode())
        umask_mode(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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


class output_lock:
    """``<out>.lock`` held while a run writes ``out`` (a second writer is refused; a lock left by a
    process that no longer runs — killed — is taken over), and stale temporary files of ``out``
    removed."""

    def __init__(self, out, who: str = "simulate"):
        self.path = Path(str(out) + ".lock")
        self.out = Path(out)
        self.who = who

    def __enter__(self):
        import os
        import socket
        me = f"{os.getpid()} {socket.gethostname()}"
        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
            except FileExistsError:
                self._take_over_or_refuse()
                continue
            except OSError as exc:       # a folder that takes no files (/proc), a read-only mount
                raise ValueError(f"{self.who}(out={str(self.out)!r}): cannot create files there ({type(exc).__name__}: "
                                 f"{exc.strerror or exc}); choose another out=") from None
            with os.fdopen(fd, "w") as f:
                f.write(me)
            break
        for stale in self.out.parent.glob(self.out.name + ".*.tmp"):
            stale.unlink(missing_ok=True)
        return self

    def _take_over_or_refuse(self):
        """A lock exists: refuse while its process runs; remove it when that process is gone."""
        import os
        import socket
        try:
            pid, host = self.path.read_text().split()
        except (OSError, ValueError):
            pid, host = "0", ""
        alive = True
        if host == socket.gethostname():
            try:
                os.kill(int(pid), 0)
            except ProcessLookupError:
                alive = False
            except (PermissionError, ValueError):
                pass
        if alive and pid != str(os.getpid()):
            raise ValueError(f"{self.who}(out={str(self.out)!r}): another run (process {pid} on {host or '?'}) "
                             f"is writing this file (lock {self.path}); wait for it, choose another out=, or "
                             "remove the lock if that process is gone")
        self.path.unlink(missing_ok=True)       # left by a process that is gone

    def __exit__(self, *exc):
        self.path.unlink(missing_ok=True)
        return False
