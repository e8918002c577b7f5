#!/usr/bin/env bash
# Runs the test programs of scripts/sanitize/build_notorch.sh (the unit, parity and e2e suites:
# Unit*, Parity*, E2E*), two at a time; prints each program's summary and the totals.
#   bash scripts/sanitize/run_notorch.sh BUILD_DIR [gtest arguments...]
set -uo pipefail
cd "$(dirname "$0")/../.."
BUILD_DIR=$1
shift
# As the ctest runs: two test processes at once, one thread each (LibTorch's pool in geometry).
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
rc=0
names=()
for t in "$BUILD_DIR"/test_*; do
  [ -x "$t" ] || continue
  rm -f "$t.rc"
  ( "$t" --gtest_filter='Unit*:Parity*:E2E*' "$@" > "$t.log" 2>&1; echo $? > "$t.rc" ) &
  names+=("$t")
  while [ "$(jobs -rp | wc -l)" -ge "${JOBS:-$(nproc)}" ]; do wait -n; done
done
wait
passed=0
failed=0
skipped=0
for i in "${!names[@]}"; do
  if [ "$(cat "${names[$i]}.rc" 2>/dev/null)" != 0 ]; then
    rc=1
    echo "==== ${names[$i]} failed:"
    cat "${names[$i]}.log"
  fi
  p=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) test.*/\1/p' "${names[$i]}.log")
  f=$(sed -n 's/^\[  FAILED  \] \([0-9]*\) test.*/\1/p' "${names[$i]}.log")
  s=$(sed -n 's/^\[  SKIPPED \] \([0-9]*\) test.*/\1/p' "${names[$i]}.log")
  echo "${names[$i]}: passed ${p:-0}, failed ${f:-0}, skipped ${s:-0}"
  passed=$((passed + ${p:-0}))
  failed=$((failed + ${f:-0}))
  skipped=$((skipped + ${s:-0}))
done
echo "[sanitize] tests passed $passed, failed $failed, skipped $skipped"
# Every fuzz target's seeds and regressions, replayed under the sanitizers.
replayed=0
for r in "$BUILD_DIR"/fuzz_replay_*; do
  [ -x "$r" ] || continue
  t=${r##*/fuzz_replay_}
  inputs=$t
  dirs=()
  for d in fuzz/seeds/$inputs fuzz/regressions/$inputs; do [ -d "$d" ] && dirs+=("$d"); done
  if "$r" "${dirs[@]}" > "$r.log" 2>&1; then
    replayed=$((replayed + 1))
    echo "$r: $(tail -n 1 "$r.log")"
  else
    rc=1
    echo "==== $r failed:"
    tail -n 40 "$r.log"
  fi
done
echo "[sanitize] fuzz replays passed: $replayed"
exit "$rc"
