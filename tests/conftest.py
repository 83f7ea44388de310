import os
import tempfile

import numpy as np
import pytest

# Every test session derives and compiles its kernels afresh in a private cache, so the
# tests exercise code generation and never depend on what an earlier run left behind.
_CACHE = tempfile.mkdtemp(prefix="routhlab-test-cache-")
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
