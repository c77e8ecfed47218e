/* The bare-metal platform (platform.h): no clock of its own; the caller gives config.clock_ms. */
#include "platform/platform.h"

double vfs_platform_clock_ms(void)
{
    return 0.0;
}

int vfs_platform_has_clock(void)
{
    return 0;
}
