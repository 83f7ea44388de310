"""What a planar multibody system is: point masses, rigid bodies, springs and μ, as pure data.

Every position in a model is written in the *orbit frame* (the polar frame rotating with the
true anomaly ν of the base point), as a sum of planar vectors ``c · u(φ)`` with
``u(φ) = (cos φ, sin φ)``. The base point sits at ``r · u(0)``; a link of length ``l`` at
orbit-frame angle ``φ`` adds ``l · u(φ)``. Angles are affine in the reduced coordinates
``x = (r, attitude, shape…)``: ``φ = Σ_j c_j x_j + offset`` (``r`` never enters an angle).
This covers links, hinges, chains and dumbbells exactly; arbitrary positions given as SymPy
expressions are the escape hatch (:class:`PointMass` with ``expression``).
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import Any, Mapping

__all__ = [
    "Angle",
    "Segment",
    "PointMass",
    "Rod",
    "Lamina",
    "Polygon",
    "RigidBody",
    "TorsionSpring",
    "Model",
    "ModelError",
]


class ModelError(ValueError):
    """A model, or an argument used to build one, is invalid."""


def _finite(value: Any, where: str) -> float:
    if isinstance(value, (bool, str, bytes)):   # float(True) = 1, float("1"): a typo, not a number
        raise ModelError(f"{where} must be a real number (got {type(value).__name__} {value!r})")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ModelError(f"{where} must be a real number (got {value!r})") from None
    if not math.isfinite(v):
        raise ModelError(f"{where} must be finite (got {value!r})")
    return v


def _positive(value: Any, where: str) -> float:
    v = _finite(value, where)
    if v <= 0.0:
        raise ModelError(f"{where} must be > 0 (got {value!r})")
    return v


def _nonnegative(value: Any, where: str) -> float:
    v = _finite(value, where)
    if v < 0.0:
        raise ModelError(f"{where} must be >= 0 (got {value!r})")
    return v


@dataclass(frozen=True)
class Angle:
    """An orbit-frame angle affine in the reduced coordinates: Σ coefficients[name]·x_name + offset.

    ``coefficients`` maps coordinate names (not ``r``) to real coefficients.
    """

    coefficients: Mapping[str, float] = field(default_factory=dict)
    offset: float = 0.0

    def __post_init__(self) -> None:
        coeffs = {}
        for k, v in dict(self.coefficients).items():
            if not isinstance(k, str):
                raise ModelError(f"Angle(coefficients=...): keys must be coordinate names (got {k!r})")
            c = _finite(v, f"Angle(coefficients[{k!r}])")
            if c != 0.0:
                coeffs[k] = c
        object.__setattr__(self, "coefficients", MappingProxyType(dict(sorted(coeffs.items()))))
        object.__setattr__(self, "offset", _finite(self.offset, "Angle(offset)"))

    def to_data(self) -> dict:
        return {"coefficients": dict(self.coefficients), "offset": self.offset}

    def value(self, coordinates, x) -> float:
        """Σ c·x_name + offset at the reduced state ``x`` (ordered as ``coordinates``)."""
        return self.offset + self.rate(coordinates, x)

    def rate(self, coordinates, xdot) -> float:
        """Σ c·ẋ_name: the angle's rate (the offset does not move)."""
        return float(sum(c * xdot[list(coordinates).index(k)] for k, c in self.coefficients.items()))


@dataclass(frozen=True)
class Segment:
    """One straight piece of a path from the base point: ``length · u(angle)``."""

    length: float
    angle: Angle

    def __post_init__(self) -> None:
        object.__setattr__(self, "length", _positive(self.length, "Segment(length)"))
        if not isinstance(self.angle, Angle):
            raise ModelError(f"Segment(angle) must be an Angle (got {type(self.angle).__name__})")
        # a segment's angle only enters through u(φ): its offset is taken modulo 2π, so that
        # models equal up to a full turn share one structure (and compiled kernels)
        off = math.remainder(self.angle.offset, 2 * math.pi)
        if off == -math.pi:
            off = math.pi
        if off != self.angle.offset:
            object.__setattr__(self, "angle", Angle(self.angle.coefficients, off))

    def to_data(self) -> dict:
        return {"length": self.length, "angle": self.angle.to_data()}


@dataclass(frozen=True)
class Rod:
    """The shape of a uniform thin rod of ``length`` along the orbit-frame direction u(``angle``),
    centred on the :class:`PointMass` that carries it.

    Its kinetic energy is that of a rigid body (rotational inertia m·length²/12 about its centre) and
    its potential in the point-mass field is exact, in closed form: for a uniform segment with ends at
    distances d₁, d₂ from the centre of attraction,
    V = −(μ m / L) ln((d₁ + d₂ + L)/(d₁ + d₂ − L)) = −(2 μ m / L) atanh(L / (d₁ + d₂))
    (the segment's equipotentials are the ellipses with foci at its ends; docs/gravity.md).
    """

    length: float
    angle: Angle

    def __post_init__(self) -> None:
        object.__setattr__(self, "length", _positive(self.length, "Rod(length)"))
        if not isinstance(self.angle, Angle):
            raise ModelError(f"Rod(angle) must be an Angle (got {type(self.angle).__name__})")

    def to_data(self) -> dict:
        return {"kind": "rod", "length": self.length, "angle": self.angle.to_data()}


@dataclass(frozen=True)
class Lamina:
    """The shape of a general planar rigid body, centred on the :class:`PointMass` that carries it:
    its second moments ``moments = (Jxx, Jyy, Jxy)`` = Σ m (ξ², η², ξη) about its centre of mass in
    body axes (ξ along u(``angle``), η along u(``angle`` + π/2)); its moment of inertia about the
    centre of mass is Jxx + Jyy.

    Its potential is MacCullagh's expansion to ``order`` 2 (default):
    V = −μ m/R − μ (3 R̂ᵀJR̂ − tr J)/(2R³), R the centre of mass (the first-order term vanishes
    there); the first neglected term is O(μ m ρ³/R⁴), ρ the body's size. ``order=0`` keeps the
    point-mass potential (the lumped model of the paper: no gravity-gradient torque). A body given as
    point masses (:func:`routhlab.models.rigid_body` with ``points=``) is exact instead.
    """

    moments: tuple[float, float, float]
    angle: Angle
    order: int = 2

    def __post_init__(self) -> None:
        try:
            mom = tuple(self.moments)
        except TypeError:
            mom = ()
        if len(mom) != 3:
            raise ModelError(f"Lamina(moments={self.moments!r}) must be three numbers (Jxx, Jyy, Jxy): the second "
                             "moments about the centre of mass in body axes")
        jxx = _nonnegative(mom[0], "Lamina(moments[0]) (Jxx)")
        jyy = _nonnegative(mom[1], "Lamina(moments[1]) (Jyy)")
        jxy = _finite(mom[2], "Lamina(moments[2]) (Jxy)")
        if jxx + jyy <= 0.0:
            raise ModelError(f"Lamina(moments={self.moments!r}): Jxx + Jyy (the moment of inertia) must be > 0")
        if jxy * jxy > jxx * jyy * (1 + 1e-12):
            raise ModelError(f"Lamina(moments={self.moments!r}): Jxy² > Jxx·Jyy, which no mass distribution has "
                             "(the matrix of second moments must be positive semidefinite)")
        object.__setattr__(self, "moments", (jxx, jyy, jxy))
        if not isinstance(self.angle, Angle):
            raise ModelError(f"Lamina(angle) must be an Angle (got {type(self.angle).__name__})")
        if not isinstance(self.order, bool) and isinstance(self.order, numbers.Real) and float(self.order).is_integer():
            object.__setattr__(self, "order", int(self.order))      # 2.0, np.int64(2) → 2 (the model key)
        if isinstance(self.order, bool) or self.order not in (0, 2):
            raise ModelError(f"Lamina(order={self.order!r}): the gravity expansion order must be 2 (MacCullagh, "
                             "default) or 0 (point mass, the paper's lumped model); give the body as point masses "
                             "or as a Polygon (a uniform plate) for an exact potential")

    def to_data(self) -> dict:
        return {"kind": "lamina", "moments": list(self.moments), "angle": self.angle.to_data(), "order": self.order}


@dataclass(frozen=True)
class Polygon:
    """The shape of a uniform planar plate bounded by a polygon, centred on the :class:`PointMass`
    that carries it (its mass): ``vertices`` = ((ξ₁, η₁), …) in body axes about the plate's centre of
    mass (ξ along u(``angle``), η along u(``angle`` + π/2)), in either orientation (stored
    counter-clockwise), simple (no two edges cross).

    Its potential in the point-mass field is exact, in closed form. In the plane ∇·(ρ/|ρ|) = 1/|ρ|,
    so ∬ dA/|ρ| = Σₑ hₑ · 2 atanh(Lₑ/(d₁ + d₂)) over the edges (hₑ the distance of the edge's line
    from the centre of attraction, Lₑ its length, d₁, d₂ the distances of its ends), written as
    2A/R + Σₑ hₑ (2(atanh xₑ − xₑ) − Lₑ(δ₁ + δ₂)/(R(d₁ + d₂))) (Σₑ hₑLₑ = 2A), δᵢ = dᵢ − R =
    (2R·wᵢ + wᵢ²)/(dᵢ + R), R the centre of mass, wᵢ the vertices about it, so that the tidal part
    loses no more digits to cancellation than the point masses' sums do (docs/gravity.md).
    """

    vertices: tuple[tuple[float, float], ...]
    angle: Angle

    def __post_init__(self) -> None:
        try:
            vs = [(_finite(v[0], f"Polygon(vertices[{k}]) ξ"), _finite(v[1], f"Polygon(vertices[{k}]) η"))
                  for k, v in enumerate(self.vertices)]
        except (TypeError, IndexError, KeyError):
            raise ModelError(f"Polygon(vertices={self.vertices!r}) must be pairs (ξ, η)") from None
        if any(len(v) != 2 for v in self.vertices):
            raise ModelError(f"Polygon(vertices={self.vertices!r}) must be pairs (ξ, η)")
        if len(vs) < 3:
            raise ModelError(f"Polygon(vertices={self.vertices!r}): a polygon needs at least 3 vertices")
        a2 = _shoelace(vs)
        size = max(math.hypot(x, y) for x, y in vs)
        if not abs(a2) > 1e-12 * size * size:
            raise ModelError(f"Polygon(vertices={self.vertices!r}): the polygon has no area (collinear or repeated "
                             "vertices)")
        n = len(vs)
        for i in range(n):
            for j in range(i + 1, n):
                if j in (i + 1, (i - 1) % n) or (i == 0 and j == n - 1):
                    continue
                if _segments_cross(vs[i], vs[(i + 1) % n], vs[j], vs[(j + 1) % n]):
                    raise ModelError(f"Polygon(vertices={self.vertices!r}): edges {i + 1} and {j + 1} cross; give the "
                                     "vertices in order around the boundary")
        if a2 < 0:
            vs = vs[::-1]
        cx, cy = _polygon_centroid(vs)
        if math.hypot(cx, cy) > 1e-9 * size:
            raise ModelError(f"Polygon(vertices=...): the plate's centre of mass is at ({cx:.6g}, {cy:.6g}), not at "
                             "the origin of the body axes; give the vertices about it (subtract it), or use "
                             "routhlab.models.rigid_body(polygon=...), which does")
        object.__setattr__(self, "vertices", tuple(vs))
        if not isinstance(self.angle, Angle):
            raise ModelError(f"Polygon(angle) must be an Angle (got {type(self.angle).__name__})")

    @property
    def area(self) -> float:
        return _shoelace(self.vertices) / 2

    def second_moments(self, mass: float) -> tuple[float, float, float]:
        """(Jxx, Jyy, Jxy) = mass/A · ∬ (ξ², η², ξη) dA about the centre of mass, in body axes."""
        vs, n = self.vertices, len(self.vertices)
        sxx = syy = sxy = 0.0
        for k in range(n):
            (x0, y0), (x1, y1) = vs[k], vs[(k + 1) % n]
            c = x0 * y1 - x1 * y0
            sxx += c * (x0 * x0 + x0 * x1 + x1 * x1)
            syy += c * (y0 * y0 + y0 * y1 + y1 * y1)
            sxy += c * (x0 * y1 + 2 * x0 * y0 + 2 * x1 * y1 + x1 * y0)
        A = self.area
        return (mass * sxx / 12 / A, mass * syy / 12 / A, mass * sxy / 24 / A)

    def to_data(self) -> dict:
        return {"kind": "polygon", "vertices": [list(v) for v in self.vertices], "angle": self.angle.to_data()}


def _shoelace(vs) -> float:
    """Twice the signed area (counter-clockwise > 0)."""
    n = len(vs)
    return sum(vs[k][0] * vs[(k + 1) % n][1] - vs[(k + 1) % n][0] * vs[k][1] for k in range(n))


def _polygon_centroid(vs) -> tuple[float, float]:
    n, a2 = len(vs), _shoelace(vs)
    cx = sum((vs[k][0] + vs[(k + 1) % n][0]) * (vs[k][0] * vs[(k + 1) % n][1] - vs[(k + 1) % n][0] * vs[k][1])
             for k in range(n)) / (3 * a2)
    cy = sum((vs[k][1] + vs[(k + 1) % n][1]) * (vs[k][0] * vs[(k + 1) % n][1] - vs[(k + 1) % n][0] * vs[k][1])
             for k in range(n)) / (3 * a2)
    return cx, cy


def _segments_cross(p1, p2, p3, p4) -> bool:
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    d1, d2 = orient(p3, p4, p1), orient(p3, p4, p2)
    d3, d4 = orient(p1, p2, p3), orient(p1, p2, p4)
    return d1 * d2 < 0 and d3 * d4 < 0


def _shape_from_data(d: dict | None):
    if d is None:
        return None
    ang = Angle(d["angle"].get("coefficients", {}), d["angle"].get("offset", 0.0))
    if d.get("kind") == "rod":
        return Rod(d["length"], ang)
    if d.get("kind") == "lamina":
        return Lamina(tuple(d["moments"]), ang, d.get("order", 2))
    if d.get("kind") == "polygon":
        return Polygon(tuple(tuple(v) for v in d["vertices"]), ang)
    raise ModelError(f"shape kind {d.get('kind')!r}: expected 'rod', 'lamina' or 'polygon'")


@dataclass(frozen=True)
class PointMass:
    """A point mass at the base point plus the segments of ``path`` (orbit frame).

    ``expression``, if given, replaces ``path`` with the orbit-frame position relative to the
    base point as two SymPy expressions in the coordinate symbols (escape hatch for positions
    that are not sums of links).

    ``shape``, if given (:class:`Rod`, :class:`Lamina` or :class:`Polygon`), makes it the centre of
    mass of an extended rigid body: the shape adds its rotational inertia and its gravity gradient.
    """

    mass: float
    path: tuple[Segment, ...] = ()
    name: str = ""
    expression: tuple[Any, Any] | None = None
    shape: "Rod | Lamina | Polygon | None" = None

    def __post_init__(self) -> None:
        label = f"PointMass({self.name!r})" if self.name else "PointMass"
        object.__setattr__(self, "mass", _positive(self.mass, f"{label}(mass)"))
        object.__setattr__(self, "path", tuple(self.path))
        for seg in self.path:
            if not isinstance(seg, Segment):
                raise ModelError(f"{label}(path) must hold Segment objects (got {type(seg).__name__})")
        if self.expression is not None:
            if self.path:
                raise ModelError(f"{label}: give either path or expression, not both")
            if len(self.expression) != 2:
                raise ModelError(f"{label}(expression) must be a pair (X, Y) of SymPy expressions")
        if self.shape is not None and not isinstance(self.shape, (Rod, Lamina, Polygon)):
            raise ModelError(f"{label}(shape) must be a Rod, a Lamina, a Polygon or None (got "
                             f"{type(self.shape).__name__})")

    @property
    def inertia(self) -> float:
        """The moment of inertia of its shape about the centre of mass (0 for a point)."""
        if isinstance(self.shape, Rod):
            return self.mass * self.shape.length**2 / 12
        if isinstance(self.shape, Lamina):
            return self.shape.moments[0] + self.shape.moments[1]
        if isinstance(self.shape, Polygon):
            jxx, jyy, _ = self.shape.second_moments(self.mass)
            return jxx + jyy
        return 0.0

    def to_data(self) -> dict:
        d: dict[str, Any] = {"mass": self.mass, "name": self.name,
                             "path": [s.to_data() for s in self.path]}
        if self.expression is not None:
            import sympy

            d["expression"] = [sympy.srepr(sympy.sympify(e)) for e in self.expression]
        if self.shape is not None:
            d["shape"] = self.shape.to_data()
        return d


@dataclass(frozen=True)
class RigidBody:
    """The rotational inertia of a planar rigid body: moment of inertia about its centre of
    mass and its orbit-frame angle. Its mass is a :class:`PointMass` at its centre of mass
    (the lumped-mass model of the paper, section 2.1): it feels *no gravity-gradient torque*.
    Use it for what is axisymmetric about its axis (a momentum wheel); an extended body that
    should feel the gradient is a :class:`PointMass` with a ``shape`` (:class:`Rod`, :class:`Lamina`)."""

    inertia: float
    angle: Angle
    name: str = ""

    def __post_init__(self) -> None:
        label = f"RigidBody({self.name!r})" if self.name else "RigidBody"
        object.__setattr__(self, "inertia", _positive(self.inertia, f"{label}(inertia)"))
        if not isinstance(self.angle, Angle):
            raise ModelError(f"{label}(angle) must be an Angle")

    def to_data(self) -> dict:
        return {"inertia": self.inertia, "angle": self.angle.to_data(), "name": self.name}


@dataclass(frozen=True)
class TorsionSpring:
    """A torsional spring V = ½·stiffness·(angle − rest_angle)² on an affine angle."""

    stiffness: float
    angle: Angle
    rest_angle: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        label = f"TorsionSpring({self.name!r})" if self.name else "TorsionSpring"
        object.__setattr__(self, "stiffness", _nonnegative(self.stiffness, f"{label}(stiffness)"))
        object.__setattr__(self, "rest_angle", _finite(self.rest_angle, f"{label}(rest_angle)"))
        if not isinstance(self.angle, Angle):
            raise ModelError(f"{label}(angle) must be an Angle")

    def to_data(self) -> dict:
        return {"stiffness": self.stiffness, "angle": self.angle.to_data(),
                "rest_angle": self.rest_angle, "name": self.name}


@dataclass(frozen=True)
class Model:
    """A planar multibody system in a central inverse-square field.

    Attributes
    ----------
    name: a short label (``"hinged_pair"``).
    coordinates: reduced coordinate names, ``("r", attitude, shape…)``; the cyclic true
        anomaly ν is implicit and sits second in the full ``q = (r, ν, attitude, shape…)``.
    masses, bodies, springs: the parts (see :class:`PointMass`, :class:`RigidBody`,
        :class:`TorsionSpring`).
    mu: gravitational parameter μ > 0.
    coordinate_inertia: extra kinetic energy ½·I·ẋ_j² per named coordinate. Physical models
        leave it empty; it reproduces the paper's printed inertia matrix (49), which carries
        ml² more on α̇² and β̇² than its kinetic energy (46) (docs/audit.md, the (49) row).
    parameters: the builder's arguments, for display, continuation and file round trips.
    """

    name: str
    coordinates: tuple[str, ...]
    masses: tuple[PointMass, ...]
    mu: float = 1.0
    bodies: tuple[RigidBody, ...] = ()
    springs: tuple[TorsionSpring, ...] = ()
    coordinate_inertia: Mapping[str, float] = field(default_factory=dict)
    parameters: Mapping[str, Any] = field(default_factory=dict)
    hinges: Mapping[str, Angle] = field(default_factory=dict)
    actuators: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "coordinates", tuple(self.coordinates))
        object.__setattr__(self, "masses", tuple(self.masses))
        object.__setattr__(self, "bodies", tuple(self.bodies))
        object.__setattr__(self, "springs", tuple(self.springs))
        object.__setattr__(self, "mu", _positive(self.mu, "Model(mu)"))
        coords = self.coordinates
        if len(coords) < 1 or coords[0] != "r":
            raise ModelError(f"Model(coordinates) must start with 'r' (got {coords!r})")
        if len(set(coords)) != len(coords):
            raise ModelError(f"Model(coordinates) has repeated names (got {coords!r})")
        if "nu" in coords:
            raise ModelError("Model(coordinates): 'nu' is the cyclic true anomaly and is implicit; remove it")
        for c in coords:
            if not (isinstance(c, str) and c.isidentifier()):
                raise ModelError(f"Model(coordinates): {c!r} is not a valid coordinate name")
        if not self.masses:
            raise ModelError("Model(masses) must hold at least one PointMass")
        # sizes whose products (m l² r², μ m / r, ...) stay finite in double precision
        for what, v in ([(f"mass of {pm.name or i}", pm.mass) for i, pm in enumerate(self.masses)]
                        + [(f"length in the path of {pm.name or i}", s.length) for i, pm in enumerate(self.masses)
                           for s in pm.path] + [("mu", self.mu)]
                        + [(f"rod length of {pm.name or i}", pm.shape.length) for i, pm in enumerate(self.masses)
                           if isinstance(pm.shape, Rod)]
                        + [(f"moment of inertia of {pm.name or i}", pm.inertia) for i, pm in enumerate(self.masses)
                           if isinstance(pm.shape, (Lamina, Polygon))]):
            if not (1e-100 <= abs(float(v)) <= 1e100):
                raise ModelError(f"Model: the {what} is {float(v):g}, outside 1e-100 … 1e100 where products of "
                                 "masses, lengths and μ overflow or underflow; use units in which they are of "
                                 "order one (Model.scaled gives the paper's nondimensional form)")
        angle_coords = set(coords[1:])

        def check_angle(angle: Angle, where: str) -> None:
            for k in angle.coefficients:
                if k not in angle_coords:
                    raise ModelError(
                        f"{where}: angle uses coordinate {k!r}, which is not one of the model's "
                        f"angular coordinates {tuple(coords[1:])!r}")

        for i, pm in enumerate(self.masses):
            if not isinstance(pm, PointMass):
                raise ModelError(f"Model(masses[{i}]) must be a PointMass (got {type(pm).__name__})")
            for seg in pm.path:
                check_angle(seg.angle, f"Model(masses[{i}])")
            if pm.shape is not None:
                check_angle(pm.shape.angle, f"Model(masses[{i}].shape)")
        for i, b in enumerate(self.bodies):
            if not isinstance(b, RigidBody):
                raise ModelError(f"Model(bodies[{i}]) must be a RigidBody")
            check_angle(b.angle, f"Model(bodies[{i}])")
        for i, s in enumerate(self.springs):
            if not isinstance(s, TorsionSpring):
                raise ModelError(f"Model(springs[{i}]) must be a TorsionSpring")
            check_angle(s.angle, f"Model(springs[{i}])")
        ci = {}
        for k, v in dict(self.coordinate_inertia).items():
            if k not in coords:
                raise ModelError(f"Model(coordinate_inertia): unknown coordinate {k!r}; expected one of {coords!r}")
            ci[k] = _positive(v, f"Model(coordinate_inertia[{k!r}])")
        object.__setattr__(self, "coordinate_inertia", MappingProxyType(ci))
        object.__setattr__(self, "parameters", MappingProxyType(dict(self.parameters)))
        for k, a in dict(self.hinges).items():
            if not isinstance(a, Angle):
                raise ModelError(f"Model(hinges[{k!r}]) must be an Angle")
            check_angle(a, f"Model(hinges[{k!r}])")
        object.__setattr__(self, "hinges", MappingProxyType(dict(self.hinges)))
        act = {}
        for k, b in dict(self.actuators).items():
            if k not in self.hinges:
                raise ModelError(f"Model(actuators={{{k!r}: ...}}): {k!r} is not a hinge of the model; the joints "
                                 f"that can carry a motor are {sorted(self.hinges)}")
            try:
                b = float(b)
            except (TypeError, ValueError):
                b = math.nan
            if not b > 0:
                raise ModelError(f"Model(actuators={{{k!r}: {b!r}}}): an actuator's torque bound must be > 0 "
                                 f"(math.inf: unbounded)")
            act[k] = b
        object.__setattr__(self, "actuators", MappingProxyType(act))

    # ------------------------------------------------------------------ derived facts
    @property
    def n(self) -> int:
        """Number of reduced coordinates (the dimension of x)."""
        return len(self.coordinates)

    @property
    def q_names(self) -> tuple[str, ...]:
        """Names of the full coordinates q = (r, nu, attitude, shape…)."""
        return ("r", "nu") + self.coordinates[1:]

    @property
    def periodic(self) -> tuple[bool, ...]:
        """Per reduced coordinate: is the dynamics 2π-periodic in it? An angle is, when it enters
        only through u(φ) with integer coefficients (no spring on it, no custom expression)."""
        if any(pm.expression is not None for pm in self.masses):
            return (False,) * self.n
        sprung = {c for s in self.springs for c in s.angle.coefficients}
        angles = ([seg.angle for pm in self.masses for seg in pm.path] + [b.angle for b in self.bodies]
                  + [pm.shape.angle for pm in self.masses if pm.shape is not None])
        out = [False]
        for c in self.coordinates[1:]:
            coeffs = [a.coefficients[c] for a in angles if c in a.coefficients]
            out.append(c not in sprung and all(float(v).is_integer() for v in coeffs))
        return tuple(out)

    @property
    def total_mass(self) -> float:
        return float(sum(pm.mass for pm in self.masses))

    @cached_property
    def extent(self) -> float:
        """An upper bound on the distance of any mass from the base point (sum of its path, plus half a rod;
        for a lamina, known only by its moments, its radius of gyration — a lower bound on its reach).
        Computed once per model (a frozen dataclass), as :attr:`key`: simulate asked for both ~30 times a call."""
        return max((sum(s.length for s in pm.path) + _reach(pm) for pm in self.masses
                    if pm.expression is None), default=0.0)

    def to_data(self) -> dict:
        """A JSON-able description of every number that defines the dynamics."""
        return {
            "name": self.name,
            "coordinates": list(self.coordinates),
            "mu": self.mu,
            "masses": [m.to_data() for m in self.masses],
            "bodies": [b.to_data() for b in self.bodies],
            "springs": [s.to_data() for s in self.springs],
            "coordinate_inertia": dict(self.coordinate_inertia),
        }

    @classmethod
    def from_data(cls, data: dict, hinges: dict | None = None, parameters: dict | None = None,
                  actuators: dict | None = None) -> "Model":
        """The inverse of :meth:`to_data` (files that carry a model as data: plans, runs); ``hinges``
        as ``{name: Angle.to_data()}``."""
        import sympy

        ang = lambda d: Angle(d.get("coefficients", {}), d.get("offset", 0.0))  # noqa: E731
        masses = tuple(PointMass(m["mass"], tuple(Segment(s["length"], ang(s["angle"])) for s in m.get("path", [])),
                                 m.get("name", ""),
                                 tuple(sympy.sympify(e) for e in m["expression"]) if m.get("expression") else None,
                                 _shape_from_data(m.get("shape")))
                       for m in data["masses"])
        return cls(data["name"], tuple(data["coordinates"]), masses, data["mu"],
                   tuple(RigidBody(b["inertia"], ang(b["angle"]), b.get("name", "")) for b in data.get("bodies", [])),
                   tuple(TorsionSpring(s["stiffness"], ang(s["angle"]), s.get("rest_angle", 0.0), s.get("name", ""))
                         for s in data.get("springs", [])),
                   dict(data.get("coordinate_inertia", {})), dict(parameters or {}),
                   {k: ang(v) for k, v in (hinges or {}).items()}, dict(actuators or {}))

    @cached_property
    def key(self) -> str:
        """A content hash of every number that defines the dynamics."""
        blob = json.dumps(self.to_data(), sort_keys=True, separators=(",", ":"), default=repr)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]

    def slots(self) -> list[tuple[str, str, float]]:
        """The model's numeric parameters in a fixed order, as (kind, label, value).

        Kinds: ``mu``, ``m`` (point mass), ``l`` (segment length, rod length), ``J`` (second
        moments of a lamina), ``I`` (body inertia), ``Ic`` (coordinate inertia), ``k`` (spring
        stiffness), ``theta0`` (rest angle).
        Compiled kernels take these values at run time, so models that differ only in
        them share one kernel module (:attr:`structure_key`).
        """
        out: list[tuple[str, str, float]] = [("mu", "mu", self.mu)]
        for i, pm in enumerate(self.masses):
            out.append(("m", f"masses[{i}].mass", pm.mass))
            for j, seg in enumerate(pm.path):
                out.append(("l", f"masses[{i}].path[{j}].length", seg.length))
            if isinstance(pm.shape, Rod):
                out.append(("l", f"masses[{i}].shape.length", pm.shape.length))
            elif isinstance(pm.shape, Lamina):
                out += [("J", f"masses[{i}].shape.moments[{k}]", v) for k, v in enumerate(pm.shape.moments)]
            elif isinstance(pm.shape, Polygon):
                out += [("v", f"masses[{i}].shape.vertices[{k}][{c}]", v[c]) for k, v in enumerate(pm.shape.vertices)
                        for c in (0, 1)]
        for i, b in enumerate(self.bodies):
            out.append(("I", f"bodies[{i}].inertia", b.inertia))
        for c in self.coordinates:
            if c in self.coordinate_inertia:
                out.append(("Ic", f"coordinate_inertia[{c}]", self.coordinate_inertia[c]))
        for i, sp_ in enumerate(self.springs):
            out.append(("k", f"springs[{i}].stiffness", sp_.stiffness))
            out.append(("theta0", f"springs[{i}].rest_angle", sp_.rest_angle))
        return out

    def parameter_vector(self) -> list[float]:
        """The values of :meth:`slots`, in order."""
        return [v for _, _, v in self.slots()]

    @property
    def structure_key(self) -> str:
        """A hash of the model's structure (parts, paths, angle maps) without the values
        of :meth:`slots`: the cache key of its compiled kernels."""
        d = self.to_data()
        d.pop("name", None)
        d.pop("mu", None)
        for m in d["masses"]:
            m.pop("mass")
            m.pop("name")
            for s in m["path"]:
                s.pop("length")
            if "shape" in m:
                m["shape"].pop("length", None)
                m["shape"].pop("moments", None)
                if "vertices" in m["shape"]:        # their number is structure, their values parameters
                    m["shape"]["vertices"] = len(m["shape"]["vertices"])
        for b in d["bodies"]:
            b.pop("inertia")
            b.pop("name")
        for s in d["springs"]:
            s.pop("stiffness")
            s.pop("rest_angle")
            s.pop("name")
        d["coordinate_inertia"] = sorted(d["coordinate_inertia"])
        blob = json.dumps(d, sort_keys=True, separators=(",", ":"), default=repr)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]

    def lock_angle(self, lock: str) -> Angle:
        """The angle named by ``lock``: a hinge name (``"hinge"``, ``"hinge1"``) or a signed
        sum of angular coordinates (``"alpha+beta"``, ``"s1"``, ``"alpha-beta"``)."""
        if lock in self.hinges:
            return self.hinges[lock]
        text = lock.replace(" ", "")
        coeffs: dict[str, float] = {}
        toks = text.replace("-", "+-").split("+")
        if toks[0] == "" and text.startswith("-"):
            toks = toks[1:]          # "-alpha…": the leading sign
        for tok in toks:
            if tok in ("", "-"):
                raise ModelError(f"lock={lock!r}: a term of the combination is empty (a sign with nothing after "
                                 f"it); write e.g. lock='alpha+beta' or lock='alpha-beta'")
            sign = -1.0 if tok.startswith("-") else 1.0
            name = tok.lstrip("-")
            if name not in self.coordinates[1:]:
                raise ModelError(
                    f"lock={lock!r}: {name!r} is neither a hinge of this model {tuple(self.hinges)} nor one of its "
                    f"angular coordinates {self.coordinates[1:]}; write e.g. lock='alpha+beta'")
            coeffs[name] = coeffs.get(name, 0.0) + sign
        if not any(coeffs.values()):
            raise ModelError(f"lock={lock!r}: the combination is empty")
        return Angle(coeffs)

    def locked(self, lock: str, value: float) -> "Model":
        """The model with the angle ``lock`` (see :meth:`lock_angle`) held at ``value``: the
        last coordinate in the combination is eliminated. For the hinged pair,
        ``locked("hinge", pi)`` is the rigid dumbbell of the taut straight configuration."""
        angle = self.lock_angle(lock)
        value = _finite(value, "Model.locked(value)")
        coeffs = dict(angle.coefficients)
        elim = [c for c in self.coordinates if c in coeffs][-1]
        ce = coeffs.pop(elim)
        # x_e = (value - offset - Σ c_i x_i) / c_e
        def subst(a: Angle) -> Angle:
            ca = dict(a.coefficients)
            k = ca.pop(elim, 0.0)
            if k == 0.0:
                return a
            for name, c in coeffs.items():
                ca[name] = ca.get(name, 0.0) - k * c / ce
            return Angle(ca, a.offset + k * (value - angle.offset) / ce)

        ci = dict(self.coordinate_inertia)
        if elim in ci:
            if len(coeffs) != 1:
                raise ModelError(f"Model.locked({lock!r}): a coordinate inertia on {elim!r} can only be carried over "
                                 "when one other coordinate remains in the combination")
            (other, c), = coeffs.items()
            ci[other] = ci.get(other, 0.0) + ci.pop(elim) * (c / ce) ** 2
        def subst_expr(e):      # an expression position: x_e written in the remaining coordinates
            import sympy
            rest = sum((c * sympy.Symbol(name) for name, c in coeffs.items()), sympy.Integer(0))
            return sympy.sympify(e).xreplace({sympy.Symbol(elim): (value - angle.offset - rest) / ce})

        masses = tuple(PointMass(pm.mass, tuple(Segment(s.length, subst(s.angle)) for s in pm.path), pm.name,
                                 tuple(subst_expr(e) for e in pm.expression) if pm.expression is not None else None,
                                 shape=_with_angle(pm.shape, subst))
                       for pm in self.masses)
        bodies = tuple(RigidBody(b.inertia, subst(b.angle), b.name) for b in self.bodies)
        springs = tuple(TorsionSpring(s.stiffness, subst(s.angle), s.rest_angle, s.name) for s in self.springs
                        if subst(s.angle).coefficients)
        hinges = {k: subst(a) for k, a in self.hinges.items() if subst(a).coefficients}
        # the motors of the joints that still move stay; a locked joint's motor acts on nothing
        actuators = {k: b for k, b in self.actuators.items() if k in hinges}
        return Model(f"{self.name}_locked", tuple(c for c in self.coordinates if c != elim), masses, self.mu, bodies,
                     springs, ci, {**self.parameters, "locked": {lock: value}}, hinges, actuators)

    def lock_value(self, lock: str, x) -> float:
        """The value at the reduced state ``x`` of the angle named by ``lock`` (:meth:`lock_angle`):
        the value :meth:`locked` holds it at to lock the model where it is."""
        return self.lock_angle(lock).value(self.coordinates, x)

    def scaled(self, length: float, mass: float | None = None) -> "Model":
        """The nondimensional model of paper §6.4: lengths / ``length`` (ρ = r/R, ε = l/R),
        masses and inertias / ``mass`` (default: the first point mass), μ → 1.

        Time is then in units of 1/ω̄ with ω̄ = √(μ/R³) (τ = ω̄t), energy in m R² ω̄²,
        momentum in m R² ω̄ (p̄ = p/(m R² ω̄)); spring stiffness in m R² ω̄².
        """
        R = _positive(length, "Model.scaled(length)")
        m = self.masses[0].mass if mass is None else _positive(mass, "Model.scaled(mass)")
        if any(pm.expression is not None for pm in self.masses):
            raise ModelError("Model.scaled: models with expression positions cannot be rescaled automatically")
        w2 = self.mu / R**3
        scale_E = m * R**2 * w2
        return Model(
            name=self.name,
            coordinates=self.coordinates,
            masses=tuple(PointMass(pm.mass / m, tuple(Segment(s.length / R, s.angle) for s in pm.path), pm.name,
                                   shape=_scaled_shape(pm.shape, R, m))
                         for pm in self.masses),
            mu=1.0,
            bodies=tuple(RigidBody(b.inertia / (m * R**2), b.angle, b.name) for b in self.bodies),
            springs=tuple(TorsionSpring(s.stiffness / scale_E, s.angle, s.rest_angle, s.name) for s in self.springs),
            coordinate_inertia={k: (v / m if k == "r" else v / (m * R**2)) for k, v in self.coordinate_inertia.items()},
            parameters={**self.parameters, "scaled_by": {"length": R, "mass": m, "mu": self.mu}},
            hinges=self.hinges,
        )


def _reach(pm: PointMass) -> float:
    """How far an extended body reaches beyond its centre of mass (its radius of gyration for a lamina)."""
    if isinstance(pm.shape, Rod):
        return pm.shape.length / 2
    if isinstance(pm.shape, Lamina):
        return math.sqrt(pm.inertia / pm.mass)
    if isinstance(pm.shape, Polygon):
        return max(math.hypot(x, y) for x, y in pm.shape.vertices)
    return 0.0


def _with_angle(shape, subst):
    if isinstance(shape, Rod):
        return Rod(shape.length, subst(shape.angle))
    if isinstance(shape, Lamina):
        return Lamina(shape.moments, subst(shape.angle), shape.order)
    if isinstance(shape, Polygon):
        return Polygon(shape.vertices, subst(shape.angle))
    return None


def _scaled_shape(shape, R: float, m: float):
    if isinstance(shape, Rod):
        return Rod(shape.length / R, shape.angle)
    if isinstance(shape, Lamina):
        return Lamina(tuple(v / (m * R**2) for v in shape.moments), shape.angle, shape.order)
    if isinstance(shape, Polygon):
        return Polygon(tuple((x / R, y / R) for x, y in shape.vertices), shape.angle)
    return None
