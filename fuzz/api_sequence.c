/*
 * The API-sequence decoder and the loader harness (fuzz/api_sequence.h), shared by the libFuzzer
 * targets and tests/test_hostile.c.  Only the public API is used (include/vfslam/vfslam.h, io.h):
 * the invariants are the header's promises, not the implementation's details.
 *
 * Input format (fuzz/README.md has the same with examples):
 *   byte 0  max_nodes = 1 + b % 16        byte 1  max_edges = 1 + b % 32
 *   byte 2  max_gps_fixes = b % 9         byte 3  bit 0: NULL config (defaults), else
 *           method (b >> 1) % 3, weighting (b >> 3) & 1, linear solver (b >> 4) & 1,
 *           outliers (b >> 5) & 1, policy (b >> 6) & 3
 *   then operations until the bytes run out: one opcode byte (b % 16) and its operands, each
 *   operand read by rd_*() below (a missing byte reads as 0).
 */
#define _POSIX_C_SOURCE 200809L

#include "api_sequence.h"
#include "bitwise.h"

#include "vfslam/io.h"
#include "vfslam/vfslam.h"

#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define VFZ_MAX_NODES 16u
#define VFZ_MAX_EDGES 32u
#define VFZ_MAX_GPS 8u
#define VFZ_PI 3.14159265358979323846

/* The loader harness refuses graphs above this size (the arena would be large; inputs that big
 * are not what a fuzzer explores, and the replayed seeds are far below it). */
#define VFZ_LOADER_MAX_ITEMS 200000u

/* A bit per error code, for "which codes may this function return". */
#define B(code) (1ul << (unsigned)(-(code)))
#define CODES_KEYFRAME                                                                       \
    (B(VFSLAM_OK) | B(VFSLAM_ERR_INVALID_ARGUMENT) | B(VFSLAM_ERR_NOT_FINITE) |              \
     B(VFSLAM_ERR_DUPLICATE_NODE) | B(VFSLAM_ERR_CAPACITY))
#define CODES_EDGE                                                                           \
    (B(VFSLAM_OK) | B(VFSLAM_ERR_INVALID_ARGUMENT) | B(VFSLAM_ERR_NOT_FINITE) |              \
     B(VFSLAM_ERR_NOT_POSITIVE_DEFINITE) | B(VFSLAM_ERR_SELF_LOOP) |                         \
     B(VFSLAM_ERR_UNKNOWN_NODE) | B(VFSLAM_ERR_CAPACITY))
#define CODES_GPS                                                                            \
    (B(VFSLAM_OK) | B(VFSLAM_ERR_INVALID_ARGUMENT) | B(VFSLAM_ERR_NOT_FINITE) |              \
     B(VFSLAM_ERR_BAD_GPS) | B(VFSLAM_ERR_UNKNOWN_NODE) | B(VFSLAM_ERR_CAPACITY) |           \
     B(VFSLAM_ERR_NOT_AVAILABLE))
#define CODES_SOLVE                                                                          \
    (B(VFSLAM_OK) | B(VFSLAM_ERR_DISCONNECTED) | B(VFSLAM_ERR_RANK_DEFICIENT) |              \
     B(VFSLAM_ERR_NUMERICAL) | B(VFSLAM_ERR_OUT_OF_MEMORY) | B(VFSLAM_ERR_EMPTY))
#define CODES_LOAD                                                                           \
    (CODES_KEYFRAME | CODES_EDGE | CODES_GPS | B(VFSLAM_ERR_IO) | B(VFSLAM_ERR_PARSE) |      \
     B(VFSLAM_ERR_OUT_OF_MEMORY))
#define CODES_SCAN                                                                           \
    (B(VFSLAM_OK) | B(VFSLAM_ERR_INVALID_ARGUMENT) | B(VFSLAM_ERR_IO) |                      \
     B(VFSLAM_ERR_PARSE) | B(VFSLAM_ERR_OUT_OF_MEMORY))

/* One text a message (src/core/error.c): the code's text once, at the start of the handle's
 * message.  1 when `msg` breaks that: the text before its first ": " comes again later, or the
 * code's text appears twice. */
static int message_repeats(const char *msg, int rc)
{
    const char *text = vfslam_strerror(rc), *colon = strstr(msg, ": "), *again;
    size_t head = colon != NULL ? (size_t)(colon - msg) : strlen(msg);
    for (again = colon; head > 0 && again != NULL; again = strstr(again + 1, ": "))
        if (strncmp(again + 2, msg, head) == 0 && (again[2 + head] == ':' || again[2 + head] == '\0'))
            return 1;
    again = strstr(msg, text);
    return again != NULL && strstr(again + strlen(text), text) != NULL;
}

/* io.h: after a failed load vfslam_last_error() is the code's text, then the report's message
 * without that text a second time ("text: path:line: detail" for the report's "path:line: text:
 * detail" or "path:line: detail").  The handle's message is 256 bytes, so a long one is cut: then
 * its start must match. */
static int message_holds(const char *last, const char *report, int rc)
{
    const char *text = vfslam_strerror(rc), *at;
    char want[512];
    size_t n = strlen(text), keep;
    if (strncmp(last, text, n) != 0) return 0;
    snprintf(want, sizeof want, "%s", report);
    at = strstr(want, text);
    if (at != NULL && at[n] == ':' && at[n + 1] == ' ')
        memmove(want + (at - want), at + n + 2, strlen(at + n + 2) + 1);
    if (strstr(last, want) != NULL) return 1;
    if (strlen(last) < 200) return 0;
    keep = strlen(want) < 95 ? strlen(want) : 95;
    want[keep] = '\0';
    return strstr(last, want) != NULL;
}

static int code_in(int rc, unsigned long set)
{
    return rc <= 0 && rc >= -30 && (set & B(rc)) != 0;
}

static int pose_finite(const vfslam_pose *p)
{
    return isfinite(p->x) && isfinite(p->y) && isfinite(p->theta);
}

static FILE *g_trace;

void vfz_set_trace(FILE *out)
{
    g_trace = out;
}

static void trace(const char *fmt, ...)
{
    va_list ap;
    if (g_trace == NULL) return;
    va_start(ap, fmt);
    vfprintf(g_trace, fmt, ap);
    va_end(ap);
    fputc('\n', g_trace);
}

/* --- everything readable through the public API ------------------------------------------- */

typedef struct node_state {
    int64_t id;
    double ts;
    int rc;                   /* vfslam_get_pose */
    vfslam_pose_source source;
    vfslam_pose pose;
} node_state;

typedef struct state {
    uint32_t nodes, edges, gps;
    node_state *node;
    vfslam_edge *edge;
    vfslam_edge_status *status;
    vfslam_gps_fix *fix;
    vfslam_config cfg;
    int due, chi2_rc, georef_rc;
    double chi2;
    vfslam_georef georef;
    int ok;                   /* 0: a read-back call failed while taking it (message in err) */
    char err[160];
} state;

static void state_free(state *s)
{
    free(s->node);
    free(s->edge);
    free(s->status);
    free(s->fix);
    memset(s, 0, sizeof *s);
}

static void state_take(const vfslam_t *slam, state *s)
{
    uint32_t k;
    memset(s, 0, sizeof *s);
    s->ok = 1;
    s->nodes = vfslam_node_count(slam);
    s->edges = vfslam_edge_count(slam);
    s->gps = vfslam_gps_count(slam);
    s->node = calloc(s->nodes ? s->nodes : 1, sizeof *s->node);
    s->edge = calloc(s->edges ? s->edges : 1, sizeof *s->edge);
    s->status = calloc(s->edges ? s->edges : 1, sizeof *s->status);
    s->fix = calloc(s->gps ? s->gps : 1, sizeof *s->fix);
    if (!s->node || !s->edge || !s->status || !s->fix) {
        s->ok = 0;
        snprintf(s->err, sizeof s->err, "out of memory for a snapshot");
        return;
    }
    for (k = 0; k < s->nodes; ++k) {
        node_state *n = &s->node[k];
        if (vfslam_node_id(slam, k, &n->id) != VFSLAM_OK ||
            vfslam_node_timestamp(slam, n->id, &n->ts) != VFSLAM_OK) {
            s->ok = 0;
            snprintf(s->err, sizeof s->err, "node %u (of %u) cannot be read back", k, s->nodes);
            return;
        }
        n->source = (vfslam_pose_source)-1;
        n->rc = vfslam_get_pose(slam, n->id, &n->pose, &n->source);
        if (n->rc != VFSLAM_OK) memset(&n->pose, 0, sizeof n->pose);
    }
    for (k = 0; k < s->edges; ++k)
        if (vfslam_get_edge(slam, k, &s->edge[k]) != VFSLAM_OK ||
            vfslam_get_edge_status(slam, k, &s->status[k]) != VFSLAM_OK) {
            s->ok = 0;
            snprintf(s->err, sizeof s->err, "edge %u (of %u) cannot be read back", k, s->edges);
            return;
        }
    for (k = 0; k < s->gps; ++k)
        if (vfslam_get_gps(slam, k, &s->fix[k]) != VFSLAM_OK) {
            s->ok = 0;
            snprintf(s->err, sizeof s->err, "GPS fix %u (of %u) cannot be read back", k, s->gps);
            return;
        }
    if (vfslam_get_config(slam, &s->cfg) != VFSLAM_OK) {
        s->ok = 0;
        snprintf(s->err, sizeof s->err, "vfslam_get_config failed");
        return;
    }
    s->due = vfslam_solve_due(slam);
    s->chi2 = 0.0;
    s->chi2_rc = vfslam_chi2(slam, &s->chi2);
    memset(&s->georef, 0, sizeof s->georef);
    s->georef_rc = vfslam_get_georef(slam, &s->georef);
}

/* 1 when everything readable is the same bit for bit; else 0 and a description in `out`. */
static int state_same(const state *a, const state *b, char *out, size_t len)
{
    uint32_t k;
    if (!a->ok || !b->ok) {
        snprintf(out, len, "snapshot failed: %s", !a->ok ? a->err : b->err);
        return 0;
    }
    if (a->nodes != b->nodes || a->edges != b->edges || a->gps != b->gps) {
        snprintf(out, len, "counts changed: nodes %u->%u edges %u->%u gps %u->%u", a->nodes,
                 b->nodes, a->edges, b->edges, a->gps, b->gps);
        return 0;
    }
    for (k = 0; k < a->nodes; ++k) {
        const node_state *x = &a->node[k], *y = &b->node[k];
        if (x->id != y->id || !vt_same_bits(x->ts, y->ts) || x->rc != y->rc ||
            x->source != y->source || !vt_same_pose(&x->pose, &y->pose)) {
            snprintf(out, len,
                     "node %u (id %lld) changed: rc %d->%d source %d->%d pose (%.17g %.17g "
                     "%.17g)->(%.17g %.17g %.17g)",
                     k, (long long)x->id, x->rc, y->rc, (int)x->source, (int)y->source, x->pose.x,
                     x->pose.y, x->pose.theta, y->pose.x, y->pose.y, y->pose.theta);
            return 0;
        }
    }
    for (k = 0; k < a->edges; ++k) {
        if (!vt_same_edge(&a->edge[k], &b->edge[k])) {
            snprintf(out, len, "edge %u changed", k);
            return 0;
        }
        if (!vt_same_status(&a->status[k], &b->status[k])) {
            snprintf(out, len, "edge %u status changed: verdict %d->%d chi2 %.9g->%.9g", k,
                     (int)a->status[k].verdict, (int)b->status[k].verdict, a->status[k].chi2,
                     b->status[k].chi2);
            return 0;
        }
    }
    for (k = 0; k < a->gps; ++k)
        if (!vt_same_fix(&a->fix[k], &b->fix[k])) {
            snprintf(out, len, "GPS fix %u changed", k);
            return 0;
        }
    if (!vt_same_config(&a->cfg, &b->cfg)) {
        snprintf(out, len, "config changed");
        return 0;
    }
    if (a->due != b->due) {
        snprintf(out, len, "vfslam_solve_due changed %d -> %d", a->due, b->due);
        return 0;
    }
    if (a->chi2_rc != b->chi2_rc || (a->chi2_rc == VFSLAM_OK && !vt_same_bits(a->chi2, b->chi2))) {
        snprintf(out, len, "vfslam_chi2 changed: rc %d->%d, %.17g->%.17g", a->chi2_rc, b->chi2_rc,
                 a->chi2, b->chi2);
        return 0;
    }
    if (a->georef_rc != b->georef_rc ||
        (a->georef_rc == VFSLAM_OK &&
         (!vt_same_bits(a->georef.scale, b->georef.scale) ||
          !vt_same_bits(a->georef.rotation, b->georef.rotation) ||
          !vt_same_bits(a->georef.east, b->georef.east) ||
          !vt_same_bits(a->georef.north, b->georef.north)))) {
        snprintf(out, len, "vfslam_get_georef changed: rc %d->%d", a->georef_rc, b->georef_rc);
        return 0;
    }
    return 1;
}

/* --- the byte source ------------------------------------------------------------------------ */

typedef struct src {
    const uint8_t *p;
    size_t n, at;
} src;

static uint8_t u8(src *s)
{
    return s->at < s->n ? s->p[s->at++] : 0;
}

static uint64_t u64(src *s)
{
    uint64_t v = 0;
    int k;
    for (k = 0; k < 8; ++k) v |= (uint64_t)u8(s) << (8 * k);
    return v;
}

static double bits_double(uint64_t v)
{
    double d;
    memcpy(&d, &v, sizeof d);
    return d;
}

/* NaN, infinities, denormals, the extremes, signed zero, angles past pi, GPS range ends. */
static double hostile(unsigned k)
{
    switch (k) {
    case 0: return 0.0;
    case 1: return -0.0;
    case 2: return 1.0;
    case 3: return -1.0;
    case 4: return NAN;
    case 5: return copysign(NAN, -1.0);
    case 6: return INFINITY;
    case 7: return -INFINITY;
    case 8: return DBL_MIN;
    case 9: return DBL_MIN / 4.0;                      /* denormal */
    case 10: return bits_double(1);                    /* the smallest denormal */
    case 11: return -bits_double(1);
    case 12: return 1e308;
    case 13: return -1e308;
    case 14: return DBL_MAX;
    case 15: return -DBL_MAX;
    case 16: return 1e-308;
    case 17: return 1e-300;
    case 18: return 1e300;
    case 19: return 1e-150;
    case 20: return 1e150;
    case 21: return 1e-12;
    case 22: return 1e12;
    case 23: return VFZ_PI;
    case 24: return -VFZ_PI;
    case 25: return 3.0 * VFZ_PI;
    case 26: return 1.0 + DBL_EPSILON;
    case 27: return 1e-9;
    case 28: return 0.49999999999999994;
    case 29: return 90.0;
    case 30: return -90.0;
    case 31: return 180.0;
    case 32: return -180.0;
    case 33: return 90.000000000000014;
    case 34: return 0.1;
    case 35: return 100.0;
    case 36: return 400.0;
    case 37: return bits_double(0x7ff0000000000001ull); /* signalling NaN */
    case 38: return 9007199254740993.0;
    default: return 1e-5;
    }
}
#define N_HOSTILE 40u

/* a double: hostile (40 / 256), small multiples of 1/8 (184 / 256), raw bits (32 / 256) */
static double rd_double(src *s)
{
    uint8_t b = u8(s);
    if (b < N_HOSTILE) return hostile(b);
    if (b < 224) return ((double)b - N_HOSTILE - 92.0) / 8.0;
    return bits_double(u64(s));
}

/* ids: 0..15 most of the time (the arena holds 16), the int64 extremes, or raw bits */
static int64_t rd_id(src *s)
{
    static const int64_t extremes[8] = {INT64_MIN, INT64_MIN + 1, INT64_MAX, INT64_MAX - 1,
                                        -1, (int64_t)1 << 32, -((int64_t)1 << 32),
                                        (int64_t)1 << 62};
    uint8_t b = u8(s);
    if (b < 160) return b % 16;
    if (b < 248) return extremes[b % 8];
    return (int64_t)u64(s);
}

static void diag(double info[6], double a, double b, double c)
{
    info[0] = a;
    info[1] = 0.0;
    info[2] = 0.0;
    info[3] = b;
    info[4] = 0.0;
    info[5] = c;
}

static void rd_info(src *s, double info[6])
{
    uint8_t m = u8(s) % 8;
    double v;
    int k;
    switch (m) {
    case 0:
        v = rd_double(s);
        diag(info, v, v, v);
        break;
    case 1: {
        double a = rd_double(s), b = rd_double(s);
        diag(info, a, b, rd_double(s));
        break;
    }
    case 2:
        for (k = 0; k < 6; ++k) info[k] = rd_double(s);
        break;
    case 4: /* correlation 1 - 2^-k: nearly singular, around the relative pivot floor */
        diag(info, 1.0, 1.0, 1.0);
        info[1] = 1.0 - ldexp(1.0, -(int)(u8(s) % 60));
        break;
    case 5: /* a valid matrix at any scale */
        v = rd_double(s);
        diag(info, 100.0 * v, 100.0 * v, 400.0 * v);
        info[1] = 10.0 * v;
        break;
    case 6: /* wildly anisotropic: independent binary exponents -1074..1023 */
        diag(info, ldexp(1.0, (int)(u8(s) % 255) * 8 - 1074), ldexp(1.0, (int)(u8(s) % 255) * 8 - 1074),
             ldexp(1.0, (int)(u8(s) % 255) * 8 - 1074));
        break;
    default:
        diag(info, 100.0, 100.0, 400.0);
        break;
    }
}

static int rd_int(src *s)
{
    static const int table[12] = {-1, 0, 1, 2, 3, 5, 20, 100, 1000, 1001, INT_MAX, INT_MIN};
    uint8_t b = u8(s);
    if (b < 240) return table[b % 12];
    return (int)(uint32_t)u64(s);
}

static uint32_t rd_u32(src *s)
{
    static const uint32_t table[12] = {0, 1, 2, 3, 10, 12, 64, 1000, 1001, 100000, 100001,
                                       UINT32_MAX};
    uint8_t b = u8(s);
    if (b < 240) return table[b % 12];
    return (uint32_t)u64(s);
}

/* an enum value: mostly 0..3 (one past the valid range for most), sometimes far outside */
static int rd_enum(src *s)
{
    static const int outside[4] = {-1, 100, INT_MAX, INT_MIN};
    uint8_t b = u8(s);
    return b < 224 ? b % 4 : outside[b % 4];
}

static vfslam_sensor rd_sensor(src *s)
{
    static const int outside[6] = {-1, 6, 7, 255, INT_MIN, INT_MAX};
    uint8_t b = u8(s);
    return (vfslam_sensor)(b < 216 ? b % 6 : outside[b % 6]);
}

/* gps_cross_draws: the solve draws this many random triangles, so a huge value is a long solve
 * by the caller's own choice; the fuzzer keeps it to values a solve finishes quickly with. */
static void rd_config_change(src *s, vfslam_config *c)
{
    switch (u8(s) % 22) {
    case 0: c->method = (vfslam_method)rd_enum(s); break;
    case 1: c->weighting = (vfslam_weighting)rd_enum(s); break;
    case 2: c->linear_solver = (vfslam_linear_solver)rd_enum(s); break;
    case 3: c->eps_thres = rd_double(s); break;
    case 4: c->gn_max_iterations = rd_int(s); break;
    case 5: c->gn_relative_tolerance = rd_double(s); break;
    case 6: c->outliers = (vfslam_outlier_mode)rd_enum(s); break;
    case 7: c->outlier_sigma2_low = rd_double(s); break;
    case 8: c->outlier_sigma2_high = rd_double(s); break;
    case 9: c->outlier_iqr_k = rd_double(s); break;
    case 10: c->outlier_chi2_reject = rd_double(s); break;
    case 11: c->outlier_max_paths = rd_u32(s); break;
    case 12: c->outlier_max_path_edges = rd_u32(s); break;
    case 13: c->gps_eps_m = rd_double(s); break;
    case 14: c->gps_ratio_max = rd_double(s); break;
    case 15: c->gps_cross_draws = rd_u32(s) % 4096u; break;
    case 16: c->gps_cross_triangles = rd_u32(s) % 4096u; break;
    case 17: c->gps_seed = u64(s); break;
    case 18: c->policy = (vfslam_policy)rd_enum(s); break;
    case 19: c->policy_every_n = rd_u32(s); break;
    case 20: c->policy_budget_ms = rd_double(s); break;
    default: vfslam_config_default(c); break;
    }
}

/* --- the run ---------------------------------------------------------------------------------- */

typedef struct gps_entry {
    int64_t id;
    int is_local;
    double a, b, std_m;   /* latitude, longitude or east, north */
} gps_entry;

typedef struct run {
    src in;
    vfslam_t *slam;
    void *arena;
    vfslam_limits lim;
    const char *tmp;
    char *why;
    size_t why_len;
    vfz_stats *stats;
    unsigned long opno;
    const char *op;
    /* the ledger: everything the handle accepted, as it was given */
    uint32_t nn, ne, ng;
    int64_t node_id[VFZ_MAX_NODES];
    double node_ts[VFZ_MAX_NODES];
    vfslam_edge edge[VFZ_MAX_EDGES];
    gps_entry gps[VFZ_MAX_GPS];
    vfslam_config cfg;    /* the config in force */
    int gps_mode;         /* 0 none, 1 geodetic, 2 local: what the accepted fixes were */
} run;

static int bad(run *r, const char *fmt, ...)
{
    va_list ap;
    size_t used;
    if (r->why == NULL || r->why_len == 0) return 1;
    snprintf(r->why, r->why_len, "op %lu (%s): ", r->opno, r->op ? r->op : "setup");
    used = strlen(r->why);
    va_start(ap, fmt);
    vsnprintf(r->why + used, r->why_len - used, fmt, ap);
    va_end(ap);
    return 1;
}

#define CHECK(r, cond, ...)                     \
    do {                                        \
        if (!(cond)) return bad((r), __VA_ARGS__); \
    } while (0)

static int known_id(const run *r, int64_t id)
{
    uint32_t k;
    for (k = 0; k < r->nn; ++k)
        if (r->node_id[k] == id) return 1;
    return 0;
}

/* The handle holds exactly the ledger, bit for bit. */
static int check_ledger(run *r)
{
    uint32_t k;
    vfslam_config cfg;
    CHECK(r, vfslam_node_count(r->slam) == r->nn && vfslam_edge_count(r->slam) == r->ne &&
                 vfslam_gps_count(r->slam) == r->ng,
          "counts %u/%u/%u, the ledger has %u/%u/%u", vfslam_node_count(r->slam),
          vfslam_edge_count(r->slam), vfslam_gps_count(r->slam), r->nn, r->ne, r->ng);
    for (k = 0; k < r->nn; ++k) {
        int64_t id = 0;
        uint32_t index = UINT32_MAX;
        double ts = 0.0;
        CHECK(r, vfslam_node_id(r->slam, k, &id) == VFSLAM_OK && id == r->node_id[k],
              "keyframe %u: id %lld, the ledger has %lld", k, (long long)id,
              (long long)r->node_id[k]);
        CHECK(r, vfslam_node_index(r->slam, id, &index) == VFSLAM_OK && index == k,
              "keyframe id %lld: index %u, expected %u", (long long)id, index, k);
        CHECK(r, vfslam_node_timestamp(r->slam, id, &ts) == VFSLAM_OK && vt_same_bits(ts, r->node_ts[k]),
              "keyframe id %lld: timestamp %.17g, accepted %.17g", (long long)id, ts, r->node_ts[k]);
    }
    for (k = 0; k < r->ne; ++k) {
        vfslam_edge e;
        memset(&e, 0, sizeof e);
        CHECK(r, vfslam_get_edge(r->slam, k, &e) == VFSLAM_OK && vt_same_edge(&e, &r->edge[k]),
              "edge %u does not read back as accepted", k);
    }
    for (k = 0; k < r->ng; ++k) {
        vfslam_gps_fix f;
        const gps_entry *g = &r->gps[k];
        int same;
        memset(&f, 0, sizeof f);
        CHECK(r, vfslam_get_gps(r->slam, k, &f) == VFSLAM_OK, "GPS fix %u cannot be read", k);
        same = f.node_id == g->id && f.is_local == g->is_local && vt_same_bits(f.std_m, g->std_m);
        if (g->is_local)
            same = same && vt_same_bits(f.east_m, g->a) && vt_same_bits(f.north_m, g->b);
        else
            same = same && vt_same_bits(f.latitude_deg, g->a) && vt_same_bits(f.longitude_deg, g->b);
        CHECK(r, same, "GPS fix %u does not read back as accepted", k);
    }
    CHECK(r, vfslam_get_config(r->slam, &cfg) == VFSLAM_OK && vt_same_config(&cfg, &r->cfg),
          "the config in force is not the one last accepted");
    return 0;
}

/* After a rejected mutating call: a message, and nothing readable changed. */
static int check_rejected(run *r, const state *before, int rc)
{
    state after;
    char diff[256];
    int same;
    r->stats->rejected++;
    CHECK(r, vfslam_last_error(r->slam) != NULL && vfslam_last_error(r->slam)[0] != '\0',
          "rejected with %d (%s) but vfslam_last_error() is empty", rc, vfslam_strerror(rc));
    CHECK(r, !message_repeats(vfslam_last_error(r->slam), rc),
          "rejected with %d: the message \"%s\" repeats itself", rc, vfslam_last_error(r->slam));
    state_take(r->slam, &after);
    same = state_same(before, &after, diff, sizeof diff);
    state_free(&after);
    CHECK(r, same, "rejected with %d (%s: %s) but the handle changed: %s", rc,
          vfslam_strerror(rc), vfslam_last_error(r->slam), diff);
    return 0;
}

/* After an accepted add_*: an empty message, and no pose that existed moved. */
static int check_accepted_add(run *r, const state *before)
{
    uint32_t k;
    r->stats->accepted++;
    CHECK(r, vfslam_last_error(r->slam)[0] == '\0', "accepted but the message is \"%s\"",
          vfslam_last_error(r->slam));
    for (k = 0; k < before->nodes; ++k) {
        const node_state *n = &before->node[k];
        vfslam_pose p;
        vfslam_pose_source src = (vfslam_pose_source)-1;
        int rc = vfslam_get_pose(r->slam, n->id, &p, &src);
        if (n->rc == VFSLAM_OK)
            CHECK(r, rc == VFSLAM_OK && src == n->source && vt_same_pose(&p, &n->pose),
                  "node %lld's pose changed on an add", (long long)n->id);
        else
            CHECK(r, rc == n->rc || (rc == VFSLAM_OK && src == VFSLAM_POSE_PROPAGATED),
                  "node %lld: pose rc %d -> %d on an add", (long long)n->id, n->rc, rc);
    }
    return 0;
}

/* After a successful solve: every node SOLVED and finite, or (no edge connects it to the gauge
 * node, issue 17) without a pose; the gauge at the origin, chi2 finite, every edge between solved
 * nodes judged and the others unchecked. */
static int check_solved(run *r)
{
    uint32_t k, rejected = 0, unconnected = 0;
    double chi2 = NAN;
    r->stats->solves_ok++;
    CHECK(r, vfslam_last_error(r->slam)[0] == '\0', "solved but the message is \"%s\"",
          vfslam_last_error(r->slam));
    for (k = 0; k < r->nn; ++k) {
        vfslam_pose p;
        vfslam_pose_source src = VFSLAM_POSE_NONE;
        int rc = vfslam_get_pose(r->slam, r->node_id[k], &p, &src);
        if (k > 0 && rc == VFSLAM_ERR_NO_SOLUTION && src == VFSLAM_POSE_NONE) {
            ++unconnected;
            continue;
        }
        CHECK(r, rc == VFSLAM_OK && src == VFSLAM_POSE_SOLVED,
              "after a solve node %lld: rc %d source %d", (long long)r->node_id[k], rc, (int)src);
        CHECK(r, pose_finite(&p), "after a solve node %lld has pose (%g, %g, %g)",
              (long long)r->node_id[k], p.x, p.y, p.theta);
        if (k == 0)
            CHECK(r, p.x == 0.0 && p.y == 0.0, "the gauge node %lld is at (%.17g, %.17g)",
                  (long long)r->node_id[k], p.x, p.y);
    }
    for (k = 0; k < r->ne; ++k) {
        vfslam_edge_status st;
        vfslam_edge e;
        vfslam_pose_source a = VFSLAM_POSE_NONE;
        vfslam_pose p;
        CHECK(r, vfslam_get_edge_status(r->slam, k, &st) == VFSLAM_OK,
              "edge status %u unreadable", k);
        CHECK(r, vfslam_get_edge(r->slam, k, &e) == VFSLAM_OK, "edge %u unreadable", k);
        (void)vfslam_get_pose(r->slam, e.from_id, &p, &a);
        if (a == VFSLAM_POSE_NONE) {
            CHECK(r, st.verdict == VFSLAM_VERDICT_UNCHECKED,
                  "after a solve edge %u from an unconnected keyframe has verdict %d", k, (int)st.verdict);
            continue;
        }
        CHECK(r, st.verdict >= VFSLAM_VERDICT_ACCEPTED && st.verdict <= VFSLAM_VERDICT_READMITTED,
              "after a solve edge %u has verdict %d", k, (int)st.verdict);
        if (st.verdict == VFSLAM_VERDICT_ACCEPTED || st.verdict == VFSLAM_VERDICT_READMITTED)
            CHECK(r, !isnan(st.chi2), "after a solve accepted edge %u has chi2 NaN", k);
        else
            rejected++;
    }
    /* vfslam_chi2 sums every edge, the rejected ones too, which may be far off (even infinite);
     * the solve guarantees a finite objective over the edges it used */
    CHECK(r, vfslam_chi2(r->slam, &chi2) == VFSLAM_OK && (rejected > 0 || isfinite(chi2)),
          "after a solve that used every edge chi2 is %g", chi2);
    return 0;
}

static int op_keyframe(run *r)
{
    int64_t id = rd_id(&r->in);
    double ts = rd_double(&r->in);
    unsigned long expect = 0;
    state before;
    int rc, fail;
    r->op = "add_keyframe";
    trace("%lu add_keyframe(%lld, %.17g)", r->opno, (long long)id, ts);
    if (!isfinite(ts)) expect |= B(VFSLAM_ERR_NOT_FINITE);
    if (known_id(r, id)) expect |= B(VFSLAM_ERR_DUPLICATE_NODE);
    if (r->nn >= r->lim.max_nodes) expect |= B(VFSLAM_ERR_CAPACITY);
    if (!expect) expect = B(VFSLAM_OK);
    state_take(r->slam, &before);
    rc = vfslam_add_keyframe(r->slam, id, ts);
    r->stats->calls++;
    if (!code_in(rc, expect)) {
        state_free(&before);
        return bad(r, "id %lld ts %g: returned %d (%s), expected one of 0x%lx", (long long)id, ts,
                   rc, vfslam_strerror(rc), expect);
    }
    if (rc != VFSLAM_OK) {
        fail = check_rejected(r, &before, rc);
    } else {
        vfslam_pose p;
        vfslam_pose_source src = (vfslam_pose_source)-1;
        r->node_id[r->nn] = id;
        r->node_ts[r->nn] = ts;
        r->nn++;
        fail = check_accepted_add(r, &before);
        if (!fail) {
            rc = vfslam_get_pose(r->slam, id, &p, &src);
            if (r->nn == 1)
                fail = rc != VFSLAM_OK || src != VFSLAM_POSE_PROPAGATED || p.x != 0.0 ||
                       p.y != 0.0 || p.theta != 0.0;
            else
                fail = rc != VFSLAM_ERR_NO_SOLUTION || src != VFSLAM_POSE_NONE;
            if (fail) bad(r, "new keyframe %lld: pose rc %d source %d", (long long)id, rc, (int)src);
        }
    }
    state_free(&before);
    return fail;
}

static int op_edge(run *r)
{
    vfslam_edge e;
    unsigned long expect = 0;
    state before;
    int rc, fail, k;
    r->op = "add_edge";
    memset(&e, 0, sizeof e);
    e.from_id = rd_id(&r->in);
    e.to_id = rd_id(&r->in);
    e.dx = rd_double(&r->in);
    e.dy = rd_double(&r->in);
    e.dtheta = rd_double(&r->in);
    rd_info(&r->in, e.information);
    e.sensor = rd_sensor(&r->in);
    trace("%lu add_edge(%lld -> %lld, %.17g %.17g %.17g, info %.17g %.17g %.17g %.17g %.17g %.17g, "
          "sensor %d)",
          r->opno, (long long)e.from_id, (long long)e.to_id, e.dx, e.dy, e.dtheta, e.information[0],
          e.information[1], e.information[2], e.information[3], e.information[4], e.information[5],
          (int)e.sensor);
    if ((int)e.sensor < 0 || (int)e.sensor >= VFSLAM_SENSOR_COUNT) expect |= B(VFSLAM_ERR_INVALID_ARGUMENT);
    if (!isfinite(e.dx) || !isfinite(e.dy) || !isfinite(e.dtheta)) expect |= B(VFSLAM_ERR_NOT_FINITE);
    /* the library's documented bound on a measurement (1e9, beyond which chi2 overflows) */
    if (fabs(e.dx) > 1e9 || fabs(e.dy) > 1e9 || fabs(e.dtheta) > 1e9) expect |= B(VFSLAM_ERR_NOT_FINITE);
    for (k = 0; k < 6; ++k)
        if (!isfinite(e.information[k])) expect |= B(VFSLAM_ERR_NOT_FINITE);
    if (e.from_id == e.to_id) expect |= B(VFSLAM_ERR_SELF_LOOP);
    if (!known_id(r, e.from_id) || !known_id(r, e.to_id)) expect |= B(VFSLAM_ERR_UNKNOWN_NODE);
    if (r->ne >= r->lim.max_edges) expect |= B(VFSLAM_ERR_CAPACITY);
    /* nothing the caller can see wrong: accepted, or the information is not positive definite */
    if (!expect) expect = B(VFSLAM_OK) | B(VFSLAM_ERR_NOT_POSITIVE_DEFINITE);
    state_take(r->slam, &before);
    rc = vfslam_add_edge(r->slam, &e);
    r->stats->calls++;
    if (!code_in(rc, expect)) {
        bad(r, "%lld->%lld (%.17g %.17g %.17g) info [%g %g %g %g %g %g] sensor %d: returned %d (%s: %s), "
               "expected one of 0x%lx",
            (long long)e.from_id, (long long)e.to_id, e.dx, e.dy, e.dtheta, e.information[0],
            e.information[1], e.information[2], e.information[3], e.information[4],
            e.information[5], (int)e.sensor, rc, vfslam_strerror(rc), vfslam_last_error(r->slam),
            expect);
        state_free(&before);
        return 1;
    }
    if (rc != VFSLAM_OK) {
        fail = check_rejected(r, &before, rc);
    } else {
        r->edge[r->ne++] = e;
        fail = check_accepted_add(r, &before);
    }
    state_free(&before);
    return fail;
}

static int op_gps(run *r, int local)
{
    int64_t id = rd_id(&r->in);
    double a = rd_double(&r->in), b = rd_double(&r->in), s = rd_double(&r->in);
    unsigned long expect = 0;
    state before;
    int rc, fail;
    r->op = local ? "add_gps_local" : "add_gps";
    trace("%lu %s(%lld, %.17g, %.17g, %.17g)", r->opno, r->op, (long long)id, a, b, s);
    if (!isfinite(a) || !isfinite(b) || !isfinite(s)) expect |= B(VFSLAM_ERR_NOT_FINITE);
    if ((local && (fabs(a) > 1e9 || fabs(b) > 1e9)) || s > 1e9) expect |= B(VFSLAM_ERR_NOT_FINITE);
    if (!(s > 0.0)) expect |= B(VFSLAM_ERR_BAD_GPS);
    if (!local && !(a >= -90.0 && a <= 90.0 && b >= -180.0 && b <= 180.0)) expect |= B(VFSLAM_ERR_BAD_GPS);
    if (!known_id(r, id)) expect |= B(VFSLAM_ERR_UNKNOWN_NODE);
    if (r->ng >= r->lim.max_gps_fixes) expect |= B(VFSLAM_ERR_CAPACITY);
    if (r->gps_mode == (local ? 1 : 2)) expect |= B(VFSLAM_ERR_INVALID_ARGUMENT);
    if (!expect) expect = local ? B(VFSLAM_OK) : B(VFSLAM_OK) | B(VFSLAM_ERR_NOT_AVAILABLE);
    state_take(r->slam, &before);
    rc = local ? vfslam_add_gps_local(r->slam, id, a, b, s) : vfslam_add_gps(r->slam, id, a, b, s);
    r->stats->calls++;
    if (!code_in(rc, expect)) {
        bad(r, "node %lld (%.17g, %.17g) std %.17g: returned %d (%s: %s), expected one of 0x%lx",
            (long long)id, a, b, s, rc, vfslam_strerror(rc), vfslam_last_error(r->slam), expect);
        state_free(&before);
        return 1;
    }
    if (rc != VFSLAM_OK) {
        fail = check_rejected(r, &before, rc);
    } else {
        gps_entry *g = &r->gps[r->ng++];
        g->id = id;
        g->is_local = local;
        g->a = a;
        g->b = b;
        g->std_m = s;
        r->gps_mode = local ? 2 : 1;
        fail = check_accepted_add(r, &before);
    }
    state_free(&before);
    return fail;
}

static int op_solve(run *r, int update)
{
    vfslam_solve_stats st;
    uint8_t flags = u8(&r->in);
    int use_stats = flags & 1, solved = -1, rc, fail = 0, due;
    unsigned long expect = CODES_SOLVE;
    state before;
    r->op = update ? "update" : "solve";
    trace("%lu %s (config: method %d weighting %d linear %d outliers %d eps %.17g gn_max %d)",
          r->opno, r->op, (int)r->cfg.method, (int)r->cfg.weighting, (int)r->cfg.linear_solver,
          (int)r->cfg.outliers, r->cfg.eps_thres, r->cfg.gn_max_iterations);
    memset(&st, 0, sizeof st);
    if (r->nn == 0 || (r->nn > 1 && r->ne == 0)) expect = B(VFSLAM_ERR_EMPTY);
    else if (r->nn == 1) expect = B(VFSLAM_OK);
    due = vfslam_solve_due(r->slam);
    CHECK(r, due == 0 || due == 1, "vfslam_solve_due returned %d", due);
    if (update && !due) expect = B(VFSLAM_OK);
    state_take(r->slam, &before);
    rc = update ? vfslam_update(r->slam, (flags & 2) ? NULL : &solved, use_stats ? &st : NULL)
                : vfslam_solve(r->slam, use_stats ? &st : NULL);
    r->stats->calls++;
    if (!code_in(rc, expect)) {
        bad(r, "%u nodes %u edges %u fixes: returned %d (%s: %s), expected one of 0x%lx", r->nn,
            r->ne, r->ng, rc, vfslam_strerror(rc), vfslam_last_error(r->slam), expect);
        state_free(&before);
        return 1;
    }
    if (update && !(flags & 2)) {
        int want = rc == VFSLAM_OK && due;
        if (solved != want) {
            state_free(&before);
            return bad(r, "*solved = %d, expected %d (due %d, rc %d)", solved, want, due, rc);
        }
    }
    if (rc != VFSLAM_OK) {
        r->stats->solves_failed++;
        fail = check_rejected(r, &before, rc);
        r->stats->rejected--; /* counted as a failed solve, not a rejection */
    } else if (update && !due) {
        state after;
        char diff[256];
        state_take(r->slam, &after);
        if (!state_same(&before, &after, diff, sizeof diff))
            fail = bad(r, "nothing was due but the handle changed: %s", diff);
        state_free(&after);
    } else {
        fail = check_solved(r);
        if (!fail && use_stats)
            fail = !(st.nodes == r->nn && st.edges == r->ne && isfinite(st.chi2_final))
                       ? bad(r, "stats: %u nodes %u edges chi2 %g", st.nodes, st.edges, st.chi2_final)
                       : 0;
    }
    state_free(&before);
    return fail;
}

static int op_set_config(run *r)
{
    vfslam_config c = r->cfg;
    uint8_t n = 1 + u8(&r->in) % 3, k;
    state before;
    int rc, fail;
    r->op = "set_config";
    for (k = 0; k < n; ++k) rd_config_change(&r->in, &c);
    trace("%lu set_config(method %d weighting %d linear %d eps %.17g gn_max %d gn_tol %.17g outliers %d "
          "s2 %.17g %.17g iqr %.17g chi2 %.17g paths %u %u gps %.17g %.17g %u %u policy %d %u %.17g)",
          r->opno, (int)c.method, (int)c.weighting, (int)c.linear_solver, c.eps_thres,
          c.gn_max_iterations, c.gn_relative_tolerance, (int)c.outliers, c.outlier_sigma2_low,
          c.outlier_sigma2_high, c.outlier_iqr_k, c.outlier_chi2_reject, c.outlier_max_paths,
          c.outlier_max_path_edges, c.gps_eps_m, c.gps_ratio_max, c.gps_cross_draws,
          c.gps_cross_triangles, (int)c.policy, c.policy_every_n, c.policy_budget_ms);
    state_take(r->slam, &before);
    rc = vfslam_set_config(r->slam, &c);
    r->stats->calls++;
    if (!code_in(rc, B(VFSLAM_OK) | B(VFSLAM_ERR_INVALID_ARGUMENT))) {
        state_free(&before);
        return bad(r, "returned %d (%s)", rc, vfslam_strerror(rc));
    }
    if (rc != VFSLAM_OK) {
        fail = check_rejected(r, &before, rc);
    } else {
        r->cfg = c;
        fail = vfslam_last_error(r->slam)[0] != '\0' ? bad(r, "accepted with a message") : 0;
    }
    state_free(&before);
    return fail;
}

static uint32_t rd_index(run *r, uint32_t count)
{
    uint8_t b = u8(&r->in);
    if (b < 200) return count ? b % (count + 1) : b % 2;
    switch (b % 4) {
    case 0: return UINT32_MAX;
    case 1: return count;
    case 2: return count + 1;
    default: return (uint32_t)INT32_MAX + 1u;
    }
}

/* Every read-back with an index or id from the input: codes as documented, answers that match
 * the ledger. */
static int op_read(run *r)
{
    uint32_t ni = rd_index(r, r->nn), ei = rd_index(r, r->ne), gi = rd_index(r, r->ng), index;
    int64_t id = rd_id(&r->in), got_id = 0;
    int known = known_id(r, id), rc, code = (int)(int8_t)u8(&r->in);
    vfslam_pose p;
    vfslam_pose_source src;
    vfslam_edge e;
    vfslam_gps_fix f;
    vfslam_edge_status es;
    double ts;
    const char *name;
    r->op = "read-back";
    r->stats->calls += 8;
    rc = vfslam_node_id(r->slam, ni, &got_id);
    CHECK(r, ni < r->nn ? (rc == VFSLAM_OK && got_id == r->node_id[ni]) : rc == VFSLAM_ERR_INVALID_ARGUMENT,
          "vfslam_node_id(%u) = %d", ni, rc);
    rc = vfslam_node_index(r->slam, id, &index);
    CHECK(r, known ? rc == VFSLAM_OK : rc == VFSLAM_ERR_UNKNOWN_NODE, "vfslam_node_index(%lld) = %d",
          (long long)id, rc);
    rc = vfslam_node_timestamp(r->slam, id, &ts);
    CHECK(r, known ? rc == VFSLAM_OK : rc == VFSLAM_ERR_UNKNOWN_NODE,
          "vfslam_node_timestamp(%lld) = %d", (long long)id, rc);
    src = (vfslam_pose_source)-1;
    rc = vfslam_get_pose(r->slam, id, &p, (u8(&r->in) & 1) ? &src : NULL);
    CHECK(r, known ? (rc == VFSLAM_OK || rc == VFSLAM_ERR_NO_SOLUTION) : rc == VFSLAM_ERR_UNKNOWN_NODE,
          "vfslam_get_pose(%lld) = %d", (long long)id, rc);
    rc = vfslam_get_edge(r->slam, ei, &e);
    CHECK(r, ei < r->ne ? rc == VFSLAM_OK && vt_same_edge(&e, &r->edge[ei]) : rc == VFSLAM_ERR_INVALID_ARGUMENT,
          "vfslam_get_edge(%u) = %d", ei, rc);
    rc = vfslam_get_edge_status(r->slam, ei, &es);
    CHECK(r, ei < r->ne ? rc == VFSLAM_OK : rc == VFSLAM_ERR_INVALID_ARGUMENT,
          "vfslam_get_edge_status(%u) = %d", ei, rc);
    if (rc == VFSLAM_OK)
        CHECK(r, es.verdict <= VFSLAM_VERDICT_READMITTED && memchr(es.reason, '\0', sizeof es.reason),
              "edge status %u: verdict %d or an unterminated reason", ei, (int)es.verdict);
    rc = vfslam_get_gps(r->slam, gi, &f);
    CHECK(r, gi < r->ng ? rc == VFSLAM_OK : rc == VFSLAM_ERR_INVALID_ARGUMENT,
          "vfslam_get_gps(%u) = %d", gi, rc);
    name = vfslam_strerror(code);
    CHECK(r, name != NULL && name[0] != '\0', "vfslam_strerror(%d) is empty", code);
    CHECK(r, vfslam_last_error(r->slam) != NULL, "vfslam_last_error is NULL");
    return 0;
}

/* chi2, georeference, east/north and geodetic poses. */
static int op_geo(run *r)
{
    int64_t id = rd_id(&r->in);
    int known = known_id(r, id), rc, has_pose;
    uint8_t flags = u8(&r->in);
    vfslam_georef g;
    vfslam_pose p, local;
    double lat, lon, heading, chi2;
    r->op = "georef/chi2";
    r->stats->calls += 5;
    rc = vfslam_chi2(r->slam, &chi2);
    CHECK(r, rc == VFSLAM_OK || rc == VFSLAM_ERR_NO_SOLUTION, "vfslam_chi2 = %d", rc);
    CHECK(r, rc != VFSLAM_OK || !isnan(chi2), "vfslam_chi2 is NaN (VFSLAM_OK)");
    rc = vfslam_get_georef(r->slam, &g);
    CHECK(r, rc == VFSLAM_OK || rc == VFSLAM_ERR_NO_SOLUTION || rc == VFSLAM_ERR_GPS_DEGENERATE,
          "vfslam_get_georef = %d", rc);
    if (rc == VFSLAM_OK)
        CHECK(r, isfinite(g.scale) && g.scale > 0.0 && isfinite(g.rotation) && isfinite(g.east) &&
                     isfinite(g.north),
              "georef scale %g rotation %g offset (%g, %g)", g.scale, g.rotation, g.east, g.north);
    has_pose = known && vfslam_get_pose(r->slam, id, &local, NULL) == VFSLAM_OK;
    rc = vfslam_get_pose_enu(r->slam, id, &p);
    CHECK(r, !known ? rc == VFSLAM_ERR_UNKNOWN_NODE
                    : (rc == VFSLAM_OK || rc == VFSLAM_ERR_NO_SOLUTION || rc == VFSLAM_ERR_GPS_DEGENERATE),
          "vfslam_get_pose_enu(%lld) = %d", (long long)id, rc);
    if (rc == VFSLAM_OK && pose_finite(&local) && has_pose)
        CHECK(r, pose_finite(&p), "east/north pose of %lld is (%g, %g, %g)", (long long)id, p.x, p.y,
              p.theta);
    rc = vfslam_get_pose_geodetic(r->slam, id, &lat, &lon, (flags & 1) ? &heading : NULL);
    CHECK(r, rc <= 0 && rc >= VFSLAM_ERR_BAD_ALIGNMENT, "vfslam_get_pose_geodetic = %d", rc);
    if (rc == VFSLAM_OK)
        CHECK(r, lat >= -90.0 && lat <= 90.0 && isfinite(lon), "geodetic pose of %lld: %g %g",
              (long long)id, lat, lon);
    return 0;
}

static int write_file(const char *path, const uint8_t *data, size_t size)
{
    FILE *f = fopen(path, "wb");
    size_t w;
    if (f == NULL) return -1;
    w = size ? fwrite(data, 1, size, f) : 0;
    if (fclose(f) != 0 || w != size) return -1;
    return 0;
}

/* Absorb what a successful load added into the ledger (read from the handle: the load's own
 * content is the loader's business; what must hold is that nothing older moved). */
static int absorb_load(run *r, const state *before, const vfslam_file_report *rep)
{
    uint32_t k, n = vfslam_node_count(r->slam), m = vfslam_edge_count(r->slam),
                g = vfslam_gps_count(r->slam);
    CHECK(r, m == before->edges + rep->edges && g == before->gps + rep->gps_fixes &&
                 n >= before->nodes && n <= before->nodes + rep->nodes,
          "loaded %u nodes %u edges %u fixes, counts went %u/%u/%u -> %u/%u/%u", rep->nodes,
          rep->edges, rep->gps_fixes, before->nodes, before->edges, before->gps, n, m, g);
    CHECK(r, n <= VFZ_MAX_NODES && m <= VFZ_MAX_EDGES && g <= VFZ_MAX_GPS, "counts beyond the limits");
    for (k = r->nn; k < n; ++k) {
        CHECK(r, vfslam_node_id(r->slam, k, &r->node_id[k]) == VFSLAM_OK, "node %u unreadable", k);
        CHECK(r, vfslam_node_timestamp(r->slam, r->node_id[k], &r->node_ts[k]) == VFSLAM_OK,
              "node %u timestamp unreadable", k);
    }
    for (k = r->ne; k < m; ++k)
        CHECK(r, vfslam_get_edge(r->slam, k, &r->edge[k]) == VFSLAM_OK, "edge %u unreadable", k);
    for (k = r->ng; k < g; ++k) {
        vfslam_gps_fix f;
        CHECK(r, vfslam_get_gps(r->slam, k, &f) == VFSLAM_OK, "GPS fix %u unreadable", k);
        r->gps[k].id = f.node_id;
        r->gps[k].is_local = f.is_local;
        r->gps[k].a = f.is_local ? f.east_m : f.latitude_deg;
        r->gps[k].b = f.is_local ? f.north_m : f.longitude_deg;
        r->gps[k].std_m = f.std_m;
        r->gps_mode = f.is_local ? 2 : 1;
    }
    r->nn = n;
    r->ne = m;
    r->ng = g;
    return 0;
}

/* vfslam_file_load of up to 255 bytes of the input, into the handle as it is. */
static int op_load(run *r)
{
    size_t len = u8(&r->in), avail = r->in.n - r->in.at;
    vfslam_file_report rep;
    state before;
    int rc, fail;
    r->op = "file_load";
    trace("%lu file_load(%zu bytes)", r->opno, len);
    if (len > avail) len = avail;
    if (r->tmp == NULL || write_file(r->tmp, r->in.p + r->in.at, len) != 0) {
        r->in.at += len;
        return 0;
    }
    r->in.at += len;
    state_take(r->slam, &before);
    rc = vfslam_file_load(r->slam, r->tmp, &rep);
    r->stats->calls++;
    if (!code_in(rc, CODES_LOAD)) {
        state_free(&before);
        return bad(r, "returned %d (%s: %s)", rc, vfslam_strerror(rc), rep.message);
    }
    if (rc != VFSLAM_OK) {
        fail = check_rejected(r, &before, rc);
        /* io.h: vfslam_last_error() holds the report's message (after the code's text) */
        if (!fail && !message_holds(vfslam_last_error(r->slam), rep.message, rc))
            fail = bad(r, "last error \"%s\" does not hold the report's \"%s\"",
                       vfslam_last_error(r->slam), rep.message);
    } else {
        fail = check_accepted_add(r, &before);
        if (!fail) fail = absorb_load(r, &before, &rep);
    }
    state_free(&before);
    return fail;
}

/* A fresh handle on the heap with exactly these limits, or NULL. */
static vfslam_t *fresh(const vfslam_limits *lim, const vfslam_config *cfg, void **arena)
{
    size_t bytes = vfslam_required_bytes(lim);
    vfslam_t *slam = NULL;
    *arena = NULL;
    if (bytes == 0) return NULL;
    *arena = calloc(1, bytes); /* zeroed: a freed arena of an earlier run is no live handle */
    if (*arena == NULL) return NULL;
    if (vfslam_init(*arena, bytes, lim, cfg, &slam) != VFSLAM_OK) {
        free(*arena);
        *arena = NULL;
        return NULL;
    }
    return slam;
}

/*
 * vfslam_write_graph_g2o, then load the file into an empty handle: "loading the file into an
 * empty handle gives back the same edges and fixes bit for bit" (io.h).  Shared by both harnesses.
 * 0 when it held, else 1 with the reason in why (an unwritable scratch file included).
 */
static int round_trip(const vfslam_t *slam, const char *path, char *why, size_t why_len)
{
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_file_report rep;
    vfslam_t *copy;
    void *arena;
    uint32_t k, m = vfslam_edge_count(slam), g = vfslam_gps_count(slam);
    int rc;
    rc = vfslam_write_graph_g2o(slam, path);
    if (rc != VFSLAM_OK) { /* the path is the harness's own scratch file: IO is a failure too */
        snprintf(why, why_len, "vfslam_write_graph_g2o returned %d", rc);
        return 1;
    }
    rc = vfslam_file_scan(path, &lim, &rep);
    if (rc != VFSLAM_OK) {
        snprintf(why, why_len, "the written graph does not scan: %d %s", rc, rep.message);
        return 1;
    }
    copy = fresh(&lim, NULL, &arena);
    if (copy == NULL) {
        snprintf(why, why_len, "no handle for the written graph's limits %u/%u/%u", lim.max_nodes,
                 lim.max_edges, lim.max_gps_fixes);
        return 1;
    }
    rc = vfslam_file_load(copy, path, &rep);
    if (rc != VFSLAM_OK) {
        snprintf(why, why_len, "the graph vfslam_write_graph_g2o wrote does not load back: %d (%s) %s",
                 rc, vfslam_strerror(rc), rep.message);
        free(arena);
        return 1;
    }
    if (vfslam_edge_count(copy) != m || vfslam_gps_count(copy) != g) {
        snprintf(why, why_len, "round trip: %u edges %u fixes became %u and %u", m, g,
                 vfslam_edge_count(copy), vfslam_gps_count(copy));
        free(arena);
        return 1;
    }
    for (k = 0; k < m; ++k) {
        vfslam_edge a, b;
        if (vfslam_get_edge(slam, k, &a) != VFSLAM_OK || vfslam_get_edge(copy, k, &b) != VFSLAM_OK) {
            snprintf(why, why_len, "round trip: edge %u unreadable", k);
            free(arena);
            return 1;
        }
        b.sensor = a.sensor; /* the loader derives the sensor from the ids (io.h) */
        if (!vt_same_edge(&a, &b)) {
            snprintf(why, why_len, "round trip: edge %u (%lld->%lld) changed", k,
                     (long long)a.from_id, (long long)a.to_id);
            free(arena);
            return 1;
        }
    }
    for (k = 0; k < g; ++k) {
        vfslam_gps_fix a, b;
        int same;
        if (vfslam_get_gps(slam, k, &a) != VFSLAM_OK || vfslam_get_gps(copy, k, &b) != VFSLAM_OK) {
            snprintf(why, why_len, "round trip: GPS fix %u unreadable", k);
            free(arena);
            return 1;
        }
        same = a.node_id == b.node_id && a.is_local == b.is_local && vt_same_bits(a.std_m, b.std_m) &&
               (a.is_local ? vt_same_bits(a.east_m, b.east_m) && vt_same_bits(a.north_m, b.north_m)
                           : vt_same_bits(a.latitude_deg, b.latitude_deg) &&
                                 vt_same_bits(a.longitude_deg, b.longitude_deg));
        if (!same) {
            snprintf(why, why_len, "round trip: GPS fix %u changed", k);
            free(arena);
            return 1;
        }
    }
    free(arena);
    return 0;
}

static int op_round_trip(run *r)
{
    char msg[320];
    r->op = "write_graph+reload";
    trace("%lu write_graph+reload", r->opno);
    if (r->tmp == NULL) return 0;
    r->stats->calls += 3;
    if (round_trip(r->slam, r->tmp, msg, sizeof msg)) return bad(r, "%s", msg);
    return check_ledger(r);
}

/* vfslam_required_bytes / vfslam_init with hostile limits, sizes and alignment. */
static int op_init_probe(run *r)
{
    static const uint32_t table[10] = {0, 1, 2, 16, (uint32_t)(INT32_MAX / 8),
                                       (uint32_t)(INT32_MAX / 8) + 1u, 1u << 28, UINT32_MAX,
                                       UINT32_MAX / 2, 3};
    enum { PROBE_BYTES = 1 << 18 };
    static uint64_t buf[PROBE_BYTES / 8 + 1];
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_config cfg;
    vfslam_t *h = NULL;
    uint8_t b0 = u8(&r->in), b1 = u8(&r->in), b2 = u8(&r->in), mode = u8(&r->in);
    size_t need, bytes;
    unsigned char *base = (unsigned char *)buf;
    int rc, want;
    r->op = "init probe";
    lim.max_nodes = b0 < 200 ? b0 % 24 : table[b0 % 10];
    lim.max_edges = b1 < 200 ? b1 % 40 : table[b1 % 10];
    lim.max_gps_fixes = b2 < 200 ? b2 % 10 : table[b2 % 10];
    need = vfslam_required_bytes(&lim);
    r->stats->calls += 2;
    CHECK(r, (need == 0) == (lim.max_nodes == 0 || lim.max_edges == 0 ||
                             lim.max_nodes > (uint32_t)(INT32_MAX / 8) ||
                             lim.max_edges > (uint32_t)(INT32_MAX / 8) ||
                             lim.max_gps_fixes > (uint32_t)(INT32_MAX / 8) || need == 0),
          "vfslam_required_bytes(%u, %u, %u) = %zu", lim.max_nodes, lim.max_edges,
          lim.max_gps_fixes, need);
    if (need == 0) {
        CHECK(r, lim.max_nodes == 0 || lim.max_edges == 0 || lim.max_nodes > 1000000 ||
                     lim.max_edges > 1000000 || lim.max_gps_fixes > 1000000,
              "vfslam_required_bytes(%u, %u, %u) = 0 for ordinary limits", lim.max_nodes,
              lim.max_edges, lim.max_gps_fixes);
        rc = vfslam_init(buf, sizeof buf, &lim, NULL, &h);
        CHECK(r, rc == VFSLAM_ERR_BAD_LIMITS, "init with limits %u/%u/%u: %d, expected BAD_LIMITS",
              lim.max_nodes, lim.max_edges, lim.max_gps_fixes, rc);
        return 0;
    }
    if (lim.max_nodes < UINT32_MAX) {
        vfslam_limits more = lim;
        more.max_nodes++;
        CHECK(r, vfslam_required_bytes(&more) == 0 || vfslam_required_bytes(&more) >= need,
              "vfslam_required_bytes not monotone in max_nodes");
    }
    vfslam_config_default(&cfg);
    if (mode & 1) rd_config_change(&r->in, &cfg);
    if (need > sizeof buf - 8) {
        /* too large to lay out here: a buffer claimed at its true size must be refused */
        rc = vfslam_init(buf, sizeof buf - 8, &lim, &cfg, &h);
        CHECK(r, rc == VFSLAM_ERR_BUFFER_TOO_SMALL || rc == VFSLAM_ERR_INVALID_ARGUMENT,
              "init of %zu bytes for a %zu-byte arena: %d", sizeof buf - 8, need, rc);
        return 0;
    }
    base += (mode >> 1) % 8 == 7 ? 8 : (mode >> 1) % 8; /* misaligned 1..6, or aligned 0 / 8 */
    bytes = need - ((mode >> 4) % 3 == 2 ? 1 : 0);
    rc = vfslam_init(base, bytes, &lim, &cfg, &h);
    if (((uintptr_t)base & 7u) != 0) want = VFSLAM_ERR_BAD_ALIGNMENT;
    else if (bytes < need) want = VFSLAM_ERR_BUFFER_TOO_SMALL;
    else want = rc == VFSLAM_ERR_INVALID_ARGUMENT ? VFSLAM_ERR_INVALID_ARGUMENT : VFSLAM_OK;
    CHECK(r, rc == want, "init (%u, %u, %u) at offset %d, %zu of %zu bytes: %d, expected %d",
          lim.max_nodes, lim.max_edges, lim.max_gps_fixes, (int)(base - (unsigned char *)buf),
          bytes, need, rc, want);
    if (rc == VFSLAM_OK) {
        /* the fresh handle works at the id extremes */
        uint32_t index = 99;
        CHECK(r, vfslam_add_keyframe(h, INT64_MIN, 0.0) == VFSLAM_OK &&
                     vfslam_node_index(h, INT64_MIN, &index) == VFSLAM_OK && index == 0 &&
                     vfslam_node_index(h, INT64_MAX, &index) == VFSLAM_ERR_UNKNOWN_NODE,
              "a fresh probe handle does not take keyframe INT64_MIN");
        /* the buffer is reused by the next probe: a live handle there would be refused */
        CHECK(r, vfslam_init(base, bytes, &lim, &cfg, &h) == VFSLAM_ERR_LIVE_HANDLE,
              "a second init on the live probe handle was not refused");
        CHECK(r, vfslam_deinit(h) == VFSLAM_OK, "the probe handle does not deinit");
    }
    return 0;
}

/* NULL handles and outputs, and a handle that was never initialised. */
static int op_null_probe(run *r)
{
    static uint64_t zero[8192]; /* larger than any struct vfslam: a stray write stays inside */
    vfslam_t *bad_handle = (vfslam_t *)(void *)zero;
    vfslam_t *h = (u8(&r->in) & 1) ? NULL : bad_handle;
    vfslam_edge e;
    vfslam_pose p;
    vfslam_config c;
    double d;
    int solved = 7;
    r->op = "NULL probe";
    memset(&e, 0, sizeof e);
    vfslam_config_default(&c);
    r->stats->calls += 20;
    CHECK(r, vfslam_add_keyframe(h, 1, 0.0) == VFSLAM_ERR_INVALID_ARGUMENT, "add_keyframe(bad)");
    CHECK(r, vfslam_add_edge(h, &e) == VFSLAM_ERR_INVALID_ARGUMENT, "add_edge(bad)");
    CHECK(r, vfslam_add_gps(h, 1, 0.0, 0.0, 1.0) == VFSLAM_ERR_INVALID_ARGUMENT, "add_gps(bad)");
    CHECK(r, vfslam_add_gps_local(h, 1, 0.0, 0.0, 1.0) == VFSLAM_ERR_INVALID_ARGUMENT, "add_gps_local(bad)");
    CHECK(r, vfslam_solve(h, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "solve(bad)");
    CHECK(r, vfslam_update(h, &solved, NULL) == VFSLAM_ERR_INVALID_ARGUMENT && solved == 0, "update(bad)");
    CHECK(r, vfslam_set_config(h, &c) == VFSLAM_ERR_INVALID_ARGUMENT, "set_config(bad)");
    CHECK(r, vfslam_get_config(h, &c) == VFSLAM_ERR_INVALID_ARGUMENT, "get_config(bad)");
    CHECK(r, vfslam_node_count(h) == 0 && vfslam_edge_count(h) == 0 && vfslam_gps_count(h) == 0,
          "counts(bad)");
    CHECK(r, vfslam_get_pose(h, 1, &p, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "get_pose(bad)");
    CHECK(r, vfslam_chi2(h, &d) == VFSLAM_ERR_INVALID_ARGUMENT, "chi2(bad)");
    CHECK(r, vfslam_solve_due(h) == 0, "solve_due(bad)");
    CHECK(r, vfslam_last_error(h) != NULL, "last_error(bad) is NULL");
    CHECK(r, vfslam_file_load(h, r->tmp ? r->tmp : "/nonexistent", NULL) == VFSLAM_ERR_INVALID_ARGUMENT,
          "file_load(bad handle)");
    /* NULL outputs on the real handle: refused, and nothing changes (checked by the ledger) */
    CHECK(r, vfslam_add_edge(r->slam, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "add_edge(NULL)");
    CHECK(r, vfslam_set_config(r->slam, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "set_config(NULL)");
    CHECK(r, vfslam_get_config(r->slam, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "get_config(NULL)");
    CHECK(r, vfslam_get_pose(r->slam, r->nn ? r->node_id[0] : 0, NULL, NULL) == VFSLAM_ERR_INVALID_ARGUMENT,
          "get_pose(NULL)");
    CHECK(r, vfslam_chi2(r->slam, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "chi2(NULL)");
    CHECK(r, vfslam_node_id(r->slam, 0, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "node_id(NULL)");
    CHECK(r, vfslam_node_index(r->slam, 0, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "node_index(NULL)");
    CHECK(r, vfslam_node_timestamp(r->slam, 0, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "node_timestamp(NULL)");
    CHECK(r, vfslam_get_edge(r->slam, 0, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "get_edge(NULL)");
    CHECK(r, vfslam_get_gps(r->slam, 0, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "get_gps(NULL)");
    CHECK(r, vfslam_get_edge_status(r->slam, 0, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "get_edge_status(NULL)");
    CHECK(r, vfslam_get_georef(r->slam, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "get_georef(NULL)");
    CHECK(r, vfslam_get_pose_enu(r->slam, 0, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "get_pose_enu(NULL)");
    CHECK(r, vfslam_get_pose_geodetic(r->slam, 0, NULL, &d, NULL) == VFSLAM_ERR_INVALID_ARGUMENT,
          "get_pose_geodetic(NULL)");
    CHECK(r, vfslam_file_load(r->slam, NULL, NULL) == VFSLAM_ERR_INVALID_ARGUMENT, "file_load(path NULL)");
    /* a NULL-path load is a rejected call: it leaves its message; clear it the way a caller would */
    (void)vfslam_set_config(r->slam, &r->cfg);
    return check_ledger(r);
}

int vfz_api_sequence(const uint8_t *data, size_t size, const char *tmp_path, char *why,
                     size_t why_len, vfz_stats *stats)
{
    run r;
    vfz_stats local;
    uint8_t b3;
    int fail = 0;
    if (why != NULL && why_len > 0) why[0] = '\0';
    if (stats == NULL) stats = &local;
    memset(stats, 0, sizeof *stats);
    memset(&r, 0, sizeof r);
    r.in.p = data;
    r.in.n = size;
    r.tmp = tmp_path;
    r.why = why;
    r.why_len = why_len;
    r.stats = stats;
    r.lim.max_nodes = 1 + u8(&r.in) % VFZ_MAX_NODES;
    r.lim.max_edges = 1 + u8(&r.in) % VFZ_MAX_EDGES;
    r.lim.max_gps_fixes = u8(&r.in) % (VFZ_MAX_GPS + 1);
    b3 = u8(&r.in);
    vfslam_config_default(&r.cfg);
    if (!(b3 & 1)) {
        r.cfg.method = (vfslam_method)((b3 >> 1) % 3);
        r.cfg.weighting = (vfslam_weighting)((b3 >> 3) & 1);
        r.cfg.linear_solver = (vfslam_linear_solver)((b3 >> 4) & 1);
        r.cfg.outliers = (vfslam_outlier_mode)((b3 >> 5) & 1);
        r.cfg.policy = (vfslam_policy)((b3 >> 6) & 3);
    }
    r.slam = fresh(&r.lim, (b3 & 1) ? NULL : &r.cfg, &r.arena);
    if (r.slam == NULL) {
        bad(&r, "cannot lay out an arena for %u/%u/%u", r.lim.max_nodes, r.lim.max_edges,
            r.lim.max_gps_fixes);
        free(r.arena);
        return 1;
    }
    trace("limits %u/%u/%u, config %s", r.lim.max_nodes, r.lim.max_edges, r.lim.max_gps_fixes,
          (b3 & 1) ? "defaults" : "from byte 3");
    while (!fail && r.in.at < r.in.n) {
        uint8_t op = u8(&r.in) % 16;
        r.opno++;
        switch (op) {
        case 0:
        case 1: fail = op_keyframe(&r); break;
        case 2:
        case 3:
        case 4: fail = op_edge(&r); break;
        case 5: fail = op_gps(&r, 1); break;
        case 6: fail = op_gps(&r, 0); break;
        case 7: fail = op_solve(&r, 0); break;
        case 8: fail = op_solve(&r, 1); break;
        case 9: fail = op_set_config(&r); break;
        case 10: fail = op_read(&r); break;
        case 11: fail = op_geo(&r); break;
        case 12: fail = op_load(&r); break;
        case 13: fail = op_round_trip(&r); break;
        case 14: fail = op_init_probe(&r); break;
        default: fail = op_null_probe(&r); break;
        }
        if (!fail) fail = check_ledger(&r);
    }
    if (tmp_path != NULL) remove(tmp_path);
    free(r.arena);
    return fail;
}

/* --- the loader harness ---------------------------------------------------------------------- */

static uint32_t fnv1a(const uint8_t *p, size_t n)
{
    uint32_t h = 2166136261u;
    size_t k;
    for (k = 0; k < n; ++k) h = (h ^ p[k]) * 16777619u;
    return h;
}

static int loader_bad(char *why, size_t len, const char *fmt, ...)
{
    va_list ap;
    if (why == NULL || len == 0) return 1;
    va_start(ap, fmt);
    vsnprintf(why, len, fmt, ap);
    va_end(ap);
    return 1;
}

int vfz_g2o_reader(const uint8_t *data, size_t size, const char *tmp_path, char *why,
                   size_t why_len, vfz_stats *stats)
{
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_file_report scan, load;
    vfslam_config cfg;
    vfslam_t *slam;
    void *arena;
    state before, after;
    char diff[256];
    uint32_t h = fnv1a(data, size), pre_nodes = 0;
    int rc_scan, rc, fail = 0;
    vfz_stats local;
    if (why != NULL && why_len > 0) why[0] = '\0';
    if (stats == NULL) stats = &local;
    memset(stats, 0, sizeof *stats);
    if (tmp_path == NULL || write_file(tmp_path, data, size) != 0) return 0;

    rc_scan = vfslam_file_scan(tmp_path, &lim, &scan);
    stats->calls++;
    if (!code_in(rc_scan, CODES_SCAN)) {
        remove(tmp_path);
        return loader_bad(why, why_len, "vfslam_file_scan returned %d", rc_scan);
    }
    if (rc_scan != VFSLAM_OK) {
        if (scan.message[0] == '\0') {
            remove(tmp_path);
            return loader_bad(why, why_len, "vfslam_file_scan failed (%d) without a message", rc_scan);
        }
        lim.max_nodes = 4;
        lim.max_edges = 4;
        lim.max_gps_fixes = 2;
    }
    if (lim.max_nodes > VFZ_LOADER_MAX_ITEMS || lim.max_edges > VFZ_LOADER_MAX_ITEMS ||
        lim.max_gps_fixes > VFZ_LOADER_MAX_ITEMS) {
        remove(tmp_path);
        return 0;
    }
    /* the arena: room for two keyframes and an edge of our own, and either room for the file or,
     * one time in four, one edge or keyframe too few, so the load fails late and rolls back */
    lim.max_nodes += 2;
    lim.max_edges += 1;
    if (h % 4 == 3) {
        if (h & 4) lim.max_edges -= 2; else lim.max_nodes -= 3;
        if (lim.max_edges == 0) lim.max_edges = 1;
        if (lim.max_nodes == 0) lim.max_nodes = 1;
    }
    vfslam_config_default(&cfg);
    cfg.method = (vfslam_method)((h >> 4) % 3);
    cfg.outliers = (vfslam_outlier_mode)((h >> 6) & 1);
    cfg.linear_solver = (vfslam_linear_solver)((h >> 7) & 1);
    slam = fresh(&lim, &cfg, &arena);
    if (slam == NULL) {
        remove(tmp_path);
        return loader_bad(why, why_len, "no arena for %u/%u/%u", lim.max_nodes, lim.max_edges,
                          lim.max_gps_fixes);
    }
    /* something the load must keep: keyframes -7 and 0 (0 is often an id of the file too) */
    if (h & 8) {
        vfslam_edge e;
        memset(&e, 0, sizeof e);
        e.from_id = -7;
        e.to_id = 0;
        e.dx = 0.5;
        e.dtheta = 0.25;
        diag(e.information, 100.0, 100.0, 400.0);
        e.sensor = VFSLAM_SENSOR_WHEEL;
        if (vfslam_add_keyframe(slam, -7, 1.5) == VFSLAM_OK) pre_nodes++;
        if (lim.max_nodes > 1 && vfslam_add_keyframe(slam, 0, 2.5) == VFSLAM_OK) pre_nodes++;
        if (pre_nodes == 2) (void)vfslam_add_edge(slam, &e);
    }
    trace("loader: scan %d (%u nodes %u edges %u fixes), arena %u/%u/%u, method %d outliers %d "
          "linear %d, %u keyframes preloaded",
          rc_scan, scan.nodes, scan.edges, scan.gps_fixes, lim.max_nodes, lim.max_edges,
          lim.max_gps_fixes, (int)cfg.method, (int)cfg.outliers, (int)cfg.linear_solver, pre_nodes);
    state_take(slam, &before);
    rc = vfslam_file_load(slam, tmp_path, &load);
    trace("loader: load %d %s", rc, load.message);
    stats->calls++;
    if (!code_in(rc, CODES_LOAD)) {
        fail = loader_bad(why, why_len, "vfslam_file_load returned %d (%s)", rc, load.message);
    } else if ((rc_scan == VFSLAM_ERR_PARSE) != (rc == VFSLAM_ERR_PARSE)) {
        fail = loader_bad(why, why_len, "scan said %d (%s) but load said %d (%s)", rc_scan,
                          scan.message, rc, load.message);
    } else if (rc == VFSLAM_ERR_PARSE && scan.error_line != load.error_line) {
        fail = loader_bad(why, why_len, "scan found the syntax error on line %ld, load on %ld",
                          scan.error_line, load.error_line);
    } else if (rc != VFSLAM_OK) {
        stats->rejected++;
        state_take(slam, &after);
        if (!state_same(&before, &after, diff, sizeof diff))
            fail = loader_bad(why, why_len, "failed load (%d: %s) changed the handle: %s", rc,
                              load.message, diff);
        else if (!message_holds(vfslam_last_error(slam), load.message, rc) || load.message[0] == '\0')
            fail = loader_bad(why, why_len, "failed load: last error \"%s\", report \"%s\"",
                              vfslam_last_error(slam), load.message);
        else if (message_repeats(vfslam_last_error(slam), rc) || message_repeats(load.message, rc))
            fail = loader_bad(why, why_len, "failed load: a message repeats itself: \"%s\", "
                              "report \"%s\"", vfslam_last_error(slam), load.message);
        state_free(&after);
    } else {
        uint32_t n = vfslam_node_count(slam), m = vfslam_edge_count(slam), g = vfslam_gps_count(slam);
        stats->accepted++;
        if (rc_scan != VFSLAM_OK || load.edges != scan.edges || load.nodes != scan.nodes ||
            load.gps_fixes != scan.gps_fixes)
            fail = loader_bad(why, why_len, "load counted %u/%u/%u, scan %u/%u/%u (rc %d)",
                              load.nodes, load.edges, load.gps_fixes, scan.nodes, scan.edges,
                              scan.gps_fixes, rc_scan);
        else if (m != before.edges + load.edges || g != before.gps + load.gps_fixes ||
                 n < before.nodes || n > before.nodes + load.nodes)
            fail = loader_bad(why, why_len, "load of %u/%u/%u took counts %u/%u/%u -> %u/%u/%u",
                              load.nodes, load.edges, load.gps_fixes, before.nodes, before.edges,
                              before.gps, n, m, g);
        if (!fail) {
            /* everything that was there before is still there, bit for bit */
            uint32_t k;
            state_take(slam, &after);
            for (k = 0; k < before.nodes && !fail; ++k)
                if (after.node[k].id != before.node[k].id ||
                    !vt_same_bits(after.node[k].ts, before.node[k].ts) ||
                    (before.node[k].rc == VFSLAM_OK && !vt_same_pose(&after.node[k].pose, &before.node[k].pose)))
                    fail = loader_bad(why, why_len, "node %u changed in a successful load", k);
            for (k = 0; k < before.edges && !fail; ++k)
                if (!vt_same_edge(&after.edge[k], &before.edge[k]))
                    fail = loader_bad(why, why_len, "edge %u changed in a successful load", k);
            state_free(&after);
        }
        if (!fail && vfslam_edge_count(slam) > 0) {
            vfslam_solve_stats st;
            uint32_t k;
            unsigned long expect = CODES_SOLVE;
            rc = vfslam_solve(slam, &st);
            stats->calls++;
            if (!code_in(rc, expect)) {
                fail = loader_bad(why, why_len, "solve returned %d (%s)", rc, vfslam_last_error(slam));
            } else if (rc == VFSLAM_OK) {
                double chi2 = NAN;
                stats->solves_ok++;
                for (k = 0; k < vfslam_node_count(slam) && !fail; ++k) {
                    int64_t id;
                    vfslam_pose p;
                    vfslam_pose_source src;
                    int prc;
                    if (vfslam_node_id(slam, k, &id) != VFSLAM_OK) {
                        fail = loader_bad(why, why_len, "node %u has no id", k);
                        break;
                    }
                    prc = vfslam_get_pose(slam, id, &p, &src);
                    /* a keyframe no edge connects to the first one has no pose (issue 17) */
                    if (k > 0 && prc == VFSLAM_ERR_NO_SOLUTION && src == VFSLAM_POSE_NONE) continue;
                    if (prc != VFSLAM_OK || src != VFSLAM_POSE_SOLVED || !pose_finite(&p))
                        fail = loader_bad(why, why_len, "after a solve node %u has no finite pose", k);
                }
                if (!fail && (vfslam_chi2(slam, &chi2) != VFSLAM_OK || !isfinite(chi2)))
                    fail = loader_bad(why, why_len, "after a solve chi2 is %g", chi2);
            } else {
                stats->solves_failed++;
                if (message_repeats(vfslam_last_error(slam), rc))
                    fail = loader_bad(why, why_len, "failed solve: the message \"%s\" repeats "
                                      "itself", vfslam_last_error(slam));
            }
        }
        if (!fail) {
            stats->calls += 3;
            fail = round_trip(slam, tmp_path, why, why_len);
        }
    }
    state_free(&before);
    free(arena);
    remove(tmp_path);
    return fail;
}
