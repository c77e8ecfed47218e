/*
 * The simulator (include/vfslam/sim.h): deterministic, exact when noise-free, loop closures where
 * the robot really revisits, false closures in the asked proportion, ids with any stride, GPS at
 * the documented rate, and a feed that a handle accepts as is.
 */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "test_support.h"

#include "geo/geo.h" /* vfs_geo_available / vfs_geo_forward */
#include "vfslam/sim.h"

#define PI 3.14159265358979323846

static double wrap(double a)
{
    return a - 2.0 * PI * floor((a + PI) / (2.0 * PI));
}

/* A handle sized for `limits`, with the default config (vt_free releases it). */
static vfslam_t *make_handle(vfslam_limits limits)
{
    return vt_make(&limits, NULL);
}

/* Keyframe index of an id (ids are first_id + k * stride). */
static uint32_t index_of(const vfslam_sim_graph *g, int64_t id)
{
    uint32_t k;
    for (k = 0; k < g->node_count; ++k)
        if (g->ids[k] == id)
            return k;
    fail_msg("id %lld is not a node", (long long)id);
    return 0;
}

/* The true pose of b in a's frame, with libm trigonometry (independent of the generator). */
static void true_relative(const vfslam_pose *a, const vfslam_pose *b, double *dx, double *dy,
                          double *dth)
{
    double c = cos(a->theta), s = sin(a->theta), ex = b->x - a->x, ey = b->y - a->y;
    *dx = c * ex + s * ey;
    *dy = -s * ex + c * ey;
    *dth = wrap(b->theta - a->theta);
}

static void generate(const vfslam_sim_config *c, vfslam_sim_graph *g)
{
    assert_int_equal(vfslam_sim_generate(c, g), VFSLAM_OK);
}

/* 1 if two generated graphs write identical g2o bytes. */
static int same_bytes(const vfslam_sim_graph *a, const vfslam_sim_graph *b)
{
    const char *pa = vt_tmp_path("sim_a.g2o"), *pb = vt_tmp_path("sim_b.g2o");
    size_t na, nb;
    char *ba, *bb;
    int same;
    assert_int_equal(vfslam_sim_write_g2o(a, pa), VFSLAM_OK);
    assert_int_equal(vfslam_sim_write_g2o(b, pb), VFSLAM_OK);
    ba = vt_read_file(pa, &na);
    bb = vt_read_file(pb, &nb);
    same = na == nb && memcmp(ba, bb, na) == 0;
    free(ba);
    free(bb);
    return same;
}

static void test_defaults(void **state)
{
    vfslam_sim_config c;
    (void)state;
    vfslam_sim_config_default(&c);
    assert_int_equal(c.seed, 1);
    assert_int_equal(c.keyframes, 1000);
    assert_int_equal(c.grid_blocks, 10);
    assert_true(c.block_m == 10.0 && c.step_m == 1.0);
    assert_true(c.sigma_xy_m == 0.05 && c.sigma_theta_rad == 0.01);
    assert_true(c.loop_radius_m == 1.5 && c.loop_probability == 0.3);
    assert_int_equal(c.loop_min_gap, 30);
    assert_int_equal(c.gps_every, 0);
    assert_true(c.false_loop_fraction == 0.0);
    assert_int_equal(c.noise_free, 0);
    assert_int_equal(c.first_id, 0);
    assert_int_equal(c.id_stride, 1);
}

static void test_invalid_config(void **state)
{
    vfslam_sim_config c;
    vfslam_sim_graph g;
    int k;
    (void)state;
    assert_int_equal(vfslam_sim_generate(NULL, &g), VFSLAM_ERR_INVALID_ARGUMENT);
    vfslam_sim_config_default(&c);
    assert_int_equal(vfslam_sim_generate(&c, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    for (k = 0; k < 12; ++k) {
        vfslam_sim_config_default(&c);
        switch (k) {
        case 0: c.keyframes = 0; break;
        case 1: c.grid_blocks = 0; break;
        case 2: c.block_m = 0.0; break;
        case 3: c.step_m = -1.0; break;
        case 4: c.sigma_xy_m = NAN; break;
        case 5: c.sigma_theta_rad = 0.0; break;
        case 6: c.loop_probability = 1.5; break;
        case 7: c.loop_radius_m = -1.0; break;
        case 8: c.id_stride = 0; break;
        case 9: c.first_id = INT64_MAX - 10; break; /* ids overflow */
        case 10: c.gps_every = 5; c.gps_sigma_m = 0.0; break;
        default: c.false_loop_fraction = -0.5; break;
        }
        memset(&g, 0xab, sizeof g);
        assert_int_equal(vfslam_sim_generate(&c, &g), VFSLAM_ERR_INVALID_ARGUMENT);
        assert_int_equal(g.node_count, 0); /* the graph is left empty, safe to free */
        assert_null(g.edges);
        vfslam_sim_free(&g);
    }
}

static void test_determinism(void **state)
{
    vfslam_sim_config c;
    vfslam_sim_graph a, b, d;
    uint32_t k;
    (void)state;
    vfslam_sim_config_default(&c);
    c.keyframes = 2000;
    c.gps_every = 10;
    c.false_loop_fraction = 0.2;
    generate(&c, &a);
    generate(&c, &b);
    assert_int_equal(a.edge_count, b.edge_count);
    for (k = 0; k < a.node_count; ++k) {
        assert_memory_equal(&a.truth[k], &b.truth[k], sizeof a.truth[k]);
    }
    assert_true(same_bytes(&a, &b));
    c.seed = 2;
    generate(&c, &d);
    assert_false(same_bytes(&a, &d));
    vfslam_sim_free(&a);
    vfslam_sim_free(&b);
    vfslam_sim_free(&d);
}

/* A pinned value: catches a platform or compiler that changes the random streams or the noise. */
static void test_golden_values(void **state)
{
    vfslam_sim_config c;
    vfslam_sim_graph g;
    const char *path = vt_tmp_path("sim_golden.g2o");
    size_t n;
    char *text;
    (void)state;
    vfslam_sim_config_default(&c);
    generate(&c, &g);
    assert_int_equal(vfslam_sim_write_g2o(&g, path), VFSLAM_OK);
    text = vt_read_file(path, &n);
    assert_non_null(strstr(text, "\nEDGE_SE2 0 1 1.0048167852672407 0.047939022499681516 "
                                 "0.0030129926942570055 "));
    free(text);
    vfslam_sim_free(&g);
}

static void test_noise_free_is_exact(void **state)
{
    vfslam_sim_config c;
    vfslam_sim_graph g;
    uint32_t k, turns = 0, loops = 0;
    (void)state;
    vfslam_sim_config_default(&c);
    c.keyframes = 3000;
    c.noise_free = 1;
    generate(&c, &g);
    for (k = 0; k < g.edge_count; ++k) {
        const vfslam_edge *e = &g.edges[k];
        double dx, dy, dth;
        true_relative(&g.truth[index_of(&g, e->from_id)], &g.truth[index_of(&g, e->to_id)], &dx,
                      &dy, &dth);
        assert_true(fabs(dx - e->dx) <= 1e-12);
        assert_true(fabs(dy - e->dy) <= 1e-12);
        assert_true(fabs(wrap(dth - e->dtheta)) <= 1e-12);
        if (e->sensor == VFSLAM_SENSOR_ODOMETRY) {
            /* one step forward, turning by 0 or +-90 degrees, never a U-turn */
            assert_true(fabs(e->dx - c.step_m) <= 1e-12 && fabs(e->dy) <= 1e-12);
            assert_true(fabs(e->dtheta) <= 1e-12 || fabs(fabs(e->dtheta) - PI / 2) <= 1e-12);
            turns += fabs(e->dtheta) > 1.0;
        } else {
            ++loops;
        }
    }
    assert_true(turns > 10);
    assert_true(loops > 10);
    /* the robot stays on the streets of the city */
    for (k = 0; k < g.node_count; ++k) {
        double x = g.truth[k].x, y = g.truth[k].y, side = c.grid_blocks * c.block_m;
        assert_true(x >= 0 && y >= 0 && x <= side && y <= side);
        assert_true(fmod(x, c.block_m) == 0.0 || fmod(y, c.block_m) == 0.0);
    }
    vfslam_sim_free(&g);
}

static void test_loop_closures(void **state)
{
    vfslam_sim_config c;
    vfslam_sim_graph g;
    uint32_t k, loops = 0, odometry = 0, last_newer = 0;
    uint8_t *closed;
    (void)state;
    vfslam_sim_config_default(&c);
    c.keyframes = 3000;
    generate(&c, &g);
    closed = calloc(g.node_count, 1);
    assert_non_null(closed);
    for (k = 0; k < g.edge_count; ++k) {
        const vfslam_edge *e = &g.edges[k];
        uint32_t a = index_of(&g, e->from_id), b = index_of(&g, e->to_id);
        assert_true(b > a);           /* older -> newer */
        assert_true(b >= last_newer); /* time order */
        last_newer = b;
        assert_int_equal(g.edge_is_false[k], 0);
        if (e->sensor == VFSLAM_SENSOR_ODOMETRY) {
            assert_int_equal(b, a + 1);
            assert_int_equal(b, ++odometry); /* one per step, in order */
            continue;
        }
        assert_int_equal(e->sensor, VFSLAM_SENSOR_LOOP_CLOSURE);
        assert_true(b - a >= c.loop_min_gap);
        assert_true(hypot(g.truth[a].x - g.truth[b].x, g.truth[a].y - g.truth[b].y) <=
                    c.loop_radius_m);
        assert_int_equal(closed[b], 0); /* at most one closure per keyframe */
        closed[b] = 1;
        assert_true(e->information[0] == 1.0 / (c.loop_sigma_xy_m * c.loop_sigma_xy_m));
        ++loops;
    }
    assert_int_equal(odometry, g.node_count - 1);
    assert_true(loops > 30);
    free(closed);

    /* probability 0 or radius 0: no closures at all */
    vfslam_sim_free(&g);
    c.loop_probability = 0.0;
    generate(&c, &g);
    assert_int_equal(g.edge_count, g.node_count - 1);
    vfslam_sim_free(&g);
}

static void test_false_loops(void **state)
{
    vfslam_sim_config c;
    vfslam_sim_graph g;
    uint32_t k, fakes = 0, trues = 0, last_newer = 0;
    int interleaved = 0;
    (void)state;
    vfslam_sim_config_default(&c);
    c.keyframes = 4000;
    c.false_loop_fraction = 0.25;
    generate(&c, &g);
    for (k = 0; k < g.edge_count; ++k) {
        const vfslam_edge *e = &g.edges[k];
        uint32_t a = index_of(&g, e->from_id), b = index_of(&g, e->to_id);
        assert_true(b >= last_newer);
        last_newer = b;
        if (!g.edge_is_false[k]) {
            trues += e->sensor == VFSLAM_SENSOR_LOOP_CLOSURE;
            interleaved |= fakes > 0;
            continue;
        }
        ++fakes;
        assert_int_equal(e->sensor, VFSLAM_SENSOR_LOOP_CLOSURE);
        assert_true(b > a && b - a >= c.loop_min_gap);
        assert_true(fabs(e->dx) <= c.block_m && fabs(e->dy) <= c.block_m);
        assert_true(fabs(e->dtheta) <= PI);
    }
    assert_true(trues > 0);
    assert_int_equal(fakes, (uint32_t)floor(0.25 * trues + 0.5));
    assert_true(interleaved); /* attached as their newer node arrives, not appended at the end */
    vfslam_sim_free(&g);
}

static void test_noise_flag_keeps_topology(void **state)
{
    vfslam_sim_config c;
    vfslam_sim_graph noisy, exact;
    uint32_t k;
    (void)state;
    vfslam_sim_config_default(&c);
    c.keyframes = 2000;
    c.false_loop_fraction = 0.1;
    generate(&c, &noisy);
    c.noise_free = 1;
    generate(&c, &exact);
    assert_int_equal(noisy.edge_count, exact.edge_count);
    for (k = 0; k < noisy.edge_count; ++k) {
        assert_int_equal(noisy.edges[k].from_id, exact.edges[k].from_id);
        assert_int_equal(noisy.edges[k].to_id, exact.edges[k].to_id);
        assert_int_equal(noisy.edge_is_false[k], exact.edge_is_false[k]);
    }
    vfslam_sim_free(&noisy);
    vfslam_sim_free(&exact);
}

/* Odometry errors have the configured standard deviation and no bias. */
static void test_noise_statistics(void **state)
{
    vfslam_sim_config c;
    vfslam_sim_graph g;
    uint32_t k, n = 0;
    double sum[3] = {0, 0, 0}, sq[3] = {0, 0, 0}, sigma[3];
    int d;
    (void)state;
    vfslam_sim_config_default(&c);
    c.keyframes = 20000;
    c.loop_probability = 0.0;
    generate(&c, &g);
    sigma[0] = sigma[1] = c.sigma_xy_m;
    sigma[2] = c.sigma_theta_rad;
    for (k = 0; k < g.edge_count; ++k) {
        const vfslam_edge *e = &g.edges[k];
        double t[3], r[3];
        true_relative(&g.truth[k], &g.truth[k + 1], &t[0], &t[1], &t[2]);
        r[0] = e->dx - t[0];
        r[1] = e->dy - t[1];
        r[2] = wrap(e->dtheta - t[2]);
        for (d = 0; d < 3; ++d) {
            sum[d] += r[d];
            sq[d] += r[d] * r[d];
        }
        ++n;
    }
    for (d = 0; d < 3; ++d) {
        double mean = sum[d] / n, sd = sqrt(sq[d] / n - mean * mean);
        assert_true(fabs(mean) < 4.0 * sigma[d] / sqrt((double)n));
        assert_true(fabs(sd / sigma[d] - 1.0) < 0.03);
    }
    vfslam_sim_free(&g);
}

static void test_negative_stride_feeds(void **state)
{
    vfslam_sim_config c;
    vfslam_sim_graph g;
    vfslam_t *slam;
    uint32_t k;
    (void)state;
    vfslam_sim_config_default(&c);
    c.keyframes = 600;
    c.first_id = 1000;
    c.id_stride = -3;
    c.false_loop_fraction = 0.5;
    generate(&c, &g);
    for (k = 0; k < g.node_count; ++k)
        assert_int_equal(g.ids[k], 1000 - 3 * (int64_t)k);
    for (k = 0; k < g.edge_count; ++k) {
        uint32_t a = index_of(&g, g.edges[k].from_id), b = index_of(&g, g.edges[k].to_id);
        assert_true(a < b);
    }
    slam = make_handle(vfslam_sim_limits(&g));
    assert_int_equal(vfslam_sim_feed(&g, slam, 1), VFSLAM_OK);
    assert_int_equal(vfslam_node_count(slam), g.node_count);
    assert_int_equal(vfslam_edge_count(slam), g.edge_count);
    for (k = 0; k < g.node_count; ++k) {
        int64_t id;
        double ts;
        assert_int_equal(vfslam_node_id(slam, k, &id), VFSLAM_OK);
        assert_int_equal(id, g.ids[k]);
        assert_int_equal(vfslam_node_timestamp(slam, id, &ts), VFSLAM_OK);
        assert_true(ts == (double)k * 0.1);
    }
    for (k = 0; k < g.edge_count; ++k) {
        vfslam_edge e;
        assert_int_equal(vfslam_get_edge(slam, k, &e), VFSLAM_OK);
        assert_int_equal(e.from_id, g.edges[k].from_id);
        assert_int_equal(e.to_id, g.edges[k].to_id);
        assert_true(e.dx == g.edges[k].dx && e.dtheta == g.edges[k].dtheta);
    }
    vt_free(slam);
    vfslam_sim_free(&g);
}

static void test_gps(void **state)
{
    vfslam_sim_config c;
    vfslam_sim_graph g;
    vfslam_t *slam;
    uint32_t q;
    (void)state;
    vfslam_sim_config_default(&c);
    c.keyframes = 1000;
    c.gps_every = 7;
    generate(&c, &g);
    assert_int_equal(g.gps_count, 1000 / 7);
    for (q = 0; q < g.gps_count; ++q) {
        const vfslam_sim_gps *f = &g.gps[q];
        uint32_t k = 7 * q + 6;
        assert_int_equal(f->node_id, g.ids[k]);
        assert_true(f->std_m == c.gps_sigma_m);
        assert_true(fabs(f->east_m - g.truth[k].x) < 6.0 * c.gps_sigma_m);
        assert_true(fabs(f->north_m - g.truth[k].y) < 6.0 * c.gps_sigma_m);
        if (vfs_geo_available()) {
            double e, n;
            assert_int_equal(vfs_geo_forward(c.origin_lat_deg, c.origin_lon_deg, f->latitude_deg,
                                             f->longitude_deg, &e, &n),
                             VFSLAM_OK);
            assert_true(fabs(e - f->east_m) < 1e-6 && fabs(n - f->north_m) < 1e-6);
        } else {
            assert_true(isnan(f->latitude_deg) && isnan(f->longitude_deg));
        }
    }
    slam = make_handle(vfslam_sim_limits(&g));
    assert_int_equal(vfslam_sim_feed(&g, slam, 1), VFSLAM_OK);
    assert_int_equal(vfslam_gps_count(slam), g.gps_count);
    vt_free(slam);
    slam = make_handle(vfslam_sim_limits(&g));
    assert_int_equal(vfslam_sim_feed(&g, slam, 0), VFSLAM_OK);
    assert_int_equal(vfslam_gps_count(slam), 0);
    vt_free(slam);
    vfslam_sim_free(&g);

    /* noise-free fixes sit on the truth */
    c.noise_free = 1;
    generate(&c, &g);
    assert_int_equal(g.gps_count, 1000 / 7); /* the loop below must check every fix, not none */
    for (q = 0; q < g.gps_count; ++q) {
        uint32_t k = 7 * q + 6;
        assert_true(g.gps[q].east_m == g.truth[k].x && g.gps[q].north_m == g.truth[k].y);
    }
    vfslam_sim_free(&g);
}

static void test_limits_and_tiny_graphs(void **state)
{
    vfslam_sim_config c;
    vfslam_sim_graph g;
    vfslam_limits l = {0, 0, 0, 0, 0};
    uint32_t k;
    (void)state;
    vfslam_sim_config_default(&c);
    c.keyframes = 1;
    generate(&c, &g);
    assert_int_equal(g.node_count, 1);
    assert_int_equal(g.edge_count, 0);
    l = vfslam_sim_limits(&g);
    assert_int_equal(l.max_nodes, 1);
    assert_int_equal(l.max_edges, 1);
    assert_int_equal(l.max_gps_fixes, 0);
    vfslam_sim_free(&g);

    /* one block, one step per block: every node is a corner of a square, the robot circles it */
    c.keyframes = 40;
    c.grid_blocks = 1;
    c.step_m = c.block_m;
    c.noise_free = 1;
    c.gps_every = 3;
    generate(&c, &g);
    l = vfslam_sim_limits(&g);
    assert_int_equal(l.max_nodes, g.node_count);
    assert_int_equal(l.max_edges, g.edge_count);
    assert_int_equal(l.max_gps_fixes, g.gps_count);
    /* the corner loop below runs over the odometry edges: all 39 of them, not zero */
    assert_int_equal(g.node_count, 40);
    assert_true(g.edge_count >= g.node_count - 1);
    for (k = 0; k + 1 < g.node_count; ++k)
        assert_true(fabs(fabs(g.edges[k].dtheta) - PI / 2) < 1e-12); /* turn at every corner */
    vfslam_sim_free(&g);
}

static void test_write_truth(void **state)
{
    vfslam_sim_config c;
    vfslam_sim_graph g;
    const char *path = vt_tmp_path("truth.txt");
    FILE *fp;
    long long id;
    double x, y, th;
    uint32_t k = 0;
    (void)state;
    vfslam_sim_config_default(&c);
    c.keyframes = 50;
    c.first_id = 7;
    generate(&c, &g);
    assert_int_equal(vfslam_sim_write_truth(&g, path), VFSLAM_OK);
    fp = fopen(path, "r");
    assert_non_null(fp);
    while (fscanf(fp, "%lld %lf %lf %lf", &id, &x, &y, &th) == 4) {
        assert_true(k < g.node_count);
        assert_int_equal(id, g.ids[k]);
        assert_true(x == g.truth[k].x && y == g.truth[k].y && th == g.truth[k].theta);
        ++k;
    }
    fclose(fp);
    assert_int_equal(k, g.node_count);
    assert_int_equal(vfslam_sim_write_truth(&g, "/nonexistent-dir/truth.txt"), VFSLAM_ERR_IO);
    assert_int_equal(vfslam_sim_write_g2o(&g, "/nonexistent-dir/g.g2o"), VFSLAM_ERR_IO);
    vfslam_sim_free(&g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults),
        cmocka_unit_test(test_invalid_config),
        cmocka_unit_test(test_determinism),
        cmocka_unit_test(test_golden_values),
        cmocka_unit_test(test_noise_free_is_exact),
        cmocka_unit_test(test_loop_closures),
        cmocka_unit_test(test_false_loops),
        cmocka_unit_test(test_noise_flag_keeps_topology),
        cmocka_unit_test(test_noise_statistics),
        cmocka_unit_test(test_negative_stride_feeds),
        cmocka_unit_test(test_gps),
        cmocka_unit_test(test_limits_and_tiny_graphs),
        cmocka_unit_test(test_write_truth),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
