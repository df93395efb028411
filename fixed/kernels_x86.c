/* kernels_x86.c — the x86-64 host versions of the s16 kernels: AVX2 and AVX-512 VNNI,
 * chosen at run time (formats and ranges: fixed_kernels.h; dispatch: kernels_isa.h;
 * doc/fixed-point.md "Host SIMD").
 *
 * Levels: 0 = the portable C (kernels_s16.c, ...), 1 = AVX2 (vpmaddwd), 2 = AVX-512 VNNI
 * (vpdpwssd) with AVX-512 F/BW/VL, taken from the CPU (cpuid, through
 * __builtin_cpu_supports) and lowered by fx_x86_set_level (the CLI and the tests read
 * MOLA_X86_LEVEL; fixed/ reads no environment).  Each vector function carries a
 * target attribute, so the file builds for baseline x86-64 and runs anywhere.
 *
 * The integers are the _ref ones by construction:
 *   - every multiply-accumulate is an exact int32 sum of at most FX_ACC_CHUNK
 *     products of at most 2^22 (s16 x w8: |x| <= 32768, w = -128 allowed), widened to
 *     int64 per chunk; vpmaddwd / vpdpwssd add two products per int32 lane;
 *   - the requantisation is requant.h's double rounding written lane by lane on
 *     int64 (srdhm64 as floor((x q + 2^30) / 2^31) from two 32 x 32 -> 64 products,
 *     rdbpot64 with the same mask / threshold test), for the documented ranges
 *     (q in [0, 2^31), shift in [-31, 30]); a call outside them (a negative
 *     multiplier, a bias beyond 2^62) runs the portable C;
 *   - s16 x s16 products (the attention scores, up to 2^30) are split as
 *     k = 256 kh + kl (kh = k >> 8 in [-128, 127], kl = k & 255), two int32 sums of
 *     products below 2^23 recombined in int64.
 * No floating point: only integer vector instructions (tests/cli_x86.sh checks the
 * object with objdump), no float type here.  No allocation: scratch comes from the
 * caller (the *_buffer_size functions).  C99 + GNU attributes and intrinsics.
 */
#include <string.h>

#include "kernels_impl.h"
#include "kernels_isa.h"

#if defined(FX_ISA_X86) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>

#define X86_AVX2 __attribute__((target("avx2")))
#define X86_AVX512 __attribute__((target("avx2,avx512f,avx512bw,avx512vl,avx512vnni")))
#define INL static inline __attribute__((always_inline))

/* ---- the level ------------------------------------------------------------------ */

static int x86_cap = 2; /* the highest level allowed (fx_x86_set_level) */

static int cpu_level(void)
{
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
        __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512vnni"))
        return 2;
    return __builtin_cpu_supports("avx2") ? 1 : 0;
}

int fx_x86_level(void)
{
    const int c = cpu_level();
    return x86_cap < c ? x86_cap : c;
}

int fx_x86_set_level(int level)
{
    x86_cap = level < 0 ? 0 : level > 2 ? 2 : level;
    return fx_x86_level();
}

/* ---- small helpers ------------------------------------------------------------------ */

static void *align64(void *p) { return (void *)(((uintptr_t)p + 63u) & ~(uintptr_t)63u); }
static int imin(int a, int b) { return a < b ? a : b; }
static int32_t ld_pair(const int16_t *p) /* two adjacent int16 as one int32 lane */
{
    int32_t v;
    memcpy(&v, p, sizeof v);
    return v;
}

/* The requantisation constants of up to 64 output channels, one int64 lane each:
 * x -> sat32(rdbpot64(srdhm64(sat_shl_s64(x + bias, left), q), e)), i.e. mbqm64 of
 * requant.h with shift = left - e. */
typedef struct {
    int64_t bias[64], q[64], left[64], e[64], mask[64], half[64];
} rq_panel;

static void rq_set(rq_panel *c, int l, int64_t bias, int32_t mult, int32_t shift)
{
    const int e = shift < 0 ? -shift : 0;
    c->bias[l] = bias;
    c->q[l] = mult;
    c->left[l] = shift > 0 ? shift : 0;
    c->e[l] = e;
    c->mask[l] = (int64_t)(((uint64_t)1 << e) - 1u);
    c->half[l] = c->mask[l] >> 1;
}

/* The vector epilogue needs q in [0, 2^31), shift in [-31, 30] and a bias that cannot
 * saturate the sum (|acc| < 2^39 for Din <= 65536): else the call runs the portable C. */
static int rq_ok(const int64_t *bias, const int32_t *mult, const int32_t *shift, int n)
{
    const int64_t lim = (int64_t)1 << 62;
    for (int o = 0; o < n; o++) {
        if (mult[o] < 0 || shift[o] < -31 || shift[o] > 30) return 0;
        if (bias && (bias[o] > lim || bias[o] < -lim)) return 0;
    }
    return 1;
}

/* ======================================================================================
 * AVX-512 VNNI
 * ====================================================================================== */

/* requant.h's mbqm64 after the bias, on 8 int64 lanes, saturated to int32:
 * srdhm64(y, q) = floor((y q + 2^30) / 2^31) for q >= 0 (both of its roundings: ties
 * toward +inf), from y = yh 2^32 + yl: 2 yh q + floor((yl q + 2^30) / 2^31), exact for
 * every int64 y; rdbpot64(z, e) = floor(z / 2^e) + ((z & mask) > mask/2 + (z < 0)). */
X86_AVX512 INL __m256i rq8_512(__m512i x, const rq_panel *c, int l, int has_left)
{
    const __m512i q = _mm512_loadu_si512(c->q + l);
    x = _mm512_add_epi64(x, _mm512_loadu_si512(c->bias + l));
    if (has_left) { /* sat_shl_s64: where the shift overflows, INT64_MIN / INT64_MAX */
        const __m512i left = _mm512_loadu_si512(c->left + l), y = _mm512_sllv_epi64(x, left);
        const __mmask8 ok = _mm512_cmpeq_epi64_mask(_mm512_srav_epi64(y, left), x);
        const __m512i sat = _mm512_xor_si512(_mm512_srai_epi64(x, 63), _mm512_set1_epi64(INT64_MAX));
        x = _mm512_mask_blend_epi64(ok, sat, y);
    }
    const __m512i hi = _mm512_mul_epi32(_mm512_srai_epi64(x, 32), q);
    const __m512i lo = _mm512_add_epi64(_mm512_mul_epu32(x, q), _mm512_set1_epi64((int64_t)1 << 30));
    const __m512i z = _mm512_add_epi64(_mm512_add_epi64(hi, hi), _mm512_srli_epi64(lo, 31));
    const __m512i rem = _mm512_and_si512(z, _mm512_loadu_si512(c->mask + l));
    const __m512i thr = _mm512_sub_epi64(_mm512_loadu_si512(c->half + l), _mm512_srai_epi64(z, 63));
    const __m512i fl = _mm512_srav_epi64(z, _mm512_loadu_si512(c->e + l));
    const __m512i r = _mm512_mask_sub_epi64(fl, _mm512_cmpgt_epu64_mask(rem, thr), fl, _mm512_set1_epi64(-1));
    return _mm512_cvtsepi64_epi32(r);
}

/* 16 sums (lanes l .. l+15 of the panel), int32 (acc) or int64 (acc64 != NULL), ->
 * clamped int32. */
X86_AVX512 INL __m512i rq16_512(__m512i acc, const int64_t *acc64, const rq_panel *c, int l, int has_left,
                                __m512i lo, __m512i hi)
{
    const __m512i x0 = acc64 ? _mm512_loadu_si512(acc64) : _mm512_cvtepi32_epi64(_mm512_castsi512_si256(acc));
    const __m512i x1 = acc64 ? _mm512_loadu_si512(acc64 + 8) : _mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(acc, 1));
    const __m256i a = rq8_512(x0, c, l, has_left), b = rq8_512(x1, c, l + 8, has_left);
    const __m512i v = _mm512_inserti64x4(_mm512_castsi256_si512(a), b, 1);
    return _mm512_min_epi32(_mm512_max_epi32(v, lo), hi);
}

/* In place transpose of 16 x 16 int32 (r[i] lane j <-> r[j] lane i). */
X86_AVX512 INL void transpose16_512(__m512i r[16])
{
    __m512i t[16];
#pragma GCC unroll 8
    for (int i = 0; i < 16; i += 2) {
        t[i] = _mm512_unpacklo_epi32(r[i], r[i + 1]);
        t[i + 1] = _mm512_unpackhi_epi32(r[i], r[i + 1]);
    }
#pragma GCC unroll 4
    for (int i = 0; i < 16; i += 4) {
        r[i] = _mm512_unpacklo_epi64(t[i], t[i + 2]);
        r[i + 1] = _mm512_unpackhi_epi64(t[i], t[i + 2]);
        r[i + 2] = _mm512_unpacklo_epi64(t[i + 1], t[i + 3]);
        r[i + 3] = _mm512_unpackhi_epi64(t[i + 1], t[i + 3]);
    }
#pragma GCC unroll 4
    for (int i = 0; i < 4; i++) {
        t[i] = _mm512_shuffle_i32x4(r[i], r[i + 4], 0x88);
        t[i + 4] = _mm512_shuffle_i32x4(r[i], r[i + 4], 0xdd);
        t[i + 8] = _mm512_shuffle_i32x4(r[i + 8], r[i + 12], 0x88);
        t[i + 12] = _mm512_shuffle_i32x4(r[i + 8], r[i + 12], 0xdd);
    }
#pragma GCC unroll 8
    for (int i = 0; i < 8; i++) {
        r[i] = _mm512_shuffle_i32x4(t[i], t[i + 8], 0x88);
        r[i + 8] = _mm512_shuffle_i32x4(t[i], t[i + 8], 0xdd);
    }
}

/* Pack the weight rows o0 .. o0+63 of w (Dout, Din) w8 as pk (P, 64, 2) int16,
 * pk[p][l][s] = w[o0 + l][2p + s] (0 past Din or Dout), P = ceil(Din / 2): each
 * 64-byte line is one int32 pair of 16 outputs, what vpdpwssd multiplies by a
 * broadcast input pair.  16 x 16 transposes of sign-extended pairs. */
X86_AVX512 static void pack_w_512(int16_t *pk, const int8_t *w, int Din, int Dout, int o0)
{
    const int P = (Din + 1) / 2;
    for (int p0 = 0; p0 < P; p0 += 16) {
        const int i0 = 2 * p0, n = imin(Din - i0, 32);
        const __mmask32 m = n >= 32 ? 0xffffffffu : ((1u << n) - 1u);
        for (int g = 0; g < 4; g++) {
            __m512i r[16];
#pragma GCC unroll 16
            for (int l = 0; l < 16; l++) {
                const int o = o0 + 16 * g + l;
                r[l] = o < Dout ? _mm512_cvtepi8_epi16(_mm256_maskz_loadu_epi8(m, w + (size_t)o * Din + i0))
                                : _mm512_setzero_si512();
            }
            transpose16_512(r);
            for (int pp = 0; pp < 16 && p0 + pp < P; pp++)
                _mm512_storeu_si512(pk + ((size_t)(p0 + pp) * 64 + 16 * g) * 2, r[pp]);
        }
    }
}

/* The micro-kernel of every GEMM-like kernel here: for r < R, v < V,
 *   acc[r][v] += sum_{pa <= p < pb} pair(b + r ldb, p) . pk[p][16 v .. 16 v + 15]
 * (pair(x, p) = x[2p], x[2p+1] broadcast as one int32; pk (P, 16 V, 2)).
 * The R x V accumulators stay in registers (R V <= 24). */
X86_AVX512 INL void mac_512(const int R, const int V, __m512i acc[6][4], const int16_t *b, size_t ldb,
                            const int16_t *pk, int pa, int pb)
{
    for (int p = pa; p < pb; p++) {
        __m512i w[4];
#pragma GCC unroll 4
        for (int v = 0; v < V; v++) w[v] = _mm512_loadu_si512(pk + ((size_t)p * 16 * V + 16 * v) * 2);
#pragma GCC unroll 6
        for (int r = 0; r < R; r++) {
            const __m512i x = _mm512_set1_epi32(ld_pair(b + r * ldb + 2 * p));
#pragma GCC unroll 4
            for (int v = 0; v < V; v++) acc[r][v] = _mm512_dpwssd_epi32(acc[r][v], x, w[v]);
        }
    }
}

/* The last input of an odd-length row (its pair partner is 0 in pk). */
X86_AVX512 INL void mac_512_odd(const int R, const int V, __m512i acc[6][4], const int16_t *b, size_t ldb,
                                const int16_t *pk, int p)
{
    __m512i w[4];
#pragma GCC unroll 4
    for (int v = 0; v < V; v++) w[v] = _mm512_loadu_si512(pk + ((size_t)p * 16 * V + 16 * v) * 2);
#pragma GCC unroll 6
    for (int r = 0; r < R; r++) {
        const __m512i x = _mm512_set1_epi32((uint16_t)b[r * ldb + 2 * p]);
#pragma GCC unroll 4
        for (int v = 0; v < V; v++) acc[r][v] = _mm512_dpwssd_epi32(acc[r][v], x, w[v]);
    }
}

/* R x V blocks of sums over rows of length n: int32 in acc when n <= FX_ACC_CHUNK
 * (returns 0), else int32 chunks of FX_ACC_CHUNK products per lane (2 per pair)
 * widened into acc64 (returns 1). */
#define PAIR_CHUNK (FX_ACC_CHUNK / 2)
X86_AVX512 INL int sums_512(const int R, const int V, __m512i acc[6][4], int64_t acc64[6][64], const int16_t *b,
                            size_t ldb, const int16_t *pk, int n)
{
    const int Pe = n / 2;
#pragma GCC unroll 6
    for (int r = 0; r < R; r++)
#pragma GCC unroll 4
        for (int v = 0; v < V; v++) acc[r][v] = _mm512_setzero_si512();
    if (n <= FX_ACC_CHUNK) {
        mac_512(R, V, acc, b, ldb, pk, 0, Pe);
        if (n & 1) mac_512_odd(R, V, acc, b, ldb, pk, Pe);
        return 0;
    }
    for (int r = 0; r < R; r++) memset(acc64[r], 0, sizeof(int64_t) * 16 * (size_t)V);
    const int nch = (Pe + PAIR_CHUNK - 1) / PAIR_CHUNK + (n & 1);
    for (int ch = 0; ch < nch; ch++) {
        const int pa = ch * PAIR_CHUNK;
        if (pa < Pe) mac_512(R, V, acc, b, ldb, pk, pa, imin(pa + PAIR_CHUNK, Pe));
        else mac_512_odd(R, V, acc, b, ldb, pk, Pe); /* the odd last input: a chunk of its own */
#pragma GCC unroll 6
        for (int r = 0; r < R; r++)
#pragma GCC unroll 4
            for (int v = 0; v < V; v++) {
                int64_t *a = acc64[r] + 16 * v;
                const __m512i s0 = _mm512_cvtepi32_epi64(_mm512_castsi512_si256(acc[r][v]));
                const __m512i s1 = _mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(acc[r][v], 1));
                _mm512_storeu_si512(a, _mm512_add_epi64(_mm512_loadu_si512(a), s0));
                _mm512_storeu_si512(a + 8, _mm512_add_epi64(_mm512_loadu_si512(a + 8), s1));
                acc[r][v] = _mm512_setzero_si512();
            }
    }
    return 1;
}

/* ---- linear ------------------------------------------------------------------------------ */

/* R input rows n0 .. n0+R-1 against the packed panel of outputs o0 .. o0+63. */
X86_AVX512 INL void linear_blk_512(const int R, int16_t *o16, int32_t *o32, const int16_t *x, int Din, int Dout,
                                   const int16_t *pk, const rq_panel *c, int has_left, int n0, int o0, int32_t amin,
                                   int32_t amax)
{
    __m512i acc[6][4];
    int64_t acc64[6][64];
    const int wide = sums_512(R, 4, acc, acc64, x + (size_t)n0 * Din, (size_t)Din, pk, Din);
    const __m512i lo = _mm512_set1_epi32(amin), hi = _mm512_set1_epi32(amax);
#pragma GCC unroll 6
    for (int r = 0; r < R; r++)
#pragma GCC unroll 4
        for (int v = 0; v < 4; v++) {
            const int o = o0 + 16 * v;
            if (o >= Dout) break;
            const __mmask16 m = Dout - o >= 16 ? 0xffff : (__mmask16)((1u << (Dout - o)) - 1u);
            const __m512i y = rq16_512(acc[r][v], wide ? acc64[r] + 16 * v : NULL, c, 16 * v, has_left, lo, hi);
            const size_t at = (size_t)(n0 + r) * Dout + (size_t)o;
            if (o16) _mm256_mask_storeu_epi16(o16 + at, m, _mm512_cvtsepi32_epi16(y));
            else _mm512_mask_storeu_epi32(o32 + at, m, y);
        }
}

/* Few rows (the timestep and text MLPs: N = 1) do not repay packing: dot products
 * 32 inputs at a time, the weights sign-extended as they are loaded. */
X86_AVX512 static void linear_dot_512(int16_t *o16, int32_t *o32, const int16_t *inp, const fx_linear_params *p,
                                      int N, int Din, int Dout)
{
    for (int n = 0; n < N; n++) {
        const int16_t *x = inp + (size_t)n * Din; // (Din)
        for (int o = 0; o < Dout; o++) {
            const int8_t *w = p->w + (size_t)o * Din; // (Din)
            int64_t acc = 0;
            for (int i0 = 0; i0 < Din; i0 += 8 * FX_ACC_CHUNK) { /* 2048 inputs: 128 products per lane */
                const int i1 = imin(Din, i0 + 8 * FX_ACC_CHUNK);
                __m512i s = _mm512_setzero_si512(); /* |lane| <= 128 * 2^22 = 2^29 */
                for (int i = i0; i < i1; i += 32) {
                    const __mmask32 m = i1 - i >= 32 ? 0xffffffffu : ((1u << (i1 - i)) - 1u);
                    const __m512i xv = _mm512_maskz_loadu_epi16(m, x + i);
                    const __m512i wv = _mm512_cvtepi8_epi16(_mm256_maskz_loadu_epi8(m, w + i));
                    s = _mm512_dpwssd_epi32(s, xv, wv);
                }
                const __m512i s64 = _mm512_add_epi64(_mm512_cvtepi32_epi64(_mm512_castsi512_si256(s)),
                                                     _mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(s, 1)));
                acc += _mm512_reduce_add_epi64(s64);
            }
            const int32_t v = fx_linear_out(acc, p, o);
            if (o16) o16[(size_t)n * Dout + o] = (int16_t)v;
            else o32[(size_t)n * Dout + o] = v;
        }
    }
}

#define LIN_PACK_MAX_DIN 4096 /* the packed panel: 64 x Din int16 <= 512 KiB */
#define LIN_MIN_N 3           /* fewer rows: linear_dot */

#define BLK_CASES(F, ...)                                                                                          \
    switch (R) {                                                                                                   \
    case 6: F(6, __VA_ARGS__); break;                                                                              \
    case 5: F(5, __VA_ARGS__); break;                                                                              \
    case 4: F(4, __VA_ARGS__); break;                                                                              \
    case 3: F(3, __VA_ARGS__); break;                                                                              \
    case 2: F(2, __VA_ARGS__); break;                                                                              \
    default: F(1, __VA_ARGS__); break;                                                                             \
    }

X86_AVX512 static void linear_512(int16_t *o16, int32_t *o32, const int16_t *inp, const fx_linear_params *p, int N,
                                  int Din, int Dout, void *scratch)
{
    if (N < LIN_MIN_N || Din > LIN_PACK_MAX_DIN) {
        linear_dot_512(o16, o32, inp, p, N, Din, Dout);
        return;
    }
    int16_t *pk = (int16_t *)align64(scratch); // (P, 64, 2)
    rq_panel c;
    int has_left = 0;
    for (int o = 0; o < Dout; o++) has_left |= p->shift[o] > 0;
    for (int o0 = 0; o0 < Dout; o0 += 64) {
        pack_w_512(pk, p->w, Din, Dout, o0);
        for (int l = 0; l < 64; l++) {
            const int o = o0 + l < Dout ? o0 + l : o0; /* lanes past Dout: any valid channel */
            rq_set(&c, l, p->bias ? p->bias[o] : 0, p->mult[o], p->shift[o]);
        }
        for (int n0 = 0; n0 < N; n0 += 6) {
            const int R = imin(6, N - n0);
            BLK_CASES(linear_blk_512, o16, o32, inp, Din, Dout, pk, &c, has_left, n0, o0, p->act_min, p->act_max)
        }
    }
}

/* ======================================================================================
 * the entry points (kernels_isa.h)
 * ====================================================================================== */

size_t linear_s16_buffer_size_x86(int N, int Din, int Dout)
{
    if (N < LIN_MIN_N || Din > LIN_PACK_MAX_DIN || Din < 1) return 0;
    return 64u + (size_t)((Din + 1) / 2) * 64u * 2u * sizeof(int16_t);
}

static void linear_x86(int16_t *o16, int32_t *o32, const int16_t *inp, const fx_linear_params *p, int N, int Din,
                       int Dout, void *scratch)
{
    const int level = fx_x86_level();
    if (level >= 2 && rq_ok(p->bias, p->mult, p->shift, Dout)) linear_512(o16, o32, inp, p, N, Din, Dout, scratch);
    else if (o16) linear_s16_c(o16, inp, p, N, Din, Dout, scratch);
    else linear_s16_s32_c(o32, inp, p, N, Din, Dout, scratch);
}

void linear_s16_x86(int16_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                    void *scratch)
{
    linear_x86(out, NULL, inp, p, N, Din, Dout, scratch);
}

void linear_s16_s32_x86(int32_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                        void *scratch)
{
    linear_x86(NULL, out, inp, p, N, Din, Dout, scratch);
}

size_t conv1d_s16_buffer_size_x86(int Cin, int T, int Cout, const fx_conv1d_params *p) { return 0; }

void conv1d_s16_x86(int16_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                    void *scratch)
{
    conv1d_s16_c(out, inp, p, Cin, T, Cout, scratch);
}

void conv1d_s16_s32_x86(int32_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                        void *scratch)
{
    conv1d_s16_s32_c(out, inp, p, Cin, T, Cout, scratch);
}

size_t attention_s16_buffer_size_x86(int N, int D, int heads) { return 0; }

void attention_s16_x86(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D, void *scratch)
{
    attention_s16_c(out, qkv, p, N, D, scratch);
}

#else /* not x86-64 (or make MOLA_KERNELS=ref): the level calls exist everywhere, as no-ops */

int fx_x86_level(void) { return 0; }
int fx_x86_set_level(int level)
{
    (void)level;
    return 0;
}

#endif
