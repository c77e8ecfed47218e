/* Post-steps after the linear solve: the map scale (§4) and frame orientations (§7). */
#ifndef VFSLAM_POST_H
#define VFSLAM_POST_H

#include <complex.h>

#include "core/internal.h"

/* Real roots of c3 x^3 + c2 x^2 + c1 x + c0 = 0 (closed form; lower degree when c3 = 0), counted
 * with multiplicity: a cubic gives 3 (all real; a double root written twice, a triple root three
 * times) or 1 (one real root and a complex pair), a quadratic 2 or 0, a linear 1, a nonzero
 * constant 0.  A repeated root is recognised through the rounding of the coefficients (the
 * discriminant within 64 ulps of its terms counts as 0).  Ascending; -1 if the polynomial is
 * identically 0. */
int vfs_real_cubic_roots(double c3, double c2, double c1, double c0, double roots[3]);

/* A quartic J(rho) = q[4] rho^4 + q[3] rho^3 + q[2] rho^2 + q[1] rho + q[0] being accumulated. */
typedef struct vfs_quartic {
    double q[5];
} vfs_quartic;

/* Add (|alpha rho + beta|^2 - c)^2 to J. */
void vfs_quartic_add_term(vfs_quartic *J, double complex alpha, double complex beta, double c);

double vfs_quartic_value(const vfs_quartic *J, double rho);

/* §4: the real stationary point with J'' > 0 and the least J; on a tie (J even: no constants in
 * the system) the positive root, so the gauge node keeps heading 0.  NUMERICAL if none. */
int vfs_quartic_argmin(const vfs_quartic *J, double *rho);

/* §7: node headings from 2-D registration of neighbours and virtual nodes.  p, px, py: global
 * complex positions of every node and its virtual nodes; acc: workspace of node_count; theta:
 * out, one per node. */
void vfs_frame_headings(const vfs_graph *G, const double complex *p, const double complex *px,
                        const double complex *py, double complex *acc, double *theta);

/* georef.c: at least two fixes more than gps_eps_m apart (so a heading can be fitted) */
int vfs_gps_usable(const vfs_graph *G, double gps_eps_m);

/* Fit local positions of the fixed nodes to their GPS east/north, with scale or rigid.
 * Errors: GPS_DEGENERATE (fewer than two distinct fix positions), NUMERICAL. */
int vfs_fit_georef(const vfs_graph *G, double gps_eps_m, const vfslam_pose *pose, int with_scale,
                   vfs_georef *T);

vfslam_pose vfs_georef_apply(const vfs_georef *T, vfslam_pose p);

#endif /* VFSLAM_POST_H */
