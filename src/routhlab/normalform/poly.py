"""Truncated multivariate polynomials (power series) in 2n canonical variables.

A :class:`Poly` holds one coefficient vector per degree 0…order over the monomials of that
degree (graded, lexicographic inside a degree). Coefficients are float64, complex128 or,
for exact arithmetic, Python objects (:class:`fractions.Fraction` or :class:`QI`, the Gaussian
rationals). Products use precomputed index tables (monomial codes in base order+1 are
additive, so a product table is a vectorised ``searchsorted``); the Poisson bracket, Lie
derivative and Lie series exp(L_χ) are built from them. The same objects serve as truncated
power series: ``sin``, ``cos``, ``sqrt``, ``**`` and division accept a Poly with a non-zero
constant term, so a SymPy expression evaluated on Polys (``taylor``) gives its Taylor
expansion to ``order``.

Variables are ordered (q₁…qₙ, p₁…pₙ); {f, g} = Σ ∂f/∂qⱼ ∂g/∂pⱼ − ∂f/∂pⱼ ∂g/∂qⱼ.
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import lru_cache
from itertools import combinations_with_replacement

import numpy as np


class QI:
    """An exact Gaussian rational re + i·im (re, im Fractions)."""

    __slots__ = ("re", "im")

    def __init__(self, re=0, im=0):
        self.re = Fraction(re)
        self.im = Fraction(im)

    @staticmethod
    def _c(o):
        if isinstance(o, QI):
            return o
        if isinstance(o, (int, Fraction)):
            return QI(o, 0)
        return NotImplemented

    def __add__(self, o):
        o = QI._c(o)
        return NotImplemented if o is NotImplemented else QI(self.re + o.re, self.im + o.im)

    __radd__ = __add__

    def __sub__(self, o):
        o = QI._c(o)
        return NotImplemented if o is NotImplemented else QI(self.re - o.re, self.im - o.im)

    def __rsub__(self, o):
        o = QI._c(o)
        return NotImplemented if o is NotImplemented else QI(o.re - self.re, o.im - self.im)

    def __mul__(self, o):
        o = QI._c(o)
        if o is NotImplemented:
            return NotImplemented
        return QI(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)

    __rmul__ = __mul__

    def __truediv__(self, o):
        o = QI._c(o)
        if o is NotImplemented:
            return NotImplemented
        d = o.re * o.re + o.im * o.im
        if d == 0:
            raise ZeroDivisionError("QI division by zero")
        return QI((self.re * o.re + self.im * o.im) / d, (self.im * o.re - self.re * o.im) / d)

    def __rtruediv__(self, o):
        return QI._c(o) / self

    def __neg__(self):
        return QI(-self.re, -self.im)

    def __eq__(self, o):
        o = QI._c(o)
        return NotImplemented if o is NotImplemented else (self.re == o.re and self.im == o.im)

    def __hash__(self):
        return hash((self.re, self.im))

    def __bool__(self):
        return bool(self.re) or bool(self.im)

    def __complex__(self):
        return complex(float(self.re), float(self.im))

    def __abs__(self):
        return abs(complex(self))

    def conjugate(self):
        return QI(self.re, -self.im)

    def __repr__(self):
        if not self.im:
            return str(self.re)
        if not self.re:
            return f"{self.im}*I"
        return f"({self.re} + {self.im}*I)" if self.im > 0 else f"({self.re} - {-self.im}*I)"


I_EXACT = QI(0, 1)


# ---------------------------------------------------------------------------- ring
class Ring:
    """The monomials of degree ≤ ``order`` in ``nv`` variables, with product and derivative tables."""

    def __init__(self, nv: int, order: int):
        if nv < 1 or order < 0:
            raise ValueError(f"Ring(nv={nv}, order={order}): need nv ≥ 1 and order ≥ 0")
        self.nv, self.order = nv, order
        self.base = order + 1
        self.weights = self.base ** np.arange(nv - 1, -1, -1, dtype=np.int64)
        self.exps, self.codes = [], []
        for d in range(order + 1):
            e = np.zeros((math.comb(nv + d - 1, d), nv), dtype=np.int64)
            for k, combo in enumerate(combinations_with_replacement(range(nv), d)):
                for v in combo:
                    e[k, v] += 1
            c = e @ self.weights
            o = np.argsort(c)
            self.exps.append(e[o])
            self.codes.append(c[o])
        self.sizes = [len(c) for c in self.codes]
        self._mul: dict = {}
        self._diff: dict = {}

    def index(self, d: int, exponents) -> np.ndarray:
        e = np.atleast_2d(np.asarray(exponents, dtype=np.int64))
        return np.searchsorted(self.codes[d], e @ self.weights)

    def mul_table(self, da: int, db: int):
        key = (da, db)
        t = self._mul.get(key)
        if t is None:
            na, nb = self.sizes[da], self.sizes[db]
            ia = np.repeat(np.arange(na), nb)
            ib = np.tile(np.arange(nb), na)
            ic = np.searchsorted(self.codes[da + db], (self.codes[da][:, None] + self.codes[db][None, :]).ravel())
            t = (ia, ib, ic)
            self._mul[key] = t
        return t

    def diff_table(self, d: int, v: int):
        key = (d, v)
        t = self._diff.get(key)
        if t is None:
            e = self.exps[d]
            src = np.nonzero(e[:, v] > 0)[0]
            dst = np.searchsorted(self.codes[d - 1], self.codes[d][src] - self.weights[v])
            t = (src, dst, e[src, v].copy())
            self._diff[key] = t
        return t


@lru_cache(maxsize=32)
def ring(nv: int, order: int) -> Ring:
    return Ring(nv, order)


def _zero(dtype):
    return 0 if np.dtype(dtype) == object else np.dtype(dtype).type(0)


# ---------------------------------------------------------------------------- poly
class Poly:
    """A polynomial truncated at ``ring.order``: ``parts[d]`` is the degree-d coefficient vector or None."""

    __slots__ = ("ring", "parts", "dtype")
    __array_priority__ = 100

    def __init__(self, R: Ring, parts=None, dtype=float):
        self.ring = R
        self.dtype = np.dtype(dtype)
        self.parts = list(parts) if parts is not None else [None] * (R.order + 1)
        if len(self.parts) != R.order + 1:
            raise ValueError("Poly: one entry per degree 0…order is required")

    # ----- construction
    @classmethod
    def zero(cls, R: Ring, dtype=float) -> "Poly":
        return cls(R, None, dtype)

    @classmethod
    def constant(cls, R: Ring, c, dtype=None) -> "Poly":
        dtype = dtype if dtype is not None else _dtype_of(c)
        out = cls(R, None, dtype)
        out.parts[0] = np.array([c], dtype=dtype)
        return out

    @classmethod
    def variable(cls, R: Ring, v: int, dtype=float, coefficient=1) -> "Poly":
        out = cls(R, None, dtype)
        if R.order >= 1:
            a = np.zeros(R.sizes[1], dtype=dtype)
            if a.dtype == object:
                a[:] = 0
            a[R.nv - 1 - v] = coefficient  # degree-1 codes sort as x_{nv-1}, …, x_0
            out.parts[1] = a
        return out

    @classmethod
    def linear(cls, R: Ring, coefficients, constant=0, dtype=None) -> "Poly":
        """c₀ + Σ cᵥ xᵥ."""
        coefficients = list(coefficients)
        dtype = dtype if dtype is not None else np.result_type(*[_dtype_of(c) for c in coefficients + [constant]])
        out = cls.constant(R, constant, dtype)
        if R.order >= 1:
            a = np.zeros(R.sizes[1], dtype=dtype)
            if a.dtype == object:
                a[:] = 0
            for v, c in enumerate(coefficients):
                a[R.nv - 1 - v] = c
            out.parts[1] = a
        return out

    @classmethod
    def from_terms(cls, R: Ring, terms: dict, dtype=None) -> "Poly":
        """From {exponent tuple: coefficient}; terms above the order are dropped."""
        vals = list(terms.values())
        dtype = dtype if dtype is not None else (np.result_type(*[_dtype_of(c) for c in vals]) if vals else float)
        out = cls(R, None, dtype)
        for e, c in terms.items():
            if len(e) != R.nv:
                raise ValueError(f"Poly.from_terms: exponent {e} has {len(e)} entries, the ring has {R.nv} variables")
            d = int(sum(e))
            if d > R.order:
                continue
            out._ensure(d)[R.index(d, e)[0]] += c
        return out

    def _ensure(self, d: int) -> np.ndarray:
        if self.parts[d] is None:
            a = np.zeros(self.ring.sizes[d], dtype=self.dtype)
            if self.dtype == object:
                a[:] = 0
            self.parts[d] = a
        return self.parts[d]

    def copy(self) -> "Poly":
        return Poly(self.ring, [None if p is None else p.copy() for p in self.parts], self.dtype)

    def astype(self, dtype) -> "Poly":
        dtype = np.dtype(dtype)
        if dtype == self.dtype:
            return self
        conv = []
        for p in self.parts:
            if p is None:
                conv.append(None)
            elif self.dtype == object:
                conv.append(np.array([complex(c) if dtype.kind == "c" else float(c) for c in p], dtype=dtype))
            else:
                conv.append(p.astype(dtype))
        return Poly(self.ring, conv, dtype)

    # ----- inspection
    def homogeneous(self, d: int) -> "Poly":
        out = Poly(self.ring, None, self.dtype)
        if 0 <= d <= self.ring.order and self.parts[d] is not None:
            out.parts[d] = self.parts[d].copy()
        return out

    def truncate(self, maxdeg: int, mindeg: int = 0) -> "Poly":
        return Poly(self.ring, [p if mindeg <= d <= maxdeg else None for d, p in enumerate(self.parts)], self.dtype)

    def degrees(self) -> list[int]:
        return [d for d, p in enumerate(self.parts) if p is not None and _any(p)]

    def low_degree(self) -> int | None:
        ds = self.degrees()
        return ds[0] if ds else None

    def terms(self, tol: float = 0.0) -> dict:
        """{exponent tuple: coefficient} of the non-zero terms (|c| > tol)."""
        out = {}
        for d, p in enumerate(self.parts):
            if p is None:
                continue
            for k in np.nonzero(_nonzero(p, tol))[0]:
                out[tuple(int(v) for v in self.ring.exps[d][k])] = p[k]
        return out

    def norm(self, d: int | None = None) -> float:
        """Max |coefficient| (of degree d, or of all)."""
        parts = self.parts if d is None else [self.parts[d]]
        vals = [float(np.max(np.abs(np.asarray(p, dtype=complex)))) for p in parts if p is not None and len(p)]
        return max(vals) if vals else 0.0

    def constant_term(self):
        return _zero(self.dtype) if self.parts[0] is None else self.parts[0][0]

    def __call__(self, points) -> np.ndarray:
        """Evaluate at points of shape (..., nv) (floating point)."""
        z = np.asarray(points)
        if z.shape[-1] != self.ring.nv:
            raise ValueError(f"Poly(points): points need {self.ring.nv} coordinates in the last axis (got shape {z.shape})")
        flat = z.reshape(-1, self.ring.nv)
        total = np.zeros(flat.shape[0], dtype=complex if (self.dtype.kind == "c" or self.dtype == object or np.iscomplexobj(z)) else float)
        for d, p in enumerate(self.parts):
            if p is None:
                continue
            c = np.asarray(p, dtype=complex) if self.dtype == object else p
            mon = np.prod(flat[:, None, :] ** self.ring.exps[d][None, :, :], axis=2)
            total = total + mon @ c
        return total.reshape(z.shape[:-1])

    # ----- arithmetic
    def _coerce(self, o):
        if isinstance(o, Poly):
            if o.ring is not self.ring:
                raise ValueError("Poly: operands belong to different rings")
            return o
        return Poly.constant(self.ring, o, np.result_type(self.dtype, _dtype_of(o)))

    def __add__(self, o) -> "Poly":
        o = self._coerce(o)
        dt = np.result_type(self.dtype, o.dtype)
        parts = []
        for a, b in zip(self.parts, o.parts):
            if a is None:
                parts.append(None if b is None else b.astype(dt))
            elif b is None:
                parts.append(a.astype(dt))
            else:
                parts.append(a.astype(dt) + b.astype(dt))
        return Poly(self.ring, parts, dt)

    __radd__ = __add__

    def __neg__(self) -> "Poly":
        return Poly(self.ring, [None if p is None else -p for p in self.parts], self.dtype)

    def __sub__(self, o) -> "Poly":
        return self + (-self._coerce(o))

    def __rsub__(self, o) -> "Poly":
        return self._coerce(o) - self

    def scale(self, c) -> "Poly":
        dt = np.result_type(self.dtype, _dtype_of(c))
        return Poly(self.ring, [None if p is None else p.astype(dt) * c for p in self.parts], dt)

    def __mul__(self, o) -> "Poly":
        if not isinstance(o, Poly):
            return self.scale(o)
        return self.mul(o)

    __rmul__ = __mul__

    def mul(self, o: "Poly", maxdeg: int | None = None) -> "Poly":
        R = self.ring
        top = R.order if maxdeg is None else min(maxdeg, R.order)
        dt = np.result_type(self.dtype, o.dtype)
        out = Poly(R, None, dt)
        da_list = [d for d, p in enumerate(self.parts) if p is not None]
        db_list = [d for d, p in enumerate(o.parts) if p is not None]
        for da in da_list:
            a = self.parts[da]
            for db in db_list:
                if da + db > top:
                    continue
                b = o.parts[db]
                ia, ib, ic = R.mul_table(da, db)
                prod = _accumulate(a[ia].astype(dt) * b[ib].astype(dt), ic, R.sizes[da + db], dt)
                d = da + db
                out.parts[d] = prod if out.parts[d] is None else out.parts[d] + prod
        return out

    def diff(self, v: int) -> "Poly":
        R = self.ring
        out = Poly(R, None, self.dtype)
        for d in range(1, R.order + 1):
            p = self.parts[d]
            if p is None:
                continue
            src, dst, f = R.diff_table(d, v)
            a = np.zeros(R.sizes[d - 1], dtype=self.dtype)
            if self.dtype == object:
                a[:] = 0
            a[dst] = p[src] * (f if self.dtype != object else np.array([int(x) for x in f], dtype=object))
            out.parts[d - 1] = a
        return out

    def bracket(self, o: "Poly", maxdeg: int | None = None) -> "Poly":
        """{self, o} = Σ ∂self/∂qⱼ ∂o/∂pⱼ − ∂self/∂pⱼ ∂o/∂qⱼ."""
        n = self.ring.nv // 2
        out = None
        for j in range(n):
            t = self.diff(j).mul(o.diff(n + j), maxdeg) - self.diff(n + j).mul(o.diff(j), maxdeg)
            out = t if out is None else out + t
        return out

    def lie_series(self, chi: "Poly") -> "Poly":
        """exp(L_χ) self = self + {self, χ} + ½{{self, χ}, χ} + …, truncated at the order.

        This is self ∘ φ, φ the time-one flow of the Hamiltonian χ (χ must have no terms
        of degree < 3, so the series terminates).
        """
        low = chi.low_degree()
        if low is None:
            return self.copy()
        if low < 3:
            raise ValueError(f"lie_series(chi=...): the generator must start at degree ≥ 3 (starts at {low})")
        out = self.copy()
        term = self
        k = 1
        while True:
            term = term.bracket(chi)
            if term.low_degree() is None:
                break
            term = term.scale(Fraction(1, k) if self.dtype == object or chi.dtype == object else 1.0 / k)
            out = out + term
            k += 1
        return out

    # ----- power series functions (constant term must be usable)
    def _split(self):
        c = self.constant_term()
        d = self.copy()
        d.parts[0] = None
        return c, d

    def _powers_sum(self, coeffs) -> "Poly":
        """Σ_k coeffs[k] δᵏ with δ = self − constant (coeffs as a list, k = 0…order)."""
        _, d = self._split()
        out = Poly.constant(self.ring, coeffs[0], np.result_type(self.dtype, _dtype_of(coeffs[0])))
        pw = None
        for k in range(1, self.ring.order + 1):
            pw = d if pw is None else pw.mul(d)
            if pw.low_degree() is None:
                break
            out = out + pw.scale(coeffs[k])
        return out

    def reciprocal(self) -> "Poly":
        c, _ = self._split()
        if not c:
            raise ZeroDivisionError("Poly.reciprocal: the constant term is zero (the series is not invertible)")
        N = self.ring.order
        return self._powers_sum([(-1) ** k / c ** (k + 1) if self.dtype == object else (-1.0) ** k / c ** (k + 1)
                                 for k in range(N + 1)])

    def __truediv__(self, o) -> "Poly":
        if isinstance(o, Poly):
            return self.mul(o.reciprocal())
        return self.scale(Fraction(1) / o if self.dtype == object and isinstance(o, (int, Fraction, QI)) else 1.0 / o)

    def __rtruediv__(self, o) -> "Poly":
        return self.reciprocal().scale(o)

    def __pow__(self, e) -> "Poly":
        if isinstance(e, (int, np.integer)) or (isinstance(e, float) and e.is_integer() and abs(e) < 64):
            e = int(e)
            if e < 0:
                return self.reciprocal() ** (-e)
            out = Poly.constant(self.ring, 1 if self.dtype == object else 1.0, self.dtype)
            base = self
            while e:
                if e & 1:
                    out = out.mul(base)
                e >>= 1
                if e:
                    base = base.mul(base)
            return out
        e = float(e)
        c, _ = self._split()
        c = complex(c) if self.dtype.kind == "c" else float(c)
        if self.dtype.kind != "c" and not c > 0:
            raise ValueError(f"Poly ** {e}: the constant term must be positive (got {c})")
        N = self.ring.order
        coeffs, binom = [], 1.0
        for k in range(N + 1):
            coeffs.append(binom * c ** (e - k))
            binom *= (e - k) / (k + 1)
        return self._powers_sum(coeffs)

    def real(self) -> "Poly":
        """The real parts (a C-real series in real variables; imaginary rounding dropped)."""
        return Poly(self.ring, [None if p is None else np.asarray(p, dtype=complex).real.astype(float)
                                for p in self.parts], float)

    def __repr__(self):
        t = self.terms()
        return f"Poly(nv={self.ring.nv}, order={self.ring.order}, {len(t)} terms)"


def _dtype_of(c):
    if isinstance(c, (QI, Fraction)):
        return np.dtype(object)
    if isinstance(c, (complex, np.complexfloating)):
        return np.dtype(complex)
    if isinstance(c, (int, np.integer)):
        return np.dtype(float)
    return np.asarray(c).dtype if not isinstance(c, float) else np.dtype(float)


def _any(p) -> bool:
    if p.dtype == object:
        return any(bool(c) for c in p)
    return bool(np.any(p != 0))


def _nonzero(p, tol):
    if p.dtype == object:
        return np.array([bool(c) and (tol == 0 or abs(complex(c)) > tol) for c in p], dtype=bool)
    return np.abs(p) > tol


def _accumulate(w, ic, n, dt):
    if dt == object:
        out = np.zeros(n, dtype=object)
        out[:] = 0
        np.add.at(out, ic, w)
        return out
    if dt.kind == "c":
        return np.bincount(ic, weights=w.real, minlength=n) + 1j * np.bincount(ic, weights=w.imag, minlength=n)
    return np.bincount(ic, weights=w, minlength=n)


# ---------------------------------------------------------------------------- functions
def _trig(f, shift: int):
    """sin (shift 0) or cos (shift 1) of a series: the k-th derivative at the constant term is
    the (k + shift)-th entry of the cycle sin, cos, −sin, −cos."""
    c, _ = f._split()
    c = c.real if isinstance(c, complex) else float(c)
    s, co = math.sin(c), math.cos(c)
    cycle = (s, co, -s, -co)
    return f._powers_sum([cycle[(k + shift) % 4] / math.factorial(k) for k in range(f.ring.order + 1)])


def sin(f):
    return _trig(f, 0) if isinstance(f, Poly) else math.sin(f)


def cos(f):
    return _trig(f, 1) if isinstance(f, Poly) else math.cos(f)


def sqrt(f):
    if not isinstance(f, Poly):
        return math.sqrt(f)
    return f ** 0.5


def exp(f):
    if not isinstance(f, Poly):
        return math.exp(f)
    c, _ = f._split()
    e = math.exp(float(c))
    return f._powers_sum([e / math.factorial(k) for k in range(f.ring.order + 1)])


def atanh(f):
    """atanh of a series: with c its constant term, d/du atanh = ½(1/(1−u) + 1/(1+u)), so the k-th
    Taylor coefficient at c is ½((1−c)^−k + (−1)^(k−1)(1+c)^−k)/k."""
    if not isinstance(f, Poly):
        return math.atanh(f)
    c, _ = f._split()
    c = float(c.real if isinstance(c, complex) else c)
    coeffs = [math.atanh(c)] + [0.5 * ((1 - c) ** -k + (-1) ** (k - 1) * (1 + c) ** -k) / k
                                for k in range(1, f.ring.order + 1)]
    return f._powers_sum(coeffs)


def atanh_minus(f):
    """atanh(u) − u of a series (the polygon's edge terms, mechanics/special.py): atanh's coefficients
    with the constant and linear ones taken without cancellation, g(c) and c²/(1 − c²)."""
    from ..mechanics.special import atanh_minus_scalar
    if not isinstance(f, Poly):
        return atanh_minus_scalar(f)
    c, _ = f._split()
    c = float(c.real if isinstance(c, complex) else c)
    coeffs = [atanh_minus_scalar(c), c * c / (1 - c * c)] + [0.5 * ((1 - c) ** -k + (-1) ** (k - 1) * (1 + c) ** -k) / k
                                                          for k in range(2, f.ring.order + 1)]
    return f._powers_sum(coeffs[:f.ring.order + 1])


TPS_FUNCTIONS = {"sin": sin, "cos": cos, "sqrt": sqrt, "exp": exp, "atanh": atanh, "atanh_minus": atanh_minus}


def compose_linear(f: Poly, L, dtype=None) -> Poly:
    """f(L w) as a polynomial in w (L an nv×nv matrix; object entries allowed for exact maps)."""
    R = f.ring
    L = np.asarray(L, dtype=object if (f.dtype == object and np.asarray(L).dtype == object) else None)
    if L.shape != (R.nv, R.nv):
        raise ValueError(f"compose_linear(L=...): L must be {R.nv}×{R.nv} (got {L.shape})")
    exact = f.dtype == object and L.dtype == object
    dt = np.dtype(object) if exact else np.result_type(f.dtype if f.dtype != object else complex, L.dtype,
                                                        dtype or float)
    out = Poly(R, None, dt)
    if f.parts[0] is not None:
        out.parts[0] = f.parts[0].astype(dt) if not exact else f.parts[0].copy()
    top = max(f.degrees() or [0])
    if top == 0:
        return out
    # image matrices M_d (rows: monomials of degree d in z, columns: monomials of degree d in w)
    M1 = np.zeros((R.sizes[1], R.sizes[1]), dtype=dt)
    if exact:
        M1[:] = 0
    for v in range(R.nv):
        for u in range(R.nv):
            M1[R.nv - 1 - v, R.nv - 1 - u] = L[v, u]
    M = M1
    for d in range(1, top + 1):
        if d > 1:
            e = R.exps[d]
            first = np.argmax(e > 0, axis=1)
            parent = R.index(d - 1, e - np.eye(R.nv, dtype=np.int64)[first])
            ia, ib, ic = R.mul_table(d - 1, 1)
            new = np.zeros((R.sizes[d], R.sizes[d]), dtype=dt)
            if exact:
                new[:] = 0
            for v in range(R.nv):
                rows = np.nonzero(first == v)[0]
                if not len(rows):
                    continue
                lv = M1[R.nv - 1 - v]                         # image of z_v (degree-1 coefficients)
                if exact:
                    for r in rows:
                        acc = np.zeros(R.sizes[d], dtype=object)
                        acc[:] = 0
                        np.add.at(acc, ic, M[parent[r]][ia] * lv[ib])
                        new[r] = acc
                else:
                    import scipy.sparse as sps
                    A = sps.csr_matrix((lv[ib], (ia, ic)), shape=(R.sizes[d - 1], R.sizes[d]))
                    new[rows] = (A.T @ M[parent[rows]].T).T
            M = new
        c = f.parts[d]
        if c is not None:
            out.parts[d] = (c.astype(dt) if not exact else c) @ M
    return out


def compose(f: Poly, args: list) -> Poly:
    """f(args₀, …) with Poly arguments of the same ring (any degrees; meant for small rings)."""
    R = f.ring
    if len(args) != R.nv:
        raise ValueError(f"compose(args=...): need {R.nv} arguments (got {len(args)})")
    dt = np.result_type(f.dtype, *[a.dtype for a in args])
    top = max(f.degrees() or [0])
    powers = []
    for a in args:
        pw = [Poly.constant(R, 1.0, dt)]
        for _ in range(top):
            pw.append(pw[-1].mul(a))
        powers.append(pw)
    out = Poly.zero(R, dt)
    for e, c in f.terms().items():
        t = None
        for v, k in enumerate(e):
            if k:
                t = powers[v][k] if t is None else t.mul(powers[v][k])
        out = out + (Poly.constant(R, c, dt) if t is None else t.scale(c))
    return out
