/* Helpers the libFuzzer targets share. */
#ifndef VFSLAM_FUZZ_COMMON_H
#define VFSLAM_FUZZ_COMMON_H

#include <stddef.h>

/* A per-process scratch file name: /dev/shm (tmpfs) when writable, else $TMPDIR or /tmp. */
void vfz_tmp_path(const char *tag, char *out, size_t len);

#endif
