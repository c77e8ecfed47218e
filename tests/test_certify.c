/*
 * The certificate of global optimality (DESIGN.md "Certificate").  It must say yes where the
 * map is the global optimum of the chordal problem (noise-free and noisy simulated cities, rings),
 * and no at a critical point that is not (a ring wound through one extra turn); the escape from
 * that refusal must reach a certified point with a lower objective.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "test_support.h"

#include "vfslam/io.h"

#include "core/internal.h"
#include "solve/certify.h"

/* a simulated city (with its GPS fixes when `gps`) solved with `cfg`; the handle is tracked, its
 * arena exactly vfslam_required_bytes() */
static vfslam_t *solved_city(const vfslam_sim_config *sc, const vfslam_config *cfg, int gps,
                             vfslam_solve_stats *st)
{
    vfslam_sim_graph g;
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_t *slam;
    assert_code(vfslam_sim_generate(sc, &g), VFSLAM_OK);
    lim = vfslam_sim_limits(&g);
    slam = vt_track(vt_make(&lim, cfg));
    assert_code(vfslam_sim_feed(&g, slam, gps), VFSLAM_OK);
    vfslam_sim_free(&g);
    assert_code(vfslam_solve(slam, st), VFSLAM_OK);
    return slam;
}

/* a simulated city solved with the default settings and the certificate in `mode` */
static vfslam_t *city(uint64_t seed, uint32_t keyframes, int noise_free, vfslam_certify_mode mode,
                      vfslam_solve_stats *st)
{
    vfslam_sim_config sc;
    vfslam_config cfg;
    vfslam_sim_config_default(&sc);
    sc.seed = seed;
    sc.keyframes = keyframes;
    sc.noise_free = noise_free;
    vfslam_config_default(&cfg);
    cfg.certify = mode;
    return solved_city(&sc, &cfg, 0, st);
}

static void test_noise_free_city_certified(void **state)
{
    vfslam_solve_stats st;
    vfslam_certificate c;
    vfslam_t *slam = city(3, 600, 1, VFSLAM_CERTIFY_CHECK, &st);
    (void)state;
    assert_int_equal(st.certificate.verdict, VFSLAM_CERTIFICATE_CERTIFIED);
    /* exact data: the chordal optimum is 0, and the bound proves no map is below ~0 */
    assert_true(st.certificate.objective < 1e-16);
    assert_true(st.certificate.lower_bound <= st.certificate.objective);
    assert_true(st.certificate.lower_bound > -1e-6);
    assert_true(st.certificate.eta >= 0.0 && st.certificate.eta <= 1e-10 * 1e6);
    assert_true(st.ms_certify >= st.certificate.ms_refine);
    /* the handle's copy is the stats' */
    assert_code(vfslam_get_certificate(slam, &c), VFSLAM_OK);
    assert_memory_equal(&c, &st.certificate, sizeof c);
    vt_release(slam);
}

static void test_noisy_cities_certified(void **state)
{
    uint64_t seed;
    (void)state;
    for (seed = 1; seed <= 3; ++seed) {
        vfslam_solve_stats st;
        vfslam_t *slam = city(seed, 1500, 0, VFSLAM_CERTIFY_CHECK, &st);
        const vfslam_certificate *c = &st.certificate;
        assert_int_equal(c->verdict, VFSLAM_CERTIFICATE_CERTIFIED);
        assert_true(c->objective > 1.0);
        assert_true(c->lower_bound <= c->objective);
        assert_true(c->relative_gap >= 0.0 && c->relative_gap <= 1e-6);
        assert_true(c->gradient_norm < 1e-6);
        assert_true(c->rounding > 0.0);
        assert_true(isnan(c->lambda_min));
        assert_int_equal(c->escapes, 0);
        vt_release(slam);
    }
}

/* A ring of n keyframes on a circle of radius 10 m, every edge noisy; the solve's map and its
 * certificate, and the handle (tracked) for the stage tests below. */
#define RING 40
static vfslam_t *ring(vt_graph *g, vfslam_solve_stats *st)
{
    vt_rng r = {77};
    vfslam_config cfg;
    uint32_t k;
    vt_graph_init(g, RING, RING);
    for (k = 0; k < RING; ++k) {
        double a = 2.0 * VT_PI * k / RING;
        g->ids[k] = 1000 + (int64_t)k;
        g->truth[k].x = 10.0 * sin(a);
        g->truth[k].y = 10.0 - 10.0 * cos(a);
        g->truth[k].theta = remainder(a, 2.0 * VT_PI);
    }
    for (k = 0; k < RING; ++k) vt_graph_edge(g, k, (k + 1) % RING, 0.05, 0.02, 1.0, &r);
    vfslam_config_default(&cfg);
    cfg.certify = VFSLAM_CERTIFY_CHECK;
    cfg.outliers = VFSLAM_OUTLIERS_KEEP;
    return vt_track(vt_graph_solve(g, &cfg, st));
}

/* The global optimum's headings turned through one extra turn around the ring, positions kept:
 * every edge's heading then disagrees by 2 pi / n, and no small step undoes the winding. */
static void wound(const vfslam_t *slam, vfslam_pose *pose)
{
    uint32_t k;
    for (k = 0; k < RING; ++k) {
        int64_t id;
        assert_code(vfslam_node_id(slam, k, &id), VFSLAM_OK);
        assert_code(vfslam_get_pose(slam, id, &pose[k], NULL), VFSLAM_OK);
        pose[k].theta = remainder(pose[k].theta + 2.0 * VT_PI * k / RING, 2.0 * VT_PI);
    }
}

static void test_ring_certified(void **state)
{
    vt_graph g;
    vfslam_solve_stats st;
    vfslam_t *slam = ring(&g, &st);
    (void)state;
    assert_int_equal(st.certificate.verdict, VFSLAM_CERTIFICATE_CERTIFIED);
    assert_true(st.certificate.relative_gap <= 1e-6);
    vt_graph_free(&g);
    vt_release(slam);
}

/* vfs_certify from the wound ring (its solve's certificate in *st), with `escapes` escapes */
static void certify_wound_ring(uint32_t escapes, vfslam_solve_stats *st, vfslam_certificate *c)
{
    vt_graph g;
    vfslam_t *slam = ring(&g, st);
    vfs_graph G = vfs_graph_of(slam);
    vfs_stage S = vfs_stage_of(slam, &G);
    vfslam_config cfg = *S.config;
    vfslam_pose start[RING], chordal[RING];
    cfg.certify_escapes = escapes;
    S.config = &cfg;
    wound(slam, start);
    assert_code(vfs_certify(&S, start, chordal, c), VFSLAM_OK);
    vt_graph_free(&g);
    vt_release(slam);
}

/* The refusal: a wound ring refined to a critical point of F is not the global optimum, and the
 * check says so, with a negative lambda_min; without escapes the verdict stays. */
static void test_wound_ring_refused(void **state)
{
    vfslam_solve_stats st;
    vfslam_certificate c;
    (void)state;
    certify_wound_ring(0, &st, &c);
    print_message("wound ring: F %.6g against %.6g at the optimum, lambda_min %.3g, |grad| %.2g\n",
                  c.objective, st.certificate.objective, c.lambda_min, c.gradient_norm);
    assert_int_equal(c.verdict, VFSLAM_CERTIFICATE_REFUSED);
    assert_true(c.lambda_min < 0.0);
    assert_true(c.gradient_norm < 1e-6);             /* a critical point, not just any point */
    assert_true(c.objective > 1.5 * st.certificate.objective);
    assert_true(isinf(c.lower_bound) && c.lower_bound < 0.0);
    assert_int_equal(c.escapes, 0);
}

/* The escape: from the refused critical point, one staircase step reaches the certified optimum. */
static void test_wound_ring_escapes(void **state)
{
    vfslam_solve_stats st;
    vfslam_certificate c;
    (void)state;
    certify_wound_ring(1, &st, &c);
    print_message("escape: F %.9g -> %.9g (optimum %.9g), %.2f ms\n", c.objective_first, c.objective,
                  st.certificate.objective, c.ms_escape);
    assert_int_equal(c.escapes, 1);
    assert_int_equal(c.escaped, 1);
    assert_int_equal(c.verdict, VFSLAM_CERTIFICATE_CERTIFIED);
    assert_true(c.objective < c.objective_first);
    /* the optimum the solve certified, to the precision of both refinements */
    assert_true(fabs(c.objective - st.certificate.objective) <= 1e-9 * st.certificate.objective);
    assert_true(c.ms_escape > 0.0);
}

/* The public ring (Vertigo's, ../shared/datasets): certified as solved; wound through one extra
 * turn in node order and made critical, refused; one escape back to the certified optimum. */
static void test_public_ring_wound(void **state)
{
    const char *path = vt_require_dataset("ring.g2o");
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_file_report rep;
    vfslam_config cfg;
    vfslam_solve_stats st;
    vfslam_certificate c;
    vfslam_pose *start, *chordal;
    vfslam_t *slam;
    vfs_graph G;
    vfs_stage S;
    uint32_t n, k;
    (void)state;
    assert_code(vfslam_file_scan(path, &lim, &rep), VFSLAM_OK);
    vfslam_config_default(&cfg);
    cfg.certify = VFSLAM_CERTIFY_CHECK;
    slam = vt_track(vt_make(&lim, &cfg));
    assert_code(vfslam_file_load(slam, path, &rep), VFSLAM_OK);
    assert_code(vfslam_solve(slam, &st), VFSLAM_OK);
    assert_int_equal(st.certificate.verdict, VFSLAM_CERTIFICATE_CERTIFIED);
    n = vfslam_node_count(slam);
    start = malloc(sizeof *start * n);
    chordal = malloc(sizeof *chordal * n);
    assert_true(start && chordal);
    for (k = 0; k < n; ++k) {
        int64_t id;
        assert_code(vfslam_node_id(slam, k, &id), VFSLAM_OK);
        assert_code(vfslam_get_pose(slam, id, &start[k], NULL), VFSLAM_OK);
        start[k].theta = remainder(start[k].theta + 2.0 * VT_PI * k / n, 2.0 * VT_PI);
    }
    G = vfs_graph_of(slam);
    S = vfs_stage_of(slam, &G);
    assert_code(vfs_certify(&S, start, chordal, &c), VFSLAM_OK);
    print_message("ring wound: F %.6g refused (lambda_min %.3g), escape to %.9g (optimum %.9g): %s\n",
                  c.objective_first, c.lambda_min, c.objective, st.certificate.objective,
                  c.verdict == VFSLAM_CERTIFICATE_CERTIFIED ? "certified" : "refused");
    assert_true(c.objective_first > 2.0 * st.certificate.objective);
    assert_int_equal(c.escapes, 1);
    assert_int_equal(c.verdict, VFSLAM_CERTIFICATE_CERTIFIED);
    assert_int_equal(c.escaped, 1);
    assert_true(fabs(c.objective - st.certificate.objective) <= 1e-9 * st.certificate.objective);
    free(start);
    free(chordal);
    vt_release(slam);
}

/* Every method, both outlier modes, with and without GPS (georeferenced), false closures in
 * the graph, on an arena of exactly vfslam_required_bytes(): the certificate needs no scratch
 * beyond the solve's plan, and it certifies the map of the edges the solve kept. */
static void test_every_setting_certified(void **state)
{
    int method, outliers, gps;
    (void)state;
    for (method = VFSLAM_METHOD_SEED; method <= VFSLAM_METHOD_FULL; ++method)
        for (outliers = 0; outliers <= 1; ++outliers)
            for (gps = 0; gps <= 1; ++gps) {
                vfslam_sim_config sc;
                vfslam_config cfg;
                vfslam_solve_stats st;
                vfslam_t *slam;
                vfslam_sim_config_default(&sc);
                sc.seed = 11;
                sc.keyframes = 700;
                sc.gps_every = gps ? 10 : 0;
                sc.false_loop_fraction = outliers ? 0.1 : 0.0;
                vfslam_config_default(&cfg);
                cfg.method = (vfslam_method)method;
                cfg.outliers = outliers ? VFSLAM_OUTLIERS_REJECT : VFSLAM_OUTLIERS_KEEP;
                cfg.certify = VFSLAM_CERTIFY_RESTART;
                slam = solved_city(&sc, &cfg, gps, &st);
                if (st.certificate.verdict != VFSLAM_CERTIFICATE_CERTIFIED)
                    print_error("method %d outliers %d gps %d: verdict %d, F %g, eta %g, |grad| %g\n", method,
                                outliers, gps, (int)st.certificate.verdict, st.certificate.objective,
                                st.certificate.eta, st.certificate.gradient_norm);
                assert_int_equal(st.certificate.verdict, VFSLAM_CERTIFICATE_CERTIFIED);
                assert_true(st.certificate.relative_gap <= 1e-6);
                vt_release(slam);
            }
}

/* A cap below the shift the proof needs: the bound is still proven and reported, the verdict is
 * undecided (not certified within the gap asked for, and no evidence against), and no escape runs. */
static void test_cap_below_the_proof_is_undecided(void **state)
{
    vfslam_solve_stats st;
    vfslam_config cfg;
    vfslam_t *slam = NULL;
    uint64_t seed;
    double eta = 0.0;
    (void)state;
    /* a city whose proof needs a positive shift (at a critical point exact enough, 0 suffices) */
    for (seed = 5; seed < 15 && !(eta > 0.0); ++seed) {
        if (slam) vt_release(slam);
        slam = city(seed, 800, 0, VFSLAM_CERTIFY_CHECK, &st);
        assert_int_equal(st.certificate.verdict, VFSLAM_CERTIFICATE_CERTIFIED);
        eta = st.certificate.eta;
    }
    assert_true(eta > 0.0);
    assert_code(vfslam_get_config(slam, &cfg), VFSLAM_OK);
    cfg.certify_eta = 1e-300;
    assert_code(vfslam_set_config(slam, &cfg), VFSLAM_OK);
    assert_code(vfslam_solve(slam, &st), VFSLAM_OK);
    assert_int_equal(st.certificate.verdict, VFSLAM_CERTIFICATE_UNDECIDED);
    assert_true(isfinite(st.certificate.lower_bound) && st.certificate.lower_bound <= st.certificate.objective);
    assert_true(st.certificate.eta == eta);
    assert_true(isnan(st.certificate.lambda_min));
    assert_int_equal(st.certificate.escapes, 0);
    vt_release(slam);
}

/* RESTART: the g2o polish from the chordal optimum; the kept map is never worse. */
static void test_restart_never_worse(void **state)
{
    vfslam_solve_stats check, restart;
    vfslam_t *a = city(2, 1200, 0, VFSLAM_CERTIFY_CHECK, &check);
    vfslam_t *b = city(2, 1200, 0, VFSLAM_CERTIFY_RESTART, &restart);
    (void)state;
    assert_true(isnan(check.certificate.chi2_restart));
    assert_true(isfinite(restart.certificate.chi2_restart));
    assert_true(restart.chi2_final <= check.chi2_final);
    /* both polishes reach the same optimum here */
    assert_true(fabs(restart.certificate.chi2_restart - check.chi2_final) <= 1e-6 * check.chi2_final);
    vt_release(a);
    vt_release(b);
}

static void test_off_and_config(void **state)
{
    vfslam_solve_stats st;
    vfslam_certificate c;
    vfslam_config cfg;
    vfslam_t *slam = city(4, 200, 0, VFSLAM_CERTIFY_OFF, &st);
    (void)state;
    assert_int_equal(st.certificate.verdict, VFSLAM_CERTIFICATE_NOT_RUN);
    assert_true(isnan(st.certificate.objective));
    assert_true(st.ms_certify == 0.0);
    assert_code(vfslam_get_certificate(slam, &c), VFSLAM_OK);
    assert_int_equal(c.verdict, VFSLAM_CERTIFICATE_NOT_RUN);
    assert_code(vfslam_get_certificate(slam, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_certificate(NULL, &c), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_config(slam, &cfg), VFSLAM_OK);
    cfg.certify = (vfslam_certify_mode)3;
    assert_code(vfslam_set_config(slam, &cfg), VFSLAM_ERR_INVALID_ARGUMENT);
    cfg.certify = VFSLAM_CERTIFY_CHECK;
    cfg.certify_eta = 0.0;
    assert_code(vfslam_set_config(slam, &cfg), VFSLAM_ERR_INVALID_ARGUMENT);
    cfg.certify_eta = NAN;
    assert_code(vfslam_set_config(slam, &cfg), VFSLAM_ERR_INVALID_ARGUMENT);
    cfg.certify_eta = 1e-10;
    cfg.certify_escapes = 101;
    assert_code(vfslam_set_config(slam, &cfg), VFSLAM_ERR_INVALID_ARGUMENT);
    /* the rejected configs changed nothing: still off */
    assert_code(vfslam_get_config(slam, &cfg), VFSLAM_OK);
    assert_int_equal(cfg.certify, VFSLAM_CERTIFY_OFF);
    /* switched on between solves: the next solve certifies */
    cfg.certify = VFSLAM_CERTIFY_CHECK;
    assert_code(vfslam_set_config(slam, &cfg), VFSLAM_OK);
    assert_code(vfslam_solve(slam, &st), VFSLAM_OK);
    assert_int_equal(st.certificate.verdict, VFSLAM_CERTIFICATE_CERTIFIED);
    vt_release(slam);
}

/* Streaming: vfslam_update carries the verdict of its solve, and the exact shortcut (new
 * keyframes only) keeps it with the bound lowered by eta for each new rotation. */
static void test_streaming_carries_the_verdict(void **state)
{
    vfslam_sim_config sc;
    vfslam_sim_graph g;
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_config cfg;
    vfslam_solve_stats st;
    vfslam_certificate c;
    vfslam_t *slam;
    uint32_t k, certified = 0, solves = 0, added = 0;
    (void)state;
    vfslam_sim_config_default(&sc);
    sc.keyframes = 400;
    sc.seed = 9;
    assert_code(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    lim = vfslam_sim_limits(&g);
    vfslam_config_default(&cfg);
    cfg.certify = VFSLAM_CERTIFY_CHECK;
    cfg.policy = VFSLAM_POLICY_LOOP_CLOSURE;
    slam = vt_track(vt_make(&lim, &cfg));
    for (k = 0; k < g.edge_count; ++k) {
        int solved = 0;
        /* keyframes as they come: up to the newer end of this edge (ids are 0, 1, 2, ...) */
        while (added < g.node_count && g.ids[added] <= g.edges[k].to_id) {
            assert_code(vfslam_add_keyframe(slam, g.ids[added], (double)added), VFSLAM_OK);
            ++added;
        }
        assert_code(vfslam_add_edge(slam, &g.edges[k]), VFSLAM_OK);
        assert_code(vfslam_update(slam, &solved, &st), VFSLAM_OK);
        if (!solved) continue;
        ++solves;
        assert_code(vfslam_get_certificate(slam, &c), VFSLAM_OK);
        assert_int_equal(c.verdict, st.certificate.verdict);
        assert_true(c.objective == st.certificate.objective || (isnan(c.objective) && isnan(st.certificate.objective)));
        if (c.verdict == VFSLAM_CERTIFICATE_CERTIFIED) ++certified;
    }
    assert_true(solves > 10);
    assert_int_equal(certified, solves);
    vfslam_sim_free(&g);
    vt_release(slam);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_teardown(test_noise_free_city_certified, vt_release_tracked),
        cmocka_unit_test_teardown(test_noisy_cities_certified, vt_release_tracked),
        cmocka_unit_test_teardown(test_ring_certified, vt_release_tracked),
        cmocka_unit_test_teardown(test_wound_ring_refused, vt_release_tracked),
        cmocka_unit_test_teardown(test_wound_ring_escapes, vt_release_tracked),
        cmocka_unit_test_teardown(test_public_ring_wound, vt_release_tracked),
        cmocka_unit_test_teardown(test_restart_never_worse, vt_release_tracked),
        cmocka_unit_test_teardown(test_cap_below_the_proof_is_undecided, vt_release_tracked),
        cmocka_unit_test_teardown(test_every_setting_certified, vt_release_tracked),
        cmocka_unit_test_teardown(test_off_and_config, vt_release_tracked),
        cmocka_unit_test_teardown(test_streaming_carries_the_verdict, vt_release_tracked),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
