/* kernels_attn.c — integer softmax, rotary and self-attention (formats: fixed_kernels.h). */
#include "fixed_kernels.h"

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

void softmax_q15(int16_t *out, const int32_t *inp, int rows, int n, int32_t mult, int32_t shift)
{
    for (int r = 0; r < rows; r++) softmax_row_q15(out + (size_t)r * n, inp + (size_t)r * n, n, mult, shift);
}

void rotary_s8(int8_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads,
               int head_dim, int R)
{
    const int h = R / 2;
    for (int p = 0; p < N; p++) {
        const int16_t *c = cos_t + (size_t)p * h, *s = sin_t + (size_t)p * h; // (R/2)
        for (int hd = 0; hd < heads; hd++) {
            int8_t *v = x + (size_t)p * stride + (size_t)hd * head_dim; // (head_dim)
            for (int i = 0; i < h; i++) {
                const int32_t a = v[i], b = v[i + h];
                // rotate_half(a, b) = (-b, a) (spec step 6); |a*c - b*s| < 2^23
                v[i] = sat_s8(rdbpot(a * c[i] - b * s[i], 15));
                v[i + h] = sat_s8(rdbpot(b * c[i] + a * s[i], 15));
            }
        }
    }
}

size_t attention_s8_buffer_size(int N) { return (size_t)N * (sizeof(int32_t) + sizeof(int16_t)); }

void attention_s8(int8_t *out, int8_t *qkv, const int16_t *cos_t, const int16_t *sin_t, int N, int D, int heads,
                  int R, int32_t sm_mult, int32_t sm_shift, int32_t out_mult, int32_t out_shift, int32_t out_zp,
                  void *scratch)
{
    const int hd = D / heads;
    const size_t row = (size_t)3 * D;
    int32_t *score = (int32_t *)scratch;          // (N)
    int16_t *prob = (int16_t *)(score + N);       // (N) Q15
    if (R > 0) {
        rotary_s8(qkv, 3 * D, cos_t, sin_t, N, heads, hd, R);     // q
        rotary_s8(qkv + D, 3 * D, cos_t, sin_t, N, heads, hd, R); // k
    }
    for (int h = 0; h < heads; h++) {
        for (int i = 0; i < N; i++) {
            const int8_t *q = qkv + (size_t)i * row + (size_t)h * hd; // (hd)
            for (int j = 0; j < N; j++) {
                const int8_t *k = qkv + (size_t)j * row + D + (size_t)h * hd;
                int32_t s = 0;
                for (int d = 0; d < hd; d++) s += (int32_t)q[d] * k[d];
                score[j] = s;
            }
            softmax_q15(prob, score, 1, N, sm_mult, sm_shift);
            for (int d = 0; d < hd; d++) {
                int32_t acc = 0; // sum_j P_j <= 2^15 + N: |acc| < (2^15 + N) * 128
                for (int j = 0; j < N; j++) acc += (int32_t)prob[j] * qkv[(size_t)j * row + 2 * D + (size_t)h * hd + d];
                out[(size_t)i * D + (size_t)h * hd + d] = sat_s8(sat_add_s32(mbqm(acc, out_mult, (int)out_shift), out_zp));
            }
        }
    }
}
