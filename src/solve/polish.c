/*
 * §8.3 Gauss-Newton polish on SE(2): minimise the g2o objective sum |U_k e_k|^2 (U_k'U_k = Omega_k)
 * over additive increments of (x, y, theta) of every node but the gauge.  Each iteration solves
 * U J dx = -U e in the least-squares sense (QR, or Cholesky of the normal equations).  A step that
 * does not lower chi2 is retried on [U J; sqrt(lambda) D] with lambda raised tenfold
 * (Levenberg-Marquardt, D^2 = diag(J'U'UJ)).  Each of the two patterns is analysed once (the QR's
 * analysis, or the node pattern's cs_schol) and refactorised numerically every iteration.
 */
#include <math.h>
#include <string.h>

#include "core/se2.h"
#include "solve/normal_equations.h"
#include "solve/robust.h"
#include "solve/solve.h"
#include "solve/stage.h"

#include "core/heap.h"

#define VFS_LAMBDA_FIRST 1e-5
#define VFS_LAMBDA_MAX 1e10
#define VFS_LAMBDA_LAST 1e-9

/* Build the whitened Jacobian and residual at `pose`, plus the damping rows.  Without the gauge
 * (georeferenced) every node is free and each GPS fix adds (p_i - g) / sigma, in east/north. */
static void build_system(const vfs_stage *S, const vfslam_pose *pose, vfs_rsys *sys,
                         const double *damping, int gauge)
{
    uint32_t m = S->graph->edge_count, k;
    int a, b, c, cols = sys->cols;
    double *rhs = vfs_rsys_rhs(sys, 0);
    vfs_rsys_clear(sys);
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        const double *U = E->sqrt_info;
        double Uf[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
        double e[3], Ji[9], Jj[9];
        int row0;
        if (!vfs_graph_edge_used(S->graph, k)) continue;
        vfs_edge_jacobians(E, pose, e, Ji, Jj);
        Uf[0][0] = U[0]; Uf[0][1] = U[1]; Uf[0][2] = U[2];
        Uf[1][1] = U[3]; Uf[1][2] = U[4]; Uf[2][2] = U[5];
        row0 = vfs_rsys_new_row(sys);
        (void)vfs_rsys_new_row(sys);
        (void)vfs_rsys_new_row(sys);
        for (a = 0; a < 3; ++a) {
            double r = 0.0;
            for (b = a; b < 3; ++b) r += Uf[a][b] * e[b];
            rhs[row0 + a] = -r;
            for (c = 0; c < 3; ++c) {
                double vi = 0.0, vj = 0.0;
                for (b = a; b < 3; ++b) {
                    vi += Uf[a][b] * Ji[3 * b + c];
                    vj += Uf[a][b] * Jj[3 * b + c];
                }
                /* zeros are stored: the pattern must be the same every iteration */
                if (!gauge || E->from != 0) vfs_rsys_add(sys, row0 + a, vfs_pose_column(E->from, gauge) + c, vi);
                if (!gauge || E->to != 0) vfs_rsys_add(sys, row0 + a, vfs_pose_column(E->to, gauge) + c, vj);
            }
        }
    }
    for (k = 0; !gauge && k < S->graph->gps_count; ++k) {
        const vfs_gps_rec *G = &S->graph->gps[k];
        double w = 1.0 / G->std_m;
        int row = vfs_rsys_new_row(sys);
        (void)vfs_rsys_new_row(sys);
        vfs_rsys_add(sys, row, vfs_pose_column(G->node, 0), w);
        vfs_rsys_add(sys, row + 1, vfs_pose_column(G->node, 0) + 1, w);
        rhs[row] = -w * (pose[G->node].x - G->east_m);
        rhs[row + 1] = -w * (pose[G->node].y - G->north_m);
    }
    for (c = 0; damping && c < cols; ++c) {
        int row = vfs_rsys_new_row(sys);
        vfs_rsys_add(sys, row, c, damping ? damping[c] : 0.0);
    }
}

/* squared column norms of the system's matrix (its entries), for Marquardt's scaling */
static void column_scale(const vfs_rsys *sys, double *d)
{
    int j, k;
    for (j = 0; j < sys->cols; ++j) d[j] = 0.0;
    for (k = 0; k < sys->nnz; ++k) d[sys->tj[k]] += sys->tx[k] * sys->tx[k];
    for (j = 0; j < sys->cols; ++j)
        if (!(d[j] > 0.0)) d[j] = 1.0;
}

/* Factor and solve one (plain or damped) system, analysing its pattern the first time. */
/* chi2 plus the GPS factors' sum of squares when they are part of the objective */
/* pose + dx into out, the headings wrapped */
static void apply_step(const vfs_stage *S, const vfslam_pose *pose, const double *dx,
                       vfslam_pose *out, int gauge)
{
    uint32_t k, n = S->graph->node_count;
    memcpy(out, pose, sizeof(vfslam_pose) * n);
    for (k = gauge ? 1 : 0; k < n; ++k) {
        int c = vfs_pose_column(k, gauge);
        out[k].x += dx[c];
        out[k].y += dx[c + 1];
        out[k].theta = vfs_wrap_angle(out[k].theta + dx[c + 2]);
    }
}

/*
 * The convergence test that saves the last factorisation.  After a full Gauss-Newton step, H and
 * g are assembled at the new pose (the next iteration needs them anyway) and solved with the
 * factor of the step just taken: 1/2 g' H^-1 g, the decrease the quadratic model still promises,
 * below the tolerance means the pose is converged.  That (chord) step is then taken if it lowers
 * chi2, and the polish ends without the factorisation that would only have confirmed it.
 * Otherwise H stays assembled for the next iteration's factorisation.
 */
/* relative rounding of chi2, a sum of many terms: a change below it is no change */
#define VFS_CHI2_ROUNDING 1e-12

/* the chord step dx, which the model promises to lower chi2 by `promised`: below the tolerance
 * the pose is converged; the step is taken when it does not raise chi2 beyond its rounding */
static int converged_on_chord(const vfs_stage *S, vfslam_pose *pose, vfslam_pose *trial,
                              const double *dx, double promised, double *chi2, int gauge)
{
    double chi2_trial;
    if (!(promised <= S->config->gn_relative_tolerance * *chi2)) return 0;
    apply_step(S, pose, dx, trial, gauge);
    chi2_trial = vfs_polish_objective(S->graph, trial, gauge);
    /* the model promises less than chi2's own rounding (a sum of m terms): a Newton step there is
     * the correction to the optimum, so it is taken unless chi2 rose by more than rounding */
    if (isfinite(chi2_trial) && chi2_trial <= *chi2 + VFS_CHI2_ROUNDING * *chi2) {
        memcpy(pose, trial, sizeof(vfslam_pose) * S->graph->node_count);
        *chi2 = chi2_trial < *chi2 ? chi2_trial : *chi2;
    }
    return 1;
}

static int converged_on_last_factor(const vfs_stage *S, vfs_normal *H, vfslam_pose *pose,
                                    vfslam_pose *trial, double *dx, double *chi2, int gauge)
{
    vfs_normal_assemble(H, S, pose, 0.0);
    return converged_on_chord(S, pose, trial, dx, vfs_normal_resolve(H, dx), chi2, gauge);
}

/* The same test with QR: the Jacobian at the new pose and the last R, R'R being the J'J it was
 * factorised from (the seminormal equations; the next iteration rebuilds the system anyway) */
static int converged_on_last_qr(const vfs_stage *S, vfs_lsq *L, vfs_rsys *sys, vfslam_pose *pose,
                                vfslam_pose *trial, double *dx, double *chi2, int gauge)
{
    build_system(S, pose, sys, NULL, gauge);
    if (sys->overflow) return 0;
    return converged_on_chord(S, pose, trial, dx,
                              vfs_qr_seminormal(&L->qr, sys->ti, sys->tj, sys->tx, vfs_rsys_rhs(sys, 0), dx),
                              chi2, gauge);
}

/* One QR step (the Cholesky polish assembles H instead: normal_equations.c); `other`: the other
 * pattern's factorisation, held beside this one when `other_held`; `order`: the node order kept
 * between streaming solves, or NULL (AMD) */
static int step(const vfs_stage *S, vfs_lsq *L, int *analysed, vfs_rsys *sys, double *dx,
                vfslam_solve_stats *st, const vfs_lsq *other, int other_held, vfs_order *order, int gauge)
{
    int rc;
    if (sys->overflow) return VFSLAM_ERR_NUMERICAL;
    if (!*analysed) {
        rc = order ? vfs_lsq_analyze_ordered(L, sys, 3, order, gauge, S->config)
                   : vfs_lsq_analyze(L, 0, sys, 3, S->scratch, S->config);
        *analysed = 1; /* vfs_lsq_free is due even when the analysis failed half-way */
        if (rc != VFSLAM_OK) return rc;
        rc = vfs_heap_admit(S, vfs_size_add(vfs_lsq_predict(L, sys),
                                            other_held ? vfs_lsq_held(other) : 0), "polish");
        if (rc != VFSLAM_OK) return rc;
    }
    rc = vfs_lsq_factor_solve(L, sys, dx);
    if (rc != VFSLAM_OK) return rc;
    vfs_note_lsq(st, L);
    return VFSLAM_OK;
}

int vfs_polish(const vfs_stage *S, vfslam_pose *pose, vfslam_solve_stats *st, vfs_budget *budget)
{
    vfs_scratch *sc = S->scratch;
    size_t polish_mark = sc->used;
    uint32_t n = S->graph->node_count, m = S->graph->edge_count;
    int gauge = !st->georeferenced, g = gauge ? 0 : (int)S->graph->gps_count;
    int cols = gauge ? 3 * (int)(n - 1) : 3 * (int)n, rc = VFSLAM_OK, it, j, have_plain = 0, have_damped = 0;
    int normal = S->config->linear_solver == VFSLAM_LINEAR_CHOLESKY;
    vfs_rsys sys;
    vfs_lsq plain, damped;
    vfs_normal H;
    vfs_order *order = budget ? budget->order : NULL; /* streaming: the node order kept between solves */
    double *dx, *colnorm, *damp, chi2, lambda = 0.0;
    vfslam_pose *trial;
    int assembled = 0;     /* the system already built at pose (the chord test did it) */
    int plain_factor = 0;  /* H's factor (R with QR) is of the undamped information (a covariance) */
    double lambda_used;

    if (cols == 0 || S->config->gn_max_iterations == 0) return VFSLAM_OK;
    memset(&plain, 0, sizeof plain);
    memset(&damped, 0, sizeof damped);
    memset(&H, 0, sizeof H);
    if (normal) {
        /* Cholesky: assemble J'WJ directly (normal_equations.c); the Jacobian is never stored */
        memset(&sys, 0, sizeof sys);
        rc = order ? vfs_normal_analyze_kept(&H, S, gauge, "polish", order) : vfs_normal_analyze(&H, S, gauge, "polish");
        if (rc != VFSLAM_OK) {
            rc = vfs_normal_error(S, rc, &H, "polish");
            vfs_normal_free(&H);
            return rc;
        }
    } else {
        rc = vfs_rsys_init(&sys, sc, 3 * (int)m + 2 * g + cols, cols, 18 * (int)m + 2 * g + cols, 1);
    }
    dx = vfs_scratch_alloc(sc, sizeof(double) * (size_t)cols);
    colnorm = vfs_scratch_alloc(sc, sizeof(double) * (size_t)cols);
    damp = vfs_scratch_alloc(sc, sizeof(double) * (size_t)cols);
    trial = vfs_scratch_alloc(sc, sizeof(vfslam_pose) * n);
    if (rc != VFSLAM_OK || !dx || !colnorm || !damp || !trial) {
        vfs_normal_free(&H); /* the analysis above may hold CSparse's heap */
        return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "polish: scratch exhausted");
    }

    chi2 = budget && isfinite(budget->objective) ? budget->objective : vfs_polish_objective(S->graph, pose, gauge);
    for (it = 0; it < S->config->gn_max_iterations;) {
        double chi2_trial, began = 0.0;
        if (budget && budget->deadline_ms > 0.0) {
            /* the budget: begin an iteration only when it is expected to end in time (an
             * iteration is not cut in the middle: its factorisation's work would be lost); the
             * rest is left to the next update, which starts from this iterate */
            began = vfs_now_ms(S->config);
            if (began + budget->iteration_ms > budget->deadline_ms) {
                budget->cut = 1;
                break;
            }
        }
        lambda_used = lambda;
        if (normal) {
            if (!assembled) vfs_normal_assemble(&H, S, pose, lambda);
            assembled = 0;
            rc = vfs_normal_solve(&H, dx);
            plain_factor = rc == VFSLAM_OK && lambda_used == 0.0;
            if (rc == VFSLAM_OK && H.bytes > st->qr_bytes) {
                st->qr_bytes = H.bytes;
                st->qr_nnz_r = H.nnz_l;
                st->qr_nnz_v = 0;
            }
        } else if ((assembled ? (void)0 : build_system(S, pose, &sys, NULL, gauge)), assembled = 0,
                   lambda > 0.0) {
            /* Levenberg-Marquardt rows sqrt(lambda) diag(J'J)^1/2 under the Jacobian */
            column_scale(&sys, colnorm);
            for (j = 0; j < cols; ++j) damp[j] = sqrt(lambda * colnorm[j]);
            build_system(S, pose, &sys, damp, gauge);
            rc = step(S, &damped, &have_damped, &sys, dx, st, &plain, have_plain, order, gauge);
        } else {
            rc = step(S, &plain, &have_plain, &sys, dx, st, &damped, have_damped, order, gauge);
        }
        if (!normal) plain_factor = rc == VFSLAM_OK && lambda_used == 0.0;
        if (rc != VFSLAM_OK) break;
        ++it;
        apply_step(S, pose, dx, trial, gauge);
        chi2_trial = vfs_polish_objective(S->graph, trial, gauge);
        if (budget && budget->deadline_ms > 0.0) {
            /* what this iteration cost, decaying slowly so that one fast iteration does not
             * make the next update over-commit */
            double spent = vfs_now_ms(S->config) - began;
            budget->iteration_ms = spent > budget->iteration_ms ? spent
                                                                 : 0.9 * budget->iteration_ms + 0.1 * spent;
        }
        if (budget && budget->probe_iterations == it && !vfs_model_test_passes(S->graph, chi2_trial < chi2 ? chi2_trial : chi2,
                                                                                vfs_graph_used_count(S->graph), !gauge)) {
            if (isfinite(chi2_trial) && chi2_trial <= chi2) {
                memcpy(pose, trial, sizeof(vfslam_pose) * n);
                chi2 = chi2_trial;
            }
            budget->probe_failed = 1;
            break;
        }
        if (isfinite(chi2_trial) && chi2_trial <= chi2) {
            double decrease = chi2 - chi2_trial;
            memcpy(pose, trial, sizeof(vfslam_pose) * n);
            chi2 = chi2_trial;
            /* keep some damping while it is helping; plain Gauss-Newton once it is negligible */
            lambda = lambda > VFS_LAMBDA_LAST ? lambda / 10.0 : 0.0;
            if (decrease <= S->config->gn_relative_tolerance * chi2) break;
            if (normal && lambda_used == 0.0 && lambda == 0.0 &&
                converged_on_last_factor(S, &H, pose, trial, dx, &chi2, gauge)) break;
            if (!normal && lambda_used == 0.0 && lambda == 0.0 &&
                converged_on_last_qr(S, &plain, &sys, pose, trial, dx, &chi2, gauge)) break;
            /* the chord test left the system built at pose (H and g, or the QR's rows) */
            assembled = lambda == 0.0 && lambda_used == 0.0;
        } else {
            /* no measurable change: already at the minimum (chi2 may be exactly 0), where the step
             * is the last correction towards it, below chi2's rounding: take it and stop */
            if (isfinite(chi2_trial) && chi2_trial - chi2 <= VFS_CHI2_ROUNDING * chi2 + 1e-20) {
                memcpy(pose, trial, sizeof(vfslam_pose) * n);
                break;
            }
            lambda = lambda == 0.0 ? VFS_LAMBDA_FIRST : lambda * 10.0;
            if (lambda > VFS_LAMBDA_MAX) break; /* no descent left: pose is a minimum */
        }
    }
    st->iterations += it;
    if (budget) budget->objective = rc == VFSLAM_OK ? chi2 : NAN;
    if (rc == VFSLAM_ERR_SOLVE_MEMORY_LIMIT) {
        /* vfs_heap_admit said why */
    } else if (rc != VFSLAM_OK && normal)
        rc = vfs_normal_error(S, rc, &H, "polish");
    else if (rc != VFSLAM_OK)
        rc = vfs_lsq_error(S, rc, have_damped ? &damped : &plain, 3, "polish");
    if (rc == VFSLAM_OK && normal && plain_factor && budget && budget->keep_factor) {
        /* the caller's now (the innovation test reuses it): its arrays stay in the scratch */
        *budget->keep_factor = H;
        memset(&H, 0, sizeof H);
    } else if (rc == VFSLAM_OK && !normal && plain_factor && have_plain && budget && budget->keep_factor && order) {
        /* A streaming update's: R' is H's Cholesky factor, and the innovation test uses it
         * instead of factorising H itself (a fifth of a QR stream's work).  A batch solve does
         * not: there the test takes the whole selected inverse, which with R and L side by side
         * would raise the solve's peak (city10000: 21.9 -> 27.4 MB).  The polish's own scratch
         * (the system, its step and trial poses) is dead: the factor's arrays take its place,
         * so the test needs no more scratch than after a Cholesky polish */
        sc->used = polish_mark;
        if (have_damped) vfs_lsq_free(&damped);
        have_damped = 0;
        rc = vfs_heap_admit(S, vfs_size_add(vfs_lsq_held(&plain), vfs_normal_from_qr_bytes(&plain.qr)), "polish");
        if (rc == VFSLAM_OK) rc = vfs_normal_from_qr(budget->keep_factor, S, gauge, &plain.qr);
        if (rc != VFSLAM_OK) {
            vfs_normal_free(budget->keep_factor);
            memset(budget->keep_factor, 0, sizeof *budget->keep_factor);
            if (rc == VFSLAM_ERR_SCRATCH || rc == VFSLAM_ERR_OUT_OF_MEMORY || rc == VFSLAM_ERR_NUMERICAL)
                rc = vfs_lsq_error(S, rc, &plain, 3, "polish");
        }
    }
    vfs_normal_free(&H);
    if (have_plain) vfs_lsq_free(&plain);
    if (have_damped) vfs_lsq_free(&damped);
    return rc;
}

int vfs_polish_bytes(const vfs_stage *S, int georeferenced, size_t *bytes)
{
    uint32_t n = S->graph->node_count, m = S->graph->edge_count, k;
    int gauge = !georeferenced, g = gauge ? 0 : (int)S->graph->gps_count;
    int cols = gauge ? 3 * (int)(n - 1) : 3 * (int)n, rc;
    size_t mark = S->scratch->used, b;
    vfs_rsys sys;
    vfs_lsq plain, damped;
    vfslam_pose *pose;
    double *ones;
    if (cols == 0 || S->config->gn_max_iterations == 0) return VFSLAM_OK;
    if (S->config->linear_solver == VFSLAM_LINEAR_CHOLESKY) {
        vfs_normal H;
        rc = vfs_normal_symbolic(&H, S, gauge, 3);
        if (rc == VFSLAM_OK && (b = vfs_normal_predict(&H)) > *bytes) *bytes = b;
        vfs_normal_free(&H);
        S->scratch->used = mark;
        return rc;
    }
    /* QR: the plain and the damped pattern, each factorised beside the other's factor */
    pose = vfs_scratch_alloc(S->scratch, sizeof(vfslam_pose) * n);
    ones = vfs_scratch_alloc(S->scratch, sizeof(double) * (size_t)cols);
    if (!pose || !ones) return VFSLAM_ERR_SCRATCH;
    memset(pose, 0, sizeof(vfslam_pose) * n); /* the patterns do not depend on the poses */
    for (k = 0; k < (uint32_t)cols; ++k) ones[k] = 1.0;
    memset(&plain, 0, sizeof plain);
    memset(&damped, 0, sizeof damped);
    rc = vfs_rsys_init(&sys, S->scratch, 3 * (int)m + 2 * g + cols, cols, 18 * (int)m + 2 * g + cols, 1);
    if (rc == VFSLAM_OK) {
        build_system(S, pose, &sys, NULL, gauge);
        rc = vfs_lsq_analyze(&plain, 0, &sys, 3, S->scratch, S->config);
    }
    if (rc == VFSLAM_OK) {
        size_t p = vfs_lsq_predict(&plain, &sys);
        build_system(S, pose, &sys, ones, gauge);
        rc = vfs_lsq_analyze(&damped, 0, &sys, 3, S->scratch, S->config);
        if (rc == VFSLAM_OK) {
            size_t d = vfs_lsq_predict(&damped, &sys);
            size_t handover = vfs_size_add(vfs_lsq_held(&plain), vfs_normal_from_qr_bytes(&plain.qr));
            b = vfs_size_add(p, vfs_lsq_held(&damped));
            if (vfs_size_add(d, vfs_lsq_held(&plain)) > b) b = vfs_size_add(d, vfs_lsq_held(&plain));
            if (handover > b) b = handover; /* R handed to the innovation test (vfs_normal_from_qr) */
            if (b > *bytes) *bytes = b;
        }
    }
    vfs_lsq_free(&plain);
    vfs_lsq_free(&damped);
    S->scratch->used = mark;
    return rc;
}
