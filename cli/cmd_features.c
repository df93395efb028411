/* cmd_features.c — `mola features --evaluator E --motion X.npy --out F.npy
 * [--model M] [--raw] [--data DIR] [--lengths L.npy]`: evaluator motion
 * features (N, coemb) of anyone's motions, the --real / --gen / --mm inputs
 * of `mola metrics` (ref/eval/eval.h eval_motion_features, doc/model.md
 * "Evaluator networks").
 *
 * X: (T, C) or (B, T, C) float32, C = n_feats (263: generate's
 * features.npy, import --normalise) or n_feats + 1 (264: decode's output, the
 * flag column unused), normalised with the model's statistics; with --raw,
 * raw HumanML3D features (import without --normalise, new_joint_vecs).  The
 * evaluator reads features normalised with the statistics of the data it was
 * trained on: DIR/Mean.npy and DIR/Std.npy of --data DIR (what `mola eval
 * --data DIR` uses), by default the model's own.  --lengths L (B) int32 (what
 * generate writes for a batch) gives each motion's frames, else all T.
 *
 * `mola features --joints J.npy ...` (HumanML3D's process_file) is the other
 * path of this command: any --joints hands the whole command line to
 * cmd_features_joints when the build has it. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "eval/eval.h"
#include "infer/model.h"
#include "infer/motion.h"
#include "io/io.h"
#include "io/util.h"
#include "text/evaluator.h"
#include "../quant/quantize.h"
#include "cli.h"

/* the --joints path; weak, so that this file links in a build without it */
int cmd_features_joints(int argc, char **argv) __attribute__((weak));

/* mean / std (nf) from DIR/Mean.npy and DIR/Std.npy: *buf holds both (malloc'd). */
static int read_stats(const char *dir, int nf, float **buf)
{
    const char *names[2] = { "Mean.npy", "Std.npy" };
    *buf = mola_malloc(sizeof(float) * 2 * (size_t)nf);
    if (!*buf) return -1;
    for (int k = 0; k < 2; k++) {
        char path[4200];
        tensor t = { 0 };
        if (mola_path_join(path, sizeof path, dir, names[k]) || npy_read_f32(path, &t, 1, 1)) return -1;
        const int ok = t.size == nf;
        if (ok) memcpy(*buf + (size_t)k * nf, t.data, sizeof(float) * nf);
        tensor_free(&t);
        if (!ok) {
            mola_error("%s: %lld values, the model has %d features", path, (long long)t.size, nf);
            return -1;
        }
        for (int i = 0; k == 1 && i < nf; i++)
            if (!((*buf)[nf + i] > 0)) {
                mola_error("%s: std[%d] = %g is not positive", path, i, (*buf)[nf + i]);
                return -1;
            }
    }
    return 0;
}

/* lens (nb) from --lengths (int32 (nb), each in [1, T]) or T for every motion. */
static int read_lengths(const char *path, int *lens, int nb, int T)
{
    for (int b = 0; b < nb; b++) lens[b] = T;
    if (!path) return 0;
    tensor t = { 0 };
    if (npy_read(path, &t)) return -1;
    int rc = -1;
    if (t.dtype != NPY_I32 || t.ndim != 1 || t.size != nb) {
        mola_error("%s: expected int32 (%d), one length per motion", path, nb);
        goto done;
    }
    for (int b = 0; b < nb; b++) {
        const int32_t l = ((const int32_t *)t.data)[b];
        if (l < 1 || l > T) {
            mola_error("%s: length %d of motion %d is not in [1, %d]", path, (int)l, b, T);
            goto done;
        }
        lens[b] = l;
    }
    rc = 0;
done:
    tensor_free(&t);
    return rc;
}

/* x (nb, T, C) model-normalised (or raw) -> out (nb, T, nf) normalised with (mean, std). */
static void to_evaluator(float *out, const float *x, const mola_model *m, const float *mean, const float *std, int raw,
                         int nb, int T, int C, int nf, float *tmp)
{
    for (int b = 0; b < nb; b++) {
        const float *xb = x + (size_t)b * T * C;
        if (raw)
            for (int t = 0; t < T; t++) memcpy(tmp + (size_t)t * nf, xb + (size_t)t * C, sizeof(float) * nf);
        else
            motion_denormalize(tmp, xb, m->mean, m->std, T, C, nf);
        motion_normalize(out + (size_t)b * T * nf, tmp, mean, std, T, nf);
    }
}

int cmd_features(int argc, char **argv)
{
    for (int i = 1; i < argc; i++)
        if (!strcmp(argv[i], "--joints")) {
            if (cmd_features_joints) return cmd_features_joints(argc, argv);
            mola_error("--joints: this build has no joints-to-features path; give --evaluator E --motion X.npy");
            return 2;
        }
    const char *ev_path = NULL, *motion = NULL, *out = NULL, *model = NULL, *data = NULL, *len_path = NULL;
    int raw = 0;
    const cli_opt opts[] = {
        { "--evaluator", OPT_STR, &ev_path, 0, 0, 1, "the evaluator (.safetensors, mola train-evaluator)" },
        { "--motion", OPT_STR, &motion, 0, 0, 1, "features (T, 263|264) or (B, T, 263|264), float32" },
        { "--out", OPT_STR, &out, 0, 0, 1, "(N, coemb) float32 evaluator features, mola metrics' input" },
        { "--model", OPT_STR, &model, 0, 0, 0, "whose statistics normalised --motion; default the bundled model" },
        { "--raw", OPT_FLAG, &raw, 0, 0, 0, "--motion holds raw HumanML3D features (import without --normalise)" },
        { "--data", OPT_STR, &data, 0, 0, 0, "DIR with the Mean.npy / Std.npy the evaluator reads; default the model's" },
        { "--lengths", OPT_STR, &len_path, 0, 0, 0, "int32 (B) frames of each motion; default all" },
    };
    cli_set_notes("the other path of this command: mola features --joints J.npy --out X.npy, HumanML3D's features of\n"
                  "joint positions (mola features --joints --help)\n");
    if (cli_parse(argc, argv, opts, (int)(sizeof opts / sizeof opts[0]))) return 2;
    if (!model) model = cli_default_model();
    if (mola_is_q8(model)) {
        mola_error("--model: %s is a .q8; give the float model, whose mean and std normalised the motion", model);
        return 2;
    }
    mola_model m;
    evaluator ev;
    int rc = 2, have_ev = 0, B = 0, *lens = NULL;
    tensor x = { 0 };
    float *stats = NULL, *norm = NULL, *tmp = NULL, *feat = NULL;
    if (mola_model_load(&m, model, 0)) return 2;
    if (evaluator_load(&ev, ev_path)) goto done;
    have_ev = 1;
    const int nf = m.cfg.n_feats, C1 = mola_motion_channels(&m.cfg);
    int64_t inner[2] = { -1, C1 }, alt[2] = { 0, nf }, found[2];
    char what[64];
    snprintf(what, sizeof what, "(T, %d) or (T, %d)", nf, C1);
    if (mola_read_batched(motion, &x, 2, inner, alt, what, &B, found)) goto done;
    const int nb = B ? B : 1, T = (int)found[0], C = (int)found[1];
    if (data && read_stats(data, nf, &stats)) goto done;
    lens = mola_malloc(sizeof(int) * (size_t)nb);
    norm = mola_malloc(sizeof(float) * (size_t)nb * T * nf);
    tmp = mola_malloc(sizeof(float) * (size_t)T * nf);
    feat = mola_malloc(sizeof(float) * (size_t)nb * ev.cfg.coemb);
    if (!lens || !norm || !tmp || !feat || read_lengths(len_path, lens, nb, T)) goto done;
    to_evaluator(norm, x.data, &m, stats ? stats : m.mean, stats ? stats + nf : m.std, raw, nb, T, C, nf, tmp);
    if (eval_motion_features(feat, &ev, norm, lens, nb, T, nf)) goto done;
    int64_t shape[2] = { nb, ev.cfg.coemb };
    if (npy_write_f32(out, feat, 2, shape)) goto done;
    rc = 0;
done:
    free(stats), free(norm), free(tmp), free(feat), free(lens);
    tensor_free(&x);
    if (have_ev) evaluator_free(&ev);
    mola_model_free(&m);
    return rc;
}
