/*
 * Message authentication for the bridge and its peers (bridge/README.md "Authentication"):
 * HMAC-SHA-256 from libsodium (crypto_auth_hmacsha256) over the encoded LCM message, in a 44-byte
 * trailer appended to it:
 *
 *   payload || "VFA1" || counter (int64, big-endian) || HMAC-SHA-256(key, channel || 0x00 ||
 *                                                                    payload || "VFA1" || counter)
 *
 * The channel is inside the MAC, so a message signed for one channel is refused on another; the
 * counter increases strictly per signer, so a receiver that remembers the last counter per channel
 * refuses a replay.  LCM's decoders ignore trailing bytes, so a peer without the key still reads
 * the payload.  A leaf: libsodium and libc only, no LCM, shared by the bridge, the publisher
 * library and the listener.
 */
#ifndef VFSLAM_BRIDGE_AUTH_H
#define VFSLAM_BRIDGE_AUTH_H

#include <stddef.h>
#include <stdint.h>

#define VFB_KEY_BYTES 32
#define VFB_TRAILER_BYTES 44 /* magic 4 + counter 8 + MAC 32 */

typedef struct vfb_key {
    unsigned char bytes[VFB_KEY_BYTES];
} vfb_key;

/* The key file at path: exactly 32 raw bytes, or 64 hex digits and an optional newline; a regular
 * file owned by the effective user, with no group or other permission bits.  0, or -1 with the
 * reason in err (the key is then zeroed). */
int vfb_key_load(vfb_key *key, const char *path, char *err, size_t errlen);

/* Signing: the counter is max(last + 1, now_us), so it increases strictly even when the clock
 * does not. */
typedef struct vfb_signer {
    vfb_key key;
    int64_t last_counter;
} vfb_signer;

void vfb_signer_init(vfb_signer *s, const vfb_key *key);
/* Append the trailer to buf[0..len), which has room for VFB_TRAILER_BYTES more; returns the new
 * length. */
uint32_t vfb_sign(vfb_signer *s, const char *channel, unsigned char *buf, uint32_t len,
                  int64_t now_us);

/* Where a message's trailer would be: 1 when data ends with a well-formed one (magic in place),
 * with *payload_size the payload's length; 0 otherwise. */
int vfb_has_trailer(const void *data, uint32_t size, uint32_t *payload_size);

typedef enum vfb_verdict {
    VFB_AUTH_OK = 0,
    VFB_AUTH_UNSIGNED = 1,  /* no trailer */
    VFB_AUTH_BAD_MAC = 2,   /* a trailer whose MAC does not match (other key, changed byte) */
    VFB_AUTH_REPLAYED = 3   /* valid, but its counter is not above the last one taken */
} vfb_verdict;

/* The MAC of data on channel under key: VFB_AUTH_OK with *payload_size and *counter, or why not.
 * Replays are the caller's to judge (vfb_replay_guard below), since what "last" means depends
 * on who is listening. */
vfb_verdict vfb_verify(const vfb_key *key, const char *channel, const void *data, uint32_t size,
                       uint32_t *payload_size, int64_t *counter);

/* Replay protection for a listener: the last counter taken on each of up to 16 channels. */
#define VFB_REPLAY_CHANNELS 16
typedef struct vfb_replay_guard {
    char channel[VFB_REPLAY_CHANNELS][256]; /* LCM channel names are shorter than 256 bytes */
    int64_t last[VFB_REPLAY_CHANNELS];
    int used;
} vfb_replay_guard;

/* vfb_verify, then the counter against the channel's last one (raised when taken). */
vfb_verdict vfb_verify_fresh(const vfb_key *key, vfb_replay_guard *g, const char *channel,
                             const void *data, uint32_t size, uint32_t *payload_size);

const char *vfb_verdict_name(vfb_verdict v);

#endif /* VFSLAM_BRIDGE_AUTH_H */
