/*
 * The certificate matrix and its proof (DESIGN.md "Certificate").
 *
 * M is the Hermitian form of F over z = (t, r): F(z) = z* M z, with one edge adding
 *   2 kappa |r_j - r_ij r_i|^2 + tau |t_j - t_i - t_ij r_i|^2.
 * At the estimate z^ (|r_k| = 1), Lambda_k = Re(conj(r_k) (M z^)_{r_k}) and S = M - blkdiag(0, Lambda).
 * For any real Lambda with S + eta I_rot >= 0 and any feasible z (|r_k| = 1),
 *   z* M z >= z* blkdiag(0, Lambda - eta I) z = sum_k Lambda_k - n eta,
 * so sum Lambda - n eta bounds the rank-one problem and its semidefinite relaxation from below
 * (weak Lagrangian duality); at a critical point sum Lambda = F(z^), and the gap is n eta.
 *
 * The proof factorises S' - sigma I in floating point, S' the real-expanded S without node 0 (its
 * translation is the grounding, its rotation is cut: see vfs_certificate_check), in 4x4 node blocks
 * (t_k, r_k as Re, Im pairs) on the polish's node-graph ordering.  When the factorisation runs to
 * completion, L L' = A + dA with |dA| <= gamma_{k+1} |L| |L'| (k the most nonzeros in a row of L:
 * Demmel 1989, Higham 2002 Thm 10.3; a block factorisation performs the scalar one's operations in
 * another order), so ||dA||_2 <= gamma_{k+1} || |L| |L'| ||_inf, computed from L afterwards.  With
 * the rounding of forming S' bounded the same way (gamma of the terms summed into an entry times
 * the row's sum of absolute terms), S' >= (sigma - both) I is proven.  Round to nearest, no underflow.
 */
#include <float.h>
#include <math.h>
#include <string.h>

#include "core/heap.h"
#include "linalg/linalg.h"
#include "solve/certify.h"
#include "solve/normal_equations.h"

#define VFS_UNIT_ROUNDOFF (DBL_EPSILON / 2.0)
#define VFS_SHIFT_TRIES 60
#define VFS_MU_FRACTION 1e-10 /* the first shift tried, of the largest rotation diagonal */
#define VFS_BLOCK 16          /* values of one 4x4 block */

static double gamma_of(double terms)
{
    double nu = terms * VFS_UNIT_ROUNDOFF;
    return nu / (1.0 - nu);
}

/* What the decision needs of one estimate: S' unshifted in N's block pattern, Lambda, and bounds. */
typedef struct cert_form {
    uint32_t n;
    const vfs_stage *S;    /* whose allocator and account hold the arrays below */
    size_t base_count;
    vfs_normal N;          /* node pattern without node 0, AMD order, cs_schol, the 4x4 factor */
    double *base;          /* S' values, VFS_BLOCK a block entry of N.C */
    double *lambda;        /* Lambda_k, n */
    double max_rot_diag;   /* largest M_{r_k r_k} */
    double norm_inf;       /* ||M||_inf */
    double form_error;     /* bound on ||fl(S') - S'||_2 (entries and the diagonal updates) */
    double sum_lambda, sum_lambda_error;
    double s_up_rot;       /* upper bound on |S z^| over the rotation rows */
    double s_up_tra;       /* the same over the translation rows (~0 where t is optimal for r) */
    double q_low;          /* lower bound on z^' S z^ */
    double r0_squared_low; /* lower bound on |r_0|^2 */
} cert_form;

/* complex c = a + ib at complex unknowns (p, q) of a node block (0: t, 1: r): [[a, -b], [b, a]] */
static void add_complex(double *B, int p, int q, double a, double b)
{
    B[4 * (2 * p) + 2 * q] += a;
    B[4 * (2 * p) + 2 * q + 1] -= b;
    B[4 * (2 * p + 1) + 2 * q] += b;
    B[4 * (2 * p + 1) + 2 * q + 1] += a;
}

/* |a| + |b| into the real rows of complex unknowns p (node k) and q (node l), both directions */
static void add_abs(double *absrow, uint32_t k, int p, uint32_t l, int q, double a, double b)
{
    double v = fabs(a) + fabs(b);
    absrow[4 * k + 2 * p] += v;
    absrow[4 * k + 2 * p + 1] += v;
    if (k == l && p == q) return;
    absrow[4 * l + 2 * q] += v;
    absrow[4 * l + 2 * q + 1] += v;
}

/*
 * S' in blocks, Lambda, and what the decision needs of z^ (grounded: t_k = x_k - x_0), s and q
 * from the edges' residuals rather than from products with S (no cancellation of large
 * translations): s = S z^, whose rows are (M z)_t and (M z)_r - Lambda r, and
 * q = z^' S z^ = F(z^) - sum Lambda |r|^2, each with a bound on its rounding (residual component
 * errors gamma_5 of the magnitudes summed).
 */
static void form_temps_free(const vfs_stage *S, uint32_t n, double *mz, double *mz_err, double *mz_abs,
                            double *zr, double *zt, double *absrow, double *rot_diag, int *degree)
{
    vfs_stage_free(S, mz, sizeof(double) * 4 * (size_t)n);
    vfs_stage_free(S, mz_err, sizeof(double) * 2 * (size_t)n);
    vfs_stage_free(S, mz_abs, sizeof(double) * 2 * (size_t)n);
    vfs_stage_free(S, zr, sizeof(double) * 2 * (size_t)n);
    vfs_stage_free(S, zt, sizeof(double) * 2 * (size_t)n);
    vfs_stage_free(S, absrow, sizeof(double) * 4 * (size_t)n);
    vfs_stage_free(S, rot_diag, sizeof(double) * (size_t)n);
    vfs_stage_free(S, degree, sizeof(int) * (size_t)n);
}

size_t vfs_certificate_check_extra(uint32_t n, int nnz_blocks, int blocks)
{
    size_t nn = n, dim = 4 * (size_t)blocks, held, temps, rounding, eigen;
    /* S' values and Lambda for the whole check; beside them, one at a time, form()'s sums, the
     * factor's rounding sums, the inverse iteration's two vectors */
    held = vfs_size_add(vfs_heap_array((size_t)VFS_BLOCK * (size_t)(nnz_blocks > 0 ? nnz_blocks : 1), sizeof(double)),
                        vfs_heap_array(nn, sizeof(double)));
    temps = 2 * vfs_heap_array(4 * nn, sizeof(double)) + 4 * vfs_heap_array(2 * nn, sizeof(double)) +
            vfs_heap_array(nn, sizeof(double)) + vfs_heap_array(nn, sizeof(int));
    rounding = 2 * vfs_heap_array(dim, sizeof(double)) + vfs_heap_array(dim, sizeof(int));
    eigen = 2 * vfs_heap_array(dim, sizeof(double));
    if (rounding > temps) temps = rounding;
    if (eigen > temps) temps = eigen;
    return vfs_size_add(held, temps);
}

static int form(const vfs_stage *S, const vfslam_pose *pose, cert_form *f, double *objective)
{
    const vfs_graph *G = S->graph;
    vfs_normal *N = &f->N;
    uint32_t n = G->node_count, m = G->edge_count, k;
    double *mz, *mz_err, *mz_abs, *zr, *zt, *absrow, *rot_diag;
    double F = 0.0, F_err = 0.0, max_abs_diag = 0.0, s2 = 0.0, s_err2 = 0.0, q_err;
    double s2_tra = 0.0, s_err2_tra = 0.0;
    int *degree, maxdeg = 0, rc, nnz_blocks;
    f->n = n;
    f->S = S;
    rc = vfs_normal_symbolic(N, S, 1, 4);
    if (rc == VFSLAM_OK) {
        nnz_blocks = N->C->p[N->blocks];
        rc = vfs_heap_admit(S, vfs_size_add(vfs_normal_predict(N),
                                            vfs_certificate_check_extra(n, nnz_blocks, N->blocks)),
                            "certificate");
        if (rc != VFSLAM_OK) return rc;
        rc = vfs_normal_alloc(N, S);
    }
    if (rc != VFSLAM_OK) return vfs_normal_error(S, rc, N, "certificate");
    nnz_blocks = N->C->p[N->blocks];
    f->base_count = (size_t)VFS_BLOCK * (size_t)(nnz_blocks > 0 ? nnz_blocks : 1);
    f->base = vfs_stage_calloc(S, f->base_count, sizeof(double));
    f->lambda = vfs_stage_calloc(S, n, sizeof(double));
    mz = vfs_stage_calloc(S, 4 * (size_t)n, sizeof(double));     /* (M z)_{r_k}, (M z)_{t_k}: complex each */
    mz_err = vfs_stage_calloc(S, 2 * (size_t)n, sizeof(double)); /* their rounding bounds (per node, r and t) */
    mz_abs = vfs_stage_calloc(S, 2 * (size_t)n, sizeof(double)); /* sums of |terms| (per node, r and t) */
    zr = vfs_stage_alloc(S, 2 * sizeof(double) * (size_t)n);
    zt = vfs_stage_alloc(S, 2 * sizeof(double) * (size_t)n);
    absrow = vfs_stage_calloc(S, 4 * (size_t)n, sizeof(double));
    rot_diag = vfs_stage_calloc(S, n, sizeof(double));
    degree = vfs_stage_calloc(S, n, sizeof(int));
    if (!f->base || !f->lambda || !mz || !mz_err || !mz_abs || !zr || !zt || !absrow || !rot_diag || !degree) {
        form_temps_free(S, n, mz, mz_err, mz_abs, zr, zt, absrow, rot_diag, degree);
        return VFSLAM_ERR_OUT_OF_MEMORY;
    }
    for (k = 0; k < n; ++k) {
        zr[2 * k] = cos(pose[k].theta);
        zr[2 * k + 1] = sin(pose[k].theta);
        zt[2 * k] = pose[k].x - pose[0].x;
        zt[2 * k + 1] = pose[k].y - pose[0].y;
    }
    for (k = 0; k < m; ++k) {
        const vfs_edge_rec *E = &G->edges[k];
        uint32_t i = E->from, j = E->to;
        double w, tau, cr = E->cos_dtheta, sr = E->sin_dtheta, tt;
        double ci = zr[2 * i], si = zr[2 * i + 1], cj = zr[2 * j], sj = zr[2 * j + 1];
        double er_re, er_im, et_re, et_im, gx, gy, der, det, e_r, e_t, a_r, a_t;
        if (!vfs_graph_edge_used(G, k)) continue;
        vfs_chordal_weights(E, &w, &tau);
        tt = E->dx * E->dx + E->dy * E->dy;
        degree[i]++;
        degree[j]++;
        /* M's blocks (complex unknowns 0 = t, 1 = r of a node), node 0 left out (S'):
         *   (i,i) = [[tau, tau t_ij], [tau conj(t_ij), w + tau |t_ij|^2]],  (j,j) = [[tau, 0], [0, w]],
         *   (i,j) = [[-tau, 0], [-tau conj(t_ij), -w conj(r_ij)]]; (j,i) its conjugate transpose */
        if (i > 0) {
            double *B = &f->base[VFS_BLOCK * N->diag_slot[i - 1]];
            add_complex(B, 0, 0, tau, 0.0);
            add_complex(B, 0, 1, tau * E->dx, tau * E->dy);
            add_complex(B, 1, 0, tau * E->dx, -tau * E->dy);
            add_complex(B, 1, 1, w + tau * tt, 0.0);
        }
        if (j > 0) {
            double *B = &f->base[VFS_BLOCK * N->diag_slot[j - 1]];
            add_complex(B, 0, 0, tau, 0.0);
            add_complex(B, 1, 1, w, 0.0);
        }
        if (i > 0 && j > 0) {
            int slot = N->edge_slot[k];
            double *B = &f->base[VFS_BLOCK * (slot >> 1)];
            if (slot & 1) { /* the pattern holds (j, i): the conjugate transpose */
                add_complex(B, 0, 0, -tau, 0.0);
                add_complex(B, 0, 1, -tau * E->dx, -tau * E->dy);
                add_complex(B, 1, 1, -w * cr, -w * sr);
            } else {
                add_complex(B, 0, 0, -tau, 0.0);
                add_complex(B, 1, 0, -tau * E->dx, tau * E->dy);
                add_complex(B, 1, 1, -w * cr, w * sr);
            }
        }
        /* the absolute row sums of all of M (node 0 too: an upper bound for S') */
        add_abs(absrow, i, 0, i, 0, tau, 0.0);
        add_abs(absrow, j, 0, j, 0, tau, 0.0);
        add_abs(absrow, j, 0, i, 0, tau, 0.0);
        add_abs(absrow, i, 1, i, 1, w + tau * tt, 0.0);
        add_abs(absrow, j, 1, j, 1, w, 0.0);
        add_abs(absrow, j, 1, i, 1, w * cr, w * sr);
        add_abs(absrow, j, 0, i, 1, tau * E->dx, tau * E->dy);
        add_abs(absrow, i, 0, i, 1, tau * E->dx, tau * E->dy);
        rot_diag[i] += w + tau * tt;
        rot_diag[j] += w;
        /* the residuals e_r = r_j - r_ij r_i, e_t = t_j - t_i - t_ij r_i and their rounding */
        er_re = cj - (cr * ci - sr * si);
        er_im = sj - (cr * si + sr * ci);
        gx = ci * E->dx - si * E->dy;
        gy = si * E->dx + ci * E->dy;
        et_re = zt[2 * j] - zt[2 * i] - gx;
        et_im = zt[2 * j + 1] - zt[2 * i + 1] - gy;
        der = gamma_of(5.0) * 3.0; /* |r| <= 1 + u: three unit magnitudes */
        det = gamma_of(5.0) * (fabs(zt[2 * j]) + fabs(zt[2 * j + 1]) + fabs(zt[2 * i]) + fabs(zt[2 * i + 1]) +
                               2.0 * (fabs(E->dx) + fabs(E->dy)));
        e_r = sqrt(er_re * er_re + er_im * er_im);
        e_t = sqrt(et_re * et_re + et_im * et_im);
        F += w * e_r * e_r + tau * e_t * e_t;
        F_err += w * (3.0 * e_r * der + 2.0 * der * der) + tau * (3.0 * e_t * det + 2.0 * det * det);
        /* (Mz)_{r_j} += w e_r;  (Mz)_{r_i} -= w conj(r_ij) e_r + tau conj(t_ij) e_t;
         * (Mz)_{t_j} += tau e_t;  (Mz)_{t_i} -= tau e_t */
        mz[4 * j] += w * er_re;
        mz[4 * j + 1] += w * er_im;
        mz[4 * i] -= w * (cr * er_re + sr * er_im) + tau * (E->dx * et_re + E->dy * et_im);
        mz[4 * i + 1] -= w * (cr * er_im - sr * er_re) + tau * (E->dx * et_im - E->dy * et_re);
        mz[4 * j + 2] += tau * et_re;
        mz[4 * j + 3] += tau * et_im;
        mz[4 * i + 2] -= tau * et_re;
        mz[4 * i + 3] -= tau * et_im;
        /* each term's error: its coefficient times the residual's error (mz_err), plus the rounding
         * of the product and the sum, gamma of the term's magnitude (mz_abs) */
        a_r = 1.5 * w * der;
        a_t = 1.5 * tau * det;
        mz_err[2 * j] += a_r;
        mz_err[2 * i] += a_r + a_t * (fabs(E->dx) + fabs(E->dy));
        mz_err[2 * j + 1] += a_t;
        mz_err[2 * i + 1] += a_t;
        mz_abs[2 * j] += w * e_r;
        mz_abs[2 * i] += w * e_r + tau * e_t * (fabs(E->dx) + fabs(E->dy));
        mz_abs[2 * j + 1] += tau * e_t;
        mz_abs[2 * i + 1] += tau * e_t;
    }
    f->sum_lambda = 0.0;
    f->sum_lambda_error = 0.0;
    f->max_rot_diag = 0.0;
    for (k = 0; k < n; ++k) {
        double ck = zr[2 * k], sk = zr[2 * k + 1], sre, sim, g, er, et;
        if (degree[k] > maxdeg) maxdeg = degree[k];
        if (rot_diag[k] > f->max_rot_diag) f->max_rot_diag = rot_diag[k];
        f->lambda[k] = ck * mz[4 * k] + sk * mz[4 * k + 1]; /* Re(conj(r_k) (Mz)_k) */
        f->sum_lambda += f->lambda[k] * (ck * ck + sk * sk);
        f->sum_lambda_error += fabs(f->lambda[k]);
        if (k > 0) {
            /* S' = M - Lambda on the rotation diagonal */
            double *B = &f->base[VFS_BLOCK * N->diag_slot[k - 1]];
            B[10] -= f->lambda[k];
            B[15] -= f->lambda[k];
            if (fabs(B[10]) > max_abs_diag) max_abs_diag = fabs(B[10]);
            if (fabs(B[0]) > max_abs_diag) max_abs_diag = fabs(B[0]);
        }
        if (fabs(f->lambda[k]) > max_abs_diag) max_abs_diag = fabs(f->lambda[k]);
        if (rot_diag[k] > max_abs_diag) max_abs_diag = rot_diag[k];
        /* s's rows: (Mz)_r - Lambda r (the rotation gradient's tangential part), (Mz)_t (k >= 1) */
        g = gamma_of(2.0 * degree[k] + 4.0);
        sre = mz[4 * k] - f->lambda[k] * ck;
        sim = mz[4 * k + 1] - f->lambda[k] * sk;
        er = 2.0 * (mz_err[2 * k] * (1.0 + g) + g * mz_abs[2 * k] + 4.0 * VFS_UNIT_ROUNDOFF * fabs(f->lambda[k]));
        s2 += sre * sre + sim * sim;
        s_err2 += er * er;
        if (k > 0) {
            et = 2.0 * (mz_err[2 * k + 1] * (1.0 + g) + g * mz_abs[2 * k + 1]);
            s2_tra += mz[4 * k + 2] * mz[4 * k + 2] + mz[4 * k + 3] * mz[4 * k + 3];
            s_err2_tra += et * et;
        }
    }
    f->sum_lambda_error *= gamma_of((double)n + 4.0);
    /* q = F(z) - sum Lambda |r|^2, bounded below */
    q_err = F_err + gamma_of(2.0 * (double)m + 8.0) * F + f->sum_lambda_error;
    f->q_low = F - f->sum_lambda - q_err - VFS_UNIT_ROUNDOFF * fabs(F - f->sum_lambda);
    f->s_up_rot = sqrt(s2) * (1.0 + 4.0 * VFS_UNIT_ROUNDOFF) + sqrt(s_err2);
    f->s_up_tra = sqrt(s2_tra) * (1.0 + 4.0 * VFS_UNIT_ROUNDOFF) + sqrt(s_err2_tra);
    f->r0_squared_low = (zr[0] * zr[0] + zr[1] * zr[1]) * (1.0 - 4.0 * VFS_UNIT_ROUNDOFF);
    f->norm_inf = 0.0;
    for (k = 0; k < 4 * n; ++k)
        if (absrow[k] > f->norm_inf) f->norm_inf = absrow[k];
    /* each entry sums at most 2 terms an incident edge, each a product of at most 3 rounded
     * operations; the diagonal updates (- Lambda_k, - sigma) round twice more */
    f->form_error = gamma_of(2.0 * maxdeg + 8.0) * f->norm_inf + 4.0 * VFS_UNIT_ROUNDOFF * max_abs_diag;
    form_temps_free(S, n, mz, mz_err, mz_abs, zr, zt, absrow, rot_diag, degree);
    *objective = F;
    return VFSLAM_OK;
}

static void form_free(cert_form *f)
{
    vfs_normal_free(&f->N);
    if (f->S) {
        vfs_stage_free(f->S, f->base, sizeof(double) * f->base_count);
        vfs_stage_free(f->S, f->lambda, sizeof(double) * f->n);
    }
    f->base = f->lambda = NULL;
}

/* factorise S' - diag(sigma_tra on translations, sigma_rot on rotations): VFSLAM_OK (positive
 * definite in floating point), RANK_DEFICIENT */
static int factor_shifted(cert_form *f, double sigma_rot, double sigma_tra)
{
    vfs_normal *N = &f->N;
    int b, nnz = N->C->p[N->blocks];
    memcpy(N->F.Hx, f->base, sizeof(double) * VFS_BLOCK * (size_t)nnz);
    for (b = 0; b < N->blocks; ++b) {
        double *B = &N->F.Hx[VFS_BLOCK * N->diag_slot[b]];
        B[0] -= sigma_tra; B[5] -= sigma_tra; B[10] -= sigma_rot; B[15] -= sigma_rot;
    }
    return vfs_bchol4_factor(&N->F, N->C, N->S);
}

/* gamma_{k+1} || |L| |L'| ||_inf of the block factor: its backward error, a bound on ||dA||_2 */
static void rounding_free(const vfs_stage *S, int dim, double *colsum, double *rowsum, int *rowcount)
{
    vfs_stage_free(S, colsum, sizeof(double) * (size_t)dim);
    vfs_stage_free(S, rowsum, sizeof(double) * (size_t)dim);
    vfs_stage_free(S, rowcount, sizeof(int) * (size_t)dim);
}

static double factor_rounding(const cert_form *f)
{
    const vfs_bchol *F = &f->N.F;
    int nb = F->nb, dim = 4 * nb, J, p, a, b, most = 0;
    double *colsum = vfs_stage_calloc(f->S, (size_t)dim, sizeof(double));
    double *rowsum = vfs_stage_calloc(f->S, (size_t)dim, sizeof(double));
    int *rowcount = vfs_stage_calloc(f->S, (size_t)dim, sizeof(int));
    double worst = 0.0;
    if (!colsum || !rowsum || !rowcount) {
        rounding_free(f->S, dim, colsum, rowsum, rowcount);
        return -1.0; /* no memory: the caller fails the solve */
    }
    for (J = 0; J < nb; ++J)
        for (p = F->Lp[J]; p < F->Lp[J + 1]; ++p)
            for (a = 0; a < 4; ++a) {
                rowcount[4 * F->Li[p] + a] += 4;
                for (b = 0; b < 4; ++b) colsum[4 * J + b] += fabs(F->Lx[VFS_BLOCK * p + 4 * a + b]);
            }
    /* (|L| |L'| 1)_i = sum_j |L_ij| colsum_j */
    for (J = 0; J < nb; ++J)
        for (p = F->Lp[J]; p < F->Lp[J + 1]; ++p)
            for (a = 0; a < 4; ++a)
                for (b = 0; b < 4; ++b)
                    rowsum[4 * F->Li[p] + a] += fabs(F->Lx[VFS_BLOCK * p + 4 * a + b]) * colsum[4 * J + b];
    for (a = 0; a < dim; ++a) {
        if (rowsum[a] > worst) worst = rowsum[a];
        if (rowcount[a] > most) most = rowcount[a];
    }
    rounding_free(f->S, dim, colsum, rowsum, rowcount);
    return gamma_of((double)most + 1.0) * worst;
}

/* y = S' x in the permuted block order (the pattern's upper triangle, diagonal blocks whole) */
static void multiply(const cert_form *f, const double *x, double *y)
{
    const cs_di *C = f->N.C;
    int J, p, a, b;
    memset(y, 0, sizeof(double) * 4 * (size_t)f->N.blocks);
    for (J = 0; J < C->n; ++J)
        for (p = C->p[J]; p < C->p[J + 1]; ++p) {
            int row = C->i[p];
            const double *B = &f->base[VFS_BLOCK * p];
            for (a = 0; a < 4; ++a)
                for (b = 0; b < 4; ++b) {
                    y[4 * row + a] += B[4 * a + b] * x[4 * J + b];
                    if (row != J) y[4 * J + b] += B[4 * a + b] * x[4 * row + a];
                }
        }
}

static double dot(const double *a, const double *b, int n)
{
    double s = 0.0;
    int k;
    for (k = 0; k < n; ++k) s += a[k] * b[k];
    return s;
}

/*
 * The smallest eigenvalue of S' and its eigenvector by inverse iteration with (S' + mu I)^-1, mu
 * the first of start, 4 start, 16 start, ... for which S' + mu I factorises (with have_factor the
 * factor in N is used as it is, for the shift -mu).  The Rayleigh quotient rho = v'S'v is an upper
 * bound on lambda_min(S'), so rho < 0 is a proof that S' (and S) is not positive semidefinite.
 * v comes back in the layout of certify.h (vfs_cert_rot / vfs_cert_tra, zero on node 0's
 * rotation), unless NULL.
 */
static int smallest_eigenpair(cert_form *f, double mu, int have_factor, int iterations, double *rho,
                              double *v)
{
    vfs_normal *N = &f->N;
    int dim = 4 * N->blocks, it, k, rc = have_factor ? VFSLAM_OK : VFSLAM_ERR_RANK_DEFICIENT, tries;
    uint32_t node;
    double last = INFINITY;
    size_t vec = sizeof(double) * (size_t)(dim > 0 ? dim : 1);
    double *x = vfs_stage_alloc(f->S, vec);
    double *Sx = vfs_stage_alloc(f->S, vec);
    if (!x || !Sx) { vfs_stage_free(f->S, x, vec); vfs_stage_free(f->S, Sx, vec); return VFSLAM_ERR_OUT_OF_MEMORY; }
    for (tries = 0; tries < VFS_SHIFT_TRIES && rc == VFSLAM_ERR_RANK_DEFICIENT; ++tries) {
        rc = factor_shifted(f, -mu, -mu);
        if (rc == VFSLAM_ERR_RANK_DEFICIENT) mu *= 4.0;
    }
    if (rc != VFSLAM_OK) { vfs_stage_free(f->S, x, vec); vfs_stage_free(f->S, Sx, vec); return VFSLAM_ERR_NUMERICAL; }
    /* a start with a component along every direction (deterministic) */
    for (k = 0; k < dim; ++k) x[k] = 1.0 + 0.5 * sin(1.0 + 0.37 * k);
    *rho = NAN;
    for (it = 0; it < iterations; ++it) {
        double norm = sqrt(dot(x, x, dim));
        for (k = 0; k < dim; ++k) x[k] /= norm;
        multiply(f, x, Sx);
        *rho = dot(x, Sx, dim);
        if (fabs(*rho - last) <= 1e-6 * fabs(*rho)) break;
        last = *rho;
        vfs_bchol4_solve(&N->F, x); /* x := (S' + mu I)^-1 x, both in the permuted order */
    }
    if (v) {
        double norm = sqrt(dot(x, x, dim));
        v[0] = v[1] = 0.0;
        for (node = 1; node < f->n; ++node) {
            const double *xb = &x[4 * N->block_of[node - 1]];
            int t = vfs_cert_tra(node, f->n), r = vfs_cert_rot(node);
            v[t] = xb[0] / norm;
            v[t + 1] = xb[1] / norm;
            v[r] = xb[2] / norm;
            v[r + 1] = xb[3] / norm;
        }
    }
    vfs_stage_free(f->S, x, vec);
    vfs_stage_free(f->S, Sx, vec);
    return VFSLAM_OK;
}

/* What one factorisation proves: S' >= diag(mu_tra on translations, mu_rot on rotations). */
typedef struct cert_margin {
    double rot, tra, rounding;
    int out_of_memory;
} cert_margin;

/* the margins one factorisation of S' - diag(sigma_tra, sigma_rot) proves, its rounding (and the
 * formation's) taken off; the translation shift is raised once to 4x the rounding if it was below
 * it.  Both margins 0 when a factorisation fails. */
static cert_margin prove_shift(cert_form *f, double sigma_rot, double sigma_tra)
{
    cert_margin m = {0.0, 0.0, 0.0, 0};
    int attempt;
    for (attempt = 0; attempt < 2; ++attempt) {
        double c;
        if (factor_shifted(f, sigma_rot, sigma_tra) != VFSLAM_OK) return m;
        c = factor_rounding(f);
        if (c < 0.0) { m.out_of_memory = 1; return m; }
        m.rounding = c + f->form_error;
        m.rot = sigma_rot - m.rounding;
        m.tra = sigma_tra - m.rounding;
        if (m.tra > 0.0 || attempt == 1) break;
        sigma_tra = 4.0 * m.rounding;
    }
    if (!(m.rot > 0.0 && m.tra > 0.0)) m.rot = m.tra = 0.0;
    return m;
}

/* the shift on the rotations that the margins prove S + eta I_rot >= 0 for */
static double eta_for(const cert_form *f, cert_margin m)
{
    double eta = (f->s_up_rot * f->s_up_rot / m.rot + f->s_up_tra * f->s_up_tra / m.tra - f->q_low) /
                 f->r0_squared_low;
    return eta > 0.0 ? eta : 0.0;
}

/*
 * The certificate's decision (DESIGN.md "Certificate" states the argument).  S has the null
 * direction z^ (and i z^) at a critical point: the global rotation.  Cutting out node 0's rotation
 * leaves S'; any v is y + W c with W = [z^, i z^] and y zero on that rotation.  With
 * S' >= diag(mu_t I, mu_r I) (translations, rotations), s = S z^ and q = z^' S z^ (both ~0 at a
 * critical point),
 *   v'(S + eta I_rot) v >= mu_r |y_r|^2 + mu_t |y_t|^2 - 2 |c| (|s_r| |y_r| + |s_t| |y_t|)
 *                          + (q + eta |r_0|^2) |c|^2
 *                       >= (q + eta |r_0|^2 - |s_r|^2 / mu_r - |s_t|^2 / mu_t) |c|^2,
 * so eta = (|s_r|^2 / mu_r + |s_t|^2 / mu_t - q) / |r_0|^2, with the |s| bounded above and q below
 * including their rounding, is a shift S + eta I_rot >= 0 is proven for; the bound is
 * sum Lambda - n eta.  Why the two margins: S' has eigenvalues down to ~S_r0r0 / |z^|^2 (rotating
 * the whole map but node 0 costs little), far below rounding when the translations are large,
 * but that direction is mostly translation; on the rotations alone (the Schur complement onto
 * them, which is what shifting only the rotation diagonal tests) the margin is a graph property,
 * and the translation rows of s vanish where the translations are optimal for the rotations, so
 * a rounding-level mu_t suffices there.
 */
int vfs_certificate_check(const vfs_stage *S, const vfslam_pose *pose, vfslam_certificate *c,
                          double *direction)
{
    cert_form f;
    double F = NAN, rho = NAN, rounding = 0.0;
    cert_margin mu = {0.0, 0.0, 0.0, 0};
    uint32_t n = S->graph->node_count;
    int rc;
    memset(&f, 0, sizeof f);
    rc = form(S, pose, &f, &F);
    c->objective = F;
    /* margins the criticality residual allows (one factorisation, usually): first mu_r = mu_t =
     * VFS_MU_FRACTION of the largest rotation diagonal; if that does not factorise, mu_t at the
     * rounding level, then mu_r too; only if the eta that gives is above the cap, a larger mu_r
     * from an estimate of lambda_min(S') (inverse iteration) */
    if (rc == VFSLAM_OK) {
        double tiny = 4.0 * f.form_error;
        double first = VFS_MU_FRACTION * f.max_rot_diag > tiny ? VFS_MU_FRACTION * f.max_rot_diag : tiny;
        /* the same margin on both first (the better eta when the translations allow it), then
         * the translations at the rounding level, then both */
        mu = prove_shift(&f, first, first);
        if (!mu.out_of_memory && mu.rot <= 0.0 && first > tiny) mu = prove_shift(&f, first, tiny);
        if (!mu.out_of_memory && mu.rot <= 0.0 && first > tiny) mu = prove_shift(&f, tiny, tiny);
        if (!mu.out_of_memory && mu.rot > 0.0 && eta_for(&f, mu) > S->config->certify_eta * f.max_rot_diag) {
            rc = smallest_eigenpair(&f, -tiny, 0, 30, &rho, NULL);
            if (rc == VFSLAM_OK && rho > 4.0 * mu.rot) {
                cert_margin better = prove_shift(&f, 0.5 * rho, tiny);
                if (better.out_of_memory || (better.rot > 0.0 && eta_for(&f, better) < eta_for(&f, mu)))
                    mu = better;
            }
        }
        if (mu.out_of_memory) rc = VFSLAM_ERR_OUT_OF_MEMORY;
        rounding = mu.rounding;
        if (rc == VFSLAM_OK && mu.rot <= 0.0) {
            /* no margin proven: a negative eigenvalue (refused: its eigenvector leads the escape),
             * or one too close to zero for double precision to tell (undecided).  The Rayleigh
             * quotient of a unit vector is computed to within the formation error and
             * gamma ||S'||; a witness must be below minus four times that */
            rc = smallest_eigenpair(&f, f.max_rot_diag > 0.0 ? 1e-12 * f.max_rot_diag : 1e-12, 0, 300,
                                    &rho, direction);
            c->lambda_min = rho;
            c->verdict = rc == VFSLAM_OK && rho < -4.0 * f.form_error ? VFSLAM_CERTIFICATE_REFUSED
                                                                      : VFSLAM_CERTIFICATE_UNDECIDED;
        }
    }
    c->rounding = rounding;
    if (rc == VFSLAM_OK && mu.rot > 0.0) {
        /* a proven bound; certified when its shift is within the cap */
        double eta = eta_for(&f, mu), cap = S->config->certify_eta * f.max_rot_diag;
        c->eta = eta;
        c->eta_relative = f.norm_inf > 0.0 ? eta / f.norm_inf : NAN;
        c->lower_bound = f.sum_lambda - f.sum_lambda_error - (double)n * eta;
        c->relative_gap = F > 0.0 ? (F - c->lower_bound) / F : 0.0;
        c->verdict = eta <= cap ? VFSLAM_CERTIFICATE_CERTIFIED : VFSLAM_CERTIFICATE_UNDECIDED;
    }
    form_free(&f);
    if (rc == VFSLAM_ERR_SCRATCH || rc == VFSLAM_ERR_OUT_OF_MEMORY) return rc;
    return rc == VFSLAM_OK || rc == VFSLAM_ERR_RANK_DEFICIENT || rc == VFSLAM_ERR_NUMERICAL ? VFSLAM_OK : rc;
}
