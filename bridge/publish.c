/*
 * What the bridge says: pose_array_t after a solve, status_t after every refused or malformed
 * message, periodically, and at start, recovery and stop.  Both are encoded into buffers sized
 * at start (pose_array_t for max_nodes poses), so publishing allocates nothing of ours.
 *
 * The bridge's clock is here, because every utime it stamps is on what it says; bridge.c reads
 * the same clock (status period, recovery time) by calling down, so time has one source.
 */
#define _POSIX_C_SOURCE 200809L /* clock_gettime */

#include "bridge.h"

#include <stdarg.h>
#include <math.h>
#include <string.h>
#include <time.h>

int64_t vfb_now_us(void)
{
    struct timespec t;
    clock_gettime(CLOCK_REALTIME, &t);
    return (int64_t)t.tv_sec * 1000000 + (int64_t)(t.tv_nsec / 1000);
}

const char *vfb_status_name(int32_t code)
{
    static const char *const names[] = {"OK",           "DECODE_FAILED", "BAD_FINGERPRINT",
                                        "NOT_FINITE",   "BAD_FIELD",     "REFUSED",
                                        "PENDING_FULL", "SOLVE_FAILED",  "LOG_FAILED",
                                        "STARTED",      "RECOVERED",     "STOPPING"};
    if (code < 0 || code >= (int32_t)(sizeof names / sizeof names[0])) return "?";
    return names[code];
}

int vfb_publish_poses(vfb_bridge *b, int64_t seq, const vfslam_solve_stats *st)
{
    vfslam_pose_array_t msg;
    uint32_t n = vfslam_node_count(b->slam), k, w = 0;
    int len;
    if (b->replaying) return 0;
    for (k = 0; k < n; ++k) {
        int64_t id;
        vfslam_pose p;
        if (vfslam_node_id(b->slam, k, &id) != VFSLAM_OK) continue;
        if (vfslam_get_pose(b->slam, id, &p, NULL) != VFSLAM_OK) continue;
        b->out_ids[w] = id;
        b->out_x[w] = p.x;
        b->out_y[w] = p.y;
        b->out_theta[w] = p.theta;
        ++w;
    }
    memset(&msg, 0, sizeof msg);
    msg.utime = vfb_now_us();
    msg.seq = seq;
    msg.num_poses = (int32_t)w;
    msg.ids = b->out_ids;
    msg.x = b->out_x;
    msg.y = b->out_y;
    msg.theta = b->out_theta;
    msg.chi2 = st->chi2_final;
    msg.num_edges = (int32_t)vfslam_edge_count(b->slam);
    msg.solve_ms = st->ms_total;
    len = vfslam_pose_array_t_encode(b->out_buf, 0, (int)b->out_cap, &msg);
    if (len < 0) return -1;
    return lcm_publish(b->lcm, b->opt.ch_poses, b->out_buf, (unsigned int)len);
}

void vfb_report(vfb_bridge *b, int32_t code, int library_error, int level, const char *fmt, ...)
{
    vfslam_status_t msg;
    unsigned char buf[1024];
    char text[256];
    va_list ap;
    int len;
    if (b->replaying) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    if (b->opt.verbose >= level)
        fprintf(stderr, "vfslam-lcm-bridge: %s: %s\n", vfb_status_name(code), text);
    memset(&msg, 0, sizeof msg);
    msg.utime = vfb_now_us();
    msg.code = code;
    msg.message = text;
    msg.edges_accepted = b->c.edges_accepted;
    msg.edges_rejected = b->c.edges_rejected;
    msg.messages_malformed = b->c.messages_malformed;
    msg.library_error = library_error;
    msg.gps_accepted = b->c.gps_accepted;
    msg.gps_rejected = b->c.gps_rejected;
    msg.edges_pending = b->n_pend_edge;
    msg.gps_pending = b->n_pend_gps;
    msg.num_nodes = b->slam ? vfslam_node_count(b->slam) : 0;
    msg.solves = b->c.solves;
    msg.solve_failures = b->c.solve_failures;
    msg.inputs = b->c.inputs;
    msg.log_damaged = b->c.log_damaged;
    msg.log_failures = b->c.log_failures;
    /* the last solve's certificate: the shortcut of vfslam_update keeps it, so the library's
     * copy, not the one in the bridge's stats, is the one in force */
    {
        vfslam_certificate cert;
        if (b->slam == NULL || vfslam_get_certificate(b->slam, &cert) != VFSLAM_OK)
            memset(&cert, 0, sizeof cert);
        msg.certificate = (int32_t)cert.verdict;
        msg.certificate_nodes = b->c.solves > 0 ? (int64_t)b->last_stats.nodes : 0;
        msg.certificate_objective = cert.verdict == VFSLAM_CERTIFICATE_NOT_RUN ? NAN : cert.objective;
        msg.certificate_gap = cert.verdict == VFSLAM_CERTIFICATE_CERTIFIED ? cert.relative_gap : NAN;
    }
    len = vfslam_status_t_encode(buf, 0, (int)sizeof buf, &msg);
    if (len > 0 && b->lcm != NULL)
        lcm_publish(b->lcm, b->opt.ch_status, buf, (unsigned int)len);
}
