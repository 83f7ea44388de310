"""Variational integrators (issue 5): declared orders measured on nonlinear problems,
symplecticity, reversibility, exact momentum, bounded energy, agreement with the DOP853
reference, files, interrupt/resume and failures."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import routhlab as rl
from conftest import lock_held_by_a_live_process
from routhlab.paper import SECTION7_CASES
from routhlab.integrators import (METHODS, Composition, DiscreteRouth, Force, GaussLegendre, Midpoint, Trapezoid,
                                  get_method, load_trajectory, simulate)
from routhlab.integrators.trajectory import Trajectory

DATA = Path(__file__).parent / "data"

PAPER = rl.models.hinged_pair(length=0.005, metric="paper")
HINGE = rl.models.hinged_pair(length=0.005, hinge_mass=0.1)
# nonlinear test problems: shape rates 0.3/−0.2 (30× the paper's perturbation)
PROBLEMS = {"paper": (PAPER, [1, 0, np.pi], [0, 0.3, -0.2], 1.0000375),
            "hinge_mass": (HINGE, [1, 0, np.pi], [0, 0.3, -0.2], 1.0)}
T = 4.0
ORDER_PLAN = [  # (problem, method, step sizes in the asymptotic range)
    ("paper", "discrete_routh", [0.004, 0.002, 0.001]),
    ("paper", "midpoint", [0.04, 0.02, 0.01]),
    ("paper", "composition4", [0.04, 0.02, 0.01]),
    ("paper", "composition6", [0.05, 0.04, 0.025]),
    ("paper", "composition8", [0.08, 0.0625, 0.05]),
    ("paper", "unreduced_midpoint", [0.04, 0.02, 0.01]),
    ("paper", "trapezoid", [0.04, 0.02, 0.01]),
    ("hinge_mass", "trapezoid", [0.02, 0.01, 0.005]),   # at 0.04 pre-asymptotic (error 3 %, slope 1.3)
    ("hinge_mass", "discrete_routh", [0.002, 0.001, 0.0005]),
    ("hinge_mass", "midpoint", [0.04, 0.02, 0.01]),
    ("hinge_mass", "composition4", [0.008, 0.005, 0.004]),
    ("hinge_mass", "composition6", [0.02, 0.016, 0.01]),
    ("hinge_mass", "composition8", [0.025, 0.02, 0.016]),  # above the reference floor (~1e-11)
    # Gauss–Legendre collocation, s = 2, 3, 4 stages (orders 4, 6, 8); large steps: errors 1e-4 … 1e-11
    ("paper", "gauss4", [0.08, 0.0625, 0.04]),
    ("paper", "gauss6", [0.1, 0.08, 0.0625]),
    ("paper", "gauss8", [0.2, 0.16, 0.125]),
    ("hinge_mass", "gauss4", [0.05, 0.04, 0.025]),
    ("hinge_mass", "gauss6", [0.05, 0.04, 0.025]),
    # (hinge_mass gauss8 falls from 1e-6 to the reference floor 1e-12 pre-asymptotically, slope ≈ 10)
]
_REF = {}


def reference(name):
    if name not in _REF:
        m, x0, xd0, nd = PROBLEMS[name]
        _REF[name] = simulate(m, x0, xd0, nu_dot0=nd, t_end=T, dt=T / 400, method="reference")
    return _REF[name]


# |ν(T) − ν(0) − ∫ν̇ (trapezoid over saved rows)| / ∫ν̇ at the finest step of each ORDER_PLAN entry:
# measured ≤ 8.6e-6 (the trapezoid rule on the saved rows, midpoint on hinge_mass); a 0.1 % ν update: 1e-3
NU_QUADRATURE_BOUND = 3e-5


@pytest.mark.parametrize("problem, method, dts", ORDER_PLAN)
def test_declared_order(problem, method, dts):
    m, x0, xd0, nd = PROBLEMS[problem]
    ref = reference(problem)
    zr = np.concatenate([ref.x[-1], ref.xdot[-1]])
    errs = []
    for dt in dts:
        tr = simulate(m, x0, xd0, nu_dot0=nd, t_end=T, dt=dt, method=method)
        assert tr.ok, tr.message
        errs.append(np.max(np.abs(np.concatenate([tr.x[-1], tr.xdot[-1]]) - zr)))
    order = get_method(method).order
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - order) <= 0.15, (errs, slope)
    # the reconstructed true anomaly is the quadrature of its rate (a ν update 0.1 % off hid behind the
    # larger x error of the first-order scheme: a mutation run, issue 18): ν(T) − ν(0) against the
    # trapezoidal rule over every saved ν̇ of the finest run, to O(dt²) of the rate's variation
    quad = np.trapezoid(tr.nu_dot, tr.time)
    assert abs(tr.nu[-1] - tr.nu[0] - quad) <= NU_QUADRATURE_BOUND * abs(quad), (tr.nu[-1] - tr.nu[0], quad)


def _one_step(mech, method, z, p, dt):
    n = mech.model.n
    x, y = z[:n].copy(), z[n:].copy()
    X, Y, NU = np.empty((2, n)), np.empty((2, n)), np.empty(2)
    red = mech.reduce(p)
    work = method.initial_work(red.velocity(x, y))
    st, *_ = method.entry(mech.kernels)(method.coefficients, x, y, np.zeros(1), np.zeros(1), mech.P, p, 0, dt, 1, 1, X,
                                        Y, NU, np.empty(2), 1e-16, 50, work, Force(n).data(1))
    assert st == 0
    return np.concatenate([x, y])


@pytest.mark.parametrize("method", [DiscreteRouth, Midpoint, Trapezoid, Composition(4), GaussLegendre(3)],
                         ids=lambda m: m.name)
def test_one_step_map_is_symplectic(method):
    """JᵀΩJ = Ω for the Jacobian J of (x, y) ↦ (x', y'), by Richardson-extrapolated differences."""
    mech = rl.mechanics(PAPER)
    x0, xd0 = np.array([1.0, 0.1, np.pi - 0.2]), np.array([0.01, 0.3, -0.2])
    p = mech.momentum(np.insert(x0, 1, 0), np.insert(xd0, 1, 1.0))
    z0 = np.concatenate([x0, mech.reduce(p).canonical_momentum(x0, xd0)])
    n2 = len(z0)
    # energy-normalised variables: x_i/√h_ii and y_i·… so that Ω keeps unit entries (h_αα ≪ h_rr)
    hd = np.sqrt(np.diag(mech.reduce(p).metric(x0)))
    D = np.diag(np.concatenate([1 / hd, hd]))
    dt = 0.05

    def jac(eps):
        J = np.empty((n2, n2))
        for j in range(n2):
            e = D[:, j] * eps
            J[:, j] = (_one_step(mech, method, z0 + e, p, dt) - _one_step(mech, method, z0 - e, p, dt)) / (2 * eps)
        return J

    # D⁻¹ J D, Richardson-extrapolated (truncation ∝ ε⁴ is 1e-14 at ε = 1e-6; rounding ~1e-10)
    Js = np.linalg.solve(D, (4 * jac(1e-6) - jac(2e-6)) / 3)
    Om = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.eye(3), np.zeros((3, 3))]])
    err = np.abs(Js.T @ Om @ Js - Om).max()
    assert err < 1e-10 * max(1.0, np.abs(Js).max() ** 2)


def test_symmetric_methods_are_reversible_and_discrete_routh_is_not():
    mech = rl.mechanics(PAPER)
    x0, xd0 = np.array([1.0, 0.1, np.pi - 0.2]), np.array([0.01, 0.3, -0.2])
    p = mech.momentum(np.insert(x0, 1, 0), np.insert(xd0, 1, 1.0))
    z0 = np.concatenate([x0, mech.reduce(p).canonical_momentum(x0, xd0)])
    for method, symmetric in ((Midpoint, True), (Trapezoid, True), (Composition(6), True), (GaussLegendre(3), True),
                              (DiscreteRouth, False)):
        z = z0.copy()
        for _ in range(20):
            z = _one_step(mech, method, z, p, 0.05)
        for _ in range(20):
            z = _one_step(mech, method, z, p, -0.05)
        err = np.abs(z - z0).max()
        assert (err < 1e-12) if symmetric else (err > 1e-6), (method.name, err)


def test_exact_momentum():
    m, x0, xd0, nd = PROBLEMS["paper"]
    tr = simulate(m, x0, xd0, nu_dot0=nd, t_end=10.0, dt=0.01, method="midpoint")
    # p is a parameter of the reduced flow; tr.momentum recomputes g_νν ν̇ + g_xν·ẋ from the saved
    # (x, y) through ẋ = h⁻¹(y − pA) and the reconstruction: p to rounding (measured ≤ 2 ulp)
    assert np.abs(tr.momentum - tr.attrs["p"]).max() <= 4e-15 * abs(tr.attrs["p"])
    # ... and independently of the trajectory's own field: p = M(q)[ν]·q̇ by Mechanics.momentum from the
    # saved x, ẋ, ν̇ (a reduced scheme whose ẋ or ν̇ were off would fail here; measured 4.4e-16, 3.3e-16)
    mech = rl.mechanics(m)

    def recomputed(t):
        return np.array([mech.momentum(np.insert(x, 1, nu), np.insert(xd, 1, ndot))
                         for x, nu, xd, ndot in zip(t.x, t.nu, t.xdot, t.nu_dot)])
    p = tr.attrs["p"]
    assert np.abs(recomputed(tr) - p).max() <= 2e-15 * abs(p)
    tu = simulate(m, x0, xd0, nu_dot0=nd, t_end=10.0, dt=0.01, method="unreduced_midpoint")
    assert np.abs(recomputed(tu) - p).max() <= 2e-15 * abs(p)    # the unreduced scheme conserves π_ν exactly
    # the reduced and unreduced midpoint rules agree (discrete Routh reduction of the same scheme)
    np.testing.assert_allclose(tu.x, tr.x, atol=1e-10)
    np.testing.assert_allclose(tu.nu, tr.nu, atol=1e-10)


# bound: about 4× the measured max |E − E₀|/|E₀| over the 10⁴ orbits (8.0e-14, 3.0e-15, 3.9e-13: the
# oscillation of each scheme's modified energy about the true one, not a drift)
@pytest.mark.parametrize("model, method, dt, bound", [(PAPER, "composition4", 0.1, 3e-13), (HINGE, "midpoint", 0.02, 1.2e-14),
                                                     (PAPER, "gauss8", 2 * np.pi / 4, 1.5e-12)],
                         ids=["paper-composition4", "hinge_mass-midpoint", "paper-gauss8"])
def test_energy_bounded_over_ten_thousand_orbits(model, method, dt, bound):
    steps_per_orbit = int(round(2 * np.pi / dt))
    orbits = 10_000
    tr = simulate(model, [1, 0, np.pi], [0, 0.01, -0.01], nu_dot0=1.0000375, t_end=orbits * steps_per_orbit * dt,
                  dt=dt, method=method, save_every=steps_per_orbit)
    assert tr.ok, tr.message
    e = tr.energy - tr.energy[0]
    assert np.abs(e).max() < bound * abs(tr.energy[0])
    A = np.column_stack([np.ones_like(tr.time), tr.time])
    coef, res, *_ = np.linalg.lstsq(A, e, rcond=None)
    sigma = np.sqrt(res[0] / (len(e) - 2) / np.sum((tr.time - tr.time.mean()) ** 2))
    assert abs(coef[1]) <= 3 * sigma + 1e-30
    assert abs(coef[1]) * tr.time[-1] < 0.5 * np.abs(e).max() + 1e-300


@pytest.mark.parametrize("case", sorted(SECTION7_CASES))
def test_section7_cases_agree_with_reference(case):
    x0, xd0, nd = SECTION7_CASES[case]
    ref = simulate(PAPER, x0, xd0, nu_dot0=nd, t_end=4.0, dt=0.01, method="reference")
    for method, tol, dt in (("composition6", 1e-10, 0.01), ("midpoint", 1e-5, 0.01), ("gauss12", 1e-10, 0.1)):
        tr = simulate(PAPER, x0, xd0, nu_dot0=nd, t_end=4.0, dt=dt, method=method)
        ref = ref if dt == 0.01 else simulate(PAPER, x0, xd0, nu_dot0=nd, t_end=4.0, dt=dt, method="reference")
        assert tr.ok
        err = max(np.abs(tr.x - ref.x).max(), np.abs(tr.nu - ref.nu).max())
        assert err < tol, (method, err)


def test_hinge_mass_model_agrees_with_reference():
    m, x0, xd0, nd = PROBLEMS["hinge_mass"]
    ref = simulate(m, x0, xd0, nu_dot0=nd, t_end=4.0, dt=0.005, method="reference")
    tr = simulate(m, x0, xd0, nu_dot0=nd, t_end=4.0, dt=0.005, method="composition6")
    ex, ev = float(np.abs(tr.x - ref.x).max()), float(np.abs(tr.xdot - ref.xdot).max())
    assert ex < 1e-9 and ev < 1e-8 * np.abs(ref.xdot).max(), (ex, ev)


def _cf_problems(ds, where="") -> list[str]:
    """What a CF-1.10 reader would miss: long_name and units on every variable and coordinate, units
    from the set routhlab writes ("1" nondimensional, "rad"), time as the CF coordinate."""
    bad = []
    for name, v in ds.variables.items():
        if v.dtype.kind in "OUS":            # the names of coordinates (labels): no units
            continue
        if not v.attrs.get("long_name"):
            bad.append(f"{where}{name}: no long_name")
        if v.attrs.get("units") not in ("1", "rad"):
            bad.append(f"{where}{name}: units {v.attrs.get('units')!r}")
    return bad


def test_netcdf_file_layout(tmp_path):
    """netCDF-4 through h5netcdf, CF-1.10; the layout of DESIGN.md §6 (x(time, coord), xdot, nu, nu_dot,
    energy, momentum; model, method, dt, status, routhlab_version); the integrator's variables and the
    checkpoint in groups, apart from the data; no dummy dimensions (issue 14)."""
    m, x0, xd0, nd = PROBLEMS["paper"]
    f = tmp_path / "run.nc"
    tr = simulate(m, x0, xd0, nu_dot0=nd, t_end=1.0, dt=0.01, method="midpoint", save_every=10, out=f)
    import xarray as xr

    assert f.read_bytes()[:4] == b"\x89HDF"
    with xr.open_dataset(f) as ds:          # the engine xarray picks itself: a file like any other
        assert ds.attrs["Conventions"] == "CF-1.10"
        assert set(ds.dims) == {"time", "coord"} and list(ds["coord"].values) == ["r", "alpha", "beta"]
        assert ds["x"].dims == ("time", "coord") and ds["xdot"].dims == ("time", "coord")
        assert ds["time"].attrs["standard_name"] == "time" and ds["time"].attrs["axis"] == "T"
        assert ds["nu"].attrs["units"] == "rad" and "alpha: rad" in ds["x"].attrs["comment"]
        assert _cf_problems(ds) == []
        for v in ("nu", "nu_dot", "energy", "momentum"):
            assert v in ds
        assert "work" not in ds and "force" not in ds            # no force: no columns of zeros
        for a in ("model", "method", "dt", "status", "routhlab_version", "command", "p", "tol"):
            assert a in ds.attrs
        assert ds.attrs["status"] == "ok" and ds.attrs["method"] == "midpoint"   # as the CLI spells it
        np.testing.assert_array_equal(ds["x"].sel(coord="beta").values, tr.x[:, 2])
        enc = ds["x"].encoding
        assert enc.get("compression") == "gzip" or enc.get("zlib"), enc
        assert enc.get("fletcher32") and enc.get("shuffle")
    with xr.open_dataset(f, group="checkpoint") as ck:
        assert set(ck.data_vars) == {"x", "y", "nu", "work", "acc"} and int(ck.attrs["steps_done"]) == 100
        assert set(ck.dims) <= {"coord"}
    with xr.open_dataset(f, group="integrator") as g:
        assert g["y"].dims == ("time", "coord") and _cf_problems(g) == []
    forced = simulate(m, x0, xd0, nu_dot0=nd, t_end=0.2, dt=0.01, method="midpoint", out=tmp_path / "f.nc",
                      force=rl.integrators.forces.piecewise([0.0], [[0.0, 0.0, 1e-6]]))
    with xr.open_dataset(tmp_path / "f.nc") as ds:
        assert _cf_problems(ds) == []
        np.testing.assert_array_equal(ds["work"].values, forced.work)
        np.testing.assert_array_equal(ds["force"].values, forced.force)
    assert len(tr.time) == 11
    assert not list(tmp_path.glob("*.tmp"))


def test_run_files_of_routhlab_0_1_still_read_and_resume(tmp_path):
    """tests/data/run_v1_netcdf3.nc: written by routhlab 0.1 (netCDF-3, scipy) with
    simulate(hinged_pair(length=0.005, metric="paper"), [1, 0, π], [0, 0.3, -0.2], nu_dot0=1.0000375,
    t_end=0.5, dt=0.01, method="midpoint", save_every=5)."""
    import shutil
    m = rl.models.hinged_pair(length=0.005, metric="paper")
    kw = dict(nu_dot0=1.0000375, dt=0.01, method="midpoint", save_every=5)
    old = load_trajectory(DATA / "run_v1_netcdf3.nc")
    now = simulate(m, [1, 0, np.pi], [0, 0.3, -0.2], t_end=0.5, **kw)
    for name in ("time", "x", "xdot", "nu", "nu_dot", "energy", "momentum"):
        np.testing.assert_array_equal(getattr(old, name), getattr(now, name))
    f = tmp_path / "old.nc"
    shutil.copy(DATA / "run_v1_netcdf3.nc", f)
    longer = simulate(m, [1, 0, np.pi], [0, 0.3, -0.2], t_end=1.0, out=f, resume=True, **kw)
    fresh = simulate(m, [1, 0, np.pi], [0, 0.3, -0.2], t_end=1.0, **kw)
    np.testing.assert_array_equal(longer.x, fresh.x)
    assert f.read_bytes()[:4] == b"\x89HDF"      # the continued run is written in the current format
    np.testing.assert_array_equal(load_trajectory(f).x, fresh.x)


def test_a_long_run_writes_each_chunk_once_at_constant_cost(tmp_path):
    """No whole-file rewrite per chunk: between the first chunk and the end run.nc is not touched,
    and every chunk adds one part of the same size (issue 14: "append without rewrite")."""
    m, x0, xd0, nd = PROBLEMS["paper"]
    f = tmp_path / "long.nc"
    seen = []

    def watch(done, total):
        parts = sorted(Trajectory.parts_dir(f).glob("part-*.npz")) if Trajectory.parts_dir(f).is_dir() else []
        seen.append((f.stat().st_mtime_ns, f.stat().st_ino, [p.stat().st_size for p in parts]))

    simulate(m, x0, xd0, nu_dot0=nd, t_end=12.0, dt=0.01, method="midpoint", save_every=2, chunk_steps=100,
             out=f, progress=watch)
    assert len(seen) == 12
    assert len({(t, i) for t, i, _ in seen[:-1]}) == 1       # run.nc: written after chunk 1, then left alone
    sizes = seen[-2][2]
    # one part per chunk, each the same size (but the digits of the step count in its attributes)
    assert len(sizes) == 10 and max(sizes) - min(sizes) < 64, sizes
    assert not Trajectory.parts_dir(f).exists()                 # merged at the end
    assert len(load_trajectory(f).time) == 601


def test_interrupt_and_resume_are_bitwise_identical(tmp_path):
    m, x0, xd0, nd = PROBLEMS["paper"]
    # 800 000 steps in 400 chunks: long enough to be killed mid-run (chunks are cheap to write now)
    kw = dict(nu_dot0=nd, t_end=4000.0, dt=0.005, method="composition4", save_every=100)
    full = simulate(m, x0, xd0, out=tmp_path / "full.nc", chunk_steps=2000, **kw)
    part = tmp_path / "part.nc"
    code = (f"import numpy as np, routhlab as rl\nfrom routhlab.integrators import simulate\n"
            f"simulate(rl.models.hinged_pair(length=0.005, metric='paper'), {x0!r}, {xd0!r}, out={str(part)!r}, "
            f"chunk_steps=2000, **{kw!r})\n")
    proc = subprocess.Popen([sys.executable, "-c", code], env=os.environ.copy())
    t0 = time.time()
    while time.time() - t0 < 120:
        if part.exists():
            try:
                if int(load_trajectory(part).attrs["steps_done"]) >= 6000:
                    break
            except Exception:
                pass
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed = load_trajectory(part)
    assert killed.status == "partial" and int(killed.attrs["steps_done"]) < 800000
    resumed = simulate(m, x0, xd0, out=part, resume=True, chunk_steps=2000, **kw)
    assert resumed.status == "ok"
    for name in ("time", "x", "xdot", "nu", "nu_dot", "energy", "momentum"):
        np.testing.assert_array_equal(getattr(resumed, name), getattr(full, name))
    again = load_trajectory(part)
    np.testing.assert_array_equal(again.x, full.x)


def test_singular_metric_on_the_path_stops_with_status_and_keeps_the_past(tmp_path):
    """The physical massless pair driven into the collinear configuration."""
    m = rl.models.hinged_pair(length=0.005)
    f = tmp_path / "fail.nc"
    tr = simulate(m, [1.0, 0.0, np.pi - 0.02], [0.0, 0.0, 0.05], nu_dot0=1.0, t_end=2.0, dt=0.01, method="midpoint",
                  out=f, chunk_steps=10)
    assert tr.status in ("singular metric", "newton failed")
    assert "at step" in tr.message and "t=" in tr.message
    assert 0 < len(tr.time) < 201 and np.all(np.isfinite(tr.x))
    back = load_trajectory(f)
    assert back.status == tr.status and len(back.time) == len(tr.time)
    with pytest.raises(rl.integrators.SimulationError, match=r"(singular metric|newton failed) at step \d+, t="):
        simulate(m, [1.0, 0.0, np.pi - 0.02], [0.0, 0.0, 0.05], nu_dot0=1.0, t_end=2.0, dt=0.01,
                 method="midpoint", raise_on_failure=True)


def test_bad_arguments():
    m, x0, xd0, nd = PROBLEMS["paper"]
    with pytest.raises(ValueError, match=r"simulate\(method='rk4'\): unknown method"):
        simulate(m, x0, xd0, nu_dot0=nd, t_end=1.0, dt=0.1, method="rk4")
    with pytest.raises(ValueError, match=r"simulate\(dt=-0.1\): dt must be > 0"):
        simulate(m, x0, xd0, nu_dot0=nd, t_end=1.0, dt=-0.1)
    with pytest.raises(ValueError, match=r"exactly one of nu_dot0= or momentum="):
        simulate(m, x0, xd0, t_end=1.0, dt=0.1)
    with pytest.raises(ValueError, match=r"simulate\(x0=...\): x0 must have 3 entries"):
        simulate(m, [1, 0], xd0, nu_dot0=nd, t_end=1.0, dt=0.1)


def test_t_end_off_the_step_grid_shortens_the_step_with_a_notice(tmp_path):
    """Issue 14: t_end that is not a whole number of steps was an error. Now: ceil(t_end/dt) steps of
    dt' = t_end/ceil(t_end/dt) ≤ dt (never less accurate), a StepAdjusted warning saying so, the run
    ending at t_end exactly; resume keeps the run's own dt."""
    m, x0, xd0, nd = PROBLEMS["paper"]
    f = tmp_path / "adj.nc"
    with pytest.warns(rl.integrators.StepAdjusted, match=r"integrating 11 steps of dt=0\.0954545"):
        tr = simulate(m, x0, xd0, nu_dot0=nd, t_end=1.05, dt=0.1, out=f)
    same = simulate(m, x0, xd0, nu_dot0=nd, t_end=1.05, dt=1.05 / 11)
    np.testing.assert_array_equal(tr.x, same.x)
    assert tr.time[-1] == 1.05 and len(tr.time) == 12 and tr.dt == 1.05 / 11
    longer = simulate(m, x0, xd0, nu_dot0=nd, t_end=2.1, dt=0.1, out=f, resume=True)   # the dt asked the first time
    np.testing.assert_array_equal(longer.x, simulate(m, x0, xd0, nu_dot0=nd, t_end=2.1, dt=1.05 / 11).x)
    with pytest.raises(ValueError, match=r"continues at its own dt=0\.0954.*not a whole number.*give t_end = k·dt"):
        simulate(m, x0, xd0, nu_dot0=nd, t_end=3.0, dt=0.1, out=f, resume=True)
    with pytest.warns(rl.integrators.StepAdjusted):
        ens = rl.simulate_ensemble(m, np.array([x0]), np.array([xd0]), nu_dot0=nd, t_end=1.05, dt=0.1)
    np.testing.assert_allclose(ens.x[0], tr.x[-1], rtol=0, atol=1e-14)


def test_ensemble_matches_single_runs_and_reports_status_per_trajectory():
    from routhlab.integrators import simulate_ensemble

    rng = np.random.default_rng(3)
    K = 6
    x0 = np.tile([1.0, 0.0, np.pi], (K, 1))
    xd0 = np.column_stack([np.zeros(K), rng.normal(0, 0.01, K), rng.normal(0, 0.01, K)])
    ens = simulate_ensemble(PAPER, x0, xd0, nu_dot0=1.0000375, t_end=2.0, dt=0.01, method="midpoint")
    assert list(ens.status) == ["ok"] * K
    for k in (0, K - 1):
        tr = simulate(PAPER, x0[k], xd0[k], nu_dot0=1.0000375, t_end=2.0, dt=0.01, method="midpoint")
        np.testing.assert_array_equal(ens.x[k], tr.x[-1])
    assert np.abs(ens.energy - ens.energy0).max() < 1e-10  # midpoint, dt = 0.01: O(dt²) energy oscillation
    # a failing member (spun so fast that Newton cannot follow at this step) does not stop the others
    x0 = np.array([[1.0, 0.0, np.pi], [1.0, 0.0, np.pi]])
    xd0 = np.array([[0.0, 300.0, -300.0], [0.0, 0.01, -0.01]])
    e2 = simulate_ensemble(PAPER, x0, xd0, nu_dot0=1.0000375, t_end=2.0, dt=0.01, method="midpoint")
    assert e2.status[0] == "newton failed" and e2.status[1] == "ok"
    assert e2.steps[0] < 200 and e2.steps[1] == 200
    assert np.all(np.isfinite(e2.energy)) and np.all(np.isfinite(e2.x))


def test_resume_and_method_errors(tmp_path):
    from routhlab.integrators import simulate_ensemble

    m, x0, xd0, nd = PROBLEMS["paper"]
    f = tmp_path / "r.nc"
    simulate(m, x0, xd0, nu_dot0=nd, t_end=0.5, dt=0.01, method="midpoint", out=f)
    with pytest.raises(ValueError, match=r"was run with method='midpoint', this call gives method='composition4'"):
        simulate(m, x0, xd0, nu_dot0=nd, t_end=1.0, dt=0.01, method="composition4", out=f, resume=True)
    with pytest.raises(ValueError, match=r"holds a run of another model"):
        simulate(HINGE, x0, xd0, nu_dot0=nd, t_end=1.0, dt=0.01, method="midpoint", out=f, resume=True)
    with pytest.raises(ValueError, match=r"resume=True\): needs an existing out= file"):
        simulate(m, x0, xd0, nu_dot0=nd, t_end=1.0, dt=0.01, out=tmp_path / "none.nc", resume=True)
    with pytest.raises(FileNotFoundError, match=r"load_trajectory\('.*none.nc'\): no such run file"):
        load_trajectory(tmp_path / "none.nc")
    with pytest.raises(ValueError, match=r"Composition\(order=5\): order must be 4, 6 or 8"):
        Composition(5)
    with pytest.raises(ValueError, match=r"ensembles run the reduced methods"):
        simulate_ensemble(m, [x0], [xd0], nu_dot0=nd, t_end=1.0, dt=0.1, method="reference")
    with pytest.raises(ValueError, match=r"x0 and xdot0 must have shape \(K, 3\)"):
        simulate_ensemble(m, [x0], [xd0[:2]], nu_dot0=nd, t_end=1.0, dt=0.1)
    with pytest.raises(ValueError, match=r"exactly one of nu_dot0= or momentum="):
        simulate_ensemble(m, [x0], [xd0], t_end=1.0, dt=0.1)


def test_resume_refuses_every_change_of_the_run_definition(tmp_path):
    """Issue 17: a different dt was integrated at the old dt under "ok", changed initial conditions,
    momentum or tol were ignored. Now each is refused with its name and both values; t_end may grow
    (and the grown run equals the uninterrupted one bitwise) but not shrink."""
    m, x0, xd0, nd = PROBLEMS["paper"]
    f = tmp_path / "r.nc"
    kw = dict(nu_dot0=nd, dt=0.01, method="midpoint", out=f)
    simulate(m, x0, xd0, t_end=0.5, **kw)
    changes = {"dt": dict(dt=0.02), "x0": dict(x0=[1.0, 0.0, np.pi - 0.1]), "xdot0": dict(xdot0=[0, 0.3, -0.25]),
               "nu_dot0": dict(nu_dot0=1.0), "tol": dict(tol=1e-12), "save_every": dict(save_every=2),
               "nu0": dict(nu0=0.5), "max_newton": dict(max_newton=10), "energy_limit": dict(energy_limit=1.0)}
    for name, change in changes.items():
        args = {"x0": x0, "xdot0": xd0, "t_end": 1.0, **kw, **change}
        with pytest.raises(ValueError, match=rf"was run with {name}=.*this call gives {name}=.*only t_end may grow"):
            simulate(m, resume=True, **{k: v for k, v in args.items()})
    with pytest.raises(ValueError, match=r"was run with nu_dot0=.*this call gives nu_dot0=None"):
        simulate(m, x0, xd0, momentum=2.0, t_end=1.0, dt=0.01, method="midpoint", out=f, resume=True)
    with pytest.raises(ValueError, match=r"already holds 50 steps .* beyond this t_end = 0.3"):
        simulate(m, x0, xd0, t_end=0.3, resume=True, **kw)
    grown = simulate(m, x0, xd0, t_end=1.0, resume=True, **kw)
    full = simulate(m, x0, xd0, nu_dot0=nd, t_end=1.0, dt=0.01, method="midpoint")
    np.testing.assert_array_equal(grown.x, full.x)
    np.testing.assert_array_equal(grown.time, full.time)


def test_extending_a_run_off_its_save_grid_keeps_true_times_and_the_final_state(tmp_path):
    """Issue 17: 11 steps saved every 3, extended to 20: rows labelled 12, 15, 18, 21·dt held steps
    13, 16, 19, 22 and the first run's final state (step 11) was never saved. Every row's time is
    now its step, the last state of a run is always a row, and the extension continues from it."""
    m, x0, xd0, nd = PROBLEMS["paper"]
    f = tmp_path / "g.nc"
    kw = dict(nu_dot0=nd, dt=0.01, method="midpoint", out=f, save_every=3)
    first = simulate(m, x0, xd0, t_end=0.11, **kw)
    np.testing.assert_allclose(first.time / 0.01, [0, 3, 6, 9, 11], atol=1e-9)
    ext = simulate(m, x0, xd0, t_end=0.2, resume=True, **kw)
    np.testing.assert_allclose(ext.time / 0.01, [0, 3, 6, 9, 11, 14, 17, 20], atol=1e-9)
    every = simulate(m, x0, xd0, nu_dot0=nd, t_end=0.2, dt=0.01, method="midpoint")     # every step saved
    for i, step in enumerate([0, 3, 6, 9, 11, 14, 17, 20]):
        np.testing.assert_array_equal(ext.x[i], every.x[step])


def test_a_fall_into_the_centre_is_not_ok():
    """Issue 17: `routhlab simulate point-mass --x0 1 --xdot0 -0.1 --nu-dot0 0 --t-end 3 --dt 0.001`
    exited 0 with 1982 of 3001 rows at r ≤ 0 and E from −0.995 to +1010. Each scheme now stops before
    the centre — the energy check (the step cannot resolve the fall, the message says a mass is near
    the centre) or the collision check — with every saved row at r > 0 and the energy right."""
    pm = rl.models.point_mass()
    for method in ("midpoint", "discrete_routh", "unreduced_midpoint", "gauss8"):
        tr = simulate(pm, [1.0], [-0.1], nu_dot0=0.0, t_end=3.0, dt=0.001, method=method)
        assert tr.status in ("energy error", "collision", "newton failed"), (method, tr.status)
        assert tr.x[:, 0].min() > 0 and len(tr.time) < 1200
        assert np.abs(tr.energy - tr.energy[0]).max() <= 0.1 * 1.0       # within the limit, of the scale |V₀| = 1
        if tr.status != "collision":
            assert "from the centre" in tr.message, tr.message
    # with the energy check off, the collision check stops it where a mass reaches the centre
    tr = simulate(pm, [1.0], [-0.1], nu_dot0=0.0, t_end=3.0, dt=0.001, method="midpoint", energy_limit=np.inf)
    assert tr.status == "collision" and ("the chart's r > 0 ends" in tr.message or "from the centre" in tr.message)
    assert tr.x[:, 0].min() > 0
    # a step far too large for the orbit (issue 17: dt=10 took E from −1 to +269 under ok)
    m, x0, xd0, nd = PROBLEMS["paper"]
    tr = simulate(m, x0, xd0, nu_dot0=nd, t_end=100.0, dt=10.0, method="discrete_routh")
    assert tr.status == "energy error" and "the step dt=10 does not resolve the motion" in tr.message
    assert len(tr.time) == 1            # only the start is kept: the first step is already off by 0.35 of |E₀|


def test_non_finite_and_bent_inputs_are_refused():
    """Issue 17: nu0=nan gave an all-NaN ν under ok, nu0=inf and momentum=1e300 were accepted,
    save_every=1.5 was truncated."""
    m, x0, xd0, nd = PROBLEMS["paper"]
    kw = dict(t_end=0.1, dt=0.01)
    for bad, msg in ((dict(nu0=np.nan), r"nu0=nan"), (dict(nu0=np.inf), r"nu0=inf"),
                     (dict(save_every=1.5), r"save_every=1.5\): save_every must be a whole number"),
                     (dict(tol=-1.0), r"tol=-1.0"), (dict(max_newton=0), r"max_newton=0"),
                     (dict(energy_limit=0.0), r"energy_limit=0.0")):
        with pytest.raises(ValueError, match=msg):
            simulate(m, x0, xd0, nu_dot0=nd, **kw, **bad)
    with pytest.raises(ValueError, match=r"momentum=1e\+300\): the initial state has .* not finite"):
        simulate(m, x0, xd0, momentum=1e300, **kw)
    with pytest.raises(ValueError, match=r"nu_dot0=inf\): nu_dot0 must be finite"):
        simulate(m, x0, xd0, nu_dot0=np.inf, **kw)


def test_a_second_writer_of_the_same_out_is_refused(tmp_path):
    """Issue 17: two runs with the same --out silently replaced each other. The first holds
    <out>.lock; a second is refused with a message naming the holder; a lock left by a killed
    process is taken over (kill + resume keeps working, test_interrupt_and_resume_are_bitwise_identical)."""
    m, x0, xd0, nd = PROBLEMS["paper"]
    f = tmp_path / "l.nc"
    with lock_held_by_a_live_process(f) as pid:
        with pytest.raises(ValueError, match=rf"another run \(process {pid} .*is writing this file"):
            simulate(m, x0, xd0, nu_dot0=nd, t_end=0.1, dt=0.01, out=f)
        assert not f.exists()
    (tmp_path / "l.nc.1234.tmp").write_text("stale")          # a temporary file left by a killed writer
    tr = simulate(m, x0, xd0, nu_dot0=nd, t_end=0.1, dt=0.01, out=f)   # the holder is gone: taken over
    assert tr.ok and f.exists() and not (tmp_path / "l.nc.lock").exists()
    assert not (tmp_path / "l.nc.1234.tmp").exists()


def test_gauss12_energy_error_stays_at_rounding_over_a_hundred_thousand_orbits():
    """Eight steps per orbit: the truncation part of the energy error is below rounding, so a
    linear fit's σ (independent residuals) is no test of a round-off signal. Bound the error
    (measured 8.9e-16) and its mean level: the first and last tenth of the run agree to 0.3 ulp
    (the mean of 1000 samples has σ ≈ 0.03 ulp; stopping Newton at a fixed tolerance instead of
    the rounding floor drifted 1.1 ulp per 10⁵ orbits, ≈ 0.35 ulp at a 0.7× stall)."""
    dt = 2 * np.pi / 8
    tr = simulate(PAPER, [1, 0, np.pi], [0, 0.01, -0.01], nu_dot0=1.0000375, t_end=100_000 * 8 * dt, dt=dt,
                  method="gauss12", save_every=80)
    assert tr.ok, tr.message
    e = (tr.energy - tr.energy[0]) / abs(tr.energy[0]) / np.finfo(float).eps
    assert np.abs(e).max() < 20
    k = len(e) // 10
    assert abs(e[-k:].mean() - e[1:k + 1].mean()) < 0.3, (e[1:k + 1].mean(), e[-k:].mean())


def test_gauss_legendre_tableau_and_one_stage_is_the_midpoint_rule():
    from routhlab.integrators.methods import gauss_legendre_tableau

    for st in (1, 2, 3, 4, 6, 8):
        c, A, b, A2, E = gauss_legendre_tableau(st)
        # simplifying assumptions B(2s) and C(s) of the s-stage Gauss method (Butcher 1964)
        for k in range(1, 2 * st + 1):
            assert abs(b @ c ** (k - 1) - 1 / k) < 1e-15
        for k in range(1, st + 1):
            np.testing.assert_allclose(A @ c ** (k - 1), c ** k / k, atol=2e-16)
        np.testing.assert_allclose(A2, A @ A, atol=1e-15)
        np.testing.assert_allclose(E @ np.ones(st), np.ones(st), atol=1e-12)  # extrapolation reproduces constants
    c, A, b, *_ = gauss_legendre_tableau(2)     # HLW Table II.1.? : c = 1/2 ∓ √3/6, a12 = 1/4 − √3/6
    np.testing.assert_allclose(c, [0.5 - 3 ** 0.5 / 6, 0.5 + 3 ** 0.5 / 6], rtol=1e-15)
    np.testing.assert_allclose(A, [[0.25, 0.25 - 3 ** 0.5 / 6], [0.25 + 3 ** 0.5 / 6, 0.25]], rtol=1e-15)
    # one stage: X = x + dt/2 V, h(X)V + pA(X) = y + dt/2 R_x — the variational midpoint rule
    m, x0, xd0, nd = PROBLEMS["hinge_mass"]
    g = simulate(m, x0, xd0, nu_dot0=nd, t_end=2.0, dt=0.01, method="gauss2")
    mp = simulate(m, x0, xd0, nu_dot0=nd, t_end=2.0, dt=0.01, method="midpoint")
    # (a different order of the same arithmetic: rounding differences, amplified over 200 steps)
    assert np.abs(g.x - mp.x).max() < 1e-12 and np.abs(g.nu - mp.nu).max() < 1e-12
    assert get_method("gauss12").order == 12 and get_method("gauss12").stages == 6
    with pytest.raises(ValueError, match=r"GaussLegendre\(stages=0\): stages must be an integer from 1 to 12"):
        GaussLegendre(0)


def test_gauss_resume_ensemble_and_singular_metric(tmp_path):
    """The collocation predictor (the stage velocities) is part of the resumable state; ensemble
    members are bitwise single runs; a singular metric on the path is reported."""
    from routhlab.integrators import simulate_ensemble

    m, x0, xd0, nd = PROBLEMS["paper"]
    kw = dict(nu_dot0=nd, dt=0.2, method="gauss8", save_every=5)
    full = simulate(m, x0, xd0, t_end=40.0, **kw)
    f = tmp_path / "g.nc"
    half = simulate(m, x0, xd0, t_end=20.0, out=f, **kw)
    assert half.checkpoint["work"].shape == (4 * 3 + 2 * 3 + 1,)   # stage velocities, compensations
    resumed = simulate(m, x0, xd0, t_end=40.0, out=f, resume=True, **kw)
    for name in ("time", "x", "xdot", "nu", "energy"):
        np.testing.assert_array_equal(getattr(resumed, name), getattr(full, name))
    X0 = np.array([x0, x0])
    XD0 = np.array([xd0, [0.0, 0.01, -0.01]])
    ens = simulate_ensemble(m, X0, XD0, nu_dot0=nd, t_end=40.0, dt=0.2, method="gauss8")
    assert list(ens.status) == ["ok", "ok"]
    np.testing.assert_array_equal(ens.x[0], full.x[-1])
    sm = rl.models.hinged_pair(length=0.005)
    tr = simulate(sm, [1.0, 0.0, np.pi - 0.02], [0.0, 0.0, 0.05], nu_dot0=1.0, t_end=2.0, dt=0.02, method="gauss8")
    assert tr.status in ("singular metric", "newton failed") and 0 < len(tr.time) < 101
    assert np.all(np.isfinite(tr.x))


# the Kepler ellipse of issue 12: e = 0.4, ṙ = 0 at the start (y = m ṙ = 0 at both apsides)
KEPLER = rl.models.point_mass(mass=2.0, mu=3.0)
KEPLER_T = 2 * np.pi * np.sqrt((1 / 0.6) ** 3 / 3)


@pytest.mark.parametrize("method", sorted(set(METHODS) - {"paper"}))
def test_kepler_ellipse_at_every_method_and_twenty_step_sizes(method):
    """The residual is scaled per component by the sizes of its own terms: dividing by max|y|
    failed every Gauss method at the apsides (gauss12 at T/999: |residual| = 3.5e+282)."""
    steps = sorted(set(np.unique(np.round(np.geomspace(24, 1500, 19)).astype(int)).tolist() + [999]))
    assert len(steps) == 20
    for n in steps:
        tr = simulate(KEPLER, [1.0], [0.0], nu_dot0=4.2 ** 0.5, t_end=KEPLER_T, dt=KEPLER_T / n, method=method,
                      save_every=n)
        assert tr.ok, (n, tr.message)
        if method == "gauss12" and n >= 200:    # one period: back at the periapsis (closed form)
            assert abs(tr.x[-1, 0] - 1.0) < 1e-12 and abs(tr.nu[-1] - 2 * np.pi) < 1e-12, (n, tr.x[-1], tr.nu[-1])


def test_tumbling_angles_enter_the_kernels_reduced():
    """A chain tumbled to α = 55500 rad (8833 turns; ulp(α) = 7e-12) runs as the same chain started
    at the same angle modulo 2π: the angle is reduced inside the kernels (the model is periodic in
    it), so the residual floor does not rise with ulp(α) — unreduced, every evaluation point
    carried 7e-12 of rounding and Newton stalled above its floor window at the first step — and
    the runs agree to the rounding of the stored α."""
    chain = rl.models.chain((1.0, 2.0, 1.0), lengths=0.01, base_mass=0.5, stiffness=1e-4)
    assert chain.periodic == (False, True, False, False)    # springs on the shape angles
    x0, xd0 = np.array([1.0, 55500.0, 0.3, -0.2]), np.array([0.0, 2.0, 0.1, -0.1])
    shift = np.array([0.0, 8833 * 2 * np.pi, 0.0, 0.0])
    # measured before the reduction: gauss12 "newton failed at step 0, |residual| = 1.9e-11", midpoint at step 3
    for method, dt in (("gauss12", 0.05), ("midpoint", 0.02)):
        a = simulate(chain, x0, xd0, nu_dot0=1.0, t_end=10.0, dt=dt, method=method, save_every=50)
        b = simulate(chain, x0 - shift, xd0, nu_dot0=1.0, t_end=10.0, dt=dt, method=method, save_every=50)
        assert a.ok and b.ok, (a.message, b.message)
        # the stored α carries ulp(55500) = 7e-12 per step, amplified by the chain's shape dynamics:
        # measured 1.2e-9 (gauss12, 200 steps) and 6.5e-8 (midpoint, 500 steps) at t = 10
        np.testing.assert_allclose(a.x - shift, b.x, rtol=0, atol=1e-6)


def test_progress_moves_at_least_every_percent_and_changes_nothing():
    """Issue 14: `simulate` progress jumped per 200 000-step chunk. With a progress callback a chunk is at
    most 1 % of the run (and sized to ~0.5 s); the trajectory is bitwise the one without a callback."""
    m, x0, xd0, nd = PROBLEMS["paper"]
    seen = []
    kw = dict(nu_dot0=nd, t_end=200.0, dt=0.002, method="midpoint", save_every=50)
    tr = simulate(m, x0, xd0, progress=lambda done, total: seen.append((done, total)), **kw)
    total = seen[-1][1]
    assert total == 100_000 and seen[-1][0] == total
    steps = np.diff([0] + [d for d, _ in seen])
    assert steps.max() <= total // 100, steps.max()
    ref = simulate(m, x0, xd0, **kw)
    np.testing.assert_array_equal(tr.x, ref.x)
    np.testing.assert_array_equal(tr.xdot, ref.xdot)


def test_a_nan_residual_is_never_taken_for_convergence():
    """The residual measure keeps a NaN wherever it is (``max`` drops one that is not first): a
    diverged Newton iterate of gauss16 at 4 steps per orbit on the hinge-mass pair measured 0, was
    taken as converged, and the run went on from x ≈ 1e116 until the energy check saw "nan"."""
    k = rl.mechanics(HINGE).kernels
    for G in ([1.0, np.nan, 2.0], [np.nan, 1.0, 2.0], [1.0, 2.0, np.nan]):
        assert np.isnan(k.scaled_max(np.array(G), np.ones(3), 3))
    assert k.scaled_max(np.array([1.0, -4.0, 2.0]), np.array([1.0, 2.0, 4.0]), 3) == 2.0
    T_orbit = 2 * np.pi
    tr = simulate(HINGE, [1.0, 0.0, np.pi], [0.0, 0.01, -0.01], nu_dot0=1.0000375, t_end=10 * T_orbit,
                  dt=T_orbit / 4, method="gauss16")
    assert tr.status in ("newton failed", "non-finite state"), (tr.status, tr.message)
    assert "nan" not in tr.message and np.all(np.abs(tr.x[:, 0] - 1.0) < 0.01)


def test_the_full_newton_second_try_backtracks():
    """One of 1000 velocity-perturbed x₂ members of the hinge-mass pair (gauss16, 10 steps per orbit): at
    step 14 the simplified iteration fails and undamped full Newton oscillates at |residual| ≈ 3e-6; with
    the line search (kernels/driver.py: a correction that does not lower the residual is halved) it
    converges, on the branch of the motion — the energy stays at rounding (measured 8.9e-16)."""
    T_orbit = 2 * np.pi
    xd0 = [0.0, 0.007288837521034031, -0.011889013245967674]       # member 12 of bench_heyoka's ensemble
    tr = simulate(HINGE, [1.0, 0.0, np.pi], xd0, nu_dot0=1.0000375, t_end=3 * T_orbit, dt=T_orbit / 10,
                  method="gauss16")
    assert tr.status == "ok", tr.message
    assert abs(tr.energy[-1] / tr.energy[0] - 1) < 1e-13


@pytest.mark.parametrize("kernel", ["step_midpoint_s", "step_discrete_routh_s"])
def test_the_straight_line_kernels_never_converge_on_a_nan_component(kernel):
    """The generated straight-line steps (mechanics/scalarstep.py) measured max(|G_i|/sc_i), and numba's max
    drops a NaN that is not first: from the converged velocity with y[1] = NaN the step returned status 0
    at once, a NaN carried on in y. Now status 3 (non-finite) and the state untouched (second review)."""
    mech = rl.mechanics(HINGE)
    f = getattr(mech.kernels, kernel)
    x, xd = np.array([1.0, 0.2, np.pi - 0.3]), np.array([0.0, 0.01, -0.01])
    p = mech.momentum(np.insert(x, 1, 0.0), np.insert(xd, 1, 1.0))
    y = mech.reduce(p).canonical_momentum(x, xd)
    w = xd.copy()
    assert f(x.copy(), y.copy(), np.zeros(1), mech.P, p, 0.01, 1e-15, 30, w)[0] == 0     # w: the solution
    st, it, _ = f(x.copy(), y.copy(), np.zeros(1), mech.P, p, 0.01, 1e-15, 30, w.copy())
    assert st == 0 and it == 0                     # from the solution: converged before any correction
    bad, x3 = y.copy(), x.copy()
    bad[1] = np.nan
    st, it, _ = f(x3, bad, np.zeros(1), mech.P, p, 0.01, 1e-15, 30, w.copy())
    assert st == 3 and np.array_equal(x3, x)


def test_gauss_nodes_by_newton_are_the_polynomial_roots():
    """The Gauss–Legendre nodes (methods.legendre_nodes: Newton at 50 digits from NumPy's double nodes)
    are mpmath's polyroots of P_s(2t − 1) — the former computation, 0.2 s of every import — to 1e-40
    and give the same doubles, so every tableau and every result is unchanged (s = 1…12)."""
    import mpmath as mp

    from routhlab.integrators.methods import legendre_nodes
    for s in range(1, 13):
        with mp.workdps(50):
            coef = [(-1) ** (s + k) * mp.binomial(s, k) * mp.binomial(s + k, k) for k in range(s, -1, -1)]
            a = legendre_nodes(s, coef)
            b = sorted(mp.re(r) for r in mp.polyroots(coef, maxsteps=500, extraprec=300))
            assert max(abs(x - y) for x, y in zip(a, b)) < mp.mpf(10) ** -40, s
            assert [float(x) for x in a] == [float(x) for x in b], s
