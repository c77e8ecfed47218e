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

/* §8.3: SE(2) Gauss-Newton with a Levenberg safeguard, from `pose` (updated in place); stops
 * early once vfs_now_ms() passes `deadline_ms` (0: no deadline). */
int vfs_polish(const vfs_stage *S, vfslam_pose *pose, vfslam_solve_stats *st, double deadline_ms);
/* vfslam_solve_bytes: the polish's factorisations predicted from their analyses alone */
int vfs_polish_bytes(const vfs_stage *S, int georeferenced, size_t *bytes);

#endif /* VFSLAM_SOLVE_H */
