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
#include "core/format.h"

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
/* x rounded up to the arena's alignment, 16 bytes (SIZE_MAX stays SIZE_MAX) */
static inline size_t vfs_align16(size_t x)
{
    return (x == SIZE_MAX || x > SIZE_MAX - 15u) ? SIZE_MAX : (x + 15u) & ~(size_t)15u;
}
/* largest |dx|, |dy|, |dtheta|, GPS coordinate or std accepted (vfslam_add_*: NOT_FINITE beyond) */
#define VFS_MAX_TRANSLATION 1e9
#define VFS_ERROR_MESSAGE_BYTES 256

/* §6 path settings: the config's defaults and ranges (vfslam_config_default, check_config), which
 * are also what vfslam_limits.max_outlier_paths / max_outlier_path_edges mean by 0 and allow */
#define VFS_DEFAULT_OUTLIER_PATHS 12u
#define VFS_DEFAULT_OUTLIER_PATH_EDGES 64u
#define VFS_MIN_OUTLIER_PATHS 2u
#define VFS_MAX_OUTLIER_PATHS 1000u
#define VFS_MIN_OUTLIER_PATH_EDGES 2u
#define VFS_MAX_OUTLIER_PATH_EDGES 100000u

/* the path settings an arena is sized for: the limits' fields, 0 read as the default */
static inline uint32_t vfs_limit_outlier_paths(const vfslam_limits *l)
{
    return l->max_outlier_paths ? l->max_outlier_paths : VFS_DEFAULT_OUTLIER_PATHS;
}
static inline uint32_t vfs_limit_outlier_path_edges(const vfslam_limits *l)
{
    return l->max_outlier_path_edges ? l->max_outlier_path_edges : VFS_DEFAULT_OUTLIER_PATH_EDGES;
}

/* One complex coefficient of one equation: row `row`, unknown `col` (a virtual node; unused:
 * VFS_NO_INDEX).  Derived from the edge when a system needs it (vfs_edge_triplets), not stored. */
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

/* One accepted edge, 176 bytes: the measurement and what the solve reads of it on every
 * evaluation; what it reads once a solve is derived again (DESIGN.md "Arena layout"): the
 * covariance Sigma of (dx, dy, dtheta) in i's frame (vfs_edge_cov), §2's coefficients
 * (vfs_edge_triplets), §8.1's full residual covariances (vfs_edge_residual_covariances). */
typedef struct vfs_edge_rec {
    uint32_t from, to;          /* dense node indices */
    double dx, dy, dtheta;
    double info[6];             /* as given: I11 I12 I13 I22 I23 I33 */
    double sqrt_info[6];        /* upper-triangular U with U'U = info: U11 U12 U13 U22 U23 U33 */
    double sigma2_scalar;       /* §3: (tr Sigma_tt + Sigma_thth) / 2 */
    double cos_dtheta, sin_dtheta; /* of the measured rotation, for the error's every evaluation */
    /* §8.1: each equation's residual variance, the rotation-invariant half-trace (xx + yy) / 2 of
     * its 2x2 covariance in i's frame (what vfs_equation_weight uses) */
    double eq_s2[VFS_EQ_PER_EDGE];
    uint8_t sensor;
    uint8_t kind[VFS_EQ_PER_EDGE];   /* vfs_triangle_kind */
} vfs_edge_rec;

/* §6: the committed verdict on one edge (vfslam_get_edge_status expands it) */
typedef struct vfs_check {
    uint8_t verdict;            /* vfslam_verdict */
    uint8_t components;         /* bit 0 x, bit 1 y, bit 2 theta: where the paths disagreed */
    uint16_t paths, disagreeing;
    uint8_t robust;             /* 1: the robust polish (GNC-TLS) gave this verdict */
    float chi2;
    float innovation;           /* the innovation test's dchi2 at the solution (solve/robust.c); NAN: not run */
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

/* The Gauss-Newton polish's node ordering kept between streaming solves (issue 16; DESIGN.md
 * "Streaming"): AMD's permutation of the blocks it covered, with the nodes added since appended in
 * the order they arrived.  Any permutation is a valid elimination order, so the kept one is only
 * ever a question of fill: the analyses (the block Cholesky's, solve/normal_equations.c, and the
 * QR's, linalg/qr.c) run AMD again when the appended order's factor has grown past
 * VFS_ORDER_FILL_SLACK over what the last AMD gave for its size (vfs_order_fits). */
typedef struct vfs_order {
    int32_t *block_of;      /* the arena's, max_nodes entries: natural block -> permuted block */
    uint32_t blocks;        /* blocks it orders (0: none; the next analysis runs AMD) */
    int gauge;              /* the gauge mode it was made for (node 0 fixed, or GPS) */
    double fresh_work, fresh_hnz; /* the factor's work (sum of squared block column counts) and
                                   * H's block entries at the last AMD */
} vfs_order;

#define VFS_ORDER_FILL_SLACK 0.10
/* 1 when a factor of `work` (sum of squared block column counts) on a pattern of `hnz` block
 * entries stays within the slack of the last AMD's work scaled to this size: as hnz^1.5, nested
 * dissection's law on a planar graph (a map is one, nearly) */
static inline int vfs_order_fits(const vfs_order *o, double work, double hnz)
{
    double r = hnz / o->fresh_hnz, bound = (1.0 + VFS_ORDER_FILL_SLACK) * o->fresh_work;
    return work * work <= bound * bound * r * r * r; /* work <= bound r^1.5, squared */
}

/* The solve's heap account (core/heap.h): the largest live heap any of its factorisations was
 * predicted to hold (vfs_heap_admit), reported as vfslam_solve_stats.solve_bytes_predicted. */
typedef struct vfs_heap {
    size_t predicted;
    size_t held;        /* the stages' own blocks alive now (vfs_stage_alloc), at glibc's footprint */
} vfs_heap;

struct vfslam {
    uint32_t magic;
    vfslam_limits limits;       /* as given, the §6 path settings resolved (never 0) */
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
    vfs_gps_rec *gps;
    int gps_mode;               /* 0 none yet, 1 geodetic, 2 local */
    double gps_origin_lat, gps_origin_lon;

    vfs_check *checks;          /* §6 verdict of the last solve, one per edge */

    vfs_scratch scratch;
    int has_solution;
    uint32_t solved_nodes, solved_edges; /* the graph's size at the last successful solve */
    uint32_t closures_since_solve;       /* loop closures added since then (streaming policy) */
    uint32_t cycle_edges_since_solve;    /* edges since then that did not bring a new pose */
    uint32_t solved_gps;                 /* GPS fixes at the last successful solve */
    int cycle_tested;                    /* the last solve's verdicts came from the §6 test */
    uint32_t cycle_test_edges;           /* edges at the last whole-graph §6 cycle test */
    uint32_t reexamine_next;             /* the edge a streaming update re-examines from (solve.c) */
    vfs_georef georef;                   /* §5: committed with the last solve that had GPS */
    int georef_valid;
    vfslam_solve_stats last_stats;
    /* TIME_BUDGET (solve.c, DESIGN.md "Time budget"; last_stats.budget_cut says whether the last
     * solve stopped before it converged): what one polish iteration costs, what the last
     * whole-graph cycle test took (0: not measured yet) */
    double budget_iteration_ms;
    double budget_credit_ms;  /* budget the cut updates left unused, for an iteration longer than one */
    double cycle_test_ms;
    vfs_heap heap;                       /* the current solve's heap account (vfs_stage_of) */
    vfs_order order;                     /* the polish's node ordering, kept between updates */

    char message[VFS_ERROR_MESSAGE_BYTES];
};

#define VFS_MAGIC 0x76667331u /* "vfs1" */

/*
 * What a stage of a solve is given (DESIGN.md "Stages"), instead of the handle: the graph as a
 * read-only view of the committed records, with the edges in use during this solve; the
 * settings; the stage's scratch; and where a failure says why.  The dispatcher (solve/solve.c)
 * builds both from the handle; a test can build them from arrays of its own.
 */
typedef struct vfs_graph {
    uint32_t node_count, edge_count, gps_count;
    const int64_t *node_ids;
    const vfs_edge_rec *edges;
    const vfs_gps_rec *gps;
    const uint8_t *active;        /* the edges this solve uses (1) and leaves out (0); NULL: all */
} vfs_graph;

typedef struct vfs_stage {
    const vfs_graph *graph;
    const vfslam_config *config;  /* also the allocator: config->alloc / release (core/heap.h) */
    vfs_scratch *scratch;
    char *message;                /* VFS_ERROR_MESSAGE_BYTES: the handle's vfslam_last_error() */
    vfs_heap *heap;               /* the solve's heap account; NULL: none kept */
    /* a streaming time budget's deadline on config.clock_ms's clock (0: none): a stage that can
     * stop part-way checks it and returns VFS_DEADLINE_PASSED, leaving its outputs as they were */
    double deadline_ms;
    double (*clock_ms)(const vfslam_config *config); /* the solve's clock (solve/stage.c) */
} vfs_stage;

/* a stage stopped for the deadline (internal, never returned by a public function) */
#define VFS_DEADLINE_PASSED 1

/* has S's deadline passed? */
static inline int vfs_deadline_passed(const vfs_stage *S)
{
    return S->deadline_ms > 0.0 && S->clock_ms && S->clock_ms(S->config) > S->deadline_ms;
}

/* the view of a handle's committed graph, every edge in use */
static inline vfs_graph vfs_graph_of(const struct vfslam *slam)
{
    vfs_graph G;
    G.node_count = slam->node_count;
    G.edge_count = slam->edge_count;
    G.gps_count = slam->gps_count;
    G.node_ids = slam->node_ids;
    G.edges = slam->edges;
    G.gps = slam->gps;
    G.active = NULL;
    return G;
}

/* the stage a handle's solve gives: `G` (a view of the handle's graph), its config, scratch and
 * message, and the handle's heap account, started afresh (one vfs_stage_of a solve) */
static inline vfs_stage vfs_stage_of(struct vfslam *slam, const vfs_graph *G)
{
    vfs_stage S;
    S.graph = G;
    S.config = &slam->config;
    S.scratch = &slam->scratch;
    S.message = slam->message;
    slam->heap.predicted = slam->heap.held = 0;
    S.heap = &slam->heap;
    S.deadline_ms = 0.0;
    S.clock_ms = NULL;
    return S;
}

/* the stage uses edge k? */
static inline int vfs_graph_edge_used(const vfs_graph *G, uint32_t k)
{
    return !G->active || G->active[k];
}

/* error.c: set the handle's message and return `code`.  The format is core/format.h's printf
 * subset (%d %u %s %g with l, ll and z), checked by the compiler as printf's. */
int vfs_fail(struct vfslam *slam, int code, const char *fmt, ...) VFS_FORMAT_CHECK(3, 4);
/* OUT_OF_MEMORY, SCRATCH or SOLVE_MEMORY_LIMIT: a stage that fails so fails the solve, even where a stage's other
 * failures have a fallback, so that no answer depends on whether memory was there */
static inline int vfs_resource_error(int rc)
{
    return rc == VFSLAM_ERR_OUT_OF_MEMORY || rc == VFSLAM_ERR_SCRATCH || rc == VFSLAM_ERR_SOLVE_MEMORY_LIMIT;
}
int vfs_vfail(struct vfslam *slam, int code, const char *fmt, va_list ap);
void vfs_clear_error(struct vfslam *slam);
/* error.c: the same for a read-back call, on its const handle (a success leaves the message
 * as it was, so that the message of a failed solve survives reading the poses it kept) */
int vfs_fail_read(const struct vfslam *slam, int code, const char *fmt, ...) VFS_FORMAT_CHECK(3, 4);
/* the same for a stage: its message is the handle's */
int vfs_stage_fail(const vfs_stage *S, int code, const char *fmt, ...) VFS_FORMAT_CHECK(3, 4);
void vfs_stage_clear_error(const vfs_stage *S);


/* chi2.c: the g2o objective at the given poses (one per node), over the edges in use */
double vfs_chi2_of(const vfs_graph *G, const vfslam_pose *poses);
/* e'Omega e of one edge at `pose`; sum of the GPS factors' squared normalised errors (east/north);
 * how many edges the graph uses */
double vfs_edge_chi2(const vfs_edge_rec *E, const vfslam_pose *pose);
double vfs_gps_chi2(const vfs_graph *G, const vfslam_pose *pose);
uint32_t vfs_graph_used_count(const vfs_graph *G);
/* chi2.c: the polish's objective: chi2, plus sum |p - g|^2 / sigma^2 over GPS fixes when !gauge */
double vfs_polish_objective(const vfs_graph *G, const vfslam_pose *pose, int gauge);
/* chi2.c: the g2o error of edge E at the poses (and its Jacobians), the measurement's cos/sin
 * taken from the record */
void vfs_edge_error(const vfs_edge_rec *E, const vfslam_pose *pose, double e[3]);
void vfs_edge_jacobians(const vfs_edge_rec *E, const vfslam_pose *pose, double e[3], double Ji[9],
                        double Jj[9]);

/* scratch.c: the solve scratch, a bump allocator (the plan of its size: solve/plan.c) */
void vfs_scratch_reset(vfs_scratch *s);
void *vfs_scratch_alloc(vfs_scratch *s, size_t bytes); /* 16-byte aligned, NULL when full */


#ifdef __cplusplus
}
#endif

#endif /* VFSLAM_INTERNAL_H */
