#!/usr/bin/env python3
"""bench/bridge.sh's statistics (Python 3 standard library only).

  bridge.py run DIR            one run's directory -> its result JSON on stdout
  bridge.py line RESULT.json   a one-line summary of a run (progress on stderr)
  bridge.py report WORK OUT --command C --commit H --machine M --started T --load L

A run directory holds: case.json, run.json (bench/bridge.sh), sim.json (vfslam-robot-sim's
summary), listener.jsonl (vfslam-listener --json: every status_t and pose_array_t), bridge.log
(the bridge's --log: every input it took, in the order it took them, with its receive time),
bridge.stat and bridge.mem (/proc/PID/stat and VmHWM/VmRSS read just before SIGTERM),
nft.counters (datagrams seen and dropped by the nftables rule, when there was one).

Definitions (also written under the table):
- published: edge messages vfslam-robot-sim numbered and sent (sim.json "edges"; with
  --drop-fraction the first transmission of some was skipped on purpose, they count).
- accepted: the bridge's edges_accepted in its STOPPING status_t.
- lost = published - accepted - edges_rejected (refused by the library or a full queue) -
  edges_pending (still held at the end).
- doubled = max(0, accepted - edges in the file (prefix)); and, from the bridge's log, edges
  logged more than once (the same source and seq, or for --legacy the same edge) and edges of the
  file missing from the log.
- closure-to-pose latency: for each loop-closure edge (ids not consecutive) the bridge took,
  t_pose - t_pub, where t_pub is the edge's utime (vfslam-robot-sim stamps it with CLOCK_REALTIME
  when it first publishes it, before any deliberate drop; a resend carries the same bytes) and
  t_pose the utime (CLOCK_REALTIME, stamped by the bridge after the solve) of the first
  pose_array_t the listener received whose num_edges is at least N, N being the number of edges
  in the bridge's graph just after that closure entered it.  N comes from replaying the bridge's
  log through the keyframe rule (bridge/README.md "Keyframes": an edge whose from_id is unknown is
  held until it is known); the graph only grows, so such a pose message was solved on a graph
  holding the closure.  Same host, same clock.
- throughput: edges in the graph / (solve start of the earliest pose_array_t with the final edge
  count - t_pub of the first edge); the solve start is utime - solve_ms.
"""
import json
import math
import os
import statistics
import struct
import sys

SYNC = 0xEDA1DA01


def last_json(path):
    with open(path) as f:
        lines = [l for l in f if l.startswith("{")]
    return json.loads(lines[-1]) if lines else {}


def file_edges(path):
    out = []
    with open(path) as f:
        for line in f:
            p = line.split()
            if p and p[0] in ("EDGE_SE2", "EDGE2"):
                out.append((int(p[1]), int(p[2]), float(p[3]), float(p[4]), float(p[5])))
    return out


def read_log(path):
    """(channel, recv_utime, payload) of every event; data = payload || CRC32C."""
    out = []
    with open(path, "rb") as f:
        buf = f.read()
    at = 0
    while at + 28 <= len(buf):
        sync, _num, ts, clen, dlen = struct.unpack_from(">IqqiI", buf, at)
        if sync != SYNC:
            raise ValueError("bad sync at byte %d of %s" % (at, path))
        at += 28
        ch = buf[at:at + clen].decode()
        at += clen
        data = buf[at:at + dlen]
        at += dlen
        # data = payload || CRC32C (spec19 "Event log record"); a log without the CRC holds the
        # payload alone: the three input types have fixed lengths, which tells them apart
        if len(data) not in (121, 105, 24) and len(data) - 4 in (121, 105, 24):
            data = data[:-4]
        out.append((ch, ts, data))
    return out


def decode_edge(payload):
    """sequenced_edge_t (121 bytes) or edge_t (105 bytes): (source, seq, edge dict)."""
    if len(payload) == 121:
        source, seq = struct.unpack_from(">qq", payload, 8)
        off = 24
    elif len(payload) == 105:
        source, seq, off = None, None, 8
    else:
        return None
    utime, fr, to, dx, dy, dth = struct.unpack_from(">qqqddd", payload, off)
    sensor = struct.unpack_from(">b", payload, off + 48 + 48)[0]
    return source, seq, {"utime": utime, "from": fr, "to": to, "key": (fr, to, dx, dy, dth),
                         "sensor": sensor}


def pct(sorted_vals, p):
    """Nearest rank."""
    if not sorted_vals:
        return None
    k = max(1, int(math.ceil(p / 100.0 * len(sorted_vals))))
    return sorted_vals[k - 1]


def graph_counts(edges):
    """Replay the keyframe rule on the logged edges, in order: for each, the number of edges in
    the graph just after it entered (None while it is held)."""
    known, held, n = set(), [], 0
    after = [None] * len(edges)

    def apply(i):
        nonlocal n
        e = edges[i]
        made = False
        if not known:
            known.update((e["from"], e["to"]))
            made = True
        elif e["to"] not in known:
            known.add(e["to"])
            made = True
        n += 1
        after[i] = n
        return made

    for i, e in enumerate(edges):
        if not known or e["from"] in known:
            if apply(i):
                progress = True
                while progress:
                    progress = False
                    keep = []
                    for j in held:
                        if edges[j]["from"] in known:
                            if apply(j):
                                progress = True
                        else:
                            keep.append(j)
                    held = keep
        else:
            held.append(i)
    return after, len(held)


def run(d):
    case = json.load(open(os.path.join(d, "case.json")))
    rj = json.load(open(os.path.join(d, "run.json")))
    sim = last_json(os.path.join(d, "sim.json"))
    fedges = file_edges(case["file"])
    batch = last_json(case["file"][:-4] + ".batch.json")
    statuses, poses = [], []
    with open(os.path.join(d, "listener.jsonl")) as f:
        for line in f:
            if not line.startswith("{"):
                continue
            m = json.loads(line)
            if m.get("type") == "status":
                statuses.append(m)
            elif m.get("type") == "pose_array":
                poses.append(m)
    stop = [s for s in statuses if s["code_name"] == "STOPPING"]
    final = stop[-1] if stop else statuses[-1]
    codes = {}
    for s in statuses:
        codes[s["code_name"]] = codes.get(s["code_name"], 0) + 1

    # the log: what the bridge took, in order
    logged = []
    for ch, ts, payload in read_log(os.path.join(d, "bridge.log")):
        if ch != "VFSLAM_EDGE":
            continue
        dec = decode_edge(payload)
        if dec is None:
            continue
        source, seq, e = dec
        e["recv"] = ts
        e["source"], e["seq"] = source, seq
        logged.append(e)
    seqkeys = [(e["source"], e["seq"]) for e in logged if e["seq"] is not None]
    seq_twice = len(seqkeys) - len(set(seqkeys))
    want = {}
    for k in fedges:
        want[k] = want.get(k, 0) + 1
    have = {}
    for e in logged:
        have[e["key"]] = have.get(e["key"], 0) + 1
    log_missing = sum(max(0, c - have.get(k, 0)) for k, c in want.items())
    log_extra = sum(max(0, c - want.get(k, 0)) for k, c in have.items())

    # latency
    after, still_held = graph_counts(logged)
    ps = sorted(poses, key=lambda p: p["utime"])
    run_max, best = [], -1
    for p in ps:
        best = max(best, p["num_edges"])
        run_max.append(best)
    lat = []
    for e, n in zip(logged, after):
        if n is None or abs(e["from"] - e["to"]) == 1:
            continue
        lo, hi = 0, len(ps)
        while lo < hi:
            mid = (lo + hi) // 2
            if run_max[mid] >= n:
                hi = mid
            else:
                lo = mid + 1
        if lo < len(ps):
            lat.append((ps[lo]["utime"] - e["utime"]) * 1e-3)
    lat.sort()
    closures_file = sum(1 for k in fedges if abs(k[0] - k[1]) != 1)

    # throughput
    t_first = min(e["utime"] for e in logged) if logged else None
    thr = None
    if ps and t_first is not None:
        top = max(p["num_edges"] for p in ps)
        first_top = min((p for p in ps if p["num_edges"] == top), key=lambda p: p["utime"])
        span = (first_top["utime"] - first_top["solve_ms"] * 1e3 - t_first) * 1e-6
        thr = top / span if span > 0 else None
    pub_span = ((max(e["utime"] for e in logged) - t_first) * 1e-6) if logged else None

    answers = [p for p in poses if p["seq"] == 4242]
    ans = answers[0] if answers else None
    chi2_rel = (ans["chi2"] - batch["chi2"]) / batch["chi2"] if ans and batch else None

    cpu_s, mem = None, {}
    if os.path.exists(os.path.join(d, "bridge.stat")):
        stat = open(os.path.join(d, "bridge.stat")).read()
        fields = stat[stat.rindex(")") + 2:].split()
        cpu_s = (int(fields[11]) + int(fields[12])) / float(rj["clk_tck"])
        for line in open(os.path.join(d, "bridge.mem")):
            k, v = line.split(":")
            mem[k] = int(v.split()[0])
    nft = None
    p = os.path.join(d, "nft.counters")
    if os.path.exists(p):
        c = [int(x) for x in open(p).read().split()]
        if len(c) == 2:
            nft = {"datagrams": c[0], "dropped": c[1]}

    published = sim.get("edges", len(fedges))
    accepted = final["edges_accepted"]
    lost = published - accepted - final["edges_rejected"] - final["edges_pending"]
    return {
        "case": case["case"], "round": case["round"], "rate": case["rate"], "drop": case["drop"],
        "file_edges": len(fedges), "file_closures": closures_file,
        "published": published, "accepted": accepted, "rejected": final["edges_rejected"],
        "pending": final["edges_pending"], "lost": lost,
        "doubled": max(0, accepted - len(fedges)),
        "log_edges": len(logged), "log_seq_twice": seq_twice, "log_missing": log_missing,
        "log_extra": log_extra, "replay_held_at_end": still_held,
        "duplicates": final["duplicates"], "legacy_inputs": final["legacy_inputs"],
        "resend_requests": final["resend_requests"],
        "sim_resend_requests": sim.get("resend_requests"), "sim_resent": sim.get("resent"),
        "sim_resend_unavailable": sim.get("resend_unavailable"),
        "dropped_on_purpose": sim.get("dropped_on_purpose"), "heartbeats": sim.get("heartbeats"),
        "kernel_drops": final["kernel_drops"], "seqs_missing": final["seqs_missing"],
        "seqs_given_up": final["seqs_given_up"], "gap_unfilled_msgs": codes.get("GAP_UNFILLED", 0),
        "pending_evicted": final["pending_evicted"], "pending_expired": final["pending_expired"],
        "solves": final["solves"], "inputs": final["inputs"], "solves_coalesced": final["solves_coalesced"],
        "poses_received": len(poses), "status_codes": codes,
        "stopping_seen": bool(stop),
        "throughput": thr, "publish_span_s": pub_span,
        "offered_rate": (len(logged) - 1) / pub_span if pub_span else None,
        "latency_n": len(lat), "latency_p50_ms": pct(lat, 50), "latency_p95_ms": pct(lat, 95),
        "latency_max_ms": lat[-1] if lat else None,
        "cpu_s": cpu_s, "wall_s": rj["wall_s"], "vmhwm_kb": mem.get("VmHWM"),
        "chi2": ans["chi2"] if ans else None, "chi2_batch": batch.get("chi2"),
        "chi2_rel": chi2_rel, "answer_edges": ans["num_edges"] if ans else None,
        "answer_retries": rj["retries"], "answers": len(answers), "nft": nft,
        "load": [case["load_start"], rj["load_end"]],
        "outcome": rj.get("outcome", "answered"), "bridge_rc": rj.get("bridge_rc", 0),
    }


def fmt(v, d=1):
    if v is None:
        return "–"
    if isinstance(v, int):
        return "{:,}".format(v).replace(",", " ")
    return ("%%.%df" % d) % v


def line(path):
    r = json.load(open(path))
    lat = r["latency_p50_ms"], r["latency_p95_ms"], r["latency_max_ms"]
    return ("%s.%d: published %s accepted %s lost %s doubled %s dups %s resend %s kdrops %s "
            "given_up %s thr %s/s lat %s/%s/%s ms cpu %.2fs wall %.1fs hwm %d MB chi2_rel %s "
            "retries %d %s rc %s"
            % (r["case"], r["round"], r["published"], r["accepted"], r["lost"], r["doubled"],
               r["duplicates"], r["resend_requests"], r["kernel_drops"], r["seqs_given_up"],
               fmt(r["throughput"], 0), fmt(lat[0]), fmt(lat[1]), fmt(lat[2]), r["cpu_s"] or -1,
               r["wall_s"], (r["vmhwm_kb"] or 0) // 1024,
               "%.2e" % r["chi2_rel"] if r["chi2_rel"] is not None else "–", r["answer_retries"],
               r["outcome"], r["bridge_rc"]))


CASES = [
    ("r100", "100 /s (first 3 000 edges)", "none"),
    ("r1000", "1 000 /s", "none"),
    ("r10000", "10 000 /s", "none"),
    ("r0", "flat out", "none"),
    ("nft100", "100 /s (first 3 000 edges)", "nft 1 %"),
    ("nft1000", "1 000 /s", "nft 1 %"),
    ("nft10000", "10 000 /s", "nft 1 %"),
    ("nft0", "flat out", "nft 1 %"),
    ("df0", "flat out", "publisher --drop-fraction 0.01"),
    ("legacy0", "flat out, `--legacy`", "none"),
]


def spread(vals, d=1, scale=1.0):
    vals = [v * scale if scale != 1.0 else v for v in vals if v is not None]
    if not vals:
        return "–"
    med = statistics.median(vals)
    if all(isinstance(v, int) for v in vals) and scale == 1.0:
        med = int(med) if med == int(med) else med
        if min(vals) == max(vals):
            return fmt(vals[0])
        return "%s (%s–%s)" % (fmt(med) if isinstance(med, int) else fmt(med, 1),
                               fmt(min(vals)), fmt(max(vals)))
    if len(vals) == 1:
        return fmt(med, d)
    return "%s (%s–%s)" % (fmt(med, d), fmt(min(vals), d), fmt(max(vals), d))


def report(work, out, command, commit, machine, started, load):
    res = {}
    rdir = os.path.join(work, "runs")
    for name in sorted(os.listdir(rdir)):
        p = os.path.join(rdir, name, "result.json")
        if os.path.exists(p):
            r = json.load(open(p))
            res.setdefault(r["case"], []).append(r)
    rounds = max(len(v) for v in res.values())
    L = []
    L.append("# Bridge delivery: throughput, loss and latency over udpm://\n")
    L.append("Generated by `%s` at commit %s, %s; machine: %s; load average (1, 5, 15 min) %s "
             "(start / end). Every case once per round, round robin; %d round(s). Cells: median "
             "(min–max) over the rounds.\n" % (command, commit, started, machine, load, rounds))
    first = next(iter(res.values()))[0]
    L.append("Graph: `vfslam-sim --keyframes 10000 --seed 1` (%d edges, %d loop closures); at 100 "
             "edges/s its first 3 000 edges (`--count`-like prefix file, %s loop closures), so a "
             "run takes 30 s. Publisher: `vfslam-robot-sim --g2o FILE --rate R --final-solve 4242` "
             "(R = 0: flat out), default delivery settings (history 65536, heartbeat 0.5 s, linger "
             "until every message is acknowledged, at most 30 s). Bridge: default settings plus "
             "`--log` (policy loop-closure: a solve after every closure, put off while more input "
             "waits, at most 100 ms; receive buffer sized by `--expected-rate 10000`, capped by "
             "the kernel's net.core.rmem_max). All three processes in one private network namespace "
             "(`unshare -n`, multicast on lo).\n"
             % (first["file_edges"] if first["rate"] != 100 else 12463,
                first["file_closures"] if first["rate"] != 100 else 2464,
                next((r["file_closures"] for v in res.values() for r in v if r["rate"] == 100),
                     "–")))
    L.append("Deliberate loss: **nft 1 %**: an nftables rule on the namespace's input hook, `udp "
             "dport 7667 numgen random mod 100 0 drop`: 1 % of all datagrams on the bus at random, "
             "every direction (edges, resend requests, resends, poses, status; a dropped datagram "
             "is lost for every receiver); removed after the answer to 4242, before SIGTERM, so "
             "that STOPPING arrives. tc netem, which the issue names, is not available in this "
             "kernel (`tc qdisc add dev lo root netem loss 1%`: \"Specified qdisc kind is "
             "unknown\"). **publisher --drop-fraction 0.01**: vfslam-robot-sim skips the first "
             "transmission of 1 % of its messages (deterministic in the source id), nothing else "
             "is lost on purpose.\n")
    L.append("| rate | deliberate loss | edges published | accepted (file) | lost | doubled | "
             "duplicates dropped | resend requests | kernel drops | GAP_UNFILLED (seqs) | "
             "throughput, edges/s | closure-to-pose latency p50 / p95 / max, ms | bridge CPU s "
             "(wall s) | bridge peak RSS, MB | final chi2 − batch, relative |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for key, rate, drop in CASES:
        rs = res.get(key)
        if not rs:
            continue
        g = lambda k: [r[k] for r in rs]
        latc = "%s / %s / %s" % (spread(g("latency_p50_ms")), spread(g("latency_p95_ms")),
                                 spread(g("latency_max_ms"), 0))
        chi = [r["chi2_rel"] for r in rs]
        chis = ("%.1e … %.1e" % (min(chi), max(chi)) if None not in chi and len(chi) > 1
                else ("%.1e" % chi[0] if None not in chi else "–"))
        nbad = sum(1 for r in rs if r["outcome"] != "answered" or r["bridge_rc"] != 0)
        if nbad:
            rate = "%s — **%d of %d runs failed** (see below)" % (rate, nbad, len(rs))
        L.append("| %s | %s | %s | %s (%s) | %s | %s | %s | %s | %s | %s | %s | %s | %s (%s) | %s | %s |"
                 % (rate, drop, spread(g("published")), spread(g("accepted")),
                    fmt(rs[0]["file_edges"]), spread(g("lost")), spread(g("doubled")),
                    spread(g("duplicates")), spread(g("resend_requests")),
                    spread(g("kernel_drops")), spread(g("seqs_given_up")),
                    spread(g("throughput"), 0), latc, spread(g("cpu_s"), 2),
                    spread(g("wall_s"), 1), spread(g("vmhwm_kb"), 1, 1 / 1024.0), chis))
    L.append("")
    L.append("Targets: 0 edges lost or doubled at every rate, clean and with 1 % dropped; the final "
             "chi2 equal to the batch solve's (`vfslam-solve FILE --stats`) to 1e-9 relative.\n")
    # per-case verdicts
    L.append("Per case, all rounds:\n")
    for key, rate, drop in CASES:
        rs = res.get(key)
        if not rs:
            continue
        lost = [r["lost"] for r in rs]
        dbl = [r["doubled"] for r in rs]
        logm = [r["log_missing"] for r in rs]
        loge = [r["log_extra"] + r["log_seq_twice"] for r in rs]
        chi_ok = all(r["chi2_rel"] is not None and abs(r["chi2_rel"]) <= 1e-9 for r in rs)
        ok = max(lost) == 0 and max(dbl) == 0 and max(logm) == 0 and max(loge) == 0
        extra = []
        nft = [r["nft"] for r in rs if r["nft"]]
        if nft:
            extra.append("nft dropped %s of %s datagrams" % (
                "/".join(str(n["dropped"]) for n in nft),
                "/".join(str(n["datagrams"]) for n in nft)))
        dp = [r["dropped_on_purpose"] for r in rs if r["dropped_on_purpose"]]
        if dp:
            extra.append("first transmissions skipped %s" % "/".join(map(str, dp)))
        extra.append("publisher: resend requests taken %s, messages resent %s, unavailable %s, "
                     "heartbeats %s" % tuple("/".join(str(r[k]) for r in rs) for k in (
                         "sim_resend_requests", "sim_resent", "sim_resend_unavailable",
                         "heartbeats")))
        extra.append("offered rate %s edges/s" % "/".join(fmt(r["offered_rate"], 0) for r in rs))
        extra.append("solves %s (coalesced %s), pose messages received %s"
                     % ("/".join(str(r["solves"]) for r in rs),
                        "/".join(str(r["solves_coalesced"]) for r in rs),
                        "/".join(str(r["poses_received"]) for r in rs)))
        extra.append("closures timed %s of %d" % ("/".join(str(r["latency_n"]) for r in rs),
                                                  rs[0]["file_closures"]))
        if any(r["answer_retries"] for r in rs):
            extra.append("solve request sent again %s" % "/".join(str(r["answer_retries"]) for r in rs))
        odd = {}
        for r in rs:
            for c, n in r["status_codes"].items():
                if c not in ("OK", "STARTED", "STOPPING"):
                    odd[c] = odd.get(c, []) + [n]
        if odd:
            extra.append("status codes seen: " + ", ".join("%s %s" % (c, "/".join(map(str, v)))
                                                           for c, v in sorted(odd.items())))
        bad = [r for r in rs if r["outcome"] != "answered" or r["bridge_rc"] != 0]
        if bad:
            ok = False
            extra.insert(0, "**FAILED runs: %s**" % ", ".join(
                "round %d: %s (exit status %d; at inputs %s, edges accepted %d, pending %d, "
                "seqs given up %d)" % (r["round"], r["outcome"], r["bridge_rc"], r.get("inputs"),
                                       r["accepted"], r["pending"], r["seqs_given_up"])
                for r in bad))
        if not all(r["stopping_seen"] for r in rs):
            extra.append("STOPPING not received in %d run(s): the last status used"
                         % sum(1 for r in rs if not r["stopping_seen"]))
        L.append("- %s, %s: lost %s, doubled %s; log against the file: missing %s, extra %s; "
                 "chi2 %s 1e-9: **%s**. %s." % (
                     rate, drop, "/".join(map(str, lost)), "/".join(map(str, dbl)),
                     "/".join(map(str, logm)), "/".join(map(str, loge)),
                     "within" if chi_ok else "NOT within",
                     "met" if ok and chi_ok else "not met", "; ".join(extra)))
    L.append("")
    L.append("Definitions. **published**: edge messages the publisher numbered and sent "
             "(`vfslam-robot-sim`'s `edges`; a first transmission skipped on purpose counts). "
             "**accepted**: the bridge's `edges_accepted` in its STOPPING status_t. **lost** = "
             "published − accepted − edges_rejected (refused by the library or a full queue) − "
             "edges_pending (held at the end). **doubled** = accepted beyond the file's edge "
             "count; the bullet list also checks the bridge's log against the file edge by edge "
             "(missing: a file edge the log lacks; extra: a logged edge beyond the file's "
             "multiplicity, or a (source, seq) logged twice). **duplicates dropped**, **resend "
             "requests**, **kernel drops** (datagrams the kernel dropped at the bridge's sockets), "
             "**GAP_UNFILLED** (`seqs_given_up`): the bridge's STOPPING counters. "
             "**throughput**: edges in the graph / (start of the earliest solve on the complete "
             "graph (utime − solve_ms of that pose_array_t) − publication of the first edge). "
             "**closure-to-pose latency**: for every loop-closure edge (ids not consecutive) the "
             "bridge took, from its publication (the edge's utime: CLOCK_REALTIME when "
             "vfslam-robot-sim first published it, before a deliberate skip; a resend carries the "
             "same bytes) to the utime (CLOCK_REALTIME when the bridge published it, after the "
             "solve) of the first pose_array_t the listener received whose num_edges is at least "
             "the size of the bridge's graph just after that closure entered it (the bridge's log "
             "replayed through the keyframe rule; the graph only grows, so that pose message "
             "includes the closure). Nearest-rank percentiles. A pose message lost on the way "
             "(nft) moves a closure to the next one. **bridge CPU**: utime + stime from "
             "/proc/PID/stat after the answer to 4242, before SIGTERM; **wall**: publisher start "
             "to that answer. **peak RSS**: VmHWM at the same moment (the arena, 20 000 nodes "
             "and 40 000 edges by default, is allocated at start). **final chi2**: the answer to "
             "the solve request 4242 against `vfslam-solve FILE --stats`.\n")
    open(out, "w").write("\n".join(L) + "\n")


def main():
    if len(sys.argv) >= 3 and sys.argv[1] == "run":
        print(json.dumps(run(sys.argv[2])))
    elif len(sys.argv) >= 3 and sys.argv[1] == "line":
        print(line(sys.argv[2]))
    elif len(sys.argv) >= 4 and sys.argv[1] == "report":
        a = sys.argv[4:]
        opt = dict(zip(a[0::2], a[1::2]))
        report(sys.argv[2], sys.argv[3], opt["--command"], opt["--commit"], opt["--machine"],
               opt["--started"], opt["--load"])
    else:
        print(__doc__, file=sys.stderr)
        sys.exit(2)


if __name__ == "__main__":
    main()
