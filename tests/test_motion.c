/* test_motion.c — the motion representation (ref/infer/motion.c) against
 * finite differences, invariants and the PyTorch/numpy oracle vectors of
 * tools/make_motion_vectors.py (vectors/ref/motion/). */
#include "testutil.h"
#include "infer/motion.h"

/* Deterministic pseudo-random numbers in [-1, 1). */
static double urand(unsigned *s)
{
    *s = *s * 1664525u + 1013904223u;
    return ((*s >> 8) & 0xffffff) / 8388608.0 - 1.0;
}

/* A plausible de-normalised feature sequence: yaw velocity ~0.05 rad/frame,
 * root speed ~0.05 m/frame, ric offsets ~0.5 m. */
static void random_feats(double *f, int T, int J, int n_feats, unsigned seed)
{
    unsigned s = seed;
    for (int t = 0; t < T; t++)
        for (int i = 0; i < n_feats; i++) {
            double u = urand(&s);
            double scale = i == 0 ? 0.08 : i < 3 ? 0.05 : i == 3 ? 0.9 : 0.5;
            f[t * n_feats + i] = (i == 3 ? 1.0 : 0.0) + scale * u;
        }
}

static void backward_matches_finite_differences(int J)
{
    int T = 9, nf = motion_n_feats(J);
    double *f = calloc((size_t)T * nf, sizeof *f), *df = calloc((size_t)T * nf, sizeof *df);
    double *g = calloc((size_t)T * J * 3, sizeof *g), *jp = calloc((size_t)T * J * 3, sizeof *jp);
    double *jm = calloc((size_t)T * J * 3, sizeof *jm);
    random_feats(f, T, J, nf, 7u + J);
    unsigned s = 99;
    for (int i = 0; i < T * J * 3; i++) g[i] = urand(&s);
    recover_from_ric_backward_f64(df, g, f, T, J, nf);
    double maxerr = 0, maxg = 0;
    const double eps = 1e-6;
    for (int i = 0; i < T * nf; i++) {
        double keep = f[i];
        f[i] = keep + eps;
        recover_from_ric_f64(jp, f, T, J, nf);
        f[i] = keep - eps;
        recover_from_ric_f64(jm, f, T, J, nf);
        f[i] = keep;
        double num = 0;
        for (int k = 0; k < T * J * 3; k++) num += g[k] * (jp[k] - jm[k]) / (2 * eps);
        double e = fabs(num - df[i]);
        if (e > maxerr) maxerr = e;
        if (fabs(num) > maxg) maxg = fabs(num);
    }
    if (!(maxerr <= 1e-7 * (1 + maxg))) fail_msg("J=%d: FD error %.3g (max grad %.3g)", J, maxerr, maxg);
    /* the float path agrees with the double path */
    float *ff = malloc(sizeof(float) * T * nf), *gf = malloc(sizeof(float) * T * J * 3);
    float *dff = malloc(sizeof(float) * T * nf), *dref = malloc(sizeof(float) * T * nf);
    for (int i = 0; i < T * nf; i++) ff[i] = (float)f[i];
    for (int i = 0; i < T * J * 3; i++) gf[i] = (float)g[i];
    recover_from_ric_backward(dff, gf, ff, T, J, nf);
    for (int i = 0; i < T * nf; i++) f[i] = ff[i];
    for (int i = 0; i < T * J * 3; i++) g[i] = gf[i];
    recover_from_ric_backward_f64(df, g, f, T, J, nf);
    for (int i = 0; i < T * nf; i++) dref[i] = (float)df[i];
    assert_close(dff, dref, (size_t)T * nf, 1e-6);
    free(f), free(df), free(g), free(jp), free(jm), free(ff), free(gf), free(dff), free(dref);
}

static void ric_backward_fd_t2m(void **state) { backward_matches_finite_differences(22); }
static void ric_backward_fd_kit(void **state) { backward_matches_finite_differences(21); }

/* Invariants of recover_from_ric: with zero yaw and root velocity the joints
 * are the ric offsets; a constant yaw rate turns a forward velocity into a
 * circle; root y is f[3]. */
static void ric_invariants(void **state)
{
    int T = 5, J = 22, nf = 263;
    float *f = calloc((size_t)T * nf, sizeof *f), *j = calloc((size_t)T * J * 3, sizeof *j);
    for (int t = 0; t < T; t++) {
        f[t * nf + 3] = 0.9f;
        for (int i = 4; i < 67; i++) f[t * nf + i] = 0.01f * (float)i;
    }
    recover_from_ric(j, f, T, J, nf);
    for (int t = 0; t < T; t++) {
        assert_float_equal(j[t * 66 + 1], 0.9f, 1e-7);
        for (int k = 1; k < J; k++)
            for (int c = 0; c < 3; c++)
                assert_float_equal(j[t * 66 + 3 * k + c], f[t * nf + 4 + 3 * (k - 1) + c], 1e-6);
    }
    /* yaw: f[0] = pi/4 (half-angle) per frame turns by pi/2 per frame; moving
     * 1 m along local +z each frame then walks a square: back to the start after 4 steps */
    for (int t = 0; t < T; t++) {
        f[t * nf + 0] = (float)(M_PI / 4);
        f[t * nf + 1] = 0.0f;
        f[t * nf + 2] = 1.0f;
    }
    recover_from_ric(j, f, T, J, nf);
    assert_float_equal(j[4 * 66 + 0], 0.0f, 1e-5);
    assert_float_equal(j[4 * 66 + 2], 0.0f, 1e-5);
    /* first step is along +z rotated by q_1^-1 (a = pi/4, a quarter turn) */
    assert_float_equal(fabsf(j[1 * 66 + 0]) + fabsf(j[1 * 66 + 2]), 1.0f, 1e-5);
    free(f), free(j);
}

static void denormalize_takes_first_columns(void **state)
{
    float fn[2 * 264], mean[263], std[263], out[2 * 263], dn[2 * 264];
    for (int i = 0; i < 2 * 264; i++) fn[i] = (float)i;
    for (int i = 0; i < 263; i++) mean[i] = (float)i, std[i] = 0.5f;
    motion_denormalize(out, fn, mean, std, 2, 264, 263);
    assert_float_equal(out[0], 0.0f, 0);
    assert_float_equal(out[263 + 5], 264 * 0.5f + 5 * 0.5f + 5.0f, 1e-4);
    motion_denormalize_backward(dn, out, std, 2, 264, 263);
    assert_float_equal(dn[263], 0.0f, 0);
    assert_float_equal(dn[264 + 5], out[263 + 5] * 0.5f, 1e-6);
    assert_int_equal(motion_n_feats(22), 263);
    assert_int_equal(motion_n_feats(21), 251);
    motion_layout l;
    assert_int_equal(motion_layout_of(&l, 22), 263);
    assert_int_equal(l.rot, 67);
    assert_int_equal(l.vel, 193);
    assert_int_equal(l.feet, 259);
    assert_int_equal(motion_layout_of(&l, 21), 251);
    assert_int_equal(l.rot, 64);
    assert_int_equal(l.vel, 184);
    assert_int_equal(l.feet, 247);
    assert_int_equal(motion_layout_of(&l, 99), -1);
    /* unsupported shapes zero the output instead of overrunning */
    float f[4 * 263], j[4 * 40 * 3];
    for (int i = 0; i < 4 * 263; i++) f[i] = 1.0f;
    for (int i = 0; i < 4 * 40 * 3; i++) j[i] = 7.0f;
    recover_from_ric(j, f, 4, 40, 263);
    for (int i = 0; i < 4 * 40 * 3; i++) assert_true(j[i] == 0.0f);
    recover_from_ric_backward(f, j, f, 4, 22, 10);
    for (int i = 0; i < 4 * 10; i++) assert_true(f[i] == 0.0f);
}


/* max |a - b| over n values */
static double max_abs_diff(const float *a, const float *b, size_t n)
{
    double m = 0;
    for (size_t i = 0; i < n; i++) {
        double d = fabs((double)a[i] - b[i]);
        if (!(d <= m)) m = d;
    }
    return m;
}

/* recover_from_ric and its VJP against PyTorch autograd (tools/make_motion_vectors.py). */
static void ric_matches_torch(const char *tag, int J)
{
    char p[256];
    tensor tf, tj, tg, tgf;
    snprintf(p, sizeof p, "ref/motion/%s_ric_feats.npy", tag);
    float *f = tu_load(p, &tf);
    snprintf(p, sizeof p, "ref/motion/%s_ric_joints.npy", tag);
    float *jref = tu_load(p, &tj);
    snprintf(p, sizeof p, "ref/motion/%s_ric_gjoints.npy", tag);
    float *g = tu_load(p, &tg);
    snprintf(p, sizeof p, "ref/motion/%s_ric_gfeats.npy", tag);
    float *gfref = tu_load(p, &tgf);
    int T = (int)tf.shape[0], nf = (int)tf.shape[1];
    assert_int_equal(nf, motion_n_feats(J));
    assert_int_equal(tj.shape[1], J);
    float *jo = malloc(sizeof(float) * T * J * 3), *gf = malloc(sizeof(float) * T * nf);
    recover_from_ric(jo, f, T, J, nf);
    double e1 = tu_rel_err(jo, jref, (size_t)T * J * 3);
    recover_from_ric_backward(gf, g, f, T, J, nf);
    double e2 = tu_rel_err(gf, gfref, (size_t)T * nf);
    printf("%s recover_from_ric rel err %.2e, backward rel err %.2e\n", tag, e1, e2);
    assert_true(e1 <= 1e-5);
    assert_true(e2 <= 1e-4);
    free(jo), free(gf);
    tensor_free(&tf), tensor_free(&tj), tensor_free(&tg), tensor_free(&tgf);
}
static void ric_torch_t2m(void **state) { ric_matches_torch("t2m", 22); }
static void ric_torch_kit(void **state) { ric_matches_torch("kit", 21); }

/* joints -> features against the numpy implementation of process_file, and
 * features -> joints against its recover_from_ric. */
static void features_match_oracle(const char *tag, int J)
{
    char p[256];
    tensor tj, tf, tp, tr;
    snprintf(p, sizeof p, "ref/motion/%s_joints.npy", tag);
    float *joints = tu_load(p, &tj);
    snprintf(p, sizeof p, "ref/motion/%s_feats.npy", tag);
    float *fref = tu_load(p, &tf);
    snprintf(p, sizeof p, "ref/motion/%s_processed.npy", tag);
    float *pref = tu_load(p, &tp);
    snprintf(p, sizeof p, "ref/motion/%s_recovered.npy", tag);
    float *rref = tu_load(p, &tr);
    int T = (int)tj.shape[0], nf = motion_n_feats(J);
    assert_int_equal(tf.shape[1], nf);
    float *f = malloc(sizeof(float) * T * nf), *pr = malloc(sizeof(float) * T * J * 3);
    float *rec = malloc(sizeof(float) * T * J * 3);
    assert_int_equal(features_from_joints(f, pr, joints, T, J), 0);
    motion_layout L;
    motion_layout_of(&L, J);
    double e_all = max_abs_diff(f, fref, (size_t)(T - 1) * nf), e_rot = 0, e_feet = 0;
    for (int t = 0; t < T - 1; t++) {
        double e = max_abs_diff(f + t * nf + L.rot, fref + t * nf + L.rot, 6 * (J - 1));
        if (e > e_rot) e_rot = e;
        e = max_abs_diff(f + t * nf + L.feet, fref + t * nf + L.feet, 4);
        if (e > e_feet) e_feet = e;
    }
    double e_proc = max_abs_diff(pr, pref, (size_t)T * J * 3);
    recover_from_ric(rec, fref, T - 1, J, nf);
    double e_rec = max_abs_diff(rec, rref, (size_t)(T - 1) * J * 3);
    printf("%s features max abs err %.2e (rot6d %.2e, contacts %.0f), processed %.2e m, "
           "recovered %.2e m\n", tag, e_all, e_rot, e_feet, e_proc, e_rec);
    assert_true(e_all <= 2e-5);
    assert_true(e_feet == 0);
    assert_true(e_proc <= 1e-5);
    assert_true(e_rec <= 1e-5);
    free(f), free(pr), free(rec);
    tensor_free(&tj), tensor_free(&tf), tensor_free(&tp), tensor_free(&tr);
}
static void features_oracle_t2m(void **state) { features_match_oracle("t2m", 22); }
static void features_oracle_kit(void **state) { features_match_oracle("kit", 21); }

/* Largest distance between b and a turned by one yaw about the y axis through
 * the origin, the yaw fitted (least squares over all x, z) — recover_from_ric
 * starts at yaw 0 where the IK's smoothed root rotation of frame 0 need not
 * be the identity, so the recovered clip is the processed one turned rigidly. */
static double err_up_to_yaw(const float *a, const float *b, int n_points, double *yaw)
{
    double sc = 0, ss = 0;
    for (int i = 0; i < n_points; i++) {
        double ax = a[3 * i], az = a[3 * i + 2], bx = b[3 * i], bz = b[3 * i + 2];
        sc += ax * bx + az * bz;
        ss += az * bx - ax * bz;
    }
    double th = atan2(ss, sc), c = cos(th), s = sin(th), m = 0;
    for (int i = 0; i < n_points; i++) {
        double x = c * a[3 * i] + s * a[3 * i + 2], z = -s * a[3 * i] + c * a[3 * i + 2];
        double d = fmax(fabs(x - b[3 * i]), fmax(fabs(a[3 * i + 1] - b[3 * i + 1]), fabs(z - b[3 * i + 2])));
        if (!(d <= m)) m = d;
    }
    *yaw = th;
    return m;
}

/* Round trips: joints -> features -> joints gives the processed positions
 * (up to the frame-0 yaw), and features -> joints -> features -> joints
 * reproduces the joints (up to a yaw) to 1e-4 m. */
static void round_trip(const char *tag, int J)
{
    char p[256];
    tensor tj;
    snprintf(p, sizeof p, "ref/motion/%s_joints.npy", tag);
    float *joints = tu_load(p, &tj);
    int T = (int)tj.shape[0], nf = motion_n_feats(J);
    float *f = malloc(sizeof(float) * T * nf), *pr = malloc(sizeof(float) * T * J * 3);
    float *j1 = malloc(sizeof(float) * T * J * 3), *f2 = malloc(sizeof(float) * T * nf);
    float *j2 = malloc(sizeof(float) * T * J * 3);
    assert_int_equal(features_from_joints(f, pr, joints, T, J), 0);
    recover_from_ric(j1, f, T - 1, J, nf);
    double yaw1, yaw2;
    double e1 = err_up_to_yaw(pr, j1, (T - 1) * J, &yaw1);
    assert_int_equal(features_from_joints(f2, NULL, j1, T - 1, J), 0);
    recover_from_ric(j2, f2, T - 2, J, nf);
    double e2 = err_up_to_yaw(j1, j2, (T - 2) * J, &yaw2);
    printf("%s round trip joints->feats->joints %.2e m (frame-0 yaw %.2f deg), "
           "feats->joints->feats->joints %.2e m\n", tag, e1, yaw1 * 180 / M_PI, e2);
    assert_true(e1 <= 1e-4);
    assert_true(e2 <= 1e-4);
    /* the yaw is a real rotation, not a failure of the fit */
    assert_true(fabs(yaw1) > 0.01);
    free(f), free(pr), free(j1), free(f2), free(j2);
    tensor_free(&tj);
}
static void round_trip_t2m(void **state) { round_trip("t2m", 22); }
static void round_trip_kit(void **state) { round_trip("kit", 21); }

static void retarget_matches_oracle(void **state)
{
    tensor ti, to, tt;
    float *in = tu_load("ref/motion/t2m_retarget_in.npy", &ti);
    float *off = tu_load("ref/motion/t2m_retarget_offsets.npy", &to);
    float *ref = tu_load("ref/motion/t2m_retarget_out.npy", &tt);
    int T = (int)ti.shape[0];
    assert_int_equal(motion_retarget(in, off, T, 22), 0);
    double e = max_abs_diff(in, ref, (size_t)T * 66);
    printf("retarget max abs err %.2e m\n", e);
    assert_true(e <= 1e-5);
    /* bone lengths are now the target's */
    for (int t = 0; t < T; t++) {
        float o[66];
        motion_skeleton_offsets(o, in + t * 66, 22);
        assert_close(o, off, 66, 1e-5);
    }
    tensor_free(&ti), tensor_free(&to), tensor_free(&tt);
}

/* Bad input gives -1 and a message, never a crash or NaN output. */
static void features_bad_input(void **state)
{
    int T = 4, J = 22;
    float joints[4 * 66], f[3 * 263];
    for (int i = 0; i < T * 66; i++) joints[i] = 0.0f; /* every joint at one point */
    assert_int_equal(features_from_joints(f, NULL, joints, T, J), -1);
    assert_non_null(strstr(mola_last_error(), "degenerate"));
    assert_int_equal(features_from_joints(f, NULL, joints, 1, J), -1);
    assert_int_equal(features_from_joints(f, NULL, joints, T, 23), -1);
    tensor tj;
    float *good = tu_load("ref/motion/t2m_joints.npy", &tj);
    memcpy(joints, good, sizeof joints);
    assert_int_equal(features_from_joints(f, NULL, joints, T, J), 0);
    joints[70] = NAN;
    assert_int_equal(features_from_joints(f, NULL, joints, T, J), -1);
    assert_non_null(strstr(mola_last_error(), "NaN"));
    tensor_free(&tj);
}

static void quaternion_helpers(void **state)
{
    double a[3] = {0.3, -0.2, 0.9}, b[3] = {-0.5, 0.1, 0.2}, q[4], r[3];
    quat_between(q, a, b);
    quat_rot(r, q, a);
    double na = sqrt(0.09 + 0.04 + 0.81), nb = sqrt(0.25 + 0.01 + 0.04);
    for (int k = 0; k < 3; k++) assert_float_equal(r[k] / na, b[k] / nb, 1e-12);
    /* opposite vectors: a half turn, still a rotation taking a to b */
    double c[3] = {0, 0, 1}, d[3] = {0, 0, -1};
    quat_between(q, c, d);
    quat_rot(r, q, c);
    for (int k = 0; k < 3; k++) assert_float_equal(r[k], d[k], 1e-12);
    /* matrix of q agrees with quat_rot */
    double q2[4] = {0.8, 0.1, -0.5, 0.3}, m[9], n = 0;
    for (int k = 0; k < 4; k++) n += q2[k] * q2[k];
    for (int k = 0; k < 4; k++) q2[k] /= sqrt(n);
    quat_to_matrix(m, q2);
    quat_rot(r, q2, a);
    for (int i = 0; i < 3; i++)
        assert_float_equal(m[3 * i] * a[0] + m[3 * i + 1] * a[1] + m[3 * i + 2] * a[2], r[i], 1e-12);
}

/* A clip spinning 1.2 times on the spot (its smoothed facing turns ~200
 * degrees, sigma 20 frames averaging the fast spin): the facing passes through -z, where
 * HumanML3D's published yaw step has the wrong sign; with the root sign fix
 * the features match the oracle (which applies the same fix) and the joints
 * round-trip. */
static void turning_clip(void **state)
{
    tensor tj, tf;
    float *joints = tu_load("ref/motion/t2m_turn_joints.npy", &tj);
    float *fref = tu_load("ref/motion/t2m_turn_feats.npy", &tf);
    int T = (int)tj.shape[0], J = 22, nf = 263;
    float *f = malloc(sizeof(float) * T * nf), *pr = malloc(sizeof(float) * T * J * 3);
    float *j1 = malloc(sizeof(float) * T * J * 3);
    assert_int_equal(features_from_joints(f, pr, joints, T, J), 0);
    double e_f = max_abs_diff(f, fref, (size_t)(T - 1) * nf);
    recover_from_ric(j1, f, T - 1, J, nf);
    double yaw, e_rt = err_up_to_yaw(pr, j1, (T - 1) * J, &yaw);
    double turned = 0;
    for (int t = 0; t < T - 1; t++) turned += 2 * f[t * nf];
    printf("turning clip (%.0f deg): features max abs err %.2e, round trip %.2e m\n",
           turned * 180 / M_PI, e_f, e_rt);
    assert_true(fabs(turned) > M_PI); /* the smoothed facing turned past -z */
    assert_true(e_f <= 2e-5);
    assert_true(e_rt <= 1e-4);
    free(f), free(pr), free(j1);
    tensor_free(&tj), tensor_free(&tf);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(ric_backward_fd_t2m),
        cmocka_unit_test(ric_backward_fd_kit),
        cmocka_unit_test(ric_invariants),
        cmocka_unit_test(denormalize_takes_first_columns),
        cmocka_unit_test(ric_torch_t2m),
        cmocka_unit_test(ric_torch_kit),
        cmocka_unit_test(features_oracle_t2m),
        cmocka_unit_test(features_oracle_kit),
        cmocka_unit_test(round_trip_t2m),
        cmocka_unit_test(round_trip_kit),
        cmocka_unit_test(turning_clip),
        cmocka_unit_test(retarget_matches_oracle),
        cmocka_unit_test(features_bad_input),
        cmocka_unit_test(quaternion_helpers),
    };
    return cmocka_run_group_tests_name("motion", tests, NULL, NULL);
}
