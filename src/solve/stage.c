/* What every stage of a solve shares (stage.h): the clock, the bookkeeping of factorisations, and
 * one least-squares solve with its errors named.  A leaf of src/solve: it calls no stage and not
 * the dispatcher (solve.c).  No POSIX call: the clock is the caller's or the platform's. */
#include "platform/platform.h"
#include "solve/stage.h"

#include "core/heap.h"

double vfs_now_ms(const vfslam_config *config)
{
    return config->clock_ms ? config->clock_ms(config->clock_user) : vfs_platform_clock_ms();
}

void vfs_note_lsq(vfslam_solve_stats *st, const vfs_lsq *L)
{
    if (L->bytes > st->qr_bytes) {
        st->qr_bytes = L->bytes;
        st->qr_nnz_r = L->use_cholesky ? (size_t)L->S->cp[L->AtA->n] : L->qr.nnz_r;
        st->qr_nnz_v = L->use_cholesky ? 0 : L->qr.nnz_v;
    }
}

int vfs_lsq_solve_once(const vfs_stage *S, vfs_rsys *sys, int use_cholesky, double *x,
                       vfslam_solve_stats *st, int unknowns_per_node, const char *stage)
{
    vfs_lsq L;
    int rc;
    if (sys->overflow)
        return vfs_stage_fail(S, VFSLAM_ERR_NUMERICAL, "%s: system larger than planned", stage);
    rc = vfs_lsq_analyze(&L, use_cholesky, sys, unknowns_per_node, S->scratch, S->config);
    if (rc == VFSLAM_OK && (rc = vfs_heap_admit(S, vfs_lsq_predict(&L, sys), stage)) != VFSLAM_OK) {
        vfs_lsq_free(&L);
        return rc; /* the limit's message is said */
    }
    if (rc == VFSLAM_OK) rc = vfs_lsq_factor_solve(&L, sys, x);
    if (rc == VFSLAM_OK) {
        vfs_note_lsq(st, &L);
    } else {
        rc = vfs_lsq_error(S, rc, &L, unknowns_per_node, stage);
    }
    vfs_lsq_free(&L);
    return rc;
}

int vfs_lsq_bytes_once(const vfs_stage *S, vfs_rsys *sys, int use_cholesky, int unknowns_per_node,
                       size_t *bytes)
{
    vfs_lsq L;
    int rc;
    size_t mark = S->scratch->used;
    if (sys->overflow) return VFSLAM_ERR_NUMERICAL;
    rc = vfs_lsq_analyze(&L, use_cholesky, sys, unknowns_per_node, S->scratch, S->config);
    if (rc == VFSLAM_OK) {
        size_t b = vfs_lsq_predict(&L, sys);
        if (b > *bytes) *bytes = b;
    }
    vfs_lsq_free(&L);
    S->scratch->used = mark;
    return rc;
}

int vfs_lsq_error(const vfs_stage *S, int rc, const vfs_lsq *L, int unknowns_per_node,
                  const char *stage)
{
    if (rc == VFSLAM_ERR_RANK_DEFICIENT && L->failed_column < 0)
        return vfs_stage_fail(S, rc, "%s: the normal equations are not positive definite "
                              "(some pose is not determined by the edges)", stage);
    if (rc == VFSLAM_ERR_RANK_DEFICIENT) {
        /* unknowns start at the second node: the gauge node has none */
        uint32_t node = (uint32_t)(L->failed_column / unknowns_per_node) + 1;
        if (node < S->graph->node_count)
            return vfs_stage_fail(S, rc, "%s: the pose of node %lld is not determined by the edges",
                                  stage, (long long)S->graph->node_ids[node]);
    }
    if (rc == VFSLAM_ERR_OUT_OF_MEMORY)
        return vfs_stage_fail(S, rc, "%s: the factorisation could not be allocated (CSparse or config.alloc)", stage);
    if (rc == VFSLAM_ERR_SCRATCH)
        return vfs_stage_fail(S, rc, "%s: solve scratch exhausted", stage);
    return vfs_stage_fail(S, rc, "%s: QR factorisation failed", stage);
}
