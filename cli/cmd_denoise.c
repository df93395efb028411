/* cmd_denoise.c — `mola denoise --model M --latent ZT.npy --timestep T
 * --text-emb E.npy [--cfg S] --out EPS.npy` (issue 2, item 4).
 *
 * One denoiser call: ZT (Z, L) or (B, Z, L), E (D) or (B, D) (one embedding
 * may serve a whole batch) -> eps of ZT's shape.  Without --cfg the
 * conditional pass; with --cfg S the guided eps_u + S (eps_c - eps_u)
 * (S = 1: the conditional pass, as the official code). */
#include <stdlib.h>
#include <string.h>

#include "../ref/io.h"
#include "../ref/model.h"
#include "../ref/util.h"
#include "cli.h"

int cmd_denoise(int argc, char **argv)
{
    const char *model = NULL, *in = NULL, *out = NULL, *text_path = NULL;
    long timestep = 0;
    double cfg = 1.0;
    int have_cfg = 0;
    cli_opt opts[] = {
        { "--model", OPT_STR, &model, 0, 0, 0 },
        { "--latent", OPT_STR, &in, 0, 0, 1 },
        { "--timestep", OPT_INT, &timestep, 0, MOLA_T_TRAIN - 1, 1 },
        { "--text-emb", OPT_STR, &text_path, 0, 0, 1 },
        { "--cfg", OPT_FLOAT, &cfg, -1000, 1000, 0 },
        { "--out", OPT_STR, &out, 0, 0, 1 },
    };
    if (cli_parse(argc, argv, opts, 6)) return 2;
    for (int i = 1; i < argc; i++) have_cfg |= !strcmp(argv[i], "--cfg");
    if (!model) model = cli_default_model();
    mola_model m;
    if (mola_model_load(&m, model, 0)) return 2;
    int rc = 2, B = 0;
    tensor z = { 0 };
    float *text = NULL, *eps = NULL;
    int *ts = NULL;
    const mola_config *c = &m.cfg;
    if (!(m.parts & MOLA_PART_DENOISER)) {
        mola_error("%s: the model has no denoiser (no denoiser.* tensors)", model);
        goto done;
    }
    int64_t inner[2] = { c->latent_dim, -1 }, found[2];
    char what[64];
    snprintf(what, sizeof what, "(%d, L)", c->latent_dim);
    if (mola_read_batched(in, &z, 2, inner, NULL, what, &B, found)) goto done;
    int L = (int)found[1], nb = B ? B : 1;
    if (L > MOLA_MAX_MOTION_FRAMES / mola_latent_factor(c)) {
        mola_error("%s: %d latent frames, expected 1..%d", in, L, MOLA_MAX_MOTION_FRAMES / mola_latent_factor(c));
        goto done;
    }
    if (mola_read_text_emb(text_path, c, nb, &text)) goto done;
    size_t n = (size_t)c->latent_dim * L;
    eps = mola_calloc((size_t)nb * n, sizeof(float));
    ts = mola_calloc((size_t)nb, sizeof(int));
    if (!eps || !ts) goto done;
    for (int b = 0; b < nb; b++) ts[b] = (int)timestep;
    if (have_cfg ? mola_dit_guided(&m, eps, z.data, ts, text, (float)cfg, nb, L, NULL)
                 : mola_dit_forward(&m, eps, z.data, ts, text, nb, L, NULL))
        goto done;
    int64_t shape[3] = { nb, c->latent_dim, L };
    if (npy_write_f32(out, eps, B ? 3 : 2, B ? shape : shape + 1)) goto done;
    rc = 0;
done:
    free(eps);
    free(ts);
    free(text);
    tensor_free(&z);
    mola_model_free(&m);
    return rc;
}
