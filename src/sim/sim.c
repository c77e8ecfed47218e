/*
 * vfslam-sim (include/vfslam/sim.h): a robot on a city street grid.
 *
 * The robot moves on a lattice of step-sized cells; intersections are every `steps_per_block`
 * cells, and there it picks straight, left or right at random among the streets that stay inside
 * the city (a U-turn only if nothing else is possible, which a grid never forces).  The turn is
 * folded into the edge that reaches the intersection: (step, 0, +-pi/2), so turning edges carry
 * both translation and rotation and no edge is a pure rotation.
 *
 * Determinism: every random draw comes from xoshiro256** streams seeded by splitmix64, one stream
 * per purpose (path, odometry noise, loop closures, GPS, false closures), so changing one option
 * (noise_free, gps_every) never changes what the others produce.  Normals use Box-Muller with a
 * log and sin/cos written here in plain + - * / (libm's may differ by an ulp between machines and
 * CPU dispatch variants), and true headings are multiples of pi/2 handled through exact direction
 * vectors.  The output is therefore bit-identical on any IEEE-754 machine that does not contract
 * a*b+c into fused multiply-adds; GCC in ISO mode does not, and the pragma below tells clang.
 * Only GPS latitude/longitude pass through GeographicLib.
 */
#include "vfslam/sim.h"

#include "core/internal.h"
#include "core/splitmix.h"
#include "geo/geo.h"

#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#define SIM_PI 3.14159265358979323846
#define SIM_LN2 0.69314718055994530942
#define SIM_SQRT1_2 0.70710678118654752440

/* Chains scanned per spatial-hash bucket, newest first: bounds the work per keyframe, so a drive
 * that revisits the same corner thousands of times stays O(n). */
#define LOOP_SCAN_CAP 64

/* Directions east, north, west, south: exact cos and sin of dir * pi/2. */
static const int k_cos[4] = {1, 0, -1, 0};
static const int k_sin[4] = {0, 1, 0, -1};
static const double k_heading[4] = {0.0, SIM_PI / 2, SIM_PI, -SIM_PI / 2};

/* --- random numbers --------------------------------------------------------------------- */

typedef struct rng {
    uint64_t s[4];
    int has_spare;
    double spare;
} rng;

enum { STREAM_PATH = 1, STREAM_ODOMETRY, STREAM_LOOP, STREAM_GPS, STREAM_FALSE };

static uint64_t rotl(uint64_t x, int k)
{
    return (x << k) | (x >> (64 - k));
}

/* Stream `stream` of seed `seed`: the pair is hashed, so nearby seeds give unrelated streams. */
static void rng_seed(rng *r, uint64_t seed, uint64_t stream)
{
    uint64_t x = seed, t = stream;
    int k;
    /* splitmix64 is the seeding generator Blackman and Vigna recommend for xoshiro */
    x ^= vfs_splitmix64_next(&t);
    for (k = 0; k < 4; ++k)
        r->s[k] = vfs_splitmix64_next(&x);
    r->has_spare = 0;
    r->spare = 0.0;
}

/* xoshiro256** (Blackman and Vigna). */
static uint64_t rng_next(rng *r)
{
    uint64_t *s = r->s;
    uint64_t out = rotl(s[1] * 5, 7) * 9;
    uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return out;
}

/* Uniform in [0, 1) with 53 random bits. */
static double rng_uniform(rng *r)
{
    return (double)(rng_next(r) >> 11) * 0x1.0p-53;
}

/* Uniform integer in [0, n), n >= 1, without modulo bias. */
static uint64_t rng_below(rng *r, uint64_t n)
{
    uint64_t threshold = (0 - n) % n, x;
    do
        x = rng_next(r);
    while (x < threshold);
    return x % n;
}

/* ln x for x in (0, 1]: x = m 2^e, m in [1/sqrt2, sqrt2), ln m = 2 atanh s, s = (m-1)/(m+1). */
static double det_log(double x)
{
    int e, k;
    double m = frexp(x, &e), s, s2, p;
    if (m < SIM_SQRT1_2) {
        m *= 2.0;
        --e;
    }
    s = (m - 1.0) / (m + 1.0);
    s2 = s * s; /* <= 0.0295: 12 odd terms reach double precision */
    p = 1.0 / 23.0;
    for (k = 10; k >= 0; --k)
        p = p * s2 + 1.0 / (double)(2 * k + 1);
    return (double)e * SIM_LN2 + 2.0 * s * p;
}

/* cos and sin of 2 pi u for u in [0, 1): exact quadrant, Taylor series on [0, pi/2). */
static void det_cos_sin(double u, double *c, double *s)
{
    double t = 4.0 * u, x, x2, pc = 1.0, ps = 1.0, cq, sq;
    int q = (int)t, k;
    x = (t - (double)q) * (SIM_PI / 2);
    x2 = x * x;
    for (k = 12; k >= 1; --k) {
        pc = 1.0 - x2 / (double)((2 * k - 1) * (2 * k)) * pc;
        ps = 1.0 - x2 / (double)((2 * k) * (2 * k + 1)) * ps;
    }
    cq = pc;
    sq = x * ps;
    switch (q & 3) {
    case 0: *c = cq; *s = sq; break;
    case 1: *c = -sq; *s = cq; break;
    case 2: *c = -cq; *s = -sq; break;
    default: *c = sq; *s = -cq; break;
    }
}

/* Standard normal (Box-Muller; the second value of each pair is kept for the next call). */
static double rng_normal(rng *r)
{
    double u1, u2, rad, c, s;
    if (r->has_spare) {
        r->has_spare = 0;
        return r->spare;
    }
    u1 = 1.0 - rng_uniform(r); /* (0, 1]: the log stays finite */
    u2 = rng_uniform(r);
    rad = sqrt(-2.0 * det_log(u1));
    det_cos_sin(u2, &c, &s);
    r->spare = rad * s;
    r->has_spare = 1;
    return rad * c;
}

/* --- geometry --------------------------------------------------------------------------- */

/* Angle in (-pi, pi]. */
static double wrap_angle(double a)
{
    return a - 2.0 * SIM_PI * ceil((a - SIM_PI) / (2.0 * SIM_PI));
}

/* The robot's state on the lattice: position in step units and direction 0..3. */
typedef struct lattice_pose {
    int64_t ix, iy;
    int dir;
} lattice_pose;

/* T_ab = T_a^-1 T_b from the lattice states: rotations by multiples of pi/2 are exact. */
static void relative_pose(const vfslam_pose *a, int dir_a, const vfslam_pose *b, int dir_b,
                          double *dx, double *dy, double *dtheta)
{
    double ex = b->x - a->x, ey = b->y - a->y;
    double c = (double)k_cos[dir_a], s = (double)k_sin[dir_a];
    *dx = c * ex + s * ey;
    *dy = -s * ex + c * ey;
    *dtheta = k_heading[(dir_b - dir_a + 4) & 3];
}

/* --- configuration ---------------------------------------------------------------------- */

void vfslam_sim_config_default(vfslam_sim_config *c)
{
    if (c == NULL)
        return;
    memset(c, 0, sizeof *c);
    c->seed = 1;
    c->keyframes = 1000;
    c->grid_blocks = 10;
    c->block_m = 10.0;
    c->step_m = 1.0;
    c->sigma_xy_m = 0.05;
    c->sigma_theta_rad = 0.01;
    c->loop_radius_m = 1.5;
    c->loop_min_gap = 30;
    c->loop_probability = 0.3;
    c->loop_sigma_xy_m = 0.05;
    c->loop_sigma_theta_rad = 0.01;
    c->gps_every = 0;
    c->gps_sigma_m = 1.5;
    c->origin_lat_deg = 48.8566;
    c->origin_lon_deg = 2.3522;
    c->false_loop_fraction = 0.0;
    c->noise_free = 0;
    c->first_id = 0;
    c->id_stride = 1;
}

/* A standard deviation whose information 1/sigma^2 is a finite positive number. */
static int good_sigma(double s)
{
    double info = 1.0 / (s * s);
    return isfinite(s) && s > 0.0 && isfinite(info) && info > 0.0;
}

/* Whole steps per block (>= 1), or 0 if the lattice would be unreasonably fine. */
static int64_t steps_per_block(const vfslam_sim_config *c)
{
    double r = floor(c->block_m / c->step_m + 0.5);
    if (!(r <= 1e6))
        return 0;
    return r < 1.0 ? 1 : (int64_t)r;
}

/* first_id + (n - 1) * stride stays inside int64 (unsigned arithmetic: no overflow on the way). */
static int ids_fit(int64_t first, int64_t stride, uint32_t n)
{
    uint64_t span = (uint64_t)n - 1, room, step;
    if (stride == 0)
        return 0;
    if (span == 0)
        return 1;
    if (stride > 0) {
        room = (uint64_t)INT64_MAX - (uint64_t)first;
        step = (uint64_t)stride;
    } else {
        room = (uint64_t)first - (uint64_t)INT64_MIN;
        step = (uint64_t)0 - (uint64_t)stride;
    }
    return step <= room / span;
}

/* first_id + k * stride, in modular arithmetic: ids_fit() makes the result exact. */
static int64_t node_id(const vfslam_sim_config *c, uint32_t k)
{
    return (int64_t)((uint64_t)c->first_id + (uint64_t)k * (uint64_t)c->id_stride);
}

static int config_valid(const vfslam_sim_config *c)
{
    if (c->keyframes < 1 || c->grid_blocks < 1 || c->grid_blocks > 100000)
        return 0;
    if (!(isfinite(c->block_m) && c->block_m > 0.0 && isfinite(c->step_m) && c->step_m > 0.0))
        return 0;
    if (steps_per_block(c) == 0)
        return 0;
    if (!good_sigma(c->sigma_xy_m) || !good_sigma(c->sigma_theta_rad) ||
        !good_sigma(c->loop_sigma_xy_m) || !good_sigma(c->loop_sigma_theta_rad))
        return 0;
    if (!(isfinite(c->loop_radius_m) && c->loop_radius_m >= 0.0))
        return 0;
    /* hash cells of loop_radius must number fewer than int64 can index */
    if (c->loop_radius_m > 0.0 && !((double)c->grid_blocks * c->block_m / c->loop_radius_m < 1e15))
        return 0;
    if (!(c->loop_probability >= 0.0 && c->loop_probability <= 1.0))
        return 0;
    if (!(isfinite(c->false_loop_fraction) && c->false_loop_fraction >= 0.0 &&
          c->false_loop_fraction <= 1e6))
        return 0;
    if (c->gps_every > 0) {
        if (!good_sigma(c->gps_sigma_m))
            return 0;
        if (!(c->origin_lat_deg >= -90.0 && c->origin_lat_deg <= 90.0 &&
              isfinite(c->origin_lon_deg)))
            return 0;
    }
    return ids_fit(c->first_id, c->id_stride, c->keyframes);
}

/* --- generation ------------------------------------------------------------------------- */

/* One edge under construction: the edge, whether it is false, and its newer node. */
typedef struct edge_build {
    vfslam_edge e;
    uint32_t newer;
    uint32_t seq;               /* false closures: generation order, the sort's tie-break */
    uint8_t is_false;
} edge_build;

/* Everything generation needs besides the output. */
typedef struct sim_state {
    const vfslam_sim_config *c;
    uint32_t n;
    double step;                /* metres per lattice cell: block_m / steps_per_block */
    int64_t spb, extent;        /* steps per block; city side in cells */
    rng path, odo, loop, gps, fake;
    uint8_t *dir;               /* direction of each node */
    edge_build *built;          /* odometry and true closures in time order */
    uint32_t built_count, true_loops;
    edge_build *fakes;
    uint32_t fake_count;
    /* spatial hash over keyframe positions: bucket heads and per-node chain links */
    uint32_t *head, *next;
    uint64_t mask;
    double cell;
} sim_state;

static void *alloc_array(size_t count, size_t size)
{
    if (size != 0 && count > (size_t)-1 / size)
        return NULL;
    return malloc(count != 0 ? count * size : 1);
}

static void edge_info(vfslam_edge *e, double sigma_xy, double sigma_theta)
{
    double ixy = 1.0 / (sigma_xy * sigma_xy);
    e->information[0] = ixy;
    e->information[1] = 0.0;
    e->information[2] = 0.0;
    e->information[3] = ixy;
    e->information[4] = 0.0;
    e->information[5] = 1.0 / (sigma_theta * sigma_theta);
}

/* The measured edge a -> b: true relative pose plus N(0, sigma) noise on each component.  The
 * noise is drawn even when noise_free so the random streams do not depend on that flag. */
static void measure(sim_state *st, rng *r, const vfslam_sim_graph *g, uint32_t a, uint32_t b,
                    double sigma_xy, double sigma_theta, vfslam_edge *e)
{
    double nx = rng_normal(r), ny = rng_normal(r), nt = rng_normal(r);
    relative_pose(&g->truth[a], st->dir[a], &g->truth[b], st->dir[b], &e->dx, &e->dy, &e->dtheta);
    if (!st->c->noise_free) {
        e->dx += sigma_xy * nx;
        e->dy += sigma_xy * ny;
        e->dtheta = wrap_angle(e->dtheta + sigma_theta * nt);
    }
    e->from_id = g->ids[a];
    e->to_id = g->ids[b];
    edge_info(e, sigma_xy, sigma_theta);
}

/* Is the intersection one block along `dir` still inside the city? */
static int street_exists(const sim_state *st, const lattice_pose *p, int dir)
{
    int64_t x = p->ix + st->spb * k_cos[dir], y = p->iy + st->spb * k_sin[dir];
    return x >= 0 && y >= 0 && x <= st->extent && y <= st->extent;
}

/* At an intersection: straight, left or right uniformly among the streets that exist. */
static int choose_direction(sim_state *st, const lattice_pose *p)
{
    int options[3], count = 0, k;
    const int turn[3] = {0, 1, 3};
    for (k = 0; k < 3; ++k) {
        int d = (p->dir + turn[k]) & 3;
        if (street_exists(st, p, d))
            options[count++] = d;
    }
    if (count == 0)
        return (p->dir + 2) & 3; /* dead end: only a U-turn is left */
    return options[rng_below(&st->path, (uint64_t)count)];
}

/* Drive: truth poses and directions of every node, in keyframe order. */
static void drive(sim_state *st, vfslam_sim_graph *g)
{
    lattice_pose p = {0, 0, 0};
    uint32_t k;
    for (k = 0; k < st->n; ++k) {
        if (k > 0) {
            p.ix += k_cos[p.dir];
            p.iy += k_sin[p.dir];
            if (p.ix % st->spb == 0 && p.iy % st->spb == 0)
                p.dir = choose_direction(st, &p);
        }
        st->dir[k] = (uint8_t)p.dir;
        g->truth[k].x = (double)p.ix * st->step;
        g->truth[k].y = (double)p.iy * st->step;
        g->truth[k].theta = k_heading[p.dir];
    }
}

static uint64_t cell_hash(int64_t cx, int64_t cy)
{
    /* the two coordinates multiplied by distinct odd constants (the golden-ratio gamma and
     * xxHash64's PRIME64_2) so (cx, cy) and (cy, cx) differ, then one splitmix64 step */
    uint64_t h = (uint64_t)cx * VFS_SPLITMIX64_GAMMA ^ (uint64_t)cy * UINT64_C(0xC2B2AE3D27D4EB4F);
    return vfs_splitmix64_next(&h);
}

static void cell_of(const sim_state *st, const vfslam_pose *p, int64_t *cx, int64_t *cy)
{
    *cx = (int64_t)floor(p->x / st->cell);
    *cy = (int64_t)floor(p->y / st->cell);
}

/* The nearest earlier node within loop_radius and at least loop_min_gap back, or UINT32_MAX. */
static uint32_t loop_partner(const sim_state *st, const vfslam_sim_graph *g, uint32_t k)
{
    const vfslam_pose *pk = &g->truth[k];
    uint32_t gap = st->c->loop_min_gap > 0 ? st->c->loop_min_gap : 1, best = UINT32_MAX;
    double r2 = st->c->loop_radius_m * st->c->loop_radius_m, best_d2 = 0.0;
    int64_t cx, cy;
    int ox, oy;
    cell_of(st, pk, &cx, &cy);
    for (ox = -1; ox <= 1; ++ox) {
        for (oy = -1; oy <= 1; ++oy) {
            uint32_t j = st->head[cell_hash(cx + ox, cy + oy) & st->mask];
            int seen;
            for (seen = 0; j != UINT32_MAX && seen < LOOP_SCAN_CAP; ++seen, j = st->next[j]) {
                double ex = g->truth[j].x - pk->x, ey = g->truth[j].y - pk->y;
                double d2 = ex * ex + ey * ey;
                if (k - j < gap || d2 > r2)
                    continue;
                if (best == UINT32_MAX || d2 < best_d2 || (d2 == best_d2 && j < best)) {
                    best = j;
                    best_d2 = d2;
                }
            }
        }
    }
    return best;
}

static void hash_insert(sim_state *st, const vfslam_sim_graph *g, uint32_t k)
{
    int64_t cx, cy;
    uint64_t b;
    cell_of(st, &g->truth[k], &cx, &cy);
    b = cell_hash(cx, cy) & st->mask;
    st->next[k] = st->head[b];
    st->head[b] = k;
}

/* Odometry k-1 -> k and at most one true closure per keyframe, in time order. */
static void measure_drive(sim_state *st, const vfslam_sim_graph *g)
{
    const vfslam_sim_config *c = st->c;
    int closures = st->head != NULL;
    uint32_t k;
    for (k = 0; k < st->n; ++k) {
        if (k > 0) {
            edge_build *b = &st->built[st->built_count++];
            measure(st, &st->odo, g, k - 1, k, c->sigma_xy_m, c->sigma_theta_rad, &b->e);
            b->e.sensor = VFSLAM_SENSOR_ODOMETRY;
            b->newer = k;
            b->is_false = 0;
        }
        if (closures) {
            uint32_t j = loop_partner(st, g, k);
            if (j != UINT32_MAX && rng_uniform(&st->loop) < c->loop_probability) {
                edge_build *b = &st->built[st->built_count++];
                measure(st, &st->loop, g, j, k, c->loop_sigma_xy_m, c->loop_sigma_theta_rad,
                        &b->e);
                b->e.sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
                b->newer = k;
                b->is_false = 0;
                ++st->true_loops;
            }
            hash_insert(st, g, k);
        }
    }
}

/* Time order of false closures: by newer node, then generation order (a total order, so every
 * qsort gives the same result). */
static int fake_cmp(const void *pa, const void *pb)
{
    const edge_build *a = pa, *b = pb;
    if (a->newer != b->newer)
        return a->newer < b->newer ? -1 : 1;
    return (a->seq > b->seq) - (a->seq < b->seq);
}

/* round(fraction * true closures) closures between random pairs at least loop_min_gap apart,
 * with transforms uniform in +-block_m and +-pi, sorted into time order. */
static int make_fakes(sim_state *st, const vfslam_sim_graph *g)
{
    const vfslam_sim_config *c = st->c;
    uint32_t gap = c->loop_min_gap > 0 ? c->loop_min_gap : 1, k;
    double want = floor(c->false_loop_fraction * (double)st->true_loops + 0.5);
    if (want <= 0.0 || st->n <= gap)
        return VFSLAM_OK;
    if (want > (double)(UINT32_MAX - st->built_count))
        return VFSLAM_ERR_INVALID_ARGUMENT;
    st->fake_count = (uint32_t)want;
    st->fakes = alloc_array(st->fake_count, sizeof *st->fakes);
    if (st->fakes == NULL)
        return VFSLAM_ERR_OUT_OF_MEMORY;
    for (k = 0; k < st->fake_count; ++k) {
        edge_build *b = &st->fakes[k];
        uint32_t newer = gap + (uint32_t)rng_below(&st->fake, (uint64_t)(st->n - gap));
        uint32_t older = (uint32_t)rng_below(&st->fake, (uint64_t)(newer - gap) + 1);
        b->e.from_id = g->ids[older];
        b->e.to_id = g->ids[newer];
        b->e.dx = (2.0 * rng_uniform(&st->fake) - 1.0) * c->block_m;
        b->e.dy = (2.0 * rng_uniform(&st->fake) - 1.0) * c->block_m;
        b->e.dtheta = (2.0 * rng_uniform(&st->fake) - 1.0) * SIM_PI;
        edge_info(&b->e, c->loop_sigma_xy_m, c->loop_sigma_theta_rad);
        b->e.sensor = VFSLAM_SENSOR_LOOP_CLOSURE;
        b->newer = newer;
        b->seq = k;
        b->is_false = 1;
    }
    qsort(st->fakes, st->fake_count, sizeof *st->fakes, fake_cmp);
    return VFSLAM_OK;
}

/* Output edges: the drive's and the false ones merged by newer node (drive's first on ties). */
static int merge_edges(sim_state *st, vfslam_sim_graph *g)
{
    uint32_t m = st->built_count + st->fake_count, a = 0, b = 0, k;
    g->edges = alloc_array(m, sizeof *g->edges);
    g->edge_is_false = alloc_array(m, sizeof *g->edge_is_false);
    if (g->edges == NULL || g->edge_is_false == NULL)
        return VFSLAM_ERR_OUT_OF_MEMORY;
    for (k = 0; k < m; ++k) {
        const edge_build *src;
        int drive_first = b == st->fake_count ||
                          (a < st->built_count && st->built[a].newer <= st->fakes[b].newer);
        if (drive_first)
            src = &st->built[a++];
        else
            src = &st->fakes[b++];
        g->edges[k] = src->e;
        g->edge_is_false[k] = src->is_false;
    }
    g->edge_count = m;
    return VFSLAM_OK;
}

/* A fix on every gps_every-th keyframe (k + 1 divisible): floor(keyframes / gps_every) fixes. */
static int make_gps(sim_state *st, vfslam_sim_graph *g)
{
    const vfslam_sim_config *c = st->c;
    int geodetic = vfs_geo_available();
    uint32_t count = c->gps_every > 0 ? st->n / c->gps_every : 0, q;
    g->gps = alloc_array(count, sizeof *g->gps);
    if (g->gps == NULL)
        return VFSLAM_ERR_OUT_OF_MEMORY;
    for (q = 0; q < count; ++q) {
        uint32_t k = (q + 1) * c->gps_every - 1;
        vfslam_sim_gps *f = &g->gps[q];
        double ne = rng_normal(&st->gps), nn = rng_normal(&st->gps);
        f->node_id = g->ids[k];
        f->std_m = c->gps_sigma_m;
        f->east_m = g->truth[k].x + (c->noise_free ? 0.0 : c->gps_sigma_m * ne);
        f->north_m = g->truth[k].y + (c->noise_free ? 0.0 : c->gps_sigma_m * nn);
        f->latitude_deg = NAN;
        f->longitude_deg = NAN;
        if (geodetic) {
            int rc = vfs_geo_reverse(c->origin_lat_deg, c->origin_lon_deg, f->east_m, f->north_m,
                                     &f->latitude_deg, &f->longitude_deg);
            if (rc < 0)
                return rc;
        }
    }
    g->gps_count = count;
    return VFSLAM_OK;
}

/* The spatial hash: a power-of-two table of at least 2n buckets (capped), cells of loop_radius. */
static int make_hash(sim_state *st)
{
    size_t buckets = 1024, k;
    if (!(st->c->loop_radius_m > 0.0 && st->c->loop_probability > 0.0))
        return VFSLAM_OK; /* no closures asked for: no table */
    while (buckets < 2 * (size_t)st->n && buckets < ((size_t)1 << 28))
        buckets *= 2;
    st->head = alloc_array(buckets, sizeof *st->head);
    st->next = alloc_array(st->n, sizeof *st->next);
    if (st->head == NULL || st->next == NULL)
        return VFSLAM_ERR_OUT_OF_MEMORY;
    for (k = 0; k < buckets; ++k)
        st->head[k] = UINT32_MAX;
    st->mask = (uint64_t)buckets - 1;
    st->cell = st->c->loop_radius_m;
    return VFSLAM_OK;
}

static void state_free(sim_state *st)
{
    free(st->dir);
    free(st->built);
    free(st->fakes);
    free(st->head);
    free(st->next);
}

static void state_init(sim_state *st, const vfslam_sim_config *c)
{
    memset(st, 0, sizeof *st);
    st->c = c;
    st->n = c->keyframes;
    st->spb = steps_per_block(c);
    st->step = c->block_m / (double)st->spb;
    st->extent = st->spb * (int64_t)c->grid_blocks;
    rng_seed(&st->path, c->seed, STREAM_PATH);
    rng_seed(&st->odo, c->seed, STREAM_ODOMETRY);
    rng_seed(&st->loop, c->seed, STREAM_LOOP);
    rng_seed(&st->gps, c->seed, STREAM_GPS);
    rng_seed(&st->fake, c->seed, STREAM_FALSE);
}

static int generate(sim_state *st, vfslam_sim_graph *g)
{
    uint32_t k;
    int rc;
    g->node_count = st->n;
    g->ids = alloc_array(st->n, sizeof *g->ids);
    g->truth = alloc_array(st->n, sizeof *g->truth);
    st->dir = alloc_array(st->n, sizeof *st->dir);
    /* odometry n - 1, closures at most one per keyframe */
    st->built = alloc_array(2 * (size_t)st->n, sizeof *st->built);
    if (g->ids == NULL || g->truth == NULL || st->dir == NULL || st->built == NULL)
        return VFSLAM_ERR_OUT_OF_MEMORY;
    if ((rc = make_hash(st)) < 0)
        return rc;
    for (k = 0; k < st->n; ++k)
        g->ids[k] = node_id(st->c, k);
    drive(st, g);
    measure_drive(st, g);
    if ((rc = make_fakes(st, g)) < 0)
        return rc;
    if ((rc = merge_edges(st, g)) < 0)
        return rc;
    return make_gps(st, g);
}

int vfslam_sim_generate(const vfslam_sim_config *config, vfslam_sim_graph *graph)
{
    sim_state st;
    int rc;
    if (graph == NULL)
        return VFSLAM_ERR_INVALID_ARGUMENT;
    memset(graph, 0, sizeof *graph);
    if (config == NULL || !config_valid(config))
        return VFSLAM_ERR_INVALID_ARGUMENT;
    state_init(&st, config);
    rc = generate(&st, graph);
    state_free(&st);
    if (rc < 0)
        vfslam_sim_free(graph);
    return rc;
}

void vfslam_sim_free(vfslam_sim_graph *graph)
{
    if (graph == NULL)
        return;
    free(graph->ids);
    free(graph->truth);
    free(graph->edges);
    free(graph->edge_is_false);
    free(graph->gps);
    memset(graph, 0, sizeof *graph);
}

vfslam_limits vfslam_sim_limits(const vfslam_sim_graph *graph)
{
    vfslam_limits l = {1, 1, 0, 0, 0};
    if (graph != NULL) {
        l.max_nodes = graph->node_count > 0 ? graph->node_count : 1;
        l.max_edges = graph->edge_count > 0 ? graph->edge_count : 1;
        l.max_gps_fixes = graph->gps_count;
    }
    return l;
}

/* --- feeding and writing ---------------------------------------------------------------- */

/* Keyframe index of `id` (ids are monotone in keyframe order), or UINT32_MAX. */
static uint32_t node_of(const vfslam_sim_graph *g, int64_t id)
{
    uint32_t lo = 0, hi = g->node_count;
    int ascending = g->node_count < 2 || g->ids[1] > g->ids[0];
    while (lo < hi) {
        uint32_t mid = lo + (hi - lo) / 2;
        int64_t v = g->ids[mid];
        if (v == id)
            return mid;
        if ((v < id) == ascending)
            lo = mid + 1;
        else
            hi = mid;
    }
    return UINT32_MAX;
}

static uint32_t newer_node(const vfslam_sim_graph *g, const vfslam_edge *e)
{
    uint32_t a = node_of(g, e->from_id), b = node_of(g, e->to_id);
    if (a == UINT32_MAX || b == UINT32_MAX)
        return UINT32_MAX;
    return a > b ? a : b;
}

static int feed_gps(const vfslam_sim_gps *f, vfslam_t *slam)
{
    if (vfs_geo_available() && isfinite(f->latitude_deg) && isfinite(f->longitude_deg))
        return vfslam_add_gps(slam, f->node_id, f->latitude_deg, f->longitude_deg, f->std_m);
    return vfslam_add_gps_local(slam, f->node_id, f->east_m, f->north_m, f->std_m);
}

int vfslam_sim_feed(const vfslam_sim_graph *graph, vfslam_t *slam, int with_gps)
{
    uint32_t k, e = 0, q = 0;
    int rc;
    if (graph == NULL || slam == NULL)
        return VFSLAM_ERR_INVALID_ARGUMENT;
    for (k = 0; k < graph->node_count; ++k) {
        if ((rc = vfslam_add_keyframe(slam, graph->ids[k], (double)k * 0.1)) < 0)
            return rc;
        for (; e < graph->edge_count && newer_node(graph, &graph->edges[e]) == k; ++e)
            if ((rc = vfslam_add_edge(slam, &graph->edges[e])) < 0)
                return rc;
        for (; q < graph->gps_count && node_of(graph, graph->gps[q].node_id) == k; ++q)
            if (with_gps && (rc = feed_gps(&graph->gps[q], slam)) < 0)
                return rc;
    }
    /* anything left was not in keyframe order (or names an unknown id): not a generated graph */
    return e == graph->edge_count && q == graph->gps_count ? VFSLAM_OK
                                                           : VFSLAM_ERR_INVALID_ARGUMENT;
}

static int close_file(FILE *fp, const char *path, int ok)
{
    if (ferror(fp))
        ok = 0;
    if (fclose(fp) != 0)
        ok = 0;
    if (!ok)
        (void)remove(path);
    return ok ? VFSLAM_OK : VFSLAM_ERR_IO;
}

static uint32_t false_count(const vfslam_sim_graph *g)
{
    uint32_t k, f = 0;
    for (k = 0; k < g->edge_count; ++k)
        f += g->edge_is_false[k] != 0;
    return f;
}

static int write_edge(FILE *fp, const vfslam_edge *e)
{
    const double *I = e->information;
    return fprintf(fp,
                   "EDGE_SE2 %" PRId64 " %" PRId64
                   " %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n",
                   e->from_id, e->to_id, e->dx, e->dy, e->dtheta, I[0], I[1], I[2], I[3], I[4],
                   I[5]) >= 0;
}

/* GPS_FIX when the fix has a latitude (GeographicLib builds), GPS_LOCAL otherwise. */
static int write_fix(FILE *fp, const vfslam_sim_gps *f)
{
    if (isfinite(f->latitude_deg) && isfinite(f->longitude_deg))
        return fprintf(fp, "GPS_FIX %" PRId64 " %.17g %.17g %.17g\n", f->node_id,
                       f->latitude_deg, f->longitude_deg, f->std_m) >= 0;
    return fprintf(fp, "GPS_LOCAL %" PRId64 " %.17g %.17g %.17g\n", f->node_id, f->east_m,
                   f->north_m, f->std_m) >= 0;
}

int vfslam_sim_write_g2o(const vfslam_sim_graph *graph, const char *path)
{
    FILE *fp;
    uint32_t k;
    int ok;
    if (graph == NULL || path == NULL)
        return VFSLAM_ERR_INVALID_ARGUMENT;
    if ((fp = fopen(path, "w")) == NULL)
        return VFSLAM_ERR_IO;
    ok = fprintf(fp, "# vfslam-sim: %" PRIu32 " nodes, %" PRIu32 " edges (%" PRIu32
                 " false loop closures), %" PRIu32 " GPS fixes\n",
                 graph->node_count, graph->edge_count, false_count(graph), graph->gps_count) >= 0;
    for (k = 0; ok && k < graph->edge_count; ++k)
        ok = write_edge(fp, &graph->edges[k]);
    for (k = 0; ok && k < graph->gps_count; ++k)
        ok = write_fix(fp, &graph->gps[k]);
    return close_file(fp, path, ok);
}

int vfslam_sim_write_truth(const vfslam_sim_graph *graph, const char *path)
{
    FILE *fp;
    uint32_t k;
    int ok = 1;
    if (graph == NULL || path == NULL)
        return VFSLAM_ERR_INVALID_ARGUMENT;
    if ((fp = fopen(path, "w")) == NULL)
        return VFSLAM_ERR_IO;
    for (k = 0; ok && k < graph->node_count; ++k)
        ok = fprintf(fp, "%" PRId64 " %.17g %.17g %.17g\n", graph->ids[k], graph->truth[k].x,
                     graph->truth[k].y, graph->truth[k].theta) >= 0;
    return close_file(fp, path, ok);
}
