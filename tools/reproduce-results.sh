#!/usr/bin/env bash
# Reproduces the figures of docs/results.md: campaign -> fusion -> dataset -> training ->
# evaluation, for the `realistic`, `thesis-irregular`, `robust`, `regular`, `finetune` and
# `vessel` protocols.
#
#   bash tools/reproduce-results.sh realistic|thesis-irregular|robust|regular|finetune|vessel WORKDIR [COUNT]
#
# robust: the built-in model's recipe (an ensemble of three trained on the robust campaign, seed 1,
# six channels, calibrated on campaigns/robust-calibration.json; then a copy of it fine-tuned
# on campaigns/robust-spread.json, Hs independent of Tp, and the six combined), then the held-out test sets
# of campaigns/ (robust-heldout, robust-outside, realistic-heldout, field-heldout, robust-long),
# annotated and evaluated with the floor. regular: the regular-wave model on basin-regular (seed
# 1; an ensemble of two seeds, calibrated on campaigns/basin-regular-calibration.json), tested on campaigns/basin-regular-heldout.json and thesis-regular (seed 7). finetune: the
# shipped model (models/default.onnx.pt) fine-tuned on 20 recordings of campaigns/one-vessel.json
# and tested on its other 200, against a model trained from scratch on the same 20. vessel: the
# recipe for a vessel of one's own, on a hull the built-in model never saw (default
# fixtures/vessels/wigley.nc, a Wigley hull of CSAD's size; SEASTATE_VESSEL_DATA and
# SEASTATE_VESSEL_PARTICULARS choose another): import, check, a Froude-scaled robust campaign
# (COUNT, default 6000) cut into 40-s windows every 10 s, and 300 held-out cases; a model
# trained from scratch on both cores with a cosine learning rate, for what is left of the
# recipe's hour (SEASTATE_RECIPE_MINUTES, default 60, less 4 minutes for calibration, export and
# scoring; or SEASTATE_TRAIN_MINUTES exactly), each window seen at random as recorded or as its
# port-starboard mirror image when `vessel check` finds the hull symmetric about its centre
# plane (train.py --mirror; SEASTATE_VESSEL_MIRROR=1 or 0 overrides the check), on all six CO
# accelerations (SEASTATE_VESSEL_CHANNELS, comma separated, chooses others), scored with the
# floor (docs/results.md, "A vessel of one's own"). SEASTATE_VESSEL_FINETUNE=1 also fine-tunes
# the built-in model, the two side by side on one core each (a fine-tuned model keeps the
# built-in model's channels, the same six).
#
# SEASTATE_BIN: the seastate executable to use (default: a release build made first).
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
BIN="${SEASTATE_BIN:-$REPO/target/release/seastate}"
[[ -n "${SEASTATE_BIN:-}" ]] || cargo build --release --quiet
bash training/setup.sh
PY="$REPO/target/training-venv/bin/python"
mkdir -p "$work"

heldout() { # heldout SET MODEL: a campaign file's recordings annotated (20-s stride) and scored
  "$BIN" simulate --campaign "campaigns/$1.json" -o "$work/$1"
  "$BIN" annotate --fuse --model "$2" --stride 20 "$work/$1"/*.mcap -o "$work/annotated-$1" >/dev/null
  "$BIN" evaluate "$work/annotated-$1"/*.mcap -o "$work/eval-$1"
}
case "$protocol" in
  robust)
    "$BIN" simulate --campaign robust --seed 1 "${count[@]}" -o "$work/sim"
    # The six CO accelerations (dataset build's default), 40-s windows every 10 s; both cores,
    # a cosine rate over 20 epochs, each window at random as recorded or port-starboard mirrored.
    "$BIN" dataset build "$work/sim" --fuse --stride 10 -o "$work/data.parquet"
    # Three members: two seeds on the robust campaign, one on the same vessel draws with each
    # sea-state box widened (campaigns/robust-wide.json).
    for seed in 0 2; do
      "$PY" training/train.py --data "$work/data.parquet" --out "$work/member-$seed.onnx" --seed "$seed" \
        --threads 2 --epochs 20 --schedule cosine --mirror
    done
    "$BIN" simulate --campaign campaigns/robust-wide.json "${count[@]}" -o "$work/sim-wide"
    "$BIN" dataset build "$work/sim-wide" --fuse --stride 10 -o "$work/data-wide.parquet"
    "$PY" training/train.py --data "$work/data-wide.parquet" --out "$work/member-wide.onnx" \
      --threads 2 --epochs 20 --schedule cosine --mirror
    # Combined and calibrated on vessel draws none of them saw (half to calibrate, half to test).
    "$BIN" simulate --campaign campaigns/robust-calibration.json -o "$work/calibration"
    "$BIN" dataset build "$work/calibration" --fuse --stride 20 --split 0,0.5,0.5 -o "$work/calibration.parquet"
    "$PY" training/train.py --data "$work/calibration.parquet" --out "$work/model.onnx" \
      --members "$work"/member-{0,2,wide}.onnx.pt
    # Then a copy of the three fine-tuned on seas whose Hs is drawn independently of Tp
    # (campaigns/robust-spread.json), and the six combined and calibrated again.
    mv "$work/model.onnx" "$work/coupled.onnx" && mv "$work/model.onnx.pt" "$work/coupled.onnx.pt"
    "$BIN" simulate --campaign campaigns/robust-spread.json -o "$work/spread"
    "$BIN" dataset build "$work/spread" --fuse --stride 10 -o "$work/spread.parquet"
    "$PY" training/train.py --data "$work/spread.parquet" --out "$work/fine-tuned.onnx" --init "$work/coupled.onnx.pt" \
      --adapt all --epochs 8 --schedule cosine --lr 5e-4 --mirror --threads 2
    # The share of the error that averaging a record's windows does not remove, measured on
    # records as long as annotate's 20-minute horizon (vessel draws of their own).
    "$BIN" simulate --campaign campaigns/robust-long-calibration.json -o "$work/long-calibration"
    "$BIN" dataset build "$work/long-calibration" --fuse --stride 10 -o "$work/long-calibration.parquet"
    "$PY" training/train.py --data "$work/calibration.parquet" --out "$work/model.onnx" \
      --members "$work/fine-tuned.onnx.pt" "$work/coupled.onnx.pt" --persistence "$work/long-calibration.parquet"
    for m in coupled fine-tuned model; do
      "$BIN" evaluate --dataset "$work/spread.parquet" --model "$work/$m.onnx" -o "$work/eval-spread-$m"
    done
    for set in robust-heldout robust-outside realistic-heldout field-heldout; do heldout "$set" "$work/model.onnx"; done
    "$BIN" simulate --campaign campaigns/robust-long.json -o "$work/robust-long"
    "$BIN" annotate --fuse --model "$work/model.onnx" "$work/robust-long"/*.mcap -o "$work/annotated-robust-long" >/dev/null
    "$BIN" evaluate --smoothed --min-span 1190 "$work/annotated-robust-long"/*.mcap -o "$work/eval-robust-long-smoothed"
    exit 0
    ;;
  regular)
    "$BIN" simulate --campaign basin-regular --seed 1 "${count[@]}" -o "$work/sim"
    # As the built-in irregular model: six channels every 10 s, both cores, cosine, mirror.
    "$BIN" dataset build "$work/sim" --fuse --stride 10 -o "$work/data.parquet"
    for seed in 0 2; do
      "$PY" training/train.py --data "$work/data.parquet" --out "$work/member-$seed.onnx" --kind regular \
        --threads 2 --epochs 24 --schedule cosine --mirror --seed "$seed"
    done
    "$BIN" simulate --campaign campaigns/basin-regular-calibration.json -o "$work/calibration"
    "$BIN" dataset build "$work/calibration" --fuse --stride 20 --split 0,0.5,0.5 -o "$work/calibration.parquet"
    "$PY" training/train.py --data "$work/calibration.parquet" --out "$work/model.onnx" \
      --members "$work"/member-{0,2}.onnx.pt
    "$BIN" simulate --campaign campaigns/basin-regular-heldout.json -o "$work/heldout"
    "$BIN" dataset build "$work/heldout" --fuse --stride 20 --split 0,0,1 -o "$work/heldout.parquet"
    "$BIN" evaluate --dataset "$work/heldout.parquet" --model "$work/model.onnx" -o "$work/eval-heldout"
    "$BIN" simulate --campaign thesis-regular --seed 7 -o "$work/thesis-regular"
    "$BIN" dataset build "$work/thesis-regular" --fuse --split 0,0,1 -o "$work/thesis-regular.parquet"
    "$BIN" evaluate --dataset "$work/thesis-regular.parquet" --model "$work/model.onnx" -o "$work/eval-thesis-regular"
    exit 0
    ;;
  vessel)
    started=$SECONDS
    fx="$REPO/fixtures/vessels"
    data="${SEASTATE_VESSEL_DATA:-$fx/wigley.nc}"
    particulars="${SEASTATE_VESSEL_PARTICULARS:-$fx/wigley.particulars.json}"
    at() { echo "vessel recipe: $1 at $((SECONDS - started)) s" >&2; }
    "$BIN" vessel import "$data" --particulars "$particulars" -o "$work/vessel.json" --force
    "$BIN" vessel check "$work/vessel.json"
    symmetric="$("$BIN" vessel check --json "$work/vessel.json" \
      | "$PY" -c 'import json, sys; print(int(json.load(sys.stdin)["symmetry"]["holds"]))')"
    at simulate
    "$BIN" simulate --vessel "$work/vessel.json" --campaign robust --seed 1 --count "${3:-6000}" -o "$work/sim"
    "$BIN" simulate --vessel "$work/vessel.json" --campaign robust --seed 77 --count 300 -o "$work/heldout"
    at "dataset build"
    channels="${SEASTATE_VESSEL_CHANNELS:-linear_x,linear_y,linear_z,angular_x,angular_y,angular_z}"
    "$BIN" dataset build "$work/sim" --fuse --stride 10 --channels "$channels" -o "$work/vessel.parquet"
    at train
    # Training gets the rest of the hour, less what calibration, export and scoring take.
    minutes="${SEASTATE_TRAIN_MINUTES:-$(( ${SEASTATE_RECIPE_MINUTES:-60} - 4 - (SECONDS - started + 59) / 60 ))}"
    (( minutes >= 1 )) || { echo "reproduce-results.sh: no time left to train ($minutes minutes)" >&2; exit 1; }
    mirror=(--mirror)
    [[ "${SEASTATE_VESSEL_MIRROR:-$symmetric}" == 0 ]] && mirror=()
    echo "training for $minutes minutes on $channels, ${mirror[*]:-without the mirror}" >&2
    models=(scratch)
    if [[ -n "${SEASTATE_VESSEL_FINETUNE:-}" ]]; then
      # Both side by side, one core each.
      models+=(tuned)
      "$PY" training/train.py --data "$work/vessel.parquet" --out "$work/scratch.onnx" \
        --time-limit "$minutes" --schedule cosine "${mirror[@]}" > "$work/train-scratch.log" 2>&1 &
      scratch=$!
      "$PY" training/train.py --data "$work/vessel.parquet" --out "$work/tuned.onnx" \
        --time-limit "$minutes" --schedule cosine "${mirror[@]}" --init models/default.onnx.pt --adapt all \
        > "$work/train-tuned.log" 2>&1 &
      tuned=$!
      wait "$scratch" || { tail -n 20 "$work/train-scratch.log" >&2; exit 1; }
      wait "$tuned" || { tail -n 20 "$work/train-tuned.log" >&2; exit 1; }
    else
      "$PY" training/train.py --data "$work/vessel.parquet" --out "$work/scratch.onnx" --threads 2 \
        --time-limit "$minutes" --schedule cosine "${mirror[@]}" > "$work/train-scratch.log" 2>&1 \
        || { tail -n 20 "$work/train-scratch.log" >&2; exit 1; }
    fi
    at score
    for m in "${models[@]}"; do
      "$BIN" model check "$work/$m.onnx"
      "$BIN" annotate --fuse --model "$work/$m.onnx" --stride 20 "$work/heldout" -o "$work/annotated-$m" >/dev/null
      "$BIN" evaluate "$work/annotated-$m" -o "$work/eval-$m"
    done
    at done
    exit 0
    ;;
  finetune)
    "$BIN" simulate --campaign campaigns/one-vessel.json -o "$work/sim"
    ls "$work"/sim/*.mcap | head -20 > "$work/train.txt"
    ls "$work"/sim/*.mcap | tail -n +21 > "$work/test.txt"
    xargs "$BIN" dataset build --fuse --stride 20 --split 1,0,0 -o "$work/train.parquet" < "$work/train.txt"
    xargs "$BIN" dataset build --fuse --stride 20 --split 0,0,1 -o "$work/test.parquet" < "$work/test.txt"
    "$PY" training/train.py --data "$work/train.parquet" --out "$work/scratch.onnx" --epochs 200 --patience 20
    for adapt in heads last all; do
      "$PY" training/train.py --data "$work/train.parquet" --out "$work/ft-$adapt.onnx" \
        --init models/default.onnx.pt --adapt "$adapt" --epochs 100 --patience 15
    done
    "$BIN" evaluate --dataset "$work/test.parquet" -o "$work/eval-before"
    for m in scratch ft-heads ft-last ft-all; do
      "$BIN" evaluate --dataset "$work/test.parquet" --model "$work/$m.onnx" -o "$work/eval-$m"
    done
    exit 0
    ;;
esac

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
