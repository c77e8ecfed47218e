/* Beyond §6: the innovation test and the robust (GNC, truncated least squares) polish (robust.c). */
#ifndef VFSLAM_SOLVE_ROBUST_H
#define VFSLAM_SOLVE_ROBUST_H

#include "core/internal.h"

struct vfs_normal; /* solve/normal_equations.h */

/* Each edge's innovation dchi2 at `pose` into dchi2[k] (robust.c: nu'(R + Sigma)^-1 nu for an
 * edge active[k] == 0, the leave-one-out r'(R - Sigma)^-1 r for a used one), from the covariance
 * of the solution on the active edges (an unused edge whose lower bound already exceeds `threshold`
 * gets that bound: its exact value is not needed to reject it).  want (NULL: every edge): the
 * edges to test, the others NAN; a handful are computed by solves against the factor instead of
 * the selected inverse (a streaming update's new edges).  factored (NULL, or C NULL: none): the
 * polish's normal equations on the same active edges, factorised (vfs_budget.keep_factor); taken
 * over and freed.  `gauge`: node 0 fixed (else the GPS factors hold the
 * frame).  Heap: one factor and its selected inverse (admitted first).  Errors: SCRATCH,
 * OUT_OF_MEMORY, SOLVE_MEMORY_LIMIT, RANK_DEFICIENT, NUMERICAL (message set). */
/* (dchi2 is -1 for a used edge with no redundancy left: a bridge, which no test can judge) */
/* at most this many edges to test: by solves against the factor, not the selected inverse */
#define VFS_INNOVATION_BY_SOLVES 8
int vfs_innovation_chi2(const vfs_stage *S, const vfslam_pose *pose, const uint8_t *active,
                        const uint8_t *want, int gauge, double threshold,
                        struct vfs_normal *factored, float *dchi2);

/* GNC with the truncated least-squares cost over the edges with candidate[k] (the others known
 * inliers; doubted[k]: the candidates §6's cycle test rejected), from `pose` and from the odometry, the end of lower TLS cost into `pose`;
 * inlier[k] = the candidate's verdict there (1 for the others).  Iterations are added to
 * st->iterations.  Errors as vfs_innovation_chi2. */
int vfs_robust_polish(const vfs_stage *S, vfslam_pose *pose, const uint8_t *candidate,
                      const uint8_t *doubted, uint8_t *inlier, int gauge, vfslam_solve_stats *st);

/* The truncated least-squares cost at `pose`: sum of e'Omega e over the known inliers and of
 * min(e'Omega e, c2) over the candidates, every edge of G (used or not).  The candidates are
 * candidate[k] != 0, or with candidate NULL vfs_outlier_candidate(&checks[k]). */
double vfs_tls_cost(const vfs_graph *G, const vfslam_pose *pose, const uint8_t *candidate,
                    const vfs_check *checks, double c2);

/* The global model test (beyond §6): chi2 of `used_edges` edges (and with_gps: the GPS factors,
 * the frame then free) within the chi2(dof) 0.999 quantile, dof = 3 used (+ 2 fixes) - 3 (nodes,
 * less one without GPS).  A clean map passes (chi2/dof 0.02-0.8 on the public sets); one that
 * fails holds outliers the cycle test kept, or covariances far too optimistic. */
int vfs_model_test_passes(const vfs_graph *G, double chi2, uint32_t used_edges, int with_gps);

/* vfslam_solve_bytes: the heap the innovation test holds at its peak (the used edges' factor and
 * its selected inverse) and, with `robust`, the robust polish's (every edge in the pattern, the
 * most it can hold), into *bytes when larger */
int vfs_robust_bytes(const vfs_stage *S, int georeferenced, int robust, size_t *bytes);

/* the chi2(dof) 0.999 quantile (Wilson-Hilferty; dof >= 1): the global model test's bound */
double vfs_chi2_quantile_999(double dof);

#endif /* VFSLAM_SOLVE_ROBUST_H */
