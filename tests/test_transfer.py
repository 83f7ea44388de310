"""Optimal manoeuvres by DMOC (routhlab.control.transfer, dmoc): the program against problems with
known optima, the manoeuvres replayed to their targets by the forced simulation and by the
reference, the plan's file, and every bad request a clear error."""

import json
import math
import warnings

import numpy as np
import pytest

import routhlab as rl
from routhlab import control
from routhlab.control import ControlError
from routhlab.control.dmoc import Transcription, casadi
from routhlab.integrators.methods import gauss_legendre_tableau

ca = casadi()


def _linear_step_map(w, dt, s):
    """The s-stage Gauss collocation of ẍ = −w²x + u as a linear map z = (x, y) → (Φ z + Γ u),
    solved here by hand from the stage equations V_i − y − Δt Σ_j a_ij(−w²X_j + u) = 0,
    X_j = x + Δt Σ_l a_jl V_l (independent of dmoc.py)."""
    c, a, b, _, _ = gauss_legendre_tableau(s)

    def step(z, u):
        x, y = z
        M = np.eye(s) + dt * dt * w * w * a @ a
        V = np.linalg.solve(M, y + dt * a.sum(1) * u - dt * w * w * a.sum(1) * x)
        X = x + dt * a @ V
        return np.array([x + dt * b @ V, y + dt * b @ (-w * w * X + u)])

    Phi = np.column_stack([step(e, 0.0) for e in np.eye(2)])
    Gam = step(np.zeros(2), 1.0)[:, None]
    return Phi, Gam


def _oscillator(w):
    x, v = ca.SX.sym("x", 1), ca.SX.sym("v", 1)
    return ca.Function("R", [x, v], [0.5 * v ** 2 - 0.5 * w * w * x ** 2])


@pytest.mark.parametrize("s", [1, 2, 3])
def test_dmoc_equals_the_discrete_riccati_solution(s):
    """A linear-quadratic problem: min Σ Δt(uᵀu + zᵀQz) + z_NᵀP_f z_N over the forced discrete
    Euler–Lagrange equations of the harmonic oscillator; the optimum is the finite-horizon discrete
    LQR, u_k = −K_k z_k, K_k from the backward Riccati recursion on (Φ, Γ) built by hand."""
    w, dt, N = 1.3, 0.1, 60
    Qc, Pf = np.diag([2.0, 0.5]), np.diag([3.0, 1.0])
    z0 = np.array([1.0, 0.3])
    tr = Transcription(_oscillator(w), [[1.0]], z0[:1], z0[1:], dt, N, s)
    tr.costs(stage=lambda x, y, u: ca.vertcat(x, y).T @ ca.DM(Qc) @ ca.vertcat(x, y),
             end=lambda x, y: ca.vertcat(x, y).T @ ca.DM(Pf) @ ca.vertcat(x, y))
    sol = tr.solve(tol=1e-12)
    assert sol.success, sol.status
    Phi, Gam = _linear_step_map(w, dt, s)
    P, Ks = Pf, []
    for _ in range(N):
        K = np.linalg.solve(dt * np.eye(1) + Gam.T @ P @ Gam, Gam.T @ P @ Phi)
        Ks.append(K)
        P = dt * Qc + Phi.T @ P @ (Phi - Gam @ K)
    z, u = z0.copy(), []
    for K in reversed(Ks):
        u.append(-(K @ z)[0])
        z = Phi @ z + Gam[:, 0] * u[-1]
    u = np.array(u)
    assert np.abs(sol.u[0] - u).max() < 1e-9 * np.abs(u).max()          # measured 7e-16 (s = 2)
    assert sol.cost == pytest.approx(float(z0 @ P @ z0), rel=1e-9)      # the optimal cost z₀ᵀP₀z₀


def test_dmoc_minimum_energy_transfer_equals_the_gramian_solution():
    """Terminal equality constraints (the transfer's path): min Σ Δt u² taking z₀ to 0 in N steps;
    the optimum is u_k = −Γᵀ(Φᵀ)^{N−1−k} W⁻¹ Φᴺ z₀ with the reachability Gramian
    W = Σ_k Φ^{N−1−k} ΓΓᵀ (Φᵀ)^{N−1−k}. For the oscillator the end velocity is y (∂R/∂v = v)."""
    w, dt, N, s = 0.8, 0.05, 80, 2
    z0 = np.array([0.4, -0.2])
    tr = Transcription(_oscillator(w), [[1.0]], z0[:1], z0[1:], dt, N, s)
    tr.end(lambda x, v: ca.vertcat(x, v), [0.0, 0.0])
    sol = tr.solve(tol=1e-12)
    assert sol.success, sol.status
    Phi, Gam = _linear_step_map(w, dt, s)
    pw = [np.linalg.matrix_power(Phi, N - 1 - k) for k in range(N)]
    W = sum(p @ Gam @ Gam.T @ p.T for p in pw)
    lam = np.linalg.solve(W, np.linalg.matrix_power(Phi, N) @ z0)
    u = np.array([-(Gam.T @ p.T @ lam)[0] for p in pw])
    assert np.abs(sol.u[0] - u).max() < 1e-9 * np.abs(u).max()
    assert np.abs(sol.x[:, -1]).max() < 1e-12 and abs(sol.v_end[0]) < 1e-12


@pytest.fixture(scope="module")
def pair_x2():
    model = rl.models.hinged_pair(length=0.005, hinge_mass=0.1)
    x2 = [e for e in rl.relative_equilibria(model, radius=1.0) if e.family == "x2"][0]
    return model, x2


@pytest.fixture(scope="module")
def energy_plan(pair_x2):
    model, x2 = pair_x2
    return control.transfer(model, x2, {"energy": 2e-8}, orbits=2, inputs="hinge", nodes=200)


def test_fuel_free_orbit_energy_manoeuvre_replays_to_its_target(energy_plan, pair_x2):
    """Raise the orbital energy of the hinged pair's centre of mass (ε = 0.005, hinge mass 0.1, at
    x₂) by 2e-8 in two orbits by the hinge torque alone, ending with the hinge back at its start
    angle and at rest. The gauss8 replay retraces the plan; DOP853 on the unreduced equations reaches
    the target to the program's discretisation error (|s|·Δt = 0.5 for the fastest mode); p exact."""
    plan = energy_plan
    model, x2 = pair_x2
    assert plan.converged, plan.status
    assert plan.planned["energy"] == pytest.approx(2e-8, rel=1e-6)
    rep = plan.replay()
    assert rep.trajectory.ok
    assert rep.achieved["energy"] == pytest.approx(2e-8, rel=1e-6)      # measured 5e-8 relative
    assert rep.deviation < 1e-8                                         # measured 3e-11
    assert rep.momentum_error < 1e-13                                   # reduced scheme: p exact
    ref = plan.replay("reference")
    assert ref.achieved["energy"] == pytest.approx(2e-8, rel=1e-5)      # measured 1.5e-7 relative
    assert ref.momentum_error < 1e-12                                   # measured 2e-14 (DOP853)
    # the stroke is closed: the hinge angle back where it started, at rest
    theta = rep.trajectory.x[:, 1] + rep.trajectory.x[:, 2]
    assert abs(theta[-1] - theta[0]) < 1e-9 and abs(rep.trajectory.xdot[-1, 1:].sum()) < 1e-9
    assert abs(theta - theta[0]).max() > 1e-4                          # ... after a real stroke
    # the energy balance: the actuator's work went in, the orbit kept 2e-8 of it
    tr = rep.trajectory
    assert abs(tr.energy[-1] - tr.energy[0] - tr.work[-1]) < 1e-14
    # the cost is what the inputs say: Σ Δt u²
    assert plan.cost == pytest.approx(plan.dt * float((plan.u ** 2).sum()), rel=1e-9)


def test_plan_file_round_trip_and_simulate_control(energy_plan, tmp_path):
    from typer.testing import CliRunner

    from routhlab.cli import app
    plan = energy_plan
    path = plan.to_netcdf(tmp_path / "plan.nc")
    back = control.load_plan(path)
    assert back.model.key == plan.model.key and back.model.hinges == plan.model.hinges
    assert np.array_equal(back.u, plan.u) and np.array_equal(back.times, plan.times)
    assert back.replay().achieved["energy"] == plan.replay().achieved["energy"]
    import xarray as xr
    with xr.open_dataset(path) as ds:
        assert ds["u"].dims == ("time", "input") and list(ds["input"].values) == ["hinge"]
    run = tmp_path / "run.nc"
    res = CliRunner().invoke(app, ["simulate", "hinged-pair", "--hinge-mass", "0.1", "--x0",
                                   ",".join(repr(float(v)) for v in plan.x0), "--xdot0", "0,0,0", "--momentum",
                                   repr(plan.momentum), "--t-end", repr(plan.duration), "--dt", repr(plan.dt),
                                   "--method", "gauss8", "--control", str(path), "--out", str(run)])
    assert res.exit_code == 0, res.output
    tr = rl.load_trajectory(run)
    assert np.abs(tr.x - plan.replay().trajectory.x).max() < 1e-12
    other = CliRunner().invoke(app, ["simulate", "hinged-pair", "--x0", "1,0,3.14", "--xdot0", "0,0,0",
                                     "--momentum", "2", "--t-end", "1", "--dt", "0.1", "--control", str(path),
                                     "--out", str(tmp_path / "x.nc")])
    assert other.exit_code == 2 and "another model" in other.output
    junk = tmp_path / "junk.nc"
    junk.write_text("not a plan")
    with pytest.raises(ControlError, match="not a routhlab plan file"):
        control.load_plan(junk)


@pytest.fixture(scope="module")
def wheel_dumbbell():
    model = rl.models.dumbbell(length=0.005, wheel=0.01)
    e = [e for e in rl.relative_equilibria(model, radius=1.0) if e.family == "F1"][0]
    return model, e


def test_wheel_raises_a_circular_orbit(wheel_dumbbell):
    """A circular orbit of larger radius needs orbital angular momentum M√(μR₁) from inside: the
    wheel takes it (it ends spinning), the gravity-gradient torque moves it to the orbit. From
    R = 1 to 1.0002 in 4 orbits: the reference replay ends on the circle of radius 1.0002 (ṙ = 0,
    at rest in the orbit frame, the orbit's e unchanged from its extended-body value 3ε²/4·…)."""
    model, e = wheel_dumbbell
    plan = control.transfer(model, e, {"radius": 1.0002}, orbits=4, inputs="wheel", nodes=200)
    assert plan.converged, plan.status
    ref = plan.replay("reference")
    tr = ref.trajectory
    assert ref.achieved["radius"] == pytest.approx(1.0002, abs=1e-12)          # measured 2e-14
    assert abs(tr.xdot[-1, 0]) < 1e-12 and abs(tr.xdot[-1, 1]) < 1e-10
    assert tr.xdot[-1, 2] < -1e-3                                             # the wheel spins (retrograde)
    el = control.orbit_elements(model, tr)
    assert el.a[-1] - el.a[0] == pytest.approx(2e-4, rel=1e-3)
    assert abs(el.e[-1] - el.e[0]) < 1e-7
    # p moved from the orbit's share into the wheel, the total exact
    assert el.orbit_angular_momentum[-1] - el.orbit_angular_momentum[0] > 1e-4
    assert ref.momentum_error < 1e-12


def test_ipopt_failure_is_reported_with_its_status(wheel_dumbbell):
    model, e = wheel_dumbbell
    with pytest.warns(RuntimeWarning, match="did not converge \\(Maximum_Iterations_Exceeded"):
        plan = control.transfer(model, e, {"radius": 1.0002}, orbits=4, inputs="wheel", nodes=200, max_iter=1)
    assert not plan.converged and plan.status == "Maximum_Iterations_Exceeded"
    with pytest.warns(RuntimeWarning, match="not converge"):
        plan.replay()


def test_bad_requests_are_clear_errors(pair_x2):
    model, x2 = pair_x2
    with pytest.raises(ControlError, match="'wheel' is not a hinge"):
        control.transfer(model, x2, {"energy": 1e-8}, inputs="wheel")
    with pytest.raises(ControlError, match="angular momentum.*momentum wheel"):
        control.transfer(model, x2, {"radius": 1.01}, inputs="hinge", orbits=2, nodes=200)
    with pytest.raises(ControlError, match="a torque bound must be > 0"):
        control.transfer(model, x2, {"energy": 1e-8}, inputs="hinge", bounds={"hinge": 0.0})
    with pytest.raises(ControlError, match="'wheel' is not one of the inputs"):
        control.transfer(model, x2, {"energy": 1e-8}, inputs="hinge", bounds={"wheel": 1.0})
    with pytest.raises(ControlError, match="give one target"):
        control.transfer(model, x2, {"apogee": 2.0}, inputs="hinge")
    with pytest.raises(ControlError, match="finite and nonzero"):
        control.transfer(model, x2, {"energy": 0.0}, inputs="hinge")
    with pytest.raises(ControlError, match="does not resolve the fastest mode.*nodes ≥ 998"):
        control.transfer(model, x2, {"energy": 1e-8}, inputs="hinge", orbits=20, nodes=400)
    with pytest.raises(ControlError, match="Gauss–Legendre"):
        control.transfer(model, x2, {"energy": 1e-8}, inputs="hinge", method="discrete_routh")
    with pytest.raises(ControlError, match="orbits"):
        control.transfer(model, x2, {"energy": 1e-8}, inputs="hinge", orbits=-1)
    singular = rl.models.hinged_pair(length=0.005)            # massless links in line at x₂
    s2 = [e for e in rl.relative_equilibria(singular, radius=1.0) if e.family == "x2"][0]
    with pytest.raises(ControlError, match="singular"):
        control.transfer(singular, s2, {"energy": 1e-8}, inputs="hinge")


def test_cli_transfer_json_and_failure_exit(tmp_path):
    from typer.testing import CliRunner

    from routhlab.cli import app
    args = ["control", "transfer", "dumbbell", "--wheel", "0.01", "--radius", "1", "--equilibrium", "F1",
            "--target", "radius=1.0002", "--orbits", "4", "--inputs", "wheel", "--nodes", "200", "--no-reference",
            "--json", "--out", str(tmp_path / "p.nc")]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["converged"] and doc["target"] == {"radius": 1.0002}
    assert doc["achieved"]["radius"] == pytest.approx(1.0002, abs=1e-12)
    assert set(doc) >= {"cost", "max_input", "momentum_error", "iterations", "solve_seconds"}
    assert (tmp_path / "p.nc").is_file()
    bad = CliRunner().invoke(app, args[:-4] + ["--bound", "wheel"])
    assert bad.exit_code == 2 and "NAME=VALUE" in bad.output
    nowheel = CliRunner().invoke(app, ["control", "transfer", "dumbbell", "--wheel", "0.01", "--radius", "1",
                                       "--equilibrium", "F1", "--target", "radius=1.0002", "--orbits", "4",
                                       "--inputs", "hinge"])
    assert nowheel.exit_code == 2 and "'hinge' is not a hinge" in nowheel.output


def test_model_from_data_round_trip():
    for m in (rl.models.hinged_pair(metric="paper"), rl.models.dumbbell(wheel=0.01, link_mass=0.3),
              rl.models.chain(masses=[1.0, 0.5, 0.2], stiffness=0.1), rl.load_model("examples/three_link_chain.toml")):
        back = rl.Model.from_data(json.loads(json.dumps(m.to_data())), {k: a.to_data() for k, a in m.hinges.items()})
        assert back.key == m.key and back.hinges == m.hinges
