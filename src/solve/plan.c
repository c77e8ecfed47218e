/* The solve scratch's plan (plan.h): the bound every stage of a solve stays within. */
#include "outliers/outliers.h"
#include "solve/plan.h"

#define add_size vfs_size_add
#define mul_size vfs_size_mul

/*
 * The solve scratch (DESIGN.md "Solve scratch"): the larger of what the systems and what §6 hold at
 * their peaks, each above the solve's own arrays (solve.c: the poses, the use and carried-verdict
 * flags and the verdicts, and their copy for the innovation rounds' best state: 48 B a node and 35 B an
 * edge).  Every count is the largest the limits allow; the systems' real triplets are compressed in place (linalg/real_expand.c: 16 B a nonzero), and each
 * stage's system is dead before the next one's is built.
 *
 * - the seed (also the full method's second start, above its 24 B a node of poses): its solution
 *   (4 doubles a node), the system of 20 nonzeros an edge and 24 a GPS triangle (at most 3 a fix,
 *   vfs_gps_max_triangles), 4 rows an edge and 2 a triangle (each row: its right-hand side and
 *   the QR's work vector, whose length m2 is at most rows + columns), 4 columns a node (two
 *   index arrays and the work vector's share): 384 B an edge, 1248 a fix, 96 a node;
 * - the QR polish (the Cholesky polish and the decoupled stages need less): 18 nonzeros an edge,
 *   2 a fix, 3 a node (the damping rows), 3 rows an edge, 2 a fix, 3 a node; two QR work vectors
 *   (the plain and the damped pattern); its step, column norms, damping and trial poses; under
 *   it, the full method's second start's poses or the certificate's 4x4 normal-equation
 *   analysis (RESTART): 364 B an edge, 80 a fix, 344 a node;
 *
 * plus the alignment of their ~30 sub-allocations, plus beneath them what the robust polish's
 * proposal holds while it runs a linear stage and a polish (solve.c doubt_proposal: 4 B an edge,
 * 25 a node).  The robust polish itself (robust.c: 24 B an edge and about 128 a node with its
 * normal equations' arrays) and the innovation test (beneath the Cholesky polish's arrays, 5 B an
 * edge and 24 a node more) stay below the QR polish's bound.  §6 (vfs_outlier_scratch_bytes, for the widest
 * search the arena is sized for: limits.max_outlier_paths / max_outlier_path_edges) counts its own
 * arrays' alignment.
 */
#define VFS_SCRATCH_ALIGN_BYTES ((size_t)1024)
size_t vfs_scratch_bytes(const vfslam_limits *limits)
{
    size_t n = limits->max_nodes, m = limits->max_edges, g = limits->max_gps_fixes;
    size_t top, seed, polish, systems, outliers;
    /* solve.c: the poses, use and carried-verdict flags and verdicts under every stage, and the
     * copy of poses, flags and verdicts of the innovation rounds' best state */
    top = add_size(add_size(mul_size(n, 2 * sizeof(vfslam_pose)), mul_size(m, 3)),
                   mul_size(m, 2 * sizeof(vfs_check)));
    top = add_size(top, 7 * 16);
    seed = add_size(add_size(mul_size(m, VFS_SEED_BYTES_PER_EDGE), mul_size(g, VFS_SEED_BYTES_PER_FIX)),
                    mul_size(n, VFS_SEED_BYTES_PER_NODE + sizeof(vfslam_pose)));
    polish = add_size(add_size(mul_size(m, VFS_POLISH_BYTES_PER_EDGE), mul_size(g, VFS_POLISH_BYTES_PER_FIX)),
                      mul_size(n, VFS_POLISH_BYTES_PER_NODE));
    /* beneath a linear stage and a polish: the robust polish's proposal (solve.c doubt_proposal:
     * candidate, inlier and doubt flags, its use flags, reach marks and poses) */
    systems = add_size(add_size(top, seed > polish ? seed : polish), VFS_SCRATCH_ALIGN_BYTES);
    systems = add_size(systems, add_size(mul_size(m, VFS_ROBUST_BYTES_PER_EDGE),
                                         add_size(mul_size(n, VFS_ROBUST_BYTES_PER_NODE), 6 * 16)));
    outliers = add_size(top, vfs_outlier_scratch_bytes(n, m, vfs_limit_outlier_paths(limits),
                                                       vfs_limit_outlier_path_edges(limits)));
    return systems > outliers ? systems : outliers;
}
