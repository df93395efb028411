/* kernels_elem.c — elementwise and row kernels on s16: activation, upsampling, residual
 * add, requantisation, layer norm, SiLU and SwiGLU (formats and ranges: fixed_kernels.h).
 * Most have no faster formulation than their plain loop, so their dispatcher calls the
 * _ref (kernels_isa.h: an ISA file may add a variant); SiLU and SwiGLU have a portable
 * version with the sigmoid's division in 32 bits. */
#include "kernels_impl.h"
#include "kernels_isa.h"

/* ---- activation, upsampling ---------------------------------------------------- */

void act_s16_ref(int16_t *out, const int16_t *inp, size_t n, int act, int32_t leaky_m, int32_t leaky_e)
{
    for (size_t i = 0; i < n; i++) out[i] = (int16_t)fx_act(inp[i], act, leaky_m, leaky_e);
}

void act_s16(int16_t *out, const int16_t *inp, size_t n, int act, int32_t leaky_m, int32_t leaky_e)
{
    act_s16_ref(out, inp, n, act, leaky_m, leaky_e);
}

void upsample2_s16_ref(int16_t *out, const int16_t *inp, int C, int T)
{
    for (int c = 0; c < C; c++)
        for (int t = 0; t < T; t++) {
            const int16_t v = inp[(size_t)c * (size_t)T + (size_t)t];
            out[(size_t)c * 2 * (size_t)T + (size_t)(2 * t)] = v;
            out[(size_t)c * 2 * (size_t)T + (size_t)(2 * t) + 1] = v;
        }
}

void upsample2_s16(int16_t *out, const int16_t *inp, int C, int T) { upsample2_s16_ref(out, inp, C, T); }

/* ---- residual add, requantisation ------------------------------------------------ */

void add_s16_ref(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fx_add_params *p)
{
    const int ls = (int)p->left_shift;
    for (size_t i = 0; i < n; i++) {
        const int32_t va = mbqm(sat_shl_s32(a[i], ls), p->a_m, (int)p->a_e);
        const int32_t vb = mbqm(sat_shl_s32(b[i], ls), p->b_m, (int)p->b_e);
        out[i] = (int16_t)clamp_s32(mbqm(sat_add_s32(va, vb), p->out_m, (int)p->out_e), p->act_min, p->act_max);
    }
}

void add_s16(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fx_add_params *p)
{
#if defined(FX_ISA_MVE)
    add_s16_mve(out, a, b, n, p);
#elif defined(FX_HAVE_DSP)
    add_s16_dsp(out, a, b, n, p);
#elif defined(FX_ISA_X86)
    add_s16_x86(out, a, b, n, p);
#else
    add_s16_ref(out, a, b, n, p);
#endif
}

void requantize_s16_ref(int16_t *out, const int32_t *inp, size_t n, int32_t mult, int32_t shift, int32_t act_min,
                        int32_t act_max)
{
    for (size_t i = 0; i < n; i++) out[i] = (int16_t)clamp_s32(mbqm(inp[i], mult, (int)shift), act_min, act_max);
}

void requantize_s16(int16_t *out, const int32_t *inp, size_t n, int32_t mult, int32_t shift, int32_t act_min,
                    int32_t act_max)
{
    requantize_s16_ref(out, inp, n, mult, shift, act_min, act_max);
}

/* ---- layer norm -------------------------------------------------------------------- */

/* The row statistics: S1 and the multiplier (m_inv, e_inv) with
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

void layernorm_s16_ref(int16_t *out, const int16_t *inp, const fx_layernorm_params *p, int N, int D)
{
    for (int n = 0; n < N; n++) {
        const int16_t *x = inp + (size_t)n * (size_t)D; // (D)
        int32_t m_inv, s1;
        int e_inv;
        layernorm_row(x, D, p->eps_q, &m_inv, &e_inv, &s1);
        for (int i = 0; i < D; i++) {
            const int32_t d = D * (int32_t)x[i] - s1;             // D (x_i - mean), |d| <= 2^28
            const int32_t z = m_inv ? mbqm(d, m_inv, e_inv) : 0;  // Q12, |z| <= sqrt(D) * 2^12
            int64_t y = (int64_t)z * p->gamma[i];
            if (p->beta) y = sat_add_s64(y, p->beta[i]);
            out[(size_t)n * (size_t)D + (size_t)i] = sat_s16(mbqm64(y, p->mult, (int)p->shift));
        }
    }
}

void layernorm_s16(int16_t *out, const int16_t *inp, const fx_layernorm_params *p, int N, int D)
{
#if defined(FX_ISA_MVE)
    layernorm_s16_mve(out, inp, p, N, D);
#elif defined(FX_HAVE_DSP)
    layernorm_s16_dsp(out, inp, p, N, D);
#elif defined(FX_ISA_X86)
    layernorm_s16_x86(out, inp, p, N, D);
#else
    layernorm_s16_ref(out, inp, p, N, D);
#endif
}

/* ---- SiLU, SwiGLU ---------------------------------------------------------------------- */

/* The definition: one unsigned 64-bit division (fixed_kernels.h). */
static int32_t sigmoid_q15_ref(int32_t x, int32_t t_m, int32_t t_e)
{
    const int32_t t = mbqm(-x, t_m, (int)t_e);
    const uint64_t den = (uint64_t)65536 + (uint32_t)fx_exp2_q16(t); // >= 2^16
    return (int32_t)((((uint64_t)1 << 31) + den / 2) / den);
}

/* The same integer with a 32-bit division: fx_exp2_q16 >= 0, so den = 2^16 + e is at most
 * 2^31 + 2^16 - 1 < 2^32 and the numerator 2^31 + den/2 < 2^32 too (a hardware UDIV on
 * Cortex-M3 and up, __aeabi_uidiv instead of __aeabi_uldivmod on M0+). */
int32_t fx_sigmoid_q15(int32_t x, int32_t t_m, int32_t t_e)
{
    const int32_t t = mbqm(-x, t_m, (int)t_e);
    const uint32_t den = 65536u + (uint32_t)fx_exp2_q16(t);
    return (int32_t)((0x80000000u + den / 2u) / den);
}

void silu_s16_ref(int16_t *out, const int16_t *inp, size_t n, const fx_silu_params *p)
{
    for (size_t i = 0; i < n; i++) {
        const int32_t x = inp[i];
        out[i] = sat_s16(mbqm(x * sigmoid_q15_ref(x, p->t_m, p->t_e), p->y_m, (int)p->y_e));
    }
}

void silu_s16_c(int16_t *out, const int16_t *inp, size_t n, const fx_silu_params *p)
{
    for (size_t i = 0; i < n; i++) {
        const int32_t x = inp[i];
        out[i] = sat_s16(mbqm(x * fx_sigmoid_q15(x, p->t_m, p->t_e), p->y_m, (int)p->y_e));
    }
}

void swiglu_s16_ref(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p)
{
    for (int n = 0; n < N; n++) {
        const int16_t *a = inp + (size_t)n * 2 * (size_t)H, *g = a + H; // (H) value, (H) gate
        for (int i = 0; i < H; i++) {
            const int64_t ag = (int64_t)((int32_t)a[i] * (int32_t)g[i]) * sigmoid_q15_ref(g[i], p->t_m, p->t_e);
            out[(size_t)n * (size_t)H + (size_t)i] = sat_s16(mbqm64(rdbpot64(ag, 15), p->y_m, (int)p->y_e));
        }
    }
}

void swiglu_s16_c(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p)
{
    for (int n = 0; n < N; n++) {
        const int16_t *a = inp + (size_t)n * 2 * (size_t)H, *g = a + H;
        for (int i = 0; i < H; i++) {
            const int64_t ag = (int64_t)((int32_t)a[i] * (int32_t)g[i]) * fx_sigmoid_q15(g[i], p->t_m, p->t_e);
            out[(size_t)n * (size_t)H + (size_t)i] = sat_s16(mbqm64(rdbpot64(ag, 15), p->y_m, (int)p->y_e));
        }
    }
}

void silu_s16(int16_t *out, const int16_t *inp, size_t n, const fx_silu_params *p)
{
#if defined(MOLA_KERNELS_REF)
    silu_s16_ref(out, inp, n, p);
#elif defined(FX_ISA_X86)
    silu_s16_x86(out, inp, n, p);
#else
    silu_s16_c(out, inp, n, p);
#endif
}

void swiglu_s16(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p)
{
#if defined(MOLA_KERNELS_REF)
    swiglu_s16_ref(out, inp, N, H, p);
#elif defined(FX_ISA_MVE)
    swiglu_s16_mve(out, inp, N, H, p);
#elif defined(FX_HAVE_DSP)
    swiglu_s16_dsp(out, inp, N, H, p);
#elif defined(FX_ISA_X86)
    swiglu_s16_x86(out, inp, N, H, p);
#else
    swiglu_s16_c(out, inp, N, H, p);
#endif
}
