"""The built wheel is the package (issue 14): built from the checkout, installed into a fresh virtual
environment (the wheel alone — its dependencies come from this environment's site-packages through a
path file, so nothing downloads), run from outside the checkout: `routhlab --version`, a packaged
example model loads, and `routhlab reproduce sanyal2004 --quick` writes its report."""

import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import routhlab as rl

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_installs_and_runs_in_a_fresh_venv(tmp_path):
    dist = tmp_path / "dist"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "--no-build-isolation",
                            "-w", str(dist), "-q"], capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stderr[-3000:]
    (whl,) = dist.glob("routhlab-*.whl")
    import zipfile
    names = zipfile.ZipFile(whl).namelist()
    for f in ("routhlab/examples/three_link_chain.toml", "routhlab/examples/tour.ipynb",
              "routhlab/integrators/kernels/gauss.py", "routhlab/mechanics/kernels/reduced.py"):
        assert f in names, f
    assert any(n.endswith("entry_points.txt") for n in names) and any("LICENSE" in n for n in names)
    venv = tmp_path / "venv"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}   # nothing of the checkout
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=300, env=env)
    py = venv / "bin" / "python"
    inst = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q", str(whl)],
                          capture_output=True, text=True, timeout=600, env=env)
    assert inst.returncode == 0, inst.stderr[-3000:]
    assert (venv / "bin" / "routhlab").is_file(), inst.stdout + inst.stderr
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True, env=env).stdout.strip()
    # the dependencies: this environment's site-packages, after the venv's own (its routhlab is the wheel's;
    # a path file's directory gets no .pth processing, so this checkout's editable hook does not run there)
    Path(site, "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    run = lambda *a, **kw: subprocess.run([*a], capture_output=True, text=True, cwd=tmp_path, env=env,  # noqa: E731
                                          timeout=kw.get("timeout", 600))
    res = run(str(venv / "bin" / "routhlab"), "--version")
    assert res.returncode == 0 and res.stdout.strip() == f"routhlab {rl.__version__}", res.stderr
    res = run(str(py), "-c", "import routhlab as rl; m = rl.load_model(rl.examples.path('three_link_chain.toml')); "
              "print(rl.__file__); print(m.name, m.n, sorted(rl.examples.names()))")
    assert res.returncode == 0, res.stderr[-3000:]
    where, what = res.stdout.strip().splitlines()
    assert Path(where).resolve().is_relative_to(venv.resolve()), where          # the wheel's, not the checkout's
    assert what.split()[1] == "4" and "three_link_chain.toml" in what
    res = run(str(venv / "bin" / "routhlab"), "reproduce", "sanyal2004", "--out", "rep", "--quick", timeout=1200)
    assert res.returncode == 0, res.stderr[-3000:]
    assert (tmp_path / "rep" / "report.html").is_file() and "where the paper is wrong" in res.stdout
