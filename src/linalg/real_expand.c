/* §4: assembling the real expansion of the complex equations, row by row, in the scratch.  The
 * entries are kept as triplets (row, column, value: 16 bytes) and compressed to CSC in place, so
 * the compressed matrix shares their arrays (A.i is ti, A.x is tx) and costs no second copy. */
#include <string.h>

#include "linalg/linalg.h"

int vfs_rsys_init(vfs_rsys *sys, vfs_scratch *scratch, int rows_cap, int cols, int nnz_cap, int nrhs)
{
    size_t nz = (size_t)(nnz_cap > 0 ? nnz_cap : 1);
    memset(sys, 0, sizeof *sys);
    sys->cols = cols;
    sys->rows_cap = rows_cap;
    sys->nnz_cap = nnz_cap;
    sys->nrhs = nrhs;
    sys->ti = vfs_scratch_alloc(scratch, sizeof(int) * nz);
    sys->tj = vfs_scratch_alloc(scratch, sizeof(int) * nz);
    sys->tx = vfs_scratch_alloc(scratch, sizeof(double) * nz);
    sys->rhs = vfs_scratch_alloc(scratch, sizeof(double) * (size_t)(rows_cap > 0 ? rows_cap : 1) *
                                              (size_t)(nrhs > 0 ? nrhs : 1));
    sys->A.p = vfs_scratch_alloc(scratch, sizeof(int) * (size_t)(cols + 1));
    sys->A.i = sys->ti; /* compressed in place (vfs_rsys_compress) */
    sys->A.x = sys->tx;
    sys->next = vfs_scratch_alloc(scratch, sizeof(int) * (size_t)(cols + 1));
    if (!sys->ti || !sys->tj || !sys->tx || !sys->rhs || !sys->A.p || !sys->next)
        return VFSLAM_ERR_SCRATCH;
    return VFSLAM_OK;
}

void vfs_rsys_clear(vfs_rsys *sys)
{
    sys->rows = 0;
    sys->nnz = 0;
    sys->overflow = 0;
    sys->compressed = 0;
}

double *vfs_rsys_rhs(vfs_rsys *sys, int k)
{
    return sys->rhs + (size_t)k * (size_t)sys->rows_cap;
}

int vfs_rsys_new_row(vfs_rsys *sys)
{
    int r, k;
    if (sys->rows >= sys->rows_cap) {
        sys->overflow = 1;
        return sys->rows_cap - 1;
    }
    r = sys->rows++;
    for (k = 0; k < sys->nrhs; ++k) vfs_rsys_rhs(sys, k)[r] = 0.0;
    return r;
}

void vfs_rsys_add(vfs_rsys *sys, int row, int col, double value)
{
    if (sys->compressed || sys->nnz >= sys->nnz_cap || col < 0 || col >= sys->cols || row < 0 || row >= sys->rows) {
        sys->overflow = 1;
        return;
    }
    sys->ti[sys->nnz] = row;
    sys->tj[sys->nnz] = col;
    sys->tx[sys->nnz] = value;
    sys->nnz++;
}

void vfs_rsys_add_complex(vfs_rsys *sys, int crow, int ccol, double re, double im, double w)
{
    int r = 2 * crow, c = 2 * ccol;
    if (re != 0.0) vfs_rsys_add(sys, r, c, w * re);
    if (im != 0.0) vfs_rsys_add(sys, r + 1, c, w * im);
    if (im != 0.0) vfs_rsys_add(sys, r, c + 1, -w * im);
    if (re != 0.0) vfs_rsys_add(sys, r + 1, c + 1, w * re);
}

void vfs_rsys_compress(vfs_rsys *sys)
{
    int n = sys->cols, nz = sys->nnz, k, j, p, q;
    int *Ap = sys->A.p, *Ai = sys->ti, *dest = sys->tj, *next = sys->next;
    double *Ax = sys->tx;
    if (sys->compressed) return; /* the entries are the matrix already */
    /* counting sort by column, stable: entries arrive in row order, so rows stay sorted in a
     * column.  Each entry's place is computed first (over its column index, which is not needed
     * after), then the entries are moved there by following the permutation's cycles: every swap
     * puts one entry in its place for good, so at most nz swaps and no second array. */
    memset(Ap, 0, sizeof(int) * (size_t)(n + 1));
    for (k = 0; k < nz; ++k) Ap[dest[k] + 1]++;
    for (j = 0; j < n; ++j) Ap[j + 1] += Ap[j];
    memcpy(next, Ap, sizeof(int) * (size_t)(n + 1));
    for (k = 0; k < nz; ++k) dest[k] = next[dest[k]]++;
    for (k = 0; k < nz; ++k) {
        while (dest[k] != k) {
            int d = dest[k], ti = Ai[d];
            double tx = Ax[d];
            Ai[d] = Ai[k];
            Ax[d] = Ax[k];
            dest[k] = dest[d];
            dest[d] = d;
            Ai[k] = ti;
            Ax[k] = tx;
        }
    }
    /* sum duplicates: the same row twice in a column is adjacent after the stable sort */
    q = 0;
    for (j = 0; j < n; ++j) {
        int start = q, end = Ap[j + 1];
        for (p = Ap[j]; p < end; ++p) {
            if (q > start && Ai[q - 1] == Ai[p]) Ax[q - 1] += Ax[p];
            else { Ai[q] = Ai[p]; Ax[q] = Ax[p]; ++q; }
        }
        Ap[j] = start;
    }
    Ap[n] = q;
    sys->A.i = Ai;
    sys->A.x = Ax;
    sys->A.nzmax = sys->nnz_cap > 0 ? sys->nnz_cap : 1;
    sys->A.m = sys->rows;
    sys->A.n = n;
    sys->A.nz = -1;
    sys->compressed = 1;
}
