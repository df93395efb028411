/* fuzz_tokenizer.c — libFuzzer target for the shared caption tokenizer (arch/mola_text.c) on
 * arbitrary bytes (NUL included: the tokenizer stops at the first NUL or the end).
 * Properties checked beyond "no crash, no out-of-bounds read, no UB" (ASan/UBSan):
 *  - the same tokens as the float reference's previous tokenizer (tests/text_tokenize_v0.h)
 *    and as ref/text/text.c text_tokenize, for a max_tokens taken from the first byte;
 *  - every token word is 1..47 lower-case ASCII letters, tag < MOLA_TAG_N, pos < 15, and the
 *    POS class is mola_text_pos_class(word, tag); the word count is >= the tokens written;
 *  - the encoder sequence (mola_text_caption_ids, L = 22) is sos, ids, eos, unk padding.
 * fuzz-sources: ref/io/util.c ref/text/text.c arch/mola_text.c */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../text_tokenize_v0.h"
#include "mola_text.h"
#include "text.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const char vocab[] = "unk\0sos\0eos\0a\0person\0walk\0forward\0turn\0left\0";
    int max = size ? data[0] % 70 : 0;
    char *s = malloc(size + 1);
    if (!s) return 0;
    memcpy(s, data, size);
    s[size] = 0;
    text_token a[70], b[70];
    mola_text_token c[70];
    long words = -1;
    int na = v0_tokenize(a, max, s), nb = text_tokenize(b, max, s);
    int nc = mola_text_tokenize(c, max, (const char *)data, size, &words);
    if (na != nb || na != nc || nc > max || words < nc) abort();
    for (int i = 0; i < nc; i++) {
        size_t n = strnlen(c[i].word, sizeof c[i].word);
        if (n == 0 || n >= sizeof c[i].word) abort();
        for (size_t k = 0; k < n; k++)
            if (c[i].word[k] < 'a' || c[i].word[k] > 'z') abort();
        if (c[i].tag >= MOLA_TAG_N || c[i].pos >= MOLA_POS_N_CLASSES) abort();
        if (c[i].pos != mola_text_pos_class(c[i].word, c[i].tag)) abort();
        if (strcmp(a[i].word, c[i].word) || strcmp(a[i].tag, mola_text_tag_name(c[i].tag)) || a[i].pos != c[i].pos)
            abort();
        if (strcmp(b[i].word, c[i].word) || strcmp(b[i].tag, a[i].tag) || b[i].pos != a[i].pos) abort();
    }
    int32_t ids[22], pos[22];
    int nu = -1, len = mola_text_caption_ids(ids, pos, 22, (const char *)data, size, vocab, sizeof vocab, &nu, NULL);
    if (len < 2 || len > 22 || ids[0] != 1 || ids[len - 1] != 2 || nu < 0 || nu > len - 2) abort();
    for (int i = 0; i < 22; i++) {
        if (ids[i] < 0 || ids[i] > 8 || pos[i] < 0 || pos[i] >= MOLA_POS_N_CLASSES) abort();
        if (i >= len && (ids[i] != 0 || pos[i] != MOLA_POS_OTHER)) abort();
    }
    (void)v0_pos_name, (void)v0_pos_of_tag, (void)v0_pos_class, (void)v0_lemma, (void)v0_word_known;
    free(s);
    return 0;
}
