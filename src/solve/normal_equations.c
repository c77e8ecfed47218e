/*
 * §8.3 with the Cholesky backend: the Gauss-Newton normal equations H dx = -g assembled directly,
 * 3x3 block by 3x3 block, into one fixed CSC pattern that is already in fill-reducing order.
 *
 * Forming J'J from the Jacobian every iteration (transpose, multiply, and cs_chol's own symmetric
 * permutation) costs more than the factorisation itself on these graphs.  Here the ordering (AMD
 * on the node graph) and the pattern of the permuted upper triangle, one entry a node pair, are
 * computed once per polish; each iteration only zeroes the values, adds every edge's 3x3 blocks
 * (U J_i)'(U J_j) into precomputed block slots, and factorises in 3x3 blocks
 * (linalg/block_cholesky.c: a third of the scalar factor's time on these graphs).
 * Levenberg-Marquardt damping is H + lambda diag(H): the same pattern, so the same analysis.
 */
#include <math.h>
#include <string.h>

#include "core/se2.h"
#include "solve/normal_equations.h"
#include "solve/stage.h"

#include "core/heap.h"

/* position of (row, col), row <= col, in the sorted column `col` of C; -1 if absent */
static int find_slot(const cs_di *C, int row, int col)
{
    int lo = C->p[col], hi = C->p[col + 1] - 1;
    while (lo <= hi) {
        int mid = (lo + hi) / 2;
        if (C->i[mid] == row) return mid;
        if (C->i[mid] < row) lo = mid + 1;
        else hi = mid - 1;
    }
    return -1;
}

/* the node (block) permutation from AMD on the node graph of the used edges */
static int order_nodes(vfs_normal *N, const vfs_stage *S, int gauge)
{
    uint32_t m = S->graph->edge_count, k;
    int nb = N->blocks, nz = 0, *P;
    cs_di *T = cs_di_spalloc(nb, nb, 2 * (int)m + 1, 1, 1), *A;
    if (!T) return VFSLAM_ERR_OUT_OF_MEMORY;
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        int a = vfs_pose_column(E->from, gauge), b = vfs_pose_column(E->to, gauge);
        if (!vfs_graph_edge_used(S->graph, k) || a < 0 || b < 0) continue;
        cs_di_entry(T, a / 3, b / 3, 1.0);
        ++nz;
    }
    if (nz == 0) cs_di_entry(T, 0, 0, 1.0);
    A = cs_di_compress(T);
    cs_di_spfree(T);
    if (!A) return VFSLAM_ERR_OUT_OF_MEMORY;
    P = cs_di_amd(1, A); /* order of A + A' */
    cs_di_spfree(A);
    if (!P) return VFSLAM_ERR_OUT_OF_MEMORY;
    for (k = 0; k < (uint32_t)nb; ++k) N->block_of[P[k]] = (int)k;
    cs_di_free(P);
    return VFSLAM_OK;
}

int vfs_normal_analyze(vfs_normal *N, const vfs_stage *S, int gauge, const char *stage)
{
    return vfs_normal_analyze_blocks(N, S, gauge, 3, stage, 0);
}

int vfs_normal_analyze_blocks(vfs_normal *N, const vfs_stage *S, int gauge, int bs,
                              const char *stage, size_t extra)
{
    int rc = vfs_normal_symbolic(N, S, gauge, bs);
    if (rc != VFSLAM_OK) return rc;
    rc = vfs_heap_admit(S, vfs_size_add(vfs_normal_predict(N), extra), stage);
    if (rc != VFSLAM_OK) return rc;
    return vfs_normal_alloc(N, S);
}

int vfs_normal_alloc(vfs_normal *N, const vfs_stage *S)
{
    int rc = N->bs == 4 ? vfs_bchol4_alloc(&N->F, N->S, N->blocks, N->C->p[N->blocks], S->config)
                        : vfs_bchol_alloc(&N->F, N->S, N->blocks, N->C->p[N->blocks], S->config);
    if (rc == VFSLAM_OK) N->bytes = N->F.bytes + (size_t)N->C->p[N->blocks] * sizeof(int);
    return rc;
}

size_t vfs_normal_predict(const vfs_normal *N)
{
    int nb = N->blocks, hnz = N->C->p[nb], m = N->pairs;
    size_t held, order, pattern;
    /* held while it factorises: the block pattern, the analysis, the factor's one block */
    held = vfs_size_add(vfs_cs_matrix_bytes(nb, hnz, 0, 0), vfs_cs_schol_bytes(nb, 0));
    held = vfs_size_add(held, vfs_heap_block(vfs_bchol_request(N->S, nb, hnz, N->bs)));
    /* the analysis before it: the node graph's triplets, compressed, and AMD on them; then the
     * pattern's triplets, compressed, and its two sorting transposes */
    order = vfs_size_add(vfs_cs_matrix_bytes(nb, 2 * m + 1, 1, 1),
                         vfs_size_add(vfs_cs_matrix_bytes(nb, m + 1, 1, 0), vfs_cs_amd_bytes(nb, m + 1)));
    pattern = vfs_size_add(vfs_cs_matrix_bytes(nb, nb + m + 1, 1, 1),
                           vfs_size_add(vfs_cs_matrix_bytes(nb, nb + m + 1, 1, 0),
                                        vfs_heap_array((size_t)nb + 1, 2 * sizeof(int))));
    pattern = vfs_size_add(pattern, vfs_cs_matrix_bytes(nb, hnz, 0, 0));
    order = order > pattern ? order : pattern;
    return held > order ? held : order;
}

/* used edges between two unknown nodes: the pattern's off-diagonal blocks (and the analysis' size) */
static int used_pairs(const vfs_stage *S, int gauge)
{
    uint32_t k;
    int pairs = 0;
    for (k = 0; k < S->graph->edge_count; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        if (vfs_graph_edge_used(S->graph, k) && vfs_pose_column(E->from, gauge) >= 0 &&
            vfs_pose_column(E->to, gauge) >= 0)
            ++pairs;
    }
    return pairs;
}

/* vfs_normal_symbolic, the blocks below kept_blocks ordered by `kept` (natural block -> permuted
 * block, a permutation of 0 .. kept_blocks - 1) and the others after them in natural order; with
 * kept NULL, by AMD */
static int symbolic_with(vfs_normal *N, const vfs_stage *S, int gauge, int bs, const int32_t *kept,
                         uint32_t kept_blocks);

int vfs_normal_symbolic(vfs_normal *N, const vfs_stage *S, int gauge, int bs)
{
    return symbolic_with(N, S, gauge, bs, NULL, 0);
}

/* The factorisation's work, sum over block columns of (entries)^2: what one Gauss-Newton
 * iteration's factor costs (flops / 27 per block product) */
static double factor_work(const vfs_normal *N)
{
    double w = 0.0;
    int j;
    for (j = 0; j < N->blocks; ++j) {
        double c = (double)(N->S->cp[j + 1] - N->S->cp[j]);
        w += c * c;
    }
    return w;
}

int vfs_normal_analyze_kept(vfs_normal *N, const vfs_stage *S, int gauge, const char *stage,
                            vfs_order *order)
{
    size_t mark = S->scratch->used;
    int rc, nb = gauge ? (int)S->graph->node_count - 1 : (int)S->graph->node_count, b;
    int reused = 0;
    if (order->blocks > 0 && order->gauge == gauge && (int)order->blocks <= nb) {
        rc = symbolic_with(N, S, gauge, 3, order->block_of, order->blocks);
        if (rc != VFSLAM_OK) return rc;
        /* the appended nodes sit at the top of the elimination tree, where closures among them
         * fill in: past the slack over the last AMD's work for a pattern this size, order afresh */
        reused = vfs_order_fits(order, factor_work(N), (double)N->C->p[nb]);
        if (!reused) {
            vfs_normal_free(N);
            S->scratch->used = mark;
        }
    }
    if (!reused) {
        rc = symbolic_with(N, S, gauge, 3, NULL, 0);
        if (rc != VFSLAM_OK) return rc;
        order->fresh_work = factor_work(N);
        order->fresh_hnz = (double)N->C->p[nb];
    }
    for (b = 0; b < nb; ++b) order->block_of[b] = N->block_of[b];
    order->blocks = (uint32_t)nb;
    order->gauge = gauge;
    rc = vfs_heap_admit(S, vfs_normal_predict(N), stage);
    if (rc != VFSLAM_OK) return rc;
    return vfs_normal_alloc(N, S);
}

static int symbolic_with(vfs_normal *N, const vfs_stage *S, int gauge, int bs, const int32_t *kept,
                         uint32_t kept_blocks)
{
    vfs_scratch *sc = S->scratch;
    uint32_t n = S->graph->node_count, m = S->graph->edge_count, k;
    int rc, b;
    cs_di *T, *C1;
    memset(N, 0, sizeof *N);
    N->gauge = gauge;
    N->bs = bs;
    N->blocks = gauge ? (int)n - 1 : (int)n;
    N->n = bs * N->blocks;
    N->block_of = vfs_scratch_alloc(sc, sizeof(int) * (size_t)N->blocks);
    N->edge_slot = vfs_scratch_alloc(sc, sizeof(int) * (size_t)(m ? m : 1));
    N->diag_slot = vfs_scratch_alloc(sc, sizeof(int) * (size_t)N->blocks);
    N->g = vfs_scratch_alloc(sc, sizeof(double) * (size_t)N->n);
    N->w = vfs_scratch_alloc(sc, sizeof(double) * (size_t)N->n);
    if (!N->block_of || !N->edge_slot || !N->diag_slot || !N->g || !N->w) return VFSLAM_ERR_SCRATCH;
    if (kept) {
        for (b = 0; b < N->blocks; ++b) N->block_of[b] = b < (int)kept_blocks ? kept[b] : b;
    } else {
        rc = order_nodes(N, S, gauge);
        if (rc != VFSLAM_OK) return rc;
    }
    N->pairs = used_pairs(S, gauge);

    /* the permuted upper triangle of the node graph: every diagonal block, every edge's pair */
    T = cs_di_spalloc(N->blocks, N->blocks, N->blocks + (int)m + 1, 1, 1);
    if (!T) return VFSLAM_ERR_OUT_OF_MEMORY;
    for (b = 0; b < N->blocks; ++b) cs_di_entry(T, N->block_of[b], N->block_of[b], 0.0);
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        int a = vfs_pose_column(E->from, gauge), d = vfs_pose_column(E->to, gauge), bi, bj;
        if (!vfs_graph_edge_used(S->graph, k) || a < 0 || d < 0) continue;
        bi = N->block_of[a / 3];
        bj = N->block_of[d / 3];
        cs_di_entry(T, bi < bj ? bi : bj, bi < bj ? bj : bi, 0.0);
    }
    C1 = cs_di_compress(T);
    cs_di_spfree(T);
    if (!C1 || !cs_di_dupl(C1)) { cs_di_spfree(C1); return VFSLAM_ERR_OUT_OF_MEMORY; }
    /* two transposes sort the row indices of every column, for the slot search */
    T = cs_di_transpose(C1, 0);
    cs_di_spfree(C1);
    if (!T) return VFSLAM_ERR_OUT_OF_MEMORY;
    N->C = cs_di_transpose(T, 0);
    cs_di_spfree(T);
    if (!N->C) return VFSLAM_ERR_OUT_OF_MEMORY;

    for (b = 0; b < N->blocks; ++b)
        N->diag_slot[b] = find_slot(N->C, N->block_of[b], N->block_of[b]);
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        int a = vfs_pose_column(E->from, gauge), d = vfs_pose_column(E->to, gauge), bi, bj;
        N->edge_slot[k] = -1;
        if (!vfs_graph_edge_used(S->graph, k) || a < 0 || d < 0) continue;
        bi = N->block_of[a / 3];
        bj = N->block_of[d / 3];
        /* 2 slot + 1 when the stored block is the mirror (i's block after j's) */
        N->edge_slot[k] = bi < bj ? 2 * find_slot(N->C, bi, bj) : 2 * find_slot(N->C, bj, bi) + 1;
    }
    N->S = cs_di_schol(0, N->C); /* natural order: C is permuted already */
    if (!N->S) return VFSLAM_ERR_OUT_OF_MEMORY;
    /* scalar entries of L: a lower-triangular diagonal block has bs (bs + 1) / 2, the others bs^2 */
    N->nnz_l = (size_t)(bs * bs) * (size_t)N->S->cp[N->blocks] - (size_t)(bs * (bs - 1) / 2) * (size_t)N->blocks;
    return VFSLAM_OK;
}

/* H(block) += X' Y over `rows` rows, all 9 entries (diagonal blocks are kept whole) */
static void add_block(double *H, const double *X, const double *Y, int rows)
{
    int a, b;
    for (a = 0; a < 3; ++a)
        for (b = 0; b < 3; ++b) {
            double v = X[a] * Y[b] + X[3 + a] * Y[3 + b] + X[6 + a] * Y[6 + b];
            if (rows > 3) v += X[9 + a] * Y[9 + b];
            H[3 * a + b] += v;
        }
}

/* g_block += X' r */
static void add_gradient(vfs_normal *N, int block, const double *X, const double *r, int rows)
{
    int c, t, p = 3 * N->block_of[block];
    for (c = 0; c < 3; ++c) {
        double v = 0.0;
        for (t = 0; t < rows; ++t) v += X[3 * t + c] * r[t];
        N->g[p + c] += v;
    }
}

int vfs_gauss_newton_rows(const vfs_stage *S, const vfs_edge_rec *E, const vfslam_pose *pose,
                          double r[VFS_EDGE_ROWS_MAX], double Ai[3 * VFS_EDGE_ROWS_MAX],
                          double Aj[3 * VFS_EDGE_ROWS_MAX])
{
    const double *U = E->sqrt_info;
    double e[3], Ji[9], Jj[9];
    int a, b;
    (void)S; /* the pluggable linearisation's signature; these rows need no settings */
    vfs_edge_jacobians(E, pose, e, Ji, Jj);
    /* whiten: A = U J and r = U e with U upper triangular (U'U = Omega) */
    for (a = 0; a < 3; ++a) {
        const double u0 = a == 0 ? U[0] : 0.0, u1 = a == 0 ? U[1] : a == 1 ? U[3] : 0.0;
        const double u2 = a == 0 ? U[2] : a == 1 ? U[4] : U[5];
        r[a] = u0 * e[0] + u1 * e[1] + u2 * e[2];
        for (b = 0; b < 3; ++b) {
            Ai[3 * a + b] = u0 * Ji[b] + u1 * Ji[3 + b] + u2 * Ji[6 + b];
            Aj[3 * a + b] = u0 * Jj[b] + u1 * Jj[3 + b] + u2 * Jj[6 + b];
        }
    }
    return 3;
}

void vfs_normal_assemble(vfs_normal *N, const vfs_stage *S, const vfslam_pose *pose, double lambda)
{
    vfs_normal_assemble_with(N, S, pose, lambda, vfs_gauss_newton_rows);
}

void vfs_normal_assemble_with(vfs_normal *N, const vfs_stage *S, const vfslam_pose *pose,
                              double lambda, vfs_edge_rows rows)
{
    uint32_t m = S->graph->edge_count, k;
    int a, b, p;
    double *Hx = N->F.Hx;
    memset(Hx, 0, sizeof(double) * 9 * (size_t)N->C->p[N->blocks]);
    memset(N->g, 0, sizeof(double) * (size_t)N->n);
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        double Ai[3 * VFS_EDGE_ROWS_MAX], Aj[3 * VFS_EDGE_ROWS_MAX], r[VFS_EDGE_ROWS_MAX];
        int ci = vfs_pose_column(E->from, N->gauge), cj = vfs_pose_column(E->to, N->gauge), nr;
        if (!vfs_graph_edge_used(S->graph, k) || (N->weight && !(N->weight[k] > 0.0))) continue;
        nr = rows(S, E, pose, r, Ai, Aj);
        if (N->weight && N->weight[k] != 1.0) {
            double s = sqrt(N->weight[k]);
            for (a = 0; a < nr; ++a) r[a] *= s;
            for (a = 0; a < 3 * nr; ++a) { Ai[a] *= s; Aj[a] *= s; }
        }
        if (ci >= 0) { add_block(&Hx[9 * N->diag_slot[ci / 3]], Ai, Ai, nr); add_gradient(N, ci / 3, Ai, r, nr); }
        if (cj >= 0) { add_block(&Hx[9 * N->diag_slot[cj / 3]], Aj, Aj, nr); add_gradient(N, cj / 3, Aj, r, nr); }
        if (ci >= 0 && cj >= 0) {
            /* Ai' Aj, or its mirror Aj' Ai where the pattern holds the block (j, i) */
            int slot = N->edge_slot[k];
            if (slot & 1) add_block(&Hx[9 * (slot >> 1)], Aj, Ai, nr);
            else add_block(&Hx[9 * (slot >> 1)], Ai, Aj, nr);
        }
    }
    /* GPS position factors (georeferenced: no gauge), residual (p - g) / sigma */
    for (k = 0; !N->gauge && k < S->graph->gps_count; ++k) {
        const vfs_gps_rec *G = &S->graph->gps[k];
        double w2 = 1.0 / (G->std_m * G->std_m), *D = &Hx[9 * N->diag_slot[G->node]];
        p = 3 * N->block_of[G->node];
        D[0] += w2;
        D[4] += w2;
        N->g[p] += w2 * (pose[G->node].x - G->east_m);
        N->g[p + 1] += w2 * (pose[G->node].y - G->north_m);
    }
    if (lambda > 0.0)
        for (a = 0; a < N->blocks; ++a)
            for (b = 0; b < 9; b += 4) Hx[9 * N->diag_slot[a] + b] *= 1.0 + lambda;
}

int vfs_normal_solve(vfs_normal *N, double *dx)
{
    int b, rc = vfs_bchol_factor(&N->F, N->C, N->S);
    if (rc != VFSLAM_OK) {
        /* the failing pivot's permuted block back to a natural block */
        for (b = 0; b < N->blocks; ++b)
            if (N->block_of[b] == N->F.failed_block) N->failed_block = b;
        return rc;
    }
    (void)vfs_normal_resolve(N, dx);
    return VFSLAM_OK;
}

double vfs_normal_resolve(vfs_normal *N, double *dx)
{
    int b, c;
    double promised = 0.0;
    for (c = 0; c < N->n; ++c) N->w[c] = -N->g[c];
    /* solve in the permuted order, then back to the natural order the caller indexes by */
    vfs_bchol_solve(&N->F, N->w);
    for (c = 0; c < N->n; ++c) promised -= 0.5 * N->g[c] * N->w[c];
    for (b = 0; b < N->blocks; ++b)
        for (c = 0; c < 3; ++c) dx[3 * b + c] = N->w[3 * N->block_of[b] + c];
    return promised;
}

int vfs_normal_error(const vfs_stage *S, int rc, const vfs_normal *N, const char *stage)
{
    if (rc == VFSLAM_ERR_SCRATCH) return vfs_stage_fail(S, rc, "%s: scratch exhausted", stage);
    if (rc == VFSLAM_ERR_OUT_OF_MEMORY) return vfs_stage_fail(S, rc, "%s: could not allocate (CSparse or config.alloc)", stage);
    if (rc == VFSLAM_ERR_SOLVE_MEMORY_LIMIT) return rc; /* vfs_heap_admit said why */
    if (rc == VFSLAM_ERR_RANK_DEFICIENT)
        return vfs_stage_fail(S, rc, "%s: the pose of node %lld is not determined by the edges "
                              "(normal equations not positive definite)",
                              stage, (long long)S->graph->node_ids[(uint32_t)N->failed_block +
                                                                   (N->gauge ? 1u : 0u)]);
    return vfs_stage_fail(S, rc, "%s", stage);
}

void vfs_normal_free(vfs_normal *N)
{
    if (N->F.Lx) vfs_bchol_free(&N->F);
    if (N->S) cs_di_sfree(N->S);
    if (N->C) cs_di_spfree(N->C);
    N->S = NULL;
    N->C = NULL;
}

size_t vfs_normal_from_qr_bytes(const vfs_qr *Q)
{
    return Q->S && Q->C ? vfs_heap_block(vfs_bchol_request(Q->S, Q->nb, 0, 3)) : 0;
}

int vfs_normal_from_qr(vfs_normal *N, const vfs_stage *S, int gauge, vfs_qr *Q)
{
    int nb = Q->nb, b, j, r, c, rc;
    memset(N, 0, sizeof *N);
    if (Q->bs != 3 || !Q->C || !Q->S || !Q->Rx || nb != (gauge ? (int)S->graph->node_count - 1 : (int)S->graph->node_count))
        return VFSLAM_ERR_NUMERICAL;
    N->gauge = gauge;
    N->bs = 3;
    N->blocks = nb;
    N->n = 3 * nb;
    N->failed_block = -1;
    N->block_of = vfs_scratch_alloc(S->scratch, sizeof(int) * (size_t)nb);
    N->g = vfs_scratch_alloc(S->scratch, sizeof(double) * (size_t)N->n);
    N->w = vfs_scratch_alloc(S->scratch, sizeof(double) * (size_t)N->n);
    if (!N->block_of || !N->g || !N->w) return VFSLAM_ERR_SCRATCH;
    for (b = 0; b < nb; ++b) N->block_of[b] = Q->iperm[b];
    N->pairs = used_pairs(S, gauge);
    /* no room for H's values: nothing assembles H here (the factor is R's) */
    rc = vfs_bchol_alloc(&N->F, Q->S, nb, 0, S->config);
    if (rc != VFSLAM_OK) return rc;
    N->C = Q->C;
    N->S = Q->S;
    Q->C = NULL;
    Q->S = NULL;
    /* L's column k is R's block row k transposed, blocks in the same order (k, then ascending) */
    for (b = 0; b < nb; ++b) {
        const double *R = vfs_qr_row_block(Q, b);
        int p0 = N->F.Lp[b], w = N->F.Lp[b + 1] - p0, ld = 3 * w + 1;
        for (j = 0; j < w; ++j) {
            double *L = &N->F.Lx[9 * (size_t)(p0 + j)];
            N->F.Li[p0 + j] = Q->Ri[Q->Rp[b] + j];
            for (r = 0; r < 3; ++r)
                for (c = 0; c < 3; ++c) L[3 * r + c] = j == 0 && c > r ? 0.0 : R[(size_t)c * ld + 3 * j + r];
        }
    }
    N->bytes = N->F.bytes + (size_t)N->C->p[nb] * sizeof(int);
    N->nnz_l = 9 * (size_t)N->S->cp[nb] - 3 * (size_t)nb;
    return VFSLAM_OK;
}
