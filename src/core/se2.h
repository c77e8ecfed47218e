/*
 * SE(2) algebra in the g2o convention (docs/ALGORITHM.md §0), in two representations:
 *   vfs_rt       the rotation kept as (cos, sin): composing needs no trigonometry, which is what
 *                §6 does thousands of times per candidate edge (src/outliers/paths.c);
 *   vfslam_pose  (x, y, theta), the public type: headings add and are wrapped, so poses read
 *                back as the same angles they were composed from.
 * The translations of both are one piece of arithmetic (vfs_rt_apply, vfs_rt_unapply); only the
 * rotation differs, a product of (cos, sin) pairs against a sum of wrapped angles, and those
 * cannot be one without changing the bits of one of them.
 */
#ifndef VFSLAM_SE2_H
#define VFSLAM_SE2_H

#include <math.h>

#include "vfslam/vfslam.h"

/* a rigid transform: translation (x, y), rotation [[c, -s], [s, c]] */
typedef struct vfs_rt {
    double x, y, c, s;
} vfs_rt;

static inline vfs_rt vfs_rt_of(vfslam_pose p)
{
    vfs_rt r;
    r.x = p.x;
    r.y = p.y;
    r.c = cos(p.theta);
    r.s = sin(p.theta);
    return r;
}

static inline vfs_rt vfs_rt_identity(void)
{
    vfs_rt r;
    r.x = r.y = r.s = 0.0;
    r.c = 1.0;
    return r;
}

/* R' p: p in the frame of the rotation (c, s) */
static inline void vfs_rt_unrotate(double c, double s, double px, double py, double *x, double *y)
{
    *x = c * px + s * py;
    *y = -s * px + c * py;
}

/* T p = R p + t */
static inline void vfs_rt_apply(const vfs_rt *T, double px, double py, double *x, double *y)
{
    *x = T->x + T->c * px - T->s * py;
    *y = T->y + T->s * px + T->c * py;
}

/* T^-1 p = R' (p - t): p in T's frame */
static inline void vfs_rt_unapply(const vfs_rt *T, double px, double py, double *x, double *y)
{
    vfs_rt_unrotate(T->c, T->s, px - T->x, py - T->y, x, y);
}

/* a b */
static inline vfs_rt vfs_rt_compose(vfs_rt a, vfs_rt b)
{
    vfs_rt r;
    double c = a.c * b.c - a.s * b.s, s = a.s * b.c + a.c * b.s;
    double k = 1.5 - 0.5 * (c * c + s * s); /* one Newton step back to the unit circle */
    vfs_rt_apply(&a, b.x, b.y, &r.x, &r.y);
    r.c = c * k;
    r.s = s * k;
    return r;
}

/* a^-1 = (-R' t, R') */
static inline vfs_rt vfs_rt_inverse(vfs_rt a)
{
    vfs_rt r;
    vfs_rt_unrotate(a.c, a.s, a.x, a.y, &r.x, &r.y);
    r.x = -r.x;
    r.y = -r.y;
    r.c = a.c;
    r.s = -a.s;
    return r;
}

/* t2v(a^-1 b), the angle in [-pi, pi] */
static inline vfslam_pose vfs_rt_between(vfs_rt a, vfs_rt b)
{
    vfslam_pose p;
    vfs_rt_unapply(&a, b.x, b.y, &p.x, &p.y);
    p.theta = atan2(a.c * b.s - a.s * b.c, a.c * b.c + a.s * b.s);
    return p;
}

/* theta wrapped into [-pi, pi) */
double vfs_wrap_angle(double theta);

/* a * b: the translation of vfs_rt_compose, the headings added and wrapped */
vfslam_pose vfs_se2_compose(vfslam_pose a, vfslam_pose b);

/* a^-1: the translation of vfs_rt_inverse, the heading negated and wrapped */
vfslam_pose vfs_se2_inverse(vfslam_pose a);

/* a^-1 * b: the pose of b in a's frame (vfs_rt_unapply), the heading difference wrapped */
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
