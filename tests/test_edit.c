/* test_edit.c — motion editing (ref/infer/edit.h, ref/data/controls.h) against the
 * PyTorch oracle vectors of tools/make_edit_vectors.py (vectors/ref/edit/,
 * model vectors/ref/small/model.safetensors):
 *   - the control loss and its gradient w.r.t. z0 (torch autograd in float64)
 *   - the zero-norm rule (an entry hit exactly contributes no gradient)
 *   - 10 guided steps from a fixed latent: r = 1 quadratic, r = 1 constant,
 *     r = 2 with the shared generator's time-travel noise
 *   - edit scale 0 is plain generation bit for bit (mola_sample)
 *   - the step-size schedule, the repeat-schedule parser, the editing
 *     metrics, the control builders and the control-file checks.
 * Tolerances: max|c - ref| / max|ref| (tu_rel_err). */
#include "testutil.h"

#include <stdint.h>
#include <unistd.h>

#include "data/controls.h"
#include "infer/edit.h"
#include "infer/model.h"
#include "infer/motion.h"

#define GRAD_TOL 1e-4
#define STEPS_TOL 1e-4

static mola_model t2m;
static char tmpdir[256];

static int setup(void **state)
{
    (void)state;
    mola_quiet = 1;
    if (mola_model_load(&t2m, "vectors/ref/small/model.safetensors", 0)) {
        fprintf(stderr, "%s\n", mola_last_error());
        return -1;
    }
    snprintf(tmpdir, sizeof tmpdir, "/tmp/mola_test_edit.XXXXXX");
    if (!mkdtemp(tmpdir)) return -1;
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    mola_model_free(&t2m);
    char cmd[300];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
    return system(cmd) == 0 ? 0 : -1;
}

static void grad_matches_torch(void **state)
{
    (void)state;
    tensor tz, tc, tl, tg, tj;
    float *z0 = tu_load("ref/edit/grad_z0.npy", &tz), *control = tu_load("ref/edit/grad_control.npy", &tc);
    float *loss_ref = tu_load("ref/edit/grad_loss.npy", &tl), *grad_ref = tu_load("ref/edit/grad_grad.npy", &tg);
    float *joints_ref = tu_load("ref/edit/grad_joints.npy", &tj);
    const int L = (int)tz.shape[1], N = (int)tc.shape[0], Z = t2m.cfg.latent_dim;
    mola_edit_ws ws;
    assert_int_equal(mola_edit_ws_init(&ws, &t2m, L, N), 0);
    float *grad = calloc((size_t)Z * L, sizeof(float));
    double loss = -1;
    assert_int_equal(mola_edit_loss_grad(&ws, &t2m, grad, &loss, z0, control), 0);
    assert_close(ws.joints, joints_ref, (size_t)N * 22 * 3, 1e-5);
    assert_true(fabs(loss - loss_ref[0]) <= 1e-5 * fabs(loss_ref[0]));
    double e = tu_rel_err(grad, grad_ref, (size_t)Z * L);
    printf("edit gradient vs torch autograd (float64): max rel err %.3g (loss %.7g vs %.7g)\n", e, loss,
           (double)loss_ref[0]);
    assert_true(e <= GRAD_TOL);
    /* a gradient that cannot be trivially zero */
    double gmax = 0;
    for (int i = 0; i < Z * L; i++) gmax = fmax(gmax, fabs(grad[i]));
    assert_true(gmax > 1e-3);
    free(grad);
    mola_edit_ws_free(&ws);
    tensor_free(&tz);
    tensor_free(&tc);
    tensor_free(&tl);
    tensor_free(&tg);
    tensor_free(&tj);
}

/* The norm's gradient at 0 is 0: a target met exactly gives the same
 * gradient as no target there, and the loss drops by that entry's share. */
static void zero_norm_gradient(void **state)
{
    (void)state;
    tensor tz, tc;
    float *z0 = tu_load("ref/edit/grad_z0.npy", &tz), *control = tu_load("ref/edit/grad_control.npy", &tc);
    const int L = (int)tz.shape[1], N = (int)tc.shape[0], Z = t2m.cfg.latent_dim, J = 22;
    mola_edit_ws ws;
    assert_int_equal(mola_edit_ws_init(&ws, &t2m, L, N), 0);
    float *g_hit = calloc((size_t)Z * L, sizeof(float)), *g_free = calloc((size_t)Z * L, sizeof(float));
    float *c2 = malloc(sizeof(float) * N * J * 3);
    memcpy(c2, control, sizeof(float) * N * J * 3);
    double loss;
    assert_int_equal(mola_edit_loss_grad(&ws, &t2m, NULL, &loss, z0, c2), 0);
    const int e = 5 * J + 7; /* frame 5, joint 7: free in the oracle's control */
    assert_true(c2[e * 3] == 0.0f && c2[e * 3 + 1] == 0.0f && c2[e * 3 + 2] == 0.0f);
    double loss_free = loss;
    for (int k = 0; k < 3; k++) {
        c2[e * 3 + k] = ws.joints[e * 3 + k]; /* exactly on target */
        assert_true(c2[e * 3 + k] != 0.0f);
    }
    double loss_hit;
    assert_int_equal(mola_edit_loss_grad(&ws, &t2m, g_hit, &loss_hit, z0, c2), 0);
    assert_true(loss_hit == loss_free);
    for (int k = 0; k < 3; k++) c2[e * 3 + k] = 0.0f;
    assert_int_equal(mola_edit_loss_grad(&ws, &t2m, g_free, &loss, z0, c2), 0);
    assert_memory_equal(g_hit, g_free, sizeof(float) * Z * L);
    for (int i = 0; i < Z * L; i++) assert_true(isfinite(g_hit[i]));
    free(g_hit);
    free(g_free);
    free(c2);
    mola_edit_ws_free(&ws);
    tensor_free(&tz);
    tensor_free(&tc);
}

static void run_steps(const char *tag, int mode, float s, int r, uint64_t seed)
{
    tensor ti, tt, tc, tl, tls;
    float *init = tu_load("ref/edit/steps_init.npy", &ti), *text = tu_load("ref/edit/steps_text.npy", &tt);
    float *control = tu_load("ref/edit/steps_control.npy", &tc);
    char p[128];
    snprintf(p, sizeof p, "ref/edit/steps_%s_latents.npy", tag);
    float *lat = tu_load(p, &tl);
    snprintf(p, sizeof p, "ref/edit/steps_%s_losses.npy", tag);
    float *losses = tu_load(p, &tls);
    const int Z = (int)ti.shape[0], L = (int)ti.shape[1], N = (int)tc.shape[0];
    int rep[10];
    for (int i = 0; i < 10; i++) rep[i] = r;
    mola_edit_opts o = { 10, 11.0f, s, mode, rep };
    float *z = malloc(sizeof(float) * Z * L);
    memcpy(z, init, sizeof(float) * Z * L);
    double trace[20];
    float tracef[20];
    mola_rng rng;
    mola_rng_seed(&rng, seed);
    assert_int_equal(mola_edit_sample(&t2m, z, text, L, control, N, &o, &rng, trace), 0);
    double e = tu_rel_err(z, lat + (size_t)10 * Z * L, (size_t)Z * L);
    printf("edit 10 guided steps (%s) vs torch: max rel err %.3g\n", tag, e);
    assert_true(e <= STEPS_TOL);
    for (int i = 0; i < 10 * r; i++) tracef[i] = (float)trace[i];
    assert_close(tracef, losses, (size_t)10 * r, STEPS_TOL);
    free(z);
    tensor_free(&ti);
    tensor_free(&tt);
    tensor_free(&tc);
    tensor_free(&tl);
    tensor_free(&tls);
}

static void steps_quadratic(void **state) { (void)state; run_steps("q", MOLA_STEP_QUADRATIC, 2.0f, 1, 0); }
static void steps_constant(void **state) { (void)state; run_steps("c", MOLA_STEP_CONSTANT, 0.3f, 1, 0); }
static void steps_time_travel(void **state) { (void)state; run_steps("r2", MOLA_STEP_QUADRATIC, 2.0f, 2, 5); }

/* Edit scale 0 with r = 1 is mola_sample exactly; a non-zero scale moves it. */
static void scale0_is_generation(void **state)
{
    (void)state;
    tensor ti, tt, tc;
    float *init = tu_load("ref/edit/steps_init.npy", &ti), *text = tu_load("ref/edit/steps_text.npy", &tt);
    float *control = tu_load("ref/edit/steps_control.npy", &tc);
    const int Z = (int)ti.shape[0], L = (int)ti.shape[1], N = (int)tc.shape[0];
    float *a = malloc(sizeof(float) * Z * L), *b = malloc(sizeof(float) * Z * L);
    memcpy(a, init, sizeof(float) * Z * L);
    memcpy(b, init, sizeof(float) * Z * L);
    mola_edit_opts o = { 7, 11.0f, 0.0f, MOLA_STEP_QUADRATIC, NULL };
    mola_rng rng;
    mola_rng_seed(&rng, 1);
    assert_int_equal(mola_edit_sample(&t2m, a, text, L, control, N, &o, &rng, NULL), 0);
    assert_int_equal(mola_sample(&t2m, b, text, 1, L, 7, 11.0f), 0);
    assert_memory_equal(a, b, sizeof(float) * Z * L);
    memcpy(a, init, sizeof(float) * Z * L);
    o.edit_scale = 0.5f;
    assert_int_equal(mola_edit_sample(&t2m, a, text, L, control, N, &o, &rng, NULL), 0);
    assert_true(tu_rel_err(a, b, (size_t)Z * L) > 1e-3);
    /* a bad schedule entry */
    int rep[7] = { 1, 1, 0, 1, 1, 1, 1 };
    o.repeats = rep;
    assert_int_equal(mola_edit_sample(&t2m, a, text, L, control, N, &o, &rng, NULL), -1);
    free(a);
    free(b);
    tensor_free(&ti);
    tensor_free(&tt);
    tensor_free(&tc);
}

static void step_size_schedule(void **state)
{
    (void)state;
    assert_true(mola_edit_step_size(MOLA_STEP_QUADRATIC, 0.6f, 500) == 0.6f);
    assert_true(mola_edit_step_size(MOLA_STEP_QUADRATIC, 0.6f, 0) == 0.0f);
    assert_true(fabs(mola_edit_step_size(MOLA_STEP_QUADRATIC, 1.0f, 999) - 0.003996) < 1e-7);
    assert_true(fabs(mola_edit_step_size(MOLA_STEP_QUADRATIC, 2.0f, 250) - 1.5) < 1e-6);
    assert_true(mola_edit_step_size(MOLA_STEP_QUADRATIC, 1.0f, 300) == mola_edit_step_size(MOLA_STEP_QUADRATIC, 1.0f, 700));
    assert_true(mola_edit_step_size(MOLA_STEP_CONSTANT, 0.25f, 17) == 0.25f);
}

static void repeat_parser(void **state)
{
    (void)state;
    int r[4];
    assert_int_equal(mola_parse_repeats(r, 4, "3", "--repeats"), 0);
    for (int i = 0; i < 4; i++) assert_int_equal(r[i], 3);
    assert_int_equal(mola_parse_repeats(r, 4, "1,2,3,4", "--repeats"), 0);
    for (int i = 0; i < 4; i++) assert_int_equal(r[i], i + 1);
    const char *bad[] = { "", "0", "x", "1,2", "1,2,3,4,5", "1,,2,3", "2,", "101", "-1" };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        assert_int_equal(mola_parse_repeats(r, 4, bad[i], "--repeats"), -1);
        assert_non_null(strstr(mola_last_error(), "--repeats"));
    }
}

static void control_metrics(void **state)
{
    (void)state;
    /* 4 frames, 2 joints; joint 0 constrained on every frame, joint 1 free */
    float y[4 * 2 * 3] = { 0 }, j[4 * 2 * 3] = { 0 };
    for (int n = 0; n < 4; n++) {
        y[n * 6 + 0] = 1.0f;
        y[n * 6 + 1] = 0.9f;
        y[n * 6 + 2] = 2.0f;
        j[n * 6 + 0] = 1.0f;
        j[n * 6 + 1] = 0.9f;
        j[n * 6 + 2] = 2.0f + 0.1f * (float)n * (float)n; /* errors 0, 0.1, 0.4, 0.9 */
        j[n * 6 + 3] = 5.0f;                               /* free joint far away: ignored */
    }
    mola_control_error e;
    mola_control_errors(&e, j, y, 4, 2);
    assert_int_equal(e.n_entries, 4);
    assert_true(e.traj_fail_20cm == 1.0 && e.traj_fail_50cm == 1.0);
    assert_true(fabs(e.kps_fail_20cm - 0.5) < 1e-12 && fabs(e.kps_fail_50cm - 0.25) < 1e-12);
    assert_true(fabs(e.kps_mean_err - 1.4 / 4) < 1e-6);
    /* all within 20 cm: nothing fails */
    for (int n = 0; n < 4; n++) j[n * 6 + 2] = 2.15f;
    mola_control_errors(&e, j, y, 4, 2);
    assert_true(e.traj_fail_20cm == 0.0 && e.kps_fail_20cm == 0.0);
    assert_true(fabs(e.kps_mean_err - 0.15) < 1e-6);
    /* a zero coordinate of a target is free */
    y[2] = 0.0f;
    j[2] = 7.0f;
    mola_control_errors(&e, j, y, 4, 2);
    assert_true(fabs(e.kps_mean_err - 0.15 * 3 / 4) < 1e-6);
}

static void builders(void **state)
{
    (void)state;
    const int N = 100, J = 22;
    float *c = calloc((size_t)N * J * 3, sizeof(float));
    for (int shape = 0; shape < 3; shape++) {
        assert_int_equal(ctrl_path(c, N, J, shape, 3.0, 0.95), 0);
        assert_int_equal(ctrl_count(c, N, J), N); /* pelvis only */
        assert_true(c[0] == 0.0f && c[2] == 0.0f && c[1] == 0.95f);
        double len = 0;
        for (int n = 1; n < N; n++) {
            const float *p = c + (size_t)n * J * 3, *q = c + (size_t)(n - 1) * J * 3;
            len += hypot(p[0] - q[0], p[2] - q[2]);
            if (shape == CTRL_PATH_STRAIGHT) assert_true(p[0] == 0.0f && p[2] > q[2]);
            if (shape == CTRL_PATH_ZIGZAG) assert_true(fabs(p[0]) <= 0.4f + 1e-6 && p[2] > q[2]);
            if (shape == CTRL_PATH_CIRCLE) {
                double R = 3.0 / (2 * 3.14159265358979), d = hypot(p[0] - R, p[2]);
                assert_true(fabs(d - R) < 1e-5);
            }
        }
        if (shape == CTRL_PATH_STRAIGHT || shape == CTRL_PATH_CIRCLE) assert_true(fabs(len - 3.0) < 2e-3);
        if (shape == CTRL_PATH_ZIGZAG) assert_true(len > 3.5);
        const float *last = c + (size_t)(N - 1) * J * 3;
        if (shape == CTRL_PATH_CIRCLE) assert_true(hypot(last[0], last[2]) < 1e-5);
        else assert_true(fabs(last[2] - 3.0f) < 1e-6);
    }
    assert_int_equal(ctrl_path(c, N, J, 7, 3.0, 0.95), -1);
    /* upper-body editing keeps exactly the lower body */
    float *ref = malloc(sizeof(float) * N * J * 3);
    for (int i = 0; i < N * J * 3; i++) ref[i] = 0.5f + 0.001f * (float)i;
    assert_int_equal(ctrl_upper_body(c, ref, N, J), 0);
    assert_int_equal(ctrl_count(c, N, J), (long)N * CTRL_N_LOWER);
    for (int j = 0; j < J; j++) {
        int lower = 0;
        for (int k = 0; k < CTRL_N_LOWER; k++) lower |= ctrl_lower_body[k] == j;
        const float *p = c + (size_t)17 * J * 3 + j * 3;
        if (lower) assert_memory_equal(p, ref + (size_t)17 * J * 3 + j * 3, 12);
        else assert_true(p[0] == 0.0f && p[1] == 0.0f && p[2] == 0.0f);
    }
    /* in-betweening: 4 + 4 frames of all joints */
    float pose[22 * 3], a[4 * 22 * 3], b[4 * 22 * 3];
    ctrl_rest_pose(pose, 0.0, 0.0);
    double miny = 1e9, maxy = -1e9;
    for (int j = 0; j < 22; j++) {
        miny = fmin(miny, pose[j * 3 + 1]);
        maxy = fmax(maxy, pose[j * 3 + 1]);
    }
    assert_true(fabs(miny) < 1e-6 && maxy > 1.3 && maxy < 1.8); /* standing on the floor */
    assert_true(pose[0] == 0.0f && pose[2] == 0.0f && pose[1] > 0.8f && pose[1] < 1.1f);
    for (int i = 0; i < 4; i++) {
        memcpy(a + i * 66, pose, sizeof pose);
        ctrl_rest_pose(b + i * 66, 0.0, 2.0);
    }
    assert_int_equal(ctrl_inbetween(c, a, b, 4, N, J), 0);
    assert_memory_equal(c + (size_t)96 * 66, b, sizeof b);
    for (int n = 4; n < 96; n++)
        for (int i = 0; i < 66; i++) assert_true(c[(size_t)n * 66 + i] == 0.0f);
    assert_int_equal(ctrl_inbetween(c, a, b, 60, N, J), -1);
    /* spec strings */
    float *o = NULL;
    int n = 0;
    assert_int_equal(ctrl_build(&o, &n, J, "path:zigzag", 2.5), 0);
    assert_int_equal(n, 100);
    free(o);
    n = 64;
    assert_int_equal(ctrl_build(&o, &n, J, "inbetween", 2.0), 0);
    assert_int_equal(ctrl_count(o, 64, J), 8 * 22);
    free(o);
    assert_int_equal(ctrl_build(&o, &n, J, "path:spiral", 2.0), -1);
    assert_int_equal(ctrl_build(&o, &n, J, "upper", 2.0), -1);
    assert_int_equal(ctrl_build(&o, &n, J, "bogus", 2.0), -1);
    assert_null(o);
    free(ref);
    free(c);
}

static void control_files(void **state)
{
    (void)state;
    char p[400];
    int64_t good[3] = { 100, 22, 3 };
    float *c = calloc(200 * 22 * 3, sizeof(float));
    tensor t;
    /* the release's own file reads */
    if (tu_exists("/work/shared/data/mola-demo-controls/control_example_path_zigzag.npy")) {
        assert_int_equal(ctrl_read("/work/shared/data/mola-demo-controls/control_example_path_zigzag.npy", &t, 22, 10,
                                   200), 0);
        assert_int_equal(ctrl_count(t.data, 100, 22), 100);
        tensor_free(&t);
    }
    /* all zeros */
    snprintf(p, sizeof p, "%s/zero.npy", tmpdir);
    assert_int_equal(npy_write_f32(p, c, 3, good), 0);
    assert_int_equal(ctrl_read(p, &t, 22, 10, 200), -1);
    assert_non_null(strstr(mola_last_error(), "all zeros"));
    /* wrong shape: (100, 21, 3), (100, 66) */
    c[5] = 1.0f;
    int64_t s21[3] = { 100, 21, 3 }, s2[2] = { 100, 66 }, slong[3] = { 201, 22, 3 }, sshort[3] = { 9, 22, 3 };
    assert_int_equal(npy_write_f32(p, c, 3, s21), 0);
    assert_int_equal(ctrl_read(p, &t, 22, 10, 200), -1);
    assert_non_null(strstr(mola_last_error(), "(N, 22, 3)"));
    assert_int_equal(npy_write_f32(p, c, 2, s2), 0);
    assert_int_equal(ctrl_read(p, &t, 22, 10, 200), -1);
    /* lengths out of range */
    float *big = calloc(201 * 22 * 3, sizeof(float));
    big[1] = 1.0f;
    assert_int_equal(npy_write_f32(p, big, 3, slong), 0);
    assert_int_equal(ctrl_read(p, &t, 22, 10, 200), -1);
    assert_non_null(strstr(mola_last_error(), "range"));
    assert_int_equal(npy_write_f32(p, big, 3, sshort), 0);
    assert_int_equal(ctrl_read(p, &t, 22, 10, 200), -1);
    /* float64 */
    double *d = calloc(100 * 22 * 3, sizeof(double));
    d[1] = 1.0;
    assert_int_equal(npy_write(p, NPY_F64, d, 3, good), 0);
    assert_int_equal(ctrl_read(p, &t, 22, 10, 200), -1);
    assert_non_null(strstr(mola_last_error(), "float32"));
    free(d);
    free(big);
    free(c);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(grad_matches_torch),
        cmocka_unit_test(zero_norm_gradient),
        cmocka_unit_test(steps_quadratic),
        cmocka_unit_test(steps_constant),
        cmocka_unit_test(steps_time_travel),
        cmocka_unit_test(scale0_is_generation),
        cmocka_unit_test(step_size_schedule),
        cmocka_unit_test(repeat_parser),
        cmocka_unit_test(control_metrics),
        cmocka_unit_test(builders),
        cmocka_unit_test(control_files),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
