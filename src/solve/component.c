/*
 * The part of the graph a solve covers (component.h): the keyframes that edges connect to the
 * gauge node.  A keyframe no edge reaches (its only edge refused at ingestion, or not yet sent)
 * must not stop the stream, so the solve runs on this component and the rest keep no pose.
 */
#include <string.h>

#include "solve/component.h"
#include "core/heap.h"

uint32_t vfs_reach_from_gauge(const vfs_stage *S, uint8_t *seen)
{
    const vfs_graph *G = S->graph;
    uint32_t n = G->node_count, m = G->edge_count, k, head = 0, tail = 0, reached = 1;
    size_t mark = S->scratch->used;
    uint32_t *start = vfs_scratch_alloc(S->scratch, sizeof(uint32_t) * (n + 1));
    uint32_t *adj = vfs_scratch_alloc(S->scratch, sizeof(uint32_t) * 2 * (size_t)(m ? m : 1));
    uint32_t *queue = vfs_scratch_alloc(S->scratch, sizeof(uint32_t) * n);
    if (!start || !adj || !queue) {
        S->scratch->used = mark;
        return 0;
    }
    memset(start, 0, sizeof(uint32_t) * (n + 1));
    for (k = 0; k < m; ++k)
        if (vfs_graph_edge_used(G, k)) { start[G->edges[k].from + 1]++; start[G->edges[k].to + 1]++; }
    for (k = 0; k < n; ++k) start[k + 1] += start[k];
    memcpy(queue, start, sizeof(uint32_t) * n); /* fill cursors */
    for (k = 0; k < m; ++k)
        if (vfs_graph_edge_used(G, k)) {
            adj[queue[G->edges[k].from]++] = G->edges[k].to;
            adj[queue[G->edges[k].to]++] = G->edges[k].from;
        }
    memset(seen, 0, n);
    seen[0] = 1;
    queue[tail++] = 0;
    while (head < tail) {
        uint32_t u = queue[head++], p;
        for (p = start[u]; p < start[u + 1]; ++p)
            if (!seen[adj[p]]) { seen[adj[p]] = 1; queue[tail++] = adj[p]; ++reached; }
    }
    S->scratch->used = mark;
    return reached;
}

size_t vfs_component_bytes(uint32_t nodes, uint32_t edges, uint32_t gps)
{
    size_t b = 0;
    b = vfs_size_add(b, vfs_size_mul(nodes, sizeof(uint32_t) + sizeof(int64_t) + sizeof(vfslam_pose) + 1));
    b = vfs_size_add(b, vfs_size_mul(edges, sizeof(uint32_t) + sizeof(vfs_edge_rec)));
    b = vfs_size_add(b, vfs_size_mul(gps, sizeof(vfs_gps_rec)));
    return vfs_size_add(b, 7 * 16); /* alignment of the seven arrays */
}

/* the next 16-byte aligned piece of the block */
static void *take(unsigned char **cursor, size_t bytes)
{
    void *p = *cursor;
    *cursor += vfs_align16(bytes ? bytes : 1);
    return p;
}

int vfs_component_of_gauge(const vfs_stage *S, const vfslam_pose *pose, const uint8_t *source,
                           vfs_component *C)
{
    const vfs_graph *G = S->graph;
    uint32_t n = G->node_count, m = G->edge_count, reached, k, nr = 0, mr = 0, gr = 0;
    size_t mark = S->scratch->used;
    uint8_t *seen;
    uint32_t *new_of = NULL, *node_of, *edge_of;
    vfslam_pose *last;
    uint8_t *last_source;
    unsigned char *cursor;
    vfs_edge_rec *edges;
    vfs_gps_rec *gps;
    int64_t *ids;

    memset(C, 0, sizeof *C);
    C->graph = *G;
    C->last = pose;
    C->last_source = source;
    seen = vfs_scratch_alloc(S->scratch, n);
    if (!seen || (reached = vfs_reach_from_gauge(S, seen)) == 0) {
        S->scratch->used = mark;
        return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "connectivity: solve scratch exhausted");
    }
    if (reached == n) {
        S->scratch->used = mark;
        return VFSLAM_OK; /* the whole graph: the view as it is */
    }
    /* an edge with one end reached has both: the component's edges are those from its nodes */
    for (k = 0; k < m; ++k) mr += seen[G->edges[k].from];
    for (k = 0; k < G->gps_count; ++k) gr += seen[G->gps[k].node];
    nr = reached;
    C->unconnected = n - nr;
    C->bytes = vfs_size_add(vfs_component_bytes(nr, mr, gr), vfs_align16(sizeof(uint32_t) * (size_t)n));
    C->block = vfs_stage_alloc(S, C->bytes); /* held in the solve's heap account */
    if (!C->block) {
        S->scratch->used = mark;
        return vfs_stage_fail(S, VFSLAM_ERR_OUT_OF_MEMORY,
                              "connectivity: no memory for the gauge node's component");
    }
    cursor = C->block;
    new_of = take(&cursor, sizeof(uint32_t) * (size_t)n);
    C->node_of = node_of = take(&cursor, sizeof(uint32_t) * (size_t)nr);
    ids = take(&cursor, sizeof(int64_t) * (size_t)nr);
    C->last = last = take(&cursor, sizeof(vfslam_pose) * (size_t)nr);
    C->last_source = last_source = take(&cursor, nr);
    C->edge_of = edge_of = take(&cursor, sizeof(uint32_t) * (size_t)mr);
    edges = take(&cursor, sizeof(vfs_edge_rec) * (size_t)mr);
    gps = take(&cursor, sizeof(vfs_gps_rec) * (size_t)gr);
    for (k = 0, nr = 0; k < n; ++k) {
        new_of[k] = VFS_NO_INDEX;
        if (!seen[k]) continue;
        new_of[k] = nr;
        node_of[nr] = k;
        ids[nr] = G->node_ids[k];
        last[nr] = pose[k];
        last_source[nr] = source[k];
        ++nr;
    }
    for (k = 0, mr = 0; k < m; ++k) {
        if (!seen[G->edges[k].from]) continue;
        edge_of[mr] = k;
        edges[mr] = G->edges[k];
        edges[mr].from = new_of[G->edges[k].from];
        edges[mr].to = new_of[G->edges[k].to];
        ++mr; /* §2's equations follow the renumbered nodes (the seed derives them from the edge) */
    }
    for (k = 0, gr = 0; k < G->gps_count; ++k) {
        if (!seen[G->gps[k].node]) continue;
        gps[gr] = G->gps[k];
        gps[gr].node = new_of[G->gps[k].node];
        ++gr;
    }
    S->scratch->used = mark;
    C->graph.node_count = nr;
    C->graph.edge_count = mr;
    C->graph.gps_count = gr;
    C->graph.node_ids = ids;
    C->graph.edges = edges;
    C->graph.gps = gps;
    C->graph.active = NULL;
    return VFSLAM_OK;
}

void vfs_component_free(const vfs_stage *S, vfs_component *C)
{
    if (C->block) vfs_stage_free(S, C->block, C->bytes);
    C->block = NULL;
}
