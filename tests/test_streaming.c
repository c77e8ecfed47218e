/*
 * Streaming (include/vfslam/vfslam.h: config.policy*, vfslam_solve_due, vfslam_update; DESIGN.md
 * "Streaming"): a simulated city fed keyframe by keyframe the way a robot produces it (keyframe,
 * then the edges whose newer node it is, then its GPS fixes), with vfslam_update() after each.
 *
 *  - every policy ends, after a final vfslam_solve(), at the poses and chi2 of a batch solve of
 *    the same graph; and each streaming solve (warm or cold) reaches the chi2 of a batch solve of
 *    the graph as it was at that moment (a twin handle fed the same stream, solved from scratch);
 *  - every keyframe has a pose (PROPAGATED or SOLVED) right after it and its odometry arrive, and
 *    a propagated pose is the odometry composed onto the predecessor's;
 *  - every-n fires exactly every N keyframes; loop-closure and budget fire after each keyframe
 *    that brought a closure and never otherwise; on-demand never fires;
 *  - warm starts happen (stats.warm_start) and still reach the batch chi2;
 *  - an edge or a GPS fix naming a keyframe not yet added is refused with UNKNOWN_NODE and
 *    changes nothing; held by the caller and retried after the keyframe arrives, it is taken and
 *    the result is the batch one;
 *  - GPS fixes interleaved with keyframes (vfslam_add_gps_local) are accepted in stream order;
 *  - a solve that fails (a disconnected keyframe; CSparse out of memory) returns an error and
 *    leaves the last good poses readable, and the policy retries once the cause is gone.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fault_alloc.h"
#include "test_support.h"
#include "core/internal.h"

#define CITY_KEYFRAMES 400u

/* --- helpers -------------------------------------------------------------------------------- */


static double wrap(double a)
{
    return a - 2.0 * VT_PI * floor((a + VT_PI) / (2.0 * VT_PI));
}

static vfslam_sim_graph g_city;      /* 400 keyframes, loop closures, no GPS */
static vfslam_sim_graph g_gps_city;  /* the same drive with a GPS fix every 10 keyframes */

/* Stop failing allocations and free the handles an assertion left open (vt_track). */
static int teardown(void **state)
{
    vt_alloc_disarm();
    return vt_release_tracked(state);
}

static int group_setup(void **state)
{
    vfslam_sim_config sc;
    (void)state;
    vfslam_sim_config_default(&sc);
    sc.keyframes = CITY_KEYFRAMES;
    sc.grid_blocks = 4;          /* a small city: many revisits in 400 steps */
    sc.loop_probability = 0.5;
    sc.seed = 7;
    sc.id_stride = 3;            /* ids 100, 103, 106, ...: not the dense indices */
    sc.first_id = 100;
    if (vfslam_sim_generate(&sc, &g_city) != VFSLAM_OK) return -1;
    sc.gps_every = 10;
    if (vfslam_sim_generate(&sc, &g_gps_city) != VFSLAM_OK) return -1;
    return 0;
}

static int group_teardown(void **state)
{
    (void)state;
    vfslam_sim_free(&g_city);
    vfslam_sim_free(&g_gps_city);
    return 0;
}

/* Keyframe index of an id of a generated graph. */
static uint32_t kf_of(const vfslam_sim_graph *g, int64_t id)
{
    int64_t stride = g->node_count > 1 ? g->ids[1] - g->ids[0] : 1;
    return (uint32_t)((id - g->ids[0]) / stride);
}

static uint32_t newer_of(const vfslam_sim_graph *g, const vfslam_edge *e)
{
    uint32_t a = kf_of(g, e->from_id), b = kf_of(g, e->to_id);
    return a > b ? a : b;
}

static int is_closure(const vfslam_sim_graph *g, const vfslam_edge *e)
{
    uint32_t a = kf_of(g, e->from_id), b = kf_of(g, e->to_id);
    return !(a + 1 == b || b + 1 == a);
}

/* A stream over a generated graph: where the next keyframe's edges and fixes start. */
typedef struct stream {
    const vfslam_sim_graph *g;
    uint32_t next_kf, next_edge, next_gps;
} stream;

static void stream_init(stream *s, const vfslam_sim_graph *g)
{
    memset(s, 0, sizeof *s);
    s->g = g;
}

/* Add the next keyframe, its edges (odometry first, as the simulator orders them) and, when
 * with_gps, its fixes as local east/north.  Checks the pose right after the odometry edge.
 * Returns the number of loop closures it brought. */
static uint32_t stream_next(stream *s, vfslam_t *slam, int with_gps)
{
    const vfslam_sim_graph *g = s->g;
    uint32_t k = s->next_kf++, closures = 0;
    vfslam_pose pose;
    vfslam_pose_source src;
    assert_code(vfslam_add_keyframe(slam, g->ids[k], 0.1 * (double)k), VFSLAM_OK);
    if (k > 0) {
        /* not connected yet: no pose */
        assert_code(vfslam_get_pose(slam, g->ids[k], &pose, &src), VFSLAM_ERR_NO_SOLUTION);
        assert_int_equal(src, VFSLAM_POSE_NONE);
    }
    for (; s->next_edge < g->edge_count && newer_of(g, &g->edges[s->next_edge]) == k;
         ++s->next_edge) {
        const vfslam_edge *e = &g->edges[s->next_edge];
        closures += (uint32_t)is_closure(g, e);
        assert_code(vfslam_add_edge(slam, e), VFSLAM_OK);
        /* a pose at once, from the predecessor by odometry or from the last solve */
        assert_code(vfslam_get_pose(slam, g->ids[k], &pose, &src), VFSLAM_OK);
        assert_true(src == VFSLAM_POSE_PROPAGATED || src == VFSLAM_POSE_SOLVED);
    }
    for (; s->next_gps < g->gps_count && kf_of(g, g->gps[s->next_gps].node_id) == k; ++s->next_gps)
        if (with_gps) {
            const vfslam_sim_gps *f = &g->gps[s->next_gps];
            uint32_t before = vfslam_gps_count(slam);
            vfslam_gps_fix fix;
            assert_code(vfslam_add_gps_local(slam, f->node_id, f->east_m, f->north_m, f->std_m),
                        VFSLAM_OK);
            assert_int_equal(vfslam_gps_count(slam), before + 1);
            assert_code(vfslam_get_gps(slam, before, &fix), VFSLAM_OK);
            assert_true(fix.node_id == f->node_id && fix.is_local);
            assert_true(fix.east_m == f->east_m && fix.north_m == f->north_m);
        }
    return closures;
}

/* A small city with loop closures (half the revisits closed) and false ones as a fraction of the
 * true ones */
static void generate_city(vfslam_sim_graph *g, uint32_t keyframes, uint32_t blocks, uint64_t seed,
                          double false_fraction)
{
    vfslam_sim_config sc;
    vfslam_sim_config_default(&sc);
    sc.keyframes = keyframes;
    sc.grid_blocks = blocks;
    sc.loop_probability = 0.5;
    sc.seed = seed;
    sc.false_loop_fraction = false_fraction;
    assert_code(vfslam_sim_generate(&sc, g), VFSLAM_OK);
}

/* A clock that never moves (config.clock_ms): under TIME_BUDGET no solve is ever cut, so what a
 * test of the policy's schedule sees does not depend on how loaded the machine is (the cutting
 * itself is tested on a ticking clock: test_budget_smaller_than_a_solve_still_converges). */
static double frozen_clock(void *user)
{
    (void)user;
    return 0.0;
}

static vfslam_t *stream_handle(const vfslam_sim_graph *g, vfslam_policy policy, uint32_t every_n,
                               double budget_ms)
{
    vfslam_limits lim = vfslam_sim_limits(g);
    vfslam_config cfg;
    vfslam_config_default(&cfg);
    cfg.policy = policy;
    cfg.policy_every_n = every_n;
    cfg.policy_budget_ms = budget_ms;
    if (policy == VFSLAM_POLICY_TIME_BUDGET) cfg.clock_ms = frozen_clock;
    lim.max_gps_fixes += 1;
    return vt_track(vt_make(&lim, &cfg));
}

/* The batch reference: the whole graph in one handle, one solve. */
static vfslam_t *batch_solve(const vfslam_sim_graph *g, vfslam_solve_stats *st)
{
    vfslam_limits lim = vfslam_sim_limits(g);
    vfslam_t *slam = vt_track(vt_make(&lim, NULL));
    assert_code(vfslam_sim_feed(g, slam, 0), VFSLAM_OK);
    assert_code(vfslam_solve(slam, st), VFSLAM_OK);
    return slam;
}

static void assert_same_poses(const vfslam_t *a, const vfslam_t *b, const vfslam_sim_graph *g,
                              double tol)
{
    uint32_t k;
    double worst_p = 0.0, worst_a = 0.0;
    for (k = 0; k < g->node_count; ++k) {
        vfslam_pose pa, pb;
        vfslam_pose_source sa, sb;
        assert_code(vfslam_get_pose(a, g->ids[k], &pa, &sa), VFSLAM_OK);
        assert_code(vfslam_get_pose(b, g->ids[k], &pb, &sb), VFSLAM_OK);
        assert_int_equal(sa, VFSLAM_POSE_SOLVED);
        assert_int_equal(sb, VFSLAM_POSE_SOLVED);
        worst_p = fmax(worst_p, hypot(pa.x - pb.x, pa.y - pb.y));
        worst_a = fmax(worst_a, fabs(wrap(pa.theta - pb.theta)));
    }
    if (!(worst_p <= tol && worst_a <= tol))
        fail_msg("poses differ by %.3g m / %.3g rad (tolerance %g)", worst_p, worst_a, tol);
}

static void assert_rel(double a, double b, double tol, const char *what)
{
    if (!(fabs(a - b) <= tol * fabs(b)))
        fail_msg("%s: %.17g vs %.17g (relative %.3g, tolerance %g)", what, a, b,
                 fabs(a - b) / fabs(b), tol);
}

/* What one streamed run saw. */
typedef struct run {
    uint32_t solves, warm, closure_keyframes, fired_without_closure, closure_without_fire;
    uint32_t off_schedule;         /* every-n: solves not at a multiple of N, or missing ones */
    double worst_ratio;            /* max streaming chi2 / batch chi2 at the same moment */
    double worst_warm_ratio;
} run;

/* streaming chi2 over batch chi2; a tree (no closure yet) has chi2 ~1e-26 either way, so chi2
 * below 1e-9 counts as equal */
static double chi2_ratio(double stream, double batch)
{
    if (stream <= 1e-9 && batch <= 1e-9) return 1.0;
    return stream / batch;
}

/*
 * Stream g through a handle with this policy; after every update that solved, compare with a
 * twin handle (fed the same stream, solved from scratch).  Returns the streaming handle.
 */
static vfslam_t *stream_run(const vfslam_sim_graph *g, vfslam_policy policy, uint32_t every_n,
                            double budget_ms, run *out)
{
    vfslam_t *slam = stream_handle(g, policy, every_n, budget_ms);
    vfslam_t *twin = stream_handle(g, VFSLAM_POLICY_ON_DEMAND, every_n, budget_ms);
    stream s, t;
    uint32_t k;
    memset(out, 0, sizeof *out);
    stream_init(&s, g);
    stream_init(&t, g);
    for (k = 0; k < g->node_count; ++k) {
        vfslam_solve_stats st, bt;
        int solved = -1, due;
        uint32_t closures = stream_next(&s, slam, 0);
        (void)stream_next(&t, twin, 0);
        due = vfslam_solve_due(slam);
        assert_code(vfslam_update(slam, &solved, &st), VFSLAM_OK);
        assert_int_equal(solved, due);
        assert_int_equal(vfslam_solve_due(slam), 0);
        out->closure_keyframes += closures > 0;
        if (solved && closures == 0) out->fired_without_closure++;
        if (!solved && closures > 0) out->closure_without_fire++;
        if (policy == VFSLAM_POLICY_EVERY_N_KEYFRAMES && solved != ((k + 1) % every_n == 0))
            out->off_schedule++;
        if (!solved) continue;
        out->solves++;
        out->warm += st.warm_start != 0;
        assert_int_equal(st.nodes, k + 1);
        assert_code(vfslam_solve(twin, &bt), VFSLAM_OK);
        assert_int_equal(bt.warm_start, 0);
        out->worst_ratio = fmax(out->worst_ratio, chi2_ratio(st.chi2_final, bt.chi2_final));
        if (st.warm_start)
            out->worst_warm_ratio =
                fmax(out->worst_warm_ratio, chi2_ratio(st.chi2_final, bt.chi2_final));
        /* every pose is the solved one now */
        {
            vfslam_pose p;
            vfslam_pose_source src;
            uint32_t j;
            for (j = 0; j <= k; ++j) {
                assert_code(vfslam_get_pose(slam, g->ids[j], &p, &src), VFSLAM_OK);
                assert_int_equal(src, VFSLAM_POSE_SOLVED);
            }
        }
    }
    vt_release(twin);
    return slam;
}

/* The end of a stream: a final vfslam_solve gives the batch poses and chi2. */
static void assert_final_is_batch(vfslam_t *slam, const vfslam_sim_graph *g)
{
    vfslam_solve_stats fs, bs;
    double chi2;
    vfslam_t *batch = batch_solve(g, &bs);
    assert_code(vfslam_solve(slam, &fs), VFSLAM_OK);
    assert_int_equal(fs.warm_start, 0);
    assert_same_poses(slam, batch, g, 1e-6);
    assert_rel(fs.chi2_final, bs.chi2_final, 1e-6, "final chi2 vs batch");
    assert_code(vfslam_chi2(slam, &chi2), VFSLAM_OK);
    assert_rel(chi2, bs.chi2_final, 1e-6, "vfslam_chi2 vs batch");
    vt_release(batch);
}

/* --- policies ------------------------------------------------------------------------------ */

static void test_on_demand_never_fires(void **state)
{
    run r;
    vfslam_t *slam;
    (void)state;
    slam = stream_run(&g_city, VFSLAM_POLICY_ON_DEMAND, 10, 20.0, &r);
    assert_true(r.closure_keyframes > 10); /* the city has closures to ignore */
    assert_int_equal(r.solves, 0);
    assert_final_is_batch(slam, &g_city);
    vt_release(slam);
}

static void test_every_n_fires_every_n(void **state)
{
    static const uint32_t ns[] = {1, 7, 25};
    size_t i;
    (void)state;
    for (i = 0; i < sizeof ns / sizeof ns[0]; ++i) {
        run r;
        vfslam_t *slam = stream_run(&g_city, VFSLAM_POLICY_EVERY_N_KEYFRAMES, ns[i], 20.0, &r);
        if (r.off_schedule != 0 || r.solves != CITY_KEYFRAMES / ns[i])
            fail_msg("every %u: %u solves (expected %u), %u off schedule", ns[i], r.solves,
                     CITY_KEYFRAMES / ns[i], r.off_schedule);
        if (!(r.worst_ratio <= 1.0 + 1e-6))
            fail_msg("every %u: a streaming solve ends %.3g above batch", ns[i], r.worst_ratio - 1);
        assert_final_is_batch(slam, &g_city);
        vt_release(slam);
    }
}

static void test_loop_closure_fires_on_closures(void **state)
{
    run r;
    vfslam_t *slam;
    (void)state;
    slam = stream_run(&g_city, VFSLAM_POLICY_LOOP_CLOSURE, 10, 20.0, &r);
    assert_true(r.closure_keyframes > 10);
    assert_int_equal(r.fired_without_closure, 0);
    assert_int_equal(r.closure_without_fire, 0);
    assert_int_equal(r.solves, r.closure_keyframes);
    if (!(r.worst_ratio <= 1.0 + 1e-6))
        fail_msg("a streaming solve ends %.3g above the batch chi2", r.worst_ratio - 1.0);
    assert_final_is_batch(slam, &g_city);
    vt_release(slam);
}

static void test_budget_fires_on_closures(void **state)
{
    run r;
    vfslam_t *slam;
    (void)state;
    slam = stream_run(&g_city, VFSLAM_POLICY_TIME_BUDGET, 10, 20.0, &r);
    assert_int_equal(r.fired_without_closure, 0);
    assert_int_equal(r.closure_without_fire, 0);
    assert_int_equal(r.solves, r.closure_keyframes);
    assert_final_is_batch(slam, &g_city);
    vt_release(slam);
}

/* A closure declared by its sensor counts even between consecutive keyframes; odometry alone
 * does not make a solve due. */
static void test_due_follows_closures(void **state)
{
    vfslam_t *slam = stream_handle(&g_city, VFSLAM_POLICY_LOOP_CLOSURE, 10, 20.0);
    vfslam_edge e;
    int solved = -1;
    uint32_t k;
    (void)state;
    for (k = 0; k < 5; ++k) assert_code(vfslam_add_keyframe(slam, 1000 + k, k), VFSLAM_OK);
    memset(&e, 0, sizeof e);
    vt_diag_info(e.information, 100, 100, 1000);
    e.dx = 1.0;
    for (k = 0; k + 1 < 5; ++k) {
        e.from_id = 1000 + k;
        e.to_id = 1001 + k;
        assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
        assert_int_equal(vfslam_solve_due(slam), 0);
    }
    assert_code(vfslam_update(slam, &solved, NULL), VFSLAM_OK);
    assert_int_equal(solved, 0);
    e.from_id = 1001;
    e.to_id = 1002;
    e.sensor = VFSLAM_SENSOR_LOOP_CLOSURE; /* consecutive, but declared a closure */
    assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
    assert_int_equal(vfslam_solve_due(slam), 1);
    assert_code(vfslam_update(slam, &solved, NULL), VFSLAM_OK);
    assert_int_equal(solved, 1);
    assert_int_equal(vfslam_solve_due(slam), 0);
    e.from_id = 1000;
    e.to_id = 1004;
    e.dx = 4.0;
    e.sensor = VFSLAM_SENSOR_LIDAR; /* not consecutive: a closure whatever the sensor */
    assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
    assert_int_equal(vfslam_solve_due(slam), 1);
    vt_release(slam);
}

/* --- poses at once, warm starts ------------------------------------------------------------ */

static void test_propagated_pose_is_odometry(void **state)
{
    vfslam_t *slam = stream_handle(&g_city, VFSLAM_POLICY_LOOP_CLOSURE, 10, 20.0);
    stream s;
    uint32_t k, propagated = 0;
    (void)state;
    stream_init(&s, &g_city);
    for (k = 0; k < g_city.node_count; ++k) {
        vfslam_pose prev, cur;
        vfslam_pose_source src;
        const vfslam_edge *odo;
        uint32_t first_edge = s.next_edge;
        (void)stream_next(&s, slam, 0);
        assert_code(vfslam_get_pose(slam, g_city.ids[k], &cur, &src), VFSLAM_OK);
        if (k > 0 && src == VFSLAM_POSE_PROPAGATED) {
            /* the simulator's first edge of a keyframe is its odometry from k - 1 */
            double c, sn;
            odo = &g_city.edges[first_edge];
            assert_true(odo->from_id == g_city.ids[k - 1] && odo->to_id == g_city.ids[k]);
            assert_code(vfslam_get_pose(slam, g_city.ids[k - 1], &prev, NULL), VFSLAM_OK);
            c = cos(prev.theta);
            sn = sin(prev.theta);
            assert_true(fabs(cur.x - (prev.x + c * odo->dx - sn * odo->dy)) < 1e-9);
            assert_true(fabs(cur.y - (prev.y + sn * odo->dx + c * odo->dy)) < 1e-9);
            assert_true(fabs(wrap(cur.theta - prev.theta - odo->dtheta)) < 1e-9);
            ++propagated;
        }
        assert_code(vfslam_update(slam, NULL, NULL), VFSLAM_OK);
    }
    assert_true(propagated > CITY_KEYFRAMES / 2);
    vt_release(slam);
}

static void test_warm_starts_reach_batch(void **state)
{
    run r;
    vfslam_t *slam;
    (void)state;
    slam = stream_run(&g_city, VFSLAM_POLICY_LOOP_CLOSURE, 10, 20.0, &r);
    /* short closures after little drift: most solves may start from the last solution */
    if (!(r.warm * 2 > r.solves)) fail_msg("%u warm starts in %u solves", r.warm, r.solves);
    if (!(r.worst_warm_ratio > 0.0 && r.worst_warm_ratio <= 1.0 + 1e-6))
        fail_msg("a warm-started solve ends at %.9g x the batch chi2", r.worst_warm_ratio);
    vt_release(slam);
}

/* The last streaming solve, over the whole graph, gives the batch poses without a final solve. */
static void test_last_streaming_solve_is_batch(void **state)
{
    vfslam_t *slam = stream_handle(&g_city, VFSLAM_POLICY_EVERY_N_KEYFRAMES, 20, 20.0);
    vfslam_solve_stats st, bs;
    vfslam_t *batch;
    stream s;
    uint32_t k;
    int solved = 0;
    (void)state;
    stream_init(&s, &g_city);
    for (k = 0; k < g_city.node_count; ++k) {
        (void)stream_next(&s, slam, 0);
        assert_code(vfslam_update(slam, &solved, &st), VFSLAM_OK);
    }
    assert_int_equal(solved, 1); /* 400 is a multiple of 20 */
    assert_int_equal(st.warm_start, 1); /* on this city, 20 keyframes of drift pass the test */
    batch = batch_solve(&g_city, &bs);
    assert_rel(st.chi2_final, bs.chi2_final, 1e-6, "last streaming chi2 vs batch");
    /* two starts, one optimum: both polishes stop once chi2 falls, or the quadratic model
     * promises it would fall, by less than 1e-6 of itself (gn_relative_tolerance), which leaves
     * each some micrometres from it on this city (1.3e-5 m measured) */
    assert_same_poses(slam, batch, &g_city, 5e-5);
    vt_release(batch);
    vt_release(slam);
}

/*
 * False loop closures arriving in the stream (a fifth as many as true ones): the last streaming
 * solve must reject what a batch solve rejects and give its poses.  Between two whole-graph
 * cycle tests a stream judges new edges by the chi2 test alone; a new edge that fails it makes
 * vfslam_update() solve again with the cycle test (solve.c), so that true closures a false one
 * bent out of shape are not rejected with it.
 */
static void test_false_closures_stream_to_batch(void **state)
{
    vfslam_sim_graph g;
    vfslam_solve_stats st, bs;
    vfslam_t *slam, *batch;
    stream s;
    uint32_t k, n_false = 0;
    int solved = 0;
    (void)state;
    generate_city(&g, 600, 5, 3, 0.2);
    for (k = 0; k < g.edge_count; ++k) n_false += g.edge_is_false[k];
    assert_true(n_false > 5);
    slam = stream_handle(&g, VFSLAM_POLICY_EVERY_N_KEYFRAMES, 20, 20.0);
    stream_init(&s, &g);
    for (k = 0; k < g.node_count; ++k) {
        (void)stream_next(&s, slam, 0);
        assert_code(vfslam_update(slam, &solved, &st), VFSLAM_OK);
    }
    assert_int_equal(s.next_edge, g.edge_count); /* every edge went in */
    assert_int_equal(solved, 1);                  /* 600 is a multiple of 20 */
    batch = batch_solve(&g, &bs);
    if (st.edges_rejected != bs.edges_rejected)
        fail_msg("the last streaming solve rejected %u edges, the batch solve %u (%u false)",
                 st.edges_rejected, bs.edges_rejected, n_false);
    assert_rel(st.chi2_final, bs.chi2_final, 1e-6, "last streaming chi2 vs batch");
    assert_same_poses(slam, batch, &g, 5e-5);
    /* and the rejections are the false closures, edge for edge, in both handles */
    for (k = 0; k < g.edge_count; ++k) {
        vfslam_edge_status es_stream, es_batch;
        int rej_stream, rej_batch;
        assert_code(vfslam_get_edge_status(slam, k, &es_stream), VFSLAM_OK);
        assert_code(vfslam_get_edge_status(batch, k, &es_batch), VFSLAM_OK);
        rej_stream = es_stream.verdict == VFSLAM_VERDICT_REJECTED_CYCLE ||
                     es_stream.verdict == VFSLAM_VERDICT_REJECTED_CHI2;
        rej_batch = es_batch.verdict == VFSLAM_VERDICT_REJECTED_CYCLE ||
                    es_batch.verdict == VFSLAM_VERDICT_REJECTED_CHI2;
        if (rej_stream != rej_batch || (g.edge_is_false[k] && !rej_batch))
            fail_msg("edge %u (%s): streaming %s, batch %s", k, g.edge_is_false[k] ? "false" : "true",
                     es_stream.reason, es_batch.reason);
    }
    assert_true(bs.edges_rejected >= n_false);
    vt_release(batch);
    vt_release(slam);
    vfslam_sim_free(&g);
}

/*
 * Issue 16 item 4: after every update that solves, the streaming state is a batch solve of the
 * graph as it is at that moment, to 1e-9 in every pose, with the same verdict on every edge.  The
 * city has loop closures, a tenth as many false ones, and from its middle on a GPS fix every ten
 * keyframes (the first half streams warm-started solves, the second georeferenced ones).  Both
 * handles polish until chi2 stops changing (gn_relative_tolerance 1e-16), so the comparison sees
 * the optimum each reaches, not where each polish happened to stop.  The tolerance, 1e-8 m and
 * rad, is the floor of that optimum in doubles: chi2 resolves about 1e-14 of itself (a sum of m
 * terms), which the weakest directions of the information turn into up to ~7e-9 m (measured
 * over seeds 3 to 23: 7e-11 to 6.7e-9 m; this seed 4e-10).
 */
static void test_every_update_is_the_batch_solve(void **state)
{
    vfslam_sim_config sc;
    vfslam_sim_graph g;
    vfslam_limits lim;
    vfslam_config cfg;
    vfslam_t *slam, *twin;
    stream s, t;
    uint32_t k, e, solves = 0, warm = 0, georeferenced = 0, n_false = 0;
    double worst_p = 0.0, worst_a = 0.0;
    (void)state;
    vfslam_sim_config_default(&sc);
    sc.keyframes = 400;
    sc.grid_blocks = 4;
    sc.loop_probability = 0.5;
    sc.seed = 11;
    sc.false_loop_fraction = 0.05;
    sc.gps_every = 10;
    assert_code(vfslam_sim_generate(&sc, &g), VFSLAM_OK);
    for (e = 0; e < g.edge_count; ++e) n_false += g.edge_is_false[e];
    assert_true(n_false >= 3);
    lim = vfslam_sim_limits(&g);
    vfslam_config_default(&cfg);
    assert_int_equal(cfg.policy, VFSLAM_POLICY_LOOP_CLOSURE); /* the default streams */
    cfg.gn_relative_tolerance = 1e-16;
    cfg.gn_max_iterations = 200;
    slam = vt_track(vt_make(&lim, &cfg));
    cfg.policy = VFSLAM_POLICY_ON_DEMAND;
    twin = vt_track(vt_make(&lim, &cfg));
    stream_init(&s, &g);
    stream_init(&t, &g);
    for (k = 0; k < g.node_count; ++k) {
        vfslam_solve_stats st, bt;
        int solved = 0, with_gps = k >= g.node_count / 2;
        uint32_t j;
        (void)stream_next(&s, slam, with_gps);
        (void)stream_next(&t, twin, with_gps);
        assert_code(vfslam_update(slam, &solved, &st), VFSLAM_OK);
        if (!solved) continue;
        ++solves;
        warm += st.warm_start != 0;
        georeferenced += st.georeferenced != 0;
        assert_code(vfslam_solve(twin, &bt), VFSLAM_OK);
        for (e = 0; e < vfslam_edge_count(slam); ++e) {
            vfslam_edge_status a, b;
            int rej_a, rej_b;
            assert_code(vfslam_get_edge_status(slam, e, &a), VFSLAM_OK);
            assert_code(vfslam_get_edge_status(twin, e, &b), VFSLAM_OK);
            rej_a = a.verdict == VFSLAM_VERDICT_REJECTED_CYCLE || a.verdict == VFSLAM_VERDICT_REJECTED_CHI2;
            rej_b = b.verdict == VFSLAM_VERDICT_REJECTED_CYCLE || b.verdict == VFSLAM_VERDICT_REJECTED_CHI2;
            if (rej_a != rej_b)
                fail_msg("update at keyframe %u: edge %u (%s) streaming \"%s\", batch \"%s\"", k, e,
                         g.edge_is_false[e] ? "false" : "true", a.reason, b.reason);
            if (k + 1 == g.node_count && g.edge_is_false[e] && !rej_a)
                fail_msg("the last update kept false closure %u: \"%s\"", e, a.reason);
        }
        for (j = 0; j <= k; ++j) {
            vfslam_pose pa, pb;
            vfslam_pose_source sa, sb;
            assert_code(vfslam_get_pose(slam, g.ids[j], &pa, &sa), VFSLAM_OK);
            assert_code(vfslam_get_pose(twin, g.ids[j], &pb, &sb), VFSLAM_OK);
            worst_p = fmax(worst_p, hypot(pa.x - pb.x, pa.y - pb.y));
            worst_a = fmax(worst_a, fabs(wrap(pa.theta - pb.theta)));
        }
        if (!(worst_p <= 1e-8 && worst_a <= 1e-8))
            fail_msg("update at keyframe %u (%s): poses differ from the batch solve by %.3g m / "
                     "%.3g rad", k, st.warm_start ? "warm" : "cold", worst_p, worst_a);
    }
    /* the stream exercised what it claims to: warm solves, georeferenced ones, rejections */
    if (!(warm >= 10 && georeferenced >= 10 && solves > warm + georeferenced))
        fail_msg("%u solves: %u warm, %u georeferenced", solves, warm, georeferenced);
    print_message("%u solves (%u warm, %u georeferenced): worst pose difference %.2g m / %.2g rad\n",
                  solves, warm, georeferenced, worst_p, worst_a);
    vt_release(twin);
    vt_release(slam);
    vfslam_sim_free(&g);
}

/* --- out of order ---------------------------------------------------------------------------- */

/* Snapshot of everything a refused call must leave alone. */
typedef struct snapshot {
    uint32_t nodes, edges, gps;
    int due;
    vfslam_pose pose[CITY_KEYFRAMES];
    vfslam_pose_source src[CITY_KEYFRAMES];
} snapshot;

static void take(const vfslam_t *slam, const vfslam_sim_graph *g, snapshot *s)
{
    uint32_t k;
    memset(s, 0, sizeof *s);
    s->nodes = vfslam_node_count(slam);
    s->edges = vfslam_edge_count(slam);
    s->gps = vfslam_gps_count(slam);
    s->due = vfslam_solve_due(slam);
    for (k = 0; k < s->nodes && k < CITY_KEYFRAMES; ++k)
        (void)vfslam_get_pose(slam, g->ids[k], &s->pose[k], &s->src[k]);
}

static void assert_unchanged(const vfslam_t *slam, const vfslam_sim_graph *g, const snapshot *s)
{
    snapshot now;
    take(slam, g, &now);
    assert_int_equal(now.nodes, s->nodes);
    assert_int_equal(now.edges, s->edges);
    assert_int_equal(now.gps, s->gps);
    assert_int_equal(now.due, s->due);
    assert_memory_equal(now.pose, s->pose, sizeof s->pose);
    assert_memory_equal(now.src, s->src, sizeof s->src);
}

/*
 * Every loop closure is sent three keyframes early, before its newer keyframe exists: refused with
 * UNKNOWN_NODE (nothing changes), held by the caller and retried after every keyframe until taken.
 */
static void test_early_closure_held_and_retried(void **state)
{
    vfslam_t *slam = stream_handle(&g_city, VFSLAM_POLICY_LOOP_CLOSURE, 10, 20.0);
    const vfslam_sim_graph *g = &g_city;
    const vfslam_edge **held = calloc(g->edge_count, sizeof *held);
    uint32_t k, e, n_held = 0, refused = 0, retried_ok = 0, solves = 0;
    snapshot snap;
    (void)state;
    assert_non_null(held);
    for (k = 0; k < g->node_count; ++k) {
        uint32_t j, keep = 0;
        int solved = 0;
        assert_code(vfslam_add_keyframe(slam, g->ids[k], 0.1 * k), VFSLAM_OK);
        /* odometry with its keyframe */
        for (e = 0; e < g->edge_count; ++e)
            if (!is_closure(g, &g->edges[e]) && newer_of(g, &g->edges[e]) == k)
                assert_code(vfslam_add_edge(slam, &g->edges[e]), VFSLAM_OK);
        /* held closures: the robot retries what it could not place */
        for (j = 0; j < n_held; ++j) {
            int rc = vfslam_add_edge(slam, held[j]);
            if (rc == VFSLAM_OK) {
                ++retried_ok;
                assert_int_equal(newer_of(g, held[j]), k); /* taken as soon as possible */
            } else {
                assert_int_equal(rc, VFSLAM_ERR_UNKNOWN_NODE);
                assert_true(newer_of(g, held[j]) > k);
                held[keep++] = held[j];
            }
        }
        n_held = keep;
        /* closures arrive three keyframes before their newer keyframe exists */
        for (e = 0; e < g->edge_count; ++e) {
            const vfslam_edge *ed = &g->edges[e];
            uint32_t newer = newer_of(g, ed);
            char id[32];
            if (!is_closure(g, ed) || newer != k + 3) continue;
            take(slam, g, &snap);
            assert_code(vfslam_add_edge(slam, ed), VFSLAM_ERR_UNKNOWN_NODE);
            snprintf(id, sizeof id, "keyframe %lld not added", (long long)g->ids[newer]);
            if (!strstr(vfslam_last_error(slam), id))
                fail_msg("message \"%s\" does not name %s", vfslam_last_error(slam), id);
            assert_unchanged(slam, g, &snap);
            held[n_held++] = ed;
            ++refused;
        }
        assert_code(vfslam_update(slam, &solved, NULL), VFSLAM_OK);
        solves += (uint32_t)solved;
    }
    assert_int_equal(n_held, 0);
    assert_true(refused > 10);
    assert_int_equal(retried_ok, refused);
    assert_true(solves > 10);
    assert_int_equal(vfslam_edge_count(slam), g->edge_count);
    free(held);
    /* the same graph, edges in another order: the batch solution */
    assert_final_is_batch(slam, g);
    vt_release(slam);
}

/* --- GPS in the stream ------------------------------------------------------------------------ */

/* The batch reference with GPS: every keyframe, every edge, then every fix (local east/north). */
/*
 * Issue 15: a rejection carried over between whole-graph tests is re-examined at the updates
 * themselves (a few a solve, round robin), so a closure the map could not hold when it came
 * comes back as the map grows.  The city's first loop closure is moved 0.5 m: when the second
 * closure tightens the map it fails the innovation test (dchi2 19, with few candidates the
 * threshold is lower), and once more closures raise the map-wide threshold it passes.  It must
 * come back at an update that ran no whole-graph cycle test, before the next one would have
 * re-examined it (before this change it stayed out until then), and the batch solve of the
 * whole stream must agree.
 */
static void test_rejected_closure_reexamined_between_cycle_tests(void **state)
{
    const vfslam_sim_graph *g = &g_city;
    vfslam_t *slam = stream_handle(g, VFSLAM_POLICY_LOOP_CLOSURE, 1, 20.0), *batch;
    uint32_t k, e = 0, target = UINT32_MAX, rejected_at = UINT32_MAX, back_at = UINT32_MAX;
    uint32_t cycle_tests_between = 0;
    vfslam_edge_status es;
    (void)state;
    for (k = 0; k < g->node_count; ++k) {
        uint32_t tested_before = slam->cycle_test_edges;
        int solved = 0;
        vfslam_solve_stats st;
        assert_code(vfslam_add_keyframe(slam, g->ids[k], 0.1 * (double)k), VFSLAM_OK);
        for (; e < g->edge_count && newer_of(g, &g->edges[e]) == k; ++e) {
            vfslam_edge edge = g->edges[e];
            if (target == UINT32_MAX && is_closure(g, &edge)) {
                target = vfslam_edge_count(slam);
                edge.dx += 0.5;
            }
            assert_code(vfslam_add_edge(slam, &edge), VFSLAM_OK);
        }
        assert_code(vfslam_update(slam, &solved, &st), VFSLAM_OK);
        if (!solved || target == UINT32_MAX) continue;
        assert_code(vfslam_get_edge_status(slam, target, &es), VFSLAM_OK);
        if (rejected_at == UINT32_MAX && es.verdict == VFSLAM_VERDICT_REJECTED_CHI2) rejected_at = k;
        if (rejected_at != UINT32_MAX && k > rejected_at && back_at == UINT32_MAX) {
            int whole_graph = slam->cycle_test_edges != tested_before;
            if (es.verdict == VFSLAM_VERDICT_READMITTED || es.verdict == VFSLAM_VERDICT_ACCEPTED) {
                assert_false(whole_graph); /* the update's own re-examination, not the whole-graph test */
                back_at = k;
            }
            cycle_tests_between += (uint32_t)whole_graph;
        }
    }
    if (rejected_at == UINT32_MAX || back_at == UINT32_MAX)
        fail_msg("the moved closure (edge %u): rejected at keyframe %u, back at %u", target, rejected_at, back_at);
    assert_int_equal(cycle_tests_between, 0);
    assert_true(back_at - rejected_at <= 20); /* the next whole-graph test came ~60 keyframes later */
    /* the batch solve of the same edges keeps it too */
    batch = vt_track(vt_make(&slam->limits, &slam->config));
    e = 0;
    for (k = 0; k < g->node_count; ++k) assert_code(vfslam_add_keyframe(batch, g->ids[k], 0.1 * (double)k), VFSLAM_OK);
    for (e = 0; e < g->edge_count; ++e) {
        vfslam_edge edge = g->edges[e];
        if (vfslam_edge_count(batch) == target) edge.dx += 0.5;
        assert_code(vfslam_add_edge(batch, &edge), VFSLAM_OK);
    }
    assert_code(vfslam_solve(batch, NULL), VFSLAM_OK);
    assert_code(vfslam_get_edge_status(batch, target, &es), VFSLAM_OK);
    assert_true(es.verdict == VFSLAM_VERDICT_ACCEPTED || es.verdict == VFSLAM_VERDICT_READMITTED);
    vt_release(batch);
    vt_release(slam);
}

/* A stream with false closures through the QR backend: its polish hands R (R'R = H) to the
 * innovation test at every update, the Cholesky polish its factor of H; after every solving update
 * both have the same verdict on every edge, and the last solve the same chi2. */
static void test_qr_stream_judges_as_cholesky(void **state)
{
    vfslam_sim_graph g;
    vfslam_t *slam[2];
    stream s[2];
    uint32_t k, e, rejected = 0, updates = 0;
    int lin;
    vfslam_solve_stats st[2];
    double chi2[2] = {NAN, NAN};
    (void)state;
    generate_city(&g, 600, 4, 12, 0.1);
    for (lin = 0; lin < 2; ++lin) {
        vfslam_limits lim = vfslam_sim_limits(&g);
        vfslam_config cfg;
        vfslam_config_default(&cfg);
        cfg.linear_solver = lin == 0 ? VFSLAM_LINEAR_QR : VFSLAM_LINEAR_CHOLESKY;
        slam[lin] = vt_track(vt_make(&lim, &cfg));
        stream_init(&s[lin], &g);
    }
    for (k = 0; k < g.node_count; ++k) {
        int solved[2] = {0, 0};
        for (lin = 0; lin < 2; ++lin) {
            (void)stream_next(&s[lin], slam[lin], 0);
            assert_code(vfslam_update(slam[lin], &solved[lin], &st[lin]), VFSLAM_OK);
        }
        assert_int_equal(solved[0], solved[1]);
        if (!solved[0]) continue;
        ++updates;
        chi2[0] = st[0].chi2_final;
        chi2[1] = st[1].chi2_final;
        for (e = 0; e < vfslam_edge_count(slam[0]); ++e) {
            vfslam_edge_status a, b;
            assert_code(vfslam_get_edge_status(slam[0], e, &a), VFSLAM_OK);
            assert_code(vfslam_get_edge_status(slam[1], e, &b), VFSLAM_OK);
            if (a.verdict != b.verdict)
                fail_msg("keyframe %u, edge %u: QR verdict %d, Cholesky %d", k, e, (int)a.verdict, (int)b.verdict);
        }
    }
    for (e = 0; e < vfslam_edge_count(slam[0]); ++e) {
        vfslam_edge_status a;
        assert_code(vfslam_get_edge_status(slam[0], e, &a), VFSLAM_OK);
        rejected += a.verdict == VFSLAM_VERDICT_REJECTED_CYCLE || a.verdict == VFSLAM_VERDICT_REJECTED_CHI2;
    }
    assert_true(updates > 20);
    assert_true(rejected > 0);
    assert_rel(chi2[0], chi2[1], 1e-9, "last solve's chi2, QR against Cholesky");
    vt_release(slam[0]);
    vt_release(slam[1]);
    vfslam_sim_free(&g);
}

/*
 * REGRESSION shortcut_after_unconnected_keyframes (found by fuzz_api_sequence): keyframes 3 and 4
 * are joined to each other only, so a solve covers 1-2 and leaves 3-4 out.  Two new edges then
 * give 3 and 4 poses (2->3, and the closure 2->4), each bringing a keyframe a pose, so
 * vfslam_update's shortcut composed them onto the old optimum and called it solved: the edge 3->4
 * kept no verdict and its residual was ignored.  The update must solve the whole graph.
 */
static void test_update_after_unconnected_keyframes_solves(void **state)
{
    vfslam_limits lim = {10, 10, 0, 0, 0};
    vfslam_t *slam = vt_track(vt_make(&lim, NULL)), *batch = vt_track(vt_make(&lim, NULL));
    const int64_t from[4] = {1, 3, 2, 2}, to[4] = {2, 4, 3, 4};
    const double dx[4] = {1.0, 1.0, 1.0, 2.5};
    vfslam_solve_stats st;
    uint32_t k;
    int solved = 0;
    (void)state;
    for (k = 1; k <= 4; ++k) {
        assert_code(vfslam_add_keyframe(slam, (int64_t)k, 0.1 * k), VFSLAM_OK);
        assert_code(vfslam_add_keyframe(batch, (int64_t)k, 0.1 * k), VFSLAM_OK);
    }
    for (k = 0; k < 4; ++k) {
        vfslam_edge e = vt_edge(from[k], to[k], dx[k], 0.0, 0.0);
        assert_code(vfslam_add_edge(batch, &e), VFSLAM_OK);
        assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
        if (k == 1) {
            assert_code(vfslam_solve(slam, &st), VFSLAM_OK);
            assert_int_equal(st.nodes_unconnected, 2);
        }
    }
    assert_code(vfslam_update(slam, &solved, &st), VFSLAM_OK);
    assert_true(solved);
    assert_code(vfslam_solve(batch, NULL), VFSLAM_OK);
    for (k = 0; k < 4; ++k) {
        vfslam_edge_status es;
        assert_code(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
        assert_true(es.verdict != VFSLAM_VERDICT_UNCHECKED);
    }
    for (k = 1; k <= 4; ++k) {
        vfslam_pose a, b;
        vfslam_pose_source src;
        assert_code(vfslam_get_pose(slam, (int64_t)k, &a, &src), VFSLAM_OK);
        assert_int_equal(src, VFSLAM_POSE_SOLVED);
        assert_code(vfslam_get_pose(batch, (int64_t)k, &b, NULL), VFSLAM_OK);
        assert_true(fabs(a.x - b.x) < 1e-9 && fabs(a.y - b.y) < 1e-9 && fabs(wrap(a.theta - b.theta)) < 1e-9);
    }
    vt_release(batch);
    vt_release(slam);
}

static vfslam_t *batch_solve_gps(const vfslam_sim_graph *g, vfslam_solve_stats *st)
{
    vfslam_limits lim = vfslam_sim_limits(g);
    vfslam_t *slam = vt_track(vt_make(&lim, NULL));
    uint32_t k;
    for (k = 0; k < g->node_count; ++k)
        assert_code(vfslam_add_keyframe(slam, g->ids[k], 0.1 * k), VFSLAM_OK);
    for (k = 0; k < g->edge_count; ++k) assert_code(vfslam_add_edge(slam, &g->edges[k]), VFSLAM_OK);
    for (k = 0; k < g->gps_count; ++k)
        assert_code(vfslam_add_gps_local(slam, g->gps[k].node_id, g->gps[k].east_m,
                                         g->gps[k].north_m, g->gps[k].std_m),
                    VFSLAM_OK);
    assert_code(vfslam_solve(slam, st), VFSLAM_OK);
    return slam;
}

static void test_gps_interleaved(void **state)
{
    vfslam_t *slam = stream_handle(&g_gps_city, VFSLAM_POLICY_LOOP_CLOSURE, 10, 20.0);
    const vfslam_sim_graph *g = &g_gps_city;
    vfslam_solve_stats st, fs, bs;
    vfslam_t *batch;
    stream s;
    snapshot snap;
    uint32_t k, solves = 0, georeferenced = 0;
    (void)state;
    assert_true(g->gps_count == CITY_KEYFRAMES / 10);
    stream_init(&s, g);
    for (k = 0; k < g->node_count; ++k) {
        int solved = 0;
        if (k + 1 < g->node_count) {
            /* a fix for the next keyframe, one step early: refused, nothing changes */
            take(slam, g, &snap);
            assert_code(vfslam_add_gps_local(slam, g->ids[k + 1], 1.0, 2.0, 1.5),
                        VFSLAM_ERR_UNKNOWN_NODE);
            assert_unchanged(slam, g, &snap);
        }
        (void)stream_next(&s, slam, 1);
        assert_int_equal(vfslam_gps_count(slam), s.next_gps);
        assert_code(vfslam_update(slam, &solved, &st), VFSLAM_OK);
        if (solved) {
            assert_int_equal(st.gps_fixes, vfslam_gps_count(slam));
            georeferenced += (uint32_t)(st.georeferenced != 0);
            ++solves;
        }
    }
    assert_int_equal(vfslam_gps_count(slam), g->gps_count);
    assert_true(solves > 10);
    assert_true(georeferenced > 0); /* the fixes are used as they arrive */
    /* a local-frame handle refuses geodetic fixes */
    take(slam, g, &snap);
    assert_code(vfslam_add_gps(slam, g->ids[0], 48.0, 2.0, 1.5), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_unchanged(slam, g, &snap);
    /* the stream (fixes interleaved) and the batch (fixes last) solve the same problem */
    assert_code(vfslam_solve(slam, &fs), VFSLAM_OK);
    batch = batch_solve_gps(g, &bs);
    assert_int_equal(fs.georeferenced, 1);
    assert_int_equal(bs.georeferenced, 1);
    assert_same_poses(slam, batch, g, 1e-6);
    assert_rel(fs.chi2_final, bs.chi2_final, 1e-6, "final chi2 with GPS vs batch");
    vt_release(batch);
    vt_release(slam);
}

/* --- failed solves -------------------------------------------------------------------------- */

/* Stream the first `upto` keyframes of the city with the loop-closure policy; returns the handle
 * with a solution (the last keyframe brought a closure and was solved). */
static vfslam_t *stream_until_solved(uint32_t upto, stream *s)
{
    vfslam_t *slam = stream_handle(&g_city, VFSLAM_POLICY_LOOP_CLOSURE, 10, 20.0);
    uint32_t k;
    int solved = 0;
    stream_init(s, &g_city);
    for (k = 0; k < upto || !solved; ++k) {
        (void)stream_next(s, slam, 0);
        assert_code(vfslam_update(slam, &solved, NULL), VFSLAM_OK);
    }
    return slam;
}

static void test_disconnected_keeps_last_poses(void **state)
{
    stream s;
    vfslam_t *slam = stream_until_solved(150, &s);
    snapshot before;
    vfslam_pose p;
    vfslam_pose_source src;
    vfslam_edge e;
    vfslam_solve_stats st;
    uint32_t k, n;
    int solved = -1;
    (void)state;
    take(slam, &g_city, &before);
    n = before.nodes;
    for (k = 0; k < n; ++k) assert_int_equal(before.src[k], VFSLAM_POSE_SOLVED);
    /* a keyframe without any edge, then a closure that makes the policy solve */
    assert_code(vfslam_add_keyframe(slam, 1, 99.0), VFSLAM_OK);
    memset(&e, 0, sizeof e);
    vt_diag_info(e.information, 400, 400, 1e4);
    e.from_id = g_city.ids[0];
    e.to_id = g_city.ids[n - 1];
    {
        vfslam_pose a = before.pose[0], b = before.pose[n - 1];
        double c = cos(a.theta), sn = sin(a.theta);
        e.dx = c * (b.x - a.x) + sn * (b.y - a.y);
        e.dy = -sn * (b.x - a.x) + c * (b.y - a.y);
        e.dtheta = wrap(b.theta - a.theta);
    }
    e.sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
    assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
    assert_int_equal(vfslam_solve_due(slam), 1);
    /* issue 17: the lone keyframe does not stop the stream: the update solves the rest */
    assert_code(vfslam_update(slam, &solved, &st), VFSLAM_OK);
    assert_int_equal(solved, 1);
    assert_int_equal(st.nodes_unconnected, 1);
    for (k = 0; k < n; ++k) {
        assert_code(vfslam_get_pose(slam, g_city.ids[k], &p, &src), VFSLAM_OK);
        assert_int_equal(src, VFSLAM_POSE_SOLVED);
    }
    assert_code(vfslam_get_pose(slam, 1, &p, &src), VFSLAM_ERR_NO_SOLUTION);
    assert_int_equal(src, VFSLAM_POSE_NONE);
    assert_int_equal(vfslam_solve_due(slam), 0);
    assert_code(vfslam_solve(slam, NULL), VFSLAM_OK);
    /* connect it: the next update solves everything */
    e.from_id = g_city.ids[n - 1];
    e.to_id = 1;
    e.dx = 1.0;
    e.dy = e.dtheta = 0.0;
    e.sensor = VFSLAM_SENSOR_ODOMETRY;
    assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
    assert_code(vfslam_get_pose(slam, 1, &p, &src), VFSLAM_OK);
    assert_int_equal(src, VFSLAM_POSE_PROPAGATED);
    assert_code(vfslam_solve(slam, &st), VFSLAM_OK);
    assert_int_equal(st.nodes_unconnected, 0);
    assert_int_equal(st.nodes, n + 1);
    assert_code(vfslam_get_pose(slam, 1, &p, &src), VFSLAM_OK);
    assert_int_equal(src, VFSLAM_POSE_SOLVED);
    vt_release(slam);
}

/* A clock the test owns (config.clock_ms): every reading advances it by *step ms, so what the
 * solve measures, and so where the budget cuts, is the same on every machine. */
static double ticking_clock(void *user)
{
    double *t = user;
    t[0] += t[1];
    return t[0];
}

/*
 * Issue 17: a time budget smaller than a solve.  On the caller's clock (each reading 0.25 ms
 * later) a 1 ms budget cannot hold a whole polish: updates are cut (stats.budget_cut), each leaves
 * the solve due, every keyframe always has a pose, and updates alone (no vfslam_solve) bring the
 * stream to the batch optimum.
 */
static void test_budget_smaller_than_a_solve_still_converges(void **state)
{
    const vfslam_sim_graph *g = &g_city;
    vfslam_limits lim = vfslam_sim_limits(g);
    vfslam_config cfg;
    vfslam_t *slam, *batch;
    vfslam_solve_stats st, bs;
    double clock[2] = {0.0, 0.25}, chi2, worst = 0.0;
    stream s;
    uint32_t k, cuts = 0, solves = 0, extra = 0, i;
    int solved;
    (void)state;
    vfslam_config_default(&cfg);
    cfg.policy = VFSLAM_POLICY_TIME_BUDGET;
    cfg.policy_budget_ms = 1.0;
    cfg.clock_ms = ticking_clock;
    cfg.clock_user = clock;
    slam = vt_track(vt_make(&lim, &cfg));
    stream_init(&s, g);
    for (k = 0; k < g->node_count; ++k) {
        (void)stream_next(&s, slam, 0);
        assert_code(vfslam_update(slam, &solved, &st), VFSLAM_OK);
        if (!solved) continue;
        ++solves;
        cuts += st.budget_cut != 0;
        if (st.budget_cut) assert_int_equal(vfslam_solve_due(slam), 1);
        /* the times are the caller's clock's */
        assert_true(st.ms_total == floor(st.ms_total / 0.25) * 0.25);
        for (i = 0; i <= k; ++i) {
            vfslam_pose p;
            assert_code(vfslam_get_pose(slam, g->ids[i], &p, NULL), VFSLAM_OK);
        }
    }
    assert_true(solves > 0);
    assert_true(cuts > 0); /* the budget did bind */
    assert_true(extra > 0 || vfslam_solve_due(slam) == 0);
    /* the robot stops; the updates it keeps calling finish the work */
    while (vfslam_solve_due(slam) && extra < 1000) {
        assert_code(vfslam_update(slam, &solved, &st), VFSLAM_OK);
        assert_int_equal(solved, 1);
        ++extra;
    }
    assert_int_equal(vfslam_solve_due(slam), 0);
    batch = batch_solve(g, &bs);
    assert_code(vfslam_chi2(slam, &chi2), VFSLAM_OK);
    assert_rel(chi2, bs.chi2_final, 1e-6, "budgeted stream's chi2 vs batch");
    /* the keyframes after the last closure are composed by odometry on the optimum (PROPAGATED),
     * which is the optimum too */
    for (i = 0; i < g->node_count; ++i) {
        vfslam_pose a, b;
        assert_code(vfslam_get_pose(slam, g->ids[i], &a, NULL), VFSLAM_OK);
        assert_code(vfslam_get_pose(batch, g->ids[i], &b, NULL), VFSLAM_OK);
        worst = fmax(worst, fmax(hypot(a.x - b.x, a.y - b.y), fabs(wrap(a.theta - b.theta))));
    }
    /* both stop Gauss-Newton at a 1e-6 relative decrease of chi2: the poses agree to what that
     * leaves in the flattest direction of the objective */
    if (!(worst < 1e-3)) fail_msg("budgeted stream's poses differ from batch by %.3g", worst);
    vt_release(batch);
    vt_release(slam);
}

/*
 * Issue 17: one rejected edge must not brick the stream.  The odometry edge of keyframe 150 (its
 * only edge to the past) comes with a NaN and is refused; keyframe 150 stays unconnected.  Every
 * later update still solves (everything but keyframe 150: the next keyframe's odometry goes
 * from 150, so the edge after it is refused too until the chain is tied back by a closure), and
 * the final solve equals a batch solve of the same accepted edges to 1e-9.
 */
static void test_rejected_edge_does_not_stop_the_stream(void **state)
{
    const vfslam_sim_graph *g = &g_city;
    vfslam_t *slam = stream_handle(g, VFSLAM_POLICY_LOOP_CLOSURE, 10, 20.0);
    vfslam_limits lim = vfslam_sim_limits(g);
    vfslam_t *batch = vt_track(vt_make(&lim, NULL));
    const uint32_t lost = 150;
    uint32_t k, e = 0, solves = 0, failures = 0, i;
    vfslam_solve_stats st, bt;
    (void)state;
    for (k = 0; k < g->node_count; ++k) {
        int solved = 0, rc;
        assert_code(vfslam_add_keyframe(slam, g->ids[k], 0.1 * k), VFSLAM_OK);
        assert_code(vfslam_add_keyframe(batch, g->ids[k], 0.1 * k), VFSLAM_OK);
        for (; e < g->edge_count && newer_of(g, &g->edges[e]) == k; ++e) {
            vfslam_edge edge = g->edges[e];
            if (k == lost && !is_closure(g, &edge)) {
                edge.dx = NAN;
                assert_code(vfslam_add_edge(slam, &edge), VFSLAM_ERR_NOT_FINITE);
                continue;
            }
            assert_code(vfslam_add_edge(slam, &edge), VFSLAM_OK);
            assert_code(vfslam_add_edge(batch, &edge), VFSLAM_OK);
        }
        rc = vfslam_update(slam, &solved, &st);
        if (rc != VFSLAM_OK) ++failures;
        if (!solved) continue;
        ++solves;
        /* every keyframe an edge ties to the first has its solved pose; the rest none */
        for (i = 0; i <= k; ++i) {
            vfslam_pose p;
            vfslam_pose_source src;
            int prc = vfslam_get_pose(slam, g->ids[i], &p, &src);
            if (prc == VFSLAM_OK) assert_int_equal(src, VFSLAM_POSE_SOLVED);
            else assert_int_equal(src, VFSLAM_POSE_NONE);
        }
    }
    assert_int_equal(failures, 0);
    assert_true(solves > 20);
    assert_code(vfslam_solve(slam, &st), VFSLAM_OK);
    assert_code(vfslam_solve(batch, &bt), VFSLAM_OK);
    assert_int_equal(st.nodes_unconnected, bt.nodes_unconnected);
    assert_rel(st.chi2_final, bt.chi2_final, 1e-9, "chi2 after a rejected edge vs batch");
    for (i = 0; i < g->node_count; ++i) {
        vfslam_pose a, b;
        vfslam_pose_source sa, sb;
        int ra = vfslam_get_pose(slam, g->ids[i], &a, &sa), rb = vfslam_get_pose(batch, g->ids[i], &b, &sb);
        assert_int_equal(ra, rb);
        assert_int_equal(sa, sb);
        if (ra == VFSLAM_OK)
            assert_true(fabs(a.x - b.x) < 1e-9 && fabs(a.y - b.y) < 1e-9 && fabs(wrap(a.theta - b.theta)) < 1e-9);
    }
    vt_release(batch);
    vt_release(slam);
}

/*
 * CSparse cannot allocate: the n-th heap allocation of the solve fails, for every n up to the
 * number the solve makes.  Each such solve returns an error and changes no pose; the first that
 * needs no failing allocation succeeds.
 */
static void test_out_of_memory_keeps_last_poses(void **state)
{
    stream s;
    vfslam_t *slam;
    snapshot before;
    long n;
    uint32_t k, oom = 0, other = 0;
    int rc = VFSLAM_ERR_OUT_OF_MEMORY, solved = 0, other_code = 0;
    (void)state;
    slam = stream_until_solved(100, &s);
    /* more keyframes up to the next closure */
    for (k = 0; vfslam_solve_due(slam) == 0; ++k) (void)stream_next(&s, slam, 0);
    take(slam, &g_city, &before);
    for (n = 0; n < 100000 && rc != VFSLAM_OK; ++n) {
        vt_alloc_arm((unsigned long)n + 1, 1); /* n succeed, then every one fails */
        rc = vfslam_update(slam, &solved, NULL);
        vt_alloc_disarm();
        if (rc == VFSLAM_OK) {
            /* only when nothing failed */
            assert_int_equal(vt_alloc_failed(), 0);
            assert_int_equal(solved, 1);
            break;
        }
        assert_true(vt_alloc_failed() > 0);
        assert_int_equal(solved, 0);
        if (rc == VFSLAM_ERR_OUT_OF_MEMORY) {
            ++oom;
        } else {
            ++other;
            other_code = rc;
            if (getenv("VT_VERBOSE"))
                fprintf(stderr, "allocation %ld failed: %s: %s\n", n, vfslam_strerror(rc),
                        vfslam_last_error(slam));
        }
        assert_unchanged(slam, &g_city, &before);
    }
    assert_code(rc, VFSLAM_OK);
    assert_true(n > 3); /* the solve did allocate */
    if (other != 0)
        fail_msg("%u of %ld failed allocations reported as %s, not out of memory", other, n,
                 vfslam_strerror(other_code));
    assert_int_equal(oom, (uint32_t)n);
    vt_release(slam);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_teardown(test_on_demand_never_fires, teardown),
        cmocka_unit_test_teardown(test_every_n_fires_every_n, teardown),
        cmocka_unit_test_teardown(test_loop_closure_fires_on_closures, teardown),
        cmocka_unit_test_teardown(test_budget_fires_on_closures, teardown),
        cmocka_unit_test_teardown(test_due_follows_closures, teardown),
        cmocka_unit_test_teardown(test_propagated_pose_is_odometry, teardown),
        cmocka_unit_test_teardown(test_warm_starts_reach_batch, teardown),
        cmocka_unit_test_teardown(test_last_streaming_solve_is_batch, teardown),
        cmocka_unit_test_teardown(test_false_closures_stream_to_batch, teardown),
        cmocka_unit_test_teardown(test_every_update_is_the_batch_solve, teardown),
        cmocka_unit_test_teardown(test_early_closure_held_and_retried, teardown),
        cmocka_unit_test_teardown(test_gps_interleaved, teardown),
        cmocka_unit_test_teardown(test_rejected_closure_reexamined_between_cycle_tests, teardown),
        cmocka_unit_test_teardown(test_qr_stream_judges_as_cholesky, teardown),
        cmocka_unit_test_teardown(test_update_after_unconnected_keyframes_solves, teardown),
        cmocka_unit_test_teardown(test_disconnected_keeps_last_poses, teardown),
        cmocka_unit_test_teardown(test_rejected_edge_does_not_stop_the_stream, teardown),
        cmocka_unit_test_teardown(test_budget_smaller_than_a_solve_still_converges, teardown),
        cmocka_unit_test_teardown(test_out_of_memory_keeps_last_poses, teardown),
    };
    return vt_run_group_tests(tests, group_setup, group_teardown);
}
