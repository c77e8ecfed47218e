#!/usr/bin/env python3
"""GTSAM iSAM2 replay of a 2-D g2o pose graph in the keyframe order of vfslam-stream.

usage: isam2.py GRAPH.g2o [-o POSES.txt] [--factorization CHOLESKY|QR] [--prior-sigma S]
                 [--relinearize-threshold T] [--relinearize-skip K] [--newest-only]
                 [--trace FILE] [--time-limit SECONDS]

Keyframes in ascending id order (the first gets a prior, sigma 1e-6, at the origin: vfslam's
gauge); each EDGE_SE2 / EDGE2 released right after the newer of its two keyframes, as
examples/stream.c does.  After every keyframe: one ISAM2.update() with the new factors and the new
keyframe's initial value, then ISAM2.calculateEstimate().  The initial value is the newest
estimate of an already added neighbour composed with the connecting edge (odometry when there is
one), identity when the keyframe has no edge yet.

--newest-only (issue 16's comparison: a robot asks for its newest pose): after each update only
ISAM2.calculateEstimatePose2(newest key), which back-substitutes what the update changed and
reads one pose, instead of the whole estimate.  The initial value of the next keyframe then comes
from the poses read so far, or from calculateEstimatePose2(neighbour) outside the timed step when
the neighbour's pose was never read (a closure-only neighbour).  The final chi2 is computed from
one calculateEstimate() after the replay, not timed.

--trace FILE writes one CSV line per keyframe with the columns of vfslam-stream --trace (solved is
always 1: iSAM2 updates at every keyframe; gn_iterations is empty; start is "incremental") and the
variables the update relinearized.  --time-limit stops the replay after the step in which the
replay loop's wall time (building included) passed the limit: the JSON says so and where, and chi2_final is then over the
edges replayed so far.  The JSON also has the step times of closure and odometry-only keyframes
and the mean step per tenth of the file's keyframes (the tenths of vfslam-stream).

Timed per keyframe with time.perf_counter(): "step" = update + calculateEstimate (what a robot
waits for before it has corrected poses); building the Python factor objects is timed apart
("build") and left out of the comparison; cpu_ms_per_keyframe is the steps' time.process_time().
Prints one JSON line: keyframes, edges, loop closures, total_ms / ms_per_keyframe (step only and
with build), step and loop-closure-step percentiles (nearest rank), final chi2 (the g2o
objective, angle wrapped, computed here at the final estimate) and the GTSAM parameters.  -o writes "id x y theta" lines.  When GTSAM throws (CHOLESKY meets an
indeterminate system on manhattan), the JSON line has "error" and "failed_at_keyframe" and the
exit status is 1.
"""
import argparse, json, math, sys, time

import numpy as np
import gtsam


def read_graph(path):
    """ids (sorted), and edges as (from, to, dx, dy, dtheta, W 3x3) in file order."""
    ids, edges = set(), []
    for line in open(path):
        t = line.split("#", 1)[0].split()
        if not t:
            continue
        if t[0] in ("VERTEX_SE2", "VERTEX2"):
            ids.add(int(t[1]))
        elif t[0] in ("EDGE_SE2", "EDGE2"):
            i, j = int(t[1]), int(t[2])
            v = list(map(float, t[3:12]))
            if t[0] == "EDGE_SE2":  # I11 I12 I13 I22 I23 I33
                a11, a12, a13, a22, a23, a33 = v[3:9]
            else:                   # TORO: I11 I12 I22 I33 I13 I23
                a11, a12, a22, a33, a13, a23 = v[3:9]
            W = np.array([[a11, a12, a13], [a12, a22, a23], [a13, a23, a33]])
            edges.append((i, j, v[0], v[1], v[2], W))
            ids.update((i, j))
    return sorted(ids), edges


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def g2o_chi2(P, edges):
    """sum e' W e, e = t2v(Z^-1 Xi^-1 Xj), angle wrapped (the g2o objective)."""
    total = 0.0
    for i, j, dx, dy, dth, W in edges:
        xi, yi, ti = P[i]
        xj, yj, tj = P[j]
        c, s = math.cos(ti), math.sin(ti)
        rx, ry = c * (xj - xi) + s * (yj - yi), -s * (xj - xi) + c * (yj - yi)
        cz, sz = math.cos(dth), math.sin(dth)
        ex, ey = cz * (rx - dx) + sz * (ry - dy), -sz * (rx - dx) + cz * (ry - dy)
        e = np.array([ex, ey, wrap(tj - ti - dth)])
        total += float(e @ W @ e)
    return total


def pct(v, q):
    """Nearest-rank percentile of a list, None when empty."""
    if not v:
        return None
    s = sorted(v)
    return s[max(1, math.ceil(q * len(s))) - 1]


def summary(v):
    return {"count": len(v), "p50_ms": pct(v, 0.50), "p99_ms": pct(v, 0.99),
            "max_ms": max(v) if v else None, "mean_ms": (sum(v) / len(v)) if v else None}


def tenth_means(values, flags, n_ids):
    """Mean of values[k] per tenth of n_ids keyframes (only where flags[k]); None when empty."""
    sums, counts = [0.0] * 10, [0] * 10
    for k, (v, f) in enumerate(zip(values, flags)):
        if f:
            t = k * 10 // n_ids
            sums[t] += v
            counts[t] += 1
    return [sums[t] / counts[t] if counts[t] else None for t in range(10)]


def max_rss_bytes():
    """Peak resident set of this process (Python, GTSAM and the graph): not a solve heap."""
    try:
        import resource
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    except Exception:
        return None


def gtsam_version():
    try:
        from importlib.metadata import version
        return version("gtsam")
    except Exception:  # not installed as a distribution
        return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("graph")
    ap.add_argument("-o", dest="out")
    ap.add_argument("--relinearize-threshold", type=float, default=None,
                    help="ISAM2Params.relinearizeThreshold (default: GTSAM's, 0.1)")
    ap.add_argument("--relinearize-skip", type=int, default=None,
                    help="ISAM2Params.relinearizeSkip (default: GTSAM's, 10)")
    ap.add_argument("--factorization", choices=["CHOLESKY", "QR"], default=None,
                    help="ISAM2Params.factorization (default: GTSAM's, CHOLESKY)")
    ap.add_argument("--prior-sigma", type=float, default=1e-6,
                    help="sigma of the gauge prior on the first keyframe (default 1e-6)")
    ap.add_argument("--newest-only", action="store_true",
                    help="after each update read only the newest pose, not the whole estimate")
    ap.add_argument("--trace", help="write one CSV line per keyframe")
    ap.add_argument("--time-limit", type=float, default=None,
                    help="stop the replay once the steps' wall time passes SECONDS")
    a = ap.parse_args()
    if a.time_limit is not None and not a.time_limit > 0:
        ap.error("--time-limit must be positive")

    ids, edges = read_graph(a.graph)
    pos = {n: k for k, n in enumerate(ids)}
    release = [[] for _ in ids]
    for e in edges:
        release[max(pos[e[0]], pos[e[1]])].append(e)

    params = gtsam.ISAM2Params()
    if a.relinearize_threshold is not None:
        params.setRelinearizeThreshold(a.relinearize_threshold)
    if a.relinearize_skip is not None:
        params.relinearizeSkip = a.relinearize_skip
    if a.factorization is not None:
        params.setFactorization(a.factorization)
    isam = gtsam.ISAM2(params)
    prior_noise = gtsam.noiseModel.Isotropic.Sigma(3, a.prior_sigma)

    step_ms, build_ms, closure_ms, cpu_ms = [], [], [], 0.0
    step_cpu, is_closure, relinearized = [], [], []
    closures = 0
    est = gtsam.Values()
    known = {}  # --newest-only: the poses read so far (each keyframe's when it was the newest)
    t_start = time.perf_counter()
    stopped_early = False
    for k, node in enumerate(ids):
        tb = time.perf_counter()
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        init, has_closure = None, False
        if k == 0:
            graph.add(gtsam.PriorFactorPose2(node, gtsam.Pose2(), prior_noise))
            init = gtsam.Pose2()
        for i, j, dx, dy, dth, W in release[k]:
            z = gtsam.Pose2(dx, dy, dth)
            graph.add(gtsam.BetweenFactorPose2(i, j, z, gtsam.noiseModel.Gaussian.Information(W)))
            if abs(pos[i] - pos[j]) != 1:
                has_closure = True
                closures += 1
            other = i if j == node else j
            if other == node or not (init is None or abs(pos[other] - k) == 1):
                continue
            if a.newest_only:
                if other not in known:  # never read as the newest: ask (not timed, like building)
                    known[other] = isam.calculateEstimatePose2(other)
                x = known[other]
            elif est.exists(other):
                x = est.atPose2(other)
            else:
                continue
            # prefer the odometry neighbour; compose along the edge in its direction
            init = x.compose(z) if j == node else x.compose(z.inverse())
        values.insert(node, init if init is not None else gtsam.Pose2())
        c0 = time.process_time()
        t0 = time.perf_counter()
        try:
            res = isam.update(graph, values)
            if a.newest_only:
                known[node] = isam.calculateEstimatePose2(node)
            else:
                est = isam.calculateEstimate()
        except RuntimeError as ex:  # e.g. IndeterminateLinearSystemException
            msg = " ".join(str(ex).split())
            print(json.dumps({"file": a.graph, "solver": "gtsam_isam2",
                              "factorization": str(params.getFactorization()),
                              "failed_at_keyframe": node, "error": msg[:200]}))
            return 1
        t1 = time.perf_counter()
        c1 = time.process_time()
        cpu_ms += (c1 - c0) * 1e3
        step_ms.append((t1 - t0) * 1e3)
        step_cpu.append((c1 - c0) * 1e3)
        build_ms.append((t0 - tb) * 1e3)
        is_closure.append(has_closure)
        relinearized.append(res.getVariablesRelinearized())
        if has_closure:
            closure_ms.append((t1 - t0) * 1e3)
        # the loop's wall time, building included: what vfslam-stream's limit counts
        if (a.time_limit is not None and k + 1 < len(ids)
                and time.perf_counter() - t_start > a.time_limit):
            stopped_early = True
            break

    replayed = len(step_ms)
    ids_done = ids[:replayed]
    edges_done = [e for e in edges if max(pos[e[0]], pos[e[1]]) < replayed]
    if a.newest_only:
        est = isam.calculateEstimate()  # after the replay, for chi2 and -o only

    P = {n: (est.atPose2(n).x(), est.atPose2(n).y(), est.atPose2(n).theta()) for n in ids_done}
    if a.out:
        with open(a.out, "w") as f:
            for n in ids_done:
                f.write("%d %.17g %.17g %.17g\n" % (n, *P[n]))
    if a.trace:
        with open(a.trace, "w") as f:
            f.write("index,keyframe_id,closure,solved,wall_ms,cpu_ms,gn_iterations,start,"
                    "relinearized\n")
            for k in range(replayed):
                f.write("%d,%d,%d,1,%.6f,%.6f,,incremental,%d\n" % (
                    k, ids[k], is_closure[k], step_ms[k], step_cpu[k], relinearized[k]))
    total = sum(step_ms)
    tenth = tenth_means(step_ms, [True] * replayed, len(ids))
    print(json.dumps({
        "file": a.graph, "solver": "gtsam_isam2", "keyframes": len(ids), "edges": len(edges),
        "loop_closures": closures, "closure_keyframes": len(closure_ms),
        "total_ms": total, "ms_per_keyframe": total / replayed,
        "cpu_ms_per_keyframe": cpu_ms / replayed,
        "loop_ms": (time.perf_counter() - t_start) * 1e3,
        "build_ms": sum(build_ms), "ms_per_keyframe_with_build": (total + sum(build_ms)) / replayed,
        "step": summary(step_ms), "loop_closure_latency": summary(closure_ms),
        "step_closure": summary(closure_ms),
        "step_odometry": summary([v for v, c in zip(step_ms, is_closure) if not c]),
        "step_tenth_mean_ms": tenth,
        "step_closure_tenth_mean_ms": tenth_means(step_ms, is_closure, len(ids)),
        "step_cpu_tenth_mean_ms": tenth_means(step_cpu, [True] * replayed, len(ids)),
        "step_tenth_ratio_last_second": tenth[9] / tenth[1] if tenth[9] and tenth[1] else None,
        "newest_only": a.newest_only, "keyframes_replayed": replayed,
        "stopped_early": stopped_early,
        "stopped_at_keyframe": replayed if stopped_early else None,
        "stopped_at_keyframe_id": ids[replayed] if stopped_early else None,
        "time_limit_s": a.time_limit, "edges_replayed": len(edges_done),
        "chi2_scope": "replayed" if stopped_early else "file",
        "max_rss_bytes": max_rss_bytes(),
        "chi2_final": g2o_chi2(P, edges_done),
        "relinearize_threshold": a.relinearize_threshold if a.relinearize_threshold is not None
        else "default (0.1)",
        "relinearize_skip": params.relinearizeSkip,
        "factorization": str(params.getFactorization()), "gtsam": gtsam_version(),
    }))


if __name__ == "__main__":
    sys.exit(main())
