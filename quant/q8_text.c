/* q8_text.c (quant/) — `--text` on a .q8 model: the caption through the float side's
 * tokenizer and lemmatiser (ref/text/text.c text_tokenize) and the sequence rule of the
 * float encoder (ref/text/textenc.c textenc_sequence, with the .q8's own vocabulary),
 * then the integer text encoder (fixed/textenc.c fxq_text_encode): the embedding
 * the integer engine generates from (doc/fixed-point.md "The integer text encoder"). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "quantize.h"
#include "text/textenc.h"
#include "io/util.h"

int mola_q8_text_embed(const fxq_model *q, const char *model, const char *caption, int32_t *text_q16)
{
    if (!(q->parts & MOLA_Q8_PART_TEXT)) {
        mola_error("--text: %s carries no text encoder (quantised from a model without one, or with --no-text); "
                   "give --text-emb E.npy",
                   model);
        return -1;
    }
    const fxq_text *t = &q->text;
    /* an evaluator holding only what textenc_sequence reads: the vocabulary, max_tokens */
    evaluator ev;
    memset(&ev, 0, sizeof ev);
    ev.cfg.vocab = t->vocab;
    ev.cfg.max_tokens = t->max_tokens;
    ev.vocab_words = malloc(sizeof(char *) * (size_t)t->vocab);
    int32_t *ids = malloc(sizeof(int32_t) * 2 * (size_t)t->max_tokens);
    int *si = malloc(sizeof(int) * 2 * (size_t)t->max_tokens);
    const size_t asz = fxq_text_arena_size(q);
    void *arena = aligned_alloc(16, (asz + 15) / 16 * 16);
    int rc = -1;
    if (!ev.vocab_words || !ids || !si || !arena) {
        mola_error("out of memory");
        goto done;
    }
    for (int i = 0, at = 0; i < t->vocab; i++) {
        ev.vocab_words[i] = (char *)(uintptr_t)(t->words + at); /* read only: textenc_sequence compares */
        at += (int)strlen(t->words + at) + 1;
    }
    text_token tok[64];
    const int n = text_tokenize(tok, 64, caption);
    int n_unk, *sp = si + t->max_tokens;
    char unknown[512];
    const int len = textenc_sequence(si, sp, &ev, tok, n, &n_unk, unknown, sizeof unknown);
    if (n_unk && !mola_quiet)
        fprintf(stderr, "mola: warning: %d word%s not in the text encoder's vocabulary (read as unk): %s\n", n_unk,
                n_unk > 1 ? "s" : "", unknown);
    if (n > t->max_tokens - 2 && !mola_quiet)
        fprintf(stderr, "mola: warning: the caption has %d words; the text encoder reads the first %d\n", n,
                t->max_tokens - 2);
    for (int i = 0; i < len; i++) {
        ids[i] = si[i];
        ids[t->max_tokens + i] = sp[i];
    }
    if (fxq_text_encode(q, text_q16, ids, ids + t->max_tokens, len, arena, asz)) {
        mola_error("%s: the integer text encoder rejected the tokens", model);
        goto done;
    }
    rc = 0;
done:
    free(ev.vocab_words);
    free(ids);
    free(si);
    free(arena);
    return rc;
}

int mola_q8_text_embed_f(const fxq_model *q, const char *model, const char *caption, float **emb)
{
    const int D = q->cfg.dit_dim;
    int32_t *tq = malloc(sizeof(int32_t) * (size_t)D);
    *emb = mola_calloc((size_t)D, sizeof(float));
    if (!tq || !*emb) {
        free(tq);
        free(*emb);
        *emb = NULL;
        mola_error("out of memory");
        return -1;
    }
    if (mola_q8_text_embed(q, model, caption, tq)) {
        free(tq);
        free(*emb);
        *emb = NULL;
        return -1;
    }
    /* exact: |q| < 2^24, so the float boundary's mola_q16_of gives q back */
    for (int i = 0; i < D; i++) (*emb)[i] = (float)tq[i] / 65536.0f;
    free(tq);
    return 0;
}
