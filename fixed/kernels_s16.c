/* kernels_s16.c — the DiT's wider kernels: int16 activations, int64 accumulators
 * (formats: fixed_kernels.h). */
#include "fixed_kernels.h"

void linear_s16(int16_t *out, const int16_t *inp, const int8_t *weight, const int64_t *bias,
                const int32_t *mult, const int32_t *shift, int N, int Din, int Dout, int32_t act_min,
                int32_t act_max)
{
    for (int n = 0; n < N; n++) {
        const int16_t *x = inp + (size_t)n * Din; // (Din)
        for (int o = 0; o < Dout; o++) {
            const int8_t *w = weight + (size_t)o * Din;
            int64_t acc = 0; // each product < 2^22: exact below Din = 2^40
            for (int i = 0; i < Din; i++) acc += (int32_t)x[i] * (int32_t)w[i];
            if (bias) acc = sat_add_s64(acc, bias[o]);
            out[(size_t)n * Dout + o] = (int16_t)clamp_s32(mbqm64(acc, mult[o], (int)shift[o]), act_min, act_max);
        }
    }
}

void add_s16(int16_t *out, const int16_t *a, const int16_t *b, size_t n, int32_t a_m, int32_t a_e, int32_t b_m,
             int32_t b_e, int left_shift, int32_t out_m, int32_t out_e, int32_t act_min, int32_t act_max)
{
    for (size_t i = 0; i < n; i++) {
        const int32_t va = mbqm(sat_shl_s32(a[i], left_shift), a_m, (int)a_e);
        const int32_t vb = mbqm(sat_shl_s32(b[i], left_shift), b_m, (int)b_e);
        out[i] = (int16_t)clamp_s32(mbqm(sat_add_s32(va, vb), out_m, (int)out_e), act_min, act_max);
    }
}

void requantize_s16(int16_t *out, const int32_t *inp, size_t n, int32_t mult, int32_t shift, int32_t act_min,
                    int32_t act_max)
{
    for (size_t i = 0; i < n; i++) out[i] = (int16_t)clamp_s32(mbqm(inp[i], mult, (int)shift), act_min, act_max);
}

/* The row statistics of LayerNorm: S1 and the multiplier (m_inv, e_inv) with
 * mbqm(d, m_inv, e_inv) = d / sqrt(V) in Q12 (fixed_kernels.h). */
static void layernorm_row(const int16_t *x, int D, int32_t eps_q, int32_t *m_inv, int *e_inv, int32_t *s1_out)
{
    int32_t s1 = 0; // |s1| <= 4096 * 2^15 = 2^27
    int64_t s2 = 0; // <= 4096 * 2^30 = 2^42
    for (int i = 0; i < D; i++) {
        s1 += x[i];
        s2 += (int32_t)x[i] * (int32_t)x[i];
    }
    // V = D*S2 - S1^2 + D^2 eps_q = D^2 (var + eps) >= 0 (Cauchy-Schwarz), < 2^55
    const int64_t V = (int64_t)D * s2 - (int64_t)s1 * s1 + (int64_t)D * D * eps_q;
    *s1_out = s1;
    if (V <= 0) { // constant row without eps: z = 0
        *m_inv = 0;
        *e_inv = 0;
        return;
    }
    int32_t m;
    const int k = fx_inv_sqrt_q31((uint64_t)V, &m); // 1/sqrt(V) = m * 2^-k
    // z (Q12) = d * m * 2^(12 - k) = mbqm(d, m, e) with e - 31 = 12 - k
    *m_inv = m;
    *e_inv = 43 - k;
}

static inline int64_t layernorm_y(const int16_t *x, int i, int D, int32_t s1, int32_t m_inv, int e_inv,
                                  const int16_t *gamma, const int64_t *beta)
{
    const int32_t d = D * (int32_t)x[i] - s1; // D (x_i - mean), |d| <= 2^28
    const int32_t z = m_inv ? mbqm(d, m_inv, e_inv) : 0; // Q12, |z| <= sqrt(D) * 2^12
    int64_t y = (int64_t)z * gamma[i];
    if (beta) y = sat_add_s64(y, beta[i]);
    return y;
}

void layernorm_s16_s8(int8_t *out, const int16_t *inp, const int16_t *gamma, const int64_t *beta, int N, int D,
                      int32_t eps_q, int32_t mult, int32_t shift, int32_t out_zp)
{
    for (int n = 0; n < N; n++) {
        const int16_t *x = inp + (size_t)n * D; // (D)
        int32_t m_inv, s1;
        int e_inv;
        layernorm_row(x, D, eps_q, &m_inv, &e_inv, &s1);
        for (int i = 0; i < D; i++) {
            const int64_t y = layernorm_y(x, i, D, s1, m_inv, e_inv, gamma, beta);
            out[(size_t)n * D + i] = sat_s8(sat_add_s32(mbqm64(y, mult, (int)shift), out_zp));
        }
    }
}

void layernorm_s16(int16_t *out, const int16_t *inp, const int16_t *gamma, const int64_t *beta, int N, int D,
                   int32_t eps_q, int32_t mult, int32_t shift)
{
    for (int n = 0; n < N; n++) {
        const int16_t *x = inp + (size_t)n * D;
        int32_t m_inv, s1;
        int e_inv;
        layernorm_row(x, D, eps_q, &m_inv, &e_inv, &s1);
        for (int i = 0; i < D; i++) {
            const int64_t y = layernorm_y(x, i, D, s1, m_inv, e_inv, gamma, beta);
            out[(size_t)n * D + i] = sat_s16(mbqm64(y, mult, (int)shift));
        }
    }
}
