#!/usr/bin/env bash
# package_install (tests/package.cmake): install this build tree into a temporary prefix and use
# it the way robot software would.
#
#   run.sh BUILD_DIR WORK_DIR SOURCE_DIR
#
# 1. `cmake --install BUILD_DIR --prefix WORK_DIR/prefix`; every file of the layout is there
#    (headers, libvfslam.a, libvfslam.so with its soname link libvfslam.so.0.1 (0.x: MAJOR.MINOR),
#    libvfslam_sim.a, the CMake
#    package, vfslam.pc, the tools, the LCM message definitions).
# 2. The consumer project (tests/package/consumer, C only) configured with
#    CMAKE_PREFIX_PATH=prefix: find_package(vfslam CONFIG) must come from the prefix; it builds
#    consumer_static (vfslam::vfslam) and consumer_shared (vfslam::shared), and both solve the
#    3-node loop exactly; consumer_shared loads libvfslam.so from the prefix.
# 3. The same consumer.c compiled with `pkg-config --cflags --libs vfslam` (shared, with an
#    rpath) and with `pkg-config --static --libs vfslam` against libvfslam.a (Libs.private must
#    name every dependency); both run.
# 4. The installed vfslam-sim and vfslam-solve (--svg, --tum) run.
# Environment (set by ctest): VFSLAM_PKG_CC, VFSLAM_PKG_CXX, VFSLAM_PKG_CFLAGS and
# VFSLAM_PKG_LDFLAGS (the build's compile and link flags, sanitizers included, which the consumer
# must share), VFSLAM_PKG_{LIBDIR,INCLUDEDIR,BINDIR,DATADIR}, VFSLAM_PKG_VERSION,
# VFSLAM_PKG_WITH_LCM.
set -euo pipefail

build=$1
work=$2
src=$3
cc=${VFSLAM_PKG_CC:-cc}
cxx=${VFSLAM_PKG_CXX:-}
cflags_build=${VFSLAM_PKG_CFLAGS:-}
ldflags_build=${VFSLAM_PKG_LDFLAGS:-}
libdir=${VFSLAM_PKG_LIBDIR:-lib}
incdir=${VFSLAM_PKG_INCLUDEDIR:-include}
bindir=${VFSLAM_PKG_BINDIR:-bin}
datadir=${VFSLAM_PKG_DATADIR:-share}
version=${VFSLAM_PKG_VERSION:?}
# the soname's version: MAJOR.MINOR while the major is 0 (cmake/install.cmake), else MAJOR
major=${version%%.*}
if [ "$major" = 0 ]; then soversion=$(cut -d. -f1,2 <<<"$version"); else soversion=$major; fi

rm -rf "$work"
mkdir -p "$work"
prefix=$work/prefix
log=$work/log.txt
: >"$log"

fail() {
  echo "package_install: FAIL: $*" >&2
  echo "--- last lines of $log:" >&2
  tail -n 40 "$log" >&2
  exit 1
}
step() { echo "== $*"; echo "== $*" >>"$log"; }
run() { "$@" >>"$log" 2>&1 || fail "$* (exit $?)"; }

# --- 1. install -------------------------------------------------------------------------------
step "cmake --install $build --prefix $prefix"
run cmake --install "$build" --prefix "$prefix"
for f in "$incdir/vfslam/vfslam.h" "$incdir/vfslam/io.h" "$incdir/vfslam/sim.h" \
         "$libdir/libvfslam.a" "$libdir/libvfslam.so" "$libdir/libvfslam.so.$soversion" \
         "$libdir/libvfslam.so.$version" "$libdir/libvfslam_sim.a" \
         "$libdir/cmake/vfslam/vfslamConfig.cmake" "$libdir/cmake/vfslam/vfslamConfigVersion.cmake" \
         "$libdir/cmake/vfslam/vfslamTargets.cmake" "$libdir/pkgconfig/vfslam.pc" \
         "$bindir/vfslam-solve" "$bindir/vfslam-sim"; do
  [ -e "$prefix/$f" ] || fail "not installed: $f"
done
[ "$(readlink "$prefix/$libdir/libvfslam.so")" = "libvfslam.so.$soversion" ] || fail "libvfslam.so -> $(readlink "$prefix/$libdir/libvfslam.so")"
[ -d "$src/lcm_types" ] || fail "no lcm_types/ in the source tree $src"
for f in "$src"/lcm_types/*.lcm; do
  cmp -s "$f" "$prefix/$datadir/vfslam/lcm_types/$(basename "$f")" ||
    fail "LCM type not installed: $datadir/vfslam/lcm_types/$(basename "$f")"
done
if [ "${VFSLAM_PKG_WITH_LCM:-0}" = 1 ]; then
  [ -x "$prefix/$bindir/vfslam-lcm-bridge" ] || fail "not installed: $bindir/vfslam-lcm-bridge"
fi
# nothing of the build or source tree may leak into the installed package (the prefix itself may
# sit inside the build tree)
if grep -l -r -F -e "$build/lib" -e "$build/CMakeFiles" -e "$src/include" -e "$src/src" \
     "$prefix/$libdir/cmake" "$prefix/$libdir/pkgconfig" >>"$log" 2>&1; then
  fail "the installed package names the build or source tree"
fi
# the shared library exports the API and records its own dependencies
grep -q ' T vfslam_solve$' <<<"$(nm -D --defined-only "$prefix/$libdir/libvfslam.so")" ||
  fail "libvfslam.so does not export vfslam_solve"
grep -q 'NEEDED.*libcxsparse' <<<"$(readelf -d "$prefix/$libdir/libvfslam.so")" ||
  fail "libvfslam.so does not record libcxsparse"
echo "layout ok: $(cd "$prefix" && find . -type f | wc -l) files"

# the consumer's compilers and flags are the build's (a sanitizer build needs its runtime)
cmake_args=(-DCMAKE_C_COMPILER="$cc" -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF
            -DCMAKE_PREFIX_PATH="$prefix")
cmake_args+=(-DCMAKE_C_FLAGS="$cflags_build" -DCMAKE_EXE_LINKER_FLAGS="$ldflags_build")
sanitized=0
grep -q -- '-fsanitize=' <<<"$cflags_build $ldflags_build" && sanitized=1
# a sanitized libvfslam.so cannot be loaded by a program whose runtime comes from another
# compiler (clang C with gcc C++): there only the static consumers run, and the test says so
run_shared=1
if [ "$sanitized" = 1 ] && [ -n "$cxx" ] && ! grep -qi clang <<<"$("$cxx" --version 2>/dev/null)" &&
   grep -qi clang <<<"$("$cc" --version 2>/dev/null)"; then
  run_shared=0
fi

check_run() { # NAME BINARY
  "$2" >"$work/$1.out" 2>&1 || { cat "$work/$1.out" >>"$log"; fail "$1: exit $?"; }
  grep -q '^consumer: ok$' "$work/$1.out" || fail "$1: no ok line"
  cat "$work/$1.out" >>"$log"
  echo "$1: $(tail -n 2 "$work/$1.out" | head -n 1)"
}

# --- 2. find_package(vfslam CONFIG) -------------------------------------------------------------
step "find_package(vfslam CONFIG)"
run cmake -S "$src/tests/package/consumer" -B "$work/cmake-build" "${cmake_args[@]}"
found=$(sed -n 's/^vfslam_DIR:PATH=//p' "$work/cmake-build/CMakeCache.txt")
[ "$found" = "$prefix/$libdir/cmake/vfslam" ] || fail "find_package found $found, not the prefix"
run cmake --build "$work/cmake-build"
check_run cmake_static "$work/cmake-build/consumer_static"
if grep -q 'NEEDED.*libvfslam' <<<"$(readelf -d "$work/cmake-build/consumer_static")"; then
  fail "consumer_static links libvfslam.so"
fi
grep -q "NEEDED.*libvfslam.so.$soversion\]" <<<"$(readelf -d "$work/cmake-build/consumer_shared")" ||
  fail "consumer_shared does not link libvfslam.so.$soversion"
if [ "$run_shared" = 1 ]; then
  grep -q "libvfslam.so.$soversion => $prefix/$libdir/" <<<"$(ldd "$work/cmake-build/consumer_shared")" ||
    fail "consumer_shared does not load libvfslam.so from the prefix: $(ldd "$work/cmake-build/consumer_shared" | grep vfslam)"
  check_run cmake_shared "$work/cmake-build/consumer_shared"
fi

# --- 3. pkg-config ---------------------------------------------------------------------------------
step "pkg-config vfslam"
command -v pkg-config >/dev/null || fail "pkg-config not installed"
export PKG_CONFIG_PATH="$prefix/$libdir/pkgconfig"
[ "$(pkg-config --modversion vfslam)" = "$version" ] || fail "pkg-config --modversion: $(pkg-config --modversion vfslam)"
[ "$(pkg-config --variable=prefix vfslam)" = "$prefix" ] || fail "pkg-config prefix: $(pkg-config --variable=prefix vfslam)"
cflags=$(pkg-config --cflags vfslam)
libs=$(pkg-config --libs vfslam)
slibs=$(pkg-config --static --libs vfslam)
echo "cflags: $cflags" >>"$log"; echo "libs: $libs" >>"$log"; echo "static libs: $slibs" >>"$log"
cflags_arr=() libs_arr=() slibs_arr=() flags_arr=()
read -r -a cflags_arr <<<"$cflags"
read -r -a libs_arr <<<"$libs"
read -r -a slibs_arr <<<"${slibs/-lvfslam/-l:libvfslam.a}"
read -r -a flags_arr <<<"$cflags_build"
read -r -a ldflags_arr <<<"$ldflags_build"
warn=(-std=c99 -Wall -Wextra -Wpedantic -Werror)
run "$cc" "${flags_arr[@]}" "${warn[@]}" "${cflags_arr[@]}" "$src/tests/package/consumer/consumer.c" \
    -o "$work/pc_shared" "${ldflags_arr[@]}" "${libs_arr[@]}" -lm -Wl,-rpath,"$prefix/$libdir"
run "$cc" "${flags_arr[@]}" "${warn[@]}" "${cflags_arr[@]}" "$src/tests/package/consumer/consumer.c" \
    -o "$work/pc_static" "${ldflags_arr[@]}" "${slibs_arr[@]}"
if grep -q 'NEEDED.*libvfslam' <<<"$(readelf -d "$work/pc_static")"; then
  fail "pc_static links libvfslam.so"
fi
check_run pkgconfig_static "$work/pc_static"
if [ "$run_shared" = 1 ]; then
  check_run pkgconfig_shared "$work/pc_shared"
fi

# --- 4. the installed tools -----------------------------------------------------------------------
step "installed tools"
run "$prefix/$bindir/vfslam-sim" --keyframes 300 --seed 7 -o "$work/city.g2o" --truth "$work/city.truth"
run "$prefix/$bindir/vfslam-solve" "$work/city.g2o" --stats --svg "$work/city.svg" --tum "$work/city.tum"
grep -q '</svg>' "$work/city.svg" || fail "vfslam-solve --svg wrote no SVG"
[ "$(grep -c . "$work/city.tum")" -eq 300 ] || fail "vfslam-solve --tum: $(grep -c . "$work/city.tum") lines, not 300"
[ "$run_shared" = 1 ] || echo "(sanitizer build with mixed compilers: the shared consumers were built, not run)"
echo "package_install: ok"
