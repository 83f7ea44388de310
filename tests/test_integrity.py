"""Integrity of what routhlab writes and reads back (issue 17): damaged run files, parts and
sweep chunks are refused or recomputed — never resumed or merged as data — and files follow the
umask."""

import json
import math
import os

import numpy as np
import pytest

import routhlab as rl
from routhlab.analysis.sweep import SweepError, load_atlas, merge, sweep
from routhlab.integrators import simulate
from routhlab.integrators.trajectory import load_trajectory
from routhlab.integrity import CorruptFileError
from conftest import lock_held_by_a_live_process

PAPER = rl.models.hinged_pair(length=0.005, metric="paper")
X0, XD0, ND = [1, 0, np.pi], [0, 0.3, -0.2], 1.0000375


def _data_extent(path):
    """(offset, size) of the largest stored chunk of an HDF5 (netCDF-4) file's variables: where its
    data are. (An HDF5 file also holds unused space; bytes written there change nothing — measured:
    of 60 random 64-byte writes anywhere in a sweep chunk file, 38 left every value and attribute as
    it was and 22 were refused, none changed the data unseen.)"""
    import h5py
    best = (0, 0)
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            nonlocal best
            if isinstance(obj, h5py.Dataset) and obj.chunks:
                for i in range(obj.id.get_num_chunks()):
                    info = obj.id.get_chunk_info(i)
                    if info.size > best[1]:
                        best = (info.byte_offset, info.size)
        f.visititems(visit)
    return best


def _damage(path, rng, fraction=0.75, n=64):
    """Random bytes in the data section of a file, its size and header intact: inside the largest
    data chunk of an HDF5 file, the last quarter of any other."""
    b = bytearray(path.read_bytes())
    at = int(len(b) * fraction)
    if b[:4] == b"\x89HDF":
        off, size = _data_extent(path)
        at, n = off + int(size * fraction) // 2, min(n, max(1, size // 2))
    b[at:at + n] = rng.integers(0, 256, min(n, len(b) - at), dtype=np.uint8).tobytes()
    path.write_bytes(bytes(b))


def test_a_damaged_run_file_is_refused_not_resumed(tmp_path, rng):
    """Random bytes inside a partial run file were resumed "ok" with NaN in the data."""
    f = tmp_path / "p.nc"
    kw = dict(nu_dot0=ND, dt=0.01, method="midpoint", out=f)
    simulate(rl.models.hinged_pair(length=0.005, metric="paper"), X0, XD0, t_end=0.5, **kw)
    assert load_trajectory(f).ok
    _damage(f, rng)
    with pytest.raises(CorruptFileError, match=r"do not match the checksum"):
        load_trajectory(f)
    with pytest.raises(ValueError, match=r"cannot read .* as a routhlab run file .*CorruptFileError"):
        simulate(PAPER, X0, XD0, t_end=1.0, resume=True, **kw)


def test_a_damaged_part_is_refused(tmp_path, rng):
    f = tmp_path / "q.nc"
    from routhlab.integrators.trajectory import Trajectory
    tr = simulate(PAPER, X0, XD0, nu_dot0=ND, t_end=0.2, dt=0.01)
    tr.write_part(f, 1)
    (part,) = Trajectory.parts_dir(f).glob("part-*.npz")
    _damage(part, rng, fraction=0.5)
    with pytest.raises(CorruptFileError, match=r"damaged"):
        load_trajectory(f)


def test_a_damaged_sweep_chunk_is_recomputed_on_resume_and_refused_by_merge(tmp_path, rng):
    """Random bytes in a sweep chunk with an intact header were merged, garbage up to 1e307 under ok."""
    m = rl.models.hinged_pair(length=0.005, hinge_mass=0.1)
    grid = ["hinge_mass=0.05:0.1:4"]
    out = tmp_path / "a.nc"
    ref = sweep(m, grid, "equilibria", out, scheduler="serial", radius=1.0, chunk_size=2)
    root = out.with_name(out.name + ".chunks")
    chunks = sorted(root.glob("chunk-*.nc"))
    assert len(chunks) == 2
    _damage(chunks[0], rng)
    definition = json.loads((root / "sweep.json").read_text())
    with pytest.raises(SweepError, match=r"do not match the checksum"):
        merge(root, definition, 4)
    again = sweep(m, grid, "equilibria", out, scheduler="serial", radius=1.0, chunk_size=2, resume=True)
    assert again.attrs["chunks_run"] == 1
    np.testing.assert_array_equal(again["orbital_rate"].values, ref["orbital_rate"].values)


def test_a_damaged_atlas_is_refused(tmp_path, rng):
    m = rl.models.hinged_pair(length=0.005, hinge_mass=0.1)
    out = tmp_path / "b.nc"
    sweep(m, ["hinge_mass=0.05:0.1:2"], "equilibria", out, scheduler="serial", radius=1.0)
    load_atlas(out)
    _damage(out, rng)
    with pytest.raises(CorruptFileError, match=r"do not match the checksum"):
        load_atlas(out)


def test_files_follow_the_umask(tmp_path):
    """report.html, .nc and .png were 0600 (mkstemp + rename); cache and results shared between users
    could not be read."""
    old = os.umask(0o022)
    try:
        f = tmp_path / "u.nc"
        simulate(PAPER, X0, XD0, nu_dot0=ND, t_end=0.05, dt=0.01, out=f)
        assert f.stat().st_mode & 0o777 == 0o644
        out = tmp_path / "s.nc"
        sweep(rl.models.hinged_pair(length=0.005, hinge_mass=0.1), ["hinge_mass=0.05:0.1:2"], "equilibria", out,
              scheduler="serial", radius=1.0)
        assert out.stat().st_mode & 0o777 == 0o644
        # the report's files, a continuation's CSV and a plot: written all at once, with the umask's mode
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from routhlab.analysis.plots import save_png
        from routhlab.equilibria.continuation import write_csv
        from routhlab.report.sanyal2004 import _write
        _write(tmp_path / "report.html", "<html></html>")
        write_csv([], tmp_path / "c.csv", ("r",))
        fig = plt.figure()
        save_png(fig, tmp_path / "p.png")
        plt.close(fig)
        for name in ("report.html", "c.csv", "p.png"):
            assert (tmp_path / name).stat().st_mode & 0o777 == 0o644, name
        assert not list(tmp_path.glob("*.tmp"))
        os.umask(0o077)
        _write(tmp_path / "private.html", "x")
        assert (tmp_path / "private.html").stat().st_mode & 0o777 == 0o600
    finally:
        os.umask(old)


def test_one_bad_grid_point_fails_alone(tmp_path):
    """Issue 17: a grid point where the model cannot be built aborted the whole sweep (the model was
    built outside the per-point error handling). It is recorded with its reason, the others computed."""
    m = rl.models.hinged_pair(length=0.005, hinge_mass=0.1)
    ds = sweep(m, ["hinge_mass=-0.1,0.1"], "equilibria", tmp_path / "bad.nc", scheduler="serial", radius=1.0)
    status = dict(zip(ds["hinge_mass"].values.tolist(), ds["status"].values.tolist()))
    assert status[0.1] == "ok" and status[-0.1].startswith("error: ") and "hinge_mass" in status[-0.1]
    assert int(ds["n_equilibria"].sel(hinge_mass=0.1)) > 0


def test_cli_rejects_bent_counts_with_one_line(tmp_path):
    """Issue 17: --samples -1, --members 0, --steps 0, --workers -1 (hung), --orbits -1 (returned ok),
    normal-form --order 100 (no cap) were accepted."""
    from typer.testing import CliRunner

    from routhlab.cli import app
    r = CliRunner()
    cases = [["equilibria", "hinged-pair", "--radius", "1", "--samples", "-1"],
             ["normal-form", "hinged-pair:metric=paper", "--radius", "1", "--equilibrium", "x3", "--order", "100"],
             ["sweep", "hinged-pair", "--param", "hinge_mass=0.01:0.1:2", "--out", str(tmp_path / "a.nc"),
              "--task", "ensemble", "--members", "0"],
             ["sweep", "hinged-pair", "--param", "hinge_mass=0.01:0.1:2", "--out", str(tmp_path / "a.nc"),
              "--task", "ensemble", "--orbits", "-1"],
             ["sweep", "hinged-pair", "--param", "hinge_mass=0.01:0.1:2", "--out", str(tmp_path / "a.nc"),
              "--workers", "-1"]]
    for args in cases:
        res = r.invoke(app, args)
        assert res.exit_code == 2, (args, res.output)
        assert "Invalid value for" in res.output and "Traceback" not in res.output, (args, res.output)


def test_plot_of_a_bad_or_empty_file_is_one_line(tmp_path):
    from typer.testing import CliRunner

    from routhlab.cli import app
    (tmp_path / "junk.nc").write_bytes(os.urandom(100))
    (tmp_path / "empty.nc").write_bytes(b"")
    for f in ("junk.nc", "empty.nc"):
        res = CliRunner().invoke(app, ["plot", str(tmp_path / f)])
        assert res.exit_code == 2 and "not a routhlab run or atlas file" in " ".join(res.output.split()), res.output


def test_sweep_guards_the_grid_the_scheduler_and_its_output(tmp_path, monkeypatch):
    """Issue 17: a sweep of 10⁹ points took 7 GB in 30 s; an unanswering --scheduler hung; two sweeps
    with the same --out deleted each other's chunks."""
    m = rl.models.hinged_pair(length=0.005, hinge_mass=0.1)
    with pytest.raises(SweepError, match=r"1000000000 values; a sweep holds at most 1000000"):
        sweep(m, ["hinge_mass=0.01:0.1:1000000000"], "equilibria", tmp_path / "a.nc", scheduler="serial")
    with pytest.raises(SweepError, match=r"the grid has 2000000 points \(1000 × 2000\)"):
        sweep(m, ["hinge_mass=0.01:0.1:1000", "length=0.001:0.01:2000"], "equilibria", tmp_path / "a.nc")
    # a port where nothing listens is refused at once (Dask's Client would retry it for 20 s) ...
    with pytest.raises(SweepError, match=r"no Dask scheduler answers there \(127.0.0.1:9 refuses the connection"):
        sweep(m, ["hinge_mass=0.01:0.1:2"], "equilibria", tmp_path / "b.nc", scheduler="tcp://127.0.0.1:9", radius=1.0)
    with pytest.raises(SweepError, match=r"\(its port is not a number 0–65535: give tcp://HOST:PORT\)"):
        sweep(m, ["hinge_mass=0.01:0.1:2"], "equilibria", tmp_path / "b.nc", scheduler="tcp://127.0.0.1:notaport",
              radius=1.0)
    # ... so is a host that does not exist (.invalid never resolves; offline, the lookup fails the same way)
    with pytest.raises(SweepError, match=r"no Dask scheduler answers there \(no host named 'nosuchhost.invalid'"):
        sweep(m, ["hinge_mass=0.01:0.1:2"], "equilibria", tmp_path / "b.nc", scheduler="tcp://nosuchhost.invalid:8786",
              radius=1.0)
    # ... and one that accepts but never answers Dask's handshake (Dask's Client hung there for good: its
    # handshake read has no timeout) fails after SCHEDULER_TIMEOUT (20 s, 1 s here)
    import importlib
    import socket
    sweep_module = importlib.import_module("routhlab.analysis.sweep")      # the package's sweep is the function
    with socket.create_server(("127.0.0.1", 0)) as silent:
        monkeypatch.setattr(sweep_module, "SCHEDULER_TIMEOUT", 1.0)
        with pytest.raises(SweepError, match=r"no Dask scheduler answers there \(it accepts a connection but gives "
                                             r"no Dask handshake within 1 s"):
            sweep(m, ["hinge_mass=0.01:0.1:2"], "equilibria", tmp_path / "b.nc",
                  scheduler=f"tcp://127.0.0.1:{silent.getsockname()[1]}", radius=1.0)
    with lock_held_by_a_live_process(tmp_path / "c.nc") as pid:
        with pytest.raises(ValueError, match=rf"sweep\(out=.*another run \(process {pid}"):
            sweep(m, ["hinge_mass=0.01:0.1:2"], "equilibria", tmp_path / "c.nc", scheduler="serial", radius=1.0)



def test_normal_form_at_a_singular_chart_explains_the_chart():
    """Issue 17: normal-form at the physical x₂ said "too close to a degenerate case" (or "Singular
    matrix") where equilibria explains the chart."""
    from typer.testing import CliRunner

    from routhlab.cli import app
    res = CliRunner().invoke(app, ["normal-form", "hinged-pair", "--radius", "1", "--equilibrium", "x2"])
    text = " ".join(res.output.split())
    assert res.exit_code == 2 and "the reduced metric h is singular here" in text and "lock the hinge" in text


def test_one_bad_value_per_new_simulate_option():
    """The options this issue added refuse bad values by name (collision_radius, energy_limit, tol,
    max_newton; the CLI passes them through)."""
    for bad, msg in ((dict(collision_radius=-1.0), r"collision_radius=-1.0\): must be >= 0"),
                     (dict(collision_radius=2.0), r"collision_radius=2.0\): .*below the smallest starting distance"),
                     (dict(energy_limit=-1.0), r"energy_limit=-1.0\): energy_limit must be > 0"),
                     (dict(energy_limit=np.nan), r"energy_limit=nan"),
                     (dict(tol=np.inf), r"tol=inf"), (dict(max_newton=2.5), r"max_newton=2.5")):
        with pytest.raises(ValueError, match=msg):
            simulate(PAPER, X0, XD0, nu_dot0=ND, t_end=0.1, dt=0.01, **bad)
    from typer.testing import CliRunner

    from routhlab.cli import app
    res = CliRunner().invoke(app, ["simulate", "point-mass", "--x0", "1", "--xdot0", "0", "--nu-dot0", "1",
                                   "--t-end", "1", "--dt", "0.1", "--out", "/tmp/never.nc", "--energy-limit", "-1"])
    assert res.exit_code == 2 and "energy_limit=-1.0" in " ".join(res.output.split())


def test_a_missing_extra_is_named(tmp_path, monkeypatch):
    """matplotlib, dask.distributed, CasADi and zarr are extras ([plot], [dask], [control], [zarr]): without one, what
    needs it says which extra to install; everything else imports and runs (a serial sweep needs no dask)."""
    import sys

    from typer.testing import CliRunner

    from routhlab.cli import app
    from routhlab.extras import MissingExtraError

    run = tmp_path / "r.nc"
    simulate(PAPER, X0, XD0, nu_dot0=ND, t_end=0.05, dt=0.01, out=run)
    for name in ("matplotlib", "matplotlib.pyplot", "distributed", "dask", "dask.distributed", "casadi", "zarr"):
        monkeypatch.setitem(sys.modules, name, None)
    res = CliRunner().invoke(app, ["plot", str(run)])
    assert res.exit_code == 2 and "pip install 'routhlab[plot]'" in " ".join(res.output.split())
    res = CliRunner().invoke(app, ["reproduce", "sanyal2004", "--out", str(tmp_path / "rep"), "--quick"])
    assert res.exit_code == 2 and "pip install 'routhlab[plot]'" in " ".join(res.output.split()), res.output
    res = CliRunner().invoke(app, ["sweep", "hinged-pair", "--hinge-mass", "0.1", "--param", "hinge_mass=0.05:0.1:2",
                                   "--task", "equilibria", "--radius", "1", "--out", str(tmp_path / "cli.nc")])
    assert res.exit_code == 2 and "pip install 'routhlab[dask]'" in " ".join(res.output.split()), res.output
    from routhlab.control.dmoc import casadi
    with pytest.raises(MissingExtraError, match=r"optimal control .* needs casadi.*routhlab\[control\]"):
        casadi()
    with pytest.raises(MissingExtraError, match=r"a parallel sweep .* needs dask.*routhlab\[dask\]"):
        sweep(rl.models.hinged_pair(length=0.005, hinge_mass=0.1), ["hinge_mass=0.05:0.1:2"], "equilibria",
              tmp_path / "d.nc", radius=1.0)
    out = tmp_path / "s.nc"
    sweep(rl.models.hinged_pair(length=0.005, hinge_mass=0.1), ["hinge_mass=0.05:0.1:2"], "equilibria", out,
          scheduler="serial", radius=1.0)
    assert out.is_file()
    with pytest.raises(MissingExtraError, match=r"Zarr store .* needs zarr.*routhlab\[zarr\]"):
        sweep(rl.models.hinged_pair(length=0.005, hinge_mass=0.1), ["hinge_mass=0.05:0.1:2"], "equilibria",
              tmp_path / "z.zarr", scheduler="serial", radius=1.0)


def test_disk_full_stops_the_run_keeps_everything_and_resumes(tmp_path, monkeypatch):
    """Issue 17 (disk full, untested until now): a write that fails with ENOSPC mid-run stops it with status
    "write failed" and a one-line reason; the returned trajectory holds every step computed, the file every
    chunk written before; resume (space freed) finishes bitwise as an uninterrupted run. A failure at the
    very first write says nothing was written."""
    import errno

    import routhlab.integrators.trajectory as trajmod
    kw = dict(nu_dot0=ND, t_end=2.0, dt=0.01, method="midpoint", chunk_steps=20)
    full = simulate(PAPER, X0, XD0, **kw)
    f = tmp_path / "full-disk.nc"
    real = np.savez
    calls = {"n": 0}

    def savez(*a, **k):
        calls["n"] += 1
        if calls["n"] >= 4:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(*a, **k)
    monkeypatch.setattr(trajmod.np, "savez", savez)
    tr = simulate(PAPER, X0, XD0, out=f, **kw)
    assert tr.status == "write failed" and "No space left on device" in tr.message and "--resume" in tr.message
    assert "\n" not in tr.message
    n = len(tr.time)
    np.testing.assert_array_equal(tr.x, full.x[:n])                     # everything computed, in memory
    on_disk = load_trajectory(f)
    assert on_disk.status == "partial" and 0 < len(on_disk.time) < n
    np.testing.assert_array_equal(on_disk.x, full.x[:len(on_disk.time)])
    monkeypatch.setattr(trajmod.np, "savez", real)                      # space freed
    again = simulate(PAPER, X0, XD0, out=f, resume=True, **kw)
    assert again.ok
    np.testing.assert_array_equal(again.x, full.x)
    # the first write fails: nothing on disk, said so
    import routhlab.ncfile as ncfile

    def no_space(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(ncfile, "write", no_space)
    g = tmp_path / "never.nc"
    tr = simulate(PAPER, X0, XD0, out=g, **kw)
    assert tr.status == "write failed" and "nothing was written" in tr.message and not g.exists()
    assert len(tr.time) > 1
    tr = simulate(PAPER, X0, XD0, nu_dot0=ND, t_end=0.2, dt=0.01, method="reference", out=g)   # the same for reference
    assert tr.status == "write failed" and "nothing was written" in tr.message and len(tr.time) == 21


def test_reference_runs_are_checked_and_keep_their_rows(monkeypatch):
    """Issue 17 leftovers: the collision and energy checks now run for `reference` too (a terminal DOP853
    event at the collision radius); a run near a singular chart that would take hours stops at an
    evaluation budget, saying so; a failure keeps every saved row before it (a singular inertia matrix
    used to drop them all)."""
    import routhlab.integrators.reference as ref
    tr = simulate(rl.models.point_mass(), [1.0], [-0.1], nu_dot0=0.0, t_end=3.0, dt=0.001, method="reference")
    assert tr.status == "collision" and "particle reached 0.001 of the centre" in tr.message
    # radial infall from rest in the rotating sense: r(t) of the Kepler fall from r = 1 with ṙ = −0.1
    assert 1000 < len(tr.time) < 1100 and np.all(tr.x[:, 0] > 0) and np.all(np.isfinite(tr.energy))
    # a singular start (the massless taut pair): "singular metric" at once — DOP853 took a NaN first step and
    # never stopped (found by review: > 170 s)
    import time
    t0 = time.perf_counter()
    tr = simulate(rl.models.hinged_pair(length=0.005), [1, 0, np.pi], [0, 0, 0.05], nu_dot0=1.0, t_end=0.5, dt=0.01,
                  method="reference")
    assert tr.status == "singular metric" and "at the start" in tr.message and len(tr.time) == 1
    assert time.perf_counter() - t0 < 60
    monkeypatch.setattr(ref, "EVALS_BASE", 300)
    monkeypatch.setattr(ref, "EVALS_PER_STEP", 1)
    tr = simulate(PAPER, X0, XD0, nu_dot0=ND, t_end=20.0, dt=0.01, method="reference")
    assert tr.status == "reference failed" and "more than 2300 evaluations" in tr.message
    full = simulate(PAPER, X0, XD0, nu_dot0=ND, t_end=20.0, dt=0.01, method="midpoint")
    assert 100 < len(tr.time) < len(full.time)
    np.testing.assert_allclose(tr.x, full.x[:len(tr.time)], atol=1e-3)   # the rows it kept are the motion


def test_extreme_steps_outputs_and_momenta_are_one_line_errors(tmp_path):
    """Tracebacks found by the session-11 tally: dt = 1e300 (ZeroDivisionError in the step adjustment),
    dt = 1e-320 (OverflowError), save_every = 1e23 (a numba typing error), an out= in a folder that takes
    no files (FileNotFoundError for the lock), momentum = 1e300 (OverflowError in the Kepler radius)."""
    import warnings
    m = rl.models.point_mass()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tr = rl.simulate(m, [1.0], [0.0], nu_dot0=1.0, t_end=1.0, dt=1e300)      # one step of t_end
    assert tr.status == "ok" and len(tr.time) == 2 and tr.time[-1] == 1.0
    with pytest.raises(ValueError, match=r"t_end/dt = inf steps; choose a larger dt"):
        rl.simulate(m, [1.0], [0.0], nu_dot0=1.0, t_end=1.0, dt=1e-320)
    with pytest.raises(ValueError, match=r"save_every must be a whole number from 1 to 2\*\*62"):
        rl.simulate(m, [1.0], [0.0], nu_dot0=1.0, t_end=1.0, dt=0.1, save_every=10**23)
    if os.path.isdir("/proc") and os.access("/proc", os.W_OK):       # root: /proc passes the access test
        with pytest.raises(ValueError, match=r"cannot create files there"):
            rl.simulate(m, [1.0], [0.0], nu_dot0=1.0, t_end=1.0, dt=0.1, out="/proc/x.nc")
    with pytest.raises(rl.EquilibriumError, match=r"beyond 1e100 times the model's extent"):
        rl.relative_equilibria(rl.models.hinged_pair(), momentum=1e300)


def test_loading_an_atlas_as_a_run_says_so(tmp_path):
    """Found by the session-11 tally: load_trajectory on an atlas ended in KeyError: "No variable named 'coord'"."""
    out = tmp_path / "a.nc"
    sweep(rl.models.point_mass(), ["mass=1:2:2"], "equilibria", out, scheduler="serial", radius=1.0)
    with pytest.raises(ValueError, match=r"this is a routhlab atlas \(atlas-equilibria\), not a run; read it with "
                                         r"routhlab\.analysis\.load_atlas"):
        load_trajectory(out)


def test_lenient_coercions_are_refused_with_the_argument_named(tmp_path):
    """The session-11 tally: float() took True as 1.0 and "0.01" as 0.01 (t_end=True ran one time unit),
    x0='abc' raised numpy's "could not convert string to float", x0=None became [nan], chunk_steps=0 and
    max_iterations=0 were taken (the latter returned 'none found')."""
    m = rl.models.point_mass()
    kw = dict(x0=[1.0], xdot0=[0.0], momentum=1.0, t_end=1.0, dt=0.01)
    for bad, msg in [({"t_end": True}, r"simulate\(t_end=True\): t_end must be a real number \(got bool\)"),
                     ({"dt": "0.01"}, r"simulate\(dt='0.01'\): dt must be a real number \(got str\)"),
                     ({"tol": True}, r"simulate\(tol=True\)"),
                     ({"momentum": "1"}, r"simulate\(momentum='1'\): momentum must be a real number"),
                     ({"x0": "abc"}, r"simulate\(x0='abc'\): x0 must be 1 number \('r',\) \(a list or array\)"),
                     ({"x0": None}, r"simulate\(x0=None\): x0 must be 1 number"),
                     ({"chunk_steps": 0}, r"simulate\(chunk_steps=0\): chunk_steps must be a whole number >= 1")]:
        with pytest.raises(ValueError, match=msg):
            rl.simulate(m, **{**kw, **bad})
    d = rl.models.dumbbell()
    for bad, msg in [({"max_iterations": 0}, r"max_iterations=0\): max_iterations must be a whole number >= 1"),
                     ({"radius": True}, r"relative_equilibria\(radius=True\): radius must be a real number"),
                     ({"radius": "1"}, r"relative_equilibria\(radius='1'\)")]:
        with pytest.raises(ValueError, match=msg):
            rl.relative_equilibria(d, **{"radius": 1.0, **bad})
    for bad in (True, "0.005"):
        with pytest.raises(rl.ModelError, match=r"dumbbell\(length=.*\): length must be a real number"):
            rl.models.dumbbell(length=bad)
    f = tmp_path / "m.toml"
    f.write_text('[builder]\nname = "hinged_pair"\nlength = true\n')
    with pytest.raises(rl.ModelError, match=r"builder\.length = true is a boolean; length is a number"):
        rl.load_model(f)


def test_outputs_replace_only_their_own_kind_of_file(tmp_path):
    """The session-12 tally's twelve data losses: an --out that held a foreign file, a TOML model, another
    command's output or an unfinished run was replaced with exit 0. Each now refuses and leaves the file."""
    from typer.testing import CliRunner
    from routhlab.cli import app
    run = CliRunner().invoke
    m = rl.models.point_mass()
    toml = tmp_path / "model.toml"
    toml.write_text('[builder]\nname = "point_mass"\n')
    noise = tmp_path / "noise.nc"
    noise.write_bytes(os.urandom(3000))
    for f, what in [(toml, "a file routhlab did not write"), (noise, "a file routhlab did not write")]:
        before = f.read_bytes()
        with pytest.raises(ValueError, match=f"holds {what}, not a run"):
            rl.simulate(m, [1.0], [0.0], nu_dot0=1.0, t_end=0.1, dt=0.01, out=f)
        assert f.read_bytes() == before
    from pathlib import Path
    from routhlab.integrity import what_is_there
    old = tmp_path / "old.nc"            # a run file of routhlab 0.1 (netCDF-3, no routhlab_kind) is a run
    old.write_bytes((Path(__file__).parent / "data" / "run_v1_netcdf3.nc").read_bytes())
    assert what_is_there(old) == "trajectory"
    rl.simulate(m, [1.0], [0.0], nu_dot0=1.0, t_end=0.1, dt=0.01, out=old)
    good = tmp_path / "run.nc"
    rl.simulate(m, [1.0], [0.0], nu_dot0=1.0, t_end=0.1, dt=0.01, out=good)        # a run may replace a run
    rl.simulate(m, [1.0], [0.0], nu_dot0=1.0, t_end=0.2, dt=0.01, out=good)
    (tmp_path / "run.nc.parts").mkdir()
    (tmp_path / "run.nc.parts" / "00000.npz").write_bytes(b"x")
    with pytest.raises(ValueError, match=r"holds the chunks of an unfinished run; continue it with resume=True"):
        rl.simulate(m, [1.0], [0.0], nu_dot0=1.0, t_end=0.1, dt=0.01, out=good)
    before = good.read_bytes()
    cases = [(["continue", "point-mass", "--param", "radius", "--from", "1", "--to", "2", "--steps", "2", "--out",
               str(good)], "holds a routhlab run, not a continuation table"),
             (["sweep", "point-mass", "--param", "mass=1:2:2", "--scheduler", "serial", "--out", str(toml)],
              "holds a file routhlab did not write, not an atlas"),
             (["plot", str(good), "--out", str(toml)], "holds a file routhlab did not write, not a PNG image"),
             (["plot", str(good), "--out", str(tmp_path / "p.xyz")], "plot writes PNG images"),
             (["analyze", "point-mass", "--out", str(good)], "a file, not a folder; analyze writes a folder"),
             (["control", "transfer", "dumbbell", "--wheel", "0.01", "--radius", "1", "--equilibrium", "F1",
               "--inputs", "wheel", "--target", "radius=1.0002", "--orbits", "0.5", "--out", str(toml / "p.nc")],
              "is a file, not a folder")]
    for args, msg in cases:
        r = run(app, args)
        assert r.exit_code == 2 and msg in " ".join(r.output.split()), (args, r.output)
    assert good.read_bytes() == before and toml.read_text() == '[builder]\nname = "point_mass"\n'
    assert not (tmp_path / "p.xyz").exists()


def test_session12_tally_tracebacks_and_wrong_ok_cases(tmp_path):
    """The tally's eight tracebacks and three wrong results under "ok", each now a one-line error or a
    right answer."""
    import json
    import warnings
    from typer.testing import CliRunner
    from routhlab.cli import app
    run = CliRunner().invoke
    binary = tmp_path / "b.toml"
    binary.write_bytes(b"\xfe\xff\x00\x01" * 10)
    r = run(app, ["simulate", "point-mass", "--x0", "1", "--xdot0", "0", "--nu-dot0", "1", "--t-end", "0.1",
                  "--dt", "0.01", "--out", str(tmp_path / "s.nc"), "--feedback", str(binary), "--json"])
    assert r.exit_code == 2 and "cannot read it as JSON (UnicodeDecodeError" in json.loads(r.stdout)["error"]
    # E₀ = 0 (parabolic): the energy error is over the energy scale, not inf
    r = run(app, ["simulate", "point-mass", "--x0", "1", "--xdot0", "-1", "--nu-dot0", "1", "--t-end", "0.1",
                  "--dt", "0.01", "--out", str(tmp_path / "e.nc"), "--json"])
    doc = json.loads(r.stdout)
    assert r.exit_code == 0 and math.isfinite(doc["result"]["energy_error"]) and doc["result"]["energy_error"] < 1e-4
    r = run(app, ["plot", str(tmp_path / "e.nc"), "--out", str(tmp_path / "e.png")])
    assert r.exit_code == 0
    with pytest.raises(ValueError, match=r"the angle alpha = 1e\+300 rad is so large that a step's change of it "
                                         r"rounds away"):
        rl.simulate(rl.models.dumbbell(), [1.0, 1e300], [0.0, 0.0], nu_dot0=1.0, t_end=0.1, dt=0.01)
    pair = rl.models.hinged_pair()
    with pytest.raises(ValueError, match=r"lock=123\): give a hinge name or an angle combination as text"):
        rl.relative_equilibria(pair, radius=1.0, lock=123)
    with pytest.raises(ValueError, match=r"labeler='x'\): a function"):
        rl.relative_equilibria(pair, radius=1.0, labeler="x")
    with pytest.raises(SweepError, match=r"sweep\(orbits=1e\+300\): 3.2e\+301 steps per member"):
        sweep(pair, ["radius=1:1.1:2"], "ensemble", tmp_path / "w.nc", scheduler="serial", orbits=1e300)
    with pytest.raises(SweepError, match=r"START and STOP must be finite numbers"):
        sweep(pair, ["radius=nan:1:2"], "equilibria", tmp_path / "w.nc", scheduler="serial")
    with pytest.raises(SweepError, match=r"sweep\(scheduler='nonsense'\): give 'serial' or the address"):
        sweep(pair, ["radius=1:2:2"], "equilibria", tmp_path / "w.nc", scheduler="nonsense")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # the step-adjustment notice
        tr = rl.simulate(rl.models.point_mass(), [1.0], [0.0], nu_dot0=1.0, t_end=1e-300, dt=0.01)
    assert tr.status == "ok" and tr.time[-1] == 1e-300       # one step of t_end (it was 0 steps under "ok")
    with pytest.raises(rl.ModelError, match="a folder, not a model file"):
        rl.load_model(tmp_path)
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + b'[builder]\nname = "point_mass"\n')
    with pytest.raises(rl.ModelError, match=r"byte-order mark"):
        rl.load_model(bom)


def test_session12_tally_api_types_are_named():
    """The tally's API cases: [True], complex and string arrays were taken as numbers, a string was truthy
    for raise_on_failure, out=123 and load_trajectory(None) ended in pathlib's TypeError, and a
    continuation to inf blamed 'r = nan'."""
    from routhlab.equilibria.continuation import continue_equilibria
    m = rl.models.point_mass()
    kw = dict(x0=[1.0], xdot0=[0.0], nu_dot0=1.0, t_end=0.1, dt=0.01)
    for bad, msg in [({"x0": [True]}, r"x0=\[True\]\): x0 must be 1 number"),
                     ({"xdot0": [1 + 2j]}, r"xdot0=\[\(1\+2j\)\]\): xdot0 must be 1 number .* of reals"),
                     ({"x0": np.array(["1.0"])}, r"x0 must be 1 number"),
                     ({"raise_on_failure": "no"}, r"raise_on_failure='no'\): True or False"),
                     ({"out": 123}, r"out=123\): a file name")]:
        with pytest.raises(ValueError, match=msg):
            rl.simulate(m, **{**kw, **bad})
    with pytest.raises(ValueError, match=r"load_trajectory\(path=None\)"):
        load_trajectory(None)
    with pytest.raises(ValueError, match=r"continue_equilibria\(stop=inf\): stop must be a finite number"):
        continue_equilibria(rl.models.hinged_pair(metric="paper"), "radius", 1.0, math.inf, steps=3)
    with pytest.raises(ValueError, match=r"continue_equilibria\(steps=10000000\)"):
        continue_equilibria(rl.models.hinged_pair(metric="paper"), "radius", 1.0, 2.0, steps=10**7)


def test_counts_are_bounded_with_the_argument_named(tmp_path):
    """The session-12 tally: --samples 1e5 ran for minutes (1e30 failed inside NumPy), --workers 1e30 was
    killed for memory, --members 1e30 failed inside NumPy."""
    d = rl.models.dumbbell()
    with pytest.raises(ValueError, match=r"relative_equilibria\(samples=100000\): at most 1e\+04"):
        rl.relative_equilibria(d, radius=1.0, samples=10**5)
    with pytest.raises(SweepError, match=r"sweep\(workers=2000\): must be a whole number from 1 to 1024"):
        sweep(d, ["length=0.01:0.02:2"], "equilibria", tmp_path / "a.nc", scheduler="serial", workers=2000)
    with pytest.raises(SweepError, match=r"sweep\(members=10000000\): at most 1e\+06 per grid point"):
        sweep(d, ["length=0.01:0.02:2"], "ensemble", tmp_path / "a.nc", scheduler="serial", members=10**7)
    assert not (tmp_path / "a.nc").exists()
