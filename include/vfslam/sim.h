/**
 * @file sim.h
 * vfslam-sim: the project's own pose-graph generator.  A robot drives on a city street grid,
 * one keyframe per step, with noisy odometry, loop closures when it revisits a place, optional GPS
 * fixes at a lower rate (WGS84 around a configurable origin) and optional false loop closures.
 * Seeded and deterministic: the same config gives the same graph on every machine (its own
 * xoshiro256** generator and Box-Muller normals, no libc rand()).
 *
 * The drive: keyframe 0 sits at the south-west corner (0, 0) of the city heading east; the truth
 * frame is east/north metres.  Streets run every block_m; step_m is rounded so that a whole number
 * of steps fits in a block, which puts a keyframe on every intersection.  There the robot picks
 * straight, left or right uniformly among the streets that stay inside the city (never a U-turn:
 * a grid always offers another way), and the turn is folded into the edge that reaches the
 * intersection, which then reads (step, 0, +-pi/2).
 *
 * Measurements: odometry k -> k+1 is the true relative pose plus N(0, sigma) noise on dx, dy and
 * dtheta (dtheta wrapped to (-pi, pi]).  A keyframe gets at most one loop closure, from the
 * nearest earlier keyframe within loop_radius_m and at least loop_min_gap keyframes back (a
 * spatial hash keeps this O(n)), with probability loop_probability and loop noise.  False closures
 * number round(false_loop_fraction * true closures): random pairs at least loop_min_gap apart,
 * dx, dy uniform in +-block_m and dtheta uniform in +-pi, with the loop information, attached when
 * their newer node arrives.  Every random purpose (path, odometry noise, closures, GPS, false
 * closures) has its own stream, so noise_free or gps_every never change the path or the topology.
 *
 * It is a test and benchmark tool: it allocates its output on the heap (vfslam_sim_free()).
 */
#ifndef VFSLAM_SIM_H
#define VFSLAM_SIM_H

#include "vfslam/vfslam.h"

#ifdef __cplusplus
extern "C" {
#endif

/** What to simulate; start from vfslam_sim_config_default() and change what you need. */
typedef struct vfslam_sim_config {
    uint64_t seed;              /**< default 1 */
    uint32_t keyframes;         /**< default 1000 */
    uint32_t grid_blocks;       /**< the city is grid_blocks x grid_blocks blocks, default 10 */
    double block_m;             /**< length of a block edge, default 10 m */
    double step_m;              /**< distance between keyframes, default 1 m */
    double sigma_xy_m;          /**< odometry translation noise per step, default 0.05 m */
    double sigma_theta_rad;     /**< odometry heading noise per step, default 0.01 rad */
    double loop_radius_m;       /**< revisit distance that yields a loop closure, default 1.5 m */
    uint32_t loop_min_gap;      /**< partner at least this many keyframes back, default 30 */
    double loop_probability;    /**< chance a revisit is detected, default 0.3 */
    double loop_sigma_xy_m;     /**< loop-closure translation noise, default 0.05 m */
    double loop_sigma_theta_rad;/**< loop-closure heading noise, default 0.01 rad */
    /** a GPS fix on keyframes N-1, 2N-1, ...: floor(keyframes / N) fixes; 0 = none (default) */
    uint32_t gps_every;
    double gps_sigma_m;         /**< GPS horizontal noise, default 1.5 m */
    double origin_lat_deg;      /**< where keyframe 0 is, default 48.8566 */
    double origin_lon_deg;      /**< default 2.3522 */
    double false_loop_fraction; /**< false closures as a fraction of true ones, default 0 */
    int noise_free;             /**< 1: every measurement exact (noise sigmas still set the information) */
    int64_t first_id;           /**< id of the first keyframe, default 0 */
    int64_t id_stride;          /**< ids are first_id + k * id_stride, default 1 (may be negative) */
} vfslam_sim_config;

/** A simulated fix: truth + N(0, gps_sigma_m) per axis.  east/north are always set; latitude and
 * longitude come from them through GeographicLib and are NaN in builds without it. */
typedef struct vfslam_sim_gps {
    int64_t node_id;            /**< the keyframe it was taken at */
    /**@{*/
    /** WGS84 degrees (NaN without GeographicLib), and the standard deviation in metres */
    double latitude_deg, longitude_deg, std_m;
    /**@}*/
    /**@{*/
    double east_m, north_m;     /**< the same fix in the local frame (truth frame, noisy) */
    /**@}*/
} vfslam_sim_gps;

/** A simulated graph, on the heap (vfslam_sim_free()). */
typedef struct vfslam_sim_graph {
    uint32_t node_count;        /**< keyframes: the length of ids and truth */
    int64_t *ids;               /**< node ids in keyframe order */
    vfslam_pose *truth;         /**< ground-truth poses, node order */
    uint32_t edge_count;        /**< the length of edges and edge_is_false */
    /** in time order of the newer node; for one node its odometry edge, then its true closure,
     *  then its false ones.  Every edge goes from the older node to the newer. */
    vfslam_edge *edges;
    uint8_t *edge_is_false;     /**< 1 for an injected false loop closure */
    uint32_t gps_count;         /**< the length of gps */
    vfslam_sim_gps *gps;        /**< the GPS fixes in keyframe order */
} vfslam_sim_graph;

/** Fill a config with the documented defaults (nothing happens when `config` is NULL).
 *  Errors: none.  Memory: writes `*config` only. */
void vfslam_sim_config_default(vfslam_sim_config *config);

/**
 * Generate a graph.  On failure `graph` is left empty (safe to vfslam_sim_free()).
 * Errors: INVALID_ARGUMENT (bad config: zero keyframes or blocks, a sigma that is not a positive
 * finite number, a probability outside [0, 1], id_stride 0, ids that overflow int64, ...),
 * OUT_OF_MEMORY.
 * Memory: the graph's arrays are allocated on the heap (release them with vfslam_sim_free()), and
 * so is the generator's working state (the spatial hash, the path), freed before returning.
 */
int vfslam_sim_generate(const vfslam_sim_config *config, vfslam_sim_graph *graph);

/** Free what vfslam_sim_generate() allocated and empty the graph (NULL, or an empty graph, is
 *  fine).  Errors: none.  Memory: frees the graph's arrays. */
void vfslam_sim_free(vfslam_sim_graph *graph);

/** Limits that fit the graph exactly (at least 1 node and 1 edge; {1, 1, 0} for NULL).
 *  Errors: none.  Memory: none. */
vfslam_limits vfslam_sim_limits(const vfslam_sim_graph *graph);

/**
 * Feed the graph into a handle in keyframe order (keyframe k with timestamp k * 0.1 s, then the
 * edges whose newest node it is, then its GPS fixes), the way a robot would.  GPS goes in through
 * vfslam_add_gps when the fix has a latitude, vfslam_add_gps_local otherwise; `with_gps` 0 leaves
 * GPS out.  Not atomic: on an error the handle keeps what was fed so far.  Errors: those of the
 * vfslam_add_* calls, INVALID_ARGUMENT for a graph not in keyframe order.
 * Memory: in the handle's arena, as the vfslam_add_* calls; no heap.
 */
int vfslam_sim_feed(const vfslam_sim_graph *graph, vfslam_t *slam, int with_gps);

/**
 * Write the graph as g2o: a comment line, EDGE_SE2 lines, then GPS_FIX (or GPS_LOCAL without
 * GeographicLib) lines, %.17g.  VERTEX_SE2 lines are omitted: the method needs no initial guess.
 * Errors: INVALID_ARGUMENT, IO.  Memory: stdio only.
 */
int vfslam_sim_write_g2o(const vfslam_sim_graph *graph, const char *path);

/** Write the ground truth as "id x y theta" lines (%.17g).  Errors: INVALID_ARGUMENT, IO.
 *  Memory: stdio only. */
int vfslam_sim_write_truth(const vfslam_sim_graph *graph, const char *path);

#ifdef __cplusplus
}
#endif

#endif /* VFSLAM_SIM_H */
