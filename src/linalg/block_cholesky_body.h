/*
 * The body of the block Cholesky (block_cholesky.c), for one block size VFS_B: included once for
 * each size, with VFS_BCHOL(name) naming that size's functions.  Loops over VFS_B are fixed-size,
 * which the compiler unrolls; every sum runs in index order, the order of the unrolled 3x3 code
 * this replaced (so the 3x3 factor's results did not change).
 */
#define VFS_BB (VFS_B * VFS_B)

int VFS_BCHOL(alloc)(vfs_bchol *F, const cs_dis *S, int nb, int hnz, const vfslam_config *config)
{
    size_t lnz = (size_t)S->cp[nb], bytes;
    unsigned char *block;
    memset(F, 0, sizeof *F);
    F->nb = nb;
    F->failed_block = -1;
    F->config = config;
    bytes = vfs_bchol_request(S, nb, hnz, VFS_B); /* L, H, the work vector, the int arrays */
    block = vfs_heap_alloc(config, bytes);
    if (!block) return VFSLAM_ERR_OUT_OF_MEMORY;
    F->Lx = (double *)(void *)block;
    F->Hx = F->Lx + VFS_BB * lnz;
    F->X = F->Hx + VFS_BB * (size_t)hnz;
    F->Lp = (int *)(void *)(F->X + VFS_BB * (size_t)nb);
    F->Li = F->Lp + nb + 1;
    F->cursor = F->Li + lnz;
    F->stack = F->cursor + nb;
    F->mark = F->stack + nb;
    memcpy(F->Lp, S->cp, sizeof(int) * ((size_t)nb + 1));
    F->bytes = bytes;
    return VFSLAM_OK;
}

/* Row-major block helpers.  Lower-triangular blocks keep their zeros above the diagonal. */

/* Y = L^-1 X, L lower triangular */
static void VFS_BCHOL(lower_solve)(const double *L, const double *X, double *Y)
{
    int c, r, q;
    for (c = 0; c < VFS_B; ++c)
        for (r = 0; r < VFS_B; ++r) {
            double s = X[VFS_B * r + c];
            for (q = 0; q < r; ++q) s -= L[VFS_B * r + q] * Y[VFS_B * q + c];
            Y[VFS_B * r + c] = s / L[VFS_B * r + r];
        }
}

/* X -= A B */
static void VFS_BCHOL(sub_mul)(double *X, const double *A, const double *B)
{
    int r, c, q;
    for (r = 0; r < VFS_B; ++r)
        for (c = 0; c < VFS_B; ++c) {
            double v = A[VFS_B * r] * B[c];
            for (q = 1; q < VFS_B; ++q) v += A[VFS_B * r + q] * B[VFS_B * q + c];
            X[VFS_B * r + c] -= v;
        }
}

/* D -= Y' Y (upper triangle and diagonal only: D is symmetric) */
static void VFS_BCHOL(sub_gram)(double *D, const double *Y)
{
    int r, c, q;
    for (r = 0; r < VFS_B; ++r)
        for (c = r; c < VFS_B; ++c) {
            double v = Y[r] * Y[c];
            for (q = 1; q < VFS_B; ++q) v += Y[VFS_B * q + r] * Y[VFS_B * q + c];
            D[VFS_B * r + c] -= v;
        }
}

/* L = chol(D) from D's upper triangle, lower triangular; 0 when D is not positive definite */
static int VFS_BCHOL(dense)(const double *D, double *L)
{
    int r, i, q;
    for (r = 0; r < VFS_B; ++r) {
        double d = D[VFS_B * r + r];
        for (q = 0; q < r; ++q) d -= L[VFS_B * r + q] * L[VFS_B * r + q];
        if (!(d > 0.0) || !isfinite(d)) return 0;
        L[VFS_B * r + r] = sqrt(d);
        for (i = r + 1; i < VFS_B; ++i) {
            double l = D[VFS_B * r + i];
            for (q = 0; q < r; ++q) l -= L[VFS_B * i + q] * L[VFS_B * r + q];
            L[VFS_B * i + r] = l / L[VFS_B * r + r];
            L[VFS_B * r + i] = 0.0;
        }
    }
    return 1;
}

int VFS_BCHOL(factor)(vfs_bchol *F, const cs_di *H, const cs_dis *S)
{
    int nb = F->nb, k, p, top, a;
    int *Lp = F->Lp, *Li = F->Li, *c = F->cursor;
    double *Lx = F->Lx, *X = F->X, D[VFS_BB], Y[VFS_BB];
    for (k = 0; k < nb; ++k) {
        c[k] = Lp[k];
        F->mark[k] = -1;
    }
    memset(X, 0, sizeof(double) * VFS_BB * (size_t)nb);
    for (k = 0; k < nb; ++k) {
        top = vfs_row_reach(H, k, S->parent, F->stack, F->mark);
        for (p = H->p[k]; p < H->p[k + 1]; ++p)
            if (H->i[p] <= k) memcpy(&X[VFS_BB * H->i[p]], &F->Hx[VFS_BB * p], sizeof(double) * VFS_BB);
        memcpy(D, &X[VFS_BB * k], sizeof D);
        memset(&X[VFS_BB * k], 0, sizeof D);
        for (; top < nb; ++top) {
            int i = F->stack[top];
            double *Xi = &X[VFS_BB * i];
            VFS_BCHOL(lower_solve)(&Lx[VFS_BB * Lp[i]], Xi, Y); /* Y = L(k,i)' */
            memset(Xi, 0, sizeof D);
            /* the rows below i already in column i: X(r) -= L(r,i) L(k,i)' */
            for (p = Lp[i] + 1; p < c[i]; ++p) VFS_BCHOL(sub_mul)(&X[VFS_BB * Li[p]], &Lx[VFS_BB * p], Y);
            VFS_BCHOL(sub_gram)(D, Y);
            p = c[i]++;
            Li[p] = k;
            for (a = 0; a < VFS_BB; ++a) Lx[VFS_BB * p + a] = Y[VFS_B * (a % VFS_B) + a / VFS_B]; /* L(k,i) = Y' */
        }
        p = c[k]++;
        Li[p] = k;
        if (!VFS_BCHOL(dense)(D, &Lx[VFS_BB * p])) {
            F->failed_block = k;
            return VFSLAM_ERR_RANK_DEFICIENT;
        }
    }
    return VFSLAM_OK;
}

void VFS_BCHOL(solve)(const vfs_bchol *F, double *b)
{
    int nb = F->nb, j, p, r, q;
    const double *Lx = F->Lx;
    /* L y = b: the diagonal block is the first entry of each block column */
    for (j = 0; j < nb; ++j) {
        const double *L = &Lx[VFS_BB * F->Lp[j]];
        double *y = &b[VFS_B * j];
        for (r = 0; r < VFS_B; ++r) {
            double s = y[r];
            for (q = 0; q < r; ++q) s -= L[VFS_B * r + q] * y[q];
            y[r] = s / L[VFS_B * r + r];
        }
        for (p = F->Lp[j] + 1; p < F->Lp[j + 1]; ++p) {
            const double *B = &Lx[VFS_BB * p];
            double *t = &b[VFS_B * F->Li[p]];
            for (r = 0; r < VFS_B; ++r) {
                double v = B[VFS_B * r] * y[0];
                for (q = 1; q < VFS_B; ++q) v += B[VFS_B * r + q] * y[q];
                t[r] -= v;
            }
        }
    }
    /* L' x = y */
    for (j = nb - 1; j >= 0; --j) {
        const double *L = &Lx[VFS_BB * F->Lp[j]];
        double *x = &b[VFS_B * j];
        for (p = F->Lp[j] + 1; p < F->Lp[j + 1]; ++p) {
            const double *B = &Lx[VFS_BB * p];
            const double *t = &b[VFS_B * F->Li[p]];
            for (r = 0; r < VFS_B; ++r) {
                double v = B[r] * t[0];
                for (q = 1; q < VFS_B; ++q) v += B[VFS_B * q + r] * t[q];
                x[r] -= v;
            }
        }
        for (r = VFS_B - 1; r >= 0; --r) {
            double s = x[r];
            for (q = r + 1; q < VFS_B; ++q) s -= L[VFS_B * q + r] * x[q];
            x[r] = s / L[VFS_B * r + r];
        }
    }
}

#undef VFS_BB
