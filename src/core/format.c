/* The core's own printf subset (format.h): integers, strings and %g, bounded, no heap. */
#include <math.h>
#include <stdint.h>

#include "core/format.h"

#if defined(__clang__)
/* the error-free product below must not be fused into a multiply-add */
#pragma STDC FP_CONTRACT OFF
#endif

#define VFS_FORMAT_MAX_DIGITS 15

/* %u reads an unsigned int, and the callers pass uint32_t to it (format.h) */
typedef char vfs_format_uint32_is_unsigned_sized[sizeof(uint32_t) == sizeof(unsigned) ? 1 : -1];

typedef struct {
    char *dst;
    size_t cap, len;
} vfs_out;

static void put_char(vfs_out *o, char c)
{
    if (o->len + 1 < o->cap) o->dst[o->len++] = c;
}

static void put_string(vfs_out *o, const char *s)
{
    while (*s) put_char(o, *s++);
}

static void put_unsigned(vfs_out *o, unsigned long long v)
{
    char digits[24];
    int n = 0;
    do {
        digits[n++] = (char)('0' + (int)(v % 10u));
        v /= 10u;
    } while (v != 0);
    while (n > 0) put_char(o, digits[--n]);
}

static void put_signed(vfs_out *o, long long v)
{
    if (v < 0) {
        put_char(o, '-');
        /* -(v + 1) + 1: no overflow at LLONG_MIN */
        put_unsigned(o, (unsigned long long)(-(v + 1)) + 1u);
    } else {
        put_unsigned(o, (unsigned long long)v);
    }
}

/* --- %g ------------------------------------------------------------------------------------ */

/* 10^0 .. 10^22: every one exactly representable in a double */
static const double k_pow10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                   1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                   1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/* Veltkamp's split: a = h + l with h, l of 26 bits at most. */
static void split(double a, double *h, double *l)
{
    double c = 134217729.0 * a; /* 2^27 + 1 */
    double big = c - a;
    *h = c - big;
    *l = a - *h;
}

/* Dekker's product: a * b = p + e exactly (no overflow, no underflow assumed). */
static void two_product(double a, double b, double *p, double *e)
{
    double ah, al, bh, bl;
    *p = a * b;
    split(a, &ah, &al);
    split(b, &bh, &bl);
    *e = ((ah * bh - *p) + ah * bl + al * bh) + al * bl;
}

/* round(x * 10^k) to an integer, ties to even, for x > 0.  With |k| <= 22 the scaled value is
 * hi + lo exactly (a product, or a quotient and its remainder), so the rounding is decided on the
 * exact value; larger |k| first scale by 10^22 steps, each rounded. */
static uint64_t scaled_round(double x, int k)
{
    double hi, lo, f, d;
    int up;
    while (k > 22) {
        x *= 1e22;
        k -= 22;
    }
    while (k < -22) {
        x /= 1e22;
        k += 22;
    }
    if (k >= 0) {
        two_product(x, k_pow10[k], &hi, &lo);
    } else {
        double s = k_pow10[-k], p, pe;
        hi = x / s;
        two_product(hi, s, &p, &pe);
        lo = ((x - p) - pe) / s; /* x - p is exact (Sterbenz); only lo's sign and size matter */
    }
    f = floor(hi);
    d = (hi - f) - 0.5; /* exact: hi - f and the half are multiples of hi's last place */
    if (d > 0) up = 1;
    else if (d < 0) up = 0;
    else if (lo != 0) up = lo > 0;
    else up = fmod(f, 2.0) != 0.0; /* a true tie: to even */
    return (uint64_t)f + (uint64_t)up;
}

static void put_double(vfs_out *o, double x, int precision)
{
    static const uint64_t pow10u[VFS_FORMAT_MAX_DIGITS + 1] = {
        1u, 10u, 100u, 1000u, 10000u, 100000u, 1000000u, 10000000u, 100000000u, 1000000000u,
        10000000000u, 100000000000u, 1000000000000u, 10000000000000u, 100000000000000u,
        1000000000000000u};
    char digits[VFS_FORMAT_MAX_DIGITS];
    int e, i, n, tries;
    uint64_t m;
    if (isnan(x)) {
        put_string(o, signbit(x) ? "-nan" : "nan");
        return;
    }
    if (signbit(x)) {
        put_char(o, '-');
        x = -x;
    }
    if (isinf(x)) {
        put_string(o, "inf");
        return;
    }
    if (x == 0.0) {
        put_char(o, '0');
        return;
    }
    if (precision < 1) precision = 1;
    if (precision > VFS_FORMAT_MAX_DIGITS) precision = VFS_FORMAT_MAX_DIGITS;
    /* the decimal exponent of x after rounding to `precision` digits: log10 may be one off near
     * a power of ten, and rounding may carry into the next power */
    e = (int)floor(log10(x));
    m = scaled_round(x, precision - 1 - e);
    for (tries = 0; tries < 4; tries++) {
        if (m >= pow10u[precision]) e++;
        else if (m < pow10u[precision - 1]) e--;
        else break;
        m = scaled_round(x, precision - 1 - e);
    }
    for (i = precision - 1; i >= 0; i--) {
        digits[i] = (char)('0' + (int)(m % 10u));
        m /= 10u;
    }
    n = precision; /* significant digits, trailing zeros dropped (no '#' flag) */
    while (n > 1 && digits[n - 1] == '0') n--;
    if (e < -4 || e >= precision) {
        put_char(o, digits[0]);
        if (n > 1) {
            put_char(o, '.');
            for (i = 1; i < n; i++) put_char(o, digits[i]);
        }
        put_char(o, 'e');
        put_char(o, e < 0 ? '-' : '+');
        if (e < 0) e = -e;
        if (e < 10) put_char(o, '0');
        put_unsigned(o, (unsigned long long)e);
    } else if (e >= 0) {
        for (i = 0; i <= e; i++) put_char(o, i < n ? digits[i] : '0');
        if (n > e + 1) {
            put_char(o, '.');
            for (i = e + 1; i < n; i++) put_char(o, digits[i]);
        }
    } else {
        put_string(o, "0.");
        for (i = 0; i < -e - 1; i++) put_char(o, '0');
        for (i = 0; i < n; i++) put_char(o, digits[i]);
    }
}

/* --- the conversion loop ---------------------------------------------------------------- */

size_t vfs_vformat(char *dst, size_t cap, const char *fmt, va_list ap)
{
    vfs_out o;
    o.dst = dst;
    o.cap = cap;
    o.len = 0;
    if (cap == 0) return 0;
    while (*fmt) {
        const char *spec = fmt;
        int longs = 0, size = 0, precision = -1;
        if (*fmt != '%') {
            put_char(&o, *fmt++);
            continue;
        }
        fmt++;
        if (*fmt == '.') {
            precision = 0;
            for (fmt++; *fmt >= '0' && *fmt <= '9'; fmt++)
                if (precision < 100) precision = precision * 10 + (*fmt - '0');
        }
        if (*fmt == 'z') {
            size = 1;
            fmt++;
        } else {
            while (*fmt == 'l' && longs < 2) {
                longs++;
                fmt++;
            }
        }
        switch (*fmt) {
        case 'd':
        case 'i':
            if (size) goto verbatim; /* %zd: not used */
            put_signed(&o, longs == 2 ? va_arg(ap, long long)
                           : longs == 1 ? (long long)va_arg(ap, long)
                                        : (long long)va_arg(ap, int));
            break;
        case 'u':
            put_unsigned(&o, size ? (unsigned long long)va_arg(ap, size_t)
                             : longs == 2 ? va_arg(ap, unsigned long long)
                             : longs == 1 ? (unsigned long long)va_arg(ap, unsigned long)
                                          : (unsigned long long)va_arg(ap, unsigned));
            break;
        case 's': {
            const char *s;
            if (size || longs) goto verbatim;
            s = va_arg(ap, const char *);
            put_string(&o, s ? s : "(null)");
            break;
        }
        case 'g':
            if (size || longs > 1) goto verbatim;
            put_double(&o, va_arg(ap, double), precision < 0 ? 6 : precision);
            break;
        case '%':
            if (spec + 1 != fmt) goto verbatim;
            put_char(&o, '%');
            break;
        default:
        verbatim:
            /* not a conversion of this subset: copy it as written (its argument, if any, is not
             * consumed; the format attribute on the callers keeps such a call from compiling) */
            while (spec <= fmt && *spec) put_char(&o, *spec++);
            if (*fmt == '\0') {
                o.dst[o.len] = '\0';
                return o.len;
            }
            break;
        }
        fmt++;
    }
    o.dst[o.len] = '\0';
    return o.len;
}

size_t vfs_format(char *dst, size_t cap, const char *fmt, ...)
{
    va_list ap;
    size_t n;
    va_start(ap, fmt);
    n = vfs_vformat(dst, cap, fmt, ap);
    va_end(ap);
    return n;
}
