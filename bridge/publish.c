/*
 * What the bridge says: pose_array_t after a solve, status_t after every refused or malformed
 * message, periodically, and at start, recovery and stop.  Both are encoded into buffers sized
 * at start (pose_array_t for max_nodes poses), so publishing allocates nothing of ours.
 *
 * The bridge's clock is here, because every utime it stamps is on what it says; bridge.c reads
 * the same clock (status period, recovery time) by calling down, so time has one source.
 */
#define _POSIX_C_SOURCE 200809L /* clock_gettime, readlink, getsockopt */

#include "bridge.h"

#include <dirent.h>
#include <stdarg.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "vfslam_resend_request_t.h"

/* Every output goes out here: signed when the bridge has a key (the buffers have room for the
 * trailer). */
static int publish_raw(vfb_bridge *b, const char *channel, unsigned char *buf, uint32_t len)
{
    if (b->has_key) len = vfb_sign(&b->signer, channel, buf, len, vfb_now_us());
    return lcm_publish(b->lcm, channel, buf, len);
}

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
                                        "STARTED",      "RECOVERED",     "STOPPING",
                                        "GAP_UNFILLED", "PENDING_EVICTED", "PENDING_EXPIRED",
                                        "AUTH_FAILED",  "SOLVE_COALESCED", "LOG_DAMAGED"};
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
    len = vfslam_pose_array_t_encode(b->out_buf, 0, (int)(b->out_cap - VFB_TRAILER_BYTES), &msg);
    if (len < 0) return -1;
    return publish_raw(b, b->opt.ch_poses, b->out_buf, (uint32_t)len);
}

/* What status_t acknowledges per source: below the lowest seq not taken or written off, and
 * below the lowest one still held in a pending queue (an eviction would hand it back to be asked
 * for again, so it is not the publisher's to forget yet).  The held scan is O(held entries):
 * done at most every 50 ms, the last answer reused in between (an acknowledgement that lags is
 * safe; one that runs ahead is not, and the seqs taken since can only raise it). */
static int32_t acknowledgements(vfb_bridge *b)
{
    uint32_t k, e, at = 0;
    int64_t now = vfb_now_us();
    if (b->n_pend_edge + b->n_pend_gps > 0 && b->ack_count == (int32_t)b->delivery.n_src &&
        now - b->ack_read_us < 50000)
        return b->ack_count;
    b->ack_read_us = now;
    for (k = 0; k < b->delivery.n_src; ++k) {
        b->ack_id[k] = b->delivery.src[k].id;
        b->ack_next[k] = vfb_delivery_acked(&b->delivery, k);
    }
    for (e = 0; e < b->n_pend_edge + b->n_pend_gps; ++e) {
        int64_t holder = e < b->n_pend_edge ? b->pend_edge[e].holder : b->pend_gps[e - b->n_pend_edge].holder;
        int64_t seq = e < b->n_pend_edge ? b->pend_edge[e].seq : b->pend_gps[e - b->n_pend_edge].seq;
        if (holder == VFB_LEGACY_HOLDER) continue;
        if (at >= b->delivery.n_src || b->ack_id[at] != holder) /* held entries come in runs */
            for (at = 0; at < b->delivery.n_src && b->ack_id[at] != holder; ++at) {}
        if (at < b->delivery.n_src && seq < b->ack_next[at]) b->ack_next[at] = seq;
    }
    b->ack_count = (int32_t)b->delivery.n_src;
    return b->ack_count;
}

void vfb_report(vfb_bridge *b, int32_t code, int library_error, int level, const char *fmt, ...)
{
    vfslam_status_t msg;
    unsigned char *buf = b->status_buf;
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
    msg.duplicates = b->delivery.duplicates;
    msg.legacy_inputs = b->c.legacy_inputs;
    msg.resend_requests = b->c.resend_requests;
    msg.seqs_missing = vfb_delivery_missing(&b->delivery);
    msg.seqs_given_up = b->delivery.given_up;
    msg.gap_source = b->gap_report[0];
    msg.gap_from_seq = b->gap_report[1];
    msg.gap_to_seq = b->gap_report[2];
    msg.kernel_drops = vfb_kernel_drops(b, NULL);
    msg.pending_evicted = b->c.pending_evicted;
    msg.pending_expired = b->c.pending_expired;
    msg.auth_failures = b->c.auth_failures;
    msg.solves_coalesced = b->c.solves_coalesced;
    msg.log_failures = b->c.log_failures;
    msg.log_damaged = b->c.log_damaged;
    msg.queue_delay_us = b->queue_delay_us;
    msg.num_sources = b->ack_id != NULL ? acknowledgements(b) : 0;
    msg.source_id = b->ack_id;
    msg.source_next_seq = b->ack_next;
    if (buf == NULL) return; /* the buffers are allocated at start: nothing to say before */
    len = vfslam_status_t_encode(buf, 0, (int)(b->status_cap - VFB_TRAILER_BYTES), &msg);
    if (len > 0 && b->lcm != NULL) publish_raw(b, b->opt.ch_status, buf, (uint32_t)len);
}

int vfb_publish_resend(vfb_bridge *b, int64_t source, int64_t from, int64_t to)
{
    vfslam_resend_request_t m;
    unsigned char buf[64 + VFB_TRAILER_BYTES];
    int len;
    if (b->replaying || b->lcm == NULL) return -1;
    m.utime = vfb_now_us();
    m.source = source;
    m.from_seq = from;
    m.to_seq = to;
    len = vfslam_resend_request_t_encode(buf, 0, 64, &m);
    if (len < 0) return -1;
    return publish_raw(b, b->opt.ch_resend, buf, (uint32_t)len);
}

/* The inodes of this process's sockets: /proc/self/fd's links read "socket:[inode]". */
static int socket_fds(int *fd, unsigned long *inode, int cap)
{
    DIR *d = opendir("/proc/self/fd");
    struct dirent *e;
    int n = 0;
    if (d == NULL) return -1;
    while ((e = readdir(d)) != NULL && n < cap) {
        char path[300], link[64];
        ssize_t m;
        snprintf(path, sizeof path, "/proc/self/fd/%s", e->d_name);
        m = readlink(path, link, sizeof link - 1);
        if (m <= 0) continue;
        link[m] = '\0';
        if (sscanf(link, "socket:[%lu]", &inode[n]) == 1) fd[n++] = atoi(e->d_name);
    }
    closedir(d);
    return n;
}

/* /proc/self/net/udp{,6}: "sl local rem st tx:rx tr:when retr uid timeout inode ref ptr drops". */
int64_t vfb_kernel_drops(vfb_bridge *b, int *rcvbuf)
{
    static const char *const tables[2] = {"/proc/self/net/udp", "/proc/self/net/udp6"};
    int fd[64], n, k, t, found = 0;
    unsigned long inode[64];
    int64_t drops = 0, now = vfb_now_us();
    if (rcvbuf == NULL && now - b->kernel_drops_read_us < 100000) return b->kernel_drops;
    b->kernel_drops_read_us = now;
    if (rcvbuf) *rcvbuf = 0;
    n = socket_fds(fd, inode, 64);
    for (t = 0; t < 2 && n > 0; ++t) {
        FILE *f = fopen(tables[t], "r");
        char line[512];
        if (f == NULL) continue;
        if (fgets(line, sizeof line, f) == NULL) { /* the header */
            fclose(f);
            continue;
        }
        while (fgets(line, sizeof line, f) != NULL) {
            unsigned long ino = 0, dr = 0;
            /* fields 10 (inode) and 13 (drops), counted from 1 */
            if (sscanf(line, "%*s %*s %*s %*s %*s %*s %*s %*s %*s %lu %*s %*s %lu", &ino, &dr) != 2)
                continue;
            for (k = 0; k < n; ++k)
                if (inode[k] == ino) {
                    int size = 0;
                    socklen_t sl = sizeof size;
                    drops += (int64_t)dr;
                    found = 1;
                    if (rcvbuf && getsockopt(fd[k], SOL_SOCKET, SO_RCVBUF, &size, &sl) == 0 &&
                        size > *rcvbuf)
                        *rcvbuf = size;
                }
        }
        fclose(f);
    }
    b->kernel_drops = found ? drops : -1;
    return b->kernel_drops;
}
