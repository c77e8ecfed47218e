/* vfslam_solve(): checks, the method's pipeline, and committing the result (or nothing). */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <string.h>
#include <time.h>

#include "solve/solve.h"

double vfs_now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

double vfs_equation_weight(const struct vfslam *slam, const vfs_edge_rec *E, int v)
{
    if (slam->config.weighting == VFSLAM_WEIGHTS_COVARIANCE) {
        /* §8.1: the rotation-invariant part of the residual covariance; the equation's frame
         * rotation is unknown before the solve, so its anisotropy cannot be used here */
        double s2 = 0.5 * (E->eq_cov[v][0] + E->eq_cov[v][2]);
        if (s2 > 0.0 && isfinite(s2)) return 1.0 / sqrt(s2);
    }
    return 1.0 / sqrt(E->sigma2_scalar);
}

void vfs_note_lsq(vfslam_solve_stats *st, const vfs_lsq *L)
{
    if (L->bytes > st->qr_bytes) {
        st->qr_bytes = L->bytes;
        st->qr_nnz_r = L->use_cholesky ? (size_t)L->N->L->p[L->N->L->n] : L->qr.nnz_r;
        st->qr_nnz_v = L->use_cholesky ? 0 : L->qr.nnz_v;
    }
}

int vfs_lsq_solve_once(struct vfslam *slam, vfs_rsys *sys, int use_cholesky, double *x,
                       vfslam_solve_stats *st, int unknowns_per_node, const char *stage)
{
    vfs_lsq L;
    int rc;
    if (sys->overflow)
        return vfs_fail(slam, VFSLAM_ERR_NUMERICAL, "%s: system larger than planned", stage);
    vfs_rsys_compress(sys);
    rc = vfs_lsq_analyze(&L, use_cholesky, &sys->A, &slam->scratch);
    if (rc == VFSLAM_OK) rc = vfs_lsq_factor(&L, &sys->A);
    if (rc == VFSLAM_OK) {
        vfs_note_lsq(st, &L);
        vfs_lsq_solve(&L, vfs_rsys_rhs(sys, 0), x);
    } else {
        rc = vfs_lsq_error(slam, rc, &L, unknowns_per_node, stage);
    }
    vfs_lsq_free(&L);
    return rc;
}

int vfs_lsq_error(struct vfslam *slam, int rc, const vfs_lsq *L, int unknowns_per_node,
                  const char *stage)
{
    if (rc == VFSLAM_ERR_RANK_DEFICIENT && L->failed_column < 0)
        return vfs_fail(slam, rc, "%s: the normal equations are not positive definite "
                        "(some pose is not determined by the edges)", stage);
    if (rc == VFSLAM_ERR_RANK_DEFICIENT) {
        /* unknowns start at the second node: the gauge node has none */
        uint32_t node = (uint32_t)(L->failed_column / unknowns_per_node) + 1;
        if (node < slam->node_count)
            return vfs_fail(slam, rc, "%s: the pose of node %lld is not determined by the edges",
                            stage, (long long)slam->node_ids[node]);
    }
    if (rc == VFSLAM_ERR_OUT_OF_MEMORY)
        return vfs_fail(slam, rc, "%s: CSparse could not allocate the factorisation", stage);
    if (rc == VFSLAM_ERR_CAPACITY)
        return vfs_fail(slam, rc, "%s: solve scratch exhausted", stage);
    return vfs_fail(slam, rc, "%s: QR factorisation failed", stage);
}

/* Breadth-first search from the gauge node; DISCONNECTED names a node it cannot reach. */
static int check_connected(struct vfslam *slam)
{
    uint32_t n = slam->node_count, m = slam->edge_count, k, head = 0, tail = 0, reached = 1;
    uint32_t *start = vfs_scratch_alloc(&slam->scratch, sizeof(uint32_t) * (n + 1));
    uint32_t *adj = vfs_scratch_alloc(&slam->scratch, sizeof(uint32_t) * 2 * (size_t)m);
    uint32_t *queue = vfs_scratch_alloc(&slam->scratch, sizeof(uint32_t) * n);
    uint8_t *seen = vfs_scratch_alloc(&slam->scratch, n);
    size_t mark = slam->scratch.used;
    if (!start || !adj || !queue || !seen) return vfs_fail(slam, VFSLAM_ERR_CAPACITY, "scratch exhausted");
    memset(start, 0, sizeof(uint32_t) * (n + 1));
    for (k = 0; k < m; ++k) { start[slam->edges[k].from + 1]++; start[slam->edges[k].to + 1]++; }
    for (k = 0; k < n; ++k) start[k + 1] += start[k];
    memcpy(queue, start, sizeof(uint32_t) * n); /* fill cursors */
    for (k = 0; k < m; ++k) {
        adj[queue[slam->edges[k].from]++] = slam->edges[k].to;
        adj[queue[slam->edges[k].to]++] = slam->edges[k].from;
    }
    memset(seen, 0, n);
    seen[0] = 1;
    queue[tail++] = 0;
    while (head < tail) {
        uint32_t u = queue[head++], p;
        for (p = start[u]; p < start[u + 1]; ++p)
            if (!seen[adj[p]]) { seen[adj[p]] = 1; queue[tail++] = adj[p]; ++reached; }
    }
    slam->scratch.used = mark;
    if (reached < n) {
        for (k = 0; k < n && seen[k]; ++k) {}
        return vfs_fail(slam, VFSLAM_ERR_DISCONNECTED,
                        "%u of %u nodes cannot be reached from the gauge node %lld, e.g. node %lld",
                        n - reached, n, (long long)slam->node_ids[0], (long long)slam->node_ids[k]);
    }
    return VFSLAM_OK;
}

int vfslam_solve(vfslam_t *slam, vfslam_solve_stats *stats)
{
    vfslam_solve_stats st;
    vfslam_pose *pose;
    double t0, t1;
    uint32_t n, k;
    size_t pose_mark;
    int rc;
    if (!slam || slam->magic != VFS_MAGIC) return VFSLAM_ERR_INVALID_ARGUMENT;
    n = slam->node_count;
    memset(&st, 0, sizeof st);
    st.method = slam->config.method;
    st.nodes = n;
    st.edges = slam->edge_count;
    st.gps_fixes = slam->gps_count;
    st.scale = 1.0;
    t0 = vfs_now_ms();
    if (n == 0) return vfs_fail(slam, VFSLAM_ERR_EMPTY, "no keyframes");
    vfs_scratch_reset(&slam->scratch);
    pose = vfs_scratch_alloc(&slam->scratch, sizeof(vfslam_pose) * n);
    if (!pose) return vfs_fail(slam, VFSLAM_ERR_CAPACITY, "scratch exhausted");
    pose_mark = slam->scratch.used;
    if (n == 1) {
        /* one keyframe is its own gauge */
        pose[0].x = pose[0].y = pose[0].theta = 0.0;
    } else {
        if (slam->edge_count == 0) return vfs_fail(slam, VFSLAM_ERR_EMPTY, "%u keyframes, no edges", n);
        rc = check_connected(slam);
        if (rc != VFSLAM_OK) return rc;
        rc = slam->config.method == VFSLAM_METHOD_SEED ? vfs_solve_seed(slam, pose, &st)
                                                       : vfs_solve_decoupled(slam, pose, &st);
        if (rc != VFSLAM_OK) return rc;
    }
    /* the linear stage's systems are dead: give their scratch to the polish */
    slam->scratch.used = pose_mark;
    t1 = vfs_now_ms();
    st.ms_linear = t1 - t0;
    st.chi2_linear = vfs_chi2_of(slam, pose);
    if (slam->config.method == VFSLAM_METHOD_FULL && n > 1) {
        rc = vfs_polish(slam, pose, &st);
        if (rc != VFSLAM_OK) return rc;
    }
    st.ms_polish = vfs_now_ms() - t1;
    st.chi2_final = slam->config.method == VFSLAM_METHOD_FULL ? vfs_chi2_of(slam, pose) : st.chi2_linear;
    if (!isfinite(st.chi2_final))
        return vfs_fail(slam, VFSLAM_ERR_NUMERICAL, "chi2 of the solution is not finite");
    /* commit: only now does the handle's state change */
    for (k = 0; k < n; ++k) {
        slam->pose[k] = pose[k];
        slam->pose_source[k] = VFSLAM_POSE_SOLVED;
        slam->pose_edge[k] = VFS_NO_INDEX;
    }
    slam->has_solution = 1;
    st.ms_total = vfs_now_ms() - t0;
    slam->last_stats = st;
    if (stats) *stats = st;
    vfs_clear_error(slam);
    return VFSLAM_OK;
}
