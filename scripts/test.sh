#!/usr/bin/env bash
# Sets up, builds and runs every test (unit, parity, e2e, browser, blender, slurm). Usage: bash scripts/test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh build --all
bash scripts/setup-web.sh --browser  # Chromium for the editor's browser test
bash scripts/setup-slurm.sh          # slurm-wlm and munge for the local-Slurm test
bash scripts/setup-blender.sh        # Blender for the add-on's headless test
ctest --test-dir build --output-on-failure -j "${JOBS:-$(nproc)}" "$@"
