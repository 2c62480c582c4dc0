#!/usr/bin/env bash
# Prepare the training recipe's Python environment; safe to run repeatedly.
#
#  A virtualenv at ${SEASTATE_TRAINING_VENV:-<repo>/target/training-venv} with
#  training/requirements.txt installed (--no-deps: the file pins every package, see it for
#  why PyTorch brings its CUDA libraries even on a CPU-only machine; --require-hashes: every
#  download must have one of the SHA-256 listed there).
#  Skipped when its stamp file records the current requirements.txt hash and Python version.
#
# Prints one line saying what it did. Needs python3 (with venv) and about 5 GB of disk.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
VENV="${SEASTATE_TRAINING_VENV:-$REPO/target/training-venv}"
REQS="$HERE/requirements.txt"
did="$("$REPO/tools/verified-venv.sh" training "$VENV" "$REQS" \
  'import torch, torch.nn, torch.onnx, onnx, onnxscript, onnxruntime, pyarrow.parquet, numpy, pytest' --no-deps)"
echo "training setup: $did"
