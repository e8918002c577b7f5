#!/usr/bin/env bash
# The Blender add-on test: starts `vecset serve` on a free port with a fresh data folder, runs
# tests/blender/test_addon.py in background Blender against it (the add-on installed from a zip
# into a temporary user scripts folder, or extensions folder on Blender 4.2+) and exits with
# Blender's status. Figures, silhouettes and
# logs go to the artefact folder.
# Usage: bash tests/blender/run_blender_test.sh <vecset-binary> <model-dir> <artefact-dir>
# Needs: bash scripts/setup-blender.sh (Debian's blender and python3-numpy).
set -euo pipefail

REPO=$(cd "$(dirname "$0")/../.." && pwd)
TAG=blender
# shellcheck source=../lib/serve_fixture.sh
source "$REPO/tests/lib/serve_fixture.sh"
fixture_args "bash tests/blender/run_blender_test.sh" "$@"
BLENDER=${BLENDER:-blender}
command -v "$BLENDER" >/dev/null 2>&1 || fail "$BLENDER is missing (bash scripts/setup-blender.sh)"
command -v python3 >/dev/null 2>&1 || fail "python3 is missing"

TMP=$(mktemp -d "${TMPDIR:-/tmp}/vecset-blender.XXXXXX")
DATA="$TMP/data"
SERVER_PID=""
BLENDER_PID=""
cleanup() {
  stop_pid "$BLENDER_PID"
  stop_pid "$SERVER_PID"
  rm -rf "$TMP"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

start_server "$BIN" "$MODEL" "$DATA"

# A user folder of its own: the add-on is installed there, the real one is left alone.
mkdir -p "$TMP/scripts" "$TMP/config" "$TMP/extensions"
status=0
VECSET_URL=$URL BLENDER_USER_SCRIPTS="$TMP/scripts" BLENDER_USER_CONFIG="$TMP/config" \
  BLENDER_USER_EXTENSIONS="$TMP/extensions" "$BLENDER" -b --factory-startup --python-exit-code 1 \
  --python "$REPO/tests/blender/test_addon.py" -- "$BIN" "$MODEL" "$ART" \
  >"$ART/blender.log" 2>&1 &
BLENDER_PID=$!
wait "$BLENDER_PID" || status=$?
BLENDER_PID=""
grep '^\[addon-test\]' "$ART/blender.log" || true
if [ "$status" -ne 0 ]; then
  tail -n 40 "$ART/blender.log" >&2 || true
  echo "[blender] FAIL: Blender exited with $status (log: $ART/blender.log)" >&2
else
  echo "[blender] PASS (artefacts: $ART)"
fi
exit "$status"
