/*
 * The stages of a solve driven without a handle (DESIGN.md "Stages"): a square loop of five
 * keyframes measured exactly, its edge records made by the equations layer itself (what
 * vfslam_add_edge does), a vfs_graph over the test's own arrays, the test's own scratch sized by
 * the solve's plan, and a message buffer of its own.  The decoupled stage and the polish recover
 * the truth exactly; §6 accepts every edge; a scratch too small fails with CAPACITY and a message
 * in the test's buffer, and writes nothing else.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "test_support.h"

#include "core/internal.h"
#include "equations/equations.h"
#include "outliers/outliers.h"
#include "solve/plan.h"
#include "solve/solve.h"

#define N 5
#define M 6

typedef struct world {
    int64_t ids[N];
    vfs_edge_rec edges[M];
    vfs_graph graph;
    vfslam_config config;
    vfs_scratch scratch;
    char message[VFS_ERROR_MESSAGE_BYTES];
    vfs_stage stage;
    vfslam_pose truth[N];
} world;

static void edge(world *w, uint32_t k, uint32_t i, uint32_t j)
{
    vfs_edge_rec *E = &w->edges[k];
    vfslam_pose a = w->truth[i], b = w->truth[j];
    double c = cos(a.theta), s = sin(a.theta), pivot = 0.0;
    memset(E, 0, sizeof *E);
    E->from = i;
    E->to = j;
    E->dx = c * (b.x - a.x) + s * (b.y - a.y);
    E->dy = -s * (b.x - a.x) + c * (b.y - a.y);
    E->dtheta = remainder(b.theta - a.theta, 2.0 * VT_PI);
    E->cos_dtheta = cos(E->dtheta);
    E->sin_dtheta = sin(E->dtheta);
    vt_diag_info(E->info, 100.0, 100.0, 400.0);
    E->sensor = (uint8_t)(j == i + 1 ? VFSLAM_SENSOR_ODOMETRY : VFSLAM_SENSOR_LOOP_CLOSURE);
    assert_code(vfs_edge_weights(E, &pivot), VFSLAM_OK);
    assert_code(vfs_edge_equations(E, k, w->config.eps_thres, NULL), VFSLAM_OK);
}

static world *world_new(size_t scratch_bytes)
{
    static const uint32_t pairs[M][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 4}, {4, 0}, {1, 3}};
    vfslam_limits lim = {N, M, 0, 0, 0};
    world *w = calloc(1, sizeof *w);
    uint32_t k;
    assert_non_null(w);
    for (k = 0; k < N; ++k) {
        double a = 2.0 * VT_PI * k / N;
        w->ids[k] = 100 + (int64_t)k;
        w->truth[k].x = 4.0 * cos(a) - 4.0;
        w->truth[k].y = 4.0 * sin(a);
        w->truth[k].theta = remainder(a, 2.0 * VT_PI); /* node 0: the gauge, origin and heading 0 */
    }
    vfslam_config_default(&w->config);
    for (k = 0; k < M; ++k) edge(w, k, pairs[k][0], pairs[k][1]);
    w->graph.node_count = N;
    w->graph.edge_count = M;
    w->graph.node_ids = w->ids;
    w->graph.edges = w->edges;
    w->scratch.size = scratch_bytes ? scratch_bytes : vfs_scratch_bytes(&lim);
    w->scratch.base = malloc(w->scratch.size);
    assert_non_null(w->scratch.base);
    w->stage.graph = &w->graph;
    w->stage.config = &w->config;
    w->stage.scratch = &w->scratch;
    w->stage.message = w->message;
    return w;
}

static void world_free(world *w)
{
    free(w->scratch.base);
    free(w);
}

static void assert_truth(const world *w, const vfslam_pose *pose, double tol)
{
    uint32_t k;
    for (k = 0; k < N; ++k) {
        assert_true(fabs(pose[k].x - w->truth[k].x) < tol);
        assert_true(fabs(pose[k].y - w->truth[k].y) < tol);
        assert_true(fabs(remainder(pose[k].theta - w->truth[k].theta, 2.0 * VT_PI)) < tol);
    }
}

static void decoupled_and_polish_recover_the_truth(void **state)
{
    world *w = world_new(0);
    vfslam_pose pose[N];
    vfslam_solve_stats st;
    (void)state;
    memset(&st, 0, sizeof st);
    vfs_scratch_reset(&w->scratch);
    assert_code(vfs_solve_decoupled(&w->stage, pose, &st), VFSLAM_OK);
    assert_truth(w, pose, 1e-9);
    vfs_scratch_reset(&w->scratch);
    assert_code(vfs_polish(&w->stage, pose, &st, NULL), VFSLAM_OK);
    assert_truth(w, pose, 1e-9);
    assert_true(vfs_chi2_of(&w->graph, pose) < 1e-18);
    assert_true(w->scratch.peak > 0 && w->scratch.peak <= w->scratch.size);
    world_free(w);
}

static void cycle_test_accepts_a_consistent_loop(void **state)
{
    world *w = world_new(0);
    uint8_t active[M];
    vfs_check checks[M];
    uint32_t k;
    (void)state;
    memset(active, 1, sizeof active);
    memset(checks, 0, sizeof checks);
    vfs_scratch_reset(&w->scratch);
    assert_code(vfs_outliers_cycle(&w->stage, active, checks), VFSLAM_OK);
    for (k = 0; k < M; ++k) {
        assert_int_equal(active[k], 1);
        assert_int_equal(checks[k].verdict, VFSLAM_VERDICT_ACCEPTED);
    }
    world_free(w);
}

static void a_stage_fails_into_its_own_message(void **state)
{
    world *w = world_new(64); /* far less than the plan */
    vfslam_pose pose[N];
    vfslam_solve_stats st;
    (void)state;
    memset(&st, 0, sizeof st);
    vfs_scratch_reset(&w->scratch);
    assert_code(vfs_solve_decoupled(&w->stage, pose, &st), VFSLAM_ERR_SCRATCH);
    assert_true(strncmp(w->message, "solve scratch exhausted: ", 25) == 0);
    world_free(w);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(decoupled_and_polish_recover_the_truth),
        cmocka_unit_test(cycle_test_accepts_a_consistent_loop),
        cmocka_unit_test(a_stage_fails_into_its_own_message),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
