#!/usr/bin/env bash
# bench/gps.sh: the GPS benchmark of issue #5.  Simulated odometry-only drives (no loop closures)
# with a GPS fix on every 10th keyframe, solved by vfslam with and without the fixes, scored against
# the simulator's truth and against a GTSAM Levenberg-Marquardt reference with GPS factors
# (bench/gps.py).  Writes bench/results/gps.md and prints it.
#
# Exit status: 0 every target met; 1 a step failed or a target was missed (the table is still
# written in the second case); 2 a bad command line.
set -euo pipefail

usage() {
  cat <<'EOF'
usage: bench/gps.sh [--seeds 1,2,3] [--runs K] [--keyframes N] [--out FILE]
  --seeds LIST    simulator seeds, one drive each (default 1 to 20)
  --runs K        timed repetitions of every solve, median reported (default 3)
  --keyframes N   keyframes per drive (default 4000: about 4 km)
  --out FILE      the report (default bench/results/gps.md)
environment:
  VFSLAM_PEERS_VENV   Python venv with gtsam and numpy (default: ~/.cache/vfslam-peers if it has
                      them, else ../peers-venv if it has them, else made at ~/.cache/vfslam-peers
                      by ../shared/tools/peers-venv.sh)
  VFSLAM_PEERS_TOOLS  where peers-venv.sh is (default ../shared/tools)
  VFSLAM_BUILD_DIR    CMake build directory (default build)
  VFSLAM_CMAKE_ARGS   extra arguments for the configure step (e.g. -DVFSLAM_WITH_LCM=OFF)
EOF
}

die() { echo "bench/gps.sh: error: $*" >&2; exit 1; }
note() { echo "bench/gps.sh: $*" >&2; }
trap 'die "line $LINENO failed: $BASH_COMMAND"' ERR
abspath() { (cd "$(dirname "$1")" 2>/dev/null && echo "$PWD/$(basename "$1")") || echo "$1"; }

seeds=$(seq -s, 1 20) runs=3 keyframes=4000 out=""
while [ $# -gt 0 ]; do
  case $1 in
    --seeds) seeds=${2:?--seeds needs a value}; shift ;;
    --runs) runs=${2:?--runs needs a value}; shift ;;
    --keyframes) keyframes=${2:?--keyframes needs a value}; shift ;;
    --out) out=$(abspath "${2:?--out needs a value}"); shift ;;
    -h|--help) usage; exit 0 ;;
    *) usage >&2; echo "bench/gps.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
  shift
done
[[ $seeds =~ ^[0-9]+(,[0-9]+)*$ ]] || { echo "bench/gps.sh: --seeds must be like 1,2,3, got '$seeds'" >&2; exit 2; }
[[ $runs =~ ^[1-9][0-9]*$ ]] || { echo "bench/gps.sh: --runs must be a positive integer, got '$runs'" >&2; exit 2; }
[[ $keyframes =~ ^[1-9][0-9]*$ ]] || { echo "bench/gps.sh: --keyframes must be a positive integer, got '$keyframes'" >&2; exit 2; }

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
build=${VFSLAM_BUILD_DIR:-build}
tools=${VFSLAM_PEERS_TOOLS:-../shared/tools}
out=${out:-bench/results/gps.md}
work=$build/bench-gps
# the drive of issue #5 (the lead's command); --seed is added per drive
sim_args="--keyframes $keyframes --loop-prob 0 --gps-every 10 --gps-sigma 1.5 --sigma-xy 0.1 --sigma-theta 0.02 --blocks 40 --block-m 20"

# run LOG CMD...: run a step with its output in LOG; on failure show the log's tail and stop.
run() {
  local log=$1; shift
  if ! "$@" >"$log" 2>&1; then
    tail -n 30 "$log" >&2
    die "step failed: $* (full log: $log)"
  fi
}

# 1. build
mkdir -p "$build"
note "building in $build"
# shellcheck disable=SC2086  # VFSLAM_CMAKE_ARGS is a list of words
run "$build/gps-configure.log" cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release ${VFSLAM_CMAKE_ARGS:-}
run "$build/gps-build.log" cmake --build "$build" -j2 --target vfslam-solve vfslam-sim
sim=$build/bin/vfslam-sim solve=$build/bin/vfslam-solve
[ -x "$sim" ] && [ -x "$solve" ] || die "the build made no $sim / $solve"
rm -rf "$work"
mkdir -p "$work" "$(dirname "$out")"

# 2. the peers venv
has_gtsam() { [ -x "$1/bin/python" ] && "$1/bin/python" -c 'import gtsam, numpy' >/dev/null 2>&1; }
if [ -n "${VFSLAM_PEERS_VENV:-}" ]; then
  venv=$VFSLAM_PEERS_VENV
elif has_gtsam "$HOME/.cache/vfslam-peers"; then
  venv=$HOME/.cache/vfslam-peers
elif has_gtsam "$root/../peers-venv"; then
  venv=$(cd "$root/../peers-venv" && pwd)
else
  venv=$HOME/.cache/vfslam-peers
fi
if ! has_gtsam "$venv"; then
  note "making the peers venv in $venv (a few minutes)"
  run "$work/venv.log" "$tools/peers-venv.sh" "$venv"
  has_gtsam "$venv" || die "$venv/bin/python cannot import gtsam and numpy"
fi
py=$venv/bin/python
note "peers venv: $venv"

# 3. drives and vfslam solves
IFS=, read -r -a seed_list <<<"$seeds"
for s in "${seed_list[@]}"; do
  d=$work/s$s
  mkdir -p "$d"
  note "seed $s: simulating and solving"
  # shellcheck disable=SC2086
  run "$d/sim.log" "$sim" $sim_args --seed "$s" -o "$d/gps.g2o" --truth "$d/truth.txt"
  grep -q '^GPS_\(FIX\|LOCAL\) ' "$d/gps.g2o" || die "seed $s: the simulated file has no GPS lines"
  grep -v '^GPS_\(FIX\|LOCAL\) ' "$d/gps.g2o" >"$d/nogps.g2o"
  for var in gps nogps; do
    for m in seed decoupled full; do
      geo=()
      [ "$var" = gps ] && geo=(--geo "$d/$m.$var.geo")
      : >"$d/$m.$var.json"
      for ((k = 0; k < runs; ++k)); do
        run "$d/$m.$var.log" "$solve" "$d/$var.g2o" --method "$m" --stats --truth "$d/truth.txt" \
          -o "$d/$m.$var.g2o" "${geo[@]}"
        cat "$d/$m.$var.log" >>"$d/$m.$var.json"
      done
    done
  done
done

# 4. reference and report
cpu=$(lscpu 2>/dev/null | sed -n 's/^Model name:[[:space:]]*//p' | head -n 1)
[ -n "$cpu" ] || cpu=$(sed -n 's/^model name[[:space:]]*:[[:space:]]*//p' /proc/cpuinfo | head -n 1)
commit=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
modified=$( (git status --porcelain --untracked-files=no 2>/dev/null || true) | awk '{print $NF}' | paste -sd, - | sed 's/,/, /g')
[ -z "$modified" ] || commit="$commit, with uncommitted changes to $modified"
commands="bench/gps.sh --seeds $seeds --runs $runs --keyframes $keyframes
# per seed S, in $work/sS/ (what the script runs):
$sim $sim_args --seed S -o gps.g2o --truth truth.txt
grep -v '^GPS_\\(FIX\\|LOCAL\\) ' gps.g2o > nogps.g2o
$solve gps.g2o   --method M --stats --truth truth.txt -o M.gps.g2o --geo M.gps.geo   # M = seed decoupled full, $runs times
$solve nogps.g2o --method M --stats --truth truth.txt -o M.nogps.g2o                 # M = seed decoupled full, $runs times
$py bench/gps.py --work $work --seeds $seeds --runs $runs --md $out"
status=0
"$py" bench/gps.py --work "$work" --seeds "$seeds" --runs "$runs" --md "$out" \
  --machine "$(nproc) × $cpu, $(uname -sm)" --date "$(date -u +%Y-%m-%dT%H:%MZ)" --commit "$commit" \
  --drive "vfslam-sim $sim_args --seed S for S in $seeds; fixes every 10th keyframe (σ = 1.5 m), no loop closures" \
  --commands "$commands" || status=$?
case $status in
  0) note "report: $out (every target met)" ;;
  3) note "report: $out (a target was missed: see its Targets section)"; exit 1 ;;
  *) die "bench/gps.py failed (status $status)" ;;
esac
