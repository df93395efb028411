/* kernels_s8.c — int8 kernels of the VAE and elementwise ops (formats: fixed_kernels.h). */
#include "fixed_kernels.h"

int fx_conv1d_out_len(int T, int K, int stride, int pad, int dilation)
{
    const long span = (long)T + 2L * pad - (long)dilation * (K - 1) - 1;
    if (span < 0 || stride < 1) return 0;
    return (int)(span / stride + 1);
}

/* Shared epilogue: bias (saturating), requantise, zero point, clamp. */
static inline int8_t requant_out_s8(int32_t acc, const int32_t *bias, int o, int32_t mult, int32_t shift,
                                    int32_t out_zp, int32_t act_min, int32_t act_max)
{
    if (bias) acc = sat_add_s32(acc, bias[o]);
    const int32_t v = sat_add_s32(mbqm(acc, mult, (int)shift), out_zp);
    return (int8_t)clamp_s32(v, act_min, act_max);
}

size_t conv1d_s8_buffer_size(int Cin, int K) { return (size_t)Cin * (size_t)K * sizeof(int16_t); }

void conv1d_s8_ref(int8_t *out, const int8_t *inp, const int8_t *weight, const int32_t *bias,
                   const int32_t *mult, const int32_t *shift, int Cin, int T, int Cout, int K, int stride, int pad,
                   int dilation, int32_t in_zp, int32_t out_zp, int32_t act_min, int32_t act_max)
{
    const int Tout = fx_conv1d_out_len(T, K, stride, pad, dilation);
    for (int o = 0; o < Cout; o++) {
        for (int t = 0; t < Tout; t++) {
            int32_t acc = 0; // |acc| <= Cin*K * 255 * 127 < 2^31 for Cin*K <= 65536
            for (int i = 0; i < Cin; i++) {
                for (int k = 0; k < K; k++) {
                    const long ti = (long)t * stride - pad + (long)k * dilation;
                    if (ti < 0 || ti >= T) continue; // padding = in_zp: contributes 0
                    acc += ((int32_t)inp[(size_t)i * T + ti] - in_zp) * weight[((size_t)o * Cin + i) * K + k];
                }
            }
            out[(size_t)o * Tout + t] = requant_out_s8(acc, bias, o, mult[o], shift[o], out_zp, act_min, act_max);
        }
    }
}

/* im2col one output column at a time (CMSIS-NN's arm_convolve_s8 idea): the
 * column holds (x - in_zp) as int16, 0 for padding, so the inner loop is a
 * plain dot product with a contiguous weight row. */
void conv1d_s8(int8_t *out, const int8_t *inp, const int8_t *weight, const int32_t *bias, const int32_t *mult,
               const int32_t *shift, int Cin, int T, int Cout, int K, int stride, int pad, int dilation,
               int32_t in_zp, int32_t out_zp, int32_t act_min, int32_t act_max, void *scratch)
{
    int16_t *col = (int16_t *)scratch; // (Cin, K)
    const int Tout = fx_conv1d_out_len(T, K, stride, pad, dilation);
    const size_t CK = (size_t)Cin * K;
    for (int t = 0; t < Tout; t++) {
        for (int i = 0; i < Cin; i++) {
            for (int k = 0; k < K; k++) {
                const long ti = (long)t * stride - pad + (long)k * dilation;
                col[(size_t)i * K + k] =
                    (ti < 0 || ti >= T) ? 0 : (int16_t)((int32_t)inp[(size_t)i * T + ti] - in_zp);
            }
        }
        for (int o = 0; o < Cout; o++) {
            const int8_t *w = weight + (size_t)o * CK;
            int32_t acc = 0;
            for (size_t j = 0; j < CK; j++) acc += (int32_t)col[j] * w[j];
            out[(size_t)o * Tout + t] = requant_out_s8(acc, bias, o, mult[o], shift[o], out_zp, act_min, act_max);
        }
    }
}

size_t linear_s8_buffer_size(int Dout) { return (size_t)Dout * sizeof(int32_t); }

void linear_s8_ref(int8_t *out, const int8_t *inp, const int8_t *weight, const int32_t *bias,
                   const int32_t *mult, const int32_t *shift, int N, int Din, int Dout, int32_t in_zp,
                   int32_t out_zp, int32_t act_min, int32_t act_max)
{
    for (int n = 0; n < N; n++) {
        const int8_t *x = inp + (size_t)n * Din; // (Din)
        for (int o = 0; o < Dout; o++) {
            const int8_t *w = weight + (size_t)o * Din;
            int32_t acc = 0;
            for (int i = 0; i < Din; i++) acc += ((int32_t)x[i] - in_zp) * w[i];
            out[(size_t)n * Dout + o] = requant_out_s8(acc, bias, o, mult[o], shift[o], out_zp, act_min, act_max);
        }
    }
}

/* sum (x - zp) w = sum x w - zp sum w: the inner loop multiplies raw int8
 * values (what an SMLAD / dot-product instruction wants). */
void linear_s8(int8_t *out, const int8_t *inp, const int8_t *weight, const int32_t *bias, const int32_t *mult,
               const int32_t *shift, int N, int Din, int Dout, int32_t in_zp, int32_t out_zp, int32_t act_min,
               int32_t act_max, void *scratch)
{
    int32_t *wsum = (int32_t *)scratch; // (Dout)
    for (int o = 0; o < Dout; o++) {
        const int8_t *w = weight + (size_t)o * Din;
        int32_t s = 0;
        for (int i = 0; i < Din; i++) s += w[i];
        wsum[o] = s;
    }
    for (int n = 0; n < N; n++) {
        const int8_t *x = inp + (size_t)n * Din;
        for (int o = 0; o < Dout; o++) {
            const int8_t *w = weight + (size_t)o * Din;
            int32_t acc = 0; // |acc| <= 32768 * 128 * 127 < 2^30
            for (int i = 0; i < Din; i++) acc += (int32_t)x[i] * w[i];
            acc -= in_zp * wsum[o]; // |in_zp * wsum| < 2^30: the difference is the exact reference sum
            out[(size_t)n * Dout + o] = requant_out_s8(acc, bias, o, mult[o], shift[o], out_zp, act_min, act_max);
        }
    }
}

static inline int16_t requant_out_s16(int32_t acc, const int32_t *bias, int o, int32_t mult, int32_t shift,
                                      int32_t act_min, int32_t act_max)
{
    if (bias) acc = sat_add_s32(acc, bias[o]);
    return (int16_t)clamp_s32(mbqm(acc, mult, (int)shift), act_min, act_max);
}

void linear_s8_s16_ref(int16_t *out, const int8_t *inp, const int8_t *weight, const int32_t *bias,
                       const int32_t *mult, const int32_t *shift, int N, int Din, int Dout, int32_t in_zp,
                       int32_t act_min, int32_t act_max)
{
    for (int n = 0; n < N; n++) {
        const int8_t *x = inp + (size_t)n * Din; // (Din)
        for (int o = 0; o < Dout; o++) {
            const int8_t *w = weight + (size_t)o * Din;
            int32_t acc = 0;
            for (int i = 0; i < Din; i++) acc += ((int32_t)x[i] - in_zp) * w[i];
            out[(size_t)n * Dout + o] = requant_out_s16(acc, bias, o, mult[o], shift[o], act_min, act_max);
        }
    }
}

void linear_s8_s16(int16_t *out, const int8_t *inp, const int8_t *weight, const int32_t *bias,
                   const int32_t *mult, const int32_t *shift, int N, int Din, int Dout, int32_t in_zp,
                   int32_t act_min, int32_t act_max, void *scratch)
{
    int32_t *wsum = (int32_t *)scratch; // (Dout)
    for (int o = 0; o < Dout; o++) {
        const int8_t *w = weight + (size_t)o * Din;
        int32_t s = 0;
        for (int i = 0; i < Din; i++) s += w[i];
        wsum[o] = s;
    }
    for (int n = 0; n < N; n++) {
        const int8_t *x = inp + (size_t)n * Din;
        for (int o = 0; o < Dout; o++) {
            const int8_t *w = weight + (size_t)o * Din;
            int32_t acc = 0;
            for (int i = 0; i < Din; i++) acc += (int32_t)x[i] * w[i];
            acc -= in_zp * wsum[o];
            out[(size_t)n * Dout + o] = requant_out_s16(acc, bias, o, mult[o], shift[o], act_min, act_max);
        }
    }
}

void relu_s8(int8_t *out, const int8_t *inp, size_t n, int32_t zp)
{
    for (size_t i = 0; i < n; i++) out[i] = (int8_t)(inp[i] < zp ? zp : inp[i]);
}

void leaky_relu_s8(int8_t *out, const int8_t *inp, size_t n, int32_t in_zp, int32_t out_zp, int32_t m_pos,
                   int32_t e_pos, int32_t m_neg, int32_t e_neg)
{
    for (size_t i = 0; i < n; i++) {
        const int32_t v = (int32_t)inp[i] - in_zp;
        const int32_t r = v >= 0 ? mbqm(v, m_pos, (int)e_pos) : mbqm(v, m_neg, (int)e_neg);
        out[i] = sat_s8(sat_add_s32(r, out_zp));
    }
}

void upsample2_s8(int8_t *out, const int8_t *inp, int C, int T)
{
    for (int c = 0; c < C; c++)
        for (int t = 0; t < T; t++) {
            const int8_t v = inp[(size_t)c * T + t];
            out[(size_t)c * 2 * T + 2 * t] = v;
            out[(size_t)c * 2 * T + 2 * t + 1] = v;
        }
}

void lut_s8(int8_t *out, const int8_t *inp, size_t n, const int8_t *table)
{
    for (size_t i = 0; i < n; i++) out[i] = table[(int32_t)inp[i] + 128];
}

void swiglu_s8(int8_t *out, const int8_t *inp, const int8_t *silu_table, int N, int H, int32_t in_zp,
               int32_t silu_zp, int32_t mult, int32_t shift, int32_t out_zp)
{
    for (int n = 0; n < N; n++) {
        const int8_t *a = inp + (size_t)n * 2 * H; // (H) value
        const int8_t *g = a + H;                   // (H) gate
        for (int h = 0; h < H; h++) {
            const int32_t sg = (int32_t)silu_table[(int32_t)g[h] + 128] - silu_zp;
            const int32_t prod = ((int32_t)a[h] - in_zp) * sg; // |prod| <= 255 * 255
            out[(size_t)n * H + h] = sat_s8(sat_add_s32(mbqm(prod, mult, (int)shift), out_zp));
        }
    }
}

void add_s8(int8_t *out, const int8_t *a, const int8_t *b, size_t n, int32_t a_zp, int32_t a_m, int32_t a_e,
            int32_t b_zp, int32_t b_m, int32_t b_e, int left_shift, int32_t out_zp, int32_t out_m,
            int32_t out_e, int32_t act_min, int32_t act_max)
{
    for (size_t i = 0; i < n; i++) {
        const int32_t va = mbqm(sat_shl_s32((int32_t)a[i] - a_zp, left_shift), a_m, (int)a_e);
        const int32_t vb = mbqm(sat_shl_s32((int32_t)b[i] - b_zp, left_shift), b_m, (int)b_e);
        const int32_t r = sat_add_s32(mbqm(sat_add_s32(va, vb), out_m, (int)out_e), out_zp);
        out[i] = (int8_t)clamp_s32(r, act_min, act_max);
    }
}

void requantize_s8(int8_t *out, const int32_t *inp, size_t n, int32_t mult, int32_t shift, int32_t out_zp,
                   int32_t act_min, int32_t act_max)
{
    for (size_t i = 0; i < n; i++)
        out[i] = (int8_t)clamp_s32(sat_add_s32(mbqm(inp[i], mult, (int)shift), out_zp), act_min, act_max);
}
