/*
 * Beyond §6: after a solve, each candidate edge against the solution (cycle.c, "AFTER THE SOLVE").
 * The statistic is the innovation test's dchi2 (solve/robust.c): a used edge's leave-one-out
 * r'(R - Sigma)^-1 r, an unused edge's nu'(R + Sigma)^-1 nu, both chi2(3) for a true edge however
 * long the loop it closes.  A false closure the solution did not use fits it badly; one the map
 * bent to fit keeps a large leave-one-out dchi2; a true closure the cycle test rejected by mistake
 * passes and is re-admitted.  O(m), plus a sort of the newly rejected edges for the connectivity
 * guarantee.
 */
#include <math.h>
#include <string.h>

#include "core/se2.h"
#include "outliers/cycle_internal.h"

/* P(chi2(3) > x) = erfc(sqrt(x / 2)) + sqrt(2 x / pi) exp(-x / 2) */
static double chi2_3_tail(double x)
{
    return x <= 0.0 ? 1.0 : erfc(sqrt(0.5 * x)) + sqrt(2.0 * x / 3.14159265358979323846) * exp(-0.5 * x);
}

double vfs_innovation_threshold(double per_test_gate, uint32_t tests)
{
    double alpha = chi2_3_tail(per_test_gate), lo = per_test_gate, hi = per_test_gate;
    int it;
    if (tests <= 1 || !(alpha > 0.0)) return per_test_gate;
    alpha /= (double)tests; /* Bonferroni: the gate's rate for the whole map */
    while (chi2_3_tail(hi) > alpha && hi < 1e4) hi *= 2.0;
    for (it = 0; it < 100; ++it) {
        double mid = 0.5 * (lo + hi);
        if (chi2_3_tail(mid) > alpha) lo = mid;
        else hi = mid;
    }
    return hi;
}

static void readmit(vfs_check *c, uint8_t *active, uint32_t k)
{
    active[k] = 1;
    c->verdict = VFSLAM_VERDICT_READMITTED;
    c->robust = 0;
}

int vfs_outliers_recheck(const vfs_stage *S, const vfslam_pose *pose, const float *dchi2,
                         uint8_t *active, vfs_check *checks)
{
    uint32_t m = S->graph->edge_count, k, fresh = 0, tests = 0, nfar = 0;
    double gate = S->config->outlier_chi2_reject;
    size_t mark = S->scratch->used;
    uint32_t *order = vfs_scratch_alloc(S->scratch, sizeof(uint32_t) * (m + 1));
    double *key = vfs_scratch_alloc(S->scratch, sizeof(double) * (m + 1));
    /* the re-admissions through the map's uncertainty alone, sorted (none without the scratch) */
    uint32_t *far = dchi2 ? vfs_scratch_alloc(S->scratch, sizeof(uint32_t) * (m + 1)) : NULL;
    double *far_key = far ? vfs_scratch_alloc(S->scratch, sizeof(double) * (m + 1)) : NULL;
    int changes = 0;

    /* the innovation test's threshold holds the gate's false-alarm rate for the map, not for
     * each edge: a clean map of thousands of closures then loses none to chance */
    for (k = 0; dchi2 && k < m; ++k) tests += !(checks[k].components & VFS_CHECK_BACKBONE);
    if (dchi2) gate = vfs_innovation_threshold(gate, tests);
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        vfs_check *c = &checks[k];
        double chi2 = vfs_edge_chi2(E, pose);
        c->chi2 = (float)chi2;
        if (dchi2 && isnan(dchi2[k])) continue; /* not tested this time: the verdict stands */
        c->innovation = dchi2 ? dchi2[k] : (float)NAN;
        if (c->components & VFS_CHECK_BACKBONE) continue; /* trusted (cycle.c) */
        if (dchi2 && dchi2[k] < 0.0f) { /* a bridge: kept, whatever the tests before said */
            c->innovation = (float)NAN;
            if (!active[k]) ++changes;
            active[k] = 1;
            c->components |= VFS_CHECK_KEPT;
            if (c->verdict != VFSLAM_VERDICT_ACCEPTED && c->verdict != VFSLAM_VERDICT_READMITTED)
                c->verdict = VFSLAM_VERDICT_ACCEPTED;
            continue;
        }
        if (dchi2) chi2 = dchi2[k];
        /* without the innovation statistic (own e'Omega e only), an edge its own comparison
         * vouched for keeps its place: against a solution bent by a false closure the cycle test
         * missed, true closures fit badly too.  The innovation test needs no such exemption: a
         * true closure's leave-one-out dchi2 is chi2(3) at the maximum-likelihood solution, and
         * the robust polish has taken the bending closures out before it runs */
        if (active[k] && chi2 > gate && (dchi2 || !(c->components & VFS_CHECK_VERIFIED))) {
            active[k] = 0;
            c->verdict = VFSLAM_VERDICT_REJECTED_CHI2;
            c->robust = 0;
            ++changes;
            if (order && key) {
                key[k] = chi2;
                order[fresh++] = k;
            }
        } else if (!active[k] && chi2 <= gate &&
                   vfs_verdict_rejected(c->verdict)) {
            /* one that fits the map as it is comes back at once; those that pass only through
             * the map's uncertainty (own e'Omega e above the gate: a long loop's drift) come back
             * at most a tenth of what the map holds a call, the most consistent first: many such
             * re-admitted together could fold a loosely held map (each is judged as if the others
             * stayed out), and the next call judges them with the rest */
            if (dchi2 && c->chi2 > gate) {
                if (far_key) {
                    far_key[k] = dchi2[k];
                    far[nfar++] = k;
                }
                continue;
            }
            readmit(c, active, k);
            ++changes;
        }
    }
    if (nfar > 0) {
        /* at most a tenth of the candidates the map holds (at least one), the most consistent */
        uint32_t held = 0, take;
        for (k = 0; k < m; ++k) held += active[k] && !(checks[k].components & VFS_CHECK_BACKBONE);
        take = held / 10 > 1 ? held / 10 : 1;
        vfs_sort_by_key(far, nfar, far_key);
        for (k = 0; k < nfar && k < take; ++k) {
            readmit(&checks[far[k]], active, far[k]);
            ++changes;
        }
    }
    /* the set before this call was connected, so restoring among the fresh rejections suffices;
     * the best-fitting first */
    if (order && key) {
        vfs_sort_by_key(order, fresh, key);
        changes -= (int)vfs_keep_connected(S, active, checks, order, fresh);
    } else {
        /* no scratch to check connectivity: undo this call's rejections */
        for (k = 0; k < m; ++k)
            if (checks[k].verdict == VFSLAM_VERDICT_REJECTED_CHI2 && !active[k] &&
                !(checks[k].components & VFS_CHECK_BACKBONE)) {
                active[k] = 1;
                checks[k].verdict = VFSLAM_VERDICT_ACCEPTED;
                checks[k].components |= VFS_CHECK_KEPT;
                --changes;
            }
    }
    S->scratch->used = mark;
    return changes;
}

int vfs_outliers_mark_backbone(const vfs_stage *S, vfs_check *checks, const uint8_t *carried)
{
    const vfs_graph *G = S->graph;
    uint32_t k;
    size_t mark = S->scratch->used;
    uint8_t *has = vfs_scratch_alloc(S->scratch, G->node_count ? G->node_count : 1);
    if (!has) return VFSLAM_ERR_SCRATCH;
    memset(has, 0, G->node_count);
    /* paths.c's rule: the first non-loop-closure edge joining k and k + 1, either direction */
    for (k = 0; k < G->edge_count; ++k) {
        const vfs_edge_rec *E = &G->edges[k];
        uint32_t lo = E->from < E->to ? E->from : E->to, hi = E->from < E->to ? E->to : E->from;
        if (hi != lo + 1 || E->sensor == VFSLAM_SENSOR_LOOP_CLOSURE || has[lo]) continue;
        has[lo] = 1;
        if (!carried[k]) checks[k].components |= VFS_CHECK_BACKBONE;
    }
    S->scratch->used = mark;
    return VFSLAM_OK;
}

uint32_t vfs_outliers_reconnect(const vfs_stage *S, uint8_t *active, vfs_check *checks)
{
    uint32_t m = S->graph->edge_count, k, count = 0, restored;
    size_t mark = S->scratch->used;
    uint32_t *order = vfs_scratch_alloc(S->scratch, sizeof(uint32_t) * (m + 1));
    double *key = vfs_scratch_alloc(S->scratch, sizeof(double) * (m + 1));
    if (!order || !key) {
        /* no scratch to check connectivity: undo every rejection the solution's tests made */
        for (k = restored = 0; k < m; ++k)
            if (!active[k] && checks[k].verdict == VFSLAM_VERDICT_REJECTED_CHI2) {
                active[k] = 1;
                checks[k].verdict = VFSLAM_VERDICT_ACCEPTED;
                checks[k].components |= VFS_CHECK_KEPT;
                ++restored;
            }
        S->scratch->used = mark;
        return restored;
    }
    for (k = 0; k < m; ++k)
        if (!active[k] && !(checks[k].components & VFS_CHECK_BACKBONE)) {
            key[k] = checks[k].chi2;
            order[count++] = k;
        }
    vfs_sort_by_key(order, count, key);
    restored = vfs_keep_connected(S, active, checks, order, count);
    S->scratch->used = mark;
    return restored;
}
