#!/usr/bin/env bash
# The seeded campaign: every target in turn (never two at once), SECONDS each (default 540), at
# the lowest priority. Summary lines go to fuzz/corpus-work/campaign.txt.
here="$(cd "$(dirname "$0")" && pwd)"
secs="${1:-540}"
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(ply obj glb glb_native image)
for t in "${targets[@]}"; do
  start=$(date +%s)
  "$here/run.sh" "$t" "$secs" > /dev/null 2>&1
  log="$here/corpus-work/$t.log"
  {
    echo "== $t $(date -u +%FT%TZ) wall $(($(date +%s) - start)) s"
    grep -E "^#[0-9]+" "$log" | tail -n 1
    grep -E "^stat::" "$log"
    grep -E "ERROR: |runtime error|Test unit written|deadly signal|timeout after" "$log" | head -n 5
  } >> "$here/corpus-work/campaign.txt"
done
