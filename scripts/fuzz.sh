#!/usr/bin/env bash
# Build the libFuzzer targets (fuzz/fuzz.cmake) with clang, -fsanitize=fuzzer,address,undefined,
# into build-fuzz, and run each for FUZZ_SECONDS (default 60) from its seed corpus
# (fuzz/corpus/<target>/) plus the regression inputs (tests/corpus/).  Exit status: 0 when no
# target crashed, leaked, timed out or broke an invariant; 1 otherwise (the reproducer's path is
# printed); 2 when nothing could be built.
#
#   FUZZ_SECONDS=600 scripts/fuzz.sh                 longer runs
#   FUZZ_TARGETS="fuzz_api_sequence" scripts/fuzz.sh one target
#   FUZZ_JOBS=2 scripts/fuzz.sh                      targets in parallel (default: nproc)
# New interesting inputs go to build-fuzz/fuzz-out/<target>/corpus, crashes to
# build-fuzz/fuzz-out/<target>/crash-*; replay one with  build-fuzz/fuzz/<target> FILE.
set -euo pipefail
cd "$(dirname "$0")/.."

seconds=${FUZZ_SECONDS:-60}
build=${FUZZ_BUILD_DIR:-build-fuzz}
targets=${FUZZ_TARGETS:-"fuzz_g2o_reader fuzz_api_sequence fuzz_lcm_bridge"}
jobs=${FUZZ_JOBS:-$(nproc 2>/dev/null || echo 2)}
out=$build/fuzz-out

if ! command -v clang >/dev/null; then
  echo "fuzz: clang not found (Debian: apt-get install clang)" >&2
  exit 2
fi
CC=clang CXX=clang++ cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVFSLAM_SANITIZE=ON \
  -DVFSLAM_FUZZ=ON -DVFSLAM_BUILD_TESTS=OFF >"$build.configure.log" 2>&1 ||
  { cat "$build.configure.log" >&2; exit 2; }
built=()
for t in $targets; do
  if cmake --build "$build" -j"$(nproc 2>/dev/null || echo 2)" --target "$t" >"$build.build-$t.log" 2>&1; then
    built+=("$t")
  elif grep -q "No rule to make target\|unknown target" "$build.build-$t.log"; then
    echo "fuzz: $t is not configured here (see fuzz/fuzz.cmake): skipped"
  else
    cat "$build.build-$t.log" >&2
    exit 2
  fi
done
[ ${#built[@]} -gt 0 ] || { echo "fuzz: no target built" >&2; exit 2; }

# regression inputs of a target: tests/corpus/<name without fuzz_>
regressions() {
  local short=${1#fuzz_}
  [ -d "tests/corpus/$short" ] && echo "tests/corpus/$short"
  return 0
}

run_one() {
  local t=$1 dir=$out/$1 rc=0
  rm -rf "$dir"
  mkdir -p "$dir/corpus"
  # libFuzzer writes new inputs into the first directory only: the seeds stay as committed
  ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:allocator_may_return_null=1} \
  UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1} \
    "$build/fuzz/$t" -max_total_time="$seconds" -timeout=60 -rss_limit_mb=4096 -print_final_stats=1 \
      -artifact_prefix="$dir/" "$dir/corpus" "fuzz/corpus/$t" $(regressions "$t") \
      >"$dir/log" 2>&1 || rc=$?
  echo "$rc" >"$dir/rc"
}

pids=()
for t in "${built[@]}"; do
  run_one "$t" &
  pids+=($!)
  if [ ${#pids[@]} -ge "$jobs" ]; then wait "${pids[0]}"; pids=("${pids[@]:1}"); fi
done
for p in "${pids[@]}"; do wait "$p"; done

failed=0
printf '%-20s %10s %8s %8s %8s  %s\n' target execs exec/s cov corpus result
for t in "${built[@]}"; do
  dir=$out/$t
  rc=$(cat "$dir/rc")
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$dir/log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$dir/log" | tail -1)
  cov=$(grep -ao 'cov: [0-9]*' "$dir/log" | tail -1 | cut -d' ' -f2)
  units=$(find "$dir/corpus" -type f | wc -l)
  artifacts=$(find "$dir" -maxdepth 1 -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' \
              -o -name 'oom-*' \) | sort)
  result=ok
  if [ "$rc" != 0 ] || [ -n "$artifacts" ]; then result="FAILED (exit $rc)"; failed=1; fi
  printf '%-20s %10s %8s %8s %8s  %s\n' "$t" "${execs:-?}" "${rate:-?}" "${cov:-?}" "$units" "$result"
  if [ "$result" != ok ]; then
    grep -a -m3 'invariant violated\|ERROR: \|SUMMARY' "$dir/log" | sed 's/^/    /' || true
    for a in $artifacts; do echo "    reproducer: $a  (replay: $build/fuzz/$t $a)"; done
    echo "    log: $dir/log"
  fi
done
exit $failed
