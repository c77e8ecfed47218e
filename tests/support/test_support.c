#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "test_support.h"

#define VT_PI 3.14159265358979323846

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
    free(slam); /* the handle sits at the start of its arena */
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
    vfslam_limits lim;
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
