/* The solve scratch's plan (plan.h): the bound every stage of a solve stays within. */
#include "outliers/outliers.h"
#include "solve/plan.h"

#define add_size vfs_size_add
#define mul_size vfs_size_mul

/*
 * Scratch for the largest system a solve builds (DESIGN.md "Solve scratch"): the seed system has
 * 4 real rows and 24 nonzeros per edge; GPS adds at most 3 triangles per fix, 24 nonzeros each;
 * Gauss-Newton adds 3 damping entries per node.  Each nonzero costs a triplet (16 B) and a CSC
 * entry (12 B); rows and columns carry a few vectors each.  The §6 cycle test has its own bound
 * (vfs_outlier_scratch_bytes, for the widest search the limits' path settings allow), which
 * decides only when those are far above the defaults.  On top, a fixed part for the alignment padding of
 * the ~150 sub-allocations of a solve.
 */
#define VFS_SCRATCH_FIXED_BYTES ((size_t)4096)
size_t vfs_scratch_bytes(const vfslam_limits *limits)
{
    size_t nodes = limits->max_nodes, edges = limits->max_edges, gps = limits->max_gps_fixes;
    size_t top, outliers;
    size_t nnz = add_size(add_size(mul_size(24, edges), mul_size(72, gps)), mul_size(3, nodes));
    size_t rows = add_size(add_size(mul_size(4, edges), mul_size(6, gps)), mul_size(3, nodes));
    size_t cols = mul_size(4, nodes);
    size_t bytes = mul_size(nnz, 28);
    bytes = add_size(bytes, mul_size(rows, 6 * sizeof(double)));
    bytes = add_size(bytes, mul_size(cols, 12 * sizeof(double)));
    bytes = add_size(bytes, mul_size(nodes, 96));   /* adjacency, queues, per-node complex values */
    bytes = add_size(bytes, mul_size(edges, 24));
    bytes = add_size(bytes, mul_size(gps, 64));
    /* the solve's poses and the full method's second start (solve.c), under every stage */
    bytes = add_size(bytes, mul_size(nodes, 2 * sizeof(vfslam_pose)));
    /* the §6 stage runs alone after the solve's poses, use flags and verdicts (solve.c), for the
     * widest search the arena is sized for (limits.max_outlier_paths / max_outlier_path_edges) */
    top = add_size(add_size(mul_size(nodes, sizeof(vfslam_pose)), edges),
                   mul_size(edges, sizeof(vfs_check)));
    outliers = add_size(top, vfs_outlier_scratch_bytes(nodes, edges, vfs_limit_outlier_paths(limits),
                                                       vfs_limit_outlier_path_edges(limits)));
    if (outliers > bytes) bytes = outliers;
    return add_size(bytes, VFS_SCRATCH_FIXED_BYTES);
}
