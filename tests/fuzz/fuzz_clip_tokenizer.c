/* fuzz_clip_tokenizer.c — libFuzzer target for ref/text/clip_tokenizer.c: the
 * cleaning (html.unescape, whitespace, str.lower), the split pattern, BPE and
 * the framing of clip.tokenize, and the merges parser.
 * The first byte picks the mode: even, the rest is a caption tokenized with
 * the real merges (vectors/ref/clip/tokenizer.safetensors, read once; run
 * from the repository root); odd, the rest is a merges text, and a fixed
 * caption is tokenized with it.
 * Properties beyond "no crash, no leak, no UB":
 *  - a rejection records a message naming the input;
 *  - an accepted caption gives [sot, ids..., eot, 0...]: every id below sot,
 *    eot right after the kept ids, zeros after it.
 * fuzz-sources: ref/io/util.c ref/io/npy.c ref/io/json.c ref/io/safetensors.c ref/text/clip_tokenizer.c ref/text/clip_unicode.c ref/text/clip_entities.c arch/mola_arch.c */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "text/clip.h"
#include "io/io.h"
#include "io/util.h"

static clip_tokenizer real;
static int have_real;

static void load_real(void)
{
    static int tried;
    if (tried) return;
    tried = 1;
    uint8_t *buf;
    size_t n;
    safetensors st;
    if (mola_read_file("vectors/ref/clip/tokenizer.safetensors", (size_t)1 << 24, &buf, &n)) abort();
    if (st_parse(&st, buf, n, "tokenizer.safetensors")) abort();
    const st_tensor *m = st_find(&st, "tokenizer.bpe_merges");
    if (!m || clip_tokenizer_init(&real, m->data, m->nbytes, "merges")) abort();
    have_real = 1;
    st_close(&st);
    free(buf);
}

static void check_frame(const clip_tokenizer *t, const int32_t *ids, int ctx, int k)
{
    if (ids[0] != t->sot) abort();
    const int kept = k < ctx - 2 ? k : ctx - 2;
    if (ids[1 + kept] != t->eot) abort();
    for (int j = 1; j <= kept; j++)
        if (ids[j] < 0 || ids[j] > t->eot) abort();
    for (int j = 2 + kept; j < ctx; j++)
        if (ids[j] != 0) abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size == 0) return 0;
    int32_t ids[77];
    mola_clear_error();
    if (!(data[0] & 1)) {
        load_real();
        const int k = clip_tokenize(&real, ids, 77, (const char *)data + 1, size - 1, "fuzz caption");
        if (k < 0) {
            if (!strstr(mola_last_error(), "fuzz caption")) abort();
            return 0;
        }
        check_frame(&real, ids, 77, k);
        return 0;
    }
    clip_tokenizer t;
    if (clip_tokenizer_init(&t, data + 1, size - 1, "fuzz merges")) {
        if (!strstr(mola_last_error(), "fuzz merges")) abort();
        return 0;
    }
    static const char cap[] = "a person's walking &amp; TURNS \xc3\x89 3 times";
    const int k = clip_tokenize(&t, ids, 77, cap, sizeof cap - 1, "caption");
    if (k < 0) abort();
    check_frame(&t, ids, 77, k);
    clip_tokenizer_free(&t);
    return 0;
}
