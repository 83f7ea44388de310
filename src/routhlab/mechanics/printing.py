"""SymPy printers for the generated kernels (Python for Numba, C for the benchmark)."""

from __future__ import annotations

__all__ = ["python_printer", "c_printer"]


def python_printer():
    """SymPy's Python printer, with half-integer powers as products of sqrt (x**(3/2) is a
    generic pow call: ~30 ns; x*sqrt(x) is 4 ns) — the gravity terms of every model."""
    import sympy as sp
    from sympy.printing.pycode import PythonCodePrinter

    class P(PythonCodePrinter):
        def _print_Pow(self, expr, rational=False):
            b, e = expr.base, expr.exp
            if isinstance(e, sp.Rational) and e.q == 2 and abs(e.p) in (1, 3, 5):
                base = self.parenthesize(b, 100)
                root = f"math.sqrt({self._print(b)})"
                k = (abs(e.p) - 1) // 2
                pos = "*".join([base] * k + [root])
                return f"(1.0/({pos}))" if e.p < 0 else f"({pos})"
            return super()._print_Pow(expr, rational=rational)

        def _print_atanh_minus(self, expr):      # defined in every generated module (mechanics/special.py)
            return f"_atanhm({self._print(expr.args[0])})"
    return P({"fully_qualified_modules": True, "standard": "python3"})


def c_printer():
    """SymPy's C99 printer with the same half-integer powers and x² as a product."""
    import sympy as sp
    from sympy.printing.c import C99CodePrinter

    class CP(C99CodePrinter):
        def _print_Pow(self, expr):
            b, e = expr.base, expr.exp
            if isinstance(e, sp.Rational) and e.q == 2 and abs(e.p) in (1, 3, 5):
                base = self.parenthesize(b, 100)
                k = (abs(e.p) - 1) // 2
                pos = "*".join([base] * k + [f"sqrt({self._print(b)})"])
                return f"(1.0/({pos}))" if e.p < 0 else f"({pos})"
            if e == 2:
                base = self.parenthesize(b, 100)
                return f"({base}*{base})"
            return super()._print_Pow(expr)

        def _print_atanh_minus(self, expr):      # inline: the series below |x| = SMALL, the difference above
            from .special import _COEFFS, SMALL
            u = f"({self._print(expr.args[0])})"
            horner = "0.0"
            for c in _COEFFS[::-1]:
                horner = f"({c!r} + {u}*{u}*{horner})"
            return f"(fabs({u}) < {SMALL!r} ? {u}*{u}*{u}*{horner} : atanh({u}) - {u})"
    return CP()
