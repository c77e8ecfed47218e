/* The command-line tools as a user runs them: vfslam-sim | vfslam-solve, exit codes, messages. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

#include "test_support.h"

static char out[65536];

/* run a shell command, capture stdout+stderr into `out`, return the exit status */
static int run(const char *fmt, const char *a, const char *b)
{
    char cmd[4096];
    const char *bin = getenv("VFSLAM_BIN_DIR");
    FILE *p;
    size_t n;
    int status;
    char full[4600];
    snprintf(cmd, sizeof cmd, fmt, a ? a : "", b ? b : "");
    snprintf(full, sizeof full, "cd '%s' && PATH='%s':\"$PATH\" %s 2>&1", vfs_test_tmpdir(),
             bin ? bin : "./bin", cmd);
    p = popen(full, "r");
    assert_non_null(p);
    n = fread(out, 1, sizeof out - 1, p);
    out[n] = '\0';
    status = pclose(p);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

static void simulate_then_solve_every_method(void **state)
{
    (void)state;
    assert_int_equal(run("vfslam-sim --keyframes 1500 --seed 9 -o city.g2o --truth city.truth", 0, 0), 0);
    assert_non_null(strstr(out, "\"nodes\":1500"));
    assert_int_equal(run("vfslam-solve city.g2o --method seed --stats -o seed.g2o", 0, 0), 0);
    assert_non_null(strstr(out, "\"method\":\"seed\""));
    assert_int_equal(run("vfslam-solve city.g2o --method decoupled --stats", 0, 0), 0);
    assert_non_null(strstr(out, "\"chi2\":"));
    assert_int_equal(run("vfslam-solve city.g2o --stats -o full.g2o", 0, 0), 0);
    assert_non_null(strstr(out, "\"method\":\"full\""));
    assert_int_equal(run("grep -c VERTEX_SE2 full.g2o", 0, 0), 0);
    assert_int_equal(atoi(out), 1500);
}

static void malformed_input_names_file_and_line(void **state)
{
    (void)state;
    assert_int_equal(run("printf 'EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\\nEDGE_SE2 1 2 1 zero 0 1 0 0 1 0 1\\n' > bad.g2o", 0, 0), 0);
    assert_int_equal(run("vfslam-solve bad.g2o --stats", 0, 0), 1);
    assert_non_null(strstr(out, "bad.g2o:2:"));
    assert_int_equal(run("printf 'EDGE_SE2 0 1 1 0 0 -1 0 0 1 0 1\\n' > npd.g2o", 0, 0), 0);
    assert_int_equal(run("vfslam-solve npd.g2o", 0, 0), 1);
    assert_non_null(strstr(out, "npd.g2o:1:"));
    assert_int_equal(run("vfslam-solve does-not-exist.g2o", 0, 0), 1);
    assert_int_equal(run("vfslam-solve city.g2o --method nonsense", 0, 0), 2);
    assert_int_equal(run("vfslam-sim --keyframes", 0, 0), 2);
}

static void disconnected_graph_is_reported(void **state)
{
    (void)state;
    assert_int_equal(run("printf 'EDGE_SE2 0 1 1 0 0 1 0 0 1 0 1\\nEDGE_SE2 5 6 1 0 0 1 0 0 1 0 1\\n' > two.g2o", 0, 0), 0);
    assert_int_equal(run("vfslam-solve two.g2o", 0, 0), 1);
    assert_non_null(strstr(out, "disconnected"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(simulate_then_solve_every_method),
        cmocka_unit_test(malformed_input_names_file_and_line),
        cmocka_unit_test(disconnected_graph_is_reported),
    };
    return vt_run_group_tests(tests, NULL, NULL);
}
