/*
 * SplitMix64: the generator of Steele, Lea and Flood, "Fast splittable pseudorandom number
 * generators" (OOPSLA 2014), with the output function (variant 13 of Stafford's MurmurHash3
 * finaliser) and the constants of Vigna's public-domain splitmix64.c (prng.di.unimi.it).
 *
 * Two pieces, so that every user computes exactly the same bits:
 *   vfs_splitmix64_next  the generator: advance the state by the golden-ratio gamma, return the
 *                        mix of the new state (seeds xoshiro in the simulator, draws §5
 *                        procedure 6's triples);
 *   vfs_splitmix64_mix   the finaliser alone: a stateless 64-bit hash with full avalanche.
 * vfs_splitmix64_next(&s) is vfs_splitmix64_mix(s + VFS_SPLITMIX64_GAMMA) with s updated, so the
 * first output of a generator seeded with x is vfs_splitmix64_mix(x + VFS_SPLITMIX64_GAMMA).
 * Header-only and platform-independent (unsigned 64-bit arithmetic wraps by definition).
 */
#ifndef VFSLAM_SPLITMIX_H
#define VFSLAM_SPLITMIX_H

#include <stdint.h>

/* 2^64 / golden ratio, odd: the increment that makes the state sequence a full-period Weyl
 * sequence */
#define VFS_SPLITMIX64_GAMMA UINT64_C(0x9E3779B97F4A7C15)

static inline uint64_t vfs_splitmix64_mix(uint64_t z)
{
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

static inline uint64_t vfs_splitmix64_next(uint64_t *state)
{
    return vfs_splitmix64_mix(*state += VFS_SPLITMIX64_GAMMA);
}

#endif /* VFSLAM_SPLITMIX_H */
