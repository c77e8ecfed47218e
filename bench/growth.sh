#!/usr/bin/env bash
# bench/growth.sh: time and memory of one batch solve as the map grows (issue #4's growth target).
# Simulated cities that grow with the drive (about one pass over the streets, as a robot
# exploring would): vfslam-sim --keyframes N --seed 1 --blocks max(5, round(sqrt(N / 20))), then
# vfslam-solve --stats --truth with each method.  Prints a markdown table (and writes it with -o).
set -euo pipefail

usage() {
  cat <<'EOF'
usage: bench/growth.sh [--sizes N,N,...] [-o OUT.md]
  --sizes LIST  keyframes (default 1000,3000,10000,30000,100000)
  -o OUT.md     also write the table there
environment: VFSLAM_BUILD_DIR (default build)
EOF
}

die() { echo "bench/growth.sh: error: $*" >&2; exit 1; }
sizes=1000,3000,10000,30000,100000 out=""
while [ $# -gt 0 ]; do
  case $1 in
    --sizes) sizes=${2:?--sizes needs a value}; shift ;;
    -o) out=${2:?-o needs a value}; shift ;;
    -h|--help) usage; exit 0 ;;
    *) usage >&2; die "unknown argument '$1'" ;;
  esac
  shift
done

cd "$(dirname "$0")/.."
build=${VFSLAM_BUILD_DIR:-build}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j2 --target vfslam-solve vfslam-sim >/dev/null
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# one JSON field of a --stats line
field() { python3 -c "import json,sys; print(json.loads(sys.argv[1])[sys.argv[2]])" "$1" "$2"; }

table="| keyframes | edges | decoupled ms | full ms | of which §6 ms | full iterations | solve heap peak | arena | ATE full (m) |
|---|---|---|---|---|---|---|---|---|"
for n in ${sizes//,/ }; do
  blocks=$(awk -v n="$n" 'BEGIN { b = int(sqrt(n / 20) + 0.5); print (b < 5 ? 5 : b) }')
  "$build/bin/vfslam-sim" --keyframes "$n" --seed 1 --blocks "$blocks" -o "$work/city.g2o" \
    --truth "$work/city.truth" >/dev/null
  dec=$("$build/bin/vfslam-solve" "$work/city.g2o" --method decoupled --stats | tail -1)
  full=$("$build/bin/vfslam-solve" "$work/city.g2o" --method full --stats --truth "$work/city.truth" | tail -1)
  row=$(python3 - "$dec" "$full" <<'EOF'
import json, sys
d, f = json.loads(sys.argv[1]), json.loads(sys.argv[2])
mb = lambda b: "%.2g MB" % (b / 1e6) if b < 1e7 else "%.1f MB" % (b / 1e6)
print("| {:,} | {:,} | {:.1f} | {:.1f} | {:.1f} | {} | {} | {} | {:.3f} |".format(
    f["poses"], f["edges"], d["solve_ms"], f["solve_ms"], f["ms_outliers"], f["iterations"],
    mb(f["solve_heap_peak_bytes"]), mb(f["arena_bytes"]), f["ate_truth_m"]).replace(",", " "))
EOF
)
  table="$table
$row"
  echo "bench/growth.sh: $n keyframes done" >&2
done
report="Machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%Y-%m-%d), commit $(git rev-parse --short HEAD 2>/dev/null || echo '?').

$table"
echo "$report"
[ -z "$out" ] || echo "$report" > "$out"
