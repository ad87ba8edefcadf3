#!/usr/bin/env bash
# The device check of the networks (docs/networks.md, "The device check"), in two phases:
#
#   tools/device/cuda_check.sh pack          here, with ../shared and the Debian packages: fills
#                                            .devicecheck/ (git-ignored) with what a bare GPU box
#                                            lacks: the reference fixtures the nets tests read, the
#                                            official RAFT / SEA-RAFT code (timing only; never
#                                            committed), GoogleTest sources, nlohmann-json and zlib
#                                            headers
#   tools/device/cuda_check.sh run [OUT]     there (one call carrying .devicecheck), in the repo root:
#                                            builds src/flowanything/nets standalone against the
#                                            PyTorch wheel's LibTorch, runs every fa_nets_test on the
#                                            GPU, times ours beside the official code on the GPU, and
#                                            runs training steps on the GPU and the CPU. Writes the
#                                            stage logs and summary.txt to OUT (default $OUT, else
#                                            ./devicecheck-out).
#
# Environment of `run`: DEVICE (cuda; cpu for a dry run), TORCH_PREFIX (LibTorch's CMake prefix;
# default: python3 -c 'import torch; print(torch.utils.cmake_prefix_path)'), PYTHON (a python3
# with torch), BUILD_DIR (default /tmp/fa_devicecheck_build), JOBS (default nproc), FORCE_FALLBACKS
# (1: ignore installed GTest/nlohmann/zlib headers/OpenCV, use .devicecheck's; default 1),
# TEST_FILTER (a gtest filter; default all tests), BENCH_SIZES (368x496,440x1024), BENCH_RUNS (10),
# BENCH_MODELS (raft,raft-small,sea-raft-s), BENCH_THREADS (1), TRAIN_STEPS (50), CPU_TRAIN_STEPS (= TRAIN_STEPS),
# TRAIN_MODEL (raft-small), BUDGET_S (no stage starts after this many seconds, none runs past it; 540),
# BUILD_LIMIT_S (330), TEST_LIMIT_S (240). Dry run on a 2-core CPU: docs/networks.md.
set -uo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
PACK="$ROOT/.devicecheck"
MODE=${1:-}

pack() {
  local shared=${SHARED:-$ROOT/../shared}
  local refsrc=$shared/data/reference
  [ -d "$refsrc" ] || { echo "pack: no fixtures at $refsrc" >&2; exit 1; }
  [ -d "$shared/ref/RAFT" ] && [ -d "$shared/ref/SEA-RAFT" ] || { echo "pack: no official code in $shared/ref" >&2; exit 1; }
  [ -f /usr/src/googletest/CMakeLists.txt ] || { echo "pack: no /usr/src/googletest (apt-get install googletest)" >&2; exit 1; }
  [ -f /usr/include/nlohmann/json.hpp ] || { echo "pack: no /usr/include/nlohmann (nlohmann-json3-dev)" >&2; exit 1; }
  [ -f /usr/include/zlib.h ] || { echo "pack: no /usr/include/zlib.h (zlib1g-dev)" >&2; exit 1; }
  rm -rf "$PACK"
  mkdir -p "$PACK/reference" "$PACK/ref" "$PACK/include" "$PACK/googletest"
  # Fixtures: everything the nets tests read (tools/device/reference_files.txt, made with strace
  # over a full fa_nets_test run), nothing else.
  (cd "$refsrc" && grep -v '^#' "$HERE/reference_files.txt" | while read -r f; do
     [ -n "$f" ] || continue
     if [ -f "$f" ]; then mkdir -p "$PACK/reference/$(dirname "$f")" && cp -p "$f" "$PACK/reference/$f";
     else echo "pack: missing fixture $f" >&2; exit 1; fi
   done) || exit 1
  # The official code (BSD-3), for timing only: never committed, never in the repository.
  for r in RAFT SEA-RAFT; do
    (cd "$shared/ref" && find "$r" -name '*.py' -o -name '*.json' | grep -v -e '/\.git/' -e '__pycache__' |
       while read -r f; do mkdir -p "$PACK/ref/$(dirname "$f")" && cp -p "$f" "$PACK/ref/$f"; done)
  done
  cp -rp /usr/include/nlohmann "$PACK/include/"
  cp -p /usr/include/zlib.h /usr/include/zconf.h "$PACK/include/"
  # GoogleTest: the top-level CMakeLists (GOOGLETEST_VERSION) and googletest/ without docs/tests.
  cp -p /usr/src/googletest/CMakeLists.txt "$PACK/googletest/"
  mkdir -p "$PACK/googletest/googletest"
  (cd /usr/src/googletest/googletest && cp -rp CMakeLists.txt cmake include src "$PACK/googletest/googletest/")
  [ -f /usr/src/googletest/LICENSE ] && cp /usr/src/googletest/LICENSE "$PACK/googletest/"
  {
    echo "# .devicecheck made $(date -u +%FT%TZ) by tools/device/cuda_check.sh pack"
    echo "# fixtures: $(find "$PACK/reference" -type f | wc -l) files from $refsrc"
    du -sb "$PACK"/* | awk '{printf "# %-40s %8.2f MiB\n", $2, $1 / 1048576}'
  } > "$PACK/MANIFEST.txt"
  cat "$PACK/MANIFEST.txt"
  echo "pack: $(du -sb "$PACK" | awk '{printf "%.2f MiB", $1 / 1048576}') in $PACK (carry limit 64 MiB)"
}

# ---------------------------------------------------------------------------------------------
# run: every stage's output goes to OUTDIR (at most 8 files come back from a device machine:
# summary.txt, build.log, test.log, timing.log, train.log); a failing stage does not stop the
# stages that do not need it, and no stage starts after BUDGET_S seconds.
STATUS_FILE=
T0=$(date +%s)

note() { echo "$*" | tee -a "$STATUS_FILE"; }

# stage NAME LOG LIMIT_S FUNCTION: runs FUNCTION (exported) under timeout, tee'd (appended) to LOG.
stage() {
  local name=$1 log=$2 limit=$3 fn=$4
  local left=$(( BUDGET_S - ($(date +%s) - T0) ))
  if [ "$left" -le 15 ]; then note "$(printf '%-14s SKIPPED: the time budget of %ss is spent' "$name" "$BUDGET_S")"; return 1; fi
  [ "$limit" -gt "$left" ] && limit=$left
  local t=$(date +%s)
  echo "=== $name ($(date -u +%T), limit ${limit}s) ===" | tee -a "$log"
  timeout -k 10 "$limit" bash -c "$fn" 2>&1 | tee -a "$log"
  local rc=${PIPESTATUS[0]}
  local took=$(( $(date +%s) - t ))
  local what=ok
  [ "$rc" -ne 0 ] && what="FAILED (rc $rc)"
  [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ] && what="TIMED OUT after ${limit}s"
  note "$(printf '%-14s %-24s %4ss  (%s)' "$name" "$what" "$took" "$(basename "$log")")"
  return "$rc"
}

do_env() {
  echo "host: $(hostname 2>/dev/null || cat /proc/sys/kernel/hostname) $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
  command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
  "$PYTHON" -c 'import torch, sys; print("python", sys.version.split()[0], "torch", torch.__version__, "cuda", torch.version.cuda,
    "cudnn", torch.backends.cudnn.version() if torch.backends.cudnn.is_available() else None,
    "gpus", torch.cuda.device_count(), torch.cuda.get_device_name(0) if torch.cuda.is_available() else "")'
  echo "cmake prefix: $TORCH_PREFIX"
  cmake --version | head -1; "${CXX:-c++}" --version | head -1
  command -v nvcc >/dev/null && nvcc --version | tail -1
  command -v ninja >/dev/null && echo "ninja $(ninja --version)"
  echo "fixtures: $FA_REFERENCE_DIR ($(find "$FA_REFERENCE_DIR" -type f | wc -l) files)"
}

do_configure() {
  local gen=()
  command -v ninja >/dev/null && gen=(-G Ninja)
  local fb=OFF
  [ "$FORCE_FALLBACKS" = 1 ] && fb=ON
  # A CUDA wheel's LibTorch package looks for cuDNN (some versions fail without it): point it at
  # the wheel's own nvidia-cudnn package where there is one.
  local extra=() cudnn
  cudnn=$("$PYTHON" -c '
import glob, os
try:
    import nvidia.cudnn as m
    d = list(m.__path__)[0]
    libs = sorted(glob.glob(os.path.join(d, "lib", "libcudnn.so*")))
    if os.path.exists(os.path.join(d, "include", "cudnn.h")) and libs:
        print(os.path.join(d, "include") + ";" + libs[0])
except Exception:
    pass' 2>/dev/null)
  [ -n "$cudnn" ] && extra+=(-DCUDNN_INCLUDE_PATH="${cudnn%%;*}" -DCUDNN_LIBRARY_PATH="${cudnn#*;}")
  cmake -S "$ROOT/src/flowanything/nets" -B "$BUILD_DIR" "${gen[@]}" -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_PREFIX_PATH="$TORCH_PREFIX" -DFA_NETS_FORCE_FALLBACKS=$fb \
    -DFA_GTEST_SOURCE_DIR="$PACK/googletest" -DFA_NLOHMANN_INCLUDE_DIR="$PACK/include" \
    -DFA_ZLIB_INCLUDE_DIR="$PACK/include" "${extra[@]}"
}

do_build() {
  cmake --build "$BUILD_DIR" --target fa_nets_test fa_nets_bench -j "$JOBS"
}

do_test() {
  # One process for every test (the fixtures are decompressed once); the reference tests run on
  # $DEVICE, the CPU-kernel tests on the CPU (test_support.h).
  local filter=()
  [ -n "$TEST_FILTER" ] && filter=(--gtest_filter="$TEST_FILTER")
  FA_TEST_DEVICE=$DEVICE OMP_WAIT_POLICY=PASSIVE "$BUILD_DIR/fa_nets_test" "${filter[@]}" --gtest_color=no
}

do_timing() {
  # Interleaved per model (ours, then the official code) on the same device, inputs and sizes.
  local ok=0
  for m in ${BENCH_MODELS//,/ }; do
    local impl=raft
    case $m in sea-raft*) impl=sea-raft ;; esac
    if [ -x "$BUILD_DIR/fa_nets_bench" ]; then
      "$BUILD_DIR/fa_nets_bench" --models "$m" --sizes "$BENCH_SIZES" --threads "$BENCH_THREADS" --runs "$BENCH_RUNS" \
        --device "$DEVICE" || ok=1
    else
      echo "ours $m: no fa_nets_bench (the build failed)"; ok=1
    fi
    "$PYTHON" -W ignore "$ROOT/tools/bench/official_nets.py" --impl $impl --ref "$PACK/ref" --models "$m" --sizes "$BENCH_SIZES" \
      --threads "$BENCH_THREADS" --runs "$BENCH_RUNS" --device "$DEVICE" || ok=1
  done
  return $ok
}

do_train() {
  "$BUILD_DIR/fa_nets_bench" --train-steps "$TRAIN_STEPS" --model "$TRAIN_MODEL" --device "$DEVICE" --threads "$(nproc)"
}

do_train_amp() {  # the same steps under autocast: fp16 with the loss scaler (GPU only)
  "$BUILD_DIR/fa_nets_bench" --train-steps "$TRAIN_STEPS" --model "$TRAIN_MODEL" --device "$DEVICE" --threads "$(nproc)" \
    --precision fp16
}

do_train_cpu() {
  "$BUILD_DIR/fa_nets_bench" --train-steps "$CPU_TRAIN_STEPS" --model "$TRAIN_MODEL" --device cpu --threads "$(nproc)"
}

summarize() {
  local out=$1
  "$PYTHON" - "$out" <<'PYEOF'
import os, re, sys
out = sys.argv[1]
def lines(name):
    p = os.path.join(out, name)
    return open(p, errors="replace").read().splitlines() if os.path.exists(p) else []
print("\n## Reference tests (test.log)")
t = lines("test.log")
for l in t:
    if re.match(r"\[  (PASSED|FAILED|SKIPPED) +\]", l) or "tests ran" in l:
        print(l)
per = {}
for l in t:
    m = re.match(r"\[ref\]\s+(\S+)\s+(.*?)\s+max\|diff\| (\S+) \(tol (\S+)\)", l)
    if m:
        model, entry, d, tol = m.group(1), m.group(2), float(m.group(3)), float(m.group(4))
        r = per.setdefault(model, [0, 0.0, 0.0, ""])
        r[0] += 1
        r[1] = max(r[1], d)
        if tol > 0 and d / tol >= r[2]:
            r[2], r[3] = d / tol, entry
if per:
    print("measured max|diff| per model (bound: CPU tolerance, on a GPU the device bound of test_support.h):")
    for k, (n, d, ratio, e) in per.items():
        print("  %-22s %3d checks  max|diff| %.3g  worst diff/tol %.3f (%s)" % (k, n, d, ratio, e))
for l in t:
    if l.startswith(("[train]", "[train-step]", "[on-demand]", "FlowFormer++ ")):
        print("  " + l)
print("\n## Timing (timing.log): ms per pair, mean of the runs")
ours, off = {}, {}
for l in lines("timing.log"):
    m = re.match(r"(official\s+)?(\S+)\s+(\d+)x(\d+)\s+threads (\d+) .*?:\s+([\d.]+) ms/pair", l)
    if m:
        (off if m.group(1) else ours)[(m.group(2), m.group(3) + "x" + m.group(4))] = float(m.group(6))
print("| model | size | ours (ms) | official (ms) | official / ours |")
print("|---|---|---|---|---|")
for k in sorted(set(ours) | set(off)):
    a, b = ours.get(k), off.get(k)
    print("| %s | %s | %s | %s | %s |" % (k[0], k[1], "%.1f" % a if a else "-", "%.1f" % b if b else "-",
                                         "%.2fx" % (b / a) if a and b else "-"))
print("\n## Training (train.log)")
curves = {}
for l in lines("train.log"):
    if l.startswith("train summary"):
        print(l)
    m = re.match(r"# train (\S+) on (\S+): precision (\w+)", l)
    if m:
        cur = curves.setdefault(m.group(2) + ("" if m.group(3) == "fp32" else " " + m.group(3)), [])
    m = re.match(r"train step\s+(\d+) loss\s+(\S+)", l)
    if m:
        cur.append(float(m.group(2)))
fp32 = [(k, v) for k, v in curves.items() if " " not in k]
if len(fp32) == 2:
    (da, a), (db, b) = fp32
    n = min(len(a), len(b))
    if n:
        rel = max(abs(x - y) / max(abs(y), 1e-30) for x, y in zip(a[:n], b[:n]))
        print("%s vs %s over the first %d steps: per-step loss differs by at most %.3g relative" % (da, db, n, rel))
        print("step  " + "  ".join("%10s" % d for d in (da, db)))
        for i in range(n):
            print("%4d  %10.5f  %10.5f" % (i + 1, a[i], b[i]))
PYEOF
}

run_check() {
  OUTDIR=${1:-${OUT:-$ROOT/devicecheck-out}}
  mkdir -p "$OUTDIR"
  OUTDIR=$(cd "$OUTDIR" && pwd)
  STATUS_FILE="$OUTDIR/.status"
  : > "$STATUS_FILE"
  [ -d "$PACK/reference" ] || { echo "run: no $PACK (run 'tools/device/cuda_check.sh pack' where ../shared is, and carry .devicecheck)" >&2; exit 1; }
  export ROOT PACK DEVICE=${DEVICE:-cuda}
  export FORCE_FALLBACKS=${FORCE_FALLBACKS:-1} TEST_FILTER=${TEST_FILTER:-}
  export BUILD_DIR=${BUILD_DIR:-${TMPDIR:-/tmp}/fa_devicecheck_build} JOBS=${JOBS:-$(nproc)}
  export BENCH_SIZES=${BENCH_SIZES:-368x496,440x1024} BENCH_RUNS=${BENCH_RUNS:-10} BENCH_THREADS=${BENCH_THREADS:-1}
  export BENCH_MODELS=${BENCH_MODELS:-raft,raft-small,sea-raft-s}
  export TRAIN_STEPS=${TRAIN_STEPS:-50} TRAIN_MODEL=${TRAIN_MODEL:-raft-small}
  export CPU_TRAIN_STEPS=${CPU_TRAIN_STEPS:-$TRAIN_STEPS}
  export BUDGET_S=${BUDGET_S:-540}
  export FA_REFERENCE_DIR=$PACK/reference
  if [ -z "${PYTHON:-}" ]; then
    for p in python3 /usr/bin/python3; do
      if "$p" -c 'import torch' 2>/dev/null; then PYTHON=$(command -v "$p"); break; fi
    done
  fi
  [ -n "${PYTHON:-}" ] || { echo "run: no python3 with torch (set PYTHON)" >&2; exit 1; }
  export PYTHON
  export TORCH_PREFIX=${TORCH_PREFIX:-$("$PYTHON" -c 'import torch; print(torch.utils.cmake_prefix_path)')}
  # nvcc for LibTorch's CMake package (it looks for the CUDA toolkit), where it is not on PATH.
  if ! command -v nvcc >/dev/null && [ -x /usr/local/cuda/bin/nvcc ]; then export PATH=/usr/local/cuda/bin:$PATH; fi
  export TORCH_CUDA_ARCH_LIST=${TORCH_CUDA_ARCH_LIST:-9.0}  # no GPU probe at configure time; we build no kernels
  # The tests decompress the reference weights with xz (and tar -J); a python shim where xz is missing.
  if ! command -v xz >/dev/null; then
    mkdir -p "$BUILD_DIR/shim"
    printf '%s\n' "#!$PYTHON" 'import lzma, sys' 'f = [a for a in sys.argv[1:] if not a.startswith("-")]' \
      'src = open(f[0], "rb") if f else sys.stdin.buffer' 'sys.stdout.buffer.write(lzma.decompress(src.read()))' \
      > "$BUILD_DIR/shim/xz"
    chmod +x "$BUILD_DIR/shim/xz"
    export PATH=$BUILD_DIR/shim:$PATH
  fi
  export -f do_env do_configure do_build do_test do_timing do_train do_train_amp do_train_cpu
  local B="$OUTDIR/build.log" T="$OUTDIR/test.log" M="$OUTDIR/timing.log" R="$OUTDIR/train.log"
  rm -f "$B" "$T" "$M" "$R"
  echo "# tools/device/cuda_check.sh run: device $DEVICE, $(date -u +%FT%TZ), budget ${BUDGET_S}s" | tee "$OUTDIR/summary.txt"
  stage env "$B" 60 do_env
  stage configure "$B" 180 do_configure
  local built=1
  stage build "$B" "${BUILD_LIMIT_S:-330}" do_build || built=0
  if [ $built = 1 ]; then
    stage test "$T" "${TEST_LIMIT_S:-240}" do_test
    stage train "$R" 120 do_train
    [ "$DEVICE" != cpu ] && stage train-fp16 "$R" 120 do_train_amp
    [ "$DEVICE" != cpu ] && stage train-cpu "$R" 120 do_train_cpu
  else
    note "test, train     SKIPPED: no build"
  fi
  stage timing "$M" 180 do_timing
  {
    echo
    echo "## Stages (wall seconds)"
    cat "$STATUS_FILE"
    echo "total: $(( $(date +%s) - T0 ))s"
    grep -E '^(host:|python |cmake prefix:|fixtures:)|NVIDIA|H100|H200' "$B" 2>/dev/null | head -6
    summarize "$OUTDIR"
  } >> "$OUTDIR/summary.txt" 2>&1
  rm -f "$STATUS_FILE"
  cat "$OUTDIR/summary.txt"
  grep -q -E 'FAILED|TIMED OUT|SKIPPED' "$OUTDIR/summary.txt" && return 1
  return 0
}

case "$MODE" in
  pack) pack ;;
  run) shift; run_check "$@" ;;
  *) awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; exit 2 ;;
esac
