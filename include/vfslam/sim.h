/*
 * vfslam-sim: the project's own pose-graph generator.  A robot drives on a city street grid,
 * one keyframe per step, with noisy odometry, loop closures when it revisits a place, optional GPS
 * fixes at a lower rate (WGS84 around a configurable origin) and optional false loop closures.
 * Seeded and deterministic: the same config gives the same graph on every machine (its own
 * xoshiro256** generator and Box-Muller normals, no libc rand()).
 *
 * It is a test and benchmark tool: it allocates its output on the heap (vfslam_sim_free()).
 */
#ifndef VFSLAM_SIM_H
#define VFSLAM_SIM_H

#include "vfslam/vfslam.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct vfslam_sim_config {
    uint64_t seed;              /**< default 1 */
    uint32_t keyframes;         /**< default 1000 */
    uint32_t grid_blocks;       /**< the city is grid_blocks x grid_blocks blocks, default 10 */
    double block_m;             /**< length of a block edge, default 10 m */
    double step_m;              /**< distance between keyframes, default 1 m */
    double sigma_xy_m;          /**< odometry translation noise per step, default 0.05 m */
    double sigma_theta_rad;     /**< odometry heading noise per step, default 0.01 rad */
    double loop_radius_m;       /**< revisit distance that yields a loop closure, default 1.5 m */
    uint32_t loop_min_gap;      /**< keyframes between a node and a closure partner, default 30 */
    double loop_probability;    /**< chance a revisit is detected, default 0.3 */
    double loop_sigma_xy_m;     /**< loop-closure translation noise, default 0.05 m */
    double loop_sigma_theta_rad;/**< loop-closure heading noise, default 0.01 rad */
    uint32_t gps_every;         /**< a GPS fix every N keyframes, 0 = none (default) */
    double gps_sigma_m;         /**< GPS horizontal noise, default 1.5 m */
    double origin_lat_deg;      /**< map origin, default 48.8566 */
    double origin_lon_deg;      /**< default 2.3522 */
    double false_loop_fraction; /**< false closures as a fraction of true ones, default 0 */
    int noise_free;             /**< 1: every measurement exact (noise sigmas still set the information) */
    int64_t first_id;           /**< id of the first keyframe, default 0 */
    int64_t id_stride;          /**< ids are first_id + k * id_stride, default 1 (may be negative) */
} vfslam_sim_config;

typedef struct vfslam_sim_gps {
    int64_t node_id;
    double latitude_deg, longitude_deg, std_m;
    double east_m, north_m;     /**< the same fix in the local frame (truth frame, noisy) */
} vfslam_sim_gps;

typedef struct vfslam_sim_graph {
    uint32_t node_count;
    int64_t *ids;               /**< node ids in keyframe order */
    vfslam_pose *truth;         /**< ground-truth poses, node order */
    uint32_t edge_count;
    vfslam_edge *edges;         /**< odometry first along the drive, closures as they happen */
    uint8_t *edge_is_false;     /**< 1 for an injected false loop closure */
    uint32_t gps_count;
    vfslam_sim_gps *gps;
} vfslam_sim_graph;

void vfslam_sim_config_default(vfslam_sim_config *config);

/** Generate a graph.  Errors: INVALID_ARGUMENT (bad config), OUT_OF_MEMORY. */
int vfslam_sim_generate(const vfslam_sim_config *config, vfslam_sim_graph *graph);

void vfslam_sim_free(vfslam_sim_graph *graph);

/** Limits that fit the graph exactly. */
vfslam_limits vfslam_sim_limits(const vfslam_sim_graph *graph);

/**
 * Feed the graph into a handle in keyframe order (keyframe, then the edges whose newest node it
 * is, then its GPS fixes), the way a robot would.  `with_gps` 0 leaves GPS out.
 */
int vfslam_sim_feed(const vfslam_sim_graph *graph, vfslam_t *slam, int with_gps);

/** Write the graph as g2o (VERTEX_SE2 lines omitted: the method needs no initial guess). */
int vfslam_sim_write_g2o(const vfslam_sim_graph *graph, const char *path);

/** Write the ground truth as "id x y theta" lines. */
int vfslam_sim_write_truth(const vfslam_sim_graph *graph, const char *path);

#ifdef __cplusplus
}
#endif

#endif /* VFSLAM_SIM_H */
