/* The paper's method end to end (§1-4, §7): exact recovery, the QR against a dense solve, §7's
 * closed form against the SVD registration, and failures that keep the last solution. */
#include <complex.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "test_support.h"
#include "core/internal.h"
#include "equations/equations.h"
#include "linalg/linalg.h"
#include "post/post.h"

static vfslam_config seed_config(vfslam_weighting w)
{
    vfslam_config cfg;
    vfslam_config_default(&cfg);
    cfg.method = VFSLAM_METHOD_SEED;
    cfg.weighting = w;
    return cfg;
}

static void expect_exact(const vt_graph *g, vfslam_weighting w)
{
    vfslam_config cfg = seed_config(w);
    vfslam_solve_stats st;
    double ep, ea;
    vfslam_t *slam = vt_graph_solve(g, &cfg, &st);
    vt_pose_errors(slam, g->ids, g->truth, g->n, &ep, &ea);
    assert_true(ep < 1e-6);
    assert_true(ea < 1e-6);
    assert_true(fabs(st.scale - 1.0) < 1e-6); /* the quartic finds the true scale */
    vt_free(slam);
}

static void exact_on_chain_loop_and_grid(void **state)
{
    vt_rng r = {1};
    vt_graph g;
    uint32_t k, a, b;
    int w;
    (void)state;
    for (w = 0; w < 2; ++w) {
        /* a chain with an arbitrary first pose and negative, strided ids */
        vt_graph_init(&g, 50, 49);
        for (k = 0; k < g.n; ++k) {
            g.ids[k] = -7 * (int64_t)k + 123456789;
            g.truth[k].x = 3.0 + k + 0.3 * sin(k);
            g.truth[k].y = -2.0 + 0.5 * cos(0.7 * k);
            g.truth[k].theta = 1.1 + 0.4 * sin(0.3 * k);
        }
        for (k = 0; k + 1 < g.n; ++k) vt_graph_edge(&g, k, k + 1, 0.1, 0.01, 0, &r);
        expect_exact(&g, (vfslam_weighting)w);
        vt_graph_free(&g);
        /* a single loop: 40 poses on a circle, closed */
        vt_graph_init(&g, 40, 40);
        for (k = 0; k < g.n; ++k) {
            double a0 = 2 * VT_PI * k / g.n;
            g.ids[k] = (int64_t)k * 1000;
            g.truth[k].x = 10 * cos(a0); g.truth[k].y = 10 * sin(a0); g.truth[k].theta = a0 + VT_PI / 2;
        }
        for (k = 0; k < g.n; ++k) vt_graph_edge(&g, k, (k + 1) % g.n, 0.1, 0.01, 0, &r);
        expect_exact(&g, (vfslam_weighting)w);
        vt_graph_free(&g);
        /* a 10 x 10 grid with 4-neighbour edges and random headings */
        vt_graph_init(&g, 100, 180);
        for (k = 0; k < g.n; ++k) {
            g.ids[k] = (int64_t)(k * 37 % 101);
            g.truth[k].x = (k % 10) * 2.0; g.truth[k].y = (k / 10) * 2.0;
            g.truth[k].theta = 6 * vt_uniform(&r) - 3;
        }
        for (a = 0; a < 10; ++a)
            for (b = 0; b < 10; ++b) {
                if (b + 1 < 10) vt_graph_edge(&g, a * 10 + b, a * 10 + b + 1, 0.1, 0.01, 0, &r);
                if (a + 1 < 10) vt_graph_edge(&g, a * 10 + b, (a + 1) * 10 + b, 0.1, 0.01, 0, &r);
            }
        expect_exact(&g, (vfslam_weighting)w);
        vt_graph_free(&g);
    }
}

static void exact_on_simulated_cities_up_to_10000(void **state)
{
    const uint32_t sizes[3] = {500, 3000, 10000};
    int k;
    (void)state;
    for (k = 0; k < 3; ++k) {
        vfslam_sim_config sc;
        vfslam_sim_graph g;
        vfslam_solve_stats st;
        vfslam_t *slam;
        double ep, ea;
        vfslam_sim_config_default(&sc);
        sc.keyframes = sizes[k];
        sc.seed = 40 + (uint64_t)k;
        sc.noise_free = 1;
        sc.first_id = 1000000007;
        sc.id_stride = -3;
        slam = vt_sim_solve(&sc, VFSLAM_METHOD_SEED, VFSLAM_WEIGHTS_COVARIANCE, &g, &st);
        vt_pose_errors(slam, g.ids, g.truth, g.node_count, &ep, &ea);
        assert_true(ep < 1e-6);
        assert_true(ea < 1e-6);
        assert_true(st.chi2_final < 1e-6);
        vt_free(slam);
        vfslam_sim_free(&g);
    }
}

/* --- the QR against an independent dense least-squares solve ------------------------------- */

/* dense Householder least squares min |A x - b|, A m x n row-major (m >= n), overwritten */
static void dense_lsq(double *A, double *b, int m, int n, double *x)
{
    int j, i, k;
    for (j = 0; j < n; ++j) {
        double norm = 0, alpha, vnorm2 = 0;
        for (i = j; i < m; ++i) norm += A[i * n + j] * A[i * n + j];
        norm = sqrt(norm);
        alpha = A[j * n + j] > 0 ? -norm : norm;
        A[j * n + j] -= alpha; /* v = a - alpha e1, stored in column j */
        for (i = j; i < m; ++i) vnorm2 += A[i * n + j] * A[i * n + j];
        for (k = j + 1; k < n; ++k) {
            double d = 0;
            for (i = j; i < m; ++i) d += A[i * n + j] * A[i * n + k];
            for (i = j; i < m; ++i) A[i * n + k] -= 2 * d / vnorm2 * A[i * n + j];
        }
        {
            double d = 0;
            for (i = j; i < m; ++i) d += A[i * n + j] * b[i];
            for (i = j; i < m; ++i) b[i] -= 2 * d / vnorm2 * A[i * n + j];
        }
        A[j * n + j] = alpha;
    }
    for (j = n - 1; j >= 0; --j) {
        double s = b[j];
        for (k = j + 1; k < n; ++k) s -= A[j * n + k] * x[k];
        x[j] = s / A[j * n + j];
    }
}

static void sparse_solvers_match_dense_least_squares(void **state)
{
    static unsigned char buffer[1 << 20];
    vt_rng r = {99};
    int trial;
    (void)state;
    for (trial = 0; trial < 20; ++trial) {
        vfs_scratch sc;
        vfs_rsys sys;
        vfs_lsq L;
        int m = 30 + trial, n = 12 + trial / 2, i, j, backend;
        double *A = calloc((size_t)m * (size_t)n, sizeof *A), *b = calloc((size_t)m, sizeof *b);
        double x[64], xd[64];
        sc.base = buffer; sc.size = sizeof buffer; sc.used = 0; sc.peak = 0;
        assert_int_equal(vfs_rsys_init(&sys, &sc, m, n, m * n, 1), VFSLAM_OK);
        for (i = 0; i < m; ++i) {
            int row = vfs_rsys_new_row(&sys);
            for (j = 0; j < n; ++j)
                if (i % n == j || vt_uniform(&r) < 0.2) {
                    A[i * n + j] = vt_normal(&r);
                    vfs_rsys_add(&sys, row, j, A[i * n + j]);
                }
            b[i] = vt_normal(&r);
            vfs_rsys_rhs(&sys, 0)[row] = b[i];
        }
        dense_lsq(A, b, m, n, xd);
        /* QR with the columns one, two and three to a block (n % bs != 0: one), then Cholesky
         * (which compresses the entries into CSC in place: last) */
        for (backend = 1; backend <= 4; ++backend) {
            assert_int_equal(vfs_lsq_analyze(&L, backend == 4, &sys, backend == 4 ? 1 : backend, &sc, NULL),
                             VFSLAM_OK);
            assert_int_equal(vfs_lsq_factor_solve(&L, &sys, x), VFSLAM_OK);
            for (j = 0; j < n; ++j) assert_true(fabs(x[j] - xd[j]) < 1e-9 * fmax(1.0, fabs(xd[j])));
            vfs_lsq_free(&L);
        }
        free(A);
        free(b);
    }
}

/* A pose-graph-like system in blocks of bs columns: a chain of 2 bs-row block pairs (full rank),
 * random extra pairs, and single-block rows; coefficients and right-hand side normal */
static cs_di *block_system(vt_rng *r, int nb, int bs, int extra, double **b_out, int *m_out)
{
    int rows = 2 * bs * (nb - 1 + extra) + 2 * nb, m = 0, k, a, c;
    cs_di *T = cs_di_spalloc(rows, nb * bs, rows * 2 * bs, 1, 1), *A;
    double *b = malloc(sizeof(double) * (size_t)rows);
    for (k = 0; k < nb - 1 + extra; ++k) {
        int i = k < nb - 1 ? k : (int)(vt_uniform(r) * nb), j = k < nb - 1 ? k + 1 : (int)(vt_uniform(r) * nb);
        if (i == j) j = (i + 1) % nb;
        for (a = 0; a < 2 * bs; ++a, ++m) {
            for (c = 0; c < bs; ++c) {
                cs_di_entry(T, m, bs * i + c, vt_normal(r));
                cs_di_entry(T, m, bs * j + c, vt_normal(r));
            }
            b[m] = vt_normal(r);
        }
    }
    for (k = 0; k < nb; ++k)
        if (vt_uniform(r) < 0.5) {
            for (c = 0; c < bs; ++c) cs_di_entry(T, m, bs * k + c, vt_normal(r));
            b[m++] = vt_normal(r);
        }
    T->m = m;
    A = cs_di_compress(T);
    cs_di_spfree(T);
    *b_out = b;
    *m_out = m;
    return A;
}

/* the column of each of A's entries (CSC: the entries' rows are A->i, values A->x) */
static int *entry_columns(const cs_di *A)
{
    int *tj = malloc(sizeof(int) * (size_t)(A->p[A->n] > 0 ? A->p[A->n] : 1)), j, p;
    for (j = 0; j < A->n; ++j)
        for (p = A->p[j]; p < A->p[j + 1]; ++p) tj[p] = j;
    return tj;
}

/* The multifrontal QR against CSparse's own least-squares solve (cs_qrsol: cs_sqr, cs_qr,
 * cs_happly, cs_usolve) on block systems of 1 to 4 columns a block, 20 to 400 blocks. */
static void block_qr_matches_csparse_qrsol(void **state)
{
    vt_rng r = {4242};
    int trial;
    (void)state;
    for (trial = 0; trial < 24; ++trial) {
        int bs = 1 + trial % 4, nb = 20 + 17 * trial, m, j;
        double *b, *xs;
        cs_di *A = block_system(&r, nb, bs, nb / 2 + trial, &b, &m);
        vfs_qr Q;
        double *x = calloc((size_t)(nb * bs), sizeof *x), worst = 0.0;
        xs = calloc((size_t)(m > nb * bs ? m : nb * bs), sizeof *xs);
        memcpy(xs, b, sizeof(double) * (size_t)m);
        assert_true(cs_di_qrsol(3, A, xs));
        int *tj = entry_columns(A);
        assert_int_equal(vfs_qr_analyze(&Q, A->m, A->n, A->p[A->n], A->i, tj, bs, NULL, 0, NULL), VFSLAM_OK);
        assert_int_equal(vfs_qr_factor(&Q, A->x, b), VFSLAM_OK);
        vfs_qr_solve(&Q, x);
        for (j = 0; j < nb * bs; ++j) worst = fmax(worst, fabs(x[j] - xs[j]) / fmax(1.0, fabs(xs[j])));
        assert_true(worst < 1e-9);
        /* a second factorisation of new values on the same pattern */
        for (j = 0; j < A->p[A->n]; ++j) A->x[j] *= 1.0 + 0.1 * vt_normal(&r);
        memcpy(xs, b, sizeof(double) * (size_t)m);
        assert_true(cs_di_qrsol(3, A, xs));
        assert_int_equal(vfs_qr_factor(&Q, A->x, b), VFSLAM_OK);
        vfs_qr_solve(&Q, x);
        for (j = 0; j < nb * bs; ++j) assert_true(fabs(x[j] - xs[j]) < 1e-9 * fmax(1.0, fabs(xs[j])));
        vfs_qr_free(&Q);
        free(tj);
        cs_di_spfree(A);
        free(b);
        free(x);
        free(xs);
    }
}

/* A column the rows do not determine is named: structurally (no entry) and numerically (a
 * combination of two others). */
static void block_qr_names_the_undetermined_column(void **state)
{
    vt_rng r = {77};
    int m, j, p, kind;
    (void)state;
    for (kind = 0; kind < 2; ++kind) {
        double *b;
        cs_di *A = block_system(&r, 30, 3, 10, &b, &m);
        vfs_qr Q;
        const int col = 3 * 17 + 1;
        for (j = 0; j < A->n; ++j)
            for (p = A->p[j]; p < A->p[j + 1]; ++p) {
                if (kind == 0 && j == col) A->x[p] = 0.0;
            }
        if (kind == 0) {
            /* no entry at all: drop the column's entries from the pattern */
            int q = 0, jj;
            int *Ap = A->p;
            for (jj = 0; jj < A->n; ++jj) {
                int start = Ap[jj];
                Ap[jj] = q;
                for (p = start; p < Ap[jj + 1]; ++p)
                    if (jj != col) {
                        A->i[q] = A->i[p];
                        A->x[q++] = A->x[p];
                    }
            }
            Ap[A->n] = q;
        } else {
            /* column col = column col - 1 + column col + 1 (same block: the same rows) */
            for (p = A->p[col]; p < A->p[col + 1]; ++p) A->x[p] = A->x[p - (A->p[col] - A->p[col - 1])] +
                                                                A->x[p + (A->p[col + 1] - A->p[col])];
        }
        int *tj = entry_columns(A);
        assert_int_equal(vfs_qr_analyze(&Q, A->m, A->n, A->p[A->n], A->i, tj, 3, NULL, 0, NULL), VFSLAM_OK);
        assert_int_equal(vfs_qr_factor(&Q, A->x, b), VFSLAM_ERR_RANK_DEFICIENT);
        free(tj);
        if (kind == 0) assert_int_equal(Q.rank_column, col);
        else assert_true(Q.rank_column / 3 == col / 3);
        vfs_qr_free(&Q);
        cs_di_spfree(A);
        free(b);
    }
}

/* Every allocation the QR makes is the caller's: failing the k-th, for every k, is OUT_OF_MEMORY
 * and frees what was taken; then it succeeds. */
typedef struct counted_pool {
    long calls, live, fail_at;
} counted_pool;
static void *pool_alloc(void *user, size_t bytes)
{
    counted_pool *c = user;
    if (c->calls++ == c->fail_at) return NULL;
    ++c->live;
    return malloc(bytes);
}
static void pool_release(void *user, void *block)
{
    counted_pool *c = user;
    if (block) --c->live;
    free(block);
}
static void block_qr_allocations_are_the_callers(void **state)
{
    vt_rng r = {5};
    int m, rc = VFSLAM_ERR_OUT_OF_MEMORY;
    double *b, x[120];
    cs_di *A = block_system(&r, 40, 3, 20, &b, &m);
    int *tj = entry_columns(A);
    long k;
    (void)state;
    for (k = 0; rc == VFSLAM_ERR_OUT_OF_MEMORY; ++k) {
        counted_pool pool = {0, 0, k};
        vfslam_config cfg;
        vfs_qr Q;
        vfslam_config_default(&cfg);
        cfg.alloc = pool_alloc;
        cfg.release = pool_release;
        cfg.alloc_user = &pool;
        rc = vfs_qr_analyze(&Q, A->m, A->n, A->p[A->n], A->i, tj, 3, NULL, 0, &cfg);
        if (rc == VFSLAM_OK) rc = vfs_qr_factor(&Q, A->x, b);
        if (rc == VFSLAM_OK) vfs_qr_solve(&Q, x);
        vfs_qr_free(&Q);
        assert_int_equal(pool.live, 0);
        assert_true(rc == VFSLAM_OK || (rc == VFSLAM_ERR_OUT_OF_MEMORY && pool.calls == k + 1));
    }
    assert_true(k >= 3); /* the analysis' two blocks and the factor's */
    free(tj);
    cs_di_spfree(A);
    free(b);
}

/* The whole seed system rebuilt densely from the edges' triplets and stored weights, solved by dense
 * Householder, then the library's quartic: the positions agree with vfslam_solve to 1e-9. */
static void seed_pipeline_matches_dense_rebuild(void **state)
{
    vt_rng r = {2024};
    vt_graph g;
    uint32_t k;
    int trial;
    (void)state;
    for (trial = 0; trial < 5; ++trial) {
        vfslam_config cfg = seed_config(trial % 2 ? VFSLAM_WEIGHTS_SCALAR : VFSLAM_WEIGHTS_COVARIANCE);
        vfslam_t *slam;
        int n, m, cols, i, j, t, v;
        double *A, *b1, *b0, *x1, *x0, rho;
        double complex *px, *py;
        vfs_quartic J = {{0, 0, 0, 0, 0}};
        vt_graph_init(&g, 8, 20);
        for (k = 0; k < g.n; ++k) {
            g.ids[k] = (int64_t)k;
            g.truth[k].x = 5 * vt_uniform(&r); g.truth[k].y = 5 * vt_uniform(&r);
            g.truth[k].theta = 6 * vt_uniform(&r) - 3;
        }
        for (k = 0; k + 1 < g.n; ++k) vt_graph_edge(&g, k, k + 1, 0.1, 0.02, 1.0, &r);
        for (k = 0; k < 12; ++k) {
            uint32_t a = (uint32_t)(vt_uniform(&r) * g.n), c = (uint32_t)(vt_uniform(&r) * g.n);
            if (a != c) vt_graph_edge(&g, a, c, 0.1, 0.02, 1.0, &r);
        }
        slam = vt_graph_solve(&g, &cfg, NULL);
        n = (int)g.n; m = (int)g.m; cols = 4 * (n - 1);
        A = calloc((size_t)(4 * m) * (size_t)cols, sizeof *A);
        b1 = calloc((size_t)(4 * m), sizeof *b1); b0 = calloc((size_t)(4 * m), sizeof *b0);
        x1 = calloc((size_t)cols, sizeof *x1); x0 = calloc((size_t)cols, sizeof *x0);
        px = calloc((size_t)n, sizeof *px); py = calloc((size_t)n, sizeof *py);
        for (i = 0; i < m; ++i)
            for (v = 0; v < 2; ++v) {
                const vfs_edge_rec *E = &slam->edges[i];
                double s2 = cfg.weighting == VFSLAM_WEIGHTS_SCALAR ? E->sigma2_scalar
                                                                    : E->eq_s2[v];
                double w = 1.0 / sqrt(s2);
                int row = 4 * i + 2 * v;
                for (t = 0; t < 3; ++t) {
                    vfs_ctriplet all[VFS_TRIPLETS_PER_EDGE];
                    const vfs_ctriplet *c = &all[3 * v + t];
                    double complex a;
                    vfs_edge_triplets(E, (uint32_t)i, slam->config.eps_thres, all);
                    if (c->col == VFS_NO_INDEX) continue;
                    a = w * (c->re + I * c->im);
                    if (c->col < 2) {
                        double complex f = -a * (c->col == 0 ? 1.0 : I);
                        b1[row] += creal(f); b1[row + 1] += cimag(f);
                    } else {
                        j = 2 * ((int)c->col - 2);
                        A[row * cols + j] += creal(a);     A[row * cols + j + 1] -= cimag(a);
                        A[(row + 1) * cols + j] += cimag(a); A[(row + 1) * cols + j + 1] += creal(a);
                    }
                }
            }
        dense_lsq(A, b1, 4 * m, cols, x1);
        px[0] = 1; py[0] = I;
        for (i = 1; i < n; ++i) {
            px[i] = x1[4 * (i - 1)] + I * x1[4 * (i - 1) + 1];
            py[i] = x1[4 * (i - 1) + 2] + I * x1[4 * (i - 1) + 3];
        }
#define NODE(i) ((py[i] - I * px[i]) / (1.0 - I))
        for (i = 0; i < n; ++i) {
            vfs_quartic_add_term(&J, NODE(i) - px[i], 0, 1);
            vfs_quartic_add_term(&J, NODE(i) - py[i], 0, 1);
        }
        for (i = 0; i < m; ++i) {
            const vfs_edge_rec *E = &slam->edges[i];
            vfs_quartic_add_term(&J, NODE(E->from) - NODE(E->to), 0, E->dx * E->dx + E->dy * E->dy);
        }
        assert_int_equal(vfs_quartic_argmin(&J, &rho), VFSLAM_OK);
        for (i = 0; i < n; ++i) {
            vfslam_pose p;
            double complex q = NODE(i) * rho;
            assert_int_equal(vfslam_get_pose(slam, g.ids[i], &p, NULL), VFSLAM_OK);
            assert_true(fabs(p.x - creal(q)) < 1e-9 * fmax(1.0, cabs(q)));
            assert_true(fabs(p.y - cimag(q)) < 1e-9 * fmax(1.0, cabs(q)));
        }
#undef NODE
        free(A); free(b1); free(b0); free(x1); free(x0); free(px); free(py);
        vt_free(slam);
        vt_graph_free(&g);
    }
}

/* --- §7: the closed form equals the SVD registration with the reflection fix --------------- */

static double svd_heading(int count, const double complex *P, const double complex *Q)
{
    /* H = P Q' (2x2), R = V diag(1, det(V U')) U' maps global to local; heading = -angle(R) */
    double H[2][2] = {{0, 0}, {0, 0}}, HtH[2][2], ang, V[2][2], U[2][2], s[2], R[2][2], d;
    int k;
    for (k = 0; k < count; ++k) {
        double p[2] = {creal(P[k]), cimag(P[k])}, q[2] = {creal(Q[k]), cimag(Q[k])};
        int a, b;
        for (a = 0; a < 2; ++a)
            for (b = 0; b < 2; ++b) H[a][b] += p[a] * q[b];
    }
    HtH[0][0] = H[0][0] * H[0][0] + H[1][0] * H[1][0];
    HtH[0][1] = H[0][0] * H[0][1] + H[1][0] * H[1][1];
    HtH[1][1] = H[0][1] * H[0][1] + H[1][1] * H[1][1];
    ang = 0.5 * atan2(2 * HtH[0][1], HtH[0][0] - HtH[1][1]); /* eigenvectors of H'H */
    V[0][0] = cos(ang); V[1][0] = sin(ang); V[0][1] = -sin(ang); V[1][1] = cos(ang);
    for (k = 0; k < 2; ++k) {
        double u0 = H[0][0] * V[0][k] + H[0][1] * V[1][k], u1 = H[1][0] * V[0][k] + H[1][1] * V[1][k];
        s[k] = hypot(u0, u1);
        U[0][k] = u0 / s[k]; U[1][k] = u1 / s[k];
    }
    /* det(V U') */
    d = (V[0][0] * V[1][1] - V[0][1] * V[1][0]) * (U[0][0] * U[1][1] - U[0][1] * U[1][0]);
    d = d < 0 ? -1.0 : 1.0;
    /* R = V diag(1, d) U' */
    R[0][0] = V[0][0] * U[0][0] + d * V[0][1] * U[0][1];
    R[1][0] = V[1][0] * U[0][0] + d * V[1][1] * U[0][1];
    return -atan2(R[1][0], R[0][0]);
}

static void registration_matches_svd_with_reflection_fix(void **state)
{
    vt_rng r = {77};
    int trial;
    (void)state;
    for (trial = 0; trial < 200; ++trial) {
        /* a centre node with 3 neighbours; positions slightly inconsistent with the edges */
        vfslam_limits lim = {4, 3, 0, 0, 0};
        vfslam_t *slam = vt_make(&lim, NULL);
        double complex p[4], px[4], py[4], acc[4], P[5], Q[5];
        double theta[4], heading = 6 * vt_uniform(&r) - 3;
        int k;
        for (k = 0; k < 4; ++k) assert_int_equal(vfslam_add_keyframe(slam, k, 0), VFSLAM_OK);
        p[0] = 0;
        px[0] = cexp(I * heading) + 0.05 * vt_normal(&r);
        py[0] = I * cexp(I * heading) + 0.05 * vt_normal(&r) * I;
        P[0] = px[0] - p[0]; Q[0] = 1;
        P[1] = py[0] - p[0]; Q[1] = I;
        for (k = 1; k < 4; ++k) {
            vfslam_edge e;
            double complex t = 3 * vt_normal(&r) + 3 * I * vt_normal(&r);
            e.from_id = 0; e.to_id = k; e.dx = creal(t); e.dy = cimag(t); e.dtheta = vt_normal(&r);
            vt_diag_info(e.information, 1, 1, 1);
            e.sensor = VFSLAM_SENSOR_LIDAR;
            assert_int_equal(vfslam_add_edge(slam, &e), VFSLAM_OK);
            p[k] = cexp(I * heading) * t + 0.2 * vt_normal(&r) + 0.2 * I * vt_normal(&r);
            px[k] = p[k] + 1; py[k] = p[k] + I;
            P[k + 1] = p[k] - p[0]; Q[k + 1] = t;
        }
        {
            vfs_graph G = vfs_graph_of(slam); /* the stage is given the graph, not the handle */
            vfs_frame_headings(&G, p, px, py, acc, theta);
        }
        assert_true(fabs(remainder(theta[0] - svd_heading(5, P, Q), 2 * VT_PI)) < 1e-9);
        vt_free(slam);
    }
}

/* --- failures keep the previous solution ------------------------------------------------- */

static void disconnected_graph_keeps_the_last_solution(void **state)
{
    vt_rng r = {4};
    vt_graph g;
    vfslam_config cfg = seed_config(VFSLAM_WEIGHTS_COVARIANCE);
    vfslam_limits lim = {12, 12, 0, 0, 0};
    vfslam_t *slam;
    vfslam_pose before[10], after;
    vfslam_edge e;
    uint32_t k;
    (void)state;
    vt_graph_init(&g, 10, 9);
    for (k = 0; k < g.n; ++k) { g.ids[k] = (int64_t)k; g.truth[k].x = k; g.truth[k].theta = 0.1 * k; }
    for (k = 0; k + 1 < g.n; ++k) vt_graph_edge(&g, k, k + 1, 0.1, 0.01, 0, &r);
    slam = vt_make(&lim, &cfg);
    for (k = 0; k < g.n; ++k) assert_int_equal(vfslam_add_keyframe(slam, g.ids[k], 0), VFSLAM_OK);
    for (k = 0; k < g.m; ++k) assert_int_equal(vfslam_add_edge(slam, &g.edges[k]), VFSLAM_OK);
    assert_int_equal(vfslam_solve(slam, NULL), VFSLAM_OK);
    for (k = 0; k < g.n; ++k) assert_int_equal(vfslam_get_pose(slam, g.ids[k], &before[k], NULL), VFSLAM_OK);
    /* a second component: keyframes 77 and 78 joined to each other only */
    assert_int_equal(vfslam_add_keyframe(slam, 77, 0), VFSLAM_OK);
    assert_int_equal(vfslam_add_keyframe(slam, 78, 0), VFSLAM_OK);
    e = g.edges[0]; e.from_id = 77; e.to_id = 78;
    assert_int_equal(vfslam_add_edge(slam, &e), VFSLAM_OK);
    /* left out of the solve (no pose), and the first component's poses are the same to the bit */
    assert_int_equal(vfslam_solve(slam, NULL), VFSLAM_OK);
    assert_int_equal(vfslam_get_pose(slam, 77, &after, NULL), VFSLAM_ERR_NO_SOLUTION);
    assert_int_equal(vfslam_get_pose(slam, 78, &after, NULL), VFSLAM_ERR_NO_SOLUTION);
    for (k = 0; k < g.n; ++k) {
        vfslam_pose_source src;
        assert_int_equal(vfslam_get_pose(slam, g.ids[k], &after, &src), VFSLAM_OK);
        assert_int_equal(src, VFSLAM_POSE_SOLVED);
        assert_memory_equal(&after, &before[k], sizeof after);
    }
    vt_free(slam);
    vt_graph_free(&g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(exact_on_chain_loop_and_grid),
        cmocka_unit_test(exact_on_simulated_cities_up_to_10000),
        cmocka_unit_test(sparse_solvers_match_dense_least_squares),
        cmocka_unit_test(block_qr_matches_csparse_qrsol),
        cmocka_unit_test(block_qr_names_the_undetermined_column),
        cmocka_unit_test(block_qr_allocations_are_the_callers),
        cmocka_unit_test(seed_pipeline_matches_dense_rebuild),
        cmocka_unit_test(registration_matches_svd_with_reflection_fix),
        cmocka_unit_test(disconnected_graph_keeps_the_last_solution),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
