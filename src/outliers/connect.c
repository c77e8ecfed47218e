/*
 * §6 guarantee: rejections never disconnect the graph.  A bridge lies on no cycle, so the cycle
 * test cannot collect evidence against it; this pass covers the general case (edges that only
 * together hold two parts of the graph together) with a union-find over the accepted edges.
 */
#include "outliers/cycle_internal.h"

static uint32_t find_root(uint32_t *parent, uint32_t x)
{
    while (parent[x] != x) {
        parent[x] = parent[parent[x]]; /* path halving */
        x = parent[x];
    }
    return x;
}

uint32_t vfs_keep_connected(const vfs_stage *S, uint8_t *active, vfs_check *checks,
                            const uint32_t *order, uint32_t count)
{
    uint32_t n = S->graph->node_count, m = S->graph->edge_count, k, components = n, restored = 0;
    size_t mark = S->scratch->used;
    uint32_t *parent;
    if (count == 0 || n < 2) return 0;
    parent = vfs_scratch_alloc(S->scratch, sizeof(uint32_t) * n);
    if (!parent) {
        /* no room to check: restore everything rather than risk a disconnected solve */
        for (k = 0; k < count; ++k) {
            active[order[k]] = 1;
            checks[order[k]].verdict = VFSLAM_VERDICT_ACCEPTED;
            checks[order[k]].components |= VFS_CHECK_KEPT;
        }
        return count;
    }
    for (k = 0; k < n; ++k) parent[k] = k;
    for (k = 0; k < m; ++k)
        if (active[k]) {
            const vfs_edge_rec *E = &S->graph->edges[k];
            uint32_t a = find_root(parent, E->from), b = find_root(parent, E->to);
            if (a != b) {
                parent[a] = b;
                --components;
            }
        }
    for (k = 0; k < count && components > 1; ++k) {
        uint32_t e = order[k];
        uint32_t a = find_root(parent, S->graph->edges[e].from), b = find_root(parent, S->graph->edges[e].to);
        if (a == b || active[e]) continue;
        parent[a] = b;
        --components;
        active[e] = 1;
        checks[e].verdict = VFSLAM_VERDICT_ACCEPTED;
        checks[e].components |= VFS_CHECK_KEPT;
        ++restored;
    }
    S->scratch->used = mark;
    return restored;
}

void vfs_sort_by_key(uint32_t *idx, uint32_t n, const double *key)
{
    uint32_t start, end, root, child;
    if (n < 2) return;
    /* heap sort: max-heap on key, then move the maximum to the end */
    for (start = n / 2; start-- > 0;) {
        for (root = start; (child = 2 * root + 1) < n; root = child) {
            if (child + 1 < n && key[idx[child + 1]] > key[idx[child]]) ++child;
            if (!(key[idx[child]] > key[idx[root]])) break;
            { uint32_t t = idx[root]; idx[root] = idx[child]; idx[child] = t; }
        }
    }
    for (end = n - 1; end > 0; --end) {
        { uint32_t t = idx[0]; idx[0] = idx[end]; idx[end] = t; }
        for (root = 0; (child = 2 * root + 1) < end; root = child) {
            if (child + 1 < end && key[idx[child + 1]] > key[idx[child]]) ++child;
            if (!(key[idx[child]] > key[idx[root]])) break;
            { uint32_t t = idx[root]; idx[root] = idx[child]; idx[child] = t; }
        }
    }
}
