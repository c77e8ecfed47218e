/*
 * bridge/validate.c: every way an input message can be malformed is named with the right status
 * code, and random bytes never crash the decoder or pass as a message.
 */
#include "lcm_test_support.h"

static int encode_edge(const vfslam_edge_t *m, unsigned char *buf)
{
    return vfslam_edge_t_encode(buf, 0, 256, m);
}

static vfslam_gps_t gps_msg(int64_t utime, int64_t node, double lat, double lon, double std_m)
{
    vfslam_gps_t g;
    g.utime = utime;
    g.node_id = node;
    g.latitude_deg = lat;
    g.longitude_deg = lon;
    g.std_m = std_m;
    return g;
}

static void test_valid_messages_decode(void **state)
{
    unsigned char buf[256];
    vfslam_edge_t in = lt_edge(3, 4, 1.0, 0.0, 0.1), out;
    vfslam_gps_t g, g2;
    vfslam_solve_request_t r, r2;
    vfslam_edge e;
    vfb_reason why;
    int n;
    (void)state;
    n = encode_edge(&in, buf);
    assert_int_equal(vfb_decode_edge(buf, (uint32_t)n, &out, &why), 0);
    assert_int_equal(out.from_id, 3);
    assert_int_equal(out.to_id, 4);
    vfb_edge_from_msg(&out, &e);
    assert_int_equal(e.from_id, 3);
    assert_true(e.dtheta == 0.1);
    assert_int_equal(e.sensor, VFSLAM_SENSOR_ODOMETRY);
    assert_true(e.information[5] == 1000.0);

    g = gps_msg(1, 4, 48.0, 2.0, 1.0);
    n = vfslam_gps_t_encode(buf, 0, 256, &g);
    assert_int_equal(vfb_decode_gps(buf, (uint32_t)n, &g2, &why), 0);
    assert_int_equal(g2.node_id, 4);
    r.utime = 1;
    r.seq = 5;
    n = vfslam_solve_request_t_encode(buf, 0, 256, &r);
    assert_int_equal(vfb_decode_solve(buf, (uint32_t)n, &r2, &why), 0);
    assert_int_equal(r2.seq, 5);
}

static void test_short_long_and_null(void **state)
{
    unsigned char buf[256];
    vfslam_edge_t in = lt_edge(1, 2, 1.0, 0.0, 0.0), out;
    vfb_reason why;
    int n, len;
    (void)state;
    n = encode_edge(&in, buf);
    for (len = 0; len < n; ++len) {
        assert_int_equal(vfb_decode_edge(buf, (uint32_t)len, &out, &why), -1);
        assert_int_equal(why.code, VFSLAM_STATUS_T_DECODE_FAILED);
    }
    buf[n] = 0;
    assert_int_equal(vfb_decode_edge(buf, (uint32_t)n + 1, &out, &why), -1); /* a trailing byte */
    assert_int_equal(why.code, VFSLAM_STATUS_T_DECODE_FAILED);
    assert_non_null(strstr(why.text, "bytes"));
    assert_int_equal(vfb_decode_edge(NULL, 0, &out, &why), -1);
    assert_int_equal(why.code, VFSLAM_STATUS_T_DECODE_FAILED);
}

static void test_wrong_fingerprint(void **state)
{
    unsigned char buf[256];
    vfslam_gps_t g;
    vfslam_edge_t in = lt_edge(1, 2, 1.0, 0.0, 0.0), out;
    vfslam_solve_request_t r;
    vfb_reason why;
    int n, bit;
    (void)state;
    memset(&g, 0, sizeof g);
    n = vfslam_gps_t_encode(buf, 0, 256, &g);
    assert_int_equal(vfb_decode_edge(buf, (uint32_t)n, &out, &why), -1); /* a gps_t on the edge channel */
    assert_int_equal(why.code, VFSLAM_STATUS_T_BAD_FINGERPRINT);
    assert_non_null(strstr(why.text, "fingerprint"));
    assert_int_equal(vfb_decode_solve(buf, (uint32_t)n, &r, &why), -1);
    assert_int_equal(why.code, VFSLAM_STATUS_T_BAD_FINGERPRINT);
    /* any single flipped bit of the fingerprint: another version of the type */
    n = encode_edge(&in, buf);
    for (bit = 0; bit < 64; ++bit) {
        buf[bit / 8] ^= (unsigned char)(1u << (bit % 8));
        assert_int_equal(vfb_decode_edge(buf, (uint32_t)n, &out, &why), -1);
        assert_int_equal(why.code, VFSLAM_STATUS_T_BAD_FINGERPRINT);
        buf[bit / 8] ^= (unsigned char)(1u << (bit % 8));
    }
}

static void test_not_finite_fields_are_named(void **state)
{
    static const char *const names[9] = {"dx", "dy", "dtheta", "information[0]",
                                         "information[1]", "information[2]", "information[3]",
                                         "information[4]", "information[5]"};
    const double bad[3] = {NAN, INFINITY, -INFINITY};
    unsigned char buf[256];
    vfb_reason why;
    int f, v, n;
    (void)state;
    for (f = 0; f < 9; ++f)
        for (v = 0; v < 3; ++v) {
            vfslam_edge_t m = lt_edge(1, 2, 1.0, 0.0, 0.0), out;
            double *field = f == 0 ? &m.dx : f == 1 ? &m.dy : f == 2 ? &m.dtheta
                                                                       : &m.information[f - 3];
            *field = bad[v];
            n = encode_edge(&m, buf);
            assert_int_equal(vfb_decode_edge(buf, (uint32_t)n, &out, &why), -1);
            assert_int_equal(why.code, VFSLAM_STATUS_T_NOT_FINITE);
            assert_non_null(strstr(why.text, names[f]));
        }
    for (f = 0; f < 3; ++f) {
        vfslam_gps_t g = gps_msg(0, 1, 1.0, 1.0, 1.0), out;
        *(f == 0 ? &g.latitude_deg : f == 1 ? &g.longitude_deg : &g.std_m) = NAN;
        n = vfslam_gps_t_encode(buf, 0, 256, &g);
        assert_int_equal(vfb_decode_gps(buf, (uint32_t)n, &out, &why), -1);
        assert_int_equal(why.code, VFSLAM_STATUS_T_NOT_FINITE);
    }
}

static void test_sensor_out_of_range(void **state)
{
    const int8_t bad[4] = {-1, 6, 127, -128};
    unsigned char buf[256];
    vfb_reason why;
    int k, n;
    (void)state;
    for (k = 0; k < 4; ++k) {
        vfslam_edge_t m = lt_edge(1, 2, 1.0, 0.0, 0.0), out;
        m.sensor = bad[k];
        n = encode_edge(&m, buf);
        assert_int_equal(vfb_decode_edge(buf, (uint32_t)n, &out, &why), -1);
        assert_int_equal(why.code, VFSLAM_STATUS_T_BAD_FIELD);
        assert_non_null(strstr(why.text, "sensor"));
    }
    for (k = 0; k <= 5; ++k) {
        vfslam_edge_t m = lt_edge(1, 2, 1.0, 0.0, 0.0), out;
        m.sensor = (int8_t)k;
        n = encode_edge(&m, buf);
        assert_int_equal(vfb_decode_edge(buf, (uint32_t)n, &out, &why), 0);
    }
}

/* Random bytes, random lengths, with and without a valid fingerprint in front: the validator
 * answers every one (ASan/UBSan builds check it never reads outside the buffer). */
static void test_random_bytes(void **state)
{
    unsigned char ref[256];
    vfslam_edge_t z, out;
    vfslam_gps_t gout;
    vfslam_solve_request_t rout;
    vfb_reason why;
    vt_rng s = {0x9e3779b97f4a7c15ull};
    int n_ref, trial, accepted = 0;
    (void)state;
    memset(&z, 0, sizeof z);
    n_ref = encode_edge(&z, ref);
    for (trial = 0; trial < 20000; ++trial) {
        uint32_t len = (uint32_t)(vt_next(&s) % 160), k;
        unsigned char *p = malloc(len ? len : 1); /* exact size: ASan sees any over-read */
        int rc;
        for (k = 0; k < len; ++k) p[k] = (unsigned char)vt_next(&s);
        if ((trial & 1) && len >= 8) memcpy(p, ref, 8);
        if ((trial % 4) == 1) { /* right fingerprint and length, random payload */
            free(p);
            len = (uint32_t)n_ref;
            p = malloc(len);
            for (k = 0; k < len; ++k) p[k] = (unsigned char)vt_next(&s);
            memcpy(p, ref, 8);
        }
        rc = vfb_decode_edge(p, len, &out, &why);
        if (rc == 0) {
            accepted++;
            assert_int_equal(len, (uint32_t)n_ref);
            assert_true(isfinite(out.dx) && out.sensor >= 0 && out.sensor <= 5);
        } else {
            assert_true(why.code >= VFSLAM_STATUS_T_DECODE_FAILED && why.code <= VFSLAM_STATUS_T_BAD_FIELD);
            assert_true(strlen(why.text) > 0);
        }
        (void)vfb_decode_gps(p, len, &gout, &why);
        (void)vfb_decode_solve(p, len, &rout, &why);
        free(p);
    }
    /* random payloads pass sometimes (finite doubles and a sensor byte in 0..5 happen) */
    assert_true(accepted > 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_valid_messages_decode),
        cmocka_unit_test(test_short_long_and_null),
        cmocka_unit_test(test_wrong_fingerprint),
        cmocka_unit_test(test_not_finite_fields_are_named),
        cmocka_unit_test(test_sensor_out_of_range),
        cmocka_unit_test(test_random_bytes),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
