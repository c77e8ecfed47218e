/*
 * The bridge's delivery contract (issue #19, bridge/README.md "Delivery", "Authentication") over
 * memq://: each (source, seq) taken exactly once and duplicates dropped before the log; a gap
 * asked for on the resend channel, filled by the publisher library from its history, or
 * reported GAP_UNFILLED with its range after the timeout (and still taken if it comes); the
 * pending queue bounded per source so one source cannot jam another, and held inputs expired by
 * the horizon; solve requests coalesced under the rate limit and held while a gap is open;
 * HMAC-SHA-256 on every output and, with a key, required on every input; key files checked.
 * The delivery table's own bookkeeping (window slide, written-off seqs) is tested directly.
 */
#define _POSIX_C_SOURCE 200809L /* nanosleep, fchmod */

#include "lcm_test_support.h"
#include "publisher.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "vfslam_resend_request_t.h"
#include "vfslam_sequenced_edge_t.h"

static void sleep_ms(int ms)
{
    struct timespec t;
    t.tv_sec = ms / 1000;
    t.tv_nsec = (long)(ms % 1000) * 1000000L;
    nanosleep(&t, NULL);
}

/* Resend requests the bridge published. */
typedef struct requests {
    int n;
    vfslam_resend_request_t last;
} requests;

static void on_request(const lcm_recv_buf_t *rb, const char *ch, void *u)
{
    requests *r = u;
    uint32_t n = rb->data_size;
    (void)ch;
    vfb_has_trailer(rb->data, rb->data_size, &n);
    if (vfslam_resend_request_t_decode(rb->data, 0, (int)n, &r->last) >= 0) r->n++;
}

static void open_bridge(vfb_bridge *b, lt_capture *c, vfb_options *o, requests *r)
{
    o->config.policy = VFSLAM_POLICY_ON_DEMAND;
    lt_open(b, o, c);
    if (r) {
        memset(r, 0, sizeof *r);
        lcm_subscribe(b->lcm, b->opt.ch_resend, on_request, r);
    }
    lt_pump(b);
}

/* One sequenced edge i -> i+1 (odometry), from `source` with `seq`. */
static void send_seq_edge(vfb_bridge *b, int64_t source, int64_t seq, int64_t from, int64_t to)
{
    vfslam_sequenced_edge_t m;
    m.source = source;
    m.seq = seq;
    m.edge = lt_edge(from, to, 1.0, 0.0, 0.0);
    vfslam_sequenced_edge_t_publish(b->lcm, b->opt.ch_edge, &m);
    lt_pump(b);
}

/* The bridge's time-driven work, as its poll loop would run it, for about ms milliseconds. */
static void run_for(vfb_bridge *b, int ms)
{
    int k;
    for (k = 0; k < ms / 5 + 1; ++k) {
        vfb_bridge_poll(b, 5);
        lt_pump(b);
    }
}

static void test_duplicates_are_dropped_before_the_log(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    (void)state;
    lt_options(&o);
    open_bridge(&b, &c, &o, NULL);
    send_seq_edge(&b, 9, 0, 0, 1);
    send_seq_edge(&b, 9, 1, 1, 2);
    send_seq_edge(&b, 9, 1, 1, 2); /* twice, three times: one measurement */
    send_seq_edge(&b, 9, 1, 1, 2);
    send_seq_edge(&b, 9, 0, 0, 1);
    assert_int_equal(vfslam_edge_count(b.slam), 2);
    assert_int_equal(b.c.inputs, 2);
    assert_int_equal(b.delivery.duplicates, 3);
    send_seq_edge(&b, 10, 0, 2, 3); /* another source's seq 0 is its own */
    assert_int_equal(vfslam_edge_count(b.slam), 3);
    assert_int_equal(b.c.legacy_inputs, 0);
    {
        vfslam_edge_t e = lt_edge(3, 4, 1.0, 0.0, 0.0);
        lt_send_edge(&b, &e);
        lt_send_edge(&b, &e); /* unsequenced: no guarantee, taken twice (legacy) */
    }
    assert_int_equal(b.c.legacy_inputs, 2);
    assert_int_equal(vfslam_edge_count(b.slam), 5);
    lt_close(&b, &c);
}

static void test_gap_is_asked_for_then_reported(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    requests r;
    int k;
    (void)state;
    lt_options(&o);
    o.gap_timeout_s = 0.4;
    open_bridge(&b, &c, &o, &r);
    send_seq_edge(&b, 5, 0, 0, 1);
    send_seq_edge(&b, 5, 3, 3, 4); /* seqs 1, 2 missing */
    assert_int_equal(vfb_delivery_missing(&b.delivery), 2);
    run_for(&b, 150);
    assert_true(r.n >= 1);
    assert_int_equal(r.last.source, 5);
    assert_int_equal(r.last.from_seq, 1);
    assert_int_equal(r.last.to_seq, 2);
    send_seq_edge(&b, 5, 1, 1, 2); /* half filled */
    for (k = 0; k < 200 && lt_last_code(&c) != VFSLAM_STATUS_T_GAP_UNFILLED; ++k) run_for(&b, 10);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_GAP_UNFILLED);
    assert_int_equal(c.last_status.gap_source, 5);
    assert_int_equal(c.last_status.gap_from_seq, 2);
    assert_int_equal(c.last_status.gap_to_seq, 2);
    assert_int_equal(c.last_status.seqs_given_up, 1);
    assert_int_equal(c.last_status.seqs_missing, 1);
    r.n = 0;
    run_for(&b, 300);
    assert_int_equal(r.n, 0); /* given up: asked for only every 5 s from now */
    send_seq_edge(&b, 5, 2, 2, 3); /* late, but taken */
    assert_int_equal(vfb_delivery_missing(&b.delivery), 0);
    assert_int_equal(vfslam_edge_count(b.slam), 4);
    assert_int_equal(vfslam_node_count(b.slam), 5);
    lt_close(&b, &c);
}

/* The publisher library fills every gap its drop knob makes, and the graph ends complete. */
static void test_publisher_library_fills_every_gap(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    vfp_publisher p;
    vfp_options po;
    char err[256];
    int64_t k, n = 400;
    (void)state;
    lt_options(&o);
    o.status_period_s = 0.02; /* the periodic status carries the acknowledgements */
    open_bridge(&b, &c, &o, NULL);
    vfp_options_default(&po);
    po.source = 77;
    po.history = 1000;
    po.drop_fraction = 0.1;
    po.heartbeat_s = 0.05;
    assert_int_equal(vfp_init(&p, b.lcm, &po, err, sizeof err), 0);
    for (k = 0; k < n; ++k) {
        vfslam_edge_t e = lt_edge(k, k + 1, 1.0, 0.0, 0.01);
        assert_int_equal(vfp_publish_edge(&p, &e), 0);
        lt_pump(&b);
    }
    assert_true(p.c.dropped_on_purpose >= 20); /* 10 % of 400, give or take */
    for (k = 0; k < 400 && (vfb_delivery_missing(&b.delivery) > 0 || p.c.heartbeats == 0); ++k) {
        run_for(&b, 5);
        vfp_poll(&p, 0);
        lt_pump(&b);
    }
    assert_int_equal(vfb_delivery_missing(&b.delivery), 0);
    assert_int_equal(vfslam_edge_count(b.slam), n);
    assert_int_equal(vfslam_node_count(b.slam), n + 1);
    assert_int_equal(b.c.inputs, n); /* each once */
    assert_true(p.c.resent >= p.c.dropped_on_purpose);
    assert_int_equal(p.c.resend_unavailable, 0);
    /* the acknowledgement: a status names source 77's seqs below n as taken */
    for (k = 0; k < 200 && !vfp_all_acked(&p); ++k) {
        run_for(&b, 5);
        vfp_poll(&p, 0);
    }
    assert_int_equal(vfp_all_acked(&p), 1);
    assert_int_equal(p.acked_next, n);
    vfp_free(&p);
    lt_close(&b, &c);
}

/* A lost tail: nothing after it shows the gap, the heartbeat does. */
static void test_heartbeat_reveals_a_lost_tail(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    vfp_publisher p;
    vfp_options po;
    char err[256];
    int k;
    (void)state;
    lt_options(&o);
    open_bridge(&b, &c, &o, NULL);
    vfp_options_default(&po);
    po.source = 78;
    po.heartbeat_s = 0.02;
    assert_int_equal(vfp_init(&p, b.lcm, &po, err, sizeof err), 0);
    {
        vfslam_edge_t e0 = lt_edge(0, 1, 1.0, 0.0, 0.0), e1 = lt_edge(1, 2, 1.0, 0.0, 0.0);
        vfp_publish_edge(&p, &e0);
        lt_pump(&b);
        p.o.drop_fraction = 1.0 - 1e-12; /* the last one is lost */
        vfp_publish_edge(&p, &e1);
        p.o.drop_fraction = 0.0;
        lt_pump(&b);
    }
    assert_int_equal(vfslam_edge_count(b.slam), 1);
    for (k = 0; k < 100 && vfslam_edge_count(b.slam) < 2; ++k) {
        vfp_poll(&p, 5);
        lt_pump(&b);
    }
    assert_int_equal(vfslam_edge_count(b.slam), 2);
    assert_true(p.c.heartbeats >= 1);
    vfp_free(&p);
    lt_close(&b, &c);
}

/* One source flooding held edges evicts only its own; another source's held edge survives. */
static void test_pending_queue_cannot_be_jammed(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    int64_t k;
    (void)state;
    lt_options(&o);
    o.max_pending = 8;
    o.pending_per_source = 4;
    open_bridge(&b, &c, &o, NULL);
    send_seq_edge(&b, 1, 0, 0, 1);
    send_seq_edge(&b, 2, 0, 500, 501); /* honest source 2: held until node 500 comes */
    for (k = 0; k < 100; ++k) send_seq_edge(&b, 3, k, 1000 + 2 * k, 1001 + 2 * k); /* a jam */
    assert_true(b.n_pend_edge <= 8);
    assert_int_equal(b.c.pending_evicted, 96);
    assert_int_equal(vfb_delivery_missing(&b.delivery), 96); /* evicted: to be asked for again */
    send_seq_edge(&b, 1, 1, 1, 500); /* node 500 arrives: source 2's edge applies */
    assert_int_equal(vfslam_edge_count(b.slam), 3);
    assert_int_equal(vfslam_node_count(b.slam), 4);
    lt_close(&b, &c);
}

static void test_held_inputs_expire_after_the_horizon(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    (void)state;
    lt_options(&o);
    o.pending_horizon_s = 10.0;
    open_bridge(&b, &c, &o, NULL);
    /* receive times drive the horizon (the same in a replay): fed directly */
    {
        unsigned char buf[256];
        vfslam_edge_t e0 = lt_edge(0, 1, 1.0, 0.0, 0.0), held = lt_edge(7, 8, 1.0, 0.0, 0.0),
                      later = lt_edge(1, 2, 1.0, 0.0, 0.0);
        int n = vfslam_edge_t_encode(buf, 0, sizeof buf, &e0);
        vfb_bridge_input(&b, VFB_IN_EDGE, "VFSLAM_EDGE", buf, (uint32_t)n, 1000000);
        n = vfslam_edge_t_encode(buf, 0, sizeof buf, &held);
        vfb_bridge_input(&b, VFB_IN_EDGE, "VFSLAM_EDGE", buf, (uint32_t)n, 2000000);
        assert_int_equal(b.n_pend_edge, 1);
        n = vfslam_edge_t_encode(buf, 0, sizeof buf, &later);
        vfb_bridge_input(&b, VFB_IN_EDGE, "VFSLAM_EDGE", buf, (uint32_t)n, 2000000 + 10000000);
        assert_int_equal(b.n_pend_edge, 1); /* exactly 10 s: not yet */
        vfb_bridge_input(&b, VFB_IN_EDGE, "VFSLAM_EDGE", buf, (uint32_t)n, 2000000 + 10000001);
    }
    lt_pump(&b);
    assert_int_equal(b.n_pend_edge, 0);
    assert_int_equal(b.c.pending_expired, 1);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_PENDING_EXPIRED);
    lt_close(&b, &c);
}

static void test_solve_requests_are_coalesced_and_wait_for_gaps(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    int k;
    (void)state;
    lt_options(&o);
    o.solve_interval_s = 0.3;
    o.gap_timeout_s = 30.0;
    open_bridge(&b, &c, &o, NULL);
    send_seq_edge(&b, 4, 0, 0, 1);
    lt_send_solve(&b, 1); /* the first runs at once */
    assert_int_equal(c.n_poses, 1);
    lt_send_solve(&b, 2); /* within the interval: waits */
    lt_send_solve(&b, 3); /* replaces it */
    assert_int_equal(c.n_poses, 1);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_SOLVE_COALESCED);
    assert_int_equal(b.c.solves_coalesced, 1);
    for (k = 0; k < 100 && c.n_poses < 2; ++k) run_for(&b, 10);
    assert_int_equal(c.n_poses, 2);
    assert_int_equal(c.pose_seqs[1], 3);
    /* a gap holds the next one back until it is filled */
    send_seq_edge(&b, 4, 2, 2, 3);
    sleep_ms(350);
    lt_send_solve(&b, 4);
    run_for(&b, 100);
    assert_int_equal(c.n_poses, 2);
    send_seq_edge(&b, 4, 1, 1, 2);
    run_for(&b, 50);
    assert_int_equal(c.n_poses, 3);
    assert_int_equal(c.pose_seqs[2], 4);
    assert_int_equal(c.poses->num_poses, 4); /* the answer holds what the gap held back */
    lt_close(&b, &c);
}

/* Seqs the window writes off are reported (GAP_UNFILLED) and never acknowledged; a held input is
 * not acknowledged while it is held (an eviction would ask for it again). */
static void test_acknowledgements_and_written_off_seqs(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    int k;
    (void)state;
    lt_options(&o);
    open_bridge(&b, &c, &o, NULL);
    send_seq_edge(&b, 6, 0, 0, 1);
    send_seq_edge(&b, 6, 1, 50, 51); /* held: node 50 unknown */
    send_seq_edge(&b, 6, 2, 1, 2);
    assert_int_equal(b.n_pend_edge, 1);
    assert_int_equal(vfb_delivery_acked(&b.delivery, 0), 3); /* the table alone */
    vfb_report(&b, VFSLAM_STATUS_T_OK, 0, 3, "ack");
    lt_pump(&b);
    assert_int_equal(b.ack_id[0], 6);
    assert_int_equal(b.ack_next[0], 1); /* seq 1 is held: not acknowledged */
    /* a jump of more than the window: seqs 1..10 of source 5 are written off */
    send_seq_edge(&b, 5, 0, 2, 3);
    send_seq_edge(&b, 5, (int64_t)VFB_SEQ_WINDOW + 10, 3, 4);
    assert_int_equal(b.delivery.written_off, 10);
    for (k = 0; k < 20 && lt_last_code(&c) != VFSLAM_STATUS_T_GAP_UNFILLED; ++k) run_for(&b, 10);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_GAP_UNFILLED);
    assert_int_equal(c.last_status.gap_source, 5);
    assert_int_equal(c.last_status.gap_from_seq, 1);
    assert_int_equal(c.last_status.gap_to_seq, 10);
    assert_true(c.last_status.seqs_given_up >= 10);
    assert_int_equal(vfb_delivery_acked(&b.delivery, 1), 1); /* written off: not acknowledged */
    lt_close(&b, &c);
}

/* An unsigned message whose own bytes read "VFA1" where a trailer's magic would be (here the
 * low bytes of information[0] and the top byte of information[1] of a sequenced edge) is a
 * message, not a payload and a trailer: taken whole, by the bridge and by its replay. */
static void test_trailer_lookalike_is_a_message(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    vfslam_sequenced_edge_t m;
    unsigned char buf[256];
    uint64_t bits;
    int len;
    (void)state;
    lt_options(&o);
    open_bridge(&b, &c, &o, NULL);
    m.source = 3;
    m.seq = 0;
    m.edge = lt_edge(0, 1, 1.0, 0.0, 0.0);
    memcpy(&bits, &m.edge.information[0], 8);
    bits = (bits & ~(uint64_t)0xffffff) | 0x564641u; /* "VFA" in its last three bytes */
    memcpy(&m.edge.information[0], &bits, 8);
    bits = (uint64_t)0x31 << 56; /* "1": a tiny positive off-diagonal */
    memcpy(&m.edge.information[1], &bits, 8);
    len = vfslam_sequenced_edge_t_encode(buf, 0, sizeof buf, &m);
    assert_int_equal(len, 121);
    assert_memory_equal(buf + len - VFB_TRAILER_BYTES, "VFA1", 4);
    lt_send_raw(&b, "VFSLAM_EDGE", buf, (unsigned)len);
    assert_int_equal(b.c.messages_malformed, 0);
    assert_int_equal(vfslam_edge_count(b.slam), 1);
    lt_close(&b, &c);
}

/* A 0600 key file with these bytes. */
static void write_key(const char *path, const void *bytes, size_t n, mode_t mode)
{
    int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0600);
    assert_true(fd >= 0);
    assert_int_equal(write(fd, bytes, n), (ssize_t)n);
    assert_int_equal(fchmod(fd, mode), 0);
    close(fd);
}

static void test_key_files_are_checked(void **state)
{
    char path[] = "/tmp/vfslam-key-XXXXXX", err[256];
    unsigned char raw[32];
    const char *hex = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff\n";
    vfb_key k;
    int fd;
    (void)state;
    memset(raw, 7, sizeof raw);
    fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    write_key(path, raw, 32, 0600);
    assert_int_equal(vfb_key_load(&k, path, err, sizeof err), 0);
    assert_int_equal(k.bytes[31], 7);
    write_key(path, hex, strlen(hex), 0400);
    assert_int_equal(vfb_key_load(&k, path, err, sizeof err), 0);
    assert_int_equal(k.bytes[1], 0x11);
    write_key(path, raw, 32, 0644);
    assert_int_equal(vfb_key_load(&k, path, err, sizeof err), -1);
    assert_non_null(strstr(err, "chmod 600"));
    write_key(path, raw, 31, 0600);
    assert_int_equal(vfb_key_load(&k, path, err, sizeof err), -1);
    assert_non_null(strstr(err, "31 bytes"));
    write_key(path, "zz112233445566778899aabbccddeeff00112233445566778899aabbccddeeff", 64, 0600);
    assert_int_equal(vfb_key_load(&k, path, err, sizeof err), -1);
    assert_int_equal(vfb_key_load(&k, "/nonexistent/key", err, sizeof err), -1);
    unlink(path);
}

/* Status messages as a listener with the key sees them. */
typedef struct verified {
    vfb_key key;
    vfb_replay_guard guard;
    int ok, bad;
} verified;

static void on_signed_status(const lcm_recv_buf_t *rb, const char *ch, void *u)
{
    verified *v = u;
    uint32_t n;
    if (vfb_verify_fresh(&v->key, &v->guard, ch, rb->data, rb->data_size, &n) == VFB_AUTH_OK)
        v->ok++;
    else
        v->bad++;
}

static void test_authentication(void **state)
{
    char path[] = "/tmp/vfslam-key-XXXXXX";
    unsigned char raw[32], buf[512];
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    verified v;
    vfb_signer s, other;
    vfb_key wrong;
    vfslam_sequenced_edge_t m;
    uint32_t n;
    int fd, len;
    (void)state;
    memset(raw, 0x5a, sizeof raw);
    fd = mkstemp(path);
    assert_true(fd >= 0);
    close(fd);
    write_key(path, raw, 32, 0600);
    lt_options(&o);
    o.key_path = path;
    memset(&v, 0, sizeof v);
    memcpy(v.key.bytes, raw, 32);
    lt_open(&b, &o, &c);
    lcm_subscribe(b.lcm, b.opt.ch_status, on_signed_status, &v);
    vfb_signer_init(&s, &v.key);
    memset(wrong.bytes, 0x33, 32);
    vfb_signer_init(&other, &wrong);

    m.source = 1;
    m.seq = 0;
    m.edge = lt_edge(0, 1, 1.0, 0.0, 0.0);
    len = vfslam_sequenced_edge_t_encode(buf, 0, 256, &m);
    lt_send_raw(&b, "VFSLAM_EDGE", buf, (unsigned)len); /* unsigned: refused */
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_AUTH_FAILED);
    assert_int_equal(vfslam_edge_count(b.slam), 0);
    n = vfb_sign(&other, "VFSLAM_EDGE", buf, (uint32_t)len, 1); /* another key */
    lt_send_raw(&b, "VFSLAM_EDGE", buf, n);
    assert_int_equal(b.c.auth_failures, 2);
    n = vfb_sign(&s, "VFSLAM_GPS", buf, (uint32_t)len, 2); /* signed for another channel */
    lt_send_raw(&b, "VFSLAM_EDGE", buf, n);
    assert_int_equal(b.c.auth_failures, 3);
    n = vfb_sign(&s, "VFSLAM_EDGE", buf, (uint32_t)len, 3);
    buf[20] ^= 1; /* a changed byte */
    lt_send_raw(&b, "VFSLAM_EDGE", buf, n);
    assert_int_equal(b.c.auth_failures, 4);
    buf[20] ^= 1;
    lt_send_raw(&b, "VFSLAM_EDGE", buf, n); /* intact: taken */
    assert_int_equal(vfslam_edge_count(b.slam), 1);
    lt_send_raw(&b, "VFSLAM_EDGE", buf, n); /* replayed: a duplicate, harmless */
    assert_int_equal(vfslam_edge_count(b.slam), 1);
    assert_int_equal(b.delivery.duplicates, 1);
    {
        /* a signed plain edge_t: no seq to tell its replay from a new measurement, refused */
        vfslam_edge_t plain = lt_edge(1, 2, 1.0, 0.0, 0.0);
        int pl = vfslam_edge_t_encode(buf, 0, 256, &plain);
        n = vfb_sign(&s, "VFSLAM_EDGE", buf, (uint32_t)pl, 10);
        lt_send_raw(&b, "VFSLAM_EDGE", buf, n);
        assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_AUTH_FAILED);
        assert_int_equal(b.c.auth_failures, 5);
        assert_int_equal(vfslam_edge_count(b.slam), 1);
    }
    /* every status the bridge sent verified, and the capture (no key) still decoded them */
    assert_true(v.ok >= 4);
    assert_int_equal(v.bad, 0);
    assert_true(c.n_status >= 4);
    /* a forged status (unsigned) and a replayed one are refused by a listener with the key */
    {
        vfslam_status_t st;
        unsigned char sb[1200];
        int sl;
        int before = v.bad;
        memset(&st, 0, sizeof st);
        st.code = VFSLAM_STATUS_T_STOPPING;
        st.message = (char *)"forged";
        sl = vfslam_status_t_encode(sb, 0, 1100, &st);
        lt_send_raw(&b, "VFSLAM_STATUS", sb, (unsigned)sl);
        assert_int_equal(v.bad, before + 1);
        n = vfb_sign(&s, "VFSLAM_STATUS", sb, (uint32_t)sl, 1); /* counter far in the past */
        lt_send_raw(&b, "VFSLAM_STATUS", sb, n);
        assert_int_equal(v.bad, before + 2);
    }
    lt_close(&b, &c);
    unlink(path);
}

/* The table itself: a jump past the window writes off the seqs it passes, which are still
 * taken when they come late, once. */
static void test_delivery_window(void **state)
{
    vfb_delivery d;
    (void)state;
    assert_int_equal(vfb_delivery_init(&d, 2), 0);
    assert_int_equal(vfb_delivery_is_new(&d, 1, 0), 1);
    vfb_delivery_take(&d, 1, 0, 0);
    vfb_delivery_take(&d, 1, 2, 0);
    assert_int_equal(vfb_delivery_missing(&d), 1);
    vfb_delivery_take(&d, 1, 2 + (int64_t)VFB_SEQ_WINDOW, 0); /* seq 1 leaves the window */
    assert_int_equal(d.written_off, 1);
    assert_int_equal(vfb_delivery_missing(&d), (int64_t)VFB_SEQ_WINDOW - 1); /* 3 .. W+1 */
    assert_int_equal(vfb_delivery_is_new(&d, 1, 2), 0);
    assert_int_equal(vfb_delivery_is_new(&d, 1, 1), 1);
    vfb_delivery_take(&d, 1, 1, 0);
    assert_int_equal(vfb_delivery_is_new(&d, 1, 1), 0);
    assert_int_equal(vfb_delivery_is_new(&d, 2, 0), 1);
    vfb_delivery_take(&d, 2, 0, 0);
    assert_int_equal(vfb_delivery_is_new(&d, 3, 0), -1); /* a third source: the table is full */
    vfb_delivery_free(&d);
}

/* More holes than hole clocks, then inputs handed back (evicted) below, among and above them:
 * the clock table stays in order and in bounds (bench/bridge.sh found a memmove of -1 entries
 * here: an eviction with the table full and the seq above every hole). */
static void test_untake_with_every_hole_clock_used(void **state)
{
    vfb_delivery d;
    int64_t q, missing;
    (void)state;
    assert_int_equal(vfb_delivery_init(&d, 1), 0);
    for (q = 0; q <= 2 * (VFB_HOLE_CLOCKS + 40); q += 2) vfb_delivery_take(&d, 1, q, q);
    assert_int_equal(d.src[0].n_clock, VFB_HOLE_CLOCKS);
    missing = vfb_delivery_missing(&d);
    vfb_delivery_untake(&d, 1, 2 * (VFB_HOLE_CLOCKS + 40), 1000000); /* above every hole */
    vfb_delivery_untake(&d, 1, 100, 1000001);                        /* among them */
    vfb_delivery_untake(&d, 1, 0, 1000002);                          /* below all: next moves back */
    assert_int_equal(vfb_delivery_missing(&d), missing + 3);
    assert_true(d.src[0].n_clock <= VFB_HOLE_CLOCKS);
    for (q = 1; q < d.src[0].n_clock; ++q) assert_true(d.src[0].clock[q - 1].below <= d.src[0].clock[q].below);
    assert_int_equal(vfb_delivery_is_new(&d, 1, 0), 1);
    assert_int_equal(vfb_delivery_is_new(&d, 1, 100), 1);
    for (q = 0; q <= 2 * (VFB_HOLE_CLOCKS + 40); ++q) vfb_delivery_take(&d, 1, q, 2000000);
    assert_int_equal(vfb_delivery_missing(&d), 0);
    assert_int_equal(d.src[0].next, 2 * (VFB_HOLE_CLOCKS + 40) + 1);
    vfb_delivery_free(&d);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_duplicates_are_dropped_before_the_log),
        cmocka_unit_test(test_gap_is_asked_for_then_reported),
        cmocka_unit_test(test_publisher_library_fills_every_gap),
        cmocka_unit_test(test_heartbeat_reveals_a_lost_tail),
        cmocka_unit_test(test_pending_queue_cannot_be_jammed),
        cmocka_unit_test(test_held_inputs_expire_after_the_horizon),
        cmocka_unit_test(test_solve_requests_are_coalesced_and_wait_for_gaps),
        cmocka_unit_test(test_key_files_are_checked),
        cmocka_unit_test(test_authentication),
        cmocka_unit_test(test_delivery_window),
        cmocka_unit_test(test_untake_with_every_hole_clock_used),
        cmocka_unit_test(test_acknowledgements_and_written_off_seqs),
        cmocka_unit_test(test_trailer_lookalike_is_a_message),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
