#!/usr/bin/env bash
# bench/stream.sh: the streaming benchmark of issue #7.  vfslam-stream replays intel and manhattan
# keyframe by keyframe with every solve policy; bench/isam2.py replays the same files in the same
# order through GTSAM iSAM2 (update + calculateEstimate after every keyframe), in the same run.
# Writes bench/results/stream.md and prints it.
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
environment: VFSLAM_PEERS_VENV (default ~/.cache/vfslam-peers, else ../peers-venv if it exists),
             VFSLAM_BUILD_DIR (default build), VFSLAM_CMAKE_ARGS (extra cmake -D options)
EOF
}

die() { echo "bench/stream.sh: error: $*" >&2; exit 1; }
note() { echo "bench/stream.sh: $*" >&2; }
trap 'die "line $LINENO failed: $BASH_COMMAND"' ERR
abspath() { (cd "$(dirname "$1")" 2>/dev/null && echo "$PWD/$(basename "$1")") || echo "$1"; }

quick=0 runs="" datasets="" check=1 sizes=""
while [ $# -gt 0 ]; do
  case $1 in
    --quick) quick=1 ;;
    --runs) runs=${2:?--runs needs a value}; shift ;;
    --datasets) datasets=$(abspath "${2:?--datasets needs a value}"); shift ;;
    --no-check) check=0 ;;
    --sizes) sizes=${2:?--sizes needs a value}; shift ;;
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

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
datasets=${datasets:-${VFSLAM_DATASETS:-../shared/datasets}}
build=${VFSLAM_BUILD_DIR:-build}
work=$build/stream-bench
out=bench/results/stream.md
rm -rf "$work"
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
