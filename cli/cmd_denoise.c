/* cmd_denoise.c — `mola denoise --model M --latent ZT.npy --timestep T
 * --text-emb E.npy [--cfg S] --out EPS.npy [--raw-out EPS_Q16.npy]`.
 *
 * One denoiser call: ZT (Z, L) or (B, Z, L), E (D) or (B, D) (one embedding
 * may serve a whole batch) -> eps of ZT's shape.  Without --cfg the
 * conditional pass; with --cfg S the guided eps_u + S (eps_c - eps_u)
 * (S = 1: the conditional pass, as the official code).
 * A .q8 model (by magic): the integer denoiser (fixed/dit.c); z_t and the
 * text embedding are rounded to Q16 at the boundary, eps (Q16) is written as
 * float32, and --raw-out EPS_Q16.npy writes the int32 Q16 eps itself. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "io/io.h"
#include "infer/model.h"
#include "../quant/quantize.h"
#include "io/util.h"
#include "cli.h"

/* float -> int32 Q16, rounded half up, saturating (the float boundary of fixed/) */
static void to_q16(int32_t *q, const float *x, size_t n)
{
    for (size_t i = 0; i < n; i++) q[i] = mola_q16_of(x[i]);
}

static int denoise_q8(const char *model, const char *in, const char *text_path, long timestep, int have_cfg,
                      double cfg, const char *out, const char *raw_out)
{
    fxq_model q;
    uint8_t *qbuf = NULL;
    if (mola_q8_load(model, &q, &qbuf)) return 2;
    int rc = 2, B = 0;
    tensor z = { 0 };
    float *text = NULL, *eps = NULL;
    int32_t *zq = NULL, *tq = NULL, *eq = NULL;
    void *arena = NULL;
    const mola_config *c = &q.cfg;
    if (!(q.parts & MOLA_PART_DENOISER)) {
        mola_error("%s: the .q8 has no integer denoiser (quantised without one)", model);
        goto done;
    }
    int64_t inner[2] = { c->latent_dim, -1 }, found[2];
    char what[64];
    snprintf(what, sizeof what, "(%d, L)", c->latent_dim);
    if (mola_read_batched(in, &z, 2, inner, NULL, what, &B, found)) goto done;
    int L = (int)found[1], nb = B ? B : 1;
    if (L > 4095) {
        mola_error("%s: %d latent frames, expected 1..4095", in, L);
        goto done;
    }
    if (mola_read_text_emb(text_path, c, nb, &text)) goto done;
    size_t n = (size_t)c->latent_dim * L, asz = fxq_dit_arena_size(&q, L);
    eps = mola_calloc((size_t)nb * n, sizeof(float));
    eq = mola_calloc((size_t)nb * n, sizeof(int32_t));
    zq = mola_calloc((size_t)nb * n, sizeof(int32_t));
    tq = mola_calloc((size_t)nb * c->dit_dim, sizeof(int32_t));
    arena = aligned_alloc(16, (asz + 15) / 16 * 16);
    if (!eps || !eq || !zq || !tq || !arena) {
        mola_error("out of memory");
        goto done;
    }
    to_q16(zq, z.data, (size_t)nb * n);
    to_q16(tq, text, (size_t)nb * c->dit_dim);
    /* the scale in Q16 (11 -> 720896), rounded half away from zero */
    double sv = floor(fabs(cfg) * 65536.0 + 0.5);
    int32_t s16 = (int32_t)(cfg < 0 ? -sv : sv);
    for (int b = 0; b < nb; b++) {
        int bad = have_cfg ? fxq_dit_guided(&q, eq + b * n, zq + b * n, (int)timestep, tq + (size_t)b * c->dit_dim,
                                            s16, L, arena, asz)
                           : fxq_dit_forward(&q, eq + b * n, zq + b * n, (int)timestep, tq + (size_t)b * c->dit_dim,
                                             L, arena, asz);
        if (bad) {
            mola_error("%s: the integer denoiser rejected the sizes", in);
            goto done;
        }
    }
    for (size_t i = 0; i < (size_t)nb * n; i++) eps[i] = (float)(eq[i] / 65536.0);
    int64_t shape[3] = { nb, c->latent_dim, L };
    if (raw_out && npy_write(raw_out, NPY_I32, eq, B ? 3 : 2, B ? shape : shape + 1)) goto done;
    if (npy_write_f32(out, eps, B ? 3 : 2, B ? shape : shape + 1)) {
        if (raw_out) remove(raw_out);
        goto done;
    }
    rc = 0;
done:
    free(eps);
    free(eq);
    free(zq);
    free(tq);
    free(text);
    free(arena);
    free(qbuf);
    tensor_free(&z);
    return rc;
}

int cmd_denoise(int argc, char **argv)
{
    const char *model = NULL, *in = NULL, *out = NULL, *text_path = NULL, *raw_out = NULL;
    long timestep = 0;
    double cfg = 1.0;
    int have_cfg = 0;
    cli_opt opts[] = {
        { "--model", OPT_STR, &model, 0, 0, 0, NULL },
        { "--latent", OPT_STR, &in, 0, 0, 1, NULL },
        { "--timestep", OPT_INT, &timestep, 0, MOLA_T_TRAIN - 1, 1, NULL },
        { "--text-emb", OPT_STR, &text_path, 0, 0, 1, NULL },
        { "--cfg", OPT_FLOAT, &cfg, -1000, 1000, 0, NULL },
        { "--out", OPT_STR, &out, 0, 0, 1, NULL },
        { "--raw-out", OPT_STR, &raw_out, 0, 0, 0, NULL },
    };
    if (cli_parse(argc, argv, opts, 7)) return 2;
    for (int i = 1; i < argc; i++) have_cfg |= !strcmp(argv[i], "--cfg");
    if (!model) model = cli_default_model();
    if (mola_is_q8(model)) return denoise_q8(model, in, text_path, timestep, have_cfg, cfg, out, raw_out);
    if (raw_out) {
        mola_error("--raw-out needs a .q8 model");
        return 2;
    }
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
