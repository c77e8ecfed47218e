#!/usr/bin/env python3
"""bench/vertigo: Vertigo's outlier protocol (false loop closures added to public 2-D pose graphs),
re-implemented here from its description, with vfslam against GTSAM's robust peers (issue 15).

usage: vertigo.py bench [--sets ring,ringCity,manhattan,intel,city10000] [--kinds random,local,grouped]
                        [--counts 100,500,1000] [--seeds 1,2,3] [--no-peers] [--peers-timeout 300]
                        [--timeout 300] [--runs K] [--jobs 1] [--out FILE.md] [--bin vfslam-solve]
                        [--datasets DIR] [--work DIR] [--cache DIR] [--no-clean]
                        [--peer-sets S] [--peer-kinds K] [--peer-counts N] [--peer-seeds S]
  For each set: the clean file (kind "clean", no false closures) and every kind x count x seed.
  Writes the spoiled graph WORK/SET/KIND-N-sS.g2o (the original file's lines unchanged, then the
  false EDGE_SE2 lines) and its list of false edges (.false, "from to" lines); runs vfslam-solve
  with --outliers reject and keep (K runs each, medians); runs the peers (in a forked interpreter,
  killed at --peers-timeout, results cached by sha256 of the spoiled file and the method); scores
  everything with the same numpy code; writes the Markdown report (--out) after every case, and one
  JSON line per result to WORK/NAME.jsonl (NAME: the --out file's name without .md).  The --peer-* filters restrict where peers run
  (default: wherever the main matrix goes).  Exit status 1 when a vfslam step fails (a timeout of
  vfslam counts as a failure); targets are printed in the table, never turned into the status.
usage: vertigo.py gen SET.g2o --kind random|local|grouped --count N --seed S --out SPOILED.g2o
                      --false FALSE.txt
usage: vertigo.py peer METHOD SPOILED.g2o --out-prefix P     (run in the peers venv, GTSAM)
  METHOD gtsam_gnc_tls or gtsam_lm_dcs; writes P.txt ("id x y theta"), P.rejected ("from to"),
  prints one JSON line (wall_s, cpu_s of optimize() alone, iterations where known, rejected).
usage: vertigo.py report WORK/NAME.jsonl [WORK/NAME2.jsonl ...] --out FILE.md [--note TEXT]
  Merges the rows of one or more runs (a later file's row replaces an earlier one of the same
  case and method; NAME is the --out file's name without .md; the run's
  settings and the clean optima are in WORK/NAME.refs.json) into one report.

The protocol, and where each detail comes from
  From the issue (15) and ../shared/datasets/README.md: the sets ring, ringCity, manhattan, intel,
  city10000; kinds random (endpoints uniform over the poses), local (endpoints within 20 poses of
  each other), grouped (groups of 10 consecutive pairs (i+k, j+k), k = 0..9, sharing one
  measurement); 100, 500, 1000 false closures; seeds 1, 2, 3; measurement x, y ~ N(0, 0.3 m)
  (standard deviation), theta ~ N(0, 10 deg); information copied from the file's first loop closure.
  From Vertigo's generateDataset.py (Suenderhauf, Vertigo suite, OpenSLAM; read through the code
  search): the endpoint draw, v1 = randint(0, P-1-g), v2 = randint(0, P-1-g) (random) or
  v2 = randint(v1, min(P-1-g, v1+20)) (local), both ends inclusive, P the pose count and g the
  group size (1 when not grouped, so the last pose is never drawn); redraw both while v1 == v2;
  swap so that v1 < v2 (edges are written v1 -> v2); if v2 == v1+1 then v2 = v1+2 (no false edge
  between consecutive poses, i.e. never a copy of an odometry edge); the draw order per closure
  (or group): v1, v2, then x, y, theta; the first loop closure is the first edge in file order
  whose ids a, b have a != b-1 (here |a-b| != 1, the same on these five files: none has an edge
  b -> b-1), its six information numbers copied verbatim; grouped kinds use random endpoints; the
  outliers are appended after all of the file's edges; poses are 0..P-1 (here: the index into the
  sorted ids, the same on these files).
  Choices made here, not Vertigo's: the count N is the number of false EDGES in every kind
  (Vertigo's -n counts groups, so "-n 100 -g 10" writes 1000 edges; here grouped N = 1000 is
  100 groups of 10); a draw whose pair (either orientation) is already an edge of the file or an
  earlier false edge is redrawn (a whole group when any of its pairs collides), so the false edges
  are told from the true ones by their endpoints alone (Vertigo has no such check); the random
  numbers are numpy.random.default_rng(seed) (integers(lo, hi + 1), normal(0, sd)), not Python's
  random module, so the spoiled files differ from Vertigo's for the same seed.

Scores (numpy, the same code for every method): recall = false closures rejected / false added;
precision = false rejected / all rejected; true rejected = true loop closures (non-consecutive
ids) rejected, count and % of the true closures (odometry edges rejected are counted apart);
chi2 = the g2o objective, sum e' Omega e with e = t2v(Z^-1 (X_i^-1 X_j)) and the angle wrapped, of
the estimate on the CLEAN file's edges, divided by the same at the clean optimum (vfslam-solve
--outliers keep on the clean file); ATE = position RMSE after the best rigid 2-D alignment, against
the clean optimum and against ground truth where there is one (ring, ringCity).

Runners: vfslam-solve SPOILED -o OUT --stats --outliers reject|keep [--rejected REJ]; wall and CPU of
the process (os.wait4's rusage), and the solver's own solve_ms and cpu_ms from --stats (vfslam-solve
has no ms_total field; solve_ms is vfslam_solve's wall time, without parsing).  GTSAM 4.3 (peers
venv), from the odometry initial guess (bench/posegraph.odometry) with a prior (sigma 1e-6) at the
origin on the smallest id, LM 200 iterations, relative error tolerance 1e-10, absolute 1e-12:
  gtsam_gnc_tls  GncLMOptimizer, TLS loss, default thresholds; the odometry edges (consecutive ids)
                 and the prior known inliers; rejected = final GNC weight < 0.5.
  gtsam_lm_dcs   LM, DCS kernel (mEstimator.DCS, phi = 1.0) on every non-odometry edge, Gaussian on
                 odometry; rejected = the closures whose DCS weight s^2 < 0.5 at the result, with
                 s = min(1, 2 phi / (phi + chi2_k)) and chi2_k = e' Omega e of GTSAM's own
                 (log-map) BetweenFactor error, i.e. chi2_k > 1.83 phi.
The time target compares solver to solver: vfslam's solve_ms against the peer's optimize() wall time.
"""
import argparse, collections, hashlib, json, os, platform, signal, statistics, subprocess, sys
import threading, time
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from posegraph import ate, odometry, read_graph, read_poses, rotate, wrap  # noqa: E402

SETS = ["ring", "ringCity", "manhattan", "intel", "city10000"]
KINDS = ["random", "local", "grouped"]
PEERS = ["gtsam_gnc_tls", "gtsam_lm_dcs"]
PEER_CODE_VERSION = "1"  # part of the cache key: bump when the peer code changes
TRUTH = {"ring": "ring.truth.txt", "ringCity": "ringCity.truth.txt"}
BEST_KNOWN = {"intel": 45.0047, "MIT": 41.1633, "manhattan": 3549.04, "city10000": 511.985,
              "ring": 11.1631, "ringCity": 262.8175}  # ../shared/datasets/README.md
GROUP = 10
LOCAL = 20


# ---------------------------------------------------------------- the generator
def edge_lines(path):
    return [t for t in map(str.split, open(path)) if t and t[0] == "EDGE_SE2"]


def generate(src, kind, count, seed, out, false_out):
    """Append `count` false EDGE_SE2 lines to the text of src (see the module's header)."""
    text = open(src).read()
    E = edge_lines(src)
    ids = np.unique(np.array([[int(t[1]), int(t[2])] for t in E]))
    P = len(ids)
    first = next(t for t in E if abs(int(t[1]) - int(t[2])) != 1)
    info = " ".join(first[-6:])
    taken = {(min(int(t[1]), int(t[2])), max(int(t[1]), int(t[2]))) for t in E}
    g = GROUP if kind == "grouped" else 1
    if count % g:
        raise ValueError(f"count {count} is not a multiple of the group size {g}")
    rng = np.random.default_rng(seed)
    hi = P - 1 - g
    lines, false = [], []
    while len(false) < count:
        v1 = v2 = 0
        while v1 == v2:
            v1 = int(rng.integers(0, hi + 1))
            v2 = int(rng.integers(v1, min(hi, v1 + LOCAL) + 1)) if kind == "local" else int(rng.integers(0, hi + 1))
            if v1 > v2:
                v1, v2 = v2, v1
            if v2 == v1 + 1:
                v2 = v1 + 2
        x, y = (float(v) for v in rng.normal(0.0, 0.3, 2))
        th = float(rng.normal(0.0, np.deg2rad(10.0)))
        pairs = [(int(ids[v1 + k]), int(ids[v2 + k])) for k in range(g)]
        if any(p in taken for p in pairs):
            continue  # redraw (a choice of this bench, not Vertigo's)
        for a, b in pairs:
            taken.add((a, b))
            false.append((a, b))
            lines.append(f"EDGE_SE2 {a} {b} {x!r} {y!r} {th!r} {info}\n")
    with open(out, "w") as f:
        f.write(text if text.endswith("\n") or not text else text + "\n")
        f.writelines(lines)
    with open(false_out, "w") as f:
        f.writelines(f"{a} {b}\n" for a, b in false)


# ---------------------------------------------------------------- scoring (numpy)
class Graph:
    def __init__(self, path):
        self.ids, self.I, self.J, self.Z, self.W = read_graph(path)
        a, b = self.ids[self.I], self.ids[self.J]
        self.pairs = collections.Counter(zip(np.minimum(a, b).tolist(), np.maximum(a, b).tolist()))
        self.closure = np.abs(a - b) != 1

    def poses(self, path):
        """(n,3) in the order of ids, from "id x y theta" or VERTEX_SE2 lines; None if any is missing."""
        P = read_poses(path)
        try:
            return np.array([P[int(i)] for i in self.ids.tolist()], dtype=float)
        except KeyError:
            return None

    def chi2(self, X):
        """The g2o objective of the poses X on this graph's edges."""
        xi, xj = X[self.I], X[self.J]
        dx, dy = rotate(-xi[:, 2], xj[:, 0] - xi[:, 0], xj[:, 1] - xi[:, 1])
        ex, ey = rotate(-self.Z[:, 2], dx - self.Z[:, 0], dy - self.Z[:, 1])
        e = np.stack([ex, ey, wrap(xj[:, 2] - xi[:, 2] - self.Z[:, 2])], 1)
        return float(np.einsum("ki,kij,kj->", e, self.W, e))


def read_pair_counter(path):
    c = collections.Counter()
    if path and os.path.exists(path):
        for t in map(str.split, open(path)):
            if len(t) >= 2:
                a, b = int(t[0]), int(t[1])
                c[(min(a, b), max(a, b))] += 1
    return c


def ate_ids(X, ids, ref):
    """ATE of X (rows in ids' order) against ref, a {id: pose} dict or an (n,3) array in the same order."""
    if isinstance(ref, dict):
        keep = [k for k, i in enumerate(ids.tolist()) if i in ref]
        return ate(X[keep, :2], np.array([ref[ids[k]][:2] for k in keep]))
    return ate(X[:, :2], ref[:, :2])


# ---------------------------------------------------------------- running processes
def run_timed(cmd, timeout, stdout_path, stderr_path):
    """Run cmd in its own session; kill its process group past `timeout` seconds.
    Returns (status or None on timeout, wall s, cpu s of the child from its rusage)."""
    with open(stdout_path, "w") as so, open(stderr_path, "w") as se:
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=so, stderr=se, start_new_session=True)
        fired = []

        def kill():
            fired.append(1)
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        timer = threading.Timer(timeout, kill) if timeout and timeout > 0 else None
        if timer:
            timer.start()
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
        if timer:
            timer.cancel()
        p.returncode = os.waitstatus_to_exitcode(status)
    return (None if fired else p.returncode), wall, ru.ru_utime + ru.ru_stime


def run_vfslam(a, spoiled, mode, prefix):
    """K runs of vfslam-solve; the result dict (medians of the times) or an error."""
    out, rej = prefix + ".g2o", prefix + ".rejected"
    cmd = [a.bin, spoiled, "-o", out, "--stats", "--outliers", mode, "--rejected", rej]
    runs = []
    for _ in range(a.runs):
        rc, wall, cpu = run_timed(cmd, a.timeout, prefix + ".stdout", prefix + ".stderr")
        if rc is None:
            return {"error": f"timeout ({a.timeout:g} s)", "wall_s": wall, "cpu_s": cpu}
        if rc != 0:
            err = open(prefix + ".stderr").read().strip().splitlines()
            return {"error": f"exit {rc}: " + (err[-1] if err else ""), "wall_s": wall, "cpu_s": cpu}
        st = json.loads(open(prefix + ".stdout").readline())
        runs.append((wall, cpu, st))
        if wall > 60:
            break  # do not repeat slow runs
    st = runs[-1][2]
    med = lambda xs: statistics.median(xs)
    return {"poses": out, "rejected": rej, "wall_s": med([r[0] for r in runs]),
            "cpu_s": med([r[1] for r in runs]), "solve_s": med([r[2]["solve_ms"] for r in runs]) / 1e3,
            "solve_cpu_s": med([r[2]["cpu_ms"] for r in runs]) / 1e3,
            "ms_outliers": med([r[2].get("ms_outliers") or 0.0 for r in runs]),
            "chi2_reported": st.get("chi2"), "edges_rejected": st.get("edges_rejected"), "runs": len(runs)}


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for b in iter(lambda: f.read(1 << 20), b""):
            h.update(b)
    return h.hexdigest()


def run_peer(a, spoiled, method, prefix):
    """One peer run, or its cached result (key: sha256 of the spoiled file, the method, the code)."""
    os.makedirs(a.cache, exist_ok=True)
    key = os.path.join(a.cache, f"{sha256(spoiled)}.{method}.v{PEER_CODE_VERSION}")
    if os.path.exists(key + ".json"):
        r = json.load(open(key + ".json"))
        if not (r.get("timeout") and r["timeout"] < a.peers_timeout):  # a longer limit retries
            r["cached"] = True
            return r
    cmd = [a.peer_python, os.path.abspath(__file__), "peer", method, spoiled, "--out-prefix", key]
    rc, wall, cpu = run_timed(cmd, a.peers_timeout, prefix + ".stdout", prefix + ".stderr")
    if rc is None:
        r = {"error": f"timeout ({a.peers_timeout:g} s)", "timeout": a.peers_timeout}
    else:
        lines = [l for l in open(prefix + ".stdout") if l.startswith("{")]
        if rc != 0 or not lines:
            err = open(prefix + ".stderr").read().strip().splitlines()
            r = {"error": f"exit {rc}: " + (err[-1] if err else "")}
        else:
            r = json.loads(lines[-1])
            if "error" not in r:
                r["poses"], r["rejected"] = key + ".txt", key + ".rejected"
    r["process_wall_s"], r["process_cpu_s"] = wall, cpu
    json.dump(r, open(key + ".json", "w"))
    r["cached"] = False
    return r


# ---------------------------------------------------------------- the peers (GTSAM)
def peer_main(a):
    import gtsam
    ids, I, J, Z, W = read_graph(a.graph)
    a_ids, b_ids = ids[I], ids[J]
    odo = np.abs(a_ids - b_ids) == 1
    X0 = odometry(ids, I, J, Z)
    init = gtsam.Values()
    for i, p in zip(ids.tolist(), X0):
        init.insert(i, gtsam.Pose2(*p))
    lm = gtsam.LevenbergMarquardtParams()
    lm.setMaxIterations(200)
    lm.setRelativeErrorTol(1e-10)
    lm.setAbsoluteErrorTol(1e-12)
    plain = []
    graph = gtsam.NonlinearFactorGraph()
    dcs = gtsam.noiseModel.mEstimator.DCS.Create(1.0)
    for k, (i, j) in enumerate(zip(a_ids.tolist(), b_ids.tolist())):
        g = gtsam.noiseModel.Gaussian.Information(W[k])
        f = gtsam.BetweenFactorPose2(i, j, gtsam.Pose2(*Z[k]), g)
        plain.append(f)
        if a.method == "gtsam_lm_dcs" and not odo[k]:
            f = gtsam.BetweenFactorPose2(i, j, gtsam.Pose2(*Z[k]), gtsam.noiseModel.Robust.Create(dcs, g))
        graph.add(f)
    graph.add(gtsam.PriorFactorPose2(int(ids[0]), gtsam.Pose2(), gtsam.noiseModel.Isotropic.Sigma(3, 1e-6)))
    out = {"method": a.method}
    if a.method == "gtsam_gnc_tls":
        p = gtsam.GncLMParams(lm)
        p.setLossType(gtsam.GncLossType.TLS)
        p.setKnownInliers([int(k) for k in np.flatnonzero(odo)] + [graph.size() - 1])
        opt = gtsam.GncLMOptimizer(graph, init, p)
    elif a.method == "gtsam_lm_dcs":
        opt = gtsam.LevenbergMarquardtOptimizer(graph, init, lm)
    else:
        raise SystemExit(f"vertigo.py peer: unknown method {a.method}")
    t0, c0 = time.perf_counter(), time.process_time()
    res = opt.optimize()
    out["wall_s"], out["cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    if a.method == "gtsam_gnc_tls":
        w = np.asarray(opt.getWeights())[: len(I)]
        rej = (w < 0.5) & ~odo
    else:
        out["iterations"] = opt.iterations()
        chi2k = np.array([float(e @ W[k] @ e) for k, e in
                          enumerate(np.asarray(f.unwhitenedError(res)) for f in plain)])
        s = np.minimum(1.0, 2.0 / (1.0 + chi2k))
        rej = (s * s < 0.5) & ~odo
    X = np.array([[q.x(), q.y(), q.theta()] for q in map(res.atPose2, ids.tolist())])
    np.savetxt(a.out_prefix + ".txt", np.column_stack([ids, X]), fmt=["%d", "%.12g", "%.12g", "%.12g"])
    with open(a.out_prefix + ".rejected", "w") as fh:
        fh.writelines(f"{i} {j}\n" for i, j in zip(a_ids[rej].tolist(), b_ids[rej].tolist()))
    out["rejected_n"] = int(rej.sum())
    print(json.dumps(out), flush=True)


# ---------------------------------------------------------------- one case
def score(clean, ref, truth, spoiled_graph, false, r):
    """Scores of one result r (a dict with poses and rejected) against the clean graph."""
    s = {}
    X = clean.poses(r["poses"]) if r.get("poses") and os.path.exists(r["poses"]) else None
    if X is None:
        s["error"] = r.get("error") or "no poses"
        return s
    rejected = read_pair_counter(r.get("rejected"))
    n_false = sum(false.values())
    true_closures = collections.Counter({p: c for p, c in clean.pairs.items() if abs(p[0] - p[1]) != 1})
    n_true = sum(true_closures.values())
    tp = sum(min(c, false[p]) for p, c in rejected.items())
    true_rej = sum(min(c, true_closures[p]) for p, c in rejected.items())
    odo_rej = sum(c for p, c in rejected.items() if abs(p[0] - p[1]) == 1)
    n_rej = sum(rejected.values())
    s.update(n_false=n_false, n_true=n_true, rejected=n_rej, false_rejected=tp, true_rejected=true_rej,
             odometry_rejected=odo_rej,
             recall=tp / n_false if n_false else None,
             precision=(tp / n_rej) if n_rej else None,
             chi2_clean_edges=clean.chi2(X), ate_clean=ate_ids(X, clean.ids, ref["X"]),
             ate_truth=ate_ids(X, clean.ids, truth) if truth else None)
    s["chi2_ratio"] = s["chi2_clean_edges"] / ref["chi2"]
    return s


def do_case(a, set_name, kind, count, seed, ref, lock, emit):
    src = os.path.join(a.datasets, set_name + ".g2o")
    d = os.path.join(a.work, set_name)
    os.makedirs(d, exist_ok=True)
    tag = "clean" if kind == "clean" else f"{kind}-{count}-s{seed}"
    if kind == "clean":
        spoiled, false_path = src, None
    else:
        spoiled, false_path = os.path.join(d, tag + ".g2o"), os.path.join(d, tag + ".false")
        generate(src, kind, count, seed, spoiled, false_path)
    false = read_pair_counter(false_path)
    clean, truth = ref["graph"], ref["truth"]
    base = {"set": set_name, "kind": kind, "count": count if kind != "clean" else 0,
            "seed": seed if kind != "clean" else "-", "spoiled": spoiled}
    failed = False
    results = []
    for mode in a.modes:
        r = run_vfslam(a, spoiled, mode, os.path.join(d, f"{tag}.vfslam_{mode}"))
        failed |= "error" in r
        results.append(("vfslam_" + mode, r))
    if a.peers and want_peers(a, set_name, kind, count, seed):
        for m in PEERS:
            results.append((m, run_peer(a, spoiled, m, os.path.join(d, f"{tag}.{m}"))))
    for method, r in results:
        row = dict(base, method=method, **{k: v for k, v in r.items() if k not in ("poses", "rejected", "method")})
        if "error" not in r:
            row.update(score(clean, ref, truth, None, false, r))
        with lock:
            emit(row)
    return failed


def want_peers(a, s, kind, count, seed):
    ok = lambda v, lst: lst is None or str(v) in lst
    return (ok(s, a.peer_sets) and (kind == "clean" or (ok(kind, a.peer_kinds) and ok(count, a.peer_counts)
                                                        and ok(seed, a.peer_seeds))))


# ---------------------------------------------------------------- the report
LABEL = {"vfslam_reject": "vfslam reject", "vfslam_keep": "vfslam keep",
         "gtsam_gnc_tls": "GTSAM GNC-TLS", "gtsam_lm_dcs": "GTSAM LM-DCS"}


def f(v, spec):
    return "–" if v is None or v != v else format(v, spec)


def targets(row, rows_same_case, clean_keep):
    """The target verdict of a vfslam reject row: 'pass', 'FAIL: ...', or '' for other rows."""
    if row["method"] != "vfslam_reject" or "error" in row and row.get("error"):
        return ""
    miss = []
    if row["kind"] == "clean":
        if row["true_rejected"] or row["odometry_rejected"]:
            miss.append(f"{row['rejected']} rejected")
        k = clean_keep.get(row["set"])
        if k is None or abs(row["chi2_clean_edges"] - k) > 1e-6 * k:
            miss.append("chi2 != keep")
    else:
        if (row["recall"] or 0) < 0.99:
            miss.append("recall")
        if row["true_rejected"] > 0.005 * row["n_true"]:
            miss.append("true rej")
        if row["chi2_ratio"] > 1.01:
            miss.append("chi2")
        peer_t = [r["wall_s"] for r in rows_same_case if r["method"] in PEERS and not r.get("error")]
        if peer_t and row["solve_s"] > min(peer_t):
            miss.append("time")
    verdict = "pass" if not miss else "FAIL: " + ", ".join(miss)
    return ("aimed " if row["kind"] == "grouped" else "") + verdict


def write_report(rows, path, header):
    by_case = collections.defaultdict(list)
    for r in rows:
        by_case[(r["set"], r["kind"], r["count"], str(r["seed"]))].append(r)
    clean_keep = {r["set"]: r["chi2_clean_edges"] for r in rows
                  if r["kind"] == "clean" and r["method"] == "vfslam_keep" and not r.get("error")}
    order = {s: i for i, s in enumerate(SETS)}
    korder = {"clean": 0, "random": 1, "local": 2, "grouped": 3}
    morder = {"vfslam_reject": 0, "vfslam_keep": 1, "gtsam_gnc_tls": 2, "gtsam_lm_dcs": 3}
    keyf = lambda r: (order.get(r["set"], 99), r["set"], korder[r["kind"]], r["count"], str(r["seed"]),
                      morder.get(r["method"], 9))
    out = list(header)
    out.append("| set | kind | false | seed | method | recall | precision | true rejected | odo rej | "
               "chi2 / clean opt | ATE vs clean opt (m) | ATE vs truth (m) | solve wall / CPU (s) | "
               "process wall / CPU (s) | targets |")
    out.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in sorted(rows, key=keyf):
        lab = LABEL.get(r["method"], r["method"])
        head = f"| {r['set']} | {r['kind']} | {r['count']} | {r['seed']} | {lab} |"
        if r.get("error"):
            out.append(head + f" {r['error']} | | | | | | | | | |")
            continue
        tr = f"{r['true_rejected']} ({r['true_rejected'] / r['n_true']:.2%})" if r["n_true"] else "–"
        if r["method"].startswith("vfslam"):
            tsolve = f"{r['solve_s']:.3f} / {r['solve_cpu_s']:.3f}"
            tproc = f"{r['wall_s']:.3f} / {r['cpu_s']:.3f}"
        else:
            tsolve = f"{r['wall_s']:.3f} / {r['cpu_s']:.3f}" + (" (cached)" if r.get("cached") else "")
            tproc = f"{r.get('process_wall_s', float('nan')):.3f} / {r.get('process_cpu_s', float('nan')):.3f}"
        out.append(head + f" {f(r['recall'], '.1%')} | {f(r['precision'], '.1%')} | {tr} | "
                   f"{r['odometry_rejected']} | {r['chi2_ratio']:.6f} | {f(r['ate_clean'], '.4f')} | "
                   f"{f(r['ate_truth'], '.3f')} | {tsolve} | {tproc} | "
                   f"{targets(r, by_case[(r['set'], r['kind'], r['count'], str(r['seed']))], clean_keep)} |")
    # summary over the seeds
    out.append("\n## Summary over the seeds\n")
    out.append("Per set, kind, count and method: mean recall, the worst (largest) true rejected, the worst "
               "chi2 ratio, the worst ATE against the clean optimum, the median solve wall time, and how "
               "many of the vfslam reject rows met all targets.\n")
    out.append("| set | kind | false | method | seeds | mean recall | max true rejected | max chi2 ratio | "
               "max ATE vs clean (m) | median solve wall (s) | targets met |")
    out.append("|---|---|---|---|---|---|---|---|---|---|---|")
    groups = collections.defaultdict(list)
    for r in rows:
        groups[(r["set"], r["kind"], r["count"], r["method"])].append(r)
    for k in sorted(groups, key=lambda k: (order.get(k[0], 99), k[0], korder[k[1]], k[2], morder.get(k[3], 9))):
        g = groups[k]
        ok = [r for r in g if not r.get("error")]
        bad = len(g) - len(ok)
        lab = LABEL.get(k[3], k[3])
        if not ok:
            out.append(f"| {k[0]} | {k[1]} | {k[2]} | {lab} | {len(g)} | {g[0]['error']} | | | | | |")
            continue
        rec = [r["recall"] for r in ok if r["recall"] is not None]
        worst_tr = max(ok, key=lambda r: r["true_rejected"])
        tr = (f"{worst_tr['true_rejected']} ({worst_tr['true_rejected'] / worst_tr['n_true']:.2%})"
              if worst_tr["n_true"] else "–")
        tsolve = statistics.median([r["solve_s"] if r["method"].startswith("vfslam") else r["wall_s"] for r in ok])
        met = "–"
        if k[3] == "vfslam_reject":
            v = [targets(r, by_case[(r['set'], r['kind'], r['count'], str(r['seed']))], clean_keep) for r in ok]
            met = f"{sum(x.endswith('pass') for x in v)}/{len(g)}"
        out.append(f"| {k[0]} | {k[1]} | {k[2]} | {lab} | {len(ok)}" + (f" (+{bad} failed)" if bad else "")
                   + f" | {f(statistics.mean(rec), '.1%') if rec else '–'} | {tr} | "
                   f"{max(r['chi2_ratio'] for r in ok):.4f} | {max(r['ate_clean'] for r in ok):.4f} | "
                   f"{tsolve:.3f} | {met} |")
    with open(path, "w") as fh:
        fh.write("\n".join(out) + "\n")


def run_meta(a, t_start, load_start):
    """What the report says about one run of the bench."""
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True).stdout.strip()
    except OSError:
        commit, dirty = "?", ""
    machine = f"{platform.machine()}, {os.cpu_count()} CPUs"
    try:
        machine += ", " + next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {"command": a.command, "commit": commit, "dirty": bool(dirty), "machine": machine,
            "start": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t_start)), "load_start": load_start,
            "load_end": " ".join(f"{x:.2f}" for x in os.getloadavg()), "runs": a.runs,
            "timeout": a.timeout, "peers_timeout": a.peers_timeout}


def header_lines(metas, refs):
    out = ["# bench/vertigo: Vertigo's false loop closures, vfslam against GTSAM's robust peers\n"]
    for m in metas:
        out.append(f"Generated by `{m['command']}` at commit {m['commit']}"
                   f"{' (working tree modified)' if m['dirty'] else ''}, started {m['start']}; {m['machine']}; "
                   f"load average (1, 5, 15 min) {m['load_start']} / {m['load_end']} (start / end); vfslam runs "
                   f"per case: {m['runs']} (medians); per-run timeout {m['timeout']:g} s (vfslam), "
                   f"{m['peers_timeout']:g} s (peers).\n")
    out.append("The machine is shared (2 cores, another session building C code at the same time): wall "
               "times are noisy, compare the CPU times too.\n")
    out.append("Protocol (bench/vertigo.py's header says which detail comes from where): false EDGE_SE2 "
               "lines appended to the file, endpoints uniform over the poses (random), within 20 poses "
               "(local), or 10 consecutive pairs sharing one measurement (grouped; the count is of "
               "edges, so 100 is 10 groups); x, y ~ N(0, 0.3 m), θ ~ N(0, 10°); information of the "
               "file's first loop closure; numpy default_rng(seed).\n")
    out.append("Columns: *recall* false closures rejected / false added; *precision* false rejected / all "
               "rejected; *true rejected* true loop closures rejected (count, % of the true closures); "
               "*odo rej* odometry edges rejected; *chi2 / clean opt* the g2o objective of the estimate "
               "on the clean file's edges over the same at the clean optimum (vfslam keep on the clean "
               "file); ATE: position RMSE after the best rigid 2-D alignment. *solve*: vfslam's "
               "`solve_ms`/`cpu_ms` (--stats, the solver without parsing) or the peer's `optimize()`; "
               "*process*: the whole process (vfslam-solve, or the peer's Python interpreter with "
               "import and graph building). GNC-TLS: GncLMOptimizer, TLS, odometry and prior known "
               "inliers, rejected = weight < 0.5. LM-DCS: LM with DCS (φ = 1) on the closures, rejected "
               "= DCS weight s² < 0.5 at the result (GTSAM's error χ²ₖ > 1.83). Both from odometry.\n")
    out.append("Targets (vfslam reject rows): clean sets 0 rejected and chi2 equal to keep to 1e-6 "
               "relative; random and local: recall ≥ 99 %, true rejected ≤ 0.5 %, chi2 ≤ 1.01 × "
               "clean, solve wall ≤ the faster peer's optimize() wall in the same run (not checked "
               "where no peer ran); grouped: the same, aimed for.\n")
    out.append("Clean optima (vfslam-solve --outliers keep on the clean file): " + "; ".join(
        f"{s}: chi2 {r['chi2']:.6f} (numpy) / {r['chi2_reported']:.6f} (vfslam --stats), best known "
        f"{BEST_KNOWN.get(s, float('nan'))}" + (f", ATE vs truth {r['ate_truth']:.3f} m" if r.get('ate_truth') is not None else "")
        for s, r in refs.items()) + ".\n")
    return out


def split(v):
    return None if v is None else [x for x in v.split(",") if x]


def bench_main(a):
    t_start = time.time()
    load_start = " ".join(f"{x:.2f}" for x in os.getloadavg())
    a.work = os.path.abspath(a.work)
    a.cache = os.path.abspath(a.cache or os.path.join(a.work, "cache"))
    a.datasets = os.path.abspath(a.datasets)
    a.bin = os.path.abspath(a.bin)
    a.peer_python = a.peer_python or sys.executable
    for k in ("peer_sets", "peer_kinds", "peer_counts", "peer_seeds"):
        setattr(a, k, split(getattr(a, k)))
    os.makedirs(a.work, exist_ok=True)
    results_path = os.path.join(a.work, os.path.splitext(os.path.basename(a.out))[0] + ".jsonl")
    rows, lock = [], threading.Lock()
    refs = {}
    status = 0
    res_f = open(results_path, "w")

    def emit(row):
        rows.append(row)
        res_f.write(json.dumps(row) + "\n")
        res_f.flush()
        write_report(rows, a.out, header_lines([run_meta(a, t_start, load_start)], refs))
        print(f"vertigo.py: {row['set']} {row['kind']} {row['count']} {row['seed']} {row['method']}: "
              + (row["error"] if row.get("error") else
                 f"recall {f(row['recall'], '.3f')} true_rej {row['true_rejected']} chi2x {row['chi2_ratio']:.4f}"),
              file=sys.stderr, flush=True)

    # the clean optima first
    for s in a.sets:
        d = os.path.join(a.work, s)
        os.makedirs(d, exist_ok=True)
        src = os.path.join(a.datasets, s + ".g2o")
        r = run_vfslam(argparse.Namespace(**{**vars(a), "runs": 1}), src, "keep", os.path.join(d, "clean_opt"))
        if "error" in r:
            print(f"vertigo.py: {s}: clean optimum failed: {r['error']}", file=sys.stderr)
            status = 1
            continue
        g = Graph(src)
        X = g.poses(r["poses"])
        truth = read_poses(os.path.join(a.datasets, TRUTH[s])) if s in TRUTH else None
        refs[s] = {"graph": g, "X": X, "chi2": g.chi2(X), "chi2_reported": r["chi2_reported"],
                   "truth": truth, "ate_truth": ate_ids(X, g.ids, truth) if truth else None}
    def save_refs():
        json.dump({"meta": run_meta(a, t_start, load_start),
                   "refs": {s: {k: v for k, v in r.items() if k in ("chi2", "chi2_reported", "ate_truth")}
                            for s, r in refs.items()}}, open(results_path[:-len(".jsonl")] + ".refs.json", "w"))
    save_refs()
    cases = []
    for s in a.sets:
        if s not in refs:
            continue
        if not a.no_clean:
            cases.append((s, "clean", 0, 0))
        for kind in a.kinds:
            for n in a.counts:
                for seed in a.seeds:
                    cases.append((s, kind, n, seed))
    if a.jobs > 1:
        from concurrent.futures import ThreadPoolExecutor
        with ThreadPoolExecutor(a.jobs) as ex:
            fails = list(ex.map(lambda c: do_case(a, *c, refs[c[0]], lock, emit), cases))
    else:
        fails = [do_case(a, *c, refs[c[0]], lock, emit) for c in cases]
    status |= int(any(fails))
    save_refs()
    write_report(rows, a.out, header_lines([run_meta(a, t_start, load_start)], refs))
    print(f"vertigo.py: wrote {a.out}", file=sys.stderr)
    return status


def report_main(a):
    """Merge the results of one or more runs (WORK/NAME.jsonl, beside WORK/NAME.refs.json) into one table."""
    rows, metas, refs = {}, [], {}
    for path in a.results:  # a later run's row replaces an earlier one of the same case and method
        for l in open(path):
            if l.strip():
                r = json.loads(l)
                rows.pop((r["set"], r["kind"], r["count"], str(r["seed"]), r["method"]), None)
                rows[(r["set"], r["kind"], r["count"], str(r["seed"]), r["method"])] = r
        rp = path[:-len(".jsonl")] + ".refs.json"
        if os.path.exists(rp):
            d = json.load(open(rp))
            metas.append(d["meta"])
            refs.update(d["refs"])
    rows = list(rows.values())
    head = header_lines(metas, refs)
    if a.note:
        head.insert(1 + len(metas), a.note + "\n")
    write_report(rows, a.out, head)
    print(f"vertigo.py: wrote {a.out}", file=sys.stderr)
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("bench")
    b.add_argument("--sets", type=split, default=SETS)
    b.add_argument("--kinds", type=split, default=KINDS)
    b.add_argument("--counts", type=lambda v: [int(x) for x in split(v)], default=[100, 500, 1000])
    b.add_argument("--seeds", type=lambda v: [int(x) for x in split(v)], default=[1, 2, 3])
    b.add_argument("--no-peers", dest="peers", action="store_false")
    b.add_argument("--modes", type=split, default=["reject", "keep"],
                   help="vfslam's --outliers modes to run (keep's rows can come from an earlier run "
                        "through report, which merges runs)")
    b.add_argument("--peers-timeout", type=float, default=300.0)
    b.add_argument("--timeout", type=float, default=300.0, help="per vfslam run, seconds")
    b.add_argument("--runs", type=int, default=1)
    b.add_argument("--jobs", type=int, default=1)
    b.add_argument("--out", default="vertigo.md")
    b.add_argument("--bin", default="build/bin/vfslam-solve")
    b.add_argument("--datasets", default=os.environ.get("VFSLAM_DATASETS", "../shared/datasets"))
    b.add_argument("--work", default="build/vertigo-bench")
    b.add_argument("--cache", default=None)
    b.add_argument("--peer-python", default=None)
    b.add_argument("--no-clean", action="store_true")
    b.add_argument("--command", default=None)
    for k in ("sets", "kinds", "counts", "seeds"):
        b.add_argument(f"--peer-{k}", default=None)
    g = sub.add_parser("gen")
    g.add_argument("graph")
    g.add_argument("--kind", choices=KINDS, required=True)
    g.add_argument("--count", type=int, required=True)
    g.add_argument("--seed", type=int, required=True)
    g.add_argument("--out", required=True)
    g.add_argument("--false", required=True)
    p = sub.add_parser("peer")
    p.add_argument("method", choices=PEERS)
    p.add_argument("graph")
    p.add_argument("--out-prefix", required=True)
    r = sub.add_parser("report")
    r.add_argument("results", nargs="+")
    r.add_argument("--out", required=True)
    r.add_argument("--note", default=None, help="a paragraph put after the runs' lines")
    a = ap.parse_args()
    if a.cmd == "gen":
        generate(a.graph, a.kind, a.count, a.seed, a.out, a.false)
        return 0
    if a.cmd == "peer":
        peer_main(a)
        return 0
    if a.cmd == "report":
        return report_main(a)
    a.command = a.command or "bench/vertigo.py " + " ".join(sys.argv[1:])
    return bench_main(a)


if __name__ == "__main__":
    sys.exit(main())
