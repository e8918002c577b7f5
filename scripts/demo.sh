#!/usr/bin/env bash
# Sets up, builds and runs the demo on the bundled vecset-tiny model. Usage: bash scripts/demo.sh [out-dir]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh build
./build/vecset demo -o "${1:-demo_out}"
