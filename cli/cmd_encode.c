/* cmd_encode.c — `mola encode --model M --motion X.npy --out Z.npy [--sample
 * --seed S] [--noise N.npy]`.
 *
 * X (T, C) normalised features + flag, C = n_feats + 1 (264), or (T, n_feats)
 * without the flag (generate's features.npy; the flag is then 1 throughout),
 * optionally with a leading batch axis -> mu (Z, T/4), or with --sample z = mu + exp(logvar)^0.5 n
 * where n is drawn from the shared generator seeded with S (sequence b takes
 * the draws after those of b - 1) or read from --noise (same shape as mu). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../fixed/fixed_kernels.h"
#include "io/io.h"
#include "infer/model.h"
#include "../quant/quantize.h"
#include "io/util.h"
#include "cli.h"

/* The motion of --motion: (T, C + 1) normalised features and flag, or
 * (T, C) features alone (what `mola generate` writes to features.npy), to
 * which the flag column is added as 1 on every frame: the whole file is
 * motion (doc/model.md "Flag and length").  Either with a batch axis.  On
 * return x holds (B?, T, C + 1) floats and found[0] = T. */
static int read_motion(const char *in, tensor *x, const mola_config *c, int *B, int64_t found[2])
{
    const int Cm = mola_motion_channels(c), NF = c->n_feats;
    int64_t inner[2] = { -1, Cm }, alt[2] = { 0, NF };
    char what[64];
    snprintf(what, sizeof what, "(T, %d) or (T, %d)", Cm, NF);
    if (mola_read_batched(in, x, 2, inner, Cm == NF + 1 ? alt : NULL, what, B, found)) return -1;
    if (found[1] == Cm) return 0;
    const size_t rows = (size_t)(*B ? *B : 1) * (size_t)found[0];
    float *wide = mola_malloc(rows * Cm * sizeof(float)), *src = x->data;
    if (!wide) return -1;
    for (size_t r = 0; r < rows; r++) {
        memcpy(wide + r * Cm, src + r * NF, sizeof(float) * NF);
        wide[r * Cm + NF] = 1.0f;
    }
    free(x->data);
    x->data = wide;
    x->shape[x->ndim - 1] = Cm;
    x->size = (int64_t)(rows * Cm);
    found[1] = Cm;
    return 0;
}

/* A .q8 model: the integer encoder.  The float motion is quantised
 * to s16 at the model's input scale at the boundary; mu / z come out in Q16
 * and are written as float (q / 65536); --raw-out writes the int32 Q16
 * tensor.  --sample: z = mu + exp(logvar/2) n in Q16 (vae_sample_q16) with n
 * from the shared generator (mola_randn_q16) or --noise rounded to Q16. */
static int encode_q8(const char *model, const char *in, const char *out, const char *raw_out, int sample,
                     uint64_t seed, const char *noise_path)
{
    fxq_model q;
    uint8_t *qbuf = NULL;
    if (mola_q8_load(model, &q, &qbuf)) return 2;
    if (!fxq_has_encoder(&q)) {
        mola_error("%s: no VAE encoder: quantised with --no-encoder", model);
        free(qbuf);
        return 2;
    }
    int rc = 2, B = 0;
    tensor x = { 0 }, nz = { 0 };
    int16_t *xq = NULL;
    int32_t *mu = NULL, *lv = NULL, *noise = NULL;
    float *muf = NULL;
    void *arena = NULL;
    const mola_config *c = &q.cfg;
    const int Cm = mola_motion_channels(c);
    int64_t found[2];
    char what[64];
    if (read_motion(in, &x, c, &B, found)) goto done;
    int T = (int)found[0], nb = B ? B : 1, f = mola_latent_factor(c), Z = c->latent_dim;
    if (T < f || T > MOLA_MAX_MOTION_FRAMES) {
        mola_error("%s: %d frames, expected %d..%d", in, T, f, MOLA_MAX_MOTION_FRAMES);
        goto done;
    }
    int L = mola_vae_latent_len(c, T);
    size_t n = (size_t)Z * L, asz = fxq_encode_arena_size(&q, T);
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
    xq = mola_calloc((size_t)T * Cm, sizeof(int16_t));
    mu = mola_calloc((size_t)nb * n, sizeof(int32_t));
    lv = mola_calloc(n, sizeof(int32_t));
    noise = mola_calloc(n, sizeof(int32_t));
    muf = mola_calloc((size_t)nb * n, sizeof(float));
    arena = aligned_alloc(16, (asz + 15) / 16 * 16);
    if (!xq || !mu || !lv || !noise || !muf || !arena) {
        mola_error("out of memory");
        goto done;
    }
    double S = mola_q8_scale(q.enc_in_scale.m, q.enc_in_scale.e);
    mola_rng rng;
    mola_rng_seed(&rng, seed);
    for (int b = 0; b < nb; b++) {
        const float *xb = (const float *)x.data + (size_t)b * T * Cm;
        for (size_t i = 0; i < (size_t)T * Cm; i++) {
            double v = floor(xb[i] / S + 0.5);
            xq[i] = (int16_t)(v > 32767 ? 32767 : v < -32768 ? -32768 : v);
        }
        int32_t *mb = mu + b * n;
        if (fxq_vae_encode(&q, mb, lv, xq, T, arena, asz)) {
            mola_error("%s: integer encoder rejected the sizes", in);
            goto done;
        }
        if (sample) {
            for (size_t i = 0; i < n; i++) {
                if (nz.data) {
                    double v = floor((double)((const float *)nz.data)[b * n + i] * 65536.0 + 0.5);
                    noise[i] = (int32_t)(v > 2147483647.0 ? 2147483647.0 : v < -2147483648.0 ? -2147483648.0 : v);
                } else {
                    noise[i] = mola_randn_q16(&rng);
                }
            }
            vae_sample_q16(mb, mb, lv, noise, n);
        }
        for (size_t i = 0; i < n; i++) muf[b * n + i] = (float)(mb[i] / 65536.0);
    }
    int64_t shape[3] = { nb, Z, L };
    if (raw_out && npy_write(raw_out, NPY_I32, mu, B ? 3 : 2, B ? shape : shape + 1)) goto done;
    if (npy_write_f32(out, muf, B ? 3 : 2, B ? shape : shape + 1)) goto done;
    rc = 0;
done:
    free(xq);
    free(mu);
    free(lv);
    free(noise);
    free(muf);
    free(arena);
    free(qbuf);
    tensor_free(&x);
    tensor_free(&nz);
    return rc;
}

int cmd_encode(int argc, char **argv)
{
    const char *model = NULL, *in = NULL, *out = NULL, *noise_path = NULL;
    const char *raw_out = NULL;
    int sample = 0;
    long seed = 0;
    cli_opt opts[] = {
        { "--raw-out", OPT_STR, &raw_out, 0, 0, 0, NULL },
        { "--model", OPT_STR, &model, 0, 0, 0, NULL },
        { "--motion", OPT_STR, &in, 0, 0, 1, NULL },
        { "--out", OPT_STR, &out, 0, 0, 1, NULL },
        { "--sample", OPT_FLAG, &sample, 0, 0, 0, NULL },
        { "--seed", OPT_INT, &seed, 0, 9007199254740991.0, 0, NULL },
        { "--noise", OPT_STR, &noise_path, 0, 0, 0, NULL },
    };
    if (cli_parse(argc, argv, opts, 7)) return 2;
    if (noise_path && !sample) {
        mola_error("--noise needs --sample");
        return 2;
    }
    if (!model) model = cli_default_model();
    if (mola_is_q8(model)) return encode_q8(model, in, out, raw_out, sample, (uint64_t)seed, noise_path);
    if (raw_out) {
        mola_error("--raw-out needs a .q8 model");
        return 2;
    }
    mola_model m;
    if (mola_model_load(&m, model, 0)) return 2;
    int rc = 2, B = 0;
    tensor x = { 0 }, nz = { 0 };
    float *mu = NULL, *lv = NULL;
    const mola_config *c = &m.cfg;
    int64_t found[2];
    char what[64];
    if (read_motion(in, &x, c, &B, found)) goto done;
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
