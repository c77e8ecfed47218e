/*
 * The ingestion contract of include/vfslam/vfslam.h: arena sizing and set-up, keyframes, edges,
 * GPS fixes, error names, the solve's own refusals and NULL handles.
 *
 * Every rejection is checked three ways: the exact error code, a non-empty vfslam_last_error()
 * (which a preceding success had emptied), and "a rejected call changes nothing": counts, ids,
 * timestamps, poses and their sources, stored edges, GPS fixes and the config are compared
 * bit for bit with a snapshot taken just before the call.
 */
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "test_support.h"

#define PI 3.14159265358979323846

/* --- helpers ---------------------------------------------------------------------------------- */


static void check_near(double a, double b, double tol, const char *what, const char *file, int line)
{
    if (!(fabs(a - b) <= tol)) {
        print_error("%s:%d: %s: %.17g vs %.17g (tolerance %g)\n", file, line, what, a, b, tol);
        _fail(file, line);
    }
}
#define assert_near(a, b, tol) check_near((a), (b), (tol), #a " ~ " #b, __FILE__, __LINE__)

static double wrap(double a)
{
    return a - 2.0 * PI * floor((a + PI) / (2.0 * PI));
}

static vfslam_limits limits_of(uint32_t nodes, uint32_t edges, uint32_t gps)
{
    vfslam_limits l = {0, 0, 0, 0, 0};
    l.max_nodes = nodes;
    l.max_edges = edges;
    l.max_gps_fixes = gps;
    return l;
}

/* A tracked handle with the default config: the teardown frees it if an assertion jumps out. */
static vfslam_t *make(uint32_t nodes, uint32_t edges, uint32_t gps)
{
    vfslam_limits l = limits_of(nodes, edges, gps);
    return vt_track(vt_make(&l, NULL));
}

/* Everything observable through the public read-back API, for at most SNAP_MAX records of each
 * kind: all of them in a small graph; in a large one the first SNAP_HEAD, SNAP_MID spread evenly
 * over the middle and the last SNAP_LAST, so damage past the head (the 100k tests) is seen too
 * while a snapshot stays a few hundred reads. */
#define SNAP_MAX 64
#define SNAP_HEAD 48
#define SNAP_MID 12
#define SNAP_LAST (SNAP_MAX - SNAP_HEAD - SNAP_MID)

/* Records a snapshot of `count` holds. */
static uint32_t snap_slots(uint32_t count)
{
    return count < SNAP_MAX ? count : SNAP_MAX;
}

/* The record index kept in `slot` (< snap_slots(count)). */
static uint32_t snap_index(uint32_t count, uint32_t slot)
{
    uint32_t mid;
    if (count <= SNAP_MAX || slot < SNAP_HEAD) return slot;
    if (slot >= SNAP_HEAD + SNAP_MID) return count - SNAP_MAX + slot; /* the last SNAP_LAST */
    mid = count - SNAP_HEAD - SNAP_LAST;
    return SNAP_HEAD + (uint32_t)((uint64_t)mid * (slot - SNAP_HEAD) / SNAP_MID);
}

typedef struct snapshot {
    uint32_t nodes, edges, gps;
    int64_t id[SNAP_MAX];
    double ts[SNAP_MAX];
    int pose_rc[SNAP_MAX];
    vfslam_pose_source source[SNAP_MAX];
    vfslam_pose pose[SNAP_MAX];
    vfslam_edge edge[SNAP_MAX];
    vfslam_edge_status status[SNAP_MAX];
    vfslam_gps_fix fix[SNAP_MAX];
    vfslam_config config;
    int solve_due;
} snapshot;

static void snap_take(const vfslam_t *slam, snapshot *s)
{
    uint32_t k;
    memset(s, 0, sizeof *s);
    s->nodes = vfslam_node_count(slam);
    s->edges = vfslam_edge_count(slam);
    s->gps = vfslam_gps_count(slam);
    for (k = 0; k < snap_slots(s->nodes); ++k) {
        assert_code(vfslam_node_id(slam, snap_index(s->nodes, k), &s->id[k]), VFSLAM_OK);
        assert_code(vfslam_node_timestamp(slam, s->id[k], &s->ts[k]), VFSLAM_OK);
        s->source[k] = (vfslam_pose_source)-1;
        s->pose_rc[k] = vfslam_get_pose(slam, s->id[k], &s->pose[k], &s->source[k]);
    }
    for (k = 0; k < snap_slots(s->edges); ++k) {
        assert_code(vfslam_get_edge(slam, snap_index(s->edges, k), &s->edge[k]), VFSLAM_OK);
        assert_code(vfslam_get_edge_status(slam, snap_index(s->edges, k), &s->status[k]),
                    VFSLAM_OK);
    }
    for (k = 0; k < snap_slots(s->gps); ++k)
        assert_code(vfslam_get_gps(slam, snap_index(s->gps, k), &s->fix[k]), VFSLAM_OK);
    assert_code(vfslam_get_config(slam, &s->config), VFSLAM_OK);
    s->solve_due = vfslam_solve_due(slam);
}

static void snap_check(const vfslam_t *slam, const snapshot *before, const char *file, int line)
{
    snapshot now;
    uint32_t k;
    snap_take(slam, &now);
    if (now.nodes != before->nodes || now.edges != before->edges || now.gps != before->gps) {
        print_error("%s:%d: counts changed: nodes %u->%u edges %u->%u gps %u->%u\n", file, line,
                    before->nodes, now.nodes, before->edges, now.edges, before->gps, now.gps);
        _fail(file, line);
    }
    for (k = 0; k < snap_slots(now.nodes); ++k) {
        int same = now.id[k] == before->id[k] && vt_same_bits(now.ts[k], before->ts[k]) &&
                   now.pose_rc[k] == before->pose_rc[k] && now.source[k] == before->source[k];
        if (same && now.pose_rc[k] == VFSLAM_OK)
            same = vt_same_bits(now.pose[k].x, before->pose[k].x) &&
                   vt_same_bits(now.pose[k].y, before->pose[k].y) &&
                   vt_same_bits(now.pose[k].theta, before->pose[k].theta);
        if (!same) {
            print_error("%s:%d: node %u (id %lld) changed: pose rc %d->%d source %d->%d\n", file,
                        line, snap_index(now.nodes, k), (long long)before->id[k], before->pose_rc[k],
                        now.pose_rc[k], (int)before->source[k], (int)now.source[k]);
            _fail(file, line);
        }
    }
    for (k = 0; k < snap_slots(now.edges); ++k)
        if (!vt_same_edge(&now.edge[k], &before->edge[k]) ||
            !vt_same_status(&now.status[k], &before->status[k])) {
            print_error("%s:%d: edge %u or its status changed\n", file, line,
                        snap_index(now.edges, k));
            _fail(file, line);
        }
    for (k = 0; k < snap_slots(now.gps); ++k)
        if (!vt_same_fix(&now.fix[k], &before->fix[k])) {
            print_error("%s:%d: GPS fix %u changed\n", file, line, snap_index(now.gps, k));
            _fail(file, line);
        }
    if (!vt_same_config(&now.config, &before->config)) {
        print_error("%s:%d: config changed\n", file, line);
        _fail(file, line);
    }
    if (now.solve_due != before->solve_due) {
        print_error("%s:%d: vfslam_solve_due changed %d -> %d\n", file, line, before->solve_due,
                    now.solve_due);
        _fail(file, line);
    }
}

/* Empty the handle's message through a call that succeeds and changes nothing. */
static void clear_error(vfslam_t *slam)
{
    vfslam_config cfg;
    assert_code(vfslam_get_config(slam, &cfg), VFSLAM_OK);
    assert_code(vfslam_set_config(slam, &cfg), VFSLAM_OK);
    assert_string_equal(vfslam_last_error(slam), "");
}

/* A rejected mutating call: exact code, a message, and nothing changed. */
#define EXPECT_REJECT(slam, call, code)                                \
    do {                                                               \
        snapshot before_;                                              \
        const char *msg_;                                              \
        snap_take((slam), &before_);                                   \
        clear_error(slam);                                             \
        assert_code((call), (code));                                   \
        msg_ = vfslam_last_error(slam);                                \
        assert_non_null(msg_);                                         \
        if (msg_[0] == '\0') {                                         \
            print_error("%s: rejected without a message\n", #call);    \
            fail();                                                    \
        }                                                              \
        snap_check((slam), &before_, __FILE__, __LINE__);              \
    } while (0)

/* A successful mutating call leaves an empty message. */
#define EXPECT_OK(slam, call)                                          \
    do {                                                               \
        assert_code((call), VFSLAM_OK);                                \
        assert_string_equal(vfslam_last_error(slam), "");              \
    } while (0)

/* Keyframes first_id, first_id + 1, ... (count of them) at timestamps 0, dt, 2 dt, ...: each
 * accepted with an empty message. */
static void add_keyframes(vfslam_t *slam, int64_t first_id, uint32_t count, double dt)
{
    uint32_t k;
    for (k = 0; k < count; ++k) EXPECT_OK(slam, vfslam_add_keyframe(slam, first_id + k, dt * k));
}

/*
 * The fixture most rejection tests start from: keyframes 10 (the gauge), 11 and 12, one edge
 * 10->11, and 12 left unconnected, so a rejected edge that leaked into the graph would give 12 a
 * pose.  The streaming policy solves on loop closures, so a leaked closure would make a solve due.
 * Room for a few more of everything.
 */
static vfslam_t *make_base(void)
{
    vfslam_t *slam = make(8, 8, 4);
    vfslam_edge e = vt_edge(10, 11, 1.0, 0.5, 0.25);
    vfslam_config cfg;
    vfslam_config_default(&cfg);
    cfg.policy = VFSLAM_POLICY_LOOP_CLOSURE;
    EXPECT_OK(slam, vfslam_set_config(slam, &cfg));
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 10, 1.0));
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 11, 2.0));
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 12, 3.0));
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    return slam;
}

static vfslam_pose pose_of(double x, double y, double theta)
{
    vfslam_pose p;
    p.x = x;
    p.y = y;
    p.theta = theta;
    return p;
}

/* SE(2) in the g2o convention, written out independently of src/core/se2.c */
static vfslam_pose compose(vfslam_pose a, vfslam_pose b)
{
    double c = cos(a.theta), s = sin(a.theta);
    return pose_of(a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y, wrap(a.theta + b.theta));
}

static vfslam_pose inverse(vfslam_pose a)
{
    double c = cos(a.theta), s = sin(a.theta);
    return pose_of(-(c * a.x + s * a.y), -(-s * a.x + c * a.y), wrap(-a.theta));
}

static void assert_pose_near(const vfslam_t *slam, int64_t id, vfslam_pose want, double tol)
{
    vfslam_pose got;
    assert_code(vfslam_get_pose(slam, id, &got, NULL), VFSLAM_OK);
    assert_near(got.x, want.x, tol);
    assert_near(got.y, want.y, tol);
    assert_near(wrap(got.theta - want.theta), 0.0, tol);
}

/* Whether this build converts geodetic fixes (a first vfslam_add_gps says NOT_AVAILABLE if not). */
static int geo_available(void)
{
    vfslam_t *slam = make(1, 1, 1);
    int rc;
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 1, 0.0));
    rc = vfslam_add_gps(slam, 1, 48.8566, 2.3522, 2.0);
    if (rc != VFSLAM_OK) {
        assert_code(rc, VFSLAM_ERR_NOT_AVAILABLE);
        assert_string_not_equal(vfslam_last_error(slam), "");
        assert_int_equal(vfslam_gps_count(slam), 0);
    }
    vt_release(slam);
    return rc == VFSLAM_OK;
}

/* --- vfslam_required_bytes ---------------------------------------------------------------------- */

static void test_required_bytes_zero_for_null_and_zero_limits(void **state)
{
    vfslam_limits l = {0, 0, 0, 0, 0};
    (void)state;
    assert_int_equal(vfslam_required_bytes(NULL), 0);
    l = limits_of(0, 10, 10);
    assert_int_equal(vfslam_required_bytes(&l), 0);
    l = limits_of(10, 0, 10);
    assert_int_equal(vfslam_required_bytes(&l), 0);
    l = limits_of(0, 0, 0);
    assert_int_equal(vfslam_required_bytes(&l), 0);
    /* zero GPS fixes is a valid limit */
    l = limits_of(10, 10, 0);
    assert_true(vfslam_required_bytes(&l) > 0);
}

static void test_required_bytes_zero_for_limits_near_uint32_max(void **state)
{
    const uint32_t huge[] = {UINT32_MAX, UINT32_MAX - 1, UINT32_MAX / 2 + 1, UINT32_MAX / 2};
    size_t k;
    (void)state;
    for (k = 0; k < sizeof huge / sizeof huge[0]; ++k) {
        vfslam_limits l = limits_of(huge[k], 10, 10);
        assert_int_equal(vfslam_required_bytes(&l), 0);
        l = limits_of(10, huge[k], 10);
        assert_int_equal(vfslam_required_bytes(&l), 0);
        l = limits_of(10, 10, huge[k]);
        assert_int_equal(vfslam_required_bytes(&l), 0);
        l = limits_of(huge[k], huge[k], huge[k]);
        assert_int_equal(vfslam_required_bytes(&l), 0);
    }
}

/* Sizes for limits 1, 2, 3, ... growing geometrically up to 2e8: positive and never shrinking. */
static void check_monotone(int which)
{
    uint64_t v = 1;
    size_t prev = 0, first = 0;
    while (v <= 200000000u) {
        vfslam_limits l = limits_of(1000, 1000, which == 2 ? 0 : 1000);
        size_t bytes;
        if (which == 0) l.max_nodes = (uint32_t)v;
        if (which == 1) l.max_edges = (uint32_t)v;
        if (which == 2) l.max_gps_fixes = (uint32_t)(v - 1); /* from 0 */
        bytes = vfslam_required_bytes(&l);
        if (bytes == 0 || bytes < prev) {
            print_error("limit %d = %llu: %zu bytes after %zu\n", which, (unsigned long long)v,
                        bytes, prev);
            fail();
        }
        if (first == 0) first = bytes;
        prev = bytes;
        v = v < 64 ? v + 1 : v + v / 3;
    }
    assert_true(prev > first); /* more capacity does cost more bytes */
}

static void test_required_bytes_positive_and_monotone_in_each_limit(void **state)
{
    vfslam_limits l = limits_of(1, 1, 0);
    (void)state;
    assert_true(vfslam_required_bytes(&l) > 0);
    check_monotone(0);
    check_monotone(1);
    check_monotone(2);
}

/* --- vfslam_init / vfslam_set_config ------------------------------------------------------------ */

/* A buffer with a known pattern, to show a rejected vfslam_init wrote nothing. */
typedef struct pattern_buf {
    unsigned char *mem; /* malloc'd: 16-byte aligned */
    size_t bytes;
} pattern_buf;

static pattern_buf pattern_alloc(size_t bytes)
{
    pattern_buf b;
    b.bytes = bytes;
    b.mem = malloc(bytes);
    assert_non_null(b.mem);
    memset(b.mem, 0xA5, bytes);
    return b;
}

static void assert_pattern_intact(const pattern_buf *b)
{
    size_t k;
    for (k = 0; k < b->bytes; ++k)
        if (b->mem[k] != 0xA5) {
            print_error("buffer byte %zu was written by a rejected vfslam_init\n", k);
            fail();
        }
}

#define SENTINEL ((vfslam_t *)(void *)&sentinel_target)
static int sentinel_target;

static void test_init_rejects_null_arguments(void **state)
{
    vfslam_limits l = limits_of(4, 4, 4);
    size_t bytes = vfslam_required_bytes(&l);
    pattern_buf b = pattern_alloc(bytes);
    vfslam_t *out = SENTINEL;
    (void)state;
    assert_code(vfslam_init(NULL, bytes, &l, NULL, &out), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_ptr_equal(out, SENTINEL);
    assert_code(vfslam_init(b.mem, bytes, NULL, NULL, &out), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_ptr_equal(out, SENTINEL);
    assert_code(vfslam_init(b.mem, bytes, &l, NULL, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_pattern_intact(&b);
    free(b.mem);
}

static void test_init_rejects_misaligned_buffer(void **state)
{
    vfslam_limits l = limits_of(4, 4, 4);
    size_t bytes = vfslam_required_bytes(&l), off;
    pattern_buf b = pattern_alloc(bytes + 16);
    vfslam_t *out = SENTINEL;
    (void)state;
    for (off = 1; off < 8; ++off) {
        assert_code(vfslam_init(b.mem + off, bytes, &l, NULL, &out), VFSLAM_ERR_BAD_ALIGNMENT);
        assert_ptr_equal(out, SENTINEL);
    }
    assert_pattern_intact(&b);
    free(b.mem);
}

/* The contract asks for 8-byte alignment only: a buffer that is 8- but not 16-aligned works,
 * through ingestion and a solve (the solver's scratch sits inside it). */
static void test_init_accepts_buffer_aligned_to_8_not_16(void **state)
{
    vfslam_limits l = limits_of(4, 4, 0);
    size_t bytes = vfslam_required_bytes(&l);
    unsigned char *raw = malloc(bytes + 16), *mem;
    vfslam_t *slam = NULL;
    vfslam_edge e;
    (void)state;
    assert_non_null(raw);
    mem = raw + (((uintptr_t)raw & 15u) == 0 ? 8 : 0);
    assert_int_equal((uintptr_t)mem & 15u, 8);
    assert_code(vfslam_init(mem, bytes, &l, NULL, &slam), VFSLAM_OK);
    assert_ptr_equal((void *)slam, (void *)mem);
    add_keyframes(slam, 0, 3, 1.0);
    e = vt_edge(0, 1, 1.0, 0.0, 0.1);
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    e = vt_edge(1, 2, 1.0, 0.2, 0.1);
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    EXPECT_OK(slam, vfslam_solve(slam, NULL));
    assert_pose_near(slam, 2, compose(pose_of(1.0, 0.0, 0.1), pose_of(1.0, 0.2, 0.1)), 1e-9);
    free(raw);
}

static void test_init_rejects_buffer_one_byte_short(void **state)
{
    vfslam_limits l = limits_of(4, 4, 4);
    size_t bytes = vfslam_required_bytes(&l);
    pattern_buf b = pattern_alloc(bytes);
    vfslam_t *out = SENTINEL;
    (void)state;
    assert_code(vfslam_init(b.mem, bytes - 1, &l, NULL, &out), VFSLAM_ERR_BUFFER_TOO_SMALL);
    assert_ptr_equal(out, SENTINEL);
    assert_code(vfslam_init(b.mem, 0, &l, NULL, &out), VFSLAM_ERR_BUFFER_TOO_SMALL);
    assert_ptr_equal(out, SENTINEL);
    assert_pattern_intact(&b);
    free(b.mem);
}

static void test_init_rejects_zero_and_oversized_limits(void **state)
{
    vfslam_limits l = limits_of(4, 4, 4);
    size_t bytes = vfslam_required_bytes(&l);
    pattern_buf b = pattern_alloc(bytes);
    vfslam_t *out = SENTINEL;
    (void)state;
    l = limits_of(0, 4, 4);
    assert_code(vfslam_init(b.mem, bytes, &l, NULL, &out), VFSLAM_ERR_BAD_LIMITS);
    l = limits_of(4, 0, 4);
    assert_code(vfslam_init(b.mem, bytes, &l, NULL, &out), VFSLAM_ERR_BAD_LIMITS);
    l = limits_of(UINT32_MAX, 4, 4);
    assert_code(vfslam_init(b.mem, bytes, &l, NULL, &out), VFSLAM_ERR_BAD_LIMITS);
    l = limits_of(4, UINT32_MAX, 4);
    assert_code(vfslam_init(b.mem, bytes, &l, NULL, &out), VFSLAM_ERR_BAD_LIMITS);
    l = limits_of(4, 4, UINT32_MAX);
    assert_code(vfslam_init(b.mem, bytes, &l, NULL, &out), VFSLAM_ERR_BAD_LIMITS);
    assert_ptr_equal(out, SENTINEL);
    assert_pattern_intact(&b);
    free(b.mem);
}

/* An arena of exactly vfslam_required_bytes() holds its full capacity and a solve of it, and
 * nothing is written past its end. */
static void test_init_exact_size_holds_full_capacity_without_overrun(void **state)
{
    static const vfslam_method methods[] = {VFSLAM_METHOD_SEED, VFSLAM_METHOD_DECOUPLED,
                                            VFSLAM_METHOD_FULL};
    vfslam_limits l = limits_of(5, 7, 3);
    size_t bytes = vfslam_required_bytes(&l), k;
    unsigned char *mem = malloc(bytes + 256);
    vfslam_t *slam = NULL;
    vfslam_pose truth[5];
    vfslam_config cfg;
    uint32_t i;
    (void)state;
    assert_non_null(mem);
    memset(mem + bytes, 0x5A, 256);
    assert_code(vfslam_init(mem, bytes, &l, NULL, &slam), VFSLAM_OK);
    for (i = 0; i < 5; ++i) {
        truth[i] = pose_of(2.0 * i, 0.5 * i * i, 0.3 * i);
        EXPECT_OK(slam, vfslam_add_keyframe(slam, (int64_t)i, (double)i));
    }
    for (i = 0; i < 7; ++i) {
        uint32_t a = i < 4 ? i : i - 4, b = i < 4 ? i + 1 : i - 2;
        vfslam_pose z = compose(inverse(truth[a]), truth[b]);
        vfslam_edge e = vt_edge(a, b, z.x, z.y, z.theta);
        EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    }
    for (i = 0; i < 3; ++i)
        EXPECT_OK(slam, vfslam_add_gps_local(slam, (int64_t)(2 * i), truth[2 * i].x + 100.0,
                                             truth[2 * i].y - 50.0, 0.5));
    assert_int_equal(vfslam_node_count(slam), 5);
    assert_int_equal(vfslam_edge_count(slam), 7);
    assert_int_equal(vfslam_gps_count(slam), 3);
    vfslam_config_default(&cfg);
    for (k = 0; k < sizeof methods / sizeof methods[0]; ++k) {
        int rc;
        cfg.method = methods[k];
        EXPECT_OK(slam, vfslam_set_config(slam, &cfg));
        rc = vfslam_solve(slam, NULL);
        if (rc != VFSLAM_OK) print_error("method %d: %s\n", (int)methods[k], vfslam_last_error(slam));
        assert_code(rc, VFSLAM_OK);
    }
    for (k = 0; k < 256; ++k)
        if (mem[bytes + k] != 0x5A) {
            print_error("byte %zu past the end of the arena was written\n", k);
            fail();
        }
    free(mem);
}

/* Configs with one invalid field each. */
#define N_BAD_CONFIGS 17
static vfslam_config bad_config(int which)
{
    vfslam_config c;
    vfslam_config_default(&c);
    switch (which) {
    case 0: c.method = (vfslam_method)7; break;
    case 1: c.weighting = (vfslam_weighting)-1; break;
    case 2: c.linear_solver = (vfslam_linear_solver)5; break;
    case 3: c.eps_thres = NAN; break;
    case 4: c.eps_thres = 0.6; break;
    case 5: c.gn_max_iterations = -1; break;
    case 6: c.gn_relative_tolerance = 2.0; break;
    case 7: c.method = (vfslam_method)-1; break;
    case 8: c.outliers = (vfslam_outlier_mode)2; break;
    case 9: c.policy = (vfslam_policy)4; break;
    case 10: c.outlier_sigma2_low = NAN; break;
    case 11: c.outlier_sigma2_high = NAN; break;
    case 12: c.outlier_iqr_k = NAN; break;
    case 13: c.outlier_chi2_reject = NAN; break;
    case 14: c.gps_eps_m = NAN; break;
    case 15: c.gps_ratio_max = NAN; break;
    default: c.policy_budget_ms = NAN; break;
    }
    return c;
}

static void test_init_rejects_invalid_config_fields(void **state)
{
    vfslam_limits l = limits_of(4, 4, 4);
    size_t bytes = vfslam_required_bytes(&l);
    pattern_buf b = pattern_alloc(bytes);
    int which;
    (void)state;
    for (which = 0; which < N_BAD_CONFIGS; ++which) {
        vfslam_config c = bad_config(which);
        vfslam_t *out = SENTINEL;
        assert_code(vfslam_init(b.mem, bytes, &l, &c, &out), VFSLAM_ERR_INVALID_ARGUMENT);
        assert_ptr_equal(out, SENTINEL);
    }
    assert_pattern_intact(&b);
    free(b.mem);
}

static void test_init_null_config_means_defaults(void **state)
{
    vfslam_t *slam = make(4, 4, 0);
    vfslam_config got, want;
    (void)state;
    vfslam_config_default(&want);
    assert_code(vfslam_get_config(slam, &got), VFSLAM_OK);
    assert_true(vt_same_config(&got, &want));
    assert_int_equal(want.method, VFSLAM_METHOD_FULL);
    assert_int_equal(want.weighting, VFSLAM_WEIGHTS_COVARIANCE);
    assert_int_equal(want.linear_solver, VFSLAM_LINEAR_CHOLESKY);
    assert_true(want.eps_thres == 1e-9);
    assert_int_equal(want.gn_max_iterations, 20);
    assert_true(want.gn_relative_tolerance == 1e-6);
    assert_int_equal(vfslam_node_count(slam), 0);
    assert_int_equal(vfslam_edge_count(slam), 0);
    assert_int_equal(vfslam_gps_count(slam), 0);
    assert_string_equal(vfslam_last_error(slam), "");
    vt_release(slam);
}

static void test_set_config_rejects_invalid_fields_and_keeps_old(void **state)
{
    vfslam_t *slam = make_base();
    vfslam_config mine, got;
    int which;
    (void)state;
    /* a non-default config in force, so "kept" cannot be confused with "reset to defaults" */
    vfslam_config_default(&mine);
    mine.method = VFSLAM_METHOD_SEED;
    mine.weighting = VFSLAM_WEIGHTS_SCALAR;
    mine.linear_solver = VFSLAM_LINEAR_QR;
    mine.eps_thres = 1e-6;
    mine.gn_max_iterations = 7;
    mine.gn_relative_tolerance = 1e-3;
    EXPECT_OK(slam, vfslam_set_config(slam, &mine));
    assert_code(vfslam_get_config(slam, &got), VFSLAM_OK);
    assert_true(vt_same_config(&got, &mine));
    for (which = 0; which < N_BAD_CONFIGS; ++which) {
        vfslam_config c = bad_config(which);
        EXPECT_REJECT(slam, vfslam_set_config(slam, &c), VFSLAM_ERR_INVALID_ARGUMENT);
        assert_code(vfslam_get_config(slam, &got), VFSLAM_OK);
        assert_true(vt_same_config(&got, &mine));
    }
    vt_release(slam);
}

/* vfslam_set_config(slam, NULL) is a failure on a valid handle: it must leave a message. */
static void test_set_config_null_config_rejected_with_message(void **state)
{
    vfslam_t *slam = make_base();
    (void)state;
    EXPECT_REJECT(slam, vfslam_set_config(slam, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    vt_release(slam);
}

/* A handle made with eps_thres = 0 (room for 3 nodes, 3 edges), holding keyframes 0 and 1. */
static vfslam_t *make_eps_zero_with_two_keyframes(void)
{
    vfslam_limits l = limits_of(3, 3, 0);
    vfslam_config cfg;
    vfslam_t *slam;
    vfslam_config_default(&cfg);
    cfg.eps_thres = 0.0;
    slam = vt_track(vt_make(&l, &cfg));
    add_keyframes(slam, 0, 2, 1.0);
    return slam;
}

/*
 * eps_thres = 0 is a valid config (the range is [0, 0.5)).  A zero-motion edge (robot standing
 * still) is valid data under it too: finite, positive definite, not a self-loop, so vfslam_add_edge
 * must accept it (NUMERICAL is not one of its documented errors).
 */
static void test_add_edge_zero_motion_accepted_with_eps_zero(void **state)
{
    vfslam_t *slam = make_eps_zero_with_two_keyframes();
    vfslam_edge e = vt_edge(0, 1, 0.0, 0.0, 0.0);
    (void)state;
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    assert_pose_near(slam, 1, pose_of(0.0, 0.0, 0.0), 0.0);
    vt_release(slam);
}

/*
 * Lowering eps_thres re-derives every stored edge's equations.  eps_thres = 0 is a valid config,
 * so vfslam_set_config must accept it and leave a graph that still solves: a first edge (dx, dy, 0)
 * accepted under the default eps, then eps_thres = 0, then a seed solve of a graph that solved
 * before.  (A refusal would let the solve check below never run.)
 */
static void check_eps_zero_after(double dx, double dy)
{
    vfslam_t *slam = make(3, 3, 0);
    vfslam_edge e;
    vfslam_config cfg;
    int rc;
    add_keyframes(slam, 0, 3, 1.0);
    e = vt_edge(0, 1, dx, dy, 0.0);
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    e = vt_edge(1, 2, 1.0, 0.0, 0.1);
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    vfslam_config_default(&cfg);
    cfg.method = VFSLAM_METHOD_SEED;
    EXPECT_OK(slam, vfslam_set_config(slam, &cfg));
    EXPECT_OK(slam, vfslam_solve(slam, NULL)); /* solves with the default eps */
    cfg.eps_thres = 0.0;
    rc = vfslam_set_config(slam, &cfg);
    if (rc != VFSLAM_OK)
        print_error("first edge (%g, %g, 0), then eps_thres = 0 refused: %s\n", dx, dy,
                    vfslam_last_error(slam));
    assert_code(rc, VFSLAM_OK);
    assert_string_equal(vfslam_last_error(slam), "");
    {
        vfslam_config got;
        assert_code(vfslam_get_config(slam, &got), VFSLAM_OK);
        assert_true(got.eps_thres == 0.0);
    }
    rc = vfslam_solve(slam, NULL);
    if (rc != VFSLAM_OK)
        print_error("first edge (%g, %g, 0), then eps_thres = 0 accepted, then: %s\n", dx, dy,
                    vfslam_last_error(slam));
    assert_code(rc, VFSLAM_OK);
    assert_pose_near(slam, 2, compose(pose_of(dx, dy, 0.0), pose_of(1.0, 0.0, 0.1)), 1e-9);
    vt_release(slam);
}

static void test_set_config_eps_zero_keeps_zero_motion_edges_solvable(void **state)
{
    (void)state;
    check_eps_zero_after(0.0, 0.0);
}

/* A translation so small (subnormal) that 1 / |1 - j_x| overflows once it is not degenerate. */
static void test_set_config_eps_zero_keeps_tiny_translation_edges_solvable(void **state)
{
    (void)state;
    check_eps_zero_after(0.0, 1e-310);
}

/* The same edge given while eps_thres = 0: accepted, or refused with a documented ingestion error
 * (NUMERICAL is not one) that changes nothing. */
static void test_add_edge_tiny_translation_with_eps_zero_gives_a_documented_result(void **state)
{
    vfslam_t *slam = make_eps_zero_with_two_keyframes();
    vfslam_edge e = vt_edge(0, 1, 0.0, 1e-310, 0.0);
    snapshot before;
    int rc;
    (void)state;
    snap_take(slam, &before);
    rc = vfslam_add_edge(slam, &e);
    if (rc == VFSLAM_OK) {
        assert_string_equal(vfslam_last_error(slam), "");
        assert_pose_near(slam, 1, pose_of(0.0, 1e-310, 0.0), 0.0);
    } else {
        if (rc != VFSLAM_ERR_INVALID_ARGUMENT && rc != VFSLAM_ERR_NOT_FINITE &&
            rc != VFSLAM_ERR_NOT_POSITIVE_DEFINITE) {
            print_error("vfslam_add_edge returned %d (%s): %s\n", rc, vfslam_strerror(rc),
                        vfslam_last_error(slam));
            fail();
        }
        snap_check(slam, &before, __FILE__, __LINE__);
    }
    vt_release(slam);
}

/* --- keyframes ---------------------------------------------------------------------------------- */

static void test_keyframe_duplicate_id_rejected(void **state)
{
    vfslam_t *slam = make_base();
    double ts;
    (void)state;
    EXPECT_REJECT(slam, vfslam_add_keyframe(slam, 10, 99.0), VFSLAM_ERR_DUPLICATE_NODE);
    EXPECT_REJECT(slam, vfslam_add_keyframe(slam, 12, 3.0), VFSLAM_ERR_DUPLICATE_NODE);
    assert_code(vfslam_node_timestamp(slam, 10, &ts), VFSLAM_OK);
    assert_true(ts == 1.0);
    vt_release(slam);
}

static void test_keyframe_non_finite_timestamp_rejected(void **state)
{
    vfslam_t *slam = make_base();
    uint32_t index;
    (void)state;
    EXPECT_REJECT(slam, vfslam_add_keyframe(slam, 20, NAN), VFSLAM_ERR_NOT_FINITE);
    EXPECT_REJECT(slam, vfslam_add_keyframe(slam, 20, INFINITY), VFSLAM_ERR_NOT_FINITE);
    EXPECT_REJECT(slam, vfslam_add_keyframe(slam, 20, -INFINITY), VFSLAM_ERR_NOT_FINITE);
    /* the rejected id was not reserved */
    assert_code(vfslam_node_index(slam, 20, &index), VFSLAM_ERR_UNKNOWN_NODE);
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 20, 4.0));
    assert_code(vfslam_node_index(slam, 20, &index), VFSLAM_OK);
    assert_int_equal(index, 3);
    vt_release(slam);
}

static void test_keyframe_capacity_rejected(void **state)
{
    vfslam_t *slam = make(3, 4, 0);
    uint32_t index;
    (void)state;
    add_keyframes(slam, 1, 3, 0.0);
    EXPECT_REJECT(slam, vfslam_add_keyframe(slam, 4, 0.0), VFSLAM_ERR_CAPACITY);
    EXPECT_REJECT(slam, vfslam_add_keyframe(slam, -4, 0.0), VFSLAM_ERR_CAPACITY);
    assert_code(vfslam_node_index(slam, 4, &index), VFSLAM_ERR_UNKNOWN_NODE);
    assert_int_equal(vfslam_node_count(slam), 3);
    vt_release(slam);
}

static void test_keyframe_extreme_ids_round_trip(void **state)
{
    const int64_t ids[] = {INT64_MIN, INT64_MAX, 0, -1, INT64_MIN + 1, INT64_MAX - 1, 1};
    const double ts[] = {-1e300, DBL_MAX, 0.0, -0.0, DBL_MIN, -5.5, 1e-320};
    const uint32_t n = (uint32_t)(sizeof ids / sizeof ids[0]);
    vfslam_t *slam = make(n, 1, 0);
    uint32_t k;
    (void)state;
    for (k = 0; k < n; ++k) EXPECT_OK(slam, vfslam_add_keyframe(slam, ids[k], ts[k]));
    assert_int_equal(vfslam_node_count(slam), n);
    for (k = 0; k < n; ++k) {
        int64_t id = 12345;
        uint32_t index = 999;
        double t = 7.0;
        assert_code(vfslam_node_id(slam, k, &id), VFSLAM_OK);
        assert_true(id == ids[k]);
        assert_code(vfslam_node_index(slam, ids[k], &index), VFSLAM_OK);
        assert_int_equal(index, k);
        assert_code(vfslam_node_timestamp(slam, ids[k], &t), VFSLAM_OK);
        assert_true(vt_same_bits(t, ts[k]));
    }
    vt_release(slam);
}

static void test_readback_unknown_id_reports_unknown_node(void **state)
{
    vfslam_t *slam = make_base();
    const int64_t unknown[] = {13, 9, 0, -10, INT64_MIN, INT64_MAX};
    size_t k;
    (void)state;
    for (k = 0; k < sizeof unknown / sizeof unknown[0]; ++k) {
        uint32_t index = 777;
        double ts = 7.0;
        vfslam_pose pose = pose_of(1.0, 2.0, 3.0);
        vfslam_pose_source source = VFSLAM_POSE_SOLVED;
        assert_code(vfslam_node_index(slam, unknown[k], &index), VFSLAM_ERR_UNKNOWN_NODE);
        assert_int_equal(index, 777);
        assert_code(vfslam_node_timestamp(slam, unknown[k], &ts), VFSLAM_ERR_UNKNOWN_NODE);
        assert_true(ts == 7.0);
        assert_code(vfslam_get_pose(slam, unknown[k], &pose, &source), VFSLAM_ERR_UNKNOWN_NODE);
        assert_true(pose.x == 1.0 && pose.y == 2.0 && pose.theta == 3.0);
    }
    {
        int64_t id = 5;
        assert_code(vfslam_node_id(slam, 3, &id), VFSLAM_ERR_INVALID_ARGUMENT);
        assert_code(vfslam_node_id(slam, UINT32_MAX, &id), VFSLAM_ERR_INVALID_ARGUMENT);
        assert_true(id == 5);
    }
    vt_release(slam);
}

/* 100 000 ids first + k * stride: all found at their index, the ids between them are unknown
 * (every probe chain ends), and the 100 001st keyframe is over capacity. */
static void check_strided_ids(int64_t first, int64_t stride)
{
    const uint32_t n = 100000;
    vfslam_t *slam = make(n, 1, 0);
    uint32_t k;
    for (k = 0; k < n; ++k) {
        int rc = vfslam_add_keyframe(slam, first + (int64_t)k * stride, 0.5 * k);
        if (rc != VFSLAM_OK) {
            print_error("stride %lld: keyframe %u: %s\n", (long long)stride, k,
                        vfslam_last_error(slam));
            fail();
        }
    }
    assert_int_equal(vfslam_node_count(slam), n);
    for (k = 0; k < n; ++k) {
        int64_t id = first + (int64_t)k * stride, got = 0;
        uint32_t index = UINT32_MAX;
        double ts = -1.0;
        if (vfslam_node_index(slam, id, &index) != VFSLAM_OK || index != k ||
            vfslam_node_id(slam, k, &got) != VFSLAM_OK || got != id ||
            vfslam_node_timestamp(slam, id, &ts) != VFSLAM_OK || ts != 0.5 * k) {
            print_error("stride %lld: id %lld (index %u) not found back\n", (long long)stride,
                        (long long)id, k);
            fail();
        }
        /* stride >= 2 in magnitude: id + 1 is never one of the ids */
        if (vfslam_node_index(slam, id + 1, &index) != VFSLAM_ERR_UNKNOWN_NODE) {
            print_error("stride %lld: id %lld was never added but is found\n", (long long)stride,
                        (long long)(id + 1));
            fail();
        }
    }
    EXPECT_REJECT(slam, vfslam_add_keyframe(slam, first + 1, 0.0), VFSLAM_ERR_CAPACITY);
    vt_release(slam);
}

static void test_keyframe_100k_strided_ids_all_found(void **state)
{
    (void)state;
    check_strided_ids(0, 2);
    check_strided_ids(5, -3);
    check_strided_ids(-7, (int64_t)1 << 32);
    check_strided_ids(0, (int64_t)1 << 17); /* identical low bits */
    check_strided_ids(INT64_MIN, INT64_MAX / 100000); /* spans the whole int64 range */
}

/* --- edges -------------------------------------------------------------------------------------- */

static void test_edge_null_rejected(void **state)
{
    vfslam_t *slam = make_base();
    (void)state;
    EXPECT_REJECT(slam, vfslam_add_edge(slam, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    vt_release(slam);
}

static void test_edge_sensor_out_of_range_rejected(void **state)
{
    vfslam_t *slam = make(3, 8, 0);
    vfslam_edge e = vt_edge(0, 1, 1.0, 0.0, 0.0), got;
    int s;
    (void)state;
    add_keyframes(slam, 0, 3, 0.0);
    e.to_id = 2;
    e.sensor = (vfslam_sensor)-1;
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_INVALID_ARGUMENT);
    e.sensor = (vfslam_sensor)6;
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_INVALID_ARGUMENT);
    e.sensor = (vfslam_sensor)1000;
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_INVALID_ARGUMENT);
    /* every named sensor is accepted and read back */
    e.to_id = 1;
    for (s = 0; s < VFSLAM_SENSOR_COUNT; ++s) {
        e.sensor = (vfslam_sensor)s;
        EXPECT_OK(slam, vfslam_add_edge(slam, &e));
        assert_code(vfslam_get_edge(slam, (uint32_t)s, &got), VFSLAM_OK);
        assert_int_equal(got.sensor, s);
    }
    vt_release(slam);
}

static void test_edge_non_finite_rejected(void **state)
{
    const double bad[] = {NAN, INFINITY, -INFINITY};
    vfslam_t *slam = make_base();
    int field;
    size_t v;
    (void)state;
    for (field = 0; field < 9; ++field)
        for (v = 0; v < sizeof bad / sizeof bad[0]; ++v) {
            vfslam_edge e = vt_edge(11, 12, 1.0, 2.0, 0.5);
            if (field == 0) e.dx = bad[v];
            else if (field == 1) e.dy = bad[v];
            else if (field == 2) e.dtheta = bad[v];
            else e.information[field - 3] = bad[v];
            EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_NOT_FINITE);
        }
    vt_release(slam);
}

static void test_edge_self_loop_rejected(void **state)
{
    vfslam_t *slam = make_base();
    vfslam_edge e = vt_edge(11, 11, 1.0, 0.0, 0.0);
    (void)state;
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_SELF_LOOP);
    e = vt_edge(12, 12, 0.0, 0.0, 0.0);
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_SELF_LOOP);
    vt_release(slam);
}

static void test_edge_unknown_endpoint_rejected(void **state)
{
    vfslam_t *slam = make_base();
    vfslam_edge e = vt_edge(99, 12, 1.0, 0.0, 0.0);
    (void)state;
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_UNKNOWN_NODE);
    e = vt_edge(11, 99, 1.0, 0.0, 0.0);
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_UNKNOWN_NODE);
    e = vt_edge(98, 99, 1.0, 0.0, 0.0);
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_UNKNOWN_NODE);
    e = vt_edge(INT64_MIN, 10, 1.0, 0.0, 0.0);
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_UNKNOWN_NODE);
    vt_release(slam);
}

static void test_edge_information_not_positive_definite_rejected(void **state)
{
    /* I11 I12 I13 I22 I23 I33 */
    static const double infos[][6] = {
        {-1, 0, 0, 1, 0, 1},  /* negative diagonal, each position */
        {1, 0, 0, -1, 0, 1},
        {1, 0, 0, 1, 0, -1},
        {0, 0, 0, 0, 0, 0},   /* zero matrix */
        {0, 0, 0, 1, 0, 1},   /* one zero diagonal */
        {1, 0, 0, 1, 0, 0},
        {1, 1, 0, 1, 0, 1},   /* singular, rank 2: rows 1 and 2 equal */
        {1, 0, 1, 1, 0, 1},   /* singular in (x, theta) */
        {1, 0, 0, 1, 1, 1},   /* singular in (y, theta) */
        {1, 1, 1, 1, 1, 1},   /* rank 1 */
        {1, 2, 0, 1, 0, 1},   /* positive diagonal, indefinite off-diagonal */
        {1, 0, 2, 1, 0, 1},
        {1, 0, 0, 1, -2, 1},
        {1, -1.5, 0, 1, 0, 1},
        {-1, 0, 0, -1, 0, -1}, /* negative definite */
    };
    vfslam_t *slam = make_base();
    size_t k;
    (void)state;
    for (k = 0; k < sizeof infos / sizeof infos[0]; ++k) {
        vfslam_edge e = vt_edge(11, 12, 1.0, 0.0, 0.0);
        memcpy(e.information, infos[k], sizeof e.information);
        EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_NOT_POSITIVE_DEFINITE);
    }
    vt_release(slam);
}

static int all_finite_poses(const vfslam_t *slam)
{
    uint32_t k;
    for (k = 0; k < vfslam_node_count(slam); ++k) {
        int64_t id;
        vfslam_pose p;
        if (vfslam_node_id(slam, k, &id) != VFSLAM_OK) return 0;
        if (vfslam_get_pose(slam, id, &p, NULL) != VFSLAM_OK) continue;
        if (!isfinite(p.x) || !isfinite(p.y) || !isfinite(p.theta)) return 0;
    }
    return 1;
}

/*
 * An information matrix scaled to 1e-300 or 1e300 is still symmetric positive definite, and the
 * library accepts it (the pivot floor is relative).  Whatever a solve then makes of it, no NaN or
 * infinity reaches a pose: either OK with finite SOLVED poses and chi2, or a documented numerical
 * failure that leaves the propagated poses as they were.
 */
static void test_edge_tiny_and_huge_information_never_give_nan(void **state)
{
    static const double scales[] = {1e-300, 1e-150, 1e150, 1e300};
    static const vfslam_method methods[] = {VFSLAM_METHOD_SEED, VFSLAM_METHOD_DECOUPLED,
                                            VFSLAM_METHOD_FULL};
    size_t s, m;
    (void)state;
    for (s = 0; s < sizeof scales / sizeof scales[0]; ++s)
        for (m = 0; m < sizeof methods / sizeof methods[0]; ++m) {
            vfslam_t *slam = make(3, 3, 0);
            vfslam_edge e1 = vt_edge(0, 1, 1.0, 0.0, 0.1), e2 = vt_edge(1, 2, 1.0, 0.2, 0.1);
            vfslam_edge e3 = vt_edge(0, 2, 1.97, 0.3, 0.2), got;
            vfslam_config cfg;
            snapshot before;
            double chi2 = NAN;
            int rc;
            vt_diag_info(e1.information, scales[s], scales[s], scales[s]);
            vt_diag_info(e2.information, scales[s], 2.0 * scales[s], scales[s]);
            vt_diag_info(e3.information, scales[s], scales[s], 3.0 * scales[s]);
            e3.information[1] = 0.5 * scales[s];
            vfslam_config_default(&cfg);
            cfg.method = methods[m];
            EXPECT_OK(slam, vfslam_set_config(slam, &cfg));
            add_keyframes(slam, 0, 3, 1.0);
            EXPECT_OK(slam, vfslam_add_edge(slam, &e1));
            EXPECT_OK(slam, vfslam_add_edge(slam, &e2));
            EXPECT_OK(slam, vfslam_add_edge(slam, &e3));
            assert_code(vfslam_get_edge(slam, 2, &got), VFSLAM_OK);
            assert_true(vt_same_edge(&got, &e3));
            assert_pose_near(slam, 2, compose(pose_of(1.0, 0.0, 0.1), pose_of(1.0, 0.2, 0.1)),
                             1e-12);
            assert_true(all_finite_poses(slam));
            snap_take(slam, &before);
            rc = vfslam_solve(slam, NULL);
            if (rc == VFSLAM_OK) {
                assert_string_equal(vfslam_last_error(slam), "");
                assert_true(all_finite_poses(slam));
                assert_code(vfslam_chi2(slam, &chi2), VFSLAM_OK);
                assert_true(isfinite(chi2));
                {
                    uint32_t k;
                    for (k = 0; k < 3; ++k) {
                        vfslam_edge_status es;
                        assert_code(vfslam_get_edge_status(slam, k, &es), VFSLAM_OK);
                        assert_true(es.verdict != VFSLAM_VERDICT_UNCHECKED);
                        if (isnan(es.chi2)) {
                            print_error("scale %g method %d: edge %u chi2 is NaN\n", scales[s],
                                        (int)methods[m], k);
                            fail();
                        }
                    }
                }
            } else {
                if (rc != VFSLAM_ERR_RANK_DEFICIENT && rc != VFSLAM_ERR_NUMERICAL) {
                    print_error("scale %g method %d: %s\n", scales[s], (int)methods[m],
                                vfslam_last_error(slam));
                    fail();
                }
                assert_string_not_equal(vfslam_last_error(slam), "");
                snap_check(slam, &before, __FILE__, __LINE__);
            }
            vt_release(slam);
        }
}

static void test_edge_capacity_rejected(void **state)
{
    vfslam_t *slam = make(3, 2, 0);
    vfslam_edge e = vt_edge(0, 1, 1.0, 0.0, 0.0);
    (void)state;
    add_keyframes(slam, 0, 3, 0.0);
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_CAPACITY);
    e = vt_edge(1, 2, 1.0, 0.0, 0.0); /* would give node 2 a pose if it leaked */
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_CAPACITY);
    vt_release(slam);
}

static void test_get_edge_returns_exactly_what_was_added(void **state)
{
    vfslam_t *slam = make(4, 4, 0);
    vfslam_edge in[3], out;
    uint32_t k;
    (void)state;
    EXPECT_OK(slam, vfslam_add_keyframe(slam, -5, 0.0));
    EXPECT_OK(slam, vfslam_add_keyframe(slam, INT64_MAX, 0.0));
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 42, 0.0));
    in[0] = vt_edge(-5, INT64_MAX, 0.1 + 0.2, -1e-17, 4.0); /* dtheta beyond pi: kept as given */
    in[0].information[0] = 3.0;
    in[0].information[1] = 0.7;
    in[0].information[2] = -0.2;
    in[0].information[3] = 2.5;
    in[0].information[4] = 0.1;
    in[0].information[5] = 9.75;
    in[0].sensor = VFSLAM_SENSOR_LIDAR;
    in[1] = vt_edge(42, INT64_MAX, -0.0, 123456.789, -3.0 * PI);
    in[1].sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
    in[2] = vt_edge(INT64_MAX, -5, 1e-300, -1e9, PI); /* -1e9: the largest magnitude accepted */
    in[2].sensor = VFSLAM_SENSOR_CAMERA;
    for (k = 0; k < 3; ++k) EXPECT_OK(slam, vfslam_add_edge(slam, &in[k]));
    assert_int_equal(vfslam_edge_count(slam), 3);
    for (k = 0; k < 3; ++k) {
        memset(&out, 0xCC, sizeof out);
        assert_code(vfslam_get_edge(slam, k, &out), VFSLAM_OK);
        if (!vt_same_edge(&out, &in[k])) {
            print_error("edge %u not read back as given\n", k);
            fail();
        }
    }
    assert_code(vfslam_get_edge(slam, 3, &out), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_edge(slam, UINT32_MAX, &out), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_edge(slam, 0, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    /* before any solve an edge is unchecked, its chi2 NaN */
    for (k = 0; k < 3; ++k) {
        vfslam_edge_status st;
        assert_code(vfslam_get_edge_status(slam, k, &st), VFSLAM_OK);
        assert_int_equal(st.verdict, VFSLAM_VERDICT_UNCHECKED);
        assert_true(isnan(st.chi2));
    }
    {
        vfslam_edge_status st;
        assert_code(vfslam_get_edge_status(slam, 3, &st), VFSLAM_ERR_INVALID_ARGUMENT);
    }
    vt_release(slam);
}

static void test_edge_100k_duplicates_accepted_to_capacity(void **state)
{
    const uint32_t m = 100000;
    vfslam_t *slam = make(2, m, 0);
    vfslam_edge e = vt_edge(7, 8, 1.5, -0.5, 0.75), got;
    uint32_t k;
    (void)state;
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 7, 0.0));
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 8, 1.0));
    for (k = 0; k < m; ++k) {
        int rc;
        e.sensor = (vfslam_sensor)(k % VFSLAM_SENSOR_COUNT);
        rc = vfslam_add_edge(slam, &e);
        if (rc != VFSLAM_OK) {
            print_error("duplicate edge %u: %s\n", k, vfslam_last_error(slam));
            fail();
        }
    }
    assert_int_equal(vfslam_edge_count(slam), m);
    assert_string_equal(vfslam_last_error(slam), "");
    e.sensor = VFSLAM_SENSOR_ODOMETRY;
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_CAPACITY);
    assert_code(vfslam_get_edge(slam, m - 1, &got), VFSLAM_OK);
    e.sensor = (vfslam_sensor)((m - 1) % VFSLAM_SENSOR_COUNT);
    assert_true(vt_same_edge(&got, &e));
    assert_pose_near(slam, 8, pose_of(1.5, -0.5, 0.75), 1e-12);
    vt_release(slam);
}

/* A rejected loop closure is not a loop closure: it does not make a streaming solve due. */
static void test_rejected_closures_do_not_make_a_solve_due(void **state)
{
    vfslam_t *slam = make_base(); /* policy LOOP_CLOSURE; 10->11 is an odometry step */
    vfslam_edge e = vt_edge(12, 10, 1.0, 0.0, 0.0);
    int solved = 7;
    (void)state;
    e.sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
    assert_int_equal(vfslam_solve_due(slam), 0);
    e.dx = NAN;
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_NOT_FINITE);
    e.dx = 1.0;
    e.information[0] = -1.0;
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_NOT_POSITIVE_DEFINITE);
    vt_diag_info(e.information, 100.0, 100.0, 400.0);
    e.to_id = 99;
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_UNKNOWN_NODE);
    e.to_id = 12;
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_SELF_LOOP);
    assert_int_equal(vfslam_solve_due(slam), 0);
    assert_code(vfslam_update(slam, &solved, NULL), VFSLAM_OK); /* nothing due: no solve */
    assert_int_equal(solved, 0);
    e.to_id = 10;
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    assert_int_equal(vfslam_solve_due(slam), 1);
    vt_release(slam);
}

/* vfslam_update with nothing due succeeds: like every success it leaves an empty message. */
static void test_update_with_nothing_due_clears_the_message(void **state)
{
    vfslam_t *slam = make_base();
    vfslam_edge e = vt_edge(11, 11, 1.0, 0.0, 0.0);
    int solved = 7;
    (void)state;
    EXPECT_REJECT(slam, vfslam_add_edge(slam, &e), VFSLAM_ERR_SELF_LOOP);
    assert_int_equal(vfslam_solve_due(slam), 0);
    EXPECT_OK(slam, vfslam_update(slam, &solved, NULL));
    assert_int_equal(solved, 0);
    vt_release(slam);
}

/* --- pose propagation --------------------------------------------------------------------------- */

static void test_propagation_follows_forward_and_reverse_edges(void **state)
{
    vfslam_t *slam = make(4, 4, 0);
    vfslam_edge e01 = vt_edge(0, 1, 2.0, 1.0, 0.7), e21 = vt_edge(2, 1, -1.0, 3.0, -2.5);
    vfslam_pose p0 = pose_of(0.0, 0.0, 0.0), p1, p2, got;
    vfslam_pose_source src;
    (void)state;
    add_keyframes(slam, 0, 3, 1.0);
    /* the first keyframe is the gauge: at the origin from the start */
    assert_code(vfslam_get_pose(slam, 0, &got, &src), VFSLAM_OK);
    assert_int_equal(src, VFSLAM_POSE_PROPAGATED);
    assert_true(got.x == 0.0 && got.y == 0.0 && got.theta == 0.0);
    EXPECT_OK(slam, vfslam_add_edge(slam, &e01));
    EXPECT_OK(slam, vfslam_add_edge(slam, &e21));
    p1 = compose(p0, pose_of(e01.dx, e01.dy, e01.dtheta));
    p2 = compose(p1, inverse(pose_of(e21.dx, e21.dy, e21.dtheta)));
    /* a self-check of the expectation: 2 -> 1 composed from p2 gives p1 */
    {
        vfslam_pose back = compose(p2, pose_of(e21.dx, e21.dy, e21.dtheta));
        assert_near(back.x, p1.x, 1e-12);
        assert_near(back.y, p1.y, 1e-12);
    }
    assert_code(vfslam_get_pose(slam, 0, &got, &src), VFSLAM_OK);
    assert_int_equal(src, VFSLAM_POSE_PROPAGATED);
    assert_true(got.x == 0.0 && got.y == 0.0 && got.theta == 0.0);
    assert_code(vfslam_get_pose(slam, 1, &got, &src), VFSLAM_OK);
    assert_int_equal(src, VFSLAM_POSE_PROPAGATED);
    assert_pose_near(slam, 1, p1, 1e-12);
    assert_code(vfslam_get_pose(slam, 2, &got, &src), VFSLAM_OK);
    assert_int_equal(src, VFSLAM_POSE_PROPAGATED);
    assert_pose_near(slam, 2, p2, 1e-12);
    /* source may be NULL */
    assert_code(vfslam_get_pose(slam, 2, &got, NULL), VFSLAM_OK);
    assert_code(vfslam_get_pose(slam, 2, NULL, &src), VFSLAM_ERR_INVALID_ARGUMENT);
    vt_release(slam);
}

static void test_unconnected_keyframe_has_no_pose(void **state)
{
    vfslam_t *slam = make_base(); /* 12 has no edge */
    vfslam_pose pose = pose_of(5.0, 6.0, 7.0);
    vfslam_pose_source src = VFSLAM_POSE_SOLVED;
    double chi2 = 42.0;
    (void)state;
    assert_code(vfslam_get_pose(slam, 12, &pose, &src), VFSLAM_ERR_NO_SOLUTION);
    assert_int_equal(src, VFSLAM_POSE_NONE);
    assert_true(pose.x == 5.0 && pose.y == 6.0 && pose.theta == 7.0);
    assert_code(vfslam_get_pose(slam, 12, &pose, NULL), VFSLAM_ERR_NO_SOLUTION);
    assert_code(vfslam_get_pose(slam, 11, &pose, &src), VFSLAM_OK);
    assert_int_equal(src, VFSLAM_POSE_PROPAGATED);
    /* the objective covers the keyframes with a pose (the unconnected one has no edge to them) */
    assert_code(vfslam_chi2(slam, &chi2), VFSLAM_OK);
    assert_true(isfinite(chi2) && chi2 != 42.0);
    vt_release(slam);
}

/* --- GPS ---------------------------------------------------------------------------------------- */

static void test_gps_latitude_longitude_out_of_range_rejected(void **state)
{
    vfslam_t *slam = make_base();
    (void)state;
    EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, 91.0, 2.0, 1.0), VFSLAM_ERR_BAD_GPS);
    EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, -91.0, 2.0, 1.0), VFSLAM_ERR_BAD_GPS);
    EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, 90.0000001, 2.0, 1.0), VFSLAM_ERR_BAD_GPS);
    EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, 48.0, 181.0, 1.0), VFSLAM_ERR_BAD_GPS);
    EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, 48.0, -181.0, 1.0), VFSLAM_ERR_BAD_GPS);
    EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, 1e300, -1e300, 1.0), VFSLAM_ERR_BAD_GPS);
    vt_release(slam);
}

static void test_gps_nonpositive_std_rejected(void **state)
{
    const double bad[] = {0.0, -0.0, -1.0, -1e-300};
    vfslam_t *slam = make_base();
    size_t k;
    (void)state;
    for (k = 0; k < sizeof bad / sizeof bad[0]; ++k) {
        EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, 48.0, 2.0, bad[k]), VFSLAM_ERR_BAD_GPS);
        EXPECT_REJECT(slam, vfslam_add_gps_local(slam, 11, 3.0, 4.0, bad[k]), VFSLAM_ERR_BAD_GPS);
    }
    vt_release(slam);
}

static void test_gps_non_finite_rejected(void **state)
{
    const double bad[] = {NAN, INFINITY, -INFINITY};
    vfslam_t *slam = make_base();
    size_t k;
    (void)state;
    for (k = 0; k < sizeof bad / sizeof bad[0]; ++k) {
        EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, bad[k], 2.0, 1.0), VFSLAM_ERR_NOT_FINITE);
        EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, 48.0, bad[k], 1.0), VFSLAM_ERR_NOT_FINITE);
        EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, 48.0, 2.0, bad[k]), VFSLAM_ERR_NOT_FINITE);
        EXPECT_REJECT(slam, vfslam_add_gps_local(slam, 11, bad[k], 2.0, 1.0), VFSLAM_ERR_NOT_FINITE);
        EXPECT_REJECT(slam, vfslam_add_gps_local(slam, 11, 3.0, bad[k], 1.0), VFSLAM_ERR_NOT_FINITE);
        EXPECT_REJECT(slam, vfslam_add_gps_local(slam, 11, 3.0, 2.0, bad[k]), VFSLAM_ERR_NOT_FINITE);
    }
    vt_release(slam);
}

static void test_gps_unknown_node_rejected(void **state)
{
    vfslam_t *slam = make_base();
    (void)state;
    EXPECT_REJECT(slam, vfslam_add_gps(slam, 13, 48.0, 2.0, 1.0), VFSLAM_ERR_UNKNOWN_NODE);
    EXPECT_REJECT(slam, vfslam_add_gps_local(slam, 13, 1.0, 2.0, 1.0), VFSLAM_ERR_UNKNOWN_NODE);
    EXPECT_REJECT(slam, vfslam_add_gps_local(slam, INT64_MIN, 1.0, 2.0, 1.0),
                  VFSLAM_ERR_UNKNOWN_NODE);
    vt_release(slam);
}

static void test_gps_capacity_rejected(void **state)
{
    vfslam_t *slam = make_base(); /* max_gps_fixes = 4 */
    vfslam_t *none = make(2, 2, 0);
    int k;
    (void)state;
    for (k = 0; k < 4; ++k)
        EXPECT_OK(slam, vfslam_add_gps_local(slam, 10 + k % 3, 1.0 * k, 2.0 * k, 1.0));
    EXPECT_REJECT(slam, vfslam_add_gps_local(slam, 11, 1.0, 2.0, 1.0), VFSLAM_ERR_CAPACITY);
    /* a handle sized for no GPS at all */
    EXPECT_OK(none, vfslam_add_keyframe(none, 1, 0.0));
    EXPECT_REJECT(none, vfslam_add_gps_local(none, 1, 1.0, 2.0, 1.0), VFSLAM_ERR_CAPACITY);
    EXPECT_REJECT(none, vfslam_add_gps(none, 1, 48.0, 2.0, 1.0), VFSLAM_ERR_CAPACITY);
    vt_release(none);
    vt_release(slam);
}

static void test_gps_geodetic_capacity_rejected(void **state)
{
    vfslam_t *slam;
    (void)state;
    if (!geo_available()) vt_skip("built without GeographicLib: no geodetic GPS fixes");
    slam = make_base();
    EXPECT_OK(slam, vfslam_add_gps(slam, 10, 48.0, 2.0, 1.0));
    EXPECT_OK(slam, vfslam_add_gps(slam, 11, 48.001, 2.0, 1.0));
    EXPECT_OK(slam, vfslam_add_gps(slam, 12, 48.0, 2.001, 1.0));
    EXPECT_OK(slam, vfslam_add_gps(slam, 12, 48.001, 2.001, 1.0));
    EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, 48.0, 2.0, 1.0), VFSLAM_ERR_CAPACITY);
    vt_release(slam);
}

static void test_gps_local_then_geodetic_rejected(void **state)
{
    vfslam_t *slam = make_base();
    (void)state;
    EXPECT_OK(slam, vfslam_add_gps_local(slam, 11, 5.0, -3.0, 2.0));
    EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, 48.0, 2.0, 1.0), VFSLAM_ERR_INVALID_ARGUMENT);
    EXPECT_REJECT(slam, vfslam_add_gps(slam, 10, 0.0, 0.0, 1.0), VFSLAM_ERR_INVALID_ARGUMENT);
    /* the handle is still a local one */
    EXPECT_OK(slam, vfslam_add_gps_local(slam, 10, 1.0, 1.0, 2.0));
    vt_release(slam);
}

static void test_gps_geodetic_then_local_rejected(void **state)
{
    vfslam_t *slam;
    (void)state;
    if (!geo_available()) vt_skip("built without GeographicLib: no geodetic GPS fixes");
    slam = make_base();
    EXPECT_OK(slam, vfslam_add_gps(slam, 11, 48.0, 2.0, 1.0));
    EXPECT_REJECT(slam, vfslam_add_gps_local(slam, 11, 5.0, -3.0, 2.0), VFSLAM_ERR_INVALID_ARGUMENT);
    EXPECT_OK(slam, vfslam_add_gps(slam, 10, 48.0001, 2.0, 1.0));
    vt_release(slam);
}

/* Rejected fixes (and a NOT_AVAILABLE geodetic one) do not lock a fresh handle into either mode. */
static void test_gps_rejected_fix_does_not_choose_the_mode(void **state)
{
    vfslam_t *slam = make_base();
    int rc;
    (void)state;
    EXPECT_REJECT(slam, vfslam_add_gps_local(slam, 11, 5.0, -3.0, 0.0), VFSLAM_ERR_BAD_GPS);
    EXPECT_REJECT(slam, vfslam_add_gps_local(slam, 99, 5.0, -3.0, 1.0), VFSLAM_ERR_UNKNOWN_NODE);
    rc = vfslam_add_gps(slam, 11, 48.0, 2.0, 1.0);
    if (rc == VFSLAM_OK) {
        assert_string_equal(vfslam_last_error(slam), "");
        assert_int_equal(vfslam_gps_count(slam), 1);
    } else {
        /* no GeographicLib: that refusal leaves the handle free for local fixes */
        assert_code(rc, VFSLAM_ERR_NOT_AVAILABLE);
        assert_string_not_equal(vfslam_last_error(slam), "");
        assert_int_equal(vfslam_gps_count(slam), 0);
        EXPECT_OK(slam, vfslam_add_gps_local(slam, 11, 5.0, -3.0, 1.0));
    }
    vt_release(slam);

    slam = make_base();
    EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, 95.0, 2.0, 1.0), VFSLAM_ERR_BAD_GPS);
    EXPECT_REJECT(slam, vfslam_add_gps(slam, 11, 48.0, 2.0, -1.0), VFSLAM_ERR_BAD_GPS);
    EXPECT_OK(slam, vfslam_add_gps_local(slam, 11, 5.0, -3.0, 1.0));
    vt_release(slam);
}

static void test_gps_local_read_back(void **state)
{
    vfslam_t *slam = make_base();
    vfslam_gps_fix fix;
    (void)state;
    EXPECT_OK(slam, vfslam_add_gps_local(slam, 11, -1234.5, 1e7, 0.25));
    EXPECT_OK(slam, vfslam_add_gps_local(slam, 12, 0.0, -0.0, 1e-9)); /* node without a pose */
    assert_int_equal(vfslam_gps_count(slam), 2);
    assert_code(vfslam_get_gps(slam, 0, &fix), VFSLAM_OK);
    assert_true(fix.node_id == 11 && fix.is_local == 1);
    assert_true(vt_same_bits(fix.east_m, -1234.5) && vt_same_bits(fix.north_m, 1e7));
    assert_true(vt_same_bits(fix.std_m, 0.25));
    assert_code(vfslam_get_gps(slam, 1, &fix), VFSLAM_OK);
    assert_true(fix.node_id == 12 && fix.is_local == 1);
    assert_true(vt_same_bits(fix.east_m, 0.0) && vt_same_bits(fix.north_m, -0.0));
    assert_true(vt_same_bits(fix.std_m, 1e-9));
    assert_code(vfslam_get_gps(slam, 2, &fix), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_gps(slam, 0, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    vt_release(slam);
}

static void test_gps_geodetic_read_back(void **state)
{
    vfslam_t *slam;
    vfslam_gps_fix fix;
    (void)state;
    if (!geo_available()) vt_skip("built without GeographicLib: no geodetic GPS fixes");
    slam = make_base();
    EXPECT_OK(slam, vfslam_add_gps(slam, 10, 48.8566, 2.3522, 1.5));
    EXPECT_OK(slam, vfslam_add_gps(slam, 11, 48.8576, 2.3522, 2.5)); /* 0.001 deg north */
    EXPECT_OK(slam, vfslam_add_gps(slam, 12, 48.8566, 2.3537, 3.5)); /* 0.0015 deg east */
    assert_code(vfslam_get_gps(slam, 0, &fix), VFSLAM_OK);
    assert_true(fix.node_id == 10 && fix.is_local == 0);
    assert_true(fix.latitude_deg == 48.8566 && fix.longitude_deg == 2.3522 && fix.std_m == 1.5);
    /* the first geodetic fix is the local origin */
    assert_true(fix.east_m == 0.0 && fix.north_m == 0.0);
    assert_code(vfslam_get_gps(slam, 1, &fix), VFSLAM_OK);
    assert_true(fix.node_id == 11 && fix.is_local == 0);
    assert_true(fix.latitude_deg == 48.8576 && fix.longitude_deg == 2.3522 && fix.std_m == 2.5);
    assert_near(fix.north_m, 111.2, 0.5); /* a thousandth of a degree of latitude */
    assert_near(fix.east_m, 0.0, 1e-6);
    assert_code(vfslam_get_gps(slam, 2, &fix), VFSLAM_OK);
    assert_true(fix.node_id == 12 && fix.latitude_deg == 48.8566 && fix.longitude_deg == 2.3537);
    assert_near(fix.east_m, 0.0015 * 111320.0 * cos(48.8566 * PI / 180.0), 0.5);
    assert_near(fix.north_m, 0.0, 0.01);
    vt_release(slam);
}

/* The ends of the ranges are valid coordinates. */
static void test_gps_range_ends_accepted(void **state)
{
    vfslam_t *slam;
    (void)state;
    if (!geo_available()) vt_skip("built without GeographicLib: no geodetic GPS fixes");
    slam = make_base();
    EXPECT_OK(slam, vfslam_add_gps(slam, 10, 90.0, 180.0, 1.0));
    EXPECT_OK(slam, vfslam_add_gps(slam, 11, 89.999, -180.0, 1.0));
    EXPECT_OK(slam, vfslam_add_gps(slam, 12, 89.999, 0.0, 1.0));
    assert_int_equal(vfslam_gps_count(slam), 3);
    vt_release(slam);
}

/* --- vfslam_strerror ---------------------------------------------------------------------------- */

static void test_strerror_names_every_code_distinctly(void **state)
{
    const char *names[22];
    const int unknown[] = {-22, -23, 1, 7, INT_MIN, INT_MAX};
    int a, b;
    size_t k;
    (void)state;
    for (a = 0; a < 22; ++a) {
        names[a] = vfslam_strerror(-a);
        assert_non_null(names[a]);
        assert_true(names[a][0] != '\0');
    }
    for (a = 0; a < 22; ++a)
        for (b = a + 1; b < 22; ++b)
            if (strcmp(names[a], names[b]) == 0) {
                print_error("codes %d and %d share the name \"%s\"\n", -a, -b, names[a]);
                fail();
            }
    for (k = 0; k < sizeof unknown / sizeof unknown[0]; ++k) {
        const char *s = vfslam_strerror(unknown[k]);
        assert_non_null(s);
        assert_true(s[0] != '\0');
        assert_string_not_equal(s, names[0]); /* not "success" */
    }
}

/* --- solve refusals ----------------------------------------------------------------------------- */

static void test_solve_without_keyframes_is_empty(void **state)
{
    vfslam_t *slam = make(4, 4, 0);
    vfslam_solve_stats st;
    (void)state;
    EXPECT_REJECT(slam, vfslam_solve(slam, NULL), VFSLAM_ERR_EMPTY);
    EXPECT_REJECT(slam, vfslam_solve(slam, &st), VFSLAM_ERR_EMPTY);
    vt_release(slam);
}

static void test_solve_without_edges_is_empty(void **state)
{
    vfslam_t *slam = make(4, 4, 0);
    (void)state;
    add_keyframes(slam, 1, 3, 0.0);
    EXPECT_REJECT(slam, vfslam_solve(slam, NULL), VFSLAM_ERR_EMPTY);
    vt_release(slam);
}

/* issue 17, the header's contract: a failing read-back says why; counts tell an invalid handle
 * from an empty one; a live arena is not re-initialised by mistake */
static void test_contract_read_back_errors_counts_and_live_arena(void **state)
{
    vfslam_limits lim = limits_of(4, 4, 1);
    size_t bytes = vfslam_required_bytes(&lim);
    void *buffer = NULL;
    vfslam_t *slam = NULL, *again = NULL;
    vfslam_counts counts;
    vfslam_pose p;
    vfslam_edge e;
    double chi2;
    (void)state;
    buffer = malloc(bytes); /* 16-byte aligned on every host libc */
    assert_non_null(buffer);
    memset(buffer, 0, bytes);
    assert_code(vfslam_init(buffer, bytes, &lim, NULL, &slam), VFSLAM_OK);
    /* read-backs that fail name the id or the index */
    assert_code(vfslam_get_pose(slam, 42, &p, NULL), VFSLAM_ERR_UNKNOWN_NODE);
    assert_non_null(strstr(vfslam_last_error(slam), "42"));
    assert_code(vfslam_add_keyframe(slam, 7, 1.5), VFSLAM_OK);
    assert_code(vfslam_add_keyframe(slam, 8, 2.5), VFSLAM_OK);
    /* "no pose yet" is an answer: the message stays the last failure's */
    assert_code(vfslam_get_pose(slam, 8, &p, NULL), VFSLAM_ERR_NO_SOLUTION);
    assert_string_equal(vfslam_last_error(slam), ""); /* the add before it succeeded */
    assert_code(vfslam_get_edge(slam, 3, &e), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(vfslam_last_error(slam), "edge index 3"));
    /* a success leaves the message as it was */
    assert_code(vfslam_get_pose(slam, 7, &p, NULL), VFSLAM_OK);
    assert_non_null(strstr(vfslam_last_error(slam), "edge index 3"));
    /* chi2 over the keyframes with a pose: keyframe 8 has none and no edge */
    assert_code(vfslam_chi2(slam, &chi2), VFSLAM_OK);
    assert_true(chi2 == 0.0);
    /* counts */
    assert_code(vfslam_get_counts(NULL, &counts), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_counts(slam, &counts), VFSLAM_OK);
    assert_int_equal(counts.nodes, 2);
    assert_int_equal(counts.edges, 0);
    assert_int_equal(counts.max_nodes, 4);
    assert_int_equal(counts.max_gps_fixes, 1);
    /* a live arena is refused, and the handle in it untouched */
    assert_code(vfslam_init(buffer, bytes, &lim, NULL, &again), VFSLAM_ERR_LIVE_HANDLE);
    assert_null(again);
    assert_int_equal(vfslam_node_count(slam), 2);
    /* deinit ends it: calls on it are refused, the buffer takes a new handle */
    assert_code(vfslam_deinit(slam), VFSLAM_OK);
    assert_code(vfslam_deinit(slam), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_counts(slam, &counts), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_add_keyframe(slam, 9, 0.0), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_init(buffer, bytes, &lim, NULL, &again), VFSLAM_OK);
    assert_int_equal(vfslam_node_count(again), 0);
    assert_code(vfslam_deinit(again), VFSLAM_OK);
    free(buffer);
}

/* issue 17: keyframes no edge connects to the gauge node do not stop the solve; they are
 * counted and keep no pose */
static void test_solve_covers_the_gauge_component_and_counts_the_rest(void **state)
{
    const int64_t far[] = {777001, 777002, 777003};
    vfslam_t *slam = make(8, 8, 0);
    vfslam_solve_stats st;
    vfslam_edge_status status;
    vfslam_pose p;
    vfslam_pose_source src;
    uint32_t k;
    vfslam_edge e;
    (void)state;
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 1, 0.0));
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 2, 0.0));
    EXPECT_OK(slam, vfslam_add_keyframe(slam, far[0], 0.0));
    EXPECT_OK(slam, vfslam_add_keyframe(slam, far[1], 0.0));
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 3, 0.0));
    EXPECT_OK(slam, vfslam_add_keyframe(slam, far[2], 0.0));
    e = vt_edge(1, 2, 1.0, 0.0, 0.1);
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    e = vt_edge(2, 3, 1.0, 0.0, 0.1);
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    e = vt_edge(far[0], far[1], 1.0, 0.0, 0.1);
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    e = vt_edge(far[2], far[1], 1.0, 0.0, 0.1);
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    EXPECT_OK(slam, vfslam_solve(slam, &st));
    assert_int_equal(st.nodes, 6);
    assert_int_equal(st.nodes_unconnected, 3);
    for (k = 0; k < 3; ++k) {
        assert_code(vfslam_get_pose(slam, far[k], &p, &src), VFSLAM_ERR_NO_SOLUTION);
        assert_int_equal(src, VFSLAM_POSE_NONE);
        assert_code(vfslam_get_pose(slam, (int64_t)k + 1, &p, &src), VFSLAM_OK);
        assert_int_equal(src, VFSLAM_POSE_SOLVED);
        assert_true(isfinite(p.x) && isfinite(p.y));
    }
    assert_code(vfslam_get_edge_status(slam, 2, &status), VFSLAM_OK);
    assert_int_equal(status.verdict, VFSLAM_VERDICT_UNCHECKED);
    assert_code(vfslam_get_edge_status(slam, 1, &status), VFSLAM_OK);
    assert_int_equal(status.verdict, VFSLAM_VERDICT_ACCEPTED);
    /* an edge to the far component joins it at the next solve */
    e = vt_edge(3, far[0], 1.0, 0.0, 0.0);
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    EXPECT_OK(slam, vfslam_solve(slam, &st));
    assert_int_equal(st.nodes_unconnected, 0);
    assert_code(vfslam_get_pose(slam, far[2], &p, &src), VFSLAM_OK);
    assert_int_equal(src, VFSLAM_POSE_SOLVED);
    vt_release(slam);
}

static void test_failed_solve_keeps_previous_poses_bit_exact(void **state)
{
    const int64_t far[] = {900001, 900002};
    vfslam_t *slam = make(8, 8, 0);
    vfslam_pose truth[4];
    snapshot solved;
    vfslam_pose_source src;
    vfslam_pose p;
    uint32_t k;
    vfslam_edge e;
    (void)state;
    for (k = 0; k < 4; ++k) {
        truth[k] = pose_of(1.0 * k, 0.3 * k, 0.4 * k);
        EXPECT_OK(slam, vfslam_add_keyframe(slam, (int64_t)k, (double)k));
    }
    for (k = 0; k < 4; ++k) { /* a loop with a slightly inconsistent closure */
        uint32_t b = (k + 1) % 4;
        vfslam_pose z = compose(inverse(truth[k]), truth[b]);
        e = vt_edge(k, b, z.x + (k == 3 ? 0.01 : 0.0), z.y, z.theta);
        EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    }
    EXPECT_OK(slam, vfslam_solve(slam, NULL));
    snap_take(slam, &solved);
    for (k = 0; k < 4; ++k) {
        assert_code(solved.pose_rc[k], VFSLAM_OK);
        assert_int_equal(solved.source[k], VFSLAM_POSE_SOLVED);
    }
    /* a second component */
    EXPECT_OK(slam, vfslam_add_keyframe(slam, far[0], 9.0));
    EXPECT_OK(slam, vfslam_add_keyframe(slam, far[1], 10.0));
    e = vt_edge(far[0], far[1], 1.0, 0.0, 0.0);
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    /* a second component: left out, and the first one's poses come out the same to the bit */
    EXPECT_OK(slam, vfslam_solve(slam, NULL));
    for (k = 0; k < 4; ++k) {
        assert_code(vfslam_get_pose(slam, (int64_t)k, &p, &src), VFSLAM_OK);
        assert_int_equal(src, VFSLAM_POSE_SOLVED);
        assert_true(vt_same_bits(p.x, solved.pose[k].x) && vt_same_bits(p.y, solved.pose[k].y) &&
                    vt_same_bits(p.theta, solved.pose[k].theta));
    }
    assert_code(vfslam_get_pose(slam, far[0], &p, &src), VFSLAM_ERR_NO_SOLUTION);
    assert_int_equal(src, VFSLAM_POSE_NONE);
    assert_code(vfslam_get_pose(slam, far[1], &p, &src), VFSLAM_ERR_NO_SOLUTION);
    assert_int_equal(src, VFSLAM_POSE_NONE);
    vt_release(slam);
}

static void test_solve_single_keyframe_is_origin(void **state)
{
    vfslam_t *slam = make(2, 2, 0);
    vfslam_pose p = pose_of(9.0, 9.0, 9.0);
    vfslam_pose_source src;
    vfslam_solve_stats st;
    double chi2 = -1.0;
    (void)state;
    EXPECT_OK(slam, vfslam_add_keyframe(slam, -42, 3.0));
    EXPECT_OK(slam, vfslam_solve(slam, &st));
    assert_code(vfslam_get_pose(slam, -42, &p, &src), VFSLAM_OK);
    assert_int_equal(src, VFSLAM_POSE_SOLVED);
    assert_true(p.x == 0.0 && p.y == 0.0 && p.theta == 0.0);
    assert_int_equal(st.nodes, 1);
    assert_int_equal(st.edges, 0);
    assert_code(vfslam_chi2(slam, &chi2), VFSLAM_OK);
    assert_true(chi2 == 0.0);
    vt_release(slam);
}

static void test_chi2_covers_the_keyframes_with_a_pose(void **state)
{
    vfslam_t *slam = make(4, 4, 0);
    vfslam_edge e = vt_edge(1, 2, 1.0, 0.0, 0.0);
    double chi2 = 5.0;
    (void)state;
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 1, 0.0));
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 2, 0.0));
    EXPECT_OK(slam, vfslam_add_edge(slam, &e));
    EXPECT_OK(slam, vfslam_solve(slam, NULL));
    assert_code(vfslam_chi2(slam, &chi2), VFSLAM_OK);
    assert_true(isfinite(chi2) && chi2 >= 0.0 && chi2 < 1e-12);
    /* a keyframe without a pose (and so without edges to the rest) adds nothing (issue 17) */
    EXPECT_OK(slam, vfslam_add_keyframe(slam, 3, 0.0));
    chi2 = 5.0;
    assert_code(vfslam_chi2(slam, &chi2), VFSLAM_OK);
    assert_true(isfinite(chi2) && chi2 >= 0.0 && chi2 < 1e-12);
    assert_code(vfslam_chi2(slam, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    vt_release(slam);
}

/* --- NULL and never-initialised handles --------------------------------------------------------- */

static void check_bad_handle(vfslam_t *bad)
{
    vfslam_config cfg;
    vfslam_edge e = vt_edge(0, 1, 1.0, 0.0, 0.0);
    vfslam_solve_stats st;
    vfslam_pose pose;
    vfslam_pose_source src;
    vfslam_gps_fix fix;
    vfslam_edge_status status;
    int64_t id;
    uint32_t index;
    int solved;
    double x;
    vfslam_config_default(&cfg);
    assert_code(vfslam_set_config(bad, &cfg), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_config(bad, &cfg), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_add_keyframe(bad, 0, 0.0), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_add_edge(bad, &e), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_add_edge(bad, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_add_gps(bad, 0, 48.0, 2.0, 1.0), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_add_gps_local(bad, 0, 1.0, 2.0, 1.0), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_solve(bad, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_solve(bad, &st), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_chi2(bad, &x), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_int_equal(vfslam_node_count(bad), 0);
    assert_int_equal(vfslam_edge_count(bad), 0);
    assert_int_equal(vfslam_gps_count(bad), 0);
    assert_code(vfslam_node_id(bad, 0, &id), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_node_index(bad, 0, &index), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_node_timestamp(bad, 0, &x), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_pose(bad, 0, &pose, &src), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_edge(bad, 0, &e), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_gps(bad, 0, &fix), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_edge_status(bad, 0, &status), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_int_equal(vfslam_solve_due(bad), 0);
    solved = 7;
    assert_code(vfslam_update(bad, &solved, &st), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_int_equal(solved, 0);
    assert_code(vfslam_update(bad, NULL, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_non_null(vfslam_last_error(bad));
}

static void test_null_handle_rejected_everywhere(void **state)
{
    (void)state;
    check_bad_handle(NULL);
    vfslam_config_default(NULL); /* no crash */
    assert_int_equal(vfslam_required_bytes(NULL), 0);
}

static void test_uninitialised_handle_rejected_everywhere(void **state)
{
    vfslam_limits l = limits_of(4, 4, 4);
    size_t bytes = vfslam_required_bytes(&l);
    void *zeros = calloc(1, bytes);
    (void)state;
    assert_non_null(zeros);
    check_bad_handle((vfslam_t *)zeros);
    free(zeros);
}

static void test_null_outputs_rejected(void **state)
{
    vfslam_t *slam = make_base();
    (void)state;
    assert_code(vfslam_get_config(slam, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_chi2(slam, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_node_id(slam, 0, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_node_index(slam, 10, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_node_timestamp(slam, 10, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_pose(slam, 10, NULL, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_edge(slam, 0, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_gps(slam, 0, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_code(vfslam_get_edge_status(slam, 0, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    vt_release(slam);
}

/* every test frees, through vt_release_tracked, the handles a failed assertion left open */
#define T(f) cmocka_unit_test_teardown(f, vt_release_tracked)

int main(void)
{
    const struct CMUnitTest tests[] = {
        T(test_required_bytes_zero_for_null_and_zero_limits),
        T(test_required_bytes_zero_for_limits_near_uint32_max),
        T(test_required_bytes_positive_and_monotone_in_each_limit),
        T(test_init_rejects_null_arguments),
        T(test_init_rejects_misaligned_buffer),
        T(test_init_accepts_buffer_aligned_to_8_not_16),
        T(test_init_rejects_buffer_one_byte_short),
        T(test_init_rejects_zero_and_oversized_limits),
        T(test_init_exact_size_holds_full_capacity_without_overrun),
        T(test_init_rejects_invalid_config_fields),
        T(test_init_null_config_means_defaults),
        T(test_set_config_rejects_invalid_fields_and_keeps_old),
        T(test_set_config_null_config_rejected_with_message),
        T(test_add_edge_zero_motion_accepted_with_eps_zero),
        T(test_set_config_eps_zero_keeps_zero_motion_edges_solvable),
        T(test_set_config_eps_zero_keeps_tiny_translation_edges_solvable),
        T(test_add_edge_tiny_translation_with_eps_zero_gives_a_documented_result),
        T(test_keyframe_duplicate_id_rejected),
        T(test_keyframe_non_finite_timestamp_rejected),
        T(test_keyframe_capacity_rejected),
        T(test_keyframe_extreme_ids_round_trip),
        T(test_readback_unknown_id_reports_unknown_node),
        T(test_keyframe_100k_strided_ids_all_found),
        T(test_edge_null_rejected),
        T(test_edge_sensor_out_of_range_rejected),
        T(test_edge_non_finite_rejected),
        T(test_edge_self_loop_rejected),
        T(test_edge_unknown_endpoint_rejected),
        T(test_edge_information_not_positive_definite_rejected),
        T(test_edge_tiny_and_huge_information_never_give_nan),
        T(test_edge_capacity_rejected),
        T(test_get_edge_returns_exactly_what_was_added),
        T(test_edge_100k_duplicates_accepted_to_capacity),
        T(test_rejected_closures_do_not_make_a_solve_due),
        T(test_update_with_nothing_due_clears_the_message),
        T(test_propagation_follows_forward_and_reverse_edges),
        T(test_unconnected_keyframe_has_no_pose),
        T(test_gps_latitude_longitude_out_of_range_rejected),
        T(test_gps_nonpositive_std_rejected),
        T(test_gps_non_finite_rejected),
        T(test_gps_unknown_node_rejected),
        T(test_gps_capacity_rejected),
        T(test_gps_geodetic_capacity_rejected),
        T(test_gps_local_then_geodetic_rejected),
        T(test_gps_geodetic_then_local_rejected),
        T(test_gps_rejected_fix_does_not_choose_the_mode),
        T(test_gps_local_read_back),
        T(test_gps_geodetic_read_back),
        T(test_gps_range_ends_accepted),
        T(test_strerror_names_every_code_distinctly),
        T(test_solve_without_keyframes_is_empty),
        T(test_solve_without_edges_is_empty),
        T(test_solve_covers_the_gauge_component_and_counts_the_rest),
        T(test_contract_read_back_errors_counts_and_live_arena),
        T(test_failed_solve_keeps_previous_poses_bit_exact),
        T(test_solve_single_keyframe_is_origin),
        T(test_chi2_covers_the_keyframes_with_a_pose),
        T(test_null_handle_rejected_everywhere),
        T(test_uninitialised_handle_rejected_everywhere),
        T(test_null_outputs_rejected),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
