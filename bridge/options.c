/* vfslam-lcm-bridge command line: every flag into a vfb_options, nothing else. */
#include "bridge.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static const char *const k_policies[] = {"on-demand", "every-n", "loop-closure", "time-budget"};
static const char *const k_methods[] = {"seed", "decoupled", "full"};
static const char *const k_outliers[] = {"keep", "reject"};
static const char *const k_certify[] = {"off", "check", "restart"}; /* vfslam_certify_mode order */

void vfb_options_default(vfb_options *o)
{
    memset(o, 0, sizeof *o);
    o->limits.max_nodes = 20000;
    o->limits.max_edges = 40000;
    o->limits.max_gps_fixes = 5000;
    /* 8 MB of held edges (4.5 MB of fixes): a burst of 16 384 messages from one source (its
     * quarter) waits behind a lost one until the resend fills the hole */
    o->max_pending = 65536;
    vfslam_config_default(&o->config);
    o->config.policy = VFSLAM_POLICY_LOOP_CLOSURE;
    o->ch_edge = "VFSLAM_EDGE";
    o->ch_gps = "VFSLAM_GPS";
    o->ch_solve = "VFSLAM_SOLVE";
    o->ch_poses = "VFSLAM_POSES";
    o->ch_status = "VFSLAM_STATUS";
    o->status_period_s = 1.0;
    o->queue_capacity = 100000;
    o->verbose = 1;
    o->ch_resend = "VFSLAM_RESEND";
    o->gap_timeout_s = 5.0;
    o->max_sources = 64;
    o->pending_per_source = 0; /* max_pending / 4 */
    o->pending_horizon_s = 60.0;
    o->solve_interval_s = 0.2;
    o->expected_rate_hz = 10000.0;
    o->defer_update_ms = 100.0;
}

void vfb_options_usage(FILE *out)
{
    fprintf(out,
            "usage: vfslam-lcm-bridge [options]\n"
            "  --lcm-url URL         LCM provider (default: LCM_DEFAULT_URL or udpm multicast)\n"
            "  --log FILE            append every accepted input to this LCM event log first\n"
            "  --recover             replay --log FILE before subscribing (missing file: start empty)\n"
            "  --fsync               fsync the log after every event (default: flush only)\n"
            "  --log-salvage         --recover past damaged records mid-log: skip and report\n"
            "                        each, rewrite the log (the original kept as .damaged.<time>)\n"
            "solve policy:\n"
            "  --policy P            on-demand | every-n | loop-closure | time-budget\n"
            "                        (default loop-closure)\n"
            "  --every-n N           every-n: solve every N new keyframes (default 10)\n"
            "  --budget-ms MS        time-budget: cap of the polish, ms (default 20)\n"
            "  --defer-update-ms MS  while more input waits, put the policy's solve off for at\n"
            "                        most MS (default 100; 0: after every input)\n"
            "  --method M            seed | decoupled | full (default full)\n"
            "  --outliers O          keep | reject (default reject)\n"
            "  --certify C           off | check | restart: certify each solve's map globally\n"
            "                        optimal; the verdict rides on status_t (default off)\n"
            "arena limits (one allocation at start):\n"
            "  --max-nodes N         keyframes (default 20000)\n"
            "  --max-edges N         edges (default 40000)\n"
            "  --max-gps N           GPS fixes (default 5000)\n"
            "  --max-pending N       edges, and GPS fixes, held for an unknown node (default 65536)\n"
            "  --pending-per-source N  of them, held for one source; its oldest is evicted beyond\n"
            "                        (default max-pending / 4)\n"
            "  --pending-horizon S   drop what was held longer than S seconds (default 60, 0 = never)\n"
            "delivery (sequenced input, bridge/README.md \"Delivery\"):\n"
            "  --gap-timeout S       report a gap not filled in S seconds: GAP_UNFILLED (default 5)\n"
            "  --max-sources N       sequenced publishers remembered (default 64)\n"
            "  --expected-rate HZ    size a udpm receive buffer for this many messages/s (default\n"
            "                        10000; a recv_buf_size in the URL wins)\n"
            "  --solve-interval S    coalesce solve requests closer than S seconds (default 0.2)\n"
            "authentication (HMAC-SHA-256, bridge/README.md \"Authentication\"):\n"
            "  --key FILE            sign every output, take only signed input (a 32-byte key, or 64\n"
            "                        hex digits; the file owner-only)\n"
            "  --accept-unsigned-inputs  with --key, still take unsigned input\n"
            "channels:\n"
            "  --edge-channel C      (default VFSLAM_EDGE)\n"
            "  --gps-channel C       (default VFSLAM_GPS)\n"
            "  --solve-channel C     (default VFSLAM_SOLVE)\n"
            "  --poses-channel C     (default VFSLAM_POSES)\n"
            "  --status-channel C    (default VFSLAM_STATUS)\n"
            "  --resend-channel C    (default VFSLAM_RESEND)\n"
            "other:\n"
            "  --status-period S     periodic status_t every S seconds, 0 = off (default 1)\n"
            "  --queue N             LCM queue per subscription, messages, 0 = unlimited\n"
            "                        (default 100000)\n"
            "  --quiet | --verbose   stderr: nothing | every refusal (default: start and stop)\n"
            "  --help\n");
}

static int lookup(const char *s, const char *const *names, int count)
{
    int k;
    for (k = 0; s != NULL && k < count; ++k)
        if (strcmp(s, names[k]) == 0)
            return k;
    return -1;
}

static int parse_u32(const char *s, uint32_t lo, uint32_t *out)
{
    char *end;
    unsigned long long v;
    if (s == NULL || *s == '\0' || *s == '-')
        return 0;
    errno = 0;
    v = strtoull(s, &end, 10);
    if (*end != '\0' || errno == ERANGE || v > UINT32_MAX || v < lo)
        return 0;
    *out = (uint32_t)v;
    return 1;
}

static int parse_nonneg(const char *s, double *out)
{
    char *end;
    double v;
    if (s == NULL || *s == '\0')
        return 0;
    errno = 0;
    v = strtod(s, &end);
    if (*end != '\0' || errno == ERANGE || !isfinite(v) || v < 0.0)
        return 0;
    *out = v;
    return 1;
}

/* A channel name: non-empty, printable, no longer than LCM allows (channel < 256 bytes), and not
 * under the prefix of the log's own records. */
static int parse_channel(const char *s, const char **out)
{
    size_t n;
    const char *p;
    if (s == NULL || (n = strlen(s)) == 0 || n > 250 ||
        strncmp(s, VFB_CHANNEL_PREFIX, strlen(VFB_CHANNEL_PREFIX)) == 0)
        return 0;
    for (p = s; *p; ++p)
        if ((unsigned char)*p <= ' ' || (unsigned char)*p >= 0x7f)
            return 0;
    *out = s;
    return 1;
}

int vfb_options_parse(int argc, char **argv, vfb_options *o, FILE *err)
{
    int i, k;
    uint32_t u;
    double d;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int used = 1; /* the flag takes a value */
        int ok = 1;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            return -1;
        } else if (strcmp(a, "--recover") == 0) {
            o->recover = 1;
            used = 0;
        } else if (strcmp(a, "--fsync") == 0) {
            o->fsync_each = 1;
            used = 0;
        } else if (strcmp(a, "--log-salvage") == 0) {
            o->log_salvage = 1;
            used = 0;
        } else if (strcmp(a, "--quiet") == 0) {
            o->verbose = 0;
            used = 0;
        } else if (strcmp(a, "--accept-unsigned-inputs") == 0) {
            o->accept_unsigned = 1;
            used = 0;
        } else if (strcmp(a, "--key") == 0) {
            ok = v != NULL && *v != '\0';
            o->key_path = v;
        } else if (strcmp(a, "--pending-per-source") == 0) {
            ok = parse_u32(v, 1, &o->pending_per_source);
        } else if (strcmp(a, "--pending-horizon") == 0) {
            ok = parse_nonneg(v, &o->pending_horizon_s);
        } else if (strcmp(a, "--gap-timeout") == 0) {
            ok = parse_nonneg(v, &o->gap_timeout_s) && o->gap_timeout_s > 0.0;
        } else if (strcmp(a, "--max-sources") == 0) {
            ok = parse_u32(v, 1, &o->max_sources) && o->max_sources <= 4096;
        } else if (strcmp(a, "--expected-rate") == 0) {
            ok = parse_nonneg(v, &o->expected_rate_hz) && o->expected_rate_hz > 0.0;
        } else if (strcmp(a, "--defer-update-ms") == 0) {
            ok = parse_nonneg(v, &o->defer_update_ms);
        } else if (strcmp(a, "--solve-interval") == 0) {
            ok = parse_nonneg(v, &o->solve_interval_s);
        } else if (strcmp(a, "--resend-channel") == 0) {
            ok = parse_channel(v, &o->ch_resend);
        } else if (strcmp(a, "--verbose") == 0 || strcmp(a, "-v") == 0) {
            o->verbose = 2;
            used = 0;
        } else if (strcmp(a, "--lcm-url") == 0) {
            ok = v != NULL && *v != '\0';
            o->lcm_url = v;
        } else if (strcmp(a, "--log") == 0) {
            ok = v != NULL && *v != '\0';
            o->log_path = v;
        } else if (strcmp(a, "--policy") == 0) {
            ok = (k = lookup(v, k_policies, 4)) >= 0;
            if (ok) o->config.policy = (vfslam_policy)k;
        } else if (strcmp(a, "--every-n") == 0) {
            ok = parse_u32(v, 1, &u);
            if (ok) o->config.policy_every_n = u;
        } else if (strcmp(a, "--budget-ms") == 0) {
            ok = parse_nonneg(v, &d) && d > 0.0;
            if (ok) o->config.policy_budget_ms = d;
        } else if (strcmp(a, "--method") == 0) {
            ok = (k = lookup(v, k_methods, 3)) >= 0;
            if (ok) o->config.method = (vfslam_method)k;
        } else if (strcmp(a, "--outliers") == 0) {
            ok = (k = lookup(v, k_outliers, 2)) >= 0;
            if (ok) o->config.outliers = (vfslam_outlier_mode)k;
        } else if (strcmp(a, "--certify") == 0) {
            ok = (k = lookup(v, k_certify, 3)) >= 0;
            if (ok) o->config.certify = (vfslam_certify_mode)k;
        } else if (strcmp(a, "--max-nodes") == 0) {
            ok = parse_u32(v, 2, &o->limits.max_nodes);
        } else if (strcmp(a, "--max-edges") == 0) {
            ok = parse_u32(v, 1, &o->limits.max_edges);
        } else if (strcmp(a, "--max-gps") == 0) {
            ok = parse_u32(v, 0, &o->limits.max_gps_fixes);
        } else if (strcmp(a, "--max-pending") == 0) {
            ok = parse_u32(v, 0, &o->max_pending);
        } else if (strcmp(a, "--edge-channel") == 0) {
            ok = parse_channel(v, &o->ch_edge);
        } else if (strcmp(a, "--gps-channel") == 0) {
            ok = parse_channel(v, &o->ch_gps);
        } else if (strcmp(a, "--solve-channel") == 0) {
            ok = parse_channel(v, &o->ch_solve);
        } else if (strcmp(a, "--poses-channel") == 0) {
            ok = parse_channel(v, &o->ch_poses);
        } else if (strcmp(a, "--status-channel") == 0) {
            ok = parse_channel(v, &o->ch_status);
        } else if (strcmp(a, "--status-period") == 0) {
            ok = parse_nonneg(v, &o->status_period_s);
        } else if (strcmp(a, "--queue") == 0) {
            ok = parse_u32(v, 0, &u) && u <= 100000000u;
            if (ok) o->queue_capacity = (int)u;
        } else {
            fprintf(err, "vfslam-lcm-bridge: unknown option: %s\n", a);
            return 0;
        }
        if (!ok) {
            fprintf(err, "vfslam-lcm-bridge: bad value for %s: %s\n", a, v ? v : "(missing)");
            return 0;
        }
        i += used;
    }
    if (o->accept_unsigned && o->key_path == NULL) {
        fprintf(err, "vfslam-lcm-bridge: --accept-unsigned-inputs needs --key FILE\n");
        return 0;
    }
    if (o->recover && o->log_path == NULL) {
        fprintf(err, "vfslam-lcm-bridge: --recover needs --log FILE\n");
        return 0;
    }
    if (o->log_salvage && !o->recover) {
        fprintf(err, "vfslam-lcm-bridge: --log-salvage needs --recover\n");
        return 0;
    }
    {
        /* five distinct channels: an output on an input channel would feed the bridge its own
         * status messages, each one malformed and answered by another */
        const char *ch[6];
        int p, q;
        ch[0] = o->ch_edge;
        ch[1] = o->ch_gps;
        ch[2] = o->ch_solve;
        ch[3] = o->ch_poses;
        ch[4] = o->ch_status;
        ch[5] = o->ch_resend;
        for (p = 0; p < 6; ++p)
            for (q = p + 1; q < 6; ++q)
                if (strcmp(ch[p], ch[q]) == 0) {
                    fprintf(err, "vfslam-lcm-bridge: two roles on one channel: %s\n", ch[p]);
                    return 0;
                }
    }
    return 1;
}
