#!/usr/bin/env bash
# Peak memory and wall time of `fuse` and `annotate` on long DP records: a simulated record of
# the 4 IMUs of Table 10 at 100 Hz with the pose at 50 Hz, HOURS long (default 3).
#
#   bash benches/long-record.sh [HOURS...]
#   SEASTATE_BIN=path/to/seastate bash benches/long-record.sh ...   (skip the build)
#
# Per length: fuse offline (zero phase: in blocks over several passes beyond 2.4 M IMU samples,
# about 100 minutes of four IMUs at 100 Hz) and causal, annotate of the causal output, and
# annotate --fuse of the raw record; wall time and peak resident memory from /usr/bin/time, one
# worker (--jobs 1). Results go to docs/performance.md.
set -euo pipefail
# shellcheck source=benches/release-bin.sh
source "$(dirname "${BASH_SOURCE[0]}")/release-bin.sh"
WORK="${SEASTATE_BENCH_DIR:-$REPO/target/bench-long}"
mkdir -p "$WORK"
hours=("$@")
[[ ${#hours[@]} -gt 0 ]] || hours=(3)
# SKIP_OFFLINE=1 leaves out the offline fuse and annotate --fuse (the slow ones: a long record is
# read once per pass).
printf '%-6s %-22s %10s %12s %10s\n' hours run wall_s peak_rss_MB input_MB
run() {
  local h=$1 name=$2 input=$3; shift 3
  local stats="$WORK/time-$h-$name.txt"
  /usr/bin/time -f '%e %M' -o "$stats" "$BIN" "$@" >/dev/null
  read -r wall rss_kb < "$stats"
  awk -v h="$h" -v n="$name" -v w="$wall" -v r="$rss_kb" -v s="$(stat -c %s "$input")" \
    'BEGIN { printf "%-6s %-22s %10.1f %12.1f %10.0f\n", h, n, w, r / 1024, s / 1e6 }'
}
for h in "${hours[@]}"; do
  secs=$(awk -v h="$h" 'BEGIN { printf "%d", h * 3600 }')
  raw="$WORK/raw-$h.mcap"
  if [[ ! -f "$raw" ]]; then
    "$BIN" simulate --hs 0.05 --tp 1.1 --direction 150 --duration "$secs" \
      --record imu,pose=50 -o "$raw" --force >/dev/null 2>&1
  fi
  if [[ -z "${SKIP_OFFLINE:-}" ]]; then
    run "$h" "fuse offline" "$raw" fuse "$raw" -o "$WORK/fused-offline-$h.mcap" --force --jobs 1
  fi
  run "$h" "fuse --causal" "$raw" fuse "$raw" -o "$WORK/fused-$h.mcap" --force --jobs 1 --causal
  run "$h" "annotate (fused)" "$WORK/fused-$h.mcap" annotate "$WORK/fused-$h.mcap" \
    -o "$WORK/annotated-$h.mcap" --force --jobs 1
  if [[ -z "${SKIP_OFFLINE:-}" ]]; then
    run "$h" "annotate --fuse (raw)" "$raw" annotate --fuse "$raw" -o "$WORK/annotated-raw-$h.mcap" \
      --force --jobs 1
  fi
done
