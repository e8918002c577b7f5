# Shared by the tests that drive a live `vecset serve` (tests/browser, tests/blender); sourced.
# Needs: TAG (the log prefix).
#   fixture_args USAGE "$@"             <vecset-binary> <model-dir> <artefact-dir>: sets BIN, MODEL
#                                       and ART (created) as absolute paths, or exits 2 with USAGE
#   fail MESSAGE                        prints "[TAG] FAIL: MESSAGE" and exits 1
#   stop_pid PID                        TERM, up to 10 s, then KILL; waits for it
#   start_server BIN MODEL DATA [ARG..] `BIN --threads 1 serve` on a free port of 127.0.0.1 with the
#                                       data folder DATA, its log in $ART/server.log; sets
#                                       SERVER_PID, PORT and URL (no trailing slash) once
#                                       /api/v1/health answers (at most 120 s)

fail() {
  echo "[$TAG] FAIL: $*" >&2
  exit 1
}

fixture_args() {
  local usage=$1
  shift
  if [ $# -ne 3 ]; then
    echo "usage: $usage <vecset-binary> <model-dir> <artefact-dir>" >&2
    exit 2
  fi
  BIN=$(realpath "$1")
  MODEL=$(realpath "$2")
  mkdir -p "$3"
  ART=$(cd "$3" && pwd)
  [ -x "$BIN" ] || fail "$BIN is not an executable"
  [ -d "$MODEL" ] || fail "$MODEL is not a folder"
}

stop_pid() {
  local pid=$1
  if [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null; then
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 1 50); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.2
    done
    if kill -0 "$pid" 2>/dev/null; then kill -9 "$pid" 2>/dev/null || true; fi
    wait "$pid" 2>/dev/null || true
  fi
}

start_server() {
  local bin=$1 model=$2 data=$3
  shift 3
  PORT=$(python3 -c 'import socket
s = socket.socket()
s.bind(("127.0.0.1", 0))
print(s.getsockname()[1])
s.close()')
  URL="http://127.0.0.1:$PORT"
  echo "[$TAG] starting: $bin --threads 1 serve --model $model --port $PORT --data $data $*"
  "$bin" --threads 1 serve --model "$model" --port "$PORT" --data "$data" "$@" \
    >"$ART/server.log" 2>&1 &
  SERVER_PID=$!
  local started
  started=$(date +%s)
  until python3 -c 'import sys, urllib.request; urllib.request.urlopen(sys.argv[1], timeout=5)' \
    "$URL/api/v1/health" 2>/dev/null; do
    if ! kill -0 "$SERVER_PID" 2>/dev/null; then
      tail -n 30 "$ART/server.log" >&2 || true
      SERVER_PID=""
      fail "the server exited before answering /api/v1/health (log: $ART/server.log)"
    fi
    if [ $(($(date +%s) - started)) -ge 120 ]; then
      tail -n 30 "$ART/server.log" >&2 || true
      fail "no answer from $URL/api/v1/health within 120 s"
    fi
    sleep 1
  done
  echo "[$TAG] server up at $URL after $(($(date +%s) - started)) s (pid $SERVER_PID, data $data)"
}
