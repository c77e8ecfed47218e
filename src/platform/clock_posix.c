/* The POSIX platform (platform.h): CLOCK_MONOTONIC. */
#define _POSIX_C_SOURCE 199309L /* clock_gettime */
#include <time.h>

#include "platform/platform.h"

double vfs_platform_clock_ms(void)
{
    struct timespec ts;
    if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) return 0.0;
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

int vfs_platform_has_clock(void)
{
    return 1;
}
