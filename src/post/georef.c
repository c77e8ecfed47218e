/*
 * Beyond §5: GPS fixes the map's scale, heading and origin.  A weighted least-squares fit of
 * z -> a z + c (a complex: scale and rotation; rigid when |a| is forced to 1) from the solved
 * local positions of the fixed nodes to their GPS east/north, and the read-back of poses in
 * east/north and latitude/longitude through it.
 */
#include <complex.h>
#include <math.h>

#include "core/internal.h"
#include "geo/geo.h"
#include "post/post.h"

int vfs_gps_usable(const vfs_graph *F, double gps_eps_m)
{
    uint32_t p, q, g = F->gps_count;
    double eps = fmax(gps_eps_m, 1e-9);
    /* two fixes apart, on two different keyframes: coincident fixes, or fixes that all sit on one
     * keyframe, give no heading (collinear ones are fine).  The second index only scans until a
     * pair is found, so this is O(g) unless almost every fix is on one spot. */
    for (p = 0; p + 1 < g && p < 64; ++p)
        for (q = p + 1; q < g; ++q)
            if (F->gps[q].node != F->gps[p].node &&
                hypot(F->gps[q].east_m - F->gps[p].east_m,
                      F->gps[q].north_m - F->gps[p].north_m) > eps)
                return 1;
    return 0;
}

int vfs_fit_georef(const vfs_graph *F, double gps_eps_m, const vfslam_pose *pose, int with_scale,
                   vfs_georef *T)
{
    double complex src_mean = 0, dst_mean = 0, num = 0, a;
    double wsum = 0, den = 0;
    uint32_t q;
    if (!vfs_gps_usable(F, gps_eps_m)) return VFSLAM_ERR_GPS_DEGENERATE;
    for (q = 0; q < F->gps_count; ++q) {
        const vfs_gps_rec *G = &F->gps[q];
        double w = 1.0 / (G->std_m * G->std_m);
        src_mean += w * (pose[G->node].x + I * pose[G->node].y);
        dst_mean += w * (G->east_m + I * G->north_m);
        wsum += w;
    }
    src_mean /= wsum;
    dst_mean /= wsum;
    for (q = 0; q < F->gps_count; ++q) {
        const vfs_gps_rec *G = &F->gps[q];
        double w = 1.0 / (G->std_m * G->std_m);
        double complex s = pose[G->node].x + I * pose[G->node].y - src_mean;
        double complex d = G->east_m + I * G->north_m - dst_mean;
        num += w * d * conj(s);
        den += w * creal(s * conj(s));
    }
    if (!(den > 1e-18 * wsum) || cabs(num) == 0.0) return VFSLAM_ERR_GPS_DEGENERATE;
    a = with_scale ? num / den : num / cabs(num);
    T->scale = cabs(a);
    T->rotation = carg(a);
    T->east = creal(dst_mean - a * src_mean);
    T->north = cimag(dst_mean - a * src_mean);
    return isfinite(T->scale) && isfinite(T->east) && isfinite(T->north) ? VFSLAM_OK
                                                                        : VFSLAM_ERR_NUMERICAL;
}

vfslam_pose vfs_georef_apply(const vfs_georef *T, vfslam_pose p)
{
    double complex a = T->scale * cexp(I * T->rotation);
    double complex q = a * (p.x + I * p.y) + (T->east + I * T->north);
    vfslam_pose r;
    r.x = creal(q);
    r.y = cimag(q);
    r.theta = remainder(p.theta + T->rotation, 2.0 * 3.14159265358979323846);
    return r;
}

/* why there is no georeference: the last solve found no usable fixes, or there was none (an
 * answer, not a refusal: the message stays the last failure's) */
static int no_georef(const vfslam_t *slam)
{
    return slam->has_solution && slam->gps_count > 0 ? VFSLAM_ERR_GPS_DEGENERATE : VFSLAM_ERR_NO_SOLUTION;
}

int vfslam_get_georef(const vfslam_t *slam, vfslam_georef *georef)
{
    if (!slam || slam->magic != VFS_MAGIC) return VFSLAM_ERR_INVALID_ARGUMENT;
    if (!georef) return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "georef is NULL");
    if (!slam->georef_valid) return no_georef(slam);
    georef->scale = slam->georef.scale;
    georef->rotation = slam->georef.rotation;
    georef->east = slam->georef.east;
    georef->north = slam->georef.north;
    georef->origin_lat_deg = slam->gps_mode == 1 ? slam->gps_origin_lat : NAN;
    georef->origin_lon_deg = slam->gps_mode == 1 ? slam->gps_origin_lon : NAN;
    return VFSLAM_OK;
}

int vfslam_get_pose_enu(const vfslam_t *slam, int64_t id, vfslam_pose *pose)
{
    vfslam_pose local;
    int rc;
    if (!slam || slam->magic != VFS_MAGIC) return VFSLAM_ERR_INVALID_ARGUMENT;
    if (!pose) return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "pose is NULL");
    rc = vfslam_get_pose(slam, id, &local, NULL);
    if (rc != VFSLAM_OK) return rc;
    if (!slam->georef_valid) return no_georef(slam);
    *pose = vfs_georef_apply(&slam->georef, local);
    return VFSLAM_OK;
}

int vfslam_get_pose_geodetic(const vfslam_t *slam, int64_t id, double *latitude_deg,
                             double *longitude_deg, double *heading_rad)
{
    vfslam_pose enu;
    int rc;
    if (!slam || slam->magic != VFS_MAGIC) return VFSLAM_ERR_INVALID_ARGUMENT;
    if (!latitude_deg || !longitude_deg)
        return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "latitude or longitude pointer is NULL");
    rc = vfslam_get_pose_enu(slam, id, &enu);
    if (rc != VFSLAM_OK) return rc;
    if (slam->gps_mode != 1) /* local east/north fixes carry no geodetic origin */
        return VFSLAM_ERR_NOT_AVAILABLE;
    rc = vfs_geo_reverse(slam->gps_origin_lat, slam->gps_origin_lon, enu.x, enu.y, latitude_deg,
                         longitude_deg);
    if (rc != VFSLAM_OK) return rc;
    if (heading_rad) *heading_rad = enu.theta;
    return VFSLAM_OK;
}
