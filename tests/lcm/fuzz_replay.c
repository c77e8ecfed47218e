/*
 * lcm_bridge_corpus: fuzz/corpus/fuzz_lcm_bridge/ (the seeds and whatever the fuzzer kept there)
 * replayed through the libFuzzer target fuzz/fuzz_lcm_bridge.c itself, in the ordinary test suite
 * and without libFuzzer: this main calls the target's entry points once per file.  A broken
 * invariant aborts there (the test fails with the file's name printed just before); no file at
 * all is a failure too.
 *   usage: fuzz_replay DIR
 */
#define _POSIX_C_SOURCE 200809L

#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int main(int argc, char **argv)
{
    DIR *d;
    struct dirent *ent;
    unsigned files = 0;
    if (argc != 2) {
        fprintf(stderr, "usage: %s CORPUS_DIR\n", argv[0]);
        return 2;
    }
    LLVMFuzzerInitialize(&argc, &argv);
    d = opendir(argv[1]);
    if (d == NULL) {
        fprintf(stderr, "fuzz_replay: cannot open %s\n", argv[1]);
        return 1;
    }
    while ((ent = readdir(d)) != NULL) {
        char path[4096];
        struct stat sb;
        FILE *f;
        unsigned char *buf;
        long n;
        if (ent->d_name[0] == '.') continue;
        snprintf(path, sizeof path, "%s/%s", argv[1], ent->d_name);
        if (stat(path, &sb) != 0 || !S_ISREG(sb.st_mode)) continue;
        f = fopen(path, "rb");
        if (f == NULL) return 1;
        n = (long)sb.st_size;
        buf = malloc((size_t)n + 1);
        if (buf == NULL || fread(buf, 1, (size_t)n, f) != (size_t)n) return 1;
        fclose(f);
        fprintf(stderr, "%s (%ld bytes)\n", path, n);
        LLVMFuzzerTestOneInput(buf, (size_t)n);
        free(buf);
        ++files;
    }
    closedir(d);
    printf("%u inputs replayed, every invariant held\n", files);
    return files > 0 ? 0 : 1;
}
