/*
 * Heap meter: see heap_meter.h.  The wrappers forward to glibc's real allocator and only keep
 * three plain counters, so they cannot change what a measured program does.
 */
#define _GNU_SOURCE 1 /* malloc_usable_size, memalign, valloc, pvalloc */

#include "heap_meter.h"

#include <errno.h>
#include <malloc.h>
#include <stdint.h>
#include <stdlib.h>

static size_t g_current; /* live usable bytes */
static size_t g_peak;    /* max of g_current since reset */
static size_t g_calls;   /* allocation calls since reset */

static void meter_add(size_t bytes)
{
    g_current += bytes;
    if (g_current > g_peak)
        g_peak = g_current;
}

/* Saturating: a block allocated before a reset-free start (or by a bypassing path) never makes
 * the figure wrap around. */
static void meter_sub(size_t bytes)
{
    g_current = bytes < g_current ? g_current - bytes : 0;
}

void vfslam_heap_meter_reset(void)
{
    g_calls = 0;
    g_peak = g_current;
}

size_t vfslam_heap_meter_peak(void)
{
    return g_peak;
}

size_t vfslam_heap_meter_current(void)
{
    return g_current;
}

size_t vfslam_heap_meter_calls(void)
{
    return g_calls;
}

#if defined(__SANITIZE_ADDRESS__)
#define VFS_METER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define VFS_METER_ASAN 1
#endif
#endif

#ifdef VFS_METER_ASAN
/* ASan owns malloc: replacing it would hand ASan blocks to glibc.  Count through its hooks. */
int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void *, size_t),
                                              void (*free_hook)(const volatile void *));
size_t __sanitizer_get_allocated_size(const volatile void *p);

static void on_malloc(const volatile void *p, size_t bytes)
{
    (void)bytes;
    ++g_calls;
    meter_add(__sanitizer_get_allocated_size(p));
}

/* ASan runs free hooks while the block is still allocated, so its size is still known. */
static void on_free(const volatile void *p)
{
    meter_sub(__sanitizer_get_allocated_size(p));
}

__attribute__((constructor)) static void install_hooks(void)
{
    __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free);
}

#else /* glibc interposition */

extern void *__libc_malloc(size_t bytes);
extern void *__libc_calloc(size_t count, size_t bytes);
extern void *__libc_realloc(void *p, size_t bytes);
extern void __libc_free(void *p);
extern void *__libc_memalign(size_t alignment, size_t bytes);
extern void *__libc_valloc(size_t bytes);
extern void *__libc_pvalloc(size_t bytes);

/* Not declared in C99 mode, but libraries built for newer C call them. */
void *aligned_alloc(size_t alignment, size_t bytes);
void *reallocarray(void *p, size_t count, size_t bytes);

/* Count one fresh block (NULL: a failed call, nothing to count). */
static void *counted(void *p)
{
    ++g_calls;
    if (p != NULL)
        meter_add(malloc_usable_size(p));
    return p;
}

void *malloc(size_t bytes)
{
    return counted(__libc_malloc(bytes));
}

void *calloc(size_t count, size_t bytes)
{
    return counted(__libc_calloc(count, bytes));
}

/* realloc(NULL, n) is malloc; glibc's realloc(p, 0) frees p and returns NULL; a failed realloc
 * leaves p allocated. */
void *realloc(void *p, size_t bytes)
{
    size_t old = p != NULL ? malloc_usable_size(p) : 0;
    void *q = __libc_realloc(p, bytes);
    if (q != NULL) {
        ++g_calls;
        meter_sub(old);
        meter_add(malloc_usable_size(q));
    } else if (p != NULL && bytes == 0) {
        meter_sub(old);
    } else if (bytes != 0) {
        ++g_calls;
    }
    return q;
}

void *reallocarray(void *p, size_t count, size_t bytes)
{
    if (bytes != 0 && count > SIZE_MAX / bytes) {
        errno = ENOMEM;
        return NULL;
    }
    return realloc(p, count * bytes);
}

void free(void *p)
{
    if (p == NULL)
        return;
    meter_sub(malloc_usable_size(p));
    __libc_free(p);
}

void *memalign(size_t alignment, size_t bytes)
{
    return counted(__libc_memalign(alignment, bytes));
}

void *aligned_alloc(size_t alignment, size_t bytes)
{
    return counted(__libc_memalign(alignment, bytes));
}

void *valloc(size_t bytes)
{
    return counted(__libc_valloc(bytes));
}

void *pvalloc(size_t bytes)
{
    return counted(__libc_pvalloc(bytes));
}

/* POSIX: a power-of-two multiple of sizeof(void *), else EINVAL; *out untouched on failure. */
int posix_memalign(void **out, size_t alignment, size_t bytes)
{
    void *p;
    if (alignment % sizeof(void *) != 0 || (alignment & (alignment - 1)) != 0 || alignment == 0)
        return EINVAL;
    p = counted(__libc_memalign(alignment, bytes));
    if (p == NULL)
        return ENOMEM;
    *out = p;
    return 0;
}

#endif /* VFS_METER_ASAN */
