#!/usr/bin/env bash
# bench/outliers.sh: §6 outlier removal against GTSAM GNC (TLS) and LM on simulated cities with
# false loop closures; writes bench/results/outliers.md.
#
#   bench/outliers.sh [--keyframes N] [--fractions 0.05,0.10,0.20] [--seeds 1,2] [--runs K]
#                     [--no-peers]
#
# Steps: build (Release) vfslam-sim and the Python package (python/venv.sh: build/python-venv);
# for each fraction and seed, vfslam-sim writes the city and its ground truth; `bench/outliers.py
# vfslam`, through the package, takes the simulator's list of false edges and the clean graph from
# vfslam.simulate (the g2o output does not say which edges are false; the two graphs are checked
# bit for bit), solves the city with outliers rejected (K runs, median ms_total, edge_status()
# gives its verdicts) and kept, and the clean graph with outliers kept (the reference optimum);
# bench/outliers.py runs GTSAM GNC (TLS) and LM from odometry in the peers venv;
# bench/outliers.py report scores everything.
# Work files are in build/outliers-bench/ (wiped each run).  Exit status 1 when a vfslam step
# fails or a target (recall >= 95 %, true rejected <= 2 %, ATE <= 1.3 x clean) is missed.
#
# Environment: VFSLAM_PEERS_VENV (default ~/.cache/vfslam-peers; /work/peers-venv is used when
# that one cannot import gtsam and it can), VFSLAM_PEERS_TOOLS (default ../shared/tools).
set -euo pipefail
cd "$(dirname "$0")/.."

keyframes=3000 fractions=0.05,0.10,0.20 seeds=1,2 runs=3 peers=1
while [ $# -gt 0 ]; do
  case $1 in
    --keyframes) keyframes=$2; shift 2 ;;
    --fractions) fractions=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --runs) runs=$2; shift 2 ;;
    --no-peers) peers=0; shift ;;
    -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
    *) echo "outliers.sh: unknown option $1" >&2; exit 2 ;;
  esac
done

work=build/outliers-bench
note() { printf 'outliers.sh: %s\n' "$*" >&2; }
die() { note "$*"; exit 1; }
run() { # run LOG CMD...: stop with the log's tail on failure
  local log=$1; shift
  if ! "$@" >"$log" 2>&1; then tail -n 20 "$log" >&2; die "failed: $* (log: $log)"; fi
}

rm -rf "$work" && mkdir -p "$work" bench/results
note "building"
run "$work/configure.log" cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
run "$work/build.log" cmake --build build -j2 --target vfslam-sim
bin=build/bin
run "$work/python-venv.log" bash python/venv.sh build/python-venv build
vpy=build/python-venv/bin/python

# the peers venv (GTSAM; its numpy also serves the report)
. bench/peers_venv.sh

# one JSON field of a one-line JSON object
field() { "$py" -c 'import json,sys; v=json.loads(sys.stdin.readline()).get(sys.argv[1]); print("-" if v is None else v)' "$1"; }

manifest=$work/manifest.tsv
: >"$manifest"
status=0
IFS=, read -r -a fracs <<<"$fractions"
IFS=, read -r -a seedlist <<<"$seeds"
for f in "${fracs[@]}"; do
  for s in "${seedlist[@]}"; do
    name=city${keyframes}_f${f}_s${s}
    d=$work/$name
    mkdir -p "$d"
    note "$name: graph"
    run "$d/sim.log" "$bin/vfslam-sim" --keyframes "$keyframes" --seed "$s" --false-loops "$f" \
      -o "$d/city.g2o" --truth "$d/truth.txt"
    note "$name: vfslam"
    if ! "$vpy" bench/outliers.py vfslam "$d/city.g2o" --fraction "$f" --seed "$s" \
         --keyframes "$keyframes" --truth "$d/truth.txt" --dir "$d" --runs "$runs" \
         >>"$manifest" 2>"$d/vfslam.err"; then
      note "$name: bench/outliers.py vfslam failed: $(tail -n 1 "$d/vfslam.err")"
      status=1
      continue
    fi

    if [ "$peers" = 1 ]; then
      note "$name: GTSAM GNC and LM from odometry (minutes)"
      "$py" bench/outliers.py peers "$d/city.g2o" --out-prefix "$d/peer" >"$d/peers.json" 2>"$d/peers.err" ||
        note "$name: outliers.py peers failed, see $d/peers.err"
      while read -r line; do
        m=$(field name <<<"$line") err=$(field error <<<"$line") secs=$(field seconds <<<"$line")
        rej=-
        [ "$m" = gtsam_gnc_tls_odometry ] && rej=$d/peer.$m.rejected
        [ "$err" = - ] && err=
        printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t\t%s\n' "$f" "$s" "$d/city.g2o" "$d/truth.txt" \
          "$d/false.txt" "$m" "$d/peer.$m.txt" "$rej" "$secs" "$d/clean_opt.g2o" "$err" >>"$manifest"
      done <"$d/peers.json"
    fi
  done
done

note "report"
machine="$(uname -m), $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')"
"$py" bench/outliers.py report "$manifest" --md bench/results/outliers.md --machine "$machine" ||
  status=1
note "wrote bench/results/outliers.md"
exit "$status"
