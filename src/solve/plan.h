/* The solve scratch's plan: how many bytes every stage of a solve may need at most, for the
 * arena's layout (vfslam_required_bytes).  It lives with the solve because it knows every stage;
 * the allocator itself (core/scratch.c) knows none. */
#ifndef VFSLAM_SOLVE_PLAN_H
#define VFSLAM_SOLVE_PLAN_H

#include "core/internal.h"

/* Bytes of solve scratch for a graph within `limits`, for any valid config within them (the §6
 * path settings at most limits->max_outlier_paths / max_outlier_path_edges, 0 read as the
 * defaults); SIZE_MAX when that overflows. */
size_t vfs_scratch_bytes(const vfslam_limits *limits);

#endif /* VFSLAM_SOLVE_PLAN_H */
