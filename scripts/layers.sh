#!/usr/bin/env bash
# The layers of the tree, and the rule that a file includes only from its own folder and from
# layers below it (DESIGN.md "Layers").  Exit 1, naming every include that points up or sideways.
#
#   scripts/layers.sh            (ctest runs it as `layers`)
#
# Lowest first; folders on one line are siblings and must not include each other:
#   0  include/vfslam                       the public contract
#   1  src/core src/geo src/platform        handle layout, scratch allocator, errors, SE(2), chi2;
#                                           WGS84 conversion; the clock (posix or bare metal)
#   2  src/linalg                           real expansion, QR, Cholesky, least squares
#   3  src/equations src/post src/outliers  §2/§3/§5 equations; §4/§7 post-steps; §6
#   4  src/solve                            the methods, the scratch plan, vfslam_solve
#   5  src/ingest                           vfslam_init and the arena's layout, config, vfslam_add_*
#   6  src/io src/sim                       files; the simulator
# and on top, using the public headers only: tools, examples, bridge, bench, tests, fuzz (tests
# and fuzz may also reach into src/ to drive a stage: they are not layered).
set -euo pipefail
cd "$(dirname "$0")/.."

rank() {
  case $1 in
    include/vfslam) echo 0 ;;
    src/core | src/geo | src/platform) echo 1 ;;
    src/linalg) echo 2 ;;
    src/equations | src/post | src/outliers) echo 3 ;;
    src/solve) echo 4 ;;
    src/ingest) echo 5 ;;
    src/io | src/sim) echo 6 ;;
    *) echo 99 ;;
  esac
}

bad=0
files=0
for f in include/vfslam/*.h src/*/*.c src/*/*.h src/*/*.cpp tools/*.c tools/*.h examples/*.c bridge/*.c bridge/*.h; do
  [ -e "$f" ] || continue
  files=$((files + 1))
  dir=$(dirname "$f")
  own=$(rank "$dir")
  while IFS= read -r inc; do
    case $inc in
      vfslam/*) to=include/vfslam ;;
      */*) to=src/${inc%/*} ;;
      *) to=$dir ;; # a header beside the file (bridge.h, svg.h, generated LCM types)
    esac
    [ "$to" = "$dir" ] && continue
    theirs=$(rank "$to")
    if [ "$own" = 99 ]; then
      # the library's users: the public headers only
      [ "$to" = include/vfslam ] && continue
      echo "layers: $f includes \"$inc\": outside src/ only include/vfslam/ may be used" >&2
      bad=1
    elif [ "$theirs" -ge "$own" ]; then
      echo "layers: $f (layer $own) includes \"$inc\" ($to, layer $theirs): not below it" >&2
      bad=1
    fi
  done < <(sed -n 's/^[[:space:]]*#[[:space:]]*include[[:space:]]*"\([^"]*\)".*/\1/p' "$f")
done
[ "$files" -gt 0 ] || { echo "layers: no source found" >&2; exit 1; }
[ "$bad" -eq 0 ] || exit 1
echo "layers: $files files, every include points down"
