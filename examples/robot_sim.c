/*
 * vfslam-robot-sim: play a robot on LCM.  Publishes the edges (vfslam.edge_t) and GPS fixes
 * (vfslam.gps_t) of a simulated city (include/vfslam/sim.h) or of a g2o file, at a chosen rate,
 * and optionally a final solve request; vfslam-lcm-bridge turns them into poses.
 *
 * Message order: edges in graph order (the simulator's time order, or file order), each GPS fix
 * right after the first edge that names its node (and never before the fix ahead of it).  Every
 * message is numbered from 0 and goes out through the publisher library (bridge/publisher.h) as
 * sequenced_edge_t / sequenced_gps_t with that number as its seq: the bridge takes each once and
 * asks for what it misses, which this program answers from its history while it publishes and
 * for --linger seconds after.  --legacy publishes plain edge_t / gps_t instead (no sequence, no
 * resend).  --skip N starts after the first N (a restarted publisher with --source of its first
 * run resumes there; the bridge asks for any it still lacks).
 *
 *   vfslam-robot-sim --keyframes 2000 --seed 7 --rate 500 --final-solve 1
 *   vfslam-robot-sim --g2o city.g2o --rate 0 --final-solve 42
 * Exit status: 0 published everything, 1 input or LCM failure, 2 bad command line.
 */
#define _POSIX_C_SOURCE 200809L /* clock_gettime, nanosleep */

#include "vfslam/io.h"
#include "vfslam/sim.h"
#include "vfslam/vfslam.h"

#include "lcm_url.h"
#include "publisher.h"
#include "vfslam_edge_t.h"
#include "vfslam_gps_t.h"
#include "vfslam_solve_request_t.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct options {
    const char *lcm_url, *g2o;
    vfslam_sim_config sim;
    double rate;              /* messages per second, 0 = as fast as possible */
    unsigned long long skip, count;
    int has_final;
    long long final_seq;
    const char *ch_edge, *ch_gps, *ch_solve, *ch_resend;
    int quiet, legacy;
    long long source;          /* 0: random */
    unsigned long long history;
    const char *key_path;
    double drop_fraction, linger_s;
} options;

/* The whole stream: edges, fixes, and the order to publish them in. */
typedef struct stream {
    uint32_t n_edges, n_gps;
    vfslam_edge *edges;
    vfslam_sim_gps *gps;      /* node, latitude, longitude, std (east/north unused) */
    uint32_t *gps_after;      /* fix k goes out right after edge gps_after[k] */
} stream;

static void usage(FILE *out)
{
    fprintf(out,
            "usage: vfslam-robot-sim [options]\n"
            "source (default: a simulated city):\n"
            "  --g2o FILE          publish this graph instead (EDGE_SE2 / EDGE2, GPS_FIX)\n"
            "  --keyframes N       city: keyframes (default 1000)\n"
            "  --seed S            city: random seed (default 1)\n"
            "  --blocks B          city: B x B blocks (default 10)\n"
            "  --gps-every K       city: a GPS fix every K keyframes (default 0: none)\n"
            "  --false-loops F     city: false closures as a fraction of true ones (default 0)\n"
            "  --noise-free        city: exact measurements\n"
            "publishing:\n"
            "  --lcm-url URL       LCM provider (default: LCM's)\n"
            "  --rate HZ           messages per second, 0 = as fast as possible (default 200)\n"
            "  --skip N            start after the first N messages (resume a restarted bridge)\n"
            "  --count N           publish at most N messages\n"
            "  --final-solve SEQ   then publish a vfslam.solve_request_t with this seq\n"
            "  --edge-channel C    (default VFSLAM_EDGE)\n"
            "  --gps-channel C     (default VFSLAM_GPS)\n"
            "  --solve-channel C   (default VFSLAM_SOLVE)\n"
            "delivery (bridge/README.md \"Delivery\"):\n"
            "  --source ID         this publisher's source id (default: random)\n"
            "  --history N         messages kept to answer resend requests (default 65536)\n"
            "  --linger S          after the last message, answer resend requests until the bridge\n"
            "                      acknowledges every message, at most S seconds (default 30)\n"
            "  --key FILE          sign every message (HMAC-SHA-256) and take only signed requests\n"
            "  --drop-fraction F   test: skip the first transmission of a fraction F of the\n"
            "                      messages (the bridge must ask for them again)\n"
            "  --resend-channel C  (default VFSLAM_RESEND)\n"
            "  --legacy            plain edge_t / gps_t: no sequence, no resend\n"
            "  --quiet             no summary line\n");
}

static int parse_ull(const char *s, unsigned long long *out)
{
    char *end;
    if (s == NULL || *s == '\0' || *s == '-') return 0;
    errno = 0;
    *out = strtoull(s, &end, 10);
    return *end == '\0' && errno != ERANGE;
}

static int parse_ll(const char *s, long long *out)
{
    char *end;
    if (s == NULL || *s == '\0') return 0;
    errno = 0;
    *out = strtoll(s, &end, 10);
    return *end == '\0' && errno != ERANGE;
}

static int parse_real(const char *s, double *out)
{
    char *end;
    if (s == NULL || *s == '\0') return 0;
    errno = 0;
    *out = strtod(s, &end);
    return *end == '\0' && errno != ERANGE && isfinite(*out) && *out >= 0.0;
}

static int parse_args(int argc, char **argv, options *o)
{
    int i;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        unsigned long long u = 0;
        int ok = 1;
        if (strcmp(a, "--noise-free") == 0) { o->sim.noise_free = 1; continue; }
        if (strcmp(a, "--quiet") == 0) { o->quiet = 1; continue; }
        if (strcmp(a, "--legacy") == 0) { o->legacy = 1; continue; }
        if (strcmp(a, "--help") == 0) { usage(stdout); exit(0); }
        if (strcmp(a, "--g2o") == 0) ok = (o->g2o = v) != NULL;
        else if (strcmp(a, "--lcm-url") == 0) ok = (o->lcm_url = v) != NULL;
        else if (strcmp(a, "--edge-channel") == 0) ok = (o->ch_edge = v) != NULL;
        else if (strcmp(a, "--gps-channel") == 0) ok = (o->ch_gps = v) != NULL;
        else if (strcmp(a, "--solve-channel") == 0) ok = (o->ch_solve = v) != NULL;
        else if (strcmp(a, "--resend-channel") == 0) ok = (o->ch_resend = v) != NULL;
        else if (strcmp(a, "--key") == 0) ok = (o->key_path = v) != NULL;
        else if (strcmp(a, "--source") == 0) ok = parse_ll(v, &o->source) && o->source > 0;
        else if (strcmp(a, "--history") == 0) {
            ok = parse_ull(v, &o->history) && o->history >= 1 && o->history <= 100000000ull;
        } else if (strcmp(a, "--drop-fraction") == 0) {
            ok = parse_real(v, &o->drop_fraction) && o->drop_fraction < 1.0;
        } else if (strcmp(a, "--linger") == 0) ok = parse_real(v, &o->linger_s);
        else if (strcmp(a, "--keyframes") == 0) {
            ok = parse_ull(v, &u) && u >= 2 && u <= 10000000ull;
            o->sim.keyframes = (uint32_t)u;
        } else if (strcmp(a, "--seed") == 0) {
            ok = parse_ull(v, &u);
            o->sim.seed = u;
        } else if (strcmp(a, "--blocks") == 0) {
            ok = parse_ull(v, &u) && u >= 1 && u <= 100000ull;
            o->sim.grid_blocks = (uint32_t)u;
        } else if (strcmp(a, "--gps-every") == 0) {
            ok = parse_ull(v, &u) && u <= 10000000ull;
            o->sim.gps_every = (uint32_t)u;
        } else if (strcmp(a, "--false-loops") == 0) ok = parse_real(v, &o->sim.false_loop_fraction);
        else if (strcmp(a, "--rate") == 0) ok = parse_real(v, &o->rate);
        else if (strcmp(a, "--skip") == 0) ok = parse_ull(v, &o->skip);
        else if (strcmp(a, "--count") == 0) ok = parse_ull(v, &o->count);
        else if (strcmp(a, "--final-solve") == 0) {
            ok = parse_ll(v, &o->final_seq);
            o->has_final = 1;
        } else {
            fprintf(stderr, "vfslam-robot-sim: unknown option: %s\n", a);
            return 0;
        }
        if (!ok) {
            fprintf(stderr, "vfslam-robot-sim: bad value for %s: %s\n", a, v ? v : "(missing)");
            return 0;
        }
        ++i;
    }
    return 1;
}

/* Where each fix goes: after the first edge naming its node, and not before the fix ahead. */
static int place_gps(stream *s)
{
    uint32_t k, e, floor_at = 0;
    s->gps_after = malloc((s->n_gps ? s->n_gps : 1) * sizeof *s->gps_after);
    if (s->gps_after == NULL) return -1;
    for (k = 0; k < s->n_gps; ++k) {
        int64_t id = s->gps[k].node_id;
        uint32_t at = s->n_edges ? s->n_edges - 1 : 0;
        for (e = 0; e < s->n_edges; ++e)
            if (s->edges[e].from_id == id || s->edges[e].to_id == id) { at = e; break; }
        if (at < floor_at) at = floor_at;
        s->gps_after[k] = floor_at = at;
    }
    return 0;
}

static int load_city(const options *o, stream *s, vfslam_sim_graph *g)
{
    uint32_t k, w = 0;
    int rc = vfslam_sim_generate(&o->sim, g);
    if (rc < 0) {
        fprintf(stderr, "vfslam-robot-sim: simulator: %s\n", vfslam_strerror(rc));
        return -1;
    }
    s->n_edges = g->edge_count;
    s->edges = g->edges;
    s->gps = g->gps;
    for (k = 0; k < g->gps_count; ++k) /* a fix without latitude (no GeographicLib) cannot go out */
        if (isfinite(g->gps[k].latitude_deg)) g->gps[w++] = g->gps[k];
    if (w < g->gps_count)
        fprintf(stderr, "vfslam-robot-sim: %lu GPS fixes without latitude/longitude left out\n",
                (unsigned long)(g->gps_count - w));
    s->n_gps = w;
    return place_gps(s);
}

static int load_g2o(const options *o, stream *s, void **arena)
{
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_file_report rep;
    vfslam_t *slam;
    size_t bytes;
    uint32_t k, w = 0;
    int rc = vfslam_file_scan(o->g2o, &lim, &rep);
    if (rc < 0) {
        fprintf(stderr, "vfslam-robot-sim: %s\n", rep.message);
        return -1;
    }
    bytes = vfslam_required_bytes(&lim);
    *arena = bytes ? calloc(1, bytes) : NULL;
    if (*arena == NULL || vfslam_init(*arena, bytes, &lim, NULL, &slam) < 0) {
        fprintf(stderr, "vfslam-robot-sim: %s: graph too large\n", o->g2o);
        return -1;
    }
    if (vfslam_file_load(slam, o->g2o, &rep) < 0) {
        fprintf(stderr, "vfslam-robot-sim: %s\n", rep.message);
        return -1;
    }
    s->n_edges = vfslam_edge_count(slam);
    s->edges = malloc((s->n_edges ? s->n_edges : 1) * sizeof *s->edges);
    s->gps = malloc((vfslam_gps_count(slam) ? vfslam_gps_count(slam) : 1) * sizeof *s->gps);
    if (s->edges == NULL || s->gps == NULL) return -1;
    for (k = 0; k < s->n_edges; ++k) vfslam_get_edge(slam, k, &s->edges[k]);
    for (k = 0; k < vfslam_gps_count(slam); ++k) {
        vfslam_gps_fix f;
        vfslam_get_gps(slam, k, &f);
        if (f.is_local) continue; /* gps_t carries latitude/longitude only */
        memset(&s->gps[w], 0, sizeof s->gps[w]);
        s->gps[w].node_id = f.node_id;
        s->gps[w].latitude_deg = f.latitude_deg;
        s->gps[w].longitude_deg = f.longitude_deg;
        s->gps[w].std_m = f.std_m;
        ++w;
    }
    if (w < vfslam_gps_count(slam))
        fprintf(stderr, "vfslam-robot-sim: %lu GPS_LOCAL fixes left out (gps_t is geodetic)\n",
                (unsigned long)(vfslam_gps_count(slam) - w));
    s->n_gps = w;
    return place_gps(s);
}

static int64_t now_us(void)
{
    struct timespec t;
    clock_gettime(CLOCK_REALTIME, &t);
    return (int64_t)t.tv_sec * 1000000 + t.tv_nsec / 1000;
}

static double mono_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

/* Sleep until `t` (monotonic seconds). */
static void sleep_until(double t)
{
    double d = t - mono_s();
    struct timespec ts;
    if (d <= 0.0) return;
    ts.tv_sec = (time_t)d;
    ts.tv_nsec = (long)((d - (double)ts.tv_sec) * 1e9);
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR) {}
}

/* Where the stream stands: message numbers, the rate, what went out. */
typedef struct player {
    const options *o;
    lcm_t *lcm;
    vfp_publisher *pub;        /* NULL with --legacy */
    double t0;
    unsigned long long index, published, edges, gps;
} player;

static int publish_edge(player *p, const vfslam_edge *e);
static int publish_gps(player *p, const vfslam_sim_gps *g);

/* Wait for the next slot at --rate. */
static void pace(player *p)
{
    if (p->o->rate > 0.0) sleep_until(p->t0 + (double)p->published / p->o->rate);
}

/* Message number p->index: skipped (--skip), dropped past --count, or published.  0 or -1. */
static int emit(player *p, const vfslam_edge *e, const vfslam_sim_gps *g)
{
    int rc = 0;
    unsigned long long i = p->index++;
    if (i < p->o->skip || (p->o->count && p->published >= p->o->count)) return 0;
    pace(p);
    if (e != NULL) {
        rc = publish_edge(p, e);
        p->edges++;
    } else {
        rc = publish_gps(p, g);
        p->gps++;
    }
    p->published++;
    return rc;
}

static int publish_edge(player *p, const vfslam_edge *e)
{
    vfslam_edge_t m;
    m.utime = now_us();
    m.from_id = e->from_id;
    m.to_id = e->to_id;
    m.dx = e->dx;
    m.dy = e->dy;
    m.dtheta = e->dtheta;
    memcpy(m.information, e->information, sizeof m.information);
    m.sensor = (int8_t)e->sensor;
    if (p->pub) return vfp_publish_edge(p->pub, &m);
    return vfslam_edge_t_publish(p->lcm, p->o->ch_edge, &m);
}

static int publish_gps(player *p, const vfslam_sim_gps *g)
{
    vfslam_gps_t m;
    m.utime = now_us();
    m.node_id = g->node_id;
    m.latitude_deg = g->latitude_deg;
    m.longitude_deg = g->longitude_deg;
    m.std_m = g->std_m;
    if (p->pub) return vfp_publish_gps(p->pub, &m);
    return vfslam_gps_t_publish(p->lcm, p->o->ch_gps, &m);
}

int main(int argc, char **argv)
{
    options o;
    stream s;
    vfslam_sim_graph g;
    void *arena = NULL;
    lcm_t *lcm;
    player pl;
    vfp_publisher pub;
    vfb_key key;
    uint32_t e, k = 0;
    int rc = 0;

    memset(&o, 0, sizeof o);
    memset(&s, 0, sizeof s);
    memset(&g, 0, sizeof g);
    vfslam_sim_config_default(&o.sim);
    o.rate = 200.0;
    o.ch_edge = "VFSLAM_EDGE";
    o.ch_gps = "VFSLAM_GPS";
    o.ch_solve = "VFSLAM_SOLVE";
    o.ch_resend = "VFSLAM_RESEND";
    o.history = 65536;
    o.linger_s = 30.0;
    if (!parse_args(argc, argv, &o)) {
        usage(stderr);
        return 2;
    }
    if ((o.g2o ? load_g2o(&o, &s, &arena) : load_city(&o, &s, &g)) != 0) return 1;
    {
        /* the resend requests come back on this instance: a buffer for bursts of them */
        char url[1024];
        lcm = lcm_create(vfb_url_with_receive_buffer(o.lcm_url, 4194304.0, url, sizeof url));
    }
    if (lcm == NULL) {
        fprintf(stderr, "vfslam-robot-sim: lcm_create(%s) failed\n", o.lcm_url ? o.lcm_url : "default");
        return 1;
    }
    memset(&pl, 0, sizeof pl);
    pl.o = &o;
    pl.lcm = lcm;
    if (!o.legacy) {
        vfp_options po;
        char err[512];
        vfp_options_default(&po);
        po.source = o.source;
        po.first_seq = (int64_t)o.skip;
        po.history = (uint32_t)o.history;
        po.ch_edge = o.ch_edge;
        po.ch_gps = o.ch_gps;
        po.ch_resend = o.ch_resend;
        po.drop_fraction = o.drop_fraction;
        if (o.key_path != NULL) {
            if (vfb_key_load(&key, o.key_path, err, sizeof err) != 0) {
                fprintf(stderr, "vfslam-robot-sim: %s\n", err);
                lcm_destroy(lcm);
                return 1;
            }
            po.key = &key;
        }
        if (vfp_init(&pub, lcm, &po, err, sizeof err) != 0) {
            fprintf(stderr, "vfslam-robot-sim: %s\n", err);
            lcm_destroy(lcm);
            return 1;
        }
        pl.pub = &pub;
    }
    pl.t0 = mono_s();
    /* message i is the i-th of: each edge, then the fixes placed after it */
    for (e = 0; e < s.n_edges && rc == 0; ++e) {
        rc = emit(&pl, &s.edges[e], NULL);
        for (; rc == 0 && k < s.n_gps && s.gps_after[k] == e; ++k) rc = emit(&pl, NULL, &s.gps[k]);
    }
    if (rc == 0 && o.has_final) {
        vfslam_solve_request_t req;
        pace(&pl);
        req.utime = now_us();
        req.seq = o.final_seq;
        if (pl.pub && o.key_path) {
            /* signed like the rest: a bridge with --key takes only signed input */
            unsigned char buf[64 + VFB_TRAILER_BYTES];
            int len = vfslam_solve_request_t_encode(buf, 0, 64, &req);
            rc = len < 0 ? -1 : lcm_publish(lcm, o.ch_solve, buf,
                                            vfb_sign(&pub.signer, o.ch_solve, buf, (uint32_t)len,
                                                     now_us()));
        } else {
            rc = vfslam_solve_request_t_publish(lcm, o.ch_solve, &req);
        }
    }
    if (rc == 0 && pl.pub) {
        int acked = vfp_linger(pl.pub, o.linger_s);
        rc = acked < 0 ? -1 : 0;
        if (acked == 0 && o.linger_s > 0.0)
            fprintf(stderr, "vfslam-robot-sim: the bridge acknowledged seqs below %lld of %lld "
                            "within --linger %.1f s\n",
                    (long long)pub.acked_next, (long long)pub.next_seq, o.linger_s);
    }
    if (rc != 0) fprintf(stderr, "vfslam-robot-sim: lcm_publish failed\n");
    if (!o.quiet) {
        printf("{\"messages\":%llu,\"published\":%llu,\"edges\":%llu,\"gps\":%llu,\"skipped\":%llu,"
               "\"final_solve\":%s,\"seconds\":%.3f",
               (unsigned long long)(s.n_edges + s.n_gps), pl.published, pl.edges, pl.gps,
               o.skip < pl.index ? o.skip : pl.index, o.has_final ? "true" : "false",
               mono_s() - pl.t0);
        if (pl.pub)
            printf(",\"source\":%lld,\"dropped_on_purpose\":%lld,\"resend_requests\":%lld,"
                   "\"resent\":%lld,\"resend_unavailable\":%lld,\"requests_rejected\":%lld,"
                   "\"heartbeats\":%lld,\"acked_next\":%lld,\"all_acked\":%s",
                   (long long)pub.o.source, (long long)pub.c.dropped_on_purpose,
                   (long long)pub.c.resend_requests, (long long)pub.c.resent,
                   (long long)pub.c.resend_unavailable, (long long)pub.c.requests_rejected,
                   (long long)pub.c.heartbeats, (long long)pub.acked_next,
                   vfp_all_acked(&pub) ? "true" : "false");
        printf("}\n");
    }
    if (pl.pub) vfp_free(pl.pub);
    lcm_destroy(lcm);
    if (o.g2o) {
        free(s.edges);
        free(s.gps);
    }
    free(s.gps_after);
    free(arena);
    vfslam_sim_free(&g);
    return rc == 0 ? 0 : 1;
}
