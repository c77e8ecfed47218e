/* The Gauss-Newton normal equations assembled block by block (normal_equations.c). */
#ifndef VFSLAM_NORMAL_EQUATIONS_H
#define VFSLAM_NORMAL_EQUATIONS_H

#include "linalg/linalg.h"

/* First of node k's three unknowns (x, y, theta) in a pose system; -1 for the gauge node, which
 * has none when `gauge` (node 0 fixed at the origin). */
static inline int vfs_pose_column(uint32_t k, int gauge)
{
    return gauge ? 3 * ((int)k - 1) : 3 * (int)k;
}

typedef struct vfs_normal {
    int gauge;          /* 1: node 0 is fixed and has no unknowns */
    int bs;             /* unknowns a node: 3 (poses), or 4 (the certificate: two complex numbers) */
    int blocks, n;      /* unknown nodes, scalar unknowns (bs a node) */
    int *block_of;      /* natural block -> permuted block (AMD on the node graph) */
    int *diag_slot;     /* per block: its diagonal block's entry in C (values: F.Hx) */
    int *edge_slot;     /* per edge: 2 x its block entry in C, + 1 when the entry is (j, i) (-1: none) */
    cs_di *C;           /* H's block pattern: node pairs, permuted, upper triangle, columns sorted */
    cs_dis *S;          /* cs_schol(0, C): done once */
    vfs_bchol F;        /* H's values and the 3x3-block factor, allocated once, refactorised every iteration */
    int failed_block;   /* on RANK_DEFICIENT: the natural block of the failing pivot */
    double *g, *w;      /* gradient (permuted) and the solve's work vector (scratch) */
    size_t bytes, nnz_l;
    int pairs;          /* used edges between two unknown nodes (the analysis' size) */
    const double *weight; /* per edge, scales its rows' contribution (0: left out, the pattern
                           * kept); NULL: every used edge at 1 (outliers/robust.c, innovation.c) */
} vfs_normal;

/* Ordering, pattern, slots and symbolic analysis for the used edges (and GPS when !gauge), then
 * the factor, once vfs_heap_admit accepted its prediction (for `stage`).
 * Errors: SCRATCH, OUT_OF_MEMORY, SOLVE_MEMORY_LIMIT (its message said). */
int vfs_normal_analyze(vfs_normal *N, const vfs_stage *S, int gauge, const char *stage);
/* The same pattern and analysis for `bs` unknowns a node (3 or 4; the factor's block size), the
 * caller holding `extra` bytes more beside it (counted into the prediction).  The assembly below
 * is for bs = 3; a caller with bs = 4 fills F.Hx and factorises itself. */
int vfs_normal_analyze_blocks(vfs_normal *N, const vfs_stage *S, int gauge, int bs,
                              const char *stage, size_t extra);
/* vfs_normal_analyze (bs 3) on the ordering `order` keeps between solves: its blocks, the nodes
 * added since after them, unless that factor's work (sum of squared column counts) exceeds by
 * more than VFS_ORDER_FILL_SLACK what the last AMD's would be at this size; then AMD, kept for
 * the next solve.  The order
 * is updated to what the analysis used.  Errors as vfs_normal_analyze. */
int vfs_normal_analyze_kept(vfs_normal *N, const vfs_stage *S, int gauge, const char *stage,
                            vfs_order *order);
/* The symbolic part alone (no factor allocated), and the heap it and its factor will hold at
 * their peak (vfslam_solve_bytes); vfs_normal_free frees it. */
int vfs_normal_symbolic(vfs_normal *N, const vfs_stage *S, int gauge, int bs);
size_t vfs_normal_predict(const vfs_normal *N);
/* the factor of an analysed N (what vfs_normal_analyze_blocks does after vfs_heap_admit) */
int vfs_normal_alloc(vfs_normal *N, const vfs_stage *S);

/* H = J'WJ (+ GPS factors) and g = J'We at `pose`; with lambda > 0, H + lambda diag(H). */
void vfs_normal_assemble(vfs_normal *N, const vfs_stage *S, const vfslam_pose *pose, double lambda);

/* One edge's whitened rows at `pose`: r and the blocks A_i, A_j (rows x 3, row-major) of
 * min |r + A_i dx_i + A_j dx_j|^2; returns the number of rows, 3 or VFS_EDGE_ROWS_MAX. */
#define VFS_EDGE_ROWS_MAX 4
typedef int (*vfs_edge_rows)(const vfs_stage *S, const vfs_edge_rec *E, const vfslam_pose *pose,
                             double r[VFS_EDGE_ROWS_MAX], double Ai[3 * VFS_EDGE_ROWS_MAX],
                             double Aj[3 * VFS_EDGE_ROWS_MAX]);

/* Gauss-Newton's: the g2o error and its Jacobians, whitened by U (U'U = Omega); 3 rows. */
int vfs_gauss_newton_rows(const vfs_stage *S, const vfs_edge_rec *E, const vfslam_pose *pose,
                          double r[VFS_EDGE_ROWS_MAX], double Ai[3 * VFS_EDGE_ROWS_MAX],
                          double Aj[3 * VFS_EDGE_ROWS_MAX]);

/* vfs_normal_assemble with another linearisation of the edges (the GPS factors as there). */
void vfs_normal_assemble_with(vfs_normal *N, const vfs_stage *S, const vfslam_pose *pose,
                              double lambda, vfs_edge_rows rows);

/* dx = -H^-1 g in the natural order (node k's unknowns at 3 (k - gauge)).  RANK_DEFICIENT when
 * H is not positive definite (failed_block says where). */
int vfs_normal_solve(vfs_normal *N, double *dx);

/* dx = -F^-1 g with the factor of the last vfs_normal_solve (not refactorised) and the g of the
 * last assembly; returns 1/2 g' F^-1 g, the decrease the quadratic model promises for dx. */
double vfs_normal_resolve(vfs_normal *N, double *dx);

void vfs_normal_free(vfs_normal *N);

/* The normal equations' factor from a QR of the polish's Jacobian (bs 3, the same edges and
 * GPS factors, last factorised plain): R'R = J'J = H, so L = R' is H's block Cholesky factor in
 * the QR's order.  N takes over the QR's block pattern and tree; its factor block comes from
 * config.alloc, its index arrays from the scratch; the values are R's, so no normal equations
 * are formed.  For the innovation test (vfs_budget.keep_factor).  Errors: SCRATCH,
 * OUT_OF_MEMORY, NUMERICAL (not a polish's QR). */
int vfs_normal_from_qr(vfs_normal *N, const vfs_stage *S, int gauge, vfs_qr *Q);
/* the heap vfs_normal_from_qr allocates for an analysed QR (its factor block) */
size_t vfs_normal_from_qr_bytes(const vfs_qr *Q);

/* The error of a failed vfs_normal_analyze / vfs_normal_solve, its message prefixed by `stage`:
 * CAPACITY (scratch), OUT_OF_MEMORY (CSparse), RANK_DEFICIENT naming the node not determined. */
int vfs_normal_error(const vfs_stage *S, int rc, const vfs_normal *N, const char *stage);

#endif /* VFSLAM_NORMAL_EQUATIONS_H */
