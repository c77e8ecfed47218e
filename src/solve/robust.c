/*
 * Beyond §6: what the solution says about each candidate edge (DESIGN.md "Outlier removal").
 *
 * THE INNOVATION TEST.  An edge's residual at a solution is judged against the covariance it
 * should have, not against the measurement's alone.  With R = Omega^-1 the measurement's
 * covariance and Sigma = J P J' the marginal covariance of the predicted relative pose x_i^-1 x_j
 * (P the covariance of the solution, J = [J_i J_j] the error's Jacobian), the statistic is the
 * change of chi2 that adding or removing the edge makes (linearised at the solution):
 *  - an edge the solution did not use: the innovation nu = e(x) has covariance R + Sigma, and
 *    dchi2 = nu' (R + Sigma)^-1 nu;
 *  - an edge it used: the leave-one-out innovation follows from the residual r = e(x) and
 *    cov(r) = R - Sigma (the hat-matrix identity at a least-squares optimum),
 *    dchi2 = r' (R - Sigma)^-1 r.
 * Both are chi2(3) for a true edge however long the loop it closes: a closure at the end of a
 * long odometry chain has a large Sigma and is not refused for the drift, and a false closure the
 * map bent to fit (small r) has R - Sigma small where it pulled, so its dchi2 stays large.
 * Directions in which R - Sigma has no redundancy left (relative eigenvalue below 1e-9) carry no
 * test; an edge with none left is a bridge (-1: kept).  The threshold (outliers/recheck.c) holds
 * the gate's false-alarm rate for the whole map (Bonferroni over the candidates).
 *
 * P comes from the Gauss-Newton information of the used edges at the solution (the gauge node
 * fixed, or the GPS factors when georeferenced), the polish's own last factorisation when it
 * hands it over (vfs_budget.keep_factor), and its blocks on the factor's pattern from one
 * selected inversion (linalg/block_cholesky.c): O(the factorisation), then O(1) an edge.  An
 * unused edge's pair is usually outside that pattern: cov(a - b) <= 2 cov(a) + 2 cov(b) bounds
 * its dchi2 from below, which rejects the gross ones at once, and the rest get the block by three
 * solves.  A streaming update tests only its new edges (a few): their blocks come from L^-1 on
 * the elimination-tree paths of their two nodes, no selected inverse.
 *
 * THE ROBUST POLISH.  Graduated non-convexity with the truncated least-squares cost (Yang,
 * Antonante, Tzoumas and Carlone 2020, "GNC"): minimise, over the backbone (a known inlier, as
 * GNC's authors advise for odometry; cycle.c: trusted) sum e'Omega e and over the candidates
 * min(e'Omega e, c2), c2 = config.outlier_chi2_reject, by re-weighted Gauss-Newton on the
 * surrogate with parameter mu, from mu small (nearly convex: every candidate weak, its weight
 * falling as 1/|r|) to mu large (the TLS cost).  The weights at residual r2 = e'Omega e:
 *   w = 1 when r2 <= mu / (mu + 1) c2;  0 when r2 >= (mu + 1) / mu c2;
 *   w = sqrt(c2 mu (mu + 1) / r2) - mu between (0 below VFS_GNC_WEIGHT_MIN: no fill for it).
 * mu starts at c2 / (2 max r2 - c2) (the surrogate convex over every residual) and doubles each
 * outer iteration, one Gauss-Newton step each (the paper: 1.4 and a full solve; measured on the
 * Vertigo protocol, doubling with one step reached the same verdicts at a third of the
 * factorisations); it stops when every weight is 0 or 1 and the step gains nothing, after
 * VFS_GNC_MAX_OUTER at most.  The normal equations' pattern holds the backbone and the
 * candidates of positive weight only, rebuilt when that set changes enough: a false closure
 * joins far-apart keyframes, and its fill would cost every factorisation.
 *
 * Where it starts decides what it finds (GNC is local).  First from the odometry alone (the
 * backbone composed), which no closure has bent: measured on every public set with Vertigo's
 * outliers, its end had the lower TLS cost, because the linear solution of the cycle test's
 * accepted set can be folded by the few false closures the test could not see.  Where that end
 * fails the global test on its own inliers (the odometry drifted too far for GNC's path), GNC
 * runs again from the linear solution, and the end of lower TLS cost wins.  solve.c then tries
 * one more proposal from §6's evidence (the robust inliers without the closures the cycle test
 * rejected, solved from scratch by the linear method) and re-solves the verdicts from the linear
 * stage, so the map is the accepted set's guess-free optimum.
 */
#include <math.h>
#include <string.h>

#include "core/heap.h"
#include "core/se2.h"
#include "outliers/outliers.h"
#include "solve/normal_equations.h"
#include "solve/robust.h"
#include "solve/stage.h"

#define VFS_GNC_MAX_OUTER 100
#define VFS_GNC_MU_GROWTH 2.0
#define VFS_GNC_MU_GROWTH_SLOW 1.2
#define VFS_GNC_INNER 1
#define VFS_REDUNDANCY_MIN 1e-9
#define VFS_GNC_WEIGHT_MIN 1e-5

/* eigen-decomposition of a symmetric 3x3 A (row-major) by cyclic Jacobi: values d, vectors the
 * columns of V */
static void eigen_sym3(const double A[9], double d[3], double V[9])
{
    double a[9];
    int sweep, p, q, r;
    memcpy(a, A, sizeof a);
    memset(V, 0, sizeof(double) * 9);
    V[0] = V[4] = V[8] = 1.0;
    for (sweep = 0; sweep < 30; ++sweep) {
        double off = a[1] * a[1] + a[2] * a[2] + a[5] * a[5];
        if (off <= 1e-30 * (a[0] * a[0] + a[4] * a[4] + a[8] * a[8]) || off == 0.0) break;
        for (p = 0; p < 2; ++p)
            for (q = p + 1; q < 3; ++q) {
                double apq = a[3 * p + q], theta, t, c, s;
                if (apq == 0.0) continue;
                theta = (a[3 * q + q] - a[3 * p + p]) / (2.0 * apq);
                t = (theta >= 0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                c = 1.0 / sqrt(t * t + 1.0);
                s = t * c;
                for (r = 0; r < 3; ++r) { /* columns p, q of a */
                    double arp = a[3 * r + p], arq = a[3 * r + q];
                    a[3 * r + p] = c * arp - s * arq;
                    a[3 * r + q] = s * arp + c * arq;
                }
                for (r = 0; r < 3; ++r) { /* rows p, q */
                    double apr = a[3 * p + r], aqr = a[3 * q + r];
                    a[3 * p + r] = c * apr - s * aqr;
                    a[3 * q + r] = s * apr + c * aqr;
                }
                for (r = 0; r < 3; ++r) {
                    double vrp = V[3 * r + p], vrq = V[3 * r + q];
                    V[3 * r + p] = c * vrp - s * vrq;
                    V[3 * r + q] = s * vrp + c * vrq;
                }
            }
    }
    d[0] = a[0];
    d[1] = a[4];
    d[2] = a[8];
}

/* C = A B' for 3x3 row-major blocks, accumulated when `add` */
static void mul_abt(const double *A, const double *B, double *C, int add)
{
    int r, c;
    for (r = 0; r < 3; ++r)
        for (c = 0; c < 3; ++c) {
            double v = A[3 * r] * B[3 * c] + A[3 * r + 1] * B[3 * c + 1] + A[3 * r + 2] * B[3 * c + 2];
            C[3 * r + c] = add ? C[3 * r + c] + v : v;
        }
}

/* C = A B for 3x3 row-major blocks */
static void mul_ab(const double *A, const double *B, double *C)
{
    int r, c;
    for (r = 0; r < 3; ++r)
        for (c = 0; c < 3; ++c)
            C[3 * r + c] = A[3 * r] * B[c] + A[3 * r + 1] * B[3 + c] + A[3 * r + 2] * B[6 + c];
}

/* The graph with every edge in the normal equations' pattern (the used ones weighted in). */
static void all_edges_view(const vfs_stage *S, vfs_graph *G, vfs_stage *T)
{
    *G = *S->graph;
    G->active = NULL;
    *T = *S;
    T->graph = G;
}

/* what the innovation test holds beside the factor: the selected inverse (9 values a block entry
 * of L), or the two path solves' blocks (18 a node) */
static size_t inverse_values(const vfs_normal *N, int by_solves)
{
    return by_solves ? (size_t)18 * (size_t)N->blocks : (size_t)9 * (size_t)N->S->cp[N->blocks];
}

/* analyse T's used edges' pattern and allocate the factor, admitting with it what `extra`
 * (0 none, 1 the selected inverse, 2 the path blocks) holds beside it */
static int analyse_all(vfs_normal *N, const vfs_stage *T, int gauge, const char *stage, int extra)
{
    int rc = vfs_normal_symbolic(N, T, gauge, 3);
    size_t bytes;
    if (rc != VFSLAM_OK) return rc;
    bytes = extra ? vfs_heap_array(inverse_values(N, extra == 2), sizeof(double)) : 0;
    rc = vfs_heap_admit(T, vfs_size_add(vfs_normal_predict(N), bytes), stage);
    if (rc != VFSLAM_OK) return rc;
    return vfs_normal_alloc(N, T);
}

/* the heap one analysis of T's used edges holds at its peak, with the selected inverse or not */
static int pattern_bytes(const vfs_stage *T, int gauge, int with_inverse, size_t *bytes)
{
    vfs_normal N;
    size_t mark = T->scratch->used, b;
    int rc = vfs_normal_symbolic(&N, T, gauge, 3);
    if (rc == VFSLAM_OK) {
        b = vfs_normal_predict(&N);
        if (with_inverse) {
            size_t a = inverse_values(&N, 0), c = inverse_values(&N, 1);
            b = vfs_size_add(b, vfs_heap_array(a > c ? a : c, sizeof(double)));
        }
        if (b > *bytes) *bytes = b;
    }
    vfs_normal_free(&N);
    T->scratch->used = mark;
    return rc;
}

int vfs_robust_bytes(const vfs_stage *S, int georeferenced, int robust, size_t *bytes)
{
    vfs_graph G;
    vfs_stage T;
    int rc;
    if (S->graph->node_count < 2) return VFSLAM_OK;
    /* the innovation test: the used edges' factor and its selected inverse */
    rc = pattern_bytes(S, !georeferenced, 1, bytes);
    if (rc != VFSLAM_OK || !robust) return rc;
    /* the robust polish: at most every edge in its pattern */
    all_edges_view(S, &G, &T);
    return pattern_bytes(&T, !georeferenced, 0, bytes);
}

/* Sigma += A Z A' (3x3 blocks) */
static void add_sandwich(double *Sig, const double *A, const double *Z)
{
    double T1[9];
    mul_ab(A, Z, T1);
    mul_abt(T1, A, Sig, 1);
}

/* w'(I + sign U Sigma U')^-1 w over the directions with redundancy left (w = U e) */
static double whitened_form(const double *U, const double *Sig, const double *e, double sign)
{
    double Uf[9] = {0}, US[9], M[9], w[3], d[3], V[9], sum = 0.0;
    int a, tested = 0;
    Uf[0] = U[0]; Uf[1] = U[1]; Uf[2] = U[2]; Uf[4] = U[3]; Uf[5] = U[4]; Uf[8] = U[5];
    mul_ab(Uf, Sig, US);
    mul_abt(US, Uf, M, 0);
    for (a = 0; a < 9; ++a) M[a] *= sign;
    M[0] += 1.0;
    M[4] += 1.0;
    M[8] += 1.0;
    for (a = 0; a < 3; ++a) w[a] = Uf[3 * a] * e[0] + Uf[3 * a + 1] * e[1] + Uf[3 * a + 2] * e[2];
    eigen_sym3(M, d, V);
    for (a = 0; a < 3; ++a) {
        double proj = V[a] * w[0] + V[3 + a] * w[1] + V[6 + a] * w[2];
        if (d[a] > VFS_REDUNDANCY_MIN) {
            sum += proj * proj / d[a];
            ++tested;
        }
    }
    return tested ? sum : -1.0; /* -1: a bridge, no redundancy to test */
}

/* Blocks (pa, pcol) and (pb, pcol) of H^-1 (permuted blocks) by three solves against block
 * column pcol: for the pairs outside the factor's pattern, and for a few edges without the
 * selected inverse */
static void inverse_blocks_by_solves(const vfs_normal *N, int pcol, int pa, int pb, double *col,
                                     double Za[9], double Zb[9])
{
    int c, r;
    for (c = 0; c < 3; ++c) {
        memset(col, 0, sizeof(double) * (size_t)N->n);
        col[3 * pcol + c] = 1.0;
        vfs_bchol_solve(&N->F, col);
        for (r = 0; r < 3; ++r) {
            Za[3 * r + c] = col[3 * pa + r];
            Zb[3 * r + c] = col[3 * pb + r];
        }
    }
}

int vfs_innovation_chi2(const vfs_stage *S, const vfslam_pose *pose, const uint8_t *active,
                        const uint8_t *want, int gauge, double threshold, vfs_normal *factored,
                        float *dchi2)
{
    vfs_graph G;
    vfs_stage T;
    vfs_normal N;
    uint32_t m = S->graph->edge_count, k;
    size_t mark = S->scratch->used;
    double *Zx = NULL, *col = NULL, *Ya = NULL, *Yb = NULL;
    int rc, by_solves, reused = 0;
    uint32_t wanted = 0;
    memset(&N, 0, sizeof N);
    for (k = 0; k < m; ++k) wanted += !want || want[k];
    /* a few edges (a streaming update's new closures): their blocks by solves against the
     * factor, six a pair, instead of the whole selected inverse */
    by_solves = want && wanted <= VFS_INNOVATION_BY_SOLVES;
    /* the pattern and the information of the used edges: the solution's own */
    G = *S->graph;
    G.active = active;
    T = *S;
    T.graph = &G;
    for (k = 0; k < m; ++k) dchi2[k] = (float)NAN;
    if (factored && factored->C) {
        /* the polish's last factorisation: the information of these edges at (nearly) this pose */
        N = *factored;
        memset(factored, 0, sizeof *factored);
        reused = 1;
        rc = wanted == 0 ? VFSLAM_OK
                         : vfs_heap_admit(&T, vfs_size_add(vfs_normal_predict(&N), vfs_heap_array(inverse_values(&N, by_solves),
                                                                                   sizeof(double))),
                                          "outlier test");
    } else {
        if (wanted == 0) return VFSLAM_OK;
        rc = analyse_all(&N, &T, gauge, "outlier test", by_solves ? 2 : 1);
    }
    if (wanted == 0) {
        vfs_normal_free(&N);
        S->scratch->used = mark;
        return VFSLAM_OK;
    }
    if (rc == VFSLAM_OK) {
        col = vfs_scratch_alloc(S->scratch, sizeof(double) * (size_t)(N.n ? N.n : 1));
        /* the selected inverse, or the two path solves' blocks (zeroed: they stay zero off a path) */
        Zx = by_solves ? vfs_heap_calloc(S->config, inverse_values(&N, 1), sizeof(double))
                       : vfs_heap_alloc(S->config, sizeof(double) * inverse_values(&N, 0));
        Ya = Zx;
        Yb = Zx ? Zx + 9 * (size_t)N.blocks : NULL;
        if (!col) rc = VFSLAM_ERR_SCRATCH;
        else if (!Zx) rc = VFSLAM_ERR_OUT_OF_MEMORY;
    }
    if (rc == VFSLAM_OK && !reused) {
        vfs_normal_assemble(&N, &T, pose, 0.0);
        rc = vfs_bchol_factor(&N.F, N.C, N.S);
        if (rc != VFSLAM_OK) {
            int b;
            for (b = 0; b < N.blocks; ++b)
                if (N.block_of[b] == N.F.failed_block) N.failed_block = b;
        }
    }
    if (rc == VFSLAM_OK && !by_solves) rc = vfs_bchol_selinv(&N.F, Zx);
    for (k = 0; rc == VFSLAM_OK && k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        int ci = vfs_pose_column(E->from, gauge), cj = vfs_pose_column(E->to, gauge), a, b;
        int pi = ci >= 0 ? N.block_of[ci / 3] : -1, pj = cj >= 0 ? N.block_of[cj / 3] : -1;
        double e[3], Ji[9], Jj[9], Sig[9] = {0}, Z[9], C[9];
        if (want && !want[k]) continue;
        vfs_edge_jacobians(E, pose, e, Ji, Jj);
        /* Sigma = Ji Zii Ji' + Jj Zjj Jj' + Ji Zij Jj' + (Ji Zij Jj')' */
        if (by_solves) {
            /* L^-1 on the two etree paths: Z(i, i), Z(j, j) and Z(i, j) as sums over them */
            double Zd[9];
            if (pi >= 0) {
                vfs_bchol_path_solve(&N.F, N.S->parent, pi, Ya);
                vfs_bchol_path_product(N.S->parent, pi, Ya, Ya, Zd);
                add_sandwich(Sig, Ji, Zd);
            }
            if (pj >= 0) {
                vfs_bchol_path_solve(&N.F, N.S->parent, pj, Yb);
                vfs_bchol_path_product(N.S->parent, pj, Yb, Yb, Zd);
                add_sandwich(Sig, Jj, Zd);
            }
            if (pi >= 0 && pj >= 0) vfs_bchol_path_product(N.S->parent, pi, Ya, Yb, Z);
            if (pi >= 0) vfs_bchol_path_clear(N.S->parent, pi, Ya);
            if (pj >= 0) vfs_bchol_path_clear(N.S->parent, pj, Yb);
        } else {
            if (pi >= 0) {
                (void)vfs_bchol_selinv_block(&N.F, Zx, pi, pi, Z);
                add_sandwich(Sig, Ji, Z);
            }
            if (pj >= 0) {
                (void)vfs_bchol_selinv_block(&N.F, Zx, pj, pj, Z);
                add_sandwich(Sig, Jj, Z);
            }
        }
        if (by_solves || pi < 0 || pj < 0) {
            /* Z holds Z(i, j) already (by solves), or no cross term */
        } else if (!vfs_bchol_selinv_block(&N.F, Zx, pi, pj, Z)) {
            /* an unused edge outside the pattern: cov(a - b) <= 2 cov(a) + 2 cov(b) bounds its
             * dchi2 from below; only where that bound passes is the exact block needed */
            double Sup[9], low;
            for (a = 0; a < 9; ++a) Sup[a] = 2.0 * Sig[a];
            low = whitened_form(E->sqrt_info, Sup, e, 1.0);
            if (low > threshold) {
                dchi2[k] = (float)low;
                continue;
            }
            {
                double Zd[9];
                inverse_blocks_by_solves(&N, pj, pi, pj, col, Z, Zd);
            }
        }
        if (pi >= 0 && pj >= 0) {
            double T1[9];
            mul_ab(Ji, Z, T1);
            mul_abt(T1, Jj, C, 0);
            for (a = 0; a < 3; ++a)
                for (b = 0; b < 3; ++b) Sig[3 * a + b] += C[3 * a + b] + C[3 * b + a];
        }
        dchi2[k] = (float)whitened_form(E->sqrt_info, Sig, e, active[k] ? -1.0 : 1.0);
    }
    if (Zx) vfs_heap_free(S->config, Zx);
    if (rc == VFSLAM_ERR_SCRATCH) rc = vfs_stage_fail(S, rc, "outlier test: scratch exhausted");
    else if (rc != VFSLAM_OK && rc != VFSLAM_ERR_SOLVE_MEMORY_LIMIT) rc = vfs_normal_error(&T, rc, &N, "outlier test");
    vfs_normal_free(&N);
    S->scratch->used = mark;
    return rc;
}

/* the TLS surrogate's weight at residual r2 (see the top); below VFS_GNC_WEIGHT_MIN it is 0, so
 * that the closures GNC has all but dropped add no fill to the factorisation */
static double gnc_weight(double r2, double c2, double mu)
{
    double w;
    if (r2 <= mu / (mu + 1.0) * c2) return 1.0;
    if (r2 >= (mu + 1.0) / mu * c2) return 0.0;
    w = sqrt(c2 * mu * (mu + 1.0) / r2) - mu;
    return w < VFS_GNC_WEIGHT_MIN ? 0.0 : w;
}

/* sum of w_k e_k'Omega e_k (+ GPS factors when georeferenced) and each edge's e'Omega e */
static double weighted_objective(const vfs_stage *S, const vfslam_pose *pose, const double *weight,
                                 double *r2, int gauge)
{
    uint32_t m = S->graph->edge_count, k;
    double f = 0.0;
    for (k = 0; k < m; ++k) {
        r2[k] = vfs_edge_chi2(&S->graph->edges[k], pose);
        f += weight[k] * r2[k];
    }
    return f + (gauge ? 0.0 : vfs_gps_chi2(S->graph, pose));
}

/* The odometry start: the backbone (the edges that are not candidates, between consecutive
 * keyframes) composed from `from`'s first pose; where the chain breaks, the next run starts at
 * `from`'s pose of its first keyframe. */
static int odometry_start(const vfs_stage *S, const uint8_t *candidate, const vfslam_pose *from,
                          vfslam_pose *out)
{
    uint32_t n = S->graph->node_count, m = S->graph->edge_count, k;
    size_t mark = S->scratch->used;
    uint32_t *step = vfs_scratch_alloc(S->scratch, sizeof(uint32_t) * n);
    if (!step) return VFSLAM_ERR_SCRATCH;
    for (k = 0; k < n; ++k) step[k] = VFS_NO_INDEX;
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        uint32_t lo = E->from < E->to ? E->from : E->to;
        if (!candidate[k] && (E->to == E->from + 1 || E->from == E->to + 1) && step[lo] == VFS_NO_INDEX)
            step[lo] = k;
    }
    out[0] = from[0];
    for (k = 1; k < n; ++k) {
        const vfs_edge_rec *E;
        vfslam_pose z;
        if (step[k - 1] == VFS_NO_INDEX) {
            out[k] = from[k];
            continue;
        }
        E = &S->graph->edges[step[k - 1]];
        z.x = E->dx;
        z.y = E->dy;
        z.theta = E->dtheta;
        out[k] = vfs_se2_compose(out[k - 1], E->from == k - 1 ? z : vfs_se2_inverse(z));
    }
    S->scratch->used = mark;
    return VFSLAM_OK;
}

double vfs_tls_cost(const vfs_graph *G, const vfslam_pose *pose, const uint8_t *candidate,
                    const vfs_check *checks, double c2)
{
    uint32_t k;
    double f = 0.0;
    for (k = 0; k < G->edge_count; ++k) {
        double r2 = vfs_edge_chi2(&G->edges[k], pose);
        int is_candidate = candidate ? candidate[k] != 0 : vfs_outlier_candidate(&checks[k]);
        f += is_candidate && r2 > c2 ? c2 : r2;
    }
    return f;
}

double vfs_chi2_quantile_999(double dof)
{
    double h = 2.0 / (9.0 * dof);
    return dof * pow(1.0 - h + 3.090232 * sqrt(h), 3.0); /* Wilson-Hilferty, z(0.999) */
}

int vfs_model_test_passes(const vfs_graph *G, double chi2, uint32_t used_edges, int with_gps)
{
    double dof = 3.0 * (double)used_edges + (with_gps ? 2.0 * (double)G->gps_count : 0.0) -
                 3.0 * (double)(with_gps ? G->node_count : G->node_count - 1);
    return dof < 1.0 || chi2 <= vfs_chi2_quantile_999(dof);
}

/* Does the TLS end pass the global test on its own inliers (the known ones and the candidates
 * within c2)? */
static int tls_end_consistent(const vfs_stage *S, const vfslam_pose *pose, const uint8_t *candidate,
                              double c2)
{
    uint32_t m = S->graph->edge_count, k, used = 0;
    double f = 0.0;
    for (k = 0; k < m; ++k) {
        double r2 = vfs_edge_chi2(&S->graph->edges[k], pose);
        if (candidate[k] && r2 > c2) continue;
        f += r2;
        ++used;
    }
    return vfs_model_test_passes(S->graph, f, used, 0);
}

typedef struct gnc_work {
    const vfs_stage *T;       /* the graph view whose active flags are the pattern's edges */
    vfs_graph *G;             /* T's graph: G->active == in_pattern */
    uint8_t *in_pattern;      /* the edges in N's pattern: the known inliers, candidates of weight > 0 */
    size_t pattern_mark;      /* the scratch N's analysis starts at (given back at each rebuild) */
    vfs_normal *N;
    const uint8_t *candidate;
    const uint8_t *doubted;   /* the candidates §6's cycle test rejected */
    double *weight, *r2, *dx;
    vfslam_pose *trial;
    double c2;
    double growth;            /* mu's factor an outer iteration */
    int gauge;
} gnc_work;

/* Keep N's pattern to the edges that weigh: a candidate of weight 0 adds nothing but fill (a
 * false closure joins far-apart keyframes), so the pattern is rebuilt without them once they are
 * an eighth of it, and with a candidate whose weight became positive again. */
static int fit_pattern(gnc_work *W)
{
    uint32_t m = W->T->graph->edge_count, k, zero = 0, in = 0;
    int rebuild = W->N->C == NULL;
    for (k = 0; k < m; ++k) {
        if (!W->candidate[k]) continue;
        if (W->in_pattern[k]) {
            ++in;
            zero += W->weight[k] == 0.0;
        } else if (W->weight[k] > 0.0) {
            rebuild = 1;
        }
    }
    if (!rebuild && zero * 8 <= in) return VFSLAM_OK;
    for (k = 0; k < m; ++k) W->in_pattern[k] = !W->candidate[k] || W->weight[k] > 0.0;
    vfs_normal_free(W->N);
    W->T->scratch->used = W->pattern_mark;
    return analyse_all(W->N, W->T, W->gauge, "robust polish", 0);
}

/* Up to `steps` Gauss-Newton steps on the weighted objective at W->weight, each halved while it
 * does not lower it; stops early once a step gains less than 1e-3 relative.  *gain: the last
 * step's decrease, *f: the objective before it. */
static int gnc_steps(gnc_work *W, vfslam_pose *pose, vfslam_solve_stats *st, int steps, double *gain,
                     double *f_before)
{
    const vfs_stage *S = W->T;
    uint32_t n = S->graph->node_count, k;
    int inner, halvings, rc;
    *gain = 0.0;
    *f_before = 0.0;
    for (inner = 0; inner < steps; ++inner) {
        double f, f_trial = 0.0, step = 1.0;
        f = weighted_objective(S, pose, W->weight, W->r2, W->gauge);
        *f_before = f;
        vfs_normal_assemble(W->N, S, pose, 0.0);
        rc = vfs_normal_solve(W->N, W->dx);
        if (rc != VFSLAM_OK) return rc;
        if (W->N->bytes > st->qr_bytes) st->qr_bytes = W->N->bytes;
        st->iterations++;
        for (halvings = 0; halvings < 8; ++halvings, step *= 0.5) {
            memcpy(W->trial, pose, sizeof(vfslam_pose) * n);
            for (k = W->gauge ? 1 : 0; k < n; ++k) {
                int c = vfs_pose_column(k, W->gauge);
                W->trial[k].x += step * W->dx[c];
                W->trial[k].y += step * W->dx[c + 1];
                W->trial[k].theta = vfs_wrap_angle(W->trial[k].theta + step * W->dx[c + 2]);
            }
            f_trial = weighted_objective(S, W->trial, W->weight, W->r2, W->gauge);
            if (isfinite(f_trial) && f_trial <= f) break;
        }
        if (halvings == 8) { /* no descent: W->r2 back to pose's */
            (void)weighted_objective(S, pose, W->weight, W->r2, W->gauge);
            *gain = 0.0;
            break;
        }
        memcpy(pose, W->trial, sizeof(vfslam_pose) * n);
        *gain = f - f_trial;
        if (*gain <= 1e-3 * (f > 1.0 ? f : 1.0)) break;
    }
    return VFSLAM_OK;
}

/* One GNC run from `pose` (moved to its end) */
static int gnc_run(gnc_work *W, vfslam_pose *pose, vfslam_solve_stats *st)
{
    const vfs_stage *S = W->T;
    uint32_t m = S->graph->edge_count, k;
    double mu, r2max = 0.0, f;
    int outer, rc = VFSLAM_OK;
    for (k = 0; k < m; ++k) W->weight[k] = 1.0;
    (void)weighted_objective(S, pose, W->weight, W->r2, W->gauge);
    for (k = 0; k < m; ++k)
        if (W->candidate[k] && W->r2[k] > r2max) r2max = W->r2[k];
    mu = r2max > W->c2 ? W->c2 / (2.0 * r2max - W->c2) : 1e6;
    for (outer = 0; outer < VFS_GNC_MAX_OUTER; ++outer) {
        int binary = 1;
        double change = 0.0;
        for (k = 0; k < m; ++k) {
            if (!W->candidate[k]) continue;
            W->weight[k] = gnc_weight(W->r2[k], W->c2, mu);
            if (W->weight[k] > 0.0 && W->weight[k] < 1.0) binary = 0;
        }
        rc = fit_pattern(W);
        if (rc != VFSLAM_OK) return rc;
        W->N->weight = W->weight;
        rc = gnc_steps(W, pose, st, VFS_GNC_INNER, &change, &f);
        if (rc != VFSLAM_OK) return rc;
        if (binary && change <= S->config->gn_relative_tolerance * (f > 1.0 ? f : 1.0)) break;
        mu *= W->growth;
    }
    return rc;
}

int vfs_robust_polish(const vfs_stage *S, vfslam_pose *pose, const uint8_t *candidate,
                      const uint8_t *doubted, uint8_t *inlier, int gauge, vfslam_solve_stats *st)
{
    vfs_graph G;
    vfs_stage T;
    vfs_normal N;
    gnc_work W;
    uint32_t n = S->graph->node_count, m = S->graph->edge_count, k;
    size_t mark = S->scratch->used;
    int cols = gauge ? 3 * (int)(n - 1) : 3 * (int)n, rc;
    double r2max = 0.0, best_cost = 0.0;
    int run;
    vfslam_pose *odometry = vfs_scratch_alloc(S->scratch, sizeof(vfslam_pose) * n);
    vfslam_pose *trial = vfs_scratch_alloc(S->scratch, sizeof(vfslam_pose) * n);
    vfslam_pose *best = vfs_scratch_alloc(S->scratch, sizeof(vfslam_pose) * n);
    W.weight = vfs_scratch_alloc(S->scratch, sizeof(double) * (m ? m : 1));
    W.r2 = vfs_scratch_alloc(S->scratch, sizeof(double) * (m ? m : 1));
    W.dx = vfs_scratch_alloc(S->scratch, sizeof(double) * (size_t)(cols ? cols : 1));
    W.trial = vfs_scratch_alloc(S->scratch, sizeof(vfslam_pose) * n);
    W.in_pattern = vfs_scratch_alloc(S->scratch, m ? m : 1);
    memset(&N, 0, sizeof N);
    if (!odometry || !trial || !best || !W.weight || !W.r2 || !W.dx || !W.trial || !W.in_pattern) {
        S->scratch->used = mark;
        return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "robust polish: scratch exhausted");
    }
    for (k = 0; k < m; ++k) inlier[k] = 1;
    for (k = 0; k < m; ++k) W.weight[k] = 1.0;
    (void)weighted_objective(S, pose, W.weight, W.r2, gauge);
    for (k = 0; k < m; ++k)
        if (candidate[k] && W.r2[k] > r2max) r2max = W.r2[k];
    W.c2 = S->config->outlier_chi2_reject;
    if (cols == 0 || r2max <= W.c2) { /* every candidate within the TLS threshold already */
        S->scratch->used = mark;
        return VFSLAM_OK;
    }
    all_edges_view(S, &G, &T);
    G.active = W.in_pattern;
    W.T = &T;
    W.G = &G;
    W.N = &N;
    W.candidate = candidate;
    W.doubted = doubted;
    W.gauge = gauge;
    W.pattern_mark = S->scratch->used;
    rc = VFSLAM_OK;
    /* GNC from the odometry alone, which no closure has bent.  While the best end fails the
     * global test on its own inliers (GNC is local: the odometry drifted too far for its path, or
     * mu grew too fast for the map to follow), once more from the solution of the cycle test's
     * accepted set, then both again with mu growing slower; the end of lowest TLS cost wins */
    if (rc == VFSLAM_OK) rc = odometry_start(&T, candidate, pose, odometry);
    for (run = 0; rc == VFSLAM_OK && run < 4; ++run) {
        double cost;
        memcpy(trial, run % 2 == 0 ? odometry : pose, sizeof(vfslam_pose) * n);
        W.growth = run < 2 ? VFS_GNC_MU_GROWTH : VFS_GNC_MU_GROWTH_SLOW;
        rc = gnc_run(&W, trial, st);
        if (rc != VFSLAM_OK) break;
        cost = vfs_tls_cost(T.graph, trial, candidate, NULL, W.c2);
        if (run == 0 || cost < best_cost) {
            best_cost = cost;
            memcpy(best, trial, sizeof(vfslam_pose) * n);
        }
        if (tls_end_consistent(&T, best, candidate, W.c2)) break;
    }
    if (rc == VFSLAM_OK) memcpy(pose, best, sizeof(vfslam_pose) * n);
    for (k = 0; rc == VFSLAM_OK && k < m; ++k) {
        if (candidate[k]) inlier[k] = vfs_edge_chi2(&T.graph->edges[k], pose) <= W.c2;
    }
    if (rc == VFSLAM_ERR_SCRATCH) rc = vfs_stage_fail(S, rc, "robust polish: scratch exhausted");
    else if (rc != VFSLAM_OK && rc != VFSLAM_ERR_SOLVE_MEMORY_LIMIT) rc = vfs_normal_error(&T, rc, &N, "robust polish");
    vfs_normal_free(&N);
    S->scratch->used = mark;
    return rc;
}
