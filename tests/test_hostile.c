/*
 * Hostile conditions (issue #9) that tests/test_ingest.c and tests/test_no_malloc.c do not cover:
 *
 *   - allocation failure injected into every allocation of a solve (the k-th fails, k = 1..N,
 *     once and from then on), for every method, linear solver and outlier mode: a documented
 *     error, nothing leaked, the previous solution readable bit for bit, and a healthy solve
 *     afterwards equal to the original bit for bit;
 *   - the same for vfslam_file_load into a handle that already holds a solved graph;
 *   - "nothing accepted is lost": a mixed, hostile sequence driven to every capacity limit with
 *     failing solves in between, against a ledger of every accepted call;
 *   - 10^6 duplicate edges between one pair of keyframes, solved by every method;
 *   - a graph of one node, and graphs with no edges, through every method and setting;
 *   - singular, nearly singular, huge, tiny, denormal and anisotropic information, through every
 *     method and setting;
 *   - every file under tests/corpus/ and fuzz/corpus/ replayed through the loader harness and the
 *     API-sequence decoder that the fuzzers use (fuzz/api_sequence.c).
 *
 * The allocator: tests/support/fault_alloc.c, linked in, defines malloc, calloc, realloc and free
 * for the process, so every allocation, CSparse's and libc's included, can be counted and made to
 * fail, in the plain and in the sanitizer build.
 *
 * `test_hostile` runs the suite.  `test_hostile --regression NAME` runs the check for one library
 * bug these tests or the fuzzers found, in a child process so that a crash is a failed check
 * (tests/hostile.cmake registers each as test_hostile_fixed_NAME); `--list` names them.  Every
 * one is fixed; a bug found and not fixed at once gets its check here first, registered WILL_FAIL.
 */
#define _GNU_SOURCE 1 /* fork, alarm */

#include <dirent.h>
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include "test_support.h"

#include "api_sequence.h"
#include "fault_alloc.h"
#include "vfslam/io.h"

#if defined(__SANITIZE_ADDRESS__)
#define VFT_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define VFT_ASAN 1
#endif
#endif

/* --- helpers ----------------------------------------------------------------------------------- */

/* vfz_api_sequence or vfz_g2o_reader (fuzz/api_sequence.h) */
typedef vfz_harness harness_fn;

#define PI 3.14159265358979323846


static const vfslam_method k_methods[3] = {VFSLAM_METHOD_SEED, VFSLAM_METHOD_DECOUPLED,
                                           VFSLAM_METHOD_FULL};
static const char *const k_method_names[3] = {"seed", "decoupled", "full"};

/* The settings every "through every method" test sweeps: method x linear solver x weighting x
 * outlier mode (24 combinations). */
static vfslam_config setting(unsigned k)
{
    vfslam_config c;
    vfslam_config_default(&c);
    c.method = k_methods[k % 3];
    c.linear_solver = (k / 3) % 2 ? VFSLAM_LINEAR_QR : VFSLAM_LINEAR_CHOLESKY;
    c.weighting = (k / 6) % 2 ? VFSLAM_WEIGHTS_SCALAR : VFSLAM_WEIGHTS_COVARIANCE;
    c.outliers = (k / 12) % 2 ? VFSLAM_OUTLIERS_KEEP : VFSLAM_OUTLIERS_REJECT;
    return c;
}
#define N_SETTINGS 24u

static void setting_name(unsigned k, char *out, size_t len)
{
    vfslam_config c = setting(k);
    snprintf(out, len, "%s/%s/%s/%s", k_method_names[k % 3],
             c.linear_solver == VFSLAM_LINEAR_QR ? "qr" : "cholesky",
             c.weighting == VFSLAM_WEIGHTS_SCALAR ? "scalar" : "covariance",
             c.outliers == VFSLAM_OUTLIERS_KEEP ? "keep" : "reject");
}

static vfslam_limits limits_of(uint32_t nodes, uint32_t edges, uint32_t gps)
{
    vfslam_limits l = {0, 0, 0, 0, 0};
    l.max_nodes = nodes;
    l.max_edges = edges;
    l.max_gps_fixes = gps;
    return l;
}

/* Handles still open when an assertion jumps out of a test are freed by the teardown: the shared
 * registry of tests/support (vt_track), under this file's short names. */
static vfslam_t *track(vfslam_t *slam) { return vt_track(slam); }
static void release(vfslam_t *slam) { vt_release(slam); }

static int teardown(void **state)
{
    vt_alloc_disarm();
    return vt_release_tracked(state);
}

static vfslam_t *make(uint32_t nodes, uint32_t edges, uint32_t gps, const vfslam_config *cfg)
{
    vfslam_limits l = limits_of(nodes, edges, gps);
    if (cfg) { /* sized for exactly the §6 search the config asks for */
        l.max_outlier_paths = cfg->outlier_max_paths;
        l.max_outlier_path_edges = cfg->outlier_max_path_edges;
    }
    return track(vt_make(&l, cfg));
}

/* Everything a solve commits, as the public API shows it, to compare bit for bit. */
typedef struct solution {
    uint32_t n, m;
    int64_t *id;
    int *pose_rc;
    vfslam_pose_source *source;
    vfslam_pose *pose;
    vfslam_edge_status *status;
    int chi2_rc, georef_rc, due;
    double chi2;
    vfslam_georef georef;
    uint32_t edges, gps;
} solution;

static void solution_free(solution *s)
{
    free(s->id);
    free(s->pose_rc);
    free(s->source);
    free(s->pose);
    free(s->status);
    memset(s, 0, sizeof *s);
}

static void solution_take(const vfslam_t *slam, solution *s)
{
    uint32_t k;
    memset(s, 0, sizeof *s);
    s->n = vfslam_node_count(slam);
    s->m = vfslam_edge_count(slam);
    s->edges = s->m;
    s->gps = vfslam_gps_count(slam);
    s->id = calloc(s->n + 1, sizeof *s->id);
    s->pose_rc = calloc(s->n + 1, sizeof *s->pose_rc);
    s->source = calloc(s->n + 1, sizeof *s->source);
    s->pose = calloc(s->n + 1, sizeof *s->pose);
    s->status = calloc(s->m + 1, sizeof *s->status);
    assert_true(s->id && s->pose_rc && s->source && s->pose && s->status);
    for (k = 0; k < s->n; ++k) {
        assert_code(vfslam_node_id(slam, k, &s->id[k]), VFSLAM_OK);
        s->pose_rc[k] = vfslam_get_pose(slam, s->id[k], &s->pose[k], &s->source[k]);
    }
    for (k = 0; k < s->m; ++k) assert_code(vfslam_get_edge_status(slam, k, &s->status[k]), VFSLAM_OK);
    s->chi2 = 0.0;
    s->chi2_rc = vfslam_chi2(slam, &s->chi2);
    memset(&s->georef, 0, sizeof s->georef);
    s->georef_rc = vfslam_get_georef(slam, &s->georef);
    s->due = vfslam_solve_due(slam);
}

/* 1 if the same bit for bit, else 0 with a description. */
static int solution_same(const solution *a, const solution *b, char *why, size_t len)
{
    uint32_t k;
    if (a->n != b->n || a->m != b->m || a->gps != b->gps) {
        snprintf(why, len, "counts %u/%u/%u vs %u/%u/%u", a->n, a->m, a->gps, b->n, b->m, b->gps);
        return 0;
    }
    for (k = 0; k < a->n; ++k)
        if (a->id[k] != b->id[k] || a->pose_rc[k] != b->pose_rc[k] || a->source[k] != b->source[k] ||
            !vt_same_bits(a->pose[k].x, b->pose[k].x) || !vt_same_bits(a->pose[k].y, b->pose[k].y) ||
            !vt_same_bits(a->pose[k].theta, b->pose[k].theta)) {
            snprintf(why, len, "node %u (id %lld): rc %d/%d source %d/%d (%.17g %.17g %.17g) vs "
                               "(%.17g %.17g %.17g)",
                     k, (long long)a->id[k], a->pose_rc[k], b->pose_rc[k], (int)a->source[k],
                     (int)b->source[k], a->pose[k].x, a->pose[k].y, a->pose[k].theta, b->pose[k].x,
                     b->pose[k].y, b->pose[k].theta);
            return 0;
        }
    for (k = 0; k < a->m; ++k) {
        const vfslam_edge_status *x = &a->status[k], *y = &b->status[k];
        if (x->verdict != y->verdict || !vt_same_bits(x->chi2, y->chi2) || x->paths != y->paths ||
            x->paths_disagreeing != y->paths_disagreeing || strcmp(x->reason, y->reason) != 0) {
            snprintf(why, len, "edge %u status: verdict %d/%d chi2 %.9g/%.9g", k, (int)x->verdict,
                     (int)y->verdict, x->chi2, y->chi2);
            return 0;
        }
    }
    if (a->chi2_rc != b->chi2_rc || !vt_same_bits(a->chi2, b->chi2)) {
        snprintf(why, len, "chi2 rc %d/%d %.17g/%.17g", a->chi2_rc, b->chi2_rc, a->chi2, b->chi2);
        return 0;
    }
    if (a->georef_rc != b->georef_rc ||
        (a->georef_rc == VFSLAM_OK &&
         (!vt_same_bits(a->georef.scale, b->georef.scale) || !vt_same_bits(a->georef.rotation, b->georef.rotation) ||
          !vt_same_bits(a->georef.east, b->georef.east) || !vt_same_bits(a->georef.north, b->georef.north)))) {
        snprintf(why, len, "georef rc %d/%d", a->georef_rc, b->georef_rc);
        return 0;
    }
    if (a->due != b->due) {
        snprintf(why, len, "solve_due %d/%d", a->due, b->due);
        return 0;
    }
    return 1;
}

static void assert_same_solution(const solution *a, const solution *b, const char *what)
{
    char why[400];
    if (!solution_same(a, b, why, sizeof why)) {
        print_error("%s: %s\n", what, why);
        fail();
    }
}

/* Every node SOLVED with a finite pose, and every edge judged. */
static void assert_solved_finite(const vfslam_t *slam, const char *what)
{
    uint32_t k;
    for (k = 0; k < vfslam_node_count(slam); ++k) {
        int64_t id;
        vfslam_pose p;
        vfslam_pose_source src = VFSLAM_POSE_NONE;
        assert_code(vfslam_node_id(slam, k, &id), VFSLAM_OK);
        assert_code(vfslam_get_pose(slam, id, &p, &src), VFSLAM_OK);
        if (src != VFSLAM_POSE_SOLVED || !isfinite(p.x) || !isfinite(p.y) || !isfinite(p.theta)) {
            print_error("%s: node %lld source %d pose (%g, %g, %g)\n", what, (long long)id, (int)src,
                        p.x, p.y, p.theta);
            fail();
        }
    }
    for (k = 0; k < vfslam_edge_count(slam); ++k) {
        vfslam_edge_status st;
        assert_code(vfslam_get_edge_status(slam, k, &st), VFSLAM_OK);
        assert_true(st.verdict != VFSLAM_VERDICT_UNCHECKED);
    }
}

/* A documented failure code of vfslam_solve (include/vfslam/vfslam.h). */
static int solve_code_documented(int rc)
{
    return rc == VFSLAM_ERR_DISCONNECTED || rc == VFSLAM_ERR_RANK_DEFICIENT ||
           rc == VFSLAM_ERR_NUMERICAL || rc == VFSLAM_ERR_OUT_OF_MEMORY || rc == VFSLAM_ERR_EMPTY;
}

/* The test graph of the allocation sweeps: a small simulated city with GPS fixes and false loop
 * closures, so that every stage of every method (§5 georeference, §6 outliers, LM) allocates. */
static vfslam_sim_graph g_city;

static int setup_city(void)
{
    vfslam_sim_config sc;
    vfslam_sim_config_default(&sc);
    sc.keyframes = 80;
    sc.grid_blocks = 3;
    sc.seed = 11;
    sc.loop_probability = 0.6;
    sc.gps_every = 8;
    sc.false_loop_fraction = 0.25;
    return vfslam_sim_generate(&sc, &g_city) == VFSLAM_OK ? 0 : -1;
}

static int group_setup(void **state)
{
    (void)state;
    return setup_city();
}

static int group_teardown(void **state)
{
    (void)state;
    vfslam_sim_free(&g_city);
    return 0;
}

/* 1: lay city arenas out on a buffer full of a double's bits, not what malloc returned */
static int g_fill_arenas;

static vfslam_t *city_handle(const vfslam_config *cfg)
{
    vfslam_limits l = vfslam_sim_limits(&g_city);
    size_t bytes = vfslam_required_bytes(&l);
    vfslam_t *slam;
    if (g_fill_arenas) {
        double *buf = malloc(bytes), v = 0.22;
        size_t k;
        assert_non_null(buf);
        for (k = 0; k < bytes / sizeof v; ++k) buf[k] = v;
        assert_code(vfslam_init(buf, bytes, &l, cfg, &slam), VFSLAM_OK);
        track(slam);
    } else {
        slam = track(vt_make(&l, cfg));
    }
    assert_code(vfslam_sim_feed(&g_city, slam, 1), VFSLAM_OK);
    return slam;
}

/* --- allocation failure in a solve ------------------------------------------------------------- */

/* The wrappers are live in this executable (else every "nothing leaked" below proves nothing). */
static void test_allocator_wrapper_counts_and_fails(void **state)
{
    void *volatile p, *volatile q;
    size_t live0 = vt_alloc_live(), live1;
    (void)state;
    p = malloc(1000);
    assert_non_null(p);
    live1 = vt_alloc_live();
    assert_true(live1 >= live0 + 1000);
    vt_alloc_arm(2, 0);
    q = malloc(10);
    assert_non_null(q);
    free(q);
    q = calloc(3, 10);
    assert_null(q);
    assert_int_equal(errno, ENOMEM);
    q = malloc(10);
    assert_non_null(q);
    free(q);
    assert_int_equal(vt_alloc_failed(), 1);
    vt_alloc_arm(1, 1);
    /* every result goes through a volatile: clang may drop an allocation whose result is only
     * compared with NULL, and fold the comparison as if it had succeeded */
    q = realloc(p, 5000);
    assert_null(q); /* p stays valid */
    q = malloc(1);
    assert_null(q);
    vt_alloc_disarm();
    free(p);
    assert_true(vt_alloc_live() == live0);
}

typedef struct oom_tally {
    unsigned long solves, tolerated, misclassified, leaks, changed, absorbed_different;
} oom_tally;

/*
 * One setting: a healthy solve (the reference), then for k = 1..N (N: allocation calls of the
 * healthy solve) a solve whose k-th allocation fails (once, or from then on).  After each: the
 * code, the state, the heap; after the sweep a healthy solve must equal the reference.  The
 * first leak, code other than OUT_OF_MEMORY, or OK with another result fails the test; `t`
 * counts what was seen.
 */
static void oom_sweep_setting(const vfslam_config *cfg, const char *name, oom_tally *t)
{
    vfslam_t *slam = city_handle(cfg);
    solution ref, now;
    unsigned long n_calls, k;
    int persistent, rc;
    size_t live0;

    vt_alloc_arm(0, 0);
    rc = vfslam_solve(slam, NULL);
    n_calls = vt_alloc_calls();
    vt_alloc_disarm();
    if (rc != VFSLAM_OK) {
        print_error("%s: healthy solve failed: %s\n", name, vfslam_last_error(slam));
        fail();
    }
    if (n_calls == 0) {
        print_error("%s: a solve made no allocation call: the injection proves nothing\n", name);
        fail();
    }
    solution_take(slam, &ref);

    for (persistent = 0; persistent <= 1; ++persistent)
        for (k = 1; k <= n_calls; ++k) {
            char why[400];
            live0 = vt_alloc_live();
            vt_alloc_arm(k, persistent);
            rc = vfslam_solve(slam, NULL);
            vt_alloc_disarm();
            t->solves++;
            if (vt_alloc_live() != live0) {
                t->leaks++;
                print_error("%s: allocation %lu of %lu failed%s: solve returned %d and kept %ld bytes\n",
                            name, k, n_calls, persistent ? " (and every later one)" : "", rc,
                            (long)(vt_alloc_live() - live0));
                fail();
            }
            solution_take(slam, &now);
            if (rc == VFSLAM_OK) {
                /* an allocation failure the solve absorbed (libc and CSparse have fallbacks):
                 * then the result must be the reference's */
                t->tolerated++;
                if (!solution_same(&ref, &now, why, sizeof why)) {
                    /* (regression oom_absorbed_by_second_start: the full method's second start
                     * once dropped an OUT_OF_MEMORY and kept the first start's poses) */
                    t->absorbed_different++;
                    print_error("%s: allocation %lu of %lu failed%s, the solve said OK with another "
                                "result: %s\n",
                                name, k, n_calls, persistent ? " (and every later one)" : "", why);
                    fail();
                }
            } else {
                if (!solve_code_documented(rc)) {
                    print_error("%s: allocation %lu failed: undocumented code %d (%s: %s)\n", name, k,
                                rc, vfslam_strerror(rc), vfslam_last_error(slam));
                    fail();
                }
                if (vfslam_last_error(slam)[0] == '\0') {
                    print_error("%s: allocation %lu failed: code %d without a message\n", name, k, rc);
                    fail();
                }
                if (rc != VFSLAM_ERR_OUT_OF_MEMORY) {
                    t->misclassified++;
                    print_error("%s: allocation %lu failed, the solve said %d (%s), not "
                                "OUT_OF_MEMORY: \"%s\"\n",
                                name, k, rc, vfslam_strerror(rc), vfslam_last_error(slam));
                    fail();
                }
                /* the last good state, bit for bit */
                if (!solution_same(&ref, &now, why, sizeof why)) {
                    t->changed++;
                    print_error("%s: allocation %lu failed (%d): the previous solution changed: %s\n",
                                name, k, rc, why);
                    fail();
                }
            }
            solution_free(&now);
        }

    /* healthy again: the same answer as before any failure */
    rc = vfslam_solve(slam, NULL);
    if (rc != VFSLAM_OK) {
        print_error("%s: healthy solve after the sweep failed: %s\n", name, vfslam_last_error(slam));
        fail();
    }
    solution_take(slam, &now);
    assert_same_solution(&ref, &now, name);
    solution_free(&now);
    solution_free(&ref);
    release(slam);
}

/* Every setting, every allocation of its solve. */
static void oom_sweep(void)
{
    oom_tally t;
    unsigned k;
    memset(&t, 0, sizeof t);
    for (k = 0; k < N_SETTINGS; ++k) {
        vfslam_config cfg = setting(k);
        char name[64];
        setting_name(k, name, sizeof name);
        oom_sweep_setting(&cfg, name, &t);
    }
    {
        /* the certificate's allocations too: the default method with the restart, the seed
         * method (farther from the chordal optimum) with the check */
        vfslam_config cfg = setting(2);
        cfg.certify = VFSLAM_CERTIFY_RESTART;
        oom_sweep_setting(&cfg, "full + certify restart", &t);
        cfg = setting(0);
        cfg.certify = VFSLAM_CERTIFY_CHECK;
        oom_sweep_setting(&cfg, "seed + certify check", &t);
    }
    print_message("allocation sweep: %lu failing solves; %lu said OK with the same result (an "
                  "allocation libc or CSparse can do without)\n",
                  t.solves, t.tolerated);
    /* most failed allocations must fail the solve: a solve that absorbed them all would pass
     * every check above without one refusal */
    assert_true(t.solves > 0 && t.tolerated < t.solves / 2);
}

/* Documented codes, the last good state, the healthy re-solve. */
static void test_solve_allocation_failure_every_call_every_setting(void **state)
{
    (void)state;
    oom_sweep();
}

/*
 * REGRESSION oom_free_uninitialised_cholesky: src/linalg/lsq.c vfs_lsq_analyze() took L->F from
 * the solve scratch and returned OUT_OF_MEMORY when cs_di_schol() failed *before* it zeroed L->F;
 * vfs_lsq_free() then read L->F->Lx from uninitialised scratch (what earlier stages left there)
 * and free()d it: heap corruption.  Found by this sweep under AddressSanitizer ("attempting to
 * call __sanitizer_get_allocated_size() for pointer which is not owned: 0x3fcc42fba2e15b6f", a
 * double's bits; stack vfs_chol_free <- vfs_lsq_free <- vfs_lsq_solve_once <- solve_axes).  The
 * arena is filled with that pattern first, so that a Release build would crash too.  The same
 * sweep found a Cholesky out of memory reported as RANK_DEFICIENT, and the full method's second
 * start returning OK with the first start's poses after an allocation failed (fixed: solve.c
 * second_start() passes resource failures on); the sweep above guards both.
 */
static void regression_oom_free_uninitialised_cholesky(void **state)
{
    (void)state;
    g_fill_arenas = 1;
    oom_sweep();
    g_fill_arenas = 0;
}

/* --- allocation failure in a file load -------------------------------------------------------- */

static const char *city_file(void)
{
    static char path[512];
    if (path[0] == '\0') {
        snprintf(path, sizeof path, "%s/hostile-city.g2o", vfs_test_tmpdir());
        assert_code(vfslam_sim_write_g2o(&g_city, path), VFSLAM_OK);
    }
    return path;
}

/* A handle that already holds something to keep: a solved triangle on ids the file does not
 * use, and one keyframe the file does use (id 0: reused, not added twice). */
static vfslam_t *preloaded_handle(void)
{
    vfslam_limits l = vfslam_sim_limits(&g_city);
    vfslam_t *slam;
    vfslam_edge e;
    l.max_nodes += 3;
    l.max_edges += 3;
    l.max_gps_fixes += 1;
    slam = track(vt_make(&l, NULL));
    assert_code(vfslam_add_keyframe(slam, -100, 0.5), VFSLAM_OK);
    assert_code(vfslam_add_keyframe(slam, -101, 0.75), VFSLAM_OK);
    assert_code(vfslam_add_keyframe(slam, 0, 1.0), VFSLAM_OK);
    e = vt_edge(-100, -101, 1.0, 0.0, 0.1);
    assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
    e = vt_edge(-101, 0, 1.0, 0.1, 0.2);
    assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
    e = vt_edge(-100, 0, 2.0, 0.3, 0.3);
    e.sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
    assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
    assert_code(vfslam_solve(slam, NULL), VFSLAM_OK);
    return slam;
}

/* The edges and fixes read back, as a comparable blob. */
static void assert_same_graph(const vfslam_t *a, const vfslam_t *b, const char *what)
{
    uint32_t k;
    assert_int_equal(vfslam_node_count(a), vfslam_node_count(b));
    assert_int_equal(vfslam_edge_count(a), vfslam_edge_count(b));
    assert_int_equal(vfslam_gps_count(a), vfslam_gps_count(b));
    for (k = 0; k < vfslam_node_count(a); ++k) {
        int64_t x, y;
        double s, t;
        assert_code(vfslam_node_id(a, k, &x), VFSLAM_OK);
        assert_code(vfslam_node_id(b, k, &y), VFSLAM_OK);
        assert_code(vfslam_node_timestamp(a, x, &s), VFSLAM_OK);
        assert_code(vfslam_node_timestamp(b, y, &t), VFSLAM_OK);
        if (x != y || !vt_same_bits(s, t)) {
            print_error("%s: keyframe %u differs\n", what, k);
            fail();
        }
    }
    for (k = 0; k < vfslam_edge_count(a); ++k) {
        vfslam_edge x, y;
        memset(&x, 0, sizeof x);
        memset(&y, 0, sizeof y);
        assert_code(vfslam_get_edge(a, k, &x), VFSLAM_OK);
        assert_code(vfslam_get_edge(b, k, &y), VFSLAM_OK);
        if (memcmp(&x, &y, sizeof x) != 0) {
            print_error("%s: edge %u differs\n", what, k);
            fail();
        }
    }
    for (k = 0; k < vfslam_gps_count(a); ++k) {
        vfslam_gps_fix x, y;
        memset(&x, 0, sizeof x);
        memset(&y, 0, sizeof y);
        assert_code(vfslam_get_gps(a, k, &x), VFSLAM_OK);
        assert_code(vfslam_get_gps(b, k, &y), VFSLAM_OK);
        if (x.node_id != y.node_id || x.is_local != y.is_local || !vt_same_bits(x.east_m, y.east_m) ||
            !vt_same_bits(x.north_m, y.north_m) || !vt_same_bits(x.std_m, y.std_m)) {
            print_error("%s: GPS fix %u differs\n", what, k);
            fail();
        }
    }
}

static void test_load_allocation_failure_every_call(void **state)
{
    const char *path = city_file();
    vfslam_t *healthy = preloaded_handle(), *slam = preloaded_handle();
    solution before, now;
    vfslam_file_report rep;
    unsigned long n_calls, k, errors = 0, absorbed = 0;
    int persistent, rc;
    (void)state;

    vt_alloc_arm(0, 0);
    rc = vfslam_file_load(healthy, path, &rep);
    n_calls = vt_alloc_calls();
    vt_alloc_disarm();
    assert_code(rc, VFSLAM_OK);
    assert_true(n_calls > 0);
    solution_take(slam, &before);

    for (persistent = 0; persistent <= 1; ++persistent)
        for (k = 1; k <= n_calls; ++k) {
            char why[400];
            size_t live0 = vt_alloc_live();
            vt_alloc_arm(k, persistent);
            rc = vfslam_file_load(slam, path, &rep);
            vt_alloc_disarm();
            if (vt_alloc_live() != live0) {
                print_error("allocation %lu of a load failed: load returned %d and kept %ld bytes\n", k,
                            rc, (long)(vt_alloc_live() - live0));
                fail();
            }
            if (rc == VFSLAM_OK) {
                /* absorbed (qsort falls back to an in-place sort): the same graph as the healthy
                 * load, then back to the preloaded state for the next round */
                absorbed++;
                assert_same_graph(healthy, slam, "a load that absorbed an allocation failure");
                release(slam);
                slam = preloaded_handle();
                continue;
            }
            errors++;
            if (rc != VFSLAM_ERR_OUT_OF_MEMORY && rc != VFSLAM_ERR_IO) {
                print_error("allocation %lu of a load failed: code %d (%s) \"%s\"\n", k, rc,
                            vfslam_strerror(rc), rep.message);
                fail();
            }
            assert_true(rep.message[0] != '\0');
            assert_non_null(strstr(vfslam_last_error(slam), rep.message));
            solution_take(slam, &now);
            if (!solution_same(&before, &now, why, sizeof why)) {
                print_error("allocation %lu of a load failed (%d): the handle changed: %s\n", k, rc, why);
                fail();
            }
            solution_free(&now);
        }
    print_message("load sweep: %lu allocation calls, %lu failing loads refused, %lu absorbed\n", n_calls,
                  errors, absorbed);
    assert_true(errors > 0 && errors > absorbed);
    /* and healthy again */
    assert_code(vfslam_file_load(slam, path, &rep), VFSLAM_OK);
    assert_same_graph(healthy, slam, "the load after the sweep");
    solution_free(&before);
    release(slam);
    release(healthy);
}

/* --- nothing accepted is lost ------------------------------------------------------------------ */

typedef struct ledger {
    uint32_t nn, ne, ng;
    int64_t id[64];
    double ts[64];
    vfslam_edge edge[96];
    int64_t gid[16];
    double ge[16], gn[16], gs[16];
} ledger;

static void ledger_check(const vfslam_t *slam, const ledger *L, unsigned step)
{
    uint32_t k;
    if (vfslam_node_count(slam) != L->nn || vfslam_edge_count(slam) != L->ne ||
        vfslam_gps_count(slam) != L->ng) {
        print_error("step %u: counts %u/%u/%u, accepted %u/%u/%u\n", step, vfslam_node_count(slam),
                    vfslam_edge_count(slam), vfslam_gps_count(slam), L->nn, L->ne, L->ng);
        fail();
    }
    for (k = 0; k < L->nn; ++k) {
        int64_t id;
        double ts;
        assert_code(vfslam_node_id(slam, k, &id), VFSLAM_OK);
        assert_code(vfslam_node_timestamp(slam, id, &ts), VFSLAM_OK);
        if (id != L->id[k] || !vt_same_bits(ts, L->ts[k])) {
            print_error("step %u: keyframe %u lost\n", step, k);
            fail();
        }
    }
    for (k = 0; k < L->ne; ++k) {
        vfslam_edge e;
        memset(&e, 0, sizeof e);
        assert_code(vfslam_get_edge(slam, k, &e), VFSLAM_OK);
        if (memcmp(&e, &L->edge[k], sizeof e) != 0) {
            print_error("step %u: edge %u lost\n", step, k);
            fail();
        }
    }
    for (k = 0; k < L->ng; ++k) {
        vfslam_gps_fix f;
        assert_code(vfslam_get_gps(slam, k, &f), VFSLAM_OK);
        if (f.node_id != L->gid[k] || !vt_same_bits(f.east_m, L->ge[k]) || !vt_same_bits(f.north_m, L->gn[k]) ||
            !vt_same_bits(f.std_m, L->gs[k])) {
            print_error("step %u: GPS fix %u lost\n", step, k);
            fail();
        }
    }
}

/*
 * A robot's day with a hostile sensor: keyframes, odometry, loop closures and fixes, one in five
 * of them malformed (NaN, infinity, singular information, unknown ids, duplicates, self loops),
 * solves that fail on allocation, healthy solves, until every capacity is reached and then past
 * it.  After every call the handle holds exactly what was accepted, bit for bit, and after every
 * failed solve the last good solution is still readable, bit for bit.
 */
static void test_nothing_accepted_is_lost(void **state)
{
    static ledger L;
    vt_rng rng = {42};
    vfslam_t *slam = make(40, 64, 10, NULL);
    solution good, now;
    int have_good = 0, capacity_seen[3] = {0, 0, 0};
    unsigned step, good_solves = 0, out_of_memory = 0, kept_checked = 0;
    (void)state;
    memset(&L, 0, sizeof L);
    memset(&good, 0, sizeof good);
    for (step = 0; step < 600; ++step) {
        double u = vt_uniform(&rng);
        int hostile = vt_uniform(&rng) < 0.2, rc;
        if (u < 0.3) {
            int64_t id = hostile && L.nn > 0 ? L.id[(uint32_t)(vt_uniform(&rng) * L.nn)]
                                             : (int64_t)(1000 + step) * (step % 2 ? -1 : 1);
            double ts = hostile && vt_uniform(&rng) < 0.5 ? NAN : 0.1 * step;
            if (step == 7) id = INT64_MIN;
            if (step == 9) id = INT64_MAX;
            rc = vfslam_add_keyframe(slam, id, ts);
            if (rc == VFSLAM_OK) {
                L.id[L.nn] = id;
                L.ts[L.nn++] = ts;
                if (L.nn >= 2) {
                    /* its odometry, so the graph stays connected and solves can succeed (an edge
                     * slot is kept for each keyframe still to come, below) */
                    vfslam_edge e = vt_edge(L.id[L.nn - 2], id, 1.0, 0.1 * vt_normal(&rng), 0.1);
                    assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
                    L.edge[L.ne++] = e;
                }
            } else if (rc == VFSLAM_ERR_CAPACITY) {
                capacity_seen[0] = 1;
            }
        } else if (u < 0.75 && L.nn >= 2 && (L.ne + (40u - L.nn) < 64u || L.nn == 40u)) {
            uint32_t a = (uint32_t)(vt_uniform(&rng) * L.nn), b = (uint32_t)(vt_uniform(&rng) * L.nn);
            vfslam_edge e;
            if (!hostile && a == b) b = (a + 1) % L.nn;
            e = vt_edge(L.id[a], L.id[b], vt_normal(&rng), vt_normal(&rng), 0.3 * vt_normal(&rng));
            e.sensor = (vfslam_sensor)(step % VFSLAM_SENSOR_COUNT);
            if (hostile) switch (step % 5) {
                case 0: e.dx = NAN; break;
                case 1: vt_diag_info(e.information, 1.0, 0.0, 1.0); break;
                case 2: e.to_id = 777777777; break;
                case 3: e.information[1] = 1e6; break;
                default: e.dtheta = INFINITY; break;
                }
            rc = vfslam_add_edge(slam, &e);
            if (rc == VFSLAM_OK) L.edge[L.ne++] = e;
            else if (rc == VFSLAM_ERR_CAPACITY) capacity_seen[1] = 1;
        } else if (u < 0.85 && L.nn > 0) {
            uint32_t a = (uint32_t)(vt_uniform(&rng) * L.nn);
            double e = 10.0 * vt_normal(&rng), n = 10.0 * vt_normal(&rng), s = hostile ? -1.0 : 2.0;
            rc = vfslam_add_gps_local(slam, L.id[a], e, n, s);
            if (rc == VFSLAM_OK) {
                L.gid[L.ng] = L.id[a];
                L.ge[L.ng] = e;
                L.gn[L.ng] = n;
                L.gs[L.ng++] = s;
            } else if (rc == VFSLAM_ERR_CAPACITY) {
                capacity_seen[2] = 1;
            }
        } else {
            /* a solve: one in two with an allocation that fails */
            int inject = vt_uniform(&rng) < 0.5;
            if (inject) vt_alloc_arm(1 + (unsigned long)(vt_uniform(&rng) * 40.0), vt_uniform(&rng) < 0.5);
            rc = vfslam_solve(slam, NULL);
            vt_alloc_disarm();
            out_of_memory += rc == VFSLAM_ERR_OUT_OF_MEMORY;
            if (rc == VFSLAM_OK) {
                if (have_good) solution_free(&good);
                solution_take(slam, &good);
                have_good = 1;
                good_solves += L.nn >= 2;
            } else if (have_good && vfslam_node_count(slam) == good.n &&
                       vfslam_edge_count(slam) == good.m && vfslam_gps_count(slam) == good.gps) {
                /* nothing added since the last good solve: it is all still there */
                solution_take(slam, &now);
                now.due = good.due;
                assert_same_solution(&good, &now, "a failed solve after a good one");
                solution_free(&now);
                ++kept_checked;
            }
        }
        ledger_check(slam, &L, step);
    }
    if (!capacity_seen[0] || !capacity_seen[1] || !capacity_seen[2]) {
        print_error("the sequence did not reach every capacity (%d %d %d)\n", capacity_seen[0],
                    capacity_seen[1], capacity_seen[2]);
        fail();
    }
    /* the sequence did what it claims: good solves of real graphs, solves that ran out of memory,
     * and failed solves checked against the good solution before them */
    print_message("%u good solves, %u out of memory, %u failed solves checked against the last good\n",
                  good_solves, out_of_memory, kept_checked);
    assert_true(good_solves >= 5);
    assert_true(out_of_memory >= 5);
    assert_true(kept_checked >= 5);
    if (have_good) solution_free(&good);
    release(slam);
}

/* --- 10^6 duplicate edges ---------------------------------------------------------------------- */

/*
 * 10^6 copies of one edge between two keyframes (one at INT64_MAX), then a solve by every method:
 * the arena takes them all, every method returns the measurement itself, every edge is accepted.
 * The three methods run with outliers KEEP; the default settings (full, §6 REJECT) run once more
 * on the same million in an ordinary build, on 10^5 under the sanitizers (the §6 cycle test
 * costs ~0.1 ms an edge here: 10^6 take ~2 minutes without sanitizers), and under qemu.
 */
static void duplicates_solve(uint32_t m, const vfslam_config *cfg, const char *name)
{
    vfslam_edge e = vt_edge(-3, INT64_MAX, 1.5, -0.5, 0.75);
    vfslam_limits l = limits_of(2, m, 0);
    vfslam_t *slam;
    vfslam_solve_stats st;
    vfslam_pose p;
    vfslam_edge_status es;
    double chi2;
    uint32_t j;
    int rc;
    assert_true(vfslam_required_bytes(&l) > 0);
    slam = track(vt_make(&l, cfg));
    assert_code(vfslam_add_keyframe(slam, -3, 0.0), VFSLAM_OK);
    assert_code(vfslam_add_keyframe(slam, INT64_MAX, 1.0), VFSLAM_OK);
    for (j = 0; j < m; ++j) {
        e.sensor = (vfslam_sensor)(j % VFSLAM_SENSOR_COUNT);
        if (vfslam_add_edge(slam, &e) != VFSLAM_OK) {
            print_error("duplicate %u: %s\n", j, vfslam_last_error(slam));
            fail();
        }
    }
    assert_code(vfslam_add_edge(slam, &e), VFSLAM_ERR_CAPACITY);
    rc = vfslam_solve(slam, &st);
    if (rc != VFSLAM_OK) {
        print_error("%s on %u duplicates: %s\n", name, m, vfslam_last_error(slam));
        fail();
    }
    assert_solved_finite(slam, name);
    assert_code(vfslam_get_pose(slam, INT64_MAX, &p, NULL), VFSLAM_OK);
    if (!(fabs(p.x - 1.5) < 1e-8 && fabs(p.y + 0.5) < 1e-8 && fabs(p.theta - 0.75) < 1e-8)) {
        print_error("%s: pose (%.17g, %.17g, %.17g), every edge says (1.5, -0.5, 0.75)\n", name, p.x,
                    p.y, p.theta);
        fail();
    }
    assert_code(vfslam_chi2(slam, &chi2), VFSLAM_OK);
    assert_true(isfinite(chi2) && chi2 < 1e-6);
    assert_int_equal(st.edges, m);
    assert_int_equal(st.edges_rejected, 0);
    assert_code(vfslam_get_edge_status(slam, m - 1, &es), VFSLAM_OK);
    assert_int_equal(es.verdict, VFSLAM_VERDICT_ACCEPTED);
    print_message("%u duplicates, %s: solve %.0f ms (outliers %.0f ms), chi2 %.3g\n", m, name,
                  st.ms_total, st.ms_outliers, chi2);
    release(slam);
}

static void test_million_duplicate_edges_then_solve_every_method(void **state)
{
    unsigned k;
    vfslam_config cfg;
    (void)state;
    for (k = 0; k < 3; ++k) {
        vfslam_config_default(&cfg);
        cfg.method = k_methods[k];
        cfg.outliers = VFSLAM_OUTLIERS_KEEP;
        duplicates_solve(1000000, &cfg, k_method_names[k]);
    }
    vfslam_config_default(&cfg);
#ifdef VFT_ASAN
    duplicates_solve(100000, &cfg, "defaults (full, outliers rejected)");
#else
    /* under an emulator (tests/hostile.cmake sets VFT_EMULATED when cross-compiling) too */
    duplicates_solve(getenv("VFT_EMULATED") != NULL ? 100000 : 1000000, &cfg,
                     "defaults (full, outliers rejected)");
#endif
}

/* --- one node, no edges ------------------------------------------------------------------------ */

static void test_one_node_graph_every_setting(void **state)
{
    unsigned k;
    (void)state;
    for (k = 0; k < N_SETTINGS; ++k) {
        vfslam_config cfg = setting(k);
        vfslam_t *slam;
        vfslam_solve_stats st;
        vfslam_pose p;
        vfslam_pose_source src;
        double chi2 = -1.0;
        int solved = 0, pass;
        char name[64];
        setting_name(k, name, sizeof name);
        cfg.policy = VFSLAM_POLICY_EVERY_N_KEYFRAMES;
        cfg.policy_every_n = 1;
        /* the smallest arena there is, then one with room for GPS fixes on the lone node */
        for (pass = 0; pass < 2; ++pass) {
            slam = make(1, 1, pass ? 3 : 0, &cfg);
            assert_code(vfslam_add_keyframe(slam, pass ? INT64_MIN : INT64_MAX, -1e300), VFSLAM_OK);
            if (pass) {
                assert_code(vfslam_add_gps_local(slam, INT64_MIN, 5.0, 6.0, 1.0), VFSLAM_OK);
                assert_code(vfslam_add_gps_local(slam, INT64_MIN, 50.0, -60.0, 2.0), VFSLAM_OK);
            }
            assert_int_equal(vfslam_solve_due(slam), 1);
            assert_code(vfslam_update(slam, &solved, &st), VFSLAM_OK);
            assert_int_equal(solved, 1);
            assert_code(vfslam_solve(slam, &st), VFSLAM_OK);
            assert_string_equal(vfslam_last_error(slam), "");
            assert_int_equal(st.nodes, 1);
            assert_int_equal(st.edges, 0);
            assert_code(vfslam_get_pose(slam, pass ? INT64_MIN : INT64_MAX, &p, &src), VFSLAM_OK);
            if (src != VFSLAM_POSE_SOLVED || p.x != 0.0 || p.y != 0.0 || p.theta != 0.0) {
                print_error("%s: the lone node is at (%g, %g, %g), source %d\n", name, p.x, p.y,
                            p.theta, (int)src);
                fail();
            }
            assert_code(vfslam_chi2(slam, &chi2), VFSLAM_OK);
            assert_true(chi2 == 0.0);
            assert_int_equal(vfslam_solve_due(slam), 0);
            release(slam);
        }
    }
}

/*
 * Arenas of exactly vfslam_required_bytes() for the graph they hold, the smallest first: every
 * setting must solve them (the solve scratch is planned from the limits alone), with odometry
 * edges only and with loop closures.  (Regression: the plan was once short on such arenas, and
 * vfslam_solve failed with CAPACITY on graphs that fit: the seed method on {2, 1, 0}, the §6
 * cycle stage with a loop closure on arenas up to {4, 3}, the QR polish after §6 rejections on an
 * exactly full {5, 17, 0}; the fuzzers' inputs are tests/corpus/{api_sequence,g2o_reader}/
 * *_small_arena_scratch, replayed by test_corpus_replay.)
 */
static void smallest_arenas(int closures)
{
    unsigned k, failures = 0;
    uint32_t m, g;
    for (k = 0; k < N_SETTINGS; ++k)
        for (m = 1; m <= 8; ++m)
            for (g = 0; g <= 2; g += 2) {
                vfslam_config cfg = setting(k);
                vfslam_t *slam;
                uint32_t j;
                int rc;
                char name[64];
                setting_name(k, name, sizeof name);
                slam = make(m == 1 ? 2 : 3, m, g, &cfg);
                assert_code(vfslam_add_keyframe(slam, INT64_MIN, 0.0), VFSLAM_OK);
                assert_code(vfslam_add_keyframe(slam, INT64_MAX, 0.0), VFSLAM_OK);
                if (m > 1) assert_code(vfslam_add_keyframe(slam, 0, 0.0), VFSLAM_OK);
                for (j = 0; j < m; ++j) {
                    /* a triangle walked round and round, slightly inconsistent */
                    static const int64_t ids[3] = {INT64_MIN, INT64_MAX, 0};
                    uint32_t a = m == 1 ? 0 : j % 3, b = m == 1 ? 1 : (j + 1) % 3;
                    vfslam_edge e = vt_edge(ids[a], ids[b], 1.0 + 0.01 * j, 0.1, 2.0 * PI / 3.0);
                    if (closures && (j % 2 == 0)) e.sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
                    assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
                }
                if (g) {
                    assert_code(vfslam_add_gps_local(slam, INT64_MIN, 0.0, 0.0, 1.0), VFSLAM_OK);
                    assert_code(vfslam_add_gps_local(slam, INT64_MAX, 1.0, 0.0, 1.0), VFSLAM_OK);
                }
                rc = vfslam_solve(slam, NULL);
                if (rc != VFSLAM_OK) {
                    print_error("%s, limits {%u, %u, %u} filled exactly%s: %d %s\n", name,
                                m == 1 ? 2 : 3, m, g, closures ? " (closures)" : "", rc,
                                vfslam_last_error(slam));
                    failures++;
                } else {
                    assert_solved_finite(slam, name);
                }
                release(slam);
            }
    assert_int_equal(failures, 0);
}

static void test_smallest_arenas_every_setting(void **state)
{
    (void)state;
    smallest_arenas(0);
    smallest_arenas(1);
}

/* The widest §6 search the config allows (63 walks of any length) on small arenas filled
 * exactly with loop closures between every pair of keyframes (9: fewer edges than a walk may
 * hold; 17: more): the scratch plan must cover the walk pool and the per-comparison arrays at
 * their largest. */
static void widest_outlier_search(uint32_t n)
{
    unsigned k;
    for (k = 0; k < N_SETTINGS; ++k) {
        vfslam_config cfg = setting(k);
        const uint32_t m = n * (n - 1) / 2 + (n - 1);
        vfslam_t *slam;
        uint32_t i, j;
        int rc;
        char name[64];
        if (cfg.outliers == VFSLAM_OUTLIERS_KEEP) continue;
        cfg.outlier_max_paths = 1000;
        cfg.outlier_max_path_edges = 100000;
        setting_name(k, name, sizeof name);
        slam = make(n, m, 0, &cfg);
        for (i = 0; i < n; ++i) assert_code(vfslam_add_keyframe(slam, (int64_t)i, (double)i), VFSLAM_OK);
        /* a ring of odometry, then a closure between every pair, consistent up to rounding */
        for (i = 0; i + 1 < n; ++i) {
            vfslam_edge e = vt_edge((int64_t)i, (int64_t)i + 1, 1.0, 0.0, 2.0 * PI / n);
            assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
        }
        for (i = 0; i < n; ++i)
            for (j = i + 1; j < n; ++j) {
                /* keyframe j seen from keyframe i: the unit steps between them, summed */
                double step = 2.0 * PI / n, cx = 0.0, cy = 0.0;
                vfslam_edge e;
                uint32_t l;
                for (l = 0; l < j - i; ++l) {
                    cx += cos(l * step);
                    cy += sin(l * step);
                }
                e = vt_edge((int64_t)i, (int64_t)j, cx, cy, (j - i) * step);
                e.sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
                assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
            }
        rc = vfslam_solve(slam, NULL);
        if (rc != VFSLAM_OK) fail_msg("%s, %u keyframes: %d %s", name, n, rc, vfslam_last_error(slam));
        assert_solved_finite(slam, name);
        release(slam);
    }
}

static void test_small_arena_widest_outlier_search(void **state)
{
    (void)state;
    widest_outlier_search(9);
    widest_outlier_search(17);
}

static void test_no_edges_every_setting(void **state)
{
    unsigned k;
    (void)state;
    for (k = 0; k < N_SETTINGS; ++k) {
        vfslam_config cfg = setting(k);
        vfslam_t *slam;
        vfslam_edge bad;
        solution before, after;
        int solved = 7;
        char name[64];
        setting_name(k, name, sizeof name);
        cfg.policy = VFSLAM_POLICY_EVERY_N_KEYFRAMES;
        cfg.policy_every_n = 2;
        slam = make(4, 2, 2, &cfg);
        assert_code(vfslam_add_keyframe(slam, 5, 0.0), VFSLAM_OK);
        assert_code(vfslam_add_keyframe(slam, 6, 1.0), VFSLAM_OK);
        assert_code(vfslam_add_keyframe(slam, INT64_MIN, 2.0), VFSLAM_OK);
        assert_code(vfslam_add_gps_local(slam, 5, 0.0, 0.0, 1.0), VFSLAM_OK);
        assert_code(vfslam_add_gps_local(slam, 6, 10.0, 0.0, 1.0), VFSLAM_OK);
        /* edges the library refuses leave the graph without edges */
        bad = vt_edge(5, 6, NAN, 0.0, 0.0);
        assert_code(vfslam_add_edge(slam, &bad), VFSLAM_ERR_NOT_FINITE);
        bad = vt_edge(5, 5, 1.0, 0.0, 0.0);
        assert_code(vfslam_add_edge(slam, &bad), VFSLAM_ERR_SELF_LOOP);
        solution_take(slam, &before);
        assert_code(vfslam_solve(slam, NULL), VFSLAM_ERR_EMPTY);
        assert_true(vfslam_last_error(slam)[0] != '\0');
        assert_int_equal(vfslam_solve_due(slam), 1);
        assert_code(vfslam_update(slam, &solved, NULL), VFSLAM_ERR_EMPTY);
        assert_int_equal(solved, 0);
        solution_take(slam, &after);
        assert_same_solution(&before, &after, name);
        solution_free(&before);
        solution_free(&after);
        release(slam);
    }
}

/* --- singular, huge and tiny information ------------------------------------------------------- */

typedef struct info_case {
    const char *name;
    double info[6];
    int all_edges;     /* 1: every edge carries it; 0: one closure does, the others are ordinary */
    char expect;       /* 'R': refused at the door (not positive definite); 'S': accepted and
                          solved by every setting; 'A': accepted, solved or a documented failure */
    double tol;        /* a solved pose within this of the truth (m) */
} info_case;

/*
 * A loop of five keyframes with a closure and a diagonal, measured exactly from a truth, so that
 * every method can reach chi2 = 0 whatever the weights.  Each case is accepted or refused at the
 * door; what is accepted must then solve to finite poses near the truth, or fail with a
 * documented code leaving the previous state as it was, and leak nothing.
 */
static void test_hostile_information_every_setting(void **state)
{
    static const info_case cases[] = {
        {"singular (rank 2)", {1, 0, 0, 1, 0, 0}, 0, 'R', 1e-6},
        {"singular (rank 1)", {1, 1, 1, 1, 1, 1}, 0, 'R', 1e-6},
        {"indefinite", {1, 2, 0, 1, 0, 1}, 0, 'R', 1e-6},
        /* condition number 2e11: the exact measurements are met to about eps x 2e11 */
        {"nearly singular, above the pivot floor", {1, 1 - 1e-11, 0, 1, 0, 1}, 1, 'S', 1e-4},
        {"nearly singular, below the pivot floor", {1, 1 - 1e-14, 0, 1, 0, 1}, 0, 'R', 1e-6},
        {"all 1e-300", {1e-300, 0, 0, 1e-300, 0, 1e-300}, 1, 'A', 1e-6},
        {"all 1e300", {1e300, 0, 0, 1e300, 0, 1e300}, 1, 'A', 1e-6},
        {"one closure 1e300", {1e300, 0, 0, 1e300, 0, 1e300}, 0, 'A', 1e-6},
        {"one closure 1e-300", {1e-300, 0, 0, 1e-300, 0, 1e-300}, 0, 'A', 1e-6},
        {"anisotropic 1e300 / 1e-300", {1e300, 0, 0, 1e300, 0, 1e-300}, 1, 'R', 1e-6},
        {"anisotropic 1e-300 / 1e300", {1e-300, 0, 0, 1e-300, 0, 1e300}, 1, 'R', 1e-6},
        {"denormal", {4.9406564584124654e-324, 0, 0, 4.9406564584124654e-324, 0,
                      4.9406564584124654e-324}, 0, 'R', 1e-6},
        {"DBL_MAX diagonal", {DBL_MAX, 0, 0, DBL_MAX, 0, DBL_MAX}, 0, 'A', 1e-6},
        {"DBL_MIN diagonal", {DBL_MIN, 0, 0, DBL_MIN, 0, DBL_MIN}, 1, 'A', 1e-6},
        {"strongly correlated, huge", {1e200, 0.999e200, 0, 1e200, 0, 1e200}, 1, 'A', 1e-6},
    };
    static const vfslam_pose truth[5] = {{0, 0, 0}, {1, 0, 0.5}, {1.5, 1, 1.5}, {0.5, 1.5, 2.5},
                                         {-0.5, 0.8, -2.8}};
    static const uint32_t pairs[7][2] = {{0, 1}, {1, 2}, {2, 3}, {3, 4}, {4, 0}, {0, 2}, {1, 3}};
    size_t c;
    unsigned k, accepted_solved = 0, accepted_failed = 0, refused = 0;
    (void)state;
    for (c = 0; c < sizeof cases / sizeof cases[0]; ++c)
        for (k = 0; k < N_SETTINGS; ++k) {
            vfslam_config cfg = setting(k);
            vfslam_t *slam = make(5, 7, 0, &cfg);
            solution before, after;
            size_t live0;
            uint32_t j;
            int rc, any_refused = 0;
            char name[160], sname[64];
            setting_name(k, sname, sizeof sname);
            snprintf(name, sizeof name, "%s, %s", cases[c].name, sname);
            for (j = 0; j < 5; ++j) assert_code(vfslam_add_keyframe(slam, (int64_t)j * 1000003, j), VFSLAM_OK);
            for (j = 0; j < 7; ++j) {
                vfslam_pose a = truth[pairs[j][0]], b = truth[pairs[j][1]];
                double co = cos(a.theta), si = sin(a.theta), dx = b.x - a.x, dy = b.y - a.y;
                vfslam_edge e = vt_edge((int64_t)pairs[j][0] * 1000003, (int64_t)pairs[j][1] * 1000003,
                                        co * dx + si * dy, -si * dx + co * dy,
                                        remainder(b.theta - a.theta, 2.0 * PI));
                if (cases[c].all_edges || j == 5) memcpy(e.information, cases[c].info, sizeof e.information);
                rc = vfslam_add_edge(slam, &e);
                if (rc != VFSLAM_OK) {
                    if (rc != VFSLAM_ERR_NOT_POSITIVE_DEFINITE && rc != VFSLAM_ERR_NUMERICAL) {
                        print_error("%s: edge %u refused with %d (%s)\n", name, j, rc, vfslam_last_error(slam));
                        fail();
                    }
                    any_refused = 1;
                }
            }
            if (any_refused) refused++;
            if ((cases[c].expect == 'R') != any_refused) {
                print_error("%s: the hostile information was %s at the door\n", name,
                            any_refused ? "refused" : "accepted");
                fail();
            }
            solution_take(slam, &before);
            live0 = vt_alloc_live();
            rc = vfslam_solve(slam, NULL);
            if (vt_alloc_live() != live0) {
                print_error("%s: the solve (%d) kept %ld heap bytes\n", name, rc, (long)(vt_alloc_live() - live0));
                fail();
            }
            if (rc == VFSLAM_OK) {
                accepted_solved++;
                assert_solved_finite(slam, name);
                for (j = 0; j < 5; ++j) {
                    /* exact measurements: the truth is the optimum whatever the weights */
                    vfslam_pose p;
                    assert_code(vfslam_get_pose(slam, (int64_t)j * 1000003, &p, NULL), VFSLAM_OK);
                    if (!(hypot(p.x - truth[j].x, p.y - truth[j].y) < cases[c].tol)) {
                        print_error("%s: node %u at (%.9g, %.9g), truth (%g, %g)\n", name, j, p.x, p.y,
                                    truth[j].x, truth[j].y);
                        fail();
                    }
                }
            } else {
                accepted_failed++;
                /* a refused closure leaves an ordinary, solvable loop; all edges refused leave
                 * none (EMPTY) */
                if (cases[c].expect == 'S' || (cases[c].expect == 'R' && !cases[c].all_edges) ||
                    (cases[c].expect == 'R' && cases[c].all_edges && rc != VFSLAM_ERR_EMPTY)) {
                    print_error("%s: the solve failed with %d: %s\n", name, rc, vfslam_last_error(slam));
                    fail();
                }
                if (!solve_code_documented(rc) || vfslam_last_error(slam)[0] == '\0') {
                    print_error("%s: solve returned %d (%s) \"%s\"\n", name, rc, vfslam_strerror(rc),
                                vfslam_last_error(slam));
                    fail();
                }
                solution_take(slam, &after);
                assert_same_solution(&before, &after, name);
                solution_free(&after);
            }
            solution_free(&before);
            release(slam);
        }
    print_message("hostile information: %u graph/setting pairs solved, %u refused by the solve, "
                  "%u with an edge refused at the door\n",
                  accepted_solved, accepted_failed, refused);
}

/* --- corpus replay ------------------------------------------------------------------------------ */

static const char *source_dir(void)
{
    const char *d = getenv("VFSLAM_SOURCE_DIR");
    return d != NULL && d[0] != '\0' ? d : "..";
}

static unsigned char *slurp(const char *path, size_t *size)
{
    FILE *f = fopen(path, "rb");
    unsigned char *buf = NULL;
    long n;
    *size = 0;
    if (f == NULL) return NULL;
    if (fseek(f, 0, SEEK_END) == 0 && (n = ftell(f)) >= 0 && fseek(f, 0, SEEK_SET) == 0) {
        buf = malloc((size_t)n + 1);
        if (buf != NULL && fread(buf, 1, (size_t)n, f) == (size_t)n) *size = (size_t)n;
    }
    fclose(f);
    return buf;
}


/* Replay every regular file of `dir` through `fn`, adding up what the runs did in *stats; returns
 * the file count (0 for a missing directory). */
static unsigned replay_dir(const char *dir, harness_fn fn, const char *what, vfz_stats *stats)
{
    char tmp[512], path[2048], why[1024];
    DIR *d = opendir(dir);
    struct dirent *ent;
    unsigned files = 0, failed = 0;
    if (d == NULL) return 0;
    snprintf(tmp, sizeof tmp, "%s/replay-%s.g2o", vfs_test_tmpdir(), what);
    while ((ent = readdir(d)) != NULL) {
        struct stat sb;
        unsigned char *data;
        size_t size;
        vfz_stats one;
        if (ent->d_name[0] == '.') continue;
        snprintf(path, sizeof path, "%s/%s", dir, ent->d_name);
        if (stat(path, &sb) != 0 || !S_ISREG(sb.st_mode)) continue;
        data = slurp(path, &size);
        if (data == NULL) {
            print_error("%s: cannot read\n", path);
            failed++;
            continue;
        }
        files++;
        memset(&one, 0, sizeof one);
        if (fn(data, size, tmp, why, sizeof why, &one) != 0) {
            print_error("%s: %s\n", path, why);
            failed++;
        }
        stats->calls += one.calls;
        stats->accepted += one.accepted;
        stats->rejected += one.rejected;
        stats->solves_ok += one.solves_ok;
        stats->solves_failed += one.solves_failed;
        free(data);
    }
    closedir(d);
    if (failed) fail_msg("%u of %u %s inputs under %s broke an invariant", failed, files, what, dir);
    return files;
}

/* Crash and bug inputs the fuzzers found (tests/corpus/<target>/) and the seed corpora
 * (fuzz/corpus/), with every invariant the harnesses know checked.  Every directory must be
 * there with inputs, and the inputs must have exercised the library: accepted calls, refused
 * ones, solves that succeeded and solves that failed. */
static void test_corpus_replay(void **state)
{
    static const char *const sub[] = {"tests/corpus/api_sequence", "fuzz/corpus/fuzz_api_sequence",
                                      "tests/corpus/g2o_reader", "fuzz/corpus/fuzz_g2o_reader"};
    char dir[1024];
    unsigned k, n;
    (void)state;
    for (k = 0; k < sizeof sub / sizeof sub[0]; ++k) {
        vfz_stats st;
        memset(&st, 0, sizeof st);
        snprintf(dir, sizeof dir, "%s/%s", source_dir(), sub[k]);
        n = replay_dir(dir, strstr(sub[k], "api") ? vfz_api_sequence : vfz_g2o_reader,
                       strstr(sub[k], "api") ? "api" : "g2o", &st);
        print_message("%s: %u inputs, %lu calls: %lu accepted, %lu refused, %lu solves, %lu failed\n",
                      sub[k], n, st.calls, st.accepted, st.rejected, st.solves_ok, st.solves_failed);
        if (n == 0) fail_msg("no inputs under %s (set VFSLAM_SOURCE_DIR)", dir);
        assert_true(st.accepted > 0 && st.rejected > 0 && st.solves_ok > 0);
    }
}

/* --- regressions: the bugs these tests and the fuzzers found, one check each ---------------- */

/* vfslam_file_load checks only for NULL, then dereferences an uninitialised handle (graph.c
 * id_slot via add_nodes); the writers answer OK with an empty file.  The load runs in a child,
 * so the crash is a failed check, not a dead test. */
static void regression_io_uninitialised_handle(void **state)
{
    static uint64_t zero[8192];
    vfslam_t *bad = (vfslam_t *)(void *)zero;
    char path[512];
    pid_t pid;
    int status = 0, rc;
    (void)state;
    snprintf(path, sizeof path, "%s/uninit.g2o", vfs_test_tmpdir());
    {
        FILE *f = fopen(path, "w");
        assert_non_null(f);
        fputs("EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n", f);
        fclose(f);
    }
    rc = vfslam_write_graph_g2o(bad, path);
    if (rc != VFSLAM_ERR_INVALID_ARGUMENT)
        print_error("vfslam_write_graph_g2o(uninitialised handle) returned %d, not INVALID_ARGUMENT\n", rc);
    {
        FILE *f = fopen(path, "w");
        assert_non_null(f);
        fputs("EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n", f);
        fclose(f);
    }
    if (getenv("VFT_EMULATED") != NULL) {
        /* under qemu-user a forked child of this test spins (scripts/cross-aarch64.sh): call
         * it here; a crash fails the test all the same */
        assert_code(vfslam_file_load(bad, path, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
        assert_code(rc, VFSLAM_ERR_INVALID_ARGUMENT);
        return;
    }
    fflush(NULL);
    pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        /* where the NULL id table happens to be readable (under qemu-user) the probe loop spins
         * instead of faulting: give it 20 s */
        alarm(20);
        _exit(vfslam_file_load(bad, path, NULL) == VFSLAM_ERR_INVALID_ARGUMENT ? 0 : 3);
    }
    assert_true(waitpid(pid, &status, 0) == pid);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
        fail_msg("vfslam_file_load(uninitialised handle): %s %d", WIFSIGNALED(status) ? "signal" : "exit",
                 WIFSIGNALED(status) ? WTERMSIG(status) : WEXITSTATUS(status));
    assert_code(rc, VFSLAM_ERR_INVALID_ARGUMENT);
}

/* A GPS fix on a keyframe without a pose: vfslam_write_graph_g2o writes its GPS line but no
 * VERTEX_SE2 for the node, so the file names an id it never declares and does not load back
 * (io.h promises the same edges and fixes). */
static void regression_write_graph_gps_on_node_without_pose(void **state)
{
    vfslam_t *slam = make(3, 2, 2, NULL), *copy;
    vfslam_edge e = vt_edge(1, 2, 1.0, 0.0, 0.0);
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_file_report rep;
    char path[512];
    int rc;
    (void)state;
    snprintf(path, sizeof path, "%s/gps-no-pose.g2o", vfs_test_tmpdir());
    assert_code(vfslam_add_keyframe(slam, 1, 0.0), VFSLAM_OK);
    assert_code(vfslam_add_keyframe(slam, 2, 0.0), VFSLAM_OK);
    assert_code(vfslam_add_keyframe(slam, 3, 0.0), VFSLAM_OK); /* not connected: no pose */
    assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
    assert_code(vfslam_add_gps_local(slam, 3, 4.0, 5.0, 1.0), VFSLAM_OK);
    assert_code(vfslam_write_graph_g2o(slam, path), VFSLAM_OK);
    assert_code(vfslam_file_scan(path, &lim, &rep), VFSLAM_OK);
    copy = track(vt_make(&lim, NULL));
    rc = vfslam_file_load(copy, path, &rep);
    if (rc != VFSLAM_OK) fail_msg("the written graph does not load back: %d %s", rc, rep.message);
    assert_int_equal(vfslam_gps_count(copy), 1);
    release(copy);
    release(slam);
}

/* vfslam_add_edge answers NUMERICAL ("equation coefficients are not finite"), a code its
 * documentation does not list, for an information matrix that is positive definite but so small
 * that its inverse overflows (DBL_MIN * I: Sigma = 4.5e307 I, the section 8.1 covariances are
 * infinite).  Found by fuzz_api_sequence.  NOT_POSITIVE_DEFINITE or NOT_FINITE would be the
 * documented answer (or the header lists NUMERICAL). */
static void regression_add_edge_undocumented_numerical(void **state)
{
    vfslam_t *slam = make(2, 1, 0, NULL);
    vfslam_edge e = vt_edge(0, 1, -0.0, 0.0, 1.0);
    int rc;
    (void)state;
    vt_diag_info(e.information, DBL_MIN, DBL_MIN, DBL_MIN);
    assert_code(vfslam_add_keyframe(slam, 0, 0.0), VFSLAM_OK);
    assert_code(vfslam_add_keyframe(slam, 1, 0.0), VFSLAM_OK);
    rc = vfslam_add_edge(slam, &e);
    if (rc != VFSLAM_OK && rc != VFSLAM_ERR_NOT_POSITIVE_DEFINITE && rc != VFSLAM_ERR_NOT_FINITE)
        fail_msg("vfslam_add_edge(information DBL_MIN * I) returned %d (%s): %s", rc, vfslam_strerror(rc),
                 vfslam_last_error(slam));
    release(slam);
}

/*
 * vfslam_update's shortcut for "only edges that brought new keyframes since the last solve"
 * (src/solve/solve.c, commit dc7a608) marks every keyframe SOLVED without solving, also one that
 * no edge reaches: after a solve, a keyframe added without an edge is read back as SOLVED at the
 * origin and vfslam_update says OK and *solved = 1, where vfslam_solve says DISCONNECTED.  Found
 * by fuzz_api_sequence (tests/corpus/api_sequence/update_marks_unconnected_keyframes_solved).
 */
static void regression_update_marks_unconnected_keyframes_solved(void **state)
{
    vfslam_config cfg;
    vfslam_t *slam;
    vfslam_edge e = vt_edge(0, 1, 1.0, 0.0, 0.0);
    vfslam_pose p;
    vfslam_pose_source src = VFSLAM_POSE_NONE;
    int solved = 0, rc;
    (void)state;
    vfslam_config_default(&cfg);
    cfg.policy = VFSLAM_POLICY_EVERY_N_KEYFRAMES;
    cfg.policy_every_n = 1;
    slam = make(4, 4, 0, &cfg);
    assert_code(vfslam_add_keyframe(slam, 0, 0.0), VFSLAM_OK);
    assert_code(vfslam_add_keyframe(slam, 1, 0.0), VFSLAM_OK);
    assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
    assert_code(vfslam_solve(slam, NULL), VFSLAM_OK);
    assert_code(vfslam_add_keyframe(slam, 2, 0.0), VFSLAM_OK); /* no edge reaches it */
    assert_int_equal(vfslam_solve_due(slam), 1);
    rc = vfslam_update(slam, &solved, NULL);
    /* what vfslam_solve says of this graph (solved without keyframe 2, issue 17), and keyframe
     * 2 has no pose of any kind */
    assert_code(rc, VFSLAM_OK);
    assert_int_equal(solved, 1);
    rc = vfslam_get_pose(slam, 2, &p, &src);
    if (rc == VFSLAM_OK && src == VFSLAM_POSE_SOLVED)
        fail_msg("keyframe 2 (no edge) is SOLVED at (%g, %g)", p.x, p.y);
    assert_code(rc, VFSLAM_ERR_NO_SOLUTION);
    release(slam);
}

/* Two GPS fixes on one keyframe, far apart (a robot standing while its GPS wanders): they pass
 * vfs_gps_usable() (two fixes apart), the decoupled stage's fit then has one source point and
 * fails with GPS_DEGENERATE, which vfslam_solve does not document; decoupled and full can never
 * solve this handle again, since fixes cannot be removed. */
static void regression_solve_gps_fixes_on_one_node(void **state)
{
    unsigned k;
    int bad = 0;
    (void)state;
    for (k = 0; k < 3; ++k) {
        vfslam_config cfg;
        vfslam_t *slam;
        vfslam_edge e = vt_edge(0, 1, 1.0, 0.0, 0.0);
        int rc;
        vfslam_config_default(&cfg);
        cfg.method = k_methods[k];
        slam = make(3, 3, 3, &cfg);
        assert_code(vfslam_add_keyframe(slam, 0, 0.0), VFSLAM_OK);
        assert_code(vfslam_add_keyframe(slam, 1, 0.0), VFSLAM_OK);
        assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
        assert_code(vfslam_add_gps_local(slam, 1, 0.0, 1.5, 1.5), VFSLAM_OK);
        assert_code(vfslam_add_gps_local(slam, 1, 0.0, -1.25, 1.5), VFSLAM_OK);
        rc = vfslam_solve(slam, NULL);
        if (rc != VFSLAM_OK) {
            print_error("%s: solve returned %d: %s\n", k_method_names[k], rc, vfslam_last_error(slam));
            bad++;
        }
        release(slam);
    }
    assert_int_equal(bad, 0);
}

/* Finite but extreme measurements (|dy| = DBL_MAX) are accepted; the propagated pose is finite
 * (8.6e307, 1.6e308), the edge error overflows, and vfslam_chi2 answers VFSLAM_OK with NaN.
 * (Along two such edges the propagated poses themselves are infinite.) */
static void regression_chi2_nan_huge_measurement(void **state)
{
    vfslam_t *slam = make(2, 1, 0, NULL);
    vfslam_edge e = vt_edge(1, 0, 1.0, -DBL_MAX, 0.5); /* into the gauge: 1 gets the inverse */
    vfslam_pose p;
    double chi2 = 0.0;
    int rc;
    (void)state;
    assert_code(vfslam_add_keyframe(slam, 0, 0.0), VFSLAM_OK);
    assert_code(vfslam_add_keyframe(slam, 1, 0.0), VFSLAM_OK);
    rc = vfslam_add_edge(slam, &e);
    if (rc != VFSLAM_OK) {
        /* refusing such a measurement at the door is one fix, with a documented code */
        if (rc != VFSLAM_ERR_NOT_FINITE && rc != VFSLAM_ERR_NOT_POSITIVE_DEFINITE)
            fail_msg("add_edge refused |dy| = DBL_MAX with %d: %s", rc, vfslam_last_error(slam));
        release(slam);
        return;
    }
    assert_code(vfslam_get_pose(slam, 1, &p, NULL), VFSLAM_OK);
    rc = vfslam_chi2(slam, &chi2);
    if (rc == VFSLAM_OK && isnan(chi2)) fail_msg("vfslam_chi2: VFSLAM_OK and NaN (pose of 1: %g, %g)", p.x, p.y);
    release(slam);
}

/* A failed load leaves vfslam_solve_due() as it was: the loop closures the load added and rolled
 * back are not counted (they were, before closures_since_solve joined the roll-back). */
static void test_failed_load_leaves_solve_due(void **state)
{
    vfslam_config cfg;
    vfslam_t *slam;
    vfslam_file_report rep;
    vfslam_edge e = vt_edge(0, 1, 1.0, 0.0, 0.0);
    char path[512];
    FILE *f;
    (void)state;
    vfslam_config_default(&cfg);
    cfg.policy = VFSLAM_POLICY_LOOP_CLOSURE;
    slam = make(8, 8, 1, &cfg);
    assert_code(vfslam_add_keyframe(slam, 0, 0.0), VFSLAM_OK);
    assert_code(vfslam_add_keyframe(slam, 1, 0.0), VFSLAM_OK);
    assert_code(vfslam_add_edge(slam, &e), VFSLAM_OK);
    assert_code(vfslam_solve(slam, NULL), VFSLAM_OK);
    assert_int_equal(vfslam_solve_due(slam), 0);
    snprintf(path, sizeof path, "%s/closure-then-bad.g2o", vfs_test_tmpdir());
    f = fopen(path, "w");
    assert_non_null(f);
    /* a loop closure (ids 0 and 5 are not adjacent), then a fix the handle refuses */
    fputs("EDGE_SE2 0 5 1 0 0 100 0 0 100 0 400\nGPS_LOCAL 5 1 2 -1\n", f);
    fclose(f);
    assert_true(vfslam_file_load(slam, path, &rep) < 0);
    assert_int_equal(vfslam_edge_count(slam), 1);
    if (vfslam_solve_due(slam) != 0) fail_msg("a load that changed nothing made a solve due");
    release(slam);
}

/* --- main ------------------------------------------------------------------------------------- */

#define T(f) cmocka_unit_test_teardown(f, teardown)

typedef struct regression {
    const char *name;
    struct CMUnitTest test;
} regression;

int main(int argc, char **argv)
{
    const struct CMUnitTest suite[] = {
        T(test_allocator_wrapper_counts_and_fails),
        T(test_solve_allocation_failure_every_call_every_setting),
        T(test_load_allocation_failure_every_call),
        T(test_nothing_accepted_is_lost),
        T(test_million_duplicate_edges_then_solve_every_method),
        T(test_one_node_graph_every_setting),
        T(test_smallest_arenas_every_setting),
        T(test_small_arena_widest_outlier_search),
        T(test_no_edges_every_setting),
        T(test_hostile_information_every_setting),
        T(test_failed_load_leaves_solve_due),
        T(test_corpus_replay),
    };
    const regression bugs[] = {
        {"io_uninitialised_handle", T(regression_io_uninitialised_handle)},
        {"write_graph_gps_on_node_without_pose", T(regression_write_graph_gps_on_node_without_pose)},
        {"add_edge_undocumented_numerical", T(regression_add_edge_undocumented_numerical)},
        {"solve_gps_fixes_on_one_node", T(regression_solve_gps_fixes_on_one_node)},
        {"chi2_nan_huge_measurement", T(regression_chi2_nan_huge_measurement)},
        {"oom_free_uninitialised_cholesky", T(regression_oom_free_uninitialised_cholesky)},
        {"update_marks_unconnected_keyframes_solved", T(regression_update_marks_unconnected_keyframes_solved)},
    };
    size_t k;
    if (argc >= 2 && strcmp(argv[1], "--list") == 0) {
        for (k = 0; k < sizeof bugs / sizeof bugs[0]; ++k) printf("%s\n", bugs[k].name);
        return 0;
    }
    if (argc >= 3 && strcmp(argv[1], "--regression") == 0) {
        for (k = 0; k < sizeof bugs / sizeof bugs[0]; ++k)
            if (strcmp(argv[2], bugs[k].name) == 0) {
                /* in a child: a bug that crashes (or hangs: 600 s) is a failed check too, an
                 * ordinary exit status (also for WILL_FAIL, while a bug is open) */
                struct CMUnitTest one[1];
                int status = 0;
                pid_t pid;
                one[0] = bugs[k].test;
                /* under qemu-user a forked child spins (scripts/cross-aarch64.sh): run in place */
                if (getenv("VFT_EMULATED") != NULL)
                    return _cmocka_run_group_tests(bugs[k].name, one, 1, group_setup, group_teardown) ? 1 : 0;
                fflush(NULL);
                pid = fork();
                if (pid < 0) return 2;
                if (pid == 0) {
                    alarm(600);
                    _exit(_cmocka_run_group_tests(bugs[k].name, one, 1, group_setup, group_teardown) ? 1 : 0);
                }
                if (waitpid(pid, &status, 0) != pid) return 2;
                if (WIFSIGNALED(status)) {
                    fprintf(stderr, "regression %s: the check died of signal %d\n", bugs[k].name,
                            WTERMSIG(status));
                    return 1;
                }
                return WIFEXITED(status) && WEXITSTATUS(status) == 0 ? 0 : 1;
            }
        fprintf(stderr, "unknown regression '%s' (--list names them)\n", argv[2]);
        return 2;
    }
    /* VFT_FILTER / VFT_SKIP: cmocka glob patterns of test names to run / to leave out */
    if (getenv("VFT_FILTER") != NULL) cmocka_set_test_filter(getenv("VFT_FILTER"));
    if (getenv("VFT_SKIP") != NULL) cmocka_set_skip_filter(getenv("VFT_SKIP"));
    return vt_run_group_tests(suite, group_setup, group_teardown);
}
