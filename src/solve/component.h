/* The gauge node's component (component.c): the part of the graph a solve covers. */
#ifndef VFSLAM_SOLVE_COMPONENT_H
#define VFSLAM_SOLVE_COMPONENT_H

#include "core/internal.h"

typedef struct vfs_component {
    /* the keyframes edges connect to the gauge node, renumbered densely in the order added, and
     * the edges and GPS fixes among them; the stage's own graph when that is all of it */
    vfs_graph graph;
    uint32_t unconnected;            /* keyframes left out */
    const uint32_t *node_of;         /* component node -> graph node (NULL: the same) */
    const uint32_t *edge_of;         /* component edge -> graph edge (NULL: the same) */
    const vfslam_pose *last;         /* the handle's poses and their sources, component order */
    const uint8_t *last_source;
    /* one heap block (config.alloc) holding the renumbered copy; NULL when none was needed */
    void *block;
    size_t bytes;
} vfs_component;

/* Breadth-first search from the gauge node over the edges S's graph uses; `seen` (one byte a
 * node) gets 1 for each node reached.  Returns the count reached, or 0 when the scratch is short. */
uint32_t vfs_reach_from_gauge(const vfs_stage *S, uint8_t *seen);

/* Bytes of the renumbered copy of a component of this size (the solve's memory bound adds it). */
size_t vfs_component_bytes(uint32_t nodes, uint32_t edges, uint32_t gps);

/* The component of S's graph that holds node 0, over every edge (§6's rejections never
 * disconnect, so it is also the component over the accepted ones).  `pose`/`source` are the
 * handle's, one per graph node.  Errors: SCRATCH, OUT_OF_MEMORY (the copy). */
int vfs_component_of_gauge(const vfs_stage *S, const vfslam_pose *pose, const uint8_t *source,
                           vfs_component *C);
void vfs_component_free(const vfs_stage *S, vfs_component *C);

/* component index -> graph index */
static inline uint32_t vfs_component_node(const vfs_component *C, uint32_t k)
{
    return C->node_of ? C->node_of[k] : k;
}
static inline uint32_t vfs_component_edge(const vfs_component *C, uint32_t k)
{
    return C->edge_of ? C->edge_of[k] : k;
}

#endif /* VFSLAM_SOLVE_COMPONENT_H */
