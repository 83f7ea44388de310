"""Inputs: generalised forces Q(t, x, ẋ) on the reduced coordinates, for every scheme.

A :class:`Force` is a sum of parts, each optional:

* open-loop samples on a time grid, held (piecewise constant: Q = U_j on [t_j, t_{j+1})) or
  interpolated linearly, and held at the end values outside the grid;
* linear state feedback Q = −K (x − x_ref) − D ẋ; joint dampers are feedback with K = 0 and a
  diagonal D (:func:`damper`);
* a compiled callable ``f(t, x, xdot, out)`` (a Numba ``@njit`` function) for anything else: the
  integrator kernels are compiled again with it bound (20–30 s; kept on disk for the next process
  when :func:`fingerprint` can name the callable, otherwise once per process and callable;
  samples and feedback need no compilation).

Forces enter the discrete Euler–Lagrange equations by the discrete Lagrange–d'Alembert principle
with the scheme's own quadrature (each scheme's page in ``kernels/`` says how). They act on the
reduced coordinates x = (r, attitude, shape…), never on ν: internal torques on attitude and
shape leave the momentum p exactly conserved, and the energy changes by their work, which every
run accumulates (``Trajectory.work``). The angles a force sees are those the trajectory shows
(not reduced modulo 2π).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["Force", "piecewise", "feedback", "damper", "compiled", "ForceData", "kernels_for"]

# the bits of ForceData.kind (kernels/forces.py)
_HOLD, _LINEAR, _FEEDBACK, _CALLABLE = 1, 2, 4, 8


class ForceData(NamedTuple):
    """What the compiled schemes read, one row per ensemble member (K = 1 for a single run)."""

    kind: np.ndarray        # (K,) int64 bit mask
    times: np.ndarray       # (K, m)
    values: np.ndarray      # (K, m, n)
    gain: np.ndarray        # (K, n, n)
    ref: np.ndarray         # (K, n)
    damping: np.ndarray     # (K, n, n)


def kernels_for(mech, force):
    """The compiled kernels that run ``force``: the model's cached module, or — for a force with a
    compiled callable — the integrator kernels compiled again with the callable bound
    (``mechanics.codegen.kernel_variant``; once per process and callable). Such a variant is kept
    on disk beside the model's module when :func:`fingerprint` can name everything Numba compiles
    from the callable; otherwise it is compiled in each process (20–30 s, cold or not)."""
    if force is None or force.function is None:
        return mech.kernels
    from ..mechanics.codegen import kernel_variant

    f = force.function
    return kernel_variant(mech.kernels, ("force_callable", id(f)), {"force_callable": f, "_keep": f},
                          fingerprint=lambda: fingerprint(f))


#: modules whose attributes a callable may read and still be fingerprinted: their contents are fixed
#: for a given installation (a user's own module is not: Numba freezes the value of ``cfg.GAIN`` into
#: the machine code, and a later process with another value must not load it; nor is numba.config,
#: which the environment sets)
_FIXED_MODULES = {"math", "cmath", "numpy"}


def fingerprint(f) -> str | None:
    """A hash of everything Numba compiles from the ``@njit`` function ``f``: its bytecode (nested
    functions included), defaults, the values of its closure cells and of the globals it names
    (numbers, strings, NumPy arrays with their full dtype, NumPy scalars, tuples of these and named
    tuples with their class and fields, other ``@njit`` functions by their own fingerprint, the
    modules of ``_FIXED_MODULES`` and the plain values read from them) and its compile options. None
    when any of them is something else, and when ``f`` or a function it calls is compiled already or
    has explicit signatures (its machine code may hold values frozen before today's, or argument
    types this hash does not see): then a variant running it is not kept on disk. Numba freezes those
    values into the machine code, so a cache keyed by less could load code compiled for other values."""
    import hashlib
    import types

    from numba.core.registry import CPUDispatcher

    h = hashlib.sha256()
    seen = set()
    modules = []
    attrs = set()

    def value(v) -> bool:
        if v is None or isinstance(v, (bool, int, float, complex, str, bytes)):
            h.update(f"{type(v).__name__}:{v!r};".encode())
        elif isinstance(v, np.ndarray):
            if v.dtype.hasobject:
                return False
            h.update(f"array:{v.dtype.descr!r}:{v.dtype.str}:{v.shape};".encode())
            h.update(np.ascontiguousarray(v).tobytes())
        elif isinstance(v, np.generic):
            h.update(f"{type(v).__name__}:{v.dtype.descr!r}:{v!r};".encode())
        elif isinstance(v, tuple):
            cls = type(v)
            h.update(f"tuple{len(v)}:{cls.__module__}.{cls.__qualname__}:{getattr(cls, '_fields', None)!r}(".encode())
            return all(value(e) for e in v)
        elif isinstance(v, types.ModuleType):
            if v.__name__.split(".")[0] not in _FIXED_MODULES:
                return False
            h.update(f"module:{v.__name__};".encode())
            modules.append(v)
        elif isinstance(v, CPUDispatcher):
            return function(v)
        elif isinstance(v, np.ufunc):
            h.update(f"ufunc:{v.__name__};".encode())
        elif isinstance(v, types.BuiltinFunctionType) and \
                (getattr(v, "__module__", None) or "").split(".")[0] in _FIXED_MODULES | {"builtins"}:
            h.update(f"builtin:{v.__module__}.{v.__name__};".encode())
        else:
            return False
        return True

    def option(v):
        return sorted(map(repr, v)) if isinstance(v, (set, frozenset)) else v

    def code(c: types.CodeType, glb: dict) -> bool:
        attrs.update(c.co_names)
        h.update(c.co_code)
        h.update(repr((c.co_names, c.co_varnames, c.co_freevars, c.co_cellvars, c.co_argcount, c.co_flags)).encode())
        for k in c.co_consts:
            if isinstance(k, types.CodeType):
                if not code(k, glb):
                    return False
            elif not value(k):
                return False
        for name in c.co_names:     # attribute names too; only those bound as globals are values
            if name in glb and not value(glb[name]):
                return False
        return True

    def function(d) -> bool:
        if id(d) in seen:
            return True
        seen.add(id(d))
        if d.overloads or not d._can_compile:   # compiled already (values frozen then), or explicit signatures
            return False
        fn = d.py_func
        h.update(f"njit:{fn.__qualname__}:{sorted((k, option(v)) for k, v in d.targetoptions.items())!r};".encode())
        return (code(fn.__code__, fn.__globals__) and value(fn.__defaults__)
                and all(value(c.cell_contents) for c in (fn.__closure__ or ())))

    try:
        if not function(f):
            return None
        # plain values read as attributes of the fixed modules (np.pi; a value monkeypatched onto numpy)
        for m in modules:
            for name in sorted(attrs):
                a = getattr(m, name, None)
                if isinstance(a, (bool, int, float, complex, np.ndarray, np.generic)) and not value(a):
                    return None
        return h.hexdigest()[:16]
    except (ValueError, AttributeError, TypeError):     # an empty cell, a dispatcher without py_func
        return None


def _matrix(name, v, n, where):
    a = np.asarray(v, dtype=float)
    if a.ndim == 1 and a.shape == (n,):
        a = np.diag(a)
    if a.shape != (n, n):
        raise ValueError(f"{where}({name}=...): expected an ({n}, {n}) matrix or {n} diagonal entries (got shape {a.shape})")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{where}({name}=...): entries must be finite")
    return np.ascontiguousarray(a)


@dataclass(frozen=True, eq=False)
class Force:
    """A generalised force on the reduced coordinates: samples + feedback + a callable.

    times (m,), values (m, n) and hold (``"constant"`` or ``"linear"``): open-loop samples;
    gain K (n, n), reference x_ref (n,), damping D (n, n): Q −= K (x − x_ref) + D ẋ;
    function: a compiled ``f(t, x, xdot, out)``. Combine parts with ``+``. ``n`` is the number
    of reduced coordinates of the model it is used with (checked by ``simulate``).
    """

    n: int
    times: np.ndarray | None = None
    values: np.ndarray | None = None
    hold: str = "constant"
    gain: np.ndarray | None = None
    reference: np.ndarray | None = None
    damping: np.ndarray | None = None
    function: object = None

    def __add__(self, other: "Force") -> "Force":
        if not isinstance(other, Force):
            return NotImplemented
        if other.n != self.n:
            raise ValueError(f"Force + Force: the forces act on {self.n} and {other.n} coordinates")
        if self.times is not None and other.times is not None:
            raise ValueError("Force + Force: both have open-loop samples; merge them into one grid")
        if self.function is not None and other.function is not None:
            raise ValueError("Force + Force: both have a compiled callable; write one that sums them")
        s = self.times is not None
        fb = [f for f in (self, other) if f.gain is not None]
        gain = sum(f.gain for f in fb) if fb else None
        ref = None
        if fb:
            # Σ K_i (x − r_i) = K (x − r) for any r with K r = Σ K_i r_i (gains on disjoint coordinates
            # give a singular K and still combine)
            total = sum(f.gain @ f.reference for f in fb)
            if len(fb) == 1:
                ref = fb[0].reference
            else:
                ref = np.linalg.lstsq(gain, total, rcond=None)[0]
                if not np.allclose(gain @ ref, total, rtol=1e-12, atol=1e-14 * np.abs(total).max()):
                    raise ValueError("Force + Force: the feedback references do not combine into one "
                                     "(Σ K_i x_ref_i is not in the range of Σ K_i); give one feedback(K, x_ref)")
        dm = [f.damping for f in (self, other) if f.damping is not None]
        return Force(self.n, (self if s else other).times, (self if s else other).values,
                     (self if s else other).hold, gain, ref, sum(dm) if dm else None,
                     self.function if self.function is not None else other.function)

    @property
    def kind(self) -> int:
        k = 0
        if self.times is not None:
            k |= _HOLD if self.hold == "constant" else _LINEAR
        if self.gain is not None or self.damping is not None:
            k |= _FEEDBACK
        if self.function is not None:
            k |= _CALLABLE
        return k

    def data(self, K: int = 1) -> ForceData:
        """The compiled loops' form, repeated for K members."""
        return stack([self] * K, self.n)

    def describe(self) -> dict:
        """A JSON-able description (the run file's ``force`` attribute)."""
        d: dict = {"n": self.n}
        if self.times is not None:
            d.update(times=self.times.tolist(), values=self.values.tolist(), hold=self.hold)
        if self.gain is not None:
            d.update(gain=self.gain.tolist(), reference=self.reference.tolist())
        if self.damping is not None:
            d.update(damping=self.damping.tolist())
        if self.function is not None:
            fn = getattr(self.function, "py_func", self.function)
            d.update(function=f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', repr(fn))}")
        return d


def stack(forces, n: int) -> ForceData:
    """One ForceData for K members (one Force each; None: no force). Members with samples must
    share the number of samples; the arrays of members without a part are zeros."""
    K = len(forces)
    ms = {len(f.times) for f in forces if f is not None and f.times is not None}
    if len(ms) > 1:
        raise ValueError(f"simulate_ensemble(force=...): members' sample grids differ in length {sorted(ms)}; "
                         "give every member the same number of samples")
    m = ms.pop() if ms else 1
    fns = {id(f.function) for f in forces if f is not None and f.function is not None}
    if len(fns) > 1:
        raise ValueError("simulate_ensemble(force=...): members use different compiled callables; "
                         "one callable serves the ensemble (vary its gains through feedback or samples)")
    kind = np.zeros(K, dtype=np.int64)
    times = np.zeros((K, m))
    values = np.zeros((K, m, n))
    gain = np.zeros((K, n, n))
    ref = np.zeros((K, n))
    damping = np.zeros((K, n, n))
    for k, f in enumerate(forces):
        if f is None:
            continue
        if f.n != n:
            raise ValueError(f"force: acts on {f.n} coordinates, the model has {n}")
        kind[k] = f.kind
        if f.times is not None:
            times[k], values[k] = f.times, f.values
        if f.gain is not None:
            gain[k], ref[k] = f.gain, f.reference
        if f.damping is not None:
            damping[k] = f.damping
    return ForceData(kind, times, values, gain, ref, damping)


def piecewise(times, values, hold: str = "constant") -> Force:
    """Open-loop samples: ``values[j]`` (n generalised-force components) at ``times[j]``
    (strictly increasing), held (``hold="constant"``: Q = values[j] on [times[j], times[j+1]))
    or interpolated (``"linear"``); outside the grid the end values hold."""
    t = np.asarray(times, dtype=float).ravel()
    u = np.asarray(values, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    if t.size < 1 or u.shape[0] != t.size:
        raise ValueError(f"piecewise(times, values): need one row of values per time (got {t.size} times, "
                         f"values of shape {u.shape})")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(u))):
        raise ValueError("piecewise(times, values): times and values must be finite")
    if np.any(np.diff(t) <= 0):
        raise ValueError("piecewise(times=...): times must be strictly increasing")
    if hold not in ("constant", "linear"):
        raise ValueError(f"piecewise(hold={hold!r}): hold must be 'constant' or 'linear'")
    return Force(u.shape[1], np.ascontiguousarray(t), np.ascontiguousarray(u), hold)


def feedback(gain, reference=None, damping=None) -> Force:
    """Linear state feedback Q = −K (x − x_ref) − D ẋ (K: ``gain`` (n, n); D: ``damping``,
    (n, n) or its diagonal; x_ref: ``reference``, default 0)."""
    K = np.asarray(gain, dtype=float)
    n = K.shape[0] if K.ndim >= 1 else 0
    K = _matrix("gain", K, n, "feedback")
    ref = np.zeros(n) if reference is None else np.asarray(reference, dtype=float).ravel()
    if ref.shape != (n,) or not np.all(np.isfinite(ref)):
        raise ValueError(f"feedback(reference=...): expected {n} finite entries (got {np.asarray(reference).ravel().tolist()})")
    D = None if damping is None else _matrix("damping", damping, n, "feedback")
    return Force(n, gain=K, reference=ref, damping=D)


def damper(model, coefficients: dict) -> Force:
    """Linear dampers on named coordinates: Q_j = −c_j ẋ_j (``{"beta": 0.01}``). Only attitude and
    shape coordinates: a damper on r would act against the orbit itself."""
    n = model.n
    D = np.zeros((n, n))
    for name, c in dict(coefficients).items():
        if name not in model.coordinates[1:]:
            raise ValueError(f"damper(coefficients={{{name!r}: ...}}): {name!r} is not an attitude or shape "
                             f"coordinate of the model {model.coordinates[1:]!r}")
        c = float(c)
        if not (c >= 0 and np.isfinite(c)):
            raise ValueError(f"damper(coefficients={{{name!r}: {c!r}}}): a damping coefficient must be >= 0")
        i = model.coordinates.index(name)
        D[i, i] = c
    return Force(n, damping=D)


def compiled(function, n: int) -> Force:
    """A compiled callable force ``function(t, x, xdot, out)`` (a Numba ``@njit`` function of
    float t and float64 arrays of length n) on n coordinates; it writes Q into ``out``."""
    from numba.core.registry import CPUDispatcher

    if not isinstance(function, CPUDispatcher):
        raise ValueError(f"compiled(function={function!r}): expected a Numba @njit function f(t, x, xdot, out)")
    return Force(int(n), function=function)


def describe(force) -> str:
    """The run file's ``force`` attribute (what resume compares)."""
    return json.dumps(force.describe() if force is not None else {})
