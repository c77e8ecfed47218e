/*
 * The API-sequence decoder shared by the libFuzzer target fuzz/fuzz_api_sequence.c and the
 * regression test tests/test_hostile.c (which replays tests/corpus/api_sequence/ and the seeds).
 *
 * The bytes become a small arena (at most 16 keyframes, 32 edges, 8 GPS fixes) and then a
 * sequence of calls: add_keyframe / add_edge / add_gps / add_gps_local / solve / update /
 * set_config / every read-back / file load / write-and-reload / hostile vfslam_init and NULL
 * arguments, with hostile numbers (NaN, infinities, denormals, +-1e308, -0.0, raw bit patterns)
 * and ids at the INT64 extremes.  After every call it checks the invariants below; the first
 * one that fails ends the run with a message.
 *
 *   - every return code is one the header documents for that function;
 *   - counts never decrease; a rejected call changes no count, no config, no pose (bit for bit),
 *     and leaves a non-empty vfslam_last_error(); an accepted one adds exactly one item and
 *     empties the message;
 *   - nothing accepted is lost: every keyframe, edge and GPS fix ever accepted reads back bit for
 *     bit after every call (a shadow ledger is compared with the handle after each call);
 *   - an accepted add_* moves no pose that existed before it;
 *   - after a successful solve every node is SOLVED with a finite pose, chi2 is finite, every
 *     edge has a verdict, and the gauge node sits exactly at the origin when no GPS moved it;
 *   - vfslam_init / vfslam_required_bytes agree on limits that overflow, buffers one byte short
 *     and misaligned buffers; NULL arguments are refused with INVALID_ARGUMENT.
 *
 * The input format is described in fuzz/README.md; fuzz/make_corpus.py writes the seeds.
 */
#ifndef VFSLAM_FUZZ_API_SEQUENCE_H
#define VFSLAM_FUZZ_API_SEQUENCE_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* What a run did, for the replaying test's summary. */
typedef struct vfz_stats {
    unsigned long calls;        /* library calls checked */
    unsigned long accepted;     /* add_* and loads that succeeded */
    unsigned long rejected;     /* mutating calls refused */
    unsigned long solves_ok;    /* successful vfslam_solve / vfslam_update that solved */
    unsigned long solves_failed;
} vfz_stats;

/*
 * Decode `data` and run it.  `tmp_path` names a file the run may create, overwrite and remove
 * (vfslam_file_load only takes a path); NULL leaves the file operations out.  `stats` may be NULL.
 * Returns 0 when every invariant held, 1 when one failed (`why` says which call and what).
 */
/* Both harnesses have this signature: 0 when every invariant held, else 1 with the reason. */
typedef int (*vfz_harness)(const uint8_t *data, size_t size, const char *tmp_path, char *why,
                           size_t why_len, vfz_stats *stats);

int vfz_api_sequence(const uint8_t *data, size_t size, const char *tmp_path, char *why,
                     size_t why_len, vfz_stats *stats);

/*
 * The loader harness of fuzz/fuzz_g2o_reader.c, shared with the corpus replay: `data` is written
 * to `tmp_path` as a g2o/TORO file, scanned, loaded into a handle that already holds a keyframe
 * or two (so the roll-back has something to keep), solved when it loaded, written back and
 * reloaded.  Checks: scan and load agree on syntax errors; a failed load leaves the handle as it
 * was bit for bit; a successful one adds exactly what the scan counted; a solved graph has finite
 * poses; the written graph loads back with the same edges and fixes bit for bit.
 * Returns 0 or 1 as vfz_api_sequence.
 */
int vfz_g2o_reader(const uint8_t *data, size_t size, const char *tmp_path, char *why,
                   size_t why_len, vfz_stats *stats);

/* Print every mutating call and its arguments to `out` (NULL: quiet), to read a crash input. */
void vfz_set_trace(FILE *out);

#ifdef __cplusplus
}
#endif

#endif /* VFSLAM_FUZZ_API_SEQUENCE_H */
