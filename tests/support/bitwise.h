/*
 * Bit-exact comparisons of the public structs (doubles compared as bits, so -0 != 0 and a NaN
 * equals itself; padding is not compared).  Shared by the tests and the fuzz harnesses
 * (fuzz/api_sequence.c), so it needs nothing but the library's header.
 */
#ifndef VFSLAM_TEST_BITWISE_H
#define VFSLAM_TEST_BITWISE_H

#include "vfslam/vfslam.h"

int vt_same_bits(double a, double b);
int vt_same_pose(const vfslam_pose *a, const vfslam_pose *b);
int vt_same_edge(const vfslam_edge *a, const vfslam_edge *b);
int vt_same_fix(const vfslam_gps_fix *a, const vfslam_gps_fix *b);
int vt_same_config(const vfslam_config *a, const vfslam_config *b); /* every field */
int vt_same_status(const vfslam_edge_status *a, const vfslam_edge_status *b);

#endif /* VFSLAM_TEST_BITWISE_H */
