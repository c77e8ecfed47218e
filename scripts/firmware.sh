#!/usr/bin/env bash
# Build the core for a Cortex-M4F microcontroller (cmake/toolchain-cortex-m4f.cmake, firmware/)
# and run its test image under QEMU's mps2-an386 (Cortex-M4): the image streams a noise-free
# 64-keyframe graph and checks every pose, refuses a full arena, survives an exhausted heap, and
# measures its error path's stack.  Then report the image's text/data/bss, the error path's stack,
# the instructions the test ran (-icount shift=0: one instruction a nanosecond of virtual time,
# read through SysTick), and that no printf-family code is linked.
#
#   scripts/firmware.sh              install the Debian packages when missing (root), build, run
#   scripts/firmware.sh --test       the same without installing: a missing toolchain or QEMU is
#                                    a skip (exit 77; under CI=true a failure) (ctest: firmware_qemu)
#   FIRMWARE_BUILD_DIR=dir           the build directory (default build-fw; the CXSparse source
#                                    tarball, about 39 MB, is downloaded once into dir/_deps)
#
# Exit status: 0 when the image passed every check, nonzero otherwise (the image's own exit status,
# which QEMU's semihosting passes on, or 1 for a build or check failure).
set -euo pipefail
cd "$(dirname "$0")/.."

mode=${1:-}
case "$mode" in
  "" | --test) ;;
  *) echo "usage: $0 [--test]" >&2; exit 2 ;;
esac
build=${FIRMWARE_BUILD_DIR:-build-fw}
packages=(gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)

# --- packages -----------------------------------------------------------------------------------
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$mode" = --test ]; then
    # shellcheck source=../tests/support/skip.sh
    . tests/support/skip.sh
    skip_test "firmware: ${missing[*]} not installed (scripts/install-deps.sh installs them)"
  fi
  if [ "$(id -u)" -eq 0 ]; then sudo=""; else sudo="sudo"; fi
  echo "firmware: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  log=$(mktemp /tmp/vfslam-firmware-apt.XXXXXX.log)
  if ! $sudo apt-get update -qq >"$log" 2>&1 ||
     ! $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >>"$log" 2>&1; then
    echo "firmware: apt-get failed; its output:" >&2
    cat "$log" >&2
    rm -f "$log"
    exit 1
  fi
  rm -f "$log"
fi

# --- build --------------------------------------------------------------------------------------
mkdir -p "$build"
if ! cmake -S firmware -B "$build" -DCMAKE_TOOLCHAIN_FILE="$PWD/cmake/toolchain-cortex-m4f.cmake" \
     -DCMAKE_BUILD_TYPE=Release -DVFSLAM_PLATFORM=none >"$build/configure.log" 2>&1; then
  echo "firmware: configuring failed:" >&2
  cat "$build/configure.log" >&2
  exit 1
fi
if ! cmake --build "$build" -j2 >"$build/build.log" 2>&1; then
  echo "firmware: the build failed:" >&2
  cat "$build/build.log" >&2
  exit 1
fi
image=$build/vfslam-fw-test.elf

# --- run ----------------------------------------------------------------------------------------
# the image's output comes through semihosting; its exit status is QEMU's
status=0
timeout 150 qemu-system-arm -machine mps2-an386 -nographic -monitor none -serial none \
  -semihosting-config enable=on,target=native -icount shift=0 -kernel "$image" \
  >"$build/run.log" 2>&1 || status=$?
cat "$build/run.log"
[ $status -eq 124 ] && echo "FAIL: the image did not finish within 150 s"

# --- report -------------------------------------------------------------------------------------
echo "--- firmware report (Cortex-M4F, newlib-nano, Release: -O3) ---"
arm-none-eabi-size "$image"
# no printf family anywhere in the image, and none of the error path's objects allocates
printf_syms=$(arm-none-eabi-nm "$image" | awk '{print $NF}' |
  grep -E '^_?(v?s?n?printf|v?fiprintf|_svfprintf_r|_vfprintf_r|_svfiprintf_r|_vfiprintf_r|_printf_i)$' || true)
if [ -n "$printf_syms" ]; then
  echo "FAIL: printf-family code linked into the image: $printf_syms"
  [ "$status" -eq 0 ] && status=1
else
  echo "PASS: no printf-family symbol in the image (arm-none-eabi-nm: no _vfprintf_r, _svfprintf_r, snprintf)"
fi
error_objs=$(find "$build/CMakeFiles/vfslam_core.dir" -name 'error.c.obj' -o -name 'format.c.obj' -o -name 'status.c.obj')
bad=$(for o in $error_objs; do arm-none-eabi-nm -u "$o"; done | awk '{print $NF}' |
  grep -E '^(malloc|calloc|realloc|free|_malloc_r|.*printf.*)$' || true)
if [ -n "$bad" ]; then
  echo "FAIL: the error path (error.c, format.c, status.c) references: $bad"
  [ "$status" -eq 0 ] && status=1
else
  echo "PASS: error.c, format.c and status.c reference no allocator and no printf (arm-none-eabi-nm -u)"
fi
# -fstack-usage: the frames of the error path's chain (vfs_fail -> vfs_vfail -> format_message ->
# vfs_vformat, which inlines the number formatting -> scaled_round), without newlib's leaves
# (log10, floor, fmod, the soft-float helpers), which the painted figure above includes
su_sum=$(cat "$(find "$build" -name error.c.su)" "$(find "$build" -name format.c.su)" |
  awk -F'\t' '$1 ~ /:(vfs_fail|vfs_vfail|format_message|vfs_vformat|scaled_round)$/ {s += $2; printf "  %s %s\n", $1, $2 > "/dev/stderr"} END {print s}' 2>"$build/stack-usage.txt")
sed 's|^  .*/src/|  src/|' "$build/stack-usage.txt"
echo "error path, static frames (-fstack-usage): $su_sum bytes"
grep -E '^(stack|instructions|ticks|heap|graph):' "$build/run.log" || true
exit $status
