#!/usr/bin/env bash
# Browser test of the web editor: starts `vecset serve` on a free port with a fresh data folder,
# runs tests/browser/editor_test.mjs (headless Chromium through puppeteer-core) against it and
# exits with the test's status. Screenshots and logs go to the artefact folder.
# Usage: bash tests/browser/run.sh <vecset-binary> <model-dir> <artefact-dir>
# Needs: bash scripts/setup-web.sh (chromium, node, web/node_modules).
set -euo pipefail

REPO=$(cd "$(dirname "$0")/../.." && pwd)
TAG=browser
# shellcheck source=../lib/serve_fixture.sh
source "$REPO/tests/lib/serve_fixture.sh"
fixture_args "bash tests/browser/run.sh" "$@"
command -v node >/dev/null 2>&1 || fail "node is missing (bash scripts/setup-web.sh)"
[ -d "$REPO/web/node_modules/puppeteer-core" ] || fail "web/node_modules is missing (bash scripts/setup-web.sh)"
[ -d "$REPO/web/node_modules/three" ] || fail "web/node_modules/three is missing (bash scripts/setup-web.sh)"
CHROMIUM=${CHROMIUM:-/usr/bin/chromium}
[ -x "$CHROMIUM" ] || fail "$CHROMIUM is missing (bash scripts/setup-web.sh)"
export CHROMIUM

DATA=$(mktemp -d "${TMPDIR:-/tmp}/vecset-browser.XXXXXX")
SERVER_PID=""
cleanup() {
  stop_pid "$SERVER_PID"
  rm -rf "$DATA"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# This checkout's page.
start_server "$BIN" "$MODEL" "$DATA" --web "$REPO/web"
URL="$URL/"

status=0
node "$REPO/tests/browser/editor_test.mjs" "$URL" "$ART" || status=$?
exit "$status"
