/* §4: CSparse sparse QR, cs_sqr once per sparsity pattern, cs_qr per numeric refactorisation,
 * then cs_happly / cs_usolve per right-hand side. */
#include <math.h>
#include <string.h>

#include "linalg/linalg.h"

/* a pivot below this fraction of the largest one means the column is not determined */
#define VFS_RANK_TOLERANCE 1e-11

int vfs_qr_analyze(vfs_qr *qr, const cs_di *A, vfs_scratch *scratch)
{
    memset(qr, 0, sizeof *qr);
    qr->m = A->m;
    qr->n = A->n;
    qr->rank_column = -1;
    qr->S = cs_di_sqr(3, A, 1);
    if (!qr->S) return VFSLAM_ERR_OUT_OF_MEMORY;
    qr->work = vfs_scratch_alloc(scratch, sizeof(double) * (size_t)(qr->S->m2 > 0 ? qr->S->m2 : 1));
    if (!qr->work) {
        vfs_qr_free(qr);
        return VFSLAM_ERR_SCRATCH;
    }
    return VFSLAM_OK;
}

int vfs_qr_factor(vfs_qr *qr, const cs_di *A)
{
    const cs_di *R;
    double rmax = 0.0;
    int j;
    vfs_qr_free_numeric(qr);
    qr->N = cs_di_qr(A, qr->S);
    if (!qr->N) return VFSLAM_ERR_OUT_OF_MEMORY;
    R = qr->N->U;
    qr->nnz_r = (size_t)R->p[R->n];
    qr->nnz_v = (size_t)qr->N->L->p[qr->N->L->n];
    qr->bytes = (qr->nnz_r + qr->nnz_v) * (sizeof(int) + sizeof(double)) +
                (size_t)(R->n + 1 + qr->N->L->n + 1) * sizeof(int) + (size_t)A->n * sizeof(double) +
                (size_t)(qr->S->m2 + 2 * A->n) * sizeof(int);
    for (j = 0; j < R->n; ++j) {
        double d = R->p[j + 1] > R->p[j] ? fabs(R->x[R->p[j + 1] - 1]) : 0.0;
        if (!isfinite(d)) return VFSLAM_ERR_NUMERICAL;
        if (d > rmax) rmax = d;
    }
    for (j = 0; j < R->n; ++j) {
        /* the diagonal is the last entry of each column of R (cs_usolve relies on it too) */
        int last = R->p[j + 1] - 1;
        double d = last >= R->p[j] && R->i[last] == j ? fabs(R->x[last]) : 0.0;
        if (!(d > VFS_RANK_TOLERANCE * rmax)) {
            qr->rank_column = qr->S->q ? qr->S->q[j] : j;
            return VFSLAM_ERR_RANK_DEFICIENT;
        }
    }
    return VFSLAM_OK;
}

void vfs_qr_solve(vfs_qr *qr, const double *b, double *x)
{
    int k;
    double *w = qr->work;
    /* rows CSparse added for structural rank (m2 > m) must start at zero */
    for (k = 0; k < qr->S->m2; ++k) w[k] = 0.0;
    cs_di_ipvec(qr->S->pinv, b, w, qr->m);
    for (k = 0; k < qr->n; ++k) cs_di_happly(qr->N->L, k, qr->N->B[k], w);
    cs_di_usolve(qr->N->U, w);
    cs_di_ipvec(qr->S->q, w, x, qr->n);
}

void vfs_qr_free_numeric(vfs_qr *qr)
{
    if (qr->N) cs_di_nfree(qr->N);
    qr->N = NULL;
}

void vfs_qr_free(vfs_qr *qr)
{
    vfs_qr_free_numeric(qr);
    if (qr->S) cs_di_sfree(qr->S);
    qr->S = NULL;
}
