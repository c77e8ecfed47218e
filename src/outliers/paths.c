/*
 * §6 alternative paths: the odometry backbone and its prefix products, the compressed graph over
 * the endpoints of candidate edges, and the bounded bidirectional search that collects, for one
 * candidate edge a -> b, walks a ~> b that do not use it.  The design and its complexity are in
 * the comment at the top of cycle.c.
 *
 * Covariance convention (g2o): a measurement Z_ij = Z̄ exp(ε) with ε ~ N(0, Ω⁻¹) in the frame of
 * j, the end of the transform; t2v and the SE(2) logarithm agree to first order, so
 * Ad(T) = [[R, (y, -x)'], [0, 1]] moves perturbations between frames:
 *   inverse:  (T̄ exp ε)⁻¹ = T̄⁻¹ exp(-Ad(T̄) ε)
 *   compose:  T̄1 exp ε1 · T̄2 exp ε2 = T̄1 T̄2 exp(Ad(T̄2⁻¹) ε1 + ε2)
 */
#include <math.h>
#include <string.h>

#include "core/se2.h"
#include "core/splitmix.h"
#include "outliers/cycle_internal.h"

/* --- §6 estimates: transforms with covariances ------------------------------------------- */

void vfs_cov_from_info(const double I[6], vfs_cov3 *C)
{
    /* the inverse of the symmetric 3x3 [[I0 I1 I2] [I1 I3 I4] [I2 I4 I5]] by cofactors */
    double c00 = I[3] * I[5] - I[4] * I[4];
    double c01 = I[2] * I[4] - I[1] * I[5];
    double c02 = I[1] * I[4] - I[2] * I[3];
    double c11 = I[0] * I[5] - I[2] * I[2];
    double c12 = I[1] * I[2] - I[0] * I[4];
    double c22 = I[0] * I[3] - I[1] * I[1];
    double det = I[0] * c00 + I[1] * c01 + I[2] * c02;
    double inv = 1.0 / det; /* ingestion checked Ω positive definite */
    C->a[0] = c00 * inv;
    C->a[1] = c01 * inv;
    C->a[2] = c02 * inv;
    C->a[3] = c11 * inv;
    C->a[4] = c12 * inv;
    C->a[5] = c22 * inv;
}

static void cov_full(const vfs_cov3 *C, double M[9])
{
    M[0] = C->a[0]; M[1] = C->a[1]; M[2] = C->a[2];
    M[3] = C->a[1]; M[4] = C->a[3]; M[5] = C->a[4];
    M[6] = C->a[2]; M[7] = C->a[4]; M[8] = C->a[5];
}

void vfs_cov_adjoint(vfs_rt T, const vfs_cov3 *C, vfs_cov3 *out)
{
    double c = T.c, s = T.s;
    double A[9], M[9], AM[9];
    int i, j, k;
    A[0] = c;   A[1] = -s;  A[2] = T.y;
    A[3] = s;   A[4] = c;   A[5] = -T.x;
    A[6] = 0.0; A[7] = 0.0; A[8] = 1.0;
    cov_full(C, M);
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) {
            double sum = 0.0;
            for (k = 0; k < 3; ++k) sum += A[3 * i + k] * M[3 * k + j];
            AM[3 * i + j] = sum;
        }
    /* out = AM A', upper triangle */
    {
        static const int r[6] = {0, 0, 0, 1, 1, 2}, q[6] = {0, 1, 2, 1, 2, 2};
        for (k = 0; k < 6; ++k) {
            double sum = 0.0;
            for (j = 0; j < 3; ++j) sum += AM[3 * r[k] + j] * A[3 * q[k] + j];
            out->a[k] = sum;
        }
    }
}

void vfs_est_compose(const vfs_est *A, const vfs_est *B, vfs_est *out)
{
    vfs_cov3 moved;
    int k;
    vfs_cov_adjoint(vfs_rt_inverse(B->T), &A->C, &moved);
    out->T = vfs_rt_compose(A->T, B->T);
    for (k = 0; k < 6; ++k) out->C.a[k] = moved.a[k] + B->C.a[k];
}

void vfs_est_inverse(const vfs_est *A, vfs_est *out)
{
    vfs_cov3 moved;
    vfs_cov_adjoint(A->T, &A->C, &moved);
    out->T = vfs_rt_inverse(A->T);
    out->C = moved;
}

double vfs_mahalanobis(const double r[3], const vfs_cov3 *C1, const vfs_cov3 *C2)
{
    /* LDL' of the 3x3 sum; r' M^-1 r = sum z_i^2 / d_i with L z = r */
    double M[6], d0, d1, d2, l10, l20, l21, z0, z1, z2, tr;
    int k;
    for (k = 0; k < 6; ++k) M[k] = C1->a[k] + (C2 ? C2->a[k] : 0.0);
    tr = M[0] + M[3] + M[5];
    d0 = M[0];
    if (!(d0 > 1e-300 * tr) || !isfinite(tr)) return 0.0;
    l10 = M[1] / d0;
    l20 = M[2] / d0;
    d1 = M[3] - l10 * l10 * d0;
    if (!(d1 > 1e-14 * tr)) return 0.0;
    l21 = (M[4] - l20 * l10 * d0) / d1;
    d2 = M[5] - l20 * l20 * d0 - l21 * l21 * d1;
    if (!(d2 > 1e-14 * tr)) return 0.0;
    z0 = r[0];
    z1 = r[1] - l10 * z0;
    z2 = r[2] - l20 * z0 - l21 * z1;
    return z0 * z0 / d0 + z1 * z1 / d1 + z2 * z2 / d2;
}

static void cov_zero(vfs_cov3 *C)
{
    memset(C, 0, sizeof *C);
}

/* --- the backbone and the compressed graph ------------------------------------------------- */

int vfs_is_backbone(const vfs_paths *G, uint32_t k)
{
    const vfs_edge_rec *E = &G->stage->graph->edges[k];
    uint32_t lo = E->from < E->to ? E->from : E->to, hi = E->from < E->to ? E->to : E->from;
    return hi == lo + 1 && G->bb[lo] == k;
}

/* §6 prior outlier probability of a transform from its variance (config thresholds) */
static double prior_p(const vfs_stage *S, const vfs_edge_rec *E)
{
    if (E->sigma2_scalar < S->config->outlier_sigma2_low) return 0.1;
    if (E->sigma2_scalar > S->config->outlier_sigma2_high) return 0.3;
    return 0.2;
}

#define ALLOC(ptr, count)                                                                  \
    do {                                                                                   \
        (ptr) = vfs_scratch_alloc(S->scratch, sizeof *(ptr) * ((size_t)(count) + 1));  \
        if (!(ptr)) return VFSLAM_ERR_SCRATCH;                                            \
    } while (0)

int vfs_paths_build(vfs_paths *G, const vfs_stage *S)
{
    uint32_t n = S->graph->node_count, m = S->graph->edge_count, k, K, nk = 0;
    uint32_t *fill;
    size_t adj_total;

    memset(G, 0, sizeof *G);
    G->stage = S;
    G->n = n;
    G->m = m;
    K = S->config->outlier_max_paths;
    G->max_hops = S->config->outlier_max_path_edges;
    G->settle_cap = 64u * K;
    G->relax_cap = 8u * G->settle_cap;
    G->walk_cap = K > 63 ? 63 : K; /* the fence sorts at most 64 estimates (cycle.c) */

    ALLOC(G->bb, n);
    ALLOC(G->run, n);
    ALLOC(G->P, n);
    ALLOC(G->S, n);
    ALLOC(G->W, n);
    ALLOC(G->w, m);
    ALLOC(G->p, m);
    ALLOC(G->excluded, m);
    ALLOC(G->Z, m);
    ALLOC(G->key_of, n);

    /* the backbone: the first non-loop-closure edge joining k and k+1, either direction */
    for (k = 0; k < n; ++k) G->bb[k] = VFS_NO_INDEX;
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        uint32_t lo = E->from < E->to ? E->from : E->to, hi = E->from < E->to ? E->to : E->from;
        G->p[k] = prior_p(S, E);
        G->w[k] = -log1p(-G->p[k]);
        G->excluded[k] = 0;
        {
            vfslam_pose z;
            z.x = E->dx; z.y = E->dy; z.theta = E->dtheta;
            G->Z[k].T = vfs_rt_of(z);
            vfs_cov_from_info(E->info, &G->Z[k].C);
        }
        if (hi == lo + 1 && E->sensor != VFSLAM_SENSOR_LOOP_CLOSURE && G->bb[lo] == VFS_NO_INDEX)
            G->bb[lo] = k;
    }

    /* prefix products along each run of the backbone: P[k] is node k's pose in the frame of the
     * run's first node, S[k] the summed world-frame covariance of the steps before k, W[k] their
     * prior weight; a segment between two nodes of a run is then O(1) (step_est) */
    for (k = 0; k < n; ++k) {
        if (k > 0 && G->bb[k - 1] != VFS_NO_INDEX) {
            const vfs_edge_rec *E = &S->graph->edges[G->bb[k - 1]];
            const vfs_est *z = &G->Z[G->bb[k - 1]];
            vfs_cov3 world;
            int j;
            G->run[k] = G->run[k - 1];
            G->P[k] = vfs_rt_compose(G->P[k - 1], E->from == k - 1 ? z->T : vfs_rt_inverse(z->T));
            /* the noise lives in the frame of the measurement's end node */
            vfs_cov_adjoint(G->P[E->to], &z->C, &world);
            for (j = 0; j < 6; ++j) G->S[k].a[j] = G->S[k - 1].a[j] + world.a[j];
            G->W[k] = G->W[k - 1] + G->w[G->bb[k - 1]];
        } else {
            G->run[k] = k;
            G->P[k] = vfs_rt_identity();
            cov_zero(&G->S[k]);
            G->W[k] = 0.0;
        }
    }

    /* key nodes: endpoints of candidate (non-backbone) edges, numbered in node order */
    for (k = 0; k < n; ++k) G->key_of[k] = VFS_NO_INDEX;
    for (k = 0; k < m; ++k)
        if (!vfs_is_backbone(G, k)) {
            G->key_of[S->graph->edges[k].from] = 0;
            G->key_of[S->graph->edges[k].to] = 0;
        }
    for (k = 0; k < n; ++k)
        if (G->key_of[k] != VFS_NO_INDEX) G->key_of[k] = nk++;
    G->nk = nk;
    for (k = 0; k < m; ++k) G->candidates += !vfs_is_backbone(G, k);
    /* distinct walks differ in their candidate edges: a tiny graph has few */
    if (G->walk_cap > G->candidates + 1) G->walk_cap = G->candidates + 1;
    ALLOC(G->key_node, nk);
    ALLOC(G->adj_start, nk + 1);
    for (k = 0; k < n; ++k)
        if (G->key_of[k] != VFS_NO_INDEX) G->key_node[G->key_of[k]] = k;

    /* adjacency (CSR): candidate edges, and one chain segment between consecutive keys of a run */
    memset(G->adj_start, 0, sizeof(uint32_t) * (nk + 1));
    for (k = 0; k < m; ++k)
        if (!vfs_is_backbone(G, k)) {
            G->adj_start[G->key_of[S->graph->edges[k].from] + 1]++;
            G->adj_start[G->key_of[S->graph->edges[k].to] + 1]++;
        }
    for (k = 0; k + 1 < nk; ++k)
        if (G->run[G->key_node[k]] == G->run[G->key_node[k + 1]]) {
            G->adj_start[k + 1]++;
            G->adj_start[k + 2]++;
        }
    for (k = 0; k < nk; ++k) G->adj_start[k + 1] += G->adj_start[k];
    adj_total = G->adj_start[nk];
    ALLOC(G->adj, adj_total);
    ALLOC(fill, nk);
    memcpy(fill, G->adj_start, sizeof(uint32_t) * nk);
    for (k = 0; k + 1 < nk; ++k)
        if (G->run[G->key_node[k]] == G->run[G->key_node[k + 1]]) {
            G->adj[fill[k]].key = k + 1;
            G->adj[fill[k]++].edge = VFS_CHAIN_EDGE;
            G->adj[fill[k + 1]].key = k;
            G->adj[fill[k + 1]++].edge = VFS_CHAIN_EDGE;
        }
    for (k = 0; k < m; ++k)
        if (!vfs_is_backbone(G, k)) {
            uint32_t a = G->key_of[S->graph->edges[k].from], b = G->key_of[S->graph->edges[k].to];
            G->adj[fill[a]].key = b;
            G->adj[fill[a]++].edge = k;
            G->adj[fill[b]].key = a;
            G->adj[fill[b]++].edge = k;
        }

    /* the searches: a search settles each key at most once and pushes at most once per adjacency
     * entry it scans, so small graphs need small arrays */
    if (G->settle_cap > nk) G->settle_cap = nk;
    G->heap_cap = (uint32_t)(adj_total < G->relax_cap ? adj_total : G->relax_cap) + 2;
    {
        /* a walk keeps at most 128 candidate edges (longer ones are dropped) */
        uint32_t per_walk = G->max_hops < 128u ? G->max_hops : 128u;
        if (per_walk > m) per_walk = m;
        G->pool_cap = G->walk_cap * per_walk + 128u;
    }
    ALLOC(G->pool, G->pool_cap);
    ALLOC(G->reach, 2 * (size_t)nk);
    ALLOC(G->est[0], nk);
    ALLOC(G->est[1], nk);
    ALLOC(G->heap[0], G->heap_cap);
    ALLOC(G->heap[1], G->heap_cap);
    ALLOC(G->walks, G->walk_cap);
    ALLOC(G->climb, (size_t)G->settle_cap + 2); /* a search tree is never deeper */
    for (k = 0; k < 2 * nk; ++k) G->reach[k].stamp = 0;
    G->stamp = 0;
    return VFSLAM_OK;
}

/* --- one step of a path: key x to key y along `edge` ------------------------------------ */

static void step_cost(const vfs_paths *G, uint32_t x, uint32_t y, uint32_t edge, double *w,
                      uint32_t *hops)
{
    if (edge == VFS_CHAIN_EDGE) {
        uint32_t nx = G->key_node[x], ny = G->key_node[y];
        *w = fabs(G->W[ny] - G->W[nx]);
        *hops = nx < ny ? ny - nx : nx - ny;
    } else {
        *w = G->w[edge];
        *hops = 1;
    }
}

static void step_est(const vfs_paths *G, uint32_t x, uint32_t y, uint32_t edge, vfs_est *out)
{
    uint32_t nx = G->key_node[x], ny = G->key_node[y];
    if (edge == VFS_CHAIN_EDGE) {
        /* T = P_x^-1 P_y; its noise, summed in the run's frame, moved into y's frame */
        const vfs_cov3 *lo = nx < ny ? &G->S[nx] : &G->S[ny], *hi = nx < ny ? &G->S[ny] : &G->S[nx];
        vfs_cov3 D;
        int j;
        for (j = 0; j < 6; ++j) D.a[j] = hi->a[j] - lo->a[j];
        out->T = vfs_rt_compose(vfs_rt_inverse(G->P[nx]), G->P[ny]);
        vfs_cov_adjoint(vfs_rt_inverse(G->P[ny]), &D, &out->C);
    } else {
        if (G->stage->graph->edges[edge].from == nx) *out = G->Z[edge];
        else vfs_est_inverse(&G->Z[edge], out);
    }
}

/* --- the bounded bidirectional search -------------------------------------------------------- */

/* both searches' state of a key side by side: a relaxation looks at both */
#define REACH(G, s, k) ((G)->reach[2 * (size_t)(k) + (size_t)(s)])

static void heap_push(vfs_paths *G, int s, double w, uint32_t key, uint32_t hops)
{
    vfs_heap_item *h = G->heap[s];
    uint32_t i = G->heap_n[s]++;
    while (i > 0) {
        uint32_t up = (i - 1) / 2;
        if (h[up].w < w || (h[up].w == w && h[up].hops <= hops)) break;
        h[i] = h[up];
        i = up;
    }
    h[i].w = w;
    h[i].key = key;
    h[i].hops = hops;
}

static vfs_heap_item heap_pop(vfs_paths *G, int s)
{
    vfs_heap_item *h = G->heap[s], top = h[0], last;
    uint32_t n = --G->heap_n[s], i = 0;
    if (n == 0) return top;
    last = h[n];
    for (;;) {
        uint32_t c = 2 * i + 1;
        if (c >= n) break;
        if (c + 1 < n && (h[c + 1].w < h[c].w || (h[c + 1].w == h[c].w && h[c + 1].hops < h[c].hops)))
            ++c;
        if (last.w < h[c].w || (last.w == h[c].w && last.hops <= h[c].hops)) break;
        h[i] = h[c];
        i = c;
    }
    h[i] = last;
    return top;
}

/* the candidate edges of the tree path root -> key on side s, appended to out; 0 when one repeats */
static int push_edge(uint32_t *out, uint32_t *n, uint32_t cap, uint32_t e)
{
    uint32_t i;
    if (e == VFS_CHAIN_EDGE || e == VFS_NO_INDEX) return 1;
    for (i = 0; i < *n; ++i)
        if (out[i] == e) return 0; /* a walk that goes back and forth over an edge */
    if (*n >= cap) return 0;
    out[(*n)++] = e;
    return 1;
}

/* splitmix64 of an edge index (its first output from state e): the signature of a walk is the
 * sum over its candidate edges, so chain segments add nothing */
static uint64_t edge_hash(uint32_t e)
{
    if (e == VFS_CHAIN_EDGE || e == VFS_NO_INDEX) return 0;
    return vfs_splitmix64_mix((uint64_t)e + VFS_SPLITMIX64_GAMMA);
}

static void add_walk(vfs_paths *G, uint32_t x, uint32_t via, uint32_t y, double w, uint32_t hops)
{
    uint32_t *list = G->pool + G->pool_used, cap = G->pool_cap - G->pool_used, n = 0, i, j, key, s;
    uint64_t sig;
    vfs_walk *W;
    if (G->walk_n >= G->walk_cap || hops > G->max_hops) return;
    /* two walks over the same candidate edges (the same closures joined by the same backbone
     * segments, met again at another node) are one estimate: equal sets have equal signatures,
     * so a look at the signatures suffices (a 64-bit collision would only drop a walk) */
    sig = REACH(G, 0, x).sig + edge_hash(via) + REACH(G, 1, y).sig;
    for (i = 0; i < G->walk_n; ++i)
        if (G->walks[i].sig == sig) return;
    for (s = 0; s < 2; ++s)
        for (key = s == 0 ? x : y; REACH(G, s, key).parent != VFS_NO_INDEX; key = REACH(G, s, key).parent)
            if (!push_edge(list, &n, cap, REACH(G, s, key).via)) return;
    if (!push_edge(list, &n, cap, via)) return;
    for (i = 1; i < n; ++i) { /* sorted: cycle.c looks edges up in these lists */
        uint32_t t = list[i];
        for (j = i; j > 0 && list[j - 1] > t; --j) list[j] = list[j - 1];
        list[j] = t;
    }
    W = &G->walks[G->walk_n++];
    W->sig = sig;
    W->w = w;
    W->hops = hops;
    W->x = x;
    W->via = via;
    W->y = y;
    W->off = G->pool_used;
    W->len = n;
    G->pool_used += n;
}

void vfs_paths_search(vfs_paths *G, uint32_t c, uint32_t max_hops)
{
    const vfs_edge_rec *E = &G->stage->graph->edges[c];
    uint32_t root[2], settled[2] = {0, 0}, relaxed[2] = {0, 0}, s, i;

    if (++G->stamp == 0) { /* wrapped: clear the old marks once */
        for (i = 0; i < 2 * G->nk; ++i) G->reach[i].stamp = 0;
        G->stamp = 1;
    }
    G->walk_n = 0;
    G->pool_used = 0;
    G->max_hops = max_hops;
    root[0] = G->key_of[E->from];
    root[1] = G->key_of[E->to];
    for (s = 0; s < 2; ++s) {
        vfs_reach *R = &REACH(G, s, root[s]);
        R->stamp = G->stamp;
        R->parent = VFS_NO_INDEX;
        R->via = VFS_NO_INDEX;
        R->hops = 0;
        R->w = 0.0;
        R->sig = 0;
        R->settled = 0;
        G->heap_n[s] = 0;
        heap_push(G, (int)s, 0.0, root[s], 0);
    }

    while (G->walk_n < G->walk_cap) {
        vfs_heap_item it;
        vfs_reach *R, *O;
        uint32_t p;
        int open0 = G->heap_n[0] > 0 && settled[0] < G->settle_cap && relaxed[0] < G->relax_cap;
        int open1 = G->heap_n[1] > 0 && settled[1] < G->settle_cap && relaxed[1] < G->relax_cap;
        /* grow the side whose frontier is lighter: walks then appear in about weight order */
        if (!open0 && !open1) break;
        s = (open0 && (!open1 || G->heap[0][0].w <= G->heap[1][0].w)) ? 0 : 1;
        it = heap_pop(G, (int)s);
        R = &REACH(G, s, it.key);
        if (R->settled || it.w > R->w || (it.w == R->w && it.hops > R->hops)) continue;
        R->settled = 1;
        R->has_est = 0;
        settled[s]++;
        /* a meeting node: root0 ~> key ~> root1 */
        O = &REACH(G, 1 - s, it.key);
        if (O->stamp == G->stamp && O->settled)
            add_walk(G, it.key, VFS_NO_INDEX, it.key, R->w + O->w, R->hops + O->hops);
        for (p = G->adj_start[it.key]; p < G->adj_start[it.key + 1]; ++p) {
            const vfs_adj *A = &G->adj[p];
            vfs_reach *Y;
            double we, nw;
            uint32_t he, nh;
            if (A->edge == c || (A->edge != VFS_CHAIN_EDGE && G->excluded[A->edge])) continue;
            if (++relaxed[s] > G->relax_cap) break;
            step_cost(G, it.key, A->key, A->edge, &we, &he);
            nw = R->w + we;
            nh = R->hops + he;
            /* a meeting edge: root0 ~> x -e- y ~> root1 */
            O = &REACH(G, 1 - s, A->key);
            if (O->stamp == G->stamp && O->settled) {
                if (s == 0) add_walk(G, it.key, A->edge, A->key, nw + O->w, nh + O->hops);
                else add_walk(G, A->key, A->edge, it.key, nw + O->w, nh + O->hops);
            }
            if (nh > G->max_hops) continue;
            Y = &REACH(G, s, A->key);
            if (Y->stamp != G->stamp) {
                Y->stamp = G->stamp;
                Y->settled = 0;
                Y->w = HUGE_VAL;
                Y->hops = UINT32_MAX;
            }
            if (Y->settled) continue;
            if (nw < Y->w || (nw == Y->w && nh < Y->hops)) {
                Y->w = nw;
                Y->hops = nh;
                Y->parent = it.key;
                Y->via = A->edge;
                Y->sig = R->sig + edge_hash(A->edge);
                if (G->heap_n[s] < G->heap_cap) heap_push(G, (int)s, nw, A->key, nh);
            }
        }
    }

}

/* --- one walk as an estimate ------------------------------------------------------------ */

/* root -> key along the search tree, composed on first use and kept (a settled key's tree path
 * never changes); the stack holds the ancestors still to compose, at most max_hops + 1 */
static const vfs_est *reach_est(vfs_paths *G, int s, uint32_t key)
{
    vfs_est *X = G->est[s];
    uint32_t top = 0, k = key;
    while (!REACH(G, s, k).has_est && REACH(G, s, k).parent != VFS_NO_INDEX && top <= G->settle_cap) {
        G->climb[top++] = k;
        k = REACH(G, s, k).parent;
    }
    if (!REACH(G, s, k).has_est) { /* the root */
        X[k].T = vfs_rt_identity();
        cov_zero(&X[k].C);
        REACH(G, s, k).has_est = 1;
    }
    while (top > 0) {
        uint32_t c = G->climb[--top];
        vfs_est step;
        step_est(G, REACH(G, s, c).parent, c, REACH(G, s, c).via, &step);
        vfs_est_compose(&X[REACH(G, s, c).parent], &step, &X[c]);
        REACH(G, s, c).has_est = 1;
    }
    return &X[key];
}

void vfs_walk_estimate(vfs_paths *G, const vfs_walk *W, vfs_est *out)
{
    vfs_est ay, yb;
    if (W->via == VFS_NO_INDEX) {
        ay = *reach_est(G, 0, W->x);
    } else {
        vfs_est step;
        step_est(G, W->x, W->y, W->via, &step);
        vfs_est_compose(reach_est(G, 0, W->x), &step, &ay);
    }
    vfs_est_inverse(reach_est(G, 1, W->y), &yb);
    vfs_est_compose(&ay, &yb, out);
}
