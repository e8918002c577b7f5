#!/usr/bin/env bash
# Installs Debian's Slurm (slurm-wlm) and munge for the local-Slurm test of `vecset bench slurm`
# (tests/research/slurm/run_slurm_test.sh starts and stops its own daemons; nothing is enabled as
# a service). Idempotent. Usage: bash scripts/setup-slurm.sh
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/lib/apt.sh
# The packages start their daemons as services where a service manager runs: the test brings its
# own, on other ports and with its own key.
apt_install_missing setup-slurm slurm-wlm munge
