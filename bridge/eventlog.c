/*
 * The write-ahead log: every accepted input, as LCM received it, appended to an LCM event log
 * (lcm_eventlog_*; readable by lcm-logplayer and the Python lcm.EventLog) and flushed before it is
 * applied.  A leaf: it knows files and records, not the bridge; bridge.c decides what a record
 * means and when to append.
 *
 * Durability: each event is written whole with stdio and fflush()ed, so it is in the kernel
 * before the bridge acts on it: a SIGKILL loses nothing that was applied.  --fsync adds an fsync
 * per event (and of the directory when the log is created), for power loss as well.
 *
 * Recovery (--recover): vfb_log_open opens an existing log for reading, vfb_log_next hands out
 * its complete events in order (bridge.c feeds each to the same input handler the live bus
 * feeds, with b->replaying set: no logging, no publishing), and vfb_log_start then looks at what
 * follows the last complete event.  A crash can cut the last event short; the reader stops there,
 * and the tail after the last complete event is cut off before appending, so the next event does
 * not land behind a torn one.  A log that ends before its end (a bad event followed by more data)
 * is refused: that is damage, not a torn write, and guessing would lose or invent inputs.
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

int vfb_log_open(vfb_log *log, const char *path, int recover, int fsync_each, char *err,
                 size_t errlen)
{
    long long size;
    memset(log, 0, sizeof *log);
    log->path = path;
    log->fsync_each = fsync_each;
    if (path == NULL) return 0;
    size = file_size(path);
    if (size == -2) {
        snprintf(err, errlen, "cannot stat the log %s: %s", path, strerror(errno));
        return -1;
    }
    if (!recover && size > 0) {
        snprintf(err, errlen,
                 "the log %s already holds %lld bytes: --recover to continue it, or remove it",
                 path, size);
        return -1;
    }
    if (size <= 0) return 0; /* a missing or empty log: nothing to replay, created by start */
    log->size = size;
    log->in = lcm_eventlog_create(path, "r");
    if (log->in == NULL) {
        snprintf(err, errlen, "cannot read the log %s: %s", path, strerror(errno));
        return -1;
    }
    return 0;
}

int vfb_log_next(vfb_log *log, vfb_log_record *rec)
{
    if (log->ev != NULL) lcm_eventlog_free_event(log->ev);
    log->ev = NULL;
    if (log->in == NULL) return 0;
    /* NULL at the end and at the first event that does not read whole (start tells them apart).
     * The reader is closed there: asked again, LCM's would hunt for the next sync word and read
     * on behind the damage. */
    log->ev = lcm_eventlog_read_next_event(log->in);
    if (log->ev == NULL) {
        lcm_eventlog_destroy(log->in);
        log->in = NULL;
        return 0;
    }
    log->events++;
    log->bytes = (long long)ftello(log->in->f);
    rec->channel = log->ev->channel;
    rec->data = log->ev->data;
    rec->size = (uint32_t)log->ev->datalen;
    rec->utime = log->ev->timestamp;
    return 1;
}

/* Stop reading: every complete event counted, the reader closed, the tail measured.  0, or -1
 * (a damaged log, message in err). */
static int end_replay(vfb_log *log, char *err, size_t errlen)
{
    vfb_log_record rec;
    while (vfb_log_next(log, &rec) > 0) {} /* the caller's, or read past: bytes must be right */
    log->torn_bytes = log->size - log->bytes;
    /* a torn write is shorter than one header + channel + the largest input; anything longer
     * after the last good event is a damaged log */
    if (log->torn_bytes > 4 + 8 + 8 + 4 + 4 + 256 + 256) {
        snprintf(err, errlen,
                 "the log %s is damaged after event %lld (offset %lld, %lld bytes follow); "
                 "move it aside to start empty",
                 log->path, (long long)log->events, log->bytes, log->torn_bytes);
        return -1;
    }
    if (log->torn_bytes > 0 && truncate(log->path, (off_t)log->bytes) != 0) {
        snprintf(err, errlen, "cannot cut the torn tail of %s: %s", log->path, strerror(errno));
        return -1;
    }
    return 0;
}

int vfb_log_start(vfb_log *log, char *err, size_t errlen)
{
    if (log->path == NULL) return 0;
    if (log->size > 0 && end_replay(log, err, errlen) != 0) return -1; /* size > 0: recovering */
    log->out = lcm_eventlog_create(log->path, log->size > 0 ? "a" : "w");
    if (log->out == NULL) {
        snprintf(err, errlen, "cannot open the log %s for writing: %s", log->path, strerror(errno));
        return -1;
    }
    log->out->eventcount = log->events; /* event numbers continue */
    if (log->fsync_each) {
        (void)fsync(fileno(log->out->f));
        sync_parent_dir(log->path);
    }
    return 0;
}

int vfb_log_append(vfb_log *log, const char *channel, const void *data, uint32_t size,
                   int64_t utime)
{
    lcm_eventlog_event_t ev;
    size_t chlen = strlen(channel);
    int fd;
    if (log->out == NULL) return 0;
    memset(&ev, 0, sizeof ev);
    ev.timestamp = utime;
    ev.channellen = (int32_t)chlen;
    ev.datalen = (int32_t)size;
    ev.channel = (char *)channel;
    ev.data = (void *)data;
    fd = fileno(log->out->f);
    if (lcm_eventlog_write_event(log->out, &ev) != 0 || fflush(log->out->f) != 0 ||
        (log->fsync_each && fsync(fd) != 0)) {
        /* take back whatever part of it reached the file, so no torn event stays behind */
        int saved = errno;
        clearerr(log->out->f);
        (void)ftruncate(fd, (off_t)log->bytes);
        (void)fseeko(log->out->f, (off_t)log->bytes, SEEK_SET);
        if (log->out->eventcount > 0 && ev.eventnum == log->out->eventcount - 1)
            log->out->eventcount--;
        errno = saved; /* the caller reports why the write failed */
        return -1;
    }
    log->bytes += 4 + 8 + 8 + 4 + 4 + (long long)chlen + (long long)size;
    return 0;
}

void vfb_log_close(vfb_log *log)
{
    if (log->ev != NULL) lcm_eventlog_free_event(log->ev);
    if (log->in != NULL) lcm_eventlog_destroy(log->in); /* open failed between open and start */
    log->ev = NULL;
    log->in = NULL;
    if (log->out == NULL) return;
    fflush(log->out->f);
    (void)fsync(fileno(log->out->f));
    lcm_eventlog_destroy(log->out);
    log->out = NULL;
}
