/*
 * Trajectory formats people use with their tools (include/vfslam/io.h, issue #10):
 *
 *   - TUM ("timestamp x y z qx qy qz qw", evo): written from a solved simulated city with GPS and
 *     read back, timestamps and positions bit-exact (%.17g), z = qx = qy = 0, the printed
 *     quaternion exactly (sin(theta/2), cos(theta/2)) and the heading back to within 3 ulp of pi;
 *   - the heading <-> quaternion round trip over all four quadrants, both axes and the +-pi seam,
 *     through the writer and the reader (poses set by propagation, before any solve), and the yaw
 *     of general 3-D, unnormalised quaternions;
 *   - g2o with vertices: vfslam_write_graph_g2o of a solved graph, its VERTEX_SE2 lines bit-equal
 *     to the poses, the file loaded into a fresh handle giving back the same edges and GPS fixes
 *     bit for bit, and solving it again giving the same poses, bit for bit;
 *   - malformed TUM lines named "file:line: reason"; capacity and argument errors;
 *   - vfslam-solve --tum / --svg on a simulated city with GPS and false loop closures: every node
 *     in the TUM file, and the SVG drawing each class (odometry, loop closures, rejected, GPS).
 */
#define _POSIX_C_SOURCE 200809L

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

#include "test_support.h"

#include "vfslam/io.h"
#include "vfslam/sim.h"

/* about 3 ulp of pi (1.4e-15): the heading passes through sin, cos and atan2 */
#define HEADING_TOL (4.0 * DBL_EPSILON * VT_PI / 2.0)

static double angle_diff(double a, double b)
{
    return fabs(atan2(sin(a - b), cos(a - b)));
}

/* A simulated city with GPS and false closures, fed in keyframe order (timestamps k * 0.1 s) and
 * solved. */
static vfslam_t *solved_city(vfslam_sim_graph *g, uint32_t keyframes)
{
    vfslam_sim_config sc;
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_t *slam;
    int rc;
    vfslam_sim_config_default(&sc);
    sc.keyframes = keyframes;
    sc.seed = 11;
    sc.gps_every = 10;
    sc.false_loop_fraction = 0.1;
    assert_int_equal(vfslam_sim_generate(&sc, g), VFSLAM_OK);
    lim = vfslam_sim_limits(g);
    slam = vt_make(&lim, NULL);
    assert_int_equal(vfslam_sim_feed(g, slam, 1), VFSLAM_OK);
    rc = vfslam_solve(slam, NULL);
    if (rc != VFSLAM_OK)
        fprintf(stderr, "solve: %s\n", vfslam_last_error(slam));
    assert_int_equal(rc, VFSLAM_OK);
    return slam;
}

/* Read a whole TUM file: a counting call, then one that fills an array of that size. */
static vfslam_tum_pose *read_all_tum(const char *path, size_t *count)
{
    vfslam_file_report rep;
    vfslam_tum_pose *poses;
    size_t n = 0, again = 0;
    assert_int_equal(vfslam_read_tum(path, NULL, 0, &n, &rep), VFSLAM_OK);
    assert_int_equal(rep.nodes, n);
    poses = malloc(sizeof *poses * (n > 0 ? n : 1));
    assert_non_null(poses);
    assert_int_equal(vfslam_read_tum(path, poses, n, &again, NULL), VFSLAM_OK);
    assert_int_equal(again, n);
    *count = n;
    return poses;
}

/* Every node's pose in the TUM file: bit-exact where printed exactly, the heading within 3 ulp. */
static void check_tum_matches(const vfslam_t *slam, const vfslam_tum_pose *tum, size_t n)
{
    uint32_t k, row = 0;
    for (k = 0; k < vfslam_node_count(slam); ++k) {
        int64_t id;
        double t;
        vfslam_pose p;
        const vfslam_tum_pose *q;
        assert_int_equal(vfslam_node_id(slam, k, &id), VFSLAM_OK);
        if (vfslam_get_pose(slam, id, &p, NULL) != VFSLAM_OK)
            continue;
        assert_true(row < n);
        q = &tum[row++];
        assert_int_equal(vfslam_node_timestamp(slam, id, &t), VFSLAM_OK);
        assert_true(vt_same_bits(q->timestamp, t));
        assert_true(vt_same_bits(q->x, p.x));
        assert_true(vt_same_bits(q->y, p.y));
        assert_true(q->z == 0.0 && q->qx == 0.0 && q->qy == 0.0);
        assert_true(vt_same_bits(q->qz, sin(0.5 * p.theta)));
        assert_true(vt_same_bits(q->qw, cos(0.5 * p.theta)));
        assert_true(q->qw >= 0.0);
        assert_true(q->theta >= -VT_PI && q->theta < VT_PI);
        if (!(angle_diff(q->theta, p.theta) <= HEADING_TOL))
            fail_msg("node %lld: heading %.17g read back as %.17g", (long long)id, p.theta, q->theta);
    }
    assert_int_equal(row, n);
}

static void test_tum_round_trip(void **state)
{
    vfslam_sim_graph g;
    vfslam_t *slam;
    vfslam_tum_pose *tum;
    size_t n;
    const char *path = vt_tmp_path("city.tum");
    (void)state;
    slam = solved_city(&g, 600);
    assert_int_equal(vfslam_write_poses_tum(slam, path), VFSLAM_OK);
    tum = read_all_tum(path, &n);
    assert_int_equal(n, vfslam_node_count(slam));
    assert_true(tum[1].timestamp > tum[0].timestamp); /* the keyframes' own times, 0.1 s apart */
    check_tum_matches(slam, tum, n);
    free(tum);
    vt_free(slam);
    vfslam_sim_free(&g);
}

/* A star: node 0 at the origin and node k reached by one edge with heading h[k]; before any solve
 * node k's pose is the propagated (dx, dy, h[k]) exactly. */
static void test_heading_quadrants(void **state)
{
    enum { STEPS = 96, SPECIAL = 14 };
    const double special[SPECIAL] = {0.0, -0.0, VT_PI / 2, -VT_PI / 2, VT_PI / 4, -VT_PI / 4,
                                     3 * VT_PI / 4, -3 * VT_PI / 4, -VT_PI, 3.141592653589793,
                                     3.1415926535897927, -3.1415926535897927, 1e-300, -1e-12};
    vfslam_limits lim = {1 + STEPS + SPECIAL, STEPS + SPECIAL, 0, 0, 0};
    vfslam_t *slam = vt_make(&lim, NULL);
    vfslam_tum_pose *tum;
    int quadrant[4] = {0, 0, 0, 0};
    size_t n;
    uint32_t k;
    const char *path = vt_tmp_path("star.tum");
    (void)state;
    assert_int_equal(vfslam_add_keyframe(slam, 0, 0.0), VFSLAM_OK);
    for (k = 1; k <= STEPS + SPECIAL; ++k) {
        vfslam_edge e;
        vfslam_pose p;
        double h = k <= STEPS ? -VT_PI + 2.0 * VT_PI * ((double)k - 0.5) / STEPS : special[k - STEPS - 1];
        memset(&e, 0, sizeof e);
        e.from_id = 0;
        e.to_id = k;
        e.dx = cos(h) * k;
        e.dy = sin(h) * k;
        e.dtheta = h;
        vt_diag_info(e.information, 1.0, 1.0, 1.0);
        assert_int_equal(vfslam_add_keyframe(slam, k, 0.25 * k), VFSLAM_OK);
        assert_int_equal(vfslam_add_edge(slam, &e), VFSLAM_OK);
        assert_int_equal(vfslam_get_pose(slam, k, &p, NULL), VFSLAM_OK);
        assert_true(angle_diff(p.theta, h) <= 4 * DBL_EPSILON);
        quadrant[(p.theta >= 0 ? 0 : 2) + ((fabs(p.theta) > VT_PI / 2) ? 1 : 0)]++;
    }
    for (k = 0; k < 4; ++k)
        assert_true(quadrant[k] >= STEPS / 4);
    assert_int_equal(vfslam_write_poses_tum(slam, path), VFSLAM_OK);
    tum = read_all_tum(path, &n);
    assert_int_equal(n, 1 + STEPS + SPECIAL);
    check_tum_matches(slam, tum, n);
    /* the quadrant shows in the quaternion: qz has the sign of the heading, qw >= 0 */
    for (k = 1; k < n; ++k)
        assert_true(tum[k].theta == 0.0 || (tum[k].qz > 0.0) == (tum[k].theta > 0.0));
    free(tum);
    vt_free(slam);
}

/* q = Rz(yaw) Ry(pitch) Rx(roll), scaled: vfslam_tum_heading gives the yaw back. */
static void test_heading_of_3d_quaternions(void **state)
{
    vt_rng r = {0x9e3779b97f4a7c15ull};
    int k;
    (void)state;
    for (k = 0; k < 2000; ++k) {
        double yaw = VT_PI * (2.0 * vt_uniform(&r) - 1.0);
        double pitch = 1.5 * (2.0 * vt_uniform(&r) - 1.0); /* |pitch| < pi/2: yaw well defined */
        double roll = VT_PI * (2.0 * vt_uniform(&r) - 1.0);
        double s = 0.25 + 4.0 * vt_uniform(&r);
        double cy = cos(yaw / 2), sy = sin(yaw / 2), cp = cos(pitch / 2), sp = sin(pitch / 2);
        double cr = cos(roll / 2), sr = sin(roll / 2);
        double qw = cr * cp * cy + sr * sp * sy, qx = sr * cp * cy - cr * sp * sy;
        double qy = cr * sp * cy + sr * cp * sy, qz = cr * cp * sy - sr * sp * cy;
        double got = vfslam_tum_heading(s * qx, s * qy, s * qz, s * qw);
        double neg = vfslam_tum_heading(-qx, -qy, -qz, -qw); /* q and -q: the same rotation */
        assert_true(angle_diff(got, yaw) < 1e-12);
        assert_true(angle_diff(neg, yaw) < 1e-12);
        assert_true(got >= -VT_PI && got < VT_PI);
    }
    assert_true(vfslam_tum_heading(0, 0, 0, 1) == 0.0);
    assert_true(vfslam_tum_heading(0, 0, 1, 0) == -VT_PI); /* the seam: [-pi, pi) */
    assert_true(fabs(vfslam_tum_heading(0, 0, sqrt(0.5), sqrt(0.5)) - VT_PI / 2) <= 2 * DBL_EPSILON);
    assert_true(vfslam_tum_heading(0, 0, 0, 0) == 0.0);
}

/* A file as evo and the TUM RGB-D tools write it, with a header comment. */
static void test_tum_external_file(void **state)
{
    static const char text[] =
        "# ground truth trajectory\r\n"
        "# timestamp tx ty tz qx qy qz qw\r\n"
        "1305031102.175304 1.3405 0.6266 1.6575 0.6574 0.6126 -0.2949 -0.3248\r\n"
        "\r\n"
        "1305031102.215304\t1.3303 0.6256 1.6464 0.6579 0.6161 -0.2932 -0.3189  # trailing\n"
        "   1305031102.255304 1.3160 0.6254 1.6302 0.6609 0.6199 -0.2893 -0.3086";
    vfslam_tum_pose p[3];
    size_t n = 0;
    int k;
    const char *path = vt_write_file("ext.tum", text, sizeof text - 1);
    (void)state;
    assert_int_equal(vfslam_read_tum(path, p, 3, &n, NULL), VFSLAM_OK);
    assert_int_equal(n, 3);
    assert_true(p[0].timestamp == 1305031102.175304 && p[0].x == 1.3405 && p[0].y == 0.6266 &&
                p[0].z == 1.6575 && p[0].qx == 0.6574 && p[0].qy == 0.6126 && p[0].qz == -0.2949 &&
                p[0].qw == -0.3248);
    assert_true(p[1].qw == -0.3189 && p[2].timestamp == 1305031102.255304 && p[2].qw == -0.3086);
    for (k = 0; k < 3; ++k) {
        /* yaw from the rotation matrix of the normalised quaternion: atan2(R10, R00) */
        double m = sqrt(p[k].qx * p[k].qx + p[k].qy * p[k].qy + p[k].qz * p[k].qz + p[k].qw * p[k].qw);
        double x = p[k].qx / m, y = p[k].qy / m, z = p[k].qz / m, w = p[k].qw / m;
        double yaw = atan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z));
        assert_true(angle_diff(p[k].theta, yaw) < 1e-12);
    }
}

static void expect_tum_error(const char *name, const char *text, size_t len, int code,
                             long line, const char *reason)
{
    vfslam_file_report rep;
    vfslam_tum_pose p[4];
    size_t n = 99;
    const char *path = vt_write_file(name, text, len);
    char where[600];
    assert_int_equal(vfslam_read_tum(path, p, 4, &n, &rep), code);
    assert_int_equal(n, 0);
    assert_int_equal(rep.error_line, line);
    snprintf(where, sizeof where, "%s:%ld: ", path, line);
    if (strncmp(rep.message, where, strlen(where)) != 0 || strstr(rep.message, reason) == NULL)
        fail_msg("%s: message \"%s\", expected \"%s%s\"", name, rep.message, where, reason);
}

#define GOOD "1 0 0 0 0 0 0 1\n"

static void test_tum_errors(void **state)
{
    static char long_line[3000], long_comment[3000];
    vfslam_tum_pose p[2];
    vfslam_file_report rep;
    size_t n = 0;
    const char *path;
    (void)state;
    expect_tum_error("few.tum", GOOD "1 2 3 4 5 6 7\n", 30, VFSLAM_ERR_PARSE, 2, "7 fields, expected 8");
    expect_tum_error("many.tum", GOOD GOOD "1 2 3 4 5 6 7 8 9\n", 50, VFSLAM_ERR_PARSE, 3,
                     "more than 8 fields");
    expect_tum_error("word.tum", "1 2 x 4 0 0 0 1\n", 16, VFSLAM_ERR_PARSE, 1, "y is not a number: x");
    expect_tum_error("glued.tum", "1 2 3 4 0 0 0 1q\n", 17, VFSLAM_ERR_PARSE, 1, "qw is not a number: 1q");
    expect_tum_error("nan.tum", "nan 2 3 4 0 0 0 1\n", 18, VFSLAM_ERR_PARSE, 1, "timestamp is not finite");
    expect_tum_error("inf.tum", "1 2 3 -inf 0 0 0 1\n", 19, VFSLAM_ERR_PARSE, 1, "z is not finite");
    expect_tum_error("zero.tum", GOOD "2 0 0 0 0 0 0 0\n", 32, VFSLAM_ERR_PARSE, 2, "quaternion is zero");
    expect_tum_error("nul.tum", GOOD "1 0 0 0\0 0 0 0 1\n", 33, VFSLAM_ERR_PARSE, 2, "NUL byte");
    memset(long_line, ' ', sizeof long_line - 2);
    memcpy(long_line + 2000, GOOD, 16); /* 2015 characters before the newline */
    long_line[2016] = '\0';
    expect_tum_error("long.tum", long_line, strlen(long_line), VFSLAM_ERR_PARSE, 1,
                     "line longer than 1023 characters");

    /* a long comment is fine, whatever its length */
    memset(long_comment, 'c', sizeof long_comment);
    memcpy(long_comment, GOOD "#", 17);
    memcpy(long_comment + sizeof long_comment - 17, "\n" GOOD, 17);
    path = vt_write_file("comment.tum", long_comment, sizeof long_comment);
    assert_int_equal(vfslam_read_tum(path, p, 2, &n, NULL), VFSLAM_OK);
    assert_int_equal(n, 2);

    /* capacity: the first ones filled, the count says how many there are */
    path = vt_write_file("three.tum", GOOD "2 0 0 0 0 0 0 1\n3 0 0 0 0 0 0 1\n", 48);
    assert_int_equal(vfslam_read_tum(path, p, 2, &n, &rep), VFSLAM_ERR_CAPACITY);
    assert_int_equal(n, 3);
    assert_true(p[0].timestamp == 1.0 && p[1].timestamp == 2.0);
    assert_int_equal(vfslam_read_tum(path, NULL, 0, &n, NULL), VFSLAM_OK);
    assert_int_equal(n, 3);

    assert_int_equal(vfslam_read_tum(NULL, p, 2, &n, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_int_equal(vfslam_read_tum(path, p, 2, NULL, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_int_equal(vfslam_read_tum(path, NULL, 2, &n, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_int_equal(vfslam_read_tum(vt_tmp_path("missing.tum"), p, 2, &n, &rep), VFSLAM_ERR_IO);
    assert_non_null(strstr(rep.message, "missing.tum"));
    assert_int_equal(vfslam_write_poses_tum(NULL, path), VFSLAM_ERR_INVALID_ARGUMENT);
    {
        vfslam_limits lim = {1, 1, 0, 0, 0};
        vfslam_t *slam = vt_make(&lim, NULL);
        assert_int_equal(vfslam_write_poses_tum(slam, NULL), VFSLAM_ERR_INVALID_ARGUMENT);
        assert_int_equal(vfslam_write_poses_tum(slam, "/nonexistent-dir/x.tum"), VFSLAM_ERR_IO);
        vt_free(slam);
    }
}

/* --- g2o with vertices ---------------------------------------------------------------------- */

static void test_g2o_vertices_round_trip(void **state)
{
    vfslam_sim_graph g;
    vfslam_t *slam, *back;
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_file_report rep;
    const char *path = vt_tmp_path("graph.g2o");
    char line[512];
    FILE *fp;
    uint32_t k, vertices = 0;
    (void)state;
    slam = solved_city(&g, 500);
    assert_int_equal(vfslam_write_graph_g2o(slam, path), VFSLAM_OK);

    /* the VERTEX_SE2 lines are the solved poses, bit for bit, in node order */
    fp = fopen(path, "r");
    assert_non_null(fp);
    while (fgets(line, sizeof line, fp) != NULL) {
        long long id;
        int used = 0;
        double v[3];
        int64_t want;
        vfslam_pose p;
        if (strncmp(line, "VERTEX_SE2 ", 11) != 0)
            continue;
        assert_int_equal(sscanf(line + 11, "%lld%n", &id, &used), 1);
        {
            char *s = line + 11 + used, *end;
            int f;
            for (f = 0; f < 3; ++f, s = end) {
                v[f] = strtod(s, &end);
                assert_true(end != s);
            }
        }
        assert_int_equal(vfslam_node_id(slam, vertices, &want), VFSLAM_OK);
        assert_int_equal((int64_t)id, want);
        assert_int_equal(vfslam_get_pose(slam, want, &p, NULL), VFSLAM_OK);
        assert_true(vt_same_bits(v[0], p.x) && vt_same_bits(v[1], p.y) && vt_same_bits(v[2], p.theta));
        ++vertices;
    }
    fclose(fp);
    assert_int_equal(vertices, vfslam_node_count(slam));

    /* loaded into a fresh handle: the same graph, and the same solution */
    assert_int_equal(vfslam_file_scan(path, &lim, &rep), VFSLAM_OK);
    assert_int_equal(rep.vertices, vertices);
    back = vt_make(&lim, NULL);
    assert_int_equal(vfslam_file_load(back, path, &rep), VFSLAM_OK);
    assert_int_equal(vfslam_node_count(back), vfslam_node_count(slam));
    assert_int_equal(vfslam_edge_count(back), vfslam_edge_count(slam));
    assert_int_equal(vfslam_gps_count(back), vfslam_gps_count(slam));
    assert_true(vfslam_gps_count(slam) > 0);
    for (k = 0; k < vfslam_edge_count(slam); ++k) {
        vfslam_edge a, b;
        assert_int_equal(vfslam_get_edge(slam, k, &a), VFSLAM_OK);
        assert_int_equal(vfslam_get_edge(back, k, &b), VFSLAM_OK);
        assert_true(a.from_id == b.from_id && a.to_id == b.to_id);
        assert_true(vt_same_bits(a.dx, b.dx) && vt_same_bits(a.dy, b.dy) && vt_same_bits(a.dtheta, b.dtheta));
        assert_memory_equal(a.information, b.information, sizeof a.information);
    }
    for (k = 0; k < vfslam_gps_count(slam); ++k) {
        vfslam_gps_fix a, b;
        assert_int_equal(vfslam_get_gps(slam, k, &a), VFSLAM_OK);
        assert_int_equal(vfslam_get_gps(back, k, &b), VFSLAM_OK);
        assert_true(a.node_id == b.node_id && a.is_local == b.is_local);
        assert_true(vt_same_bits(a.std_m, b.std_m));
        if (a.is_local)
            assert_true(vt_same_bits(a.east_m, b.east_m) && vt_same_bits(a.north_m, b.north_m));
        else
            assert_true(vt_same_bits(a.latitude_deg, b.latitude_deg) &&
                        vt_same_bits(a.longitude_deg, b.longitude_deg));
    }
    assert_int_equal(vfslam_solve(back, NULL), VFSLAM_OK);
    for (k = 0; k < vfslam_node_count(slam); ++k) {
        int64_t id;
        vfslam_pose a, b;
        assert_int_equal(vfslam_node_id(slam, k, &id), VFSLAM_OK);
        assert_int_equal(vfslam_get_pose(slam, id, &a, NULL), VFSLAM_OK);
        assert_int_equal(vfslam_get_pose(back, id, &b, NULL), VFSLAM_OK);
        assert_true(vt_same_bits(a.x, b.x) && vt_same_bits(a.y, b.y) && vt_same_bits(a.theta, b.theta));
    }
    vt_free(back);
    vt_free(slam);
    vfslam_sim_free(&g);
}

/* --- the tool's flags ------------------------------------------------------------------------ */

static int sh(const char *cmd)
{
    char full[4096];
    const char *bin = getenv("VFSLAM_BIN_DIR");
    int status;
    snprintf(full, sizeof full, "cd '%s' && PATH='%s':\"$PATH\" %s >tool.log 2>&1",
             vfs_test_tmpdir(), bin ? bin : "./bin", cmd);
    status = system(full);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

static void test_solve_tool_tum_and_svg(void **state)
{
    vfslam_tum_pose *tum;
    size_t n;
    char *svg;
    (void)state;
    assert_int_equal(sh("vfslam-sim --keyframes 800 --seed 5 --gps-every 10 --false-loops 0.2 "
                        "-o tool.g2o"), 0);
    assert_int_equal(sh("vfslam-solve tool.g2o --svg tool.svg --tum tool.tum --rejected tool.rej "
                        "--verdicts tool.verdicts"), 0);
    tum = read_all_tum(vt_tmp_path("tool.tum"), &n);
    assert_int_equal(n, 800);
    free(tum);
    {
        /* --verdicts: one line an edge, every rejected one among them with its reason */
        char *rej = vt_read_file(vt_tmp_path("tool.rej"), NULL), *ver = vt_read_file(vt_tmp_path("tool.verdicts"), NULL);
        char *g2o = vt_read_file(vt_tmp_path("tool.g2o"), NULL), *p;
        size_t edges = 0, lines = 0, rejected = 0, rejected_lines = 0;
        for (p = g2o; (p = strstr(p, "EDGE_SE2 ")) != NULL; ++p) ++edges;
        for (p = ver; *p; ++p) lines += *p == '\n';
        for (p = rej; *p; ++p) rejected += *p == '\n';
        for (p = ver; (p = strstr(p, " rejected_")) != NULL; ++p) ++rejected_lines;
        assert_int_equal(lines, edges);
        assert_true(rejected > 0);
        assert_int_equal(rejected_lines, rejected);
        assert_non_null(strstr(ver, " accepted: chi2 "));
        free(rej);
        free(ver);
        free(g2o);
    }
    svg = vt_read_file(vt_tmp_path("tool.svg"), NULL);
    assert_non_null(strstr(svg, "<svg "));
    assert_non_null(strstr(svg, "</svg>\n"));
    assert_non_null(strstr(svg, "before the solve"));
    assert_non_null(strstr(svg, "after the solve (full)"));
    assert_non_null(strstr(svg, "stroke=\"#9a9a9a\" stroke-width=\"0.9\" d=\"M")); /* odometry */
    assert_non_null(strstr(svg, "stroke=\"#1f5fd1\" stroke-width=\"0.9\" d=\"M")); /* loops */
    assert_non_null(strstr(svg, "stroke-width=\"1.3\" stroke-dasharray=\"5 3\" d=\"M")); /* rejected */
    assert_non_null(strstr(svg, "stroke=\"#1a9641\" stroke-width=\"1.3\" d=\"M")); /* GPS */
    assert_null(strstr(svg, "nan"));
    free(svg);
    /* a picture without a GPS or a before panel still works; a bad path fails with status 1 */
    assert_int_equal(sh("vfslam-sim --keyframes 100 --seed 2 -o small.g2o"), 0);
    assert_int_equal(sh("vfslam-solve small.g2o --svg small.svg --method seed"), 0);
    assert_int_equal(sh("vfslam-solve small.g2o --svg /nonexistent-dir/x.svg"), 1);
    assert_int_equal(sh("vfslam-solve small.g2o --tum /nonexistent-dir/x.tum"), 1);
    assert_int_equal(sh("vfslam-solve small.g2o --svg"), 2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_tum_round_trip),
        cmocka_unit_test(test_heading_quadrants),
        cmocka_unit_test(test_heading_of_3d_quaternions),
        cmocka_unit_test(test_tum_external_file),
        cmocka_unit_test(test_tum_errors),
        cmocka_unit_test(test_g2o_vertices_round_trip),
        cmocka_unit_test(test_solve_tool_tum_and_svg),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
