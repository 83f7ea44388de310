#!/usr/bin/env bash
# The main job: set up the environment (first time only), then print the hinged pair's
# model summary, closed-form mechanics and Routh-reduced quantities.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
bash "$here/bootstrap.sh"
"$here/.venv/bin/routhlab" show hinged-pair --length 0.005
"$here/.venv/bin/routhlab" formulas hinged-pair --length 0.005 "$@"
