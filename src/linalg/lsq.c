/* One least-squares interface over the sparse QR (qr.c) and CSparse's Cholesky (see linalg.h). */
#include <math.h>
#include <string.h>

#include "linalg/linalg.h"

static void free_normal(vfs_lsq *L)
{
    if (L->C) cs_di_spfree(L->C);
    if (L->AtA) cs_di_spfree(L->AtA);
    if (L->AT) cs_di_spfree(L->AT);
    L->C = L->AtA = L->AT = NULL;
}

/* A', A'A, and (once the analysis exists) its permuted upper triangle; the pattern of A'A
 * depends only on A's, so the analysis stays valid */
static int form_normal(vfs_lsq *L, const cs_di *A)
{
    free_normal(L);
    L->AT = cs_di_transpose(A, 1);
    if (!L->AT) return VFSLAM_ERR_OUT_OF_MEMORY;
    L->AtA = cs_di_multiply(L->AT, A);
    if (!L->AtA) return VFSLAM_ERR_OUT_OF_MEMORY;
    if (L->S) {
        L->C = cs_di_symperm(L->AtA, L->S->pinv, 1);
        if (!L->C) return VFSLAM_ERR_OUT_OF_MEMORY;
    }
    return VFSLAM_OK;
}

int vfs_lsq_analyze(vfs_lsq *L, int use_cholesky, vfs_rsys *sys, int bs, vfs_scratch *scratch,
                    const vfslam_config *config)
{
    const cs_di *A = &sys->A;
    int rc;
    memset(L, 0, sizeof *L);
    L->use_cholesky = use_cholesky;
    L->config = config;
    L->failed_column = -1;
    if (!use_cholesky) return vfs_lsq_analyze_ordered(L, sys, bs, NULL, 0, config);
    vfs_rsys_compress(sys);
    rc = form_normal(L, A);
    if (rc != VFSLAM_OK) return rc;
    /* the factor's record first and zeroed, so vfs_lsq_free is safe on every failure below */
    L->F = vfs_scratch_alloc(scratch, sizeof(vfs_chol));
    if (!L->F) return VFSLAM_ERR_SCRATCH;
    memset(L->F, 0, sizeof *L->F);
    L->S = cs_di_schol(1, L->AtA); /* AMD on A'A */
    L->work = vfs_scratch_alloc(scratch, sizeof(double) * (size_t)(A->n > 0 ? A->n : 1));
    L->ywork = vfs_scratch_alloc(scratch, sizeof(double) * (size_t)(A->n > 0 ? A->n : 1));
    if (!L->S) return VFSLAM_ERR_OUT_OF_MEMORY;
    if (!L->work || !L->ywork) return VFSLAM_ERR_SCRATCH;
    return VFSLAM_OK; /* the factor is allocated by the first vfs_lsq_factor */
}

int vfs_lsq_analyze_ordered(vfs_lsq *L, vfs_rsys *sys, int bs, vfs_order *order, int gauge,
                            const vfslam_config *config)
{
    memset(L, 0, sizeof *L);
    L->config = config;
    L->failed_column = -1;
    return vfs_qr_analyze(&L->qr, sys->rows, sys->cols, sys->nnz, sys->ti, sys->tj, bs, order, gauge, config);
}

int vfs_lsq_factor_solve(vfs_lsq *L, vfs_rsys *sys, double *x)
{
    const cs_di *A = &sys->A;
    const double *b = vfs_rsys_rhs(sys, 0);
    int rc, n, k;
    if (!L->use_cholesky) {
        rc = vfs_qr_factor(&L->qr, sys->tx, b);
        L->bytes = L->qr.bytes;
        L->failed_column = L->qr.rank_column;
        if (rc == VFSLAM_OK) vfs_qr_solve(&L->qr, x);
        return rc;
    }
    vfs_rsys_compress(sys);
    if (!L->F->Lx) {
        rc = vfs_chol_alloc(L->F, L->S, A->n, L->config);
        if (rc != VFSLAM_OK) return rc;
    }
    rc = form_normal(L, A);
    if (rc != VFSLAM_OK) return rc;
    rc = vfs_chol_factor(L->F, L->C, L->S);
    L->bytes = L->F->bytes + (size_t)(L->AtA->p[L->AtA->n] + L->AT->p[L->AT->n] + L->C->p[L->C->n]) *
                                 (sizeof(int) + sizeof(double));
    if (rc == VFSLAM_ERR_RANK_DEFICIENT && L->S->pinv) {
        /* the failing pivot's column of the permuted matrix, back to A's column */
        int j;
        for (j = 0; j < A->n; ++j)
            if (L->S->pinv[j] == L->F->failed_column) L->failed_column = j;
    }
    if (rc != VFSLAM_OK) return rc;
    n = L->AtA->n;
    for (k = 0; k < n; ++k) L->ywork[k] = 0.0;
    cs_di_gaxpy(L->AT, b, L->ywork); /* y = A' b */
    /* C(pinv[i], pinv[j]) = (A'A)(i, j): scatter y into C's order, solve, gather back */
    cs_di_ipvec(L->S->pinv, L->ywork, L->work, n);
    vfs_chol_solve(L->F, L->work);
    cs_di_pvec(L->S->pinv, L->work, x, n);
    return VFSLAM_OK;
}

void vfs_lsq_free(vfs_lsq *L)
{
    if (!L->use_cholesky) {
        vfs_qr_free(&L->qr);
        return;
    }
    free_normal(L);
    if (L->F && L->F->Lx) vfs_chol_free(L->F);
    if (L->S) cs_di_sfree(L->S);
    L->S = NULL;
}
