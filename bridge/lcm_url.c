/* lcm_url.h.  The kernel caps the request at net.core.rmem_max; what a socket got is for the
 * caller to read back (the bridge names it in its STARTED status). */
#define _POSIX_C_SOURCE 200809L /* getenv */

#include "lcm_url.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char *vfb_url_with_receive_buffer(const char *base, double bytes, char *out, size_t len)
{
    const char *url = base ? base : getenv("LCM_DEFAULT_URL");
    if (url == NULL || *url == '\0') url = "udpm://239.255.76.67:7667?ttl=0";
    if (strncmp(url, "udpm://", 7) != 0 || strstr(url, "recv_buf_size") != NULL) return base;
    if (bytes > 1073741824.0) bytes = 1073741824.0;
    if ((size_t)snprintf(out, len, "%s%srecv_buf_size=%.0f", url, strchr(url, '?') ? "&" : "?",
                         bytes) >= len)
        return base;
    return out;
}

const char *vfb_channel_pattern(const char *channel, char *out, size_t len)
{
    size_t w = 0;
    const char *p;
    for (p = channel; *p && w + 3 <= len; ++p) {
        if (strchr(".^$*+?()[]{}|\\", *p) != NULL) out[w++] = '\\';
        out[w++] = *p;
    }
    out[w] = '\0';
    return out;
}
