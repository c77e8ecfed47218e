/*
 * vfslam-outlier-bench: §6 outlier removal on a simulated city, scored from the C API against the
 * simulator's truth of which edges are false (vfslam-sim's g2o output does not carry it).
 *
 *   vfslam-outlier-bench [--keyframes N] [--seed S] [--false-loops F] [--noise-free]
 *                        [--blocks B] [--sigma-xy S] [--sigma-theta S] [--loop-prob P]
 *                        [--false-out FILE] [--clean-out FILE] [--quiet]
 *
 * Generates the graph vfslam-sim would write for the same options, then solves it three ways:
 * REJECT (the default config), KEEP, and KEEP on the clean graph (the false closures left out:
 * the reference optimum).  Prints one JSON line: counts, how many false and true closures were
 * rejected (and by which test), ATE against the ground truth (position RMSE after the best rigid
 * 2-D alignment, as bench/peers.py computes it) and times.  --false-out writes the false edges as
 * "from_id to_id" lines (the scoring input of bench/outliers.py); --clean-out the clean graph as
 * g2o.  A bench tool: it allocates on the heap.
 */
#define _POSIX_C_SOURCE 200809L

#include "vfslam/sim.h"
#include "vfslam/vfslam.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec * 1e-6;
}

/* Position RMSE of the solved poses against truth after the best rigid 2-D motion (Kabsch). */
static double ate(const vfslam_t *slam, const vfslam_sim_graph *g)
{
    double ca[2] = {0, 0}, cb[2] = {0, 0}, h00 = 0, h01 = 0, h10 = 0, h11 = 0, th, c, s, sum = 0;
    uint32_t k, n = g->node_count;
    vfslam_pose *est = malloc(sizeof *est * n);
    if (!est) return NAN;
    for (k = 0; k < n; ++k) {
        if (vfslam_get_pose(slam, g->ids[k], &est[k], NULL) != VFSLAM_OK) {
            free(est);
            return NAN;
        }
        ca[0] += est[k].x; ca[1] += est[k].y;
        cb[0] += g->truth[k].x; cb[1] += g->truth[k].y;
    }
    ca[0] /= n; ca[1] /= n; cb[0] /= n; cb[1] /= n;
    for (k = 0; k < n; ++k) {
        double ax = est[k].x - ca[0], ay = est[k].y - ca[1];
        double bx = g->truth[k].x - cb[0], by = g->truth[k].y - cb[1];
        h00 += ax * bx; h01 += ax * by; h10 += ay * bx; h11 += ay * by;
    }
    /* the rotation maximising sum b . R a */
    th = atan2(h01 - h10, h00 + h11);
    c = cos(th); s = sin(th);
    for (k = 0; k < n; ++k) {
        double ax = est[k].x - ca[0], ay = est[k].y - ca[1];
        double rx = c * ax - s * ay + cb[0], ry = s * ax + c * ay + cb[1];
        double dx = rx - g->truth[k].x, dy = ry - g->truth[k].y;
        sum += dx * dx + dy * dy;
    }
    free(est);
    return sqrt(sum / n);
}

typedef struct run {
    vfslam_t *slam;
    void *arena;
    vfslam_solve_stats st;
    double ms;
    int rc;
} run;

static void solve(const vfslam_sim_graph *g, vfslam_outlier_mode mode, run *r)
{
    vfslam_limits lim = vfslam_sim_limits(g);
    vfslam_config cfg;
    size_t bytes = vfslam_required_bytes(&lim);
    double t0;
    int rep;
    memset(r, 0, sizeof *r);
    vfslam_config_default(&cfg);
    cfg.outliers = mode;
    r->arena = malloc(bytes);
    if (!r->arena || vfslam_init(r->arena, bytes, &lim, &cfg, &r->slam) != VFSLAM_OK ||
        vfslam_sim_feed(g, r->slam, 0) != VFSLAM_OK) {
        r->rc = -1;
        return;
    }
    /* the best of three solves: the first touches the arena's pages */
    for (rep = 0; rep < 3; ++rep) {
        vfslam_solve_stats st;
        double ms;
        t0 = now_ms();
        r->rc = vfslam_solve(r->slam, &st);
        ms = now_ms() - t0;
        if (r->rc != VFSLAM_OK) break;
        if (rep == 0 || ms < r->ms) {
            r->ms = ms;
            r->st = st;
        }
    }
    if (r->rc != VFSLAM_OK)
        fprintf(stderr, "vfslam-outlier-bench: solve (%s): %s\n", mode == VFSLAM_OUTLIERS_KEEP ? "keep" : "reject", vfslam_last_error(r->slam));
}

static int parse_args(int argc, char **argv, vfslam_sim_config *c, const char **false_out,
                      const char **clean_out, int *quiet)
{
    int i;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "--noise-free") == 0) { c->noise_free = 1; continue; }
        if (strcmp(a, "--quiet") == 0) { *quiet = 1; continue; }
        if (!v) return 0;
        if (strcmp(a, "--keyframes") == 0) c->keyframes = (uint32_t)strtoul(v, NULL, 10);
        else if (strcmp(a, "--seed") == 0) c->seed = strtoull(v, NULL, 10);
        else if (strcmp(a, "--false-loops") == 0) c->false_loop_fraction = strtod(v, NULL);
        else if (strcmp(a, "--blocks") == 0) c->grid_blocks = (uint32_t)strtoul(v, NULL, 10);
        else if (strcmp(a, "--sigma-xy") == 0) c->sigma_xy_m = strtod(v, NULL);
        else if (strcmp(a, "--sigma-theta") == 0) c->sigma_theta_rad = strtod(v, NULL);
        else if (strcmp(a, "--loop-prob") == 0) c->loop_probability = strtod(v, NULL);
        else if (strcmp(a, "--false-out") == 0) *false_out = v;
        else if (strcmp(a, "--clean-out") == 0) *clean_out = v;
        else return 0;
        ++i;
    }
    return 1;
}

int main(int argc, char **argv)
{
    vfslam_sim_config sc;
    vfslam_sim_graph g, clean;
    const char *false_out = NULL, *clean_out = NULL;
    uint32_t k, n_false = 0, n_true = 0, rej_false = 0, rej_true = 0, cyc_false = 0, cyc_true = 0,
             chi_false = 0, chi_true = 0, readm = 0, m_clean = 0;
    int quiet = 0;
    run rej, keep, ref;

    vfslam_sim_config_default(&sc);
    if (!parse_args(argc, argv, &sc, &false_out, &clean_out, &quiet)) {
        fprintf(stderr, "usage: vfslam-outlier-bench [--keyframes N] [--seed S] [--false-loops F] "
                        "[--noise-free] [--blocks B] [--sigma-xy S] [--sigma-theta S] [--loop-prob P] "
                        "[--false-out FILE] [--clean-out FILE] [--quiet]\n");
        return 2;
    }
    if (vfslam_sim_generate(&sc, &g) != VFSLAM_OK) {
        fprintf(stderr, "vfslam-outlier-bench: cannot generate\n");
        return 1;
    }
    /* the clean graph: the same edges without the false closures */
    clean = g;
    clean.edges = malloc(sizeof *clean.edges * (g.edge_count + 1));
    clean.edge_is_false = calloc(g.edge_count + 1, 1);
    if (!clean.edges || !clean.edge_is_false) return 1;
    for (k = 0; k < g.edge_count; ++k)
        if (!g.edge_is_false[k]) clean.edges[m_clean++] = g.edges[k];
    clean.edge_count = m_clean;
    clean.gps_count = 0;

    if (false_out) {
        FILE *f = fopen(false_out, "w");
        if (!f) { perror(false_out); return 1; }
        for (k = 0; k < g.edge_count; ++k)
            if (g.edge_is_false[k])
                fprintf(f, "%lld %lld\n", (long long)g.edges[k].from_id, (long long)g.edges[k].to_id);
        fclose(f);
    }
    if (clean_out && vfslam_sim_write_g2o(&clean, clean_out) != VFSLAM_OK) {
        fprintf(stderr, "vfslam-outlier-bench: cannot write %s\n", clean_out);
        return 1;
    }

    solve(&g, VFSLAM_OUTLIERS_REJECT, &rej);
    solve(&g, VFSLAM_OUTLIERS_KEEP, &keep);
    solve(&clean, VFSLAM_OUTLIERS_KEEP, &ref);
    if (rej.rc != VFSLAM_OK || ref.rc != VFSLAM_OK) return 1;

    for (k = 0; k < g.edge_count; ++k) {
        vfslam_edge_status es;
        int closure = g.edges[k].sensor == VFSLAM_SENSOR_LOOP_CLOSURE;
        int rejected;
        vfslam_get_edge_status(rej.slam, k, &es);
        rejected = es.verdict == VFSLAM_VERDICT_REJECTED_CYCLE || es.verdict == VFSLAM_VERDICT_REJECTED_CHI2;
        if (es.verdict == VFSLAM_VERDICT_READMITTED) ++readm;
        if (g.edge_is_false[k]) {
            ++n_false;
            rej_false += (uint32_t)rejected;
            cyc_false += es.verdict == VFSLAM_VERDICT_REJECTED_CYCLE;
            chi_false += es.verdict == VFSLAM_VERDICT_REJECTED_CHI2;
            if (es.verdict != VFSLAM_VERDICT_REJECTED_CYCLE && !quiet)
                fprintf(stderr, "false closure %lld-%lld not rejected by the cycle test (%u of %u "
                        "paths disagree): %s\n", (long long)g.edges[k].from_id,
                        (long long)g.edges[k].to_id, es.paths_disagreeing, es.paths, es.reason);
        } else if (closure) {
            ++n_true;
            rej_true += (uint32_t)rejected;
            cyc_true += es.verdict == VFSLAM_VERDICT_REJECTED_CYCLE;
            chi_true += es.verdict == VFSLAM_VERDICT_REJECTED_CHI2;
            if (rejected && !quiet)
                fprintf(stderr, "rejected true %lld-%lld: %s\n", (long long)g.edges[k].from_id,
                        (long long)g.edges[k].to_id, es.reason);
        }
    }
    printf("{\"keyframes\":%u,\"seed\":%llu,\"false_fraction\":%g,\"edges\":%u,\"true_closures\":%u,"
           "\"false_closures\":%u,\"rejected_false\":%u,\"rejected_true\":%u,\"cycle_false\":%u,"
           "\"cycle_true\":%u,\"chi2_false\":%u,\"chi2_true\":%u,\"readmitted\":%u,"
           "\"ate_reject\":%.6g,\"ate_keep\":%.6g,\"ate_clean\":%.6g,\"ms_reject\":%.4g,"
           "\"ms_outliers\":%.4g,\"ms_keep\":%.4g,\"ms_clean\":%.4g}\n",
           g.node_count, (unsigned long long)sc.seed, sc.false_loop_fraction, g.edge_count, n_true,
           n_false, rej_false, rej_true, cyc_false, cyc_true, chi_false, chi_true, readm,
           ate(rej.slam, &g), keep.rc == VFSLAM_OK ? ate(keep.slam, &g) : NAN, ate(ref.slam, &g),
           rej.ms, rej.st.ms_outliers, keep.ms, ref.ms);
    free(rej.arena);
    free(keep.arena);
    free(ref.arena);
    free(clean.edges);
    free(clean.edge_is_false);
    vfslam_sim_free(&g);
    return 0;
}
