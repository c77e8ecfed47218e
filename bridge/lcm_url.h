/*
 * LCM helpers shared by the bridge, the robot simulator and the listener: URLs with a receive
 * buffer sized for the stream, and channel names as subscription patterns.
 *
 * LCM URLs with a receive buffer sized for the stream (bridge/README.md "Delivery").  LCM's udpm
 * provider asks the kernel for `recv_buf_size` bytes when the URL names it and otherwise keeps the
 * kernel's default (208 KiB on Debian): a few hundred small datagrams, or three 64 kB pose
 * messages.
 */
#ifndef VFSLAM_BRIDGE_LCM_URL_H
#define VFSLAM_BRIDGE_LCM_URL_H

#include <stddef.h>

/* base (NULL: LCM_DEFAULT_URL, else LCM's default udpm URL) with recv_buf_size=bytes appended
 * when it is a udpm:// URL that names none.  Writes out and returns it, or returns base unchanged
 * (NULL stays NULL: LCM's default) when nothing is to be added or out is too small. */
const char *vfb_url_with_receive_buffer(const char *base, double bytes, char *out, size_t len);

/* lcm_subscribe takes a regular expression: channel quoted so that it matches itself only (a
 * '.' in "ROBOT.EDGE" would match any character).  out has room for 2 x strlen + 1. */
const char *vfb_channel_pattern(const char *channel, char *out, size_t len);

#endif /* VFSLAM_BRIDGE_LCM_URL_H */
