/* vae.c — the integer stage-1 VAE (the integer twin of ref/vae.c).
 *
 * The same arch layer lists are walked op by op.  Number formats
 * (doc/fixed-point.md "The VAE in integers"): activations are s16 (channels,
 * time), symmetric, one scale per tensor chosen by the quantiser
 * (ref/quantize.c) from calibration ranges; weights w8 per output channel;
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

/* ---- the s16 kernels of the VAE ------------------------------------------ */

/* out (Cout, Tout) = clamp(mbqm64(bias[o] + sum_{i,k} w[o,i,k] x[i, t*stride - pad + k*dil],
 * mult[o], shift[o]), act_min, act_max) with out-of-range taps 0 (zp 0 = real 0).
 * inp (Cin, T) s16; one of out16 / out32 (the other NULL); |acc| < Cin*K*2^22
 * (exact in int64).  Plain loops: the reference form of the kernel. */
static void conv1d_s16(int16_t *out16, int32_t *out32, const int16_t *inp, const fxq_conv *c, int Cin, int T,
                       int Cout, int K, int stride, int pad, int dil)
{
    const int Tout = fx_conv1d_out_len(T, K, stride, pad, dil);
    for (int o = 0; o < Cout; o++) {
        const int8_t *wo = c->w + (size_t)o * Cin * K; // (Cin, K)
        for (int t = 0; t < Tout; t++) {
            int64_t acc = c->bias[o];
            const int t0 = t * stride - pad;
            for (int i = 0; i < Cin; i++) {
                const int16_t *x = inp + (size_t)i * T;
                const int8_t *w = wo + (size_t)i * K;
                int32_t part = 0; // K * 2^22 < 2^31 for K <= 256
                for (int k = 0; k < K; k++) {
                    const int ti = t0 + k * dil;
                    if (ti >= 0 && ti < T) part += (int32_t)x[ti] * (int32_t)w[k];
                }
                acc += part;
            }
            const int32_t v = clamp_s32(mbqm64(acc, c->mult[o], (int)c->shift[o]), c->act_min, c->act_max);
            if (out16)
                out16[(size_t)o * Tout + t] = (int16_t)v;
            else
                out32[(size_t)o * Tout + t] = v;
        }
    }
}

/* In place allowed: ReLU max(x, 0), or LeakyReLU x < 0 -> mbqm(x, 0.01) (same scale). */
static void act_s16(int16_t *out, const int16_t *inp, size_t n, const fxq_act *a)
{
    for (size_t i = 0; i < n; i++) {
        const int32_t v = inp[i];
        out[i] = (int16_t)(v >= 0 ? v : a->leaky ? mbqm(v, a->m_neg, (int)a->e_neg) : 0);
    }
}

/* out (C, 2T) = nearest-neighbour x2 of inp (C, T) */
static void upsample2_s16(int16_t *out, const int16_t *inp, int C, int T)
{
    for (int c = 0; c < C; c++)
        for (int t = 0; t < T; t++) out[(size_t)c * 2 * T + 2 * t] = out[(size_t)c * 2 * T + 2 * t + 1] =
                                        inp[(size_t)c * T + t];
}

/* ---- arena ----------------------------------------------------------------- */

static size_t up16(size_t n) { return (n + 15) / 16 * 16; }
static void grow(size_t *a, size_t b)
{
    if (b > *a) *a = b;
}

/* Largest C*T through ls[0..n) from (C, T). */
static void walk(const fxq_layer *ls, int n, int *C, int *T, size_t *act)
{
    for (int i = 0; i < n; i++) {
        const mola_op *o = &ls[i].op;
        if (o->kind == MOLA_OP_CONV1D) {
            *T = fx_conv1d_out_len(*T, o->kernel, o->stride, o->pad, o->dilation);
            *C = o->out_ch;
        } else if (o->kind == MOLA_OP_UPSAMPLE) {
            *T *= 2;
        }
        grow(act, (size_t)*C * (size_t)*T);
    }
}

static size_t dec_act(const fxq_model *m, int L)
{
    size_t act = (size_t)m->cfg.latent_dim * L;
    int C = m->cfg.latent_dim, T = L;
    walk(m->dec, m->n_dec, &C, &T, &act);
    return act;
}

static size_t enc_act(const fxq_model *m, int T)
{
    size_t act = (size_t)mola_enc_in_channels(&m->cfg) * T;
    int C = mola_enc_in_channels(&m->cfg);
    walk(m->enc, m->n_enc, &C, &T, &act);
    return act;
}

size_t fxq_decode_arena_size(const fxq_model *m, int L) { return 3 * up16(dec_act(m, L) * sizeof(int16_t)); }
size_t fxq_encode_arena_size(const fxq_model *m, int T) { return 3 * up16(enc_act(m, T) * sizeof(int16_t)); }

int fxq_has_encoder(const fxq_model *m) { return (m->parts & MOLA_PART_VAE) != 0 && m->n_enc > 0; }

typedef struct {
    int16_t *cur, *t1, *t2;
} bufs;

static void carve(bufs *b, void *arena, size_t act)
{
    uint8_t *p = arena;
    const size_t a = up16(act * sizeof(int16_t));
    b->cur = (int16_t *)(void *)p;
    b->t1 = (int16_t *)(void *)(p + a);
    b->t2 = (int16_t *)(void *)(p + 2 * a);
}

static void swap(int16_t **a, int16_t **b)
{
    int16_t *t = *a;
    *a = *b;
    *b = t;
}

/* Run layers[0..n) on b->cur (C, T) s16; the result is in b->cur again
 * (ref/vae.c run_layers, op for op). */
static void run_layers(const fxq_layer *ls, int n, bufs *b, int *C, int *T)
{
    for (int i = 0; i < n; i++) {
        const mola_op *o = &ls[i].op;
        const fxq_layer *l = &ls[i];
        size_t nel = (size_t)*C * (size_t)*T;
        switch (o->kind) {
        case MOLA_OP_CONV1D: {
            int To = fx_conv1d_out_len(*T, o->kernel, o->stride, o->pad, o->dilation);
            /* t1 (out_ch, To) = conv1d(cur (in_ch, T)) */
            conv1d_s16(b->t1, NULL, b->cur, &l->conv, o->in_ch, *T, o->out_ch, o->kernel, o->stride, o->pad,
                       o->dilation);
            swap(&b->cur, &b->t1);
            *C = o->out_ch;
            *T = To;
            break;
        }
        case MOLA_OP_ACT:
            act_s16(b->cur, b->cur, nel, &l->act);
            break;
        case MOLA_OP_RESBLOCK:
            /* y = x + conv2(act(conv1(act(x)))) (spec ResConv1DBlock) */
            act_s16(b->t1, b->cur, nel, &l->act);                                            /* t1 (C, T) */
            conv1d_s16(b->t2, NULL, b->t1, &l->conv, *C, *T, *C, 3, 1, o->pad, o->dilation); /* t2 (C, T) */
            act_s16(b->t2, b->t2, nel, &l->act2);
            conv1d_s16(b->t1, NULL, b->t2, &l->conv2, *C, *T, *C, 1, 1, 0, 1); /* t1 (C, T) */
            add_s16(b->cur, b->cur, b->t1, nel, l->add.a_m, l->add.a_e, l->add.b_m, l->add.b_e, 15, l->add.out_m,
                    l->add.out_e, -32768, 32767);
            break;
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
    carve(&b, arena, dec_act(m, L));
    /* latent Q16 -> s16 at the decoder's input scale: cur (Z, L) */
    int C = c->latent_dim, T = L;
    for (size_t i = 0; i < (size_t)C * L; i++) b.cur[i] = sat_s16(mbqm(latent_q16[i], m->dec_in_m, m->dec_in_e));
    run_layers(m->dec, m->n_dec, &b, &C, &T);
    /* the last conv: per-channel output scales, written as t1 (C_out, T) in the
     * largest buffer?  No: its output (n_feats + 1, 4L) can exceed the inner
     * tensors, so each output channel goes straight into motion (T, C). */
    const fxq_layer *l = &m->dec_out.l;
    const mola_op *o = &l->op;
    const int Cm = o->out_ch, To = fx_conv1d_out_len(T, o->kernel, o->stride, o->pad, o->dilation);
    for (int ch = 0; ch < Cm; ch++) {
        fxq_conv one = l->conv; /* one output channel at a time: (1, To) into t1 */
        one.w = l->conv.w + (size_t)ch * C * o->kernel;
        one.bias = l->conv.bias + ch;
        one.mult = l->conv.mult + ch;
        one.shift = l->conv.shift + ch;
        conv1d_s16(b.t1, NULL, b.cur, &one, C, T, 1, o->kernel, o->stride, o->pad, o->dilation);
        for (int t = 0; t < To; t++) motion[(size_t)t * Cm + ch] = b.t1[t];
    }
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
    carve(&b, arena, enc_act(m, T));
    /* the encoder's channels of the (T, Cm) motion, transposed: cur (Cin, T) */
    int Cin = mola_enc_in_channels(c), Cm = mola_motion_channels(c);
    for (int i = 0; i < Cin; i++) {
        int ch = mola_enc_channel(c, i);
        for (int t = 0; t < T; t++) b.cur[(size_t)i * T + t] = motion[(size_t)t * Cm + ch];
    }
    int C = Cin, Tc = T;
    run_layers(m->enc, m->n_enc, &b, &C, &Tc); /* cur (width, T/4) */
    /* the two heads read the same trunk output: mu, logvar (Z, Lz) Q16 */
    const mola_op *o = &m->enc_mu.l.op;
    conv1d_s16(NULL, mu_q16, b.cur, &m->enc_mu.l.conv, C, Tc, o->out_ch, o->kernel, o->stride, o->pad,
               o->dilation);
    if (logvar_q16) {
        o = &m->enc_logvar.l.op;
        conv1d_s16(NULL, logvar_q16, b.cur, &m->enc_logvar.l.conv, C, Tc, o->out_ch, o->kernel, o->stride, o->pad,
                   o->dilation);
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
        if (motion[(size_t)t * C + C - 1] <= m->flag_end_q) {
            idx = t;
            break;
        }
    if (idx < c->min_frames) idx = c->min_frames;
    if (idx > T) idx = T;
    return idx;
}
