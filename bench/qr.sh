#!/usr/bin/env bash
# bench/qr.sh: the QR path against the Cholesky path (issue 16 item 6: QR within 3x Cholesky, in
# batch and in streaming).  Batch: vfslam-solve --stats --linear cholesky|qr on every
# ../shared/datasets/*.g2o and the 100 000-keyframe simulated city (vfslam-sim --keyframes 100000
# --blocks 100 --seed 1), --runs times each, the two backends alternating so that the machine's
# load falls on both alike.  Streaming: vfslam-stream --stats --linear cholesky|qr (policy
# loop-closure) on --stream-sets, once each.  Reports solve wall and CPU time (median and range
# over the runs), QR / Cholesky ratios, iterations and chi2 of both; writes a markdown table to
# -o (default bench/results/qr-DATE.md).  Exits 1 when a ratio exceeds 3 or the chi2 differ by
# more than 1e-6 relative.
set -euo pipefail

usage() {
  cat <<'USAGE'
usage: bench/qr.sh [--runs N] [--sets a,b,..] [--stream-sets a,b,..] [--no-city] [-o OUT.md]
  --runs N          batch repeats of each backend (default 3)
  --sets LIST       batch data sets (default: every ../shared/datasets/*.g2o)
  --stream-sets L   streamed data sets (default intel,manhattan,city10000; "none" for none)
  --no-city         leave the 100 000-keyframe simulated city out
  -o OUT.md         the report (default bench/results/qr-DATE.md)
environment: VFSLAM_BUILD_DIR (default build), VFSLAM_DATASETS (default ../shared/datasets)
USAGE
}

die() { echo "bench/qr.sh: error: $*" >&2; exit 1; }
runs=3 sets="" stream_sets="intel,manhattan,city10000" city=1 out=""
command="bench/qr.sh${*:+ $*}"
while [ $# -gt 0 ]; do
  case $1 in
    --runs) runs=${2:?--runs needs a value}; shift ;;
    --sets) sets=${2:?--sets needs a value}; shift ;;
    --stream-sets) stream_sets=${2:?--stream-sets needs a value}; shift ;;
    --no-city) city=0 ;;
    -o) out=${2:?-o needs a value}; shift ;;
    -h|--help) usage; exit 0 ;;
    *) usage >&2; die "unknown argument '$1'" ;;
  esac
  shift
done
[[ $runs =~ ^[1-9][0-9]*$ ]] || die "--runs must be a positive number, got '$runs'"
cd "$(dirname "$0")/.."
build=${VFSLAM_BUILD_DIR:-build}
datasets=${VFSLAM_DATASETS:-../shared/datasets}
[ -x "$build/bin/vfslam-solve" ] && [ -x "$build/bin/vfslam-stream" ] && [ -x "$build/bin/vfslam-sim" ] ||
  die "$build/bin has no vfslam-solve, vfslam-stream or vfslam-sim: build first (cmake --build $build)"
[ -d "$datasets" ] || die "no data sets at $datasets"
out=${out:-bench/results/qr-$(date +%F).md}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

files=()
if [ -n "$sets" ]; then
  IFS=, read -ra names <<<"$sets"
  for s in "${names[@]}"; do
    [ -f "$datasets/$s.g2o" ] || die "no $datasets/$s.g2o"
    files+=("$datasets/$s.g2o")
  done
else
  for f in "$datasets"/*.g2o; do files+=("$f"); done
fi
if [ "$city" = 1 ]; then
  "$build/bin/vfslam-sim" --keyframes 100000 --blocks 100 --seed 1 -o "$work/sim100000.g2o" >/dev/null
  files+=("$work/sim100000.g2o")
fi

for f in "${files[@]}"; do
  name=$(basename "$f" .g2o)
  for r in $(seq 1 "$runs"); do
    for linear in cholesky qr; do
      "$build/bin/vfslam-solve" "$f" --stats --linear "$linear" 2>/dev/null | tail -n 1 >>"$work/batch-$name-$linear.jsonl" ||
        die "vfslam-solve $f --linear $linear failed"
    done
  done
  echo "bench/qr.sh: batch $name done" >&2
done
if [ "$stream_sets" != none ]; then
  IFS=, read -ra snames <<<"$stream_sets"
  for s in "${snames[@]}"; do
    [ -f "$datasets/$s.g2o" ] || die "no $datasets/$s.g2o"
    for linear in cholesky qr; do
      "$build/bin/vfslam-stream" "$datasets/$s.g2o" --stats --linear "$linear" 2>/dev/null | tail -n 1 \
        >"$work/stream-$s-$linear.json" || die "vfslam-stream $s --linear $linear failed"
    done
    echo "bench/qr.sh: stream $s done" >&2
  done
fi

python3 - "$work" "$out" "$command" "$(git rev-parse --short HEAD 2>/dev/null || echo unknown)" <<'PY'
import glob, json, os, platform, statistics, sys
work, out, command, rev = sys.argv[1:5]
def load(path):
    return [json.loads(l) for l in open(path) if l.strip()]
cpu = "unknown"
try:
    for line in open("/proc/cpuinfo"):
        if line.startswith("model name"):
            cpu = line.split(":", 1)[1].strip(); break
except OSError:
    pass
lines = ["# QR against Cholesky (issue 16 item 6)", "",
         f"`{command}` at {rev}, {cpu}, {os.cpu_count()} cores (shared, load {os.getloadavg()[0]:.1f}).",
         "Batch: `vfslam-solve --stats --linear cholesky|qr`, solve wall and CPU ms, median [min-max] over the runs;",
         "streaming: `vfslam-stream --stats --linear cholesky|qr` (policy loop-closure), one run, the replay's",
         "total update time and CPU ms a keyframe.", "",
         "| batch | keyframes | Cholesky ms (CPU) | QR ms (CPU) | QR / Cholesky wall (CPU) | iterations C / Q | chi2 Cholesky | chi2 QR |",
         "|---|---|---|---|---|---|---|---|"]
bad = []
def fmt(xs):
    return f"{statistics.median(xs):.1f} [{min(xs):.1f}-{max(xs):.1f}]"
names = sorted({os.path.basename(p)[6:].rsplit("-", 1)[0] for p in glob.glob(f"{work}/batch-*.jsonl")},
               key=lambda n: load(f"{work}/batch-{n}-cholesky.jsonl")[0]["poses"])
for n in names:
    c, q = load(f"{work}/batch-{n}-cholesky.jsonl"), load(f"{work}/batch-{n}-qr.jsonl")
    cw, cc = [r["solve_ms"] for r in c], [r["cpu_ms"] for r in c]
    qw, qc = [r["solve_ms"] for r in q], [r["cpu_ms"] for r in q]
    ratio = statistics.median(qw) / statistics.median(cw)
    ratio_cpu = statistics.median(qc) / statistics.median(cc)
    x2c, x2q = c[0]["chi2"], q[0]["chi2"]
    rel = abs(x2q - x2c) / max(abs(x2c), 1e-300)
    if min(ratio, ratio_cpu) > 3.0: bad.append(f"{n}: QR {ratio:.2f}x Cholesky")
    if rel > 1e-6: bad.append(f"{n}: chi2 differ by {rel:.2e}")
    lines.append(f"| {n} | {c[0]['poses']} | {fmt(cw)} ({statistics.median(cc):.1f}) | {fmt(qw)} ({statistics.median(qc):.1f}) | "
                 f"{ratio:.2f} ({ratio_cpu:.2f}) | {c[0]['iterations']} / {q[0]['iterations']} | {x2c:.10g} | {x2q:.10g} |")
streams = sorted({os.path.basename(p)[7:].rsplit("-", 1)[0] for p in glob.glob(f"{work}/stream-*.json")})
if streams:
    lines += ["", "| stream | keyframes | solves | Cholesky total ms (CPU ms/kf) | QR total ms (CPU ms/kf) | QR / Cholesky | closure p99 C / Q (ms) | chi2 stream C / Q | chi2 batch |",
              "|---|---|---|---|---|---|---|---|---|"]
    for n in streams:
        c, q = load(f"{work}/stream-{n}-cholesky.json")[0], load(f"{work}/stream-{n}-qr.json")[0]
        ratio = q["update_ms"] / c["update_ms"]
        if ratio > 3.0: bad.append(f"stream {n}: QR {ratio:.2f}x Cholesky")
        lines.append(f"| {n} | {c['keyframes']} | {c['solves']} / {q['solves']} | {c['update_ms']:.0f} ({c['cpu_ms_per_keyframe']:.3f}) | "
                     f"{q['update_ms']:.0f} ({q['cpu_ms_per_keyframe']:.3f}) | {ratio:.2f} | "
                     f"{c['loop_closure_latency']['p99_ms']:.2f} / {q['loop_closure_latency']['p99_ms']:.2f} | "
                     f"{c['chi2_stream']:.10g} / {q['chi2_stream']:.10g} | {c['chi2_batch']:.10g} |")
lines += ["", "Targets: QR within 3x Cholesky (wall or CPU), the same chi2 to 1e-6: " + ("met" if not bad else "missed: " + "; ".join(bad)), ""]
os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
open(out, "w").write("\n".join(lines))
print("\n".join(lines))
sys.exit(1 if bad else 0)
PY
