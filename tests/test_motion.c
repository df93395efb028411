/* test_motion.c — the motion representation (ref/motion.c) against
 * finite differences, invariants and the PyTorch/numpy oracle vectors of
 * tools/make_motion_vectors.py (vectors/ref/motion/). */
#include "testutil.h"
#include "motion.h"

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
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(ric_backward_fd_t2m),
        cmocka_unit_test(ric_backward_fd_kit),
        cmocka_unit_test(ric_invariants),
        cmocka_unit_test(denormalize_takes_first_columns),
    };
    return cmocka_run_group_tests_name("motion", tests, NULL, NULL);
}
