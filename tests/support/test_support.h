/* Shared helpers for the cmocka tests. */
#ifndef VFSLAM_TEST_SUPPORT_H
#define VFSLAM_TEST_SUPPORT_H

#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include "vfslam/vfslam.h"
#include "vfslam/sim.h"

/* A handle on a heap arena of exactly vfslam_required_bytes(limits); vt_free() releases it. */
vfslam_t *vt_make(const vfslam_limits *limits, const vfslam_config *config);
void vt_free(vfslam_t *slam);

/* A writable directory for this test process (created once). */
const char *vfs_test_tmpdir(void);

/* Largest position and heading error of the solved poses against `truth` after moving the truth
 * so its first pose is the origin (the solver's gauge). */
void vt_pose_errors(const vfslam_t *slam, const int64_t *ids, const vfslam_pose *truth, uint32_t n,
                    double *max_pos, double *max_ang);

/* Simulate, feed and solve with `method`; returns the handle (graph kept in *graph). */
vfslam_t *vt_sim_solve(const vfslam_sim_config *sc, vfslam_method method, vfslam_weighting weighting,
                       vfslam_sim_graph *graph, vfslam_solve_stats *stats);

/* An information matrix diag(a, b, c) in g2o order. */
void vt_diag_info(double info[6], double a, double b, double c);

/* Path of a public data set under ../shared/datasets, or NULL when absent. */
const char *vt_dataset(const char *name);

#endif
