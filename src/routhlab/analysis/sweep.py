"""Parameter sweeps on Dask: a grid of builder parameters, split into chunks, each chunk run
by a worker and written to its own netCDF file, merged into one atlas.

- ``scheduler=None``: an embedded ``LocalCluster`` (worker processes = cores, one thread
  each); ``"tcp://host:port"``: an existing cluster; ``"serial"``: in this process (the
  baseline and the reference for tests).
- Chunks are contiguous runs of grid points (the last axis fastest), sized to amortise the
  per-worker start (each worker compiles a model's kernels once or loads them from the disk
  cache) and, for equilibria, to let grid continuation warm-start Newton.
- Nothing lost: a chunk file is written atomically (temporary file + rename) with the sweep's
  metadata; ``resume=True`` skips chunks whose files are complete; a worker that dies has its
  chunk re-run by the scheduler (the rename makes a re-run overwrite, never duplicate); the
  merge checks that every grid point appears exactly once.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..integrity import CorruptFileError, output_lock, stamp, umask_mode, verify, write_atomic
from ..model import Model
from ..model.builders import BUILDERS, builder_of
from ..paper import LABELS
from ..stability.linear import VERDICTS
from .tasks import TASKS


class SweepError(ValueError):
    """A sweep cannot run (bad grid, a different sweep in the output, a failed chunk)."""


@dataclass(frozen=True)
class Param:
    name: str
    values: tuple

    @classmethod
    def parse(cls, text: str) -> "Param":
        """``NAME=START:STOP:COUNT`` (linear), ``NAME=START:STOP:COUNT:log`` or ``NAME=v1,v2,…``."""
        if "=" not in text:
            raise SweepError(f"--param {text!r}: expected NAME=START:STOP:COUNT (e.g. hinge_mass=0.01:0.1:10)")
        name, rhs = text.split("=", 1)
        name = name.strip()
        try:
            if ":" in rhs:
                parts = rhs.split(":")
                if len(parts) not in (3, 4):
                    raise ValueError
                a, b, c = float(parts[0]), float(parts[1]), int(parts[2])
                if c < 1 or not (math.isfinite(a) and math.isfinite(b)):
                    raise ValueError
                if c > MAX_POINTS:
                    raise SweepError(f"--param {text!r}: {c} values; a sweep holds at most {MAX_POINTS} grid points "
                                     "(each a solve of its own) — split it into several sweeps")
                if len(parts) == 4 and parts[3] == "log":
                    if a <= 0 or b <= 0:
                        raise SweepError(f"--param {text!r}: a log grid needs positive ends")
                    vals = np.geomspace(a, b, c)
                elif len(parts) == 4:
                    raise ValueError
                else:
                    vals = np.linspace(a, b, c)
            else:
                vals = np.array([float(v) for v in rhs.split(",")])
        except SweepError:
            raise
        except ValueError:
            raise SweepError(f"--param {text!r}: expected NAME=START:STOP:COUNT[:log] with a positive integer COUNT, "
                             f"or NAME=v1,v2,…") from None
        return cls(name, tuple(float(v) for v in vals))


def _spec(model: Model) -> dict:
    if builder_of(model) is None:
        raise SweepError(f"sweep(model=...): sweeps vary builder keywords, and {model.name!r} was not made by a builder "
                         f"({sorted(BUILDERS)}); write the model file in builder form")
    def plain(v):
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if isinstance(v, (int, float, str, bool)) or v is None:
            return v
        return float(v)
    return {"builder": model.name, "parameters": {k: plain(v) for k, v in dict(model.parameters).items()}}


#: the largest grid a sweep takes (10⁹ points took 7 GB in 30 s before any work)
MAX_POINTS = 1_000_000


def grid_points(params: list[Param]) -> list[dict]:
    axes = [np.asarray(p.values) for p in params]
    mesh = np.meshgrid(*axes, indexing="ij")
    flat = [m.ravel() for m in mesh]
    return [{p.name: float(f[i]) for p, f in zip(params, flat)} | {"_index": i} for i in range(flat[0].size)]


def _definition(spec, params, task, opts, chunk_size):
    d = {"spec": spec, "params": [[p.name, list(p.values)] for p in params], "task": task,
         "options": {k: v for k, v in sorted(opts.items()) if k != "threads"}, "chunk_size": chunk_size,
         "format": 1}
    d["id"] = hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]
    return d


def _chunk_path(root: Path, k: int) -> Path:
    return root / f"chunk-{k:05d}.nc"


def run_chunk(definition: dict, k: int, points: list[dict], root: str) -> str:
    """Compute chunk ``k`` and write it atomically; returns the file name. (Runs on a worker.)"""
    task = TASKS[definition["task"]]
    t0 = time.perf_counter()
    data = task(definition["spec"], points, dict(definition["options"]))
    wall = time.perf_counter() - t0
    ds = _to_dataset(data, points, definition)
    ds.attrs.update({"chunk": k, "complete": 1, "sweep_id": definition["id"], "wall_s": wall,
                     "worker_pid": os.getpid()})
    path = _chunk_path(Path(root), k)
    fd, tmp = tempfile.mkstemp(dir=root, suffix=".tmp")
    os.close(fd)
    stamp(ds).to_netcdf(tmp, engine="scipy")
    umask_mode(tmp)
    os.replace(tmp, path)
    return path.name


#: the trailing dimensions of each task variable (the first is always "point")
_DIMS = {**{v: ("slot",) for v in ("label", "orbital_rate", "momentum", "verdict", "max_real_part",
                                   "min_hessian_eigenvalue")},
         "x": ("slot", "coordinate"), "spectrum_real": ("slot", "mode"), "spectrum_imag": ("slot", "mode"),
         "verdict_by_label": ("paper_label",), "x_e": ("coordinate",),
         **{v: ("member",) for v in ("max_deviation", "energy_error", "ftle", "ok")}}


def _to_dataset(data: dict, points: list[dict], definition: dict):
    import xarray as xr
    vars_ = {}
    for name, arr in data.items():
        arr = np.asarray(arr)
        if arr.dtype == object:
            width = max([len(str(v)) for v in arr.ravel()] + [1])
            arr = arr.astype(f"S{width}") if width else arr.astype("S1")
        if arr.dtype == bool:
            arr = arr.astype(np.int8)
        dims = ["point", *_DIMS.get(name, [f"{name}_dim{j}" for j in range(1, arr.ndim)])]
        vars_[name] = (dims, arr)
    coords = {"point": np.array([p["_index"] for p in points], np.int64)}
    for pname, _ in definition["params"]:
        vars_[f"param_{pname}"] = (["point"], np.array([p[pname] for p in points], float))
    return xr.Dataset(vars_, coords=coords)


def _complete(path: Path, sweep_id: str) -> bool:
    import xarray as xr
    try:
        with xr.open_dataset(path, engine="scipy") as ds:
            if not (int(ds.attrs.get("complete", 0)) == 1 and ds.attrs.get("sweep_id") == sweep_id):
                return False
            verify(ds.load(), path)     # a damaged chunk is not complete: --resume computes it again
            return True
    except Exception:
        return False


def sweep(model: Model, params, task: str = "equilibria", out: str | Path = "atlas.nc", *,
          chunk_size: int | None = None, scheduler: str | None = None, workers: int | None = None,
          resume: bool = False, progress=None, **options):
    with output_lock(out, "sweep"):     # one sweep per --out: a second is refused (two used to delete each other's chunks)
        return _sweep(model, params, task, out, chunk_size=chunk_size, scheduler=scheduler, workers=workers,
                      resume=resume, progress=progress, **options)


def _sweep(model: Model, params, task: str = "equilibria", out: str | Path = "atlas.nc", *,
           chunk_size: int | None = None, scheduler: str | None = None, workers: int | None = None,
           resume: bool = False, progress=None, **options):
    """Run ``task`` over the grid of ``params`` (Param objects or ``NAME=START:STOP:COUNT``).

    Writes ``out`` (the merged atlas, netCDF) and its chunks in ``out`` + ``.chunks/``; returns
    the atlas as an ``xarray.Dataset``. Task options: ``radius``/``momentum`` (the problem, unless
    swept), ``mode`` ("continuation" | "full"), ``starts``; for ``ensemble``: ``equilibrium``
    (label), ``members``, ``orbits``, ``amplitude``, ``method``, ``segments``, ``seed``.
    """
    if task not in TASKS:
        raise SweepError(f"sweep(task={task!r}): choose one of {sorted(TASKS)}")
    params = [p if isinstance(p, Param) else Param.parse(p) for p in params]
    if not params:
        raise SweepError("sweep: give at least one --param NAME=START:STOP:COUNT")
    names = [p.name for p in params]
    if len(set(names)) != len(names):
        raise SweepError(f"sweep: a parameter is given twice ({names})")
    spec = _spec(model)
    from ..equilibria.continuation import continuation_parameters
    allowed = continuation_parameters(model)
    for p in params:
        if p.name not in allowed:
            raise SweepError(f"--param {p.name}: not a parameter of {model.name}; choose from {allowed}")
    total = math.prod(len(p.values) for p in params)
    if total > MAX_POINTS:
        raise SweepError(f"sweep: the grid has {total} points ({' × '.join(str(len(p.values)) for p in params)}); at "
                         f"most {MAX_POINTS} — about {total / 20:.3g} s of work at 50 ms a point; split the sweep")
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise SweepError(f"sweep(workers={workers!r}): must be a whole number >= 1")
    pts = grid_points(params)
    nworkers = workers or os.cpu_count() or 1
    if chunk_size is None:   # independent of the worker count, so that --resume elsewhere finds the same chunks
        chunk_size = max(1, min(200, math.ceil(total / 16))) if task == "equilibria" else 1
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise SweepError(f"sweep(chunk_size={chunk_size!r}): must be a positive integer")
    definition = _definition(spec, params, task, options, chunk_size)
    out = Path(out)
    root = Path(str(out) + ".chunks")
    root.mkdir(parents=True, exist_ok=True)
    for f in root.glob("*.tmp"):        # left by a writer killed mid-chunk (this sweep holds the output lock)
        f.unlink(missing_ok=True)
    meta = root / "sweep.json"
    if meta.exists():
        old = json.loads(meta.read_text())
        if old.get("id") != definition["id"]:
            if not resume:
                for f in root.glob("chunk-*.nc"):
                    f.unlink()
            else:
                raise SweepError(f"--resume: {root} holds a different sweep (id {old.get('id')}, this one "
                                 f"{definition['id']}); use a new --out or drop --resume to start over")
    elif resume and any(root.glob("chunk-*.nc")):
        raise SweepError(f"--resume: {root} has chunks but no sweep.json; start over without --resume")
    if not resume:
        for f in root.glob("chunk-*.nc"):
            f.unlink()
    _atomic_text(meta, json.dumps(definition, indent=1))
    chunks = [pts[i:i + chunk_size] for i in range(0, total, chunk_size)]
    todo = [k for k in range(len(chunks)) if not (resume and _complete(_chunk_path(root, k), definition["id"]))]
    say = progress or (lambda done, n: None)
    say(len(chunks) - len(todo), len(chunks))
    t0 = time.perf_counter()
    if scheduler == "serial":
        for i, k in enumerate(todo):
            run_chunk(definition, k, chunks[k], str(root))
            say(len(chunks) - len(todo) + i + 1, len(chunks))
    elif todo:
        from ..extras import require
        dd = require("dask.distributed", "a parallel sweep (scheduler='serial' needs nothing more)")
        Client, LocalCluster, as_completed = dd.Client, dd.LocalCluster, dd.as_completed
        cluster = None
        if scheduler is None:
            cluster = LocalCluster(n_workers=nworkers, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=40)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise SweepError(f"--scheduler {scheduler}: no Dask scheduler answers there within 20 s "
                                 f"({type(exc).__name__}: {exc}); start one (dask scheduler) or use --scheduler "
                                 "serial / leave it out for a local cluster") from None
        try:
            dist_def = dict(definition)
            dist_def["options"] = dict(definition["options"]) | {"threads": 1}
            futs = [client.submit(run_chunk, dist_def, k, chunks[k], str(root), key=f"routhlab-{definition['id']}-{k}",
                                  pure=False, retries=2) for k in todo]
            done = len(chunks) - len(todo)
            for f in as_completed(futs):
                f.result()
                done += 1
                say(done, len(chunks))
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    wall = time.perf_counter() - t0
    for f in root.glob("*.tmp"):          # left by a worker killed while writing; its chunk was re-run
        f.unlink()
    ds = merge(root, definition, total)
    ds.attrs.update({"routhlab_kind": f"atlas-{task}", "sweep": json.dumps(definition), "wall_s": wall,
                     "chunks_run": len(todo), "chunks": len(chunks), "verdicts": json.dumps(VERDICTS),
                     "paper_labels": json.dumps(LABELS)})
    fd, tmp = tempfile.mkstemp(dir=out.parent if str(out.parent) else ".", suffix=".tmp")
    os.close(fd)
    stamp(ds).to_netcdf(tmp, engine="scipy")
    umask_mode(tmp)
    os.replace(tmp, out)
    return ds


def _atomic_text(path: Path, text: str) -> None:
    write_atomic(path, text)


def merge(root: Path, definition: dict, total: int):
    """All chunk files → one dataset ordered by grid point; every point exactly once."""
    import xarray as xr
    parts = []
    for f in sorted(Path(root).glob("chunk-*.nc")):
        with xr.open_dataset(f, engine="scipy") as ds:
            if ds.attrs.get("sweep_id") != definition["id"]:
                continue
            ds = ds.load()
        try:
            verify(ds, f)
        except CorruptFileError as exc:
            raise SweepError(f"merge: {exc}") from None
        parts.append(ds)
    if not parts:
        raise SweepError(f"merge: no chunk of sweep {definition['id']} in {root}")
    ds = xr.concat(parts, dim="point", data_vars="all", coords="minimal", join="outer", combine_attrs="drop")
    idx = ds["point"].values
    if len(idx) != total or len(np.unique(idx)) != total or set(idx.tolist()) != set(range(total)):
        missing = sorted(set(range(total)) - set(idx.tolist()))[:10]
        raise SweepError(f"merge: the chunks cover {len(np.unique(idx))} of {total} grid points "
                         f"({len(idx) - len(np.unique(idx))} duplicated; first missing: {missing})")
    ds = ds.sortby("point")
    for v in list(ds.data_vars):
        if ds[v].dtype.kind == "S":
            ds[v] = ds[v].astype(str)
    return ds


def load_atlas(path: str | Path):
    import xarray as xr
    with xr.open_dataset(path, engine="scipy") as ds:
        ds = ds.load()
    verify(ds, path)
    for v in list(ds.data_vars):
        if ds[v].dtype.kind == "S":
            ds[v] = ds[v].astype(str)
    return ds


def grid_of(ds, var: str):
    """Reshape a per-point variable onto the sweep grid: returns (axes dict, array)."""
    d = json.loads(ds.attrs["sweep"])
    axes = {name: np.array(vals) for name, vals in d["params"]}
    shape = tuple(len(v) for v in axes.values())
    a = ds[var].values
    return axes, a.reshape(shape + a.shape[1:])


sweep.__doc__ = _sweep.__doc__
