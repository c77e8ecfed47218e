/* SE(2) algebra in the g2o convention (ALGORITHM.md §0): poses (x, y, theta). */
#ifndef VFSLAM_SE2_H
#define VFSLAM_SE2_H

#include "vfslam/vfslam.h"

/* theta wrapped into [-pi, pi) */
double vfs_wrap_angle(double theta);

/* a * b */
vfslam_pose vfs_se2_compose(vfslam_pose a, vfslam_pose b);

/* a^-1 */
vfslam_pose vfs_se2_inverse(vfslam_pose a);

/* a^-1 * b: the pose of b in a's frame */
vfslam_pose vfs_se2_between(vfslam_pose a, vfslam_pose b);

/* e = t2v(Z^-1 (Xi^-1 Xj)), angle wrapped: the g2o EDGE_SE2 error */
void vfs_se2_edge_error(vfslam_pose xi, vfslam_pose xj, vfslam_pose z, double e[3]);

/*
 * The same error and its Jacobians with respect to additive increments of (x, y, theta) of each
 * pose: Ji = de/dxi, Jj = de/dxj, row-major 3x3.
 */
void vfs_se2_edge_jacobians(vfslam_pose xi, vfslam_pose xj, vfslam_pose z, double e[3],
                            double Ji[9], double Jj[9]);

/* The same two with cos/sin of xi.theta (ci, si) and of z.theta (cz, sz) given: the solver's
 * loops take the measurement's from the edge record instead of computing them again. */
void vfs_se2_edge_error_cs(vfslam_pose xi, vfslam_pose xj, vfslam_pose z, double ci, double si,
                           double cz, double sz, double e[3]);
void vfs_se2_edge_jacobians_cs(vfslam_pose xi, vfslam_pose xj, vfslam_pose z, double ci, double si,
                               double cz, double sz, double e[3], double Ji[9], double Jj[9]);

/* e' Omega e with Omega given as the g2o upper triangle I11 I12 I13 I22 I23 I33 */
double vfs_quadratic_form3(const double info[6], const double e[3]);

#endif /* VFSLAM_SE2_H */
