/* The core's own message formatter: the printf subset that the error messages and the edge-status
 * reasons use, with no heap, no locale, no printf family, and a small bounded stack (no buffer
 * larger than 24 bytes), so that the error path runs on a microcontroller.
 *
 * Conversions (anything else is copied to the output as written, so a slip shows in the text):
 *   %d %i            int, long (%ld), long long (%lld)
 *   %u               unsigned, unsigned long (%lu), unsigned long long (%llu), size_t (%zu)
 *   %s               a string (NULL prints "(null)")
 *   %g, %.Ng         a double with N significant digits (default 6, 0 means 1, at most 15), as
 *                    C's %g: the shorter of fixed and exponent form (exponent when it is below -4
 *                    or at least N), trailing zeros dropped, "e+XX" with at least two exponent
 *                    digits; "nan", "-nan", "inf", "-inf"
 *   %%               a percent sign
 * No flags, no field width.
 *
 * %g precision: the digits are the exact binary value rounded to N digits, ties to even, as glibc
 * prints them, for 10^(N-23) <= |x| < 10^(N+22) (1e-17 .. 1e28 at the default 6 digits): the
 * value is scaled by an exactly representable power of ten with an error-free product or
 * remainder (Dekker), so the rounding decision is exact.  Outside that range the scaling takes
 * two steps and the last digit may differ by one from correct rounding.
 *
 * Output is bounded: at most cap - 1 characters and a terminating NUL are written (nothing when
 * cap is 0); the return value is the number of characters written, not counting the NUL. */
#ifndef VFSLAM_CORE_FORMAT_H
#define VFSLAM_CORE_FORMAT_H

#include <stdarg.h>
#include <stddef.h>

/* The callers' formats are checked as printf's on the host builds.  The firmware build
 * (firmware/CMakeLists.txt) defines VFS_FORMAT_UNCHECKED: there uint32_t is unsigned long, which
 * the project passes to %u (same size and passing convention on every target it builds for;
 * format.c asserts the size), and printf's check would refuse it. */
#if defined(__GNUC__) && !defined(VFS_FORMAT_UNCHECKED)
#define VFS_FORMAT_CHECK(f, a) __attribute__((format(printf, f, a)))
#else
#define VFS_FORMAT_CHECK(f, a)
#endif

size_t vfs_format(char *dst, size_t cap, const char *fmt, ...) VFS_FORMAT_CHECK(3, 4);
size_t vfs_vformat(char *dst, size_t cap, const char *fmt, va_list ap);

#endif /* VFSLAM_CORE_FORMAT_H */
