#!/usr/bin/env bash
# Speed and peak memory of `seastate fuse`, offline (zero phase) and causal, on simulated
# recordings of 4 IMUs at 100 Hz (Table 10 rig) with the pose at 50 Hz.
#
#   bash benches/fuse.sh [SECONDS...]      (default: 600 3600)
#
# Prints, per record length and path: wall time, IMU samples per second (one sample = one
# IMU's reading at one instant), and peak resident memory from /usr/bin/time. One worker
# (--jobs 1), so the figures are per core. Results go to docs/performance.md.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
cd "$REPO"
cargo build --release --quiet
BIN="$REPO/target/release/seastate"
WORK="$REPO/target/bench-fuse"
mkdir -p "$WORK"
lengths=("$@")
[[ ${#lengths[@]} -gt 0 ]] || lengths=(600 3600)
printf '%-8s %-8s %10s %14s %12s\n' record path wall_s samples_per_s peak_rss_MB
for secs in "${lengths[@]}"; do
  input="$WORK/in-$secs.mcap"
  if [[ ! -f "$input" ]]; then
    "$BIN" simulate --hs 0.05 --tp 1.1 --direction 150 --duration "$secs" \
      --record imu,pose=50 -o "$input" --force >/dev/null 2>&1
  fi
  samples=$((secs * 100 * 4))
  for path in offline causal; do
    flag=()
    [[ $path == causal ]] && flag=(--causal)
    out="$WORK/out-$secs-$path.mcap"
    stats="$WORK/time-$secs-$path.txt"
    /usr/bin/time -f '%e %M' -o "$stats" "$BIN" fuse "$input" -o "$out" --force --jobs 1 "${flag[@]}" >/dev/null
    read -r wall rss_kb < "$stats"
    awk -v s="$secs" -v p="$path" -v w="$wall" -v n="$samples" -v r="$rss_kb" \
      'BEGIN { printf "%-8s %-8s %10.2f %14.0f %12.1f\n", s "s", p, w, n / w, r / 1024 }'
  done
done
