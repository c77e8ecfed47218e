/* The solve scratch's plan: how many bytes every stage of a solve may need at most, for the
 * arena's layout (vfslam_required_bytes).  It lives with the solve because it knows every stage;
 * the allocator itself (core/scratch.c) knows none. */
#ifndef VFSLAM_SOLVE_PLAN_H
#define VFSLAM_SOLVE_PLAN_H

#include "core/internal.h"

/* the seed system's real nonzeros (solve/seed.c): at most 20 an edge, 24 a GPS triangle */
#define VFS_SEED_NNZ_PER_EDGE 20
#define VFS_SEED_NNZ_PER_TRIANGLE 24

/* The plan's coefficients (plan.c, DESIGN.md "Solve scratch"), bytes per edge, GPS fix and node.
 * The seed: 16 B a nonzero (20 an edge, 24 a triangle, 3 triangles a fix), 16 B a row (4 an edge,
 * 2 a triangle: its right-hand side and QR work), 24 B a column (4 a node: the column pointers,
 * the compression's cursor, the QR work) and the solution, 32 B a node.  The QR polish: 16 B a
 * nonzero (18 an edge, 2 a fix, 3 a node), 24 B a row (3 an edge, 2 a fix, 3 a node: the right-hand
 * side and the two QR works), 8 B a column for the index arrays and 16 for the works (3 a node),
 * step, column norms, damping (72 B a node), trial poses (24), and beneath it the certificate's
 * 4x4 analysis (72 B a node, 4 an edge) and the second start's poses (24 a node). */
#define VFS_SEED_BYTES_PER_EDGE (16u * VFS_SEED_NNZ_PER_EDGE + 16u * 4u)            /* 384 */
#define VFS_SEED_BYTES_PER_FIX (3u * (16u * VFS_SEED_NNZ_PER_TRIANGLE + 16u * 2u))  /* 1248 */
#define VFS_SEED_BYTES_PER_NODE (4u * 24u)                                           /* 96 */
#define VFS_POLISH_BYTES_PER_EDGE (16u * 18u + 24u * 3u + 4u)                       /* 364 */
#define VFS_POLISH_BYTES_PER_FIX (16u * 2u + 24u * 2u)                              /* 80 */
#define VFS_POLISH_BYTES_PER_NODE (16u * 3u + 24u * 3u + 24u * 3u + 72u + 24u + 72u + 24u) /* 384 */

/* The robust polish's proposal beneath a linear stage and a polish (plan.c) */
#define VFS_ROBUST_BYTES_PER_EDGE 4u
#define VFS_ROBUST_BYTES_PER_NODE (1u + 24u)

/* Bytes of solve scratch for a graph within `limits`, for any valid config within them (the §6
 * path settings at most limits->max_outlier_paths / max_outlier_path_edges, 0 read as the
 * defaults); SIZE_MAX when that overflows. */
size_t vfs_scratch_bytes(const vfslam_limits *limits);

#endif /* VFSLAM_SOLVE_PLAN_H */
