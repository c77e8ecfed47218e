#!/usr/bin/env bash
# API reference: Doxygen over include/vfslam (docs/Doxyfile), into build/docs/html (or OUT_DIR).
#
#   scripts/docs.sh [OUT_DIR]
#
# Installs Debian's doxygen with apt-get when it is missing (unless VFSLAM_DOCS_NO_INSTALL=1, for
# ctest: then a missing doxygen exits 77, "skipped").  Fails (exit 1) on any Doxygen warning, and
# on a public function whose documentation does not name its errors ("Errors:") and its memory use
# ("Memory:"), read back from Doxygen's XML so that what is checked is what the reference shows.
#
# Before Doxygen, what the header's comments name must exist (scripts/docs.sh checks what it can):
# every CSparse routine it names is called in src/, every file it cites is in the repository, and
# every vfslam_* function it mentions is declared in include/vfslam.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-build/docs}

truth=0
for f in include/vfslam/*.h; do
  for cs in $(grep -o '\bcs_[a-z_]*' "$f" | sort -u); do
    grep -rqE "\b(cs_di_${cs#cs_}|$cs) *\(" src/ ||
      { echo "docs: $f names $cs, which src/ does not call" >&2; truth=1; }
  done
  for cited in $(grep -oE '\b(docs|src|tools|bench|tests|bridge|examples|scripts)/[A-Za-z0-9_./-]+\.(c|h|md|sh|py|cmake)\b|\b[A-Z]+\.md\b' "$f" | sort -u); do
    [ -e "$cited" ] || { echo "docs: $f cites $cited, which is not in the repository" >&2; truth=1; }
  done
  for fn in $(grep -oE '\bvfslam_[a-z0-9_]+\(\)' "$f" | tr -d '()' | sort -u); do
    grep -hE "^[a-z].*\b$fn\(" include/vfslam/*.h >/dev/null ||
      { echo "docs: $f mentions $fn(), which include/vfslam does not declare" >&2; truth=1; }
  done
done
[ "$truth" -eq 0 ] || exit 1

if ! command -v doxygen >/dev/null; then
  if [ "${VFSLAM_DOCS_NO_INSTALL:-0}" = 1 ]; then
    echo "docs: doxygen not installed (apt-get install doxygen): skipped" >&2
    exit 77
  fi
  if [ "$(id -u)" -eq 0 ]; then sudo=""; else sudo="sudo"; fi
  echo "docs: installing doxygen" >&2
  export DEBIAN_FRONTEND=noninteractive
  if ! $sudo apt-get install -y -qq --no-install-recommends doxygen >/tmp/vfslam-doxygen-apt.log 2>&1; then
    $sudo apt-get update -qq >>/tmp/vfslam-doxygen-apt.log 2>&1 &&
      $sudo apt-get install -y -qq --no-install-recommends doxygen >>/tmp/vfslam-doxygen-apt.log 2>&1 ||
      { cat /tmp/vfslam-doxygen-apt.log >&2; exit 1; }
  fi
fi

rm -rf "$out/html" "$out/xml"
mkdir -p "$out"
version=$(sed -n 's/^#define VFSLAM_VERSION_STRING "\(.*\)"$/\1/p' include/vfslam/vfslam.h)
status=0
{ cat docs/Doxyfile
  echo "OUTPUT_DIRECTORY = $out"
  echo "WARN_LOGFILE = $out/warnings.log"
  echo "PROJECT_NUMBER = $version"
} | doxygen - || status=$?
if [ -s "$out/warnings.log" ]; then
  echo "docs: doxygen warnings:" >&2
  cat "$out/warnings.log" >&2
  exit 1
fi
[ "$status" -eq 0 ] || { echo "docs: doxygen failed (exit $status)" >&2; exit 1; }

# Every public function says what can go wrong and what memory it uses.
missing=$(awk '
  /<memberdef kind="function"/ { infn = 1; name = ""; text = "" ; next }
  infn && /<name>/ && name == "" { name = $0; gsub(/.*<name>|<\/name>.*/, "", name) }
  infn { text = text " " $0 }
  infn && /<\/memberdef>/ {
    if (text !~ /Errors(:| as )/ || text !~ /Memory:/) print name
    infn = 0
  }' "$out"/xml/*_8h.xml)
if [ -n "$missing" ]; then
  echo "docs: these public functions do not document both \"Errors:\" (or \"Errors as\") and \"Memory:\":" >&2
  echo "$missing" | sed 's/^/  /' >&2
  exit 1
fi
count=$(grep -c '<memberdef kind="function"' "$out"/xml/*_8h.xml | awk -F: '{ s += $2 } END { print s }')
echo "docs: $out/html/index.html ($count public functions, no warnings)"
