#!/usr/bin/env bash
# bench/vertigo.sh: Vertigo's outlier protocol (false loop closures added to ring, ringCity,
# manhattan, intel, city10000), vfslam against GTSAM GNC (TLS) and LM with DCS; writes
# bench/results/vertigo-<date>.md (or --out FILE.md).
#
#   bench/vertigo.sh [--sets ring,ringCity,manhattan,intel,city10000] [--kinds random,local,grouped]
#                    [--counts 100,500,1000] [--seeds 1,2,3] [--no-peers] [--peers-timeout 300]
#                    [--timeout 300] [--runs K] [--jobs 1] [--modes reject,keep] [--out FILE.md]
#                    [--peer-sets S] [--peer-kinds K] [--peer-counts N] [--peer-seeds S]
#
# Steps: build (Release) vfslam-solve in build/; find the peers venv (GTSAM, numpy) as
# bench/outliers.sh does; `bench/vertigo.py bench` generates the spoiled graphs, runs vfslam-solve
# --outliers reject and keep and the peers, scores them and writes the table (see its header for
# the protocol, where each detail comes from, and the scores).  Work files are in
# build/vertigo-bench/ (each run's files overwritten; the peer cache, build/vertigo-bench/cache,
# is kept, keyed by the sha256 of the spoiled file and the method).  --timeout applies to each
# vfslam run, --peers-timeout to each peer run (killed, shown as "timeout").  --jobs runs cases in
# parallel (default 1: timings on a shared 2-core machine should stay sequential).  The --peer-*
# filters restrict the peers to part of the matrix.  Exit status 1 when a vfslam step fails
# (targets are shown in the table, not in the status).
#
# Environment: VFSLAM_PEERS_VENV (default ~/.cache/vfslam-peers; /work/peers-venv is used when
# that one cannot import gtsam and it can), VFSLAM_PEERS_TOOLS (default ../shared/tools),
# VFSLAM_DATASETS (default ../shared/datasets; the files are read there, never copied).
set -euo pipefail
cd "$(dirname "$0")/.."

orig="$*" peers=1 out=bench/results/vertigo-$(date -u +%Y-%m-%d).md
args=()
while [ $# -gt 0 ]; do
  case $1 in
    --no-peers) peers=0; args+=("$1"); shift ;;
    --out) out=$2; shift 2 ;;
    --sets|--kinds|--counts|--seeds|--modes|--peers-timeout|--timeout|--runs|--jobs|--peer-sets|--peer-kinds|--peer-counts|--peer-seeds)
      [ $# -ge 2 ] || { echo "vertigo.sh: $1 needs a value" >&2; exit 2; }
      args+=("$1" "$2"); shift 2 ;;
    -h|--help) sed -n '2,27p' "$0"; exit 0 ;;
    *) echo "vertigo.sh: unknown option $1" >&2; exit 2 ;;
  esac
done

work=build/vertigo-bench
note() { printf 'vertigo.sh: %s\n' "$*" >&2; }
die() { note "$*"; exit 1; }
run() { # run LOG CMD...: stop with the log's tail on failure
  local log=$1; shift
  if ! "$@" >"$log" 2>&1; then tail -n 20 "$log" >&2; die "failed: $* (log: $log)"; fi
}

mkdir -p "$work" "$(dirname "$out")"
note "building"
run "$work/configure.log" cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
run "$work/build.log" cmake --build build -j2 --target vfslam-solve

# the peers venv (GTSAM; its numpy also serves the scoring)
. bench/peers_venv.sh

note "running (log: $work/bench.log)"
status=0
"$py" bench/vertigo.py bench --bin build/bin/vfslam-solve --work "$work" \
  --datasets "${VFSLAM_DATASETS:-../shared/datasets}" --out "$out" \
  --command "bench/vertigo.sh${orig:+ $orig}" ${args[@]+"${args[@]}"} 2> >(tee "$work/bench.log" >&2) || status=$?
note "wrote $out"
exit "$status"
