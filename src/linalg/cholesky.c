/*
 * Up-looking sparse Cholesky (see linalg.h).  Row k of L is found by walking the elimination tree
 * from the nonzeros of column k of the upper triangle (the "reach"); its values come from one
 * sparse triangular solve against the rows above, and the diagonal from what is left.
 */
#include <math.h>
#include <string.h>

#include "linalg/linalg.h"

size_t vfs_chol_request(const cs_dis *S, int n)
{
    size_t lnz = (size_t)S->cp[n];
    /* one allocation: L's arrays and the workspaces */
    return sizeof(int) * ((size_t)n + 1 + lnz + 3 * (size_t)n) + sizeof(double) * (lnz + (size_t)n);
}

int vfs_chol_alloc(vfs_chol *F, const cs_dis *S, int n, const vfslam_config *config)
{
    size_t lnz = (size_t)S->cp[n], bytes;
    unsigned char *block;
    memset(F, 0, sizeof *F);
    F->n = n;
    F->failed_column = -1;
    F->config = config;
    bytes = vfs_chol_request(S, n);
    block = vfs_heap_alloc(config, bytes);
    if (!block) return VFSLAM_ERR_OUT_OF_MEMORY;
    F->Lx = (double *)(void *)block;
    F->x = F->Lx + lnz;
    F->Lp = (int *)(void *)(F->x + n);
    F->Li = F->Lp + n + 1;
    F->cursor = F->Li + lnz;
    F->stack = F->cursor + n;
    F->mark = F->stack + n;
    memcpy(F->Lp, S->cp, sizeof(int) * ((size_t)n + 1));
    F->bytes = bytes;
    return VFSLAM_OK;
}

int vfs_row_reach(const cs_di *C, int k, const int *parent, int *stack, int *mark)
{
    int p, top = C->n, len;
    mark[k] = k;
    for (p = C->p[k]; p < C->p[k + 1]; ++p) {
        int i = C->i[p];
        if (i > k) continue;
        for (len = 0; mark[i] != k; i = parent[i]) {
            stack[len++] = i; /* walk up to an already visited node */
            mark[i] = k;
        }
        while (len > 0) stack[--top] = stack[--len];
    }
    return top;
}

int vfs_chol_factor(vfs_chol *F, const cs_di *C, const cs_dis *S)
{
    int n = F->n, k, p, top;
    int *Lp = F->Lp, *Li = F->Li, *c = F->cursor;
    double *Lx = F->Lx, *x = F->x;
    for (k = 0; k < n; ++k) {
        c[k] = Lp[k];
        F->mark[k] = -1;
        x[k] = 0.0;
    }
    for (k = 0; k < n; ++k) {
        double d;
        top = vfs_row_reach(C, k, S->parent, F->stack, F->mark);
        for (p = C->p[k]; p < C->p[k + 1]; ++p)
            if (C->i[p] <= k) x[C->i[p]] = C->x[p];
        d = x[k];
        x[k] = 0.0;
        for (; top < n; ++top) {
            int i = F->stack[top];
            double lki = x[i] / Lx[Lp[i]]; /* L(k,i) = x(i) / L(i,i) */
            x[i] = 0.0;
            for (p = Lp[i] + 1; p < c[i]; ++p) x[Li[p]] -= Lx[p] * lki;
            d -= lki * lki;
            p = c[i]++;
            Li[p] = k;
            Lx[p] = lki;
        }
        if (!(d > 0.0) || !isfinite(d)) {
            F->failed_column = k;
            return VFSLAM_ERR_RANK_DEFICIENT;
        }
        p = c[k]++;
        Li[p] = k;
        Lx[p] = sqrt(d);
    }
    return VFSLAM_OK;
}

void vfs_chol_solve(const vfs_chol *F, double *b)
{
    int n = F->n, j, p;
    /* L y = b: the diagonal is the first entry of each column */
    for (j = 0; j < n; ++j) {
        b[j] /= F->Lx[F->Lp[j]];
        for (p = F->Lp[j] + 1; p < F->Lp[j + 1]; ++p) b[F->Li[p]] -= F->Lx[p] * b[j];
    }
    /* L' x = y */
    for (j = n - 1; j >= 0; --j) {
        for (p = F->Lp[j] + 1; p < F->Lp[j + 1]; ++p) b[j] -= F->Lx[p] * b[F->Li[p]];
        b[j] /= F->Lx[F->Lp[j]];
    }
}

void vfs_chol_free(vfs_chol *F)
{
    vfs_heap_free(F->config, F->Lx); /* the start of the one block */
    memset(F, 0, sizeof *F);
}
