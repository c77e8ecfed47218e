/* The tests' fault-injecting allocator: see fault_alloc.h. */
#define _GNU_SOURCE 1 /* malloc_usable_size */

#include "fault_alloc.h"

#include <errno.h>
#include <malloc.h>
#include <stdlib.h>

#if defined(__SANITIZE_ADDRESS__)
#define VT_ALLOC_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define VT_ALLOC_ASAN 1
#endif
#endif

#ifdef VT_ALLOC_ASAN
/* ASan owns the heap: forward to its interceptors (what malloc would have called). */
void *__interceptor_malloc(size_t bytes);
void *__interceptor_calloc(size_t count, size_t bytes);
void *__interceptor_realloc(void *p, size_t bytes);
void __interceptor_free(void *p);
size_t __sanitizer_get_allocated_size(const volatile void *p);
#define REAL_MALLOC __interceptor_malloc
#define REAL_CALLOC __interceptor_calloc
#define REAL_REALLOC __interceptor_realloc
#define REAL_FREE __interceptor_free
#define USABLE(p) __sanitizer_get_allocated_size(p)
#else
extern void *__libc_malloc(size_t bytes);
extern void *__libc_calloc(size_t count, size_t bytes);
extern void *__libc_realloc(void *p, size_t bytes);
extern void __libc_free(void *p);
#define REAL_MALLOC __libc_malloc
#define REAL_CALLOC __libc_calloc
#define REAL_REALLOC __libc_realloc
#define REAL_FREE __libc_free
#define USABLE(p) malloc_usable_size(p)
#endif

static struct {
    int ready;                /* a vt_alloc_* call came: main() runs, so the sanitizer runtime is
                                 up and sizes can be asked (before main, ASan may not be) */
    int armed;                /* counting (and maybe failing) allocation calls */
    unsigned long calls;      /* allocation calls since armed */
    unsigned long fail_at;    /* 0: none fails; k: the k-th call fails */
    int persistent;           /* and every call after it */
    unsigned long failed;     /* calls made to fail */
    size_t live;              /* usable bytes of the live blocks the wrappers handed out */
} g_alloc;

static int alloc_should_fail(void)
{
    if (!g_alloc.armed) return 0;
    ++g_alloc.calls;
    if (g_alloc.fail_at != 0 &&
        (g_alloc.calls == g_alloc.fail_at || (g_alloc.persistent && g_alloc.calls > g_alloc.fail_at))) {
        ++g_alloc.failed;
        return 1;
    }
    return 0;
}

static void live_sub(size_t bytes)
{
    g_alloc.live = bytes < g_alloc.live ? g_alloc.live - bytes : 0;
}

/* Usable size of a block, once it may be asked. */
static size_t usable(void *p)
{
    return g_alloc.ready && p != NULL ? USABLE(p) : 0;
}

void *malloc(size_t bytes)
{
    void *p;
    if (alloc_should_fail()) {
        errno = ENOMEM;
        return NULL;
    }
    p = REAL_MALLOC(bytes);
    g_alloc.live += usable(p);
    return p;
}

void *calloc(size_t count, size_t bytes)
{
    void *p;
    if (alloc_should_fail()) {
        errno = ENOMEM;
        return NULL;
    }
    p = REAL_CALLOC(count, bytes);
    g_alloc.live += usable(p);
    return p;
}

void *realloc(void *p, size_t bytes)
{
    size_t old = usable(p);
    void *q;
    if (bytes != 0 && alloc_should_fail()) {
        errno = ENOMEM;
        return NULL; /* p stays allocated, as a failed realloc leaves it */
    }
    q = REAL_REALLOC(p, bytes);
    if (q != NULL) {
        live_sub(old);
        g_alloc.live += usable(q);
    } else if (p != NULL && bytes == 0) {
        live_sub(old);
    }
    return q;
}

void free(void *p)
{
    if (p == NULL) return;
    live_sub(usable(p));
    REAL_FREE(p);
}

void vt_alloc_arm(unsigned long fail_at, int persistent)
{
    g_alloc.ready = 1;
    g_alloc.calls = 0;
    g_alloc.failed = 0;
    g_alloc.fail_at = fail_at;
    g_alloc.persistent = persistent;
    g_alloc.armed = 1;
}

void vt_alloc_disarm(void)
{
    g_alloc.armed = 0;
    g_alloc.fail_at = 0;
}

unsigned long vt_alloc_calls(void)
{
    return g_alloc.calls;
}

unsigned long vt_alloc_failed(void)
{
    return g_alloc.failed;
}

size_t vt_alloc_live(void)
{
    g_alloc.ready = 1;
    return g_alloc.live;
}
