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

/* The tamper switches of tests/cli_kernels.sh (as in kernels_s16.c): the linear's or the conv's
 * sums start at 64 instead of 0, so exactly that kernel's vectors must fail.  Never set in a build. */
#ifdef FX_TAMPER_LINEAR
#define LIN_ACC0 64
#else
#define LIN_ACC0 0
#endif
#ifdef FX_TAMPER_CONV
#define CONV_ACC0 64
#else
#define CONV_ACC0 0
#endif

/* Add c to R V sums (acc, or acc64 when wide). */
#define TAMPER_SUMS(c, wide, acc, acc64, R, V, L, SET1, ADD)                                                      \
    if (c) {                                                                                                       \
        for (int r_ = 0; r_ < (R); r_++)                                                                           \
            for (int v_ = 0; v_ < (V); v_++) {                                                                     \
                if (wide)                                                                                          \
                    for (int l_ = 0; l_ < (L); l_++) (acc64)[r_][(L) * v_ + l_] += (c);                            \
                else                                                                                               \
                    (acc)[r_ * (V) + v_] = ADD((acc)[r_ * (V) + v_], SET1(c));                                     \
            }                                                                                                      \
    }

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
    int32_t bias32[64], q32[64], e32[64], mask32[64], half32[64]; /* the same in int32 lanes (AVX2) */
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
    c->bias32[l] = (int32_t)(bias > INT32_MAX ? INT32_MAX : bias < INT32_MIN ? INT32_MIN : bias);
    c->q32[l] = mult;
    c->e32[l] = e;
    c->mask32[l] = (int32_t)(((uint32_t)1 << e) - 1u);
    c->half32[l] = c->mask32[l] >> 1;
}

/* The int32 epilogue is exact when the sum and the bias fit it with room: one chunk
 * (|acc| <= 2^30), |bias| <= 2^30, no left shift (mbqm64 of an int32 is then mbqm). */
static int rq_narrow(const int64_t *bias, const int32_t *shift, int n, int len)
{
    if (len > FX_ACC_CHUNK) return 0;
    for (int o = 0; o < n; o++) {
        if (shift[o] > 0) return 0;
        if (bias && (bias[o] > (1 << 30) || bias[o] < -(1 << 30))) return 0;
    }
    return 1;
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

/* The mask of the first n of 16 lanes (n <= 0: none). */
X86_AVX512 INL __mmask16 m16(int n)
{
    return n >= 16 ? (__mmask16)0xffff : n <= 0 ? (__mmask16)0 : (__mmask16)((1u << n) - 1u);
}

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
                r[l] = o < Dout ? _mm512_cvtepi8_epi16(_mm256_maskz_loadu_epi8(m, w + (size_t)o * (size_t)Din + i0))
                                : _mm512_setzero_si512();
            }
            transpose16_512(r);
            for (int pp = 0; pp < 16 && p0 + pp < P; pp++)
                _mm512_storeu_si512(pk + ((size_t)(p0 + pp) * 64 + (size_t)(16 * g)) * 2, r[pp]);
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
        const __m512i x = _mm512_set1_epi32(odd ? (int32_t)(uint16_t)b[r * ldb + (size_t)(2 * p)] : ld_pair(b + r * ldb + 2 * p)); \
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
/* mbqm of 16 int32 lanes with a multiplier and right shift per lane, no left shift (the
 * int32 epilogue, exact where rq_narrow holds): mbqm16c_512's steps. */
X86_AVX512 INL __m512i mbqm16v_512(__m512i x, __m512i q, __m512i e, __m512i mask, __m512i half)
{
    const __m512i r30 = _mm512_set1_epi64((int64_t)1 << 30);
    const __m512i pe = _mm512_add_epi64(_mm512_mul_epi32(x, q), r30);
    const __m512i po = _mm512_add_epi64(_mm512_mul_epi32(_mm512_srli_epi64(x, 32), _mm512_srli_epi64(q, 32)), r30);
    const __m512i z = _mm512_mask_blend_epi32(0xAAAA, _mm512_srli_epi64(pe, 31), _mm512_slli_epi64(po, 1));
    const __m512i rem = _mm512_and_si512(z, mask), thr = _mm512_sub_epi32(half, _mm512_srai_epi32(z, 31));
    const __m512i fl = _mm512_srav_epi32(z, e);
    return _mm512_mask_add_epi32(fl, _mm512_cmpgt_epi32_mask(rem, thr), fl, _mm512_set1_epi32(1));
}

X86_AVX512 INL void linear_blk_512(const int R, int16_t *o16, int32_t *o32, const int16_t *x, int Din, int Dout,
                                   const int16_t *pk, const rq_panel *c, int has_left, int narrow, int n0, int o0,
                                   int32_t amin, int32_t amax)
{
    __m512i acc[24];
    int64_t acc64[6][64];
    const int wide = sums_512(R, 4, acc, acc64, x + (size_t)n0 * (size_t)Din, (size_t)Din, pk, 128, Din);
    TAMPER_SUMS(LIN_ACC0, wide, acc, acc64, R, 4, 16, _mm512_set1_epi32, _mm512_add_epi32)
    const __m512i lo = _mm512_set1_epi32(amin), hi = _mm512_set1_epi32(amax);
    for (int r = 0; r < R; r++)
        for (int v = 0; v < 4; v++) {
            const int o = o0 + 16 * v;
            if (o >= Dout) break;
            const __mmask16 m = Dout - o >= 16 ? 0xffff : (__mmask16)((1u << (Dout - o)) - 1u);
            __m512i y;
            if (narrow) {
                const int l = 16 * v;
                y = mbqm16v_512(_mm512_add_epi32(acc[r * 4 + v], _mm512_loadu_si512(c->bias32 + l)),
                                _mm512_loadu_si512(c->q32 + l), _mm512_loadu_si512(c->e32 + l),
                                _mm512_loadu_si512(c->mask32 + l), _mm512_loadu_si512(c->half32 + l));
                y = _mm512_min_epi32(_mm512_max_epi32(y, lo), hi);
            } else {
                y = rq16_512(acc[r * 4 + v], wide ? acc64[r] + 16 * v : NULL, c, 16 * v, has_left, lo, hi);
            }
            const size_t at = (size_t)(n0 + r) * (size_t)Dout + (size_t)o;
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
        const int16_t *x = inp + (size_t)n * (size_t)Din; // (Din)
        for (int o = 0; o < Dout; o++) {
            const int8_t *w = p->w + (size_t)o * (size_t)Din; // (Din)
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
            const int32_t v = fx_linear_out(acc + LIN_ACC0, p, o);
            if (o16) o16[(size_t)n * (size_t)Dout + (size_t)o] = (int16_t)v;
            else o32[(size_t)n * (size_t)Dout + (size_t)o] = v;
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

/* rq_set for the 64 channels o0 .. o0+63 (0 past Dout: unused lanes), 16 at a time. */
X86_AVX512 static void rq_panel_512(rq_panel *c, const fx_linear_params *p, int o0, int Dout)
{
    const __m512i one = _mm512_set1_epi32(1), zero = _mm512_setzero_si512();
    for (int l = 0; l < 64; l += 16) {
        const __mmask16 k = m16(Dout - o0 - l);
        const __m512i m = _mm512_maskz_loadu_epi32(k, p->mult + o0 + l), sh = _mm512_maskz_loadu_epi32(k, p->shift + o0 + l);
        const __m512i e = _mm512_max_epi32(_mm512_sub_epi32(zero, sh), zero), left = _mm512_max_epi32(sh, zero);
        const __m512i mask = _mm512_sub_epi32(_mm512_sllv_epi32(one, e), one);
        _mm512_storeu_si512(c->q32 + l, m);
        _mm512_storeu_si512(c->e32 + l, e);
        _mm512_storeu_si512(c->mask32 + l, mask);
        _mm512_storeu_si512(c->half32 + l, _mm512_srli_epi32(mask, 1));
        for (int h = 0; h < 2; h++) {
            const int at = l + 8 * h;
            const __mmask8 k8 = (__mmask8)(k >> (8 * h));
            const __m512i e64 = _mm512_cvtepi32_epi64(h ? _mm512_extracti64x4_epi64(e, 1) : _mm512_castsi512_si256(e));
            const __m512i b64 = p->bias ? _mm512_maskz_loadu_epi64(k8, p->bias + o0 + at) : _mm512_setzero_si512();
            const __m512i mask64 = _mm512_sub_epi64(_mm512_sllv_epi64(_mm512_set1_epi64(1), e64), _mm512_set1_epi64(1));
            _mm512_storeu_si512(c->bias + at, b64);
            _mm256_storeu_si256((void *)(c->bias32 + at), _mm512_cvtsepi64_epi32(b64));
            _mm512_storeu_si512(c->q + at, _mm512_cvtepi32_epi64(h ? _mm512_extracti64x4_epi64(m, 1) : _mm512_castsi512_si256(m)));
            _mm512_storeu_si512(c->left + at,
                                _mm512_cvtepi32_epi64(h ? _mm512_extracti64x4_epi64(left, 1) : _mm512_castsi512_si256(left)));
            _mm512_storeu_si512(c->e + at, e64);
            _mm512_storeu_si512(c->mask + at, mask64);
            _mm512_storeu_si512(c->half + at, _mm512_srli_epi64(mask64, 1));
        }
    }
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
    const int narrow = rq_narrow(p->bias, p->shift, Dout, Din);
    for (int o0 = 0; o0 < Dout; o0 += 64) {
        pack_w_512(pk, p->w, Din, Dout, o0);
        rq_panel_512(&c, p, o0, Dout);
        for (int n0 = 0; n0 < N; n0 += 6) {
            const int R = imin(6, N - n0);
            BLK_CASES(linear_blk_512, o16, o32, inp, Din, Dout, pk, &c, has_left, narrow, n0, o0, p->act_min,
                      p->act_max)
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
    return a + ((size_t)g->Cin * (size_t)g->Tp * 2 + a) + ((size_t)g->P * CONV_TILE * 4 + a) + ((size_t)24 * (size_t)g->P + a) +
           (6 * CONV_TILE * 4 + a);
}

static void conv_carve(conv_geo *g, void *scratch)
{
    uint8_t *q = (uint8_t *)align64(scratch);
    g->xp = (int16_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)g->Cin * (size_t)g->Tp * 2);
    g->pk = (int16_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)g->P * CONV_TILE * 4);
    g->w16 = (int16_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)24 * (size_t)g->P);
    g->tmp = (int32_t *)(void *)q;
}

static void conv_pad_input(const conv_geo *g, const int16_t *inp)
{
    const int n = imin(g->T, g->Tp - g->pad);
    for (int i = 0; i < g->Cin; i++) {
        int16_t *xp = g->xp + (size_t)i * (size_t)g->Tp;
        if (n <= 0) {
            memset(xp, 0, sizeof(int16_t) * (size_t)g->Tp);
            continue;
        }
        memset(xp, 0, sizeof(int16_t) * (size_t)g->pad);
        memcpy(xp + g->pad, inp + (size_t)i * (size_t)g->T, sizeof(int16_t) * (size_t)n);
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
            const int16_t *x = g->xp + (size_t)(j / g->K) * (size_t)g->Tp + (size_t)(j % g->K) * (size_t)g->dil;
            for (int t = 0; t < CONV_TILE; t++) d[2 * t] = x[(size_t)(t0 + t) * (size_t)g->stride];
        }
}

/* 32 times of tap j from u0 = t0 stride + k dil: contiguous (stride 1) or every other
 * value of 64 (stride 2, vpermt2w on the even lanes). */
X86_AVX512 INL __m512i conv_tap32_512(const conv_geo *g, int j, int t0)
{
    if (j >= g->CK) return _mm512_setzero_si512();
    const int16_t *x = g->xp + (size_t)(j / g->K) * (size_t)g->Tp + (size_t)(j % g->K) * (size_t)g->dil + (size_t)t0 * (size_t)g->stride;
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
        const int8_t *src = w + (size_t)(o0 + r) * (size_t)g->CK;
        int16_t *d = g->w16 + (size_t)r * 2 * (size_t)g->P;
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
    const int wide = sums_512(R, V, acc, acc64, g->w16, (size_t)2 * (size_t)g->P, g->pk, 2 * CONV_TILE, 2 * g->P);
    TAMPER_SUMS(CONV_ACC0, wide, acc, acc64, R, V, 16, _mm512_set1_epi32, _mm512_add_epi32)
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
    return a + 2 * ((size_t)g->Pq * (size_t)g->Nr * 4 + a) + ((size_t)g->Pn * (size_t)g->hdr * 4 + a) + ((size_t)6 * (size_t)g->Nr * 4 + a) +
           ((size_t)6 * 2 * (size_t)g->Pn * 2 + a);
}

static void attn_carve(attn_geo *g, void *scratch)
{
    uint8_t *q = (uint8_t *)align64(scratch);
    g->kh = (int16_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)g->Pq * (size_t)g->Nr * 4);
    g->kl = (int16_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)g->Pq * (size_t)g->Nr * 4);
    g->pv = (int16_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)g->Pn * (size_t)g->hdr * 4);
    g->score = (int32_t *)(void *)q;
    q = (uint8_t *)align64(q + (size_t)6 * (size_t)g->Nr * 4);
    g->prob = (int16_t *)(void *)q;
}

/* The keys of head h: kh/kl[panel][p][l][s] = hi/lo(k[64 panel + l][2p + s]) (0 past N, hd). */
X86_AVX512 static void attn_pack_k_512(const attn_geo *g, const int16_t *qkv, int h)
{
    const size_t row = (size_t)3 * (size_t)g->D;
    for (int j0 = 0; j0 < g->Nr; j0 += 16) {
        const size_t panel = (size_t)(j0 / 64) * (size_t)g->Pq * 128, lane = (size_t)(j0 % 64);
        for (int p0 = 0; p0 < g->Pq; p0 += 16) {
            const int n = imin(g->hd - 2 * p0, 32);
            const __mmask32 m = n >= 32 ? 0xffffffffu : ((1u << n) - 1u);
            __m512i rh[16], rl[16];
#pragma GCC unroll 16
            for (int l = 0; l < 16; l++) {
                const int j = j0 + l;
                const __m512i k = j < g->N ? _mm512_maskz_loadu_epi16(m, qkv + (size_t)j * row + g->D +
                                                                             (size_t)h * (size_t)g->hd + 2 * p0)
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
    const size_t row = (size_t)3 * (size_t)g->D;
    const __m512i lo = _mm512_set_epi16(47, 15, 46, 14, 45, 13, 44, 12, 43, 11, 42, 10, 41, 9, 40, 8, 39, 7, 38, 6, 37,
                                        5, 36, 4, 35, 3, 34, 2, 33, 1, 32, 0);
    const __m512i hi = _mm512_add_epi16(lo, _mm512_set1_epi16(16));
    for (int d0 = 0; d0 < g->hdr; d0 += 64) {
        const int V = imin(4, (g->hdr - d0) / 16);
        int16_t *panel = g->pv + (size_t)d0 * 2 * (size_t)g->Pn;
        for (int c = 0; c < 16 * V; c += 32) {
            const int n = imin(g->hd - d0 - c, 32);
            const __mmask32 m = n >= 32 ? 0xffffffffu : n <= 0 ? 0u : ((1u << n) - 1u);
            for (int jp = 0; jp < g->Pn; jp++) {
                const int16_t *v0 = qkv + (size_t)(2 * jp) * row + 2 * g->D + (size_t)h * (size_t)g->hd + d0 + c;
                const __m512i a = _mm512_maskz_loadu_epi16(m, v0);
                const __m512i b = 2 * jp + 1 < g->N ? _mm512_maskz_loadu_epi16(m, v0 + row) : _mm512_setzero_si512();
                int16_t *d = panel + (size_t)jp * 32 * (size_t)V + 2 * c;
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
    const size_t panel = (size_t)(j0 / 64) * (size_t)g->Pq * 128;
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
            _mm512_storeu_si512(g->score + (size_t)r * (size_t)g->Nr + j0 + 16 * v,
                                _mm512_inserti64x4(_mm512_castsi256_si512(out[0]), out[1], 1));
        }
}

/* out[i][h hd + d] = sat16(mbqm64(sum_j P_ij v_jd, av_m, av_e)) for R queries, one dim panel. */
X86_AVX512 INL void attn_out_512(const int R, const int V, const attn_geo *g, int16_t *out, int i0, int h, int d0,
                                 const fx_attention_params *p)
{
    __m512i acc[24];
    mac_512(R, V, acc, g->prob, (size_t)2 * (size_t)g->Pn, g->pv + (size_t)d0 * 2 * (size_t)g->Pn, (size_t)32 * (size_t)V, 0, g->Pn, 0);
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
            _mm256_mask_storeu_epi16(out + (size_t)(i0 + r) * (size_t)g->D + (size_t)h * (size_t)g->hd + d, m, _mm512_cvtsepi32_epi16(y));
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
    const size_t row = (size_t)3 * (size_t)D;
    rotary_s16(qkv, 3 * D, p->cos_t, p->sin_t, N, p->heads, g.hd, p->R);     // q
    rotary_s16(qkv + D, 3 * D, p->cos_t, p->sin_t, N, p->heads, g.hd, p->R); // k
    for (int h = 0; h < p->heads; h++) {
        attn_pack_k_512(&g, qkv, h);
        attn_pack_v_512(&g, qkv, h);
        for (int i0 = 0; i0 < N; i0 += 6) {
            const int R = imin(6, N - i0);
            const int16_t *q = qkv + (size_t)i0 * row + (size_t)h * (size_t)g.hd;
            for (int j0 = 0; j0 < g.Nr; j0 += 64) BLK_CASES(attn_scores_512, &g, q, row, j0, p->score_shift)
            for (int r = 0; r < R; r++) {
                int16_t *pr = g.prob + (size_t)r * 2 * (size_t)g.Pn;
                softmax_q15(pr, g.score + (size_t)r * (size_t)g.Nr, 1, N, p->sm_m, p->sm_e);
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
 * AVX2: the same packed layouts, GEMMs and epilogues on 8 int32 / 4 int64 lanes
 * ====================================================================================== */

/* rq8v_512 on 4 int64 lanes, clamped to [amin, amax] (int64 lanes; within int32, so the
 * clamp also is requant.h's sat_s32): AVX2 has no 64-bit arithmetic shift, unsigned
 * compare or narrowing, so floor(z / 2^e) = ~(~z >> e) for z < 0 and the compare of
 * rem and thr (both in [0, 2^63)) is signed. */
X86_AVX2 INL __m256i rq4v_256(__m256i x, __m256i bias, __m256i q, __m256i left, __m256i e, __m256i mask,
                              __m256i half, __m256i amin, __m256i amax, int has_left)
{
    const __m256i zero = _mm256_setzero_si256();
    x = _mm256_add_epi64(x, bias);
    if (has_left) {
        const __m256i y = _mm256_sllv_epi64(x, left), sy = _mm256_cmpgt_epi64(zero, y);
        const __m256i back = _mm256_xor_si256(_mm256_srlv_epi64(_mm256_xor_si256(y, sy), left), sy);
        const __m256i sat = _mm256_xor_si256(_mm256_cmpgt_epi64(zero, x), _mm256_set1_epi64x(INT64_MAX));
        x = _mm256_blendv_epi8(sat, y, _mm256_cmpeq_epi64(back, x));
    }
    const __m256i hi = _mm256_mul_epi32(_mm256_srli_epi64(x, 32), q);
    const __m256i lo = _mm256_add_epi64(_mm256_mul_epu32(x, q), _mm256_set1_epi64x((int64_t)1 << 30));
    const __m256i z = _mm256_add_epi64(_mm256_add_epi64(hi, hi), _mm256_srli_epi64(lo, 31));
    const __m256i sz = _mm256_cmpgt_epi64(zero, z);
    const __m256i fl = _mm256_xor_si256(_mm256_srlv_epi64(_mm256_xor_si256(z, sz), e), sz);
    const __m256i rem = _mm256_and_si256(z, mask), thr = _mm256_sub_epi64(half, sz);
    __m256i r = _mm256_sub_epi64(fl, _mm256_cmpgt_epi64(rem, thr));
    r = _mm256_blendv_epi8(r, amin, _mm256_cmpgt_epi64(amin, r));
    return _mm256_blendv_epi8(r, amax, _mm256_cmpgt_epi64(r, amax));
}

/* requant.h's mbqm(x, m, shift) on 8 int32 lanes, one multiplier m in [0, 2^31):
 * sat_shl_s32, then srdhm = floor((x m + 2^30) / 2^31) on the even and the odd lanes
 * (vpmuldq), then rdbpot with the mask / threshold test. */
typedef struct {
    __m256i q, left, e, mask, half;
    int has_left;
} mq8;

X86_AVX2 INL mq8 mq8_set(int32_t m, int32_t shift)
{
    mq8 c;
    const int e = shift < 0 ? -(int)shift : 0;
    c.q = _mm256_set1_epi32(m);
    c.has_left = shift > 0;
    c.left = _mm256_set1_epi32(shift > 0 ? shift : 0);
    c.e = _mm256_set1_epi32(e);
    c.mask = _mm256_set1_epi32((int32_t)(((uint32_t)1 << e) - 1u)); /* e <= 31 */
    c.half = _mm256_srli_epi32(c.mask, 1);
    return c;
}

X86_AVX2 INL __m256i sat_shl8_256(__m256i x, __m256i left)
{
    const __m256i y = _mm256_sllv_epi32(x, left);
    const __m256i sat = _mm256_xor_si256(_mm256_srai_epi32(x, 31), _mm256_set1_epi32(INT32_MAX));
    return _mm256_blendv_epi8(sat, y, _mm256_cmpeq_epi32(_mm256_srav_epi32(y, left), x));
}

X86_AVX2 INL __m256i rdbpot8_256(__m256i z, __m256i e, __m256i mask, __m256i half)
{
    const __m256i rem = _mm256_and_si256(z, mask), thr = _mm256_sub_epi32(half, _mm256_srai_epi32(z, 31));
    return _mm256_sub_epi32(_mm256_srav_epi32(z, e), _mm256_cmpgt_epi32(rem, thr));
}

/* after the left shift: q per lane (qo = q >> 32 per 64-bit lane: the odd lanes' q) */
X86_AVX2 INL __m256i mbqm8v_256(__m256i x, __m256i q, __m256i qo, __m256i e, __m256i mask, __m256i half)
{
    const __m256i r30 = _mm256_set1_epi64x((int64_t)1 << 30);
    const __m256i pe = _mm256_add_epi64(_mm256_mul_epi32(x, q), r30);
    const __m256i po = _mm256_add_epi64(_mm256_mul_epi32(_mm256_srli_epi64(x, 32), qo), r30);
    const __m256i z = _mm256_blend_epi32(_mm256_srli_epi64(pe, 31), _mm256_slli_epi64(po, 1), 0xAA);
    return rdbpot8_256(z, e, mask, half);
}

X86_AVX2 INL __m256i mbqm8_256(__m256i x, const mq8 *c)
{
    if (c->has_left) x = sat_shl8_256(x, c->left);
    return mbqm8v_256(x, c->q, c->q, c->e, c->mask, c->half);
}

/* Two vectors of 4 int64 (values within int32) -> 8 int32 in order. */
X86_AVX2 INL __m256i narrow8_256(__m256i a, __m256i b)
{
    const __m256i idx = _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7);
    return _mm256_permute2x128_si256(_mm256_permutevar8x32_epi32(a, idx), _mm256_permutevar8x32_epi32(b, idx), 0x20);
}

/* 8 int32 sums (acc) or int64 sums (acc64 != NULL) of panel lanes l .. l+7 -> clamped int32. */
X86_AVX2 INL __m256i rq8_256(__m256i acc, const int64_t *acc64, const rq_panel *c, int l, int has_left, __m256i amin,
                             __m256i amax)
{
    __m256i y[2];
    for (int k = 0; k < 2; k++) {
        const __m256i x = acc64 ? _mm256_loadu_si256((const void *)(acc64 + 4 * k))
                                : _mm256_cvtepi32_epi64(k ? _mm256_extracti128_si256(acc, 1) : _mm256_castsi256_si128(acc));
        const int m = l + 4 * k;
        y[k] = rq4v_256(x, _mm256_loadu_si256((const void *)(c->bias + m)), _mm256_loadu_si256((const void *)(c->q + m)),
                        _mm256_loadu_si256((const void *)(c->left + m)), _mm256_loadu_si256((const void *)(c->e + m)),
                        _mm256_loadu_si256((const void *)(c->mask + m)), _mm256_loadu_si256((const void *)(c->half + m)),
                        amin, amax, has_left);
    }
    return narrow8_256(y[0], y[1]);
}

/* The 8 int32 of s16 / int8 memory with n < 16 valid (the rest 0), without reading past n. */
X86_AVX2 INL __m256i load16_s16_256(const int16_t *p, int n)
{
    if (n >= 16) return _mm256_loadu_si256((const void *)p);
    int16_t t[16] = {0};
    if (n > 0) memcpy(t, p, sizeof(int16_t) * (size_t)n);
    return _mm256_loadu_si256((const void *)t);
}

X86_AVX2 INL __m256i load16_s8_256(const int8_t *p, int n) /* sign-extended to 16 int16 */
{
    if (n >= 16) return _mm256_cvtepi8_epi16(_mm_loadu_si128((const void *)p));
    int8_t t[16] = {0};
    if (n > 0) memcpy(t, p, (size_t)n);
    return _mm256_cvtepi8_epi16(_mm_loadu_si128((const void *)t));
}

X86_AVX2 INL void transpose8_256(__m256i r[8])
{
    __m256i t[8], u[8];
    for (int i = 0; i < 8; i += 2) {
        t[i] = _mm256_unpacklo_epi32(r[i], r[i + 1]);
        t[i + 1] = _mm256_unpackhi_epi32(r[i], r[i + 1]);
    }
    for (int i = 0; i < 8; i += 4) {
        u[i] = _mm256_unpacklo_epi64(t[i], t[i + 2]);
        u[i + 1] = _mm256_unpackhi_epi64(t[i], t[i + 2]);
        u[i + 2] = _mm256_unpacklo_epi64(t[i + 1], t[i + 3]);
        u[i + 3] = _mm256_unpackhi_epi64(t[i + 1], t[i + 3]);
    }
    for (int i = 0; i < 4; i++) {
        r[i] = _mm256_permute2x128_si256(u[i], u[i + 4], 0x20);
        r[i + 4] = _mm256_permute2x128_si256(u[i], u[i + 4], 0x31);
    }
}

/* pack_w_512's panel with 8 x 8 transposes. */
X86_AVX2 static void pack_w_256(int16_t *pk, const int8_t *w, int Din, int Dout, int o0)
{
    const int P = (Din + 1) / 2;
    for (int p0 = 0; p0 < P; p0 += 8) {
        const int i0 = 2 * p0;
        for (int g = 0; g < 8; g++) {
            __m256i r[8];
            for (int l = 0; l < 8; l++) {
                const int o = o0 + 8 * g + l;
                r[l] = o < Dout ? load16_s8_256(w + (size_t)o * (size_t)Din + i0, Din - i0) : _mm256_setzero_si256();
            }
            transpose8_256(r);
            for (int pp = 0; pp < 8 && p0 + pp < P; pp++)
                _mm256_storeu_si256((void *)(pk + ((size_t)(p0 + pp) * 64 + (size_t)(8 * g)) * 2), r[pp]);
        }
    }
}

/* mac_512 on ymm: acc[r][v] (8 lanes) = sum_p pair(b_r, p) . pk[p][8 v .. 8 v + 7] for r < R <= 4,
 * v < V <= 2 (16 lanes of the packed line); vpmaddwd then vpaddd (no operand pair is
 * -32768 x -32768: one side is a w8 weight, a key part or a softmax probability). */
#define MAC2_ROW(r)                                                                                                \
    if (R > r) {                                                                                                   \
        const __m256i x = _mm256_set1_epi32(odd ? (int32_t)(uint16_t)b[r * ldb + (size_t)(2 * p)] : ld_pair(b + r * ldb + 2 * p)); \
        a##r##0 = _mm256_add_epi32(a##r##0, _mm256_madd_epi16(x, w0));                                            \
        if (V > 1) a##r##1 = _mm256_add_epi32(a##r##1, _mm256_madd_epi16(x, w1));                                 \
    }
#define MAC2_DECL(r) __m256i a##r##0 = z, a##r##1 = z;
#define MAC2_STORE(r)                                                                                              \
    if (R > r) {                                                                                                   \
        acc[r * V] = a##r##0;                                                                                      \
        if (V > 1) acc[r * V + 1] = a##r##1;                                                                       \
    }
X86_AVX2 INL void mac_256(const int R, const int V, __m256i *acc, const int16_t *b, size_t ldb, const int16_t *pk,
                          size_t lpk, int pa, int pb, const int odd)
{
    const __m256i z = _mm256_setzero_si256();
    MAC2_DECL(0) MAC2_DECL(1) MAC2_DECL(2) MAC2_DECL(3)
    for (int p = pa; p < pb; p++) {
        const int16_t *wp = pk + (size_t)p * lpk;
        const __m256i w0 = _mm256_loadu_si256((const void *)wp);
        const __m256i w1 = V > 1 ? _mm256_loadu_si256((const void *)(wp + 16)) : z;
        MAC2_ROW(0) MAC2_ROW(1) MAC2_ROW(2) MAC2_ROW(3)
    }
    MAC2_STORE(0) MAC2_STORE(1) MAC2_STORE(2) MAC2_STORE(3)
}

/* sums_512 on ymm (acc64[r][8 v + lane]). */
X86_AVX2 INL int sums_256(const int R, const int V, __m256i *acc, int64_t acc64[4][16], const int16_t *b, size_t ldb,
                          const int16_t *pk, size_t lpk, int n)
{
    const int Pe = n / 2;
    if (n <= FX_ACC_CHUNK) {
        mac_256(R, V, acc, b, ldb, pk, lpk, 0, Pe, 0);
        if (n & 1) {
            __m256i t[8];
            mac_256(R, V, t, b, ldb, pk, lpk, Pe, Pe + 1, 1);
            for (int i = 0; i < R * V; i++) acc[i] = _mm256_add_epi32(acc[i], t[i]);
        }
        return 0;
    }
    for (int r = 0; r < R; r++) memset(acc64[r], 0, sizeof(int64_t) * 8 * (size_t)V);
    const int nch = (Pe + PAIR_CHUNK - 1) / PAIR_CHUNK + (n & 1);
    for (int ch = 0; ch < nch; ch++) {
        const int pa = ch * PAIR_CHUNK;
        if (pa < Pe) mac_256(R, V, acc, b, ldb, pk, lpk, pa, imin(pa + PAIR_CHUNK, Pe), 0);
        else mac_256(R, V, acc, b, ldb, pk, lpk, Pe, Pe + 1, 1);
        for (int r = 0; r < R; r++)
            for (int v = 0; v < V; v++)
                for (int k = 0; k < 2; k++) {
                    int64_t *a = acc64[r] + 8 * v + 4 * k;
                    const __m128i h = k ? _mm256_extracti128_si256(acc[r * V + v], 1) : _mm256_castsi256_si128(acc[r * V + v]);
                    _mm256_storeu_si256((void *)a, _mm256_add_epi64(_mm256_loadu_si256((const void *)a), _mm256_cvtepi32_epi64(h)));
                }
    }
    return 1;
}

/* ---- linear (AVX2) ---- */

X86_AVX2 INL void linear_blk_256(const int R, int16_t *o16, int32_t *o32, const int16_t *x, int Din, int Dout,
                                 const int16_t *pk, const rq_panel *c, int has_left, int narrow, int n0, int o0,
                                 int sp, int32_t amin, int32_t amax)
{
    __m256i acc[8];
    int64_t acc64[4][16];
    const int wide = sums_256(R, 2, acc, acc64, x + (size_t)n0 * (size_t)Din, (size_t)Din, pk + 32 * sp, 128, Din);
    TAMPER_SUMS(LIN_ACC0, wide, acc, acc64, R, 2, 8, _mm256_set1_epi32, _mm256_add_epi32)
    const __m256i lo = _mm256_set1_epi64x(amin), hi = _mm256_set1_epi64x(amax);
    for (int r = 0; r < R; r++)
        for (int v = 0; v < 2; v++) {
            const int l = 16 * sp + 8 * v, o = o0 + l;
            if (o >= Dout) break;
            __m256i y;
            if (narrow) {
                const __m256i q = _mm256_loadu_si256((const void *)(c->q32 + l));
                const __m256i xv = _mm256_add_epi32(acc[r * 2 + v], _mm256_loadu_si256((const void *)(c->bias32 + l)));
                y = mbqm8v_256(xv, q, _mm256_srli_epi64(q, 32), _mm256_loadu_si256((const void *)(c->e32 + l)),
                               _mm256_loadu_si256((const void *)(c->mask32 + l)), _mm256_loadu_si256((const void *)(c->half32 + l)));
                y = _mm256_min_epi32(_mm256_max_epi32(y, _mm256_set1_epi32(amin)), _mm256_set1_epi32(amax));
            } else {
                y = rq8_256(acc[r * 2 + v], wide ? acc64[r] + 8 * v : NULL, c, l, has_left, lo, hi);
            }
            const size_t at = (size_t)(n0 + r) * (size_t)Dout + (size_t)o;
            const int n = imin(8, Dout - o);
            if (o16) {
                const __m128i y16 = _mm_packs_epi32(_mm256_castsi256_si128(y), _mm256_extracti128_si256(y, 1));
                if (n == 8) _mm_storeu_si128((void *)(o16 + at), y16);
                else {
                    int16_t t[8];
                    _mm_storeu_si128((void *)t, y16);
                    memcpy(o16 + at, t, sizeof(int16_t) * (size_t)n);
                }
            } else if (n == 8) {
                _mm256_storeu_si256((void *)(o32 + at), y);
            } else {
                int32_t t[8];
                _mm256_storeu_si256((void *)t, y);
                memcpy(o32 + at, t, sizeof(int32_t) * (size_t)n);
            }
        }
}

X86_AVX2 static void linear_dot_256(int16_t *o16, int32_t *o32, const int16_t *inp, const fx_linear_params *p,
                                    int N, int Din, int Dout)
{
    for (int n = 0; n < N; n++) {
        const int16_t *x = inp + (size_t)n * (size_t)Din; // (Din)
        for (int o = 0; o < Dout; o++) {
            const int8_t *w = p->w + (size_t)o * (size_t)Din; // (Din)
            int64_t acc = 0;
            int i = 0;
            for (int i0 = 0; i0 + 16 <= Din; i0 = i) { /* chunks of 2048 inputs: 256 products per lane */
                const int i1 = imin(Din, i0 + 8 * FX_ACC_CHUNK);
                __m256i s = _mm256_setzero_si256();
                for (i = i0; i + 16 <= i1; i += 16)
                    s = _mm256_add_epi32(s, _mm256_madd_epi16(_mm256_loadu_si256((const void *)(x + i)),
                                                              _mm256_cvtepi8_epi16(_mm_loadu_si128((const void *)(w + i)))));
                const __m256i s64 = _mm256_add_epi64(_mm256_cvtepi32_epi64(_mm256_castsi256_si128(s)),
                                                     _mm256_cvtepi32_epi64(_mm256_extracti128_si256(s, 1)));
                int64_t t[4];
                _mm256_storeu_si256((void *)t, s64);
                acc += t[0] + t[1] + t[2] + t[3];
            }
            for (; i < Din; i++) acc += (int32_t)x[i] * (int32_t)w[i];
            const int32_t v = fx_linear_out(acc + LIN_ACC0, p, o);
            if (o16) o16[(size_t)n * (size_t)Dout + (size_t)o] = (int16_t)v;
            else o32[(size_t)n * (size_t)Dout + (size_t)o] = v;
        }
    }
}

#define BLK4_CASES(F, ...)                                                                                         \
    switch (R) {                                                                                                   \
    case 4: F(4, __VA_ARGS__); break;                                                                              \
    case 3: F(3, __VA_ARGS__); break;                                                                              \
    case 2: F(2, __VA_ARGS__); break;                                                                              \
    default: F(1, __VA_ARGS__); break;                                                                             \
    }

X86_AVX2 static void linear_256(int16_t *o16, int32_t *o32, const int16_t *inp, const fx_linear_params *p, int N,
                                int Din, int Dout, void *scratch)
{
    if (N < LIN_MIN_N || Din > LIN_PACK_MAX_DIN) {
        linear_dot_256(o16, o32, inp, p, N, Din, Dout);
        return;
    }
    int16_t *pk = (int16_t *)align64(scratch); // (P, 64, 2)
    rq_panel c;
    int has_left = 0;
    for (int o = 0; o < Dout; o++) has_left |= p->shift[o] > 0;
    const int narrow = rq_narrow(p->bias, p->shift, Dout, Din);
    for (int o0 = 0; o0 < Dout; o0 += 64) {
        pack_w_256(pk, p->w, Din, Dout, o0);
        for (int l = 0; l < 64; l++) {
            const int o = o0 + l < Dout ? o0 + l : o0;
            rq_set(&c, l, p->bias ? p->bias[o] : 0, p->mult[o], p->shift[o]);
        }
        for (int sp = 0; sp < 4 && o0 + 16 * sp < Dout; sp++)
            for (int n0 = 0; n0 < N; n0 += 4) {
                const int R = imin(4, N - n0);
                BLK4_CASES(linear_blk_256, o16, o32, inp, Din, Dout, pk, &c, has_left, narrow, n0, o0, sp,
                           p->act_min, p->act_max)
            }
    }
}

/* ---- conv1d (AVX2) ---- */

/* Stride 1: the two taps of a pair interleaved 16 times at a time; other strides scalar. */
X86_AVX2 static void conv_pack_256(const conv_geo *g, int t0)
{
    if (g->stride != 1) {
        conv_pack_scalar(g, t0);
        return;
    }
    for (int p = 0; p < g->P; p++) {
        int16_t *d = g->pk + (size_t)p * CONV_TILE * 2;
        const int j0 = 2 * p, j1 = 2 * p + 1;
        const int16_t *x0 = g->xp + (size_t)(j0 / g->K) * (size_t)g->Tp + (size_t)(j0 % g->K) * (size_t)g->dil + t0;
        const int16_t *x1 = j1 < g->CK ? g->xp + (size_t)(j1 / g->K) * (size_t)g->Tp + (size_t)(j1 % g->K) * (size_t)g->dil + t0 : NULL;
        for (int h = 0; h < CONV_TILE; h += 16) {
            const __m256i a = _mm256_loadu_si256((const void *)(x0 + h));
            const __m256i b = x1 ? _mm256_loadu_si256((const void *)(x1 + h)) : _mm256_setzero_si256();
            const __m256i lo = _mm256_unpacklo_epi16(a, b), hi = _mm256_unpackhi_epi16(a, b);
            _mm256_storeu_si256((void *)(d + 2 * h), _mm256_permute2x128_si256(lo, hi, 0x20));
            _mm256_storeu_si256((void *)(d + 2 * h + 16), _mm256_permute2x128_si256(lo, hi, 0x31));
        }
    }
}

X86_AVX2 static void conv_widen_256(const conv_geo *g, const int8_t *w, int o0, int R)
{
    for (int r = 0; r < R; r++) {
        const int8_t *src = w + (size_t)(o0 + r) * (size_t)g->CK;
        int16_t *d = g->w16 + (size_t)r * 2 * (size_t)g->P;
        int j = 0;
        for (; j + 16 <= g->CK; j += 16) _mm256_storeu_si256((void *)(d + j), _mm256_cvtepi8_epi16(_mm_loadu_si128((const void *)(src + j))));
        for (; j < g->CK; j++) d[j] = src[j];
        if (g->CK & 1) d[g->CK] = 0;
    }
}

/* Channels o0 .. o0+R-1 at times t0 + 16 sp .. + 15. */
X86_AVX2 INL void conv_blk_256(const int R, const conv_geo *g, int16_t *o16, int32_t *o32, const fx_conv1d_params *p,
                               int o0, int t0, int sp, size_t cs, size_t ts, int has_left, int narrow)
{
    __m256i acc[8];
    int64_t acc64[4][16];
    const int wide = sums_256(R, 2, acc, acc64, g->w16, (size_t)2 * (size_t)g->P, g->pk + 32 * sp, 2 * CONV_TILE, 2 * g->P);
    TAMPER_SUMS(CONV_ACC0, wide, acc, acc64, R, 2, 8, _mm256_set1_epi32, _mm256_add_epi32)
    const __m256i amin = _mm256_set1_epi64x(p->act_min), amax = _mm256_set1_epi64x(p->act_max);
    const __m256i amin32 = _mm256_set1_epi32(p->act_min), amax32 = _mm256_set1_epi32(p->act_max);
    const mq8 cl = mq8_set(p->act == FX_ACT_LEAKY ? p->leaky_m : 0, p->act == FX_ACT_LEAKY ? p->leaky_e : 0);
    for (int r = 0; r < R; r++) {
        const int o = o0 + r, e = p->shift[o] < 0 ? -p->shift[o] : 0;
        const int64_t b64 = p->bias ? p->bias[o] : 0;
        const mq8 cq = mq8_set(p->mult[o], p->shift[o] < 0 ? p->shift[o] : 0);
        const __m256i bias = _mm256_set1_epi64x(b64), q = _mm256_set1_epi64x(p->mult[o]);
        const __m256i left = _mm256_set1_epi64x(p->shift[o] > 0 ? p->shift[o] : 0), ev = _mm256_set1_epi64x(e);
        const __m256i mask = _mm256_set1_epi64x((int64_t)(((uint64_t)1 << e) - 1u)), half = _mm256_srli_epi64(mask, 1);
        for (int v = 0; v < 2; v++) {
            const int t = t0 + 16 * sp + 8 * v;
            if (t >= g->Tout) break;
            __m256i y;
            if (narrow) {
                y = mbqm8_256(_mm256_add_epi32(acc[r * 2 + v], _mm256_set1_epi32((int32_t)b64)), &cq);
                y = _mm256_min_epi32(_mm256_max_epi32(y, amin32), amax32);
            } else {
                __m256i y4[2];
                for (int k = 0; k < 2; k++) {
                    const __m256i x = wide ? _mm256_loadu_si256((const void *)(acc64[r] + 8 * v + 4 * k))
                                           : _mm256_cvtepi32_epi64(k ? _mm256_extracti128_si256(acc[r * 2 + v], 1)
                                                                     : _mm256_castsi256_si128(acc[r * 2 + v]));
                    y4[k] = rq4v_256(x, bias, q, left, ev, mask, half, amin, amax, has_left);
                }
                y = narrow8_256(y4[0], y4[1]);
            }
            if (p->act == FX_ACT_RELU) y = _mm256_max_epi32(y, _mm256_setzero_si256());
            else if (p->act == FX_ACT_LEAKY)
                y = _mm256_blendv_epi8(y, mbqm8_256(y, &cl), _mm256_cmpgt_epi32(_mm256_setzero_si256(), y));
            const int n = imin(8, g->Tout - t);
            if (ts == 1 && n == 8) {
                const size_t at = (size_t)o * cs + (size_t)t;
                if (o16) _mm_storeu_si128((void *)(o16 + at), _mm_packs_epi32(_mm256_castsi256_si128(y), _mm256_extracti128_si256(y, 1)));
                else _mm256_storeu_si256((void *)(o32 + at), y);
                continue;
            }
            int32_t yv[8];
            _mm256_storeu_si256((void *)yv, y);
            for (int l = 0; l < n; l++) {
                const size_t at = (size_t)o * cs + (size_t)(t + l) * ts;
                if (o16) o16[at] = (int16_t)yv[l];
                else o32[at] = yv[l];
            }
        }
    }
}

X86_AVX2 static void conv_256(int16_t *o16, int32_t *o32, const int16_t *inp, const fx_conv1d_params *p, int Cin,
                              int T, int Cout, void *scratch)
{
    conv_geo g;
    conv_geometry(&g, Cin, T, Cout, p);
    conv_carve(&g, scratch);
    size_t cs, ts;
    fx_conv_strides(p, g.Tout, &cs, &ts);
    int has_left = 0;
    for (int o = 0; o < Cout; o++) has_left |= p->shift[o] > 0;
    const int narrow = rq_narrow(p->bias, p->shift, Cout, 2 * g.P);
    conv_pad_input(&g, inp);
    for (int t0 = 0; t0 < g.Tout; t0 += CONV_TILE) {
        conv_pack_256(&g, t0);
        for (int o0 = 0; o0 < Cout; o0 += 4) {
            const int R = imin(4, Cout - o0);
            conv_widen_256(&g, p->w, o0, R);
            for (int sp = 0; sp < 4 && t0 + 16 * sp < g.Tout; sp++)
                BLK4_CASES(conv_blk_256, &g, o16, o32, p, o0, t0, sp, cs, ts, has_left, narrow)
        }
    }
}

/* ---- attention (AVX2) ---- */

X86_AVX2 static void attn_pack_k_256(const attn_geo *g, const int16_t *qkv, int h)
{
    const size_t row = (size_t)3 * (size_t)g->D;
    for (int j0 = 0; j0 < g->Nr; j0 += 8) {
        const size_t panel = (size_t)(j0 / 64) * (size_t)g->Pq * 128, lane = (size_t)(j0 % 64);
        for (int p0 = 0; p0 < g->Pq; p0 += 8) {
            __m256i rh[8], rl[8];
            for (int l = 0; l < 8; l++) {
                const int j = j0 + l;
                const __m256i k = j < g->N ? load16_s16_256(qkv + (size_t)j * row + g->D + (size_t)h * (size_t)g->hd + 2 * p0,
                                                            g->hd - 2 * p0)
                                           : _mm256_setzero_si256();
                rh[l] = _mm256_srai_epi16(k, 8);
                rl[l] = _mm256_and_si256(k, _mm256_set1_epi16(0xff));
            }
            transpose8_256(rh);
            transpose8_256(rl);
            for (int pp = 0; pp < 8 && p0 + pp < g->Pq; pp++) {
                const size_t at = panel + (size_t)(p0 + pp) * 128 + lane * 2;
                _mm256_storeu_si256((void *)(g->kh + at), rh[pp]);
                _mm256_storeu_si256((void *)(g->kl + at), rl[pp]);
            }
        }
    }
}

X86_AVX2 static void attn_pack_v_256(const attn_geo *g, const int16_t *qkv, int h)
{
    const size_t row = (size_t)3 * (size_t)g->D;
    for (int d0 = 0; d0 < g->hdr; d0 += 64) {
        const int V = imin(4, (g->hdr - d0) / 16);
        int16_t *panel = g->pv + (size_t)d0 * 2 * (size_t)g->Pn;
        for (int c = 0; c < 16 * V; c += 16) {
            const int n = g->hd - d0 - c;
            for (int jp = 0; jp < g->Pn; jp++) {
                const int16_t *v0 = qkv + (size_t)(2 * jp) * row + 2 * g->D + (size_t)h * (size_t)g->hd + d0 + c;
                const __m256i a = load16_s16_256(v0, n);
                const __m256i b = 2 * jp + 1 < g->N ? load16_s16_256(v0 + row, n) : _mm256_setzero_si256();
                const __m256i lo = _mm256_unpacklo_epi16(a, b), hi = _mm256_unpackhi_epi16(a, b);
                int16_t *d = panel + (size_t)jp * 32 * (size_t)V + 2 * c;
                _mm256_storeu_si256((void *)d, _mm256_permute2x128_si256(lo, hi, 0x20));
                _mm256_storeu_si256((void *)(d + 16), _mm256_permute2x128_si256(lo, hi, 0x31));
            }
        }
    }
}

/* Scores of R queries against the 16 keys j0 .. j0+15. */
X86_AVX2 INL void attn_scores_256(const int R, const attn_geo *g, const int16_t *q, size_t row, int j0, int shift)
{
    __m256i sh[8], sl[8];
    const size_t off = (size_t)(j0 / 64) * (size_t)g->Pq * 128 + (size_t)(j0 % 64) * 2;
    mac_256(R, 2, sh, q, row, g->kh + off, 128, 0, g->Pq, 0);
    mac_256(R, 2, sl, q, row, g->kl + off, 128, 0, g->Pq, 0);
    const __m256i zero = _mm256_setzero_si256(), e = _mm256_set1_epi64x(shift);
    const __m256i mask = _mm256_set1_epi64x((int64_t)(((uint64_t)1 << shift) - 1u)), half = _mm256_srli_epi64(mask, 1);
    const __m256i lo = _mm256_set1_epi64x(INT32_MIN), hi = _mm256_set1_epi64x(INT32_MAX);
    for (int r = 0; r < R; r++)
        for (int v = 0; v < 2; v++) {
            __m256i y[2];
            for (int k = 0; k < 2; k++) {
                const __m128i h8 = k ? _mm256_extracti128_si256(sh[r * 2 + v], 1) : _mm256_castsi256_si128(sh[r * 2 + v]);
                const __m128i l8 = k ? _mm256_extracti128_si256(sl[r * 2 + v], 1) : _mm256_castsi256_si128(sl[r * 2 + v]);
                const __m256i s64 = _mm256_add_epi64(_mm256_slli_epi64(_mm256_cvtepi32_epi64(h8), 8), _mm256_cvtepi32_epi64(l8));
                const __m256i sz = _mm256_cmpgt_epi64(zero, s64);
                const __m256i fl = _mm256_xor_si256(_mm256_srlv_epi64(_mm256_xor_si256(s64, sz), e), sz);
                const __m256i rem = _mm256_and_si256(s64, mask), thr = _mm256_sub_epi64(half, sz);
                __m256i t = _mm256_sub_epi64(fl, _mm256_cmpgt_epi64(rem, thr));
                t = _mm256_blendv_epi8(t, lo, _mm256_cmpgt_epi64(lo, t));
                y[k] = _mm256_blendv_epi8(t, hi, _mm256_cmpgt_epi64(t, hi));
            }
            _mm256_storeu_si256((void *)(g->score + (size_t)r * (size_t)g->Nr + j0 + 8 * v), narrow8_256(y[0], y[1]));
        }
}

/* Outputs of R queries, dims d0 + 16 sp .. + 15 of a panel of V vectors. */
X86_AVX2 INL void attn_out_256(const int R, const attn_geo *g, int16_t *out, int i0, int h, int d0, int V, int sp,
                               const fx_attention_params *p)
{
    __m256i acc[8];
    mac_256(R, 2, acc, g->prob, (size_t)2 * (size_t)g->Pn, g->pv + (size_t)d0 * 2 * (size_t)g->Pn + 32 * sp, (size_t)32 * (size_t)V, 0, g->Pn, 0);
    const int e = p->av_e < 0 ? -p->av_e : 0;
    const __m256i z = _mm256_setzero_si256(), q = _mm256_set1_epi64x(p->av_m);
    const __m256i left = _mm256_set1_epi64x(p->av_e > 0 ? p->av_e : 0), ev = _mm256_set1_epi64x(e);
    const __m256i mask = _mm256_set1_epi64x((int64_t)(((uint64_t)1 << e) - 1u)), half = _mm256_srli_epi64(mask, 1);
    const __m256i lo = _mm256_set1_epi64x(-32768), hi = _mm256_set1_epi64x(32767);
    for (int r = 0; r < R; r++)
        for (int v = 0; v < 2; v++) {
            const int d = d0 + 16 * sp + 8 * v, n = imin(8, g->hd - d);
            if (n <= 0) break;
            __m256i y4[2];
            for (int k = 0; k < 2; k++) {
                const __m128i a = k ? _mm256_extracti128_si256(acc[r * 2 + v], 1) : _mm256_castsi256_si128(acc[r * 2 + v]);
                y4[k] = rq4v_256(_mm256_cvtepi32_epi64(a), z, q, left, ev, mask, half, lo, hi, p->av_e > 0);
            }
            const __m256i y = narrow8_256(y4[0], y4[1]);
            int16_t t[8];
            _mm_storeu_si128((void *)t, _mm_packs_epi32(_mm256_castsi256_si128(y), _mm256_extracti128_si256(y, 1)));
            memcpy(out + (size_t)(i0 + r) * (size_t)g->D + (size_t)h * (size_t)g->hd + d, t, sizeof(int16_t) * (size_t)n);
        }
}

X86_AVX2 static void attention_256(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D,
                                   void *scratch)
{
    attn_geo g;
    attn_geometry(&g, N, D, p->heads);
    attn_carve(&g, scratch);
    const size_t row = (size_t)3 * (size_t)D;
    rotary_s16(qkv, 3 * D, p->cos_t, p->sin_t, N, p->heads, g.hd, p->R);     // q
    rotary_s16(qkv + D, 3 * D, p->cos_t, p->sin_t, N, p->heads, g.hd, p->R); // k
    for (int h = 0; h < p->heads; h++) {
        attn_pack_k_256(&g, qkv, h);
        attn_pack_v_256(&g, qkv, h);
        for (int i0 = 0; i0 < N; i0 += 4) {
            const int R = imin(4, N - i0);
            const int16_t *q = qkv + (size_t)i0 * row + (size_t)h * (size_t)g.hd;
            for (int j0 = 0; j0 < N; j0 += 16) BLK4_CASES(attn_scores_256, &g, q, row, j0, p->score_shift)
            for (int r = 0; r < R; r++) {
                int16_t *pr = g.prob + (size_t)r * 2 * (size_t)g.Pn;
                softmax_q15(pr, g.score + (size_t)r * (size_t)g.Nr, 1, N, p->sm_m, p->sm_e);
                if (N & 1) pr[N] = 0;
            }
            for (int d0 = 0; d0 < g.hdr; d0 += 64) {
                const int V = imin(4, (g.hdr - d0) / 16);
                for (int sp = 0; sp < V; sp++) BLK4_CASES(attn_out_256, &g, out, i0, h, d0, V, sp, p)
            }
        }
    }
}

/* ---- elementwise and row kernels (AVX2, levels 1 and 2) ---------------------------------- */

/* sat_add_s32 on 8 lanes: where the sum overflowed (the operands agree in sign, the sum
 * does not), INT32_MIN / INT32_MAX by the sign of a. */
X86_AVX2 INL __m256i sat_add8_256(__m256i a, __m256i b)
{
    const __m256i s = _mm256_add_epi32(a, b);
    const __m256i ovf = _mm256_and_si256(_mm256_xor_si256(a, s), _mm256_xor_si256(b, s));
    const __m256i sat = _mm256_xor_si256(_mm256_srai_epi32(a, 31), _mm256_set1_epi32(INT32_MAX));
    return _mm256_blendv_epi8(s, sat, _mm256_srai_epi32(ovf, 31));
}

/* 16 int32 (two vectors) -> 16 saturated int16 in order. */
X86_AVX2 INL __m256i packs16_256(__m256i a, __m256i b)
{
    return _mm256_permute4x64_epi64(_mm256_packs_epi32(a, b), 0xd8);
}

X86_AVX2 INL void store_s16_256(int16_t *out, __m256i v, int n) /* n < 16: the first n */
{
    if (n >= 16) {
        _mm256_storeu_si256((void *)out, v);
        return;
    }
    int16_t t[16];
    _mm256_storeu_si256((void *)t, v);
    memcpy(out, t, sizeof(int16_t) * (size_t)n);
}

X86_AVX2 INL __m256i lo8_256(__m256i v) { return _mm256_cvtepi16_epi32(_mm256_castsi256_si128(v)); }
X86_AVX2 INL __m256i hi8_256(__m256i v) { return _mm256_cvtepi16_epi32(_mm256_extracti128_si256(v, 1)); }

/* add_s16 (fixed_kernels.h), 16 values at a time. */
X86_AVX2 static void add_s16_256(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fx_add_params *p)
{
    const mq8 ca = mq8_set(p->a_m, p->a_e), cb = mq8_set(p->b_m, p->b_e), co = mq8_set(p->out_m, p->out_e);
    const __m256i ls = _mm256_set1_epi32(p->left_shift), lo = _mm256_set1_epi32(p->act_min), hi = _mm256_set1_epi32(p->act_max);
    for (size_t i = 0; i < n; i += 16) {
        const int m = n - i >= 16 ? 16 : (int)(n - i);
        const __m256i va = load16_s16_256(a + i, m), vb = load16_s16_256(b + i, m);
        __m256i y[2];
        for (int k = 0; k < 2; k++) {
            const __m256i xa = sat_shl8_256(k ? hi8_256(va) : lo8_256(va), ls);
            const __m256i xb = sat_shl8_256(k ? hi8_256(vb) : lo8_256(vb), ls);
            const __m256i sum = sat_add8_256(mbqm8_256(xa, &ca), mbqm8_256(xb, &cb));
            y[k] = _mm256_min_epi32(_mm256_max_epi32(mbqm8_256(sum, &co), lo), hi);
        }
        store_s16_256(out + i, packs16_256(y[0], y[1]), m);
    }
}

/* mbqm64 of int64 lanes with one multiplier (fx: rq4v_256 without a bias), -> 8 int32. */
X86_AVX2 INL __m256i mbqm64x8_256(__m256i x0, __m256i x1, int32_t m, int32_t shift, __m256i lo, __m256i hi)
{
    const int e = shift < 0 ? -(int)shift : 0;
    const __m256i z = _mm256_setzero_si256(), q = _mm256_set1_epi64x(m), ev = _mm256_set1_epi64x(e);
    const __m256i left = _mm256_set1_epi64x(shift > 0 ? shift : 0);
    const __m256i mask = _mm256_set1_epi64x((int64_t)(((uint64_t)1 << e) - 1u)), half = _mm256_srli_epi64(mask, 1);
    return narrow8_256(rq4v_256(x0, z, q, left, ev, mask, half, lo, hi, shift > 0),
                       rq4v_256(x1, z, q, left, ev, mask, half, lo, hi, shift > 0));
}

/* layernorm_s16: the row sums S1, S2 in vectors (x^2 pairs as unsigned 32-bit: at most
 * 2^31), the inverse square root as kernels_elem.c's layernorm_row, then per value
 * z = mbqm(D x - S1, m_inv, e_inv), y = z gamma (+ beta) in int64, sat16(mbqm64(y, mult, shift)). */
X86_AVX2 static void layernorm_s16_256(int16_t *out, const int16_t *inp, const fx_layernorm_params *p, int N, int D)
{
    const __m256i lo64 = _mm256_set1_epi64x(-32768), hi64 = _mm256_set1_epi64x(32767), one = _mm256_set1_epi16(1);
    for (int n = 0; n < N; n++) {
        const int16_t *x = inp + (size_t)n * (size_t)D; // (D)
        __m256i s1v = _mm256_setzero_si256(), s2v = _mm256_setzero_si256();
        for (int i = 0; i < D; i += 16) {
            const __m256i v = load16_s16_256(x + i, D - i), sq = _mm256_madd_epi16(v, v);
            s1v = _mm256_add_epi32(s1v, _mm256_madd_epi16(v, one));
            s2v = _mm256_add_epi64(s2v, _mm256_add_epi64(_mm256_cvtepu32_epi64(_mm256_castsi256_si128(sq)),
                                                         _mm256_cvtepu32_epi64(_mm256_extracti128_si256(sq, 1))));
        }
        int32_t t1[8];
        int64_t t2[4];
        _mm256_storeu_si256((void *)t1, s1v);
        _mm256_storeu_si256((void *)t2, s2v);
        const int32_t s1 = t1[0] + t1[1] + t1[2] + t1[3] + t1[4] + t1[5] + t1[6] + t1[7];
        const int64_t s2 = t2[0] + t2[1] + t2[2] + t2[3];
        const int64_t V = (int64_t)D * s2 - (int64_t)s1 * s1 + (int64_t)D * D * p->eps_q;
        int32_t m_inv = 0;
        int e_inv = 0;
        if (V > 0) e_inv = 43 - fx_inv_sqrt_q31((uint64_t)V, &m_inv);
        const mq8 cz = mq8_set(m_inv, e_inv);
        const __m256i Dv = _mm256_set1_epi32(D), s1b = _mm256_set1_epi32(s1);
        for (int i = 0; i < D; i += 16) {
            const int m = imin(16, D - i);
            const __m256i v = load16_s16_256(x + i, m), g = load16_s16_256(p->gamma + i, m);
            __m256i y[2];
            for (int k = 0; k < 2; k++) {
                const __m256i d = _mm256_sub_epi32(_mm256_mullo_epi32(Dv, k ? hi8_256(v) : lo8_256(v)), s1b);
                const __m256i z = m_inv ? mbqm8_256(d, &cz) : _mm256_setzero_si256();
                const __m256i gk = k ? hi8_256(g) : lo8_256(g);
                /* z gamma in int64: even lanes, odd lanes, then back in order */
                const __m256i pe = _mm256_mul_epi32(z, gk);
                const __m256i po = _mm256_mul_epi32(_mm256_srli_epi64(z, 32), _mm256_srli_epi64(gk, 32));
                __m256i y0 = _mm256_unpacklo_epi64(pe, po), y1 = _mm256_unpackhi_epi64(pe, po);
                /* y0 = lanes 0 1 4 5, y1 = 2 3 6 7: reorder to 0 1 2 3 / 4 5 6 7 */
                const __m256i a0 = _mm256_permute2x128_si256(y0, y1, 0x20), a1 = _mm256_permute2x128_si256(y0, y1, 0x31);
                y0 = a0;
                y1 = a1;
                if (p->beta) {
                    const int at = i + 8 * k, c = imin(8, D - at);
                    int64_t bt[8] = {0};
                    if (c > 0) memcpy(bt, p->beta + at, sizeof(int64_t) * (size_t)c);
                    y0 = _mm256_add_epi64(y0, _mm256_loadu_si256((const void *)bt));
                    y1 = _mm256_add_epi64(y1, _mm256_loadu_si256((const void *)(bt + 4)));
                }
                y[k] = mbqm64x8_256(y0, y1, p->mult, p->shift, lo64, hi64);
            }
            store_s16_256(out + (size_t)n * (size_t)D + i, packs16_256(y[0], y[1]), m);
        }
    }
}

/* fx_exp2_neg_q30(f) on 8 lanes, f in [0, 2^16): the table by vpgatherdd, the
 * interpolation RDBPOT((a - b) r, 10) of a nonnegative product as
 * (d >> 10) r + (((d & 1023) r + 512) >> 10) (d = a - b < 2^24: 32-bit exact). */
X86_AVX2 INL __m256i exp2_neg8_256(__m256i f)
{
    const __m256i j = _mm256_and_si256(_mm256_srli_epi32(f, 10), _mm256_set1_epi32(63));
    const __m256i r = _mm256_and_si256(f, _mm256_set1_epi32(1023));
    const __m256i a = _mm256_i32gather_epi32(fx_exp2_table, j, 4), b = _mm256_i32gather_epi32(fx_exp2_table + 1, j, 4);
    const __m256i d = _mm256_sub_epi32(a, b);
    const __m256i lo = _mm256_srli_epi32(_mm256_add_epi32(_mm256_mullo_epi32(_mm256_and_si256(d, _mm256_set1_epi32(1023)), r),
                                                          _mm256_set1_epi32(512)), 10);
    return _mm256_sub_epi32(a, _mm256_add_epi32(_mm256_mullo_epi32(_mm256_srli_epi32(d, 10), r), lo));
}

/* (v + 2^(s-1)) >> s for v in [0, 2^31) and s >= 0 per lane (unsigned: RDBPOT of a
 * nonnegative v; vpsllvd / vpsrlvd give 0 for counts >= 32, so s = 0 gives v and
 * s >= 32 gives 0, the values of rdbpot64 there). */
X86_AVX2 INL __m256i rshr_round8_256(__m256i v, __m256i s)
{
    const __m256i h = _mm256_sllv_epi32(_mm256_set1_epi32(1), _mm256_sub_epi32(s, _mm256_set1_epi32(1)));
    return _mm256_srlv_epi32(_mm256_add_epi32(v, h), s);
}

/* fx_sigmoid_q15 of 8 int32 lanes (fixed_kernels.h): t = mbqm(-x, t_m, t_e), e = fx_exp2_q16(t),
 * den = 2^16 + e, sigmoid = (2^31 + den / 2) / den; the 32-bit division per lane in
 * scalar code (exact; x86 has no vector integer division). */
X86_AVX2 INL __m256i sigmoid8_256(__m256i x, const mq8 *ct)
{
    const __m256i t = mbqm8_256(_mm256_sub_epi32(_mm256_setzero_si256(), x), ct);
    /* fx_exp2_q16(t): n = floor(t / 2^16), f = t mod 2^16 */
    const __m256i n = _mm256_srai_epi32(t, 16), f = _mm256_and_si256(t, _mm256_set1_epi32(0xffff));
    const __m256i f0 = _mm256_cmpeq_epi32(f, _mm256_setzero_si256());
    const __m256i g = _mm256_and_si256(_mm256_sub_epi32(_mm256_set1_epi32(65536), f), _mm256_set1_epi32(0xffff));
    const __m256i v = _mm256_blendv_epi8(_mm256_slli_epi32(exp2_neg8_256(g), 1), _mm256_set1_epi32(1 << 30), f0);
    __m256i e = rshr_round8_256(v, _mm256_max_epi32(_mm256_sub_epi32(_mm256_set1_epi32(14), n), _mm256_setzero_si256()));
    e = _mm256_blendv_epi8(e, _mm256_set1_epi32(INT32_MAX), _mm256_cmpgt_epi32(n, _mm256_set1_epi32(14)));
    const __m256i den = _mm256_add_epi32(e, _mm256_set1_epi32(65536));
    const __m256i num = _mm256_add_epi32(_mm256_srli_epi32(den, 1), _mm256_set1_epi32(INT32_MIN)); /* 2^31 + den/2 */
    uint32_t dn[8], nm[8], q[8];
    _mm256_storeu_si256((void *)dn, den);
    _mm256_storeu_si256((void *)nm, num);
    for (int l = 0; l < 8; l++) q[l] = nm[l] / dn[l];
    return _mm256_loadu_si256((const void *)q);
}

/* swiglu_s16: a g in int32 (|a g| <= 2^30), RDBPOT(a g sigmoid, 15) without the 2^45
 * product: with A = a g = Ah 2^15 + Al (Al in [0, 2^15)),
 * RDBPOT(A s, 15) = Ah s + ((Al s + 2^14 - (A s < 0)) >> 15); then mbqm64 of that int32,
 * which is the 32-bit mbqm for y_e <= 0 (no left shift), the int64 one otherwise. */
X86_AVX2 static void swiglu_s16_256(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p)
{
    const mq8 ct = mq8_set(p->t_m, p->t_e), cy = mq8_set(p->y_m, p->y_e);
    const __m256i lo64 = _mm256_set1_epi64x(INT32_MIN), hi64 = _mm256_set1_epi64x(INT32_MAX);
    for (int n = 0; n < N; n++) {
        const int16_t *a = inp + (size_t)n * 2 * (size_t)H, *g = a + H; // (H), (H)
        for (int i = 0; i < H; i += 16) {
            const int m = imin(16, H - i);
            const __m256i va = load16_s16_256(a + i, m), vg = load16_s16_256(g + i, m);
            __m256i y[2];
            for (int k = 0; k < 2; k++) {
                const __m256i gk = k ? hi8_256(vg) : lo8_256(vg), ak = k ? hi8_256(va) : lo8_256(va);
                const __m256i sg = sigmoid8_256(gk, &ct), A = _mm256_mullo_epi32(ak, gk);
                const __m256i neg = _mm256_andnot_si256(_mm256_cmpeq_epi32(sg, _mm256_setzero_si256()),
                                                        _mm256_srai_epi32(A, 31)); /* -1 where A s < 0 */
                const __m256i al = _mm256_and_si256(A, _mm256_set1_epi32(32767));
                const __m256i r = _mm256_srli_epi32(_mm256_add_epi32(_mm256_add_epi32(_mm256_mullo_epi32(al, sg),
                                                                                      _mm256_set1_epi32(1 << 14)), neg), 15);
                const __m256i v = _mm256_add_epi32(_mm256_mullo_epi32(_mm256_srai_epi32(A, 15), sg), r);
                if (p->y_e <= 0) y[k] = mbqm8_256(v, &cy);
                else y[k] = mbqm64x8_256(_mm256_cvtepi32_epi64(_mm256_castsi256_si128(v)),
                                         _mm256_cvtepi32_epi64(_mm256_extracti128_si256(v, 1)), p->y_m, p->y_e, lo64, hi64);
            }
            store_s16_256(out + (size_t)n * (size_t)H + i, packs16_256(y[0], y[1]), m);
        }
    }
}

/* silu_s16: x sigmoid(x) (|.| <= 2^30), sat16(mbqm(., y_m, y_e)); out may alias inp. */
X86_AVX2 static void silu_s16_256(int16_t *out, const int16_t *inp, size_t n, const fx_silu_params *p)
{
    const mq8 ct = mq8_set(p->t_m, p->t_e), cy = mq8_set(p->y_m, p->y_e);
    for (size_t i = 0; i < n; i += 16) {
        const int m = n - i >= 16 ? 16 : (int)(n - i);
        const __m256i v = load16_s16_256(inp + i, m);
        __m256i y[2];
        for (int k = 0; k < 2; k++) {
            const __m256i x = k ? hi8_256(v) : lo8_256(v);
            y[k] = mbqm8_256(_mm256_mullo_epi32(x, sigmoid8_256(x, &ct)), &cy);
        }
        store_s16_256(out + i, packs16_256(y[0], y[1]), m);
    }
}

/* softmax_q15, one row: t = mbqm(sat32(max - x), mult, shift) (clamped at 0),
 * e = RDBPOT(fx_exp2_neg_q30(t & 0xffff), t >> 16) or 0 from t >= 31 * 2^16, the sum in
 * int64 lanes, one scalar reciprocal, p = min((e recip + 2^46) >> 47, 32767) with
 * recip = 2^32 (sum = 2^30) as min((e + 2^14) >> 15, 32767). */
X86_AVX2 INL __m256i softmax_e8_256(__m256i x, __m256i mx, const mq8 *c, __m256i valid)
{
    __m256i d = _mm256_sub_epi32(mx, x); /* max - x >= 0: a negative result wrapped */
    d = _mm256_blendv_epi8(d, _mm256_set1_epi32(INT32_MAX), _mm256_srai_epi32(d, 31));
    const __m256i t = _mm256_max_epi32(mbqm8_256(d, c), _mm256_setzero_si256());
    const __m256i v = exp2_neg8_256(_mm256_and_si256(t, _mm256_set1_epi32(0xffff)));
    const __m256i e = rshr_round8_256(v, _mm256_srai_epi32(t, 16));
    const __m256i keep = _mm256_and_si256(valid, _mm256_cmpgt_epi32(_mm256_set1_epi32(31 << 16), t));
    return _mm256_and_si256(e, keep);
}

#define SOFTMAX_KEEP 1024
X86_AVX2 static void softmax_row_256(int16_t *out, const int32_t *x, int n, int32_t mult, int32_t shift)
{
    const mq8 c = mq8_set(mult, shift);
    const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    __m256i mxv = _mm256_set1_epi32(INT32_MIN);
    for (int j = 0; j < n; j += 8) {
        const __m256i valid = _mm256_cmpgt_epi32(_mm256_set1_epi32(n - j), lane);
        const __m256i v = _mm256_maskload_epi32(x + j, valid);
        mxv = _mm256_max_epi32(mxv, _mm256_blendv_epi8(_mm256_set1_epi32(INT32_MIN), v, valid));
    }
    int32_t t8[8];
    _mm256_storeu_si256((void *)t8, mxv);
    int32_t mx = t8[0];
    for (int l = 1; l < 8; l++) mx = t8[l] > mx ? t8[l] : mx;
    const __m256i mxb = _mm256_set1_epi32(mx);
    __m256i sv = _mm256_setzero_si256();
    int32_t ebuf[SOFTMAX_KEEP + 16]; /* the exponentials, when the row is short enough to keep them */
    const int keep = n <= SOFTMAX_KEEP;
    for (int j = 0; j < n; j += 8) {
        const __m256i valid = _mm256_cmpgt_epi32(_mm256_set1_epi32(n - j), lane);
        const __m256i e = softmax_e8_256(_mm256_maskload_epi32(x + j, valid), mxb, &c, valid);
        if (keep) _mm256_storeu_si256((void *)(ebuf + j), e);
        sv = _mm256_add_epi64(sv, _mm256_add_epi64(_mm256_cvtepu32_epi64(_mm256_castsi256_si128(e)),
                                                   _mm256_cvtepu32_epi64(_mm256_extracti128_si256(e, 1))));
    }
    int64_t s4[4];
    _mm256_storeu_si256((void *)s4, sv);
    const uint64_t sum = (uint64_t)(s4[0] + s4[1] + s4[2] + s4[3]);
    const uint64_t recip = ((uint64_t)1 << 62) / sum; /* sum >= 2^30: recip <= 2^32 */
    const __m256i rv = _mm256_set1_epi64x((int64_t)recip), r46 = _mm256_set1_epi64x((int64_t)1 << 46);
    for (int j = 0; j < n; j += 16) {
        __m256i pv[2];
        for (int k = 0; k < 2; k++) {
            const int jj = j + 8 * k;
            const __m256i valid = _mm256_cmpgt_epi32(_mm256_set1_epi32(n - jj), lane);
            const __m256i e = keep ? _mm256_and_si256(_mm256_loadu_si256((const void *)(ebuf + jj)), valid)
                                   : softmax_e8_256(_mm256_maskload_epi32(x + jj, valid), mxb, &c, valid);
            __m256i pr;
            if (recip >> 32) {
                pr = _mm256_srli_epi32(_mm256_add_epi32(e, _mm256_set1_epi32(1 << 14)), 15);
            } else {
                const __m256i pe = _mm256_srli_epi64(_mm256_add_epi64(_mm256_mul_epu32(e, rv), r46), 47);
                const __m256i po = _mm256_srli_epi64(_mm256_add_epi64(_mm256_mul_epu32(_mm256_srli_epi64(e, 32), rv), r46), 47);
                pr = _mm256_blend_epi32(pe, _mm256_slli_epi64(po, 32), 0xAA);
            }
            pv[k] = _mm256_min_epi32(pr, _mm256_set1_epi32(32767));
        }
        store_s16_256(out + j, packs16_256(pv[0], pv[1]), imin(16, n - j));
    }
}

/* rotary_s16: 8 pairs at a time; a c - b s and b c + a s in int32 (|.| < 2^31), RDBPOT by
 * (v + 2^14 - (v < 0)) >> 15, saturated to int16 by vpackssdw. */
X86_AVX2 static void rotary_s16_256(int16_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads,
                                    int head_dim, int R)
{
    const int h = R / 2;
    const __m256i r14 = _mm256_set1_epi32(1 << 14);
    for (int p = 0; p < N; p++) {
        const int16_t *c = cos_t + (size_t)p * (size_t)h, *s = sin_t + (size_t)p * (size_t)h; // (R/2) Q15
        for (int hd = 0; hd < heads; hd++) {
            int16_t *v = x + (size_t)p * (size_t)stride + (size_t)hd * (size_t)head_dim; // (head_dim)
            int i = 0;
            for (; i + 8 <= h; i += 8) {
                const __m256i a = _mm256_cvtepi16_epi32(_mm_loadu_si128((const void *)(v + i)));
                const __m256i b = _mm256_cvtepi16_epi32(_mm_loadu_si128((const void *)(v + i + h)));
                const __m256i cv = _mm256_cvtepi16_epi32(_mm_loadu_si128((const void *)(c + i)));
                const __m256i sv = _mm256_cvtepi16_epi32(_mm_loadu_si128((const void *)(s + i)));
                __m256i u = _mm256_sub_epi32(_mm256_mullo_epi32(a, cv), _mm256_mullo_epi32(b, sv));
                __m256i w = _mm256_add_epi32(_mm256_mullo_epi32(b, cv), _mm256_mullo_epi32(a, sv));
                u = _mm256_srai_epi32(_mm256_add_epi32(_mm256_add_epi32(u, r14), _mm256_srai_epi32(u, 31)), 15);
                w = _mm256_srai_epi32(_mm256_add_epi32(_mm256_add_epi32(w, r14), _mm256_srai_epi32(w, 31)), 15);
                const __m256i pk = _mm256_permute4x64_epi64(_mm256_packs_epi32(u, w), 0xd8); /* u0..7 | w0..7 */
                _mm_storeu_si128((void *)(v + i), _mm256_castsi256_si128(pk));
                _mm_storeu_si128((void *)(v + i + h), _mm256_extracti128_si256(pk, 1));
            }
            for (; i < h; i++) {
                const int64_t a = v[i], b = v[i + h];
                v[i] = sat_s16((int32_t)rdbpot64(a * c[i] - b * s[i], 15));
                v[i + h] = sat_s16((int32_t)rdbpot64(b * c[i] + a * s[i], 15));
            }
        }
    }
}

/* ---- elementwise and row kernels on AVX-512 (level 2): the AVX2 forms above on 16 lanes ---- */

typedef struct {
    __m512i q, left, e, mask, half;
    int has_left;
} mq16;

X86_AVX512 INL mq16 mq16_set(int32_t m, int32_t shift)
{
    mq16 c;
    const int e = shift < 0 ? -(int)shift : 0;
    c.q = _mm512_set1_epi32(m);
    c.has_left = shift > 0;
    c.left = _mm512_set1_epi32(shift > 0 ? shift : 0);
    c.e = _mm512_set1_epi32(e);
    c.mask = _mm512_set1_epi32((int32_t)(((uint32_t)1 << e) - 1u));
    c.half = _mm512_srli_epi32(c.mask, 1);
    return c;
}

X86_AVX512 INL __m512i sat_shl16_512(__m512i x, __m512i left)
{
    const __m512i y = _mm512_sllv_epi32(x, left);
    const __m512i sat = _mm512_xor_si512(_mm512_srai_epi32(x, 31), _mm512_set1_epi32(INT32_MAX));
    return _mm512_mask_blend_epi32(_mm512_cmpeq_epi32_mask(_mm512_srav_epi32(y, left), x), sat, y);
}

/* mbqm on 16 int32 lanes (mbqm8_256's steps) */
X86_AVX512 INL __m512i mbqm16c_512(__m512i x, const mq16 *c)
{
    if (c->has_left) x = sat_shl16_512(x, c->left);
    const __m512i r30 = _mm512_set1_epi64((int64_t)1 << 30);
    const __m512i pe = _mm512_add_epi64(_mm512_mul_epi32(x, c->q), r30);
    const __m512i po = _mm512_add_epi64(_mm512_mul_epi32(_mm512_srli_epi64(x, 32), c->q), r30);
    const __m512i z = _mm512_mask_blend_epi32(0xAAAA, _mm512_srli_epi64(pe, 31), _mm512_slli_epi64(po, 1));
    const __m512i rem = _mm512_and_si512(z, c->mask), thr = _mm512_sub_epi32(c->half, _mm512_srai_epi32(z, 31));
    const __m512i fl = _mm512_srav_epi32(z, c->e);
    return _mm512_mask_add_epi32(fl, _mm512_cmpgt_epi32_mask(rem, thr), fl, _mm512_set1_epi32(1));
}

X86_AVX512 INL __m512i sat_add16_512(__m512i a, __m512i b)
{
    const __m512i s = _mm512_add_epi32(a, b);
    const __m512i ovf = _mm512_and_si512(_mm512_xor_si512(a, s), _mm512_xor_si512(b, s));
    const __m512i sat = _mm512_xor_si512(_mm512_srai_epi32(a, 31), _mm512_set1_epi32(INT32_MAX));
    return _mm512_mask_blend_epi32(_mm512_cmplt_epi32_mask(ovf, _mm512_setzero_si512()), s, sat);
}

X86_AVX512 INL __m512i ld16_512(const int16_t *p, int n) /* 16 s16 (n valid) -> int32 */
{
    return _mm512_cvtepi16_epi32(_mm256_maskz_loadu_epi16(m16(n), p));
}
X86_AVX512 INL void st16_512(int16_t *p, __m512i v, int n) /* saturated to int16 */
{
    _mm256_mask_storeu_epi16(p, m16(n), _mm512_cvtsepi32_epi16(v));
}

X86_AVX512 static void add_s16_512(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fx_add_params *p)
{
    const mq16 ca = mq16_set(p->a_m, p->a_e), cb = mq16_set(p->b_m, p->b_e), co = mq16_set(p->out_m, p->out_e);
    const __m512i ls = _mm512_set1_epi32(p->left_shift), lo = _mm512_set1_epi32(p->act_min), hi = _mm512_set1_epi32(p->act_max);
    for (size_t i = 0; i < n; i += 16) {
        const int m = n - i >= 16 ? 16 : (int)(n - i);
        const __m512i xa = sat_shl16_512(ld16_512(a + i, m), ls), xb = sat_shl16_512(ld16_512(b + i, m), ls);
        const __m512i sum = sat_add16_512(mbqm16c_512(xa, &ca), mbqm16c_512(xb, &cb));
        st16_512(out + i, _mm512_min_epi32(_mm512_max_epi32(mbqm16c_512(sum, &co), lo), hi), m);
    }
}

X86_AVX512 static void layernorm_s16_512(int16_t *out, const int16_t *inp, const fx_layernorm_params *p, int N, int D)
{
    const int e = p->shift < 0 ? -(int)p->shift : 0;
    const __m512i z64 = _mm512_setzero_si512(), q = _mm512_set1_epi64(p->mult), ev = _mm512_set1_epi64(e);
    const __m512i left = _mm512_set1_epi64(p->shift > 0 ? p->shift : 0);
    const __m512i mask = _mm512_set1_epi64((int64_t)(((uint64_t)1 << e) - 1u)), half = _mm512_srli_epi64(mask, 1);
    const __m512i lo = _mm512_set1_epi32(-32768), hi = _mm512_set1_epi32(32767);
    for (int n = 0; n < N; n++) {
        const int16_t *x = inp + (size_t)n * (size_t)D; // (D)
        __m512i s1v = _mm512_setzero_si512(), s2v = _mm512_setzero_si512();
        for (int i = 0; i < D; i += 32) {
            const __m512i v = _mm512_maskz_loadu_epi16(D - i >= 32 ? 0xffffffffu : ((1u << (D - i)) - 1u), x + i);
            const __m512i sq = _mm512_madd_epi16(v, v); /* pairs of squares: <= 2^31, unsigned */
            s1v = _mm512_add_epi32(s1v, _mm512_madd_epi16(v, _mm512_set1_epi16(1)));
            s2v = _mm512_add_epi64(s2v, _mm512_add_epi64(_mm512_cvtepu32_epi64(_mm512_castsi512_si256(sq)),
                                                         _mm512_cvtepu32_epi64(_mm512_extracti64x4_epi64(sq, 1))));
        }
        const int32_t s1 = _mm512_reduce_add_epi32(s1v); /* |s1| <= 2^27 */
        const int64_t s2 = _mm512_reduce_add_epi64(s2v);
        const int64_t V = (int64_t)D * s2 - (int64_t)s1 * s1 + (int64_t)D * D * p->eps_q;
        int32_t m_inv = 0;
        int e_inv = 0;
        if (V > 0) e_inv = 43 - fx_inv_sqrt_q31((uint64_t)V, &m_inv);
        const mq16 cz = mq16_set(m_inv, e_inv);
        const __m512i Dv = _mm512_set1_epi32(D), s1b = _mm512_set1_epi32(s1);
        for (int i = 0; i < D; i += 16) {
            const int m = imin(16, D - i);
            const __m512i d = _mm512_sub_epi32(_mm512_mullo_epi32(Dv, ld16_512(x + i, m)), s1b);
            const __m512i z = m_inv ? mbqm16c_512(d, &cz) : _mm512_setzero_si512();
            const __m512i g = ld16_512(p->gamma + i, m);
            __m256i y8[2];
            for (int k = 0; k < 2; k++) {
                const __m256i zk = k ? _mm512_extracti64x4_epi64(z, 1) : _mm512_castsi512_si256(z);
                const __m256i gk = k ? _mm512_extracti64x4_epi64(g, 1) : _mm512_castsi512_si256(g);
                __m512i y = _mm512_mul_epi32(_mm512_cvtepi32_epi64(zk), _mm512_cvtepi32_epi64(gk));
                if (p->beta) {
                    const int c = m - 8 * k;
                    const __mmask8 bm = c >= 8 ? 0xff : c <= 0 ? 0 : (__mmask8)((1u << c) - 1u);
                    y = _mm512_add_epi64(y, _mm512_maskz_loadu_epi64(bm, p->beta + i + 8 * k));
                }
                y8[k] = rq8v_512(y, z64, q, left, ev, mask, half, p->shift > 0);
            }
            const __m512i y = _mm512_inserti64x4(_mm512_castsi256_si512(y8[0]), y8[1], 1);
            st16_512(out + (size_t)n * (size_t)D + i, _mm512_min_epi32(_mm512_max_epi32(y, lo), hi), m);
        }
    }
}

X86_AVX512 INL __m512i exp2_neg16_512(__m512i f)
{
    const __m512i j = _mm512_and_si512(_mm512_srli_epi32(f, 10), _mm512_set1_epi32(63));
    const __m512i r = _mm512_and_si512(f, _mm512_set1_epi32(1023));
    const __m512i a = _mm512_i32gather_epi32(j, fx_exp2_table, 4), b = _mm512_i32gather_epi32(j, fx_exp2_table + 1, 4);
    const __m512i d = _mm512_sub_epi32(a, b);
    const __m512i lo = _mm512_srli_epi32(_mm512_add_epi32(_mm512_mullo_epi32(_mm512_and_si512(d, _mm512_set1_epi32(1023)), r),
                                                          _mm512_set1_epi32(512)), 10);
    return _mm512_sub_epi32(a, _mm512_add_epi32(_mm512_mullo_epi32(_mm512_srli_epi32(d, 10), r), lo));
}

X86_AVX512 INL __m512i rshr_round16_512(__m512i v, __m512i s)
{
    const __m512i h = _mm512_sllv_epi32(_mm512_set1_epi32(1), _mm512_sub_epi32(s, _mm512_set1_epi32(1)));
    return _mm512_srlv_epi32(_mm512_add_epi32(v, h), s);
}

/* fx_sigmoid_q15 on 16 lanes; the division (2^31 + den/2) / den, quotient < 2^16, by 16 steps
 * of restoring division in unsigned 32 bits: bit b where (R >> b) >= den, then R -= den << b. */
X86_AVX512 INL __m512i sigmoid16_512(__m512i x, const mq16 *ct)
{
    const __m512i t = mbqm16c_512(_mm512_sub_epi32(_mm512_setzero_si512(), x), ct);
    const __m512i n = _mm512_srai_epi32(t, 16), f = _mm512_and_si512(t, _mm512_set1_epi32(0xffff));
    const __mmask16 f0 = _mm512_cmpeq_epi32_mask(f, _mm512_setzero_si512());
    const __m512i g = _mm512_and_si512(_mm512_sub_epi32(_mm512_set1_epi32(65536), f), _mm512_set1_epi32(0xffff));
    const __m512i v = _mm512_mask_blend_epi32(f0, _mm512_slli_epi32(exp2_neg16_512(g), 1), _mm512_set1_epi32(1 << 30));
    __m512i e = rshr_round16_512(v, _mm512_max_epi32(_mm512_sub_epi32(_mm512_set1_epi32(14), n), _mm512_setzero_si512()));
    e = _mm512_mask_blend_epi32(_mm512_cmpgt_epi32_mask(n, _mm512_set1_epi32(14)), e, _mm512_set1_epi32(INT32_MAX));
    const __m512i den = _mm512_add_epi32(e, _mm512_set1_epi32(65536));
    __m512i rem = _mm512_add_epi32(_mm512_srli_epi32(den, 1), _mm512_set1_epi32(INT32_MIN)); /* 2^31 + den/2 */
    __m512i quo = _mm512_setzero_si512();
#pragma GCC unroll 16
    for (int b = 15; b >= 0; b--) {
        const __mmask16 k = _mm512_cmpge_epu32_mask(_mm512_srli_epi32(rem, (unsigned)b), den);
        rem = _mm512_mask_sub_epi32(rem, k, rem, _mm512_slli_epi32(den, (unsigned)b));
        quo = _mm512_mask_or_epi32(quo, k, quo, _mm512_set1_epi32(1 << b));
    }
    return quo;
}

X86_AVX512 static void swiglu_s16_512(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p)
{
    const mq16 ct = mq16_set(p->t_m, p->t_e), cy = mq16_set(p->y_m, p->y_e);
    const int e = p->y_e < 0 ? -(int)p->y_e : 0;
    const __m512i z64 = _mm512_setzero_si512(), q = _mm512_set1_epi64(p->y_m), ev = _mm512_set1_epi64(e);
    const __m512i left = _mm512_set1_epi64(p->y_e > 0 ? p->y_e : 0);
    const __m512i mask = _mm512_set1_epi64((int64_t)(((uint64_t)1 << e) - 1u)), half = _mm512_srli_epi64(mask, 1);
    for (int n = 0; n < N; n++) {
        const int16_t *a = inp + (size_t)n * 2 * (size_t)H, *g = a + H; // (H), (H)
        for (int i = 0; i < H; i += 16) {
            const int m = imin(16, H - i);
            const __m512i va = ld16_512(a + i, m), vg = ld16_512(g + i, m);
            const __m512i sg = sigmoid16_512(vg, &ct), A = _mm512_mullo_epi32(va, vg);
            /* RDBPOT(A sg, 15) = Ah sg + ((Al sg + 2^14 - (A sg < 0)) >> 15), A = Ah 2^15 + Al */
            const __mmask16 neg = _mm512_mask_cmplt_epi32_mask(_mm512_cmpneq_epi32_mask(sg, _mm512_setzero_si512()), A,
                                                               _mm512_setzero_si512());
            const __m512i al = _mm512_and_si512(A, _mm512_set1_epi32(32767));
            __m512i r = _mm512_add_epi32(_mm512_mullo_epi32(al, sg), _mm512_set1_epi32(1 << 14));
            r = _mm512_srli_epi32(_mm512_mask_sub_epi32(r, neg, r, _mm512_set1_epi32(1)), 15);
            const __m512i v = _mm512_add_epi32(_mm512_mullo_epi32(_mm512_srai_epi32(A, 15), sg), r);
            __m512i y;
            if (p->y_e <= 0) {
                y = mbqm16c_512(v, &cy);
            } else { /* mbqm64 with its int64 left shift */
                const __m256i y0 = rq8v_512(_mm512_cvtepi32_epi64(_mm512_castsi512_si256(v)), z64, q, left, ev, mask, half, 1);
                const __m256i y1 = rq8v_512(_mm512_cvtepi32_epi64(_mm512_extracti64x4_epi64(v, 1)), z64, q, left, ev, mask, half, 1);
                y = _mm512_inserti64x4(_mm512_castsi256_si512(y0), y1, 1);
            }
            st16_512(out + (size_t)n * (size_t)H + i, y, m);
        }
    }
}

X86_AVX512 static void silu_s16_512(int16_t *out, const int16_t *inp, size_t n, const fx_silu_params *p)
{
    const mq16 ct = mq16_set(p->t_m, p->t_e), cy = mq16_set(p->y_m, p->y_e);
    for (size_t i = 0; i < n; i += 16) {
        const int m = n - i >= 16 ? 16 : (int)(n - i);
        const __m512i x = ld16_512(inp + i, m);
        st16_512(out + i, mbqm16c_512(_mm512_mullo_epi32(x, sigmoid16_512(x, &ct)), &cy), m);
    }
}

X86_AVX512 INL __m512i softmax_e16_512(__m512i x, __m512i mx, const mq16 *c)
{
    __m512i d = _mm512_sub_epi32(mx, x); /* max - x >= 0: a negative result wrapped */
    d = _mm512_mask_blend_epi32(_mm512_cmplt_epi32_mask(d, _mm512_setzero_si512()), d, _mm512_set1_epi32(INT32_MAX));
    const __m512i t = _mm512_max_epi32(mbqm16c_512(d, c), _mm512_setzero_si512());
    const __m512i v = exp2_neg16_512(_mm512_and_si512(t, _mm512_set1_epi32(0xffff)));
    const __m512i e = rshr_round16_512(v, _mm512_srai_epi32(t, 16));
    return _mm512_maskz_mov_epi32(_mm512_cmpgt_epi32_mask(_mm512_set1_epi32(31 << 16), t), e);
}

X86_AVX512 static void softmax_row_512(int16_t *out, const int32_t *x, int n, int32_t mult, int32_t shift)
{
    const mq16 c = mq16_set(mult, shift);
    __m512i mxv = _mm512_set1_epi32(INT32_MIN);
    for (int j = 0; j < n; j += 16) mxv = _mm512_mask_max_epi32(mxv, m16(n - j), mxv, _mm512_maskz_loadu_epi32(m16(n - j), x + j));
    const __m512i mxb = _mm512_set1_epi32(_mm512_reduce_max_epi32(mxv));
    int32_t ebuf[SOFTMAX_KEEP + 16];
    const int keep = n <= SOFTMAX_KEEP;
    __m512i sv = _mm512_setzero_si512();
    for (int j = 0; j < n; j += 16) {
        const __mmask16 v = m16(n - j);
        const __m512i e = _mm512_maskz_mov_epi32(v, softmax_e16_512(_mm512_maskz_loadu_epi32(v, x + j), mxb, &c));
        if (keep) _mm512_storeu_si512(ebuf + j, e);
        sv = _mm512_add_epi64(sv, _mm512_add_epi64(_mm512_cvtepu32_epi64(_mm512_castsi512_si256(e)),
                                                   _mm512_cvtepu32_epi64(_mm512_extracti64x4_epi64(e, 1))));
    }
    const uint64_t sum = (uint64_t)_mm512_reduce_add_epi64(sv);
    const uint64_t recip = ((uint64_t)1 << 62) / sum; /* sum >= 2^30: recip <= 2^32 */
    const __m512i rv = _mm512_set1_epi64((int64_t)recip), r46 = _mm512_set1_epi64((int64_t)1 << 46);
    for (int j = 0; j < n; j += 16) {
        const __mmask16 v = m16(n - j);
        const __m512i e = keep ? _mm512_loadu_si512(ebuf + j)
                               : softmax_e16_512(_mm512_maskz_loadu_epi32(v, x + j), mxb, &c);
        __m512i pr;
        if (recip >> 32) {
            pr = _mm512_srli_epi32(_mm512_add_epi32(e, _mm512_set1_epi32(1 << 14)), 15);
        } else {
            const __m512i pe = _mm512_srli_epi64(_mm512_add_epi64(_mm512_mul_epu32(e, rv), r46), 47);
            const __m512i po = _mm512_srli_epi64(_mm512_add_epi64(_mm512_mul_epu32(_mm512_srli_epi64(e, 32), rv), r46), 47);
            pr = _mm512_mask_blend_epi32(0xAAAA, pe, _mm512_slli_epi64(po, 32));
        }
        st16_512(out + j, _mm512_min_epi32(pr, _mm512_set1_epi32(32767)), n - j);
    }
}

/* ======================================================================================
 * the entry points (kernels_isa.h)
 * ====================================================================================== */

size_t linear_s16_buffer_size_x86(int N, int Din, int Dout)
{
    (void)Dout; // the packed panel below is sized by Din alone; Dout stays for the common buffer_size signature
    if (N < LIN_MIN_N || Din > LIN_PACK_MAX_DIN || Din < 1) return 0;
    return 64u + (size_t)((Din + 1) / 2) * 64u * 2u * sizeof(int16_t);
}

static void linear_x86(int16_t *o16, int32_t *o32, const int16_t *inp, const fx_linear_params *p, int N, int Din,
                       int Dout, void *scratch)
{
    const int level = fx_x86_level();
    const int ok = level >= 1 && rq_ok(p->bias, p->mult, p->shift, Dout);
    if (ok && level >= 2) linear_512(o16, o32, inp, p, N, Din, Dout, scratch);
    else if (ok) linear_256(o16, o32, inp, p, N, Din, Dout, scratch);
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
    const int ok = level >= 1 && conv_vec_ok(p, Cin, T, Cout, &g);
    if (ok && level >= 2) conv_512(o16, o32, inp, p, Cin, T, Cout, scratch);
    else if (ok) conv_256(o16, o32, inp, p, Cin, T, Cout, scratch);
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
    const int level = fx_x86_level(), ok = level >= 1 && attn_vec_ok(p, N, D);
    if (ok && level >= 2) attention_512(out, qkv, p, N, D, scratch);
    else if (ok) attention_256(out, qkv, p, N, D, scratch);
    else attention_s16_c(out, qkv, p, N, D, scratch);
}

/* The elementwise and row kernels (kernels_elem.c and kernels_attn.c dispatch here): AVX2 at
 * levels 1 and 2 for the documented multiplier ranges, else the portable code. */
static int mq_ok(int32_t m, int32_t e) { return m >= 0 && e >= -31 && e <= 30; }

void add_s16_x86(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fx_add_params *p)
{
    if (fx_x86_level() >= 1 && mq_ok(p->a_m, p->a_e) && mq_ok(p->b_m, p->b_e) && mq_ok(p->out_m, p->out_e) &&
        p->left_shift >= 0 && p->left_shift <= 31) {
        if (fx_x86_level() >= 2) add_s16_512(out, a, b, n, p);
        else add_s16_256(out, a, b, n, p);
    } else {
        add_s16_ref(out, a, b, n, p);
    }
}

void layernorm_s16_x86(int16_t *out, const int16_t *inp, const fx_layernorm_params *p, int N, int D)
{
    int ok = fx_x86_level() >= 1 && mq_ok(p->mult, p->shift) && D >= 1 && D <= 4096;
    const int64_t lim = (int64_t)1 << 62; /* z gamma < 2^34: the sum with beta cannot saturate */
    for (int i = 0; ok && p->beta && i < D; i++) ok = p->beta[i] <= lim && p->beta[i] >= -lim;
    if (ok && fx_x86_level() >= 2) layernorm_s16_512(out, inp, p, N, D);
    else if (ok) layernorm_s16_256(out, inp, p, N, D);
    else layernorm_s16_ref(out, inp, p, N, D);
}

void silu_s16_x86(int16_t *out, const int16_t *inp, size_t n, const fx_silu_params *p)
{
    const int ok = fx_x86_level() >= 1 && mq_ok(p->t_m, p->t_e) && mq_ok(p->y_m, p->y_e);
    if (ok && fx_x86_level() >= 2) silu_s16_512(out, inp, n, p);
    else if (ok) silu_s16_256(out, inp, n, p);
    else silu_s16_c(out, inp, n, p);
}

void swiglu_s16_x86(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p)
{
    const int ok = fx_x86_level() >= 1 && mq_ok(p->t_m, p->t_e) && mq_ok(p->y_m, p->y_e);
    if (ok && fx_x86_level() >= 2) swiglu_s16_512(out, inp, N, H, p);
    else if (ok) swiglu_s16_256(out, inp, N, H, p);
    else swiglu_s16_c(out, inp, N, H, p);
}

void softmax_q15_x86(int16_t *out, const int32_t *inp, int rows, int n, int32_t mult, int32_t shift)
{
    if (fx_x86_level() >= 1 && mq_ok(mult, shift) && n >= 1) {
        const int l2 = fx_x86_level() >= 2;
        for (int r = 0; r < rows; r++) {
            if (l2) softmax_row_512(out + (size_t)r * (size_t)n, inp + (size_t)r * (size_t)n, n, mult, shift);
            else softmax_row_256(out + (size_t)r * (size_t)n, inp + (size_t)r * (size_t)n, n, mult, shift);
        }
    } else {
        softmax_q15_ref(out, inp, rows, n, mult, shift);
    }
}

void rotary_s16_x86(int16_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads, int head_dim,
                    int R)
{
    if (fx_x86_level() >= 1) rotary_s16_256(x, stride, cos_t, sin_t, N, heads, head_dim, R);
    else rotary_s16_ref(x, stride, cos_t, sin_t, N, heads, head_dim, R);
}

#else /* not x86-64 (or make MOLA_KERNELS=ref): the level calls exist everywhere, as no-ops */

int fx_x86_level(void) { return -1; }
int fx_x86_set_level(int level)
{
    (void)level;
    return -1;
}

#endif
