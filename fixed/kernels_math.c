/* kernels_math.c — integer square roots, exp2, sin/cos and the tables built from them
 * (formats: fixed_kernels.h). */
#include "fixed_kernels.h"

/* Digit-by-digit (binary restoring) square root: exact floor, no division,
 * the same number of steps for every input (16 / 32). */
uint16_t fx_isqrt32(uint32_t x)
{
    uint32_t res = 0, bit = (uint32_t)1 << 30;
    while (bit > x) bit >>= 2;
    while (bit) {
        if (x >= res + bit) {
            x -= res + bit;
            res = (res >> 1) + bit;
        } else {
            res >>= 1;
        }
        bit >>= 2;
    }
    return (uint16_t)res;
}

uint32_t fx_isqrt64(uint64_t x)
{
    uint64_t res = 0, bit = (uint64_t)1 << 62;
    while (bit > x) bit >>= 2;
    while (bit) {
        if (x >= res + bit) {
            x -= res + bit;
            res = (res >> 1) + bit;
        } else {
            res >>= 1;
        }
        bit >>= 2;
    }
    return (uint32_t)res;
}

int fx_inv_sqrt_q31(uint64_t v, int32_t *m)
{
    int e = 0; // even, v * 2^e in [2^60, 2^62)
    if (v == 0) v = 1;
    if (v >= ((uint64_t)1 << 62)) {
        v >>= 2;
        e = -2;
    }
    while (v < ((uint64_t)1 << 60)) {
        v <<= 2;
        e += 2;
    }
    const uint64_t sq = fx_isqrt64(v);                           // [2^30, 2^31)
    uint64_t q = (((uint64_t)1 << 61) + (sq >> 1)) / sq;         // round(2^61 / sq), (2^30, 2^31]
    if (q > (uint64_t)INT32_MAX) q = (uint64_t)INT32_MAX;
    *m = (int32_t)q;
    return 61 - e / 2;
}

/* 2^(-j/64) in Q30, j = 0..64 (round half away; checked by the oracle vector "table_exp2"). */
const int32_t fx_exp2_table[65] = {
#include "tables_exp2.inc"
};

/* sin(j pi / 512) in Q15, j = 0..256, 1.0 clamped to 32767 (oracle vector "table_sin"). */
const int16_t fx_sin_table[257] = {
#include "tables_sin.inc"
};

int32_t fx_exp2_neg_q30(int32_t f)
{
    const int32_t j = (f >> 10) & 63, r = f & 1023; // f in [0, 2^16)
    const int32_t a = fx_exp2_table[j], b = fx_exp2_table[j + 1];
    return a - (int32_t)rdbpot64((int64_t)(a - b) * r, 10); // a >= b: decreasing table
}

int32_t fx_exp2_q16(int32_t t)
{
    const int32_t n = floor_shr_s32(t, 16), f = t & 0xffff;
    const int64_t v = f == 0 ? ((int64_t)1 << 30) : 2 * (int64_t)fx_exp2_neg_q30(65536 - f); // Q30, [2^30, 2^31)
    if (n >= 15) return INT32_MAX;             // >= 2^15 does not fit Q16 int32
    if (n >= 14) return sat_s32(v << (n - 14)); // n = 14: v itself
    if (14 - n > 62) return 0;
    return (int32_t)rdbpot64(v, 14 - n);
}

/* sin on the first quadrant, w in [0, 2^30] (2^30 = a quarter turn). */
static int32_t sin_quarter(uint32_t w)
{
    const uint32_t j = w >> 22;                 // 0..256
    if (j >= 256) return fx_sin_table[256];
    const int32_t frac = (int32_t)((w >> 6) & 0xffffu); // 16 of the 22 remaining bits
    const int32_t a = fx_sin_table[j], b = fx_sin_table[j + 1];
    return a + rdbpot((b - a) * frac, 16); // (b - a) * frac < 2^24
}

int16_t fx_sin_q15(uint32_t phase)
{
    const uint32_t quadrant = phase >> 30, w = phase & 0x3fffffffu;
    switch (quadrant) {
    case 0: return (int16_t)sin_quarter(w);
    case 1: return (int16_t)sin_quarter(((uint32_t)1 << 30) - w);
    case 2: return (int16_t)-sin_quarter(w);
    default: return (int16_t)-sin_quarter(((uint32_t)1 << 30) - w);
    }
}

int16_t fx_cos_q15(uint32_t phase) { return fx_sin_q15(phase + ((uint32_t)1 << 30)); }

void fourier_q15(int16_t *out, int32_t t, const int32_t *w_q26, int F)
{
    for (int i = 0; i < F; i++) {
        // turns = t * w; Q26 * 2^6 = Q32; all mod 2^32 (unsigned wrap is exact and defined)
        const uint32_t phase = ((uint32_t)t * (uint32_t)w_q26[i]) << 6;
        out[i] = fx_cos_q15(phase);
        out[F + i] = fx_sin_q15(phase);
    }
}

void rotary_tables_q15(int16_t *cos_t, int16_t *sin_t, const uint32_t *inc, int N, int R)
{
    const int h = R / 2;
    for (int p = 0; p < N; p++)
        for (int i = 0; i < h; i++) {
            const uint32_t phase = (uint32_t)p * inc[i];
            cos_t[(size_t)p * (size_t)h + (size_t)i] = fx_cos_q15(phase);
            sin_t[(size_t)p * (size_t)h + (size_t)i] = fx_sin_q15(phase);
        }
}
