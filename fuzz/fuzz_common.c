/* Helpers the libFuzzer targets share (fuzz_common.h). */
#define _POSIX_C_SOURCE 200809L

#include "fuzz_common.h"

#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

int vfz_run_harness(vfz_harness harness, const char *what, const char *tmp_path, const uint8_t *data,
                    size_t size)
{
    char why[1024];
    if (harness(data, size, tmp_path, why, sizeof why, NULL) != 0) {
        fprintf(stderr, "vfslam %s invariant violated: %s\n", what, why);
        abort();
    }
    return 0;
}

void vfz_tmp_path(const char *tag, char *out, size_t len)
{
    const char *dir = "/dev/shm";
    if (access(dir, W_OK) != 0) {
        dir = getenv("TMPDIR");
        if (dir == NULL || dir[0] == '\0') dir = "/tmp";
    }
    snprintf(out, len, "%s/vfslam-fuzz-%s-%ld.g2o", dir, tag, (long)getpid());
}
