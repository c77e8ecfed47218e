#!/usr/bin/env bash
# bench/growth.sh: time and memory of one batch solve as the map grows (issue #4's growth target).
# Simulated cities that grow with the drive (about one pass over the streets, as a robot
# exploring would): vfslam-sim --keyframes N --seed 1 --blocks max(5, round(sqrt(N / 20))), then
# vfslam-solve --stats --truth with each method, K runs each (interleaved: decoupled, full, decoupled,
# ...), reporting the median and the min-max of the wall time (solve_ms) and of the process CPU time
# over the same span (cpu_ms).  Prints a markdown table (and writes it with -o).
set -euo pipefail

usage() {
  cat <<'EOF'
usage: bench/growth.sh [--sizes N,N,...] [--runs K] [-o OUT.md]
  --sizes LIST  keyframes (default 1000,3000,10000,30000,100000)
  --runs K      runs per method and size; median and min-max reported (default 3)
  -o OUT.md     also write the table there
environment: VFSLAM_BUILD_DIR (default build)
EOF
}

die() { echo "bench/growth.sh: error: $*" >&2; exit 1; }
sizes=1000,3000,10000,30000,100000 out="" runs=3
command="bench/growth.sh${*:+ $*}"
while [ $# -gt 0 ]; do
  case $1 in
    --sizes) sizes=${2:?--sizes needs a value}; shift ;;
    -o) out=${2:?-o needs a value}; shift ;;
    --runs) runs=${2:?--runs needs a value}; shift ;;
    -h|--help) usage; exit 0 ;;
    *) usage >&2; die "unknown argument '$1'" ;;
  esac
  shift
done

[[ $runs =~ ^[1-9][0-9]*$ ]] || die "--runs must be a positive integer, got '$runs'"
[[ $sizes =~ ^[0-9]+(,[0-9]+)*$ ]] || die "--sizes must be like 1000,3000, got '$sizes'"
cd "$(dirname "$0")/.."
build=${VFSLAM_BUILD_DIR:-build}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j2 --target vfslam-solve vfslam-sim >/dev/null
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

load_start=$(cut -d' ' -f1-3 /proc/loadavg) loads=""
table="| keyframes | edges | decoupled wall ms | decoupled CPU ms | full wall ms | full CPU ms | of which §6 ms | full iterations | solve heap peak | arena | ATE full (m) |
|---|---|---|---|---|---|---|---|---|---|---|"
for n in ${sizes//,/ }; do
  blocks=$(awk -v n="$n" 'BEGIN { b = int(sqrt(n / 20) + 0.5); print (b < 5 ? 5 : b) }')
  "$build/bin/vfslam-sim" --keyframes "$n" --seed 1 --blocks "$blocks" -o "$work/city.g2o" \
    --truth "$work/city.truth" >/dev/null
  loads="${loads:+$loads, }$n: $(cut -d' ' -f1 /proc/loadavg)"
  : >"$work/dec.json"
  : >"$work/full.json"
  for ((r = 0; r < runs; r++)); do
    "$build/bin/vfslam-solve" "$work/city.g2o" --method decoupled --stats | tail -1 >>"$work/dec.json"
    "$build/bin/vfslam-solve" "$work/city.g2o" --method full --stats --truth "$work/city.truth" | tail -1 >>"$work/full.json"
  done
  row=$(python3 - "$work/dec.json" "$work/full.json" <<'EOF'
import json, statistics, sys
d, f = ([json.loads(line) for line in open(p)] for p in sys.argv[1:3])
mb = lambda b: "%.2g MB" % (b / 1e6) if b < 1e7 else "%.1f MB" % (b / 1e6)
def spread(runs, key):  # "median (min-max)" over the runs, or the one value
    v = [r[key] for r in runs]
    m = "{:.1f}".format(statistics.median(v))
    return m if len(v) == 1 else "{} ({:.1f}–{:.1f})".format(m, min(v), max(v))
last = f[-1]
print("| {:,} | {:,} | {} | {} | {} | {} | {} | {} | {} | {} | {:.3f} |".format(
    last["poses"], last["edges"], spread(d, "solve_ms"), spread(d, "cpu_ms"), spread(f, "solve_ms"),
    spread(f, "cpu_ms"), spread(f, "ms_outliers"), last["iterations"],
    mb(max(r["solve_heap_peak_bytes"] for r in f)), mb(last["arena_bytes"]), last["ate_truth_m"]).replace(",", " "))
EOF
)
  table="$table
$row"
  echo "bench/growth.sh: $n keyframes done" >&2
done
commit=$(git rev-parse --short HEAD 2>/dev/null || echo '?')
[ -z "$(git status --porcelain 2>/dev/null)" ] || commit="$commit (working tree modified)"
report="Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), load average $load_start at the start, $(cut -d' ' -f1-3 /proc/loadavg) at the end, $(date -u '+%Y-%m-%d %H:%M UTC'), commit $commit. Command: \`$command\` (VFSLAM_BUILD_DIR=$build); $runs runs per method and size, interleaved; median (min–max). Wall: solve_ms; CPU: cpu_ms, the process CPU time over the same span.

$table

1-minute load average before each size: $loads."
echo "$report"
[ -z "$out" ] || echo "$report" > "$out"
