#!/usr/bin/env bash
# Install the Debian packages vfslam builds with, if any is missing.  Idempotent and quiet;
# fails loudly.  Needs root (or sudo) only when something is missing.
set -euo pipefail

packages=(
  build-essential cmake pkg-config      # toolchain
  libsuitesparse-dev                    # CXSparse: cs.h, -lcxsparse (the core's only dependency)
  libcmocka-dev                         # tests
  libgeographiclib-dev                  # GPS latitude/longitude conversion (optional)
  liblcm-dev liblcm-bin libglib2.0-dev  # LCM bridge (optional); lcm.pc wants glib's dev files
  iproute2 util-linux                   # ip, unshare: the demo's private network namespace
  clang                                 # the second compiler CI builds with
  doxygen                               # the API reference (tests/package: no warnings allowed)
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" -eq 0 ]; then sudo=""; else sudo="sudo"; fi
echo "install-deps: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
if ! $sudo apt-get update -qq >/tmp/vfslam-apt.log 2>&1 ||
   ! $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >>/tmp/vfslam-apt.log 2>&1; then
  echo "install-deps: apt-get failed; its output:" >&2
  cat /tmp/vfslam-apt.log >&2
  exit 1
fi
