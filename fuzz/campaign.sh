#!/usr/bin/env bash
# The seeded campaign: every target in turn (never two at once), each until it has made RUNS
# executions (default 10^7) or run SECONDS (default 3600), whichever comes first, at the lowest
# priority. Summary lines go to fuzz/corpus-work/campaign.txt.
#   fuzz/campaign.sh [SECONDS] [TARGET ...]      RUNS=2000000 fuzz/campaign.sh 600 ply
# The body is one function, called on the last line together with exit: bash has read all of it
# before it runs any, so an edit of this file cannot reach a run in progress.
main() {
  here="$(cd "$(dirname "$0")" && pwd)"
  secs="${1:-3600}"
  runs="${RUNS:-10000000}"
  shift || true
  targets=("$@")
  [ ${#targets[@]} -eq 0 ] && targets=(ply obj glb image safetensors config toycase serve bench)
  for t in "${targets[@]}"; do
    start=$(date +%s)
    "$here/run.sh" "$t" "$secs" -runs="$runs" > /dev/null 2>&1
    log="$here/corpus-work/$t.log"
    {
      echo "== $t $(date -u +%FT%TZ) wall $(($(date +%s) - start)) s"
      grep -E "^#[0-9]+" "$log" | tail -n 1
      grep -E "^stat::" "$log"
      grep -E "ERROR: |runtime error|Test unit written|deadly signal|timeout after" "$log" | head -n 5
    } >> "$here/corpus-work/campaign.txt"
  done
}
main "$@"; exit
