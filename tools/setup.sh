#!/usr/bin/env bash
# Installs the build dependencies (Debian 12 packages) and builds FlowAnything into ./build.
set -euo pipefail
cd "$(dirname "$0")/.."
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends \
  build-essential cmake pkg-config \
  libopencv-dev libcli11-dev nlohmann-json3-dev \
  libgtest-dev libbenchmark-dev libhdf5-dev chromium >/dev/null
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$(nproc)"
