/*
 * vfslam-stream: a robot loop over a recorded pose graph.
 *
 *   vfslam-stream FILE.g2o [-o OUT.g2o] [--stats]
 *                 [--policy on-demand|every-n|loop-closure|budget] [--every N] [--budget-ms X]
 *                 [--outliers keep|reject] [--check]
 *
 * The file is read up front (not timed) and then replayed through the public streaming API the way
 * a robot would produce it: keyframes in ascending id order (the first is the gauge), each edge
 * released right after the newer of its two keyframes, GPS_FIX / GPS_LOCAL lines right after their
 * keyframe's edges.  After every keyframe the loop calls vfslam_update(), which solves when the
 * configured policy says so (include/vfslam/vfslam.h, DESIGN.md "Streaming").  At the end one
 * vfslam_solve() (from scratch, no warm start) gives the poses written with -o; a fresh handle
 * loaded with vfslam_file_load() and solved in one batch gives the reference chi2.
 *
 * The file is first checked and counted by vfslam_file_scan() (which sizes the arena); the replay
 * order needs the lines themselves, so a small reader here keeps them (vfslam_file_load() adds all
 * keyframes before any edge, which is not a stream).
 *
 * Timing: CLOCK_MONOTONIC around every step (the add_* calls of one keyframe + vfslam_update;
 * total_ms is their sum, ms_per_keyframe = total_ms / keyframes; cpu_ms_per_keyframe the same with
 * CLOCK_PROCESS_CPUTIME_ID, for loaded machines) and around every
 * vfslam_update() that solved ("solve latency").  "Loop-closure latency" runs from just before a
 * keyframe's first loop-closure edge is added to the end of the first update that solved with it:
 * the time until corrected poses are readable (a replay has no sensor waits, so under every-n it
 * counts only the processing of the keyframes in between).  A loop closure is what the library
 * counts as one: sensor LOOP_CLOSURE (the g2o convention: |i - j| != 1) or an edge that is not
 * between consecutive keyframes.  The heap meter linked in measures each solve's heap peak.
 *
 * --check feeds a twin handle (policy on-demand) the same stream and, after every update that
 * solved, solves it from scratch: the JSON then says how far the streaming solves' chi2 ever was
 * above the batch chi2 of the same graph at the same moment (outside the timed steps; slow).
 *
 * Exit status: 0 done, 1 a file or library error, 2 a bad command line.
 */
#define _POSIX_C_SOURCE 200809L /* clock_gettime, getline */

#include "vfslam/io.h"
#include "vfslam/vfslam.h"

#include "heap_meter.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* --- command line ------------------------------------------------------------------------- */

typedef struct options {
    const char *input;
    const char *output;
    int stats;
    int check;
    vfslam_policy policy;
    vfslam_outlier_mode outliers;
    unsigned long every_n;
    double budget_ms;
} options;

static const char *const k_policies[] = {"on-demand", "every-n", "loop-closure", "budget"};
static const char *const k_outliers[] = {"keep", "reject"};

static void usage(FILE *out)
{
    fprintf(out,
            "usage: vfslam-stream FILE.g2o [-o OUT.g2o] [--stats] [--check]\n"
            "                     [--policy on-demand|every-n|loop-closure|budget] [--every N]\n"
            "                     [--budget-ms X] [--outliers keep|reject]\n"
            "  --policy P     when vfslam_update() solves (default loop-closure)\n"
            "  --every N      every-n: solve every N keyframes (default 10)\n"
            "  --budget-ms X  budget: cap on the Gauss-Newton polish per solve (default 20)\n"
            "  --outliers M   config.outliers: keep every edge, or reject (the library default)\n"
            "  -o OUT.g2o     write the poses (VERTEX_SE2) after a final vfslam_solve()\n"
            "  --stats        print one JSON line of figures to stdout\n"
            "  --check        also solve a twin handle from scratch at every update solve and\n"
            "                 report the worst streaming/batch chi2 ratio (not timed; slow)\n");
}

static int lookup(const char *s, const char *const *names, int count)
{
    int k;
    for (k = 0; s != NULL && k < count; ++k)
        if (strcmp(s, names[k]) == 0) return k;
    return -1;
}

static int parse_args(int argc, char **argv, options *o)
{
    int i, k;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        char *end = NULL;
        if (strcmp(a, "--stats") == 0) {
            o->stats = 1;
        } else if (strcmp(a, "--check") == 0) {
            o->check = 1;
        } else if (strcmp(a, "-h") == 0 || strcmp(a, "--help") == 0) {
            usage(stdout);
            exit(0);
        } else if (strcmp(a, "-o") == 0 && v != NULL) {
            o->output = v;
            ++i;
        } else if (strcmp(a, "--policy") == 0 && (k = lookup(v, k_policies, 4)) >= 0) {
            o->policy = (vfslam_policy)k;
            ++i;
        } else if (strcmp(a, "--outliers") == 0 && (k = lookup(v, k_outliers, 2)) >= 0) {
            o->outliers = (vfslam_outlier_mode)k;
            ++i;
        } else if (strcmp(a, "--every") == 0 && v != NULL && v[0] >= '0' && v[0] <= '9' &&
                   (errno = 0, o->every_n = strtoul(v, &end, 10), errno == 0) && *end == '\0' &&
                   o->every_n >= 1 && o->every_n <= 0xffffffffUL) {
            ++i;
        } else if (strcmp(a, "--budget-ms") == 0 && v != NULL &&
                   (o->budget_ms = strtod(v, &end), end != v) && *end == '\0' &&
                   isfinite(o->budget_ms) && o->budget_ms > 0.0) {
            ++i;
        } else if (a[0] == '-' && a[1] != '\0') {
            fprintf(stderr, "vfslam-stream: bad option or value: %s%s%s\n", a, v ? " " : "",
                    v ? v : "");
            return 0;
        } else if (o->input == NULL) {
            o->input = a;
        } else {
            fprintf(stderr, "vfslam-stream: more than one FILE: %s\n", a);
            return 0;
        }
    }
    if (o->input == NULL) {
        fprintf(stderr, "vfslam-stream: FILE is required\n");
        return 0;
    }
    return 1;
}

/* --- the file, kept in memory for the replay ------------------------------------------------ */

typedef struct gps_line {
    int64_t node;
    int local; /* GPS_LOCAL: east/north metres; GPS_FIX: latitude/longitude degrees */
    double a, b, std_m;
} gps_line;

typedef struct recording {
    uint32_t n_ids, n_edges, n_gps;
    int64_t *ids;        /* every node id, ascending: the keyframe order */
    vfslam_edge *edges;  /* in release order (stable: file order within a keyframe) */
    uint32_t *edge_at;   /* edges released after keyframe k: [edge_at[k], edge_at[k + 1]) */
    gps_line *gps;       /* in release order */
    uint32_t *gps_at;
} recording;

static void recording_free(recording *r)
{
    free(r->ids);
    free(r->edges);
    free(r->edge_at);
    free(r->gps);
    free(r->gps_at);
    memset(r, 0, sizeof *r);
}

static int cmp_i64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

/* Position of `id` in the sorted id list (it is there: every id was collected). */
static uint32_t id_pos(const recording *r, int64_t id)
{
    uint32_t lo = 0, hi = r->n_ids;
    while (hi - lo > 1) {
        uint32_t mid = lo + (hi - lo) / 2;
        if (r->ids[mid] <= id) lo = mid; else hi = mid;
    }
    return lo;
}


/* Split a line (comment already cut) into its tag and up to `max` fields; returns the field count,
 * or max + 1 when there are more. */
static int split(char *line, char **tok, int max)
{
    int n = 0;
    char *save = NULL, *t;
    for (t = strtok_r(line, " \t\r\n", &save); t != NULL; t = strtok_r(NULL, " \t\r\n", &save)) {
        if (n > max) return max + 1;
        tok[n++] = t;
    }
    return n - 1; /* tok[0] is the tag */
}

static int parse_id(const char *s, int64_t *id)
{
    char *end;
    long long v;
    errno = 0;
    v = strtoll(s, &end, 10);
    if (errno != 0 || end == s || *end != '\0') return 0;
    *id = (int64_t)v;
    return 1;
}

static int parse_num(const char *s, double *x)
{
    char *end;
    *x = strtod(s, &end);
    return end != s && *end == '\0' && isfinite(*x);
}

/* Keep the lines vfslam_file_scan() has checked: ids, edges and fixes in file order. */
static int read_lines(const char *path, const vfslam_limits *lim, int64_t *raw_ids,
                      size_t raw_cap, uint32_t *n_raw, vfslam_edge *edges, uint32_t *ne,
                      gps_line *gps, uint32_t *ng)
{
    FILE *f = fopen(path, "r");
    char *line = NULL, *tok[13];
    size_t cap = 0;
    long lineno = 0;
    int rc = VFSLAM_OK, k;
    if (f == NULL) {
        fprintf(stderr, "vfslam-stream: %s: %s\n", path, strerror(errno));
        return VFSLAM_ERR_IO;
    }
    *n_raw = *ne = *ng = 0;
    while (rc == VFSLAM_OK && getline(&line, &cap, f) != -1) {
        char *hash = strchr(line, '#');
        int nf, ok = 1;
        double v[11];
        ++lineno;
        if (hash) *hash = '\0';
        nf = split(line, tok, 12);
        if (nf < 0) continue; /* blank */
        if (strcmp(tok[0], "VERTEX_SE2") == 0 || strcmp(tok[0], "VERTEX2") == 0) {
            ok = nf == 4 && *n_raw < raw_cap && parse_id(tok[1], &raw_ids[*n_raw]);
            if (ok) ++*n_raw;
        } else if (strcmp(tok[0], "EDGE_SE2") == 0 || strcmp(tok[0], "EDGE2") == 0) {
            vfslam_edge *e = &edges[*ne];
            ok = nf == 11 && *ne < lim->max_edges && *n_raw + 2 <= raw_cap &&
                 parse_id(tok[1], &e->from_id) && parse_id(tok[2], &e->to_id);
            for (k = 0; ok && k < 9; ++k) ok = parse_num(tok[3 + k], &v[k]);
            if (ok) {
                e->dx = v[0];
                e->dy = v[1];
                e->dtheta = v[2];
                if (tok[0][4] == '_') { /* g2o: I11 I12 I13 I22 I23 I33 */
                    for (k = 0; k < 6; ++k) e->information[k] = v[3 + k];
                } else {                /* TORO: I11 I12 I22 I33 I13 I23 */
                    e->information[0] = v[3];
                    e->information[1] = v[4];
                    e->information[2] = v[7];
                    e->information[3] = v[5];
                    e->information[4] = v[8];
                    e->information[5] = v[6];
                }
                /* io.h's convention for files */
                e->sensor = (e->to_id - e->from_id == 1 || e->from_id - e->to_id == 1)
                                ? VFSLAM_SENSOR_ODOMETRY
                                : VFSLAM_SENSOR_LOOP_CLOSURE;
                raw_ids[(*n_raw)++] = e->from_id;
                raw_ids[(*n_raw)++] = e->to_id;
                ++*ne;
            }
        } else if (strcmp(tok[0], "GPS_FIX") == 0 || strcmp(tok[0], "GPS_LOCAL") == 0) {
            gps_line *g = &gps[*ng];
            ok = nf == 4 && *ng < lim->max_gps_fixes && parse_id(tok[1], &g->node) &&
                 parse_num(tok[2], &g->a) && parse_num(tok[3], &g->b) &&
                 parse_num(tok[4], &g->std_m);
            g->local = tok[0][4] == 'L';
            if (ok) ++*ng;
        }
        if (!ok) {
            fprintf(stderr, "vfslam-stream: %s:%ld: malformed line\n", path, lineno);
            rc = VFSLAM_ERR_PARSE;
        }
    }
    free(line);
    fclose(f);
    return rc;
}

/* The replay order: keyframes ascending, each edge after the newer of its keyframes, each fix
 * after its keyframe's edges. */
static int read_recording(const char *path, const vfslam_limits *lim, uint32_t vertex_lines,
                          recording *r)
{
    size_t raw_cap = (size_t)vertex_lines + 2 * (size_t)lim->max_edges + 1;
    int64_t *raw = malloc(sizeof(int64_t) * raw_cap);
    vfslam_edge *edges = malloc(sizeof(vfslam_edge) * (lim->max_edges + 1u));
    gps_line *gps = malloc(sizeof(gps_line) * (lim->max_gps_fixes + 1u));
    uint32_t n_raw = 0, ne = 0, ng = 0, k, *rel = NULL, *cursor = NULL;
    int rc = VFSLAM_ERR_OUT_OF_MEMORY;

    memset(r, 0, sizeof *r);
    if (!raw || !edges || !gps) goto done;
    rc = read_lines(path, lim, raw, raw_cap, &n_raw, edges, &ne, gps, &ng);
    if (rc != VFSLAM_OK) goto done;
    rc = VFSLAM_ERR_OUT_OF_MEMORY;
    qsort(raw, n_raw, sizeof *raw, cmp_i64);
    for (k = 0; k < n_raw; ++k)
        if (r->n_ids == 0 || raw[k] != raw[r->n_ids - 1]) raw[r->n_ids++] = raw[k];
    r->ids = raw;
    raw = NULL;
    r->n_edges = ne;
    r->n_gps = ng;
    r->edges = malloc(sizeof(vfslam_edge) * (ne + 1u));
    r->gps = malloc(sizeof(gps_line) * (ng + 1u));
    r->edge_at = calloc(r->n_ids + 1u, sizeof(uint32_t));
    r->gps_at = calloc(r->n_ids + 1u, sizeof(uint32_t));
    rel = malloc(sizeof(uint32_t) * ((ne > ng ? ne : ng) + 1u));
    cursor = malloc(sizeof(uint32_t) * (r->n_ids + 1u));
    if (!r->edges || !r->gps || !r->edge_at || !r->gps_at || !rel || !cursor) goto done;

    /* counting sort of the edges by release keyframe, stable */
    for (k = 0; k < ne; ++k) {
        uint32_t a = id_pos(r, edges[k].from_id), b = id_pos(r, edges[k].to_id);
        rel[k] = a > b ? a : b;
        r->edge_at[rel[k] + 1]++;
    }
    for (k = 0; k < r->n_ids; ++k) r->edge_at[k + 1] += r->edge_at[k];
    memcpy(cursor, r->edge_at, sizeof(uint32_t) * r->n_ids);
    for (k = 0; k < ne; ++k) r->edges[cursor[rel[k]]++] = edges[k];

    /* fixes by their keyframe */
    for (k = 0; k < ng; ++k) {
        if (r->n_ids == 0 || r->ids[id_pos(r, gps[k].node)] != gps[k].node) {
            fprintf(stderr, "vfslam-stream: %s: GPS fix on %lld, a node no edge or vertex names\n",
                    path, (long long)gps[k].node);
            rc = VFSLAM_ERR_UNKNOWN_NODE;
            goto done;
        }
        rel[k] = id_pos(r, gps[k].node);
        r->gps_at[rel[k] + 1]++;
    }
    for (k = 0; k < r->n_ids; ++k) r->gps_at[k + 1] += r->gps_at[k];
    memcpy(cursor, r->gps_at, sizeof(uint32_t) * r->n_ids);
    for (k = 0; k < ng; ++k) r->gps[cursor[rel[k]]++] = gps[k];
    rc = VFSLAM_OK;
done:
    free(raw);
    free(edges);
    free(gps);
    free(rel);
    free(cursor);
    if (rc != VFSLAM_OK) recording_free(r);
    return rc;
}

/* --- figures ------------------------------------------------------------------------------ */

static double now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec * 1e-6;
}

/* CPU time of this process: on a loaded machine, less noisy than wall time */
static double cpu_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec * 1e-6;
}

typedef struct series {
    double *v;
    size_t n, cap;
} series;

static int series_push(series *s, double x)
{
    if (s->n == s->cap) {
        size_t cap = s->cap ? 2 * s->cap : 256;
        double *v = realloc(s->v, sizeof(double) * cap);
        if (!v) return 0;
        s->v = v;
        s->cap = cap;
    }
    s->v[s->n++] = x;
    return 1;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Nearest-rank percentile (q in (0, 1]) of a sorted series; NAN when empty. */
static double percentile(const series *s, double q)
{
    size_t rank;
    if (s->n == 0) return NAN;
    rank = (size_t)ceil(q * (double)s->n);
    if (rank < 1) rank = 1;
    return s->v[rank - 1];
}

static double series_sum(const series *s)
{
    double t = 0.0;
    size_t k;
    for (k = 0; k < s->n; ++k) t += s->v[k];
    return t;
}

static void json_number(const char *key, double v, int digits)
{
    if (isfinite(v))
        printf(",\"%s\":%.*g", key, digits, v);
    else
        printf(",\"%s\":null", key);
}

static void json_series(const char *key, series *s)
{
    if (s->n > 0) qsort(s->v, s->n, sizeof(double), cmp_double);
    printf(",\"%s\":{\"count\":%lu", key, (unsigned long)s->n);
    json_number("p50_ms", percentile(s, 0.50), 6);
    json_number("p99_ms", percentile(s, 0.99), 6);
    json_number("max_ms", s->n ? s->v[s->n - 1] : NAN, 6);
    json_number("mean_ms", s->n ? series_sum(s) / (double)s->n : NAN, 6);
    printf("}");
}

/* A JSON string literal. */
static void json_quoted(const char *s)
{
    putchar('"');
    for (; *s != '\0'; ++s) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\') printf("\\%c", c);
        else if (c < 0x20) printf("\\u%04x", c);
        else putchar(c);
    }
    putchar('"');
}

static void json_string(const char *key, const char *s)
{
    printf(",\"%s\":", key);
    json_quoted(s);
}

/* --- the robot loop ----------------------------------------------------------------------- */

typedef struct replay {
    uint32_t closures, closure_keyframes, solves, failed_solves, warm_starts, without_pose;
    uint32_t gn_iterations;
    double total_ms;  /* sum of the steps: every add_* call and every vfslam_update() */
    double loop_ms;   /* wall time of the whole loop (bookkeeping and --check included) */
    double cpu_total_ms; /* CPU time of the steps */
    double update_ms, last_solve_chi2, ms_linear, ms_polish, ms_outliers;
    uint32_t last_solve_rejected;
    double max_linear, max_polish;  /* the slowest linear stage and polish of one solve */
    uint32_t polish_over_budget;    /* solves whose polish took longer than config.policy_budget_ms */
    double budget_ms;
    size_t heap_peak_max;
    series step, solve, closure, warm, cold;
    char last_message[256];
    /* --check: a second handle fed the same stream and solved from scratch at every update solve */
    vfslam_t *check;
    series check_ms;
    double worst_ratio;          /* max over solves of streaming chi2 / batch chi2 */
    int64_t worst_keyframe;
    uint32_t worse_solves;       /* solves whose chi2 exceeds the batch one by more than 1e-6 */
} replay;


static int is_closure(const vfslam_t *slam, const vfslam_edge *e)
{
    uint32_t a, b;
    if (e->sensor == VFSLAM_SENSOR_LOOP_CLOSURE) return 1;
    if (vfslam_node_index(slam, e->from_id, &a) != VFSLAM_OK ||
        vfslam_node_index(slam, e->to_id, &b) != VFSLAM_OK)
        return 0;
    return !(a + 1 == b || b + 1 == a);
}

/* Keyframe k, then the edges it releases, then its fixes; *closure_at (if given and still < 0)
 * gets the time just before the first loop closure is added. */
static int feed_keyframe(vfslam_t *slam, const recording *r, uint32_t k, double *closure_at,
                         uint32_t *closures)
{
    uint32_t j;
    int rc = vfslam_add_keyframe(slam, r->ids[k], 0.1 * (double)k);
    if (rc != VFSLAM_OK) return rc;
    for (j = r->edge_at[k]; j < r->edge_at[k + 1]; ++j) {
        const vfslam_edge *e = &r->edges[j];
        if (is_closure(slam, e)) {
            if (closure_at && *closure_at < 0.0) *closure_at = now_ms();
            if (closures) ++*closures;
        }
        rc = vfslam_add_edge(slam, e);
        if (rc != VFSLAM_OK) return rc;
    }
    for (j = r->gps_at[k]; j < r->gps_at[k + 1]; ++j) {
        const gps_line *g = &r->gps[j];
        rc = g->local ? vfslam_add_gps_local(slam, g->node, g->a, g->b, g->std_m)
                      : vfslam_add_gps(slam, g->node, g->a, g->b, g->std_m);
        if (rc != VFSLAM_OK) return rc;
    }
    return VFSLAM_OK;
}

/* --check: solve the twin handle from scratch and compare its chi2 with the streaming solve's. */
static int check_against_batch(replay *out, int64_t keyframe, double chi2_stream)
{
    vfslam_solve_stats cst;
    double t0 = now_ms(), ratio;
    int rc = vfslam_solve(out->check, &cst);
    if (rc != VFSLAM_OK) {
        fprintf(stderr, "vfslam-stream: --check: batch solve at keyframe %lld: %s\n",
                (long long)keyframe, vfslam_last_error(out->check));
        return rc;
    }
    if (!series_push(&out->check_ms, now_ms() - t0)) return VFSLAM_ERR_OUT_OF_MEMORY;
    /* a tree (no closure yet) has chi2 ~1e-26 either way: below 1e-9 both count as equal */
    ratio = (chi2_stream <= 1e-9 && cst.chi2_final <= 1e-9) ? 1.0 : chi2_stream / cst.chi2_final;
    if (ratio > 1.0 + 1e-6) out->worse_solves++;
    if (ratio > out->worst_ratio) {
        out->worst_ratio = ratio;
        out->worst_keyframe = keyframe;
    }
    return VFSLAM_OK;
}

static int run_replay(vfslam_t *slam, const recording *r, replay *out)
{
    uint32_t k, j, pending = 0; /* keyframes whose closures wait for a solve */
    double *arrivals = malloc(sizeof(double) * (r->n_ids + 1u));
    double t_start = now_ms();
    int rc = VFSLAM_OK;
    if (!arrivals) return VFSLAM_ERR_OUT_OF_MEMORY;
    for (k = 0; k < r->n_ids; ++k) {
        vfslam_solve_stats st;
        vfslam_pose pose;
        int solved = 0;
        double t0, tu0, t1, c0, closure_at = -1.0;
        size_t heap_before = vfslam_heap_meter_current();
        vfslam_heap_meter_reset();
        c0 = cpu_ms();
        t0 = now_ms();
        rc = feed_keyframe(slam, r, k, &closure_at, &out->closures);
        if (rc != VFSLAM_OK) {
            fprintf(stderr, "vfslam-stream: keyframe %lld: %s\n", (long long)r->ids[k],
                    vfslam_last_error(slam));
            goto done;
        }
        if (closure_at >= 0.0) {
            arrivals[pending++] = closure_at;
            out->closure_keyframes++;
        }
        tu0 = now_ms();
        rc = vfslam_update(slam, &solved, &st);
        t1 = now_ms();
        out->cpu_total_ms += cpu_ms() - c0;
        out->update_ms += t1 - tu0;
        out->total_ms += t1 - t0;
        if (!series_push(&out->step, t1 - t0)) goto oom;
        if (rc != VFSLAM_OK) {
            /* the last good poses stay; the policy asks again after the next keyframe */
            out->failed_solves++;
            snprintf(out->last_message, sizeof out->last_message, "keyframe %lld: %s",
                     (long long)r->ids[k], vfslam_last_error(slam));
        } else if (solved) {
            size_t peak = vfslam_heap_meter_peak() - heap_before;
            out->solves++;
            out->warm_starts += (uint32_t)(st.warm_start != 0);
            out->gn_iterations += (uint32_t)st.iterations;
            out->last_solve_chi2 = st.chi2_final;
            out->last_solve_rejected = st.edges_rejected;
            out->ms_linear += st.ms_linear;
            out->ms_polish += st.ms_polish;
            out->ms_outliers += st.ms_outliers;
            out->max_linear = fmax(out->max_linear, st.ms_linear);
            out->max_polish = fmax(out->max_polish, st.ms_polish);
            out->polish_over_budget += (uint32_t)(st.ms_polish > out->budget_ms);
            if (peak > out->heap_peak_max) out->heap_peak_max = peak;
            if (!series_push(&out->solve, t1 - tu0)) goto oom;
            if (!series_push(st.warm_start ? &out->warm : &out->cold, t1 - tu0)) goto oom;
            for (j = 0; j < pending; ++j)
                if (!series_push(&out->closure, t1 - arrivals[j])) goto oom;
            pending = 0;
        }
        /* every keyframe has a pose right away: solved, or propagated by odometry */
        if (vfslam_get_pose(slam, r->ids[k], &pose, NULL) != VFSLAM_OK) out->without_pose++;
        if (out->check) {
            /* outside the figures above: the next step's clock starts after this */
            rc = feed_keyframe(out->check, r, k, NULL, NULL);
            if (rc == VFSLAM_OK && solved) rc = check_against_batch(out, r->ids[k], st.chi2_final);
            if (rc != VFSLAM_OK) goto done;
        }
    }
    out->loop_ms = now_ms() - t_start;
    rc = VFSLAM_OK;
    goto done;
oom:
    rc = VFSLAM_ERR_OUT_OF_MEMORY;
done:
    free(arrivals);
    return rc;
}

/* A handle with an arena of exactly the bytes these limits need. */
static int make_handle(const vfslam_limits *lim, const vfslam_config *cfg, void **arena,
                       size_t *bytes, vfslam_t **slam)
{
    int rc;
    *bytes = vfslam_required_bytes(lim);
    if (*bytes == 0) return VFSLAM_ERR_BAD_LIMITS;
    *arena = malloc(*bytes); /* malloc's alignment covers vfslam_init's 8 bytes */
    if (*arena == NULL) return VFSLAM_ERR_OUT_OF_MEMORY;
    rc = vfslam_init(*arena, *bytes, lim, cfg, slam);
    if (rc != VFSLAM_OK) {
        free(*arena);
        *arena = NULL;
    }
    return rc;
}

/* The reference: the same file loaded whole and solved in one batch on a fresh handle. */
static int batch_reference(const options *o, const vfslam_limits *lim, double *chi2, double *ms)
{
    vfslam_config cfg;
    vfslam_solve_stats st;
    vfslam_t *slam = NULL;
    void *arena = NULL;
    size_t bytes;
    double t0;
    int rc;
    vfslam_config_default(&cfg);
    cfg.outliers = o->outliers; /* the same problem as the stream's */
    rc = make_handle(lim, &cfg, &arena, &bytes, &slam);
    if (rc != VFSLAM_OK) return rc;
    rc = vfslam_file_load(slam, o->input, NULL);
    t0 = now_ms();
    if (rc == VFSLAM_OK) rc = vfslam_solve(slam, &st);
    *ms = now_ms() - t0;
    if (rc == VFSLAM_OK) *chi2 = st.chi2_final;
    else fprintf(stderr, "vfslam-stream: batch reference: %s\n", vfslam_last_error(slam));
    free(arena);
    return rc;
}

int main(int argc, char **argv)
{
    options o;
    vfslam_limits lim;
    vfslam_config cfg;
    vfslam_file_report rep;
    vfslam_solve_stats fin;
    recording rec;
    replay rp;
    vfslam_t *slam = NULL;
    void *arena = NULL, *check_arena = NULL;
    size_t arena_bytes = 0;
    double chi2_stream = NAN, t0, final_ms, batch_chi2 = NAN, batch_ms = NAN;
    int rc, status = 1;

    memset(&o, 0, sizeof o);
    vfslam_config_default(&cfg);
    o.policy = VFSLAM_POLICY_LOOP_CLOSURE;
    o.every_n = cfg.policy_every_n;
    o.budget_ms = cfg.policy_budget_ms;
    o.outliers = cfg.outliers;
    if (!parse_args(argc, argv, &o)) {
        usage(stderr);
        return 2;
    }
    memset(&rp, 0, sizeof rp);
    memset(&rec, 0, sizeof rec);
    rp.budget_ms = o.budget_ms;

    rc = vfslam_file_scan(o.input, &lim, &rep);
    if (rc != VFSLAM_OK) {
        fprintf(stderr, "vfslam-stream: %s\n", rep.message[0] ? rep.message : vfslam_strerror(rc));
        return 1;
    }
    rc = read_recording(o.input, &lim, rep.vertices, &rec);
    if (rc != VFSLAM_OK) {
        if (rc == VFSLAM_ERR_OUT_OF_MEMORY) fprintf(stderr, "vfslam-stream: out of memory\n");
        return 1;
    }
    cfg.policy = o.policy;
    cfg.policy_every_n = (uint32_t)o.every_n;
    cfg.policy_budget_ms = o.budget_ms;
    cfg.outliers = o.outliers;
    lim.max_nodes = rec.n_ids > 0 ? rec.n_ids : 1;
    rc = make_handle(&lim, &cfg, &arena, &arena_bytes, &slam);
    if (rc != VFSLAM_OK) {
        fprintf(stderr, "vfslam-stream: init: %s\n", vfslam_strerror(rc));
        goto done;
    }

    if (o.check) {
        vfslam_config twin = cfg;
        size_t twin_bytes;
        twin.policy = VFSLAM_POLICY_ON_DEMAND;
        rc = make_handle(&lim, &twin, &check_arena, &twin_bytes, &rp.check);
        if (rc != VFSLAM_OK) {
            fprintf(stderr, "vfslam-stream: init: %s\n", vfslam_strerror(rc));
            goto done;
        }
    }
    rc = run_replay(slam, &rec, &rp);
    if (rc != VFSLAM_OK) goto done;
    if (vfslam_chi2(slam, &chi2_stream) != VFSLAM_OK) chi2_stream = NAN;
    if (rp.failed_solves > 0)
        fprintf(stderr, "vfslam-stream: %u update solve(s) failed, the last: %s\n",
                rp.failed_solves, rp.last_message);

    /* the final poses: one solve from scratch over everything received */
    t0 = now_ms();
    rc = vfslam_solve(slam, &fin);
    final_ms = now_ms() - t0;
    if (rc != VFSLAM_OK) {
        fprintf(stderr, "vfslam-stream: final solve: %s\n", vfslam_last_error(slam));
        goto done;
    }
    if (o.output != NULL && (rc = vfslam_write_poses_g2o(slam, o.output)) != VFSLAM_OK) {
        fprintf(stderr, "vfslam-stream: cannot write %s: %s\n", o.output, vfslam_strerror(rc));
        goto done;
    }
    if (o.stats && batch_reference(&o, &lim, &batch_chi2, &batch_ms) != VFSLAM_OK) goto done;

    fprintf(stderr, "vfslam-stream: %s: %u keyframes, %u edges (%u loop closures on %u keyframes), "
                    "policy %s: %u solves (%u warm), %.3f ms/keyframe\n",
            o.input, rec.n_ids, rec.n_edges, rp.closures, rp.closure_keyframes,
            k_policies[o.policy], rp.solves, rp.warm_starts,
            rec.n_ids ? rp.total_ms / rec.n_ids : 0.0);
    if (rp.solve.n > 0) {
        series tmp = rp.solve;
        tmp.v = malloc(sizeof(double) * rp.solve.n);
        if (tmp.v) {
            memcpy(tmp.v, rp.solve.v, sizeof(double) * rp.solve.n);
            qsort(tmp.v, tmp.n, sizeof(double), cmp_double);
            fprintf(stderr, "vfslam-stream: solve latency p50 %.3f ms, p99 %.3f ms, max %.3f ms\n",
                    percentile(&tmp, 0.5), percentile(&tmp, 0.99), tmp.v[tmp.n - 1]);
            free(tmp.v);
        }
    }
    fprintf(stderr, "vfslam-stream: chi2 stream %.9g, final %.9g\n", chi2_stream, fin.chi2_final);

    if (o.stats) {
        printf("{\"file\":");
        json_quoted(o.input);
        json_string("policy", k_policies[o.policy]);
        json_string("outliers", k_outliers[o.outliers]);
        printf(",\"every_n\":%lu", o.every_n);
        json_number("budget_ms", o.budget_ms, 6);
        printf(",\"keyframes\":%u,\"edges\":%u,\"gps\":%u,\"loop_closures\":%u,"
               "\"closure_keyframes\":%u,\"solves\":%u,\"failed_solves\":%u,\"warm_starts\":%u,"
               "\"gn_iterations\":%u,\"keyframes_without_pose\":%u",
               rec.n_ids, rec.n_edges, rec.n_gps, rp.closures, rp.closure_keyframes, rp.solves,
               rp.failed_solves, rp.warm_starts, rp.gn_iterations, rp.without_pose);
        json_number("total_ms", rp.total_ms, 6);
        json_number("ms_per_keyframe", rec.n_ids ? rp.total_ms / rec.n_ids : NAN, 6);
        json_number("cpu_ms_per_keyframe", rec.n_ids ? rp.cpu_total_ms / rec.n_ids : NAN, 6);
        json_number("update_ms", rp.update_ms, 6);
        json_number("loop_ms", rp.loop_ms, 6);
        json_series("step", &rp.step);
        json_series("latency", &rp.solve);
        json_series("loop_closure_latency", &rp.closure);
        json_series("latency_warm", &rp.warm);
        json_series("latency_cold", &rp.cold);
        json_number("solve_ms_linear", rp.ms_linear, 6);
        json_number("solve_ms_polish", rp.ms_polish, 6);
        json_number("solve_ms_outliers", rp.ms_outliers, 6);
        json_number("solve_linear_max_ms", rp.max_linear, 6);
        json_number("solve_polish_max_ms", rp.max_polish, 6);
        printf(",\"solves_polish_over_budget\":%u", rp.polish_over_budget);
        if (o.check) {
            json_series("check_batch", &rp.check_ms);
            json_number("check_worst_chi2_ratio", rp.worst_ratio, 17);
            printf(",\"check_worst_keyframe\":%lld,\"check_worse_solves\":%u",
                   (long long)rp.worst_keyframe, rp.worse_solves);
        }
        json_number("chi2_last_solve", rp.solves ? rp.last_solve_chi2 : NAN, 17);
        printf(",\"edges_rejected_last_solve\":%u,\"edges_rejected_final\":%u", rp.last_solve_rejected,
               fin.edges_rejected);
        json_number("chi2_stream", chi2_stream, 17);
        json_number("chi2_final", fin.chi2_final, 17);
        json_number("final_solve_ms", final_ms, 6);
        json_number("chi2_batch", batch_chi2, 17);
        json_number("batch_solve_ms", batch_ms, 6);
        printf(",\"solve_heap_peak_bytes_max\":%lu,\"arena_bytes\":%lu}\n",
               (unsigned long)rp.heap_peak_max, (unsigned long)arena_bytes);
    }
    status = 0;
done:
    free(rp.step.v);
    free(rp.solve.v);
    free(rp.closure.v);
    free(rp.warm.v);
    free(rp.cold.v);
    free(rp.check_ms.v);
    free(arena);
    free(check_arena);
    recording_free(&rec);
    return status;
}
