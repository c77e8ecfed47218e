/*
 * vfslam-stream: a robot loop over a recorded pose graph.
 *
 *   vfslam-stream FILE.g2o [-o OUT.g2o] [--stats]
 *                 [--policy on-demand|every-n|loop-closure|budget] [--every N] [--budget-ms X]
 *                 [--outliers keep|reject] [--linear cholesky|qr] [--check] [--trace FILE]
 *                 [--time-limit SECONDS]
 *
 * The file is read up front (not timed) and then replayed through the public streaming API the way
 * a robot would produce it: keyframes in ascending id order (the first is the gauge), each edge
 * released right after the newer of its two keyframes, GPS_FIX / GPS_LOCAL lines right after their
 * keyframe's edges.  After every keyframe the loop calls vfslam_update(), which solves when the
 * configured policy says so (include/vfslam/vfslam.h, DESIGN.md "Streaming").  At the end one
 * vfslam_solve() (from scratch, no warm start) gives the poses written with -o; a fresh handle
 * loaded with vfslam_file_load() and solved in one batch gives the reference chi2.
 *
 * The file is read by the library: vfslam_file_scan() sizes the arena, vfslam_file_load() fills a
 * source handle, and the replay takes the ids, edges (in file order) and fixes back out of it with
 * vfslam_node_id(), vfslam_get_edge() and vfslam_get_gps() (the load adds all keyframes before any
 * edge, which is not a stream).  The source handle, never solved during the replay, is then the
 * batch reference.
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
 * Per keyframe (issue 16: latency that stays bounded): --trace writes one CSV line a keyframe
 * (whether it brought a loop closure, whether its update solved, the step's wall and CPU time,
 * the solve's Gauss-Newton iterations and warm or cold start), and --stats adds the step times
 * split into closure keyframes and odometry-only keyframes, and the mean step time per tenth of
 * the drive (tenths of the file's keyframes, so that runs stopped at different points and other
 * solvers' replays line up by graph size).  --time-limit stops the replay after the step in which
 * the wall time of the loop passed the limit: the JSON says so and where; the final solve and the
 * batch reference are then those of the graph replayed so far (a fresh handle fed the same
 * keyframes and solved in one batch), not of the whole file.
 *
 * --check feeds a twin handle (policy on-demand) the same stream and, after every update that
 * solved, solves it from scratch: the JSON then says how far the streaming solves' chi2 ever was
 * above the batch chi2 of the same graph at the same moment (outside the timed steps; slow).
 *
 * Exit status: 0 done, 1 a file or library error, 2 a bad command line.
 */
#define _POSIX_C_SOURCE 200809L /* clock_gettime */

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
    vfslam_linear_solver linear;
    unsigned long every_n;
    double budget_ms;
    const char *trace;   /* --trace: per-keyframe CSV */
    double time_limit_s; /* --time-limit: 0 = none */
} options;

static const char *const k_policies[] = {"on-demand", "every-n", "loop-closure", "budget"};
static const char *const k_outliers[] = {"keep", "reject"};
static const char *const k_linear[] = {"qr", "cholesky"}; /* vfslam_linear_solver's order */

static void usage(FILE *out)
{
    fprintf(out,
            "usage: vfslam-stream FILE.g2o [-o OUT.g2o] [--stats] [--check]\n"
            "                     [--policy on-demand|every-n|loop-closure|budget] [--every N]\n"
            "                     [--budget-ms X] [--outliers keep|reject] [--trace FILE]\n"
            "                     [--linear cholesky|qr] [--time-limit SECONDS]\n"
            "  --policy P     when vfslam_update() solves (default loop-closure)\n"
            "  --every N      every-n: solve every N keyframes (default 10)\n"
            "  --budget-ms X  budget: cap on the Gauss-Newton polish per solve (default 20)\n"
            "  --outliers M   config.outliers: keep every edge, or reject (the library default)\n"
            "  --linear L     config.linear_solver: cholesky (the default) or qr\n"
            "  -o OUT.g2o     write the poses (VERTEX_SE2) after a final vfslam_solve()\n"
            "  --stats        print one JSON line of figures to stdout\n"
            "  --check        also solve a twin handle from scratch at every update solve and\n"
            "                 report the worst streaming/batch chi2 ratio (not timed; slow)\n"
            "  --trace FILE   write one CSV line per keyframe: closure, solved, wall and CPU ms of\n"
            "                 the step, Gauss-Newton iterations, warm or cold (after the replay)\n"
            "  --time-limit S stop the replay once its wall time passes S seconds; the final\n"
            "                 solve and the batch reference are then of the graph replayed so far\n");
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
        } else if (strcmp(a, "--trace") == 0 && v != NULL) {
            o->trace = v;
            ++i;
        } else if (strcmp(a, "--time-limit") == 0 && v != NULL &&
                   (o->time_limit_s = strtod(v, &end), end != v) && *end == '\0' &&
                   isfinite(o->time_limit_s) && o->time_limit_s > 0.0) {
            ++i;
        } else if (strcmp(a, "--policy") == 0 && (k = lookup(v, k_policies, 4)) >= 0) {
            o->policy = (vfslam_policy)k;
            ++i;
        } else if (strcmp(a, "--outliers") == 0 && (k = lookup(v, k_outliers, 2)) >= 0) {
            o->outliers = (vfslam_outlier_mode)k;
            ++i;
        } else if (strcmp(a, "--linear") == 0 && (k = lookup(v, k_linear, 2)) >= 0) {
            o->linear = (vfslam_linear_solver)k;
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

typedef struct recording {
    uint32_t n_ids, n_edges, n_gps;
    int64_t *ids;         /* every node id, ascending: the keyframe order */
    vfslam_edge *edges;   /* in release order (stable: file order within a keyframe) */
    uint32_t *edge_at;    /* edges released after keyframe k: [edge_at[k], edge_at[k + 1]) */
    vfslam_gps_fix *gps;  /* in release order */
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

/* The keyframe after which an edge or fix is released: the load added the ids in ascending order
 * to an empty handle, so a node's index is its position in that order. */
static uint32_t id_pos(const vfslam_t *src, int64_t id)
{
    uint32_t k = 0;
    (void)vfslam_node_index(src, id, &k); /* every id the handle returned is in it */
    return k;
}

/* Counting sort of `count` items by release keyframe rel[], stable: at[] gets the offsets
 * (n_ids + 1 entries), order[] the item taken at each output position. */
static void release_order(const uint32_t *rel, uint32_t count, uint32_t n_ids, uint32_t *at,
                          uint32_t *cursor, uint32_t *order)
{
    uint32_t k;
    for (k = 0; k < count; ++k) at[rel[k] + 1]++;
    for (k = 0; k < n_ids; ++k) at[k + 1] += at[k];
    memcpy(cursor, at, sizeof(uint32_t) * n_ids);
    for (k = 0; k < count; ++k) order[cursor[rel[k]]++] = k;
}

/* The replay order out of the loaded source handle: keyframes ascending, each edge after the
 * newer of its keyframes, each fix after its keyframe's edges. */
static int read_recording(const vfslam_t *src, recording *r)
{
    uint32_t k, ne = vfslam_edge_count(src), ng = vfslam_gps_count(src), *rel, *cursor, *order;
    uint32_t most = ne > ng ? ne : ng;
    int rc = VFSLAM_ERR_OUT_OF_MEMORY;

    memset(r, 0, sizeof *r);
    r->n_ids = vfslam_node_count(src);
    r->n_edges = ne;
    r->n_gps = ng;
    r->ids = malloc(sizeof(int64_t) * (r->n_ids + 1u));
    r->edges = malloc(sizeof(vfslam_edge) * (ne + 1u));
    r->gps = malloc(sizeof(vfslam_gps_fix) * (ng + 1u));
    r->edge_at = calloc(r->n_ids + 1u, sizeof(uint32_t));
    r->gps_at = calloc(r->n_ids + 1u, sizeof(uint32_t));
    rel = calloc(most + 1u, sizeof(uint32_t));
    order = malloc(sizeof(uint32_t) * (most + 1u));
    cursor = malloc(sizeof(uint32_t) * (r->n_ids + 1u));
    if (!r->ids || !r->edges || !r->gps || !r->edge_at || !r->gps_at || !rel || !order || !cursor)
        goto done;
    for (k = 0; k < r->n_ids; ++k) (void)vfslam_node_id(src, k, &r->ids[k]);

    for (k = 0; k < ne; ++k) {
        vfslam_edge e;
        uint32_t a, b;
        (void)vfslam_get_edge(src, k, &e);
        a = id_pos(src, e.from_id);
        b = id_pos(src, e.to_id);
        rel[k] = a > b ? a : b;
    }
    release_order(rel, ne, r->n_ids, r->edge_at, cursor, order);
    for (k = 0; k < ne; ++k) (void)vfslam_get_edge(src, order[k], &r->edges[k]);

    for (k = 0; k < ng; ++k) {
        vfslam_gps_fix g;
        (void)vfslam_get_gps(src, k, &g);
        rel[k] = id_pos(src, g.node_id);
    }
    release_order(rel, ng, r->n_ids, r->gps_at, cursor, order);
    for (k = 0; k < ng; ++k) (void)vfslam_get_gps(src, order[k], &r->gps[k]);
    rc = VFSLAM_OK;
done:
    free(rel);
    free(order);
    free(cursor);
    if (rc != VFSLAM_OK) recording_free(r);
    return rc;
}

/* --- figures ------------------------------------------------------------------------------ */

static double clock_ms(clockid_t clock)
{
    struct timespec t;
    clock_gettime(clock, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec * 1e-6;
}

static double now_ms(void)
{
    return clock_ms(CLOCK_MONOTONIC);
}

/* CPU time of this process: on a loaded machine, less noisy than wall time */
static double cpu_ms(void)
{
    return clock_ms(CLOCK_PROCESS_CPUTIME_ID);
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

/* One keyframe's step, kept in memory and written after the replay so that the trace's I/O stays
 * out of the timed steps. */
typedef struct keyframe_step {
    double wall_ms, cpu_ms, update_ms;
    size_t heap_peak;   /* the solve's heap peak (0 when the update did not solve) */
    int iterations;     /* Gauss-Newton iterations of the solve, -1 when it did not solve */
    unsigned char closure, solved, warm;
} keyframe_step;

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
    /* per keyframe, and where --time-limit stopped the replay */
    keyframe_step *kf;           /* one per keyframe of the file; the first `replayed` are set */
    uint32_t replayed;
    int stopped_early;
    double time_limit_ms;        /* 0: none */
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
        const vfslam_gps_fix *g = &r->gps[j];
        rc = g->is_local ? vfslam_add_gps_local(slam, g->node_id, g->east_m, g->north_m, g->std_m)
                         : vfslam_add_gps(slam, g->node_id, g->latitude_deg, g->longitude_deg,
                                          g->std_m);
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
        double t0, tu0, t1, c0, c1, closure_at = -1.0;
        keyframe_step *ks = &out->kf[k];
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
        c1 = cpu_ms();
        out->cpu_total_ms += c1 - c0;
        ks->wall_ms = t1 - t0;
        ks->cpu_ms = c1 - c0;
        ks->update_ms = t1 - tu0;
        ks->closure = closure_at >= 0.0;
        ks->solved = rc == VFSLAM_OK && solved;
        ks->warm = ks->solved && st.warm_start != 0;
        ks->iterations = ks->solved ? st.iterations : -1;
        ks->heap_peak = 0;
        out->replayed = k + 1;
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
            ks->heap_peak = peak;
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
        /* checked after the step, so the step that passes the limit is still measured whole */
        if (out->time_limit_ms > 0.0 && k + 1 < r->n_ids &&
            now_ms() - t_start > out->time_limit_ms) {
            out->stopped_early = 1;
            break;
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
    *arena = calloc(1, *bytes); /* calloc's alignment covers vfslam_init's 8 bytes; zeroed, so a
                                 * freed earlier arena handed back is not taken for a live one */
    if (*arena == NULL) return VFSLAM_ERR_OUT_OF_MEMORY;
    rc = vfslam_init(*arena, *bytes, lim, cfg, slam);
    if (rc != VFSLAM_OK) {
        free(*arena);
        *arena = NULL;
    }
    return rc;
}

/* The source handle: the file loaded whole, with the configuration of the batch reference (the
 * defaults, and the stream's outlier mode: the same problem as the stream's). */
static int load_source(const options *o, const vfslam_limits *lim, void **arena, vfslam_t **src)
{
    vfslam_config cfg;
    vfslam_file_report rep;
    size_t bytes;
    int rc;
    vfslam_config_default(&cfg);
    cfg.outliers = o->outliers;
    cfg.linear_solver = o->linear;
    rc = make_handle(lim, &cfg, arena, &bytes, src);
    if (rc != VFSLAM_OK) {
        fprintf(stderr, "vfslam-stream: init: %s\n", vfslam_strerror(rc));
        return rc;
    }
    rc = vfslam_file_load(*src, o->input, &rep);
    if (rc != VFSLAM_OK)
        fprintf(stderr, "vfslam-stream: %s\n", rep.message[0] ? rep.message : vfslam_strerror(rc));
    return rc;
}

/* The reference: the source handle, loaded whole and not solved yet, solved in one batch. */
static int batch_reference(vfslam_t *src, double *chi2, double *ms)
{
    vfslam_solve_stats st;
    double t0 = now_ms();
    int rc = vfslam_solve(src, &st);
    *ms = now_ms() - t0;
    if (rc == VFSLAM_OK) *chi2 = st.chi2_final;
    else fprintf(stderr, "vfslam-stream: batch reference: %s\n", vfslam_last_error(src));
    return rc;
}

/* --time-limit stopped the replay: the reference is the graph replayed so far, fed to a fresh
 * handle with the source's configuration and solved in one batch (the source handle holds the
 * whole file, which the stream never reached). */
static int batch_of_prefix(const options *o, const vfslam_limits *lim, const recording *r,
                           uint32_t n, double *chi2, double *ms)
{
    vfslam_config cfg;
    vfslam_solve_stats st;
    vfslam_t *h = NULL;
    void *arena = NULL;
    size_t bytes;
    uint32_t k;
    double t0;
    int rc;
    vfslam_config_default(&cfg);
    cfg.outliers = o->outliers;
    cfg.linear_solver = o->linear;
    cfg.policy = VFSLAM_POLICY_ON_DEMAND;
    rc = make_handle(lim, &cfg, &arena, &bytes, &h);
    if (rc != VFSLAM_OK) {
        fprintf(stderr, "vfslam-stream: init: %s\n", vfslam_strerror(rc));
        return rc;
    }
    for (k = 0; k < n && rc == VFSLAM_OK; ++k) rc = feed_keyframe(h, r, k, NULL, NULL);
    if (rc == VFSLAM_OK) {
        t0 = now_ms();
        rc = vfslam_solve(h, &st);
        *ms = now_ms() - t0;
        if (rc == VFSLAM_OK) *chi2 = st.chi2_final;
    }
    if (rc != VFSLAM_OK)
        fprintf(stderr, "vfslam-stream: batch reference of the replayed graph: %s\n",
                vfslam_last_error(h));
    free(arena);
    return rc;
}

/* --trace: one CSV line per replayed keyframe; iterations and start are empty when the update
 * did not solve. */
static int write_trace(const char *path, const recording *r, const replay *rp)
{
    uint32_t k;
    int ok;
    FILE *f = fopen(path, "w");
    if (f == NULL) return 0;
    fprintf(f, "index,keyframe_id,closure,solved,wall_ms,cpu_ms,gn_iterations,start,update_ms,"
               "solve_heap_peak_bytes\n");
    for (k = 0; k < rp->replayed; ++k) {
        const keyframe_step *s = &rp->kf[k];
        fprintf(f, "%u,%lld,%d,%d,%.6f,%.6f,", k, (long long)r->ids[k], s->closure, s->solved,
                s->wall_ms, s->cpu_ms);
        if (s->solved) fprintf(f, "%d,%s,", s->iterations, s->warm ? "warm" : "cold");
        else fputs(",,", f);
        fprintf(f, "%.6f,%lu\n", s->update_ms, (unsigned long)s->heap_peak);
    }
    ok = !ferror(f);
    return fclose(f) == 0 && ok;
}

/* Mean step time (wall, or CPU with cpu set) per tenth of the file's keyframes, of every keyframe
 * or of the closure keyframes only; NAN for a tenth with none replayed.  Tenths of the file, not
 * of the part replayed, so that a run cut by --time-limit keeps the same x axis. */
static void tenth_means(const replay *rp, uint32_t n_ids, int closures_only, int cpu,
                        double mean[10])
{
    double sum[10] = {0};
    uint32_t count[10] = {0}, k;
    int t;
    for (k = 0; k < rp->replayed; ++k) {
        const keyframe_step *s = &rp->kf[k];
        if (closures_only && !s->closure) continue;
        t = (int)((uint64_t)k * 10u / n_ids);
        sum[t] += cpu ? s->cpu_ms : s->wall_ms;
        count[t]++;
    }
    for (t = 0; t < 10; ++t) mean[t] = count[t] ? sum[t] / (double)count[t] : NAN;
}

static void json_array(const char *key, const double *v, int n, int digits)
{
    int k;
    printf(",\"%s\":[", key);
    for (k = 0; k < n; ++k) {
        if (k) putchar(',');
        if (isfinite(v[k])) printf("%.*g", digits, v[k]);
        else printf("null");
    }
    putchar(']');
}

/* The step times of the replayed keyframes with (closures set) or without a loop closure. */
static int split_steps(const replay *rp, int closures, series *out)
{
    uint32_t k;
    for (k = 0; k < rp->replayed; ++k)
        if (rp->kf[k].closure == (closures != 0) && !series_push(out, rp->kf[k].wall_ms))
            return 0;
    return 1;
}

int main(int argc, char **argv)
{
    options o;
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_config cfg;
    vfslam_file_report rep;
    vfslam_solve_stats fin;
    recording rec;
    replay rp;
    series step_closure = {NULL, 0, 0}, step_odometry = {NULL, 0, 0};
    double tenth_all[10], tenth_closure[10], tenth_cpu[10];
    vfslam_t *slam = NULL, *src = NULL;
    void *arena = NULL, *check_arena = NULL, *src_arena = NULL;
    size_t arena_bytes = 0;
    double chi2_stream = NAN, t0, final_ms, batch_chi2 = NAN, batch_ms = NAN;
    int rc, status = 1;

    memset(&o, 0, sizeof o);
    vfslam_config_default(&cfg);
    o.policy = VFSLAM_POLICY_LOOP_CLOSURE;
    o.every_n = cfg.policy_every_n;
    o.budget_ms = cfg.policy_budget_ms;
    o.outliers = cfg.outliers;
    o.linear = cfg.linear_solver;
    if (!parse_args(argc, argv, &o)) {
        usage(stderr);
        return 2;
    }
    memset(&rp, 0, sizeof rp);
    memset(&rec, 0, sizeof rec);
    rp.budget_ms = o.budget_ms;
    rp.time_limit_ms = o.time_limit_s * 1e3;

    rc = vfslam_file_scan(o.input, &lim, &rep);
    if (rc != VFSLAM_OK) {
        fprintf(stderr, "vfslam-stream: %s\n", rep.message[0] ? rep.message : vfslam_strerror(rc));
        return 1;
    }
    if (load_source(&o, &lim, &src_arena, &src) != VFSLAM_OK) goto done;
    rc = read_recording(src, &rec);
    if (rc != VFSLAM_OK) {
        fprintf(stderr, "vfslam-stream: out of memory\n");
        goto done;
    }
    if (!o.stats) { /* no batch reference: the replay has all it needs */
        free(src_arena);
        src_arena = NULL;
        src = NULL;
    }
    cfg.policy = o.policy;
    cfg.policy_every_n = (uint32_t)o.every_n;
    cfg.policy_budget_ms = o.budget_ms;
    cfg.outliers = o.outliers;
    cfg.linear_solver = o.linear;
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
    rp.kf = calloc(rec.n_ids + 1u, sizeof *rp.kf);
    if (rp.kf == NULL) {
        fprintf(stderr, "vfslam-stream: out of memory\n");
        goto done;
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
    if (o.stats && !rp.stopped_early && batch_reference(src, &batch_chi2, &batch_ms) != VFSLAM_OK)
        goto done;
    if (o.stats && rp.stopped_early) {
        free(src_arena); /* the whole file's handle: not the reference now, and its memory */
        src_arena = NULL;
        src = NULL;
        if (batch_of_prefix(&o, &lim, &rec, rp.replayed, &batch_chi2, &batch_ms) != VFSLAM_OK)
            goto done;
    }
    if (o.trace != NULL && !write_trace(o.trace, &rec, &rp)) {
        fprintf(stderr, "vfslam-stream: cannot write %s\n", o.trace);
        goto done;
    }
    if (rp.stopped_early)
        fprintf(stderr, "vfslam-stream: --time-limit %g s: stopped after %u of %u keyframes (next "
                        "id %lld); the final solve and chi2 are of the graph replayed so far\n",
                o.time_limit_s, rp.replayed, rec.n_ids, (long long)rec.ids[rp.replayed]);

    fprintf(stderr, "vfslam-stream: %s: %u keyframes, %u edges (%u loop closures on %u keyframes), "
                    "policy %s: %u solves (%u warm), %.3f ms/keyframe\n",
            o.input, rec.n_ids, rec.n_edges, rp.closures, rp.closure_keyframes,
            k_policies[o.policy], rp.solves, rp.warm_starts,
            rp.replayed ? rp.total_ms / rp.replayed : 0.0);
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
        json_string("linear", k_linear[o.linear]);
        printf(",\"every_n\":%lu", o.every_n);
        json_number("budget_ms", o.budget_ms, 6);
        printf(",\"keyframes\":%u,\"edges\":%u,\"gps\":%u,\"loop_closures\":%u,"
               "\"closure_keyframes\":%u,\"solves\":%u,\"failed_solves\":%u,\"warm_starts\":%u,"
               "\"gn_iterations\":%u,\"keyframes_without_pose\":%u",
               rec.n_ids, rec.n_edges, rec.n_gps, rp.closures, rp.closure_keyframes, rp.solves,
               rp.failed_solves, rp.warm_starts, rp.gn_iterations, rp.without_pose);
        json_number("total_ms", rp.total_ms, 6);
        /* per keyframe replayed: the file's count unless --time-limit stopped the replay */
        json_number("ms_per_keyframe", rp.replayed ? rp.total_ms / rp.replayed : NAN, 6);
        json_number("cpu_ms_per_keyframe", rp.replayed ? rp.cpu_total_ms / rp.replayed : NAN, 6);
        json_number("update_ms", rp.update_ms, 6);
        json_number("loop_ms", rp.loop_ms, 6);
        json_series("step", &rp.step);
        json_series("latency", &rp.solve);
        json_series("loop_closure_latency", &rp.closure);
        json_series("latency_warm", &rp.warm);
        json_series("latency_cold", &rp.cold);
        /* issue 16: the step (add_* + update) of keyframes with and without a loop closure, and
         * the mean step per tenth of the file's keyframes */
        if (!split_steps(&rp, 1, &step_closure) || !split_steps(&rp, 0, &step_odometry)) {
            fprintf(stderr, "vfslam-stream: out of memory\n");
            goto done;
        }
        json_series("step_closure", &step_closure);
        json_series("step_odometry", &step_odometry);
        tenth_means(&rp, rec.n_ids, 0, 0, tenth_all);
        tenth_means(&rp, rec.n_ids, 1, 0, tenth_closure);
        tenth_means(&rp, rec.n_ids, 0, 1, tenth_cpu);
        json_array("step_tenth_mean_ms", tenth_all, 10, 6);
        json_array("step_closure_tenth_mean_ms", tenth_closure, 10, 6);
        json_array("step_cpu_tenth_mean_ms", tenth_cpu, 10, 6);
        json_number("step_tenth_ratio_last_second", tenth_all[9] / tenth_all[1], 6);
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
        /* what chi2_batch is the optimum of: the whole file, or the part replayed */
        json_string("chi2_batch_scope", rp.stopped_early ? "replayed" : "file");
        json_number("chi2_stream_rel_batch", (chi2_stream - batch_chi2) / batch_chi2, 6);
        printf(",\"keyframes_replayed\":%u,\"stopped_early\":%s", rp.replayed,
               rp.stopped_early ? "true" : "false");
        if (rp.stopped_early)
            printf(",\"stopped_at_keyframe\":%u,\"stopped_at_keyframe_id\":%lld", rp.replayed,
                   (long long)rec.ids[rp.replayed]);
        else
            printf(",\"stopped_at_keyframe\":null,\"stopped_at_keyframe_id\":null");
        json_number("time_limit_s", o.time_limit_s > 0.0 ? o.time_limit_s : NAN, 6);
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
    free(rp.kf);
    free(step_closure.v);
    free(step_odometry.v);
    free(arena);
    free(check_arena);
    free(src_arena);
    recording_free(&rec);
    return status;
}
