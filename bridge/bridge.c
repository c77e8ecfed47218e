/*
 * The bridge's life: open (arena, LCM, recovery, subscriptions), one input at a time, close.
 *
 * One input: validate -> log -> apply -> policy -> publish.  A malformed input is counted and
 * answered with a status_t, never logged.  A valid one is logged before anything else happens to
 * it (eventlog.c), then goes through the keyframe rule (keyframes.c); after every edge and GPS
 * fix vfslam_update() solves when config.policy says so, and a solve is published with seq 0.
 * A solve request runs vfslam_solve() and is answered with its own seq.  Everything the state
 * depends on is in the log, in order, so replaying it rebuilds the same state bit for bit (with
 * the time-budget policy, whose polish stops on the wall clock, only to within its tolerance).
 *
 * This file is the top of the bridge: it calls the others and none of them calls it.  The log
 * hands its records back here to replay (open_log), and the keyframe rule's refusals come back
 * through b->on_refusal, set here to report_refusal (bridge.h "Data flow").
 */
#define _POSIX_C_SOURCE 200809L /* select */

#include "bridge.h"
#include "lcm_url.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>

int vfb_bridge_kind(const vfb_bridge *b, const char *channel)
{
    if (channel == NULL) return -1;
    if (strcmp(channel, b->opt.ch_edge) == 0) return VFB_IN_EDGE;
    if (strcmp(channel, b->opt.ch_gps) == 0) return VFB_IN_GPS;
    if (strcmp(channel, b->opt.ch_solve) == 0) return VFB_IN_SOLVE;
    return -1;
}

/* The keyframe rule's refusals: a status_t, printed at verbose >= 2 like every refusal. */
static void report_refusal(vfb_bridge *b, int32_t code, int library_error, const char *text)
{
    vfb_report(b, code, library_error, 2, "%s", text);
}

static void policy_update(vfb_bridge *b)
{
    vfslam_solve_stats st;
    int solved = 0, rc;
    memset(&st, 0, sizeof st);
    rc = vfslam_update(b->slam, &solved, &st);
    if (rc != VFSLAM_OK) {
        b->c.solve_failures++;
        vfb_report(b, VFSLAM_STATUS_T_SOLVE_FAILED, rc, 2, "policy solve: %s",
                   vfslam_last_error(b->slam));
        return;
    }
    if (!solved) return;
    b->c.solves++;
    b->last_stats = st;
    b->last_seq = 0;
    b->last_solve_input = b->c.inputs;
    vfb_publish_poses(b, 0, &st);
}

/*
 * Deferred updates.  Under the loop-closure policy every closure makes a solve (13 ms on a
 * 10 000-keyframe city), so a burst of input would be handled at the rate of solves, not of
 * messages, and every answer would be stale when it went out.  So while more input is already
 * waiting, the update after an input is put off (for at most defer_update_ms from the first one
 * put off) and made once the queue is empty: one solve for the burst.  Whether input is waiting
 * is a matter of time, so each skip is written to the log (a SKIP_UPDATE record after the input)
 * and so is an owed update made later (an UPDATE record): a replay calls vfslam_update exactly
 * where the live run did, and publishes the same pose stream.
 */
static int input_waiting(vfb_bridge *b)
{
    fd_set fds;
    struct timeval tv = {0, 0};
    int fd = lcm_get_fileno(b->lcm);
    if (fd < 0) return 0;
    FD_ZERO(&fds);
    FD_SET(fd, &fds);
    return select(fd + 1, &fds, NULL, NULL, &tv) > 0;
}

static int log_marker(vfb_bridge *b, const char *channel)
{
    return vfb_log_append(&b->log, channel, "", 0, vfb_now_us());
}

/* After an edge or a fix: the policy's update now, or owed (live), or decided by the next record
 * (replay). */
static void update_after_input(vfb_bridge *b)
{
    int64_t now;
    if (b->replaying) {
        b->replay_update_due = 1;
        return;
    }
    now = vfb_now_us();
    if (b->opt.defer_update_ms > 0.0 &&
        (!b->update_owed || now - b->owed_since_us < (int64_t)(b->opt.defer_update_ms * 1e3)) &&
        input_waiting(b) && log_marker(b, VFB_CHANNEL_SKIP_UPDATE) == 0) {
        if (!b->update_owed) b->owed_since_us = now;
        b->update_owed = 1;
        return;
    }
    b->update_owed = 0;
    policy_update(b);
}

/* The owed update, once no input waits (or the log refuses the marker: then now anyway, rather
 * than never; a replay would then skip it, which costs one solve's warm start, not an input). */
static void pay_owed_update(vfb_bridge *b)
{
    /* input that is never logged (duplicates, refused or malformed messages) can keep the queue
     * busy: the bound holds here too */
    if (!b->update_owed ||
        (input_waiting(b) &&
         vfb_now_us() - b->owed_since_us < (int64_t)(b->opt.defer_update_ms * 1e3)))
        return;
    (void)log_marker(b, VFB_CHANNEL_UPDATE);
    b->update_owed = 0;
    policy_update(b);
}

/* Replay: the last input's update is made before the next record, unless that record says the
 * live run skipped it. */
static void replay_settle(vfb_bridge *b, int skip)
{
    if (b->replay_update_due && !skip) policy_update(b);
    b->replay_update_due = 0;
}

void vfb_bridge_marker(vfb_bridge *b, const char *channel)
{
    if (strcmp(channel, VFB_CHANNEL_SKIP_UPDATE) == 0) {
        replay_settle(b, 1);
        b->last_marker_skip = 1;
    } else if (strcmp(channel, VFB_CHANNEL_UPDATE) == 0) {
        replay_settle(b, 0);
        policy_update(b);
        b->last_marker_skip = 0;
    }
}

static void solve_request(vfb_bridge *b, const vfslam_solve_request_t *m)
{
    vfslam_solve_stats st;
    int rc;
    memset(&st, 0, sizeof st);
    rc = vfslam_solve(b->slam, &st);
    if (rc != VFSLAM_OK) {
        b->c.solve_failures++;
        vfb_report(b, VFSLAM_STATUS_T_SOLVE_FAILED, rc, 2, "solve request seq %lld: %s",
                   (long long)m->seq, vfslam_last_error(b->slam));
        return;
    }
    b->c.solves++;
    b->last_stats = st;
    b->last_seq = m->seq;
    b->last_solve_input = b->c.inputs;
    vfb_publish_poses(b, m->seq, &st);
}

/* The MAC of a live input (a replayed one was checked before it was logged, and the log holds
 * payloads only: nothing is cut from it).  1 and *payload_size to go on, 0 when it is refused
 * (counted, reported).  A trailer is recognised only where a payload of the channel's sizes
 * would end, so an unsigned payload whose bytes happen to read "VFA1" 44 bytes from its end
 * (a seq, an information entry) is still a payload. */
static int authentic(vfb_bridge *b, vfb_input kind, const char *channel, const void *data,
                     uint32_t size, uint32_t *payload_size)
{
    int64_t counter;
    uint32_t n;
    vfb_verdict v;
    *payload_size = size;
    if (b->replaying) return 1;
    if (!b->has_key) {
        /* a signed message to a bridge without a key: the payload, unverified */
        if (!vfb_is_payload_size(kind, size) && vfb_has_trailer(data, size, &n) &&
            vfb_is_payload_size(kind, n))
            *payload_size = n;
        return 1;
    }
    v = vfb_verify(&b->key, channel, data, size, payload_size, &counter);
    if (v == VFB_AUTH_OK) return 1;
    if (b->opt.accept_unsigned && vfb_is_payload_size(kind, size) && v != VFB_AUTH_OK) {
        *payload_size = size; /* unsigned (a "VFA1" inside it is data) */
        return 1;
    }
    b->c.auth_failures++;
    vfb_report(b, VFSLAM_STATUS_T_AUTH_FAILED, 0, 2, "%s: %s input dropped", channel,
               vfb_verdict_name(v));
    return 0;
}

/* Log one input (write-ahead); 0, or -1 when the log refused it (reported; not taken). */
static int log_input(vfb_bridge *b, const char *channel, const void *data, uint32_t size,
                     int64_t recv_utime)
{
    if (b->replaying || vfb_log_append(&b->log, channel, data, size, recv_utime) == 0) return 0;
    b->c.log_failures++;
    vfb_report(b, VFSLAM_STATUS_T_LOG_FAILED, VFSLAM_ERR_IO, 1,
               "%s: the log %s cannot be written (%s): input dropped%s", channel, b->opt.log_path,
               strerror(errno), " (a sequenced one is asked for again)");
    return -1;
}

/* A solve request waits until the last request's solve is solve_interval_s old (so requests
 * cannot starve ingestion) and until no gap is open (so the answer holds what was published
 * before the request), the latter at most gap_timeout_s.  A request that comes while one waits
 * replaces it: the waiting one is answered by the later one's solve (SOLVE_COALESCED).  The
 * request is logged when it runs, not when it came: a replay runs the same solves. */
static void run_waiting_solve(vfb_bridge *b, int64_t now_us)
{
    unsigned char buf[64];
    int len;
    if (!b->solve_wanted) return;
    if (b->last_request_solve_us != 0 &&
        now_us - b->last_request_solve_us < (int64_t)(b->opt.solve_interval_s * 1e6))
        return;
    if (vfb_delivery_gap_open(&b->delivery) &&
        now_us - b->solve_since_us < (int64_t)(b->opt.gap_timeout_s * 1e6))
        return;
    b->solve_wanted = 0;
    len = vfslam_solve_request_t_encode(buf, 0, (int)sizeof buf, &b->solve_req);
    if (len < 0 || log_input(b, b->opt.ch_solve, buf, (uint32_t)len, now_us) != 0) return;
    b->c.inputs++;
    b->last_request_solve_us = now_us;
    if (b->after_log) b->after_log(b->after_log_ctx);
    solve_request(b, &b->solve_req);
}

static void want_solve(vfb_bridge *b, const vfslam_solve_request_t *m, int64_t now_us)
{
    if (b->solve_wanted) {
        b->c.solves_coalesced++;
        vfb_report(b, VFSLAM_STATUS_T_SOLVE_COALESCED, 0, 2,
                   "solve request seq %lld is answered by the later seq %lld",
                   (long long)b->solve_req.seq, (long long)m->seq);
    } else {
        b->solve_since_us = now_us;
    }
    b->solve_wanted = 1;
    b->solve_req = *m;
    run_waiting_solve(b, now_us);
}

void vfb_bridge_input(vfb_bridge *b, vfb_input kind, const char *channel, const void *data,
                      uint32_t size, int64_t recv_utime)
{
    vfslam_edge_t edge;
    vfslam_gps_t gps;
    vfslam_solve_request_t req;
    vfb_envelope env;
    vfb_reason why;
    uint32_t n;
    int bad;

    if (b->replaying) {
        replay_settle(b, 0); /* this record is not a SKIP: the last one's update */
        b->last_marker_skip = 0;
    }
    else b->queue_delay_us = vfb_now_us() - recv_utime;
    if (!authentic(b, kind, channel, data, size, &n)) return;
    memset(&env, 0, sizeof env);
    switch (kind) {
    case VFB_IN_EDGE: bad = vfb_decode_edge_input(data, n, &edge, &env, &why); break;
    case VFB_IN_GPS: bad = vfb_decode_gps_input(data, n, &gps, &env, &why); break;
    default: bad = vfb_decode_solve(data, n, &req, &why); break;
    }
    if (bad) {
        b->c.messages_malformed++;
        vfb_report(b, why.code, 0, 2, "%s: %s", channel, why.text);
        return;
    }
    if (kind == VFB_IN_SOLVE && !b->replaying) {
        want_solve(b, &req, vfb_now_us());
        return;
    }
    if (b->has_key && !b->opt.accept_unsigned && !b->replaying && !env.sequenced) {
        /* a signed plain edge_t or gps_t has no (source, seq): a recorded copy, sent again,
         * would be taken again */
        b->c.auth_failures++;
        vfb_report(b, VFSLAM_STATUS_T_AUTH_FAILED, 0, 2,
                   "%s: a plain (unsequenced) input cannot be protected against replay; with "
                   "--key only sequenced input is taken",
                   channel);
        return;
    }
    if (env.sequenced) {
        int fresh = vfb_delivery_is_new(&b->delivery, env.source, env.seq);
        if (fresh == 0) return; /* a duplicate: counted by the delivery table, nothing else */
        if (fresh < 0) {
            b->c.messages_malformed++;
            vfb_report(b, VFSLAM_STATUS_T_BAD_FIELD, 0, 2,
                       "%s: source %lld is one more than --max-sources %lu: input dropped",
                       channel, (long long)env.source, (unsigned long)b->opt.max_sources);
            return;
        }
    }
    if (log_input(b, channel, data, n, recv_utime) != 0) return;
    if (env.sequenced)
        vfb_delivery_take(&b->delivery, env.source, env.seq, recv_utime);
    else if (kind != VFB_IN_SOLVE)
        b->c.legacy_inputs++;
    b->c.inputs++;
    if (b->after_log) b->after_log(b->after_log_ctx);
    switch (kind) {
    case VFB_IN_EDGE:
        vfb_keyframes_edge(b, &edge, &env, recv_utime);
        update_after_input(b);
        break;
    case VFB_IN_GPS:
        vfb_keyframes_gps(b, &gps, &env, recv_utime);
        update_after_input(b);
        break;
    default: solve_request(b, &req); break;
    }
}

static void on_message(const lcm_recv_buf_t *rb, const char *channel, vfb_bridge *b, vfb_input k)
{
    vfb_bridge_input(b, k, channel, rb->data, rb->data_size, rb->recv_utime);
}
static void on_edge(const lcm_recv_buf_t *rb, const char *channel, void *u)
{
    on_message(rb, channel, u, VFB_IN_EDGE);
}
static void on_gps(const lcm_recv_buf_t *rb, const char *channel, void *u)
{
    on_message(rb, channel, u, VFB_IN_GPS);
}
static void on_solve(const lcm_recv_buf_t *rb, const char *channel, void *u)
{
    on_message(rb, channel, u, VFB_IN_SOLVE);
}

static lcm_subscription_t *subscribe(vfb_bridge *b, const char *channel, lcm_msg_handler_t fn)
{
    char re[2 * 256 + 1];
    lcm_subscription_t *s = lcm_subscribe(b->lcm, vfb_channel_pattern(channel, re, sizeof re), fn, b);
    if (s != NULL) lcm_subscription_set_queue_capacity(s, b->opt.queue_capacity);
    return s;
}

static int alloc_outputs(vfb_bridge *b)
{
    size_t n = b->opt.limits.max_nodes;
    b->out_ids = malloc(n * sizeof *b->out_ids);
    b->out_x = malloc(n * sizeof *b->out_x);
    b->out_y = malloc(n * sizeof *b->out_y);
    b->out_theta = malloc(n * sizeof *b->out_theta);
    /* fingerprint, utime, seq, num_poses, 4 x n, chi2, num_edges, solve_ms */
    b->out_cap = 8 + 8 + 8 + 4 + 32 * n + 8 + 4 + 8 + VFB_TRAILER_BYTES;
    b->out_buf = b->out_cap <= 0x7fffffffu ? malloc(b->out_cap) : NULL;
    /* status_t: fixed fields and the message (< 1 KB), 16 bytes per acknowledged source */
    b->status_cap = 1024 + 16 * (size_t)b->opt.max_sources + VFB_TRAILER_BYTES;
    b->status_buf = malloc(b->status_cap);
    b->ack_id = malloc((b->opt.max_sources + 1) * sizeof *b->ack_id);
    b->ack_next = malloc((b->opt.max_sources + 1) * sizeof *b->ack_next);
    return b->out_ids && b->out_x && b->out_y && b->out_theta && b->out_buf && b->status_buf &&
                   b->ack_id && b->ack_next
               ? 0
               : -1;
}

/* The log as opt says: under --recover every valid record goes through the input handler
 * (b->replaying: nothing logged or published), then the log cuts its damaged tail off (or, with
 * --log-salvage, rewrites itself without the damaged records) and opens for appending.  Fills
 * rep.  0, or -1 with the reason in err. */
static int open_log(vfb_bridge *b, vfb_replay_report *rep, char *err, size_t errlen)
{
    vfb_log_record r;
    memset(rep, 0, sizeof *rep);
    if (vfb_log_open(&b->log, b->opt.log_path, b->opt.recover, b->opt.fsync_each,
                     b->opt.log_salvage, err, errlen) != 0)
        return -1;
    b->replaying = 1;
    while (vfb_log_next(&b->log, &r) > 0) {
        int kind = vfb_bridge_kind(b, r.channel);
        if (strncmp(r.channel, VFB_CHANNEL_PREFIX, strlen(VFB_CHANNEL_PREFIX)) == 0)
            vfb_bridge_marker(b, r.channel);
        else if (kind < 0)
            rep->skipped++;
        else
            vfb_bridge_input(b, (vfb_input)kind, r.channel, r.data, r.size, r.utime);
    }
    /* the last input's update, as the live run made it; a log that ends with a skip still owes
     * it (the UPDATE record that would have followed was not written before the stop) */
    if (b->replay_update_due) {
        replay_settle(b, 0);
    } else if (b->c.inputs > 0 && b->last_marker_skip) {
        b->update_owed = 1;
        b->owed_since_us = vfb_now_us();
    }
    b->replaying = 0;
    if (vfb_log_start(&b->log, err, errlen) != 0) return -1;
    rep->events = b->log.events;
    b->c.log_damaged = b->log.damaged_spans;
    return 0;
}

/* The RECOVERED status, then one LOG_DAMAGED per damaged span found (the first VFB_LOG_SPANS):
 * what was cut or skipped, and where, so nothing is lost without a word. */
static void report_recovery(vfb_bridge *b, const vfb_replay_report *rep, int64_t t0)
{
    const vfb_log *log = &b->log;
    long long skipped_bytes = log->damaged_bytes - log->tail_bytes;
    int64_t k, spans_skipped = log->damaged_spans - (log->tail_bytes > 0 ? 1 : 0);
    /* the counts first: a long path is what the status's one line cuts short */
    vfb_report(b, VFSLAM_STATUS_T_RECOVERED, 0, 1,
               "replayed %lld records (%lld inputs) in %.0f ms; damaged tail cut: %lld bytes; "
               "damaged records skipped: %lld spans, %lld bytes; log %s%s%s%s%s",
               (long long)rep->events, (long long)b->c.inputs, (double)(vfb_now_us() - t0) * 1e-3,
               log->tail_bytes, (long long)spans_skipped, skipped_bytes, b->opt.log_path,
               log->rewritten ? " (rewritten; as found: " : "",
               log->rewritten ? log->original_kept : "", log->rewritten ? ")" : "",
               rep->skipped > 0 ? "; records of channels the bridge does not take: left aside" : "");
    for (k = 0; k < log->damaged_spans && k < VFB_LOG_SPANS; ++k) {
        const vfb_log_span *s = &log->spans[k];
        vfb_report(b, VFSLAM_STATUS_T_LOG_DAMAGED, 0, 1,
                   "%s: %lld damaged bytes at offset %lld %s (span %lld of %lld)", b->opt.log_path,
                   s->length, s->offset,
                   s->tail ? "cut: no valid record after them" : "skipped (--log-salvage)",
                   (long long)k + 1, (long long)log->damaged_spans);
    }
}

int vfb_bridge_open(vfb_bridge *b, const vfb_options *opt, char *err, size_t errlen)
{
    vfb_replay_report rep;
    char url[1024];
    int rc;
    int64_t t0;
    memset(b, 0, sizeof *b);
    b->opt = *opt;
    b->on_refusal = report_refusal;

    b->arena_bytes = vfslam_required_bytes(&b->opt.limits);
    if (b->arena_bytes == 0) {
        snprintf(err, errlen, "arena limits too large or zero");
        return -1;
    }
    b->arena = malloc(b->arena_bytes); /* the one arena, malloc's alignment covers 8 bytes */
    if (b->arena == NULL) {
        snprintf(err, errlen, "cannot allocate an arena of %lu bytes",
                 (unsigned long)b->arena_bytes);
        vfb_bridge_close(b);
        return -1;
    }
    rc = vfslam_init(b->arena, b->arena_bytes, &b->opt.limits, &b->opt.config, &b->slam);
    if (rc != VFSLAM_OK) {
        snprintf(err, errlen, "vfslam_init: %s", vfslam_strerror(rc));
        vfb_bridge_close(b);
        return -1;
    }
    if (b->opt.key_path != NULL) {
        if (vfb_key_load(&b->key, b->opt.key_path, err, errlen) != 0) {
            vfb_bridge_close(b);
            return -1;
        }
        b->has_key = 1;
        vfb_signer_init(&b->signer, &b->key);
    }
    b->gap_report[0] = b->gap_report[1] = b->gap_report[2] = -1;
    b->kernel_drops = -1;
    if (vfb_delivery_init(&b->delivery, b->opt.max_sources) != 0 || vfb_keyframes_init(b) != 0 ||
        alloc_outputs(b) != 0) {
        snprintf(err, errlen, "out of memory for the pending queues or output buffers");
        vfb_bridge_close(b);
        return -1;
    }
    b->own_lcm = b->opt.lcm == NULL;
    if (b->own_lcm) {
        /* one second of datagrams at 1 KiB of kernel accounting each (a small datagram is
         * charged its whole buffer, about 1 KiB on loopback, not its 150 bytes), at least
         * 2 MiB; a recv_buf_size in the URL wins */
        double bytes = b->opt.expected_rate_hz * 1024.0;
        b->lcm = lcm_create(vfb_url_with_receive_buffer(b->opt.lcm_url,
                                                        bytes > 2097152.0 ? bytes : 2097152.0, url,
                                                        sizeof url));
    } else {
        b->lcm = b->opt.lcm;
    }
    if (b->lcm == NULL) {
        snprintf(err, errlen, "lcm_create(%s) failed", b->opt.lcm_url ? b->opt.lcm_url : "default");
        vfb_bridge_close(b);
        return -1;
    }
    /* recover before subscribing: the state is rebuilt before new input can interleave */
    t0 = vfb_now_us();
    if (open_log(b, &rep, err, errlen) != 0) {
        vfb_bridge_close(b);
        return -1;
    }
    /* a gap found in the log gets the whole timeout to be filled from now */
    vfb_delivery_restart_clocks(&b->delivery, vfb_now_us());
    b->sub_edge = subscribe(b, b->opt.ch_edge, on_edge);
    b->sub_gps = subscribe(b, b->opt.ch_gps, on_gps);
    b->sub_solve = subscribe(b, b->opt.ch_solve, on_solve);
    if (!b->sub_edge || !b->sub_gps || !b->sub_solve) {
        snprintf(err, errlen, "lcm_subscribe failed");
        vfb_bridge_close(b);
        return -1;
    }
    if (b->opt.recover) {
        report_recovery(b, &rep, t0);
        /* at least once: when the last input logged made a solve, its answer may not have gone
         * out before the crash (inputs are handled one at a time, so any earlier answer did) */
        if (b->c.inputs > 0 && b->last_solve_input == b->c.inputs)
            vfb_publish_poses(b, b->last_seq, &b->last_stats);
    } else {
        int rcvbuf = 0;
        (void)vfb_kernel_drops(b, &rcvbuf);
        vfb_report(b, VFSLAM_STATUS_T_STARTED, 0, 1,
                   "listening on %s, %s, %s; arena %lu bytes; receive buffer %d bytes%s; %s",
                   b->opt.ch_edge, b->opt.ch_gps, b->opt.ch_solve, (unsigned long)b->arena_bytes,
                   rcvbuf, rcvbuf == 0 ? " (not a UDP provider, or not measurable)" : "",
                   b->has_key ? (b->opt.accept_unsigned ? "signing, unsigned input taken"
                                                        : "signing, signed input only")
                              : "unauthenticated");
    }
    b->next_status_us = vfb_now_us() + (int64_t)(b->opt.status_period_s * 1e6);
    return 0;
}

static void ask_resend(void *ctx, int64_t source, int64_t from, int64_t to)
{
    vfb_bridge *b = ctx;
    if (vfb_publish_resend(b, source, from, to) == 0) b->c.resend_requests++;
}

static void give_up_gap(void *ctx, int64_t source, int64_t from, int64_t to)
{
    vfb_bridge *b = ctx;
    b->gap_report[0] = source;
    b->gap_report[1] = from;
    b->gap_report[2] = to;
    vfb_report(b, VFSLAM_STATUS_T_GAP_UNFILLED, 0, 1,
               "source %lld: seqs %lld..%lld (%lld) missing for %.1f s; still taken if they come",
               (long long)source, (long long)from, (long long)to, (long long)(to - from + 1),
               b->opt.gap_timeout_s);
    b->gap_report[0] = b->gap_report[1] = b->gap_report[2] = -1;
}

/* The time-driven work: resend requests and given-up gaps (at most every 10 ms), and a solve
 * request that waited for them or for the rate limit. */
static void tick(vfb_bridge *b)
{
    int64_t now = vfb_now_us();
    if (now >= b->next_tick_us) {
        b->next_tick_us = now + 10000;
        /* a resent message queues behind the bridge's backlog: asking again sooner than the
         * backlog's delay (twice, for the way out and back) only asks for copies already on
         * their way, and the timeout counts from when the answer could have arrived */
        int64_t backlog = b->queue_delay_us > 0 ? b->queue_delay_us : 0;
        vfb_delivery_tick(&b->delivery, now, (int64_t)(b->opt.gap_timeout_s * 1e6) + backlog,
                          2 * backlog, 256, ask_resend, give_up_gap, b);
    }
    pay_owed_update(b);
    run_waiting_solve(b, now);
}

int vfb_bridge_poll(vfb_bridge *b, int timeout_ms)
{
    int fd = lcm_get_fileno(b->lcm), rc, handled = 0;
    fd_set fds;
    struct timeval tv;
    FD_ZERO(&fds);
    FD_SET(fd, &fds);
    if ((b->solve_wanted || vfb_delivery_missing(&b->delivery) > 0) && timeout_ms > 10)
        timeout_ms = 10; /* time-driven work is waiting: come back for it */
    tv.tv_sec = timeout_ms / 1000;
    tv.tv_usec = (timeout_ms % 1000) * 1000;
    rc = select(fd + 1, &fds, NULL, NULL, &tv);
    if (rc < 0 && errno != EINTR) return -1;
    if (rc > 0 && FD_ISSET(fd, &fds)) {
        if (lcm_handle(b->lcm) != 0) return -1;
        handled = 1;
    }
    tick(b);
    if (b->opt.status_period_s > 0.0 && vfb_now_us() >= b->next_status_us) {
        vfb_report(b, VFSLAM_STATUS_T_OK, 0, 3, "running");
        b->next_status_us = vfb_now_us() + (int64_t)(b->opt.status_period_s * 1e6);
    }
    return handled;
}

void vfb_bridge_close(vfb_bridge *b)
{
    if (b->lcm != NULL && b->slam != NULL)
        vfb_report(b, VFSLAM_STATUS_T_STOPPING, 0, 1, "stopping: %lld inputs, %u keyframes, %u edges",
                   (long long)b->c.inputs, vfslam_node_count(b->slam), vfslam_edge_count(b->slam));
    vfb_log_close(&b->log);
    if (b->lcm != NULL) {
        if (b->sub_edge) lcm_unsubscribe(b->lcm, b->sub_edge);
        if (b->sub_gps) lcm_unsubscribe(b->lcm, b->sub_gps);
        if (b->sub_solve) lcm_unsubscribe(b->lcm, b->sub_solve);
        if (b->own_lcm) lcm_destroy(b->lcm);
    }
    vfb_keyframes_free(b);
    vfb_delivery_free(&b->delivery);
    free(b->out_ids);
    free(b->out_x);
    free(b->out_y);
    free(b->out_theta);
    free(b->out_buf);
    free(b->status_buf);
    free(b->ack_id);
    free(b->ack_next);
    if (b->slam) (void)vfslam_deinit(b->slam);
    free(b->arena);
    memset(b, 0, sizeof *b); /* the key with it */
}
