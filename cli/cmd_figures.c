/* cmd_figures.c — `mola figures --out DIR [--model M] [--text "..." | --text-emb E.npy]
 * [--seed S] [--steps N] [--cfg S]`: the pictures doc/walkthrough.md shows,
 * drawn by the project itself.
 *
 *   DIR/noise_schedule.svg   alpha_bar_t, sqrt(alpha_bar_t), sqrt(1 - alpha_bar_t)
 *                            over t, the DDIM trailing timesteps marked
 *                            (doc/model.md "Noise schedule and sampler")
 *   DIR/edit_step_size.svg   the editing step size rho_t / s = 4 t (1000 - t) / 1000^2
 *   DIR/denoise_step_NN.svg  with a model that has a denoiser and a text: the
 *                            predicted clean latent z0|t of DDIM step NN, decoded
 *                            and drawn as a filmstrip (how a motion emerges)
 *   DIR/loss_NAME.svg        with --loss A.tsv[,B.tsv...]: the loss curve of a
 *                            training log (--log of the train-* commands), column
 *                            --loss-column (default: the third, the main loss), every
 *                            iteration light and a 100-iteration moving mean dark,
 *                            log y; NAME is the log's file name without .tsv
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "io/io.h"
#include "infer/model.h"
#include "infer/motion.h"
#include "draw/plot.h"
#include "draw/render.h"
#include "io/util.h"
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
        int t = ts[i], prev = mola_ddim_prev_index(t, steps);
        if (mola_dit_guided(m, eps, z, &t, text, s, 1, L, &ws)) goto done;
        mola_ddim_step(z, z0, eps, alpha_bar[t], alpha_bar[prev], n);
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

/* One training log (a header line of column names, then one row of numbers
 * per iteration) -> DIR/loss_NAME.svg.  column: a header name, or NULL for
 * the third column (after iter and lr: the loss every train-* command logs
 * first). */
static int loss_figure(const char *dir, const char *log, const char *column)
{
    uint8_t *text = NULL;
    size_t size = 0;
    if (mola_read_file(log, (size_t)1 << 30, &text, &size)) return -1;
    char *line = (char *)text, *nl = strchr(line, '\n');
    int col = -1, rc = -1;
    float *x = NULL, *y = NULL, *mean = NULL;
    if (!nl) {
        mola_error("%s: no header line", log);
        goto done;
    }
    *nl = 0;
    {
        int k = 0;
        for (char *tok = strtok(line, "\t\r"); tok; tok = strtok(NULL, "\t\r"), k++)
            if (column ? strcmp(tok, column) == 0 : k == 2) col = k;
    }
    if (col < 0) {
        mola_error("%s: no column %s", log, column ? column : "3 (the loss)");
        goto done;
    }
    long cap = 1024, n = 0;
    x = malloc(cap * sizeof *x), y = malloc(cap * sizeof *y);
    if (!x || !y) goto oom;
    for (char *row = nl + 1; *row;) {
        char *end = strchr(row, '\n');
        if (end) *end = 0;
        char *p = row;
        double v = NAN, it = NAN;
        for (int k = 0; k <= col && p && *p; k++) {
            char *q;
            double d = strtod(p, &q);
            if (q == p) break;
            if (k == 0) it = d;
            if (k == col) v = d;
            p = strchr(q, '\t');
            if (p) p++;
        }
        if (isfinite(it) && isfinite(v)) {
            if (n == cap) {
                cap *= 2;
                float *nx = realloc(x, cap * sizeof *x), *ny = nx ? realloc(y, cap * sizeof *y) : NULL;
                if (nx) x = nx;
                if (!nx || !ny) goto oom;
                y = ny;
            }
            x[n] = (float)it, y[n] = (float)v, n++;
        }
        if (!end) break;
        row = end + 1;
    }
    if (n < 1) {
        mola_error("%s: no row with a number in column %d", log, col + 1);
        goto done;
    }
    mean = malloc(n * sizeof *mean);
    if (!mean) goto oom;
    double acc = 0;
    for (long i = 0; i < n; i++) {
        acc += y[i];
        if (i >= 100) acc -= y[i - 100];
        mean[i] = (float)(acc / (i < 100 ? i + 1 : 100));
    }
    char name[256], path[4200], title[512];
    const char *base = strrchr(log, '/');
    base = base ? base + 1 : log;
    snprintf(name, sizeof name, "%s", base);
    char *dot = strstr(name, ".tsv");
    if (dot) *dot = 0;
    snprintf(title, sizeof title, "%s: %s over %ld iterations", name, column ? column : "loss", n);
    plot_series s[2] = { { "every iteration", x, y, (int)n, "#c8d6e8", 0 },
                         { "mean of 100", x, mean, (int)n, "#1f4e8c", 0 } };
    plot_opts o = { title, "iteration", column ? column : "loss", 1, 0, 0, 0, 0, 0, 0 };
    char file[300];
    snprintf(file, sizeof file, "loss_%s.svg", name);
    if (mola_path_join(path, sizeof path, dir, file) || plot_svg(path, s, 2, &o)) goto done;
    rc = 0;
    goto done;
oom:
    mola_error("%s: out of memory", log);
done:
    free(text);
    free(x);
    free(y);
    free(mean);
    return rc;
}

int cmd_figures(int argc, char **argv)
{
    const char *out = NULL, *model = NULL, *text = NULL, *text_emb = NULL, *loss = NULL, *loss_col = NULL;
    long seed = 0, steps = 50;
    double cfg = -1;
    cli_opt opts[] = {
        { "--out", OPT_STR, &out, 0, 0, 1, NULL },
        { "--model", OPT_STR, &model, 0, 0, 0, NULL },
        { "--text", OPT_STR, &text, 0, 0, 0, NULL },
        { "--text-emb", OPT_STR, &text_emb, 0, 0, 0, NULL },
        { "--seed", OPT_INT, &seed, 0, 2147483647, 0, NULL },
        { "--steps", OPT_INT, &steps, 1, 1000, 0, NULL },
        { "--cfg", OPT_FLOAT, &cfg, 0, 1000, 0, NULL },
        { "--loss", OPT_STR, &loss, 0, 0, 0, NULL },
        { "--loss-column", OPT_STR, &loss_col, 0, 0, 0, NULL },
    };
    if (cli_parse(argc, argv, opts, 9) || cli_check_caption(text)) return 2;
    if (text && text_emb) {
        mola_error("give --text or --text-emb, not both");
        return 2;
    }
    if (cli_mkdir_out(out) || schedule_figures(out)) return 2;
    if (loss) { /* a comma-separated list of logs */
        char buf[8192];
        snprintf(buf, sizeof buf, "%s", loss);
        for (char *save = NULL, *lg = strtok_r(buf, ",", &save); lg; lg = strtok_r(NULL, ",", &save))
            if (loss_figure(out, lg, loss_col)) return 2;
    }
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
