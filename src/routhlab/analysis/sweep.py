"""Parameter sweeps on Dask: a grid of builder parameters, split into rectangular blocks, each
block run by a worker; the result is a gridded atlas — every swept parameter a dimension with its
values, so ``atlas.sel(hinge_mass=0.1, length=0.005)`` works — written as netCDF-4 (``.nc``) or
as a Zarr store (``.zarr``).

- ``scheduler=None``: an embedded ``LocalCluster`` (worker processes = cores, one thread
  each); ``"tcp://host:port"``: an existing cluster; ``"serial"``: in this process (the
  baseline and the reference for tests).
- Blocks are rectangular pieces of the grid (the last axes whole first), sized to amortise the
  per-worker start (each worker compiles a model's kernels once or loads them from the disk
  cache) and, for equilibria, to let grid continuation warm-start Newton (a block's points run
  in grid order, the last axis fastest).
- ``.zarr``: the store's arrays are created first, chunked exactly by the blocks; each task writes
  its own region (no merge step) and then marks it in ``point_done``; ``resume=True`` runs the
  blocks not marked. Every Zarr chunk carries a CRC-32C checksum.
- ``.nc``: each block is written atomically to its own netCDF file in ``OUT.chunks/`` and the
  blocks are merged into the atlas at the end (netCDF-4 has no safe concurrent writers);
  ``resume=True`` skips the blocks whose files are complete; the merge checks that every grid
  point appears exactly once.
- Nothing lost: a worker that dies has its block re-run by the scheduler (a rename or a region
  rewrite makes a re-run overwrite, never duplicate).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..integrity import CorruptFileError, output_lock, verify, write_atomic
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
                if not (math.isfinite(a) and math.isfinite(b)):
                    raise SweepError(f"--param {text!r}: START and STOP must be finite numbers")
                if c < 1:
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
         "format": 2}
    d["id"] = hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]
    return d


def block_shape(shape: tuple, chunk_size: int) -> tuple:
    """The largest block of at most ``chunk_size`` points that takes the last axes whole first."""
    b, budget = [], int(chunk_size)
    for n in reversed(shape):
        if budget >= n:
            b.append(n)
            budget //= n
        else:
            b.append(max(1, budget))
            budget = 1
    return tuple(reversed(b))


def blocks(shape: tuple, chunk_size: int) -> list[tuple]:
    """The grid's blocks in order, each a tuple of (start, stop) per axis."""
    import itertools
    bs = block_shape(shape, chunk_size)
    starts = [range(0, n, b) for n, b in zip(shape, bs)]
    return [tuple((s0, min(s0 + b, n)) for s0, b, n in zip(st, bs, shape)) for st in itertools.product(*starts)]


def block_points(pts: list[dict], shape: tuple, region) -> list[dict]:
    """The grid points of one block, in grid order."""
    idx = np.arange(len(pts)).reshape(shape)[tuple(slice(a, b) for a, b in region)].ravel()
    return [pts[i] for i in idx]


def _chunk_path(root: Path, k: int) -> Path:
    return root / f"chunk-{k:05d}.nc"


def run_chunk(definition: dict, k: int, points: list[dict], root: str) -> str:
    """Compute block ``k`` and write it atomically to its own netCDF file; returns the file name.
    (Runs on a worker.)"""
    from ..ncfile import write
    task = TASKS[definition["task"]]
    t0 = time.perf_counter()
    data = task(definition["spec"], points, dict(definition["options"]))
    wall = time.perf_counter() - t0
    ds = _to_dataset(data, points, definition)
    ds.attrs.update({"chunk": k, "complete": 1, "sweep_id": definition["id"], "wall_s": wall,
                     "worker_pid": os.getpid()})
    path = _chunk_path(Path(root), k)
    write(path, ds)
    return path.name


def run_region(definition: dict, k: int, points: list[dict], store: str, region) -> int:
    """Compute block ``k`` and write it into its own region of the Zarr store, then mark the
    region done. (Runs on a worker.)"""
    task = TASKS[definition["task"]]
    data = task(definition["spec"], points, dict(definition["options"]))
    ds = _grid(_to_dataset(data, points, definition), definition, region)
    reg = {name: slice(a, b) for (name, _), (a, b) in zip(definition["params"], region)}
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")         # zarr's note that its string dtype is not yet in the v3 spec
        ds.drop_vars(list(ds.coords)).to_zarr(store, region=reg, consolidated=False)
        names = [n for n, _ in definition["params"]]
        shape = tuple(b - a for a, b in region)
        done = xr_dataset({"point_done": (names, np.ones(shape, np.int8))})
        done.to_zarr(store, region=reg, consolidated=False)
    return k


def xr_dataset(vars_, coords=None, attrs=None):
    import xarray as xr
    return xr.Dataset(vars_, coords=coords, attrs=attrs)


#: the trailing dimensions of each task variable (the first is always "point")
_DIMS = {**{v: ("slot",) for v in ("label", "orbital_rate", "momentum", "verdict", "max_real_part",
                                   "min_hessian_eigenvalue")},
         "x": ("slot", "coordinate"), "spectrum_real": ("slot", "mode"), "spectrum_imag": ("slot", "mode"),
         "verdict_by_label": ("paper_label",), "x_e": ("coordinate",),
         **{v: ("member",) for v in ("max_deviation", "energy_error", "ftle", "ok")}}


def _to_dataset(data: dict, points: list[dict], definition: dict):
    """A block's results along ``point`` (the grid's flat index)."""
    vars_ = {}
    for name, arr in data.items():
        arr = np.asarray(arr)
        if arr.dtype == object or arr.dtype.kind in "SU":
            arr = np.array([v.decode() if isinstance(v, bytes) else str(v) for v in arr.ravel()],
                           dtype=object).reshape(arr.shape)
        if arr.dtype == bool:
            arr = arr.astype(np.int8)
        dims = ["point", *_DIMS.get(name, [f"{name}_dim{j}" for j in range(1, arr.ndim)])]
        vars_[name] = (dims, arr)
    coords = {"point": np.array([p["_index"] for p in points], np.int64)}
    for pname, _ in definition["params"]:
        vars_[f"param_{pname}"] = (["point"], np.array([p[pname] for p in points], float))
    return xr_dataset(vars_, coords=coords)


def _grid(ds, definition: dict, region=None):
    """Results along ``point`` (in grid order over ``region``, default the whole grid) → along the
    swept parameters, with their values as coordinates."""
    names = [n for n, _ in definition["params"]]
    axes = [np.asarray(v, float) for _, v in definition["params"]]
    region = region or [(0, len(a)) for a in axes]
    shape = tuple(b - a for a, b in region)
    vars_ = {}
    for v in ds.data_vars:
        if v.startswith("param_"):
            continue
        a = ds[v].values
        vars_[v] = ([*names, *ds[v].dims[1:]], a.reshape(shape + a.shape[1:]))
    coords = {n: (n, ax[a:b]) for n, ax, (a, b) in zip(names, axes, region)}
    return xr_dataset(vars_, coords=coords, attrs=dict(ds.attrs))


def _flags(names) -> dict:
    return {"flag_values": np.arange(-1, len(names), dtype=np.int8),
            "flag_meanings": " ".join(["absent"] + [n.replace(" ", "_") for n in names])}


def _annotate(ds, definition: dict):
    """CF-1.10 attributes: long_name and units on every variable, verdicts as flags."""
    from ..ncfile import CONVENTIONS, cf
    from .tasks import build_model
    builder = definition["spec"]["builder"]
    for n, _ in definition["params"]:
        ds[n].attrs.update(cf(f"{n} (keyword of {builder}, swept)" if n not in ("radius", "momentum") else
                              f"orbit {n} (swept)", "1"))
    flags = _flags(VERDICTS)
    meta = {
        "n_equilibria": cf("number of relative equilibria found at the grid point", "1"),
        "status": cf("what happened at the grid point: ok, or the error"),
        "label": cf("family of each equilibrium found (x1…x5 for the hinged pair; empty slot: '')"),
        "x": cf("configuration of each equilibrium (r, attitude, shape…)", "1",
                comment="r in the model's length unit, angles in rad"),
        "orbital_rate": cf("orbital rate ω of each equilibrium", "rad", comment="per unit of time"),
        "momentum": cf("angular momentum p of each equilibrium", "1"),
        "verdict": cf("verdict of each equilibrium (routhlab.stability.linear.VERDICTS)", **flags),
        "max_real_part": cf("largest real part of the linearised spectrum", "1", comment="per unit of time"),
        "min_hessian_eigenvalue": cf("smallest eigenvalue of the amended potential's Hessian", "1"),
        "spectrum_real": cf("real parts of the linearised spectrum", "1"),
        "spectrum_imag": cf("imaginary parts of the linearised spectrum", "1"),
        "verdict_by_label": cf("verdict of each paper family (the least stable member)", **flags),
        "x_e": cf("the equilibrium perturbed", "1"),
        "max_deviation": cf("largest deviation of each member from the equilibrium (|δr|/r, |δangle|)", "1"),
        "energy_error": cf("relative energy error of each member at the end", "1"),
        "ftle": cf("finite-time Lyapunov exponent of each member", "1", comment="per unit of time"),
        "ok": cf("whether the member ran to the end", flag_values=np.array([0, 1], np.int8),
                 flag_meanings="failed ok"),
        "point_done": cf("whether the grid point has been computed", flag_values=np.array([0, 1], np.int8),
                         flag_meanings="pending computed"),
    }
    for v in ds.data_vars:
        ds[v].attrs.update(meta.get(v, cf(v, "1")))
    if "coordinate" in ds.dims:
        ds.coords["coordinate"] = ("coordinate", list(build_model(definition["spec"], {}).coordinates))
    if "paper_label" in ds.dims:
        ds.coords["paper_label"] = ("paper_label", list(LABELS))
    from .. import __version__
    import shlex
    import sys
    ds.attrs.update({"Conventions": CONVENTIONS, "title": f"routhlab atlas: {definition['task']} of {builder} over "
                     + " × ".join(n for n, _ in definition["params"]),
                     "source": f"routhlab {__version__}", "routhlab_kind": f"atlas-{definition['task']}",
                     "sweep": json.dumps(definition), "verdicts": json.dumps(VERDICTS),
                     "paper_labels": json.dumps(LABELS), "command": shlex.join(sys.argv)})
    return ds


def _complete(path: Path, sweep_id: str) -> bool:
    from ..ncfile import read
    try:
        ds = read(path)     # the checksum verified: a damaged chunk is not complete, --resume computes it again
        return int(ds.attrs.get("complete", 0)) == 1 and ds.attrs.get("sweep_id") == sweep_id
    except Exception:
        return False


#: why a script must guard its sweep() call, and how
GUARD = ("Dask's local worker processes start by importing your script again (the 'spawn' start method), "
         "and a sweep() at its top level then runs again in each of them. Put the call under\n"
         "    if __name__ == \"__main__\":\n"
         "        sweep(...)\n"
         "or use scheduler='serial' (in this process) or a running cluster (scheduler='tcp://…')")


_REAL = {"radius": "a finite number > 0", "momentum": "a finite non-zero number",
         "amplitude": "a finite number >= 0", "orbits": "a finite number > 0"}
_COUNT = {"members": 1, "segments": 1, "starts": 1, "refresh": 1, "steps_per_orbit": 1, "seed": 0}
_COUNT_MAX = {"members": 10**6, "segments": 10**6, "starts": 10**6, "steps_per_orbit": 10**6}


def _check_options(task: str, options: dict) -> None:
    """The task options, before anything is written: a NaN radius or an unknown method would
    otherwise fail at every grid point alike, after the whole sweep has run."""
    for name, v in options.items():
        if name in _REAL:
            ok = not isinstance(v, bool) and isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(v)
            ok = ok and {"radius": v > 0, "momentum": v != 0, "amplitude": v >= 0, "orbits": v > 0}[name]
            if not ok:
                raise SweepError(f"sweep({name}={v!r}): must be {_REAL[name]}")
        elif name in _COUNT:
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < _COUNT[name]:
                raise SweepError(f"sweep({name}={v!r}): must be a whole number >= {_COUNT[name]}")
            if v > _COUNT_MAX.get(name, math.inf):
                raise SweepError(f"sweep({name}={v!r}): at most {_COUNT_MAX[name]:.0e} per grid point")
    if task == "ensemble":
        steps = options.get("orbits", 100) * options.get("steps_per_orbit", 32)
        if not steps <= 1e9:
            raise SweepError(f"sweep(orbits={options.get('orbits', 100)!r}): {steps:.3g} steps per member (at "
                             f"{options.get('steps_per_orbit', 32)} a orbit); at most 1e9 — fewer orbits")
        from ..integrators.methods import get_method
        try:
            get_method(options.get("method", "midpoint"))
        except ValueError as exc:
            raise SweepError(str(exc).replace("simulate(", "sweep(")) from None
        label = options.get("equilibrium", "")
        if not isinstance(label, str) or (not label and "equilibrium" in options):
            raise SweepError(f"sweep(equilibrium={label!r}): give the label of a relative equilibrium (x1…x5 for "
                             "the hinged pair, E1… otherwise, as `routhlab equilibria` lists them)")


def _spawned_reimport() -> bool:
    """Whether this is a worker process importing the user's script again (multiprocessing spawn):
    the top level of ``__mp_main__`` is running (a guarded script's sweep() in a worker is fine)."""
    import multiprocessing
    import sys
    if multiprocessing.parent_process() is None:
        return False
    f = sys._getframe(1)
    while f is not None:
        if f.f_code.co_name == "<module>" and f.f_globals.get("__name__") == "__mp_main__":
            return True
        f = f.f_back
    return False


SCHEDULER_TIMEOUT = 20.0     # seconds a --scheduler address has to answer Dask's handshake


def _unanswered(address: str, timeout: float) -> str | None:
    """Why no Dask scheduler can answer at a ``tcp://host:port`` (or ``tls://``) address, else None:
    the host refuses the connection or has no such name (at once: Dask's Client would retry a refused
    connection for its whole timeout), or it accepts a TCP connection but gives no Dask handshake within
    ``timeout`` seconds (Dask's Client, distributed 2026.11, bounds the connection by its timeout but not
    the handshake read after it, so a listener that never answers — a dashboard port, any other server —
    hung it for good). Any other address, or a connection that times out or fails otherwise: None, and
    Client reports it as before."""
    import asyncio
    import socket
    from concurrent.futures import ThreadPoolExecutor
    from urllib.parse import urlsplit

    try:
        u = urlsplit(address if "://" in address else f"tcp://{address}")     # Dask's default protocol
        host, port = u.hostname, u.port
    except ValueError:      # Client raised a bare "invalid literal for int()" here
        return "its port is not a number 0–65535: give tcp://HOST:PORT"
    if u.scheme not in ("tcp", "tls") or not host or port is None:
        return None
    try:
        socket.create_connection((host, port), timeout=2.0).close()
    except ConnectionRefusedError:
        return f"{host}:{port} refuses the connection: nothing listens on that port"
    except socket.gaierror as exc:
        return f"no host named {host!r} ({exc})"
    except OSError:             # a timeout or an unreachable network: let Client wait and decide
        return None

    async def shake():      # the TCP connection is there: only the handshake can take the time
        from distributed.comm import connect
        from distributed.security import Security
        comm = await asyncio.wait_for(connect(address, timeout=timeout,
                                              **Security().get_connection_args("client")), timeout)
        await comm.close()

    with ThreadPoolExecutor(1) as pool:         # its own event loop, also where the caller's runs (Jupyter)
        try:
            pool.submit(asyncio.run, shake()).result()
        except (asyncio.TimeoutError, TimeoutError):
            return f"it accepts a connection but gives no Dask handshake within {timeout:g} s"
        except Exception:       # anything else (TLS settings, a connection closed early): Client reports it
            return None
    return None


def sweep(model: Model, params, task: str = "equilibria", out: str | Path = "atlas.nc", *,
          chunk_size: int | None = None, scheduler: str | None = None, workers: int | None = None,
          resume: bool = False, progress=None, **options):
    if _spawned_reimport():
        raise SweepError(f"sweep() was called while a worker process imported the script that started the "
                         f"sweep. {GUARD}")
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
    _check_options(task, options)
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
    if workers is not None and not (isinstance(workers, int) and 1 <= workers <= 1024):
        raise SweepError(f"sweep(workers={workers!r}): must be a whole number from 1 to 1024 (one process each; "
                         f"this machine has {os.cpu_count()} cores)")
    if scheduler is not None and scheduler != "serial" and not (isinstance(scheduler, str)
                                                               and scheduler.startswith(("tcp://", "tls://", "inproc://"))):
        raise SweepError(f"sweep(scheduler={scheduler!r}): give 'serial' or the address of a Dask scheduler "
                         "(tcp://HOST:PORT)")
    pts = grid_points(params)
    nworkers = workers or os.cpu_count() or 1
    if chunk_size is None:   # independent of the worker count, so that --resume elsewhere finds the same chunks
        chunk_size = max(1, min(200, math.ceil(total / 16))) if task == "equilibria" else 1
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise SweepError(f"sweep(chunk_size={chunk_size!r}): must be a positive integer")
    definition = _definition(spec, params, task, options, chunk_size)
    out = Path(out)
    shape = tuple(len(p.values) for p in params)
    regions = blocks(shape, chunk_size)
    chunks = [block_points(pts, shape, r) for r in regions]
    zarr_out = out.suffix == ".zarr"
    if zarr_out:
        from ..extras import require
        require("zarr", f"an atlas written as a Zarr store (--out {out.name}; an .nc atlas needs nothing more)")
        todo = _zarr_prepare(out, definition, regions, resume)
    else:
        todo = _netcdf_prepare(out, definition, len(chunks), resume)
    root = Path(str(out) + ".chunks")

    def job(k):     # what one block's task is, for either output
        if zarr_out:
            return run_region, (definition, k, chunks[k], str(out), regions[k])
        return run_chunk, (definition, k, chunks[k], str(root))
    say = progress or (lambda done, n: None)
    say(len(chunks) - len(todo), len(chunks))
    t0 = time.perf_counter()
    if scheduler == "serial":
        for i, k in enumerate(todo):
            fn, args = job(k)
            fn(*args)
            say(len(chunks) - len(todo) + i + 1, len(chunks))
    elif todo:
        from ..extras import require
        dd = require("dask.distributed", "a parallel sweep (scheduler='serial' needs nothing more)")
        Client, LocalCluster, as_completed = dd.Client, dd.LocalCluster, dd.as_completed
        cluster = None
        if scheduler is None:
            try:
                cluster = LocalCluster(n_workers=nworkers, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", silence_logs=40)
            except RuntimeError as exc:     # "Nanny failed to start": most often an unguarded script
                raise SweepError(f"sweep: the local Dask cluster's worker processes did not start ({exc}). "
                                 f"If you called sweep() from a script: {GUARD}") from None
            client = Client(cluster)
        else:
            remedy = "start one (dask scheduler) or use --scheduler serial / leave it out for a local cluster"
            silent = _unanswered(scheduler, SCHEDULER_TIMEOUT)
            if silent:
                raise SweepError(f"--scheduler {scheduler}: no Dask scheduler answers there ({silent}); {remedy}")
            try:
                client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT:g}s")
            except (OSError, TimeoutError) as exc:
                raise SweepError(f"--scheduler {scheduler}: no Dask scheduler answers there within "
                                 f"{SCHEDULER_TIMEOUT:g} s ({type(exc).__name__}: {exc}); {remedy}") from None
        try:
            dist_def = dict(definition)
            dist_def["options"] = dict(definition["options"]) | {"threads": 1}
            futs = []
            for k in todo:
                fn, args = job(k)
                futs.append(client.submit(fn, dist_def, *args[1:], key=f"routhlab-{definition['id']}-{k}",
                                          pure=False, retries=2))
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
    info = {"wall_s": wall, "chunks_run": len(todo), "chunks": len(chunks)}
    if zarr_out:
        return _zarr_finish(out, definition, info)
    for f in root.glob("*.tmp"):          # left by a worker killed while writing; its chunk was re-run
        f.unlink()
    ds = _annotate(_grid(merge(root, definition, total), definition), definition)
    ds.attrs.update(info)
    from ..ncfile import write
    write(out, ds)
    return ds


def _netcdf_prepare(out: Path, definition: dict, nchunks: int, resume: bool) -> list[int]:
    """The chunk folder of a netCDF atlas made ready; the blocks still to run."""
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
    return [k for k in range(nchunks) if not (resume and _complete(_chunk_path(root, k), definition["id"]))]


_FILL = {"f": np.nan, "i": -1, "O": ""}


def _zarr_prepare(out: Path, definition: dict, regions, resume: bool) -> list[int]:
    """The Zarr store of an atlas: its arrays created (chunked by the blocks, filled with NaN, −1 or
    ''), or, with ``resume``, an existing store of the same sweep; the blocks still to run."""
    import shutil
    import warnings

    import xarray as xr
    import zarr
    from zarr.codecs import Crc32cCodec, ZstdCodec

    names = [n for n, _ in definition["params"]]
    if out.exists():
        try:
            attrs = dict(zarr.open_group(str(out), mode="r").attrs)
            old = json.loads(attrs["sweep"])
        except Exception:       # not a routhlab atlas: never deleted
            raise SweepError(f"--out {out}: exists and is not a routhlab atlas store; give a new --out (or remove "
                             "it yourself)") from None
        if old.get("id") == definition["id"] and resume:
            g = zarr.open_group(str(out), mode="r")
            if "point_done" not in g:       # killed while the store was being created
                shutil.rmtree(out)
                return _zarr_prepare(out, definition, regions, False)
            try:
                done = g["point_done"][...]
            except Exception:   # its chunk damaged: which points are done is unknown — all are computed again
                done = np.zeros(tuple(len(v) for _, v in definition["params"]), dtype=bool)
            data = [g[nm] for nm in g.array_keys()           # the arrays along the swept parameters
                    if tuple(getattr(g[nm].metadata, "dimension_names", None) or ())[:len(names)] == tuple(names)]
            todo = []
            for k, r in enumerate(regions):
                sel = tuple(slice(a, b) for a, b in r)
                if not done[sel].all():
                    todo.append(k)
                    continue
                try:            # a done region whose chunks do not read back (CRC-32C) is computed again
                    for arr in data:
                        arr[sel]
                except Exception:
                    todo.append(k)
            if todo:            # running again: not complete, and its checksum no longer holds
                ga = zarr.open_group(str(out), mode="a")
                ga.attrs["status"] = "running"
                if "sha256" in ga.attrs:
                    del ga.attrs["sha256"]
            return todo
        if resume:
            raise SweepError(f"--resume: {out} holds a different sweep (id {old.get('id')}, this one "
                             f"{definition['id']}); use a new --out or drop --resume to start over")
        shutil.rmtree(out)
    elif resume:
        pass        # nothing to resume: a fresh store
    task = TASKS[definition["task"]]
    empty = task(definition["spec"], [], dict(definition["options"]))      # the variables, their trailing shapes
    shape = tuple(len(v) for _, v in definition["params"])
    bshape = block_shape(shape, definition["chunk_size"])
    probe = _to_dataset({k: np.zeros((1,) + np.shape(v)[1:], np.asarray(v).dtype) for k, v in empty.items()},
                        [{"_index": 0, **{n: 0.0 for n in names}}], definition)
    probe = _annotate(_grid(probe, definition, [(0, 1)] * len(names)), definition)
    coords = xr.Dataset(coords={n: (n, np.asarray(v, float), probe[n].attrs) for n, v in definition["params"]},
                        attrs={**probe.attrs, "status": "running"})
    for c in ("coordinate", "paper_label"):
        if c in probe.coords:
            coords.coords[c] = probe.coords[c]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # zarr: "string dtype not yet in the v3 spec", "consolidated metadata"
        coords.to_zarr(str(out), mode="w", consolidated=False, zarr_format=3)
        g = zarr.open_group(str(out), mode="a")
        for v in list(probe.data_vars) + ["point_done"]:
            if v == "point_done":
                dims, dtype, trail, attrs = names, np.dtype(np.int8), (), _annotate(
                    xr.Dataset({"point_done": (names, np.zeros((1,) * len(names), np.int8))},
                               coords={n: [0.0] for n in names}), definition)["point_done"].attrs
                fill = 0
            else:
                var = probe[v]
                dims, dtype, trail, attrs = list(var.dims), var.dtype, var.shape[len(names):], dict(var.attrs)
                fill = _FILL[dtype.kind if dtype.kind in "fO" else "i"]
            attrs = {k: (a.tolist() if isinstance(a, np.ndarray) else a) for k, a in attrs.items()}
            g.create_array(v, shape=shape + tuple(trail), chunks=bshape + tuple(trail),
                           dtype=str if dtype.kind == "O" else dtype, fill_value=fill, dimension_names=dims,
                           attributes=attrs, compressors=[ZstdCodec(level=3), Crc32cCodec()])
        zarr.consolidate_metadata(str(out))
    return list(range(len(regions)))


def _zarr_finish(out: Path, definition: dict, info: dict):
    """Every point computed (else SweepError), the run's attributes and checksum set, the metadata
    consolidated; the atlas, loaded."""
    import warnings

    import xarray as xr
    import zarr

    from ..integrity import checksum
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g = zarr.open_group(str(out), mode="a")
        done = g["point_done"][...]
        if not done.all():
            raise SweepError(f"sweep: {int((done == 0).sum())} grid points of {out} were not computed; run again "
                             "with --resume")
        g.attrs.update({**info, "status": "complete"})
        try:
            ds = xr.open_dataset(str(out), engine="zarr", consolidated=False).load()
        except Exception as exc:
            raise SweepError(f"sweep: {out} cannot be read back ({type(exc).__name__}: {exc}); run again with "
                             "--resume (damaged blocks are recomputed)") from None
        g.attrs.update({"sha256": checksum(ds)})
        zarr.consolidate_metadata(str(out))
    return load_atlas(out)


def _atomic_text(path: Path, text: str) -> None:
    write_atomic(path, text)


def merge(root: Path, definition: dict, total: int):
    """All chunk files → one dataset ordered by grid point; every point exactly once."""
    import xarray as xr

    from ..ncfile import read
    parts = []
    for f in sorted(Path(root).glob("chunk-*.nc")):
        try:
            ds = read(f, check=False)
            if ds.attrs.get("sweep_id") != definition["id"]:
                continue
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
    return ds.sortby("point")


def load_atlas(path: str | Path, partial: bool = False):
    """An atlas (``.nc`` or ``.zarr``), loaded and its checksum verified; atlases of routhlab 0.1
    (along ``point``) come back gridded. A Zarr store whose sweep did not finish is refused unless
    ``partial`` (then ``point_done`` says which points are computed)."""
    import warnings

    import xarray as xr
    path = Path(path)
    if path.is_dir():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                ds = xr.open_dataset(str(path), engine="zarr").load()     # no dask needed
            except Exception as exc:    # a chunk whose CRC-32C fails, a damaged or missing array
                raise CorruptFileError(f"{path}: cannot be read ({type(exc).__name__}: {exc}); the store is damaged "
                                       "— run the sweep again with --resume (damaged blocks are recomputed)") from None
        if not partial and (ds.attrs.get("status") != "complete" or not bool(ds["point_done"].all())):
            n_done = int(ds["point_done"].sum()) if "point_done" in ds else 0
            raise SweepError(f"{path}: the sweep did not finish ({n_done} of {ds['point_done'].size if 'point_done' in ds else '?'} "
                             "grid points computed); run it again with --resume, or load_atlas(path, partial=True) "
                             "for the points done (pending points hold NaN / −1, see point_done)")
        if ds.attrs.get("status") == "complete":    # a partial store has no checksum yet (set when it completes)
            verify(ds, path)
    else:
        from ..ncfile import read
        ds = read(path)
    for v in list(ds.data_vars):
        if ds[v].dtype.kind in "ST" or (ds[v].dtype.kind == "O"):
            ds[v] = ds[v].astype(object).astype(str) if ds[v].dtype.kind != "S" else ds[v].astype(str)
    if "point" in ds.dims:          # routhlab 0.1: one row per grid point
        ds = _grid(ds.sortby("point"), json.loads(ds.attrs["sweep"]))
    return ds


def grid_of(ds, var: str):
    """A variable on the sweep grid: returns (axes dict {parameter: values}, array with the swept
    parameters first)."""
    d = json.loads(ds.attrs["sweep"])
    names = [n for n, _ in d["params"]]
    axes = {n: np.asarray(ds[n].values) for n in names}
    da = ds[var].transpose(*names, ...)
    return axes, da.values


sweep.__doc__ = _sweep.__doc__
