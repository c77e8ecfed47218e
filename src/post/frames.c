/*
 * §7: each node's heading from a 2-D registration of its neighbours and virtual nodes,
 * P_i = [p_j - p_i, p_ix - p_i, p_iy - p_i] (global) against Q_i = [t_ij, 1, i] (local).
 * In the plane the SVD solution with the reflection fix, R_i = V diag(1, det(V U')) U', is the
 * rotation by arg sum_k P_k conj(Q_k) (tests/test_seed.c checks the two agree); summing that over
 * the incident edges is O(n + m) and needs no adjacency lists.
 */
#include <math.h>

#include "post/post.h"

void vfs_frame_headings(const vfs_graph *G, const double complex *p, const double complex *px,
                        const double complex *py, double complex *acc, double *theta)
{
    uint32_t n = G->node_count, k;
    for (k = 0; k < n; ++k)
        acc[k] = (px[k] - p[k]) * 1.0 + (py[k] - p[k]) * conj(I);
    for (k = 0; k < G->edge_count; ++k) {
        const vfs_edge_rec *E = &G->edges[k];
        double complex t = E->dx + I * E->dy;
        /* j seen from i is t_ij; i seen from j is the inverse transform's translation */
        double complex t_inv = -cexp(-I * E->dtheta) * t;
        if (!vfs_graph_edge_used(G, k)) continue;
        acc[E->from] += (p[E->to] - p[E->from]) * conj(t);
        acc[E->to] += (p[E->from] - p[E->to]) * conj(t_inv);
    }
    for (k = 0; k < n; ++k) theta[k] = atan2(cimag(acc[k]), creal(acc[k]));
}
