/* Bit-exact comparisons of the public structs (bitwise.h). */
#include "bitwise.h"

#include <string.h>

int vt_same_bits(double a, double b)
{
    return memcmp(&a, &b, sizeof a) == 0;
}

int vt_same_pose(const vfslam_pose *a, const vfslam_pose *b)
{
    return vt_same_bits(a->x, b->x) && vt_same_bits(a->y, b->y) && vt_same_bits(a->theta, b->theta);
}

int vt_same_edge(const vfslam_edge *a, const vfslam_edge *b)
{
    int k;
    if (a->from_id != b->from_id || a->to_id != b->to_id || a->sensor != b->sensor) return 0;
    if (!vt_same_bits(a->dx, b->dx) || !vt_same_bits(a->dy, b->dy) || !vt_same_bits(a->dtheta, b->dtheta))
        return 0;
    for (k = 0; k < 6; ++k)
        if (!vt_same_bits(a->information[k], b->information[k])) return 0;
    return 1;
}

int vt_same_fix(const vfslam_gps_fix *a, const vfslam_gps_fix *b)
{
    return a->node_id == b->node_id && a->is_local == b->is_local &&
           vt_same_bits(a->latitude_deg, b->latitude_deg) &&
           vt_same_bits(a->longitude_deg, b->longitude_deg) && vt_same_bits(a->east_m, b->east_m) &&
           vt_same_bits(a->north_m, b->north_m) && vt_same_bits(a->std_m, b->std_m);
}

int vt_same_config(const vfslam_config *a, const vfslam_config *b)
{
    return a->method == b->method && a->weighting == b->weighting &&
           a->linear_solver == b->linear_solver && vt_same_bits(a->eps_thres, b->eps_thres) &&
           a->gn_max_iterations == b->gn_max_iterations &&
           vt_same_bits(a->gn_relative_tolerance, b->gn_relative_tolerance) &&
           a->outliers == b->outliers && vt_same_bits(a->outlier_sigma2_low, b->outlier_sigma2_low) &&
           vt_same_bits(a->outlier_sigma2_high, b->outlier_sigma2_high) &&
           vt_same_bits(a->outlier_iqr_k, b->outlier_iqr_k) &&
           vt_same_bits(a->outlier_chi2_reject, b->outlier_chi2_reject) &&
           a->outlier_max_paths == b->outlier_max_paths &&
           a->outlier_max_path_edges == b->outlier_max_path_edges &&
           vt_same_bits(a->gps_eps_m, b->gps_eps_m) && vt_same_bits(a->gps_ratio_max, b->gps_ratio_max) &&
           a->gps_cross_draws == b->gps_cross_draws &&
           a->gps_cross_triangles == b->gps_cross_triangles && a->gps_seed == b->gps_seed &&
           a->policy == b->policy && a->policy_every_n == b->policy_every_n &&
           vt_same_bits(a->policy_budget_ms, b->policy_budget_ms);
}

int vt_same_status(const vfslam_edge_status *a, const vfslam_edge_status *b)
{
    return a->verdict == b->verdict && vt_same_bits(a->chi2, b->chi2) && a->paths == b->paths &&
           a->paths_disagreeing == b->paths_disagreeing && strcmp(a->reason, b->reason) == 0;
}
