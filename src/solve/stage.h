/* What the stages of a solve share (stage.c): a leaf the methods (seed.c, decoupled.c, polish.c,
 * normal_equations.c) call, so that no stage calls the dispatcher (solve.c). */
#ifndef VFSLAM_SOLVE_STAGE_H
#define VFSLAM_SOLVE_STAGE_H

#include "core/internal.h"
#include "linalg/linalg.h"

/* Milliseconds of a monotonic clock: the time budget's and the stats' one source.  The caller's
 * config.clock_ms when set, else the platform's (src/platform/). */
double vfs_now_ms(const vfslam_config *config);

/* Keep the largest factorisation's size in the stats. */
void vfs_note_lsq(vfslam_solve_stats *st, const vfs_lsq *L);

/* Map a factorisation failure to an error that names the node of the offending column. */
int vfs_lsq_error(const vfs_stage *S, int rc, const vfs_lsq *L, int unknowns_per_node,
                  const char *stage);

/* Analyse, factorise and solve sys (rhs column 0) once, with `use_cholesky` or QR. */
int vfs_lsq_solve_once(const vfs_stage *S, vfs_rsys *sys, int use_cholesky, double *x,
                       vfslam_solve_stats *st, int unknowns_per_node, const char *stage);

/* vfslam_solve_bytes: sys's analysis alone; *bytes becomes the larger of itself and what
 * vfs_lsq_solve_once would be predicted to hold.  The analysis is freed (and its scratch given
 * back) before returning.  Errors: OUT_OF_MEMORY, SCRATCH, NUMERICAL (sys overflowed). */
int vfs_lsq_bytes_once(const vfs_stage *S, vfs_rsys *sys, int use_cholesky, int unknowns_per_node,
                       size_t *bytes);

#endif /* VFSLAM_SOLVE_STAGE_H */
