/* SE(2) algebra in the g2o convention. */
#include <math.h>

#include "core/se2.h"

#define VFS_PI 3.14159265358979323846

double vfs_wrap_angle(double theta)
{
    double w = fmod(theta + VFS_PI, 2.0 * VFS_PI);
    if (w < 0.0) w += 2.0 * VFS_PI;
    return w - VFS_PI;
}

vfslam_pose vfs_se2_compose(vfslam_pose a, vfslam_pose b)
{
    vfs_rt A = vfs_rt_of(a);
    vfslam_pose r;
    vfs_rt_apply(&A, b.x, b.y, &r.x, &r.y);
    r.theta = vfs_wrap_angle(a.theta + b.theta);
    return r;
}

vfslam_pose vfs_se2_inverse(vfslam_pose a)
{
    vfs_rt I = vfs_rt_inverse(vfs_rt_of(a));
    vfslam_pose r;
    r.x = I.x;
    r.y = I.y;
    r.theta = vfs_wrap_angle(-a.theta);
    return r;
}

vfslam_pose vfs_se2_between(vfslam_pose a, vfslam_pose b)
{
    vfs_rt A = vfs_rt_of(a);
    vfslam_pose r;
    vfs_rt_unapply(&A, b.x, b.y, &r.x, &r.y);
    r.theta = vfs_wrap_angle(b.theta - a.theta);
    return r;
}

void vfs_se2_edge_error_cs(vfslam_pose xi, vfslam_pose xj, vfslam_pose z, double ci, double si,
                           double cz, double sz, double e[3])
{
    /* t2v(Z^-1 (Xi^-1 Xj)): xj's position in xi's frame, then in z's */
    vfs_rt Xi, Z;
    double px, py;
    Xi.x = xi.x; Xi.y = xi.y; Xi.c = ci; Xi.s = si;
    Z.x = z.x; Z.y = z.y; Z.c = cz; Z.s = sz;
    vfs_rt_unapply(&Xi, xj.x, xj.y, &px, &py);
    vfs_rt_unapply(&Z, px, py, &e[0], &e[1]);
    e[2] = vfs_wrap_angle(vfs_wrap_angle(xj.theta - xi.theta) - z.theta);
}

void vfs_se2_edge_error(vfslam_pose xi, vfslam_pose xj, vfslam_pose z, double e[3])
{
    vfs_se2_edge_error_cs(xi, xj, z, cos(xi.theta), sin(xi.theta), cos(z.theta), sin(z.theta), e);
}

void vfs_se2_edge_jacobians(vfslam_pose xi, vfslam_pose xj, vfslam_pose z, double e[3],
                            double Ji[9], double Jj[9])
{
    vfs_se2_edge_jacobians_cs(xi, xj, z, cos(xi.theta), sin(xi.theta), cos(z.theta), sin(z.theta),
                              e, Ji, Jj);
}

void vfs_se2_edge_jacobians_cs(vfslam_pose xi, vfslam_pose xj, vfslam_pose z, double ci, double si,
                               double cz, double sz, double e[3], double Ji[9], double Jj[9])
{
    double dx = xj.x - xi.x, dy = xj.y - xi.y;
    /* M = Rz' Ri' maps a global displacement into the error's translation */
    double m00 = cz * ci + sz * -si, m01 = cz * si + sz * ci;
    double m10 = -sz * ci + cz * -si, m11 = -sz * si + cz * ci;
    /* d(Ri')/dtheta (dx, dy) = (-si dx + ci dy, -ci dx - si dy), then rotated by Rz' */
    double gx = -si * dx + ci * dy, gy = -ci * dx - si * dy;
    vfs_se2_edge_error_cs(xi, xj, z, ci, si, cz, sz, e);
    Ji[0] = -m00; Ji[1] = -m01; Ji[2] = cz * gx + sz * gy;
    Ji[3] = -m10; Ji[4] = -m11; Ji[5] = -sz * gx + cz * gy;
    Ji[6] = 0.0;  Ji[7] = 0.0;  Ji[8] = -1.0;
    Jj[0] = m00;  Jj[1] = m01;  Jj[2] = 0.0;
    Jj[3] = m10;  Jj[4] = m11;  Jj[5] = 0.0;
    Jj[6] = 0.0;  Jj[7] = 0.0;  Jj[8] = 1.0;
}

double vfs_quadratic_form3(const double I[6], const double e[3])
{
    return I[0] * e[0] * e[0] + I[3] * e[1] * e[1] + I[5] * e[2] * e[2] +
           2.0 * (I[1] * e[0] * e[1] + I[2] * e[0] * e[2] + I[4] * e[1] * e[2]);
}
