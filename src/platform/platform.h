/* What the core needs from the platform it runs on: one file per platform in src/platform/,
 * chosen by CMake (VFSLAM_PLATFORM: posix, the default on hosts; none, for bare metal).  The core
 * itself makes no operating-system call. */
#ifndef VFSLAM_PLATFORM_H
#define VFSLAM_PLATFORM_H

/* Milliseconds of a monotonic clock (any origin), the default of config.clock_ms; the bare-metal
 * platform has none and returns 0, so times read 0 and a time budget needs the caller's clock. */
double vfs_platform_clock_ms(void);

/* 1 when vfs_platform_clock_ms() measures time (vfslam_set_config refuses a time budget without a
 * clock otherwise). */
int vfs_platform_has_clock(void);

#endif /* VFSLAM_PLATFORM_H */
