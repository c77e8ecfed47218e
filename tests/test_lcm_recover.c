/*
 * The write-ahead log and --recover (bridge/eventlog.c): a bridge killed with SIGKILL at any
 * point, even between logging an input and applying it, recovers from its log and ends with the
 * same poses, bit for bit, as a bridge that was never interrupted.  The log never loses an applied
 * record: every damage case keeps every complete, valid record and is compared with an
 * uninterrupted bridge fed exactly the inputs that survive — garbage, zeros or stray bytes
 * appended, a torn last record, a changed byte (the CRC), damage mid-file (refused, or skipped and
 * reported with --log-salvage, the log rewritten and the original kept), a disk-full episode
 * (counters rebuilt exactly, log_failures not).  An old-format log or a foreign file is refused
 * untouched; an existing log without --recover is refused; LCM's own file:// provider reads the
 * log; the CRC32C has its check value.
 */
#define _POSIX_C_SOURCE 200809L /* fork, kill, waitpid, truncate, fileno */

#include "lcm_test_support.h"

#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#define KIND_JUNK 3

static int have_geodetic(void)
{
    static uint64_t buf[8 * 1024];
    vfslam_limits lim = {2, 1, 1, 0, 0};
    vfslam_t *s;
    int ok;
    if (vfslam_required_bytes(&lim) > sizeof buf) return 0;
    if (vfslam_init(buf, sizeof buf, &lim, NULL, &s) != VFSLAM_OK) return 0;
    vfslam_add_keyframe(s, 1, 0.0);
    ok = vfslam_add_gps(s, 1, 48.0, 2.0, 1.0) == VFSLAM_OK;
    vfslam_deinit(s); /* the buffer is static: the next call initialises it again */
    return ok;
}

/* The test stream: a city with GPS (when geodetic fixes work) and solve requests, plus a held
 * edge (two odometry edges swapped), a refused edge and malformed junk, so a replay goes through
 * every path of the handlers. */
static lt_msg *stream(uint32_t *count)
{
    vfslam_sim_graph g;
    lt_msg *m, *out;
    uint32_t n, k, w = 0;
    int swapped = 0;
    memset(&g, 0, sizeof g);
    m = lt_city_stream(400, 5, have_geodetic() ? 25 : 0, 97, &n, &g);
    vfslam_sim_free(&g);
    out = calloc(n + 8, sizeof *out);
    assert_non_null(out);
    for (k = 0; k < n; ++k) {
        if (k == 40) { /* refused by the library, but logged and replayed */
            out[w] = m[k];
            out[w].edge.information[0] = -1.0;
            out[w].edge.to_id = 1000000;
            ++w;
        }
        if (k == 41 || k == 300) out[w++].kind = KIND_JUNK;
        if (k >= 60 && !swapped && k + 1 < n && m[k].kind == VFB_IN_EDGE &&
            m[k + 1].kind == VFB_IN_EDGE && m[k + 1].edge.from_id == m[k].edge.to_id) {
            swapped = 1;
            out[w++] = m[k + 1]; /* arrives before its from node exists: held */
            out[w++] = m[k];
            ++k;
            continue;
        }
        out[w++] = m[k];
    }
    free(m);
    *count = w;
    return out;
}

static void send_msg(vfb_bridge *b, const lt_msg *m)
{
    if (m->kind == KIND_JUNK) {
        lcm_publish(b->lcm, b->opt.ch_edge, "\x01\x02junk", 6);
        lt_pump(b);
    } else {
        lt_send(b, m);
    }
}

static void options_with_log(vfb_options *o, const char *log, int recover)
{
    lt_options(o);
    o->config.policy = VFSLAM_POLICY_EVERY_N_KEYFRAMES; /* warm-started full solves */
    o->config.policy_every_n = 20;
    o->log_path = log;
    o->recover = recover;
}

static const char *path_in_tmp(const char *name)
{
    static char buf[8][512];
    static int next;
    char *p = buf[next++ % 8];
    snprintf(p, 512, "%s/%s", vfs_test_tmpdir(), name);
    return p;
}

typedef struct result {
    vfslam_pose_array_t *policy; /* every pose the handle holds before the final request (solved
                                    or propagated), with its source in the chi2 slot's place */
    vfslam_pose_array_t *final;  /* the answer to the final request */
    vfslam_pose_array_t *after;  /* the handle's poses after it (what a replay of the whole log,
                                    final request included, must rebuild) */
    vfb_counters c;
    uint32_t nodes, edges, gps, pending;
} result;

/* The handle's poses as a pose array: what the last solve left, plus propagated poses since. */
static vfslam_pose_array_t *snapshot(const vfslam_t *slam)
{
    vfslam_pose_array_t *a = calloc(1, sizeof *a);
    uint32_t n = vfslam_node_count(slam), k;
    assert_non_null(a);
    a->num_poses = (int32_t)n;
    a->num_edges = (int32_t)vfslam_edge_count(slam);
    a->ids = calloc(n + 1, sizeof *a->ids);
    a->x = calloc(n + 1, sizeof(double));
    a->y = calloc(n + 1, sizeof(double));
    a->theta = calloc(n + 1, sizeof(double));
    for (k = 0; k < n; ++k) {
        vfslam_pose p;
        vfslam_pose_source src = VFSLAM_POSE_NONE;
        vfslam_node_id(slam, k, &a->ids[k]);
        if (vfslam_get_pose(slam, a->ids[k], &p, &src) == VFSLAM_OK) {
            a->x[k] = p.x;
            a->y[k] = p.y;
            a->theta[k] = p.theta;
        }
        a->ids[k] = a->ids[k] * 4 + (int64_t)src; /* the source is part of the state */
    }
    assert_int_equal(vfslam_chi2(slam, &a->chi2), VFSLAM_OK);
    return a;
}

static void finish(vfb_bridge *b, lt_capture *c, result *r)
{
    r->policy = snapshot(b->slam);
    lt_send_solve(b, 9999);
    assert_int_equal(c->poses->seq, 9999);
    r->final = vfslam_pose_array_t_copy(c->poses);
    r->after = snapshot(b->slam);
    r->c = b->c;
    r->nodes = vfslam_node_count(b->slam);
    r->edges = vfslam_edge_count(b->slam);
    r->gps = vfslam_gps_count(b->slam);
    r->pending = b->n_pend_edge + b->n_pend_gps;
}

static void result_free(result *r)
{
    if (r->policy) vfslam_pose_array_t_destroy(r->policy);
    if (r->final) vfslam_pose_array_t_destroy(r->final);
    if (r->after) vfslam_pose_array_t_destroy(r->after);
}

/* Every counter a replay rebuilds: all but messages_malformed and log_failures (counted from the
 * process start: neither kind of input reaches the log) and log_damaged (what this recovery
 * found, not what the inputs did). */
static void assert_same_counters(const vfb_counters *a, const vfb_counters *b)
{
    assert_int_equal(a->edges_accepted, b->edges_accepted);
    assert_int_equal(a->edges_rejected, b->edges_rejected);
    assert_int_equal(a->gps_accepted, b->gps_accepted);
    assert_int_equal(a->gps_rejected, b->gps_rejected);
    assert_int_equal(a->solves, b->solves);
    assert_int_equal(a->solve_failures, b->solve_failures);
    assert_int_equal(a->inputs, b->inputs);
}

static void assert_same_result(const result *a, const result *b)
{
    assert_int_equal(a->nodes, b->nodes);
    assert_int_equal(a->edges, b->edges);
    assert_int_equal(a->gps, b->gps);
    assert_int_equal(a->pending, b->pending);
    assert_same_counters(&a->c, &b->c);
    lt_assert_same_poses(a->policy, b->policy);
    lt_assert_same_poses(a->final, b->final);
    lt_assert_same_poses(a->after, b->after);
}

/* Whether the stream carried GPS: stream() leaves it out when geodetic fixes fail, so with
 * GeographicLib an uninterrupted run must have taken fixes, or GPS comparisons are 0 == 0. */
static int has_gps(const result *expect)
{
#ifdef VFSLAM_HAVE_GEOGRAPHICLIB
    assert_true(have_geodetic()); /* linked in: a failing conversion must not pass as "no GPS" */
#endif
    if (!have_geodetic()) return 0;
    assert_true(expect->gps > 0);
    assert_true(expect->c.gps_accepted > 0);
    return 1;
}

static void run_uninterrupted(const lt_msg *m, uint32_t n, const char *log, result *r)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    uint32_t k;
    unlink(log);
    options_with_log(&o, log, 0);
    lt_open(&b, &o, &c);
    for (k = 0; k < n; ++k) send_msg(&b, &m[k]);
    finish(&b, &c, r);
    lt_close(&b, &c);
}

static void die_now(void *ctx)
{
    long *left = ctx;
    if (--*left == 0) kill(getpid(), SIGKILL); /* logged, not applied */
}

/* In a child: feed the stream to a logging bridge that SIGKILLs itself right after logging its
 * kill_at-th input.  No cmocka in the child: it reports by exit code only. */
static void child_feed(const lt_msg *m, uint32_t n, const char *log, long kill_at)
{
    vfb_bridge b;
    vfb_options o;
    char err[512];
    uint32_t k;
    options_with_log(&o, log, 0);
    if (vfb_bridge_open(&b, &o, err, sizeof err) != 0) _exit(2);
    b.after_log = die_now;
    b.after_log_ctx = &kill_at;
    for (k = 0; k < n; ++k) send_msg(&b, &m[k]);
    _exit(3); /* kill_at was past the end */
}

/* Index of the message after the first `inputs` valid ones. */
static uint32_t resume_index(const lt_msg *m, uint32_t n, int64_t inputs)
{
    uint32_t k;
    for (k = 0; k < n && inputs > 0; ++k)
        if (m[k].kind != KIND_JUNK) inputs--;
    return k;
}

/* must_answer: the kill_at-th input is a solve request, so the recovered bridge must answer it
 * (stated by the caller, so a kill point that drifts off the request fails instead of skipping). */
static void crash_and_recover(const lt_msg *m, uint32_t n, long kill_at, int must_answer,
                              const result *expect)
{
    const char *log = path_in_tmp("crash.log");
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    result r;
    pid_t pid;
    int status = 0;
    uint32_t k;
    unlink(log);
    fflush(NULL);
    pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) child_feed(m, n, log, kill_at);
    assert_int_equal(waitpid(pid, &status, 0), pid);
    assert_true(WIFSIGNALED(status));
    assert_int_equal(WTERMSIG(status), SIGKILL);

    options_with_log(&o, log, 1);
    lt_open(&b, &o, &c);
    lt_pump(&b);
    assert_true(c.n_status >= 1);
    assert_int_equal(c.codes[0], VFSLAM_STATUS_T_RECOVERED);
    /* the input in hand when it died was logged, so it is recovered and applied now */
    assert_int_equal(b.c.inputs, kill_at);
    assert_int_equal(c.last_status.inputs, kill_at);
    {   /* a solve request logged but maybe unanswered when it died: answered now */
        uint32_t last = resume_index(m, n, kill_at) - 1;
        int answered = 0;
        if (m[last].kind == VFB_IN_SOLVE) {
            assert_int_equal(c.n_poses, 1);
            assert_int_equal(c.poses->seq, m[last].seq);
            answered = 1;
        }
        if (must_answer) assert_true(answered);
    }
    /* the publisher resumes after what the bridge holds */
    for (k = resume_index(m, n, b.c.inputs); k < n; ++k) send_msg(&b, &m[k]);
    memset(&r, 0, sizeof r);
    finish(&b, &c, &r);
    assert_same_result(expect, &r);
    result_free(&r);
    lt_close(&b, &c);
}

static void test_sigkill_anywhere_then_recover(void **state)
{
    uint32_t n, valid = 0, k;
    lt_msg *m = stream(&n);
    result expect;
    long points[6];
    int p, gps;
    (void)state;
    memset(&expect, 0, sizeof expect);
    run_uninterrupted(m, n, path_in_tmp("whole.log"), &expect);
    gps = has_gps(&expect);
    assert_true(expect.c.edges_rejected >= 1);
    assert_int_equal(expect.pending, 0);
    points[5] = 0;
    for (k = 0; k < n; ++k) {
        valid += m[k].kind != KIND_JUNK;
        if (m[k].kind == VFB_IN_SOLVE && points[5] == 0) points[5] = (long)valid;
    }
    assert_true(points[5] > 0);
    points[0] = 1;                /* after the very first input */
    points[1] = 41;               /* just after the refused edge */
    points[2] = (long)valid / 2;  /* mid-stream, warm-started solves behind it */
    points[3] = (long)valid - 1;
    points[4] = (long)valid;      /* the last input logged, never applied */
                                  /* points[5]: right after logging the first solve request */
    for (p = 0; p < 6; ++p) crash_and_recover(m, n, points[p], p == 5, &expect);
    result_free(&expect);
    free(m);
    /* everything else was checked; without geodetic fixes the GPS handlers were never replayed */
    if (!gps) vt_skip("no geodetic GPS (GeographicLib): recovery of GPS not tested");
}

static long long size_of(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 ? (long long)st.st_size : -1;
}

static void append_bytes(const char *path, const void *data, size_t n)
{
    FILE *f = fopen(path, "ab");
    assert_non_null(f);
    assert_int_equal(fwrite(data, 1, n, f), n);
    assert_int_equal(fclose(f), 0);
}

/* The whole file (free it). */
static unsigned char *slurp(const char *path, size_t *n)
{
    long long size = size_of(path);
    unsigned char *buf;
    FILE *f;
    assert_true(size >= 0);
    buf = malloc((size_t)size + 1);
    assert_non_null(buf);
    f = fopen(path, "rb");
    assert_non_null(f);
    assert_int_equal(fread(buf, 1, (size_t)size, f), (size_t)size);
    fclose(f);
    *n = (size_t)size;
    return buf;
}

static void write_at(const char *path, long long offset, const void *data, size_t n)
{
    FILE *f = fopen(path, "r+b");
    assert_non_null(f);
    assert_int_equal(fseek(f, (long)offset, SEEK_SET), 0);
    assert_int_equal(fwrite(data, 1, n, f), n);
    assert_int_equal(fclose(f), 0);
}

static uint32_t be32(const unsigned char *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | p[3];
}

#define MAX_RECORDS 2048

/* Where the records of an undamaged log are, by their framing alone (the test's own reader, so
 * the bridge's is not checked against itself): offset, length, eventnum of each. */
typedef struct records {
    uint32_t n;
    long long off[MAX_RECORDS], len[MAX_RECORDS];
    int64_t eventnum[MAX_RECORDS];
} records;

static void read_records(const char *path, records *r)
{
    size_t size, pos = 0;
    unsigned char *m = slurp(path, &size);
    memset(r, 0, sizeof *r);
    while (pos < size) {
        assert_true(pos + 28 <= size);
        assert_int_equal(be32(m + pos), 0xEDA1DA01u);
        assert_true(r->n < MAX_RECORDS);
        r->off[r->n] = (long long)pos;
        r->len[r->n] = 28 + (long long)be32(m + pos + 20) + (long long)be32(m + pos + 24);
        r->eventnum[r->n] = (int64_t)(((uint64_t)be32(m + pos + 4) << 32) | be32(m + pos + 8));
        pos += (size_t)r->len[r->n++];
    }
    assert_int_equal(pos, size);
    free(m);
}

/* Everything the bridge publishes on the status channel, message text included (lt_capture
 * keeps only the last text). */
#define MAX_NOTES 64
typedef struct notes {
    int n;
    int32_t code[MAX_NOTES];
    int64_t log_damaged[MAX_NOTES], log_failures[MAX_NOTES];
    char text[MAX_NOTES][256];
} notes;

static void on_note(const lcm_recv_buf_t *rb, const char *ch, const vfslam_status_t *m, void *u)
{
    notes *t = u;
    (void)rb;
    (void)ch;
    if (t->n >= MAX_NOTES) return;
    t->code[t->n] = m->code;
    t->log_damaged[t->n] = m->log_damaged;
    t->log_failures[t->n] = m->log_failures;
    snprintf(t->text[t->n], sizeof t->text[0], "%s", m->message);
    t->n++;
}

/* A recovering bridge (salvage as asked) and what it said at the start: its RECOVERED status
 * and the LOG_DAMAGED ones after it.  The notes subscription is dropped before returning. */
static void recover_noting_fsync(vfb_bridge *b, lt_capture *c, const char *log, int salvage,
                                 int fsync_each, notes *t)
{
    vfb_options o;
    vfslam_status_t_subscription_t *sub;
    options_with_log(&o, log, 1);
    o.log_salvage = salvage;
    o.fsync_each = fsync_each;
    memset(t, 0, sizeof *t);
    lt_open(b, &o, c);
    /* the bridge's start-up statuses wait in memq until handled: this subscriber sees them */
    sub = vfslam_status_t_subscribe(b->lcm, o.ch_status, on_note, t);
    lt_pump(b);
    vfslam_status_t_unsubscribe(b->lcm, sub);
    assert_true(t->n >= 1);
    assert_int_equal(t->code[0], VFSLAM_STATUS_T_RECOVERED);
}

static void recover_noting(vfb_bridge *b, lt_capture *c, const char *log, int salvage, notes *t)
{
    recover_noting_fsync(b, c, log, salvage, 0, t);
}

/* How many of the notes carry code. */
static int count_code(const notes *t, int32_t code)
{
    int k, n = 0;
    for (k = 0; k < t->n; ++k) n += t->code[k] == code;
    return n;
}

/* The messages without the valid inputs whose indexes (0-based, in the order they are logged)
 * are listed, ascending: what an uninterrupted bridge is fed to compare with a recovery that
 * lost exactly those.  Free with free(). */
static lt_msg *without_inputs(const lt_msg *m, uint32_t n, const int64_t *drop, uint32_t ndrop,
                              uint32_t *count)
{
    lt_msg *out = calloc(n + 1, sizeof *out);
    uint32_t k, w = 0, d = 0;
    int64_t input = 0;
    assert_non_null(out);
    for (k = 0; k < n; ++k) {
        if (m[k].kind != KIND_JUNK) {
            int dropped = d < ndrop && drop[d] == input;
            input++;
            if (dropped) {
                d++;
                continue;
            }
        }
        out[w++] = m[k];
    }
    assert_int_equal(d, ndrop); /* every index named was in the stream */
    *count = w;
    return out;
}

/* A clean, logging bridge fed m[0..n): the log the damage cases start from. */
static void write_log(const lt_msg *m, uint32_t n, const char *log, int64_t *inputs)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    uint32_t k;
    unlink(log);
    options_with_log(&o, log, 0);
    lt_open(&b, &o, &c);
    for (k = 0; k < n; ++k) send_msg(&b, &m[k]);
    *inputs = b.c.inputs;
    lt_close(&b, &c);
}

/* The index, among the logged inputs, of a loop closure well inside the stream (the simulator's
 * closures run from an older keyframe to the one just made, both known: losing it loses that
 * edge only, so the graph that survives is the same one less an edge), and its message index. */
static int64_t a_loop_closure(const lt_msg *m, uint32_t n, int64_t after, uint32_t *msg_index)
{
    uint32_t k;
    int64_t input = 0;
    *msg_index = 0;
    for (k = 0; k < n; ++k) {
        if (m[k].kind == KIND_JUNK) continue;
        if (input > after && m[k].kind == VFB_IN_EDGE &&
            m[k].edge.sensor == VFSLAM_EDGE_T_LOOP_CLOSURE) {
            *msg_index = k;
            return input;
        }
        input++;
    }
    fail_msg("the stream has no loop closure after input %lld", (long long)after);
    return -1;
}

/* One byte of the payload of the record at off changed: for an edge, the last byte of dx (a
 * different, still finite value that decodes and would be applied as it is, were it not for the
 * CRC); for the shorter solve requests and fixes, their last byte. */
static void change_a_payload_byte(const char *log, long long off)
{
    unsigned char head[28], byte;
    uint32_t plen;
    long long at;
    FILE *f = fopen(log, "r+b");
    assert_non_null(f);
    assert_int_equal(fseek(f, (long)off, SEEK_SET), 0);
    assert_int_equal(fread(head, 1, 28, f), 28);
    plen = be32(head + 24) - 4;
    at = off + 28 + be32(head + 20) + (plen > 39 ? 8 + 8 + 8 + 8 + 7 : plen - 1);
    assert_int_equal(fseek(f, (long)at, SEEK_SET), 0);
    assert_int_equal(fread(&byte, 1, 1, f), 1);
    byte ^= 0x01;
    assert_int_equal(fseek(f, (long)at, SEEK_SET), 0);
    assert_int_equal(fwrite(&byte, 1, 1, f), 1);
    assert_int_equal(fclose(f), 0);
}

/* Bytes appended after the last valid record: every record survives, the bytes are cut and
 * reported as one damaged span at the old end, the log is its old self again, and the bridge
 * ends exactly as an uninterrupted one. */
static void appended_bytes_are_cut(const void *junk, size_t n_junk)
{
    const char *log = path_in_tmp("appended.log");
    uint32_t n;
    lt_msg *m = stream(&n);
    vfb_bridge b;
    lt_capture c;
    notes t;
    result expect, r;
    int64_t inputs;
    long long good;
    memset(&expect, 0, sizeof expect);
    memset(&r, 0, sizeof r);
    run_uninterrupted(m, n, path_in_tmp("appended-whole.log"), &expect);
    write_log(m, n, log, &inputs);
    good = size_of(log);
    append_bytes(log, junk, n_junk);

    recover_noting(&b, &c, log, 0, &t);
    assert_int_equal(b.c.inputs, inputs); /* every valid record replayed */
    assert_int_equal(b.log.valid_records, inputs);
    assert_int_equal(b.log.damaged_spans, 1);
    assert_int_equal(b.log.tail_bytes, (long long)n_junk);
    assert_int_equal(size_of(log), good); /* cut at the end of the last valid record */
    assert_int_equal(b.c.log_damaged, 1);
    assert_int_equal(t.log_damaged[0], 1);
    {
        char want[96];
        snprintf(want, sizeof want, "damaged tail cut: %lu bytes", (unsigned long)n_junk);
        assert_non_null(strstr(t.text[0], want));
        snprintf(want, sizeof want, "%lu damaged bytes at offset %lld cut", (unsigned long)n_junk,
                 good);
        assert_int_equal(t.n, 2);
        assert_int_equal(t.code[1], VFSLAM_STATUS_T_LOG_DAMAGED);
        assert_non_null(strstr(t.text[1], want));
    }
    finish(&b, &c, &r);
    assert_same_result(&expect, &r);
    lt_close(&b, &c);
    result_free(&r);
    result_free(&expect);
    free(m);
}

static void fill_garbage(unsigned char *buf, size_t n, uint32_t seed)
{
    size_t k;
    for (k = 0; k < n; ++k) { /* a fixed LCG: the same garbage every run */
        seed = seed * 1664525u + 1013904223u;
        buf[k] = (unsigned char)(seed >> 24);
    }
}

static void test_100_bytes_of_garbage_appended_are_cut(void **state)
{
    unsigned char junk[100];
    (void)state;
    fill_garbage(junk, sizeof junk, 100);
    appended_bytes_are_cut(junk, sizeof junk);
}

static void test_512_bytes_of_garbage_appended_are_cut(void **state)
{
    unsigned char junk[512];
    (void)state;
    fill_garbage(junk, sizeof junk, 512);
    appended_bytes_are_cut(junk, sizeof junk);
}

static void test_4096_bytes_of_garbage_appended_are_cut(void **state)
{
    static unsigned char junk[4096];
    (void)state;
    fill_garbage(junk, sizeof junk, 4096);
    appended_bytes_are_cut(junk, sizeof junk);
}

static void test_512_zero_bytes_appended_are_cut(void **state)
{
    static const unsigned char zeros[512];
    (void)state;
    appended_bytes_are_cut(zeros, sizeof zeros);
}

static void test_4096_zero_bytes_appended_are_cut(void **state)
{
    static const unsigned char zeros[4096];
    (void)state;
    appended_bytes_are_cut(zeros, sizeof zeros);
}

/* 1..3 stray bytes after the last record (the start of a sync word: the first bytes of a header
 * a crash cut short): cut at the restart, so the input after it lands right behind the last
 * valid record; a second restart then finds a clean log and loses nothing. */
static void stray_bytes_then_restart_twice(size_t n_stray)
{
    static const unsigned char sync_start[3] = {0xED, 0xA1, 0xDA};
    const char *log = path_in_tmp("stray.log");
    uint32_t n, half, k;
    lt_msg *m = stream(&n);
    vfb_bridge b;
    lt_capture c;
    notes t;
    result expect, r;
    records rec;
    int64_t inputs;
    long long good;
    memset(&expect, 0, sizeof expect);
    memset(&r, 0, sizeof r);
    run_uninterrupted(m, n, path_in_tmp("stray-whole.log"), &expect);
    half = n / 2;
    write_log(m, half, log, &inputs);
    good = size_of(log);
    append_bytes(log, sync_start, n_stray);

    recover_noting(&b, &c, log, 0, &t);
    assert_int_equal(b.c.inputs, inputs);
    assert_int_equal(b.log.damaged_spans, 1);
    assert_int_equal(b.log.tail_bytes, (long long)n_stray);
    assert_int_equal(size_of(log), good);
    assert_int_equal(count_code(&t, VFSLAM_STATUS_T_LOG_DAMAGED), 1);
    for (k = resume_index(m, n, b.c.inputs); k < n; ++k) send_msg(&b, &m[k]);
    lt_close(&b, &c);

    recover_noting(&b, &c, log, 0, &t);
    assert_int_equal(b.log.damaged_spans, 0);
    assert_int_equal(b.c.log_damaged, 0);
    assert_int_equal(count_code(&t, VFSLAM_STATUS_T_LOG_DAMAGED), 0);
    assert_non_null(strstr(t.text[0], "damaged tail cut: 0 bytes"));
    finish(&b, &c, &r);
    assert_same_result(&expect, &r);
    lt_close(&b, &c);
    /* event numbers went on where the first run stopped: 0, 1, ... without a hole */
    read_records(log, &rec);
    for (k = 0; k < rec.n; ++k) assert_int_equal(rec.eventnum[k], k);
    assert_int_equal(rec.n, r.c.inputs);
    result_free(&r);
    result_free(&expect);
    free(m);
}

static void test_1_stray_byte_then_restart_twice(void **state)
{
    (void)state;
    stray_bytes_then_restart_twice(1);
}

static void test_2_stray_bytes_then_restart_twice(void **state)
{
    (void)state;
    stray_bytes_then_restart_twice(2);
}

static void test_3_stray_bytes_then_restart_twice(void **state)
{
    (void)state;
    stray_bytes_then_restart_twice(3);
}

/* A crash in the middle of writing a record: the torn record is cut off, and the log goes on
 * cleanly after it. */
static void test_torn_last_record_is_cut(void **state)
{
    const char *log = path_in_tmp("torn.log");
    uint32_t n, half, k;
    lt_msg *m = stream(&n);
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    notes t;
    result expect, r;
    records rec;
    int64_t inputs;
    (void)state;
    memset(&expect, 0, sizeof expect);
    memset(&r, 0, sizeof r);
    run_uninterrupted(m, n, path_in_tmp("torn-whole.log"), &expect);
    (void)has_gps(&expect); /* checks it when geodetic; the torn-record claim holds without GPS */

    half = n / 2;
    while (m[half].kind != VFB_IN_EDGE) ++half; /* the torn one is an edge */
    write_log(m, half + 1, log, &inputs);
    read_records(log, &rec);
    assert_int_equal(rec.n, inputs);
    /* the last record's first 30 bytes: a header and a bit of the channel */
    assert_int_equal(truncate(log, (off_t)(rec.off[rec.n - 1] + 30)), 0);

    recover_noting(&b, &c, log, 0, &t);
    assert_int_equal(b.c.inputs, inputs - 1);
    assert_int_equal(b.log.damaged_spans, 1);
    assert_int_equal(b.log.tail_bytes, 30);
    assert_non_null(strstr(t.text[0], "damaged tail cut: 30 bytes"));
    assert_int_equal(size_of(log), rec.off[rec.n - 1]); /* back to the last complete record */
    for (k = resume_index(m, n, b.c.inputs); k < n; ++k) send_msg(&b, &m[k]);
    lt_close(&b, &c);

    /* the whole log now replays without a tear, to the uninterrupted state */
    options_with_log(&o, log, 1);
    lt_open(&b, &o, &c);
    lt_pump(&b);
    assert_int_equal(b.log.damaged_spans, 0);
    finish(&b, &c, &r);
    assert_same_result(&expect, &r);
    lt_close(&b, &c);
    result_free(&r);
    result_free(&expect);
    free(m);
}

/* One changed byte inside the last stored edge: the framing is intact, the CRC is not, so the
 * record is cut and reported, never replayed; the bridge ends as one that never got that edge. */
static void test_changed_byte_in_the_last_edge_is_cut(void **state)
{
    const char *log = path_in_tmp("flip-last.log");
    uint32_t n, at, n_expect;
    lt_msg *m = stream(&n), *kept;
    vfb_bridge b;
    lt_capture c;
    notes t;
    result expect, r;
    records rec;
    int64_t inputs, lost;
    (void)state;
    memset(&expect, 0, sizeof expect);
    memset(&r, 0, sizeof r);
    lost = a_loop_closure(m, n, 150, &at);
    write_log(m, at + 1, log, &inputs); /* the loop closure is the last record */
    assert_int_equal(inputs, lost + 1);
    kept = without_inputs(m, at + 1, &lost, 1, &n_expect);
    run_uninterrupted(kept, n_expect, path_in_tmp("flip-last-expect.log"), &expect);
    read_records(log, &rec);
    change_a_payload_byte(log, rec.off[rec.n - 1]);

    recover_noting(&b, &c, log, 0, &t);
    assert_int_equal(b.c.inputs, inputs - 1);
    assert_int_equal(b.log.damaged_spans, 1);
    assert_int_equal(b.log.spans[0].offset, rec.off[rec.n - 1]);
    assert_int_equal(b.log.spans[0].length, rec.len[rec.n - 1]); /* the whole record */
    assert_int_equal(b.log.spans[0].tail, 1);
    assert_int_equal(count_code(&t, VFSLAM_STATUS_T_LOG_DAMAGED), 1);
    assert_int_equal(size_of(log), rec.off[rec.n - 1]);
    finish(&b, &c, &r);
    assert_int_equal(r.edges, expect.edges); /* the edge did not come back, changed or not */
    assert_same_result(&expect, &r);
    lt_close(&b, &c);
    result_free(&r);
    result_free(&expect);
    free(kept);
    free(m);
}

/* A changed channel length: the record no longer frames (its length points anywhere). */
static void smash_the_channel_length(const char *log, long long off)
{
    write_at(log, off + 20, "\x7f\xff\xff\xff", 4);
}

/* Damage mid-file: refused without --log-salvage (the message says where, how much is valid
 * after it, and the flag), nothing changed; with it, every valid record before and after is
 * replayed, the damaged one skipped and reported, the log rewritten without it (the original
 * kept, byte for byte), and the rewritten log recovers again cleanly. */
static void damage_mid_file_needs_salvage(void (*damage)(const char *, long long), int fsync_each)
{
    const char *log = path_in_tmp("mid.log");
    uint32_t n, at, n_expect;
    lt_msg *m = stream(&n), *kept;
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    notes t;
    result expect, r;
    records rec;
    int64_t inputs, lost;
    char err[1024], want[128], original[4200];
    unsigned char *as_damaged, *as_kept;
    size_t n_damaged, n_kept;
    uint32_t k;
    memset(&expect, 0, sizeof expect);
    memset(&r, 0, sizeof r);
    lost = a_loop_closure(m, n, 150, &at);
    write_log(m, n, log, &inputs);
    kept = without_inputs(m, n, &lost, 1, &n_expect);
    run_uninterrupted(kept, n_expect, path_in_tmp("mid-expect.log"), &expect);
    assert_true(expect.c.edges_rejected > 0);
    read_records(log, &rec);
    assert_int_equal(rec.n, inputs);
    damage(log, rec.off[lost]);
    as_damaged = slurp(log, &n_damaged);

    options_with_log(&o, log, 1);
    o.fsync_each = fsync_each;
    assert_int_equal(vfb_bridge_open(&b, &o, err, sizeof err), -1);
    assert_non_null(strstr(err, "damaged mid-file"));
    assert_non_null(strstr(err, "--log-salvage"));
    snprintf(want, sizeof want, "%lld bytes at offset %lld, and %lld valid records after them",
             rec.len[lost], rec.off[lost], (long long)(inputs - lost - 1));
    assert_non_null(strstr(err, want));
    {   /* refused untouched */
        unsigned char *now = slurp(log, &n_kept);
        assert_int_equal(n_kept, n_damaged);
        assert_memory_equal(now, as_damaged, n_damaged);
        free(now);
    }

    recover_noting_fsync(&b, &c, log, 1, fsync_each, &t);
    assert_int_equal(b.c.inputs, inputs - 1);
    assert_int_equal(b.log.damaged_spans, 1);
    assert_int_equal(b.log.spans[0].offset, rec.off[lost]);
    assert_int_equal(b.log.spans[0].length, rec.len[lost]);
    assert_int_equal(b.log.spans[0].tail, 0);
    assert_int_equal(b.log.rewritten, 1);
    assert_int_equal(t.log_damaged[0], 1);
    assert_int_equal(count_code(&t, VFSLAM_STATUS_T_LOG_DAMAGED), 1);
    snprintf(want, sizeof want, "%lld damaged bytes at offset %lld skipped", rec.len[lost],
             rec.off[lost]);
    assert_non_null(strstr(t.text[1], want));
    assert_non_null(strstr(t.text[0], "damaged records skipped: 1 spans"));
    assert_non_null(strstr(t.text[0], "rewritten"));
    snprintf(original, sizeof original, "%s", b.log.original_kept);
    assert_non_null(strstr(original, ".damaged."));
    as_kept = slurp(original, &n_kept); /* the file as found, nothing destroyed */
    assert_int_equal(n_kept, n_damaged);
    assert_memory_equal(as_kept, as_damaged, n_damaged);
    assert_int_equal(size_of(log), (long long)n_damaged - rec.len[lost]);
    finish(&b, &c, &r);
    assert_same_result(&expect, &r);
    lt_close(&b, &c);

    /* the rewritten log: every record valid, the lost one's event number missing, the final
     * request appended after the last with the next number */
    read_records(log, &rec);
    assert_int_equal(rec.n, inputs);
    for (k = 0; k < rec.n; ++k) assert_int_equal(rec.eventnum[k], k < lost ? k : k + 1);
    recover_noting(&b, &c, log, 0, &t);
    assert_int_equal(b.log.damaged_spans, 0);
    assert_int_equal(count_code(&t, VFSLAM_STATUS_T_LOG_DAMAGED), 0);
    assert_same_counters(&b.c, &r.c);
    {
        vfslam_pose_array_t *now = snapshot(b.slam);
        lt_assert_same_poses(now, r.after);
        vfslam_pose_array_t_destroy(now);
    }
    lt_close(&b, &c);
    unlink(original);
    free(as_kept);
    free(as_damaged);
    result_free(&r);
    result_free(&expect);
    free(kept);
    free(m);
}

static void test_damage_mid_file_needs_salvage(void **state)
{
    (void)state;
    damage_mid_file_needs_salvage(smash_the_channel_length, 0);
}

static void test_changed_byte_mid_file_needs_salvage(void **state)
{
    (void)state;
    damage_mid_file_needs_salvage(change_a_payload_byte, 1); /* and --fsync's paths */
}

/* Twenty records damaged mid-file: all counted and skipped; the first sixteen reported one by
 * one (one status each), the rest in the totals. */
static void test_many_damaged_records_are_counted(void **state)
{
    const char *log = path_in_tmp("many.log");
    uint32_t n, n_expect, k;
    lt_msg *m = stream(&n), *kept;
    vfb_bridge b;
    lt_capture c;
    notes t;
    result expect, r;
    records rec;
    int64_t inputs, lost[20];
    long long bytes = 0;
    (void)state;
    memset(&expect, 0, sizeof expect);
    memset(&r, 0, sizeof r);
    write_log(m, n, log, &inputs);
    read_records(log, &rec);
    for (k = 0; k < 20; ++k) {
        lost[k] = 100 + 10 * (int64_t)k; /* any kind of input: odometry too */
        bytes += rec.len[lost[k]];
        change_a_payload_byte(log, rec.off[lost[k]]);
    }
    kept = without_inputs(m, n, lost, 20, &n_expect);
    run_uninterrupted(kept, n_expect, path_in_tmp("many-expect.log"), &expect);

    recover_noting(&b, &c, log, 1, &t);
    assert_int_equal(b.c.inputs, inputs - 20);
    assert_int_equal(b.log.damaged_spans, 20);
    assert_int_equal(b.log.damaged_bytes, bytes);
    assert_int_equal(b.c.log_damaged, 20);
    assert_int_equal(t.log_damaged[0], 20);
    assert_int_equal(count_code(&t, VFSLAM_STATUS_T_LOG_DAMAGED), VFB_LOG_SPANS);
    for (k = 0; k < VFB_LOG_SPANS; ++k) assert_int_equal(b.log.spans[k].offset, rec.off[lost[k]]);
    assert_non_null(strstr(t.text[VFB_LOG_SPANS], "(span 16 of 20)"));
    finish(&b, &c, &r);
    assert_same_result(&expect, &r);
    unlink(b.log.original_kept);
    lt_close(&b, &c);
    result_free(&r);
    result_free(&expect);
    free(kept);
    free(m);
}

static void test_existing_old_format_or_foreign_logs_are_refused(void **state)
{
    const char *log = path_in_tmp("refused.log");
    uint32_t n, k;
    lt_msg *m = stream(&n);
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    char err[1024];
    int64_t inputs;
    (void)state;
    write_log(m, 50, log, &inputs);

    /* an existing log without --recover */
    options_with_log(&o, log, 0);
    assert_int_equal(vfb_bridge_open(&b, &o, err, sizeof err), -1);
    assert_non_null(strstr(err, "--recover"));

    /* a log in the format before the CRC (LCM's own writer, records without it): salvage
     * cannot help, so it is refused with and without it, and left as it is */
    {
        lcm_eventlog_t *l;
        long long size;
        unlink(log);
        l = lcm_eventlog_create(log, "w");
        assert_non_null(l);
        for (k = 0; k < 20; ++k) {
            lcm_eventlog_event_t ev;
            unsigned char data[256];
            int len;
            if (m[k].kind != VFB_IN_EDGE) continue;
            len = vfslam_edge_t_encode(data, 0, 256, &m[k].edge);
            memset(&ev, 0, sizeof ev);
            ev.channel = (char *)"VFSLAM_EDGE";
            ev.channellen = 11;
            ev.data = data;
            ev.datalen = len;
            assert_int_equal(lcm_eventlog_write_event(l, &ev), 0);
        }
        lcm_eventlog_destroy(l);
        size = size_of(log);
        for (k = 0; k < 2; ++k) {
            options_with_log(&o, log, 1);
            o.log_salvage = (int)k;
            assert_int_equal(vfb_bridge_open(&b, &o, err, sizeof err), -1);
            assert_non_null(strstr(err, "predates the record checksum"));
            assert_non_null(strstr(err, "--log-salvage cannot help"));
            assert_int_equal(size_of(log), size);
        }
    }

    /* a file that is no log at all (a wrong --log path): not cut to nothing */
    {
        static const char text[] = "# this is not an event log\nkey = value\n";
        unlink(log);
        append_bytes(log, text, sizeof text - 1);
        options_with_log(&o, log, 1);
        assert_int_equal(vfb_bridge_open(&b, &o, err, sizeof err), -1);
        assert_non_null(strstr(err, "not a vfslam log"));
        assert_int_equal(size_of(log), (long long)sizeof text - 1);
    }

    /* but a log of zeros only (its blocks never reached the disk) is an empty log's tail */
    {
        static const unsigned char zeros[1000];
        unlink(log);
        append_bytes(log, zeros, sizeof zeros);
        options_with_log(&o, log, 1);
        lt_open(&b, &o, &c);
        lt_pump(&b);
        assert_int_equal(b.c.inputs, 0);
        assert_int_equal(b.log.tail_bytes, 1000);
        assert_int_equal(size_of(log), 0);
        lt_close(&b, &c);
    }
    free(m);
}

static void test_recover_without_a_log_starts_empty(void **state)
{
    const char *log = path_in_tmp("fresh.log");
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    vfslam_edge_t e = lt_edge(0, 1, 1.0, 0.0, 0.0);
    (void)state;
    unlink(log);
    options_with_log(&o, log, 1);
    lt_open(&b, &o, &c);
    lt_pump(&b);
    assert_int_equal(c.codes[0], VFSLAM_STATUS_T_RECOVERED);
    assert_int_equal(b.c.inputs, 0);
    assert_int_equal(c.n_poses, 0);
    lt_send_edge(&b, &e);
    lt_close(&b, &c);
    assert_true(size_of(log) > 0);
}

/* No space for the log: the input is dropped, never applied, counted as a log failure (not as
 * rejected: it was never taken), and the status says why. */
static void test_unwritable_log_drops_the_input(void **state)
{
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    vfslam_edge_t e = lt_edge(0, 1, 1.0, 0.0, 0.0);
    (void)state;
    if (size_of("/dev/full") < 0) vt_skip("no /dev/full to make the log unwritable");
    options_with_log(&o, "/dev/full", 0);
    lt_open(&b, &o, &c);
    lt_send_edge(&b, &e);
    assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_LOG_FAILED);
    assert_int_equal(b.c.inputs, 0);
    assert_int_equal(vfslam_node_count(b.slam), 0);
    assert_int_equal(b.c.edges_rejected, 0); /* never taken, so not refused either */
    assert_int_equal(b.c.log_failures, 1);
    assert_int_equal(c.last_status.log_failures, 1);
    lt_close(&b, &c);
}

/* A disk-full episode in the middle of a run (the log's descriptor pointed at /dev/full for ten
 * messages), then a restart: the dropped inputs are in neither state; every counter but
 * log_failures (and messages_malformed) is rebuilt exactly, edges_rejected included, and the
 * recovered handle holds the same poses as the live one. */
static void test_disk_full_episode_then_recover(void **state)
{
    const char *log = path_in_tmp("full.log");
    uint32_t n, k, n_expect, ndrop = 0;
    lt_msg *m = stream(&n), *kept;
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    notes t;
    result expect, live;
    int64_t drop[10], input = 0;
    int full = -1, real_fd = -1;
    vfslam_pose_array_t *now;
    (void)state;
    if (size_of("/dev/full") < 0) vt_skip("no /dev/full to fill the disk");
    memset(&expect, 0, sizeof expect);
    memset(&live, 0, sizeof live);
    for (k = 0; k < n; ++k) { /* the valid inputs among messages 200..209 are lost */
        if (m[k].kind == KIND_JUNK) continue;
        if (k >= 200 && k < 210) drop[ndrop++] = input;
        input++;
    }
    assert_true(ndrop > 0);
    kept = without_inputs(m, n, drop, ndrop, &n_expect);
    run_uninterrupted(kept, n_expect, path_in_tmp("full-expect.log"), &expect);
    assert_true(expect.c.edges_rejected > 0); /* a counter a replay must rebuild, not 0 == 0 */

    unlink(log);
    options_with_log(&o, log, 0);
    lt_open(&b, &o, &c);
    for (k = 0; k < n; ++k) {
        if (k == 200) {
            full = open("/dev/full", O_WRONLY);
            assert_true(full >= 0);
            real_fd = b.log.fd;
            b.log.fd = full;
        }
        if (k == 210) {
            b.log.fd = real_fd;
            close(full);
        }
        send_msg(&b, &m[k]);
        if (k >= 200 && k < 210 && m[k].kind != KIND_JUNK)
            assert_int_equal(lt_last_code(&c), VFSLAM_STATUS_T_LOG_FAILED);
    }
    assert_int_equal(b.c.log_failures, ndrop);
    finish(&b, &c, &live);
    assert_int_equal(c.last_status.log_failures, ndrop);
    assert_same_result(&expect, &live);
    lt_close(&b, &c);

    recover_noting(&b, &c, log, 0, &t);
    assert_int_equal(b.log.damaged_spans, 0); /* the failed writes left nothing behind */
    assert_same_counters(&b.c, &live.c);
    assert_int_equal(b.c.log_failures, 0); /* counted from the process start, as documented */
    assert_int_equal(t.log_failures[0], 0);
    now = snapshot(b.slam);
    lt_assert_same_poses(now, live.after);
    vfslam_pose_array_t_destroy(now);
    assert_int_equal(vfslam_node_count(b.slam), live.nodes);
    assert_int_equal(vfslam_edge_count(b.slam), live.edges);
    assert_int_equal(b.n_pend_edge + b.n_pend_gps, live.pending);
    lt_close(&b, &c);
    result_free(&live);
    result_free(&expect);
    free(kept);
    free(m);
}

/* CRC32C as specified: the catalogue's check value, chaining, and the CRC stored in a record
 * covering eventnum || timestamp || channel || payload (computed here from the bytes). */
static void test_crc32c_and_the_record_format(void **state)
{
    const char *log = path_in_tmp("format.log");
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    vfslam_edge_t e = lt_edge(0, 1, 1.0, 0.0, 0.0);
    unsigned char *f, payload[256];
    size_t size;
    uint32_t crc, chlen, datalen;
    int plen;
    (void)state;
    assert_int_equal(vfb_crc32c(0, "123456789", 9), 0xE3069283u);
    assert_int_equal(vfb_crc32c(vfb_crc32c(0, "1234", 4), "56789", 5), 0xE3069283u);
    assert_int_equal(vfb_crc32c(0, "", 0), 0);

    unlink(log);
    options_with_log(&o, log, 0);
    lt_open(&b, &o, &c);
    lt_send_edge(&b, &e);
    lt_close(&b, &c);
    f = slurp(log, &size);
    plen = vfslam_edge_t_encode(payload, 0, (int)sizeof payload, &e);
    chlen = be32(f + 20);
    datalen = be32(f + 24);
    assert_int_equal(be32(f), 0xEDA1DA01u);
    assert_int_equal(chlen, 11);
    assert_memory_equal(f + 28, "VFSLAM_EDGE", 11);
    assert_int_equal(datalen, (uint32_t)plen + 4);
    assert_memory_equal(f + 28 + 11, payload, (size_t)plen);
    assert_int_equal(size, 28 + chlen + datalen);
    crc = vfb_crc32c(0, f + 4, 16);
    crc = vfb_crc32c(crc, "VFSLAM_EDGE", 11);
    crc = vfb_crc32c(crc, payload, (size_t)plen);
    assert_int_equal(be32(f + 28 + 11 + plen), crc);
    free(f);
}

static int g_events, g_edges_decoded;
static void count_event(const lcm_recv_buf_t *rb, const char *ch, void *u)
{
    vfslam_edge_t e;
    vfb_reason why;
    (void)u;
    g_events++;
    /* the record's data is payload || CRC: without its last 4 bytes it is the edge, exactly */
    if (strcmp(ch, "VFSLAM_EDGE") == 0 && rb->data_size > 4 &&
        vfb_decode_edge(rb->data, rb->data_size - 4, &e, &why) == 0)
        g_edges_decoded++;
}

/* The log is a plain LCM event log: LCM's own file:// provider plays it back. */
static void test_log_reads_with_lcm_file_provider(void **state)
{
    const char *log = path_in_tmp("plain.log");
    char url[600];
    uint32_t n, k, edges = 0;
    lt_msg *m = stream(&n);
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    lcm_t *player;
    int64_t inputs;
    (void)state;
    unlink(log);
    options_with_log(&o, log, 0);
    lt_open(&b, &o, &c);
    for (k = 0; k < 100; ++k) {
        send_msg(&b, &m[k]);
        edges += m[k].kind == VFB_IN_EDGE;
    }
    inputs = b.c.inputs;
    lt_close(&b, &c);
    /* 100 messages with one junk among them (stream() puts it at 42): 99 logged inputs, so an
     * empty log cannot pass as 0 == 0 */
    assert_int_equal(inputs, 99);
    snprintf(url, sizeof url, "file://%s?speed=0", log);
    player = lcm_create(url);
    assert_non_null(player);
    g_events = 0;
    g_edges_decoded = 0;
    lcm_subscribe(player, ".*", count_event, NULL);
    while (lcm_handle_timeout(player, 200) > 0) {}
    lcm_destroy(player);
    assert_int_equal(g_events, inputs);
    assert_int_equal(g_edges_decoded, edges);
    free(m);
}

/* --log-salvage on the command line: only with --recover, which it changes. */
static void test_log_salvage_flag(void **state)
{
    const char *with[] = {"vfslam-lcm-bridge", "--log", "x.log", "--recover", "--log-salvage"};
    const char *without[] = {"vfslam-lcm-bridge", "--log", "x.log", "--log-salvage"};
    vfb_options o;
    FILE *devnull = fopen("/dev/null", "w");
    (void)state;
    assert_non_null(devnull);
    vfb_options_default(&o);
    assert_int_equal(o.log_salvage, 0);
    assert_int_equal(vfb_options_parse(5, (char **)with, &o, devnull), 1);
    assert_int_equal(o.log_salvage, 1);
    vfb_options_default(&o);
    assert_int_equal(vfb_options_parse(4, (char **)without, &o, devnull), 0);
    fclose(devnull);
}

/* One bridge per log: a second one on the same file is refused while the first holds it, and
 * starts once it is gone. */
static void test_a_log_takes_one_bridge(void **state)
{
    const char *log = path_in_tmp("one-bridge.log");
    vfb_bridge a, b;
    vfb_options o;
    lt_capture c;
    char err[512];
    vfslam_edge_t e = lt_edge(0, 1, 1.0, 0.0, 0.0);
    (void)state;
    remove(log);
    options_with_log(&o, log, 1);
    lt_open(&a, &o, &c);
    lt_send_edge(&a, &e);
    o.lcm_url = "memq://";
    assert_int_equal(vfb_bridge_open(&b, &o, err, sizeof err), -1);
    assert_non_null(strstr(err, "in use by another process"));
    lt_close(&a, &c);
    assert_int_equal(vfb_bridge_open(&b, &o, err, sizeof err), 0);
    assert_int_equal(b.c.inputs, 1);
    vfb_bridge_close(&b);
    remove(log);
}

/* Deferred updates (bridge.c): a live run that met its input in bursts put the policy's update
 * off while input waited, and wrote each skip and each late update to the log; a replay makes
 * the same solves at the same points, so its handle ends bit for bit where the live one did
 * (poses, sources, solve count), which it would not if it updated after every input. */
static void test_deferred_updates_replay_to_the_same_state(void **state)
{
    const char *log = path_in_tmp("deferred.log");
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    vfslam_sim_graph g;
    lt_msg *m;
    uint32_t n, k, burst;
    vfslam_pose_array_t *live, *replayed;
    int64_t live_solves, closures = 0;
    (void)state;
    remove(log);
    memset(&g, 0, sizeof g);
    m = lt_city_stream(600, 23, 0, 0, &n, &g);
    vfslam_sim_free(&g);
    options_with_log(&o, log, 0);
    o.config.policy = VFSLAM_POLICY_LOOP_CLOSURE;
    o.defer_update_ms = 60000.0; /* only an empty queue pays the owed update */
    lt_open(&b, &o, &c);
    for (k = 0; k < n; k += burst) {
        uint32_t j;
        burst = 1 + (k * 7919u) % 40u; /* bursts of 1..40 messages queued before handling */
        for (j = k; j < n && j < k + burst; ++j) {
            closures += m[j].edge.sensor == VFSLAM_EDGE_T_LOOP_CLOSURE;
            if (m[j].kind == VFB_IN_EDGE) vfslam_edge_t_publish(b.lcm, b.opt.ch_edge, &m[j].edge);
        }
        lt_pump(&b);
        vfb_bridge_poll(&b, 0); /* the queue is empty: the owed update is made */
        lt_pump(&b);
    }
    live_solves = b.c.solves;
    assert_true(live_solves > 0);
    assert_true(live_solves < closures); /* bursts shared solves: updates were put off */
    live = snapshot(b.slam);
    lt_close(&b, &c);

    options_with_log(&o, log, 1);
    o.config.policy = VFSLAM_POLICY_LOOP_CLOSURE;
    o.defer_update_ms = 60000.0;
    lt_open(&b, &o, &c);
    assert_int_equal(b.c.solves, live_solves);
    replayed = snapshot(b.slam);
    lt_assert_same_poses(live, replayed);
    lt_close(&b, &c);
    vfslam_pose_array_t_destroy(live);
    vfslam_pose_array_t_destroy(replayed);
    free(m);
    remove(log);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc32c_and_the_record_format),
        cmocka_unit_test(test_sigkill_anywhere_then_recover),
        cmocka_unit_test(test_100_bytes_of_garbage_appended_are_cut),
        cmocka_unit_test(test_512_bytes_of_garbage_appended_are_cut),
        cmocka_unit_test(test_4096_bytes_of_garbage_appended_are_cut),
        cmocka_unit_test(test_512_zero_bytes_appended_are_cut),
        cmocka_unit_test(test_4096_zero_bytes_appended_are_cut),
        cmocka_unit_test(test_1_stray_byte_then_restart_twice),
        cmocka_unit_test(test_2_stray_bytes_then_restart_twice),
        cmocka_unit_test(test_3_stray_bytes_then_restart_twice),
        cmocka_unit_test(test_torn_last_record_is_cut),
        cmocka_unit_test(test_changed_byte_in_the_last_edge_is_cut),
        cmocka_unit_test(test_damage_mid_file_needs_salvage),
        cmocka_unit_test(test_changed_byte_mid_file_needs_salvage),
        cmocka_unit_test(test_many_damaged_records_are_counted),
        cmocka_unit_test(test_existing_old_format_or_foreign_logs_are_refused),
        cmocka_unit_test(test_recover_without_a_log_starts_empty),
        cmocka_unit_test(test_unwritable_log_drops_the_input),
        cmocka_unit_test(test_disk_full_episode_then_recover),
        cmocka_unit_test(test_log_reads_with_lcm_file_provider),
        cmocka_unit_test(test_log_salvage_flag),
        cmocka_unit_test(test_deferred_updates_replay_to_the_same_state),
        cmocka_unit_test(test_a_log_takes_one_bridge),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
