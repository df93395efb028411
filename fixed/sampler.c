/* sampler.c — the integer noise schedule, guided DDIM and generation (the
 * integer twin of ref/infer/sampler.c;
 * doc/model.md "Noise schedule and sampler", "Classifier-free guidance").
 *
 * Latents and eps are int32 Q16 throughout; the schedule comes from the
 * model's tables (sqrt(alpha_bar) Q30, sqrt(1 - alpha_bar) Q30,
 * 1/sqrt(alpha_bar) Q26, computed by the quantiser from ref/infer/sampler.c
 * mola_alpha_bar); the timesteps are arch's mola_ddim_timesteps (trailing
 * spacing) and the initial noise is the shared generator's mola_randn_q16,
 * the very numbers ref/infer/sampler.c mola_randn_fill turns into floats, so a
 * float and an integer run with one seed start from the same latent.
 * No allocation, no floating point, C99.
 */
#include <string.h>

#include "fixed_kernels.h"
#include "model.h"

void fxq_schedule(const fxq_model *m, int t, int32_t *sqrt_ab_q30, int32_t *sqrt_1mab_q30, int32_t *inv_sqrt_ab_q26)
{
    if (t < 0) t = 0; /* a range guard: the samplers pass mola_ddim_prev_index, the alpha_bar_0 rule of arch/ */
    if (t >= MOLA_T_TRAIN) t = MOLA_T_TRAIN - 1;
    if (sqrt_ab_q30) *sqrt_ab_q30 = m->dit.sqrt_ab_q30[t];
    if (sqrt_1mab_q30) *sqrt_1mab_q30 = m->dit.sqrt_1mab_q30[t];
    if (inv_sqrt_ab_q26) *inv_sqrt_ab_q26 = m->dit.inv_sqrt_ab_q26[t];
}

static size_t up16(size_t n) { return (n + 15) / 16 * 16; }

/* arena of fxq_sample: [the guided denoiser's][eps (Z, L) int32][timesteps (1000) int] */
size_t fxq_sample_arena_size(const fxq_model *m, int L)
{
    return fxq_dit_arena_size(m, L) + up16((size_t)m->cfg.latent_dim * (size_t)L * sizeof(int32_t)) +
           up16(MOLA_T_TRAIN * sizeof(int));
}

int fxq_sample(const fxq_model *m, int32_t *latent_q16, const int32_t *text_q16, int L, int steps, int32_t cfg_q16_,
               void *arena, size_t arena_bytes)
{
    if (!(m->parts & MOLA_PART_DENOISER) || L < 1 || L > 4095 || steps < 1 || steps > MOLA_T_TRAIN) return -1;
    if (!arena || ((uintptr_t)arena % 16) != 0 || arena_bytes < fxq_sample_arena_size(m, L)) return -1;
    const size_t n = (size_t)m->cfg.latent_dim * (size_t)L, dit = fxq_dit_arena_size(m, L);
    int32_t *eps = (int32_t *)(void *)((uint8_t *)arena + dit);                    // (Z, L) Q16
    int *ts = (int *)(void *)((uint8_t *)arena + dit + up16(n * sizeof(int32_t))); // (steps)
    if (mola_ddim_timesteps(steps, ts) != steps) return -1;
    if (cfg_q16_ == 0) cfg_q16_ = 65536; /* the official sampler: scale 0 disables guidance */
    for (int i = 0; i < steps; i++) {
        const int t = ts[i], prev = mola_ddim_prev_index(t, steps);
        if (fxq_dit_guided(m, eps, latent_q16, t, text_q16, cfg_q16_, L, arena, dit)) return -1;
        int32_t c_eps, c_inv, a_prev, b_prev;
        fxq_schedule(m, t, NULL, &c_eps, &c_inv);
        fxq_schedule(m, prev, &a_prev, &b_prev, NULL); /* the last step: alpha_bar_0 */
        /* DDIM, eta 0: x0 = (z - sqrt(1-ab) eps) / sqrt(ab); z' = sqrt(ab') x0 + sqrt(1-ab') eps */
        ddim_step_q16(NULL, latent_q16, latent_q16, eps, n, c_eps, c_inv, a_prev, b_prev);
    }
    return 0;
}

size_t fxq_generate_arena_size(const fxq_model *m, int L)
{
    size_t s = fxq_sample_arena_size(m, L), d = fxq_decode_arena_size(m, L);
    return s > d ? s : d;
}

int fxq_generate(const fxq_model *m, int16_t *motion, int32_t *latent_q16, const int32_t *text_q16, int L, int steps,
                 int32_t cfg_q16_, uint64_t seed, const int32_t *init_q16, void *arena, size_t arena_bytes)
{
    const size_t n = (size_t)m->cfg.latent_dim * (size_t)(L > 0 ? L : 0);
    if (L < 1 || L > 4095 || arena_bytes < fxq_generate_arena_size(m, L)) return -1;
    /* the initial latent: given, or N(0, I) from the shared generator (ref/infer/sampler.c mola_generate) */
    if (init_q16) {
        memmove(latent_q16, init_q16, n * sizeof(int32_t));
    } else {
        mola_rng rng;
        mola_rng_seed(&rng, seed);
        for (size_t i = 0; i < n; i++) latent_q16[i] = mola_randn_q16(&rng);
    }
    if (fxq_sample(m, latent_q16, text_q16, L, steps, cfg_q16_, arena, arena_bytes)) return -1;
    return fxq_vae_decode(m, motion, latent_q16, L, arena, arena_bytes);
}
