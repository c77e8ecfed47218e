/*
 * The smallest program an installed vfslam must build and run (tests/package/run.sh): the
 * firmware pattern of the README (one static arena, no heap while ingesting), three keyframes
 * on an equilateral triangle closed by a loop, one solve.  The measurements are exact, so the
 * solution must be too: node 1 at (1, 0, 2pi/3), node 2 at (1/2, sqrt(3)/2, -2pi/3), chi2 = 0.
 * It also touches the I/O module and the GPS path (GeographicLib's C++ object when the library
 * was built with it) so that every dependency of the installed library is linked.
 * Exit status 0 on success, 1 with a message otherwise.
 */
#include <vfslam/io.h>
#include <vfslam/vfslam.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

static uint64_t arena[(64u << 10) / 8]; /* 64 KiB, 8-byte aligned */

static int fail(const char *what, int rc, const vfslam_t *slam)
{
    fprintf(stderr, "consumer: %s: %s (%s)\n", what, vfslam_strerror(rc),
            slam != NULL ? vfslam_last_error(slam) : "");
    return 1;
}

/* On a second handle: GeographicLib's adapter is linked in, and converts, exactly when the
 * package says the library was built with it. */
static int gps_probe(void)
{
    static uint64_t small[(16u << 10) / 8];
    static const vfslam_limits limits = {1, 1, 1, 0, 0};
    vfslam_t *h = NULL;
    int rc;
    if ((rc = vfslam_init(small, sizeof small, &limits, NULL, &h)) < 0)
        return fail("init (gps)", rc, NULL);
    if ((rc = vfslam_add_keyframe(h, 1, 0.0)) < 0)
        return fail("add_keyframe (gps)", rc, h);
    rc = vfslam_add_gps(h, 1, 48.8566, 2.3522, 1.5);
#ifdef VFSLAM_HAVE_GEOGRAPHICLIB
    if (rc != VFSLAM_OK)
        return fail("add_gps (built with GeographicLib)", rc, h);
#else
    if (rc != VFSLAM_ERR_NOT_AVAILABLE)
        return fail("add_gps (built without GeographicLib)", rc, h);
#endif
    return 0;
}

int main(void)
{
    static const vfslam_limits limits = {3, 3, 1, 0, 0};
    const double pi = 3.14159265358979323846, third = 2.0 * pi / 3.0;
    const double want[3][3] = {{0.0, 0.0, 0.0}, {1.0, 0.0, third}, {0.5, 0.86602540378443865, -third}};
    vfslam_t *slam = NULL;
    vfslam_solve_stats st;
    double chi2 = 1.0, worst = 0.0;
    int rc, k;

    if (strcmp(VFSLAM_VERSION_STRING, "0.1.0") < 0) {
        fprintf(stderr, "consumer: version %s\n", VFSLAM_VERSION_STRING);
        return 1;
    }
    if (vfslam_required_bytes(&limits) > sizeof arena) {
        fprintf(stderr, "consumer: arena too small: %lu bytes needed\n",
                (unsigned long)vfslam_required_bytes(&limits));
        return 1;
    }
    if ((rc = vfslam_init(arena, sizeof arena, &limits, NULL, &slam)) < 0)
        return fail("init", rc, NULL);
    for (k = 0; k < 3; ++k)
        if ((rc = vfslam_add_keyframe(slam, 10 + k, 0.5 * k)) < 0)
            return fail("add_keyframe", rc, slam);
    for (k = 0; k < 3; ++k) {
        vfslam_edge e;
        memset(&e, 0, sizeof e);
        e.from_id = 10 + k;
        e.to_id = 10 + (k + 1) % 3;
        e.dx = 1.0;
        e.dtheta = third;
        e.information[0] = e.information[3] = 100.0; /* I11, I22 */
        e.information[5] = 1000.0;                    /* I33 */
        e.sensor = k == 2 ? VFSLAM_SENSOR_LOOP_CLOSURE : VFSLAM_SENSOR_ODOMETRY;
        if ((rc = vfslam_add_edge(slam, &e)) < 0)
            return fail("add_edge", rc, slam);
    }
    if ((rc = gps_probe()) != 0)
        return rc;
    if ((rc = vfslam_solve(slam, &st)) < 0)
        return fail("solve", rc, slam);
    if ((rc = vfslam_chi2(slam, &chi2)) < 0)
        return fail("chi2", rc, slam);
    for (k = 0; k < 3; ++k) {
        vfslam_pose p;
        vfslam_pose_source src;
        double dth;
        if ((rc = vfslam_get_pose(slam, 10 + k, &p, &src)) < 0)
            return fail("get_pose", rc, slam);
        if (src != VFSLAM_POSE_SOLVED)
            return fail("pose not solved", VFSLAM_ERR_NO_SOLUTION, slam);
        dth = atan2(sin(p.theta - want[k][2]), cos(p.theta - want[k][2]));
        worst = fmax(worst, fmax(fabs(p.x - want[k][0]), fmax(fabs(p.y - want[k][1]), fabs(dth))));
        printf("node %d: %.15f %.15f %.15f\n", 10 + k, p.x, p.y, p.theta);
    }
    printf("chi2 %.3g, worst error %.3g, heading of q(0,0,1,0) %.15f\n", chi2, worst,
           vfslam_tum_heading(0.0, 0.0, 1.0, 0.0));
    if (!(worst < 1e-9) || !(chi2 < 1e-12)) {
        fprintf(stderr, "consumer: the 3-node loop is not solved exactly\n");
        return 1;
    }
    printf("consumer: ok\n");
    return 0;
}
