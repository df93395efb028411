/* cmd_edit.c — `mola edit --model M (--text "..." [--clip C] | --text-emb E.npy)
 * --control C.npy [--edit-scale s] [--repeats r] [--steps 50] [--cfg S]
 * [--seed S] [--init-noise Z.npy] [--step-size quadratic|constant]
 * [--length N] [--dist D] --out DIR` (doc/model.md "Editing").
 *
 * --control is a (N, J, 3) float32 .npy (metres, y up, zeros free: the
 * release's format) or a builder spec of ref/data/controls.h (path:zigzag,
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
 * DIR/filmstrip.svg with the control targets drawn as crosses.
 *
 * A .q8 --model (by magic) runs the integer engine: fixed/edit_sample.c
 * (Algorithm 1 in integers) and the integer decoder / recover_from_ric; the
 * text embedding (--text-emb, required: a .q8 carries no text encoder), the
 * control, the edit scale and --init-noise are rounded to Q16 at the
 * boundary (a non-zero control coordinate stays non-zero), the initial noise
 * is the shared generator's mola_randn_q16 (the numbers the float path
 * divides by 65536), and the outputs are dequantised to float32.
 * --raw-out DIR (only with a .q8) also writes the integer tensors:
 * DIR/latent_q16.npy (Z, L) int32, DIR/motion_s16.npy (4L, C) int16 (the
 * decoder's per-channel s16 output) and DIR/joints_q16.npy (N, J, 3) int32. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <math.h>

#include "../fixed/model.h"
#include "data/controls.h"
#include "infer/edit.h"
#include "io/io.h"
#include "infer/model.h"
#include "infer/motion.h"
#include "../quant/quantize.h"
#include "draw/render.h"
#include "data/synth.h"
#include "io/util.h"
#include "cli.h"

static int ends_with(const char *s, const char *suf)
{
    size_t a = strlen(s), b = strlen(suf);
    return a >= b && !strcmp(s + a - b, suf);
}

/* The filmstrip's title: what the motion was asked to do (the caption, or the
 * embedding file), then the control error and the edit scale. */
static void edit_title(char *out, size_t n, const char *text, const char *text_path, const char *engine,
                       double kps_mean_err, double edit_scale)
{
    if (text)
        snprintf(out, n, "\"%.240s\" (mola edit%s: edit-scale %g, kps_mean_err %.3f m)", text, engine, edit_scale,
                 kps_mean_err);
    else
        snprintf(out, n, "%.240s (mola edit%s: edit-scale %g, kps_mean_err %.3f m)", text_path, engine, edit_scale,
                 kps_mean_err);
}

static int write_json(const char *path, const mola_control_error *e, const mola_edit_opts *o, int N, double loss,
                      double skate, double seconds, size_t arena_bytes)
{
    mola_out out;
    if (mola_out_open(&out, path)) return -1;
    fprintf(out.fp,
            "{\n  \"traj_fail_20cm\": %.9g,\n  \"traj_fail_50cm\": %.9g,\n  \"kps_fail_20cm\": %.9g,\n"
            "  \"kps_fail_50cm\": %.9g,\n  \"kps_mean_err\": %.9g,\n  \"constrained_entries\": %ld,\n"
            "  \"frames\": %d,\n  \"control_loss\": %.9g,\n  \"edit_scale\": %.9g,\n  \"step_size\": \"%s\",\n"
            "  \"steps\": %d,\n  \"cfg\": %.9g,\n  \"skate_ratio\": %.9g,\n  \"seconds\": %.6g,\n"
            "  \"engine\": \"%s\",\n  \"arena_bytes\": %zu\n}\n",
            e->traj_fail_20cm, e->traj_fail_50cm, e->kps_fail_20cm, e->kps_fail_50cm, e->kps_mean_err, e->n_entries,
            N, loss, o->edit_scale, o->step_mode == MOLA_STEP_CONSTANT ? "constant" : "quadratic", o->steps, o->cfg,
            skate, seconds, arena_bytes ? "int8" : "float", arena_bytes);
    return mola_out_commit(&out);
}

/* Everything the two engines share from the command line. */
typedef struct {
    const char *model, *text_path, *text, *init_path, *dir, *control_arg, *raw_out;
    long seed, length;
    double cfg, dist;
    const char *clip; /* --clip: CLIP encodes --text (ref/text/clip.h) */
} edit_args;

/* The control of the command line: a builder spec or a file (N frames within
 * the model's range, at least one constrained joint).  *control is ct->data
 * for a file, else newly allocated. */
static int load_control(const mola_config *c, const edit_args *a, float **control, int *N, tensor *ct)
{
    const int J = c->n_joints;
    const char *arg = a->control_arg;
    int is_spec = !ends_with(arg, ".npy") || !strncmp(arg, "path:", 5) || !strncmp(arg, "inbetween", 9) ||
                  !strncmp(arg, "upper:", 6);
    if (is_spec) {
        if (a->length == 0) {
            mola_error("--length: 0 frames, out of the model's range [%d, %d]", c->min_frames, c->max_frames);
            return -1;
        }
        *N = a->length < 0 ? 0 : (int)a->length; /* 0: the builder's default */
        if (ctrl_build(control, N, J, arg, a->dist)) return -1;
        if (*N < c->min_frames || *N > c->max_frames) {
            mola_error("--control: %d frames, out of the model's range [%d, %d]", *N, c->min_frames, c->max_frames);
            return -1;
        }
        if (ctrl_count(*control, *N, J) == 0) {
            mola_error("--control: %s constrains no joint", arg);
            return -1;
        }
        return 0;
    }
    if (a->length >= 0) {
        mola_error("--length: only for builder controls; a control file sets the length");
        return -1;
    }
    if (ctrl_read(arg, ct, J, c->min_frames, c->max_frames)) return -1;
    *N = (int)ct->shape[0];
    *control = ct->data;
    return 0;
}

/* The s16 decoder output of channel ch as a float (q * scale[ch]) and as Q16
 * (round(q * scale * 2^16), ties away from zero: fixed/edit.c's rule). */
static float out_real(const fxq_model *q, int16_t v, int ch)
{
    return (float)(v * mola_q8_scale(q->dec_out.scale_m[ch], q->dec_out.scale_e[ch]));
}
static int32_t out_q16(const fxq_model *q, int16_t v, int ch)
{
    const int64_t p = (int64_t)v * q->dec_out.scale_m[ch];
    const int sh = 15 - q->dec_out.scale_e[ch];
    if (sh <= 0) return (int32_t)(p * ((int64_t)1 << (sh < -30 ? 30 : -sh)));
    if (sh >= 63) return 0;
    const int64_t half = (int64_t)1 << (sh - 1), mag = (p < 0 ? -p : p);
    const int64_t r = (mag + half) >> sh; /* ties away from zero on the magnitude */
    return (int32_t)(p < 0 ? -r : r);
}

/* The integer engine: a .q8 model. */
static int edit_q8(const edit_args *a, mola_edit_opts *eo)
{
    fxq_model q;
    uint8_t *qbuf = NULL;
    if (mola_q8_load(a->model, &q, &qbuf)) return 2;
    int rc = 2, written = 0;
    tensor ct = { 0 }, z0t = { 0 };
    float *control = NULL, *emb = NULL, *latent = NULL, *feats = NULL, *joints = NULL;
    int32_t *zq = NULL, *tq = NULL, *cq = NULL, *nq = NULL, *fq = NULL, *jq = NULL;
    int16_t *mq = NULL;
    void *arena = NULL;
    char paths[6][4200], raw[3][4200];
    const mola_config *c = &q.cfg;
    double t0 = mola_now();
    if (!(q.parts & MOLA_PART_DENOISER)) {
        mola_error("%s: the .q8 model has no denoiser (quantise a model with one)", a->model);
        goto done;
    }
    const int J = c->n_joints, NF = c->n_feats, Z = c->latent_dim, C = mola_motion_channels(c);
    int N = 0;
    if (load_control(c, a, &control, &N, &ct)) goto done;
    const int L = mola_latent_frames(c, N), T = L * mola_latent_factor(c);
    if (a->clip ? cli_clip_embed(a->clip, a->text, c->dit_dim, &emb, NULL, NULL)
        : a->text ? mola_q8_text_embed_f(&q, a->model, a->text, &emb) /* the integer text encoder */
                  : mola_read_text_emb(a->text_path, c, 1, &emb))
        goto done;
    const size_t nz = (size_t)Z * L, nc = (size_t)N * J * 3;
    size_t asz = fxq_edit_arena_size(&q, L, N), dsz = fxq_decode_arena_size(&q, L);
    if (!asz) {
        mola_error("--control: %d frames do not fit the integer editor of %s", N, a->model);
        goto done;
    }
    const size_t arena_bytes = asz > dsz ? asz : dsz;
    latent = mola_calloc(nz, sizeof(float));
    feats = mola_calloc((size_t)N * NF, sizeof(float));
    joints = mola_calloc(nc, sizeof(float));
    zq = mola_calloc(nz, sizeof(int32_t));
    tq = mola_calloc((size_t)c->dit_dim, sizeof(int32_t));
    cq = mola_calloc(nc, sizeof(int32_t));
    nq = mola_calloc((size_t)N * NF, sizeof(int32_t));
    fq = mola_calloc((size_t)N * NF, sizeof(int32_t));
    jq = mola_calloc(nc, sizeof(int32_t));
    mq = mola_calloc((size_t)T * C, sizeof(int16_t));
    arena = aligned_alloc(16, (arena_bytes + 15) / 16 * 16);
    if (!latent || !feats || !joints || !zq || !tq || !cq || !nq || !fq || !jq || !mq || !arena) {
        mola_error("out of memory");
        goto done;
    }
    /* the float boundary: Q16 inputs */
    for (int i = 0; i < c->dit_dim; i++) tq[i] = mola_q16_of(emb[i]);
    for (size_t i = 0; i < nc; i++) {
        cq[i] = mola_q16_of(control[i]);
        if (control[i] != 0.0f && cq[i] == 0) cq[i] = control[i] > 0 ? 1 : -1; /* stays constrained */
    }
    mola_rng rng;
    mola_rng_seed(&rng, (uint64_t)a->seed);
    if (a->init_path) {
        int64_t zi[2] = { Z, L }, zf[2];
        int Bn = 0;
        char what[64];
        snprintf(what, sizeof what, "(%d, %d) for %d frames", Z, L, N);
        if (mola_read_batched(a->init_path, &z0t, 2, zi, NULL, what, &Bn, zf)) goto done;
        if (Bn > 1) {
            mola_error("%s: batch %d, editing takes one initial latent", a->init_path, Bn);
            goto done;
        }
        for (size_t i = 0; i < nz; i++) zq[i] = mola_q16_of(((const float *)z0t.data)[i]);
    } else {
        for (size_t i = 0; i < nz; i++) zq[i] = mola_randn_q16(&rng); /* = mola_randn_fill * 65536 */
    }
    eo->cfg = a->cfg >= 0 ? (float)a->cfg : (float)(c->guidance_x10 / 10.0);
    if (eo->edit_scale >= 32768.0f) {
        mola_error("--edit-scale: %g is beyond the integer engine's Q16 range (below 32768)", (double)eo->edit_scale);
        goto done;
    }
    const int32_t cfg_q16 = mola_q16_of(eo->cfg), scale_q16 = mola_q16_of(eo->edit_scale);
    if (fxq_edit_sample(&q, zq, tq, L, cq, N, eo->steps, cfg_q16, scale_q16, eo->step_mode, eo->repeats, &rng, arena,
                        arena_bytes)) {
        mola_error("%s: the integer editor rejected the sizes (%d frames, %d steps)", a->model, N, eo->steps);
        goto done;
    }
    int64_t loss_q16 = 0;
    if (fxq_edit_loss_grad(&q, NULL, &loss_q16, zq, cq, L, N, arena, arena_bytes) ||
        fxq_vae_decode(&q, mq, zq, L, arena, arena_bytes)) {
        mola_error("%s: the integer decoder rejected the sizes", a->model);
        goto done;
    }
    /* as generate: the first N frames; joints through the integer recover_from_ric */
    for (int t = 0; t < N; t++)
        for (int ch = 0; ch < NF; ch++) {
            const int16_t v = mq[(size_t)t * C + ch];
            feats[(size_t)t * NF + ch] = out_real(&q, v, ch);
            nq[(size_t)t * NF + ch] = out_q16(&q, v, ch);
        }
    fxq_denormalize(fq, nq, &q, N, NF);
    fxq_recover_from_ric(jq, fq, N, J, NF);
    for (size_t i = 0; i < nz; i++) latent[i] = (float)(zq[i] / 65536.0);
    for (size_t i = 0; i < nc; i++) joints[i] = (float)(jq[i] / 65536.0);
    mola_control_error ce;
    mola_control_errors(&ce, joints, control, N, J);
    double skate = -1.0;
    if (J == 22 && N >= 2) {
        long sk = 0, pairs = 0;
        synth_foot_skate(joints, N, &sk, &pairs);
        skate = pairs ? (double)sk / (double)pairs : 0.0;
    }
    double seconds = mola_now() - t0;
    if (cli_mkdir_out(a->dir)) goto done;
    const char *names[6] = { "latent.npy", "features.npy", "joints.npy", "control.npy", "control_error.json",
                             "filmstrip.svg" };
    const char *rnames[3] = { "latent_q16.npy", "motion_s16.npy", "joints_q16.npy" };
    for (int i = 0; i < 6; i++)
        if (mola_path_join(paths[i], sizeof paths[i], a->dir, names[i])) goto done;
    if (a->raw_out) {
        if (cli_mkdir_out(a->raw_out)) goto done;
        for (int i = 0; i < 3; i++)
            if (mola_path_join(raw[i], sizeof raw[i], a->raw_out, rnames[i])) goto done;
    }
    int64_t ls[2] = { Z, L }, fs[2] = { N, NF }, js[3] = { N, J, 3 }, ms[2] = { T, C };
    if (npy_write_f32(paths[0], latent, 2, ls)) goto done;
    written = 1;
    if (npy_write_f32(paths[1], feats, 2, fs)) goto done;
    written = 2;
    if (npy_write_f32(paths[2], joints, 3, js)) goto done;
    written = 3;
    if (npy_write_f32(paths[3], control, 3, js)) goto done;
    written = 4;
    if (write_json(paths[4], &ce, eo, N, loss_q16 / 65536.0, skate, seconds, arena_bytes)) goto done;
    written = 5;
    render_opts ro = { 0 };
    char title[400];
    edit_title(title, sizeof title, a->text, a->text_path, " (int8)", ce.kps_mean_err, eo->edit_scale);
    ro.title = title;
    ro.control = control;
    ro.n_control = N;
    if (render_svg(paths[5], joints, N, J, &ro)) goto done;
    written = 6;
    if (a->raw_out) {
        if (npy_write(raw[0], NPY_I32, zq, 2, ls)) goto done;
        written = 7;
        if (npy_write(raw[1], NPY_I16, mq, 2, ms)) goto done;
        written = 8;
        if (npy_write(raw[2], NPY_I32, jq, 3, js)) goto done;
    }
    written = 0;
    rc = 0;
done:
    for (int i = 0; i < written && i < 6; i++) remove(paths[i]);
    for (int i = 6; i < written; i++) remove(raw[i - 6]);
    if (control != ct.data) free(control);
    tensor_free(&ct);
    tensor_free(&z0t);
    free(emb), free(latent), free(feats), free(joints);
    free(zq), free(tq), free(cq), free(nq), free(fq), free(jq), free(mq);
    free(arena);
    free(qbuf);
    return rc;
}

int cmd_edit(int argc, char **argv)
{
    const char *model = NULL, *text_path = NULL, *text = NULL, *init_path = NULL, *dir = NULL;
    const char *control_arg = NULL, *repeats_arg = NULL, *step_arg = NULL, *raw_out = NULL, *clip = NULL;
    long steps = 50, seed = 0, length = -1; /* -1: not given */
    double cfg = -1, edit_scale = 0.6, dist = 2.5;
    cli_opt opts[] = {
        { "--model", OPT_STR, &model, 0, 0, 0, NULL },
        { "--text-emb", OPT_STR, &text_path, 0, 0, 0, NULL },
        { "--text", OPT_STR, &text, 0, 0, 0, NULL },
        { "--control", OPT_STR, &control_arg, 0, 0, 1, NULL },
        { "--edit-scale", OPT_FLOAT, &edit_scale, 0, 1e6, 0, NULL },
        { "--repeats", OPT_STR, &repeats_arg, 0, 0, 0, NULL },
        { "--steps", OPT_INT, &steps, 1, MOLA_T_TRAIN, 0, NULL },
        { "--cfg", OPT_FLOAT, &cfg, 0, 1000, 0, NULL },
        { "--seed", OPT_INT, &seed, 0, 9007199254740991.0, 0, NULL },
        { "--init-noise", OPT_STR, &init_path, 0, 0, 0, NULL },
        { "--step-size", OPT_STR, &step_arg, 0, 0, 0, NULL },
        { "--length", OPT_INT, &length, 0, MOLA_MAX_MOTION_FRAMES, 0,
          "frames of a builder control, within the model's [min_frames, max_frames] (mola info; [10, 200] bundled); -1: 100" },
        { "--dist", OPT_FLOAT, &dist, 0.01, 1000, 0, NULL },
        { "--out", OPT_STR, &dir, 0, 0, 1, NULL },
        { "--raw-out", OPT_STR, &raw_out, 0, 0, 0, NULL },
        { "--clip", OPT_STR, &clip, 0, 0, 0, NULL },
    };
    if (cli_parse(argc, argv, opts, (int)(sizeof opts / sizeof opts[0])) || cli_check_caption(text)) return 2;
    if (!!text_path == !!text) {
        mola_error("give exactly one of --text-emb E.npy and --text \"...\"");
        return 2;
    }
    if (clip && !text) {
        mola_error("--clip: give the caption with --text \"...\" (the CLIP embedding replaces --text-emb)");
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
    if (mola_is_q8(model)) {
        edit_args ea = { model, text_path, text, init_path, dir, control_arg, raw_out, seed, length, cfg, dist, clip };
        int r = edit_q8(&ea, &eo);
        free(repeats);
        return r;
    }
    if (raw_out) {
        mola_error("--raw-out needs a .q8 model");
        free(repeats);
        return 2;
    }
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
    if (text && !clip && !m.has_text_encoder) {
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
    {
        edit_args ea = { model, text_path, text, init_path, dir, control_arg, NULL, seed, length, cfg, dist, clip };
        if (load_control(c, &ea, &control, &N, &ct)) goto done;
    }
    const int L = mola_latent_frames(c, N), T = L * mola_latent_factor(c);
    if (clip) { /* CLIP ViT-B/32 (ref/text/clip.h), the official model's conditioning */
        if (cli_clip_embed(clip, text, c->dit_dim, &emb, NULL, NULL)) goto done;
    } else if (text) { /* the built-in text encoder (ref/text/textenc.h), as generate */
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
    if (cli_mkdir_out(dir)) goto done;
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
    if (write_json(paths[4], &ce, &eo, N, loss, skate, seconds, 0)) goto done;
    written = 5;
    render_opts ro = { 0 };
    char title[400];
    edit_title(title, sizeof title, text, text_path, "", ce.kps_mean_err, eo.edit_scale);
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
