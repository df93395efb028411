/* cmd_generate.c — `mola generate --model M (--text-emb E.npy | --text "...")
 * [--length N] [--steps 50] [--cfg S] [--seed S] [--init-noise Z.npy] --out DIR`
 * (issue 2, item 4; spec mola-v2.md "Noise schedule and sampler",
 * "Generation length").
 *
 * Writes DIR/latent.npy (Z, L), DIR/features.npy (n, n_feats) normalised
 * features cut at the flag's length (or at N), DIR/joints.npy (n, J, 3)
 * metres.  With a batch (E (B, D) or Z (B, Z, L)) every file gets the batch
 * axis; motions shorter than the longest are zero-padded and
 * DIR/lengths.npy (B) int32 holds each length.  --cfg defaults to the
 * model's guidance (11 for HumanML3D, 7 for KIT); 0 or 1 disables guidance. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../ref/io.h"
#include "../ref/model.h"
#include "../ref/motion.h"
#include "../ref/util.h"
#include "cli.h"

int cmd_generate(int argc, char **argv)
{
    const char *model = NULL, *text_path = NULL, *text = NULL, *init_path = NULL, *dir = NULL;
    long length = 0, steps = 50, seed = 0;
    double cfg = -1;
    cli_opt opts[] = {
        { "--model", OPT_STR, &model, 0, 0, 0 },
        { "--text-emb", OPT_STR, &text_path, 0, 0, 0 },
        { "--text", OPT_STR, &text, 0, 0, 0 },
        { "--length", OPT_INT, &length, 1, MOLA_MAX_MOTION_FRAMES, 0 },
        { "--steps", OPT_INT, &steps, 1, MOLA_T_TRAIN, 0 },
        { "--cfg", OPT_FLOAT, &cfg, 0, 1000, 0 },
        { "--seed", OPT_INT, &seed, 0, 9007199254740991.0, 0 },
        { "--init-noise", OPT_STR, &init_path, 0, 0, 0 },
        { "--out", OPT_STR, &dir, 0, 0, 1 },
    };
    if (cli_parse(argc, argv, opts, 9)) return 2;
    if (!!text_path == !!text) {
        mola_error("give exactly one of --text-emb E.npy and --text \"...\"");
        return 2;
    }
    if (!model) model = cli_default_model();
    mola_model m;
    if (mola_model_load(&m, model, 0)) return 2;
    int rc = 2, written = 0;
    tensor e = { 0 }, z0 = { 0 };
    float *emb = NULL, *latent = NULL, *motion = NULL, *feats = NULL, *joints = NULL, *tmp = NULL;
    int *lengths = NULL;
    char paths[4][4200];
    const mola_config *c = &m.cfg;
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
    if (length && (length < c->min_frames || length > c->max_frames)) {
        mola_error("--length: %ld out of range [%d, %d]", length, c->min_frames, c->max_frames);
        goto done;
    }
    const int L = mola_latent_frames(c, (int)length), Z = c->latent_dim, T = L * mola_latent_factor(c);
    const int C = mola_motion_channels(c), NF = c->n_feats, J = c->n_joints;
    int64_t di[1] = { c->dit_dim }, df[1], zi[2] = { Z, L }, zf[2];
    int Bt = 0, Bn = 0;
    char what[64];
    snprintf(what, sizeof what, "(%d)", c->dit_dim);
    if (text_path && mola_read_batched(text_path, &e, 1, di, NULL, what, &Bt, df)) goto done;
    if (init_path) {
        snprintf(what, sizeof what, "(%d, %d) for this --length", Z, L);
        if (mola_read_batched(init_path, &z0, 2, zi, NULL, what, &Bn, zf)) goto done;
        if (Bt > 1 && Bn > 0 && Bt != Bn) {
            mola_error("%s: batch %d does not match the %d text embeddings", init_path, Bn, Bt);
            goto done;
        }
    }
    const int batched = Bt > 0 || Bn > 0, nb = Bt > Bn ? (Bt ? Bt : 1) : (Bn ? Bn : 1);
    if (text_path && mola_read_text_emb(text_path, c, nb, &emb)) goto done;
    if (text) { /* the built-in text encoder (ref/textenc.h), one embedding for every row */
        emb = mola_malloc((size_t)nb * c->dit_dim * sizeof(float));
        if (!emb || mola_text_encode(&m, emb, text)) goto done;
        for (int b = 1; b < nb; b++) memcpy(emb + (size_t)b * c->dit_dim, emb, sizeof(float) * c->dit_dim);
    }
    latent = mola_calloc((size_t)nb * Z * L, sizeof(float));
    motion = mola_calloc((size_t)nb * T * C, sizeof(float));
    lengths = mola_calloc((size_t)nb, sizeof(int));
    tmp = mola_calloc((size_t)T * NF, sizeof(float));
    if (!latent || !motion || !lengths || !tmp) goto done;
    float s = cfg >= 0 ? (float)cfg : (float)(c->guidance_x10 / 10.0);
    if (z0.data && Bn == 0 && nb > 1) { /* one initial latent for every embedding */
        for (int b = 0; b < nb; b++) memcpy(latent + (size_t)b * Z * L, z0.data, sizeof(float) * Z * L);
    } else if (z0.data) {
        memcpy(latent, z0.data, sizeof(float) * (size_t)nb * Z * L);
    }
    if (mola_generate(&m, latent, motion, lengths, emb, nb, (int)length, (int)steps, s, z0.data ? latent : NULL,
                      (uint64_t)seed))
        goto done;
    int maxlen = 0;
    for (int b = 0; b < nb; b++) maxlen = lengths[b] > maxlen ? lengths[b] : maxlen;
    feats = mola_calloc((size_t)nb * maxlen * NF, sizeof(float));
    joints = mola_calloc((size_t)nb * maxlen * J * 3, sizeof(float));
    if (!feats || !joints) goto done;
    for (int b = 0; b < nb; b++) {
        int n = lengths[b];
        const float *mb = motion + (size_t)b * T * C;
        float *fb = feats + (size_t)b * maxlen * NF;
        for (int t = 0; t < n; t++) memcpy(fb + (size_t)t * NF, mb + (size_t)t * C, sizeof(float) * NF);
        motion_denormalize(tmp, fb, m.mean, m.std, n, NF, NF);
        recover_from_ric(joints + (size_t)b * maxlen * J * 3, tmp, n, J, NF);
    }
    if (mola_mkdir_p(dir)) goto done;
    const char *names[4] = { "latent.npy", "features.npy", "joints.npy", "lengths.npy" };
    for (int i = 0; i < 4; i++)
        if (mola_path_join(paths[i], sizeof paths[i], dir, names[i])) goto done;
    int64_t ls[3] = { nb, Z, L }, fs[3] = { nb, maxlen, NF }, js[4] = { nb, maxlen, J, 3 }, bs[1] = { nb };
    if (npy_write_f32(paths[0], latent, batched ? 3 : 2, batched ? ls : ls + 1)) goto done;
    written = 1;
    if (npy_write_f32(paths[1], feats, batched ? 3 : 2, batched ? fs : fs + 1)) goto done;
    written = 2;
    if (npy_write_f32(paths[2], joints, batched ? 4 : 3, batched ? js : js + 1)) goto done;
    written = 3;
    if (batched) {
        int32_t *l32 = malloc(sizeof(int32_t) * nb);
        if (!l32) goto done;
        for (int b = 0; b < nb; b++) l32[b] = lengths[b];
        int bad = npy_write(paths[3], NPY_I32, l32, 1, bs);
        free(l32);
        if (bad) goto done;
    }
    written = 0;
    rc = 0;
done:
    /* no partial output: remove what this run already wrote */
    for (int i = 0; i < written; i++) remove(paths[i]);
    free(emb);
    free(latent);
    free(motion);
    free(lengths);
    free(tmp);
    free(feats);
    free(joints);
    tensor_free(&e);
    tensor_free(&z0);
    mola_model_free(&m);
    return rc;
}
