#!/usr/bin/env bash
# Reproduces the figures of docs/results.md: campaign -> fusion -> dataset -> training ->
# evaluation, for the `realistic` and `thesis-irregular` protocols.
#
#   bash tools/reproduce-results.sh realistic|thesis-irregular WORKDIR [COUNT]
#
# COUNT: cases of the campaign (default: the preset's, 6000 / 24000). Needs about 7 GB
# (realistic, fused copies kept for the elevation floor) or 29 GB (thesis-irregular) of disk;
# on a 2-core machine the realistic run takes about 2.5 h, most of it training (time-limited to
# 80 minutes), thesis-irregular about 1.5 h. Training runs on a CUDA GPU when there is one.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
protocol="${1:?realistic or thesis-irregular}"
work="${2:?work folder}"
count=()
[[ -n "${3:-}" ]] && count=(--count "$3")
cd "$REPO"
cargo build --release --quiet
bash training/setup.sh
BIN="$REPO/target/release/seastate"
PY="$REPO/target/training-venv/bin/python"
mkdir -p "$work"

"$BIN" simulate --campaign "$protocol" "${count[@]}" -o "$work/sim"
case "$protocol" in
  realistic)
    # Fused copies are kept: the annotated test recordings carry the true elevation (floor).
    "$BIN" fuse "$work"/sim/*.mcap -o "$work/fused"
    "$BIN" dataset build "$work/fused" --stride 20 -o "$work/data.parquet"
    "$PY" training/train.py --data "$work/data.parquet" --out "$work/model.onnx" --time-limit 80
    "$BIN" evaluate --dataset "$work/data.parquet" --model "$work/model.onnx" -o "$work/eval-test"
    # The test split's recordings, annotated with windows where the table's are (stride 20 s),
    # scored with the floor from the true wave elevation over the same windows.
    "$PY" - "$work/data.parquet" > "$work/test-cases.txt" <<'PYEOF'
import sys, pyarrow.parquet as pq
t = pq.read_table(sys.argv[1], columns=["case_id", "split"]).to_pydict()
print("\n".join(sorted({c for c, s in zip(t["case_id"], t["split"]) if s == "test"})))
PYEOF
    sed "s|^|$work/fused/|; s|$|.mcap|" "$work/test-cases.txt" | xargs "$BIN" annotate \
      --model "$work/model.onnx" --stride 20 -o "$work/annotated" >/dev/null
    "$BIN" evaluate "$work"/annotated/*.mcap -o "$work/eval-recordings"
    ;;
  thesis-irregular|thesis-irregular-noisy)
    # One 40-s window per case, fused in memory (no fused copies on disk).
    "$BIN" dataset build "$work/sim" --fuse -o "$work/data.parquet"
    "$PY" training/train.py --data "$work/data.parquet" --out "$work/model.onnx" --time-limit 35
    "$BIN" evaluate --dataset "$work/data.parquet" --model "$work/model.onnx" -o "$work/eval-test"
    ;;
  *) echo "unknown protocol $protocol" >&2; exit 2 ;;
esac
