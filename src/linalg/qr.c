/*
 * §4 sparse QR, multifrontal in column blocks (linalg.h "vfs_qr"; DESIGN.md "Deviation: the QR
 * is the project's, multifrontal in node blocks").
 *
 * A's columns come `bs` to a node (a pose's x, y, theta; a virtual node's two complex numbers), so
 * the elimination works on the node graph: AMD on the block pattern of A'A orders the blocks, its
 * elimination tree (CSparse's cs_schol and cs_post) is visited in postorder, and each block k is
 * one dense frontal matrix: the rows of A whose first block (in that order) is k, stacked on the
 * contribution blocks its children left, over the columns of R's block row k (k, then the
 * ancestors it reaches).  Householder reflections triangularise the front, right-hand side
 * included; its first bs rows are R's block row k with (Q'b)_k, the rest (upper trapezoidal) is k's
 * contribution to its parent.  The rows are sorted by their first column, so a reflection spans
 * only the rows that reach its column (the staircase), and k's own rows are triangularised among
 * themselves first, so a row that reaches only far blocks joins the staircase there.  A front of
 * width W then costs about 8 W^2 flops against the block Cholesky's 3 W^2, where CSparse's
 * left-looking cs_qr (one scalar column at a time, Householder vectors kept) cost 25-90x the
 * Cholesky of A'A.
 *
 * Q is applied to b as the fronts are factorised and not kept, so a factorisation serves one
 * right-hand side (every caller solves one).  Which row pivots where is decided by the structure
 * alone, so the analysis' pass over the tree predicts every size the numeric pass uses, exactly:
 * R, the largest front and the peak of the contribution stack.  The analysis' two blocks, the
 * factor's and each factorisation's workspace come from config.alloc.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "linalg/linalg.h"

/* a pivot below this fraction of the largest one means the column is not determined */
#define VFS_RANK_TOLERANCE 1e-11

static size_t add(size_t a, size_t b) { return vfs_size_add(a, b); }

static int compare_int(const void *a, const void *b)
{
    int x = *(const int *)a, y = *(const int *)b;
    return (x > y) - (x < y);
}

/* A by rows from its entries (any order; duplicates kept, summed when assembled): At_p, At_j
 * with each row's columns ascending, At_src the entry at each place, and each row's distinct
 * blocks (Bp, Bi: the block structure every pass of the analysis walks) */
static void rows_of_entries(vfs_qr *Q, int nz, const int *ti, const int *tj, int *next)
{
    int i, k, p, q;
    memset(next, 0, sizeof(int) * (size_t)(Q->m + 1));
    for (k = 0; k < nz; ++k) ++next[ti[k] + 1];
    for (i = 0; i < Q->m; ++i) next[i + 1] += next[i];
    memcpy(Q->At_p, next, sizeof(int) * (size_t)(Q->m + 1));
    for (k = 0; k < nz; ++k) {
        p = next[ti[k]]++;
        Q->At_j[p] = tj[k];
        Q->At_src[p] = k;
    }
    /* insertion sort within each row: a row holds a few nodes' columns */
    for (i = 0; i < Q->m; ++i)
        for (p = Q->At_p[i] + 1; p < Q->At_p[i + 1]; ++p) {
            int j = Q->At_j[p], src = Q->At_src[p];
            for (q = p; q > Q->At_p[i] && Q->At_j[q - 1] > j; --q) {
                Q->At_j[q] = Q->At_j[q - 1];
                Q->At_src[q] = Q->At_src[q - 1];
            }
            Q->At_j[q] = j;
            Q->At_src[q] = src;
        }
    Q->Bp[0] = 0;
    for (i = 0; i < Q->m; ++i) {
        int last = -1, len = Q->Bp[i];
        for (p = Q->At_p[i]; p < Q->At_p[i + 1]; ++p) {
            int b = Q->At_j[p] / Q->bs;
            if (b != last) Q->Bi[len++] = b;
            last = b;
        }
        Q->Bp[i + 1] = len;
    }
}

/* The block pattern of A'A, compressed: every pair of blocks some row holds, natural (for AMD),
 * or permuted by iperm into the upper triangle with every diagonal block (for the tree) */
static cs_di *block_pattern(const vfs_qr *Q, int pairs, int permuted)
{
    int i, p, q, nb = Q->nb;
    cs_di *T = cs_di_spalloc(nb, nb, nb + pairs + 1, 1, 1), *C;
    if (!T) return NULL;
    for (i = 0; permuted && i < nb; ++i) cs_di_entry(T, i, i, 1.0);
    for (i = 0; i < Q->m; ++i)
        for (p = Q->Bp[i]; p < Q->Bp[i + 1]; ++p)
            for (q = p + 1; q < Q->Bp[i + 1]; ++q) {
                int a = Q->Bi[p], b = Q->Bi[q];
                if (permuted) {
                    a = Q->iperm[a];
                    b = Q->iperm[b];
                }
                cs_di_entry(T, a < b ? a : b, a < b ? b : a, 1.0);
            }
    if (!permuted && pairs == 0) cs_di_entry(T, 0, 0, 1.0);
    C = cs_di_compress(T);
    cs_di_spfree(T);
    return C;
}

/* AMD on the block graph of A'A: Q->perm (permuted block -> natural) and Q->iperm */
static int order_blocks(vfs_qr *Q, int pairs)
{
    int i, *P;
    cs_di *G = block_pattern(Q, pairs, 0);
    if (!G) return VFSLAM_ERR_OUT_OF_MEMORY;
    P = cs_di_amd(1, G); /* the order of G + G' */
    cs_di_spfree(G);
    if (!P) return VFSLAM_ERR_OUT_OF_MEMORY;
    for (i = 0; i < Q->nb; ++i) {
        Q->perm[i] = P[i];
        Q->iperm[P[i]] = i;
    }
    cs_di_free(P);
    return VFSLAM_OK;
}

/* the elimination tree of the permuted block A'A, its postorder, and R's block row counts (Rp);
 * *hnz: the pattern's block entries (upper triangle, diagonal included) */
static int tree_of_blocks(vfs_qr *Q, int pairs, double *hnz)
{
    int nb = Q->nb;
    cs_di *C = block_pattern(Q, pairs, 1);
    cs_dis *S;
    int *post;
    if (!C || !cs_di_dupl(C)) {
        cs_di_spfree(C);
        return VFSLAM_ERR_OUT_OF_MEMORY;
    }
    *hnz = (double)C->p[nb];
    S = cs_di_schol(0, C); /* natural order: C is permuted already */
    if (!S) {
        cs_di_spfree(C);
        return VFSLAM_ERR_OUT_OF_MEMORY;
    }
    post = cs_di_post(S->parent, nb);
    if (!post) {
        cs_di_spfree(C);
        cs_di_sfree(S);
        return VFSLAM_ERR_OUT_OF_MEMORY;
    }
    memcpy(Q->parent, S->parent, sizeof(int) * (size_t)nb);
    memcpy(Q->post, post, sizeof(int) * (size_t)nb);
    memcpy(Q->Rp, S->cp, sizeof(int) * (size_t)(nb + 1));
    cs_di_free(post);
    /* kept: R' is the Cholesky factor of J'J on this pattern and tree (vfs_normal_from_qr) */
    cs_di_spfree(Q->C);
    cs_di_sfree(Q->S);
    Q->C = C;
    Q->S = S;
    return VFSLAM_OK;
}

/* what a factorisation on this tree costs: the sum of R's squared block row counts */
static double tree_work(const vfs_qr *Q)
{
    double w = 0.0;
    int k;
    for (k = 0; k < Q->nb; ++k) w += (double)(Q->Rp[k + 1] - Q->Rp[k]) * (double)(Q->Rp[k + 1] - Q->Rp[k]);
    return w;
}

/* The block order: the kept one (its blocks in their places, the blocks after them appended in
 * natural order) while its factor stays within the slack of AMD's (vfs_order_fits), else AMD,
 * which is then kept; without `order`, AMD.  Then the tree on it. */
static int order_and_tree(vfs_qr *Q, int pairs, vfs_order *order, int gauge)
{
    int b, rc, reused = 0;
    double hnz = 0.0;
    if (order && order->blocks > 0 && order->gauge == gauge && (int)order->blocks <= Q->nb) {
        for (b = 0; b < Q->nb; ++b) {
            int pb = b < (int)order->blocks ? (int)order->block_of[b] : b;
            Q->iperm[b] = pb;
            Q->perm[pb] = b;
        }
        rc = tree_of_blocks(Q, pairs, &hnz);
        if (rc != VFSLAM_OK) return rc;
        reused = vfs_order_fits(order, tree_work(Q), hnz);
    }
    if (!reused) {
        rc = order_blocks(Q, pairs);
        if (rc == VFSLAM_OK) rc = tree_of_blocks(Q, pairs, &hnz);
        if (rc != VFSLAM_OK) return rc;
        if (order) {
            order->fresh_work = tree_work(Q);
            order->fresh_hnz = hnz;
        }
    }
    if (order) {
        for (b = 0; b < Q->nb; ++b) order->block_of[b] = Q->iperm[b];
        order->blocks = (uint32_t)Q->nb;
        order->gauge = gauge;
    }
    return VFSLAM_OK;
}

/* the analysis' estimate of CSparse's transient heap while it orders (a bound; linalg/predict.c) */
static size_t analysis_bytes(int nb, int pairs)
{
    size_t order, tree;
    order = add(vfs_cs_matrix_bytes(nb, pairs + 1, 1, 1), vfs_cs_matrix_bytes(nb, pairs + 1, 1, 0));
    order = add(order, vfs_cs_amd_bytes(nb, pairs + 1));
    tree = add(vfs_cs_matrix_bytes(nb, nb + pairs, 1, 1), vfs_cs_matrix_bytes(nb, nb + pairs, 1, 0));
    tree = add(tree, add(vfs_cs_schol_bytes(nb, 0), 2 * vfs_cs_matrix_bytes(nb, nb + pairs, 0, 0)));
    tree = add(tree, vfs_heap_array(8 * (size_t)nb + 2, sizeof(int)));
    return order > tree ? order : tree;
}

/* how many block pairs A'A's rows make (each row: its blocks, pairwise) */
static int row_block_pairs(const vfs_qr *Q)
{
    int i, pairs = 0;
    for (i = 0; i < Q->m; ++i) {
        int d = Q->Bp[i + 1] - Q->Bp[i];
        pairs += d * (d - 1) / 2;
    }
    return pairs;
}

/* the blocks of front k: k, the blocks of its rows, its children's patterns past themselves,
 * ascending after k; NUMERICAL when that is not the symbolic factor's count (cannot happen) */
static int front_pattern(vfs_qr *Q, int k)
{
    int *pat = Q->Ri + Q->Rp[k], w = Q->Rp[k + 1] - Q->Rp[k], len = 1, i, child, q;
    const int tag = -2 - k;
    pat[0] = k;
    Q->pos[k] = tag;
    for (i = Q->row_start[k]; i < Q->row_start[k + 1]; ++i) {
        int r = Q->row_list[i], p;
        for (p = Q->Bp[r]; p < Q->Bp[r + 1]; ++p) {
            int pb = Q->iperm[Q->Bi[p]];
            if (Q->pos[pb] != tag) {
                if (len >= w) return VFSLAM_ERR_NUMERICAL;
                Q->pos[pb] = tag;
                pat[len++] = pb;
            }
        }
    }
    for (child = Q->child_head[k]; child >= 0; child = Q->sibling[child])
        for (q = Q->Rp[child] + 1; q < Q->Rp[child + 1]; ++q) {
            int pb = Q->Ri[q];
            if (Q->pos[pb] != tag) {
                if (len >= w) return VFSLAM_ERR_NUMERICAL;
                Q->pos[pb] = tag;
                pat[len++] = pb;
            }
        }
    /* the union is the symbolic factor's row structure (George and Heath 1980) */
    if (len != w) return VFSLAM_ERR_NUMERICAL;
    qsort(pat + 1, (size_t)(w - 1), sizeof(int), compare_int);
    return VFSLAM_OK;
}

/* the front columns where the contribution of `child` lands (its columns past its own bs), in
 * Q->colmap; Q->pos holds the parent's positions */
static void child_columns(vfs_qr *Q, int child)
{
    int bs = Q->bs, wc = Q->Rp[child + 1] - Q->Rp[child], b, o;
    for (b = 1; b < wc; ++b)
        for (o = 0; o < bs; ++o) Q->colmap[bs * (b - 1) + o] = bs * Q->pos[Q->Ri[Q->Rp[child] + b]] + o;
}

/* The front columns k's own rows reach, ascending (bs a block), into Q->ucol; their number.
 * Q->pos holds k's positions. */
static int own_columns(vfs_qr *Q, int k)
{
    int i, p, q, o, blocks = 0, bs = Q->bs, *u = Q->ucol;
    for (i = Q->row_start[k]; i < Q->row_start[k + 1]; ++i) {
        int r = Q->row_list[i];
        for (p = Q->Bp[r]; p < Q->Bp[r + 1]; ++p) {
            int at = Q->pos[Q->iperm[Q->Bi[p]]];
            for (q = blocks; q > 0 && u[q - 1] > at; --q) {
            }
            if (q > 0 && u[q - 1] == at) continue;
            memmove(&u[q + 1], &u[q], sizeof(int) * (size_t)(blocks - q));
            u[q] = at;
            ++blocks;
        }
    }
    /* positions to columns, from the last (each lands at or after its own index) */
    for (q = blocks - 1; q >= 0; --q)
        for (o = bs - 1; o >= 0; --o) u[bs * q + o] = bs * u[q] + o;
    return bs * blocks;
}

/* Front k's rows by first column into Q->count, and how many of k's own rows it keeps.  k's own
 * rows are triangularised among themselves first, over the columns they reach (own_columns):
 * min(rows, columns) rows remain, the i-th starting at the i-th of those columns, so a row that
 * reaches only far blocks joins the staircase there, not at column 0.  A child's contribution
 * rows start where its pivots fell.  The children are the `nchild` entries of `entry_block`. */
static int count_leads(vfs_qr *Q, int k, const int *entry_block, int nchild, int *own_cols)
{
    int W = Q->bs * (Q->Rp[k + 1] - Q->Rp[k]), c, e, q, own = Q->row_start[k + 1] - Q->row_start[k], kept;
    for (c = 0; c < W; ++c) Q->count[c] = 0;
    *own_cols = own > 0 ? own_columns(Q, k) : 0;
    kept = own < *own_cols ? own : *own_cols;
    for (q = 0; q < kept; ++q) ++Q->count[Q->ucol[q]];
    for (e = 0; e < nchild; ++e) {
        int child = entry_block[e];
        child_columns(Q, child);
        for (q = 0; q < Q->contrib_rows[child]; ++q) ++Q->count[Q->colmap[Q->contrib_lead[Q->contrib_first[child] + q]]];
    }
    return kept;
}

/* Where front k pivots: walking its columns, a column takes the next row when some row not yet
 * a pivot starts there or before (the staircase); pivot_col gets each pivot row's column.
 * Returns the pivot rows (R's bs, then the contribution's).  Structure alone decides it, so the
 * analysis and every factorisation take the same pivots. */
static int front_pivots(vfs_qr *Q, int k, int rows)
{
    int W = Q->bs * (Q->Rp[k + 1] - Q->Rp[k]), c, reached = 0, top = 0;
    for (c = 0; c < W && top < rows; ++c) {
        reached += Q->count[c];
        if (reached > top) Q->pivot_col[top++] = c;
    }
    return top;
}

int vfs_qr_analyze(vfs_qr *Q, int m, int n, int nnz, const int *ti, const int *tj, int bs,
                   vfs_order *order, int gauge, const vfslam_config *config)
{
    int nb, rc, i, k, t, wmax = 1, pairs, *lead;
    size_t bytes, sp, lead_cap, run;
    int ne;
    memset(Q, 0, sizeof *Q);
    if (bs < 1 || n % bs != 0) bs = 1;
    nb = n / bs;
    Q->m = m;
    Q->n = n;
    Q->bs = bs;
    Q->nb = nb;
    Q->config = config;
    Q->rank_column = Q->deficient_column = -1;
    /* the first block: the tree, the rows, A by rows (and m + 1 ints of workspace) */
    bytes = sizeof(int) * (12 * (size_t)nb + 3 + 3 * (size_t)m + 2 + 3 * (size_t)nnz +
                           (size_t)(m > nb ? m : nb) + 1);
    Q->symbolic = vfs_heap_alloc(config, bytes);
    if (!Q->symbolic) return VFSLAM_ERR_OUT_OF_MEMORY;
    Q->symbolic_bytes = bytes;
    Q->perm = (int *)Q->symbolic;
    Q->iperm = Q->perm + nb;
    Q->post = Q->iperm + nb;
    Q->parent = Q->post + nb;
    Q->children = Q->parent + nb;
    Q->child_head = Q->children + nb;
    Q->sibling = Q->child_head + nb;
    Q->front_rows = Q->sibling + nb;
    Q->contrib_rows = Q->front_rows + nb;
    Q->Rp = Q->contrib_rows + nb;
    Q->row_start = Q->Rp + nb + 1;
    Q->contrib_first = Q->row_start + nb + 1;
    Q->row_list = Q->contrib_first + nb + 1;
    Q->At_p = Q->row_list + m;
    Q->At_j = Q->At_p + m + 1;
    Q->At_src = Q->At_j + nnz;
    Q->Bp = Q->At_src + nnz;
    Q->Bi = Q->Bp + m + 1;
    lead = Q->Bi + nnz; /* max(m, nb) + 1 ints: each row's first block, then the pass's stack */
    if (nb == 0) return VFSLAM_OK;

    Q->nnz = nnz;
    rows_of_entries(Q, nnz, ti, tj, lead);
    pairs = row_block_pairs(Q);
    Q->analysis_bytes = analysis_bytes(nb, pairs);
    rc = order_and_tree(Q, pairs, order, gauge);
    if (rc != VFSLAM_OK) return rc;
    for (k = 0; k < nb; ++k)
        if (Q->Rp[k + 1] - Q->Rp[k] > wmax) wmax = Q->Rp[k + 1] - Q->Rp[k];
    Q->width_max = bs * wmax + 1;

    /* the second block: R's pattern, the contributions' first columns (at most bs a block of R
     * past the diagonal), and one front's workspace */
    lead_cap = (size_t)bs * (size_t)(Q->Rp[nb] - nb) + 1;
    bytes = sizeof(int) * ((size_t)Q->Rp[nb] + lead_cap + (size_t)nb + 6 * (size_t)Q->width_max);
    Q->pattern = vfs_heap_alloc(config, bytes);
    if (!Q->pattern) return VFSLAM_ERR_OUT_OF_MEMORY;
    Q->pattern_bytes = bytes;
    Q->Ri = (int *)Q->pattern;
    Q->contrib_lead = Q->Ri + Q->Rp[nb];
    Q->pos = Q->contrib_lead + lead_cap;
    Q->count = Q->pos + nb;
    Q->pivot_col = Q->count + Q->width_max;
    Q->colmap = Q->pivot_col + Q->width_max;
    Q->slot = Q->colmap + Q->width_max;
    Q->ucol = Q->slot + Q->width_max;
    Q->uinv = Q->ucol + Q->width_max;

    /* rows by their first block in the order (an empty row: none) */
    memset(Q->row_start, 0, sizeof(int) * (size_t)(nb + 1));
    for (i = 0; i < m; ++i) {
        int first = nb, p;
        for (p = Q->Bp[i]; p < Q->Bp[i + 1]; ++p)
            if (Q->iperm[Q->Bi[p]] < first) first = Q->iperm[Q->Bi[p]];
        lead[i] = first;
        if (first < nb) ++Q->row_start[first + 1];
    }
    for (k = 0; k < nb; ++k) Q->row_start[k + 1] += Q->row_start[k];
    for (k = 0; k < nb; ++k) Q->pos[k] = Q->row_start[k];
    for (i = 0; i < m; ++i)
        if (lead[i] < nb) Q->row_list[Q->pos[lead[i]]++] = i;
    for (k = 0; k < nb; ++k) {
        Q->children[k] = 0;
        Q->child_head[k] = Q->sibling[k] = -1;
        Q->pos[k] = -1;
    }
    for (k = nb - 1; k >= 0; --k)
        if (Q->parent[k] >= 0) {
            ++Q->children[Q->parent[k]];
            Q->sibling[k] = Q->child_head[Q->parent[k]];
            Q->child_head[Q->parent[k]] = k;
        }

    /* the structural pass in postorder: each front's pattern, rows and pivots, and the sizes the
     * factorisation will use (its largest front, its stack of contributions at the peak); the
     * children of a front are the top entries of the stack (`lead` holds the entries' blocks) */
    sp = 0;
    ne = 0;
    Q->stack_values = Q->front_values = Q->own_values = 0;
    Q->rows_max = 1;
    run = 0;
    for (t = 0; t < nb; ++t) {
        int w, W, rows, e, top, c, nchild, own, own_cols;
        size_t child_values = 0;
        k = Q->post[t];
        rc = front_pattern(Q, k);
        if (rc != VFSLAM_OK) return rc;
        w = Q->Rp[k + 1] - Q->Rp[k];
        W = bs * w;
        nchild = Q->children[k];
        if (nchild > ne) return VFSLAM_ERR_NUMERICAL; /* not a postorder: cannot happen */
        for (i = 0; i < w; ++i) Q->pos[Q->Ri[Q->Rp[k] + i]] = i;
        rows = count_leads(Q, k, lead + ne - nchild, nchild, &own_cols);
        own = Q->row_start[k + 1] - Q->row_start[k];
        if ((size_t)own * (size_t)(own_cols + 1) > Q->own_values) Q->own_values = (size_t)own * (size_t)(own_cols + 1);
        for (e = ne - nchild; e < ne; ++e) {
            int child = lead[e];
            rows += Q->contrib_rows[child];
            child_values += (size_t)Q->contrib_rows[child] *
                            (size_t)(bs * (Q->Rp[child + 1] - Q->Rp[child] - 1) + 1);
        }
        Q->front_rows[k] = rows;
        if (rows > Q->rows_max) Q->rows_max = rows;
        if ((size_t)rows * (size_t)(W + 1) > Q->front_values) Q->front_values = (size_t)rows * (size_t)(W + 1);
        top = front_pivots(Q, k, rows);
        for (c = 0; c < bs; ++c)
            if (c >= top || Q->pivot_col[c] != c) {
                /* no row reaches this column beyond those above it: it is not determined */
                if (Q->deficient_column < 0) Q->deficient_column = bs * Q->perm[k] + c;
                break;
            }
        Q->contrib_rows[k] = c == bs && top > bs ? top - bs : 0;
        /* k's first columns, as its parent will need them: its pivots past its own bs */
        if (run + (size_t)Q->contrib_rows[k] > lead_cap) return VFSLAM_ERR_NUMERICAL;
        Q->contrib_first[k] = (int)run;
        for (i = 0; i < Q->contrib_rows[k]; ++i) Q->contrib_lead[run + (size_t)i] = Q->pivot_col[bs + i] - bs;
        run += (size_t)Q->contrib_rows[k];
        /* the stack: the children are popped once assembled, then k is pushed */
        if (sp > Q->stack_values) Q->stack_values = sp;
        sp -= child_values;
        ne -= nchild;
        sp += (size_t)Q->contrib_rows[k] * (size_t)(W - bs + 1);
        lead[ne++] = k;
        if (sp > Q->stack_values) Q->stack_values = sp;
        /* each of k's rows' entries: its column in k's front, what the factorisation needs */
        for (i = Q->row_start[k]; i < Q->row_start[k + 1]; ++i) {
            int r = Q->row_list[i], p;
            for (p = Q->At_p[r]; p < Q->At_p[r + 1]; ++p)
                Q->At_j[p] = bs * Q->pos[Q->iperm[Q->At_j[p] / bs]] + Q->At_j[p] % bs;
        }
    }
    return VFSLAM_OK;
}

size_t vfs_qr_symbolic_bytes(const vfs_qr *Q)
{
    size_t b = add(vfs_heap_block(Q->symbolic_bytes), Q->pattern ? vfs_heap_block(Q->pattern_bytes) : 0);
    /* the block pattern and its cs_schol, kept (CSparse's) */
    if (Q->C) b = add(b, add(vfs_cs_matrix_bytes(Q->nb, Q->C->p[Q->nb], 1, 0), vfs_cs_schol_bytes(Q->nb, 0)));
    return b;
}

/* the factor's block, kept between factorisations: R with Q'b and the solution in the order */
static size_t numeric_request(const vfs_qr *Q)
{
    size_t d = (size_t)Q->bs * ((size_t)Q->bs * (size_t)(Q->nb ? Q->Rp[Q->nb] : 0) + (size_t)Q->nb);
    return sizeof(double) * (d + (size_t)Q->n + 1);
}

/* a factorisation's workspace, freed when it ends: A's values by rows, the largest front, its own
 * rows' block, the stack of contributions at its peak, a row of dot products, and the stack's
 * entries (offset and block) */
static size_t workspace_request(const vfs_qr *Q)
{
    size_t d = (size_t)Q->nnz + Q->front_values + Q->own_values + Q->stack_values + (size_t)Q->width_max;
    return sizeof(double) * d + sizeof(size_t) * (size_t)Q->nb + sizeof(int) * (size_t)Q->nb;
}

size_t vfs_qr_held_bytes(const vfs_qr *Q)
{
    return vfs_size_add(vfs_qr_symbolic_bytes(Q), vfs_heap_block(numeric_request(Q)));
}

size_t vfs_qr_numeric_bytes(const vfs_qr *Q)
{
    return vfs_size_add(vfs_heap_block(numeric_request(Q)), vfs_heap_block(workspace_request(Q)));
}

size_t vfs_qr_workspace_bytes(const vfs_qr *Q)
{
    /* the analysis' CSparse calls, before the factorisation exists (beside the first block) */
    return Q->analysis_bytes > vfs_qr_numeric_bytes(Q) ? Q->analysis_bytes - vfs_qr_numeric_bytes(Q) : 0;
}

/* R's block row k with (Q'b)_k: bs rows of bs w + 1 values */
static double *row_block(const vfs_qr *Q, int k)
{
    return &Q->Rx[(size_t)Q->bs * ((size_t)Q->bs * (size_t)Q->Rp[k] + (size_t)k)];
}

const double *vfs_qr_row_block(const vfs_qr *Q, int k)
{
    return row_block(Q, k);
}

/* One Householder reflection on rows r0 .. r1 - 1 of column c of the row-major front F (ld
 * columns): zeroes the column below r0 and applies the reflection to the columns after c.  The
 * dot products v'F take the rows four at a time, so `dot` is passed over once per four rows. */
static void reflect(double *F, int ld, int r0, int r1, int c, double *dot)
{
    double norm2 = 0.0, x0 = F[(size_t)r0 * ld + c], alpha, v0, vv, tau;
    int r, j;
    for (r = r0; r < r1; ++r) norm2 += F[(size_t)r * ld + c] * F[(size_t)r * ld + c];
    if (norm2 == 0.0 || r1 - r0 < 2) return;
    alpha = x0 > 0.0 ? -sqrt(norm2) : sqrt(norm2);
    v0 = x0 - alpha;
    vv = norm2 - x0 * x0 + v0 * v0;
    if (!(vv > 0.0)) return; /* the column is r0's already (the others underflowed) */
    tau = 2.0 / vv;
    {
        const double *row0 = &F[(size_t)r0 * ld];
        for (j = c + 1; j < ld; ++j) dot[j] = v0 * row0[j];
    }
    for (r = r0 + 1; r + 3 < r1; r += 4) {
        const double *a = &F[(size_t)r * ld], *b = a + ld, *d = b + ld, *e = d + ld;
        const double va = a[c], vb = b[c], vd = d[c], ve = e[c];
        for (j = c + 1; j < ld; ++j) dot[j] += va * a[j] + vb * b[j] + vd * d[j] + ve * e[j];
    }
    for (; r < r1; ++r) {
        const double *row = &F[(size_t)r * ld];
        const double v = row[c];
        for (j = c + 1; j < ld; ++j) dot[j] += v * row[j];
    }
    for (r = r0; r < r1; ++r) {
        double *row = &F[(size_t)r * ld];
        const double s = tau * (r == r0 ? v0 : row[c]);
        if (s == 0.0) continue;
        for (j = c + 1; j < ld; ++j) row[j] -= s * dot[j];
    }
    F[(size_t)r0 * ld + c] = alpha;
    for (r = r0 + 1; r < r1; ++r) F[(size_t)r * ld + c] = 0.0;
}

static int factor_fronts(vfs_qr *Q, const double *tx, const double *b, void *work);

int vfs_qr_factor(vfs_qr *Q, const double *tx, const double *b)
{
    void *work;
    int rc;
    Q->rank_column = -1;
    if (Q->nb == 0) return VFSLAM_OK;
    if (Q->deficient_column >= 0) {
        Q->rank_column = Q->deficient_column;
        return VFSLAM_ERR_RANK_DEFICIENT;
    }
    if (!Q->numeric) {
        Q->numeric_bytes = numeric_request(Q);
        Q->numeric = vfs_heap_alloc(Q->config, Q->numeric_bytes);
        if (!Q->numeric) return VFSLAM_ERR_OUT_OF_MEMORY;
        Q->bytes = Q->numeric_bytes + workspace_request(Q) + Q->symbolic_bytes + Q->pattern_bytes;
        Q->Rx = (double *)Q->numeric;
        Q->xp = Q->Rx + (size_t)Q->bs * ((size_t)Q->bs * (size_t)Q->Rp[Q->nb] + (size_t)Q->nb);
    }
    work = vfs_heap_alloc(Q->config, workspace_request(Q));
    if (!work) return VFSLAM_ERR_OUT_OF_MEMORY;
    rc = factor_fronts(Q, tx, b, work);
    vfs_heap_free(Q->config, work);
    return rc;
}

/* the fronts in postorder (vfs_qr_factor, on its workspace) */
static int factor_fronts(vfs_qr *Q, const double *tx, const double *b, void *work)
{
    int bs = Q->bs, nb = Q->nb, t, k, p, ne = 0, *entry_block;
    size_t sp = 0, *entry_at;
    double *Ax, *F, *G, *stack, *dot, rmax = 0.0;
    Ax = (double *)work;
    F = Ax + Q->nnz;
    G = F + Q->front_values;
    stack = G + Q->own_values;
    dot = stack + Q->stack_values;
    entry_at = (size_t *)(void *)(dot + Q->width_max);
    entry_block = (int *)(void *)(entry_at + nb);
    for (p = 0; p < Q->nnz; ++p) Ax[p] = tx[Q->At_src[p]];

    for (t = 0; t < nb; ++t) {
        int w, W, ld, rows, nchild, top, i, e, c, q, own, own_cols, kept;
        size_t base;
        double *R;
        k = Q->post[t];
        w = Q->Rp[k + 1] - Q->Rp[k];
        W = bs * w;
        ld = W + 1; /* the right-hand side is the last column */
        rows = Q->front_rows[k];
        nchild = Q->children[k];
        for (i = 0; i < w; ++i) Q->pos[Q->Ri[Q->Rp[k] + i]] = i;
        kept = count_leads(Q, k, entry_block + ne - nchild, nchild, &own_cols);
        top = front_pivots(Q, k, rows);
        /* slot: where the rows starting at each column go (sorted by first column) */
        for (c = 0, i = 0; c < W; ++c) {
            Q->slot[c] = i;
            i += Q->count[c];
            Q->count[c] = i; /* now: rows starting at or before c */
        }
        memset(F, 0, sizeof(double) * (size_t)rows * (size_t)ld);
        /* k's own rows over the columns they reach, triangularised there (count_leads), then
         * placed where they start */
        own = Q->row_start[k + 1] - Q->row_start[k];
        if (own > 0) {
            int gl = own_cols + 1;
            memset(G, 0, sizeof(double) * (size_t)own * (size_t)gl);
            for (c = 0; c < own_cols; ++c) Q->uinv[Q->ucol[c]] = c;
            for (i = 0; i < own; ++i) {
                int r = Q->row_list[Q->row_start[k] + i];
                double *grow = &G[(size_t)i * gl];
                for (p = Q->At_p[r]; p < Q->At_p[r + 1]; ++p) grow[Q->uinv[Q->At_j[p]]] += Ax[p];
                grow[own_cols] = b[r];
            }
            for (q = 0; q < kept; ++q) reflect(G, gl, q, own, q, dot);
            for (q = 0; q < kept; ++q) {
                const double *grow = &G[(size_t)q * gl];
                double *row = &F[(size_t)(Q->slot[Q->ucol[q]]++) * ld];
                for (c = q; c < own_cols; ++c) row[Q->ucol[c]] = grow[c];
                row[W] = grow[own_cols];
            }
        }
        base = sp;
        for (e = ne - nchild; e < ne; ++e) {
            int child = entry_block[e], crows = Q->contrib_rows[child];
            int cw = bs * (Q->Rp[child + 1] - Q->Rp[child] - 1);
            const double *cv = &stack[entry_at[e]];
            if (e == ne - nchild) base = entry_at[e];
            child_columns(Q, child);
            for (q = 0; q < crows; ++q) {
                int first = Q->contrib_lead[Q->contrib_first[child] + q];
                double *row = &F[(size_t)(Q->slot[Q->colmap[first]]++) * ld];
                const double *src = &cv[(size_t)q * (size_t)(cw + 1)];
                for (c = first; c < cw; ++c) row[Q->colmap[c]] = src[c];
                row[W] = src[cw];
            }
        }
        /* the staircase: pivot row q's reflection spans the rows that start at or before its
         * column and are not pivots yet */
        for (q = 0; q < top; ++q) {
            c = Q->pivot_col[q];
            reflect(F, ld, q, Q->count[c], c, dot);
        }
        /* R's block row k with (Q'b)_k: the first bs rows, whole */
        R = row_block(Q, k);
        memcpy(R, F, sizeof(double) * (size_t)bs * (size_t)ld);
        for (i = 0; i < bs; ++i) {
            double d = fabs(R[(size_t)i * ld + i]);
            if (!isfinite(d)) return VFSLAM_ERR_NUMERICAL;
            if (d > rmax) rmax = d;
        }
        /* pop the children, push k's contribution: rows bs .. top - 1, its columns past bs */
        ne -= nchild;
        sp = base;
        entry_at[ne] = sp;
        entry_block[ne++] = k;
        for (q = 0; q < Q->contrib_rows[k]; ++q)
            memcpy(&stack[sp + (size_t)q * (size_t)(ld - bs)], &F[(size_t)(bs + q) * ld + bs],
                   sizeof(double) * (size_t)(ld - bs));
        sp += (size_t)Q->contrib_rows[k] * (size_t)(ld - bs);
    }
    Q->nnz_r = (size_t)(bs * bs) * (size_t)Q->Rp[nb] - (size_t)(bs * (bs - 1) / 2) * (size_t)nb;
    for (t = 0; t < nb; ++t) {
        int w = Q->Rp[t + 1] - Q->Rp[t], ld = bs * w + 1, i;
        const double *R = row_block(Q, t);
        for (i = 0; i < bs; ++i)
            if (!(fabs(R[(size_t)i * ld + i]) > VFS_RANK_TOLERANCE * rmax)) {
                Q->rank_column = bs * Q->perm[t] + i;
                return VFSLAM_ERR_RANK_DEFICIENT;
            }
    }
    return VFSLAM_OK;
}

/* R y = z in the order, ancestors first; z is Q'b (R's last column) with `use_qtb`, else y's
 * own values, overwritten */
static void back_substitute(const vfs_qr *Q, double *y, int use_qtb)
{
    int bs = Q->bs, t, i, j, c;
    for (t = Q->nb - 1; t >= 0; --t) {
        int k = Q->post[t], w = Q->Rp[k + 1] - Q->Rp[k], ld = bs * w + 1;
        const double *R = row_block(Q, k);
        for (i = bs - 1; i >= 0; --i) {
            const double *row = &R[(size_t)i * ld];
            double s = use_qtb ? row[ld - 1] : y[bs * k + i];
            for (j = i + 1; j < bs; ++j) s -= row[j] * y[bs * k + j];
            for (j = 1; j < w; ++j) {
                const double *yb = &y[bs * Q->Ri[Q->Rp[k] + j]];
                for (c = 0; c < bs; ++c) s -= row[bs * j + c] * yb[c];
            }
            y[bs * k + i] = s / row[i];
        }
    }
}

void vfs_qr_solve(const vfs_qr *Q, double *x)
{
    int t, c;
    back_substitute(Q, Q->xp, 1);
    for (t = 0; t < Q->nb; ++t)
        for (c = 0; c < Q->bs; ++c) x[Q->bs * Q->perm[t] + c] = Q->xp[Q->bs * t + c];
}

void vfs_qr_free(vfs_qr *Q)
{
    cs_di_spfree(Q->C);
    cs_di_sfree(Q->S);
    Q->C = NULL;
    Q->S = NULL;
    vfs_heap_free(Q->config, Q->numeric);
    vfs_heap_free(Q->config, Q->pattern);
    vfs_heap_free(Q->config, Q->symbolic);
    Q->numeric = Q->pattern = Q->symbolic = NULL;
}

double vfs_qr_seminormal(const vfs_qr *Q, const int *ti, const int *tj, const double *tx,
                         const double *b, double *x)
{
    int bs = Q->bs, t, i, j, c, k;
    double *y = Q->xp, promised = 0.0;
    /* g = A'b, natural in x, permuted into y */
    memset(x, 0, sizeof(double) * (size_t)Q->n);
    for (k = 0; k < Q->nnz; ++k) x[tj[k]] += tx[k] * b[ti[k]];
    for (j = 0; j < Q->n; ++j) y[bs * Q->iperm[j / bs] + j % bs] = x[j];
    /* R' y = g, descendants first: block k's y, then its share taken off its ancestors' g */
    for (t = 0; t < Q->nb; ++t) {
        int k = Q->post[t], w = Q->Rp[k + 1] - Q->Rp[k], ld = bs * w + 1;
        const double *R = row_block(Q, k);
        double *yk = &y[bs * k];
        for (i = 0; i < bs; ++i) {
            double s = yk[i];
            for (j = 0; j < i; ++j) s -= R[(size_t)j * ld + i] * yk[j];
            yk[i] = s / R[(size_t)i * ld + i];
        }
        for (j = 1; j < w; ++j) {
            double *ya = &y[bs * Q->Ri[Q->Rp[k] + j]];
            for (c = 0; c < bs; ++c)
                for (i = 0; i < bs; ++i) ya[c] -= R[(size_t)i * ld + bs * j + c] * yk[i];
        }
    }
    back_substitute(Q, y, 0); /* R x = y */
    for (t = 0; t < Q->nb; ++t)
        for (c = 0; c < bs; ++c) {
            promised += 0.5 * x[bs * Q->perm[t] + c] * y[bs * t + c];
            x[bs * Q->perm[t] + c] = y[bs * t + c];
        }
    return promised;
}
