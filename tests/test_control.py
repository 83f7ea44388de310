"""Linear control at relative equilibria (routhlab.control): controllability against systems with
known answers, LQR's closed loop, and the closed loop run by the forced variational integrator."""

import math

import numpy as np
import pytest

import routhlab as rl
from routhlab import control
from routhlab.control.linear import PBH_TOL, first_order, kalman_rank, modes
from conftest import envelope

EPS = 0.005


def _family_point(model, label, alpha=math.pi / 6):
    eqs = rl.relative_equilibria(model, radius=1.0)
    return [f for f in eqs.families if f.label == label][0].at(alpha=alpha)


@pytest.fixture(scope="module")
def paper_pair():
    return rl.models.hinged_pair(length=EPS, metric="paper")


def test_textbook_gyroscopic_system():
    """ẍ + gJẋ + diag(k₁, k₂)x = e₁u: with g = 0 the second oscillator is out of reach (PBH
    deficiency 1 at ±i√k₂, Kalman rank 2); any g ≠ 0 couples it in (rank 4). Closed forms."""
    h, K, G = np.eye(2), np.diag([1.0, 2.25]), np.array([[1.0], [0.0]])
    for g, rank in ((0.0, 2), (0.3, 4)):
        A, B = first_order(h, g * np.array([[0.0, 1.0], [-1.0, 0.0]]), K, G)
        ms = modes(A, B, ("u",))
        assert kalman_rank(A, B) == rank
        unreached = sorted(abs(m.eigenvalue.imag) for m in ms if not m.controllable)
        if g == 0:
            assert unreached == pytest.approx([1.5, 1.5], abs=1e-12)     # ±i√k₂
            assert all(m.index < 1e-14 for m in ms if not m.controllable)
            assert all(m.index > 0.1 for m in ms if m.controllable)
        else:
            assert unreached == [] and min(m.index for m in ms) > 1e-3


def test_hinge_reaches_every_mode_of_x4_the_orbit_only_through_the_quadrupole(paper_pair):
    """Printed-metric x₄ (unstable, real pair ±0.502): the hinge torque reaches every mode; the
    orbital (epicyclic) mode near ±iω only weakly, through the mass quadrupole: its PBH index scales
    as ε² = (l/R)² (measured ratio between ε = 0.005 and 0.05 ≈ 100)."""
    c = control.controllability(paper_pair, _family_point(paper_pair, "x4"), "hinge")
    assert c.controllable and c.kalman_rank == 6
    orbital = [m for m in c.modes if abs(abs(m.eigenvalue.imag) - c.orbital_rate) < 1e-3]
    assert len(orbital) == 2
    far = rl.models.hinged_pair(length=10 * EPS, metric="paper")
    c10 = control.controllability(far, _family_point(far, "x4"), "hinge")
    orbital10 = [m for m in c10.modes if abs(abs(m.eigenvalue.imag) - c10.orbital_rate) < 1e-3]
    ratio = orbital10[0].index / orbital[0].index
    assert 70 < ratio < 130, ratio
    assert PBH_TOL < orbital[0].index < 1e-4


def test_x5_hinge_misses_the_neutral_modes_and_lqr_stabilises_the_rest(paper_pair):
    """Printed-metric x₅ (β = −α, the links folded onto one line): the hinge torque reaches the
    unstable pair ±0.606 but, exactly (index at rounding), neither the family direction (zero
    pair) nor the orbital mode ±iω; LQR on the controllable subspace moves the unstable pair into
    the left half plane and leaves the neutral modes where they are."""
    e = _family_point(paper_pair, "x5")
    c = control.controllability(paper_pair, e, "hinge")
    unstable = [m for m in c.modes if m.eigenvalue.real > 0.1]
    assert len(unstable) == 1 and unstable[0].controllable
    missed = c.uncontrollable_modes
    assert sum(m.multiplicity for m in missed) == 6 - c.kalman_rank == 4       # ±iω and the family's zero pair
    assert all(abs(m.eigenvalue.real) < 1e-9 and m.index < 1e-13 for m in missed)
    ctl = control.lqr(paper_pair, e, "hinge")
    assert ctl.details["controllable_dimension"] == 2 and not ctl.details["asymptotically_stable"]
    cl = ctl.closed_loop_spectrum
    assert cl.real.max() < 1e-9
    assert sorted(np.round(np.abs(cl[np.abs(cl.real) < 1e-9].imag), 6)) == \
        sorted(np.round(np.abs([m.eigenvalue.imag for m in missed for _ in range(m.multiplicity)]), 6))


def test_closed_loop_spectrum_is_that_of_a_minus_bk(paper_pair):
    ctl = control.lqr(paper_pair, _family_point(paper_pair, "x4"), "hinge")
    direct = np.linalg.eigvals(ctl.A - ctl.B @ ctl.gain)
    np.testing.assert_allclose(np.sort_complex(ctl.closed_loop_spectrum), np.sort_complex(direct), atol=1e-12)
    assert ctl.closed_loop_spectrum.real.max() < 0 and ctl.details["asymptotically_stable"]
    data = ctl.to_data()
    assert data["controllable"] is True and len(data["closed_loop_spectrum"]) == 6


@pytest.mark.parametrize("label", ["x4", "x5"])
def test_lqr_stabilises_the_nonlinear_motion(paper_pair, label):
    """From a 1e-3 perturbation of the unstable equilibrium the free motion leaves (Newton fails
    within 20 orbits); with the LQR hinge torque it stays within the perturbation (x₅: its
    neutral modes remain) and, at x₄, decays below 1e-4 in 5 orbits. The torque is internal: p is
    exact and the energy changes by the work of the torque."""
    e = _family_point(paper_pair, label)
    ctl = control.lqr(paper_pair, e, "hinge")
    T = 2 * math.pi / e.orbital_rate
    x0 = e.x + np.array([0.0, 1e-3, -0.5e-3])
    run = dict(momentum=e.momentum, t_end=20 * T, dt=T / 64, method="midpoint")
    free = rl.simulate(paper_pair, x0, np.zeros(3), **run)
    assert not free.ok or np.abs(free.x[-1] - e.x).max() > 0.1
    tr = rl.simulate(paper_pair, x0, np.zeros(3), force=ctl, **run)
    assert tr.ok
    dev = np.abs(tr.x - e.x).max(axis=1)
    assert dev.max() <= 2e-3
    if label == "x4":
        assert dev[5 * 64:].max() < 1e-4
    drift = (tr.energy - tr.energy[0]) - tr.work
    assert np.abs(drift).max() < 1e-12 * abs(tr.energy[0])


def test_control_errors_name_what_to_do(paper_pair):
    e = _family_point(paper_pair, "x4")
    with pytest.raises(control.ControlError, match=r"'wheel' is not a hinge of the model 'hinged_pair'.*\['hinge'\]"):
        control.controllability(paper_pair, e, ["wheel"])
    with pytest.raises(control.ControlError, match="name at least one actuated hinge"):
        control.controllability(paper_pair, e, [])
    db = rl.models.dumbbell(length=EPS)
    eq = rl.relative_equilibria(db, radius=1.0).isolated[0]
    with pytest.raises(control.ControlError, match="has no hinge to actuate.*momentum wheel"):
        control.controllability(db, eq, "hinges")
    phys = rl.models.hinged_pair(length=EPS)
    x2 = [q for q in rl.relative_equilibria(phys, radius=1.0).isolated if q.family == "x2"][0]
    with pytest.raises(control.ControlError, match="reduced metric h is singular there"):
        control.lqr(phys, x2, "hinge")
    with pytest.raises(control.ControlError, match=r"lqr\(Q=...\): Q must be a symmetric positive semi-definite \(6, 6\)"):
        control.lqr(paper_pair, e, "hinge", Q=np.eye(3))
    with pytest.raises(control.ControlError, match=r"lqr\(R=...\): R must be a symmetric positive definite \(1, 1\)"):
        control.lqr(paper_pair, e, "hinge", R=[[-1.0]])
    with pytest.raises(control.ControlError, match="no gain yet"):
        control.controllability(paper_pair, e, "hinge").as_force()
    with pytest.raises(control.ControlError, match=r"inputs=None: name the actuated hinges"):
        control.controllability(paper_pair, e, None)
    with pytest.raises(control.ControlError, match=r"equilibrium: found for another model"):
        control.controllability(rl.models.hinged_pair(length=EPS, metric="paper", wheel=1e-6), e, "hinge")
    ctl = control.lqr(paper_pair, e, "hinge")
    v = np.r_[np.ones(3), np.zeros(3)]
    assert control.lqr(paper_pair, e, "hinge", Q=np.outer(v, v) + 1e-3 * np.eye(6)).gain.shape == (1, 6)
    other = rl.models.hinged_pair(length=0.02, metric="paper")
    with pytest.raises(control.ControlError, match="written for another model"):
        control.feedback_from_data(other, ctl.to_data())
    with pytest.raises(control.ControlError, match=r"members=4.0"):
        control.region_of_attraction(ctl, members=4.0)


def test_cli_control_lqr(paper_pair):
    """`routhlab control lqr`: the JSON names controllability, the gain and both spectra, equal to
    the API's; an impossible request exits non-zero with the reason."""

    from typer.testing import CliRunner

    from routhlab.cli import app
    runner = CliRunner()
    args = ["control", "lqr", "hinged-pair", "--metric", "paper", "--radius", "1", "--equilibrium", "x4",
            "--at", "alpha=pi/6", "--inputs", "hinge"]
    res = runner.invoke(app, args + ["--json"])
    assert res.exit_code == 0, res.output
    doc = envelope(res.stdout, "control lqr")
    ctl = control.lqr(paper_pair, _family_point(paper_pair, "x4"), "hinge")
    assert doc["controllable"] is True and doc["inputs"] == ["hinge"]
    np.testing.assert_allclose(doc["gain"], ctl.gain, rtol=1e-8, atol=1e-12)
    assert len(doc["closed_loop_spectrum"]) == len(doc["open_loop_spectrum"]) == 6
    assert max(s[0] for s in doc["closed_loop_spectrum"]) < 0
    res = runner.invoke(app, args)
    assert res.exit_code == 0 and "controllable (Kalman rank 6 of 6)" in " ".join(res.output.split())
    res = runner.invoke(app, ["control", "lqr", "hinged-pair", "--radius", "1", "--equilibrium", "x2"])
    assert res.exit_code == 2 and "reduced metric h is singular" in " ".join(res.output.split())
    res = runner.invoke(app, args[:-1] + ["wheel"])
    assert res.exit_code == 2 and "'wheel' is not a hinge" in " ".join(res.output.split())


def test_orbit_elements_of_a_kepler_ellipse():
    """A point mass: a from vis-viva, e from e² = 1 + 2εh²/μ², the apse angle −f₀ with f₀ the true
    anomaly of the start (cos f₀ = (h²/(μr₀) − 1)/e, ṙ₀ > 0 after periapsis); all constant."""
    m = rl.models.point_mass(mass=2.0, mu=3.0)
    r0, rd0, nd0, mu = 1.0, 0.1, 1.9, 3.0
    tr = rl.simulate(m, [r0], [rd0], nu_dot0=nd0, t_end=10.0, dt=0.01, method="gauss12", save_every=10)
    el = control.orbit_elements(m, tr)
    eps = 0.5 * (rd0**2 + (r0 * nd0) ** 2) - mu / r0
    h = r0**2 * nd0
    e = math.sqrt(1 + 2 * eps * h**2 / mu**2)
    f0 = math.acos((h**2 / (mu * r0) - 1) / e)
    np.testing.assert_allclose(el.a, -mu / (2 * eps), rtol=1e-13)
    np.testing.assert_allclose(el.e, e, rtol=1e-13)
    np.testing.assert_allclose(el.apse, -f0, atol=1e-12)
    np.testing.assert_allclose(el.orbit_angular_momentum, 2.0 * h, rtol=1e-13)
    assert np.abs(el.body_energy).max() < 1e-13 and np.abs(el.body_angular_momentum).max() < 1e-13


def test_centre_of_mass_against_the_hinged_pair_geometry():
    """Independent route: the tips at r u(ν) + l u(ν − α) and r u(ν) + l u(ν + β) (paper §5), their
    mean and its time derivative written by hand."""
    hp = rl.models.hinged_pair(length=0.01, metric="paper")
    tr = rl.simulate(hp, [1.0, 0.3, 2.5], [0.01, 0.02, -0.03], nu_dot0=1.0, t_end=3.0, dt=0.05, method="gauss8")
    R, V = control.centre_of_mass(hp, tr.x, tr.xdot, tr.nu, tr.nu_dot)
    u = lambda a: np.stack([np.cos(a), np.sin(a)], axis=-1)  # noqa: E731
    du = lambda a: np.stack([-np.sin(a), np.cos(a)], axis=-1)  # noqa: E731
    r, al, be = tr.x.T
    rd, ald, bed = tr.xdot.T
    nu, nd = tr.nu, tr.nu_dot
    l = 0.01
    Rh = r[:, None] * u(nu) + 0.5 * l * (u(nu - al) + u(nu + be))
    Vh = rd[:, None] * u(nu) + (r * nd)[:, None] * du(nu) + 0.5 * l * (((nd - ald)[:, None]) * du(nu - al)
                                                                     + ((nd + bed)[:, None]) * du(nu + be))
    np.testing.assert_allclose(R, Rh, atol=1e-14)
    np.testing.assert_allclose(V, Vh, atol=1e-14)


@pytest.mark.parametrize("eps", [0.005, 0.02])
def test_the_taut_pair_in_circular_orbit_has_an_eccentric_centre_of_mass(eps):
    """At x₂ the centre of mass moves on a circle of radius R at the rate ω of eq. (61),
    ω² = μ/(2R)(1/(R+l)² + 1/(R−l)²) > μ/R³: its osculating Kepler orbit has e = ω²R³/μ − 1 exactly
    (= 3ε² + 5ε⁴ + …) and a = R/(2 − ω²R³/μ) — the gravity gradient of the body, seen as an orbit."""
    from routhlab.paper import family_closed_forms
    hp = rl.models.hinged_pair(length=eps, metric="paper")
    eq = [q for q in rl.relative_equilibria(hp, radius=1.0) if q.family == "x2"][0]
    tr = rl.simulate(hp, eq.x, [0.0, 0.0, 0.0], momentum=eq.momentum, t_end=2.0, dt=0.1, method="gauss12")
    el = control.orbit_elements(hp, tr)
    w2, _ = family_closed_forms("x2", 1.0, eps)
    np.testing.assert_allclose(el.e, w2 - 1.0, rtol=1e-10)
    np.testing.assert_allclose(el.a, 1.0 / (2.0 - w2), rtol=1e-13)


def test_orbit_elements_vary_at_the_order_of_the_quadrupole():
    """Free libration about x₂: the centre of mass's a oscillates at O(ε²) (×4 from ε to 2ε)."""
    spread = []
    for eps in (0.005, 0.01):
        hp = rl.models.hinged_pair(length=eps, metric="paper")
        eq = [q for q in rl.relative_equilibria(hp, radius=1.0) if q.family == "x2"][0]
        tr = rl.simulate(hp, eq.x, [0.0, 0.01, -0.01], momentum=eq.momentum, t_end=40.0, dt=0.05, method="gauss12")
        spread.append(np.ptp(control.orbit_elements(hp, tr).a))
    assert 3.8 < spread[1] / spread[0] < 4.2, spread


def test_region_of_attraction_by_sampled_perturbations(paper_pair):
    """The LQR hinge torque at x₄ holds every sampled perturbation of attitude and shape up to
    0.03 rad (and rates ω·0.03) over 10 orbits; at 1 rad the linear feedback loses members — the
    estimate can fail, and says where."""
    ctl = control.lqr(paper_pair, _family_point(paper_pair, "x4"), "hinge")
    ra = control.region_of_attraction(ctl, amplitudes=(1e-3, 3e-2, 1.0), members=12, orbits=10)
    assert list(ra.fraction[:2]) == [1.0, 1.0] and ra.fraction[2] < 1.0
    assert ra.radius == pytest.approx(3e-2) and ra.coordinates == ("alpha", "beta")
    assert np.all(ra.final_deviation[0] < 1e-3)
    with pytest.raises(control.ControlError, match=r"coordinates=\['gamma'\]\): choose among"):
        control.region_of_attraction(ctl, coordinates=["gamma"])


def test_cli_simulate_with_feedback_from_an_lqr_document(tmp_path, paper_pair):
    """`routhlab control lqr --json > lqr.json; routhlab simulate ... --feedback lqr.json`: the closed loop
    from the command line holds x₄ (the same feedback as the API's), and the energy balance is printed;
    a document for another model is refused with the reason."""

    from typer.testing import CliRunner

    from routhlab.cli import app
    runner = CliRunner()
    res = runner.invoke(app, ["control", "lqr", "hinged-pair", "--metric", "paper", "--radius", "1", "--equilibrium",
                              "x4", "--at", "alpha=pi/6", "--json"])
    doc = envelope(res.stdout, "control lqr")
    (tmp_path / "lqr.json").write_text(res.stdout)          # the envelope itself: --feedback reads it
    x0 = np.array(doc["x"]) + [0.0, 1e-3, -5e-4]
    T = 2 * math.pi / doc["orbital_rate"]
    res = runner.invoke(app, ["simulate", "hinged-pair", "--metric", "paper", "--x0", ",".join(f"{v:.17g}" for v in x0),
                              "--xdot0", "0,0,0", "--momentum", f"{doc['momentum']:.17g}", "--t-end", f"{10 * T:.17g}",
                              "--dt", f"{T / 64:.17g}", "--out", str(tmp_path / "run.nc"),
                              "--feedback", str(tmp_path / "lqr.json")])
    assert res.exit_code == 0, res.output
    assert "energy-balance error" in " ".join(res.output.split())
    tr = rl.load_trajectory(tmp_path / "run.nc")
    assert tr.ok and np.abs(tr.x[-1] - np.array(doc["x"])).max() < 1e-4
    api = rl.simulate(paper_pair, x0, np.zeros(3), momentum=doc["momentum"], t_end=10 * T, dt=T / 64,
                      force=control.feedback_from_data(paper_pair, doc))
    np.testing.assert_array_equal(api.x[-1], tr.x[-1])
    res = runner.invoke(app, ["simulate", "chain", "--masses", "1,1,1", "--lengths", "0.01", "--x0", "1,0,0,0",
                              "--xdot0", "0,0,0,0", "--nu-dot0", "1", "--t-end", "1", "--dt", "0.1",
                              "--out", str(tmp_path / "c.nc"), "--feedback", str(tmp_path / "lqr.json")])
    assert res.exit_code == 2 and "written for another model ('hinged_pair'" in " ".join(res.output.split())


def _with_wheel_point(model_w, e):
    """The equilibrium e of the wheel-less model as (x, p) of the model with a wheel (wheel angle 0,
    at rest relative to its body: p from eq. 47 with the wheel's inertia)."""
    x = np.r_[e.x, 0.0]
    n = len(x)
    p = rl.mechanics(model_w).momentum(np.insert(x, 1, 0.0), np.insert(np.zeros(n), 1, e.orbital_rate))
    return x, p


def test_a_momentum_wheel_is_an_internal_actuator():
    """dumbbell(wheel=J): a rotor at the centre of mass, its angle relative to the link a new
    coordinate, its motor torque a hinge. Driven open loop, p stays exact (the torque moves angular
    momentum between wheel and body) and the energy changes by the motor's work."""
    db = rl.models.dumbbell(length=0.005, wheel=1e-6)
    assert db.coordinates == ("r", "alpha", "wheel") and set(db.hinges) == {"wheel"} and db.periodic[2]
    assert rl.models.dumbbell(length=0.005, wheel=0.0).key == rl.models.dumbbell(length=0.005).key
    G, _ = control.input_matrix(db, "wheel")
    torque = rl.integrators.forces.piecewise([0.0, 5.0, 10.0], (G @ np.array([[1e-9, -2e-9, 0.0]])).T)
    # unreduced (q with ν, p not imposed): the momentum recomputed from (q, q̇) is a real check
    tr = rl.simulate(db, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0], nu_dot0=1.0, t_end=10.0, dt=0.01, force=torque,
                     method="unreduced_midpoint")
    assert tr.ok and abs(tr.xdot[500, 2]) > 1e-3   # spun up relative to the link (J = 1e-6, τ = 1e-9 for 5 time units)
    p = np.array([rl.mechanics(db).momentum(np.insert(x, 1, nu), np.insert(xd, 1, nd))
                  for x, xd, nu, nd in zip(tr.x, tr.xdot, tr.nu, tr.nu_dot)])
    assert np.ptp(p) < 1e-13 * abs(p[0])
    assert np.abs(tr.energy - tr.energy[0] - tr.work).max() < 1e-12 * abs(tr.energy[0])


def test_wheel_stabilises_the_along_track_dumbbell():
    """The dumbbell along the track (α = π/2) is unstable (±√3 ω, the gravity gradient); a wheel
    torque reaches every mode and LQR holds it: a 1e-3 attitude error decays below 1e-5 in 20
    orbits, where the free dumbbell tumbles."""
    db = rl.models.dumbbell(length=0.005, wheel=1e-6)
    e = [q for q in rl.relative_equilibria(rl.models.dumbbell(length=0.005), radius=1.0).isolated
         if abs(q.x[1] - math.pi / 2) < 1e-6][0]
    x, p = _with_wheel_point(db, e)
    c = control.controllability(db, (x, p), "wheel")
    assert c.controllable and c.kalman_rank == 6
    assert max(m.eigenvalue.real for m in c.modes) == pytest.approx(math.sqrt(3) * c.orbital_rate, rel=1e-4)
    ctl = control.lqr(db, (x, p), "wheel")
    T = 2 * math.pi / ctl.orbital_rate
    run = dict(momentum=p, t_end=20 * T, dt=T / 64)
    tr = rl.simulate(db, x + [0.0, 1e-3, 0.0], np.zeros(3), force=ctl, **run)
    free = rl.simulate(db, x + [0.0, 1e-3, 0.0], np.zeros(3), **run)
    assert tr.ok and abs(tr.x[-1, 1] - x[1]) < 1e-5 and np.abs(tr.x[:, 1] - x[1]).max() <= 1.01e-3
    assert abs(free.x[-1, 1] - x[1]) > 0.1
    with pytest.raises(control.ControlError, match=r"not a relative equilibrium at momentum"):
        control.controllability(db, (x + [0.0, 0.1, 0.0], p), "wheel")


def test_hinge_and_wheel_together_reach_what_each_misses(paper_pair):
    """Printed-metric x₄ with a wheel on link 1: the hinge alone misses the wheel's own modes (its
    angle and spin), the wheel alone misses a zero pair of the pair's shape; together every mode
    is reached (Kalman rank 8)."""
    pw = rl.models.hinged_pair(length=EPS, metric="paper", wheel=1e-6)
    x, p = _with_wheel_point(pw, _family_point(paper_pair, "x4"))
    alone = {inp: control.controllability(pw, (x, p), inp) for inp in ("hinge", "wheel")}
    both = control.controllability(pw, (x, p), ["hinge", "wheel"])
    assert not alone["hinge"].controllable and not alone["wheel"].controllable
    assert both.controllable and both.kalman_rank == 8
    for inp, c in alone.items():
        # one zero-eigenvalue direction out of reach each (a Jordan pair: Kalman rank 6 of 8), neutral
        assert c.kalman_rank == 6 and [m.uncontrollable for m in c.uncontrollable_modes] == [1]
        assert abs(c.uncontrollable_modes[0].eigenvalue) < 1e-6 and c.stabilisable
        ctl = control.lqr(pw, (x, p), inp)          # the unstable pair ±0.502 is reached: held, neutral modes left
        assert not ctl.details["asymptotically_stable"] and ctl.closed_loop_spectrum.real.max() < 1e-5
        assert np.sort(ctl.closed_loop_spectrum.real)[-3] < -1e-4
    assert control.lqr(pw, (x, p), ["hinge", "wheel"]).details["asymptotically_stable"]


def test_new_error_paths_name_the_argument(tmp_path, paper_pair):
    from typer.testing import CliRunner

    from routhlab.cli import app
    ctl = control.lqr(paper_pair, _family_point(paper_pair, "x4"), "hinge")
    with pytest.raises(control.ControlError, match=r"region_of_attraction\(decay=0.0\): expected a factor"):
        control.region_of_attraction(ctl, decay=0.0)
    with pytest.raises(ValueError, match=r"centre_of_mass: expected rows of x and xdot"):
        control.centre_of_mass(paper_pair, np.zeros((2, 3)), np.zeros((2, 3)), 0.0, [1.0, 1.0])
    with pytest.raises(rl.ModelError, match=r"dumbbell\(wheel=-1\): wheel must be >= 0"):
        rl.models.dumbbell(wheel=-1)
    runner = CliRunner()
    (tmp_path / "bad.json").write_text("{bad")
    base = ["simulate", "hinged-pair", "--x0", "1,0,3.14", "--xdot0", "0,0,0", "--nu-dot0", "1", "--t-end", "1",
            "--dt", "0.1", "--out", str(tmp_path / "q.nc"), "--feedback"]
    for f in ("bad.json", "missing.json"):
        res = runner.invoke(app, base + [str(tmp_path / f)])
        assert res.exit_code == 2 and "cannot read it as JSON" in " ".join(res.output.split())
    res = runner.invoke(app, ["control", "lqr", "hinged-pair", "--metric", "paper", "--radius", "1",
                              "--equilibrium", "x4", "--at", "foo=1"])
    assert res.exit_code == 2 and "--at 'foo=1'" in " ".join(res.output.split())


def test_three_link_chain_unstable_equilibrium_held_by_its_hinges():
    """The example chain (examples/three_link_chain.toml, springs and [actuators] hinge1, hinge2 with
    bounds 1e-3) at E1 (unstable pair ±1.734, modes 1.005 … 11.62). Each hinge alone reaches every mode
    (PBH and the Kalman rank agree: 8 — the raw-Krylov SVD had counted the weak orbital mode out, index
    4.8e-7, and the LQR built on that subspace left it at Re s = +0.012); its LQR closed loop is
    asymptotically stable but strongly non-normal: a 1e-5 attitude/shape perturbation swings 90× before
    it decays (measured), so from 1e-3 the run leaves the linear regime. Both declared actuators
    together (22× at 1e-5) hold a 1e-3 perturbation in the nonlinear run; the free motion leaves."""
    model = rl.load_model("examples/three_link_chain.toml")
    assert dict(model.actuators) == {"hinge1": 1e-3, "hinge2": 1e-3}
    e1 = [e for e in rl.relative_equilibria(model, radius=1.0) if e.family == "E1"][0]
    assert e1.verdict == "unstable"
    one = control.lqr(model, e1, "hinge1")
    assert one.controllable and one.kalman_rank == 8
    assert all(m.index > PBH_TOL for m in one.modes)
    assert np.all(one.closed_loop_spectrum.real < 0)
    np.testing.assert_allclose(np.sort_complex(one.closed_loop_spectrum),
                               np.sort_complex(np.linalg.eigvals(one.A - one.B @ one.gain)), rtol=1e-12)
    ctl = control.lqr(model, e1, "hinges")             # the model's declared actuators
    assert ctl.inputs == ("hinge1", "hinge2") and np.all(ctl.closed_loop_spectrum.real < 0)
    T = 2 * math.pi / e1.orbital_rate
    x0 = e1.x + 1e-3 * np.array([0.0, 1.0, -1.0, 0.5])
    run = dict(momentum=e1.momentum, t_end=10 * T, dt=T / 256, method="midpoint")
    closed = rl.simulate(model, x0, np.zeros(4), force=ctl.as_force(saturate=False), **run)   # (bounds never met)
    free = rl.simulate(model, x0, np.zeros(4), **run)
    dev = np.abs(closed.x[:, 1:] - e1.x[1:]).max(axis=1)
    assert closed.ok and dev.max() < 0.05 and dev[-1] < 1e-4        # measured 0.024 (2 orbits), 3e-5
    assert np.abs(closed.force).max() < 1e-3                          # under the bounds (7.5e-4): never saturated
    assert not free.ok or np.abs(free.x[:, 1:] - e1.x[1:]).max() > 0.1
    with pytest.raises(control.ControlError, match="carries no actuator"):
        control.controllability(rl.models.chain(actuators="hinge1"), (np.zeros(3), 1.0), "hinge2")


def test_lqr_saturates_at_the_actuator_bound(paper_pair):
    """x₄ with its hinge torque bounded at 0.3× the unsaturated loop's peak (2.0e-7 from a 1e-3
    perturbation): the closed loop's torque never exceeds the bound (it sits on it for 1.6 % of the
    run) and still brings the pair back (deviation 4e-5 after 10 orbits, as unsaturated)."""
    x4 = _family_point(paper_pair, "x4")
    T = 2 * math.pi / x4.orbital_rate
    x0 = x4.x + np.array([0.0, 1e-3, -5e-4])
    run = dict(momentum=x4.momentum, t_end=10 * T, dt=T / 64, method="midpoint")
    free_peak = np.abs(rl.simulate(paper_pair, x0, np.zeros(3), force=control.lqr(paper_pair, x4, "hinge"),
                                   **run).force[:, 1]).max()
    bound = 0.3 * free_peak
    bounded = rl.models.hinged_pair(length=EPS, metric="paper", actuators={"hinge": bound})
    ctl = control.lqr(bounded, _family_point(bounded, "x4"), "hinge")
    assert ctl.saturated()
    tr = rl.simulate(bounded, x0, np.zeros(3), force=ctl, **run)
    u = tr.force[:, 1]                              # Q = u·(0, 1, 1)
    assert tr.ok and np.abs(u).max() <= bound * (1 + 1e-12)
    assert np.mean(np.abs(u) >= bound * (1 - 1e-9)) > 0.005
    assert np.abs(tr.x[-1] - x4.x).max() < 1e-4
    with pytest.raises(control.ControlError, match="torque bound must be > 0"):
        ctl.as_force(bounds={"hinge": 0.0})


def test_actuators_declared_in_builders_and_files():
    m = rl.models.hinged_pair(actuators="hinge=1e-3")
    assert dict(m.actuators) == {"hinge": 1e-3}
    assert dict(rl.models.hinged_pair(wheel=1e-6, actuators="hinges").actuators) == {"hinge": math.inf,
                                                                                     "wheel": math.inf}
    assert dict(rl.models.dumbbell(wheel=0.01, actuators={"wheel": 2e-4}).actuators) == {"wheel": 2e-4}
    with pytest.raises(rl.ModelError, match="'hinge' is not a hinge of this model.*wheel=J"):
        rl.models.dumbbell(actuators="hinge")
    with pytest.raises(rl.ModelError, match="torque bound must be > 0"):
        rl.models.chain(actuators={"hinge1": -1.0})
    with pytest.raises(rl.ModelError, match="'x' is not a torque bound"):
        rl.models.chain(actuators="hinge1=x")
    from routhlab.model import model_from_dict
    base = {"coordinates": ["r", "alpha"], "masses": [{"mass": 1.0, "path": [{"length": 0.01, "angle": {"alpha": 1.0}}]},
                                                      {"mass": 1.0}]}
    with pytest.raises(rl.ModelError, match="'motor' is not a hinge"):
        model_from_dict({**base, "actuators": {"motor": 1.0}})
    with pytest.raises(rl.ModelError, match="actuators.motor must be a torque bound"):
        model_from_dict({**base, "hinges": {"motor": {"alpha": 1.0}}, "actuators": {"motor": "big"}})
    wheel = rl.models.dumbbell(length=0.005, wheel=0.01, actuators={"wheel": 1e-5})
    f1 = [e for e in rl.relative_equilibria(wheel, radius=1.0) if e.family == "F1"][0]
    plan = control.transfer(wheel, f1, {"radius": 1.0002}, orbits=4, inputs="wheel", nodes=200)
    assert plan.converged and plan.bounds == {"wheel": 1e-5} and plan.max_input["wheel"] <= 1e-5
