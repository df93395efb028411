/* motion_frame.h — the per-frame steps of integer recover_from_ric, shared by
 * the forward (fixed/motion.c fxq_recover_from_ric) and the editing loss and
 * its gradient (fixed/edit.c), so both compute the same integers from one
 * copy of the code.
 *
 * Formats (fixed/motion.c): features and joints int32 Q16 (metres, radians
 * per frame); the yaw a_t = sum_{s<t} f_s[0] in Q16 radians (saturating)
 * becomes a phase in turns (Q32, exact modulo 2^32) for fx_cos_q15 /
 * fx_sin_q15; the inverse yaw rotation
 *   x' = vx - 2cs vz - 2s^2 vx,   z' = vz + 2cs vx - 2s^2 vz
 * has 2cs and 2s^2 in Q30 and one RDBPOT per output (int64 products). */
#ifndef MOLA_FIXED_MOTION_FRAME_H
#define MOLA_FIXED_MOTION_FRAME_H

#include <stdint.h>

#include "fixed_kernels.h"
#include "requant.h"

/* 2^32 / (2 pi) rounded: Q16 radians -> Q32 turns is a * this / 2^16 */
#define FX_TURNS_PER_RAD_Q16 683565276LL

/* The yaw a (Q16 radians) as a phase in turns (Q32). */
static inline uint32_t fx_phase_of(int32_t a_q16)
{
    /* |a| * K < 2^31 * 2^30: exact in int64; the wrap to uint32 is modulo 2^32 (defined) */
    return (uint32_t)(uint64_t)rdbpot64((int64_t)a_q16 * FX_TURNS_PER_RAD_Q16, 16);
}

/* (vx, vz) Q16 rotated by the inverse yaw whose 2cs, 2s^2 are given in Q30. */
static inline void fx_yaw_inv_rot_q16(int32_t *ox, int32_t *oz, int64_t cs2, int64_t ss2, int32_t vx, int32_t vz)
{
    *ox = sat_s32((int64_t)vx - rdbpot64(cs2 * vz + ss2 * vx, 30));
    *oz = sat_s32((int64_t)vz + rdbpot64(cs2 * vx - ss2 * vz, 30));
}

/* One step of the root: the yaw a and the root x, z (Q16) of frame t from
 * those of frame t-1 and its features fp = f_{t-1}. */
static inline void fx_ric_root_step(int32_t *a, int32_t *rx, int32_t *rz, const int32_t *fp)
{
    *a = sat_add_s32(*a, fp[0]);
    const uint32_t ph = fx_phase_of(*a);
    const int64_t c = fx_cos_q15(ph), s = fx_sin_q15(ph);
    int32_t dx, dz;
    fx_yaw_inv_rot_q16(&dx, &dz, 2 * c * s, 2 * s * s, fp[1], fp[2]);
    *rx = sat_add_s32(*rx, dx);
    *rz = sat_add_s32(*rz, dz);
}

/* The joints row (J, 3) Q16 of a frame from its features f, its yaw a and its
 * root x, z: the root, then each joint's local position turned by the
 * inverse yaw and moved to the root. */
static inline void fx_ric_joints_row(int32_t *row, const int32_t *f, int32_t a, int32_t rx, int32_t rz, int J)
{
    const uint32_t ph = fx_phase_of(a);
    const int64_t c = fx_cos_q15(ph), s = fx_sin_q15(ph);
    const int64_t cs2 = 2 * c * s, ss2 = 2 * s * s; /* Q30 */
    row[0] = rx;
    row[1] = f[3];
    row[2] = rz;
    for (int j = 1; j < J; j++) {
        const int32_t *p = f + 4 + 3 * (j - 1);
        int32_t x, z;
        fx_yaw_inv_rot_q16(&x, &z, cs2, ss2, p[0], p[2]);
        row[3 * j + 0] = sat_add_s32(x, rx);
        row[3 * j + 1] = p[1];
        row[3 * j + 2] = sat_add_s32(z, rz);
    }
}

#endif
