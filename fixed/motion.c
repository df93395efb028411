/* motion.c — integer recover_from_ric (the twin of ref/infer/motion.c, spec
 * humanml3d.md "recover_from_ric") and the de-normalisation of features.
 *
 * Formats: features and joints int32 Q16 (metres, radians per frame); the
 * yaw a_t = sum_{s<t} f_s[0] accumulates in Q16 radians (saturating) and
 * becomes a phase in turns (Q32, exact modulo 2^32) for fx_cos_q15 /
 * fx_sin_q15; the inverse yaw rotation
 *   x' = vx - 2cs vz - 2s^2 vx,   z' = vz + 2cs vx - 2s^2 vz
 * has 2cs and 2s^2 in Q30 and one RDBPOT per output (int64 products). */
#include <string.h>

#include "fixed_kernels.h"
#include "model.h"
#include "requant.h"

/* 2^32 / (2 pi) rounded: Q16 radians -> Q32 turns is a * this / 2^16 */
#define FX_TURNS_PER_RAD_Q16 683565276LL

static uint32_t phase_of(int32_t a_q16)
{
    /* |a| * K < 2^31 * 2^30: exact in int64; the wrap to uint32 is modulo 2^32 (defined) */
    return (uint32_t)(uint64_t)rdbpot64((int64_t)a_q16 * FX_TURNS_PER_RAD_Q16, 16);
}

static void yaw_inv_rot_q16(int32_t *ox, int32_t *oz, int64_t cs2, int64_t ss2, int32_t vx, int32_t vz)
{
    *ox = sat_s32((int64_t)vx - rdbpot64(cs2 * vz + ss2 * vx, 30));
    *oz = sat_s32((int64_t)vz + rdbpot64(cs2 * vx - ss2 * vz, 30));
}

void fxq_recover_from_ric(int32_t *joints, const int32_t *feats, int T, int J, int n_feats)
{
    // joints (T, J, 3) Q16, feats (T, n_feats) Q16
    if (J < 2 || n_feats < 4 + 3 * (J - 1) || T < 1) {
        if (J > 0 && T > 0) memset(joints, 0, sizeof(int32_t) * (size_t)T * (size_t)J * 3u);
        return;
    }
    int32_t a = 0, rx = 0, rz = 0;
    for (int t = 0; t < T; t++) {
        const int32_t *f = feats + (size_t)t * (size_t)n_feats;
        if (t > 0) {
            const int32_t *fp = f - n_feats; /* f_{t-1} */
            a = sat_add_s32(a, fp[0]);
            const uint32_t ph = phase_of(a);
            const int64_t c = fx_cos_q15(ph), s = fx_sin_q15(ph);
            int32_t dx, dz;
            yaw_inv_rot_q16(&dx, &dz, 2 * c * s, 2 * s * s, fp[1], fp[2]);
            rx = sat_add_s32(rx, dx);
            rz = sat_add_s32(rz, dz);
        }
        const uint32_t ph = phase_of(a);
        const int64_t c = fx_cos_q15(ph), s = fx_sin_q15(ph);
        const int64_t cs2 = 2 * c * s, ss2 = 2 * s * s; /* Q30 */
        int32_t *row = joints + (size_t)t * (size_t)J * 3u;
        row[0] = rx;
        row[1] = f[3];
        row[2] = rz;
        for (int j = 1; j < J; j++) {
            const int32_t *p = f + 4 + 3 * (j - 1);
            int32_t x, z;
            yaw_inv_rot_q16(&x, &z, cs2, ss2, p[0], p[2]);
            row[3 * j + 0] = sat_add_s32(x, rx);
            row[3 * j + 1] = p[1];
            row[3 * j + 2] = sat_add_s32(z, rz);
        }
    }
}

void fxq_denormalize(int32_t *feats, const int32_t *norm, const fxq_model *m, int T, int C_in)
{
    const int F = m->cfg.n_feats;
    for (int t = 0; t < T; t++)
        for (int i = 0; i < F; i++) {
            const int64_t v = rdbpot64((int64_t)norm[(size_t)t * (size_t)C_in + (size_t)i] * m->std_q16[i], 16);
            feats[(size_t)t * (size_t)F + (size_t)i] = sat_s32(v + m->mean_q16[i]);
        }
}
