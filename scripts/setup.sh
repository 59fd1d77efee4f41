#!/usr/bin/env bash
# Creates (or reuses) the project's virtual environment, installs the Python dependencies
# and builds and installs cvae_dmp (release wheel of the Rust core) into it.
#
#   CVAE_DMP_VENV   where the environment lives (default: ~/.cache/cvae_dmp/venv); torch is
#                   large, so it is installed once per machine and reused.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${CVAE_DMP_VENV:-$HOME/.cache/cvae_dmp/venv}"
python="${PYTHON:-python3}"

if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo (the Rust toolchain) is required to build the core" >&2
  exit 1
fi
if [[ ! -x "$venv/bin/python" ]]; then
  echo "setup: creating $venv"
  mkdir -p "$(dirname "$venv")"
  "$python" -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --upgrade pip
fi

# Reinstall the dependencies only when their list changed.
requirements="$root/requirements/dev.txt"
stamp="$venv/.cvae_dmp_requirements"
if ! cmp -s "$requirements" "$stamp" 2>/dev/null; then
  echo "setup: installing dependencies from requirements/dev.txt"
  "$venv/bin/python" -m pip install --quiet -r "$requirements"
  cp "$requirements" "$stamp"
fi

echo "setup: building and installing cvae_dmp"
"$venv/bin/python" -m pip install --quiet --no-deps --no-build-isolation --force-reinstall "$root"
echo "setup: ready ($venv)"
