/* cmd_features_joints.c — `mola features --joints J.npy --out X.npy
 * [--dataset t2m|kit] [--no-retarget | --target REF.npy] [--fix-yaw-wrap]`:
 * raw joint positions (T, 22, 3) or KIT (T, 21, 3) -> HumanML3D features
 * (T-1, 263) / (T-1, 251) as the dataset's motion_representation process_file
 * makes them (ref/data/features.h, doc/data.md "mola features").
 * The retarget needs the target skeleton: --target REF.npy, a (J, 3) pose or
 * a (T, J, 3) clip whose frame 0 gives the bones (HumanML3D: its
 * joints/000021.npy, KIT 03950; not shipped here).  --no-retarget is for
 * joints already on the target skeleton. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "io/io.h"
#include "data/features.h"
#include "infer/motion.h"
#include "io/util.h"
#include "cli.h"

static int read_target(float *tgt, const char *path, int J)
{
    tensor t = {0};
    if (npy_read_f32(path, &t, 2, 3)) return -1;
    int ok = t.shape[t.ndim - 1] == 3 && t.shape[t.ndim - 2] == J && (t.ndim == 2 || t.shape[0] >= 1);
    if (!ok) {
        mola_error("%s: the target skeleton must be (%d, 3) or (T, %d, 3)", path, J, J);
        tensor_free(&t);
        return -1;
    }
    motion_target_offsets(tgt, t.data, J); /* frame 0 */
    tensor_free(&t);
    return 0;
}

int cmd_features_joints(int argc, char **argv)
{
    const char *jin = NULL, *out = NULL, *dataset = "t2m", *target = NULL;
    int no_retarget = 0, fix = 0;
    cli_opt opts[] = {
        { "--joints", OPT_STR, &jin, 0, 0, 1, "raw joints (T, 22, 3) for t2m or (T, 21, 3) for kit, metres" },
        { "--out", OPT_STR, &out, 0, 0, 1, "the features (T - 1, 263 or 251)" },
        { "--dataset", OPT_STR, &dataset, 0, 0, 0, "t2m (default) or kit" },
        { "--target", OPT_STR, &target, 0, 0, 0, "joints whose frame 0 gives the target skeleton of the retarget" },
        { "--no-retarget", OPT_FLAG, &no_retarget, 0, 0, 0, "the joints are already on the target skeleton" },
        { "--fix-yaw-wrap", OPT_FLAG, &fix, 0, 0, 0, "repair the dataset's yaw sign past 180 degrees (doc/differences.md)" },
    };
    if (cli_parse(argc, argv, opts, 6)) return 2;
    int J = !strcmp(dataset, "t2m") ? MOTION_T2M_JOINTS : !strcmp(dataset, "kit") ? MOTION_KIT_JOINTS : 0;
    if (!J) {
        mola_error("--dataset %s: expected t2m or kit", dataset);
        return 2;
    }
    if (no_retarget == (target != NULL)) {
        mola_error("give --target REF.npy (the target skeleton; HumanML3D uses frame 0 of its "
                   "joints/%s.npy) or --no-retarget", J == 22 ? "000021" : "03950");
        return 2;
    }
    float tgt[3 * MOTION_MAX_JOINTS];
    if (target && read_target(tgt, target, J)) return 2;
    tensor t = {0};
    if (npy_read_f32(jin, &t, 3, 3)) return 2;
    int T = (int)t.shape[0], rc = 2;
    float *feats = NULL;
    if (t.shape[1] != J || t.shape[2] != 3 || t.shape[0] < 2) {
        mola_error("%s: shape (%lld, %lld, %lld), expected (T >= 2, %d, 3) for --dataset %s", jin,
                   (long long)t.shape[0], (long long)t.shape[1], (long long)t.shape[2], J, dataset);
        goto done;
    }
    int F = motion_n_feats(J);
    feats = malloc(sizeof(float) * (size_t)(T - 1) * F);
    if (!feats) {
        mola_error("out of memory (%d frames)", T);
        goto done;
    }
    motion_features_opts o = { fix, 0, target ? tgt : NULL };
    if (motion_features(feats, NULL, t.data, T, J, &o)) {
        char why[400];
        snprintf(why, sizeof why, "%s", mola_last_error());
        mola_error("%s: %s", jin, why);
        goto done;
    }
    int64_t fs[2] = { T - 1, F };
    if (npy_write_f32(out, feats, 2, fs)) goto done;
    if (!mola_quiet) fprintf(stderr, "features: %s (%d, %d, 3) -> %s (%d, %d)\n", jin, T, J, out, T - 1, F);
    rc = 0;
done:
    tensor_free(&t);
    free(feats);
    return rc;
}
