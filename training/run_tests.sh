#!/usr/bin/env bash
# Set up the training environment (once; see setup.sh) and run the recipe's tests on the CPU.
# Extra arguments go to pytest, e.g. `bash training/run_tests.sh -k parity`.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
VENV="${SEASTATE_TRAINING_VENV:-$REPO/target/training-venv}"
bash "$HERE/setup.sh"
cd "$HERE"
exec "$VENV/bin/python" -m pytest -q -p no:cacheprovider tests "$@"
