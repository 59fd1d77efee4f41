#!/usr/bin/env bash
# Regenerates the committed evaluation reports under results/ with the commands of
# docs/results.md, then the README's results table from them (scripts/results_table.py).
# Needs the package installed (scripts/setup.sh) and the data in ../shared/data.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${CVAE_DMP_VENV:-$HOME/.cache/cvae_dmp/venv}"
data="${CVAE_DMP_DATA:-$root/../shared/data}"
cli="$venv/bin/cvae-dmp"
cd "$root"
"$cli" evaluate --tasks 1 2 3 7 --json results/builtin.json --markdown results/builtin.md
"$cli" evaluate --format smnist --data "$data/smnist_strokes_train.npz" --tasks 1 2 3 7 \
    --json results/smnist.json --markdown results/smnist.md
"$cli" evaluate --format smnist --data "$data/smnist_strokes_train.npz" \
    --json results/smnist_all.json --markdown results/smnist_all.md
"$cli" evaluate --format author --data "$data/author_digits" --tasks 1 2 3 7 \
    --json results/author.json --markdown results/author.md
"$venv/bin/python" -m cvae_dmp.evaluation.scaling --out results/scaling
"$cli" demo --out results/demo
"$venv/bin/python" scripts/results_table.py
