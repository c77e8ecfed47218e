#!/usr/bin/env python3
"""Peer solvers (GTSAM 4.3, g2o via g2opy 2.3) on a 2-D g2o pose graph, and the report of bench/compare.

usage: peers.py GRAPH.g2o --out-prefix P [--runs K] [--methods A,B,...] [--timeout S]
  Loads the graph (EDGE_SE2 lines) once, then runs every method K times (once if a run takes over
  a minute), each run in a forked child (fresh heap, crash isolation, peak-RSS growth of that step
  alone).  Prints a header JSON line (graph, poses, edges) and one JSON line per method: name, chi2
  (g2o objective, computed here), seconds (median; parsing and graph construction excluded), runs_s,
  iterations (if the library says), rss_delta_bytes (median), or error.  Writes P.<name>.txt as
  "id x y theta" lines.
usage: peers.py --report MANIFEST.tsv --md OUT.md [--machine TEXT] [--date D]
  MANIFEST.tsv (written by bench/compare): one line per vfslam-solve method or peers.py call, with
  its outputs.  Scores every estimate (chi2; ATE against the lowest-chi2 estimate of its data set
  and against the simulator's truth) and writes the Markdown table.
"""
import argparse, ctypes, json, os, pickle, signal, statistics, sys, tempfile, time
import numpy as np
import g2opy as g2o
import gtsam

BEST_KNOWN = {"intel": 45.0047, "MIT": 41.1633, "manhattan": 3549.04, "city10000": 511.985}
MAX_ITER, REL_TOL = 200, 1e-10
ONCE_S = 60  # a method whose run takes longer than this is not repeated
METHODS = ["gtsam_lago", "gtsam_lm_lago", "gtsam_lm_odometry", "g2o_lm_odometry", "g2o_lm_lago",
           "gtsam_gnc_tls_odometry"]


# ---------------------------------------------------------------- graph, chi2, poses (numpy only)
def read_graph(path):
    """ids (sorted), edge endpoints as indices into ids, measurements (m,3), information (m,3,3)."""
    rows = [t[1:12] for t in map(str.split, open(path)) if t and t[0] == "EDGE_SE2"]
    E = np.array(rows, dtype=float)
    ij = E[:, :2].astype(np.int64)
    ids = np.unique(ij)
    W = E[:, [5, 6, 7, 6, 8, 9, 7, 9, 10]].reshape(-1, 3, 3)
    return ids, np.searchsorted(ids, ij[:, 0]), np.searchsorted(ids, ij[:, 1]), E[:, 2:5], W


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def rotate(th, x, y):
    c, s = np.cos(th), np.sin(th)
    return c * x - s * y, s * x + c * y


def chi2(X, g):
    """g2o objective sum e' W e, e = t2v(Z^-1 Xi^-1 Xj), angle wrapped; X is (n,3) in ids order."""
    _, I, J, Z, W = g
    rx, ry = rotate(-X[I, 2], X[J, 0] - X[I, 0], X[J, 1] - X[I, 1])
    ex, ey = rotate(-Z[:, 2], rx - Z[:, 0], ry - Z[:, 1])
    e = np.stack([ex, ey, wrap(X[J, 2] - X[I, 2] - Z[:, 2])], 1)
    return float(np.einsum("ni,nij,nj->", e, W, e))


def odometry(g):
    """Chain consecutive ids by the first edge joining them (either direction), as reference.py."""
    ids, I, J, Z, _ = g
    fwd, bwd = {}, {}
    for k, (i, j) in enumerate(zip(I.tolist(), J.tolist())):
        fwd.setdefault((i, j), k)
        bwd.setdefault((j, i), k)
    X = np.zeros((len(ids), 3))
    for a in range(1, len(ids)):
        d, k = np.zeros(3), bwd.get((a - 1, a))
        if (a - 1, a) in fwd:
            d = Z[fwd[(a - 1, a)]]
        elif k is not None:  # inverse of the measurement
            d = np.array([*rotate(-Z[k, 2], -Z[k, 0], -Z[k, 1]), -Z[k, 2]])
        x, y = rotate(X[a - 1, 2], d[0], d[1])
        X[a] = X[a - 1, 0] + x, X[a - 1, 1] + y, wrap(X[a - 1, 2] + d[2])
    return X


def write_poses(path, ids, X):
    np.savetxt(path, np.column_stack([ids, X]), fmt=["%d", "%.17g", "%.17g", "%.17g"])


def read_poses(path):
    """{id: (x, y, theta)} from "id x y theta" or VERTEX_SE2 lines."""
    P = {}
    for t in map(str.split, open(path)):
        t = t[1:] if t and t[0] == "VERTEX_SE2" else t
        try:
            P[int(t[0])] = tuple(map(float, t[1:4]))
        except (ValueError, IndexError):
            continue
    return P


def ate(A, B):
    """Position RMSE of A (n,2) after the best rigid 2-D motion onto B (Kabsch, no scale)."""
    ca, cb = A.mean(0), B.mean(0)
    U, _, Vt = np.linalg.svd((A - ca).T @ (B - cb))
    D = np.diag([1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    return float(np.sqrt((((A - ca) @ R.T + cb - B) ** 2).sum(1).mean()))


# ---------------------------------------------------------------- the peer methods
def gtsam_graphs(g):
    ids, I, J, Z, W = g
    full, diag = gtsam.NonlinearFactorGraph(), gtsam.NonlinearFactorGraph()
    for i, j, z, w in zip(ids[I].tolist(), ids[J].tolist(), Z, W):
        full.add(gtsam.BetweenFactorPose2(i, j, gtsam.Pose2(*z), gtsam.noiseModel.Gaussian.Information(w)))
        diag.add(gtsam.BetweenFactorPose2(i, j, gtsam.Pose2(*z), gtsam.noiseModel.Diagonal.Precisions(np.diag(w))))
    prior = gtsam.PriorFactorPose2(int(ids[0]), gtsam.Pose2(), gtsam.noiseModel.Isotropic.Sigma(3, 1e-6))
    full.add(prior)
    diag.add(prior)
    return full, diag


def to_values(ids, X):
    v = gtsam.Values()
    for i, p in zip(ids.tolist(), X):
        v.insert(i, gtsam.Pose2(*p))
    return v


def from_values(ids, v):
    return np.array([[p.x(), p.y(), p.theta()] for p in map(v.atPose2, ids.tolist())])


def lm_params():
    p = gtsam.LevenbergMarquardtParams()
    p.setMaxIterations(MAX_ITER)
    p.setRelativeErrorTol(REL_TOL)
    p.setAbsoluteErrorTol(1e-12)
    return p


def gtsam_lm(graph, init):
    opt = gtsam.LevenbergMarquardtOptimizer(graph, init, lm_params())
    return opt.optimize(), opt.iterations()


def gtsam_gnc(graph, init):
    p = gtsam.GncLMParams(lm_params())
    p.setLossType(gtsam.GncLossType.TLS)
    p.setKnownInliers([graph.size() - 1])  # the gauge prior
    return gtsam.GncLMOptimizer(graph, init, p).optimize(), None


def g2o_build(g, X, path):
    """A g2o SparseOptimizer (LM, block solver SE2, Eigen sparse Cholesky), smallest id fixed.  It
    loads a g2o file written to `path` (the graph, X as VERTEX_SE2): g2opy's add_vertex / add_edge
    slow down with every element already added (20 000 poses take over half a minute)."""
    ids, I, J, Z, W = g
    with open(path, "w") as fh:
        np.savetxt(fh, np.column_stack([ids, X]), fmt="VERTEX_SE2 %d %.17g %.17g %.17g")
        upper = W[:, [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]]
        np.savetxt(fh, np.column_stack([ids[I], ids[J], Z, upper]), fmt="EDGE_SE2 %d %d" + " %.17g" * 9)
    opt = g2o.SparseOptimizer()
    opt.set_algorithm(g2o.OptimizationAlgorithmLevenberg(g2o.BlockSolverSE2(g2o.LinearSolverEigenSE2())))
    if not opt.load(path) or len(opt.vertices()) != len(ids) or len(opt.edges()) != len(I):
        raise RuntimeError("g2o could not load the graph")
    verts = [opt.vertex(i) for i in ids.tolist()]
    verts[0].set_fixed(True)
    stop = g2o.SparseOptimizerTerminateAction()  # stops when (chi2_prev - chi2) / chi2 < threshold
    stop.set_gain_threshold(REL_TOL)
    stop.set_max_iterations(MAX_ITER)
    opt.add_post_iteration_action(stop)
    return opt, verts


def g2o_lm(opt, verts):
    opt.initialize_optimization()
    return verts, opt.optimize(MAX_ITER)


def as_array(ids, res):
    """(n,3) poses from gtsam Values or from the list of g2o vertices."""
    if isinstance(res, gtsam.Values):
        return from_values(ids, res)
    return np.array([v.estimate().to_vector() for v in res])


# ---------------------------------------------------------------- running in forked children
def vm_bytes(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) * 1024
    return None


def fault_in_mapped_files():
    """Map every readable file-backed page now (MADV_POPULATE_READ, Linux 5.14+): a forked child
    maps library code lazily, which would otherwise count as memory used by the step."""
    libc = ctypes.CDLL(None)
    libc.madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    for line in open("/proc/self/maps"):
        f = line.split()
        if len(f) >= 6 and f[5].startswith("/") and f[1].startswith("r"):
            a, b = (int(x, 16) for x in f[0].split("-"))
            libc.madvise(a, b - a, 22)  # failure (older kernel) only makes the RSS delta an upper bound


def forked(prepare, solve, ids, timeout):
    """In a child: prepare() untimed, solve(state) -> (result, iterations) timed (killed after
    `timeout` seconds unless 0), then the poses."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        try:
            state = prepare()
            fault_in_mapped_files()
            try:  # reset the peak-RSS mark so that VmHWM - VmRSS is this step's growth
                with open("/proc/self/clear_refs", "w") as fh:
                    fh.write("5")
                base = vm_bytes("VmRSS")
            except OSError:
                base = None
            signal.alarm(timeout)  # SIGALRM's default action ends the child
            t0 = time.perf_counter()
            res, iters = solve(state)
            dt = time.perf_counter() - t0
            signal.alarm(0)
            rss = vm_bytes("VmHWM") - base if base is not None else None
            out = ("ok", as_array(ids, res), dt, iters, rss)
        except BaseException as e:  # report any failure of the peer library to the parent
            out = ("error", f"{type(e).__name__}: {e}".strip())
        with os.fdopen(w, "wb") as fh:
            pickle.dump(out, fh)
        os._exit(0)
    os.close(w)
    with os.fdopen(r, "rb") as fh:
        data = fh.read()
    _, status = os.waitpid(pid, 0)
    if not data and os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGALRM:
        raise RuntimeError(f"timed out after {timeout} s")
    if not data:
        raise RuntimeError(f"crashed ({signal.Signals(os.WTERMSIG(status)).name})" if os.WIFSIGNALED(status)
                           else f"child exited with status {os.waitstatus_to_exitcode(status)}")
    out = pickle.loads(data)
    if out[0] == "error":
        raise RuntimeError(out[1])
    return out[1:]


def run_peers(args):
    t0 = time.perf_counter()
    g = read_graph(args.graph)
    ids = g[0]
    parse_s = time.perf_counter() - t0
    print(json.dumps({"graph": os.path.basename(args.graph), "poses": len(ids), "edges": len(g[1]),
                      "parse_s": parse_s}), flush=True)
    odo = odometry(g)
    full, diag = gtsam_graphs(g)
    with tempfile.TemporaryDirectory() as tmp:  # each child works on its own copy of the optimizer
        opt, verts = g2o_build(g, odo, os.path.join(tmp, "graph.g2o"))
    odo_values = to_values(ids, odo)
    est = {}

    def from_est(name):
        if name not in est:
            raise RuntimeError(f"no {name} estimate")
        return est[name]

    def g2o_from(name):
        for v, p in zip(verts, from_est(name)):
            v.set_estimate(g2o.SE2(*p))

    methods = {  # name: (untimed preparation, timed solve)
        "gtsam_lago": (lambda: diag, lambda d: (gtsam.lago.initialize(d), None)),
        "gtsam_lm_lago": (lambda: to_values(ids, from_est("gtsam_lago")), lambda v: gtsam_lm(full, v)),
        "gtsam_lm_odometry": (lambda: odo_values, lambda v: gtsam_lm(full, v)),
        "g2o_lm_odometry": (lambda: None, lambda _: g2o_lm(opt, verts)),
        "g2o_lm_lago": (lambda: g2o_from("gtsam_lago"), lambda _: g2o_lm(opt, verts)),
        "gtsam_gnc_tls_odometry": (lambda: odo_values, lambda v: gtsam_gnc(full, v)),
    }
    for name, (prepare, solve) in methods.items():
        if args.methods and name not in args.methods.split(","):
            continue
        out = {"name": name}
        try:
            runs = []
            while len(runs) < args.runs and not (runs and runs[0][1] > ONCE_S):
                runs.append(forked(prepare, solve, ids, args.timeout))
            X = runs[-1][0]
            est[name] = X
            out["chi2"] = chi2(X, g)
            out["seconds"] = statistics.median(r[1] for r in runs)
            out["runs_s"] = [r[1] for r in runs]
            out["iterations"] = runs[-1][2]
            rss = [r[3] for r in runs if r[3] is not None]
            out["rss_delta_bytes"] = int(statistics.median(rss)) if rss else None
            out["estimate"] = f"{args.out_prefix}.{name}.txt"
            write_poses(out["estimate"], ids, X)
        except Exception as e:  # a peer that fails is a result, not a crash of the harness
            out["error"] = str(e) or type(e).__name__
        print(json.dumps(out), flush=True)


# ---------------------------------------------------------------- the report of bench/compare
def json_lines(path):
    out = []
    for line in open(path):
        try:
            out.append(json.loads(line))
        except ValueError:
            pass
    return [d for d in out if isinstance(d, dict)]


def last_line(path):
    lines = [s.strip() for s in open(path) if s.strip()] if os.path.exists(path) else []
    return lines[-1] if lines else "no message"


def manifest_rows(path):
    """One row per estimate from bench/compare's manifest (tab-separated: dataset graph truth tool
    method estimate json rc stderr; vfslam rows hold K runs' JSON lines, peers rows peers.py's)."""
    rows = []
    for line in open(path):
        ds, graph, truth, tool, method, est, out, rc, err = line.rstrip("\n").split("\t")
        base = {"dataset": ds, "graph": graph, "truth": None if truth == "-" else truth}
        res = json_lines(out)
        if tool == "vfslam":
            r = dict(base, method="vfslam " + method, estimate=est)
            if rc != "0" or not res:
                r["error"] = f"exit {rc}: {last_line(err)}" if rc != "0" else "no JSON line from vfslam-solve"
            else:
                ms = [d.get("solve_ms") for d in res]
                peaks = [d["solve_heap_peak_bytes"] for d in res if d.get("solve_heap_peak_bytes") is not None]
                r.update(seconds=None if None in ms else statistics.median(ms) / 1e3,
                         peak_bytes=max(peaks) if peaks else None, claimed_chi2=res[-1].get("chi2"))
            rows.append(r)
            continue
        done = [d for d in res if "name" in d]
        rows += [dict(base, method=d["name"], estimate=d.get("estimate"), seconds=d.get("seconds"),
                      peak_bytes=d.get("rss_delta_bytes"), error=d.get("error")) for d in done]
        if rc != "0":
            rows.append(dict(base, method="peers (rest)", error=f"peers.py exit {rc}: {last_line(err)}"))
    return rows


def fmt(x, spec):
    return "n/a" if x is None else format(x, spec)


def report(args):
    rows, graphs, notes = manifest_rows(args.report), {}, []
    for r in rows:
        if r["graph"] not in graphs:
            graphs[r["graph"]] = read_graph(r["graph"])
        g = graphs[r["graph"]]
        if r.get("error"):
            continue
        try:
            P = read_poses(r["estimate"])
            r["X"] = np.array([P[i] for i in g[0].tolist()])
            r["chi2"] = chi2(r["X"], g)
        except (OSError, KeyError, ValueError, IndexError) as e:
            r["error"] = f"estimate unreadable ({type(e).__name__}: {e})"
            continue
        c = r.get("claimed_chi2")
        if c is not None and abs(c - r["chi2"]) > 1e-6 * max(1.0, r["chi2"]):
            notes.append(f"- {r['dataset']} {r['method']}: vfslam-solve printed chi2 {c:.9g}, "
                         f"its poses give {r['chi2']:.9g}")
    table = []
    for ds in dict.fromkeys(r["dataset"] for r in rows):
        rs = [r for r in rows if r["dataset"] == ds]
        g = graphs[rs[0]["graph"]]
        sec = {r["method"]: r.get("seconds") for r in rs if "chi2" in r}
        lago = sec.get("gtsam_lago")
        for m in ("gtsam_lm_lago", "g2o_lm_lago"):  # started from LAGO: count its time
            if sec.get(m) is not None and lago is not None:
                sec[m] += lago
        base = sec.get("gtsam_lm_lago")
        ok = [r for r in rs if "chi2" in r]
        best = min(ok, key=lambda r: r["chi2"])["X"] if ok else None
        truth = next((r["truth"] for r in rs if r["truth"]), None)
        if truth:
            P = read_poses(truth)
            truth = np.array([P[i] for i in g[0].tolist()])
        for r in rs:
            cells = [ds, len(g[0]), len(g[1]), r["method"]]
            if "chi2" not in r:
                table.append(cells + [f"failed: {r.get('error') or 'no result'}"] + [""] * 6)
                continue
            s, bk = sec[r["method"]], BEST_KNOWN.get(ds)
            table.append(cells + [
                f"{r['chi2']:.6g}", fmt(bk and r["chi2"] / bk, ".4f"), fmt(ate(r["X"][:, :2], best[:, :2]), ".3g"),
                fmt(ate(r["X"][:, :2], truth[:, :2]), ".3g") if truth is not None else "",
                fmt(s and s * 1e3, ".1f"), fmt(s and base and s / base, ".3g"),
                fmt(r.get("peak_bytes") and r["peak_bytes"] / 2**20, ".1f")])
    head = ["data set", "poses", "edges", "method", "chi2", "chi2 / best known", "ATE vs best (m)",
            "ATE vs truth (m)", "solver time (ms)", "time / GTSAM LAGO+LM", "peak memory (MiB)"]
    text = "\n".join([
        f"# vfslam against its peers, {args.date}", "", args.machine, "",
        "chi2: the g2o objective (sum e' W e, angle wrapped) of each estimate's poses, recomputed by "
        "bench/peers.py. Best known: intel 45.0047, MIT 41.1633, manhattan 3549.04, city10000 511.985. "
        "ATE: position RMSE after the best rigid 2-D alignment, against the lowest-chi2 estimate of the "
        "data set in this run, and for simulated cities against the simulator's truth. Time: vfslam's "
        "solve_ms; peers the solver wall time, graph parsing and construction excluded, and the *_lago "
        "rows include the LAGO time; medians over the runs. Peak memory: vfslam's solve_heap_peak_bytes; "
        "peers the growth of the process's peak RSS during that step (not comparable one to one).", "",
        "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        + ["| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |" for cells in table]
        + ([""] + notes if notes else [])) + "\n"
    with open(args.md, "w") as fh:
        fh.write(text)
    print(text, end="")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("graph", nargs="?")
    ap.add_argument("--out-prefix")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--methods", help="comma-separated subset of: " + ", ".join(METHODS))
    ap.add_argument("--timeout", type=int, default=0, help="seconds per run, 0 = none")
    ap.add_argument("--report")
    ap.add_argument("--md")
    ap.add_argument("--date", default=time.strftime("%Y-%m-%d"))
    ap.add_argument("--machine", default="")
    args = ap.parse_args()
    if args.report:
        report(args)
    elif args.graph and args.out_prefix and args.runs > 0:
        unknown = set((args.methods or "").split(",")) - set(METHODS) - {""}
        if unknown:
            ap.error(f"unknown method(s) {', '.join(sorted(unknown))}; known: {', '.join(METHODS)}")
        run_peers(args)
    else:
        ap.error("need GRAPH --out-prefix P [--runs K], or --report MANIFEST.tsv --md OUT.md")


if __name__ == "__main__":
    sys.exit(main())
