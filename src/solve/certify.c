/*
 * The certificate's driver (DESIGN.md "Certificate"): refine the method's map to a critical point
 * of SE-Sync's chordal objective F, check the certificate there, and on a refusal escape along the
 * certificate's negative eigenvector and check again.
 *
 * F differs from the g2o objective the methods minimise (isotropic chordal terms, not the
 * geodesic, anisotropic ones), so the method's map is near a critical point of F, not on it: a
 * few Gauss-Newton steps on F over (x, y, theta) take it there.  Each edge gives four whitened
 * rows: sqrt(tau) (t_j - t_i - R_i t_ij) and sqrt(2 kappa) (r_j - r_i r_ij), as real and
 * imaginary parts; the normal equations are the polish's (normal_equations.c, 3x3 node blocks).
 */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core/se2.h"
#include "solve/certify.h"
#include "core/heap.h"
#include "solve/normal_equations.h"
#include "solve/stage.h"

#define VFS_REFINE_MAX_ITERATIONS 100
#define VFS_REFINE_TOLERANCE 1e-15 /* promised decrease relative to F, at least F's rounding */
#define VFS_REFINE_HALVINGS 4      /* a Newton step that does not lower F is tried at 1/2 ... 1/16 */

void vfs_certificate_not_run(vfslam_certificate *c)
{
    memset(c, 0, sizeof *c);
    c->verdict = VFSLAM_CERTIFICATE_NOT_RUN;
    c->objective = NAN;
    c->lower_bound = -INFINITY;
    c->relative_gap = INFINITY;
    c->lambda_min = NAN;
    c->eta = NAN;
    c->eta_relative = NAN;
    c->rounding = NAN;
    c->gradient_norm = NAN;
    c->objective_first = NAN;
    c->chi2_restart = NAN;
}

/* One edge's chordal residuals and their Jacobians in (x, y, theta) of i and j: four rows. */
static void chordal_residual(const vfs_edge_rec *E, const vfslam_pose *pose, double w[2], double e[4])
{
    const vfslam_pose *a = &pose[E->from], *b = &pose[E->to];
    double ci = cos(a->theta), si = sin(a->theta);
    double kappa2, tau;
    vfs_chordal_weights(E, &kappa2, &tau);
    w[0] = sqrt(tau);
    w[1] = sqrt(kappa2);
    e[0] = b->x - a->x - (ci * E->dx - si * E->dy);
    e[1] = b->y - a->y - (si * E->dx + ci * E->dy);
    e[2] = cos(b->theta) - (E->cos_dtheta * ci - E->sin_dtheta * si);
    e[3] = sin(b->theta) - (E->cos_dtheta * si + E->sin_dtheta * ci);
}

static int chordal_rows(const vfs_stage *S, const vfs_edge_rec *E, const vfslam_pose *pose,
                        double r[VFS_EDGE_ROWS_MAX], double Ai[3 * VFS_EDGE_ROWS_MAX],
                        double Aj[3 * VFS_EDGE_ROWS_MAX])
{
    const vfslam_pose *a = &pose[E->from], *b = &pose[E->to];
    double ci = cos(a->theta), si = sin(a->theta), w[2], e[4];
    double gx = ci * E->dx - si * E->dy, gy = si * E->dx + ci * E->dy;   /* R_i t_ij */
    double qc = E->cos_dtheta * ci - E->sin_dtheta * si;                 /* r_i r_ij */
    double qs = E->cos_dtheta * si + E->sin_dtheta * ci;
    (void)S;
    chordal_residual(E, pose, w, e);
    memset(Ai, 0, sizeof(double) * 3 * VFS_EDGE_ROWS_MAX);
    memset(Aj, 0, sizeof(double) * 3 * VFS_EDGE_ROWS_MAX);
    r[0] = w[0] * e[0];
    r[1] = w[0] * e[1];
    r[2] = w[1] * e[2];
    r[3] = w[1] * e[3];
    /* d/dtheta_i of -R_i t_ij = (gy, -gx); of -r_i r_ij = (qs, -qc); d/dtheta_j of r_j = (-s_j, c_j) */
    Ai[0] = -w[0]; Ai[2] = w[0] * gy;
    Ai[4] = -w[0]; Ai[5] = -w[0] * gx;
    Ai[8] = w[1] * qs;
    Ai[11] = -w[1] * qc;
    Aj[0] = w[0];
    Aj[4] = w[0];
    Aj[8] = -w[1] * sin(b->theta);
    Aj[11] = w[1] * cos(b->theta);
    return 4;
}

double vfs_chordal_objective(const vfs_graph *G, const vfslam_pose *pose)
{
    uint32_t k;
    double F = 0.0;
    for (k = 0; k < G->edge_count; ++k) {
        double w[2], e[4];
        if (!vfs_graph_edge_used(G, k)) continue;
        chordal_residual(&G->edges[k], pose, w, e);
        F += w[0] * w[0] * (e[0] * e[0] + e[1] * e[1]) + w[1] * w[1] * (e[2] * e[2] + e[3] * e[3]);
    }
    return F;
}

/*
 * Newton's Hessian of F is Gauss-Newton's J'J plus sum rho_a Hess(rho_a), which here is diagonal in
 * the headings: each residual is linear in the translations and depends on one heading at a time,
 * with d2/dtheta2 of -R_i t_ij = R_i t_ij, of r_j = -r_j, of -r_i r_ij = r_i r_ij.
 */
static void add_newton_terms(vfs_normal *H, const vfs_stage *S, const vfslam_pose *pose)
{
    const vfs_graph *G = S->graph;
    uint32_t k;
    for (k = 0; k < G->edge_count; ++k) {
        const vfs_edge_rec *E = &G->edges[k];
        const vfslam_pose *a = &pose[E->from], *b = &pose[E->to];
        double w[2], e[4], ci = cos(a->theta), si = sin(a->theta), hi, hj;
        double gx = ci * E->dx - si * E->dy, gy = si * E->dx + ci * E->dy;
        double qc = E->cos_dtheta * ci - E->sin_dtheta * si, qs = E->cos_dtheta * si + E->sin_dtheta * ci;
        if (!vfs_graph_edge_used(G, k)) continue;
        chordal_residual(E, pose, w, e);
        hi = w[0] * w[0] * (e[0] * gx + e[1] * gy) + w[1] * w[1] * (e[2] * qc + e[3] * qs);
        hj = -w[1] * w[1] * (e[2] * cos(b->theta) + e[3] * sin(b->theta));
        /* node 0 is the gauge: node k's block is k - 1, its heading entry the block's (2, 2) */
        if (E->from > 0) H->F.Hx[9 * H->diag_slot[E->from - 1] + 8] += hi;
        if (E->to > 0) H->F.Hx[9 * H->diag_slot[E->to - 1] + 8] += hj;
    }
}

/*
 * Two phases.  Newton steps (Levenberg-Marquardt on Gauss-Newton's J'J when Newton's Hessian is
 * not positive definite or its step does not lower F) while they lower F by more than rounding;
 * then, since the certificate needs the gradient small (its shift grows as |grad F|^2), steps
 * that F can no longer resolve, each kept only when the gradient at the new point is smaller (by
 * VFS_REFINE_GRADIENT_GAIN), until it is not.  A step reuses the last factorisation (a chord
 * step: only the gradient is new) while the last one cut the gradient by VFS_REFINE_CHORD_GAIN;
 * near the critical point the Hessian hardly changes, so that costs one factorisation less a step.
 */
#define VFS_REFINE_GRADIENT_GAIN 0.7
#define VFS_REFINE_CHORD_GAIN 0.25
int vfs_chordal_refine(const vfs_stage *S, vfslam_pose *pose, int *iterations, double *gradient_norm)
{
    uint32_t n = S->graph->node_count, k;
    size_t mark = S->scratch->used;
    vfslam_pose *trial = vfs_stage_alloc(S, sizeof(vfslam_pose) * n), *best = vfs_stage_alloc(S, sizeof(vfslam_pose) * n);
    double *dx = vfs_stage_alloc(S, sizeof(double) * 3 * (size_t)n);
    double F = vfs_chordal_objective(S->graph, pose), lambda = 0.0, best_gradient = INFINITY;
    double last_gradient = INFINITY, tolerance = VFS_REFINE_TOLERANCE;
    vfs_normal H;
    int rc, it, gradient_phase = 0, judge = 0, have_factor = 0;
    *iterations = 0;
    *gradient_norm = NAN;
    if (!trial || !best || !dx) {
        vfs_stage_free(S, trial, sizeof(vfslam_pose) * n);
        vfs_stage_free(S, best, sizeof(vfslam_pose) * n);
        vfs_stage_free(S, dx, sizeof(double) * 3 * (size_t)n);
        return vfs_stage_fail(S, VFSLAM_ERR_OUT_OF_MEMORY, "certificate: refinement: no memory");
    }
    for (k = 0; k < S->graph->edge_count; ++k) tolerance += DBL_EPSILON; /* m u, u = eps / 2, twice */
    rc = vfs_normal_analyze(&H, S, 1, "certificate: refinement");
    for (it = 0; rc == VFSLAM_OK && it < VFS_REFINE_MAX_ITERATIONS; ++it) {
        double promised = 0.0, Ft = NAN, g2 = 0.0, gnorm;
        int c;
        vfs_normal_assemble_with(&H, S, pose, lambda, chordal_rows);
        for (c = 0; c < H.n; ++c) g2 += H.g[c] * H.g[c];
        gnorm = 2.0 * sqrt(g2); /* F = sum r^2: its gradient is 2 J'r */
        if (judge && !(gnorm < VFS_REFINE_GRADIENT_GAIN * best_gradient)) {
            /* the last step was a gradient-phase step that did not pay: keep the best point */
            if (!(gnorm < best_gradient)) memcpy(pose, best, sizeof(vfslam_pose) * n);
            else best_gradient = gnorm;
            break;
        }
        if (gnorm < best_gradient) {
            best_gradient = gnorm;
            memcpy(best, pose, sizeof(vfslam_pose) * n);
        }
        if (gnorm == 0.0) break;
        if (have_factor && lambda == 0.0 && gnorm <= VFS_REFINE_CHORD_GAIN * last_gradient) {
            (void)vfs_normal_resolve(&H, dx); /* the chord step: the last factor, this gradient */
        } else {
            /* undamped: Newton (quadratic convergence near the critical point the map is close
             * to); damped: Levenberg-Marquardt on J'J, which cannot be indefinite */
            if (lambda == 0.0) add_newton_terms(&H, S, pose);
            rc = vfs_normal_solve(&H, dx);
            have_factor = rc == VFSLAM_OK && lambda == 0.0;
            if (rc == VFSLAM_ERR_RANK_DEFICIENT && gradient_phase) { rc = VFSLAM_OK; break; }
            if (rc == VFSLAM_ERR_RANK_DEFICIENT && lambda == 0.0) { lambda = 1e-6; rc = VFSLAM_OK; continue; }
            if (rc != VFSLAM_OK) break;
        }
        last_gradient = gnorm;
        /* the model's decrease, -g'dx (F's Gauss-Newton model is |r + J dx|^2): H.w holds the
         * step of both solves in the factor's order, as H.g the gradient */
        for (c = 0; c < H.n; ++c) promised -= H.g[c] * H.w[c];
        /* below what F's own evaluation can resolve (a sum of m terms: m u F), only the gradient
         * can tell a step's worth */
        if (!gradient_phase && !(promised > tolerance * F)) gradient_phase = 1;
        {
            double alpha = 1.0;
            int h;
            for (h = 0; h <= VFS_REFINE_HALVINGS; ++h, alpha *= 0.5) {
                memcpy(trial, pose, sizeof(vfslam_pose) * n);
                for (k = 1; k < n; ++k) {
                    int col = vfs_pose_column(k, 1);
                    trial[k].x += alpha * dx[col];
                    trial[k].y += alpha * dx[col + 1];
                    trial[k].theta = vfs_wrap_angle(trial[k].theta + alpha * dx[col + 2]);
                }
                Ft = vfs_chordal_objective(S->graph, trial);
                /* backtracking only for Newton's step far from the critical point: the damped
                 * step has its own safeguard, the gradient phase its own test */
                if (gradient_phase || lambda > 0.0 || (isfinite(Ft) && Ft < F)) break;
            }
        }
        ++*iterations;
        if (gradient_phase && isfinite(Ft)) {
            memcpy(pose, trial, sizeof(vfslam_pose) * n); /* judged by its gradient, next */
            F = Ft;
            judge = 1;
        } else if (isfinite(Ft) && Ft < F) {
            memcpy(pose, trial, sizeof(vfslam_pose) * n);
            F = Ft;
            lambda = lambda > 1e-9 ? lambda / 10.0 : 0.0;
        } else {
            lambda = lambda > 0.0 ? lambda * 10.0 : 1e-6;
            have_factor = 0;
            if (lambda > 1e8) break;
        }
    }
    if (rc == VFSLAM_OK && gradient_phase && it == VFS_REFINE_MAX_ITERATIONS)
        memcpy(pose, best, sizeof(vfslam_pose) * n);
    *gradient_norm = best_gradient;
    if (rc != VFSLAM_OK) rc = vfs_normal_error(S, rc, &H, "certificate: refinement");
    vfs_normal_free(&H);
    S->scratch->used = mark;
    vfs_stage_free(S, trial, sizeof(vfslam_pose) * n);
    vfs_stage_free(S, best, sizeof(vfslam_pose) * n);
    vfs_stage_free(S, dx, sizeof(double) * 3 * (size_t)n);
    return rc;
}

int vfs_certify(const vfs_stage *S, const vfslam_pose *pose, vfslam_pose *chordal,
                vfslam_certificate *c)
{
    uint32_t n = S->graph->node_count, escape;
    double t0 = vfs_now_ms(S->config), t1, *direction = NULL;
    int rc;
    vfs_certificate_not_run(c);
    vfs_stage_clear_error(S); /* so that a failure below can tell whether a stage said why */
    memcpy(chordal, pose, sizeof(vfslam_pose) * n);
    if (n < 2) return VFSLAM_OK;
    rc = vfs_chordal_refine(S, chordal, &c->refine_iterations, &c->gradient_norm);
    t1 = vfs_now_ms(S->config);
    c->ms_refine = t1 - t0;
    if (vfs_resource_error(rc)) return rc;
    if (rc != VFSLAM_OK) {
        /* no critical point to check (the refinement's normal equations failed): undecided; the
         * solve's own map stands */
        c->verdict = VFSLAM_CERTIFICATE_UNDECIDED;
        memcpy(chordal, pose, sizeof(vfslam_pose) * n);
        return VFSLAM_OK;
    }
    direction = vfs_stage_calloc(S, (size_t)vfs_cert_dim(n), sizeof(double)); /* zero: no escape direction yet */
    if (!direction) return vfs_stage_fail(S, VFSLAM_ERR_OUT_OF_MEMORY, "certificate: no memory");
    rc = vfs_certificate_check(S, chordal, c, direction);
    c->ms_check = vfs_now_ms(S->config) - t1;
    c->objective_first = c->objective;
    t1 = vfs_now_ms(S->config);
    for (escape = 0; rc == VFSLAM_OK && c->verdict == VFSLAM_CERTIFICATE_REFUSED &&
                     escape < S->config->certify_escapes; ++escape) {
        int lowered = 0, iterations = 0;
        vfslam_pose *before = vfs_stage_alloc(S, sizeof(vfslam_pose) * n);
        vfslam_certificate again;
        vfs_certificate_not_run(&again);
        if (!before) { rc = VFSLAM_ERR_OUT_OF_MEMORY; break; }
        memcpy(before, chordal, sizeof(vfslam_pose) * n);
        rc = vfs_certificate_escape(S, chordal, direction, &lowered);
        if (rc == VFSLAM_OK && lowered) rc = vfs_chordal_refine(S, chordal, &iterations, &again.gradient_norm);
        c->escapes++;
        if (rc == VFSLAM_OK && lowered) rc = vfs_certificate_check(S, chordal, &again, direction);
        if (rc == VFSLAM_OK && lowered && again.objective < c->objective) {
            again.refine_iterations = c->refine_iterations + iterations;
            again.escapes = c->escapes;
            again.objective_first = c->objective_first;
            again.ms_refine = c->ms_refine;
            again.ms_check = c->ms_check;
            *c = again;
            c->escaped = c->verdict == VFSLAM_CERTIFICATE_CERTIFIED;
        } else {
            memcpy(chordal, before, sizeof(vfslam_pose) * n); /* the escape found nothing lower */
        }
        vfs_stage_free(S, before, sizeof(vfslam_pose) * n);
        if (rc == VFSLAM_OK && !lowered) break;
    }
    c->ms_escape = c->escapes ? vfs_now_ms(S->config) - t1 : 0.0;
    vfs_stage_free(S, direction, sizeof(double) * (size_t)vfs_cert_dim(n));
    /* a resource failure fails the solve (with the stage's message when it gave one); a
     * numerical one inside the check or the escape only leaves the verdict as it is */
    if (rc == VFSLAM_ERR_SOLVE_MEMORY_LIMIT) return rc; /* vfs_heap_admit said why */
    if (rc == VFSLAM_ERR_OUT_OF_MEMORY || rc == VFSLAM_ERR_SCRATCH)
        return S->message[0] ? rc : vfs_stage_fail(S, rc, "certificate: %s",
                                                   rc == VFSLAM_ERR_SCRATCH ? "scratch exhausted" : "no memory");
    return VFSLAM_OK;
}

int vfs_certify_bytes(const vfs_stage *S, size_t *bytes)
{
    uint32_t n = S->graph->node_count;
    size_t pose = vfs_heap_block(sizeof(vfslam_pose) * n), mark = S->scratch->used, b;
    vfs_normal N;
    int rc;
    if (n < 2) return VFSLAM_OK;
    /* the refinement: its three pose-sized arrays beside the 3x3-block factor */
    rc = vfs_normal_symbolic(&N, S, 1, 3);
    if (rc == VFSLAM_OK) {
        b = vfs_size_add(vfs_normal_predict(&N), 2 * pose + vfs_heap_block(sizeof(double) * 3 * (size_t)n));
        if (b > *bytes) *bytes = b;
    }
    vfs_normal_free(&N);
    S->scratch->used = mark;
    /* the check: the escape direction beside S' in 4x4 blocks and its arrays */
    if (rc == VFSLAM_OK) rc = vfs_normal_symbolic(&N, S, 1, 4);
    if (rc == VFSLAM_OK) {
        b = vfs_size_add(vfs_normal_predict(&N),
                         vfs_size_add(vfs_heap_array((size_t)vfs_cert_dim(n), sizeof(double)),
                                      vfs_certificate_check_extra(n, N.C->p[N.blocks], N.blocks)));
        if (b > *bytes) *bytes = b;
    }
    vfs_normal_free(&N);
    S->scratch->used = mark;
    return rc;
}
