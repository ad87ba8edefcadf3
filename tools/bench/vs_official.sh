#!/usr/bin/env bash
# Ours against the official PyTorch code, in one run, same inputs sizes, threads and LibTorch
# (Debian's 1.13 in both): ms per pair of RAFT, RAFT-small, SEA-RAFT S and M (random weights, eval,
# no grad; SEA-RAFT at its native resolution, 4 iterations; RAFT 12), and seconds per training step
# (batch 2; ours is `flowanything train` with its data loading, the official one a step on tensors
# already in memory). The official code is read from ../shared/ref/ (BSD-3, for measurement only;
# it never goes into this repository). Run it on a quiet machine: nothing else may build or train.
#
#   tools/bench/vs_official.sh [BUILD_DIR] [SIZES] [THREADS] [RUNS] [TRAIN_CROP] [MODELS]
#   e.g. tools/bench/vs_official.sh build 368x496,440x1024 1,2 3 368x496
#   TRAIN_CROP "" skips the training part; MODELS defaults to "raft raft-small sea-raft-s sea-raft-m".
set -euo pipefail
BUILD=${1:-build}
SIZES=${2:-368x496,440x1024}
THREADS=${3:-1,2}
RUNS=${4:-3}
TRAIN_CROP=${5-368x496}
MODELS=${6:-"raft raft-small sea-raft-s sea-raft-m"}
REF=${REF:-$(cd "$(dirname "$0")/../.." && pwd)/../shared/ref}
HERE=$(cd "$(dirname "$0")" && pwd)
PY=/usr/bin/python3
[ -d "$REF/RAFT" ] && [ -d "$REF/SEA-RAFT" ] || { echo "vs_official: no official code at $REF" >&2; exit 1; }
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
echo "# $(date -u +%F) $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
for m in $MODELS; do
  impl=raft; case $m in sea-raft*) impl=sea-raft;; esac
  # Interleaved per model: ours, then the official code, so a slow spell hits both.
  "$BUILD/fa_nets_bench" --models "$m" --sizes "$SIZES" --threads "$THREADS" --runs "$RUNS" | grep ms/pair | tee -a "$TMP/lines"
  $PY "$HERE/official_nets.py" --impl $impl --ref "$REF" --models "$m" --sizes "$SIZES" --threads "$THREADS" \
      --runs "$RUNS" 2>/dev/null | tee -a "$TMP/lines"
done
if [ -n "$TRAIN_CROP" ]; then
  "$BUILD/flowanything" generate --pairs-per-image 4 --out "$TMP/data" -q
  crop=${TRAIN_CROP/x/,}
  for m in raft-small raft sea-raft-s; do
    impl=raft; iters=12; case $m in sea-raft*) impl=sea-raft; iters=4;; esac
    for th in ${THREADS//,/ }; do
      run="$TMP/run-$m-$th"
      "$BUILD/flowanything" train --model $m --data "$TMP/data" --steps 4 --batch 2 --crop "$crop" --iters $iters \
          --workers 1 --threads $th -q --checkpoint-every 1000000 --out "$run"
      s=$($PY -c '
import json, statistics, sys
v = [json.loads(l)["s_per_step"] for l in open(sys.argv[1]) if "\"train\"" in l][1:]
print("%.3f" % statistics.median(v))' "$run/log.jsonl")
      echo "ours     $m train $TRAIN_CROP batch 2 threads $th iters $iters: $s s/step (median of 3)" | tee -a "$TMP/lines"
      $PY "$HERE/official_nets.py" --impl $impl --ref "$REF" --models $m --threads $th --train-crop "$TRAIN_CROP" \
          --train-batch 2 --train-steps 3 2>/dev/null | tee -a "$TMP/lines"
      rm -rf "$run"
    done
  done
fi
echo
$PY - "$TMP/lines" <<'EOF'
import re, sys
ours, off = {}, {}
for l in open(sys.argv[1]):
    m = re.match(r"(official\s+)?(\S+)\s+(\d+)x(\d+)\s+threads (\d) .*?:\s+([\d.]+) ms/pair", l)
    if m:
        key = (m.group(2), m.group(3) + "x" + m.group(4), m.group(5))
        (off if m.group(1) else ours)[key] = float(m.group(6))
        continue
    m = re.match(r"(official|ours)\s+(\S+)\s+train (\S+) batch \d+ threads (\d) .*?:\s+([\d.]+) s/step", l)
    if m:
        key = (m.group(2), "train " + m.group(3), m.group(4))
        (off if m.group(1) == "official" else ours)[key] = float(m.group(5)) * 1e3
print("| model | what | threads | ours (ms) | official (ms) | official / ours |")
print("|---|---|---|---|---|---|")
for k in ours:
    if k in off:
        print("| %s | %s | %s | %.0f | %.0f | %.2fx |" % (k[0], k[1], k[2], ours[k], off[k], off[k] / ours[k]))
EOF
