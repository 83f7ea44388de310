"""atanh(x) − x without cancellation: a SymPy function with its derivative, and its scalar, NumPy,
series (normal forms) and CasADi forms — the edge terms of a polygon's exact potential."""

from __future__ import annotations

import functools
import math
import sys

import numpy as np

# also atanh_minus, the SymPy class, built on first access (module __getattr__)
__all__ = ["atanh_minus_scalar", "SMALL"]

SMALL = 0.5
# x³/3 + x⁵/5 + … + x⁶¹/61: below |x| = 0.5 the next term is < 1e-18 of the sum (above it, the
# difference atanh(x) − x loses at most 11 ulp)
_COEFFS = tuple(1.0 / (2 * k + 1) for k in range(1, 31))


def atanh_minus_scalar(x: float) -> float:
    """atanh(x) − x: the odd series below |x| = 0.5 (where the difference would lose up to 3/x² of
    its digits), the difference above (≤ 11 ulp lost at 0.5)."""
    if abs(x) < SMALL:
        x2 = x * x
        s = 0.0
        for c in _COEFFS[::-1]:
            s = c + x2 * s
        return x * x2 * s
    return math.atanh(x) - x


def _numpy(x):
    x = np.asarray(x, dtype=float)
    x2 = x * x
    s = np.zeros_like(x)
    for c in _COEFFS[::-1]:
        s = c + x2 * s
    small = np.abs(x) < SMALL
    with np.errstate(invalid="ignore", divide="ignore"):
        big = np.arctanh(np.where(small, 0.5, x)) - np.where(small, 0.5, x)
    out = np.where(small, x * x2 * s, big)
    return out[()] if out.ndim == 0 else out


def _any(x):
    """The implementation lambdify uses, whatever the argument: numbers and arrays, a truncated
    power series (normal forms) or a CasADi expression."""
    if isinstance(x, (int, float, np.floating, np.integer)):
        return atanh_minus_scalar(float(x))
    if isinstance(x, np.ndarray):
        return _numpy(x)
    mod = type(x).__module__
    if hasattr(x, "_powers_sum"):       # a truncated power series: its own module's form
        return sys.modules[mod].atanh_minus(x)
    if mod.startswith("casadi"):
        import casadi
        return casadi.atanh(x) - x
    return _numpy(x)


def __getattr__(name):
    # the SymPy class is built on first use (PEP 562): the warm path (kernels from the cache) imports
    # this module for its scalar form and must not import SymPy
    if name == "atanh_minus":
        return _sympy_class()
    raise AttributeError(name)


@functools.lru_cache(maxsize=1)
def _sympy_class():
    import sympy as sp

    class atanh_minus(sp.Function):
        """atanh(x) − x. Its derivative x²/(1 − x²) has no cancellation either."""

        nargs = 1
        _imp_ = staticmethod(_any)

        def fdiff(self, argindex=1):
            x = self.args[0]
            return x**2 / (1 - x**2)

        @classmethod
        def eval(cls, x):
            if x.is_zero:
                return sp.S.Zero
            if isinstance(x, sp.Float) and x._prec <= 53 and abs(float(x)) < 1:    # a double: the scalar form
                return sp.Float(atanh_minus_scalar(float(x)))
            if x.could_extract_minus_sign():
                return -cls(-x)
            return None

        def _eval_evalf(self, prec):
            import mpmath
            x = self.args[0]._eval_evalf(prec + 10)
            if x is None or not x.is_number or not x.is_real:
                return None
            xf = mpmath.mpf(x._mpf_) if isinstance(x, sp.Float) else mpmath.mpf(float(x))
            if abs(xf) >= 1:
                return (sp.atanh(x) - x)._eval_evalf(prec)
            # atanh(x) − x cancels ≈ 2·log₂(1/|x|) bits: work with that many more
            extra = int(2 * abs(mpmath.log(abs(xf), 2))) + 10 if xf else 0
            with mpmath.workprec(prec + extra):
                x = self.args[0]._eval_evalf(prec + extra)
                xf = mpmath.mpf(x._mpf_)
                v = mpmath.atanh(xf) - xf
            return sp.Float._new(v._mpf_, prec)

        def _eval_rewrite_as_atanh(self, x, **kwargs):
            return sp.atanh(x) - x

        def _latex(self, printer, exp=None):
            arg = printer._print(self.args[0])
            s = rf"\left(\operatorname{{atanh}}{{\left({arg} \right)}} - {arg}\right)"
            return s if exp is None else rf"{s}^{{{exp}}}"
    atanh_minus.__module__, atanh_minus.__qualname__ = __name__, "atanh_minus"
    return atanh_minus


def python_source() -> str:
    """``_atanhm`` for a generated kernel module (Numba)."""
    horner = "0.0"
    for c in _COEFFS[::-1]:
        horner = f"({c!r} + x2 * {horner})"
    return ("@njit(cache=True, inline='always')\n"
            "def _atanhm(x):\n"
            f"    if abs(x) < {SMALL!r}:\n"
            "        x2 = x * x\n"
            f"        return x * x2 * {horner}\n"
            "    return math.atanh(x) - x\n")
