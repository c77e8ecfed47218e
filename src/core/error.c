/* Error codes, their names, and the per-handle detailed message. */
#include <stdio.h>
#include <string.h>

#include "core/internal.h"

const char *vfslam_strerror(int code)
{
    switch (code) {
    case VFSLAM_OK: return "success";
    case VFSLAM_ERR_INVALID_ARGUMENT: return "invalid argument";
    case VFSLAM_ERR_NOT_FINITE: return "number is not finite";
    case VFSLAM_ERR_NOT_POSITIVE_DEFINITE: return "information matrix is not symmetric positive definite";
    case VFSLAM_ERR_SELF_LOOP: return "edge is a self-loop";
    case VFSLAM_ERR_UNKNOWN_NODE: return "unknown node id";
    case VFSLAM_ERR_DUPLICATE_NODE: return "duplicate keyframe id";
    case VFSLAM_ERR_CAPACITY: return "arena capacity reached";
    case VFSLAM_ERR_BUFFER_TOO_SMALL: return "buffer smaller than vfslam_required_bytes()";
    case VFSLAM_ERR_BAD_LIMITS: return "limits are zero or overflow";
    case VFSLAM_ERR_DISCONNECTED: return "graph is disconnected";
    case VFSLAM_ERR_RANK_DEFICIENT: return "linear system is rank deficient";
    case VFSLAM_ERR_NUMERICAL: return "numerical failure";
    case VFSLAM_ERR_OUT_OF_MEMORY: return "out of memory during solve";
    case VFSLAM_ERR_NO_SOLUTION: return "no pose available yet";
    case VFSLAM_ERR_EMPTY: return "graph has no nodes or no edges";
    case VFSLAM_ERR_PARSE: return "malformed input";
    case VFSLAM_ERR_IO: return "input/output error";
    case VFSLAM_ERR_BAD_GPS: return "invalid GPS fix";
    case VFSLAM_ERR_GPS_DEGENERATE: return "GPS fixes are coincident or collinear";
    case VFSLAM_ERR_NOT_AVAILABLE: return "feature not built into this library";
    case VFSLAM_ERR_BAD_ALIGNMENT: return "buffer is not 8-byte aligned";
    default: return "unknown error code";
    }
}

const char *vfslam_last_error(const vfslam_t *slam)
{
    if (!slam || slam->magic != VFS_MAGIC) return "invalid handle";
    return slam->message;
}

int vfs_vfail(struct vfslam *slam, int code, const char *fmt, va_list ap)
{
    if (slam) {
        int n = snprintf(slam->message, sizeof slam->message, "%s: ", vfslam_strerror(code));
        if (n < 0 || (size_t)n >= sizeof slam->message) n = 0;
        vsnprintf(slam->message + n, sizeof slam->message - (size_t)n, fmt, ap);
    }
    return code;
}

int vfs_fail(struct vfslam *slam, int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vfs_vfail(slam, code, fmt, ap);
    va_end(ap);
    return code;
}

void vfs_clear_error(struct vfslam *slam)
{
    if (slam) slam->message[0] = '\0';
}
