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
 * would cost half again as many instructions (doc/fixed-point.md "The kernels", the
 * instruction counts per core).  C99 + GCC extensions, Arm only: an empty unit elsewhere.
 */
#include "kernels_impl.h"
#include "kernels_isa.h"

#if defined(FX_HAVE_DSP)
#include <arm_acle.h>
#include <string.h>

/* ======================================================================
 * requantisation
 * ====================================================================== */

/* requant.h's rdbpot(srdhm(x, q), e) for q > 2^30 and 1 <= e <= 30 in one multiply-add:
 *   srdhm(x, q) = r = floor((x q + 2^30) / 2^31)  (the nudge 1 - 2^30 and the division
 *                    toward zero of a negative product give the same floor);
 *   rdbpot(r, e) = floor((r + 2^(e-1) - [r < 0]) / 2^e)           (ties away from zero)
 *                = floor((x q + 2^30 + (2^(e-1) - [r < 0]) 2^31) / 2^(31 + e)),
 * and [r < 0] = [x < 0] because |x q| >= q > 2^30 for x != 0.  31 + e >= 32, so the
 * result is the high word of the 64-bit sum shifted right by e - 1.  k = 2^30 + 2^(e+30). */
typedef struct {
    int32_t q;
    int e1;    /* e - 1 */
    int64_t k; /* 2^30 + 2^(e+30) */
} req_c;

/* Whether (q, shift) has the fast form; fills c. */
static inline int req_init(req_c *c, int32_t q, int32_t shift)
{
    const int e = -(int)shift;
    if (q <= (1 << 30) || e < 1 || e > 30) return 0;
    c->q = q;
    c->e1 = e - 1;
    c->k = ((int64_t)1 << 30) + ((int64_t)1 << (e + 30));
    return 1;
}

static inline int32_t req_fast(int32_t x, const req_c *c)
{
    const int64_t v = c->k + (int64_t)x * c->q - (x < 0 ? (int64_t)1 << 31 : 0);
    return floor_shr_s32((int32_t)floor_shr_s64(v, 32), c->e1);
}

/* mbqm(x, q, shift) of requant.h through req_fast when (q, shift) allow it. */
static inline int32_t mbqm_c(int32_t x, const req_c *c, int fast, int32_t q, int32_t shift)
{
    return fast ? req_fast(x, c) : mbqm(x, q, (int)shift);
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
 * row w (4 G int8): at most FX_ACC_CHUNK products of |.| <= 2^22, exact in int32. */
static void mac_tile(int32_t a[TILE], const uint32_t *xs, const int8_t *w, int G)
{
    int32_t a0 = 0, a1 = 0, a2 = 0, a3 = 0;
    uint32_t we, wo;
    const int8_t *wend = w + 4 * G;
    for (int g = 0; g < (G & 3); g++) __asm__ volatile(GROUP : MAC_OUT : : "r4", "r5", "r6", "r8", "cc", "memory");
    if (G >= 4)
        __asm__ volatile("1:\n\t" GROUP GROUP GROUP GROUP "cmp %[w], %[wend]\n\t"
                         "bne 1b\n\t"
                         : MAC_OUT
                         : [wend] "r"(wend)
                         : "r4", "r5", "r6", "r8", "cc", "memory");
    a[0] = a0, a[1] = a1, a[2] = a2, a[3] = a3;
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
        for (int i = 4 * G; i < n; i++) s[t] += (int32_t)rows[(size_t)t * stride + i] * (int32_t)w[i];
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

static inline int32_t act_one(int32_t v, const out_spec *o, const req_c *lk, int lk_fast)
{
    if (v >= 0 || o->act == FX_ACT_NONE) return v;
    return o->act == FX_ACT_LEAKY ? mbqm_c(v, lk, lk_fast, o->leaky_m, o->leaky_e) : 0;
}

static void out_tile(const out_spec *o, int row, const int32_t *a, const int64_t *s, int nt, const req_c *lk,
                     int lk_fast)
{
    const int64_t b = o->bias ? o->bias[row] : 0;
    req_c c;
    if (a && o->y16 && b > -(1 << 30) && b < (1 << 30) && req_init(&c, o->mult[row], o->shift[row])) {
        const int32_t b32 = (int32_t)b;
        int16_t *y = o->y16;
        if (o->act_min == -32768 && o->act_max == 32767 && o->act == FX_ACT_NONE) {
            for (int t = 0; t < nt; t++) y[(size_t)t * o->ys] = (int16_t)__ssat(req_fast(a[t] + b32, &c), 16);
            return;
        }
        for (int t = 0; t < nt; t++) {
            const int32_t v = clamp_s32(req_fast(a[t] + b32, &c), o->act_min, o->act_max);
            y[(size_t)t * o->ys] = (int16_t)act_one(v, o, lk, lk_fast);
        }
        return;
    }
    for (int t = 0; t < nt; t++) {
        const int64_t acc = a ? (int64_t)a[t] : s[t];
        const int32_t v = fx_requant_out(acc, o->bias, o->mult, o->shift, o->act_min, o->act_max, row);
        if (o->y16) o->y16[(size_t)t * o->ys] = (int16_t)act_one(v, o, lk, lk_fast);
        else o->y32[(size_t)t * o->ys] = v;
    }
}

/* All Dout weight rows against one packed tile: out of row o at o * os (+ t * ys). */
static void rows_tile(const out_spec *o0, size_t os, const uint32_t *xs, const int16_t *rows, size_t stride,
                      int nt, const int8_t *w, int n, int Dout)
{
    out_spec o = *o0;
    req_c lk;
    const int lk_fast = o.act == FX_ACT_LEAKY && req_init(&lk, o.leaky_m, o.leaky_e);
    const int one_chunk = n % 4 == 0 && n <= FX_ACC_CHUNK;
    for (int r = 0; r < Dout; r++) {
        const int8_t *wr = w + (size_t)r * n; // (n)
        if (one_chunk) {
            int32_t a[TILE];
            mac_tile(a, xs, wr, n / 4);
            out_tile(&o, r, a, NULL, nt, &lk, lk_fast);
        } else {
            int64_t s[TILE];
            mac_tile64(s, xs, rows, stride, nt, wr, n);
            out_tile(&o, r, NULL, s, nt, &lk, lk_fast);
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
    return (size_t)TILE * (size_t)(Din / 4) * 8u; /* the packed tile */
}

static void linear_dsp(int16_t *out16, int32_t *out32, const int16_t *inp, const fx_linear_params *p, int N,
                       int Din, int Dout, void *scratch)
{
    uint32_t *xs = (uint32_t *)scratch; // (Din / 4, TILE, 2)
    out_spec o = { NULL, NULL, (size_t)Dout, p->bias, p->mult, p->shift, p->act_min, p->act_max, FX_ACT_NONE, 0, 0 };
    for (int n0 = 0; n0 < N; n0 += TILE) {
        const int nt = N - n0 < TILE ? N - n0 : TILE;
        const int16_t *x = inp + (size_t)n0 * Din; // (nt, Din)
        pack_tile(xs, x, (size_t)Din, nt, Din / 4);
        if (out16) o.y16 = out16 + (size_t)n0 * Dout;
        else o.y32 = out32 + (size_t)n0 * Dout;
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
    uint32_t *xs = (uint32_t *)(void *)(cols + (size_t)TILE * CK); // (CK / 4, TILE, 2)
    out_spec o = { NULL, NULL, ts, p->bias, p->mult, p->shift, p->act_min, p->act_max, out16 ? p->act : FX_ACT_NONE,
                   p->leaky_m, p->leaky_e };
    for (int t0 = 0; t0 < Tout; t0 += TILE) {
        const int nt = Tout - t0 < TILE ? Tout - t0 : TILE;
        for (int t = 0; t < nt; t++) fx_im2col_s16(cols + (size_t)t * CK, inp, Cin, T, p, t0 + t);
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

size_t attention_s16_buffer_size_dsp(int N, int D, int heads) { return 0; }
void attention_s16_dsp(int16_t *out, int16_t *qkv, const fx_attention_params *p, int N, int D, void *scratch)
{
    attention_s16_c(out, qkv, p, N, D, scratch);
}

#else
typedef int fx_kernels_dsp_unused; /* ISO C: a translation unit has at least one declaration */
#endif
