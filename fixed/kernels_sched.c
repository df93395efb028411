/* kernels_sched.c — sampler arithmetic in int32 Q16 (formats: fixed_kernels.h). */
#include "fixed_kernels.h"

void cfg_q16(int32_t *out, const int32_t *eps_c, const int32_t *eps_u, size_t n, int32_t scale_q16)
{
    for (size_t i = 0; i < n; i++) {
        const int64_t diff = (int64_t)eps_c[i] - eps_u[i]; // |diff| < 2^32
        const int64_t g = rdbpot64(diff * scale_q16, 16);   // |diff * s| < 2^63
        out[i] = sat_s32(g + eps_u[i]);                      // |g| < 2^47: no overflow
    }
}

void axpby_q30(int32_t *out, int32_t a, const int32_t *x, int32_t b, const int32_t *y, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        const int64_t s = sat_add_s64((int64_t)a * x[i], (int64_t)b * y[i]); // each |.| <= 2^62
        out[i] = sat_s32(rdbpot64(s, 30));
    }
}

void ddim_step_q16(int32_t *z0, int32_t *z_prev, const int32_t *z_t, const int32_t *eps, size_t n, int32_t c_eps,
                   int32_t c_inv, int32_t a_prev, int32_t b_prev)
{
    for (size_t i = 0; i < n; i++) {
        const int32_t e = eps[i];
        const int32_t noise = sat_s32(rdbpot64((int64_t)c_eps * e, 30));       // sqrt(1-ab_t) eps, Q16
        const int32_t diff = sat_s32((int64_t)z_t[i] - noise);                  // Q16
        const int32_t x0 = sat_s32(rdbpot64((int64_t)diff * c_inv, 26));       // / sqrt(ab_t), Q16
        const int64_t s = sat_add_s64((int64_t)a_prev * x0, (int64_t)b_prev * e);
        const int32_t zp = sat_s32(rdbpot64(s, 30));
        if (z0) z0[i] = x0;
        if (z_prev) z_prev[i] = zp;
    }
}

void vae_sample_q16(int32_t *z, const int32_t *mu, const int32_t *logvar, const int32_t *noise, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        const int32_t t = sat_s32(rdbpot64((int64_t)logvar[i] * FX_LOG2E_HALF_Q30, 30)); // logvar/2 in base 2, Q16
        const int32_t sigma = fx_exp2_q16(t);                                          // Q16
        z[i] = sat_s32((int64_t)mu[i] + rdbpot64((int64_t)sigma * noise[i], 16));
    }
}
