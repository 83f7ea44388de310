"""A memo for Numba's typing of scalar operator, math and NumPy calls, which makes compiling the generated
kernels faster and changes nothing in what is compiled.

Numba types every ``a * b`` of the generated straight-line kernels afresh: ``resolve_function_type``
tries each typing template of ``operator.mul`` in turn (the array ones match NumPy ufunc loops first),
about 0.5 ms a call, with no cache (its dispatchers have one; builtin functions do not). The answer
depends only on the function and the argument types, so this module remembers it per typing context,
for functions of the ``operator``, ``math``, ``builtins`` and ``numpy`` modules called with numbers,
booleans, arrays, None or tuples of these and no keywords, whose typing templates are Numba's own
(not ``@overload`` ones: there Numba records an implementation key per typing, and a memo would skip
the record). Measured (session 14, 2 cores, ``bench/bench_compile.py``, without and with it): a first
``simulate`` of the hinge-mass pair from an empty cache, midpoint 19.6 → 17.7 s (1.10×), gauss8 24.2 →
22.8 s (1.06×: its compile is mostly LLVM's), with bitwise equal results.

Installed by ``mechanics/codegen.py`` on import, for the Numba versions it was measured on; elsewhere
it is not installed (slower, not wrong). ``tests/test_codegen.py::test_a_fresh_cache_derives_and_
compiles_from_scratch`` compiles a model from scratch without it and compares, bit for bit, with the
suite's kernels compiled with it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["install", "uninstall", "installed"]

#: the Numba versions (major, minor) it was measured on
VERSIONS = ((0, 68),)
_MODULES = {"_operator", "operator", "math", "builtins", "numpy"}
_ORIGINAL = []


def _argument_ok(a, types) -> bool:
    return isinstance(a, (types.Number, types.Boolean, types.Array, types.NoneType)) or \
        (isinstance(a, types.BaseTuple) and all(_argument_ok(e, types) for e in a))


def install() -> bool:
    """Install the memo (once); False where this Numba is not one of VERSIONS."""
    import numba
    from numba.core import types
    from numba.core.typing import context

    if _ORIGINAL:
        return True
    if tuple(int(v) for v in numba.__version__.split(".")[:2]) not in VERSIONS:
        return False
    original = context.BaseContext.resolve_function_type

    def resolve_function_type(self, func, args, kws):
        if not kws and isinstance(func, types.Function) and all(_argument_ok(a, types) for a in args) and \
                not any(hasattr(t, "_overload_func") for t in func.templates):
            key = func.typing_key
            module = "numpy" if isinstance(key, np.ufunc) else getattr(key, "__module__", None)
            if module in _MODULES:
                memo = self.__dict__.setdefault("_routhlab_typing_memo", {})
                k = (func, args)
                if k in memo:
                    return memo[k]
                res = original(self, func, args, kws)
                if res is not None:         # failures are not remembered: Numba replays them itself
                    memo[k] = res
                return res
        return original(self, func, args, kws)

    _ORIGINAL.append(original)
    context.BaseContext.resolve_function_type = resolve_function_type
    return True


def uninstall() -> None:
    """Restore Numba's own typing (the memos already filled stay in their contexts, unused)."""
    from numba.core.typing import context

    if _ORIGINAL:
        context.BaseContext.resolve_function_type = _ORIGINAL.pop()


def installed() -> bool:
    return bool(_ORIGINAL)
