/*
 * Thread safety as vfslam.h states it: distinct handles in distinct arenas are independent.  Two
 * handles, each solving its own simulated city (a few hundred keyframes with loop closures and
 * false ones, so §6, the polish and the certificate all run), on two threads at the same time,
 * several rounds; every result must equal bit for bit the same solve run alone first.
 *
 * Built by tests/threads.cmake with the library's sources into one executable under
 * -fsanitize=thread (ctest: threads_tsan, TSAN_OPTIONS=halt_on_error=1), so a data race anywhere in
 * the library fails the test even when the results happen to agree.  Plain C and pthreads, no
 * cmocka: an assertion must not longjmp across threads.
 */
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bitwise.h"
#include "vfslam/sim.h"
#include "vfslam/vfslam.h"

#define HANDLES 2
#define ROUNDS 4

/* everything a solve commits, as the public API shows it */
typedef struct result {
    uint32_t n, m;
    vfslam_pose *pose;
    vfslam_edge_status *status;
    double chi2;
    vfslam_certificate certificate;
    int rc;
    char error[256];
} result;

typedef struct job {
    const vfslam_sim_graph *graph;
    vfslam_config config;
    result out;
} job;

static void result_free(result *r)
{
    free(r->pose);
    free(r->status);
    memset(r, 0, sizeof *r);
}

/* Lay a handle out in an arena of its own, feed the graph, solve, read everything back.  Runs on
 * any thread; touches nothing but the job and the heap. */
static void *run_job(void *arg)
{
    job *J = arg;
    result *r = &J->out;
    vfslam_limits lim = vfslam_sim_limits(J->graph);
    size_t bytes = vfslam_required_bytes(&lim);
    void *arena = malloc(bytes);
    vfslam_t *slam = NULL;
    vfslam_solve_stats st;
    uint32_t k;

    memset(r, 0, sizeof *r);
    r->rc = arena ? vfslam_init(arena, bytes, &lim, &J->config, &slam) : VFSLAM_ERR_OUT_OF_MEMORY;
    if (r->rc == VFSLAM_OK) r->rc = vfslam_sim_feed(J->graph, slam, 0);
    if (r->rc == VFSLAM_OK) r->rc = vfslam_solve(slam, &st);
    if (r->rc == VFSLAM_OK) {
        r->n = vfslam_node_count(slam);
        r->m = vfslam_edge_count(slam);
        r->pose = malloc(sizeof *r->pose * r->n);
        r->status = malloc(sizeof *r->status * r->m);
        if (!r->pose || !r->status) r->rc = VFSLAM_ERR_OUT_OF_MEMORY;
        for (k = 0; r->rc == VFSLAM_OK && k < r->n; ++k)
            r->rc = vfslam_get_pose(slam, J->graph->ids[k], &r->pose[k], NULL);
        for (k = 0; r->rc == VFSLAM_OK && k < r->m; ++k) r->rc = vfslam_get_edge_status(slam, k, &r->status[k]);
        if (r->rc == VFSLAM_OK) r->rc = vfslam_chi2(slam, &r->chi2);
        if (r->rc == VFSLAM_OK) r->rc = vfslam_get_certificate(slam, &r->certificate);
    }
    if (r->rc != VFSLAM_OK)
        snprintf(r->error, sizeof r->error, "%s", slam ? vfslam_last_error(slam) : vfslam_strerror(r->rc));
    free(arena); /* the handle lives in it */
    return NULL;
}

static int same_result(const result *a, const result *b)
{
    uint32_t k;
    if (a->rc != b->rc || a->n != b->n || a->m != b->m || !vt_same_bits(a->chi2, b->chi2)) return 0;
    /* the certificate's numbers (its times are wall clock) */
    if (a->certificate.verdict != b->certificate.verdict ||
        !vt_same_bits(a->certificate.objective, b->certificate.objective) ||
        !vt_same_bits(a->certificate.lower_bound, b->certificate.lower_bound) ||
        !vt_same_bits(a->certificate.lambda_min, b->certificate.lambda_min) ||
        !vt_same_bits(a->certificate.eta, b->certificate.eta) ||
        a->certificate.refine_iterations != b->certificate.refine_iterations)
        return 0;
    for (k = 0; k < a->n; ++k)
        if (!vt_same_pose(&a->pose[k], &b->pose[k])) return 0;
    for (k = 0; k < a->m; ++k)
        if (!vt_same_status(&a->status[k], &b->status[k])) return 0;
    return 1;
}

int main(void)
{
    vfslam_sim_graph graph[HANDLES];
    result alone[HANDLES];
    job jobs[HANDLES];
    int h, round, failures = 0;

    for (h = 0; h < HANDLES; ++h) {
        vfslam_sim_config sc;
        vfslam_sim_config_default(&sc);
        sc.seed = 17 + (uint64_t)h;
        sc.keyframes = h == 0 ? 300 : 360;
        sc.grid_blocks = 4;
        sc.loop_probability = 0.5;
        sc.false_loop_fraction = 0.1;
        if (vfslam_sim_generate(&sc, &graph[h]) != VFSLAM_OK) {
            fprintf(stderr, "FAIL: cannot simulate graph %d\n", h);
            return 1;
        }
        memset(&jobs[h], 0, sizeof jobs[h]);
        jobs[h].graph = &graph[h];
        vfslam_config_default(&jobs[h].config);
        /* the two handles run different paths of the library at once */
        jobs[h].config.method = VFSLAM_METHOD_FULL;
        jobs[h].config.linear_solver = h == 0 ? VFSLAM_LINEAR_CHOLESKY : VFSLAM_LINEAR_QR;
        jobs[h].config.certify = VFSLAM_CERTIFY_CHECK;
        /* one thread at a time first: the reference */
        run_job(&jobs[h]);
        alone[h] = jobs[h].out;
        if (alone[h].rc != VFSLAM_OK) {
            fprintf(stderr, "FAIL: handle %d alone: %s\n", h, alone[h].error);
            return 1;
        }
        printf("handle %d: %u keyframes, %u edges, chi2 %.6f, certificate %d\n", h, alone[h].n,
               alone[h].m, alone[h].chi2, (int)alone[h].certificate.verdict);
        memset(&jobs[h].out, 0, sizeof jobs[h].out);
    }
    for (round = 0; round < ROUNDS; ++round) {
        pthread_t thread[HANDLES];
        for (h = 0; h < HANDLES; ++h)
            if (pthread_create(&thread[h], NULL, run_job, &jobs[h]) != 0) {
                fprintf(stderr, "FAIL: pthread_create\n");
                return 1;
            }
        for (h = 0; h < HANDLES; ++h) pthread_join(thread[h], NULL);
        for (h = 0; h < HANDLES; ++h) {
            if (!same_result(&jobs[h].out, &alone[h])) {
                fprintf(stderr, "FAIL: round %d, handle %d: %s, not the single-threaded result\n", round, h,
                        jobs[h].out.rc == VFSLAM_OK ? "solved" : jobs[h].out.error);
                ++failures;
            }
            result_free(&jobs[h].out);
        }
    }
    for (h = 0; h < HANDLES; ++h) {
        result_free(&alone[h]);
        vfslam_sim_free(&graph[h]);
    }
    if (failures) return 1;
    printf("%d rounds of %d handles on %d threads: every result bit for bit the single-threaded one\n",
           ROUNDS, HANDLES, HANDLES);
    return 0;
}
