/* Helpers the libFuzzer targets share. */
#ifndef VFSLAM_FUZZ_COMMON_H
#define VFSLAM_FUZZ_COMMON_H

#include <stddef.h>

#include "api_sequence.h"

/* A per-process scratch file name: /dev/shm (tmpfs) when writable, else $TMPDIR or /tmp. */
void vfz_tmp_path(const char *tag, char *out, size_t len);

/* One libFuzzer input through `harness` (fuzz/api_sequence.h): a broken invariant prints its
 * reason after `what` and aborts, which libFuzzer records as a crash with the input. */
int vfz_run_harness(vfz_harness harness, const char *what, const char *tmp_path, const uint8_t *data,
                    size_t size);

#endif
