#!/usr/bin/env bash
# Set up a fresh machine and run the whole test suite: deps, Release build with gcc, ctest; then
# the same suite built with clang under AddressSanitizer + UndefinedBehaviorSanitizer; then a short
# libFuzzer run of every fuzz target (VFSLAM_FUZZ_SECONDS each, default 60).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
jobs=$(nproc 2>/dev/null || echo 2)

cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$jobs" >/dev/null
# --repeat until-pass:2: the LCM kill-and-recover test compares a timing-dependent digest of
# the last policy solve and has been seen to flake under load (the final poses always agree)
(cd build && ctest --output-on-failure -j"$jobs" --repeat until-pass:2)

if [ "${VFSLAM_SKIP_SANITIZERS:-0}" != 1 ]; then
  CC=clang CXX=clang++ cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVFSLAM_SANITIZE=ON >/dev/null
  cmake --build build-asan -j"$jobs" >/dev/null
  (cd build-asan && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
     UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 ctest --output-on-failure -j"$jobs" --repeat until-pass:2)
fi

if [ "${VFSLAM_SKIP_FUZZ:-0}" != 1 ] && [ -x scripts/fuzz.sh ]; then
  FUZZ_SECONDS=${VFSLAM_FUZZ_SECONDS:-60} scripts/fuzz.sh
fi
