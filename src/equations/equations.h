/* An edge's equations and their weights (§2, §3, §8.1): derived once, when the edge is added
 * (ingest/graph.c) or the config's eps_thres changes (ingest/arena.c), and read by the solve. */
#ifndef VFSLAM_EQUATIONS_H
#define VFSLAM_EQUATIONS_H

#include "core/internal.h"

/* triangles.c: §2, an edge's two equations (E->kind, E->eq_cov, the triplets) */
int vfs_edge_equations(vfs_edge_rec *E, uint32_t edge_index, double eps_thres,
                       vfs_ctriplet *triplets);

/* weights.c: §3 and §8.1, the derived covariances of an edge; VFSLAM_OK or
 * VFSLAM_ERR_NOT_POSITIVE_DEFINITE (with the pivot in *bad_pivot) */
int vfs_edge_weights(vfs_edge_rec *E, double *bad_pivot);

/* weights.c: weight 1/sigma of equation v of an edge under `weighting` (§3, §8.1) */
double vfs_equation_weight(vfslam_weighting weighting, const vfs_edge_rec *E, int v);

#endif /* VFSLAM_EQUATIONS_H */
