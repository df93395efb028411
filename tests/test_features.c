/* test_features.c — joints -> HumanML3D features as the dataset makes them
 * (ref/data/features.h, doc/data.md "mola features").
 *
 * The oracle is tools/humanml3d_process.py, a numpy reading of HumanML3D's
 * motion_representation process_file; its outputs on CMU clips (imported with
 * `mola import --joints`), on procedural-corpus clips and on the KIT motion
 * vector are committed under vectors/ref/features (tools/make_features_vectors.sh).
 * Every frame and column must agree within 1e-5, frame 0 included, by
 * default (the dataset's yaw sign) and with --fix-yaw-wrap.
 * MOLA_WRITE_VECTORS=1 writes the procedural clips' joints instead. */
#include "testutil.h"
#include "data/features.h"
#include "data/synth.h"
#include "infer/motion.h"

#define TOL 1e-5

static double max_abs(const float *a, const float *b, size_t n, size_t *at)
{
    double m = 0;
    for (size_t i = 0; i < n; i++) {
        double d = fabs((double)a[i] - b[i]);
        if (!(d <= m)) m = d, *at = i; /* NaN wins */
    }
    return m;
}

/* features of vectors/ref/features/<tag>_joints.npy (or joints_rel) against
 * <tag>_feats.npy, or with fix against <tag>_feats_fix.npy when the clip turns
 * past 180 degrees (for the others the fix changes nothing: same file). */
static void check_oracle(const char *tag, const char *joints_rel, int J, int fix, const float *tgt)
{
    static const char *turning[] = { "cmu_turn", "synth_b" };
    int has_fix = 0;
    for (int i = 0; i < 2; i++) has_fix |= !strcmp(tag, turning[i]);
    char p[256];
    tensor tj, tf;
    if (!joints_rel) snprintf(p, sizeof p, "ref/features/%s_joints.npy", tag);
    float *joints = tu_load(joints_rel ? joints_rel : p, &tj);
    snprintf(p, sizeof p, "ref/features/%s_feats%s.npy", tag, fix && has_fix ? "_fix" : "");
    float *fref = tu_load(p, &tf);
    int T = (int)tj.shape[0], nf = motion_n_feats(J);
    assert_int_equal(tj.shape[1], J);
    assert_int_equal(tf.shape[0], T - 1);
    assert_int_equal(tf.shape[1], nf);
    float *f = malloc(sizeof(float) * (size_t)T * nf);
    motion_features_opts o = { fix, 0, tgt };
    assert_int_equal(motion_features(f, NULL, joints, T, J, &o), 0);
    size_t at = 0;
    double e = max_abs(f, fref, (size_t)(T - 1) * nf, &at);
    print_message("%s%s: max |mola - process_file| %.3g (frame %zu column %zu)\n", tag, fix ? " fix" : "",
                  e, at / nf, at % nf);
    if (!(e <= TOL)) fail_msg("%s: %.3g at frame %zu column %zu", tag, e, at / nf, at % nf);
    free(f);
    tensor_free(&tj), tensor_free(&tf);
}

static void cmu_walk(void **s) { (void)s; check_oracle("cmu_walk", NULL, 22, 0, NULL); check_oracle("cmu_walk", NULL, 22, 1, NULL); }
static void cmu_turn(void **s) { (void)s; check_oracle("cmu_turn", NULL, 22, 0, NULL); check_oracle("cmu_turn", NULL, 22, 1, NULL); }
static void synth_walk(void **s) { (void)s; check_oracle("synth_a", NULL, 22, 0, NULL); check_oracle("synth_a", NULL, 22, 1, NULL); }
static void synth_turn(void **s) { (void)s; check_oracle("synth_b", NULL, 22, 0, NULL); check_oracle("synth_b", NULL, 22, 1, NULL); }
static void kit(void **s) { (void)s; check_oracle("kit", "ref/motion/kit_joints.npy", 21, 0, NULL); check_oracle("kit", "ref/motion/kit_joints.npy", 21, 1, NULL); }

/* the retarget: cmu_walk onto the bones of frame 0 of cmu_turn */
static void retarget(void **s)
{
    (void)s;
    tensor tt;
    float *pose = tu_load("ref/features/retarget_target.npy", &tt), tgt[3 * 22];
    assert_int_equal(tt.shape[0], 22);
    motion_target_offsets(tgt, pose, 22);
    check_oracle("retarget", "ref/features/cmu_walk_joints.npy", 22, 0, tgt);
    tensor_free(&tt);
}

/* The turning clip exercises the wrap: the default and the fix differ in the
 * sign of the yaw velocity on a few frames and nowhere else. */
static void wrap_only_in_yaw(void **s)
{
    (void)s;
    tensor a, b;
    float *d = tu_load("ref/features/cmu_turn_feats.npy", &a), *f = tu_load("ref/features/cmu_turn_feats_fix.npy", &b);
    int rows = (int)a.shape[0], nf = (int)a.shape[1], flipped = 0;
    for (int t = 0; t < rows; t++) {
        if (fabsf(d[t * nf] - f[t * nf]) > 1e-3f) {
            flipped++;
            assert_true(fabsf(d[t * nf] + f[t * nf]) < 1e-5f); /* the opposite sign */
        }
        for (int i = 1; i < nf; i++) assert_true(d[t * nf + i] == f[t * nf + i]);
    }
    print_message("cmu_turn: %d frames with the wrong-signed yaw step\n", flipped);
    assert_true(flipped >= 1);
    tensor_free(&a), tensor_free(&b);
}

/* The corpus convention is ref/infer/motion.c's features_from_joints, byte for byte. */
static void corpus_convention(void **s)
{
    (void)s;
    tensor tj;
    float *j = tu_load("ref/features/synth_b_joints.npy", &tj);
    int T = (int)tj.shape[0];
    float *a = malloc(sizeof(float) * T * 263), *b = malloc(sizeof(float) * T * 263);
    motion_features_opts o = { 1, 1, NULL };
    assert_int_equal(motion_features(a, NULL, j, T, 22, &o), 0);
    assert_int_equal(features_from_joints(b, NULL, j, T, 22), 0);
    assert_memory_equal(a, b, sizeof(float) * (T - 1) * 263);
    free(a), free(b);
    tensor_free(&tj);
}

/* Frame 0 in the dataset's convention: the root rotation of frame 0 is the
 * identity (HumanML3D's inverse_kinematics_np), so frame 0's ric is the +z-faced
 * positions relative to the root, and recover_from_ric gives the clip back
 * without a global turn (double precision's smoothed frame-0 facing would
 * turn it by up to 0.02 rad on these clips). */
static void frame0_is_the_world_frame(void **s)
{
    (void)s;
    tensor tj;
    float *j = tu_load("ref/features/cmu_walk_joints.npy", &tj);
    int T = (int)tj.shape[0];
    float *f = malloc(sizeof(float) * T * 263), *pr = malloc(sizeof(float) * T * 66), *rec = malloc(sizeof(float) * T * 66);
    assert_int_equal(motion_features(f, pr, j, T, 22, NULL), 0);
    double e0 = 0, er = 0;
    for (int i = 1; i < 22; i++)
        for (int k = 0; k < 3; k++) {
            double want = pr[3 * i + k] - (k == 1 ? 0 : pr[k]);
            e0 = fmax(e0, fabs(f[4 + 3 * (i - 1) + k] - want));
        }
    recover_from_ric(rec, f, T - 1, 22, 263);
    for (int i = 0; i < (T - 1) * 66; i++) er = fmax(er, fabs(rec[i] - pr[i]));
    print_message("frame 0 ric vs positions %.3g m; recover_from_ric vs positions %.3g m\n", e0, er);
    assert_true(e0 < 1e-6);
    assert_true(er < 1e-4);
    free(f), free(pr), free(rec);
    tensor_free(&tj);
}

static void bad_input(void **s)
{
    (void)s;
    float j[4 * 22 * 3] = {0}, f[4 * 263];
    for (int i = 0; i < 4 * 22 * 3; i++) j[i] = (float)((i * 37) % 11) * 0.1f;
    assert_int_equal(motion_features(f, NULL, j, 1, 22, NULL), -1);
    assert_int_equal(motion_features(f, NULL, j, 4, 23, NULL), -1);
    j[5] = NAN;
    assert_int_equal(motion_features(f, NULL, j, 4, 22, NULL), -1);
    memset(j, 0, sizeof j); /* every bone of zero length */
    assert_int_equal(motion_features(f, NULL, j, 4, 22, NULL), -1);
}

/* The procedural clips of the vectors are the corpus's (family set v2, seed 1). */
static const long synth_index[2] = { 0, 6 }; /* clip 6: the first that turns past 180 degrees */

static void synth_clip_joints(synth_clip *c, long i)
{
    synth_make_clip(c, synth_version_parse("v2"), 1, i);
}

static void synth_vectors_are_the_corpus(void **s)
{
    (void)s;
    synth_clip *c = malloc(sizeof *c);
    const char *tag[2] = { "synth_a", "synth_b" };
    for (int k = 0; k < 2; k++) {
        char p[128];
        tensor tj;
        snprintf(p, sizeof p, "ref/features/%s_joints.npy", tag[k]);
        synth_clip_joints(c, synth_index[k]);
        if (getenv("MOLA_WRITE_VECTORS")) {
            char path[160];
            int64_t sh[3] = { c->T, SYNTH_J, 3 };
            snprintf(path, sizeof path, "vectors/%s", p);
            assert_int_equal(npy_write_f32(path, &c->joints[0][0][0], 3, sh), 0);
        }
        float *j = tu_load(p, &tj);
        assert_int_equal(tj.shape[0], c->T);
        assert_memory_equal(j, &c->joints[0][0][0], sizeof(float) * c->T * SYNTH_J * 3);
        tensor_free(&tj);
    }
    free(c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(synth_vectors_are_the_corpus),
        cmocka_unit_test(cmu_walk),
        cmocka_unit_test(cmu_turn),
        cmocka_unit_test(synth_walk),
        cmocka_unit_test(synth_turn),
        cmocka_unit_test(kit),
        cmocka_unit_test(retarget),
        cmocka_unit_test(wrap_only_in_yaw),
        cmocka_unit_test(corpus_convention),
        cmocka_unit_test(frame0_is_the_world_frame),
        cmocka_unit_test(bad_input),
    };
    return cmocka_run_group_tests_name("features", tests, NULL, NULL);
}
