"""Sweeps on Dask (issue 7): a real LocalCluster (2 worker processes, TCP on loopback) gives the
serial result; a worker killed mid-sweep loses and duplicates nothing; an interrupted sweep
resumed gives the uninterrupted result; the paper-like corner reproduces the equilibria issue."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import routhlab as rl
from routhlab.analysis import LABELS, VERDICTS, Param, SweepError, grid_of, load_atlas, sweep

MODEL = dict(length=0.005, hinge_mass=0.05)
GRID = ["hinge_mass=0.01:0.1:4", "length=0.004:0.006:3"]


def same(a, b):
    assert a.sizes == b.sizes
    for v in a.data_vars:
        x, y = a[v].values, b[v].values
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), v
        else:
            assert (x == y).all(), v


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    d = tmp_path_factory.mktemp("serial")
    return sweep(rl.models.hinged_pair(**MODEL), GRID, "equilibria", d / "atlas.nc", scheduler="serial", radius=1.0)


def test_param_parsing_and_errors(tmp_path):
    assert Param.parse("hinge_mass=0:1:3").values == (0.0, 0.5, 1.0)
    assert Param.parse("length=1e-3:1e-1:3:log").values == pytest.approx((1e-3, 1e-2, 1e-1))
    assert Param.parse("mass[1]=1,2").values == (1.0, 2.0)
    for bad in ("hinge_mass", "hinge_mass=0:1", "hinge_mass=0:1:0", "x=a:b:c"):
        with pytest.raises(SweepError, match="--param"):
            Param.parse(bad)
    m = rl.models.hinged_pair(**MODEL)
    with pytest.raises(SweepError, match="not a parameter of hinged_pair"):
        sweep(m, ["stiffness=0:1:2"], "equilibria", tmp_path / "a.nc", scheduler="serial")
    with pytest.raises(SweepError, match="choose one of"):
        sweep(m, GRID, "lyapunov", tmp_path / "a.nc", scheduler="serial")


def test_serial_atlas_content(serial):
    ds = serial
    assert (ds.sizes["hinge_mass"], ds.sizes["length"]) == (4, 3) and ds.attrs["routhlab_kind"] == "atlas-equilibria"
    axes, V = grid_of(ds, "verdict_by_label")
    assert V.shape == (4, 3, len(LABELS))
    # with a hinge mass x1, x2, x3 are strict minima; x4 and x5 unstable (issue 3's verdicts)
    stable, unstable = VERDICTS.index("nonlinearly stable"), VERDICTS.index("unstable")
    assert (V[..., :3] == stable).all() and (V[..., 3:] == unstable).all()
    # every stored record is the library's own analysis at that point
    pt = {"hinge_mass": 0.07, "length": 0.006}
    here = ds.sel(hinge_mass=0.07, length=0.006, method="nearest")
    assert float(here["hinge_mass"]) == pytest.approx(0.07, abs=1e-15) and float(here["length"]) == 0.006
    eqs = rl.relative_equilibria(rl.models.hinged_pair(**pt), radius=1.0, samples=1)
    lab = list(here["label"].values)
    x2 = [e for e in eqs if e.family == "x2"][0]
    j = lab.index("x2")
    assert here["x"].values[j] == pytest.approx(x2.x, abs=1e-9)
    assert here["orbital_rate"].values[j] == pytest.approx(x2.orbital_rate, rel=1e-10)
    assert int(here["n_equilibria"]) == len(eqs)


def test_local_cluster_matches_serial(serial, tmp_path):
    ds = sweep(rl.models.hinged_pair(**MODEL), GRID, "equilibria", tmp_path / "atlas.nc", workers=2, radius=1.0)
    same(serial, ds)
    pids = {int(p) for p in load_worker_pids(tmp_path / "atlas.nc.chunks")}
    assert os.getpid() not in pids and len(pids) >= 1          # computed in worker processes


def load_worker_pids(root):
    import xarray as xr
    out = []
    for f in sorted(Path(root).glob("chunk-*.nc")):
        with xr.open_dataset(f) as c:
            out.append(c.attrs["worker_pid"])
    return out


def test_killed_worker_loses_nothing(tmp_path):
    from dask.distributed import Client, LocalCluster
    grid = ["hinge_mass=0.01:0.1:6", "length=0.004:0.006:4"]
    m = rl.models.hinged_pair(**MODEL)
    ref = sweep(m, grid, "equilibria", tmp_path / "ref.nc", scheduler="serial", radius=1.0, mode="full",
                starts=64, chunk_size=2)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=50)
    client = Client(cluster)
    try:
        pids = list(client.run(os.getpid).values())          # the worker processes (not their nannies)
        result = {}

        def run():
            result["ds"] = sweep(m, grid, "equilibria", tmp_path / "atlas.nc", scheduler=cluster.scheduler_address,
                                 radius=1.0, mode="full", starts=64, chunk_size=2)
        th = threading.Thread(target=run)
        th.start()
        root = tmp_path / "atlas.nc.chunks"
        t0 = time.time()
        while not list(root.glob("chunk-*.nc")) and time.time() - t0 < 120:
            time.sleep(0.05)
        os.kill(pids[0], signal.SIGKILL)
        killed_at = len(list(root.glob("chunk-*.nc")))
        th.join(300)
        assert not th.is_alive()
    finally:
        client.close()
        cluster.close()
    ds = result["ds"]
    assert killed_at < ds.attrs["chunks"]                      # the kill happened mid-sweep
    with pytest.raises(ProcessLookupError, match="No such process"):
        os.kill(pids[0], 0)
    assert (ds.sizes["hinge_mass"], ds.sizes["length"]) == (6, 4) and (ds["status"] == "ok").all()
    same(ref, ds)
    # a chunk's temporary file is gone once the sweep is back: removed at its end, or — when a duplicate
    # run of a chunk on the killed worker's replacement was cut off by the cluster's shutdown (seen
    # under load) — at the start of the next sweep on this output
    if list(root.glob("*.tmp")):
        again = sweep(m, grid, "equilibria", tmp_path / "atlas.nc", scheduler="serial", radius=1.0, mode="full",
                      starts=64, chunk_size=2, resume=True)
        assert again.attrs["chunks_run"] == 0
    assert not list(root.glob("*.tmp"))


def test_interrupted_sweep_resumes_identically(tmp_path):
    cmd = [sys.executable, "-m", "routhlab.cli", "sweep", "hinged-pair", "--length", "0.005", "--hinge-mass", "0.05",
           "--param", "hinge_mass=0.01:0.1:8", "--task", "equilibria", "--mode", "full", "--chunk-size", "1",
           "--scheduler", "serial", "--radius", "1"]
    full = subprocess.run(cmd + ["--out", str(tmp_path / "full.nc")], capture_output=True, text=True, timeout=600)
    assert full.returncode == 0, full.stderr
    out = tmp_path / "cut.nc"
    proc = subprocess.Popen(cmd + ["--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    root = Path(str(out) + ".chunks")
    t0 = time.time()
    while len(list(root.glob("chunk-*.nc"))) < 2 and time.time() - t0 < 300:
        time.sleep(0.02)
    proc.kill()
    proc.wait()
    done = len(list(root.glob("chunk-*.nc")))
    assert 2 <= done < 8 and not out.exists()
    res = subprocess.run(cmd + ["--out", str(out), "--resume"], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    a, b = load_atlas(tmp_path / "full.nc"), load_atlas(out)
    same(a, b)
    assert b.attrs["chunks_run"] == 8 - done
    # resuming into a different sweep is refused, with the reason
    bad = subprocess.run([c if c != "hinge_mass=0.01:0.1:8" else "hinge_mass=0.01:0.1:9" for c in cmd]
                         + ["--out", str(out), "--resume"], capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and "different sweep" in bad.stderr + bad.stdout


def test_paper_corner_reproduces_equilibria_verdicts(tmp_path):
    m = rl.models.hinged_pair(length=0.005, metric="paper")
    ds = sweep(m, ["hinge_mass=0,0.001,0.01"], "equilibria", tmp_path / "corner.nc", scheduler="serial", radius=1.0)
    axes, V = grid_of(ds, "verdict_by_label")
    eqs = rl.relative_equilibria(m, radius=1.0)
    want = {e.family: VERDICTS.index(e.verdict) for e in eqs}
    assert {lab: int(V[0, k]) for k, lab in enumerate(LABELS)} == want   # hinge mass 0: the paper's system
    assert V[0, 0] == VERDICTS.index("degenerate") and V[0, 1] == VERDICTS.index("nonlinearly stable")
    # any hinge mass regularises x1 and x3 into strict minima
    assert (V[1:, [0, 2]] == VERDICTS.index("nonlinearly stable")).all()


def test_ensemble_sweep_and_plots(tmp_path):
    from routhlab.analysis.plots import plot_atlas, plot_bifurcation, plot_ensemble
    m = rl.models.hinged_pair(**MODEL)
    opts = dict(equilibrium="x2", members=6, orbits=4, segments=2, amplitude=1e-4, radius=1.0)
    ds = sweep(m, ["hinge_mass=0.05,0.1"], "ensemble", tmp_path / "ens.nc", scheduler="serial", **opts)
    ds2 = sweep(m, ["hinge_mass=0.05,0.1"], "ensemble", tmp_path / "ens2.nc", scheduler="serial", **opts)
    same(ds, ds2)                                              # seeded per grid point
    assert ds["ok"].values.all()
    dev = ds["max_deviation"].values
    assert np.all(np.isfinite(dev)) and np.all(dev < 50 * 1e-4) and np.all(dev > 0)
    assert np.all(ds["energy_error"].values < 1e-6) and np.all(np.isfinite(ds["ftle"].values))
    plot_ensemble(ds, tmp_path / "h.png")
    at = sweep(m, GRID, "equilibria", tmp_path / "a.nc", scheduler="serial", radius=1.0)
    plot_atlas(at, "x1", mark={"hinge_mass": 0.05, "length": 0.005}, path=tmp_path / "a.png")
    one = sweep(m, ["hinge_mass=0.01:0.1:3"], "equilibria", tmp_path / "b.nc", scheduler="serial", radius=1.0)
    plot_bifurcation(one, path=tmp_path / "b.png")
    for f in ("h.png", "a.png", "b.png"):
        assert (tmp_path / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_sweep_errors_are_explained(tmp_path):
    from typer.testing import CliRunner
    from routhlab.cli import app
    base = ["sweep", "hinged-pair", "--out", str(tmp_path / "a.nc"), "--scheduler", "serial"]
    r = CliRunner().invoke(app, base + ["--param", "hinge_mass=0:1", "--task", "equilibria"])
    assert r.exit_code == 2 and "NAME=START:STOP:COUNT" in r.output
    r = CliRunner().invoke(app, base + ["--param", "hinge_mass=0:1:2", "--task", "chaos"])
    assert r.exit_code == 2 and "choose equilibria or ensemble" in r.output
    r = CliRunner().invoke(app, base + ["--param", "hinge_mass=0:1:2", "--mode", "fast"])
    assert r.exit_code == 2 and "continuation or full" in r.output


def test_gridded_atlas_opens_lazily_and_selects_without_load(serial, tmp_path):
    """Issue 14: every swept parameter is a dimension with its values; xr.open_dataset / xr.open_zarr
    open the atlas lazily and .sel works before anything is loaded; verdicts are CF flags."""
    import xarray as xr
    m = rl.models.hinged_pair(**MODEL)
    z = sweep(m, GRID, "equilibria", tmp_path / "atlas.zarr", scheduler="serial", radius=1.0)
    same(serial, z)                                            # the Zarr store holds the netCDF atlas's values
    nc_path = tmp_path / "atlas.nc"
    sweep(m, GRID, "equilibria", nc_path, scheduler="serial", radius=1.0)
    for ds in (xr.open_dataset(nc_path), xr.open_zarr(tmp_path / "atlas.zarr"),
               xr.open_dataset(tmp_path / "atlas.zarr", engine="zarr")):
        with ds:
            assert ds["hinge_mass"].dims == ("hinge_mass",) and ds["verdict"].dims == ("hinge_mass", "length", "slot")
            assert not ds["verdict_by_label"].variable._in_memory           # nothing read yet
            one = ds["verdict_by_label"].sel(hinge_mass=0.1, length=0.005)
            assert not one.variable._in_memory
            want = serial["verdict_by_label"].values[3, 1]
            np.testing.assert_array_equal(one.values, want)
            att = ds["verdict"].attrs
            meanings = att["flag_meanings"].split()
            assert list(np.asarray(att["flag_values"])) == list(range(-1, len(VERDICTS)))
            assert meanings[1:] == [v.replace(" ", "_") for v in VERDICTS] and meanings[0] == "absent"
            assert ds.attrs["Conventions"] == "CF-1.10"
            for v in ds.data_vars:
                assert ds[v].attrs.get("long_name"), v
    enc = xr.open_zarr(tmp_path / "atlas.zarr")["x"].encoding
    assert any("Crc32c" in type(c).__name__ for c in enc["compressors"])   # every Zarr chunk checksummed


def test_zarr_regions_with_a_killed_worker_lose_nothing_and_resume(tmp_path):
    """Each Dask task writes its own region of the store (no merge); a killed worker's block is re-run;
    an interrupted sweep resumed by region runs only the blocks not marked in point_done."""
    from dask.distributed import Client, LocalCluster
    import zarr
    grid = ["hinge_mass=0.01:0.1:6", "length=0.004:0.006:4"]
    m = rl.models.hinged_pair(**MODEL)
    ref = sweep(m, grid, "equilibria", tmp_path / "ref.nc", scheduler="serial", radius=1.0, mode="full",
                starts=64, chunk_size=2)
    out = tmp_path / "atlas.zarr"
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=50)
    client = Client(cluster)
    try:
        pids = list(client.run(os.getpid).values())
        result = {}

        def run():
            result["ds"] = sweep(m, grid, "equilibria", out, scheduler=cluster.scheduler_address, radius=1.0,
                                 mode="full", starts=64, chunk_size=2)
        th = threading.Thread(target=run)
        th.start()
        t0 = time.time()
        done_at = 0
        while time.time() - t0 < 120:
            try:
                done_at = int(zarr.open_group(str(out), mode="r")["point_done"][...].sum())
            except Exception:
                done_at = 0
            if done_at >= 2:
                break
            time.sleep(0.05)
        os.kill(pids[0], signal.SIGKILL)
        th.join(300)
        assert not th.is_alive()
    finally:
        client.close()
        cluster.close()
    ds = result["ds"]
    assert 2 <= done_at < 24                                   # the kill happened mid-sweep
    assert ds.attrs["chunks"] == 12 and not Path(str(out) + ".chunks").exists()   # no chunk files, no merge
    same(ref, ds)
    # resume by region: forget four blocks' marks, as if the sweep had been killed before writing them
    g = zarr.open_group(str(out), mode="a")
    pd = g["point_done"][...]
    pd[:2, :] = 0
    g["point_done"][...] = pd
    again = sweep(m, grid, "equilibria", out, scheduler="serial", radius=1.0, mode="full", starts=64, chunk_size=2,
                  resume=True)
    assert again.attrs["chunks_run"] == 4
    same(ref, again)
    with pytest.raises(SweepError, match="different sweep"):
        sweep(m, ["hinge_mass=0.01:0.1:5", "length=0.004:0.006:4"], "equilibria", out, scheduler="serial",
              radius=1.0, resume=True)


def test_a_script_without_main_guard_fails_at_once_saying_what_to_add(tmp_path):
    """Issue 14: sweep() at the top level of a script ended in "Nanny failed to start" (Dask's workers
    import the script again and run the sweep once more). It fails at once, saying what to add."""
    script = tmp_path / "s.py"
    script.write_text("import routhlab as rl\nfrom routhlab.analysis import sweep\n"
                      "sweep(rl.models.hinged_pair(length=0.005, hinge_mass=0.1), ['hinge_mass=0.05,0.1'], "
                      f"'equilibria', {str(tmp_path / 'a.nc')!r}, workers=1, radius=1.0)\n")
    t0 = time.time()
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert res.returncode != 0 and time.time() - t0 < 120
    last = res.stderr.strip().splitlines()
    assert any("SweepError" in ln for ln in last[-6:]), res.stderr[-2000:]
    assert 'if __name__ == "__main__":' in res.stderr and "scheduler='serial'" in res.stderr


def _flip_a_byte(store, array):
    """Damage the first chunk of a Zarr array in place (one byte in its middle)."""
    chunk = sorted(p for p in (store / array / "c").rglob("*") if p.is_file())[0]
    b = bytearray(chunk.read_bytes())
    b[len(b) // 2] ^= 0xFF
    chunk.write_bytes(bytes(b))


def test_an_unfinished_or_damaged_zarr_atlas_is_refused_and_resume_repairs_it(serial, tmp_path):
    """Found by review: an interrupted Zarr atlas loaded as if complete (−1 and NaN at the pending points),
    and a chunk whose CRC-32C failed broke the atlas for good (resume read only point_done)."""
    import zarr
    from routhlab.integrity import CorruptFileError
    m = rl.models.hinged_pair(**MODEL)
    out = tmp_path / "a.zarr"
    sweep(m, GRID, "equilibria", out, scheduler="serial", radius=1.0)
    g = zarr.open_group(str(out), mode="a")
    g.attrs["status"] = "running"                       # as while the sweep runs, two blocks pending
    pd = g["point_done"][...]
    pd[0, :2] = 0
    g["point_done"][...] = pd
    with pytest.raises(SweepError, match=r"did not finish \(10 of 12 grid points computed\).*--resume"):
        load_atlas(out)
    part = load_atlas(out, partial=True)
    assert int(part["point_done"].sum()) == 10
    again = sweep(m, GRID, "equilibria", out, scheduler="serial", radius=1.0, resume=True)
    assert again.attrs["chunks_run"] == 2
    same(serial, again)
    # a damaged chunk of one array: refused as damaged; --resume recomputes its block
    _flip_a_byte(out, "orbital_rate")
    with pytest.raises(CorruptFileError, match="damaged"):
        load_atlas(out)
    fixed = sweep(m, GRID, "equilibria", out, scheduler="serial", radius=1.0, resume=True)
    assert fixed.attrs["chunks_run"] == 1
    same(serial, fixed)
    # a damaged point_done chunk (found by the second review): which points are done is unknown, so
    # --resume computes every block again instead of raising
    _flip_a_byte(out, "point_done")
    redone = sweep(m, GRID, "equilibria", out, scheduler="serial", radius=1.0, resume=True)
    assert redone.attrs["chunks_run"] == redone.attrs["chunks"] >= 2
    same(serial, redone)
    # a Zarr store that is not a routhlab atlas is never deleted
    other = tmp_path / "mine.zarr"
    zarr.open_group(str(other), mode="w").attrs["x"] = 1
    with pytest.raises(SweepError, match="not a routhlab atlas store"):
        sweep(m, GRID, "equilibria", other, scheduler="serial", radius=1.0)
    assert other.is_dir()


def test_a_guarded_sweep_in_a_spawned_worker_is_not_refused(tmp_path):
    """Found by review: every spawned child has __main__ named __mp_main__, so a correctly guarded script
    calling sweep() inside a multiprocessing (spawn) worker was refused by the unguarded-script check."""
    script = tmp_path / "g.py"
    script.write_text("import multiprocessing as mp\n"
                      "def work(out):\n"
                      "    import routhlab as rl\n"
                      "    from routhlab.analysis import sweep\n"
                      "    ds = sweep(rl.models.hinged_pair(length=0.005, hinge_mass=0.1), ['hinge_mass=0.05,0.1'], "
                      "'equilibria', out, scheduler='serial', radius=1.0)\n"
                      "    return int(ds.sizes['hinge_mass'])\n"
                      "if __name__ == '__main__':\n"
                      "    with mp.get_context('spawn').Pool(1) as pool:\n"
                      f"        print('points', pool.apply(work, ({str(tmp_path / 'a.nc')!r},)))\n")
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert res.returncode == 0 and "points 2" in res.stdout, res.stderr[-2000:]
