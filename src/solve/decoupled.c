/*
 * §8.2 decoupled frames.  First the axes u_i = p_ix - p_i alone: u_j = e^{i theta_ij} u_i with
 * u_1 = 1 (one complex unknown a node, weighted by the heading variance), normalised to headings.
 * Then, with the headings fixed, the metric positions p_j - p_i = u_i t_ij with p_1 = 0, whitened
 * by the translational information rotated into the global frame.  No scale is left to recover.
 */
#include <complex.h>
#include <math.h>

#include "core/se2.h"
#include "post/post.h"
#include "solve/solve.h"

/* Both stages are one factorise-and-solve with the configured backend. */
static int solve_once(struct vfslam *slam, vfs_rsys *sys, double *x, vfslam_solve_stats *st,
                      int per_node, const char *stage)
{
    return vfs_lsq_solve_once(slam, sys, slam->config.linear_solver == VFSLAM_LINEAR_CHOLESKY, x, st,
                              per_node, stage);
}

static int solve_axes(struct vfslam *slam, double *theta, vfslam_solve_stats *st)
{
    uint32_t n = slam->node_count, m = slam->edge_count, k;
    int cols = 2 * (int)(n - 1), rc;
    vfs_rsys sys;
    double *x;
    rc = vfs_rsys_init(&sys, &slam->scratch, 2 * (int)m, cols, 8 * (int)m, 1);
    x = vfs_scratch_alloc(&slam->scratch, sizeof(double) * (size_t)(cols > 0 ? cols : 1));
    if (rc != VFSLAM_OK || !x) return vfs_fail(slam, VFSLAM_ERR_CAPACITY, "axes: scratch exhausted");
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &slam->edges[k];
        double c = cos(E->dtheta), s = sin(E->dtheta);
        /* residual i e^{i theta} u_i dtheta: isotropic with the heading's variance */
        double w = slam->config.weighting == VFSLAM_WEIGHTS_COVARIANCE ? 1.0 / sqrt(E->cov[5])
                                                                       : 1.0 / sqrt(E->sigma2_scalar);
        int row, crow;
        double *rhs = vfs_rsys_rhs(&sys, 0);
        if (!vfs_edge_used(slam, k)) continue;
        row = vfs_rsys_new_row(&sys);
        crow = row / 2;
        (void)vfs_rsys_new_row(&sys);
        /* u_j - e^{i theta_ij} u_i = 0; the gauge u_1 = 1 moves to the right-hand side */
        if (E->from == 0) { rhs[row] += w * c; rhs[row + 1] += w * s; }
        if (E->to == 0) { rhs[row] -= w; }
        if (E->from != 0) vfs_rsys_add_complex(&sys, crow, (int)E->from - 1, -c, -s, w);
        if (E->to != 0) vfs_rsys_add_complex(&sys, crow, (int)E->to - 1, 1.0, 0.0, w);
    }
    rc = solve_once(slam, &sys, x, st, 2, "axes");
    if (rc != VFSLAM_OK) return rc;
    theta[0] = 0.0;
    for (k = 1; k < n; ++k) {
        double ur = x[2 * (k - 1)], ui = x[2 * (k - 1) + 1];
        /* normalising a vanishing axis would pick an arbitrary heading */
        if (!(hypot(ur, ui) > 1e-12) || !isfinite(ur) || !isfinite(ui))
            return vfs_fail(slam, VFSLAM_ERR_NUMERICAL, "axes: the axis of node %lld vanished",
                            (long long)slam->node_ids[k]);
        theta[k] = atan2(ui, ur);
    }
    return VFSLAM_OK;
}

/*
 * The normalised chordal axes are not the maximum-likelihood headings: averaging unit complex
 * numbers around a noisy loop shrinks and bends them.  With the wrapping now fixed by the chordal
 * estimate, the heading problem theta_j - theta_i = dtheta_ij is linear; one weighted solve of it
 * (the heading part of the g2o objective, one real unknown a node) brings the headings to its
 * optimum.  LAGO does the same step with a spanning tree to choose the wrapping.
 */
static int refine_headings(struct vfslam *slam, double *theta, vfslam_solve_stats *st)
{
    uint32_t n = slam->node_count, m = slam->edge_count, k;
    int cols = (int)(n - 1), rc;
    vfs_rsys sys;
    double *x;
    size_t mark = slam->scratch.used;
    rc = vfs_rsys_init(&sys, &slam->scratch, (int)m, cols, 2 * (int)m, 1);
    x = vfs_scratch_alloc(&slam->scratch, sizeof(double) * (size_t)(cols > 0 ? cols : 1));
    if (rc != VFSLAM_OK || !x) return vfs_fail(slam, VFSLAM_ERR_CAPACITY, "headings: scratch exhausted");
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &slam->edges[k];
        double w = slam->config.weighting == VFSLAM_WEIGHTS_COVARIANCE ? 1.0 / sqrt(E->cov[5])
                                                                       : 1.0 / sqrt(E->sigma2_scalar);
        int row;
        if (!vfs_edge_used(slam, k)) continue;
        row = vfs_rsys_new_row(&sys);
        /* w (d_j - d_i) = w wrap(dtheta_ij - (theta_j - theta_i)) */
        vfs_rsys_rhs(&sys, 0)[row] = w * vfs_wrap_angle(E->dtheta - (theta[E->to] - theta[E->from]));
        if (E->from != 0) vfs_rsys_add(&sys, row, (int)E->from - 1, -w);
        if (E->to != 0) vfs_rsys_add(&sys, row, (int)E->to - 1, w);
    }
    rc = solve_once(slam, &sys, x, st, 1, "headings");
    if (rc == VFSLAM_OK)
        for (k = 1; k < n; ++k) theta[k] = vfs_wrap_angle(theta[k] + x[k - 1]);
    slam->scratch.used = mark;
    return rc;
}

/* upper L with L'L = R Omega_tt R', Omega_tt = (Sigma_tt)^-1, R the rotation by theta */
static void global_translation_whitener(const vfs_edge_rec *E, double theta, double L[3])
{
    double s00 = E->cov[0], s01 = E->cov[1], s11 = E->cov[3];
    double det = s00 * s11 - s01 * s01;
    double o00 = s11 / det, o01 = -s01 / det, o11 = s00 / det;
    double c = cos(theta), s = sin(theta);
    /* G = R O R' */
    double a00 = c * o00 - s * o01, a01 = c * o01 - s * o11;
    double a10 = s * o00 + c * o01, a11 = s * o01 + c * o11;
    double g00 = a00 * c - a01 * s, g01 = a00 * s + a01 * c, g11 = a10 * s + a11 * c;
    L[0] = sqrt(g00);
    L[1] = g01 / L[0];
    L[2] = sqrt(fmax(g11 - L[1] * L[1], 0.0));
}

/* unknown column of node k's x (y is the next one); -1 for the gauge node */
static int position_column(uint32_t k, int gauge)
{
    return gauge ? 2 * ((int)k - 1) : 2 * (int)k;
}

/*
 * Metric positions with the headings fixed.  gauge: p_1 = 0 (headings in the gauge frame); or,
 * with GPS, no gauge: the headings are already in east/north and each fix adds the two rows
 * (p_i - g) / sigma, which pin position and, through the odometry, nothing else.
 */
static int solve_positions(struct vfslam *slam, const double *theta, vfslam_pose *pose,
                           vfslam_solve_stats *st, int gauge)
{
    uint32_t n = slam->node_count, m = slam->edge_count, g = gauge ? 0 : slam->gps_count, k;
    int cols = gauge ? 2 * (int)(n - 1) : 2 * (int)n, rc, a;
    vfs_rsys sys;
    double *x;
    size_t mark = slam->scratch.used;
    rc = vfs_rsys_init(&sys, &slam->scratch, 2 * (int)(m + g), cols, 8 * (int)m + 2 * (int)g, 1);
    x = vfs_scratch_alloc(&slam->scratch, sizeof(double) * (size_t)(cols > 0 ? cols : 1));
    if (rc != VFSLAM_OK || !x) return vfs_fail(slam, VFSLAM_ERR_CAPACITY, "positions: scratch exhausted");
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &slam->edges[k];
        double ti = theta[E->from], c = cos(ti), s = sin(ti);
        double gx = c * E->dx - s * E->dy, gy = s * E->dx + c * E->dy; /* u_i t_ij */
        double L[3], Lrow[2][2];
        int row;
        double *rhs = vfs_rsys_rhs(&sys, 0);
        if (!vfs_edge_used(slam, k)) continue;
        row = vfs_rsys_new_row(&sys);
        (void)vfs_rsys_new_row(&sys);
        if (slam->config.weighting == VFSLAM_WEIGHTS_COVARIANCE) {
            global_translation_whitener(E, ti, L);
        } else {
            L[0] = L[2] = 1.0 / sqrt(E->sigma2_scalar);
            L[1] = 0.0;
        }
        Lrow[0][0] = L[0]; Lrow[0][1] = L[1];
        Lrow[1][0] = 0.0;  Lrow[1][1] = L[2];
        /* L (p_j - p_i) = L u_i t_ij, rows in order so each column's rows stay sorted */
        for (a = 0; a < 2; ++a) {
            rhs[row + a] = Lrow[a][0] * gx + Lrow[a][1] * gy;
            if (!gauge || E->from != 0) {
                vfs_rsys_add(&sys, row + a, position_column(E->from, gauge), -Lrow[a][0]);
                vfs_rsys_add(&sys, row + a, position_column(E->from, gauge) + 1, -Lrow[a][1]);
            }
            if (!gauge || E->to != 0) {
                vfs_rsys_add(&sys, row + a, position_column(E->to, gauge), Lrow[a][0]);
                vfs_rsys_add(&sys, row + a, position_column(E->to, gauge) + 1, Lrow[a][1]);
            }
        }
    }
    for (k = 0; k < g; ++k) {
        const vfs_gps_rec *G = &slam->gps[k];
        double w = 1.0 / G->std_m;
        int row = vfs_rsys_new_row(&sys);
        (void)vfs_rsys_new_row(&sys);
        vfs_rsys_add(&sys, row, position_column(G->node, 0), w);
        vfs_rsys_add(&sys, row + 1, position_column(G->node, 0) + 1, w);
        vfs_rsys_rhs(&sys, 0)[row] = w * G->east_m;
        vfs_rsys_rhs(&sys, 0)[row + 1] = w * G->north_m;
    }
    rc = solve_once(slam, &sys, x, st, 2, "positions");
    if (rc != VFSLAM_OK) return rc;
    for (k = 0; k < n; ++k) {
        int c = position_column(k, gauge);
        pose[k].x = c < 0 ? 0.0 : x[c];
        pose[k].y = c < 0 ? 0.0 : x[c + 1];
        pose[k].theta = theta[k];
        if (!isfinite(pose[k].x) || !isfinite(pose[k].y))
            return vfs_fail(slam, VFSLAM_ERR_NUMERICAL, "positions: node %lld came out non-finite",
                            (long long)slam->node_ids[k]);
    }
    slam->scratch.used = mark;
    return VFSLAM_OK;
}

int vfs_solve_decoupled(struct vfslam *slam, vfslam_pose *pose, vfslam_solve_stats *st)
{
    double *theta = vfs_scratch_alloc(&slam->scratch, sizeof(double) * slam->node_count);
    int rc;
    if (!theta) return vfs_fail(slam, VFSLAM_ERR_CAPACITY, "decoupled: scratch exhausted");
    uint32_t k;
    rc = solve_axes(slam, theta, st);
    if (rc == VFSLAM_OK) rc = refine_headings(slam, theta, st);
    if (rc == VFSLAM_OK) rc = solve_positions(slam, theta, pose, st, 1);
    if (rc == VFSLAM_OK && vfs_gps_usable(slam)) {
        /* §5 beyond the paper: turn the gauge-frame headings into east/north with a rigid fit of
         * the map to the fixes, then solve the positions again anchored by the fixes themselves */
        vfs_georef T;
        rc = vfs_fit_georef(slam, pose, 0, &T);
        if (rc != VFSLAM_OK) return vfs_fail(slam, rc, "decoupled: GPS fit failed");
        for (k = 0; k < slam->node_count; ++k) theta[k] = vfs_wrap_angle(theta[k] + T.rotation);
        rc = solve_positions(slam, theta, pose, st, 0);
        if (rc == VFSLAM_OK) st->georeferenced = 1;
    }
    return rc;
}
