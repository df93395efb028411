/* cmd_decode.c — `mola decode --model M --latent Z.npy --out X.npy [--raw]`
 * (issue 2, item 4): latent (Z, L) -> motion (4L, n_feats + 1), the flag
 * through the sigmoid unless --raw; an optional leading batch axis is kept. */
#include <stdlib.h>

#include "../ref/io.h"
#include "../ref/model.h"
#include "../ref/util.h"
#include "cli.h"

int cmd_decode(int argc, char **argv)
{
    const char *model = NULL, *in = NULL, *out = NULL;
    int raw = 0;
    cli_opt opts[] = {
        { "--model", OPT_STR, &model, 0, 0, 0 },
        { "--latent", OPT_STR, &in, 0, 0, 1 },
        { "--out", OPT_STR, &out, 0, 0, 1 },
        { "--raw", OPT_FLAG, &raw, 0, 0, 0 },
    };
    if (cli_parse(argc, argv, opts, 4)) return 2;
    if (!model) model = cli_default_model();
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
