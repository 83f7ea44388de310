#!/usr/bin/env bash
# Set up the environment (first time only) and run the test suite.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
bash "$here/bootstrap.sh"
bash "$here/tools/ensure-chromium.sh"
cd "$here"
# -n auto: one pytest worker per core (pytest-xdist), --dist loadfile: a file's tests on one worker,
# so that a model used in one file is compiled once; the workers share the kept kernel cache
# (tests/conftest.py)
exec "$here/.venv/bin/python" -m pytest -q -n auto --dist loadfile "$@"
