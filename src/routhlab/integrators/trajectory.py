"""What a simulation returns: states, reconstructed ν, energy, momentum, status; netCDF files."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Trajectory", "load_trajectory"]


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated trajectory (arrays over saved times).

    time, x (time×n), xdot, nu, nu_dot, energy, momentum; status ("ok", "newton failed",
    "singular metric", "non-finite state", "interrupted"), message, method name, dt; attrs
    (the file attributes); checkpoint (the exact integrator state for resuming).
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

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def raw_rows(self) -> dict:
        """The integrator's own saved variables ((x, y, ν) or (q, π)) and times."""
        return {k: np.array(v) for k, v in self.rows.items()}

    @classmethod
    def from_states(cls, mech, method, meta, cat, status, message, steps_done, checkpoint):
        model = mech.model
        k, P = mech.kernels, mech.P
        n = model.n
        p = meta["p"]
        nt = len(cat["time"])
        if "x" in cat:
            X, Y, NU = cat["x"], cat["y"], cat["nu"]
            XD, NUD, E = np.empty((nt, n)), np.empty(nt), np.empty(nt)
            h, A, g = np.empty((n, n)), np.empty(n), np.empty(n)
            M = np.empty((n + 1, n + 1))
            for i in range(nt):
                xi = np.ascontiguousarray(X[i])
                Vp = k.reduced_basic(xi, P, p, h, A, g)
                z = Y[i] - p * A
                XD[i] = np.linalg.solve(h, z)
                E[i] = 0.5 * z @ XD[i] + Vp
                k.metric(xi, P, M)
                NUD[i] = (p - np.delete(M[:, 1], 1) @ XD[i]) / M[1, 1]
            mom = np.full(nt, p)
            rows = {"time": cat["time"], "y": Y, "x": X, "nu": NU}
        else:
            Q, PI = cat["q"], cat["pi"]
            X = np.delete(Q, 1, axis=1)
            NU = Q[:, 1]
            XD, NUD, E = np.empty((nt, n)), np.empty(nt), np.empty(nt)
            M = np.empty((n + 1, n + 1))
            for i in range(nt):
                xi = np.ascontiguousarray(X[i])
                k.metric(xi, P, M)
                qd = np.linalg.solve(M, PI[i])
                XD[i] = np.delete(qd, 1)
                NUD[i] = qd[1]
                E[i] = 0.5 * PI[i] @ qd + k.potential(xi, P)
            mom = PI[:, 1].copy()
            rows = {"time": cat["time"], "q": Q, "pi": PI}
        from .. import __version__

        attrs = {
            "model": json.dumps({"name": model.name, "parameters": dict(model.parameters), **model.to_data()},
                                default=repr),
            "model_key": model.key, "method": method.name, "dt": meta["dt"], "status": status, "message": message,
            "routhlab_version": __version__, "p": p, "save_every": meta["save_every"], "steps_done": steps_done,
            "nsteps": meta["nsteps"], "order": method.order, "symmetric": int(method.symmetric),
            "symplectic": int(method.symplectic),
        }
        return cls(np.asarray(cat["time"], float), X, XD, NU, NUD, E, mom, status, message, method.name,
                   meta["dt"], tuple(model.coordinates), attrs, checkpoint, rows)

    def to_netcdf(self, path) -> Path:
        """Write the trajectory (and its checkpoint) to netCDF atomically."""
        import xarray as xr

        path = Path(path)
        coords = {"time": self.time, "coord": list(self.coordinates)}
        data = {
            "x": (("time", "coord"), self.x), "xdot": (("time", "coord"), self.xdot), "nu": ("time", self.nu),
            "nu_dot": ("time", self.nu_dot), "energy": ("time", self.energy), "momentum": ("time", self.momentum),
        }
        for key, v in self.rows.items():
            if key in ("time", "x", "nu"):
                continue
            dim = "coord" if key == "y" else "qcoord"
            data[f"state_{key}"] = (("time", dim), v)
        for key, v in self.checkpoint.items():
            v = np.atleast_1d(v)
            dim = {1: "one", self.x.shape[1]: "coord", self.x.shape[1] + 1: "qcoord"}.get(len(v), f"{key}_size")
            data[f"checkpoint_{key}"] = ((dim,), v)
        ds = xr.Dataset(data, coords=coords, attrs={k: v for k, v in self.attrs.items()})
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".nc.tmp")
        os.close(fd)
        try:
            ds.to_netcdf(tmp, engine="scipy")
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        return path


def load_trajectory(path) -> Trajectory:
    """Read a trajectory written by :meth:`Trajectory.to_netcdf`."""
    import xarray as xr

    with xr.open_dataset(path, engine="scipy") as ds:
        ds = ds.load()
    attrs = dict(ds.attrs)
    rows = {"time": ds["time"].values}
    if "state_y" in ds:
        rows.update(x=ds["x"].values, y=ds["state_y"].values, nu=ds["nu"].values)
    elif "state_q" in ds:
        rows.update(q=ds["state_q"].values, pi=ds["state_pi"].values)
    ck = {k[len("checkpoint_"):]: ds[k].values for k in ds.data_vars if k.startswith("checkpoint_")}
    return Trajectory(ds["time"].values, ds["x"].values, ds["xdot"].values, ds["nu"].values, ds["nu_dot"].values,
                      ds["energy"].values, ds["momentum"].values, attrs["status"], attrs["message"], attrs["method"],
                      float(attrs["dt"]), tuple(str(c) for c in ds["coord"].values), attrs, ck, rows)
