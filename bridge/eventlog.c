/*
 * The write-ahead log: every accepted input, as LCM received it, appended as one record and in the
 * kernel before it is applied.  A leaf: it knows files and records, not the bridge; bridge.c
 * decides what a record means and when to append.
 *
 * Format (bridge.h, "eventlog.c"): LCM's event-log framing, so lcm-logplayer, the file://
 * provider and Python's lcm.EventLog read it, with a CRC32C at the end of each record's data.
 * The framing alone cannot tell a record from garbage that happens to carry the sync word, nor a
 * record with one changed byte from the one that was written; the CRC can, so a damaged record
 * is never replayed.  Reading and writing are done here rather than with lcm_eventlog_*, which
 * knows no checksum and, asked for the next event after a bad one, hunts silently for the next
 * sync word.
 *
 * Durability: a record goes to the kernel in one write() loop before vfb_log_append returns, so
 * once the bridge acts on an input a crash or SIGKILL of the process cannot lose it.  With
 * fsync_each it is also fsync'd first, so a power loss cannot lose it either (the directory is
 * fsync'd when the log is opened for appending, for the file's own existence and a cut tail).
 *
 * Recovery (--recover), in three steps so that nothing is replayed from a log that is then
 * refused:
 *   vfb_log_open   maps the whole file and surveys it: valid records in order; at the first byte
 *                  that starts no valid record, a byte-by-byte search for the next sync word
 *                  whose record is valid in full.  The bytes in between are a damaged span.  A
 *                  span with nothing valid after it is the tail (a torn write, appended garbage
 *                  or zeros, a last record whose CRC fails): it will be cut.  A span with a valid
 *                  record after it is damage mid-file: refused, unless salvage.
 *   vfb_log_next   hands out the valid records in order, past the spans.
 *   vfb_log_start  cuts the tail off (truncate at the end of the last valid record), or under
 *                  salvage with mid-file damage rewrites the file with only its valid records
 *                  (FILE.salvage-tmp, fsync, the original kept as FILE.damaged.<unix-seconds>,
 *                  rename over FILE, fsync of the directory); then opens it for appending, event
 *                  numbers continuing after the last valid record's.
 */
#define _POSIX_C_SOURCE 200809L /* fsync, ftruncate, mmap, link, O_CLOEXEC */

#include "bridge.h"

#include <errno.h>
#include <fcntl.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>

/* CRC32C, reflected polynomial 0x82F63B78: entry i is the CRC register after shifting the byte i
 * through it (generated once; a literal so that there is no first-use initialisation to race). */
static const uint32_t k_crc32c[256] = {
    0x00000000u, 0xf26b8303u, 0xe13b70f7u, 0x1350f3f4u, 0xc79a971fu, 0x35f1141cu,
    0x26a1e7e8u, 0xd4ca64ebu, 0x8ad958cfu, 0x78b2dbccu, 0x6be22838u, 0x9989ab3bu,
    0x4d43cfd0u, 0xbf284cd3u, 0xac78bf27u, 0x5e133c24u, 0x105ec76fu, 0xe235446cu,
    0xf165b798u, 0x030e349bu, 0xd7c45070u, 0x25afd373u, 0x36ff2087u, 0xc494a384u,
    0x9a879fa0u, 0x68ec1ca3u, 0x7bbcef57u, 0x89d76c54u, 0x5d1d08bfu, 0xaf768bbcu,
    0xbc267848u, 0x4e4dfb4bu, 0x20bd8edeu, 0xd2d60dddu, 0xc186fe29u, 0x33ed7d2au,
    0xe72719c1u, 0x154c9ac2u, 0x061c6936u, 0xf477ea35u, 0xaa64d611u, 0x580f5512u,
    0x4b5fa6e6u, 0xb93425e5u, 0x6dfe410eu, 0x9f95c20du, 0x8cc531f9u, 0x7eaeb2fau,
    0x30e349b1u, 0xc288cab2u, 0xd1d83946u, 0x23b3ba45u, 0xf779deaeu, 0x05125dadu,
    0x1642ae59u, 0xe4292d5au, 0xba3a117eu, 0x4851927du, 0x5b016189u, 0xa96ae28au,
    0x7da08661u, 0x8fcb0562u, 0x9c9bf696u, 0x6ef07595u, 0x417b1dbcu, 0xb3109ebfu,
    0xa0406d4bu, 0x522bee48u, 0x86e18aa3u, 0x748a09a0u, 0x67dafa54u, 0x95b17957u,
    0xcba24573u, 0x39c9c670u, 0x2a993584u, 0xd8f2b687u, 0x0c38d26cu, 0xfe53516fu,
    0xed03a29bu, 0x1f682198u, 0x5125dad3u, 0xa34e59d0u, 0xb01eaa24u, 0x42752927u,
    0x96bf4dccu, 0x64d4cecfu, 0x77843d3bu, 0x85efbe38u, 0xdbfc821cu, 0x2997011fu,
    0x3ac7f2ebu, 0xc8ac71e8u, 0x1c661503u, 0xee0d9600u, 0xfd5d65f4u, 0x0f36e6f7u,
    0x61c69362u, 0x93ad1061u, 0x80fde395u, 0x72966096u, 0xa65c047du, 0x5437877eu,
    0x4767748au, 0xb50cf789u, 0xeb1fcbadu, 0x197448aeu, 0x0a24bb5au, 0xf84f3859u,
    0x2c855cb2u, 0xdeeedfb1u, 0xcdbe2c45u, 0x3fd5af46u, 0x7198540du, 0x83f3d70eu,
    0x90a324fau, 0x62c8a7f9u, 0xb602c312u, 0x44694011u, 0x5739b3e5u, 0xa55230e6u,
    0xfb410cc2u, 0x092a8fc1u, 0x1a7a7c35u, 0xe811ff36u, 0x3cdb9bddu, 0xceb018deu,
    0xdde0eb2au, 0x2f8b6829u, 0x82f63b78u, 0x709db87bu, 0x63cd4b8fu, 0x91a6c88cu,
    0x456cac67u, 0xb7072f64u, 0xa457dc90u, 0x563c5f93u, 0x082f63b7u, 0xfa44e0b4u,
    0xe9141340u, 0x1b7f9043u, 0xcfb5f4a8u, 0x3dde77abu, 0x2e8e845fu, 0xdce5075cu,
    0x92a8fc17u, 0x60c37f14u, 0x73938ce0u, 0x81f80fe3u, 0x55326b08u, 0xa759e80bu,
    0xb4091bffu, 0x466298fcu, 0x1871a4d8u, 0xea1a27dbu, 0xf94ad42fu, 0x0b21572cu,
    0xdfeb33c7u, 0x2d80b0c4u, 0x3ed04330u, 0xccbbc033u, 0xa24bb5a6u, 0x502036a5u,
    0x4370c551u, 0xb11b4652u, 0x65d122b9u, 0x97baa1bau, 0x84ea524eu, 0x7681d14du,
    0x2892ed69u, 0xdaf96e6au, 0xc9a99d9eu, 0x3bc21e9du, 0xef087a76u, 0x1d63f975u,
    0x0e330a81u, 0xfc588982u, 0xb21572c9u, 0x407ef1cau, 0x532e023eu, 0xa145813du,
    0x758fe5d6u, 0x87e466d5u, 0x94b49521u, 0x66df1622u, 0x38cc2a06u, 0xcaa7a905u,
    0xd9f75af1u, 0x2b9cd9f2u, 0xff56bd19u, 0x0d3d3e1au, 0x1e6dcdeeu, 0xec064eedu,
    0xc38d26c4u, 0x31e6a5c7u, 0x22b65633u, 0xd0ddd530u, 0x0417b1dbu, 0xf67c32d8u,
    0xe52cc12cu, 0x1747422fu, 0x49547e0bu, 0xbb3ffd08u, 0xa86f0efcu, 0x5a048dffu,
    0x8ecee914u, 0x7ca56a17u, 0x6ff599e3u, 0x9d9e1ae0u, 0xd3d3e1abu, 0x21b862a8u,
    0x32e8915cu, 0xc083125fu, 0x144976b4u, 0xe622f5b7u, 0xf5720643u, 0x07198540u,
    0x590ab964u, 0xab613a67u, 0xb831c993u, 0x4a5a4a90u, 0x9e902e7bu, 0x6cfbad78u,
    0x7fab5e8cu, 0x8dc0dd8fu, 0xe330a81au, 0x115b2b19u, 0x020bd8edu, 0xf0605beeu,
    0x24aa3f05u, 0xd6c1bc06u, 0xc5914ff2u, 0x37faccf1u, 0x69e9f0d5u, 0x9b8273d6u,
    0x88d28022u, 0x7ab90321u, 0xae7367cau, 0x5c18e4c9u, 0x4f48173du, 0xbd23943eu,
    0xf36e6f75u, 0x0105ec76u, 0x12551f82u, 0xe03e9c81u, 0x34f4f86au, 0xc69f7b69u,
    0xd5cf889du, 0x27a40b9eu, 0x79b737bau, 0x8bdcb4b9u, 0x988c474du, 0x6ae7c44eu,
    0xbe2da0a5u, 0x4c4623a6u, 0x5f16d052u, 0xad7d5351u
};

uint32_t vfb_crc32c(uint32_t crc, const void *data, size_t n)
{
    const unsigned char *p = data;
    crc = ~crc;
    while (n-- > 0) crc = k_crc32c[(crc ^ *p++) & 0xffu] ^ (crc >> 8);
    return ~crc;
}

static uint32_t get_u32(const unsigned char *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | p[3];
}

static uint64_t get_u64(const unsigned char *p)
{
    return ((uint64_t)get_u32(p) << 32) | get_u32(p + 4);
}

static void put_u32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)(v >> 24);
    p[1] = (unsigned char)(v >> 16);
    p[2] = (unsigned char)(v >> 8);
    p[3] = (unsigned char)v;
}

static void put_u64(unsigned char *p, uint64_t v)
{
    put_u32(p, (uint32_t)(v >> 32));
    put_u32(p + 4, (uint32_t)v);
}

/* The length of the record framed at off (sync word, lengths in range, wholly inside the file),
 * 0 if none is; *crc_ok says whether its CRC matches too.  A record is valid when both hold. */
static size_t record_at(const unsigned char *m, size_t len, size_t off, int *crc_ok)
{
    size_t avail = len - off, total;
    uint32_t chlen, datalen, crc;
    const unsigned char *r = m + off;
    *crc_ok = 0;
    if (avail < VFB_LOG_HEADER || get_u32(r) != VFB_LOG_SYNC) return 0;
    chlen = get_u32(r + 20);    /* read unsigned: a negative i32 is out of range like a huge one */
    datalen = get_u32(r + 24);
    if (chlen < 1 || chlen > VFB_LOG_MAX_CHANNEL || datalen < 4 || datalen > VFB_LOG_MAX_DATA)
        return 0;
    total = VFB_LOG_HEADER + (size_t)chlen + datalen;
    if (total > avail) return 0;
    /* eventnum || timestamp, then channel || payload: each pair lies contiguous in the record */
    crc = vfb_crc32c(0, r + 4, 16);
    crc = vfb_crc32c(crc, r + VFB_LOG_HEADER, (size_t)chlen + datalen - 4);
    *crc_ok = crc == get_u32(r + total - 4);
    return total;
}

static size_t valid_record_at(const unsigned char *m, size_t len, size_t off)
{
    int crc_ok;
    size_t n = record_at(m, len, off, &crc_ok);
    return crc_ok ? n : 0;
}

/* The offset of the first valid record at or after from, len if there is none: every position
 * whose four bytes are the sync word is a candidate, checked in full (a damaged length or a
 * sync word inside garbage must not hide the real record a byte later). */
static size_t next_valid(const unsigned char *m, size_t len, size_t from)
{
    while (from + VFB_LOG_HEADER <= len) {
        const unsigned char *p = memchr(m + from, 0xED, len - VFB_LOG_HEADER + 1 - from);
        if (p == NULL) break;
        from = (size_t)(p - m);
        if (valid_record_at(m, len, from) > 0) return from;
        ++from;
    }
    return len;
}

static void add_span(vfb_log *log, size_t off, size_t n, int tail)
{
    if (log->damaged_spans < VFB_LOG_SPANS) {
        vfb_log_span *s = &log->spans[log->damaged_spans];
        s->offset = (long long)off;
        s->length = (long long)n;
        s->tail = tail;
    }
    log->damaged_spans++;
    log->damaged_bytes += (long long)n;
}

/* The whole file: valid records, damaged spans, the end of the last valid record (log->bytes)
 * and the next event number.  Returns how many valid records follow the first damaged span. */
static int64_t survey(vfb_log *log)
{
    const unsigned char *m = log->map;
    size_t len = log->map_len, pos = 0;
    int64_t after_damage = 0;
    while (pos < len) {
        size_t n = valid_record_at(m, len, pos), q;
        if (n > 0) {
            log->valid_records++;
            if (log->damaged_spans > 0) after_damage++;
            log->next_eventnum = (int64_t)get_u64(m + pos + 4) + 1;
            pos += n;
            log->bytes = (long long)pos;
            continue;
        }
        q = next_valid(m, len, pos + 1);
        add_span(log, pos, q - pos, q == len);
        pos = q;
    }
    log->tail_bytes = (long long)len - log->bytes;
    return after_damage;
}

/* Records from the start that are framed right but whose CRC fails, one after the other: a log
 * written before the CRC existed reads as exactly that. */
static int64_t framed_without_crc(const vfb_log *log)
{
    size_t pos = 0, n;
    int64_t count = 0;
    int crc_ok;
    while ((n = record_at(log->map, log->map_len, pos, &crc_ok)) > 0 && !crc_ok) {
        count++;
        pos += n;
    }
    return count;
}

/* No valid record: zeros (a file whose blocks never reached the disk reads as zeros) and a torn
 * first record (a prefix of the sync word at least) are a log's tail; anything else is some
 * other file, and cutting it to nothing would destroy it. */
static int looks_like_a_log(const vfb_log *log)
{
    static const unsigned char sync[4] = {0xED, 0xA1, 0xDA, 0x01};
    size_t k, head = log->map_len < 4 ? log->map_len : 4;
    if (memcmp(log->map, sync, head) == 0) return 1;
    for (k = 0; k < log->map_len; ++k)
        if (log->map[k] != 0) return 0;
    return 1;
}

static void unmap(vfb_log *log)
{
    if (log->map != NULL) (void)munmap((void *)log->map, log->map_len);
    log->map = NULL;
    log->map_len = 0;
}

int vfb_log_open(vfb_log *log, const char *path, int recover, int fsync_each, int salvage,
                 char *err, size_t errlen)
{
    struct stat st;
    int fd;
    void *map;
    int64_t after_damage;
    memset(log, 0, sizeof *log);
    log->path = path;
    log->fsync_each = fsync_each;
    log->salvage = salvage;
    if (path == NULL) return 0;
    /* one bridge per log: a second one appending at its own idea of the end would interleave
     * records, and the next recovery would find damage mid-file.  The lock is held until close
     * (a crash releases it with the process). */
    log->lock_fd = open(path, O_RDONLY | O_CREAT | O_CLOEXEC, 0600);
    if (log->lock_fd < 0) {
        snprintf(err, errlen, "cannot open the log %s: %s", path, strerror(errno));
        return -1;
    }
    if (flock(log->lock_fd, LOCK_EX | LOCK_NB) != 0) {
        snprintf(err, errlen, "the log %s is in use by another process (%s): one bridge per log",
                 path, strerror(errno));
        close(log->lock_fd);
        return -1;
    }
    log->locked = 1;
    if (stat(path, &st) != 0) {
        if (errno == ENOENT) return 0; /* created by start */
        snprintf(err, errlen, "cannot stat the log %s: %s", path, strerror(errno));
        return -1;
    }
    if (!recover && st.st_size > 0) {
        snprintf(err, errlen,
                 "the log %s already holds %lld bytes: --recover to continue it, or remove it",
                 path, (long long)st.st_size);
        return -1;
    }
    if (st.st_size <= 0) return 0; /* empty (or not a regular file, as /dev/full): nothing to replay */
    if ((unsigned long long)st.st_size > (size_t)-1) {
        snprintf(err, errlen, "the log %s (%lld bytes) is too large to read here", path,
                 (long long)st.st_size);
        return -1;
    }
    fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        snprintf(err, errlen, "cannot read the log %s: %s", path, strerror(errno));
        return -1;
    }
    map = mmap(NULL, (size_t)st.st_size, PROT_READ, MAP_PRIVATE, fd, 0);
    close(fd);
    if (map == MAP_FAILED) {
        snprintf(err, errlen, "cannot read the log %s: %s", path, strerror(errno));
        return -1;
    }
    log->map = map;
    log->map_len = (size_t)st.st_size;
    log->size = (long long)st.st_size;
    after_damage = survey(log);

    if (log->valid_records == 0) {
        int64_t old = framed_without_crc(log);
        /* two: one complete record whose CRC fails is as likely a damaged new one (then it is
         * the tail, cut and reported) */
        if (old >= 2) {
            snprintf(err, errlen,
                     "the log %s predates the record checksum (%lld records in LCM's framing, "
                     "none with a valid CRC32C): --log-salvage cannot help; move it aside to "
                     "start empty",
                     path, (long long)old);
            unmap(log);
            return -1;
        }
        if (!looks_like_a_log(log)) {
            snprintf(err, errlen,
                     "%s holds %lld bytes but no valid record and does not begin like an event "
                     "log: not a vfslam log?  Move it aside to start empty",
                     path, log->size);
            unmap(log);
            return -1;
        }
    }
    if (after_damage > 0 && !salvage) {
        snprintf(err, errlen,
                 "the log %s is damaged mid-file: %lld bytes at offset %lld, and %lld valid "
                 "records after them (%lld damaged spans in all); --log-salvage replays every "
                 "valid record, skips the damaged ones and rewrites the log, keeping the "
                 "original as %s.damaged.<unix-seconds>",
                 path, log->spans[0].length, log->spans[0].offset, (long long)after_damage,
                 (long long)log->damaged_spans, path);
        unmap(log);
        return -1;
    }
    return 0;
}

int vfb_log_next(vfb_log *log, vfb_log_record *rec)
{
    const unsigned char *m = log->map;
    size_t len = log->map_len, pos = (size_t)log->pos;
    while (m != NULL && pos < len) {
        size_t n = valid_record_at(m, len, pos);
        const unsigned char *r = m + pos;
        uint32_t chlen;
        if (n == 0) { /* a damaged span, counted by vfb_log_open: past it */
            pos = next_valid(m, len, pos + 1);
            continue;
        }
        chlen = get_u32(r + 20);
        memcpy(log->channel, r + VFB_LOG_HEADER, chlen);
        log->channel[chlen] = '\0';
        rec->channel = log->channel;
        rec->data = r + VFB_LOG_HEADER + chlen;
        rec->size = get_u32(r + 24) - 4;
        rec->utime = (int64_t)get_u64(r + 12);
        log->pos = (long long)(pos + n);
        log->events++;
        return 1;
    }
    log->pos = (long long)pos;
    return 0;
}

/* 0, or -1 with errno (a short write is continued; a write that fails leaves what it wrote). */
static int write_all(int fd, struct iovec *iov, int n)
{
    while (n > 0) {
        ssize_t w = writev(fd, iov, n);
        if (w < 0 && errno == EINTR) continue;
        if (w < 0) return -1;
        if (w == 0) { /* nothing written and no error: do not spin */
            errno = EIO;
            return -1;
        }
        while (n > 0 && (size_t)w >= iov->iov_len) {
            w -= (ssize_t)iov->iov_len;
            ++iov;
            --n;
        }
        if (n > 0) {
            iov->iov_base = (char *)iov->iov_base + w;
            iov->iov_len -= (size_t)w;
        }
    }
    return 0;
}

static int write_bytes(int fd, const void *data, size_t n)
{
    struct iovec iov;
    iov.iov_base = (void *)data;
    iov.iov_len = n;
    return write_all(fd, &iov, 1);
}

/* 0, or -1 with errno: the rename or creation of a file is durable only once its directory is. */
static int sync_parent_dir(const char *path)
{
    char dir[4096];
    const char *slash = strrchr(path, '/');
    int fd, rc, saved;
    if (slash == NULL) {
        strcpy(dir, ".");
    } else {
        size_t n = (size_t)(slash - path);
        if (n == 0) n = 1; /* "/x.log": the root */
        if (n >= sizeof dir) {
            errno = ENAMETOOLONG;
            return -1;
        }
        memcpy(dir, path, n);
        dir[n] = '\0';
    }
    fd = open(dir, O_RDONLY | O_CLOEXEC);
    if (fd < 0) return -1;
    rc = fsync(fd);
    saved = errno;
    close(fd);
    errno = saved;
    return rc;
}

/* The file as found, under FILE.damaged.<unix-seconds> (".N" added if taken): a hard link, or a
 * copy from the map where the filesystem has none.  0, or -1 with errno. */
static int keep_original(vfb_log *log)
{
    long now = (long)time(NULL);
    int k, fd;
    for (k = 0; k < 100; ++k) {
        int n = k == 0 ? snprintf(log->original_kept, sizeof log->original_kept, "%s.damaged.%ld",
                                  log->path, now)
                       : snprintf(log->original_kept, sizeof log->original_kept,
                                  "%s.damaged.%ld.%d", log->path, now, k);
        if (n < 0 || (size_t)n >= sizeof log->original_kept) {
            errno = ENAMETOOLONG;
            return -1;
        }
        if (link(log->path, log->original_kept) == 0) return 0;
        if (errno == EEXIST) continue;
        /* no hard links here: copy (exclusive, so nothing of someone else's is overwritten) */
        fd = open(log->original_kept, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
        if (fd < 0 && errno == EEXIST) continue;
        if (fd < 0) return -1;
        if (write_bytes(fd, log->map, log->map_len) != 0 || fsync(fd) != 0) {
            int saved = errno;
            close(fd);
            unlink(log->original_kept);
            errno = saved;
            return -1;
        }
        return close(fd);
    }
    errno = EEXIST;
    return -1;
}

/* Salvage: the log again with its valid records only, byte for byte (event numbers and CRCs
 * unchanged, so the holes in the numbering show where records were lost), swapped in atomically:
 * at every moment FILE is either the log as found or the rewritten one. */
static int rewrite_valid_only(vfb_log *log, char *err, size_t errlen)
{
    char tmp[4200];
    size_t pos = 0, len = log->map_len;
    long long written = 0;
    int fd, n = snprintf(tmp, sizeof tmp, "%s.salvage-tmp", log->path);
    if (n < 0 || (size_t)n >= sizeof tmp) {
        snprintf(err, errlen, "the log's path is too long to salvage: %s", log->path);
        return -1;
    }
    (void)unlink(tmp); /* a leftover of an interrupted salvage; never follow a planted link */
    fd = open(tmp, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
    if (fd < 0) {
        snprintf(err, errlen, "cannot salvage the log %s: %s: %s", log->path, tmp, strerror(errno));
        return -1;
    }
    while (pos < len) {
        size_t r = valid_record_at(log->map, len, pos);
        if (r == 0) {
            pos = next_valid(log->map, len, pos + 1);
            continue;
        }
        if (write_bytes(fd, log->map + pos, r) != 0) break;
        written += (long long)r;
        pos += r;
    }
    if (pos < len || fsync(fd) != 0) {
        snprintf(err, errlen, "cannot salvage the log %s: writing %s: %s", log->path, tmp,
                 strerror(errno));
        close(fd);
        unlink(tmp);
        return -1;
    }
    close(fd);
    if (keep_original(log) != 0) {
        snprintf(err, errlen, "cannot salvage the log %s: keeping the original: %s", log->path,
                 strerror(errno));
        unlink(tmp);
        return -1;
    }
    if (rename(tmp, log->path) != 0 || sync_parent_dir(log->path) != 0) {
        snprintf(err, errlen, "cannot salvage the log %s: replacing it with %s: %s", log->path,
                 tmp, strerror(errno));
        unlink(tmp);
        return -1;
    }
    log->rewritten = 1;
    log->bytes = written;
    return 0;
}

int vfb_log_start(vfb_log *log, char *err, size_t errlen)
{
    int fd;
    if (log->path == NULL) return 0;
    /* spans other than the tail: mid-file damage, which vfb_log_open let through for salvage */
    if (log->map != NULL && log->damaged_spans > (log->tail_bytes > 0 ? 1 : 0) &&
        rewrite_valid_only(log, err, errlen) != 0) {
        unmap(log);
        return -1;
    }
    unmap(log); /* before the file is cut: a mapped page past the end would fault */
    fd = open(log->path, O_WRONLY | O_CREAT | O_CLOEXEC, 0600);
    if (fd < 0) {
        snprintf(err, errlen, "cannot open the log %s for writing: %s", log->path, strerror(errno));
        return -1;
    }
    /* the tail: the next record goes right after the last valid one, not behind damage */
    if (!log->rewritten && log->tail_bytes > 0 && ftruncate(fd, (off_t)log->bytes) != 0) {
        snprintf(err, errlen, "cannot cut the damaged tail of %s: %s", log->path, strerror(errno));
        close(fd);
        return -1;
    }
    if (log->fsync_each && (fsync(fd) != 0 || sync_parent_dir(log->path) != 0) && errno != EINVAL) {
        /* EINVAL: a file that cannot be synced (a device such as /dev/full), nothing to lose */
        snprintf(err, errlen, "cannot fsync the log %s: %s", log->path, strerror(errno));
        close(fd);
        return -1;
    }
    log->fd = fd;
    log->appending = 1;
    return 0;
}

int vfb_log_append(vfb_log *log, const char *channel, const void *data, uint32_t size,
                   int64_t utime)
{
    unsigned char head[VFB_LOG_HEADER + VFB_LOG_MAX_CHANNEL], crc_be[4];
    size_t chlen = strlen(channel);
    struct iovec iov[3];
    uint32_t crc;
    if (!log->appending) return 0;
    if (chlen < 1 || chlen > VFB_LOG_MAX_CHANNEL || size > (uint32_t)VFB_LOG_MAX_DATA - 4) {
        errno = EFBIG; /* written, it would read back as damage */
        return -1;
    }
    put_u32(head, VFB_LOG_SYNC);
    put_u64(head + 4, (uint64_t)log->next_eventnum);
    put_u64(head + 12, (uint64_t)utime);
    put_u32(head + 20, (uint32_t)chlen);
    put_u32(head + 24, size + 4);
    memcpy(head + VFB_LOG_HEADER, channel, chlen);
    crc = vfb_crc32c(0, head + 4, 16);
    crc = vfb_crc32c(crc, head + VFB_LOG_HEADER, chlen);
    crc = vfb_crc32c(crc, data, size);
    put_u32(crc_be, crc);
    iov[0].iov_base = head;
    iov[0].iov_len = VFB_LOG_HEADER + chlen;
    iov[1].iov_base = (void *)data;
    iov[1].iov_len = size;
    iov[2].iov_base = crc_be;
    iov[2].iov_len = 4;
    /* at the end of the last record written, wherever a failed write left the offset */
    if (lseek(log->fd, (off_t)log->bytes, SEEK_SET) < 0 || write_all(log->fd, iov, 3) != 0 ||
        (log->fsync_each && fsync(log->fd) != 0)) {
        /* take back whatever part of it reached the file, so no torn record stays behind */
        int saved = errno;
        (void)ftruncate(log->fd, (off_t)log->bytes);
        errno = saved; /* the caller reports why the write failed */
        return -1;
    }
    log->bytes += (long long)(VFB_LOG_HEADER + chlen + size + 4);
    log->next_eventnum++;
    return 0;
}

void vfb_log_close(vfb_log *log)
{
    unmap(log); /* open failed between open and start */
    if (log->appending) {
        (void)fsync(log->fd);
        close(log->fd);
        log->appending = 0;
    }
    if (log->locked) { /* the lock last, after the final sync */
        close(log->lock_fd);
        log->locked = 0;
    }
}
