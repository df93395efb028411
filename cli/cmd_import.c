/* cmd_import.c — `mola import (--asf S.asf --amc M.amc [--fps 120] | --bvh F.bvh
 * [--scale S]) --out X.npy [--joints J.npy] [--fix-yaw-wrap]`: real motion
 * capture -> the 22 joints (ref/data/mocap.h) -> 20 frames/s -> HumanML3D raw
 * features (T-1, 263) like new_joint_vecs, as process_file makes them
 * (ref/data/features.h motion_features; doc/data.md "mola features").  --joints also
 * writes the (T, 22, 3) positions after HumanML3D's floor / origin / +z
 * facing step, the frame the features describe.  --normalise [--model M]
 * writes the features z-normalised with the model's statistics (its "mean" and
 * "std", doc/model.md "Files of the dataset"): what `mola encode` and
 * `mola joints` read. */
#include <stdio.h>
#include <stdlib.h>

#include "io/io.h"
#include "data/features.h"
#include "data/mocap.h"
#include "infer/model.h"
#include "infer/motion.h"
#include "../quant/quantize.h"
#include "io/util.h"
#include "cli.h"

int cmd_import(int argc, char **argv)
{
    const char *asf = NULL, *amc = NULL, *bvh = NULL, *out = NULL, *jout = NULL, *model = NULL;
    double fps_amc = 120, scale = 0;
    int fix = 0, normalise = 0;
    cli_opt opts[] = {
        { "--asf", OPT_STR, &asf, 0, 0, 0, NULL },      { "--amc", OPT_STR, &amc, 0, 0, 0, NULL },
        { "--bvh", OPT_STR, &bvh, 0, 0, 0, NULL },      { "--out", OPT_STR, &out, 0, 0, 1, NULL },
        { "--joints", OPT_STR, &jout, 0, 0, 0, NULL },  { "--fps", OPT_FLOAT, &fps_amc, 1, 10000, 0, NULL },
        { "--scale", OPT_FLOAT, &scale, 1e-6, 1e6, 0, NULL },
        { "--fix-yaw-wrap", OPT_FLAG, &fix, 0, 0, 0, "repair the dataset's yaw sign past 180 degrees (doc/differences.md)" },
        { "--normalise", OPT_FLAG, &normalise, 0, 0, 0, "write features normalised with the model's mean and std" },
        { "--model", OPT_STR, &model, 0, 0, 0, "the float model of --normalise; default the bundled one" },
    };
    if (cli_parse(argc, argv, opts, 10)) return 2;
    motion_features_opts fixopt = { 1, 0, NULL };
    if (model && !normalise) {
        mola_error("--model: only with --normalise");
        return 2;
    }
    if (bvh ? (asf || amc) : !(asf && amc)) {
        mola_error("give either --asf and --amc, or --bvh");
        return 2;
    }
    float *raw = NULL, *j20 = NULL, *feats = NULL, *proc = NULL;
    int T = 0, T20 = 0, rc = 2, loaded = 0;
    mola_model m;
    if (normalise) { /* the statistics first: a bad model fails before the mocap is read */
        if (!model) model = cli_default_model();
        if (mola_is_q8(model)) {
            mola_error("--normalise: %s is a .q8 model; give the float model (.safetensors)", model);
            return 2;
        }
        if (mola_model_load(&m, model, 0)) return 2;
        loaded = 1;
        if (m.cfg.n_feats != MOTION_T2M_FEATS || m.cfg.n_joints != MOCAP_J) {
            mola_error("--normalise: %s has %d joints and %d features; import writes %d and %d", model,
                       m.cfg.n_joints, m.cfg.n_feats, MOCAP_J, MOTION_T2M_FEATS);
            goto done;
        }
    }
    double fps = fps_amc;
    if (bvh ? mocap_read_bvh(bvh, &raw, &T, &fps, scale) : mocap_read_asf_amc(asf, amc, &raw, NULL, &T, NULL)) goto done;
    if (mocap_resample(&j20, &T20, raw, T, MOCAP_J, fps, 20)) goto done;
    if (T20 < 2) {
        mola_error("%s: %d frames at 20 frames/s, need at least 2", bvh ? bvh : amc, T20);
        goto done;
    }
    feats = malloc(sizeof(float) * (size_t)(T20 - 1) * MOTION_T2M_FEATS);
    proc = malloc(sizeof(float) * (size_t)T20 * MOCAP_J * 3);
    if (!feats || !proc) {
        mola_error("out of memory");
        goto done;
    }
    if (motion_features(feats, proc, j20, T20, MOCAP_J, fix ? &fixopt : NULL)) goto done;
    int64_t fs[2] = { T20 - 1, MOTION_T2M_FEATS }, js[3] = { T20, MOCAP_J, 3 };
    if (normalise) motion_normalize(feats, feats, m.mean, m.std, T20 - 1, MOTION_T2M_FEATS);
    if (jout && npy_write_f32(jout, proc, 3, js)) goto done;
    if (npy_write_f32(out, feats, 2, fs)) {
        if (jout) remove(jout); /* no partial output */
        goto done;
    }
    if (!mola_quiet)
        fprintf(stderr, "import: %d frames at %g frames/s -> %d frames at 20 frames/s -> %s (%d, 263)%s\n", T, fps, T20,
                out, T20 - 1, normalise ? " normalised" : "");
    rc = 0;
done:
    free(raw), free(j20), free(feats), free(proc);
    if (loaded) mola_model_free(&m);
    return rc;
}
