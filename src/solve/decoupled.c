/*
 * §8.2 decoupled frames.  First the axes u_i = p_ix - p_i alone: u_j = e^{i theta_ij} u_i with
 * u_1 = 1 (one complex unknown a node, weighted by the heading variance), normalised to headings,
 * and a linear refinement of the headings.  Then the metric poses, p_1 = 0: positions alone with
 * the headings fixed, and positions with heading corrections jointly (LAGO's linear step), the
 * lower objective kept (DESIGN.md "decoupled").  No scale is left to recover.
 */
#include <complex.h>
#include <math.h>
#include <string.h>

#include "core/se2.h"
#include "equations/equations.h"
#include "post/post.h"
#include "solve/normal_equations.h"
#include "solve/solve.h"
#include "solve/stage.h"

/* Both stages are one factorise-and-solve with the configured backend. */
static int solve_once(const vfs_stage *S, vfs_rsys *sys, double *x, vfslam_solve_stats *st,
                      int per_node, const char *stage)
{
    return vfs_lsq_solve_once(S, sys, S->config->linear_solver == VFSLAM_LINEAR_CHOLESKY, x, st,
                              per_node, stage);
}

/* the axes' system u_j - e^{i theta_ij} u_i = 0 (its pattern depends on the edges alone) */
static int axes_system(const vfs_stage *S, vfs_rsys *sys_out)
{
    uint32_t n = S->graph->node_count, m = S->graph->edge_count, k;
    int cols = 2 * (int)(n - 1), rc;
    vfs_rsys sys;
    rc = vfs_rsys_init(&sys, S->scratch, 2 * (int)m, cols, 8 * (int)m, 1);
    if (rc != VFSLAM_OK) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "axes: scratch exhausted");
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        double c = cos(E->dtheta), s = sin(E->dtheta);
        /* residual i e^{i theta} u_i dtheta: isotropic with the heading's variance */
        double w = S->config->weighting == VFSLAM_WEIGHTS_COVARIANCE ? 1.0 / sqrt(vfs_edge_heading_variance(E))
                                                                       : 1.0 / sqrt(E->sigma2_scalar);
        int row, crow;
        double *rhs = vfs_rsys_rhs(&sys, 0);
        if (!vfs_graph_edge_used(S->graph, k)) continue;
        row = vfs_rsys_new_row(&sys);
        crow = row / 2;
        (void)vfs_rsys_new_row(&sys);
        /* u_j - e^{i theta_ij} u_i = 0; the gauge u_1 = 1 moves to the right-hand side */
        if (E->from == 0) { rhs[row] += w * c; rhs[row + 1] += w * s; }
        if (E->to == 0) { rhs[row] -= w; }
        if (E->from != 0) vfs_rsys_add_complex(&sys, crow, (int)E->from - 1, -c, -s, w);
        if (E->to != 0) vfs_rsys_add_complex(&sys, crow, (int)E->to - 1, 1.0, 0.0, w);
    }
    *sys_out = sys;
    return VFSLAM_OK;
}

static int solve_axes(const vfs_stage *S, double *theta, vfslam_solve_stats *st)
{
    uint32_t n = S->graph->node_count, k;
    int cols = 2 * (int)(n - 1), rc;
    vfs_rsys sys;
    double *x;
    size_t mark = S->scratch->used; /* the system is dead once theta is out: the next stages reuse it */
    rc = axes_system(S, &sys);
    if (rc != VFSLAM_OK) return rc;
    x = vfs_scratch_alloc(S->scratch, sizeof(double) * (size_t)(cols > 0 ? cols : 1));
    if (!x) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "axes: scratch exhausted");
    rc = solve_once(S, &sys, x, st, 2, "axes");
    if (rc != VFSLAM_OK) return rc;
    theta[0] = 0.0;
    for (k = 1; k < n; ++k) {
        double ur = x[2 * (k - 1)], ui = x[2 * (k - 1) + 1];
        /* normalising a vanishing axis would pick an arbitrary heading */
        if (!(hypot(ur, ui) > 1e-12) || !isfinite(ur) || !isfinite(ui))
            return vfs_stage_fail(S, VFSLAM_ERR_NUMERICAL, "axes: the axis of node %lld vanished",
                                  (long long)S->graph->node_ids[k]);
        theta[k] = atan2(ui, ur);
    }
    S->scratch->used = mark;
    return VFSLAM_OK;
}

/*
 * The normalised chordal axes are not the maximum-likelihood headings: averaging unit complex
 * numbers around a noisy loop shrinks and bends them.  With the wrapping now fixed by the chordal
 * estimate, the heading problem theta_j - theta_i = dtheta_ij is linear; one weighted solve of it
 * (the heading part of the g2o objective, one real unknown a node) brings the headings to its
 * optimum.  LAGO does the same step with a spanning tree to choose the wrapping.
 */
static int headings_system(const vfs_stage *S, const double *theta, vfs_rsys *sys_out)
{
    uint32_t n = S->graph->node_count, m = S->graph->edge_count, k;
    int cols = (int)(n - 1), rc;
    vfs_rsys sys;
    rc = vfs_rsys_init(&sys, S->scratch, (int)m, cols, 2 * (int)m, 1);
    if (rc != VFSLAM_OK) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "headings: scratch exhausted");
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        double w = S->config->weighting == VFSLAM_WEIGHTS_COVARIANCE ? 1.0 / sqrt(vfs_edge_heading_variance(E))
                                                                       : 1.0 / sqrt(E->sigma2_scalar);
        int row;
        if (!vfs_graph_edge_used(S->graph, k)) continue;
        row = vfs_rsys_new_row(&sys);
        /* w (d_j - d_i) = w wrap(dtheta_ij - (theta_j - theta_i)) */
        vfs_rsys_rhs(&sys, 0)[row] = w * vfs_wrap_angle(E->dtheta - (theta[E->to] - theta[E->from]));
        if (E->from != 0) vfs_rsys_add(&sys, row, (int)E->from - 1, -w);
        if (E->to != 0) vfs_rsys_add(&sys, row, (int)E->to - 1, w);
    }
    *sys_out = sys;
    return VFSLAM_OK;
}

static int refine_headings(const vfs_stage *S, double *theta, vfslam_solve_stats *st)
{
    uint32_t n = S->graph->node_count, k;
    int cols = (int)(n - 1), rc;
    vfs_rsys sys;
    double *x;
    size_t mark = S->scratch->used;
    rc = headings_system(S, theta, &sys);
    if (rc != VFSLAM_OK) return rc;
    x = vfs_scratch_alloc(S->scratch, sizeof(double) * (size_t)(cols > 0 ? cols : 1));
    if (!x) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "headings: scratch exhausted");
    rc = solve_once(S, &sys, x, st, 1, "headings");
    if (rc == VFSLAM_OK)
        for (k = 1; k < n; ++k) theta[k] = vfs_wrap_angle(theta[k] + x[k - 1]);
    S->scratch->used = mark;
    return rc;
}

/*
 * Whitening of one edge's global-frame residual (p_j - p_i - R(theta_i) t_ij, heading) at the
 * headings theta, rows W.  joint: g2o's error is e = B r with B = diag(R(-(theta_i +
 * dtheta_ij)), 1) (its translation lives in the frame of the measurement's end), so W = U B with
 * U'U = Omega.  Positions alone: the upper 2x2 L with L'L = R Omega_tt R', Omega_tt the inverse
 * of the marginal translational covariance (in i's frame) and R the rotation by theta_i.  The §3
 * scalar weighting: one 1/sigma on every row.
 */
static void global_whitener(const vfs_stage *S, const vfs_edge_rec *E, double theta_i,
                            int joint, double W[3][3])
{
    memset(W, 0, sizeof(double[3][3]));
    if (S->config->weighting != VFSLAM_WEIGHTS_COVARIANCE) {
        W[0][0] = W[1][1] = W[2][2] = 1.0 / sqrt(E->sigma2_scalar);
    } else if (joint) {
        const double *U = E->sqrt_info;
        double phi = theta_i + E->dtheta, c = cos(phi), s = sin(phi);
        W[0][0] = U[0] * c - U[1] * s; W[0][1] = U[0] * s + U[1] * c; W[0][2] = U[2];
        W[1][0] = -U[3] * s;           W[1][1] = U[3] * c;            W[1][2] = U[4];
        W[2][2] = U[5];
    } else {
        double Sigma[6], s00, s01, s11;
        vfs_edge_cov(E, Sigma); /* derived again: the record does not keep it */
        s00 = Sigma[0];
        s01 = Sigma[1];
        s11 = Sigma[3];
        double det = s00 * s11 - s01 * s01;
        double o00 = s11 / det, o01 = -s01 / det, o11 = s00 / det;
        double c = cos(theta_i), s = sin(theta_i);
        /* G = R O R' */
        double a00 = c * o00 - s * o01, a01 = c * o01 - s * o11;
        double a10 = s * o00 + c * o01, a11 = s * o01 + c * o11;
        double g00 = a00 * c - a01 * s, g01 = a00 * s + a01 * c, g11 = a10 * s + a11 * c;
        W[0][0] = sqrt(g00);
        W[0][1] = g01 / W[0][0];
        W[1][1] = sqrt(fmax(g11 - W[0][1] * W[0][1], 0.0));
    }
}

/* unknown column of node k's x (y is the next one); -1 for the gauge node */
static int position_column(uint32_t k, int gauge)
{
    return gauge ? 2 * ((int)k - 1) : 2 * (int)k;
}

/*
 * Metric positions with the headings theta fixed: p_j - p_i = R(theta_i) t_ij.  gauge: p_1 = 0;
 * or, with GPS, no gauge: the headings are already in east/north and each fix adds the two rows
 * (p_i - g) / sigma.
 */
static int positions_system(const vfs_stage *S, const double *theta, int gauge, vfs_rsys *sys_out)
{
    uint32_t n = S->graph->node_count, m = S->graph->edge_count, g = gauge ? 0 : S->graph->gps_count, k;
    int cols = gauge ? 2 * (int)(n - 1) : 2 * (int)n, rc, a;
    vfs_rsys sys;
    rc = vfs_rsys_init(&sys, S->scratch, 2 * (int)(m + g), cols, 8 * (int)m + 2 * (int)g, 1);
    if (rc != VFSLAM_OK) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "positions: scratch exhausted");
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        double ti = theta[E->from], c = cos(ti), s = sin(ti);
        double gx = c * E->dx - s * E->dy, gy = s * E->dx + c * E->dy; /* R(theta_i) t_ij */
        double W[3][3];
        int row, ci = position_column(E->from, gauge), cj = position_column(E->to, gauge);
        double *rhs = vfs_rsys_rhs(&sys, 0);
        if (!vfs_graph_edge_used(S->graph, k)) continue;
        global_whitener(S, E, ti, 0, W);
        row = vfs_rsys_new_row(&sys);
        (void)vfs_rsys_new_row(&sys);
        /* W (p_j - p_i) = W R t, rows in order so each column's rows stay sorted */
        for (a = 0; a < 2; ++a) {
            rhs[row + a] = W[a][0] * gx + W[a][1] * gy;
            if (ci >= 0) {
                vfs_rsys_add(&sys, row + a, ci, -W[a][0]);
                vfs_rsys_add(&sys, row + a, ci + 1, -W[a][1]);
            }
            if (cj >= 0) {
                vfs_rsys_add(&sys, row + a, cj, W[a][0]);
                vfs_rsys_add(&sys, row + a, cj + 1, W[a][1]);
            }
        }
    }
    for (k = 0; k < g; ++k) {
        const vfs_gps_rec *G = &S->graph->gps[k];
        double w = 1.0 / G->std_m;
        int row = vfs_rsys_new_row(&sys);
        (void)vfs_rsys_new_row(&sys);
        vfs_rsys_add(&sys, row, position_column(G->node, 0), w);
        vfs_rsys_add(&sys, row + 1, position_column(G->node, 0) + 1, w);
        vfs_rsys_rhs(&sys, 0)[row] = w * G->east_m;
        vfs_rsys_rhs(&sys, 0)[row + 1] = w * G->north_m;
    }
    *sys_out = sys;
    return VFSLAM_OK;
}

static int solve_positions(const vfs_stage *S, const double *theta, vfslam_pose *pose,
                           vfslam_solve_stats *st, int gauge)
{
    uint32_t n = S->graph->node_count, k;
    int cols = gauge ? 2 * (int)(n - 1) : 2 * (int)n, rc;
    vfs_rsys sys;
    double *x;
    size_t mark = S->scratch->used;
    rc = positions_system(S, theta, gauge, &sys);
    if (rc != VFSLAM_OK) return rc;
    x = vfs_scratch_alloc(S->scratch, sizeof(double) * (size_t)(cols > 0 ? cols : 1));
    if (!x) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "positions: scratch exhausted");
    rc = solve_once(S, &sys, x, st, 2, "positions");
    if (rc != VFSLAM_OK) return rc;
    for (k = 0; k < n; ++k) {
        int c = position_column(k, gauge);
        pose[k].x = c < 0 ? 0.0 : x[c];
        pose[k].y = c < 0 ? 0.0 : x[c + 1];
        pose[k].theta = theta[k];
        if (!isfinite(pose[k].x) || !isfinite(pose[k].y))
            return vfs_stage_fail(S, VFSLAM_ERR_NUMERICAL, "positions: node %lld came out non-finite",
                                  (long long)S->graph->node_ids[k]);
    }
    S->scratch->used = mark;
    return VFSLAM_OK;
}

/*
 * LAGO's rows for one edge, at a base pose (0, 0, theta) for every node, the unknowns being each
 * node's position and heading correction d:
 *   p_j - p_i - R(theta_i + d_i) t_ij ~ p_j - p_i - R(theta_i) t_ij - R'(theta_i) t_ij d_i,
 *   d_j - d_i - wrap(dtheta_ij - (theta_j - theta_i)),
 * whitened by W (global_whitener, joint).
 */
static int joint_rows(const vfs_stage *S, const vfs_edge_rec *E, const vfslam_pose *base,
                      double r[VFS_EDGE_ROWS_MAX], double Ai[3 * VFS_EDGE_ROWS_MAX],
                      double Aj[3 * VFS_EDGE_ROWS_MAX])
{
    double ti = base[E->from].theta, c = cos(ti), s = sin(ti);
    double gx = c * E->dx - s * E->dy, gy = s * E->dx + c * E->dy; /* R(theta_i) t_ij */
    double h = vfs_wrap_angle(E->dtheta - (base[E->to].theta - ti));
    double W[3][3];
    int a;
    global_whitener(S, E, ti, 1, W);
    for (a = 0; a < 3; ++a) {
        const double *w = W[a];
        r[a] = -(w[0] * gx + w[1] * gy + w[2] * h);
        Ai[3 * a + 0] = -w[0];
        Ai[3 * a + 1] = -w[1];
        Ai[3 * a + 2] = w[0] * gy - w[1] * gx - w[2];
        Aj[3 * a + 0] = w[0];
        Aj[3 * a + 1] = w[1];
        Aj[3 * a + 2] = w[2];
    }
    return 3;
}

/*
 * Positions and heading corrections together, linear at the headings theta (LAGO's second stage,
 * here with each edge's full information), as one set of normal equations in 3x3 node blocks
 * (normal_equations.c, the polish's machinery).  Solved twice: the second time linearised at the
 * headings the first corrected (same pattern, so one analysis); that second pass takes manhattan
 * from 3587 to 3552 and city10000 from 512.049 to 511.990 (optimum 511.985), a third gains
 * a tenth of that.  gauge: node 1 fixed (p_1 = 0, d_1 = 0); or, with GPS, no gauge and each
 * fix's (p_i - g) / sigma.
 */
#define VFS_JOINT_PASSES 2
static int solve_joint(const vfs_stage *S, const double *theta, vfslam_pose *pose, int gauge)
{
    uint32_t n = S->graph->node_count, k;
    size_t mark = S->scratch->used;
    vfslam_pose *base = vfs_scratch_alloc(S->scratch, sizeof(vfslam_pose) * n);
    double *dx = vfs_scratch_alloc(S->scratch, sizeof(double) * 3 * (size_t)n);
    vfs_normal H;
    int rc;
    if (!base || !dx) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "joint poses: scratch exhausted");
    for (k = 0; k < n; ++k) {
        base[k].x = base[k].y = 0.0;
        base[k].theta = theta[k];
    }
    rc = vfs_normal_analyze(&H, S, gauge, "joint poses");
    if (rc == VFSLAM_OK) {
        int pass;
        for (pass = 0; pass < VFS_JOINT_PASSES && rc == VFSLAM_OK; ++pass) {
            if (pass > 0)
                for (k = 0; k < n; ++k) {
                    int c = vfs_pose_column(k, gauge);
                    if (c >= 0) base[k].theta = vfs_wrap_angle(base[k].theta + dx[c + 2]);
                }
            vfs_normal_assemble_with(&H, S, base, 0.0, joint_rows);
            rc = vfs_normal_solve(&H, dx);
        }
    }
    if (rc != VFSLAM_OK) rc = vfs_normal_error(S, rc, &H, "joint poses");
    vfs_normal_free(&H);
    for (k = 0; rc == VFSLAM_OK && k < n; ++k) {
        int c = vfs_pose_column(k, gauge);
        pose[k].x = c < 0 ? 0.0 : dx[c];
        pose[k].y = c < 0 ? 0.0 : dx[c + 1];
        pose[k].theta = vfs_wrap_angle(base[k].theta + (c < 0 ? 0.0 : dx[c + 2]));
        if (!isfinite(pose[k].x) || !isfinite(pose[k].y) || !isfinite(pose[k].theta))
            rc = vfs_stage_fail(S, VFSLAM_ERR_NUMERICAL, "joint poses: node %lld came out non-finite",
                                (long long)S->graph->node_ids[k]);
    }
    S->scratch->used = mark;
    return rc;
}

/*
 * The metric poses at the headings theta.  Method decoupled: both linear estimates, the lower
 * objective kept.  The joint one is usually much better (intel chi2 45.007 against 47.43,
 * city10000 511.990 against 604.7: the translation residuals pull the headings too); where the
 * headings are far off, its linearisation is poor and holding them fixed does better (MIT 49.8).
 * Method full: positions alone, a start the polish needs no better than (the same iterations
 * from either), at half the linear stage's time.
 */
static int solve_poses(const vfs_stage *S, const double *theta, vfslam_pose *pose,
                       vfslam_solve_stats *st, int gauge)
{
    uint32_t n = S->graph->node_count;
    size_t mark = S->scratch->used;
    vfslam_pose *joint;
    int rc = solve_positions(S, theta, pose, st, gauge);
    if (rc != VFSLAM_OK || S->config->method != VFSLAM_METHOD_DECOUPLED) return rc;
    joint = vfs_scratch_alloc(S->scratch, sizeof(vfslam_pose) * n);
    if (!joint) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "joint poses: scratch exhausted");
    rc = solve_joint(S, theta, joint, gauge);
    if (rc == VFSLAM_OK &&
        vfs_polish_objective(S->graph, joint, gauge) < vfs_polish_objective(S->graph, pose, gauge))
        memcpy(pose, joint, sizeof(vfslam_pose) * n);
    S->scratch->used = mark;
    /* a resource failure is the solve's (its answer must not depend on memory); any other
     * failure of the joint step leaves the positions-alone estimate, which stands on its own */
    if (vfs_resource_error(rc)) return rc;
    vfs_stage_clear_error(S);
    return VFSLAM_OK;
}

int vfs_solve_decoupled(const vfs_stage *S, vfslam_pose *pose, vfslam_solve_stats *st)
{
    double *theta = vfs_scratch_alloc(S->scratch, sizeof(double) * S->graph->node_count);
    int rc;
    if (!theta) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "decoupled: scratch exhausted");
    uint32_t k;
    rc = solve_axes(S, theta, st);
    if (rc == VFSLAM_OK) rc = refine_headings(S, theta, st);
    if (rc == VFSLAM_OK) rc = solve_poses(S, theta, pose, st, 1);
    if (rc == VFSLAM_OK && vfs_gps_usable(S->graph, S->config->gps_eps_m)) {
        /* §5 beyond the paper: turn the gauge-frame headings into east/north with a rigid fit of
         * the map to the fixes, then solve the positions again anchored by the fixes themselves */
        vfs_georef T;
        rc = vfs_fit_georef(S->graph, S->config->gps_eps_m, pose, 0, &T);
        /* the fixes apart, but not on this map (their keyframes coincide in it, or the weights
         * leave one effective point): no heading from them, so the map stays in the gauge frame
         * without GPS, as with fewer than two fixes apart (DESIGN.md "GPS") */
        if (rc == VFSLAM_ERR_GPS_DEGENERATE) return VFSLAM_OK;
        if (rc != VFSLAM_OK) return vfs_stage_fail(S, rc, "decoupled: GPS fit failed");
        for (k = 0; k < S->graph->node_count; ++k) theta[k] = vfs_wrap_angle(pose[k].theta + T.rotation);
        rc = solve_poses(S, theta, pose, st, 0);
        if (rc == VFSLAM_OK) st->georeferenced = 1;
    }
    return rc;
}

/* One pass of the stages above with every system analysed, never factorised. */
static int bytes_in_frame(const vfs_stage *S, const double *theta, int gauge, size_t *bytes)
{
    int chol = S->config->linear_solver == VFSLAM_LINEAR_CHOLESKY, rc;
    size_t mark = S->scratch->used;
    vfs_rsys sys;
    rc = positions_system(S, theta, gauge, &sys);
    if (rc == VFSLAM_OK) rc = vfs_lsq_bytes_once(S, &sys, chol, 2, bytes);
    S->scratch->used = mark;
    if (rc == VFSLAM_OK && S->config->method == VFSLAM_METHOD_DECOUPLED) {
        vfs_normal H;
        rc = vfs_normal_symbolic(&H, S, gauge, 3);
        if (rc == VFSLAM_OK && vfs_normal_predict(&H) > *bytes) *bytes = vfs_normal_predict(&H);
        vfs_normal_free(&H);
        S->scratch->used = mark;
    }
    return rc;
}

int vfs_decoupled_bytes(const vfs_stage *S, int georeferenced, size_t *bytes)
{
    int chol = S->config->linear_solver == VFSLAM_LINEAR_CHOLESKY, rc;
    size_t mark = S->scratch->used;
    double *theta = vfs_scratch_alloc(S->scratch, sizeof(double) * S->graph->node_count);
    vfs_rsys sys;
    size_t above;
    if (!theta) return VFSLAM_ERR_SCRATCH;
    memset(theta, 0, sizeof(double) * S->graph->node_count); /* patterns do not depend on it */
    above = S->scratch->used;
    rc = axes_system(S, &sys);
    if (rc == VFSLAM_OK) rc = vfs_lsq_bytes_once(S, &sys, chol, 2, bytes);
    S->scratch->used = above;
    if (rc == VFSLAM_OK) rc = headings_system(S, theta, &sys);
    if (rc == VFSLAM_OK) rc = vfs_lsq_bytes_once(S, &sys, chol, 1, bytes);
    S->scratch->used = above;
    if (rc == VFSLAM_OK) rc = bytes_in_frame(S, theta, 1, bytes);
    if (rc == VFSLAM_OK && georeferenced) rc = bytes_in_frame(S, theta, 0, bytes);
    S->scratch->used = mark;
    return rc;
}
