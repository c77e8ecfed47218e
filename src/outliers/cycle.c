/* §6 placeholder until the cycle test lands: every edge accepted. */
#include "outliers/outliers.h"

int vfs_outliers_cycle(struct vfslam *slam, uint8_t *active, vfs_check *checks)
{
    uint32_t k;
    for (k = 0; k < slam->edge_count; ++k) {
        active[k] = 1;
        checks[k].verdict = VFSLAM_VERDICT_ACCEPTED;
        checks[k].components = 0;
        checks[k].paths = checks[k].disagreeing = 0;
        checks[k].chi2 = 0.0f;
    }
    return VFSLAM_OK;
}

int vfs_outliers_recheck(struct vfslam *slam, const vfslam_pose *pose, uint8_t *active,
                         vfs_check *checks)
{
    (void)slam; (void)pose; (void)active; (void)checks;
    return 0;
}
