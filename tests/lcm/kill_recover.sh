#!/usr/bin/env bash
# kill -9 and --recover over udpm:// in a private network namespace.
#   run A: bridge, robot sim publishes a city at a fixed rate, final solve request; SIGTERM.
#   run B: the same, but the bridge is SIGKILLed mid-stream; the sim goes on publishing into the
#          void; the bridge restarts with --recover and reports in its RECOVERED status how many
#          inputs it holds (N); the sim resumes with --skip N; final solve request; SIGINT.
# Asserts: A and B end with the same poses bit for bit (the answer to the final request and the
# last policy solve before it), the same counters; both stop with exit 0 on SIGTERM / SIGINT;
# A equals a batch vfslam-solve of the same file.
#   usage: kill_recover.sh BIN_DIR WORK_DIR
. "$(dirname "$0")/common.sh"
netns_enter "$@"
fresh_workdir
cd "$WORK"

"$BIN/vfslam-sim" --keyframes 2000 --seed 99 -o city.g2o >/dev/null
"$BIN/vfslam-solve" city.g2o -o batch.g2o >/dev/null
total=$(grep -c '^EDGE_SE2' city.g2o)
rate=2000
bridge_flags=(--policy every-n --every-n 25 --max-nodes 4000 --max-edges 8000)

start_listener() { # $1: output prefix
  "$BIN/vfslam-listener" --json --poses-seq 4242 --poses-out "$1.g2o" --until-status STOPPING \
    --timeout 300 > "$1.jsonl" &
  LISTENER=$!; PIDS+=("$LISTENER")
}

# --- run A: uninterrupted --------------------------------------------------------------------
start_listener a
"$BIN/vfslam-lcm-bridge" "${bridge_flags[@]}" --log a.log 2> a.err &
BRIDGE=$!; PIDS+=("$BRIDGE")
wait_for_line a.jsonl '"type":"status"' 30
"$BIN/vfslam-robot-sim" --g2o city.g2o --rate "$rate" --final-solve 4242 > a.sim.json
wait_for_line a.jsonl '"seq":4242,' 120
kill -TERM "$BRIDGE"
rc=0; wait "$BRIDGE" || rc=$?
[ "$rc" -eq 0 ] || { echo "FAIL: run A: bridge exit $rc after SIGTERM"; cat a.err; exit 1; }
wait "$LISTENER"

# --- run B: SIGKILL mid-stream, --recover, resume ----------------------------------------------
start_listener b
"$BIN/vfslam-lcm-bridge" "${bridge_flags[@]}" --log b.log 2> b1.err &
BRIDGE=$!; PIDS+=("$BRIDGE")
wait_for_line b.jsonl '"type":"status"' 30
"$BIN/vfslam-robot-sim" --g2o city.g2o --rate "$rate" --final-solve 4242 > b.sim1.json &
SIM=$!; PIDS+=("$SIM")
sleep 0.4
kill -KILL "$BRIDGE"
rc=0; wait "$BRIDGE" || rc=$?
[ "$rc" -eq 137 ] || { echo "FAIL: expected the bridge killed by SIGKILL (137), got $rc"; exit 1; }
wait "$SIM"
log_bytes=$(stat -c %s b.log)

"$BIN/vfslam-lcm-bridge" "${bridge_flags[@]}" --log b.log --recover 2> b2.err &
BRIDGE=$!; PIDS+=("$BRIDGE")
wait_for_line b.jsonl '"code_name":"RECOVERED"' 60
held=$(json_field b.jsonl '"code_name":"RECOVERED"' inputs)
echo "killed after $held of $total inputs (log $log_bytes bytes): $(json_field b.jsonl RECOVERED message)"
[ "$held" -gt 0 ] && [ "$held" -lt $((total - 200)) ] ||
  { echo "FAIL: the kill did not land mid-stream (inputs=$held of $total)"; exit 1; }
"$BIN/vfslam-robot-sim" --g2o city.g2o --rate "$rate" --skip "$held" --final-solve 4242 > b.sim2.json
wait_for_line b.jsonl '"type":"pose_array".*"seq":4242,' 120
kill -INT "$BRIDGE"
rc=0; wait "$BRIDGE" || rc=$?
[ "$rc" -eq 0 ] || { echo "FAIL: run B: bridge exit $rc after SIGINT"; cat b2.err; exit 1; }
wait "$LISTENER"

# --- the same end ----------------------------------------------------------------------------
cmp a.g2o b.g2o || { echo "FAIL: final poses differ between the runs"; exit 1; }
da=$(json_field a.jsonl '"seq":4242,' digest); db=$(json_field b.jsonl '"seq":4242,' digest)
pa=$(json_field a.jsonl '"seq":0,' digest); pb=$(json_field b.jsonl '"seq":0,' digest)
echo "final digest A=$da B=$db; last policy solve A=$pa B=$pb"
[ "$da" = "$db" ] && [ "$pa" = "$pb" ] || { echo "FAIL: digests differ"; exit 1; }
for f in edges_accepted edges_rejected inputs num_nodes; do
  va=$(json_field a.jsonl STOPPING "$f"); vb=$(json_field b.jsonl STOPPING "$f")
  [ "$va" = "$vb" ] || { echo "FAIL: $f: A=$va B=$vb"; exit 1; }
done
[ "$(json_field a.jsonl STOPPING edges_accepted)" -eq "$total" ] || { echo "FAIL: edges lost"; exit 1; }
compare_poses a.g2o batch.g2o 1e-9 || { echo "FAIL: run A differs from the batch solve"; exit 1; }
echo "PASS: lcm_kill_recover"
