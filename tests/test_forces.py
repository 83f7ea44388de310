"""Generalised forces in every scheme (issue 12): the discrete Lagrange–d'Alembert principle.

Internal torques on attitude and shape leave the momentum exactly conserved (the unreduced
midpoint keeps π_ν to rounding; the DOP853 reference on the full Euler–Lagrange equations keeps
it to its tolerance: the force is internal in the unreduced equations too); the energy balance
E(t) − E(0) = ∫Q·ẋ dt holds for the accumulated discrete work to the scheme's order; the
forced schemes reach their declared orders against the reference with the same force; a forced
ensemble is its members run one by one, bitwise; a forced run resumes bitwise."""

import math

import numpy as np
import pytest
from numba import njit

import routhlab as rl
from routhlab.integrators import forces, get_method, simulate, simulate_ensemble

HINGE = rl.models.hinged_pair(length=0.005, hinge_mass=0.1)
X0, XD0, ND0 = [1.0, 0.0, np.pi], [0.0, 0.3, -0.2], 1.0
T = 4.0


@njit
def wobble(t, x, v, out):
    """A smooth, state- and time-dependent torque pair on α and β (ml² = 2.5e-5: shape
    accelerations of order 0.1)."""
    out[0] = 0.0
    out[1] = 2e-6 * math.sin(3.0 * t)
    out[2] = -1e-6 * math.cos(2.0 * t) * (x[2] - math.pi) - 1e-7 * v[1]


def smooth_force():
    return forces.feedback(np.diag([0.0, 1e-6, 2e-6]), [0.0, 0.0, np.pi], damping=[0.0, 1e-7, 1e-7]) + \
        forces.compiled(wobble, 3)


_REF = {}


def reference():
    if "ref" not in _REF:
        _REF["ref"] = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=T / 400, method="reference",
                               force=smooth_force())
    return _REF["ref"]


FORCED_ORDER_PLAN = [  # step sizes in the asymptotic range (as tests/test_integrators.ORDER_PLAN)
    ("discrete_routh", [0.002, 0.001, 0.0005]),
    ("midpoint", [0.04, 0.02, 0.01]),
    ("trapezoid", [0.02, 0.01, 0.005]),         # at 0.04 its Newton iteration diverges on this model
    ("composition4", [0.005, 0.004, 0.0025]),   # at 0.008 pre-asymptotic (slope 3.8)
    ("gauss4", [0.05, 0.04, 0.025]),
    ("gauss6", [0.05, 0.04, 0.025]),
    ("unreduced_midpoint", [0.04, 0.02, 0.01]),
]


@pytest.mark.parametrize("method, dts", FORCED_ORDER_PLAN)
def test_forced_schemes_reach_their_declared_order(method, dts):
    ref = reference()
    zr = np.concatenate([ref.x[-1], ref.xdot[-1]])
    errs = []
    for dt in dts:
        tr = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=dt, method=method, force=smooth_force())
        assert tr.ok, tr.message
        errs.append(np.max(np.abs(np.concatenate([tr.x[-1], tr.xdot[-1]]) - zr)))
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - get_method(method).order) <= 0.15, (errs, slope)


def test_the_force_does_work_and_changes_the_motion():
    free = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=0.01, method="gauss8")
    tr = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=0.01, method="gauss8", force=smooth_force())
    assert np.abs(tr.x - free.x).max() > 1e-3          # a real torque, not a rounding effect
    assert np.abs(tr.work).max() > 1e-7 and np.all(free.work == 0.0)
    assert tr.force.shape == tr.x.shape and np.abs(tr.force[:, 1:]).max() > 1e-7 and np.all(tr.force[:, 0] == 0)


@pytest.mark.parametrize("method, order, dts", [("midpoint", 2, [0.04, 0.02, 0.01]), ("trapezoid", 2, [0.02, 0.01, 0.005]),
                                                ("gauss4", 4, [0.1, 0.05, 0.025]),
                                                ("discrete_routh", 1, [0.004, 0.002, 0.001])])
def test_energy_balance_holds_for_the_discrete_work(method, order, dts):
    """max_t |E(t) − E(0) − W(t)| falls like Δt^order (W: the run's accumulated discrete work)."""
    errs = []
    for dt in dts:
        tr = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=dt, method=method, force=smooth_force())
        assert tr.ok, tr.message
        errs.append(np.abs(tr.energy - tr.energy[0] - tr.work).max())
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert slope >= order - 0.15, (errs, slope)
    # the work is comparable to the shape's kinetic energy (~1e-6) and the balance closes far below
    # it (measured at the smallest step: 1.8e-3 of max|W| for midpoint, 3.2e-2 for discrete_routh)
    assert errs[-1] < 0.05 * np.abs(tr.work).max(), (errs, np.abs(tr.work).max())


def test_internal_torques_keep_the_momentum_exact():
    f = smooth_force()
    tu = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=0.01, method="unreduced_midpoint", force=f)
    p = tu.momentum[0]
    assert np.abs(tu.momentum - p).max() <= 4e-15 * abs(p)           # π_ν += Δt·0 exactly
    ref = reference()      # the full Euler–Lagrange equations with the same torque: p = ∂L/∂ν̇ conserved
    assert np.abs(ref.momentum - ref.momentum[0]).max() <= 1e-11 * abs(ref.momentum[0])
    tr = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=0.01, method="midpoint", force=f)
    assert np.abs(tr.momentum - tr.attrs["p"]).max() <= 4e-15 * abs(tr.attrs["p"])
    # p recomputed here from the saved (x, ẋ, ν̇) by Mechanics.momentum, not the trajectory's own field
    mech = rl.mechanics(HINGE)
    pm = np.array([mech.momentum(np.insert(x, 1, nu), np.insert(xd, 1, ndot))
                   for x, nu, xd, ndot in zip(tr.x, tr.nu, tr.xdot, tr.nu_dot)])
    assert np.abs(pm - tr.attrs["p"]).max() <= 1e-14 * abs(tr.attrs["p"])
    # the reduced and unreduced forced midpoint rules agree (Routh reduction of the same forced scheme)
    np.testing.assert_allclose(tu.x, tr.x, atol=1e-10)
    np.testing.assert_allclose(tu.work, tr.work, atol=1e-12)


@njit
def _nothing(t, x, v, out):
    for i in range(out.shape[0]):
        out[i] = 0.0


def test_open_loop_samples_held_and_linear():
    """A held torque pulse: only its window is felt (the run before it equals the free run
    bitwise), and a linear ramp sampled on the step grid equals the same ramp as a callable."""
    times = [0.0, 1.0, 1.5, 4.0]
    pulse = forces.piecewise(times, [[0, 0, 0], [0, 1e-6, -1e-6], [0, 0, 0], [0, 0, 0]])
    free = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=0.01, method="gauss6")
    tr = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=0.01, method="gauss6", force=pulse)
    before = tr.time <= 1.0
    np.testing.assert_array_equal(tr.x[before], free.x[before])
    assert np.abs(tr.x[-1] - free.x[-1]).max() > 1e-4
    on = (tr.time > 1.02) & (tr.time < 1.48)
    np.testing.assert_array_equal(tr.force[on, 1], 1e-6)

    ramp = forces.piecewise([0.0, T], [[0, 0, 0], [0, 4e-6, 0]], hold="linear")

    @njit
    def ramp_fn(t, x, v, out):
        out[0] = 0.0
        out[1] = 1e-6 * t
        out[2] = 0.0
    b = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=0.02, method="midpoint", force=forces.compiled(ramp_fn, 3))
    # through the same page (a zero callable keeps the samples off the straight-line step): bit for bit
    c = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=0.02, method="midpoint",
                 force=ramp + forces.compiled(_nothing, 3))
    np.testing.assert_array_equal(c.x, b.x)
    # the straight-line forced step: the same equations in other arithmetic (measured 5.1e-13 over 200
    # steps, as the unforced straight-line step against the page: 2.2e-13)
    a = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=0.02, method="midpoint", force=ramp)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=2e-12)


@pytest.mark.parametrize("method, dt", [("discrete_routh", 0.002), ("midpoint", 0.01), ("composition4", 0.01),
                                        ("gauss6", 0.05)])
def test_the_straight_line_forced_steps_solve_the_pages_equations(method, dt):
    """With N ≤ 4 an affine force (samples, linear feedback) runs in the generated straight-line step
    (mechanics/scalarstep.py: evaluated once per step, carried exactly through the Newton iterates;
    the Gauss page likewise evaluates it at the step's first pass only, kernels/gauss.gauss_forces);
    adding a compiled callable that returns zero makes the force be evaluated afresh at every
    iterate, by the generic page. Both solve the same discrete equations: the runs agree to
    rounding, the work too, and the energy balances close alike."""
    affine = forces.feedback(np.diag([0.0, 1e-6, 2e-6]), [0.0, 0.0, np.pi], damping=[0.0, 1e-7, 1e-7]) + \
        forces.piecewise([0.0, 1.0, T], [[0, 0, 0], [0, 2e-6, -1e-6], [0, -1e-6, 0]], hold="linear")
    page = affine + forces.compiled(_nothing, 3)
    a = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=dt, method=method, force=affine)
    b = simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=T, dt=dt, method=method, force=page)
    assert a.ok and b.ok
    # measured (x, ẋ): DR 3.3e-12, 2.6e-11 (2000 steps); midpoint 7.7e-13, 7.1e-12; composition4 1.1e-12,
    # 7.4e-12; gauss6 9.1e-14, 2.2e-12 — rounding: the unforced straight-line step and the page differ
    # alike (2.2e-13 in 200 steps)
    assert np.abs(a.x - b.x).max() < 1e-11 and np.abs(a.xdot - b.xdot).max() < 1e-10
    assert not np.array_equal(a.x, b.x)         # two codes: through the page both runs would be bitwise
    assert np.abs(a.work).max() > 1e-7                                  # the force is felt
    assert np.abs(a.work - b.work).max() < 1e-10 * np.abs(a.work).max()    # measured ≤ 6e-12 relative
    assert np.abs(a.energy - a.energy[0] - a.work).max() == pytest.approx(    # measured ≤ 1e-6 relative
        np.abs(b.energy - b.energy[0] - b.work).max(), rel=1e-5)


def test_forced_ensemble_is_its_members_bitwise():
    rng = np.random.default_rng(12)
    K = 5
    x0 = np.tile(X0, (K, 1))
    xd0 = np.column_stack([np.zeros(K), rng.normal(0, 0.05, K), rng.normal(0, 0.05, K)])
    grid = [0.0, 0.5, 1.0, 2.0]
    fs = [forces.feedback(np.diag([0.0, g, 2 * g]), [0.0, 0.0, np.pi]) +
          forces.piecewise(grid, rng.normal(0, 1e-6, (4, 3)) * [0, 1, 1]) for g in rng.uniform(1e-7, 1e-6, K - 1)]
    fs.append(None)
    for method in ("midpoint", "gauss6"):
        ens = simulate_ensemble(HINGE, x0, xd0, nu_dot0=ND0, t_end=2.0, dt=0.02, method=method, force=fs)
        assert list(ens.status) == ["ok"] * K
        for k in range(K):
            tr = simulate(HINGE, x0[k], xd0[k], nu_dot0=ND0, t_end=2.0, dt=0.02, method=method, force=fs[k])
            np.testing.assert_array_equal(ens.x[k], tr.x[-1])
            assert ens.work[k] == tr.work[-1]
    with pytest.raises(ValueError, match=r"expected 5 forces, one per member \(got 2\)"):
        simulate_ensemble(HINGE, x0, xd0, nu_dot0=ND0, t_end=2.0, dt=0.02, force=fs[:2])


def test_forced_run_resumes_bitwise_and_refuses_another_force(tmp_path):
    f = smooth_force()
    kw = dict(nu_dot0=ND0, dt=0.01, method="gauss8", force=f)
    full = simulate(HINGE, X0, XD0, t_end=4.0, **kw)
    out = tmp_path / "r.nc"
    simulate(HINGE, X0, XD0, t_end=2.0, out=out, **kw)
    resumed = simulate(HINGE, X0, XD0, t_end=4.0, out=out, resume=True, **kw)
    for name in ("x", "xdot", "nu", "energy", "work", "force"):
        np.testing.assert_array_equal(getattr(resumed, name), getattr(full, name))
    with pytest.raises(ValueError, match=r"was run with force=.*resume with the same force"):
        simulate(HINGE, X0, XD0, t_end=6.0, out=out, resume=True, **{**kw, "force": forces.damper(HINGE, {"beta": 1e-6})})


def test_force_arguments_are_checked():
    with pytest.raises(ValueError, match=r"simulate\(force=...\): the force acts on 2 coordinates, the model has 3"):
        simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=1.0, dt=0.1, force=forces.feedback(np.eye(2)))
    with pytest.raises(ValueError, match=r"simulate\(force=...\): expected a routhlab.integrators.forces.Force"):
        simulate(HINGE, X0, XD0, nu_dot0=ND0, t_end=1.0, dt=0.1, force=lambda t, x, v, out: None)
    with pytest.raises(ValueError, match=r"piecewise\(times=...\): times must be strictly increasing"):
        forces.piecewise([0.0, 0.0], [[0, 0, 0], [0, 0, 0]])
    with pytest.raises(ValueError, match=r"damper\(coefficients=\{'r': ...\}\): 'r' is not an attitude or shape"):
        forces.damper(HINGE, {"r": 0.1})
    with pytest.raises(ValueError, match=r"feedback\(damping=...\): expected an \(3, 3\) matrix or 3 diagonal"):
        forces.feedback(np.eye(3), damping=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"compiled\(function=.*\): expected a Numba @njit function"):
        forces.compiled(lambda t, x, v, out: None, 3)
    held = forces.piecewise([0.0, 1.0], np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"Force \+ Force: both have open-loop samples"):
        held + held
    # gains on disjoint coordinates combine (a singular summed gain), an inconsistent pair is refused
    both = forces.feedback(np.diag([0.0, 1.0, 0.0]), [0, 1, 0]) + forces.feedback(np.diag([0.0, 0.0, 2.0]), [0, 0, 3])
    np.testing.assert_allclose(both.gain @ both.reference, [0.0, 1.0, 6.0])
    with pytest.raises(ValueError, match=r"feedback references do not combine into one"):
        forces.feedback(np.diag([0.0, 1.0, 0.0]), [0, 1, 0]) + forces.feedback(np.diag([0.0, -1.0, 0.0]), [0, 0, 0])
    with pytest.raises(ValueError, match=r"members' sample grids differ in length \[2, 3\]"):
        simulate_ensemble(HINGE, np.tile(X0, (2, 1)), np.tile(XD0, (2, 1)), nu_dot0=ND0, t_end=0.1, dt=0.1,
                          force=[held, forces.piecewise([0.0, 1.0, 2.0], np.zeros((3, 3)))])


@pytest.mark.parametrize("variant", ["", "_forced"])
@pytest.mark.parametrize("method", ["midpoint", "trapezoid", "discrete_routh"])
def test_each_scheme_page_supplies_the_exact_jacobian_of_its_residual(method, variant):
    """A scheme page's Newton matrix (the full-Newton pages; the forced kernels with a feedback force,
    so that ∂Q/∂x and ∂Q/∂v enter) equals the central finite difference of its own residual."""
    mech = rl.mechanics(HINGE)
    k = mech.kernels
    x, xd = np.array([1.0, 0.2, np.pi - 0.3]), np.array([0.01, 0.3, -0.2])
    p = mech.momentum(np.insert(x, 1, 0), np.insert(xd, 1, 1.0))
    y = mech.reduce(p).canonical_momentum(x, xd)
    f = forces.feedback(np.diag([0.0, 1e-6, 2e-6]), [0.0, 0.0, np.pi], damping=[0.0, 1e-7, 1e-7])
    frc = f.data(1)
    prepare, residual, correct = (getattr(k, f"{method}{variant}_{part}") for part in ("prepare", "residual",
                                                                                       "correct"))
    co, ws, dt, t = get_method(method).coefficients, k.workspace(1), 0.04, 0.3
    v = xd + 0.01

    def G(v):
        w = v.copy()
        prepare(co, x, y, t, mech.P, p, dt, w, frc, 0, ws)
        residual(co, x, y, t, mech.P, p, dt, w, frc, 0, ws)
        return ws.big[0][:3].copy()
    eps = 1e-7
    fd = np.column_stack([(G(v + eps * e) - G(v - eps * e)) / (2 * eps) for e in np.eye(3)])
    G(v)
    correct(co, x, y, t, mech.P, p, dt, v.copy(), frc, 0, ws)
    assert np.abs(ws.mat[0] - fd).max() <= 1e-9 * np.abs(fd).max()     # measured 3.3e-11 … 3.8e-11


def test_gauss_full_newton_matrix_is_the_jacobian_of_the_stage_system():
    """The collocation page's second try (full Newton on the sN×sN stage system, kernels/gauss.py
    gauss_jacobian) uses the exact Jacobian of its residual: against central finite differences,
    at distinct stage velocities (so the per-stage terms differ), unforced and forced (a feedback
    force large enough that ∂Q/∂x, ∂Q/∂v show: the two matrices differ by 1e4× the tolerance)."""
    from routhlab.integrators.kernels.workspace import FULL
    mech = rl.mechanics(HINGE)
    k = mech.kernels
    x, xd = np.array([1.0, 0.2, np.pi - 0.3]), np.array([0.01, 0.3, -0.2])
    p = mech.momentum(np.insert(x, 1, 0), np.insert(xd, 1, 1.0))
    y = mech.reduce(p).canonical_momentum(x, xd)
    frc = forces.feedback(np.diag([0.0, 1e-3, 2e-3]), [0.0, 0.0, np.pi], damping=[0.0, 1e-3, 2e-3]).data(1)
    co, s = get_method("gauss8").coefficients, 4
    ws, dt, t, n = k.workspace(s), 0.3, 0.3, 3 * s
    v = np.concatenate([xd + 0.05 * np.array([1.0, -2.0, 0.5]) * i for i in range(s)])
    out = {}
    for variant in ("", "_forced"):
        prepare, residual, correct = (getattr(k, f"gauss{variant}_{part}") for part in ("prepare", "residual",
                                                                                         "correct"))

        def G(v):
            w = v.copy()
            ws.scal[FULL] = 0.0
            prepare(co, x, y, t, mech.P, p, dt, w, frc, 0, ws)
            residual(co, x, y, t, mech.P, p, dt, w, frc, 0, ws)
            return ws.big[0][:n].copy()
        eps = 1e-7
        fd = np.column_stack([(G(v + eps * e) - G(v - eps * e)) / (2 * eps) for e in np.eye(n)])
        G(v)
        ws.scal[FULL] = 1.0
        assert correct(co, x, y, t, mech.P, p, dt, v.copy(), frc, 0, ws)
        J = ws.jac[0].copy()
        # measured 8.5e-10 (the rounding of the difference quotient, ~1e-16/eps)
        assert np.abs(J - fd).max() <= 1e-8 * np.abs(fd).max(), variant
        # the simplified matrix (one stage's block on the diagonal) is not this Jacobian: measured 1.7e-2
        assert np.abs(np.kron(np.eye(s), J[:3, :3]) - J).max() > 1e-3 * np.abs(fd).max()
        out[variant] = (J, np.abs(fd).max())
    assert np.abs(out["_forced"][0] - out[""][0]).max() > 1e-4 * out[""][1]


@pytest.mark.parametrize("method", ["gauss8", "trapezoid"])
def test_forced_kernels_differ_from_the_unforced_only_by_the_force(method):
    """Each page is compiled twice, without and with its force hooks (kernels/forces.py: FORCED).
    With a zero force the forced kernels must give the unforced run bit for bit (the hooks add
    exact zeros; these pages have no straight-line fast path that would change the arithmetic),
    and both entry points exist."""
    mech = rl.mechanics(HINGE)
    m = get_method(method)
    assert m.entry(mech.kernels, "advance") is not m.entry(mech.kernels, "advance", forced=True)
    zero = forces.feedback(np.zeros((3, 3)))
    x0, xd0 = [1.0, 0.0, math.pi], [0.0, 0.01, -0.01]
    a = simulate(HINGE, x0, xd0, nu_dot0=1.0000375, t_end=2.0, dt=0.05, method=method)
    b = simulate(HINGE, x0, xd0, nu_dot0=1.0000375, t_end=2.0, dt=0.05, method=method, force=zero)
    assert a.ok and b.ok
    assert np.array_equal(a.x, b.x) and np.array_equal(a.nu, b.nu) and np.all(b.work == 0.0)
