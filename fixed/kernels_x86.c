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
X86_AVX512 INL __m256i rq8v_512(__m512i x, __m512i bias, __m512i q, __m512i left, __m512i e, __m512i mask,
                                __m512i half, int has_left)
{
    x = _mm512_add_epi64(x, bias);
    if (has_left) { /* sat_shl_s64: where the shift overflows, INT64_MIN / INT64_MAX */
        const __m512i y = _mm512_sllv_epi64(x, left);
        const __mmask8 ok = _mm512_cmpeq_epi64_mask(_mm512_srav_epi64(y, left), x);
        const __m512i sat = _mm512_xor_si512(_mm512_srai_epi64(x, 63), _mm512_set1_epi64(INT64_MAX));
        x = _mm512_mask_blend_epi64(ok, sat, y);
    }
    const __m512i hi = _mm512_mul_epi32(_mm512_srai_epi64(x, 32), q);
    const __m512i lo = _mm512_add_epi64(_mm512_mul_epu32(x, q), _mm512_set1_epi64((int64_t)1 << 30));
    const __m512i z = _mm512_add_epi64(_mm512_add_epi64(hi, hi), _mm512_srli_epi64(lo, 31));
    const __m512i rem = _mm512_and_si512(z, mask);
    const __m512i thr = _mm512_sub_epi64(half, _mm512_srai_epi64(z, 63));
    const __m512i fl = _mm512_srav_epi64(z, e);
    const __m512i r = _mm512_mask_sub_epi64(fl, _mm512_cmpgt_epu64_mask(rem, thr), fl, _mm512_set1_epi64(-1));
    return _mm512_cvtsepi64_epi32(r);
}

X86_AVX512 INL __m256i rq8_512(__m512i x, const rq_panel *c, int l, int has_left)
{
    return rq8v_512(x, _mm512_loadu_si512(c->bias + l), _mm512_loadu_si512(c->q + l), _mm512_loadu_si512(c->left + l),
                    _mm512_loadu_si512(c->e + l), _mm512_loadu_si512(c->mask + l), _mm512_loadu_si512(c->half + l),
                    has_left);
}

/* requant.h's 32-bit mbqm(x, m, shift) on 16 int32 lanes, one multiplier: sat_shl_s32
 * in 32 bits, then the int64 form above (equal for m in [0, 2^31): no INT32_MIN^2). */
X86_AVX512 INL __m512i mbqm16_512(__m512i x, int32_t m, int shift)
{
    const int left = shift > 0 ? shift : 0, e = shift < 0 ? -shift : 0;
    if (left) {
        const __m512i l = _mm512_set1_epi32(left), y = _mm512_sllv_epi32(x, l);
        const __mmask16 ok = _mm512_cmpeq_epi32_mask(_mm512_srav_epi32(y, l), x);
        const __m512i sat = _mm512_xor_si512(_mm512_srai_epi32(x, 31), _mm512_set1_epi32(INT32_MAX));
        x = _mm512_mask_blend_epi32(ok, sat, y);
    }
    const __m512i z = _mm512_setzero_si512(), q = _mm512_set1_epi64(m), ev = _mm512_set1_epi64(e);
    const __m512i mask = _mm512_set1_epi64((int64_t)(((uint64_t)1 << e) - 1u)), half = _mm512_srli_epi64(mask, 1);
    const __m256i a = rq8v_512(_mm512_cvtepi32_epi64(_mm512_castsi512_si256(x)), z, q, z, ev, mask, half, 0);
    const __m256i b = rq8v_512(_mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(x, 1)), z, q, z, ev, mask, half, 0);
    return _mm512_inserti64x4(_mm512_castsi256_si512(a), b, 1);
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
 *   acc[r][v] = sum_{pa <= p < pb} pair(b + r ldb, p) . pk[p][16 v .. 16 v + 15]
 * (pair(x, p) = x[2p], x[2p+1] broadcast as one int32; pk (P, lpk) int16, each line 16 V
 * pairs (and maybe more)); with odd set,
 * the one-input pair x[2 pa], 0 instead (the last input of an odd-length row).
 * R x V <= 24 accumulators in named registers, stored once at the end. */
#define MAC_ROW(r)                                                                                                 \
    if (R > r) {                                                                                                   \
        const __m512i x = _mm512_set1_epi32(odd ? (int32_t)(uint16_t)b[r * ldb + 2 * p] : ld_pair(b + r * ldb + 2 * p)); \
        a##r##0 = _mm512_dpwssd_epi32(a##r##0, x, w0);                                                             \
        if (V > 1) a##r##1 = _mm512_dpwssd_epi32(a##r##1, x, w1);                                                  \
        if (V > 2) a##r##2 = _mm512_dpwssd_epi32(a##r##2, x, w2);                                                  \
        if (V > 3) a##r##3 = _mm512_dpwssd_epi32(a##r##3, x, w3);                                                  \
    }
#define MAC_DECL(r) __m512i a##r##0 = z, a##r##1 = z, a##r##2 = z, a##r##3 = z;
#define MAC_STORE(r)                                                                                               \
    if (R > r) {                                                                                                   \
        acc[r * V] = a##r##0;                                                                                      \
        if (V > 1) acc[r * V + 1] = a##r##1;                                                                       \
        if (V > 2) acc[r * V + 2] = a##r##2;                                                                       \
        if (V > 3) acc[r * V + 3] = a##r##3;                                                                       \
    }
X86_AVX512 INL void mac_512(const int R, const int V, __m512i *acc, const int16_t *b, size_t ldb, const int16_t *pk,
                            size_t lpk, int pa, int pb, const int odd)
{
    const __m512i z = _mm512_setzero_si512();
    MAC_DECL(0) MAC_DECL(1) MAC_DECL(2) MAC_DECL(3) MAC_DECL(4) MAC_DECL(5)
    for (int p = pa; p < pb; p++) {
        const int16_t *wp = pk + (size_t)p * lpk;
        const __m512i w0 = _mm512_loadu_si512(wp);
        const __m512i w1 = V > 1 ? _mm512_loadu_si512(wp + 32) : z;
        const __m512i w2 = V > 2 ? _mm512_loadu_si512(wp + 64) : z;
        const __m512i w3 = V > 3 ? _mm512_loadu_si512(wp + 96) : z;
        MAC_ROW(0) MAC_ROW(1) MAC_ROW(2) MAC_ROW(3) MAC_ROW(4) MAC_ROW(5)
    }
    MAC_STORE(0) MAC_STORE(1) MAC_STORE(2) MAC_STORE(3) MAC_STORE(4) MAC_STORE(5)
}

/* The R x V blocks of sums over rows of length n: int32 in acc (returns 0) when
 * n <= FX_ACC_CHUNK, else chunks of FX_ACC_CHUNK products per lane (2 per pair) widened
 * and summed into acc64[r][16 v + lane] (returns 1). */
#define PAIR_CHUNK (FX_ACC_CHUNK / 2)
X86_AVX512 INL int sums_512(const int R, const int V, __m512i *acc, int64_t acc64[6][64], const int16_t *b,
                            size_t ldb, const int16_t *pk, size_t lpk, int n)
{
    const int Pe = n / 2;
    if (n <= FX_ACC_CHUNK) {
        mac_512(R, V, acc, b, ldb, pk, lpk, 0, Pe, 0);
        if (n & 1) {
            __m512i t[24];
            mac_512(R, V, t, b, ldb, pk, lpk, Pe, Pe + 1, 1);
            for (int i = 0; i < R * V; i++) acc[i] = _mm512_add_epi32(acc[i], t[i]);
        }
        return 0;
    }
    for (int r = 0; r < R; r++) memset(acc64[r], 0, sizeof(int64_t) * 16 * (size_t)V);
    const int nch = (Pe + PAIR_CHUNK - 1) / PAIR_CHUNK + (n & 1);
    for (int ch = 0; ch < nch; ch++) {
        const int pa = ch * PAIR_CHUNK;
        if (pa < Pe) mac_512(R, V, acc, b, ldb, pk, lpk, pa, imin(pa + PAIR_CHUNK, Pe), 0);
        else mac_512(R, V, acc, b, ldb, pk, lpk, Pe, Pe + 1, 1); /* the odd last input: a chunk of its own */
        for (int r = 0; r < R; r++)
            for (int v = 0; v < V; v++) {
                int64_t *a = acc64[r] + 16 * v;
                const __m512i s0 = _mm512_cvtepi32_epi64(_mm512_castsi512_si256(acc[r * V + v]));
                const __m512i s1 = _mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(acc[r * V + v], 1));
                _mm512_storeu_si512(a, _mm512_add_epi64(_mm512_loadu_si512(a), s0));
                _mm512_storeu_si512(a + 8, _mm512_add_epi64(_mm512_loadu_si512(a + 8), s1));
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
    __m512i acc[24];
    int64_t acc64[6][64];
    const int wide = sums_512(R, 4, acc, acc64, x + (size_t)n0 * Din, (size_t)Din, pk, 128, Din);
    const __m512i lo = _mm512_set1_epi32(amin), hi = _mm512_set1_epi32(amax);
    for (int r = 0; r < R; r++)
        for (int v = 0; v < 4; v++) {
            const int o = o0 + 16 * v;
            if (o >= Dout) break;
            const __mmask16 m = Dout - o >= 16 ? 0xffff : (__mmask16)((1u << (Dout - o)) - 1u);
            const __m512i y = rq16_512(acc[r * 4 + v], wide ? acc64[r] + 16 * v : NULL, c, 16 * v, has_left, lo, hi);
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

/* ---- conv1d ------------------------------------------------------------------------------ */

/* The conv as a GEMM over (output channel, output time): out(o, t) = sum_j W[o][j] col[t][j],
 * j = i K + k, col[t][j] = x[i][t stride - pad + k dil] (0 outside).  The columns of 64
 * output times are packed as pk (P, 64, 2) (pair j = 2p, 2p+1 of 64 times per line) from
 * a zero-padded copy of the input, the weight rows widened to int16 pairs are broadcast:
 * the same micro-kernel as the linear, with output channels as rows and times as lanes,
 * so an output row is 16 contiguous times (the dense (Cout, Tout) layout). */
typedef struct {
    int Cin, T, Cout, K, stride, pad, dil, Tout, CK, P, Tp;
    int16_t *xp;  /* (Cin, Tp) the input, x[i][u - pad] at u, zero outside [pad, pad + T) */
    int16_t *pk;  /* (P, 64, 2) the packed columns of one tile */
    int16_t *w16; /* (6, 2P) the widened weight rows of one block of output channels */
    int32_t *tmp; /* (6, 64) one block's outputs when the output is not dense */
} conv_geo;

#define CONV_TILE 64

static int conv_geometry(conv_geo *g, int Cin, int T, int Cout, const fx_conv1d_params *p)
{
    g->Cin = Cin;
    g->T = T;
    g->Cout = Cout;
    g->K = p->K;
    g->stride = p->stride;
    g->pad = p->pad;
    g->dil = p->dilation;
    g->Tout = fx_conv1d_out_len(T, p->K, p->stride, p->pad, p->dilation);
    g->CK = Cin * p->K;
    g->P = (g->CK + 1) / 2;
    const long Tr = ((long)g->Tout + CONV_TILE - 1) / CONV_TILE * CONV_TILE;
    const long Tp = Tr * p->stride + (long)(p->K - 1) * p->dilation + 2 * CONV_TILE;
    if (Tp > (1L << 24)) return 0;
    g->Tp = (int)((Tp + 31) / 32 * 32);
    return 1;
}

/* bytes: xp + pk + w16 + tmp, each 64-byte aligned */
static size_t conv_bytes(const conv_geo *g)
{
    const size_t a = 64;
    return a + ((size_t)g->Cin * g->Tp * 2 + a) + ((size_t)g->P * CONV_TILE * 4 + a) + ((size_t)24 * g->P + a) +
           (6 * CONV_TILE * 4 + a);
}

static void conv_carve(conv_geo *g, void *scratch)
{
    uint8_t *q = (uint8_t *)align64(scratch);
    g->xp = (int16_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)g->Cin * g->Tp * 2);
    g->pk = (int16_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)g->P * CONV_TILE * 4);
    g->w16 = (int16_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)24 * g->P);
    g->tmp = (int32_t *)(void *)q;
}

static void conv_pad_input(const conv_geo *g, const int16_t *inp)
{
    const int n = imin(g->T, g->Tp - g->pad);
    for (int i = 0; i < g->Cin; i++) {
        int16_t *xp = g->xp + (size_t)i * g->Tp;
        if (n <= 0) {
            memset(xp, 0, sizeof(int16_t) * (size_t)g->Tp);
            continue;
        }
        memset(xp, 0, sizeof(int16_t) * (size_t)g->pad);
        memcpy(xp + g->pad, inp + (size_t)i * g->T, sizeof(int16_t) * (size_t)n);
        memset(xp + g->pad + n, 0, sizeof(int16_t) * (size_t)(g->Tp - g->pad - n));
    }
}

/* Any stride: pk[p][t][s] = col[t0 + t][2p + s]. */
static void conv_pack_scalar(const conv_geo *g, int t0)
{
    for (int p = 0; p < g->P; p++)
        for (int s = 0; s < 2; s++) {
            const int j = 2 * p + s;
            int16_t *d = g->pk + (size_t)p * CONV_TILE * 2 + s;
            if (j >= g->CK) {
                for (int t = 0; t < CONV_TILE; t++) d[2 * t] = 0;
                continue;
            }
            const int16_t *x = g->xp + (size_t)(j / g->K) * g->Tp + (size_t)(j % g->K) * g->dil;
            for (int t = 0; t < CONV_TILE; t++) d[2 * t] = x[(size_t)(t0 + t) * g->stride];
        }
}

/* 32 times of tap j from u0 = t0 stride + k dil: contiguous (stride 1) or every other
 * value of 64 (stride 2, vpermt2w on the even lanes). */
X86_AVX512 INL __m512i conv_tap32_512(const conv_geo *g, int j, int t0)
{
    if (j >= g->CK) return _mm512_setzero_si512();
    const int16_t *x = g->xp + (size_t)(j / g->K) * g->Tp + (size_t)(j % g->K) * g->dil + (size_t)t0 * g->stride;
    if (g->stride == 1) return _mm512_loadu_si512(x);
    const __m512i even = _mm512_set_epi16(62, 60, 58, 56, 54, 52, 50, 48, 46, 44, 42, 40, 38, 36, 34, 32, 30, 28, 26,
                                          24, 22, 20, 18, 16, 14, 12, 10, 8, 6, 4, 2, 0);
    return _mm512_permutex2var_epi16(_mm512_loadu_si512(x), even, _mm512_loadu_si512(x + 32));
}

/* Strides 1 and 2: the two taps of a pair interleaved by vpermt2w. */
X86_AVX512 static void conv_pack_512(const conv_geo *g, int t0)
{
    if (g->stride > 2) {
        conv_pack_scalar(g, t0);
        return;
    }
    const __m512i lo = _mm512_set_epi16(47, 15, 46, 14, 45, 13, 44, 12, 43, 11, 42, 10, 41, 9, 40, 8, 39, 7, 38, 6, 37,
                                        5, 36, 4, 35, 3, 34, 2, 33, 1, 32, 0);
    const __m512i hi = _mm512_add_epi16(lo, _mm512_set1_epi16(16));
    for (int p = 0; p < g->P; p++) {
        int16_t *d = g->pk + (size_t)p * CONV_TILE * 2;
        for (int h = 0; h < CONV_TILE; h += 32) {
            const __m512i a = conv_tap32_512(g, 2 * p, t0 + h), b = conv_tap32_512(g, 2 * p + 1, t0 + h);
            _mm512_storeu_si512(d + 2 * h, _mm512_permutex2var_epi16(a, lo, b));
            _mm512_storeu_si512(d + 2 * h + 32, _mm512_permutex2var_epi16(a, hi, b));
        }
    }
}

/* w16 (R, 2P) = the rows o0 .. o0+R-1 of w (Cout, CK) as int16, 0 at CK when it is odd. */
X86_AVX512 static void conv_widen_512(const conv_geo *g, const int8_t *w, int o0, int R)
{
    for (int r = 0; r < R; r++) {
        const int8_t *src = w + (size_t)(o0 + r) * g->CK;
        int16_t *d = g->w16 + (size_t)r * 2 * g->P;
        for (int j = 0; j < 2 * g->P; j += 32) {
            const int n = imin(g->CK - j, 32);
            const __mmask32 m = n >= 32 ? 0xffffffffu : n <= 0 ? 0u : ((1u << n) - 1u);
            const __mmask32 ms = 2 * g->P - j >= 32 ? 0xffffffffu : ((1u << (2 * g->P - j)) - 1u);
            _mm512_mask_storeu_epi16(d + j, ms, _mm512_cvtepi8_epi16(_mm256_maskz_loadu_epi8(m, src + j)));
        }
    }
}

/* Channels o0 .. o0+R-1 at times t0 .. t0 + 16 V - 1. */
X86_AVX512 INL void conv_blk_512(const int R, const int V, const conv_geo *g, int16_t *o16, int32_t *o32,
                                 const fx_conv1d_params *p, int o0, int t0, size_t cs, size_t ts, int has_left)
{
    __m512i acc[24];
    int64_t acc64[6][64];
    const int wide = sums_512(R, V, acc, acc64, g->w16, (size_t)2 * g->P, g->pk, 2 * CONV_TILE, 2 * g->P);
    const __m512i amin = _mm512_set1_epi32(p->act_min), amax = _mm512_set1_epi32(p->act_max);
    const int dense = ts == 1;
    for (int r = 0; r < R; r++) {
        const int o = o0 + r, e = p->shift[o] < 0 ? -p->shift[o] : 0;
        const __m512i bias = _mm512_set1_epi64(p->bias ? p->bias[o] : 0), q = _mm512_set1_epi64(p->mult[o]);
        const __m512i left = _mm512_set1_epi64(p->shift[o] > 0 ? p->shift[o] : 0), ev = _mm512_set1_epi64(e);
        const __m512i mask = _mm512_set1_epi64((int64_t)(((uint64_t)1 << e) - 1u)), half = _mm512_srli_epi64(mask, 1);
        for (int v = 0; v < V; v++) {
            const int t = t0 + 16 * v;
            if (t >= g->Tout) break;
            const __m512i x0 = wide ? _mm512_loadu_si512(acc64[r] + 16 * v)
                                    : _mm512_cvtepi32_epi64(_mm512_castsi512_si256(acc[r * V + v]));
            const __m512i x1 = wide ? _mm512_loadu_si512(acc64[r] + 16 * v + 8)
                                    : _mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(acc[r * V + v], 1));
            const __m256i a = rq8v_512(x0, bias, q, left, ev, mask, half, has_left);
            const __m256i b = rq8v_512(x1, bias, q, left, ev, mask, half, has_left);
            __m512i y = _mm512_inserti64x4(_mm512_castsi256_si512(a), b, 1);
            y = _mm512_min_epi32(_mm512_max_epi32(y, amin), amax);
            if (p->act == FX_ACT_RELU) {
                y = _mm512_max_epi32(y, _mm512_setzero_si512());
            } else if (p->act == FX_ACT_LEAKY) {
                const __mmask16 neg = _mm512_cmplt_epi32_mask(y, _mm512_setzero_si512());
                y = _mm512_mask_blend_epi32(neg, y, mbqm16_512(y, p->leaky_m, (int)p->leaky_e));
            }
            const int n = imin(16, g->Tout - t);
            const __mmask16 m = n >= 16 ? 0xffff : (__mmask16)((1u << n) - 1u);
            if (dense && o16) _mm256_mask_storeu_epi16(o16 + (size_t)o * cs + (size_t)t, m, _mm512_cvtsepi32_epi16(y));
            else if (dense) _mm512_mask_storeu_epi32(o32 + (size_t)o * cs + (size_t)t, m, y);
            else {
                _mm512_storeu_si512(g->tmp, y);
                for (int l = 0; l < n; l++) {
                    const size_t at = (size_t)o * cs + (size_t)(t + l) * ts;
                    if (o16) o16[at] = (int16_t)g->tmp[l];
                    else o32[at] = g->tmp[l];
                }
            }
        }
    }
}

#define CONV_CALL(R_, V_) conv_blk_512(R_, V_, &g, o16, o32, p, o0, t0, cs, ts, has_left)
#define CONV_CASES_V(R_)                                                                                           \
    do {                                                                                                           \
        if (V == 4) CONV_CALL(R_, 4);                                                                              \
        else if (V == 2) CONV_CALL(R_, 2);                                                                         \
        else CONV_CALL(R_, 1);                                                                                     \
    } while (0)

X86_AVX512 static void conv_512(int16_t *o16, int32_t *o32, const int16_t *inp, const fx_conv1d_params *p, int Cin,
                                int T, int Cout, void *scratch)
{
    conv_geo g;
    conv_geometry(&g, Cin, T, Cout, p);
    conv_carve(&g, scratch);
    size_t cs, ts;
    fx_conv_strides(p, g.Tout, &cs, &ts);
    int has_left = 0;
    for (int o = 0; o < Cout; o++) has_left |= p->shift[o] > 0;
    conv_pad_input(&g, inp);
    for (int t0 = 0; t0 < g.Tout; t0 += CONV_TILE) {
        const int rem = g.Tout - t0, V = rem > 32 ? 4 : rem > 16 ? 2 : 1;
        conv_pack_512(&g, t0);
        for (int o0 = 0; o0 < Cout; o0 += 6) {
            const int R = imin(6, Cout - o0);
            conv_widen_512(&g, p->w, o0, R);
            switch (R) {
            case 6: CONV_CASES_V(6); break;
            case 5: CONV_CASES_V(5); break;
            case 4: CONV_CASES_V(4); break;
            case 3: CONV_CASES_V(3); break;
            case 2: CONV_CASES_V(2); break;
            default: CONV_CASES_V(1); break;
            }
        }
    }
}

/* ---- attention --------------------------------------------------------------------------- */

/* Per head: the scores s_ij = q_i . k_j as GEMM rows of 6 queries x 64 keys, exact by the
 * split k = 256 kh + kl (|q kh| <= 2^22, 0 <= kl <= 255: int32 sums for hd <= 254),
 * s = 256 S_h + S_l in int64, then RDBPOT and sat32; softmax_q15 per row; the
 * outputs sum_j P_ij v_jd as GEMM rows of 6 queries x 16 V dims (P in [0, 32767] and
 * sum_j P_ij <= 2^15 + N/2, so every partial sum is below 2^31 for N <= 4096). */
typedef struct {
    int N, D, hd, heads, Pq, Nr, Pn, hdr;
    int16_t *kh, *kl; /* (Nr / 64) panels of (Pq, 64, 2): the keys' high and low parts */
    int16_t *pv;      /* (ceil(hdr / 64)) panels of (Pn, 16 V, 2): value pairs of two keys */
    int32_t *score;   /* (6, Nr) */
    int16_t *prob;    /* (6, 2 Pn) */
} attn_geo;

static void attn_geometry(attn_geo *g, int N, int D, int heads)
{
    g->N = N;
    g->D = D;
    g->heads = heads;
    g->hd = D / heads;
    g->Pq = (g->hd + 1) / 2;
    g->Nr = (N + 63) / 64 * 64;
    g->Pn = (N + 1) / 2;
    g->hdr = (g->hd + 15) / 16 * 16;
}

static size_t attn_bytes(const attn_geo *g)
{
    const size_t a = 64;
    return a + 2 * ((size_t)g->Pq * g->Nr * 4 + a) + ((size_t)g->Pn * g->hdr * 4 + a) + ((size_t)6 * g->Nr * 4 + a) +
           ((size_t)6 * 2 * g->Pn * 2 + a);
}

static void attn_carve(attn_geo *g, void *scratch)
{
    uint8_t *q = (uint8_t *)align64(scratch);
    g->kh = (int16_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)g->Pq * g->Nr * 4);
    g->kl = (int16_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)g->Pq * g->Nr * 4);
    g->pv = (int16_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)g->Pn * g->hdr * 4);
    g->score = (int32_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)6 * g->Nr * 4);
    g->prob = (int16_t *)(void *)q;
}

/* The keys of head h: kh/kl[panel][p][l][s] = hi/lo(k[64 panel + l][2p + s]) (0 past N, hd). */
X86_AVX512 static void attn_pack_k_512(const attn_geo *g, const int16_t *qkv, int h)
{
    const size_t row = (size_t)3 * g->D;
    for (int j0 = 0; j0 < g->Nr; j0 += 16) {
        const size_t panel = (size_t)(j0 / 64) * g->Pq * 128, lane = (size_t)(j0 % 64);
        for (int p0 = 0; p0 < g->Pq; p0 += 16) {
            const int n = imin(g->hd - 2 * p0, 32);
            const __mmask32 m = n >= 32 ? 0xffffffffu : ((1u << n) - 1u);
            __m512i rh[16], rl[16];
#pragma GCC unroll 16
            for (int l = 0; l < 16; l++) {
                const int j = j0 + l;
                const __m512i k = j < g->N ? _mm512_maskz_loadu_epi16(m, qkv + (size_t)j * row + g->D +
                                                                             (size_t)h * g->hd + 2 * p0)
                                           : _mm512_setzero_si512();
                rh[l] = _mm512_srai_epi16(k, 8);
                rl[l] = _mm512_and_si512(k, _mm512_set1_epi16(0xff));
            }
            transpose16_512(rh);
            transpose16_512(rl);
            for (int pp = 0; pp < 16 && p0 + pp < g->Pq; pp++) {
                const size_t at = panel + (size_t)(p0 + pp) * 128 + lane * 2;
                _mm512_storeu_si512(g->kh + at, rh[pp]);
                _mm512_storeu_si512(g->kl + at, rl[pp]);
            }
        }
    }
}

/* The values of head h: pv[panel][jp][l][s] = v[2 jp + s][64 panel + l] (0 past N, hd). */
X86_AVX512 static void attn_pack_v_512(const attn_geo *g, const int16_t *qkv, int h)
{
    const size_t row = (size_t)3 * g->D;
    const __m512i lo = _mm512_set_epi16(47, 15, 46, 14, 45, 13, 44, 12, 43, 11, 42, 10, 41, 9, 40, 8, 39, 7, 38, 6, 37,
                                        5, 36, 4, 35, 3, 34, 2, 33, 1, 32, 0);
    const __m512i hi = _mm512_add_epi16(lo, _mm512_set1_epi16(16));
    for (int d0 = 0; d0 < g->hdr; d0 += 64) {
        const int V = imin(4, (g->hdr - d0) / 16);
        int16_t *panel = g->pv + (size_t)d0 * 2 * g->Pn;
        for (int c = 0; c < 16 * V; c += 32) {
            const int n = imin(g->hd - d0 - c, 32);
            const __mmask32 m = n >= 32 ? 0xffffffffu : n <= 0 ? 0u : ((1u << n) - 1u);
            for (int jp = 0; jp < g->Pn; jp++) {
                const int16_t *v0 = qkv + (size_t)(2 * jp) * row + 2 * g->D + (size_t)h * g->hd + d0 + c;
                const __m512i a = _mm512_maskz_loadu_epi16(m, v0);
                const __m512i b = 2 * jp + 1 < g->N ? _mm512_maskz_loadu_epi16(m, v0 + row) : _mm512_setzero_si512();
                int16_t *d = panel + (size_t)jp * 32 * V + 2 * c;
                _mm512_storeu_si512(d, _mm512_permutex2var_epi16(a, lo, b));
                if (c + 16 < 16 * V) _mm512_storeu_si512(d + 32, _mm512_permutex2var_epi16(a, hi, b));
            }
        }
    }
}

/* score[r][j] = sat32(RDBPOT(256 S_h + S_l, shift)) for 6 (R) queries and the keys of one panel. */
X86_AVX512 INL void attn_scores_512(const int R, const attn_geo *g, const int16_t *q, size_t row, int j0, int shift)
{
    __m512i sh[24], sl[24];
    const size_t panel = (size_t)(j0 / 64) * g->Pq * 128;
    mac_512(R, 4, sh, q, row, g->kh + panel, 128, 0, g->Pq, 0);
    mac_512(R, 4, sl, q, row, g->kl + panel, 128, 0, g->Pq, 0);
    const __m512i e = _mm512_set1_epi64(shift), mask = _mm512_set1_epi64((int64_t)(((uint64_t)1 << shift) - 1u));
    const __m512i half = _mm512_srli_epi64(mask, 1);
    for (int r = 0; r < R; r++)
        for (int v = 0; v < 4; v++) {
            __m256i out[2];
            for (int k = 0; k < 2; k++) {
                const __m256i h8 = k ? _mm512_extracti64x4_epi64(sh[r * 4 + v], 1) : _mm512_castsi512_si256(sh[r * 4 + v]);
                const __m256i l8 = k ? _mm512_extracti64x4_epi64(sl[r * 4 + v], 1) : _mm512_castsi512_si256(sl[r * 4 + v]);
                const __m512i s64 = _mm512_add_epi64(_mm512_slli_epi64(_mm512_cvtepi32_epi64(h8), 8), _mm512_cvtepi32_epi64(l8));
                const __m512i rem = _mm512_and_si512(s64, mask);
                const __m512i thr = _mm512_sub_epi64(half, _mm512_srai_epi64(s64, 63));
                const __m512i fl = _mm512_srav_epi64(s64, e);
                out[k] = _mm512_cvtsepi64_epi32(
                    _mm512_mask_sub_epi64(fl, _mm512_cmpgt_epu64_mask(rem, thr), fl, _mm512_set1_epi64(-1)));
            }
            _mm512_storeu_si512(g->score + (size_t)r * g->Nr + j0 + 16 * v,
                                _mm512_inserti64x4(_mm512_castsi256_si512(out[0]), out[1], 1));
        }
}

/* out[i][h hd + d] = sat16(mbqm64(sum_j P_ij v_jd, av_m, av_e)) for R queries, one dim panel. */
X86_AVX512 INL void attn_out_512(const int R, const int V, const attn_geo *g, int16_t *out, int i0, int h, int d0,
                                 const fx_attention_params *p)
{
    __m512i acc[24];
    mac_512(R, V, acc, g->prob, (size_t)2 * g->Pn, g->pv + (size_t)d0 * 2 * g->Pn, (size_t)32 * V, 0, g->Pn, 0);
    const int e = p->av_e < 0 ? -p->av_e : 0;
    const __m512i z = _mm512_setzero_si512(), q = _mm512_set1_epi64(p->av_m);
    const __m512i left = _mm512_set1_epi64(p->av_e > 0 ? p->av_e : 0), ev = _mm512_set1_epi64(e);
    const __m512i mask = _mm512_set1_epi64((int64_t)(((uint64_t)1 << e) - 1u)), half = _mm512_srli_epi64(mask, 1);
    for (int r = 0; r < R; r++)
        for (int v = 0; v < V; v++) {
            const int d = d0 + 16 * v, n = imin(16, g->hd - d);
            if (n <= 0) break;
            const __m512i a = acc[r * V + v];
            const __m256i y0 = rq8v_512(_mm512_cvtepi32_epi64(_mm512_castsi512_si256(a)), z, q, left, ev, mask, half, p->av_e > 0);
            const __m256i y1 = rq8v_512(_mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(a, 1)), z, q, left, ev, mask, half, p->av_e > 0);
            const __m512i y = _mm512_inserti64x4(_mm512_castsi256_si512(y0), y1, 1);
            const __mmask16 m = n >= 16 ? 0xffff : (__mmask16)((1u << n) - 1u);
            _mm256_mask_storeu_epi16(out + (size_t)(i0 + r) * g->D + (size_t)h * g->hd + d, m, _mm512_cvtsepi32_epi16(y));
        }
}

#define ATT_OUT_V(R_)                                                                                              \
    do {                                                                                                           \
        if (V == 4) attn_out_512(R_, 4, &g, out, i0, h, d0, p);                                                    \
        else if (V == 3) attn_out_512(R_, 3, &g, out, i0, h, d0, p);                                               \
        else if (V == 2) attn_out_512(R_, 2, &g, out, i0, h, d0, p);                                               \
        else attn_out_512(R_, 1, &g, out, i0, h, d0, p);                                                           \
    } while (0)

X86_AVX512 static void attention_512(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D,
                                     void *scratch)
{
    attn_geo g;
    attn_geometry(&g, N, D, p->heads);
    attn_carve(&g, scratch);
    const size_t row = (size_t)3 * D;
    rotary_s16(qkv, 3 * D, p->cos_t, p->sin_t, N, p->heads, g.hd, p->R);     // q
    rotary_s16(qkv + D, 3 * D, p->cos_t, p->sin_t, N, p->heads, g.hd, p->R); // k
    for (int h = 0; h < p->heads; h++) {
        attn_pack_k_512(&g, qkv, h);
        attn_pack_v_512(&g, qkv, h);
        for (int i0 = 0; i0 < N; i0 += 6) {
            const int R = imin(6, N - i0);
            const int16_t *q = qkv + (size_t)i0 * row + (size_t)h * g.hd;
            for (int j0 = 0; j0 < g.Nr; j0 += 64) BLK_CASES(attn_scores_512, &g, q, row, j0, p->score_shift)
            for (int r = 0; r < R; r++) {
                int16_t *pr = g.prob + (size_t)r * 2 * g.Pn;
                softmax_q15(pr, g.score + (size_t)r * g.Nr, 1, N, p->sm_m, p->sm_e);
                if (N & 1) pr[N] = 0;
            }
            for (int d0 = 0; d0 < g.hdr; d0 += 64) {
                const int V = imin(4, (g.hdr - d0) / 16);
                switch (R) {
                case 6: ATT_OUT_V(6); break;
                case 5: ATT_OUT_V(5); break;
                case 4: ATT_OUT_V(4); break;
                case 3: ATT_OUT_V(3); break;
                case 2: ATT_OUT_V(2); break;
                default: ATT_OUT_V(1); break;
                }
            }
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

/* The vector conv: Cin K <= 65536 (the contract), a padded input below 2^24 values a
 * row, the documented multiplier ranges. */
static int conv_vec_ok(const fx_conv1d_params *p, int Cin, int T, int Cout, conv_geo *g)
{
    if (!conv_geometry(g, Cin, T, Cout, p) || g->Tout < 1) return 0;
    if (p->act == FX_ACT_LEAKY && (p->leaky_m < 0 || p->leaky_e < -31 || p->leaky_e > 30)) return 0;
    return rq_ok(p->bias, p->mult, p->shift, Cout);
}

size_t conv1d_s16_buffer_size_x86(int Cin, int T, int Cout, const fx_conv1d_params *p)
{
    conv_geo g;
    if (!conv_geometry(&g, Cin, T, Cout, p) || g.Tout < 1) return 0;
    return conv_bytes(&g);
}

static void conv_x86(int16_t *o16, int32_t *o32, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T,
                     int Cout, void *scratch)
{
    const int level = fx_x86_level();
    conv_geo g;
    if (level >= 2 && conv_vec_ok(p, Cin, T, Cout, &g)) conv_512(o16, o32, inp, p, Cin, T, Cout, scratch);
    else if (o16) conv1d_s16_c(o16, inp, p, Cin, T, Cout, scratch);
    else conv1d_s16_s32_c(o32, inp, p, Cin, T, Cout, scratch);
}

void conv1d_s16_x86(int16_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                    void *scratch)
{
    conv_x86(out, NULL, inp, p, Cin, T, Cout, scratch);
}

void conv1d_s16_s32_x86(int32_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                        void *scratch)
{
    conv_x86(NULL, out, inp, p, Cin, T, Cout, scratch);
}

/* The vector attention: head_dim <= 254 (the int32 bound of the score split), N <= 4096
 * (the P V bound), score_shift <= 62, av_m in [0, 2^31). */
static int attn_vec_ok(const fx_attention_params *p, int N, int D)
{
    if (p->heads < 1 || D % p->heads || D / p->heads > 254 || N < 1 || N > 4096) return 0;
    return p->score_shift >= 0 && p->score_shift <= 62 && p->av_m >= 0 && p->av_e >= -31 && p->av_e <= 30;
}

size_t attention_s16_buffer_size_x86(int N, int D, int heads)
{
    if (heads < 1 || N < 1) return 0;
    attn_geo g;
    attn_geometry(&g, N, D, heads);
    return attn_bytes(&g);
}

void attention_s16_x86(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D, void *scratch)
{
    if (fx_x86_level() >= 2 && attn_vec_ok(p, N, D)) attention_512(out, qkv, p, N, D, scratch);
    else attention_s16_c(out, qkv, p, N, D, scratch);
}

#else /* not x86-64 (or make MOLA_KERNELS=ref): the level calls exist everywhere, as no-ops */

int fx_x86_level(void) { return 0; }
int fx_x86_set_level(int level)
{
    (void)level;
    return 0;
}

#endif
