/*
 * WGS84 geodetic <-> local east/north about an origin, through GeographicLib's LocalCartesian
 * (the tangent plane at the origin, height 0).  C++ stays in this file: the library sees only the
 * three extern "C" functions of core/internal.h, and no exception crosses them.
 */
#include <cmath>
#include <cstdarg>
#include <cstddef>
#include <cstdint>

#include <GeographicLib/LocalCartesian.hpp>

#include "geo/geo.h"

namespace {

/* GeographicLib reduces any finite longitude; latitude must lie on the sphere of directions. */
bool valid_latlon(double lat, double lon)
{
    return std::isfinite(lat) && std::isfinite(lon) && lat >= -90.0 && lat <= 90.0;
}

/* A fixed-point iteration for the surface point whose tangent-plane (x, y) is (east, north):
 * Reverse(x, y, 0) lands h ~ d^2 / 2R above the ellipsoid, so re-solve with the z the surface
 * point really has; the error shrinks by ~d/R per pass, and five passes reach round-off for any
 * distance a robot map spans. */
const int kReverseIterations = 5;

} // namespace

extern "C" int vfs_geo_available(void)
{
    return 1;
}

/* (east, north) of (lat, lon) on the ellipsoid (h = 0) in the tangent plane at (lat0, lon0). */
extern "C" int vfs_geo_forward(double lat0, double lon0, double lat, double lon, double *east,
                               double *north)
{
    if (east == NULL || north == NULL)
        return VFSLAM_ERR_INVALID_ARGUMENT;
    if (!valid_latlon(lat0, lon0) || !valid_latlon(lat, lon))
        return VFSLAM_ERR_BAD_GPS;
    try {
        const GeographicLib::LocalCartesian frame(lat0, lon0, 0.0);
        double x = 0.0, y = 0.0, z = 0.0;
        frame.Forward(lat, lon, 0.0, x, y, z);
        if (!std::isfinite(x) || !std::isfinite(y))
            return VFSLAM_ERR_NUMERICAL;
        *east = x;
        *north = y;
        return VFSLAM_OK;
    } catch (...) {
        return VFSLAM_ERR_NUMERICAL;
    }
}

/* The inverse of vfs_geo_forward: the ellipsoid point (h = 0) whose (east, north) is given. */
extern "C" int vfs_geo_reverse(double lat0, double lon0, double east, double north, double *lat,
                               double *lon)
{
    if (lat == NULL || lon == NULL)
        return VFSLAM_ERR_INVALID_ARGUMENT;
    if (!valid_latlon(lat0, lon0) || !std::isfinite(east) || !std::isfinite(north))
        return VFSLAM_ERR_BAD_GPS;
    try {
        const GeographicLib::LocalCartesian frame(lat0, lon0, 0.0);
        double la = 0.0, lo = 0.0, h = 0.0, x = 0.0, y = 0.0, z = 0.0;
        frame.Reverse(east, north, 0.0, la, lo, h);
        for (int it = 0; it < kReverseIterations; ++it) {
            frame.Forward(la, lo, 0.0, x, y, z);
            frame.Reverse(east, north, z, la, lo, h);
        }
        if (!std::isfinite(la) || !std::isfinite(lo))
            return VFSLAM_ERR_NUMERICAL;
        *lat = la;
        *lon = lo;
        return VFSLAM_OK;
    } catch (...) {
        return VFSLAM_ERR_NUMERICAL;
    }
}
