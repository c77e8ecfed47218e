"""The Python publisher library (bridge/python/vfslam_lcm_publisher.py) against the real bridge.

Run by python_run.sh inside a private network namespace (udpm:// never leaves it), with the
types lcm-gen generated into WORK/py; python_client.py's helpers read the city.  The bridge runs
with --key; one key file is shared by the bridge, the Publisher and a Verifier.  Asserts:

  1. delivery: a simulated city published through Publisher with drop_fraction 0.01 (a source
     whose drops include the last message, so the tail is lost too) and a few deliberate
     duplicate publications ends with the bridge holding every edge and fix exactly once:
     edges_accepted == the file's edges, gps_accepted == its fixes, duplicates >= those sent,
     seqs_missing == 0; the bridge asked for resends (signed: the Publisher verified them all)
     and every deliberately dropped seq was sent again;
  2. the answer to a signed solve request equals a batch vfslam-solve of the same file (poses
     1e-9, chi2 1e-9 relative);
  3. an unsigned copy of a sequenced edge is refused by the bridge (auth_failures, AUTH_FAILED)
     and changes nothing it holds;
  4. every pose_array_t and status_t the bridge sent verifies with the key; a forged unsigned
     status_t, one signed with another key and a replayed genuine one are each rejected and
     counted, and none of them is taken as a status;
  5. SIGTERM stops the bridge with exit 0.
"""

import collections
import glob
import json
import os
import secrets
import subprocess
import sys
import time

BIN, WORK = sys.argv[1], sys.argv[2]
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "..", "bridge", "python"))

import python_client as pc  # noqa: E402  (puts WORK/py on the path; its helpers, not its main)
import lcm  # noqa: E402
import vfslam  # noqa: E402  (the generated types)
from vfslam import pose_array_t, sequenced_edge_t, sequenced_gps_t, solve_request_t, status_t  # noqa: E402
import vfslam_lcm_publisher as vp  # noqa: E402

check = pc.check
DROP_FRACTION = 0.01


class RecordingLCM:
    """The LCM the Publisher uses, recording what it sends (the duplicates and the unsigned copy
    are made from those bytes)."""

    def __init__(self, lc):
        self.lc = lc
        self.sent = []

    def publish(self, channel, data):
        self.sent.append((channel, bytes(data)))
        self.lc.publish(channel, data)

    def __getattr__(self, name):
        return getattr(self.lc, name)


class SignedOutputs:
    """The bridge's pose_array_t and status_t, kept only when they verify with the key."""

    def __init__(self, lc, key):
        self.verifier = vp.Verifier(key)
        self.status = []
        self.poses = {}
        self.poses_taken = 0
        self.raw_status = []  # genuine signed bytes, for the replay
        lc.subscribe("VFSLAM_STATUS", self._on_status)
        lc.subscribe("VFSLAM_POSES", self._on_poses)

    def _on_status(self, channel, data):
        payload = self.verifier.verify(channel, data)
        if payload is not None:
            self.status.append(status_t.decode(payload))
            self.raw_status.append(bytes(data))

    def _on_poses(self, channel, data):
        payload = self.verifier.verify(channel, data)
        if payload is not None:
            m = pose_array_t.decode(payload)
            self.poses[m.seq] = m
            self.poses_taken += 1


BRIDGE = None


def give_up(why):
    """A step the rest depends on failed: say why, with the bridge's stderr, and stop."""
    print("FAIL " + why)
    for name in sorted(glob.glob(os.path.join(WORK, "bridge.*.err"))):
        print("--- %s:\n%s" % (name, open(name).read()[-2000:]))
    if BRIDGE is not None and BRIDGE.poll() is None:
        pc.stop(BRIDGE)
    print("FAILED: " + "; ".join(pc.FAILS + [why]))
    sys.exit(1)


def wait(pub, pred, seconds, what):
    """Poll through the Publisher (so it answers resends meanwhile) until pred() holds; a bridge
    that exits ends the test at once."""
    end = time.time() + seconds
    while time.time() < end:
        if pred():
            return True
        if BRIDGE is not None and BRIDGE.poll() is not None:
            give_up("the bridge exited (%s) while the test waited for %s" % (BRIDGE.returncode, what))
        pub.poll(0.05)
    check(False, "waited %.0f s for %s" % (seconds, what))
    return False


def lossy_source(n):
    """The first source from 1000 up whose drops (random.Random(source), as the Publisher draws
    them) include the last of n messages and at least 3 others: fixed, so the run is the same
    every time, and the loss of the tail, which only the heartbeat can reveal, is always in it."""
    import random
    s = 1000
    while True:
        r = random.Random(s)
        dropped = [i for i in range(n) if r.random() < DROP_FRACTION]
        if dropped and dropped[-1] == n - 1 and len(dropped) >= 4:
            return s, dropped
        s += 1


def seq_of(channel, signed):
    t = sequenced_edge_t if channel == "VFSLAM_EDGE" else sequenced_gps_t
    return t.decode(signed[:-vp.TRAILER_BYTES]).seq


def main():
    global BRIDGE
    subprocess.run([os.path.join(BIN, "vfslam-sim"), "--keyframes", "600", "--seed", "19",
                    "--gps-every", "30", "-o", "city.g2o"], check=True, stdout=subprocess.DEVNULL)
    stats = subprocess.run([os.path.join(BIN, "vfslam-solve"), "city.g2o", "-o", "batch.g2o",
                            "--stats"], check=True, capture_output=True, text=True).stdout
    batch_chi2 = json.loads(stats)["chi2"]
    batch = pc.load_vertices("batch.g2o")
    edges, gps = pc.load_g2o("city.g2o")
    msgs = pc.stream_of(edges, gps)
    source, planned = lossy_source(len(msgs))
    print("city: %d edges, %d GPS fixes; source %d drops seqs %s" % (len(edges), len(gps), source,
                                                                       planned), flush=True)

    key_path = os.path.join(WORK, "bridge.key")
    fd = os.open(key_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    os.write(fd, secrets.token_hex(32).encode() + b"\n")
    os.close(fd)
    key = vp.load_key(key_path)

    lc = lcm.LCM(pc.URL)
    out = SignedOutputs(lc, key)
    rec = RecordingLCM(lc)
    pub = vp.Publisher(rec, source=source, key=key, drop_fraction=DROP_FRACTION, types=vfslam)
    BRIDGE = pc.start_bridge("--key", key_path, "--log", "bridge.log")
    if not wait(pub, lambda: len(out.status) > 0, 20, "the bridge's first signed status"):
        give_up("no signed status from the bridge (%d rejected: %s)"
                % (out.verifier.rejected_unsigned + out.verifier.rejected_bad_mac,
                   out.verifier.counters()))

    # 1: the city, lossy, then deliberate duplicates of three messages that were sent
    for ch, m in msgs:
        if ch == "VFSLAM_EDGE":
            pub.publish_edge(m)
        else:
            pub.publish_gps(m)
        time.sleep(0.0005)
    check(pub.dropped_on_purpose == len(planned), "the Publisher dropped the %d planned seqs"
          % pub.dropped_on_purpose)
    sent = {}  # seq -> (channel, bytes) as the Publisher sent it
    for ch, data in rec.sent:
        sent.setdefault(seq_of(ch, data), (ch, data))
    dup_seqs = [s for s in (0, len(msgs) // 2, len(msgs) - 2) if s in sent]
    for s in dup_seqs:
        lc.publish(*sent[s])
    n_dups = len(dup_seqs)
    check(n_dups == 3, "3 deliberate duplicates sent (seqs %s)" % dup_seqs)

    def complete():
        s = out.status[-1] if out.status else None
        return (s is not None and s.edges_accepted == len(edges) and s.gps_accepted == len(gps)
                and s.seqs_missing == 0 and s.duplicates >= n_dups)

    if not wait(pub, complete, 60, "every edge and fix taken, no seq missing"):
        s = out.status[-1]
        give_up("the bridge ended at edges_accepted %d gps_accepted %d duplicates %d "
                "seqs_missing %d; the publisher: %s"
                % (s.edges_accepted, s.gps_accepted, s.duplicates, s.seqs_missing, pub.counters()))
    pub.poll(0.5)  # one more status period: nothing taken twice after all
    check(pub.linger(5.0) and pub.acked_next == len(msgs),
          "the bridge acknowledged every seq (acked_next %s of %d)" % (pub.acked_next, len(msgs)))
    last = out.status[-1]
    print("bridge: edges_accepted %d gps_accepted %d duplicates %d seqs_missing %d "
          "resend_requests %d seqs_given_up %d auth_failures %d inputs %d"
          % (last.edges_accepted, last.gps_accepted, last.duplicates, last.seqs_missing,
             last.resend_requests, last.seqs_given_up, last.auth_failures, last.inputs), flush=True)
    print("publisher:", pub.counters(), flush=True)
    check(last.edges_accepted == len(edges), "edges_accepted %d == %d edges in the file"
          % (last.edges_accepted, len(edges)))
    check(last.gps_accepted == len(gps), "gps_accepted %d == %d fixes" % (last.gps_accepted, len(gps)))
    check(last.edges_rejected == 0 and last.messages_malformed == 0 and last.edges_pending == 0,
          "nothing rejected, malformed or pending")
    check(last.duplicates >= n_dups, "duplicates %d >= the %d sent on purpose" % (last.duplicates, n_dups))
    check(last.seqs_missing == 0 and last.seqs_given_up == 0, "no seq missing or given up")
    check(last.inputs == len(msgs), "inputs %d == %d messages: each taken once" % (last.inputs, len(msgs)))
    check(last.resend_requests >= 1 and pub.resend_requests_seen >= 1,
          "the bridge asked for resends (%d sent, %d seen)" % (last.resend_requests,
                                                               pub.resend_requests_seen))
    # a dropped seq has no first transmission: whatever the Publisher sent of it was sent again
    times_sent = collections.Counter(seq_of(ch, d) for ch, d in rec.sent)
    check(all(times_sent[s] >= 1 for s in planned),
          "every dropped seq was sent again (resend or heartbeat): %s"
          % {s: times_sent[s] for s in planned})
    v = pub.verifier
    check(v.rejected_unsigned == 0 and v.rejected_bad_mac == 0 and v.rejected_replay == 0 and
          pub.resend_other_source == 0 and pub.resend_unavailable == 0,
          "the bridge's resend requests all verified and were answerable (%s)" % v.counters())

    # 3: an unsigned copy of a sequenced edge
    ch, data = sent[dup_seqs[0]]
    since = len(out.status)
    lc.publish(ch, data[:-vp.TRAILER_BYTES])
    wait(pub, lambda: any(s.code == status_t.AUTH_FAILED for s in out.status[since:]), 20,
         "an AUTH_FAILED status")
    pub.poll(0.3)
    s = out.status[-1]
    check(s.auth_failures == 1 and s.edges_accepted == len(edges) and s.inputs == len(msgs),
          "the unsigned edge refused: auth_failures %d, nothing taken" % s.auth_failures)

    # 2: a signed solve request
    req = solve_request_t()
    req.utime, req.seq = 1, 7
    lc.publish("VFSLAM_SOLVE", vp.Signer(key).sign("VFSLAM_SOLVE", req.encode()))
    wait(pub, lambda: 7 in out.poses, 60, "the answer to solve request 7")
    if 7 in out.poses:
        m = out.poses[7]
        ok, gap = pc.same_as_batch(m, batch)
        check(ok, "the bridge's poses equal the batch vfslam-solve (%s)" % gap)
        check(abs(m.chi2 - batch_chi2) <= 1e-9 * max(1.0, abs(batch_chi2)),
              "chi2 %.17g equals the batch solve's %.17g" % (m.chi2, batch_chi2))
        check(m.num_edges == len(edges), "num_edges %d" % m.num_edges)

    # 4: forged and replayed outputs, seen by a listener that holds the key
    v = out.verifier
    check(v.accepted == len(out.status) + out.poses_taken and out.poses_taken > 0 and
          v.rejected_unsigned == 0 and v.rejected_bad_mac == 0 and v.rejected_replay == 0,
          "all %d signed outputs of the bridge verified" % v.accepted)
    forged = status_t()
    forged.utime, forged.code, forged.message, forged.edges_accepted = 1, status_t.OK, "forged", 10**9
    n_status = len(out.status)
    lc.publish("VFSLAM_STATUS", forged.encode())
    wait(pub, lambda: v.rejected_unsigned == 1, 10, "the unsigned forgery to come back")
    lc.publish("VFSLAM_STATUS", vp.sign(secrets.token_bytes(32), "VFSLAM_STATUS", forged.encode(),
                                        time.time_ns() // 1000 + 10**9))
    wait(pub, lambda: v.rejected_bad_mac == 1, 10, "the forgery with another key to come back")
    lc.publish("VFSLAM_STATUS", out.raw_status[-1])
    wait(pub, lambda: v.rejected_replay == 1, 10, "the replayed status to come back")
    pub.poll(0.3)
    check(v.rejected_unsigned == 1 and v.rejected_bad_mac == 1 and v.rejected_replay == 1,
          "unsigned, wrongly signed and replayed status_t rejected and counted (%s)" % v.counters())
    check(len(out.status) >= n_status and all(s.message != "forged" and s.edges_accepted < 10**9
                                              for s in out.status),
          "no forged status taken")

    # 5: SIGTERM
    rc = pc.stop(BRIDGE)
    check(rc == 0, "SIGTERM: bridge exit %s" % rc)
    pub.close()

    if pc.FAILS:
        print("FAILED: " + "; ".join(pc.FAILS))
        sys.exit(1)
    print("PASS: lcm_python_publisher")


if __name__ == "__main__":
    main()
