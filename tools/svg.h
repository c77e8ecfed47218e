/*
 * A picture of a pose graph (vfslam-solve --svg): two panels side by side, the poses before the
 * solve (what odometry propagation gave, which vfslam_get_pose returns before any solve) and after
 * it.  Drawn over the public API only:
 *
 *   odometry edges          grey            (every edge that is not a loop closure)
 *   loop closures           blue            (sensor LOOP_CLOSURE; the g2o loader sets it when
 *                                             |i - j| != 1)
 *   rejected edges          red, dashed     (vfslam_get_edge_status: REJECTED_CYCLE/REJECTED_CHI2)
 *   GPS fixes               green crosses   (vfslam_get_gps, brought into the map frame through
 *                                             the inverse of vfslam_get_georef; left out when the
 *                                             solve has no georeference)
 *   nodes                   black dots, the gauge node a larger ring
 *
 * Each panel is scaled to its own poses (equal x and y scale, north up).  Tool-side code: it uses
 * stdio and the heap.
 */
#ifndef VFSLAM_TOOLS_SVG_H
#define VFSLAM_TOOLS_SVG_H

#include "vfslam/vfslam.h"

/* Every node's pose at one moment, in node order; has[k] = 0 when node k had none. */
typedef struct vfslam_svg_poses {
    uint32_t count;
    vfslam_pose *pose;
    unsigned char *has;
} vfslam_svg_poses;

/* Copy the current poses (call it before vfslam_solve for the "before" panel).  Returns 0, or
 * VFSLAM_ERR_OUT_OF_MEMORY / VFSLAM_ERR_INVALID_ARGUMENT; free with vfslam_svg_poses_free. */
int vfslam_svg_capture(const vfslam_t *slam, vfslam_svg_poses *out);
void vfslam_svg_poses_free(vfslam_svg_poses *poses);

/* Write the two-panel SVG: `before` (may be NULL: the after panel alone) and the handle's current
 * poses, with edge verdicts from its last solve.  `title` (may be NULL) heads the picture and
 * `after_label` (may be NULL) the second panel.  A file that cannot be written completely is
 * removed.  Returns 0, VFSLAM_ERR_INVALID_ARGUMENT or VFSLAM_ERR_IO. */
int vfslam_svg_write(const char *path, const vfslam_t *slam, const vfslam_svg_poses *before,
                     const char *title, const char *after_label);

#endif
