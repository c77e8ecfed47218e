#!/usr/bin/env bash
# bench/stream.sh: the streaming benchmark of issue #7.  vfslam-stream replays intel and manhattan
# keyframe by keyframe with every solve policy; bench/isam2.py replays the same files in the same
# order through GTSAM iSAM2 (update + calculateEstimate after every keyframe), in the same run.
# Writes bench/results/stream.md and prints it.
#
# --latency (issue 16, "latency that stays bounded"): intel, manhattan, city10000 and a simulated
# city of 100000 keyframes, each replayed once by vfslam-stream --policy loop-closure and by
# bench/isam2.py --newest-only (a robot asks for its newest pose), both with --trace and a time
# limit; writes bench/results/stream-latency-<date>.md: per-keyframe, closure-keyframe and
# odometry-keyframe percentiles, the mean step per tenth of the drive, the final chi2 against a
# batch vfslam-solve of the same graph (of the part replayed when a time limit stopped a run),
# peak heap and wall / CPU time, vfslam and iSAM2 side by side.
set -euo pipefail

usage() {
  cat <<'EOF'
usage: bench/stream.sh [--quick] [--runs K] [--datasets DIR] [--no-check] [--sizes N,N,...]
  --quick         intel only, 1 run, no --check runs, heap table up to 10000 keyframes
  --runs K        rounds (every configuration once per round, vfslam and iSAM2 interleaved);
                  the run with the median ms/keyframe is reported (default 3)
  --datasets DIR  public g2o files (default $VFSLAM_DATASETS or ../shared/datasets)
  --no-check      leave out the vfslam-stream --check runs (every streaming solve against a
                  batch solve of the same graph; slow on manhattan)
  --sizes LIST    simulated city sizes for the solve heap table (default 1000,3000,10000,30000)
  --latency       instead: the per-keyframe latency benchmark of issue 16 (one run of each
                  set, vfslam loop-closure policy against iSAM2 asked for the newest pose only)
  --sets LIST     --latency: the sets (default intel,manhattan,city10000,sim100000; simN is a
                  simulated city of N keyframes, vfslam-sim --seed 1 --blocks round(10 sqrt(N/1000)))
  --time-limit S  --latency: stop each replay after S seconds of wall time (default 900)
  --report-only   --latency's report again from the files of the last --latency run (same
                  --sets and --time-limit), without running anything
environment: VFSLAM_PEERS_VENV (default ~/.cache/vfslam-peers, else ../peers-venv if it exists),
             VFSLAM_BUILD_DIR (default build), VFSLAM_CMAKE_ARGS (extra cmake -D options)
EOF
}

die() { echo "bench/stream.sh: error: $*" >&2; exit 1; }
note() { echo "bench/stream.sh: $*" >&2; }
trap 'die "line $LINENO failed: $BASH_COMMAND"' ERR
abspath() { (cd "$(dirname "$1")" 2>/dev/null && echo "$PWD/$(basename "$1")") || echo "$1"; }

quick=0 runs="" datasets="" check=1 sizes="" latency=0 sets="" time_limit=900 report_only=0
while [ $# -gt 0 ]; do
  case $1 in
    --quick) quick=1 ;;
    --runs) runs=${2:?--runs needs a value}; shift ;;
    --datasets) datasets=$(abspath "${2:?--datasets needs a value}"); shift ;;
    --no-check) check=0 ;;
    --sizes) sizes=${2:?--sizes needs a value}; shift ;;
    --latency) latency=1 ;;
    --report-only) latency=1 report_only=1 ;;
    --sets) sets=${2:?--sets needs a value}; shift ;;
    --time-limit) time_limit=${2:?--time-limit needs a value}; shift ;;
    -h|--help) usage; exit 0 ;;
    *) usage >&2; die "unknown argument '$1'" ;;
  esac
  shift
done
if [ "$quick" = 1 ]; then
  runs=${runs:-1} public="intel" check=0 sizes=${sizes:-1000,3000,10000}
else
  runs=${runs:-3} public="intel manhattan" sizes=${sizes:-1000,3000,10000,30000}
fi
[[ $runs =~ ^[1-9][0-9]*$ ]] || die "--runs must be a positive integer, got '$runs'"
[[ $sizes =~ ^[0-9]+(,[0-9]+)*$ ]] || die "--sizes must be like 1000,3000, got '$sizes'"
sets=${sets:-intel,manhattan,city10000,sim100000}
[[ $sets =~ ^[A-Za-z0-9_-]+(,[A-Za-z0-9_-]+)*$ ]] || die "--sets must be like intel,sim100000"
[[ $time_limit =~ ^[0-9]+(\.[0-9]+)?$ ]] || die "--time-limit must be seconds, got '$time_limit'"

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
datasets=${datasets:-${VFSLAM_DATASETS:-../shared/datasets}}
build=${VFSLAM_BUILD_DIR:-build}
if [ "$latency" = 1 ]; then
  work=$build/stream-latency
  out=bench/results/stream-latency-$(date -u '+%Y-%m-%d').md
else
  work=$build/stream-bench
  out=bench/results/stream.md
fi
[ "$report_only" = 1 ] || rm -rf "$work"
mkdir -p "$work" bench/results

# run LOG CMD...: a step with its output in LOG; on failure show the log's tail and stop.
run() {
  local log=$1; shift
  if ! "$@" >"$log" 2>&1; then
    tail -n 30 "$log" >&2
    die "step failed: $* (full log: $log)"
  fi
}

# (a) vfslam, Release
note "building vfslam-stream, vfslam-solve, vfslam-sim (Release) into $build/"
# shellcheck disable=SC2086  # VFSLAM_CMAKE_ARGS is a list of options
run "$work/configure.log" cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release ${VFSLAM_CMAKE_ARGS:-}
run "$work/build.log" cmake --build "$build" -j2 --target vfslam-stream vfslam-solve vfslam-sim
for exe in vfslam-stream vfslam-solve vfslam-sim; do
  [ -x "$build/bin/$exe" ] || die "the build did not produce $build/bin/$exe"
done

# (b) GTSAM: the peers venv
if [ -n "${VFSLAM_PEERS_VENV:-}" ]; then
  venv=$VFSLAM_PEERS_VENV
elif [ -x "$HOME/.cache/vfslam-peers/bin/python" ]; then
  venv=$HOME/.cache/vfslam-peers
elif [ -x ../peers-venv/bin/python ]; then
  venv=$(cd ../peers-venv && pwd)
else
  venv=$HOME/.cache/vfslam-peers
fi
py=$venv/bin/python
if ! "$py" -c 'import gtsam' >/dev/null 2>&1; then
  tool=../shared/tools/peers-venv.sh
  [ -x "$tool" ] || die "no $tool to create the peers venv (set VFSLAM_PEERS_VENV)"
  note "creating the peers venv in $venv (a few minutes)"
  run "$work/venv.log" "$tool" "$venv"
  "$py" -c 'import gtsam' || die "the peers venv in $venv cannot import gtsam"
fi

# once NAME CMD...: one run of a configuration, its JSON line appended to $work/NAME.runs.jsonl
# (a failing run is recorded as {"error": ...}).
once() {
  local base=$work/$1; shift
  if ! "$@" >"$base.last.json" 2>"$base.last.err" && ! grep -q '^{' "$base.last.json"; then
    "$py" - "$base.last.err" >"$base.last.json" <<'EOF'
import json, sys
err = open(sys.argv[1]).read().strip().splitlines()
print(json.dumps({"error": (err[-1] if err else "failed")[:300]}))
EOF
  fi
  grep '^{' "$base.last.json" | tail -n 1 >>"$base.runs.jsonl"
}

# report: bench/results/stream-latency-<date>.md out of the runs' files in $work (--latency, or
# --report-only to write it again from the last --latency run's files)
report() {
  "$py" - "$work" "$out" "$sets" "$time_limit" "$(cat "$work/machine.txt")" <<'EOF'
import csv, json, math, os, sys
work, out, sets, time_limit, machine = sys.argv[1:6]
sets = sets.split(",")


def load(name):
    p = os.path.join(work, name)
    if not os.path.exists(p) or os.path.getsize(p) == 0:
        return None
    rows = [l for l in open(p).read().splitlines() if l.startswith("{")]
    return json.loads(rows[-1]) if rows else None


def trace(name):
    p = os.path.join(work, name)
    if not os.path.exists(p):
        return None
    with open(p) as f:
        return [(int(r["closure"]), float(r["wall_ms"])) for r in csv.DictReader(f)]


def pct(v, q):
    """nearest rank, as both tools compute it"""
    if not v:
        return None
    s = sorted(v)
    return s[max(1, math.ceil(q * len(s))) - 1]


def f(v, d=3):
    if v is None:
        return "–"
    if isinstance(v, str):
        return v
    if v != 0 and abs(v) < 10 ** -d:
        return "%.2g" % v
    return ("%%.%df" % d) % v


def trace_cpu(name, closure):
    """the steps' CPU ms of the closure (or odometry) keyframes: a step the scheduler preempted
    on a shared machine shows in the wall time only"""
    p = os.path.join(work, name)
    if not os.path.exists(p):
        return None
    with open(p) as f:
        v = [float(r["cpu_ms"]) for r in csv.DictReader(f) if int(r["closure"]) == closure]
    return {"count": len(v), "p50_ms": pct(v, .5), "p99_ms": pct(v, .99),
            "max_ms": max(v) if v else None}


def ratio(a, b):
    return "%.2f×" % (a / b) if a is not None and b else "–"


def three(s):
    if not s or not s.get("count"):
        return "–"
    return "%s / %s / %s" % (f(s["p50_ms"]), f(s["p99_ms"]), f(s["max_ms"], 2))


def three_ratio(a, b):
    if not a or not b or not a.get("count") or not b.get("count"):
        return "–"
    return " / ".join(ratio(a[k], b[k]) for k in ("p50_ms", "p99_ms", "max_ms"))


def tenths(v):
    return ", ".join(f(x, 2) for x in v) if v else "–"


L = ["# Per-keyframe latency: vfslam-stream against GTSAM iSAM2 (issue 16)\n"]
L.append("Generated by `bench/stream.sh --latency --time-limit %s` (one run of each solver on "
         "each set, one process at a time). Machine: %s.\n" % (time_limit, machine))
L.append(
    "The library measured is its sources (src/, include/) at the commit named above.\n\n"
    "Both replay keyframes in ascending id, each edge right after the newer of its keyframes. "
    "**vfslam**: `vfslam-stream --policy loop-closure` (a solve at every keyframe that brought a "
    "loop closure, odometry propagation otherwise). **iSAM2**: `bench/isam2.py --newest-only`, "
    "GTSAM's default parameters (relinearize threshold 0.1, skip 10), `update()` and then "
    "`calculateEstimatePose2(newest key)` after every keyframe (the pose a robot asks for; the "
    "whole estimate is read once after the replay, for chi2). A **step** is one keyframe's wall "
    "time: vfslam every `vfslam_add_*` call of the keyframe and `vfslam_update()`; iSAM2 `update` "
    "+ the newest pose (building the Python factor objects is left out). A **closure keyframe** "
    "brought at least one loop closure (an edge not between consecutive keyframes); the others "
    "are **odometry keyframes**. Percentiles are nearest rank (p50 / p99 / max, ms). **Mean per "
    "tenth**: the mean step of each tenth of the file's keyframes (ms; tenths of the whole file, "
    "so a run stopped by the time limit has `–` for the tenths it never reached). **Final chi2**: "
    "the g2o objective at the poses after the last keyframe (vfslam: `chi2_stream`, the last "
    "solve plus the odometry-propagated keyframes after it; iSAM2: its full estimate) against a "
    "batch `vfslam-solve` of the same graph: the whole file, or, for a run the time limit "
    "stopped, the part it replayed. **Heap**: vfslam's peak heap of one solve (the heap meter "
    "linked into the tool; the arena is allocated once before the stream); for iSAM2 only the "
    "process's peak RSS (Python and GTSAM together), which is not the same measure. **Wall / "
    "CPU**: the replay loop's wall time and the steps' CPU time.\n")

summary = []
for ds in sets:
    # `once` keeps each run's stdout in NAME.last.json and every run's line in NAME.runs.jsonl
    v, i = load(ds + ".vfslam.last.json"), load(ds + ".isam2.last.json")
    tries = [json.loads(l) for l in open(os.path.join(work, ds + ".isam2.runs.jsonl"))
             if l.startswith("{")] if os.path.exists(os.path.join(work, ds + ".isam2.runs.jsonl")) else []
    b, ip = load(ds + ".batch.json"), load(ds + ".isam2.prefix.json")
    L.append("\n## %s\n" % ds)
    if v is None and i is None:
        L.append("No run.\n")
        continue
    ve = v is None or "error" in v
    ie = i is None or "error" in i
    if ve:
        L.append("vfslam-stream failed: %s\n" % (v or {}).get("error", "no output"))
    if ie:
        L.append("iSAM2 failed%s: %s\n" % (
            " at keyframe %s" % i["failed_at_keyframe"] if i and "failed_at_keyframe" in i else "",
            (i or {}).get("error", "no output")))
    V = {} if ve else v
    I = {} if ie else i
    n = V.get("keyframes") or I.get("keyframes")
    L.append("%s keyframes, %s edges; iSAM2 factorization %s%s.\n" % (
        n, V.get("edges") or I.get("edges"),
        I.get("factorization", "–").split(".")[-1].lower(),
        "".join(" (Cholesky failed at keyframe %s: %s)" % (t.get("failed_at_keyframe", "?"),
                                                           t["error"].split(". ")[0][:120])
                for t in tries[:-1] if "error" in t)))
    L.append("| | vfslam (loop-closure) | iSAM2 (newest only) | vfslam / iSAM2 |")
    L.append("|---|---|---|---|")

    def reached(r):
        if not r:
            return "–"
        if r.get("stopped_early"):
            return "%d of %d (**stopped by the time limit**)" % (r["keyframes_replayed"],
                                                                r["keyframes"])
        return "%d of %d" % (r["keyframes_replayed"], r["keyframes"])

    L.append("| keyframes replayed | %s | %s | |" % (reached(V), reached(I)))
    L.append("| all keyframes p50 / p99 / max | %s | %s | %s |" % (
        three(V.get("step")), three(I.get("step")), three_ratio(V.get("step"), I.get("step"))))
    sc_v, sc_i = V.get("step_closure"), I.get("step_closure")
    L.append("| closure keyframes (count) p50 / p99 / max | (%s) %s | (%s) %s | %s |" % (
        (sc_v or {}).get("count", "–"), three(sc_v), (sc_i or {}).get("count", "–"), three(sc_i),
        three_ratio(sc_v, sc_i)))
    so_v, so_i = V.get("step_odometry"), I.get("step_odometry")
    L.append("| odometry keyframes (count) p50 / p99 / max | (%s) %s | (%s) %s | %s |" % (
        (so_v or {}).get("count", "–"), three(so_v), (so_i or {}).get("count", "–"),
        three(so_i), three_ratio(so_v, so_i)))
    for what, c in (("closure", 1), ("odometry", 0)):
        a_, b_ = trace_cpu(ds + ".vfslam.trace.csv", c), trace_cpu(ds + ".isam2.trace.csv", c)
        L.append("| %s keyframes, CPU time, p50 / p99 / max | %s | %s | %s |" % (
            what, three(a_), three(b_), three_ratio(a_, b_)))
    L.append("| mean per tenth, all keyframes | %s | %s | |" % (
        tenths(V.get("step_tenth_mean_ms")), tenths(I.get("step_tenth_mean_ms"))))
    L.append("| mean per tenth, closure keyframes | %s | %s | |" % (
        tenths(V.get("step_closure_tenth_mean_ms")), tenths(I.get("step_closure_tenth_mean_ms"))))
    rv, ri = V.get("step_tenth_ratio_last_second"), I.get("step_tenth_ratio_last_second")
    L.append("| last tenth / second tenth (all keyframes) | %s | %s | |" % (
        f(rv, 2) if rv is not None else "– (last tenth not reached)",
        f(ri, 2) if ri is not None else "– (last tenth not reached)"))
    bchi = b.get("chi2") if b else None
    if V:
        rel = V.get("chi2_stream_rel_batch")
        vchi = "%s vs batch %s (%s, rel. %+.1e)" % (
            f(V["chi2_stream"], 4), f(V["chi2_batch"], 4),
            "whole file" if V.get("chi2_batch_scope") == "file" else "part replayed",
            rel if rel is not None else float("nan"))
    else:
        vchi = "–"
    if I:
        ref = bchi if not I.get("stopped_early") else (ip or {}).get("chi2")
        ichi = "%s vs batch %s (%s%s)" % (
            f(I["chi2_final"], 4), f(ref, 4),
            "whole file" if not I.get("stopped_early") else "part replayed",
            ", rel. %+.1e" % ((I["chi2_final"] - ref) / ref) if ref else "")
    else:
        ichi = "–"
    L.append("| final chi2 | %s | %s | |" % (vchi, ichi))
    L.append("| heap | solve peak %s MB (arena %s MB) | process peak RSS %s MB | |" % (
        f(V["solve_heap_peak_bytes_max"] / 1e6, 2) if V else "–",
        f(V["arena_bytes"] / 1e6, 2) if V else "–",
        f(I["max_rss_bytes"] / 1e6, 0) if I.get("max_rss_bytes") else "–"))
    vcpu = V["cpu_ms_per_keyframe"] * V["keyframes_replayed"] / 1e3 if V else None
    icpu = I["cpu_ms_per_keyframe"] * I["keyframes_replayed"] / 1e3 if I else None
    L.append("| wall s (loop) / CPU s (steps) / ms per keyframe | %s / %s / %s | %s / %s / %s | %s |"
             % (f(V.get("loop_ms", 0) / 1e3, 1) if V else "–", f(vcpu, 1),
                f(V.get("ms_per_keyframe")), f(I.get("loop_ms", 0) / 1e3, 1) if I else "–",
                f(icpu, 1), f(I.get("ms_per_keyframe")),
                ratio(V.get("ms_per_keyframe"), I.get("ms_per_keyframe"))))
    if V:
        L.append("\nvfslam: %d solves (%d warm), %d Gauss-Newton iterations; batch `vfslam-solve` "
                 "of the whole file: chi2 %s, %s ms, solve heap peak %s MB." % (
                     V["solves"], V["warm_starts"], V["gn_iterations"], f(bchi, 4),
                     f(b["solve_ms"], 1) if b else "–",
                     f(b["solve_heap_peak_bytes"] / 1e6, 2) if b else "–"))
    # where one run stopped early the percentiles above cover different parts of the drive:
    # the same figures over the keyframes both replayed, from the traces
    tv, ti = trace(ds + ".vfslam.trace.csv"), trace(ds + ".isam2.trace.csv")
    if tv and ti and len(tv) != len(ti):
        m = min(len(tv), len(ti))
        cv = [w for c, w in tv[:m] if c]
        ci = [w for c, w in ti[:m] if c]
        L.append("\nOver the first %d keyframes, which both replayed: closure keyframes p50 / p99 "
                 "/ max vfslam %s / %s / %s ms, iSAM2 %s / %s / %s ms (p99 %s); all keyframes "
                 "mean vfslam %s ms, iSAM2 %s ms." % (
                     m, f(pct(cv, .5)), f(pct(cv, .99)), f(max(cv) if cv else None, 2),
                     f(pct(ci, .5)), f(pct(ci, .99)), f(max(ci) if ci else None, 2),
                     ratio(pct(cv, .99), pct(ci, .99)),
                     f(sum(w for _, w in tv[:m]) / m), f(sum(w for _, w in ti[:m]) / m)))
    if V:
        t = []
        if sc_v and sc_i and sc_v.get("count") and sc_i.get("count"):
            t.append("closure-keyframe p99 ≤ iSAM2's: **%s** (%s)" % (
                "met" if sc_v["p99_ms"] <= sc_i["p99_ms"] else "not met",
                ratio(sc_v["p99_ms"], sc_i["p99_ms"])))
        if rv is not None:
            t.append("last tenth ≤ 2× second tenth: **%s** (%.2f×)" % (
                "met" if rv <= 2 else "not met", rv))
        if so_v and so_v.get("count"):
            t.append("odometry keyframes under 0.1 ms: p99 %s ms, max %s ms: **%s**" % (
                f(so_v["p99_ms"], 4), f(so_v["max_ms"], 4),
                "met" if so_v["max_ms"] < 0.1 else
                ("met at p99, not at max" if so_v["p99_ms"] < 0.1 else "not met")))
        rel = V.get("chi2_stream_rel_batch")
        if rel is not None:
            t.append("final chi2 = batch to 1e-6 relative: **%s** (%+.1e)" % (
                "met" if abs(rel) <= 1e-6 else "not met", rel))
        if t:
            L.append("\nTargets (vfslam): " + "; ".join(t) + ".")
        summary.append((ds, V, I))

L.append("\n## Summary\n")
L.append("| set | keyframes replayed (vfslam / iSAM2) | closure p99 ms vfslam / iSAM2 (ratio) | "
         "all-keyframe mean ms vfslam / iSAM2 (ratio) | odometry p99 ms vfslam / iSAM2 | "
         "last / second tenth vfslam / iSAM2 | vfslam chi2 rel. batch | vfslam solve heap peak |")
L.append("|---|---|---|---|---|---|---|---|")
for ds, V, I in summary:
    a, c = (V.get("step_closure") or {}), (I.get("step_closure") or {})
    rel = V.get("chi2_stream_rel_batch")
    L.append("| %s | %s / %s | %s / %s (%s) | %s / %s (%s) | %s / %s | %s / %s | %s | %s MB |" % (
        ds, V.get("keyframes_replayed", "–"), I.get("keyframes_replayed", "–"),
        f(a.get("p99_ms")), f(c.get("p99_ms")), ratio(a.get("p99_ms"), c.get("p99_ms")),
        f(V.get("ms_per_keyframe")), f(I.get("ms_per_keyframe")),
        ratio(V.get("ms_per_keyframe"), I.get("ms_per_keyframe")),
        f((V.get("step_odometry") or {}).get("p99_ms"), 4),
        f((I.get("step_odometry") or {}).get("p99_ms"), 4),
        f(V.get("step_tenth_ratio_last_second"), 2), f(I.get("step_tenth_ratio_last_second"), 2),
        "%+.1e" % rel if rel is not None else "–", f(V["solve_heap_peak_bytes_max"] / 1e6, 2)))

L.append("\n<details><summary>The JSON lines of the runs</summary>\n")
for ds in sets:
    for name in (".vfslam.last.json", ".isam2.last.json", ".batch.json", ".isam2.prefix.json"):
        r = load(ds + name)
        if r is not None:
            L.append("`%s%s`:\n\n```json\n%s\n```\n" % (ds, name, json.dumps(r)))
L.append("</details>")
open(out, "w").write("\n".join(L) + "\n")
EOF
}

if [ "$report_only" = 1 ]; then
  [ -f "$work/machine.txt" ] || die "no $work/machine.txt: run --latency first"
  report
  cat "$out"
  exit 0
fi

# --latency: one run per set and solver, one process at a time, then the report; exits here.
if [ "$latency" = 1 ]; then
  load_before=$(cut -d' ' -f1-3 /proc/loadavg)
  for ds in ${sets//,/ }; do
    if [[ $ds =~ ^sim([0-9]+)$ ]]; then
      n=${BASH_REMATCH[1]}
      blocks=$("$py" -c "import math; print(max(2, round(10 * math.sqrt($n / 1000))))")
      g=$work/$ds.g2o
      note "$ds: vfslam-sim --keyframes $n --blocks $blocks --seed 1"
      run "$work/$ds.sim.log" "$build/bin/vfslam-sim" --keyframes "$n" --blocks "$blocks" \
        --seed 1 -o "$g"
    else
      g=$datasets/$ds.g2o
      [ -f "$g" ] || die "no $g (set --datasets or VFSLAM_DATASETS)"
    fi
    note "$ds: vfslam-solve --stats (the batch optimum)"
    run "$work/$ds.batch.log" "$build/bin/vfslam-solve" "$g" --stats
    grep '^{' "$work/$ds.batch.log" | tail -n 1 >"$work/$ds.batch.json"
    note "$ds: vfslam-stream --policy loop-closure --trace, time limit ${time_limit} s"
    once "$ds.vfslam" "$build/bin/vfslam-stream" "$g" --policy loop-closure --stats \
      --trace "$work/$ds.vfslam.trace.csv" --time-limit "$time_limit"
    # Cholesky first (GTSAM's default); QR where Cholesky meets an indeterminate system
    # (manhattan, bench/results/stream.md)
    for fac in CHOLESKY QR; do
      note "$ds: GTSAM iSAM2 $fac --newest-only --trace, time limit ${time_limit} s"
      once "$ds.isam2" "$py" bench/isam2.py "$g" --factorization "$fac" --newest-only \
        --trace "$work/$ds.isam2.trace.csv" --time-limit "$time_limit"
      tail -n 1 "$work/$ds.isam2.runs.jsonl" | grep -q '"error"' || break
    done
    # iSAM2 stopped by the limit: the batch optimum of the part it replayed (vfslam-stream
    # computes its own reference for the part it replayed)
    k=$("$py" -c 'import json, sys
r = json.loads(open(sys.argv[1]).readlines()[-1])
print(r.get("stopped_at_keyframe") or "")' "$work/$ds.isam2.runs.jsonl")
    if [ -n "$k" ]; then
      note "$ds: iSAM2 stopped after $k keyframes: vfslam-solve of that part"
      "$py" - "$g" "$k" "$work/$ds.isam2.prefix.g2o" <<'EOF'
import sys
src, k, dst = sys.argv[1], int(sys.argv[2]), sys.argv[3]
vertex, edge = ("VERTEX_SE2", "VERTEX2"), ("EDGE_SE2", "EDGE2")
lines = open(src).read().splitlines()
ids = set()
for l in lines:  # the ids of isam2.py's read_graph: vertices and edge ends (vfslam-sim writes no
    t = l.split()  # VERTEX lines)
    if t and t[0] in vertex:
        ids.add(int(t[1]))
    elif t and t[0] in edge:
        ids.update((int(t[1]), int(t[2])))
keep = set(sorted(ids)[:k])  # the keyframes iSAM2 replayed: the first k in ascending id
with open(dst, "w") as f:
    for l in lines:
        t = l.split()
        if t and ((t[0] in vertex and int(t[1]) in keep) or
                  (t[0] in edge and int(t[1]) in keep and int(t[2]) in keep)):
            f.write(l + "\n")
EOF
      run "$work/$ds.isam2.prefix.log" "$build/bin/vfslam-solve" "$work/$ds.isam2.prefix.g2o" \
        --stats
      grep '^{' "$work/$ds.isam2.prefix.log" | tail -n 1 >"$work/$ds.isam2.prefix.json"
    fi
  done
  load_after=$(cut -d' ' -f1-3 /proc/loadavg)
  head=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
  lib=$(git log -1 --format=%h -- src include 2>/dev/null || echo unknown)
  git diff --quiet HEAD -- src include 2>/dev/null || lib="$lib + uncommitted changes"
  machine="$(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'),\
 load average $load_before before and $load_after after, $(date -u '+%Y-%m-%d %H:%M UTC'),\
 tools at commit $head, library (src/, include/) as of commit $lib,\
 GTSAM $("$py" -c 'from importlib.metadata import version; print(version("gtsam"))')"
  echo "$machine" >"$work/machine.txt"
  report
  cat "$out"
  exit 0
fi

load_before=$(cut -d' ' -f1-3 /proc/loadavg)
policies="loop-closure every-n budget on-demand"
# Round robin: every configuration once per round, so that vfslam and iSAM2 see the same load.
for k in $(seq 1 "$runs"); do
  for ds in $public; do
    g=$datasets/$ds.g2o
    [ -f "$g" ] || die "no $g (set --datasets or VFSLAM_DATASETS)"
    note "round $k of $runs: $ds: vfslam-stream (4 policies), GTSAM iSAM2 (CHOLESKY, QR)"
    for p in $policies; do
      once "$ds.vfslam.$p" "$build/bin/vfslam-stream" "$g" --policy "$p" --stats \
        -o "$work/$ds.vfslam.$p.g2o"
    done
    for f in CHOLESKY QR; do
      once "$ds.isam2.$f" "$py" bench/isam2.py "$g" --factorization "$f" -o "$work/$ds.isam2.$f.txt"
    done
  done
done
# the reported run of each configuration: the one with the median ms/keyframe
for f in "$work"/*.runs.jsonl; do
  "$py" - "$f" "${f%.runs.jsonl}.json" <<'EOF'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
ok = sorted((r for r in rows if "error" not in r), key=lambda r: r["ms_per_keyframe"])
if ok:
    best = dict(ok[(len(ok) - 1) // 2])
    best["runs_ms_per_keyframe"] = [r["ms_per_keyframe"] for r in ok]
    best["runs_cpu_ms_per_keyframe"] = sorted(r.get("cpu_ms_per_keyframe") for r in ok)
else:
    best = rows[-1]
open(sys.argv[2], "w").write(json.dumps(best) + "\n")
EOF
done
if [ "$check" = 1 ]; then
  for ds in $public; do
    for p in loop-closure budget; do
      note "$ds: vfslam-stream --policy $p --check"
      "$build/bin/vfslam-stream" "$datasets/$ds.g2o" --policy "$p" --stats --check \
        >"$work/$ds.check.$p.json" 2>"$work/$ds.check.$p.log" ||
        { tail -n 5 "$work/$ds.check.$p.log" >&2; die "--check run failed"; }
    done
  done
fi

# the heap of one solve against graph size: batch solves of simulated cities that grow with the
# drive (10 x 10 blocks per 1000 keyframes, so the revisit density stays the same)
for n in ${sizes//,/ }; do
  blocks=$("$py" -c "import math; print(max(2, round(10 * math.sqrt($n / 1000))))")
  note "simulated city of $n keyframes, $blocks x $blocks blocks: vfslam-solve --stats"
  run "$work/sim$n.log" "$build/bin/vfslam-sim" --keyframes "$n" --blocks "$blocks" --seed 1 \
    -o "$work/sim$n.g2o"
  run "$work/sim$n.solve.log" "$build/bin/vfslam-solve" "$work/sim$n.g2o" --stats
  grep '^{' "$work/sim$n.solve.log" >"$work/sim$n.solve.json"
done
load_after=$(cut -d' ' -f1-3 /proc/loadavg)

commit=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
git diff --quiet HEAD 2>/dev/null || commit="$commit + uncommitted changes"
machine="$(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//'),\
 load average $load_before before and $load_after after, $(date '+%Y-%m-%d %H:%M'),\
 commit $commit, GTSAM $("$py" -c 'from importlib.metadata import version; print(version("gtsam"))')"

"$py" - "$work" "$out" "$runs" "$machine" "$public" "$policies" "$sizes" "$check" <<'EOF'
import json, os, sys
work, out, runs, machine, public, policies, sizes, check = sys.argv[1:9]
public, policies, sizes = public.split(), policies.split(), sizes.split(",")


def load(name):
    p = os.path.join(work, name + ".json")
    if not os.path.exists(p):
        return None
    return json.loads(open(p).read().strip().splitlines()[-1])


def f(v, d=3):
    if v is None:
        return "–"
    if isinstance(v, str):
        return v
    return ("%%.%df" % d) % v


def lat(s):
    if not s or not s.get("count"):
        return "–"
    return "%s / %s / %s" % (f(s["p50_ms"], 2), f(s["p99_ms"], 2), f(s["max_ms"], 1))


L = []
L.append("# Streaming: vfslam-stream against GTSAM iSAM2\n")
L.append("Generated by `bench/stream.sh`: %s rounds, every configuration once per round (vfslam "
         "and iSAM2 interleaved, so both see the same machine load); the run with the median "
         "ms/keyframe is shown. Machine: %s.\n" % (runs, machine))
L.append("Replay order (both solvers): keyframes in ascending id, each edge right after the newer "
         "of its keyframes. **ms/keyframe** is the whole replay loop divided by the keyframes: "
         "for vfslam every `vfslam_add_*` call and every `vfslam_update()` (solves included); for "
         "iSAM2 `update()` + `calculateEstimate()` after every keyframe (building the Python "
         "factor objects is left out). **CPU ms/keyframe**: the same steps in process CPU time "
         "(less sensitive to other load on the machine than wall time). **Solve latency**: wall time of each `vfslam_update()` "
         "that solved. **Loop-closure latency**: from just before a keyframe's first loop closure "
         "is added to the end of the update that solved it (vfslam), or the iSAM2 step of a "
         "keyframe that brought a closure. Percentiles are nearest rank, p50 / p99 / max in ms. "
         "**chi2 stream** is the g2o objective at the poses the stream ends with (the last "
         "streaming solve plus odometry-propagated keyframes after it); **batch** is a fresh "
         "`vfslam_file_load` + `vfslam_solve` of the same file.\n")
for ds in public:
    L.append("\n## %s\n" % ds)
    L.append("| solver | policy | solves (warm) | ms/keyframe | CPU ms/keyframe | "
             "solve latency p50 / p99 / max | loop-closure latency p50 / p99 / max | chi2 stream | "
             "chi2 stream / batch | heap peak of a solve |")
    L.append("|---|---|---|---|---|---|---|---|---|---|")
    batch = None
    for p in policies:
        r = load("%s.vfslam.%s" % (ds, p))
        if r is None:
            continue
        if "error" in r:
            L.append("| vfslam | %s | failed: %s | | | | | | | |" % (p, r["error"]))
            continue
        batch = r["chi2_batch"]
        pol = p + (" (N=%d)" % r["every_n"] if p == "every-n" else "") + \
            (" (%g ms)" % r["budget_ms"] if p == "budget" else "")
        L.append("| vfslam | %s | %d (%d) | %s | %s | %s | %s | %s | %s | %.2f MB |" % (
            pol, r["solves"], r["warm_starts"], f(r["ms_per_keyframe"]),
            f(r.get("cpu_ms_per_keyframe")), lat(r["latency"]),
            lat(r["loop_closure_latency"]), f(r["chi2_stream"], 4),
            f(r["chi2_stream"] / r["chi2_batch"], 6), r["solve_heap_peak_bytes_max"] / 1e6))
    for fac in ("CHOLESKY", "QR"):
        r = load("%s.isam2.%s" % (ds, fac))
        if r is None:
            continue
        if "error" in r:
            L.append("| GTSAM iSAM2 %s | every keyframe | failed at keyframe %s: %s | | | | | | | |"
                     % (fac.lower(), r.get("failed_at_keyframe", "?"), r["error"]))
            continue
        L.append("| GTSAM iSAM2 %s | every keyframe | %d | %s | %s | %s | %s | %s | %s | |" % (
            fac.lower(), r["keyframes"], f(r["ms_per_keyframe"]),
            f(r.get("cpu_ms_per_keyframe")), lat(r["step"]),
            lat(r["loop_closure_latency"]), f(r["chi2_final"], 4),
            f(r["chi2_final"] / batch, 6) if batch else "–"))
    lc = load("%s.vfslam.loop-closure" % ds)
    isam = [x for x in (load("%s.isam2.CHOLESKY" % ds), load("%s.isam2.QR" % ds))
            if x and "error" not in x]
    if lc and "error" not in lc and isam:
        best = min(isam, key=lambda x: x["ms_per_keyframe"])
        L.append("\nTarget, solve on every loop closure: vfslam %.3f ms/keyframe against iSAM2 "
                 "(%s) %.3f ms/keyframe: **%s** (%.2fx; in CPU time %.3f against %.3f, %.2fx). "
                 "Final chi2 %.6g against batch %.6g (%.7fx): **%s**. Loop-closure latency p99 "
                 "%.2f ms (iSAM2 %.2f ms)."
                 % (lc["ms_per_keyframe"], best["factorization"].split(".")[-1].lower(),
                    best["ms_per_keyframe"],
                    "met" if lc["ms_per_keyframe"] <= best["ms_per_keyframe"] else "not met",
                    lc["ms_per_keyframe"] / best["ms_per_keyframe"],
                    lc["cpu_ms_per_keyframe"], best["cpu_ms_per_keyframe"],
                    lc["cpu_ms_per_keyframe"] / best["cpu_ms_per_keyframe"], lc["chi2_stream"],
                    lc["chi2_batch"], lc["chi2_stream"] / lc["chi2_batch"],
                    "met" if lc["chi2_stream"] <= 1.001 * lc["chi2_batch"] else "not met",
                    lc["loop_closure_latency"]["p99_ms"],
                    best["loop_closure_latency"]["p99_ms"]))
        L.append("All runs, ms/keyframe (CPU ms/keyframe): vfslam loop-closure %s (%s); iSAM2 %s "
                 "%s (%s)." % (
                     ", ".join(f(x) for x in lc.get("runs_ms_per_keyframe", [])),
                     ", ".join(f(x) for x in lc.get("runs_cpu_ms_per_keyframe", [])),
                     best["factorization"].split(".")[-1].lower(),
                     ", ".join(f(x) for x in best.get("runs_ms_per_keyframe", [])),
                     ", ".join(f(x) for x in best.get("runs_cpu_ms_per_keyframe", []))))
    if lc and "error" not in lc:
        L.append("\nWhere a vfslam solve goes (loop-closure, all solves): linear stage %.0f ms "
                 "(cold starts only), polish %.0f ms, %d Gauss-Newton iterations in %d solves; "
                 "warm-started solve latency %s, cold %s."
                 % (lc["solve_ms_linear"], lc["solve_ms_polish"], lc["gn_iterations"],
                    lc["solves"], lat(lc["latency_warm"]), lat(lc["latency_cold"])))
    bu = load("%s.vfslam.budget" % ds)
    if bu and "error" not in bu:
        L.append("Budget policy (%g ms on the polish): slowest polish %.1f ms, slowest linear "
                 "stage %.1f ms, %d of %d solves' polish over the budget."
                 % (bu["budget_ms"], bu["solve_polish_max_ms"], bu["solve_linear_max_ms"],
                    bu["solves_polish_over_budget"], bu["solves"]))
    if check == "1":
        for p in ("loop-closure", "budget"):
            c = load("%s.check.%s" % (ds, p))
            if c:
                L.append("\n`--check`, %s: at each of the %d streaming solves a twin handle was "
                         "solved from scratch on the same graph; worst streaming / batch chi2 "
                         "%.10f (keyframe %d), %d solves above batch by more than 1e-6 relative."
                         % (p, c["solves"], c["check_worst_chi2_ratio"],
                            c["check_worst_keyframe"], c["check_worse_solves"]))

L.append("\n## Heap of one solve against graph size\n")
L.append("`vfslam-solve --stats` (method full, batch) on simulated cities (`vfslam-sim --seed 1 "
         "--blocks B`, B = 10 sqrt(keyframes / 1000): the city grows with the drive, so the "
         "revisit density stays that of the default 1000-keyframe city): "
         "`solve_heap_peak_bytes` is everything the solve allocates on the heap (CSparse's "
         "symbolic analyses and factors, the decoupled stage's A' and A'A, the polish's normal "
         "equations), measured by the heap meter linked into the tool; the arena is the caller's "
         "buffer (`vfslam_required_bytes`), allocated once before the stream.\n")
L.append("| keyframes | edges | solve heap peak | per keyframe | CSparse factor (qr_bytes) | "
         "arena | solve ms |")
L.append("|---|---|---|---|---|---|---|")
for n in sizes:
    r = load("sim%s.solve" % n)
    if r:
        L.append("| %d | %d | %.2f MB | %.0f B | %.2f MB | %.2f MB | %.1f |" % (
            r["poses"], r["edges"], r["solve_heap_peak_bytes"] / 1e6,
            r["solve_heap_peak_bytes"] / r["poses"], r["qr_bytes"] / 1e6,
            r["arena_bytes"] / 1e6, r["solve_ms"]))
open(out, "w").write("\n".join(L) + "\n")
EOF
cat "$out"
