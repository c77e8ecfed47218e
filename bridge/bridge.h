/*
 * vfslam-lcm-bridge internals (bridge/README.md is the user's page).  The daemon is this library
 * plus main.c, so the tests drive exactly the handlers the daemon runs, over LCM's memq://.
 *
 * Data flow of one input message (bridge.c, which calls each step in turn):
 *   auth.c       with --key: the MAC trailer (else AUTH_FAILED); the trailer cut off
 *   validate.c   decode, fingerprint, exact length, finite numbers, field ranges -> malformed
 *   delivery.c   a sequenced input's (source, seq): a duplicate is dropped here, before the log
 *   eventlog.c   append a checksummed record to the write-ahead log   (nothing applied before)
 *   delivery.c   the seq marked taken (only now: an input the log refused is asked for again)
 *   keyframes.c  the keyframe rule: apply, or hold in a bounded pending queue, or refuse
 *   bridge.c     vfslam_update() (the solve policy); a solve request waits for the rate limit
 *                and open gaps, then is logged and runs vfslam_solve()
 *   publish.c    pose_array_t after a solve, status_t after a refusal and periodically,
 *                resend_request_t for gaps (bridge.c's poll loop: delivery.c's tick), all signed
 *                with --key
 * Under --recover bridge.c reads the log's records (vfb_log_next) and feeds each to the same
 * input handler, with logging and publishing off.
 *
 * Calls run one way, down from bridge.c, so each file can be read (and tested) without the ones
 * above it:
 *   main.c      -> options.c, bridge.c
 *   bridge.c    -> validate.c, eventlog.c, keyframes.c, publish.c, delivery.c, auth.c
 *   keyframes.c -> validate.c (vfb_edge_from_msg), delivery.c (untake an evicted input)
 *   publish.c   -> auth.c (signing)
 *   validate.c, eventlog.c, options.c, delivery.c, auth.c: leaves (the library, LCM, libsodium,
 *   libc only); publisher.c (the publisher library, not the daemon) -> auth.c
 * The keyframe rule's refusals go out through b->on_refusal, a plain function pointer bridge.c
 * sets (to publish.c's status_t), not by keyframes.c calling publish.c.  The clock is
 * vfb_now_us() in publish.c, which stamps every output; bridge.c reads the same clock.
 * The bridge uses only the library's public API (include/vfslam/vfslam.h).
 */
#ifndef VFSLAM_BRIDGE_H
#define VFSLAM_BRIDGE_H

#include <stdint.h>
#include <stdio.h>

#include <lcm/lcm.h>

#include "auth.h"
#include "delivery.h"
#include "vfslam/vfslam.h"
#include "vfslam_edge_t.h"
#include "vfslam_gps_t.h"
#include "vfslam_pose_array_t.h"
#include "vfslam_solve_request_t.h"
#include "vfslam_status_t.h"

/* --- options.c --------------------------------------------------------------------------- */

typedef struct vfb_options {
    const char *lcm_url;       /* NULL: LCM's default (LCM_DEFAULT_URL or udpm://239.255.76.67:7667) */
    lcm_t *lcm;                /* use this instance instead of creating one from lcm_url (the
                                  caller keeps it: tests subscribe before the bridge starts) */
    const char *log_path;      /* write-ahead event log, NULL for none */
    int recover;               /* replay log_path before subscribing */
    int log_salvage;           /* --log-salvage: recover past damaged records (vfb_log_open) */
    int fsync_each;            /* fsync after every logged event (default: flush only) */
    vfslam_limits limits;      /* the one arena */
    uint32_t max_pending;      /* held edges, and separately held GPS fixes */
    vfslam_config config;      /* solver and policy */
    const char *ch_edge, *ch_gps, *ch_solve, *ch_poses, *ch_status;
    double status_period_s;    /* periodic status_t, 0 = only on events */
    int queue_capacity;        /* LCM subscription queue, messages (0 = unlimited) */
    int verbose;               /* 0 quiet, 1 start/stop lines (default), 2 every refusal */

    /* delivery and protection (bridge/README.md "Delivery", "Authentication") */
    const char *ch_resend;     /* resend_request_t out (default VFSLAM_RESEND) */
    double gap_timeout_s;      /* a hole missing this long is reported GAP_UNFILLED (5) */
    uint32_t max_sources;      /* sequenced publishers remembered (64) */
    uint32_t pending_per_source; /* held inputs of one source, 0: max_pending / 4, at least 1 */
    double pending_horizon_s;  /* a held input older than this is dropped (60; 0: never) */
    double solve_interval_s;   /* solve requests closer than this are coalesced (0.2; 0: none) */
    double expected_rate_hz;   /* sizes a udpm receive buffer that the URL does not (10000) */
    double defer_update_ms;    /* while more input waits, put the policy's vfslam_update off for
                                  at most this long (100; 0: after every input) */
    const char *key_path;      /* --key: sign outputs, verify inputs; NULL: no authentication */
    int accept_unsigned;       /* with a key, still take unsigned inputs */
} vfb_options;

void vfb_options_default(vfb_options *o);
void vfb_options_usage(FILE *out);
/* 1 parsed, 0 bad command line (message on err), -1 --help asked */
int vfb_options_parse(int argc, char **argv, vfb_options *o, FILE *err);

/* --- validate.c: one decoded message or the reason it is malformed --------------------------- */

typedef struct vfb_reason {
    int32_t code;              /* VFSLAM_STATUS_T_* */
    char text[192];
} vfb_reason;

/* Where an input came from: a sequenced one names its source and seq; a plain edge_t / gps_t
 * (legacy) has sequenced = 0. */
typedef struct vfb_envelope {
    int sequenced;
    int64_t source, seq;
} vfb_envelope;

/* 0 and *m filled, or -1 and *why says which status code and why.  vfb_decode_edge_input and
 * vfb_decode_gps_input take the plain type or its sequenced_*_t (told apart by the fingerprint);
 * the others the plain type only. */
int vfb_decode_edge_input(const void *data, uint32_t size, vfslam_edge_t *m, vfb_envelope *env,
                          vfb_reason *why);
int vfb_decode_gps_input(const void *data, uint32_t size, vfslam_gps_t *m, vfb_envelope *env,
                         vfb_reason *why);
int vfb_decode_edge(const void *data, uint32_t size, vfslam_edge_t *m, vfb_reason *why);
int vfb_decode_gps(const void *data, uint32_t size, vfslam_gps_t *m, vfb_reason *why);
int vfb_decode_solve(const void *data, uint32_t size, vfslam_solve_request_t *m, vfb_reason *why);
/* 1 when size is the encoded size of one of the types channel kind (vfb_input) takes: such a
 * message is a payload, not a payload and a MAC trailer. */
int vfb_is_payload_size(int kind, uint32_t size);
/* The library's edge from a validated message. */
void vfb_edge_from_msg(const vfslam_edge_t *m, vfslam_edge *e);

/* --- eventlog.c: the write-ahead log; records in and out, nothing of the bridge ------------- */

/* A record (bridge/README.md "Log and recovery"): LCM's event-log framing, all big-endian —
 * sync u32 0xEDA1DA01, eventnum i64, timestamp i64, channellen i32, datalen i32, channel, data —
 * where data = payload || CRC32C (u32) over eventnum || timestamp || channel || payload, so
 * lcm-logplayer and Python's lcm.EventLog still read it (payload = data[:-4]).  A record is valid
 * when its sync word matches, 1 <= channellen <= 255, 4 <= datalen <= VFB_LOG_MAX_DATA, it lies
 * wholly inside the file, and its CRC matches. */
#define VFB_LOG_SYNC 0xEDA1DA01u
#define VFB_LOG_HEADER 28                  /* sync .. datalen */
#define VFB_LOG_MAX_CHANNEL 255
#define VFB_LOG_MAX_DATA (1L << 20)        /* payload + CRC: far above any input the bridge takes,
                                              small enough that a damaged length cannot make the
                                              reader trust megabytes of garbage */
#define VFB_LOG_SPANS 16                   /* damaged spans kept for the report; more are counted */

/* CRC32C (Castagnoli, reflected polynomial 0x82F63B78) of n bytes, continuing crc (0 to start):
 * vfb_crc32c(vfb_crc32c(0, a, na), b, nb) is the CRC of a || b.  "123456789" -> 0xE3069283. */
uint32_t vfb_crc32c(uint32_t crc, const void *data, size_t n);

/* Bytes recovery found that are not part of any valid record: between two valid records (mid-file
 * damage, skipped under salvage) or after the last one (the tail: a torn write, garbage, a record
 * whose CRC fails; cut off). */
typedef struct vfb_log_span {
    long long offset;          /* the first damaged byte */
    long long length;
    int tail;                  /* 1: nothing valid follows it (cut); 0: skipped (--log-salvage) */
} vfb_log_span;

typedef struct vfb_log {
    const char *path;          /* NULL: no log (every call below does nothing) */
    int fsync_each;
    int salvage;               /* --log-salvage: replay past mid-file damage, then rewrite */
    int locked, lock_fd;       /* lock_fd flock()ed from vfb_log_open to vfb_log_close */
    int appending;             /* fd is open, from vfb_log_start to vfb_log_close */
    int fd;
    const unsigned char *map;  /* the log as found, read-only, from vfb_log_open to vfb_log_start */
    size_t map_len;
    long long pos;             /* replay: the offset vfb_log_next looks at next */
    char channel[VFB_LOG_MAX_CHANNEL + 1]; /* the record vfb_log_next gave last, NUL-terminated */
    long long size;            /* the file's size when opened (0: absent or empty; > 0 only
                                  with recover: the others are refused) */
    int64_t events;            /* valid records handed out by vfb_log_next */
    int64_t next_eventnum;     /* the eventnum of the next record appended */
    long long bytes;           /* the file's length up to the end of its last valid record; while
                                  appending, its length */

    /* what vfb_log_open found in the whole file (recover only) */
    int64_t valid_records;
    int64_t damaged_spans;     /* every span, the tail included; the first VFB_LOG_SPANS below */
    vfb_log_span spans[VFB_LOG_SPANS];
    long long damaged_bytes;   /* in all spans, the tail included */
    long long tail_bytes;      /* after the last valid record: cut off by vfb_log_start */
    int rewritten;             /* vfb_log_start rewrote the log without the damaged spans */
    char original_kept[4200];  /* ... and kept the file as found under this name */
} vfb_log;

typedef struct vfb_log_record {
    const char *channel;
    const void *data;          /* the payload, as LCM received it (the CRC is not part of it) */
    uint32_t size;
    int64_t utime;             /* the receive time it was logged with */
} vfb_log_record;

/* Open the log at path (NULL for none).  An existing non-empty log is refused without recover;
 * with it, the whole file is checked first (nothing is replayed from a log that is then refused):
 * refused are a log damaged mid-file (a valid record after damaged bytes) unless salvage, a log
 * in the format before the CRC, and a file with no valid record that is not a log at all.  Then
 * its valid records are read with vfb_log_next.  0, or -1 with a one-line reason in err. */
int vfb_log_open(vfb_log *log, const char *path, int recover, int fsync_each, int salvage,
                 char *err, size_t errlen);
/* The next valid record to replay, damaged spans skipped: 1 and *rec (valid until
 * vfb_log_start), 0 at the end. */
int vfb_log_next(vfb_log *log, vfb_log_record *rec);
/* After the replay (the records vfb_log_next gave are released here): cut the tail off, or under
 * salvage with mid-file damage rewrite the log with only its valid records (the original kept as
 * log->original_kept), then open it for appending (file and directory fsync'd with fsync_each).
 * 0, or -1 with the reason in err. */
int vfb_log_start(vfb_log *log, char *err, size_t errlen);
/* Append one record, written whole to the kernel (fsync'd with fsync_each) before it returns.
 * 0, or -1 with the log left as before (a partial write is cut off again) and errno saying why
 * (EFBIG: a payload larger than a record may hold). */
int vfb_log_append(vfb_log *log, const char *channel, const void *data, uint32_t size,
                   int64_t utime);
void vfb_log_close(vfb_log *log); /* fsync, release; safe on a log never opened */

/* --- the bridge ---------------------------------------------------------------------------- */

typedef struct vfb_counters {
    int64_t edges_accepted, edges_rejected, messages_malformed;
    int64_t gps_accepted, gps_rejected;
    int64_t solves, solve_failures;
    int64_t inputs;            /* valid input messages taken (logged), in arrival order */
    int64_t legacy_inputs;     /* of them, plain edge_t / gps_t */
    int64_t pending_evicted, pending_expired;
    int64_t resend_requests;   /* published (not rebuilt by a replay: from the process start) */
    int64_t auth_failures;     /* from the process start (never logged) */
    int64_t solves_coalesced;  /* from the process start (a coalesced request is never logged) */
    int64_t log_failures;      /* from the process start (never logged) */
    int64_t log_damaged;       /* damaged spans the last recovery found (vfb_log.damaged_spans) */
} vfb_counters;

/* Held inputs remember whose they are (the per-source share) and when they came (the horizon):
 * `holder` is the source of a sequenced input, VFB_LEGACY_HOLDER for a plain one. */
#define VFB_LEGACY_HOLDER INT64_MIN

typedef struct vfb_pending_edge {
    vfslam_edge edge;
    int64_t utime;
    int64_t holder, seq, recv_utime;
} vfb_pending_edge;

typedef struct vfb_pending_gps {
    int64_t utime, node_id;
    double latitude_deg, longitude_deg, std_m;
    int64_t holder, seq, recv_utime;
} vfb_pending_gps;

struct vfb_bridge;
/* What the keyframe rule refused, and why: code VFSLAM_STATUS_T_*, the vfslam_error (0: none). */
typedef void (*vfb_refusal_fn)(struct vfb_bridge *b, int32_t code, int library_error,
                               const char *text);

typedef struct vfb_bridge {
    vfb_options opt;
    lcm_t *lcm;
    int own_lcm;
    lcm_subscription_t *sub_edge, *sub_gps, *sub_solve;

    void *arena;               /* the graph: malloc'd once at start */
    size_t arena_bytes;
    vfslam_t *slam;
    void *probe_arena;         /* a 2-node handle that tries an edge before a keyframe is made */
    size_t probe_bytes;

    vfb_pending_edge *pend_edge;
    uint32_t n_pend_edge;
    vfb_pending_gps *pend_gps;
    uint32_t n_pend_gps;
    int64_t *holder_id;        /* keyframes.c's scratch: entries per holder, max_sources + 1 */
    uint32_t *holder_n, holder_cap;

    vfb_counters c;
    vfslam_solve_stats last_stats;
    int64_t last_seq;          /* seq of the last successful solve (0: the policy) */
    int64_t last_solve_input;  /* c.inputs when the last solve ran (0: none yet) */

    vfb_log log;               /* write-ahead log */
    int replaying;             /* 1 while --recover replays: nothing is published or logged */
    vfb_refusal_fn on_refusal; /* set by bridge.c: keyframes.c reports through it */

    /* publication buffers, sized for max_nodes at start */
    int64_t *out_ids;
    double *out_x, *out_y, *out_theta;
    unsigned char *out_buf;
    size_t out_cap;

    int64_t next_status_us;

    vfb_delivery delivery;     /* sequenced input: what was taken, what is missing */
    int64_t next_tick_us;      /* the gap work's next run */
    int has_key;
    vfb_key key;
    vfb_signer signer;         /* every output is signed with it when has_key */
    int64_t gap_report[3];     /* the GAP_UNFILLED range vfb_report puts on status_t, else -1 */

    /* solve requests wait for the rate limit and for open gaps (bridge.c) */
    int solve_wanted;
    vfslam_solve_request_t solve_req;
    int64_t solve_since_us, last_request_solve_us;

    int64_t kernel_drops, kernel_drops_read_us; /* cached /proc reading, -1 unknown */
    int64_t queue_delay_us;    /* receive-to-handling delay of the last input (the backlog) */
    unsigned char *status_buf; /* status_t with its acknowledgement arrays, sized at start */
    size_t status_cap;
    int64_t *ack_id, *ack_next; /* max_sources each: the acknowledgements last computed */
    int32_t ack_count;
    int64_t ack_read_us;

    /* the policy's update put off while input waits (bridge.c "Deferred updates") */
    int update_owed;           /* live: an input's update was skipped and is still owed */
    int64_t owed_since_us;
    int replay_update_due;     /* replay: the last input's update, unless a SKIP record follows */
    int last_marker_skip;      /* replay: the last record was a SKIP (the update still owed) */

    /* test seam: called after an input is logged and before it is applied */
    void (*after_log)(void *ctx);
    void *after_log_ctx;
} vfb_bridge;

typedef enum vfb_input { VFB_IN_EDGE = 0, VFB_IN_GPS = 1, VFB_IN_SOLVE = 2 } vfb_input;

/* The log's own records (never on the bus; channel names under this prefix are refused): where a
 * live run skipped or made the policy's update, so a replay makes the same solves. */
#define VFB_CHANNEL_PREFIX "VFSLAM_BRIDGE."
#define VFB_CHANNEL_SKIP_UPDATE "VFSLAM_BRIDGE.SKIP_UPDATE"
#define VFB_CHANNEL_UPDATE "VFSLAM_BRIDGE.UPDATE"
/* A marker record read back from the log (bridge.c's replay loop). */
void vfb_bridge_marker(vfb_bridge *b, const char *channel);

/* What --recover found, assembled by bridge.c from the log's counts and its own (the damaged
 * spans are in b->log). */
typedef struct vfb_replay_report {
    int64_t events;            /* valid records replayed */
    int64_t skipped;           /* records on channels the bridge does not take */
} vfb_replay_report;

/* bridge.c.  Open: arena, LCM, log (replayed under --recover), subscriptions, STARTED or
 * RECOVERED status.  0, or -1 with a one-line reason in err. */
int vfb_bridge_open(vfb_bridge *b, const vfb_options *opt, char *err, size_t errlen);
/* Wait up to timeout_ms for one message and handle it; publish the periodic status when due.
 * 1 handled a message, 0 timed out (or interrupted by a signal), -1 LCM failed. */
int vfb_bridge_poll(vfb_bridge *b, int timeout_ms);
/* STOPPING status, close the log (flush, fsync), release everything. */
void vfb_bridge_close(vfb_bridge *b);
/* One raw input message, as from LCM or from the log. */
void vfb_bridge_input(vfb_bridge *b, vfb_input kind, const char *channel, const void *data,
                      uint32_t size, int64_t recv_utime);
/* Kind of a channel name, -1 for none of the input channels. */
int vfb_bridge_kind(const vfb_bridge *b, const char *channel);

/* keyframes.c: the keyframe rule (bridge/README.md "Keyframes").  Counters are updated here;
 * each refusal is counted, then handed to b->on_refusal. */
int vfb_keyframes_init(vfb_bridge *b);  /* probe arena, pending queues; 0 or -1 (no memory) */
void vfb_keyframes_free(vfb_bridge *b);
/* env: the input's source and seq (or plain); recv_utime: its receive time, which also expires
 * what was held longer than the horizon (a function of the logged inputs, so a replay expires
 * the same ones).  A sequenced input evicted from a queue is handed back to the delivery table
 * (vfb_delivery_untake): asked for again, not lost. */
void vfb_keyframes_edge(vfb_bridge *b, const vfslam_edge_t *m, const vfb_envelope *env,
                        int64_t recv_utime);
void vfb_keyframes_gps(vfb_bridge *b, const vfslam_gps_t *m, const vfb_envelope *env,
                       int64_t recv_utime);

/* publish.c */
int64_t vfb_now_us(void); /* the bridge's one clock: CLOCK_REALTIME in microseconds (utime) */
int vfb_publish_poses(vfb_bridge *b, int64_t seq, const vfslam_solve_stats *st);
/* A status_t now (not while replaying); also printed to stderr at verbose >= level. */
void vfb_report(vfb_bridge *b, int32_t code, int library_error, int level, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;
const char *vfb_status_name(int32_t code);
/* A resend_request_t for source's from..to (signed with a key). */
int vfb_publish_resend(vfb_bridge *b, int64_t source, int64_t from, int64_t to);
/* Datagrams the kernel dropped at this process's UDP sockets (/proc/self/net/udp{,6}), read at
 * most every 0.1 s; -1 where that cannot be read.  *rcvbuf (when not NULL): the largest receive
 * buffer among them, 0 unknown. */
int64_t vfb_kernel_drops(vfb_bridge *b, int *rcvbuf);

#endif /* VFSLAM_BRIDGE_H */
