/* textenc.c — the built-in text encoder in integers (fixed/model.h "the integer
 * text encoder"; the float twin: ref/text/evaluator.c evaluator_text_forward with
 * ref/text/gru.c gru_bi_forward and head_forward; doc/fixed-point.md "The integer
 * text encoder").  Tokens in (word ids and POS classes: ref/text/textenc.c
 * textenc_sequence, or the device's tokenizer), text_emb Q16 out.  C99, no
 * allocation: every buffer is in the caller's arena. */
#include <string.h>

#include "fixed_kernels.h"
#include "model.h"
#include "requant.h"

static size_t al16(size_t n) { return (n + 15u) / 16u * 16u; }

static fx_linear_params lin(const fxq_linear *l, int32_t lo, int32_t hi)
{
    const fx_linear_params p = { l->w, l->bias, l->mult, l->shift, lo, hi };
    return p;
}

/* the arena: x (T, W), gi (T, 3H), h twice (H), cat (2H), l1 (H), ln (H) s16, then scratch */
static size_t scratch_size(const fxq_text *t, int D)
{
    const int T = t->max_tokens, W = t->word_dim, H = t->hidden;
    size_t s = gru_step_s16_buffer_size(H), k;
    if ((k = linear_s16_buffer_size(T, W, 3 * H)) > s) s = k;
    if ((k = linear_s16_buffer_size(1, 2 * H, H)) > s) s = k;
    if ((k = linear_s16_buffer_size(1, H, D)) > s) s = k;
    return s;
}

size_t fxq_text_arena_size(const fxq_model *m)
{
    if (!(m->parts & MOLA_Q8_PART_TEXT)) return 0;
    const fxq_text *t = &m->text;
    const size_t T = (size_t)t->max_tokens, W = (size_t)t->word_dim, H = (size_t)t->hidden;
    return al16(T * W * 2) + al16(T * 3 * H * 2) + 2 * al16(H * 2) + al16(2 * H * 2) + 2 * al16(H * 2) +
           al16(scratch_size(t, m->cfg.dit_dim));
}

/* A bounded byte loop, not strlen / strcmp: the library's symbol list (doc/porting.md)
 * stays as it is; the parser checked that every word ends inside the record. */
int fxq_text_word_index(const fxq_model *m, const char *word)
{
    if (!(m->parts & MOLA_Q8_PART_TEXT) || !word) return -1;
    const fxq_text *t = &m->text;
    size_t at = 0;
    for (int i = 0; i < t->vocab && at < t->words_bytes; i++) {
        size_t k = 0;
        while (at + k < t->words_bytes && t->words[at + k] != 0 && t->words[at + k] == word[k]) k++;
        if (at + k < t->words_bytes && t->words[at + k] == 0 && word[k] == 0) return i;
        while (at < t->words_bytes && t->words[at] != 0) at++;
        at++;
    }
    return -1;
}

int fxq_text_encode(const fxq_model *m, int32_t *text_q16, const int32_t *ids, const int32_t *pos, int n,
                    void *arena, size_t arena_bytes)
{
    if (!(m->parts & MOLA_Q8_PART_TEXT) || !arena || ((uintptr_t)arena % 16u) != 0) return -1;
    const fxq_text *t = &m->text;
    const int W = t->word_dim, H = t->hidden, D = m->cfg.dit_dim;
    if (n < 1 || n > t->max_tokens || arena_bytes < fxq_text_arena_size(m)) return -1;
    for (int i = 0; i < n; i++)
        if (ids[i] < 0 || ids[i] >= t->vocab || pos[i] < 0 || pos[i] >= t->pos_dim) return -1;
    const size_t T = (size_t)t->max_tokens;
    uint8_t *a = (uint8_t *)arena;
    int16_t *x = (int16_t *)(void *)a;                      // (n, W) s16 at S_x
    a += al16(T * (size_t)W * 2);
    int16_t *gi = (int16_t *)(void *)a;                     // (n, 3H) Q11
    a += al16(T * 3u * (size_t)H * 2);
    int16_t *h = (int16_t *)(void *)a, *hn;                 // (H) Q15
    a += al16((size_t)H * 2);
    hn = (int16_t *)(void *)a;                              // (H) Q15
    a += al16((size_t)H * 2);
    int16_t *cat = (int16_t *)(void *)a;                    // (2H) Q15: [h_fwd | h_bwd]
    a += al16((size_t)H * 4);
    int16_t *l1 = (int16_t *)(void *)a;                     // (H) s16
    a += al16((size_t)H * 2);
    int16_t *ln = (int16_t *)(void *)a;                     // (H) s16
    a += al16((size_t)H * 2);
    void *scratch = a;
    /* word vector + POS projection (pos_emb's bias folded into pos_tab): one scale */
    for (int i = 0; i < n; i++) {
        const int16_t *wv = t->word_tab + (size_t)ids[i] * (size_t)W, *pv = t->pos_tab + (size_t)pos[i] * (size_t)W;
        for (int k = 0; k < W; k++) x[(size_t)i * (size_t)W + (size_t)k] = sat_s16((int32_t)wv[k] + pv[k]);
    }
    for (int d = 0; d < 2; d++) {
        const fx_linear_params pi = lin(&t->gi[d], -32768, 32767);
        linear_s16(gi, x, &pi, n, W, 3 * H, scratch);
        const fx_gru_params g = { lin(&t->gh[d], -32768, 32767), t->sig_m, t->sig_e, t->tanh_m, t->tanh_e };
        memcpy(h, t->h0 + (size_t)d * (size_t)H, (size_t)H * sizeof(int16_t));
        for (int s = 0; s < n; s++) { /* ref/text/gru.c: the backward direction reads the tokens from the end */
            const int at = d == 0 ? s : n - 1 - s;
            gru_step_s16(hn, h, gi + (size_t)at * 3u * (size_t)H, &g, H, scratch);
            int16_t *tmp = h;
            h = hn;
            hn = tmp;
        }
        memcpy(cat + (size_t)d * (size_t)H, h, (size_t)H * sizeof(int16_t));
    }
    const fx_linear_params p1 = lin(&t->lin1, -32768, 32767);
    linear_s16(l1, cat, &p1, 1, 2 * H, H, scratch);
    const fx_layernorm_params lp = { t->ln.gamma, t->ln.beta, t->ln.eps_q, t->ln.mult, t->ln.shift };
    layernorm_s16(ln, l1, &lp, 1, H);
    act_s16(ln, ln, (size_t)H, FX_ACT_LEAKY, t->leaky_m, t->leaky_e);
    const fx_linear_params p2 = lin(&t->lin2, INT32_MIN, INT32_MAX);
    linear_s16_s32(text_q16, ln, &p2, 1, H, D, scratch);
    return 0;
}
