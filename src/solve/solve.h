/* The three methods, each writing one pose per node into `pose` (scratch) on success. */
#ifndef VFSLAM_SOLVE_H
#define VFSLAM_SOLVE_H

#include "core/internal.h"
#include "linalg/linalg.h"

/* Weight 1/sigma of equation v of an edge under the configured weighting (§3, §8.1). */
double vfs_equation_weight(const struct vfslam *slam, const vfs_edge_rec *E, int v);

/* Keep the largest factorisation's size in the stats. */
void vfs_note_lsq(vfslam_solve_stats *st, const vfs_lsq *L);

/* Map a factorisation failure to an error that names the node of the offending column. */
int vfs_lsq_error(struct vfslam *slam, int rc, const vfs_lsq *L, int unknowns_per_node,
                  const char *stage);

/* Analyse, factorise and solve sys (rhs column 0) once, with `use_cholesky` or QR. */
int vfs_lsq_solve_once(struct vfslam *slam, vfs_rsys *sys, int use_cholesky, double *x,
                       vfslam_solve_stats *st, int unknowns_per_node, const char *stage);

/* §1-4, §7: the paper's joint solve. */
int vfs_solve_seed(struct vfslam *slam, vfslam_pose *pose, vfslam_solve_stats *st);

/* §8.2: axes, then metric positions. */
int vfs_solve_decoupled(struct vfslam *slam, vfslam_pose *pose, vfslam_solve_stats *st);

/* §8.3: SE(2) Gauss-Newton with a Levenberg safeguard, from `pose` (updated in place); stops
 * early once vfs_now_ms() passes `deadline_ms` (0: no deadline). */
int vfs_polish(struct vfslam *slam, vfslam_pose *pose, vfslam_solve_stats *st, double deadline_ms);

/* the polish's objective: chi2, plus sum |p - g|^2 / sigma^2 over GPS fixes when !gauge */
double vfs_polish_objective(const struct vfslam *slam, const vfslam_pose *pose, int gauge);

double vfs_now_ms(void);

/* First of node k's three unknowns (x, y, theta) in a pose system; -1 for the gauge node, which
 * has none when `gauge` (node 0 fixed at the origin). */
static inline int vfs_pose_column(uint32_t k, int gauge)
{
    return gauge ? 3 * ((int)k - 1) : 3 * (int)k;
}

#endif /* VFSLAM_SOLVE_H */
