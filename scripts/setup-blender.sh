#!/usr/bin/env bash
# Installs what the Blender add-on (integrations/blender) and its tests need: Debian's blender and
# python3-numpy (Blender's glTF add-on imports numpy; Debian's blender package does not pull it
# in), and with --xvfb also xvfb, xauth and Mesa's software OpenGL (a virtual X display for
# screenshots of a real Blender window). Idempotent: does nothing when everything is in place.
# Usage: bash scripts/setup-blender.sh [--xvfb]
set -euo pipefail

log() { echo "[setup-blender] $*"; }

XVFB=0
for arg in "$@"; do
  case "$arg" in
    --xvfb) XVFB=1 ;;
    -h|--help) echo "usage: bash scripts/setup-blender.sh [--xvfb]"; exit 0 ;;
    *)
      echo "[setup-blender] unknown option: $arg (usage: bash scripts/setup-blender.sh [--xvfb])" >&2
      exit 2
      ;;
  esac
done

source "$(dirname "$0")/lib/apt.sh"
installed() { is_installed "$1"; }

missing=()
if command -v blender >/dev/null 2>&1; then
  log "blender is installed: $(blender --version 2>/dev/null | head -n 1 || echo '?')"
else
  missing+=(blender)
fi
installed python3-numpy || missing+=(python3-numpy)
if [ "$XVFB" -eq 1 ]; then
  if command -v Xvfb >/dev/null 2>&1 && command -v xvfb-run >/dev/null 2>&1; then
    log "xvfb is installed"
  else
    missing+=(xvfb)
  fi
  command -v xauth >/dev/null 2>&1 || missing+=(xauth)
  installed libgl1-mesa-dri || missing+=(libgl1-mesa-dri)  # Mesa's software OpenGL (llvmpipe)
fi
if [ "${#missing[@]}" -gt 0 ]; then
  apt_install_missing setup-blender "${missing[@]}"
else
  log "nothing to install"
fi
log "done"
