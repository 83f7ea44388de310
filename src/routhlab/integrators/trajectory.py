"""What a simulation returns: states, reconstructed ν, energy, momentum, the force and its work,
status; run files (netCDF-4, CF-1.10) written chunk by chunk.

A run file reads like a dataset written by hand: ``xr.open_dataset("run.nc")`` shows
``x(time, coord)``, ``xdot(time, coord)`` (``coord`` holds the coordinate names, so
``ds.x.sel(coord="alpha")``), ``nu``, ``nu_dot``, ``energy``, ``momentum`` (and ``work``,
``force(time, coord)`` when a force acts), each with ``long_name`` and ``units``; the run's definition (model as data, method as
the CLI spells it, dt, momentum, tolerances, version, command) as attributes. The integrator's
own saved variables and the resume checkpoint are the groups ``integrator`` and ``checkpoint``.

A file-backed run (``simulate(..., out="run.nc")``) writes each finished chunk once, as its own
small file in ``run.nc.parts/`` (NumPy ``.npz`` with its SHA-256, atomic: temporary file +
rename, ~0.3 ms), the journal of the run; ``run.nc`` is written after the first chunk and once
at the end, when the parts are merged into it and removed. The cost of the files per chunk is
constant (no whole-file rewrite per chunk); an interrupt at any instant leaves every finished
chunk on disk — an HDF5 file appended in place is not safe against a kill in the middle of an
append (docs/integrators.md "Run files") — and :func:`load_trajectory` reads ``run.nc`` plus any
parts not yet merged, as one trajectory. Run files of routhlab 0.1 (netCDF-3) still read.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import sys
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
            "command": shlex.join(sys.argv), "date_created": _now(),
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

    def _datasets(self):
        """The run as CF-1.10 datasets: the root (one variable per coordinate and rate, ν, ν̇,
        energy, momentum, and the force's work and components when a force acts), the group
        ``integrator`` (the scheme's own saved variables) and the group ``checkpoint`` (the exact
        state a resumed run continues from)."""
        import xarray as xr

        from ..ncfile import CONVENTIONS, cf

        names = list(self.coordinates)
        nt = len(self.time)
        T = "time in the model's units (√(L³/μ) for lengths L and μ as given; τ = ω̄t for a scaled model)"
        per = ", ".join(f"{c}: {'the model length unit' if c == 'r' else 'rad'}" for c in names)
        coords = {"time": ("time", self.time, cf("time", "1", "time", axis="T", comment=T)),
                  "coord": ("coord", names, cf("reduced coordinate (r, attitude, shape…)"))}
        data = {
            "x": (("time", "coord"), self.x, cf("reduced coordinates x = (r, attitude, shape…)", "1",
                                                comment=f"units by coordinate: {per}")),
            "xdot": (("time", "coord"), self.xdot, cf("rates of the reduced coordinates dx/dt", "1",
                                                      comment=f"units by coordinate: {per}, per unit of time")),
            "nu": ("time", self.nu, cf("true anomaly ν of the base point (cyclic)", "rad")),
            "nu_dot": ("time", self.nu_dot, cf("orbital rate dν/dt", "rad", comment="per unit of time")),
            "energy": ("time", self.energy, cf("total energy T + V", "1", comment="in the model's units")),
            "momentum": ("time", self.momentum,
                         cf("angular momentum p about the centre, recomputed from the saved state", "1",
                            comment="in the model's units; exact for the reduced schemes")),
        }
        if self.attrs.get("force", "{}") not in ("{}", "", None):
            data["work"] = ("time", self.work if self.work is not None else np.zeros(nt),
                            cf("work done by the force, the discrete integral of Q·dx/dt", "1"))
            data["force"] = (("time", "coord"), self.force if self.force is not None else np.zeros((nt, len(names))),
                             cf("generalised force Q on the reduced coordinates at the saved rows", "1"))
        attrs = {"Conventions": CONVENTIONS, "title": f"routhlab run: {_model_name(self.attrs)} by {self.method}",
                 "source": f"routhlab {self.attrs.get('routhlab_version', '')}",
                 "references": "Sanyal, Bloch & McClamroch, Dynamical Systems 19(4), 2004",
                 "routhlab_kind": "trajectory",
                 **{k: v for k, v in self.attrs.items() if k != "sha256"}}
        root = xr.Dataset(data, coords=coords, attrs=attrs)
        integ = {}
        qn = names[:1] + ["nu"] + names[1:]
        for key, v in self.rows.items():
            if key in ("time", "x", "nu"):
                continue
            dim = "coord" if key == "y" else "qcoord"
            what = {"y": "momenta conjugate to the reduced coordinates (the scheme's own variable)",
                    "q": "full configuration q = (r, ν, attitude, shape…)",
                    "pi": "momenta conjugate to q"}[key]
            integ[key] = (("time", dim), v, cf(what, "1"))
        icoords = {"coord": ("coord", names), "qcoord": ("qcoord", qn)}
        groups = {}
        if integ:
            used = {d for v in integ.values() for d in v[0]}
            groups["integrator"] = xr.Dataset(integ, coords={"time": coords["time"],
                                                               **{k: v for k, v in icoords.items() if k in used}},
                                              attrs={"long_name": "the integrator's own saved variables"})
        if self.checkpoint:
            ck = {}
            sizes = {len(names): "coord", len(qn): "qcoord"}
            for key, v in self.checkpoint.items():
                v = np.atleast_1d(np.asarray(v, dtype=float))
                if v.size == 1:
                    ck[key] = ((), v[0])
                else:
                    ck[key] = ((sizes.get(v.size, f"{key}_size"),), v)
            used = {d for v in ck.values() for d in v[0]}
            groups["checkpoint"] = xr.Dataset(ck, coords={k: v for k, v in icoords.items() if k in used},
                                              attrs={"long_name": "the exact integrator state after step steps_done "
                                                     "(what a resumed run continues from); not data",
                                                     "steps_done": int(self.attrs.get("steps_done", 0))})
        return root, groups

    def to_netcdf(self, path) -> Path:
        """Write the trajectory (and its checkpoint) to netCDF atomically."""
        from ..ncfile import write
        root, groups = self._datasets()
        return write(path, root, groups)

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
        from ..ncfile import write
        path = Path(path)
        root, groups = self._datasets()
        root.attrs["parts_merged"] = int(parts_merged)
        write(path, root, groups)
        d = self.parts_dir(path)
        if d.is_dir():
            shutil.rmtree(d, ignore_errors=True)
        return path


def _now() -> str:
    import datetime
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _model_name(attrs) -> str:
    try:
        return str(json.loads(attrs.get("model", "{}")).get("name", "a model"))
    except (ValueError, AttributeError):
        return "a model"


def _read(path) -> Trajectory:
    from ..ncfile import groups, is_netcdf3, read

    if is_netcdf3(path):
        return _read_netcdf3(path)
    ds = read(path)
    kind = str(ds.attrs.get("routhlab_kind", ""))
    if kind.startswith("atlas"):            # was a KeyError ('coord') from deep inside
        raise ValueError(f"load_trajectory({str(path)!r}): this is a routhlab atlas ({kind}), not a run; read it "
                         "with routhlab.analysis.load_atlas")
    if "coord" not in ds or "x" not in ds:
        raise ValueError(f"load_trajectory({str(path)!r}): not a routhlab run file (no x(time, coord)); it has "
                         f"{', '.join(map(str, ds.data_vars)) or 'no variables'}")
    present = groups(path)
    integ = read(path, "integrator") if "integrator" in present else None
    ckds = read(path, "checkpoint") if "checkpoint" in present else None
    attrs = dict(ds.attrs)
    names = [str(c) for c in ds["coord"].values]
    nt = ds.sizes["time"]
    x, xd = ds["x"].values, ds["xdot"].values
    rows = {"time": ds["time"].values}
    if integ is not None and "y" in integ:
        rows.update(x=x, y=integ["y"].values, nu=ds["nu"].values)
    elif integ is not None and "q" in integ:
        rows.update(q=integ["q"].values, pi=integ["pi"].values)
    ck = {k: np.atleast_1d(ckds[k].values) for k in ckds.data_vars} if ckds is not None else {}
    work = ds["work"].values if "work" in ds else np.zeros(nt)
    force = ds["force"].values if "force" in ds else np.zeros((nt, len(names)))
    return Trajectory(ds["time"].values, x, xd, ds["nu"].values, ds["nu_dot"].values, ds["energy"].values,
                      ds["momentum"].values, attrs["status"], attrs["message"], attrs["method"], float(attrs["dt"]),
                      tuple(names), attrs, ck, rows, work, force)


def _read_netcdf3(path) -> Trajectory:
    """A run file of routhlab 0.1 (netCDF-3: x(time, coord), state_* and checkpoint_* variables)."""
    from ..ncfile import read

    ds = read(path)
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
    if not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"load_trajectory(path={path!r}): the name of a run file (str or Path)")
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
