#!/usr/bin/env bash
# bench/memory.sh: a solve's heap, measured against its predicted bound (issue 17 item 1).
# vfslam-solve --stats on every ../shared/datasets/*.g2o (for the Vertigo sets in subfolders the
# clean ones only) and on the 100 000-keyframe simulated city of bench/growth.sh (vfslam-sim
# --keyframes 100000 --seed 1 --blocks 71), with the default method (full, Cholesky), --linear qr
# and --method seed; QR and seed are skipped on graphs above --qr-max keyframes (default: none
# skipped; with CSparse's cs_qr, before the multifrontal QR, they took minutes on the 100k city).
# solve_heap_peak_bytes is the heap meter's peak over the solve
# (tools/heap_meter.c: every malloc of the process, CSparse's included); solve_bytes_predicted the
# library's bound, solve_bytes_query what vfslam_solve_bytes() said before the solve.  Targets: peak <= bound everywhere, bound <= 1.5 x peak.  Prints a markdown table
# (and writes it with -o); exits 1 when a target is missed.
set -euo pipefail

usage() {
  cat <<'USAGE'
usage: bench/memory.sh [--qr-max N] [--no-city] [-o OUT.md]
  --qr-max N  largest graph (keyframes) for --linear qr and --method seed (default 1000000)
  --no-city   leave the 100 000-keyframe simulated city out
  -o OUT.md   also write the table there
environment: VFSLAM_BUILD_DIR (default build), VFSLAM_DATASETS (default ../shared/datasets)
USAGE
}

die() { echo "bench/memory.sh: error: $*" >&2; exit 1; }
qr_max=1000000 out="" city=1
command="bench/memory.sh${*:+ $*}"
while [ $# -gt 0 ]; do
  case $1 in
    --qr-max) qr_max=${2:?--qr-max needs a value}; shift ;;
    --no-city) city=0 ;;
    -o) out=${2:?-o needs a value}; shift ;;
    -h|--help) usage; exit 0 ;;
    *) usage >&2; die "unknown argument '$1'" ;;
  esac
  shift
done
[[ $qr_max =~ ^[0-9]+$ ]] || die "--qr-max must be a number, got '$qr_max'"
cd "$(dirname "$0")/.."
build=${VFSLAM_BUILD_DIR:-build}
datasets=${VFSLAM_DATASETS:-../shared/datasets}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j2 --target vfslam-solve vfslam-sim >/dev/null
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

files=()
for f in "$datasets"/*.g2o; do [ -e "$f" ] && files+=("$f"); done
# Vertigo-style subfolders: the clean graphs only (no outliers added)
for f in "$datasets"/*/*.g2o; do
  [ -e "$f" ] || continue
  case $(basename "$f") in *[Oo]utlier*|*_out*|*random*|*local*|*group*) continue ;; esac
  files+=("$f")
done
if [ "$city" = 1 ]; then
  "$build/bin/vfslam-sim" --keyframes 100000 --seed 1 --blocks 71 -o "$work/city100k.g2o" >/dev/null
  files+=("$work/city100k.g2o")
fi
[ ${#files[@]} -gt 0 ] || die "no .g2o file in $datasets"

: >"$work/rows.json"
skipped=""
for f in "${files[@]}"; do
  name=$(basename "$f" .g2o)
  nodes=$("$build/bin/vfslam-solve" "$f" --stats | tail -1 | tee -a "$work/rows.json" |
          python3 -c 'import json,sys; print(json.loads(sys.stdin.read())["poses"])')
  sed -i '$ s|^{|{"set":"'"$name"'","config":"full, Cholesky",|' "$work/rows.json"
  if [ "$nodes" -le "$qr_max" ]; then
    "$build/bin/vfslam-solve" "$f" --stats --linear qr | tail -1 >>"$work/rows.json"
    sed -i '$ s|^{|{"set":"'"$name"'","config":"full, QR",|' "$work/rows.json"
    "$build/bin/vfslam-solve" "$f" --stats --method seed | tail -1 >>"$work/rows.json"
    sed -i '$ s|^{|{"set":"'"$name"'","config":"seed (QR)",|' "$work/rows.json"
  else
    skipped="${skipped:+$skipped, }$name ($nodes keyframes)"
  fi
done

python3 - "$work/rows.json" "$command" "$skipped" "$out" <<'PY'
import json, os, platform, subprocess, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
command, skipped, out = sys.argv[2], sys.argv[3], sys.argv[4]
mb = lambda b: "%.3f MB" % (b / 1e6)
lines = ["| set | method | keyframes | edges | solve ms | heap peak (measured) | bound (predicted) | bound / peak | vfslam_solve_bytes before |",
         "|---|---|---|---|---|---|---|---|---|"]
ok = True
worst_low, worst_high = None, None
for r in rows:
    peak, bound = r["solve_heap_peak_bytes"], r["solve_bytes_predicted"]
    ratio = bound / peak if peak else float("inf")
    good = peak <= bound and bound <= 1.5 * peak
    ok = ok and good
    worst_low = ratio if worst_low is None else min(worst_low, ratio)
    worst_high = ratio if worst_high is None else max(worst_high, ratio)
    query = r.get("solve_bytes_query", 0)
    lines.append("| %s | %s | %d | %d | %.0f | %s | %s | %.3f%s | %s |" % (
        r["set"], r["config"], r["poses"], r["edges"], r["solve_ms"], mb(peak), mb(bound), ratio,
        "" if good else " **missed**", "= bound" if query == bound else mb(query)))
try:
    cpu = [l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")][0]
except Exception:
    cpu = platform.processor() or "unknown CPU"
rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
text = "\n".join(lines) + "\n\n"
text += "bound / peak from %.3f to %.3f; targets (peak <= bound, bound <= 1.5 peak): %s.\n" % (
    worst_low, worst_high, "met everywhere" if ok else "MISSED (marked)")
if skipped:
    text += "QR and seed skipped (minutes each): %s.\n" % skipped
text += "\n`%s` at %s, %s, %d cores, %s.\n" % (command, rev, cpu, os.cpu_count() or 0, platform.platform())
print(text, end="")
if out:
    open(out, "w").write(text)
sys.exit(0 if ok else 1)
PY
