/*
 * libFuzzer target: a sequence of API calls decoded from the input (fuzz/api_sequence.h), with
 * hostile numbers and ids, on a small arena; an invariant that fails aborts with its reason.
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
    vfz_tmp_path("api", g_path, sizeof g_path);
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    return vfz_run_harness(vfz_api_sequence, "API-sequence", g_path, data, size);
}
