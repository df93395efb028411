/* fuzz_vocab.c — libFuzzer target for vocabulary files, vocab_load (ref/text/text.c):
 * "word count" a line, unk/sos/eos first.  The input is written to a private
 * temporary file (vocab_load takes a path).
 * Properties checked beyond "no crash, no leak, no UB" (ASan/UBSan):
 *  - a rejection records a one-line message naming the file and leaves an
 *    empty vocabulary;
 *  - an accepted vocabulary holds the three specials at ids 0..2, finds every
 *    word at its own id, and survives vocab_save + vocab_load unchanged.
 * fuzz-sources: ref/io/util.c ref/text/text.c arch/mola_text.c */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "text/text.h"
#include "io/util.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char path[64], path2[64];

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!path[0]) {
        snprintf(path, sizeof path, "/tmp/fuzz_vocab-%ld.txt", (long)getpid());
        snprintf(path2, sizeof path2, "/tmp/fuzz_vocab-%ld-again.txt", (long)getpid());
    }
    FILE *f = fopen(path, "wb");
    if (!f) abort();
    if (size && fwrite(data, 1, size, f) != size) abort();
    if (fclose(f)) abort();
    text_vocab v, back;
    mola_clear_error();
    if (vocab_load(&v, path) != 0) {
        if (!strstr(mola_last_error(), path) || strchr(mola_last_error(), '\n')) abort();
        if (v.n || v.words) abort();
        return 0;
    }
    if (v.n < 3 || strcmp(v.words[VOCAB_UNK], "unk") || strcmp(v.words[VOCAB_SOS], "sos") ||
        strcmp(v.words[VOCAB_EOS], "eos"))
        abort();
    for (int i = 0; i < v.n; i++)
        if (vocab_find(&v, v.words[i]) != i || v.counts[i] < 0) abort();
    if (vocab_save(&v, path2) != 0) abort();
    if (vocab_load(&back, path2) != 0) abort();
    if (back.n != v.n) abort();
    for (int i = 0; i < v.n; i++)
        if (strcmp(back.words[i], v.words[i]) || back.counts[i] != v.counts[i]) abort();
    vocab_free(&back);
    vocab_free(&v);
    return 0;
}
