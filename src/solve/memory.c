/*
 * vfslam_solve_bytes(): the heap bound of the next vfslam_solve, from the symbolic analyses of the
 * factorisations it runs on every graph (DESIGN.md "Solve memory").  Nothing is factorised; each
 * analysis is freed before the next.
 */
#include <string.h>

#include "core/heap.h"
#include "outliers/outliers.h"
#include "post/post.h"
#include "solve/certify.h"
#include "solve/robust.h"
#include "solve/solve.h"
#include "solve/stage.h"

static int bound(const vfs_stage *S, size_t *bytes)
{
    const vfslam_config *c = S->config;
    uint32_t n = S->graph->node_count;
    /* the decoupled and full methods solve in east/north when the fixes allow it (decoupled.c) */
    int georef = c->method != VFSLAM_METHOD_SEED && vfs_gps_usable(S->graph, c->gps_eps_m), rc;
    size_t b = 0;
    if (c->method == VFSLAM_METHOD_SEED) {
        rc = vfs_seed_bytes(S, &b);
    } else {
        rc = vfs_decoupled_bytes(S, georef, &b);
        if (rc == VFSLAM_OK && c->method == VFSLAM_METHOD_FULL) rc = vfs_polish_bytes(S, georef, &b);
    }
    if (rc == VFSLAM_OK && c->outliers == VFSLAM_OUTLIERS_REJECT)
        rc = vfs_robust_bytes(S, georef, c->method == VFSLAM_METHOD_FULL, &b);
    if (rc == VFSLAM_OK && c->certify != VFSLAM_CERTIFY_OFF) {
        /* beside the chordal copy of the map (solve.c certify_solution) */
        size_t chordal = vfs_heap_block(sizeof(vfslam_pose) * n), cert = 0, restart = 0;
        rc = vfs_certify_bytes(S, &cert);
        if (rc == VFSLAM_OK && cert > 0 && vfs_size_add(cert, chordal) > b) b = vfs_size_add(cert, chordal);
        if (rc == VFSLAM_OK && c->certify == VFSLAM_CERTIFY_RESTART && c->method == VFSLAM_METHOD_FULL &&
            !georef) {
            rc = vfs_polish_bytes(S, 0, &restart);
            if (rc == VFSLAM_OK && restart > 0 && vfs_size_add(restart, chordal) > b)
                b = vfs_size_add(restart, chordal);
        }
    }
    *bytes = b;
    return rc;
}

/* The edges §6's cycle test leaves in use, as vfslam_solve's first round has them (the test
 * works in the scratch only): fewer edges, but AMD and COLAMD order the smaller pattern afresh
 * and can fill more (measured: a seed QR 1.6 % above the one with every edge), so the bound is
 * the larger of the two. */
static int bound_after_cycle_test(struct vfslam *slam, vfs_stage *S, size_t *bytes)
{
    vfs_graph G = *S->graph;
    vfs_stage T = *S;
    uint32_t m = slam->edge_count, k;
    uint8_t *active = vfs_scratch_alloc(&slam->scratch, m);
    vfs_check *checks = vfs_scratch_alloc(&slam->scratch, sizeof(vfs_check) * m);
    size_t b = 0, mark = slam->scratch.used;
    int rc, all = 1;
    if (!active || !checks) return VFSLAM_ERR_SCRATCH;
    for (k = 0; k < m; ++k) active[k] = 1;
    memset(checks, 0, sizeof(vfs_check) * m);
    rc = vfs_outliers_cycle(S, active, checks);
    slam->scratch.used = mark; /* the test's own arrays are dead, as in the solve */
    if (rc != VFSLAM_OK) return rc;
    for (k = 0; k < m; ++k) all = all && active[k];
    if (all) return VFSLAM_OK;
    G.active = active;
    T.graph = &G;
    rc = bound(&T, &b);
    if (rc == VFSLAM_OK && b > *bytes) *bytes = b;
    return rc;
}

int vfslam_solve_bytes(vfslam_t *slam, size_t *bytes)
{
    vfs_graph G;
    vfs_stage S;
    size_t b = 0;
    int rc;
    if (!slam || slam->magic != VFS_MAGIC || !bytes) return VFSLAM_ERR_INVALID_ARGUMENT;
    if (slam->node_count == 0) return vfs_fail(slam, VFSLAM_ERR_EMPTY, "no keyframes");
    if (slam->node_count > 1 && slam->edge_count == 0)
        return vfs_fail(slam, VFSLAM_ERR_EMPTY, "%u keyframes, no edges", slam->node_count);
    if (slam->node_count > 1) {
        /* every edge in use: §6 can only leave edges out */
        G = vfs_graph_of(slam);
        S.graph = &G;
        S.config = &slam->config;
        S.scratch = &slam->scratch;
        S.message = slam->message;
        S.heap = NULL;
        S.deadline_ms = 0.0;
        S.clock_ms = NULL;
        vfs_scratch_reset(&slam->scratch);
        rc = bound(&S, &b);
        if (rc == VFSLAM_OK && slam->config.outliers == VFSLAM_OUTLIERS_REJECT)
            rc = bound_after_cycle_test(slam, &S, &b);
        vfs_scratch_reset(&slam->scratch);
        if (rc == VFSLAM_ERR_SCRATCH) return vfs_fail(slam, rc, "solve bytes: solve scratch exhausted");
        if (rc == VFSLAM_ERR_OUT_OF_MEMORY)
            return vfs_fail(slam, rc, "solve bytes: CSparse could not allocate a symbolic analysis");
        if (rc != VFSLAM_OK) return slam->message[0] ? rc : vfs_fail(slam, rc, "solve bytes");
    }
    *bytes = b;
    vfs_clear_error(slam);
    return VFSLAM_OK;
}
