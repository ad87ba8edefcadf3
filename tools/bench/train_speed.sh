#!/usr/bin/env bash
# Training speed: s/step and samples/s of `flowanything train` per model and crop, on 1 and 2
# threads and on 2 processes (Gloo, 1 thread each), from the runs' own log.jsonl (median over the
# steps after the first, which pays for warm-up). Data: the built-in demo scene, generated here.
#   tools/bench/train_speed.sh [BUILD_DIR] [MODELS] [CROPS] [STEPS] [BATCH]
# e.g. tools/bench/train_speed.sh build "raft-small raft sea-raft-s" "432,960 128,160" 3 2
set -euo pipefail
BUILD=${1:-build}
MODELS=${2:-"raft-small raft sea-raft-s"}
CROPS=${3:-"432,960 128,160"}
STEPS=${4:-3}
BATCH=${5:-2}
FA="$BUILD/flowanything"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
"$FA" generate --pairs-per-image 4 --out "$TMP/data" -q
median() {  # median s_per_step of the train lines after the first
  /usr/bin/python3 -c '
import json, statistics, sys
v = [json.loads(l)["s_per_step"] for l in open(sys.argv[1]) if "\"train\"" in l][1:]
print("%.3f" % statistics.median(v))' "$1"
}
printf "%-11s %-8s %-22s %9s %10s\n" model crop setting s/step samples/s
for model in $MODELS; do
  for crop in $CROPS; do
    common="train --model $model --data $TMP/data --steps $STEPS --batch $BATCH --crop $crop --workers 2 -q --checkpoint-every 1000000"
    for threads in 1 2; do
      run="$TMP/run-$model-$crop-$threads"
      "$FA" $common --threads "$threads" --out "$run"
      s=$(median "$run/log.jsonl")
      printf "%-11s %-8s %-22s %9s %10.2f\n" "$model" "$crop" "1 process, $threads thr" "$s" "$(/usr/bin/python3 -c "print($BATCH / $s)")"
    done
    run="$TMP/run-$model-$crop-ddp"
    port=$((20000 + RANDOM % 20000))
    for r in 0 1; do
      WORLD_SIZE=2 RANK=$r MASTER_ADDR=127.0.0.1 MASTER_PORT=$port "$FA" $common --threads 1 --out "$run" &
    done
    wait
    s=$(median "$run/log.jsonl")
    printf "%-11s %-8s %-22s %9s %10.2f\n" "$model" "$crop" "2 processes x 1 thr" "$s" "$(/usr/bin/python3 -c "print($BATCH / $s)")"
  done
done
