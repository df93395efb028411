/* edit_sample.c — the guided sampler of editing in integers (Algorithm 1 with
 * time travel; the twin of ref/infer/edit.c:mola_edit_sample; doc/model.md
 * "Editing"; doc/fixed-point.md "Editing in integers").
 *
 * Per DDIM step t -> t' (trailing spacing), repeated r_t times:
 *   eps  = fxq_dit_guided(z_t)                                      Q16
 *   z0   = (z_t - sqrt(1 - ab_t) eps) / sqrt(ab_t)                  ddim_step_q16
 *   z0  -= rho_t dL/dz0                                             fxq_edit_loss_grad, rho_t Q16
 *   z_t' = sqrt(ab_t') z0 + sqrt(1 - ab_t') eps                     axpby_q30
 *   if repeats remain: z_t = k z_t' + sqrt(1 - k^2) n,  k = sqrt(ab_t / ab_t')
 *        = sqrt(ab_t) / sqrt(ab_t') in Q30, n from mola_randn_q16 (Z L draws in
 *        C order, as the float sampler)
 * rho_t = 0 (edit scale 0) skips the loss and runs the one fused ddim_step_q16
 * of fxq_sample, so edit scale 0 with r = 1 is fxq_sample bit for bit.
 * Kept apart from fixed/edit.c so that the loss and gradient link without
 * the denoiser.  No allocation, no floating point, C99. */
#include <string.h>

#include "edit.h"
#include "fixed_kernels.h"
#include "model.h"
#include "requant.h"

static size_t up16(size_t n) { return (n + 15) / 16 * 16; }

/* [eps (Z, L)][z0 (Z, L)][grad / noise (Z, L)][timesteps (1000) int][work] with
 * work = max(the guided denoiser's arena, fxq_edit_grad_arena_size): the two
 * never run at the same time. */
size_t fxq_edit_arena_size(const fxq_model *m, int L, int N)
{
    const size_t g = fxq_edit_grad_arena_size(m, L, N);
    if (!g || !(m->parts & MOLA_PART_DENOISER)) return 0;
    const size_t d = fxq_dit_arena_size(m, L), n = up16(sizeof(int32_t) * (size_t)m->cfg.latent_dim * (size_t)L);
    return 3 * n + up16(MOLA_T_TRAIN * sizeof(int)) + (g > d ? g : d);
}

/* rho_t in Q16 (ref/infer/edit.c mola_edit_step_size): quadratic 4 s t (1000 - t) / 1000^2,
 * rounded half up (s >= 0), or the constant s (MOLA_STEP_* of arch/mola_arch.h). */
static int32_t step_size_q16(int mode, int32_t s_q16, int t)
{
    if (mode == MOLA_STEP_CONSTANT) return s_q16;
    const int64_t num = (int64_t)s_q16 * 4 * t * (MOLA_T_TRAIN - t); /* < 2^31 * 10^6 < 2^51 */
    return sat_s32((num + 500000) / 1000000);
}

int fxq_edit_sample(const fxq_model *m, int32_t *latent_q16, const int32_t *text_q16, int L,
                    const int32_t *control_q16, int N, int steps, int32_t cfg_q16, int32_t edit_scale_q16,
                    int step_mode, const int *repeats, mola_rng *rng, void *arena, size_t arena_bytes)
{
    if (!m || !latent_q16 || !control_q16 || !rng || !arena || ((uintptr_t)arena % 16) != 0) return -1;
    if (steps < 1 || steps > MOLA_T_TRAIN || edit_scale_q16 < 0) return -1;
    if (step_mode != MOLA_STEP_QUADRATIC && step_mode != MOLA_STEP_CONSTANT) return -1;
    const size_t need = fxq_edit_arena_size(m, L, N);
    if (!need || arena_bytes < need) return -1;
    if (repeats)
        for (int i = 0; i < steps; i++)
            if (repeats[i] < 1) return -1;
    const size_t n = (size_t)m->cfg.latent_dim * (size_t)L, nb = up16(sizeof(int32_t) * n);
    uint8_t *p = arena;
    int32_t *eps = (int32_t *)(void *)p;                // (Z, L) Q16
    int32_t *z0 = (int32_t *)(void *)(p + nb);          // (Z, L) Q16
    int32_t *grad = (int32_t *)(void *)(p + 2 * nb);    // (Z, L) Q16: dL/dz0, then the time-travel noise
    int *ts = (int *)(void *)(p + 3 * nb);              // (steps)
    void *work = p + 3 * nb + up16(MOLA_T_TRAIN * sizeof(int));
    const size_t work_bytes = arena_bytes - (size_t)((uint8_t *)work - p);
    if (mola_ddim_timesteps(steps, ts) != steps) return -1;
    if (cfg_q16 == 0) cfg_q16 = 65536; /* as fxq_sample / mola_sample: scale 0 disables guidance */
    for (int i = 0; i < steps; i++) {
        const int t = ts[i], prev = mola_ddim_prev_index(t, steps), r = repeats ? repeats[i] : 1;
        int32_t s_ab, c_eps, c_inv, a_prev, b_prev;
        fxq_schedule(m, t, &s_ab, &c_eps, &c_inv);
        fxq_schedule(m, prev, &a_prev, &b_prev, NULL); /* the last step: alpha_bar_0 */
        /* time travel t' -> t: k = sqrt(ab_t / ab_t') (Q30), sqrt(1 - k^2) (Q30) */
        int32_t keep = 1 << 30, fresh = 0;
        if (a_prev > 0) {
            int64_t k = (((int64_t)s_ab << 30) + a_prev / 2) / a_prev;
            if (k > ((int64_t)1 << 30)) k = (int64_t)1 << 30;
            keep = (int32_t)k;
            fresh = (int32_t)fx_isqrt64(((uint64_t)1 << 60) - (uint64_t)(k * k));
        }
        const int32_t rho = step_size_q16(step_mode, edit_scale_q16, t);
        for (int k = 0; k < r; k++) {
            if (fxq_dit_guided(m, eps, latent_q16, t, text_q16, cfg_q16, L, work, work_bytes)) return -1;
            if (rho == 0) {
                /* plain DDIM, the very call of fxq_sample */
                ddim_step_q16(NULL, latent_q16, latent_q16, eps, n, c_eps, c_inv, a_prev, b_prev);
            } else {
                ddim_step_q16(z0, NULL, latent_q16, eps, n, c_eps, c_inv, a_prev, b_prev);
                if (fxq_edit_loss_grad(m, grad, NULL, z0, control_q16, L, N, work, work_bytes)) return -1;
                for (size_t j = 0; j < n; j++) z0[j] = sat_s32((int64_t)z0[j] - rdbpot64((int64_t)rho * grad[j], 16));
                axpby_q30(latent_q16, a_prev, z0, b_prev, eps, n);
            }
            if (k + 1 < r) {
                for (size_t j = 0; j < n; j++) grad[j] = mola_randn_q16(rng);
                axpby_q30(latent_q16, keep, latent_q16, fresh, grad, n);
            }
        }
    }
    return 0;
}
