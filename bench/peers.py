#!/usr/bin/env python3
"""Peer solvers (GTSAM 4.3, g2o via g2opy 2.3) on a 2-D g2o pose graph, and the report of bench/compare.

usage: peers.py GRAPH.g2o --out-prefix P [--runs K] [--methods A,B,...] [--timeout S]
                [--start NAME=POSES]
  Loads the graph (EDGE_SE2 lines) once, then runs every method K times (once if a run takes over
  a minute), each run in a forked child (fresh heap, crash isolation, peak-RSS growth of that step
  alone).  Prints a header JSON line (graph, poses, edges) and one JSON line per method: name, chi2
  (g2o objective), chi2_gtsam (GTSAM objective), both computed here, seconds (median wall time;
  parsing and graph construction excluded), runs_s, cpu_s (median CPU time of the child over the
  same span), iterations (if the library says), rss_delta_bytes (median), or error.  Writes
  P.<name>.txt as "id x y theta" lines.  --start NAME=POSES ("id x y theta" or VERTEX_SE2 lines,
  e.g. vfslam-solve's -o) adds gtsam_lm_NAME and g2o_lm_NAME: each library's LM started there, a
  check of where each objective's nearest minimum lies, not a competitor.
usage: peers.py --report MANIFEST.tsv --md OUT.md [--machine TEXT] [--date D]
  MANIFEST.tsv (written by bench/compare): one line per vfslam-solve method or peers.py call, with
  its outputs.  Scores every estimate in both objectives (below; ATE against the lowest
  g2o-objective estimate of its data set and against the simulator's truth) and writes the
  Markdown table.

The two objectives, both over the EDGE_SE2 lines with their full information matrix W:
  g2o objective    sum e' W e, e = t2v(Z^-1 Xi^-1 Xj), angle wrapped to [-pi, pi)  (what g2o minimises)
  GTSAM objective  2 x NonlinearFactorGraph.error of one BetweenFactorPose2(i, j, Z,
                   Gaussian.Information(W)) per edge, i.e. sum e' W e with e = Pose2.Logmap(Z^-1 Xi^-1 Xj)
                   (what GTSAM minimises).  Factors only: no prior, so the figure is the pure
                   objective (both are invariant to a rigid motion of all poses).
They agree near a good optimum with small residuals and can differ by a factor or more elsewhere
(Logmap couples the translation to the angle); each library's LM finds minima of its own.
"""
import argparse, ctypes, json, os, pickle, signal, statistics, sys, tempfile, time
import numpy as np
import g2opy as g2o
import gtsam
from posegraph import ate, odometry, read_graph, read_poses, rotate, wrap

BEST_KNOWN = {"intel": 45.0047, "MIT": 41.1633, "manhattan": 3549.04, "city10000": 511.985}
MAX_ITER, REL_TOL = 200, 1e-10
ONCE_S = 60  # a method whose run takes longer than this is not repeated
METHODS = ["gtsam_lago", "gtsam_lm_lago", "gtsam_lm_odometry", "g2o_lm_odometry", "g2o_lm_lago",
           "gtsam_gnc_tls_odometry"]
START_METHODS = ["gtsam_lm_{}", "g2o_lm_{}"]  # with --start NAME=POSES


# ---------------------------------------------------------------- graph, chi2, poses (numpy only)
# read_graph, wrap, rotate, odometry, read_poses, ate: bench/posegraph.py


def chi2(X, g):
    """g2o objective sum e' W e, e = t2v(Z^-1 Xi^-1 Xj), angle wrapped; X is (n,3) in ids order."""
    _, I, J, Z, W = g
    rx, ry = rotate(-X[I, 2], X[J, 0] - X[I, 0], X[J, 1] - X[I, 1])
    ex, ey = rotate(-Z[:, 2], rx - Z[:, 0], ry - Z[:, 1])
    e = np.stack([ex, ey, wrap(X[J, 2] - X[I, 2] - Z[:, 2])], 1)
    return float(np.einsum("ni,nij,nj->", e, W, e))


def gtsam_objective_graph(g):
    """The GTSAM objective's factor graph: one BetweenFactorPose2 per EDGE_SE2 line, full
    information, no prior (gauge-free: the pure objective)."""
    ids, I, J, Z, W = g
    fg = gtsam.NonlinearFactorGraph()
    for i, j, z, w in zip(ids[I].tolist(), ids[J].tolist(), Z, W):
        fg.add(gtsam.BetweenFactorPose2(i, j, gtsam.Pose2(*z), gtsam.noiseModel.Gaussian.Information(w)))
    return fg


def chi2_gtsam(X, g, fg):
    """GTSAM objective of poses X (n,3, ids order): 2 x error, error = 0.5 sum e' W e."""
    return 2.0 * fg.error(to_values(g[0], X))


def write_poses(path, ids, X):
    np.savetxt(path, np.column_stack([ids, X]), fmt=["%d", "%.17g", "%.17g", "%.17g"])


# ---------------------------------------------------------------- the peer methods
def gtsam_graphs(g):
    """The graphs GTSAM solves: the objective's factors (full information) and their diagonal
    version (LAGO), each with the gauge prior (sigma 1e-6) at the origin on the smallest id."""
    ids, I, J, Z, W = g
    full, diag = gtsam_objective_graph(g), gtsam.NonlinearFactorGraph()
    for i, j, z, w in zip(ids[I].tolist(), ids[J].tolist(), Z, W):
        diag.add(gtsam.BetweenFactorPose2(i, j, gtsam.Pose2(*z), gtsam.noiseModel.Diagonal.Precisions(np.diag(w))))
    prior = gtsam.PriorFactorPose2(int(ids[0]), gtsam.Pose2(), gtsam.noiseModel.Isotropic.Sigma(3, 1e-6))
    full.add(prior)
    diag.add(prior)
    return full, diag


def rebase(X):
    """X moved rigidly so that its first pose is the origin (where the gauge prior / fixed vertex
    are); both objectives are unchanged."""
    c, s = np.cos(X[0, 2]), np.sin(X[0, 2])
    dx, dy = X[:, 0] - X[0, 0], X[:, 1] - X[0, 1]
    return np.column_stack([c * dx + s * dy, -s * dx + c * dy, wrap(X[:, 2] - X[0, 2])])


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
    """In a child: prepare() untimed, solve(state) -> (result, iterations) timed (wall and the
    child's CPU time; killed after `timeout` seconds unless 0), then the poses."""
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
            t0, c0 = time.perf_counter(), time.process_time()
            res, iters = solve(state)
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            signal.alarm(0)
            rss = vm_bytes("VmHWM") - base if base is not None else None
            out = ("ok", as_array(ids, res), dt, iters, rss, dc)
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
    starts = dict(s.split("=", 1) for s in args.start)
    t0 = time.perf_counter()
    g = read_graph(args.graph)
    ids = g[0]
    parse_s = time.perf_counter() - t0
    print(json.dumps({"graph": os.path.basename(args.graph), "poses": len(ids), "edges": len(g[1]),
                      "parse_s": parse_s}), flush=True)
    odo = odometry(*g[:4])
    full, diag = gtsam_graphs(g)
    objective = gtsam_objective_graph(g)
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

    for name, path in starts.items():  # --start: poses in ids order, first pose at the origin
        P = read_poses(path)
        est["start " + name] = rebase(np.array([P[i] for i in ids.tolist()]))

    methods = {  # name: (untimed preparation, timed solve)
        "gtsam_lago": (lambda: diag, lambda d: (gtsam.lago.initialize(d), None)),
        "gtsam_lm_lago": (lambda: to_values(ids, from_est("gtsam_lago")), lambda v: gtsam_lm(full, v)),
        "gtsam_lm_odometry": (lambda: odo_values, lambda v: gtsam_lm(full, v)),
        "g2o_lm_odometry": (lambda: None, lambda _: g2o_lm(opt, verts)),
        "g2o_lm_lago": (lambda: g2o_from("gtsam_lago"), lambda _: g2o_lm(opt, verts)),
        "gtsam_gnc_tls_odometry": (lambda: odo_values, lambda v: gtsam_gnc(full, v)),
    }
    checks = [m.format(name) for name in starts for m in START_METHODS]  # run whatever --methods says
    for name in starts:  # default arguments bind this iteration's name
        methods[START_METHODS[0].format(name)] = (
            lambda n=name: to_values(ids, from_est("start " + n)), lambda v: gtsam_lm(full, v))
        methods[START_METHODS[1].format(name)] = (
            lambda n=name: g2o_from("start " + n), lambda _: g2o_lm(opt, verts))
    for name, (prepare, solve) in methods.items():
        if args.methods and name not in args.methods.split(",") and name not in checks:
            continue
        out = {"name": name}
        try:
            runs = []
            while len(runs) < args.runs and not (runs and runs[0][1] > ONCE_S):
                runs.append(forked(prepare, solve, ids, args.timeout))
            X = runs[-1][0]
            est[name] = X
            out["chi2"] = chi2(X, g)
            out["chi2_gtsam"] = chi2_gtsam(X, g, objective)
            out["seconds"] = statistics.median(r[1] for r in runs)
            out["runs_s"] = [r[1] for r in runs]
            out["cpu_s"] = statistics.median(r[4] for r in runs)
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
                cpu = [d.get("cpu_ms") for d in res]
                peaks = [d["solve_heap_peak_bytes"] for d in res if d.get("solve_heap_peak_bytes") is not None]
                r.update(seconds=None if None in ms else statistics.median(ms) / 1e3,
                         cpu_seconds=None if None in cpu else statistics.median(cpu) / 1e3,
                         peak_bytes=max(peaks) if peaks else None, claimed_chi2=res[-1].get("chi2"))
            rows.append(r)
            continue
        done = [d for d in res if "name" in d]
        rows += [dict(base, method=d["name"], estimate=d.get("estimate"), seconds=d.get("seconds"),
                      cpu_seconds=d.get("cpu_s"), peak_bytes=d.get("rss_delta_bytes"), error=d.get("error"))
                 for d in done]
        if rc != "0":
            rows.append(dict(base, method="peers (rest)", error=f"peers.py exit {rc}: {last_line(err)}"))
    return rows


def fmt(x, spec):
    return "n/a" if x is None else format(x, spec)


SAME = 1e-6  # relative: two estimates this close in an objective are at the same minimum of it


def is_check(method):
    """gtsam_lm_NAME / g2o_lm_NAME started at another estimate (--start): not a competitor."""
    return method.startswith(("gtsam_lm_", "g2o_lm_")) and method.split("_lm_", 1)[1] not in (
        "lago", "odometry")


def lowest(rs, key):
    """'value (method, method, ...)': the lowest `key` of rows rs and every row within SAME of it."""
    ok = [r for r in rs if r.get(key) is not None and np.isfinite(r[key])]
    if not ok:
        return "n/a"
    m = min(r[key] for r in ok)
    who = [r["method"] for r in ok if r[key] <= m * (1 + SAME) + 1e-12]
    return f"{m:.9g} ({', '.join(who)})"


def report(args):
    rows, graphs, objectives, notes = manifest_rows(args.report), {}, {}, []
    for r in rows:
        if r["graph"] not in graphs:
            graphs[r["graph"]] = read_graph(r["graph"])
            objectives[r["graph"]] = gtsam_objective_graph(graphs[r["graph"]])
        g = graphs[r["graph"]]
        if r.get("error"):
            continue
        try:
            P = read_poses(r["estimate"])
            r["X"] = np.array([P[i] for i in g[0].tolist()])
            r["chi2"] = chi2(r["X"], g)
            r["chi2_gtsam"] = chi2_gtsam(r["X"], g, objectives[r["graph"]])
        except (OSError, KeyError, ValueError, IndexError) as e:
            r["error"] = f"estimate unreadable ({type(e).__name__}: {e})"
            continue
        c = r.get("claimed_chi2")
        if c is not None and abs(c - r["chi2"]) > 1e-6 * max(1.0, r["chi2"]):
            notes.append(f"- {r['dataset']} {r['method']}: vfslam-solve printed chi2 {c:.9g}, "
                         f"its poses give {r['chi2']:.9g}")
    table, minima = [], []
    for ds in dict.fromkeys(r["dataset"] for r in rows):
        rs = [r for r in rows if r["dataset"] == ds]
        g = graphs[rs[0]["graph"]]
        sec = {r["method"]: r.get("seconds") for r in rs if "chi2" in r}
        cpu = {r["method"]: r.get("cpu_seconds") for r in rs if "chi2" in r}
        for t in (sec, cpu):
            lago = t.get("gtsam_lago")
            for m in ("gtsam_lm_lago", "g2o_lm_lago"):  # started from LAGO: count its time
                if t.get(m) is not None and lago is not None:
                    t[m] += lago
        base = sec.get("gtsam_lm_lago")
        ok = [r for r in rs if "chi2" in r]
        best = min(ok, key=lambda r: r["chi2"])["X"] if ok else None
        truth = next((r["truth"] for r in rs if r["truth"]), None)
        if truth:
            P = read_poses(truth)
            truth = np.array([P[i] for i in g[0].tolist()])
        for r in rs:
            label = r["method"] + (" (check)" if is_check(r["method"]) else "")
            cells = [ds, len(g[0]), len(g[1]), label]
            if "chi2" not in r:
                table.append(cells + [f"failed: {r.get('error') or 'no result'}"] + [""] * 8)
                continue
            s, c, bk = sec[r["method"]], cpu[r["method"]], BEST_KNOWN.get(ds)
            table.append(cells + [
                f"{r['chi2']:.6g}", fmt(bk and r["chi2"] / bk, ".4f"), f"{r['chi2_gtsam']:.6g}",
                fmt(ate(r["X"][:, :2], best[:, :2]), ".3g"),
                fmt(ate(r["X"][:, :2], truth[:, :2]), ".3g") if truth is not None else "",
                fmt(s and s * 1e3, ".1f"), fmt(c and c * 1e3, ".1f"), fmt(s and base and s / base, ".3g"),
                fmt(r.get("peak_bytes") and r["peak_bytes"] / 2**20, ".1f")])
        minima.append(f"- {ds}: g2o objective {lowest(ok, 'chi2')}; GTSAM objective {lowest(ok, 'chi2_gtsam')}")
    head = ["data set", "poses", "edges", "method", "chi2 (g2o objective)", "chi2 / best known",
            "chi2 (GTSAM objective)", "ATE vs best (m)", "ATE vs truth (m)", "solver time (ms)",
            "CPU time (ms)", "time / GTSAM LAGO+LM", "peak memory (MiB)"]
    text = "\n".join([
        f"# vfslam against its peers, {args.date}", "", args.machine, "",
        "Every estimate is scored in both objectives by bench/peers.py from its poses, whoever produced "
        "it, over the same EDGE_SE2 lines with their full information matrix W. "
        "chi2 (g2o objective): sum e' W e, e = t2v(Z^-1 Xi^-1 Xj), angle wrapped (what g2o minimises). "
        "chi2 (GTSAM objective): 2 x NonlinearFactorGraph.error(values) of one BetweenFactorPose2 with "
        "noiseModel.Gaussian.Information(W) per edge, i.e. the same sum with e = Pose2.Logmap(Z^-1 Xi^-1 Xj) "
        "(what GTSAM minimises); the factors only, no gauge prior, so the figure is the pure objective "
        "(both objectives are invariant to a rigid motion of all poses). The two differ where residuals "
        "are large, so each library's LM stops at minima of its own objective. "
        "Best known (g2o objective): intel 45.0047, MIT 41.1633, manhattan 3549.04, city10000 511.985. "
        "ATE: position RMSE after the best rigid 2-D alignment, against the lowest g2o-objective estimate "
        "of the data set in this run, and for simulated cities against the simulator's truth. Time: "
        "vfslam's solve_ms; peers the solver wall time, graph parsing and construction excluded, and the "
        "*_lago rows include the LAGO time; medians over the runs. CPU time: over the same span, vfslam's "
        "cpu_ms (process CPU time), the peers' child-process CPU time. Rows marked (check) are GTSAM's / "
        "g2o's LM started at vfslam full's estimate: they show where each objective's nearest minimum "
        "lies, and are not competitors. Peak memory: vfslam's solve_heap_peak_bytes; peers the growth of "
        "the process's peak RSS during that step (not comparable one to one).", "",
        "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        + ["| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |" for cells in table]
        + ["", f"Lowest value of each objective in this run, and every estimate within {SAME:g} relative of it:", ""]
        + minima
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
    ap.add_argument("--start", action="append", default=[], metavar="NAME=POSES",
                    help="also run GTSAM LM and g2o LM from these poses (gtsam_lm_NAME, g2o_lm_NAME)")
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
        bad = [s for s in args.start if "=" not in s or not s.split("=", 1)[0].isidentifier()]
        if bad:
            ap.error(f"--start needs NAME=POSES with NAME a word, got {', '.join(bad)}")
        run_peers(args)
    else:
        ap.error("need GRAPH --out-prefix P [--runs K], or --report MANIFEST.tsv --md OUT.md")


if __name__ == "__main__":
    sys.exit(main())
