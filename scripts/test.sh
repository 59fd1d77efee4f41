#!/usr/bin/env bash
# The project's whole test suite: formatting and lints, the Rust tests, and the Python tests
# against the installed wheel. Sets up the environment first (scripts/setup.sh).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${CVAE_DMP_VENV:-$HOME/.cache/cvae_dmp/venv}"
cd "$root"
bash scripts/setup.sh

echo "== cargo fmt / clippy / test"
cargo fmt --all -- --check
cargo clippy --all-targets --features python -- -D warnings
cargo test --release

echo "== ruff"
"$venv/bin/ruff" check python tests benches
"$venv/bin/ruff" format --check python tests benches

echo "== pytest"
# Run from a folder outside the source tree so that the installed wheel is what is tested.
"$venv/bin/python" -m pytest -q -p no:cacheprovider --rootdir "$root" -c "$root/pyproject.toml" "$root/tests"
