#!/usr/bin/env bash
# Dataset benchmark (docs/performance.md, "Dataset").
#
#   bash benches/dataset.sh [COUNT] [WORKDIR]      # default 2000 cases in target/dataset-bench
#
# Simulates COUNT cases of the thesis-irregular campaign (40 s, 4 IMUs at 100 Hz and the true
# CO acceleration, as the preset records them), fuses them with `seastate fuse`, and times
# `seastate dataset build` three ways: from the fused files (/co/acceleration), fusing on the
# fly (--fuse, from the simulated files), and from the simulator's exact acceleration
# (--topic /truth/co_acceleration). Then `dataset stats`. Wall time and peak resident memory
# from /usr/bin/time; file sizes from du.
set -euo pipefail

COUNT="${1:-2000}"
REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WORK="${2:-$REPO/target/dataset-bench}"
TARGET="${CARGO_TARGET_DIR:-$REPO/target}"
BIN="$TARGET/release/seastate"

(cd "$REPO" && cargo build --release --locked --bin seastate)
mkdir -p "$WORK"
timed() {
  # timed LABEL COMMAND...: prints LABEL, wall seconds and peak RSS.
  local label="$1"
  shift
  /usr/bin/time -f "$label: %e s wall, %U s user + %S s system, peak RSS %M KB" "$@" >"$WORK/$label.out" 2>"$WORK/$label.err" || {
    tail -5 "$WORK/$label.err"
    return 1
  }
  tail -1 "$WORK/$label.err"
  tail -n 4 "$WORK/$label.out"
}

echo "machine: $(nproc) cores, $(free -g | awk '/Mem:/ {print $2}') GB; $COUNT cases"
if [[ ! -f "$WORK/raw/manifest.csv" ]] || [[ "$(($(wc -l <"$WORK/raw/manifest.csv") - 1))" != "$COUNT" ]]; then
  rm -rf "$WORK/raw" "$WORK/fused"
  timed simulate "$BIN" simulate --campaign thesis-irregular --count "$COUNT" -o "$WORK/raw"
fi
if [[ ! -d "$WORK/fused" ]] || [[ "$(ls "$WORK/fused" | wc -l)" != "$COUNT" ]]; then
  mkdir -p "$WORK/fused"
  timed fuse bash -c "find '$WORK/raw' -name '*.mcap' -print0 | xargs -0 -n 4000 '$BIN' fuse -o '$WORK/fused' --force"
fi
echo "simulated: $(du -sh "$WORK/raw" | cut -f1); fused: $(du -sh "$WORK/fused" | cut -f1)"

timed build-fused "$BIN" dataset build "$WORK/fused" -o "$WORK/fused.parquet" --force
timed build-on-the-fly "$BIN" dataset build "$WORK/raw" --fuse -o "$WORK/on-the-fly.parquet" --force
timed build-truth "$BIN" dataset build "$WORK/raw" --topic /truth/co_acceleration -o "$WORK/truth.parquet" --force
timed stats "$BIN" dataset stats "$WORK/fused.parquet" --png "$WORK/png"
ls -l "$WORK"/*.parquet

# The dataset stage over 12 × COUNT recordings (each fused file given 12 times under other
# names): reading and memory as for 12 × COUNT cases (every window is held until the
# de-duplication drops the repeats), from files already in the page cache.
rm -rf "$WORK/x12" && mkdir "$WORK/x12"
for k in $(seq -w 1 12); do
  for f in "$WORK"/fused/*.mcap; do ln -s "$f" "$WORK/x12/c$k-$(basename "$f")"; done
done
timed build-x12 "$BIN" dataset build "$WORK/x12" -o "$WORK/x12.parquet" --force
