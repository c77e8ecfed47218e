#!/usr/bin/env python3
"""bench/gps.py: score the GPS benchmark that bench/gps.sh ran (issue #5), against a GTSAM reference.

usage: gps.py --work DIR --seeds 1,2,3,4,5 --md OUT.md [--runs K] [--machine TEXT] [--date D]
              [--commit C] [--commands TEXT]

DIR/s<seed>/ holds what bench/gps.sh wrote for one simulated drive:
  gps.g2o, nogps.g2o (GPS_FIX lines removed), truth.txt ("id x y theta");
  <method>.<gps|nogps>.json  vfslam-solve --stats lines, one per timed run;
  <method>.<gps|nogps>.g2o   its poses (VERTEX_SE2, local frame: gauge node at the origin);
  <method>.gps.geo           its east/north poses (vfslam-solve --geo: id east north heading lat lon).

For every drive this script
  * scores each vfslam estimate: ATE against the truth (RMS position error after the best rigid 2-D
    alignment, no scale), median solve_ms;
  * builds the reference: GTSAM Levenberg-Marquardt on BetweenFactorPose2 (information from the
    file) plus one PoseTranslationPrior2D per fix (sigma from the file), the fixes converted from
    WGS84 latitude/longitude to east/north in the tangent plane at the first GPS_FIX (exact, through
    ECEF), started from (a) the odometry chain placed on the fixes by the best weighted rigid fit and
    (b) vfslam full's east/north estimate; the start with the lower final GTSAM error wins;
  * evaluates one objective for everybody: f = sum e' Omega e over edges (g2o error t2v(Z^-1 Xi^-1
    Xj), angle wrapped) + sum |p_i - g|^2 / sigma^2 over fixes, in east/north.  That is what
    vfslam full minimises.  GTSAM's BetweenFactorPose2 minimises the SE(2)-log version of the edge
    error, whose optimum sits slightly above the g2o one; so the optimum of f itself is also found
    (GTSAM LM on CustomFactor edges with the g2o error and analytic Jacobians, plus the same GPS
    priors, started from the reference), and vfslam's f is compared with both.
It writes the Markdown report to --md, prints it, and exits 3 if a target of the issue is missed (1 or 2: an error).
"""
import argparse, json, math, os, statistics, sys, time
import numpy as np
import gtsam
from importlib import metadata

MAX_ITER, REL_TOL, ABS_TOL = 200, 1e-10, 1e-12
METHODS = ("seed", "decoupled", "full")
OBJ_TOL = 1e-6          # vfslam full's f against the optimum of f, relative
ATE_GPS_FACTOR = 0.15   # full with GPS <= 0.15 x full without
ATE_REF_TOL = 0.10      # full within 10 % of the reference
GN_CAP = 20             # vfslam_config_default's gn_max_iterations: a run that used them all is flagged


# ------------------------------------------------------------------------- files
def read_graph(path):
    """Edges (I, J ids; Z (m,3); W (m,3,3)) and fixes in file order: (id, kind, a, b, std)."""
    edges, fixes = [], []
    for line in open(path):
        t = line.split()
        if not t:
            continue
        if t[0] == "EDGE_SE2":
            edges.append([float(v) for v in t[1:12]])
        elif t[0] in ("GPS_FIX", "GPS_LOCAL"):
            fixes.append((int(t[1]), t[0], float(t[2]), float(t[3]), float(t[4])))
    E = np.array(edges, dtype=float)
    I, J = E[:, 0].astype(np.int64), E[:, 1].astype(np.int64)
    W = E[:, [5, 6, 7, 6, 8, 9, 7, 9, 10]].reshape(-1, 3, 3)
    return I, J, E[:, 2:5].copy(), W, fixes


def read_poses(path, kind):
    """{id: (x, y, theta)} from VERTEX_SE2 lines (kind 'g2o'), 'id x y theta' lines ('truth') or
    'id east north heading lat lon' lines ('geo')."""
    out = {}
    for line in open(path):
        t = line.split()
        if not t or t[0].startswith("#"):
            continue
        if kind == "g2o":
            if t[0] != "VERTEX_SE2":
                continue
            t = t[1:]
        out[int(t[0])] = (float(t[1]), float(t[2]), float(t[3]))
    return out


def json_lines(path):
    return [json.loads(l) for l in open(path) if l.strip().startswith("{")]


# ------------------------------------------------------------------------- geodesy
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


def ecef(lat_deg, lon_deg, h=0.0):
    la, lo = math.radians(lat_deg), math.radians(lon_deg)
    n = WGS84_A / math.sqrt(1.0 - WGS84_E2 * math.sin(la) ** 2)
    return np.array([(n + h) * math.cos(la) * math.cos(lo), (n + h) * math.cos(la) * math.sin(lo),
                     (n * (1.0 - WGS84_E2) + h) * math.sin(la)])


def enu(lat0, lon0, lat, lon):
    """East/north of (lat, lon, h = 0) in the tangent plane at (lat0, lon0, h = 0): what
    GeographicLib's LocalCartesian(lat0, lon0, 0).Forward(lat, lon, 0) gives as x, y."""
    d = ecef(lat, lon) - ecef(lat0, lon0)
    la, lo = math.radians(lat0), math.radians(lon0)
    east = -math.sin(lo) * d[0] + math.cos(lo) * d[1]
    north = (-math.sin(la) * math.cos(lo) * d[0] - math.sin(la) * math.sin(lo) * d[1]
             + math.cos(la) * d[2])
    return east, north


def fixes_enu(fixes):
    """(ids, (k,2) east/north, sigmas): GPS_FIX about the first GPS_FIX, GPS_LOCAL as given."""
    geo = [f for f in fixes if f[1] == "GPS_FIX"]
    lat0, lon0 = (geo[0][2], geo[0][3]) if geo else (0.0, 0.0)
    ids, P, S = [], [], []
    for nid, kind, a, b, s in fixes:
        ids.append(nid)
        P.append(enu(lat0, lon0, a, b) if kind == "GPS_FIX" else (a, b))
        S.append(s)
    return np.array(ids, dtype=np.int64), np.array(P, dtype=float), np.array(S, dtype=float)


# ------------------------------------------------------------------------- objective, ATE
def wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def as_array(poses, ids):
    return np.array([poses[i] for i in ids], dtype=float)


def edge_chi2(X, idx, I, J, Z, W):
    """sum e' Omega e, e = t2v(Z^-1 Xi^-1 Xj) with the angle wrapped (g2o); X rows by idx[id]."""
    a, b = X[[idx[i] for i in I]], X[[idx[j] for j in J]]
    dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    tx, ty = c * dx + s * dy - Z[:, 0], -s * dx + c * dy - Z[:, 1]
    cz, sz = np.cos(Z[:, 2]), np.sin(Z[:, 2])
    e = np.stack([cz * tx + sz * ty, -sz * tx + cz * ty, wrap(b[:, 2] - a[:, 2] - Z[:, 2])], axis=1)
    return float(np.einsum("ki,kij,kj->", e, W, e))


def gps_sq(X, idx, gids, G, S):
    P = X[[idx[i] for i in gids], :2]
    return float(np.sum(np.sum((P - G) ** 2, axis=1) / S ** 2))


def ate(est, truth):
    """RMS position error after the best rigid 2-D alignment of est onto truth (common ids)."""
    ids = sorted(set(est) & set(truth))
    A, B = as_array(est, ids)[:, :2], as_array(truth, ids)[:, :2]
    a, b = A - A.mean(axis=0), B - B.mean(axis=0)
    rot = math.atan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    c, s = math.cos(rot), math.sin(rot)
    r = np.stack([c * a[:, 0] - s * a[:, 1], s * a[:, 0] + c * a[:, 1]], axis=1) - b
    return float(math.sqrt(np.mean(np.sum(r * r, axis=1)))), len(ids)


def place_on_fixes(X, idx, gids, G, S):
    """X moved by the rigid motion that best fits its fixed nodes to the fixes (weights 1/sigma^2)."""
    w = 1.0 / S ** 2
    P = X[[idx[i] for i in gids], :2]
    pm, gm = (w[:, None] * P).sum(0) / w.sum(), (w[:, None] * G).sum(0) / w.sum()
    p, g = P - pm, G - gm
    rot = math.atan2(np.sum(w * (p[:, 0] * g[:, 1] - p[:, 1] * g[:, 0])), np.sum(w * (p[:, 0] * g[:, 0] + p[:, 1] * g[:, 1])))
    c, s = math.cos(rot), math.sin(rot)
    q = X[:, :2] - pm
    out = np.empty_like(X)
    out[:, 0] = c * q[:, 0] - s * q[:, 1] + gm[0]
    out[:, 1] = s * q[:, 0] + c * q[:, 1] + gm[1]
    out[:, 2] = wrap(X[:, 2] + rot)
    return out


def odometry_chain(ids, I, J, Z):
    """Compose the first edge between consecutive ids, from the identity at the smallest id."""
    rel = {}
    for i, j, z in zip(I, J, Z):
        rel.setdefault((int(i), int(j)), z)
    X = np.zeros((len(ids), 3))
    for k in range(1, len(ids)):
        a, b = int(ids[k - 1]), int(ids[k])
        p = gtsam.Pose2(*X[k - 1])
        if (a, b) in rel:
            q = p.compose(gtsam.Pose2(*rel[(a, b)]))
        elif (b, a) in rel:
            q = p.compose(gtsam.Pose2(*rel[(b, a)]).inverse())
        else:
            raise SystemExit(f"gps.py: no edge between consecutive ids {a} and {b}")
        X[k] = (q.x(), q.y(), q.theta())
    return X


# ------------------------------------------------------------------------- GTSAM
def gps_factors(graph, gids, G, S):
    for nid, g, s in zip(gids, G, S):
        graph.add(gtsam.PoseTranslationPrior2D(int(nid), np.array(g), gtsam.noiseModel.Isotropic.Sigma(2, float(s))))


def between_graph(I, J, Z, W, gids, G, S):
    graph = gtsam.NonlinearFactorGraph()
    for i, j, z, w in zip(I, J, Z, W):
        graph.add(gtsam.BetweenFactorPose2(int(i), int(j), gtsam.Pose2(*z), gtsam.noiseModel.Gaussian.Information(w)))
    gps_factors(graph, gids, G, S)
    return graph


def g2o_edge_factor(i, j, z, w):
    """e = t2v(Z^-1 Xi^-1 Xj) (angle wrapped) with Jacobians for X <- X Exp(xi) (GTSAM's Pose2
    retraction to first order): d e / d xi_j = diag(R(theta_e), 1),
    d e / d xi_i = [-Rz' | -Rz' S t_d ; 0 0 -1], t_d = Ri' (tj - ti), S = [0 -1; 1 0]."""
    cz, sz, tzx, tzy, thz = math.cos(z[2]), math.sin(z[2]), z[0], z[1], z[2]

    def error(this, values, H):
        a, b = values.atPose2(i), values.atPose2(j)
        c, s = math.cos(a.theta()), math.sin(a.theta())
        dx, dy = b.x() - a.x(), b.y() - a.y()
        tdx, tdy = c * dx + s * dy, -s * dx + c * dy
        ux, uy = tdx - tzx, tdy - tzy
        the = b.theta() - a.theta() - thz
        e = np.array([cz * ux + sz * uy, -sz * ux + cz * uy, (the + math.pi) % (2 * math.pi) - math.pi])
        if H is not None:
            ce, se = math.cos(the), math.sin(the)
            # -Rz' S t_d, S t_d = (-tdy, tdx)
            H[0] = np.array([[-cz, -sz, -(cz * -tdy + sz * tdx)],
                             [sz, -cz, -(-sz * -tdy + cz * tdx)],
                             [0.0, 0.0, -1.0]])
            H[1] = np.array([[ce, -se, 0.0], [se, ce, 0.0], [0.0, 0.0, 1.0]])
        return e

    return gtsam.CustomFactor(gtsam.noiseModel.Gaussian.Information(w), [int(i), int(j)], error)


def g2o_graph(I, J, Z, W, gids, G, S):
    graph = gtsam.NonlinearFactorGraph()
    for i, j, z, w in zip(I, J, Z, W):
        graph.add(g2o_edge_factor(int(i), int(j), z, w))
    gps_factors(graph, gids, G, S)
    return graph


def to_values(ids, X):
    v = gtsam.Values()
    for nid, x in zip(ids, X):
        v.insert(int(nid), gtsam.Pose2(*x))
    return v


def from_values(ids, v):
    return np.array([[p.x(), p.y(), p.theta()] for p in (v.atPose2(int(i)) for i in ids)])


def lm(graph, init):
    p = gtsam.LevenbergMarquardtParams()
    p.setMaxIterations(MAX_ITER)
    p.setRelativeErrorTol(REL_TOL)
    p.setAbsoluteErrorTol(ABS_TOL)
    opt = gtsam.LevenbergMarquardtOptimizer(graph, init, p)
    t0 = time.perf_counter()
    res = opt.optimize()
    return res, time.perf_counter() - t0, opt.iterations()


# ------------------------------------------------------------------------- one drive
def score_drive(d, runs):
    I, J, Z, W, fixes = read_graph(os.path.join(d, "gps.g2o"))
    ids = np.unique(np.concatenate([I, J]))
    idx = {int(n): k for k, n in enumerate(ids)}
    gids, G, S = fixes_enu(fixes)
    truth = read_poses(os.path.join(d, "truth.txt"), "truth")
    f_of = lambda X: edge_chi2(X, idx, I, J, Z, W) + gps_sq(X, idx, gids, G, S)
    r = {"nodes": len(ids), "edges": len(I), "fixes": len(gids), "vfslam": {}}

    for m in METHODS:
        for var in ("gps", "nogps"):
            stats = json_lines(os.path.join(d, f"{m}.{var}.json"))
            poses = read_poses(os.path.join(d, f"{m}.{var}.g2o"), "g2o")
            a, n = ate(poses, truth)
            X = as_array(poses, ids)
            e = {"ate": a, "ate_n": n, "ate_tool": stats[0].get("ate_truth_m"),
                 "solve_ms": statistics.median(s["solve_ms"] for s in stats), "runs": len(stats),
                 "chi2_tool": stats[0]["chi2"], "chi2_here": edge_chi2(X, idx, I, J, Z, W),
                 "iterations": stats[0]["iterations"], "georeferenced": stats[0].get("georeferenced")}
            geo = os.path.join(d, f"{m}.{var}.geo")
            if var == "gps" and os.path.exists(geo) and os.path.getsize(geo) > 0:
                Xe = as_array(read_poses(geo, "geo"), ids)
                e["f"] = f_of(Xe)
                e["edge_chi2_enu"] = edge_chi2(Xe, idx, I, J, Z, W)
                e["gps_sq"] = gps_sq(Xe, idx, gids, G, S)
                if m == "full":
                    r["full_enu"] = Xe
                    # our geodesy against the library's: its lat/lon of each fixed node, converted
                    # here, against its own east/north for that node
                    rows = {int(t[0]): t for t in map(str.split, open(geo)) if t}
                    geo0 = next(f for f in fixes if f[1] == "GPS_FIX") if any(f[1] == "GPS_FIX" for f in fixes) else None
                    if geo0 is not None and rows[int(gids[0])][4] != "nan":
                        err = 0.0
                        for nid in gids:
                            t = rows[int(nid)]
                            de, dn = enu(geo0[2], geo0[3], float(t[4]), float(t[5]))
                            err = max(err, math.hypot(de - float(t[1]), dn - float(t[2])))
                        r["geo_check_m"] = err
            r["vfslam"][(m, var)] = e

    # the reference: BetweenFactorPose2 + PoseTranslationPrior2D, two starts
    bgraph = between_graph(I, J, Z, W, gids, G, S)
    starts = {"odometry": place_on_fixes(odometry_chain(ids, I, J, Z), idx, gids, G, S)}
    if "full_enu" in r:
        starts["vfslam full"] = r["full_enu"]
    tried = {}
    for name, X0 in starts.items():
        res, sec, it = lm(bgraph, to_values(ids, X0))
        tried[name] = {"values": res, "s": sec, "iterations": it, "gtsam_error": bgraph.error(res)}
    best = min(tried, key=lambda k: tried[k]["gtsam_error"])
    # the reference's time is that of the standalone start (odometry): the other one starts at
    # vfslam's answer
    times = [tried["odometry"]["s"]]
    for _ in range(runs - 1):
        times.append(lm(bgraph, to_values(ids, starts["odometry"]))[1])
    Xr = from_values(ids, tried[best]["values"])
    r["ref"] = {"start": best, "s": statistics.median(times), "iterations": tried["odometry"]["iterations"],
                "ate": ate(dict(zip(ids.tolist(), map(tuple, Xr))), truth)[0], "f": f_of(Xr),
                "starts": {k: {"s": v["s"], "iterations": v["iterations"], "f": f_of(from_values(ids, v["values"]))}
                           for k, v in tried.items()}}

    # the optimum of f itself (g2o edge error), from the reference
    ggraph = g2o_graph(I, J, Z, W, gids, G, S)
    res, sec, it = lm(ggraph, tried[best]["values"])
    Xo = from_values(ids, res)
    r["opt"] = {"s": sec, "iterations": it, "f": f_of(Xo), "f_gtsam": 2.0 * ggraph.error(res),
                "ate": ate(dict(zip(ids.tolist(), map(tuple, Xo))), truth)[0]}

    # diagnosis when vfslam full missed the optimum: where does LM go from vfslam's other estimates
    # (decoupled is the start of vfslam's own polish)?
    fv = r["vfslam"][("full", "gps")].get("f", float("nan"))
    r["diag"] = {}
    if not abs(fv - r["opt"]["f"]) <= OBJ_TOL * r["opt"]["f"]:
        for m in ("decoupled", "seed"):
            geo = os.path.join(d, f"{m}.gps.geo")
            if os.path.exists(geo) and os.path.getsize(geo) > 0:
                X0 = as_array(read_poses(geo, "geo"), ids)
                res, sec, it = lm(bgraph, to_values(ids, X0))
                X = from_values(ids, res)
                r["diag"][m] = {"f0": f_of(X0), "f": f_of(X), "iterations": it,
                                "ate": ate(dict(zip(ids.tolist(), map(tuple, X))), truth)[0]}
    return r


# ------------------------------------------------------------------------- report
def fmt(x, spec=".3f"):
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def mean(xs):
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    return sum(xs) / len(xs) if xs else float("nan")


def report(args, results):
    seeds = sorted(results)
    V = lambda s, m, var: results[s]["vfslam"][(m, var)]
    L = [f"# GPS benchmark (issue #5), {args.date}", "",
         f"Machine: {args.machine}. Commit: {args.commit}. GTSAM {metadata.version('gtsam')}"
         f", numpy {np.__version__}, Python {sys.version.split()[0]}.", "",
         "Generated by `bench/gps.sh` (do not edit by hand); see the end of this file for the commands.", "",
         f"Drive: {args.drive}.", "",
         "ATE: RMS position error against the simulator's truth after the best rigid 2-D alignment "
         "(no scale), metres. \"no GPS\": the same file with its `GPS_FIX` lines removed. "
         "Reference: GTSAM LM, BetweenFactorPose2 + PoseTranslationPrior2D per fix, best of two starts. "
         f"Times: vfslam-solve `solve_ms` (median of {args.runs}; parsing excluded), the reference's "
         f"`optimize()` call from the odometry start (median of {args.runs}; graph building excluded).", ""]

    L += ["## ATE (m)", "",
          "| seed | no GPS: seed | no GPS: decoupled | no GPS: full | GPS: seed | GPS: decoupled | GPS: full | reference | full / reference | full / full no-GPS |",
          "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    rows = []
    for s in seeds:
        row = [V(s, "seed", "nogps")["ate"], V(s, "decoupled", "nogps")["ate"], V(s, "full", "nogps")["ate"],
               V(s, "seed", "gps")["ate"], V(s, "decoupled", "gps")["ate"], V(s, "full", "gps")["ate"],
               results[s]["ref"]["ate"]]
        row += [row[5] / row[6], row[5] / row[2]]
        rows.append(row)
        L.append(f"| {s} | " + " | ".join(fmt(x, ".3f") for x in row[:7]) + f" | {fmt(row[7], '.4f')} | {fmt(row[8], '.4f')} |")
    mrow = [mean([r[k] for r in rows]) for k in range(9)]
    L.append("| **mean** | " + " | ".join(fmt(x, ".3f") for x in mrow[:7]) + f" | {fmt(mrow[7], '.4f')} | {fmt(mrow[8], '.4f')} |")
    L += ["", "Ratios on the mean row are means of the per-seed ratios.", ""]
    same = all(abs(V(s, m, "nogps")["ate"] - V(s, "full", "nogps")["ate"]) <= 1e-6 * V(s, "full", "nogps")["ate"]
               for s in seeds for m in METHODS)
    if same:
        L += ["Without GPS every method returns the same map: with no loop closures the odometry chain "
              "is the optimum (edge χ² " + fmt(max(V(s, m, "nogps")["chi2_tool"] for s in seeds for m in METHODS), ".1e")
              + " at most), so the no-GPS ATE is the odometry's drift.", ""]
    bad = [s for s in seeds if abs(V(s, "full", "gps")["ate"] / results[s]["ref"]["ate"] - 1.0) > ATE_REF_TOL]
    for s in bad:
        e, ref, opt = V(s, "full", "gps"), results[s]["ref"], results[s]["opt"]
        L += [f"Seed {s}: vfslam full ends at f = {fmt(e.get('f'), '.1f')} against the optimum's {fmt(opt['f'], '.1f')} "
              f"({e['iterations']} Gauss-Newton iterations); GTSAM LM from vfslam's estimate ends at f = "
              f"{fmt(ref['starts'].get('vfslam full', {}).get('f'), '.1f')}, from the odometry at "
              f"{fmt(ref['starts']['odometry']['f'], '.1f')}: a different local minimum, not an unconverged solve."
              + "".join(f" GTSAM LM from vfslam's {m} estimate (f = {fmt(g['f0'], '.1f')}): f = {fmt(g['f'], '.1f')}, "
                        f"ATE {fmt(g['ate'], '.3f')} m in {g['iterations']} iterations."
                        for m, g in results[s]["diag"].items()), ""]

    L += ["## Time (ms)", "",
          "| seed | no GPS: seed | no GPS: decoupled | no GPS: full | GPS: seed | GPS: decoupled | GPS: full | full GN iterations | reference LM from odometry | its LM iterations | reference's best start |",
          "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|:---|"]
    trows = []
    for s in seeds:
        row = [V(s, m, var)["solve_ms"] for var in ("nogps", "gps") for m in METHODS] + [1e3 * results[s]["ref"]["s"]]
        trows.append(row)
        it = V(s, "full", "gps")["iterations"]
        L.append(f"| {s} | " + " | ".join(fmt(x, ".1f") for x in row[:6]) + f" | {it}{' (cap)' if it >= GN_CAP else ''} | "
                 f"{fmt(row[6], '.1f')} | {results[s]['ref']['iterations']} | {results[s]['ref']['start']} |")
    mt = [mean([r[k] for r in trows]) for k in range(7)]
    L.append("| **mean** | " + " | ".join(fmt(x, ".1f") for x in mt[:6]) + f" | | {fmt(mt[6], '.1f')} | | |")
    L += ["", "The reference runs GTSAM's C++ LM from Python (single-threaded wheel); its starts: "
          + "; ".join(f"seed {s}: " + ", ".join(f"{k} {1e3 * v['s']:.0f} ms / {v['iterations']} it / f {v['f']:.6f}"
                                                for k, v in results[s]["ref"]["starts"].items()) for s in seeds) + ".", ""]

    L += ["## Objective", "",
          "f = Σ eᵀΩe over the edges (g2o error, angle wrapped) + Σ |p − g|²/σ² over the fixes, at the "
          "east/north poses (vfslam: `vfslam-solve --geo`). \"optimum of f\": GTSAM LM on CustomFactor "
          "edges with the g2o error (analytic Jacobians) + the same GPS priors, from the reference. "
          "GTSAM's BetweenFactorPose2 minimises the SE(2)-log edge error instead, so its f can sit a little above.", "",
          "| seed | vfslam full f | its edge χ² (tool / here) | its GPS term | reference (BetweenFactorPose2) f | optimum of f | vfslam − optimum, relative | vfslam − reference, relative | optimum's ATE |",
          "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for s in seeds:
        e, ref, opt = V(s, "full", "gps"), results[s]["ref"], results[s]["opt"]
        fv = e.get("f", float("nan"))
        L.append(f"| {s} | {fmt(fv, '.9f')} | {fmt(e['chi2_tool'], '.6f')} / {fmt(e.get('edge_chi2_enu'), '.6f')} | "
                 f"{fmt(e.get('gps_sq'), '.6f')} | {fmt(ref['f'], '.9f')} | {fmt(opt['f'], '.9f')} | "
                 f"{fmt((fv - opt['f']) / opt['f'], '.2e')} | {fmt((fv - ref['f']) / ref['f'], '.2e')} | {fmt(opt['ate'], '.4f')} |")
    L.append("")
    geo = [results[s].get("geo_check_m") for s in seeds]
    if any(g is not None for g in geo):
        L += [f"Geodesy cross-check: this script's WGS84 → east/north of vfslam's own latitude/longitude "
              f"output at the fixed nodes matches its east/north output to {fmt(max(g for g in geo if g is not None), '.1e')} m "
              "(its lat/lon are printed with 12 decimals, about 1e-7 m).", ""]
    for s in seeds:
        for m in METHODS:
            for var in ("gps", "nogps"):
                e = V(s, m, var)
                if e["ate_tool"] is not None and abs(e["ate_tool"] - e["ate"]) > 1e-6 * max(1.0, e["ate"]):
                    L.append(f"Note: seed {s} {m} {var}: vfslam-solve's ate_truth_m {e['ate_tool']:.9g} differs from this script's {e['ate']:.9g}.")
                # edge chi2 is frame-invariant: the local-frame poses must give the tool's chi2
                if abs(e["chi2_here"] - e["chi2_tool"]) > 1e-6 * max(1.0, e["chi2_tool"]):
                    L.append(f"Note: seed {s} {m} {var}: vfslam-solve's chi2 {e['chi2_tool']:.9g} differs from this script's {e['chi2_here']:.9g}.")

    # targets, each per seed
    def target(name, per_seed, detail):
        ok = all(per_seed.values())
        fails = [str(s) for s, v in per_seed.items() if not v]
        held = f"holds on {len(per_seed) - len(fails)} of {len(per_seed)} seeds"
        return ok, (f"- **{'PASS' if ok else 'FAIL'}** {name} ({held}" + (f"; fails on seed {', '.join(fails)}" if fails else "")
                    + f"): {detail}")

    t = []
    r1 = {s: V(s, "full", "gps")["ate"] <= ATE_GPS_FACTOR * V(s, "full", "nogps")["ate"] for s in seeds}
    t.append(target(f"full with GPS ≤ {ATE_GPS_FACTOR} × full without", r1,
                    f"ratio per seed {', '.join(fmt(r[8], '.4f') for r in rows)}; worst {fmt(max(r[8] for r in rows), '.4f')}"))
    r2 = {s: abs(V(s, "full", "gps")["ate"] / results[s]["ref"]["ate"] - 1.0) <= ATE_REF_TOL for s in seeds}
    t.append(target(f"full within {int(ATE_REF_TOL * 100)} % of the reference's ATE", r2,
                    f"full / reference per seed {', '.join(fmt(r[7], '.4f') for r in rows)}"))
    r3 = {s: V(s, "seed", "gps")["ate"] < V(s, "seed", "nogps")["ate"] for s in seeds}
    t.append(target("seed with GPS beats seed without", r3,
                    "ATE per seed " + ", ".join(f"{fmt(r[3], '.2f')} vs {fmt(r[0], '.2f')}" for r in rows) + " m"))
    r4 = {s: abs(V(s, "full", "gps").get("f", float("nan")) - results[s]["opt"]["f"]) <= OBJ_TOL * results[s]["opt"]["f"] for s in seeds}
    t.append(target(f"vfslam full's objective equals the optimum of f within {OBJ_TOL:g} relative", r4,
                    "relative differences " + ", ".join(fmt((V(s, 'full', 'gps').get('f', float('nan')) - results[s]['opt']['f']) / results[s]['opt']['f'], '.2e') for s in seeds)))
    r5 = {s: abs(V(s, "full", "gps").get("f", float("nan")) - results[s]["ref"]["f"]) <= OBJ_TOL * results[s]["ref"]["f"] for s in seeds}
    t.append(target(f"vfslam full's objective equals the GTSAM BetweenFactorPose2 reference's within {OBJ_TOL:g} relative", r5,
                    "relative differences " + ", ".join(fmt((V(s, 'full', 'gps').get('f', float('nan')) - results[s]['ref']['f']) / results[s]['ref']['f'], '.2e') for s in seeds)
                    + " (the reference minimises the SE(2)-log edge error, so it may differ from the optimum of f)"))
    L += ["## Targets (each must hold on every seed)", ""] + [x[1] for x in t] + [""]
    L += ["## Commands", "", "```sh", args.commands.strip(), "```", ""]
    return "\n".join(L), all(x[0] for x in t[:4])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--work", required=True)
    ap.add_argument("--seeds", required=True)
    ap.add_argument("--md", required=True)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--machine", default="")
    ap.add_argument("--date", default=time.strftime("%Y-%m-%d"))
    ap.add_argument("--commit", default="")
    ap.add_argument("--drive", default="")
    ap.add_argument("--commands", default="")
    args = ap.parse_args()
    results = {}
    for s in (int(x) for x in args.seeds.split(",")):
        print(f"gps.py: seed {s}: reference ...", file=sys.stderr, flush=True)
        results[s] = score_drive(os.path.join(args.work, f"s{s}"), max(1, args.runs))
    text, ok = report(args, results)
    with open(args.md, "w") as fh:
        fh.write(text)
    print(text)
    return 0 if ok else 3


if __name__ == "__main__":
    sys.exit(main())
