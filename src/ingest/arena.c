/*
 * The caller's arena: one buffer, laid out once by vfslam_init() (DESIGN.md "Arena layout").
 *
 *   [struct vfslam][node ids][timestamps][poses][pose sources][pose edges][node order][id table]
 *   [edge records][verdicts][GPS records][solve scratch]
 *
 * Every region is 16-byte aligned.  The solve scratch is a bump allocator (core/scratch.c) reset
 * at the start of each solve: the solvers' own matrices and vectors live there, so the only heap
 * a solve touches is its factorisations' (DESIGN.md "Solve scratch").  Its size is the solve's
 * plan (solve/plan.c).
 */
#include <math.h>
#include <string.h>

#include "core/internal.h"
#include "equations/equations.h"
#include "platform/platform.h"

#include "solve/plan.h"

#define add_size vfs_size_add
#define mul_size vfs_size_mul

/* Power of two >= 2 * max_nodes, so probing stays short; 0 if it cannot be represented. */
static uint32_t id_table_capacity(uint32_t max_nodes)
{
    uint64_t want = 2ull * max_nodes, cap = 16;
    while (cap < want) cap <<= 1;
    return cap > UINT32_MAX ? 0 : (uint32_t)cap;
}

typedef struct layout {
    size_t ids, times, poses, sources, pose_edges, order, slots, edges, checks, gps, scratch, total;
    size_t scratch_bytes;
    uint32_t id_capacity;
} layout;

static int compute_layout(const vfslam_limits *lim, layout *L)
{
    size_t off = vfs_align16(sizeof(struct vfslam));
    size_t n = lim->max_nodes;
    if (lim->max_nodes == 0 || lim->max_edges == 0) return VFSLAM_ERR_BAD_LIMITS;
    /* dense indices and CSparse's int sizes must hold 4 * nodes and 4 * edges + rows */
    if (lim->max_nodes > (uint32_t)(INT32_MAX / 8) || lim->max_edges > (uint32_t)(INT32_MAX / 8) ||
        lim->max_gps_fixes > (uint32_t)(INT32_MAX / 8))
        return VFSLAM_ERR_BAD_LIMITS;
    /* the §6 path settings the scratch is sized for: 0 (the default) or within the config's range */
    if (lim->max_outlier_paths != 0 &&
        (lim->max_outlier_paths < VFS_MIN_OUTLIER_PATHS || lim->max_outlier_paths > VFS_MAX_OUTLIER_PATHS))
        return VFSLAM_ERR_BAD_LIMITS;
    if (lim->max_outlier_path_edges != 0 && (lim->max_outlier_path_edges < VFS_MIN_OUTLIER_PATH_EDGES ||
                                             lim->max_outlier_path_edges > VFS_MAX_OUTLIER_PATH_EDGES))
        return VFSLAM_ERR_BAD_LIMITS;
    L->id_capacity = id_table_capacity(lim->max_nodes);
    if (L->id_capacity == 0) return VFSLAM_ERR_BAD_LIMITS;
#define PLACE(field, bytes)                    \
    do {                                       \
        L->field = off;                        \
        off = vfs_align16(add_size(off, (bytes)));\
    } while (0)
    PLACE(ids, mul_size(n, sizeof(int64_t)));
    PLACE(times, mul_size(n, sizeof(double)));
    PLACE(poses, mul_size(n, sizeof(vfslam_pose)));
    PLACE(sources, mul_size(n, sizeof(uint8_t)));
    PLACE(pose_edges, mul_size(n, sizeof(uint32_t)));
    PLACE(order, mul_size(n, sizeof(int32_t)));
    PLACE(slots, mul_size(L->id_capacity, sizeof(uint32_t)));
    PLACE(edges, mul_size(lim->max_edges, sizeof(vfs_edge_rec)));
    PLACE(checks, mul_size(lim->max_edges, sizeof(vfs_check)));
    PLACE(gps, mul_size(lim->max_gps_fixes, sizeof(vfs_gps_rec)));
    L->scratch_bytes = vfs_scratch_bytes(lim);
    PLACE(scratch, L->scratch_bytes);
#undef PLACE
    L->total = off;
    return off == SIZE_MAX ? VFSLAM_ERR_BAD_LIMITS : VFSLAM_OK;
}

size_t vfslam_required_bytes(const vfslam_limits *limits)
{
    layout L;
    if (!limits || compute_layout(limits, &L) != VFSLAM_OK) return 0;
    return L.total;
}

void vfslam_config_default(vfslam_config *config)
{
    if (!config) return;
    memset(config, 0, sizeof *config);
    config->method = VFSLAM_METHOD_FULL;
    config->weighting = VFSLAM_WEIGHTS_COVARIANCE;
    config->linear_solver = VFSLAM_LINEAR_CHOLESKY;
    config->eps_thres = 1e-9;
    config->gn_max_iterations = 20;
    config->gn_relative_tolerance = 1e-6;
    config->outliers = VFSLAM_OUTLIERS_REJECT;
    config->outlier_sigma2_low = 0.01;
    config->outlier_sigma2_high = 0.1;
    config->outlier_iqr_k = 1.5;
    config->outlier_chi2_reject = 16.27;
    config->outlier_max_paths = VFS_DEFAULT_OUTLIER_PATHS;
    config->outlier_max_path_edges = VFS_DEFAULT_OUTLIER_PATH_EDGES;
    config->gps_eps_m = 1.0;
    config->gps_ratio_max = 8.0;
    config->gps_seed = 1;
    config->policy = VFSLAM_POLICY_LOOP_CLOSURE;
    config->policy_every_n = 10;
    config->policy_budget_ms = 20.0;
    config->certify = VFSLAM_CERTIFY_OFF;
    config->certify_eta = 1e-10;
    config->certify_escapes = 1;
}

/* `lim`: the arena's limits, the §6 path settings resolved */
static int check_config(struct vfslam *slam, const vfslam_config *c, const vfslam_limits *lim)
{
    if (c->method < VFSLAM_METHOD_SEED || c->method > VFSLAM_METHOD_FULL)
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT, "config.method %d unknown", (int)c->method);
    if (c->weighting < VFSLAM_WEIGHTS_SCALAR || c->weighting > VFSLAM_WEIGHTS_COVARIANCE)
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT, "config.weighting %d unknown", (int)c->weighting);
    if (c->linear_solver < VFSLAM_LINEAR_QR || c->linear_solver > VFSLAM_LINEAR_CHOLESKY)
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT, "config.linear_solver %d unknown",
                        (int)c->linear_solver);
    if (!(c->eps_thres >= 0.0 && c->eps_thres < 0.5))
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT, "config.eps_thres must be in [0, 0.5)");
    if (c->gn_max_iterations < 0 || c->gn_max_iterations > 1000)
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT, "config.gn_max_iterations must be in [0, 1000]");
    if (!(c->gn_relative_tolerance >= 0.0 && c->gn_relative_tolerance < 1.0))
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT, "config.gn_relative_tolerance must be in [0, 1)");
    if (c->outliers < VFSLAM_OUTLIERS_KEEP || c->outliers > VFSLAM_OUTLIERS_REJECT)
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT, "config.outliers %d unknown", (int)c->outliers);
    if (!(c->outlier_sigma2_low > 0.0 && c->outlier_sigma2_high >= c->outlier_sigma2_low &&
          isfinite(c->outlier_sigma2_high)))
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT,
                        "config.outlier_sigma2_low/high must satisfy 0 < low <= high < inf");
    if (!(c->outlier_iqr_k > 0.0 && isfinite(c->outlier_iqr_k)) ||
        !(c->outlier_chi2_reject > 0.0 && isfinite(c->outlier_chi2_reject)))
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT,
                        "config.outlier_iqr_k and outlier_chi2_reject must be positive and finite");
    if (c->outlier_max_paths < VFS_MIN_OUTLIER_PATHS || c->outlier_max_paths > VFS_MAX_OUTLIER_PATHS ||
        c->outlier_max_path_edges < VFS_MIN_OUTLIER_PATH_EDGES ||
        c->outlier_max_path_edges > VFS_MAX_OUTLIER_PATH_EDGES)
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT,
                        "config.outlier_max_paths in [2, 1000], outlier_max_path_edges in [2, 100000]");
    /* the §6 scratch was sized for these (vfslam_limits): a wider search would not fit */
    if (c->outlier_max_paths > lim->max_outlier_paths)
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT,
                        "config.outlier_max_paths %u exceeds limits.max_outlier_paths %u the arena was "
                        "sized for", c->outlier_max_paths, lim->max_outlier_paths);
    if (c->outlier_max_path_edges > lim->max_outlier_path_edges)
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT,
                        "config.outlier_max_path_edges %u exceeds limits.max_outlier_path_edges %u the "
                        "arena was sized for", c->outlier_max_path_edges, lim->max_outlier_path_edges);
    if (!(c->gps_eps_m >= 0.0 && isfinite(c->gps_eps_m)) || !(c->gps_ratio_max >= 1.0 && isfinite(c->gps_ratio_max)))
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT, "config.gps_eps_m >= 0 and gps_ratio_max >= 1");
    if (c->policy < VFSLAM_POLICY_ON_DEMAND || c->policy > VFSLAM_POLICY_TIME_BUDGET || c->policy_every_n == 0 ||
        !(c->policy_budget_ms > 0.0 && isfinite(c->policy_budget_ms)))
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT,
                        "config.policy unknown, policy_every_n == 0 or policy_budget_ms <= 0");
    if (c->certify < VFSLAM_CERTIFY_OFF || c->certify > VFSLAM_CERTIFY_RESTART)
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT, "config.certify %d unknown", (int)c->certify);
    if (!(c->certify_eta > 0.0 && c->certify_eta < 1e-3) || c->certify_escapes > 100)
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT,
                        "config.certify_eta must be in (0, 1e-3), certify_escapes in [0, 100]");
    if ((c->alloc == NULL) != (c->release == NULL))
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT,
                        "config.alloc and config.release: set both or neither");
    if (c->policy == VFSLAM_POLICY_TIME_BUDGET && !c->clock_ms && !vfs_platform_has_clock())
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT,
                        "config.policy TIME_BUDGET needs config.clock_ms: this platform has no clock");
    return VFSLAM_OK;
}

/* Does the buffer hold a live handle?  Its magic, and its first region where vfslam_init put it
 * (so that stale bytes which only happen to match the magic are not taken for one). */
static int holds_live_handle(const unsigned char *base, size_t bytes)
{
    const struct vfslam *old = (const struct vfslam *)(const void *)base;
    uintptr_t ids, first = (uintptr_t)base + vfs_align16(sizeof(struct vfslam));
    if (bytes < sizeof *old || old->magic != VFS_MAGIC) return 0;
    ids = (uintptr_t)(const void *)old->node_ids;
    return ids == first;
}

int vfslam_init(void *buffer, size_t bytes, const vfslam_limits *limits,
                const vfslam_config *config, vfslam_t **out)
{
    layout L;
    unsigned char *base = buffer;
    struct vfslam *slam;
    vfslam_config cfg;
    vfslam_limits lim;
    int rc;
    uint32_t k;

    if (!buffer || !limits || !out) return VFSLAM_ERR_INVALID_ARGUMENT;
    if (((uintptr_t)buffer & 7u) != 0) return VFSLAM_ERR_BAD_ALIGNMENT;
    rc = compute_layout(limits, &L);
    if (rc != VFSLAM_OK) return rc;
    if (bytes < L.total) return VFSLAM_ERR_BUFFER_TOO_SMALL;
    if (holds_live_handle(base, bytes)) return VFSLAM_ERR_LIVE_HANDLE;
    lim = *limits;
    lim.max_outlier_paths = vfs_limit_outlier_paths(limits);
    lim.max_outlier_path_edges = vfs_limit_outlier_path_edges(limits);
    if (config) {
        cfg = *config;
    } else { /* the defaults, within what the arena was sized for */
        vfslam_config_default(&cfg);
        if (cfg.outlier_max_paths > lim.max_outlier_paths) cfg.outlier_max_paths = lim.max_outlier_paths;
        if (cfg.outlier_max_path_edges > lim.max_outlier_path_edges)
            cfg.outlier_max_path_edges = lim.max_outlier_path_edges;
    }
    rc = check_config(NULL, &cfg, &lim);
    if (rc != VFSLAM_OK) return rc;

    /* The first region is 8-byte aligned by contract; the others are offsets from it, so the
     * doubles inside are 8-byte aligned too, which is all C99 needs here. */
    slam = (struct vfslam *)(void *)base;
    memset(slam, 0, sizeof *slam);
    slam->magic = VFS_MAGIC;
    slam->limits = lim;
    slam->config = cfg;
    slam->node_ids = (int64_t *)(void *)(base + L.ids);
    slam->node_time = (double *)(void *)(base + L.times);
    slam->pose = (vfslam_pose *)(void *)(base + L.poses);
    slam->pose_source = base + L.sources;
    slam->pose_edge = (uint32_t *)(void *)(base + L.pose_edges);
    slam->order.block_of = (int32_t *)(void *)(base + L.order);
    slam->id_slots = (uint32_t *)(void *)(base + L.slots);
    slam->id_capacity = L.id_capacity;
    slam->edges = (vfs_edge_rec *)(void *)(base + L.edges);
    slam->checks = (vfs_check *)(void *)(base + L.checks);
    slam->gps = (vfs_gps_rec *)(void *)(base + L.gps);
    slam->scratch.base = base + L.scratch;
    slam->scratch.size = L.scratch_bytes;
    for (k = 0; k < L.id_capacity; ++k) slam->id_slots[k] = VFS_NO_INDEX;
    *out = slam;
    return VFSLAM_OK;
}

int vfslam_deinit(vfslam_t *slam)
{
    if (!slam || slam->magic != VFS_MAGIC) return VFSLAM_ERR_INVALID_ARGUMENT;
    /* the handle holds no heap between calls: ending it is forgetting it */
    slam->magic = 0;
    return VFSLAM_OK;
}

int vfslam_set_config(vfslam_t *slam, const vfslam_config *config)
{
    int rc;
    if (!slam || slam->magic != VFS_MAGIC) return VFSLAM_ERR_INVALID_ARGUMENT;
    if (!config) return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT, "config is NULL");
    rc = check_config(slam, config, &slam->limits);
    if (rc != VFSLAM_OK) return rc;
    if (config->eps_thres != slam->config.eps_thres) {
        /* §2's degenerate cases depend on eps: re-derive every edge's equations, O(m).  A dry
         * run first, so a failure changes nothing. */
        uint32_t k;
        for (k = 0; k < slam->edge_count; ++k) {
            vfs_edge_rec trial = slam->edges[k];
            if (vfs_edge_equations(&trial, k, config->eps_thres, NULL) != VFSLAM_OK)
                return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT,
                                "config.eps_thres %g makes edge %u's equations non-finite",
                                config->eps_thres, k);
        }
        for (k = 0; k < slam->edge_count; ++k)
            (void)vfs_edge_equations(&slam->edges[k], k, config->eps_thres, NULL);
    }
    slam->config = *config;
    vfs_clear_error(slam);
    return VFSLAM_OK;
}

int vfslam_get_config(const vfslam_t *slam, vfslam_config *config)
{
    if (!slam || slam->magic != VFS_MAGIC) return VFSLAM_ERR_INVALID_ARGUMENT;
    if (!config) return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "config is NULL");
    *config = slam->config;
    return VFSLAM_OK;
}
