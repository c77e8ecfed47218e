/*
 * vfslam-solve: solve a g2o / TORO pose graph file.
 *
 *   vfslam-solve INPUT [-o OUT.g2o] [--stats] [--method seed|decoupled|full]
 *                [--weights scalar|covariance]
 *
 * The file is scanned once to size the arena exactly, loaded, then solved.  Parsing and solving
 * are timed apart, and the heap meter linked into this executable (heap_meter.h) measures what the
 * solve itself allocates: the library's ingestion uses only the arena, so that figure is CSparse's.
 * Exit status: 0 solved, 1 a file or solver error, 2 a bad command line.
 */
#define _POSIX_C_SOURCE 200809L /* clock_gettime */

#include "vfslam/io.h"
#include "vfslam/vfslam.h"

#include "heap_meter.h"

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
} options;

static const char *const k_methods[] = {"seed", "decoupled", "full"};
static const char *const k_weights[] = {"scalar", "covariance"};

static void usage(FILE *out)
{
    fprintf(out, "usage: vfslam-solve INPUT [-o OUT.g2o] [--stats] [--method seed|decoupled|full]\n"
                 "                    [--weights scalar|covariance]\n");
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

static void print_stats(const options *o, const vfslam_solve_stats *st,
                        const vfslam_file_report *rep, double parse_ms, double solve_ms,
                        size_t heap_peak, size_t arena_bytes)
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
    json_number("ms_linear", st->ms_linear, 6);
    json_number("ms_polish", st->ms_polish, 6);
    printf(",\"solve_heap_peak_bytes\":%lu,\"qr_bytes\":%lu,\"arena_bytes\":%lu,"
           "\"skipped_lines\":%lu}\n",
           (unsigned long)heap_peak, (unsigned long)st->qr_bytes, (unsigned long)arena_bytes,
           (unsigned long)rep->skipped_lines);
}

/* Scan, size, initialise and load; the handle lives in *arena (the caller frees it). */
static int load(const options *o, void **arena, size_t *bytes, vfslam_t **slam,
                vfslam_file_report *rep)
{
    vfslam_limits limits;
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
    *arena = malloc(*bytes); /* malloc's alignment covers vfslam_init's 8 bytes */
    if (*arena == NULL) {
        fprintf(stderr, "vfslam-solve: cannot allocate an arena of %lu bytes\n",
                (unsigned long)*bytes);
        return VFSLAM_ERR_OUT_OF_MEMORY;
    }
    vfslam_config_default(&config);
    config.method = o->method;
    config.weighting = o->weighting;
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
    size_t arena_bytes = 0, heap_before, heap_peak;
    double t0, t1, t2;
    int rc;

    vfslam_config_default(&defaults);
    memset(&o, 0, sizeof o);
    o.method = defaults.method;
    o.weighting = defaults.weighting;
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

    memset(&st, 0, sizeof st);
    heap_before = vfslam_heap_meter_current();
    vfslam_heap_meter_reset();
    rc = vfslam_solve(slam, &st);
    t2 = now_ms();
    heap_peak = vfslam_heap_meter_peak() - heap_before;
    if (rc < 0) {
        fprintf(stderr, "vfslam-solve: %s: solve failed: %s: %s\n", o.input, vfslam_strerror(rc),
                vfslam_last_error(slam));
        free(arena);
        return 1;
    }
    if (o.output != NULL && (rc = vfslam_write_poses_g2o(slam, o.output)) < 0) {
        fprintf(stderr, "vfslam-solve: %s: cannot write: %s\n", o.output, vfslam_strerror(rc));
        free(arena);
        return 1;
    }
    if (o.stats)
        print_stats(&o, &st, &rep, t1 - t0, t2 - t1, heap_peak, arena_bytes);
    free(arena);
    return 0;
}
