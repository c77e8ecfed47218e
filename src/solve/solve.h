/* The three methods, each writing one pose per node into `pose` (scratch) on success; called by
 * the dispatcher (solve.c) and by nothing else. */
#ifndef VFSLAM_SOLVE_H
#define VFSLAM_SOLVE_H

#include "core/internal.h"

/* §1-4, §7: the paper's joint solve. */
int vfs_solve_seed(const vfs_stage *S, vfslam_pose *pose, vfslam_solve_stats *st);
/* vfslam_solve_bytes: the seed's QR predicted from its analysis alone (into *bytes, the larger) */
int vfs_seed_bytes(const vfs_stage *S, size_t *bytes);

/* §8.2: axes, then metric positions. */
int vfs_solve_decoupled(const vfs_stage *S, vfslam_pose *pose, vfslam_solve_stats *st);
/* vfslam_solve_bytes: the decoupled stage's factorisations predicted from their analyses alone
 * (into *bytes, the larger), in the gauge frame and, when `georeferenced`, in east/north too */
int vfs_decoupled_bytes(const vfs_stage *S, int georeferenced, size_t *bytes);

/* A streaming solve's time budget (DESIGN.md "Time budget"): the deadline, what one Gauss-Newton
 * iteration is expected to cost (the largest of the last ones, kept by the handle between
 * solves), and whether the polish stopped for it. */
typedef struct vfs_budget {
    double deadline_ms;   /* on config.clock_ms's clock; 0: no deadline */
    double iteration_ms;  /* expected cost of one iteration; updated by the polish */
    int cut;              /* 1: an iteration that would not have finished in time was not begun */
    /* §6 under REJECT: after this many iterations (0: never) the polish stops if its map fails
     * the global model test (chi2 above the chi2(dof) 0.999 quantile), setting probe_failed: the
     * robust polish will replace that map, so polishing it further is wasted */
    int probe_iterations;
    int probe_failed;
    /* when set, a Cholesky polish that ends on an undamped factorisation hands its normal
     * equations here instead of freeing them (their arrays stay in the scratch above the
     * polish's mark): the innovation test's covariance at no extra factorisation */
    struct vfs_normal *keep_factor;
    /* the polish objective at the pose (in: at the start pose, NAN when the caller does not know
     * it; out: at the pose returned), so that no whole-graph pass repeats what one before it
     * computed (a streaming solve's cost is mostly such passes) */
    double objective;
    /* when set, the Cholesky polish orders its nodes by the handle's kept ordering (streaming,
     * vfs_normal_analyze_kept) instead of running AMD afresh */
    vfs_order *order;
} vfs_budget;

/* §8.3: SE(2) Gauss-Newton with a Levenberg safeguard, from `pose` (updated in place).  With a
 * budget (NULL: none) it begins an iteration only when its expected cost still fits before the
 * deadline, so `pose` is always the last accepted iterate (or the start) when it stops. */
int vfs_polish(const vfs_stage *S, vfslam_pose *pose, vfslam_solve_stats *st, vfs_budget *budget);
/* vfslam_solve_bytes: the polish's factorisations predicted from their analyses alone */
int vfs_polish_bytes(const vfs_stage *S, int georeferenced, size_t *bytes);

#endif /* VFSLAM_SOLVE_H */
