#!/usr/bin/env bash
# The GPU machine scripts on a machine without a GPU: scripts/build-cuda.sh --check-only names
# what is missing (nvidia-smi first of all), exits 2 and creates no build folder; and
# scripts/gpu-bench.sh --cpu-smoke runs its measurements at reduced sizes and writes a complete
# JSON file (runs that exit 0, wall seconds, the runtime benchmark's SGEMM figure), leaving no
# temporary file beside it. On a machine with a working nvidia-smi the first part only checks the
# format of the check lines and the exit code (0 or 2).
#   tests/scripts/gpu_scripts_test.sh [BUILD_DIR]   (BUILD_DIR holds vecset; default: build)
set -euo pipefail
src="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
build="$(cd "${1:-$src/build}" && pwd)"
tmp="$(mktemp -d "${TMPDIR:-/tmp}/vecset-gpu-scripts.XXXXXX")"
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
python=python3
"$python" -c 'import json' 2> /dev/null || python=/usr/bin/python3

# --- scripts/build-cuda.sh --check-only ---------------------------------------------------------
default_build="$src/build-cuda"
had_default_build=0
[ ! -e "$default_build" ] || had_default_build=1
rc=0
bash "$src/scripts/build-cuda.sh" --check-only > "$tmp/check.log" 2>&1 || rc=$?
cat "$tmp/check.log"
rc2=0
bash "$src/scripts/build-cuda.sh" --check-only --build-dir "$tmp/bc" > "$tmp/check2.log" 2>&1 || rc2=$?
[ ! -e "$tmp/bc" ] || fail "build-cuda.sh --check-only created its --build-dir"
[ "$had_default_build" = 1 ] || [ ! -e "$default_build" ] ||
  fail "build-cuda.sh --check-only created $default_build"
grep -Eq '^(ok|missing): ' "$tmp/check.log" || fail "build-cuda.sh printed no ok:/missing: lines"
for what in nvcc 'LibTorch|CUDA build of LibTorch' 'g\+\+' cmake ninja; do
  grep -Eq "^(ok|missing): .*($what)" "$tmp/check.log" || fail "build-cuda.sh did not check $what"
done
if command -v nvidia-smi > /dev/null 2>&1 && nvidia-smi > /dev/null 2>&1; then
  [ "$rc" = 0 ] || [ "$rc" = 2 ] || fail "build-cuda.sh --check-only exited $rc (expected 0 or 2)"
  if [ "$rc" = 2 ]; then grep -q '^missing: ' "$tmp/check.log" || fail "exit 2 without a missing: line"; fi
  echo "PASS: build-cuda.sh --check-only on a GPU machine: exit $rc, no build folder"
else
  [ "$rc" = 2 ] || fail "build-cuda.sh --check-only exited $rc without a GPU (expected 2)"
  [ "$rc2" = 2 ] || fail "build-cuda.sh --check-only --build-dir exited $rc2 (expected 2)"
  grep -q '^missing: nvidia-smi' "$tmp/check.log" || fail "no 'missing: nvidia-smi' line"
  grep -q 'nothing was configured' "$tmp/check.log" || fail "no summary of what is missing"
  echo "PASS: build-cuda.sh --check-only: exit 2, missing nvidia-smi named, no build folder"
fi
rc=0
bash "$src/scripts/build-cuda.sh" --no-such-option > /dev/null 2>&1 || rc=$?
[ "$rc" = 64 ] || fail "build-cuda.sh accepted an unknown option (exit $rc)"

# --- scripts/gpu-bench.sh --cpu-smoke -----------------------------------------------------------
rc=0
bash "$src/scripts/gpu-bench.sh" --build-dir "$tmp/no-build" --out "$tmp/none.json" \
  > "$tmp/none.log" 2>&1 || rc=$?
[ "$rc" = 2 ] || { cat "$tmp/none.log"; fail "gpu-bench.sh without a vecset exited $rc (expected 2)"; }
[ ! -e "$tmp/none.json" ] || fail "gpu-bench.sh wrote a JSON without running anything"

start=$(date +%s)
rc=0
bash "$src/scripts/gpu-bench.sh" --cpu-smoke --build-dir "$build" --out "$tmp/x.json" || rc=$?
[ "$rc" = 0 ] || fail "gpu-bench.sh --cpu-smoke exited $rc"
echo "gpu-bench.sh --cpu-smoke took $(( $(date +%s) - start )) s"
leftover="$(find "$tmp" -maxdepth 1 -name 'x.json.tmp*')"
[ -z "$leftover" ] || fail "a temporary file was left: $leftover"
"$python" - "$tmp/x.json" <<'PY'
import json, sys
with open(sys.argv[1], encoding="utf-8") as f:
    doc = json.load(f)
def check(cond, what):
    if not cond:
        sys.exit("FAIL: %s" % what)
check(doc.get("mode") == "cpu-smoke", "mode is %r" % doc.get("mode"))
for key in ("host", "gpu", "cuda", "dtypes", "runs", "runtime_bench_cpu_only"):
    check(key in doc, "no %r in the JSON" % key)
runs = doc["runs"]
check(isinstance(runs, list) and len(runs) >= 2, "runs: %r" % runs)
for r in runs:
    check(r.get("exit") == 0, "%s exited %r" % (r.get("name"), r.get("exit")))
    check(isinstance(r.get("seconds"), (int, float)) and r["seconds"] > 0,
          "%s: seconds %r" % (r.get("name"), r.get("seconds")))
    check(isinstance(r.get("command"), str) and "vecset" in r["command"],
          "%s: command %r" % (r.get("name"), r.get("command")))
    check(r.get("peak_rss_mb") is None or r["peak_rss_mb"] > 0, "%s: peak_rss_mb" % r.get("name"))
bench = [r for r in runs if isinstance(r.get("result"), dict) and "sgemm_gflops" in r["result"]]
check(bench, "no run with the runtime benchmark's result")
check(bench[0]["result"]["sgemm_gflops"] > 0, "sgemm_gflops %r" % bench[0]["result"]["sgemm_gflops"])
check(doc.get("complete") is True and doc.get("failed") == [], "failed: %r" % doc.get("failed"))
print("PASS: gpu-bench.sh --cpu-smoke: %d runs, %s; SGEMM %.1f GFLOP/s"
      % (len(runs), ", ".join("%s %.1f s" % (r["name"], r["seconds"]) for r in runs),
         bench[0]["result"]["sgemm_gflops"]))
PY
