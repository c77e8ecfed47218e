/* An edge's equations and their weights (§2, §3, §8.1): the weights derived once, when the edge is
 * added (ingest/graph.c) or the config's eps_thres changes (ingest/arena.c), and read by the
 * solve; the equations' coefficients derived again by the seed, which alone uses them. */
#ifndef VFSLAM_EQUATIONS_H
#define VFSLAM_EQUATIONS_H

#include "core/internal.h"

/* triangles.c: §2, an edge's two equations: E->kind and E->eq_s2, and the triplets unless NULL;
 * VFSLAM_ERR_NUMERICAL when one of them is not finite (the edge is refused; E is then unchanged) */
int vfs_edge_equations(vfs_edge_rec *E, uint32_t edge_index, double eps_thres,
                       vfs_ctriplet *triplets);
/* triangles.c: the same equations' VFS_TRIPLETS_PER_EDGE triplets only, rebuilt from an accepted
 * edge's measurement (the arena keeps no triplets: the seed derives them when it builds its
 * system, DESIGN.md "Arena layout"); the same arithmetic, so the same bits as at ingestion */
void vfs_edge_triplets(const vfs_edge_rec *E, uint32_t edge_index, double eps_thres,
                       vfs_ctriplet *triplets);

/* triangles.c: §8.1, each equation's full 2x2 residual covariance in i's frame (xx, xy, yy), of
 * which the record keeps the half-trace (eq_s2) */
int vfs_edge_residual_covariances(const vfs_edge_rec *E, double eps_thres, double eq_cov[VFS_EQ_PER_EDGE][3]);

/* weights.c: §3, an edge's U (U'U = Omega) and sigma2, from its information and cos/sin;
 * VFSLAM_OK or VFSLAM_ERR_NOT_POSITIVE_DEFINITE (with the pivot in *bad_pivot) */
int vfs_edge_weights(vfs_edge_rec *E, double *bad_pivot);

/* weights.c: the covariance Sigma of (dx, dy, dtheta) in i's frame (I11 I12 I13 I22 I23 I33
 * order), derived from U and cos/sin, the same bits every time (the record does not keep it) */
void vfs_edge_cov(const vfs_edge_rec *E, double S[6]);

/* Sigma_thth alone, vfs_edge_cov's S[5] (the rotation leaves it), bit for bit */
static inline double vfs_edge_heading_variance(const vfs_edge_rec *E)
{
    double f = 1.0 / E->sqrt_info[5];
    return f * f;
}

/* weights.c: weight 1/sigma of equation v of an edge under `weighting` (§3, §8.1) */
double vfs_equation_weight(vfslam_weighting weighting, const vfs_edge_rec *E, int v);

#endif /* VFSLAM_EQUATIONS_H */
