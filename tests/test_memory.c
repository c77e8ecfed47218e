/*
 * Solve memory (DESIGN.md "Solve memory"): the caller's allocator (config.alloc / release), the
 * predicted bound (vfslam_solve_stats.solve_bytes_predicted, vfslam_solve_bytes) and its limit
 * (config.max_solve_bytes).  The heap meter (tools/heap_meter.h) is linked in: it replaces malloc
 * and friends in this executable, so CSparse's blocks and the library's are both counted.
 *
 * The test allocator takes its blocks from one pool allocated before any measured window, so a
 * block it hands out is never a malloc the meter sees: a solve's libc calls with the hook set are
 * then CSparse's alone, and they must be exactly the calls without it minus the hook's.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "test_support.h"

#include "core/internal.h"
#include "solve/certify.h"

#include "heap_meter.h"

/* ---- the counting (and failing) allocator -------------------------------------------------- */

#define POOL_BYTES ((size_t)64 << 20)

typedef struct pool {
    unsigned char *base;
    size_t used;
    unsigned long calls, releases;
    long live;                 /* blocks handed out and not released */
    unsigned long fail_at;     /* fail the fail_at-th call (0: never) */
    int fail_after;            /* and every call after it */
} pool;

static pool g_pool;

static void *pool_alloc(void *user, size_t bytes)
{
    pool *p = user;
    size_t start = (p->used + 15u) & ~(size_t)15u;
    ++p->calls;
    if (p->fail_at != 0 && (p->calls == p->fail_at || (p->fail_after && p->calls > p->fail_at)))
        return NULL;
    if (start + 16 + bytes > POOL_BYTES) return NULL;
    p->used = start + 16 + bytes;
    memcpy(p->base + start, &bytes, sizeof bytes); /* the size, ahead of the block */
    ++p->live;
    return p->base + start + 16;
}

static void pool_release(void *user, void *block)
{
    pool *p = user;
    unsigned char *b = block;
    ++p->releases;
    if (b < p->base + 16 || b >= p->base + POOL_BYTES) { p->live = -1000000; return; } /* not ours */
    --p->live;
}

static void pool_reset(unsigned long fail_at, int fail_after)
{
    g_pool.used = 0;
    g_pool.calls = g_pool.releases = 0;
    g_pool.live = 0;
    g_pool.fail_at = fail_at;
    g_pool.fail_after = fail_after;
}

static void hook(vfslam_config *c)
{
    c->alloc = pool_alloc;
    c->release = pool_release;
    c->alloc_user = &g_pool;
}

/* ---- graphs --------------------------------------------------------------------------------- */

static vfslam_sim_graph g_small, g_gps, g_large, g_false;

static int generate_false(vfslam_sim_graph *g, uint32_t keyframes, uint32_t gps_every, uint64_t seed,
                          double false_loops)
{
    vfslam_sim_config sc;
    vfslam_sim_config_default(&sc);
    sc.false_loop_fraction = false_loops;
    sc.keyframes = keyframes;
    sc.gps_every = gps_every;
    sc.seed = seed;
    return vfslam_sim_generate(&sc, g);
}

static int generate(vfslam_sim_graph *g, uint32_t keyframes, uint32_t gps_every, uint64_t seed)
{
    return generate_false(g, keyframes, gps_every, seed, 0.0);
}

static int setup(void **state)
{
    (void)state;
    g_pool.base = malloc(POOL_BYTES);
    if (!g_pool.base) return -1;
    if (generate(&g_small, 300, 0, 3) != VFSLAM_OK) return -1;
    if (generate(&g_gps, 400, 10, 5) != VFSLAM_OK) return -1;
    if (generate(&g_large, 1500, 0, 9) != VFSLAM_OK) return -1;
    /* 10 % false closures: §6 rejects some (vfslam-sim --keyframes 300 --seed 2 --false-loops 0.1) */
    if (generate_false(&g_false, 300, 0, 2, 0.1) != VFSLAM_OK) return -1;
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    vfslam_sim_free(&g_small);
    vfslam_sim_free(&g_gps);
    vfslam_sim_free(&g_large);
    vfslam_sim_free(&g_false);
    free(g_pool.base);
    return 0;
}

static vfslam_config config_of(vfslam_method method, vfslam_linear_solver linear, vfslam_certify_mode certify)
{
    vfslam_config c;
    vfslam_config_default(&c);
    c.method = method;
    c.linear_solver = linear;
    c.certify = certify;
    c.outliers = VFSLAM_OUTLIERS_KEEP;
    return c;
}

/* a handle with the graph fed (arena from malloc: outside any measured window) */
static vfslam_t *load(const vfslam_sim_graph *g, const vfslam_config *c)
{
    vfslam_limits l = vfslam_sim_limits(g);
    vfslam_t *slam = vt_make(&l, c);
    assert_non_null(slam);
    assert_code(vfslam_sim_feed(g, slam, 1), VFSLAM_OK);
    return slam;
}

static void poses_of(const vfslam_t *slam, const vfslam_sim_graph *g, vfslam_pose *out)
{
    uint32_t k;
    for (k = 0; k < g->node_count; ++k)
        assert_code(vfslam_get_pose(slam, g->ids[k], &out[k], NULL), VFSLAM_OK);
}

static void assert_same_poses(const vfslam_t *slam, const vfslam_sim_graph *g, const vfslam_pose *want)
{
    uint32_t k;
    for (k = 0; k < g->node_count; ++k) {
        vfslam_pose p;
        assert_code(vfslam_get_pose(slam, g->ids[k], &p, NULL), VFSLAM_OK);
        assert_memory_equal(&p, &want[k], sizeof p);
    }
}

/* ---- (a) every block of the library's own through the hook ------------------------------- */

typedef struct measured {
    int rc;
    size_t libc_calls, libc_peak, libc_left;
    vfslam_solve_stats st;
} measured;

static measured solve_measured(vfslam_t *slam)
{
    measured r;
    size_t before = vfslam_heap_meter_current();
    memset(&r, 0, sizeof r);
    vfslam_heap_meter_reset();
    r.rc = vfslam_solve(slam, &r.st);
    r.libc_calls = vfslam_heap_meter_calls();
    r.libc_peak = vfslam_heap_meter_peak() - before;
    r.libc_left = vfslam_heap_meter_current() - before;
    return r;
}

static void hook_takes_every_block(vfslam_method method, vfslam_linear_solver linear,
                                   vfslam_certify_mode certify, int expect_calls)
{
    vfslam_config c = config_of(method, linear, certify);
    vfslam_t *plain = load(&g_gps, &c), *hooked;
    measured a, b;
    a = solve_measured(plain);
    assert_code(a.rc, VFSLAM_OK);
    assert_int_equal(a.libc_left, 0);
    hook(&c);
    hooked = load(&g_gps, &c);
    pool_reset(0, 0);
    b = solve_measured(hooked);
    assert_code(b.rc, VFSLAM_OK);
    assert_int_equal(b.libc_left, 0);
    assert_int_equal(g_pool.live, 0);                 /* everything it took, it gave back */
    assert_int_equal(g_pool.calls, g_pool.releases);
    if (expect_calls) assert_true(g_pool.calls > 0);
    /* the same solve: libc's calls without the hook are CSparse's plus the library's own, and
     * with it the library's own went to the hook, every one */
    assert_int_equal(b.libc_calls + g_pool.calls, a.libc_calls);
    assert_true(b.st.chi2_final == a.st.chi2_final);
    vt_free(plain);
    vt_free(hooked);
}

static void test_hook_takes_every_block(void **state)
{
    (void)state;
    hook_takes_every_block(VFSLAM_METHOD_FULL, VFSLAM_LINEAR_CHOLESKY, VFSLAM_CERTIFY_OFF, 1);
    hook_takes_every_block(VFSLAM_METHOD_DECOUPLED, VFSLAM_LINEAR_CHOLESKY, VFSLAM_CERTIFY_OFF, 1);
    hook_takes_every_block(VFSLAM_METHOD_FULL, VFSLAM_LINEAR_QR, VFSLAM_CERTIFY_OFF, 0);
    hook_takes_every_block(VFSLAM_METHOD_SEED, VFSLAM_LINEAR_QR, VFSLAM_CERTIFY_OFF, 0);
    hook_takes_every_block(VFSLAM_METHOD_FULL, VFSLAM_LINEAR_CHOLESKY, VFSLAM_CERTIFY_RESTART, 1);
}

/* ---- (b) a failing allocator ---------------------------------------------------------------- */

/* Fail the library's k-th allocation, for every k it makes: OUT_OF_MEMORY each time, nothing
 * leaked (pool and libc), the last poses intact. */
static void failing_allocator(vfslam_certify_mode certify)
{
    vfslam_config c = config_of(VFSLAM_METHOD_FULL, VFSLAM_LINEAR_CHOLESKY, certify);
    vfslam_t *slam;
    vfslam_pose *before = malloc(sizeof(vfslam_pose) * g_small.node_count);
    unsigned long total, k;
    assert_non_null(before);
    hook(&c);
    slam = load(&g_small, &c);
    pool_reset(0, 0);
    assert_code(vfslam_solve(slam, NULL), VFSLAM_OK);
    total = g_pool.calls;
    assert_true(total > 0);
    poses_of(slam, &g_small, before);
    for (k = 1; k <= total; ++k) {
        measured r;
        pool_reset(k, (int)(k & 1)); /* odd k: that call and every later one fail */
        r = solve_measured(slam);
        assert_code(r.rc, VFSLAM_ERR_OUT_OF_MEMORY);
        assert_int_equal(g_pool.live, 0);
        assert_int_equal(r.libc_left, 0);
        assert_non_null(strstr(vfslam_last_error(slam), "memory"));
        assert_same_poses(slam, &g_small, before);
    }
    pool_reset(0, 0);
    assert_code(vfslam_solve(slam, NULL), VFSLAM_OK);
    vt_free(slam);
    free(before);
}

static void test_failing_allocator(void **state)
{
    (void)state;
    failing_allocator(VFSLAM_CERTIFY_OFF);
    failing_allocator(VFSLAM_CERTIFY_CHECK);
}

/* ---- (c) config.max_solve_bytes --------------------------------------------------------------- */

/* n with a space every three digits, as the library's message writes it */
static void grouped(size_t n, char *out)
{
    char d[32];
    int len = 0, k, o = 0;
    do { d[len++] = (char)('0' + (int)(n % 10)); n /= 10; } while (n);
    for (k = len - 1; k >= 0; --k) {
        out[o++] = d[k];
        if (k > 0 && k % 3 == 0) out[o++] = ' ';
    }
    out[o] = '\0';
}

static void memory_limit(vfslam_method method, vfslam_linear_solver linear, vfslam_certify_mode certify)
{
    vfslam_config c = config_of(method, linear, certify);
    vfslam_t *slam = load(&g_gps, &c);
    vfslam_solve_stats st, again;
    vfslam_pose *before = malloc(sizeof(vfslam_pose) * g_gps.node_count);
    char text[32], want[96];
    size_t limit;
    measured r;
    assert_non_null(before);
    assert_code(vfslam_solve(slam, &st), VFSLAM_OK);
    assert_true(st.solve_bytes_predicted > 0);
    poses_of(slam, &g_gps, before);
    /* below the need: refused before the factorisation that needs more, nothing changed */
    limit = st.solve_bytes_predicted - 1;
    c.max_solve_bytes = limit;
    assert_code(vfslam_set_config(slam, &c), VFSLAM_OK);
    r = solve_measured(slam);
    assert_code(r.rc, VFSLAM_ERR_SOLVE_MEMORY_LIMIT);
    assert_int_equal(r.libc_left, 0);
    grouped(limit, text);
    snprintf(want, sizeof want, "config.max_solve_bytes is %s", text);
    assert_non_null(strstr(vfslam_last_error(slam), want));
    assert_non_null(strstr(vfslam_last_error(slam), "bytes of heap"));
    grouped(st.solve_bytes_predicted, text);
    snprintf(want, sizeof want, "needs %s bytes", text);
    assert_non_null(strstr(vfslam_last_error(slam), want));
    assert_same_poses(slam, &g_gps, before);
    /* a tenth of it: refused too, by an earlier stage maybe */
    c.max_solve_bytes = st.solve_bytes_predicted / 10;
    assert_code(vfslam_set_config(slam, &c), VFSLAM_OK);
    assert_code(vfslam_solve(slam, NULL), VFSLAM_ERR_SOLVE_MEMORY_LIMIT);
    assert_same_poses(slam, &g_gps, before);
    /* exactly the bound: solved, the same map */
    c.max_solve_bytes = st.solve_bytes_predicted;
    assert_code(vfslam_set_config(slam, &c), VFSLAM_OK);
    assert_code(vfslam_solve(slam, &again), VFSLAM_OK);
    assert_int_equal(again.solve_bytes_predicted, st.solve_bytes_predicted);
    assert_same_poses(slam, &g_gps, before);
    vt_free(slam);
    free(before);
}

static void test_memory_limit(void **state)
{
    (void)state;
    memory_limit(VFSLAM_METHOD_FULL, VFSLAM_LINEAR_CHOLESKY, VFSLAM_CERTIFY_OFF);
    memory_limit(VFSLAM_METHOD_FULL, VFSLAM_LINEAR_QR, VFSLAM_CERTIFY_OFF);
    memory_limit(VFSLAM_METHOD_SEED, VFSLAM_LINEAR_QR, VFSLAM_CERTIFY_OFF);
    memory_limit(VFSLAM_METHOD_DECOUPLED, VFSLAM_LINEAR_CHOLESKY, VFSLAM_CERTIFY_CHECK);
}

/* ---- (d) the query equals the solve's prediction ---------------------------------------- */

static void query_equals_solve(const vfslam_sim_graph *g, vfslam_method method, vfslam_linear_solver linear,
                               vfslam_certify_mode certify, int equal)
{
    vfslam_config c = config_of(method, linear, certify);
    vfslam_t *slam = load(g, &c);
    vfslam_solve_stats st;
    size_t bytes = 0, before = vfslam_heap_meter_current();
    assert_code(vfslam_solve_bytes(slam, &bytes), VFSLAM_OK);
    assert_int_equal(vfslam_heap_meter_current(), before); /* its analyses are freed */
    assert_true(bytes > 0);
    assert_code(vfslam_solve(slam, &st), VFSLAM_OK);
    if (equal) assert_int_equal(bytes, st.solve_bytes_predicted);
    else assert_true(bytes >= st.solve_bytes_predicted);
    vt_free(slam);
}

/* §6 on, false closures rejected: the query counts every edge and the cycle test's set, the
 * larger (a smaller pattern can fill more: the seed's QR here, with every edge alone, was below) */
static void query_bounds_rejecting_solve(vfslam_method method, vfslam_linear_solver linear,
                                         vfslam_certify_mode certify)
{
    vfslam_config c = config_of(method, linear, certify);
    vfslam_t *slam;
    vfslam_solve_stats st;
    size_t bytes = 0;
    c.outliers = VFSLAM_OUTLIERS_REJECT;
    slam = load(&g_false, &c);
    assert_code(vfslam_solve_bytes(slam, &bytes), VFSLAM_OK);
    assert_code(vfslam_solve(slam, &st), VFSLAM_OK);
    assert_true(st.edges_rejected > 0);
    if (!(bytes >= st.solve_bytes_predicted)) {
        print_error("method %d linear %d certify %d: query %zu below the solve's %zu\n", (int)method,
                    (int)linear, (int)certify, bytes, st.solve_bytes_predicted);
        fail();
    }
    vt_free(slam);
}

static void test_query_bounds_rejecting_solve(void **state)
{
    (void)state;
    query_bounds_rejecting_solve(VFSLAM_METHOD_SEED, VFSLAM_LINEAR_QR, VFSLAM_CERTIFY_OFF);
    query_bounds_rejecting_solve(VFSLAM_METHOD_DECOUPLED, VFSLAM_LINEAR_CHOLESKY, VFSLAM_CERTIFY_OFF);
    query_bounds_rejecting_solve(VFSLAM_METHOD_FULL, VFSLAM_LINEAR_CHOLESKY, VFSLAM_CERTIFY_OFF);
    query_bounds_rejecting_solve(VFSLAM_METHOD_FULL, VFSLAM_LINEAR_QR, VFSLAM_CERTIFY_OFF);
    query_bounds_rejecting_solve(VFSLAM_METHOD_FULL, VFSLAM_LINEAR_CHOLESKY, VFSLAM_CERTIFY_CHECK);
}

static void test_query_equals_solve(void **state)
{
    vfslam_t *slam;
    vfslam_limits l = {4, 4, 0, 0, 0};
    size_t bytes = 7;
    (void)state;
    query_equals_solve(&g_small, VFSLAM_METHOD_FULL, VFSLAM_LINEAR_CHOLESKY, VFSLAM_CERTIFY_OFF, 1);
    query_equals_solve(&g_gps, VFSLAM_METHOD_FULL, VFSLAM_LINEAR_CHOLESKY, VFSLAM_CERTIFY_OFF, 1);
    query_equals_solve(&g_gps, VFSLAM_METHOD_DECOUPLED, VFSLAM_LINEAR_CHOLESKY, VFSLAM_CERTIFY_OFF, 1);
    query_equals_solve(&g_gps, VFSLAM_METHOD_DECOUPLED, VFSLAM_LINEAR_QR, VFSLAM_CERTIFY_OFF, 1);
    query_equals_solve(&g_small, VFSLAM_METHOD_SEED, VFSLAM_LINEAR_QR, VFSLAM_CERTIFY_OFF, 1);
    query_equals_solve(&g_small, VFSLAM_METHOD_FULL, VFSLAM_LINEAR_CHOLESKY, VFSLAM_CERTIFY_CHECK, 1);
    query_equals_solve(&g_small, VFSLAM_METHOD_FULL, VFSLAM_LINEAR_CHOLESKY, VFSLAM_CERTIFY_RESTART, 1);
    /* QR polish: the damped pattern's factor counts in the query even when no step needed it */
    query_equals_solve(&g_small, VFSLAM_METHOD_FULL, VFSLAM_LINEAR_QR, VFSLAM_CERTIFY_OFF, 0);
    /* errors */
    assert_code(vfslam_solve_bytes(NULL, &bytes), VFSLAM_ERR_INVALID_ARGUMENT);
    slam = vt_make(&l, NULL);
    assert_code(vfslam_solve_bytes(slam, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_solve_bytes(slam, &bytes), VFSLAM_ERR_EMPTY);
    assert_int_equal(bytes, 7);
    assert_code(vfslam_add_keyframe(slam, 1, 0.0), VFSLAM_OK);
    assert_code(vfslam_solve_bytes(slam, &bytes), VFSLAM_OK);
    assert_int_equal(bytes, 0); /* one keyframe: no factorisation */
    assert_code(vfslam_add_keyframe(slam, 2, 0.0), VFSLAM_OK);
    assert_code(vfslam_solve_bytes(slam, &bytes), VFSLAM_ERR_EMPTY);
    vt_free(slam);
}

/* ---- (e) the measured peak is within the bound -------------------------------------------- */

static void peak_within_bound(const vfslam_sim_graph *g, vfslam_method method, vfslam_linear_solver linear,
                              vfslam_certify_mode certify)
{
    vfslam_config c = config_of(method, linear, certify);
    vfslam_t *slam;
    measured r;
    c.outliers = VFSLAM_OUTLIERS_REJECT;
    slam = load(g, &c);
    r = solve_measured(slam);
    assert_code(r.rc, VFSLAM_OK);
    if (!(r.libc_peak <= r.st.solve_bytes_predicted) || !(r.st.solve_bytes_predicted <= 2 * r.libc_peak)) {
        print_error("method %d linear %d certify %d, %u keyframes: peak %zu, predicted %zu\n", (int)method,
                    (int)linear, (int)certify, g->node_count, r.libc_peak, r.st.solve_bytes_predicted);
        fail();
    }
    vt_free(slam);
}

static void test_peak_within_bound(void **state)
{
    const vfslam_sim_graph *graphs[3];
    int k, method, linear, certify;
    (void)state;
    graphs[0] = &g_small;
    graphs[1] = &g_gps;
    graphs[2] = &g_large;
    for (k = 0; k < 3; ++k)
        for (method = 0; method < 3; ++method)
            for (linear = 0; linear < 2; ++linear)
                for (certify = 0; certify < 2; ++certify) {
                    if (method == VFSLAM_METHOD_SEED && linear == VFSLAM_LINEAR_CHOLESKY) continue; /* QR always */
                    peak_within_bound(graphs[k], (vfslam_method)method, (vfslam_linear_solver)linear,
                                      certify ? VFSLAM_CERTIFY_CHECK : VFSLAM_CERTIFY_OFF);
                }
}

/* ---- the certificate's escape (runs only after a refusal) ------------------------------------ */

#define RING 40

/* test_certify.c's ring, its optimum's headings wound through one extra turn: refused, escaped */
static void test_escape_within_bound(void **state)
{
    vt_graph g;
    vt_rng r = {77};
    vfslam_config cfg;
    vfslam_solve_stats st;
    vfslam_t *slam;
    vfs_graph G;
    vfs_stage S;
    vfslam_pose start[RING], chordal[RING];
    vfslam_certificate c;
    size_t before, peak;
    uint32_t k;
    (void)state;
    vt_graph_init(&g, RING, RING);
    for (k = 0; k < RING; ++k) {
        double a = 2.0 * VT_PI * k / RING;
        g.ids[k] = 1000 + (int64_t)k;
        g.truth[k].x = 10.0 * sin(a);
        g.truth[k].y = 10.0 - 10.0 * cos(a);
        g.truth[k].theta = remainder(a, 2.0 * VT_PI);
    }
    for (k = 0; k < RING; ++k) vt_graph_edge(&g, k, (k + 1) % RING, 0.05, 0.02, 1.0, &r);
    vfslam_config_default(&cfg);
    cfg.certify = VFSLAM_CERTIFY_CHECK;
    cfg.outliers = VFSLAM_OUTLIERS_KEEP;
    slam = vt_graph_solve(&g, &cfg, &st);
    assert_non_null(slam);
    for (k = 0; k < RING; ++k) {
        int64_t id;
        assert_code(vfslam_node_id(slam, k, &id), VFSLAM_OK);
        assert_code(vfslam_get_pose(slam, id, &start[k], NULL), VFSLAM_OK);
        start[k].theta = remainder(start[k].theta + 2.0 * VT_PI * k / RING, 2.0 * VT_PI);
    }
    G = vfs_graph_of(slam);
    S = vfs_stage_of(slam, &G); /* the handle's heap account, afresh */
    before = vfslam_heap_meter_current();
    vfslam_heap_meter_reset();
    assert_code(vfs_certify(&S, start, chordal, &c), VFSLAM_OK);
    peak = vfslam_heap_meter_peak() - before;
    assert_int_equal(vfslam_heap_meter_current(), before);
    assert_true(c.escapes >= 1);                 /* the escape ran, and was predicted */
    assert_int_equal(S.heap->held, 0);
    print_message("escape: heap peak %zu, predicted %zu\n", peak, S.heap->predicted);
    if (!(peak <= S.heap->predicted)) {
        print_error("escape: peak %zu above the prediction %zu\n", peak, S.heap->predicted);
        fail();
    }
    vt_graph_free(&g);
    vt_free(slam);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_hook_takes_every_block),
        cmocka_unit_test(test_failing_allocator),
        cmocka_unit_test(test_memory_limit),
        cmocka_unit_test(test_query_equals_solve),
        cmocka_unit_test(test_query_bounds_rejecting_solve),
        cmocka_unit_test(test_peak_within_bound),
        cmocka_unit_test(test_escape_within_bound),
    };
    return vt_run_group_tests(tests, setup, teardown);
}
