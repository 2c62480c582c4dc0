#!/usr/bin/env bash
# Speed of one CSAD case in seastate against MCSimPython 0.1.6 (PyPI), side by side on the same
# machine in one run. Installs MCSimPython (pinned) into target/mcsim-venv on first use.
#   bash benches/compare-mcsimpython.sh
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/mcsim-venv
if [[ ! -x $venv/bin/python ]] || ! $venv/bin/python -c 'import MCSimPython' 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check MCSimPython==0.1.6 numpy==2.4.6 scipy==1.17.1
fi
py=$("$venv/bin/python" benches/mcsimpython_case.py | tail -n 1)
py_s=$(python3 -c 'import json,sys; print(json.loads(sys.argv[1])["seconds"])' "$py")
ours=$(BENCH_CASES=${BENCH_CASES:-20} cargo bench -q --bench simulate 2>/dev/null | tee /dev/stderr | awk '/^peer-case-seconds/ {print $2}')
python3 -c 'import sys; p, s = map(float, sys.argv[1:]); print(f"MCSimPython {p:.3f} s per case; seastate {s*1e3:.2f} ms per case; ratio {p/s:.0f}x")' "$py_s" "$ours"
