/*
 * A heap meter for the tools and tests: linking tools/heap_meter.c into an executable replaces
 * malloc, calloc, realloc, free and the aligned allocators with thin wrappers over glibc's own
 * (__libc_malloc ...) that count bytes.  The executable's definitions take precedence over every
 * shared library's, so allocations inside libcxsparse.so and libc itself are counted too: that is
 * how the project measures the heap a solve uses.
 *
 * Bytes are malloc_usable_size() of each block (what the allocator really handed out, not what was
 * asked for).  The counters are plain size_t: correct for single-threaded programs only (the
 * allocations themselves stay thread-safe; only the figures could race).  Under AddressSanitizer
 * the wrappers are not defined and the figures come from ASan's allocation hooks instead.
 *
 * glibc-specific (it relies on the __libc_* entry points).
 */
#ifndef VFSLAM_HEAP_METER_H
#define VFSLAM_HEAP_METER_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Start a measurement: the call count becomes 0 and the peak becomes the current bytes. */
void vfslam_heap_meter_reset(void);

/** Largest number of live heap bytes since the last reset (or program start). */
size_t vfslam_heap_meter_peak(void);

/** Live heap bytes now (blocks allocated while the meter was linked in and not yet freed). */
size_t vfslam_heap_meter_current(void);

/** Allocation calls (malloc, calloc, realloc to a non-zero size, aligned variants) since reset. */
size_t vfslam_heap_meter_calls(void);

#ifdef __cplusplus
}
#endif

#endif /* VFSLAM_HEAP_METER_H */
