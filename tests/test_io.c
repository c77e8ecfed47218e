/*
 * g2o / TORO file I/O (include/vfslam/io.h): bit-exact round trips, both dialects, any VERTEX
 * order, comments / CRLF / long lines, and every malformed line rejected with "file:line:" while
 * the handle keeps exactly what it held.
 */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "test_support.h"

#include "vfslam/io.h"
#include "vfslam/sim.h"

/* A unit step with identity information: the tail of a well-formed EDGE_SE2 line. */
#define UNIT " 1 0 0 1 0 0 1 0 1"

static vfslam_t *make_handle(uint32_t nodes, uint32_t edges, uint32_t gps)
{
    vfslam_limits limits = {0, 0, 0, 0, 0};
    limits.max_nodes = nodes;
    limits.max_edges = edges;
    limits.max_gps_fixes = gps;
    return vt_make(&limits, NULL);
}

/* A text file (NUL-terminated `text`) in the test directory; its path. */
static const char *write_text(const char *name, const char *text)
{
    return vt_write_file(name, text, strlen(text));
}

/* Bit-identical doubles (== would accept -0 for 0). */
static void assert_same_double(double a, double b)
{
    assert_memory_equal(&a, &b, sizeof a);
}

static void assert_same_edge(const vfslam_edge *a, const vfslam_edge *b)
{
    int k;
    assert_int_equal(a->from_id, b->from_id);
    assert_int_equal(a->to_id, b->to_id);
    assert_same_double(a->dx, b->dx);
    assert_same_double(a->dy, b->dy);
    assert_same_double(a->dtheta, b->dtheta);
    for (k = 0; k < 6; ++k)
        assert_same_double(a->information[k], b->information[k]);
}

static void assert_same_edges(const vfslam_t *a, const vfslam_t *b)
{
    uint32_t k;
    assert_int_equal(vfslam_edge_count(a), vfslam_edge_count(b));
    for (k = 0; k < vfslam_edge_count(a); ++k) {
        vfslam_edge ea, eb;
        assert_int_equal(vfslam_get_edge(a, k, &ea), VFSLAM_OK);
        assert_int_equal(vfslam_get_edge(b, k, &eb), VFSLAM_OK);
        assert_same_edge(&ea, &eb);
        assert_int_equal(ea.sensor, eb.sensor);
    }
}

static void generate(vfslam_sim_graph *g, uint32_t keyframes, uint32_t gps_every)
{
    vfslam_sim_config c;
    vfslam_sim_config_default(&c);
    c.keyframes = keyframes;
    c.gps_every = gps_every;
    c.false_loop_fraction = 0.2;
    assert_int_equal(vfslam_sim_generate(&c, g), VFSLAM_OK);
}

/* --- round trips ------------------------------------------------------------------------ */

static void test_sim_round_trip(void **state)
{
    vfslam_sim_graph g;
    vfslam_limits limits = {0, 0, 0, 0, 0};
    vfslam_file_report rep;
    vfslam_t *a, *b;
    const char *sim_path = vt_tmp_path("rt_sim.g2o"), *out1 = vt_tmp_path("rt_1.g2o"),
               *out2 = vt_tmp_path("rt_2.g2o");
    char *text1, *text2;
    uint32_t k;
    (void)state;
    generate(&g, 400, 10);
    assert_int_equal(vfslam_sim_write_g2o(&g, sim_path), VFSLAM_OK);

    assert_int_equal(vfslam_file_scan(sim_path, &limits, &rep), VFSLAM_OK);
    assert_int_equal(rep.nodes, g.node_count);
    assert_int_equal(rep.edges, g.edge_count);
    assert_int_equal(rep.gps_fixes, g.gps_count);
    assert_int_equal(rep.vertices, 0);
    assert_int_equal(rep.skipped_lines, 0);
    assert_int_equal(rep.error_line, 0);
    assert_string_equal(rep.message, "");
    assert_int_equal(limits.max_nodes, g.node_count);
    assert_int_equal(limits.max_edges, g.edge_count);
    assert_int_equal(limits.max_gps_fixes, g.gps_count);

    a = make_handle(limits.max_nodes, limits.max_edges, limits.max_gps_fixes);
    assert_int_equal(vfslam_file_load(a, sim_path, &rep), VFSLAM_OK);
    assert_int_equal(vfslam_node_count(a), g.node_count);
    for (k = 0; k < g.node_count; ++k) {
        int64_t id;
        assert_int_equal(vfslam_node_id(a, k, &id), VFSLAM_OK);
        assert_int_equal(id, g.ids[k]); /* ascending ids: the sim's ids are 0, 1, 2, ... */
    }
    for (k = 0; k < g.edge_count; ++k) {
        vfslam_edge e;
        assert_int_equal(vfslam_get_edge(a, k, &e), VFSLAM_OK);
        assert_same_edge(&e, &g.edges[k]);
        assert_int_equal(e.sensor, g.edges[k].sensor); /* |i - j| == 1 is odometry */
    }
    assert_int_equal(vfslam_gps_count(a), g.gps_count);
    for (k = 0; k < g.gps_count; ++k) {
        vfslam_gps_fix f;
        assert_int_equal(vfslam_get_gps(a, k, &f), VFSLAM_OK);
        assert_int_equal(f.node_id, g.gps[k].node_id);
        assert_same_double(f.std_m, g.gps[k].std_m);
        if (f.is_local) {
            assert_same_double(f.east_m, g.gps[k].east_m);
            assert_same_double(f.north_m, g.gps[k].north_m);
        } else {
            assert_same_double(f.latitude_deg, g.gps[k].latitude_deg);
            assert_same_double(f.longitude_deg, g.gps[k].longitude_deg);
        }
    }

    /* the library's own writer: graph -> file -> graph is the identity, and a fixed point */
    assert_int_equal(vfslam_write_graph_g2o(a, out1), VFSLAM_OK);
    assert_int_equal(vfslam_file_scan(out1, &limits, &rep), VFSLAM_OK);
    b = make_handle(limits.max_nodes, limits.max_edges, limits.max_gps_fixes);
    assert_int_equal(vfslam_file_load(b, out1, &rep), VFSLAM_OK);
    assert_int_equal(vfslam_node_count(b), g.node_count);
    assert_same_edges(a, b);
    assert_int_equal(vfslam_gps_count(b), g.gps_count);
    assert_int_equal(vfslam_write_graph_g2o(b, out2), VFSLAM_OK);
    text1 = vt_read_file(out1, NULL);
    text2 = vt_read_file(out2, NULL);
    assert_string_equal(text1, text2);
    free(text1);
    free(text2);
    vt_free(a);
    vt_free(b);
    vfslam_sim_free(&g);
}

/* The same edges as EDGE_SE2 and as TORO EDGE2 (information reordered) load identically. */
static void test_toro_equals_g2o(void **state)
{
    const char *g2o = write_text("eq.g2o",
                                 "EDGE_SE2 0 1 1.5 -0.25 0.125 4 0.5 0.1 3 0.2 2\n"
                                 "EDGE_SE2 1 2 0.75 0.5 -1.5 9 -1 0.3 8 -0.4 7\n"
                                 "EDGE_SE2 2 0 -2 0.1 1.25 5 0 0 5 0 50\n");
    const char *toro = write_text("eq.toro",
                                  "EDGE2 0 1 1.5 -0.25 0.125 4 0.5 3 2 0.1 0.2\n"
                                  "EDGE2 1 2 0.75 0.5 -1.5 9 -1 8 7 0.3 -0.4\n"
                                  "EDGE2 2 0 -2 0.1 1.25 5 0 5 50 0 0\n");
    const char *mixed = write_text("eq.mixed",
                                   "VERTEX2 0 0 0 0\n"
                                   "EDGE_SE2 0 1 1.5 -0.25 0.125 4 0.5 0.1 3 0.2 2\n"
                                   "EDGE2 1 2 0.75 0.5 -1.5 9 -1 8 7 0.3 -0.4\n"
                                   "VERTEX_SE2 2 0 0 0\n"
                                   "EDGE2 2 0 -2 0.1 1.25 5 0 5 50 0 0\n");
    vfslam_t *a = make_handle(3, 3, 0), *b = make_handle(3, 3, 0), *c = make_handle(3, 3, 0);
    vfslam_edge e;
    (void)state;
    assert_int_equal(vfslam_file_load(a, g2o, NULL), VFSLAM_OK);
    assert_int_equal(vfslam_file_load(b, toro, NULL), VFSLAM_OK);
    assert_int_equal(vfslam_file_load(c, mixed, NULL), VFSLAM_OK);
    assert_same_edges(a, b);
    assert_same_edges(a, c);
    assert_int_equal(vfslam_get_edge(b, 1, &e), VFSLAM_OK);
    assert_true(e.information[0] == 9 && e.information[1] == -1 && e.information[2] == 0.3 &&
                e.information[3] == 8 && e.information[4] == -0.4 && e.information[5] == 7);
    assert_int_equal(e.sensor, VFSLAM_SENSOR_ODOMETRY);
    assert_int_equal(vfslam_get_edge(b, 2, &e), VFSLAM_OK);
    assert_int_equal(e.sensor, VFSLAM_SENSOR_LOOP_CLOSURE); /* |2 - 0| != 1 */
    vt_free(a);
    vt_free(b);
    vt_free(c);
}

/* --- what a file may contain ------------------------------------------------------------- */

static void test_vertices_any_order(void **state)
{
    const char *shuffled = write_text("v1.g2o",
                                      "VERTEX_SE2 9 3 0 0\n"
                                      "EDGE_SE2 5 9 1 0 0 1 0 0 1 0 1\n"
                                      "VERTEX_SE2 5 2 0 0\n"
                                      "VERTEX_SE2 7 9 9 9\n" /* declared, in no edge */
                                      "VERTEX_SE2 5 2 0 0\n" /* repeated: one node */
                                      "EDGE_SE2 2 5 1 0 0 1 0 0 1 0 1\n"
                                      "VERTEX_SE2 2 1 0 0\n");
    const char *absent = write_text("v2.g2o",
                                    "EDGE_SE2 5 9 1 0 0 1 0 0 1 0 1\n"
                                    "EDGE_SE2 2 5 1 0 0 1 0 0 1 0 1\n");
    const int64_t want[4] = {2, 5, 7, 9};
    vfslam_file_report rep;
    vfslam_limits limits = {0, 0, 0, 0, 0};
    vfslam_t *slam = make_handle(10, 10, 0);
    uint32_t k;
    int64_t id;
    (void)state;
    assert_int_equal(vfslam_file_scan(shuffled, &limits, &rep), VFSLAM_OK);
    assert_int_equal(rep.nodes, 4);
    assert_int_equal(rep.vertices, 5);
    assert_int_equal(limits.max_nodes, 4);
    assert_int_equal(vfslam_file_load(slam, shuffled, &rep), VFSLAM_OK);
    assert_int_equal(vfslam_node_count(slam), 4);
    for (k = 0; k < 4; ++k) {
        assert_int_equal(vfslam_node_id(slam, k, &id), VFSLAM_OK);
        assert_int_equal(id, want[k]); /* ascending: the smallest id is the gauge */
    }
    vt_free(slam);

    slam = make_handle(10, 10, 0);
    assert_int_equal(vfslam_file_load(slam, absent, &rep), VFSLAM_OK);
    assert_int_equal(rep.nodes, 3);
    assert_int_equal(rep.vertices, 0);
    assert_int_equal(vfslam_node_count(slam), 3);
    assert_int_equal(vfslam_node_id(slam, 0, &id), VFSLAM_OK);
    assert_int_equal(id, 2);
    vt_free(slam);
}

static void test_comments_blank_crlf_unknown(void **state)
{
    static const char text[] =
        "# a header comment\r\n"
        "\r\n"
        "   \t  \n"
        "VERTEX_SE2 0 0 0 0   # trailing comment\r\n"
        "FIX 0\r\n"
        "EDGE_SE2\t0  1\t0.5 0.25 0.125 1 0 0 1 0 1\r\n"
        "VERTEX_XY 3 1 2\n"
        "EDGE_SE2_XY 1 3 0.5 0.5 1 0 1\n"
        "#EDGE_SE2 0 1 not an edge: commented out\n"
        "GPS_LOCAL 1 10.5 -3 2\r\n"
        "EDGE_SE2 1 2 1 0 0 1 0 0 1 0 1"; /* no final newline */
    const char *path = write_text("crlf.g2o", text);
    vfslam_file_report rep;
    vfslam_t *slam = make_handle(5, 5, 2);
    vfslam_edge e;
    vfslam_gps_fix f;
    (void)state;
    assert_int_equal(vfslam_file_load(slam, path, &rep), VFSLAM_OK);
    assert_int_equal(rep.skipped_lines, 3);
    assert_int_equal(rep.edges, 2);
    assert_int_equal(rep.vertices, 1);
    assert_int_equal(rep.gps_fixes, 1);
    assert_int_equal(rep.nodes, 3);
    assert_int_equal(vfslam_edge_count(slam), 2);
    assert_int_equal(vfslam_get_edge(slam, 0, &e), VFSLAM_OK);
    assert_true(e.dx == 0.5 && e.dy == 0.25 && e.dtheta == 0.125 && e.information[5] == 1.0);
    assert_int_equal(vfslam_get_gps(slam, 0, &f), VFSLAM_OK);
    assert_true(f.is_local && f.east_m == 10.5 && f.north_m == -3 && f.std_m == 2);
    vt_free(slam);
}

/* Lines far longer than any fixed buffer: read whole, never cut. */
static void test_long_lines(void **state)
{
    size_t pad = 200000, len = 0;
    char *text = malloc(3 * pad + 200);
    const char *path;
    vfslam_file_report rep;
    vfslam_t *slam = make_handle(3, 3, 0);
    vfslam_edge e;
    (void)state;
    assert_non_null(text);
    text[len++] = '#';
    memset(text + len, 'x', pad);
    len += pad;
    len += (size_t)sprintf(text + len, "\nEDGE_SE2 0 1 0.5");
    memset(text + len, ' ', pad); /* a field separator 200 kB wide */
    len += pad;
    len += (size_t)sprintf(text + len, "0.25 0 1 0 0 1 0 1\n");
    memset(text + len, ' ', pad); /* a blank line of spaces */
    len += pad;
    len += (size_t)sprintf(text + len, "\nEDGE_SE2 1 2 1 0 0 1 0 0 1 0 1 %s\n", "#tail");
    path = vt_write_file("long.g2o", text, len);
    free(text);
    assert_int_equal(vfslam_file_load(slam, path, &rep), VFSLAM_OK);
    assert_int_equal(vfslam_edge_count(slam), 2);
    assert_int_equal(vfslam_get_edge(slam, 0, &e), VFSLAM_OK);
    assert_true(e.dx == 0.5 && e.dy == 0.25);
    vt_free(slam);
}

static void test_int64_ids(void **state)
{
    const char *ok = write_text("ids.g2o",
                                "EDGE_SE2 9223372036854775806 9223372036854775807" UNIT "\n"
                                "EDGE_SE2 -9223372036854775808 9223372036854775807" UNIT "\n");
    const char *bad = write_text("ids_bad.g2o",
                                 "EDGE_SE2 9223372036854775807 9223372036854775808" UNIT "\n");
    vfslam_file_report rep;
    vfslam_t *slam = make_handle(5, 5, 0);
    vfslam_edge e;
    int64_t id;
    (void)state;
    assert_int_equal(vfslam_file_load(slam, ok, &rep), VFSLAM_OK);
    assert_int_equal(vfslam_node_id(slam, 0, &id), VFSLAM_OK);
    assert_true(id == INT64_MIN);
    assert_int_equal(vfslam_get_edge(slam, 0, &e), VFSLAM_OK);
    assert_int_equal(e.sensor, VFSLAM_SENSOR_ODOMETRY);
    assert_int_equal(vfslam_get_edge(slam, 1, &e), VFSLAM_OK);
    assert_int_equal(e.sensor, VFSLAM_SENSOR_LOOP_CLOSURE); /* the difference overflows int64 */
    assert_int_equal(vfslam_file_load(slam, bad, &rep), VFSLAM_ERR_PARSE);
    assert_int_equal(rep.error_line, 1);
    assert_non_null(strstr(rep.message, "int64"));
    vt_free(slam);
}

/* A second file may use ids the handle already holds: they are reused, not re-added. */
static void test_load_extends_graph(void **state)
{
    const char *first = write_text("ext1.g2o", "EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\n");
    const char *second = write_text("ext2.g2o",
                                    "VERTEX_SE2 1 0 0 0\n"
                                    "EDGE_SE2 1 2 1 0 0 1 0 0 1 0 1\n");
    vfslam_t *slam = make_handle(5, 5, 0);
    (void)state;
    assert_int_equal(vfslam_file_load(slam, first, NULL), VFSLAM_OK);
    assert_int_equal(vfslam_file_load(slam, second, NULL), VFSLAM_OK);
    assert_int_equal(vfslam_node_count(slam), 3);
    assert_int_equal(vfslam_edge_count(slam), 2);
    vt_free(slam);
}

/* --- malformed input: the right error, where, and nothing changed ------------------------ */

typedef struct bad_case {
    const char *line;   /* appended as line 4 after three good lines */
    int code;
    const char *reason; /* a word the message must contain, or NULL */
} bad_case;

static const bad_case k_bad[] = {
    {"EDGE_SE2 100 101 1 0 0 1 0 0 1 0", VFSLAM_ERR_PARSE, "fields"},
    {"EDGE_SE2 100 101 1 0 0 1 0 0 1 0 1 7", VFSLAM_ERR_PARSE, "fields"},
    {"EDGE_SE2 100 101 1.0x 0 0 1 0 0 1 0 1", VFSLAM_ERR_PARSE, "number"},
    {"EDGE_SE2 100 101 nan 0 0 1 0 0 1 0 1", VFSLAM_ERR_PARSE, "finite"},
    {"EDGE_SE2 100 101 1 0 0 inf 0 0 1 0 1", VFSLAM_ERR_PARSE, "finite"},
    {"EDGE_SE2 100 101 1e999 0 0 1 0 0 1 0 1", VFSLAM_ERR_PARSE, "range"},
    {"EDGE_SE2 100.5 101 1 0 0 1 0 0 1 0 1", VFSLAM_ERR_PARSE, "integer"},
    {"EDGE_SE2 99999999999999999999 101 1 0 0 1 0 0 1 0 1", VFSLAM_ERR_PARSE, "int64"},
    {"EDGE2 100 101 1 0 0 1 0 1 1", VFSLAM_ERR_PARSE, "fields"},
    {"VERTEX_SE2 102 1 2", VFSLAM_ERR_PARSE, "fields"},
    {"VERTEX_SE2 102 1 2 x", VFSLAM_ERR_PARSE, "number"},
    {"GPS_LOCAL 100 1 2", VFSLAM_ERR_PARSE, "fields"},
    {"GPS_FIX 100 48.8 nan 1", VFSLAM_ERR_PARSE, "finite"},
    {"EDGE_SE2 101 101 1 0 0 1 0 0 1 0 1", VFSLAM_ERR_SELF_LOOP, NULL},
    {"EDGE_SE2 100 102 1 0 0 1 2 0 1 0 1", VFSLAM_ERR_NOT_POSITIVE_DEFINITE, NULL},
    {"EDGE_SE2 100 102 1 0 0 -1 0 0 1 0 1", VFSLAM_ERR_NOT_POSITIVE_DEFINITE, NULL},
    {"GPS_LOCAL 100 1 2 0", VFSLAM_ERR_BAD_GPS, NULL},
    {"GPS_LOCAL 555 1 2 1", VFSLAM_ERR_UNKNOWN_NODE, NULL},
};

/* Nodes 0..9, 9 edges and 2 GPS fixes already in the handle before each bad load. */
static vfslam_t *preloaded_handle(uint32_t nodes, uint32_t edges, uint32_t gps)
{
    static const char text[] =
        "EDGE_SE2 0 1" UNIT "\nEDGE_SE2 1 2" UNIT "\nEDGE_SE2 2 3" UNIT "\n"
        "EDGE_SE2 3 4" UNIT "\nEDGE_SE2 4 5" UNIT "\nEDGE_SE2 5 6" UNIT "\n"
        "EDGE_SE2 6 7" UNIT "\nEDGE_SE2 7 8" UNIT "\nEDGE_SE2 8 9" UNIT "\n"
        "GPS_LOCAL 0 0 0 1\nGPS_LOCAL 9 9 0 1\n";
    const char *path = write_text("pre.g2o", text);
    vfslam_t *slam = make_handle(nodes, edges, gps);
    assert_int_equal(vfslam_file_load(slam, path, NULL), VFSLAM_OK);
    return slam;
}

static void assert_unchanged(const vfslam_t *slam)
{
    uint32_t index;
    vfslam_edge e;
    assert_int_equal(vfslam_node_count(slam), 10);
    assert_int_equal(vfslam_edge_count(slam), 9);
    assert_int_equal(vfslam_gps_count(slam), 2);
    assert_int_equal(vfslam_node_index(slam, 100, &index), VFSLAM_ERR_UNKNOWN_NODE);
    assert_int_equal(vfslam_get_edge(slam, 8, &e), VFSLAM_OK);
    assert_int_equal(e.from_id, 8);
    assert_int_equal(e.to_id, 9);
}

static void expect_rejected(vfslam_t *slam, const char *path, long line, int code,
                            const char *reason)
{
    vfslam_file_report rep;
    vfslam_limits limits = {0, 0, 0, 0, 0};
    char where[600];
    snprintf(where, sizeof where, "%s:%ld: ", path, line);
    assert_int_equal(vfslam_file_load(slam, path, &rep), code);
    assert_int_equal(rep.error_line, line);
    assert_true(strncmp(rep.message, where, strlen(where)) == 0);
    if (reason != NULL)
        assert_non_null(strstr(rep.message, reason));
    assert_non_null(strstr(vfslam_last_error(slam), where));
    assert_unchanged(slam);
    /* a scan sees the syntax errors too (library errors need a handle) */
    if (code == VFSLAM_ERR_PARSE) {
        assert_int_equal(vfslam_file_scan(path, &limits, &rep), VFSLAM_ERR_PARSE);
        assert_int_equal(rep.error_line, line);
    }
}

static void test_malformed_lines(void **state)
{
    vfslam_t *slam = preloaded_handle(100, 100, 10);
    const char *good;
    size_t k;
    (void)state;
    assert_unchanged(slam);
    for (k = 0; k < sizeof k_bad / sizeof k_bad[0]; ++k) {
        char text[512];
        const char *path;
        snprintf(text, sizeof text,
                 "VERTEX_SE2 100 0 0 0\n"
                 "EDGE_SE2 100 101 1 0 0 1 0 0 1 0 1\n"
                 "EDGE_SE2 101 102 1 0 0 1 0 0 1 0 1\n"
                 "%s\n"
                 "EDGE_SE2 102 103 1 0 0 1 0 0 1 0 1\n",
                 k_bad[k].line);
        path = write_text("bad.g2o", text);
        print_message("bad line: %s\n", k_bad[k].line);
        expect_rejected(slam, path, 4, k_bad[k].code, k_bad[k].reason);
    }
    /* the handle still takes a good file afterwards */
    good = write_text("good.g2o", "EDGE_SE2 9 10" UNIT "\n");
    assert_int_equal(vfslam_file_load(slam, good, NULL), VFSLAM_OK);
    assert_int_equal(vfslam_node_count(slam), 11);
    assert_string_equal(vfslam_last_error(slam), "");
    vt_free(slam);
}

static void test_nul_byte(void **state)
{
    static const char text[] = "EDGE_SE2 100 101" UNIT "\nEDGE_SE2 101 102 1\0 0 0 1 0 0 1 0 1\n";
    vfslam_t *slam = preloaded_handle(100, 100, 10);
    (void)state;
    expect_rejected(slam, vt_write_file("nul.g2o", text, sizeof text - 1), 2, VFSLAM_ERR_PARSE,
                    "NUL");
    vt_free(slam);
}

/* A graph too big for the arena fails as a whole, pointing at the line that overflowed. */
static void test_capacity_rolls_back(void **state)
{
    const char *nodes = write_text("cap_nodes.g2o",
                                   "EDGE_SE2 100 101" UNIT "\nEDGE_SE2 101 102" UNIT "\n");
    char text[4096];
    size_t len = 0;
    int k;
    vfslam_t *slam = preloaded_handle(100, 100, 10);
    (void)state;
    /* 90 free node slots: ids 200..300 overflow at id 290, first seen on line 90 (289 -> 290) */
    for (k = 0; k < 100; ++k)
        len += (size_t)snprintf(text + len, sizeof text - len, "EDGE_SE2 %d %d" UNIT "\n",
                                200 + k, 201 + k);
    expect_rejected(slam, write_text("cap.g2o", text), 90, VFSLAM_ERR_CAPACITY, NULL);
    vt_free(slam);

    /* edges: room for one more, the file has two; its three new nodes are rolled back too */
    slam = preloaded_handle(20, 10, 2);
    expect_rejected(slam, nodes, 2, VFSLAM_ERR_CAPACITY, NULL);
    vt_free(slam);
}

static void test_io_errors(void **state)
{
    vfslam_t *slam = preloaded_handle(100, 100, 10);
    vfslam_file_report rep;
    vfslam_limits limits = {0, 0, 0, 0, 0};
    const char *missing = vt_tmp_path("does-not-exist.g2o");
    (void)state;
    assert_int_equal(vfslam_file_scan(missing, &limits, &rep), VFSLAM_ERR_IO);
    assert_non_null(strstr(rep.message, missing));
    assert_int_equal(vfslam_file_load(slam, missing, &rep), VFSLAM_ERR_IO);
    assert_non_null(strstr(vfslam_last_error(slam), missing));
    assert_unchanged(slam);
    assert_int_equal(vfslam_file_scan(NULL, &limits, &rep), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_int_equal(vfslam_file_load(NULL, missing, &rep), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_int_equal(vfslam_file_load(slam, NULL, &rep), VFSLAM_ERR_INVALID_ARGUMENT);
    assert_int_equal(vfslam_write_graph_g2o(slam, "/nonexistent-dir/x.g2o"), VFSLAM_ERR_IO);
    assert_int_equal(vfslam_write_poses_g2o(slam, "/nonexistent-dir/x.g2o"), VFSLAM_ERR_IO);
    assert_int_equal(vfslam_write_poses_g2o(NULL, missing), VFSLAM_ERR_INVALID_ARGUMENT);
    /* an empty file is a valid empty graph */
    assert_int_equal(vfslam_file_scan(write_text("empty.g2o", ""), &limits, &rep), VFSLAM_OK);
    assert_int_equal(rep.nodes, 0);
    assert_int_equal(limits.max_nodes, 1);
    assert_int_equal(limits.max_edges, 1);
    assert_int_equal(limits.max_gps_fixes, 0);
    vt_free(slam);
}

/* write_poses_g2o writes exactly the nodes that have a pose, and the numbers read back exactly. */
static void test_write_poses(void **state)
{
    vfslam_t *slam = preloaded_handle(100, 100, 10);
    const char *out = vt_tmp_path("poses.g2o");
    FILE *fp;
    char tag[32];
    long long id;
    double x, y, th;
    uint32_t with_pose = 0, k, lines = 0, newlines = 0;
    char *text;
    size_t size, c;
    (void)state;
    for (k = 0; k < vfslam_node_count(slam); ++k) {
        vfslam_pose p;
        int64_t nid;
        assert_int_equal(vfslam_node_id(slam, k, &nid), VFSLAM_OK);
        with_pose += vfslam_get_pose(slam, nid, &p, NULL) == VFSLAM_OK;
    }
    /* The preloaded graph is one chain from the gauge node, so every node has a pose: counting
     * them through the library alone would let a get_pose that fails everywhere pass with 0. */
    assert_int_equal(vfslam_node_count(slam), 10);
    assert_int_equal(with_pose, vfslam_node_count(slam));
    assert_int_equal(vfslam_write_poses_g2o(slam, out), VFSLAM_OK);
    fp = fopen(out, "r");
    assert_non_null(fp);
    while (fscanf(fp, "%31s %lld %lf %lf %lf", tag, &id, &x, &y, &th) == 5) {
        vfslam_pose p;
        assert_string_equal(tag, "VERTEX_SE2");
        assert_int_equal(vfslam_get_pose(slam, (int64_t)id, &p, NULL), VFSLAM_OK);
        assert_true(p.x == x && p.y == y && p.theta == th);
        ++lines;
    }
    fclose(fp);
    assert_int_equal(lines, with_pose);
    /* and the file holds nothing else: one newline-terminated line per node */
    text = vt_read_file(out, &size);
    assert_non_null(text);
    for (c = 0; c < size; ++c)
        newlines += text[c] == '\n';
    free(text);
    assert_true(size > 0 && newlines == with_pose);
    vt_free(slam);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sim_round_trip),
        cmocka_unit_test(test_toro_equals_g2o),
        cmocka_unit_test(test_vertices_any_order),
        cmocka_unit_test(test_comments_blank_crlf_unknown),
        cmocka_unit_test(test_long_lines),
        cmocka_unit_test(test_int64_ids),
        cmocka_unit_test(test_load_extends_graph),
        cmocka_unit_test(test_malformed_lines),
        cmocka_unit_test(test_nul_byte),
        cmocka_unit_test(test_capacity_rolls_back),
        cmocka_unit_test(test_io_errors),
        cmocka_unit_test(test_write_poses),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
