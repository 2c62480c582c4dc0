#!/usr/bin/env bash
# Prepare the tools for the MCAP interop checks; safe to run repeatedly.
#
#  - Python: a virtualenv at ${SEASTATE_INTEROP_VENV:-<repo>/target/interop-venv}
#    with tests/interop/requirements.txt installed (for check_mcap.py, npTDMS for
#    dump_tdms.py / write_tdms.py, and pyarrow for read_dataset.py), with
#    --require-hashes: every download must have one of the SHA-256 listed there.
#    Skipped when its stamp file records the current requirements.txt hash.
#  - Node: tests/interop/node_modules from package-lock.json (for check_mcap.mjs).
#    Skipped when node_modules already matches the lock file.
#
# Prints one line saying what it did. Needs python3 (with venv), node and npm.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
VENV="${SEASTATE_INTEROP_VENV:-$REPO/target/interop-venv}"
REQS="$HERE/requirements.txt"
LOG="$(mktemp "${TMPDIR:-/tmp}/seastate-interop-setup.XXXXXX")"
trap 'rm -f "$LOG"' EXIT

fail() {
  echo "interop setup failed: $1" >&2
  if [[ -s "$LOG" ]]; then tail -n 40 "$LOG" >&2; fi
  exit 1
}

hash_of() {
  if command -v sha256sum >/dev/null 2>&1; then
    sha256sum "$@" | awk '{print $1}' | tr -d '\n'
  else
    python3 -c 'import hashlib,sys; print("".join(hashlib.sha256(open(p,"rb").read()).hexdigest() for p in sys.argv[1:]), end="")' "$@"
  fi
}

for tool in python3 node npm; do
  command -v "$tool" >/dev/null 2>&1 || fail "'$tool' not found on PATH"
done

# --- Python virtualenv -------------------------------------------------------
py_did="python: $("$REPO/tools/verified-venv.sh" interop "$VENV" "$REQS" \
  'import mcap.reader, jsonschema, zstandard, lz4.frame, nptdms, pyarrow.parquet')" || exit 1

# --- Node modules ------------------------------------------------------------
node_did="node: up to date"
node_stamp="$HERE/node_modules/.seastate-interop-stamp"
node_state() {
  local files=("$HERE/package.json")
  [[ -f "$HERE/package-lock.json" ]] && files+=("$HERE/package-lock.json")
  echo "npm=$(hash_of "${files[@]}") node=$(node --version)"
}
if [[ ! -f "$node_stamp" || "$(cat "$node_stamp")" != "$(node_state)" ]]; then
  if [[ -f "$HERE/package-lock.json" ]]; then
    (cd "$HERE" && npm ci --no-audit --no-fund --loglevel=error) >>"$LOG" 2>&1 || fail "npm ci in $HERE"
    node_did="node: npm ci in tests/interop"
  else
    (cd "$HERE" && npm install --no-audit --no-fund --loglevel=error) >>"$LOG" 2>&1 || fail "npm install in $HERE"
    node_did="node: npm install in tests/interop (no package-lock.json, so one was written)"
  fi
  node_state > "$node_stamp"
fi

echo "interop setup: $py_did; $node_did"
