/* fixed_kernels.h — the integer kernels of the fixed-point port: the kernels the
 * pipeline (fixed/dit.c, vae.c, edit.c, sampler.c) runs, one plain function per op.
 *
 * Number formats (doc/fixed-point.md has the table per tensor of the model):
 *   w8   int8 weight, symmetric per output channel, any int8 value (-128 allowed), zp 0
 *   s16  int16 activation, symmetric, zp 0 (every activation of the VAE and the DiT)
 *   b64  int64 bias of scale S_in * S_w[o]
 *   (m, e) a requantisation multiplier: int32 Q31 mantissa m in [0, 2^31)
 *        (normally [2^30, 2^31)) and shift e in [-31, 30]; real M = m * 2^(e-31);
 *        applied by mbqm()/mbqm64() of requant.h (double rounding)
 *   Qn   a signed fixed-point number with n fractional bits (Q15: 1.0 = 32768)
 *   phase a uint32 angle in turns, Q32 (2^32 = one full turn = 2 pi rad)
 *   bf   block floating point (the editing gradients): int32 mantissas g and
 *        one exponent e per tensor, real = g * 2^e
 * Layouts follow ref/kernels/kernels.h: conv activations (C, T), tokens (N, D),
 * conv weights (Cout, Cin, K), linear weights (Dout, Din).
 *
 * Every kernel KERNEL has a plain reference loop KERNEL_ref, written to be read
 * beside the definition above it; KERNEL itself is the dispatcher of
 * fixed/kernels_isa.h's scheme: KERNEL_ref under -DMOLA_KERNELS_REF (make
 * MOLA_KERNELS=ref), else the variant of the core (_mve, _dsp, _x86) where one
 * exists, else the portable KERNEL_c (blocked C, M0+ / RISC-V / anything) or,
 * for the kernels that have no faster formulation yet, the _ref itself.  Every
 * variant computes exactly the integers of the _ref one: the oracle vectors of
 * vectors/fixed/kernels (tools/fixed_oracle.py) run both (mola conform, the
 * Cortex-M runners), tests/test_fixed_fuzz.c compares them on random shapes.
 *
 * Kernels never allocate: scratch memory comes from the caller, sized in BYTES
 * by the matching *_buffer_size() function (the largest any compiled variant
 * needs), aligned for int64.  Kernels cannot fail: the ranges stated here are
 * preconditions checked by the model code (fixed/model.c) or by
 * fixed/fx_vectors.c; inside them no intermediate overflows, and every
 * narrowing saturates.
 */
#ifndef MOLA_FIXED_KERNELS_H
#define MOLA_FIXED_KERNELS_H

#include <stddef.h>
#include <stdint.h>

#include "requant.h"

/* ======================================================================
 * kernels_s16.c — the multiply-accumulate kernels: linear and conv1d on s16
 * ====================================================================== */

/* Products of s16 and w8 are at most 2^22 in magnitude ((-32768) * (-128)), so a
 * 32-bit partial sum of up to FX_ACC_CHUNK = 256 of them cannot overflow
 * (256 * 2^22 = 2^30); the portable and ISA variants sum chunks of at most
 * this many products in int32 and widen each chunk to int64 (the same
 * integers as one exact int64 sum). */
#define FX_ACC_CHUNK 256

typedef struct {
    const int8_t *w;             /* (Dout, Din) w8, any int8 value (-128 allowed) */
    const int64_t *bias;         /* (Dout) b64, or NULL */
    const int32_t *mult, *shift; /* (Dout) per-output-channel requantisation */
    int32_t act_min, act_max;    /* clamp of the result (inside the output type) */
} fx_linear_params;

/* out (N, Dout) s16 = clamp(mbqm64(sat_add_s64(acc, bias[o]), mult[o], shift[o]), act_min, act_max),
 * acc = sum_i inp[n, i] * w[o, i], exact int64 (each product |.| <= 2^22);
 * inp (N, Din) s16.  The denoiser's projections (fixed/dit.c).
 * Ranges: N >= 1, 1 <= Din <= 65536, Dout >= 1, act_min <= act_max in [-32768, 32767];
 * out may not alias inp.  scratch: linear_s16_buffer_size bytes (may be NULL when 0). */
size_t linear_s16_buffer_size(int N, int Din, int Dout);
void linear_s16(int16_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                void *scratch);
void linear_s16_ref(int16_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout);
/* The same with an int32 output, act range in int32 (the denoiser's project_out writes Q16 eps). */
void linear_s16_s32(int32_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                    void *scratch);
void linear_s16_s32_ref(int32_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout);

/* Activation fused on a kernel's output, or run alone by act_s16 (same scale in and out):
 * NONE: v; RELU: max(v, 0); LEAKY: v >= 0 ? v : mbqm(v, leaky_m, leaky_e) (slope 0.01 in the model). */
typedef enum { FX_ACT_NONE = 0, FX_ACT_RELU = 1, FX_ACT_LEAKY = 2 } fx_act_kind;

typedef struct {
    const int8_t *w;             /* (Cout, Cin, K) w8 */
    const int64_t *bias;         /* (Cout) b64, or NULL */
    const int32_t *mult, *shift; /* (Cout) */
    int32_t act_min, act_max;    /* clamp of the requantised value (inside the output type) */
    int K, stride, pad, dilation; /* K >= 1, stride >= 1, dilation >= 1, pad >= 0 */
    int act;                     /* fx_act_kind, applied after the clamp (s16 output only) */
    int32_t leaky_m, leaky_e;    /* LeakyReLU slope as (m, e): v < 0 -> mbqm(v, leaky_m, leaky_e) */
    int out_cs, out_ts;          /* output (o, t) at out[o*out_cs + t*out_ts]; 0, 0 = dense (Cout, Tout) */
} fx_conv1d_params;

/* Output length (T + 2*pad - dilation*(K-1) - 1) / stride + 1, or 0 if <= 0. */
int fx_conv1d_out_len(int T, int K, int stride, int pad, int dilation);

/* Tout = fx_conv1d_out_len(T, K, stride, pad, dilation);
 * v = clamp(mbqm64(sat_add_s64(acc, bias[o]), mult[o], shift[o]), act_min, act_max),
 * acc = sum_{i,k} inp[i, t*stride - pad + k*dilation] * w[o, i, k] over the in-range
 * taps (zero padding: zp 0 is real 0), exact int64;
 * out = act == RELU ? max(v, 0) : act == LEAKY ? (v >= 0 ? v : mbqm(v, leaky_m, leaky_e)) : v.
 * inp (Cin, T) s16; out (Cout, Tout) at the strides above (the decoder's last conv
 * writes the (T, C) motion directly: out_cs 1, out_ts C).
 * Ranges: 1 <= Cin*K <= 65536, T >= 1, Cout >= 1, Tout >= 1, pad and dilation*K <= 2^20;
 * act_min <= act_max in [-32768, 32767]; out may not alias inp.
 * scratch: conv1d_s16_buffer_size bytes (the portable version's im2col columns). */
size_t conv1d_s16_buffer_size(int Cin, int T, int Cout, const fx_conv1d_params *p);
void conv1d_s16(int16_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                void *scratch);
void conv1d_s16_ref(int16_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout);
/* int32 output, act range in int32 (the encoder heads write Q16 latents); act must be NONE. */
void conv1d_s16_s32(int32_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                    void *scratch);
void conv1d_s16_s32_ref(int32_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout);

/* ======================================================================
 * kernels_elem.c — elementwise and row kernels on s16
 * ====================================================================== */

/* out (n) = the activation `act` (fx_act_kind) of inp (n), in place allowed. */
void act_s16(int16_t *out, const int16_t *inp, size_t n, int act, int32_t leaky_m, int32_t leaky_e);
void act_s16_ref(int16_t *out, const int16_t *inp, size_t n, int act, int32_t leaky_m, int32_t leaky_e);

/* out (C, 2T) = nearest-neighbour upsampling x2 of inp (C, T); out may not alias inp. */
void upsample2_s16(int16_t *out, const int16_t *inp, int C, int T);
void upsample2_s16_ref(int16_t *out, const int16_t *inp, int C, int T);

/* Residual add with rescaling (TFLM form, zp 0):
 * a' = mbqm(sat(a * 2^left_shift), a_m, a_e), b' likewise,
 * out = clamp(mbqm(sat32(a' + b'), out_m, out_e), act_min, act_max).
 * left_shift in [0, 20] (15 in the model, TFLM's s16 add); act range in int16. */
typedef struct {
    int32_t a_m, a_e, b_m, b_e;
    int32_t left_shift;
    int32_t out_m, out_e;
    int32_t act_min, act_max;
} fx_add_params;
/* n values; out may alias a or b. */
void add_s16(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fx_add_params *p);
void add_s16_ref(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fx_add_params *p);

/* int32 -> s16: out = clamp(mbqm(inp, mult, shift), act_min, act_max) (the text
 * embedding and the latents into the denoiser). */
void requantize_s16(int16_t *out, const int32_t *inp, size_t n, int32_t mult, int32_t shift, int32_t act_min,
                    int32_t act_max);
void requantize_s16_ref(int16_t *out, const int32_t *inp, size_t n, int32_t mult, int32_t shift, int32_t act_min,
                        int32_t act_max);

/* LayerNorm over the last axis of inp (N, D) s16 (spec step 7: eps 1e-5, gamma, beta).
 * Integer mean/variance without division, per row:
 *   S1 = sum x, S2 = sum x^2, V = D*S2 - S1^2 + D^2*eps_q  (= D^2 (var + eps), int64)
 *   d_i = D*x_i - S1                                       (= D (x_i - mean))
 *   z_i = d_i / sqrt(V) in Q12 = mbqm(d_i, m_inv, e_inv), where 1/sqrt(V) = m_inv * 2^(e_inv - 31 - 12)
 *         comes from fx_inv_sqrt_q31 (exact integer square root of V normalised to [2^60, 2^62)).
 *   y_i = z_i * gamma_i (+ beta_i) in int64, out = sat16(mbqm64(y, mult, shift)).
 * gamma (D) int16 of scale S_g; beta (D) b64 of scale S_g/4096, or NULL;
 * eps_q = eps / S_in^2 rounded; (mult, shift) = S_g / (4096 S_out).
 * Ranges: 1 <= D <= 4096, eps_q in [0, 2^20].  When V = 0 (constant row,
 * eps_q 0) z = 0.  out may not alias inp. */
typedef struct {
    const int16_t *gamma; /* (D) */
    const int64_t *beta;  /* (D) or NULL */
    int32_t eps_q, mult, shift;
} fx_layernorm_params;
void layernorm_s16(int16_t *out, const int16_t *inp, const fx_layernorm_params *p, int N, int D);
void layernorm_s16_ref(int16_t *out, const int16_t *inp, const fx_layernorm_params *p, int N, int D);

/* SiLU / SwiGLU on s16 (no table: 2^16 entries would not fit).
 * sigmoid_q15(x) in Q15 [0, 32768]: e = fx_exp2_q16(t) = exp(-x) in Q16 with
 * t = mbqm(-x, t_m, t_e) = -x S_x log2(e) in Q16 (saturating at INT32_MAX: sigmoid -> 0),
 * sigmoid = (2^31 + den/2) / den with den = 2^16 + e (rounded half up; den < 2^32, so
 * a 32-bit unsigned division gives the integers of the 64-bit one). */
typedef struct {
    int32_t t_m, t_e; /* the sigmoid's exponent: S_x log2(e) 2^16 */
    int32_t y_m, y_e; /* SiLU: S_x / (2^15 S_y); SwiGLU: S_a S_g / S_y */
} fx_silu_params;
int32_t fx_sigmoid_q15(int32_t x, int32_t t_m, int32_t t_e);
/* out (n) s16 = sat16(mbqm(x * sigmoid_q15(x), y_m, y_e)) (|x sigmoid| <= 2^30); out may alias inp. */
void silu_s16(int16_t *out, const int16_t *inp, size_t n, const fx_silu_params *p);
void silu_s16_ref(int16_t *out, const int16_t *inp, size_t n, const fx_silu_params *p);
/* SwiGLU (spec item 7 FF): inp (N, 2H) s16 = [a | g] (a at S_a, g at S_g);
 * out (N, H) s16 = sat16(mbqm64(RDBPOT(a g sigmoid_q15(g), 15), y_m, y_e));
 * |a g| <= 2^30, |a g sigmoid| <= 2^45.  H >= 1; out may not alias inp. */
void swiglu_s16(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p);
void swiglu_s16_ref(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p);

/* ======================================================================
 * kernels_attn.c — integer softmax, rotary, attention
 * ====================================================================== */

/* Softmax of each row of inp (rows, n) int32 logits; out (rows, n) Q15 int16.
 * t_j = mbqm(sat32(max - x_j), mult, shift) is (max - x_j) * S_in * log2(e) in Q16
 * (the quantiser folds S_in*log2(e)*2^16 into (mult, shift); mult > 0);
 * e_j = 2^(-t_j/2^16) in Q30 = RDBPOT(fx_exp2_neg_q30(t_j mod 2^16), t_j >> 16), 0 when t_j >= 31*2^16;
 * sum = sum_j e_j (int64, >= 2^30: the maximum contributes 2^30);
 * p_j = min((e_j * floor(2^62 / sum) + 2^46) >> 47, 32767).
 * Each row sums to 32768 within n (one reciprocal, rounding per element).
 * Ranges: 1 <= n <= 2^16. */
void softmax_q15(int16_t *out, const int32_t *inp, int rows, int n, int32_t mult, int32_t shift);
void softmax_q15_ref(int16_t *out, const int32_t *inp, int rows, int n, int32_t mult, int32_t shift);

/* Rotary embedding in place (spec step 6): x holds N tokens, token stride `stride`
 * int16 values; each token has `heads` heads of head_dim; in each head the first
 * R dims rotate: for i < R/2, a = x[i], b = x[i + R/2], c = cos_t[pos, i], s = sin_t[pos, i]:
 * x[i] = sat16(RDBPOT(a*c - b*s, 15)), x[i + R/2] = sat16(RDBPOT(b*c + a*s, 15)) (int64 products).
 * cos_t, sin_t (N, R/2) Q15.  R even, 0 <= R <= head_dim (R = 0: nothing). */
void rotary_s16(int16_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads, int head_dim,
                int R);
void rotary_s16_ref(int16_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads,
                    int head_dim, int R);

typedef struct {
    const int16_t *cos_t, *sin_t; /* (N, R/2) Q15 rotary tables; R = 0: no rotary */
    int heads, R;                 /* R even, R <= head_dim = D / heads */
    int score_shift;              /* FXQ_SCORE_SHIFT (8) in the model, in [0, 62] */
    int32_t sm_m, sm_e;           /* softmax_q15 multiplier of the logits (sm_m > 0) */
    int32_t av_m, av_e;           /* P V (P Q15) -> out s16 */
} fx_attention_params;
/* Multi-head self-attention without mask (spec step 7):
 * qkv (N, 3D) s16 = [q | k | v] each (N, heads, head_dim); q and k are rotated in place
 * (rotary_s16; qkv is modified);
 * s_ij = sat32(RDBPOT(sum_d q_id k_jd, score_shift)) (exact int64 sum), P = softmax_q15(s, sm_m, sm_e)
 * per row; out (N, D) s16 = sat16(mbqm64(sum_j P_ij v_jd, av_m, av_e)).
 * (sum_j P_ij <= 2^15 + N, so |sum_j P_ij v_jd| < 2^31 for N <= 4096: exact in int32.)
 * Ranges: 1 <= N <= 4096, heads >= 1, D % heads == 0.
 * scratch: attention_s16_buffer_size(N, D, heads) bytes. */
size_t attention_s16_buffer_size(int N, int D, int heads);
void attention_s16(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D, void *scratch);
void attention_s16_ref(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D, void *scratch);

/* ======================================================================
 * kernels_bf.c — the editing backward's block-floating kernels (fixed/edit.c;
 * doc/fixed-point.md "Editing in integers").  A gradient tensor is int32
 * mantissas g, |g| < 2^FX_BF_BITS after a renormalisation, and one exponent *e
 * (real = g 2^e), in the units of the quantised activation.  Exponents come
 * from the integer data alone (deterministic, bit-exact).
 * ====================================================================== */
#define FX_BF_BITS 28

/* Shift the mantissas g (n) so that max |g| is in [2^(FX_BF_BITS-1), 2^FX_BF_BITS)
 * (RDBPOT right, left exact; all zero: unchanged); *e follows.  |g| < 2^31. */
void bf_renorm_s32(int32_t *g, size_t n, int *e);
void bf_renorm_s32_ref(int32_t *g, size_t n, int *e);

/* A per-channel real multiplier M[o] = m * 2^(x - 31) as the product of up to two
 * (mantissa, exponent) pairs: m1/x1 per channel (or one scalar when per_ch1 is 0),
 * optionally times m2/x2 (same rule; m2 NULL: none), plus extra_e on the exponent;
 * the product of two pairs is m = RDBPOT(m1 m2, 31), x = x1 + x2 (+ extra_e). */
typedef struct {
    const int32_t *m1, *x1, *m2, *x2;
    int per_ch1, per_ch2;
    int extra_e;
} fx_chmul;
void fx_chmul_get(const fx_chmul *c, int o, int32_t *m, int *x);

/* out (C, T) = g (C, T) * M[o] per channel: out[o,t] = RDBPOT(g m[o], 31 + X - x[o]) (0 when
 * that shift is >= 63) with X = max_o x[o] over the non-zero m[o]; *e += X (all m zero:
 * out = 0, *e unchanged).  |g| < 2^FX_BF_BITS (bf_renorm_s32 first); out may alias g. */
void bf_scale_rows_s32(int32_t *out, const int32_t *g, int C, int T, const fx_chmul *cm, int *e);
void bf_scale_rows_s32_ref(int32_t *out, const int32_t *g, int C, int T, const fx_chmul *cm, int *e);

/* Transposed conv, the input gradient of a stride-1 conv1d_s16 with p's w, K, pad, dilation:
 * dx (Cin, T) = RDBPOT(sum_{o,k} w[o,i,k] u[o, t + pad - k dil], s), u (Cout, Tout),
 * Tout = fx_conv1d_out_len(T, K, 1, pad, dil), the int64 sums shifted by the a-priori
 * bound s = max(0, bitlen(max_i sum_{o,k}|w[o,i,k]| * max|u|) - FX_BF_BITS); *e += s.
 * |u| < 2^31, Cout*K < 2^24.  scratch: bf_conv1d_backward_s32_buffer_size(T) bytes. */
size_t bf_conv1d_backward_s32_buffer_size(int T);
void bf_conv1d_backward_s32(int32_t *dx, const int32_t *u, const fx_conv1d_params *p, int Cin, int T, int Cout,
                            int *e, void *scratch);
void bf_conv1d_backward_s32_ref(int32_t *dx, const int32_t *u, const fx_conv1d_params *p, int Cin, int T,
                                int Cout, int *e, void *scratch);

/* The activation backward on g (n) in place from the forward's bits (bit at+i of
 * mask: the activation's input x_i > 0, i.e. its output > 0): 1 -> g, 0 -> 0 (RELU)
 * or sat32(g * leaky_m * 2^(leaky_e - 31)) rounded (LEAKY, RDBPOT; the forward's slope). */
void bf_act_backward_s32(int32_t *g, size_t n, int act, int32_t leaky_m, int32_t leaky_e, const uint8_t *mask,
                         size_t at);
void bf_act_backward_s32_ref(int32_t *g, size_t n, int act, int32_t leaky_m, int32_t leaky_e, const uint8_t *mask,
                             size_t at);

/* a (n), *ea += b (n), eb: both aligned to E = max(*ea, eb) (RDBPOT), summed (sat32),
 * *ea = E, then bf_renorm_s32. */
void bf_add_s32(int32_t *a, int *ea, const int32_t *b, int eb, size_t n);
void bf_add_s32_ref(int32_t *a, int *ea, const int32_t *b, int eb, size_t n);

/* The input gradient of upsample2: dx (C, T) = sat32(g[c, 2t] + g[c, 2t + 1]), g (C, 2T). */
void bf_upsample2_backward_s32(int32_t *dx, const int32_t *g, int C, int T);
void bf_upsample2_backward_s32_ref(int32_t *dx, const int32_t *g, int C, int T);

/* ======================================================================
 * kernels_math.c — integer square roots, exp2, sin/cos, tables
 * ====================================================================== */

/* floor(sqrt(x)), exact, bit by bit (no division, no table). */
uint16_t fx_isqrt32(uint32_t x);
uint32_t fx_isqrt64(uint64_t x);
/* 1/sqrt(v) for v >= 1 as m * 2^(-k): m in (2^30, 2^31) (Q31 mantissa), k = 61 - e/2
 * where v * 2^e in [2^60, 2^62), e even; returns k, writes m.
 * m = round(2^61 / isqrt(v * 2^e)), clamped to 2^31 - 1. */
int fx_inv_sqrt_q31(uint64_t v, int32_t *m);

/* 2^(-f / 2^16) for f in [0, 2^16) in Q30: a 65-entry table of 2^(-j/64)
 * (fx_exp2_table) with linear interpolation on the low 10 bits, RDBPOT. */
extern const int32_t fx_exp2_table[65];
int32_t fx_exp2_neg_q30(int32_t f);
/* 2^(t / 2^16) in Q16 for any int32 t (Q16 exponent): 2^floor * 2^frac with
 * 2^frac = 2 * fx_exp2_neg_q30(2^16 - frac) (Q30, exactly 2^30 for frac 0), then
 * shifted by floor - 14 (RDBPOT right, saturating left): INT32_MAX from t >= 15 * 2^16,
 * 0 far below -16 * 2^16. */
int32_t fx_exp2_q16(int32_t t);
/* sin of a phase (uint32, Q32 turns) in Q15 [-32767, 32767]: a quarter-wave table of
 * sin(j pi / 512), j = 0..256, Q15 (fx_sin_table, the last clamped to 32767),
 * linear interpolation on 16 bits of the remaining 22 (RDBPOT).  cos(p) = sin(p + 2^30). */
extern const int16_t fx_sin_table[257];
int16_t fx_sin_q15(uint32_t phase);
int16_t fx_cos_q15(uint32_t phase);

/* Fourier timestep features (spec step 1): out (2F) Q15 = [cos(2 pi t w_i) | sin(2 pi t w_i)]
 * with the learned frequency w_i in Q26 (w_q26 (F), |w| < 32) and the integer timestep t
 * in [0, 999]: phase = t * w_q26 * 2^6 mod 2^32 (exact, in uint32 arithmetic). */
void fourier_q15(int16_t *out, int32_t t, const int32_t *w_q26, int F);
/* Rotary tables (spec step 6): cos_t, sin_t (N, R/2) Q15 with angle pos * inv_freq_i;
 * the quantiser gives the per-position phase increments inc (R/2) = inv_freq_i / (2 pi) in Q32
 * turns; phase = pos * inc_i mod 2^32 (exact). */
void rotary_tables_q15(int16_t *cos_t, int16_t *sin_t, const uint32_t *inc, int N, int R);

/* ======================================================================
 * kernels_sched.c — sampler arithmetic in int32 Q16 (latents, eps, noise)
 * ====================================================================== */
/* Latents z, noise n and eps are int32 Q16 (the shared generator's
 * mola_randn_q16 is Q16, range [-6, 6); |z| < 32768).  Schedule coefficients
 * are Q30 (sqrt(alpha_bar), sqrt(1 - alpha_bar), in [0, 1]) and Q26
 * (1/sqrt(alpha_bar) < 32, alpha_bar_999 = 0.0047 gives 14.6), supplied by
 * the quantiser as tables indexed by t. */

/* CFG (spec "Classifier-free guidance"): out = sat32(eps_u + RDBPOT((eps_c - eps_u) * scale_q16, 16)),
 * scale_q16 = s * 2^16 (11 -> 720896); n values; out may alias either input. */
void cfg_q16(int32_t *out, const int32_t *eps_c, const int32_t *eps_u, size_t n, int32_t scale_q16);
/* out = sat32(RDBPOT(a * x + b * y, 30)) with a, b Q30 (any int32), x, y int32: the DDIM
 * re-noising z' = sqrt(ab') z0 + sqrt(1-ab') eps, time travel and the editing update. */
void axpby_q30(int32_t *out, int32_t a, const int32_t *x, int32_t b, const int32_t *y, size_t n);
/* One DDIM step, eta 0 (spec "Noise schedule and sampler"):
 * z0 = sat32(RDBPOT(sat32(z_t - RDBPOT(c_eps * eps, 30)) * c_inv, 26))   (z_t - sqrt(1-ab_t) eps) / sqrt(ab_t)
 * z_prev = axpby_q30(a_prev, z0, b_prev, eps)                          sqrt(ab_t') z0 + sqrt(1-ab_t') eps
 * c_eps = sqrt(1-ab_t) Q30, c_inv = 1/sqrt(ab_t) Q26, a_prev = sqrt(ab_t') Q30, b_prev = sqrt(1-ab_t') Q30.
 * z0, z_prev, z_t, eps (n) Q16; z0 or z_prev may be NULL; outputs may alias z_t. */
void ddim_step_q16(int32_t *z0, int32_t *z_prev, const int32_t *z_t, const int32_t *eps, size_t n, int32_t c_eps,
                   int32_t c_inv, int32_t a_prev, int32_t b_prev);

/* The VAE's sampled latent (spec Stage 1 "Sampling"): z = mu + exp(logvar / 2) * n,
 * mu, logvar, noise and z (n) in Q16; exp(logvar/2) = fx_exp2_q16(RDBPOT(logvar * L, 30)) with
 * L = log2(e)/2 in Q30 = 774541002; z = sat32(mu + RDBPOT(sigma * noise, 16)).
 * The noise comes from the shared generator (mola_randn_q16). */
#define FX_LOG2E_HALF_Q30 774541002
void vae_sample_q16(int32_t *z, const int32_t *mu, const int32_t *logvar, const int32_t *noise, size_t n);

/* ======================================================================
 * kernels_gru.c — the GRU step of the integer text encoder (fixed/textenc.c;
 * ref/text/gru.c gru_bi_forward, torch.nn.GRU's gates; doc/fixed-point.md "The integer
 * text encoder")
 * ====================================================================== */
/* Number formats: pre-activations s16 Q11 (FX_GRU_PRE_FRAC: real = q 2^-11, range
 * +-16, where sigmoid and tanh are flat to 1e-7), gates Q15, the state h s16 Q15.
 *   gi (3H) s16 Q11 = W_ih x + b_ih of this token, rows r, z, n (torch's order);
 *   gh (3H) s16 Q11 = linear_s16(h, whh) (b_hh in its bias);
 *   r = sigmoid_q15(gi_r + gh_r), z = sigmoid_q15(gi_z + gh_z)    (fx_sigmoid_q15, sig_m/e)
 *   n = tanh_q15(gi_n + RDBPOT(r gh_n, 15))                       tanh(x) = 2 sigmoid(2x) - 1 (tanh_m/e)
 *   h' = sat16(n + RDBPOT(z (h - n), 15))                          (1 - z) n + z h
 * Ranges: 1 <= H <= 4096; h_out may not alias h.  scratch: gru_step_s16_buffer_size(H). */
#define FX_GRU_PRE_FRAC 11
typedef struct {
    fx_linear_params whh;   /* (3H, H) w8, bias b_hh (3H) b64, output Q11 */
    int32_t sig_m, sig_e;   /* fx_sigmoid_q15 exponent of a Q11 value: 2^-11 log2(e) 2^16 */
    int32_t tanh_m, tanh_e; /* twice that: sigmoid(2x) */
} fx_gru_params;
/* tanh in Q15 of an int32 pre-activation: 2 sigmoid(2x) - 1, clamped to [-32767, 32767]. */
int32_t fx_tanh_q15(int32_t x, int32_t tanh_m, int32_t tanh_e);
size_t gru_step_s16_buffer_size(int H);
void gru_step_s16(int16_t *h_out, const int16_t *h, const int16_t *gi, const fx_gru_params *p, int H,
                  void *scratch);
void gru_step_s16_ref(int16_t *h_out, const int16_t *h, const int16_t *gi, const fx_gru_params *p, int H,
                      void *scratch);

/* ======================================================================
 * kernels_x86.c — the x86-64 host's SIMD level (doc/fixed-point.md "Host SIMD")
 * ====================================================================== */
/* The level the x86 kernels run at: 0 = portable C, 1 = AVX2, 2 = AVX-512 VNNI, the
 * highest the CPU has unless lowered by fx_x86_set_level (clamped to [0, 2] and to
 * the CPU; returns the level now in use).  The CLI and the tests call it for
 * MOLA_X86_LEVEL.  Not x86-64, or make MOLA_KERNELS=ref (no x86 kernels built in): both
 * return -1. */
int fx_x86_level(void);
int fx_x86_set_level(int level);

#endif
