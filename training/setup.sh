#!/usr/bin/env bash
# Prepare the training recipe's Python environment; safe to run repeatedly.
#
#  A virtualenv at ${SEASTATE_TRAINING_VENV:-<repo>/target/training-venv} with
#  training/requirements.txt installed (--no-deps: the file pins every package, see it for
#  why PyTorch brings its CUDA libraries even on a CPU-only machine).
#  Skipped when its stamp file records the current requirements.txt hash and Python version.
#
# Prints one line saying what it did. Needs python3 (with venv) and about 5 GB of disk.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
VENV="${SEASTATE_TRAINING_VENV:-$REPO/target/training-venv}"
REQS="$HERE/requirements.txt"
LOG="$(mktemp "${TMPDIR:-/tmp}/seastate-training-setup.XXXXXX")"
trap 'rm -f "$LOG"' EXIT

fail() {
  echo "training setup failed: $1" >&2
  [[ -s "$LOG" ]] && tail -n 40 "$LOG" >&2
  exit 1
}

command -v python3 >/dev/null 2>&1 || fail "'python3' not found on PATH"

reqs_hash() { python3 -c 'import hashlib, sys; print(hashlib.sha256(open(sys.argv[1], "rb").read()).hexdigest())' "$REQS"; }
py_version() { "$1" -c 'import sys; print("%d.%d" % sys.version_info[:2])'; }

stamp="$VENV/.seastate-training-stamp"
want="requirements=$(reqs_hash) python=$(py_version python3)"
did="up to date ($VENV)"
if [[ ! -x "$VENV/bin/python" || ! -f "$stamp" || "$(cat "$stamp")" != "$want" ]]; then
  # A virtualenv made by another Python version is rebuilt from scratch.
  if [[ -x "$VENV/bin/python" && -f "$VENV/pyvenv.cfg" ]] \
     && [[ "$(py_version "$VENV/bin/python" 2>/dev/null)" != "$(py_version python3)" ]]; then
    rm -rf "$VENV"
  fi
  if [[ ! -x "$VENV/bin/python" ]]; then
    mkdir -p "$(dirname "$VENV")"
    python3 -m venv "$VENV" >>"$LOG" 2>&1 || fail "python3 -m venv $VENV (is the python3-venv package installed?)"
  fi
  "$VENV/bin/python" -m pip install --disable-pip-version-check --no-input -q --no-deps -r "$REQS" >>"$LOG" 2>&1 \
    || fail "pip install --no-deps -r $REQS"
  "$VENV/bin/python" -c 'import torch, torch.nn, torch.onnx, onnx, onnxscript, onnxruntime, pyarrow.parquet, numpy, pytest' >>"$LOG" 2>&1 \
    || fail "installed Python packages do not import"
  printf '%s' "$want" > "$stamp"
  did="installed requirements into $VENV"
fi

echo "training setup: $did"
