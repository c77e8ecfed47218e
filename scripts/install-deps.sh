#!/usr/bin/env bash
# The Debian 12 (bookworm) packages that both README commands need, installed with apt-get when
# any is missing.  Idempotent and quiet; fails loudly with apt-get's own output.  Needs root (or
# sudo) only when something is missing.
#
#   scripts/install-deps.sh          install what is missing
#   scripts/install-deps.sh --list   print the packages, one a line, and install nothing
#
# Everything here is required on a machine that runs the tests: under CI=true a test whose part is
# missing fails instead of being skipped (tests/CMakeLists.txt), so this list is the whole truth.
# apt-get runs with --no-install-recommends, so anything a recommendation would have brought in is
# named here (clang's sanitizer and libFuzzer runtime is one: libclang-rt-dev).
set -euo pipefail

packages=(
  # toolchain (build-essential's gcc-12 brings libgcc-12-dev, whose libtsan is the ThreadSanitizer
  # runtime of tests/threads.cmake: nothing more to install for threads_tsan)
  build-essential cmake pkg-config
  # the core's only dependency: CXSparse (cs.h, -lcxsparse)
  libsuitesparse-dev
  # the test framework
  libcmocka-dev
  # GPS latitude/longitude through GeographicLib
  libgeographiclib-dev
  # the LCM bridge: library, lcm-gen, and glib's dev files that lcm.pc asks for
  liblcm-dev liblcm-bin libglib2.0-dev
  # the bridge's message authentication (HMAC-SHA-256, crypto_auth_hmacsha256)
  libsodium-dev
  # ip, unshare: the LCM tests' and the demo's private network namespace
  iproute2 util-linux
  # the second compiler CI builds with, and its AddressSanitizer/UBSan/libFuzzer runtime (the
  # metapackage follows the default clang's version: libclang-rt-14-dev on bookworm)
  clang libclang-rt-dev
  # the LCM tests' JSON checks, and the Python LCM client test's venv (pip from PyPI over TLS)
  python3 python3-venv ca-certificates
  # the Python package (python/: pip install ./python builds its C extension against Python.h)
  python3-dev
  # the API reference (package_docs: Doxygen with no warning allowed)
  doxygen
  # the firmware build and its test (firmware_qemu: scripts/firmware.sh): the Cortex-M
  # cross compiler, newlib for it, and QEMU's mps2-an386 board
  gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm
)

case "${1:-}" in
  --list) printf '%s\n' "${packages[@]}"; exit 0 ;;
  "") ;;
  *) echo "usage: $0 [--list]" >&2; exit 2 ;;
esac

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" -eq 0 ]; then sudo=""; else sudo="sudo"; fi
echo "install-deps: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
log=$(mktemp /tmp/vfslam-apt.XXXXXX.log)
if ! $sudo apt-get update -qq >"$log" 2>&1 ||
   ! $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >>"$log" 2>&1; then
  echo "install-deps: apt-get failed; its output:" >&2
  cat "$log" >&2
  rm -f "$log"
  exit 1
fi
rm -f "$log"
