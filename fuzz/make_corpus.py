#!/usr/bin/env python3
"""Write the seed corpora of the fuzz targets (fuzz/README.md).

    fuzz/make_corpus.py [--sim build/bin/vfslam-sim] [--out fuzz/corpus]

fuzz_g2o_reader: small simulated graphs (vfslam-sim: plain, GPS, false closures, TORO, VERTEX
lines, CRLF and comments) and hand-written malformed lines, one defect a file.
fuzz_api_sequence: byte sequences in the decoder's format (fuzz/api_sequence.c), each a short
robot session or a hostile corner: extreme ids, NaN and denormals, capacity, GPS, config changes,
file loads, NULL and init probes.
fuzz_lcm_bridge: valid edge_t / gps_t / solve_request_t payloads in the harness's framing
(fuzz/fuzz_lcm_bridge.c), and a few broken ones.

The seeds are committed; run this again only to change them.
"""
import argparse
import os
import struct
import subprocess
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))


def write(dirname, name, data):
    os.makedirs(dirname, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(dirname, name), "wb") as f:
        f.write(data)


# --- g2o reader seeds -------------------------------------------------------------------------

def sim(sim_bin, args):
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "g.g2o")
        subprocess.run([sim_bin, *args, "-o", out], check=True, stdout=subprocess.DEVNULL)
        with open(out) as f:
            return f.read()


def to_toro(text):
    """EDGE_SE2 i j dx dy dth I11 I12 I13 I22 I23 I33 -> EDGE2 with TORO's I11 I12 I22 I33 I13 I23."""
    out = []
    for line in text.splitlines():
        t = line.split()
        if t and t[0] == "EDGE_SE2":
            i11, i12, i13, i22, i23, i33 = t[6:12]
            out.append(" ".join(["EDGE2", *t[1:6], i11, i12, i22, i33, i13, i23]))
        else:
            out.append(line)
    return "\n".join(out) + "\n"


def g2o_seeds(sim_bin, out):
    d = os.path.join(out, "fuzz_g2o_reader")
    if sim_bin:
        base = sim(sim_bin, ["--keyframes", "25", "--seed", "3", "--blocks", "2"])
        write(d, "sim_25.g2o", base)
        write(d, "sim_40_gps.g2o", sim(sim_bin, ["--keyframes", "40", "--seed", "5", "--blocks", "2",
                                                 "--gps-every", "5"]))
        write(d, "sim_40_false_loops.g2o", sim(sim_bin, ["--keyframes", "40", "--seed", "7", "--blocks",
                                                         "2", "--loop-prob", "0.9", "--false-loops", "0.5"]))
        write(d, "sim_25_toro.graph", to_toro(base))
        write(d, "sim_25_crlf_comments.g2o",
              "# vfslam-sim, CRLF\r\n" + base.replace("\n", "  # c\r\n"))
        lines = base.splitlines()
        verts = "".join("VERTEX_SE2 %d 0 0 0\n" % k for k in range(25, -1, -1))
        write(d, "sim_25_vertices_reversed.g2o", verts + "\n".join(lines) + "\n")
    hand = {
        "one_edge.g2o": "EDGE_SE2 0 1 1 0 0 100 0 0 100 0 400\n",
        "vertex_only.g2o": "VERTEX_SE2 7 1 2 3\n",
        "empty.g2o": "",
        "blank_and_comments.g2o": "\n# nothing\n   \t\n#\n",
        "unknown_tags.g2o": "FIX 0\nPARAMS_SE2OFFSET 0 0 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n",
        "gps_local.g2o": ("EDGE_SE2 0 1 1 0 0 100 0 0 100 0 400\nEDGE_SE2 1 2 1 0 0 100 0 0 100 0 400\n"
                          "GPS_LOCAL 0 0 0 1\nGPS_LOCAL 2 2 0.1 1\n"),
        "gps_fix.g2o": ("EDGE_SE2 0 1 10 0 0 100 0 0 100 0 400\nEDGE_SE2 1 2 10 0 1.57 100 0 0 100 0 400\n"
                        "GPS_FIX 0 48.8566 2.3522 1.5\nGPS_FIX 2 48.8567 2.3524 1.5\n"),
        "extreme_ids.g2o": ("EDGE_SE2 -9223372036854775808 9223372036854775807 1 0 0 1 0 0 1 0 1\n"
                            "EDGE_SE2 9223372036854775807 9223372036854775806 1 0 0 1 0 0 1 0 1\n"),
        "denormal_info.g2o": "EDGE_SE2 0 1 1 0 0 4.9e-324 0 0 4.9e-324 0 4.9e-324\n",
        "huge_values.g2o": "EDGE_SE2 0 1 1e308 -1.7976931348623157e308 1e300 1e300 0 0 1e300 0 1e300\n",
        "underflow.g2o": "EDGE_SE2 0 1 1e-400 0 0 1 0 0 1 0 1\n",
        "bad_too_few.g2o": "EDGE_SE2 0 1 1 0 0 1 0 0 1 0\n",
        "bad_too_many.g2o": "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1 1\n",
        "bad_nan.g2o": "EDGE_SE2 0 1 nan 0 0 1 0 0 1 0 1\n",
        "bad_inf.g2o": "EDGE_SE2 0 1 1 0 0 inf 0 0 1 0 1\n",
        "bad_overflow.g2o": "EDGE_SE2 0 1 1e999 0 0 1 0 0 1 0 1\n",
        "bad_id_range.g2o": "EDGE_SE2 0 9223372036854775808 1 0 0 1 0 0 1 0 1\n",
        "bad_id_float.g2o": "EDGE_SE2 0 1.0 1 0 0 1 0 0 1 0 1\n",
        "bad_hexfloat.g2o": "EDGE_SE2 0 1 0x1p3 0 0 1 0 0 1 0 1\n",
        "bad_trailing.g2o": "EDGE_SE2 0 1 1x 0 0 1 0 0 1 0 1\n",
        "bad_nul.g2o": b"EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\nEDGE_SE2 1 2 1\x00 0 0 1 0 0 1 0 1\n",
        "bad_self_loop.g2o": "EDGE_SE2 3 3 1 0 0 1 0 0 1 0 1\n",
        "bad_not_pd.g2o": "EDGE_SE2 0 1 1 0 0 1 2 0 1 0 1\n",
        "bad_gps_range.g2o": "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\nGPS_FIX 0 91 0 1\n",
        "bad_gps_std.g2o": "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\nGPS_LOCAL 1 0 0 0\n",
        "bad_gps_unknown_node.g2o": "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\nGPS_LOCAL 5 0 0 1\n",
        "bad_mixed_gps.g2o": ("EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\nGPS_LOCAL 0 0 0 1\n"
                              "GPS_FIX 1 48 2 1\n"),
        "bad_last_line.g2o": "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\nEDGE_SE2 1 2 1 0 0 1 0 0 1 0 -1\n",
        "long_line.g2o": "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 " + "0" * 3000 + "1\n",
        "no_newline.g2o": "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1",
        "vertex_nan.g2o": "VERTEX_SE2 0 nan 0 0\nEDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n",
    }
    for name, text in hand.items():
        write(d, name, text)


# --- API sequence seeds -----------------------------------------------------------------------

def nice(v):
    """The selector byte of a small multiple of 1/8 (rd_double: 40..223 -> (b - 132) / 8)."""
    b = int(round(v * 8)) + 132
    assert 40 <= b < 224, v
    return b


# rd_double selectors of the hostile table (fuzz/api_sequence.c hostile())
H = {"0": 0, "-0": 1, "1": 2, "-1": 3, "nan": 4, "-nan": 5, "inf": 6, "-inf": 7, "dblmin": 8,
     "denorm": 9, "tiny": 10, "1e308": 12, "-1e308": 13, "dblmax": 14, "1e-300": 17, "1e300": 18,
     "pi": 23, "3pi": 25, "90": 29, "180": 31, "100": 35, "400": 36, "snan": 37}


class Seq:
    def __init__(self, nodes=8, edges=16, gps=4, cfg=1):
        self.b = bytearray([nodes - 1, edges - 1, gps, cfg])

    def kf(self, idb, ts):
        self.b += bytes([0, idb, ts])
        return self

    def edge(self, a, b, dx, dy, dth, info=(3,), sensor=0):
        self.b += bytes([2, a, b, dx, dy, dth, *info, sensor])
        return self

    def gps_local(self, idb, e, n, s):
        self.b += bytes([5, idb, e, n, s])
        return self

    def gps(self, idb, lat, lon, s):
        self.b += bytes([6, idb, lat, lon, s])
        return self

    def solve(self, flags=1):
        self.b += bytes([7, flags])
        return self

    def update(self, flags=0):
        self.b += bytes([8, flags])
        return self

    def config(self, *changes):
        self.b += bytes([9, len(changes) - 1])
        for c in changes:
            self.b += bytes(c)
        return self

    def read(self, ni=0, ei=0, gi=0, idb=0, code=0, src=1):
        self.b += bytes([10, ni, ei, gi, idb, code, src])
        return self

    def geo(self, idb=0, flags=1):
        self.b += bytes([11, idb, flags])
        return self

    def load(self, text):
        data = text.encode()
        assert len(data) < 256
        self.b += bytes([12, len(data)]) + data
        return self

    def round_trip(self):
        self.b += bytes([13])
        return self

    def init_probe(self, b0, b1, b2, mode):
        self.b += bytes([14, b0, b1, b2, mode])
        return self

    def null_probe(self, sel=0):
        self.b += bytes([15, sel])
        return self


def chain(seq, n, closure=True):
    for k in range(n):
        seq.kf(k, nice(0.125 * k))
    for k in range(n - 1):
        seq.edge(k, k + 1, nice(1.0), nice(0.125), nice(0.25))
    if closure and n > 3:
        seq.edge(0, n - 1, nice(-1.0), nice(2.0), nice(-0.5), sensor=5)
    return seq


def api_seeds(out):
    d = os.path.join(out, "fuzz_api_sequence")
    seeds = {}
    seeds["chain_solve"] = chain(Seq(), 6).solve().read(3, 2, 0, 3).geo(5).round_trip()
    for m in range(3):
        cfg = m << 1  # method m, covariance weights, cholesky, outliers keep, on demand
        seeds["chain_method_%d" % m] = chain(Seq(cfg=cfg), 8).solve().read(7, 7, 0, 7)
    seeds["chain_qr_reject"] = chain(Seq(cfg=(2 << 1) | (1 << 4) | (1 << 5)), 8).solve()
    seeds["gps_local"] = (chain(Seq(gps=4), 6).gps_local(0, nice(0), nice(0), nice(1))
                          .gps_local(5, nice(4), nice(2), nice(1)).gps_local(3, nice(2), nice(1), nice(1))
                          .solve().geo(5).geo(0).round_trip())
    seeds["gps_geodetic"] = (chain(Seq(gps=3), 5).gps(0, nice(10), nice(5), nice(1))
                             .gps(4, nice(10.125), nice(5.125), nice(1)).solve().geo(4, 1))
    s = Seq(nodes=16, edges=32)
    for k in range(16):
        s.kf(k, nice(0))
    s.kf(3, nice(0))  # duplicate
    for k in range(33):
        s.edge(k % 16, (k + 1) % 16, nice(1), nice(0), nice(0.375))
    seeds["capacity"] = s.solve()
    s = Seq(nodes=4, edges=8)
    s.kf(160, nice(0)).kf(161, nice(0)).kf(162, nice(0)).kf(163, nice(0))  # INT64_MIN.. extremes
    s.edge(160, 162, nice(1), nice(0), nice(0)).edge(162, 161, nice(1), nice(0), nice(0))
    s.edge(161, 163, H["1e308"], nice(0), H["3pi"]).edge(163, 160, nice(1), H["denorm"], nice(0))
    seeds["extreme_ids"] = s.solve().read(0, 0, 0, 160).read(3, 3, 0, 163)
    s = chain(Seq(), 4, closure=False)
    s.edge(0, 1, H["nan"], nice(0), nice(0)).edge(0, 1, nice(1), H["inf"], nice(0))
    s.edge(0, 0, nice(1), nice(0), nice(0)).edge(0, 9, nice(1), nice(0), nice(0))
    s.edge(1, 2, nice(1), nice(0), nice(0), info=(0, H["0"]))
    s.edge(1, 2, nice(1), nice(0), nice(0), info=(2, H["1"], H["1"], H["1"], H["1"], H["1"], H["1"]))
    s.edge(1, 2, nice(1), nice(0), nice(0), info=(4, 40)).edge(1, 2, nice(1), nice(0), nice(0), info=(4, 20))
    s.edge(2, 3, nice(1), nice(0), nice(0), info=(5, H["1e-300"]))
    s.edge(2, 3, nice(1), nice(0), nice(0), info=(6, 0, 254, 128)).edge(1, 3, nice(2), nice(0), nice(0), sensor=230)
    seeds["hostile_edges"] = s.solve()
    s = chain(Seq(), 5)
    s.config((3, H["0"]), (4, 2), (5, H["1e-300"])).solve()
    s.config((0, 1), (1, 0), (2, 0)).solve().config((0, 2), (6, 0)).solve()
    s.config((0, 3)).config((3, H["nan"])).config((19, 0)).config((20, H["-1"])).config((11, 1))
    s.config((18, 1), (19, 2)).kf(12, nice(0)).edge(4, 12, nice(1), nice(0), nice(0)).update(0).update(2)
    s.config((18, 2)).edge(12, 0, nice(1), nice(1), nice(0), sensor=5).update(0)
    seeds["config_changes"] = s
    s = Seq(cfg=1)
    s.load("EDGE_SE2 0 1 1 0 0 100 0 0 100 0 400\nEDGE_SE2 1 2 1 0 0.5 100 0 0 100 0 400\n")
    s.solve().load("EDGE_SE2 2 3 1 0 0 100 0 0 100 0 400\nEDGE_SE2 3 9 1 nan 0 1 0 0 1 0 1\n")
    s.load("EDGE2 3 0 -1 0 0 1 0 1 1 0 0\nGPS_LOCAL 0 0 0 2\n").solve().round_trip()
    seeds["file_loads"] = s
    s = Seq(nodes=2, edges=1, gps=0)
    s.init_probe(0, 0, 0, 0).init_probe(1, 1, 0, 0).init_probe(200 + 5, 1, 0, 0).init_probe(200 + 7, 200 + 7, 0, 0)
    s.init_probe(3, 3, 3, 2).init_probe(3, 3, 3, 4).init_probe(3, 3, 3, 0x20).init_probe(3, 3, 3, 1 | 0)
    s.null_probe(0).null_probe(1).kf(0, nice(0)).kf(1, nice(0)).edge(0, 1, nice(1), nice(0), nice(0))
    seeds["init_and_null"] = s.solve().null_probe(0)
    seeds["one_node"] = Seq(nodes=1, edges=1, gps=2).kf(5, nice(0)).gps_local(5, nice(1), nice(1), nice(1)).solve().update().geo(5)
    seeds["no_edges"] = Seq().kf(0, nice(0)).kf(1, nice(0)).solve().update().read()
    for name, seq in seeds.items():
        write(d, name, bytes(seq.b))


# --- LCM bridge seeds -------------------------------------------------------------------------

def lcm_seeds(out):
    """Framing of fuzz/fuzz_lcm_bridge.c: a limits byte, then messages:
    kind byte (low 2 bits: 0 edge, 1 gps, 2 solve; bit 7: the harness writes the type's own
    fingerprint before the payload), u16 little-endian length, payload."""
    d = os.path.join(out, "fuzz_lcm_bridge")

    def edge(frm, to, dx, dy, dth, info, sensor, utime=0):
        # vfslam.edge_t fields after the fingerprint: int64 utime, from_id, to_id; double dx, dy,
        # dtheta, information[6]; int8 sensor (lcm_types/edge_t.lcm), big-endian
        return struct.pack(">qqqddd6db", utime, frm, to, dx, dy, dth, *info, sensor)

    def gps(node, lat, lon, std, utime=0):
        return struct.pack(">qqddd", utime, node, lat, lon, std)

    def solve(seq):
        return struct.pack(">qq", 0, seq)

    def msg(kind, payload, fingerprint=True):
        return bytes([kind | (0x80 if fingerprint else 0)]) + struct.pack("<H", len(payload)) + payload

    info = (100.0, 0.0, 0.0, 100.0, 0.0, 400.0)
    chain_ = b"".join(msg(0, edge(k, k + 1, 1.0, 0.1, 0.2, info, 0)) for k in range(6))
    closure = msg(0, edge(0, 6, -1.0, 2.0, -0.5, info, 5))
    write(d, "chain_and_solve", bytes([0x21]) + chain_ + closure + msg(2, solve(7)))
    write(d, "gps", bytes([0x21]) + chain_ + msg(1, gps(0, 48.85, 2.35, 1.5)) +
          msg(1, gps(6, 48.8501, 2.3502, 1.5)) + msg(1, gps(99, 48.0, 2.0, 1.0)) + msg(2, solve(1)))
    write(d, "pending", bytes([0x21]) + msg(0, edge(5, 6, 1, 0, 0, info, 0)) +
          msg(0, edge(0, 1, 1, 0, 0, info, 0)) + msg(0, edge(1, 5, 1, 0, 0, info, 0)) + msg(2, solve(2)))
    write(d, "hostile_numbers", bytes([0x21]) + msg(0, edge(0, 1, float("nan"), 0, 0, info, 0)) +
          msg(0, edge(0, 1, 1e308, -1.7976931348623157e308, 1e300, info, 0)) +
          msg(0, edge(0, 0, 1, 0, 0, info, 0)) + msg(0, edge(0, 1, 1, 0, 0, (1, 1, 1, 1, 1, 1), 0)) +
          msg(0, edge(0, 1, 1, 0, 0, info, 9)) + msg(0, edge(0, 1, 1, 0, 0, info, -128)) +
          msg(0, edge(-2**63, 2**63 - 1, 1, 0, 0, info, 5)) + msg(2, solve(3)))
    write(d, "malformed", bytes([0x21]) + msg(0, b"", False) + msg(0, b"\x00" * 7, False) +
          msg(0, edge(0, 1, 1, 0, 0, info, 0)[:-1]) + msg(0, edge(0, 1, 1, 0, 0, info, 0) + b"x") +
          msg(1, edge(0, 1, 1, 0, 0, info, 0)) + msg(2, b"\xff" * 24, False))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sim", default=os.path.join(HERE, "..", "build", "bin", "vfslam-sim"))
    ap.add_argument("--out", default=os.path.join(HERE, "corpus"))
    a = ap.parse_args()
    sim_bin = a.sim if os.path.exists(a.sim) else None
    if sim_bin is None:
        print("make_corpus: %s not found: no simulated graphs" % a.sim)
    g2o_seeds(sim_bin, a.out)
    api_seeds(a.out)
    lcm_seeds(a.out)


if __name__ == "__main__":
    main()
