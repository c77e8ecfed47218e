/*
 * libFuzzer target: the LCM bridge's decode + validate + apply path with raw bytes, exactly as
 * the daemon runs it (vfb_bridge_input: validate.c, keyframes.c, the solve policy, publish.c),
 * over LCM's in-process memq:// provider, without the event log.  A fresh bridge per input.
 *
 * Input: byte 0 chooses the limits and the policy (below); then messages, each
 *   kind byte  bits 0-1: 0 edge_t, 1 gps_t, 2 solve_request_t, 3 an edge_t on the GPS channel;
 *              bit 6 (edge and GPS): the sequenced type (sequenced_edge_t / sequenced_gps_t);
 *              bit 6 (edge, GPS): their sequenced types, sequenced_edge_t / sequenced_gps_t;
 *              bit 7: the harness writes the type's own 8-byte fingerprint first, so that the
 *              payload reaches the field checks and the library (else the bytes are the whole
 *              message, fingerprint included)
 *   u16 little-endian length, then that many payload bytes (fewer when the input ends).
 *
 * Invariants after every message: every edge the bridge counted as accepted is in the graph and
 * nothing else is (edges_accepted == vfslam_edge_count, the same for GPS); the pending queues stay
 * within max_pending; the keyframe rule never leaves a keyframe that no edge reaches (it would
 * make every later solve fail: keyframes.c); keyframes stay within the limits; after a solve the
 * published poses are finite.
 */
#define _POSIX_C_SOURCE 200809L

#include "bridge.h"
#include "fuzz_common.h"
#include "vfslam_sequenced_edge_t.h"
#include "vfslam_sequenced_gps_t.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static unsigned char g_fp_edge[8], g_fp_gps[8], g_fp_solve[8], g_fp_seq_edge[8], g_fp_seq_gps[8];

/* The fingerprint of a type: the first 8 bytes of a zeroed message's encoding (validate.c). */
#define FINGERPRINT(type, out)                                  \
    do {                                                        \
        type z_;                                                \
        unsigned char buf_[256];                                \
        memset(&z_, 0, sizeof z_);                              \
        if (type##_encode(buf_, 0, (int)sizeof buf_, &z_) < 8) abort(); \
        memcpy((out), buf_, 8);                                 \
    } while (0)

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    FINGERPRINT(vfslam_edge_t, g_fp_edge);
    FINGERPRINT(vfslam_gps_t, g_fp_gps);
    FINGERPRINT(vfslam_solve_request_t, g_fp_solve);
    FINGERPRINT(vfslam_sequenced_edge_t, g_fp_seq_edge);
    FINGERPRINT(vfslam_sequenced_gps_t, g_fp_seq_gps);
    return 0;
}

static void violated(const char *what, long long a, long long b)
{
    fprintf(stderr, "vfslam bridge invariant violated: %s (%lld vs %lld)\n", what, a, b);
    abort();
}

/* Every keyframe is an endpoint of some edge (once there are two or more). */
static void check_reached(const vfb_bridge *b)
{
    uint32_t n = vfslam_node_count(b->slam), m = vfslam_edge_count(b->slam), k, j;
    static unsigned char seen[64];
    if (n < 2 || n > sizeof seen) return;
    memset(seen, 0, n);
    for (k = 0; k < m; ++k) {
        vfslam_edge e;
        uint32_t i;
        if (vfslam_get_edge(b->slam, k, &e) != VFSLAM_OK) violated("edge unreadable", k, m);
        if (vfslam_node_index(b->slam, e.from_id, &i) == VFSLAM_OK) seen[i] = 1;
        if (vfslam_node_index(b->slam, e.to_id, &i) == VFSLAM_OK) seen[i] = 1;
    }
    for (j = 0; j < n; ++j)
        if (!seen[j]) violated("a keyframe that no edge reaches", j, n);
}

static void check(const vfb_bridge *b, int64_t solves_before)
{
    uint32_t n = vfslam_node_count(b->slam), k;
    if (b->c.edges_accepted != (int64_t)vfslam_edge_count(b->slam))
        violated("edges_accepted != vfslam_edge_count", b->c.edges_accepted, vfslam_edge_count(b->slam));
    if (b->c.gps_accepted != (int64_t)vfslam_gps_count(b->slam))
        violated("gps_accepted != vfslam_gps_count", b->c.gps_accepted, vfslam_gps_count(b->slam));
    if (b->n_pend_edge > b->opt.max_pending) violated("edge queue beyond max_pending", b->n_pend_edge, b->opt.max_pending);
    if (b->n_pend_gps > b->opt.max_pending) violated("GPS queue beyond max_pending", b->n_pend_gps, b->opt.max_pending);
    if (n > b->opt.limits.max_nodes) violated("keyframes beyond max_nodes", n, b->opt.limits.max_nodes);
    check_reached(b);
    if (b->c.solves > solves_before)
        for (k = 0; k < n; ++k) {
            int64_t id;
            vfslam_pose p;
            if (vfslam_node_id(b->slam, k, &id) != VFSLAM_OK || vfslam_get_pose(b->slam, id, &p, NULL) != VFSLAM_OK)
                violated("a solved node without a pose", k, n);
            if (!isfinite(p.x) || !isfinite(p.y) || !isfinite(p.theta))
                violated("a solved node with a pose that is not finite", k, n);
        }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const vfslam_policy policies[4] = {VFSLAM_POLICY_ON_DEMAND, VFSLAM_POLICY_EVERY_N_KEYFRAMES,
                                              VFSLAM_POLICY_LOOP_CLOSURE, VFSLAM_POLICY_LOOP_CLOSURE};
    vfb_options opt;
    vfb_bridge b;
    char err[256];
    unsigned char msg[4096 + 8];
    size_t at = 1;
    uint8_t b0 = size > 0 ? data[0] : 0;
    if (size == 0) return 0;
    vfb_options_default(&opt);
    opt.lcm_url = "memq://";
    opt.log_path = NULL;
    opt.verbose = 0;
    opt.status_period_s = 0.0;
    opt.limits.max_nodes = 2 + (b0 & 15u);
    opt.limits.max_edges = 1 + 2 * (b0 & 15u);
    opt.limits.max_gps_fixes = 1 + ((b0 >> 4) & 3u);
    opt.max_pending = 1 + ((b0 >> 4) & 3u);
    opt.config.policy = policies[(b0 >> 6) & 3u];
    opt.config.policy_every_n = 2;
    opt.solve_interval_s = 0.0; /* every request at once: the run is a function of the bytes */
    opt.defer_update_ms = 0.0;
    opt.max_sources = 4;
    if (vfb_bridge_open(&b, &opt, err, sizeof err) != 0) {
        fprintf(stderr, "vfb_bridge_open: %s\n", err);
        abort();
    }
    while (at + 3 <= size) {
        uint8_t kind = data[at];
        size_t len = (size_t)data[at + 1] | ((size_t)data[at + 2] << 8), w = 0;
        const char *channel;
        vfb_input in;
        int64_t solves = b.c.solves;
        at += 3;
        if (len > size - at) len = size - at;
        if (len > 4096) len = 4096;
        switch (kind & 3u) {
        case 0: in = VFB_IN_EDGE; channel = opt.ch_edge; break;
        case 1: in = VFB_IN_GPS; channel = opt.ch_gps; break;
        case 2: in = VFB_IN_SOLVE; channel = opt.ch_solve; break;
        default: in = VFB_IN_GPS; channel = opt.ch_gps; break; /* an edge's bytes as a fix */
        }
        if (kind & 0x80u) {
            int seq = (kind & 0x40u) != 0; /* the sequenced type of the edge or GPS channel */
            const unsigned char *fp = (kind & 3u) == 1 ? (seq ? g_fp_seq_gps : g_fp_gps)
                                    : (kind & 3u) == 2 ? g_fp_solve
                                                       : (seq ? g_fp_seq_edge : g_fp_edge);
            memcpy(msg, fp, 8);
            w = 8;
        }
        memcpy(msg + w, data + at, len);
        at += len;
        vfb_bridge_input(&b, in, channel, msg, (uint32_t)(w + len), 0);
        check(&b, solves);
        /* what the bridge published sits in memq's queue: hand it out now and then */
        (void)lcm_handle_timeout(b.lcm, 0);
    }
    vfb_bridge_close(&b);
    return 0;
}
