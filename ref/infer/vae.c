/* vae.c — the stage-1 conv1d VAE of MoLA v2 (doc/model.md "Stage 1").
 *
 * The encoder and the decoder are the layer lists of arch/mola_arch.h, run
 * by the float engine's one layer walker (convnet.h, forward only);
 * nothing about the architecture is repeated here.  Activations are
 * (channels, time) as in PyTorch's (B, C, T); the motion files are (T, C), so
 * the entry points transpose on the way in and out.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "convnet.h"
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

/* Shapes through ops[0..n) (arch's mola_op_out_shape): (C, T) in, (C, T) out. */
static void walk_sizes(const mola_op *ops, int n, int *C, int *T, ws_size *s)
{
    for (int i = 0; i < n; i++) {
        const mola_op *o = &ops[i];
        if (o->kind == MOLA_OP_CONV1D || o->kind == MOLA_OP_SANCONV)
            grow(&s->scratch, conv1d_buffer_size(o->in_ch, 1, *T, o->kernel, o->stride, o->pad, o->dilation));
        if (o->kind == MOLA_OP_RESBLOCK) {
            grow(&s->scratch, conv1d_buffer_size(o->in_ch, 1, *T, 3, 1, o->pad, o->dilation));
            grow(&s->scratch, conv1d_buffer_size(o->in_ch, 1, *T, 1, 1, 0, 1));
        }
        mola_op_out_shape(o, C, T);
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

/* ---- entry points ----------------------------------------------------------- */

int mola_vae_encode(const mola_model *m, float *mu, float *logvar, const float *motion, int T)
{
    const mola_config *c = &m->cfg;
    int f = mola_latent_factor(c);
    if (T < f || T > MOLA_MAX_MOTION_FRAMES) {
        mola_error("motion length %d out of range [%d, %d]", T, f, MOLA_MAX_MOTION_FRAMES);
        return -1;
    }
    int Cin = mola_enc_in_channels(c), Cm = mola_motion_channels(c);
    cn_layer layers[MOLA_MAX_OPS];
    convnet cn;
    cn_layers_of(layers, m->enc, m->n_enc);
    if (convnet_init_forward(&cn, layers, m->n_enc, Cin, 1, T)) return -1;
    /* Encoder input (doc/model.md "Encoder input"): the selected channels of the
     * (T, n_feats + 1) motion, transposed: x[0] (Cin, T). */
    for (int i = 0; i < Cin; i++) {
        int ch = mola_enc_channel(c, i);
        for (int t = 0; t < T; t++) cn.x[0][(size_t)i * T + t] = motion[(size_t)t * Cm + ch];
    }
    const float *h = convnet_forward(&cn, cn.x[0], 1, T); /* (width, T/4) */
    const int C = cn.C[cn.n], Tc = cn.T[cn.n];
    /* the two heads read the same trunk output: mu, logvar (Z, Lz); their
     * scratch is the trunk's last conv's (the same k3 conv of width inputs) */
    const mola_op *o = &m->enc_mu.op;
    if (conv1d_buffer_size(C, 1, Tc, o->kernel, o->stride, o->pad, o->dilation) > cn.scratch_floats) {
        mola_error("encoder: the heads need more scratch than the trunk (a layer list this walker does not expect)");
        convnet_free(&cn);
        return -1;
    }
    conv1d(mu, h, m->enc_mu.w, m->enc_mu.b, C, 1, Tc, o->out_ch, o->kernel, o->stride, o->pad, o->dilation, cn.scratch);
    if (logvar) {
        o = &m->enc_logvar.op;
        conv1d(logvar, h, m->enc_logvar.w, m->enc_logvar.b, C, 1, Tc, o->out_ch, o->kernel, o->stride, o->pad,
               o->dilation, cn.scratch);
    }
    convnet_free(&cn);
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
    cn_layer layers[MOLA_MAX_OPS];
    convnet cn;
    cn_layers_of(layers, m->dec, m->n_dec);
    if (convnet_init_forward(&cn, layers, m->n_dec, c->latent_dim, 1, L)) return -1;
    const float *y = convnet_forward(&cn, latent, 1, L); /* (n_feats + 1, 4L) */
    const int C = cn.C[cn.n], T = cn.T[cn.n];
    /* transpose to the motion layout (T, C) */
    for (int ch = 0; ch < C; ch++)
        for (int t = 0; t < T; t++) motion[(size_t)t * C + ch] = y[(size_t)ch * T + t];
    if (sigmoid_flag)
        for (int t = 0; t < T; t++) {
            float *x = &motion[(size_t)t * C + C - 1];
            sigmoid(x, x, 1);
        }
    convnet_free(&cn);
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
