#!/usr/bin/env bash
# End to end over udpm:// in a private network namespace: vfslam-lcm-bridge, vfslam-robot-sim
# publishing a simulated city (with GPS) at a fixed rate, vfslam-listener.  Asserts: every edge
# accepted, nothing malformed, rejected or left pending; the policy solved along the way; the
# answer to the final solve request equals a batch vfslam-solve of the same file (poses to 1e-9,
# chi2 to 1e-9 relative); SIGINT stops the bridge with exit 0 and a STOPPING status.
#   usage: e2e_namespace.sh BIN_DIR WORK_DIR
. "$(dirname "$0")/common.sh"
netns_enter "$@"
fresh_workdir
cd "$WORK"

"$BIN/vfslam-sim" --keyframes 2500 --seed 2026 --gps-every 50 -o city.g2o --truth city.truth >/dev/null
"$BIN/vfslam-solve" city.g2o -o batch.g2o --stats > batch.json
edges=$(grep -c '^EDGE_SE2' city.g2o)
gps=$(grep -c '^GPS_FIX' city.g2o || true)
# geodetic fixes need GeographicLib in the simulator; without it the file has GPS_LOCAL lines
[ "$gps" -gt 0 ] || skip_test "the simulated city has no GPS_FIX line (built without GeographicLib?)"

"$BIN/vfslam-listener" --json --poses-seq 77 --poses-out bridge.g2o --until-status STOPPING \
  --timeout 300 > listen.jsonl &
LISTENER=$!; PIDS+=("$LISTENER")
"$BIN/vfslam-lcm-bridge" --policy loop-closure --log bridge.log --max-nodes 5000 \
  --max-edges 10000 2> bridge.err &
BRIDGE=$!; PIDS+=("$BRIDGE")
wait_for_line listen.jsonl '"type":"status"' 30

"$BIN/vfslam-robot-sim" --g2o city.g2o --rate 4000 --final-solve 77 > sim.json
wait_for_line listen.jsonl '"type":"pose_array".*"seq":77,' 120
kill -INT "$BRIDGE"
rc=0; wait "$BRIDGE" || rc=$?
[ "$rc" -eq 0 ] || { echo "FAIL: bridge exit $rc after SIGINT"; cat bridge.err; exit 1; }
rc=0; wait "$LISTENER" || rc=$?
[ "$rc" -eq 0 ] || { echo "FAIL: listener exit $rc (no STOPPING status?)"; exit 1; }

stop='"code_name":"STOPPING"'
accepted=$(json_field listen.jsonl "$stop" edges_accepted)
rejected=$(json_field listen.jsonl "$stop" edges_rejected)
malformed=$(json_field listen.jsonl "$stop" messages_malformed)
pending=$(json_field listen.jsonl "$stop" edges_pending)
gps_ok=$(json_field listen.jsonl "$stop" gps_accepted)
policy=$(grep -c '"type":"pose_array".*"seq":0,' listen.jsonl || true)
echo "edges=$edges accepted=$accepted rejected=$rejected malformed=$malformed pending=$pending" \
     "gps=$gps gps_accepted=$gps_ok policy_solves=$policy"
[ "$accepted" -eq "$edges" ] || { echo "FAIL: $accepted of $edges edges accepted"; exit 1; }
[ "$rejected" -eq 0 ] && [ "$malformed" -eq 0 ] && [ "$pending" -eq 0 ] || { echo "FAIL: counters"; exit 1; }
[ "$gps_ok" -eq "$gps" ] || { echo "FAIL: $gps_ok of $gps GPS fixes accepted"; exit 1; }
[ "$policy" -gt 0 ] || { echo "FAIL: the loop-closure policy never solved"; exit 1; }
# the delivery counters: every seq taken, none missing or given up, and the kernel's drop count
# readable (it is /proc's, so -1 would mean the bridge cannot see its own sockets)
for f in seqs_missing seqs_given_up legacy_inputs; do
  [ "$(json_field listen.jsonl "$stop" "$f")" -eq 0 ] || { echo "FAIL: $f != 0 at the end"; exit 1; }
done
kdrops=$(json_field listen.jsonl "$stop" kernel_drops)
[ "$kdrops" -ge 0 ] || { echo "FAIL: kernel_drops not measurable ($kdrops)"; exit 1; }
grep -q 'STARTED: .*receive buffer [1-9][0-9]* bytes' bridge.err ||
  { echo "FAIL: STARTED does not name the receive buffer the socket got"; cat bridge.err; exit 1; }
echo "kernel_drops=$kdrops resend_requests=$(json_field listen.jsonl "$stop" resend_requests)"

compare_poses bridge.g2o batch.g2o 1e-9 || { echo "FAIL: bridge poses differ from batch solve"; exit 1; }
chi2_bridge=$(json_field listen.jsonl '"seq":77,' chi2)
chi2_batch=$(python3 -c "import json; print(json.load(open('batch.json'))['chi2'])")
python3 - "$chi2_bridge" "$chi2_batch" <<'PY'
import sys
a, b = float(sys.argv[1]), float(sys.argv[2])
print("chi2 bridge=%.17g batch=%.17g" % (a, b))
sys.exit(0 if abs(a - b) <= 1e-9 * max(1.0, abs(b)) else 1)
PY
echo "PASS: lcm_e2e_namespace"
