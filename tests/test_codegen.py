"""Generated kernels: disk cache keyed by the model, no re-derivation in a second process,
and agreement of the printed closed forms with the compiled kernels."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import routhlab as rl
from routhlab.mechanics.codegen import cache_dir


def test_kernels_are_cached_on_disk_and_reused_without_sympy(cache_root):
    model = rl.models.hinged_pair(length=0.007, hinge_mass=0.05)
    mech = rl.mechanics(model)
    kdir = Path(cache_root) / "kernels"
    assert cache_dir() == Path(cache_root)
    from routhlab.mechanics.codegen import _module_key
    # the cache is kept between runs: modules of older sources of this structure may sit beside it
    files = list(kdir.glob(f"routhlab_kernels_{_module_key(model).replace('-', '_')}.py"))
    assert len(files) == 1
    assert not list(kdir.glob("*.tmp"))
    q = [1.0, 0.0, 0.3, 2.0]
    expected = mech.accelerations(q, [0.0, 1.0, 0.1, 0.2])     # compiles (kernels compile on first use)
    assert list((kdir / "__pycache__").glob(f"{files[0].stem}*.nbi")), "numba machine-code cache missing"
    code = f"""
import sys
from routhlab.mechanics import codegen as cg
def refuse(*a, **k):
    raise AssertionError("derived again")
cg.generate_source = refuse
import routhlab as rl
mech = rl.mechanics(rl.models.hinged_pair(length=0.007, hinge_mass=0.05))
a = mech.accelerations({q}, [0.0, 1.0, 0.1, 0.2])
assert "sympy" not in sys.modules, "sympy imported on the warm path"
print(repr(a.tolist()))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "ROUTHLAB_CACHE": cache_root}, timeout=120)
    assert out.returncode == 0, out.stderr
    np.testing.assert_array_equal(np.array(eval(out.stdout)), expected)


def _imports_of(path: Path, package: Path) -> set[Path]:
    """The routhlab files a module imports (relative and absolute ``routhlab.`` imports, also inside
    functions), resolved to files."""
    import ast
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = path.parent
                for _ in range(node.level - 1):
                    base = base.parent
                parts = (node.module or "").split(".") if node.module else []
            elif node.module and node.module.split(".")[0] == "routhlab":
                base, parts = package, node.module.split(".")[1:]
            else:
                continue
            target = base.joinpath(*parts)
            cands = [target.with_suffix(".py"), target / "__init__.py"]
            cands += [target / f"{a.name}.py" for a in node.names]
            out |= {c.resolve() for c in cands if c.is_file()}
    return out


def test_cache_key_hashes_every_file_the_generator_reaches():
    """Issue 18: the key once hashed the generic kernels only, so an edited scalarstep.py loaded stale
    kernels. Every routhlab file reachable by imports from mechanics/codegen.py (and every kernel file
    it compiles in) is among the hashed files."""
    from routhlab.mechanics import codegen as cg
    package = Path(cg.__file__).resolve().parents[1]
    hashed = {f.resolve() for f in cg.generator_files()}
    seen, todo = set(), [Path(cg.__file__).resolve()]
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        if f.name != "__init__.py":      # package hubs re-export everything; what they reach is not generator
            todo.extend(_imports_of(f, package) - seen)
    seen |= {f.resolve() for f in cg.kernel_sources()}
    missing = sorted(str(f.relative_to(package)) for f in seen - hashed if f.name != "__init__.py")
    assert not missing, f"generator files outside the cache key: {missing}"
    assert {"mechanics/scalarstep.py", "mechanics/symbolic.py", "model/core.py"} <= \
        {f.relative_to(package).as_posix() for f in hashed}


def _fresh_process(code: str, cache: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={**os.environ, "ROUTHLAB_CACHE": str(cache)}, timeout=600)


def test_a_fresh_cache_derives_and_compiles_from_scratch(tmp_path):
    """The suite shares one warm kernel cache (conftest.py); here one model is derived, generated and
    compiled in a new process from an empty private cache, and its run equals, bit for bit, the same
    run from the shared cache. That process compiles without the typing memo (mechanics/typing_memo.py)
    and the suite's kernels were compiled with it: the memo changes nothing in what is compiled."""
    code = """
import numpy as np, routhlab as rl
from routhlab.mechanics import codegen as cg, typing_memo
typing_memo.uninstall()
assert not typing_memo.installed()
tr = rl.simulate(rl.models.hinged_pair(length=0.01, hinge_mass=0.1), [1.0, 0.4, 2.5], [0.0, 0.1, -0.1], nu_dot0=1.0,
                 t_end=2.0, dt=0.05, method="midpoint")
print(repr(np.concatenate([tr.x.ravel(), tr.xdot.ravel(), tr.nu]).tolist()))
"""
    out = _fresh_process(code, tmp_path)
    assert out.returncode == 0, out.stderr
    (mod,) = (tmp_path / "kernels").glob("routhlab_kernels_*.py")
    assert list((tmp_path / "kernels" / "__pycache__").glob(f"{mod.stem}*.nbi"))
    tr = rl.simulate(rl.models.hinged_pair(length=0.01, hinge_mass=0.1), [1.0, 0.4, 2.5], [0.0, 0.1, -0.1], nu_dot0=1.0,
                     t_end=2.0, dt=0.05, method="midpoint")
    np.testing.assert_array_equal(np.array(eval(out.stdout)), np.concatenate([tr.x.ravel(), tr.xdot.ravel(), tr.nu]))


def test_a_callable_forces_kernels_are_cached_on_disk_and_reloaded(tmp_path):
    """A run with a compiled callable force compiles the integrator kernels again with the callable
    bound (a kernel variant). It is a file beside the model's module named by the callable's
    fingerprint, so a second process loads Numba's machine code for it instead of compiling it again
    (the point mass: 17 s cold, 0.6 s after, measured) and computes the same run, bit for bit."""
    code = """
import numpy as np, routhlab as rl
from numba import njit
from routhlab.integrators import forces
G = np.array([0.3])
@njit
def pull(t, x, v, out):
    out[0] = -G[0] * (x[0] - 1.0)
F = forces.compiled(pull, 1)
fp = forces.fingerprint(pull)       # before the run compiles it (after, it is None: values frozen then)
m = rl.models.point_mass()
tr = rl.simulate(m, [1.05], [0.0], nu_dot0=1.0, t_end=6.0, dt=0.05, method="midpoint", force=F)
st = forces.kernels_for(rl.mechanics(m), F).advance_midpoint_forced.stats
print(repr([fp, sum(st.cache_hits.values()), sum(st.cache_misses.values()),
            np.concatenate([tr.x.ravel(), tr.xdot.ravel()]).tolist()]))
"""
    first = _fresh_process(code, tmp_path)
    assert first.returncode == 0, first.stderr
    fp, hits, misses, x1 = eval(first.stdout)
    assert fp is not None and (hits, misses) == (0, 1)
    (variant,) = (tmp_path / "kernels").glob(f"routhlab_kernels_*_v{fp}_*.py")
    assert list((tmp_path / "kernels" / "__pycache__").glob(f"{variant.stem}.advance_midpoint_forced-*.nbi"))
    second = _fresh_process(code, tmp_path)
    assert second.returncode == 0, second.stderr
    fp2, hits, misses, x2 = eval(second.stdout)
    assert (fp2, hits, misses) == (fp, 1, 0)
    assert x2 == x1


def test_the_fingerprint_of_a_callable_names_every_value_numba_freezes():
    """Numba compiles the values of a callable's closure cells and globals into its machine code, so a
    cached variant is keyed by them: the same code over other values, a changed callee, another option
    each give another fingerprint; a value that cannot be named soundly (a list, a user's module, whose
    attribute Numba would freeze) gives None, and such a variant is compiled per process as before."""
    import math
    import types

    from numba import njit

    from routhlab.integrators.forces import fingerprint

    def closure(g, fastmath=False):
        G = np.array([g, 2.0])

        @njit(fastmath=fastmath)
        def f(t, x, v, out):
            out[0] = -G[0] * math.sin(x[0])
        return f
    a, b = fingerprint(closure(0.3)), fingerprint(closure(0.3))
    assert a is not None and a == b
    assert fingerprint(closure(0.3000000001)) != a
    assert fingerprint(closure(0.3, fastmath=True)) != a

    def with_callee(k):
        @njit
        def inner(x):
            return k * x

        @njit
        def f(t, x, v, out):
            out[0] = inner(x[0])
        return f
    assert fingerprint(with_callee(2.0)) != fingerprint(with_callee(3.0)) and fingerprint(with_callee(2.0))
    cfg = types.ModuleType("cfg")
    cfg.GAIN = 1.0
    LIST = [1.0]
    namespace = {"cfg": cfg, "LIST": LIST, "njit": njit}
    exec("@njit\ndef f(t, x, v, out):\n    out[0] = cfg.GAIN\n"
         "@njit\ndef g(t, x, v, out):\n    out[0] = LIST[0]\n", namespace)
    assert fingerprint(namespace["f"]) is None and fingerprint(namespace["g"]) is None
    # named tuples by their class and fields, record arrays by their full dtype (review, session 14)
    from collections import namedtuple

    def with_global(value):
        ns = {"njit": njit, "P": value}
        exec("@njit\ndef f(t, x, v, out):\n    out[0] = P[0]\n", ns)
        return ns["f"]
    assert fingerprint(with_global(namedtuple("P", "a b")(1.0, 2.0))) != \
        fingerprint(with_global(namedtuple("P", "b a")(1.0, 2.0)))
    assert fingerprint(with_global(np.zeros(1, dtype=[("a", "f8"), ("b", "f8")]))) != \
        fingerprint(with_global(np.zeros(1, dtype=[("b", "f8"), ("a", "f8")])))
    # compiled already (its machine code holds the values of then), or explicit signatures: None
    f = closure(0.3)
    f(0.0, np.zeros(1), np.zeros(1), np.zeros(1))
    assert fingerprint(f) is None
    ns = {"njit": njit}
    exec("@njit('void(f8, f8[::1], f8[::1], f8[::1])')\ndef e(t, x, v, out):\n    out[0] = t\n", ns)
    assert fingerprint(ns["e"]) is None


def test_an_edited_or_empty_cached_module_is_regenerated_not_used(tmp_path):
    """Issue 17: a one-character edit of a cached kernel gave a different trajectory under exit 0. The
    module's checksum line is checked before import: an edited, an empty and a truncated file are
    each regenerated (and the result is the clean one). The processes print the energy, which calls the
    potential kernel the edit doubles (it compiles in 1.7 s from an empty cache where the accelerations
    took 4.4 s, measured)."""
    code = """
import routhlab as rl
m = rl.mechanics(rl.models.point_mass())
print(repr(m.energy([1.3, 0.0], [0.1, 0.9])))
"""
    first = _fresh_process(code, tmp_path)
    assert first.returncode == 0, first.stderr
    (mod,) = (tmp_path / "kernels").glob("routhlab_kernels_*.py")
    clean = mod.read_text()
    i = clean.index("def potential(")
    j = clean.index("return", i)
    edited = clean[:j] + "return 2.0 * " + clean[j + len("return "):]     # V → 2V in the potential kernel
    # E = ½(ṙ² + r²ν̇²) − μ/r (μ = 1): the clean kernel's value
    assert float(first.stdout) == pytest.approx(0.5 * (0.01 + 1.69 * 0.81) - 1 / 1.3, rel=1e-14, abs=0)
    for bad in (edited, "", clean[: len(clean) // 2]):
        mod.write_text(bad)
        again = _fresh_process(code, tmp_path)
        assert again.returncode == 0, again.stderr
        assert again.stdout == first.stdout
        assert mod.read_text() == clean


def test_closed_forms_agree_with_kernels(rng):
    model = rl.models.hinged_pair(length=0.05, mass=1.3, mu=1.7, metric="paper", hinge_stiffness=0.01)
    mech = rl.mechanics(model)
    S = mech.symbolic
    forms = S.closed_forms()
    p = 2.3
    for _ in range(3):
        x = np.array([rng.uniform(0.8, 1.2), rng.uniform(-3, 3), rng.uniform(-3, 3)])
        sub = {**S.display_values, S.p: p, **dict(zip(S.x, x))}
        red = mech.reduce(p)
        num = lambda e: np.array(sp.Matrix(e).xreplace(sub).evalf(), dtype=float)  # noqa: E731
        np.testing.assert_allclose(num(forms["h"]), red.metric(x), rtol=1e-11, atol=1e-15)
        np.testing.assert_allclose(num(forms["A"]).ravel(), red.connection(x), rtol=1e-12, atol=1e-16)
        np.testing.assert_allclose(num(forms["B"]), red.curvature(x), rtol=1e-10, atol=1e-15)
        assert float(forms["V_p"].xreplace(sub)) == pytest.approx(red.amended_potential(x), rel=1e-13)
        q = np.insert(x, 1, 0.4)
        np.testing.assert_allclose(num(forms["M"]), mech.inertia(q), rtol=1e-13, atol=1e-16)


def test_five_link_chain_derives_and_agrees_with_itself(rng):
    """A larger model: reduced vs full accelerations for a 5-link chain."""
    model = rl.models.chain(masses=[1.0, 0.5, 0.8, 1.2, 0.6], lengths=[0.03, 0.05, 0.04, 0.02, 0.06], base_mass=0.2,
                            stiffness=0.01)
    mech = rl.mechanics(model)
    q = np.concatenate([[1.1, 0.0], rng.uniform(-2, 2, 5)])
    qd = np.concatenate([[0.01, 1.0], rng.normal(0, 0.3, 5)])
    full = mech.accelerations(q, qd)
    red = mech.reduce(mech.momentum(q, qd)).accelerations(np.delete(q, 1), np.delete(qd, 1))
    np.testing.assert_allclose(red, np.delete(full, 1), rtol=1e-9, atol=1e-11 * np.abs(full).max())


def test_models_differing_only_in_values_share_kernels(rng):
    """Parameters are run-time inputs of the kernels: a new length or mass compiles nothing."""
    a = rl.models.hinged_pair(length=0.01, mass=1.0, hinge_mass=0.2)
    b = rl.models.hinged_pair(length=0.03, mass=(1.0, 2.0), mu=2.0, hinge_mass=0.5)
    assert a.structure_key == b.structure_key and a.key != b.key
    ma, mb = rl.mechanics(a), rl.mechanics(b)
    assert ma.kernels is mb.kernels
    q = [1.0, 0.0, 0.4, 2.5]
    # g_νν of b from its closed form Σ mᵢ|yᵢ|²
    r, al, be = 1.0, 0.4, 2.5
    gnn = (1.0 * (r**2 + 0.03**2 + 2 * r * 0.03 * np.cos(al)) + 2.0 * (r**2 + 0.03**2 + 2 * r * 0.03 * np.cos(be))
           + 0.5 * r**2)
    assert mb.inertia(q)[1, 1] == pytest.approx(gnn, rel=1e-14)
    assert ma.inertia(q)[1, 1] != pytest.approx(gnn, rel=1e-3)


def _generic_step(mech, method, state, p, dt):
    """One step of the generic scheme page (integrators/kernels/): its compiled Newton driver and its
    ``finish`` called directly, as the loop runs them for N > 4 and for callable forces. Not through an
    entry point: the loop tries the straight-line kernel first, unforced and (since session 13) with an
    affine force too — a zero feedback force took the mutated scalar code itself, and a midpoint
    evaluated at 0.45·dt passed (tools/mutate.py, session 15)."""
    from routhlab.integrators import Force, get_method

    m, k = get_method(method), mech.kernels
    x, y, nu, work = state
    co, frc, ws = m.coefficients, Force(mech.model.n).data(1), k.workspace(m.stages)
    st, it, res = getattr(k, f"newton_{m.scheme}")(co, x, y, 0.0, mech.P, p, dt, 1e-15, 30, work, frc, 0, ws)
    if st == 0:
        st = getattr(k, f"{m.scheme}_finish")(co, x, y, nu, np.zeros(1), 0.0, mech.P, p, dt, work, frc, 0, ws)
    return st, it, res


@pytest.mark.parametrize("which", ["paper", "hinge_mass", "chain3"])
def test_scalar_discrete_routh_step_is_the_generic_step(which):
    """The generated straight-line steps (mechanics/scalarstep.py: the paper's scheme and the
    midpoint rule) compute what the generic scheme pages compute: same states to rounding over
    200 steps (a handful of Newton corrections each); the same for the terms at one point."""
    import routhlab as rl

    model = {"paper": rl.models.hinged_pair(length=0.005, metric="paper"),
             "hinge_mass": rl.models.hinged_pair(length=0.005, hinge_mass=0.1),
             "chain3": rl.models.chain((1.0, 2.0, 1.0), lengths=0.01, base_mass=0.5, stiffness=1e-4)}[which]
    mech = rl.mechanics(model)
    k = mech.kernels
    n = model.n
    x0 = np.array([1.0] + [0.02 * (i + 1) for i in range(n - 1)])
    if which != "chain3":
        x0[2] = np.pi - 0.01
    xd0 = np.array([0.0] + [0.01 * (-1) ** i for i in range(n - 1)])
    p = mech.momentum(np.insert(x0, 1, 0.0), np.insert(xd0, 1, 1.0))
    y0 = mech.reduce(p).canonical_momentum(x0, xd0)
    a = [x0.copy(), y0.copy(), np.zeros(1), xd0.copy()]
    b = [x0.copy(), y0.copy(), np.zeros(1), xd0.copy()]
    c = [x0.copy(), y0.copy(), np.zeros(1), xd0.copy()]
    d = [x0.copy(), y0.copy(), np.zeros(1), xd0.copy()]
    for _ in range(200):
        sa = k.step_discrete_routh_s(a[0], a[1], a[2], mech.P, p, 1e-3, 1e-15, 30, a[3])
        sb = _generic_step(mech, "discrete_routh", b, p, 1e-3)
        assert sa[0] == sb[0] == 0 and 1 <= sa[1] <= 6
        sc = k.step_midpoint_s(c[0], c[1], c[2], mech.P, p, 1e-2, 1e-15, 30, c[3])
        sd = _generic_step(mech, "midpoint", d, p, 1e-2)
        assert sc[0] == sd[0] == 0 and 1 <= sc[1] <= 6
    for u, w in list(zip(a, b)) + list(zip(c, d)):
        # rounding (no pivoting), component by component: the shape angles and rates are 1e-2 … 1e-5 of r
        # and y_r, so a bound on the largest component alone let a midpoint evaluated at 0.45·dt pass
        # (measured ≤ 2.2e-10: the two codes stop Newton at different iterates inside tol)
        assert np.max(np.abs(u - w) / (np.abs(w) + 1e-300)) <= 1e-9, np.max(np.abs(u - w) / (np.abs(w) + 1e-300))
    # the terms at one point (Gauss–Legendre stages): scalar kernel = generic (momentum, R_x,
    # the sizes of their terms, ν rate)
    rng = np.random.default_rng(5)
    pw = (np.empty((n + 1, n + 1)), np.empty((n, n + 1, n + 1)), np.empty(n), np.empty((n, n)), np.empty((n, n, n)),
          np.empty(n), np.empty((n, n)), np.empty(n))     # M, ∂M, ∇V, h, ∂h, A, ∂A, ∇V_p
    for _ in range(20):
        X = x0 + rng.normal(0, 0.05, n) * np.r_[0.1, np.ones(n - 1)]
        V = rng.normal(0, 0.3, 3 * n)
        o1, o2 = np.empty(4 * n), np.empty(4 * n)
        for i in range(3):
            r1 = k.point_terms_s(X, V, i, mech.P, p, o1)
            r2 = k.point_terms(X, V, i, mech.P, p, o2, *pw)
            assert r1 == pytest.approx(r2, rel=1e-12)
            np.testing.assert_allclose(o1, o2, rtol=1e-11, atol=1e-14 * np.abs(o2).max())
