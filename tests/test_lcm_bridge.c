/*
 * The bridge's handlers over memq:// (in-process LCM, the same code the daemon runs): the
 * keyframe rule and its pending queues, refusals and malformed messages answered on the status
 * channel while the bridge keeps going, the solve policies and solve requests, capacity limits,
 * the command line, and the poses of a streamed city against a batch solve of the same graph.
 */
#include "lcm_test_support.h"

static int have_geodetic(void)
{
    static uint64_t buf[8 * 1024];
    vfslam_limits lim = {2, 1, 1, 0, 0};
    vfslam_t *s;
    int ok;
    size_t n = vfslam_required_bytes(&lim);
    if (n > sizeof buf || vfslam_init(buf, sizeof buf, &lim, NULL, &s) != VFSLAM_OK) return 0;
    vfslam_add_keyframe(s, 1, 0.0);
    ok = vfslam_add_gps(s, 1, 48.0, 2.0, 1.0) == VFSLAM_OK;
    vfslam_deinit(s); /* the buffer is static: the next call initialises it again */
    return ok;
}

static uint32_t nodes(const vfb_bridge *b) { return vfslam_node_count(b->slam); }

/* A bridge (lt_options) that solves only when asked, so a test sees what each message did. */
static void open_on_demand(vfb_bridge *b, lt_capture *c)
{
    vfb_options o;
    lt_options(&o);
    o.config.policy = VFSLAM_POLICY_ON_DEMAND;
    lt_open(b, &o, c);
}

/* Send the edge lt_edge() builds from these arguments (information, sensor, utime). */
static void send_edge(vfb_bridge *b, int64_t from, int64_t to, double dx, double dy, double dth)
{
    vfslam_edge_t e = lt_edge(from, to, dx, dy, dth);
    lt_send_edge(b, &e);
}

static void test_first_edge_and_new_nodes(void **state)
{
    vfb_bridge b;
    lt_capture c;
    vfslam_edge_t e;
    vfslam_pose p;
    (void)state;
    open_on_demand(&b, &c);
    lt_pump(&b);
    assert_int_equal(c.n_status, 1);
    assert_int_equal(c.codes[0], VFSLAM_STATUS_T_STARTED);
    send_edge(&b, 10, 11, 1.0, 0.0, 0.0); /* rule 1: both */
    assert_int_equal(nodes(&b), 2);
    send_edge(&b, 11, 12, 1.0, 0.0, 0.5); /* rule 2: to_id */
    e = lt_edge(10, 12, 2.0, 0.0, 0.5);
    e.sensor = VFSLAM_EDGE_T_LOOP_CLOSURE;
    lt_send_edge(&b, &e); /* rule 3 */
    assert_int_equal(nodes(&b), 3);
    assert_int_equal(vfslam_edge_count(b.slam), 3);
    assert_int_equal(b.c.edges_accepted, 3);
    assert_int_equal(c.n_poses, 0); /* on-demand: nothing until asked */
    lt_send_solve(&b, 41);
    assert_int_equal(c.n_poses, 1);
    assert_int_equal(c.poses->seq, 41);
    assert_int_equal(c.poses->num_poses, 3);
    assert_int_equal(c.poses->ids[0], 10); /* the gauge: first from_id */
    assert_true(c.poses->x[0] == 0.0 && c.poses->theta[0] == 0.0);
    assert_int_equal(vfslam_get_pose(b.slam, 12, &p, NULL), VFSLAM_OK);
    assert_true(fabs(p.x - 2.0) < 1e-9 && fabs(p.theta - 0.5) < 1e-9);
    assert_true(c.poses->chi2 < 1e-12);
    assert_int_equal(c.poses->num_edges, 3);
    assert_int_equal(b.c.inputs, 4);
    lt_close(&b, &c);
}

static void test_pending_edges_wait_for_their_node(void **state)
{
    vfb_bridge b;
    lt_capture c;
    (void)state;
    open_on_demand(&b, &c);
    send_edge(&b, 0, 1, 1.0, 0.0, 0.0);
    send_edge(&b, 3, 4, 1.0, 0.0, 0.0); /* from 3 unknown: held */
    send_edge(&b, 2, 3, 1.0, 0.0, 0.0); /* from 2 unknown: held */
    send_edge(&b, 4, 1, -3.0, 0.0, 0.0); /* from 4 unknown, to 1 known: held */
    assert_int_equal(nodes(&b), 2);
    assert_int_equal(b.n_pend_edge, 3);
    assert_int_equal(b.c.edges_accepted, 1);
    send_edge(&b, 1, 2, 1.0, 0.0, 0.0); /* creates 2 -> drains 2->3, then 3->4, then 4->1 */
    assert_int_equal(nodes(&b), 5);
    assert_int_equal(b.n_pend_edge, 0);
    assert_int_equal(b.c.edges_accepted, 5);
    assert_int_equal(b.c.edges_rejected, 0);
    lt_send_solve(&b, 1);
    assert_int_equal(c.poses->num_poses, 5);
    assert_int_equal(c.poses->num_edges, 5);
    assert_true(c.poses->chi2 < 1e-12);
    lt_send_raw(&b, "NOBODY", "x", 1); /* not a channel of the bridge: ignored */
    assert_int_equal(b.c.messages_malformed, 0);
    lt_close(&b, &c);
}

/* A full queue evicts its oldest entry, reported (the jam cases: tests/test_lcm_delivery.c). */
static void test_pending_queue_full_evicts_the_oldest(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    (void)state;
    lt_options(&o);
    o.max_pending = 2;
    o.pending_per_source = 2;
    lt_open(&b, &o, &c);
    send_edge(&b, 0, 1, 1.0, 0.0, 0.0);
    send_edge(&b, 5, 6, 1.0, 0.0, 0.0);
    send_edge(&b, 6, 7, 1.0, 0.0, 0.0);
    assert_int_equal(b.n_pend_edge, 2);
    send_edge(&b, 7, 8, 1.0, 0.0, 0.0);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_PENDING_EVICTED);
    assert_int_equal(c.last_status.edges_rejected, 0);
    assert_int_equal(c.last_status.pending_evicted, 1);
    assert_int_equal(c.last_status.edges_pending, 1); /* published between eviction and holding */
    assert_non_null(strstr(c.last_message, "5->6"));
    assert_int_equal(b.n_pend_edge, 2);
    assert_int_equal(b.pend_edge[0].edge.from_id, 6);
    assert_int_equal(b.pend_edge[1].edge.from_id, 7);
    lt_close(&b, &c);
}

static void test_gps_held_until_its_node(void **state)
{
    vfb_bridge b;
    lt_capture c;
    (void)state;
    if (!have_geodetic()) vt_skip("built without GeographicLib: geodetic fixes are refused");
    open_on_demand(&b, &c);
    lt_send_gps(&b, 2, 48.8566, 2.3522, 2.0); /* graph empty: held */
    assert_int_equal(b.n_pend_gps, 1);
    send_edge(&b, 0, 1, 1.0, 0.0, 0.0);
    assert_int_equal(b.n_pend_gps, 1);
    send_edge(&b, 1, 2, 1.0, 0.0, 0.0);
    assert_int_equal(b.n_pend_gps, 0);
    assert_int_equal(b.c.gps_accepted, 1);
    assert_int_equal(vfslam_gps_count(b.slam), 1);
    lt_send_gps(&b, 1, 48.8566, 2.3522, 2.0); /* known node: straight in */
    assert_int_equal(b.c.gps_accepted, 2);
    lt_send_gps(&b, 1, 200.0, 2.3522, 2.0); /* refused by the library: latitude out of range */
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_REFUSED);
    assert_int_equal(c.last_status.library_error, VFSLAM_ERR_BAD_GPS);
    lt_send_gps(&b, 99, 48.0, 2.0, -1.0); /* unknown node and a bad std: refused, not held */
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_REFUSED);
    assert_int_equal(b.n_pend_gps, 0);
    assert_int_equal(b.c.gps_rejected, 2);
    lt_close(&b, &c);
}

/* An edge the library refuses must not leave behind the keyframe made for it. */
static void test_refused_edges_leave_no_trace(void **state)
{
    vfb_bridge b;
    lt_capture c;
    vfslam_edge_t e;
    (void)state;
    open_on_demand(&b, &c);
    e = lt_edge(0, 1, 1.0, 0.0, 0.0);
    e.information[0] = -1.0; /* not positive definite, on the first edge */
    lt_send_edge(&b, &e);
    assert_int_equal(nodes(&b), 0);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_REFUSED);
    assert_int_equal(c.last_status.library_error, VFSLAM_ERR_NOT_POSITIVE_DEFINITE);
    send_edge(&b, 5, 5, 1.0, 0.0, 0.0); /* a self loop into an empty graph */
    assert_int_equal(nodes(&b), 0);
    assert_int_equal(c.last_status.library_error, VFSLAM_ERR_SELF_LOOP);
    send_edge(&b, 0, 1, 1.0, 0.0, 0.0);
    e = lt_edge(1, 2, 1.0, 0.0, 0.0);
    e.information[3] = 0.0; /* singular, on an edge that would create node 2 */
    lt_send_edge(&b, &e);
    assert_int_equal(nodes(&b), 2);
    assert_int_equal(c.last_status.library_error, VFSLAM_ERR_NOT_POSITIVE_DEFINITE);
    send_edge(&b, 1, 1, 0.0, 0.0, 0.0); /* a self loop on a known node */
    assert_int_equal(c.last_status.library_error, VFSLAM_ERR_SELF_LOOP);
    e = lt_edge(8, 9, 1.0, 0.0, 0.0);
    e.information[5] = -5.0; /* would be held: refused at once instead */
    lt_send_edge(&b, &e);
    assert_int_equal(b.n_pend_edge, 0);
    assert_int_equal(c.last_status.library_error, VFSLAM_ERR_NOT_POSITIVE_DEFINITE);
    assert_int_equal(b.c.edges_rejected, 5);
    assert_int_equal(b.c.edges_accepted, 1);
    assert_int_equal(b.c.messages_malformed, 0);
    lt_send_solve(&b, 2); /* the graph is still whole */
    assert_int_equal(c.n_poses, 1);
    assert_int_equal(c.poses->num_poses, 2);
    lt_close(&b, &c);
}

/* A probe handle vfslam_init refuses (here its arena made to look too small) leaves no handle to
 * ask why: every edge and fix that needs the probe is refused with the code's own message, read
 * from nowhere else (keyframes.c once read the message of a handle that was never laid out). */
static void test_probe_that_cannot_start_refuses(void **state)
{
    vfb_bridge b;
    lt_capture c;
    size_t probe_bytes;
    const char *why = vfslam_strerror(VFSLAM_ERR_BUFFER_TOO_SMALL);
    (void)state;
    open_on_demand(&b, &c);
    probe_bytes = b.probe_bytes;
    b.probe_bytes = 8; /* vfslam_init: BUFFER_TOO_SMALL, *out not written */
    send_edge(&b, 0, 1, 1.0, 0.0, 0.0); /* rule 1 tries the probe first */
    assert_int_equal(nodes(&b), 0);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_REFUSED);
    assert_int_equal(c.last_status.library_error, VFSLAM_ERR_BUFFER_TOO_SMALL);
    assert_non_null(strstr(c.last_message, why));
    assert_non_null(strstr(c.last_message, "0->1"));
    lt_send_gps(&b, 7, 48.8566, 2.3522, 2.0); /* unknown node: the probe before holding it */
    assert_int_equal(c.last_status.library_error, VFSLAM_ERR_BUFFER_TOO_SMALL);
    assert_non_null(strstr(c.last_message, why));
    assert_int_equal(b.n_pend_gps, 0);
    b.probe_bytes = probe_bytes;
    send_edge(&b, 0, 1, 1.0, 0.0, 0.0); /* the probe back: the same edge goes in */
    assert_int_equal(nodes(&b), 2);
    b.probe_bytes = 8;
    send_edge(&b, 5, 6, 1.0, 0.0, 0.0); /* rule 4 tries the probe before holding */
    assert_int_equal(c.last_status.library_error, VFSLAM_ERR_BUFFER_TOO_SMALL);
    assert_non_null(strstr(c.last_message, why));
    assert_int_equal(b.n_pend_edge, 0);
    send_edge(&b, 0, 1, 1.0, 0.0, 0.0); /* between known nodes: no probe, no refusal */
    assert_int_equal(b.c.edges_accepted, 2);
    assert_int_equal(b.c.edges_rejected, 2);
    assert_int_equal(b.c.gps_rejected, 1);
    b.probe_bytes = probe_bytes;
    lt_close(&b, &c);
}

static void test_capacity_refusals_keep_the_graph_solvable(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    (void)state;
    lt_options(&o);
    o.config.policy = VFSLAM_POLICY_ON_DEMAND;
    o.limits.max_nodes = 3;
    o.limits.max_edges = 3;
    lt_open(&b, &o, &c);
    send_edge(&b, 0, 1, 1.0, 0.0, 0.0);
    send_edge(&b, 1, 2, 1.0, 0.0, 0.0);
    send_edge(&b, 2, 3, 1.0, 0.0, 0.0);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_REFUSED);
    assert_int_equal(c.last_status.library_error, VFSLAM_ERR_CAPACITY);
    assert_int_equal(nodes(&b), 3);
    send_edge(&b, 0, 2, 2.0, 0.0, 0.0); /* the third edge fits */
    send_edge(&b, 2, 0, -2.0, 0.0, 0.0); /* the fourth does not */
    assert_int_equal(c.last_status.library_error, VFSLAM_ERR_CAPACITY);
    assert_int_equal(b.c.edges_accepted, 3);
    assert_int_equal(b.c.edges_rejected, 2);
    lt_send_solve(&b, 9);
    assert_int_equal(c.poses->seq, 9);
    assert_int_equal(c.poses->num_poses, 3);
    lt_close(&b, &c);
}

/* Hostile input on every input channel: each one counted and answered, the bridge goes on. */
static void test_malformed_messages_are_counted_and_answered(void **state)
{
    vfb_bridge b;
    lt_capture c;
    vfslam_edge_t e;
    vfslam_status_t st;
    unsigned char buf[512];
    int n, k, before;
    (void)state;
    open_on_demand(&b, &c);
    lt_pump(&b);
    before = c.n_status;
    lt_send_raw(&b, "VFSLAM_EDGE", "garbage", 7);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_DECODE_FAILED);
    memset(&st, 0, sizeof st);
    st.message = (char *)"I am not an edge";
    n = vfslam_status_t_encode(buf, 0, (int)sizeof buf, &st);
    lt_send_raw(&b, "VFSLAM_EDGE", buf, (unsigned)n);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_BAD_FINGERPRINT);
    send_edge(&b, 0, 1, NAN, 0.0, 0.0);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_NOT_FINITE);
    assert_non_null(strstr(c.last_message, "dx"));
    e = lt_edge(0, 1, 1.0, 0.0, 0.0);
    e.information[4] = INFINITY;
    lt_send_edge(&b, &e);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_NOT_FINITE);
    e = lt_edge(0, 1, 1.0, 0.0, 0.0);
    e.sensor = 9;
    lt_send_edge(&b, &e);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_BAD_FIELD);
    n = vfslam_edge_t_encode(buf, 0, (int)sizeof buf, &e);
    lt_send_raw(&b, "VFSLAM_EDGE", buf, (unsigned)n - 1); /* truncated */
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_DECODE_FAILED);
    lt_send_raw(&b, "VFSLAM_GPS", buf, (unsigned)n); /* an edge on the GPS channel */
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_BAD_FINGERPRINT);
    lt_send_raw(&b, "VFSLAM_SOLVE", "", 0); /* empty */
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_DECODE_FAILED);
    for (k = 0; k < 200; ++k) { /* a burst of random junk */
        unsigned char junk[64];
        int j;
        for (j = 0; j < 64; ++j) junk[j] = (unsigned char)(k * 31 + j * 7);
        lt_send_raw(&b, k % 2 ? "VFSLAM_EDGE" : "VFSLAM_GPS", junk, (unsigned)(k % 64));
    }
    assert_int_equal(b.c.messages_malformed, 8 + 200);
    assert_int_equal(c.n_status - before, 8 + 200); /* one status each */
    assert_int_equal(c.last_status.messages_malformed, 208);
    assert_int_equal(b.c.inputs, 0); /* none of it was taken */
    assert_int_equal(nodes(&b), 0);
    /* still working */
    send_edge(&b, 0, 1, 1.0, 0.0, 0.0);
    lt_send_solve(&b, 5);
    assert_int_equal(c.n_poses, 1);
    assert_int_equal(c.poses->seq, 5);
    lt_close(&b, &c);
}

static void test_solve_failures_are_reported(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    (void)state;
    lt_options(&o);
    lt_open(&b, &o, &c);
    lt_send_solve(&b, 3); /* empty graph */
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_SOLVE_FAILED);
    assert_int_equal(c.last_status.library_error, VFSLAM_ERR_EMPTY);
    assert_non_null(strstr(c.last_message, "seq 3"));
    assert_int_equal(c.last_status.solve_failures, 1);
    send_edge(&b, 0, 1, 1.0, 0.0, 0.0);
    lt_send_solve(&b, 4);
    assert_int_equal(c.poses->seq, 4);
    assert_int_equal(b.c.solves, 1);
    lt_close(&b, &c);
}

static void test_every_n_policy_publishes_seq_zero(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    int k;
    (void)state;
    lt_options(&o);
    o.config.policy = VFSLAM_POLICY_EVERY_N_KEYFRAMES;
    o.config.policy_every_n = 5;
    lt_open(&b, &o, &c);
    for (k = 0; k < 11; ++k) { /* 12 keyframes */
        send_edge(&b, k, k + 1, 1.0, 0.0, 0.1);
    }
    assert_int_equal(c.n_poses, 2);
    assert_int_equal(c.pose_seqs[0], 0);
    assert_int_equal(c.pose_seqs[1], 0);
    assert_int_equal(c.poses->num_poses, 10);
    lt_close(&b, &c);
}

static void test_loop_closure_policy(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    vfslam_edge_t e;
    int k;
    (void)state;
    lt_options(&o); /* the daemon's default policy */
    assert_int_equal(o.config.policy, VFSLAM_POLICY_LOOP_CLOSURE);
    lt_open(&b, &o, &c);
    for (k = 0; k < 4; ++k) { /* a square */
        send_edge(&b, k, k + 1, 1.0, 0.0, 1.5707963267948966);
    }
    assert_int_equal(c.n_poses, 0);
    e = lt_edge(4, 0, 0.0, 0.0, 0.0);
    e.sensor = VFSLAM_EDGE_T_LOOP_CLOSURE;
    lt_send_edge(&b, &e);
    assert_int_equal(c.n_poses, 1);
    assert_int_equal(c.poses->seq, 0);
    assert_int_equal(c.poses->num_poses, 5);
    lt_close(&b, &c);
}

/* --certify: each solve's verdict rides on status_t (a robot logs "map certified globally optimal
 * at keyframe k"); without it the status says the certificate did not run. */
static void test_status_carries_the_certificate(void **state)
{
    int certify;
    (void)state;
    for (certify = 0; certify <= 1; ++certify) {
        vfb_bridge b;
        vfb_options o;
        lt_capture c;
        vfslam_edge_t e;
        int k;
        lt_options(&o);
        o.config.certify = certify ? VFSLAM_CERTIFY_CHECK : VFSLAM_CERTIFY_OFF;
        lt_open(&b, &o, &c);
        for (k = 0; k < 4; ++k) send_edge(&b, k, k + 1, 1.0, 0.01 * k, 1.57);
        e = lt_edge(4, 0, 0.02, -0.01, 0.0);
        e.sensor = VFSLAM_EDGE_T_LOOP_CLOSURE;
        lt_send_edge(&b, &e);
        assert_int_equal(c.n_poses, 1);
        vfb_report(&b, VFSLAM_STATUS_T_OK, 0, 9, "probe");
        lt_pump(&b);
        assert_int_equal(c.last_status.certificate_nodes, 5);
        if (certify) {
            assert_int_equal(c.last_status.certificate, VFSLAM_STATUS_T_CERTIFICATE_CERTIFIED);
            assert_true(c.last_status.certificate_objective > 0.0);
            assert_true(c.last_status.certificate_gap >= 0.0 && c.last_status.certificate_gap <= 1e-6);
        } else {
            assert_int_equal(c.last_status.certificate, VFSLAM_STATUS_T_CERTIFICATE_NOT_RUN);
            assert_true(isnan(c.last_status.certificate_objective));
            assert_true(isnan(c.last_status.certificate_gap));
        }
        lt_close(&b, &c);
    }
}

/* A city streamed edge by edge ends with the poses of one batch solve of the same graph. */
static void test_streamed_city_equals_batch_solve(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    vfslam_sim_graph g;
    lt_msg *msgs;
    uint32_t n, k;
    vfslam_t *batch;
    vfslam_limits lim = {0, 0, 0, 0, 0};
    (void)state;
    memset(&g, 0, sizeof g);
    msgs = lt_city_stream(600, 11, 0, 0, &n, &g);
    lt_options(&o);
    lt_open(&b, &o, &c);
    for (k = 0; k < n; ++k) lt_send(&b, &msgs[k]);
    assert_true(c.n_poses > 0); /* the loop-closure policy solved along the way */
    lt_send_solve(&b, 600);
    assert_int_equal(c.poses->seq, 600);
    assert_int_equal(c.poses->num_poses, (int32_t)g.node_count);

    lim = vfslam_sim_limits(&g);
    batch = vt_make(&lim, NULL);
    assert_int_equal(vfslam_sim_feed(&g, batch, 0), VFSLAM_OK);
    assert_int_equal(vfslam_solve(batch, NULL), VFSLAM_OK);
    for (k = 0; k < g.node_count; ++k) {
        vfslam_pose p;
        assert_int_equal(c.poses->ids[k], g.ids[k]);
        assert_int_equal(vfslam_get_pose(batch, g.ids[k], &p, NULL), VFSLAM_OK);
        assert_true(fabs(p.x - c.poses->x[k]) < 1e-9);
        assert_true(fabs(p.y - c.poses->y[k]) < 1e-9);
        assert_true(fabs(p.theta - c.poses->theta[k]) < 1e-9);
    }
    assert_int_equal(b.c.edges_accepted, (int64_t)g.edge_count);
    assert_int_equal(b.c.edges_rejected + b.c.messages_malformed, 0);
    vt_free(batch);
    vfslam_sim_free(&g);
    free(msgs);
    lt_close(&b, &c);
}

static int parse(vfb_options *o, const char *const *argv, int argc)
{
    FILE *devnull = fopen("/dev/null", "w");
    int rc;
    vfb_options_default(o);
    rc = vfb_options_parse(argc, (char **)argv, o, devnull);
    fclose(devnull);
    return rc;
}

static void test_command_line(void **state)
{
    vfb_options o;
    (void)state;
    {
        const char *a[] = {"b", "--policy", "every-n", "--every-n", "7", "--max-nodes", "100",
                           "--max-edges", "200", "--max-gps", "0", "--max-pending", "5",
                           "--log", "x.log", "--recover", "--fsync", "--method", "decoupled",
                           "--edge-channel", "E", "--status-period", "0.5", "--lcm-url",
                           "memq://", "--certify", "restart"};
        assert_int_equal(parse(&o, a, 27), 1);
        assert_int_equal(o.config.certify, VFSLAM_CERTIFY_RESTART);
        assert_int_equal(o.config.policy, VFSLAM_POLICY_EVERY_N_KEYFRAMES);
        assert_int_equal(o.config.policy_every_n, 7);
        assert_int_equal(o.limits.max_nodes, 100);
        assert_int_equal(o.limits.max_edges, 200);
        assert_int_equal(o.limits.max_gps_fixes, 0);
        assert_int_equal(o.max_pending, 5);
        assert_true(o.recover && o.fsync_each);
        assert_string_equal(o.log_path, "x.log");
        assert_string_equal(o.ch_edge, "E");
        assert_int_equal(o.config.method, VFSLAM_METHOD_DECOUPLED);
        assert_true(o.status_period_s == 0.5);
    }
    {
        const char *a[] = {"b", "--policy", "sometimes"};
        assert_int_equal(parse(&o, a, 3), 0);
    }
    {
        const char *a[] = {"b", "--certify", "maybe"};
        assert_int_equal(parse(&o, a, 3), 0);
    }
    {
        const char *a[] = {"b", "--max-nodes", "-4"};
        assert_int_equal(parse(&o, a, 3), 0);
    }
    {
        const char *a[] = {"b", "--every-n"};
        assert_int_equal(parse(&o, a, 2), 0);
    }
    {
        const char *a[] = {"b", "--recover"};
        assert_int_equal(parse(&o, a, 2), 0); /* needs --log */
    }
    {
        const char *a[] = {"b", "--status-channel", "VFSLAM_EDGE"};
        assert_int_equal(parse(&o, a, 3), 0); /* it would answer itself forever */
    }
    {
        const char *a[] = {"b", "--edge-channel", "has space"};
        assert_int_equal(parse(&o, a, 3), 0);
    }
    {
        const char *a[] = {"b", "--frobnicate"};
        assert_int_equal(parse(&o, a, 2), 0);
    }
    {
        const char *a[] = {"b", "--help"};
        assert_int_equal(parse(&o, a, 2), -1);
    }
}

/* A channel name with regular-expression characters matches itself only. */
static void test_channel_names_are_not_patterns(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    vfslam_edge_t e = lt_edge(0, 1, 1.0, 0.0, 0.0);
    (void)state;
    lt_options(&o);
    o.ch_edge = "ROBOT.EDGE+";
    lt_open(&b, &o, &c);
    vfslam_edge_t_publish(b.lcm, "ROBOTxEDGEE", &e);
    lt_pump(&b);
    assert_int_equal(nodes(&b), 0);
    vfslam_edge_t_publish(b.lcm, "ROBOT.EDGE+", &e);
    lt_pump(&b);
    assert_int_equal(nodes(&b), 2);
    lt_close(&b, &c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_first_edge_and_new_nodes),
        cmocka_unit_test(test_status_carries_the_certificate),
        cmocka_unit_test(test_pending_edges_wait_for_their_node),
        cmocka_unit_test(test_pending_queue_full_evicts_the_oldest),
        cmocka_unit_test(test_gps_held_until_its_node),
        cmocka_unit_test(test_refused_edges_leave_no_trace),
        cmocka_unit_test(test_probe_that_cannot_start_refuses),
        cmocka_unit_test(test_capacity_refusals_keep_the_graph_solvable),
        cmocka_unit_test(test_malformed_messages_are_counted_and_answered),
        cmocka_unit_test(test_solve_failures_are_reported),
        cmocka_unit_test(test_every_n_policy_publishes_seq_zero),
        cmocka_unit_test(test_loop_closure_policy),
        cmocka_unit_test(test_streamed_city_equals_batch_solve),
        cmocka_unit_test(test_command_line),
        cmocka_unit_test(test_channel_names_are_not_patterns),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
