/* vae.c — the integer stage-1 VAE (the integer twin of ref/infer/vae.c).
 *
 * The same arch layer lists are walked op by op.  Number formats
 * (doc/fixed-point.md "The integer VAE"): activations are s16 (channels,
 * time), symmetric, one scale per tensor chosen by the quantiser
 * (quant/quantize.c) from calibration ranges; weights w8 per output channel;
 * accumulators int64 and the double-rounding requantisation mbqm64.  Why s16
 * and not s8: a decoder pass has about 35 requantisation points; at s8 each
 * costs ~36 dB of SQNR and together they gave 16.6 dB on the small model,
 * at s16 the activations cost nothing measurable and the w8 weights set the
 * figure.  The encoder heads write Q16 latents directly, and the decoder's
 * last conv has per-channel output scales (free with the per-channel
 * multipliers), which keeps the 264 motion channels, whose ranges differ by
 * 100x, at full resolution.
 * No allocation: the caller's arena holds three activation buffers
 * (fxq_*_arena_size).
 */
#include <string.h>

#include "fixed_kernels.h"
#include "model.h"
#include "requant.h"

/* ---- the layers as kernel parameters (fixed_kernels.h) ----------------------------- */

int fxq_act_kind(const fxq_act *a) { return !a ? FX_ACT_NONE : a->leaky ? FX_ACT_LEAKY : FX_ACT_RELU; }

fx_conv1d_params fxq_conv_params(const fxq_conv *c, int K, int stride, int pad, int dil, const fxq_act *a)
{
    fx_conv1d_params p;
    memset(&p, 0, sizeof p);
    p.w = c->w;
    p.bias = c->bias;
    p.mult = c->mult;
    p.shift = c->shift;
    p.act_min = c->act_min;
    p.act_max = c->act_max;
    p.K = K;
    p.stride = stride;
    p.pad = pad;
    p.dilation = dil;
    p.act = fxq_act_kind(a);
    p.leaky_m = a ? a->m_neg : 0;
    p.leaky_e = a ? a->e_neg : 0;
    return p;
}

/* The activation fused on the output of conv layer i: the ACT op that follows it, or NULL. */
const fxq_act *fxq_fused_act(const fxq_layer *ls, int n, int i)
{
    return i + 1 < n && ls[i + 1].op.kind == MOLA_OP_ACT ? &ls[i + 1].act : NULL;
}

/* ---- arena ----------------------------------------------------------------- */

static size_t up16(size_t n) { return (n + 15) / 16 * 16; }
static void grow(size_t *a, size_t b)
{
    if (b > *a) *a = b;
}

/* The scratch conv1d_s16 asks for one conv of the model (no activation: the size does not
 * depend on it). */
static size_t conv_scratch(const fxq_conv *c, int Cin, int T, int Cout, int K, int stride, int pad, int dil)
{
    const fx_conv1d_params p = fxq_conv_params(c, K, stride, pad, dil, NULL);
    return conv1d_s16_buffer_size(Cin, T, Cout, &p);
}

/* Largest C*T and conv scratch through ls[0..n) from (C, T). */
static void walk(const fxq_layer *ls, int n, int *C, int *T, size_t *act, size_t *scr)
{
    for (int i = 0; i < n; i++) {
        const mola_op *o = &ls[i].op;
        if (o->kind == MOLA_OP_CONV1D) {
            grow(scr, conv_scratch(&ls[i].conv, o->in_ch, *T, o->out_ch, o->kernel, o->stride, o->pad, o->dilation));
            *T = fx_conv1d_out_len(*T, o->kernel, o->stride, o->pad, o->dilation);
            *C = o->out_ch;
        } else if (o->kind == MOLA_OP_RESBLOCK) {
            grow(scr, conv_scratch(&ls[i].conv, *C, *T, *C, 3, 1, o->pad, o->dilation));
            grow(scr, conv_scratch(&ls[i].conv2, *C, *T, *C, 1, 1, 0, 1));
        } else if (o->kind == MOLA_OP_UPSAMPLE) {
            *T *= 2;
        }
        grow(act, (size_t)*C * (size_t)*T);
    }
}

static size_t head_scratch(const fxq_head *h, int C, int T)
{
    const mola_op *o = &h->l.op;
    return conv_scratch(&h->l.conv, C, T, o->out_ch, o->kernel, o->stride, o->pad, o->dilation);
}

static size_t dec_act(const fxq_model *m, int L, size_t *scr)
{
    size_t act = (size_t)m->cfg.latent_dim * (size_t)L;
    int C = m->cfg.latent_dim, T = L;
    *scr = 0;
    walk(m->dec, m->n_dec, &C, &T, &act, scr);
    grow(scr, head_scratch(&m->dec_out, C, T));
    return act;
}

static size_t enc_act(const fxq_model *m, int T, size_t *scr)
{
    size_t act = (size_t)mola_enc_in_channels(&m->cfg) * (size_t)T;
    int C = mola_enc_in_channels(&m->cfg);
    *scr = 0;
    walk(m->enc, m->n_enc, &C, &T, &act, scr);
    grow(scr, head_scratch(&m->enc_mu, C, T));
    grow(scr, head_scratch(&m->enc_logvar, C, T));
    return act;
}

/* three activation buffers of the largest inner tensor, then the kernels' scratch */
size_t fxq_decode_arena_size(const fxq_model *m, int L)
{
    size_t scr;
    const size_t act = dec_act(m, L, &scr);
    return 3 * up16(act * sizeof(int16_t)) + up16(scr);
}
size_t fxq_encode_arena_size(const fxq_model *m, int T)
{
    size_t scr;
    const size_t act = enc_act(m, T, &scr);
    return 3 * up16(act * sizeof(int16_t)) + up16(scr);
}

int fxq_has_encoder(const fxq_model *m) { return (m->parts & MOLA_PART_VAE) != 0 && m->n_enc > 0; }

typedef struct {
    int16_t *cur, *t1, *t2;
    void *scratch;
} bufs;

static void carve(bufs *b, void *arena, size_t act)
{
    uint8_t *p = arena;
    const size_t a = up16(act * sizeof(int16_t));
    b->cur = (int16_t *)(void *)p;
    b->t1 = (int16_t *)(void *)(p + a);
    b->t2 = (int16_t *)(void *)(p + 2 * a);
    b->scratch = p + 3 * a;
}

static void swap(int16_t **a, int16_t **b)
{
    int16_t *t = *a;
    *a = *b;
    *b = t;
}

static void add(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fxq_add *q)
{
    const fx_add_params p = {q->a_m, q->a_e, q->b_m, q->b_e, 15, q->out_m, q->out_e, -32768, 32767};
    add_s16(out, a, b, n, &p);
}

/* Run layers[0..n) on b->cur (C, T) s16; the result is in b->cur again
 * (ref/infer/convnet.c convnet_forward at batch 1, op for op; an ACT that follows a conv runs fused on its output:
 * the same integers, one pass less). */
static void run_layers(const fxq_layer *ls, int n, bufs *b, int *C, int *T)
{
    for (int i = 0; i < n; i++) {
        const mola_op *o = &ls[i].op;
        const fxq_layer *l = &ls[i];
        size_t nel = (size_t)*C * (size_t)*T;
        switch (o->kind) {
        case MOLA_OP_CONV1D: {
            const fxq_act *a = fxq_fused_act(ls, n, i);
            const fx_conv1d_params p = fxq_conv_params(&l->conv, o->kernel, o->stride, o->pad, o->dilation, a);
            /* t1 (out_ch, To) = act(conv1d(cur (in_ch, T))) */
            conv1d_s16(b->t1, b->cur, &p, o->in_ch, *T, o->out_ch, b->scratch);
            swap(&b->cur, &b->t1);
            *C = o->out_ch;
            *T = fx_conv1d_out_len(*T, o->kernel, o->stride, o->pad, o->dilation);
            if (a) i++; /* the ACT ran fused */
            break;
        }
        case MOLA_OP_ACT:
            act_s16(b->cur, b->cur, nel, fxq_act_kind(&l->act), l->act.m_neg, l->act.e_neg);
            break;
        case MOLA_OP_RESBLOCK: {
            /* y = x + conv2(act2(conv1(act(x)))) (spec ResConv1DBlock), act2 fused on conv1 */
            const fx_conv1d_params p1 = fxq_conv_params(&l->conv, 3, 1, o->pad, o->dilation, &l->act2);
            const fx_conv1d_params p2 = fxq_conv_params(&l->conv2, 1, 1, 0, 1, NULL);
            act_s16(b->t1, b->cur, nel, fxq_act_kind(&l->act), l->act.m_neg, l->act.e_neg); /* t1 (C, T) */
            conv1d_s16(b->t2, b->t1, &p1, *C, *T, *C, b->scratch);                          /* t2 (C, T) */
            conv1d_s16(b->t1, b->t2, &p2, *C, *T, *C, b->scratch);                          /* t1 (C, T) */
            add(b->cur, b->cur, b->t1, nel, &l->add);
            break;
        }
        case MOLA_OP_UPSAMPLE:
            upsample2_s16(b->t1, b->cur, *C, *T); /* t1 (C, 2T) */
            swap(&b->cur, &b->t1);
            *T *= 2;
            break;
        case MOLA_OP_SANCONV:
            break;
        }
    }
}

/* ---- entry points ------------------------------------------------------------ */

int fxq_vae_decode(const fxq_model *m, int16_t *motion, const int32_t *latent_q16, int L, void *arena,
                   size_t arena_bytes)
{
    const mola_config *c = &m->cfg;
    if (L < 1 || L > 4096 || !arena || ((uintptr_t)arena % 16) != 0) return -1;
    if (arena_bytes < fxq_decode_arena_size(m, L)) return -1;
    bufs b;
    size_t scr;
    carve(&b, arena, dec_act(m, L, &scr));
    /* latent Q16 -> s16 at the decoder's input scale: cur (Z, L) */
    int C = c->latent_dim, T = L;
    requantize_s16(b.cur, latent_q16, (size_t)C * (size_t)L, m->dec_in_m, m->dec_in_e, -32768, 32767);
    run_layers(m->dec, m->n_dec, &b, &C, &T);
    /* the last conv, per-channel output scales: its (C_out, 4L) output, which can exceed the
     * inner tensors, goes straight into motion (4L, C_out) through the output strides */
    const fxq_layer *l = &m->dec_out.l;
    const mola_op *o = &l->op;
    fx_conv1d_params p = fxq_conv_params(&l->conv, o->kernel, o->stride, o->pad, o->dilation, NULL);
    p.out_cs = 1;
    p.out_ts = o->out_ch;
    conv1d_s16(motion, b.cur, &p, C, T, o->out_ch, b.scratch);
    return 0;
}

int fxq_vae_encode(const fxq_model *m, int32_t *mu_q16, int32_t *logvar_q16, const int16_t *motion, int T,
                   void *arena, size_t arena_bytes)
{
    const mola_config *c = &m->cfg;
    int f = mola_latent_factor(c);
    if (!fxq_has_encoder(m)) return -1; /* an encoder-less (--no-encoder) image */
    if (T < f || T > 16384 || !arena || ((uintptr_t)arena % 16) != 0) return -1;
    if (arena_bytes < fxq_encode_arena_size(m, T)) return -1;
    bufs b;
    size_t scr;
    carve(&b, arena, enc_act(m, T, &scr));
    /* the encoder's channels of the (T, Cm) motion, transposed: cur (Cin, T) */
    int Cin = mola_enc_in_channels(c), Cm = mola_motion_channels(c);
    for (int i = 0; i < Cin; i++) {
        int ch = mola_enc_channel(c, i);
        for (int t = 0; t < T; t++) b.cur[(size_t)i * (size_t)T + (size_t)t] = motion[(size_t)t * (size_t)Cm + (size_t)ch];
    }
    int C = Cin, Tc = T;
    run_layers(m->enc, m->n_enc, &b, &C, &Tc); /* cur (width, T/4) */
    /* the two heads read the same trunk output: mu, logvar (Z, Lz) Q16 */
    const mola_op *o = &m->enc_mu.l.op;
    fx_conv1d_params p = fxq_conv_params(&m->enc_mu.l.conv, o->kernel, o->stride, o->pad, o->dilation, NULL);
    conv1d_s16_s32(mu_q16, b.cur, &p, C, Tc, o->out_ch, b.scratch);
    if (logvar_q16) {
        o = &m->enc_logvar.l.op;
        p = fxq_conv_params(&m->enc_logvar.l.conv, o->kernel, o->stride, o->pad, o->dilation, NULL);
        conv1d_s16_s32(logvar_q16, b.cur, &p, C, Tc, o->out_ch, b.scratch);
    }
    return 0;
}

int fxq_flag_length(const fxq_model *m, const int16_t *motion, int T)
{
    const mola_config *c = &m->cfg;
    int C = mola_motion_channels(c), idx = T - 1;
    /* forward_decoder_clip: the first frame whose flag is not above the threshold
     * (flag_end_q: the quantiser turned the config's sigmoid threshold into a raw q) */
    for (int t = 0; t < T; t++)
        if (motion[(size_t)t * (size_t)C + (size_t)C - 1] <= m->flag_end_q) {
            idx = t;
            break;
        }
    if (idx < c->min_frames) idx = c->min_frames;
    if (idx > T) idx = T;
    return idx;
}
