/*
 * vfslam-listener: print what vfslam-lcm-bridge publishes: one line per pose update
 * (vfslam.pose_array_t) and per status (vfslam.status_t); with --dump also the bridge's inputs.
 *
 *   vfslam-listener                                  follow the bridge
 *   vfslam-listener --until-seq 7 --poses-out p.g2o  wait for the answer to solve request 7
 *   vfslam-listener --json --dump                    everything, as JSON lines (%.17g numbers)
 *   vfslam-listener --timeout 10                     listen for 10 s, then exit 0
 *
 * Anyone can publish on a channel, so every message is checked before it is decoded: the
 * fingerprint, and the exact length its counts imply (a pose_array_t claiming 2^31 poses is not
 * allocated; a status_t string must end inside the message with its NUL).
 * Exit status: 0 (signal, or the --until condition met), 1 LCM failure, 2 bad command line,
 * 3 --timeout passed first.
 */
#define _POSIX_C_SOURCE 200809L /* sigaction, clock_gettime, select */

#include "auth.h"
#include "lcm_url.h"
#include "publisher.h"
#include "vfslam_edge_t.h"
#include "vfslam_gps_t.h"
#include "vfslam_pose_array_t.h"
#include "vfslam_sequenced_edge_t.h"
#include "vfslam_sequenced_gps_t.h"
#include "vfslam_solve_request_t.h"
#include "vfslam_status_t.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>
#include <time.h>

typedef struct options {
    const char *lcm_url, *poses_out, *key_path;
    const char *ch_edge, *ch_gps, *ch_solve, *ch_poses, *ch_status;
    int json, dump, quiet;
    int has_seq, has_status, has_poses_seq;
    long long until_seq, poses_seq;
    int until_status;
    double timeout_s;
} options;

typedef struct listener {
    options o;
    int done;
    long long malformed;
    vfslam_pose_array_t last; /* a copy of the pose array to write, when --poses-out */
    int have_last;
    int has_key;              /* --key: every message must carry a valid, fresh MAC */
    vfb_key key;
    vfb_replay_guard guard;
    long long auth_rejected[4]; /* by vfb_verdict: [1] unsigned, [2] bad MAC, [3] replayed */
} listener;

static volatile sig_atomic_t g_stop = 0;
static void on_signal(int sig) { (void)sig; g_stop = 1; }

static const char *const k_status[] = {"OK",           "DECODE_FAILED", "BAD_FINGERPRINT",
                                       "NOT_FINITE",   "BAD_FIELD",     "REFUSED",
                                       "PENDING_FULL", "SOLVE_FAILED",  "LOG_FAILED",
                                       "STARTED",      "RECOVERED",     "STOPPING",
                                       "GAP_UNFILLED", "PENDING_EVICTED", "PENDING_EXPIRED",
                                       "AUTH_FAILED",  "SOLVE_COALESCED", "LOG_DAMAGED"};
#define N_STATUS ((int)(sizeof k_status / sizeof k_status[0]))

static void usage(FILE *out)
{
    fprintf(out,
            "usage: vfslam-listener [options]\n"
            "  --lcm-url URL        LCM provider (default: LCM's)\n"
            "  --json               JSON lines (numbers %%.17g, NaN as null)\n"
            "  --dump               also print edge_t, gps_t and solve_request_t messages\n"
            "  --until-seq S        exit 0 once a pose_array_t with seq S arrived\n"
            "  --until-status C     exit 0 once a status_t with code C (name or number) arrived\n"
            "  --poses-out FILE     at exit, write the last pose array (with --poses-seq S, the\n"
            "                       last one with seq S; with --until-seq S, that one) as\n"
            "                       VERTEX_SE2 lines (%%.17g)\n"
            "  --timeout S          exit 3 if --until-* is not met within S seconds\n"
            "  --key FILE           take only messages signed with this key (HMAC-SHA-256 trailer,\n"
            "                       bridge/README.md \"Authentication\"); count the others\n"
            "  --quiet              print nothing but errors\n"
            "  --poses-channel C --status-channel C --edge-channel C --gps-channel C\n"
            "  --solve-channel C    channel names (defaults VFSLAM_POSES, VFSLAM_STATUS, ...)\n");
}

static int parse_args(int argc, char **argv, options *o)
{
    int i, k;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        char *end = NULL;
        if (strcmp(a, "--json") == 0) { o->json = 1; continue; }
        if (strcmp(a, "--dump") == 0) { o->dump = 1; continue; }
        if (strcmp(a, "--quiet") == 0) { o->quiet = 1; continue; }
        if (strcmp(a, "--help") == 0) { usage(stdout); exit(0); }
        if (v == NULL) {
            fprintf(stderr, "vfslam-listener: %s needs a value\n", a);
            return 0;
        }
        ++i;
        if (strcmp(a, "--lcm-url") == 0) o->lcm_url = v;
        else if (strcmp(a, "--poses-out") == 0) o->poses_out = v;
        else if (strcmp(a, "--key") == 0) o->key_path = v;
        else if (strcmp(a, "--poses-channel") == 0) o->ch_poses = v;
        else if (strcmp(a, "--status-channel") == 0) o->ch_status = v;
        else if (strcmp(a, "--edge-channel") == 0) o->ch_edge = v;
        else if (strcmp(a, "--gps-channel") == 0) o->ch_gps = v;
        else if (strcmp(a, "--solve-channel") == 0) o->ch_solve = v;
        else if (strcmp(a, "--until-seq") == 0) {
            errno = 0;
            o->until_seq = strtoll(v, &end, 10);
            if (*v == '\0' || *end != '\0' || errno == ERANGE) goto bad;
            o->has_seq = 1;
        } else if (strcmp(a, "--poses-seq") == 0) {
            errno = 0;
            o->poses_seq = strtoll(v, &end, 10);
            if (*v == '\0' || *end != '\0' || errno == ERANGE) goto bad;
            o->has_poses_seq = 1;
        } else if (strcmp(a, "--until-status") == 0) {
            for (k = 0; k < N_STATUS && strcmp(v, k_status[k]) != 0; ++k) {}
            if (k == N_STATUS) {
                k = (int)strtol(v, &end, 10);
                if (*v == '\0' || *end != '\0') goto bad;
            }
            o->until_status = k;
            o->has_status = 1;
        } else if (strcmp(a, "--timeout") == 0) {
            o->timeout_s = strtod(v, &end);
            if (*v == '\0' || *end != '\0' || !(o->timeout_s > 0.0)) goto bad;
        } else {
            fprintf(stderr, "vfslam-listener: unknown option: %s\n", a);
            return 0;
        }
        continue;
    bad:
        fprintf(stderr, "vfslam-listener: bad value for %s: %s\n", a, v);
        return 0;
    }
    return 1;
}

static uint32_t be32(const unsigned char *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | p[3];
}

static void json_num(const char *key, double v)
{
    if (isfinite(v)) printf(",\"%s\":%.17g", key, v);
    else printf(",\"%s\":null", key);
}

static void json_str(const char *key, const char *s)
{
    printf(",\"%s\":\"", key);
    for (; *s; ++s) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\') printf("\\%c", c);
        else if (c < 0x20 || c >= 0x7f) printf("\\u%04x", c);
        else putchar(c);
    }
    putchar('"');
}

/* {"type":"...","channel":"..." (the channel is anyone's string: escaped) */
static void json_head(const char *type, const char *channel)
{
    printf("{\"type\":\"%s\"", type);
    json_str("channel", channel);
}

static void malformed(listener *l, const char *channel, const char *why)
{
    l->malformed++;
    fprintf(stderr, "vfslam-listener: malformed message on %s: %s\n", channel, why);
}

/* The payload of a message: with --key, only one whose MAC is valid and whose counter is newer
 * than the last taken on its channel (else counted and 0); without, a trailer is cut off
 * unread, and each handler takes the whole message instead when its own length checks say the
 * whole is a message (a payload whose bytes happen to read "VFA1" 44 bytes from its end). */
static int payload(listener *l, const lcm_recv_buf_t *rb, const char *channel, uint32_t *size)
{
    vfb_verdict v;
    *size = rb->data_size;
    if (!l->has_key) {
        uint32_t n;
        if (vfb_has_trailer(rb->data, rb->data_size, &n)) *size = n;
        return 1;
    }
    v = vfb_verify_fresh(&l->key, &l->guard, channel, rb->data, rb->data_size, size);
    if (v == VFB_AUTH_OK) return 1;
    l->auth_rejected[v]++;
    fprintf(stderr, "vfslam-listener: %s message on %s rejected\n", vfb_verdict_name(v), channel);
    return 0;
}

/* Without a key, payload() cut off anything shaped like a trailer; a message of a fixed-size
 * type whose whole length is one of its type's sizes (a and b) had none: its last bytes only
 * looked like one. */
static uint32_t whole_if_sized(const listener *l, const lcm_recv_buf_t *rb, uint32_t size, int a,
                               int b)
{
    if (!l->has_key && size != rb->data_size && ((int)rb->data_size == a || (int)rb->data_size == b))
        return rb->data_size;
    return size;
}

/* FNV-1a over the encoded poses and chi2: two runs that print the same digest hold the same
 * poses bit for bit. */
static unsigned long long digest(const unsigned char *p, size_t n)
{
    unsigned long long h = 1469598103934665603ull;
    size_t k;
    for (k = 0; k < n; ++k) {
        h ^= p[k];
        h *= 1099511628211ull;
    }
    return h;
}

static void keep_last(listener *l, const vfslam_pose_array_t *m)
{
    vfslam_pose_array_t *c;
    if (l->have_last) vfslam_pose_array_t_decode_cleanup(&l->last);
    c = vfslam_pose_array_t_copy(m);
    if (c == NULL) { l->have_last = 0; return; }
    l->last = *c;
    free(c); /* the arrays now belong to l->last */
    l->have_last = 1;
}

static int write_poses(const vfslam_pose_array_t *m, const char *path)
{
    FILE *f = fopen(path, "w");
    int32_t k;
    if (f == NULL) return -1;
    for (k = 0; k < m->num_poses; ++k)
        fprintf(f, "VERTEX_SE2 %lld %.17g %.17g %.17g\n", (long long)m->ids[k], m->x[k], m->y[k],
                m->theta[k]);
    return fclose(f) == 0 ? 0 : -1;
}

static void on_poses(const lcm_recv_buf_t *rb, const char *channel, void *u)
{
    listener *l = u;
    vfslam_pose_array_t z, m;
    const unsigned char *d = rb->data;
    unsigned char ref[64];
    int base;
    uint32_t n, size;
    if (!payload(l, rb, channel, &size)) return;
    memset(&z, 0, sizeof z);
    base = vfslam_pose_array_t_encode(ref, 0, (int)sizeof ref, &z); /* the message without poses */
    if (base < 0 || size < 28 || memcmp(d, ref, 8) != 0) {
        malformed(l, channel, "not a vfslam.pose_array_t (length or fingerprint)");
        return;
    }
    n = be32(d + 24);
    if (!l->has_key && size != rb->data_size &&
        (uint64_t)rb->data_size == (uint64_t)base + 32u * (uint64_t)n)
        size = rb->data_size; /* the whole is a pose array: no trailer after all */
    if (n > 0x7fffffffu || (uint64_t)size != (uint64_t)base + 32u * (uint64_t)n) {
        malformed(l, channel, "pose_array_t: num_poses does not match the length");
        return;
    }
    memset(&m, 0, sizeof m);
    if (vfslam_pose_array_t_decode(rb->data, 0, (int)size, &m) != (int)size) {
        vfslam_pose_array_t_decode_cleanup(&m);
        malformed(l, channel, "pose_array_t: decoder refused it");
        return;
    }
    if (!l->o.quiet) {
        unsigned long long h = digest(d + 28, 32u * (size_t)n + 8u);
        if (l->o.json) {
            json_head("pose_array", channel);
            printf(",\"utime\":%lld,\"seq\":%lld,"
                   "\"num_poses\":%d,\"num_edges\":%d",
                   (long long)m.utime, (long long)m.seq, (int)m.num_poses,
                   (int)m.num_edges);
            json_num("chi2", m.chi2);
            json_num("solve_ms", m.solve_ms);
            printf(",\"digest\":\"%016llx\"}\n", h);
        } else {
            printf("poses  seq=%lld n=%d edges=%d chi2=%.6g solve_ms=%.2f digest=%016llx\n",
                   (long long)m.seq, (int)m.num_poses, (int)m.num_edges, m.chi2, m.solve_ms, h);
        }
        fflush(stdout);
    }
    if (l->o.poses_out && (!l->o.has_poses_seq || m.seq == l->o.poses_seq)) keep_last(l, &m);
    if (l->o.has_seq && m.seq == l->o.until_seq) l->done = 1;
    vfslam_pose_array_t_decode_cleanup(&m);
}

static void on_status(const lcm_recv_buf_t *rb, const char *channel, void *u)
{
    listener *l = u;
    vfslam_status_t m;
    const unsigned char *d = rb->data;
    uint32_t size;
    const char *name;
    if (!payload(l, rb, channel, &size)) return;
    if (!l->has_key && size != rb->data_size && vfp_status_length_ok(d, rb->data_size))
        size = rb->data_size; /* the whole is a status: no trailer after all */
    if (!vfp_status_length_ok(d, size)) {
        malformed(l, channel,
                  "not a vfslam.status_t (fingerprint, string or acknowledgement length)");
        return;
    }
    memset(&m, 0, sizeof m);
    if (vfslam_status_t_decode(rb->data, 0, (int)size, &m) != (int)size) {
        vfslam_status_t_decode_cleanup(&m);
        malformed(l, channel, "status_t: decoder refused it");
        return;
    }
    name = m.code >= 0 && m.code < N_STATUS ? k_status[m.code] : "?";
    if (!l->o.quiet) {
        if (l->o.json) {
            json_head("status", channel);
            printf(",\"utime\":%lld,\"code\":%d,"
                   "\"code_name\":\"%s\"",
                   (long long)m.utime, (int)m.code, name);
            json_str("message", m.message);
            printf(",\"edges_accepted\":%lld,\"edges_rejected\":%lld,\"messages_malformed\":%lld,"
                   "\"library_error\":%d,\"gps_accepted\":%lld,\"gps_rejected\":%lld,"
                   "\"edges_pending\":%lld,\"gps_pending\":%lld,\"num_nodes\":%lld,"
                   "\"solves\":%lld,\"solve_failures\":%lld,\"inputs\":%lld,"
                   "\"duplicates\":%lld,\"legacy_inputs\":%lld,\"resend_requests\":%lld,"
                   "\"seqs_missing\":%lld,\"seqs_given_up\":%lld,\"gap_source\":%lld,"
                   "\"gap_from_seq\":%lld,\"gap_to_seq\":%lld,\"kernel_drops\":%lld,"
                   "\"pending_evicted\":%lld,\"pending_expired\":%lld,\"auth_failures\":%lld,"
                   "\"solves_coalesced\":%lld,\"log_damaged\":%lld,\"log_failures\":%lld}\n",
                   (long long)m.edges_accepted, (long long)m.edges_rejected,
                   (long long)m.messages_malformed, (int)m.library_error,
                   (long long)m.gps_accepted, (long long)m.gps_rejected,
                   (long long)m.edges_pending, (long long)m.gps_pending, (long long)m.num_nodes,
                   (long long)m.solves, (long long)m.solve_failures, (long long)m.inputs,
                   (long long)m.duplicates, (long long)m.legacy_inputs,
                   (long long)m.resend_requests, (long long)m.seqs_missing,
                   (long long)m.seqs_given_up, (long long)m.gap_source, (long long)m.gap_from_seq,
                   (long long)m.gap_to_seq, (long long)m.kernel_drops,
                   (long long)m.pending_evicted, (long long)m.pending_expired,
                   (long long)m.auth_failures, (long long)m.solves_coalesced,
                   (long long)m.log_damaged, (long long)m.log_failures);
        } else {
            printf("status %s \"%s\" nodes=%lld accepted=%lld rejected=%lld malformed=%lld "
                   "pending=%lld inputs=%lld\n",
                   name, m.message, (long long)m.num_nodes, (long long)m.edges_accepted,
                   (long long)m.edges_rejected, (long long)m.messages_malformed,
                   (long long)(m.edges_pending + m.gps_pending), (long long)m.inputs);
        }
        fflush(stdout);
    }
    if (l->o.has_status && m.code == l->o.until_status) l->done = 1;
    vfslam_status_t_decode_cleanup(&m);
}

static void on_edge(const lcm_recv_buf_t *rb, const char *channel, void *u)
{
    listener *l = u;
    vfslam_edge_t m;
    vfslam_sequenced_edge_t q;
    uint32_t size;
    int k, sequenced;
    if (!payload(l, rb, channel, &size)) return;
    memset(&m, 0, sizeof m);
    memset(&q, 0, sizeof q);
    size = whole_if_sized(l, rb, size, vfslam_edge_t_encoded_size(&m),
                          vfslam_sequenced_edge_t_encoded_size(&q));
    sequenced = vfslam_sequenced_edge_t_decode(rb->data, 0, (int)size, &q) == (int)size;
    if (sequenced)
        m = q.edge;
    else if (vfslam_edge_t_decode(rb->data, 0, (int)size, &m) != (int)size) {
        malformed(l, channel, "not a vfslam.edge_t or vfslam.sequenced_edge_t");
        return;
    }
    if (l->o.quiet) return;
    if (l->o.json) {
        json_head("edge", channel);
        if (sequenced) printf(",\"source\":%lld,\"seq\":%lld", (long long)q.source, (long long)q.seq);
        printf(",\"utime\":%lld,\"from_id\":%lld,\"to_id\":%lld", (long long)m.utime,
               (long long)m.from_id, (long long)m.to_id);
        json_num("dx", m.dx);
        json_num("dy", m.dy);
        json_num("dtheta", m.dtheta);
        printf(",\"information\":[");
        for (k = 0; k < 6; ++k) {
            if (isfinite(m.information[k])) printf("%s%.17g", k ? "," : "", m.information[k]);
            else printf("%snull", k ? "," : "");
        }
        printf("],\"sensor\":%d}\n", (int)m.sensor);
    } else {
        printf("edge   %lld->%lld (%.6g, %.6g, %.6g) sensor=%d\n", (long long)m.from_id,
               (long long)m.to_id, m.dx, m.dy, m.dtheta, (int)m.sensor);
    }
    fflush(stdout);
}

static void on_gps(const lcm_recv_buf_t *rb, const char *channel, void *u)
{
    listener *l = u;
    vfslam_gps_t m;
    vfslam_sequenced_gps_t q;
    uint32_t size;
    int sequenced;
    if (!payload(l, rb, channel, &size)) return;
    memset(&m, 0, sizeof m);
    memset(&q, 0, sizeof q);
    size = whole_if_sized(l, rb, size, vfslam_gps_t_encoded_size(&m),
                          vfslam_sequenced_gps_t_encoded_size(&q));
    sequenced = vfslam_sequenced_gps_t_decode(rb->data, 0, (int)size, &q) == (int)size;
    if (sequenced)
        m = q.gps;
    else if (vfslam_gps_t_decode(rb->data, 0, (int)size, &m) != (int)size) {
        malformed(l, channel, "not a vfslam.gps_t or vfslam.sequenced_gps_t");
        return;
    }
    if (l->o.quiet) return;
    if (l->o.json) {
        json_head("gps", channel);
        if (sequenced) printf(",\"source\":%lld,\"seq\":%lld", (long long)q.source, (long long)q.seq);
        printf(",\"utime\":%lld,\"node_id\":%lld", (long long)m.utime, (long long)m.node_id);
        json_num("latitude_deg", m.latitude_deg);
        json_num("longitude_deg", m.longitude_deg);
        json_num("std_m", m.std_m);
        printf("}\n");
    } else {
        printf("gps    %lld (%.9f, %.9f) std=%.3g\n", (long long)m.node_id, m.latitude_deg,
               m.longitude_deg, m.std_m);
    }
    fflush(stdout);
}

static void on_solve(const lcm_recv_buf_t *rb, const char *channel, void *u)
{
    listener *l = u;
    vfslam_solve_request_t m;
    uint32_t size;
    if (!payload(l, rb, channel, &size)) return;
    memset(&m, 0, sizeof m);
    size = whole_if_sized(l, rb, size, vfslam_solve_request_t_encoded_size(&m), -1);
    if (vfslam_solve_request_t_decode(rb->data, 0, (int)size, &m) != (int)size) {
        malformed(l, channel, "not a vfslam.solve_request_t");
        return;
    }
    if (l->o.quiet) return;
    if (l->o.json) {
        json_head("solve_request", channel);
        printf(",\"utime\":%lld,\"seq\":%lld}\n", (long long)m.utime, (long long)m.seq);
    } else {
        printf("solve  seq=%lld\n", (long long)m.seq);
    }
    fflush(stdout);
}

/* Subscribe to exactly this channel (a pattern that matches itself only), queueing at most cap. */
static void listen_to(lcm_t *lcm, const char *channel, lcm_msg_handler_t fn, listener *l, int cap)
{
    char re[2 * 256 + 1];
    lcm_subscription_set_queue_capacity(
        lcm_subscribe(lcm, vfb_channel_pattern(channel, re, sizeof re), fn, l), cap);
}

static double mono_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

int main(int argc, char **argv)
{
    listener l;
    lcm_t *lcm;
    struct sigaction sa;
    double t0;
    int rc = 0, fd;

    memset(&l, 0, sizeof l);
    l.o.ch_edge = "VFSLAM_EDGE";
    l.o.ch_gps = "VFSLAM_GPS";
    l.o.ch_solve = "VFSLAM_SOLVE";
    l.o.ch_poses = "VFSLAM_POSES";
    l.o.ch_status = "VFSLAM_STATUS";
    if (!parse_args(argc, argv, &l.o)) {
        usage(stderr);
        return 2;
    }
    if (l.o.has_seq && !l.o.has_poses_seq) {
        l.o.has_poses_seq = 1;
        l.o.poses_seq = l.o.until_seq;
    }
    if (l.o.key_path != NULL) {
        char err[512];
        if (vfb_key_load(&l.key, l.o.key_path, err, sizeof err) != 0) {
            fprintf(stderr, "vfslam-listener: %s\n", err);
            return 2;
        }
        l.has_key = 1;
    }
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    {
        /* 16 MiB: a 10 000-pose pose_array_t is 320 kB, and a listener that is not scheduled for
         * a moment must not lose the next ones at its socket */
        char url[1024];
        lcm = lcm_create(vfb_url_with_receive_buffer(l.o.lcm_url, 16777216.0, url, sizeof url));
    }
    if (lcm == NULL) {
        fprintf(stderr, "vfslam-listener: lcm_create(%s) failed\n", l.o.lcm_url ? l.o.lcm_url : "default");
        return 1;
    }
    /* channel names as patterns that match themselves only (vfb_channel_pattern) */
    listen_to(lcm, l.o.ch_poses, on_poses, &l, 1000);
    listen_to(lcm, l.o.ch_status, on_status, &l, 1000);
    if (l.o.dump) {
        listen_to(lcm, l.o.ch_edge, on_edge, &l, 100000);
        listen_to(lcm, l.o.ch_gps, on_gps, &l, 100000);
        listen_to(lcm, l.o.ch_solve, on_solve, &l, 1000);
    }
    fd = lcm_get_fileno(lcm);
    t0 = mono_s();
    while (!g_stop && !l.done) {
        fd_set fds;
        struct timeval tv;
        FD_ZERO(&fds);
        FD_SET(fd, &fds);
        tv.tv_sec = 0;
        tv.tv_usec = 200000;
        if (select(fd + 1, &fds, NULL, NULL, &tv) > 0 && lcm_handle(lcm) != 0) {
            rc = 1;
            break;
        }
        if (l.o.timeout_s > 0.0 && mono_s() - t0 > l.o.timeout_s) {
            if (l.o.has_seq || l.o.has_status) {
                fprintf(stderr, "vfslam-listener: timed out after %.1f s\n", l.o.timeout_s);
                rc = 3;
            }
            break;
        }
    }
    if (l.o.poses_out && l.have_last && write_poses(&l.last, l.o.poses_out) != 0) {
        fprintf(stderr, "vfslam-listener: cannot write %s\n", l.o.poses_out);
        rc = 1;
    }
    if (l.have_last) vfslam_pose_array_t_decode_cleanup(&l.last);
    if (l.o.json && !l.o.quiet)
        printf("{\"type\":\"summary\",\"malformed\":%lld,\"auth_unsigned\":%lld,"
               "\"auth_bad_mac\":%lld,\"auth_replayed\":%lld}\n",
               l.malformed, l.auth_rejected[1], l.auth_rejected[2], l.auth_rejected[3]);
    lcm_destroy(lcm);
    return rc;
}
