/*
 * Per-source sequence bookkeeping (delivery.h).  Costs: is_new and take are O(1) except when
 * `next` advances (amortised O(1): each seq is passed once) and when the window overflows (the
 * written-off run is walked once); tick walks the window's bitmap a word at a time, and only
 * when a source's request is due (every 0.1-1 s), never per message.
 */
#include "delivery.h"

#include <stdlib.h>
#include <string.h>

#define WORDS (VFB_SEQ_WINDOW / 64u)
#define ASK_FIRST_US 100000 /* the first resend request 0.1 s after a hole is seen ... */
#define ASK_MAX_US 1000000  /* ... then doubling to 1 s */
#define SLOW_ASK_US 5000000 /* holes reported GAP_UNFILLED: asked for again every 5 s */

/* Counters that saturate: thousands of sources jumping 2^62 seqs would overflow a plain sum. */
static void add_sat(int64_t *c, int64_t v)
{
    *c = *c > INT64_MAX - v ? INT64_MAX : *c + v;
}

static int bit(const vfb_source *s, int64_t seq)
{
    uint64_t k = (uint64_t)seq % VFB_SEQ_WINDOW;
    return (int)((s->taken[k / 64u] >> (k % 64u)) & 1u);
}
static void set_bit(vfb_source *s, int64_t seq, int on)
{
    uint64_t k = (uint64_t)seq % VFB_SEQ_WINDOW, m = (uint64_t)1 << (k % 64u);
    if (on)
        s->taken[k / 64u] |= m;
    else
        s->taken[k / 64u] &= ~m;
}

int vfb_delivery_init(vfb_delivery *d, uint32_t max_sources)
{
    uint32_t k;
    memset(d, 0, sizeof *d);
    d->max_src = max_sources ? max_sources : 1;
    d->src = calloc(d->max_src, sizeof *d->src);
    if (d->src == NULL) return -1;
    for (k = 0; k < d->max_src; ++k) {
        d->src[k].taken = calloc(WORDS, sizeof(uint64_t));
        if (d->src[k].taken == NULL) {
            vfb_delivery_free(d);
            return -1;
        }
    }
    return 0;
}

void vfb_delivery_free(vfb_delivery *d)
{
    uint32_t k;
    if (d->src != NULL)
        for (k = 0; k < d->max_src; ++k) free(d->src[k].taken);
    free(d->src);
    memset(d, 0, sizeof *d);
}

static vfb_source *find(const vfb_delivery *d, int64_t id)
{
    uint32_t k;
    for (k = 0; k < d->n_src; ++k)
        if (d->src[k].id == id) return &d->src[k];
    return NULL;
}

static int in_written_off(const vfb_source *s, int64_t seq)
{
    int k;
    for (k = 0; k < s->n_off; ++k)
        if (seq >= s->off[k].from && seq <= s->off[k].to) return 1;
    return 0;
}

int vfb_delivery_is_new(vfb_delivery *d, int64_t source, int64_t seq)
{
    const vfb_source *s = find(d, source);
    int fresh;
    if (s == NULL) return d->n_src < d->max_src ? 1 : -1;
    if (seq < s->next)
        fresh = in_written_off(s, seq);
    else
        fresh = seq >= s->next + (int64_t)VFB_SEQ_WINDOW || !bit(s, seq);
    if (!fresh) d->duplicates++;
    return fresh;
}

/* A seq that came after the window wrote it off: take it out of its range. */
static void take_written_off(vfb_source *s, int64_t seq)
{
    int k;
    for (k = 0; k < s->n_off; ++k) {
        vfb_seq_range *r = &s->off[k];
        if (seq < r->from || seq > r->to) continue;
        if (r->from == r->to) {
            memmove(r, r + 1, (size_t)(s->n_off - k - 1) * sizeof *r);
            s->n_off--;
        } else if (seq == r->from) {
            r->from++;
        } else if (seq == r->to) {
            r->to--;
        } else if (s->n_off < VFB_WRITTEN_OFF) { /* split */
            memmove(r + 2, r + 1, (size_t)(s->n_off - k - 1) * sizeof *r);
            r[1].from = seq + 1;
            r[1].to = r->to;
            r->to = seq - 1;
            s->n_off++;
        } else {
            r->to = seq - 1; /* no room to split: the upper part is forgotten (a late seq there
                                will read as a duplicate; 64 ranges deep, this is a lost cause) */
        }
        return;
    }
}

/* A written-off run, to be reported by the next tick (merged into the last when the queue is
 * full: reported as one wider range, never dropped). */
static void queue_report(vfb_source *s, int64_t from, int64_t to)
{
    if (s->n_to_report == (int)(sizeof s->to_report / sizeof s->to_report[0])) {
        vfb_seq_range *last = &s->to_report[s->n_to_report - 1];
        if (from < last->from) last->from = from;
        if (to > last->to) last->to = to;
        return;
    }
    s->to_report[s->n_to_report].from = from;
    s->to_report[s->n_to_report].to = to;
    s->n_to_report++;
}

static void remember_written_off(vfb_source *s, int64_t from, int64_t to)
{
    queue_report(s, from, to);
    if (s->n_off > 0 && s->off[s->n_off - 1].to + 1 == from) {
        s->off[s->n_off - 1].to = to;
        return;
    }
    if (s->n_off == VFB_WRITTEN_OFF) {
        memmove(s->off, s->off + 1, (VFB_WRITTEN_OFF - 1) * sizeof *s->off);
        s->n_off--;
    }
    s->off[s->n_off].from = from;
    s->off[s->n_off].to = to;
    s->n_off++;
}

/* The window must hold seq: move `next` up to seq - WINDOW + 1, writing off what it passes. */
static void slide(vfb_delivery *d, vfb_source *s, int64_t seq)
{
    int64_t lo = seq - (int64_t)VFB_SEQ_WINDOW + 1, run = -1, q;
    for (q = s->next; q < lo && q < s->end; ++q) {
        if (bit(s, q)) {
            set_bit(s, q, 0);
            if (run >= 0) remember_written_off(s, run, q - 1);
            run = -1;
        } else {
            if (run < 0) run = q;
            s->missing--;
            add_sat(&d->written_off, 1);
        }
    }
    if (run >= 0) remember_written_off(s, run, q - 1);
    if (lo > s->end) { /* a jump past everything seen: the seqs between were never seen either */
        remember_written_off(s, s->end, lo - 1);
        add_sat(&d->written_off, lo - s->end);
        s->end = lo;
    }
    s->next = lo;
    if (s->reported_to < s->next - 1) s->reported_to = s->next - 1;
}

static void stamp_holes(vfb_source *s, int64_t below, int64_t now_us)
{
    if (s->n_clock == VFB_HOLE_CLOCKS) { /* merge the newest two: those holes look older */
        s->clock[VFB_HOLE_CLOCKS - 2].below = s->clock[VFB_HOLE_CLOCKS - 1].below;
        s->n_clock--;
    }
    s->clock[s->n_clock].below = below;
    s->clock[s->n_clock].seen_us = now_us;
    s->n_clock++;
    /* new holes are asked for soon, whatever the back-off of older ones had grown to */
    if (s->ask_at_us == 0 || s->ask_at_us > now_us + ASK_FIRST_US) s->ask_at_us = now_us + ASK_FIRST_US;
    s->backoff_us = ASK_FIRST_US;
}

void vfb_delivery_untake(vfb_delivery *d, int64_t source, int64_t seq, int64_t now_us)
{
    vfb_source *s = find(d, source);
    int64_t q;
    int k;
    if (s == NULL) return;
    if (seq >= s->next) {
        if (seq >= s->end || !bit(s, seq)) return;
        set_bit(s, seq, 0);
    } else if (s->end - seq <= (int64_t)VFB_SEQ_WINDOW) {
        for (q = seq + 1; q < s->next; ++q) set_bit(s, q, 1); /* taken, now inside the window */
        s->next = seq;
    } else {
        remember_written_off(s, seq, seq);
        return;
    }
    s->missing++;
    /* reported_to stays: a seq handed back below it is asked for at the slow pace of the given-up
     * holes (lowering it would report again the runs already given up above it) */
    /* its clock, in seq order: first seen now (the holes under the same clock restart with it:
     * asked for longer before they are given up, never shorter) */
    for (k = 0; k < s->n_clock && s->clock[k].below <= seq; ++k) {}
    if (s->n_clock == VFB_HOLE_CLOCKS) {
        /* full: the newest clock goes (its holes then read as seen when the one before them
         * was, older: asked for and given up sooner, never later) */
        s->n_clock--;
        if (k > s->n_clock) k = s->n_clock;
    }
    memmove(&s->clock[k + 1], &s->clock[k], (size_t)(s->n_clock - k) * sizeof s->clock[0]);
    s->clock[k].below = seq + 1;
    s->clock[k].seen_us = now_us;
    s->n_clock++;
    if (s->ask_at_us == 0 || s->ask_at_us > now_us + ASK_FIRST_US) s->ask_at_us = now_us + ASK_FIRST_US;
    s->backoff_us = ASK_FIRST_US;
}

/* When the hole at seq was first seen (clocks are in seq order). */
static int64_t hole_seen(const vfb_source *s, int64_t seq)
{
    int k;
    for (k = 0; k < s->n_clock; ++k)
        if (seq < s->clock[k].below) return s->clock[k].seen_us;
    return s->n_clock ? s->clock[s->n_clock - 1].seen_us : 0;
}

void vfb_delivery_take(vfb_delivery *d, int64_t source, int64_t seq, int64_t now_us)
{
    vfb_source *s = find(d, source);
    int k, w;
    if (s == NULL) {
        if (d->n_src >= d->max_src) return;
        s = &d->src[d->n_src++];
        {
            uint64_t *keep = s->taken; /* calloc'ed at init, never used: all clear */
            memset(s, 0, sizeof *s);
            s->taken = keep;
        }
        s->id = source;
        s->reported_to = -1;
    }
    if (seq < s->next) {
        take_written_off(s, seq);
        return;
    }
    if (seq < s->end && seq >= s->next && bit(s, seq)) return; /* taken already: nothing */
    if (seq >= s->next + (int64_t)VFB_SEQ_WINDOW) slide(d, s, seq);
    if (seq >= s->end) {
        s->missing += seq - s->end; /* the seqs between the old end and this one: new holes */
        if (seq > s->end) {
            s->end = seq + 1;
            stamp_holes(s, seq, now_us);
        } else {
            s->end = seq + 1;
        }
    } else {
        s->missing--; /* a hole filled */
    }
    set_bit(s, seq, 1);
    while (s->next < s->end && bit(s, s->next)) {
        set_bit(s, s->next, 0);
        s->next++;
    }
    /* clocks of holes that no longer exist */
    for (k = 0, w = 0; k < s->n_clock; ++k)
        if (s->clock[k].below > s->next) s->clock[w++] = s->clock[k];
    s->n_clock = w;
    if (s->missing == 0) s->ask_at_us = 0;
}

int64_t vfb_delivery_acked(const vfb_delivery *d, uint32_t k)
{
    const vfb_source *s = &d->src[k];
    int64_t a = s->next;
    int j;
    for (j = 0; j < s->n_off; ++j)
        if (s->off[j].from < a) a = s->off[j].from;
    return a;
}

int64_t vfb_delivery_missing(const vfb_delivery *d)
{
    int64_t n = 0;
    uint32_t k;
    for (k = 0; k < d->n_src; ++k) n += d->src[k].missing;
    return n;
}


/* The next missing seq at or after q, below s->end; s->end when none. */
static int64_t next_hole(const vfb_source *s, int64_t q)
{
    while (q < s->end) {
        uint64_t k = (uint64_t)q % VFB_SEQ_WINDOW;
        uint64_t word = ~s->taken[k / 64u] >> (k % 64u); /* 1 = missing, from q on */
        if (word != 0) {
            int64_t at = q;
            while (!(word & 1u)) {
                word >>= 1;
                at++;
            }
            return at < s->end ? at : s->end;
        }
        q += (int64_t)(64u - k % 64u);
    }
    return s->end;
}

static int64_t next_taken(const vfb_source *s, int64_t q)
{
    while (q < s->end && !bit(s, q)) q++;
    return q;
}

int vfb_delivery_gap_open(const vfb_delivery *d)
{
    uint32_t k;
    for (k = 0; k < d->n_src; ++k) {
        const vfb_source *s = &d->src[k];
        int64_t from = s->reported_to + 1 > s->next ? s->reported_to + 1 : s->next;
        if (s->missing > 0 && next_hole(s, from) < s->end) return 1;
    }
    return 0;
}

void vfb_delivery_tick(vfb_delivery *d, int64_t now_us, int64_t timeout_us,
                       int64_t min_interval_us, int max_asks, vfb_gap_fn ask, vfb_gap_fn give_up,
                       void *ctx)
{
    uint32_t k;
    for (k = 0; k < d->n_src; ++k) {
        vfb_source *s = &d->src[k];
        int64_t q;
        int asks = 0;
        /* holes given up are still asked for, every SLOW_ASK_US: a publisher that comes back,
         * or a history that still holds them, fills them late rather than never */
        int slow = now_us >= s->slow_ask_at_us;
        while (s->n_to_report > 0) { /* what the window wrote off, reported once */
            vfb_seq_range r = s->to_report[--s->n_to_report];
            add_sat(&d->given_up, r.to - r.from + 1);
            if (give_up) give_up(ctx, s->id, r.from, r.to);
        }
        if (s->missing == 0 || s->ask_at_us == 0 || now_us < s->ask_at_us) continue;
        for (q = next_hole(s, s->next); q < s->end && asks < max_asks; q = next_hole(s, q)) {
            int64_t to = next_taken(s, q) - 1, from = q;
            q = to + 1;
            if (to <= s->reported_to) {
                if (slow && ask) {
                    asks++;
                    ask(ctx, s->id, from, to);
                }
                continue;
            }
            if (from <= s->reported_to) {
                if (slow && ask) ask(ctx, s->id, from, s->reported_to);
                from = s->reported_to + 1;
            }
            if (now_us - hole_seen(s, from) >= timeout_us) {
                add_sat(&d->given_up, to - from + 1);
                s->reported_to = to;
                if (give_up) give_up(ctx, s->id, from, to);
            } else {
                asks++;
                if (ask) ask(ctx, s->id, from, to);
            }
        }
        if (slow) s->slow_ask_at_us = now_us + SLOW_ASK_US;
        s->ask_at_us = now_us + (s->backoff_us > min_interval_us ? s->backoff_us : min_interval_us);
        s->backoff_us = s->backoff_us * 2 > ASK_MAX_US ? ASK_MAX_US : s->backoff_us * 2;
    }
}

void vfb_delivery_restart_clocks(vfb_delivery *d, int64_t now_us)
{
    uint32_t k;
    int c;
    for (k = 0; k < d->n_src; ++k) {
        vfb_source *s = &d->src[k];
        for (c = 0; c < s->n_clock; ++c) s->clock[c].seen_us = now_us;
        s->reported_to = s->next - 1;
        s->backoff_us = ASK_FIRST_US;
        s->ask_at_us = s->missing > 0 ? now_us : 0;
    }
}
