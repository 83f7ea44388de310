"""Builders for the standard models: the paper's hinged pair, a dumbbell, serial chains, Kepler."""

from __future__ import annotations

import inspect
import math
from typing import Mapping, Sequence

from .core import Angle, Lamina, Model, ModelError, PointMass, Polygon, RigidBody, Rod, Segment, TorsionSpring

__all__ = ["hinged_pair", "dumbbell", "chain", "point_mass", "rigid_body", "BUILDERS", "with_keyword", "builder_of", "rebuild"]

METRICS = ("lagrangian", "paper")


def _num(fn: str, arg: str, value, *, positive=True, allow_zero=False) -> float:
    if isinstance(value, (bool, str, bytes)):   # float(True) = 1, float("0.005"): a typo, not a number
        raise ModelError(f"{fn}({arg}={value!r}): {arg} must be a real number (got {type(value).__name__} "
                         f"{value!r}); write it without quotes, e.g. {arg}=0.005")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"{fn}({arg}={value!r}): {arg} must be a real number (got {value!r})") from None
    if not math.isfinite(v):
        raise ModelError(f"{fn}({arg}={value!r}): {arg} must be finite (got {value!r})")
    if positive and not allow_zero and v <= 0:
        raise ModelError(f"{fn}({arg}={value!r}): {arg} must be > 0 (got {value!r})")
    if positive and allow_zero and v < 0:
        raise ModelError(f"{fn}({arg}={value!r}): {arg} must be >= 0 (got {value!r})")
    return v


def _pair(fn: str, arg: str, value, **kw) -> tuple[float, float]:
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise ModelError(f"{fn}({arg}={value!r}): {arg} must be a number or a pair of numbers (got {len(value)} values)")
        return (_num(fn, arg, value[0], **kw), _num(fn, arg, value[1], **kw))
    v = _num(fn, arg, value, **kw)
    return (v, v)


def _seq(fn: str, arg: str, value, n: int, **kw) -> list[float]:
    if isinstance(value, (list, tuple)):
        if len(value) != n:
            raise ModelError(f"{fn}({arg}={value!r}): {arg} needs {n} values, one per link (got {len(value)})")
        return [_num(fn, arg, v, **kw) for v in value]
    return [_num(fn, arg, value, **kw)] * n


def hinged_pair(length: float | Sequence[float] = 0.005, mass: float | Sequence[float] = 1.0, mu: float = 1.0,
                metric: str = "lagrangian", hinge_mass: float = 0.0, hinge_stiffness: float = 0.0,
                hinge_rest_angle: float = math.pi, link_mass: float = 0.0, wheel: float = 0.0,
                actuators: str | Sequence[str] | Mapping[str, float] = "") -> Model:
    """Two links hinged at the base point, tip masses at their free ends (paper §5).

    Coordinates x = (r, alpha, beta): the hinge is at radius r; link 1 points at orbit-frame
    angle −α and link 2 at +β from the radial direction, so the tip masses sit at
    r·u(0) + l₁·u(−α) and r·u(0) + l₂·u(β) (paper's x₁, x₂ of §5.1).

    Arguments
    ---------
    length, mass: link lengths l and tip masses m (a number, or a pair for unequal links).
    mu: gravitational parameter μ.
    metric: ``"lagrangian"`` — the kinetic energy (46), physical; ``"paper"`` — the inertia
        matrix as printed in (49), i.e. (46) plus ½·m·l²·(α̇² + β̇²) (docs/audit.md, the (49) row).
    hinge_mass: a point mass at the hinge (regularises the collinear chart singularity).
    hinge_stiffness, hinge_rest_angle: torsional spring ½k(α + β − rest)² on the opening
        angle α + β between the links (rest π: straight).
    link_mass: mass of each uniform link (a :class:`Rod`: inertia m_L l²/12 about its middle, and the
        exact potential of a uniform segment, so it feels the gravity gradient).
    wheel: the axial inertia J > 0 of a momentum wheel on link 1 at the hinge (an attitude actuator:
        adds the coordinate ``wheel``, its angle relative to link 1, and the hinge ``"wheel"``).
    actuators: the hinges that carry a motor, with torque bounds (``"hinge"``, ``["hinge", "wheel"]``,
        ``{"hinge": 1e-3}``, ``"hinge=1e-3,wheel"``); default none declared: every hinge may be driven.
    """
    fn = "hinged_pair"
    l1, l2 = _pair(fn, "length", length)
    m1, m2 = _pair(fn, "mass", mass)
    mu = _num(fn, "mu", mu)
    if metric not in METRICS:
        raise ModelError(f"{fn}(metric={metric!r}): metric must be 'lagrangian' or 'paper' (got {metric!r})")
    hm = _num(fn, "hinge_mass", hinge_mass, allow_zero=True)
    k = _num(fn, "hinge_stiffness", hinge_stiffness, allow_zero=True)
    rest = _num(fn, "hinge_rest_angle", hinge_rest_angle, positive=False)
    lm = _num(fn, "link_mass", link_mass, allow_zero=True)
    a1, a2 = Angle({"alpha": -1.0}), Angle({"beta": 1.0})
    masses = [PointMass(m1, (Segment(l1, a1),), "tip1"), PointMass(m2, (Segment(l2, a2),), "tip2")]
    bodies = []
    if hm > 0:
        masses.append(PointMass(hm, (), "hinge"))
    if lm > 0:
        masses += [PointMass(lm, (Segment(l1 / 2, a1),), "link1", shape=Rod(l1, a1)),
                   PointMass(lm, (Segment(l2 / 2, a2),), "link2", shape=Rod(l2, a2))]
    springs = [TorsionSpring(k, Angle({"alpha": 1.0, "beta": 1.0}), rest, "hinge")] if k > 0 else []
    ci = {"alpha": m1 * l1**2, "beta": m2 * l2**2} if metric == "paper" else {}
    J = _num(fn, "wheel", wheel, allow_zero=True)
    params = dict(length=[l1, l2], mass=[m1, m2], mu=mu, metric=metric, hinge_mass=hm, hinge_stiffness=k,
                  hinge_rest_angle=rest, link_mass=lm, wheel=J)
    coords, hinges = ("r", "alpha", "beta"), {"hinge": Angle({"alpha": 1.0, "beta": 1.0})}
    if J > 0:
        coords, wh = _with_wheel(coords, bodies, J, {"alpha": -1.0})
        hinges.update(wh)
    act = actuators_of(fn, actuators, hinges)
    if act:
        params["actuators"] = dict(act)
    return Model("hinged_pair", coords, tuple(masses), mu, tuple(bodies), tuple(springs), ci, params, hinges, act)


def dumbbell(length: float = 0.005, masses: float | Sequence[float] = 1.0, mu: float = 1.0,
             link_mass: float = 0.0, wheel: float = 0.0,
             actuators: str | Sequence[str] | Mapping[str, float] = "") -> Model:
    """A rigid dumbbell: one link of ``length`` with point masses at its ends.

    Coordinates x = (r, alpha): r is the orbit radius of the centre of mass, α the angle of
    the link (from mass 2 towards mass 1) to the radial direction. ``masses`` is a number or
    a pair (m₁, m₂); ``link_mass`` adds a uniform rod between them (a :class:`Rod`: exact gravity
    gradient). ``wheel``: the axial inertia J > 0 of a
    momentum wheel at the centre of mass (its mass lumped in the body) — adds the coordinate
    ``wheel``, its angle relative to the link, and the hinge ``"wheel"`` between them (a motor
    torque on it is internal: it moves angular momentum between the wheel and the rest).
    ``actuators``: as for :func:`hinged_pair` (the dumbbell's only hinge is ``"wheel"``).
    """
    fn = "dumbbell"
    L = _num(fn, "length", length)
    m1, m2 = _pair(fn, "masses", masses)
    mu = _num(fn, "mu", mu)
    lm = _num(fn, "link_mass", link_mass, allow_zero=True)
    M = m1 + m2 + lm
    # Distances from the centre of mass along the link; the rod's centre sits at the midpoint.
    d1 = (m2 * L + lm * L / 2) / M
    d2 = L - d1
    pts = [PointMass(m1, (Segment(d1, Angle({"alpha": 1.0})),), "end1"),
           PointMass(m2, (Segment(d2, Angle({"alpha": 1.0}, math.pi)),), "end2")]
    bodies = []
    if lm > 0:
        mid = d1 - L / 2
        pts.append(PointMass(lm, (Segment(abs(mid), Angle({"alpha": 1.0}, 0.0 if mid > 0 else math.pi)),) if mid != 0 else (), "rod",
                             shape=Rod(L, Angle({"alpha": 1.0}))))
    coords, hinges = ("r", "alpha"), {}
    J = _num(fn, "wheel", wheel, allow_zero=True)
    if J > 0:
        coords, hinges = _with_wheel(coords, bodies, J, {"alpha": 1.0})
    act = actuators_of(fn, actuators, hinges)
    params = dict(length=L, masses=masses, mu=mu, link_mass=lm, wheel=J)
    if act:
        params["actuators"] = dict(act)
    return Model("dumbbell", coords, tuple(pts), mu, tuple(bodies), (), {}, params, hinges, act)


def actuators_of(fn: str, actuators, hinges: dict) -> dict:
    """The ``actuators=`` of a builder as {hinge: torque bound}: "" or None (none declared: every hinge
    may be driven, unbounded), a name, "hinges" (all), "hinge=1e-3,wheel" (the CLI's form), a list of
    names, or a mapping name → bound (math.inf: unbounded)."""
    if actuators is None or actuators == "":
        return {}
    if isinstance(actuators, str):
        items = {}
        for part in [v.strip() for v in actuators.split(",")]:
            name, eq, val = part.partition("=")
            if not name:
                raise ModelError(f"{fn}(actuators={actuators!r}): an entry is empty; write NAME or NAME=BOUND, "
                                 f"comma-separated (e.g. 'hinge=1e-3,wheel')")
            try:
                items[name] = float(val) if eq else math.inf
            except ValueError:
                raise ModelError(f"{fn}(actuators={actuators!r}): {val!r} is not a torque bound; write "
                                 f"NAME or NAME=BOUND, comma-separated") from None
        actuators = items
    if isinstance(actuators, Mapping):
        out = {str(k): v for k, v in actuators.items()}
    else:
        try:
            out = {str(k): math.inf for k in actuators}
        except TypeError:
            raise ModelError(f"{fn}(actuators={actuators!r}): expected hinge names or {{name: bound}}") from None
    if "hinges" in out:
        b = out.pop("hinges")
        out = {**{h: b for h in hinges}, **out}
    for k in out:
        if k not in hinges:
            raise ModelError(f"{fn}(actuators={actuators!r}): {k!r} is not a hinge of this model; its hinges are "
                             f"{sorted(hinges)}" + ("" if hinges else " (none: give it a momentum wheel, wheel=J)"))
    return out


def _with_wheel(coords, bodies, J, body_angle):
    """A momentum wheel of axial inertia J on a body whose orbit-frame angle is ``body_angle``: the
    coordinate ``wheel`` (its angle relative to the body) and the hinge ``"wheel"``."""
    bodies.append(RigidBody(J, Angle({**body_angle, "wheel": 1.0}), "wheel"))
    return coords + ("wheel",), {"wheel": Angle({"wheel": 1.0})}


def chain(masses: Sequence[float] = (1.0, 1.0, 1.0), lengths: Sequence[float] | float = 0.005, mu: float = 1.0,
          base_mass: float = 0.0, link_masses: Sequence[float] | float = 0.0,
          stiffness: Sequence[float] | float = 0.0, rest_angles: Sequence[float] | float = 0.0,
          actuators: str | Sequence[str] | Mapping[str, float] = "") -> Model:
    """A serial chain of n links from the base point, hinged tip to root.

    Coordinates x = (r, alpha, s1 … s_{n−1}): r is the radius of the base point, α the
    orbit-frame angle of link 1 to the radial direction, s_j the hinge angle between link j
    and link j+1 (0: straight). Link k points at φ_k = α + s₁ + … + s_{k−1}.

    Arguments
    ---------
    masses: tip mass of each link (n values, ≥ 0; the mass at a hinge between links is the
        tip mass of the inner link). lengths: n link lengths (or one for all).
    base_mass: a point mass at the base point. link_masses: uniform link masses (:class:`Rod`, exact gravity).
    stiffness, rest_angles: torsional springs ½k_j(s_j − rest_j)² at the n−1 hinges.
    actuators: the hinges ``hinge1`` … that carry a motor, with torque bounds (as for :func:`hinged_pair`).
    """
    fn = "chain"
    if not isinstance(masses, (list, tuple)) or len(masses) < 1:
        raise ModelError(f"{fn}(masses={masses!r}): masses must be a list with one tip mass per link")
    n = len(masses)
    ms = [_num(fn, "masses", m, allow_zero=True) for m in masses]
    ls = _seq(fn, "lengths", lengths, n)
    mu = _num(fn, "mu", mu)
    mb = _num(fn, "base_mass", base_mass, allow_zero=True)
    lms = _seq(fn, "link_masses", link_masses, n, allow_zero=True)
    ks = _seq(fn, "stiffness", stiffness, max(n - 1, 0), allow_zero=True) if n > 1 else []
    rests = _seq(fn, "rest_angles", rest_angles, max(n - 1, 0), positive=False) if n > 1 else []
    coords = ("r", "alpha") + tuple(f"s{j}" for j in range(1, n))
    angles = []
    for k in range(n):
        c = {"alpha": 1.0}
        c.update({f"s{j}": 1.0 for j in range(1, k + 1)})
        angles.append(Angle(c))
    pts, bodies = [], []
    if mb > 0:
        pts.append(PointMass(mb, (), "base"))
    for k in range(n):
        inner = tuple(Segment(ls[j], angles[j]) for j in range(k))
        if ms[k] > 0:
            pts.append(PointMass(ms[k], inner + (Segment(ls[k], angles[k]),), f"tip{k + 1}"))
        if lms[k] > 0:
            pts.append(PointMass(lms[k], inner + (Segment(ls[k] / 2, angles[k]),), f"link{k + 1}",
                                 shape=Rod(ls[k], angles[k])))
    if not pts:
        raise ModelError(f"{fn}(masses={masses!r}): the chain has no mass at all; give a tip, base or link mass > 0")
    springs = [TorsionSpring(ks[j], Angle({f"s{j + 1}": 1.0}), rests[j], f"hinge{j + 1}")
               for j in range(n - 1) if ks[j] > 0]
    hinges = {f"hinge{j}": Angle({f"s{j}": 1.0}) for j in range(1, n)}
    act = actuators_of(fn, actuators, hinges)
    params = dict(masses=list(ms), lengths=ls, mu=mu, base_mass=mb, link_masses=lms, stiffness=ks, rest_angles=rests)
    if act:
        params["actuators"] = dict(act)
    return Model("chain", coords, tuple(pts), mu, tuple(bodies), tuple(springs), {}, params, hinges, act)


def point_mass(mass: float = 1.0, mu: float = 1.0) -> Model:
    """A single point mass (the Kepler problem): coordinates x = (r,)."""
    fn = "point_mass"
    m = _num(fn, "mass", mass)
    mu = _num(fn, "mu", mu)
    return Model("point_mass", ("r",), (PointMass(m, (), "particle"),), mu, (), (), {}, dict(mass=m, mu=mu))


def rigid_body(mass: float = 1.0, moments: Sequence[float] = (1e-5, 5e-6, 0.0), mu: float = 1.0,
               points: Sequence[Sequence[float]] = (), order: int = 2, wheel: float = 0.0,
               actuators: str | Sequence[str] | Mapping[str, float] = "",
               polygon: Sequence[Sequence[float]] = ()) -> Model:
    """A lone planar rigid body in orbit (the gravity-gradient pitch problem).

    Coordinates x = (r, alpha): r is the orbit radius of the centre of mass, α the angle of the body's
    ξ axis to the radial direction.

    Arguments
    ---------
    mass, moments: its mass and second moments (Jxx, Jyy, Jxy) = Σ m (ξ², η², ξη) about the centre of
        mass in body axes (a :class:`Lamina`: moment of inertia Jxx + Jyy; in-plane principal moments
        of inertia A = Jyy, B = Jxx when Jxy = 0, C = A + B, so the pitch libration about the radial ξ axis
        is (ω_p/ω)² → 3(B − A)/C as the body shrinks).
    order: the gravity expansion of a lamina — 2 (MacCullagh, default; the first neglected term is
        O(μ m ρ³/R⁴)) or 0 (point mass: no gravity-gradient torque, the lumped model).
    points: instead of mass and moments, the body as point masses ``[(m, ξ, η), …]`` in body axes (any
        origin: they are taken about their centre of mass) — exact gravity, no expansion.
    polygon: instead of moments, the body as a uniform plate of ``mass`` bounded by the polygon
        ``[(ξ, η), …]`` (body axes, any origin: taken about its centroid; either orientation) — exact
        gravity in closed form (:class:`Polygon`).
    wheel: axial inertia J > 0 of a momentum wheel at the centre of mass (as for :func:`dumbbell`).
    actuators: as for :func:`hinged_pair` (the only hinge is ``"wheel"``).
    """
    fn = "rigid_body"
    mu = _num(fn, "mu", mu)
    body = Angle({"alpha": 1.0})
    params = dict(mu=mu, order=order, wheel=wheel)
    if polygon is not None and len(polygon) > 0 and points is not None and len(points) > 0:
        raise ModelError(f"{fn}: give points= or polygon=, not both")
    if polygon is not None and len(polygon) > 0:
        vs = []
        for k, v in enumerate(polygon):
            if not isinstance(v, (list, tuple)) or len(v) != 2:
                raise ModelError(f"{fn}(polygon[{k}]={v!r}): each vertex is (xi, eta), its body-axis position")
            vs.append((_num(fn, f"polygon[{k}] xi", v[0], positive=False), _num(fn, f"polygon[{k}] eta", v[1],
                                                                                 positive=False)))
        from .core import _polygon_centroid, _shoelace
        if len(vs) < 3 or not abs(_shoelace(vs)) > 0:
            raise ModelError(f"{fn}(polygon={polygon!r}): a plate needs at least 3 vertices that enclose an area")
        cx, cy = _polygon_centroid(vs)
        m = _num(fn, "mass", mass)
        pts = [PointMass(m, (), "body", shape=Polygon(tuple((x - cx, y - cy) for x, y in vs), body))]
        params.update(mass=m, polygon=[list(v) for v in vs])
    elif points is not None and len(points) > 0:
        pts_in = []
        for k, pt in enumerate(points):
            if not isinstance(pt, (list, tuple)) or len(pt) != 3:
                raise ModelError(f"{fn}(points[{k}]={pt!r}): each point is (m, xi, eta): a mass and its body-axis "
                                 "position")
            pts_in.append((_num(fn, f"points[{k}] mass", pt[0]), _num(fn, f"points[{k}] xi", pt[1], positive=False),
                           _num(fn, f"points[{k}] eta", pt[2], positive=False)))
        M = sum(m for m, _, _ in pts_in)
        cx = sum(m * a for m, a, _ in pts_in) / M
        cy = sum(m * b for m, _, b in pts_in) / M
        inertia = sum(m * ((a - cx) ** 2 + (b - cy) ** 2) for m, a, b in pts_in)
        size = max(max(abs(a), abs(b)) for _, a, b in pts_in)
        if not inertia > 1e-24 * M * max(size, 1e-300) ** 2:
            raise ModelError(f"{fn}(points={points!r}): the points coincide (a single point, or all at one place), so "
                             "the body has no moment of inertia and its attitude α no dynamics; give at least two "
                             "distinct points, or use point_mass")
        pts = []
        for k, (m, a, b) in enumerate(pts_in):
            dx, dy = a - cx, b - cy
            d = math.hypot(dx, dy)
            path = (Segment(d, Angle({"alpha": 1.0}, math.atan2(dy, dx))),) if d > 1e-15 * max(1.0, abs(cx), abs(cy)) else ()
            pts.append(PointMass(m, path, f"point{k + 1}"))
        params["points"] = [list(p) for p in pts_in]
    else:
        m = _num(fn, "mass", mass)
        if not isinstance(moments, (list, tuple)) or len(moments) != 3:
            raise ModelError(f"{fn}(moments={moments!r}): moments must be three numbers (Jxx, Jyy, Jxy), the second "
                             "moments about the centre of mass in body axes")
        mom = tuple(_num(fn, "moments", v, positive=False) for v in moments)
        pts = [PointMass(m, (), "body", shape=Lamina(mom, body, order))]
        params.update(mass=m, moments=list(mom))
    bodies: list = []
    coords, hinges = ("r", "alpha"), {}
    J = _num(fn, "wheel", wheel, allow_zero=True)
    params["wheel"] = J
    if J > 0:
        coords, hinges = _with_wheel(coords, bodies, J, {"alpha": 1.0})
    act = actuators_of(fn, actuators, hinges)
    if act:
        params["actuators"] = dict(act)
    return Model("rigid_body", coords, tuple(pts), mu, tuple(bodies), (), {}, params, hinges, act)


BUILDERS = {"hinged_pair": hinged_pair, "dumbbell": dumbbell, "chain": chain, "point_mass": point_mass,
            "rigid_body": rigid_body}


def with_keyword(params: dict, name: str, value: float) -> dict:
    """Builder keywords with ``name`` (``key`` or ``key[i]``) set to ``value``."""
    if name.endswith("]") and "[" in name:
        key, idx = name[:-1].split("[")
        seq = params.get(key)
        if not isinstance(seq, (list, tuple)):
            seq = [seq, seq]
        seq = list(seq)
        seq[int(idx)] = value
        params[key] = seq
    else:
        params[name] = value
    return params


def builder_of(model: Model):
    """The builder that made ``model`` — the one named ``model.name`` that rebuilds exactly this model from
    ``model.parameters`` — or None (a model written by hand or in a file, even one that borrows a builder's
    name, is not taken for a builder's)."""
    fn = BUILDERS.get(model.name)
    if fn is None:
        return None
    sig = inspect.signature(fn).parameters
    try:
        again = fn(**{k: v for k, v in dict(model.parameters).items() if k in sig})
    except (ModelError, TypeError, ValueError):
        return None
    return fn if again.key == model.key else None


def rebuild(model: Model, name: str, value: float) -> Model:
    """``model`` made again by its builder with keyword ``name`` (``key`` or ``key[i]``) set to ``value``."""
    fn = builder_of(model)
    if fn is None:
        raise ModelError(f"{model.name!r} was not made by a builder ({sorted(BUILDERS)}), so its parameter {name!r} "
                         f"cannot be varied; build the model with a builder (or a model file in builder form)")
    sig = inspect.signature(fn).parameters
    kwargs = with_keyword(dict(model.parameters), name, value)
    return fn(**{k: v for k, v in kwargs.items() if k in sig})
