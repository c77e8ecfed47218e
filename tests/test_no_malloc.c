/*
 * "Nothing on the ingestion path (vfslam_add_*) allocates" (include/vfslam/vfslam.h), measured with
 * the heap meter (tools/heap_meter.h), which replaces malloc and friends in this executable, so
 * every allocation made by the library, CSparse or libc is counted.
 *
 * A simulated city of 5000 keyframes with a GPS fix every 10 keyframes is generated once (heap,
 * outside any measured window); each test lays an arena out on a buffer it allocates before its
 * window, then resets the meter and feeds, reads back or rejects.  Inside a window the tests call
 * no cmocka assertion and no stdio: results are collected in locals and checked afterwards.
 *
 * A solve is the one place allowed to allocate (CSparse's factorisation): it must, and it must give
 * every byte back, on success and on failure.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "test_support.h"

#include "heap_meter.h"

#define CITY_KEYFRAMES 5000
#define CITY_GPS_EVERY 10
#define SPARE 16 /* room for a few keyframes, edges and fixes beyond the city */

static vfslam_sim_graph g_city;

static int setup_city(void **state)
{
    vfslam_sim_config sc;
    (void)state;
    vfslam_sim_config_default(&sc);
    sc.keyframes = CITY_KEYFRAMES;
    sc.gps_every = CITY_GPS_EVERY;
    sc.seed = 7;
    if (vfslam_sim_generate(&sc, &g_city) != VFSLAM_OK) return -1;
    if (g_city.node_count != CITY_KEYFRAMES || g_city.gps_count < CITY_KEYFRAMES / CITY_GPS_EVERY)
        return -1;
    return 0;
}

static int teardown_city(void **state)
{
    (void)state;
    vfslam_sim_free(&g_city);
    return 0;
}

/* An arena for the city plus SPARE of each kind, allocated here (before any window). */
static vfslam_t *make_city_arena(void)
{
    vfslam_limits l = vfslam_sim_limits(&g_city);
    l.max_nodes += SPARE;
    l.max_edges += SPARE;
    l.max_gps_fixes += SPARE;
    return vt_make(&l, NULL);
}

static void check_no_calls(size_t calls, const char *what)
{
    if (calls != 0) {
        print_error("%s: %zu heap allocation call(s)\n", what, calls);
        fail();
    }
}

/* The meter is live in this executable: a malloc in a window is counted (else every "0 calls"
 * below would prove nothing). */
static void test_meter_counts_an_allocation(void **state)
{
    void *volatile p;
    size_t calls;
    (void)state;
    vfslam_heap_meter_reset();
    p = malloc(1000);
    calls = vfslam_heap_meter_calls();
    free(p);
    assert_non_null(p);
    assert_true(calls >= 1);
}

/* Feed the city by hand: every keyframe, then every edge, then every GPS fix in local metres.
 * Returns the number of calls that did not return VFSLAM_OK.  No allocation, no assertion. */
static unsigned feed_city_local(vfslam_t *slam)
{
    unsigned bad = 0;
    uint32_t k;
    for (k = 0; k < g_city.node_count; ++k)
        bad += vfslam_add_keyframe(slam, g_city.ids[k], 0.1 * k) != VFSLAM_OK;
    for (k = 0; k < g_city.edge_count; ++k)
        bad += vfslam_add_edge(slam, &g_city.edges[k]) != VFSLAM_OK;
    for (k = 0; k < g_city.gps_count; ++k)
        bad += vfslam_add_gps_local(slam, g_city.gps[k].node_id, g_city.gps[k].east_m,
                                    g_city.gps[k].north_m, g_city.gps[k].std_m) != VFSLAM_OK;
    return bad;
}

/* Every read-back call over the whole graph; returns the number of mismatches or failures. */
/* solve_due: what vfslam_solve_due must say (the default policy solves on loop closures: 1 before
 * the first solve of the city, 0 after it) */
static unsigned read_back_city(const vfslam_t *slam, int solve_due)
{
    unsigned bad = 0;
    uint32_t k;
    double chi2 = -1.0;
    bad += vfslam_node_count(slam) != g_city.node_count;
    bad += vfslam_edge_count(slam) != g_city.edge_count;
    bad += vfslam_gps_count(slam) != g_city.gps_count;
    for (k = 0; k < g_city.node_count; ++k) {
        vfslam_pose pose;
        vfslam_pose_source src;
        uint32_t index = UINT32_MAX;
        int64_t id = 0;
        double ts = -1.0;
        bad += vfslam_node_index(slam, g_city.ids[k], &index) != VFSLAM_OK || index != k;
        bad += vfslam_node_id(slam, k, &id) != VFSLAM_OK || id != g_city.ids[k];
        bad += vfslam_node_timestamp(slam, g_city.ids[k], &ts) != VFSLAM_OK || ts != 0.1 * k;
        /* the city is connected and fed in drive order: every node has a propagated pose */
        bad += vfslam_get_pose(slam, g_city.ids[k], &pose, &src) != VFSLAM_OK ||
               !isfinite(pose.x) || src == VFSLAM_POSE_NONE;
    }
    for (k = 0; k < g_city.edge_count; ++k) {
        vfslam_edge e;
        const vfslam_edge *want = &g_city.edges[k];
        bad += vfslam_get_edge(slam, k, &e) != VFSLAM_OK || e.from_id != want->from_id ||
               e.to_id != want->to_id || e.dx != want->dx || e.dy != want->dy ||
               e.dtheta != want->dtheta || e.information[0] != want->information[0] ||
               e.information[5] != want->information[5] || e.sensor != want->sensor;
    }
    for (k = 0; k < g_city.edge_count; ++k) {
        vfslam_edge_status st;
        bad += vfslam_get_edge_status(slam, k, &st) != VFSLAM_OK || st.reason[0] == '\0';
    }
    bad += vfslam_solve_due(slam) != solve_due;
    for (k = 0; k < g_city.gps_count; ++k) {
        vfslam_gps_fix fix;
        bad += vfslam_get_gps(slam, k, &fix) != VFSLAM_OK || fix.node_id != g_city.gps[k].node_id;
    }
    bad += vfslam_chi2(slam, &chi2) != VFSLAM_OK || !(chi2 >= 0.0);
    bad += vfslam_last_error(slam)[0] != '\0';
    return bad;
}

static void test_ingestion_and_read_back_do_not_allocate(void **state)
{
    vfslam_t *slam = make_city_arena();
    size_t calls_feed, calls_read;
    unsigned bad_feed, bad_read;
    (void)state;

    vfslam_heap_meter_reset();
    bad_feed = feed_city_local(slam);
    calls_feed = vfslam_heap_meter_calls();

    vfslam_heap_meter_reset();
    bad_read = read_back_city(slam, 1);
    calls_read = vfslam_heap_meter_calls();

    assert_int_equal(bad_feed, 0);
    assert_int_equal(bad_read, 0);
    check_no_calls(calls_feed, "feeding 5000 keyframes, their edges and local GPS fixes");
    check_no_calls(calls_read, "reading the graph back");
    vt_free(slam);
}

/* vfslam_add_gps converts through GeographicLib (C++): that path must not allocate either. */
static void test_geodetic_gps_ingestion_does_not_allocate(void **state)
{
    vfslam_t *slam = make_city_arena();
    size_t calls;
    unsigned bad = 0, not_available = 0;
    uint32_t k;
    double *lat = malloc(sizeof(double) * g_city.gps_count);
    double *lon = malloc(sizeof(double) * g_city.gps_count);
    (void)state;
    assert_non_null(lat);
    assert_non_null(lon);
    for (k = 0; k < g_city.node_count; ++k)
        assert_int_equal(vfslam_add_keyframe(slam, g_city.ids[k], 0.0), VFSLAM_OK);

    /* geodetic coordinates made here from the local ones (the simulator leaves latitude and
     * longitude NaN in a build without GeographicLib) */
    for (k = 0; k < g_city.gps_count; ++k) {
        lat[k] = 48.8566 + g_city.gps[k].north_m / 111320.0;
        lon[k] = 2.3522 + g_city.gps[k].east_m / (111320.0 * 0.6580);
    }

    vfslam_heap_meter_reset();
    for (k = 0; k < g_city.gps_count; ++k) {
        int rc = vfslam_add_gps(slam, g_city.gps[k].node_id, lat[k], lon[k], g_city.gps[k].std_m);
        not_available += rc == VFSLAM_ERR_NOT_AVAILABLE;
        bad += rc != VFSLAM_OK && rc != VFSLAM_ERR_NOT_AVAILABLE;
    }
    calls = vfslam_heap_meter_calls();

    assert_int_equal(bad, 0);
    assert_true(g_city.gps_count > 0);
#ifdef VFSLAM_HAVE_GEOGRAPHICLIB
    /* linked in: every fix must take the conversion path this test meters */
    assert_int_equal(not_available, 0);
#else
    assert_int_equal(not_available, g_city.gps_count);
#endif
    assert_int_equal(vfslam_gps_count(slam), g_city.gps_count - not_available);
    check_no_calls(calls, "geodetic GPS fixes");
    free(lat);
    free(lon);
    vt_free(slam);
#ifndef VFSLAM_HAVE_GEOGRAPHICLIB
    /* every call was refused before any conversion, so nothing about it was measured */
    vt_skip("built without GeographicLib");
#endif
}

/* The simulator's own feed (keyframe, its edges, its fixes: the robot's order) adds nothing. */
static void test_sim_feed_does_not_allocate(void **state)
{
    vfslam_t *slam = make_city_arena();
    size_t calls;
    int rc;
    (void)state;
    vfslam_heap_meter_reset();
    rc = vfslam_sim_feed(&g_city, slam, 1);
    calls = vfslam_heap_meter_calls();
    assert_int_equal(rc, VFSLAM_OK);
    assert_int_equal(vfslam_node_count(slam), g_city.node_count);
    assert_int_equal(vfslam_edge_count(slam), g_city.edge_count);
    assert_int_equal(vfslam_gps_count(slam), g_city.gps_count);
    check_no_calls(calls, "vfslam_sim_feed");
    vt_free(slam);
}

/* Rejected calls of every kind, on a full city graph: no allocation, and nothing changed. */
static void test_rejected_calls_do_not_allocate(void **state)
{
    vfslam_t *slam = make_city_arena();
    vfslam_edge good = g_city.edges[0], e;
    vfslam_config bad_cfg;
    size_t calls;
    unsigned wrong = 0, k;
    int64_t first = g_city.ids[0], second = g_city.ids[1];
    const char *msg_empty_before, *msg_after;
    int64_t unknown = g_city.ids[g_city.node_count - 1] + 1000003;
    (void)state;
    assert_int_equal(feed_city_local(slam), 0);
    vfslam_config_default(&bad_cfg);
    bad_cfg.eps_thres = NAN;
    msg_empty_before = vfslam_last_error(slam);
    assert_string_equal(msg_empty_before, "");

    vfslam_heap_meter_reset();
    e = good; e.dx = NAN;
    wrong += vfslam_add_edge(slam, &e) != VFSLAM_ERR_NOT_FINITE;
    e = good; e.information[4] = INFINITY;
    wrong += vfslam_add_edge(slam, &e) != VFSLAM_ERR_NOT_FINITE;
    e = good; e.information[0] = -1.0;
    wrong += vfslam_add_edge(slam, &e) != VFSLAM_ERR_NOT_POSITIVE_DEFINITE;
    e = good; e.information[1] = 1e6; /* indefinite */
    wrong += vfslam_add_edge(slam, &e) != VFSLAM_ERR_NOT_POSITIVE_DEFINITE;
    e = good; e.to_id = e.from_id;
    wrong += vfslam_add_edge(slam, &e) != VFSLAM_ERR_SELF_LOOP;
    e = good; e.to_id = unknown;
    wrong += vfslam_add_edge(slam, &e) != VFSLAM_ERR_UNKNOWN_NODE;
    e = good; e.sensor = (vfslam_sensor)6;
    wrong += vfslam_add_edge(slam, &e) != VFSLAM_ERR_INVALID_ARGUMENT;
    wrong += vfslam_add_edge(slam, NULL) != VFSLAM_ERR_INVALID_ARGUMENT;
    wrong += vfslam_add_keyframe(slam, first, 0.0) != VFSLAM_ERR_DUPLICATE_NODE;
    wrong += vfslam_add_keyframe(slam, unknown, NAN) != VFSLAM_ERR_NOT_FINITE;
    wrong += vfslam_add_gps_local(slam, first, 1.0, 2.0, 0.0) != VFSLAM_ERR_BAD_GPS;
    wrong += vfslam_add_gps_local(slam, unknown, 1.0, 2.0, 1.0) != VFSLAM_ERR_UNKNOWN_NODE;
    wrong += vfslam_add_gps_local(slam, first, NAN, 2.0, 1.0) != VFSLAM_ERR_NOT_FINITE;
    wrong += vfslam_add_gps(slam, first, 48.0, 2.0, 1.0) != VFSLAM_ERR_INVALID_ARGUMENT; /* local */
    wrong += vfslam_add_gps(slam, first, 91.0, 2.0, 1.0) != VFSLAM_ERR_BAD_GPS;
    wrong += vfslam_set_config(slam, &bad_cfg) != VFSLAM_ERR_INVALID_ARGUMENT;
    {
        uint32_t index;
        vfslam_pose pose;
        double ts;
        wrong += vfslam_node_index(slam, unknown, &index) != VFSLAM_ERR_UNKNOWN_NODE;
        wrong += vfslam_node_timestamp(slam, unknown, &ts) != VFSLAM_ERR_UNKNOWN_NODE;
        wrong += vfslam_get_pose(slam, unknown, &pose, NULL) != VFSLAM_ERR_UNKNOWN_NODE;
        wrong += vfslam_get_edge(slam, g_city.edge_count + SPARE, &e) != VFSLAM_ERR_INVALID_ARGUMENT;
    }
    for (k = 0; k < 22; ++k) wrong += vfslam_strerror(-(int)k) == NULL;
    msg_after = vfslam_last_error(slam);
    wrong += msg_after[0] == '\0';
    /* fill the spare room, then capacity refusals */
    for (k = 0; k < SPARE; ++k) {
        wrong += vfslam_add_edge(slam, &good) != VFSLAM_OK;
        wrong += vfslam_add_gps_local(slam, second, 1.0, 2.0, 1.0) != VFSLAM_OK;
        wrong += vfslam_add_keyframe(slam, unknown + 1 + (int64_t)k, 0.0) != VFSLAM_OK;
    }
    wrong += vfslam_add_edge(slam, &good) != VFSLAM_ERR_CAPACITY;
    wrong += vfslam_add_gps_local(slam, second, 1.0, 2.0, 1.0) != VFSLAM_ERR_CAPACITY;
    wrong += vfslam_add_keyframe(slam, unknown, 0.0) != VFSLAM_ERR_CAPACITY;
    calls = vfslam_heap_meter_calls();

    assert_int_equal(wrong, 0);
    check_no_calls(calls, "rejected calls");
    assert_int_equal(vfslam_node_count(slam), g_city.node_count + SPARE);
    assert_int_equal(vfslam_edge_count(slam), g_city.edge_count + SPARE);
    assert_int_equal(vfslam_gps_count(slam), g_city.gps_count + SPARE);
    vt_free(slam);
}

/* One solve: it must allocate (CSparse) and give every byte back.  Returns the solve's code. */
static int measured_solve(vfslam_t *slam, size_t *calls, size_t *before, size_t *after,
                          size_t *peak)
{
    int rc;
    *before = vfslam_heap_meter_current();
    vfslam_heap_meter_reset();
    rc = vfslam_solve(slam, NULL);
    *calls = vfslam_heap_meter_calls();
    *after = vfslam_heap_meter_current();
    *peak = vfslam_heap_meter_peak();
    return rc;
}

static void test_solve_allocates_and_frees_everything(void **state)
{
    static const vfslam_method methods[] = {VFSLAM_METHOD_SEED, VFSLAM_METHOD_DECOUPLED,
                                            VFSLAM_METHOD_FULL};
    static const vfslam_linear_solver solvers[] = {VFSLAM_LINEAR_QR, VFSLAM_LINEAR_CHOLESKY};
    vfslam_t *slam = make_city_arena();
    size_t m, s;
    (void)state;
    assert_int_equal(feed_city_local(slam), 0);
    for (m = 0; m < sizeof methods / sizeof methods[0]; ++m)
        for (s = 0; s < sizeof solvers / sizeof solvers[0]; ++s) {
            vfslam_config cfg;
            size_t calls, before, after, peak;
            int rc;
            vfslam_config_default(&cfg);
            cfg.method = methods[m];
            cfg.linear_solver = solvers[s];
            assert_int_equal(vfslam_set_config(slam, &cfg), VFSLAM_OK);
            rc = measured_solve(slam, &calls, &before, &after, &peak);
            if (rc != VFSLAM_OK) print_error("solve: %s\n", vfslam_last_error(slam));
            assert_int_equal(rc, VFSLAM_OK);
            if (calls == 0 || after != before || peak <= before) {
                print_error("method %d solver %d: %zu calls, %zu bytes before, %zu after, peak %zu\n",
                            (int)methods[m], (int)solvers[s], calls, before, after, peak);
                fail();
            }
        }
    vt_free(slam);
}

/* Read-back after a solve (poses SOLVED, every edge with a verdict and its reason) neither. */
static void test_read_back_after_solve_does_not_allocate(void **state)
{
    vfslam_t *slam = make_city_arena();
    size_t calls;
    unsigned bad;
    uint32_t k, checked = 0;
    (void)state;
    assert_int_equal(feed_city_local(slam), 0);
    assert_int_equal(vfslam_solve(slam, NULL), VFSLAM_OK);

    vfslam_heap_meter_reset();
    bad = read_back_city(slam, 0);
    for (k = 0; k < g_city.edge_count; ++k) {
        vfslam_edge_status st;
        checked += vfslam_get_edge_status(slam, k, &st) == VFSLAM_OK &&
                   st.verdict != VFSLAM_VERDICT_UNCHECKED;
    }
    calls = vfslam_heap_meter_calls();

    assert_int_equal(bad, 0);
    assert_int_equal(checked, g_city.edge_count);
    check_no_calls(calls, "reading a solved graph back");
    vt_free(slam);
}

/* Ingestion after a solve (poses propagated from SOLVED ones) stays allocation-free too. */
static void test_ingestion_after_solve_does_not_allocate(void **state)
{
    vfslam_t *slam = make_city_arena();
    size_t calls;
    unsigned bad = 0;
    int64_t last = g_city.ids[g_city.node_count - 1], id = last + 1000;
    vfslam_edge e = g_city.edges[0];
    vfslam_pose pose;
    vfslam_pose_source src = VFSLAM_POSE_NONE;
    (void)state;
    assert_int_equal(feed_city_local(slam), 0);
    assert_int_equal(vfslam_solve(slam, NULL), VFSLAM_OK);
    e.from_id = last;
    e.to_id = id;

    vfslam_heap_meter_reset();
    bad += vfslam_add_keyframe(slam, id, 1e4) != VFSLAM_OK;
    bad += vfslam_add_edge(slam, &e) != VFSLAM_OK;
    bad += vfslam_add_gps_local(slam, id, 1.0, 2.0, 3.0) != VFSLAM_OK;
    bad += vfslam_get_pose(slam, id, &pose, &src) != VFSLAM_OK;
    calls = vfslam_heap_meter_calls();

    assert_int_equal(bad, 0);
    assert_int_equal(src, VFSLAM_POSE_PROPAGATED);
    check_no_calls(calls, "ingestion after a solve");
    vt_free(slam);
}

/* Solves that fail after CSparse has started (rank deficient, non-finite) also free everything,
 * and so do the early refusals (disconnected, empty), which need no heap at all. */
static void test_failed_solves_free_everything(void **state)
{
    static const double scales[] = {1e-300, 1e300};
    size_t k, calls, before, after, peak;
    vfslam_edge e;
    vfslam_t *slam;
    int rc;
    (void)state;
    for (k = 0; k < sizeof scales / sizeof scales[0]; ++k) {
        vfslam_limits l = {0, 0, 0, 0, 0};
        vfslam_config cfg;
        l.max_nodes = 3;
        l.max_edges = 2;
        l.max_gps_fixes = 0;
        vfslam_config_default(&cfg);
        cfg.method = VFSLAM_METHOD_DECOUPLED;
        slam = vt_make(&l, &cfg);
        assert_int_equal(vfslam_add_keyframe(slam, 0, 0.0), VFSLAM_OK);
        assert_int_equal(vfslam_add_keyframe(slam, 1, 0.0), VFSLAM_OK);
        assert_int_equal(vfslam_add_keyframe(slam, 2, 0.0), VFSLAM_OK);
        memset(&e, 0, sizeof e);
        e.from_id = 0;
        e.to_id = 1;
        e.dx = 1.0;
        e.dtheta = 0.1;
        vt_diag_info(e.information, scales[k], scales[k], scales[k]);
        assert_int_equal(vfslam_add_edge(slam, &e), VFSLAM_OK);
        e.from_id = 1;
        e.to_id = 2;
        e.dy = 0.2;
        assert_int_equal(vfslam_add_edge(slam, &e), VFSLAM_OK);
        rc = measured_solve(slam, &calls, &before, &after, &peak);
        if (after != before) {
            print_error("scale %g: solve returned %d (%s) and kept %zu of %zu bytes\n", scales[k],
                        rc, vfslam_last_error(slam), after - before, peak - before);
            fail();
        }
        /* a failure from inside the factorisation, after CSparse had allocated */
        assert_true(rc == VFSLAM_ERR_RANK_DEFICIENT || rc == VFSLAM_ERR_NUMERICAL);
        assert_true(calls > 0);
        vt_free(slam);
    }

    /* the city plus an island: solved without it (its copy of the city freed too) */
    slam = make_city_arena();
    assert_int_equal(feed_city_local(slam), 0);
    assert_int_equal(vfslam_add_keyframe(slam, -999999, 0.0), VFSLAM_OK);
    rc = measured_solve(slam, &calls, &before, &after, &peak);
    assert_int_equal(rc, VFSLAM_OK);
    assert_int_equal(after, before);
    vt_free(slam);

    /* EMPTY */
    slam = make_city_arena();
    rc = measured_solve(slam, &calls, &before, &after, &peak);
    assert_int_equal(rc, VFSLAM_ERR_EMPTY);
    check_no_calls(calls, "a solve refused as empty");
    vt_free(slam);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_meter_counts_an_allocation),
        cmocka_unit_test(test_ingestion_and_read_back_do_not_allocate),
        cmocka_unit_test(test_geodetic_gps_ingestion_does_not_allocate),
        cmocka_unit_test(test_sim_feed_does_not_allocate),
        cmocka_unit_test(test_rejected_calls_do_not_allocate),
        cmocka_unit_test(test_solve_allocates_and_frees_everything),
        cmocka_unit_test(test_read_back_after_solve_does_not_allocate),
        cmocka_unit_test(test_ingestion_after_solve_does_not_allocate),
        cmocka_unit_test(test_failed_solves_free_everything),
    };
    return vt_run_group_tests(tests, setup_city, teardown_city);
}
