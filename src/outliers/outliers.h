/*
 * §6 outlier removal, called by vfslam_solve() (src/solve/solve.c) when config.outliers is
 * VFSLAM_OUTLIERS_REJECT.  Both functions work in the solve scratch and write only the arrays they
 * are given (active: one byte per edge, 1 = used; checks: one vfs_check per edge), so a failed
 * solve commits nothing.
 */
#ifndef VFSLAM_OUTLIERS_H
#define VFSLAM_OUTLIERS_H

#include "core/internal.h"

/*
 * Before the solve: the cycle-consistency test.  Sets active[k] = 0 and checks[k].verdict =
 * VFSLAM_VERDICT_REJECTED_CYCLE for the transforms it blames, VFSLAM_VERDICT_ACCEPTED for the rest
 * (with paths / disagreeing / components filled where it compared alternatives).  Never rejects a
 * bridge (an edge whose removal disconnects the graph).  Errors: CAPACITY (scratch).
 */
int vfs_outliers_cycle(const vfs_stage *S, uint8_t *active, vfs_check *checks);

/*
 * After a solve at `pose`: every edge's e' Omega e into checks[k].chi2 and, with `dchi2` (the
 * innovation test's statistic per edge, solve/robust.c; NULL: e' Omega e itself), that into
 * checks[k].innovation.  A used candidate whose statistic exceeds the threshold (with dchi2:
 * vfs_innovation_threshold over the candidates; without: config.outlier_chi2_reject, and an edge
 * its own cycle comparison verified is spared) becomes REJECTED_CHI2 (active 0); a rejected one at
 * or below it becomes READMITTED (active 1).  Returns the number of edges whose use changed
 * (>= 0), so the caller knows whether a solve on the accepted set is needed.
 */
int vfs_outliers_recheck(const vfs_stage *S, const vfslam_pose *pose, const float *dchi2,
                         uint8_t *active, vfs_check *checks);

/* The innovation test's threshold for `tests` candidates: the chi2(3) quantile whose tail is the
 * per-test gate's tail (config.outlier_chi2_reject: 16.27, 0.001) divided by `tests`, so that
 * the probability of rejecting any true edge of the map stays the gate's (Bonferroni). */
double vfs_innovation_threshold(double per_test_gate, uint32_t tests);

/* Streaming between two cycle tests: mark as the trusted backbone the edges not carried over
 * (carried[k] == 0: added since the last test) that the cycle test would make backbone, so that
 * no later test treats new odometry as a candidate.  Errors: SCRATCH. */
int vfs_outliers_mark_backbone(const vfs_stage *S, vfs_check *checks, const uint8_t *carried);

/* Restore rejected edges, best-fitting (checks[k].chi2) first, while they reconnect the active
 * set (the guarantee of cycle.c's BRIDGES); returns how many were restored. */
uint32_t vfs_outliers_reconnect(const vfs_stage *S, uint8_t *active, vfs_check *checks);

/* Is edge k a §6 candidate (not the trusted odometry backbone)?  Valid once the cycle test or the
 * carried verdicts have marked the backbone. */
static inline int vfs_outlier_candidate(const vfs_check *c)
{
    return !(c->components & 0x08u); /* VFS_CHECK_BACKBONE (cycle_internal.h) */
}

/* a verdict that leaves the edge out (by the cycle test or by a test after the solve) */
static inline int vfs_verdict_rejected(vfslam_verdict v)
{
    return v == VFSLAM_VERDICT_REJECTED_CYCLE || v == VFSLAM_VERDICT_REJECTED_CHI2;
}

/* An upper bound on the §6 stage's scratch on a graph of at most `nodes` and `edges`, for any
 * config whose outlier_max_paths and outlier_max_path_edges are at most max_paths and
 * max_path_edges (cycle.c; solve/plan.c adds it to the solve's plan). */
size_t vfs_outlier_scratch_bytes(size_t nodes, size_t edges, size_t max_paths, size_t max_path_edges);

#endif /* VFSLAM_OUTLIERS_H */
