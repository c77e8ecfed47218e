/*
 * TUM trajectories (include/vfslam/io.h): "timestamp x y z qx qy qz qw", the format of the TUM
 * RGB-D benchmark that evo (evo_traj tum, evo_ape tum) and most SLAM evaluation scripts read.
 *
 * The plane embeds as z = 0 with the heading a rotation about z: q = (0, 0, sin(theta/2),
 * cos(theta/2)), theta in [-pi, pi) so that qw >= 0.  Reading accepts any 3-D pose and takes the
 * heading as the quaternion's yaw.  Every double is printed with %.17g, so timestamps and positions
 * read back bit-exact; the heading comes back to within a few units in the last place (it goes
 * through sin, cos and atan2).
 *
 * Only stdio: no heap besides what the C library gives its FILE.
 */
#include "vfslam/io.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TUM_FIELDS 8
#define TUM_LINE_MAX 1024 /* characters a pose line may hold, the newline included */

static const double k_pi = 3.14159265358979323846;

/* --- writing ------------------------------------------------------------------------------ */

int vfslam_write_poses_tum(const vfslam_t *slam, const char *path)
{
    uint32_t k, n;
    FILE *fp;
    int ok = 1;
    if (slam == NULL || path == NULL)
        return VFSLAM_ERR_INVALID_ARGUMENT;
    if ((fp = fopen(path, "w")) == NULL)
        return VFSLAM_ERR_IO;
    n = vfslam_node_count(slam);
    for (k = 0; ok && k < n; ++k) {
        int64_t id;
        double t, half;
        vfslam_pose p;
        if (vfslam_node_id(slam, k, &id) < 0 || vfslam_node_timestamp(slam, id, &t) < 0) {
            ok = 0;
            break;
        }
        if (vfslam_get_pose(slam, id, &p, NULL) < 0)
            continue; /* no pose yet: nothing to say about this node */
        if (p.theta >= k_pi || p.theta < -k_pi)
            p.theta = atan2(sin(p.theta), cos(p.theta));
        half = 0.5 * p.theta;
        ok = fprintf(fp, "%.17g %.17g %.17g 0 0 0 %.17g %.17g\n", t, p.x, p.y, sin(half),
                     cos(half)) > 0;
    }
    if (ferror(fp))
        ok = 0;
    if (fclose(fp) != 0)
        ok = 0;
    if (!ok) {
        (void)remove(path); /* no half-written trajectory for a later read */
        return VFSLAM_ERR_IO;
    }
    return VFSLAM_OK;
}

/* --- reading ------------------------------------------------------------------------------ */

double vfslam_tum_heading(double qx, double qy, double qz, double qw)
{
    /* yaw of the rotation (Z-Y-X Euler), in a form that does not need |q| = 1 */
    double theta = atan2(2.0 * (qw * qz + qx * qy), qw * qw + qx * qx - qy * qy - qz * qz);
    return theta >= k_pi ? -k_pi : theta; /* the library's [-pi, pi) */
}

typedef struct tum_reader {
    const char *path;
    vfslam_file_report *report;
    long line;
} tum_reader;

static int tum_fail(tum_reader *r, int code, const char *fmt, ...)
{
    va_list ap;
    size_t used;
    if (r->report != NULL) {
        r->report->error_line = r->line;
        used = (size_t)snprintf(r->report->message, sizeof r->report->message, "%s:%ld: ",
                                r->path, r->line);
        if (used < sizeof r->report->message) {
            va_start(ap, fmt);
            vsnprintf(r->report->message + used, sizeof r->report->message - used, fmt, ap);
            va_end(ap);
        }
    }
    return code;
}

/* Read one line into buf (NUL-terminated, newline and comment stripped).  Returns 1 for a line,
 * 0 at the end of the file, or a negative error.  A line longer than the buffer is an error,
 * unless what does not fit is part of a comment. */
static int read_line(tum_reader *r, FILE *fp, char *buf)
{
    size_t len = 0;
    int c, any = 0, in_comment = 0, overflow = 0;
    while ((c = getc(fp)) != EOF) {
        any = 1;
        if (c == '\n')
            break;
        if (c == '\0') {
            ++r->line;
            return tum_fail(r, VFSLAM_ERR_PARSE, "NUL byte");
        }
        if (c == '#')
            in_comment = 1;
        if (in_comment)
            continue;
        if (len + 1 < TUM_LINE_MAX)
            buf[len++] = (char)c;
        else
            overflow = 1;
    }
    if (ferror(fp))
        return tum_fail(r, VFSLAM_ERR_IO, "read error");
    if (!any)
        return 0;
    ++r->line;
    if (overflow)
        return tum_fail(r, VFSLAM_ERR_PARSE, "line longer than %d characters",
                        TUM_LINE_MAX - 1);
    buf[len] = '\0';
    return 1;
}

static int is_space(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
}

/* Parse "timestamp x y z qx qy qz qw"; 1 for a pose, 0 for a blank line, or a negative error. */
static int parse_pose(tum_reader *r, const char *s, vfslam_tum_pose *p)
{
    static const char *const names[TUM_FIELDS] = {"timestamp", "x", "y", "z",
                                                  "qx", "qy", "qz", "qw"};
    double v[TUM_FIELDS];
    int k = 0;
    for (;;) {
        const char *tok;
        char *end;
        int len;
        while (is_space(*s))
            ++s;
        if (*s == '\0')
            break;
        for (tok = s, len = 0; s[len] != '\0' && !is_space(s[len]); ++len)
            ;
        s += len;
        if (k == TUM_FIELDS)
            return tum_fail(r, VFSLAM_ERR_PARSE, "more than %d fields", TUM_FIELDS);
        v[k] = strtod(tok, &end);
        if (end != s)
            return tum_fail(r, VFSLAM_ERR_PARSE, "%s is not a number: %.*s", names[k],
                            len > 40 ? 40 : len, tok);
        if (!isfinite(v[k]))
            return tum_fail(r, VFSLAM_ERR_PARSE, "%s is not finite: %.*s", names[k],
                            len > 40 ? 40 : len, tok);
        ++k;
    }
    if (k == 0)
        return 0;
    if (k < TUM_FIELDS)
        return tum_fail(r, VFSLAM_ERR_PARSE, "%d fields, expected %d (timestamp x y z qx qy qz qw)",
                        k, TUM_FIELDS);
    if (v[4] == 0.0 && v[5] == 0.0 && v[6] == 0.0 && v[7] == 0.0)
        return tum_fail(r, VFSLAM_ERR_PARSE, "the quaternion is zero");
    p->timestamp = v[0];
    p->x = v[1];
    p->y = v[2];
    p->z = v[3];
    p->qx = v[4];
    p->qy = v[5];
    p->qz = v[6];
    p->qw = v[7];
    p->theta = vfslam_tum_heading(p->qx, p->qy, p->qz, p->qw);
    return 1;
}

int vfslam_read_tum(const char *path, vfslam_tum_pose *poses, size_t capacity, size_t *count,
                    vfslam_file_report *report)
{
    char buf[TUM_LINE_MAX];
    tum_reader r;
    FILE *fp;
    size_t n = 0;
    int rc = VFSLAM_OK;
    if (report != NULL)
        memset(report, 0, sizeof *report);
    if (count != NULL)
        *count = 0;
    if (path == NULL || count == NULL || (poses == NULL && capacity > 0))
        return VFSLAM_ERR_INVALID_ARGUMENT;
    r.path = path;
    r.report = report;
    r.line = 0;
    if ((fp = fopen(path, "r")) == NULL) {
        if (report != NULL)
            snprintf(report->message, sizeof report->message, "%s: cannot open: %s", path,
                     strerror(errno));
        return VFSLAM_ERR_IO;
    }
    for (;;) {
        vfslam_tum_pose p;
        int got = read_line(&r, fp, buf);
        if (got <= 0) {
            rc = got;
            break;
        }
        got = parse_pose(&r, buf, &p);
        if (got < 0) {
            rc = got;
            break;
        }
        if (got == 0)
            continue;
        if (n < capacity)
            poses[n] = p;
        ++n;
    }
    fclose(fp);
    if (rc < 0)
        return rc;
    *count = n;
    if (report != NULL)
        report->nodes = n > UINT32_MAX ? UINT32_MAX : (uint32_t)n;
    if (poses != NULL && n > capacity) {
        if (report != NULL)
            snprintf(report->message, sizeof report->message,
                     "%s: %lu poses, room for %lu", path, (unsigned long)n,
                     (unsigned long)capacity);
        return VFSLAM_ERR_CAPACITY;
    }
    return VFSLAM_OK;
}
