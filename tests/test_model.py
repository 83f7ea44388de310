"""The model layer: builders, validation errors, TOML files, the nondimensional form (§6.4)."""

import math
from pathlib import Path

import numpy as np
import pytest

import routhlab as rl
from routhlab.model import Angle, ModelError, ModelFileError, PointMass, RigidBody, Segment, TorsionSpring

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("call, message", [
    (lambda: rl.models.hinged_pair(length=-0.1), r"hinged_pair\(length=-0.1\): length must be > 0 \(got -0.1\)"),
    (lambda: rl.models.hinged_pair(mass=0), r"hinged_pair\(mass=0\): mass must be > 0 \(got 0\)"),
    (lambda: rl.models.hinged_pair(mu=-1), r"hinged_pair\(mu=-1\): mu must be > 0"),
    (lambda: rl.models.hinged_pair(metric="physical"),
     r"hinged_pair\(metric='physical'\): metric must be 'lagrangian' or 'paper' \(got 'physical'\)"),
    (lambda: rl.models.hinged_pair(hinge_stiffness=-2.0), r"hinge_stiffness must be >= 0 \(got -2.0\)"),
    (lambda: rl.models.hinged_pair(hinge_mass=-0.1), r"hinge_mass must be >= 0"),
    (lambda: rl.models.hinged_pair(length=(1.0, 2.0, 3.0)), r"length must be a number or a pair"),
    (lambda: rl.models.hinged_pair(length=float("nan")), r"length must be finite"),
    (lambda: rl.models.hinged_pair(mass="heavy"), r"mass must be a real number \(got str 'heavy'\)"),
    (lambda: rl.models.dumbbell(masses=(1.0, -1.0)), r"dumbbell\(masses=-1.0\): masses must be > 0"),
    (lambda: rl.models.chain(masses=[1, 1], lengths=[0.1, 0.1, 0.1]), r"lengths needs 2 values, one per link \(got 3\)"),
    (lambda: rl.models.chain(masses=[1, 1], stiffness=-1.0), r"stiffness must be >= 0"),
    (lambda: rl.models.chain(masses=[0, 0]), r"the chain has no mass at all"),
    (lambda: rl.models.point_mass(mass=0.0), r"point_mass\(mass=0.0\): mass must be > 0"),
    (lambda: PointMass(0.0), r"PointMass\(mass\) must be > 0 \(got 0.0\)"),
    (lambda: RigidBody(-1.0, Angle({"alpha": 1})), r"RigidBody\(inertia\) must be > 0 \(got -1.0\)"),
    (lambda: Segment(0.0, Angle()), r"Segment\(length\) must be > 0"),
    (lambda: TorsionSpring(-1.0, Angle()), r"TorsionSpring\(stiffness\) must be >= 0"),
    (lambda: rl.Model("m", ("r", "alpha"), (PointMass(1.0, (Segment(1.0, Angle({"beta": 1})),)),)),
     r"angle uses coordinate 'beta', which is not one of the model's angular coordinates"),
    (lambda: rl.Model("m", ("alpha",), (PointMass(1.0),)), r"Model\(coordinates\) must start with 'r'"),
    (lambda: rl.Model("m", ("r",), (PointMass(1.0),), mu=0.0), r"Model\(mu\) must be > 0 \(got 0.0\)"),
    (lambda: rl.Model("m", ("r",), ()), r"Model\(masses\) must hold at least one PointMass"),
])
def test_validation_errors(call, message):
    with pytest.raises(ModelError, match=message):
        call()


def test_models_are_immutable_and_hash_by_content():
    a = rl.models.hinged_pair(length=0.005)
    b = rl.models.hinged_pair(length=0.005)
    c = rl.models.hinged_pair(length=0.005, metric="paper")
    assert a.key == b.key != c.key
    with pytest.raises(AttributeError, match="cannot assign to field 'mu'"):
        a.mu = 2.0
    assert a.q_names == ("r", "nu", "alpha", "beta")


def test_toml_builder_file_equals_builder():
    m = rl.load_model(EXAMPLES / "hinged_pair_paper.toml")
    assert m.key == rl.models.hinged_pair(length=0.005, mass=1.0, mu=1.0, metric="paper").key


def test_toml_explicit_file_equals_chain_builder(rng):
    m = rl.load_model(EXAMPLES / "three_link_chain.toml")
    ref = rl.models.chain(masses=[1.0, 0.7, 1.4], lengths=[0.05, 0.08, 0.04], base_mass=0.3,
                          stiffness=[0.02, 0.05], rest_angles=[0.1, -0.2])
    a, b = rl.mechanics(m), rl.mechanics(ref)
    for _ in range(3):
        q = np.concatenate([[rng.uniform(0.8, 1.4), 0.3], rng.uniform(-3, 3, 3)])
        np.testing.assert_allclose(a.inertia(q), b.inertia(q), rtol=1e-14, atol=1e-16)
        assert a.potential(q) == pytest.approx(b.potential(q), rel=1e-14)


@pytest.mark.parametrize("text, message", [
    ("name = 'x'\nmu = 1.0\ncoordinates = ['r']\nmasss = []\n", r"unknown key model.masss"),
    ("mu = 'one'\ncoordinates = ['r']\n[[masses]]\nmass = 1.0\n", r"model.mu must be a number \(got 'one'\)"),
    ("coordinates = ['r']\n[[masses]]\nmas = 1.0\n", r"unknown key masses\[0\].mas; expected one of \['mass', 'name', 'path', 'shape'\]"),
    ("coordinates = ['r']\n[[masses]]\nname = 'a'\n", r"masses\[0\] is missing the required key 'mass'"),
    ("coordinates = ['r']\n[[masses]]\nmass = -1.0\n", r"PointMass\(mass\) must be > 0"),
    ("coordinates = ['r', 'alpha']\n[[masses]]\nmass = 1.0\npath = [{length = 0.1, angle = {alpha = 'x'}}]\n",
     r"masses\[0\].path\[0\].angle.alpha must be a number"),
    ("[builder]\nname = 'hinged_pair'\nlenght = 0.1\n", r"unknown key builder.lenght for hinged_pair"),
    ("[builder]\nname = 'rocket'\n", r"builder.name must be one of"),
    ("[builder]\nname = 'hinged_pair'\nmetric = 'foo'\n", r"metric must be 'lagrangian' or 'paper'"),
    ("coordinates = ['r'\n", r"not valid TOML"),
    ("masses = []\n", r"missing the required key 'coordinates'"),
])
def test_toml_errors_name_file_and_key(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ModelFileError, match=message) as err:
        rl.load_model(f)
    assert str(f) in str(err.value)


def test_missing_model_file(tmp_path):
    with pytest.raises(ModelFileError, match=r"load_model\(path=.*nope.toml'\): no such file"):
        rl.load_model(tmp_path / "nope.toml")


def test_nondimensional_form_of_section_6_4(rng):
    """Scaling by R: ρ = r/R, ε = l/R, τ = ω̄t with ω̄ = √(μ/R³); energy in mR²ω̄² (eq. 82)."""
    R, m, mu, l = 7000.0, 250.0, 3.986e5, 35.0
    phys = rl.models.hinged_pair(length=l, mass=m, mu=mu, metric="paper")
    scaled = phys.scaled(R)
    eps = l / R
    ref = rl.models.hinged_pair(length=eps, mass=1.0, mu=1.0, metric="paper")
    w = math.sqrt(mu / R**3)
    a, s, rr = rl.mechanics(phys), rl.mechanics(scaled), rl.mechanics(ref)
    for _ in range(3):
        rho, al, be = rng.uniform(0.9, 1.1), rng.uniform(-3, 3), rng.uniform(-3, 3)
        qbar = np.array([rho, 0.2, al, be])
        qbar_d = np.array([rng.normal(0, 0.01), 1.0, 0.01, -0.01])  # d/dτ
        q = qbar * np.array([R, 1, 1, 1])
        qd = qbar_d * w * np.array([R, 1, 1, 1])
        assert s.energy(qbar, qbar_d) == pytest.approx(a.energy(q, qd) / (m * R**2 * w**2), rel=1e-11)
        assert s.momentum(qbar, qbar_d) == pytest.approx(a.momentum(q, qd) / (m * R**2 * w), rel=1e-11)
        assert rr.energy(qbar, qbar_d) == pytest.approx(s.energy(qbar, qbar_d), rel=1e-13)
        # p̄ as printed in §6.4
        rd, nd, ad, bd = qbar_d
        pbar = (2 * rho**2 * nd + eps**2 * (2 * nd - ad + bd) + rho * eps * (2 * nd - ad) * np.cos(al)
                + eps * rd * np.sin(al) + rho * eps * (2 * nd + bd) * np.cos(be) - eps * rd * np.sin(be))
        assert s.momentum(qbar, qbar_d) == pytest.approx(pbar, rel=1e-12)


def test_expression_positions_escape_hatch(rng):
    """Positions given as SymPy expressions reproduce the builder's hinged pair."""
    import sympy as sp

    l = 0.05
    a, b = sp.symbols("alpha beta")
    m = rl.Model("custom_pair", ("r", "alpha", "beta"),
                 (PointMass(1.0, expression=(l * sp.cos(a), -l * sp.sin(a))),
                  PointMass(1.0, expression=(l * sp.cos(b), l * sp.sin(b)))))
    ref = rl.mechanics(rl.models.hinged_pair(length=l))
    mech = rl.mechanics(m)
    for _ in range(3):
        q = np.array([rng.uniform(0.8, 1.2), 0.0, rng.uniform(-3, 3), rng.uniform(-3, 3)])
        qd = rng.normal(size=4)
        np.testing.assert_allclose(mech.inertia(q), ref.inertia(q), rtol=1e-13, atol=1e-16)
        assert mech.potential(q) == pytest.approx(ref.potential(q), rel=1e-14)
        np.testing.assert_allclose(mech.accelerations(q, qd), ref.accelerations(q, qd), rtol=1e-10)


def test_locked_keeps_expression_positions_and_the_motors_of_moving_joints(rng):
    """Model.locked substitutes the eliminated coordinate into expression positions (they were dropped:
    the masses then sat at the base point) and keeps the actuators of the joints that still move."""
    import sympy as sp

    l = 0.05
    a, b = sp.symbols("alpha beta")
    custom = rl.Model("custom_pair", ("r", "alpha", "beta"),
                      (PointMass(1.0, expression=(l * sp.cos(a), -l * sp.sin(a))),
                       PointMass(1.0, expression=(l * sp.cos(b), l * sp.sin(b)))))
    bent = 2.0
    mine = rl.mechanics(custom.locked("alpha+beta", bent))
    ref = rl.mechanics(rl.models.hinged_pair(length=l).locked("alpha+beta", bent))
    assert custom.locked("alpha+beta", bent).coordinates == ("r", "alpha")
    for _ in range(3):
        q = np.array([rng.uniform(0.8, 1.2), 0.0, rng.uniform(-3, 3)])
        np.testing.assert_allclose(mine.inertia(q), ref.inertia(q), rtol=1e-13, atol=1e-16)
        assert mine.potential(q) == pytest.approx(ref.potential(q), rel=1e-14)
    chain = rl.models.chain(masses=[1.0, 1.0, 1.0], lengths=0.01, actuators={"hinge1": 0.1, "hinge2": 0.2})
    assert dict(chain.locked("hinge1", 0.0).actuators) == {"hinge2": 0.2}
    assert dict(chain.locked("hinge2", 0.0).actuators) == {"hinge1": 0.1}
    x = [1.0, 0.3, 0.2, -0.7]
    assert chain.lock_value("hinge2", x) == -0.7 and chain.lock_value("alpha+s1", x) == pytest.approx(0.5, abs=1e-15)


def test_builder_of_recognises_only_models_its_builder_rebuilds(tmp_path):
    """Continuation and sweeps vary builder keywords; a model that merely borrows a builder's name
    (written by hand, or edited) must not be rebuilt by that builder — it would silently become
    another model."""
    import dataclasses

    from routhlab.model.builders import builder_of, rebuild
    m = rl.models.hinged_pair(length=0.01, hinge_mass=0.1)
    assert builder_of(m) is rl.models.hinged_pair
    m2 = rebuild(m, "hinge_mass", 0.2)
    assert m2.parameters["hinge_mass"] == 0.2 and m2.key != m.key
    assert list(rebuild(m, "mass[1]", 2.0).parameters["mass"]) == [1.0, 2.0]
    impostor = dataclasses.replace(rl.models.dumbbell(length=0.01), name="hinged_pair")
    assert builder_of(impostor) is None
    with pytest.raises(ModelError, match=r"'hinged_pair' was not made by a builder.*cannot be varied"):
        rebuild(impostor, "length", 0.02)
    from routhlab.analysis import Param, SweepError, sweep
    with pytest.raises(SweepError, match="not made by a builder"):
        sweep(impostor, [Param("length", (0.01, 0.02))], out=tmp_path / "a.nc")


def test_examples_ship_inside_the_package():
    """rl.examples.path finds the example files in the installed package (the checkout's examples/ is a link
    to them), and they load."""
    import routhlab as rl
    assert rl.examples.names() == ["hinged_pair_paper.toml", "three_link_chain.toml", "tour.ipynb"]
    p = rl.examples.path("three_link_chain.toml")
    assert p.is_file() and p.resolve() == (Path(__file__).resolve().parents[1] / "examples" / p.name).resolve()
    assert rl.load_model(p).name == "three_link_chain"
    with pytest.raises(FileNotFoundError, match=r"no such example; the examples are \['hinged_pair_paper.toml'"):
        rl.examples.path("rocket.toml")
