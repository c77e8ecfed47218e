#!/usr/bin/env bash
# Set up a fresh machine and run the whole test suite: deps, Release build with gcc, ctest; then
# the same suite built with clang under AddressSanitizer + UndefinedBehaviorSanitizer; then a short
# libFuzzer run of every fuzz target (VFSLAM_FUZZ_SECONDS each, default 60).
#
# Every test runs once: a test that fails is a failure, never retried.  A test whose part is
# missing (a data set, LCM, python3, GeographicLib, a network namespace) exits 77 and ctest reports
# it Skipped; under CI=true every part must be present, so such a test fails by itself and this
# script fails too if ctest reports any test Skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
jobs=$(nproc 2>/dev/null || echo 2)

# ctest in build dir $1 (environment as given); under CI=true no test may be skipped.
run_ctest() {
  local dir=$1 log
  log=$(mktemp)
  (cd "$dir" && ctest --output-on-failure -j"$jobs") 2>&1 | tee "$log"
  if [ "${CI:-}" = true ] && grep -q '\*\*\*Skipped\|(Skipped)' "$log"; then
    echo "test.sh: CI=true and ctest skipped a test in $dir (every part must be present):" >&2
    grep '\*\*\*Skipped' "$log" >&2 || true
    rm -f "$log"
    exit 1
  fi
  rm -f "$log"
}

cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$jobs" >/dev/null
run_ctest build

if [ "${VFSLAM_SKIP_SANITIZERS:-0}" != 1 ]; then
  CC=clang CXX=clang++ cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVFSLAM_SANITIZE=ON >/dev/null
  cmake --build build-asan -j"$jobs" >/dev/null
  ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    run_ctest build-asan
fi

if [ "${VFSLAM_SKIP_FUZZ:-0}" != 1 ] && [ -x scripts/fuzz.sh ]; then
  FUZZ_SECONDS=${VFSLAM_FUZZ_SECONDS:-60} scripts/fuzz.sh
fi
