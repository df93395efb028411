/* cmd_encode.c — `mola encode --model M --motion X.npy --out Z.npy [--sample
 * --seed S] [--noise N.npy]` (issue 2, item 4).
 *
 * X (T, C) normalised features + flag, C = n_feats + 1 (264), optionally with
 * a leading batch axis -> mu (Z, T/4), or with --sample z = mu + exp(logvar)^0.5 n
 * where n is drawn from the shared generator seeded with S (sequence b takes
 * the draws after those of b - 1) or read from --noise (same shape as mu). */
#include <stdlib.h>
#include <string.h>

#include "../ref/io.h"
#include "../ref/model.h"
#include "../ref/util.h"
#include "cli.h"

int cmd_encode(int argc, char **argv)
{
    const char *model = NULL, *in = NULL, *out = NULL, *noise_path = NULL;
    int sample = 0;
    long seed = 0;
    cli_opt opts[] = {
        { "--model", OPT_STR, &model, 0, 0, 0 },
        { "--motion", OPT_STR, &in, 0, 0, 1 },
        { "--out", OPT_STR, &out, 0, 0, 1 },
        { "--sample", OPT_FLAG, &sample, 0, 0, 0 },
        { "--seed", OPT_INT, &seed, 0, 9007199254740991.0, 0 },
        { "--noise", OPT_STR, &noise_path, 0, 0, 0 },
    };
    if (cli_parse(argc, argv, opts, 6)) return 2;
    if (noise_path && !sample) {
        mola_error("--noise needs --sample");
        return 2;
    }
    if (!model) model = cli_default_model();
    mola_model m;
    if (mola_model_load(&m, model, 0)) return 2;
    int rc = 2, B = 0;
    tensor x = { 0 }, nz = { 0 };
    float *mu = NULL, *lv = NULL;
    const mola_config *c = &m.cfg;
    int64_t inner[2] = { -1, mola_motion_channels(c) }, found[2];
    char what[64];
    snprintf(what, sizeof what, "(T, %d)", mola_motion_channels(c));
    if (mola_read_batched(in, &x, 2, inner, NULL, what, &B, found)) goto done;
    int T = (int)found[0], nb = B ? B : 1, f = mola_latent_factor(c);
    if (T < f || T > MOLA_MAX_MOTION_FRAMES) {
        mola_error("%s: %d frames, expected %d..%d", in, T, f, MOLA_MAX_MOTION_FRAMES);
        goto done;
    }
    int L = mola_vae_latent_len(c, T), Z = c->latent_dim;
    size_t n = (size_t)Z * L;
    if (noise_path) {
        int64_t ni[2] = { Z, L }, nf[2];
        int nB;
        snprintf(what, sizeof what, "(%d, %d)", Z, L);
        if (mola_read_batched(noise_path, &nz, 2, ni, NULL, what, &nB, nf)) goto done;
        if ((nB ? nB : 1) != nb) {
            mola_error("%s: batch %d does not match the motion's %d", noise_path, nB ? nB : 1, nb);
            goto done;
        }
    }
    mu = mola_calloc((size_t)nb * n, sizeof(float));
    lv = mola_calloc((size_t)nb * n, sizeof(float));
    if (!mu || !lv) goto done;
    const float *xd = x.data;
    mola_rng rng;
    mola_rng_seed(&rng, (uint64_t)seed);
    for (int b = 0; b < nb; b++) {
        if (mola_vae_encode(&m, mu + b * n, lv + b * n, xd + (size_t)b * T * mola_motion_channels(c), T)) goto done;
        if (sample)
            mola_vae_sample(mu + b * n, mu + b * n, lv + b * n, n, &rng, nz.data ? (const float *)nz.data + b * n : NULL);
        mola_progress("encoding", b + 1, nb);
    }
    mola_progress_end();
    int64_t shape[3] = { nb, Z, L };
    if (npy_write_f32(out, mu, B ? 3 : 2, B ? shape : shape + 1)) goto done;
    rc = 0;
done:
    free(mu);
    free(lv);
    tensor_free(&x);
    tensor_free(&nz);
    mola_model_free(&m);
    return rc;
}
