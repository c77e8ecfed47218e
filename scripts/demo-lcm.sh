#!/usr/bin/env bash
# The LCM pipeline demo: a simulated city (vfslam-sim) published edge by edge by the robot
# simulator, kept and solved by vfslam-lcm-bridge under its loop-closure policy, followed by the
# listener; then one solve request, and a summary: what went over the bus, what the bridge did,
# and its final chi2 against a batch vfslam-solve of the same file.
#
# Networking: everything runs in a private network namespace (unshare -n; lo up, multicast routed
# on lo), so no LCM traffic leaves the machine.  Bounded: the whole run is under `timeout`
# (VFSLAM_DEMO_LCM_TIMEOUT, default 300 s) and stops by itself.
#   env: VFSLAM_BUILD_DIR (build), VFSLAM_DEMO_DIR (build/demo), VFSLAM_DEMO_LCM_KEYFRAMES (3000),
#        VFSLAM_DEMO_LCM_RATE (messages per second, 1000)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${VFSLAM_BUILD_DIR:-build}
bin=$build/bin

if [ "${VFSLAM_IN_NETNS:-}" != 1 ]; then
  if [ ! -x "$bin/vfslam-lcm-bridge" ]; then
    scripts/install-deps.sh
    cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
    cmake --build "$build" -j"$(nproc 2>/dev/null || echo 2)" >/dev/null
  fi
  if ! unshare -n true 2>/dev/null; then
    echo "demo-lcm: unshare -n is not permitted here (needs root or user namespaces);" \
         "the LCM demo runs only in a private network namespace, so it is skipped"
    exit 0
  fi
  VFSLAM_IN_NETNS=1 exec timeout --kill-after=10 "${VFSLAM_DEMO_LCM_TIMEOUT:-300}" \
    unshare -n bash "$0" "$@"
fi

ip link set lo up
ip route add 224.0.0.0/4 dev lo
export LCM_DEFAULT_URL="udpm://239.255.76.67:7667?ttl=0"

out=${VFSLAM_DEMO_DIR:-$build/demo}/lcm
keyframes=${VFSLAM_DEMO_LCM_KEYFRAMES:-3000}
rate=${VFSLAM_DEMO_LCM_RATE:-1000}
rm -rf "$out"
mkdir -p "$out"
pids=()
trap 'for p in "${pids[@]:-}"; do [ -n "$p" ] && kill -TERM "$p" 2>/dev/null || true; done' EXIT

wait_for() { # file, regex, seconds
  local n=0
  until grep -Eq "$2" "$1" 2>/dev/null; do
    sleep 0.05
    n=$((n + 1))
    [ "$n" -lt $(($3 * 20)) ] || { echo "demo-lcm: timed out waiting for /$2/ in $1" >&2; exit 1; }
  done
}

echo "== a simulated city of $keyframes keyframes, GPS every 50 (vfslam-sim)"
"$bin/vfslam-sim" --keyframes "$keyframes" --seed 2026 --gps-every 50 -o "$out/city.g2o" \
  --truth "$out/city.truth"
"$bin/vfslam-solve" "$out/city.g2o" -o "$out/batch.g2o" --stats > "$out/batch.json"

echo "== bridge, listener and robot simulator in a private network namespace"
"$bin/vfslam-listener" > "$out/listener.txt" &
pids+=($!)
"$bin/vfslam-listener" --json --poses-seq 1 --poses-out "$out/bridge.g2o" \
  --until-status STOPPING --timeout 280 > "$out/listener.jsonl" &
json_listener=$!
pids+=("$json_listener")
"$bin/vfslam-lcm-bridge" --policy loop-closure --log "$out/bridge.log" \
  --max-nodes $((keyframes + 10)) --max-edges $((3 * keyframes)) 2> "$out/bridge.err" &
bridge=$!
pids+=("$bridge")
wait_for "$out/listener.jsonl" '"type":"status"' 30
"$bin/vfslam-robot-sim" --g2o "$out/city.g2o" --rate "$rate" --final-solve 1 | tee "$out/sim.json"
wait_for "$out/listener.jsonl" '"type":"pose_array".*"seq":1,' 120
kill -INT "$bridge"
wait "$bridge"
wait "$json_listener"

echo "== what the listener printed (first and last lines)"
head -3 "$out/listener.txt"
echo "   ..."
tail -3 "$out/listener.txt"

echo "== summary"
python3 - "$out" <<'PY'
import json, math, os, sys
out = sys.argv[1]
lines = [json.loads(l) for l in open(os.path.join(out, "listener.jsonl"))]
poses = [l for l in lines if l["type"] == "pose_array"]
stop = [l for l in lines if l["type"] == "status" and l["code_name"] == "STOPPING"][-1]
final = [p for p in poses if p["seq"] == 1][-1]
policy = [p for p in poses if p["seq"] == 0]
sim = json.loads(open(os.path.join(out, "sim.json")).read())
batch = json.load(open(os.path.join(out, "batch.json")))
def vertices(name):
    d = {}
    for l in open(os.path.join(out, name)):
        f = l.split()
        if f and f[0] == "VERTEX_SE2":
            d[int(f[1])] = [float(v) for v in f[2:5]]
    return d
a, b = vertices("bridge.g2o"), vertices("batch.g2o")
gap = max(max(abs(a[k][0] - b[k][0]), abs(a[k][1] - b[k][1]),
              abs(math.atan2(math.sin(a[k][2] - b[k][2]), math.cos(a[k][2] - b[k][2]))))
          for k in b)
ms = sorted(p["solve_ms"] for p in policy) or [0.0]
print("  published       %d messages (%d edges, %d GPS) in %.2f s" %
      (sim["published"], sim["edges"], sim["gps"], sim["seconds"]))
print("  bridge          %d edges accepted, %d rejected, %d malformed, %d GPS accepted, %d pending" %
      (stop["edges_accepted"], stop["edges_rejected"], stop["messages_malformed"],
       stop["gps_accepted"], stop["edges_pending"] + stop["gps_pending"]))
print("  policy solves   %d (loop closures), median %.1f ms, max %.1f ms" %
      (len(policy), ms[len(ms) // 2], ms[-1]))
print("  event log       %d inputs, %d bytes" %
      (stop["inputs"], os.path.getsize(os.path.join(out, "bridge.log"))))
print("  final chi2      bridge %.10g   batch vfslam-solve %.10g   (%d poses, max difference %.2g)" %
      (final["chi2"], batch["chi2"], final["num_poses"], gap))
PY
echo "== files in $out"
