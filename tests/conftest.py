import contextlib
import os
from pathlib import Path

import numpy as np
import pytest

# One kernel cache for the whole suite, shared by its workers and kept between runs and between
# clones: $ROUTHLAB_TEST_CACHE, else $XDG_CACHE_HOME/routhlab/test-kernels (~/.cache/...), apart
# from the cache of routhlab's users. It is sound to keep because the cache key hashes every source
# file and library version the generated module depends on, and each module is checked against
# its checksum before use (mechanics/codegen.py); test_codegen.py::
# test_a_fresh_cache_derives_and_compiles_from_scratch runs one model from an empty private cache,
# so code generation itself is exercised on every run.
_CACHE = os.environ.get("ROUTHLAB_TEST_CACHE") or str(
    Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "routhlab" / "test-kernels")
Path(_CACHE).mkdir(parents=True, exist_ok=True)
os.environ["ROUTHLAB_CACHE"] = _CACHE


@pytest.fixture(scope="session")
def cache_root():
    return _CACHE


@pytest.fixture
def rng():
    return np.random.default_rng(20041)


def random_hinged_state(rng, l, regular=True):
    """A random state of the hinged pair away from the collinear set (|sin(α+β)| > 0.2)."""
    while True:
        r = rng.uniform(0.8, 1.5)
        a, b = rng.uniform(-np.pi, np.pi, 2)
        if not regular or abs(np.sin(a + b)) > 0.2:
            break
    q = np.array([r, rng.uniform(0, 2 * np.pi), a, b])
    qd = np.array([rng.normal(0, 0.05), 1.0 + rng.normal(0, 0.05), rng.normal(0, 0.5), rng.normal(0, 0.5)])
    return q, qd


@contextlib.contextmanager
def lock_held_by_a_live_process(out):
    """``<out>.lock`` naming a process that is alive (a sleeping child) for the duration; yields its pid."""
    import socket
    import subprocess
    import sys
    holder = subprocess.Popen([sys.executable, "-c", "import time; print('up', flush=True); time.sleep(60)"],
                              stdout=subprocess.PIPE, text=True)
    try:
        holder.stdout.readline()
        Path(str(out) + ".lock").write_text(f"{holder.pid} {socket.gethostname()}")
        yield holder.pid
    finally:
        holder.kill()
        holder.wait()


def envelope(stdout: str, command: str):
    """The result of a ``--json`` document, after checking its envelope (docs/cli.md "JSON output"):
    strict JSON (no NaN/Infinity literals), schema, version, command."""
    import json

    import routhlab

    def strict(tok):
        raise AssertionError(f"non-standard JSON literal {tok!r} in --json output")
    doc = json.loads(stdout, parse_constant=strict)
    assert set(doc) >= {"routhlab_version", "schema", "command", "argv", "result"}, sorted(doc)
    assert doc["schema"] == "routhlab.cli/1" and doc["routhlab_version"] == routhlab.__version__
    assert doc["command"] == command, (doc["command"], command)
    return doc["result"]
