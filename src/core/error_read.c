/* The failures of read-back calls (internal.h: vfs_fail_read).  They take a const handle, and set
 * its message all the same: one handle is used by one thread at a time (vfslam.h), so the write
 * is the caller's own, and the arena the handle lives in is writable memory. */
#include "core/internal.h"

int vfs_fail_read(const struct vfslam *slam, int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vfs_vfail((struct vfslam *)(uintptr_t)slam, code, fmt, ap);
    va_end(ap);
    return code;
}
