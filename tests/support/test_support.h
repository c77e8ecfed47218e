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
#include "bitwise.h"

#define VT_PI 3.14159265358979323846

/* A small deterministic generator for test data (xorshift64*), and normals (Box-Muller). */
typedef struct vt_rng { uint64_t s; } vt_rng;
uint64_t vt_next(vt_rng *r);           /* 64 random bits */
double vt_uniform(vt_rng *r);           /* [0, 1) */
double vt_normal(vt_rng *r);

/* A graph made in the test: truth poses and edges measured from them (optionally noisy). */
typedef struct vt_graph {
    uint32_t n, m, mcap;
    int64_t *ids;
    vfslam_pose *truth;
    vfslam_edge *edges;
} vt_graph;

void vt_graph_init(vt_graph *g, uint32_t n, uint32_t mcap);
void vt_graph_free(vt_graph *g);
/* Edge i -> j (node indices) with the true relative pose plus N(0, s) noise scaled by `noise`
 * (0: exact); information diag(1/sxy^2, 1/sxy^2, 1/sth^2). */
void vt_graph_edge(vt_graph *g, uint32_t i, uint32_t j, double sxy, double sth, double noise, vt_rng *r);
/* Feed a graph into a fresh handle with this config (keyframes in index order, then edges). */
vfslam_t *vt_graph_load(const vt_graph *g, const vfslam_config *cfg);
/* vt_graph_load + solve, asserting success. */
vfslam_t *vt_graph_solve(const vt_graph *g, const vfslam_config *cfg, vfslam_solve_stats *st);

/* A handle on a heap arena of exactly vfslam_required_bytes(limits); vt_free() releases it. */
vfslam_t *vt_make(const vfslam_limits *limits, const vfslam_config *config);
void vt_free(vfslam_t *slam);

/* Handles still open when an assertion jumps out of a test (cmocka longjmps past its frees):
 * vt_track() registers one (at most VT_MAX_TRACKED at a time), vt_release() frees one and forgets
 * it, and vt_release_tracked() is a cmocka teardown that frees whatever is left. */
#define VT_MAX_TRACKED 8
vfslam_t *vt_track(vfslam_t *slam);
void vt_release(vfslam_t *slam);
int vt_release_tracked(void **state);

/* A writable directory for this test process (created once). */
const char *vfs_test_tmpdir(void);
/* `name` inside vfs_test_tmpdir(); the last four results stay valid. */
const char *vt_tmp_path(const char *name);
/* Write `len` bytes (they may hold NULs) to a fresh file `name` in the test directory; its path. */
const char *vt_write_file(const char *name, const void *data, size_t len);
/* The whole file, NUL-terminated, in a malloc'd buffer the caller frees; its length in *size
 * unless size is NULL (the file may hold NULs). */
char *vt_read_file(const char *path, size_t *size);

/* Largest position and heading error of the solved poses against `truth` after moving the truth
 * so its first pose is the origin (the solver's gauge). */
void vt_pose_errors(const vfslam_t *slam, const int64_t *ids, const vfslam_pose *truth, uint32_t n,
                    double *max_pos, double *max_ang);

/* Simulate, feed and solve with `method`; returns the handle (graph kept in *graph). */
vfslam_t *vt_sim_solve(const vfslam_sim_config *sc, vfslam_method method, vfslam_weighting weighting,
                       vfslam_sim_graph *graph, vfslam_solve_stats *stats);

/* An information matrix diag(a, b, c) in g2o order. */
void vt_diag_info(double info[6], double a, double b, double c);

/* An odometry edge with the tests' default information diag(100, 100, 400). */
vfslam_edge vt_edge(int64_t from, int64_t to, double dx, double dy, double dtheta);

/* assert_code(call, expected): a vfslam_* return code, both named with vfslam_strerror on failure */
void vt_check_code(int actual, int expected, const char *expr, const char *file, int line);
#define assert_code(call, expected) vt_check_code((call), (expected), #call, __FILE__, __LINE__)

/* Path of a public data set under ../shared/datasets, or NULL when absent. */
const char *vt_dataset(const char *name);
/* vt_dataset(), or the test is skipped (vt_skip) when the file is absent. */
const char *vt_require_dataset(const char *name);

/* Skipping.  A test whose part is missing (a data set, GeographicLib, /dev/full) calls
 * vt_skip("why"): it ends there as cmocka's skip(), and the executable exits VT_SKIP_CODE, which
 * tests/CMakeLists.txt gives ctest as SKIP_RETURN_CODE, so ctest reports "Skipped", not "Passed".
 * Under CI=true every part must be present: vt_skip() fails the test instead.  Tests run their
 * group with vt_run_group_tests(), which turns "no failure, something skipped" into that code. */
#define VT_SKIP_CODE 77
#define vt_skip(why) vt_skip_at((why), __FILE__, __LINE__)
void vt_skip_at(const char *why, const char *file, int line);
int vt_run_tests(const char *group, const struct CMUnitTest *tests, size_t count,
                 CMFixtureFunction setup, CMFixtureFunction teardown);
#define vt_run_group_tests(tests, setup, teardown) \
    vt_run_tests(#tests, (tests), sizeof(tests) / sizeof((tests)[0]), (setup), (teardown))

#endif
