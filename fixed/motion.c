/* motion.c — integer recover_from_ric (the twin of ref/infer/motion.c, spec
 * humanml3d.md "recover_from_ric") and the de-normalisation of features.
 *
 * Formats: features and joints int32 Q16 (metres, radians per frame); the
 * per-frame steps (the yaw's phase, the inverse yaw rotation, the root step
 * and the joints row) are in fixed/motion_frame.h, shared with the editing
 * gradient (fixed/edit.c). */
#include <string.h>

#include "fixed_kernels.h"
#include "model.h"
#include "motion_frame.h"
#include "requant.h"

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
        if (t > 0) fx_ric_root_step(&a, &rx, &rz, f - n_feats); /* from f_{t-1} */
        fx_ric_joints_row(joints + (size_t)t * (size_t)J * 3u, f, a, rx, rz, J);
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
