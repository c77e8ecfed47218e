/*
 * The solve's heap (DESIGN.md "Solve memory"): every block the library itself takes goes through
 * the caller's allocator (config.alloc / config.release; NULL: libc's malloc and free), and every
 * factorisation's live bytes are predicted from its symbolic analysis before its numeric phase,
 * counted into the solve's bound and checked against config.max_solve_bytes.
 *
 * CSparse (Debian's libcxsparse.so) calls libc's malloc itself and takes no hook: its blocks are
 * outside the caller's allocator, and inside the prediction (vfs_heap_block models glibc's
 * rounding of each of them).
 */
#ifndef VFSLAM_CORE_HEAP_H
#define VFSLAM_CORE_HEAP_H

#include <stddef.h>

#include "core/internal.h"

/* config.alloc or malloc; NULL for 0 bytes is never returned (one byte is asked for instead) */
void *vfs_heap_alloc(const vfslam_config *config, size_t bytes);
/* count x size bytes, zeroed; NULL on overflow */
void *vfs_heap_calloc(const vfslam_config *config, size_t count, size_t size);
/* config.release or free; NULL is a no-op */
void vfs_heap_free(const vfslam_config *config, void *block);

/* What glibc's malloc holds for a block of `bytes`: the request and its 8-byte header rounded up
 * to 16 (32 at least), or, from the mmap threshold (128 KiB) up, to whole 4 KiB pages.  An upper
 * bound on malloc_usable_size() of the block, which is what the heap meter counts. */
size_t vfs_heap_block(size_t bytes);
/* vfs_heap_block of `count` elements of `size` (CSparse's cs_malloc asks for at least one) */
size_t vfs_heap_array(size_t count, size_t size);

/* A stage's own arrays: vfs_heap_alloc / vfs_heap_calloc / vfs_heap_free through S->config, each
 * block's footprint counted as held in the solve's account (S->heap->held) while it lives, so that
 * every prediction made meanwhile includes it.  vfs_stage_free is given the size asked for. */
void *vfs_stage_alloc(const vfs_stage *S, size_t bytes);
void *vfs_stage_calloc(const vfs_stage *S, size_t count, size_t size);
void vfs_stage_free(const vfs_stage *S, void *block, size_t bytes);

/* A stage's factorisation will hold `bytes` of heap at its peak (its prediction, made after its
 * symbolic analysis and before its numeric phase): counted into the solve's bound
 * (S->heap->predicted, with what the stages hold beside it, S->heap->held) and refused with SOLVE_MEMORY_LIMIT, naming the stage, the bytes and the
 * limit, when above config.max_solve_bytes. */
int vfs_heap_admit(const vfs_stage *S, size_t bytes, const char *stage);

#endif /* VFSLAM_CORE_HEAP_H */
