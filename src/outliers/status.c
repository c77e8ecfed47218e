/* vfslam_get_edge_status: the committed verdict, expanded for callers and logs. */
#include <math.h>
#include <stdio.h>

#include "outliers/outliers.h"

int vfslam_get_edge_status(const vfslam_t *slam, uint32_t index, vfslam_edge_status *status)
{
    const vfs_check *c;
    if (!slam || slam->magic != VFS_MAGIC || !status || index >= slam->edge_count)
        return VFSLAM_ERR_INVALID_ARGUMENT;
    c = &slam->checks[index];
    status->verdict = (vfslam_verdict)c->verdict;
    status->chi2 = c->verdict == VFSLAM_VERDICT_UNCHECKED ? NAN : (double)c->chi2;
    status->paths = c->paths;
    status->paths_disagreeing = c->disagreeing;
    switch (c->verdict) {
    case VFSLAM_VERDICT_UNCHECKED:
        snprintf(status->reason, sizeof status->reason, "not solved yet");
        break;
    case VFSLAM_VERDICT_ACCEPTED:
        snprintf(status->reason, sizeof status->reason, "accepted: chi2 %.3g", (double)c->chi2);
        break;
    case VFSLAM_VERDICT_REJECTED_CYCLE:
        snprintf(status->reason, sizeof status->reason,
                 "cycle: %u of %u alternative paths disagree (%s%s%s)", c->disagreeing, c->paths,
                 c->components & 1 ? "x " : "", c->components & 2 ? "y " : "",
                 c->components & 4 ? "theta" : "");
        break;
    case VFSLAM_VERDICT_REJECTED_CHI2:
        snprintf(status->reason, sizeof status->reason, "chi2 %.3g against the solution exceeds %.3g",
                 (double)c->chi2, slam->config.outlier_chi2_reject);
        break;
    default:
        snprintf(status->reason, sizeof status->reason,
                 "re-admitted: chi2 %.3g against the solution (cycle test had %u of %u disagreeing)",
                 (double)c->chi2, c->disagreeing, c->paths);
        break;
    }
    return VFSLAM_OK;
}
