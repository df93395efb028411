/* kernels_s16.c — linear and conv1d on s16 activations and w8 weights: the plain
 * reference loops, the portable blocked versions and the dispatchers
 * (formats and ranges: fixed_kernels.h; dispatch: kernels_isa.h). */
#include "kernels_impl.h"
#include "kernels_isa.h"

/* Tamper switch of the kernel tests (tests/cli_kernels.sh): -DFX_TAMPER_LINEAR starts
 * the portable linear's accumulators at 64 instead of 0, -DFX_TAMPER_CONV the portable
 * conv's; the vectors of exactly that kernel must then fail, by name.  Never set in a build. */
#ifdef FX_TAMPER_LINEAR
#define LINEAR_ACC0 64
#else
#define LINEAR_ACC0 0
#endif
#ifdef FX_TAMPER_CONV
#define CONV_ACC0 64
#else
#define CONV_ACC0 0
#endif

int fx_conv1d_out_len(int T, int K, int stride, int pad, int dilation)
{
    const long span = (long)T + 2L * pad - (long)dilation * (K - 1) - 1;
    if (span < 0 || stride < 1) return 0;
    return (int)(span / stride + 1);
}

/* ---- reference loops ------------------------------------------------------------ */

/* One of out16 / out32 (the other NULL). */
static void linear_ref(int16_t *out16, int32_t *out32, const int16_t *inp, const fx_linear_params *p, int N, int Din,
                       int Dout)
{
    for (int n = 0; n < N; n++) {
        const int16_t *x = inp + (size_t)n * (size_t)Din; // (Din)
        for (int o = 0; o < Dout; o++) {
            const int8_t *w = p->w + (size_t)o * (size_t)Din; // (Din)
            int64_t acc = 0; // each product |.| <= 2^22: exact below Din = 2^41
            for (int i = 0; i < Din; i++) acc += (int32_t)x[i] * (int32_t)w[i];
            const int32_t v = fx_linear_out(acc, p, o);
            if (out16) out16[(size_t)n * (size_t)Dout + (size_t)o] = (int16_t)v;
            else out32[(size_t)n * (size_t)Dout + (size_t)o] = v;
        }
    }
}

void linear_s16_ref(int16_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout)
{
    linear_ref(out, NULL, inp, p, N, Din, Dout);
}

void linear_s16_s32_ref(int32_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout)
{
    linear_ref(NULL, out, inp, p, N, Din, Dout);
}

static void conv_ref(int16_t *out16, int32_t *out32, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T,
                     int Cout)
{
    const int K = p->K, Tout = fx_conv1d_out_len(T, K, p->stride, p->pad, p->dilation);
    size_t cs, ts;
    fx_conv_strides(p, Tout, &cs, &ts);
    for (int o = 0; o < Cout; o++) {
        for (int t = 0; t < Tout; t++) {
            int64_t acc = 0; // |acc| <= Cin*K * 2^22
            for (int i = 0; i < Cin; i++) {
                for (int k = 0; k < K; k++) {
                    const long ti = (long)t * p->stride - p->pad + (long)k * p->dilation;
                    if (ti < 0 || ti >= T) continue; // zero padding
                    acc += (int32_t)inp[(size_t)i * (size_t)T + (size_t)ti] * (int32_t)p->w[((size_t)o * (size_t)Cin + (size_t)i) * (size_t)K + (size_t)k];
                }
            }
            const int32_t v = fx_conv_out(acc, p, o);
            if (out16) out16[(size_t)o * cs + (size_t)t * ts] = (int16_t)v;
            else out32[(size_t)o * cs + (size_t)t * ts] = v;
        }
    }
}

void conv1d_s16_ref(int16_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout)
{
    conv_ref(out, NULL, inp, p, Cin, T, Cout);
}

void conv1d_s16_s32_ref(int32_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout)
{
    conv_ref(NULL, out, inp, p, Cin, T, Cout);
}

/* ---- portable blocked versions ---------------------------------------------------- */

/* The 2 x 2 register block: a[2r + c] = sum_i x_r[i] w_c[i] + acc0 for two input rows and two
 * weight rows of length n, in int32 partial sums of FX_ACC_CHUNK products widened per chunk
 * (exact: fixed_kernels.h).  Four loads feed four multiply-accumulates. */
static void mac_2x2(int64_t a[4], const int16_t *x0, const int16_t *x1, const int8_t *w0, const int8_t *w1, int n,
                    int64_t acc0)
{
    int64_t a00 = acc0, a01 = acc0, a10 = acc0, a11 = acc0;
    for (int i0 = 0; i0 < n; i0 += FX_ACC_CHUNK) {
        const int i1 = n - i0 < FX_ACC_CHUNK ? n : i0 + FX_ACC_CHUNK;
        int32_t s00 = 0, s01 = 0, s10 = 0, s11 = 0;
        for (int i = i0; i < i1; i++) {
            const int32_t u0 = x0[i], u1 = x1[i], v0 = w0[i], v1 = w1[i];
            s00 += u0 * v0;
            s01 += u0 * v1;
            s10 += u1 * v0;
            s11 += u1 * v1;
        }
        a00 += s00;
        a01 += s01;
        a10 += s10;
        a11 += s11;
    }
    a[0] = a00;
    a[1] = a01;
    a[2] = a10;
    a[3] = a11;
}

/* Rows n, n+1 of the input against outputs o, o+1; an odd last row / output repeats the
 * previous one in the block and its result is dropped. */
static void linear_c(int16_t *out16, int32_t *out32, const int16_t *inp, const fx_linear_params *p, int N, int Din,
                     int Dout)
{
    for (int n = 0; n < N; n += 2) {
        const int nr = N - n < 2 ? 1 : 2;
        const int16_t *x0 = inp + (size_t)n * (size_t)Din, *x1 = x0 + (size_t)(nr - 1) * (size_t)Din; // (Din)
        for (int o = 0; o < Dout; o += 2) {
            const int nc = Dout - o < 2 ? 1 : 2;
            const int8_t *w0 = p->w + (size_t)o * (size_t)Din, *w1 = w0 + (size_t)(nc - 1) * (size_t)Din; // (Din)
            int64_t a[4];
            mac_2x2(a, x0, x1, w0, w1, Din, LINEAR_ACC0);
            for (int r = 0; r < nr; r++)
                for (int c = 0; c < nc; c++) {
                    const int32_t v = fx_linear_out(a[2 * r + c], p, o + c);
                    const size_t at = (size_t)(n + r) * (size_t)Dout + (size_t)(o + c);
                    if (out16) out16[at] = (int16_t)v;
                    else out32[at] = v;
                }
        }
    }
}

size_t linear_s16_c_buffer_size(int N, int Din, int Dout)
{
    (void)N, (void)Din, (void)Dout;
    return 0;
}

void linear_s16_c(int16_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                  void *scratch)
{
    (void)scratch;
    linear_c(out, NULL, inp, p, N, Din, Dout);
}

void linear_s16_s32_c(int32_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                      void *scratch)
{
    (void)scratch;
    linear_c(NULL, out, inp, p, N, Din, Dout);
}

/* im2col two output columns t, t+1 (CMSIS-NN's arm_convolve_s8 idea) into scratch, then the
 * 2 x 2 block of linear_c over (columns, output channels): the inner loop is a plain dot
 * product of a column with a contiguous weight row (Cin*K). */
size_t conv1d_s16_c_buffer_size(int Cin, int T, int Cout, const fx_conv1d_params *p)
{
    (void)T, (void)Cout;
    return 2u * (size_t)Cin * (size_t)p->K * sizeof(int16_t);
}

static void conv_c(int16_t *out16, int32_t *out32, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T,
                   int Cout, void *scratch)
{
    const int CK = Cin * p->K, Tout = fx_conv1d_out_len(T, p->K, p->stride, p->pad, p->dilation);
    size_t cs, ts;
    fx_conv_strides(p, Tout, &cs, &ts);
    int16_t *col0 = (int16_t *)scratch, *col1 = col0 + CK; // (Cin, K) each
    for (int t = 0; t < Tout; t += 2) {
        const int nr = Tout - t < 2 ? 1 : 2;
        fx_im2col_s16(col0, inp, Cin, T, p, t);
        if (nr == 2) fx_im2col_s16(col1, inp, Cin, T, p, t + 1);
        const int16_t *c1 = nr == 2 ? col1 : col0;
        for (int o = 0; o < Cout; o += 2) {
            const int nc = Cout - o < 2 ? 1 : 2;
            const int8_t *w0 = p->w + (size_t)o * (size_t)CK, *w1 = w0 + (size_t)(nc - 1) * (size_t)CK; // (Cin, K)
            int64_t a[4];
            mac_2x2(a, col0, c1, w0, w1, CK, CONV_ACC0);
            for (int r = 0; r < nr; r++)
                for (int c = 0; c < nc; c++) {
                    const int32_t v = fx_conv_out(a[2 * r + c], p, o + c);
                    const size_t at = (size_t)(o + c) * cs + (size_t)(t + r) * ts;
                    if (out16) out16[at] = (int16_t)v;
                    else out32[at] = v;
                }
        }
    }
}

void conv1d_s16_c(int16_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                  void *scratch)
{
    conv_c(out, NULL, inp, p, Cin, T, Cout, scratch);
}

void conv1d_s16_s32_c(int32_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                      void *scratch)
{
    conv_c(NULL, out, inp, p, Cin, T, Cout, scratch);
}

/* ---- dispatchers (kernels_isa.h) ------------------------------------------------------ */

#if defined(FX_ISA_FN)
static size_t max_size(size_t a, size_t b) { return a > b ? a : b; }
#endif

size_t linear_s16_buffer_size(int N, int Din, int Dout)
{
    size_t s = linear_s16_c_buffer_size(N, Din, Dout);
#if defined(FX_ISA_FN)
    s = max_size(s, FX_ISA_FN(linear_s16_buffer_size)(N, Din, Dout));
#endif
    return s;
}

void linear_s16(int16_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                void *scratch)
{
#if defined(MOLA_KERNELS_REF)
    linear_s16_ref(out, inp, p, N, Din, Dout);
#elif defined(FX_ISA_FN)
    FX_ISA_FN(linear_s16)(out, inp, p, N, Din, Dout, scratch);
#else
    linear_s16_c(out, inp, p, N, Din, Dout, scratch);
#endif
}

void linear_s16_s32(int32_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                    void *scratch)
{
#if defined(MOLA_KERNELS_REF)
    linear_s16_s32_ref(out, inp, p, N, Din, Dout);
#elif defined(FX_ISA_FN)
    FX_ISA_FN(linear_s16_s32)(out, inp, p, N, Din, Dout, scratch);
#else
    linear_s16_s32_c(out, inp, p, N, Din, Dout, scratch);
#endif
}

size_t conv1d_s16_buffer_size(int Cin, int T, int Cout, const fx_conv1d_params *p)
{
    size_t s = conv1d_s16_c_buffer_size(Cin, T, Cout, p);
#if defined(FX_ISA_FN)
    s = max_size(s, FX_ISA_FN(conv1d_s16_buffer_size)(Cin, T, Cout, p));
#endif
    return s;
}

void conv1d_s16(int16_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                void *scratch)
{
#if defined(MOLA_KERNELS_REF)
    conv1d_s16_ref(out, inp, p, Cin, T, Cout);
#elif defined(FX_ISA_FN)
    FX_ISA_FN(conv1d_s16)(out, inp, p, Cin, T, Cout, scratch);
#else
    conv1d_s16_c(out, inp, p, Cin, T, Cout, scratch);
#endif
}

void conv1d_s16_s32(int32_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                    void *scratch)
{
#if defined(MOLA_KERNELS_REF)
    conv1d_s16_s32_ref(out, inp, p, Cin, T, Cout);
#elif defined(FX_ISA_FN)
    FX_ISA_FN(conv1d_s16_s32)(out, inp, p, Cin, T, Cout, scratch);
#else
    conv1d_s16_s32_c(out, inp, p, Cin, T, Cout, scratch);
#endif
}
