/* The arena's size (issue 17, DESIGN.md "Arena layout"): the formula written there, computed here
 * from its table, equals vfslam_required_bytes; and the floor for a small robot, 64 keyframes and
 * 128 edges, ingests and solves a noise-free graph exactly in an arena of exactly that size. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "test_support.h"
#include "core/internal.h"
#include "core/se2.h"
#include "outliers/outliers.h"

static size_t a16(size_t x)
{
    return (x + 15u) & ~(size_t)15u;
}

static size_t id_capacity(size_t n)
{
    size_t cap = 16;
    while (cap < 2 * n) cap <<= 1;
    return cap;
}

/* DESIGN.md "The formula", term by term */
static size_t formula(const vfslam_limits *l)
{
    size_t n = l->max_nodes, m = l->max_edges, g = l->max_gps_fixes;
    size_t K = l->max_outlier_paths ? l->max_outlier_paths : 12, H = l->max_outlier_path_edges ? l->max_outlier_path_edges : 64;
    size_t top = 48 * n + 35 * m + 112;
    size_t seed = 384 * m + 1248 * g + 120 * n, polish = 364 * m + 80 * g + 384 * n;
    size_t systems = top + (seed > polish ? seed : polish) + 1024 + 4 * m + 25 * n + 96;
    size_t outliers = top + vfs_outlier_scratch_bytes(n, m, K, H);
    size_t scratch = systems > outliers ? systems : outliers;
    return a16(sizeof(struct vfslam)) + a16(8 * n) + a16(8 * n) + a16(24 * n) + a16(n) + a16(4 * n) + a16(4 * n) +
           a16(4 * id_capacity(n)) + a16(sizeof(vfs_edge_rec) * m) + a16(sizeof(vfs_check) * m) +
           a16(sizeof(vfs_gps_rec) * g) + a16(scratch);
}

static void formula_equals_required_bytes(void **state)
{
    static const vfslam_limits limits[] = {
        {64, 128, 0, 0, 0},  {1, 1, 0, 0, 0},       {2, 1, 0, 0, 0},      {64, 63, 64, 0, 0},
        {200, 250, 0, 0, 0}, {50, 400, 30, 0, 0},   {1000, 2000, 100, 0, 0}, {64, 128, 0, 1000, 100000},
        {64, 128, 0, 2, 2},  {100000, 200000, 0, 0, 0}, {300, 3000, 0, 40, 500}, {10, 1000, 5, 0, 0},
    };
    size_t k;
    (void)state;
    if (sizeof(void *) == 8) { /* the table's records (an ABI that aligns doubles to 4 packs them) */
        assert_int_equal(sizeof(vfs_edge_rec), 176);
        assert_int_equal(sizeof(vfs_check), 16);
        assert_int_equal(sizeof(vfs_gps_rec), 48);
    }
    for (k = 0; k < sizeof limits / sizeof limits[0]; ++k) {
        size_t want = formula(&limits[k]), got = vfslam_required_bytes(&limits[k]);
        if (want != got)
            print_error("limits {%u, %u, %u, %u, %u}: formula %zu, vfslam_required_bytes %zu\n",
                        limits[k].max_nodes, limits[k].max_edges, limits[k].max_gps_fixes,
                        limits[k].max_outlier_paths, limits[k].max_outlier_path_edges, want, got);
        assert_true(want == got);
    }
}

#define N 64
#define M 128

/* a noise-free 64-keyframe, 128-edge graph: two laps of a wavy circle, odometry and closures */
static void make_graph(vfslam_pose truth[N], vfslam_edge edges[M])
{
    uint32_t k, m = 0;
    vt_rng r = {17};
    for (k = 0; k < N; ++k) {
        double a = 2.0 * VT_PI * (double)k / 32.0, rad = 10.0 + 0.5 * sin(0.7 * (double)k);
        truth[k].x = rad * cos(a);
        truth[k].y = rad * sin(a);
        truth[k].theta = vfs_wrap_angle(a + 0.5 * VT_PI + 0.1 * cos(0.3 * (double)k));
    }
    while (m < M) {
        uint32_t i, j;
        vfslam_pose d;
        if (m < N - 1) {
            i = m;
            j = m + 1;
        } else {
            i = (uint32_t)(vt_uniform(&r) * N);
            j = (uint32_t)(vt_uniform(&r) * N);
            if (i == j) continue;
        }
        d = vfs_se2_between(truth[i], truth[j]);
        edges[m] = vt_edge((int64_t)i, (int64_t)j, d.x, d.y, d.theta);
        vt_diag_info(edges[m].information, 100.0, 100.0, 2500.0);
        edges[m].sensor = j == i + 1 ? VFSLAM_SENSOR_ODOMETRY : VFSLAM_SENSOR_LOOP_CLOSURE;
        ++m;
    }
}

static double largest_error(const vfslam_t *slam, const vfslam_pose truth[N])
{
    vfslam_pose p0, pk;
    double worst = 0.0;
    uint32_t k;
    assert_int_equal(vfslam_get_pose(slam, 0, &p0, NULL), VFSLAM_OK);
    for (k = 0; k < N; ++k) {
        vfslam_pose e, t;
        assert_int_equal(vfslam_get_pose(slam, (int64_t)k, &pk, NULL), VFSLAM_OK);
        e = vfs_se2_between(p0, pk);
        t = vfs_se2_between(truth[0], truth[k]);
        worst = fmax(worst, fmax(fabs(e.x - t.x), fmax(fabs(e.y - t.y), fabs(vfs_wrap_angle(e.theta - t.theta)))));
    }
    return worst;
}

/* 64 keyframes, 128 edges in exactly vfslam_required_bytes: every edge in, every method and
 * backend, outliers REJECT (the default) and KEEP, each pose exact to 1e-9 */
static void small_robot_floor_solves_exactly(void **state)
{
    vfslam_limits lim = {N, M, 0, 0, 0};
    size_t bytes = vfslam_required_bytes(&lim);
    vfslam_pose truth[N];
    vfslam_edge edges[M];
    unsigned char *buf;
    int method, linear, outliers;
    (void)state;
    make_graph(truth, edges);
    /* the figure DESIGN.md gives for x86-64 (other ABIs differ in the handle and §6's records) */
    if (sizeof(void *) == 8) assert_int_equal(bytes, 114464);
    assert_true(bytes > 0 && bytes <= 112u * 1024u);
    buf = malloc(bytes);
    assert_non_null(buf);
    for (method = VFSLAM_METHOD_SEED; method <= VFSLAM_METHOD_FULL; ++method)
        for (linear = VFSLAM_LINEAR_QR; linear <= VFSLAM_LINEAR_CHOLESKY; ++linear)
            for (outliers = VFSLAM_OUTLIERS_KEEP; outliers <= VFSLAM_OUTLIERS_REJECT; ++outliers) {
                vfslam_config cfg;
                vfslam_t *slam;
                vfslam_solve_stats st;
                uint32_t k;
                vfslam_config_default(&cfg);
                cfg.method = (vfslam_method)method;
                cfg.linear_solver = (vfslam_linear_solver)linear;
                cfg.outliers = (vfslam_outlier_mode)outliers;
                memset(buf, 0, bytes);
                assert_int_equal(vfslam_init(buf, bytes - 1, &lim, &cfg, &slam), VFSLAM_ERR_BUFFER_TOO_SMALL);
                assert_int_equal(vfslam_init(buf, bytes, &lim, &cfg, &slam), VFSLAM_OK);
                for (k = 0; k < N; ++k) assert_int_equal(vfslam_add_keyframe(slam, (int64_t)k, 0.1 * k), VFSLAM_OK);
                for (k = 0; k < M; ++k) assert_int_equal(vfslam_add_edge(slam, &edges[k]), VFSLAM_OK);
                assert_int_equal(vfslam_node_count(slam), N);
                assert_int_equal(vfslam_edge_count(slam), M);
                assert_int_equal(vfslam_solve(slam, &st), VFSLAM_OK);
                assert_int_equal(st.edges_rejected, 0);
                assert_true(largest_error(slam, truth) <= 1e-9);
                assert_int_equal(vfslam_deinit(slam), VFSLAM_OK);
            }
    free(buf);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(formula_equals_required_bytes),
        cmocka_unit_test(small_robot_floor_solves_exactly),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
