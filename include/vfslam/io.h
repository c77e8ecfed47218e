/*
 * vfslam file I/O: g2o and TORO pose graphs in, poses and graphs out.
 *
 * Input lines (whitespace separated, '#' starts a comment, blank lines ignored):
 *   EDGE_SE2   i j dx dy dtheta I11 I12 I13 I22 I23 I33      (g2o)
 *   VERTEX_SE2 id x y theta                                  (g2o; optional, in any order)
 *   EDGE2      i j dx dy dtheta I11 I12 I22 I33 I13 I23      (TORO: note its information order)
 *   VERTEX2    id x y theta                                  (TORO)
 *   GPS_FIX    id latitude_deg longitude_deg std_m           (vfslam extension, WGS84)
 *   GPS_LOCAL  id east_m north_m std_m                       (vfslam extension, local frame)
 * Any other tag is skipped and counted, not an error.  The linear methods need no initial guess,
 * so VERTEX lines only declare ids (their poses are read into the report, not used to solve).
 *
 * Loading adds every node id seen (VERTEX lines and edge endpoints) as a keyframe in ascending
 * id order, so the smallest id is the gauge node; then the edges in file order, then GPS fixes.
 * A malformed line fails the whole load with VFSLAM_ERR_PARSE and the message "file:line: reason";
 * the handle is left exactly as it was before the call (everything added by the load is rolled back).
 *
 * The readers use stdio and a temporary heap buffer for the id list: file loading is a tool-side
 * convenience, not the allocation-free ingestion path (vfslam_add_*).
 */
#ifndef VFSLAM_IO_H
#define VFSLAM_IO_H

#include "vfslam/vfslam.h"

#ifdef __cplusplus
extern "C" {
#endif

/** What a scan or a load found. */
typedef struct vfslam_file_report {
    uint32_t nodes;          /**< distinct node ids (VERTEX lines and edge endpoints) */
    uint32_t vertices;       /**< VERTEX_SE2 / VERTEX2 lines */
    uint32_t edges;          /**< EDGE_SE2 / EDGE2 lines */
    uint32_t gps_fixes;      /**< GPS_FIX / GPS_LOCAL lines */
    uint32_t skipped_lines;  /**< lines with an unknown tag */
    long error_line;         /**< 1-based line of the first error, 0 if none */
    char message[256];       /**< "file:line: reason" on error, "" otherwise */
} vfslam_file_report;

/**
 * Read a file once and count what it holds, so the caller can size an arena: `limits` gets
 * max_nodes = nodes, max_edges = edges, max_gps_fixes = gps_fixes (each at least 1 except GPS).
 * Errors: INVALID_ARGUMENT, IO, PARSE (report->message says where).
 */
int vfslam_file_scan(const char *path, vfslam_limits *limits, vfslam_file_report *report);

/**
 * Load a g2o or TORO file (tags may be mixed) into a handle.  All or nothing: on any error the
 * handle holds what it held before.  Errors: INVALID_ARGUMENT, IO, PARSE, and any error of
 * vfslam_add_keyframe / vfslam_add_edge / vfslam_add_gps, with "file:line:" in the message.
 */
int vfslam_file_load(vfslam_t *slam, const char *path, vfslam_file_report *report);

/** Write "VERTEX_SE2 id x y theta" for every node that has a pose (%.17g).  Errors: IO. */
int vfslam_write_poses_g2o(const vfslam_t *slam, const char *path);

/** Write the graph: VERTEX_SE2 (where a pose exists), EDGE_SE2, GPS_FIX lines.  Errors: IO. */
int vfslam_write_graph_g2o(const vfslam_t *slam, const char *path);

#ifdef __cplusplus
}
#endif

#endif /* VFSLAM_IO_H */
