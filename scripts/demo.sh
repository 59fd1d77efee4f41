#!/usr/bin/env bash
# The main job: sets up the environment, trains the CVAE-DMP on the built-in synthetic
# digits 1, 2, 3, 7, runs the paper's evaluation protocol and writes results/demo/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${CVAE_DMP_VENV:-$HOME/.cache/cvae_dmp/venv}"
bash "$root/scripts/setup.sh"
cd "$root"
"$venv/bin/cvae-dmp" demo --out "${1:-results/demo}"
