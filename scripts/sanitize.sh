#!/usr/bin/env bash
# Builds the library, the program and the tests with AddressSanitizer + UndefinedBehaviorSanitizer
# (clang 14) into a build folder of their own and runs the unit, parity and e2e tests under them
# (docs/robustness.md, "Sanitizers").
#   bash scripts/sanitize.sh [--no-torch] [build-dir]   (default build-dir: build-asan,
#                                                        build-asan-notorch with --no-torch)
#   --no-torch   only the sources of core, geometry, io and render that do not parse LibTorch's
#                headers and their tests (scripts/sanitize/build_notorch.sh, no CMake; LibTorch's
#                thread pool is linked, not compiled): a build of a few CPU-minutes
# Extra arguments after "--" go to ctest (full run) or to every test program (--no-torch).
# VECSET_TEST_TIMEOUT: seconds each GoogleTest test may run (default 3600; 1200 in normal builds).
# Every sanitizer report of every process (the tests and the vecset processes they start) lands in
# <build-dir>/sanitizer-logs/; the run fails when a test fails or when any report was written.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
NO_TORCH=0
BUILD_DIR=""
EXTRA=()
while [ $# -gt 0 ]; do
  case "$1" in
    --no-torch) NO_TORCH=1 ;;
    --) shift; EXTRA=("$@"); break ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    -*) echo "sanitize.sh: unknown option $1" >&2; exit 2 ;;
    *) BUILD_DIR=$1 ;;
  esac
  shift
done
if [ -z "$BUILD_DIR" ]; then
  BUILD_DIR=build-asan
  [ "$NO_TORCH" -eq 1 ] && BUILD_DIR=build-asan-notorch
fi
JOBS=${JOBS:-$(nproc)}

# The packages of scripts/setup.sh (without the web editor's) and clang with its sanitizer runtimes.
PKGS=(cmake ninja-build g++ pkg-config python3 clang libclang-rt-14-dev
      nlohmann-json3-dev libstb-dev libjpeg-dev libcli11-dev libtinygltf-dev libassimp-dev
      libembree-dev libnanoflann-dev libeigen3-dev libspdlog-dev libfmt-dev
      libgtest-dev libgmock-dev)
[ "$NO_TORCH" -eq 0 ] && PKGS+=(libtorch-dev libopenblas0-pthread libcpp-httplib-dev)
source scripts/lib/apt.sh
apt_install_missing sanitize "${PKGS[@]}"

SAN_FLAGS="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined"
# -O1: the sanitizers' usual level (RelWithDebInfo's -O2 costs build time and hides little);
# line tables are all the reports' stacks need.
OPT_FLAGS="-O1 -gline-tables-only"

LOG_DIR="$ROOT/$BUILD_DIR/sanitizer-logs"
# halt_on_error/abort_on_error: the first report ends the process; log_path: one file per process
# that reports (the test programs and the vecset processes the e2e tests start, whose exit code a
# test may expect to be non-zero anyway). Suppressions: scripts/sanitize/, one reason per line.
export ASAN_OPTIONS="halt_on_error=1:abort_on_error=1:detect_stack_use_after_return=0:check_initialization_order=1:detect_leaks=1:log_path=$LOG_DIR/asan:suppressions=$ROOT/scripts/sanitize/asan.supp"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:log_path=$LOG_DIR/ubsan:suppressions=$ROOT/scripts/sanitize/ubsan.supp"
export LSAN_OPTIONS="suppressions=$ROOT/scripts/sanitize/lsan.supp:print_suppressions=1"

t0=$(date +%s)
if [ "$NO_TORCH" -eq 0 ]; then
  nice -n 19 cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_CXX_FLAGS="$SAN_FLAGS" -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$OPT_FLAGS -DNDEBUG" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DVECSET_BUILD_BENCH=OFF -DVECSET_TEST_TIMEOUT="${VECSET_TEST_TIMEOUT:-3600}"
  nice -n 19 cmake --build "$BUILD_DIR" -j "$JOBS"
else
  bash scripts/sanitize/build_notorch.sh "$BUILD_DIR" "$SAN_FLAGS $OPT_FLAGS"
fi
t1=$(date +%s)
# wall time, and the CPU time of the compilers and linkers (the second line of `times`: children)
times > "$BUILD_DIR/.times"  # in this shell: $(times) would run in a subshell with no children
echo "[sanitize] build: $(( (t1 - t0) / 60 )) min $(( (t1 - t0) % 60 )) s wall, CPU (user sys): $(tail -1 "$BUILD_DIR/.times")"

rm -rf "$LOG_DIR"
mkdir -p "$LOG_DIR"
rc=0
if [ "$NO_TORCH" -eq 0 ]; then
  # The gtest suites carry their tier in the suite name (Unit*, Parity*, E2E*; docs/conventions.md).
  nice -n 19 ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$JOBS" \
    -R '^(Unit|Parity|E2E)' "${EXTRA[@]}" || rc=$?
else
  nice -n 19 bash scripts/sanitize/run_notorch.sh "$BUILD_DIR" "${EXTRA[@]}" || rc=$?
fi
t2=$(date +%s)
times > "$BUILD_DIR/.times"
echo "[sanitize] tests: $(( (t2 - t1) / 60 )) min $(( (t2 - t1) % 60 )) s wall; CPU of build and tests (user sys): $(tail -1 "$BUILD_DIR/.times")"

reports=$(find "$LOG_DIR" -type f | sort)
if [ -n "$reports" ]; then
  echo "[sanitize] sanitizer reports:"
  for f in $reports; do
    echo "==== $f"
    cat "$f"
  done
  rc=1
fi
if [ "$rc" -eq 0 ]; then
  echo "[sanitize] clean"
else
  echo "[sanitize] FAILED (tests or sanitizer reports above)"
fi
exit "$rc"
