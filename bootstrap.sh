#!/usr/bin/env bash
# Create (once) the project's virtual environment in .venv and install routhlab into it.
# Sourced by run.sh and test.sh; safe to run again (it does nothing when .venv is current).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="$here/.venv"
stamp="$venv/.routhlab-installed"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
if [ ! -f "$stamp" ] || [ "$here/pyproject.toml" -nt "$stamp" ]; then
  "$venv/bin/python" -m pip install --quiet --upgrade pip >/dev/null 2>&1 || true
  "$venv/bin/python" -m pip install --quiet -e "$here[all,dev]"
  touch "$stamp"
fi
