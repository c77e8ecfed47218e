/**
 * @file io.h
 * vfslam file I/O: g2o and TORO pose graphs in, poses and graphs out; TUM trajectories (evo) out
 * and in (the declarations at the end of this file).
 *
 * Input lines (whitespace separated, '#' starts a comment anywhere on a line, blank lines
 * ignored, LF or CRLF endings, any line length):
 *   EDGE_SE2   i j dx dy dtheta I11 I12 I13 I22 I23 I33      (g2o)
 *   VERTEX_SE2 id x y theta                                  (g2o; optional, in any order)
 *   EDGE2      i j dx dy dtheta I11 I12 I22 I33 I13 I23      (TORO: note its information order)
 *   VERTEX2    id x y theta                                  (TORO)
 *   GPS_FIX    id latitude_deg longitude_deg std_m           (vfslam extension, WGS84)
 *   GPS_LOCAL  id east_m north_m std_m                       (vfslam extension, local frame)
 * Any other tag is skipped and counted, not an error.  The linear methods need no initial guess,
 * so VERTEX lines only declare ids (their poses are checked and counted, not used to solve).
 * Ids are decimal int64; every other field is a finite double read by strtod (so the C locale's
 * '.' decimal point), and a field must be consumed whole.  An edge's sensor is ODOMETRY when
 * |i - j| == 1 and LOOP_CLOSURE otherwise.
 *
 * Loading adds every node id seen (VERTEX lines and edge endpoints) as a keyframe (timestamp = the id,
 * since g2o carries no time) in
 * ascending id order, so in an empty handle the smallest id is the gauge node; ids the handle
 * already holds are reused, so a second file can extend a graph.  Then it adds the edges in file
 * order, then the GPS fixes (GPS_FIX through vfslam_add_gps, GPS_LOCAL through
 * vfslam_add_gps_local).  A malformed line (too few or too many fields, a field that is not a
 * number, NaN or infinity, an id outside int64, a NUL byte) fails the whole load with
 * VFSLAM_ERR_PARSE and the report's message "file:line: reason"; a library call that refuses a
 * line (self loop, information not positive definite, capacity, ...) fails it with that call's
 * code and "file:line: " + its message.  The handle is then left exactly as it was before the call
 * (everything added by the load is rolled back) and vfslam_last_error() holds the same message
 * after the code's text, which it names once: "malformed input: file:line: reason", "edge is a
 * self-loop: file:line: edge 3->3".
 *
 * The readers use stdio and temporary heap buffers (the id list and the current line, read with
 * getline): file loading is a tool-side convenience, not the allocation-free ingestion path
 * (vfslam_add_*).  The file is read up to three times (check and collect ids, edges, GPS), so it
 * must be seekable: a regular file, not a pipe.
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
 * max_nodes = nodes, max_edges = edges, max_gps_fixes = gps_fixes (each at least 1 except GPS), and
 * the §6 path settings 0 (the defaults).
 * It checks the syntax of every line; errors only a handle can find (self loops, information
 * matrices, GPS ranges) wait for the load.  `report` may be NULL.
 * Errors: INVALID_ARGUMENT, IO, PARSE (report->message says where), OUT_OF_MEMORY.
 * Memory: stdio, and on the heap the current line (getline) and the list of ids, both freed before
 * returning.
 */
int vfslam_file_scan(const char *path, vfslam_limits *limits, vfslam_file_report *report);

/**
 * Load a g2o or TORO file (tags may be mixed) into a handle.  All or nothing: on any error the
 * handle holds what it held before.  `report` may be NULL.  Errors: INVALID_ARGUMENT, IO, PARSE,
 * OUT_OF_MEMORY, and any error of vfslam_add_keyframe / vfslam_add_edge / vfslam_add_gps /
 * vfslam_add_gps_local, with "file:line:" in the message (for a keyframe, the first line that
 * names its id).
 * Memory: what it adds goes into the handle's arena; stdio, and on the heap the current line
 * (getline) and the list of ids, both freed before returning.
 */
int vfslam_file_load(vfslam_t *slam, const char *path, vfslam_file_report *report);

/**
 * Write "VERTEX_SE2 id x y theta" for every node that has a pose (solved or propagated), in node
 * order, %.17g so that the numbers read back bit-exact.  A file that cannot be written completely
 * is removed.  Errors: INVALID_ARGUMENT, IO.  Memory: stdio only.
 */
int vfslam_write_poses_g2o(const vfslam_t *slam, const char *path);

/**
 * Write the graph: VERTEX_SE2 for every node (its pose, or 0 0 0 where it has no finite pose:
 * g2o has no vertex without an estimate, and vfslam's reader ignores the estimates), then
 * EDGE_SE2 in the order added, then
 * GPS_FIX (geodetic fixes) or GPS_LOCAL (local fixes) lines, all %.17g: loading the file into an
 * empty handle gives back the same measurements, information and fixes bit for bit.  g2o has no
 * sensor field: the loader makes an edge between consecutive ids ODOMETRY and any other one
 * LOOP_CLOSURE, and keyframes come back in ascending id order with the id as timestamp.
 * Errors: INVALID_ARGUMENT, IO.
 * Memory: stdio only.
 */
int vfslam_write_graph_g2o(const vfslam_t *slam, const char *path);

/* --- TUM trajectories (evo, the TUM RGB-D benchmark tools) ------------------------------- */

/**
 * One line of a TUM trajectory file: `timestamp x y z qx qy qz qw`, whitespace separated, the
 * quaternion Hamilton with the scalar last.
 */
typedef struct vfslam_tum_pose {
    double timestamp;       /**< seconds, as written */
    double x;               /**< position, metres */
    double y;               /**< position, metres */
    double z;               /**< position, metres (0 in files vfslam writes) */
    double qx;              /**< orientation quaternion, x part, as written */
    double qy;              /**< orientation quaternion, y part, as written */
    double qz;              /**< orientation quaternion, z part, as written */
    double qw;              /**< orientation quaternion, scalar part, as written */
    double theta;           /**< heading about z: vfslam_tum_heading() of the quaternion */
} vfslam_tum_pose;

/**
 * Write "timestamp x y z qx qy qz qw" for every node that has a pose (solved or propagated), in
 * node order: the keyframe's timestamp (vfslam_add_keyframe; vfslam_file_load gives the id), z = 0 and
 * the heading as a rotation about z, q = (0, 0, sin(theta/2), cos(theta/2)) with qw >= 0.  All
 * numbers %.17g, so timestamps and positions read back bit-exact.  A file that cannot be written
 * completely is removed.
 * Errors: INVALID_ARGUMENT (NULL), IO.  Memory: stdio only (the FILE's buffer); no other heap.
 */
int vfslam_write_poses_tum(const vfslam_t *slam, const char *path);

/**
 * Read a TUM trajectory into the first `capacity` entries of `poses`, in file order, and set
 * `*count` to the number of pose lines in the file.  Size the array with a first call with `poses`
 * NULL and `capacity` 0, which checks the whole file and only counts.  A \# starts a comment
 * anywhere on a line; blank lines, CRLF endings and any whitespace between fields are accepted.  A pose line has
 * exactly 8 finite numbers (strtod, C locale), at most 1023 characters before any comment, and a
 * quaternion that is not zero (it need not be normalised: `theta` is the yaw of its rotation).
 * `report` may be NULL; it gets `nodes` = pose lines and, on error, `error_line` and "file:line:
 * reason" in `message`.  Errors: INVALID_ARGUMENT (NULL path or count, NULL poses with capacity >
 * 0), IO, PARSE (nothing is counted), CAPACITY (more pose lines than `capacity`: the first
 * `capacity` are filled and `*count` is the number needed).
 * Memory: stdio and a 1 KiB line buffer on the stack; no heap besides the FILE's buffer.
 */
int vfslam_read_tum(const char *path, vfslam_tum_pose *poses, size_t capacity, size_t *count,
                    vfslam_file_report *report);

/**
 * Heading about z of the rotation `q = (qx, qy, qz, qw)`: its yaw (Z-Y-X Euler angles),
 * `atan2(2 (qw qz + qx qy), qw^2 + qx^2 - qy^2 - qz^2)`, in [-pi, pi); for a rotation about z
 * alone, the angle of that rotation.  The norm of q does not matter; a zero q gives 0.
 * Errors: none.  Memory: none.
 */
double vfslam_tum_heading(double qx, double qy, double qz, double qw);

#ifdef __cplusplus
}
#endif

#endif /* VFSLAM_IO_H */
