/*
 * Up-looking sparse Cholesky in blocks (see linalg.h): 3x3 for the Gauss-Newton normal equations,
 * whose unknowns come three to a node, and 4x4 for the certificate (a node's translation and
 * rotation, two complex numbers).  The same algorithm as cholesky.c with a node where that has a
 * scalar: block row k of L from the elimination-tree reach of block column k of H, one block
 * triangular solve against the rows above, and the diagonal block's own dense Cholesky.  Working
 * on the node graph keeps the index work (reach, scatter, cursors) a ninth (a sixteenth) of the
 * scalar factor's.
 */
#include <math.h>
#include <string.h>

#include "linalg/linalg.h"

#define VFS_B 3
#define VFS_BCHOL(name) vfs_bchol_##name
#include "linalg/block_cholesky_body.h"
#undef VFS_BCHOL
#undef VFS_B

#define VFS_B 4
#define VFS_BCHOL(name) vfs_bchol4_##name
#include "linalg/block_cholesky_body.h"
#undef VFS_BCHOL
#undef VFS_B

size_t vfs_bchol_request(const cs_dis *S, int nb, int hnz, int bs)
{
    size_t lnz = (size_t)S->cp[nb], bb = (size_t)(bs * bs);
    /* one allocation: L's values, H's values, the dense block work vector, then the int arrays */
    return sizeof(double) * bb * (lnz + (size_t)hnz + (size_t)nb) +
           sizeof(int) * ((size_t)nb + 1 + lnz + 3 * (size_t)nb);
}

void vfs_bchol_free(vfs_bchol *F)
{
    vfs_heap_free(F->config, F->Lx); /* the start of the one block */
    memset(F, 0, sizeof *F);
}

/*
 * Selected inversion (Takahashi, Fagan and Chen 1973), 3x3 blocks: the blocks of Z = H^-1 on the
 * pattern of L, from the factor alone.  Z L = L^-T gives, column j from the last to the first,
 *   Z(i, j) = -sum_k Z(i, k) G_k  (i, k in struct(j), G_k = L(k, j) L(j, j)^-1),
 *   Z(j, j) = L(j, j)^-T L(j, j)^-1 - sum_k G_k' Z(k, j),
 * where every Z(i, k) needed lies in the pattern already computed (struct(j) is a clique of the
 * filled graph).  The cost is that of the factorisation, O(sum_j |struct(j)|^2) block products
 * (times a binary search for Z(i, k)); Zx has one 3x3 block per block entry of L, in L's order.
 */
static const double *selinv_find(const vfs_bchol *F, const double *Zx, int i, int k, int *transposed)
{
    int lo, hi;
    *transposed = i < k;
    if (i < k) { int t = i; i = k; k = t; }
    if (i == k) return &Zx[9 * (size_t)F->Lp[k]];
    /* the rows of a column of L are ascending (the up-looking factor appends them in order) */
    lo = F->Lp[k] + 1;
    hi = F->Lp[k + 1] - 1;
    while (lo <= hi) {
        int mid = lo + (hi - lo) / 2;
        if (F->Li[mid] == i) return &Zx[9 * (size_t)mid];
        if (F->Li[mid] < i) lo = mid + 1;
        else hi = mid - 1;
    }
    return NULL;
}

int vfs_bchol_selinv(const vfs_bchol *F, double *Zx)
{
    static const double identity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    int j, p, q, r, c, t;
    double *G = F->X; /* the factor's dense work vector: one G_k per entry of a column */
    for (j = F->nb - 1; j >= 0; --j) {
        int p0 = F->Lp[j], p1 = F->Lp[j + 1];
        double Linv[9], *Zjj = &Zx[9 * (size_t)p0];
        vfs_bchol_lower_solve(&F->Lx[9 * (size_t)p0], identity, Linv);
        for (p = p0 + 1; p < p1; ++p) {
            const double *B = &F->Lx[9 * (size_t)p];
            double *Gk = &G[9 * (size_t)(p - p0 - 1)];
            for (r = 0; r < 3; ++r)
                for (c = 0; c < 3; ++c)
                    Gk[3 * r + c] = B[3 * r] * Linv[c] + B[3 * r + 1] * Linv[3 + c] + B[3 * r + 2] * Linv[6 + c];
        }
        for (p = p0 + 1; p < p1; ++p) {
            double *Zij = &Zx[9 * (size_t)p];
            memset(Zij, 0, sizeof(double) * 9);
            for (q = p0 + 1; q < p1; ++q) {
                const double *Gk = &G[9 * (size_t)(q - p0 - 1)];
                int tr;
                const double *Zik = selinv_find(F, Zx, F->Li[p], F->Li[q], &tr);
                if (!Zik) return VFSLAM_ERR_NUMERICAL; /* not a filled graph: cannot happen */
                for (r = 0; r < 3; ++r)
                    for (c = 0; c < 3; ++c) {
                        double v = 0.0;
                        for (t = 0; t < 3; ++t) v += (tr ? Zik[3 * t + r] : Zik[3 * r + t]) * Gk[3 * t + c];
                        Zij[3 * r + c] -= v;
                    }
            }
        }
        /* Z(j, j) = Linv' Linv - sum_k G_k' Z(k, j) */
        for (r = 0; r < 3; ++r)
            for (c = 0; c < 3; ++c) {
                double v = Linv[r] * Linv[c] + Linv[3 + r] * Linv[3 + c] + Linv[6 + r] * Linv[6 + c];
                for (p = p0 + 1; p < p1; ++p) {
                    const double *Gk = &G[9 * (size_t)(p - p0 - 1)], *Zkj = &Zx[9 * (size_t)p];
                    v -= Gk[r] * Zkj[c] + Gk[3 + r] * Zkj[3 + c] + Gk[6 + r] * Zkj[6 + c];
                }
                Zjj[3 * r + c] = v;
            }
        /* symmetric up to rounding: keep it exactly so */
        for (r = 0; r < 3; ++r)
            for (c = r + 1; c < 3; ++c) Zjj[3 * r + c] = Zjj[3 * c + r] = 0.5 * (Zjj[3 * r + c] + Zjj[3 * c + r]);
    }
    return VFSLAM_OK;
}

int vfs_bchol_selinv_block(const vfs_bchol *F, const double *Zx, int i, int k, double out[9])
{
    int tr, r, c;
    const double *Z = selinv_find(F, Zx, i, k, &tr);
    if (!Z) return 0;
    for (r = 0; r < 3; ++r)
        for (c = 0; c < 3; ++c) out[3 * r + c] = tr ? Z[3 * c + r] : Z[3 * r + c];
    return 1;
}

/*
 * Y = L^-1 E_p for the three unit columns of block p: nonzero only on the elimination-tree path
 * from p to its root (the rows of a column of L are ancestors of it), so the cost is that of the
 * path's columns, not of L.  Then any block of H^-1 = L^-T L^-1 is a sum over a path:
 * H^-1(a, b) = sum_k Y_a(k)' Y_b(k).  Y: 9 nb values, zero on entry outside p's path (the path is
 * zeroed by vfs_bchol_path_clear).
 */
void vfs_bchol_path_solve(const vfs_bchol *F, const int *parent, int p, double *Y)
{
    int k, q, r, c, t;
    double X[9];
    memset(&Y[9 * (size_t)p], 0, sizeof(double) * 9);
    Y[9 * (size_t)p] = Y[9 * (size_t)p + 4] = Y[9 * (size_t)p + 8] = 1.0;
    for (k = p; k != -1; k = parent[k]) {
        double *Yk = &Y[9 * (size_t)k];
        memcpy(X, Yk, sizeof X);
        vfs_bchol_lower_solve(&F->Lx[9 * (size_t)F->Lp[k]], X, Yk);
        for (q = F->Lp[k] + 1; q < F->Lp[k + 1]; ++q) {
            const double *B = &F->Lx[9 * (size_t)q];
            double *Yr = &Y[9 * (size_t)F->Li[q]];
            for (r = 0; r < 3; ++r)
                for (c = 0; c < 3; ++c) {
                    double v = 0.0;
                    for (t = 0; t < 3; ++t) v += B[3 * r + t] * Yk[3 * t + c];
                    Yr[3 * r + c] -= v;
                }
        }
    }
}

void vfs_bchol_path_clear(const int *parent, int p, double *Y)
{
    int k;
    for (k = p; k != -1; k = parent[k]) memset(&Y[9 * (size_t)k], 0, sizeof(double) * 9);
}

void vfs_bchol_path_product(const int *parent, int a, const double *Ya, const double *Yb, double Z[9])
{
    int k, r, c, t;
    memset(Z, 0, sizeof(double) * 9);
    for (k = a; k != -1; k = parent[k])
        for (r = 0; r < 3; ++r)
            for (c = 0; c < 3; ++c) {
                double v = 0.0;
                for (t = 0; t < 3; ++t) v += Ya[9 * (size_t)k + 3 * t + r] * Yb[9 * (size_t)k + 3 * t + c];
                Z[3 * r + c] += v;
            }
}
