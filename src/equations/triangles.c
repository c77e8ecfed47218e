/*
 * §2: a relative pose T_ij becomes two similar-triangle equations on virtual nodes,
 *   E1 (i_x, i_y, j_x):  p_iy - p_jx = w1 (p_ix - p_jx),  w1 = (i - j_x^i) / (1 - j_x^i)
 *   E2 (i_x, i_y, j_y):  p_iy - p_jy = w2 (p_ix - p_jy),  w2 = (i - j_y^i) / (1 - j_y^i)
 * with j_x^i = R_ij + t_ij and j_y^i = R_ij i + t_ij in i's frame.  w is the complex ratio, never
 * an arccos (§1 correction).  "Below eps" is |.| <= max(eps_thres, 1e-12), so an exact or
 * denormal coincidence is degenerate even with eps_thres = 0 (its w would overflow).  Virtual node v of node k is unknown 2k + v (v = 0: x axis, 1: y).
 */
#include <complex.h>
#include <math.h>

#include "equations/equations.h"

#define VFS_EPS_FLOOR 1e-12

/* §8.1: residual covariance of one equation in i's frame, G [I2 d] Sigma [I2 d]' G', where
 * d = dj_v/dtheta and G is the real 2x2 form of the complex factor g multiplying dj_v. */
static void residual_covariance(const double S[6], double complex d, double complex g, double out[3])
{
    /* M = [I2 d] Sigma [I2 d]' with Sigma over (tx, ty, theta) */
    double dr = creal(d), di = cimag(d);
    double m00 = S[0] + 2.0 * dr * S[2] + dr * dr * S[5];
    double m01 = S[1] + dr * S[4] + di * S[2] + dr * di * S[5];
    double m11 = S[3] + 2.0 * di * S[4] + di * di * S[5];
    double gr = creal(g), gi = cimag(g);
    /* G M G' with G = [[gr -gi] [gi gr]] */
    double a00 = gr * m00 - gi * m01, a01 = gr * m01 - gi * m11;
    double a10 = gi * m00 + gr * m01, a11 = gi * m01 + gr * m11;
    out[0] = a00 * gr - a01 * gi;
    out[1] = a00 * gi + a01 * gr;
    out[2] = a10 * gi + a11 * gr;
}

static void put(vfs_ctriplet *t, uint32_t row, uint32_t col, double complex v)
{
    t->row = row;
    t->col = col;
    t->re = creal(v);
    t->im = cimag(v);
}

/* the triplets of edge E's two equations and, unless NULL, what they tell of the edge: each
 * triangle's kind and §8.1 residual covariance; VFSLAM_ERR_NUMERICAL when one is not finite */
static int derive(const vfs_edge_rec *E, uint32_t edge_index, double eps_thres, vfs_ctriplet *triplets,
                  uint8_t kind[VFS_EQ_PER_EDGE], double eq_cov[VFS_EQ_PER_EDGE][3])
{
    const double complex I_ = I;
    double complex R = cexp(I_ * E->dtheta), t = E->dx + I_ * E->dy;
    uint32_t ix = 2 * E->from, iy = 2 * E->from + 1;
    /* below 1e-12 of an axis length w would exceed 1e12: useless, and infinite for denormals */
    double eps = eps_thres > VFS_EPS_FLOOR ? eps_thres : VFS_EPS_FLOOR, Sigma[6];
    int v, k;
    if (eq_cov) vfs_edge_cov(E, Sigma);
    for (v = 0; v < VFS_EQ_PER_EDGE; ++v) {
        /* j_v in i's frame, and its derivative in theta */
        double complex axis = v == 0 ? 1.0 : I_;
        double complex jv = R * axis + t, djv = I_ * R * axis;
        uint32_t jcol = 2 * E->to + (uint32_t)v, row = 2 * edge_index + (uint32_t)v;
        vfs_ctriplet *T = &triplets[v * VFS_TRIPLETS_PER_EQ];
        double complex g;
        uint8_t kv;
        if (cabs(1.0 - jv) <= eps) {
            /* procedures 2-3: j_v coincides with i_x */
            kv = VFS_TRIANGLE_JV_AT_IX;
            put(&T[0], row, ix, 1.0);
            put(&T[1], row, jcol, -1.0);
            put(&T[2], row, VFS_NO_INDEX, 0.0);
            g = -1.0;
        } else if (cabs(I_ - jv) <= eps) {
            kv = VFS_TRIANGLE_JV_AT_IY;
            put(&T[0], row, iy, 1.0);
            put(&T[1], row, jcol, -1.0);
            put(&T[2], row, VFS_NO_INDEX, 0.0);
            g = -1.0;
        } else {
            double complex w = (I_ - jv) / (1.0 - jv);
            kv = VFS_TRIANGLE_REGULAR;
            /* p_iy - w p_ix + (w - 1) p_jv = 0 */
            put(&T[0], row, iy, 1.0);
            put(&T[1], row, ix, -w);
            put(&T[2], row, jcol, w - 1.0);
            /* §8.1: dr = (i_x - i_y) / (i_x - j_v) dj_v */
            g = (1.0 - I_) / (1.0 - jv);
        }
        if (kind) kind[v] = kv;
        for (k = 0; k < VFS_TRIPLETS_PER_EQ; ++k)
            if (!isfinite(T[k].re) || !isfinite(T[k].im)) return VFSLAM_ERR_NUMERICAL;
        if (eq_cov) {
            residual_covariance(Sigma, djv, g, eq_cov[v]);
            if (!isfinite(eq_cov[v][0]) || !isfinite(eq_cov[v][2])) return VFSLAM_ERR_NUMERICAL;
        }
    }
    return VFSLAM_OK;
}

int vfs_edge_equations(vfs_edge_rec *E, uint32_t edge_index, double eps_thres, vfs_ctriplet *triplets)
{
    vfs_ctriplet own[VFS_TRIPLETS_PER_EDGE];
    double eq_cov[VFS_EQ_PER_EDGE][3];
    uint8_t kind[VFS_EQ_PER_EDGE];
    int rc = derive(E, edge_index, eps_thres, triplets ? triplets : own, kind, eq_cov), v;
    if (rc != VFSLAM_OK) return rc;
    for (v = 0; v < VFS_EQ_PER_EDGE; ++v) {
        E->kind[v] = kind[v];
        E->eq_s2[v] = 0.5 * (eq_cov[v][0] + eq_cov[v][2]);
    }
    return VFSLAM_OK;
}

int vfs_edge_residual_covariances(const vfs_edge_rec *E, double eps_thres, double eq_cov[VFS_EQ_PER_EDGE][3])
{
    vfs_ctriplet T[VFS_TRIPLETS_PER_EDGE];
    return derive(E, 0, eps_thres, T, NULL, eq_cov);
}

void vfs_edge_triplets(const vfs_edge_rec *E, uint32_t edge_index, double eps_thres, vfs_ctriplet *triplets)
{
    (void)derive(E, edge_index, eps_thres, triplets, NULL, NULL);
}
