/*
 * HMAC-SHA-256 trailers (auth.h).  The hash is libsodium's; this file only frames the bytes it
 * covers, reads the key file with the checks a secret deserves, and compares in constant time
 * (crypto_auth_hmacsha256_verify).
 */
#define _POSIX_C_SOURCE 200809L /* fstat, open flags */

#include "auth.h"

#include <errno.h>
#include <fcntl.h>
#include <sodium.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static const unsigned char k_magic[4] = {'V', 'F', 'A', '1'};

static int hexval(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

int vfb_key_load(vfb_key *key, const char *path, char *err, size_t errlen)
{
    unsigned char raw[130];
    struct stat st;
    ssize_t n;
    int fd, k;
    memset(key, 0, sizeof *key);
    if (sodium_init() < 0) {
        snprintf(err, errlen, "libsodium could not be initialised");
        return -1;
    }
    fd = open(path, O_RDONLY | O_NOFOLLOW);
    if (fd < 0) {
        snprintf(err, errlen, "key file %s: %s", path, strerror(errno));
        return -1;
    }
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        snprintf(err, errlen, "key file %s: not a regular file", path);
        close(fd);
        return -1;
    }
    if (st.st_uid != geteuid()) {
        snprintf(err, errlen, "key file %s: owned by uid %lu, not by this user (%lu)", path,
                 (unsigned long)st.st_uid, (unsigned long)geteuid());
        close(fd);
        return -1;
    }
    if ((st.st_mode & 077) != 0) {
        snprintf(err, errlen, "key file %s: mode %03o lets others read it; chmod 600 it", path,
                 (unsigned)(st.st_mode & 0777));
        close(fd);
        return -1;
    }
    n = read(fd, raw, sizeof raw);
    close(fd);
    if (n == VFB_KEY_BYTES) {
        memcpy(key->bytes, raw, VFB_KEY_BYTES);
        sodium_memzero(raw, sizeof raw);
        return 0;
    }
    if (n == 2 * VFB_KEY_BYTES || (n == 2 * VFB_KEY_BYTES + 1 && raw[64] == '\n')) {
        for (k = 0; k < VFB_KEY_BYTES; ++k) {
            int hi = hexval(raw[2 * k]), lo = hexval(raw[2 * k + 1]);
            if (hi < 0 || lo < 0) break;
            key->bytes[k] = (unsigned char)(hi * 16 + lo);
        }
        sodium_memzero(raw, sizeof raw);
        if (k == VFB_KEY_BYTES) return 0;
        memset(key, 0, sizeof *key);
        snprintf(err, errlen, "key file %s: 64 characters but not all hex digits", path);
        return -1;
    }
    sodium_memzero(raw, sizeof raw);
    snprintf(err, errlen,
             "key file %s: %ld bytes; a key is 32 raw bytes or 64 hex digits (and a newline)",
             path, (long)n);
    return -1;
}

void vfb_signer_init(vfb_signer *s, const vfb_key *key)
{
    s->key = *key;
    s->last_counter = 0;
}

static void put_be64(unsigned char *p, int64_t v)
{
    uint64_t u = (uint64_t)v;
    int k;
    for (k = 7; k >= 0; --k) {
        p[k] = (unsigned char)(u & 0xff);
        u >>= 8;
    }
}

static int64_t get_be64(const unsigned char *p)
{
    uint64_t u = 0;
    int k;
    for (k = 0; k < 8; ++k) u = (u << 8) | p[k];
    return (int64_t)u;
}

/* The MAC over channel || 0 || payload || magic || counter (payload and the first 12 trailer
 * bytes are contiguous in the message). */
static void mac_of(const vfb_key *key, const char *channel, const unsigned char *data,
                   uint32_t payload_and_head, unsigned char out[32])
{
    crypto_auth_hmacsha256_state st;
    static const unsigned char zero = 0;
    crypto_auth_hmacsha256_init(&st, key->bytes, VFB_KEY_BYTES);
    crypto_auth_hmacsha256_update(&st, (const unsigned char *)channel, strlen(channel));
    crypto_auth_hmacsha256_update(&st, &zero, 1);
    crypto_auth_hmacsha256_update(&st, data, payload_and_head);
    crypto_auth_hmacsha256_final(&st, out);
    sodium_memzero(&st, sizeof st);
}

uint32_t vfb_sign(vfb_signer *s, const char *channel, unsigned char *buf, uint32_t len,
                  int64_t now_us)
{
    int64_t counter = now_us > s->last_counter ? now_us : s->last_counter + 1;
    s->last_counter = counter;
    memcpy(buf + len, k_magic, 4);
    put_be64(buf + len + 4, counter);
    mac_of(&s->key, channel, buf, len + 12, buf + len + 12);
    return len + VFB_TRAILER_BYTES;
}

int vfb_has_trailer(const void *data, uint32_t size, uint32_t *payload_size)
{
    const unsigned char *p = data;
    if (data == NULL || size < VFB_TRAILER_BYTES + 8) return 0; /* a payload has a fingerprint */
    if (memcmp(p + size - VFB_TRAILER_BYTES, k_magic, 4) != 0) return 0;
    *payload_size = size - VFB_TRAILER_BYTES;
    return 1;
}

vfb_verdict vfb_verify(const vfb_key *key, const char *channel, const void *data, uint32_t size,
                       uint32_t *payload_size, int64_t *counter)
{
    const unsigned char *p = data;
    unsigned char mac[32];
    uint32_t n;
    int same;
    if (!vfb_has_trailer(data, size, &n)) return VFB_AUTH_UNSIGNED;
    mac_of(key, channel, p, n + 12, mac);
    same = sodium_memcmp(mac, p + n + 12, 32) == 0; /* constant time */
    sodium_memzero(mac, sizeof mac);
    if (!same) return VFB_AUTH_BAD_MAC;
    *payload_size = n;
    *counter = get_be64(p + n + 4);
    return VFB_AUTH_OK;
}

vfb_verdict vfb_verify_fresh(const vfb_key *key, vfb_replay_guard *g, const char *channel,
                             const void *data, uint32_t size, uint32_t *payload_size)
{
    int64_t counter = 0;
    int k;
    vfb_verdict v = vfb_verify(key, channel, data, size, payload_size, &counter);
    if (v != VFB_AUTH_OK) return v;
    for (k = 0; k < g->used; ++k)
        if (strncmp(g->channel[k], channel, sizeof g->channel[k]) == 0) break;
    if (k == g->used) {
        if (g->used < VFB_REPLAY_CHANNELS) {
            k = g->used++;
            g->last[k] = INT64_MIN;
        } else {
            /* more channels than slots: the last slot is shared, which can refuse a fresh
             * message (a lower counter from another signer), never take a replay */
            k = VFB_REPLAY_CHANNELS - 1;
        }
        snprintf(g->channel[k], sizeof g->channel[k], "%s", channel);
    }
    if (counter <= g->last[k]) return VFB_AUTH_REPLAYED;
    g->last[k] = counter;
    return VFB_AUTH_OK;
}

const char *vfb_verdict_name(vfb_verdict v)
{
    switch (v) {
    case VFB_AUTH_OK: return "ok";
    case VFB_AUTH_UNSIGNED: return "unsigned";
    case VFB_AUTH_BAD_MAC: return "bad MAC";
    case VFB_AUTH_REPLAYED: return "replayed";
    }
    return "?";
}
