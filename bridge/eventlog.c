/*
 * The write-ahead log: every accepted input, as LCM received it, appended to an LCM event log
 * (lcm_eventlog_*; readable by lcm-logplayer and the Python lcm.EventLog) and flushed before it is
 * applied.
 *
 * Durability: each event is written whole with stdio and fflush()ed, so it is in the kernel
 * before the bridge acts on it: a SIGKILL loses nothing that was applied.  --fsync adds an fsync
 * per event (and of the directory when the log is created), for power loss as well.
 *
 * Recovery (--recover): read the log from the start and hand each event to the same input
 * handler the live bus feeds (b->replaying set: no logging, no publishing).  A crash can cut the
 * last event short; the reader stops there, and the tail after the last complete event is cut
 * off before appending, so the next event does not land behind a torn one.  A log that ends
 * before its end (a bad event followed by more data) is refused: that is damage, not a torn
 * write, and guessing would lose or invent inputs.
 */
#define _POSIX_C_SOURCE 200809L /* fileno, fsync, ftruncate, ftello, fseeko */

#include "bridge.h"

#include <errno.h>
#include <fcntl.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

static void sync_parent_dir(const char *path)
{
    char dir[4096];
    const char *slash = strrchr(path, '/');
    int fd;
    if (slash == NULL) {
        strcpy(dir, ".");
    } else {
        size_t n = (size_t)(slash - path);
        if (n == 0) n = 1;
        if (n >= sizeof dir) return;
        memcpy(dir, path, n);
        dir[n] = '\0';
    }
    fd = open(dir, O_RDONLY);
    if (fd >= 0) {
        (void)fsync(fd);
        close(fd);
    }
}

static long long file_size(const char *path)
{
    struct stat st;
    if (stat(path, &st) != 0) return errno == ENOENT ? -1 : -2;
    return (long long)st.st_size;
}

/* Replay every complete event into b; fill rep.  0, or -1 (damaged log, message in err). */
static int replay(vfb_bridge *b, const char *path, vfb_replay_report *rep, char *err, size_t errlen)
{
    lcm_eventlog_t *log = lcm_eventlog_create(path, "r");
    lcm_eventlog_event_t *ev;
    long long size = file_size(path);
    if (log == NULL) {
        snprintf(err, errlen, "cannot read the log %s: %s", path, strerror(errno));
        return -1;
    }
    b->replaying = 1;
    while ((ev = lcm_eventlog_read_next_event(log)) != NULL) {
        int kind = vfb_bridge_kind(b, ev->channel);
        if (kind < 0)
            rep->skipped++;
        else
            vfb_bridge_input(b, (vfb_input)kind, ev->channel, ev->data, (uint32_t)ev->datalen,
                             ev->timestamp);
        rep->events++;
        rep->good_bytes = (long long)ftello(log->f);
        lcm_eventlog_free_event(ev);
    }
    b->replaying = 0;
    lcm_eventlog_destroy(log);
    rep->torn_bytes = size - rep->good_bytes;
    /* a torn write is shorter than one header + channel + the largest input; anything longer
     * after the last good event is a damaged log */
    if (rep->torn_bytes > 4 + 8 + 8 + 4 + 4 + 256 + 256) {
        snprintf(err, errlen,
                 "the log %s is damaged after event %lld (offset %lld, %lld bytes follow); "
                 "move it aside to start empty",
                 path, (long long)rep->events, rep->good_bytes, rep->torn_bytes);
        return -1;
    }
    return 0;
}

int vfb_log_open(vfb_bridge *b, vfb_replay_report *rep, char *err, size_t errlen)
{
    const char *path = b->opt.log_path;
    long long size;
    memset(rep, 0, sizeof *rep);
    b->log = NULL;
    b->log_bytes = 0;
    if (path == NULL) return 0;
    size = file_size(path);
    if (size == -2) {
        snprintf(err, errlen, "cannot stat the log %s: %s", path, strerror(errno));
        return -1;
    }
    if (!b->opt.recover && size > 0) {
        snprintf(err, errlen,
                 "the log %s already holds %lld bytes: --recover to continue it, or remove it",
                 path, size);
        return -1;
    }
    if (b->opt.recover && size > 0) {
        if (replay(b, path, rep, err, errlen) < 0) return -1;
        if (rep->torn_bytes > 0 && truncate(path, (off_t)rep->good_bytes) != 0) {
            snprintf(err, errlen, "cannot cut the torn tail of %s: %s", path, strerror(errno));
            return -1;
        }
    }
    b->log = lcm_eventlog_create(path, size > 0 ? "a" : "w");
    if (b->log == NULL) {
        snprintf(err, errlen, "cannot open the log %s for writing: %s", path, strerror(errno));
        return -1;
    }
    b->log->eventcount = rep->events; /* event numbers continue */
    b->log_bytes = size > 0 ? rep->good_bytes : 0;
    if (b->opt.fsync_each) {
        (void)fsync(fileno(b->log->f));
        sync_parent_dir(path);
    }
    return 0;
}

int vfb_log_append(vfb_bridge *b, const char *channel, const void *data, uint32_t size,
                   int64_t utime)
{
    lcm_eventlog_event_t ev;
    size_t chlen = strlen(channel);
    int fd;
    if (b->log == NULL) return 0;
    memset(&ev, 0, sizeof ev);
    ev.timestamp = utime;
    ev.channellen = (int32_t)chlen;
    ev.datalen = (int32_t)size;
    ev.channel = (char *)channel;
    ev.data = (void *)data;
    fd = fileno(b->log->f);
    if (lcm_eventlog_write_event(b->log, &ev) != 0 || fflush(b->log->f) != 0 ||
        (b->opt.fsync_each && fsync(fd) != 0)) {
        /* take back whatever part of it reached the file, so no torn event stays behind */
        int saved = errno;
        clearerr(b->log->f);
        (void)ftruncate(fd, (off_t)b->log_bytes);
        (void)fseeko(b->log->f, (off_t)b->log_bytes, SEEK_SET);
        if (b->log->eventcount > 0 && ev.eventnum == b->log->eventcount - 1) b->log->eventcount--;
        errno = saved; /* the caller reports why the write failed */
        return -1;
    }
    b->log_bytes += 4 + 8 + 8 + 4 + 4 + (long long)chlen + (long long)size;
    return 0;
}

void vfb_log_close(vfb_bridge *b)
{
    if (b->log == NULL) return;
    fflush(b->log->f);
    (void)fsync(fileno(b->log->f));
    lcm_eventlog_destroy(b->log);
    b->log = NULL;
}
