/* cmd_edit.c — `mola edit --model M (--text "..." | --text-emb E.npy)
 * --control C.npy [--edit-scale s] [--repeats r] [--steps 50] [--cfg S]
 * [--seed S] [--init-noise Z.npy] [--step-size quadratic|constant]
 * [--length N] [--dist D] --out DIR` (issue 6, item 4; spec mola-v2.md "Editing").
 *
 * --control is a (N, J, 3) float32 .npy (metres, y up, zeros free: the
 * release's format) or a builder spec of ref/controls.h (path:zigzag,
 * path:circle, path:straight, path:FILE.npy, inbetween[:FILE.npy],
 * upper:FILE.npy; --length N frames, default 100 or the file's; --dist D
 * metres travelled, default 2.5).  The motion has N frames, the latent
 * (N + 4) // 4.  --edit-scale defaults to the release's 0.6 (0: plain
 * generation); --repeats is one number or a comma list with one entry per
 * step (time travel, Algorithm 1); --step-size the schedule of rho_t.
 * The seed drives the initial latent (unless --init-noise) and then the
 * time-travel noise, both from the shared generator.
 *
 * Writes DIR/latent.npy (Z, L), DIR/features.npy (N, n_feats),
 * DIR/joints.npy (N, J, 3) as generate, DIR/control.npy (N, J, 3) the
 * control used, DIR/control_error.json (the release's editing metrics) and
 * DIR/filmstrip.svg with the control targets drawn as crosses. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../ref/controls.h"
#include "../ref/edit.h"
#include "../ref/io.h"
#include "../ref/model.h"
#include "../ref/motion.h"
#include "../ref/render.h"
#include "../ref/synth.h"
#include "../ref/util.h"
#include "cli.h"

static int ends_with(const char *s, const char *suf)
{
    size_t a = strlen(s), b = strlen(suf);
    return a >= b && !strcmp(s + a - b, suf);
}

static int write_json(const char *path, const mola_control_error *e, const mola_edit_opts *o, int N, double loss,
                      double skate, double seconds)
{
    mola_out out;
    if (mola_out_open(&out, path)) return -1;
    fprintf(out.fp,
            "{\n  \"traj_fail_20cm\": %.9g,\n  \"traj_fail_50cm\": %.9g,\n  \"kps_fail_20cm\": %.9g,\n"
            "  \"kps_fail_50cm\": %.9g,\n  \"kps_mean_err\": %.9g,\n  \"constrained_entries\": %ld,\n"
            "  \"frames\": %d,\n  \"control_loss\": %.9g,\n  \"edit_scale\": %.9g,\n  \"step_size\": \"%s\",\n"
            "  \"steps\": %d,\n  \"cfg\": %.9g,\n  \"skate_ratio\": %.9g,\n  \"seconds\": %.6g\n}\n",
            e->traj_fail_20cm, e->traj_fail_50cm, e->kps_fail_20cm, e->kps_fail_50cm, e->kps_mean_err, e->n_entries,
            N, loss, o->edit_scale, o->step_mode == MOLA_STEP_CONSTANT ? "constant" : "quadratic", o->steps, o->cfg,
            skate, seconds);
    return mola_out_commit(&out);
}

int cmd_edit(int argc, char **argv)
{
    const char *model = NULL, *text_path = NULL, *text = NULL, *init_path = NULL, *dir = NULL;
    const char *control_arg = NULL, *repeats_arg = NULL, *step_arg = NULL;
    long steps = 50, seed = 0, length = 0;
    double cfg = -1, edit_scale = 0.6, dist = 2.5;
    cli_opt opts[] = {
        { "--model", OPT_STR, &model, 0, 0, 0 },
        { "--text-emb", OPT_STR, &text_path, 0, 0, 0 },
        { "--text", OPT_STR, &text, 0, 0, 0 },
        { "--control", OPT_STR, &control_arg, 0, 0, 1 },
        { "--edit-scale", OPT_FLOAT, &edit_scale, 0, 1e6, 0 },
        { "--repeats", OPT_STR, &repeats_arg, 0, 0, 0 },
        { "--steps", OPT_INT, &steps, 1, MOLA_T_TRAIN, 0 },
        { "--cfg", OPT_FLOAT, &cfg, 0, 1000, 0 },
        { "--seed", OPT_INT, &seed, 0, 9007199254740991.0, 0 },
        { "--init-noise", OPT_STR, &init_path, 0, 0, 0 },
        { "--step-size", OPT_STR, &step_arg, 0, 0, 0 },
        { "--length", OPT_INT, &length, 1, MOLA_MAX_MOTION_FRAMES, 0 },
        { "--dist", OPT_FLOAT, &dist, 0.01, 1000, 0 },
        { "--out", OPT_STR, &dir, 0, 0, 1 },
    };
    if (cli_parse(argc, argv, opts, (int)(sizeof opts / sizeof opts[0]))) return 2;
    if (!!text_path == !!text) {
        mola_error("give exactly one of --text-emb E.npy and --text \"...\"");
        return 2;
    }
    mola_edit_opts eo = { (int)steps, 0.0f, (float)edit_scale, MOLA_STEP_QUADRATIC, NULL };
    if (step_arg) {
        if (!strcmp(step_arg, "quadratic")) eo.step_mode = MOLA_STEP_QUADRATIC;
        else if (!strcmp(step_arg, "constant")) eo.step_mode = MOLA_STEP_CONSTANT;
        else {
            mola_error("--step-size: '%s', expected quadratic or constant", step_arg);
            return 2;
        }
    }
    int *repeats = mola_calloc((size_t)steps, sizeof(int));
    if (!repeats) return 2;
    for (long i = 0; i < steps; i++) repeats[i] = 1;
    if (repeats_arg && mola_parse_repeats(repeats, (int)steps, repeats_arg, "--repeats")) {
        free(repeats);
        return 2;
    }
    eo.repeats = repeats;
    if (!model) model = cli_default_model();
    mola_model m;
    if (mola_model_load(&m, model, 0)) {
        free(repeats);
        return 2;
    }
    int rc = 2, written = 0;
    tensor ct = { 0 }, z0t = { 0 };
    float *control = NULL, *emb = NULL, *latent = NULL, *motion = NULL, *feats = NULL, *tmp = NULL, *joints = NULL;
    char paths[6][4200];
    const mola_config *c = &m.cfg;
    double t0 = mola_now();
    if (text && !m.has_text_encoder) {
        mola_error("--text: %s has no built-in text encoder (add one with mola train-text); give --text-emb E.npy, a "
                   "%d-float text embedding (CLIP ViT-B/32 encode_text for the official model)",
                   model, c->dit_dim);
        goto done;
    }
    if (!(m.parts & MOLA_PART_DENOISER)) {
        mola_error("%s: the model has no denoiser (no denoiser.* tensors)", model);
        goto done;
    }
    const int J = c->n_joints, NF = c->n_feats, Z = c->latent_dim, C = mola_motion_channels(c);
    /* the control: a file in the release's format, or a builder spec */
    int N = 0;
    int is_spec = !ends_with(control_arg, ".npy") || !strncmp(control_arg, "path:", 5) ||
                  !strncmp(control_arg, "inbetween", 9) || !strncmp(control_arg, "upper:", 6);
    if (is_spec) {
        N = (int)length;
        if (ctrl_build(&control, &N, J, control_arg, dist)) goto done;
        if (N < c->min_frames || N > c->max_frames) {
            mola_error("--control: %d frames, out of the model's range [%d, %d]", N, c->min_frames, c->max_frames);
            goto done;
        }
        if (ctrl_count(control, N, J) == 0) {
            mola_error("--control: %s constrains no joint", control_arg);
            goto done;
        }
    } else {
        if (length) {
            mola_error("--length: only for builder controls; a control file sets the length");
            goto done;
        }
        if (ctrl_read(control_arg, &ct, J, c->min_frames, c->max_frames)) goto done;
        N = (int)ct.shape[0];
        control = ct.data;
    }
    const int L = mola_latent_frames(c, N), T = L * mola_latent_factor(c);
    if (text) { /* the built-in text encoder (ref/textenc.h), as generate */
        emb = mola_calloc((size_t)c->dit_dim, sizeof(float));
        if (!emb || mola_text_encode(&m, emb, text)) goto done;
    } else if (mola_read_text_emb(text_path, c, 1, &emb)) {
        goto done;
    }
    latent = mola_calloc((size_t)Z * L, sizeof(float));
    motion = mola_calloc((size_t)T * C, sizeof(float));
    feats = mola_calloc((size_t)N * NF, sizeof(float));
    tmp = mola_calloc((size_t)N * NF, sizeof(float));
    joints = mola_calloc((size_t)N * J * 3, sizeof(float));
    if (!latent || !motion || !feats || !tmp || !joints) goto done;
    mola_rng rng;
    mola_rng_seed(&rng, (uint64_t)seed);
    if (init_path) {
        int64_t zi[2] = { Z, L }, zf[2];
        int Bn = 0;
        char what[64];
        snprintf(what, sizeof what, "(%d, %d) for %d frames", Z, L, N);
        if (mola_read_batched(init_path, &z0t, 2, zi, NULL, what, &Bn, zf)) goto done;
        if (Bn > 1) {
            mola_error("%s: batch %d, editing takes one initial latent", init_path, Bn);
            goto done;
        }
        memcpy(latent, z0t.data, sizeof(float) * Z * L);
    } else {
        mola_randn_fill(latent, (size_t)Z * L, &rng);
    }
    eo.cfg = cfg >= 0 ? (float)cfg : (float)(c->guidance_x10 / 10.0);
    if (mola_edit_sample(&m, latent, emb, L, control, N, &eo, &rng, NULL)) goto done;
    /* as generate: decode with the flag through the sigmoid, cut to N */
    if (mola_vae_decode(&m, motion, latent, L, 1)) goto done;
    for (int t = 0; t < N; t++) memcpy(feats + (size_t)t * NF, motion + (size_t)t * C, sizeof(float) * NF);
    motion_denormalize(tmp, feats, m.mean, m.std, N, NF, NF);
    recover_from_ric(joints, tmp, N, J, NF);
    mola_control_error ce;
    mola_control_errors(&ce, joints, control, N, J);
    double loss = 0.0;
    {
        mola_edit_ws ws;
        if (mola_edit_ws_init(&ws, &m, L, N)) goto done;
        mola_edit_loss_grad(&ws, &m, NULL, &loss, latent, control);
        mola_edit_ws_free(&ws);
    }
    /* foot skating of the result (synth.h's count; T2M joints only, else -1) */
    double skate = -1.0;
    if (J == 22 && N >= 2) {
        long sk = 0, pairs = 0;
        synth_foot_skate(joints, N, &sk, &pairs);
        skate = pairs ? (double)sk / (double)pairs : 0.0;
    }
    double seconds = mola_now() - t0;
    if (mola_mkdir_p(dir)) goto done;
    const char *names[6] = { "latent.npy", "features.npy", "joints.npy", "control.npy", "control_error.json",
                             "filmstrip.svg" };
    for (int i = 0; i < 6; i++)
        if (mola_path_join(paths[i], sizeof paths[i], dir, names[i])) goto done;
    int64_t ls[2] = { Z, L }, fs[2] = { N, NF }, js[3] = { N, J, 3 };
    if (npy_write_f32(paths[0], latent, 2, ls)) goto done;
    written = 1;
    if (npy_write_f32(paths[1], feats, 2, fs)) goto done;
    written = 2;
    if (npy_write_f32(paths[2], joints, 3, js)) goto done;
    written = 3;
    if (npy_write_f32(paths[3], control, 3, js)) goto done;
    written = 4;
    if (write_json(paths[4], &ce, &eo, N, loss, skate, seconds)) goto done;
    written = 5;
    render_opts ro = { 0 };
    char title[160];
    snprintf(title, sizeof title, "mola edit: kps_mean_err %.3f m, edit-scale %g", ce.kps_mean_err,
             (double)eo.edit_scale);
    ro.title = title;
    ro.control = control;
    ro.n_control = N;
    if (render_svg(paths[5], joints, N, J, &ro)) goto done;
    written = 0;
    rc = 0;
done:
    for (int i = 0; i < written; i++) remove(paths[i]);
    if (control != ct.data) free(control);
    tensor_free(&ct);
    tensor_free(&z0t);
    free(emb);
    free(latent);
    free(motion);
    free(feats);
    free(tmp);
    free(joints);
    free(repeats);
    mola_model_free(&m);
    return rc;
}
