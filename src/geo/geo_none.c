/* Built without GeographicLib: geodetic fixes cannot be converted; local ones still work. */
#include "geo/geo.h"

int vfs_geo_available(void) { return 0; }

int vfs_geo_forward(double lat0, double lon0, double lat, double lon, double *east, double *north)
{
    (void)lat0; (void)lon0; (void)lat; (void)lon; (void)east; (void)north;
    return VFSLAM_ERR_NOT_AVAILABLE;
}

int vfs_geo_reverse(double lat0, double lon0, double east, double north, double *lat, double *lon)
{
    (void)lat0; (void)lon0; (void)east; (void)north; (void)lat; (void)lon;
    return VFSLAM_ERR_NOT_AVAILABLE;
}
