/* kernels_impl.h — the pieces every variant of a kernel shares (internal to fixed/):
 * the requantisation epilogues, the fused activation, im2col and the chunked dot
 * product.  An ISA file (kernels_dsp.c, kernels_mve.c, kernels_x86.c) writes only its
 * multiply-accumulate loop and calls these for the rest, so its integers are the
 * _ref ones by construction outside that loop.  static inline, C99.
 */
#ifndef MOLA_FIXED_KERNELS_IMPL_H
#define MOLA_FIXED_KERNELS_IMPL_H

#include "fixed_kernels.h"

/* ---- epilogues: bias (saturating), requantise, clamp, activation ---------------- */

/* clamp(mbqm64(sat_add_s64(acc, bias[o]), mult[o], shift[o]), act_min, act_max) */
static inline int32_t fx_requant_out(int64_t acc, const int64_t *bias, const int32_t *mult, const int32_t *shift,
                                     int32_t act_min, int32_t act_max, int o)
{
    if (bias) acc = sat_add_s64(acc, bias[o]);
    return clamp_s32(mbqm64(acc, mult[o], (int)shift[o]), act_min, act_max);
}

static inline int32_t fx_linear_out(int64_t acc, const fx_linear_params *p, int o)
{
    return fx_requant_out(acc, p->bias, p->mult, p->shift, p->act_min, p->act_max, o);
}

/* The activation of fixed_kernels.h (fx_act_kind) on one value. */
static inline int32_t fx_act(int32_t v, int act, int32_t leaky_m, int32_t leaky_e)
{
    if (v >= 0 || act == FX_ACT_NONE) return v;
    return act == FX_ACT_LEAKY ? mbqm(v, leaky_m, (int)leaky_e) : 0;
}

static inline int32_t fx_conv_out(int64_t acc, const fx_conv1d_params *p, int o)
{
    const int32_t v = fx_requant_out(acc, p->bias, p->mult, p->shift, p->act_min, p->act_max, o);
    return fx_act(v, p->act, p->leaky_m, p->leaky_e);
}

/* The output strides of a conv: (o, t) at out[o * cs + t * ts]. */
static inline void fx_conv_strides(const fx_conv1d_params *p, int Tout, size_t *cs, size_t *ts)
{
    if (p->out_cs == 0 && p->out_ts == 0) {
        *cs = (size_t)Tout;
        *ts = 1;
    } else {
        *cs = (size_t)p->out_cs;
        *ts = (size_t)p->out_ts;
    }
}

/* ---- the multiply-accumulate core ---------------------------------------------- */

/* sum_i x[i] w[i] (n >= 0): int32 partial sums over chunks of FX_ACC_CHUNK products
 * (|.| <= 2^30), widened to int64 per chunk: the exact sum. */
static inline int64_t fx_dot_s16_s8(const int16_t *x, const int8_t *w, int n)
{
    int64_t acc = 0;
    for (int i0 = 0; i0 < n; i0 += FX_ACC_CHUNK) {
        const int i1 = n - i0 < FX_ACC_CHUNK ? n : i0 + FX_ACC_CHUNK;
        int32_t s = 0;
        for (int i = i0; i < i1; i++) s += (int32_t)x[i] * (int32_t)w[i];
        acc += s;
    }
    return acc;
}

/* One im2col column: col (Cin, K) s16 = inp[i, t*stride - pad + k*dilation], 0 outside [0, T).
 * The conv's output (o, t) is then the dot product of col and the weight row w[o] (Cin*K). */
static inline void fx_im2col_s16(int16_t *col, const int16_t *inp, int Cin, int T, const fx_conv1d_params *p, int t)
{
    const int K = p->K, dil = p->dilation;
    const long t0 = (long)t * p->stride - p->pad;
    /* taps k in [klo, khi) are in range: 0 <= t0 + k dil < T */
    int klo = 0, khi = K;
    while (klo < K && t0 + (long)klo * dil < 0) klo++;
    while (khi > klo && t0 + (long)(khi - 1) * dil >= T) khi--;
    for (int i = 0; i < Cin; i++) {
        const int16_t *x = inp + (size_t)i * (size_t)T;
        int16_t *c = col + (size_t)i * (size_t)K;
        int k = 0;
        for (; k < klo; k++) c[k] = 0;
        for (; k < khi; k++) c[k] = x[t0 + (long)k * dil];
        for (; k < K; k++) c[k] = 0;
    }
}

#endif
