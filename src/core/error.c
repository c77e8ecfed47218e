/* Error codes, their names, and the per-handle detailed message. */
#include <string.h>

#include "core/format.h"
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
    case VFSLAM_ERR_SCRATCH: return "solve scratch exhausted";
    case VFSLAM_ERR_SOLVE_MEMORY_LIMIT: return "solve needs more memory than config.max_solve_bytes";
    case VFSLAM_ERR_LIVE_HANDLE: return "buffer holds a live handle";
    default: return "unknown error code";
    }
}

const char *vfslam_last_error(const vfslam_t *slam)
{
    if (!slam || slam->magic != VFS_MAGIC) return "invalid handle";
    return slam->message;
}

/* Drop from `detail` the one place where it repeats `text`, the code's own: "text: " inside it (a
 * file loader quoting the refusing call's message after "path:line: "), or a trailing ": text" or
 * a detail that is only `text` (a stage naming the code it failed with).  Anything else stays. */
static void drop_repeat(char *detail, const char *text)
{
    size_t n = strlen(text);
    char *at;
    if (n == 0) return;
    if (strcmp(detail, text) == 0) {
        detail[0] = '\0';
        return;
    }
    for (at = strstr(detail, text); at != NULL; at = strstr(at + 1, text)) {
        if (at[n] == ':' && at[n + 1] == ' ' && (at == detail || at[-1] == ' ')) {
            memmove(at, at + n + 2, strlen(at + n + 2) + 1);
            return;
        }
        if (at[n] == '\0' && at >= detail + 2 && at[-2] == ':' && at[-1] == ' ') {
            at[-2] = '\0';
            return;
        }
    }
}

/* One text a message: vfslam_strerror(code), then ": detail" where the detail adds something
 * (ids, the line, the value), never the code's text twice.  The project's own formatter
 * (core/format.h), not the printf family: no heap and a small stack, for bare metal.  `detail` is
 * its own buffer, not the message, because an argument may be the handle's previous message. */
static void format_message(char message[VFS_ERROR_MESSAGE_BYTES], int code, const char *fmt,
                           va_list ap)
{
    const char *text = vfslam_strerror(code);
    char detail[VFS_ERROR_MESSAGE_BYTES];
    size_t used, room, k;
    vfs_vformat(detail, sizeof detail, fmt, ap);
    drop_repeat(detail, text);
    used = strlen(text) < VFS_ERROR_MESSAGE_BYTES - 1 ? strlen(text) : VFS_ERROR_MESSAGE_BYTES - 1;
    memcpy(message, text, used);
    message[used] = '\0';
    room = VFS_ERROR_MESSAGE_BYTES - 1 - used;
    if (detail[0] != '\0' && room > 2) {
        /* ": detail", cut to what is left of the 256 bytes */
        k = strlen(detail) < room - 2 ? strlen(detail) : room - 2;
        memcpy(message + used, ": ", 2);
        memcpy(message + used + 2, detail, k);
        message[used + 2 + k] = '\0';
    }
}

int vfs_vfail(struct vfslam *slam, int code, const char *fmt, va_list ap)
{
    if (slam) format_message(slam->message, code, fmt, ap);
    return code;
}

int vfs_stage_fail(const vfs_stage *S, int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    format_message(S->message, code, fmt, ap);
    va_end(ap);
    return code;
}

void vfs_stage_clear_error(const vfs_stage *S)
{
    S->message[0] = '\0';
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

/* A read-back call's failure: it takes a const handle and sets its message all the same (one
 * handle is used by one thread at a time, vfslam.h, so the write is the caller's own, and the
 * arena the handle lives in is writable memory). */
int vfs_fail_read(const struct vfslam *slam, int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vfs_vfail((struct vfslam *)(uintptr_t)slam, code, fmt, ap);
    va_end(ap);
    return code;
}
