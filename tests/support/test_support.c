#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "test_support.h"


typedef struct vt_arena_header {
    size_t bytes;
} vt_arena_header;

vfslam_t *vt_make(const vfslam_limits *limits, const vfslam_config *config)
{
    size_t bytes = vfslam_required_bytes(limits);
    void *buf;
    vfslam_t *slam = NULL;
    assert_true(bytes > 0);
    buf = malloc(bytes);
    assert_non_null(buf);
    assert_int_equal(vfslam_init(buf, bytes, limits, config, &slam), VFSLAM_OK);
    assert_ptr_equal((void *)slam, buf);
    return slam;
}

void vt_free(vfslam_t *slam)
{
    if (slam) assert_int_equal(vfslam_deinit(slam), VFSLAM_OK);
    free(slam); /* the handle sits at the start of its arena */
}

static vfslam_t *g_tracked[VT_MAX_TRACKED];

vfslam_t *vt_track(vfslam_t *slam)
{
    int k;
    for (k = 0; k < VT_MAX_TRACKED; ++k)
        if (g_tracked[k] == NULL) {
            g_tracked[k] = slam;
            return slam;
        }
    fail_msg("more than %d tracked handles", VT_MAX_TRACKED);
    return slam;
}

void vt_release(vfslam_t *slam)
{
    int k;
    for (k = 0; k < VT_MAX_TRACKED; ++k)
        if (g_tracked[k] == slam) g_tracked[k] = NULL;
    vt_free(slam);
}

int vt_release_tracked(void **state)
{
    int k;
    (void)state;
    for (k = 0; k < VT_MAX_TRACKED; ++k)
        if (g_tracked[k] != NULL) {
            vt_free(g_tracked[k]);
            g_tracked[k] = NULL;
        }
    return 0;
}

const char *vfs_test_tmpdir(void)
{
    static char dir[256];
    if (!dir[0]) {
        const char *base = getenv("TMPDIR");
        snprintf(dir, sizeof dir, "%s/vfslam-test-XXXXXX", base && *base ? base : "/tmp");
        if (!mkdtemp(dir)) {
            perror("mkdtemp");
            abort();
        }
    }
    return dir;
}

const char *vt_tmp_path(const char *name)
{
    static char paths[4][512];
    static int next;
    char *p = paths[next++ & 3];
    snprintf(p, sizeof paths[0], "%s/%s", vfs_test_tmpdir(), name);
    return p;
}

const char *vt_write_file(const char *name, const void *data, size_t len)
{
    const char *path = vt_tmp_path(name);
    FILE *fp = fopen(path, "wb");
    assert_non_null(fp);
    assert_int_equal(fwrite(data, 1, len, fp), len);
    assert_int_equal(fclose(fp), 0);
    return path;
}

char *vt_read_file(const char *path, size_t *size)
{
    FILE *fp = fopen(path, "rb");
    char *buf;
    long n;
    assert_non_null(fp);
    assert_int_equal(fseek(fp, 0, SEEK_END), 0);
    n = ftell(fp);
    assert_true(n >= 0);
    rewind(fp);
    buf = malloc((size_t)n + 1);
    assert_non_null(buf);
    assert_int_equal(fread(buf, 1, (size_t)n, fp), (size_t)n);
    fclose(fp);
    buf[n] = '\0';
    if (size) *size = (size_t)n;
    return buf;
}

static double wrap(double a)
{
    a = fmod(a + VT_PI, 2 * VT_PI);
    if (a < 0) a += 2 * VT_PI;
    return a - VT_PI;
}

void vt_pose_errors(const vfslam_t *slam, const int64_t *ids, const vfslam_pose *truth, uint32_t n,
                    double *max_pos, double *max_ang)
{
    double c = cos(truth[0].theta), s = sin(truth[0].theta);
    uint32_t k;
    *max_pos = *max_ang = 0.0;
    for (k = 0; k < n; ++k) {
        vfslam_pose est, ref;
        double dx = truth[k].x - truth[0].x, dy = truth[k].y - truth[0].y;
        assert_int_equal(vfslam_get_pose(slam, ids[k], &est, NULL), VFSLAM_OK);
        ref.x = c * dx + s * dy;
        ref.y = -s * dx + c * dy;
        ref.theta = truth[k].theta - truth[0].theta;
        *max_pos = fmax(*max_pos, hypot(est.x - ref.x, est.y - ref.y));
        *max_ang = fmax(*max_ang, fabs(wrap(est.theta - ref.theta)));
    }
}

vfslam_t *vt_sim_solve(const vfslam_sim_config *sc, vfslam_method method, vfslam_weighting weighting,
                       vfslam_sim_graph *graph, vfslam_solve_stats *stats)
{
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_config cfg;
    vfslam_t *slam;
    int rc;
    assert_int_equal(vfslam_sim_generate(sc, graph), VFSLAM_OK);
    lim = vfslam_sim_limits(graph);
    vfslam_config_default(&cfg);
    cfg.method = method;
    cfg.weighting = weighting;
    slam = vt_make(&lim, &cfg);
    assert_int_equal(vfslam_sim_feed(graph, slam, 0), VFSLAM_OK);
    rc = vfslam_solve(slam, stats);
    if (rc != VFSLAM_OK) fprintf(stderr, "solve: %s\n", vfslam_last_error(slam));
    assert_int_equal(rc, VFSLAM_OK);
    return slam;
}

void vt_diag_info(double info[6], double a, double b, double c)
{
    info[0] = a; info[1] = 0; info[2] = 0;
    info[3] = b; info[4] = 0; info[5] = c;
}

vfslam_edge vt_edge(int64_t from, int64_t to, double dx, double dy, double dtheta)
{
    vfslam_edge e;
    memset(&e, 0, sizeof e);
    e.from_id = from;
    e.to_id = to;
    e.dx = dx;
    e.dy = dy;
    e.dtheta = dtheta;
    vt_diag_info(e.information, 100.0, 100.0, 400.0);
    e.sensor = VFSLAM_SENSOR_ODOMETRY;
    return e;
}

void vt_check_code(int actual, int expected, const char *expr, const char *file, int line)
{
    if (actual != expected) {
        print_error("%s:%d: %s returned %d (%s), expected %d (%s)\n", file, line, expr, actual,
                    vfslam_strerror(actual), expected, vfslam_strerror(expected));
        _fail(file, line);
    }
}

const char *vt_dataset(const char *name)
{
    static char path[1024];
    const char *dir = getenv("VFSLAM_DATASETS");
    FILE *f;
    snprintf(path, sizeof path, "%s/%s", dir && *dir ? dir : "../shared/datasets", name);
    f = fopen(path, "r");
    if (!f) return NULL;
    fclose(f);
    return path;
}

const char *vt_require_dataset(const char *name)
{
    const char *path = vt_dataset(name);
    if (path == NULL) {
        static char why[1200];
        const char *dir = getenv("VFSLAM_DATASETS");
        snprintf(why, sizeof why, "%s not found under %s", name, dir && *dir ? dir : "../shared/datasets");
        vt_skip(why);
    }
    return path;
}

static int g_skipped;

void vt_skip_at(const char *why, const char *file, int line)
{
    const char *ci = getenv("CI");
    if (ci != NULL && strcmp(ci, "true") == 0) {
        print_error("%s:%d: %s (CI=true: every part must be present, a skip is a failure)\n", file,
                    line, why);
        _fail(file, line);
    }
    print_message("SKIP: %s\n", why);
    g_skipped = 1;
    _skip(file, line);
}

/* VT_TEST_ONLY=name runs the one test of that name (a ctest entry per case, tests/lcm.cmake); a
 * name that matches none is a failure, so a renamed test cannot turn its entry silently green. */
int vt_run_tests(const char *group, const struct CMUnitTest *tests, size_t count,
                 CMFixtureFunction setup, CMFixtureFunction teardown)
{
    const char *only = getenv("VT_TEST_ONLY");
    int failed;
    size_t k;
    if (only != NULL && *only != '\0') {
        for (k = 0; k < count && strcmp(tests[k].name, only) != 0; ++k) {}
        if (k == count) {
            fprintf(stderr, "VT_TEST_ONLY=%s: no test of that name in %s\n", only, group);
            return 1;
        }
        tests += k;
        count = 1;
    }
    failed = _cmocka_run_group_tests(group, tests, count, setup, teardown);
    return failed != 0 ? 1 : g_skipped ? VT_SKIP_CODE : 0;
}

uint64_t vt_next(vt_rng *r)
{
    /* xorshift64* (Vigna 2016); a zero state would stay zero, so it starts from an odd constant */
    uint64_t x = r->s ? r->s : 0x9e3779b97f4a7c15ull;
    x ^= x >> 12; x ^= x << 25; x ^= x >> 27;
    r->s = x;
    return x * 2685821657736338717ull;
}

double vt_uniform(vt_rng *r)
{
    return (double)(vt_next(r) >> 11) * (1.0 / 9007199254740992.0);
}

double vt_normal(vt_rng *r)
{
    double u = vt_uniform(r), v = vt_uniform(r);
    if (u < 1e-300) u = 1e-300;
    return sqrt(-2.0 * log(u)) * cos(2.0 * VT_PI * v);
}

void vt_graph_init(vt_graph *g, uint32_t n, uint32_t mcap)
{
    g->n = n;
    g->m = 0;
    g->mcap = mcap;
    g->ids = calloc(n, sizeof *g->ids);
    g->truth = calloc(n, sizeof *g->truth);
    g->edges = calloc(mcap ? mcap : 1, sizeof *g->edges);
    assert_true(g->ids && g->truth && g->edges);
}

void vt_graph_free(vt_graph *g)
{
    free(g->ids);
    free(g->truth);
    free(g->edges);
}

void vt_graph_edge(vt_graph *g, uint32_t i, uint32_t j, double sxy, double sth, double noise, vt_rng *r)
{
    vfslam_pose a = g->truth[i], b = g->truth[j];
    double c = cos(a.theta), s = sin(a.theta), dx = b.x - a.x, dy = b.y - a.y;
    vfslam_edge *e = &g->edges[g->m];
    assert_true(g->m < g->mcap);
    e->from_id = g->ids[i];
    e->to_id = g->ids[j];
    e->dx = c * dx + s * dy + (noise > 0 ? noise * sxy * vt_normal(r) : 0.0);
    e->dy = -s * dx + c * dy + (noise > 0 ? noise * sxy * vt_normal(r) : 0.0);
    e->dtheta = wrap(b.theta - a.theta + (noise > 0 ? noise * sth * vt_normal(r) : 0.0));
    vt_diag_info(e->information, 1.0 / (sxy * sxy), 1.0 / (sxy * sxy), 1.0 / (sth * sth));
    e->sensor = (i + 1 == j) ? VFSLAM_SENSOR_ODOMETRY : VFSLAM_SENSOR_LOOP_CLOSURE;
    g->m++;
}

vfslam_t *vt_graph_load(const vt_graph *g, const vfslam_config *cfg)
{
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_t *slam;
    uint32_t k;
    lim.max_nodes = g->n;
    lim.max_edges = g->m ? g->m : 1;
    lim.max_gps_fixes = 0;
    slam = vt_make(&lim, cfg);
    for (k = 0; k < g->n; ++k) assert_int_equal(vfslam_add_keyframe(slam, g->ids[k], k), VFSLAM_OK);
    for (k = 0; k < g->m; ++k) {
        int rc = vfslam_add_edge(slam, &g->edges[k]);
        if (rc != VFSLAM_OK) fprintf(stderr, "edge %u: %s\n", k, vfslam_last_error(slam));
        assert_int_equal(rc, VFSLAM_OK);
    }
    return slam;
}

vfslam_t *vt_graph_solve(const vt_graph *g, const vfslam_config *cfg, vfslam_solve_stats *st)
{
    vfslam_t *slam = vt_graph_load(g, cfg);
    int rc = vfslam_solve(slam, st);
    if (rc != VFSLAM_OK) fprintf(stderr, "solve: %s\n", vfslam_last_error(slam));
    assert_int_equal(rc, VFSLAM_OK);
    return slam;
}
