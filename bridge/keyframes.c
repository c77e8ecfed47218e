/*
 * The keyframe rule.  LCM carries edges, not keyframes, so the bridge makes them:
 *
 *   1. the first edge into an empty graph creates from_id (the gauge: the map origin) and to_id;
 *   2. an edge whose from_id is known and whose to_id is new creates to_id;
 *   3. an edge between two known nodes is added as it is;
 *   4. any other edge (from_id unknown) is held in a bounded FIFO pending queue; whenever a
 *      keyframe is created the queue is retried, oldest first, until no held edge applies.
 * A GPS fix on an unknown node is held the same way, in a queue of its own.
 *
 * The queues cannot be jammed (issue #19): each source (a sequenced publisher; plain inputs
 * share one) may hold at most pending_per_source entries, its oldest evicted beyond that; a full
 * queue evicts the oldest entry of the source holding most; and every input's receive time
 * expires what was held longer than pending_horizon_s before it.  Evictions and expiries are
 * counted and reported (PENDING_EVICTED, PENDING_EXPIRED).  All three depend only on the logged
 * inputs (their order and receive times), so a replay evicts and expires the same entries.
 *
 * The library refuses an edge without changing anything, but under rules 1 and 2 the keyframe is
 * made before the edge: an edge refused then (information not positive definite, a self loop)
 * would leave a node that no edge reaches, and the graph could never be solved again.  So such
 * an edge, and every edge before it is held, is first tried on a two-node probe handle with the
 * same config: the library's own checks, no copy of them here.  Capacity is checked before
 * anything is created.
 *
 * The rule counts what it accepts and refuses and hands each refusal, with its status code,
 * library error and text, to b->on_refusal: bridge.c set it and publishes a status_t, so this
 * file calls nothing above it (bridge.h "Data flow").
 */
#include "bridge.h"

#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static vfslam_limits probe_limits(void)
{
    vfslam_limits lim = {0, 0, 0, 0, 0};
    lim.max_nodes = 2;
    lim.max_edges = 1;
    lim.max_gps_fixes = 1;
    return lim;
}

int vfb_keyframes_init(vfb_bridge *b)
{
    vfslam_limits probe = probe_limits();
    size_t n = b->opt.max_pending ? b->opt.max_pending : 1;
    b->probe_bytes = vfslam_required_bytes(&probe);
    b->probe_arena = b->probe_bytes ? malloc(b->probe_bytes) : NULL;
    b->pend_edge = malloc(n * sizeof *b->pend_edge);
    b->pend_gps = malloc(n * sizeof *b->pend_gps);
    b->n_pend_edge = b->n_pend_gps = 0;
    b->holder_cap = b->opt.max_sources + 1;
    b->holder_id = malloc(b->holder_cap * sizeof *b->holder_id);
    b->holder_n = malloc(b->holder_cap * sizeof *b->holder_n);
    return b->probe_arena && b->pend_edge && b->pend_gps && b->holder_id && b->holder_n ? 0 : -1;
}

void vfb_keyframes_free(vfb_bridge *b)
{
    free(b->probe_arena);
    free(b->pend_edge);
    free(b->pend_gps);
    free(b->holder_id);
    free(b->holder_n);
    b->holder_id = NULL;
    b->holder_n = NULL;
    b->probe_arena = NULL;
    b->pend_edge = NULL;
    b->pend_gps = NULL;
}

static int known(const vfb_bridge *b, int64_t id)
{
    uint32_t index;
    return vfslam_node_index(b->slam, id, &index) == VFSLAM_OK;
}

/* One refusal to bridge.c's sink.  The text is cut at 255 bytes, where publish.c's status
 * message cuts it, so what is published does not change. */
static void refused(vfb_bridge *b, int32_t code, int library_error, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
static void refused(vfb_bridge *b, int32_t code, int library_error, const char *fmt, ...)
{
    char text[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    if (b->on_refusal) b->on_refusal(b, code, library_error, text);
}

/* A fresh probe handle with the graph's config.  When vfslam_init refuses, *p is not written and
 * there is no handle to ask why: the message is the code's own. */
static int probe_open(vfb_bridge *b, vfslam_t **p, char *msg, size_t len)
{
    vfslam_limits lim = probe_limits();
    vfslam_config cfg;
    int rc;
    vfslam_get_config(b->slam, &cfg);
    rc = vfslam_init(b->probe_arena, b->probe_bytes, &lim, &cfg, p);
    if (rc != VFSLAM_OK) snprintf(msg, len, "probe handle: %s", vfslam_strerror(rc));
    return rc;
}

static void probe_message(const vfslam_t *p, int rc, char *msg, size_t len)
{
    snprintf(msg, len, "%s", vfslam_last_error(p)[0] ? vfslam_last_error(p) : vfslam_strerror(rc));
}

/* The library's verdict on an edge between two fresh keyframes; message in msg. */
static int probe_edge(vfb_bridge *b, const vfslam_edge *e, char *msg, size_t len)
{
    vfslam_t *p;
    int rc = probe_open(b, &p, msg, len);
    if (rc != VFSLAM_OK) return rc;
    rc = vfslam_add_keyframe(p, e->from_id, 0.0);
    if (rc == VFSLAM_OK && e->to_id != e->from_id) rc = vfslam_add_keyframe(p, e->to_id, 0.0);
    if (rc == VFSLAM_OK) rc = vfslam_add_edge(p, e);
    if (rc != VFSLAM_OK) probe_message(p, rc, msg, len);
    (void)vfslam_deinit(p);
    return rc;
}

static int probe_gps(vfb_bridge *b, const vfb_pending_gps *g, char *msg, size_t len)
{
    vfslam_t *p;
    int rc = probe_open(b, &p, msg, len);
    if (rc != VFSLAM_OK) return rc;
    rc = vfslam_add_keyframe(p, g->node_id, 0.0);
    if (rc == VFSLAM_OK) rc = vfslam_add_gps(p, g->node_id, g->latitude_deg, g->longitude_deg, g->std_m);
    if (rc != VFSLAM_OK) probe_message(p, rc, msg, len);
    (void)vfslam_deinit(p);
    return rc;
}

static uint32_t share(const vfb_bridge *b)
{
    uint32_t n = b->opt.pending_per_source ? b->opt.pending_per_source : b->opt.max_pending / 4;
    return n ? n : 1;
}

/* Which held entry to evict so that one more of `holder` fits, or -1 when it fits as it is:
 * the holder's own oldest when it is at its share; with the whole queue full, the oldest entry of
 * the holder that holds most (itself on a tie).  The queue's holders are read through base,
 * stride and offset, so one function serves both queues.  O(n x holders), holders <= max_sources
 * + 1, and only when a queue is at a limit. */
static int choose_victim(vfb_bridge *b, const void *base, size_t stride, size_t offset, uint32_t n,
                         int64_t holder)
{
    const unsigned char *p = base;
    uint32_t k, h, distinct = 0, own = 0, most = 0;
    int64_t victim_holder = holder;
#define HOLDER(k_) (*(const int64_t *)(const void *)(p + (size_t)(k_) * stride + offset))
    if (n < share(b) && n < b->opt.max_pending) return -1; /* the common case, in O(1) */
    for (k = 0; k < n; ++k) own += HOLDER(k) == holder;
    if (own < share(b)) {
        if (n < b->opt.max_pending) return -1;
        /* full: count per holder (the table has room for every source and the legacy bucket) */
        for (k = 0; k < n; ++k) {
            for (h = 0; h < distinct && b->holder_id[h] != HOLDER(k); ++h) {}
            if (h == distinct) {
                if (distinct == b->holder_cap) continue;
                b->holder_id[distinct] = HOLDER(k);
                b->holder_n[distinct++] = 0;
            }
            b->holder_n[h]++;
        }
        for (h = 0; h < distinct; ++h)
            if (b->holder_n[h] > most) {
                most = b->holder_n[h];
                victim_holder = b->holder_id[h];
            }
        if (most <= own) victim_holder = holder;
    }
    for (k = 0; k < n; ++k)
        if (HOLDER(k) == victim_holder) return (int)k;
#undef HOLDER
    return -1; /* the holder holds nothing and the queue is empty: max_pending is 0 */
}

static void refuse_edge(vfb_bridge *b, const vfslam_edge *e, int32_t code, int rc, const char *why,
                        const char *detail)
{
    b->c.edges_rejected++;
    refused(b, code, rc, "edge %lld->%lld%s: %s", (long long)e->from_id, (long long)e->to_id, why,
            detail);
}

/* Rules 1-3 for an edge whose from_id is known (or the first edge).  1 when it made a keyframe. */
static int apply_edge(vfb_bridge *b, const vfslam_edge *e, int64_t utime, const char *tag)
{
    char msg[160];
    double t = (double)utime * 1e-6;
    uint32_t nodes = vfslam_node_count(b->slam);
    int first = nodes == 0;
    int make_to = first || !known(b, e->to_id);
    uint32_t need = first ? (e->to_id == e->from_id ? 1u : 2u) : (make_to ? 1u : 0u);
    int rc;

    if (make_to) {
        if (nodes + need > b->opt.limits.max_nodes) {
            refuse_edge(b, e, VFSLAM_STATUS_T_REFUSED, VFSLAM_ERR_CAPACITY, tag,
                        "keyframe capacity (--max-nodes) reached");
            return 0;
        }
        if (vfslam_edge_count(b->slam) >= b->opt.limits.max_edges) {
            refuse_edge(b, e, VFSLAM_STATUS_T_REFUSED, VFSLAM_ERR_CAPACITY, tag,
                        "edge capacity (--max-edges) reached");
            return 0;
        }
        rc = probe_edge(b, e, msg, sizeof msg);
        if (rc != VFSLAM_OK) {
            refuse_edge(b, e, VFSLAM_STATUS_T_REFUSED, rc, tag, msg);
            return 0;
        }
        if (first && (rc = vfslam_add_keyframe(b->slam, e->from_id, t)) != VFSLAM_OK) {
            refuse_edge(b, e, VFSLAM_STATUS_T_REFUSED, rc, tag, vfslam_last_error(b->slam));
            return 0;
        }
        if ((rc = vfslam_add_keyframe(b->slam, e->to_id, t)) != VFSLAM_OK) {
            /* cannot happen after the checks above; say so rather than hide it */
            refuse_edge(b, e, VFSLAM_STATUS_T_REFUSED, rc, tag, vfslam_last_error(b->slam));
            return first;
        }
    }
    rc = vfslam_add_edge(b->slam, e);
    if (rc != VFSLAM_OK) {
        refuse_edge(b, e, VFSLAM_STATUS_T_REFUSED, rc, tag, vfslam_last_error(b->slam));
        return make_to;
    }
    b->c.edges_accepted++;
    return make_to;
}

static void apply_gps(vfb_bridge *b, const vfb_pending_gps *g, const char *tag)
{
    int rc = vfslam_add_gps(b->slam, g->node_id, g->latitude_deg, g->longitude_deg, g->std_m);
    if (rc != VFSLAM_OK) {
        b->c.gps_rejected++;
        refused(b, VFSLAM_STATUS_T_REFUSED, rc, "gps on %lld%s: %s", (long long)g->node_id, tag,
                vfslam_last_error(b->slam));
        return;
    }
    b->c.gps_accepted++;
}

/* Retry the held edges, oldest first, until a pass makes no keyframe; then the held fixes. */
static void drain(vfb_bridge *b)
{
    int progress = 1;
    uint32_t k, w;
    while (progress) {
        progress = 0;
        for (k = 0, w = 0; k < b->n_pend_edge; ++k) {
            vfb_pending_edge *p = &b->pend_edge[k];
            if (known(b, p->edge.from_id)) {
                vfb_pending_edge e = *p;
                if (apply_edge(b, &e.edge, e.utime, " (held)"))
                    progress = 1;
            } else {
                b->pend_edge[w++] = *p;
            }
        }
        b->n_pend_edge = w;
    }
    for (k = 0, w = 0; k < b->n_pend_gps; ++k) {
        vfb_pending_gps g = b->pend_gps[k];
        if (known(b, g.node_id))
            apply_gps(b, &g, " (held)");
        else
            b->pend_gps[w++] = g;
    }
    b->n_pend_gps = w;
}

static void describe_holder(char *out, size_t len, int64_t holder)
{
    if (holder == VFB_LEGACY_HOLDER)
        snprintf(out, len, "unsequenced input");
    else
        snprintf(out, len, "source %lld", (long long)holder);
}

/* The bookkeeping of one held input dropped from a queue: counted by why; an evicted sequenced
 * one handed back to delivery to be asked for again.  Returns the tail of its report. */
static const char *count_drop(vfb_bridge *b, int32_t code, int64_t holder, int64_t seq,
                              int64_t recv_utime)
{
    if (code == VFSLAM_STATUS_T_PENDING_EXPIRED) {
        b->c.pending_expired++;
        return "";
    }
    b->c.pending_evicted++;
    if (holder == VFB_LEGACY_HOLDER) return "";
    vfb_delivery_untake(&b->delivery, holder, seq, recv_utime);
    return " (to be asked for again)";
}

static void evict_edge(vfb_bridge *b, uint32_t k, int32_t code, const char *why)
{
    vfb_pending_edge e = b->pend_edge[k];
    char who[48];
    describe_holder(who, sizeof who, e.holder);
    memmove(&b->pend_edge[k], &b->pend_edge[k + 1], (b->n_pend_edge - k - 1) * sizeof e);
    b->n_pend_edge--;
    refused(b, code, 0, "held edge %lld->%lld of %s dropped: %s%s", (long long)e.edge.from_id,
            (long long)e.edge.to_id, who, why, count_drop(b, code, e.holder, e.seq, e.recv_utime));
}

static void evict_gps(vfb_bridge *b, uint32_t k, int32_t code, const char *why)
{
    vfb_pending_gps g = b->pend_gps[k];
    char who[48];
    describe_holder(who, sizeof who, g.holder);
    memmove(&b->pend_gps[k], &b->pend_gps[k + 1], (b->n_pend_gps - k - 1) * sizeof g);
    b->n_pend_gps--;
    refused(b, code, 0, "held gps on %lld of %s dropped: %s%s", (long long)g.node_id, who, why,
            count_drop(b, code, g.holder, g.seq, g.recv_utime));
}

/* The horizon: entries are in arrival order, so the expired ones are at the front. */
static void expire(vfb_bridge *b, int64_t recv_utime)
{
    int64_t horizon_us = (int64_t)(b->opt.pending_horizon_s * 1e6);
    if (b->opt.pending_horizon_s <= 0.0) return;
    while (b->n_pend_edge > 0 && recv_utime - b->pend_edge[0].recv_utime > horizon_us)
        evict_edge(b, 0, VFSLAM_STATUS_T_PENDING_EXPIRED, "its node did not come within the horizon");
    while (b->n_pend_gps > 0 && recv_utime - b->pend_gps[0].recv_utime > horizon_us)
        evict_gps(b, 0, VFSLAM_STATUS_T_PENDING_EXPIRED, "its node did not come within the horizon");
}

void vfb_keyframes_edge(vfb_bridge *b, const vfslam_edge_t *m, const vfb_envelope *env,
                        int64_t recv_utime)
{
    vfslam_edge e;
    char msg[160];
    int rc, victim;
    int64_t holder = env->sequenced ? env->source : VFB_LEGACY_HOLDER;
    expire(b, recv_utime);
    vfb_edge_from_msg(m, &e);
    if (vfslam_node_count(b->slam) == 0 || known(b, e.from_id)) {
        if (apply_edge(b, &e, m->utime, ""))
            drain(b);
        return;
    }
    /* rule 4: hold it, if the library would take it at all */
    rc = probe_edge(b, &e, msg, sizeof msg);
    if (rc != VFSLAM_OK) {
        refuse_edge(b, &e, VFSLAM_STATUS_T_REFUSED, rc, "", msg);
        return;
    }
    if (b->opt.max_pending == 0) {
        refuse_edge(b, &e, VFSLAM_STATUS_T_PENDING_FULL, 0, "",
                    "node unknown and no pending queue (--max-pending 0)");
        return;
    }
    victim = choose_victim(b, b->pend_edge, sizeof *b->pend_edge, offsetof(vfb_pending_edge, holder),
                           b->n_pend_edge, holder);
    if (victim >= 0)
        evict_edge(b, (uint32_t)victim, VFSLAM_STATUS_T_PENDING_EVICTED,
                   "its source's share of the pending queue is full (oldest evicted first)");
    b->pend_edge[b->n_pend_edge].edge = e;
    b->pend_edge[b->n_pend_edge].utime = m->utime;
    b->pend_edge[b->n_pend_edge].holder = holder;
    b->pend_edge[b->n_pend_edge].seq = env->seq;
    b->pend_edge[b->n_pend_edge].recv_utime = recv_utime;
    b->n_pend_edge++;
}

void vfb_keyframes_gps(vfb_bridge *b, const vfslam_gps_t *m, const vfb_envelope *env,
                       int64_t recv_utime)
{
    vfb_pending_gps g;
    char msg[160];
    int rc, victim;
    int64_t holder = env->sequenced ? env->source : VFB_LEGACY_HOLDER;
    expire(b, recv_utime);
    g.utime = m->utime;
    g.node_id = m->node_id;
    g.latitude_deg = m->latitude_deg;
    g.longitude_deg = m->longitude_deg;
    g.std_m = m->std_m;
    g.holder = holder;
    g.seq = env->seq;
    g.recv_utime = recv_utime;
    if (known(b, g.node_id)) {
        apply_gps(b, &g, "");
        return;
    }
    rc = probe_gps(b, &g, msg, sizeof msg);
    if (rc != VFSLAM_OK) {
        b->c.gps_rejected++;
        refused(b, VFSLAM_STATUS_T_REFUSED, rc, "gps on %lld: %s", (long long)g.node_id, msg);
        return;
    }
    if (b->opt.max_pending == 0) {
        b->c.gps_rejected++;
        refused(b, VFSLAM_STATUS_T_PENDING_FULL, 0,
                "gps on %lld: node unknown and no pending queue (--max-pending 0)",
                (long long)g.node_id);
        return;
    }
    victim = choose_victim(b, b->pend_gps, sizeof *b->pend_gps, offsetof(vfb_pending_gps, holder),
                           b->n_pend_gps, holder);
    if (victim >= 0)
        evict_gps(b, (uint32_t)victim, VFSLAM_STATUS_T_PENDING_EVICTED,
                  "its source's share of the pending queue is full (oldest evicted first)");
    b->pend_gps[b->n_pend_gps++] = g;
}
