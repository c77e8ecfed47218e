/* What the ingestion layer (graph.c, arena.c) offers the layers above it (io/): finding a keyframe,
 * and a checkpoint to roll back a multi-call operation. */
#ifndef VFSLAM_INGEST_H
#define VFSLAM_INGEST_H

#include "core/internal.h"

/* graph.c: the index of a keyframe id */
uint32_t vfs_find_node(const struct vfslam *slam, int64_t id); /* VFS_NO_INDEX if absent */

/* A snapshot of the counts, to roll back a multi-call operation (a file load) as a whole. */
typedef struct vfs_checkpoint {
    uint32_t node_count, edge_count, gps_count;
    int gps_mode;
    double gps_origin_lat, gps_origin_lon;
    uint32_t closures_since_solve, cycle_edges_since_solve;
} vfs_checkpoint;
void vfs_checkpoint_take(const struct vfslam *slam, vfs_checkpoint *cp);
void vfs_checkpoint_restore(struct vfslam *slam, const vfs_checkpoint *cp);

#endif /* VFSLAM_INGEST_H */
