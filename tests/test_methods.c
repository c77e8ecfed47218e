/* §8: decoupled frames and the Gauss-Newton polish; both weightings and both factorisations. */
#include <math.h>
#include <stdlib.h>

#include "test_support.h"
#include "core/internal.h"

static vfslam_t *solve_city(uint32_t n, uint64_t seed, int noise_free, const vfslam_config *cfg,
                            vfslam_sim_graph *g, vfslam_solve_stats *st)
{
    vfslam_sim_config sc;
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_t *slam;
    int rc;
    vfslam_sim_config_default(&sc);
    sc.keyframes = n;
    sc.seed = seed;
    sc.noise_free = noise_free;
    assert_int_equal(vfslam_sim_generate(&sc, g), VFSLAM_OK);
    lim = vfslam_sim_limits(g);
    slam = vt_make(&lim, cfg);
    assert_int_equal(vfslam_sim_feed(g, slam, 0), VFSLAM_OK);
    rc = vfslam_solve(slam, st);
    assert_int_equal(rc, VFSLAM_OK);
    return slam;
}

static void exact_recovery_every_method_weighting_and_backend(void **state)
{
    const uint32_t sizes[2] = {800, 10000};
    int s, method, w, lin;
    (void)state;
    for (s = 0; s < 2; ++s)
        for (method = VFSLAM_METHOD_DECOUPLED; method <= VFSLAM_METHOD_FULL; ++method)
            for (w = 0; w < 2; ++w)
                for (lin = 0; lin < 2; ++lin) {
                    vfslam_config cfg;
                    vfslam_sim_graph g;
                    vfslam_solve_stats st;
                    vfslam_t *slam;
                    double ep, ea;
                    if (s == 1 && w == 0) continue; /* the big one once per method and backend */
                    vfslam_config_default(&cfg);
                    cfg.method = (vfslam_method)method;
                    cfg.weighting = (vfslam_weighting)w;
                    cfg.linear_solver = (vfslam_linear_solver)lin;
                    slam = solve_city(sizes[s], 5 + (uint64_t)s, 1, &cfg, &g, &st);
                    vt_pose_errors(slam, g.ids, g.truth, g.node_count, &ep, &ea);
                    assert_true(ep < 1e-6);
                    assert_true(ea < 1e-6);
                    vt_free(slam);
                    vfslam_sim_free(&g);
                }
}

/* On noisy data: full <= decoupled <= seed in chi2, and QR and Cholesky polish to one optimum. */
static void polish_lowers_chi2_and_backends_agree(void **state)
{
    vfslam_config cfg;
    vfslam_sim_graph g;
    vfslam_solve_stats seed, dec, qr, chol;
    vfslam_t *slam;
    (void)state;
    vfslam_config_default(&cfg);
    cfg.method = VFSLAM_METHOD_SEED;
    slam = solve_city(2000, 17, 0, &cfg, &g, &seed); vt_free(slam); vfslam_sim_free(&g);
    cfg.method = VFSLAM_METHOD_DECOUPLED;
    slam = solve_city(2000, 17, 0, &cfg, &g, &dec); vt_free(slam); vfslam_sim_free(&g);
    cfg.method = VFSLAM_METHOD_FULL;
    cfg.linear_solver = VFSLAM_LINEAR_QR;
    slam = solve_city(2000, 17, 0, &cfg, &g, &qr); vt_free(slam); vfslam_sim_free(&g);
    cfg.linear_solver = VFSLAM_LINEAR_CHOLESKY;
    slam = solve_city(2000, 17, 0, &cfg, &g, &chol); vt_free(slam); vfslam_sim_free(&g);
    assert_true(dec.chi2_final <= seed.chi2_final);
    assert_true(qr.chi2_final <= dec.chi2_final);
    assert_true(qr.iterations >= 1);
    assert_true(fabs(qr.chi2_final - chol.chi2_final) <= 1e-8 * chol.chi2_final);
}

/* With outliers the two backends judge alike in a batch solve: every verdict and the optimum agree
 * (tests/test_streaming.c holds the same in a stream, where the QR hands its R to the innovation
 * test). */
static void backends_judge_outliers_alike(void **state)
{
    vfslam_sim_config sc;
    vfslam_sim_graph g;
    vfslam_solve_stats st[2];
    vfslam_t *slam[2];
    vfslam_limits lim;
    uint32_t k, rejected = 0;
    int lin;
    (void)state;
    vfslam_sim_config_default(&sc);
    sc.keyframes = 1500;
    sc.seed = 31;
    sc.false_loop_fraction = 0.2;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    lim = vfslam_sim_limits(&g);
    for (lin = 0; lin < 2; ++lin) {
        vfslam_config cfg;
        vfslam_config_default(&cfg);
        cfg.linear_solver = (vfslam_linear_solver)lin;
        slam[lin] = vt_make(&lim, &cfg);
        assert_int_equal(vfslam_sim_feed(&g, slam[lin], 0), VFSLAM_OK);
        assert_int_equal(vfslam_solve(slam[lin], &st[lin]), VFSLAM_OK);
    }
    for (k = 0; k < g.edge_count; ++k) {
        vfslam_edge_status a, b;
        assert_int_equal(vfslam_get_edge_status(slam[0], k, &a), VFSLAM_OK);
        assert_int_equal(vfslam_get_edge_status(slam[1], k, &b), VFSLAM_OK);
        assert_int_equal(a.verdict, b.verdict);
        rejected += a.verdict == VFSLAM_VERDICT_REJECTED_CYCLE || a.verdict == VFSLAM_VERDICT_REJECTED_CHI2;
    }
    assert_true(rejected > 0);
    assert_true(fabs(st[0].chi2_final - st[1].chi2_final) <= 1e-9 * st[1].chi2_final);
    vt_free(slam[0]);
    vt_free(slam[1]);
    vfslam_sim_free(&g);
}

/* The polished poses are a local minimum of the g2o objective: no coordinate move lowers it. */
static void polish_ends_at_a_minimum(void **state)
{
    vfslam_config cfg;
    vfslam_sim_graph g;
    vfslam_solve_stats st;
    vfslam_t *slam;
    double chi2;
    vt_rng r = {8};
    int k;
    (void)state;
    vfslam_config_default(&cfg);
    cfg.gn_relative_tolerance = 1e-12;
    slam = solve_city(600, 23, 0, &cfg, &g, &st);
    assert_int_equal(vfslam_chi2(slam, &chi2), VFSLAM_OK);
    assert_true(fabs(chi2 - st.chi2_final) <= 1e-12 * chi2);
    /* re-solving from scratch lands on the same optimum */
    {
        vfslam_solve_stats again;
        assert_int_equal(vfslam_solve(slam, &again), VFSLAM_OK);
        assert_true(fabs(again.chi2_final - st.chi2_final) <= 1e-9 * chi2);
    }
    /* along any single coordinate the Newton step |g / H| from the result is negligible */
    {
        vfslam_pose *poses = malloc(sizeof *poses * g.node_count);
        vfs_graph G = vfs_graph_of(slam);
        for (k = 0; k < (int)g.node_count; ++k) poses[k] = slam->pose[k];
        for (k = 0; k < 60; ++k) {
            uint32_t node = 1 + (uint32_t)(vt_uniform(&r) * (g.node_count - 1));
            double *coord = k % 3 == 0 ? &poses[node].x : k % 3 == 1 ? &poses[node].y : &poses[node].theta;
            double h = 1e-4, c0 = vfs_chi2_of(&G, poses), cp, cm, grad, curv, keep = *coord;
            *coord = keep + h; cp = vfs_chi2_of(&G, poses);
            *coord = keep - h; cm = vfs_chi2_of(&G, poses);
            *coord = keep;
            grad = (cp - cm) / (2 * h);
            curv = (cp - 2 * c0 + cm) / (h * h);
            assert_true(curv > 0);
            assert_true(fabs(grad / curv) < 1e-6);
        }
        free(poses);
    }
    vt_free(slam);
    vfslam_sim_free(&g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(exact_recovery_every_method_weighting_and_backend),
        cmocka_unit_test(polish_lowers_chi2_and_backends_agree),
        cmocka_unit_test(backends_judge_outliers_alike),
        cmocka_unit_test(polish_ends_at_a_minimum),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
