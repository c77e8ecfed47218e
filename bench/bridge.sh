#!/usr/bin/env bash
# bench/bridge.sh: the bridge's delivery benchmark (issue 19 item 5).  vfslam-robot-sim publishes
# a simulated city (vfslam-sim --keyframes 10000 --seed 1: 12 463 edges, 2 464 loop closures) to
# vfslam-lcm-bridge over udpm:// at 100, 1 000, 10 000 edges/s and flat out, clean and with 1 % of
# the datagrams dropped on purpose, then asks for a final solve (seq 4242); per run: edges lost or
# doubled, duplicates, resend requests, kernel drops, GAP_UNFILLED, ingest throughput,
# closure-to-pose latency, the bridge's CPU time and peak RSS, and the final chi2 against a batch
# vfslam-solve of the same graph.  Writes bench/results/bridge.md and prints it.
#
# Networking rule: LCM's udpm:// multicast only inside a private network namespace made here
# (unshare -n, lo up, 224.0.0.0/4 routed on lo), never on the host's network.  The 1 % drop is an
# nftables rule on the namespace's input hook (netem is not in every kernel; nft needs the
# nftables package, a bench-only dependency), or the publisher's own --drop-fraction 0.01.
set -euo pipefail

usage() {
  cat <<'EOF'
usage: bench/bridge.sh [--runs K] [--quick] [--cases LIST]
  --runs K      rounds; every case once per round, round robin (default 3)
  --quick       1 round, rates 1000 and flat out only
  --cases LIST  comma-separated subset of: r100,r1000,r10000,r0,nft100,nft1000,nft10000,nft0,
                df0,legacy0 (default all)
environment: VFSLAM_BUILD_DIR (default build), VFSLAM_CMAKE_ARGS (extra cmake -D options)
EOF
}

die() { echo "bench/bridge.sh: error: $*" >&2; exit 1; }
note() { echo "bench/bridge.sh: $*" >&2; }

all_cases="r100,r1000,r10000,r0,nft100,nft1000,nft10000,nft0,df0,legacy0"
runs=3 cases="" quick=0
if [ "${1:-}" != --in-netns ]; then
  while [ $# -gt 0 ]; do
    case $1 in
      --runs) runs=${2:?--runs needs a value}; shift ;;
      --quick) quick=1 ;;
      --cases) cases=${2:?--cases needs a value}; shift ;;
      -h|--help) usage; exit 0 ;;
      *) usage >&2; die "unknown argument '$1'" ;;
    esac
    shift
  done
  if [ "$quick" = 1 ]; then runs=1 cases=${cases:-r1000,r0,nft0,df0}; fi
  cases=${cases:-$all_cases}
  [[ $runs =~ ^[1-9][0-9]*$ ]] || die "--runs must be a positive integer, got '$runs'"
fi

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
build=${VFSLAM_BUILD_DIR:-build}
BIN=$root/$build/bin
work=$root/$build/bridge-bench
out=bench/results/bridge.md
HELPER=$root/bench/bridge.py
PREFIX_EDGES=3000 # rate 100: the first 3000 edges of the city, so that a run takes 30 s

# Inside the namespace: only the runs.  The LCM URL of the bridge has no recv_buf_size, so the
# bridge sizes its own receive buffer (--expected-rate, default 10 000/s); the publisher and the
# listener get the 4 MiB the namespace tests give every process (tests/lcm/common.sh).
BRIDGE_URL="udpm://239.255.76.67:7667?ttl=0"
PEER_URL="udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
unset LCM_DEFAULT_URL

# Background processes of a run, stopped on exit (by their own pids only).
PIDS=()
cleanup() {
  local p
  for p in "${PIDS[@]:-}"; do
    [ -n "$p" ] && kill -TERM "$p" 2>/dev/null || true
  done
  wait 2>/dev/null || true
}

# wait_for FILE REGEX SECONDS: 0 once FILE has a line matching REGEX, 1 after SECONDS.
wait_for() {
  local t=0 limit=$(($3 * 20))
  while ! grep -Eq "$2" "$1" 2>/dev/null; do
    sleep 0.05
    t=$((t + 1))
    [ "$t" -lt "$limit" ] || return 1
  done
}

# alive PID: running (a process that exited but is not reaped yet is a zombie: not alive)
alive() {
  local st
  st=$(cut -d' ' -f3 "/proc/$1/stat" 2>/dev/null) || return 1
  [ -n "$st" ] && [ "$st" != Z ]
}

nft_on() {
  nft add table inet vfsbench
  nft add chain inet vfsbench in '{ type filter hook input priority 0; }'
  nft add rule inet vfsbench in udp dport 7667 counter
  nft add rule inet vfsbench in udp dport 7667 numgen random mod 100 0 counter drop
}
nft_off() { # the two counters (all datagrams, dropped) into $1, then the table removed
  nft list table inet vfsbench | grep -o 'packets [0-9]*' | awk '{print $2}' | paste -sd' ' >"$1"
  nft delete table inet vfsbench
}

# one_run CASE K: one run of a case into $work/runs/CASE.K/
one_run() {
  local name=$1 k=$2 rate file count="" drop=none simflags=() d
  case $name in
    r*|nft*) rate=${name#r}; rate=${rate#nft} ;;
    df0|legacy0) rate=0 ;;
  esac
  case $name in nft*) drop=nft ;; df0) drop=publisher; simflags=(--drop-fraction 0.01) ;; esac
  [ "$name" = legacy0 ] && simflags=(--legacy)
  file=$work/city.g2o
  if [ "$rate" = 100 ]; then file=$work/city$PREFIX_EDGES.g2o; fi
  d=$work/runs/$name.$k
  rm -rf "$d"; mkdir -p "$d"
  echo "{\"case\":\"$name\",\"round\":$k,\"rate\":$rate,\"drop\":\"$drop\",\"file\":\"$file\",\"load_start\":\"$(cut -d' ' -f1-3 /proc/loadavg)\"}" >"$d/case.json"
  PIDS=()
  [ "$drop" = nft ] && nft_on
  "$BIN/vfslam-listener" --lcm-url "$PEER_URL" --json --until-status STOPPING --timeout 600 \
    >"$d/listener.jsonl" 2>"$d/listener.err" &
  local listener=$!; PIDS+=("$listener")
  # in its run directory with core dumps on: a crash leaves d/core for gdb
  (cd "$d" && ulimit -c unlimited && exec "$BIN/vfslam-lcm-bridge" --lcm-url "$BRIDGE_URL" \
    --log "$d/bridge.log" 2>"$d/bridge.err") &
  local bridge=$!; PIDS+=("$bridge")
  wait_for "$d/listener.jsonl" '"type":"status"' 30 || die "$name.$k: no status from the bridge in 30 s"
  local t0 t1 sim retries=0 idle_inputs="" waited=0 outcome=answered
  t0=$(date +%s.%N)
  "$BIN/vfslam-robot-sim" --lcm-url "$PEER_URL" --g2o "$file" --rate "$rate" --final-solve 4242 \
    "${simflags[@]}" >"$d/sim.json" 2>"$d/sim.err" &
  sim=$!; PIDS+=("$sim")
  # The answer to 4242.  The request (unsequenced) or the answer may be among the datagrams
  # dropped on purpose: when the bridge has been idle for 3 status periods (no new input) after
  # the publisher finished and no answer came, the request is sent again (counted: retries).
  while ! grep -q '"type":"pose_array".*"seq":4242,' "$d/listener.jsonl"; do
    sleep 0.1
    alive "$bridge" || { outcome=crashed; break; }
    kill -0 "$sim" 2>/dev/null && continue
    waited=$((waited + 1))
    if [ $((waited % 30)) = 0 ]; then
      local now_inputs
      now_inputs=$(grep '"type":"status"' "$d/listener.jsonl" | tail -1 | grep -o '"inputs":[0-9]*' || true)
      if [ "$now_inputs" = "$idle_inputs" ]; then
        if [ "$retries" -ge 5 ]; then
          note "$name.$k: FAILED: no answer to seq 4242 after $retries retries"
          outcome=no_answer; break
        fi
        retries=$((retries + 1))
        note "$name.$k: no answer to seq 4242 yet, bridge idle: request sent again ($retries)"
        "$BIN/vfslam-robot-sim" --lcm-url "$PEER_URL" --g2o "$file" --skip 100000000 --legacy \
          --final-solve 4242 --quiet
      fi
      idle_inputs=$now_inputs
    fi
    if [ "$waited" -ge 3000 ]; then
      note "$name.$k: FAILED: no answer to seq 4242 in 300 s after the publisher ended"
      outcome=no_answer; break
    fi
  done
  t1=$(date +%s.%N)
  local rc=0
  if [ "$outcome" = crashed ]; then
    wait "$bridge" || rc=$?
    note "$name.$k: FAILED: the bridge died (exit status $rc) before answering seq 4242"
    kill -TERM "$sim" 2>/dev/null || true
  fi
  wait "$sim" || note "$name.$k: vfslam-robot-sim exit $?: $(tail -3 "$d/sim.err")"
  [ "$drop" = nft ] && nft_off "$d/nft.counters"
  if [ "$outcome" != crashed ]; then
    # CPU and peak memory of the bridge before it exits (it is idle now)
    cat "/proc/$bridge/stat" >"$d/bridge.stat"
    grep -E '^(VmHWM|VmRSS)' "/proc/$bridge/status" >"$d/bridge.mem"
    kill -TERM "$bridge"
    wait "$bridge" || rc=$?
    [ "$rc" = 0 ] || note "$name.$k: FAILED: bridge exit $rc after SIGTERM: $(tail -3 "$d/bridge.err")"
  fi
  if ! wait_for "$d/listener.jsonl" '"code_name":"STOPPING"' 10; then
    note "$name.$k: the listener did not get STOPPING; the last status is used"
  fi
  kill -TERM "$listener" 2>/dev/null || true
  wait "$listener" 2>/dev/null || true
  echo "{\"wall_s\":$(awk -v a="$t1" -v b="$t0" 'BEGIN { printf "%.6f", a - b }'),\"retries\":$retries,\"outcome\":\"$outcome\",\"bridge_rc\":$rc,\"clk_tck\":$(getconf CLK_TCK),\"load_end\":\"$(cut -d' ' -f1-3 /proc/loadavg)\"}" >"$d/run.json"
  python3 "$HELPER" run "$d" >"$d/result.json" || die "$name.$k: the statistics failed"
  python3 "$HELPER" line "$d/result.json" >&2
  rm -f "$d/bridge.log.gz"
}

if [ "${1:-}" = --in-netns ]; then
  runs=$2 cases=$3
  ip link set lo up
  ip route add 224.0.0.0/4 dev lo
  trap cleanup EXIT
  IFS=, read -r -a list <<<"$cases"
  for k in $(seq 1 "$runs"); do
    for c in "${list[@]}"; do
      note "round $k of $runs: $c"
      one_run "$c" "$k"
    done
  done
  exit 0
fi

trap 'die "line $LINENO failed: $BASH_COMMAND"' ERR
for c in ${cases//,/ }; do
  [[ ",$all_cases," == *",$c,"* ]] || die "unknown case '$c' (known: $all_cases)"
done
command -v nft >/dev/null || [[ $cases != *nft* ]] || die "the nft cases need nftables (apt-get install nftables)"
unshare -n true 2>/dev/null || die "unshare -n is not permitted here (needs root or user namespaces)"
rm -rf "$work"
mkdir -p "$work" bench/results

run() {
  local log=$1; shift
  if ! "$@" >"$log" 2>&1; then
    tail -n 30 "$log" >&2
    die "step failed: $* (full log: $log)"
  fi
}
note "building (Release) into $build/"
# shellcheck disable=SC2086  # VFSLAM_CMAKE_ARGS is a list of options
run "$work/configure.log" cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release ${VFSLAM_CMAKE_ARGS:-}
run "$work/build.log" cmake --build "$build" -j2 --target vfslam-lcm-bridge vfslam-robot-sim \
  vfslam-listener vfslam-sim vfslam-solve

run "$work/sim.log" "$BIN/vfslam-sim" --keyframes 10000 --seed 1 -o "$work/city.g2o"
awk -v n="$PREFIX_EDGES" '$1 == "EDGE_SE2" && k++ < n' "$work/city.g2o" >"$work/city$PREFIX_EDGES.g2o"
"$BIN/vfslam-solve" "$work/city.g2o" --stats >"$work/city.batch.json"
"$BIN/vfslam-solve" "$work/city$PREFIX_EDGES.g2o" --stats >"$work/city$PREFIX_EDGES.batch.json"

started=$(date -u +%Y-%m-%dT%H:%M:%SZ)
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
note "runs in a private network namespace: $runs round(s) of $cases"
unshare -n bash "$0" --in-netns "$runs" "$cases"
load_after=$(cut -d' ' -f1-3 /proc/loadavg)

commit=$(git rev-parse --short HEAD)
git diff --quiet HEAD -- bridge examples src include lcm_types bench 2>/dev/null || commit="$commit (working tree modified)"
machine="$(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //'), kernel $(uname -r), $(free -g | awk '/Mem:/{print $2}') GiB"
python3 "$HELPER" report "$work" "$out" \
  --command "bench/bridge.sh --runs $runs${cases:+ --cases $cases}" --commit "$commit" \
  --machine "$machine" --started "$started" --load "$load_before / $load_after"
cat "$out"
