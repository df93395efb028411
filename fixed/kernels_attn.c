/* kernels_attn.c — integer softmax, rotary and self-attention on s16
 * (formats and ranges: fixed_kernels.h; dispatch: kernels_isa.h). */
#include "kernels_impl.h"
#include "kernels_isa.h"

/* ---- softmax ------------------------------------------------------------------------ */

/* One row: the base-2 exponent in Q16, a table exp2 and one reciprocal
 * (instead of CMSIS-NN's Q5.26 polynomial exp): exact integers, short code. */
static void softmax_row_q15(int16_t *out, const int32_t *x, int n, int32_t mult, int32_t shift)
{
    int32_t mx = x[0];
    for (int j = 1; j < n; j++)
        if (x[j] > mx) mx = x[j];
    // pass 1: the sum of the Q30 exponentials
    int64_t sum = 0;
    for (int j = 0; j < n; j++) {
        int32_t t = mbqm(sat_s32((int64_t)mx - x[j]), mult, (int)shift); // Q16, >= 0 for mult > 0
        if (t < 0) t = 0;
        if (t >= (31 << 16)) continue;
        sum += rdbpot(fx_exp2_neg_q30(t & 0xffff), t >> 16);
    }
    // sum >= 2^30 (the maximum gives t = 0, e = 2^30) and <= n * 2^30
    const uint64_t recip = ((uint64_t)1 << 62) / (uint64_t)sum; // <= 2^32
    for (int j = 0; j < n; j++) {
        int32_t t = mbqm(sat_s32((int64_t)mx - x[j]), mult, (int)shift);
        if (t < 0) t = 0;
        const uint32_t e = t >= (31 << 16) ? 0u : (uint32_t)rdbpot(fx_exp2_neg_q30(t & 0xffff), t >> 16);
        const uint64_t p = ((uint64_t)e * recip + ((uint64_t)1 << 46)) >> 47; // e * 2^15 / sum
        out[j] = (int16_t)(p > 32767u ? 32767u : p);
    }
}

void softmax_q15_ref(int16_t *out, const int32_t *inp, int rows, int n, int32_t mult, int32_t shift)
{
    for (int r = 0; r < rows; r++) softmax_row_q15(out + (size_t)r * (size_t)n, inp + (size_t)r * (size_t)n, n, mult, shift);
}

void softmax_q15(int16_t *out, const int32_t *inp, int rows, int n, int32_t mult, int32_t shift)
{
#if defined(FX_ISA_MVE)
    softmax_q15_mve(out, inp, rows, n, mult, shift);
#elif defined(FX_HAVE_DSP)
    softmax_q15_dsp(out, inp, rows, n, mult, shift);
#elif defined(FX_ISA_X86)
    softmax_q15_x86(out, inp, rows, n, mult, shift);
#else
    softmax_q15_ref(out, inp, rows, n, mult, shift);
#endif
}

/* ---- rotary ---------------------------------------------------------------------------- */

void rotary_s16_ref(int16_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads,
                    int head_dim, int R)
{
    const int h = R / 2;
    for (int p = 0; p < N; p++) {
        const int16_t *c = cos_t + (size_t)p * (size_t)h, *s = sin_t + (size_t)p * (size_t)h; // (R/2) Q15
        for (int hd = 0; hd < heads; hd++) {
            int16_t *v = x + (size_t)p * (size_t)stride + (size_t)hd * (size_t)head_dim; // (head_dim)
            for (int i = 0; i < h; i++) {
                // rotate_half(a, b) = (-b, a) (spec step 6); |a c - b s| <= 2^31: int64
                const int64_t a = v[i], b = v[i + h];
                v[i] = sat_s16((int32_t)rdbpot64(a * c[i] - b * s[i], 15));
                v[i + h] = sat_s16((int32_t)rdbpot64(b * c[i] + a * s[i], 15));
            }
        }
    }
}

void rotary_s16(int16_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads, int head_dim,
                int R)
{
#if defined(FX_ISA_MVE)
    rotary_s16_mve(x, stride, cos_t, sin_t, N, heads, head_dim, R);
#elif defined(FX_HAVE_DSP)
    rotary_s16_dsp(x, stride, cos_t, sin_t, N, heads, head_dim, R);
#elif defined(FX_ISA_X86)
    rotary_s16_x86(x, stride, cos_t, sin_t, N, heads, head_dim, R);
#else
    rotary_s16_ref(x, stride, cos_t, sin_t, N, heads, head_dim, R);
#endif
}

/* ---- attention --------------------------------------------------------------------------- */

/* The definition, loop for loop: for each head and query, the scores, the softmax, then
 * each output dim as a sum over the keys.  scratch: N int32 scores, N int16 P. */
void attention_s16_ref(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D, void *scratch)
{
    const int hd = D / p->heads;
    const size_t row = (size_t)3 * (size_t)D;
    int32_t *score = (int32_t *)scratch;    // (N)
    int16_t *prob = (int16_t *)(score + N); // (N) Q15
    rotary_s16_ref(qkv, 3 * D, p->cos_t, p->sin_t, N, p->heads, hd, p->R);     // q
    rotary_s16_ref(qkv + D, 3 * D, p->cos_t, p->sin_t, N, p->heads, hd, p->R); // k
    for (int h = 0; h < p->heads; h++) {
        for (int i = 0; i < N; i++) {
            const int16_t *q = qkv + (size_t)i * row + (size_t)h * (size_t)hd; // (hd)
            for (int j = 0; j < N; j++) {
                const int16_t *k = qkv + (size_t)j * row + D + (size_t)h * (size_t)hd; // (hd)
                int64_t s = 0; // each product |.| <= 2^30
                for (int d = 0; d < hd; d++) s += (int32_t)q[d] * (int32_t)k[d];
                score[j] = sat_s32(rdbpot64(s, p->score_shift));
            }
            softmax_q15_ref(prob, score, 1, N, p->sm_m, p->sm_e);
            for (int d = 0; d < hd; d++) {
                int64_t acc = 0;
                for (int j = 0; j < N; j++)
                    acc += (int32_t)prob[j] * (int32_t)qkv[(size_t)j * row + (size_t)(2 * D) + (size_t)h * (size_t)hd + (size_t)d];
                out[(size_t)i * (size_t)D + (size_t)h * (size_t)hd + (size_t)d] = sat_s16(mbqm64(acc, p->av_m, (int)p->av_e));
            }
        }
    }
}

/* Portable: the P V sum in int32 (|sum_j P_j v_jd| <= 2^15 (2^15 + N) < 2^31, exact) with
 * the keys in the outer loop, so each step reads one contiguous v row (hd) and updates hd
 * accumulators; the score of two dims per step (two products, int64 sum). */
size_t attention_s16_c_buffer_size(int N, int D, int heads)
{
    const size_t hd = (size_t)(D / (heads > 0 ? heads : 1));
    return (size_t)N * (sizeof(int32_t) + sizeof(int16_t)) + 8u + hd * sizeof(int32_t);
}

void attention_s16_c(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D, void *scratch)
{
    const int hd = D / p->heads;
    const size_t row = (size_t)3 * (size_t)D;
    int32_t *score = (int32_t *)scratch;                                             // (N)
    int16_t *prob = (int16_t *)(score + N);                                          // (N) Q15
    int32_t *acc = (int32_t *)(void *)((uint8_t *)scratch + (((size_t)N * 6u + 7u) & ~(size_t)7u)); // (hd)
    rotary_s16(qkv, 3 * D, p->cos_t, p->sin_t, N, p->heads, hd, p->R);     // q
    rotary_s16(qkv + D, 3 * D, p->cos_t, p->sin_t, N, p->heads, hd, p->R); // k
    for (int h = 0; h < p->heads; h++) {
        for (int i = 0; i < N; i++) {
            const int16_t *q = qkv + (size_t)i * row + (size_t)h * (size_t)hd; // (hd)
            for (int j = 0; j < N; j++) {
                const int16_t *k = qkv + (size_t)j * row + D + (size_t)h * (size_t)hd; // (hd)
                int64_t s = 0;
                int d = 0;
                for (; d + 1 < hd; d += 2)
                    s += (int64_t)((int32_t)q[d] * (int32_t)k[d]) + (int32_t)q[d + 1] * (int32_t)k[d + 1];
                if (d < hd) s += (int32_t)q[d] * (int32_t)k[d];
                score[j] = sat_s32(rdbpot64(s, p->score_shift));
            }
            softmax_q15(prob, score, 1, N, p->sm_m, p->sm_e);
            for (int d = 0; d < hd; d++) acc[d] = 0;
            for (int j = 0; j < N; j++) {
                const int32_t pj = prob[j];
                const int16_t *v = qkv + (size_t)j * row + 2 * D + (size_t)h * (size_t)hd; // (hd)
                if (pj == 0) continue;
                for (int d = 0; d < hd; d++) acc[d] += pj * (int32_t)v[d];
            }
            for (int d = 0; d < hd; d++) out[(size_t)i * (size_t)D + (size_t)h * (size_t)hd + (size_t)d] = sat_s16(mbqm64(acc[d], p->av_m, (int)p->av_e));
        }
    }
}

size_t attention_s16_buffer_size(int N, int D, int heads)
{
    size_t s = attention_s16_c_buffer_size(N, D, heads);
#if defined(FX_ISA_FN)
    const size_t si = FX_ISA_FN(attention_s16_buffer_size)(N, D, heads);
    if (si > s) s = si;
#endif
    return s;
}

void attention_s16(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D, void *scratch)
{
#if defined(MOLA_KERNELS_REF)
    attention_s16_ref(out, qkv, p, N, D, scratch);
#elif defined(FX_ISA_FN)
    FX_ISA_FN(attention_s16)(out, qkv, p, N, D, scratch);
#else
    attention_s16_c(out, qkv, p, N, D, scratch);
#endif
}
