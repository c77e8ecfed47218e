/*
 * g2o / TORO pose-graph reader (include/vfslam/io.h).
 *
 * Three passes over one FILE: the first parses and checks every line and collects the node ids,
 * the second adds the edges in file order, the third the GPS fixes.  Re-reading costs a little
 * parsing time but keeps the heap to the id list, whatever the file's size.
 */
#define _POSIX_C_SOURCE 200809L /* getline */

#include "vfslam/io.h"

#include "core/internal.h"
#include "ingest/ingest.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The longest record is an edge: tag + 11 fields; one more slot detects extra fields. */
#define MAX_FIELDS 11
#define MAX_TOKENS (MAX_FIELDS + 2)

typedef enum line_kind {
    LINE_EMPTY,    /* blank or comment only */
    LINE_UNKNOWN,  /* a tag this reader does not know: skipped and counted */
    LINE_EDGE,     /* EDGE_SE2 or EDGE2 (information converted to g2o order) */
    LINE_VERTEX,   /* VERTEX_SE2 or VERTEX2 */
    LINE_GPS_FIX,
    LINE_GPS_LOCAL
} line_kind;

/* One parsed record.  Edge: id[0..1], v = dx dy dtheta I11 I12 I13 I22 I23 I33.
 * Vertex: id[0], v = x y theta.  GPS: id[0], v = lat lon std (or east north std). */
typedef struct record {
    line_kind kind;
    int64_t id[2];
    double v[9];
} record;

/* A node id and the first line that mentioned it (for messages about that node). */
typedef struct id_entry {
    int64_t id;
    long line;
} id_entry;

typedef struct id_list {
    id_entry *items;
    size_t count, capacity;
} id_list;

typedef struct reader {
    const char *path;
    FILE *fp;
    char *buf;        /* getline's buffer: any line length, no silent truncation */
    size_t buf_cap;
    long line;        /* 1-based number of the line in buf */
    vfslam_file_report *report;
} reader;

/* Layout of each known tag: fields after the tag, how many leading ones are ids, names. */
typedef struct tag_spec {
    const char *tag;
    line_kind kind;
    int fields;
    int ids;
    int toro;         /* EDGE2: information in TORO order I11 I12 I22 I33 I13 I23 */
    const char *names[MAX_FIELDS];
} tag_spec;

static const tag_spec k_tags[] = {
    {"EDGE_SE2", LINE_EDGE, 11, 2, 0,
     {"i", "j", "dx", "dy", "dtheta", "I11", "I12", "I13", "I22", "I23", "I33"}},
    {"EDGE2", LINE_EDGE, 11, 2, 1,
     {"i", "j", "dx", "dy", "dtheta", "I11", "I12", "I22", "I33", "I13", "I23"}},
    {"VERTEX_SE2", LINE_VERTEX, 4, 1, 0, {"id", "x", "y", "theta"}},
    {"VERTEX2", LINE_VERTEX, 4, 1, 0, {"id", "x", "y", "theta"}},
    {"GPS_FIX", LINE_GPS_FIX, 4, 1, 0, {"id", "latitude_deg", "longitude_deg", "std_m"}},
    {"GPS_LOCAL", LINE_GPS_LOCAL, 4, 1, 0, {"id", "east_m", "north_m", "std_m"}},
};
#define TAG_COUNT (sizeof k_tags / sizeof k_tags[0])

/* TORO position k of the information block -> g2o position: TORO I11 I12 I22 I33 I13 I23. */
static const int k_toro_to_g2o[6] = {0, 1, 3, 5, 2, 4};

/* --- messages --------------------------------------------------------------------------- */

/* vsnprintf into dst[cap] at *len, advancing *len but never past the terminator. */
static void append_v(char *dst, size_t cap, size_t *len, const char *fmt, va_list ap)
{
    int n;
    if (*len + 1 >= cap)
        return;
    n = vsnprintf(dst + *len, cap - *len, fmt, ap);
    if (n > 0)
        *len = (size_t)n < cap - *len ? *len + (size_t)n : cap - 1;
}

static void append(char *dst, size_t cap, size_t *len, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    append_v(dst, cap, len, fmt, ap);
    va_end(ap);
}

/* Write "path:line: reason" (line > 0) or "path: reason" into the report; return `code`.
 * A long path truncates the message, never overflows it. */
static int reader_fail(reader *r, long line, int code, const char *fmt, ...)
{
    char *msg = r->report->message;
    size_t cap = sizeof r->report->message, len = 0;
    va_list ap;
    msg[0] = '\0';
    if (line > 0)
        append(msg, cap, &len, "%s:%ld: ", r->path, line);
    else
        append(msg, cap, &len, "%s: ", r->path);
    va_start(ap, fmt);
    append_v(msg, cap, &len, fmt, ap);
    va_end(ap);
    r->report->error_line = line;
    return code;
}

/* A library call failed at `line`: "path:line: " + the handle's own message. */
static int reader_fail_call(reader *r, long line, int code, const vfslam_t *slam)
{
    const char *why = vfslam_last_error(slam);
    return reader_fail(r, line, code, "%s", why[0] != '\0' ? why : vfslam_strerror(code));
}

/* --- lines and fields ------------------------------------------------------------------- */

/* Read the next line into r->buf; 1 on a line, 0 at end of file, < 0 on error. */
static int reader_next(reader *r)
{
    ssize_t n;
    errno = 0;
    n = getline(&r->buf, &r->buf_cap, r->fp);
    if (n < 0) {
        if (ferror(r->fp))
            return reader_fail(r, r->line + 1, VFSLAM_ERR_IO, "read error: %s", strerror(errno));
        if (errno == ENOMEM)
            return reader_fail(r, r->line + 1, VFSLAM_ERR_OUT_OF_MEMORY, "line too long");
        return 0;
    }
    ++r->line;
    /* A NUL inside the line would end it early as a C string: refuse rather than truncate. */
    if (memchr(r->buf, '\0', (size_t)n) != NULL)
        return reader_fail(r, r->line, VFSLAM_ERR_PARSE, "NUL byte in line");
    return 1;
}

static int is_space(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

/* Split `s` in place at whitespace, stopping at '#'; at most `max` tokens (then returns max). */
static int tokenize(char *s, char **tok, int max)
{
    int n = 0;
    char *hash = strchr(s, '#');
    if (hash != NULL)
        *hash = '\0';
    for (;;) {
        while (is_space(*s))
            ++s;
        if (*s == '\0' || n == max)
            return n;
        tok[n++] = s;
        while (*s != '\0' && !is_space(*s))
            ++s;
        if (*s != '\0')
            *s++ = '\0';
    }
}

/* long long is at least 64 bits; only a wider one needs the range test. */
static int fits_int64(long long v)
{
#if LLONG_MAX > INT64_MAX
    return v >= INT64_MIN && v <= INT64_MAX;
#else
    (void)v;
    return 1;
#endif
}

/* A whole-token integer id. */
static int parse_id(reader *r, const char *tag, const char *name, const char *tok, int64_t *out)
{
    char *end;
    long long v;
    errno = 0;
    v = strtoll(tok, &end, 10);
    if (end == tok || *end != '\0')
        return reader_fail(r, r->line, VFSLAM_ERR_PARSE, "%s %s: '%s' is not an integer", tag, name,
                           tok);
    if (errno == ERANGE || !fits_int64(v))
        return reader_fail(r, r->line, VFSLAM_ERR_PARSE, "%s %s: '%s' is out of int64 range", tag,
                           name, tok);
    *out = (int64_t)v;
    return VFSLAM_OK;
}

/* A whole-token finite double (underflow to a subnormal or zero is accepted). */
static int parse_real(reader *r, const char *tag, const char *name, const char *tok,
                      double *out)
{
    char *end;
    double v;
    errno = 0;
    v = strtod(tok, &end);
    if (end == tok || *end != '\0')
        return reader_fail(r, r->line, VFSLAM_ERR_PARSE, "%s %s: '%s' is not a number", tag, name,
                           tok);
    if (errno == ERANGE && isinf(v))
        return reader_fail(r, r->line, VFSLAM_ERR_PARSE, "%s %s: '%s' is out of double range", tag,
                           name, tok);
    if (!isfinite(v))
        return reader_fail(r, r->line, VFSLAM_ERR_PARSE, "%s %s: '%s' is not finite", tag, name,
                           tok);
    *out = v;
    return VFSLAM_OK;
}

static const tag_spec *find_tag(const char *tag)
{
    size_t k;
    for (k = 0; k < TAG_COUNT; ++k)
        if (strcmp(tag, k_tags[k].tag) == 0)
            return &k_tags[k];
    return NULL;
}

#define KIND_BIT(kind) (1u << (kind))
#define ALL_KINDS 0xffffu

/* Parse the line in r->buf into `rec`: its kind always, its fields only for the kinds in `want`
 * (the later passes skip the families they do not add; the first pass checked every line). */
static int parse_line(reader *r, record *rec, unsigned want)
{
    char *tok[MAX_TOKENS];
    const tag_spec *spec;
    int n = tokenize(r->buf, tok, MAX_TOKENS);
    int f, rc;
    double raw[MAX_FIELDS];

    if (n == 0) {
        rec->kind = LINE_EMPTY;
        return VFSLAM_OK;
    }
    spec = find_tag(tok[0]);
    if (spec == NULL) {
        rec->kind = LINE_UNKNOWN;
        return VFSLAM_OK;
    }
    rec->kind = spec->kind;
    if ((want & KIND_BIT(spec->kind)) == 0)
        return VFSLAM_OK;
    if (n - 1 != spec->fields)
        return reader_fail(r, r->line, VFSLAM_ERR_PARSE, "%s needs %d fields, found %s%d",
                           spec->tag, spec->fields, n == MAX_TOKENS ? "more than " : "",
                           n == MAX_TOKENS ? n - 2 : n - 1);
    for (f = 0; f < spec->ids; ++f) {
        rc = parse_id(r, spec->tag, spec->names[f], tok[1 + f], &rec->id[f]);
        if (rc < 0)
            return rc;
    }
    for (f = spec->ids; f < spec->fields; ++f) {
        rc = parse_real(r, spec->tag, spec->names[f], tok[1 + f], &raw[f]);
        if (rc < 0)
            return rc;
    }
    for (f = spec->ids; f < spec->fields; ++f)
        rec->v[f - spec->ids] = raw[f];
    if (spec->toro)
        for (f = 0; f < 6; ++f)
            rec->v[3 + k_toro_to_g2o[f]] = raw[5 + f];
    return VFSLAM_OK;
}

/* --- the id list ------------------------------------------------------------------------ */

static int ids_push(reader *r, id_list *ids, int64_t id)
{
    if (ids->count == ids->capacity) {
        size_t cap = ids->capacity != 0 ? 2 * ids->capacity : 1024;
        id_entry *grown;
        if (cap > (size_t)-1 / sizeof *grown)
            return reader_fail(r, r->line, VFSLAM_ERR_OUT_OF_MEMORY, "too many node ids");
        grown = realloc(ids->items, cap * sizeof *grown);
        if (grown == NULL)
            return reader_fail(r, r->line, VFSLAM_ERR_OUT_OF_MEMORY, "out of memory for node ids");
        ids->items = grown;
        ids->capacity = cap;
    }
    ids->items[ids->count].id = id;
    ids->items[ids->count].line = r->line;
    ++ids->count;
    return VFSLAM_OK;
}

/* Ascending id, then first line: after sorting, the first of a run is where the id appeared. */
static int id_entry_cmp(const void *a, const void *b)
{
    const id_entry *x = a, *y = b;
    if (x->id != y->id)
        return x->id < y->id ? -1 : 1;
    return (x->line > y->line) - (x->line < y->line);
}

/* Sort and drop repeats, keeping each id's first line. */
static void ids_unique(id_list *ids)
{
    size_t k, m = 0;
    if (ids->count == 0)
        return;
    qsort(ids->items, ids->count, sizeof *ids->items, id_entry_cmp);
    for (k = 1; k < ids->count; ++k)
        if (ids->items[k].id != ids->items[m].id)
            ids->items[++m] = ids->items[k];
    ids->count = m + 1;
}

/* --- passes ----------------------------------------------------------------------------- */

static int count_up(reader *r, uint32_t *counter, const char *what)
{
    if (*counter == UINT32_MAX)
        return reader_fail(r, r->line, VFSLAM_ERR_PARSE, "more than %lu %s",
                           (unsigned long)UINT32_MAX, what);
    ++*counter;
    return VFSLAM_OK;
}

/* Pass 1: check every line, count what the file holds and collect its node ids. */
static int pass_scan(reader *r, id_list *ids)
{
    record rec;
    int rc;
    vfslam_file_report *rep = r->report;
    while ((rc = reader_next(r)) > 0) {
        rc = parse_line(r, &rec, ALL_KINDS);
        if (rc < 0)
            return rc;
        switch (rec.kind) {
        case LINE_EMPTY:
            break;
        case LINE_UNKNOWN:
            rc = count_up(r, &rep->skipped_lines, "skipped lines");
            break;
        case LINE_EDGE:
            rc = count_up(r, &rep->edges, "edges");
            if (rc == VFSLAM_OK)
                rc = ids_push(r, ids, rec.id[0]);
            if (rc == VFSLAM_OK)
                rc = ids_push(r, ids, rec.id[1]);
            break;
        case LINE_VERTEX:
            rc = count_up(r, &rep->vertices, "vertices");
            if (rc == VFSLAM_OK)
                rc = ids_push(r, ids, rec.id[0]);
            break;
        case LINE_GPS_FIX:
        case LINE_GPS_LOCAL:
            rc = count_up(r, &rep->gps_fixes, "GPS fixes");
            break;
        }
        if (rc < 0)
            return rc;
    }
    if (rc < 0)
        return rc;
    ids_unique(ids);
    if (ids->count > UINT32_MAX)
        return reader_fail(r, 0, VFSLAM_ERR_PARSE, "more than %lu node ids",
                           (unsigned long)UINT32_MAX);
    rep->nodes = (uint32_t)ids->count;
    return VFSLAM_OK;
}

/* Back to the first line for the next pass. */
static int reader_rewind(reader *r)
{
    if (fseek(r->fp, 0L, SEEK_SET) != 0)
        return reader_fail(r, 0, VFSLAM_ERR_IO, "cannot re-read (not a regular file?): %s",
                           strerror(errno));
    clearerr(r->fp);
    r->line = 0;
    return VFSLAM_OK;
}

/* |i - j| == 1 without overflowing int64. */
static int ids_adjacent(int64_t i, int64_t j)
{
    return (i < INT64_MAX && i + 1 == j) || (j < INT64_MAX && j + 1 == i);
}

static int add_edge_record(reader *r, vfslam_t *slam, const record *rec)
{
    vfslam_edge e;
    int k, rc;
    e.from_id = rec->id[0];
    e.to_id = rec->id[1];
    e.dx = rec->v[0];
    e.dy = rec->v[1];
    e.dtheta = rec->v[2];
    for (k = 0; k < 6; ++k)
        e.information[k] = rec->v[3 + k];
    e.sensor = ids_adjacent(e.from_id, e.to_id) ? VFSLAM_SENSOR_ODOMETRY
                                                : VFSLAM_SENSOR_LOOP_CLOSURE;
    rc = vfslam_add_edge(slam, &e);
    return rc < 0 ? reader_fail_call(r, r->line, rc, slam) : VFSLAM_OK;
}

static int add_gps_record(reader *r, vfslam_t *slam, const record *rec)
{
    int rc = rec->kind == LINE_GPS_FIX
                 ? vfslam_add_gps(slam, rec->id[0], rec->v[0], rec->v[1], rec->v[2])
                 : vfslam_add_gps_local(slam, rec->id[0], rec->v[0], rec->v[1], rec->v[2]);
    return rc < 0 ? reader_fail_call(r, r->line, rc, slam) : VFSLAM_OK;
}

/* Passes 2 and 3: add every record of one family (edges or GPS) in file order. */
static int pass_add(reader *r, vfslam_t *slam, int want_gps)
{
    unsigned want = want_gps ? KIND_BIT(LINE_GPS_FIX) | KIND_BIT(LINE_GPS_LOCAL)
                             : KIND_BIT(LINE_EDGE);
    record rec;
    int rc;
    while ((rc = reader_next(r)) > 0) {
        rc = parse_line(r, &rec, want);
        if (rc < 0)
            return rc;
        if (!want_gps && rec.kind == LINE_EDGE)
            rc = add_edge_record(r, slam, &rec);
        else if (want_gps && (rec.kind == LINE_GPS_FIX || rec.kind == LINE_GPS_LOCAL))
            rc = add_gps_record(r, slam, &rec);
        if (rc < 0)
            return rc;
    }
    return rc;
}

/* Ids the handle does not hold yet become keyframes, ascending (the smallest is the gauge). */
static int add_nodes(reader *r, vfslam_t *slam, const id_list *ids)
{
    size_t k;
    for (k = 0; k < ids->count; ++k) {
        int rc;
        if (vfs_find_node(slam, ids->items[k].id) != VFS_NO_INDEX)
            continue;
        /* g2o and TORO carry no time: the id stands in, so trajectory tools (TUM, evo) can match
         * poses by timestamp */
        rc = vfslam_add_keyframe(slam, ids->items[k].id, (double)ids->items[k].id);
        if (rc < 0)
            return reader_fail_call(r, ids->items[k].line, rc, slam);
    }
    return VFSLAM_OK;
}

/* --- entry points ----------------------------------------------------------------------- */

static int reader_open(reader *r, const char *path, vfslam_file_report *report)
{
    memset(report, 0, sizeof *report);
    memset(r, 0, sizeof *r);
    r->path = path;
    r->report = report;
    r->fp = fopen(path, "rb"); /* binary: CRLF is handled as whitespace, not translated */
    if (r->fp == NULL)
        return reader_fail(r, 0, VFSLAM_ERR_IO, "cannot open: %s", strerror(errno));
    return VFSLAM_OK;
}

static void reader_close(reader *r, id_list *ids)
{
    if (r->fp != NULL)
        (void)fclose(r->fp);
    free(r->buf);
    free(ids->items);
    r->fp = NULL;
    r->buf = NULL;
    ids->items = NULL;
}

int vfslam_file_scan(const char *path, vfslam_limits *limits, vfslam_file_report *report)
{
    vfslam_file_report local;
    reader r;
    id_list ids = {NULL, 0, 0};
    int rc;

    if (report == NULL)
        report = &local;
    if (path == NULL || limits == NULL) {
        memset(report, 0, sizeof *report);
        (void)snprintf(report->message, sizeof report->message, "vfslam_file_scan: %s",
                       path == NULL ? "path is NULL" : "limits is NULL");
        return VFSLAM_ERR_INVALID_ARGUMENT;
    }
    rc = reader_open(&r, path, report);
    if (rc == VFSLAM_OK)
        rc = pass_scan(&r, &ids);
    reader_close(&r, &ids);
    if (rc < 0)
        return rc;
    limits->max_nodes = report->nodes > 0 ? report->nodes : 1;
    limits->max_edges = report->edges > 0 ? report->edges : 1;
    limits->max_gps_fixes = report->gps_fixes;
    limits->max_outlier_paths = 0;      /* the §6 defaults: the file does not say */
    limits->max_outlier_path_edges = 0;
    return VFSLAM_OK;
}

int vfslam_file_load(vfslam_t *slam, const char *path, vfslam_file_report *report)
{
    vfslam_file_report local;
    vfs_checkpoint cp;
    reader r;
    id_list ids = {NULL, 0, 0};
    int rc;

    if (report == NULL)
        report = &local;
    if (slam == NULL || slam->magic != VFS_MAGIC || path == NULL) {
        memset(report, 0, sizeof *report);
        (void)snprintf(report->message, sizeof report->message, "vfslam_file_load: %s",
                       slam == NULL ? "slam is NULL" : slam->magic != VFS_MAGIC ? "slam is not an initialised handle" : "path is NULL");
        if (slam != NULL && slam->magic == VFS_MAGIC)
            (void)vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT, "%s", report->message);
        return VFSLAM_ERR_INVALID_ARGUMENT;
    }
    vfs_checkpoint_take(slam, &cp);
    rc = reader_open(&r, path, report);
    if (rc == VFSLAM_OK)
        rc = pass_scan(&r, &ids);
    if (rc == VFSLAM_OK)
        rc = add_nodes(&r, slam, &ids);
    if (rc == VFSLAM_OK && report->edges > 0 && (rc = reader_rewind(&r)) == VFSLAM_OK)
        rc = pass_add(&r, slam, 0);
    if (rc == VFSLAM_OK && report->gps_fixes > 0 && (rc = reader_rewind(&r)) == VFSLAM_OK)
        rc = pass_add(&r, slam, 1);
    reader_close(&r, &ids);
    if (rc < 0) {
        /* All or nothing: drop whatever this load added, then say why on the handle too. */
        vfs_checkpoint_restore(slam, &cp);
        return vfs_fail(slam, rc, "%s", report->message);
    }
    vfs_clear_error(slam);
    return VFSLAM_OK;
}
