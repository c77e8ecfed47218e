/* Board support of the test image (board.h): vectors, reset, semihosting, SysTick, _sbrk. */
#include <errno.h>
#include <stdint.h>
#include <string.h>

#include "board.h"

/* the linker script's symbols (mps2_an386.ld) */
extern uint32_t __data_start[], __data_end[], __data_load[], __bss_start[], __bss_end[];
extern unsigned char __heap_start[], __heap_end[];
extern uint32_t __stack_limit[], __stack_top[];

int main(void);
void fw_reset(void);
void *_sbrk(ptrdiff_t increment);

#define REG(a) (*(volatile uint32_t *)(uintptr_t)(a))
#define SCB_CPACR 0xE000ED88u
#define SYST_CSR 0xE000E010u
#define SYST_RVR 0xE000E014u
#define SYST_CVR 0xE000E018u
#define DEMCR 0xE000EDFCu
#define DWT_CTRL 0xE0001000u
#define DWT_CYCCNT 0xE0001004u

/* --- semihosting (ARM's "bkpt 0xab" interface, QEMU -semihosting-config enable=on) ------------- */

static int semihost(int op, void *arg)
{
    register int r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void fw_puts(const char *s)
{
    semihost(0x04, (void *)(uintptr_t)s); /* SYS_WRITE0 */
}

void fw_exit(int status)
{
    /* SYS_EXIT_EXTENDED: {ADP_Stopped_ApplicationExit, status} reaches the host as QEMU's exit
     * status; SYS_EXIT (0x18) as the fallback says only success or failure */
    uint32_t block[2];
    block[0] = 0x20026u;
    block[1] = (uint32_t)status;
    semihost(0x20, block);
    semihost(0x18, (void *)(uintptr_t)(status == 0 ? 0x20026u : 0x20024u));
    for (;;) {
    }
}

/* --- vectors and reset ----------------------------------------------------------------------- */

static volatile uint32_t g_systick_wraps;

static void fault(void)
{
    fw_puts("FAIL: processor fault (HardFault, MemManage, BusFault or UsageFault)\n");
    fw_exit(3);
}

static void systick(void)
{
    g_systick_wraps++;
}

static void unused(void)
{
    fw_puts("FAIL: unexpected exception\n");
    fw_exit(3);
}

/* vectors 1..15 (vector 0, the initial stack pointer, is the linker script's) */
typedef void (*fw_vector)(void);
__attribute__((section(".vectors"), used)) static const fw_vector k_vectors[15] = {
    fw_reset, unused, fault, fault, fault, fault, 0, 0, 0, 0, unused, unused, 0, unused, systick};

void fw_reset(void)
{
    size_t n;
    n = (size_t)((char *)__data_end - (char *)__data_start);
    memcpy(__data_start, __data_load, n);
    memset(__bss_start, 0, (size_t)((char *)__bss_end - (char *)__bss_start));
    REG(SCB_CPACR) |= 0xFu << 20; /* CP10 and CP11: the FPU, full access */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    fw_exit(main());
}

/* --- ticks ------------------------------------------------------------------------------------ */

void fw_ticks_start(void)
{
    REG(SYST_CSR) = 0;
    g_systick_wraps = 0;
    REG(SYST_RVR) = 0xFFFFFFu;
    REG(SYST_CVR) = 0;
    REG(SYST_CSR) = 7u; /* processor clock, interrupt on wrap, enabled */
    while (REG(SYST_CVR) == 0) { /* until the first reload: counting from 0xFFFFFF */
    }
    g_systick_wraps = 0;
}

uint64_t fw_ticks(void)
{
    uint32_t wraps, now;
    do {
        wraps = g_systick_wraps;
        now = REG(SYST_CVR);
    } while (wraps != g_systick_wraps);
    return (uint64_t)wraps * 0x1000000u + (0xFFFFFFu - now);
}

int fw_dwt_counts(void)
{
    uint32_t a, b;
    volatile int k;
    REG(DEMCR) |= 1u << 24; /* TRCENA */
    REG(DWT_CTRL) |= 1u;    /* CYCCNTENA */
    a = REG(DWT_CYCCNT);
    for (k = 0; k < 100; k++) {
    }
    b = REG(DWT_CYCCNT);
    return a != b;
}

/* --- the heap --------------------------------------------------------------------------------- */

static size_t g_break, g_limit = SIZE_MAX;

void *_sbrk(ptrdiff_t increment)
{
    size_t size = (size_t)(__heap_end - __heap_start), cap = g_limit < size ? g_limit : size;
    void *old = __heap_start + g_break;
    if (increment < 0 ? (size_t)-increment > g_break : (size_t)increment > cap - g_break) {
        errno = ENOMEM;
        return (void *)-1;
    }
    g_break += (size_t)increment;
    return old;
}

static long g_live;

void *__real_malloc(size_t bytes);
void *__real_calloc(size_t count, size_t bytes);
void *__real_realloc(void *block, size_t bytes);
void __real_free(void *block);
void *__wrap_malloc(size_t bytes);
void *__wrap_calloc(size_t count, size_t bytes);
void *__wrap_realloc(void *block, size_t bytes);
void __wrap_free(void *block);

void *__wrap_malloc(size_t bytes)
{
    void *p = __real_malloc(bytes);
    if (p) g_live++;
    return p;
}

void *__wrap_calloc(size_t count, size_t bytes)
{
    void *p = __real_calloc(count, bytes);
    if (p) g_live++;
    return p;
}

void *__wrap_realloc(void *block, size_t bytes)
{
    void *p = __real_realloc(block, bytes);
    if (p && !block) g_live++;
    return p;
}

void __wrap_free(void *block)
{
    if (block) g_live--;
    __real_free(block);
}

long fw_live_blocks(void)
{
    return g_live;
}

void fw_heap_limit(size_t bytes)
{
    g_limit = bytes;
}

size_t fw_heap_used(void)
{
    return g_break;
}

size_t fw_heap_size(void)
{
    return (size_t)(__heap_end - __heap_start);
}

/* --- stack painting --------------------------------------------------------------------------- */

#define FW_PAINT 0xA5C3E187u

size_t fw_stack_use(void (*fn)(void *), void *arg)
{
    uint32_t *sp, *p;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    __asm__ volatile("cpsid i" ::: "memory");
    /* everything below this function's frame (nothing runs there: interrupts are masked) */
    for (p = __stack_limit; p < sp; p++) *p = FW_PAINT;
    fn(arg);
    __asm__ volatile("cpsie i" ::: "memory");
    for (p = __stack_limit; p < sp && *p == FW_PAINT; p++) {
    }
    return (size_t)((char *)sp - (char *)p);
}

size_t fw_stack_size(void)
{
    return (size_t)((char *)__stack_top - (char *)__stack_limit);
}
