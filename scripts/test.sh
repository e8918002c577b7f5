#!/usr/bin/env bash
# Sets up, builds and runs every test (unit, parity, e2e). Usage: bash scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh build
ctest --test-dir build --output-on-failure -j "${JOBS:-$(nproc)}" "$@"
