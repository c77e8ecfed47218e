#!/usr/bin/env bash
# kill -9 and --recover over udpm:// in a private network namespace.
#   run A: bridge, robot sim publishes a city at a fixed rate, final solve request; SIGTERM.
#   run B: the same, but the bridge is SIGKILLed mid-stream; the sim goes on publishing into the
#          void; the bridge restarts with --recover and reports in its RECOVERED status how many
#          inputs it holds (N); the sim, as the same source, publishes the whole stream again
#          from seq 0; the bridge takes only what it lacks (exactly once: the first N are
#          duplicates); final solve request; SIGINT.
# Asserts: B published the same stream of pose messages as A, digest for digest and in the same
# order (every policy solve, at the same input, and the answer to the final request), apart from
# the one answer --recover may send again (at least once: the last input replayed made a solve
# whose answer may not have gone out before the kill); the listener of A got as many pose
# messages as A's bridge counted solves (none lost on the way); the final poses bit for bit and
# the same counters; both stop with exit 0 on SIGTERM / SIGINT; A equals a batch vfslam-solve of
# the same file.  The solve policy is a pure function of the logged input sequence (every-n
# keyframes here), so replaying the log repeats every solve, warm starts included.
#   usage: kill_recover.sh BIN_DIR WORK_DIR
. "$(dirname "$0")/common.sh"
netns_enter "$@"
fresh_workdir
cd "$WORK"

"$BIN/vfslam-sim" --keyframes 2000 --seed 99 -o city.g2o >/dev/null
"$BIN/vfslam-solve" city.g2o -o batch.g2o >/dev/null
total=$(grep -c '^EDGE_SE2' city.g2o)
rate=2000
# --defer-update-ms 0: an update after every input, so that the two runs, not only a run and its
# replay, make the same solves (deferral follows the backlog, a matter of time; its replay is
# tested in test_lcm_recover)
bridge_flags=(--policy every-n --every-n 25 --max-nodes 4000 --max-edges 8000 --defer-update-ms 0)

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
"$BIN/vfslam-robot-sim" --g2o city.g2o --rate "$rate" --source 77 --linger 0 --final-solve 4242 > b.sim1.json &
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
"$BIN/vfslam-robot-sim" --g2o city.g2o --rate "$rate" --source 77 --final-solve 4242 > b.sim2.json
wait_for_line b.jsonl '"type":"pose_array".*"seq":4242,' 120
kill -INT "$BRIDGE"
rc=0; wait "$BRIDGE" || rc=$?
[ "$rc" -eq 0 ] || { echo "FAIL: run B: bridge exit $rc after SIGINT"; cat b2.err; exit 1; }
wait "$LISTENER"

# --- the same end ----------------------------------------------------------------------------
cmp a.g2o b.g2o || { echo "FAIL: final poses differ between the runs"; exit 1; }
python3 - a.jsonl b.jsonl "$(json_field a.jsonl STOPPING solves)" <<'PY' || exit 1
import json, sys
def stream(path):
    out = []
    for line in open(path):
        m = json.loads(line)
        if m.get("type") == "pose_array":
            out.append((m["seq"], m["num_poses"], m["num_edges"], m["digest"]))
    return out
a, b, solves = stream(sys.argv[1]), stream(sys.argv[2]), int(sys.argv[3])
if len(a) != solves:
    print("FAIL: run A's listener got %d pose messages, its bridge made %d solves" % (len(a), solves))
    sys.exit(1)
again = [k for k in range(1, len(b)) if b[k] == b[k - 1]]
if len(again) > 1:
    print("FAIL: run B sent %d answers twice (only --recover's last one may be)" % len(again))
    sys.exit(1)
b_once = [r for k, r in enumerate(b) if k not in again]
for k in range(max(len(a), len(b_once))):
    ra = a[k] if k < len(a) else None
    rb = b_once[k] if k < len(b_once) else None
    if ra != rb:
        print("FAIL: pose message %d of %d differs: A %s, B %s" % (k + 1, len(a), ra, rb))
        sys.exit(1)
print("published streams equal: %d pose messages (%d policy solves), digest for digest; "
      "sent again after --recover: %d" % (len(a), sum(1 for r in a if r[0] == 0), len(again)))
PY
for f in edges_accepted edges_rejected inputs num_nodes solves; do
  va=$(json_field a.jsonl STOPPING "$f"); vb=$(json_field b.jsonl STOPPING "$f")
  [ "$va" = "$vb" ] || { echo "FAIL: $f: A=$va B=$vb"; exit 1; }
done
[ "$(json_field a.jsonl STOPPING edges_accepted)" -eq "$total" ] || { echo "FAIL: edges lost"; exit 1; }
dups=$(json_field b.jsonl STOPPING duplicates)
[ "$dups" -ge "$held" ] || { echo "FAIL: run B took $held inputs before the kill but dropped only $dups duplicates"; exit 1; }
for f in seqs_missing seqs_given_up; do
  [ "$(json_field b.jsonl STOPPING "$f")" -eq 0 ] || { echo "FAIL: run B ends with $f != 0"; exit 1; }
done
echo "run B: $dups duplicates dropped (the $held inputs taken before the kill, sent again, and heartbeats)"
compare_poses a.g2o batch.g2o 1e-9 || { echo "FAIL: run A differs from the batch solve"; exit 1; }
echo "PASS: lcm_kill_recover"
