/*
 * vfslam-solve: solve a g2o / TORO pose graph file.
 *
 *   vfslam-solve INPUT [-o OUT.g2o] [--stats] [--method seed|decoupled|full]
 *                [--weights scalar|covariance] [--linear qr|cholesky] [--truth TRUTH.txt]
 *                [--geo OUT.txt] [--outliers reject|keep] [--rejected FILE]
 *                [--verdicts FILE] [--certify check|restart]
 *
 * --truth: "id x y theta" lines; --stats then reports ate_truth_m, the RMS position error after the
 * best rigid 2-D alignment.  --geo: after a solve with GPS, "id east north heading lat lon" lines
 * (lat/lon "nan" for local east/north fixes).  --outliers: §6 outlier removal (default reject);
 * --rejected: the edges it left out as "from_id to_id" lines; --stats counts them (edges_rejected).
 * --verdicts: every edge's verdict as "from_id to_id verdict chi2 reason" lines (why, per edge).
 * --svg FILE: a picture of the graph before and after the solve (tools/svg.h: odometry grey, loop
 * closures blue, rejected edges red dashed, GPS fixes green).  --tum FILE: the solved poses as a TUM
 * trajectory, "timestamp x y z qx qy qz qw" (evo); g2o input has no time, so timestamps are 0.
 * --certify: the certificate of global optimality (DESIGN.md "Certificate"); --stats then reports
 * it as "certificate": {verdict, objective, lower_bound, relative_gap, ...}.
 *
 * The file is scanned once to size the arena exactly, loaded, then solved.  Parsing and solving
 * are timed apart, and the heap meter linked into this executable (heap_meter.h) measures what the
 * solve itself allocates (CSparse's blocks and the library's own): solve_heap_peak_bytes, beside
 * the library's bound of it, solve_bytes_predicted, and what vfslam_solve_bytes() said before the
 * solve, solve_bytes_query (DESIGN.md "Solve memory").
 * Exit status: 0 solved, 1 a file or solver error, 2 a bad command line.
 */
#define _POSIX_C_SOURCE 200809L /* clock_gettime */

#include "vfslam/io.h"
#include "vfslam/vfslam.h"

#include "heap_meter.h"
#include "svg.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct options {
    const char *input;
    const char *output;
    int stats;
    vfslam_method method;
    vfslam_weighting weighting;
    vfslam_linear_solver linear;
    const char *truth;
    const char *geo;
    vfslam_outlier_mode outliers;
    const char *rejected;
    const char *verdicts;
    const char *svg;
    const char *tum;
    vfslam_certify_mode certify;
} options;

static const char *const k_methods[] = {"seed", "decoupled", "full"};
static const char *const k_weights[] = {"scalar", "covariance"};
static const char *const k_linear[] = {"qr", "cholesky"};
static const char *const k_outliers[] = {"keep", "reject"}; /* vfslam_outlier_mode order */
static const char *const k_certify[] = {"off", "check", "restart"}; /* vfslam_certify_mode order */
static const char *const k_verdicts[] = {"not_run", "certified", "refused", "undecided"};

static void usage(FILE *out)
{
    fprintf(out, "usage: vfslam-solve INPUT [-o OUT.g2o] [--stats] [--method seed|decoupled|full]\n"
                 "                    [--weights scalar|covariance] [--linear qr|cholesky]\n"
                 "                    [--truth TRUTH.txt] [--geo OUT.txt] [--outliers reject|keep]\n"
                 "                    [--rejected FILE] [--verdicts FILE] [--certify check|restart]\n"
                 "                    [--svg FILE.svg] [--tum FILE.txt]\n");
}

/* Index of `s` in names[0..count), or -1. */
static int lookup(const char *s, const char *const *names, int count)
{
    int k;
    for (k = 0; s != NULL && k < count; ++k)
        if (strcmp(s, names[k]) == 0)
            return k;
    return -1;
}

static int parse_args(int argc, char **argv, options *o)
{
    int i, k;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "--stats") == 0) {
            o->stats = 1;
        } else if (strcmp(a, "-o") == 0 && v != NULL) {
            o->output = v;
            ++i;
        } else if (strcmp(a, "--method") == 0 && (k = lookup(v, k_methods, 3)) >= 0) {
            o->method = (vfslam_method)k;
            ++i;
        } else if (strcmp(a, "--weights") == 0 && (k = lookup(v, k_weights, 2)) >= 0) {
            o->weighting = (vfslam_weighting)k;
            ++i;
        } else if (strcmp(a, "--linear") == 0 && (k = lookup(v, k_linear, 2)) >= 0) {
            o->linear = (vfslam_linear_solver)k;
            ++i;
        } else if (strcmp(a, "--truth") == 0 && v != NULL) {
            o->truth = v;
            ++i;
        } else if (strcmp(a, "--geo") == 0 && v != NULL) {
            o->geo = v;
            ++i;
        } else if (strcmp(a, "--certify") == 0 && (k = lookup(v, k_certify, 3)) >= 0) {
            o->certify = (vfslam_certify_mode)k;
            ++i;
        } else if (strcmp(a, "--outliers") == 0 && (k = lookup(v, k_outliers, 2)) >= 0) {
            o->outliers = (vfslam_outlier_mode)k;
            ++i;
        } else if (strcmp(a, "--rejected") == 0 && v != NULL) {
            o->rejected = v;
            ++i;
        } else if (strcmp(a, "--verdicts") == 0 && v != NULL) {
            o->verdicts = v;
            ++i;
        } else if (strcmp(a, "--svg") == 0 && v != NULL) {
            o->svg = v;
            ++i;
        } else if (strcmp(a, "--tum") == 0 && v != NULL) {
            o->tum = v;
            ++i;
        } else if (a[0] == '-' && a[1] != '\0') {
            fprintf(stderr, "vfslam-solve: bad option or value: %s%s%s\n", a, v ? " " : "",
                    v ? v : "");
            return 0;
        } else if (o->input == NULL) {
            o->input = a;
        } else {
            fprintf(stderr, "vfslam-solve: more than one INPUT: %s\n", a);
            return 0;
        }
    }
    if (o->input == NULL) {
        fprintf(stderr, "vfslam-solve: INPUT is required\n");
        return 0;
    }
    return 1;
}

static double now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec * 1e-6;
}

/* CPU time of the whole process (every thread), ms; NAN where the clock is missing. */
static double cpu_now_ms(void)
{
    struct timespec t;
    if (clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t) != 0) return NAN;
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec * 1e-6;
}

/* A JSON string literal. */
static void json_string(const char *s)
{
    putchar('"');
    for (; *s != '\0'; ++s) {
        unsigned char c = (unsigned char)*s;
        if (c == '"' || c == '\\')
            printf("\\%c", c);
        else if (c < 0x20)
            printf("\\u%04x", c);
        else
            putchar(c);
    }
    putchar('"');
}

/* A JSON number with `digits` significant digits, or null for NaN and infinities (JSON has
 * neither). */
static void json_number(const char *key, double v, int digits)
{
    if (isfinite(v))
        printf(",\"%s\":%.*g", key, digits, v);
    else
        printf(",\"%s\":null", key);
}

/*
 * RMS position error against "id x y theta" lines after the best rigid 2-D alignment (Kabsch in
 * complex form), over the ids both have.  NAN when the file cannot be read or shares no id.
 */
static double ate_against(const vfslam_t *slam, const char *path)
{
    FILE *f = fopen(path, "r");
    char line[512];
    double sx = 0, sy = 0, tx = 0, ty = 0, cxx = 0, cxy = 0, sq = 0, rot, c, s;
    double *buf = NULL;
    size_t n = 0, cap = 0, k;
    if (!f) return NAN;
    while (fgets(line, sizeof line, f)) {
        long long id;
        double x, y, th;
        vfslam_pose p;
        if (sscanf(line, "%lld %lf %lf %lf", &id, &x, &y, &th) != 4) continue;
        if (vfslam_get_pose(slam, (int64_t)id, &p, NULL) != VFSLAM_OK) continue;
        if (n == cap) {
            double *grown = realloc(buf, sizeof *buf * 4 * (cap = cap ? 2 * cap : 1024));
            if (!grown) break;
            buf = grown;
        }
        buf[4 * n] = p.x; buf[4 * n + 1] = p.y; buf[4 * n + 2] = x; buf[4 * n + 3] = y;
        sx += p.x; sy += p.y; tx += x; ty += y;
        ++n;
    }
    fclose(f);
    if (n == 0) { free(buf); return NAN; }
    sx /= (double)n; sy /= (double)n; tx /= (double)n; ty /= (double)n;
    for (k = 0; k < n; ++k) {
        double ax = buf[4 * k] - sx, ay = buf[4 * k + 1] - sy, bx = buf[4 * k + 2] - tx, by = buf[4 * k + 3] - ty;
        cxx += ax * bx + ay * by;
        cxy += ax * by - ay * bx;
    }
    rot = atan2(cxy, cxx);
    c = cos(rot); s = sin(rot);
    for (k = 0; k < n; ++k) {
        double ax = buf[4 * k] - sx, ay = buf[4 * k + 1] - sy;
        double dx = c * ax - s * ay - (buf[4 * k + 2] - tx), dy = s * ax + c * ay - (buf[4 * k + 3] - ty);
        sq += dx * dx + dy * dy;
    }
    free(buf);
    return sqrt(sq / (double)n);
}

/* "id east north heading lat lon" for every node (after a georeferenced solve). */
static int write_geo(const vfslam_t *slam, const char *path)
{
    FILE *f = fopen(path, "w");
    uint32_t k, n = vfslam_node_count(slam);
    int rc = VFSLAM_OK;
    if (!f) return VFSLAM_ERR_IO;
    for (k = 0; k < n && rc == VFSLAM_OK; ++k) {
        int64_t id;
        vfslam_pose enu;
        double lat = NAN, lon = NAN;
        vfslam_node_id(slam, k, &id);
        rc = vfslam_get_pose_enu(slam, id, &enu);
        if (rc != VFSLAM_OK) break;
        if (vfslam_get_pose_geodetic(slam, id, &lat, &lon, NULL) != VFSLAM_OK) lat = lon = NAN;
        fprintf(f, "%lld %.17g %.17g %.17g %.12f %.12f\n", (long long)id, enu.x, enu.y, enu.theta, lat, lon);
    }
    if (fclose(f) != 0 && rc == VFSLAM_OK) rc = VFSLAM_ERR_IO;
    return rc;
}

/* the certificate as one JSON object (json_number writes null for a non-finite value) */
static void print_certificate(const vfslam_certificate *c, double ms_certify)
{
    printf(",\"certificate\":{\"verdict\":\"%s\"", k_verdicts[c->verdict]);
    json_number("objective", c->objective, 17);
    json_number("lower_bound", c->lower_bound, 17);
    json_number("relative_gap", c->relative_gap, 6);
    json_number("lambda_min", c->lambda_min, 6);
    json_number("eta", c->eta, 6);
    json_number("eta_relative", c->eta_relative, 6);
    json_number("rounding", c->rounding, 6);
    json_number("gradient_norm", c->gradient_norm, 6);
    printf(",\"refine_iterations\":%d,\"escapes\":%d,\"escaped\":%d", c->refine_iterations,
           c->escapes, c->escaped);
    json_number("objective_first", c->objective_first, 17);
    json_number("ms_refine", c->ms_refine, 6);
    json_number("ms_check", c->ms_check, 6);
    json_number("ms_escape", c->ms_escape, 6);
    json_number("ms_certify", ms_certify, 6);
    json_number("chi2_restart", c->chi2_restart, 17);
    printf("}");
}

static void print_stats(const options *o, const vfslam_t *slam, const vfslam_solve_stats *st,
                        const vfslam_file_report *rep, double parse_ms, double solve_ms,
                        double cpu_ms, size_t heap_peak, size_t query, size_t arena_bytes)
{
    printf("{\"file\":");
    json_string(o->input);
    printf(",\"poses\":%lu,\"edges\":%lu,\"gps\":%lu,\"method\":\"%s\",\"weights\":\"%s\"",
           (unsigned long)st->nodes, (unsigned long)st->edges, (unsigned long)st->gps_fixes,
           k_methods[o->method], k_weights[o->weighting]);
    json_number("chi2", st->chi2_final, 17);
    json_number("chi2_linear", st->chi2_linear, 17);
    printf(",\"iterations\":%d", st->iterations);
    json_number("scale", st->scale, 17);
    json_number("parse_ms", parse_ms, 6); /* clock resolution: more digits would be noise */
    json_number("solve_ms", solve_ms, 6);
    json_number("cpu_ms", cpu_ms, 6); /* process CPU time over the same span as solve_ms */
    json_number("ms_linear", st->ms_linear, 6);
    json_number("ms_polish", st->ms_polish, 6);
    json_number("ms_outliers", st->ms_outliers, 6);
    printf(",\"linear\":\"%s\",\"georeferenced\":%d", k_linear[o->linear], st->georeferenced);
    if (o->truth) json_number("ate_truth_m", ate_against(slam, o->truth), 9);
    printf(",\"edges_rejected\":%lu", (unsigned long)st->edges_rejected);
    if (o->certify != VFSLAM_CERTIFY_OFF) print_certificate(&st->certificate, st->ms_certify);
    printf(",\"solve_heap_peak_bytes\":%lu,\"solve_bytes_predicted\":%lu,\"solve_bytes_query\":%lu,"
           "\"qr_bytes\":%lu,\"arena_bytes\":%lu,"
           "\"skipped_lines\":%lu}\n",
           (unsigned long)heap_peak, (unsigned long)st->solve_bytes_predicted, (unsigned long)query,
           (unsigned long)st->qr_bytes, (unsigned long)arena_bytes,
           (unsigned long)rep->skipped_lines);
}

/* §6, one line an edge: with `every`, each edge's verdict as "from_id to_id verdict chi2 reason"
 * (--verdicts, the reason to the end of the line); else the edges the last solve left out
 * (REJECTED_CYCLE or REJECTED_CHI2) as "from_id to_id" (--rejected).  In the file's edge order. */
static int write_edges(const vfslam_t *slam, const char *path, int every)
{
    static const char *const names[] = {"unchecked", "accepted", "rejected_cycle", "rejected_chi2",
                                        "readmitted"};
    uint32_t k, m = vfslam_edge_count(slam);
    FILE *f = fopen(path, "w");
    int ok = f != NULL;
    for (k = 0; ok && k < m; ++k) {
        vfslam_edge_status es;
        vfslam_edge e;
        ok = vfslam_get_edge_status(slam, k, &es) == VFSLAM_OK && vfslam_get_edge(slam, k, &e) == VFSLAM_OK;
        if (ok && every)
            ok = fprintf(f, "%lld %lld %s %.6g %s\n", (long long)e.from_id, (long long)e.to_id,
                         (unsigned)es.verdict < sizeof names / sizeof names[0] ? names[es.verdict] : "?",
                         es.chi2, es.reason) > 0;
        else if (ok && (es.verdict == VFSLAM_VERDICT_REJECTED_CYCLE || es.verdict == VFSLAM_VERDICT_REJECTED_CHI2))
            ok = fprintf(f, "%lld %lld\n", (long long)e.from_id, (long long)e.to_id) > 0;
    }
    if (f != NULL && fclose(f) != 0) ok = 0;
    return ok ? 0 : -1;
}

/* --svg: the poses copied before the solve (file scope: still reachable on an early exit) */
static vfslam_svg_poses g_svg_before;

/* --svg: the before/after picture (tools/svg.h). */
static int write_svg(const options *o, const vfslam_t *slam, const vfslam_solve_stats *st)
{
    char title[512], label[160];
    snprintf(title, sizeof title, "vfslam-solve %s", o->input);
    snprintf(label, sizeof label, "after the solve (%s): chi2 %.6g, %lu edges rejected",
             k_methods[o->method], st->chi2_final, (unsigned long)st->edges_rejected);
    return vfslam_svg_write(o->svg, slam, &g_svg_before, title, label);
}

/* Scan, size, initialise and load; the handle lives in *arena (the caller frees it). */
static int load(const options *o, void **arena, size_t *bytes, vfslam_t **slam,
                vfslam_file_report *rep)
{
    vfslam_limits limits = {0, 0, 0, 0, 0};
    vfslam_config config;
    int rc = vfslam_file_scan(o->input, &limits, rep);
    if (rc < 0) {
        fprintf(stderr, "vfslam-solve: %s\n", rep->message);
        return rc;
    }
    *bytes = vfslam_required_bytes(&limits);
    if (*bytes == 0) {
        fprintf(stderr, "vfslam-solve: %s: graph too large for one arena\n", o->input);
        return VFSLAM_ERR_BAD_LIMITS;
    }
    *arena = calloc(1, *bytes); /* calloc's alignment covers vfslam_init's 8 bytes */
    if (*arena == NULL) {
        fprintf(stderr, "vfslam-solve: cannot allocate an arena of %lu bytes\n",
                (unsigned long)*bytes);
        return VFSLAM_ERR_OUT_OF_MEMORY;
    }
    vfslam_config_default(&config);
    config.method = o->method;
    config.weighting = o->weighting;
    config.linear_solver = o->linear;
    config.outliers = o->outliers;
    config.certify = o->certify;
    rc = vfslam_init(*arena, *bytes, &limits, &config, slam);
    if (rc < 0) {
        fprintf(stderr, "vfslam-solve: init: %s\n", vfslam_strerror(rc));
        return rc;
    }
    rc = vfslam_file_load(*slam, o->input, rep);
    if (rc < 0)
        fprintf(stderr, "vfslam-solve: %s\n", rep->message);
    return rc;
}

int main(int argc, char **argv)
{
    options o;
    vfslam_config defaults;
    vfslam_file_report rep;
    vfslam_solve_stats st;
    vfslam_t *slam = NULL;
    void *arena = NULL;
    size_t arena_bytes = 0, heap_before, heap_peak, query = 0;
    double t0, t1, ts, t2, c1, c2;
    int rc;

    vfslam_config_default(&defaults);
    memset(&o, 0, sizeof o);
    o.method = defaults.method;
    o.weighting = defaults.weighting;
    o.linear = defaults.linear_solver;
    o.outliers = defaults.outliers;
    if (!parse_args(argc, argv, &o)) {
        usage(stderr);
        return 2;
    }

    t0 = now_ms();
    rc = load(&o, &arena, &arena_bytes, &slam, &rep);
    t1 = now_ms();
    if (rc < 0) {
        free(arena);
        return 1;
    }

    if (o.svg != NULL && vfslam_svg_capture(slam, &g_svg_before) != 0) {
        fprintf(stderr, "vfslam-solve: out of memory copying the poses for --svg\n");
        free(arena);
        return 1;
    }
    /* --stats: the bound vfslam_solve_bytes() gives before the solve (outside its timing) */
    if (o.stats && vfslam_solve_bytes(slam, &query) < 0) query = 0;
    ts = now_ms();
    c1 = cpu_now_ms();
    memset(&st, 0, sizeof st);
    heap_before = vfslam_heap_meter_current();
    vfslam_heap_meter_reset();
    rc = vfslam_solve(slam, &st);
    t2 = now_ms();
    c2 = cpu_now_ms();
    heap_peak = vfslam_heap_meter_peak() - heap_before;
    if (rc < 0) {
        fprintf(stderr, "vfslam-solve: %s: solve failed: %s\n", o.input, vfslam_last_error(slam));
        free(arena);
        return 1;
    }
    if (st.nodes_unconnected > 0) {
        /* a file is the whole graph: a part no edge reaches is an error in it (the library, for a
         * stream, solves the rest and waits for the edge) */
        fprintf(stderr, "vfslam-solve: %s: graph is disconnected: %u of %u keyframes are not "
                "connected to the first one, and have no pose\n", o.input, st.nodes_unconnected, st.nodes);
        free(arena);
        return 1;
    }
    if (o.output != NULL && (rc = vfslam_write_poses_g2o(slam, o.output)) < 0) {
        fprintf(stderr, "vfslam-solve: %s: cannot write: %s\n", o.output, vfslam_strerror(rc));
        free(arena);
        return 1;
    }
    if (o.geo != NULL && (rc = write_geo(slam, o.geo)) < 0) {
        fprintf(stderr, "vfslam-solve: %s: cannot write east/north poses: %s: %s\n", o.geo,
                vfslam_strerror(rc), rc == VFSLAM_ERR_IO ? "I/O error" : "no georeferenced solve (GPS)");
        free(arena);
        return 1;
    }
    if (o.rejected != NULL && write_edges(slam, o.rejected, 0) < 0) {
        fprintf(stderr, "vfslam-solve: %s: cannot write the rejected edges\n", o.rejected);
        free(arena);
        return 1;
    }
    if (o.verdicts != NULL && write_edges(slam, o.verdicts, 1) < 0) {
        fprintf(stderr, "vfslam-solve: %s: cannot write the verdicts\n", o.verdicts);
        free(arena);
        return 1;
    }
    if (o.tum != NULL && (rc = vfslam_write_poses_tum(slam, o.tum)) < 0) {
        fprintf(stderr, "vfslam-solve: %s: cannot write: %s\n", o.tum, vfslam_strerror(rc));
        free(arena);
        return 1;
    }
    if (o.svg != NULL && (rc = write_svg(&o, slam, &st)) < 0) {
        fprintf(stderr, "vfslam-solve: %s: cannot write: %s\n", o.svg, vfslam_strerror(rc));
        free(arena);
        return 1;
    }
    vfslam_svg_poses_free(&g_svg_before);
    if (o.stats)
        print_stats(&o, slam, &st, &rep, t1 - t0, t2 - ts, c2 - c1, heap_peak, query, arena_bytes);
    free(arena);
    return 0;
}
