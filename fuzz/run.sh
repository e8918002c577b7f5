#!/usr/bin/env bash
# Runs one fuzz target (built by fuzz/build.sh), growing the working corpus fuzz/corpus-work/<target>/
# (seeded from fuzz/seeds/<target>/ and fuzz/regressions/<target>/), at nice FUZZ_NICE (default 19).
#   fuzz/run.sh TARGET [SECONDS] [extra libFuzzer flags]
# Crash, leak, timeout and out-of-memory inputs go to fuzz/corpus-work/<target>-artifacts/; the log
# (with libFuzzer's final statistics) to fuzz/corpus-work/<target>.log.
set -euo pipefail
# The body is one function, called on the last line together with exit: bash has read all of it
# before it runs any, so an edit of this file cannot reach a run in progress.
main() {
  here="$(cd "$(dirname "$0")" && pwd)"
  t="$1"
  secs="${2:-660}"
  shift $(($# < 2 ? $# : 2))
  case "$t" in
    ply | obj) max_len=65536 dict="$t" ;;
    glb) max_len=65536 dict=glb ;;
    image) max_len=1048576 dict=image ;;
    safetensors) max_len=65536 dict=safetensors ;;
    config) max_len=16384 dict=config ;;
    toycase) max_len=16384 dict=toycase ;;
    serve) max_len=16384 dict=serve ;;  # built by fuzz/build_over_library.sh
    bench) max_len=16384 dict=bench ;;  # built by fuzz/build_over_library.sh
    *) echo "unknown target $t" >&2; exit 2 ;;
  esac
  work="$here/corpus-work"
  mkdir -p "$work/$t" "$work/$t-artifacts"
  cp -n "$here/seeds/$t"/* "$work/$t/" 2>/dev/null || true
  cp -n "$here/regressions/$t"/* "$work/$t/" 2>/dev/null || true
  export UBSAN_OPTIONS="print_stacktrace=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
  exec nice -n "${FUZZ_NICE:-19}" "$here/out/${t}_fuzz" "$work/$t" -dict="$here/dict/$dict.dict" \
    -max_len="$max_len" -timeout="${FUZZ_TIMEOUT:-5}" -rss_limit_mb=2048 -max_total_time="$secs" \
    -print_final_stats=1 -artifact_prefix="$work/$t-artifacts/" "$@" 2>&1 | tee "$work/$t.log" | tail -n 40
}
main "$@"; exit
