/*
 * The handle's layout inside the caller's arena, and the library-internal helpers shared between
 * modules.  Not installed; DESIGN.md "Arena layout" describes the same thing in prose.
 */
#ifndef VFSLAM_INTERNAL_H
#define VFSLAM_INTERNAL_H

#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include "vfslam/vfslam.h"

#ifdef __cplusplus
extern "C" {
#endif

#define VFS_NO_INDEX UINT32_MAX

/* Saturating size arithmetic for the memory plans: SIZE_MAX on overflow, and it stays there. */
static inline size_t vfs_size_add(size_t a, size_t b)
{
    return (a > SIZE_MAX - b) ? SIZE_MAX : a + b;
}
static inline size_t vfs_size_mul(size_t a, size_t b)
{
    return (a != 0 && b > SIZE_MAX / a) ? SIZE_MAX : a * b;
}
/* largest |dx|, |dy|, |dtheta|, GPS coordinate or std accepted (vfslam_add_*: NOT_FINITE beyond) */
#define VFS_MAX_TRANSLATION 1e9
#define VFS_ERROR_MESSAGE_BYTES 256

/* One complex coefficient of one equation: row `row`, unknown `col` (a virtual node). */
typedef struct vfs_ctriplet {
    uint32_t row;
    uint32_t col;
    double re, im;
} vfs_ctriplet;

/* §2: each edge owns two complex equations, each with at most three coefficients. */
#define VFS_EQ_PER_EDGE 2
#define VFS_TRIPLETS_PER_EQ 3
#define VFS_TRIPLETS_PER_EDGE (VFS_EQ_PER_EDGE * VFS_TRIPLETS_PER_EQ)

/* What §2 made of one of an edge's two triangles. */
typedef enum vfs_triangle_kind {
    VFS_TRIANGLE_REGULAR = 0,   /* p_iy - p_jv = w (p_ix - p_jv) */
    VFS_TRIANGLE_JV_AT_IX = 1,  /* |1 - j_v| < eps: p_ix = p_jv */
    VFS_TRIANGLE_JV_AT_IY = 2   /* |i - j_v| < eps: p_iy = p_jv */
} vfs_triangle_kind;

typedef struct vfs_edge_rec {
    uint32_t from, to;          /* dense node indices */
    double dx, dy, dtheta;
    double info[6];             /* as given: I11 I12 I13 I22 I23 I33 */
    double cov[6];              /* covariance of (dx, dy, dtheta) in i's frame (weights.c), same order */
    double sqrt_info[6];        /* upper-triangular U with U'U = info: U11 U12 U13 U22 U23 U33 */
    double sigma2_scalar;       /* §3: (tr Sigma_tt + Sigma_thth) / 2 */
    double cos_dtheta, sin_dtheta; /* of the measured rotation, for the error's every evaluation */
    /* §8.1: each equation's residual covariance in i's frame, 2x2 upper triangle (xx, xy, yy) */
    double eq_cov[VFS_EQ_PER_EDGE][3];
    uint8_t sensor;
    uint8_t kind[VFS_EQ_PER_EDGE];   /* vfs_triangle_kind */
} vfs_edge_rec;

/* §6: the committed verdict on one edge (vfslam_get_edge_status expands it) */
typedef struct vfs_check {
    uint8_t verdict;            /* vfslam_verdict */
    uint8_t components;         /* bit 0 x, bit 1 y, bit 2 theta: where the paths disagreed */
    uint16_t paths, disagreeing;
    float chi2;
} vfs_check;

typedef struct vfs_gps_rec {
    uint32_t node;
    uint8_t is_local;
    double latitude_deg, longitude_deg;
    double east_m, north_m;
    double std_m;
} vfs_gps_rec;

/* z -> scale e^{i rotation} z + (east + i north): local map frame into GPS east/north */
typedef struct vfs_georef {
    double scale, rotation, east, north;
} vfs_georef;

/* A bump allocator over the solve scratch region of the arena. */
typedef struct vfs_scratch {
    unsigned char *base;
    size_t size;
    size_t used;
    size_t peak;
} vfs_scratch;

struct vfslam {
    uint32_t magic;
    vfslam_limits limits;
    vfslam_config config;

    uint32_t node_count, edge_count, gps_count;

    /* nodes, dense index order */
    int64_t *node_ids;
    double *node_time;
    vfslam_pose *pose;
    uint8_t *pose_source;       /* vfslam_pose_source */
    uint32_t *pose_edge;        /* the edge a PROPAGATED pose came through (for roll-back) */

    /* open-addressing id -> index table, capacity a power of two >= 2 * max_nodes */
    uint32_t *id_slots;
    uint32_t id_capacity;

    vfs_edge_rec *edges;
    vfs_ctriplet *triplets;     /* VFS_TRIPLETS_PER_EDGE per edge; unused: col = VFS_NO_INDEX */
    vfs_gps_rec *gps;
    int gps_mode;               /* 0 none yet, 1 geodetic, 2 local */
    double gps_origin_lat, gps_origin_lon;

    vfs_check *checks;          /* §6 verdict of the last solve, one per edge */
    /* during a solve: which edges the stages use (scratch); NULL means all */
    const uint8_t *active;

    vfs_scratch scratch;
    int has_solution;
    uint32_t solved_nodes, solved_edges; /* the graph's size at the last successful solve */
    uint32_t closures_since_solve;       /* loop closures added since then (streaming policy) */
    uint32_t cycle_edges_since_solve;    /* edges since then that did not bring a new pose */
    uint32_t solved_gps;                 /* GPS fixes at the last successful solve */
    int cycle_tested;                    /* the last solve's verdicts came from the §6 test */
    uint32_t cycle_test_edges;           /* edges at the last whole-graph §6 cycle test */
    vfs_georef georef;                   /* §5: committed with the last solve that had GPS */
    int georef_valid;
    vfslam_solve_stats last_stats;

    char message[VFS_ERROR_MESSAGE_BYTES];
};

#define VFS_MAGIC 0x76667331u /* "vfs1" */

/* the stages of a solve use edge k? */
static inline int vfs_edge_used(const struct vfslam *slam, uint32_t k)
{
    return !slam->active || slam->active[k];
}

/* error.c: set the handle's message and return `code` (printf-style). */
int vfs_fail(struct vfslam *slam, int code, const char *fmt, ...);
/* OUT_OF_MEMORY or CAPACITY: a stage that fails so fails the solve, even where a stage's other
 * failures have a fallback, so that no answer depends on whether memory was there */
static inline int vfs_resource_error(int rc)
{
    return rc == VFSLAM_ERR_OUT_OF_MEMORY || rc == VFSLAM_ERR_CAPACITY;
}
int vfs_vfail(struct vfslam *slam, int code, const char *fmt, va_list ap);
void vfs_clear_error(struct vfslam *slam);

/* graph.c */
uint32_t vfs_find_node(const struct vfslam *slam, int64_t id); /* VFS_NO_INDEX if absent */

/* A snapshot of the counts, to roll back a multi-call operation (a file load) as a whole. */
typedef struct vfs_checkpoint {
    uint32_t node_count, edge_count, gps_count;
    int gps_mode;
    double gps_origin_lat, gps_origin_lon;
    uint32_t closures_since_solve, cycle_edges_since_solve;
} vfs_checkpoint;
void vfs_checkpoint_take(const struct vfslam *slam, vfs_checkpoint *cp);
void vfs_checkpoint_restore(struct vfslam *slam, const vfs_checkpoint *cp);

/* chi2.c: the g2o objective at the given poses (one per node) */
double vfs_chi2_of(const struct vfslam *slam, const vfslam_pose *poses);
/* chi2.c: the g2o error of edge E at the poses (and its Jacobians), the measurement's cos/sin
 * taken from the record */
void vfs_edge_error(const vfs_edge_rec *E, const vfslam_pose *pose, double e[3]);
void vfs_edge_jacobians(const vfs_edge_rec *E, const vfslam_pose *pose, double e[3], double Ji[9],
                        double Jj[9]);

/* equations/triangles.c: §2, an edge's two equations (E->kind, E->eq_cov, the triplets) */
int vfs_edge_equations(vfs_edge_rec *E, uint32_t edge_index, double eps_thres,
                       vfs_ctriplet *triplets);

/* equations/weights.c: §3 and §8.1, the derived covariances of an edge; VFSLAM_OK or
 * VFSLAM_ERR_NOT_POSITIVE_DEFINITE (with the pivot in *bad_pivot) */
int vfs_edge_weights(vfs_edge_rec *E, double *bad_pivot);

/* arena.c: solve scratch */
void vfs_scratch_reset(vfs_scratch *s);
void *vfs_scratch_alloc(vfs_scratch *s, size_t bytes); /* 16-byte aligned, NULL when full */
size_t vfs_scratch_bytes(const vfslam_limits *limits);
/* outliers/cycle.c: an upper bound on the §6 stage's scratch for any valid config */
size_t vfs_outlier_scratch_bytes(size_t nodes, size_t edges);

/* geo: WGS84 geodetic <-> local east/north about an origin (GeographicLib or unavailable). */
int vfs_geo_available(void);
int vfs_geo_forward(double lat0, double lon0, double lat, double lon, double *east, double *north);
int vfs_geo_reverse(double lat0, double lon0, double east, double north, double *lat, double *lon);

#ifdef __cplusplus
}
#endif

#endif /* VFSLAM_INTERNAL_H */
