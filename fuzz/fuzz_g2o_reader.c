/*
 * libFuzzer target: the input is a g2o / TORO file.  vfslam_file_load takes a path, so the bytes
 * go to a per-process file on tmpfs (/dev/shm when it is writable); the harness scans, loads into
 * a handle that already holds data, solves, writes back and reloads (fuzz/api_sequence.h).
 */
#include "api_sequence.h"
#include "fuzz_common.h"

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char g_path[256];

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    vfz_tmp_path("g2o", g_path, sizeof g_path);
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    return vfz_run_harness(vfz_g2o_reader, "loader", g_path, data, size);
}
