/*
 * The certificate of global optimality (DESIGN.md "Certificate"): SE-Sync's chordal relaxation
 * of the planar pose graph (Rosen et al., IJRR 2019; in complex numbers as CPL-SLAM, Fan et al.),
 * checked by one sparse Cholesky factorisation.
 *
 *   certify.c         the driver, the chordal objective F and the refinement to a critical point
 *   certify_check.c   the certificate matrix S = M - blkdiag(0, Lambda) and the proof S + eta I >= 0
 *   certify_escape.c  the escape from a refused critical point (the staircase at complex rank 2)
 *
 * Unknowns of the real-expanded M and S: node k's rotation r_k = e^{i theta_k} in columns 2k, 2k + 1;
 * its translation t_k (k >= 1; t_0 = 0 grounds the translations) in 2n + 2(k - 1), +1.
 */
#ifndef VFSLAM_CERTIFY_H
#define VFSLAM_CERTIFY_H

#include "core/internal.h"
#include "equations/equations.h"

/* the certificate of a solve that did not run one */
void vfs_certificate_not_run(vfslam_certificate *c);

/* Certify the map `pose` of the edges S uses: refine a copy to a critical point of F, check S,
 * escape when refused.  `chordal` (n poses) receives the final chordal estimate.
 * Errors: CAPACITY (scratch), OUT_OF_MEMORY (heap), NUMERICAL; a refusal is not an error. */
int vfs_certify(const vfs_stage *S, const vfslam_pose *pose, vfslam_pose *chordal,
                vfslam_certificate *c);

/* SE-Sync's weights of an edge read as a 2-D g2o edge: kappa = Omega_thth, tau = 2 / tr(Sigma_tt).
 * In complex form the rotation term |R_j - R_i R_ij|_F^2 of SE-Sync is 2 |r_j - r_i r_ij|^2, so the
 * rotation weight of a complex residual is 2 kappa. */
static inline void vfs_chordal_weights(const vfs_edge_rec *E, double *kappa2, double *tau)
{
    double Sigma[6];
    vfs_edge_cov(E, Sigma); /* derived again: the record does not keep it */
    *kappa2 = 2.0 * E->info[5];
    *tau = 2.0 / (Sigma[0] + Sigma[3]);
}

/* F at `pose` over the edges S uses (SE-Sync's value) */
double vfs_chordal_objective(const vfs_graph *G, const vfslam_pose *pose);

/* Gauss-Newton (Levenberg-safeguarded) on F over (x, y, theta), node 0 fixed, from `pose` (updated
 * in place) until the model promises no decrease above rounding.  Errors as the polish. */
int vfs_chordal_refine(const vfs_stage *S, vfslam_pose *pose, int *iterations, double *gradient_norm);

/* Dimension of the real-expanded certificate (4n - 2) and the column of node k's unknowns. */
static inline int vfs_cert_dim(uint32_t n) { return 4 * (int)n - 2; }
static inline int vfs_cert_rot(uint32_t k) { return 2 * (int)k; }
static inline int vfs_cert_tra(uint32_t k, uint32_t n) { return k == 0 ? -1 : 2 * (int)n + 2 * ((int)k - 1); }

/* Form S at `pose` and decide: CERTIFIED (a proof: S + eta I_rot >= 0 with the rounding of S's
 * formation and of the factorisation bounded and taken off first), or REFUSED with lambda_min and,
 * when `direction` is not NULL, the eigenvector estimate (vfs_cert_dim(n) values, unit norm).
 * Fills verdict, objective, lower_bound, relative_gap, lambda_min, eta, eta_relative, rounding;
 * `c` must come fresh from vfs_certificate_not_run() (what the check does not reach stays so). 
 * Errors: OUT_OF_MEMORY, NUMERICAL. */
int vfs_certificate_check(const vfs_stage *S, const vfslam_pose *pose, vfslam_certificate *c,
                          double *direction);

/* One escape from a refused critical point along `direction` (the negative eigenvector): the
 * staircase's step to complex rank 2, Riemannian Levenberg-Marquardt there, and rounding back to
 * rank 1 into `pose`.  Returns VFSLAM_OK with *lowered = 1 when F went down.  Errors: OUT_OF_MEMORY,
 * NUMERICAL. */
int vfs_certificate_escape(const vfs_stage *S, vfslam_pose *pose, const double *direction,
                           int *lowered);

/* The heap the check holds beside S''s 4x4-block factor (its values, Lambda, and the largest of
 * its temporary arrays), for `blocks` unknown nodes and `nnz_blocks` block entries. */
size_t vfs_certificate_check_extra(uint32_t n, int nnz_blocks, int blocks);

/* vfslam_solve_bytes: the refinement's and the check's factorisations predicted from their
 * analyses alone (into *bytes, the larger); the escape, which runs only on a refusal, is not
 * included.  The chordal copy the solve holds beside them is the caller's to add. */
int vfs_certify_bytes(const vfs_stage *S, size_t *bytes);

#endif /* VFSLAM_CERTIFY_H */
