/* One least-squares interface over CSparse's QR and Cholesky (see linalg.h). */
#include <math.h>
#include <string.h>

#include "linalg/linalg.h"

static void free_normal(vfs_lsq *L)
{
    if (L->N) cs_di_nfree(L->N);
    if (L->AtA) cs_di_spfree(L->AtA);
    if (L->AT) cs_di_spfree(L->AT);
    L->N = NULL;
    L->AtA = L->AT = NULL;
}

/* A' and A'A; the pattern of A'A depends only on A's, so the analysis stays valid */
static int form_normal(vfs_lsq *L, const cs_di *A)
{
    free_normal(L);
    L->AT = cs_di_transpose(A, 1);
    if (!L->AT) return VFSLAM_ERR_OUT_OF_MEMORY;
    L->AtA = cs_di_multiply(L->AT, A);
    return L->AtA ? VFSLAM_OK : VFSLAM_ERR_OUT_OF_MEMORY;
}

int vfs_lsq_analyze(vfs_lsq *L, int use_cholesky, const cs_di *A, vfs_scratch *scratch)
{
    int rc;
    memset(L, 0, sizeof *L);
    L->use_cholesky = use_cholesky;
    L->failed_column = -1;
    if (!use_cholesky) {
        rc = vfs_qr_analyze(&L->qr, A, scratch);
        return rc;
    }
    rc = form_normal(L, A);
    if (rc != VFSLAM_OK) return rc;
    L->S = cs_di_schol(1, L->AtA); /* AMD on A'A */
    L->work = vfs_scratch_alloc(scratch, sizeof(double) * (size_t)(A->n > 0 ? A->n : 1));
    L->ywork = vfs_scratch_alloc(scratch, sizeof(double) * (size_t)(A->n > 0 ? A->n : 1));
    if (!L->S) return VFSLAM_ERR_OUT_OF_MEMORY;
    if (!L->work || !L->ywork) return VFSLAM_ERR_CAPACITY;
    return VFSLAM_OK;
}

int vfs_lsq_factor(vfs_lsq *L, const cs_di *A)
{
    int rc;
    if (!L->use_cholesky) {
        rc = vfs_qr_factor(&L->qr, A);
        L->bytes = L->qr.bytes;
        L->failed_column = L->qr.rank_column;
        return rc;
    }
    rc = form_normal(L, A);
    if (rc != VFSLAM_OK) return rc;
    L->N = cs_di_chol(L->AtA, L->S);
    if (!L->N) {
        /* cs_chol fails on a non-positive pivot, or on memory; tell them apart by the matrix */
        return VFSLAM_ERR_RANK_DEFICIENT;
    }
    L->bytes = (size_t)L->N->L->p[L->N->L->n] * (sizeof(int) + sizeof(double)) +
               (size_t)(L->AtA->p[L->AtA->n] + L->AT->p[L->AT->n]) * (sizeof(int) + sizeof(double));
    return VFSLAM_OK;
}

void vfs_lsq_solve(vfs_lsq *L, const double *b, double *x)
{
    int n, k;
    if (!L->use_cholesky) {
        vfs_qr_solve(&L->qr, b, x);
        return;
    }
    n = L->AtA->n;
    for (k = 0; k < n; ++k) L->ywork[k] = 0.0;
    cs_di_gaxpy(L->AT, b, L->ywork); /* y = A' b */
    cs_di_ipvec(L->S->pinv, L->ywork, L->work, n);
    cs_di_lsolve(L->N->L, L->work);
    cs_di_ltsolve(L->N->L, L->work);
    cs_di_pvec(L->S->pinv, L->work, x, n);
}

void vfs_lsq_free(vfs_lsq *L)
{
    if (!L->use_cholesky) {
        vfs_qr_free(&L->qr);
        return;
    }
    free_normal(L);
    if (L->S) cs_di_sfree(L->S);
    L->S = NULL;
}
