/*
 * §6 outlier removal: the cycle-consistency test before the solve, the chi2 test after it, and
 * what the API reports.  Cities come from the project's simulator, whose truth says which edges
 * are false; the public data sets (skipped when absent) must keep their chi2 targets with the
 * default config, which rejects.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "test_support.h"
#include "core/internal.h"
#include "outliers/cycle_internal.h"
#include "solve/plan.h"
#include "vfslam/io.h"

/* Position RMSE of the solved poses against `truth` after the best rigid 2-D motion (Kabsch). */
static double ate(const vfslam_t *slam, const int64_t *ids, const vfslam_pose *truth, uint32_t n)
{
    double ca[2] = {0, 0}, cb[2] = {0, 0}, h00 = 0, h01 = 0, h10 = 0, h11 = 0, th, c, s, sum = 0;
    vfslam_pose *est = malloc(sizeof *est * n);
    uint32_t k;
    assert_non_null(est);
    for (k = 0; k < n; ++k) {
        assert_int_equal(vfslam_get_pose(slam, ids[k], &est[k], NULL), VFSLAM_OK);
        ca[0] += est[k].x; ca[1] += est[k].y;
        cb[0] += truth[k].x; cb[1] += truth[k].y;
    }
    ca[0] /= n; ca[1] /= n; cb[0] /= n; cb[1] /= n;
    for (k = 0; k < n; ++k) {
        double ax = est[k].x - ca[0], ay = est[k].y - ca[1], bx = truth[k].x - cb[0], by = truth[k].y - cb[1];
        h00 += ax * bx; h01 += ax * by; h10 += ay * bx; h11 += ay * by;
    }
    th = atan2(h01 - h10, h00 + h11);
    c = cos(th); s = sin(th);
    for (k = 0; k < n; ++k) {
        double ax = est[k].x - ca[0], ay = est[k].y - ca[1];
        double dx = c * ax - s * ay + cb[0] - truth[k].x, dy = s * ax + c * ay + cb[1] - truth[k].y;
        sum += dx * dx + dy * dy;
    }
    free(est);
    return sqrt(sum / n);
}

/* vt_graph_init with ids 0 .. n-1 */
static void graph_init(vt_graph *g, uint32_t n, uint32_t mcap)
{
    uint32_t k;
    vt_graph_init(g, n, mcap);
    for (k = 0; k < n; ++k) g->ids[k] = (int64_t)k;
}

static int is_rejected(vfslam_verdict v)
{
    return v == VFSLAM_VERDICT_REJECTED_CYCLE || v == VFSLAM_VERDICT_REJECTED_CHI2;
}

/* Feed a simulated graph (optionally without its false closures) and solve it with `mode`. */
static vfslam_t *sim_solve(const vfslam_sim_graph *g, int drop_false, vfslam_outlier_mode mode,
                           vfslam_solve_stats *st)
{
    vfslam_sim_graph h = *g;
    vfslam_limits lim = vfslam_sim_limits(g);
    vfslam_config cfg;
    vfslam_t *slam;
    uint32_t k, m = 0;
    int rc;
    if (drop_false) {
        h.edges = malloc(sizeof *h.edges * g->edge_count);
        h.edge_is_false = calloc(g->edge_count, 1);
        assert_non_null(h.edges);
        assert_non_null(h.edge_is_false);
        for (k = 0; k < g->edge_count; ++k)
            if (!g->edge_is_false[k]) h.edges[m++] = g->edges[k];
        h.edge_count = m;
    }
    vfslam_config_default(&cfg);
    cfg.outliers = mode;
    slam = vt_make(&lim, &cfg);
    assert_int_equal(vfslam_sim_feed(&h, slam, 0), VFSLAM_OK);
    rc = vfslam_solve(slam, st);
    if (rc != VFSLAM_OK) fprintf(stderr, "solve: %s\n", vfslam_last_error(slam));
    assert_int_equal(rc, VFSLAM_OK);
    if (drop_false) {
        free(h.edges);
        free(h.edge_is_false);
    }
    return slam;
}

typedef struct score {
    uint32_t n_false, n_true, rej_false, rej_true, rejected;
} score;

static score score_of(const vfslam_t *slam, const vfslam_sim_graph *g)
{
    score s;
    uint32_t k;
    memset(&s, 0, sizeof s);
    for (k = 0; k < g->edge_count; ++k) {
        vfslam_edge_status es;
        int rej;
        assert_int_equal(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
        rej = is_rejected(es.verdict);
        s.rejected += (uint32_t)rej;
        if (g->edge_is_false[k]) {
            ++s.n_false;
            s.rej_false += (uint32_t)rej;
        } else if (g->edges[k].sensor == VFSLAM_SENSOR_LOOP_CLOSURE) {
            ++s.n_true;
            s.rej_true += (uint32_t)rej;
        } else {
            assert_false(rej); /* odometry is never rejected */
        }
    }
    return s;
}

/* The targets on one city: >= 95 % of false closures rejected, <= 2 % of true ones, final
 * ATE <= 1.3 x the ATE of the optimum of the clean graph. */
static void city_targets(const vfslam_sim_config *sc)
{
    vfslam_sim_graph g;
    vfslam_solve_stats st, st_clean;
    vfslam_t *slam, *clean;
    score s;
    double a, a_clean;
    assert_int_equal(vfslam_sim_generate(sc, &g), VFSLAM_OK);
    slam = sim_solve(&g, 0, VFSLAM_OUTLIERS_REJECT, &st);
    clean = sim_solve(&g, 1, VFSLAM_OUTLIERS_KEEP, &st_clean);
    s = score_of(slam, &g);
    a = ate(slam, g.ids, g.truth, g.node_count);
    a_clean = ate(clean, g.ids, g.truth, g.node_count);
    fprintf(stderr, "city %u kf, seed %llu, false %.2f, loop p %.2f: false %u/%u rejected, true %u/%u "
            "rejected, ATE %.4f (clean %.4f), outliers %.1f ms of %.1f\n", sc->keyframes,
            (unsigned long long)sc->seed, sc->false_loop_fraction, sc->loop_probability, s.rej_false,
            s.n_false, s.rej_true, s.n_true, a, a_clean, st.ms_outliers, st.ms_total);
    assert_true(s.n_true > 0);
    assert_true(s.n_false > 0); /* every caller asks for false closures */
    assert_true((double)s.rej_false >= 0.95 * (double)s.n_false);
    assert_true((double)s.rej_true <= 0.02 * (double)s.n_true);
    assert_true(a <= 1.3 * a_clean);
    assert_int_equal(st.edges_rejected, s.rejected);
    vt_free(slam);
    vt_free(clean);
    vfslam_sim_free(&g);
}

static void noise_free_city_nothing_rejected_exact_recovery(void **state)
{
    vfslam_sim_config sc;
    vfslam_sim_graph g;
    vfslam_solve_stats st;
    vfslam_t *slam;
    double ep, ea;
    uint32_t k;
    (void)state;
    vfslam_sim_config_default(&sc);
    sc.keyframes = 2000;
    sc.seed = 5;
    sc.noise_free = 1;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    slam = sim_solve(&g, 0, VFSLAM_OUTLIERS_REJECT, &st);
    assert_int_equal(st.edges_rejected, 0);
    assert_int_equal(st.edges_readmitted, 0);
    for (k = 0; k < g.edge_count; ++k) {
        vfslam_edge_status es;
        assert_int_equal(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
        assert_int_equal(es.verdict, VFSLAM_VERDICT_ACCEPTED);
    }
    vt_pose_errors(slam, g.ids, g.truth, g.node_count, &ep, &ea);
    assert_true(ep < 1e-6);
    assert_true(ea < 1e-6);
    vt_free(slam);
    vfslam_sim_free(&g);
}

/* Clean noisy cities: at most 2 % of the true closures rejected, and where nothing is rejected the
 * solution is the KEEP solution. */
static void clean_noisy_cities_keep_their_closures(void **state)
{
    const uint64_t seeds[3] = {3, 4, 11};
    int i;
    (void)state;
    for (i = 0; i < 3; ++i) {
        vfslam_sim_config sc;
        vfslam_sim_graph g;
        vfslam_solve_stats st, st_keep;
        vfslam_t *slam, *keep;
        score s;
        vfslam_sim_config_default(&sc);
        sc.keyframes = 3000;
        sc.seed = seeds[i];
        if (i == 2) { /* a noisier robot */
            sc.sigma_xy_m = 0.1;
            sc.sigma_theta_rad = 0.02;
        }
        assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
        slam = sim_solve(&g, 0, VFSLAM_OUTLIERS_REJECT, &st);
        keep = sim_solve(&g, 0, VFSLAM_OUTLIERS_KEEP, &st_keep);
        s = score_of(slam, &g);
        assert_true((double)s.rej_true <= 0.02 * (double)s.n_true);
        if (s.rejected == 0) {
            double c1, c2;
            assert_int_equal(vfslam_chi2(slam, &c1), VFSLAM_OK);
            assert_int_equal(vfslam_chi2(keep, &c2), VFSLAM_OK);
            assert_true(fabs(c1 - c2) <= 1e-9 * c2);
        }
        vt_free(slam);
        vt_free(keep);
        vfslam_sim_free(&g);
    }
}

static void cities_with_false_closures_meet_the_targets(void **state)
{
    const double fractions[3] = {0.05, 0.10, 0.20};
    int i, seed;
    (void)state;
    for (seed = 1; seed <= 2; ++seed)
        for (i = 0; i < 3; ++i) {
            vfslam_sim_config sc;
            vfslam_sim_config_default(&sc);
            sc.keyframes = 3000;
            sc.seed = (uint64_t)seed;
            sc.false_loop_fraction = fractions[i];
            city_targets(&sc);
        }
}

/* Every revisit detected: a dense graph where the bounded searches cannot reach clean
 * alternatives for some far-apart false closures; the chi2 test after the first solve takes
 * them out, and the final solve on the accepted set is the clean optimum.  This needs solve.c to
 * start that final solve from a fresh linear estimate: polished from the first solution, which
 * the false closures bent, it stalls far from the optimum (ATE 15 m instead of 0.24 m). */
static void dense_city_chi2_test_catches_what_the_cycle_test_cannot_reach(void **state)
{
    vfslam_sim_config sc;
    (void)state;
    vfslam_sim_config_default(&sc);
    sc.keyframes = 3000;
    sc.seed = 1;
    sc.loop_probability = 1.0;
    sc.false_loop_fraction = 0.2;
    city_targets(&sc);
}

/* A square loop of 40 exact measurements, its closure, and one gross false closure across it. */
static void single_gross_false_closure_on_a_small_loop(void **state)
{
    vt_graph g;
    vt_rng r = {7};
    vfslam_solve_stats st;
    vfslam_t *slam;
    vfslam_edge_status es;
    double ep, ea;
    uint32_t k;
    (void)state;
    graph_init(&g, 40, 64);
    for (k = 0; k < 40; ++k) {
        uint32_t side = k / 10, along = k % 10;
        static const double cx[4] = {0, 10, 10, 0}, cy[4] = {0, 0, 10, 10}, dx[4] = {1, 0, -1, 0},
                            dy[4] = {0, 1, 0, -1};
        g.truth[k].x = cx[side] + dx[side] * along;
        g.truth[k].y = cy[side] + dy[side] * along;
        g.truth[k].theta = side * (VT_PI / 2);
        if (g.truth[k].theta > VT_PI) g.truth[k].theta -= 2 * VT_PI;
    }
    for (k = 0; k + 1 < 40; ++k) vt_graph_edge(&g, k, k + 1, 0.05, 0.01, 0.0, &r);
    vt_graph_edge(&g, 39, 0, 0.05, 0.01, 0.0, &r);
    g.edges[g.m - 1].sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
    vt_graph_edge(&g, 10, 30, 0.05, 0.01, 0.0, &r); /* across the square, then made false: */
    g.edges[g.m - 1].dx = 3.0;
    g.edges[g.m - 1].dy = -4.0;
    g.edges[g.m - 1].dtheta = 2.0;
    g.edges[g.m - 1].sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
    slam = vt_graph_solve(&g, NULL, &st);
    assert_int_equal(st.edges_rejected, 1);
    for (k = 0; k < g.m; ++k) {
        assert_int_equal(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
        assert_int_equal(es.verdict, k == g.m - 1 ? VFSLAM_VERDICT_REJECTED_CYCLE : VFSLAM_VERDICT_ACCEPTED);
    }
    assert_int_equal(vfslam_get_edge_status(slam, g.m - 1, &es), VFSLAM_OK);
    assert_true(es.paths >= 2);
    assert_true(es.paths_disagreeing == es.paths);
    assert_non_null(strstr(es.reason, "cycle:"));
    assert_true(es.chi2 > 1000.0); /* against the solution it was left out of */
    /* the closure 39 -> 0 was compared and agreed */
    assert_int_equal(vfslam_get_edge_status(slam, g.m - 2, &es), VFSLAM_OK);
    assert_true(es.paths >= 1 && es.paths_disagreeing < es.paths);
    vt_pose_errors(slam, g.ids, g.truth, g.n, &ep, &ea);
    assert_true(ep < 1e-6 && ea < 1e-6);
    vt_free(slam);
    vt_graph_free(&g);
}

/* One loop of `n` 1 m steps with odometry noise 2 cm and 0.5 deg a step, closed by one closure
 * from the last keyframe: to the first (true, with its own noise), or to the keyframe half way
 * round claimed 1 m away (false, as Vertigo's random outliers are). */
static void long_loop(vt_graph *g, uint32_t n, int false_closure, uint64_t seed)
{
    vt_rng r = {seed};
    double radius = (double)n / (2.0 * VT_PI);
    uint32_t k;
    graph_init(g, n, n + 1);
    for (k = 0; k < n; ++k) {
        double a = 2.0 * VT_PI * (double)k / (double)n;
        g->truth[k].x = radius * sin(a);
        g->truth[k].y = radius - radius * cos(a);
        g->truth[k].theta = a > VT_PI ? a - 2.0 * VT_PI : a;
    }
    for (k = 0; k + 1 < n; ++k) vt_graph_edge(g, k, k + 1, 0.02, 0.5 * VT_PI / 180.0, 1.0, &r);
    if (!false_closure) {
        vt_graph_edge(g, n - 1, 0, 0.05, 0.01, 1.0, &r);
    } else {
        vt_graph_edge(g, n - 1, n / 2, 0.05, 0.01, 0.0, &r);
        g->edges[g->m - 1].dx = 1.0;
        g->edges[g->m - 1].dy = 0.3;
        g->edges[g->m - 1].dtheta = 0.1;
    }
    g->edges[g->m - 1].sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
}

/* Issue 15, item 1: a single loop of 600 keyframes, no alternative to its closure but the long
 * odometry chain.  The true closure is kept with the chi2 of `keep` (it is judged against the
 * innovation covariance, drift included, not its own); the false one is rejected.  Five seeds. */
static void one_long_loop_keeps_its_true_closure(void **state)
{
    uint64_t seed;
    (void)state;
    for (seed = 1; seed <= 5; ++seed) {
        vt_graph g;
        vfslam_config keep;
        vfslam_solve_stats st, st_keep;
        vfslam_t *slam, *kept;
        vfslam_edge_status es;
        double chi2, chi2_keep;
        long_loop(&g, 600, 0, seed);
        slam = vt_graph_solve(&g, NULL, &st);
        vfslam_config_default(&keep);
        keep.outliers = VFSLAM_OUTLIERS_KEEP;
        kept = vt_graph_solve(&g, &keep, &st_keep);
        assert_int_equal(st.edges_rejected, 0);
        assert_int_equal(vfslam_get_edge_status(slam, g.m - 1, &es), VFSLAM_OK);
        assert_true(es.verdict == VFSLAM_VERDICT_ACCEPTED || es.verdict == VFSLAM_VERDICT_READMITTED);
        assert_non_null(strstr(es.reason, "innovation"));
        assert_int_equal(vfslam_chi2(slam, &chi2), VFSLAM_OK);
        assert_int_equal(vfslam_chi2(kept, &chi2_keep), VFSLAM_OK);
        assert_true(fabs(chi2 - chi2_keep) <= 1e-6 * chi2_keep);
        vt_free(kept);
        vt_free(slam);
        vt_graph_free(&g);

        long_loop(&g, 600, 1, seed);
        slam = vt_graph_solve(&g, NULL, &st);
        assert_int_equal(st.edges_rejected, 1);
        assert_int_equal(vfslam_get_edge_status(slam, g.m - 1, &es), VFSLAM_OK);
        assert_true(is_rejected(es.verdict));
        vt_free(slam);
        vt_graph_free(&g);
    }
}

/* Issue 15, item 2: a simulated city with many gross false closures (Vertigo's random protocol:
 * endpoints uniform over the keyframes, measurement N(0, 0.3 m) and N(0, 10 deg), the first
 * closure's information), twice its true closures in number.  Every false closure is
 * rejected, no true one, and the map is the clean graph's optimum: the robust polish is not
 * dragged by the false closures the cycle test keeps. */
/* The default solve of `spoiled` (the clean graph g's edges first, then `added` false ones)
 * against the clean graph's optimum: every false closure rejected, no true one, and chi2 over the
 * kept edges the clean optimum's to 1e-6. */
static void judge_spoiled(const vfslam_sim_graph *g, vt_graph *spoiled, uint32_t added, uint64_t seed,
                          uint32_t closures, const char *kind)
{
    vfslam_config cfg, keep;
    vfslam_solve_stats st;
    vfslam_t *slam, *clean;
    uint32_t k, false_rejected = 0, true_rejected = 0;
    double chi2_clean, chi2 = 0.0;
    vfslam_config_default(&keep);
    keep.outliers = VFSLAM_OUTLIERS_KEEP;
    {
        /* the clean graph's optimum */
        vt_graph c = *spoiled;
        c.m = g->edge_count;
        clean = vt_graph_solve(&c, &keep, &st);
    }
    assert_int_equal(vfslam_chi2(clean, &chi2_clean), VFSLAM_OK);
    vfslam_config_default(&cfg);
    slam = vt_graph_solve(spoiled, &cfg, &st);
    for (k = 0; k < spoiled->m; ++k) {
        vfslam_edge_status es;
        assert_int_equal(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
        if (k >= g->edge_count) false_rejected += (uint32_t)is_rejected(es.verdict);
        else true_rejected += (uint32_t)is_rejected(es.verdict);
        if (!is_rejected(es.verdict)) chi2 += es.chi2;
    }
    print_message("city %u kf, seed %llu, %u closures + %u %s false: %u false rejected, "
                  "%u true rejected, %u iterations, %.0f ms\n", g->node_count,
                  (unsigned long long)seed, closures, added, kind, false_rejected, true_rejected,
                  (unsigned)st.iterations, st.ms_total);
    assert_int_equal(false_rejected, added);
    assert_int_equal(true_rejected, 0);
    /* over the accepted (= clean) edges: the clean optimum */
    assert_true(fabs(chi2 - chi2_clean) <= 1e-6 * chi2_clean);
    vt_free(clean);
    vt_free(slam);
}

static void many_random_false_closures_leave_the_clean_optimum(void **state)
{
    vfslam_sim_config sc;
    vfslam_sim_graph g;
    uint64_t seed;
    (void)state;
    for (seed = 1; seed <= 2; ++seed) {
        vt_graph spoiled;
        vt_rng r = {100 + seed};
        uint32_t k, closures = 0, first_closure = 0, added;
        vfslam_sim_config_default(&sc);
        sc.keyframes = 1200;
        sc.seed = seed;
        assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
        for (k = 0; k < g.edge_count; ++k)
            if (g.edges[k].sensor == VFSLAM_SENSOR_LOOP_CLOSURE && closures++ == 0) first_closure = k;
        added = 2 * closures;
        graph_init(&spoiled, g.node_count, g.edge_count + added);
        for (k = 0; k < g.node_count; ++k) spoiled.ids[k] = g.ids[k];
        memcpy(spoiled.edges, g.edges, sizeof(vfslam_edge) * g.edge_count);
        spoiled.m = g.edge_count;
        while (spoiled.m < g.edge_count + added) {
            uint32_t i = (uint32_t)(vt_uniform(&r) * g.node_count), j = (uint32_t)(vt_uniform(&r) * g.node_count);
            vfslam_edge *e = &spoiled.edges[spoiled.m];
            if (i == j || i + 1 == j || j + 1 == i) continue;
            *e = g.edges[first_closure];
            e->from_id = g.ids[i];
            e->to_id = g.ids[j];
            e->dx = 0.3 * vt_normal(&r);
            e->dy = 0.3 * vt_normal(&r);
            e->dtheta = 10.0 * VT_PI / 180.0 * vt_normal(&r);
            spoiled.m++;
        }
        judge_spoiled(&g, &spoiled, added, seed, closures, "random");
        vt_graph_free(&spoiled);
        vfslam_sim_free(&g);
    }
}

/* Vertigo's grouped protocol on simulated cities: false closures in groups of 10, (i + t) to
 * (j + t) for t = 0 .. 9 with one transform a group, so a group agrees with itself and only the
 * rest of the map refutes it; as many false closures as true ones.  Every false one rejected, no
 * true one, and the clean optimum over what is kept. */
static void grouped_false_closures_leave_the_clean_optimum(void **state)
{
    vfslam_sim_config sc;
    vfslam_sim_graph g;
    uint64_t seed;
    (void)state;
    for (seed = 1; seed <= 2; ++seed) {
        vt_graph spoiled;
        vt_rng r = {200 + seed};
        uint32_t k, t, closures = 0, first_closure = 0, added;
        vfslam_sim_config_default(&sc);
        sc.keyframes = 1200;
        sc.seed = seed;
        assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
        for (k = 0; k < g.edge_count; ++k)
            if (g.edges[k].sensor == VFSLAM_SENSOR_LOOP_CLOSURE && closures++ == 0) first_closure = k;
        added = 10 * ((closures + 9) / 10);
        graph_init(&spoiled, g.node_count, g.edge_count + added);
        for (k = 0; k < g.node_count; ++k) spoiled.ids[k] = g.ids[k];
        memcpy(spoiled.edges, g.edges, sizeof(vfslam_edge) * g.edge_count);
        spoiled.m = g.edge_count;
        while (spoiled.m < g.edge_count + added) {
            uint32_t i = (uint32_t)(vt_uniform(&r) * (g.node_count - 10));
            uint32_t j = (uint32_t)(vt_uniform(&r) * (g.node_count - 10));
            double dx = 0.3 * vt_normal(&r), dy = 0.3 * vt_normal(&r), dth = 10.0 * VT_PI / 180.0 * vt_normal(&r);
            if (i + 20 > j && j + 20 > i) continue; /* the two runs apart */
            for (t = 0; t < 10; ++t) {
                vfslam_edge *e = &spoiled.edges[spoiled.m++];
                *e = g.edges[first_closure];
                e->from_id = g.ids[i + t];
                e->to_id = g.ids[j + t];
                e->dx = dx;
                e->dy = dy;
                e->dtheta = dth;
            }
        }
        judge_spoiled(&g, &spoiled, added, seed, closures, "grouped");
        vt_graph_free(&spoiled);
        vfslam_sim_free(&g);
    }
}

/* The same on a weak graph, where the cycle test cannot see every false closure and the robust
 * polish has to: a circle of 200 keyframes driven twice, 20 true closures between the laps, and
 * 60 random false closures.  Three seeds. */
static void weak_ring_with_random_false_closures(void **state)
{
    uint64_t seed;
    (void)state;
    for (seed = 1; seed <= 3; ++seed) {
        vt_graph g;
        vt_rng r = {seed};
        vfslam_config keep;
        vfslam_solve_stats st, st_clean;
        vfslam_t *slam, *clean;
        uint32_t k, n = 400, clean_m, false_rejected = 0, true_rejected = 0;
        double chi2 = 0.0, chi2_clean = 0.0, radius = 200.0 / (2.0 * VT_PI);
        graph_init(&g, n, n + 100);
        for (k = 0; k < n; ++k) {
            double a = 2.0 * VT_PI * (double)(k % 200) / 200.0;
            g.truth[k].x = radius * sin(a);
            g.truth[k].y = radius - radius * cos(a);
            g.truth[k].theta = a > VT_PI ? a - 2.0 * VT_PI : a;
        }
        for (k = 0; k + 1 < n; ++k) vt_graph_edge(&g, k, k + 1, 0.02, 0.5 * VT_PI / 180.0, 1.0, &r);
        for (k = 200; k < n; k += 10) vt_graph_edge(&g, k, k - 200, 0.05, 0.01, 1.0, &r);
        clean_m = g.m;
        while (g.m < clean_m + 60) {
            uint32_t i = (uint32_t)(vt_uniform(&r) * n), j = (uint32_t)(vt_uniform(&r) * n);
            if (i == j || i + 1 == j || j + 1 == i) continue;
            vt_graph_edge(&g, i, j, 0.05, 0.01, 0.0, &r);
            g.edges[g.m - 1].dx = 0.3 * vt_normal(&r);
            g.edges[g.m - 1].dy = 0.3 * vt_normal(&r);
            g.edges[g.m - 1].dtheta = 10.0 * VT_PI / 180.0 * vt_normal(&r);
            g.edges[g.m - 1].sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
        }
        slam = vt_graph_solve(&g, NULL, &st);
        vfslam_config_default(&keep);
        keep.outliers = VFSLAM_OUTLIERS_KEEP;
        {
            vt_graph c = g;
            c.m = clean_m;
            clean = vt_graph_solve(&c, &keep, &st_clean);
        }
        for (k = 0; k < g.m; ++k) {
            vfslam_edge_status es;
            assert_int_equal(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
            if (k >= clean_m) false_rejected += (uint32_t)is_rejected(es.verdict);
            else true_rejected += (uint32_t)is_rejected(es.verdict);
            if (!is_rejected(es.verdict)) chi2 += es.chi2;
            if (k < clean_m) {
                assert_int_equal(vfslam_get_edge_status(clean, k, &es), VFSLAM_OK);
                chi2_clean += es.chi2;
            }
        }
        print_message("ring 400 kf, seed %llu, 20 closures + 60 random false: %u false rejected, %u true "
                      "rejected, chi2 %.6g (clean %.6g), %u iterations\n", (unsigned long long)seed,
                      false_rejected, true_rejected, chi2, chi2_clean, (unsigned)st.iterations);
        assert_int_equal(false_rejected, 60);
        assert_int_equal(true_rejected, 0);
        assert_true(fabs(chi2 - chi2_clean) <= 1e-6 * chi2_clean);
        vt_free(clean);
        vt_free(slam);
        vt_graph_free(&g);
    }
}

static void keep_mode_rejects_nothing(void **state)
{
    vfslam_sim_config sc;
    vfslam_sim_graph g;
    vfslam_solve_stats st;
    vfslam_t *slam;
    score s;
    (void)state;
    vfslam_sim_config_default(&sc);
    sc.keyframes = 1500;
    sc.false_loop_fraction = 0.1;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    slam = sim_solve(&g, 0, VFSLAM_OUTLIERS_KEEP, &st);
    s = score_of(slam, &g);
    assert_true(s.n_false > 0);
    assert_int_equal(s.rejected, 0);
    assert_int_equal(st.edges_rejected, 0);
    assert_true(st.ms_outliers < 1.0);
    vt_free(slam);
    vfslam_sim_free(&g);
}

/* How many edges of each verdict a handle holds; asserts every edge's reason says its verdict. */
typedef struct verdict_count {
    uint32_t accepted, cycle, chi2, readmitted, backbone;
} verdict_count;

static verdict_count reasons_match_verdicts(const vfslam_t *slam, const vfslam_sensor *sensors)
{
    verdict_count n = {0, 0, 0, 0, 0};
    uint32_t k;
    for (k = 0; k < vfslam_edge_count(slam); ++k) {
        vfslam_edge_status es;
        assert_int_equal(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
        assert_true(strlen(es.reason) > 10);
        assert_true(isfinite(es.chi2) && es.chi2 >= 0.0);
        switch (es.verdict) {
        case VFSLAM_VERDICT_ACCEPTED:
            ++n.accepted;
            assert_true(strncmp(es.reason, "accepted:", 9) == 0);
            break;
        case VFSLAM_VERDICT_REJECTED_CYCLE:
            ++n.cycle;
            assert_true(strncmp(es.reason, "cycle:", 6) == 0);
            assert_true(es.paths >= 1);
            break;
        case VFSLAM_VERDICT_REJECTED_CHI2:
            ++n.chi2;
            assert_non_null(strstr(es.reason, "exceeds"));
            break;
        case VFSLAM_VERDICT_READMITTED:
            ++n.readmitted;
            assert_true(strncmp(es.reason, "re-admitted:", 12) == 0);
            break;
        default:
            fail_msg("edge %u: verdict %d after a solve", k, (int)es.verdict);
        }
        if (sensors != NULL && sensors[k] == VFSLAM_SENSOR_ODOMETRY) {
            ++n.backbone;
            assert_non_null(strstr(es.reason, "backbone"));
        }
    }
    return n;
}

/* Every edge has a verdict and a reason line after a solve; rejected edges say why.  Each kind of
 * verdict is made to occur: cycle rejections by false closures, chi2 rejections by a gate below
 * the chi2 of many true closures (re-admissions: recheck_readmits_and_rejects). */
static void verdicts_have_reasons(void **state)
{
    vfslam_sim_config sc;
    vfslam_sim_graph g;
    vfslam_solve_stats st;
    vfslam_config cfg;
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_sensor *sensors;
    vfslam_t *slam;
    verdict_count n;
    uint32_t k;
    (void)state;
    vfslam_sim_config_default(&sc);
    sc.keyframes = 2000;
    sc.false_loop_fraction = 0.2;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    sensors = malloc(sizeof *sensors * g.edge_count);
    assert_non_null(sensors);
    for (k = 0; k < g.edge_count; ++k) sensors[k] = g.edges[k].sensor;
    slam = sim_solve(&g, 0, VFSLAM_OUTLIERS_REJECT, &st);
    n = reasons_match_verdicts(slam, sensors);
    assert_true(n.cycle > 0);
    assert_int_equal(n.backbone, g.node_count - 1);
    vt_free(slam);

    vfslam_config_default(&cfg);
    /* the linear methods judge by e'Omega e against the gate itself (the full method's innovation
     * test holds the gate's rate for the whole map, so a low gate alone does not reject there) */
    cfg.method = VFSLAM_METHOD_DECOUPLED;
    cfg.outlier_chi2_reject = 1.0;
    lim = vfslam_sim_limits(&g);
    slam = vt_make(&lim, &cfg);
    assert_int_equal(vfslam_sim_feed(&g, slam, 0), VFSLAM_OK);
    assert_int_equal(vfslam_solve(slam, &st), VFSLAM_OK);
    n = reasons_match_verdicts(slam, sensors);
    assert_true(n.chi2 > 0);
    assert_int_equal(n.backbone, g.node_count - 1);
    vt_free(slam);
    free(sensors);
    vfslam_sim_free(&g);
}

/* Two rings with no odometry between them, joined by garbage: a single bridge is never rejected;
 * two parallel edges that only together hold the rings together lose at most one. */
static void bridges_are_never_rejected(void **state)
{
    int variant;
    (void)state;
    for (variant = 0; variant < 2; ++variant) {
        vt_graph g;
        vt_rng r = {3};
        vfslam_solve_stats st;
        vfslam_t *slam;
        uint32_t k, accepted_links = 0;
        graph_init(&g, 40, 64);
        for (k = 0; k < 40; ++k) {
            double a = 2 * VT_PI * (double)(k % 20) / 20.0;
            g.truth[k].x = 5 * cos(a) + (k >= 20 ? 30.0 : 0.0);
            g.truth[k].y = 5 * sin(a);
            g.truth[k].theta = a + VT_PI / 2;
            if (g.truth[k].theta > VT_PI) g.truth[k].theta -= 2 * VT_PI;
        }
        for (k = 0; k + 1 < 40; ++k)
            if (k != 19) vt_graph_edge(&g, k, k + 1, 0.05, 0.01, 0.3, &r);
        vt_graph_edge(&g, 19, 0, 0.05, 0.01, 0.3, &r);
        vt_graph_edge(&g, 39, 20, 0.05, 0.01, 0.3, &r);
        /* the link(s): measured, then replaced by nonsense */
        for (k = 0; k <= (uint32_t)variant; ++k) {
            vt_graph_edge(&g, 5 + k, 25 + k, 0.05, 0.01, 0.0, &r);
            g.edges[g.m - 1].dx = 1.0 + 7.0 * k;
            g.edges[g.m - 1].dy = -2.0 * k;
            g.edges[g.m - 1].dtheta = 0.5 + k;
            g.edges[g.m - 1].sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
        }
        slam = vt_graph_solve(&g, NULL, &st); /* asserts success: the graph stayed connected */
        for (k = g.m - 1 - (uint32_t)variant; k < g.m; ++k) {
            vfslam_edge_status es;
            assert_int_equal(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
            if (!is_rejected(es.verdict)) {
                ++accepted_links;
                /* the kept link says why it was kept */
                if (variant == 1) assert_non_null(strstr(es.reason, "connected"));
            }
            if (variant == 0) assert_int_equal(es.verdict, VFSLAM_VERDICT_ACCEPTED);
        }
        /* one link keeps the rings together: the only one, or one of the two disagreeing ones */
        assert_int_equal(accepted_links, 1);
        vt_free(slam);
        vt_graph_free(&g);
    }
}

/* vfs_outliers_recheck on its own: a true closure marked rejected comes back, an unvouched false
 * one goes, a vouched-for one stays whatever its chi2. */
static void recheck_readmits_and_rejects(void **state)
{
    vt_graph g;
    vt_rng r = {9};
    vfslam_solve_stats st;
    vfslam_t *slam;
    vfslam_pose *pose;
    uint8_t *active;
    vfs_check *checks;
    vfs_graph G;
    vfs_stage S;
    uint32_t k, t, f;
    (void)state;
    graph_init(&g, 60, 80);
    for (k = 0; k < 60; ++k) {
        double a = 2 * VT_PI * (double)k / 60.0;
        g.truth[k].x = 10 * cos(a);
        g.truth[k].y = 10 * sin(a);
        g.truth[k].theta = a + VT_PI / 2;
        if (g.truth[k].theta > VT_PI) g.truth[k].theta -= 2 * VT_PI;
    }
    for (k = 0; k + 1 < 60; ++k) vt_graph_edge(&g, k, k + 1, 0.05, 0.01, 0.0, &r);
    vt_graph_edge(&g, 59, 0, 0.05, 0.01, 0.0, &r);
    t = g.m - 1;
    vt_graph_edge(&g, 15, 45, 0.05, 0.01, 0.0, &r);
    f = g.m - 1;
    g.edges[f].dx += 10.0; /* false by 10 m and 1 rad */
    g.edges[f].dtheta = g.edges[f].dtheta > 0 ? g.edges[f].dtheta - 1.0 : g.edges[f].dtheta + 1.0;
    slam = vt_graph_solve(&g, NULL, &st);
    assert_int_equal(st.edges_rejected, 1);
    pose = malloc(sizeof *pose * g.n);
    active = malloc(g.m);
    checks = malloc(sizeof *checks * g.m);
    assert_non_null(pose);
    assert_non_null(active);
    assert_non_null(checks);
    for (k = 0; k < g.n; ++k) assert_int_equal(vfslam_get_pose(slam, g.ids[k], &pose[k], NULL), VFSLAM_OK);
    for (k = 0; k < g.m; ++k) {
        checks[k] = slam->checks[k];
        active[k] = 1;
    }
    /* the true closure as if the cycle test had rejected it; the false one as if it had passed */
    checks[t].verdict = VFSLAM_VERDICT_REJECTED_CYCLE;
    active[t] = 0;
    checks[f].verdict = VFSLAM_VERDICT_ACCEPTED;
    checks[f].components = 0;
    vfs_scratch_reset(&slam->scratch);
    /* the stage on its own: the graph read-only, the settings, the scratch, the message */
    G = vfs_graph_of(slam);
    S = vfs_stage_of(slam, &G);
    assert_int_equal(vfs_outliers_recheck(&S, pose, NULL, active, checks), 2);
    assert_int_equal(checks[t].verdict, VFSLAM_VERDICT_READMITTED);
    assert_int_equal(active[t], 1);
    assert_true(checks[t].chi2 < 1e-6);
    assert_int_equal(checks[f].verdict, VFSLAM_VERDICT_REJECTED_CHI2);
    assert_int_equal(active[f], 0);
    assert_true(checks[f].chi2 > 1000.0f);
    for (k = 0; k < g.m; ++k)
        if (k != t && k != f) assert_int_equal(checks[k].verdict, VFSLAM_VERDICT_ACCEPTED);
    {
        /* and the public status says so, with the reason of each verdict */
        vfs_check *committed = slam->checks;
        verdict_count n;
        slam->checks = checks;
        n = reasons_match_verdicts(slam, NULL);
        slam->checks = committed;
        assert_int_equal(n.readmitted, 1);
        assert_int_equal(n.chi2, 1);
        assert_int_equal(n.accepted, g.m - 2);
    }
    /* once more: nothing left to change */
    assert_int_equal(vfs_outliers_recheck(&S, pose, NULL, active, checks), 0);
    /* an edge its own comparison vouched for is not rejected by chi2 */
    checks[f].verdict = VFSLAM_VERDICT_ACCEPTED;
    checks[f].components = VFS_CHECK_VERIFIED;
    active[f] = 1;
    assert_int_equal(vfs_outliers_recheck(&S, pose, NULL, active, checks), 0);
    assert_int_equal(checks[f].verdict, VFSLAM_VERDICT_ACCEPTED);
    free(pose);
    free(active);
    free(checks);
    vt_free(slam);
    vt_graph_free(&g);
}

/* A tight chi2 gate makes the recheck change the accepted set on a clean noisy city: the solve
 * then runs once more on that set and must succeed (and use none of the rejected edges). */
static void recheck_changes_trigger_a_final_solve(void **state)
{
    vfslam_sim_config sc;
    vfslam_sim_graph g;
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_config cfg;
    vfslam_solve_stats st;
    vfslam_t *slam;
    uint32_t k, chi2_rejected = 0;
    int method;
    (void)state;
    vfslam_sim_config_default(&sc);
    sc.keyframes = 1500;
    sc.seed = 2;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    lim = vfslam_sim_limits(&g);
    for (method = VFSLAM_METHOD_DECOUPLED; method <= VFSLAM_METHOD_FULL; ++method) {
        int rc;
        vfslam_config_default(&cfg);
        cfg.method = (vfslam_method)method;
        cfg.outlier_chi2_reject = 1.0; /* far below the chi2 of many true closures */
        slam = vt_make(&lim, &cfg);
        assert_int_equal(vfslam_sim_feed(&g, slam, 0), VFSLAM_OK);
        rc = vfslam_solve(slam, &st);
        if (rc != VFSLAM_OK) fprintf(stderr, "solve: %s\n", vfslam_last_error(slam));
        assert_int_equal(rc, VFSLAM_OK);
        for (k = 0; k < g.edge_count; ++k) {
            vfslam_edge_status es;
            assert_int_equal(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
            chi2_rejected += es.verdict == VFSLAM_VERDICT_REJECTED_CHI2;
        }
        assert_true(st.edges_rejected > 0);
        vt_free(slam);
    }
    assert_true(chi2_rejected > 0);
    vfslam_sim_free(&g);
}

/* Tiny and odd graphs: no scratch shortage, no crash, the obvious verdict. */
static void tiny_and_broken_chain_graphs(void **state)
{
    vt_rng r = {5};
    vfslam_solve_stats st;
    vfslam_t *slam;
    vfslam_edge_status es;
    vt_graph g;
    uint32_t k;
    (void)state;
    /* a triangle of exact edges plus a gross parallel edge: two estimates that disagree, so the
     * gross one cannot be told from its partner by cycles alone; the chi2 test decides */
    graph_init(&g, 3, 8);
    g.truth[1].x = 1.0;
    g.truth[2].x = 1.0; g.truth[2].y = 1.0; g.truth[2].theta = 1.0;
    vt_graph_edge(&g, 0, 1, 0.05, 0.01, 0.0, &r);
    vt_graph_edge(&g, 1, 2, 0.05, 0.01, 0.0, &r);
    vt_graph_edge(&g, 0, 2, 0.05, 0.01, 0.0, &r);
    vt_graph_edge(&g, 0, 2, 0.05, 0.01, 0.0, &r);
    g.edges[3].dx = -5.0;
    slam = vt_graph_solve(&g, NULL, &st);
    assert_int_equal(vfslam_get_edge_status(slam, 3, &es), VFSLAM_OK);
    assert_true(is_rejected(es.verdict));
    assert_int_equal(vfslam_get_edge_status(slam, 2, &es), VFSLAM_OK);
    assert_false(is_rejected(es.verdict));
    vt_free(slam);
    vt_graph_free(&g);
    /* two nodes, one edge: nothing to compare */
    graph_init(&g, 2, 2);
    g.truth[1].x = 1.0;
    vt_graph_edge(&g, 0, 1, 0.05, 0.01, 0.0, &r);
    slam = vt_graph_solve(&g, NULL, &st);
    assert_int_equal(st.edges_rejected, 0);
    vt_free(slam);
    vt_graph_free(&g);
    /* a chain broken in three places, held together by loop closures only */
    graph_init(&g, 80, 120);
    for (k = 0; k < 80; ++k) {
        double a = 2 * VT_PI * (double)(k % 40) / 40.0;
        g.truth[k].x = 8 * cos(a);
        g.truth[k].y = 8 * sin(a);
        g.truth[k].theta = a + VT_PI / 2;
        if (g.truth[k].theta > VT_PI) g.truth[k].theta -= 2 * VT_PI;
    }
    for (k = 0; k + 1 < 80; ++k)
        if (k != 19 && k != 39 && k != 59) vt_graph_edge(&g, k, k + 1, 0.05, 0.01, 0.0, &r);
    for (k = 0; k < 40; k += 3) {
        vt_graph_edge(&g, k, k + 40, 0.05, 0.01, 0.0, &r);
        g.edges[g.m - 1].sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
    }
    vt_graph_edge(&g, 19, 0, 0.05, 0.01, 0.0, &r);
    vt_graph_edge(&g, 59, 40, 0.05, 0.01, 0.0, &r);
    vt_graph_edge(&g, 15, 25, 0.05, 0.01, 0.0, &r); /* the runs 0-19 and 20-39 ... */
    vt_graph_edge(&g, 55, 65, 0.05, 0.01, 0.0, &r); /* ... and 40-59 and 60-79 */
    vt_graph_edge(&g, 10, 70, 0.05, 0.01, 0.0, &r); /* false */
    g.edges[g.m - 1].dy += 3.0;
    g.edges[g.m - 1].sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
    slam = vt_graph_solve(&g, NULL, &st);
    for (k = 0; k < g.m; ++k) {
        assert_int_equal(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
        assert_int_equal(is_rejected(es.verdict), k == g.m - 1);
    }
    vt_free(slam);
    vt_graph_free(&g);
}

/* The knobs at their limits still work, and a solve repeats its verdicts exactly. */
static void config_limits_and_determinism(void **state)
{
    vfslam_sim_config sc;
    vfslam_sim_graph g;
    vfslam_limits lim = {0, 0, 0, 0, 0};
    int variant;
    (void)state;
    vfslam_sim_config_default(&sc);
    sc.keyframes = 1500;
    sc.false_loop_fraction = 0.1;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    lim = vfslam_sim_limits(&g);
    for (variant = 0; variant < 3; ++variant) {
        vfslam_config cfg;
        vfslam_solve_stats st1, st2;
        vfslam_t *slam;
        uint32_t k;
        uint8_t *first = malloc(g.edge_count);
        assert_non_null(first);
        vfslam_config_default(&cfg);
        if (variant == 0) { cfg.outlier_max_paths = 2; cfg.outlier_max_path_edges = 2; }
        if (variant == 1) { cfg.outlier_max_paths = 1000; cfg.outlier_max_path_edges = 100000; }
        if (variant == 2) { cfg.outlier_sigma2_low = 1e-9; cfg.outlier_sigma2_high = 1e-9; cfg.outlier_iqr_k = 100.0; }
        lim.max_outlier_paths = cfg.outlier_max_paths; /* the arena sized for the search */
        lim.max_outlier_path_edges = cfg.outlier_max_path_edges;
        slam = vt_make(&lim, &cfg);
        assert_int_equal(vfslam_sim_feed(&g, slam, 0), VFSLAM_OK);
        assert_int_equal(vfslam_solve(slam, &st1), VFSLAM_OK);
        for (k = 0; k < g.edge_count; ++k) {
            vfslam_edge_status es;
            assert_int_equal(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
            first[k] = (uint8_t)es.verdict;
        }
        assert_true(st1.edges_rejected > 0); /* determinism of something: the false closures */
        assert_int_equal(vfslam_solve(slam, &st2), VFSLAM_OK);
        assert_int_equal(st1.edges_rejected, st2.edges_rejected);
        for (k = 0; k < g.edge_count; ++k) {
            vfslam_edge_status es;
            assert_int_equal(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
            assert_int_equal(first[k], es.verdict);
        }
        if (variant == 1) { /* more and longer paths: the targets hold all the more */
            score s = score_of(slam, &g);
            assert_true((double)s.rej_false >= 0.95 * (double)s.n_false);
            assert_true((double)s.rej_true <= 0.02 * (double)s.n_true);
        }
        free(first);
        vt_free(slam);
    }
    vfslam_sim_free(&g);
}

/* --- a streaming deadline inside §6 (issue 17) ---------------------------------------------- */

static double clock_far_ahead(const vfslam_config *config)
{
    (void)config;
    return 1e12;
}

/* The cycle test checks a stage's deadline every 32 comparisons: past it, it stops with
 * VFS_DEADLINE_PASSED, every edge still accepted and unjudged; without one it judges. */
static void cycle_test_stops_at_the_deadline(void **state)
{
    vfslam_sim_config sc;
    vfslam_sim_graph g;
    vfslam_limits lim;
    vfslam_t *slam;
    vfs_graph G;
    vfs_stage S;
    uint8_t *active;
    vfs_check *checks;
    uint32_t k, rejected = 0;
    (void)state;
    vfslam_sim_config_default(&sc);
    sc.keyframes = 600;
    sc.false_loop_fraction = 0.1;
    sc.seed = 5;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    lim = vfslam_sim_limits(&g);
    slam = vt_make(&lim, NULL);
    assert_int_equal(vfslam_sim_feed(&g, slam, 0), VFSLAM_OK);
    G = vfs_graph_of(slam);
    active = malloc(G.edge_count);
    checks = malloc(sizeof *checks * G.edge_count);
    assert_non_null(active);
    assert_non_null(checks);
    S = vfs_stage_of(slam, &G);
    S.deadline_ms = 1.0;
    S.clock_ms = clock_far_ahead;
    vfs_scratch_reset(S.scratch);
    assert_int_equal(vfs_outliers_cycle(&S, active, checks), VFS_DEADLINE_PASSED);
    for (k = 0; k < G.edge_count; ++k) {
        assert_int_equal(active[k], 1);
        assert_int_equal(checks[k].verdict, VFSLAM_VERDICT_ACCEPTED);
    }
    S.deadline_ms = 0.0; /* no deadline: the same test judges, and finds the false closures */
    vfs_scratch_reset(S.scratch);
    assert_int_equal(vfs_outliers_cycle(&S, active, checks), VFSLAM_OK);
    for (k = 0; k < G.edge_count; ++k) rejected += !active[k];
    assert_true(rejected > 0);
    free(active);
    free(checks);
    vt_free(slam);
    vfslam_sim_free(&g);
}

/* --- the arena floor: the §6 scratch sized by the limits' path settings ------------------- */

/* The §6 stage alone on a handle's graph, in a scratch of `bytes` (the handle's config): its code. */
static int cycle_in(vfslam_t *slam, size_t bytes)
{
    vfs_graph G = vfs_graph_of(slam);
    vfs_stage S = vfs_stage_of(slam, &G);
    vfs_scratch sc;
    uint8_t *active = malloc(G.edge_count + 1);
    vfs_check *checks = malloc(sizeof *checks * (G.edge_count + 1));
    int rc;
    assert_non_null(active);
    assert_non_null(checks);
    sc.base = malloc(bytes ? bytes : 1);
    assert_non_null(sc.base);
    sc.size = bytes;
    sc.used = sc.peak = 0;
    S.scratch = &sc;
    rc = vfs_outliers_cycle(&S, active, checks);
    free(sc.base);
    free(active);
    free(checks);
    return rc;
}

/* The smallest scratch the §6 stage succeeds in on this graph (it only grows with the size: the
 * vote log takes what is left, and none is needed) */
static size_t cycle_need(vfslam_t *slam, size_t hi)
{
    size_t lo = 0;
    while (lo + 1 < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (cycle_in(slam, mid) == VFSLAM_OK) hi = mid;
        else lo = mid;
    }
    return hi;
}

/* A small robot's graph: 64 keyframes four times round a 4 m square, 63 odometry steps, 61 true
 * closures to the same corner of an earlier lap, and 4 gross false ones: 128 edges. */
static void small_robot_graph(vt_graph *g, uint32_t *false_edge)
{
    vt_rng r = {64128};
    uint32_t k, f = 0;
    static const uint32_t pairs[4][2] = {{5, 40}, {2, 27}, {13, 58}, {30, 51}};
    graph_init(g, 64, 128);
    for (k = 0; k < 64; ++k) {
        uint32_t side = (k % 16) / 4, at = k % 4;
        static const double cx[4] = {0, 4, 4, 0}, cy[4] = {0, 0, 4, 4};
        static const double dx[4] = {1, 0, -1, 0}, dy[4] = {0, 1, 0, -1};
        static const double th[4] = {0, VT_PI / 2, VT_PI, -VT_PI / 2};
        g->truth[k].x = cx[side] + dx[side] * at + 0.01 * (double)(k / 16);
        g->truth[k].y = cy[side] + dy[side] * at;
        g->truth[k].theta = th[side];
    }
    for (k = 0; k + 1 < 64; ++k) vt_graph_edge(g, k, k + 1, 0.05, 0.01, 1.0, &r);
    for (k = 16; k < 64; ++k) vt_graph_edge(g, k - 16, k, 0.05, 0.01, 1.0, &r);
    for (k = 32; k < 45; ++k) vt_graph_edge(g, k - 32, k, 0.05, 0.01, 1.0, &r);
    for (f = 0; f < 4; ++f) {
        vt_graph_edge(g, pairs[f][0], pairs[f][1], 0.05, 0.01, 1.0, &r);
        false_edge[f] = g->m - 1;
        g->edges[g->m - 1].dx += 3.0 + f;  /* metres off, and a wrong heading */
        g->edges[g->m - 1].dy -= 2.0;
        g->edges[g->m - 1].dtheta = g->edges[g->m - 1].dtheta > 0 ? g->edges[g->m - 1].dtheta - 1.5
                                                                  : g->edges[g->m - 1].dtheta + 1.5;
    }
    assert_int_equal(g->m, 128);
}

/* What an arena for 64 keyframes / 128 edges costs, term by term (DESIGN.md "Arena layout"):
 * the §6 reservation scales with the limits' path settings; at the defaults it decides the plan
 * (the systems' bound is below it since their triplets are compressed in place), so a narrower
 * search takes less, down to the systems' bound. */
static void arena_floor_small_robot(void **state)
{
    vfslam_limits lim = {64, 128, 0, 0, 0}, wide = lim, narrow = lim;
    size_t req = vfslam_required_bytes(&lim), top = 2 * 64 * sizeof(vfslam_pose) + 3 * 128 + 2 * 128 * sizeof(vfs_check);
    size_t six = vfs_outlier_scratch_bytes(64, 128, 12, 64);
    (void)state;
    wide.max_outlier_paths = 1000;
    wide.max_outlier_path_edges = 100000;
    narrow.max_outlier_paths = 2;
    narrow.max_outlier_path_edges = 2;
    fprintf(stderr, "{64, 128, 0}: %zu bytes (scratch %zu, §6 %zu + %zu); widest §6 search: %zu; "
            "narrowest: %zu\n", req, vfs_scratch_bytes(&lim), top, six, vfslam_required_bytes(&wide),
            vfslam_required_bytes(&narrow));
    /* the defaults (0) are 12 / 64, explicitly or not */
    lim.max_outlier_paths = 12;
    lim.max_outlier_path_edges = 64;
    assert_int_equal(vfslam_required_bytes(&lim), req);
    /* the §6 term (above the solve's arrays and their alignment) is the plan at the defaults, and
     * grows and shrinks with the settings */
    assert_true(top + 7 * 16 + six == vfs_scratch_bytes(&lim));
    assert_true(vfslam_required_bytes(&wide) > req);
    assert_true(vfslam_required_bytes(&narrow) < req);
    assert_true(vfs_outlier_scratch_bytes(64, 128, 2, 2) < six);
    assert_true(vfs_outlier_scratch_bytes(64, 128, 1000, 100000) > six);
    /* was 296 784 bytes, 232 383 of them §6 (its widest search whatever the config), then
     * 223 312; now 114 176 on x86-64 (DESIGN.md "Arena layout") */
    assert_true(req <= 112u * 1024u);
    /* out-of-range path settings are bad limits */
    lim.max_outlier_paths = 1;
    assert_int_equal(vfslam_required_bytes(&lim), 0);
    lim.max_outlier_paths = 1001;
    assert_int_equal(vfslam_required_bytes(&lim), 0);
    lim.max_outlier_paths = 0;
    lim.max_outlier_path_edges = 100001;
    assert_int_equal(vfslam_required_bytes(&lim), 0);
}

/* That graph at exactly its limits, in arenas of exactly vfslam_required_bytes, every method: the
 * solve succeeds, rejects the four false closures, and the §6 stage fits its own bound. */
static void small_robot_solves_in_its_floor(void **state)
{
    vt_graph g;
    uint32_t false_edge[4], k, f, method, solver;
    vfslam_limits lim = {64, 128, 0, 0, 0};
    (void)state;
    small_robot_graph(&g, false_edge);
    for (method = 0; method < 3; ++method)
        for (solver = 0; solver < 2; ++solver) {
            vfslam_config cfg;
            vfslam_solve_stats st;
            vfslam_t *slam;
            uint32_t true_rejected = 0;
            int rc;
            vfslam_config_default(&cfg);
            cfg.method = (vfslam_method)method;
            cfg.linear_solver = (vfslam_linear_solver)solver;
            cfg.certify = method == VFSLAM_METHOD_FULL ? VFSLAM_CERTIFY_CHECK : VFSLAM_CERTIFY_OFF;
            slam = vt_track(vt_make(&lim, &cfg));
            for (k = 0; k < g.n; ++k) assert_code(vfslam_add_keyframe(slam, g.ids[k], k), VFSLAM_OK);
            for (k = 0; k < g.m; ++k) assert_code(vfslam_add_edge(slam, &g.edges[k]), VFSLAM_OK);
            rc = vfslam_solve(slam, &st);
            if (rc != VFSLAM_OK) fail_msg("method %u solver %u: %s", method, solver, vfslam_last_error(slam));
            for (k = 0; k < g.m; ++k) {
                vfslam_edge_status es;
                int is_false = 0;
                assert_code(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
                for (f = 0; f < 4; ++f) is_false |= k == false_edge[f];
                if (is_false) assert_true(is_rejected(es.verdict));
                else true_rejected += (uint32_t)is_rejected(es.verdict);
            }
            assert_true(true_rejected <= 1);
            {
                /* the same without §6 (whose vote log takes what the scratch has left): the systems' peak */
                size_t with_six = slam->scratch.peak;
                cfg.outliers = VFSLAM_OUTLIERS_KEEP;
                assert_code(vfslam_set_config(slam, &cfg), VFSLAM_OK);
                slam->scratch.peak = 0;
                assert_code(vfslam_solve(slam, NULL), VFSLAM_OK);
                fprintf(stderr, "small robot, method %u, solver %u: scratch peak %zu (without §6 %zu) of %zu\n",
                        method, solver, with_six, slam->scratch.peak, slam->scratch.size);
            }
            assert_true(slam->scratch.peak <= slam->scratch.size);
            assert_int_equal(slam->scratch.size, vfs_scratch_bytes(&lim));
            if (method == 0 && solver == 0) {
                size_t bound = vfs_outlier_scratch_bytes(64, 128, 12, 64);
                size_t need = cycle_need(slam, bound);
                fprintf(stderr, "small robot: %u rejected (%u true); §6 needs %zu of its bound %zu\n",
                        st.edges_rejected, true_rejected, need, bound);
                assert_code(cycle_in(slam, bound), VFSLAM_OK);
            }
            vt_release(slam);
        }
    vt_graph_free(&g);
}

/* Many random small graphs dense in closures (the worst case for §6), at their limits exactly,
 * with random path settings: no solve runs out of scratch, and the §6 stage fits its bound. */
static void random_dense_graphs_never_run_out_of_scratch(void **state)
{
    vt_rng r = {2026};
    unsigned round;
    double worst = 0.0;
    (void)state;
    for (round = 0; round < 160; ++round) {
        uint32_t n = 3 + (uint32_t)(vt_uniform(&r) * 22), m, k;
        uint32_t K = 2 + (uint32_t)(vt_uniform(&r) * (round % 4 == 0 ? 998 : 70));
        uint32_t H = 2 + (uint32_t)(vt_uniform(&r) * (round % 5 == 0 ? 5000 : 100));
        vfslam_limits lim = {0, 0, 0, 0, 0};
        vfslam_config cfg;
        vt_graph g;
        vfslam_t *slam;
        size_t bound, need;
        int rc;
        m = (n - 1) + n * (1 + (uint32_t)(vt_uniform(&r) * 3)); /* chain + 1..3 closures a node */
        graph_init(&g, n, m);
        for (k = 0; k < n; ++k) {
            double a = 2 * VT_PI * (double)k / (double)n;
            g.truth[k].x = 5 * cos(a);
            g.truth[k].y = 5 * sin(a);
            g.truth[k].theta = vfs_wrap_angle(a + VT_PI / 2);
        }
        for (k = 0; k + 1 < n; ++k) vt_graph_edge(&g, k, k + 1, 0.05, 0.01, 1.0, &r);
        while (g.m < m) {
            uint32_t i = (uint32_t)(vt_uniform(&r) * n), j = (uint32_t)(vt_uniform(&r) * n);
            if (i == j) continue;
            vt_graph_edge(&g, i, j, 0.05, 0.01, 1.0, &r);
            g.edges[g.m - 1].sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
            if (vt_uniform(&r) < 0.2) g.edges[g.m - 1].dx += 4.0; /* false */
        }
        lim.max_nodes = n;
        lim.max_edges = m;
        lim.max_outlier_paths = K;
        lim.max_outlier_path_edges = H;
        vfslam_config_default(&cfg);
        /* the settings the arena is sized for, or narrower */
        cfg.outlier_max_paths = round % 3 == 0 ? 2 + (K - 2) / 2 : K;
        cfg.outlier_max_path_edges = round % 3 == 1 ? 2 + (H - 2) / 3 : H;
        cfg.method = (vfslam_method)(round % 3);
        slam = vt_track(vt_make(&lim, &cfg));
        for (k = 0; k < n; ++k) assert_code(vfslam_add_keyframe(slam, g.ids[k], k), VFSLAM_OK);
        for (k = 0; k < m; ++k) assert_code(vfslam_add_edge(slam, &g.edges[k]), VFSLAM_OK);
        rc = vfslam_solve(slam, NULL);
        if (rc == VFSLAM_ERR_SCRATCH)
            fail_msg("round %u: %u nodes, %u edges, paths %u/%u: %s", round, n, m, K, H,
                     vfslam_last_error(slam));
        assert_code(rc, VFSLAM_OK);
        /* sized for K and H, the stage at the widest config the arena takes fits its bound */
        cfg.outlier_max_paths = K;
        cfg.outlier_max_path_edges = H;
        assert_code(vfslam_set_config(slam, &cfg), VFSLAM_OK);
        bound = vfs_outlier_scratch_bytes(n, m, K, H);
        assert_code(cycle_in(slam, bound), VFSLAM_OK);
        if (round % 8 == 0) {
            need = cycle_need(slam, bound);
            if ((double)bound / (double)need > worst) worst = (double)bound / (double)need;
        }
        vt_release(slam);
        vt_graph_free(&g);
    }
    fprintf(stderr, "random dense graphs: §6 bound at most %.2f x what the stage needed\n", worst);
}

/* A config wider than the §6 search an arena was sized for is refused, and changes nothing. */
static void configs_beyond_the_sized_search_are_refused(void **state)
{
    vfslam_limits lim = {8, 12, 0, 0, 0};
    vfslam_config cfg, before, after;
    vfslam_t *slam;
    size_t bytes;
    void *buf;
    (void)state;
    lim.max_outlier_paths = 6;
    lim.max_outlier_path_edges = 20;
    /* NULL config: the defaults, lowered to what the arena was sized for */
    slam = vt_track(vt_make(&lim, NULL));
    assert_code(vfslam_get_config(slam, &before), VFSLAM_OK);
    assert_int_equal(before.outlier_max_paths, 6);
    assert_int_equal(before.outlier_max_path_edges, 20);
    cfg = before;
    cfg.outlier_max_paths = 7;
    cfg.method = VFSLAM_METHOD_SEED; /* would change if the config were taken */
    assert_code(vfslam_set_config(slam, &cfg), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(vfslam_last_error(slam), "max_outlier_paths"));
    assert_code(vfslam_get_config(slam, &after), VFSLAM_OK);
    assert_true(vt_same_config(&before, &after));
    cfg = before;
    cfg.outlier_max_path_edges = 21;
    assert_code(vfslam_set_config(slam, &cfg), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(vfslam_last_error(slam), "max_outlier_path_edges"));
    assert_code(vfslam_get_config(slam, &after), VFSLAM_OK);
    assert_true(vt_same_config(&before, &after));
    /* at the limit: taken */
    cfg = before;
    cfg.outlier_max_paths = 6;
    cfg.outlier_max_path_edges = 20;
    cfg.method = VFSLAM_METHOD_SEED;
    assert_code(vfslam_set_config(slam, &cfg), VFSLAM_OK);
    assert_code(vfslam_get_config(slam, &after), VFSLAM_OK);
    assert_true(vt_same_config(&cfg, &after));
    vt_release(slam);
    /* vfslam_init refuses such a config too; zeroed limits take the defaults (12 / 64) */
    bytes = vfslam_required_bytes(&lim);
    buf = malloc(bytes);
    assert_non_null(buf);
    vfslam_config_default(&cfg);
    assert_code(vfslam_init(buf, bytes, &lim, &cfg, &slam), VFSLAM_ERR_INVALID_ARGUMENT);
    free(buf);
    lim.max_outlier_paths = lim.max_outlier_path_edges = 0;
    bytes = vfslam_required_bytes(&lim);
    buf = malloc(bytes);
    assert_non_null(buf);
    assert_code(vfslam_init(buf, bytes, &lim, &cfg, &slam), VFSLAM_OK);
    cfg.outlier_max_paths = 13;
    assert_code(vfslam_set_config(slam, &cfg), VFSLAM_ERR_INVALID_ARGUMENT);
    cfg.outlier_max_paths = 12;
    cfg.outlier_max_path_edges = 65;
    assert_code(vfslam_set_config(slam, &cfg), VFSLAM_ERR_INVALID_ARGUMENT);
    free(buf);
}

/* The public data sets are clean: the default (reject) keeps every chi2 target over ALL edges. */
static void public_data_sets_keep_their_chi2_targets(void **state)
{
    static const struct { const char *file; double best; } sets[] = {
        {"intel.g2o", 45.0047}, {"MIT.g2o", 41.1633}, {"manhattan.g2o", 3549.04}, {"city10000.g2o", 511.985}};
    size_t i;
    (void)state;
    for (i = 0; i < sizeof sets / sizeof sets[0]; ++i) {
        const char *path = vt_require_dataset(sets[i].file);
        vfslam_limits lim = {0, 0, 0, 0, 0};
        vfslam_file_report rep;
        vfslam_solve_stats st;
        vfslam_t *slam;
        double chi2;
        assert_int_equal(vfslam_file_scan(path, &lim, &rep), VFSLAM_OK);
        slam = vt_track(vt_make(&lim, NULL));
        assert_int_equal(vfslam_file_load(slam, path, &rep), VFSLAM_OK);
        assert_int_equal(vfslam_solve(slam, &st), VFSLAM_OK);
        assert_int_equal(vfslam_chi2(slam, &chi2), VFSLAM_OK); /* every edge, rejected or not */
        fprintf(stderr, "%s: chi2 %.6f over all edges (best %.6g), %u rejected, outliers %.1f ms of %.1f\n",
                sets[i].file, chi2, sets[i].best, st.edges_rejected, st.ms_outliers, st.ms_total);
        assert_true(chi2 <= 1.001 * sets[i].best);
        vt_release(slam);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(noise_free_city_nothing_rejected_exact_recovery),
        cmocka_unit_test(cycle_test_stops_at_the_deadline),
        cmocka_unit_test(clean_noisy_cities_keep_their_closures),
        cmocka_unit_test(cities_with_false_closures_meet_the_targets),
        cmocka_unit_test(dense_city_chi2_test_catches_what_the_cycle_test_cannot_reach),
        cmocka_unit_test(single_gross_false_closure_on_a_small_loop),
        cmocka_unit_test(one_long_loop_keeps_its_true_closure),
        cmocka_unit_test(many_random_false_closures_leave_the_clean_optimum),
        cmocka_unit_test(grouped_false_closures_leave_the_clean_optimum),
        cmocka_unit_test(weak_ring_with_random_false_closures),
        cmocka_unit_test(keep_mode_rejects_nothing),
        cmocka_unit_test(verdicts_have_reasons),
        cmocka_unit_test(bridges_are_never_rejected),
        cmocka_unit_test(recheck_readmits_and_rejects),
        cmocka_unit_test(recheck_changes_trigger_a_final_solve),
        cmocka_unit_test(tiny_and_broken_chain_graphs),
        cmocka_unit_test(config_limits_and_determinism),
        cmocka_unit_test(arena_floor_small_robot),
        cmocka_unit_test_teardown(small_robot_solves_in_its_floor, vt_release_tracked),
        cmocka_unit_test_teardown(random_dense_graphs_never_run_out_of_scratch, vt_release_tracked),
        cmocka_unit_test_teardown(configs_beyond_the_sized_search_are_refused, vt_release_tracked),
        cmocka_unit_test_teardown(public_data_sets_keep_their_chi2_targets, vt_release_tracked),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
