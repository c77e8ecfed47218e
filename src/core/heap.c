/* The solve's heap (heap.h). */
#include <stdlib.h>

#include "core/heap.h"

void *vfs_heap_alloc(const vfslam_config *config, size_t bytes)
{
    if (bytes == 0) bytes = 1;
    return config->alloc ? config->alloc(config->alloc_user, bytes) : malloc(bytes);
}

void vfs_heap_free(const vfslam_config *config, void *block)
{
    if (!block) return;
    if (config->release) config->release(config->alloc_user, block);
    else free(block);
}
