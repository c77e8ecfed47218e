/* The g2o objective sum e' Omega e over all edges (docs/ALGORITHM.md §8). */
#include <math.h>

#include "core/internal.h"
#include "core/se2.h"

static vfslam_pose measurement(const vfs_edge_rec *E)
{
    vfslam_pose z;
    z.x = E->dx;
    z.y = E->dy;
    z.theta = E->dtheta;
    return z;
}

void vfs_edge_error(const vfs_edge_rec *E, const vfslam_pose *pose, double e[3])
{
    const vfslam_pose *xi = &pose[E->from];
    vfs_se2_edge_error_cs(*xi, pose[E->to], measurement(E), cos(xi->theta), sin(xi->theta),
                          E->cos_dtheta, E->sin_dtheta, e);
}

void vfs_edge_jacobians(const vfs_edge_rec *E, const vfslam_pose *pose, double e[3], double Ji[9],
                        double Jj[9])
{
    const vfslam_pose *xi = &pose[E->from];
    vfs_se2_edge_jacobians_cs(*xi, pose[E->to], measurement(E), cos(xi->theta), sin(xi->theta),
                              E->cos_dtheta, E->sin_dtheta, e, Ji, Jj);
}

double vfs_edge_chi2(const vfs_edge_rec *E, const vfslam_pose *pose)
{
    double e[3];
    vfs_edge_error(E, pose, e);
    return vfs_quadratic_form3(E->info, e);
}

double vfs_chi2_of(const vfs_graph *G, const vfslam_pose *poses)
{
    double sum = 0.0;
    uint32_t k;
    for (k = 0; k < G->edge_count; ++k)
        if (vfs_graph_edge_used(G, k)) sum += vfs_edge_chi2(&G->edges[k], poses);
    return sum;
}

double vfs_gps_chi2(const vfs_graph *G, const vfslam_pose *pose)
{
    double f = 0.0;
    uint32_t k;
    for (k = 0; k < G->gps_count; ++k) {
        const vfs_gps_rec *F = &G->gps[k];
        double dx = pose[F->node].x - F->east_m, dy = pose[F->node].y - F->north_m;
        f += (dx * dx + dy * dy) / (F->std_m * F->std_m);
    }
    return f;
}

double vfs_polish_objective(const vfs_graph *G, const vfslam_pose *pose, int gauge)
{
    return vfs_chi2_of(G, pose) + (gauge ? 0.0 : vfs_gps_chi2(G, pose));
}

uint32_t vfs_graph_used_count(const vfs_graph *G)
{
    uint32_t k, used = 0;
    for (k = 0; k < G->edge_count; ++k) used += vfs_graph_edge_used(G, k) ? 1u : 0u;
    return used;
}

int vfslam_chi2(const vfslam_t *slam, double *chi2)
{
    uint32_t k;
    double sum = 0.0;
    if (!slam || slam->magic != VFS_MAGIC) return VFSLAM_ERR_INVALID_ARGUMENT;
    if (!chi2) return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "chi2 is NULL");
    if (slam->node_count == 0) return VFSLAM_ERR_NO_SOLUTION;
    /* a keyframe without a pose has edges only to others without one (an edge from a keyframe
     * with a pose gives it one): its part of the graph has no objective yet */
    for (k = 0; k < slam->edge_count; ++k) {
        const vfs_edge_rec *E = &slam->edges[k];
        if (slam->pose_source[E->from] != VFSLAM_POSE_NONE) sum += vfs_edge_chi2(E, slam->pose);
    }
    *chi2 = sum;
    return VFSLAM_OK;
}
