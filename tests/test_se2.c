/* SE(2) algebra and the g2o error's Jacobians (src/core/se2.c). */
#include <math.h>

#include "test_support.h"
#include "core/se2.h"

static vfslam_pose P(double x, double y, double t)
{
    vfslam_pose p;
    p.x = x; p.y = y; p.theta = t;
    return p;
}

static void wrap_angle_lands_in_half_open_interval(void **state)
{
    (void)state;
    assert_true(fabs(vfs_wrap_angle(3 * VT_PI) - (-VT_PI)) < 1e-12);
    assert_true(fabs(vfs_wrap_angle(-3 * VT_PI) - (-VT_PI)) < 1e-12);
    assert_true(fabs(vfs_wrap_angle(0.5) - 0.5) < 1e-15);
    assert_true(fabs(vfs_wrap_angle(2 * VT_PI + 0.25) - 0.25) < 1e-12);
}

static void between_inverts_compose(void **state)
{
    vfslam_pose a = P(1.5, -2.0, 0.7), b = P(-0.3, 4.0, -2.9);
    vfslam_pose c = vfs_se2_compose(a, vfs_se2_between(a, b)), id = vfs_se2_compose(a, vfs_se2_inverse(a));
    (void)state;
    assert_true(fabs(c.x - b.x) < 1e-12 && fabs(c.y - b.y) < 1e-12);
    assert_true(fabs(vfs_wrap_angle(c.theta - b.theta)) < 1e-12);
    assert_true(fabs(id.x) < 1e-12 && fabs(id.y) < 1e-12 && fabs(id.theta) < 1e-12);
}

static void edge_error_is_zero_at_the_measurement(void **state)
{
    vfslam_pose a = P(2, 1, 0.3), b = P(-1, 5, 2.0), z = vfs_se2_between(a, b);
    double e[3];
    (void)state;
    vfs_se2_edge_error(a, b, z, e);
    assert_true(fabs(e[0]) < 1e-12 && fabs(e[1]) < 1e-12 && fabs(e[2]) < 1e-12);
}

/* analytic Jacobians against central differences at random poses */
static void jacobians_match_finite_differences(void **state)
{
    int trial, c, r;
    (void)state;
    for (trial = 0; trial < 50; ++trial) {
        double s = trial * 0.37;
        vfslam_pose a = P(sin(s) * 3, cos(2 * s), s - 2), b = P(cos(s), sin(3 * s) * 2, 1.3 * s);
        vfslam_pose z = P(0.4, -0.2, 0.1 * trial - 2.0);
        double e[3], Ji[9], Jj[9], h = 1e-6;
        vfs_se2_edge_jacobians(a, b, z, e, Ji, Jj);
        for (c = 0; c < 3; ++c) {
            double ep[3], em[3];
            vfslam_pose ap = a, am = a, bp = b, bm = b;
            double *pa = c == 0 ? &ap.x : c == 1 ? &ap.y : &ap.theta;
            double *ma = c == 0 ? &am.x : c == 1 ? &am.y : &am.theta;
            double *pb = c == 0 ? &bp.x : c == 1 ? &bp.y : &bp.theta;
            double *mb = c == 0 ? &bm.x : c == 1 ? &bm.y : &bm.theta;
            *pa += h; *ma -= h; *pb += h; *mb -= h;
            vfs_se2_edge_error(ap, b, z, ep);
            vfs_se2_edge_error(am, b, z, em);
            for (r = 0; r < 3; ++r)
                assert_true(fabs(vfs_wrap_angle(ep[r] - em[r]) / (2 * h) - Ji[3 * r + c]) < 1e-6);
            vfs_se2_edge_error(a, bp, z, ep);
            vfs_se2_edge_error(a, bm, z, em);
            for (r = 0; r < 3; ++r)
                assert_true(fabs(vfs_wrap_angle(ep[r] - em[r]) / (2 * h) - Jj[3 * r + c]) < 1e-6);
        }
    }
}

static void quadratic_form_uses_the_g2o_upper_triangle(void **state)
{
    double I[6] = {2, 0.5, 0.25, 3, -0.5, 4}, e[3] = {1, -2, 0.5};
    /* e' Omega e expanded by hand */
    double want = 2 * 1 + 3 * 4 + 4 * 0.25 + 2 * (0.5 * 1 * -2 + 0.25 * 1 * 0.5 + -0.5 * -2 * 0.5);
    (void)state;
    assert_true(fabs(vfs_quadratic_form3(I, e) - want) < 1e-12);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(wrap_angle_lands_in_half_open_interval),
        cmocka_unit_test(between_inverts_compose),
        cmocka_unit_test(edge_error_is_zero_at_the_measurement),
        cmocka_unit_test(jacobians_match_finite_differences),
        cmocka_unit_test(quadratic_form_uses_the_g2o_upper_triangle),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
