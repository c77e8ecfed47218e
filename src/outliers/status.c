/* vfslam_get_edge_status: the committed verdict, expanded for callers and logs. */
#include <math.h>
#include "core/format.h"
#include "outliers/cycle_internal.h"

int vfslam_get_edge_status(const vfslam_t *slam, uint32_t index, vfslam_edge_status *status)
{
    const vfs_check *c;
    if (!slam || slam->magic != VFS_MAGIC) return VFSLAM_ERR_INVALID_ARGUMENT;
    if (!status) return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "status is NULL");
    if (index >= slam->edge_count)
        return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "edge index %u: the handle has %u",
                             index, slam->edge_count);
    c = &slam->checks[index];
    status->verdict = (vfslam_verdict)c->verdict;
    status->chi2 = c->verdict == VFSLAM_VERDICT_UNCHECKED ? NAN : (double)c->chi2;
    status->paths = c->paths;
    status->paths_disagreeing = c->disagreeing;
    switch (c->verdict) {
    case VFSLAM_VERDICT_UNCHECKED:
        vfs_format(status->reason, sizeof status->reason, "not solved yet");
        break;
    case VFSLAM_VERDICT_ACCEPTED:
        if (c->components & VFS_CHECK_BACKBONE)
            vfs_format(status->reason, sizeof status->reason,
                     "accepted: chi2 %.3g (odometry backbone, trusted)", (double)c->chi2);
        else if (c->components & VFS_CHECK_KEPT)
            vfs_format(status->reason, sizeof status->reason,
                     "accepted: chi2 %.3g, kept to keep the graph connected (%u of %u paths disagree)",
                     (double)c->chi2, c->disagreeing, c->paths);
        else if (c->paths == 0)
            vfs_format(status->reason, sizeof status->reason,
                     "accepted: chi2 %.3g (no alternative path to compare)", (double)c->chi2);
        else
            vfs_format(status->reason, sizeof status->reason,
                     "accepted: chi2 %.3g, innovation %.3g, %u of %u alternative paths disagree%s",
                     (double)c->chi2, (double)c->innovation, c->disagreeing, c->paths,
                     c->components & VFS_CHECK_UNVERIFIED ? " (inconclusive)" : "");
        break;
    case VFSLAM_VERDICT_REJECTED_CYCLE:
        if (c->components & VFS_CHECK_BLAMED)
            vfs_format(status->reason, sizeof status->reason,
                     "cycle: shared by other edges' disagreeing paths (own: %u of %u disagree)",
                     c->disagreeing, c->paths);
        else
            vfs_format(status->reason, sizeof status->reason,
                     "cycle: %u of %u alternative paths disagree (%s%s%s)", c->disagreeing, c->paths,
                     c->components & VFS_CHECK_X ? "x " : "", c->components & VFS_CHECK_Y ? "y " : "",
                     c->components & VFS_CHECK_THETA ? "theta" : "");
        break;
    case VFSLAM_VERDICT_REJECTED_CHI2:
        if (c->robust)
            vfs_format(status->reason, sizeof status->reason,
                       "robust polish: chi2 %.3g exceeds %.3g at the TLS optimum (innovation %.3g)",
                       (double)c->chi2, slam->config.outlier_chi2_reject, (double)c->innovation);
        else
            vfs_format(status->reason, sizeof status->reason,
                       "innovation chi2 %.3g against the solution exceeds %.3g (own %.3g)",
                       (double)c->innovation, slam->config.outlier_chi2_reject, (double)c->chi2);
        break;
    default:
        vfs_format(status->reason, sizeof status->reason,
                   "re-admitted%s: innovation %.3g, chi2 %.3g (cycle test had %u of %u disagreeing)",
                   c->robust ? " by the robust polish" : "", (double)c->innovation, (double)c->chi2,
                   c->disagreeing, c->paths);
        break;
    }
    return VFSLAM_OK;
}
