/* requant.h — the integer requantisation helpers of the fixed-point port, in one header.
 *
 * Conventions of the whole port (doc/fixed-point.md, "Rounding"):
 *   real = (q - zero_point) * scale; a real multiplier M = S_in*S_w/S_out is
 *   stored as a Q31 mantissa q in [2^30, 2^31) and a shift e (M = q * 2^(e-31)),
 *   spec embedded.md "Integer arithmetic".
 *   ONE rounding mode, MOLA_FIXED_ROUNDING = "double-rounding-v1": the TFLM /
 *   CMSIS-NN default  y = RDBPOT(SRDHM(sat(x * 2^max(e,0)), q), max(-e,0)):
 *     - SRDHM rounds the Q31 product to nearest, ties toward +infinity
 *       (gemmlowp's nudge 2^30 / 1-2^30 then division toward zero);
 *     - RDBPOT rounds to nearest, ties away from zero.
 *   Every other rounding right shift of the port (Q-format products in the
 *   sampler, rotary, interpolation) is RDBPOT.  The one difference from TFLM:
 *   the left shift x * 2^e saturates instead of overflowing (TFLM leaves it
 *   undefined; with calibrated scales it never triggers).
 *
 * C99, integers only.  Right shifts of negative values are written as
 * floor shifts on the complemented value (~(~x >> e)), so the code does not
 * rely on the implementation-defined arithmetic shift; no shift is ever >= the
 * width of its operand, and no signed operation overflows (UBSan-clean).
 */
#ifndef MOLA_FIXED_REQUANT_H
#define MOLA_FIXED_REQUANT_H

#include <stdint.h>

/* Recorded in every vector file (params[1]) and its manifest. */
#define MOLA_FIXED_ROUNDING "double-rounding-v1"
#define MOLA_FIXED_ROUNDING_ID 1
/* Version of the fixed kernel vector format (params[0]). */
#define MOLA_FIXED_VECTOR_VERSION 1

/* ---- saturation ------------------------------------------------------- */
static inline int8_t sat_s8(int32_t x) { return (int8_t)(x < -128 ? -128 : x > 127 ? 127 : x); }
static inline int16_t sat_s16(int32_t x) { return (int16_t)(x < -32768 ? -32768 : x > 32767 ? 32767 : x); }
static inline int32_t sat_s32(int64_t x)
{
    return (int32_t)(x < INT32_MIN ? INT32_MIN : x > INT32_MAX ? INT32_MAX : x);
}
static inline int32_t clamp_s32(int32_t x, int32_t lo, int32_t hi) { return x < lo ? lo : x > hi ? hi : x; }
/* a + b saturated to int32. */
static inline int32_t sat_add_s32(int32_t a, int32_t b) { return sat_s32((int64_t)a + b); }
/* a + b saturated to int64 (no overflow: the check happens before the add). */
static inline int64_t sat_add_s64(int64_t a, int64_t b)
{
    if (b > 0 && a > INT64_MAX - b) return INT64_MAX;
    if (b < 0 && a < INT64_MIN - b) return INT64_MIN;
    return a + b;
}

/* ---- two's complement ------------------------------------------------- */
/* The int32 / int64 whose two's-complement bits are u.  A plain (int32_t) cast of a
 * uint32 above INT32_MAX is implementation-defined (C99 6.3.1.3p3); here both branches
 * convert in-range values only, the same integers, and compilers emit no instruction. */
static inline int32_t s32_from_u32(uint32_t u)
{
    return u <= (uint32_t)INT32_MAX ? (int32_t)u : (int32_t)(u - (uint32_t)INT32_MIN) + INT32_MIN;
}
static inline int64_t s64_from_u64(uint64_t u)
{
    return u <= (uint64_t)INT64_MAX ? (int64_t)u : (int64_t)(u - (uint64_t)INT64_MIN) + INT64_MIN;
}

/* ---- shifts ----------------------------------------------------------- */
/* floor(x / 2^e), 0 <= e <= 31 (resp. 63). */
static inline int32_t floor_shr_s32(int32_t x, int e) { return x >= 0 ? (x >> e) : ~(~x >> e); }
static inline int64_t floor_shr_s64(int64_t x, int e) { return x >= 0 ? (x >> e) : ~(~x >> e); }

/* x * 2^e saturated to int32, 0 <= e <= 31. */
static inline int32_t sat_shl_s32(int32_t x, int e)
{
    if (e == 0 || x == 0) return x;
    if (x > (INT32_MAX >> e)) return INT32_MAX;
    if (x < -(INT32_MAX >> e) - 1) return INT32_MIN;
    return s32_from_u32((uint32_t)x << e); /* in range: the bits of x * 2^e (x < 0 too) */
}
/* x * 2^e saturated to int64, 0 <= e <= 63. */
static inline int64_t sat_shl_s64(int64_t x, int e)
{
    if (e == 0 || x == 0) return x;
    if (x > (INT64_MAX >> e)) return INT64_MAX;
    if (x < -(INT64_MAX >> e) - 1) return INT64_MIN;
    return s64_from_u64((uint64_t)x << e);
}

/* RoundingDivideByPOT: x / 2^e rounded to nearest, ties away from zero; 0 <= e <= 31.
 * (spec: mask = 2^e - 1, threshold = (mask >> 1) + (x < 0).) */
static inline int32_t rdbpot(int32_t x, int e)
{
    if (e == 0) return x;
    const uint32_t mask = (e >= 32) ? 0xffffffffu : ((1u << e) - 1u);
    const uint32_t rem = (uint32_t)x & mask;
    const uint32_t threshold = (mask >> 1) + (x < 0 ? 1u : 0u);
    return floor_shr_s32(x, e) + (rem > threshold ? 1 : 0);
}
/* The same on int64, 0 <= e <= 63. */
static inline int64_t rdbpot64(int64_t x, int e)
{
    if (e == 0) return x;
    const uint64_t mask = ((uint64_t)1 << e) - 1u;
    const uint64_t rem = (uint64_t)x & mask;
    const uint64_t threshold = (mask >> 1) + (x < 0 ? 1u : 0u);
    return floor_shr_s64(x, e) + (rem > threshold ? 1 : 0);
}

/* x * 2^sh for any sh: RDBPOT right (0 from 63 bits down), saturating left (the
 * block-floating exponents of the editing gradients, fixed/kernels_bf.c). */
static inline int64_t shift_s64(int64_t x, int sh)
{
    if (sh >= 0) return sat_shl_s64(x, sh > 63 ? 63 : sh);
    if (sh <= -63) return 0;
    return rdbpot64(x, -sh);
}
/* Number of significant bits of x (0 for 0). */
static inline int bitlen_u64(uint64_t x)
{
    int n = 0;
    while (x) {
        x >>= 1;
        n++;
    }
    return n;
}
/* |x| as uint64 (defined for INT64_MIN). */
static inline uint64_t abs_u64(int64_t x) { return x < 0 ? (uint64_t)0 - (uint64_t)x : (uint64_t)x; }

/* ---- Q31 multiplies --------------------------------------------------- */
/* SaturatingRoundingDoublingHighMul: round(a*b / 2^31), ties toward +inf;
 * INT32_MAX for a = b = INT32_MIN (the only overflow). */
static inline int32_t srdhm(int32_t a, int32_t b)
{
    if (a == INT32_MIN && b == INT32_MIN) return INT32_MAX;
    const int64_t ab = (int64_t)a * (int64_t)b;
    const int64_t nudge = ab >= 0 ? ((int64_t)1 << 30) : (1 - ((int64_t)1 << 30));
    return (int32_t)((ab + nudge) / ((int64_t)1 << 31)); /* C division: toward zero */
}

/* The same function on an int64 a (the product needs 95 bits): the exact
 * value (a*b + nudge) / 2^31 toward zero, saturated to int64.  Computed on
 * magnitudes split in 32-bit halves, so it needs no 128-bit type (Cortex-M). */
static inline int64_t srdhm64(int64_t a, int32_t b)
{
    const int neg = (a < 0) != (b < 0);
    const uint64_t ua = a < 0 ? (uint64_t)0 - (uint64_t)a : (uint64_t)a;
    const uint64_t ub = b < 0 ? (uint64_t)0 - (uint64_t)(int64_t)b : (uint64_t)b; /* <= 2^31 */
    if (ua == 0 || ub == 0) return 0;
    const uint64_t hi = (ua >> 32) * ub;        /* < 2^62 */
    const uint64_t lo = (ua & 0xffffffffu) * ub; /* < 2^63 */
    /* |ab| = hi*2^32 + lo.  Positive: floor((|ab| + 2^30) / 2^31);
     * negative: -floor((|ab| + 2^30 - 1) / 2^31) (nudge 1 - 2^30, toward zero). */
    const uint64_t add = neg ? (((uint64_t)1 << 30) - 1u) : ((uint64_t)1 << 30);
    if (hi >= ((uint64_t)1 << 62)) return neg ? INT64_MIN : INT64_MAX;
    const uint64_t mag = 2u * hi + ((lo + add) >> 31); /* hi*2^32/2^31 = 2*hi exactly */
    if (!neg) return mag > (uint64_t)INT64_MAX ? INT64_MAX : (int64_t)mag;
    if (mag > (uint64_t)INT64_MAX) return INT64_MIN;
    return -(int64_t)mag;
}

/* MultiplyByQuantizedMultiplier (double rounding): x * q * 2^(shift - 31)
 * rounded.  q in [0, 2^31) (normally [2^30, 2^31)), shift in [-31, 30]. */
static inline int32_t mbqm(int32_t x, int32_t q, int shift)
{
    const int left = shift > 0 ? shift : 0;
    const int right = shift > 0 ? 0 : -shift;
    return rdbpot(srdhm(sat_shl_s32(x, left), q), right);
}
/* The same for an int64 x (int64 accumulators: linear_s16, layernorm),
 * saturated to int32 at the end. */
static inline int32_t mbqm64(int64_t x, int32_t q, int shift)
{
    const int left = shift > 0 ? shift : 0;
    const int right = shift > 0 ? 0 : -shift;
    return sat_s32(rdbpot64(srdhm64(sat_shl_s64(x, left), q), right));
}

#endif
