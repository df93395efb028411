/* kernels_mve.c — linear_s16, conv1d_s16 and attention_s16 of fixed_kernels.h for the
 * Cortex-M55's integer Helium (MVE, arm_mve.h).  The row and elementwise kernels of the M55
 * build are kernels_dsp.c's (the M55 has the DSP extension too).
 *
 * Built without -mgeneral-regs-only (the vector registers are the FPU's) but with
 * -mcpu=cortex-m55+nofp: integer MVE only, no floating-point instruction can be emitted;
 * no float type appears here, and `make cortexm` (cortexm/run.sh, cortexm-nofloat-mve) checks the
 * source and the object (objdump).
 * Every function computes exactly the integers of its _ref twin (the kernel vectors, the
 * on-target fuzz cortexm/fuzz_main.c and the whole-generation checksum prove it):
 *   - the multiply-accumulates: VLDRB.S16 widens 8 int8 weights, VMLADAVA.S16 sums 8 s16 x s16
 *     products into a 32-bit scalar, 4 tokens (im2col columns) x 2 weight rows a step,
 *     partial sums over at most FX_ACC_CHUNK products widened to int64 (fixed_kernels.h);
 *     VMLALDAVA.S16 into int64 for attention's scores (two s16 x s16 products can exceed 2^31);
 *   - the requantisation of 4 outputs of one channel at once: mbqm64 of an int32 value with
 *     shift <= 0 is rdbpot(srdhm(v, q), e); VQRDMULH is srdhm exactly (round half up, the
 *     INT32_MIN^2 saturation), and rdbpot's ties away from zero are VRSHL's ties up after
 *     adding -1 to the negative lanes (VQADD v, v >> 31: saturating, which changes nothing
 *     for e >= 1).  Other cases take the scalar definition.
 * C99 + arm_mve.h; an empty unit unless the file is compiled for integer MVE.
 */
#include "kernels_impl.h"
#include "kernels_isa.h"

#if defined(FX_ISA_MVE)
#if !(defined(__ARM_FEATURE_MVE) && (__ARM_FEATURE_MVE & 1))
#error "fixed/kernels_mve.c: build it with integer MVE (cortexm/Makefile VEC_m55: -mcpu=cortex-m55+nofp)"
#endif
#include <arm_mve.h>
#include <string.h>

/* ======================================================================
 * requantisation of 4 lanes
 * ====================================================================== */

/* rdbpot(srdhm(v, q), e) on 4 int32 lanes (requant.h), 0 <= e <= 31. */
static inline int32x4_t mbqm_v(int32x4_t v, int32_t q, int e)
{
    int32x4_t r = vqrdmulhq_n_s32(v, q);
    if (e > 0) r = vrshlq_n_s32(vqaddq_s32(r, vshrq_n_s32(r, 31)), -e);
    return r;
}

/* requant.h's mbqm(x, q, shift) on 4 lanes, any (q, shift): sat_shl is VQSHL, srdhm VQRDMULH,
 * rdbpot mbqm_v's. */
static inline int32x4_t mbqm_any(int32x4_t x, int32_t q, int shift)
{
    if (shift > 0) x = vqshlq_r_s32(x, shift);
    return mbqm_v(x, q, shift < 0 ? -shift : 0);
}

/* fx_exp2_neg_q30(f) of kernels_math.c on 4 lanes, f in [0, 2^16): a - RDBPOT((a - b) r, 10) with
 * the product (< 2^34) split at bit 10 of a - b (kernels_dsp.c's exp2_neg_q30).  Masks by shift
 * pairs rather than vector constants (8 vector registers: constants would be reloaded). */
static inline int32x4_t exp2_neg_q30_v(int32x4_t f)
{
    const uint32x4_t j = vreinterpretq_u32_s32(vshrq_n_s32(f, 10)); /* < 64 for f < 2^16 */
    const int32x4_t r = vreinterpretq_s32_u32(vshrq_n_u32(vshlq_n_u32(vreinterpretq_u32_s32(f), 22), 22));
    const int32x4_t a = vldrwq_gather_shifted_offset_s32(fx_exp2_table, j);
    const int32x4_t d = vsubq_s32(a, vldrwq_gather_shifted_offset_s32(fx_exp2_table + 1, j));
    const int32x4_t dl = vreinterpretq_s32_u32(vshrq_n_u32(vshlq_n_u32(vreinterpretq_u32_s32(d), 22), 22));
    const int32x4_t lo = vshrq_n_s32(vaddq_n_s32(vmulq_s32(dl, r), 512), 10);
    return vsubq_s32(a, vaddq_s32(vmulq_s32(vshrq_n_s32(d, 10), r), lo));
}

/* the low 16 bits of 4 lanes */
static inline int32x4_t low16(int32x4_t t)
{
    return vreinterpretq_s32_u32(vshrq_n_u32(vshlq_n_u32(vreinterpretq_u32_s32(t), 16), 16));
}

/* sat16 of 4 int32 lanes, in the low halfword of each lane (VQMOVNB; for vstrhq_*_s32) */
static inline int32x4_t sat16_v(int32x4_t v)
{
    return vreinterpretq_s32_s16(vqmovnbq_s32(vreinterpretq_s16_s32(v), v));
}

/* ======================================================================
 * the multiply-accumulate core: 3 rows of s16 (tokens, im2col columns) x 2 w8 rows
 * ====================================================================== */

/* VMLADAVA accumulates in an even-numbered register: 6 sums (3 x 2) stay in registers, 8 do not */
#define TILE 3

/* xs (G, TILE, 8) s16, G = ceil(n / 8): row t of the tile, inputs 8g..8g+7 at xs + (g TILE + t) 8;
 * zero beyond n and for the rows nt..TILE-1.  rows (nt, n) at row stride `stride`. */
static void pack_tile(int16_t *xs, const int16_t *rows, size_t stride, int nt, int n)
{
    const int G = (n + 7) / 8;
    for (int t = 0; t < TILE; t++) {
        const int16_t *x = rows + (size_t)t * stride;
        for (int g = 0; g < G; g++) {
            int16_t *d = xs + ((size_t)g * TILE + (size_t)t) * 8;
            if (t >= nt) {
                vstrhq_s16(d, vdupq_n_s16(0));
                continue;
            }
            const int m = n - 8 * g;
            vstrhq_s16(d, vldrhq_z_s16(x + 8 * g, vctp16q((uint32_t)(m < 8 ? m : 8))));
        }
    }
}

/* s[r][t] = sum_{i < n} rows[t, i] w_r[i] for the packed tile and two weight rows (w1 may be w0),
 * n <= FX_ACC_CHUNK: |s| <= 2^30, exact in int32.  The last n % 8 weights by a predicated
 * load (no read past the row). */
static inline __attribute__((always_inline)) void mac_3x2(int32_t s[2][TILE + 1], const int16_t *xs, const int8_t *w0,
                                                          const int8_t *w1, int n)
{
    /* VMLADAVA's accumulator is an even register: the six sums in r0 .. r10 (asm operands);
     * VLDRB.S16 takes a low base register ("l") */
    register int32_t a00 __asm__("r0") = 0, a01 __asm__("r2") = 0, a02 __asm__("r4") = 0;
    register int32_t a10 __asm__("r6") = 0, a11 __asm__("r8") = 0, a12 __asm__("r10") = 0;
    const int m = n / 8; /* whole groups of 8 inputs, two a loop step (GCC 12 spends an add and
                          * a second pointer on the tile's three loads otherwise) */
    if (m & 1) {
        const int16x8_t v0 = vldrbq_s16(w0), v1 = vldrbq_s16(w1);
        const int16x8_t x0 = vldrhq_s16(xs), x1 = vldrhq_s16(xs + 8), x2 = vldrhq_s16(xs + 16);
        a00 = vmladavaq_s16(a00, x0, v0), a10 = vmladavaq_s16(a10, x0, v1);
        a01 = vmladavaq_s16(a01, x1, v0), a11 = vmladavaq_s16(a11, x1, v1);
        a02 = vmladavaq_s16(a02, x2, v0), a12 = vmladavaq_s16(a12, x2, v1);
        w0 += 8, w1 += 8, xs += 8 * TILE;
    }
    if (m >= 2) {
#define MAC_GROUP                                                                                                  \
    "vldrb.s16    q0, [%[w0]], #8\n\t"                                                                             \
    "vldrb.s16    q1, [%[w1]], #8\n\t"                                                                             \
    "vldrh.16     q2, [%[x]], #16\n\t"                                                                             \
    "vmladava.s16 %[a00], q2, q0\n\t"                                                                              \
    "vmladava.s16 %[a10], q2, q1\n\t"                                                                              \
    "vldrh.16     q2, [%[x]], #16\n\t"                                                                             \
    "vmladava.s16 %[a01], q2, q0\n\t"                                                                              \
    "vmladava.s16 %[a11], q2, q1\n\t"                                                                              \
    "vldrh.16     q2, [%[x]], #16\n\t"                                                                             \
    "vmladava.s16 %[a02], q2, q0\n\t"                                                                              \
    "vmladava.s16 %[a12], q2, q1\n\t"
        __asm__ volatile("dls    lr, %[k]\n"
                         "1:\n\t" MAC_GROUP MAC_GROUP "le     lr, 1b\n\t"
                         : [a00] "+r"(a00), [a01] "+r"(a01), [a02] "+r"(a02), [a10] "+r"(a10), [a11] "+r"(a11),
                           [a12] "+r"(a12), [x] "+r"(xs), [w0] "+l"(w0), [w1] "+l"(w1)
                         : [k] "r"(m / 2)
                         : "q0", "q1", "q2", "lr", "memory");
#undef MAC_GROUP
    }
    if (n % 8) {
        const mve_pred16_t p = vctp16q((uint32_t)(n % 8));
        const int16x8_t v0 = vldrbq_z_s16(w0, p), v1 = vldrbq_z_s16(w1, p);
        const int16x8_t x0 = vldrhq_s16(xs), x1 = vldrhq_s16(xs + 8), x2 = vldrhq_s16(xs + 16);
        a00 = vmladavaq_s16(a00, x0, v0), a10 = vmladavaq_s16(a10, x0, v1);
        a01 = vmladavaq_s16(a01, x1, v0), a11 = vmladavaq_s16(a11, x1, v1);
        a02 = vmladavaq_s16(a02, x2, v0), a12 = vmladavaq_s16(a12, x2, v1);
    }
    s[0][0] = a00, s[0][1] = a01, s[0][2] = a02;
    s[1][0] = a10, s[1][1] = a11, s[1][2] = a12;
}

typedef struct {
    int16_t *y16;
    int32_t *y32;
    size_t ys; /* stride between the tile's rows in the output */
    const int64_t *bias;
    const int32_t *mult, *shift;
    int32_t act_min, act_max;
    int act;
    int32_t leaky_m, leaky_e;
    int all_fast; /* every row has |bias| < 2^30 and shift in [-31, 0] (rows_all_fast) */
} out_spec;

/* Whether every one of the Dout rows takes out_row's vector path (checked once a call). */
static int rows_all_fast(const out_spec *o, int Dout)
{
    for (int r = 0; r < Dout; r++) {
        const int64_t b = o->bias ? o->bias[r] : 0;
        if (b <= -(1 << 30) || b >= (1 << 30) || o->shift[r] > 0 || o->shift[r] < -31) return 0;
    }
    return 1;
}

/* LeakyReLU on 4 lanes: the negative ones mbqm(v, leaky_m, leaky_e) (fx_act) */
static inline int32x4_t leaky_v(int32x4_t v, const out_spec *o)
{
    return vpselq_s32(mbqm_any(v, o->leaky_m, (int)o->leaky_e), v, vcmpltq_n_s32(v, 0));
}

/* The outputs of one weight row r for the tile's nt rows (y[t * ys], t < nt) from the exact
 * sums s (int64) or, when a is not NULL, the one-chunk int32 sums a. */
static void out_row(const out_spec *o, int16_t *y16, int32_t *y32, int r, const int32_t *a, const int64_t *s, int nt)
{
    const int64_t b = o->bias ? o->bias[r] : 0;
    const int e = -(int)o->shift[r];
    if (a && y16 && b > -(1 << 30) && b < (1 << 30) && e >= 0 && e <= 31) {
        /* |a + b| < 2^31: sat_add_s64, sat_shl_s64 and sat_s32 do nothing, srdhm64 is srdhm;
         * the tile's nt sums in the first lanes (a has TILE + 1 entries) */
        const mve_pred16_t pn = vctp32q((uint32_t)nt);
        int32x4_t v = mbqm_v(vaddq_n_s32(vldrwq_z_s32(a, pn), (int32_t)b), o->mult[r], e);
        int32_t lo = o->act_min, hi = o->act_max;
        if (o->act == FX_ACT_RELU) lo = lo > 0 ? lo : 0, hi = hi > 0 ? hi : 0; /* relu(clamp) = clamp(max 0) */
        v = vminq_s32(vmaxq_s32(v, vdupq_n_s32(lo)), vdupq_n_s32(hi));
        if (o->act == FX_ACT_LEAKY) v = leaky_v(v, o);
        const uint32x4_t off = vmulq_n_u32(vidupq_n_u32(0, 1), (uint32_t)o->ys);
        vstrhq_scatter_shifted_offset_p_s32(y16, off, v, pn);
        return;
    }
    for (int t = 0; t < nt; t++) {
        const int64_t acc = a ? (int64_t)a[t] : s[t];
        const int32_t v = fx_requant_out(acc, o->bias, o->mult, o->shift, o->act_min, o->act_max, r);
        if (y16) y16[(size_t)t * o->ys] = (int16_t)fx_act(v, o->act, o->leaky_m, o->leaky_e);
        else y32[(size_t)t * o->ys] = v;
    }
}

/* The two rows' sums of mac_3x2 as vectors (lane 3 zero). */
static inline __attribute__((always_inline)) void mac_3x2_v(int32x4_t *v0, int32x4_t *v1, const int16_t *xs,
                                                            const int8_t *w0, const int8_t *w1, int n)
{
    int32_t s[2][TILE + 1];
    mac_3x2(s, xs, w0, w1, n);
    int32x4_t a = vdupq_n_s32(0), c = vdupq_n_s32(0);
    a = vsetq_lane_s32(s[0][0], a, 0), a = vsetq_lane_s32(s[0][1], a, 1), a = vsetq_lane_s32(s[0][2], a, 2);
    c = vsetq_lane_s32(s[1][0], c, 0), c = vsetq_lane_s32(s[1][1], c, 1), c = vsetq_lane_s32(s[1][2], c, 2);
    *v0 = a, *v1 = c;
}

/* Tamper switch of the device tests (tests/cli_targets_tamper.sh): -DFX_TAMPER_MVE makes
 * rows_fast16's rdbpot a truncating shift (VSHL: no rounding half 2^(e-1)) instead of VRSHL's
 * rounding one, in the output stage of the linear (and conv1d) tiles only; their vectors must
 * then fail, by name.  Never set in a build. */
#ifdef FX_TAMPER_MVE
static inline int32x4_t rows_mbqm(int32x4_t v, int32_t q, int e)
{
    int32x4_t r = vqrdmulhq_n_s32(v, q);
    if (e > 0) r = vshlq_s32(r, vdupq_n_s32(-e));
    return r;
}
#else
#define rows_mbqm mbqm_v
#endif

/* The common case of rows_tile: one int32 partial sum a row (n <= FX_ACC_CHUNK), an s16 output
 * (the activation on the clamped lanes); rows with |bias| < 2^30 and shift <= 0 requantised as one vector of the
 * tile's sums (out_row's vector path), others through out_row. */
static void rows_fast16(const out_spec *o, size_t os, const int16_t *xs, int nt, const int8_t *w, int n, int Dout)
{
    int32_t lo = o->act_min, hi = o->act_max;
    if (o->act == FX_ACT_RELU) lo = lo > 0 ? lo : 0, hi = hi > 0 ? hi : 0; /* relu(clamp) = clamp(max 0) */
    const int32x4_t vlo = vdupq_n_s32(lo), vhi = vdupq_n_s32(hi);
    const mve_pred16_t pn = vctp32q((uint32_t)nt);
    const uint32x4_t off = vmulq_n_u32(vidupq_n_u32(0, 1), (uint32_t)o->ys);
    const int leaky = o->act == FX_ACT_LEAKY;
    const int64_t *bias = o->bias;
    const int32_t *mult = o->mult, *shift = o->shift;
    int16_t *y = o->y16;
    if (o->all_fast) {
        /* |bias| < 2^30: the int64's low word is its value (read alone: fewer registers) */
        const int32_t *b32 = (const int32_t *)(const void *)bias;
        const int lw = __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__;
        for (int r = 0; r < Dout; r += 2, w += 2 * (size_t)n, y += 2 * os) {
            const int two = r + 1 < Dout;
            int32x4_t v[2];
            mac_3x2_v(&v[0], &v[1], xs, w, two ? w + n : w, n);
            for (int k = 0; k <= two; k++) {
                const int32_t b = b32 ? b32[2 * (r + k) + lw] : 0;
                int32x4_t u = vminq_s32(vmaxq_s32(rows_mbqm(vaddq_n_s32(v[k], b), mult[r + k], -(int)shift[r + k]), vlo), vhi);
                if (leaky) u = leaky_v(u, o);
                vstrhq_scatter_shifted_offset_p_s32(y + (size_t)k * os, off, u, pn);
            }
        }
        return;
    }
    for (int r = 0; r < Dout; r += 2, w += 2 * (size_t)n, y += 2 * os) {
        const int two = r + 1 < Dout;
        int32x4_t v[2];
        mac_3x2_v(&v[0], &v[1], xs, w, two ? w + n : w, n);
        for (int k = 0; k <= two; k++) {
            const int64_t b = bias ? bias[r + k] : 0;
            const int e = -(int)shift[r + k];
            int16_t *yk = y + (size_t)k * os;
            if (b <= -(1 << 30) || b >= (1 << 30) || e < 0 || e > 31) {
                int32_t a[TILE + 1];
                vstrwq_s32(a, v[k]);
                out_row(o, yk, NULL, r + k, a, NULL, nt);
                continue;
            }
            int32x4_t u = vminq_s32(vmaxq_s32(rows_mbqm(vaddq_n_s32(v[k], (int32_t)b), mult[r + k], e), vlo), vhi);
            if (leaky) u = leaky_v(u, o);
            vstrhq_scatter_shifted_offset_p_s32(yk, off, u, pn);
        }
    }
}

/* All Dout weight rows (w (Dout, n)) against one packed tile; row r's outputs at r * os. */
static void rows_tile(const out_spec *o, size_t os, const int16_t *xs, int nt, const int8_t *w, int n, int Dout)
{
    if (o->y16 && n <= FX_ACC_CHUNK) {
        rows_fast16(o, os, xs, nt, w, n, Dout);
        return;
    }
    for (int r = 0; r < Dout; r += 2) {
        const int two = r + 1 < Dout;
        const int8_t *w0 = w + (size_t)r * (size_t)n, *w1 = two ? w0 + n : w0; // (n) each
        int32_t a[2][TILE + 1]; /* + 1: out_row's 4-lane load (predicated to nt lanes) */
        int64_t s[2][TILE];
        const int one_chunk = n <= FX_ACC_CHUNK;
        if (one_chunk) {
            mac_3x2(a, xs, w0, w1, n);
        } else {
            for (int t = 0; t < TILE; t++) s[0][t] = s[1][t] = 0;
            for (int i0 = 0; i0 < n; i0 += FX_ACC_CHUNK) {
                const int m = n - i0 < FX_ACC_CHUNK ? n - i0 : FX_ACC_CHUNK;
                mac_3x2(a, xs + (size_t)(i0 / 8) * TILE * 8, w0 + i0, w1 + i0, m);
                for (int t = 0; t < TILE; t++) s[0][t] += a[0][t], s[1][t] += a[1][t];
            }
        }
        for (int k = 0; k <= two; k++) {
            const size_t at = (size_t)(r + k) * os;
            out_row(o, o->y16 ? o->y16 + at : NULL, o->y32 ? o->y32 + at : NULL, r + k, one_chunk ? a[k] : NULL,
                    s[k], nt);
        }
    }
}

/* ======================================================================
 * linear_s16, conv1d_s16
 * ====================================================================== */

size_t linear_s16_buffer_size_mve(int N, int Din, int Dout)
{
    (void)N, (void)Dout;
    return (size_t)TILE * (size_t)((Din + 7) / 8) * 8u * sizeof(int16_t);
}

static void linear_mve(int16_t *out16, int32_t *out32, const int16_t *inp, const fx_linear_params *p, int N, int Din,
                       int Dout, void *scratch)
{
    int16_t *xs = (int16_t *)scratch; // (ceil(Din / 8), TILE, 8)
    out_spec o = { NULL, NULL, (size_t)Dout, p->bias, p->mult, p->shift, p->act_min, p->act_max, FX_ACT_NONE, 0, 0, 0 };
    o.all_fast = rows_all_fast(&o, Dout);
    for (int n0 = 0; n0 < N; n0 += TILE) {
        const int nt = N - n0 < TILE ? N - n0 : TILE;
        pack_tile(xs, inp + (size_t)n0 * (size_t)Din, (size_t)Din, nt, Din);
        o.y16 = out16 ? out16 + (size_t)n0 * (size_t)Dout : NULL;
        o.y32 = out32 ? out32 + (size_t)n0 * (size_t)Dout : NULL;
        rows_tile(&o, 1, xs, nt, p->w, Din, Dout);
    }
}

void linear_s16_mve(int16_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                    void *scratch)
{
    linear_mve(out, NULL, inp, p, N, Din, Dout, scratch);
}

void linear_s16_s32_mve(int32_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                        void *scratch)
{
    linear_mve(NULL, out, inp, p, N, Din, Dout, scratch);
}

size_t conv1d_s16_buffer_size_mve(int Cin, int T, int Cout, const fx_conv1d_params *p)
{
    (void)T, (void)Cout;
    const size_t ck = (size_t)Cin * (size_t)p->K;
    return (size_t)TILE * ck * sizeof(int16_t) + (size_t)TILE * ((ck + 7) / 8) * 8u * sizeof(int16_t);
}

static void conv_mve(int16_t *out16, int32_t *out32, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T,
                     int Cout, void *scratch)
{
    const int CK = Cin * p->K, Tout = fx_conv1d_out_len(T, p->K, p->stride, p->pad, p->dilation);
    size_t cs, ts;
    fx_conv_strides(p, Tout, &cs, &ts);
    int16_t *cols = (int16_t *)scratch;          // (TILE, CK)
    int16_t *xs = cols + (size_t)TILE * (size_t)CK;      // (ceil(CK / 8), TILE, 8)
    out_spec o = { NULL, NULL, ts, p->bias, p->mult, p->shift, p->act_min, p->act_max, out16 ? p->act : FX_ACT_NONE,
                   p->leaky_m, p->leaky_e, 0 };
    o.all_fast = rows_all_fast(&o, Cout);
    for (int t0 = 0; t0 < Tout; t0 += TILE) {
        const int nt = Tout - t0 < TILE ? Tout - t0 : TILE;
        for (int t = 0; t < nt; t++) fx_im2col_s16(cols + (size_t)t * (size_t)CK, inp, Cin, T, p, t0 + t);
        pack_tile(xs, cols, (size_t)CK, nt, CK);
        o.y16 = out16 ? out16 + (size_t)t0 * ts : NULL;
        o.y32 = out32 ? out32 + (size_t)t0 * ts : NULL;
        rows_tile(&o, cs, xs, nt, p->w, CK, Cout);
    }
}

void conv1d_s16_mve(int16_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                    void *scratch)
{
    conv_mve(out, NULL, inp, p, Cin, T, Cout, scratch);
}

void conv1d_s16_s32_mve(int32_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                        void *scratch)
{
    conv_mve(NULL, out, inp, p, Cin, T, Cout, scratch);
}

/* ======================================================================
 * attention_s16
 * ====================================================================== */

/* Per head, in scratch (NP = N rounded up to 8):
 *   vt (hd/4, NP/8, 4, 8) s16: the head's values transposed in blocks of 4 dims x 8 keys, zero
 *      beyond N, so P V is VMLADAVA of P (NP, zero beyond N) against the 4 dims' vectors at one
 *      pointer (int32 exact: fixed_kernels.h);
 *   score (NP) int32, ex (NP) int32 (softmax's exponentials), prob (NP) Q15. */
static size_t attn_carve(int16_t **vt, int32_t **score, int32_t **ex, int16_t **prob, void *scratch, int N, int hd)
{
    const size_t NP = ((size_t)N + 7) / 8 * 8;
    uint8_t *p = (uint8_t *)scratch;
    if (vt) {
        *vt = (int16_t *)(void *)p;
        *score = (int32_t *)(void *)(p + (size_t)hd * NP * 2u);
        *ex = *score + NP;
        *prob = (int16_t *)(void *)(*ex + NP);
    }
    return (size_t)hd * NP * 2u + NP * (4u + 4u + 2u);
}

size_t attention_s16_buffer_size_mve(int N, int D, int heads)
{
    const int hd = D / (heads > 0 ? heads : 1);
    const size_t s = hd % 8 == 0 ? attn_carve(NULL, NULL, NULL, NULL, NULL, N, hd) : 0;
    const size_t d = attention_s16_buffer_size_dsp(N, D, heads);
    return s > d ? s : d;
}

/* sat32(RDBPOT(s, sh)), 0 <= sh <= 62: (s + 2^(sh-1) - [s < 0]) >> sh in int64 for 1 <= sh <= 62
 * (|s| < 2^62 here: hd * 2^30 products), then the saturation; without it (nosat) when
 * hd 2^30 / 2^sh + 1 < 2^31 makes it a no-op. */
static inline int32_t score_round(int64_t s, int sh, const int nosat)
{
    if (sh == 0) return sat_s32(s);
    const int64_t r = floor_shr_s64(s + ((int64_t)1 << (sh - 1)) - (s < 0), sh);
    return nosat ? (int32_t)r : sat_s32(r);
}

/* One row of softmax_q15 (fixed_kernels.h) on 4 lanes; ex (n) keeps the exponentials. */
static void softmax_row_mve(int16_t *out, int32_t *ex, const int32_t *x, int n, int32_t mult, int32_t shift)
{
    int32_t mx = INT32_MIN;
    for (int j = 0; j < n; j += 4) {
        const mve_pred16_t p = vctp32q((uint32_t)(n - j));
        mx = vmaxvq_p_s32(mx, vldrwq_z_s32(x + j, p), p);
    }
    uint64_t sum = 0;
    const int32x4_t vmx = vdupq_n_s32(mx);
    for (int j = 0; j < n; j += 4) {
        const mve_pred16_t p = vctp32q((uint32_t)(n - j));
        const int32x4_t d = vqsubq_s32(vmx, vldrwq_z_s32(x + j, p)); /* sat32(mx - x_j) >= 0 */
        const int32x4_t t = vmaxq_s32(mbqm_any(d, mult, (int)shift), vdupq_n_s32(0));
        const mve_pred16_t big = vcmpgeq_n_s32(t, 31 << 16);
        const int32x4_t v = exp2_neg_q30_v(low16(t));
        /* RDBPOT by t >> 16 of a positive value: VRSHL's rounding right shift */
        int32x4_t e = vrshlq_s32(v, vnegq_s32(vshrq_n_s32(t, 16)));
        e = vpselq_s32(vdupq_n_s32(0), e, big);
        vstrwq_p_s32(ex + j, e, p);
        sum = (uint64_t)vaddlvaq_p_s32((int64_t)sum, e, p);
    }
    /* sum >= 2^30; p_j = (e recip + 2^46) >> 47 = (mulhi(e, recip mod 2^32) + e [recip >= 2^32] + 2^14) >> 15 */
    const uint64_t recip = ((uint64_t)1 << 62) / sum; /* <= 2^32 */
    const uint32_t rlo = (uint32_t)recip, rhi = (uint32_t)(recip >> 32);
    for (int j = 0; j < n; j += 4) {
        const mve_pred16_t p = vctp32q((uint32_t)(n - j));
        const uint32x4_t e = vreinterpretq_u32_s32(vldrwq_z_s32(ex + j, p));
        uint32x4_t h = vmulhq_u32(e, vdupq_n_u32(rlo));
        if (rhi) h = vaddq_u32(h, e);
        const uint32x4_t pr = vminq_u32(vshrq_n_u32(vaddq_n_u32(h, 1u << 14), 15), vdupq_n_u32(32767));
        vstrhq_p_s32(out + j, vreinterpretq_s32_u32(pr), p);
    }
}

void softmax_q15_mve(int16_t *out, const int32_t *inp, int rows, int n, int32_t mult, int32_t shift)
{
    for (int r = 0; r < rows; r++) {
        int32_t ex[64];
        if (n > 64) {
            softmax_q15_dsp(out + (size_t)r * (size_t)n, inp + (size_t)r * (size_t)n, 1, n, mult, shift);
            continue;
        }
        softmax_row_mve(out + (size_t)r * (size_t)n, ex, inp + (size_t)r * (size_t)n, n, mult, shift);
    }
}

/* ======================================================================
 * layer norm and SwiGLU on 4 lanes (fixed_kernels.h's definitions; kernels_dsp.c's for the
 * parameters the vector forms do not cover)
 * ====================================================================== */

/* One output of layernorm_s16_ref from d = D x - S1 (the lanes a vector cannot take). */
static int16_t ln_one(int32_t d, int32_t m_inv, int e_inv, int32_t g, const int64_t *beta, int i,
                      const fx_layernorm_params *p)
{
    int64_t y = (int64_t)mbqm(d, m_inv, e_inv) * g;
    if (beta) y = sat_add_s64(y, beta[i]);
    return sat_s16(mbqm64(y, p->mult, (int)p->shift));
}

/* One row of layernorm_s16_mve from S1 and (m_inv, e_inv); left: e_inv > 0 (a saturating left
 * shift first), else a rounding right shift by -e_inv. */
static inline __attribute__((always_inline)) void ln_row_v(int16_t *y, const int16_t *x, int D, int32_t s1,
                                                           int32_t m_inv, int e_inv, const fx_layernorm_params *p,
                                                           const int left)
{
    const int32x4_t vs1 = vdupq_n_s32(s1);
    const uint32x4_t boff = vmulq_n_u32(vidupq_n_u32(0, 1), 2u); /* the low words of 4 int64 */
    const int ez = left ? 0 : -e_inv, eo = -(int)p->shift;
    for (int i = 0; i < D; i += 4) {
        const mve_pred16_t pr = vctp32q((uint32_t)(D - i));
        int32x4_t d = vsubq_s32(vmulq_n_s32(vldrhq_z_s32(x + i, pr), D), vs1); // |d| <= 2^28
        if (left) d = vqshlq_r_s32(d, e_inv);
        const int32x4_t z = mbqm_v(d, m_inv, ez); // Q12
        const int32x4_t g = vldrhq_z_s32(p->gamma + i, pr);
        int32x4_t v = vmulq_s32(z, g);
        mve_pred16_t bad = vcmpneq_s32(vmulhq_s32(z, g), vshrq_n_s32(v, 31)); /* z g beyond int32 */
        if (p->beta) {
            const int32x4_t b = vldrwq_gather_shifted_offset_z_s32((const int32_t *)(const void *)(p->beta + i), boff, pr);
            const int32x4_t w = vqaddq_s32(v, b);
            bad |= vcmpneq_s32(w, vaddq_s32(v, b)); /* the sum beyond int32 */
            v = w;
        }
        if (bad & pr) {
            for (int k = 0; k < 4 && i + k < D; k++)
                y[i + k] = ln_one(D * (int32_t)x[i + k] - s1, m_inv, e_inv, p->gamma[i + k], p->beta, i + k, p);
            continue;
        }
        vstrhq_p_s32(y + i, sat16_v(mbqm_v(v, p->mult, eo)), pr);
    }
}

void layernorm_s16_mve(int16_t *out, const int16_t *inp, const fx_layernorm_params *p, int N, int D)
{
    /* the vector form: y = z gamma + beta in int32 (checked per lane) with |beta| < 2^30, whose
     * low word is then its value, and mbqm64 of an int32 with shift <= 0 */
    int ok = p->shift <= 0;
    for (int i = 0; ok && p->beta && i < D; i++) ok = p->beta[i] > -(1 << 30) && p->beta[i] < (1 << 30);
    if (!ok) {
        layernorm_s16_dsp(out, inp, p, N, D);
        return;
    }
    for (int n = 0; n < N; n++) {
        const int16_t *x = inp + (size_t)n * (size_t)D; // (D)
        int16_t *y = out + (size_t)n * (size_t)D;       // (D)
        int32_t s1 = 0;                         // |.| <= 2^27
        int64_t s2 = 0;                         // < 2^42
        for (int i = 0; i < D; i += 8) {
            const mve_pred16_t pr = vctp16q((uint32_t)(D - i));
            const int16x8_t v = vldrhq_z_s16(x + i, pr);
            s1 = vaddvaq_p_s16(s1, v, pr);
            s2 = vmlaldavaq_p_s16(s2, v, v, pr);
        }
        const int64_t V = (int64_t)D * s2 - (int64_t)s1 * s1 + (int64_t)D * D * p->eps_q;
        int32_t m_inv = 0;
        int e_inv = 0;
        if (V > 0) e_inv = 43 - fx_inv_sqrt_q31((uint64_t)V, &m_inv);
        if (!m_inv) { /* z = 0: layernorm_s16_dsp's row */
            layernorm_s16_dsp(y, x, p, 1, D);
            continue;
        }
        if (e_inv > 0) ln_row_v(y, x, D, s1, m_inv, e_inv, p, 1);
        else ln_row_v(y, x, D, s1, m_inv, e_inv, p, 0);
    }
}

/* fx_exp2_q16(t) of kernels_math.c on 4 lanes: v = 2^frac in Q30 (2^30 for frac 0, else
 * 2 exp2_neg_q30(2^16 - frac)), INT32_MAX for floor(t / 2^16) >= 15, else RDBPOT(v, 14 - floor)
 * (VRSHL; v < 2^31, so a shift of 32 or more gives 0 like the definition's). */
static inline int32x4_t exp2_q16_v(int32x4_t t)
{
    const int32x4_t n = vshrq_n_s32(t, 16), f = low16(t);
    const mve_pred16_t f0 = vcmpeqq_s32(f, vdupq_n_s32(0)); /* (vcmpeqq_n_s32 with 0: an ICE of GCC 12's combine) */
    const int32x4_t g = vdupq_m_n_s32(vnegq_s32(vsubq_n_s32(f, 65536)), 0, f0); /* 2^16 - f, in [0, 2^16) */
    const int32x4_t v = vdupq_m_n_s32(vshlq_n_s32(exp2_neg_q30_v(g), 1), 1 << 30, f0);
    int32x4_t sh = vsubq_n_s32(n, 14);
    sh = vandq_s32(sh, vshrq_n_s32(sh, 31));                /* min(n - 14, 0) = -(14 - n) */
    sh = vdupq_m_n_s32(sh, -32, vcmpltq_n_s32(sh, -32));   /* VRSHL reads the shift's low byte */
    return vdupq_m_n_s32(vrshlq_s32(v, sh), INT32_MAX, vcmpgeq_n_s32(n, 15));
}

void swiglu_s16_mve(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p)
{
    if (p->y_e > 0) {
        swiglu_s16_dsp(out, inp, N, H, p);
        return;
    }
    const int ey = -(int)p->y_e;
    for (int n = 0; n < N; n++) {
        const int16_t *a = inp + (size_t)n * 2 * (size_t)H, *g = a + H; // (H) value, (H) gate
        int16_t *y = out + (size_t)n * (size_t)H;
        for (int i = 0; i < H; i += 4) {
            const mve_pred16_t pr = vctp32q((uint32_t)(H - i));
            const int32x4_t gv = vldrhq_z_s32(g + i, pr), av = vldrhq_z_s32(a + i, pr);
            const int32x4_t t = mbqm_any(vnegq_s32(gv), p->t_m, (int)p->t_e);
            /* fx_sigmoid_q15: (2^31 + den / 2) / den, den = 2^16 + e < 2^32: no vector division */
            uint32_t ex[4], sg[4];
            vstrwq_u32(ex, vreinterpretq_u32_s32(exp2_q16_v(t)));
            for (int k = 0; k < 4; k++) {
                const uint32_t den = 65536u + ex[k];
                sg[k] = (0x80000000u + den / 2u) / den;
            }
            const int32x4_t sv = vreinterpretq_s32_u32(vldrwq_u32(sg));
            /* RDBPOT(a g sigmoid, 15) of the 64-bit product (hi, lo): + 2^14 - [< 0], then >> 15 */
            const int32x4_t ag = vmulq_s32(av, gv); // |.| <= 2^30
            const int32x4_t hi = vmulhq_s32(ag, sv);
            const uint32x4_t lo = vreinterpretq_u32_s32(vmulq_s32(ag, sv));
            const uint32x4_t lo2 = vaddq_u32(lo, vreinterpretq_u32_s32(vaddq_n_s32(vshrq_n_s32(hi, 31), 1 << 14)));
            const int32x4_t hi2 = vaddq_s32(hi, vdupq_m_n_s32(vdupq_n_s32(0), 1, vcmphiq_u32(lo, lo2))); /* the carry */
            const int32x4_t r = vorrq_s32(vshlq_n_s32(hi2, 17), vreinterpretq_s32_u32(vshrq_n_u32(lo2, 15)));
            vstrhq_p_s32(y + i, sat16_v(mbqm_v(r, p->y_m, ey)), pr);
        }
    }
}

/* ======================================================================
 * rotary on 4 lanes: a c - b s and b c + a s in int32 (exact: |.| < 2^31 unless c = s = a = b
 * = -32768, so a table with -32768 takes kernels_dsp.c's), RDBPOT by 15 as mbqm_v's
 * ====================================================================== */

void rotary_s16_mve(int16_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads,
                    int head_dim, int R)
{
    const int h = R / 2;
    for (int i = 0; i < N * h; i++)
        if (cos_t[i] == -32768 || sin_t[i] == -32768) {
            rotary_s16_dsp(x, stride, cos_t, sin_t, N, heads, head_dim, R);
            return;
        }
    for (int p = 0; p < N; p++) {
        const int16_t *c = cos_t + (size_t)p * (size_t)h, *s = sin_t + (size_t)p * (size_t)h; // (R/2) Q15
        for (int i = 0; i < h; i += 4) {
            const mve_pred16_t pr = vctp32q((uint32_t)(h - i));
            const int32x4_t cv = vldrhq_z_s32(c + i, pr), sv = vldrhq_z_s32(s + i, pr);
            for (int hd = 0; hd < heads; hd++) {
                int16_t *v = x + (size_t)p * (size_t)stride + (size_t)hd * (size_t)head_dim; // (head_dim)
                const int32x4_t a = vldrhq_z_s32(v + i, pr), b = vldrhq_z_s32(v + h + i, pr);
                const int32x4_t x1 = vsubq_s32(vmulq_s32(a, cv), vmulq_s32(b, sv));
                const int32x4_t x2 = vaddq_s32(vmulq_s32(b, cv), vmulq_s32(a, sv));
                const int32x4_t r1 = vrshlq_n_s32(vqaddq_s32(x1, vshrq_n_s32(x1, 31)), -15);
                const int32x4_t r2 = vrshlq_n_s32(vqaddq_s32(x2, vshrq_n_s32(x2, 31)), -15);
                vstrhq_p_s32(v + i, sat16_v(r1), pr);
                vstrhq_p_s32(v + h + i, sat16_v(r2), pr);
            }
        }
    }
}

/* ======================================================================
 * residual add on 4 lanes: a' = mbqm(sat_shl(a, ls), a_m, a_e) etc. (all VQSHL / VQRDMULH /
 * VRSHL, VQADD for sat_add_s32); the clamp in int32 lanes, a truncating halfword store
 * ====================================================================== */

void add_s16_mve(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fx_add_params *p)
{
    const int ls = (int)p->left_shift;
    const int32x4_t lo = vdupq_n_s32(p->act_min), hi = vdupq_n_s32(p->act_max);
    for (size_t i = 0; i < n; i += 4) {
        const mve_pred16_t pr = vctp32q((uint32_t)(n - i < 4 ? n - i : 4));
        const int32x4_t va = mbqm_any(vqshlq_r_s32(vldrhq_z_s32(a + i, pr), ls), p->a_m, (int)p->a_e);
        const int32x4_t vb = mbqm_any(vqshlq_r_s32(vldrhq_z_s32(b + i, pr), ls), p->b_m, (int)p->b_e);
        const int32x4_t v = mbqm_any(vqaddq_s32(va, vb), p->out_m, (int)p->out_e);
        vstrhq_p_s32(out + i, vminq_s32(vmaxq_s32(v, lo), hi), pr);
    }
}

/* score[j] = sat32(RDBPOT(q . k_j, sh)) for the N keys (k_j at k + j row, hd = 8 G): the query in
 * vector registers, VMLALDAVA.S16 into int64.  qk_row4: hd = 32, the model's head size. */
static void qk_row4(int32_t *score, const int16_t *q, const int16_t *k, size_t row, int N, int sh)
{
    if (sh >= 5 && sh <= 62) { /* |s| <= 32 2^30 = 2^35: RDBPOT by 5 or more is below 2^31 */
        const int16x8_t q0 = vldrhq_s16(q), q1 = vldrhq_s16(q + 8), q2 = vldrhq_s16(q + 16), q3 = vldrhq_s16(q + 24);
        for (int j = 0; j < N; j++, k += row) {
            int64_t s = vmlaldavq_s16(q0, vldrhq_s16(k));
            s = vmlaldavaq_s16(s, q1, vldrhq_s16(k + 8));
            s = vmlaldavaq_s16(s, q2, vldrhq_s16(k + 16));
            s = vmlaldavaq_s16(s, q3, vldrhq_s16(k + 24));
            score[j] = score_round(s, sh, 1);
        }
        return;
    }
    const int16x8_t q0 = vldrhq_s16(q), q1 = vldrhq_s16(q + 8), q2 = vldrhq_s16(q + 16), q3 = vldrhq_s16(q + 24);
    for (int j = 0; j < N; j++, k += row) {
        int64_t s = vmlaldavq_s16(q0, vldrhq_s16(k));
        s = vmlaldavaq_s16(s, q1, vldrhq_s16(k + 8));
        s = vmlaldavaq_s16(s, q2, vldrhq_s16(k + 16));
        s = vmlaldavaq_s16(s, q3, vldrhq_s16(k + 24));
        score[j] = score_round(s, sh, 0);
    }
}

static void qk_row(int32_t *score, const int16_t *q, const int16_t *k, size_t row, int N, int G, int sh)
{
    for (int j = 0; j < N; j++, k += row) {
        int64_t s = 0;
        for (int g = 0; g < G; g++) s = vmlaldavaq_s16(s, vldrhq_s16(q + 8 * g), vldrhq_s16(k + 8 * g));
        score[j] = score_round(s, sh, 0);
    }
}

/* acc[d] = sum_j prob[j] v[j, d], d < 4, over one block row of vt (NP/8 blocks of 4 x 8) */
static void pv4(int32_t acc[4], const int16_t *prob, const int16_t *vt, int NP)
{
    int32_t a0 = 0, a1 = 0, a2 = 0, a3 = 0;
    for (int j = 0; j < NP; j += 8, vt += 32) {
        const int16x8_t pv = vldrhq_s16(prob + j);
        a0 = vmladavaq_s16(a0, pv, vldrhq_s16(vt));
        a1 = vmladavaq_s16(a1, pv, vldrhq_s16(vt + 8));
        a2 = vmladavaq_s16(a2, pv, vldrhq_s16(vt + 16));
        a3 = vmladavaq_s16(a3, pv, vldrhq_s16(vt + 24));
    }
    acc[0] = a0, acc[1] = a1, acc[2] = a2, acc[3] = a3;
}

void attention_s16_mve(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D, void *scratch)
{
    const int hd = D / p->heads;
    if (hd % 8 != 0 || hd > 64) { /* the query in at most 8 vector registers */
        attention_s16_dsp(out, qkv, p, N, D, scratch);
        return;
    }
    const size_t row = (size_t)3 * (size_t)D;
    const int NP = (N + 7) / 8 * 8, G = hd / 8;
    int16_t *vt, *prob;
    int32_t *score, *ex;
    attn_carve(&vt, &score, &ex, &prob, scratch, N, hd);
    rotary_s16_mve(qkv, 3 * D, p->cos_t, p->sin_t, N, p->heads, hd, p->R);     // q
    rotary_s16_mve(qkv + D, 3 * D, p->cos_t, p->sin_t, N, p->heads, hd, p->R); // k
    const int e = -(int)p->av_e;
    const int vec_out = e >= 0 && e <= 31; /* sum_j P v < 2^31: mbqm64 of an int32, shift <= 0 */
    for (int j = N; j < NP; j++) prob[j] = 0;
    for (int h = 0; h < p->heads; h++) {
        for (int d = 0; d < hd; d++) {
            int16_t *r = vt + (size_t)(d / 4) * (size_t)NP * 4 + (size_t)(d % 4) * 8; // block (d/4, j/8), row d % 4
            const int16_t *v = qkv + 2 * D + (size_t)h * (size_t)hd + d;
            for (int j = 0; j < NP; j++) r[(size_t)(j / 8) * 32 + (size_t)(j % 8)] = j < N ? v[(size_t)j * row] : 0;
        }
        for (int i = 0; i < N; i++) {
            const int16_t *q = qkv + (size_t)i * row + (size_t)h * (size_t)hd; // (hd)
            if (G == 4) qk_row4(score, q, qkv + D + (size_t)h * (size_t)hd, row, N, p->score_shift);
            else qk_row(score, q, qkv + D + (size_t)h * (size_t)hd, row, N, G, p->score_shift);
            softmax_row_mve(prob, ex, score, N, p->sm_m, p->sm_e);
            int16_t *y = out + (size_t)i * (size_t)D + (size_t)h * (size_t)hd; // (hd)
            for (int d0 = 0; d0 < hd; d0 += 4) {
                int32_t acc[4];
                pv4(acc, prob, vt + (size_t)d0 * (size_t)NP, NP); /* block row d0 / 4: NP * 4 values */
                if (vec_out) {
                    const int32x4_t v = mbqm_v(vldrwq_s32(acc), p->av_m, e);
                    vstrhq_s32(y + d0, sat16_v(v));
                } else {
                    for (int k = 0; k < 4; k++) y[d0 + k] = sat_s16(mbqm64(acc[k], p->av_m, (int)p->av_e));
                }
            }
        }
    }
}

#else
typedef int fx_kernels_mve_unused; /* ISO C: a translation unit has at least one declaration */
#endif
