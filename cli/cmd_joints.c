/* cmd_joints.c — `mola joints --model M --features X.npy --out J.npy`
 * (README "Command line"): normalised features (T, n_feats) or (T, n_feats + 1)
 * (the flag is ignored), optionally batched -> joints (T, J, 3) in metres,
 * de-normalised with the model's mean/std, then recover_from_ric
 * (doc/model.md "The motion representation"). */
#include <math.h>
#include <stdlib.h>

#include "io/io.h"
#include "infer/model.h"
#include "infer/motion.h"
#include "../quant/quantize.h"
#include "io/util.h"
#include "cli.h"

/* A .q8 model: features rounded to Q16 at the boundary, integer
 * de-normalisation and recover_from_ric (fixed/motion.c); joints written as
 * float metres (q / 65536), --raw-out the int32 Q16 joints. */
static int joints_q8(const char *model, const char *in, const char *out, const char *raw_out)
{
    fxq_model q;
    uint8_t *qbuf = NULL;
    if (mola_q8_load(model, &q, &qbuf)) return 2;
    int rc = 2, B = 0;
    tensor x = { 0 };
    int32_t *nq = NULL, *fq = NULL, *jq = NULL;
    float *jf = NULL;
    const mola_config *c = &q.cfg;
    int64_t inner[2] = { -1, c->n_feats }, alt[2] = { 0, c->n_feats + 1 }, found[2];
    char what[64];
    snprintf(what, sizeof what, "(T, %d) or (T, %d)", c->n_feats, c->n_feats + 1);
    if (mola_read_batched(in, &x, 2, inner, alt, what, &B, found)) goto done;
    int T = (int)found[0], Cin = (int)found[1], nb = B ? B : 1, J = c->n_joints;
    if (T > MOLA_MAX_MOTION_FRAMES) {
        mola_error("%s: %d frames, expected 1..%d", in, T, MOLA_MAX_MOTION_FRAMES);
        goto done;
    }
    size_t nj = (size_t)T * J * 3;
    nq = mola_calloc((size_t)T * Cin, sizeof(int32_t));
    fq = mola_calloc((size_t)T * c->n_feats, sizeof(int32_t));
    jq = mola_calloc((size_t)nb * nj, sizeof(int32_t));
    jf = mola_calloc((size_t)nb * nj, sizeof(float));
    if (!nq || !fq || !jq || !jf) goto done;
    for (int b = 0; b < nb; b++) {
        const float *xb = (const float *)x.data + (size_t)b * T * Cin;
        for (size_t i = 0; i < (size_t)T * Cin; i++) {
            double v = floor((double)xb[i] * 65536.0 + 0.5);
            nq[i] = (int32_t)(v > 2147483647.0 ? 2147483647.0 : v < -2147483648.0 ? -2147483648.0 : v);
        }
        fxq_denormalize(fq, nq, &q, T, Cin);
        fxq_recover_from_ric(jq + b * nj, fq, T, J, c->n_feats);
    }
    for (size_t i = 0; i < (size_t)nb * nj; i++) jf[i] = (float)(jq[i] / 65536.0);
    int64_t shape[4] = { nb, T, J, 3 };
    if (raw_out && npy_write(raw_out, NPY_I32, jq, B ? 4 : 3, B ? shape : shape + 1)) goto done;
    if (npy_write_f32(out, jf, B ? 4 : 3, B ? shape : shape + 1)) goto done;
    rc = 0;
done:
    free(nq);
    free(fq);
    free(jq);
    free(jf);
    free(qbuf);
    tensor_free(&x);
    return rc;
}

int cmd_joints(int argc, char **argv)
{
    const char *model = NULL, *in = NULL, *out = NULL, *raw_out = NULL;
    cli_opt opts[] = {
        { "--raw-out", OPT_STR, &raw_out, 0, 0, 0, NULL },
        { "--model", OPT_STR, &model, 0, 0, 0, NULL },
        { "--features", OPT_STR, &in, 0, 0, 1, NULL },
        { "--out", OPT_STR, &out, 0, 0, 1, NULL },
    };
    if (cli_parse(argc, argv, opts, 4)) return 2;
    if (!model) model = cli_default_model();
    if (mola_is_q8(model)) return joints_q8(model, in, out, raw_out);
    if (raw_out) {
        mola_error("--raw-out needs a .q8 model");
        return 2;
    }
    mola_model m;
    if (mola_model_load(&m, model, 0)) return 2;
    int rc = 2, B = 0;
    tensor x = { 0 };
    float *feats = NULL, *joints = NULL;
    const mola_config *c = &m.cfg;
    int64_t inner[2] = { -1, c->n_feats }, alt[2] = { 0, c->n_feats + 1 }, found[2];
    char what[64];
    snprintf(what, sizeof what, "(T, %d) or (T, %d)", c->n_feats, c->n_feats + 1);
    if (mola_read_batched(in, &x, 2, inner, alt, what, &B, found)) goto done;
    int T = (int)found[0], Cin = (int)found[1], nb = B ? B : 1, J = c->n_joints;
    if (T > MOLA_MAX_MOTION_FRAMES) {
        mola_error("%s: %d frames, expected 1..%d", in, T, MOLA_MAX_MOTION_FRAMES);
        goto done;
    }
    feats = mola_calloc((size_t)T * c->n_feats, sizeof(float));
    joints = mola_calloc((size_t)nb * T * J * 3, sizeof(float));
    if (!feats || !joints) goto done;
    for (int b = 0; b < nb; b++) {
        /* f = f_norm * std + mean, then features -> joints */
        motion_denormalize(feats, (const float *)x.data + (size_t)b * T * Cin, m.mean, m.std, T, Cin, c->n_feats);
        recover_from_ric(joints + (size_t)b * T * J * 3, feats, T, J, c->n_feats);
    }
    int64_t shape[4] = { nb, T, J, 3 };
    if (npy_write_f32(out, joints, B ? 4 : 3, B ? shape : shape + 1)) goto done;
    rc = 0;
done:
    free(feats);
    free(joints);
    tensor_free(&x);
    mola_model_free(&m);
    return rc;
}
