/*
 * Publisher-side delivery (publisher.h).  Everything is sent through one path, send_slot(), so a
 * first transmission, a resend and a heartbeat are the same bytes under a fresh trailer: the
 * bridge takes whichever copy arrives first and counts the others as duplicates.
 */
#define _POSIX_C_SOURCE 200809L /* clock_gettime */

#include "publisher.h"
#include "lcm_url.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "vfslam_resend_request_t.h"
#include "vfslam_status_t.h"
#include "vfslam_sequenced_edge_t.h"
#include "vfslam_sequenced_gps_t.h"

static double mono_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static int64_t real_us(void)
{
    struct timespec t;
    clock_gettime(CLOCK_REALTIME, &t);
    return (int64_t)t.tv_sec * 1000000 + t.tv_nsec / 1000;
}

static uint64_t splitmix(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* A source id nobody else picks: 63 random bits (urandom; time and pid if it cannot be read). */
static int64_t random_source(void)
{
    uint64_t v = 0;
    FILE *f = fopen("/dev/urandom", "rb");
    if (f == NULL || fread(&v, sizeof v, 1, f) != 1) {
        v = (uint64_t)real_us() ^ ((uint64_t)getpid() << 40);
        v = splitmix(&v);
    }
    if (f) fclose(f);
    v &= 0x7fffffffffffffffull;
    return v ? (int64_t)v : 1;
}

void vfp_options_default(vfp_options *o)
{
    memset(o, 0, sizeof *o);
    o->history = 65536;
    o->ch_edge = "VFSLAM_EDGE";
    o->ch_gps = "VFSLAM_GPS";
    o->ch_resend = "VFSLAM_RESEND";
    o->ch_status = "VFSLAM_STATUS";
    o->heartbeat_s = 0.5;
}

static int send_slot(vfp_publisher *p, int64_t seq)
{
    uint32_t at = (uint32_t)((uint64_t)seq % p->o.history);
    unsigned char buf[VFP_SLOT_BYTES + VFB_TRAILER_BYTES];
    uint32_t n = p->len[at];
    const char *ch = p->kind[at] ? p->o.ch_gps : p->o.ch_edge;
    memcpy(buf, p->slot + (size_t)at * VFP_SLOT_BYTES, n);
    if (p->has_key) n = vfb_sign(&p->signer, ch, buf, n, real_us());
    p->last_send_s = mono_s();
    return lcm_publish(p->lcm, ch, buf, n) == 0 ? 0 : -1;
}

static void on_resend(const lcm_recv_buf_t *rb, const char *channel, void *u)
{
    vfp_publisher *p = u;
    vfslam_resend_request_t r;
    uint32_t size = rb->data_size;
    int64_t s, oldest;
    int n = 0;
    if (p->has_key) {
        if (vfb_verify_fresh(&p->o.key[0], &p->guard, channel, rb->data, rb->data_size, &size) !=
            VFB_AUTH_OK) {
            p->c.requests_rejected++;
            return;
        }
    } else if (vfslam_resend_request_t_decode(rb->data, 0, (int)size, &r) != (int)size) {
        uint32_t n; /* not a request as it is: a signed one, read without the key */
        if (vfb_has_trailer(rb->data, rb->data_size, &n)) size = n;
    }
    if (vfslam_resend_request_t_decode(rb->data, 0, (int)size, &r) != (int)size) return;
    if (r.source != p->o.source || r.to_seq < r.from_seq) return;
    p->c.resend_requests++;
    oldest = p->next_seq - (int64_t)p->o.history;
    if (oldest < p->o.first_seq) oldest = p->o.first_seq;
    /* counted from from_seq, not up to to_seq: a request that ends at INT64_MAX must not make
     * the loop variable overflow */
    for (s = r.from_seq; n < VFP_RESEND_MAX && (uint64_t)(s - r.from_seq) <= (uint64_t)r.to_seq - (uint64_t)r.from_seq; ++s, ++n) {
        if (s < oldest || s >= p->next_seq) {
            p->c.resend_unavailable++;
            continue;
        }
        if (send_slot(p, s) == 0) p->c.resent++;
    }
}

static uint32_t be32(const unsigned char *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | p[3];
}

int vfp_status_length_ok(const void *data, uint32_t size)
{
    const unsigned char *d = data;
    vfslam_status_t z;
    unsigned char ref[1024];
    int base;
    uint32_t len;
    memset(&z, 0, sizeof z);
    z.message = (char *)"";
    base = vfslam_status_t_encode(ref, 0, (int)sizeof ref, &z) - 1; /* without the string's NUL */
    if (base < 0 || data == NULL || size < 24 || memcmp(d, ref, 8) != 0) return 0;
    len = be32(d + 20); /* the string's length, NUL included */
    if (len < 1 || len > size || (uint64_t)size < (uint64_t)base + len) return 0;
    if (d[24 + len - 1] != '\0' || memchr(d + 24, '\0', len - 1) != NULL) return 0;
    /* base + len ends with the acknowledgement count; 16 bytes each follow */
    return (uint64_t)size == (uint64_t)base + len + 16u * (uint64_t)be32(d + base + len - 4);
}

/* The bridge's acknowledgement of this source, from any status_t (signed, with a key).  The
 * lengths are checked first: the generated decoder allocates a forged count before it finds the
 * message too short. */
static void on_status(const lcm_recv_buf_t *rb, const char *channel, void *u)
{
    vfp_publisher *p = u;
    vfslam_status_t m;
    uint32_t size = rb->data_size, n;
    int32_t k;
    if (p->has_key) {
        if (vfb_verify_fresh(&p->signer.key, &p->status_guard, channel, rb->data, rb->data_size,
                             &size) != VFB_AUTH_OK) {
            p->c.acks_rejected++;
            return;
        }
    } else if (!vfp_status_length_ok(rb->data, size) && vfb_has_trailer(rb->data, size, &n)) {
        size = n; /* signed, read without the key */
    }
    if (!vfp_status_length_ok(rb->data, size)) return;
    memset(&m, 0, sizeof m);
    if (vfslam_status_t_decode(rb->data, 0, (int)size, &m) != (int)size) {
        vfslam_status_t_decode_cleanup(&m);
        return;
    }
    for (k = 0; k < m.num_sources; ++k)
        if (m.source_id[k] == p->o.source && m.source_next_seq[k] > p->acked_next)
            p->acked_next = m.source_next_seq[k];
    vfslam_status_t_decode_cleanup(&m);
}

int vfp_init(vfp_publisher *p, lcm_t *lcm, const vfp_options *o, char *err, size_t errlen)
{
    char re[2 * 256 + 1];
    memset(p, 0, sizeof *p);
    p->lcm = lcm;
    p->o = *o;
    if (p->o.history == 0) p->o.history = 1;
    if (p->o.source == 0) p->o.source = random_source();
    if (p->o.first_seq < 0) {
        snprintf(err, errlen, "first_seq %lld is negative", (long long)p->o.first_seq);
        return -1;
    }
    p->next_seq = p->o.first_seq;
    p->rng = (uint64_t)p->o.source;
    p->slot = malloc((size_t)p->o.history * VFP_SLOT_BYTES);
    p->len = calloc(p->o.history, sizeof *p->len);
    p->kind = calloc(p->o.history, sizeof *p->kind);
    if (p->slot == NULL || p->len == NULL || p->kind == NULL) {
        snprintf(err, errlen, "no memory for a history of %lu messages",
                 (unsigned long)p->o.history);
        vfp_free(p);
        return -1;
    }
    if (o->key != NULL) {
        p->has_key = 1;
        vfb_signer_init(&p->signer, o->key);
        p->o.key = &p->signer.key; /* our own copy: the caller's may go */
    }
    p->sub = lcm_subscribe(lcm, vfb_channel_pattern(p->o.ch_resend, re, sizeof re), on_resend, p);
    if (p->sub == NULL) {
        snprintf(err, errlen, "lcm_subscribe(%s) failed", p->o.ch_resend);
        vfp_free(p);
        return -1;
    }
    if (p->o.ch_status != NULL) {
        p->sub_status =
            lcm_subscribe(lcm, vfb_channel_pattern(p->o.ch_status, re, sizeof re), on_status, p);
        if (p->sub_status == NULL) {
            snprintf(err, errlen, "lcm_subscribe(%s) failed", p->o.ch_status);
            vfp_free(p);
            return -1;
        }
        /* the latest acknowledgement is all that matters: do not queue old ones */
        lcm_subscription_set_queue_capacity(p->sub_status, 8);
    }
    p->acked_next = -1;
    p->last_send_s = p->last_handle_s = mono_s();
    return 0;
}

/* Keep the encoding of the next seq and send it (unless the test knob drops it). */
static int keep_and_send(vfp_publisher *p, int kind, int len)
{
    int64_t seq = p->next_seq++;
    uint32_t at = (uint32_t)((uint64_t)seq % p->o.history);
    p->len[at] = (uint16_t)len;
    p->kind[at] = (uint8_t)kind;
    p->c.published++;
    /* answer requests as we go: every 64 messages, or 10 ms, whichever comes first (a syscall
     * per message would cost more than the message at full rate; a slow stream must not leave
     * requests waiting for 64 messages) */
    if (++p->since_handle >= 64 || mono_s() - p->last_handle_s >= 0.01) {
        p->since_handle = 0;
        if (vfp_poll(p, 0) != 0) return -1;
    }
    if (p->o.drop_fraction > 0.0 &&
        (double)(splitmix(&p->rng) >> 11) * (1.0 / 9007199254740992.0) < p->o.drop_fraction) {
        p->c.dropped_on_purpose++;
        return 0;
    }
    return send_slot(p, seq);
}

/* Encode the next seq's message into its history slot with encode(slot, cap, source, seq, msg);
 * then keep and send it.  One path for both kinds. */
typedef int (*encode_fn)(unsigned char *slot, int cap, int64_t source, int64_t seq, const void *m);

static int publish_kind(vfp_publisher *p, int kind, encode_fn encode, const void *m)
{
    uint32_t at = (uint32_t)((uint64_t)p->next_seq % p->o.history);
    int len = encode(p->slot + (size_t)at * VFP_SLOT_BYTES, VFP_SLOT_BYTES, p->o.source,
                     p->next_seq, m);
    if (len < 0) return -1;
    return keep_and_send(p, kind, len);
}

static int encode_edge(unsigned char *slot, int cap, int64_t source, int64_t seq, const void *m)
{
    vfslam_sequenced_edge_t q;
    q.source = source;
    q.seq = seq;
    q.edge = *(const vfslam_edge_t *)m;
    return vfslam_sequenced_edge_t_encode(slot, 0, cap, &q);
}

static int encode_gps(unsigned char *slot, int cap, int64_t source, int64_t seq, const void *m)
{
    vfslam_sequenced_gps_t q;
    q.source = source;
    q.seq = seq;
    q.gps = *(const vfslam_gps_t *)m;
    return vfslam_sequenced_gps_t_encode(slot, 0, cap, &q);
}

int vfp_publish_edge(vfp_publisher *p, const vfslam_edge_t *e)
{
    return publish_kind(p, 0, encode_edge, e);
}

int vfp_publish_gps(vfp_publisher *p, const vfslam_gps_t *g)
{
    return publish_kind(p, 1, encode_gps, g);
}

int vfp_poll(vfp_publisher *p, int timeout_ms)
{
    double until = mono_s() + (double)timeout_ms * 1e-3;
    p->last_handle_s = mono_s();
    do {
        double left = until - mono_s();
        int ms = left > 0.0 ? (int)(left * 1e3) : 0, rc;
        if (p->o.heartbeat_s > 0.0 && ms > (int)(p->o.heartbeat_s * 1e3))
            ms = (int)(p->o.heartbeat_s * 1e3);
        if ((rc = lcm_handle_timeout(p->lcm, ms)) < 0) return -1;
        while (rc > 0) /* every request already waiting, not one a call */
            if ((rc = lcm_handle_timeout(p->lcm, 0)) < 0) return -1;
        if (p->o.heartbeat_s > 0.0 && p->next_seq > p->o.first_seq &&
            mono_s() - p->last_send_s >= p->o.heartbeat_s) {
            p->c.heartbeats++;
            if (send_slot(p, p->next_seq - 1) != 0) return -1;
        }
    } while (mono_s() < until);
    return 0;
}

int vfp_all_acked(const vfp_publisher *p)
{
    return p->acked_next >= p->next_seq;
}

int vfp_linger(vfp_publisher *p, double seconds)
{
    double until = mono_s() + (seconds > 0.0 ? seconds : 0.0);
    do {
        if (vfp_poll(p, 50) != 0) return -1;
        if (vfp_all_acked(p)) return 1;
    } while (mono_s() < until);
    return 0;
}

void vfp_free(vfp_publisher *p)
{
    if (p->sub != NULL) lcm_unsubscribe(p->lcm, p->sub);
    if (p->sub_status != NULL) lcm_unsubscribe(p->lcm, p->sub_status);
    free(p->slot);
    free(p->len);
    free(p->kind);
    if (p->has_key) memset(&p->signer, 0, sizeof p->signer);
    memset(p, 0, sizeof *p);
}
