/* The core on a Cortex-M4F under QEMU (mps2-an386): a 64-keyframe noise-free graph streamed in
 * under the loop-closure policy and solved, every pose checked against the truth; an arena-full
 * refusal; solves whose allocations fail (the caller's allocator, newlib's malloc); the error
 * path's stack.  PASS/FAIL lines and the figures go to the host through semihosting; the exit
 * status is the number of failures.
 *
 * The graph is made here by a small deterministic generator (the project's simulator writes
 * files with stdio, which this image leaves out). */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "board.h"
#include "core/format.h"
#include "core/internal.h"
#include "core/se2.h"
#include "vfslam/vfslam.h"

#define FW_NODES 64u
#define FW_LAP 32u
#define FW_EDGES_MAX 128u
/* the image's buffer for the main arena: the handle is given exactly vfslam_required_bytes of it
 * (DESIGN.md "Arena layout"; here 90 432 bytes for the 64-keyframe, 75-edge graph, 114 064 for the
 * small robot's floor of 64 keyframes and 128 edges) */
#define FW_ARENA_BYTES (96u * 1024u)

static int g_failures, g_passes;
static char g_line[160];

#define SAY(...)                                                                                  \
    do {                                                                                          \
        vfs_format(g_line, sizeof g_line, __VA_ARGS__);                                           \
        fw_puts(g_line);                                                                          \
    } while (0)

static void check(int ok, const char *what)
{
    SAY("%s: %s\n", ok ? "PASS" : "FAIL", what);
    if (ok) g_passes++;
    else g_failures++;
}

/* --- the graph: two laps of a wobbly circle, odometry and loop closures, measured exactly ---- */

static vfslam_pose g_truth[FW_NODES];
static vfslam_edge g_edges[FW_EDGES_MAX];
static uint32_t g_edge_count, g_closure_keyframes;

static vfslam_edge measured(uint32_t i, uint32_t j, vfslam_sensor sensor)
{
    vfslam_edge e;
    vfslam_pose z = vfs_se2_between(g_truth[i], g_truth[j]);
    memset(&e, 0, sizeof e);
    e.from_id = (int64_t)i;
    e.to_id = (int64_t)j;
    e.dx = z.x;
    e.dy = z.y;
    e.dtheta = z.theta;
    /* I11 I12 I13 I22 I23 I33: position 0.1 m, heading 0.02 rad, and a little correlation */
    e.information[0] = 100.0;
    e.information[1] = 5.0;
    e.information[2] = 0.0;
    e.information[3] = 100.0;
    e.information[4] = 0.0;
    e.information[5] = 2500.0;
    e.sensor = sensor;
    return e;
}

static void make_graph(void)
{
    const double two_pi = 6.283185307179586;
    uint32_t k;
    for (k = 0; k < FW_NODES; k++) {
        double a = two_pi * (double)k / FW_LAP, r = 10.0 + 0.5 * sin(0.7 * (double)k);
        g_truth[k].x = r * cos(a);
        g_truth[k].y = r * sin(a);
        g_truth[k].theta = vfs_wrap_angle(a + 1.5707963267948966 + 0.1 * cos(0.3 * (double)k));
    }
    /* in arrival order: the odometry edge into keyframe k, then the closures that end at k */
    g_edge_count = 0;
    g_closure_keyframes = 0;
    for (k = 1; k < FW_NODES; k++) {
        g_edges[g_edge_count++] = measured(k - 1, k, VFSLAM_SENSOR_ODOMETRY);
        if ((k >= FW_LAP && k % 4 == 0) || k % 16 == 9) g_closure_keyframes++;
        if (k >= FW_LAP && k % 4 == 0) /* the second lap sees the first */
            g_edges[g_edge_count++] = measured(k - FW_LAP, k, VFSLAM_SENSOR_LOOP_CLOSURE);
        if (k % 16 == 9) /* a short closure inside a lap */
            g_edges[g_edge_count++] = measured(k - 6, k, VFSLAM_SENSOR_LOOP_CLOSURE);
    }
}

/* the largest difference of a pose, relative to the gauge keyframe 0, from the truth's */
static double pose_error(const vfslam_t *slam, uint32_t k)
{
    vfslam_pose p0, pk, est, tru;
    double d;
    if (vfslam_get_pose(slam, 0, &p0, NULL) != VFSLAM_OK) return INFINITY;
    if (vfslam_get_pose(slam, (int64_t)k, &pk, NULL) != VFSLAM_OK) return INFINITY;
    est = vfs_se2_between(p0, pk);
    tru = vfs_se2_between(g_truth[0], g_truth[k]);
    d = fabs(est.x - tru.x);
    if (fabs(est.y - tru.y) > d) d = fabs(est.y - tru.y);
    if (fabs(vfs_wrap_angle(est.theta - tru.theta)) > d) d = fabs(vfs_wrap_angle(est.theta - tru.theta));
    return d;
}

static double max_pose_error(const vfslam_t *slam)
{
    double worst = 0.0;
    uint32_t k;
    for (k = 0; k < vfslam_node_count(slam); k++) {
        double d = pose_error(slam, k);
        if (!(d <= worst)) worst = d;
    }
    return worst;
}

static int poses_equal(const vfslam_t *slam, const vfslam_pose *saved, uint32_t n)
{
    uint32_t k;
    for (k = 0; k < n; k++) {
        vfslam_pose p;
        vfslam_pose_source src;
        if (vfslam_get_pose(slam, (int64_t)k, &p, &src) != VFSLAM_OK) return 0;
        if (memcmp(&p, &saved[k], sizeof p) != 0 || src != VFSLAM_POSE_SOLVED) return 0;
    }
    return 1;
}

static void save_poses(const vfslam_t *slam, vfslam_pose *saved, uint32_t n)
{
    uint32_t k;
    for (k = 0; k < n; k++)
        if (vfslam_get_pose(slam, (int64_t)k, &saved[k], NULL) != VFSLAM_OK) memset(&saved[k], 0, sizeof saved[k]);
}

static int starts_with(const char *s, const char *prefix)
{
    return strncmp(s, prefix, strlen(prefix)) == 0;
}

/* --- the caller's allocator: a fixed pool (a bump allocator over a static buffer, reset when
 * every block is back) of a capacity the test chooses; past it, a block is refused ------------- */

typedef struct fw_pool {
    unsigned char *base;
    size_t cap, used, high;
    long live;
    unsigned calls, refused;
} fw_pool;

static uint64_t g_pool_buffer[256u * 1024u / 8];

static void *pool_alloc(void *user, size_t bytes)
{
    fw_pool *p = (fw_pool *)user;
    size_t need = (bytes + 7u) & ~(size_t)7u; /* 8-byte blocks, as malloc's */
    void *block;
    p->calls++;
    if (need < bytes || need > p->cap - p->used) {
        p->refused++;
        return NULL;
    }
    block = p->base + p->used;
    p->used += need;
    if (p->used > p->high) p->high = p->used;
    p->live++;
    return block;
}

static void pool_release(void *user, void *block)
{
    fw_pool *p = (fw_pool *)user;
    if (!block) return;
    if (--p->live == 0) p->used = 0;
}

static void pool_init(fw_pool *p, size_t cap)
{
    memset(p, 0, sizeof *p);
    p->base = (unsigned char *)g_pool_buffer;
    p->cap = cap < sizeof g_pool_buffer ? cap : sizeof g_pool_buffer;
}

/* --- the heap exhausted: newlib's malloc fails (CSparse's blocks included) -------------------- */

/* take every block malloc can still give at the current break (its free list): a list of them */
static void *hog_heap(void)
{
    void *head = NULL;
    size_t size = 64u * 1024u;
    while (size >= sizeof(void *)) {
        void *p = malloc(size);
        if (p) {
            *(void **)p = head;
            head = p;
        } else {
            size /= 2;
        }
    }
    return head;
}

static void free_hog(void *head)
{
    while (head) {
        void *next = *(void **)head;
        free(head);
        head = next;
    }
}

/* --- the error path's stack ------------------------------------------------------------------- */

static void fail_with_every_conversion(void *arg)
{
    vfs_fail((struct vfslam *)arg, VFSLAM_ERR_NOT_FINITE,
             "edge %lld->%lld: chi2 %g, %.3g of %u (%d) in %s, %zu bytes", -9223372036854775807ll,
             42ll, -1.2345678e-300, 16.27, 4000000000u, -7, "a stage", (size_t)123456789);
}

static void fail_through_the_api(void *arg)
{
    vfslam_edge e = measured(0, 1, VFSLAM_SENSOR_ODOMETRY);
    e.information[5] = -1.0; /* not positive definite: "Cholesky pivot %g" */
    (void)vfslam_add_edge((vfslam_t *)arg, &e);
}

/* --- the test --------------------------------------------------------------------------------- */

static uint64_t g_arena[FW_ARENA_BYTES / 8];
static uint64_t g_small_arena[32u * 1024u / 8];

int main(void)
{
    vfslam_limits limits;
    vfslam_config cfg;
    vfslam_t *slam = NULL;
    vfslam_solve_stats st;
    static vfslam_pose saved[FW_NODES];
    size_t arena_bytes, stack_direct, stack_api, heap_peak;
    uint64_t t0, t_stream, t_solve, t_all;
    uint32_t k, e = 0, solves = 0;
    int rc, solved;
    double worst;

    fw_ticks_start();
    fw_puts("vfslam firmware test: Cortex-M4F, QEMU mps2-an386\n");
    /* calibration: 4e5 iterations of a 2-instruction loop = 8e5 instructions */
    {
        uint64_t c0 = fw_ticks(), c1;
        uint32_t n = 400000u;
        __asm__ volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
        c1 = fw_ticks();
        SAY("calibration: 800000 instructions = %llu SysTick ticks; DWT cycle counter %s\n",
            (unsigned long long)(c1 - c0), fw_dwt_counts() ? "counts" : "not modelled (reads constant)");
    }

    make_graph();
    memset(&limits, 0, sizeof limits); /* the section 6 path settings: 0, the defaults */
    limits.max_nodes = FW_NODES;
    limits.max_edges = g_edge_count;
    limits.max_gps_fixes = 0;
    arena_bytes = vfslam_required_bytes(&limits);
    SAY("graph: %u keyframes, %u edges; arena %zu bytes (vfslam_required_bytes)\n", FW_NODES,
        g_edge_count, arena_bytes);
    check(arena_bytes > 0 && arena_bytes <= sizeof g_arena, "the arena fits the image's buffer");
    {
        vfslam_limits floor_limits;
        memset(&floor_limits, 0, sizeof floor_limits);
        floor_limits.max_nodes = 64u;
        floor_limits.max_edges = 128u;
        SAY("the small robot's floor, 64 keyframes and 128 edges: %zu bytes (vfslam_required_bytes)\n",
            vfslam_required_bytes(&floor_limits));
    }
    vfslam_config_default(&cfg);
    cfg.policy = VFSLAM_POLICY_LOOP_CLOSURE;
    /* exactly the required size: one byte less is refused */
    check(vfslam_init(g_arena, arena_bytes - 1, &limits, &cfg, &slam) == VFSLAM_ERR_BUFFER_TOO_SMALL,
          "vfslam_init refuses an arena one byte short of vfslam_required_bytes");
    rc = vfslam_init(g_arena, arena_bytes, &limits, &cfg, &slam);
    check(rc == VFSLAM_OK, "vfslam_init");
    if (rc != VFSLAM_OK) return 1;

    /* 1. stream keyframe by keyframe; vfslam_update solves when a closure arrived */
    t0 = fw_ticks();
    rc = VFSLAM_OK;
    for (k = 0; k < FW_NODES && rc == VFSLAM_OK; k++) {
        rc = vfslam_add_keyframe(slam, (int64_t)k, 0.1 * (double)k);
        while (rc == VFSLAM_OK && e < g_edge_count && g_edges[e].to_id == (int64_t)k)
            rc = vfslam_add_edge(slam, &g_edges[e++]);
        if (rc == VFSLAM_OK) rc = vfslam_update(slam, &solved, &st);
        if (rc == VFSLAM_OK && solved) solves++;
    }
    t_stream = fw_ticks() - t0;
    if (rc != VFSLAM_OK) SAY("  stream stopped at keyframe %u: %s\n", k - 1, vfslam_last_error(slam));
    check(rc == VFSLAM_OK && vfslam_node_count(slam) == FW_NODES && vfslam_edge_count(slam) == g_edge_count,
          "stream: every keyframe and edge added, every update succeeded");
    SAY("  vfslam_update solved %u times; %u keyframes brought a loop closure\n", solves,
        g_closure_keyframes);
    check(solves == g_closure_keyframes, "stream: the loop-closure policy solved at every closure");
    worst = max_pose_error(slam);
    SAY("  after the stream (keyframes past the last closure composed by odometry): largest pose error %g\n",
        worst);
    check(worst <= 1e-9, "stream: every pose equals the truth to 1e-9 before the final solve");
    heap_peak = fw_heap_used();

    t0 = fw_ticks();
    rc = vfslam_solve(slam, &st);
    t_solve = fw_ticks() - t0;
    check(rc == VFSLAM_OK, "vfslam_solve (full method, Cholesky, outlier rejection)");
    worst = max_pose_error(slam);
    SAY("  largest pose error relative to keyframe 0: %g (chi2 %g, %d Gauss-Newton iterations, %u edges rejected)\n",
        worst, st.chi2_final, st.iterations, st.edges_rejected);
    check(worst <= 1e-9, "every pose equals the truth to 1e-9");
    check(st.edges_rejected == 0, "no edge of the noise-free graph rejected");

    /* the other two methods on the same graph, QR for the decoupled one */
    {
        vfslam_config c2 = cfg;
        c2.method = VFSLAM_METHOD_SEED;
        rc = vfslam_set_config(slam, &c2);
        if (rc == VFSLAM_OK) rc = vfslam_solve(slam, &st);
        worst = max_pose_error(slam);
        SAY("  seed method (sparse QR): rc %d, largest pose error %g, scale %.15g\n", rc, worst, st.scale);
        check(rc == VFSLAM_OK && worst <= 1e-9, "seed method recovers every pose to 1e-9");
        c2.method = VFSLAM_METHOD_DECOUPLED;
        c2.linear_solver = VFSLAM_LINEAR_QR;
        rc = vfslam_set_config(slam, &c2);
        if (rc == VFSLAM_OK) rc = vfslam_solve(slam, &st);
        worst = max_pose_error(slam);
        SAY("  decoupled method (sparse QR): rc %d, largest pose error %g\n", rc, worst);
        check(rc == VFSLAM_OK && worst <= 1e-9, "decoupled method recovers every pose to 1e-9");
        rc = vfslam_set_config(slam, &cfg);
        if (rc == VFSLAM_OK) rc = vfslam_solve(slam, &st);
        check(rc == VFSLAM_OK, "full method again");
    }
    if (fw_heap_used() > heap_peak) heap_peak = fw_heap_used();
    save_poses(slam, saved, FW_NODES);

    /* 2. the arena is full: max_nodes and max_edges reached, both refused, nothing changed */
    {
        vfslam_edge extra = measured(FW_NODES - 1, 0, VFSLAM_SENSOR_LOOP_CLOSURE);
        rc = vfslam_add_keyframe(slam, (int64_t)FW_NODES, 99.0);
        check(rc == VFSLAM_ERR_CAPACITY && starts_with(vfslam_last_error(slam), "arena capacity reached"),
              "arena full: vfslam_add_keyframe refused with CAPACITY");
        SAY("  message: \"%s\"\n", vfslam_last_error(slam));
        rc = vfslam_add_edge(slam, &extra);
        check(rc == VFSLAM_ERR_CAPACITY && starts_with(vfslam_last_error(slam), "arena capacity reached"),
              "arena full: vfslam_add_edge refused with CAPACITY");
        SAY("  message: \"%s\"\n", vfslam_last_error(slam));
        check(vfslam_node_count(slam) == FW_NODES && vfslam_edge_count(slam) == g_edge_count &&
                  poses_equal(slam, saved, FW_NODES),
              "arena full: counts unchanged, every pose still readable and unchanged");
    }

    /* 3a. the caller's allocator (config.alloc): a pool from empty up to what a solve needs; each
     * short solve returns OUT_OF_MEMORY with the poses kept and every block released */
    {
        static const size_t caps[] = {0, 512, 1024, 2048, 4096, 8192, 16384, 32768, 65536, 131072, 262144};
        vfslam_config c3 = cfg;
        fw_pool pool;
        size_t i, enough = 0;
        unsigned short_solves = 0, asked = 0;
        int codes_ok = 1, released = 1;
        c3.alloc = pool_alloc;
        c3.release = pool_release;
        c3.alloc_user = &pool;
        for (i = 0; i < sizeof caps / sizeof caps[0] && enough == 0; i++) {
            pool_init(&pool, caps[i]);
            rc = vfslam_set_config(slam, &c3);
            if (rc == VFSLAM_OK) rc = vfslam_solve(slam, &st);
            asked += pool.calls;
            if (pool.live != 0) released = 0;
            if (rc == VFSLAM_OK) {
                enough = caps[i];
                SAY("  config.alloc pool of %zu bytes: solve succeeded, %u blocks, at most %zu bytes held\n",
                    caps[i], pool.calls, pool.high);
            } else {
                short_solves++;
                if (i == 0) SAY("  config.alloc refusing: solve %d \"%s\"\n", rc, vfslam_last_error(slam));
                if (rc != VFSLAM_ERR_OUT_OF_MEMORY || !poses_equal(slam, saved, FW_NODES)) codes_ok = 0;
            }
        }
        SAY("  config.alloc: %u short solves before the pool sufficed\n", short_solves);
        check(asked > 0, "caller's allocator: the solve takes its blocks from config.alloc");
        check(short_solves > 0 && codes_ok,
              "caller's allocator fails: vfslam_solve returns OUT_OF_MEMORY, the earlier poses stay readable");
        check(released, "caller's allocator: every block given back through config.release");
        check(enough > 0 && max_pose_error(slam) <= 1e-9, "caller's allocator: a pool large enough solves exactly");
        check(vfslam_set_config(slam, &cfg) == VFSLAM_OK, "config restored");
    }

    /* 3a'. the caller's allocator where the core uses it today: a keyframe no edge reaches makes
     * the solve copy the gauge node's component onto the heap (config.alloc) */
    {
        vfslam_limits lim;
        vfslam_t *part = NULL;
        vfslam_config c4 = cfg;
        vfslam_edge e01 = measured(0, 1, VFSLAM_SENSOR_ODOMETRY);
        vfslam_pose before[2], after;
        vfslam_pose_source src;
        fw_pool refusing;
        int ok;
        memset(&lim, 0, sizeof lim);
        lim.max_nodes = 4;
        lim.max_edges = 4;
        c4.policy = VFSLAM_POLICY_ON_DEMAND;
        rc = vfslam_init(g_small_arena, sizeof g_small_arena, &lim, &c4, &part);
        if (rc == VFSLAM_OK) rc = vfslam_add_keyframe(part, 0, 0.0);
        if (rc == VFSLAM_OK) rc = vfslam_add_keyframe(part, 1, 0.1);
        if (rc == VFSLAM_OK) rc = vfslam_add_keyframe(part, 2, 0.2);
        if (rc == VFSLAM_OK) rc = vfslam_add_edge(part, &e01);
        if (rc == VFSLAM_OK) rc = vfslam_add_keyframe(part, 3, 0.3); /* no edge reaches it */
        if (rc == VFSLAM_OK) rc = vfslam_solve(part, &st);
        ok = rc == VFSLAM_OK && vfslam_get_pose(part, 0, &before[0], NULL) == VFSLAM_OK &&
             vfslam_get_pose(part, 1, &before[1], NULL) == VFSLAM_OK;
        SAY("  partial graph (keyframes 2 and 3 unreached): solve %d \"%s\"\n", rc, vfslam_last_error(part));
        check(ok, "partial graph: the gauge node's component solves");
        pool_init(&refusing, 0);
        c4.alloc = pool_alloc;
        c4.release = pool_release;
        c4.alloc_user = &refusing;
        rc = vfslam_set_config(part, &c4);
        if (rc == VFSLAM_OK) rc = vfslam_solve(part, &st);
        SAY("  partial graph, caller's allocator refusing: %u blocks asked, solve %d \"%s\"\n", refusing.calls,
            rc, vfslam_last_error(part));
        check(refusing.calls > 0 && rc == VFSLAM_ERR_OUT_OF_MEMORY,
              "caller's allocator fails: vfslam_solve returns OUT_OF_MEMORY");
        ok = vfslam_get_pose(part, 0, &after, &src) == VFSLAM_OK && memcmp(&after, &before[0], sizeof after) == 0 &&
             src == VFSLAM_POSE_SOLVED && vfslam_get_pose(part, 1, &after, &src) == VFSLAM_OK &&
             memcmp(&after, &before[1], sizeof after) == 0 && src == VFSLAM_POSE_SOLVED;
        check(ok, "caller's allocator fails: the earlier poses stay readable");
        check(vfslam_deinit(part) == VFSLAM_OK, "vfslam_deinit ends the small handle (its arena is reused)");
    }

    /* 3b. newlib's malloc fails: the break may not grow, and its free list is taken */
    {
        void *hog;
        fw_heap_limit(fw_heap_used());
        hog = hog_heap();
        rc = vfslam_solve(slam, &st);
        free_hog(hog);
        fw_heap_limit(SIZE_MAX);
        SAY("  solve with the heap exhausted: %d \"%s\"\n", rc, vfslam_last_error(slam));
        check(rc == VFSLAM_ERR_OUT_OF_MEMORY && starts_with(vfslam_last_error(slam), "out of memory during solve"),
              "heap exhausted: vfslam_solve returns OUT_OF_MEMORY");
        check(poses_equal(slam, saved, FW_NODES), "heap exhausted: the earlier poses stay readable");
        rc = vfslam_solve(slam, &st);
        check(rc == VFSLAM_OK && max_pose_error(slam) <= 1e-9, "heap back: the next solve succeeds");
    }

    /* 3c. the heap cut at every size up to what a solve needs: each solve succeeds or returns
     * OUT_OF_MEMORY with the poses unchanged and every block it took given back */
    {
        size_t room, need = 0;
        int all_clean = 1, codes_ok = 1;
        unsigned failed = 0;
        for (room = 0; room <= 128u * 1024u && need == 0; room += room < 8192u ? 1024u : 4096u) {
            void *hog;
            long before;
            fw_heap_limit(fw_heap_used());
            hog = hog_heap(); /* nothing left but the `room` bytes the break may still grow */
            fw_heap_limit(fw_heap_used() + room);
            before = fw_live_blocks();
            rc = vfslam_solve(slam, &st);
            if (fw_live_blocks() != before) all_clean = 0;
            free_hog(hog);
            fw_heap_limit(SIZE_MAX);
            if (rc == VFSLAM_OK) {
                need = room;
            } else {
                failed++;
                if (rc != VFSLAM_ERR_OUT_OF_MEMORY || !poses_equal(slam, saved, FW_NODES)) codes_ok = 0;
            }
        }
        SAY("  heap cut: %u solves failed with the heap cut short; the first to succeed had %zu bytes\n",
            failed, need);
        check(codes_ok, "heap cut: every short solve returned OUT_OF_MEMORY and kept the poses");
        check(all_clean, "heap cut: every solve gave back every block it took");
        check(need > 0 && max_pose_error(slam) <= 1e-9, "heap cut: with enough heap the solve succeeds");
    }

    /* 4. the error path's stack: vfs_fail with every conversion, and a refusal through the API */
    stack_direct = fw_stack_use(fail_with_every_conversion, slam);
    SAY("  message: \"%s\"\n", vfslam_last_error(slam));
    check(strcmp(vfslam_last_error(slam),
                 "number is not finite: edge -9223372036854775807->42: chi2 -1.23457e-300, 16.3 of "
                 "4000000000 (-7) in a stage, 123456789 bytes") == 0,
          "error message formatted by the core's formatter");
    {
        /* a refusal with a %g detail, on a handle with room (the big one is full) */
        vfslam_limits small;
        vfslam_t *two = NULL;
        memset(&small, 0, sizeof small);
        small.max_nodes = 2;
        small.max_edges = 2;
        rc = vfslam_init(g_small_arena, sizeof g_small_arena, &small, NULL, &two);
        if (rc == VFSLAM_OK) rc = vfslam_add_keyframe(two, 0, 0.0);
        if (rc == VFSLAM_OK) rc = vfslam_add_keyframe(two, 1, 0.1);
        check(rc == VFSLAM_OK, "a second, small handle");
        stack_api = rc == VFSLAM_OK ? fw_stack_use(fail_through_the_api, two) : 0;
        SAY("  message: \"%s\"\n", rc == VFSLAM_OK ? vfslam_last_error(two) : "");
        check(rc == VFSLAM_OK && starts_with(vfslam_last_error(two), "information matrix is not symmetric positive definite: edge 0->1"),
              "vfslam_add_edge refuses a non-positive-definite information");
        if (two) (void)vfslam_deinit(two);
    }
    SAY("stack: error path (vfs_fail -> format -> message) %zu bytes; vfslam_add_edge refusal %zu bytes "
        "(main stack %zu)\n", stack_direct, stack_api, fw_stack_size());
    check(stack_direct <= 1024, "the error path uses at most 1 KiB of stack");

    t_all = fw_ticks();
    SAY("heap: peak break %zu bytes of %zu\n", heap_peak, fw_heap_size());
    SAY("ticks (SysTick, 25 MHz; 40 instructions a tick under -icount shift=0): stream %llu, final "
        "solve %llu, whole test %llu\n", (unsigned long long)t_stream, (unsigned long long)t_solve,
        (unsigned long long)t_all);
    SAY("instructions: stream %llu, final solve %llu, whole test %llu\n",
        (unsigned long long)t_stream * 40u, (unsigned long long)t_solve * 40u,
        (unsigned long long)t_all * 40u);
#ifdef FW_FORCE_FAIL
    check(0, "a failure forced by FW_FORCE_FAIL: the exit status must reach the host");
#endif
    SAY("%d passed, %d failed\n", g_passes, g_failures);
    return g_failures;
}
