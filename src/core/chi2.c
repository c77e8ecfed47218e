/* The g2o objective sum e' Omega e over all edges (ALGORITHM.md §8). */
#include <math.h>

#include "core/internal.h"
#include "core/se2.h"

double vfs_chi2_of(const struct vfslam *slam, const vfslam_pose *poses)
{
    double sum = 0.0;
    uint32_t k;
    for (k = 0; k < slam->edge_count; ++k) {
        const vfs_edge_rec *E = &slam->edges[k];
        vfslam_pose z;
        if (!vfs_edge_used(slam, k)) continue;
        double e[3];
        z.x = E->dx; z.y = E->dy; z.theta = E->dtheta;
        vfs_se2_edge_error(poses[E->from], poses[E->to], z, e);
        sum += vfs_quadratic_form3(E->info, e);
    }
    return sum;
}

int vfslam_chi2(const vfslam_t *slam, double *chi2)
{
    uint32_t k;
    if (!slam || slam->magic != VFS_MAGIC || !chi2) return VFSLAM_ERR_INVALID_ARGUMENT;
    for (k = 0; k < slam->node_count; ++k)
        if (slam->pose_source[k] == VFSLAM_POSE_NONE)
            return VFSLAM_ERR_NO_SOLUTION;
    *chi2 = vfs_chi2_of(slam, slam->pose);
    return VFSLAM_OK;
}
