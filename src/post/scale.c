/* §4: the map scale rho from the exact quartic J1 + J2 and its closed-form stationary points. */
#include <float.h>
#include <math.h>

#include "post/post.h"

#define VFS_PI 3.14159265358979323846

static int quadratic_roots(double a, double b, double c, double r[2])
{
    double disc, q;
    if (a == 0.0) {
        if (b == 0.0) return c == 0.0 ? -1 : 0;
        r[0] = -c / b;
        return 1;
    }
    disc = b * b - 4.0 * a * c;
    if (disc < 0.0) return 0;
    /* the cancellation-free form */
    q = -0.5 * (b + copysign(sqrt(disc), b));
    if (q == 0.0) { r[0] = r[1] = 0.0; return 2; }
    r[0] = q / a;
    r[1] = c / q;
    if (r[0] > r[1]) { double t = r[0]; r[0] = r[1]; r[1] = t; }
    return 2;
}

static double cubic_value(double c3, double c2, double c1, double c0, double x)
{
    return ((c3 * x + c2) * x + c1) * x + c0;
}

/* One Newton step on the cubic to polish a closed-form root, kept only where it lowers |f|: at a
 * repeated root f' vanishes too, and a step of rounding noise over rounding noise would throw the
 * root far off. */
static double newton_polish(double c3, double c2, double c1, double c0, double x)
{
    double f = cubic_value(c3, c2, c1, c0, x), df = (3.0 * c3 * x + 2.0 * c2) * x + c1, y;
    if (df == 0.0 || !isfinite(f / df)) return x;
    y = x - f / df;
    return fabs(cubic_value(c3, c2, c1, c0, y)) < fabs(f) ? y : x;
}

int vfs_real_cubic_roots(double c3, double c2, double c1, double c0, double roots[3])
{
    double a, b, c, p, q, disc, shift;
    int n, k;
    double scale = fmax(fmax(fabs(c3), fabs(c2)), fmax(fabs(c1), fabs(c0)));
    if (scale == 0.0) return -1;
    /* a leading coefficient negligible against the others: the cubic has degenerated */
    if (fabs(c3) <= 1e-14 * scale) return quadratic_roots(c2, c1, c0, roots);
    /* monic x^3 + a x^2 + b x + c, depressed by x = t - a/3 to t^3 + p t + q */
    a = c2 / c3; b = c1 / c3; c = c0 / c3;
    shift = a / 3.0;
    p = b - a * a / 3.0;
    q = 2.0 * a * a * a / 27.0 - a * b / 3.0 + c;
    disc = q * q / 4.0 + p * p * p / 27.0;
    /* A repeated root makes disc exactly 0, but its two terms carry rounding from the
     * coefficients: a disc within a few ulps of them is a repeated root, not a complex pair. */
    if (fabs(disc) <= 64.0 * DBL_EPSILON * (q * q / 4.0 + fabs(p * p * p) / 27.0)) disc = 0.0;
    if (disc > 0.0) {
        /* one real root (Cardano) */
        double s = sqrt(disc), u = cbrt(-q / 2.0 + s), v = cbrt(-q / 2.0 - s);
        roots[0] = u + v - shift;
        n = 1;
    } else if (fabs(p) <= 64.0 * DBL_EPSILON * fmax(fabs(b), a * a / 3.0)) {
        roots[0] = roots[1] = roots[2] = -shift; /* triple root */
        n = 3;
    } else {
        /* three real roots (trigonometric form); disc == 0 gives a repeated pair */
        double m = 2.0 * sqrt(-p / 3.0);
        double arg = 3.0 * q / (p * m);
        double phi;
        if (arg > 1.0) arg = 1.0;
        if (arg < -1.0) arg = -1.0;
        phi = acos(arg) / 3.0;
        for (k = 0; k < 3; ++k) roots[k] = m * cos(phi - 2.0 * VFS_PI * k / 3.0) - shift;
        n = 3;
    }
    for (k = 0; k < n; ++k) roots[k] = newton_polish(c3, c2, c1, c0, roots[k]);
    /* ascending order */
    for (k = 1; k < n; ++k) {
        double x = roots[k];
        int j = k - 1;
        while (j >= 0 && roots[j] > x) { roots[j + 1] = roots[j]; --j; }
        roots[j + 1] = x;
    }
    return n;
}

void vfs_quartic_add_term(vfs_quartic *J, double complex alpha, double complex beta, double c)
{
    /* |alpha rho + beta|^2 = A rho^2 + B rho + C */
    double A = creal(alpha) * creal(alpha) + cimag(alpha) * cimag(alpha);
    double B = 2.0 * (creal(alpha) * creal(beta) + cimag(alpha) * cimag(beta));
    double C = creal(beta) * creal(beta) + cimag(beta) * cimag(beta) - c;
    J->q[4] += A * A;
    J->q[3] += 2.0 * A * B;
    J->q[2] += B * B + 2.0 * A * C;
    J->q[1] += 2.0 * B * C;
    J->q[0] += C * C;
}

double vfs_quartic_value(const vfs_quartic *J, double rho)
{
    return (((J->q[4] * rho + J->q[3]) * rho + J->q[2]) * rho + J->q[1]) * rho + J->q[0];
}

int vfs_quartic_argmin(const vfs_quartic *J, double *rho)
{
    double roots[3], best = INFINITY, best_rho = 0.0;
    int n = vfs_real_cubic_roots(4.0 * J->q[4], 3.0 * J->q[3], 2.0 * J->q[2], J->q[1], roots), k;
    int found = 0;
    for (k = 0; k < n; ++k) {
        double x = roots[k];
        double d2 = 12.0 * J->q[4] * x * x + 6.0 * J->q[3] * x + 2.0 * J->q[2];
        double v = vfs_quartic_value(J, x);
        double tie = 1e-12 * fmax(fabs(v), fabs(best));
        if (!(d2 > 0.0) || !isfinite(v)) continue;
        /* strictly better, or equal within rounding and positive (the even case) */
        if (!found || v < best - tie || (fabs(v - best) <= tie && x > best_rho)) {
            best = v;
            best_rho = x;
            found = 1;
        }
    }
    if (!found || best_rho == 0.0) return VFSLAM_ERR_NUMERICAL;
    *rho = best_rho;
    return VFSLAM_OK;
}
