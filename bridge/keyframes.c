/*
 * The keyframe rule.  LCM carries edges, not keyframes, so the bridge makes them:
 *
 *   1. the first edge into an empty graph creates from_id (the gauge: the map origin) and to_id;
 *   2. an edge whose from_id is known and whose to_id is new creates to_id;
 *   3. an edge between two known nodes is added as it is;
 *   4. any other edge (from_id unknown) is held in a bounded FIFO pending queue; whenever a
 *      keyframe is created the queue is retried, oldest first, until no held edge applies.  With
 *      the queue full the edge is refused (status PENDING_FULL).
 * A GPS fix on an unknown node is held the same way, in a queue of its own.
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
#include <stdlib.h>
#include <string.h>

static vfslam_limits probe_limits(void)
{
    vfslam_limits lim;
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
    return b->probe_arena && b->pend_edge && b->pend_gps ? 0 : -1;
}

void vfb_keyframes_free(vfb_bridge *b)
{
    free(b->probe_arena);
    free(b->pend_edge);
    free(b->pend_gps);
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
    return rc;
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

void vfb_keyframes_edge(vfb_bridge *b, const vfslam_edge_t *m)
{
    vfslam_edge e;
    char msg[160];
    int rc;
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
    if (b->n_pend_edge >= b->opt.max_pending) {
        char t[96];
        snprintf(t, sizeof t, "node %lld unknown and the pending queue is full (%lu held)",
                 (long long)e.from_id, (unsigned long)b->n_pend_edge);
        refuse_edge(b, &e, VFSLAM_STATUS_T_PENDING_FULL, 0, "", t);
        return;
    }
    b->pend_edge[b->n_pend_edge].edge = e;
    b->pend_edge[b->n_pend_edge].utime = m->utime;
    b->n_pend_edge++;
}

void vfb_keyframes_gps(vfb_bridge *b, const vfslam_gps_t *m)
{
    vfb_pending_gps g;
    char msg[160];
    int rc;
    g.utime = m->utime;
    g.node_id = m->node_id;
    g.latitude_deg = m->latitude_deg;
    g.longitude_deg = m->longitude_deg;
    g.std_m = m->std_m;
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
    if (b->n_pend_gps >= b->opt.max_pending) {
        b->c.gps_rejected++;
        refused(b, VFSLAM_STATUS_T_PENDING_FULL, 0,
                "gps on %lld: node unknown and the pending queue is full (%lu held)",
                (long long)g.node_id, (unsigned long)b->n_pend_gps);
        return;
    }
    b->pend_gps[b->n_pend_gps++] = g;
}
