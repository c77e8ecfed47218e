/*
 * The write-ahead log and --recover (bridge/eventlog.c): a bridge killed with SIGKILL at any
 * point, even between logging an input and applying it, recovers from its log and ends with the
 * same poses, bit for bit, as a bridge that was never interrupted; a torn last event is cut off;
 * a damaged log, or an existing log without --recover, is refused; a log that cannot be written
 * means the input is dropped, not applied; LCM's own file:// provider reads the log.
 */
#define _POSIX_C_SOURCE 200809L /* fork, kill, waitpid */

#include "lcm_test_support.h"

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
    vfslam_limits lim = {2, 1, 1};
    vfslam_t *s;
    if (vfslam_required_bytes(&lim) > sizeof buf) return 0;
    if (vfslam_init(buf, sizeof buf, &lim, NULL, &s) != VFSLAM_OK) return 0;
    vfslam_add_keyframe(s, 1, 0.0);
    return vfslam_add_gps(s, 1, 48.0, 2.0, 1.0) == VFSLAM_OK;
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
}

static void assert_same_result(const result *a, const result *b)
{
    assert_int_equal(a->nodes, b->nodes);
    assert_int_equal(a->edges, b->edges);
    assert_int_equal(a->gps, b->gps);
    assert_int_equal(a->pending, b->pending);
    assert_int_equal(a->c.edges_accepted, b->c.edges_accepted);
    assert_int_equal(a->c.edges_rejected, b->c.edges_rejected);
    assert_int_equal(a->c.gps_accepted, b->c.gps_accepted);
    assert_int_equal(a->c.inputs, b->c.inputs);
    assert_int_equal(a->c.solves, b->c.solves);
    lt_assert_same_poses(a->policy, b->policy);
    lt_assert_same_poses(a->final, b->final);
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

/* A crash in the middle of writing an event: the torn tail is dropped and cut off, and the log
 * goes on cleanly after it. */
static void test_torn_tail_is_cut(void **state)
{
    const char *log = path_in_tmp("torn.log");
    const char *one = path_in_tmp("one.log");
    uint32_t n, half, k;
    lt_msg *m = stream(&n);
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    result expect, r;
    long long good;
    unsigned char ev_bytes[512];
    FILE *f;
    size_t ev_len;
    (void)state;
    memset(&expect, 0, sizeof expect);
    memset(&r, 0, sizeof r);
    run_uninterrupted(m, n, path_in_tmp("whole2.log"), &expect);
    (void)has_gps(&expect); /* checks it when geodetic; the torn-tail claim holds without GPS */

    half = n / 2;
    unlink(log);
    options_with_log(&o, log, 0);
    lt_open(&b, &o, &c);
    for (k = 0; k < half; ++k) send_msg(&b, &m[k]);
    lt_close(&b, &c); /* a clean stop */
    good = size_of(log);
    assert_true(good > 0);

    { /* the first 30 bytes of one more event */
        lcm_eventlog_t *l;
        lcm_eventlog_event_t ev;
        unsigned char data[256];
        int len = vfslam_edge_t_encode(data, 0, 256, &m[half].edge);
        unlink(one);
        l = lcm_eventlog_create(one, "w");
        assert_non_null(l);
        memset(&ev, 0, sizeof ev);
        ev.channel = (char *)"VFSLAM_EDGE";
        ev.channellen = 11;
        ev.data = data;
        ev.datalen = len;
        assert_int_equal(lcm_eventlog_write_event(l, &ev), 0);
        lcm_eventlog_destroy(l);
        f = fopen(one, "rb");
        ev_len = fread(ev_bytes, 1, sizeof ev_bytes, f);
        fclose(f);
        assert_true(ev_len > 30);
        append_bytes(log, ev_bytes, 30);
    }

    options_with_log(&o, log, 1);
    lt_open(&b, &o, &c);
    lt_pump(&b);
    assert_int_equal(c.codes[0], VFSLAM_STATUS_T_RECOVERED);
    assert_non_null(strstr(c.last_message, "30 bytes"));
    assert_int_equal(size_of(log), good); /* cut back to the last complete event */
    for (k = resume_index(m, n, b.c.inputs); k < n; ++k) send_msg(&b, &m[k]);
    lt_close(&b, &c);

    /* the whole log now replays without a tear, to the uninterrupted state */
    lt_open(&b, &o, &c);
    lt_pump(&b);
    assert_non_null(strstr(c.last_message, "torn tail dropped: 0 bytes"));
    finish(&b, &c, &r);
    assert_same_result(&expect, &r);
    lt_close(&b, &c);
    result_free(&r);
    result_free(&expect);
    free(m);
}

static void test_damaged_or_existing_logs_are_refused(void **state)
{
    const char *log = path_in_tmp("damaged.log");
    uint32_t n, k;
    lt_msg *m = stream(&n);
    vfb_bridge b;
    vfb_options o;
    lt_capture c;
    char err[512];
    FILE *f;
    unsigned char head[28];
    int32_t chlen, datalen;
    (void)state;
    unlink(log);
    options_with_log(&o, log, 0);
    lt_open(&b, &o, &c);
    for (k = 0; k < 50; ++k) send_msg(&b, &m[k]);
    lt_close(&b, &c);

    /* an existing log without --recover */
    options_with_log(&o, log, 0);
    assert_int_equal(vfb_bridge_open(&b, &o, err, sizeof err), -1);
    assert_non_null(strstr(err, "--recover"));

    /* damage the second event's channel length: the rest of the log cannot be trusted */
    f = fopen(log, "r+b");
    assert_non_null(f);
    assert_int_equal(fread(head, 1, 28, f), 28);
    chlen = (int32_t)(((uint32_t)head[20] << 24) | ((uint32_t)head[21] << 16) |
                      ((uint32_t)head[22] << 8) | head[23]);
    datalen = (int32_t)(((uint32_t)head[24] << 24) | ((uint32_t)head[25] << 16) |
                        ((uint32_t)head[26] << 8) | head[27]);
    assert_int_equal(fseek(f, 28 + chlen + datalen + 20, SEEK_SET), 0);
    assert_int_equal(fwrite("\x7f\xff\xff\xff", 1, 4, f), 4);
    fclose(f);
    options_with_log(&o, log, 1);
    assert_int_equal(vfb_bridge_open(&b, &o, err, sizeof err), -1);
    assert_non_null(strstr(err, "damaged"));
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

/* No space for the log: the input is dropped, never applied, and the status says why. */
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
    lt_close(&b, &c);
}

static int g_events;
static void count_event(const lcm_recv_buf_t *rb, const char *ch, void *u)
{
    (void)rb;
    (void)ch;
    (void)u;
    g_events++;
}

/* The log is a plain LCM event log: LCM's own file:// provider plays it back. */
static void test_log_reads_with_lcm_file_provider(void **state)
{
    const char *log = path_in_tmp("plain.log");
    char url[600];
    uint32_t n, k;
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
    for (k = 0; k < 100; ++k) send_msg(&b, &m[k]);
    inputs = b.c.inputs;
    lt_close(&b, &c);
    /* 100 messages with one junk among them (stream() puts it at 42): 99 logged inputs, so an
     * empty log cannot pass as 0 == 0 */
    assert_int_equal(inputs, 99);
    snprintf(url, sizeof url, "file://%s?speed=0", log);
    player = lcm_create(url);
    assert_non_null(player);
    g_events = 0;
    lcm_subscribe(player, ".*", count_event, NULL);
    while (lcm_handle_timeout(player, 200) > 0) {}
    lcm_destroy(player);
    assert_int_equal(g_events, inputs);
    free(m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sigkill_anywhere_then_recover),
        cmocka_unit_test(test_torn_tail_is_cut),
        cmocka_unit_test(test_damaged_or_existing_logs_are_refused),
        cmocka_unit_test(test_recover_without_a_log_starts_empty),
        cmocka_unit_test(test_unwritable_log_drops_the_input),
        cmocka_unit_test(test_log_reads_with_lcm_file_provider),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
