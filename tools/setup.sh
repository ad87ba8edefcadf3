#!/usr/bin/env bash
# Installs the build dependencies (Debian 12 packages) and builds FlowAnything into ./build.
# Arguments go to CMake (.ci/run: -DFLOWANYTHING_WERROR=ON).
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
# libtorch-dev (LibTorch 1.13): the TorchScript engine (optional in CMake); libopenblas0-openmp: without
# it LibTorch's matmuls use the reference BLAS, 20-40x slower; python3-torch, python3-torchvision: the
# export scripts in tools/export/ and the test that exports Mask R-CNN; libgloo-dev: the headers of
# c10d ProcessGroupGloo (data-parallel training); libdnnl-dev: oneDNN's headers, for the Winograd
# convolutions of inference (src/flowanything/nets/layers.h; LibTorch already links libdnnl2). These add about 1 minute.
$SUDO apt-get install -y -qq --no-install-recommends \
  build-essential cmake pkg-config \
  libopencv-dev libcli11-dev nlohmann-json3-dev \
  libgtest-dev libbenchmark-dev libhdf5-dev chromium libspng-dev libdeflate-dev zlib1g-dev libturbojpeg0-dev ccache \
  libtorch-dev libgloo-dev libdnnl-dev libopenblas0-openmp python3-torch python3-torchvision xz-utils >/dev/null
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null  # extra arguments: CMake options
cmake --build build -j "$(nproc)"
