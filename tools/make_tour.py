"""Write and execute the tour notebook (src/routhlab/examples/tour.ipynb) with nbclient on an
IPython kernel, storing its outputs (text and figures), so the committed file is an executed
notebook that opens in Jupyter. The tests re-run it the same way (tests/test_notebook.py).

    python tools/make_tour.py            # rewrite and execute the notebook
    python tools/make_tour.py --check    # execute a copy, leave the file alone
"""

import sys
from pathlib import Path

import nbformat
from nbclient import NotebookClient

PATH = Path(__file__).resolve().parents[1] / "src" / "routhlab" / "examples" / "tour.ipynb"

CELLS = [
    ("md", """# A five-minute tour of routhlab

The paper's hinged pair (Sanyal, Bloch & McClamroch 2004) from model to equations, relative
equilibria, their stability (linear and by normal forms), a long structure-preserving simulation,
a stabilising feedback at an unstable equilibrium and a stability atlas. Every cell asserts what
it shows; the notebook runs in the tests (`tests/test_notebook.py`)."""),
    ("code", """import numpy as np
import matplotlib.pyplot as plt
import routhlab as rl

model = rl.models.hinged_pair(length=0.005, metric="paper")    # the paper's printed metric
model.coordinates"""),
    ("md", "## Mechanics and Routh reduction"),
    ("code", """mech = rl.mechanics(model)
red = mech.reduce(2.0)                  # at momentum p = 2
x = np.array([1.0, 0.3, -0.2])
print("h =", red.metric(x).round(8))
print("B =", red.curvature(x).round(10))
assert np.allclose(red.curvature(x), -red.curvature(x).T)"""),
    ("md", "## Relative equilibria and their linear verdicts"),
    ("code", """eqs = rl.relative_equilibria(model, radius=1.0)
for e in eqs.isolated:
    print(e.family, e.x.round(6), e.verdict)
assert {e.family for e in eqs.isolated} == {"x1", "x2", "x3"}"""),
    ("md", "## Normal form at the degenerate equilibrium x₁ (Prop. 7)"),
    ("code", """from routhlab.normalform.stability import nonlinear_stability
x1 = eqs.by_family("x1")[0]
ns = nonlinear_stability(model, x1.x, x1.momentum, order=4)
print(ns.normal_form.kinds, ns.normal_form.degree_of_resonance())
print("V_p on the centre plane:", ns.centre.format())
print(ns.verdict, "(proved)" if ns.proved else "(not proved)")
assert ns.normal_form.degree_of_resonance() == 2 and ns.verdict == "unstable (suggested)\""""),
    ("md", "## Hénon–Heiles in exact arithmetic (Gustavson 1966)"),
    ("code", """from fractions import Fraction as F
from routhlab.normalform import Poly, ring, normal_form
H = Poly.from_terms(ring(4, 4), {(2,0,0,0): F(1,2), (0,2,0,0): F(1,2), (0,0,2,0): F(1,2), (0,0,0,2): F(1,2),
                                (2,1,0,0): F(1), (0,3,0,0): F(-1,3)})
nf = normal_form(H)
print(nf.format())
assert nf.resonances() == [(2, -2)]"""),
    ("md", """## A structure-preserving simulation: 200 orbits of the x₂ perturbation

The paper's §7 case: the straight pair pointing at the centre, its shape rates nudged. The
sixth-order composition keeps the energy to rounding over 200 orbits."""),
    ("code", """orbit = 2 * np.pi
traj = rl.simulate(model, x0=[1, 0, np.pi], xdot0=[0, 0.01, -0.01], nu_dot0=1.0000375,
                   t_end=200 * orbit, dt=orbit / 32, method="composition6", save_every=4)
err = np.max(np.abs(traj.energy - traj.energy[0])) / abs(traj.energy[0])
print(traj.status, f"max |ΔE/E| = {err:.2e}")
assert traj.status == "ok" and err < 1e-12

fig, ax = plt.subplots(2, 1, figsize=(7, 5))
first = traj.time <= 5 * orbit
ax[0].plot(traj.time[first] / orbit, traj.x[first, 1], label="α")
ax[0].plot(traj.time[first] / orbit, traj.x[first, 2] - np.pi, label="β − π")
ax[0].set_ylabel("angle (rad)"); ax[0].set_xlabel("orbits (the first 5)"); ax[0].legend(loc="upper right")
ax[1].plot(traj.time / orbit, (traj.energy - traj.energy[0]) / abs(traj.energy[0]), ",")
ax[1].set_ylabel("ΔE/|E₀|"); ax[1].set_xlabel("orbits")
fig.suptitle("x₂ perturbed (paper §7, case 1): the pair librates; the energy stays at rounding")
fig.tight_layout()
plt.show()"""),
    ("md", """## Holding the unstable x₄ with the hinge torque

x₄ (α = β = π/6 on its family) has a real pair ±0.502: it is unstable. The hinge torque alone
reaches every mode; the LQR feedback, run by the forced variational integrator, holds it."""),
    ("code", """x4 = eqs.family("x4").at(alpha=np.pi / 6)
ctl = rl.control.lqr(model, x4, "hinge")
print("controllable:", ctl.controllable, " closed loop:", np.round(sorted(ctl.closed_loop_spectrum, key=np.real), 3))
start = x4.x + [0, 1e-3, -5e-4]
free = rl.simulate(model, start, [0, 0, 0], momentum=x4.momentum, t_end=40.0, dt=0.1)
held = rl.simulate(model, start, [0, 0, 0], momentum=x4.momentum, t_end=40.0, dt=0.1, force=ctl)
dev = lambda tr: np.abs(np.angle(np.exp(1j * (tr.x[:, 1:] - x4.x[1:])))).max(axis=1)
late = held.time > 10
assert held.ok and dev(held)[late].max() < 2e-4 and dev(free).max() > 0.1   # held near x4; the free motion leaves
print(f"free: {free.status} at t = {free.time[-1]:.1f}, max deviation {dev(free).max():.2f} rad; "
      f"held: {held.status}, after t = 10 at most {dev(held)[late].max():.1e} rad")
plt.figure(figsize=(7, 3))
plt.semilogy(free.time, dev(free), label="free")
plt.semilogy(held.time, dev(held), label="LQR on the hinge")
plt.xlabel("time"); plt.ylabel("max |Δangle| (rad)"); plt.legend(); plt.title("x₄, α = π/6")
plt.show()"""),
    ("md", """## A stability atlas over hinge mass and length

A small sweep (in this process; `scheduler=None` runs it on a local Dask cluster): the atlas is
gridded, one dimension per swept parameter."""),
    ("code", """from routhlab.analysis import sweep
from routhlab.analysis.plots import plot_atlas
pair = rl.models.hinged_pair(length=0.005, hinge_mass=0.05)
atlas = sweep(pair, ["hinge_mass=0.0:0.1:3", "length=0.004:0.006:3"], "equilibria", "tour-atlas.nc",
              scheduler="serial", radius=1.0)
print(atlas["verdict_by_label"].sel(hinge_mass=0.1, length=0.005).values, "for", atlas["paper_label"].values.tolist())
plot_atlas(atlas, "x1", mark={"hinge_mass": 0.0, "length": 0.005})
plt.show()"""),
]


def build() -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.cells = [nbformat.v4.new_markdown_cell(src) if kind == "md" else nbformat.v4.new_code_cell(src)
                for kind, src in CELLS]
    return nb


def execute(nb, cwd) -> nbformat.NotebookNode:
    NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(cwd)}}).execute()
    return nb


if __name__ == "__main__":
    import tempfile
    nb = build() if "--check" not in sys.argv else nbformat.read(PATH, as_version=4)
    with tempfile.TemporaryDirectory() as d:
        execute(nb, d)
    if "--check" not in sys.argv:
        nbformat.write(nb, str(PATH))
