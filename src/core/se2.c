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
    double c = cos(a.theta), s = sin(a.theta);
    vfslam_pose r;
    r.x = a.x + c * b.x - s * b.y;
    r.y = a.y + s * b.x + c * b.y;
    r.theta = vfs_wrap_angle(a.theta + b.theta);
    return r;
}

vfslam_pose vfs_se2_inverse(vfslam_pose a)
{
    double c = cos(a.theta), s = sin(a.theta);
    vfslam_pose r;
    r.x = -(c * a.x + s * a.y);
    r.y = -(-s * a.x + c * a.y);
    r.theta = vfs_wrap_angle(-a.theta);
    return r;
}

vfslam_pose vfs_se2_between(vfslam_pose a, vfslam_pose b)
{
    double c = cos(a.theta), s = sin(a.theta), dx = b.x - a.x, dy = b.y - a.y;
    vfslam_pose r;
    r.x = c * dx + s * dy;
    r.y = -s * dx + c * dy;
    r.theta = vfs_wrap_angle(b.theta - a.theta);
    return r;
}

void vfs_se2_edge_error_cs(vfslam_pose xi, vfslam_pose xj, vfslam_pose z, double ci, double si,
                           double cz, double sz, double e[3])
{
    /* vfs_se2_between(xi, xj) with its cosine and sine given */
    double dx = xj.x - xi.x, dy = xj.y - xi.y;
    double ex = (ci * dx + si * dy) - z.x, ey = (-si * dx + ci * dy) - z.y;
    e[0] = cz * ex + sz * ey;
    e[1] = -sz * ex + cz * ey;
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
