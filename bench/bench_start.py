"""Benchmark: a warm start — a fresh process from ``import routhlab`` to the first orbit, with the kernel
cache warm (issue 15: goal ≤ 0.5 s) — against its baselines in the same run:

* eager: the same process importing every layer at ``import routhlab`` and building every method's
  tableau, as routhlab did up to session 14 (``import routhlab.stability, .control, .equilibria,
  .examples``; ``list(METHODS.values())``);
* Numba's floor: ``import numpy, numba`` and the first call of a cached ``@njit`` function ``x + 1.0`` —
  what any program whose kernels are Numba-cached pays before its first result.

It also prints simulate's fixed cost per call (no baseline: session 15 measured 0.45–0.61 ms before
``Model.key`` and ``Model.extent`` were cached, 0.28–0.40 after, by the same loop).

Each figure is the median of ``--repeat`` fresh processes (default 7), with Python writing its bytecode
(``PYTHONDONTWRITEBYTECODE`` removed: with it set, as in this workplace's sandbox, every import compiles
routhlab's sources again, +0.2 s measured). The kernels come from ``$ROUTHLAB_CACHE`` (else
``~/.cache/routhlab``); a first, unmeasured run fills it if needed.

    python bench/bench_start.py [--repeat 7]
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile

RUN = ("rl.simulate(rl.models.hinged_pair(length=0.005, hinge_mass=0.1), [1.0, 0.0, 3.141592653589793], "
       "[0.0, 0.01, -0.01], nu_dot0=1.0000375, t_end=6.283185307179586, dt=0.5, method='gauss8')")
EAGER = ("import routhlab.stability, routhlab.control, routhlab.equilibria, routhlab.examples; "
         "from routhlab.integrators import METHODS; list(METHODS.values())")
CASES = {
    "import routhlab": "import routhlab as rl",
    "import routhlab (eager)": f"import routhlab as rl; {EAGER}",
    "first orbit": f"import routhlab as rl; {RUN}",
    "first orbit (eager)": f"import routhlab as rl; {EAGER}; {RUN}",
}
FLOOR = """
import numba
@numba.njit(cache=True)
def f(x):
    return x + 1.0
f(1.0)
"""


def timed(code: str, env: dict, cwd: str, printed: bool = False) -> float:
    """Seconds from the start of ``code`` in a fresh process to its end (or, ``printed``, the number it prints)."""
    wrapped = f"import time; _t = time.perf_counter()\n{code}\nprint(time.perf_counter() - _t)"
    out = subprocess.run([sys.executable, "-c", wrapped], env=env, cwd=cwd, capture_output=True, text=True)
    if out.returncode:
        raise RuntimeError(out.stderr[-2000:])
    return float(out.stdout.split()[-2 if printed else -1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    with tempfile.TemporaryDirectory() as floor_dir:
        with open(os.path.join(floor_dir, "floor.py"), "w") as f:
            f.write(FLOOR)
        cases = dict(CASES, **{"numba floor (numpy, numba, one cached call)": "import numpy\nimport floor"})
        for code in cases.values():         # fill the caches (kernels, bytecode, Numba's floor function)
            timed(code, env, floor_dir)
        res = {}
        for _ in range(args.repeat):        # interleaved, so that a busy spell hits every case alike
            for name, code in cases.items():
                res.setdefault(name, []).append(timed(code, env, floor_dir))
        fixed = timed("import routhlab as rl\n"
                      "m = rl.models.hinged_pair(length=0.005, hinge_mass=0.1)\n"
                      "f = lambda: rl.simulate(m, [1.0, 0.0, 3.14159], [0.0, 0.01, -0.01], nu_dot0=1.0, t_end=0.01, "
                      "dt=0.01, method='gauss16')\n"
                      "f()\n_t = time.perf_counter()\nfor _ in range(300):\n    f()\n_t = time.perf_counter() - _t\n"
                      "print(_t / 300)", env, floor_dir, printed=True)
    med = {k: statistics.median(v) for k, v in res.items()}
    print(f"fresh processes, median of {args.repeat} (min … max), bytecode written, warm kernel cache:")
    for name, v in res.items():
        print(f"  {name:45s} {med[name]:6.3f} s  ({min(v):.3f} … {max(v):.3f})")
    fl = med["numba floor (numpy, numba, one cached call)"]
    print(f"import: eager/lazy {med['import routhlab (eager)'] / med['import routhlab']:.2f}×; "
          f"first orbit: eager/lazy {med['first orbit (eager)'] / med['first orbit']:.2f}×; "
          f"first orbit − Numba's floor {med['first orbit'] - fl:+.3f} s (goal: first orbit ≤ 0.5 s)")
    print(f"simulate's fixed cost per call (one gauss16 step of the hinge-mass pair, warm, 300 calls): "
          f"{fixed * 1e3:.3f} ms")


if __name__ == "__main__":
    main()
