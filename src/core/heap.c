/* The solve's heap: the caller's allocator, glibc's block sizes, the limit (heap.h). */
#include <stdlib.h>
#include <string.h>

#include "core/heap.h"

void *vfs_heap_alloc(const vfslam_config *config, size_t bytes)
{
    if (bytes == 0) bytes = 1;
    if (config && config->alloc) return config->alloc(config->alloc_user, bytes);
    return malloc(bytes);
}

void *vfs_heap_calloc(const vfslam_config *config, size_t count, size_t size)
{
    void *p;
    if (size != 0 && count > SIZE_MAX / size) return NULL;
    p = vfs_heap_alloc(config, count * size);
    if (p && count != 0 && size != 0) memset(p, 0, count * size);
    return p;
}

void vfs_heap_free(const vfslam_config *config, void *block)
{
    if (!block) return;
    if (config && config->release) config->release(config->alloc_user, block);
    else free(block);
}

#define VFS_MMAP_THRESHOLD ((size_t)128 * 1024)

size_t vfs_heap_block(size_t bytes)
{
    if (bytes >= VFS_MMAP_THRESHOLD - 32) /* mmap'd: header 16, whole pages */
        return vfs_size_add(bytes, 16 + 4095) & ~(size_t)4095;
    bytes = (bytes + 8 + 15) & ~(size_t)15;
    return bytes < 32 ? 32 : bytes;
}

size_t vfs_heap_array(size_t count, size_t size)
{
    return vfs_heap_block(vfs_size_mul(count ? count : 1, size));
}

/* n with a space every three digits, "13 712 384" */
static void grouped(size_t n, char out[32])
{
    char digits[24];
    int len = 0, k, o = 0;
    do { digits[len++] = (char)('0' + (int)(n % 10)); n /= 10; } while (n && len < 23);
    for (k = len - 1; k >= 0; --k) {
        out[o++] = digits[k];
        if (k > 0 && k % 3 == 0) out[o++] = ' ';
    }
    out[o] = '\0';
}

void *vfs_stage_alloc(const vfs_stage *S, size_t bytes)
{
    void *p = vfs_heap_alloc(S->config, bytes);
    if (p && S->heap) S->heap->held = vfs_size_add(S->heap->held, vfs_heap_block(bytes));
    return p;
}

void *vfs_stage_calloc(const vfs_stage *S, size_t count, size_t size)
{
    void *p = vfs_heap_calloc(S->config, count, size);
    if (p && S->heap) S->heap->held = vfs_size_add(S->heap->held, vfs_heap_block(count * size));
    return p;
}

void vfs_stage_free(const vfs_stage *S, void *block, size_t bytes)
{
    if (!block) return;
    vfs_heap_free(S->config, block);
    if (S->heap) {
        size_t b = vfs_heap_block(bytes);
        S->heap->held = S->heap->held > b ? S->heap->held - b : 0;
    }
}

int vfs_heap_admit(const vfs_stage *S, size_t bytes, const char *stage)
{
    size_t limit = S->config->max_solve_bytes;
    if (S->heap) bytes = vfs_size_add(bytes, S->heap->held);
    if (S->heap && bytes > S->heap->predicted) S->heap->predicted = bytes;
    if (limit != 0 && bytes > limit) {
        char need[32], have[32];
        grouped(bytes, need);
        grouped(limit, have);
        return vfs_stage_fail(S, VFSLAM_ERR_SOLVE_MEMORY_LIMIT,
                              "%s: needs %s bytes of heap, config.max_solve_bytes is %s", stage, need,
                              have);
    }
    return VFSLAM_OK;
}
