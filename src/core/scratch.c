/* The solve scratch: a bump allocator over the arena's last region, reset at the start of each
 * solve (DESIGN.md "Arena layout").  A leaf: it knows nothing of what the stages put there; the
 * plan of how much they need is solve/plan.c's. */
#include "core/internal.h"

void vfs_scratch_reset(vfs_scratch *s)
{
    s->used = 0;
}

/* 16-byte aligned, as every region of the arena; NULL when the scratch is full */
void *vfs_scratch_alloc(vfs_scratch *s, size_t bytes)
{
    size_t start = vfs_align16(s->used);
    size_t end = vfs_size_add(start, bytes ? bytes : 1);
    if (start == SIZE_MAX || end > s->size) return NULL;
    s->used = end;
    if (end > s->peak) s->peak = end;
    return s->base + start;
}
