/*
 * The escape from a refused critical point (DESIGN.md "Certificate"): the Riemannian staircase of
 * SE-Sync (Rosen et al. 2019, Algorithm 1) taken one step, from complex rank 1 to rank 2.
 *
 * At rank 2 each rotation is a unit vector r_k in C^2 (a point of the sphere S^3) and each
 * translation a vector t_k in C^2; F is the same sum over both components, and the constraint
 * only |r_k| = 1.  The refused point z^ embeds as [z^, 0], a critical point of the rank-2 problem
 * that is a saddle whenever S has a negative eigenvalue with eigenvector v: F([z^, alpha v]) falls
 * like alpha^2 v'Sv.  From there Levenberg-Marquardt on the product of spheres (tangent basis
 * i r, j r, k r of S^3 read as unit quaternions, retraction by normalising) descends, and the
 * result is rounded to rank 1 by its leading singular vector.  The caller refines and re-checks.
 */
#include <math.h>
#include <string.h>

#include "core/se2.h"
#include "core/heap.h"
#include "linalg/linalg.h"
#include "solve/certify.h"

#define VFS_ESCAPE_ITERATIONS 100
#define VFS_ESCAPE_HALVINGS 40
#define VFS_LOCAL 14 /* unknowns of one edge: 7 a node (3 tangent + 4 translation) */

/* the rank-2 estimate: r (4 reals a node: Re, Im of both components) and t (4 reals) */
typedef struct rank2 {
    uint32_t n;
    double *r, *t;
} rank2;

/* One edge's residuals at rank 2, component o (0 or 2: Re, Im at o, o + 1 of each C^2 vector),
 * unweighted: e[0..1] = r_j - r_ij r_i, e[2..3] = t_j - t_i - t_ij r_i. */
static void rank2_residual(const vfs_edge_rec *E, const rank2 *Y, int o, double e[4])
{
    const double *ri = &Y->r[4 * E->from], *rj = &Y->r[4 * E->to];
    const double *ti = &Y->t[4 * E->from], *tj = &Y->t[4 * E->to];
    e[0] = rj[o] - (E->cos_dtheta * ri[o] - E->sin_dtheta * ri[o + 1]);
    e[1] = rj[o + 1] - (E->sin_dtheta * ri[o] + E->cos_dtheta * ri[o + 1]);
    e[2] = tj[o] - ti[o] - (E->dx * ri[o] - E->dy * ri[o + 1]);
    e[3] = tj[o + 1] - ti[o + 1] - (E->dy * ri[o] + E->dx * ri[o + 1]);
}

static double rank2_objective(const vfs_graph *G, const rank2 *Y)
{
    uint32_t k;
    double F = 0.0;
    for (k = 0; k < G->edge_count; ++k) {
        double w, tau, e[4];
        int o;
        if (!vfs_graph_edge_used(G, k)) continue;
        vfs_chordal_weights(&G->edges[k], &w, &tau);
        for (o = 0; o < 4; o += 2) {
            rank2_residual(&G->edges[k], Y, o, e);
            F += w * (e[0] * e[0] + e[1] * e[1]) + tau * (e[2] * e[2] + e[3] * e[3]);
        }
    }
    return F;
}

/* the orthonormal tangent basis of S^3 at r = (a0, b0, a1, b1): i r, j r, k r */
static void tangent_basis(const double *r, double B[3][4])
{
    double a0 = r[0], b0 = r[1], a1 = r[2], b1 = r[3];
    B[0][0] = -b0; B[0][1] = a0; B[0][2] = -b1; B[0][3] = a1;
    B[1][0] = -a1; B[1][1] = b1; B[1][2] = a0; B[1][3] = -b0;
    B[2][0] = -b1; B[2][1] = -a1; B[2][2] = b0; B[2][3] = a0;
}

static void normalise4(double *r)
{
    double s = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
    int c;
    for (c = 0; c < 4; ++c) r[c] /= s;
}

/* column of local unknown l (0-6) of node k: tangent 3k + l, translation 3n + 4(k - 1) + l - 3 */
static int rank2_column(uint32_t k, int l, uint32_t n)
{
    if (l < 3) return 3 * (int)k + l;
    return k == 0 ? -1 : 3 * (int)n + 4 * ((int)k - 1) + (l - 3);
}

/* H = J'J (upper triangle, triplets) and g = J'r of the rank-2 residuals at Y */
static int assemble(const vfs_graph *G, const rank2 *Y, cs_di *T, double *g, double *diag)
{
    uint32_t n = Y->n, k;
    int a, b, q, dim = 7 * (int)n - 4;
    memset(g, 0, sizeof(double) * (size_t)dim);
    memset(diag, 0, sizeof(double) * (size_t)dim);
    T->nz = 0;
    for (k = 0; k < G->edge_count; ++k) {
        const vfs_edge_rec *E = &G->edges[k];
        const double *ri = &Y->r[4 * E->from], *rj = &Y->r[4 * E->to];
        double J[8][VFS_LOCAL], res[8], Bi[3][4], Bj[3][4], w, tau, sw, st;
        int col[VFS_LOCAL], c, l;
        if (!vfs_graph_edge_used(G, k)) continue;
        vfs_chordal_weights(E, &w, &tau);
        sw = sqrt(w);
        st = sqrt(tau);
        tangent_basis(ri, Bi);
        tangent_basis(rj, Bj);
        memset(J, 0, sizeof J);
        for (c = 0; c < 2; ++c) {
            int o = 2 * c, row = 4 * c;
            double cr = E->cos_dtheta, sr = E->sin_dtheta, e[4];
            /* rotation rows r_j^c - rho r_i^c, translation rows t_j^c - t_i^c - q r_i^c */
            rank2_residual(E, Y, o, e);
            res[row] = sw * e[0];
            res[row + 1] = sw * e[1];
            res[row + 2] = st * e[2];
            res[row + 3] = st * e[3];
            for (l = 0; l < 3; ++l) {
                double xr = Bi[l][o], xi = Bi[l][o + 1];
                J[row][l] = -sw * (cr * xr - sr * xi);
                J[row + 1][l] = -sw * (sr * xr + cr * xi);
                J[row + 2][l] = -st * (E->dx * xr - E->dy * xi);
                J[row + 3][l] = -st * (E->dy * xr + E->dx * xi);
                J[row][7 + l] = sw * Bj[l][o];
                J[row + 1][7 + l] = sw * Bj[l][o + 1];
            }
            J[row + 2][3 + o] = -st;
            J[row + 3][3 + o + 1] = -st;
            J[row + 2][7 + 3 + o] = st;
            J[row + 3][7 + 3 + o + 1] = st;
        }
        for (l = 0; l < VFS_LOCAL; ++l) col[l] = rank2_column(l < 7 ? E->from : E->to, l % 7, n);
        for (a = 0; a < VFS_LOCAL; ++a) {
            double ga = 0.0;
            if (col[a] < 0) continue;
            for (q = 0; q < 8; ++q) ga += J[q][a] * res[q];
            g[col[a]] += ga;
            for (b = 0; b < VFS_LOCAL; ++b) {
                double h = 0.0;
                if (col[b] < col[a]) continue;
                for (q = 0; q < 8; ++q) h += J[q][a] * J[q][b];
                if (!cs_di_entry(T, col[a], col[b], h)) return VFSLAM_ERR_OUT_OF_MEMORY;
                if (a == b) diag[col[a]] += h;
            }
        }
    }
    return VFSLAM_OK;
}

/* Y + step: translations added, rotations retracted onto the sphere */
static void retract(const rank2 *Y, const double *dx, rank2 *out)
{
    uint32_t n = Y->n, k;
    int c, l;
    memcpy(out->r, Y->r, sizeof(double) * 4 * n);
    memcpy(out->t, Y->t, sizeof(double) * 4 * n);
    for (k = 0; k < n; ++k) {
        double B[3][4];
        tangent_basis(&Y->r[4 * k], B);
        for (l = 0; l < 3; ++l)
            for (c = 0; c < 4; ++c) out->r[4 * k + c] += dx[3 * k + l] * B[l][c];
        normalise4(&out->r[4 * k]);
        for (c = 0; k > 0 && c < 4; ++c) out->t[4 * k + c] += dx[3 * n + 4 * (k - 1) + c];
    }
}

/* one damped Gauss-Newton step: dx = -(H + lambda diag(H))^-1 g.  The first step, once the
 * analysis exists, gives its prediction to vfs_heap_admit: the triplets T, the analysis, and the
 * larger of H compressed beside its permuted copy and that copy beside the factor. */
static int damped_step(const vfs_stage *S, cs_di *T, const double *g, const double *diag,
                       double lambda, int dim, cs_dis **sym, double *dx)
{
    cs_di *H, *C;
    vfs_chol F;
    int c, rc, base = T->nz, first = *sym == NULL;
    size_t wbytes = sizeof(double) * (size_t)(dim > 0 ? dim : 1);
    double *w = vfs_stage_alloc(S, wbytes);
    if (!w) return VFSLAM_ERR_OUT_OF_MEMORY;
    memset(&F, 0, sizeof F);
    for (c = 0; c < dim; ++c)
        if (!cs_di_entry(T, c, c, lambda * (diag[c] > 0.0 ? diag[c] : 1.0) + 1e-12)) { vfs_stage_free(S, w, wbytes); return VFSLAM_ERR_OUT_OF_MEMORY; }
    H = cs_di_compress(T);
    T->nz = base;
    if (!H || !cs_di_dupl(H)) { cs_di_spfree(H); vfs_stage_free(S, w, wbytes); return VFSLAM_ERR_OUT_OF_MEMORY; }
    if (!*sym) *sym = cs_di_schol(1, H);
    if (first && *sym) {
        int hnz = H->p[dim];
        size_t t = vfs_cs_matrix_bytes(dim, T->nzmax, 1, 1), h = vfs_cs_matrix_bytes(dim, hnz, 1, 0);
        size_t a = vfs_size_add(vfs_cs_matrix_bytes(dim, base + dim, 1, 0), vfs_heap_array((size_t)dim, sizeof(int)));
        size_t b = vfs_size_add(2 * h, vfs_heap_array((size_t)dim, sizeof(int)));
        size_t f = vfs_size_add(h, vfs_heap_block(vfs_chol_request(*sym, dim)));
        size_t amd = vfs_size_add(h, vfs_cs_amd_bytes(dim, hnz));
        size_t peak = a > b ? a : b;
        if (f > peak) peak = f;
        if (amd > peak) peak = amd;
        rc = vfs_heap_admit(S, vfs_size_add(vfs_size_add(t, vfs_cs_schol_bytes(dim, 1)), peak),
                            "certificate: escape");
        if (rc != VFSLAM_OK) { cs_di_spfree(H); vfs_stage_free(S, w, wbytes); return rc; }
    }
    C = *sym ? cs_di_symperm(H, (*sym)->pinv, 1) : NULL;
    cs_di_spfree(H);
    if (!C) { vfs_stage_free(S, w, wbytes); return VFSLAM_ERR_OUT_OF_MEMORY; }
    rc = vfs_chol_alloc(&F, *sym, dim, S->config);
    if (rc == VFSLAM_OK) rc = vfs_chol_factor(&F, C, *sym);
    if (rc == VFSLAM_OK) {
        for (c = 0; c < dim; ++c) w[(*sym)->pinv[c]] = -g[c];
        vfs_chol_solve(&F, w);
        for (c = 0; c < dim; ++c) dx[c] = w[(*sym)->pinv[c]];
    }
    if (F.Lx) vfs_chol_free(&F);
    cs_di_spfree(C);
    vfs_stage_free(S, w, wbytes);
    return rc;
}

/* Levenberg-Marquardt at rank 2 from Y (updated in place) */
static int descend(const vfs_stage *S, rank2 *Y, rank2 *trial)
{
    const vfs_graph *G = S->graph;
    uint32_t n = Y->n;
    int dim = 7 * (int)n - 4, it, rc = VFSLAM_OK;
    double lambda = 1e-4, F = rank2_objective(G, Y);
    size_t vec = sizeof(double) * (size_t)dim;
    double *g = vfs_stage_alloc(S, vec), *diag = vfs_stage_alloc(S, vec);
    double *dx = vfs_stage_alloc(S, vec);
    cs_di *T = cs_di_spalloc(dim, dim, 105 * (int)G->edge_count + dim + 1, 1, 1);
    cs_dis *sym = NULL;
    if (!g || !diag || !dx || !T) rc = VFSLAM_ERR_OUT_OF_MEMORY;
    for (it = 0; rc == VFSLAM_OK && it < VFS_ESCAPE_ITERATIONS; ++it) {
        double Ft;
        rc = assemble(G, Y, T, g, diag);
        if (rc != VFSLAM_OK) break;
        rc = damped_step(S, T, g, diag, lambda, dim, &sym, dx);
        if (rc == VFSLAM_ERR_RANK_DEFICIENT) { rc = VFSLAM_OK; lambda *= 10.0; if (lambda > 1e8) break; continue; }
        if (rc != VFSLAM_OK) break;
        retract(Y, dx, trial);
        Ft = rank2_objective(G, trial);
        if (isfinite(Ft) && Ft < F) {
            double drop = F - Ft;
            memcpy(Y->r, trial->r, sizeof(double) * 4 * n);
            memcpy(Y->t, trial->t, sizeof(double) * 4 * n);
            F = Ft;
            lambda = lambda / 10.0 > 1e-12 ? lambda / 10.0 : 1e-12;
            if (drop <= 1e-13 * F) break;
        } else {
            lambda *= 10.0;
            if (lambda > 1e8) break;
        }
    }
    if (sym) cs_di_sfree(sym);
    if (T) cs_di_spfree(T);
    vfs_stage_free(S, g, vec); vfs_stage_free(S, diag, vec); vfs_stage_free(S, dx, vec);
    return rc;
}

/* the leading right singular vector u of the n x 2 rotation block; each node's rank-1 pose is
 * (t_k u, arg(r_k u)) */
static void round_to_rank1(const rank2 *Y, vfslam_pose *pose)
{
    uint32_t n = Y->n, k;
    double g00 = 0.0, g11 = 0.0, gr = 0.0, gi = 0.0, l1, ur, ui, vr, vi, s;
    for (k = 0; k < n; ++k) {
        const double *r = &Y->r[4 * k];
        g00 += r[0] * r[0] + r[1] * r[1];
        g11 += r[2] * r[2] + r[3] * r[3];
        /* G_01 = sum conj(r^0) r^1 */
        gr += r[0] * r[2] + r[1] * r[3];
        gi += r[0] * r[3] - r[1] * r[2];
    }
    /* the larger eigenvalue of [[g00, G01], [conj G01, g11]] and its eigenvector (G01, l1 - g00) */
    l1 = 0.5 * (g00 + g11) + sqrt(0.25 * (g00 - g11) * (g00 - g11) + gr * gr + gi * gi);
    if (gr * gr + gi * gi > 1e-300) {
        ur = gr; ui = gi; vr = l1 - g00; vi = 0.0;
    } else if (g00 >= g11) {
        ur = 1.0; ui = 0.0; vr = 0.0; vi = 0.0;
    } else {
        ur = 0.0; ui = 0.0; vr = 1.0; vi = 0.0;
    }
    s = sqrt(ur * ur + ui * ui + vr * vr + vi * vi);
    ur /= s; ui /= s; vr /= s; vi /= s;
    for (k = 0; k < n; ++k) {
        const double *r = &Y->r[4 * k], *t = &Y->t[4 * k];
        /* r_k u = r^0 u_0 + r^1 u_1 */
        double zr = r[0] * ur - r[1] * ui + r[2] * vr - r[3] * vi;
        double zi = r[0] * ui + r[1] * ur + r[2] * vi + r[3] * vr;
        pose[k].x = t[0] * ur - t[1] * ui + t[2] * vr - t[3] * vi;
        pose[k].y = t[0] * ui + t[1] * ur + t[2] * vi + t[3] * vr;
        pose[k].theta = atan2(zi, zr);
    }
}

/* move the map rigidly so that node 0 is back at `anchor` (F does not change) */
static void reanchor(vfslam_pose *pose, uint32_t n, vfslam_pose anchor)
{
    double d = anchor.theta - pose[0].theta, c = cos(d), s = sin(d);
    double x0 = pose[0].x, y0 = pose[0].y;
    uint32_t k;
    for (k = 0; k < n; ++k) {
        double x = pose[k].x - x0, y = pose[k].y - y0;
        pose[k].x = anchor.x + c * x - s * y;
        pose[k].y = anchor.y + s * x + c * y;
        pose[k].theta = vfs_wrap_angle(pose[k].theta + d);
    }
}

int vfs_certificate_escape(const vfs_stage *S, vfslam_pose *pose, const double *direction,
                           int *lowered)
{
    const vfs_graph *G = S->graph;
    uint32_t n = G->node_count, k;
    rank2 Y, Y0, trial;
    double F0 = vfs_chordal_objective(G, pose), alpha = 2.0 * sqrt((double)n);
    vfslam_pose anchor = pose[0];
    int h, rc = VFSLAM_OK, c;
    *lowered = 0;
    Y.n = Y0.n = trial.n = n;
    Y.r = vfs_stage_calloc(S, 4 * (size_t)n, sizeof(double));
    Y.t = vfs_stage_calloc(S, 4 * (size_t)n, sizeof(double));
    Y0.r = vfs_stage_calloc(S, 4 * (size_t)n, sizeof(double));
    Y0.t = vfs_stage_calloc(S, 4 * (size_t)n, sizeof(double));
    trial.r = vfs_stage_calloc(S, 4 * (size_t)n, sizeof(double));
    trial.t = vfs_stage_calloc(S, 4 * (size_t)n, sizeof(double));
    if (!Y.r || !Y.t || !Y0.r || !Y0.t || !trial.r || !trial.t) rc = VFSLAM_ERR_OUT_OF_MEMORY;
    for (k = 0; rc == VFSLAM_OK && k < n; ++k) {
        /* [z^, 0] with t_0 = 0: the grounding of the certificate */
        Y0.r[4 * k] = cos(pose[k].theta);
        Y0.r[4 * k + 1] = sin(pose[k].theta);
        Y0.t[4 * k] = pose[k].x - pose[0].x;
        Y0.t[4 * k + 1] = pose[k].y - pose[0].y;
    }
    /* the step along [0, v]: the largest alpha (halving) that lowers F */
    for (h = 0; rc == VFSLAM_OK && h < VFS_ESCAPE_HALVINGS; ++h, alpha *= 0.5) {
        for (k = 0; k < n; ++k) {
            int rcol = vfs_cert_rot(k), tcol = vfs_cert_tra(k, n);
            for (c = 0; c < 2; ++c) {
                Y.r[4 * k + c] = Y0.r[4 * k + c];
                Y.t[4 * k + c] = Y0.t[4 * k + c];
            }
            Y.r[4 * k + 2] = alpha * direction[rcol];
            Y.r[4 * k + 3] = alpha * direction[rcol + 1];
            Y.t[4 * k + 2] = tcol < 0 ? 0.0 : alpha * direction[tcol];
            Y.t[4 * k + 3] = tcol < 0 ? 0.0 : alpha * direction[tcol + 1];
            normalise4(&Y.r[4 * k]);
        }
        if (rank2_objective(G, &Y) < F0 * (1.0 - 1e-12)) break;
    }
    if (rc == VFSLAM_OK && h < VFS_ESCAPE_HALVINGS) {
        vfslam_pose *out = vfs_stage_alloc(S, sizeof(vfslam_pose) * n);
        rc = out ? descend(S, &Y, &trial) : VFSLAM_ERR_OUT_OF_MEMORY;
        if (rc == VFSLAM_OK) {
            round_to_rank1(&Y, out);
            reanchor(out, n, anchor);
            if (vfs_chordal_objective(G, out) < F0) {
                memcpy(pose, out, sizeof(vfslam_pose) * n);
                *lowered = 1;
            }
        }
        vfs_stage_free(S, out, sizeof(vfslam_pose) * n);
    }
    {
        size_t v = sizeof(double) * 4 * (size_t)n;
        vfs_stage_free(S, Y.r, v); vfs_stage_free(S, Y.t, v); vfs_stage_free(S, Y0.r, v);
        vfs_stage_free(S, Y0.t, v); vfs_stage_free(S, trial.r, v); vfs_stage_free(S, trial.t, v);
    }
    if (rc == VFSLAM_ERR_RANK_DEFICIENT) rc = VFSLAM_OK; /* no descent found: nothing lowered */
    return rc;
}
