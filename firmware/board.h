/* The test image's board support for QEMU's mps2-an386 (board.c): semihosting output and exit,
 * the SysTick tick counter, the heap behind newlib's malloc (_sbrk) with a limit the test moves,
 * and stack painting.  Not part of the library: the core needs none of it. */
#ifndef VFSLAM_FIRMWARE_BOARD_H
#define VFSLAM_FIRMWARE_BOARD_H

#include <stddef.h>
#include <stdint.h>

/* semihosting SYS_WRITE0: a NUL-terminated string to the host's stdout */
void fw_puts(const char *s);
/* semihosting SYS_EXIT_EXTENDED: end the emulation with this exit status (never returns) */
void fw_exit(int status);

/* SysTick ticks since fw_ticks_start(), at the processor clock (25 MHz on mps2-an386); a
 * 24-bit counter whose wraps its interrupt counts */
void fw_ticks_start(void);
uint64_t fw_ticks(void);
/* 1 when the DWT cycle counter counts (QEMU does not model it: 0) */
int fw_dwt_counts(void);

/* the heap: _sbrk hands out [__heap_start, __heap_end); fw_heap_limit(n) lets the break grow to
 * at most n bytes above __heap_start from now on (SIZE_MAX: all of it) */
void fw_heap_limit(size_t bytes);
size_t fw_heap_used(void); /* the break, in bytes above __heap_start */
size_t fw_heap_size(void);
/* blocks malloc, calloc and realloc gave out and free did not take back yet (the image links
 * with --wrap for the four, so every caller's blocks are counted: the core's and CSparse's) */
long fw_live_blocks(void);

/* the deepest main-stack use of fn(arg), in bytes below the caller's stack pointer: paints the
 * free stack, runs fn with interrupts masked, finds the lowest word it changed */
size_t fw_stack_use(void (*fn)(void *), void *arg);
size_t fw_stack_size(void);

#endif /* VFSLAM_FIRMWARE_BOARD_H */
