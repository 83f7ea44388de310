"""Deliberate mutations of the source, each run against the tests that should catch it (issue 18).

    .venv/bin/python tools/mutate.py            # every mutation, one after the other (~20-30 min)
    .venv/bin/python tools/mutate.py --list     # names and what each breaks
    .venv/bin/python tools/mutate.py NAME …     # some of them

Each mutation is applied to a copy of ``src/`` and ``tests/`` in a temporary folder and the named
tests are run there (``PYTHONPATH`` puts the copy first) with a fresh, private kernel cache — except
the ``warm`` ones, which first run the tests on the unmutated copy and then the mutant with that
same, now warm, cache: they check that the cache key sees the edit. A mutation is *killed* when
at least one of its tests fails; the table at the end says which, and the exit status is the number
that survived. Every ``old`` text must occur exactly once in its file (checked first), so the
script fails loudly instead of testing an unmutated copy when the source moves on.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutation:
    name: str
    edits: tuple          # ((file relative to the repository, old text, new text), …)
    tests: tuple          # pytest node ids
    why: str
    warm: bool = False


NF = "tests/test_normalform.py::"
M = [
    Mutation("nilpotent-neumann-sign",
             (("src/routhlab/normalform/birkhoff.py", "v = -t.parts[s] / safe", "v = t.parts[s] / safe"),),
             (NF + "test_nilpotent_homological_solve_against_an_independent_sympy_normalisation",
              NF + "test_z_is_in_normal_form_and_generators_solve_the_homological_equation_at_x1_x3"),
             "the nilpotent Neumann term's sign (survived all 18 normal-form tests before issue 18)"),
    Mutation("homological-sign",
             (("src/routhlab/normalform/birkhoff.py", "term.parts[s] = -rest / safe", "term.parts[s] = rest / safe"),),
             (NF + "test_nilpotent_homological_solve_against_an_independent_sympy_normalisation",
              NF + "test_z_is_in_normal_form_and_generators_solve_the_homological_equation_at_x1_x3",
              NF + "test_henon_heiles_order4_reproduces_gustavson_exactly"),
             "the homological solve's sign (the O(N+1)-residual tests pass whatever the generator is)"),
    Mutation("scalar-kernel-with-warm-cache",
             (("src/routhlab/mechanics/scalarstep.py", 'f"{ind * lv}m_{i} = x_{i} + 0.5 * dt * v_{i}"',
               'f"{ind * lv}m_{i} = x_{i} + 0.45 * dt * v_{i}"'),),
             ("tests/test_codegen.py::test_scalar_discrete_routh_step_is_the_generic_step[paper]",),
             "the straight-line midpoint step off its midpoint, run on a cache warmed by the unmutated code "
             "(the old key hashed the kernel files only: the stale module was loaded and 5/5 passed)", warm=True),
    Mutation("momentum-field-tautology",
             (("src/routhlab/mechanics/kernels/reduced.py", "NUD[r] = s / M[1, 1]", "NUD[r] = s / M[1, 1] * (1.0 + 1e-12)"),
              ("src/routhlab/mechanics/kernels/reduced.py", "        MOM[r] = s\n", "        MOM[r] = p\n")),
             ("tests/test_integrators.py::test_exact_momentum",
              "tests/test_forces.py::test_internal_torques_keep_the_momentum_exact"),
             "ν̇ reconstructed 1e-12 off while the momentum field says p (the old test compared the field to itself)"),
    Mutation("gyroscopic-term-0.1%",
             (("src/routhlab/stability/linear.py", "s, V = _spectrum(h, p * B, K,", "s, V = _spectrum(h, 1.001 * p * B, K,"),),
             ("tests/test_equilibria.py::test_physical_x4_is_gyroscopically_stabilised",
              "tests/test_equilibria.py::test_locked_taut_pair_is_the_rigid_dumbbell"),
             "pB 0.1% too large in the linearisation (inside 0.502 ± 5e-4 and the locked rtol 1e-3 before)"),
    Mutation("inertia-1e-9",
             (("src/routhlab/mechanics/core.py", "        self.kernels.metric(self._xq(q), self.P, M)\n        return M\n",
               "        self.kernels.metric(self._xq(q), self.P, M)\n        return M * (1 + 1e-9)\n"),),
             ("tests/test_singular.py::test_det_M_closed_form",),
             "M(q) 1e-9 off (det M was checked at rel 1e-7)"),
    Mutation("energy-row-wobble",
             (("src/routhlab/mechanics/kernels/reduced.py", "        E[r] = 0.5 * e + Vp\n",
               "        E[r] = (0.5 * e + Vp) * (1.0 + 1e-9 * math.sin(X[r, 2]))\n"),),
             ("tests/test_integrators.py::test_energy_bounded_over_ten_thousand_orbits",),
             "a wobble of ~1e-11 of E with the shape angle in the saved energy (the bound was 1e-10·|E₀|)"),
    # ---- the nine of the first round (killed then; kept killed)
    Mutation("paper-metric-factor",
             (("src/routhlab/model/builders.py", 'ci = {"alpha": m1 * l1**2, "beta": m2 * l2**2} if metric == "paper"',
               'ci = {"alpha": 0.5 * m1 * l1**2, "beta": 0.5 * m2 * l2**2} if metric == "paper"'),),
             ("tests/test_paper_formulas.py::test_paper_metric_is_49",),
             "the printed metric (49) reproduced with half the extra ml²"),
    Mutation("gyroscopic-sign-in-accelerations",
             (("src/routhlab/mechanics/kernels/reduced.py", "            s -= p * B[i, j] * xdot[j]\n",
               "            s += p * B[i, j] * xdot[j]\n"),),
             ("tests/test_reduction.py",),
             "the sign of −pBẋ in the Lagrange–Routh equations (reduced against unreduced)"),
    Mutation("gauss-tableau",
             (("src/routhlab/integrators/methods.py", "return np.array([float(v) for v in c]), f(A),",
               "return np.array([float(v) for v in c]), f(A) * (1 + 1e-6),"),),
             ("tests/test_integrators.py::test_gauss_legendre_tableau_and_one_stage_is_the_midpoint_rule",),
             "the Gauss–Legendre A matrix 1e-6 off (order conditions)"),
    Mutation("discrete-routh-reconstruction",
             (("src/routhlab/mechanics/scalarstep.py", 'L.append(f"{ind}nu[0] += dt * nurate")',
               'L.append(f"{ind}nu[0] += 0.999 * dt * nurate")'),),
             ("tests/test_integrators.py::test_declared_order",),
             "the paper's scheme's ν update in its straight-line kernel (the one unforced runs take; the "
             "declared-order test now compares ν and ν̇ as well)"),
    Mutation("amended-hessian",
             (("src/routhlab/normalform/stability.py", "V = amended_potential_series(model, x_e, p, order, B)",
               "V = amended_potential_series(model, x_e, 1.0001 * p, order, B)"),),
             (NF + "test_props_7_8_derived", NF + "test_centre_potential_against_direct_minimisation"),
             "the centre potential built at a momentum 1e-4 off"),
    Mutation("centre-potential-no-elimination",
             (("src/routhlab/normalform/stability.py", "    for _ in range(order):\n        g = [compose(dv, cvars + s)",
               "    for _ in range(0):\n        g = [compose(dv, cvars + s)"),),
             (NF + "test_elimination_of_the_non_kernel_directions_against_sympy",),
             "the non-kernel directions not eliminated (at x₁ the coupling is below 1e-8 of V_c: only the "
             "toy test sees it)"),
    Mutation("triple-jump-coefficient",
             (("src/routhlab/integrators/methods.py", "4: ((_TRIPLE, -(2.0 ** (1.0 / 3.0)) * _TRIPLE, _TRIPLE),",
               "4: ((_TRIPLE * (1 + 1e-2), 1.0 - 2.0 * _TRIPLE * (1 + 1e-2), _TRIPLE * (1 + 1e-2)),"),),
             ("tests/test_integrators.py::test_declared_order",),
             "the triple jump's outer coefficients 1 % off, the middle one keeping the sum 1 and the symmetry: "
             "composition4 falls to order 2 (slope 2.66 on the paper problem, measured; 1e-4 off left 3.97 at "
             "the test's steps). Session 15: the former mutation, _TRIPLE alone 1e-4 off, broke the sum and was "
             "'killed' by Method's own check at import, not by the order test"),
]
BY_NAME = {m.name: m for m in M}


def _copy(dst: Path) -> None:
    for d in ("src", "tests"):
        shutil.copytree(ROOT / d, dst / d, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    shutil.copy(ROOT / "pyproject.toml", dst / "pyproject.toml")
    (dst / "examples").symlink_to("src/routhlab/examples")     # as in the checkout


def _apply(dst: Path, m: Mutation) -> None:
    for rel, old, new in m.edits:
        f = dst / rel
        text = f.read_text()
        if text.count(old) != 1:
            raise SystemExit(f"mutation {m.name}: {old!r} occurs {text.count(old)} times in {rel} (must be once): "
                             "update tools/mutate.py to the current source")
        f.write_text(text.replace(old, new))


def _pytest(dst: Path, tests, cache: Path) -> tuple[int, str]:
    env = {**os.environ, "PYTHONPATH": str(dst / "src"), "ROUTHLAB_TEST_CACHE": str(cache)}
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "--rootdir", str(dst),
                          *tests], cwd=dst, env=env, capture_output=True, text=True)
    tail = [ln for ln in out.stdout.splitlines() if ln.strip()][-1:] or [out.stderr.strip()[-200:]]
    return out.returncode, tail[0]


def run(m: Mutation) -> dict:
    t0 = time.time()
    with tempfile.TemporaryDirectory(prefix=f"routhlab-mutant-{m.name}-") as tmp:
        dst, cache = Path(tmp) / "tree", Path(tmp) / "cache"
        _copy(dst)
        for rel, old, _ in m.edits:                    # every edit must apply before time is spent
            n = (dst / rel).read_text().count(old)
            if n != 1:
                raise SystemExit(f"mutation {m.name}: {old!r} occurs {n} times in {rel} (must be once): "
                                 "update tools/mutate.py to the current source")
        if m.warm:
            rc, tail = _pytest(dst, m.tests, cache)
            if rc != 0:
                return {"name": m.name, "killed": None, "detail": f"unmutated tests fail: {tail}", "s": time.time() - t0}
        _apply(dst, m)
        rc, tail = _pytest(dst, m.tests, cache)
    return {"name": m.name, "killed": rc != 0, "detail": tail, "s": time.time() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("names", nargs="*", help="mutations to run (default: all)")
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    a = ap.parse_args(argv)
    if a.list:
        for m in M:
            print(f"{m.name:36s} {m.why}")
        return 0
    unknown = [n for n in a.names if n not in BY_NAME]
    if unknown:
        raise SystemExit(f"unknown mutation(s) {unknown}; --list shows them")
    rows = []
    for m in [BY_NAME[n] for n in a.names] or M:
        r = run(m)
        rows.append(r)
        verdict = {True: "killed", False: "SURVIVED", None: "ERROR"}[r["killed"]]
        print(f"{r['name']:36s} {verdict:9s} {r['s']:6.0f} s  {r['detail']}", flush=True)
    survived = sum(1 for r in rows if r["killed"] is not True)
    print(f"\n{len(rows) - survived} of {len(rows)} mutations killed")
    return survived


if __name__ == "__main__":
    sys.exit(main())
