/*
 * §3 weights: what an edge's information matrix becomes before any equation is weighted.
 * The propagation of the covariance into each complex equation (§8.1) sits with the equations
 * themselves in triangles.c, since it needs the triangle's geometry.
 */
#include <math.h>

#include "equations/equations.h"

/* Relative pivot floor: below it the information is numerically singular (DESIGN.md). */
#define VFS_PD_RELATIVE_PIVOT 1e-12

/*
 * g2o's information is on e = t2v(Z^-1 X_i^-1 X_j): the translation noise lives in the frame of
 * the measurement's end, rotated by dtheta from i's frame.  The equations (§2, §8.1, §8.2) need
 * the covariance of (dx, dy, dtheta) in i's frame: Sigma_i = B Sigma B' with B = diag(R(dtheta), 1).
 */
static void rotate_into_from_frame(double S[6], double c, double s)
{
    double xx = S[0], xy = S[1], xt = S[2], yy = S[3], yt = S[4];
    S[0] = c * c * xx - 2.0 * c * s * xy + s * s * yy;
    S[1] = c * s * (xx - yy) + (c * c - s * s) * xy;
    S[3] = s * s * xx + 2.0 * c * s * xy + c * c * yy;
    S[2] = c * xt - s * yt;
    S[4] = s * xt + c * yt;
}

/* Sigma = U^-1 U^-T in the measurement's end frame */
static void inverse_of_square(const double U[6], double S[6])
{
    double a, b, c, d, e, f; /* U^-1 = [[a b c] [0 d e] [0 0 f]] */
    a = 1.0 / U[0];
    d = 1.0 / U[3];
    f = 1.0 / U[5];
    b = -U[1] * a * d;
    e = -U[4] * d * f;
    c = -(U[2] * a + U[4] * b) * f;
    S[0] = a * a + b * b + c * c;
    S[1] = b * d + c * e;
    S[2] = c * f;
    S[3] = d * d + e * e;
    S[4] = e * f;
    S[5] = f * f;
}

/* The one computation of Sigma in i's frame, from the edge's U and cos/sin: at ingestion (where
 * vfs_edge_weights checks it) and whenever a stage needs it again, so always the same bits. */
void vfs_edge_cov(const vfs_edge_rec *E, double S[6])
{
    inverse_of_square(E->sqrt_info, S);
    rotate_into_from_frame(S, E->cos_dtheta, E->sin_dtheta);
}

/* [U, sigma2] of Omega = U'U (Sigma = Omega^-1 must be finite), or NOT_POSITIVE_DEFINITE;
 * E->cos_dtheta and sin_dtheta set before */
int vfs_edge_weights(vfs_edge_rec *E, double *bad_pivot)
{
    const double *I = E->info;
    double *U = E->sqrt_info, S[6];
    double dmax = fmax(fabs(I[0]), fmax(fabs(I[3]), fabs(I[5])));
    double floor_ = VFS_PD_RELATIVE_PIVOT * dmax, p;
    int k;

    /* Cholesky, one pivot at a time, each checked before its square root */
    p = I[0];
    if (!(p > floor_) || !isfinite(p)) goto not_pd;
    U[0] = sqrt(p);
    U[1] = I[1] / U[0];
    U[2] = I[2] / U[0];
    p = I[3] - U[1] * U[1];
    if (!(p > floor_) || !isfinite(p)) goto not_pd;
    U[3] = sqrt(p);
    U[4] = (I[4] - U[1] * U[2]) / U[3];
    p = I[5] - U[2] * U[2] - U[4] * U[4];
    if (!(p > floor_) || !isfinite(p)) goto not_pd;
    U[5] = sqrt(p);

    inverse_of_square(U, S);
    for (k = 0; k < 6; ++k)
        if (!isfinite(S[k]) || !isfinite(U[k])) { p = S[k]; goto not_pd; }
    rotate_into_from_frame(S, E->cos_dtheta, E->sin_dtheta);
    /* §3: one variance for the whole transform; each real component of an equation's residual
     * carries half of tr(Sigma_tt) + Sigma_thth for a unit virtual axis (DESIGN.md) */
    E->sigma2_scalar = 0.5 * (S[0] + S[3] + S[5]);
    if (!(E->sigma2_scalar > 0.0) || !isfinite(E->sigma2_scalar)) { p = E->sigma2_scalar; goto not_pd; }
    return VFSLAM_OK;

not_pd:
    *bad_pivot = p;
    return VFSLAM_ERR_NOT_POSITIVE_DEFINITE;
}

double vfs_equation_weight(vfslam_weighting weighting, const vfs_edge_rec *E, int v)
{
    if (weighting == VFSLAM_WEIGHTS_COVARIANCE) {
        /* §8.1: the rotation-invariant part of the residual covariance; the equation's frame
         * rotation is unknown before the solve, so its anisotropy cannot be used here */
        double s2 = E->eq_s2[v];
        if (s2 > 0.0 && isfinite(s2)) return 1.0 / sqrt(s2);
    }
    return 1.0 / sqrt(E->sigma2_scalar);
}
