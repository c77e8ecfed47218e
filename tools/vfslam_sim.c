/*
 * vfslam-sim: write a simulated city-grid pose graph (include/vfslam/sim.h) as g2o, optionally
 * its ground truth, and print one JSON line saying what was generated.
 */
#include "vfslam/sim.h"

#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void usage(FILE *out)
{
    fprintf(out,
            "usage: vfslam-sim [options] -o OUT.g2o [--truth TRUTH.txt]\n"
            "  --keyframes N     keyframes (default 1000)\n"
            "  --seed S          random seed (default 1)\n"
            "  --blocks B        city of B x B blocks (default 10)\n"
            "  --block-m M       block edge in metres (default 10)\n"
            "  --sigma-xy S      odometry translation noise, m (default 0.05)\n"
            "  --sigma-theta S   odometry heading noise, rad (default 0.01)\n"
            "  --loop-prob P     chance a revisit yields a loop closure (default 0.3)\n"
            "  --gps-every K     a GPS fix every K keyframes, 0 = none (default 0)\n"
            "  --gps-sigma S     GPS noise, m (default 1.5)\n"
            "  --false-loops F   false closures as a fraction of true ones (default 0)\n"
            "  --noise-free      exact measurements\n"
            "  -o OUT.g2o        output graph (EDGE_SE2, GPS_FIX or GPS_LOCAL lines)\n"
            "  --truth FILE      ground truth as 'id x y theta' lines\n");
}

static int parse_u64(const char *s, uint64_t *out)
{
    char *end;
    unsigned long long v;
    if (s == NULL || *s == '\0' || *s == '-')
        return 0;
    errno = 0;
    v = strtoull(s, &end, 10);
    if (*end != '\0' || errno == ERANGE)
        return 0;
    *out = (uint64_t)v;
    return 1;
}

static int parse_u32(const char *s, uint32_t *out)
{
    uint64_t v;
    if (!parse_u64(s, &v) || v > UINT32_MAX)
        return 0;
    *out = (uint32_t)v;
    return 1;
}

static int parse_real(const char *s, double *out)
{
    char *end;
    double v;
    if (s == NULL || *s == '\0')
        return 0;
    errno = 0;
    v = strtod(s, &end);
    if (*end != '\0' || errno == ERANGE || !isfinite(v))
        return 0;
    *out = v;
    return 1;
}

/* Options into `c`, output paths into *out / *truth; 0 on a bad command line. */
static int parse_args(int argc, char **argv, vfslam_sim_config *c, const char **out,
                      const char **truth)
{
    int i;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int ok;
        if (strcmp(a, "--noise-free") == 0) {
            c->noise_free = 1;
            continue;
        }
        if (strcmp(a, "-o") == 0) {
            ok = v != NULL;
            *out = v;
        } else if (strcmp(a, "--truth") == 0) {
            ok = v != NULL;
            *truth = v;
        } else if (strcmp(a, "--keyframes") == 0)
            ok = parse_u32(v, &c->keyframes);
        else if (strcmp(a, "--seed") == 0)
            ok = parse_u64(v, &c->seed);
        else if (strcmp(a, "--blocks") == 0)
            ok = parse_u32(v, &c->grid_blocks);
        else if (strcmp(a, "--block-m") == 0)
            ok = parse_real(v, &c->block_m);
        else if (strcmp(a, "--sigma-xy") == 0)
            ok = parse_real(v, &c->sigma_xy_m);
        else if (strcmp(a, "--sigma-theta") == 0)
            ok = parse_real(v, &c->sigma_theta_rad);
        else if (strcmp(a, "--loop-prob") == 0)
            ok = parse_real(v, &c->loop_probability);
        else if (strcmp(a, "--gps-every") == 0)
            ok = parse_u32(v, &c->gps_every);
        else if (strcmp(a, "--gps-sigma") == 0)
            ok = parse_real(v, &c->gps_sigma_m);
        else if (strcmp(a, "--false-loops") == 0)
            ok = parse_real(v, &c->false_loop_fraction);
        else {
            fprintf(stderr, "vfslam-sim: unknown option '%s'\n", a);
            return 0;
        }
        if (!ok) {
            fprintf(stderr, "vfslam-sim: bad or missing value for %s\n", a);
            return 0;
        }
        ++i;
    }
    if (*out == NULL) {
        fprintf(stderr, "vfslam-sim: -o OUT.g2o is required\n");
        return 0;
    }
    return 1;
}

int main(int argc, char **argv)
{
    vfslam_sim_config c;
    vfslam_sim_graph g;
    const char *out = NULL, *truth = NULL;
    uint32_t k, loops = 0, fakes = 0;
    int rc;

    if (argc == 2 && (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0)) {
        usage(stdout);
        return 0;
    }
    vfslam_sim_config_default(&c);
    if (!parse_args(argc, argv, &c, &out, &truth)) {
        usage(stderr);
        return 2;
    }
    rc = vfslam_sim_generate(&c, &g);
    if (rc < 0) {
        fprintf(stderr, "vfslam-sim: cannot generate: %s\n", vfslam_strerror(rc));
        return rc == VFSLAM_ERR_INVALID_ARGUMENT ? 2 : 1;
    }
    if ((rc = vfslam_sim_write_g2o(&g, out)) < 0) {
        fprintf(stderr, "vfslam-sim: %s: %s\n", out, vfslam_strerror(rc));
        vfslam_sim_free(&g);
        return 1;
    }
    if (truth != NULL && (rc = vfslam_sim_write_truth(&g, truth)) < 0) {
        fprintf(stderr, "vfslam-sim: %s: %s\n", truth, vfslam_strerror(rc));
        vfslam_sim_free(&g);
        return 1;
    }
    for (k = 0; k < g.edge_count; ++k) {
        if (g.edge_is_false[k])
            ++fakes;
        else if (g.edges[k].sensor == VFSLAM_SENSOR_LOOP_CLOSURE)
            ++loops;
    }
    printf("{\"nodes\":%" PRIu32 ",\"edges\":%" PRIu32 ",\"loop_closures\":%" PRIu32
           ",\"false_loops\":%" PRIu32 ",\"gps\":%" PRIu32 ",\"seed\":%" PRIu64 "}\n",
           g.node_count, g.edge_count, loops, fakes, g.gps_count, c.seed);
    vfslam_sim_free(&g);
    return 0;
}
