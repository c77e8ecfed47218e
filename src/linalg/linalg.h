/*
 * The real least-squares systems the solvers build in the arena's scratch, and the sparse QR
 * that solves them (docs/ALGORITHM.md §4: a complex coefficient a + b i on the unknown x + y i becomes
 * the block [[a, -b], [b, a]] on rows (Re, Im) and columns (x, y)).
 */
#ifndef VFSLAM_LINALG_H
#define VFSLAM_LINALG_H

#include <cs.h>

#include "core/heap.h"
#include "core/internal.h"

/* A sparse system being assembled: entries in row order, then compressed to CSC in place (the
 * matrix's row indices and values are the entries' arrays: adding entries again overwrites it). */
typedef struct vfs_rsys {
    int rows, cols, rows_cap;
    int nnz, nnz_cap;
    int *ti, *tj;
    double *tx;
    int nrhs;
    double *rhs;        /* rows_cap x nrhs, column-major */
    int overflow;       /* set when an add exceeded a capacity (or came after the compression) */
    int compressed;     /* the entries' arrays hold A: compressing again is a no-op */
    cs_di A;            /* the compressed matrix: A.p its own, A.i = ti and A.x = tx */
    int *next;          /* compression workspace, cols + 1 */
} vfs_rsys;

int vfs_rsys_init(vfs_rsys *sys, vfs_scratch *scratch, int rows_cap, int cols, int nnz_cap, int nrhs);

/* next row index; the row's rhs entries start at zero */
int vfs_rsys_new_row(vfs_rsys *sys);

/* one entry; zeros are stored too, so a pattern stays fixed across refactorisations */
void vfs_rsys_add(vfs_rsys *sys, int row, int col, double value);

/* forget the rows and entries (the capacities and arrays stay) */
void vfs_rsys_clear(vfs_rsys *sys);

/* complex coefficient (re + im i) * w on complex unknown `ccol` in complex row `crow`:
 * real rows 2 crow, 2 crow + 1 and columns 2 ccol, 2 ccol + 1 (exact zeros of re or im skipped) */
void vfs_rsys_add_complex(vfs_rsys *sys, int crow, int ccol, double re, double im, double w);

/* sys->A = the CSC matrix of the entries (duplicates summed), in the entries' own arrays (the
 * entries are gone after it: a refill starts with vfs_rsys_clear, an add before it is refused as
 * an overflow; a second compression is a no-op); no allocation */
void vfs_rsys_compress(vfs_rsys *sys);

/* the rhs column k */
double *vfs_rsys_rhs(vfs_rsys *sys, int k);

/*
 * Sparse QR of A (m x n, columns `bs` to a node), multifrontal on the node graph (qr.c): the
 * analysis orders the blocks (AMD on A'A's block pattern) and derives every front's structure and
 * size; each factorisation triangularises the fronts by Householder reflections with the
 * right-hand side alongside, keeping R and Q'b (not Q), so it serves one right-hand side.  The
 * analysis and the factor are heap blocks from config.alloc.
 */
typedef struct vfs_qr {
    int m, n, bs, nb;            /* rows, columns, columns a block, blocks */
    /* the analysis */
    int *perm, *iperm;           /* permuted block -> natural block, and back */
    int *post, *parent;          /* the blocks' elimination tree and a postorder of it */
    int *children, *child_head, *sibling;
    int *Rp, *Ri;                /* R's block row k: blocks Ri[Rp[k] .. Rp[k+1]), k first, ascending */
    int *row_start, *row_list;   /* A's rows by their first block in the order */
    int nnz;                     /* A's entries (duplicates counted) */
    int *At_p, *At_j, *At_src;   /* A by rows (At_j: after the analysis, the entry's column in its
                                    row's front), and the entry at each place */
    int *Bp, *Bi;                /* the distinct blocks of each row */
    int *front_rows, *contrib_rows; /* rows of each front and of the contribution it leaves */
    int *contrib_first, *contrib_lead; /* each contribution row's first column (in its columns) */
    int *pos, *count, *pivot_col, *colmap, *slot, *ucol, *uinv; /* one front's workspace */
    int width_max, rows_max;     /* the widest front (columns + 1), the tallest */
    size_t front_values, stack_values; /* doubles of the largest front and of the stack's peak */
    size_t own_values;           /* doubles of the largest block of a front's own rows */
    int deficient_column;        /* a column no row determines (structurally), or -1 */
    cs_di *C;                    /* the permuted block pattern of A'A (upper, with the diagonal) */
    cs_dis *S;                   /* cs_schol(0, C): the tree and R's block row counts (CSparse's) */
    size_t analysis_bytes;       /* CSparse's transient heap while the analysis orders (a bound) */
    void *symbolic, *pattern;    /* the analysis' two heap blocks */
    size_t symbolic_bytes, pattern_bytes;
    /* the factorisation */
    void *numeric;
    size_t numeric_bytes;
    double *Rx, *xp;             /* R with Q'b (block row k: bs rows of bs w + 1), the solution in order */
    size_t nnz_v, nnz_r, bytes;
    int rank_column;             /* on RANK_DEFICIENT: the original column of the first tiny pivot */
    const vfslam_config *config;
} vfs_qr;

/* The heap CSparse's blocks take (glibc's footprint, core/heap.h), from CSparse's own sizes: a
 * cs_di of `cols` columns and room for `nzmax` entries (values: doubles too; triplet: column
 * indices instead of pointers), and the analysis' and factorisation's arrays (linalg/predict.c). */
size_t vfs_cs_matrix_bytes(int cols, int nzmax, int values, int triplet);
/* what CSparse's cs_di_multiply(A, B) holds at its peak besides its operands (C = A B has the
 * column pointers Cp, known after one product: the growth of C by doubling is replayed) */
size_t vfs_cs_multiply_bytes(const cs_di *A, const cs_di *B, const int *Cp);
/* cs_di_amd(order 1, C) on a symmetric n x n pattern of nz entries, at its peak (a bound) */
size_t vfs_cs_amd_bytes(int n, int nz);
/* the symbolic analysis a cs_di_schol(order, .) of an n x n matrix leaves */
size_t vfs_cs_schol_bytes(int n, int order);
/* QR (qr.c) at glibc's footprint: the analysis' blocks (and the pattern and tree it keeps); the
 * factorisation's at its peak (the factor and its workspace); what it holds between them */
size_t vfs_qr_symbolic_bytes(const vfs_qr *qr);
size_t vfs_qr_numeric_bytes(const vfs_qr *qr);
size_t vfs_qr_held_bytes(const vfs_qr *qr);
/* what the analysis' CSparse calls held beyond the factor's block (a bound; 0 when smaller) */
size_t vfs_qr_workspace_bytes(const vfs_qr *qr);

/* The analysis of A (m x n) from its nnz entries (ti[k], tj[k]) in any order, duplicates summed
 * (a vfs_rsys before compression: no CSC is formed).  The blocks are ordered by AMD, or with
 * `order` by the order it keeps between solves (made for `gauge`; core/internal.h), which is then
 * updated.  Errors OUT_OF_MEMORY, NUMERICAL (an inconsistent analysis: cannot happen). */
int vfs_qr_analyze(vfs_qr *qr, int m, int n, int nnz, const int *ti, const int *tj, int bs,
                   vfs_order *order, int gauge, const vfslam_config *config);

/* R and Q'b for the entries' values tx (the analysed pattern) and b (length m); RANK_DEFICIENT
 * (rank_column set), NUMERICAL (not finite), OUT_OF_MEMORY (the factor's block, at the first) */
int vfs_qr_factor(vfs_qr *qr, const double *tx, const double *b);

/* R's block row k (permuted) of the last vfs_qr_factor: bs rows of bs w + 1 values over the
 * blocks Ri[Rp[k] ..] (k first), the last column (Q'b)_k */
const double *vfs_qr_row_block(const vfs_qr *qr, int k);

/* x = argmin |A x - b| for the b of the last vfs_qr_factor (x: length n) */
void vfs_qr_solve(const vfs_qr *qr, double *x);

/* x = (R'R)^-1 A'b with the R of the last vfs_qr_factor and another A (the same pattern) and b:
 * the seminormal equations, a chord step where A changed since (solve/polish.c); returns
 * 1/2 (A'b)' x, what the quadratic model promises for x */
double vfs_qr_seminormal(const vfs_qr *qr, const int *ti, const int *tj, const double *tx,
                         const double *b, double *x);

void vfs_qr_free(vfs_qr *qr);


/*
 * Up-looking sparse Cholesky C = L L' of a symmetric matrix given by its upper triangle in
 * natural order (cholesky.c), on CSparse's symbolic analysis (cs_schol(0, C): elimination tree
 * and column counts).  Unlike cs_chol it allocates L once and refactorises into it, and it says
 * why it failed: OUT_OF_MEMORY when its one allocation fails, RANK_DEFICIENT with the column when
 * a pivot is not positive.
 */
typedef struct vfs_chol {
    int n;
    int *Lp, *Li;        /* column pointers (from the column counts) and row indices */
    double *Lx;
    int *cursor, *stack, *mark; /* workspaces, n each */
    double *x;           /* dense work vector, n */
    int failed_column;   /* on RANK_DEFICIENT */
    size_t bytes;        /* heap of this factor */
    const vfslam_config *config; /* whose allocator holds it (core/heap.h) */
} vfs_chol;

/* The pattern of row k of L, in stack[top..n-1] (topological order; returns top), from column k
 * of the upper triangle C and the elimination tree `parent`; mark[] must hold no k yet. */
int vfs_row_reach(const cs_di *C, int k, const int *parent, int *stack, int *mark);

/* the bytes vfs_chol_alloc asks for */
size_t vfs_chol_request(const cs_dis *S, int n);
int vfs_chol_alloc(vfs_chol *F, const cs_dis *S, int n, const vfslam_config *config);
int vfs_chol_factor(vfs_chol *F, const cs_di *C, const cs_dis *S);
void vfs_chol_solve(const vfs_chol *F, double *b); /* b := C^-1 b */
void vfs_chol_free(vfs_chol *F);

/*
 * The same factorisation in 3x3 blocks (block_cholesky.c), for systems with three unknowns a node:
 * H is given by its block pattern (an nb x nb CSC upper triangle, columns sorted) and 9 values a
 * block entry in Hx (row-major; diagonal blocks whole), S = cs_schol(0, pattern).  L is stored
 * the same way, 9 values a block, the lower-triangular diagonal block first in each column.
 */
typedef struct vfs_bchol {
    int nb;
    int *Lp, *Li;
    double *Lx;
    double *Hx;          /* H's values, filled by the caller, 9 a block entry of the pattern */
    double *X;           /* dense block work vector, 9 nb */
    int *cursor, *stack, *mark;
    int failed_block;    /* on RANK_DEFICIENT */
    size_t bytes;        /* heap of this factor (H's values included) */
    const vfslam_config *config; /* whose allocator holds it (core/heap.h) */
} vfs_bchol;

/* the bytes vfs_bchol_alloc / vfs_bchol4_alloc ask for (bs = 3 or 4) */
size_t vfs_bchol_request(const cs_dis *S, int nb, int hnz, int bs);
int vfs_bchol_alloc(vfs_bchol *F, const cs_dis *S, int nb, int hnz, const vfslam_config *config);
int vfs_bchol_factor(vfs_bchol *F, const cs_di *H, const cs_dis *S);
void vfs_bchol_solve(const vfs_bchol *F, double *b); /* b := H^-1 b, 3 nb values */
void vfs_bchol_free(vfs_bchol *F);                    /* either block size */

/* Selected inversion: the blocks of H^-1 on L's block pattern into Zx (9 values a block entry of
 * L, in L's order), from a factor of vfs_bchol_factor; uses F's work vector.  NUMERICAL if the
 * pattern is not a filled graph (cannot happen for a factor of this file). */
int vfs_bchol_selinv(const vfs_bchol *F, double *Zx);
/* block (i, k) of H^-1 (row-major) from Zx, when the pair is in L's pattern (or i == k): 1, else 0 */
int vfs_bchol_selinv_block(const vfs_bchol *F, const double *Zx, int i, int k, double out[9]);

/* Y = L^-1 E_p, E_p the three unit columns of block p, on the elimination-tree path from p
 * (`parent`: the analysis' etree); Y has 9 nb values, zero outside the path on entry.  With two
 * such, H^-1(a, b) = vfs_bchol_path_product over a's path.  vfs_bchol_path_clear zeroes the path. */
void vfs_bchol_path_solve(const vfs_bchol *F, const int *parent, int p, double *Y);
void vfs_bchol_path_clear(const int *parent, int p, double *Y);
void vfs_bchol_path_product(const int *parent, int a, const double *Ya, const double *Yb, double Z[9]);

/* The same in 4x4 blocks (16 values a block entry, 4 nb values a vector), for the certificate. */
int vfs_bchol4_alloc(vfs_bchol *F, const cs_dis *S, int nb, int hnz, const vfslam_config *config);
int vfs_bchol4_factor(vfs_bchol *F, const cs_di *H, const cs_dis *S);
void vfs_bchol4_solve(const vfs_bchol *F, double *b);

/*
 * Least squares min |A x - b| by either backend, one interface for the solvers:
 * QR (qr.c, multifrontal on the node graph: the paper's choice, robust to the ill-conditioned
 * similar-triangle system) or Cholesky of the normal equations A'A (cs_schol / cs_chol: several
 * times faster on the well-conditioned decoupled and Gauss-Newton systems; DESIGN.md).
 */
typedef struct vfs_lsq {
    int use_cholesky;
    vfs_qr qr;
    cs_dis *S;           /* Cholesky: symbolic analysis of A'A (AMD order) */
    cs_di *AT, *AtA, *C; /* A', A'A, and A'A permuted (upper triangle) */
    struct vfs_chol *F;  /* the numeric factor (heap, one block) */
    double *work;        /* length n */
    double *ywork;       /* length n */
    size_t bytes;        /* the factor's bytes */
    int failed_column;   /* on RANK_DEFICIENT: an original column of A, or -1 */
    const vfslam_config *config; /* the allocator of the Cholesky factor */
} vfs_lsq;

/* The symbolic analysis of the system's matrix (QR: qr.c's on its entries, columns `bs` to a
 * node; Cholesky: compressed, then A', A'A and cs_schol); no numeric factor yet. */
int vfs_lsq_analyze(vfs_lsq *L, int use_cholesky, vfs_rsys *sys, int bs, vfs_scratch *scratch,
                    const vfslam_config *config);
/* vfs_lsq_analyze's QR on the block order `order` keeps between solves (vfs_qr_analyze) */
int vfs_lsq_analyze_ordered(vfs_lsq *L, vfs_rsys *sys, int bs, vfs_order *order, int gauge,
                            const vfslam_config *config);
/* The heap the analysis and every vfs_lsq_factor of it hold at their peak, from the analysis
 * alone (linalg/predict.c): what a stage gives vfs_heap_admit before the first factor. */
size_t vfs_lsq_predict(const vfs_lsq *L, const vfs_rsys *sys);
/* what an analysed and factorised L holds between factorisations */
size_t vfs_lsq_held(const vfs_lsq *L);
/* x = argmin |A x - b| for the system's matrix (the analysed pattern, refilled) and its first
 * right-hand side: the numeric factorisation (its factor allocated at the first) and the solve;
 * x is written only on success */
int vfs_lsq_factor_solve(vfs_lsq *L, vfs_rsys *sys, double *x);
void vfs_lsq_free(vfs_lsq *L);


#endif /* VFSLAM_LINALG_H */
