#!/usr/bin/env bash
# Speed and peak memory of the estimator with the built-in model (or MODEL):
#
#   bash benches/annotate.sh [TABLE.parquet] [MODEL.onnx]
#   SEASTATE_BIN=path/to/seastate bash benches/annotate.sh ...   (skip the build)
#
# 1. Inference alone: `evaluate --dataset` on the table's test split (one ONNX Runtime thread,
#    batches of 64); windows per second from its report.json (table reading not counted).
# 2. The whole stage: `annotate` of a 1-hour recording (CO acceleration at 20 Hz from 4 fused
#    IMUs, written by simulate + fuse first) with the default 10-s stride, one worker: wall time,
#    windows, hours of recording annotated per minute, peak RSS. Then the same with --stride 40.
# Results go to docs/performance.md.
set -euo pipefail
# shellcheck source=benches/release-bin.sh
source "$(dirname "${BASH_SOURCE[0]}")/release-bin.sh"
WORK="$REPO/target/bench-annotate"
mkdir -p "$WORK"
TABLE="${1:-}"
MODEL=()
[[ -n "${2:-}" ]] && MODEL=(--model "$2")

if [[ -n "$TABLE" ]]; then
  "$BIN" evaluate --dataset "$TABLE" "${MODEL[@]}" -o "$WORK/eval" --force >/dev/null
  python3 -c 'import json,sys; s=json.load(open(sys.argv[1]))["speed"]; print("inference: %d windows in %.2f s, %.0f windows/s (1 thread, batch %d)" % (s["windows"], s["inference_s"], s["windows_per_s"], s["batch"]))' "$WORK/eval/report.json"
fi

secs=3600
raw="$WORK/raw-$secs.mcap"
fused="$WORK/fused-$secs.mcap"
if [[ ! -f "$fused" ]]; then
  "$BIN" simulate --hs 0.05 --tp 1.1 --direction 150 --spectrum jonswap --noise thesis --imu-rate 20 \
    --duration "$secs" --record imu -o "$raw" --force >/dev/null 2>&1
  "$BIN" fuse "$raw" -o "$fused" --force --jobs 1 >/dev/null
fi
printf '%-8s %8s %10s %12s %16s %12s\n' record stride wall_s windows hours_per_min peak_rss_MB
for stride in 10 40; do
  stats="$WORK/time-$stride.txt"
  /usr/bin/time -f '%e %M' -o "$stats" "$BIN" annotate "$fused" -o "$WORK/out-$stride.mcap" --force --jobs 1 \
    --stride "$stride" "${MODEL[@]}" >/dev/null
  read -r wall rss_kb < "$stats"
  windows=$(( (secs - 40) / stride + 1 ))
  awk -v s="$secs" -v st="$stride" -v w="$wall" -v n="$windows" -v r="$rss_kb" \
    'BEGIN { printf "%-8s %8s %10.2f %12d %16.1f %12.1f\n", s "s", st "s", w, n, (s / 3600) / (w / 60), r / 1024 }'
done
