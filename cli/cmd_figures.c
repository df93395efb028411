/* cmd_figures.c — `mola figures --out DIR [--model M] [--text "..." | --text-emb E.npy]
 * [--seed S] [--steps N] [--cfg S]`: the pictures doc/walkthrough.md shows,
 * drawn by the project itself.
 *
 *   DIR/noise_schedule.svg   alpha_bar_t, sqrt(alpha_bar_t), sqrt(1 - alpha_bar_t)
 *                            over t, the DDIM trailing timesteps marked (spec
 *                            "Noise schedule and sampler")
 *   DIR/edit_step_size.svg   the editing step size rho_t / s = 4 t (1000 - t) / 1000^2
 *   DIR/denoise_step_NN.svg  with a model that has a denoiser and a text: the
 *                            predicted clean latent z0|t of DDIM step NN, decoded
 *                            and drawn as a filmstrip (how a motion emerges)
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../ref/io.h"
#include "../ref/model.h"
#include "../ref/motion.h"
#include "../ref/plot.h"
#include "../ref/render.h"
#include "../ref/util.h"
#include "cli.h"

static int schedule_figures(const char *dir)
{
    static float t[MOLA_T_TRAIN], ab[MOLA_T_TRAIN], s_ab[MOLA_T_TRAIN], s_1m[MOLA_T_TRAIN], rho[MOLA_T_TRAIN];
    float tx[50], ty[50];
    int ts[50];
    char path[4200];
    mola_alpha_bar(ab);
    for (int i = 0; i < MOLA_T_TRAIN; i++) {
        t[i] = (float)i;
        s_ab[i] = sqrtf(ab[i]);
        s_1m[i] = sqrtf(1.0f - ab[i]);
        rho[i] = 4.0f * i * (MOLA_T_TRAIN - i) / (1000.0f * 1000.0f);
    }
    int n = mola_ddim_timesteps(50, ts);
    for (int i = 0; i < n; i++) tx[i] = (float)ts[i], ty[i] = ab[ts[i]];
    plot_series s[4] = {
        { "alpha_bar_t", t, ab, MOLA_T_TRAIN, NULL, 0 },
        { "sqrt(alpha_bar_t)  (signal)", t, s_ab, MOLA_T_TRAIN, NULL, 0 },
        { "sqrt(1 - alpha_bar_t)  (noise)", t, s_1m, MOLA_T_TRAIN, NULL, 0 },
        { "the 50 DDIM steps (trailing)", tx, ty, n, "#000", 2 },
    };
    plot_opts o = { "Scaled-linear noise schedule, 1000 steps", "timestep t", "", 0, 0, 999, 0, 1.02, 0, 0 };
    if (mola_path_join(path, sizeof path, dir, "noise_schedule.svg") || plot_svg(path, s, 4, &o)) return -1;
    plot_series r[1] = { { "rho_t / s", t, rho, MOLA_T_TRAIN, NULL, 0 } };
    plot_opts o2 = { "Editing step size of the release: rho_t = 4 s t (1000 - t) / 1000^2", "timestep t", "rho_t / s",
                     0, 0, 999, 0, 1.05, 0, 0 };
    if (mola_path_join(path, sizeof path, dir, "edit_step_size.svg") || plot_svg(path, r, 1, &o2)) return -1;
    return 0;
}

/* Run DDIM as mola_sample does, but decode the predicted z0 at a few steps. */
static int denoising_figures(const mola_model *m, const char *dir, const float *text, int steps, float s,
                             uint64_t seed)
{
    const mola_config *c = &m->cfg;
    const int L = mola_latent_frames(c, 0), T = L * mola_latent_factor(c), C = mola_motion_channels(c);
    const int J = c->n_joints;
    size_t n = (size_t)c->latent_dim * L;
    int *ts = mola_calloc((size_t)steps, sizeof(int));
    float *z = mola_calloc(n, sizeof(float)), *z0 = mola_calloc(n, sizeof(float)), *eps = mola_calloc(n, sizeof(float));
    float *motion = mola_calloc((size_t)T * C, sizeof(float)), *feats = mola_calloc((size_t)T * c->n_feats, sizeof(float));
    float *joints = mola_calloc((size_t)T * J * 3, sizeof(float));
    float alpha_bar[MOLA_T_TRAIN];
    mola_dit_ws ws = { 0 };
    int rc = -1;
    if (!ts || !z || !z0 || !eps || !motion || !feats || !joints) goto done;
    mola_ddim_timesteps(steps, ts);
    mola_alpha_bar(alpha_bar);
    mola_rng rng;
    mola_rng_seed(&rng, seed);
    mola_randn_fill(z, n, &rng);
    if (mola_dit_ws_alloc(&ws, c, 2, L)) goto done;
    /* the steps to show: first, about a fifth, half, four fifths, last */
    int show[5] = { 0, steps / 5, steps / 2, (4 * steps) / 5, steps - 1 };
    for (int i = 0; i < steps; i++) {
        int t = ts[i], prev = mola_ddim_prev(t, steps);
        if (mola_dit_guided(m, eps, z, &t, text, s, 1, L, &ws)) goto done;
        mola_ddim_step(z, z0, eps, alpha_bar[t], alpha_bar[prev >= 0 ? prev : 0], n);
        int k;
        for (k = 0; k < 5 && show[k] != i; k++) continue;
        if (k == 5) continue;
        if (mola_vae_decode(m, motion, z0, L, 1)) goto done;
        int len = mola_flag_length(c, motion, T);
        motion_denormalize(feats, motion, m->mean, m->std, len, C, c->n_feats);
        recover_from_ric(joints, feats, len, J, c->n_feats);
        char name[64], title[128], path[4200];
        snprintf(name, sizeof name, "denoise_step_%02d.svg", i + 1);
        snprintf(title, sizeof title, "DDIM step %d of %d (t = %d): the predicted clean motion z0|t, decoded", i + 1,
                 steps, t);
        render_opts ro = { 0, 0, title, NULL, 0, 0 };
        if (mola_path_join(path, sizeof path, dir, name) || render_svg(path, joints, len, J, &ro)) goto done;
    }
    rc = 0;
done:
    mola_dit_ws_free(&ws);
    free(ts); free(z); free(z0); free(eps); free(motion); free(feats); free(joints);
    return rc;
}

int cmd_figures(int argc, char **argv)
{
    const char *out = NULL, *model = NULL, *text = NULL, *text_emb = NULL;
    long seed = 0, steps = 50;
    double cfg = -1;
    cli_opt opts[] = {
        { "--out", OPT_STR, &out, 0, 0, 1 },
        { "--model", OPT_STR, &model, 0, 0, 0 },
        { "--text", OPT_STR, &text, 0, 0, 0 },
        { "--text-emb", OPT_STR, &text_emb, 0, 0, 0 },
        { "--seed", OPT_INT, &seed, 0, 2147483647, 0 },
        { "--steps", OPT_INT, &steps, 1, 1000, 0 },
        { "--cfg", OPT_FLOAT, &cfg, 0, 1000, 0 },
    };
    if (cli_parse(argc, argv, opts, 7)) return 2;
    if (text && text_emb) {
        mola_error("give --text or --text-emb, not both");
        return 2;
    }
    if (mola_mkdir_p(out) || schedule_figures(out)) return 2;
    if (!text && !text_emb) return 0;
    mola_model m;
    if (mola_model_load(&m, model ? model : cli_default_model(), 0)) return 2;
    int rc = 2;
    float *emb = NULL;
    if (!(m.parts & MOLA_PART_DENOISER)) {
        mola_error("%s: the model has no denoiser", m.path);
        goto done;
    }
    if (text_emb) {
        if (mola_read_text_emb(text_emb, &m.cfg, 1, &emb)) goto done;
    } else {
        emb = mola_calloc((size_t)m.cfg.dit_dim, sizeof(float));
        if (!emb || mola_text_encode(&m, emb, text)) goto done;
    }
    float s = cfg >= 0 ? (float)cfg : m.cfg.guidance_x10 / 10.0f;
    if (s == 0.0f) s = 1.0f;
    if (denoising_figures(&m, out, emb, (int)steps, s, (uint64_t)seed)) goto done;
    rc = 0;
done:
    free(emb);
    mola_model_free(&m);
    return rc;
}
