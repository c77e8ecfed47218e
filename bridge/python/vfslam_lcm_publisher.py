"""Publisher side of the vfslam-lcm-bridge delivery contract, in pure Python (issue #19).

What it does (bridge/README.md "Python publisher"):

  * Publisher numbers edges and GPS fixes with one sequence per source (from 0, no holes),
    publishes them as sequenced_edge_t / sequenced_gps_t, keeps the last `history` encoded
    messages and answers the bridge's resend_request_t for its own source from them, bit for bit.
    After `heartbeat_s` of silence it re-publishes its newest message, so that a lost last message
    is found (the bridge sees a gap) and a delivered one is only a duplicate.
  * sign() / Signer append the 44-byte trailer "VFA1" || counter (int64 BE) || HMAC-SHA-256;
    Verifier checks it, and refuses a counter not above the last one taken on that channel
    (replay), counting each kind of rejection.
  * load_key() reads a key file under the same rules as the bridge's --key.

Only the standard library and the `lcm` package are imported here.  The message classes come
from lcm-gen --python, whose package is named `vfslam` like the project's own Python package
(python/vfslam): so they are not imported at module import time.  Pass them to Publisher as
`types=` (a module or any object with the attributes sequenced_edge_t, sequenced_gps_t and
resend_request_t), or a module name to import then.
"""

import hashlib
import hmac
import importlib
import math
import os
import random
import secrets
import stat
import struct
import time

__all__ = ["KEY_BYTES", "TRAILER_BYTES", "TRAILER_MAGIC", "load_key", "sign", "Signer",
           "Verifier", "Publisher"]

KEY_BYTES = 32
TRAILER_MAGIC = b"VFA1"
RESEND_MAX = 2048  # messages sent again per resend request (bridge/publisher.h VFP_RESEND_MAX)
TRAILER_BYTES = len(TRAILER_MAGIC) + 8 + 32  # magic, counter, MAC: 44
_COUNTER = struct.Struct(">q")
_INT64_MAX = 2**63 - 1
_HEX_DIGITS = frozenset(b"0123456789abcdefABCDEF")


def load_key(path):
    """The 32-byte key in file `path`: 32 raw bytes, or 64 hex digits and an optional newline.

    The file must be a regular file owned by the effective uid that neither group nor others
    may access (mode & 0o077 == 0): a key others can read is no secret.  Anything else raises
    ValueError naming the problem.  The checks are made on the opened file (fstat), so the file
    checked is the file read.
    """
    try:
        # O_NONBLOCK: opening a FIFO planted at the path must not hang; it is refused below
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise ValueError("key file %s: cannot open: %s" % (path, e.strerror)) from e
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise ValueError("key file %s: not a regular file" % path)
        if st.st_uid != os.geteuid():
            raise ValueError("key file %s: owned by uid %d, not by the effective uid %d"
                             % (path, st.st_uid, os.geteuid()))
        if st.st_mode & 0o077:
            raise ValueError("key file %s: mode %04o lets group or others access it (chmod 600)"
                             % (path, stat.S_IMODE(st.st_mode)))
        chunks = []
        while True:  # at most one byte past the longest valid file: enough to refuse a longer one
            got = os.read(fd, 2 * KEY_BYTES + 2 - sum(len(c) for c in chunks))
            if not got:
                break
            chunks.append(got)
        data = b"".join(chunks)
    finally:
        os.close(fd)
    if len(data) == KEY_BYTES:
        return data
    text = data[:-1] if data.endswith(b"\n") else data
    if len(text) == 2 * KEY_BYTES:
        # checked here, not left to bytes.fromhex, which skips spaces: "00 11 ..." would be a
        # shorter key
        if not all(c in _HEX_DIGITS for c in text):
            raise ValueError("key file %s: 64 characters but not all hex digits" % path)
        return bytes.fromhex(text.decode("ascii"))
    raise ValueError("key file %s: %d bytes; a key is exactly 32 raw bytes, or 64 hex digits "
                     "with an optional trailing newline" % (path, len(data)))


def _check_key(key):
    if not isinstance(key, (bytes, bytearray)) or len(key) != KEY_BYTES:
        raise ValueError("a key is %d bytes (load_key reads one from a file)" % KEY_BYTES)
    return bytes(key)


def _channel_bytes(channel):
    return channel.encode("utf-8") if isinstance(channel, str) else bytes(channel)


def _mac(key, channel, payload, counter_be):
    # the channel is under the MAC so that a message signed for one channel is refused on another
    m = hmac.new(key, _channel_bytes(channel), hashlib.sha256)
    m.update(b"\0")
    m.update(payload)
    m.update(TRAILER_MAGIC)
    m.update(counter_be)
    return m.digest()


def sign(key, channel, payload, counter):
    """payload || "VFA1" || counter (int64 big-endian) || HMAC-SHA-256(key, channel || 0 ||
    payload || "VFA1" || counter): 44 bytes longer than the LCM encoding, which old decoders
    ignore."""
    key = _check_key(key)
    counter_be = _COUNTER.pack(counter)
    payload = bytes(payload)
    return payload + TRAILER_MAGIC + counter_be + _mac(key, channel, payload, counter_be)


class Signer:
    """Signs with a counter that strictly increases: max(last + 1, now in microseconds).

    The wall clock makes a restarted signer start above what it sent before (a listener's replay
    check keeps the last counter per channel); the +1 keeps it increasing when the clock steps
    back or two messages fall in one microsecond."""

    def __init__(self, key):
        self.key = _check_key(key)
        self.last_counter = 0

    def next_counter(self):
        self.last_counter = max(self.last_counter + 1, time.time_ns() // 1000)
        return self.last_counter

    def sign(self, channel, payload):
        return sign(self.key, channel, payload, self.next_counter())


class Verifier:
    """Checks the trailer of messages signed with `key`.

    verify(channel, data) returns the payload (the LCM encoding without the trailer) or None, and
    counts why: rejected_unsigned (no trailer: too short or no "VFA1" where it starts),
    rejected_bad_mac (a trailer whose MAC is not this key's over this channel and payload),
    rejected_replay (a valid MAC but a counter not above the last one accepted on the channel)."""

    def __init__(self, key):
        self.key = _check_key(key)
        self.accepted = 0
        self.rejected_unsigned = 0
        self.rejected_bad_mac = 0
        self.rejected_replay = 0
        self._last = {}  # channel -> the last counter accepted on it

    def verify(self, channel, data):
        data = bytes(data)
        if len(data) < TRAILER_BYTES or \
                data[-TRAILER_BYTES:-TRAILER_BYTES + len(TRAILER_MAGIC)] != TRAILER_MAGIC:
            self.rejected_unsigned += 1
            return None
        payload = data[:-TRAILER_BYTES]
        counter_be = data[-40:-32]
        if not hmac.compare_digest(data[-32:], _mac(self.key, channel, payload, counter_be)):
            self.rejected_bad_mac += 1
            return None
        counter = _COUNTER.unpack(counter_be)[0]
        last = self._last.get(channel)
        if last is not None and counter <= last:
            self.rejected_replay += 1
            return None
        self._last[channel] = counter
        self.accepted += 1
        return payload

    def counters(self):
        return {"accepted": self.accepted, "rejected_unsigned": self.rejected_unsigned,
                "rejected_bad_mac": self.rejected_bad_mac, "rejected_replay": self.rejected_replay}


_NEEDED_TYPES = ("sequenced_edge_t", "sequenced_gps_t", "resend_request_t", "status_t")


def _resolve_types(types):
    if isinstance(types, str):
        types = importlib.import_module(types)
    missing = [n for n in _NEEDED_TYPES if not hasattr(types, n)]
    if missing:
        raise TypeError("types=%r has no %s: pass the package lcm-gen --python generated from "
                        "lcm_types/ (not the project's own Python package vfslam)"
                        % (types, ", ".join(missing)))
    return types


class Publisher:
    """Sequenced, optionally signed publishing of edges and GPS fixes, with resends.

    lc: an lcm.LCM.  source: this run's id (default: a random positive 63-bit number; never
    reuse one with a fresh sequence).  history: how many of the newest encoded messages are kept
    for resends.  key: 32 bytes (load_key) to sign with, and to require on resend requests.
    heartbeat_s: re-publish the newest message after this much silence (0 or None: never).
    drop_fraction: a test knob: skip the first transmission of about this fraction of messages,
    chosen by random.Random(source), so the same source drops the same seqs.

    Counters: published (messages given a seq), dropped_on_purpose (of those, first transmission
    skipped), resent (messages sent again answering requests), heartbeats, resend_requests_seen
    (well-formed requests: decoded, a valid range and, with a key, verified),
    resend_other_source (of those, for another source: ignored), resend_unavailable (seqs asked
    for that are not, or no longer, held), resend_requests_invalid (did not decode, or an empty
    or negative range); with a key, self.verifier counts the unsigned, badly signed and replayed
    requests ignored.
    """

    def __init__(self, lc, source=None, history=65536, key=None, types="vfslam",
                 edge_channel="VFSLAM_EDGE", gps_channel="VFSLAM_GPS",
                 resend_channel="VFSLAM_RESEND", heartbeat_s=0.5, drop_fraction=0.0,
                 status_channel="VFSLAM_STATUS"):
        if source is None:
            source = 0
            while source == 0:
                source = secrets.randbits(63)
        if not isinstance(source, int) or not 0 <= source <= _INT64_MAX:
            raise ValueError("source must be an integer in 0..2^63-1, not %r" % (source,))
        if not isinstance(history, int) or history < 1:
            raise ValueError("history must be a positive integer, not %r" % (history,))
        if not (0.0 <= drop_fraction <= 1.0):
            raise ValueError("drop_fraction must be in [0, 1], not %r" % (drop_fraction,))
        if heartbeat_s is not None and not (heartbeat_s >= 0 and math.isfinite(heartbeat_s)):
            raise ValueError("heartbeat_s must be >= 0 (0 or None: no heartbeat)")
        if len({edge_channel, gps_channel, resend_channel}) != 3:
            raise ValueError("the edge, GPS and resend channels must differ")
        self.types = _resolve_types(types)
        self.lc = lc
        self.source = source
        self.history = history
        self.edge_channel = edge_channel
        self.gps_channel = gps_channel
        self.resend_channel = resend_channel
        self.heartbeat_s = heartbeat_s or 0.0
        self.drop_fraction = float(drop_fraction)
        self.signer = Signer(key) if key is not None else None
        self.verifier = Verifier(key) if key is not None else None
        self._drop_rng = random.Random(source)
        # a ring indexed by seq % history: the held seqs are always the newest, contiguous ones
        self._ring = [None] * history
        self._next_seq = 0
        self._last_tx = None  # time.monotonic() of the last transmission (or deliberate drop)
        self.published = 0
        self.dropped_on_purpose = 0
        self.resent = 0
        self.heartbeats = 0
        self.resend_requests_seen = 0
        self.resend_other_source = 0
        self.resend_unavailable = 0
        self.resend_requests_invalid = 0
        self._subscription = lc.subscribe(resend_channel, self._on_resend_request)
        # the bridge's acknowledgements (status_t source_id / source_next_seq): every seq below
        # acked_next is taken; linger() waits for them.  None: no word yet.
        self.acked_next = None
        self.acks_rejected = 0
        self._status_verifier = Verifier(key) if key is not None else None
        self._status_subscription = None
        if status_channel is not None:
            self._status_subscription = lc.subscribe(status_channel, self._on_status)

    @property
    def next_seq(self):
        return self._next_seq

    def held_range(self):
        """(first, last) seqs held for resends, or None before the first message."""
        if self._next_seq == 0:
            return None
        return max(0, self._next_seq - self.history), self._next_seq - 1

    def publish_edge(self, edge):
        """Publish an edge_t as the next seq; returns the seq."""
        m = self.types.sequenced_edge_t()
        m.source, m.seq, m.edge = self.source, self._next_seq, edge
        return self._publish_new(self.edge_channel, m)

    def publish_gps(self, gps):
        """Publish a gps_t as the next seq; returns the seq."""
        m = self.types.sequenced_gps_t()
        m.source, m.seq, m.gps = self.source, self._next_seq, gps
        return self._publish_new(self.gps_channel, m)

    def _publish_new(self, channel, message):
        data = message.encode()  # before the seq is taken: a message that does not encode takes none
        if self.signer is not None:
            data = self.signer.sign(channel, data)
        seq = self._next_seq
        self._ring[seq % self.history] = (channel, data)
        self._next_seq += 1
        self.published += 1
        # one draw per message whatever the fraction, so a source's drops depend only on the seq
        if self._drop_rng.random() < self.drop_fraction:
            self.dropped_on_purpose += 1
            # lost, as far as the silence before a heartbeat goes: sent, and lost on the way
            self._last_tx = time.monotonic()
        else:
            self._transmit(channel, data)
        # answer requests that are already waiting, without blocking: a long stream would
        # otherwise leave them unanswered until it ends
        self.poll(0)
        return seq

    def _transmit(self, channel, data):
        self.lc.publish(channel, data)
        self._last_tx = time.monotonic()

    def _on_resend_request(self, channel, data):
        if self.verifier is not None:
            data = self.verifier.verify(channel, data)
            if data is None:
                return
        try:
            req = self.types.resend_request_t.decode(data)
        except (ValueError, struct.error):
            self.resend_requests_invalid += 1
            return
        if req.from_seq < 0 or req.to_seq < req.from_seq:
            self.resend_requests_invalid += 1
            return
        self.resend_requests_seen += 1
        if req.source != self.source:
            self.resend_other_source += 1
            return
        held = self.held_range()
        lo, hi = (held if held is not None else (0, -1))
        # at most RESEND_MAX a request, as the C library: one datagram must not make the
        # publisher flood the bus with its whole history (the bridge asks again for the rest)
        first, last = max(req.from_seq, lo), min(req.to_seq, hi)
        self.resend_unavailable += (req.to_seq - req.from_seq + 1) - max(0, last - first + 1)
        last = min(last, first + RESEND_MAX - 1)
        for seq in range(first, last + 1):
            self._transmit(*self._ring[seq % self.history])
            self.resent += 1

    def _on_status(self, channel, data):
        data = bytes(data)
        if self._status_verifier is not None:
            data = self._status_verifier.verify(channel, data)
            if data is None:
                self.acks_rejected += 1
                return
        elif len(data) >= TRAILER_BYTES and \
                data[-TRAILER_BYTES:-TRAILER_BYTES + len(TRAILER_MAGIC)] == TRAILER_MAGIC:
            data = data[:-TRAILER_BYTES]
        try:
            st = self.types.status_t.decode(data)
        except (ValueError, struct.error):
            return
        for sid, nxt in zip(st.source_id, st.source_next_seq):
            if sid == self.source and (self.acked_next is None or nxt > self.acked_next):
                self.acked_next = nxt

    def all_acked(self):
        """True when the bridge has acknowledged every message published so far."""
        return self.acked_next is not None and self.acked_next >= self._next_seq

    def _heartbeat_due_in(self):
        """Seconds until the next heartbeat is due (<= 0: now), or None if none will be."""
        if not self.heartbeat_s or self._next_seq == 0:
            return None
        return self._last_tx + self.heartbeat_s - time.monotonic()

    def _heartbeat_if_due(self):
        due = self._heartbeat_due_in()
        if due is not None and due <= 0:
            self._transmit(*self._ring[(self._next_seq - 1) % self.history])
            self.heartbeats += 1

    def poll(self, timeout_s=0.0):
        """Handle LCM traffic (resend requests) for up to timeout_s seconds, sending heartbeats
        when due; with 0, only what is already waiting.  Returns the messages handled."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        handled = 0
        while True:
            self._heartbeat_if_due()
            left = deadline - time.monotonic()
            if left <= 0:
                while self.lc.handle_timeout(0) > 0:
                    handled += 1
                self._heartbeat_if_due()
                return handled
            due = self._heartbeat_due_in()
            wait = left if due is None else max(0.0, min(left, due))
            # round up: a 0 ms wait for a heartbeat 0.4 ms away would spin
            if self.lc.handle_timeout(int(math.ceil(wait * 1000))) > 0:
                handled += 1

    def linger(self, seconds):
        """Keep answering resend requests and heartbeating until the bridge acknowledges every
        message published, at most `seconds` (after the last message, so that the bridge can
        still ask for what it missed).  True when everything was acknowledged."""
        deadline = time.monotonic() + max(0.0, seconds)
        while True:
            if self.all_acked():
                return True
            left = deadline - time.monotonic()
            if left <= 0:
                return self.all_acked()
            self.poll(min(left, 0.05))

    def counters(self):
        out = {"source": self.source, "published": self.published,
               "dropped_on_purpose": self.dropped_on_purpose, "resent": self.resent,
               "heartbeats": self.heartbeats, "resend_requests_seen": self.resend_requests_seen,
               "resend_other_source": self.resend_other_source,
               "resend_unavailable": self.resend_unavailable,
               "resend_requests_invalid": self.resend_requests_invalid,
               "acked_next": self.acked_next, "acks_rejected": self.acks_rejected}
        if self.verifier is not None:
            out.update(("resend_" + k, v) for k, v in self.verifier.counters().items())
        return out

    def close(self):
        """Stop answering resend requests (the LCM object stays the caller's)."""
        if self._subscription is not None:
            self.lc.unsubscribe(self._subscription)
            self._subscription = None
        if self._status_subscription is not None:
            self.lc.unsubscribe(self._status_subscription)
            self._status_subscription = None
