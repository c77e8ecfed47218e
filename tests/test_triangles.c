/* §2 equations: regular and degenerate triangles, turning in place, repeated edges, §8.1 weights. */
#include <complex.h>
#include <math.h>
#include <stdlib.h>

#include "test_support.h"
#include "core/internal.h"
#include "equations/equations.h"

static const vfslam_method methods[3] = {VFSLAM_METHOD_SEED, VFSLAM_METHOD_DECOUPLED, VFSLAM_METHOD_FULL};

/* A one-edge handle holding the measurement (dx, dy, dtheta). */
static vfslam_t *one_edge(double dx, double dy, double dth, const double info[6], double eps)
{
    vfslam_limits lim = {2, 1, 0, 0, 0};
    vfslam_config cfg;
    vfslam_edge e;
    vfslam_t *slam;
    vfslam_config_default(&cfg);
    cfg.eps_thres = eps;
    slam = vt_make(&lim, &cfg);
    assert_int_equal(vfslam_add_keyframe(slam, 10, 0), VFSLAM_OK);
    assert_int_equal(vfslam_add_keyframe(slam, 20, 0), VFSLAM_OK);
    e.from_id = 10; e.to_id = 20; e.dx = dx; e.dy = dy; e.dtheta = dth;
    e.sensor = VFSLAM_SENSOR_LIDAR;
    if (info) { int k; for (k = 0; k < 6; ++k) e.information[k] = info[k]; }
    else vt_diag_info(e.information, 100, 100, 1000);
    assert_int_equal(vfslam_add_edge(slam, &e), VFSLAM_OK);
    return slam;
}

/* residual of equation v at the given global virtual nodes (4 complex: 1x, 1y, 2x, 2y); *used
 * (unless NULL) grows by the triplets that took part, since an equation with none is 0 anywhere */
static double complex residual(const vfslam_t *slam, int v, const double complex pv[4], int *used)
{
    vfs_ctriplet all[VFS_TRIPLETS_PER_EDGE];
    const vfs_ctriplet *T = &all[v * VFS_TRIPLETS_PER_EQ];
    double complex r = 0;
    int k;
    vfs_edge_triplets(&slam->edges[0], 0, slam->config.eps_thres, all);
    for (k = 0; k < VFS_TRIPLETS_PER_EQ; ++k)
        if (T[k].col != VFS_NO_INDEX) {
            r += (T[k].re + I * T[k].im) * pv[T[k].col];
            if (used) ++*used;
        }
    return r;
}

/* the true virtual nodes of both frames after any similarity z -> s e^{i phi} z + c */
static void virtual_nodes(double dx, double dy, double dth, double s, double phi, double complex c,
                          double complex pv[4])
{
    double complex g = s * cexp(I * phi), R = cexp(I * dth), t = dx + I * dy;
    pv[0] = g * 1.0 + c;
    pv[1] = g * I + c;
    pv[2] = g * (R + t) + c;
    pv[3] = g * (R * I + t) + c;
}

/* Solve g with each method (the rest of the config from `base`, or the defaults when NULL) and
 * require every pose within max_pos / max_ang of the truth. */
static void solve_with_every_method(const vt_graph *g, const vfslam_config *base, double max_pos,
                                    double max_ang)
{
    int mi;
    for (mi = 0; mi < 3; ++mi) {
        vfslam_config cfg;
        vfslam_t *slam;
        double ep, ea;
        if (base) cfg = *base;
        else vfslam_config_default(&cfg);
        cfg.method = methods[mi];
        slam = vt_graph_solve(g, &cfg, NULL);
        vt_pose_errors(slam, g->ids, g->truth, g->n, &ep, &ea);
        if (!(ep < max_pos && ea < max_ang))
            print_error("method %d: position error %g (limit %g), heading error %g (limit %g)\n",
                        (int)methods[mi], ep, max_pos, ea, max_ang);
        assert_true(ep < max_pos && ea < max_ang);
        vt_free(slam);
    }
}

static void regular_equations_hold_for_any_similarity(void **state)
{
    vt_rng r = {7};
    int trial;
    (void)state;
    for (trial = 0; trial < 100; ++trial) {
        double dx = 4 * vt_uniform(&r) - 2, dy = 4 * vt_uniform(&r) - 2, dth = 6 * vt_uniform(&r) - 3;
        double complex pv[4], moved[4];
        vfslam_t *slam = one_edge(dx, dy, dth, NULL, 1e-9);
        int used = 0, v, k;
        virtual_nodes(dx, dy, dth, 0.1 + 5 * vt_uniform(&r), 7 * vt_uniform(&r),
                      10 * vt_uniform(&r) - 5 * I, pv);
        assert_int_equal(slam->edges[0].kind[0], VFS_TRIANGLE_REGULAR);
        assert_int_equal(slam->edges[0].kind[1], VFS_TRIANGLE_REGULAR);
        assert_true(cabs(residual(slam, 0, pv, &used)) < 1e-9);
        assert_true(cabs(residual(slam, 1, pv, &used)) < 1e-9);
        /* a regular triangle ties three virtual nodes in each of the two equations */
        assert_int_equal(used, 2 * VFS_TRIPLETS_PER_EQ);
        /* Not a similarity: frame 2's virtual node v moved by 0.5.  Its coefficient w - 1 has
         * modulus sqrt(2) / |1 - j_v| >= 0.29 here (|t| < 2.9), so the residual is >= 0.14. */
        for (v = 0; v < 2; ++v) {
            for (k = 0; k < 4; ++k) moved[k] = pv[k];
            moved[2 + v] += 0.5 * cexp(I * (double)trial); /* any direction; r left as it was */
            assert_true(cabs(residual(slam, v, moved, NULL)) > 1e-3);
        }
        vt_free(slam);
    }
}

/* the four coincidences of procedures 2-3, each built exactly */
static void degenerate_cases_are_detected(void **state)
{
    const double th = 0.7;
    double complex R = cexp(I * th), t;
    vfslam_t *slam;
    (void)state;
    t = 1.0 - R; /* j_x = R + t = 1 = i_x */
    slam = one_edge(creal(t), cimag(t), th, NULL, 1e-9);
    assert_int_equal(slam->edges[0].kind[0], VFS_TRIANGLE_JV_AT_IX);
    assert_int_equal(slam->edges[0].kind[1], VFS_TRIANGLE_REGULAR);
    vt_free(slam);
    t = I - R; /* j_x = i_y */
    slam = one_edge(creal(t), cimag(t), th, NULL, 1e-9);
    assert_int_equal(slam->edges[0].kind[0], VFS_TRIANGLE_JV_AT_IY);
    vt_free(slam);
    t = 1.0 - R * I; /* j_y = i_x */
    slam = one_edge(creal(t), cimag(t), th, NULL, 1e-9);
    assert_int_equal(slam->edges[0].kind[1], VFS_TRIANGLE_JV_AT_IX);
    vt_free(slam);
    t = I - R * I; /* j_y = i_y */
    slam = one_edge(creal(t), cimag(t), th, NULL, 1e-9);
    assert_int_equal(slam->edges[0].kind[1], VFS_TRIANGLE_JV_AT_IY);
    vt_free(slam);
    /* the identity transform: both coincide */
    slam = one_edge(0, 0, 0, NULL, 1e-9);
    assert_int_equal(slam->edges[0].kind[0], VFS_TRIANGLE_JV_AT_IX);
    assert_int_equal(slam->edges[0].kind[1], VFS_TRIANGLE_JV_AT_IY);
    vt_free(slam);
}

static void eps_thres_decides_near_coincidence_and_set_config_rederives(void **state)
{
    vfslam_t *slam = one_edge(1e-7, 0, 0, NULL, 1e-9); /* |1 - j_x| = 1e-7 */
    vfslam_config cfg;
    (void)state;
    assert_int_equal(slam->edges[0].kind[0], VFS_TRIANGLE_REGULAR);
    vfslam_get_config(slam, &cfg);
    cfg.eps_thres = 1e-6;
    assert_int_equal(vfslam_set_config(slam, &cfg), VFSLAM_OK);
    assert_int_equal(slam->edges[0].kind[0], VFS_TRIANGLE_JV_AT_IX);
    vt_free(slam);
}

/* A chain whose every edge is one of the degenerate shapes, closed into a loop: exact recovery
 * with every method, and small errors with noise. */
static void degenerate_edges_solve_exactly(void **state)
{
    const double th = 0.7;
    double complex R = cexp(I * th);
    double complex shapes[4] = {1.0 - R, I - R, 1.0 - R * I, I - R * I};
    vt_graph g;
    vt_rng r = {3};
    uint32_t k;
    vfslam_config noisy;
    (void)state;
    vt_graph_init(&g, 41, 41);
    for (k = 0; k < g.n; ++k) g.ids[k] = 5 * (int64_t)k - 100;
    g.truth[0].x = 2; g.truth[0].y = -1; g.truth[0].theta = 0.3;
    for (k = 1; k < g.n; ++k) {
        double complex t = shapes[k % 4], p0 = g.truth[k - 1].x + I * g.truth[k - 1].y;
        double complex p = p0 + cexp(I * g.truth[k - 1].theta) * t;
        g.truth[k].x = creal(p); g.truth[k].y = cimag(p);
        g.truth[k].theta = g.truth[k - 1].theta + th;
    }
    for (k = 0; k + 1 < g.n; ++k) vt_graph_edge(&g, k, k + 1, 0.05, 0.01, 0.0, &r);
    vt_graph_edge(&g, 0, g.n - 1, 0.05, 0.01, 0.0, &r);
    solve_with_every_method(&g, NULL, 1e-6, 1e-6);
    /* with noise the degenerate rows are approximations: still a sane map */
    g.m = 0;
    for (k = 0; k + 1 < g.n; ++k) vt_graph_edge(&g, k, k + 1, 0.05, 0.01, 0.2, &r);
    vt_graph_edge(&g, 0, g.n - 1, 0.05, 0.01, 0.2, &r);
    vfslam_config_default(&noisy);
    noisy.eps_thres = 1e-3;
    solve_with_every_method(&g, &noisy, 0.5, 0.1);
    vt_graph_free(&g);
}

/* A robot that turns on the spot between moves: zero-translation edges. */
static void turning_in_place_solves_exactly(void **state)
{
    vt_graph g;
    vt_rng r = {11};
    uint32_t k;
    (void)state;
    vt_graph_init(&g, 60, 80);
    for (k = 0; k < g.n; ++k) g.ids[k] = (int64_t)k;
    for (k = 1; k < g.n; ++k) {
        g.truth[k] = g.truth[k - 1];
        if (k % 2) g.truth[k].theta += 0.9 * (k % 4 == 1 ? 1 : -1); /* turn in place */
        else {
            g.truth[k].x += 1.3 * cos(g.truth[k].theta);
            g.truth[k].y += 1.3 * sin(g.truth[k].theta);
        }
    }
    for (k = 0; k + 1 < g.n; ++k) vt_graph_edge(&g, k, k + 1, 0.05, 0.01, 0.0, &r);
    for (k = 0; k + 10 < g.n; k += 7) vt_graph_edge(&g, k, k + 10, 0.05, 0.01, 0.0, &r);
    solve_with_every_method(&g, NULL, 1e-6, 1e-6);
    vt_graph_free(&g);
}

static void repeated_edges_between_one_pair(void **state)
{
    vt_graph g;
    vt_rng r = {5};
    uint32_t k;
    (void)state;
    vt_graph_init(&g, 30, 200);
    for (k = 0; k < g.n; ++k) {
        g.ids[k] = 1000 - 3 * (int64_t)k;
        g.truth[k].x = k * 0.8; g.truth[k].y = sin(k * 0.3) * 2; g.truth[k].theta = 0.2 * k;
    }
    for (k = 0; k + 1 < g.n; ++k) {
        vt_graph_edge(&g, k, k + 1, 0.05, 0.01, 0.0, &r);
        vt_graph_edge(&g, k, k + 1, 0.05, 0.01, 0.0, &r); /* the same measurement twice */
        vt_graph_edge(&g, k + 1, k, 0.05, 0.01, 0.0, &r); /* and reversed */
    }
    solve_with_every_method(&g, NULL, 1e-6, 1e-6);
    vt_graph_free(&g);
}

/* §8.1: the residual covariance (whose half-trace the record keeps) equals G Sigma G' with G the numerical Jacobian of the
 * residual (at the true virtual nodes) with respect to the measurement. */
static void residual_covariance_matches_numerical_propagation(void **state)
{
    const double info[6] = {40, -6, 3, 300, 9, 2000};
    const double dx = 0.9, dy = 0.4, dth = 0.6, h = 1e-6;
    vfslam_t *slam = one_edge(dx, dy, dth, info, 1e-9);
    const vfs_edge_rec *E = &slam->edges[0];
    double complex pv[4];
    int v, c, a, b;
    (void)state;
    virtual_nodes(dx, dy, dth, 1.0, 0.0, 0.0, pv);
    for (v = 0; v < 2; ++v) {
        double G[2][3], S[3][3], want[2][2] = {{0, 0}, {0, 0}}, cov[6], eq_cov[VFS_EQ_PER_EDGE][3];
        for (c = 0; c < 3; ++c) {
            double m[3] = {dx, dy, dth};
            double complex rp, rm;
            vfslam_t *sp, *sm;
            m[c] += h;
            sp = one_edge(m[0], m[1], m[2], info, 1e-9);
            m[c] -= 2 * h;
            sm = one_edge(m[0], m[1], m[2], info, 1e-9);
            rp = residual(sp, v, pv, NULL);
            rm = residual(sm, v, pv, NULL);
            G[0][c] = creal(rp - rm) / (2 * h);
            G[1][c] = cimag(rp - rm) / (2 * h);
            vt_free(sp);
            vt_free(sm);
        }
        vfs_edge_cov(E, cov);
        assert_int_equal(vfs_edge_residual_covariances(E, slam->config.eps_thres, eq_cov), VFSLAM_OK);
        /* the record keeps the half-trace, the weight's variance */
        assert_true(E->eq_s2[v] == 0.5 * (eq_cov[v][0] + eq_cov[v][2]));
        S[0][0] = cov[0]; S[0][1] = S[1][0] = cov[1]; S[0][2] = S[2][0] = cov[2];
        S[1][1] = cov[3]; S[1][2] = S[2][1] = cov[4]; S[2][2] = cov[5];
        for (a = 0; a < 2; ++a)
            for (b = 0; b < 2; ++b) {
                int i, j;
                for (i = 0; i < 3; ++i)
                    for (j = 0; j < 3; ++j) want[a][b] += G[a][i] * S[i][j] * G[b][j];
            }
        assert_true(fabs(eq_cov[v][0] - want[0][0]) < 1e-6 * fabs(want[0][0]));
        assert_true(fabs(eq_cov[v][1] - want[0][1]) < 1e-6 * fabs(want[0][0]));
        assert_true(fabs(eq_cov[v][2] - want[1][1]) < 1e-6 * fabs(want[1][1]));
    }
    vt_free(slam);
}

/* The covariance of (dx, dy, dtheta) in i's frame is the g2o error's covariance rotated by
 * dtheta: with the information diagonal, the rotated matrix has the variances exchanged at 90°. */
static void measurement_covariance_is_rotated_into_the_from_frame(void **state)
{
    const double info[6] = {100, 0, 0, 1, 0, 50};
    vfslam_t *slam = one_edge(1, 0, VT_PI / 2, info, 1e-9);
    const vfs_edge_rec *E = &slam->edges[0];
    double cov[6];
    (void)state;
    vfs_edge_cov(E, cov);
    assert_true(fabs(cov[0] - 1.0) < 1e-12);   /* the weak axis now points along x */
    assert_true(fabs(cov[3] - 0.01) < 1e-12);
    assert_true(fabs(cov[1]) < 1e-12);
    assert_true(fabs(cov[5] - 0.02) < 1e-12);
    assert_true(vfs_edge_heading_variance(E) == cov[5]);
    vt_free(slam);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(regular_equations_hold_for_any_similarity),
        cmocka_unit_test(degenerate_cases_are_detected),
        cmocka_unit_test(eps_thres_decides_near_coincidence_and_set_config_rederives),
        cmocka_unit_test(degenerate_edges_solve_exactly),
        cmocka_unit_test(turning_in_place_solves_exactly),
        cmocka_unit_test(repeated_edges_between_one_pair),
        cmocka_unit_test(residual_covariance_matches_numerical_propagation),
        cmocka_unit_test(measurement_covariance_is_rotated_into_the_from_frame),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
