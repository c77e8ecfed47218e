/* §5: GPS triangle equations for the seed system (gps.c). */
#ifndef VFSLAM_GPS_H
#define VFSLAM_GPS_H

#include "linalg/linalg.h"

/* all three sides longer than gps_eps_m, on three different nodes */
int vfs_gps_triangle_ok(const vfs_stage *S, uint32_t a, uint32_t b, uint32_t c);

/* and, at every vertex, longer adjacent side / shorter <= gps_ratio_max (procedure 6) */
int vfs_gps_cross_ok(const vfs_stage *S, uint32_t a, uint32_t b, uint32_t c);

/* upper bound on the triangles vfs_gps_add_triangles can add (for sizing the system) */
uint32_t vfs_gps_max_triangles(const vfs_stage *S);

/* Append procedures 5 and 6 to the seed system (2 real rows and up to 24 entries each; the gauge
 * node's columns go to rhs column 0, the rho column).  Returns the number of triangles. */
uint32_t vfs_gps_add_triangles(const vfs_stage *S, vfs_rsys *sys);

#endif /* VFSLAM_GPS_H */
