/* kernels_dsp.c — the kernels of fixed_kernels.h for the Armv7E-M / Armv8-M DSP extension
 * (Cortex-M4, M7, M33; also the scalar part of the M55 build), in general registers only
 * (built with -mgeneral-regs-only like the rest of fixed/).
 *
 * Every function computes exactly the integers of its _ref twin (the kernel vectors, the
 * on-target fuzz cortexm/fuzz_main.c and the whole-generation checksum prove it).  What
 * makes them fast on a 32-bit core:
 *   - the multiply-accumulates: SMLAD (two 16 x 16 products into a 32-bit sum) on s16
 *     activations and SXTB16-widened int8 weights, four tokens (or im2col columns) per
 *     weight word (CMSIS-NN's arm_nn_mat_mult idea, with the activations rather than the
 *     weights reordered, since the weights stay in flash); partial sums over at most
 *     FX_ACC_CHUNK products, widened to int64 (fixed_kernels.h); SMLALD into int64 where
 *     two s16 x s16 products can overflow int32 (attention's scores);
 *   - the requantisation: requant.h's double rounding in one 32 x 32 -> 64 multiply-add
 *     when the operands allow it (req_fast below), the general mbqm64 otherwise;
 *   - softmax, SwiGLU, LayerNorm and the residual add with the same 32-bit paths.
 * The inner loops are GCC inline assembly: GCC 12 splits LDM / LDRD into single loads and
 * leaves ROR as a separate instruction before SXTB16 (its arm_acle.h has no __ror), which
 * would cost half again as many instructions (doc/fixed-point.md "The Cortex-M kernels", the
 * instruction counts per core).  C99 + GCC extensions, Arm only: an empty unit elsewhere.
 */
#include "kernels_impl.h"
#include "kernels_isa.h"

#if defined(FX_HAVE_DSP)
#include <arm_acle.h>
#include <string.h>

/* ACLE's __ssat / __usat (SSAT, USAT).  GCC's __builtin_arm_ssat returns the bits of the
 * result as an unsigned int and its arm_acle.h stores that in an int32_t (a sign conversion
 * inside the macro, implementation-defined for a negative result, C99 6.3.1.3p3); clang's
 * returns an int.  SSAT goes through s32_from_u32 (requant.h): the same integer, no
 * instruction.  USAT's result is in [0, 2^n - 1] with n <= 15: in range of int32_t. */
#if defined(__clang__)
#define SSAT(x, n) ((int32_t)__builtin_arm_ssat((x), (n)))
#else
#define SSAT(x, n) s32_from_u32((uint32_t)__builtin_arm_ssat((x), (n)))
#endif
#define USAT(x, n) ((int32_t)__usat((x), (n)))

/* ======================================================================
 * requantisation
 * ====================================================================== */

/* requant.h's mbqm(x, q, shift) = rdbpot(srdhm(sat_shl(x, max(shift, 0)), q), max(-shift, 0))
 * in one 32 x 32 -> 64 multiply-add, in two forms:
 * RIGHT, q > 2^30 and shift = -e with 1 <= e <= 30:
 *   srdhm(x, q) = r = floor((x q + 2^30) / 2^31)  (the nudge 1 - 2^30 and the division
 *                    toward zero of a negative product give the same floor);
 *   rdbpot(r, e) = floor((r + 2^(e-1) - [r < 0]) / 2^e)           (ties away from zero)
 *                = floor((x q + 2^30 + (2^(e-1) - [r < 0]) 2^31) / 2^(31 + e)),
 *   and [r < 0] = [x < 0] because |x q| >= q > 2^30 for x != 0.  31 + e >= 32, so the
 *   result is the high word of the 64-bit sum shifted right by e - 1; k = 2^30 + 2^(e+30).
 * LEFT, 0 <= shift <= 30, q >= 0, and |x| <= xmax with xmax 2^shift <= INT32_MAX (the caller's
 *   bound: sat_shl does nothing): floor((x 2^shift q + 2^30) / 2^31), rdbpot by 0 is nothing.
 * Other (q, shift): requant.h's mbqm. */
enum { REQ_REF = 0, REQ_RIGHT = 1, REQ_LEFT = 2 };
typedef struct {
    int32_t q, shift;
    int kind;
    int sh;    /* RIGHT: e - 1; LEFT: shift */
    int64_t k; /* RIGHT: 2^30 + 2^(e+30) */
} req_c;

static inline int req_init(req_c *c, int32_t q, int32_t shift, uint32_t xmax)
{
    const int e = -(int)shift;
    c->q = q, c->shift = shift, c->kind = REQ_REF, c->sh = 0, c->k = 0;
    if (q > (1 << 30) && e >= 1 && e <= 30) {
        c->kind = REQ_RIGHT;
        c->sh = e - 1;
        c->k = ((int64_t)1 << 30) + ((int64_t)1 << (e + 30));
    } else if (q >= 0 && shift >= 0 && shift <= 30 && (shift == 0 || xmax <= ((uint32_t)INT32_MAX >> shift))) {
        c->kind = REQ_LEFT;
        c->sh = (int)shift;
    }
    return c->kind;
}

static inline int32_t req_right(int32_t x, const req_c *c)
{
    const int64_t v = c->k + (int64_t)x * c->q - (x < 0 ? (int64_t)1 << 31 : 0);
    return floor_shr_s32((int32_t)floor_shr_s64(v, 32), c->sh);
}
static inline int32_t req_left(int32_t x, const req_c *c)
{
    return (int32_t)floor_shr_s64((int64_t)(int32_t)((uint32_t)x << c->sh) * c->q + (1 << 30), 31);
}
/* kind RIGHT or LEFT */
static inline int32_t req_fast(int32_t x, const req_c *c)
{
    return c->kind == REQ_LEFT ? req_left(x, c) : req_right(x, c);
}
/* kind known at compile time (the loops below are specialised on it) */
static inline __attribute__((always_inline)) int32_t req_k(int32_t x, const req_c *c, const int kind)
{
    return kind == REQ_RIGHT ? req_right(x, c) : kind == REQ_LEFT ? req_left(x, c) : mbqm(x, c->q, (int)c->shift);
}

/* mbqm(x, q, shift) for |x| <= the xmax of req_init. */
static inline int32_t mbqm_c(int32_t x, const req_c *c)
{
    return c->kind ? req_fast(x, c) : mbqm(x, c->q, (int)c->shift);
}

/* ======================================================================
 * the multiply-accumulate core: 4 rows of s16 (tokens, im2col columns) x w8 rows
 * ====================================================================== */

#define TILE 4
#define CHUNK_G (FX_ACC_CHUNK / 4) /* groups of 4 inputs per 32-bit partial sum */

/* xs (G, TILE, 2) words for G = n / 4 groups of 4 inputs, row t of the tile:
 *   xs[8g + 2t] = x_t[4g] | x_t[4g+2] << 16,  xs[8g + 2t + 1] = x_t[4g+1] | x_t[4g+3] << 16,
 * the pairing of SXTB16 (bytes 0, 2 of a weight word) and SXTB16 ROR 8 (bytes 1, 3).
 * Rows nt..TILE-1 are zero.  rows (nt, n) s16 at row stride `stride`. */
static void pack_tile(uint32_t *xs, const int16_t *rows, size_t stride, int nt, int G)
{
    for (int t = 0; t < TILE; t++) {
        const int16_t *x = rows + (size_t)t * stride;
        uint32_t *d = xs + 2 * t;
        if (t >= nt) {
            for (int g = 0; g < G; g++) d[8 * g] = d[8 * g + 1] = 0;
            continue;
        }
        for (int g = 0; g < G; g++) {
            uint32_t u0, u1;
            memcpy(&u0, x + 4 * g, 4); /* unaligned word loads: allowed on v7-M / v8-M mainline */
            memcpy(&u1, x + 4 * g + 2, 4);
            d[8 * g] = (u0 & 0xffffu) | (u1 << 16);
            d[8 * g + 1] = (u1 & 0xffff0000u) | (u0 >> 16);
        }
    }
}

/* One group of 4 inputs: one weight word widened to (w0, w2) and (w1, w3), then 8 SMLADs
 * against the tile's 8 words (two LDMs of 4). */
#define GROUP                                                                                                      \
    "ldr    %[wo], [%[w]], #4\n\t"                                                                                 \
    "sxtb16 %[we], %[wo]\n\t"                                                                                      \
    "sxtb16 %[wo], %[wo], ror #8\n\t"                                                                              \
    "ldm    %[x]!, {r4, r5, r6, r8}\n\t"                                                                           \
    "smlad  %[a0], r4, %[we], %[a0]\n\t"                                                                           \
    "smlad  %[a0], r5, %[wo], %[a0]\n\t"                                                                           \
    "smlad  %[a1], r6, %[we], %[a1]\n\t"                                                                           \
    "smlad  %[a1], r8, %[wo], %[a1]\n\t"                                                                           \
    "ldm    %[x]!, {r4, r5, r6, r8}\n\t"                                                                           \
    "smlad  %[a2], r4, %[we], %[a2]\n\t"                                                                           \
    "smlad  %[a2], r5, %[wo], %[a2]\n\t"                                                                           \
    "smlad  %[a3], r6, %[we], %[a3]\n\t"                                                                           \
    "smlad  %[a3], r8, %[wo], %[a3]\n\t"
#define MAC_OUT                                                                                                    \
    [a0] "+r"(a0), [a1] "+r"(a1), [a2] "+r"(a2), [a3] "+r"(a3), [x] "+r"(xs), [w] "+r"(w), [we] "=&r"(we),      \
        [wo] "=&r"(wo)

/* a[t] = sum over G groups (1 <= G <= CHUNK_G) of row t of the packed tile times the weight
 * row w (4 G int8): at most FX_ACC_CHUNK products of |.| <= 2^22, exact in int32.
 * *wp advances past the row. */
static inline __attribute__((always_inline)) void mac4(int32_t *r0, int32_t *r1, int32_t *r2, int32_t *r3,
                                                       const uint32_t *xs, const int8_t **wp, int G)
{
    int32_t a0 = 0, a1 = 0, a2 = 0, a3 = 0;
    uint32_t we, wo;
    const int8_t *w = *wp, *wend = w + 4 * G;
    for (int g = 0; g < (G & 3); g++) __asm__ volatile(GROUP : MAC_OUT : : "r4", "r5", "r6", "r8", "cc", "memory");
    if (G >= 4)
        __asm__ volatile("1:\n\t" GROUP GROUP GROUP GROUP "cmp %[w], %[wend]\n\t"
                         "bne 1b\n\t"
                         : MAC_OUT
                         : [wend] "r"(wend)
                         : "r4", "r5", "r6", "r8", "cc", "memory");
    *r0 = a0, *r1 = a1, *r2 = a2, *r3 = a3;
    *wp = w;
}

static void mac_tile(int32_t a[TILE], const uint32_t *xs, const int8_t *w, int G)
{
    mac4(&a[0], &a[1], &a[2], &a[3], xs, &w, G);
}

/* The exact int64 sums s[t] = sum_i rows[t, i] w[i] (i < n) for a tile packed by pack_tile
 * (its first 4 (n / 4) inputs; the last n % 4 from rows). */
static void mac_tile64(int64_t s[TILE], const uint32_t *xs, const int16_t *rows, size_t stride, int nt,
                       const int8_t *w, int n)
{
    const int G = n / 4;
    for (int t = 0; t < TILE; t++) s[t] = 0;
    for (int g0 = 0; g0 < G; g0 += CHUNK_G) {
        int32_t a[TILE];
        mac_tile(a, xs + 8 * g0, w + 4 * g0, G - g0 < CHUNK_G ? G - g0 : CHUNK_G);
        for (int t = 0; t < TILE; t++) s[t] += a[t];
    }
    for (int t = 0; t < nt; t++)
        for (int i = 4 * G; i < n; i++) s[t] += (int32_t)rows[(size_t)t * stride + (size_t)i] * (int32_t)w[i];
}

/* The output of one weight row for the tile's nt rows: y[t * ys] for t < nt.
 * Fast: one int32 partial sum (n % 4 == 0, n <= FX_ACC_CHUNK: |a| <= 2^30), |bias| < 2^30
 * (so a + bias fits int32: sat_add_s64 and sat_shl_s64 do nothing, srdhm64 = srdhm),
 * req_fast's (q, shift); then the clamp (SSAT for the whole int16 range) and the activation. */
typedef struct {
    int16_t *y16;
    int32_t *y32;
    size_t ys; /* stride between the tile's rows in the output */
    const int64_t *bias;
    const int32_t *mult, *shift;
    int32_t act_min, act_max;
    int act;
    int32_t leaky_m, leaky_e;
} out_spec;

static inline int32_t act_one(int32_t v, const out_spec *o, const req_c *lk)
{
    if (v >= 0 || o->act == FX_ACT_NONE) return v;
    return o->act == FX_ACT_LEAKY ? mbqm_c(v, lk) : 0;
}

static void out_tile(const out_spec *o, int row, const int32_t *a, const int64_t *s, int nt, const req_c *lk)
{
    const int64_t b = o->bias ? o->bias[row] : 0;
    req_c c;
    if (a && o->y16 && b > -(1 << 30) && b < (1 << 30) && req_init(&c, o->mult[row], o->shift[row], 0x80000000u)) {
        const int32_t b32 = (int32_t)b;
        int16_t *y = o->y16;
        if (o->act_min == -32768 && o->act_max == 32767 && o->act == FX_ACT_NONE) {
            for (int t = 0; t < nt; t++) y[(size_t)t * o->ys] = (int16_t)SSAT(req_fast(a[t] + b32, &c), 16);
            return;
        }
        for (int t = 0; t < nt; t++) {
            const int32_t v = clamp_s32(req_fast(a[t] + b32, &c), o->act_min, o->act_max);
            y[(size_t)t * o->ys] = (int16_t)act_one(v, o, lk);
        }
        return;
    }
    for (int t = 0; t < nt; t++) {
        const int64_t acc = a ? (int64_t)a[t] : s[t];
        const int32_t v = fx_requant_out(acc, o->bias, o->mult, o->shift, o->act_min, o->act_max, row);
        if (o->y16) o->y16[(size_t)t * o->ys] = (int16_t)act_one(v, o, lk);
        else o->y32[(size_t)t * o->ys] = v;
    }
}

/* The common case of rows_tile: one int32 partial sum a row, an s16 output, and rows of
 * req_fast's RIGHT form with |bias| < 2^30 (out_tile's fast path, written out so the sums
 * stay in registers); other rows through out_tile.  RELU folds into the clamp
 * (relu(clamp(v, lo, hi)) = clamp(v, max(lo, 0), max(hi, 0))): SSAT 16 or USAT 15 for the
 * whole range. */
enum { OUT_CLAMP = 0, OUT_SSAT16 = 1, OUT_USAT15 = 2 };
/* Tamper switch of the device tests (tests/cli_targets_tamper.sh): -DFX_TAMPER_DSP drops
 * rdbpot's rounding half 2^(e+30) from k below (floor instead of round-half-away), in the
 * output stage of the linear (and conv1d) tiles only; their vectors must then fail, by name.
 * Never set in a build. */
#ifdef FX_TAMPER_DSP
#define RDBPOT_HALF 0
#else
#define RDBPOT_HALF 1
#endif
static inline __attribute__((always_inline)) void rows_fast16_m(const out_spec *o, size_t os, const uint32_t *xs,
                                                                int nt, const int8_t *w, int G, int Dout,
                                                                const req_c *lk, int32_t lo, int32_t hi, const int mode)
{
    const size_t ys = o->ys;
    int16_t *y = o->y16;
    const int64_t *bias = o->bias;
    const int32_t *mult = o->mult, *shift = o->shift;
    for (int r = 0; r < Dout; r++, y += os) {
        int32_t a[TILE];
        mac4(&a[0], &a[1], &a[2], &a[3], xs, &w, G);
        const int64_t b = bias ? bias[r] : 0;
        const int32_t q = mult[r];
        const int e = -(int)shift[r];
        if (q <= (1 << 30) || (unsigned)(e - 1) > 29u || (uint64_t)(b + (1 << 30) - 1) > (uint64_t)(1u << 31) - 2u) {
            out_spec o1 = *o;
            o1.y16 = y;
            out_tile(&o1, r, a, NULL, nt, lk);
            continue;
        }
        const int32_t b32 = (int32_t)b;
        if (mode == OUT_SSAT16 && nt == TILE && e >= 2) {
            /* req_fast's RIGHT form on the four sums, k = 2^30 + 2^(e+30) = (2^(e-2), 2^30) */
            const uint32_t khi = (uint32_t)RDBPOT_HALF << (e - 2);
            const int e1 = e - 1;
            const size_t ys2 = 2 * ys;
            uint32_t tlo, thi;
#define REQ_SSAT(A, STORE)                                                                                         \
    "add    " A ", " A ", %[b]\n\t"                                                                                \
    "mov    %[lo], #0x40000000\n\t"                                                                                \
    "mov    %[hi], %[khi]\n\t"                                                                                     \
    "smlal  %[lo], %[hi], " A ", %[q]\n\t"                                                                         \
    "lsrs   " A ", " A ", #31\n\t"                                                                                 \
    "subs   %[lo], %[lo], " A ", lsl #31\n\t"                                                                      \
    "sbc    %[hi], %[hi], #0\n\t"                                                                                  \
    "asr    %[hi], %[hi], %[e1]\n\t"                                                                               \
    "ssat   %[hi], #16, %[hi]\n\t" STORE "\n\t"
            __asm__ volatile(REQ_SSAT("%[a0]", "strh %[hi], [%[y]]") REQ_SSAT("%[a1]", "strh %[hi], [%[y], %[ys2]]")
                                 REQ_SSAT("%[a2]", "strh %[hi], [%[y], %[ys2], lsl #1]")
                                     REQ_SSAT("%[a3]", "add %[a0], %[y], %[ys2], lsl #1\n\tstrh %[hi], [%[a0], %[ys2]]")
                             : [a0] "+&r"(a[0]), [a1] "+&r"(a[1]), [a2] "+&r"(a[2]), [a3] "+&r"(a[3]), [lo] "=&r"(tlo),
                               [hi] "=&r"(thi)
                             : [b] "r"(b32), [q] "r"(q), [khi] "r"(khi), [e1] "r"(e1), [y] "r"(y), [ys2] "r"(ys2)
                             : "cc", "memory");
#undef REQ_SSAT
            continue;
        }
        /* k = 2^30 + 2^(e+30) */
        const int64_t k = e >= 2 ? (int64_t)(((uint64_t)RDBPOT_HALF << (e - 2)) << 32 | (1u << 30))
                                 : (int64_t)(RDBPOT_HALF ? 0xC0000000u : 0x40000000u);
        for (int t = 0; t < nt; t++) {
            const int32_t x = a[t] + b32;
            const int64_t v = k + (int64_t)x * q - (x < 0 ? (int64_t)1 << 31 : 0);
            int32_t u = floor_shr_s32((int32_t)floor_shr_s64(v, 32), e - 1);
            if (mode == OUT_SSAT16) u = SSAT(u, 16);
            else if (mode == OUT_USAT15) u = USAT(u, 15);
            else u = act_one(clamp_s32(u, lo, hi), o, lk);
            y[(size_t)t * ys] = (int16_t)u;
        }
    }
}

static void rows_fast16(const out_spec *o, size_t os, const uint32_t *xs, int nt, const int8_t *w, int G, int Dout,
                        const req_c *lk)
{
    int32_t lo = o->act_min, hi = o->act_max;
    if (o->act == FX_ACT_RELU) lo = lo > 0 ? lo : 0, hi = hi > 0 ? hi : 0;
    if (o->act == FX_ACT_NONE && lo == -32768 && hi == 32767)
        rows_fast16_m(o, os, xs, nt, w, G, Dout, lk, lo, hi, OUT_SSAT16);
    else if (o->act == FX_ACT_RELU && lo == 0 && hi == 32767)
        rows_fast16_m(o, os, xs, nt, w, G, Dout, lk, lo, hi, OUT_USAT15);
    else
        rows_fast16_m(o, os, xs, nt, w, G, Dout, lk, lo, hi, OUT_CLAMP);
}

/* All Dout weight rows against one packed tile: out of row o at o * os (+ t * ys). */
static void rows_tile(const out_spec *o0, size_t os, const uint32_t *xs, const int16_t *rows, size_t stride,
                      int nt, const int8_t *w, int n, int Dout)
{
    out_spec o = *o0;
    req_c lk; /* the LeakyReLU slope on an s16 value */
    req_init(&lk, o.leaky_m, o.leaky_e, 32768u);
    const int one_chunk = n % 4 == 0 && n <= FX_ACC_CHUNK;
    if (one_chunk && o.y16 && n >= 4) {
        rows_fast16(&o, os, xs, nt, w, n / 4, Dout, &lk);
        return;
    }
    for (int r = 0; r < Dout; r++) {
        const int8_t *wr = w + (size_t)r * (size_t)n; // (n)
        if (one_chunk) {
            int32_t a[TILE];
            mac_tile(a, xs, wr, n / 4);
            out_tile(&o, r, a, NULL, nt, &lk);
        } else {
            int64_t s[TILE];
            mac_tile64(s, xs, rows, stride, nt, wr, n);
            out_tile(&o, r, NULL, s, nt, &lk);
        }
        if (o.y16) o.y16 += os;
        else o.y32 += os;
    }
}

/* ======================================================================
 * linear_s16, conv1d_s16
 * ====================================================================== */

size_t linear_s16_buffer_size_dsp(int N, int Din, int Dout)
{
    (void)N, (void)Dout;
    return (size_t)TILE * (size_t)(Din / 4) * 8u; /* the packed tile */
}

static void linear_dsp(int16_t *out16, int32_t *out32, const int16_t *inp, const fx_linear_params *p, int N,
                       int Din, int Dout, void *scratch)
{
    uint32_t *xs = (uint32_t *)scratch; // (Din / 4, TILE, 2)
    out_spec o = { NULL, NULL, (size_t)Dout, p->bias, p->mult, p->shift, p->act_min, p->act_max, FX_ACT_NONE, 0, 0 };
    for (int n0 = 0; n0 < N; n0 += TILE) {
        const int nt = N - n0 < TILE ? N - n0 : TILE;
        const int16_t *x = inp + (size_t)n0 * (size_t)Din; // (nt, Din)
        pack_tile(xs, x, (size_t)Din, nt, Din / 4);
        if (out16) o.y16 = out16 + (size_t)n0 * (size_t)Dout;
        else o.y32 = out32 + (size_t)n0 * (size_t)Dout;
        rows_tile(&o, 1, xs, x, (size_t)Din, nt, p->w, Din, Dout);
    }
}

void linear_s16_dsp(int16_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                    void *scratch)
{
    linear_dsp(out, NULL, inp, p, N, Din, Dout, scratch);
}

void linear_s16_s32_dsp(int32_t *out, const int16_t *inp, const fx_linear_params *p, int N, int Din, int Dout,
                        void *scratch)
{
    linear_dsp(NULL, out, inp, p, N, Din, Dout, scratch);
}

/* im2col of TILE output positions (fx_im2col_s16: (TILE, Cin K) s16), packed like a linear's
 * tile; then every weight row (Cin K) against it. */
size_t conv1d_s16_buffer_size_dsp(int Cin, int T, int Cout, const fx_conv1d_params *p)
{
    (void)T, (void)Cout;
    const size_t ck = (size_t)Cin * (size_t)p->K;
    return (size_t)TILE * ck * sizeof(int16_t) + (size_t)TILE * (ck / 4) * 8u;
}

static void conv_dsp(int16_t *out16, int32_t *out32, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T,
                     int Cout, void *scratch)
{
    const int CK = Cin * p->K, Tout = fx_conv1d_out_len(T, p->K, p->stride, p->pad, p->dilation);
    size_t cs, ts;
    fx_conv_strides(p, Tout, &cs, &ts);
    int16_t *cols = (int16_t *)scratch;                           // (TILE, CK)
    uint32_t *xs = (uint32_t *)(void *)(cols + (size_t)TILE * (size_t)CK); // (CK / 4, TILE, 2)
    out_spec o = { NULL, NULL, ts, p->bias, p->mult, p->shift, p->act_min, p->act_max, out16 ? p->act : FX_ACT_NONE,
                   p->leaky_m, p->leaky_e };
    for (int t0 = 0; t0 < Tout; t0 += TILE) {
        const int nt = Tout - t0 < TILE ? Tout - t0 : TILE;
        for (int t = 0; t < nt; t++) fx_im2col_s16(cols + (size_t)t * (size_t)CK, inp, Cin, T, p, t0 + t);
        pack_tile(xs, cols, (size_t)CK, nt, CK / 4);
        if (out16) o.y16 = out16 + (size_t)t0 * ts;
        else o.y32 = out32 + (size_t)t0 * ts;
        rows_tile(&o, cs, xs, cols, (size_t)CK, nt, p->w, CK, Cout);
    }
}

void conv1d_s16_dsp(int16_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                    void *scratch)
{
    conv_dsp(out, NULL, inp, p, Cin, T, Cout, scratch);
}

void conv1d_s16_s32_dsp(int32_t *out, const int16_t *inp, const fx_conv1d_params *p, int Cin, int T, int Cout,
                        void *scratch)
{
    conv_dsp(NULL, out, inp, p, Cin, T, Cout, scratch);
}

/* ======================================================================
 * attention_s16
 * ====================================================================== */

/* Per head, in scratch (NP = ceil(N / 2) key pairs, a missing last key all zero):
 *   kp (NP, hd/4, 4) words: key pair (a, b), dims 4g..4g+3: [a01, a23, b01, b23], so one LDM
 *      feeds the SMLALDs of two keys against one LDRD of the query (int64 sums: two s16 x s16
 *      products can exceed 2^31);
 *   vp (hd/4, NP, 4) words: dims 4g..4g+3, key pair (a, b): [a_d | b_d << 16 for d = 0..3], so
 *      SMLAD of the pair's probabilities (P_a | P_b << 16, one word of prob) gives
 *      P_a v_ad + P_b v_bd (int32 exact: fixed_kernels.h);
 *   score (2 NP) int32, ex (2 NP) int32 (softmax's exponentials), prob (2 NP) Q15. */
typedef struct {
    uint32_t *kp, *vp;
    int32_t *score, *ex;
    int16_t *prob;
} attn_bufs;

static size_t attn_carve(attn_bufs *b, void *scratch, int N, int hd)
{
    const size_t NP = ((size_t)N + 1) / 2, kv = NP * (size_t)hd * 4u; /* bytes of kp, of vp: 2 keys x hd s16 a pair */
    uint8_t *p = (uint8_t *)scratch;
    if (b) {
        b->kp = (uint32_t *)(void *)p;
        b->vp = (uint32_t *)(void *)(p + kv);
        b->score = (int32_t *)(void *)(p + 2 * kv);
        b->ex = b->score + 2 * NP;
        b->prob = (int16_t *)(void *)(b->ex + 2 * NP);
    }
    return 2 * kv + 2 * NP * (4u + 4u + 2u);
}

size_t attention_s16_buffer_size_dsp(int N, int D, int heads)
{
    const int hd = D / (heads > 0 ? heads : 1);
    return hd % 4 == 0 ? attn_carve(NULL, NULL, N, hd) : 0;
}

static void pack_kv(const attn_bufs *b, const int16_t *qkv, int N, int D, int hd, int h)
{
    const size_t row = (size_t)3 * (size_t)D;
    const int NP = (N + 1) / 2, G = hd / 4;
    for (int jp = 0; jp < NP; jp++) {
        const int16_t *ka = qkv + (size_t)(2 * jp) * row + D + (size_t)h * (size_t)hd; // (hd)
        const int16_t *kb = ka + row;
        const int has_b = 2 * jp + 1 < N;
        uint32_t *k = b->kp + (size_t)jp * (size_t)G * 4;
        for (int g = 0; g < G; g++) {
            uint32_t a01, a23, b01 = 0, b23 = 0;
            memcpy(&a01, ka + 4 * g, 4);
            memcpy(&a23, ka + 4 * g + 2, 4);
            if (has_b) {
                memcpy(&b01, kb + 4 * g, 4);
                memcpy(&b23, kb + 4 * g + 2, 4);
            }
            k[4 * g] = a01, k[4 * g + 1] = a23, k[4 * g + 2] = b01, k[4 * g + 3] = b23;
            /* the values of the same keys: interleaved per dim */
            const int16_t *va = ka + D, *vb = kb + D;
            memcpy(&a01, va + 4 * g, 4);
            memcpy(&a23, va + 4 * g + 2, 4);
            b01 = b23 = 0;
            if (has_b) {
                memcpy(&b01, vb + 4 * g, 4);
                memcpy(&b23, vb + 4 * g + 2, 4);
            }
            uint32_t *v = b->vp + ((size_t)g * (size_t)NP + (size_t)jp) * 4;
            v[0] = (a01 & 0xffffu) | (b01 << 16);
            v[1] = (b01 & 0xffff0000u) | (a01 >> 16);
            v[2] = (a23 & 0xffffu) | (b23 << 16);
            v[3] = (b23 & 0xffff0000u) | (a23 >> 16);
        }
    }
}

/* sat32(RDBPOT(s, sh)) of an int64, 0 <= sh <= 62 (fixed_kernels.h's scores). */
static inline int32_t score_round(int64_t s, int sh) { return sat_s32(rdbpot64(s, sh)); }

/* score[2jp], score[2jp + 1] for one query q (hd/4 groups) against the packed key pairs. */
static void qk_row(int32_t *score, const int16_t *q, const uint32_t *kp, int NP, int G, int sh)
{
    for (int jp = 0; jp < NP; jp++) {
        int64_t sa = 0, sb = 0;
        const int16_t *qp = q;
        const int16_t *qend = q + 4 * G;
        uint32_t q01, q23;
        __asm__ volatile("1:\n\t"
                         "ldrd   %[q01], %[q23], [%[qp]], #8\n\t"
                         "ldm    %[kp]!, {r4, r5, r6, r8}\n\t"
                         "smlald %Q[sa], %R[sa], %[q01], r4\n\t"
                         "smlald %Q[sa], %R[sa], %[q23], r5\n\t"
                         "smlald %Q[sb], %R[sb], %[q01], r6\n\t"
                         "smlald %Q[sb], %R[sb], %[q23], r8\n\t"
                         "cmp    %[qp], %[qend]\n\t"
                         "bne    1b\n\t"
                         : [sa] "+r"(sa), [sb] "+r"(sb), [qp] "+r"(qp), [kp] "+r"(kp), [q01] "=&r"(q01),
                           [q23] "=&r"(q23)
                         : [qend] "r"(qend)
                         : "r4", "r5", "r6", "r8", "cc", "memory");
        score[2 * jp] = score_round(sa, sh);
        score[2 * jp + 1] = score_round(sb, sh);
    }
}

/* acc[d] = sum_j prob[j] v[j, 4g + d], d < 4, over the NP packed key pairs of group g. */
static void pv_group(int32_t acc[4], const int16_t *prob, const uint32_t *vp, int NP)
{
    int32_t a0 = 0, a1 = 0, a2 = 0, a3 = 0;
    const int16_t *pend = prob + 2 * NP;
    uint32_t pw;
    __asm__ volatile("1:\n\t"
                     "ldr    %[pw], [%[pp]], #4\n\t"
                     "ldm    %[vp]!, {r4, r5, r6, r8}\n\t"
                     "smlad  %[a0], r4, %[pw], %[a0]\n\t"
                     "smlad  %[a1], r5, %[pw], %[a1]\n\t"
                     "smlad  %[a2], r6, %[pw], %[a2]\n\t"
                     "smlad  %[a3], r8, %[pw], %[a3]\n\t"
                     "cmp    %[pp], %[pend]\n\t"
                     "bne    1b\n\t"
                     : [a0] "+r"(a0), [a1] "+r"(a1), [a2] "+r"(a2), [a3] "+r"(a3), [pp] "+r"(prob), [vp] "+r"(vp),
                       [pw] "=&r"(pw)
                     : [pend] "r"(pend)
                     : "r4", "r5", "r6", "r8", "cc", "memory");
    acc[0] = a0, acc[1] = a1, acc[2] = a2, acc[3] = a3;
}


void attention_s16_dsp(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D, void *scratch)
{
    const int hd = D / p->heads;
    if (hd % 4 != 0) {
        attention_s16_c(out, qkv, p, N, D, scratch);
        return;
    }
    const int NP = (N + 1) / 2, G = hd / 4;
    const size_t row = (size_t)3 * (size_t)D;
    attn_bufs b;
    attn_carve(&b, scratch, N, hd);
    rotary_s16(qkv, 3 * D, p->cos_t, p->sin_t, N, p->heads, hd, p->R);     // q
    rotary_s16(qkv + D, 3 * D, p->cos_t, p->sin_t, N, p->heads, hd, p->R); // k
    req_c c; /* |sum_j P_j v_jd| < 2^31 */
    const int fast = req_init(&c, p->av_m, p->av_e, 0x80000000u);
    b.prob[2 * NP - 1] = 0; /* the missing key of an odd N: P = 0 (overwritten when N is even) */
    for (int h = 0; h < p->heads; h++) {
        pack_kv(&b, qkv, N, D, hd, h);
        for (int i = 0; i < N; i++) {
            qk_row(b.score, qkv + (size_t)i * row + (size_t)h * (size_t)hd, b.kp, NP, G, p->score_shift);
            fx_softmax_row_dsp(b.prob, b.ex, b.score, N, p->sm_m, p->sm_e);
            int16_t *y = out + (size_t)i * (size_t)D + (size_t)h * (size_t)hd; // (hd)
            for (int g = 0; g < G; g++) {
                int32_t acc[4];
                pv_group(acc, b.prob, b.vp + (size_t)g * (size_t)NP * 4, NP);
                for (int d = 0; d < 4; d++)
                    y[4 * g + d] = fast ? (int16_t)SSAT(req_fast(acc[d], &c), 16)
                                        : sat_s16(mbqm64(acc[d], p->av_m, (int)p->av_e));
            }
        }
    }
}

/* ======================================================================
 * softmax_q15
 * ====================================================================== */

/* fx_exp2_neg_q30(f) of kernels_math.c in 32 bits: a - RDBPOT((a - b) r, 10) with
 * 0 <= a - b < 2^24 and r < 2^10; the product (< 2^34) split at bit 10 of a - b. */
static inline int32_t exp2_neg_q30(int32_t f)
{
    const int32_t j = (f >> 10) & 63, r = f & 1023;
    const int32_t a = fx_exp2_table[j], d = a - fx_exp2_table[j + 1];
    return a - ((d >> 10) * r + (((d & 1023) * r + 512) >> 10));
}

/* One row of softmax_q15 (fixed_kernels.h), the exponentials kept in ex (n) between the
 * two passes; t_j >= 0, so its RDBPOTs are (v + 2^(k-1)) >> k. */
void fx_softmax_row_dsp(int16_t *out, int32_t *ex, const int32_t *x, int n, int32_t mult, int32_t shift)
{
    int32_t mx = x[0], mn = x[0];
    for (int j = 1; j < n; j++) {
        if (x[j] > mx) mx = x[j];
        if (x[j] < mn) mn = x[j];
    }
    req_c c; /* 0 <= sat32(mx - x_j) <= sat32(mx - mn) */
    req_init(&c, mult, shift, (uint32_t)__qsub(mx, mn));
    uint64_t sum = 0;
    for (int j = 0; j < n; j++) {
        const int32_t d = __qsub(mx, x[j]); /* sat32(mx - x_j) >= 0 */
        int32_t t = mbqm_c(d, &c);
        if (t < 0) t = 0;
        uint32_t e = 0;
        if (t < (31 << 16)) {
            const int k = t >> 16;
            const uint32_t v = (uint32_t)exp2_neg_q30(t & 0xffff); /* (2^29, 2^30] */
            e = (v + ((1u << k) >> 1)) >> k;
        }
        ex[j] = (int32_t)e;
        sum += e;
    }
    const uint64_t recip = ((uint64_t)1 << 62) / sum; /* <= 2^32 */
    const uint32_t rlo = (uint32_t)recip, rhi = (uint32_t)(recip >> 32);
    for (int j = 0; j < n; j++) {
        const uint32_t e = (uint32_t)ex[j];
        const uint64_t m = (uint64_t)e * rlo + ((uint64_t)(e * rhi) << 32) + ((uint64_t)1 << 46);
        const uint32_t pr = (uint32_t)(m >> 47);
        out[j] = (int16_t)(pr > 32767u ? 32767u : pr);
    }
}

void softmax_q15_dsp(int16_t *out, const int32_t *inp, int rows, int n, int32_t mult, int32_t shift)
{
    for (int r = 0; r < rows; r++) {
        int32_t ex[64];
        if (n > 64) { /* the exponentials need a buffer: the plain row beyond 64 */
            softmax_q15_ref(out + (size_t)r * (size_t)n, inp + (size_t)r * (size_t)n, 1, n, mult, shift);
            continue;
        }
        fx_softmax_row_dsp(out + (size_t)r * (size_t)n, ex, inp + (size_t)r * (size_t)n, n, mult, shift);
    }
}

/* ======================================================================
 * rotary_s16: SMUSD a c - b s and SMUADX b c + a s on the pair (a, b) and (c, s).
 * SMUSD cannot overflow; SMUADX can only for c = s = a = b = -32768, so a table with a
 * -32768 (never from fx_sin_q15, whose range is [-32767, 32767]) takes the plain loop.
 * The sums are < 2^31 - 2^15, so RDBPOT by 15 is (x + 2^14 - [x < 0]) >> 15 in int32.
 * ====================================================================== */

static inline int16_t rot_round(int32_t x) { return (int16_t)SSAT(floor_shr_s32(x + (1 << 14) - (x < 0), 15), 16); }

void rotary_s16_dsp(int16_t *x, int stride, const int16_t *cos_t, const int16_t *sin_t, int N, int heads,
                    int head_dim, int R)
{
    const int h = R / 2;
    for (int i = 0; i < N * h; i++)
        if (cos_t[i] == -32768 || sin_t[i] == -32768) {
            rotary_s16_ref(x, stride, cos_t, sin_t, N, heads, head_dim, R);
            return;
        }
    for (int p = 0; p < N; p++) {
        const int16_t *c = cos_t + (size_t)p * (size_t)h, *s = sin_t + (size_t)p * (size_t)h; // (R/2) Q15
        for (int i = 0; i < h; i++) {
            const uint32_t cs = (uint16_t)c[i] | ((uint32_t)(uint16_t)s[i] << 16);
            for (int hd = 0; hd < heads; hd++) {
                int16_t *v = x + (size_t)p * (size_t)stride + (size_t)hd * (size_t)head_dim; // (head_dim)
                const uint32_t ab = (uint16_t)v[i] | ((uint32_t)(uint16_t)v[i + h] << 16);
                v[i] = rot_round(__smusd((int32_t)ab, (int32_t)cs));
                v[i + h] = rot_round(__smuadx((int32_t)ab, (int32_t)cs));
            }
        }
    }
}

/* ======================================================================
 * elementwise: layer norm, residual add, SwiGLU (fixed_kernels.h), with req_fast where
 * the operand fits int32 and the multiplier has its form, the definitions otherwise
 * ====================================================================== */

/* sat16(mbqm64(y, q, shift)) */
static inline int16_t out16_64(int64_t y, const req_c *c)
{
    if (c->kind && y == (int32_t)y) return (int16_t)SSAT(req_fast((int32_t)y, c), 16);
    return sat_s16(mbqm64(y, c->q, (int)c->shift));
}

/* y (D) of one row from d_i = D x_i - S1, the kinds of the two requantisations fixed */
static inline __attribute__((always_inline)) void ln_row(int16_t *y, const int16_t *x, int D, int32_t s1,
                                                         const int16_t *gamma, const int64_t *beta, int beta_small,
                                                         const req_c *cz, const req_c *co, const int kz, const int ko)
{
    const req_c z_c = *cz, o_c = *co;
    for (int i = 0; i < D; i++) {
        const int32_t z = req_k(D * (int32_t)x[i] - s1, &z_c, kz); // Q12; |d| <= 2^28
        int64_t v = (int64_t)z * gamma[i];
        if (beta_small) v += beta[i];
        else if (beta) v = sat_add_s64(v, beta[i]);
        if (ko != REQ_REF && v == (int32_t)v) y[i] = (int16_t)SSAT(req_k((int32_t)v, &o_c, ko), 16);
        else y[i] = sat_s16(mbqm64(v, o_c.q, (int)o_c.shift));
    }
}

void layernorm_s16_dsp(int16_t *out, const int16_t *inp, const fx_layernorm_params *p, int N, int D)
{
    req_c co; /* out16_64 passes int32 values only */
    req_init(&co, p->mult, p->shift, 0x80000000u);
    /* |z gamma| < 2^47 (z Q12 below sqrt(4096) 2^12): with every |beta| < 2^62 the int64 sum
     * cannot saturate and sat_add_s64 is a plain add */
    int beta_small = p->beta != NULL;
    for (int i = 0; p->beta && i < D; i++)
        if (p->beta[i] >= ((int64_t)1 << 62) || p->beta[i] <= -((int64_t)1 << 62)) beta_small = 0;
    for (int n = 0; n < N; n++) {
        const int16_t *x = inp + (size_t)n * (size_t)D; // (D)
        int16_t *y = out + (size_t)n * (size_t)D;       // (D)
        /* S1 (|.| <= 2^27) by SMLAD against (1, 1), S2 (< 2^42) by SMLALD, two values a step */
        int32_t s1 = 0;
        int64_t s2 = 0;
        int i = 0;
        for (; i + 1 < D; i += 2) {
            uint32_t w;
            memcpy(&w, x + i, 4);
            s1 = __smlad((int32_t)w, 0x00010001, s1);
            s2 = __smlald((int32_t)w, (int32_t)w, s2);
        }
        if (i < D) s1 += x[i], s2 += (int32_t)x[i] * (int32_t)x[i];
        /* layernorm_s16_ref's row statistics */
        const int64_t V = (int64_t)D * s2 - (int64_t)s1 * s1 + (int64_t)D * D * p->eps_q;
        int32_t m_inv = 0;
        int e_inv = 0;
        if (V > 0) e_inv = 43 - fx_inv_sqrt_q31((uint64_t)V, &m_inv);
        if (!m_inv) { /* z = 0 */
            for (i = 0; i < D; i++) y[i] = out16_64(p->beta ? p->beta[i] : 0, &co);
            continue;
        }
        req_c cz;
        req_init(&cz, m_inv, e_inv, 1u << 28);
        if (cz.kind == REQ_RIGHT && co.kind == REQ_RIGHT)
            ln_row(y, x, D, s1, p->gamma, p->beta, beta_small, &cz, &co, REQ_RIGHT, REQ_RIGHT);
        else
            ln_row(y, x, D, s1, p->gamma, p->beta, beta_small, &cz, &co, REQ_REF, REQ_REF);
    }
}

/* the kinds of the input requantisations fixed, the output's RIGHT or LEFT; REQ_REF: any */
static inline __attribute__((always_inline)) void add_loop(int16_t *out, const int16_t *a, const int16_t *b, size_t n,
                                                           int ls, const req_c *ca, const req_c *cb, const req_c *co,
                                                           int32_t lo, int32_t hi, const int ka, const int kb,
                                                           const int full)
{
    const req_c a_c = *ca, b_c = *cb, o_c = *co;
    for (size_t i = 0; i < n; i++) {
        const int32_t va = ka == REQ_REF ? req_fast((int32_t)((uint32_t)(int32_t)a[i] << ls), &a_c)
                                         : req_k((int32_t)((uint32_t)(int32_t)a[i] << ls), &a_c, ka);
        const int32_t vb = kb == REQ_REF ? req_fast((int32_t)((uint32_t)(int32_t)b[i] << ls), &b_c)
                                         : req_k((int32_t)((uint32_t)(int32_t)b[i] << ls), &b_c, kb);
        const int32_t v = full ? req_k(__qadd(va, vb), &o_c, REQ_RIGHT) : req_fast(__qadd(va, vb), &o_c);
        out[i] = (int16_t)(full ? SSAT(v, 16) : clamp_s32(v, lo, hi));
    }
}

void add_s16_dsp(int16_t *out, const int16_t *a, const int16_t *b, size_t n, const fx_add_params *p)
{
    req_c ca, cb, co;
    const int ls = (int)p->left_shift;
    /* s16 << ls is exact in int32 for ls <= 16 (sat_shl_s32 does nothing): |a << ls| <= 2^(15+ls) */
    const uint32_t xmax = ls <= 16 ? 32768u << ls : 0u;
    if (ls > 16 || !req_init(&ca, p->a_m, p->a_e, xmax) || !req_init(&cb, p->b_m, p->b_e, xmax) ||
        !req_init(&co, p->out_m, p->out_e, 0x80000000u)) {
        add_s16_ref(out, a, b, n, p);
        return;
    }
    const int full = p->act_min == -32768 && p->act_max == 32767;
    if (full && ca.kind == REQ_LEFT && cb.kind == REQ_RIGHT && co.kind == REQ_RIGHT)
        add_loop(out, a, b, n, ls, &ca, &cb, &co, p->act_min, p->act_max, REQ_LEFT, REQ_RIGHT, 1);
    else if (full && ca.kind == REQ_RIGHT && cb.kind == REQ_RIGHT && co.kind == REQ_RIGHT)
        add_loop(out, a, b, n, ls, &ca, &cb, &co, p->act_min, p->act_max, REQ_RIGHT, REQ_RIGHT, 1);
    else
        add_loop(out, a, b, n, ls, &ca, &cb, &co, p->act_min, p->act_max, REQ_REF, REQ_REF, 0);
}

/* fx_exp2_q16(t) of kernels_math.c in 32 bits: v = 2^(frac) in Q30 is in [2^30, 2^31), so its
 * RDBPOT by s = 14 - floor(t / 2^16) <= 31 is (v + 2^(s-1)) >> s in uint32, and 0 beyond. */
static inline uint32_t exp2_q16(int32_t t)
{
    const int32_t n = floor_shr_s32(t, 16), f = t & 0xffff;
    const uint32_t v = f == 0 ? (1u << 30) : 2u * (uint32_t)exp2_neg_q30(65536 - f);
    if (n >= 15) return (uint32_t)INT32_MAX;
    if (n == 14) return v;
    const int s = 14 - n;
    return s > 31 ? 0u : (v + (1u << (s - 1))) >> s;
}

static inline __attribute__((always_inline)) void swiglu_row(int16_t *y, const int16_t *a, int H, const req_c *ct,
                                                             const req_c *cy, const int kt, const int ky)
{
    const int16_t *g = a + H; // (H) value, (H) gate
    const req_c t_c = *ct, y_c = *cy;
    for (int i = 0; i < H; i++) {
        const int32_t t = req_k(-(int32_t)g[i], &t_c, kt);
        const uint32_t den = 65536u + exp2_q16(t);                           // < 2^32
        const int32_t sg = (int32_t)((0x80000000u + den / 2u) / den);         // fx_sigmoid_q15
        const int64_t ag = (int64_t)((int32_t)a[i] * (int32_t)g[i]) * sg;    // |.| <= 2^45
        const int32_t r = (int32_t)floor_shr_s64(ag + (1 << 14) - (ag < 0), 15); // RDBPOT 15, |r| <= 2^30
        y[i] = (int16_t)(ky != REQ_REF ? SSAT(req_k(r, &y_c, ky), 16) : sat_s16(mbqm64(r, y_c.q, (int)y_c.shift)));
    }
}

void swiglu_s16_dsp(int16_t *out, const int16_t *inp, int N, int H, const fx_silu_params *p)
{
    req_c ct, cy; /* -g in [-32767, 32768]; r in int32 */
    req_init(&ct, p->t_m, p->t_e, 32768u);
    req_init(&cy, p->y_m, p->y_e, 0x80000000u);
    for (int n = 0; n < N; n++) {
        const int16_t *a = inp + (size_t)n * 2 * (size_t)H;
        int16_t *y = out + (size_t)n * (size_t)H;
        if (ct.kind == REQ_LEFT && cy.kind == REQ_RIGHT) swiglu_row(y, a, H, &ct, &cy, REQ_LEFT, REQ_RIGHT);
        else if (ct.kind == REQ_RIGHT && cy.kind == REQ_RIGHT) swiglu_row(y, a, H, &ct, &cy, REQ_RIGHT, REQ_RIGHT);
        else swiglu_row(y, a, H, &ct, &cy, REQ_REF, REQ_REF);
    }
}

#else
typedef int fx_kernels_dsp_unused; /* ISO C: a translation unit has at least one declaration */
#endif
