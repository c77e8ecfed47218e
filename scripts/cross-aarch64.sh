#!/usr/bin/env bash
# Build vfslam and its tests for aarch64 with Debian's cross toolchain and multiarch packages,
# run the test suite under qemu-aarch64 (Debian's qemu-user), then solve the public data sets on
# both architectures and report what differs numerically.
#
#   scripts/cross-aarch64.sh                 everything (installs packages when missing: root)
#   CROSS_SKIP_TESTS=1 scripts/cross-aarch64.sh    only build and compare
#   CROSS_SKIP_COMPARE=1 scripts/cross-aarch64.sh  only build and test
#   CTEST_ARGS="-R hostile" scripts/cross-aarch64.sh
#
# LCM and GeographicLib are left out of the aarch64 build: on Debian 12 liblcm-dev:arm64 and
# libgeographiclib-dev:arm64 are not co-installable with the amd64 dev packages the native build
# needs (apt would remove those), and the data sets carry no GPS.  The comparison's native build
# uses the same options, so both run the same code.
#
# Exit status: 0 built, tests passed and every difference within tolerance; 1 otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."

build=${CROSS_BUILD_DIR:-build-aarch64}
native=${CROSS_NATIVE_DIR:-build-x86_64-cmp}
datasets=${VFSLAM_DATASETS:-$(cd .. && pwd)/shared/datasets}
jobs=$(nproc 2>/dev/null || echo 2)
triple=aarch64-linux-gnu
export QEMU_LD_PREFIX=/usr/$triple
options=(-DCMAKE_BUILD_TYPE=Release -DVFSLAM_WITH_LCM=OFF -DVFSLAM_WITH_GEOGRAPHICLIB=OFF)

# --- packages -----------------------------------------------------------------------------------
packages=(gcc-$triple g++-$triple qemu-user libsuitesparse-dev:arm64 libcmocka-dev:arm64)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" -eq 0 ]; then sudo=""; else sudo="sudo"; fi
  echo "cross-aarch64: installing ${missing[*]}" >&2
  dpkg --print-foreign-architectures | grep -qx arm64 || $sudo dpkg --add-architecture arm64
  export DEBIAN_FRONTEND=noninteractive
  if ! $sudo apt-get update -qq >/tmp/vfslam-cross-apt.log 2>&1 ||
     ! $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >>/tmp/vfslam-cross-apt.log 2>&1; then
    echo "cross-aarch64: apt-get failed; its output:" >&2
    cat /tmp/vfslam-cross-apt.log >&2
    exit 1
  fi
fi

# --- build and test ---------------------------------------------------------------------------------
cmake -S . -B "$build" -DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-aarch64.cmake "${options[@]}" >/dev/null
cmake --build "$build" -j"$jobs" >/dev/null
if [ "${CROSS_SKIP_COMPARE:-0}" != 1 ]; then
  # the native side of the comparison, from the same tree as the aarch64 build, built now
  cmake -S . -B "$native" "${options[@]}" >/dev/null
  cmake --build "$native" -j"$jobs" --target vfslam-solve >/dev/null
fi
# Tests that run the tools themselves (test_tools, test_formats: popen of $VFSLAM_BIN_DIR/...) exec
# aarch64 binaries from an emulated process; without a binfmt_misc handler (a host-wide setting
# this script leaves alone) the kernel refuses them.  So each tool in bin/ becomes a small script
# that runs the real binary, bin/.NAME.aarch64, under qemu-aarch64.
for f in "$build"/bin/*; do
  [ -f "$f" ] || continue
  name=$(basename "$f")
  if file -b "$f" | grep -q "ARM aarch64"; then
    mv -f "$f" "$build/bin/.$name.aarch64"
    printf '#!/bin/sh\nexec qemu-aarch64 -L %s "$(dirname "$0")/.%s.aarch64" "$@"\n' "$QEMU_LD_PREFIX" "$name" >"$f"
    chmod +x "$f"
  fi
done
solve_bin=$build/bin/.vfslam-solve.aarch64
echo "cross-aarch64: $(file -b "$solve_bin" | cut -d, -f1-2)"
status=0
if [ "${CROSS_SKIP_TESTS:-0}" != 1 ]; then
  # ctest runs every test through CMAKE_CROSSCOMPILING_EMULATOR (qemu-aarch64 -L $QEMU_LD_PREFIX).
  # package_install builds a consumer project with a nested cmake and runs it directly: not
  # under an emulator, so it is left out here.
  (cd "$build" && ctest --output-on-failure -j"$jobs" -E "${CTEST_EXCLUDE:-^package_install\$}" \
     ${CTEST_ARGS:-}) || status=1
fi
[ "${CROSS_SKIP_COMPARE:-0}" = 1 ] && exit $status

# --- numerical comparison -------------------------------------------------------------------------
work=$build/compare
mkdir -p "$work"
found=0
for ds in intel MIT manhattan city10000; do
  f=$datasets/$ds.g2o
  [ -f "$f" ] || { echo "cross-aarch64: $f missing: skipped"; continue; }
  found=1
  for m in seed decoupled full; do
    for lin in cholesky qr; do
      [ "$m" = seed ] && [ "$lin" = qr ] && continue # the seed method always uses QR
      tag=$ds-$m-$lin
      "$native/bin/vfslam-solve" "$f" --method "$m" --linear "$lin" --stats -o "$work/$tag.x86_64.g2o" \
        >"$work/$tag.x86_64.json" 2>"$work/$tag.x86_64.err" || true
      qemu-aarch64 "$solve_bin" "$f" --method "$m" --linear "$lin" --stats \
        -o "$work/$tag.aarch64.g2o" >"$work/$tag.aarch64.json" 2>"$work/$tag.aarch64.err" || true
    done
  done
done
[ $found = 1 ] || { echo "cross-aarch64: no data set under $datasets"; exit $status; }
python3 - "$work" <<'EOF' || status=1
import json, math, os, sys
work = sys.argv[1]
tags = sorted({f.rsplit(".", 2)[0] for f in os.listdir(work) if f.endswith(".json")})
def poses(path):
    out = {}
    if not os.path.exists(path):
        return out
    for line in open(path):
        t = line.split()
        if t and t[0] == "VERTEX_SE2":
            out[int(t[1])] = tuple(float(v) for v in t[2:5])
    return out
def load(path):
    try:
        return json.loads(open(path).read().strip().splitlines()[-1])
    except Exception:
        return None
bad = 0
print("%-30s %22s %22s %10s %10s %10s %s" % ("data set / method / linear", "chi2 x86_64", "chi2 aarch64",
                                             "rel diff", "max |dp| m", "max |dth|", "bits"))
for tag in tags:
    a, b = load(os.path.join(work, tag + ".x86_64.json")), load(os.path.join(work, tag + ".aarch64.json"))
    if a is None or b is None:
        print("%-30s failed on %s" % (tag, "x86_64" if a is None else "aarch64"))
        bad += 1
        continue
    pa, pb = poses(os.path.join(work, tag + ".x86_64.g2o")), poses(os.path.join(work, tag + ".aarch64.g2o"))
    dp = dth = 0.0
    same = pa == pb
    for k, (x, y, th) in pa.items():
        if k not in pb:
            dp = math.inf
            continue
        u, v, ph = pb[k]
        dp = max(dp, math.hypot(x - u, y - v))
        dth = max(dth, abs(math.remainder(th - ph, 2 * math.pi)))
    ca, cb = a["chi2"], b["chi2"]
    rel = abs(ca - cb) / max(abs(ca), 1e-300)
    print("%-30s %22.17g %22.17g %10.2e %10.2e %10.2e %s" % (tag, ca, cb, rel, dp, dth,
                                                            "identical" if same else "differ"))
    # a difference in the last bits is expected (FMA contraction, libm), amplified by how well the
    # linear systems are conditioned; a different optimum is not.  Poses: 1e-5 m, because on one
    # machine the decoupled estimate of manhattan already moves by 2.1e-6 m between the Cholesky
    # and QR backends (the same solution to within the backends' accuracy).
    if not (rel < 1e-6 and dp < 1e-5 and dth < 1e-6):
        bad += 1
print("%d of %d comparisons outside the tolerance (chi2 1e-6 relative, poses 1e-5 m, 1e-6 rad)" % (bad, len(tags)))
sys.exit(1 if bad else 0)
EOF
exit $status
