#!/usr/bin/env bash
# The main job: set up the environment (first time only), then re-derive Sanyal, Bloch &
# McClamroch (2004) with routhlab into results/ (report.html, report.md, data/).
# Extra arguments go to `routhlab reproduce` (e.g. --quick).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
bash "$here/bootstrap.sh"
"$here/.venv/bin/routhlab" reproduce sanyal2004 --out "$here/results" "$@"
