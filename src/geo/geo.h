/* WGS84 geodetic <-> local east/north about an origin: GeographicLib's LocalCartesian
 * (geo_geographiclib.cpp), or a stand-in that says NOT_AVAILABLE (geo_none.c). */
#ifndef VFSLAM_GEO_H
#define VFSLAM_GEO_H

#include "vfslam/vfslam.h"

#ifdef __cplusplus
extern "C" {
#endif

/* 1 when geodetic conversion is built in */
int vfs_geo_available(void);
/* (lat, lon) in degrees -> east, north in metres about (lat0, lon0); VFSLAM_OK, or
 * INVALID_ARGUMENT (a NULL output), BAD_GPS (off the sphere of directions), NUMERICAL, or
 * NOT_AVAILABLE (built without GeographicLib) */
int vfs_geo_forward(double lat0, double lon0, double lat, double lon, double *east, double *north);
/* the inverse of vfs_geo_forward, on the ellipsoid */
int vfs_geo_reverse(double lat0, double lon0, double east, double north, double *lat, double *lon);

#ifdef __cplusplus
}
#endif

#endif /* VFSLAM_GEO_H */
