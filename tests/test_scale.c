/* §4: closed-form cubic roots and the quartic's minimiser (src/post/scale.c). */
#include <complex.h>
#include <math.h>

#include "test_support.h"
#include "post/post.h"

static void check_roots(double c3, double c2, double c1, double c0, int want_n, const double *want)
{
    double r[3];
    int n = vfs_real_cubic_roots(c3, c2, c1, c0, r), k;
    assert_int_equal(n, want_n);
    for (k = 0; k < n; ++k) assert_true(fabs(r[k] - want[k]) < 1e-7 * fmax(1.0, fabs(want[k])));
}

static void cubic_three_distinct_real_roots(void **state)
{
    const double want[3] = {-2, 1, 3}; /* (x+2)(x-1)(x-3) = x^3 - 2x^2 - 5x + 6 */
    (void)state;
    check_roots(1, -2, -5, 6, 3, want);
    check_roots(-4, 8, 20, -24, 3, want); /* scaled by -4 */
}

static void cubic_one_real_root(void **state)
{
    const double want[1] = {2}; /* (x-2)(x^2+1) = x^3 - 2x^2 + x - 2 */
    (void)state;
    check_roots(1, -2, 1, -2, 1, want);
}

/* A repeated root is written as often as its multiplicity, also when the coefficients are rounded
 * (vfs_real_cubic_roots's promise in post/post.h). */
static void cubic_double_and_triple_roots(void **state)
{
    const double dbl[3] = {-1, 2, 2};  /* (x+1)(x-2)^2 = x^3 - 3x^2 + 0x + 4 */
    const double tri[3] = {1.5, 1.5, 1.5}; /* (x-1.5)^3 */
    static const double pairs[][2] = {{0.1, 0.7}, {0.3, -2.9}, {-1.0 / 3.0, 5.0 / 7.0},
                                      {1e3 / 7.0, -0.01}, {2.0 / 3.0, 2.0 / 3.0 + 1.0}};
    size_t k;
    (void)state;
    check_roots(1, -3, 0, 4, 3, dbl);
    check_roots(1, -4.5, 6.75, -3.375, 3, tri);
    check_roots(-2, 9, -13.5, 6.75, 3, tri); /* scaled by -2 */
    for (k = 0; k < sizeof pairs / sizeof pairs[0]; ++k) {
        /* (x - d)^2 (x - s), each coefficient rounded: the double root d stays double */
        double d = pairs[k][0], s = pairs[k][1], r[3], want[3];
        int n = vfs_real_cubic_roots(1.0, -(2.0 * d + s), d * d + 2.0 * d * s, -d * d * s, r);
        want[0] = s < d ? s : d; /* ascending: s, d, d or d, d, s */
        want[1] = d;
        want[2] = s < d ? d : s;
        assert_int_equal(n, 3);
        /* a double root is only determined to about sqrt(eps) of its size */
        assert_true(fabs(r[0] - want[0]) < 1e-6 * fmax(1.0, fabs(want[0])));
        assert_true(fabs(r[1] - want[1]) < 1e-6 * fmax(1.0, fabs(want[1])));
        assert_true(fabs(r[2] - want[2]) < 1e-6 * fmax(1.0, fabs(want[2])));
    }
}

static void cubic_degenerates_to_lower_degree(void **state)
{
    const double quad[2] = {-1, 3}, lin[1] = {0.5};
    double r[3];
    (void)state;
    check_roots(0, 1, -2, -3, 2, quad);
    check_roots(0, 0, 2, -1, 1, lin);
    assert_int_equal(vfs_real_cubic_roots(0, 1, 0, 1, r), 0); /* x^2 + 1 */
    assert_int_equal(vfs_real_cubic_roots(0, 0, 0, 0, r), -1);
}

static void quartic_terms_expand_exactly(void **state)
{
    vfs_quartic J = {{0, 0, 0, 0, 0}};
    double complex a1 = 0.3 - 1.2 * I, b1 = 0.5 + 0.1 * I, a2 = -2.0 + 0.4 * I, b2 = -0.7 * I;
    double rho;
    (void)state;
    vfs_quartic_add_term(&J, a1, b1, 1.0);
    vfs_quartic_add_term(&J, a2, b2, 2.5);
    for (rho = -3; rho <= 3; rho += 0.25) {
        double z1 = cabs(a1 * rho + b1), z2 = cabs(a2 * rho + b2);
        double want = pow(z1 * z1 - 1.0, 2) + pow(z2 * z2 - 2.5, 2);
        assert_true(fabs(vfs_quartic_value(&J, rho) - want) < 1e-10 * fmax(1.0, want));
    }
}

static void quartic_even_case_picks_the_positive_minimum(void **state)
{
    /* (|2 rho|^2 - 16)^2 has minima at rho = +-2: the gauge wants +2 */
    vfs_quartic J = {{0, 0, 0, 0, 0}};
    double rho = 0;
    (void)state;
    vfs_quartic_add_term(&J, 2.0, 0.0, 16.0);
    assert_int_equal(vfs_quartic_argmin(&J, &rho), VFSLAM_OK);
    assert_true(fabs(rho - 2.0) < 1e-9);
}

static void quartic_with_constants_picks_the_global_minimum(void **state)
{
    /* (|rho - 3|^2 - 0)^2 + (|rho + 1|^2 - 0)^2 ... minimum of (rho-3)^4 + (rho+1)^4 at rho = 1 */
    vfs_quartic J = {{0, 0, 0, 0, 0}};
    double rho = 0;
    (void)state;
    vfs_quartic_add_term(&J, 1.0, -3.0, 0.0);
    vfs_quartic_add_term(&J, 1.0, 1.0, 0.0);
    assert_int_equal(vfs_quartic_argmin(&J, &rho), VFSLAM_OK);
    assert_true(fabs(rho - 1.0) < 1e-6);
    /* a lopsided double well: the deeper well wins, not the first root */
    {
        vfs_quartic K = {{0, 0, 0, 0, 0}};
        vfs_quartic_add_term(&K, 1.0, 0.0, 4.0);   /* (rho^2 - 4)^2: wells at +-2 */
        vfs_quartic_add_term(&K, 0.1, 0.15, 0.0);  /* tilts toward rho = -1.5 */
        assert_int_equal(vfs_quartic_argmin(&K, &rho), VFSLAM_OK);
        assert_true(rho < 0.0);
        assert_true(vfs_quartic_value(&K, rho) < vfs_quartic_value(&K, 2.0));
    }
}

static void quartic_without_a_minimum_is_an_error(void **state)
{
    vfs_quartic J = {{0, 0, 0, 0, 0}};
    double rho = 0;
    (void)state;
    assert_int_equal(vfs_quartic_argmin(&J, &rho), VFSLAM_ERR_NUMERICAL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(cubic_three_distinct_real_roots),
        cmocka_unit_test(cubic_one_real_root),
        cmocka_unit_test(cubic_double_and_triple_roots),
        cmocka_unit_test(cubic_degenerates_to_lower_degree),
        cmocka_unit_test(quartic_terms_expand_exactly),
        cmocka_unit_test(quartic_even_case_picks_the_positive_minimum),
        cmocka_unit_test(quartic_with_constants_picks_the_global_minimum),
        cmocka_unit_test(quartic_without_a_minimum_is_an_error),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
