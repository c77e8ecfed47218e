/*
 * g2o writers (include/vfslam/io.h).  Every double is printed with %.17g, which round-trips
 * exactly through strtod: a graph written and read back is bit-identical.  Only the public
 * read-back API is used, so the writers see exactly what a caller would.
 */
#include "vfslam/io.h"
#include "core/internal.h"

#include <inttypes.h>
#include <math.h>
#include <stdio.h>

/* Open `path` for writing text; NULL on failure. */
static FILE *open_out(const char *path)
{
    return path != NULL ? fopen(path, "w") : NULL;
}

/* Flush and close; a write error anywhere (ferror) or at close fails the whole file, which is
 * removed so that no half-written graph is left for a later read. */
static int close_out(FILE *fp, const char *path, int ok)
{
    if (ferror(fp))
        ok = 0;
    if (fclose(fp) != 0)
        ok = 0;
    if (!ok) {
        (void)remove(path);
        return VFSLAM_ERR_IO;
    }
    return VFSLAM_OK;
}

/*
 * "VERTEX_SE2 id x y theta" for every node with a pose; 1 if every line was written.  With
 * declare_all (the graph writer) every node gets a line, so that a fix or an edge never names an
 * id the file does not declare: a node without a finite pose (not reached by any edge yet, or a
 * solve that overflowed) is declared at the origin, since g2o has no vertex without an estimate
 * and the reader, needing no initial guess, ignores vertex estimates anyway.
 */
static int write_vertices(const vfslam_t *slam, FILE *fp, int declare_all)
{
    uint32_t k, n = vfslam_node_count(slam);
    for (k = 0; k < n; ++k) {
        int64_t id;
        vfslam_pose p;
        if (vfslam_node_id(slam, k, &id) < 0)
            return 0;
        if (vfslam_get_pose(slam, id, &p, NULL) < 0 ||
            !(isfinite(p.x) && isfinite(p.y) && isfinite(p.theta))) {
            if (!declare_all)
                continue; /* no pose yet: nothing to say about this node */
            p.x = p.y = p.theta = 0.0;
        }
        if (fprintf(fp, "VERTEX_SE2 %" PRId64 " %.17g %.17g %.17g\n", id, p.x, p.y, p.theta) < 0)
            return 0;
    }
    return 1;
}

/* "EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33" for every edge, in the order added. */
static int write_edges(const vfslam_t *slam, FILE *fp)
{
    uint32_t k, m = vfslam_edge_count(slam);
    for (k = 0; k < m; ++k) {
        vfslam_edge e;
        const double *I = e.information;
        if (vfslam_get_edge(slam, k, &e) < 0)
            return 0;
        if (fprintf(fp,
                    "EDGE_SE2 %" PRId64 " %" PRId64
                    " %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n",
                    e.from_id, e.to_id, e.dx, e.dy, e.dtheta, I[0], I[1], I[2], I[3], I[4],
                    I[5]) < 0)
            return 0;
    }
    return 1;
}

/* GPS_FIX (geodetic) or GPS_LOCAL (east/north metres) lines, as each fix was given. */
static int write_gps(const vfslam_t *slam, FILE *fp)
{
    uint32_t k, g = vfslam_gps_count(slam);
    for (k = 0; k < g; ++k) {
        vfslam_gps_fix f;
        int n;
        if (vfslam_get_gps(slam, k, &f) < 0)
            return 0;
        if (f.is_local)
            n = fprintf(fp, "GPS_LOCAL %" PRId64 " %.17g %.17g %.17g\n", f.node_id, f.east_m,
                        f.north_m, f.std_m);
        else
            n = fprintf(fp, "GPS_FIX %" PRId64 " %.17g %.17g %.17g\n", f.node_id,
                        f.latitude_deg, f.longitude_deg, f.std_m);
        if (n < 0)
            return 0;
    }
    return 1;
}

int vfslam_write_poses_g2o(const vfslam_t *slam, const char *path)
{
    FILE *fp;
    if (slam == NULL || slam->magic != VFS_MAGIC || path == NULL)
        return VFSLAM_ERR_INVALID_ARGUMENT;
    if ((fp = open_out(path)) == NULL)
        return VFSLAM_ERR_IO;
    return close_out(fp, path, write_vertices(slam, fp, 0));
}

int vfslam_write_graph_g2o(const vfslam_t *slam, const char *path)
{
    FILE *fp;
    int ok;
    if (slam == NULL || slam->magic != VFS_MAGIC || path == NULL)
        return VFSLAM_ERR_INVALID_ARGUMENT;
    if ((fp = open_out(path)) == NULL)
        return VFSLAM_ERR_IO;
    ok = write_vertices(slam, fp, 1) && write_edges(slam, fp) && write_gps(slam, fp);
    return close_out(fp, path, ok);
}
