"""Optimal manoeuvres by DMOC (routhlab.control.transfer, dmoc): the program against problems with
known optima, the manoeuvres replayed to their targets by the forced simulation and by the
reference, the plan's file, and every bad request a clear error."""

import json
import math

import numpy as np
import pytest

import routhlab as rl
from routhlab import control
from routhlab.control import ControlError
from routhlab.control.dmoc import Transcription, casadi
from routhlab.integrators.methods import gauss_legendre_tableau
from conftest import envelope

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
def bent_pair():
    """ε = 0.05, hinge mass 0.1, a hinge spring (k = 1e-2, rest 2π/3): the stable bent equilibrium E3,
    where the hinge reaches the orbital mode at first order (PBH index ∝ ε²)."""
    model = rl.models.hinged_pair(length=0.05, hinge_mass=0.1, hinge_stiffness=1e-2, hinge_rest_angle=2 * math.pi / 3)
    e3 = [e for e in rl.relative_equilibria(model, radius=1.0) if e.family == "E3"][0]
    return model, e3


@pytest.fixture(scope="module")
def energy_plan(bent_pair):
    model, e3 = bent_pair
    return control.transfer(model, e3, {"energy": 1e-6}, orbits=2, inputs="hinge")


def test_fuel_free_orbit_energy_manoeuvre_replays_to_its_target(energy_plan, bent_pair):
    """Raise the energy of the bent hinged pair by 1e-6 in two orbits by the hinge torque alone, the
    attitude and the hinge ending at rest at their start angles (so the energy is in the orbit's
    epicycle, for good). The gauss8 replay retraces the plan; DOP853 on the unreduced equations reaches
    the target to the program's discretisation error (|s|·Δt = 0.5 for the fastest mode); p exact."""
    plan = energy_plan
    model, e3 = bent_pair
    assert plan.converged, plan.status
    assert len(plan.u) == 191                                           # nodes=None: |s|·Δt = 0.5
    assert plan.planned["energy"] == pytest.approx(1e-6, rel=1e-8)
    rep = plan.replay()
    tr = rep.trajectory
    assert tr.ok
    assert rep.achieved["energy"] == pytest.approx(1e-6, rel=1e-8)      # measured 8e-10 relative
    assert rep.deviation < 1e-9                                         # measured 2.3e-11
    assert rep.momentum_error < 1e-14                                   # reduced scheme: p exact
    assert rep.achieved["body_rest_error"] < 1e-8                       # measured 1.2e-10
    ref = plan.replay("reference")
    assert ref.achieved["energy"] == pytest.approx(1e-6, rel=1e-5)      # measured 5.3e-7 relative
    assert ref.momentum_error < 1e-12                                   # measured 9e-15 (DOP853)
    assert ref.achieved["body_rest_error"] < 1e-6                       # measured 9.6e-8
    # a real stroke, and the actuator's work is the energy gained (gauss8's discrete work: rel 2.3e-4)
    theta = tr.x[:, 1] + tr.x[:, 2]
    assert np.abs(theta - theta[0]).max() > 1e-3
    assert tr.work[-1] == pytest.approx(1e-6, rel=1e-3)
    # the cost is what the inputs say: Σ Δt u²; the bound-free optimum uses |u| far below ω²·inertia
    assert plan.cost == pytest.approx(plan.dt * float((plan.u ** 2).sum()), rel=1e-9)


def _periapsis_momentum(model, e, ecc):
    """p of the equilibrium's configuration at rest in the orbit frame at periapsis of an orbit of
    eccentricity ecc (transfer's formula, written again; the independent check is the osculating
    eccentricity of the run that starts there)."""
    from routhlab.control.orbit import centre_of_mass
    yc = centre_of_mass(model, e.x, np.zeros(model.n), np.zeros(1), np.zeros(1))[0][0]
    nud = math.sqrt(model.mu * (1 + ecc) / np.linalg.norm(yc) ** 3)
    return rl.mechanics(model).inertia(np.insert(e.x, 1, 0.0))[1, 1] * nud


def test_apse_precession_closed_form_linearisation_and_simulation():
    """The free apse precession of a rigid dumbbell (masses 1 at ±l/2), three routes. By hand (the
    quadrupole Lagrangian L = ½M(ṙ² + r²ν̇²) + ½S(ν̇ + α̇)² + μM/r + μS(3cos²α − 1)/(2r³), S = l²/2,
    pitch free, linearised at fixed p; docs/control.md): ω = ω₀(1 + 3q/2), κ = ω₀(1 − 9q/2), q =
    l²/(4R²), so ϖ̇ = ω − κ = 3ω₀l²/(2R²). The exact linearisation (apse_precession) agrees to O(q)
    relative (measured 5.4e-4, 8.4e-5 at l = 0.05, 0.02: ∝ l²). A simulated orbit of eccentricity 0.02
    and 0.05 (gauss8, 60 orbits) turns its apse at the rate of the equilibrium of the same p to
    O(e²) + fitting (measured 0.28 %, 0.42 %) — and not at the periapsis radius's (6 %, 16 % off)."""
    for l, measured in ((0.02, 8.4e-5), (0.05, 5.4e-4)):      # the simulations below use the last, l = 0.05
        d = rl.models.dumbbell(length=l)
        e = [x for x in rl.relative_equilibria(d, radius=1.0) if x.family == "E1"][0]
        ap = control.apse_precession(d, e)
        w0 = math.sqrt(d.mu / e.x[0] ** 3)
        q = l * l / (4 * e.x[0] ** 2)
        assert ap.orbital_rate / w0 - 1 == pytest.approx(1.5 * q, rel=4 * measured)
        assert ap.kappa / w0 - 1 == pytest.approx(-4.5 * q, rel=4 * measured)
        assert ap.rate == pytest.approx(6 * q * w0, rel=2 * measured)
    for ecc, wrong in ((0.02, 0.064), (0.05, 0.156)):
        p = _periapsis_momentum(d, e, ecc)
        T = 2 * math.pi * math.sqrt((e.x[0] / (1 - ecc)) ** 3 / d.mu)
        tr = rl.simulate(d, e.x, np.zeros(2), momentum=p, t_end=60 * T, dt=T / 64, method="gauss8")
        el = control.orbit_elements(d, tr)
        assert el.e[0] == pytest.approx(ecc, rel=1e-12)                  # the start is the periapsis
        fit = np.polyfit(el.time, el.apse, 1)[0]
        guide = [x for x in rl.relative_equilibria(d, momentum=p) if x.family == "E1"][0]
        assert fit == pytest.approx(control.apse_precession(d, guide).rate, rel=0.01)
        assert abs(fit / control.apse_precession(d, e).rate - 1) > 0.5 * wrong


def test_apse_turning_manoeuvre_replays_to_its_target(bent_pair):
    """Turn the apse line of an eccentric orbit (e₀ = 0.05) by the hinge torque alone, the attitude and
    the hinge back at rest at their start angles. The bent pair's apse advances by itself by 0.160 rad
    in two orbits (the free discrete motion; apse_precession at the equilibrium of the same p says
    0.163); the program turns it 0.01 further (measured: 13 IPOPT iterations, ∫u² = 4.5e-7, max |u|
    3.7e-4). The gauss8 replay reaches the turn to 6e-12, DOP853 on the unreduced equations to
    3.4e-10; p exact."""
    model, e3 = bent_pair
    ecc = 0.05
    with pytest.warns(RuntimeWarning, match="did not converge"):     # one iteration: only the free motion is wanted
        free = control.transfer(model, e3, {"apse": 0.1}, orbits=2, inputs="hinge", eccentricity=ecc,
                                max_iter=1).planned["free_apse_change"]
    p = _periapsis_momentum(model, e3, ecc)
    guide = min(rl.relative_equilibria(model, momentum=p), key=lambda x: np.abs(x.x[1:] - e3.x[1:]).max())
    assert free == pytest.approx(2 * control.apse_precession(model, guide).per_orbit, rel=0.04)  # measured 2 %
    goal = free + 0.01
    plan = control.transfer(model, e3, {"apse": goal}, orbits=2, inputs="hinge", eccentricity=ecc)
    assert plan.converged, plan.status
    assert plan.momentum == pytest.approx(p, rel=1e-14)
    assert plan.planned["apse"] == pytest.approx(goal, abs=1e-9)
    rep = plan.replay()
    assert rep.trajectory.ok
    assert rep.achieved["apse"] == pytest.approx(goal, abs=1e-9)         # measured 6e-12
    assert rep.achieved["apse_total"] == pytest.approx(rep.achieved["apse"], abs=1e-15)   # no turn ≥ π here
    assert control.orbit_elements(model, rep.trajectory).e[0] == pytest.approx(ecc, rel=1e-12)  # the periapsis
    assert rep.deviation < 1e-9                                         # measured 6e-11
    assert rep.momentum_error < 1e-14
    assert rep.achieved["body_rest_error"] < 1e-8                       # measured 2e-10
    assert rep.achieved["eccentricity"] == pytest.approx(ecc, rel=0.01)
    ref = plan.replay("reference")
    assert ref.achieved["apse"] == pytest.approx(goal, abs=1e-8)         # measured 3.4e-10
    assert ref.momentum_error < 1e-12
    assert 0 < plan.cost < 1e-5 and plan.max_input["hinge"] < 1e-3
    # bad requests: no apse on a circle, an eccentricity out of range, a turn beyond π
    with pytest.raises(ControlError, match="circular orbit has no apse line"):
        control.transfer(model, e3, {"apse": 0.01}, orbits=2, inputs="hinge")
    for bad in (-0.1, 0.9, True, "0.1", math.nan):
        with pytest.raises(ControlError, match="eccentricity="):
            control.transfer(model, e3, {"apse": 0.01}, orbits=2, inputs="hinge", eccentricity=bad)
    with pytest.raises(ControlError, match="must lie in"):
        control.transfer(model, e3, {"apse": 4.0}, orbits=2, inputs="hinge", eccentricity=ecc)


def test_program_equations_are_the_integrators(bent_pair):
    """The program's discrete equations, solved step by step (Transcription.simulate, CasADi's
    Newton), against simulate(method="gauss8") with the same held inputs: one scheme."""
    from routhlab.control.dmoc import routhian
    from routhlab.integrators.forces import piecewise
    model, e3 = bent_pair
    red = rl.mechanics(model).reduce(e3.momentum)
    G, _ = control.input_matrix(model, "hinge")
    dt, N = 0.05, 120
    tr = Transcription(routhian(model, e3.momentum)["R"], G, e3.x, red.canonical_momentum(e3.x, np.zeros(3)), dt, N, 4)
    u = 1e-4 * np.sin(1.3 * (np.arange(N) + 0.5) * dt)[None, :]
    sim = tr.simulate(u)
    run = rl.simulate(model, e3.x, np.zeros(3), momentum=e3.momentum, t_end=N * dt, dt=dt, method="gauss8",
                      force=piecewise(np.arange(N) * dt, (G @ u).T))
    assert run.ok and np.abs(run.x - e3.x).max() > 1e-4
    assert np.abs(run.x - sim["x"].T).max() < 1e-12


def test_symmetric_start_reaches_the_orbit_only_weakly(pair_x2):
    """At x₂ (the pair straight and radial) the hinge's quadrupole changes only at second order in
    the stroke: the orbital mode's PBH index is O(ε⁴) (1.6e-10 at ε = 0.005) against O(ε²) at a bent
    equilibrium — recorded in the plan, and named in the warning when IPOPT fails."""
    model, x2 = pair_x2
    c = control.controllability(model, x2, "hinge")
    orb = [m.index for m in c.modes if abs(abs(m.eigenvalue.imag) - x2.orbital_rate) < 1e-3]
    assert orb and max(orb) < 1e-9


def test_plan_file_round_trip_and_simulate_control(energy_plan, tmp_path):
    from typer.testing import CliRunner

    from routhlab.cli import app
    plan = energy_plan
    path = plan.to_netcdf(tmp_path / "plan.nc")
    back = control.load_plan(path)
    assert back.model.key == plan.model.key and back.model.hinges == plan.model.hinges
    assert np.array_equal(back.u, plan.u) and np.array_equal(back.times, plan.times)
    assert back.replay().achieved == plan.replay().achieved
    import xarray as xr
    with xr.open_dataset(path) as ds:
        assert ds["u"].dims == ("time", "input") and list(ds["input"].values) == ["hinge"]
    run = tmp_path / "run.nc"
    res = CliRunner().invoke(app, ["simulate", "hinged-pair", "--length", "0.05", "--hinge-mass", "0.1",
                                   "--hinge-stiffness", "0.01", "--hinge-rest-angle", "2*pi/3", "--x0",
                                   ",".join(repr(float(v)) for v in plan.x0), "--xdot0", "0,0,0", "--momentum",
                                   repr(plan.momentum), "--t-end", repr(plan.duration), "--dt", repr(plan.dt),
                                   "--method", "gauss8", "--control", str(path), "--out", str(run)])
    # (simulate's default max_newton = 30 suffices here; Plan.replay raises it for strong strokes)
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


def test_wheel_circularises_an_eccentric_orbit(wheel_dumbbell):
    """From the periapsis of an orbit of eccentricity 1e-4 to the steady circle of radius 1.0002 in 4
    orbits (the wheel): the reference replay ends on the circle (ṙ = 0), and the osculating e of the
    centre of mass falls from 1e-4 to the circle's own extended-body value ν̇²|y_C|³/μ − 1 = 3q =
    3l²/(4R₁²) = 1.874e-5 (the equilibrium's ω² = ω₀²(1 + 3q); measured 1.8743e-5)."""
    model, e = wheel_dumbbell
    plan = control.transfer(model, e, {"radius": 1.0002}, orbits=4, inputs="wheel", eccentricity=1e-4)
    assert plan.converged, plan.status                                   # measured: 20 iterations
    ref = plan.replay("reference")
    assert ref.achieved["radius"] == pytest.approx(1.0002, abs=1e-11)          # measured 2.4e-13
    assert abs(ref.achieved["radial_rate"]) < 1e-11                           # measured 7e-13
    el = control.orbit_elements(model, ref.trajectory)
    assert el.e[0] == pytest.approx(1e-4, rel=1e-9)
    assert el.e[-1] == pytest.approx(3 * 0.005 ** 2 / (4 * 1.0002 ** 2), rel=1e-3)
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
    doc = envelope(res.stdout, "control transfer")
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


def test_geometric_phase_of_shape_loops():
    """The 3-link chain example at its stable E2, hinges s1, s2 driven round circles, the rest free.
    Three routes: the motion with the shape prescribed (Lagrange–Routh equations of (r, α), DOP853),
    the holonomy of the horizontal lift dq = −𝒜 ds (𝒜 = h_qq⁻¹h_qs only), and −area·F from the
    curvature (exact metric derivatives). Small loops: holonomy/(−πρ²F) → 1 as ρ² (measured 1e-4 at
    ρ = 0.025); without F's q-terms (−(∂_q𝒜₂)𝒜₁ + (∂_q𝒜₁)𝒜₂: the attitude is no symmetry in orbit)
    the estimate is off by ×1.9. Fast loops: the simulated Δα → the holonomy linearly in the period
    (the dynamic phase ∝ τ; the differences halve with τ, Richardson to 1 %)."""
    model = rl.load_model("examples/three_link_chain.toml")
    e2 = [e for e in rl.relative_equilibria(model, radius=1.0) if e.family == "E2"][0]
    ratio = {}
    for rho in (0.05, 0.025):
        L = control.shape_loop(model, e2, radius=rho, period=0.01)
        sim, hol, curv = L.attitude("alpha")
        ratio[rho] = hol / curv
    assert abs(ratio[0.025] - 1) < 3e-4 and abs(ratio[0.05] - 1) > 2.5 * abs(ratio[0.025] - 1)
    x = e2.x.copy()
    x[2] -= 0.025                                   # the centre of the ρ = 0.025 loop
    A, F = control.connection_and_curvature(model, e2.momentum, x)
    from routhlab.mechanics import mechanics
    red = mechanics(model).reduce(e2.momentum)
    h, dh = red.metric(x), red.metric_derivatives(x)
    dA = [np.linalg.solve(h[:2, :2], dh[k][:2, 2:] - dh[k][:2, :2] @ A) for k in range(4)]
    F0 = dA[2][:, 1] - dA[3][:, 0]                  # the curvature of a q-independent connection
    assert F0[1] / F[1] == pytest.approx(1.91, abs=0.05)
    sims = {tau: control.shape_loop(model, e2, radius=0.05, period=tau).attitude("alpha") for tau in (0.02, 0.01)}
    hol = sims[0.01][1]
    d = {tau: sims[tau][0] - hol for tau in sims}
    assert 1.7 < d[0.02] / d[0.01] < 2.3                                   # measured 1.88
    assert 2 * sims[0.01][0] - sims[0.02][0] == pytest.approx(hol, rel=0.01)   # measured 0.7 %
    with pytest.raises(ControlError, match="two distinct"):
        control.shape_loop(model, e2, shape=("s1",))
    with pytest.raises(ControlError, match="period"):
        control.shape_loop(model, e2, period=0.0)


@pytest.fixture(scope="module")
def chains():
    """A hinged pair written as a 2-link chain (base mass 1, hinge mass 0.1 at the joint, end mass 1,
    ε = 0.05, hinge spring 1e-2) so that the hinge angle s1 is a coordinate: bent (rest π/3, E2 at
    s1 = 0.809) and straight (rest 0: E2 radial, s1 = 0)."""
    out = {}
    for name, rest in (("bent", math.pi / 3), ("straight", 0.0)):
        m = rl.models.chain(masses=[0.1, 1.0], base_mass=1.0, lengths=0.05, stiffness=1e-2, rest_angles=rest)
        out[name] = (m, [e for e in rl.relative_equilibria(m, radius=1.0) if e.family == "E2"][0])
    return out


def test_pumping_resonances_and_the_averaged_rates(chains):
    """Which frequencies pump, and why. Bent: the stroke moves the quadrupole at Ω, and at Ω = κ (the
    orbital mode's frequency, shape held) the eccentricity grows at the averaged rate (the resonant
    harmonic of the shape's force projected on the mode) to O(ε) (measured 5.3 %); at
    0.7κ it only oscillates. Straight (symmetric): the quadrupole varies at 2Ω, so Ω = κ/2 pumps, ∝ A²
    (A = 0.1 → 0.2: ×3.99 measured), at the second-order averaged rate (measured 6 %), while Ω = κ
    barely does (the linear coupling 200× weaker than bent's)."""
    m, e = chains["bent"]
    res = control.pumping(m, e, amplitude=0.02, orbits=8)
    assert res.frequency == res.orbital_frequency
    assert res.rate == pytest.approx(res.predicted, rel=0.1)
    assert res.eccentricity[-1] > 10 * res.eccentricity[0]
    # the pumped epicycle has frequency Ω in the orbit frame: its apse turns at ω − Ω (measured 2 %)
    assert res.apse_rate == pytest.approx(res.predicted_apse_rate, rel=0.05)
    off = control.pumping(m, e, amplitude=0.02, frequency=0.7 * res.orbital_frequency, orbits=8)
    assert off.predicted == 0.0 and abs(off.rate) < 0.1 * res.rate
    assert math.isnan(off.predicted_apse_rate)      # two epicycles of comparable size: no single rate
    ms, es = chains["straight"]
    lin = control.pumping(ms, es, amplitude=0.02, orbits=8)
    assert lin.rate < 0.02 * res.rate and lin.predicted < 0.02 * res.predicted
    half = {A: control.pumping(ms, es, amplitude=A, frequency=0.5 * lin.orbital_frequency, orbits=8)
            for A in (0.1, 0.2)}
    assert half[0.2].rate / half[0.1].rate == pytest.approx(4.0, rel=0.05)
    for A in half:
        assert half[A].rate == pytest.approx(half[A].predicted, rel=0.1)
        # the resonant harmonic is 2Ω = κ: the apse turns at ω − 2Ω (measured 1.8 %; ω − Ω would be 40× off)
        assert half[A].apse_rate == pytest.approx(half[A].predicted_apse_rate, rel=0.05)
    with pytest.raises(ControlError, match="shape coordinate"):
        control.pumping(m, e, coordinate="alpha")
    with pytest.raises(ControlError, match="orbits"):
        control.pumping(m, e, orbits=2)


def test_bad_options_of_the_new_paths(energy_plan, chains, tmp_path):
    """One bad input per new option: each a clear error, and a replay that fails says so."""
    from typer.testing import CliRunner

    from routhlab.cli import app
    plan = energy_plan
    with pytest.raises(ControlError, match="must divide the plan's node spacing"):
        plan.replay(dt=plan.dt * 0.7)
    with pytest.warns(RuntimeWarning, match="stopped early \\(newton failed"):
        rep = plan.replay(max_newton=1)
    assert rep.achieved == {} and not rep.trajectory.ok and len(rep.trajectory.time) >= 1
    m, e = chains["bent"]
    with pytest.raises(ControlError, match="amplitude"):
        control.pumping(m, e, amplitude=0.0)
    with pytest.raises(ControlError, match="frequency"):
        control.pumping(m, e, frequency=-1.0)
    chain = rl.load_model("examples/three_link_chain.toml")
    e2 = [x for x in rl.relative_equilibria(chain, radius=1.0) if x.family == "E2"][0]
    with pytest.raises(ControlError, match="loops"):
        control.shape_loop(chain, e2, loops=0)
    from routhlab.model import model_from_dict
    with pytest.raises(rl.ModelError, match="hinges.motor must be a table"):
        model_from_dict({"coordinates": ["r", "alpha"], "masses": [{"mass": 1.0}], "hinges": {"motor": 1.0}})
    base = ["control", "transfer", "dumbbell", "--wheel", "0.01", "--radius", "1", "--equilibrium", "F1",
            "--orbits", "4", "--inputs", "wheel", "--nodes", "200", "--no-reference"]
    for target, msg in (("radius=big", "is not a number"), ("spin=0.1", "give one target"),
                        ("radius", "NAME=VALUE"), ("apse=0.1", "circular orbit has no apse line"),
                        ("apse=0.1 --eccentricity 0.9", "eccentricity=0.9")):
        res = CliRunner().invoke(app, base + ["--target"] + target.split())
        assert res.exit_code == 2 and msg in res.output, (target, res.output)
    res = CliRunner().invoke(app, base + ["--target", "radius=1.0002", "--bound", "wheel=-1"])
    assert res.exit_code == 2 and "torque bound must be > 0" in res.output
