/* The core's own formatter (src/core/format.c) against the C library's snprintf: every conversion
 * it supports, many values each, and its bounds.  %g is compared exactly where format.h promises
 * correct rounding (10^(N-23) <= |x| < 10^(N+22)), and to one unit in the last digit outside. */
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "test_support.h"
#include "core/format.h"

/* both formatters into 128-byte buffers; the texts and the returned lengths must agree */
#define SAME(...)                                                                              \
    do {                                                                                       \
        char want_[128], got_[128];                                                            \
        int n_ = snprintf(want_, sizeof want_, __VA_ARGS__);                                   \
        size_t k_ = vfs_format(got_, sizeof got_, __VA_ARGS__);                                \
        if (strcmp(want_, got_) != 0 || (size_t)n_ != k_)                                      \
            fail_msg("format \"%s\": snprintf \"%s\", vfs_format \"%s\" (%zu)", #__VA_ARGS__, \
                     want_, got_, k_);                                                         \
    } while (0)

/* vfs_format without the compiler's format check, for formats printf would not accept */
static size_t unchecked(char *dst, size_t cap, const char *fmt, ...)
{
    va_list ap;
    size_t n;
    va_start(ap, fmt);
    n = vfs_vformat(dst, cap, fmt, ap);
    va_end(ap);
    return n;
}

/* snprintf through vsnprintf: the truncation test truncates on purpose */
static int reference(char *dst, size_t cap, const char *fmt, ...)
{
    va_list ap;
    int n;
    va_start(ap, fmt);
    n = vsnprintf(dst, cap, fmt, ap);
    va_end(ap);
    return n;
}

static void integers_of_every_width(void **state)
{
    vt_rng r = {0x9e3779b97f4a7c15ull};
    int k;
    (void)state;
    SAME("%d %d %d %d", 0, -1, INT_MIN, INT_MAX);
    SAME("%i|%u|%u", -42, 0u, UINT_MAX);
    SAME("%ld %ld %lu", LONG_MIN, LONG_MAX, ULONG_MAX);
    SAME("%lld %lld %llu", LLONG_MIN, LLONG_MAX, ULLONG_MAX);
    SAME("%zu %zu", (size_t)0, SIZE_MAX);
    for (k = 0; k < 20000; k++) {
        uint64_t v = vt_next(&r) >> (vt_next(&r) % 64); /* every magnitude */
        SAME("%d", (int)(uint32_t)v);
        SAME("%u", (unsigned)v);
        SAME("%ld", (long)v);
        SAME("%lu", (unsigned long)v);
        SAME("%lld", (long long)v);
        SAME("%lld", -(long long)(v >> 1));
        SAME("%llu", (unsigned long long)v);
        SAME("%zu", (size_t)v);
    }
}

static void strings_and_percent(void **state)
{
    char got[64];
    (void)state;
    SAME("%s", "");
    SAME("[%s] and [%s]", "edge 3->4", "x ");
    SAME("100%% of %u", 7u);
    SAME("no conversion at all");
    unchecked(got, sizeof got, "%s", (const char *)NULL);
    assert_string_equal(got, "(null)");
}

/* the project's own messages, each with its argument types */
static void the_project_formats(void **state)
{
    (void)state;
    SAME("keyframe %lld already added", (long long)-9007199254740993ll);
    SAME("edge %lld->%lld: |dx|, |dy| and |dtheta| must be at most %g", 1ll, 2ll, 1e9);
    SAME("edge %lld->%lld: Cholesky pivot %g", 3ll, -4ll, -1.25e-17);
    SAME("GPS fix on %lld: latitude %g / longitude %g out of range", 5ll, 91.0, -180.0000001);
    SAME("config.weighting %d unknown", -7);
    SAME("config.eps_thres %g makes edge %u's equations non-finite", NAN, 4000000000u);
    SAME("%u of %u nodes cannot be reached from the gauge node %lld, e.g. node %lld", 3u, 10u, 0ll, 9ll);
    SAME("accepted: chi2 %.3g, %u of %u alternative paths disagree%s", 1234.5678, 2u, 12u, " (inconclusive)");
    SAME("chi2 %.3g against the solution exceeds %.3g", 16.27, 16.27);
    SAME("a solve needs %zu bytes, config.max_solve_bytes is %zu", (size_t)123456789, (size_t)1 << 20);
}

static unsigned g_inexact; /* outside the exact range: texts that differ from snprintf's */

/* one double, every precision the formatter supports (and the default), against snprintf:
 * exactly inside the promised range, to one unit in the last digit outside it */
static void check_double(double x)
{
    static const char *const fmts[] = {"%g", "%.0g", "%.1g", "%.2g", "%.3g", "%.4g", "%.5g",
                                       "%.6g", "%.7g", "%.8g", "%.9g", "%.10g", "%.11g",
                                       "%.12g", "%.13g", "%.14g", "%.15g"};
    static const int digits[] = {6, 1, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};
    size_t f;
    for (f = 0; f < sizeof fmts / sizeof fmts[0]; f++) {
        char want[64], got[64];
        double a = fabs(x), lo = pow(10.0, digits[f] - 23), hi = pow(10.0, digits[f] + 22);
        snprintf(want, sizeof want, fmts[f], x);
        vfs_format(got, sizeof got, fmts[f], x);
        if (!isfinite(x) || a == 0.0 || (a >= lo && a < hi)) {
            if (strcmp(want, got) != 0)
                fail_msg("%s of %.17g (%a): snprintf \"%s\", vfs_format \"%s\"", fmts[f], x, x, want, got);
        } else if (strcmp(want, got) != 0) {
            double w = strtod(want, NULL), g = strtod(got, NULL);
            g_inexact++;
            if (!(fabs(w - g) <= pow(10.0, 1 - digits[f]) * fabs(w) * 1.0000001) ||
                (strchr(want, 'e') == NULL) != (strchr(got, 'e') == NULL))
                fail_msg("%s of %.17g: snprintf \"%s\", vfs_format \"%s\": beyond one unit", fmts[f],
                         x, want, got);
        }
    }
}

static void doubles_special_values(void **state)
{
    static const double values[] = {
        0.0, 1.0, -1.0, 0.1, 0.5, 1.5, 2.5, 0.125, 0.375, 2.675, 1.005, 1e9, 16.27, 1e-5, 1e-4,
        9.99995e-5, 0.0001, 99999.95, 999999.5, 9.9999995, 123456.5, 1234567.0, 1e15, 1e16,
        1e21, 1e22, 1e23, 1e27, 9.999999e27, 1e-17, 1e-16, 1.5e-10, 3.14159265358979323846,
        DBL_EPSILON, 65535.0, 4294967295.0, 9007199254740993.0, 0.3, 1.0 / 3.0, 2.0 / 3.0};
    size_t k;
    char got[32];
    (void)state;
    for (k = 0; k < sizeof values / sizeof values[0]; k++) {
        check_double(values[k]);
        check_double(-values[k]);
        check_double(nextafter(values[k], 0.0));
        check_double(nextafter(values[k], INFINITY));
    }
    check_double(-0.0);
    check_double(INFINITY);
    check_double(-INFINITY);
    check_double(NAN);
    check_double(-NAN);
    /* outside the exact range: the smallest and largest numbers */
    check_double(DBL_MIN);
    check_double(DBL_MAX);
    check_double(4.9406564584124654e-324); /* the smallest subnormal */
    check_double(-DBL_MAX);
    vfs_format(got, sizeof got, "%g|%g", INFINITY, -NAN);
    assert_string_equal(got, "inf|-nan");
}

static void doubles_random(void **state)
{
    vt_rng r = {12345};
    int k;
    (void)state;
    /* every decimal magnitude of the exact range, and the ties and near-ties of short decimals */
    for (k = 0; k < 20000; k++) {
        int e = -17 + (int)(vt_next(&r) % 45);
        double x = (1.0 + 9.0 * vt_uniform(&r)) * pow(10.0, e);
        check_double(vt_next(&r) & 1 ? x : -x);
    }
    for (k = 0; k < 5000; k++) {
        /* n / 2^j and n / 10^j: many exact ties at some precision */
        double n = (double)(vt_next(&r) % 100000000u);
        check_double(ldexp(n, -(int)(vt_next(&r) % 30)));
        check_double(n / pow(10.0, (double)(vt_next(&r) % 12)));
    }
    /* random bit patterns: every exponent, subnormals included */
    g_inexact = 0;
    for (k = 0; k < 20000; k++) {
        uint64_t bits = vt_next(&r);
        double x;
        memcpy(&x, &bits, sizeof x);
        check_double(x);
    }
    print_message("outside the exact range, %u of 340000 texts differ from snprintf's (by one unit)\n",
                  g_inexact);
}

static void output_is_bounded(void **state)
{
    char buf[16];
    size_t cap, n;
    (void)state;
    memset(buf, 'x', sizeof buf);
    assert_int_equal(vfs_format(buf, 0, "%s", "abc"), 0);
    assert_int_equal(buf[0], 'x'); /* cap 0: nothing written */
    assert_int_equal(vfs_format(buf, 1, "%s", "abc"), 0);
    assert_string_equal(buf, "");
    for (cap = 1; cap <= sizeof buf; cap++) {
        char want[16];
        memset(buf, 'x', sizeof buf);
        reference(want, cap, "edge %lld->%lld: %g", 12345ll, -6ll, 1.5e-7);
        n = vfs_format(buf, cap, "edge %lld->%lld: %g", 12345ll, -6ll, 1.5e-7);
        assert_string_equal(buf, want);
        assert_int_equal(n, strlen(want));
        if (cap < sizeof buf) assert_int_equal(buf[cap], 'x'); /* nothing past the cap */
    }
}

static void unknown_conversions_are_copied(void **state)
{
    char got[32];
    (void)state;
    unchecked(got, sizeof got, "a %x b", 5u);
    assert_string_equal(got, "a %x b");
    unchecked(got, sizeof got, "%zd|%hd|%5d", (size_t)1, 2, 3);
    assert_string_equal(got, "%zd|%hd|%5d");
    unchecked(got, sizeof got, "tail %");
    assert_string_equal(got, "tail %");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(integers_of_every_width),
        cmocka_unit_test(strings_and_percent),
        cmocka_unit_test(the_project_formats),
        cmocka_unit_test(doubles_special_values),
        cmocka_unit_test(doubles_random),
        cmocka_unit_test(output_is_bounded),
        cmocka_unit_test(unknown_conversions_are_copied),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
