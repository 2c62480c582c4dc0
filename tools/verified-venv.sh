#!/usr/bin/env bash
# A Python virtualenv with a requirements file installed, every download checked against the
# SHA-256 the file lists (pip --require-hashes); safe to run repeatedly. Used by
# training/setup.sh and tests/interop/setup.sh.
#
#   tools/verified-venv.sh NAME VENV REQUIREMENTS IMPORTS [PIP_ARGS...]
#
#  NAME          what messages call it (training, interop); the stamp is VENV/.seastate-NAME-stamp
#  IMPORTS       a Python statement run afterwards: the packages must import
#  PIP_ARGS      more arguments for pip install (--no-deps)
#
# Skipped when the stamp records the requirements' hash and the Python version. A virtualenv of
# another Python version, or one not installed with verified hashes, is rebuilt from scratch
# (pip does not re-check packages already installed). Prints what it did on stdout; on failure
# one line "NAME setup failed: ..." and pip's last lines on stderr, exit 1.
set -euo pipefail

NAME="$1" VENV="$2" REQS="$3" IMPORTS="$4"
shift 4
LOG="$(mktemp "${TMPDIR:-/tmp}/seastate-$NAME-setup.XXXXXX")"
trap 'rm -f "$LOG"' EXIT

fail() {
  echo "$NAME setup failed: $1" >&2
  if [[ -s "$LOG" ]]; then tail -n 40 "$LOG" >&2; fi
  exit 1
}

# pip's report of a download whose SHA-256 is not listed, as one line: the file and its hash.
hash_mismatch() {
  grep -q 'DO NOT MATCH THE HASHES' "$LOG" || return 1
  local url got
  url="$(grep -A1 'DO NOT MATCH THE HASHES' "$LOG" | grep -o 'https://[^ ]*' | head -n 1)"
  got="$(awk '$1 == "Got" { print $2; exit }' "$LOG")"
  url="${url%%#*}"
  echo "SHA-256 mismatch for ${url##*/}: got $got, not one listed in $REQS"
}

# When the disk is nearly full pip's own message may not even reach the log: say so.
disk_note() {
  local where free
  for where in "$(dirname "$VENV")" "${TMPDIR:-/tmp}"; do
    free="$(df -Pm "$where" 2>/dev/null | awk 'NR == 2 { print $4 }')"
    if [[ -n "$free" && "$free" -lt 2048 ]]; then
      echo " (only $free MB free on the disk of $where)"
      return
    fi
  done
}

command -v python3 >/dev/null 2>&1 || fail "'python3' not found on PATH"
reqs_hash() { python3 -c 'import hashlib, sys; print(hashlib.sha256(open(sys.argv[1], "rb").read()).hexdigest())' "$REQS"; }
py_version() { "$1" -c 'import sys; print("%d.%d" % sys.version_info[:2])'; }

# One set-up at a time per virtualenv (tests and users may start several): the others wait,
# then find it up to date.
mkdir -p "$(dirname "$VENV")"
if command -v flock >/dev/null 2>&1; then
  exec 9>"$VENV.lock"
  flock 9
fi

stamp="$VENV/.seastate-$NAME-stamp"
want="requirements=$(reqs_hash) python=$(py_version python3) hashes=verified"
if [[ -x "$VENV/bin/python" && -f "$stamp" && "$(cat "$stamp")" == "$want" ]]; then
  echo "up to date ($VENV)"
  exit 0
fi
if [[ -x "$VENV/bin/python" && -f "$VENV/pyvenv.cfg" ]] \
   && { [[ "$(py_version "$VENV/bin/python" 2>/dev/null)" != "$(py_version python3)" ]] \
        || [[ "$(cat "$stamp" 2>/dev/null)" != *" hashes=verified" ]]; }; then
  rm -rf "$VENV"
fi
if [[ ! -x "$VENV/bin/python" ]]; then
  python3 -m venv "$VENV" >>"$LOG" 2>&1 || fail "python3 -m venv $VENV (is the python3-venv package installed?)"
fi
# pip keeps every wheel it downloads until its install ends, so one call for the training
# recipe's 4.8 GB environment needs 7.4 GB of disk at its peak. A file installed with --no-deps
# lists every package by itself, so it is installed a few packages at a time: the peak is the
# environment plus one batch's downloads.
batches="$(mktemp -d "${TMPDIR:-/tmp}/seastate-$NAME-reqs.XXXXXX")"
trap 'rm -f "$LOG"; rm -rf "$batches"' EXIT
per_batch=1000000
if [[ " $* " == *" --no-deps "* ]]; then per_batch=6; fi
python3 - "$REQS" "$batches" "$per_batch" <<'PY' || fail "cannot read $REQS"
import sys
reqs, out, per_batch = sys.argv[1], sys.argv[2], int(sys.argv[3])
entries, entry = [], ""
for line in open(reqs):
    line = line.split(" #")[0].strip() if not line.lstrip().startswith("#") else ""
    if not line:
        continue
    entry += line.rstrip("\\").strip() + " "
    if not line.endswith("\\"):
        entries.append(entry.strip())
        entry = ""
for k in range(0, len(entries), per_batch):
    with open(f"{out}/{k // per_batch:03d}.txt", "w") as f:
        f.write("\n".join(entries[k:k + per_batch]) + "\n")
PY
for batch in "$batches"/*.txt; do
  "$VENV/bin/python" -m pip install --disable-pip-version-check --no-input --no-cache-dir -q \
    --require-hashes "$@" -r "$batch" >>"$LOG" 2>&1 \
    || fail "$(hash_mismatch || echo "pip install --require-hashes $* -r $REQS$(disk_note)")"
done
"$VENV/bin/python" -c "$IMPORTS" >>"$LOG" 2>&1 || fail "installed Python packages do not import"
printf '%s' "$want" > "$stamp"
echo "installed requirements into $VENV"
