#!/usr/bin/env bash
# The main job on a fresh machine: install, build, simulate a city, solve it with every method and
# print a summary (chi2, ATE against the simulator's ground truth, time).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc 2>/dev/null || echo 2)" >/dev/null

out=${VFSLAM_DEMO_DIR:-build/demo}
mkdir -p "$out"
keyframes=${VFSLAM_DEMO_KEYFRAMES:-5000}
echo "== simulating a city of $keyframes keyframes"
build/bin/vfslam-sim --keyframes "$keyframes" --seed 2026 -o "$out/city.g2o" --truth "$out/city.truth"
for method in seed decoupled full; do
  echo "== vfslam-solve --method $method"
  build/bin/vfslam-solve "$out/city.g2o" --method "$method" --stats -o "$out/city.$method.g2o" \
    --truth "$out/city.truth"
done
echo "== poses written to $out/city.{seed,decoupled,full}.g2o"
echo "== a picture of the pose graph before and after the solve: docs/pose-graph.svg"
build/bin/vfslam-sim --keyframes 2000 --seed 2026 --gps-every 20 --false-loops 0.05 -o "$out/picture.g2o" >/dev/null
build/bin/vfslam-solve "$out/picture.g2o" --svg docs/pose-graph.svg --tum "$out/picture.tum" --stats
if [ -x scripts/demo-lcm.sh ] && [ -x build/bin/vfslam-lcm-bridge ]; then
  echo "== the LCM pipeline (private network namespace)"
  scripts/demo-lcm.sh
fi
