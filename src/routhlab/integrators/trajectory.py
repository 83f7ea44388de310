"""What a simulation returns: states, reconstructed ν, energy, momentum, the force and its work,
status; netCDF files written chunk by chunk.

A file-backed run (``simulate(..., out="run.nc")``) writes each finished chunk once, as its own
small file in ``run.nc.parts/`` (NumPy ``.npz``, atomic: temporary file + rename; a netCDF write
costs ~5 ms of fixed overhead, an ``.npz`` ~0.3 ms); ``run.nc`` itself is written after the first
chunk and at the end, when the parts are merged into it and removed. So the
cost of the files grows linearly with the run (no whole-file rewrite per chunk), an interrupt
leaves every finished chunk on disk, and :func:`load_trajectory` reads ``run.nc`` plus any
parts not yet merged, as one trajectory.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Trajectory", "load_trajectory"]

_ROW_FIELDS = ("time", "x", "xdot", "nu", "nu_dot", "energy", "momentum", "work", "force")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated trajectory (arrays over saved times).

    time, x (time×n), xdot, nu, nu_dot, energy, momentum (recomputed from the saved state:
    g_νν ν̇ + g_xν·ẋ for the reduced methods, π_ν for the unreduced one); status ("ok",
    "newton failed", "singular metric", "non-finite state", "partial"), message, method name
    (as the CLI spells it), dt; attrs (the file attributes); checkpoint (the exact integrator
    state for resuming); work (the force's accumulated discrete work ∫Q·ẋ dt) and force (Q at
    the saved rows, time×n), both zero without a force.
    """

    time: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    nu: np.ndarray
    nu_dot: np.ndarray
    energy: np.ndarray
    momentum: np.ndarray
    status: str
    message: str
    method: str
    dt: float
    coordinates: tuple
    attrs: dict = field(default_factory=dict)
    checkpoint: dict = field(default_factory=dict, repr=False)
    rows: dict = field(default_factory=dict, repr=False)
    work: np.ndarray | None = field(default=None, repr=False)
    force: np.ndarray | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def raw_rows(self) -> dict:
        """The integrator's own saved variables ((x, y, ν) or (q, π)) and times."""
        return {k: np.array(v) for k, v in self.rows.items()}

    @staticmethod
    def derive(mech, meta, cat) -> dict:
        """The saved rows' derived quantities, in compiled kernels (mechanics/kernels/reduced.py):
        from the integrator's own variables ``cat`` ((x, y, ν) or (q, π), time, work)."""
        k, P = mech.kernels, mech.P
        n = mech.model.n
        nt = len(cat["time"])
        XD, NUD, E, MOM = np.empty((nt, n)), np.empty(nt), np.empty(nt), np.empty(nt)
        if "x" in cat:
            X = np.ascontiguousarray(cat["x"])
            k.derived_rows(X, np.ascontiguousarray(cat["y"]), P, float(meta["p"]), XD, NUD, E, MOM)
            NU = cat["nu"]
            rows = {"time": cat["time"], "y": cat["y"], "x": X, "nu": NU}
        else:
            Q, PI = np.ascontiguousarray(cat["q"]), np.ascontiguousarray(cat["pi"])
            X = np.ascontiguousarray(np.delete(Q, 1, axis=1))
            NU = Q[:, 1].copy()
            k.derived_rows_full(Q, PI, P, XD, NUD, E)
            MOM = PI[:, 1].copy()
            rows = {"time": cat["time"], "q": Q, "pi": PI}
        W = np.asarray(cat.get("work", np.zeros(nt)), dtype=float)
        F = np.zeros((nt, n))
        force = meta.get("force")
        if force is not None and nt:
            from .forces import kernels_for
            kernels_for(mech, force).force_rows(force.data(1), 0, np.ascontiguousarray(cat["time"], dtype=float), X,
                                                XD, F)
        return {"time": np.asarray(cat["time"], float), "x": X, "xdot": XD, "nu": NU, "nu_dot": NUD, "energy": E,
                "momentum": MOM, "work": W, "force": F, "rows": rows}

    @classmethod
    def build(cls, mech, method, meta, pieces, status, message, steps_done, checkpoint) -> "Trajectory":
        """A trajectory from derived pieces (:meth:`derive`, one per chunk), concatenated."""
        model = mech.model
        cat = {f: np.concatenate([p[f] for p in pieces]) for f in _ROW_FIELDS}
        rows = {key: np.concatenate([p["rows"][key] for p in pieces]) for key in pieces[0]["rows"]}
        from .. import __version__
        from .forces import describe

        attrs = {
            "model": json.dumps({"name": model.name, "parameters": dict(model.parameters), **model.to_data()},
                                default=repr),
            "model_key": model.key, "method": method.name, "dt": meta["dt"], "status": status, "message": message,
            "routhlab_version": __version__, "p": meta["p"], "save_every": meta["save_every"], "steps_done": steps_done,
            "nsteps": meta["nsteps"], "order": method.order, "symmetric": int(method.symmetric),
            "symplectic": int(method.symplectic), "tol": meta.get("tol", 0.0),
            "force": describe(meta.get("force")),
        }
        if "definition" in meta:        # what a resumed run must repeat (simulate._DEFINITION)
            attrs["definition"] = json.dumps(meta["definition"])
        for key in ("energy_scale", "energy_start", "start_radius"):
            if key in meta:
                attrs[key] = float(meta[key])
        return cls(cat["time"], cat["x"], cat["xdot"], cat["nu"], cat["nu_dot"], cat["energy"], cat["momentum"],
                   status, message, method.name, meta["dt"], tuple(model.coordinates), attrs, checkpoint, rows,
                   cat["work"], cat["force"])

    @classmethod
    def from_states(cls, mech, method, meta, cat, status, message, steps_done, checkpoint) -> "Trajectory":
        """A trajectory from the integrator's own variables (one piece)."""
        return cls.build(mech, method, meta, [cls.derive(mech, meta, cat)], status, message, steps_done, checkpoint)

    def _dataset(self):
        import xarray as xr

        coords = {"time": self.time, "coord": list(self.coordinates)}
        n = len(self.coordinates)
        nt = len(self.time)
        data = {
            "x": (("time", "coord"), self.x), "xdot": (("time", "coord"), self.xdot), "nu": ("time", self.nu),
            "nu_dot": ("time", self.nu_dot), "energy": ("time", self.energy), "momentum": ("time", self.momentum),
            "work": ("time", self.work if self.work is not None else np.zeros(nt)),
            "force": (("time", "coord"), self.force if self.force is not None else np.zeros((nt, n))),
        }
        for key, v in self.rows.items():
            if key in ("time", "x", "nu"):
                continue
            dim = "coord" if key == "y" else "qcoord"
            data[f"state_{key}"] = (("time", dim), v)
        for key, v in self.checkpoint.items():
            v = np.atleast_1d(v)
            dim = {1: "one", n: "coord", n + 1: "qcoord"}.get(len(v), f"{key}_size")
            data[f"checkpoint_{key}"] = ((dim,), v)
        return xr.Dataset(data, coords=coords, attrs={k: v for k, v in self.attrs.items()})

    def to_netcdf(self, path) -> Path:
        """Write the trajectory (and its checkpoint) to netCDF atomically."""
        path = Path(path)
        _write(self._dataset(), path)
        return path

    # ---------------------------------------------------------------- chunked files
    @staticmethod
    def parts_dir(path) -> Path:
        path = Path(path)
        return path.with_name(path.name + ".parts")

    def write_part(self, path, index: int) -> None:
        """This trajectory (one chunk's new rows) as part ``index`` of the run file ``path``."""
        d = self.parts_dir(path)
        d.mkdir(parents=True, exist_ok=True)
        arrays = {f: getattr(self, f) for f in _ROW_FIELDS}
        arrays.update({f"rows_{k}": v for k, v in self.rows.items()})
        arrays.update({f"checkpoint_{k}": np.atleast_1d(v) for k, v in self.checkpoint.items()})
        arrays["attrs"] = np.array(json.dumps({**self.attrs, "method": self.method, "coordinates": list(self.coordinates)},
                                              default=float))
        from ..integrity import array_checksum, umask_mode
        arrays["sha256"] = np.array(array_checksum(arrays))
        fd, tmp = tempfile.mkstemp(dir=d, suffix=".npz.tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, **arrays)
            umask_mode(tmp)
            os.replace(tmp, d / f"part-{index:06d}.npz")
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)

    def write_merged(self, path, parts_merged: int) -> Path:
        """Write the whole run to ``path`` (recording that parts up to ``parts_merged`` are in it),
        then remove the parts."""
        path = Path(path)
        ds = self._dataset()
        ds.attrs["parts_merged"] = int(parts_merged)
        _write(ds, path)
        d = self.parts_dir(path)
        if d.is_dir():
            shutil.rmtree(d, ignore_errors=True)
        return path


def _write(ds, path: Path) -> None:
    from ..integrity import stamp, umask_mode

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    os.close(fd)
    try:
        stamp(ds).to_netcdf(tmp, engine="scipy")
        umask_mode(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _read(path) -> Trajectory:
    import xarray as xr

    from ..integrity import verify

    with xr.open_dataset(path, engine="scipy") as ds:
        ds = ds.load()
    verify(ds, path)
    attrs = dict(ds.attrs)
    rows = {"time": ds["time"].values}
    if "state_y" in ds:
        rows.update(x=ds["x"].values, y=ds["state_y"].values, nu=ds["nu"].values)
    elif "state_q" in ds:
        rows.update(q=ds["state_q"].values, pi=ds["state_pi"].values)
    ck = {k[len("checkpoint_"):]: ds[k].values for k in ds.data_vars if k.startswith("checkpoint_")}
    nt = ds.sizes["time"]
    work = ds["work"].values if "work" in ds else np.zeros(nt)
    force = ds["force"].values if "force" in ds else np.zeros((nt, ds.sizes["coord"]))
    return Trajectory(ds["time"].values, ds["x"].values, ds["xdot"].values, ds["nu"].values, ds["nu_dot"].values,
                      ds["energy"].values, ds["momentum"].values, attrs["status"], attrs["message"], attrs["method"],
                      float(attrs["dt"]), tuple(str(c) for c in ds["coord"].values), attrs, ck, rows, work, force)


def _read_part(path) -> Trajectory:
    from ..integrity import CorruptFileError, array_checksum

    try:
        with np.load(path) as z:
            a = {k: z[k] for k in z.files}
    except Exception as exc:        # a damaged zip (its own CRC), a cut file
        raise CorruptFileError(f"{path}: cannot be read ({type(exc).__name__}: {exc}); the part is damaged — start "
                               "the run again") from None
    want = a.pop("sha256", None)
    if want is not None and array_checksum(a) != str(want):
        raise CorruptFileError(f"{path}: its contents do not match the checksum written with them; the part is "
                               "damaged — start the run again")
    attrs = json.loads(str(a.pop("attrs")))
    rows = {k[len("rows_"):]: v for k, v in a.items() if k.startswith("rows_")}
    ck = {k[len("checkpoint_"):]: v for k, v in a.items() if k.startswith("checkpoint_")}
    return Trajectory(a["time"], a["x"], a["xdot"], a["nu"], a["nu_dot"], a["energy"], a["momentum"], attrs["status"],
                      attrs["message"], attrs["method"], float(attrs["dt"]), tuple(attrs.pop("coordinates")), attrs,
                      ck, rows, a["work"], a["force"])


def _part_index(p: Path) -> int:
    return int(p.name.split("-")[1].split(".")[0])


def load_trajectory(path) -> Trajectory:
    """Read a trajectory written by :meth:`Trajectory.to_netcdf` or by a file-backed run:
    ``path`` plus its unmerged parts (an interrupted run), as one trajectory."""
    path = Path(path)
    base = _read(path) if path.is_file() else None
    merged = int(base.attrs.get("parts_merged", 0)) if base is not None else 0
    d = Trajectory.parts_dir(path)
    parts = sorted((p for p in d.glob("part-*.npz") if _part_index(p) > merged), key=_part_index) if d.is_dir() else []
    if base is None and not parts:
        raise FileNotFoundError(f"load_trajectory({str(path)!r}): no such run file")
    pieces = ([base] if base is not None else []) + [_read_part(p) for p in parts]
    if len(pieces) == 1:
        return pieces[0]
    last = pieces[-1]
    cat = {f: np.concatenate([getattr(p, f) for p in pieces]) for f in _ROW_FIELDS}
    rows = {k: np.concatenate([p.rows[k] for p in pieces]) for k in last.rows}
    attrs = dict(last.attrs)
    attrs["parts_merged"] = merged
    return Trajectory(cat["time"], cat["x"], cat["xdot"], cat["nu"], cat["nu_dot"], cat["energy"], cat["momentum"],
                      last.status, last.message, last.method, last.dt, last.coordinates, attrs, last.checkpoint, rows,
                      cat["work"], cat["force"])
