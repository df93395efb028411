/* cmd_decode.c — `mola decode --model M --latent Z.npy --out X.npy [--raw]`
 * (README "Command line"): latent (Z, L) -> motion (4L, n_feats + 1), the flag
 * through the sigmoid unless --raw; an optional leading batch axis is kept. */
#include <math.h>
#include <stdlib.h>

#include "io/io.h"
#include "infer/model.h"
#include "../quant/quantize.h"
#include "io/util.h"
#include "cli.h"

/* A .q8 model: the integer decoder.  The latent is read as float and
 * rounded to Q16; the s16 motion is dequantised per channel (q * scale[c]) at
 * the boundary, the flag through the sigmoid unless --raw; --raw-out writes
 * the int16 motion (4L, C) as produced by the integer engine. */
static int decode_q8(const char *model, const char *in, const char *out, const char *raw_out, int raw)
{
    fxq_model q;
    uint8_t *qbuf = NULL;
    if (mola_q8_load(model, &q, &qbuf)) return 2;
    int rc = 2, B = 0;
    tensor z = { 0 };
    float *x = NULL;
    int16_t *xq = NULL;
    int32_t *zq = NULL;
    void *arena = NULL;
    const mola_config *c = &q.cfg;
    int64_t inner[2] = { c->latent_dim, -1 }, found[2];
    char what[64];
    snprintf(what, sizeof what, "(%d, L)", c->latent_dim);
    if (mola_read_batched(in, &z, 2, inner, NULL, what, &B, found)) goto done;
    int L = (int)found[1], nb = B ? B : 1, f = mola_latent_factor(c), C = mola_motion_channels(c);
    if ((long)L * f > MOLA_MAX_MOTION_FRAMES) {
        mola_error("%s: %d latent frames, expected 1..%d", in, L, MOLA_MAX_MOTION_FRAMES / f);
        goto done;
    }
    size_t n = (size_t)c->latent_dim * L, nx = (size_t)L * f * C, asz = fxq_decode_arena_size(&q, L);
    x = mola_calloc((size_t)nb * nx, sizeof(float));
    xq = mola_calloc((size_t)nb * nx, sizeof(int16_t));
    zq = mola_calloc(n, sizeof(int32_t));
    arena = aligned_alloc(16, (asz + 15) / 16 * 16);
    if (!x || !xq || !zq || !arena) {
        mola_error("out of memory");
        goto done;
    }
    for (int b = 0; b < nb; b++) {
        const float *zb = (const float *)z.data + b * n;
        for (size_t i = 0; i < n; i++) {
            double v = floor((double)zb[i] * 65536.0 + 0.5);
            zq[i] = (int32_t)(v > 2147483647.0 ? 2147483647.0 : v < -2147483648.0 ? -2147483648.0 : v);
        }
        if (fxq_vae_decode(&q, xq + b * nx, zq, L, arena, asz)) {
            mola_error("%s: integer decoder rejected the sizes", in);
            goto done;
        }
        for (size_t i = 0; i < nx; i++) {
            int ch = (int)(i % C);
            float v = (float)(xq[b * nx + i] * mola_q8_scale(q.dec_out.scale_m[ch], q.dec_out.scale_e[ch]));
            if (ch == C - 1 && !raw) v = 1.0f / (1.0f + expf(-v));
            x[b * nx + i] = v;
        }
    }
    int64_t shape[3] = { nb, (int64_t)L * f, C };
    if (raw_out && npy_write(raw_out, NPY_I16, xq, B ? 3 : 2, B ? shape : shape + 1)) goto done;
    if (npy_write_f32(out, x, B ? 3 : 2, B ? shape : shape + 1)) goto done;
    rc = 0;
done:
    free(x);
    free(xq);
    free(zq);
    free(arena);
    free(qbuf);
    tensor_free(&z);
    return rc;
}

int cmd_decode(int argc, char **argv)
{
    const char *model = NULL, *in = NULL, *out = NULL;
    const char *raw_out = NULL;
    int raw = 0;
    cli_opt opts[] = {
        { "--raw-out", OPT_STR, &raw_out, 0, 0, 0, NULL },
        { "--model", OPT_STR, &model, 0, 0, 0, NULL },
        { "--latent", OPT_STR, &in, 0, 0, 1, NULL },
        { "--out", OPT_STR, &out, 0, 0, 1, NULL },
        { "--raw", OPT_FLAG, &raw, 0, 0, 0, NULL },
    };
    if (cli_parse(argc, argv, opts, 5)) return 2;
    if (!model) model = cli_default_model();
    if (mola_is_q8(model)) return decode_q8(model, in, out, raw_out, raw);
    if (raw_out) {
        mola_error("--raw-out needs a .q8 model");
        return 2;
    }
    mola_model m;
    if (mola_model_load(&m, model, 0)) return 2;
    int rc = 2, B = 0;
    tensor z = { 0 };
    float *x = NULL;
    const mola_config *c = &m.cfg;
    int64_t inner[2] = { c->latent_dim, -1 }, found[2];
    char what[64];
    snprintf(what, sizeof what, "(%d, L)", c->latent_dim);
    if (mola_read_batched(in, &z, 2, inner, NULL, what, &B, found)) goto done;
    int L = (int)found[1], nb = B ? B : 1, f = mola_latent_factor(c), C = mola_motion_channels(c);
    if ((long)L * f > MOLA_MAX_MOTION_FRAMES) {
        mola_error("%s: %d latent frames, expected 1..%d", in, L, MOLA_MAX_MOTION_FRAMES / f);
        goto done;
    }
    size_t n = (size_t)c->latent_dim * L, nx = (size_t)L * f * C;
    x = mola_calloc((size_t)nb * nx, sizeof(float));
    if (!x) goto done;
    for (int b = 0; b < nb; b++) {
        if (mola_vae_decode(&m, x + b * nx, (const float *)z.data + b * n, L, !raw)) goto done;
        mola_progress("decoding", b + 1, nb);
    }
    mola_progress_end();
    int64_t shape[3] = { nb, (int64_t)L * f, C };
    if (npy_write_f32(out, x, B ? 3 : 2, B ? shape : shape + 1)) goto done;
    rc = 0;
done:
    free(x);
    tensor_free(&z);
    mola_model_free(&m);
    return rc;
}
