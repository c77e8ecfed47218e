/*
 * The LCM message contract (lcm_types/, one .lcm file a type): constants, exact round trips of every type through
 * the generated C code, distinct fingerprints, and a publish/subscribe round trip on memq://.
 * tests/lcm/python_client.py checks the same types against the Python lcm package.
 */
#include "lcm_test_support.h"

static void test_constants_match_the_library(void **state)
{
    (void)state;
    assert_int_equal(VFSLAM_EDGE_T_ODOMETRY, VFSLAM_SENSOR_ODOMETRY);
    assert_int_equal(VFSLAM_EDGE_T_IMU, VFSLAM_SENSOR_IMU);
    assert_int_equal(VFSLAM_EDGE_T_WHEEL, VFSLAM_SENSOR_WHEEL);
    assert_int_equal(VFSLAM_EDGE_T_LIDAR, VFSLAM_SENSOR_LIDAR);
    assert_int_equal(VFSLAM_EDGE_T_CAMERA, VFSLAM_SENSOR_CAMERA);
    assert_int_equal(VFSLAM_EDGE_T_LOOP_CLOSURE, VFSLAM_SENSOR_LOOP_CLOSURE);
    assert_string_equal(vfb_status_name(VFSLAM_STATUS_T_OK), "OK");
    assert_string_equal(vfb_status_name(VFSLAM_STATUS_T_PENDING_FULL), "PENDING_FULL");
    assert_string_equal(vfb_status_name(VFSLAM_STATUS_T_STOPPING), "STOPPING");
    assert_string_equal(vfb_status_name(99), "?");
}

static void test_edge_round_trip(void **state)
{
    vfslam_edge_t a, b;
    unsigned char buf[256];
    int n, k;
    (void)state;
    memset(&a, 0, sizeof a);
    a.utime = INT64_MIN + 3;
    a.from_id = -9000000000000000000LL;
    a.to_id = 9000000000000000000LL;
    a.dx = 1.0 / 3.0;
    a.dy = -0.0;
    a.dtheta = 3.141592653589793;
    for (k = 0; k < 6; ++k) a.information[k] = 1e-300 * (k + 1);
    a.sensor = VFSLAM_EDGE_T_LOOP_CLOSURE;
    n = vfslam_edge_t_encode(buf, 0, (int)sizeof buf, &a);
    assert_int_equal(n, vfslam_edge_t_encoded_size(&a));
    assert_int_equal(n, 8 + 3 * 8 + 3 * 8 + 6 * 8 + 1);
    memset(&b, 0xff, sizeof b);
    assert_int_equal(vfslam_edge_t_decode(buf, 0, n, &b), n);
    assert_int_equal(b.utime, a.utime);
    assert_int_equal(b.from_id, a.from_id);
    assert_int_equal(b.to_id, a.to_id);
    assert_memory_equal(&b.dx, &a.dx, sizeof a.dx);
    assert_memory_equal(&b.dy, &a.dy, sizeof a.dy); /* -0.0 keeps its sign */
    assert_memory_equal(&b.dtheta, &a.dtheta, sizeof a.dtheta);
    assert_memory_equal(b.information, a.information, sizeof a.information);
    assert_int_equal(b.sensor, a.sensor);
    vfslam_edge_t_decode_cleanup(&b);
}

static void test_gps_and_solve_round_trip(void **state)
{
    vfslam_gps_t g, g2;
    vfslam_solve_request_t r, r2;
    unsigned char buf[128];
    int n;
    (void)state;
    g.utime = 42;
    g.node_id = -7;
    g.latitude_deg = 48.85661400000001;
    g.longitude_deg = -179.99999999;
    g.std_m = 1.5;
    n = vfslam_gps_t_encode(buf, 0, (int)sizeof buf, &g);
    assert_int_equal(n, 8 + 2 * 8 + 3 * 8);
    assert_int_equal(vfslam_gps_t_decode(buf, 0, n, &g2), n);
    assert_memory_equal(&g, &g2, sizeof g);
    r.utime = 1;
    r.seq = INT64_MAX;
    n = vfslam_solve_request_t_encode(buf, 0, (int)sizeof buf, &r);
    assert_int_equal(n, 8 + 16);
    assert_int_equal(vfslam_solve_request_t_decode(buf, 0, n, &r2), n);
    assert_int_equal(r2.seq, INT64_MAX);
    assert_int_equal(r2.utime, 1);
}

static void test_pose_array_round_trip(void **state)
{
    int64_t ids[3] = {5, -1, 1LL << 40};
    double x[3] = {0.0, 1.5, -2.25}, y[3] = {0.0, 1e-17, 3e8}, th[3] = {0.0, -3.0, 3.14};
    vfslam_pose_array_t a, b;
    unsigned char buf[512];
    int n;
    (void)state;
    memset(&a, 0, sizeof a);
    a.utime = 9;
    a.seq = 77;
    a.num_poses = 3;
    a.ids = ids;
    a.x = x;
    a.y = y;
    a.theta = th;
    a.chi2 = 12.5;
    a.num_edges = 4;
    a.solve_ms = 0.25;
    n = vfslam_pose_array_t_encode(buf, 0, (int)sizeof buf, &a);
    assert_int_equal(n, 8 + 8 + 8 + 4 + 3 * 32 + 8 + 4 + 8); /* the listener's length rule */
    memset(&b, 0, sizeof b);
    assert_int_equal(vfslam_pose_array_t_decode(buf, 0, n, &b), n);
    assert_int_equal(b.seq, 77);
    assert_int_equal(b.num_poses, 3);
    assert_memory_equal(b.ids, ids, sizeof ids);
    assert_memory_equal(b.x, x, sizeof x);
    assert_memory_equal(b.y, y, sizeof y);
    assert_memory_equal(b.theta, th, sizeof th);
    assert_true(b.chi2 == 12.5 && b.num_edges == 4 && b.solve_ms == 0.25);
    vfslam_pose_array_t_decode_cleanup(&b);
    /* a truncated pose array is refused by the generated decoder */
    memset(&b, 0, sizeof b);
    assert_true(vfslam_pose_array_t_decode(buf, 0, n - 1, &b) < 0);
    vfslam_pose_array_t_decode_cleanup(&b);
}

static void test_status_round_trip(void **state)
{
    vfslam_status_t a, b;
    unsigned char buf[512];
    int n;
    (void)state;
    memset(&a, 0, sizeof a);
    a.utime = 3;
    a.code = VFSLAM_STATUS_T_REFUSED;
    a.message = (char *)"edge 3->9: information not positive definite";
    a.edges_accepted = 10;
    a.edges_rejected = 2;
    a.messages_malformed = 7;
    a.library_error = VFSLAM_ERR_NOT_POSITIVE_DEFINITE;
    a.inputs = 19;
    n = vfslam_status_t_encode(buf, 0, (int)sizeof buf, &a);
    assert_true(n > 0);
    memset(&b, 0, sizeof b);
    assert_int_equal(vfslam_status_t_decode(buf, 0, n, &b), n);
    assert_string_equal(b.message, a.message);
    assert_int_equal(b.code, VFSLAM_STATUS_T_REFUSED);
    assert_int_equal(b.library_error, VFSLAM_ERR_NOT_POSITIVE_DEFINITE);
    assert_int_equal(b.edges_accepted, 10);
    assert_int_equal(b.edges_rejected, 2);
    assert_int_equal(b.messages_malformed, 7);
    assert_int_equal(b.inputs, 19);
    vfslam_status_t_decode_cleanup(&b);
}

/* Every type's first 8 bytes differ: a message on the wrong channel is told apart. */
static void test_fingerprints_distinct(void **state)
{
    unsigned char fp[5][64];
    vfslam_edge_t e;
    vfslam_gps_t g;
    vfslam_solve_request_t r;
    vfslam_pose_array_t p;
    vfslam_status_t s;
    int i, j;
    (void)state;
    memset(&e, 0, sizeof e);
    memset(&g, 0, sizeof g);
    memset(&r, 0, sizeof r);
    memset(&p, 0, sizeof p);
    memset(&s, 0, sizeof s);
    s.message = (char *)"";
    {
        unsigned char big[256];
        vfslam_edge_t_encode(big, 0, 256, &e);
        memcpy(fp[0], big, 8);
        vfslam_gps_t_encode(big, 0, 256, &g);
        memcpy(fp[1], big, 8);
        vfslam_solve_request_t_encode(big, 0, 256, &r);
        memcpy(fp[2], big, 8);
        vfslam_pose_array_t_encode(big, 0, 256, &p);
        memcpy(fp[3], big, 8);
        vfslam_status_t_encode(big, 0, 256, &s);
        memcpy(fp[4], big, 8);
    }
    for (i = 0; i < 5; ++i)
        for (j = i + 1; j < 5; ++j)
            assert_true(memcmp(fp[i], fp[j], 8) != 0);
}

static int g_got;
static vfslam_edge_t g_seen;
static void on_edge(const lcm_recv_buf_t *rb, const char *ch, const vfslam_edge_t *m, void *u)
{
    (void)rb;
    (void)u;
    assert_string_equal(ch, "VFSLAM_EDGE");
    g_seen = *m;
    g_got++;
}

static void test_memq_publish_subscribe(void **state)
{
    lcm_t *lcm = lcm_create("memq://");
    vfslam_edge_t m = lt_edge(1, 2, 0.5, -0.25, 0.125);
    vfslam_edge_t_subscription_t *s;
    (void)state;
    assert_non_null(lcm);
    s = vfslam_edge_t_subscribe(lcm, "VFSLAM_EDGE", on_edge, NULL);
    assert_non_null(s);
    g_got = 0;
    assert_int_equal(vfslam_edge_t_publish(lcm, "VFSLAM_EDGE", &m), 0);
    assert_int_equal(vfslam_edge_t_publish(lcm, "OTHER", &m), 0);
    while (lcm_handle_timeout(lcm, 0) > 0) {}
    assert_int_equal(g_got, 1);
    assert_int_equal(g_seen.from_id, 1);
    assert_int_equal(g_seen.to_id, 2);
    assert_true(g_seen.dx == 0.5 && g_seen.dy == -0.25 && g_seen.dtheta == 0.125);
    assert_memory_equal(g_seen.information, m.information, sizeof m.information);
    assert_int_equal(g_seen.sensor, m.sensor);
    vfslam_edge_t_unsubscribe(lcm, s);
    lcm_destroy(lcm);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_constants_match_the_library),
        cmocka_unit_test(test_edge_round_trip),
        cmocka_unit_test(test_gps_and_solve_round_trip),
        cmocka_unit_test(test_pose_array_round_trip),
        cmocka_unit_test(test_status_round_trip),
        cmocka_unit_test(test_fingerprints_distinct),
        cmocka_unit_test(test_memq_publish_subscribe),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
