/* Helpers the libFuzzer targets share. */
#ifndef VFSLAM_FUZZ_COMMON_H
#define VFSLAM_FUZZ_COMMON_H

#include <stddef.h>

/* A per-process scratch file name: /dev/shm (tmpfs) when writable, else $TMPDIR or /tmp. */
void vfz_tmp_path(const char *tag, char *out, size_t len);

/* VFSLAM_FUZZ_STRICT=1 in the environment: check every known bug too (vfz_set_strict). */
unsigned vfz_env_strict(void);

#endif
