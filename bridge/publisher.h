/*
 * The publisher side of the bridge's delivery contract (bridge/README.md "Delivery"), for C
 * programs that feed vfslam-lcm-bridge: it numbers edges and GPS fixes (one sequence per source,
 * from first_seq without a hole), signs them when given a key, keeps the last `history` of them,
 * sends again what the bridge asks for (resend_request_t for this source), and repeats its newest
 * message after `heartbeat_s` of silence so that a lost tail is seen too.  The Python twin is
 * bridge/python/vfslam_lcm_publisher.py.
 *
 *   vfp_publisher p;  vfp_options o;  vfp_options_default(&o);
 *   vfp_init(&p, lcm, &o, err, sizeof err);
 *   vfp_publish_edge(&p, &edge);  ...            // also answers resend requests as it goes
 *   vfp_linger(&p, 30.0);                         // until the bridge has taken everything
 *   vfp_free(&p);
 *
 * Memory: history x VFP_SLOT_BYTES bytes, allocated by vfp_init.  One thread per publisher; it
 * handles messages on the lcm_t it is given (lcm_handle_timeout), so give it one of its own or
 * dispatch that lcm_t's messages from the same thread.
 */
#ifndef VFSLAM_BRIDGE_PUBLISHER_H
#define VFSLAM_BRIDGE_PUBLISHER_H

#include <stddef.h>
#include <stdint.h>

#include <lcm/lcm.h>

#include "auth.h"
#include "vfslam_edge_t.h"
#include "vfslam_gps_t.h"

#define VFP_SLOT_BYTES 192  /* the larger encoded sequenced message (edge: 121 bytes) */
#define VFP_RESEND_MAX 2048 /* messages sent again per request; the bridge asks again for more */

typedef struct vfp_options {
    int64_t source;        /* 0: a random positive one (/dev/urandom) */
    int64_t first_seq;     /* the first message's seq (default 0; a restarted publisher that
                              knows what the bridge holds continues from there) */
    uint32_t history;      /* messages kept for resends (default 65536, at least 1) */
    const vfb_key *key;    /* sign every message and accept only signed requests; NULL: none */
    const char *ch_edge, *ch_gps, *ch_resend; /* VFSLAM_EDGE, VFSLAM_GPS, VFSLAM_RESEND */
    const char *ch_status;     /* VFSLAM_STATUS: the bridge's acknowledgements (NULL: none) */
    double heartbeat_s;    /* repeat the newest message after this much silence (0.5; 0: never) */
    double drop_fraction;  /* test knob: skip the first transmission of this fraction of the
                              messages (deterministic in the source); 0 in real use */
} vfp_options;

typedef struct vfp_counters {
    int64_t published;          /* messages numbered and sent (or dropped on purpose) */
    int64_t dropped_on_purpose; /* first transmissions skipped by drop_fraction */
    int64_t resend_requests;    /* requests for this source taken */
    int64_t resent;             /* messages sent again for them */
    int64_t resend_unavailable; /* asked for but no longer (or never) in the history */
    int64_t requests_rejected;  /* unsigned, badly signed or replayed requests (with a key) */
    int64_t heartbeats;
    int64_t acks_rejected;      /* status messages unsigned or badly signed (with a key) */
} vfp_counters;

typedef struct vfp_publisher {
    lcm_t *lcm;
    vfp_options o;
    int64_t next_seq;
    unsigned char *slot;   /* history x VFP_SLOT_BYTES: the unsigned encoding of seq s at s mod
                              history, its length in len[], its channel (0 edge, 1 gps) in kind[] */
    uint16_t *len;
    uint8_t *kind;
    int has_key;
    vfb_signer signer;
    vfb_replay_guard guard;
    lcm_subscription_t *sub, *sub_status;
    int64_t acked_next;    /* the bridge has taken every seq below this (-1: no word yet) */
    vfb_replay_guard status_guard;
    double last_handle_s;
    uint64_t rng;
    double last_send_s;    /* monotonic */
    uint32_t since_handle;
    vfp_counters c;
} vfp_publisher;

void vfp_options_default(vfp_options *o);
/* 0, or -1 with the reason in err. */
int vfp_init(vfp_publisher *p, lcm_t *lcm, const vfp_options *o, char *err, size_t errlen);
/* Number, encode, sign, keep and publish (utime is the caller's).  0, or -1 when LCM failed. */
int vfp_publish_edge(vfp_publisher *p, const vfslam_edge_t *e);
int vfp_publish_gps(vfp_publisher *p, const vfslam_gps_t *g);
/* Handle resend requests for up to timeout_ms, and the heartbeat.  0, or -1 when LCM failed. */
int vfp_poll(vfp_publisher *p, int timeout_ms);
/* vfp_poll until the bridge acknowledges every message published (status_t's source_next_seq),
 * at most `seconds`.  1 acknowledged, 0 not within the time, -1 LCM failed. */
int vfp_linger(vfp_publisher *p, double seconds);
/* Every message published is acknowledged (1) or not yet (0). */
int vfp_all_acked(const vfp_publisher *p);
void vfp_free(vfp_publisher *p);

/* 1 when data[0..size) is a status_t whose lengths agree (fingerprint, the message string and
 * its NUL, the acknowledgement count): what to check before decoding one from the bus. */
int vfp_status_length_ok(const void *data, uint32_t size);

#endif /* VFSLAM_BRIDGE_PUBLISHER_H */
