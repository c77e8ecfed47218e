/* §5 GPS: exact recovery with fixes, GPS fixing scale and heading, dropouts, fixes before their
 * odometry, degenerate fix sets, and geodetic read-back. */
#include <math.h>
#include <stdlib.h>

#include "test_support.h"

static const vfslam_method methods[3] = {VFSLAM_METHOD_SEED, VFSLAM_METHOD_DECOUPLED, VFSLAM_METHOD_FULL};

static vfslam_sim_config drive(uint32_t n, uint64_t seed, int noise_free)
{
    vfslam_sim_config sc;
    vfslam_sim_config_default(&sc);
    sc.keyframes = n;
    sc.seed = seed;
    sc.noise_free = noise_free;
    sc.loop_probability = 0.0; /* odometry only: GPS is the only thing against drift */
    sc.gps_every = 10;
    sc.gps_sigma_m = 1.5;
    sc.grid_blocks = 20;
    sc.block_m = 20;
    return sc;
}

/* A simulated fix given in the local frame (vfslam_add_gps_local), accepted. */
static void add_local_fix(vfslam_t *slam, const vfslam_sim_gps *fix)
{
    assert_int_equal(vfslam_add_gps_local(slam, fix->node_id, fix->east_m, fix->north_m, fix->std_m),
                     VFSLAM_OK);
}

/* An empty handle sized for g, with the default config. */
static vfslam_t *handle_for(const vfslam_sim_graph *g)
{
    vfslam_limits lim = vfslam_sim_limits(g);
    return vt_make(&lim, NULL);
}

/* feed keyframes, edges and GPS (as local east/north, so the test needs no GeographicLib) */
static vfslam_t *feed(const vfslam_sim_graph *g, vfslam_method method, int with_gps)
{
    vfslam_limits lim = vfslam_sim_limits(g);
    vfslam_config cfg;
    vfslam_t *slam;
    uint32_t q;
    vfslam_config_default(&cfg);
    cfg.method = method;
    slam = vt_make(&lim, &cfg);
    assert_int_equal(vfslam_sim_feed(g, slam, 0), VFSLAM_OK);
    for (q = 0; with_gps && q < g->gps_count; ++q)
        add_local_fix(slam, &g->gps[q]);
    return slam;
}

/* largest ENU position error against the truth (no alignment: GPS fixes the frame) */
static double enu_error(const vfslam_t *slam, const vfslam_sim_graph *g, double *max_heading)
{
    double worst = 0;
    uint32_t k;
    *max_heading = 0;
    for (k = 0; k < g->node_count; ++k) {
        vfslam_pose p;
        assert_int_equal(vfslam_get_pose_enu(slam, g->ids[k], &p), VFSLAM_OK);
        worst = fmax(worst, hypot(p.x - g->truth[k].x, p.y - g->truth[k].y));
        *max_heading = fmax(*max_heading, fabs(remainder(p.theta - g->truth[k].theta, 2 * VT_PI)));
    }
    return worst;
}

/* RMS of positions after the best rigid alignment (ATE) */
static double ate(const vfslam_t *slam, const vfslam_sim_graph *g)
{
    double ex = 0, ey = 0, tx = 0, ty = 0, sxx = 0, sxy = 0, sum = 0, c, s, rot;
    uint32_t k, n = g->node_count;
    vfslam_pose *p = malloc(sizeof *p * n);
    for (k = 0; k < n; ++k) {
        assert_int_equal(vfslam_get_pose(slam, g->ids[k], &p[k], NULL), VFSLAM_OK);
        ex += p[k].x; ey += p[k].y; tx += g->truth[k].x; ty += g->truth[k].y;
    }
    ex /= n; ey /= n; tx /= n; ty /= n;
    for (k = 0; k < n; ++k) {
        double ax = p[k].x - ex, ay = p[k].y - ey, bx = g->truth[k].x - tx, by = g->truth[k].y - ty;
        sxx += ax * bx + ay * by;
        sxy += ax * by - ay * bx;
    }
    rot = atan2(sxy, sxx);
    c = cos(rot); s = sin(rot);
    for (k = 0; k < n; ++k) {
        double ax = p[k].x - ex, ay = p[k].y - ey;
        double dx = c * ax - s * ay - (g->truth[k].x - tx), dy = s * ax + c * ay - (g->truth[k].y - ty);
        sum += dx * dx + dy * dy;
    }
    free(p);
    return sqrt(sum / n);
}

static void exact_recovery_with_noise_free_gps(void **state)
{
    vfslam_sim_config sc = drive(1500, 3, 1);
    vfslam_sim_graph g;
    int mi;
    (void)state;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    for (mi = 0; mi < 3; ++mi) {
        vfslam_solve_stats st;
        vfslam_t *slam = feed(&g, methods[mi], 1);
        double ep, ea, enu, head;
        vfslam_georef T;
        assert_int_equal(vfslam_solve(slam, &st), VFSLAM_OK);
        assert_int_equal(st.georeferenced, 1);
        vt_pose_errors(slam, g.ids, g.truth, g.node_count, &ep, &ea);
        assert_true(ep < 1e-6 && ea < 1e-6);
        /* the ENU poses are the truth itself: the simulator's frame is east/north */
        enu = enu_error(slam, &g, &head);
        assert_true(enu < 1e-6 && head < 1e-6);
        assert_int_equal(vfslam_get_georef(slam, &T), VFSLAM_OK);
        assert_true(fabs(T.scale - 1.0) < 1e-9);
        vt_free(slam);
    }
    vfslam_sim_free(&g);
}

/* The seed map's scale and heading are arbitrary in the gauge frame; GPS alone fixes them. */
static void gps_alone_fixes_scale_and_heading(void **state)
{
    vfslam_sim_config sc = drive(800, 9, 1);
    vfslam_sim_graph g;
    vfslam_t *slam;
    vfslam_georef T;
    double head, enu;
    (void)state;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    slam = feed(&g, VFSLAM_METHOD_SEED, 1);
    assert_int_equal(vfslam_solve(slam, NULL), VFSLAM_OK);
    assert_int_equal(vfslam_get_georef(slam, &T), VFSLAM_OK);
    /* the gauge node's true heading is the rotation from the local frame to east/north */
    assert_true(fabs(remainder(T.rotation - g.truth[0].theta, 2 * VT_PI)) < 1e-9);
    assert_true(fabs(T.east - g.truth[0].x) < 1e-6 && fabs(T.north - g.truth[0].y) < 1e-6);
    enu = enu_error(slam, &g, &head);
    assert_true(enu < 1e-6 && head < 1e-6);
    vt_free(slam);
    vfslam_sim_free(&g);
}

/* A noisy odometry-only drive: GPS cuts the drift by a large factor; the seed method improves too. */
static void gps_bounds_drift_on_a_noisy_drive(void **state)
{
    vfslam_sim_config sc = drive(3000, 21, 0);
    vfslam_sim_graph g;
    double ate_none[3], ate_gps[3];
    int mi;
    (void)state;
    sc.sigma_xy_m = 0.1;
    sc.sigma_theta_rad = 0.02;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    for (mi = 0; mi < 3; ++mi) {
        vfslam_t *a = feed(&g, methods[mi], 0), *b = feed(&g, methods[mi], 1);
        assert_int_equal(vfslam_solve(a, NULL), VFSLAM_OK);
        assert_int_equal(vfslam_solve(b, NULL), VFSLAM_OK);
        ate_none[mi] = ate(a, &g);
        ate_gps[mi] = ate(b, &g);
        vt_free(a);
        vt_free(b);
    }
    assert_true(ate_gps[2] <= 0.15 * ate_none[2]);
    assert_true(ate_gps[2] < 3 * 1.5); /* within a few GPS sigmas */
    assert_true(ate_gps[0] < ate_none[0]);
    vfslam_sim_free(&g);
}

/* Long GPS dropouts: fixes only in the first and last fifth of the drive. */
static void gps_dropouts(void **state)
{
    vfslam_sim_config sc = drive(2000, 13, 0);
    vfslam_sim_graph g;
    vfslam_t *slam;
    vfslam_solve_stats st;
    uint32_t q, kept = 0;
    (void)state;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    slam = handle_for(&g);
    assert_int_equal(vfslam_sim_feed(&g, slam, 0), VFSLAM_OK);
    for (q = 0; q < g.gps_count; ++q) {
        if (q > g.gps_count / 5 && q < 4 * g.gps_count / 5) continue;
        add_local_fix(slam, &g.gps[q]);
        ++kept;
    }
    assert_true(kept < g.gps_count / 2);
    assert_int_equal(vfslam_solve(slam, &st), VFSLAM_OK);
    assert_int_equal(st.georeferenced, 1);
    assert_true(ate(slam, &g) < 5.0);
    vt_free(slam);
    vfslam_sim_free(&g);
}

/* A fix may arrive before the odometry edge that connects its keyframe. */
static void fixes_before_their_odometry(void **state)
{
    vfslam_sim_config sc = drive(600, 4, 1);
    vfslam_sim_graph g;
    vfslam_t *slam;
    vfslam_solve_stats st;
    uint32_t k, e = 0, q = 0;
    double ep, ea;
    (void)state;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    slam = handle_for(&g);
    for (k = 0; k < g.node_count; ++k) {
        assert_int_equal(vfslam_add_keyframe(slam, g.ids[k], k), VFSLAM_OK);
        /* the fix first, then the edges that reach this keyframe */
        for (; q < g.gps_count && g.gps[q].node_id == g.ids[k]; ++q)
            add_local_fix(slam, &g.gps[q]);
        for (; e < g.edge_count; ++e) {
            uint32_t a, b;
            if (vfslam_node_index(slam, g.edges[e].from_id, &a) != VFSLAM_OK ||
                vfslam_node_index(slam, g.edges[e].to_id, &b) != VFSLAM_OK)
                break;
            assert_int_equal(vfslam_add_edge(slam, &g.edges[e]), VFSLAM_OK);
        }
    }
    assert_int_equal(e, g.edge_count);
    /* The fix loop only fires while the next fix belongs to this keyframe: fixes out of keyframe
     * order, or none at all, would leave the claim untested, so every fix must have gone in. */
    assert_true(g.gps_count > 0);
    assert_int_equal(q, g.gps_count);
    assert_int_equal(vfslam_gps_count(slam), g.gps_count);
    assert_int_equal(vfslam_solve(slam, &st), VFSLAM_OK);
    assert_int_equal(st.georeferenced, 1);
    vt_pose_errors(slam, g.ids, g.truth, g.node_count, &ep, &ea);
    assert_true(ep < 1e-6 && ea < 1e-6);
    vt_free(slam);
    vfslam_sim_free(&g);
}

/* All fixes at one spot give no heading: the solve succeeds without a georeference (fallback). */
static void coincident_fixes_fall_back_to_the_local_frame(void **state)
{
    vfslam_sim_config sc = drive(300, 8, 1);
    vfslam_sim_graph g;
    vfslam_t *slam;
    vfslam_solve_stats st;
    vfslam_georef T;
    vfslam_pose p;
    double ep, ea;
    (void)state;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    slam = handle_for(&g);
    assert_int_equal(vfslam_sim_feed(&g, slam, 0), VFSLAM_OK);
    assert_int_equal(vfslam_add_gps_local(slam, g.ids[5], 10, 20, 1), VFSLAM_OK);
    assert_int_equal(vfslam_add_gps_local(slam, g.ids[9], 10, 20, 1), VFSLAM_OK);
    assert_int_equal(vfslam_solve(slam, &st), VFSLAM_OK);
    assert_int_equal(st.georeferenced, 0);
    assert_int_equal(vfslam_get_georef(slam, &T), VFSLAM_ERR_GPS_DEGENERATE);
    assert_int_equal(vfslam_get_pose_enu(slam, g.ids[3], &p), VFSLAM_ERR_GPS_DEGENERATE);
    vt_pose_errors(slam, g.ids, g.truth, g.node_count, &ep, &ea);
    assert_true(ep < 1e-6 && ea < 1e-6);
    vt_free(slam);
    vfslam_sim_free(&g);
}

/* Collinear fixes (a straight road) still fix scale, heading and origin in the plane. */
static void collinear_fixes_are_enough(void **state)
{
    vt_graph gr;
    vt_rng r = {1};
    vfslam_config cfg;
    vfslam_limits lim = {40, 39, 40, 0, 0};
    vfslam_t *slam;
    vfslam_georef T;
    uint32_t k;
    (void)state;
    vt_graph_init(&gr, 40, 39);
    for (k = 0; k < gr.n; ++k) {
        gr.ids[k] = k;
        gr.truth[k].x = 100 + 2.0 * k * cos(0.5);
        gr.truth[k].y = -50 + 2.0 * k * sin(0.5);
        gr.truth[k].theta = 0.5;
    }
    for (k = 0; k + 1 < gr.n; ++k) vt_graph_edge(&gr, k, k + 1, 0.05, 0.01, 0, &r);
    vfslam_config_default(&cfg);
    slam = vt_make(&lim, &cfg);
    for (k = 0; k < gr.n; ++k) assert_int_equal(vfslam_add_keyframe(slam, gr.ids[k], 0), VFSLAM_OK);
    for (k = 0; k < gr.m; ++k) assert_int_equal(vfslam_add_edge(slam, &gr.edges[k]), VFSLAM_OK);
    for (k = 0; k < gr.n; k += 5)
        assert_int_equal(vfslam_add_gps_local(slam, gr.ids[k], gr.truth[k].x, gr.truth[k].y, 0.5), VFSLAM_OK);
    assert_int_equal(vfslam_solve(slam, NULL), VFSLAM_OK);
    assert_int_equal(vfslam_get_georef(slam, &T), VFSLAM_OK);
    assert_true(fabs(T.rotation - 0.5) < 1e-6);
    assert_true(fabs(T.east - 100) < 1e-6 && fabs(T.north + 50) < 1e-6);
    vt_free(slam);
    vt_graph_free(&gr);
}

/* With GeographicLib: geodetic fixes in, latitude/longitude out, matching the fixes. */
static void geodetic_read_back(void **state)
{
    vfslam_sim_config sc = drive(500, 2, 1);
    vfslam_sim_graph g;
    vfslam_t *slam;
    uint32_t q;
    (void)state;
    assert_int_equal(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    if (!isfinite(g.gps[0].latitude_deg)) {
        vfslam_sim_free(&g);
        vt_skip("built without GeographicLib: no geodetic GPS fixes");
    }
    slam = handle_for(&g);
    assert_int_equal(vfslam_sim_feed(&g, slam, 1), VFSLAM_OK);
    assert_int_equal(vfslam_solve(slam, NULL), VFSLAM_OK);
    for (q = 0; q < g.gps_count; ++q) {
        double lat, lon, heading;
        assert_int_equal(vfslam_get_pose_geodetic(slam, g.gps[q].node_id, &lat, &lon, &heading), VFSLAM_OK);
        /* 1e-8 degrees is about a millimetre */
        assert_true(fabs(lat - g.gps[q].latitude_deg) < 1e-8);
        assert_true(fabs(lon - g.gps[q].longitude_deg) < 1e-8);
    }
    vt_free(slam);
    vfslam_sim_free(&g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(exact_recovery_with_noise_free_gps),
        cmocka_unit_test(gps_alone_fixes_scale_and_heading),
        cmocka_unit_test(gps_bounds_drift_on_a_noisy_drive),
        cmocka_unit_test(gps_dropouts),
        cmocka_unit_test(fixes_before_their_odometry),
        cmocka_unit_test(coincident_fixes_fall_back_to_the_local_frame),
        cmocka_unit_test(collinear_fixes_are_enough),
        cmocka_unit_test(geodetic_read_back),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
