"""TOML model files: data only, never evaluated as code.

Two forms (see ``docs/model-files.md``):

* a builder with its options::

      [builder]
      name = "hinged_pair"
      length = 0.005
      metric = "paper"

* an explicit model: top-level ``name``, ``mu``, ``coordinates`` and tables ``[[masses]]``
  (``mass``, ``name``, ``path = [{length, angle = {coord = coeff}, offset}]``, and for an extended
  body centred there ``shape = {kind = "rod", length, angle, offset}`` or ``shape = {kind = "lamina",
  moments = [Jxx, Jyy, Jxy], angle, offset, order = 2}``), ``[[bodies]]``
  (``inertia``, ``angle``, ``offset``, ``name``), ``[[springs]]`` (``stiffness``, ``angle``,
  ``offset``, ``rest_angle``, ``name``), ``[coordinate_inertia]`` (``coord = value``),
  ``[hinges]`` (``name = {coord = coeff}``: the joints a motor can drive, by the angle its torque
  works on) and ``[actuators]`` (``name = bound``: the hinges that carry a motor and its torque
  bound, ``inf`` for none). A momentum wheel is a ``[[bodies]]`` entry of inertia J whose angle is
  its body's plus a coordinate of its own, with a hinge on that coordinate.
"""

from __future__ import annotations

import inspect
import tomllib
from pathlib import Path
from typing import Any

from .builders import BUILDERS
from .core import Angle, Lamina, Model, ModelError, PointMass, Polygon, RigidBody, Rod, Segment, TorsionSpring

__all__ = ["load_model", "model_from_dict", "ModelFileError"]


class ModelFileError(ModelError):
    """A model file is malformed: wrong key, wrong type or invalid value."""


_NUM = (int, float)
_TOP = {"name": str, "mu": _NUM, "coordinates": list, "masses": list, "bodies": list, "springs": list,
        "coordinate_inertia": dict, "builder": dict, "hinges": dict, "actuators": dict}
_MASS = {"mass": _NUM, "name": str, "path": list, "shape": dict}
_SHAPE = {"kind": str, "length": _NUM, "moments": list, "angle": dict, "offset": _NUM, "order": int, "vertices": list}
_SEG = {"length": _NUM, "angle": dict, "offset": _NUM}
_BODY = {"inertia": _NUM, "angle": dict, "offset": _NUM, "name": str}
_SPRING = {"stiffness": _NUM, "angle": dict, "offset": _NUM, "rest_angle": _NUM, "name": str}
_TYPE_WORDS = {str: "a string", list: "an array", dict: "a table", _NUM: "a number"}


def _check(where: str, table: Any, schema: dict, src: str, required: tuple[str, ...] = ()) -> dict:
    if not isinstance(table, dict):
        raise ModelFileError(f"{src}: {where} must be a table (got {type(table).__name__})")
    for key, value in table.items():
        if key not in schema:
            raise ModelFileError(f"{src}: unknown key {where}.{key}; expected one of {sorted(schema)}")
        typ = schema[key]
        bad = isinstance(value, bool) or not isinstance(value, typ)
        if bad:
            raise ModelFileError(f"{src}: {where}.{key} must be {_TYPE_WORDS[typ]} (got {value!r})")
    for key in required:
        if key not in table:
            raise ModelFileError(f"{src}: {where} is missing the required key {key!r}")
    return table


def _angle(where: str, coeffs: dict, offset: float, src: str) -> Angle:
    for k, v in coeffs.items():
        if isinstance(v, bool) or not isinstance(v, _NUM):
            raise ModelFileError(f"{src}: {where}.angle.{k} must be a number (got {v!r})")
    return Angle(coeffs, offset)


def _shape(where: str, d: dict | None, src: str):
    if d is None:
        return None
    w = f"{where}.shape"
    _check(w, d, _SHAPE, src, ("kind",))
    ang = _angle(w, d.get("angle", {}), d.get("offset", 0.0), src)
    if d["kind"] == "rod":
        _check(w, d, {k: _SHAPE[k] for k in ("kind", "length", "angle", "offset")}, src, ("length",))
        return Rod(d["length"], ang)
    if d["kind"] == "lamina":
        _check(w, d, {k: _SHAPE[k] for k in ("kind", "moments", "angle", "offset", "order")}, src, ("moments",))
        for k, v in enumerate(d["moments"]):
            if isinstance(v, bool) or not isinstance(v, _NUM):
                raise ModelFileError(f"{src}: {w}.moments[{k}] must be a number (got {v!r})")
        return Lamina(tuple(d["moments"]), ang, d.get("order", 2))
    if d["kind"] == "polygon":
        _check(w, d, {k: _SHAPE[k] for k in ("kind", "vertices", "angle", "offset")}, src, ("vertices",))
        for k, v in enumerate(d["vertices"]):
            if not (isinstance(v, list) and len(v) == 2
                    and all(isinstance(c, _NUM) and not isinstance(c, bool) for c in v)):
                raise ModelFileError(f"{src}: {w}.vertices[{k}] must be a pair of numbers [xi, eta] (got {v!r})")
        return Polygon(tuple(tuple(v) for v in d["vertices"]), ang)
    raise ModelFileError(f"{src}: {w}.kind must be 'rod', 'lamina' or 'polygon' (got {d['kind']!r})")


def model_from_dict(data: dict, source: str = "<dict>") -> Model:
    """Build a model from the parsed contents of a model file (``source`` names it in errors)."""
    _check("model", data, _TOP, source)
    try:
        if "builder" in data:
            extra = set(data) - {"builder"}
            if extra:
                raise ModelFileError(f"{source}: a [builder] file takes no other top-level keys (found {sorted(extra)})")
            opts = dict(data["builder"])
            name = opts.pop("name", None)
            if name not in BUILDERS:
                raise ModelFileError(f"{source}: builder.name must be one of {sorted(BUILDERS)} (got {name!r})")
            fn = BUILDERS[name]
            params = inspect.signature(fn).parameters
            for key, value in opts.items():
                if key not in params:
                    raise ModelFileError(f"{source}: unknown key builder.{key} for {name}; expected one of {sorted(params)}")
                default = params[key].default
                numeric = isinstance(default, (int, float)) and not isinstance(default, bool)
                if numeric and isinstance(value, bool):
                    raise ModelFileError(f"{source}: builder.{key} = {str(value).lower()} is a boolean; {key} is a "
                                     f"number (e.g. {key} = {default})")
                if numeric and isinstance(value, str):
                    raise ModelFileError(f"{source}: builder.{key} = {value!r} is text; a number is written without "
                                         f"quotes ({key} = {value})")
            return fn(**opts)
        for key in ("coordinates", "masses"):
            if key not in data:
                raise ModelFileError(f"{source}: missing the required key {key!r}")
        masses = []
        for i, m in enumerate(data["masses"]):
            w = f"masses[{i}]"
            _check(w, m, _MASS, source, ("mass",))
            path = []
            for j, s in enumerate(m.get("path", [])):
                ws = f"{w}.path[{j}]"
                _check(ws, s, _SEG, source, ("length",))
                path.append(Segment(s["length"], _angle(ws, s.get("angle", {}), s.get("offset", 0.0), source)))
            masses.append(PointMass(m["mass"], tuple(path), m.get("name", ""), shape=_shape(w, m.get("shape"), source)))
        bodies = []
        for i, b in enumerate(data.get("bodies", [])):
            w = f"bodies[{i}]"
            _check(w, b, _BODY, source, ("inertia",))
            bodies.append(RigidBody(b["inertia"], _angle(w, b.get("angle", {}), b.get("offset", 0.0), source), b.get("name", "")))
        springs = []
        for i, s in enumerate(data.get("springs", [])):
            w = f"springs[{i}]"
            _check(w, s, _SPRING, source, ("stiffness",))
            springs.append(TorsionSpring(s["stiffness"], _angle(w, s.get("angle", {}), s.get("offset", 0.0), source),
                                         s.get("rest_angle", 0.0), s.get("name", "")))
        for k, v in data.get("coordinate_inertia", {}).items():
            if isinstance(v, bool) or not isinstance(v, _NUM):
                raise ModelFileError(f"{source}: coordinate_inertia.{k} must be a number (got {v!r})")
        coords = data["coordinates"]
        if not all(isinstance(c, str) for c in coords):
            raise ModelFileError(f"{source}: coordinates must be an array of strings (got {coords!r})")
        hinges = {}
        for k, a in data.get("hinges", {}).items():
            if not isinstance(a, dict):
                raise ModelFileError(f"{source}: hinges.{k} must be a table {{coord = coeff}} (got {a!r})")
            hinges[k] = _angle(f"hinges.{k}", a, 0.0, source)
        for k, b in data.get("actuators", {}).items():
            if isinstance(b, bool) or not isinstance(b, _NUM):
                raise ModelFileError(f"{source}: actuators.{k} must be a torque bound (a number; inf for none), "
                                     f"got {b!r}")
        return Model(data.get("name", Path(source).stem), tuple(coords), tuple(masses), data.get("mu", 1.0),
                     tuple(bodies), tuple(springs), data.get("coordinate_inertia", {}), {"file": source}, hinges,
                     data.get("actuators", {}))
    except ModelFileError:
        raise
    except ModelError as exc:
        raise ModelFileError(f"{source}: {exc}") from None


def load_model(path: str | Path) -> Model:
    """Read a TOML model file (see the module docstring for its schema)."""
    if not isinstance(path, (str, Path)):
        raise ModelFileError(f"load_model(path={path!r}): give the path of a TOML model file (str or Path)")
    p = Path(path)
    if p.is_dir():
        raise ModelFileError(f"load_model(path={str(path)!r}): a folder, not a model file")
    if not p.is_file():
        raise ModelFileError(f"load_model(path={str(path)!r}): no such file")
    try:
        text = p.read_text(encoding="utf-8")
        if text.startswith("\ufeff"):
            raise ModelFileError(f"{p}: starts with a byte-order mark (U+FEFF), which TOML does not allow; save the "
                                 "file as UTF-8 without BOM")
        data = tomllib.loads(text)
    except UnicodeDecodeError as exc:
        raise ModelFileError(f"{p}: not a text file in UTF-8 ({exc.reason} at byte {exc.start}); a model file is "
                             "TOML text (see examples/*.toml)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelFileError(f"{p}: not valid TOML ({exc})") from None
    except OSError as exc:
        raise ModelFileError(f"{p}: cannot be read ({exc.strerror})") from None
    return model_from_dict(data, str(p))
