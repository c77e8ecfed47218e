/*
 * Beyond §6: after the first solve, each candidate edge against the solution (cycle.c, "AFTER THE
 * SOLVE").  A false closure fits a solution that did not use it badly (large e'Ωe); a true
 * closure the cycle test rejected by mistake fits it well and is re-admitted.  O(m), plus a sort
 * of the newly rejected edges for the connectivity guarantee.
 */
#include "core/se2.h"
#include "outliers/cycle_internal.h"

int vfs_outliers_recheck(const vfs_stage *S, const vfslam_pose *pose, uint8_t *active,
                         vfs_check *checks)
{
    uint32_t m = S->graph->edge_count, k, fresh = 0;
    double gate = S->config->outlier_chi2_reject;
    size_t mark = S->scratch->used;
    uint32_t *order = vfs_scratch_alloc(S->scratch, sizeof(uint32_t) * (m + 1));
    double *key = vfs_scratch_alloc(S->scratch, sizeof(double) * (m + 1));
    int changes = 0;

    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &S->graph->edges[k];
        vfs_check *c = &checks[k];
        double e[3], chi2;
        vfs_edge_error(E, pose, e);
        chi2 = vfs_quadratic_form3(E->info, e);
        c->chi2 = (float)chi2;
        if (c->components & VFS_CHECK_BACKBONE) continue; /* trusted (cycle.c) */
        /* an edge its own comparison vouched for keeps its place: against a solution bent by
         * a false closure the cycle test missed, true closures fit badly too, and rejecting them
         * would only make the map worse; the chi2 test judges the edges the cycle test could not */
        if (active[k] && chi2 > gate && !(c->components & VFS_CHECK_VERIFIED)) {
            active[k] = 0;
            c->verdict = VFSLAM_VERDICT_REJECTED_CHI2;
            ++changes;
            if (order && key) {
                key[k] = chi2;
                order[fresh++] = k;
            }
        } else if (!active[k] && chi2 <= gate &&
                   (c->verdict == VFSLAM_VERDICT_REJECTED_CYCLE ||
                    c->verdict == VFSLAM_VERDICT_REJECTED_CHI2)) {
            active[k] = 1;
            c->verdict = VFSLAM_VERDICT_READMITTED;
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
