/* fixed_kernels.h — the integer kernels of the fixed-point port, one plain function per op.
 *
 * Number formats (doc/fixed-point.md has the table per tensor of the model):
 *   s8   int8 activation, real = (q - zp) * S, zp in [-128, 127]
 *   w8   int8 weight, symmetric per output channel, q in [-127, 127], zp 0
 *   s16  int16 activation, symmetric, zp 0 (the DiT residual stream)
 *   b32  int32 bias of scale S_in * S_w[o] (b64 for s16 inputs)
 *   (m, e) a requantisation multiplier: int32 Q31 mantissa m in [0, 2^31)
 *        (normally [2^30, 2^31)) and shift e in [-31, 30]; real M = m * 2^(e-31);
 *        applied by mbqm()/mbqm64() of requant.h (double rounding)
 *   Qn   a signed fixed-point number with n fractional bits (Q15: 1.0 = 32768)
 *   phase a uint32 angle in turns, Q32 (2^32 = one full turn = 2 pi rad)
 * Layouts follow ref/kernels.h: conv activations (C, T), tokens (N, D),
 * conv weights (Cout, Cin, K), linear weights (Dout, Din).
 *
 * Every kernel has a plain reference loop (suffix _ref); where a faster
 * formulation exists the unsuffixed function uses it and must be bit-exact
 * with the _ref one (tests/test_fixed_kernels.c checks both against the
 * oracle vectors).  Kernels never allocate: scratch memory comes from the
 * caller, sized in BYTES by the matching *_buffer_size() function, and must
 * be aligned for int32.  Kernels cannot fail: the ranges stated here are
 * preconditions checked by the model code (or fixed/fx_vectors.c) that calls
 * them; inside those ranges no intermediate overflows, and every narrowing
 * saturates.
 */
#ifndef MOLA_FIXED_KERNELS_H
#define MOLA_FIXED_KERNELS_H

#include <stddef.h>
#include <stdint.h>

#include "requant.h"

/* ======================================================================
 * kernels_s8.c — the VAE's int8 kernels and elementwise ops
 * ====================================================================== */

/* Output length (T + 2*pad - dilation*(K-1) - 1) / stride + 1, or 0 if <= 0. */
int fx_conv1d_out_len(int T, int K, int stride, int pad, int dilation);

/* out (Cout, Tout) s8 = clamp(mbqm(acc + bias[o], mult[o], shift[o]) + out_zp, act_min, act_max),
 * acc = sum_{i,k} (inp[i, t*stride - pad + k*dilation] - in_zp) * weight[o, i, k]
 * over in-range taps: padding stands for the value in_zp (i.e. real zero) and
 * adds nothing.  inp (Cin, T) s8 with in_zp; weight (Cout, Cin, K) w8;
 * bias (Cout) b32 or NULL (acc + bias saturates); mult/shift (Cout) per
 * output channel; act_min <= act_max in [-128, 127] (fused ReLU: act_min =
 * out_zp).  Ranges: 1 <= Cin*K <= 65536 (|acc| < 2^31), T >= 1, K >= 1,
 * stride >= 1, dilation >= 1, 0 <= pad.  scratch: conv1d_s8_buffer_size bytes
 * (one im2col column of Cin*K int16 values with the zero point removed). */
size_t conv1d_s8_buffer_size(int Cin, int K);
void conv1d_s8(int8_t *out, const int8_t *inp, const int8_t *weight, const int32_t *bias, const int32_t *mult,
               const int32_t *shift, int Cin, int T, int Cout, int K, int stride, int pad, int dilation,
               int32_t in_zp, int32_t out_zp, int32_t act_min, int32_t act_max, void *scratch);
void conv1d_s8_ref(int8_t *out, const int8_t *inp, const int8_t *weight, const int32_t *bias,
                   const int32_t *mult, const int32_t *shift, int Cin, int T, int Cout, int K, int stride, int pad,
                   int dilation, int32_t in_zp, int32_t out_zp, int32_t act_min, int32_t act_max);

/* out (N, Dout) s8 = clamp(mbqm(acc + bias[o], mult[o], shift[o]) + out_zp, act_min, act_max),
 * acc = sum_i (inp[n, i] - in_zp) * weight[o, i]; inp (N, Din) s8; weight
 * (Dout, Din) w8; bias (Dout) b32 or NULL; per-output-channel mult/shift.
 * Ranges: 1 <= Din <= 32768, N >= 1.  The fast version computes
 * sum x*w - in_zp * sum w with the row sums of the weights in scratch
 * (linear_s8_buffer_size = 4*Dout bytes); both are exact in int32 there. */
size_t linear_s8_buffer_size(int Dout);
void linear_s8(int8_t *out, const int8_t *inp, const int8_t *weight, const int32_t *bias, const int32_t *mult,
               const int32_t *shift, int N, int Din, int Dout, int32_t in_zp, int32_t out_zp, int32_t act_min,
               int32_t act_max, void *scratch);
void linear_s8_ref(int8_t *out, const int8_t *inp, const int8_t *weight, const int32_t *bias,
                   const int32_t *mult, const int32_t *shift, int N, int Din, int Dout, int32_t in_zp,
                   int32_t out_zp, int32_t act_min, int32_t act_max);

/* The same with an s16 output (zp 0): the DiT's projections into its int16
 * residual stream (project_in, to_out, the FF output layer):
 * out = clamp(mbqm(acc + bias[o], mult[o], shift[o]), act_min, act_max), act range in int16.
 * Fast and reference as linear_s8 (same scratch). */
void linear_s8_s16(int16_t *out, const int8_t *inp, const int8_t *weight, const int32_t *bias,
                   const int32_t *mult, const int32_t *shift, int N, int Din, int Dout, int32_t in_zp,
                   int32_t act_min, int32_t act_max, void *scratch);
void linear_s8_s16_ref(int16_t *out, const int8_t *inp, const int8_t *weight, const int32_t *bias,
                       const int32_t *mult, const int32_t *shift, int N, int Din, int Dout, int32_t in_zp,
                       int32_t act_min, int32_t act_max);

/* In place allowed.  ReLU on s8 keeps the quantisation: out = max(inp, zp). */
void relu_s8(int8_t *out, const int8_t *inp, size_t n, int32_t zp);
/* LeakyReLU (TFLM form): v = inp - in_zp; out = sat8(out_zp + mbqm(v, m_pos, e_pos)) for v >= 0,
 * sat8(out_zp + mbqm(v, m_neg, e_neg)) for v < 0, with (m_pos, e_pos) = S_in/S_out and
 * (m_neg, e_neg) = slope*S_in/S_out. */
void leaky_relu_s8(int8_t *out, const int8_t *inp, size_t n, int32_t in_zp, int32_t out_zp, int32_t m_pos,
                   int32_t e_pos, int32_t m_neg, int32_t e_neg);
/* out (C, 2T) = nearest-neighbour upsampling x2 of inp (C, T) (same quantisation). */
void upsample2_s8(int8_t *out, const int8_t *inp, int C, int T);
/* out[i] = table[inp[i] + 128]: any elementwise function of one s8 value
 * (SiLU, sigmoid), table (256) s8 built by the quantiser for the in/out scales. */
void lut_s8(int8_t *out, const int8_t *inp, size_t n, const int8_t *table);
/* SwiGLU on s8 (spec step 7 FF): inp (N, 2H) s8 with in_zp holds a = inp[:, :H] and the gate
 * g = inp[:, H:]; sg = silu_table[g + 128] (s8 with silu_zp);
 * out (N, H) = sat8(out_zp + mbqm((a - in_zp) * (sg - silu_zp), mult, shift)),
 * (mult, shift) = S_in * S_silu / S_out. */
void swiglu_s8(int8_t *out, const int8_t *inp, const int8_t *silu_table, int N, int H, int32_t in_zp,
               int32_t silu_zp, int32_t mult, int32_t shift, int32_t out_zp);
/* Residual add with rescaling (TFLM form), n values, out may alias a or b:
 * a' = mbqm((a - a_zp) * 2^left_shift, a_m, a_e), b' likewise,
 * out = clamp(out_zp + mbqm(a' + b', out_m, out_e), act_min, act_max) (sums saturate).
 * left_shift in [0, 20] (20 for s8, 15 for s16 as in TFLM). */
void add_s8(int8_t *out, const int8_t *a, const int8_t *b, size_t n, int32_t a_zp, int32_t a_m, int32_t a_e,
            int32_t b_zp, int32_t b_m, int32_t b_e, int left_shift, int32_t out_zp, int32_t out_m,
            int32_t out_e, int32_t act_min, int32_t act_max);
/* int32 -> s8: out = clamp(out_zp + mbqm(inp, mult, shift), act_min, act_max). */
void requantize_s8(int8_t *out, const int32_t *inp, size_t n, int32_t mult, int32_t shift, int32_t out_zp,
                   int32_t act_min, int32_t act_max);

/* ======================================================================
 * kernels_s16.c — the DiT's wider kernels (int16 residual stream)
 * ====================================================================== */

/* out (N, Dout) s16 = clamp(mbqm64(acc + bias[o], mult[o], shift[o]), act_min, act_max),
 * acc = sum_i inp[n, i] * weight[o, i] in int64; inp (N, Din) s16 (zp 0);
 * weight (Dout, Din) w8; bias (Dout) int64 or NULL.  Din >= 1 (no overflow
 * below Din = 2^40); act_min <= act_max in [-32768, 32767]. */
void linear_s16(int16_t *out, const int16_t *inp, const int8_t *weight, const int64_t *bias,
                const int32_t *mult, const int32_t *shift, int N, int Din, int Dout, int32_t act_min,
                int32_t act_max);
/* out = a + b with rescaling on s16 (zp 0), as add_s8 (left_shift 15 in TFLM's s16 add). */
void add_s16(int16_t *out, const int16_t *a, const int16_t *b, size_t n, int32_t a_m, int32_t a_e, int32_t b_m,
             int32_t b_e, int left_shift, int32_t out_m, int32_t out_e, int32_t act_min, int32_t act_max);
/* int32 -> s16: out = clamp(mbqm(inp, mult, shift), act_min, act_max). */
void requantize_s16(int16_t *out, const int32_t *inp, size_t n, int32_t mult, int32_t shift, int32_t act_min,
                    int32_t act_max);

/* LayerNorm over the last axis of inp (N, D) s16 (spec step 7: eps 1e-5, gamma, beta 0).
 * Integer mean/variance without division, per row:
 *   S1 = sum x, S2 = sum x^2, V = D*S2 - S1^2 + D^2*eps_q  (= D^2 (var + eps), int64)
 *   d_i = D*x_i - S1                                       (= D (x_i - mean))
 *   z_i = d_i / sqrt(V) in Q12 = mbqm(d_i, m_inv, e_inv), where 1/sqrt(V) = m_inv * 2^(e_inv - 31 - 12)
 *         comes from fx_inv_sqrt_q31 (exact integer square root of V normalised to [2^60, 2^62)).
 *   y_i = z_i * gamma_i (+ beta_i) in int64, requantised by (mult, shift).
 * eps_q = eps / S_in^2 rounded (>= 0); gamma (D) int16 of scale S_g; beta (D) int64
 * of scale S_g/4096, or NULL; (mult, shift) = S_g / (4096 S_out).
 * Ranges: 1 <= D <= 4096, eps_q in [0, 2^20].  When V = 0 (constant row,
 * eps_q 0) z = 0.  Out s8 (with out_zp) or s16 (zp 0); out may not alias inp. */
void layernorm_s16_s8(int8_t *out, const int16_t *inp, const int16_t *gamma, const int64_t *beta, int N, int D,
                      int32_t eps_q, int32_t mult, int32_t shift, int32_t out_zp);
void layernorm_s16(int16_t *out, const int16_t *inp, const int16_t *gamma, const int64_t *beta, int N, int D,
                   int32_t eps_q, int32_t mult, int32_t shift);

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

/* Rotary embedding in place (spec step 6): x rows of N tokens, token stride `stride`
 * int8 values; each token has `heads` heads of head_dim; in each head the first
 * R dims rotate: for i < R/2, a = x[i], b = x[i + R/2], c = cos_t[pos, i], s = sin_t[pos, i]:
 * x[i] = sat8(RDBPOT(a*c - b*s, 15)), x[i + R/2] = sat8(RDBPOT(b*c + a*s, 15)).
 * (Same scale in and out; the quantiser leaves sqrt(2) headroom.)  R even, R <= head_dim. */
void rotary_s8(int8_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads,
               int head_dim, int R);

/* Multi-head self-attention without mask on s8 (spec step 7):
 * qkv (N, 3D) s8, zp 0, = [q | k | v] each (N, heads, head_dim); q and k get
 * rotary_s8 in place (qkv is modified, tables (N, R/2) Q15; R = 0: none);
 * scores s_ij = sum_d q_id k_jd (int32), P = softmax_q15(s, sm_mult, sm_shift)
 * ((sm_mult, sm_shift) = S_q S_k / sqrt(head_dim) * log2(e) * 2^16);
 * acc = sum_j P_ij v_jd (int32, |acc| < (2^15 + N) * 128);
 * out (N, D) s8 = sat8(out_zp + mbqm(acc, out_mult, out_shift)), (out_mult, out_shift) = S_v / (2^15 S_out).
 * Ranges: 1 <= N <= 4096, head_dim*128*128 < 2^31.  scratch: attention_s8_buffer_size(N)
 * bytes (one row of int32 scores and one of Q15 probabilities). */
size_t attention_s8_buffer_size(int N);
void attention_s8(int8_t *out, int8_t *qkv, const int16_t *cos_t, const int16_t *sin_t, int N, int D, int heads,
                  int R, int32_t sm_mult, int32_t sm_shift, int32_t out_mult, int32_t out_shift, int32_t out_zp,
                  void *scratch);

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

#endif
