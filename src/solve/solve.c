/* vfslam_solve(): checks, the method's pipeline, and committing the result (or nothing). */
#include <math.h>
#include <string.h>

#include "core/heap.h"
#include "core/se2.h"
#include "outliers/outliers.h"
#include "post/post.h"
#include "solve/certify.h"
#include "solve/component.h"
#include "solve/normal_equations.h"
#include "solve/robust.h"
#include "solve/solve.h"
#include "solve/stage.h"

/* §6 never disconnects the graph it is given: a guard, naming a node the accepted edges do not
 * reach (DISCONNECTED) should that ever fail. */
static int check_connected(const vfs_stage *S)
{
    const vfs_graph *G = S->graph;
    uint32_t n = G->node_count, reached, k;
    size_t mark = S->scratch->used;
    uint8_t *seen = vfs_scratch_alloc(S->scratch, n);
    if (!seen || (reached = vfs_reach_from_gauge(S, seen)) == 0) {
        S->scratch->used = mark;
        return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "connectivity: solve scratch exhausted");
    }
    S->scratch->used = mark;
    if (reached < n) {
        for (k = 0; k < n && seen[k]; ++k) {}
        return vfs_stage_fail(S, VFSLAM_ERR_DISCONNECTED,
                              "%u of %u nodes cannot be reached from the gauge node %lld, e.g. node %lld",
                              n - reached, n, (long long)G->node_ids[0], (long long)G->node_ids[k]);
    }
    return VFSLAM_OK;
}

/* The linear stage: the method's estimate, or the warm start from the previous solution `last`
 * when streaming allows it. */
static int initial_estimate(const vfs_stage *S, const vfslam_pose *last, vfslam_pose *pose,
                            vfslam_solve_stats *st, int warm)
{
    uint32_t k;
    if (warm) {
        for (k = 0; k < S->graph->node_count; ++k) pose[k] = last[k];
        /* the gauge: the previous solution has node 0 at the origin with heading 0 */
        return VFSLAM_OK;
    }
    return S->config->method == VFSLAM_METHOD_SEED ? vfs_solve_seed(S, pose, st)
                                                   : vfs_solve_decoupled(S, pose, st);
}

/*
 * Streaming warm start (DESIGN.md "Streaming"): the polish may start from the last solution, with
 * the keyframes added since placed by odometry, when that start is already good: the method is
 * full, every node has a pose, and the new edges fit it (their chi2 at most 10 per new edge
 * above the last solution's).  A long loop closed after much drift fails the test and gets the
 * decoupled estimate, which needs no initial guess.
 */
/* Edges a stream may add on §6 verdicts carried over before the whole-graph cycle test runs again:
 * a quarter of the graph it last ran on (at least 64), so its O(m) cost stays O(1) an edge. */
static uint32_t cycle_test_interval(uint32_t tested_edges)
{
    return tested_edges / 4 > 64 ? tested_edges / 4 : 64;
}

/* A vfslam_update() solve keeps the last §6 verdicts instead of running the cycle test */
static int verdicts_carry_over(const struct vfslam *slam)
{
    return slam->config.outliers == VFSLAM_OUTLIERS_REJECT && slam->cycle_tested &&
           slam->edge_count - slam->cycle_test_edges <= cycle_test_interval(slam->cycle_test_edges);
}

/* TIME_BUDGET: the whole-graph cycle test is due but did not fit the budget last time */
static int cycle_test_deferred(const struct vfslam *slam)
{
    return slam->config.policy == VFSLAM_POLICY_TIME_BUDGET &&
           slam->config.outliers == VFSLAM_OUTLIERS_REJECT && slam->cycle_tested &&
           slam->cycle_test_ms > slam->config.policy_budget_ms;
}

/* on the component C the solve covers: its poses from the handle are the start */
static int warm_start_allowed(const struct vfslam *slam, const vfs_component *C)
{
    const vfs_graph *G = &C->graph;
    uint32_t k;
    double chi2_now, allowance;
    if (!slam->has_solution || slam->config.method != VFSLAM_METHOD_FULL) return 0;
    /* with usable GPS the polish runs in east/north: start afresh */
    if (vfs_gps_usable(G, slam->config.gps_eps_m)) return 0;
    for (k = 0; k < G->node_count; ++k)
        if (C->last_source[k] == VFSLAM_POSE_NONE) return 0;
    /* over the edges the last solution was fitted to and the new ones: an edge that solve
     * rejected is no part of it (counting a false closure's residual would refuse every warm
     * start after the first rejection) */
    chi2_now = 0.0;
    for (k = 0; k < G->edge_count; ++k) {
        uint32_t e = vfs_component_edge(C, k);
        vfslam_verdict v = e < slam->solved_edges ? slam->checks[e].verdict : VFSLAM_VERDICT_UNCHECKED;
        if (!vfs_verdict_rejected(v))
            chi2_now += vfs_edge_chi2(&G->edges[k], C->last);
    }
    /* 10 per new edge above the last optimum, or plainly within what noise explains
     * (3x the degrees of freedom + 100: the second-start test's bound) */
    allowance = 10.0 * (double)(slam->edge_count - slam->solved_edges);
    return isfinite(chi2_now) &&
           (chi2_now <= slam->last_stats.chi2_final + allowance ||
            chi2_now <= 3.0 * fmax(3.0 * G->edge_count - 3.0 * (G->node_count - 1.0), 1.0) + 100.0);
}

/*
 * §5 beyond the paper: the similarity from the local frame to GPS east/north.  Decoupled and full
 * solved in east/north already (st->georeferenced): the local frame is then the one that puts the
 * gauge node at the origin with heading 0, and the map is moved into it.  The seed method solved
 * in the gauge frame with its own scale: fit a similarity (scale, rotation, offset) to the fixes.
 */
static int georeference(const vfs_stage *S, vfslam_pose *pose, vfslam_solve_stats *st, vfs_georef *T)
{
    uint32_t k;
    if (st->georeferenced) {
        vfslam_pose to_local = vfs_se2_inverse(pose[0]);
        T->scale = 1.0;
        T->rotation = pose[0].theta;
        T->east = pose[0].x;
        T->north = pose[0].y;
        for (k = 0; k < S->graph->node_count; ++k) pose[k] = vfs_se2_compose(to_local, pose[k]);
        pose[0].x = pose[0].y = pose[0].theta = 0.0; /* exactly, not to rounding */
        return VFSLAM_OK;
    }
    if (vfs_gps_usable(S->graph, S->config->gps_eps_m) &&
        vfs_fit_georef(S->graph, S->config->gps_eps_m, pose, 1, T) == VFSLAM_OK) st->georeferenced = 1;
    return VFSLAM_OK;
}

/*
 * The certificate (DESIGN.md "Certificate"), on the final map in the local frame.  RESTART then
 * polishes the g2o objective once more from the chordal estimate and keeps the lower chi2; not
 * when GPS was part of the polish's objective (that polish works in east/north, this map is local).
 */
static int certify_solution(const vfs_stage *S, vfslam_pose *pose, vfslam_solve_stats *st)
{
    uint32_t n = S->graph->node_count;
    double t0 = vfs_now_ms(S->config);
    vfslam_pose *chordal = vfs_stage_alloc(S, sizeof(vfslam_pose) * n);
    int rc;
    if (!chordal) return vfs_stage_fail(S, VFSLAM_ERR_OUT_OF_MEMORY, "certificate: no memory");
    rc = vfs_certify(S, pose, chordal, &st->certificate);
    if (rc == VFSLAM_OK && S->config->certify == VFSLAM_CERTIFY_RESTART &&
        S->config->method == VFSLAM_METHOD_FULL && !st->georeferenced) {
        vfslam_solve_stats alt = *st;
        size_t mark = S->scratch->used;
        rc = vfs_polish(S, chordal, &alt, NULL);
        S->scratch->used = mark;
        if (rc == VFSLAM_OK) {
            double chi2_restart = vfs_chi2_of(S->graph, chordal);
            st->certificate.chi2_restart = chi2_restart;
            if (chi2_restart < vfs_chi2_of(S->graph, pose)) {
                memcpy(pose, chordal, sizeof(vfslam_pose) * n);
                st->iterations += alt.iterations;
            }
        } else if (!vfs_resource_error(rc)) {
            rc = VFSLAM_OK; /* a restart that fails only means it is no better: keep the map */
        }
    }
    vfs_stage_free(S, chordal, sizeof(vfslam_pose) * n);
    st->ms_certify = vfs_now_ms(S->config) - t0;
    return rc;
}

/*
 * Gauss-Newton is local.  When the polished objective is still far above what the noise explains
 * (more than 3x its degrees of freedom, plus 100), the decoupled start was in the wrong basin:
 * seen on long odometry-only drives with GPS, where the heading drift passes pi before the fixes
 * pull it back.  Polish once more from the seed method's estimate (a different linear start with
 * GPS in its equations) and keep whichever ends lower.  Never triggered on well-posed graphs, so
 * it costs nothing there.
 */
static int second_start_due(const vfs_stage *S, const vfslam_pose *pose, int gauge)
{
    uint32_t n = S->graph->node_count, m = vfs_graph_used_count(S->graph);
    double f = vfs_polish_objective(S->graph, pose, gauge), dof;
    dof = 3.0 * m + (gauge ? 0.0 : 2.0 * S->graph->gps_count) - 3.0 * (double)(gauge ? n - 1 : n);
    return f > 3.0 * fmax(dof, 1.0) + 100.0;
}

static int second_start(const vfs_stage *S, vfslam_pose *pose, vfslam_solve_stats *st, vfs_budget *budget)
{
    uint32_t n = S->graph->node_count, k;
    int gauge = !st->georeferenced, rc;
    double f = vfs_polish_objective(S->graph, pose, gauge), f_alt;
    size_t mark = S->scratch->used, alt_mark;
    vfslam_solve_stats alt_st;
    vfslam_pose *alt;
    if (!second_start_due(S, pose, gauge)) return VFSLAM_OK;
    alt = vfs_scratch_alloc(S->scratch, sizeof(vfslam_pose) * n);
    if (!alt) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "second start: solve scratch exhausted");
    alt_mark = S->scratch->used;
    alt_st = *st;
    rc = vfs_solve_seed(S, alt, &alt_st);
    if (rc == VFSLAM_OK && !gauge) {
        /* the seed solved in the gauge frame with its own scale: move it into east/north */
        vfs_georef T;
        rc = vfs_fit_georef(S->graph, S->config->gps_eps_m, alt, 1, &T);
        for (k = 0; rc == VFSLAM_OK && k < n; ++k) alt[k] = vfs_georef_apply(&T, alt[k]);
    }
    /* the seed's systems are dead: the polish gets the scratch above the second start's poses */
    S->scratch->used = alt_mark;
    if (budget) budget->objective = NAN; /* a start of its own */
    if (rc == VFSLAM_OK) rc = vfs_polish(S, alt, &alt_st, budget);
    /* A resource failure is the solve's failure: the answer must not depend on whether memory
     * was there.  Any other failure of the second start (its linear system rank-deficient, its
     * polish diverging) only means that start is no better: keep the first. */
    if (vfs_resource_error(rc)) {
        S->scratch->used = mark;
        return rc;
    }
    vfs_stage_clear_error(S);
    if (rc == VFSLAM_OK && (f_alt = vfs_polish_objective(S->graph, alt, gauge)) < f) {
        memcpy(pose, alt, sizeof(vfslam_pose) * n);
        st->iterations = alt_st.iterations;
    }
    S->scratch->used = mark;
    return VFSLAM_OK;
}

/* The last solve's §6 verdicts on the edges it judged, into the component's active flags and
 * checks (the others keep theirs: accepted, for the chi2 test to judge). */
static int carry_verdicts_over(const vfs_stage *S, const struct vfslam *slam, const vfs_component *C,
                               uint8_t *active, vfs_check *checks, uint8_t *carried)
{
    uint32_t k;
    for (k = 0; k < C->graph.edge_count; ++k) {
        uint32_t e = vfs_component_edge(C, k);
        if (e >= slam->solved_edges || slam->checks[e].verdict == VFSLAM_VERDICT_UNCHECKED) continue;
        carried[k] = 1;
        checks[k] = slam->checks[e];
        active[k] = checks[k].verdict == VFSLAM_VERDICT_ACCEPTED ||
                    checks[k].verdict == VFSLAM_VERDICT_READMITTED;
    }
    /* the edges added since keep no verdict; the odometry among them is the trusted backbone */
    return vfs_outliers_mark_backbone(S, checks, carried);
}

/* Rounds of polish and recheck at most: the first may run the robust polish, each later one
 * follows a change of the accepted set. */
#define VFS_RECHECK_ROUNDS 4
/* Gauss-Newton iterations before the global test decides whether the robust polish is due */
#define VFS_PROBE_ITERATIONS 3

/* A §6 candidate for the robust polish: what the cycle test did not mark as backbone, and of the
 * edges added since it ran, those that are not odometry between consecutive keyframes. */
static int robust_candidate(const vfs_graph *G, const vfs_check *c, uint32_t k)
{
    const vfs_edge_rec *E = &G->edges[k];
    if (!vfs_outlier_candidate(c)) return 0;
    if (c->verdict != VFSLAM_VERDICT_UNCHECKED || c->paths > 0) return 1;
    return E->sensor == VFSLAM_SENSOR_LOOP_CLOSURE || (E->to != E->from + 1 && E->from != E->to + 1);
}

/* pose := the better polished of two starts on the accepted set: pose itself and the linear
 * stage's estimate (chi2 of the used edges) */
static int polish_both_starts(const vfs_stage *S, const vfs_component *C, vfslam_pose *pose,
                              vfslam_solve_stats *st)
{
    uint32_t n = S->graph->node_count;
    size_t mark = S->scratch->used;
    vfslam_pose *alt = vfs_scratch_alloc(S->scratch, sizeof(vfslam_pose) * n);
    int rc;
    size_t above;
    if (!alt) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "robust polish: scratch exhausted");
    above = S->scratch->used;
    /* each stage's systems are dead when it returns: the next one gets their scratch */
    rc = vfs_polish(S, pose, st, NULL);
    S->scratch->used = above;
    if (rc == VFSLAM_OK) rc = initial_estimate(S, C->last, alt, st, 0);
    S->scratch->used = above;
    if (rc == VFSLAM_OK) rc = vfs_polish(S, alt, st, NULL);
    if (rc == VFSLAM_OK && vfs_chi2_of(S->graph, alt) < vfs_chi2_of(S->graph, pose))
        memcpy(pose, alt, sizeof(vfslam_pose) * n);
    S->scratch->used = mark;
    return rc;
}

/* A proposal from §6's evidence against GNC's end: its inliers without the candidates the cycle
 * test rejected, solved from scratch by the linear method and polished (guess-free, so no fold
 * that a few false closures hold GNC in survives it), then every candidate within the TLS
 * threshold there; taken when its TLS cost is lower.  T: every edge in view. */
static int doubt_proposal(const vfs_stage *S, const vfs_stage *T, vfslam_pose *pose,
                          const uint8_t *candidate, const uint8_t *doubted, uint8_t *inlier,
                          vfslam_solve_stats *st)
{
    uint32_t n = S->graph->node_count, m = S->graph->edge_count, k, differs = 0;
    size_t mark = S->scratch->used;
    uint8_t *use = vfs_scratch_alloc(S->scratch, m ? m : 1), *seen = vfs_scratch_alloc(S->scratch, n);
    vfslam_pose *alt = vfs_scratch_alloc(S->scratch, sizeof(vfslam_pose) * n);
    vfs_graph G = *S->graph;
    vfs_stage P = *S;
    vfslam_solve_stats pst = *st;
    double c2 = S->config->outlier_chi2_reject;
    int rc;
    if (!use || !seen || !alt) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "robust polish: scratch exhausted");
    for (k = 0; k < m; ++k) {
        use[k] = !candidate[k] || (inlier[k] && !doubted[k]);
        differs += candidate[k] && inlier[k] && doubted[k];
    }
    G.active = use;
    P.graph = &G;
    if (differs == 0 || vfs_reach_from_gauge(&P, seen) != n) {
        S->scratch->used = mark;
        return VFSLAM_OK;
    }
    {
        size_t above = S->scratch->used;
        rc = initial_estimate(&P, NULL, alt, &pst, 0);
        S->scratch->used = above; /* the linear stage's systems are dead: the polish gets them */
    }
    if (rc == VFSLAM_OK) rc = vfs_polish(&P, alt, &pst, NULL);
    st->iterations = pst.iterations;
    if (vfs_resource_error(rc)) {
        S->scratch->used = mark;
        return rc;
    }
    vfs_stage_clear_error(S);
    if (rc == VFSLAM_OK && vfs_tls_cost(T->graph, alt, candidate, NULL, c2) < vfs_tls_cost(T->graph, pose, candidate, NULL, c2)) {
        memcpy(pose, alt, sizeof(vfslam_pose) * n);
        for (k = 0; k < m; ++k)
            if (candidate[k]) inlier[k] = vfs_edge_chi2(&S->graph->edges[k], pose) <= c2;
    }
    S->scratch->used = mark;
    return VFSLAM_OK;
}

/* GNC-TLS over every candidate, used or not (solve/robust.c), and its verdicts: returns how many
 * edges changed use, or a negative error */
static int robust_polish(const vfs_stage *S, vfslam_pose *pose, uint8_t *active, vfs_check *checks,
                         int gauge, vfslam_solve_stats *st)
{
    uint32_t m = S->graph->edge_count, k;
    vfs_graph G = *S->graph;
    vfs_stage T = *S;
    uint8_t *candidate = vfs_scratch_alloc(S->scratch, m), *inlier = vfs_scratch_alloc(S->scratch, m);
    uint8_t *doubted = vfs_scratch_alloc(S->scratch, m);
    int rc, changes = 0;
    if (!candidate || !inlier || !doubted)
        return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "robust polish: scratch exhausted");
    for (k = 0; k < m; ++k) {
        candidate[k] = (uint8_t)robust_candidate(S->graph, &checks[k], k);
        doubted[k] = checks[k].verdict == VFSLAM_VERDICT_REJECTED_CYCLE;
    }
    G.active = NULL;
    T.graph = &G;
    rc = vfs_robust_polish(&T, pose, candidate, doubted, inlier, gauge, st);
    if (rc != VFSLAM_OK) {
        if (vfs_resource_error(rc)) return rc;
        /* GNC could not go on (its weights left a keyframe undetermined): the robust polish is
         * a refinement, so its failure leaves the map and the cycle test's verdicts as they were */
        vfs_stage_clear_error(S);
        return 0;
    }
    rc = doubt_proposal(S, &T, pose, candidate, doubted, inlier, st);
    if (rc != VFSLAM_OK) return rc;
    for (k = 0; k < m; ++k) {
        vfs_check *c = &checks[k];
        if (!candidate[k] || inlier[k] == active[k]) continue;
        ++changes;
        active[k] = inlier[k];
        c->chi2 = (float)vfs_edge_chi2(&S->graph->edges[k], pose);
        c->robust = 1;
        c->components &= (uint8_t)~0x20u; /* no longer VFS_CHECK_KEPT */
        c->verdict = inlier[k] ? VFSLAM_VERDICT_READMITTED : VFSLAM_VERDICT_REJECTED_CHI2;
    }
    /* the graph must stay connected: restore what holds it together (cycle.c's guarantee) */
    return changes - (int)vfs_outliers_reconnect(S, active, checks);
}

/* Streaming: carried-over rejections re-examined at one update, round robin from *next, while
 * the test stays on its solves against the factor (VFS_INNOVATION_BY_SOLVES). */
#define VFS_REEXAMINE_PER_UPDATE 4

/* the innovation test (solve/robust.c) and its verdicts (outliers/recheck.c): how many edges
 * changed use, or a negative error.  reexamine_next (a streaming update's, or NULL): where the
 * round robin of re-examined rejections stands */
static int innovation_recheck(const vfs_stage *S, const vfslam_pose *pose, uint8_t *active,
                              vfs_check *checks, const uint8_t *carried, int gauge,
                              vfs_normal *factored, uint32_t *reexamine_next)
{
    uint32_t m = S->graph->edge_count, k, tests = 0, fresh = 0;
    float *dchi2 = vfs_scratch_alloc(S->scratch, sizeof(float) * (m ? m : 1));
    uint8_t *want = vfs_scratch_alloc(S->scratch, m ? m : 1);
    int rc;
    if (!dchi2 || !want) return vfs_stage_fail(S, VFSLAM_ERR_SCRATCH, "outlier test: scratch exhausted");
    for (k = 0; k < m; ++k) {
        int candidate = vfs_outlier_candidate(&checks[k]);
        tests += candidate ? 1u : 0u;
        /* the edges whose verdicts were carried over keep them (streaming): the new ones and
         * those a test of this solve changed are tested */
        want[k] = (uint8_t)(candidate && (!carried[k] || checks[k].robust));
        fresh += want[k];
    }
    /* a rejection carried over is judged again a few at a time, so that a closure the map could
     * not hold when it came is re-examined as the map grows, at every update and not only at the
     * whole-graph test (every quarter's growth): with R rejected, each within R / 4 updates */
    if (reexamine_next && m > 0) {
        uint32_t left = VFS_REEXAMINE_PER_UPDATE, scanned;
        k = *reexamine_next < m ? *reexamine_next : 0;
        for (scanned = 0; scanned < m && left > 0 && fresh < VFS_INNOVATION_BY_SOLVES; ++scanned) {
            if (!want[k] && carried[k] && vfs_outlier_candidate(&checks[k]) && vfs_verdict_rejected(checks[k].verdict)) {
                want[k] = 1;
                ++fresh;
                --left;
            }
            k = k + 1 < m ? k + 1 : 0;
        }
        *reexamine_next = k;
    }
    /* the leave-one-out identity holds at a least-squares optimum of the used edges: the full
     * method's; the linear methods' estimates are judged by e'Omega e as before */
    if (S->config->method != VFSLAM_METHOD_FULL) {
        vfs_normal_free(factored);
        return vfs_outliers_recheck(S, pose, NULL, active, checks);
    }
    rc = vfs_innovation_chi2(S, pose, active, fresh == tests ? NULL : want, gauge,
                             vfs_innovation_threshold(S->config->outlier_chi2_reject, tests),
                             factored, dchi2);
    if (rc != VFSLAM_OK) {
        if (vfs_resource_error(rc)) return rc;
        /* the covariance could not be formed (not expected: the polish factorised the same
         * edges): the verdicts stand, judged no further this solve */
        vfs_stage_clear_error(S);
        return 0;
    }
    return vfs_outliers_recheck(S, pose, dchi2, active, checks);
}

/* may_warm: a vfslam_update() solve (warm start, streaming shortcuts); carry_verdicts: it may also
 * keep the last solve's §6 verdicts instead of running the cycle test.  The stages run on C, the
 * gauge node's component (the whole graph, or a renumbered copy when some keyframes are not
 * connected); only the commit maps back to the handle's indices. */
static int solve_component(struct vfslam *slam, const vfs_stage *whole, const vfs_component *C,
                           vfslam_solve_stats *stats, int may_warm, int carry_verdicts)
{
    /* what the stages are given: the graph read-only, the settings, the scratch, the message, the
     * heap account (the whole graph's stage's, which holds the component's copy) */
    vfs_graph G = C->graph;
    vfs_stage S = *whole;
    vfslam_solve_stats st;
    vfslam_pose *pose;
    uint8_t *active, *carried, *saved_active;
    vfs_check *checks, *saved_checks;
    vfslam_pose *saved_pose;      /* the rounds' state of least truncated least-squares cost */
    int have_saved = 0;
    double saved_cost = 0.0, tls_c2 = 0.0;
    vfs_georef georef = {1.0, 0.0, 0.0, 0.0};
    vfs_budget budget;
    vfs_normal kept; /* the polish's factorisation, for the innovation test (vfs_budget.keep_factor) */
    double t0, t1;
    uint32_t n = G.node_count, m = G.edge_count, k;
    size_t pose_mark;
    int rc = VFSLAM_OK, warm, round, cycle_tested_now = 0;
    double cycle_ms = 0.0;

    S.graph = &G;
    budget.deadline_ms = 0.0;
    budget.iteration_ms = slam->budget_iteration_ms;
    budget.cut = 0;
    budget.probe_iterations = budget.probe_failed = 0;
    budget.keep_factor = NULL;
    budget.objective = NAN;
    budget.order = NULL;
    memset(&kept, 0, sizeof kept);
    memset(&st, 0, sizeof st);
    st.method = slam->config.method;
    st.nodes = slam->node_count;
    st.edges = slam->edge_count;
    st.gps_fixes = slam->gps_count;
    st.nodes_unconnected = C->unconnected;
    st.scale = 1.0;
    vfs_certificate_not_run(&st.certificate);
    t0 = vfs_now_ms(&slam->config);
    warm = may_warm && warm_start_allowed(slam, C);
    pose = vfs_scratch_alloc(&slam->scratch, sizeof(vfslam_pose) * n);
    active = vfs_scratch_alloc(&slam->scratch, m ? m : 1);
    checks = vfs_scratch_alloc(&slam->scratch, sizeof(vfs_check) * (m ? m : 1));
    carried = vfs_scratch_alloc(&slam->scratch, m ? m : 1);
    saved_pose = vfs_scratch_alloc(&slam->scratch, sizeof(vfslam_pose) * n);
    saved_active = vfs_scratch_alloc(&slam->scratch, m ? m : 1);
    saved_checks = vfs_scratch_alloc(&slam->scratch, sizeof(vfs_check) * (m ? m : 1));
    if (!pose || !active || !checks || !carried || !saved_pose || !saved_active || !saved_checks)
        return vfs_fail(slam, VFSLAM_ERR_SCRATCH, "solve scratch exhausted");
    for (k = 0; k < m; ++k) {
        active[k] = 1;
        carried[k] = 0;
        memset(&checks[k], 0, sizeof checks[k]);
        checks[k].verdict = VFSLAM_VERDICT_ACCEPTED;
        checks[k].innovation = (float)NAN; /* until the innovation test runs */
    }
    pose_mark = slam->scratch.used;
    if (n == 1) {
        /* one keyframe is its own gauge */
        pose[0].x = pose[0].y = pose[0].theta = 0.0;
        t1 = vfs_now_ms(&slam->config);
        goto commit;
    }
    if (carry_verdicts && !verdicts_carry_over(slam) && cycle_test_deferred(slam))
        st.cycle_test_deferred = 1;
    if (carry_verdicts && (verdicts_carry_over(slam) || st.cycle_test_deferred)) {
        /* streaming: the edges the last solve judged keep their verdicts; the ones added since
         * (and any the last solve did not cover) are judged by the chi2 test against this
         * solution (the cycle test is a whole-graph pass, too slow to repeat at every closure:
         * it runs again once the graph has grown by a quarter, and vfslam_solve() always
         * repeats it) */
        if (carry_verdicts_over(&S, slam, C, active, checks, carried) != VFSLAM_OK)
            return vfs_fail(slam, VFSLAM_ERR_SCRATCH, "outliers: solve scratch exhausted");
    } else if (slam->config.outliers == VFSLAM_OUTLIERS_REJECT) {
        /* under a time budget, with verdicts to fall back on, the test stops at the deadline */
        if (slam->config.policy == VFSLAM_POLICY_TIME_BUDGET && may_warm && carry_verdicts &&
            slam->cycle_tested) {
            S.deadline_ms = t0 + slam->config.policy_budget_ms;
            S.clock_ms = vfs_now_ms;
        }
        rc = vfs_outliers_cycle(&S, active, checks);
        S.deadline_ms = 0.0;
        slam->scratch.used = pose_mark;
        cycle_ms = vfs_now_ms(&slam->config) - t0;
        if (rc == VFS_DEADLINE_PASSED) {
            /* deferred: the last verdicts stand (the stopped test left every edge accepted), and
             * the time it took so far says it does not fit (cycle_test_deferred) until a
             * vfslam_solve runs it */
            if (carry_verdicts_over(&S, slam, C, active, checks, carried) != VFSLAM_OK)
                return vfs_fail(slam, VFSLAM_ERR_SCRATCH, "outliers: solve scratch exhausted");
            st.cycle_test_deferred = 1;
            slam->cycle_test_ms = cycle_ms;
            rc = VFSLAM_OK;
        } else {
            if (rc != VFSLAM_OK) return vfs_fail(slam, rc, "outliers: solve scratch exhausted");
            cycle_tested_now = 1;
        }
    }
    st.ms_outliers = vfs_now_ms(&slam->config) - t0;
    G.active = active; /* from here on the stages use the accepted edges only */
    rc = check_connected(&S);
    if (rc != VFSLAM_OK) goto fail;
    rc = initial_estimate(&S, C->last, pose, &st, warm);
    if (rc != VFSLAM_OK) goto fail;
    /* the linear stage's systems are dead: give their scratch to the polish */
    slam->scratch.used = pose_mark;
    t1 = vfs_now_ms(&slam->config);
    st.ms_linear = t1 - t0 - st.ms_outliers;
    st.chi2_linear = vfs_chi2_of(&G, pose);
    st.warm_start = warm;
    if (slam->config.policy == VFSLAM_POLICY_TIME_BUDGET && may_warm)
        /* from the start of the solve, plus what earlier cut updates left unused: an iteration
         * longer than the budget begins once the updates before it have saved its cost, so the
         * budget holds on average and the stream still converges */
        budget.deadline_ms = t0 + slam->config.policy_budget_ms + slam->budget_credit_ms;
    /* beyond §6: the robust polish when the solution fails the global test, then the innovation
     * test of every candidate against the solution, re-admitting or rejecting, and a solve on
     * the accepted set whenever that changed it */
    {
        /* the rounds are compared at the innovation test's own threshold: a true closure its test
         * keeps must cost the map as much rejected as the test lets it cost accepted */
        uint32_t tests = 0;
        for (k = 0; k < m; ++k) tests += vfs_outlier_candidate(&checks[k]) ? 1u : 0u;
        tls_c2 = vfs_innovation_threshold(slam->config.outlier_chi2_reject, tests);
    }
    for (round = 0; round < VFS_RECHECK_ROUNDS; ++round) {
        int changes = 0;
        int robust_due = 0;
        if (slam->config.method == VFSLAM_METHOD_FULL) {
            /* under REJECT a few iterations tell a map the cycle test left outliers in (it fails
             * the global test) from one it did not, before a full polish of a map GNC replaces */
            budget.probe_iterations = round == 0 && slam->config.outliers == VFSLAM_OUTLIERS_REJECT
                                          ? VFS_PROBE_ITERATIONS : 0;
            budget.probe_failed = 0;
            budget.keep_factor = slam->config.outliers == VFSLAM_OUTLIERS_REJECT ? &kept : NULL;
            /* the first round starts where chi2_linear was taken (the objective without GPS) */
            budget.objective = round == 0 && !st.georeferenced ? st.chi2_linear : NAN;
            /* a stream keeps its node ordering from update to update (the graph's own indices
             * only: a renumbered component orders afresh); vfslam_solve always runs AMD */
            budget.order = may_warm && !C->node_of ? &slam->order : NULL;
            rc = vfs_polish(&S, pose, &st, &budget);
            budget.order = NULL;
            budget.probe_iterations = 0;
            budget.keep_factor = NULL;
            robust_due = budget.probe_failed;
            if (rc != VFSLAM_OK) goto fail;
            /* outliers the cycle test kept fail the global test: the robust polish deals with
             * them; the second start is for a wrong basin when nothing can be left out */
            robust_due = robust_due || (round == 0 && slam->config.outliers == VFSLAM_OUTLIERS_REJECT &&
                                        !budget.cut &&
                                        !vfs_model_test_passes(&G, st.georeferenced || !isfinite(budget.objective)
                                                                       ? vfs_chi2_of(&G, pose) : budget.objective,
                                                               vfs_graph_used_count(&G), 0));
            if (robust_due || (!warm && round == 0 && second_start_due(&S, pose, !st.georeferenced))) {
                /* another stage moves the map: the factor kept for the innovation test is stale */
                vfs_normal_free(&kept);
                slam->scratch.used = pose_mark; /* the first polish's systems are dead too */
            }
            if (!warm && round == 0 && !robust_due) rc = second_start(&S, pose, &st, &budget);
            if (rc != VFSLAM_OK) goto fail;
            if (round > 0 && slam->config.outliers == VFSLAM_OUTLIERS_REJECT) {
                /* the best state by the truncated least-squares cost over the rounds: the
                 * innovation test judges each edge as if the others stayed as they were, so a
                 * round's changes together can be wrong (a loosely held map folded onto false
                 * closures), and the rounds after it need not undo them */
                double cost = vfs_tls_cost(&G, pose, NULL, checks, tls_c2);
                if (!have_saved || cost < saved_cost) {
                    saved_cost = cost;
                    memcpy(saved_pose, pose, sizeof(vfslam_pose) * n);
                    memcpy(saved_active, active, m);
                    memcpy(saved_checks, checks, sizeof(vfs_check) * m);
                    have_saved = 1;
                }
            }
        }
        if (slam->config.outliers != VFSLAM_OUTLIERS_REJECT || round == VFS_RECHECK_ROUNDS - 1) break;
        /* the budget cut the polish short: an unfinished map would judge edges by what it has
         * not fitted yet, so the tests wait for the update that finishes it (they test every
         * edge, the ones accepted meanwhile too) */
        if (budget.cut) break;
        if (!kept.C) slam->scratch.used = pose_mark; /* else its arrays live there until the test */
        if (robust_due) {
            rc = robust_polish(&S, pose, active, checks, !st.georeferenced, &st);
            if (rc < 0) goto fail;
            changes = rc;
            slam->scratch.used = pose_mark;
            if (changes > 0) {
                /* the robust verdicts' map: polished from GNC's end and from the linear stage on
                 * the accepted set (guess-free, so no fold of GNC's path survives it), the lower
                 * chi2 kept; the innovation test follows */
                rc = check_connected(&S);
                if (rc == VFSLAM_OK) rc = polish_both_starts(&S, C, pose, &st);
                slam->scratch.used = pose_mark;
                if (rc != VFSLAM_OK) goto fail;
                continue;
            }
            if (!warm) {
                rc = second_start(&S, pose, &st, &budget);
                if (rc != VFSLAM_OK) goto fail;
                slam->scratch.used = pose_mark;
            }
        }
        rc = innovation_recheck(&S, pose, active, checks, carried, !st.georeferenced, &kept,
                                may_warm ? &slam->reexamine_next : NULL);
        if (rc < 0) goto fail;
        slam->scratch.used = pose_mark;
        if (rc == 0) break;
        rc = check_connected(&S);
        if (rc != VFSLAM_OK) goto fail;
        /* the accepted set changed: start again from the linear stage, not from a map the
         * rejected edges had bent (a polish from there can stall in its basin) */
        rc = initial_estimate(&S, C->last, pose, &st, 0);
        slam->scratch.used = pose_mark;
        if (rc != VFSLAM_OK) goto fail;
    }
    vfs_normal_free(&kept); /* a loop that ended before the innovation test */
    slam->scratch.used = pose_mark;
    if (have_saved && vfs_tls_cost(&G, pose, NULL, checks, tls_c2) > saved_cost) {
        memcpy(pose, saved_pose, sizeof(vfslam_pose) * n);
        memcpy(active, saved_active, m);
        memcpy(checks, saved_checks, sizeof(vfs_check) * m);
    }
    st.ms_polish = vfs_now_ms(&slam->config) - t1;
    rc = georeference(&S, pose, &st, &georef);
    if (rc != VFSLAM_OK) goto fail;
    if (slam->config.certify != VFSLAM_CERTIFY_OFF) {
        rc = certify_solution(&S, pose, &st);
        if (rc != VFSLAM_OK) goto fail;
    }
    st.chi2_final = vfs_chi2_of(&G, pose);
    if (!isfinite(st.chi2_final)) {
        rc = vfs_fail(slam, VFSLAM_ERR_NUMERICAL, "chi2 of the solution is not finite");
        goto fail;
    }
commit:
    /* only now does the handle's state change; keyframes outside the component have no pose
     * and their edges no verdict until an edge connects them */
    if (C->node_of) {
        for (k = 0; k < slam->node_count; ++k) {
            slam->pose_source[k] = VFSLAM_POSE_NONE;
            slam->pose_edge[k] = VFS_NO_INDEX;
        }
        for (k = 0; k < slam->edge_count; ++k) {
            memset(&slam->checks[k], 0, sizeof slam->checks[k]);
            slam->checks[k].verdict = VFSLAM_VERDICT_UNCHECKED;
            slam->checks[k].chi2 = (float)NAN;
        }
    }
    for (k = 0; k < n; ++k) {
        uint32_t node = vfs_component_node(C, k);
        slam->pose[node] = pose[k];
        slam->pose_source[node] = VFSLAM_POSE_SOLVED;
        slam->pose_edge[node] = VFS_NO_INDEX;
    }
    for (k = 0; k < m; ++k) {
        vfs_check *c = &checks[k];
        /* every edge of the component took part in this solve: its verdict says whether it was
         * used.  A stage that left none (seen once by the API-sequence fuzzer after an update,
         * not reproduced since) gets the one its use flag gives, so the commit never says
         * "not solved yet" of an edge the solve held */
        if (c->verdict == VFSLAM_VERDICT_UNCHECKED)
            c->verdict = active[k] || n == 1 ? VFSLAM_VERDICT_ACCEPTED : VFSLAM_VERDICT_REJECTED_CHI2;
        if (vfs_verdict_rejected(c->verdict)) st.edges_rejected++;
        if (c->verdict == VFSLAM_VERDICT_READMITTED) st.edges_readmitted++;
        if (c->verdict == VFSLAM_VERDICT_ACCEPTED || c->verdict == VFSLAM_VERDICT_READMITTED ||
            n == 1) {
            c->chi2 = (float)vfs_edge_chi2(&G.edges[k], pose);
        }
        slam->checks[vfs_component_edge(C, k)] = *c;
    }
    slam->georef = georef;
    slam->georef_valid = st.georeferenced;
    slam->has_solution = 1;
    slam->solved_nodes = slam->node_count;
    slam->solved_edges = slam->edge_count;
    slam->closures_since_solve = 0;
    slam->cycle_edges_since_solve = 0;
    slam->solved_gps = slam->gps_count;
    slam->cycle_tested = slam->config.outliers == VFSLAM_OUTLIERS_REJECT;
    if (cycle_tested_now) {
        slam->cycle_test_edges = slam->edge_count;
        slam->cycle_test_ms = cycle_ms;
    }
    st.budget_cut = budget.cut;
    if (budget.deadline_ms > 0.0) {
        double credit = slam->budget_credit_ms + slam->config.policy_budget_ms -
                        (vfs_now_ms(&slam->config) - t0);
        slam->budget_iteration_ms = budget.iteration_ms;
        /* saved only while cut (a finished solve owes the next one nothing), at most what the
         * longest iteration needs */
        slam->budget_credit_ms = budget.cut ? fmin(fmax(credit, 0.0), budget.iteration_ms) : 0.0;
    } else {
        slam->budget_credit_ms = 0.0; /* a solve without a budget finished the work */
    }
    st.ms_total = vfs_now_ms(&slam->config) - t0;
    st.solve_bytes_predicted = slam->heap.predicted;
    slam->last_stats = st;
    if (stats) *stats = st;
    vfs_clear_error(slam);
    return VFSLAM_OK;

fail:
    vfs_normal_free(&kept);
    return rc;
}

static int solve_internal(struct vfslam *slam, vfslam_solve_stats *stats, int may_warm,
                          int carry_verdicts)
{
    vfs_graph G = vfs_graph_of(slam);
    vfs_stage S = vfs_stage_of(slam, &G); /* starts the solve's heap account */
    vfs_component C;
    uint32_t n = slam->node_count, m = slam->edge_count;
    int rc;
    if (n == 0) return vfs_fail(slam, VFSLAM_ERR_EMPTY, "no keyframes");
    if (n > 1 && m == 0) return vfs_fail(slam, VFSLAM_ERR_EMPTY, "%u keyframes, no edges", n);
    vfs_scratch_reset(&slam->scratch);
    rc = vfs_component_of_gauge(&S, slam->pose, slam->pose_source, &C);
    if (rc != VFSLAM_OK) return rc;
    rc = solve_component(slam, &S, &C, stats, may_warm, carry_verdicts);
    vfs_component_free(&S, &C);
    return rc;
}

int vfslam_solve(vfslam_t *slam, vfslam_solve_stats *stats)
{
    if (!slam || slam->magic != VFS_MAGIC) return VFSLAM_ERR_INVALID_ARGUMENT;
    return solve_internal(slam, stats, 0, 0);
}

int vfslam_get_certificate(const vfslam_t *slam, vfslam_certificate *certificate)
{
    if (!slam || slam->magic != VFS_MAGIC || !certificate) return VFSLAM_ERR_INVALID_ARGUMENT;
    if (slam->has_solution) *certificate = slam->last_stats.certificate;
    else vfs_certificate_not_run(certificate);
    return VFSLAM_OK;
}

int vfslam_solve_due(const vfslam_t *slam)
{
    if (!slam || slam->magic != VFS_MAGIC || slam->node_count == 0) return 0;
    switch (slam->config.policy) {
    case VFSLAM_POLICY_EVERY_N_KEYFRAMES:
        return slam->node_count >= slam->solved_nodes + slam->config.policy_every_n;
    case VFSLAM_POLICY_LOOP_CLOSURE:
        return slam->closures_since_solve > 0;
    case VFSLAM_POLICY_TIME_BUDGET:
        /* also after a solve the budget cut short: the next update continues it */
        return slam->closures_since_solve > 0 || (slam->has_solution && slam->last_stats.budget_cut);
    default:
        return 0;
    }
}

/* a keyframe without a pose is not connected to the solved graph: only a real solve can say so */
static int every_node_has_a_pose(const struct vfslam *slam)
{
    uint32_t k;
    for (k = 0; k < slam->node_count; ++k)
        if (slam->pose_source[k] == VFSLAM_POSE_NONE) return 0;
    return 1;
}

int vfslam_update(vfslam_t *slam, int *solved, vfslam_solve_stats *stats)
{
    int rc;
    if (solved) *solved = 0;
    if (!slam || slam->magic != VFS_MAGIC) return VFSLAM_ERR_INVALID_ARGUMENT;
    if (!vfslam_solve_due(slam)) {
        vfs_clear_error(slam);
        return VFSLAM_OK;
    }
    if (slam->config.method == VFSLAM_METHOD_FULL && slam->has_solution && !slam->last_stats.budget_cut &&
        slam->cycle_edges_since_solve == 0 && slam->last_stats.nodes_unconnected == 0 &&
        slam->gps_count == slam->solved_gps && every_node_has_a_pose(slam)) {
        /* only edges that brought new keyframes since the last solve: each new pose is its edge
         * composed onto the old optimum, which leaves every residual as it was, so the
         * propagated poses are the optimum of the larger graph too (no solve needed).  Not when
         * the last solve left keyframes out (issue 17): the edges among them were never solved,
         * and the new edges that gave them poses do not make those residuals zero (found by the
         * API-sequence fuzzer: after such an update an edge had no verdict and the poses were
         * not the optimum) */
        uint32_t k;
        for (k = 0; k < slam->node_count; ++k) {
            slam->pose_source[k] = VFSLAM_POSE_SOLVED;
            slam->pose_edge[k] = VFS_NO_INDEX;
        }
        for (k = slam->solved_edges; k < slam->edge_count; ++k) {
            slam->checks[k].verdict = VFSLAM_VERDICT_ACCEPTED; /* each one's residual is zero */
            slam->checks[k].chi2 = 0.0f;
        }
        /* the certificate carries over: each new node is a leaf with a zero residual, which adds a
         * positive semidefinite term to S and nothing to Lambda, so S + eta I >= 0 still holds;
         * the bound loses eta for each new rotation (DESIGN.md "Certificate") */
        if (slam->last_stats.certificate.verdict == VFSLAM_CERTIFICATE_CERTIFIED) {
            vfslam_certificate *c = &slam->last_stats.certificate;
            c->lower_bound -= c->eta * (double)(slam->node_count - slam->solved_nodes);
            c->relative_gap = c->objective > 0.0 ? (c->objective - c->lower_bound) / c->objective : INFINITY;
        }
        slam->solved_nodes = slam->node_count;
        slam->solved_edges = slam->edge_count;
        slam->closures_since_solve = 0;
        if (stats) {
            *stats = slam->last_stats;
            stats->nodes = slam->node_count;
            stats->edges = slam->edge_count;
            stats->iterations = 0;
            stats->warm_start = 1;
            stats->ms_linear = stats->ms_polish = stats->ms_outliers = stats->ms_total = 0.0;
            stats->ms_certify = 0.0;
        }
        if (solved) *solved = 1;
        vfs_clear_error(slam);
        return VFSLAM_OK;
    }
    {
        uint32_t before = slam->solved_edges, k;
        int carried = verdicts_carry_over(slam);
        rc = solve_internal(slam, stats, 1, 1);
        /* the verdicts were carried over and the chi2 test rejected a new edge: evidence of a
         * false closure, whose pull on the map can make true closures fail the chi2 test too.
         * Solve again with the whole-graph cycle test, which tells them apart (§6) (under a
         * time budget only when the test fits it: else the chi2 verdicts stand until a
         * vfslam_solve, as for the periodic test) */
        for (k = before; carried && rc == VFSLAM_OK && k < slam->edge_count; ++k)
            if (slam->checks[k].verdict == VFSLAM_VERDICT_REJECTED_CHI2) {
                if (cycle_test_deferred(slam)) {
                    slam->last_stats.cycle_test_deferred = 1;
                    if (stats) stats->cycle_test_deferred = 1;
                } else {
                    /* a refinement of a solve that is committed and complete: when it fails, the
                     * first one's result stands and the update succeeded (the handle already holds
                     * it: reporting the failure would say nothing changed; found by the
                     * API-sequence fuzzer, a rank-deficient second polish) */
                    vfslam_solve_stats first;
                    if (stats) first = *stats;
                    if (solve_internal(slam, stats, 1, 0) != VFSLAM_OK) {
                        if (stats) *stats = first;
                        vfs_clear_error(slam);
                    }
                }
                break;
            }
    }
    if (rc == VFSLAM_OK && solved) *solved = 1;
    return rc;
}
