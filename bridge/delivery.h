/*
 * Exactly-once delivery of sequenced input (bridge/README.md "Delivery").  Per source: the lowest
 * seq not yet taken (`next`; every seq below it was taken or written off), a bitmap of the seqs
 * taken in the window [next, next + VFB_SEQ_WINDOW), and when each hole was first seen.  The
 * bridge asks is_new before logging, take after the log has the input (so a log failure leaves
 * the seq missing, to be asked for again), and tick from its poll loop: tick calls back for the
 * holes due for a resend request and for those missing longer than the gap timeout.
 * A leaf: libc only.  Replaying the log calls take in the same order, so the state is rebuilt
 * exactly; only the hole clocks restart (vfb_delivery_restart_clocks: a gap found at recovery
 * gets the whole timeout to be filled).
 */
#ifndef VFSLAM_BRIDGE_DELIVERY_H
#define VFSLAM_BRIDGE_DELIVERY_H

#include <stdint.h>

#define VFB_SEQ_MAX (((int64_t)1 << 62) - 1) /* a larger seq is a bad field (validate.c): every
                                                sum and difference of seqs below fits */
#define VFB_SEQ_WINDOW 65536u   /* seqs tracked above the lowest missing one: a hole older than
                                   this many later seqs is written off (reported GAP_UNFILLED,
                                   never acknowledged, still taken if it comes) */
#define VFB_HOLE_CLOCKS 256     /* when holes were seen, per source (merged beyond) */
#define VFB_WRITTEN_OFF 64      /* ranges below `next` never taken, remembered per source */

typedef struct vfb_seq_range {
    int64_t from, to; /* inclusive */
} vfb_seq_range;

typedef struct vfb_hole_clock {
    int64_t below;    /* holes under this seq ... */
    int64_t seen_us;  /* ... were first seen then */
} vfb_hole_clock;

typedef struct vfb_source {
    int64_t id;
    int64_t next;         /* lowest seq not taken */
    int64_t end;          /* one past the highest seq taken (next <= end) */
    int64_t missing;      /* seqs in [next, end) not taken */
    int64_t reported_to;  /* holes up to here were reported GAP_UNFILLED: no longer asked for */
    int64_t ask_at_us;    /* the next resend request is due then */
    int64_t slow_ask_at_us; /* and the next one for holes given up */
    int64_t backoff_us;   /* and the one after it this much later (doubling to a cap) */
    uint64_t *taken;      /* VFB_SEQ_WINDOW bits, seq s at bit s mod VFB_SEQ_WINDOW */
    vfb_hole_clock clock[VFB_HOLE_CLOCKS];
    int n_clock;
    vfb_seq_range off[VFB_WRITTEN_OFF]; /* written off by the window; oldest forgotten first */
    int n_off;
    vfb_seq_range to_report[16]; /* written-off runs not yet reported (tick gives them up) */
    int n_to_report;
} vfb_source;

typedef struct vfb_delivery {
    vfb_source *src;
    uint32_t n_src, max_src;
    int64_t duplicates;   /* is_new said no */
    int64_t given_up;     /* seqs reported GAP_UNFILLED */
    int64_t written_off;  /* seqs the window passed before they came */
} vfb_delivery;

/* Callbacks of tick: one contiguous run of missing seqs of one source. */
typedef void (*vfb_gap_fn)(void *ctx, int64_t source, int64_t from, int64_t to);

int vfb_delivery_init(vfb_delivery *d, uint32_t max_sources); /* 0, or -1 out of memory */
void vfb_delivery_free(vfb_delivery *d);
/* 1: (source, seq) not taken yet; 0: a duplicate (counted); -1: a new source and the table is
 * full (max_sources). */
int vfb_delivery_is_new(vfb_delivery *d, int64_t source, int64_t seq);
/* Mark it taken (after is_new said 1 and the log took it).  now_us stamps new holes. */
void vfb_delivery_take(vfb_delivery *d, int64_t source, int64_t seq, int64_t now_us);
/* Take it back: a held input evicted from the pending queue is asked for again rather than lost
 * (its later copy is taken as new).  A seq so far behind that the window cannot hold it again is
 * remembered as written off instead (taken if it comes, not asked for). */
void vfb_delivery_untake(vfb_delivery *d, int64_t source, int64_t seq, int64_t now_us);
int64_t vfb_delivery_missing(const vfb_delivery *d);       /* over all sources */
/* Source k's acknowledgement: every seq below it was taken (not written off, not missing). */
int64_t vfb_delivery_acked(const vfb_delivery *d, uint32_t k);
/* 1 while a hole not yet given up is open (a solve request waits for it, up to the timeout). */
int vfb_delivery_gap_open(const vfb_delivery *d);
/* The gap work, at most every few ms: for each source whose request is due, ask(ctx, ...) for
 * each hole (at most max_asks runs per source, lowest first) not reported, then back off (0.1 s
 * doubling to 1 s, and never sooner than min_interval_us: an answer needs the caller's backlog
 * to get through); a hole missing for timeout_us goes to give_up(ctx, ...) once, and from then
 * on is asked for only every 5 s. */
void vfb_delivery_tick(vfb_delivery *d, int64_t now_us, int64_t timeout_us,
                       int64_t min_interval_us, int max_asks, vfb_gap_fn ask, vfb_gap_fn give_up,
                       void *ctx);
void vfb_delivery_restart_clocks(vfb_delivery *d, int64_t now_us);

#endif /* VFSLAM_BRIDGE_DELIVERY_H */
