"""Relative equilibria and their stability (issue 3): the paper's families against closed forms,
textbook systems derived by routhlab, gyroscopic stabilisation, continuation, bad input."""

import math

import numpy as np
import pytest
import sympy as sp

import routhlab as rl
from routhlab.equilibria import EquilibriumError, relative_equilibria
from routhlab.equilibria.continuation import continue_equilibria, write_csv
from routhlab.paper import family_closed_forms
from routhlab.report.propositions import paper_comparison

EPS = 0.005


@pytest.fixture(scope="module", params=["lagrangian", "paper"])
def at_radius(request):
    model = rl.models.hinged_pair(length=EPS, metric=request.param)
    return model, relative_equilibria(model, radius=1.0, samples=4)


def test_labels_found(at_radius):
    _, eqs = at_radius
    assert eqs.status == "ok"
    assert {e.family for e in eqs.isolated} == {"x1", "x2", "x3"}
    assert {f.label for f in eqs.families} == {"x4", "x5"}


@pytest.mark.parametrize("label, rate", [("x1", 0.9925466031), ("x2", 1.0000375009), ("x3", 1.0075471500)])
def test_nondimensional_rates_design_section_4(at_radius, label, rate):
    """Verified values (ε = 0.005, ρ = 1; an independent derivation, docs/audit.md): ν' at the isolated equilibria."""
    _, eqs = at_radius
    (e,) = eqs.by_family(label)
    assert e.orbital_rate == pytest.approx(rate, abs=1e-9)


@pytest.mark.parametrize("label, angles", [("x1", (0.0, 0.0)), ("x3", (math.pi, math.pi))])
def test_degenerate_roots_are_polished_to_rounding(at_radius, label, angles):
    """x₁ and x₃ are where the x₄ and x₅ families cross: K has a double zero there and plain Newton stops at
    ≈ 1e-7 (K's off-diagonals were 4.9e-10). Polished on their symmetry subspace they are exact: angles to
    1e-12, ν' to the verified values (DESIGN §4) to 1e-12, the family ends at them too, and K's α–β and r–α
    couplings (∝ sin α sin β, sin α) at rounding."""
    _, eqs = at_radius
    (e,) = eqs.by_family(label)
    np.testing.assert_allclose(np.cos(e.x[1:]), np.cos(angles), atol=1e-15)
    np.testing.assert_allclose(np.sin(e.x[1:]), 0.0, atol=1e-12)
    rate = {"x1": 0.9925466031, "x3": 1.0075471500}[label]
    w2, _ = family_closed_forms(label, 1.0, EPS, alpha=angles[0])
    assert e.orbital_rate == pytest.approx(math.sqrt(w2), rel=1e-13) and e.orbital_rate == pytest.approx(rate, abs=1e-10)
    K = np.asarray(e.hessian)
    assert np.abs(K - np.diag(np.diag(K))).max() <= 1e-15 * np.abs(K).max()
    for f in eqs.families:
        near = [x for x in f.ends if abs(np.cos(x[1]) - np.cos(angles[0])) < 1e-3]
        assert near and np.abs(np.sin(near[0][1:])).max() < 1e-12


def test_x4_rate_at_pi_over_6(at_radius):
    _, eqs = at_radius
    e = eqs.family("x4").at(alpha=math.pi / 6)
    assert e.x[1] == pytest.approx(math.pi / 6, abs=1e-12) and e.x[2] == pytest.approx(math.pi / 6, abs=1e-9)
    assert e.orbital_rate == pytest.approx(0.9935351719, abs=1e-9)


def test_closed_forms_of_every_family_at_radius(at_radius):
    """ω² (eqs. 59–63) and p² (eqs. 77–81) of every equilibrium found, and ∇V_p = 0."""
    model, eqs = at_radius
    mech = rl.mechanics(model)
    for e in eqs:
        w2, p2 = family_closed_forms(e.family, 1.0, EPS, alpha=e.x[1])
        assert e.orbital_rate**2 == pytest.approx(w2, rel=1e-11)
        assert e.momentum**2 == pytest.approx(p2, rel=1e-11)
        np.testing.assert_allclose(mech.reduce(e.momentum).amended_potential_gradient(e.x), 0.0, atol=1e-12)
    assert sum(1 for e in eqs if e.family == "x5") == 4


def test_closed_forms_at_fixed_momentum():
    model = rl.models.hinged_pair(length=EPS, metric="paper")
    p = 2.0
    eqs = relative_equilibria(model, momentum=p, samples=3)
    mech = rl.mechanics(model)
    labels = {e.family for e in eqs}
    assert labels == {"x1", "x2", "x3", "x4", "x5"}
    for e in eqs:
        assert e.momentum == p
        w2, p2 = family_closed_forms(e.family, e.x[0], EPS, alpha=e.x[1])
        assert p2 == pytest.approx(p**2, rel=1e-10)
        assert e.orbital_rate**2 == pytest.approx(w2, rel=1e-10)
        np.testing.assert_allclose(mech.reduce(p).amended_potential_gradient(e.x), 0.0, atol=1e-12)


def test_physical_x4_is_gyroscopically_stabilised(at_radius):
    """K indefinite (the paper's Prop. 1 says unstable) but the spectrum is ±iω twice, 0, 0."""
    model, eqs = at_radius
    e = eqs.family("x4").at(alpha=math.pi / 6)
    assert e.stability.morse_index == 1
    if model.parameters["metric"] == "lagrangian":
        assert e.verdict == "spectrally stable"
        spec = np.sort_complex(e.spectrum)
        w = e.orbital_rate
        np.testing.assert_allclose(np.sort(np.abs(spec.imag)), [0, 0, w, w, w, w], atol=1e-7)
        assert np.max(np.abs(spec.real)) < 1e-7
        assert "Proposition 1" in e.reason
    else:  # with the printed metric (49): a real pair ±0.502 (docs/audit.md, Prop. 1 row)
        assert e.verdict == "unstable"
        assert np.max(e.spectrum.real) == pytest.approx(_x4_real_pair_from_the_printed_closed_forms(), rel=1e-12)


def _x4_real_pair_from_the_printed_closed_forms():
    """The real pair of x₄ (α = β = π/6, r = 1, ε = 0.005) from the paper's closed forms alone: h from
    the printed reduced metric (66), B from the printed upper triangle of (68) made antisymmetric
    (docs/audit.md), K the exact SymPy Hessian of the amended potential (69) with p from its
    shape condition ∂V_p/∂α = 0 (the radial one then vanishes too, checked); the spectrum of
    h s² + pB s + K. Measured against routhlab's spectrum: 4e-14 apart (rel 8e-14)."""
    from test_paper_formulas import paper_66, paper_68
    r, a, b, P = sp.symbols("r a b p")
    l = sp.Rational(1, 200)
    f = 2 * (r**2 + l**2 + l * r * sp.cos(a) + l * r * sp.cos(b))
    Vp = (-1 / sp.sqrt(r**2 + l**2 + 2 * r * l * sp.cos(a)) - 1 / sp.sqrt(r**2 + l**2 + 2 * r * l * sp.cos(b))
          + P**2 / (2 * f))                                                  # (69), μ = m = 1
    at = {r: 1, a: sp.pi / 6, b: sp.pi / 6}
    (p2,) = [v for v in sp.solve(sp.diff(Vp, a).subs(at), P**2) if v.is_positive]
    pe = sp.sqrt(p2)
    assert abs(sp.N(sp.diff(Vp, r).subs(at).subs(P, pe), 30)) < 1e-25
    K = np.array(sp.N(sp.hessian(Vp, (r, a, b)).subs(at).subs(P, pe), 30).tolist(), dtype=float)
    h = paper_66(1.0, math.pi / 6, math.pi / 6, m=1.0, l=EPS)
    B = np.triu(paper_68(1.0, math.pi / 6, math.pi / 6, l=EPS), 1)
    B = B - B.T
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.linalg.solve(h, K), -float(pe) * np.linalg.solve(h, B)]])
    return float(np.max(np.linalg.eigvals(A).real))


def test_verdicts_of_isolated_equilibria(at_radius):
    model, eqs = at_radius
    v = {e.family: e.verdict for e in eqs.isolated}
    if model.parameters["metric"] == "paper":
        assert v == {"x1": "degenerate", "x2": "nonlinearly stable", "x3": "degenerate"}
        assert all(e.branch_point for e in eqs.isolated if e.family in ("x1", "x3"))
    else:
        assert v == {"x1": "singular chart", "x2": "singular chart", "x3": "singular chart"}
        (x2,) = eqs.by_family("x2")
        assert x2.metric_rank == 2 and "lock='hinge'" in x2.reason
        assert np.sum(~np.isfinite(x2.spectrum)) >= 1


def test_family_ends_at_branch_points(at_radius):
    """The x4 and x5 families run between x1 and x3, where they cross (docs/audit.md, the x1/x3 row)."""
    _, eqs = at_radius
    for label in ("x4", "x5"):
        f = eqs.family(label)
        ends = sorted(tuple(np.round(np.cos(x[1:]), 6)) for x in f.ends)
        assert ends == [(-1.0, -1.0), (1.0, 1.0)]
        # the traced family follows the closed form ω²(α) = μ/(r² + l² + 2rl cos α)^{3/2}
        w2 = np.array([family_closed_forms(label, 1.0, EPS, alpha=x[1])[0] for x in f.x])
        np.testing.assert_allclose(f.orbital_rates**2, w2, rtol=1e-11)
        a, b = f.x[:, 1], f.x[:, 2]
        np.testing.assert_allclose(np.cos(a) - np.cos(b), 0.0, atol=1e-10)


def test_locked_taut_pair_is_the_rigid_dumbbell():
    """Physical x2 locked at the hinge: a dumbbell stable with pitch libration ≈ √3 ω."""
    model = rl.models.hinged_pair(length=EPS)
    eqs = relative_equilibria(model, radius=1.0, lock="hinge", samples=1)
    (x2,) = eqs.by_family("x2")
    assert x2.verdict == "singular chart" and x2.locked is not None
    lk = x2.locked
    assert lk.verdict == "nonlinearly stable"
    freqs = np.sort(np.abs(lk.spectrum.imag)) / lk.orbital_rate
    # the limit ε → 0 is (1, √3); at ε = 0.005 they differ by −6ε² and +1.7ε² (measured −1.50e-4, 4.2e-5) ...
    np.testing.assert_allclose(freqs, [1, 1, math.sqrt(3), math.sqrt(3)], rtol=2e-4)
    # ... and equal, to rounding, the rigid dumbbell's reduced linearisation derived by hand (below)
    np.testing.assert_allclose(freqs, np.repeat(_radial_dumbbell_frequencies(EPS), 2), rtol=1e-11)
    # the same as the dumbbell builder (masses l apart on each side of the hinge)
    db = relative_equilibria(rl.models.dumbbell(length=2 * EPS, masses=1.0), radius=1.0)
    radial = [e for e in db if abs(math.sin(e.x[1])) < 1e-9]
    assert radial and radial[0].verdict == "nonlinearly stable"
    np.testing.assert_allclose(np.sort(np.abs(radial[0].spectrum.imag)), np.sort(np.abs(lk.spectrum.imag)),
                               rtol=1e-9)


def _radial_dumbbell_frequencies(l):
    """(κ, ω_pitch)/ν' of two unit masses at r ± l (μ = 1, r = 1) derived by hand: with θ the pitch from
    the radial, g_νν = I = 2(r² + l²), g_θν = g_θθ = 2l², g_rν = g_rθ = 0; so h = diag(2, 2l² − (2l²)²/I),
    A = (0, 2l²/I), B_rθ = ∂A_θ/∂r, K = ∇²V_p with V_p = −Σ 1/|yᵢ| + p²/2I (SymPy, exact), p from
    ∂V_p/∂r = 0; the spectrum of h s² + pB s + K. (B couples the two: without it κ would be 0.999875.)"""
    r, th, P = sp.symbols("r theta p", positive=True)
    l = sp.nsimplify(l)
    I = 2 * (r**2 + l**2)
    Vp = -1 / sp.sqrt(r**2 + l**2 + 2 * r * l * sp.cos(th)) - 1 / sp.sqrt(r**2 + l**2 - 2 * r * l * sp.cos(th)) + P**2 / (2 * I)
    at = {r: 1, th: 0}
    pe = sp.sqrt(sp.solve(sp.diff(Vp, r).subs(at), P**2)[0])
    h = np.diag([2.0, float((2 * l**2 - 4 * l**4 / I).subs(at))])
    b = float(sp.diff(2 * l**2 / I, r).subs(at))
    K = np.array(sp.N(sp.hessian(Vp, (r, th)).subs({**at, P: pe}), 30).tolist(), dtype=float)
    B = np.array([[0.0, b], [-b, 0.0]])
    M = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(h, K), -float(pe) * np.linalg.solve(h, B)]])
    return np.sort(np.abs(np.linalg.eigvals(M).imag))[::2] / float(pe / I.subs(at))


def test_rigid_dumbbell_classic():
    """Radial: stable, pitch libration √3ω (small l/r); along-track: unstable (rate √3ω)."""
    eqs = relative_equilibria(rl.models.dumbbell(length=1e-3, masses=(1.0, 2.0)), radius=1.0)
    radial = [e for e in eqs if abs(math.sin(e.x[1])) < 1e-9]
    # with unequal masses the along-track equilibrium is tilted by O(l/r) (the centre of mass
    # is not the centre of gravity)
    along = [e for e in eqs if abs(math.cos(e.x[1])) < 1e-3]
    assert len(radial) == 2 and len(along) == 1
    assert all(e.verdict == "nonlinearly stable" for e in radial)
    assert along[0].verdict == "unstable"
    # the small-l/r limit: deviations from √3ω (pitch) and ω (radial) vanish linearly in l
    devs = []
    for l in (1e-2, 1e-3, 1e-4):
        eqs = relative_equilibria(rl.models.dumbbell(length=l, masses=(1.0, 2.0)), radius=1.0)
        rad = [e for e in eqs if abs(math.sin(e.x[1])) < 1e-9][0]
        alo = [e for e in eqs if abs(math.cos(e.x[1])) < 1e-2][0]
        w = rad.orbital_rate
        f = np.sort(np.abs(rad.spectrum.imag))
        devs.append((abs(f[-1] / w - math.sqrt(3)), abs(f[0] / w - 1), abs(np.max(alo.spectrum.real) / w - math.sqrt(3))))
    devs = np.array(devs)
    assert np.all(devs[-1] < 1e-4)
    assert np.all(devs[1] < devs[0] / 5) and np.all(devs[2] < devs[1] / 5)


def test_kepler_epicyclic_frequency():
    eqs = relative_equilibria(rl.models.point_mass(mass=2.0, mu=3.0), radius=1.5)
    (e,) = eqs
    w = math.sqrt(3.0 / 1.5**3)
    assert e.orbital_rate == pytest.approx(w, rel=1e-13)
    np.testing.assert_allclose(np.sort(e.spectrum.imag), [-w, w], rtol=1e-10)
    assert e.verdict == "nonlinearly stable"


def test_continuation_in_length_keeps_closed_form():
    branches = continue_equilibria(rl.models.hinged_pair(length=EPS, metric="paper"), "length", EPS, 0.05,
                                   radius=1.0, steps=40, equilibrium="x2")
    (b,) = branches
    assert b.status == "ok" and b.values[-1] == pytest.approx(0.05, rel=1e-10)
    for pt in b.points:
        w2, _ = family_closed_forms("x2", 1.0, pt.value)
        assert pt.orbital_rate**2 == pytest.approx(w2, rel=1e-9)
        assert pt.verdict == "nonlinearly stable"


def spring_dumbbell(k, l=0.01):
    """A dumbbell (centre-of-mass base point) with an attitude spring holding it along-track:
    V_s = ½k(α − π/2)². Along-track, gravity gradient gives K_αα = k − 3ω²I (I = m₁m₂l²/(m₁+m₂)):
    unstable for k < 3μI/R³, stable above — a verdict change at R* = (3μI/k)^{1/3}."""
    from routhlab.model import Angle, PointMass, Segment, TorsionSpring

    pts = (PointMass(1.0, (Segment(l / 2, Angle({"alpha": 1.0})),)),
           PointMass(1.0, (Segment(l / 2, Angle({"alpha": 1.0}, math.pi)),)))
    return rl.Model("spring_dumbbell", ("r", "alpha"), pts, 1.0,
                    springs=(TorsionSpring(k, Angle({"alpha": 1.0}), math.pi / 2),))


def test_continuation_reports_verdict_change():
    I = 0.5 * 0.01**2
    k = 3 * I  # R* = 1
    m = spring_dumbbell(k)
    branches = continue_equilibria(m, "radius", 0.8, 1.25, steps=40)
    along = [b for b in branches if b.points and abs(math.cos(b.points[0].x[1])) < 1e-9]
    assert along, [b.points[0].x for b in branches if b.points]
    (b,) = along[:1]
    assert b.status == "ok" and b.points[0].verdict == "unstable" and b.points[-1].verdict == "nonlinearly stable"
    changes = [ev for ev in b.events if ev["kind"] == "verdict change"]
    assert len(changes) == 1
    assert changes[0]["from"] == "unstable" and changes[0]["to"] in ("nonlinearly stable", "stable modulo family",
                                                                       "degenerate")
    assert changes[0]["value"] == pytest.approx(1.0, rel=1e-3)
    # the stability change is a pitchfork: a branch point on the along-track branch, and the two
    # tilted branches fold back onto it at R* (both located to within one continuation step)
    step = (1.25 - 0.8) / 40
    bps = [ev for ev in b.events if ev["kind"] == "branch point"]
    assert len(bps) == 1 and abs(bps[0]["value"] - 1.0) < 1.5 * step
    tilted = [br for br in branches if br is not b and br.points]
    assert len(tilted) == 2
    for br in tilted:
        folds = [ev for ev in br.events if ev["kind"] == "fold"]
        assert len(folds) == 1 and abs(folds[0]["value"] - 1.0) < 1.5 * step
    import csv
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "c.csv"
        write_csv(branches, f, m.coordinates)
        rows = list(csv.reader(f.open()))
    assert rows[0][:2] == ["equilibrium", "radius"]
    assert len(rows) == 1 + sum(len(b.points) for b in branches)
    assert float(rows[1][1]) == pytest.approx(0.8)


def test_paper_comparison_table():
    rows = {r["equilibrium"]: r for r in paper_comparison()}
    assert rows["x2"]["paper"]["agreement"] == "agree"
    assert rows["x4"]["paper"]["agreement"] == "agree (other reason)"
    assert rows["x4"]["lagrangian"]["agreement"] == "disagree"
    assert rows["x4"]["lagrangian"]["verdict"] == "spectrally stable"
    assert rows["x2"]["lagrangian"]["agreement"] == "undefined"
    assert rows["x2"]["lagrangian"]["locked"]["verdict"] == "nonlinearly stable"
    assert rows["x1"]["paper"]["verdict"] == "degenerate"


def test_bad_input():
    m = rl.models.hinged_pair(length=0.1)
    with pytest.raises(EquilibriumError, match=r"relative_equilibria\(radius=0.05\): no circular orbit exists"):
        relative_equilibria(m, radius=0.05)
    with pytest.raises(EquilibriumError, match=r"relative_equilibria\(momentum=0.01\): the momentum is too small"):
        relative_equilibria(m, momentum=0.01)
    with pytest.raises(ValueError, match="exactly one of radius=R or momentum=p"):
        relative_equilibria(m)
    with pytest.raises(ValueError, match=r"continue_equilibria\(parameter='lenght'\): unknown parameter"):
        continue_equilibria(m, "lenght", 0.1, 0.2, radius=1.0)
    with pytest.raises(rl.ModelError, match=r"lock='gamma'"):
        relative_equilibria(m, radius=1.0, lock="gamma")


def test_failed_root_finding_is_reported_not_silent():
    eqs = relative_equilibria(rl.models.hinged_pair(length=0.1), radius=1.0, max_iterations=1)   # one Newton step from each start: none converges
    assert len(eqs) == 0 and eqs.status == "none found"
    assert "no relative equilibrium found" in eqs.message and eqs.failed_starts > 0


def test_continuation_in_mass_ratio():
    """Unequal tip masses (parameter mass[1]): x2 = (0, π) and x2b = (π, 0) are distinct
    equilibria; ω² of x2 follows from (54): (m₁ + m₂) r ω² = μm₁/(r+l)² ... at α=0, β=π."""
    m = rl.models.hinged_pair(length=0.01, metric="paper")
    (b,) = continue_equilibria(m, "mass[1]", 1.0, 2.0, radius=1.0, steps=20, equilibrium="x2")
    assert b.status == "ok" and b.values[-1] == pytest.approx(2.0)
    r, l = 1.0, 0.01
    for pt in b.points:
        m1, m2 = 1.0, pt.value
        # radial balance at α = 0, β = π: ω² (m₁(r+l) + m₂(r−l)) = μm₁/(r+l)² + μm₂/(r−l)²
        w2 = (m1 / (r + l) ** 2 + m2 / (r - l) ** 2) / (m1 * (r + l) + m2 * (r - l))
        assert pt.orbital_rate**2 == pytest.approx(w2, rel=1e-10)


def test_fold_at_the_minimum_momentum_of_x2():
    """At fixed momentum, x2 exists only above p_min = min_r of eq. (78): continuation in p
    going down meets a fold there and returns along the inner branch."""
    from scipy.optimize import minimize_scalar

    l = 0.1
    p2 = lambda r: 4 * (r**2 + l**2) ** 3 / (r * (r**2 - l**2) ** 2)  # noqa: E731  eq. (78), μ = m = 1
    rmin = minimize_scalar(p2, bounds=(1.5 * l, 1.0), method="bounded", options={"xatol": 1e-12}).x
    pmin = math.sqrt(p2(rmin))
    m = rl.models.hinged_pair(length=l, metric="paper")
    (b,) = continue_equilibria(m, "momentum", 2.0, 0.3, steps=60, equilibrium="x2")
    folds = [ev for ev in b.events if ev["kind"] == "fold"]
    assert len(folds) == 1
    assert abs(folds[0]["value"] - pmin) < 1.5 * (2.0 - 0.3) / 60
    assert min(b.values) >= pmin - 1e-9  # never below the minimum momentum
    for pt in b.points:
        assert pt.momentum**2 == pytest.approx(p2(pt.x[0]), rel=1e-9)


def test_paper_labels_follow_the_chart_not_the_model_name():
    """x1…x5 name the equilibria of any model in the paper's chart (r, α, β) — a hinged pair under
    another name keeps them — and never a model that only carries the name."""
    import dataclasses
    renamed = dataclasses.replace(rl.models.hinged_pair(length=EPS, hinge_mass=0.1), name="my_pair")
    assert {e.family for e in relative_equilibria(renamed, radius=1.0)} >= {"x1", "x2", "x3"}
    impostor = dataclasses.replace(rl.models.dumbbell(length=EPS), name="hinged_pair")
    assert all(e.family[0] in "EF" for e in relative_equilibria(impostor, radius=1.0))


def test_paper_labels_survive_a_momentum_wheel():
    """A wheel on link 1 adds a flat coordinate (its angle): equilibria become families along it,
    and still carry the paper's names."""
    pw = rl.models.hinged_pair(length=EPS, metric="paper", wheel=1e-6)
    assert {"x1", "x2", "x3", "x4", "x5"} <= {e.family for e in relative_equilibria(pw, radius=1.0)}


class _PitchforkSystem:
    """∇V for V = ((a₁ − a₂)² − δ²)² + (a₁ + a₂)² (symmetric under a ↦ −a): roots ±(δ/2, −δ/2), regular, and
    (0, 0), regular too — none of them a crossing. A reviewer's counterexample to polishing without a check."""
    angle_index = np.array([0, 1])
    delta = 5e-5

    def scaled(self, u):
        d, s = u[0] - u[1], u[0] + u[1]
        g = 4 * d * (d * d - self.delta**2)
        F = np.array([g + 2 * s, -g + 2 * s])
        h = 12 * d * d - 4 * self.delta**2
        J = np.array([[h + 2, -h + 2], [-h + 2, h + 2]])
        return F, J

    def col_scale(self, u):
        return np.ones(2)


def test_polish_leaves_a_regular_root_near_a_symmetry_subspace_alone():
    """The asymmetric root (δ/2, −δ/2) is within 1e-4 of the fixed point of a ↦ −a; projecting there lands on the
    other root (0, 0). polish must keep the root it was given (neither is a crossing)."""
    from routhlab.equilibria.solve import Symmetry, polish

    sysm = _PitchforkSystem()
    u = np.array([sysm.delta / 2, -sysm.delta / 2])
    assert np.abs(sysm.scaled(u)[0]).max() < 1e-12
    out = polish(sysm, u, [Symmetry(np.eye(2), 1), Symmetry(-np.eye(2), 1)], min_null=2)
    assert np.array_equal(out, u)
    # with min_null=0 the check is off and the projection does land on the other root: the check is what holds
    wrong = polish(sysm, u, [Symmetry(-np.eye(2), 1)], min_null=0)
    assert np.abs(wrong).max() < 1e-12


def test_spectrum_next_to_a_singular_chart_is_undetermined_not_invented():
    """Within 1e-6 of the straight tangential x₄ (α = π/2, links collinear) the metric is singular to its
    tolerance but not to rounding, and K's block on the kernel is at rounding: no digit of the pencil's eigenvalues
    is determined there. They are reported as undetermined; before, the reviewer measured −3.8e7, ±8.1e-4 (real),
    ±0.109 (real) and ±6.35i at α − π/2 = −1e-6, 9.8e-7, −1e-7 and 1e-8."""
    f = relative_equilibria(rl.models.hinged_pair(length=EPS), radius=1.0, samples=1).family("x4")
    for dA in (-1e-6, 9.8e-7, -1e-7, 1e-8):
        e = f.at(alpha=math.pi / 2 + dA)
        assert e.verdict == "singular chart"
        assert np.all(np.isnan(e.spectrum.real)), (dA, e.spectrum)
        assert "6 undetermined" in e.reason


def test_far_orbits_find_the_equilibria_and_no_rounding_noise():
    """The session-11 tally: at radius 1e23 `equilibria` listed 21 'equilibria' of round-off. The attitude
    and shape rows are differences of gravity terms of which only a fraction extent/R survives; a residual
    below its floor did not mean a root (before this fix: 7 classes for the dumbbell at R = 2e5, 13 for the
    hinge-mass pair at 5e5, x2 at α = 2e-7 at 1e5). Now a root also needs a small Newton correction, and
    beyond extent/R = 1e-8 the solver refuses (measured: noise from extent/R = 5e-10)."""
    d = rl.relative_equilibria(rl.models.dumbbell(length=0.005), radius=2e5)
    # closed form: the radial (0, π) and along-track (π/2) dumbbell, nothing else
    assert sorted(e.family for e in d) == ["E1", "E2", "E3"]
    # located to ≈ 1e-16·R/extent: the along-track one measured 3.3e-9 off π/2
    assert np.allclose(sorted(abs(e.x[1]) for e in d), [0, np.pi / 2, np.pi], atol=1e-8, rtol=0)
    pair = rl.models.hinged_pair(length=0.005, hinge_mass=0.1)
    h = rl.relative_equilibria(pair, radius=5e5)
    assert sorted(e.family for e in h if e.family.startswith("x")) == ["x1", "x2", "x3", "x4", "x5"] and len(h) == 7
    x2 = next(e for e in rl.relative_equilibria(pair, radius=1e5) if e.family == "x2")
    assert abs(x2.x[1]) < 1e-12 and abs(abs(x2.x[2]) - np.pi) < 1e-12      # exact by the reflection symmetry
    with pytest.raises(rl.EquilibriumError, match=r"2e\+08 times the model's extent .* beyond 1e\+08 the tidal "
                                                  r"torques .* would be noise"):
        rl.relative_equilibria(pair, radius=1e6)
    with pytest.raises(rl.EquilibriumError, match=r"beyond 1e\+08 the tidal torques"):
        rl.relative_equilibria(pair, momentum=1e23)
    assert len(rl.relative_equilibria(rl.models.point_mass(), radius=1e30)) == 1     # no angles: nothing to resolve
