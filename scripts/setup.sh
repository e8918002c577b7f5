#!/usr/bin/env bash
# Installs the Debian packages vecset builds and runs with, then configures and builds the product:
# the vecset program (CLI, server, research commands) and libvecset.so. --all also builds the
# tests and the benchmark programs (scripts/test.sh passes it).
# Usage: bash scripts/setup.sh [build-dir] [--all]   (default: build)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=build
TARGETS=(--target vecset vecset_shared)
for arg in "$@"; do
  case "$arg" in
    --all) TARGETS=() ;;
    -*) echo "setup.sh: unknown option '$arg' (expected --all)" >&2; exit 2 ;;
    *) BUILD_DIR=$arg ;;
  esac
done
PKGS=(cmake ninja-build g++ pkg-config python3
      libtorch-dev libopenblas0-pthread
      nlohmann-json3-dev libstb-dev libjpeg-dev libcli11-dev libtinygltf-dev libassimp-dev
      libembree-dev libnanoflann-dev libeigen3-dev libspdlog-dev libfmt-dev
      libgtest-dev libgmock-dev libbenchmark-dev libcpp-httplib-dev)
source scripts/lib/apt.sh
apt_install_missing setup "${PKGS[@]}"
JOBS=${JOBS:-$(nproc)}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$BUILD_DIR" -j "$JOBS" "${TARGETS[@]}"
# The web editor's three.js (npm; vecset serve serves it from web/node_modules).
bash scripts/setup-web.sh
