/*
 * The tests' one fault-injecting allocator.  Linking tests/support/fault_alloc.c into a test
 * executable (tests/CMakeLists.txt: vfslam_test(... FAULT_ALLOC)) replaces malloc, calloc,
 * realloc and free for the whole process: the executable's definitions take precedence over every
 * shared library's, so CSparse's and libc's own allocations come here too.  The wrappers forward
 * to glibc's __libc_* entry points, or to AddressSanitizer's interceptors in a sanitizer build, so
 * the same failures can be injected in both builds.
 *
 * While armed, every allocation call (malloc, calloc, realloc to a non-zero size) is counted, and
 * the fail_at-th one fails (returns NULL with errno = ENOMEM; a failed realloc leaves its block
 * allocated), and with `persistent` every call after it too.  The live figure is the usable size
 * of the blocks handed out and not yet freed, so "nothing leaked" is live before == live after;
 * it counts from the first vt_alloc_arm() or vt_alloc_live() call (inside main: before it, a
 * sanitizer runtime may not answer size queries yet).
 *
 * Not for tools/heap_meter.c's job (measuring a program's heap peak without changing it): that
 * one ships in vfslam-solve; this one exists only to make allocations fail.  Single-threaded.
 */
#ifndef VFSLAM_TEST_FAULT_ALLOC_H
#define VFSLAM_TEST_FAULT_ALLOC_H

#include <stddef.h>

/** Count allocation calls from now on; fail the fail_at-th (0: none), and every later one if
 *  persistent. */
void vt_alloc_arm(unsigned long fail_at, int persistent);
/** Stop counting and failing. */
void vt_alloc_disarm(void);
/** Allocation calls since the last vt_alloc_arm(). */
unsigned long vt_alloc_calls(void);
/** Calls made to fail since the last vt_alloc_arm(). */
unsigned long vt_alloc_failed(void);
/** Usable bytes of the live blocks the wrappers handed out. */
size_t vt_alloc_live(void);

#endif
