/* kernels_isa.h — which implementation of a kernel runs: the dispatch of fixed_kernels.h.
 *
 * A dispatcher (linear_s16, conv1d_s16, ... in the portable files) calls
 *   KERNEL_ref   under -DMOLA_KERNELS_REF (make MOLA_KERNELS=ref): every kernel is its _ref
 *   KERNEL_mve   FX_ISA_MVE: Cortex-M55 integer Helium (fixed/kernels_mve.c)
 *   KERNEL_dsp   FX_ISA_DSP: Cortex-M4 / M7 / M33 DSP extension (fixed/kernels_dsp.c)
 *   KERNEL_x86   FX_ISA_X86: x86-64 with a run-time choice AVX-512 VNNI / AVX2 / C
 *                (fixed/kernels_x86.c)
 *   KERNEL_c     otherwise: the portable blocked C of kernels_s16.c / kernels_attn.c
 * Every variant computes exactly the integers of KERNEL_ref (the vectors and
 * tests/test_fixed_fuzz.c prove it).
 *
 * FX_ISA_* is defined from the compiler's macros, and only when the file of
 * that ISA is part of the build: the file's commit adds its FX_HAVE_KERNELS_*
 * line below, so a tree without the file still builds (the portable C runs).
 * Internal header: fixed/ sources only.  C99.
 */
#ifndef MOLA_FIXED_KERNELS_ISA_H
#define MOLA_FIXED_KERNELS_ISA_H

#include "fixed_kernels.h"

/* One line per ISA file present in fixed/ (added with the file):
 * #define FX_HAVE_KERNELS_MVE 1
 * #define FX_HAVE_KERNELS_DSP 1
 * #define FX_HAVE_KERNELS_X86 1 */
#define FX_HAVE_KERNELS_DSP 1
#define FX_HAVE_KERNELS_MVE 1
#define FX_HAVE_KERNELS_X86 1

#if !defined(MOLA_KERNELS_REF)
/* MVE: the compiler has it (fixed/kernels_mve.c's vector flags) or the build says the core has
 * it (FX_TARGET_MVE: the rest of fixed/ is built -mgeneral-regs-only, which hides the macro). */
#if defined(FX_HAVE_KERNELS_MVE) && ((defined(__ARM_FEATURE_MVE) && (__ARM_FEATURE_MVE & 1)) || defined(FX_TARGET_MVE))
#define FX_ISA_MVE 1
#elif defined(FX_HAVE_KERNELS_DSP) && defined(__ARM_FEATURE_DSP)
#define FX_ISA_DSP 1
#elif defined(FX_HAVE_KERNELS_X86) && defined(__x86_64__)
#define FX_ISA_X86 1
#endif
#endif

/* FX_HAVE_DSP: fixed/kernels_dsp.c is compiled in (any core with the DSP extension: M4, M7,
 * M33, and M55, whose build runs the DSP file's scalar kernels beside its MVE ones). */
#if !defined(MOLA_KERNELS_REF) && defined(FX_HAVE_KERNELS_DSP) && defined(__ARM_FEATURE_DSP)
#define FX_HAVE_DSP 1
#endif

/* The name of the implementation the dispatchers call (reports, mola conform --verbose). */
#if defined(MOLA_KERNELS_REF)
#define FX_KERNELS_NAME "ref"
#elif defined(FX_ISA_MVE)
#define FX_KERNELS_NAME "mve"
#elif defined(FX_ISA_DSP)
#define FX_KERNELS_NAME "dsp"
#elif defined(FX_ISA_X86)
#define FX_KERNELS_NAME "x86"
#else
#define FX_KERNELS_NAME "c"
#endif

/* ---- the portable variants (kernels_s16.c, kernels_attn.c, kernels_elem.c) ---- */
size_t linear_s16_c_buffer_size(int N, int Din, int Dout);
void linear_s16_c(int16_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                  void *scratch);
void linear_s16_s32_c(int32_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                      void *scratch);
size_t conv1d_s16_c_buffer_size(int Cin, int T, int Cout, const fx_conv1d_params *p);
void conv1d_s16_c(int16_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                  void *scratch);
void conv1d_s16_s32_c(int32_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                      void *scratch);
size_t attention_s16_c_buffer_size(int N, int D, int heads);
void attention_s16_c(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D, void *scratch);
void silu_s16_c(int16_t *out, const int16_t *inp, size_t n, const fx_silu_params *p);
void swiglu_s16_c(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p);

/* ---- the ISA variants: same signatures; *_buffer_size returns 0 when the variant needs none ---- */
#if defined(FX_ISA_MVE) || defined(FX_ISA_DSP) || defined(FX_ISA_X86)
#if defined(FX_ISA_MVE)
#define FX_ISA_FN(name) name##_mve
#elif defined(FX_ISA_DSP)
#define FX_ISA_FN(name) name##_dsp
#else
#define FX_ISA_FN(name) name##_x86
#endif
size_t FX_ISA_FN(linear_s16_buffer_size)(int N, int Din, int Dout);
void FX_ISA_FN(linear_s16)(int16_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                           void *scratch);
void FX_ISA_FN(linear_s16_s32)(int32_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din,
                               int Dout, void *scratch);
size_t FX_ISA_FN(conv1d_s16_buffer_size)(int Cin, int T, int Cout, const fx_conv1d_params *p);
void FX_ISA_FN(conv1d_s16)(int16_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                           void *scratch);
void FX_ISA_FN(conv1d_s16_s32)(int32_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T,
                               int Cout, void *scratch);
size_t FX_ISA_FN(attention_s16_buffer_size)(int N, int D, int heads);
void FX_ISA_FN(attention_s16)(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D,
                              void *scratch);
#endif

/* ---- kernels_dsp.c's variants of the row and elementwise kernels (FX_HAVE_DSP: also on M55) ---- */
#if defined(FX_HAVE_DSP)
size_t linear_s16_buffer_size_dsp(int N, int Din, int Dout);
void linear_s16_dsp(int16_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                    void *scratch);
void linear_s16_s32_dsp(int32_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                        void *scratch);
size_t conv1d_s16_buffer_size_dsp(int Cin, int T, int Cout, const fx_conv1d_params *p);
void conv1d_s16_dsp(int16_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                    void *scratch);
void conv1d_s16_s32_dsp(int32_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                        void *scratch);
size_t attention_s16_buffer_size_dsp(int N, int D, int heads);
void attention_s16_dsp(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D, void *scratch);
/* one softmax_q15 row, the exponentials in ex (n) (the attention of kernels_mve.c shares it) */
void fx_softmax_row_dsp(int16_t *out, int32_t *ex, const int32_t *x, int n, int32_t mult, int32_t shift);
void softmax_q15_dsp(int16_t *out, const int32_t *inp, int rows, int n, int32_t mult, int32_t shift);
void rotary_s16_dsp(int16_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads,
                    int head_dim, int R);
void layernorm_s16_dsp(int16_t *out, const int16_t *inp, const fx_layernorm_params *p, int N, int D);
void add_s16_dsp(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fx_add_params *p);
void swiglu_s16_dsp(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p);
#endif

/* ---- kernels_mve.c's variants of the row and elementwise kernels ---- */
#if defined(FX_ISA_MVE)
void softmax_q15_mve(int16_t *out, const int32_t *inp, int rows, int n, int32_t mult, int32_t shift);
void add_s16_mve(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fx_add_params *p);
void layernorm_s16_mve(int16_t *out, const int16_t *inp, const fx_layernorm_params *p, int N, int D);
void swiglu_s16_mve(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p);
void rotary_s16_mve(int16_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads,
                    int head_dim, int R);
#endif

#if defined(FX_ISA_X86)
/* 0 = C, 1 = AVX2, 2 = AVX-512 VNNI, clamped to what the CPU has; returns the level set
 * (the CLI calls it when MOLA_X86_LEVEL is set). */
int fx_x86_set_level(int level);
/* The elementwise and row kernels of kernels_elem.c / kernels_attn.c on x86-64 (AVX2 at
 * levels 1 and 2; the _ref / _c below that): same signatures as the public ones. */
void add_s16_x86(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fx_add_params *p);
void layernorm_s16_x86(int16_t *out, const int16_t *inp, const fx_layernorm_params *p, int N, int D);
void silu_s16_x86(int16_t *out, const int16_t *inp, size_t n, const fx_silu_params *p);
void swiglu_s16_x86(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p);
void softmax_q15_x86(int16_t *out, const int32_t *inp, int rows, int n, int32_t mult, int32_t shift);
void rotary_s16_x86(int16_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads, int head_dim,
                    int R);
#endif

#endif
