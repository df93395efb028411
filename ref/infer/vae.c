/* vae.c — the stage-1 conv1d VAE of MoLA v2 (spec mola-v2.md "Stage 1").
 *
 * The encoder and the decoder are the layer lists of arch/mola_arch.h walked
 * op by op; nothing about the architecture is repeated here.  Activations are
 * (channels, time) as in PyTorch's (B, C, T); the motion files are (T, C), so
 * the entry points transpose on the way in and out.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "kernels/kernels.h"
#include "model.h"
#include "io/util.h"

/* ---- workspace: walk a layer list to find the largest tensors ------------ */

typedef struct {
    size_t act;     /* floats of the largest activation (C * T) */
    size_t scratch; /* floats of the largest conv1d scratch */
} ws_size;

static void grow(size_t *a, size_t b)
{
    if (b > *a) *a = b;
}

/* Shapes through ops[0..n): (C, T) in, (C, T) out. */
static void walk_sizes(const mola_op *ops, int n, int *C, int *T, ws_size *s)
{
    for (int i = 0; i < n; i++) {
        const mola_op *o = &ops[i];
        switch (o->kind) {
        case MOLA_OP_CONV1D:
        case MOLA_OP_SANCONV: {
            grow(&s->scratch, conv1d_buffer_size(o->in_ch, *T, o->kernel, o->stride, o->pad, o->dilation));
            *T = conv1d_out_len(*T, o->kernel, o->stride, o->pad, o->dilation);
            *C = o->out_ch;
            break;
        }
        case MOLA_OP_RESBLOCK:
            grow(&s->scratch, conv1d_buffer_size(o->in_ch, *T, 3, 1, o->pad, o->dilation));
            grow(&s->scratch, conv1d_buffer_size(o->in_ch, *T, 1, 1, 0, 1));
            break;
        case MOLA_OP_UPSAMPLE:
            *T *= 2;
            break;
        case MOLA_OP_ACT:
            break;
        }
        grow(&s->act, (size_t)*C * (size_t)*T);
    }
}

static ws_size vae_sizes(const mola_config *c, int T, int decoder, int *Tout)
{
    mola_op ops[MOLA_MAX_OPS], mu, lv;
    ws_size s = { 0, 0 };
    int C;
    if (decoder) {
        int L = T / mola_latent_factor(c);
        C = c->latent_dim;
        T = L;
        grow(&s.act, (size_t)C * T);
        walk_sizes(ops, mola_arch_vae_decoder(c, ops), &C, &T, &s);
    } else {
        C = mola_enc_in_channels(c);
        grow(&s.act, (size_t)C * T);
        walk_sizes(ops, mola_arch_vae_encoder(c, ops), &C, &T, &s);
        mola_arch_vae_heads(c, &mu, &lv);
        int C2 = C, T2 = T;
        walk_sizes(&mu, 1, &C2, &T2, &s);
        T = T2;
    }
    if (Tout) *Tout = T;
    return s;
}

size_t mola_vae_ws_floats(const mola_config *c, int T, int decoder)
{
    ws_size s = vae_sizes(c, T, decoder, NULL);
    return 3 * s.act + s.scratch;
}

int mola_vae_latent_len(const mola_config *c, int T)
{
    int Tout;
    vae_sizes(c, T, 0, &Tout);
    return Tout;
}

/* ---- running a layer list ------------------------------------------------ */

static void act_inplace(float *x, size_t n, int act)
{
    if (act == MOLA_ACT_LEAKY)
        leaky_relu(x, x, n, 0.01f);
    else
        relu(x, x, n);
}

typedef struct {
    float *cur, *t1, *t2; /* three activation buffers of ws_size.act floats */
    float *scratch;
} bufs;

static void swap(float **a, float **b)
{
    float *t = *a;
    *a = *b;
    *b = t;
}

/* Run layers[0..n) on b->cur (C, T); the result is in b->cur (C, T) again. */
static void run_layers(const mola_layer *layers, int n, bufs *b, int *C, int *T)
{
    for (int i = 0; i < n; i++) {
        const mola_op *o = &layers[i].op;
        const mola_layer *l = &layers[i];
        size_t nel = (size_t)*C * (size_t)*T;
        switch (o->kind) {
        case MOLA_OP_CONV1D: {
            int To = conv1d_out_len(*T, o->kernel, o->stride, o->pad, o->dilation);
            /* t1 (out_ch, To) = conv1d(cur (in_ch, T)) */
            conv1d(b->t1, b->cur, l->w, l->b, o->in_ch, *T, o->out_ch, o->kernel, o->stride, o->pad, o->dilation,
                   b->scratch);
            swap(&b->cur, &b->t1);
            *C = o->out_ch;
            *T = To;
            break;
        }
        case MOLA_OP_ACT:
            act_inplace(b->cur, nel, o->act);
            break;
        case MOLA_OP_RESBLOCK:
            /* ResConv1DBlock (spec): y = x + conv2(act(conv1(act(x)))),
             * conv1 k3 dilation d padding d, conv2 k1; no normalisation. */
            if (o->act == MOLA_ACT_LEAKY) /* t1 (C, T) = act(x) */
                leaky_relu(b->t1, b->cur, nel, 0.01f);
            else
                relu(b->t1, b->cur, nel);
            conv1d(b->t2, b->t1, l->w, l->b, *C, *T, *C, 3, 1, o->pad, o->dilation, b->scratch); /* t2 (C, T) */
            act_inplace(b->t2, nel, o->act);
            conv1d(b->t1, b->t2, l->w2, l->b2, *C, *T, *C, 1, 1, 0, 1, b->scratch); /* t1 (C, T) */
            for (size_t k = 0; k < nel; k++) b->cur[k] += b->t1[k];
            break;
        case MOLA_OP_UPSAMPLE:
            upsample2(b->t1, b->cur, *C, *T); /* t1 (C, 2T) */
            swap(&b->cur, &b->t1);
            *T *= 2;
            break;
        case MOLA_OP_SANCONV:
            /* training only (the discriminator); never in the VAE lists */
            break;
        }
    }
}

static float *alloc_bufs(bufs *b, const ws_size *s)
{
    size_t a = (s->act + 15) / 16 * 16;
    float *mem = mola_calloc(3 * a + s->scratch + 16, sizeof(float));
    if (!mem) return NULL;
    b->cur = mem;
    b->t1 = mem + a;
    b->t2 = mem + 2 * a;
    b->scratch = mem + 3 * a;
    return mem;
}

/* ---- entry points ----------------------------------------------------------- */

int mola_vae_encode(const mola_model *m, float *mu, float *logvar, const float *motion, int T)
{
    const mola_config *c = &m->cfg;
    int f = mola_latent_factor(c);
    if (T < f || T > MOLA_MAX_MOTION_FRAMES) {
        mola_error("motion length %d out of range [%d, %d]", T, f, MOLA_MAX_MOTION_FRAMES);
        return -1;
    }
    int Lz;
    ws_size s = vae_sizes(c, T, 0, &Lz);
    bufs b;
    float *mem = alloc_bufs(&b, &s);
    if (!mem) return -1;
    /* Encoder input (spec "Encoder input"): the selected channels of the
     * (T, n_feats + 1) motion, transposed: cur (Cin, T). */
    int Cin = mola_enc_in_channels(c), Cm = mola_motion_channels(c);
    for (int i = 0; i < Cin; i++) {
        int ch = mola_enc_channel(c, i);
        for (int t = 0; t < T; t++) b.cur[(size_t)i * T + t] = motion[(size_t)t * Cm + ch];
    }
    int C = Cin, Tc = T;
    run_layers(m->enc, m->n_enc, &b, &C, &Tc); /* cur (width, T/4) */
    /* the two heads read the same trunk output: mu, logvar (Z, Lz) */
    const mola_op *o = &m->enc_mu.op;
    conv1d(mu, b.cur, m->enc_mu.w, m->enc_mu.b, C, Tc, o->out_ch, o->kernel, o->stride, o->pad, o->dilation, b.scratch);
    if (logvar) {
        o = &m->enc_logvar.op;
        conv1d(logvar, b.cur, m->enc_logvar.w, m->enc_logvar.b, C, Tc, o->out_ch, o->kernel, o->stride, o->pad,
               o->dilation, b.scratch);
    }
    free(mem);
    return 0;
}

void mola_vae_sample(float *z, const float *mu, const float *logvar, size_t n, mola_rng *rng, const float *noise)
{
    /* z = mu + exp(logvar)^0.5 * n (the official code takes exp, then pow 0.5) */
    for (size_t i = 0; i < n; i++) {
        float e = noise ? noise[i] : (float)mola_randn_q16(rng) / 65536.0f;
        z[i] = mu[i] + sqrtf(expf(logvar[i])) * e;
    }
}

int mola_vae_decode(const mola_model *m, float *motion, const float *latent, int L, int sigmoid_flag)
{
    const mola_config *c = &m->cfg;
    int f = mola_latent_factor(c);
    if (L < 1 || (long)L * f > MOLA_MAX_MOTION_FRAMES) {
        mola_error("latent length %d out of range [1, %d]", L, MOLA_MAX_MOTION_FRAMES / f);
        return -1;
    }
    ws_size s = vae_sizes(c, L * f, 1, NULL);
    bufs b;
    float *mem = alloc_bufs(&b, &s);
    if (!mem) return -1;
    int C = c->latent_dim, T = L;
    memcpy(b.cur, latent, sizeof(float) * (size_t)C * L); /* cur (Z, L) */
    run_layers(m->dec, m->n_dec, &b, &C, &T);            /* cur (n_feats + 1, 4L) */
    /* transpose to the motion layout (T, C) */
    for (int ch = 0; ch < C; ch++)
        for (int t = 0; t < T; t++) motion[(size_t)t * C + ch] = b.cur[(size_t)ch * T + t];
    if (sigmoid_flag)
        for (int t = 0; t < T; t++) {
            float *x = &motion[(size_t)t * C + C - 1];
            sigmoid(x, x, 1);
        }
    free(mem);
    return 0;
}

double mola_flag_threshold(const mola_config *c)
{
    return c->flag_threshold_x1000 ? c->flag_threshold_x1000 / 1000.0 : 0.999;
}

int mola_flag_length(const mola_config *c, const float *motion, int T)
{
    int C = mola_motion_channels(c), idx = T - 1;
    /* forward_decoder_clip: the first frame whose |flag| is not above the
     * threshold (the release's 0.999 unless the config says otherwise);
     * the last frame (T - 1) when every flag is above */
    const float thr = (float)mola_flag_threshold(c); /* equals x / 1000.0f for every allowed x */
    for (int t = 0; t < T; t++)
        if (!(fabsf(motion[(size_t)t * C + C - 1]) > thr)) {
            idx = t;
            break;
        }
    if (idx < c->min_frames) idx = c->min_frames;
    if (idx > T) idx = T; /* slicing [:idx] of T frames */
    return idx;
}
