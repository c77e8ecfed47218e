/*
 * Helpers for the LCM bridge's cmocka tests (tests/test_lcm_*.c): a bridge on memq:// (LCM's
 * in-process provider: nothing leaves the process), a capture of what it publishes, and message
 * builders.  Header-only, static inline, so each test takes what it uses.
 */
#ifndef VFSLAM_LCM_TEST_SUPPORT_H
#define VFSLAM_LCM_TEST_SUPPORT_H

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "bridge.h"
#include "test_support.h"

#define LT_MAX_STATUS 4096

/* What the bridge published, as seen by a subscriber on the same memq instance. */
typedef struct lt_capture {
    int n_status;
    int32_t codes[LT_MAX_STATUS];
    int32_t lib_errors[LT_MAX_STATUS];
    vfslam_status_t last_status;     /* counters of the last status (message not kept) */
    char last_message[256];
    int n_poses;
    vfslam_pose_array_t *poses;      /* the last pose array (a copy) */
    int64_t pose_seqs[LT_MAX_STATUS];
    vfslam_status_t_subscription_t *sub_status;
    vfslam_pose_array_t_subscription_t *sub_poses;
} lt_capture;

static inline void lt_on_status(const lcm_recv_buf_t *rb, const char *ch, const vfslam_status_t *m,
                                void *u)
{
    lt_capture *c = u;
    (void)rb;
    (void)ch;
    if (c->n_status < LT_MAX_STATUS) {
        c->codes[c->n_status] = m->code;
        c->lib_errors[c->n_status] = m->library_error;
    }
    c->n_status++;
    c->last_status = *m;
    c->last_status.message = NULL;
    strncpy(c->last_message, m->message, sizeof c->last_message - 1);
    c->last_message[sizeof c->last_message - 1] = '\0';
}

static inline void lt_on_poses(const lcm_recv_buf_t *rb, const char *ch,
                               const vfslam_pose_array_t *m, void *u)
{
    lt_capture *c = u;
    (void)rb;
    (void)ch;
    if (c->poses) vfslam_pose_array_t_destroy(c->poses);
    c->poses = vfslam_pose_array_t_copy(m);
    if (c->n_poses < LT_MAX_STATUS) c->pose_seqs[c->n_poses] = m->seq;
    c->n_poses++;
}

/* Options for a quiet memq bridge with small limits. */
static inline void lt_options(vfb_options *o)
{
    vfb_options_default(o);
    o->lcm_url = "memq://";
    o->status_period_s = 0.0;
    o->verbose = 0;
    o->limits.max_nodes = 4000;
    o->limits.max_edges = 8000;
    o->limits.max_gps_fixes = 500;
    o->solve_interval_s = 0.0; /* every solve request answered at once (the rate limit has its own test) */
    o->defer_update_ms = 0.0;  /* an update after every input (deferral has its own test) */
}

/* A memq instance with the capture subscribed, then the bridge on it (so the capture sees the
 * bridge's STARTED or RECOVERED status and its recovery poses; lt_pump delivers them). */
static inline void lt_open(vfb_bridge *b, const vfb_options *o, lt_capture *c)
{
    char err[512];
    vfb_options opt = *o;
    lcm_t *lcm = lcm_create("memq://");
    memset(c, 0, sizeof *c);
    assert_non_null(lcm);
    c->sub_status = vfslam_status_t_subscribe(lcm, o->ch_status, lt_on_status, c);
    c->sub_poses = vfslam_pose_array_t_subscribe(lcm, o->ch_poses, lt_on_poses, c);
    opt.lcm = lcm;
    if (vfb_bridge_open(b, &opt, err, sizeof err) != 0) {
        vfslam_status_t_unsubscribe(lcm, c->sub_status);
        vfslam_pose_array_t_unsubscribe(lcm, c->sub_poses);
        lcm_destroy(lcm);
        fail_msg("vfb_bridge_open: %s", err);
    }
}

/* Dispatch until memq is empty (the bridge's outputs are queued from inside its handlers). */
static inline void lt_pump(vfb_bridge *b)
{
    while (lcm_handle_timeout(b->lcm, 0) > 0) {}
}

static inline void lt_close(vfb_bridge *b, lt_capture *c)
{
    lcm_t *lcm = b->lcm;
    vfb_bridge_close(b);
    vfslam_status_t_unsubscribe(lcm, c->sub_status);
    vfslam_pose_array_t_unsubscribe(lcm, c->sub_poses);
    lcm_destroy(lcm);
    if (c->poses) vfslam_pose_array_t_destroy(c->poses);
    c->poses = NULL;
}

static inline vfslam_edge_t lt_edge(int64_t from, int64_t to, double dx, double dy, double dth)
{
    vfslam_edge_t m;
    memset(&m, 0, sizeof m);
    m.utime = 1000000 + to;
    m.from_id = from;
    m.to_id = to;
    m.dx = dx;
    m.dy = dy;
    m.dtheta = dth;
    m.information[0] = 100.0;
    m.information[3] = 100.0;
    m.information[5] = 1000.0;
    m.sensor = (to == from + 1) ? VFSLAM_EDGE_T_ODOMETRY : VFSLAM_EDGE_T_LOOP_CLOSURE;
    return m;
}

static inline vfslam_edge_t lt_edge_from(const vfslam_edge *e, int64_t utime)
{
    vfslam_edge_t m;
    m.utime = utime;
    m.from_id = e->from_id;
    m.to_id = e->to_id;
    m.dx = e->dx;
    m.dy = e->dy;
    m.dtheta = e->dtheta;
    memcpy(m.information, e->information, sizeof m.information);
    m.sensor = (int8_t)e->sensor;
    return m;
}

static inline void lt_send_edge(vfb_bridge *b, const vfslam_edge_t *m)
{
    vfslam_edge_t_publish(b->lcm, b->opt.ch_edge, m);
    lt_pump(b);
}

static inline void lt_send_gps(vfb_bridge *b, int64_t node, double lat, double lon, double std_m)
{
    vfslam_gps_t m;
    m.utime = 2000000 + node;
    m.node_id = node;
    m.latitude_deg = lat;
    m.longitude_deg = lon;
    m.std_m = std_m;
    vfslam_gps_t_publish(b->lcm, b->opt.ch_gps, &m);
    lt_pump(b);
}

static inline void lt_send_solve(vfb_bridge *b, int64_t seq)
{
    vfslam_solve_request_t m;
    m.utime = 3000000 + seq;
    m.seq = seq;
    vfslam_solve_request_t_publish(b->lcm, b->opt.ch_solve, &m);
    lt_pump(b);
}

static inline void lt_send_raw(vfb_bridge *b, const char *channel, const void *data, unsigned n)
{
    lcm_publish(b->lcm, channel, data, n);
    lt_pump(b);
}

/* The code of the last status published, -1 if none. */
static inline int32_t lt_last_code(const lt_capture *c)
{
    return c->n_status > 0 ? c->last_status.code : -1;
}

/* One input message of a simulated stream: an edge or a solve request. */
typedef struct lt_msg {
    int kind;                 /* VFB_IN_EDGE, VFB_IN_GPS, VFB_IN_SOLVE */
    vfslam_edge_t edge;
    vfslam_gps_t gps;
    int64_t seq;
} lt_msg;

static inline void lt_send(vfb_bridge *b, const lt_msg *m)
{
    if (m->kind == VFB_IN_EDGE) vfslam_edge_t_publish(b->lcm, b->opt.ch_edge, &m->edge);
    else if (m->kind == VFB_IN_GPS) vfslam_gps_t_publish(b->lcm, b->opt.ch_gps, &m->gps);
    else {
        vfslam_solve_request_t r;
        r.utime = 5;
        r.seq = m->seq;
        vfslam_solve_request_t_publish(b->lcm, b->opt.ch_solve, &r);
    }
    lt_pump(b);
}

/* A simulated city as a message stream (edges in time order, GPS after its node's odometry,
 * a solve request every `solve_every` edges when > 0).  Free with free(). */
static inline lt_msg *lt_city_stream(uint32_t keyframes, uint64_t seed, uint32_t gps_every,
                                     uint32_t solve_every, uint32_t *count,
                                     vfslam_sim_graph *graph)
{
    vfslam_sim_config sc;
    lt_msg *out;
    uint32_t e, g = 0, n = 0;
    vfslam_sim_config_default(&sc);
    sc.keyframes = keyframes;
    sc.seed = seed;
    sc.gps_every = gps_every;
    assert_int_equal(vfslam_sim_generate(&sc, graph), VFSLAM_OK);
    out = calloc((size_t)graph->edge_count * 2 + graph->gps_count + 2, sizeof *out);
    assert_non_null(out);
    for (e = 0; e < graph->edge_count; ++e) {
        out[n].kind = VFB_IN_EDGE;
        out[n++].edge = lt_edge_from(&graph->edges[e], 1000 + e);
        for (; g < graph->gps_count && graph->gps[g].node_id == graph->edges[e].to_id; ++g) {
            if (!isfinite(graph->gps[g].latitude_deg)) continue; /* no GeographicLib */
            out[n].kind = VFB_IN_GPS;
            out[n].gps.utime = 7;
            out[n].gps.node_id = graph->gps[g].node_id;
            out[n].gps.latitude_deg = graph->gps[g].latitude_deg;
            out[n].gps.longitude_deg = graph->gps[g].longitude_deg;
            out[n].gps.std_m = graph->gps[g].std_m;
            ++n;
        }
        if (solve_every && (e + 1) % solve_every == 0) {
            out[n].kind = VFB_IN_SOLVE;
            out[n++].seq = 100 + e;
        }
    }
    *count = n;
    return out;
}

/* The poses of two pose arrays are identical, bit for bit. */
static inline void lt_assert_same_poses(const vfslam_pose_array_t *a, const vfslam_pose_array_t *b)
{
    int32_t k;
    assert_non_null(a);
    assert_non_null(b);
    assert_int_equal(a->num_poses, b->num_poses);
    assert_int_equal(a->num_edges, b->num_edges);
    for (k = 0; k < a->num_poses; ++k) {
        assert_int_equal(a->ids[k], b->ids[k]);
        assert_memory_equal(&a->x[k], &b->x[k], sizeof(double));
        assert_memory_equal(&a->y[k], &b->y[k], sizeof(double));
        assert_memory_equal(&a->theta[k], &b->theta[k], sizeof(double));
    }
    assert_memory_equal(&a->chi2, &b->chi2, sizeof(double));
}

#endif
