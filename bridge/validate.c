/*
 * Message validation: what the bridge takes off the wire, before anything is logged or applied.
 *
 * A message is malformed when it is shorter than a fingerprint or than its type (DECODE_FAILED),
 * carries another type's fingerprint (BAD_FINGERPRINT: another type, or another version of this
 * one; the edge and GPS channels take the plain type and its sequenced_*_t, told apart by the
 * fingerprint, and a negative seq is a BAD_FIELD), has bytes after its end (DECODE_FAILED: LCM's decoders would ignore them, we do not),
 * holds NaN or infinity (NOT_FINITE), or a sensor outside the edge_t constants (BAD_FIELD).  The
 * three input types have no strings or arrays, so decoding allocates nothing.  What only the
 * library can judge (information positive definite, GPS ranges, self loops) is its business
 * (keyframes.c).
 */
#include "bridge.h"

#include <math.h>
#include <string.h>

#include "vfslam_sequenced_edge_t.h"
#include "vfslam_sequenced_gps_t.h"

/* The expected fingerprint and size of a type, taken from encoding a zeroed message. */
#define ENCODED(type, buf, cap, size_out)                                                        \
    do {                                                                                         \
        type z_;                                                                                 \
        memset(&z_, 0, sizeof z_);                                                               \
        *(size_out) = type##_encode((buf), 0, (cap), &z_);                                       \
    } while (0)

static void reason(vfb_reason *why, int32_t code, const char *text)
{
    size_t n = strlen(text) < sizeof why->text - 1 ? strlen(text) : sizeof why->text - 1;
    why->code = code;
    memcpy(why->text, text, n); /* cut to the buffer, always terminated */
    why->text[n] = '\0';
}

static unsigned long long be64(const unsigned char *p)
{
    unsigned long long v = 0;
    int k;
    for (k = 0; k < 8; ++k)
        v = (v << 8) | p[k];
    return v;
}

/* Fingerprint and exact length against a reference encoding `ref` of `ref_size` bytes. */
static int check_frame(const char *type, const void *data, uint32_t size, const unsigned char *ref,
                       int ref_size, vfb_reason *why)
{
    char t[sizeof why->text];
    if (data == NULL || size < 8) {
        snprintf(t, sizeof t, "%s: %lu bytes, shorter than a fingerprint", type,
                 (unsigned long)size);
        reason(why, VFSLAM_STATUS_T_DECODE_FAILED, t);
        return -1;
    }
    if (memcmp(data, ref, 8) != 0) {
        snprintf(t, sizeof t, "%s: fingerprint %016llx is not %s's %016llx", type,
                 be64((const unsigned char *)data), type, be64(ref));
        reason(why, VFSLAM_STATUS_T_BAD_FINGERPRINT, t);
        return -1;
    }
    if (ref_size < 0 || size != (uint32_t)ref_size) {
        snprintf(t, sizeof t, "%s: %lu bytes, the type has %d", type, (unsigned long)size,
                 ref_size);
        reason(why, VFSLAM_STATUS_T_DECODE_FAILED, t);
        return -1;
    }
    return 0;
}

static int not_finite(vfb_reason *why, const char *type, const char *field)
{
    char t[sizeof why->text];
    snprintf(t, sizeof t, "%s: %s is not a finite number", type, field);
    reason(why, VFSLAM_STATUS_T_NOT_FINITE, t);
    return -1;
}

/* The numbers and the sensor of a decoded edge. */
static int edge_fields(const vfslam_edge_t *m, vfb_reason *why)
{
    static const char *const info_names[6] = {"information[0]", "information[1]",
                                               "information[2]", "information[3]",
                                               "information[4]", "information[5]"};
    int k;
    if (!isfinite(m->dx)) return not_finite(why, "vfslam.edge_t", "dx");
    if (!isfinite(m->dy)) return not_finite(why, "vfslam.edge_t", "dy");
    if (!isfinite(m->dtheta)) return not_finite(why, "vfslam.edge_t", "dtheta");
    for (k = 0; k < 6; ++k)
        if (!isfinite(m->information[k]))
            return not_finite(why, "vfslam.edge_t", info_names[k]);
    if (m->sensor < VFSLAM_EDGE_T_ODOMETRY || m->sensor > VFSLAM_EDGE_T_LOOP_CLOSURE) {
        char t[sizeof why->text];
        snprintf(t, sizeof t, "vfslam.edge_t %lld->%lld: sensor %d is none of the constants 0..5",
                 (long long)m->from_id, (long long)m->to_id, (int)m->sensor);
        reason(why, VFSLAM_STATUS_T_BAD_FIELD, t);
        return -1;
    }
    return 0;
}

int vfb_decode_edge(const void *data, uint32_t size, vfslam_edge_t *m, vfb_reason *why)
{
    unsigned char ref[256];
    int ref_size;
    ENCODED(vfslam_edge_t, ref, (int)sizeof ref, &ref_size);
    if (check_frame("vfslam.edge_t", data, size, ref, ref_size, why) < 0)
        return -1;
    memset(m, 0, sizeof *m);
    if (vfslam_edge_t_decode(data, 0, (int)size, m) != ref_size) {
        reason(why, VFSLAM_STATUS_T_DECODE_FAILED, "vfslam.edge_t: decoder refused it");
        return -1;
    }
    return edge_fields(m, why);
}

static int gps_fields(const vfslam_gps_t *m, vfb_reason *why)
{
    if (!isfinite(m->latitude_deg)) return not_finite(why, "vfslam.gps_t", "latitude_deg");
    if (!isfinite(m->longitude_deg)) return not_finite(why, "vfslam.gps_t", "longitude_deg");
    if (!isfinite(m->std_m)) return not_finite(why, "vfslam.gps_t", "std_m");
    return 0;
}

int vfb_decode_gps(const void *data, uint32_t size, vfslam_gps_t *m, vfb_reason *why)
{
    unsigned char ref[128];
    int ref_size;
    ENCODED(vfslam_gps_t, ref, (int)sizeof ref, &ref_size);
    if (check_frame("vfslam.gps_t", data, size, ref, ref_size, why) < 0)
        return -1;
    memset(m, 0, sizeof *m);
    if (vfslam_gps_t_decode(data, 0, (int)size, m) != ref_size) {
        reason(why, VFSLAM_STATUS_T_DECODE_FAILED, "vfslam.gps_t: decoder refused it");
        return -1;
    }
    return gps_fields(m, why);
}

/* The envelope of a sequenced message: seq a count from 0 below 2^62 (delivery.h), source a
 * positive id (the plain inputs' bucket is not one of them); else a bad field. */
static int envelope(vfb_reason *why, const char *type, int64_t source, int64_t seq,
                    vfb_envelope *env)
{
    char t[sizeof why->text];
    if (seq < 0 || seq > VFB_SEQ_MAX) {
        snprintf(t, sizeof t, "%s: seq %lld is outside 0..2^62-1", type, (long long)seq);
        reason(why, VFSLAM_STATUS_T_BAD_FIELD, t);
        return -1;
    }
    if (source <= 0) {
        snprintf(t, sizeof t, "%s: source %lld is not positive", type, (long long)source);
        reason(why, VFSLAM_STATUS_T_BAD_FIELD, t);
        return -1;
    }
    env->sequenced = 1;
    env->source = source;
    env->seq = seq;
    return 0;
}

int vfb_decode_edge_input(const void *data, uint32_t size, vfslam_edge_t *m, vfb_envelope *env,
                          vfb_reason *why)
{
    unsigned char ref[256];
    int ref_size;
    vfslam_sequenced_edge_t q;
    memset(env, 0, sizeof *env);
    ENCODED(vfslam_sequenced_edge_t, ref, (int)sizeof ref, &ref_size);
    if (data == NULL || size < 8 || memcmp(data, ref, 8) != 0) /* not sequenced: the plain type */
        return vfb_decode_edge(data, size, m, why);
    if (check_frame("vfslam.sequenced_edge_t", data, size, ref, ref_size, why) < 0) return -1;
    memset(&q, 0, sizeof q);
    if (vfslam_sequenced_edge_t_decode(data, 0, (int)size, &q) != ref_size) {
        reason(why, VFSLAM_STATUS_T_DECODE_FAILED, "vfslam.sequenced_edge_t: decoder refused it");
        return -1;
    }
    if (envelope(why, "vfslam.sequenced_edge_t", q.source, q.seq, env) < 0) return -1;
    *m = q.edge;
    return edge_fields(m, why);
}

int vfb_decode_gps_input(const void *data, uint32_t size, vfslam_gps_t *m, vfb_envelope *env,
                         vfb_reason *why)
{
    unsigned char ref[128];
    int ref_size;
    vfslam_sequenced_gps_t q;
    memset(env, 0, sizeof *env);
    ENCODED(vfslam_sequenced_gps_t, ref, (int)sizeof ref, &ref_size);
    if (data == NULL || size < 8 || memcmp(data, ref, 8) != 0)
        return vfb_decode_gps(data, size, m, why);
    if (check_frame("vfslam.sequenced_gps_t", data, size, ref, ref_size, why) < 0) return -1;
    memset(&q, 0, sizeof q);
    if (vfslam_sequenced_gps_t_decode(data, 0, (int)size, &q) != ref_size) {
        reason(why, VFSLAM_STATUS_T_DECODE_FAILED, "vfslam.sequenced_gps_t: decoder refused it");
        return -1;
    }
    if (envelope(why, "vfslam.sequenced_gps_t", q.source, q.seq, env) < 0) return -1;
    *m = q.gps;
    return gps_fields(m, why);
}

int vfb_decode_solve(const void *data, uint32_t size, vfslam_solve_request_t *m, vfb_reason *why)
{
    unsigned char ref[64];
    int ref_size;
    ENCODED(vfslam_solve_request_t, ref, (int)sizeof ref, &ref_size);
    if (check_frame("vfslam.solve_request_t", data, size, ref, ref_size, why) < 0)
        return -1;
    memset(m, 0, sizeof *m);
    if (vfslam_solve_request_t_decode(data, 0, (int)size, m) != ref_size) {
        reason(why, VFSLAM_STATUS_T_DECODE_FAILED, "vfslam.solve_request_t: decoder refused it");
        return -1;
    }
    return 0;
}

void vfb_edge_from_msg(const vfslam_edge_t *m, vfslam_edge *e)
{
    e->from_id = m->from_id;
    e->to_id = m->to_id;
    e->dx = m->dx;
    e->dy = m->dy;
    e->dtheta = m->dtheta;
    memcpy(e->information, m->information, sizeof e->information);
    e->sensor = (vfslam_sensor)m->sensor;
}

int vfb_is_payload_size(int kind, uint32_t size)
{
    unsigned char buf[256];
    int a = -1, b = -1;
    switch (kind) {
    case VFB_IN_EDGE:
        ENCODED(vfslam_edge_t, buf, (int)sizeof buf, &a);
        ENCODED(vfslam_sequenced_edge_t, buf, (int)sizeof buf, &b);
        break;
    case VFB_IN_GPS:
        ENCODED(vfslam_gps_t, buf, (int)sizeof buf, &a);
        ENCODED(vfslam_sequenced_gps_t, buf, (int)sizeof buf, &b);
        break;
    default: ENCODED(vfslam_solve_request_t, buf, (int)sizeof buf, &a); break;
    }
    return (a >= 0 && size == (uint32_t)a) || (b >= 0 && size == (uint32_t)b);
}
