/* The public benchmarks in ../shared/datasets (never committed): sizes, and the accuracy targets
 * of --method full (chi2 <= 1.001 x the best known) and of --method decoupled (chi2 no worse than
 * GTSAM's LAGO on the same file, as bench/compare measured it).  All four must be there: a test
 * whose file is absent is skipped (ctest: Skipped; under CI=true a failure), never passed. */
#include <stdio.h>
#include <stdlib.h>

#include "test_support.h"
#include "vfslam/io.h"

typedef struct dataset {
    const char *file;
    uint32_t poses, edges;
    double best_chi2;
    double lago_chi2; /* GTSAM 4.3 LAGO (bench/results/compare-2026-12-14.md) */
} dataset;

static const dataset sets[] = {
    {"intel.g2o", 1728, 2512, 45.0047, 46.7345},
    {"MIT.g2o", 808, 827, 41.1633, 2611.53},
    {"manhattan.g2o", 3500, 5453, 3549.04, 20547.2},
    {"city10000.g2o", 10000, 20687, 511.985, 512.0485982},
};

static vfslam_t *load(const dataset *d, vfslam_method method)
{
    const char *path = vt_require_dataset(d->file);
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_file_report rep;
    vfslam_config cfg;
    vfslam_t *slam;
    assert_int_equal(vfslam_file_scan(path, &lim, &rep), VFSLAM_OK);
    assert_int_equal(rep.nodes, d->poses);
    assert_int_equal(rep.edges, d->edges);
    vfslam_config_default(&cfg);
    cfg.method = method;
    slam = vt_make(&lim, &cfg);
    assert_int_equal(vfslam_file_load(slam, path, &rep), VFSLAM_OK);
    assert_int_equal(vfslam_node_count(slam), d->poses);
    assert_int_equal(vfslam_edge_count(slam), d->edges);
    return slam;
}

/* Solve every public set with `method`; check(set, stats) asserts on each.  Skips the test when
 * a set is missing. */
static void solve_each_set(vfslam_method method, void (*check)(const dataset *, const vfslam_solve_stats *))
{
    size_t k;
    for (k = 0; k < sizeof sets / sizeof sets[0]; ++k) {
        vfslam_solve_stats st;
        vfslam_t *slam = vt_track(load(&sets[k], method));
        assert_int_equal(vfslam_solve(slam, &st), VFSLAM_OK);
        check(&sets[k], &st);
        vt_release(slam);
    }
}

static void full_reaches_the_best_chi2(const dataset *d, const vfslam_solve_stats *st)
{
    fprintf(stderr, "%s: chi2 %.6f (best known %.6g), linear %.4f, %d iterations\n", d->file,
            st->chi2_final, d->best_chi2, st->chi2_linear, st->iterations);
    assert_true(st->chi2_final <= 1.001 * d->best_chi2);
}

static void decoupled_below_lago(const dataset *d, const vfslam_solve_stats *st)
{
    fprintf(stderr, "%s: decoupled chi2 %.6f (LAGO %.10g)\n", d->file, st->chi2_final, d->lago_chi2);
    assert_true(st->chi2_final <= d->lago_chi2);
}

static void public_sets_load_with_their_sizes_and_reach_the_best_chi2(void **state)
{
    (void)state;
    solve_each_set(VFSLAM_METHOD_FULL, full_reaches_the_best_chi2);
}

static void decoupled_is_no_worse_than_lago(void **state)
{
    (void)state;
    solve_each_set(VFSLAM_METHOD_DECOUPLED, decoupled_below_lago);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_teardown(public_sets_load_with_their_sizes_and_reach_the_best_chi2, vt_release_tracked),
        cmocka_unit_test_teardown(decoupled_is_no_worse_than_lago, vt_release_tracked),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
