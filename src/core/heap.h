/* The solve's heap: every block the library itself takes goes through the caller's allocator
 * (config.alloc / config.release), libc's malloc/free when none is given. */
#ifndef VFSLAM_HEAP_H
#define VFSLAM_HEAP_H

#include <stddef.h>

#include "vfslam/vfslam.h"

void *vfs_heap_alloc(const vfslam_config *config, size_t bytes);
void vfs_heap_free(const vfslam_config *config, void *block);

#endif /* VFSLAM_HEAP_H */
