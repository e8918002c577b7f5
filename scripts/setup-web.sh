#!/usr/bin/env bash
# Installs what the web editor needs: node and npm when missing, and web/node_modules (three.js,
# and puppeteer-core for the browser test) from web/package-lock.json; with --browser also
# Debian's chromium (the headless browser of the test). Idempotent: does nothing when everything
# is in place.
# Usage: bash scripts/setup-web.sh [--browser]
set -euo pipefail
cd "$(dirname "$0")/.."
export PUPPETEER_SKIP_DOWNLOAD=1

log() { echo "[setup-web] $*"; }

source scripts/lib/apt.sh
apt_install() { apt_install_missing setup-web "$@"; }

if ! command -v node >/dev/null 2>&1; then
  apt_install nodejs npm
else
  log "node $(node --version) is installed"
fi
if ! command -v npm >/dev/null 2>&1; then
  apt_install npm
fi

if [ "${1:-}" = "--browser" ]; then
  if [ ! -x /usr/bin/chromium ]; then
    apt_install chromium
  else
    log "chromium is installed: $(/usr/bin/chromium --version 2>/dev/null || echo '?')"
  fi
fi

# npm writes node_modules/.package-lock.json on every install: it stands for the install's time.
stamp=web/node_modules/.package-lock.json
if [ ! -f "$stamp" ] || [ web/package-lock.json -nt "$stamp" ]; then
  log "npm ci in web/"
  (cd web && npm ci --no-audit --no-fund)
  touch "$stamp"
else
  log "web/node_modules is up to date"
fi
log "done"
