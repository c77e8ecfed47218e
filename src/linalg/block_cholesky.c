/*
 * Up-looking sparse Cholesky in 3x3 blocks (see linalg.h), for the Gauss-Newton normal equations
 * whose unknowns come three to a node.  The same algorithm as cholesky.c with a node where that
 * has a scalar: block row k of L from the elimination-tree reach of block column k of H, one
 * block triangular solve against the rows above, and the diagonal block's own 3x3 Cholesky.
 * Working on the node graph keeps the index work (reach, scatter, cursors) a ninth of the scalar
 * factor's, and the 3x3 products are fixed-size loops the compiler unrolls.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "linalg/linalg.h"

int vfs_bchol_alloc(vfs_bchol *F, const cs_dis *S, int nb, int hnz)
{
    size_t lnz = (size_t)S->cp[nb], bytes;
    unsigned char *block;
    memset(F, 0, sizeof *F);
    F->nb = nb;
    F->failed_block = -1;
    /* one allocation: L's values, H's values, the dense block work vector, then the int arrays */
    bytes = sizeof(double) * 9 * (lnz + (size_t)hnz + (size_t)nb) +
            sizeof(int) * ((size_t)nb + 1 + lnz + 3 * (size_t)nb);
    block = malloc(bytes ? bytes : 1);
    if (!block) return VFSLAM_ERR_OUT_OF_MEMORY;
    F->Lx = (double *)(void *)block;
    F->Hx = F->Lx + 9 * lnz;
    F->X = F->Hx + 9 * (size_t)hnz;
    F->Lp = (int *)(void *)(F->X + 9 * (size_t)nb);
    F->Li = F->Lp + nb + 1;
    F->cursor = F->Li + lnz;
    F->stack = F->cursor + nb;
    F->mark = F->stack + nb;
    memcpy(F->Lp, S->cp, sizeof(int) * ((size_t)nb + 1));
    F->bytes = bytes;
    return VFSLAM_OK;
}

/* 3x3 row-major helpers.  Lower-triangular blocks keep their zeros above the diagonal. */

/* Y = L^-1 X, L lower triangular */
static void lower_solve(const double *L, const double *X, double *Y)
{
    int c;
    for (c = 0; c < 3; ++c) {
        double y0 = X[c] / L[0];
        double y1 = (X[3 + c] - L[3] * y0) / L[4];
        double y2 = (X[6 + c] - L[6] * y0 - L[7] * y1) / L[8];
        Y[c] = y0;
        Y[3 + c] = y1;
        Y[6 + c] = y2;
    }
}

/* X -= A B */
static void sub_mul(double *X, const double *A, const double *B)
{
    int r, c;
    for (r = 0; r < 3; ++r)
        for (c = 0; c < 3; ++c)
            X[3 * r + c] -= A[3 * r] * B[c] + A[3 * r + 1] * B[3 + c] + A[3 * r + 2] * B[6 + c];
}

/* D -= Y' Y (upper triangle and diagonal only: D is symmetric) */
static void sub_gram(double *D, const double *Y)
{
    int r, c;
    for (r = 0; r < 3; ++r)
        for (c = r; c < 3; ++c)
            D[3 * r + c] -= Y[r] * Y[c] + Y[3 + r] * Y[3 + c] + Y[6 + r] * Y[6 + c];
}

/* L = chol(D) from D's upper triangle, lower triangular; 0 when D is not positive definite */
static int chol3(const double *D, double *L)
{
    double d0 = D[0], l10, l20, d1, l21, d2;
    if (!(d0 > 0.0) || !isfinite(d0)) return 0;
    L[0] = sqrt(d0);
    l10 = D[1] / L[0];
    l20 = D[2] / L[0];
    d1 = D[4] - l10 * l10;
    if (!(d1 > 0.0) || !isfinite(d1)) return 0;
    L[4] = sqrt(d1);
    l21 = (D[5] - l20 * l10) / L[4];
    d2 = D[8] - l20 * l20 - l21 * l21;
    if (!(d2 > 0.0) || !isfinite(d2)) return 0;
    L[8] = sqrt(d2);
    L[1] = L[2] = L[5] = 0.0;
    L[3] = l10;
    L[6] = l20;
    L[7] = l21;
    return 1;
}

int vfs_bchol_factor(vfs_bchol *F, const cs_di *H, const cs_dis *S)
{
    int nb = F->nb, k, p, top, a;
    int *Lp = F->Lp, *Li = F->Li, *c = F->cursor;
    double *Lx = F->Lx, *X = F->X, D[9], Y[9];
    for (k = 0; k < nb; ++k) {
        c[k] = Lp[k];
        F->mark[k] = -1;
    }
    memset(X, 0, sizeof(double) * 9 * (size_t)nb);
    for (k = 0; k < nb; ++k) {
        top = vfs_row_reach(H, k, S->parent, F->stack, F->mark);
        for (p = H->p[k]; p < H->p[k + 1]; ++p)
            if (H->i[p] <= k) memcpy(&X[9 * H->i[p]], &F->Hx[9 * p], sizeof(double) * 9);
        memcpy(D, &X[9 * k], sizeof D);
        memset(&X[9 * k], 0, sizeof D);
        for (; top < nb; ++top) {
            int i = F->stack[top];
            double *Xi = &X[9 * i];
            lower_solve(&Lx[9 * Lp[i]], Xi, Y); /* Y = L(k,i)' */
            memset(Xi, 0, sizeof D);
            /* the rows below i already in column i: X(r) -= L(r,i) L(k,i)' */
            for (p = Lp[i] + 1; p < c[i]; ++p) sub_mul(&X[9 * Li[p]], &Lx[9 * p], Y);
            sub_gram(D, Y);
            p = c[i]++;
            Li[p] = k;
            for (a = 0; a < 9; ++a) Lx[9 * p + a] = Y[3 * (a % 3) + a / 3]; /* L(k,i) = Y' */
        }
        p = c[k]++;
        Li[p] = k;
        if (!chol3(D, &Lx[9 * p])) {
            F->failed_block = k;
            return VFSLAM_ERR_RANK_DEFICIENT;
        }
    }
    return VFSLAM_OK;
}

void vfs_bchol_solve(const vfs_bchol *F, double *b)
{
    int nb = F->nb, j, p, r;
    const double *Lx = F->Lx;
    /* L y = b: the diagonal block is the first entry of each block column */
    for (j = 0; j < nb; ++j) {
        const double *L = &Lx[9 * F->Lp[j]];
        double *y = &b[3 * j];
        y[0] = y[0] / L[0];
        y[1] = (y[1] - L[3] * y[0]) / L[4];
        y[2] = (y[2] - L[6] * y[0] - L[7] * y[1]) / L[8];
        for (p = F->Lp[j] + 1; p < F->Lp[j + 1]; ++p) {
            const double *B = &Lx[9 * p];
            double *t = &b[3 * F->Li[p]];
            for (r = 0; r < 3; ++r) t[r] -= B[3 * r] * y[0] + B[3 * r + 1] * y[1] + B[3 * r + 2] * y[2];
        }
    }
    /* L' x = y */
    for (j = nb - 1; j >= 0; --j) {
        const double *L = &Lx[9 * F->Lp[j]];
        double *x = &b[3 * j];
        for (p = F->Lp[j] + 1; p < F->Lp[j + 1]; ++p) {
            const double *B = &Lx[9 * p];
            const double *t = &b[3 * F->Li[p]];
            for (r = 0; r < 3; ++r) x[r] -= B[r] * t[0] + B[3 + r] * t[1] + B[6 + r] * t[2];
        }
        x[2] = x[2] / L[8];
        x[1] = (x[1] - L[7] * x[2]) / L[4];
        x[0] = (x[0] - L[3] * x[1] - L[6] * x[2]) / L[0];
    }
}

void vfs_bchol_free(vfs_bchol *F)
{
    free(F->Lx); /* the start of the one block */
    memset(F, 0, sizeof *F);
}
