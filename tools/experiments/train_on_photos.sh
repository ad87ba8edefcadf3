#!/usr/bin/env bash
# The experiment of docs/training.md: RAFT-small trained from scratch only on pairs FlowAnything
# generates from the eight photos of ../shared/data/photos (depth from the small real ONNX depth
# network), evaluated before and after on the three real pairs with ground truth of
# ../shared/data/flow_gt (KITTI, Sintel alley, Middlebury RubberWhale), beside zero flow and DIS.
#   tools/experiments/train_on_photos.sh [BUILD_DIR] [EXP_DIR] [STEPS]
# GENERATE_EXTRA (environment) is added to the generate flags, e.g. smaller motions:
#   GENERATE_EXTRA="--range tx:-0.04,0.04 --range ty:-0.04,0.04 --range tz:-0.04,0.04 --range ax:-0.005,0.005 ..."
# Prints a markdown table; leaves the run (log, checkpoints, curves) in EXP_DIR/run.
set -euo pipefail
BUILD=${1:-build}
EXP=${2:-out/exp-photos}
STEPS=${3:-1000}
SHARED=${SHARED:-../shared/data}
FA="$BUILD/flowanything"
PY=/usr/bin/python3
mkdir -p "$EXP"
DEPTH="--depth-model $SHARED/models/tcmonodepth_tcsmallnet_192x320.onnx --depth-model-kind tcmonodepth --preset general ${GENERATE_EXTRA:-}"
[ -f "$EXP/train/manifest.jsonl" ] || "$FA" generate --images "$SHARED/photos" $DEPTH --pairs-per-image 24 --seed 1 --out "$EXP/train" -q || true
[ -f "$EXP/val/manifest.jsonl" ] || "$FA" generate --images "$SHARED/photos" $DEPTH --pairs-per-image 2 --seed 2 --out "$EXP/val" -q || true
echo "training pairs: $(wc -l < "$EXP/train/manifest.jsonl"), validation pairs: $(wc -l < "$EXP/val/manifest.jsonl")" >&2

# The real pairs: name img1 img2 gt
PAIRS=(
  "kitti $SHARED/flow_gt/kitti_pair/frame1.png $SHARED/flow_gt/kitti_pair/frame2.png $SHARED/flow_gt/kitti_pair/flow_gt.png"
  "sintel $SHARED/flow_gt/sintel_alley/frame_0001.png $SHARED/flow_gt/sintel_alley/frame_0002.png $SHARED/flow_gt/sintel_alley/frame_0001.flo"
  "rubberwhale $SHARED/flow_gt/middlebury_rubberwhale/rubberwhale1.png $SHARED/flow_gt/middlebury_rubberwhale/rubberwhale2.png $SHARED/flow_gt/middlebury_rubberwhale/flow_gt_oftk.flo"
)
# evaluate LABEL MODEL_ARGS... : one table row (EPE per pair, and KITTI Fl-all)
row() {
  local label=$1; shift
  local cells="" fl=""
  for p in "${PAIRS[@]}"; do
    read -r name a b gt <<< "$p"
    local pred="$EXP/pred/${label//[^A-Za-z0-9]/_}-$name.flo"
    mkdir -p "$EXP/pred"
    if [ "$1" = zero ]; then
      "$PY" -c 'import struct,sys
w,h=[int(x) for x in sys.argv[2:4]]
open(sys.argv[1],"wb").write(b"PIEH"+struct.pack("<ii",w,h)+bytes(8*w*h))' "$pred" \
        $("$PY" -c 'import cv2,sys; im=cv2.imread(sys.argv[1]); print(im.shape[1], im.shape[0])' "$a" 2>/dev/null)
    else
      "$FA" flow "$a" "$b" "$@" --out "$pred" --threads 2 > /dev/null
    fi
    local j; j=$("$FA" eval --pred "$pred" --gt "$gt" --json)
    cells+=" | $(echo "$j" | "$PY" -c 'import json,sys; print("%.2f" % json.load(sys.stdin)["epe"]["pooled"])')"
    [ "$name" = kitti ] && fl=$(echo "$j" | "$PY" -c 'import json,sys; print("%.1f" % json.load(sys.stdin)["fl_all"]["pooled"])')
  done
  echo "| $label$cells | $fl |"
}

RUN="$EXP/run"
if [ ! -f "$RUN/final.pth" ]; then
  ARGS="train --model raft-small --data $EXP/train --steps $STEPS --batch 4 --crop 192,256 --iters 8 --lr 4e-4 --wd 1e-4
        --checkpoint-every 100 --keep-checkpoints 100 --val generated:$EXP/val --val-every 100 --threads 1 --out $RUN -q"
  [ -f "$RUN/config.json" ] && ARGS="train --resume --out $RUN --threads 1 -q"
  port=$((20000 + RANDOM % 20000))
  for r in 0 1; do WORLD_SIZE=2 RANK=$r MASTER_ADDR=127.0.0.1 MASTER_PORT=$port "$FA" $ARGS & done
  wait
fi
"$FA" plot "$RUN" > /dev/null

echo "| model | KITTI EPE | Sintel alley EPE | RubberWhale EPE | KITTI Fl-all % |"
echo "|---|---|---|---|---|"
row "zero flow" zero
row "DIS medium" --model dis-medium
row "RAFT-small, random init (step 0)" --model raft-small --weights "$RUN/initial.pth"
for c in "$RUN"/checkpoints/step_*; do
  s=$((10#${c##*step_}))
  [ $((s % 250)) -eq 0 ] || [ "$s" = "$STEPS" ] || continue
  row "RAFT-small, step $s" --model raft-small --weights "$c/weights.pth"
done
