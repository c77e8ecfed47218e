/*
 * §4 "procedure 7 without GPS": the paper's joint least-squares solve over the virtual nodes.
 * Gauge: p_1 = 0, p_1x = rho, p_1y = i rho with rho symbolic, so the solution is linear in rho
 * (every equation is homogeneous, the GPS triangles too: the affine form's constant column is
 * zero): one factorisation, one right-hand side (the rho column).  Then rho from the quartic
 * J1 + J2, and the headings by §7's registration.
 */
#include <complex.h>
#include <math.h>

#include "equations/equations.h"
#include "equations/gps.h"
#include "post/post.h"
#include "solve/plan.h"
#include "solve/solve.h"
#include "solve/stage.h"

#include "core/heap.h"

/* §2 procedure 4: the node from its virtual nodes, p_i = (p_iy - i p_ix) / (1 - i) */
#define NODE_OF(vy, vx) (((vy) - I * (vx)) / (1.0 - I))

/* The joint system over the virtual nodes (and the GPS triangles), compressed: its pattern
 * depends on the edges alone.  An edge's equation has at most 10 real nonzeros (p_iy's
 * coefficient is exactly 1: 2; -w and w - 1: 4 each; a degenerate one 2 + 2), 20 an edge; a GPS
 * triangle 24 (three nodes' two virtual nodes, complex) (VFS_SEED_NNZ_*, solve/plan.c). */
static int seed_system(const vfs_stage *S, vfs_rsys *sys)
{
    uint32_t m = S->graph->edge_count, n = S->graph->node_count, k;
    int cols = 4 * (int)(n - 1), rc, v, t, tri_cap;
    /* §5: each GPS triangle adds one complex row with up to six virtual-node coefficients */
    tri_cap = (int)vfs_gps_max_triangles(S);
    rc = vfs_rsys_init(sys, S->scratch, 4 * (int)m + 2 * tri_cap, cols,
                       VFS_SEED_NNZ_PER_EDGE * (int)m + VFS_SEED_NNZ_PER_TRIANGLE * tri_cap, 1);
    if (rc != VFSLAM_OK) return vfs_stage_fail(S, rc, "seed: solve scratch exhausted");
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        vfs_ctriplet T[VFS_TRIPLETS_PER_EDGE];
        if (!vfs_graph_edge_used(S->graph, k)) continue;
        /* §2's coefficients, derived again from the measurement (the arena keeps none) */
        vfs_edge_triplets(E, k, S->config->eps_thres, T);
        for (v = 0; v < VFS_EQ_PER_EDGE; ++v) {
            double w = vfs_equation_weight(S->config->weighting, E, v);
            int re_row = vfs_rsys_new_row(sys), crow = re_row / 2;
            double complex fixed = 0.0;
            (void)vfs_rsys_new_row(sys);
            for (t = 0; t < VFS_TRIPLETS_PER_EQ; ++t) {
                const vfs_ctriplet *c = &T[v * VFS_TRIPLETS_PER_EQ + t];
                if (c->col == VFS_NO_INDEX) continue;
                if (c->col < 2) {
                    /* the gauge node's virtual nodes: p_1x = rho, p_1y = i rho */
                    fixed += (c->re + I * c->im) * (c->col == 0 ? 1.0 : I);
                } else {
                    vfs_rsys_add_complex(sys, crow, (int)c->col - 2, c->re, c->im, w);
                }
            }
            vfs_rsys_rhs(sys, 0)[re_row] = -w * creal(fixed);
            vfs_rsys_rhs(sys, 0)[re_row + 1] = -w * cimag(fixed);
        }
    }
    (void)vfs_gps_add_triangles(S, sys);
    if (sys->overflow) return vfs_stage_fail(S, VFSLAM_ERR_NUMERICAL, "seed: system larger than planned");
    return VFSLAM_OK;
}

int vfs_seed_bytes(const vfs_stage *S, size_t *bytes)
{
    vfs_rsys sys;
    size_t mark = S->scratch->used;
    int rc = seed_system(S, &sys);
    if (rc == VFSLAM_OK) rc = vfs_lsq_bytes_once(S, &sys, 0, 4, bytes);
    S->scratch->used = mark;
    return rc;
}

int vfs_solve_seed(const vfs_stage *S, vfslam_pose *pose, vfslam_solve_stats *st)
{
    vfs_scratch *sc = S->scratch;
    uint32_t n = S->graph->node_count, m = S->graph->edge_count, k;
    int cols = 4 * (int)(n - 1), rc;
    vfs_rsys sys;
    vfs_lsq qr;
    double *x_rho, *theta, rho;
    double complex *p, *px, *py, *bx, *by, *acc;
    vfs_quartic J = {{0, 0, 0, 0, 0}};
    size_t above;

    /* the solution first: the system and the analysis' scratch above it are dead once it is
     * solved, and the per-node arrays below take their place */
    x_rho = vfs_scratch_alloc(sc, sizeof(double) * (size_t)(cols > 0 ? cols : 1));
    if (!x_rho) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "seed: solve scratch exhausted");
    above = sc->used;
    rc = seed_system(S, &sys);
    if (rc != VFSLAM_OK) return rc;

    /* the paper's solver: QR always (squaring this system would square its condition) */
    rc = vfs_lsq_analyze(&qr, 0, &sys, 4, sc, S->config);
    if (rc == VFSLAM_OK && (rc = vfs_heap_admit(S, vfs_lsq_predict(&qr, &sys), "seed")) != VFSLAM_OK) {
        vfs_lsq_free(&qr);
        return rc;
    }
    if (rc == VFSLAM_OK) rc = vfs_lsq_factor_solve(&qr, &sys, x_rho);
    if (rc != VFSLAM_OK) {
        rc = vfs_lsq_error(S, rc, &qr, 4, "seed");
        vfs_lsq_free(&qr);
        return rc;
    }
    vfs_note_lsq(st, &qr);
    vfs_lsq_free(&qr);
    sc->used = above;
    p = vfs_scratch_alloc(sc, sizeof(double complex) * n);
    px = vfs_scratch_alloc(sc, sizeof(double complex) * n);
    py = vfs_scratch_alloc(sc, sizeof(double complex) * n);
    bx = vfs_scratch_alloc(sc, sizeof(double complex) * n);
    by = vfs_scratch_alloc(sc, sizeof(double complex) * n);
    acc = vfs_scratch_alloc(sc, sizeof(double complex) * n);
    theta = vfs_scratch_alloc(sc, sizeof(double) * n);
    if (!p || !px || !py || !bx || !by || !acc || !theta)
        return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "seed: solve scratch exhausted");

    /* every virtual node as alpha rho + beta (px, py: alpha; bx, by: beta, zero: the equations
     * are homogeneous; kept for the general affine form of §4) */
    for (k = 0; k < n; ++k) {
        if (k == 0) {
            px[k] = 1.0; py[k] = I; bx[k] = 0.0; by[k] = 0.0;
        } else {
            size_t c = 4 * (size_t)(k - 1);
            px[k] = x_rho[c] + I * x_rho[c + 1];
            py[k] = x_rho[c + 2] + I * x_rho[c + 3];
            bx[k] = 0.0;
            by[k] = 0.0;
        }
    }
    /* §4: J = J1 + J2, each |z(rho)|^2 with z affine in rho; p_i = (p_iy - i p_ix) / (1 - i) */
    for (k = 0; k < n; ++k) {
        double complex an = NODE_OF(py[k], px[k]), bn = NODE_OF(by[k], bx[k]);
        vfs_quartic_add_term(&J, an - px[k], bn - bx[k], 1.0);
        vfs_quartic_add_term(&J, an - py[k], bn - by[k], 1.0);
    }
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        uint32_t i = E->from, j = E->to;
        if (!vfs_graph_edge_used(S->graph, k)) continue;
        vfs_quartic_add_term(&J, NODE_OF(py[i], px[i]) - NODE_OF(py[j], px[j]),
                             NODE_OF(by[i], bx[i]) - NODE_OF(by[j], bx[j]),
                             E->dx * E->dx + E->dy * E->dy);
    }
    rc = vfs_quartic_argmin(&J, &rho);
    if (rc != VFSLAM_OK) return vfs_stage_fail(S, rc, "seed: the scale quartic has no positive minimum");
    if (vfs_gps_usable(S->graph, S->config->gps_eps_m)) {
        /* beyond §5: GPS measures the scale directly; the quartic only balances unit axes
         * against edge lengths.  Fit the rho = 1 map to the fixes and take its scale. */
        vfs_georef T;
        for (k = 0; k < n; ++k) {
            double complex q = NODE_OF(py[k] + by[k], px[k] + bx[k]);
            pose[k].x = creal(q);
            pose[k].y = cimag(q);
        }
        if (vfs_fit_georef(S->graph, S->config->gps_eps_m, pose, 1, &T) == VFSLAM_OK && T.scale > 0.0)
            rho = T.scale;
    }
    for (k = 0; k < n; ++k) {
        px[k] = px[k] * rho + bx[k];
        py[k] = py[k] * rho + by[k];
        p[k] = NODE_OF(py[k], px[k]);
    }
    st->scale = rho;
    /* §7: headings by registration */
    vfs_frame_headings(S->graph, p, px, py, acc, theta);
    for (k = 0; k < n; ++k) {
        pose[k].x = creal(p[k]);
        pose[k].y = cimag(p[k]);
        pose[k].theta = theta[k];
        if (!isfinite(pose[k].x) || !isfinite(pose[k].y) || !isfinite(pose[k].theta))
            return vfs_stage_fail(S, VFSLAM_ERR_NUMERICAL, "seed: node %lld came out non-finite",
                                  (long long)S->graph->node_ids[k]);
    }
    return VFSLAM_OK;
}
