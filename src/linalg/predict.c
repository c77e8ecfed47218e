/*
 * The heap CSparse takes, predicted from its own sizes (linalg.h).  Debian's libcxsparse.so calls
 * libc's malloc and takes no hook, so these are models of what its routines allocate, read from
 * its algorithms: cs_malloc(n, size) asks for max(n, 1) x size bytes; cs_spalloc a cs_di, then
 * pointers (n + 1, or nzmax for a triplet), row indices and values of nzmax entries; results are
 * trimmed by cs_sprealloc only where CSparse does (cs_multiply, cs_add, cs_fkeep), and a realloc is
 * counted as old and new block together (glibc may copy).  Every block is counted at glibc's
 * footprint (vfs_heap_block).  tests/test_memory.c and bench/memory.sh hold the models to the
 * measured peak.
 */
#include "linalg/linalg.h"

static size_t add(size_t a, size_t b) { return vfs_size_add(a, b); }
static size_t maxz(size_t a, size_t b) { return a > b ? a : b; }
static size_t ints(size_t n) { return vfs_heap_array(n, sizeof(int)); }
static size_t dbls(size_t n) { return vfs_heap_array(n, sizeof(double)); }

size_t vfs_cs_matrix_bytes(int cols, int nzmax, int values, int triplet)
{
    size_t nz = nzmax > 0 ? (size_t)nzmax : 1, b = vfs_heap_block(sizeof(cs_di));
    b = add(b, ints(triplet ? nz : (size_t)cols + 1));
    b = add(b, ints(nz));
    if (values) b = add(b, dbls(nz));
    return b;
}

size_t vfs_cs_multiply_bytes(const cs_di *A, const cs_di *B, const int *Cp)
{
    int m = A->m, n = B->n, j, values = A->x != NULL && B->x != NULL;
    size_t cap = (size_t)A->p[A->n] + (size_t)B->p[n], peak, b;
    /* the product as allocated, then every growth cs_multiply makes (old and new block of the
     * array being reallocated both live) */
    peak = add(ints(cap), values ? dbls(cap) : 0);
    for (j = 0; j < n; ++j) {
        if ((size_t)Cp[j] + (size_t)m > cap) {
            size_t grown = 2 * cap + (size_t)m;
            peak = maxz(peak, add(add(ints(cap), ints(grown)), values ? dbls(cap) : 0));
            if (values) peak = maxz(peak, add(ints(grown), add(dbls(cap), dbls(grown))));
            cap = grown;
        }
    }
    b = add(vfs_heap_block(sizeof(cs_di)), ints((size_t)n + 1));
    b = add(b, peak);
    b = add(b, ints((size_t)m));                 /* w */
    if (values) b = add(b, dbls((size_t)m));     /* x */
    return b;
}

size_t vfs_cs_amd_bytes(int n, int nz)
{
    size_t cnz = 2 * (size_t)(nz > 0 ? nz : 1), t = cnz + cnz / 5 + 2 * (size_t)n, one, two;
    /* A' and A + A' (untrimmed) with cs_add's workspace; then C grown to t for the elimination,
     * the old block of its row indices, P and the 8 (n + 1) workspace */
    one = add(add(vfs_cs_matrix_bytes(n, nz, 0, 0), vfs_cs_matrix_bytes(n, (int)cnz, 0, 0)), ints((size_t)n));
    two = add(add(vfs_cs_matrix_bytes(n, (int)t, 0, 0), ints(cnz)),
              add(ints((size_t)n + 1), ints(8 * ((size_t)n + 1))));
    return maxz(one, two);
}

size_t vfs_cs_schol_bytes(int n, int order)
{
    /* the symbolic object: pinv (ordered only), parent, cp */
    size_t b = vfs_heap_block(sizeof(cs_dis));
    if (order) b = add(b, ints((size_t)n));
    return add(b, add(ints((size_t)n), ints((size_t)n + 1)));
}

/* cs_schol's own peak besides A: AMD, or after it the permuted pattern, the etree, postorder and
 * column counts (which transpose the pattern) */
static size_t schol_analysis_bytes(int n, int nz, int order)
{
    size_t after = vfs_heap_block(sizeof(cs_dis));
    after = add(after, ints((size_t)n) /* pinv */);
    after = add(after, add(ints((size_t)n), ints((size_t)n))); /* parent, post */
    after = add(after, add(ints((size_t)n), ints(4 * (size_t)n))); /* counts and their workspace */
    after = add(after, 2 * vfs_cs_matrix_bytes(n, nz, 0, 0));     /* C = P A P', and its transpose */
    if (!order) return after;
    return maxz(after, add(add(vfs_heap_block(sizeof(cs_dis)), vfs_cs_amd_bytes(n, nz)), ints((size_t)n)));
}

size_t vfs_lsq_held(const vfs_lsq *L)
{
    int n;
    if (!L->use_cholesky) return vfs_qr_held_bytes(&L->qr); /* its workspace is freed after each */
    n = L->AtA->n;
    return add(add(vfs_cs_schol_bytes(n, 1), vfs_heap_block(vfs_chol_request(L->S, n))),
               add(vfs_cs_matrix_bytes(L->AT->n, L->AT->p[L->AT->n], 1, 0),
                   2 * vfs_cs_matrix_bytes(n, L->AtA->p[n], 1, 0)));
}

size_t vfs_lsq_predict(const vfs_lsq *L, const vfs_rsys *sys)
{
    const cs_di *A = &sys->A; /* compressed by the Cholesky analysis; QR reads no CSC */
    int n, z;
    size_t base, at, ata, peak;
    if (!L->use_cholesky)
        return add(vfs_qr_symbolic_bytes(&L->qr),
                   add(vfs_qr_numeric_bytes(&L->qr), vfs_qr_workspace_bytes(&L->qr)));
    n = A->n;
    z = L->AtA->p[n];
    at = vfs_cs_matrix_bytes(A->m, A->p[n], 1, 0);
    ata = vfs_cs_matrix_bytes(n, z, 1, 0);
    /* the analysis: A' and A'A live under cs_schol's own peak */
    peak = add(add(at, ata), schol_analysis_bytes(n, z, 1));
    /* every factorisation forms A', A'A and P A'A P' again (cs_symperm keeps A'A's nnz) beside
     * the analysis and the factor */
    base = add(vfs_cs_schol_bytes(n, 1), vfs_heap_block(vfs_chol_request(L->S, n)));
    peak = maxz(peak, add(base, add(at, ints((size_t)A->m))));                       /* cs_transpose */
    peak = maxz(peak, add(base, add(at, vfs_cs_multiply_bytes(L->AT, A, L->AtA->p)))); /* cs_multiply */
    peak = maxz(peak, add(base, add(add(at, ata), add(ata, ints((size_t)n)))));       /* cs_symperm */
    return peak;
}
