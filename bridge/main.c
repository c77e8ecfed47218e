/*
 * vfslam-lcm-bridge: keep a pose graph from edges and GPS fixes on LCM, solve by policy, publish
 * corrected poses (bridge/README.md).  SIGINT and SIGTERM stop it cleanly: the message in hand is
 * finished, a STOPPING status goes out, the log is flushed and synced.
 * Exit status: 0 stopped by a signal, 1 could not start or LCM failed, 2 bad command line.
 */
#define _POSIX_C_SOURCE 200809L /* sigaction */

#include "bridge.h"

#include <signal.h>
#include <string.h>

static volatile sig_atomic_t g_stop = 0;

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

int main(int argc, char **argv)
{
    vfb_options opt;
    vfb_bridge bridge;
    struct sigaction sa;
    char err[512];
    int rc;

    vfb_options_default(&opt);
    rc = vfb_options_parse(argc, argv, &opt, stderr);
    if (rc < 0) {
        vfb_options_usage(stdout);
        return 0;
    }
    if (rc == 0) {
        vfb_options_usage(stderr);
        return 2;
    }

    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal; /* no SA_RESTART: select() returns at once with EINTR */
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    if (vfb_bridge_open(&bridge, &opt, err, sizeof err) != 0) {
        fprintf(stderr, "vfslam-lcm-bridge: %s\n", err);
        return 1;
    }
    rc = 0;
    while (!g_stop) {
        if (vfb_bridge_poll(&bridge, 200) < 0) {
            fprintf(stderr, "vfslam-lcm-bridge: LCM failed while handling a message\n");
            rc = 1;
            break;
        }
    }
    vfb_bridge_close(&bridge);
    return rc;
}
