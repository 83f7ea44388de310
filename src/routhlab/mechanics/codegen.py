"""A model's compiled kernels: generated primitives plus the generic kernel files, cached on disk.

For each model structure one Python module of Numba kernels is written into the cache directory
(``$ROUTHLAB_CACHE``, else ``$XDG_CACHE_HOME/routhlab``, else ``~/.cache/routhlab``):

* generated, model-specific: the primitives (metric blocks and their derivatives, V and its
  derivatives, squared radii), each CSE'd, and the straight-line step kernels of
  ``scalarstep.py`` (named and documented in ``primitives.py``);
* then, verbatim, every generic kernel file of the tree — ``mechanics/kernels/*.py`` (linear
  algebra, the reduced quantities) and ``integrators/kernels/*.py`` (the scheme pages, the
  stopping rule, the forces, the workspace) — each under a marker line naming its path, so a
  traceback's line in the cached module maps back to the file and line in the tree
  (:func:`source_location`); a template file (``integrators/kernels/driver.py``: the Newton
  driver and the loop) once per scheme page, its ``SCHEME`` renamed (no run-time dispatch).

The cache key hashes every file that can determine the module (all of ``mechanics/``,
``model/`` and the kernel files) and the versions of SymPy, Numba and NumPy: an edit or an
upgrade never loads a stale module. The module's first line is the SHA-256 of the rest, checked
before every import: an empty, truncated or edited file is regenerated (with Numba's machine
code for it), never used. Numba's own cache (``cache=True``) stores the machine code beside it,
so a second process neither derives nor compiles. Files are written atomically (temporary file +
rename) with the umask's permissions.

Reduced quantities are assembled numerically from exact primitives rather than derived as
closed rational functions: the result is the same to rounding, derivation stays cheap for long
chains, and the reduced metric is never differentiated symbolically as a whole.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import os
import re
import sys
import tempfile
from functools import lru_cache
from pathlib import Path
from types import ModuleType

from ..model.core import Model
from . import scalarstep, typing_memo
from .printing import python_printer
from .special import python_source as special_source

typing_memo.install()       # faster compiles of the same code (typing_memo.py)

__all__ = ["cache_dir", "kernel_module", "kernel_variant", "generate_source", "kernel_sources", "source_location",
           "CODEGEN_VERSION"]

CODEGEN_VERSION = "30"

_PACKAGE = Path(__file__).resolve().parent.parent
#: the generic kernel folders, compiled into every model's module in this order
KERNEL_DIRS = ("mechanics/kernels", "integrators/kernels")
#: the folders whose every file may determine the generated source: the generator, the symbolic
#: derivation, the printers and scalar emitters (mechanics/), the model (model/), the kernel files.
#: Hashed whole — over-inclusive on purpose: an unrelated edit costs one recompilation, a missed one
#: would load a stale module (tests/test_codegen.py checks every module the generator imports is here)
_GENERATOR_DIRS = ("mechanics", "model", "integrators/kernels")
#: the libraries whose versions change the generated text (SymPy's CSE and printers) or the code (Numba)
_GENERATOR_LIBRARIES = ("sympy", "numba", "numpy")
_MARKER = "# ==== routhlab kernel source: "
_CHECKSUM = "# routhlab kernel checksum sha256: "


def kernel_sources(dirs=KERNEL_DIRS) -> list[Path]:
    """The generic kernel files, in the order they are compiled."""
    return [f for d in dirs for f in sorted((_PACKAGE / d).glob("*.py")) if f.name != "__init__.py"]


def generator_files() -> list[Path]:
    """Every file hashed into the cache key."""
    return sorted({f for d in _GENERATOR_DIRS for f in (_PACKAGE / d).rglob("*.py")})


@lru_cache(maxsize=1)
def _source_hash() -> str:
    from importlib.metadata import PackageNotFoundError, version

    h = hashlib.sha256()
    for f in generator_files():
        h.update(f.relative_to(_PACKAGE).as_posix().encode())
        h.update(f.read_bytes())
    for lib in _GENERATOR_LIBRARIES:
        try:
            h.update(f"{lib}=={version(lib)}".encode())
        except PackageNotFoundError:        # pragma: no cover - a core dependency
            h.update(lib.encode())
    return h.hexdigest()[:12]


def _checksum(body: str) -> str:
    return hashlib.sha256(body.encode()).hexdigest()


def _verified(path: Path) -> bool:
    """True when the cached module's first line carries the checksum of the rest (an empty,
    truncated or edited file is not)."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return False
    first, _, body = text.partition("\n")
    return first == _CHECKSUM + _checksum(body)


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename (never half a file), with the
    permissions a plain ``open`` would give (mkstemp's 0600 widened to 0666 & ~umask). The same as
    ``routhlab.integrity.write_atomic``, kept here because everything this module imports is hashed into
    the cache key (tests/test_codegen.py)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _write_module(path: Path, src: str) -> None:
    """Write a kernel module with its checksum line, atomically, after dropping Numba's machine code
    for the file's old text (so that nothing compiled from it is reused)."""
    for stale in (path.parent / "__pycache__").glob(f"{path.stem}.*"):
        stale.unlink(missing_ok=True)
    write_atomic(path, f"{_CHECKSUM}{_checksum(src)}\n{src}")


def source_location(path, line: int) -> tuple[str, int]:
    """Map a line of a generated kernel module back to (file in the tree, line) — for the
    generic kernels; a generated primitive maps to the module itself."""
    lines = Path(path).read_text().splitlines()
    for i in range(min(line, len(lines)) - 1, -1, -1):
        if lines[i].startswith(_MARKER):
            return lines[i][len(_MARKER):], line - i - 1
    return str(path), line


def cache_dir() -> Path:
    """Where generated kernels live."""
    root = os.environ.get("ROUTHLAB_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "routhlab"


def _module_key(model: Model) -> str:
    """Structure, generator version, a hash of every source file behind the module, version."""
    from .. import __version__

    return f"{model.structure_key}-{CODEGEN_VERSION}-{_source_hash()}-{__version__.replace('.', '_')}"


def _fn(name: str, args: str, targets: list[str], exprs: list, sub: dict, ret: str | None = None) -> str:
    import sympy as sp

    printer = python_printer()
    exprs = [sp.sympify(e).xreplace(sub) for e in exprs]
    reps, red = sp.cse(exprs, symbols=sp.numbered_symbols("_t"), order="none")
    lines = ["@njit(cache=True, nogil=True)", f"def {name}({args}):"]
    body = []
    for s, e in reps:
        body.append(f"    {s} = {printer.doprint(e)}")
    for t, e in zip(targets, red):
        body.append(f"    {t} = {printer.doprint(e)}")
    if ret is not None:
        body.append(f"    return {ret}")
    if not body:
        body.append("    pass")
    return "\n".join(lines + ["{unpack}"] + body) + "\n"


#: the largest model size (number of reduced coordinates) given the straight-line step kernels
SCALAR_MAX_N = 4

_SCALAR_FALLBACK = """@njit(cache=True, nogil=True)
def step_discrete_routh_s(x, y, nu, P, p, dt, tol, maxit, work):
    return -1, 0, 0.0       # not generated for N > 4 (SCALAR is False): the generic step runs


@njit(cache=True, nogil=True)
def step_midpoint_s(x, y, nu, P, p, dt, tol, maxit, work):
    return -1, 0, 0.0


@njit(cache=True, nogil=True)
def step_discrete_routh_fs(x, y, nu, acc, t, P, p, dt, tol, maxit, work, kind, T, U, K, D, ref, xf, vf, Q, Qx, Qv, tmp):
    return -1, 0, 0.0


@njit(cache=True, nogil=True)
def step_midpoint_fs(x, y, nu, acc, t, P, p, dt, tol, maxit, work, kind, T, U, K, D, ref, xf, vf, Q, Qx, Qv, tmp):
    return -1, 0, 0.0


@njit(cache=True, nogil=True)
def point_terms_s(X, V, i, P, p, out):
    return np.nan           # not generated for N > 4: the pages call the generic point_terms
"""


#: a kernel file with this line is a template, compiled once per scheme page: every ``SCHEME`` in
#: it becomes the page's name (integrators/kernels/driver.py)
TEMPLATE_LINE = "# routhlab: instantiated per scheme"
#: the flag of the forced kernels (integrators/kernels/forces.py): each scheme page, and the template
#: for it, is compiled once with FORCED False (``<name>_…``) and once with FORCED True (``<name>_forced_…``)
FORCED_FLAG = re.compile(r"^(?!\s*from .* import ).*?\bFORCED\b", re.M)


def _set_forced(text: str, flag: str) -> str:
    """``FORCED`` → ``flag`` everywhere but in import lines (the pages import the name for linters)."""
    while FORCED_FLAG.search(text):
        text = FORCED_FLAG.sub(lambda m: re.sub(r"\bFORCED\b", flag, m.group(0), count=1), text)
    return text


def _forced_page(name: str, text: str) -> str:
    """The page's text with FORCED True and each function it defines renamed, ``<name>_x`` to
    ``<name>_forced_x`` (any other ``f`` to ``f_forced``)."""
    for fn in re.findall(r"^def (\w+)\(", text, re.M):
        new = f"{name}_forced_{fn[len(name) + 1:]}" if fn.startswith(name + "_") else f"{fn}_forced"
        text = re.sub(rf"\b{fn}\b", new, text)
    return _set_forced(text, "True")


#: the option that compiles a function without reference counting (the stepping functions: they
#: allocate nothing; numba's refcount pruning left an incref/decref pair on every array they
#: handle, which cost the Trapezoid step 3.3 µs instead of 0.73 and gauss8 7.3 µs instead of 5.0,
#: measured). A private numba option: where numba does not take it, it is dropped (slower, not wrong).
NO_NRT = ", _nrt=False"


@functools.lru_cache(maxsize=None)
def _no_nrt_supported() -> bool:
    import numba
    import numpy as np
    try:
        numba.njit(_nrt=False)(lambda a: a[0])(np.zeros(1))
        return True
    except Exception:       # an unknown option (a numba without it)
        return False


def _kernel_text(dirs=KERNEL_DIRS) -> str:
    files = [(f, f.read_text()) for f in kernel_sources(dirs)]
    # a scheme page is a kernel file that defines <name>_prepare (integrators/kernels/driver.py)
    pages = {f: m.group(1) for f, t in files if (m := re.search(r"^def (\w+)_prepare\(", t, re.M))}
    schemes = sorted(pages.values())
    parts = []
    for f, text in files:
        rel = f.relative_to(_PACKAGE.parent).as_posix()
        if TEMPLATE_LINE in text:
            for sch in schemes:
                for tag, flag in ((sch, "False"), (f"{sch}_forced", "True")):
                    parts.append(f"{_MARKER}{rel} [SCHEME = {tag}]\n{_set_forced(text.replace('SCHEME', tag), flag)}")
        elif f in pages:
            parts.append(f"{_MARKER}{rel}\n{_set_forced(text, 'False')}")
            parts.append(f"{_MARKER}{rel} [FORCED]\n{_forced_page(pages[f], text)}")
        else:
            parts.append(f"{_MARKER}{rel}\n{text}")
    text = "\n".join(parts)
    return text if _no_nrt_supported() else text.replace(NO_NRT, "")


def generate_source(model: Model, symbolic=None) -> str:
    """The Python source of the kernel module for ``model``."""
    import sympy as sp

    from .symbolic import derive

    S = symbolic if symbolic is not None else derive(model)
    n = len(S.x)
    xs = [sp.Symbol(f"_x{i}") for i in range(n)]
    sub = dict(zip(S.x, xs))
    for k, sym in enumerate(S.slot_symbols):
        sub[sym] = sp.Symbol(f"_P{k}")
    labels = [f"#   P[{k}]: {label}" for k, (_, label, _) in enumerate(model.slots())]
    M = S.M
    nq = n + 1
    unpack = "\n".join([f"    _x{i} = x[{i}]" for i in range(n)] + [f"    _P{k} = P[{k}]" for k in range(len(S.slot_symbols))])
    V = S.V
    gnn = S.gnn
    dV = [sp.diff(V, s) for s in S.x]
    dg = [sp.diff(gnn, s) for s in S.x]
    parts = []

    def add(name, args, targets, exprs, ret=None):
        parts.append(_fn(name, args, targets, exprs, sub, ret).replace("{unpack}", unpack))

    # metric: full M in q order
    tg, ex = [], []
    for i in range(nq):
        for j in range(nq):
            tg.append(f"M[{i}, {j}]")
            ex.append(M[min(i, j), max(i, j)])
    add("metric", "x, P, M", tg, ex)
    tg, ex = [], []
    for k, s in enumerate(S.x):
        for i in range(nq):
            for j in range(nq):
                tg.append(f"dM[{k}, {i}, {j}]")
                ex.append(sp.diff(M[min(i, j), max(i, j)], s))
    add("metric_d1", "x, P, dM", tg, ex)
    tg, ex = [], []
    for k in range(n):
        for l in range(k, n):
            for i in range(nq):
                for j in range(i, nq):
                    e = sp.diff(M[i, j], S.x[k], S.x[l])
                    for (a, b, c, d) in {(k, l, i, j), (l, k, i, j), (k, l, j, i), (l, k, j, i)}:
                        tg.append(f"d2M[{a}, {b}, {c}, {d}]")
                        ex.append(e)
    add("metric_d2", "x, P, d2M", tg, ex)
    # what every Newton iteration of the variational midpoint needs (M, dM, grad V), in one CSE
    tg2 = [f"M[{i}, {j}]" for i in range(nq) for j in range(nq)]
    ex2 = [M[min(i, j), max(i, j)] for i in range(nq) for j in range(nq)]
    for k, sk in enumerate(S.x):
        for i in range(nq):
            for j in range(nq):
                tg2.append(f"dM[{k}, {i}, {j}]")
                ex2.append(sp.diff(M[min(i, j), max(i, j)], sk))
    nb = len(tg2)
    add("midpoint_base_terms", "x, P, M, dM, dV", tg2[:nb] + [f"dV[{i}]" for i in range(n)], ex2[:nb] + dV)
    # the straight-line kernels (mechanics/scalarstep.py)
    if n <= SCALAR_MAX_N:
        parts.append(scalarstep.python_source(S, S.slot_symbols))
        parts.append(scalarstep.midpoint_python_source(S, S.slot_symbols))
        parts.append(scalarstep.python_source(S, S.slot_symbols, forced=True))
        parts.append(scalarstep.midpoint_python_source(S, S.slot_symbols, forced=True))
        parts.append(scalarstep.point_terms_python_source(S, S.slot_symbols))
    else:   # the straight-line code grows like n⁴ (∂²M) and compiles for minutes at n = 6
        parts.append(_SCALAR_FALLBACK)
    # basic: M, ∇V, ∇g_νν and V in one CSE (the hot path of the reduced quantities)
    tg = [f"M[{i}, {j}]" for i in range(nq) for j in range(nq)] + [f"dV[{i}]" for i in range(n)] + \
         [f"dg[{i}]" for i in range(n)] + ["_V"]
    ex = [M[min(i, j), max(i, j)] for i in range(nq) for j in range(nq)] + dV + dg + [V]
    add("basic", "x, P, M, dV, dg", tg, ex, ret="_V")
    add("potential", "x, P", ["_V"], [V], ret="_V")
    add("potential_d1", "x, P, g", [f"g[{i}]" for i in range(n)], dV)
    add("potential_d2", "x, P, H", [f"H[{i}, {j}]" for i in range(n) for j in range(n)],
        [sp.diff(dV[min(i, j)], S.x[max(i, j)]) for i in range(n) for j in range(n)])
    add("gnn_d2", "x, P, G", [f"G[{i}, {j}]" for i in range(n) for j in range(n)],
        [sp.diff(dg[min(i, j)], S.x[max(i, j)]) for i in range(n) for j in range(n)])
    add("radii2", "x, P, out", [f"out[{i}]" for i in range(len(S.positions))],
        [X**2 + Y**2 for X, Y in S.positions])
    header = [
        f"# Generated by routhlab (codegen {CODEGEN_VERSION}) for models of structure {model.structure_key}",
        f"# (first generated for {model.name!r}). Do not edit: regenerated from the symbolic derivation.",
        "# Every kernel takes x (reduced coordinates) and P (parameter values, in this order):",
        *labels,
        "import math",
        "import numpy as np",
        "from numba import njit, prange",
        "",
        special_source(),
        f"N = {n}",
        f"NQ = {nq}",
        f"NMASS = {len(S.positions)}",
        f"XQ = np.array({[0] + list(range(2, nq))}, dtype=np.int64)",
        f"NP = {len(S.slot_symbols)}",
        f"SCALAR = {n <= SCALAR_MAX_N}   # the loops run the scalar step kernels (mechanics/scalarstep.py)",
        f"PERIODIC = np.array({list(model.periodic)!r}, dtype=np.bool_)",
        "",
    ]
    text = "\n".join(header) + "\n\n".join(parts)
    return (text if _no_nrt_supported() else text.replace(NO_NRT, "")) + "\n\n" + _kernel_text()


#: the most variant files kept beside one model's module: a new one beyond it removes the oldest (each is
#: ~0.2 MB of source and 1–4 MB of machine code, and a sweep over saturating controllers makes one each)
MAX_VARIANTS = 16


def kernel_variant(module: ModuleType, key, overrides: dict, dirs=("integrators/kernels",),
                   fingerprint=None) -> ModuleType:
    """The kernel files of ``dirs`` compiled again beside ``module``'s primitives with some of
    their globals rebound (``overrides``: e.g. ``force_callable`` = a user's ``@njit`` force).
    Memoised per ``key`` in this process. With a ``fingerprint`` (a function returning a hash of
    everything the overrides make Numba compile, or None: integrators/forces.fingerprint; called
    only when ``key`` is new) the variant is a file beside ``module`` named by it, and Numba's
    machine code for it is cached as the module's is; without one, or where that file cannot be
    written, it is compiled in this process only (the binding is a Python object)."""
    variants = module.__dict__.setdefault("_routhlab_variants", {})
    if key in variants:
        return variants[key]
    fp = fingerprint() if fingerprint is not None else None
    # the file's name: the callable's fingerprint, the folders, and the overrides that are plain values
    plain = sorted((k, repr(v)) for k, v in overrides.items() if isinstance(v, (bool, int, float, str)))
    name = f"{module.__name__}_variant{len(variants)}" if fp is None else \
        f"{module.__name__}_v{fp}_{hashlib.sha256(repr((dirs, plain)).encode()).hexdigest()[:6]}"
    same = next((v for v in variants.values() if v.__name__ == name), None)
    if same is not None:        # another callable with the same fingerprint: the same compiled code
        variants[key] = same
        return same
    mod = ModuleType(name)
    mod.__dict__.update({k: v for k, v in module.__dict__.items() if k != "_routhlab_variants"})
    mod.__name__ = name
    src = _kernel_text(dirs)
    path = Path(module.__file__).parent / f"{name}.py"
    if fp is not None and not _verified(path):
        try:
            _write_module(path, src)
            _prune_variants(module, keep=path)
        except OSError:         # a read-only or full cache: compiled in this process only
            fp = None
    if fp is None:
        exec(compile(src.replace("cache=True", "cache=False"), f"<routhlab kernels: {name}>", "exec"), mod.__dict__)
    else:       # the module's globals first, then the file's kernels over them (a file: Numba caches it)
        mod.__file__ = str(path)
        sys.modules[name] = mod     # Numba names a cached function's module, and imports it on loading
        try:
            exec(compile(path.read_text(encoding="utf-8"), str(path), "exec"), mod.__dict__)
        except BaseException:
            del sys.modules[name]
            raise
    mod.__dict__.update(overrides)      # after the files: their placeholders are replaced
    variants[key] = mod
    return mod


def _prune_variants(module: ModuleType, keep: Path) -> None:
    """Keep the MAX_VARIANTS newest variant files of ``module`` (``keep`` among them), with their
    machine code; a process still using a removed one has its text already, and Numba recompiles
    what it no longer finds."""
    d = keep.parent
    files = sorted(d.glob(f"{module.__name__}_v*.py"), key=lambda f: f.stat().st_mtime, reverse=True)
    for old in [f for f in files if f != keep][MAX_VARIANTS - 1:]:
        old.unlink(missing_ok=True)
        for c in (d / "__pycache__").glob(f"{old.stem}.*"):
            c.unlink(missing_ok=True)


_FALLBACK: list = []


def _usable(d: Path, modname: str) -> Path:
    """``d`` if the module can be read from it or written into it; otherwise (the cache is a file,
    read-only, not creatable) a private temporary cache for this process, with a warning."""
    if _verified(d / f"{modname}.py"):
        return d
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=d, prefix=".probe-", delete=True)
        probe.close()
        return d
    except OSError as exc:
        if not _FALLBACK:
            import warnings
            _FALLBACK.append(Path(tempfile.mkdtemp(prefix="routhlab-kernels-")))
            warnings.warn(f"routhlab: cannot use the kernel cache {d} ({exc.strerror or exc}); compiling into "
                          f"{_FALLBACK[0]} for this process only — set ROUTHLAB_CACHE to a writable folder to keep "
                          "compiled kernels", RuntimeWarning, stacklevel=3)
        return _FALLBACK[0]


def kernel_module(model: Model, symbolic=None) -> ModuleType:
    """Import (generating first if needed) the compiled-kernel module of ``model``."""
    key = _module_key(model)
    modname = f"routhlab_kernels_{key.replace('-', '_')}"
    if modname in sys.modules:
        return sys.modules[modname]
    d = _usable(cache_dir() / "kernels", modname)
    path = d / f"{modname}.py"
    if not _verified(path):
        # absent, or empty / truncated / edited (its checksum line does not match): (re)generate, and
        # drop Numba's machine code for the old text so that nothing compiled from it is reused
        _write_module(path, generate_source(model, symbolic))
        write_atomic(d / f"{modname}.json", json.dumps(model.to_data(), indent=1, default=repr))
    spec = importlib.util.spec_from_file_location(modname, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod
    try:
        spec.loader.exec_module(mod)
    except Exception:
        del sys.modules[modname]
        raise
    return mod


