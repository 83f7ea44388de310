"""Fault injection and fuzzing (issue 17), property-based with Hypothesis: over builder keywords,
TOML text, CLI arguments and file states, every case ends in a valid result or a one-line error —
never a traceback, never NaN/inf under "ok", never a lost file.

Each property runs a bounded number of examples (derandomised, so a run is reproducible and its
time known); the cheap point-mass and hinged-pair kernels keep a CLI example at milliseconds.
"""

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import routhlab as rl
from routhlab.cli import app
from routhlab.model import ModelError, load_model

#: examples per property: 60 in the suite; ROUTHLAB_FUZZ_EXAMPLES for a longer campaign, with
#: ROUTHLAB_FUZZ_TALLY=<file> appending one JSON line per case (property, outcome) for a tally
FUZZ = settings(max_examples=int(os.environ.get("ROUTHLAB_FUZZ_EXAMPLES", 60)), deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
runner = CliRunner()


def _tally(prop: str, outcome: str) -> None:
    path = os.environ.get("ROUTHLAB_FUZZ_TALLY")
    if path:
        import json
        with open(path, "a") as f:
            f.write(json.dumps({"property": prop, "outcome": outcome}) + "\n")

#: numbers a hostile user types: ordinary, zero, negative, tiny, huge, non-finite
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                    st.sampled_from([0.0, -1.0, 1e-320, 1e-200, 1e300, 1e308, math.nan, math.inf, -math.inf]),
                    st.floats(min_value=1e-3, max_value=10.0))
VALUES = st.one_of(NUMBERS, st.text(max_size=6), st.booleans(), st.none(), st.lists(NUMBERS, max_size=3))


def _built_or_refused(prop: str, build):
    """(object, None) from build(), or (None, the ModelError) when it refused; any other exception
    is a traceback (tallied, then raised)."""
    try:
        out = build()
    except ModelError as exc:       # ModelFileError is a ModelError
        _tally(prop, "one-line error")
        return None, exc
    except Exception:
        _tally(prop, "traceback")
        raise
    _tally(prop, "ok")
    return out, None


def _one_line_error(res, prop="cli"):
    """A CLI result that is either success, a failed run (1) or a usage error (2) — never an
    unhandled exception."""
    _tally(prop, "traceback" if not (res.exception is None or isinstance(res.exception, SystemExit))
           else {0: "ok", 1: "failed run, explained", 2: "one-line error"}.get(res.exit_code, f"exit {res.exit_code}"))
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    assert res.exit_code in (0, 1, 2), (res.exit_code, res.output)
    assert "Traceback" not in res.output


@FUZZ
@given(builder=st.sampled_from(["hinged_pair", "dumbbell", "chain", "point_mass"]),
       kwargs=st.dictionaries(st.sampled_from(["length", "mass", "mu", "hinge_mass", "link_mass", "masses",
                                               "lengths", "base_mass", "stiffness", "hinge_stiffness"]),
                              VALUES, max_size=3))
def test_builders_return_a_model_or_a_model_error(builder, kwargs):
    import inspect
    fn = rl.models.BUILDERS[builder]
    kw = {k: v for k, v in kwargs.items() if k in inspect.signature(fn).parameters}
    m, exc = _built_or_refused("builders", lambda: fn(**kw))
    if exc is not None:
        assert str(exc) and "\n" not in str(exc).strip()
        return
    assert isinstance(m, rl.Model)
    assert all(math.isfinite(p.mass) and p.mass > 0 for p in m.masses)
    assert math.isfinite(m.total_mass) and m.total_mass > 0


@FUZZ
@given(text=st.one_of(st.text(max_size=200), st.binary(max_size=120).map(lambda b: b.decode("latin-1")),
                      st.builds(lambda k, v: f'[builder]\nname = "hinged_pair"\n{k} = {v}\n',
                                st.sampled_from(["length", "mass", "hinge_mass", "metric", "mu", "bogus"]),
                                st.sampled_from(['"0.005"', "0.005", "-1", "nan", "inf", "1e308", "[1, 2]", '"paper"',
                                                 "true", "{}"]))),
       binary=st.booleans())
def test_toml_files_give_a_model_or_a_model_file_error(tmp_path_factory, text, binary):
    f = tmp_path_factory.mktemp("toml") / "m.toml"
    if binary:
        f.write_bytes(text.encode("utf-8", "surrogatepass")[:80] + b"\xff\xfe")
    else:
        f.write_text(text, encoding="utf-8", errors="surrogatepass")
    m, exc = _built_or_refused("toml", lambda: load_model(f))
    if exc is not None:
        assert str(f) in str(exc) or "model" in str(exc).lower()
        return
    assert isinstance(m, rl.Model)


@FUZZ
@given(dt=st.one_of(st.sampled_from(["0", "-0.1", "nan", "inf", "1e-320", "1e300", "abc", ""]),
                    st.floats(min_value=0.01, max_value=2.0).map(repr)),
       t_end=st.one_of(st.sampled_from(["0", "-1", "nan", "inf", "1e300", "x"]),
                       st.floats(min_value=0.0, max_value=5.0).map(repr)),
       x0=st.sampled_from(["1", "0", "-1", "nan", "1e300", "1,2", "", "a"]),
       xdot0=st.sampled_from(["0", "-0.1", "nan", "1e300", "0,0"]),
       nu_dot0=st.sampled_from(["1", "0", "nan", "inf", "1e300", "-3"]),
       save_every=st.sampled_from(["1", "0", "-2", "1.5", "3"]))
def test_cli_simulate_ends_in_a_result_or_one_line(tmp_path_factory, dt, t_end, x0, xdot0, nu_dot0, save_every):
    out = tmp_path_factory.mktemp("sim") / "r.nc"
    try:
        steps = float(t_end) / float(dt)
    except (ValueError, ZeroDivisionError):
        steps = 0.0
    if math.isfinite(steps) and 2e4 < steps < 1e12:
        return      # a legitimately long run; its cost is the user's choice (not a fault)
    res = runner.invoke(app, ["simulate", "point-mass", "--x0", x0, "--xdot0", xdot0, "--nu-dot0", nu_dot0,
                              "--t-end", t_end, "--dt", dt, "--save-every", save_every, "--out", str(out)])
    _one_line_error(res, "cli simulate")
    if res.exit_code == 0:          # "ok": a finite run in the file
        tr = rl.integrators.load_trajectory(out)
        assert tr.ok and np.all(np.isfinite(tr.x)) and np.all(np.isfinite(tr.energy))
    if res.exit_code == 2:
        assert not out.exists()     # refused before anything was written


@FUZZ
@given(kind=st.sampled_from(["random", "empty", "truncated", "flipped", "foreign", "reference"]),
       seed=st.integers(0, 2**16))
def test_resume_from_a_bad_file_is_one_line_and_the_file_survives(tmp_path_factory, kind, seed):
    """--resume from a foreign, random, 100-byte, truncated or damaged file, or from a reference run
    (no checkpoint), is refused with one line and leaves the file as it was."""
    rng = np.random.default_rng(seed)
    d = tmp_path_factory.mktemp("resume")
    f = d / "r.nc"
    args = ["simulate", "point-mass", "--x0", "1.2", "--xdot0", "0.05", "--nu-dot0", "0.8", "--t-end", "2",
            "--dt", "0.01", "--out", str(f)]
    if kind in ("truncated", "flipped", "reference"):
        res = runner.invoke(app, args[:-2] + ["--t-end", "1"] + ["--out", str(f)]
                            + (["--method", "reference"] if kind == "reference" else []))
        assert res.exit_code == 0, res.output
        b = f.read_bytes()
        if kind == "truncated":
            f.write_bytes(b[: len(b) // 2])
        elif kind == "flipped":
            i = int(rng.integers(len(b) // 2, len(b)))
            f.write_bytes(b[:i] + bytes([b[i] ^ 0x55]) + b[i + 1:])
    elif kind == "random":
        f.write_bytes(rng.integers(0, 256, 100, dtype=np.uint8).tobytes())
    elif kind == "empty":
        f.write_bytes(b"")
    else:
        import xarray as xr
        xr.Dataset({"a": ("t", np.arange(3.0))}).to_netcdf(f, engine="scipy")
    before = f.read_bytes()
    if kind == "reference":
        args = args + ["--method", "reference"]
    res = runner.invoke(app, args + ["--resume"])
    _one_line_error(res, "resume")
    if kind != "flipped" or res.exit_code != 0:     # a flipped bit in padding can leave the data intact
        assert res.exit_code == 2, res.output
        assert f.read_bytes() == before
    assert not list(d.glob("*.lock"))


@pytest.mark.parametrize("cache_state", ["file", "empty_module", "garbage_module", "readonly"])
def test_a_broken_kernel_cache_is_repaired_or_bypassed(tmp_path_factory, cache_state):
    """A cache directory that is a file, read-only, or holds an empty or garbage module: the run
    still ends right (regenerated, or compiled in a private temporary cache with a warning)."""
    import subprocess
    import sys
    root = tmp_path_factory.mktemp("cache")
    cache = root / "c"
    if cache_state == "file":
        cache.write_text("not a folder")
    else:
        (cache / "kernels").mkdir(parents=True)
    code = ("import routhlab as rl; m = rl.mechanics(rl.models.point_mass()); "
            "print(repr(m.energy([1.3, 0.0], [0.1, 0.9])))")        # the energy compiles in 1.7 s, the accelerations 4.4
    env = {**os.environ, "ROUTHLAB_CACHE": str(cache)}
    if cache_state in ("empty_module", "garbage_module"):
        first = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
        assert first.returncode == 0, first.stderr
        (mod,) = (cache / "kernels").glob("routhlab_kernels_*.py")
        mod.write_text("" if cache_state == "empty_module" else "def broken(:\n")
    if cache_state == "readonly":
        os.chmod(cache / "kernels", 0o500)
        os.chmod(cache, 0o500)
    try:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    finally:
        if cache_state == "readonly":
            os.chmod(cache, 0o700)
            os.chmod(cache / "kernels", 0o700)
    assert out.returncode == 0, out.stderr
    # Kepler: E = ½(ṙ² + r²ν̇²) − μ/r at r = 1.3, ṙ = 0.1, ν̇ = 0.9 (μ = 1)
    assert float(out.stdout) == pytest.approx(0.5 * (0.01 + 1.69 * 0.81) - 1 / 1.3, rel=1e-14, abs=0)
    if cache_state in ("file",) or (cache_state == "readonly" and os.geteuid() != 0):
        assert "cannot use the kernel cache" in out.stderr
