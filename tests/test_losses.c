/* test_losses.c — every training loss and its gradient against torch autograd
 * (vectors/ref/losses/, made by tools/make_loss_vectors.py). */
#include "testutil.h"
#include "train/losses.h"

enum { ROWS = 40, C = 264 };

static double value(int i)
{
    tensor t;
    assert_int_equal(npy_read("vectors/ref/losses/values.npy", &t), 0);
    double v = ((double *)t.data)[i];
    tensor_free(&t);
    return v;
}

static void check_value(double got, double want)
{
    if (!(fabs(got - want) <= 1e-5 * fabs(want) + 1e-7)) fail_msg("loss %.9g, torch %.9g", got, want);
}

static void motion_losses(void **state)
{
    tensor tp, tg, td;
    float *pred = tu_load("ref/losses/pred.npy", &tp), *gt = tu_load("ref/losses/gt.npy", &tg);
    static float grad[ROWS * C];
    const char *files[3] = { "ref/losses/d_recon.npy", "ref/losses/d_vel.npy", "ref/losses/d_bce.npy" };
    for (int k = 0; k < 3; k++) {
        memset(grad, 0, sizeof grad);
        double l = k == 0   ? loss_smooth_l1_masked(grad, pred, gt, ROWS, C, 0, 263, 1.0f)
                   : k == 1 ? loss_smooth_l1_masked(grad, pred, gt, ROWS, C, 4, 67, 1.0f)
                            : loss_flag_bce(grad, pred, gt, ROWS, C, 1.0f);
        check_value(l, value(k));
        float *want = tu_load(files[k], &td);
        assert_close(grad, want, ROWS * C, 1e-5);
        tensor_free(&td);
    }
    /* the weight scales the gradient, not the value */
    memset(grad, 0, sizeof grad);
    double l = loss_smooth_l1_masked(grad, pred, gt, ROWS, C, 0, 263, 0.5f);
    check_value(l, value(0));
    float *want = tu_load("ref/losses/d_recon.npy", &td);
    for (int i = 0; i < ROWS * C; i++) assert_true(fabsf(grad[i] - 0.5f * want[i]) <= 1e-9f + 1e-6f * fabsf(want[i]));
    tensor_free(&td);
    /* padded frames (flag 0) contribute no gradient */
    for (int r = 30; r < ROWS; r++)
        for (int c = 0; c < 263; c++) assert_true(grad[r * C + c] == 0.0f);
    tensor_free(&tp);
    tensor_free(&tg);
}

static void kl_mse_san(void **state)
{
    tensor a, b, c, d;
    float *mu = tu_load("ref/losses/mu.npy", &a), *lv = tu_load("ref/losses/logvar.npy", &b);
    static float dmu[768], dlv[768];
    memset(dmu, 0, sizeof dmu);
    memset(dlv, 0, sizeof dlv);
    check_value(loss_kl(dmu, dlv, mu, lv, 768, 1.0f), value(3));
    float *w1 = tu_load("ref/losses/d_mu.npy", &c), *w2 = tu_load("ref/losses/d_logvar.npy", &d);
    assert_close(dmu, w1, 768, 1e-5);
    assert_close(dlv, w2, 768, 1e-5);
    tensor_free(&a); tensor_free(&b); tensor_free(&c); tensor_free(&d);

    float *p = tu_load("ref/losses/mse_pred.npy", &a), *t = tu_load("ref/losses/mse_target.npy", &b);
    static float dp[500];
    memset(dp, 0, sizeof dp);
    check_value(loss_mse(dp, p, t, 500, 1.0f), value(4));
    assert_close(dp, tu_load("ref/losses/d_mse.npy", &c), 500, 1e-5);
    tensor_free(&a); tensor_free(&b); tensor_free(&c);

    float *fun = tu_load("ref/losses/san_fun.npy", &a), *dir = tu_load("ref/losses/san_dir.npy", &b);
    const char *names[3] = { "san_real", "san_fake", "san_gen" };
    static float df[1024], dd[1024];
    for (int k = 0; k < 3; k++) {
        char f1[96], f2[96];
        memset(df, 0, sizeof df);
        memset(dd, 0, sizeof dd);
        check_value(loss_san(df, dd, fun, dir, 1024, k, 1.0f), value(5 + k));
        snprintf(f1, sizeof f1, "ref/losses/d_fun_%s.npy", names[k]);
        snprintf(f2, sizeof f2, "ref/losses/d_dir_%s.npy", names[k]);
        assert_close(df, tu_load(f1, &c), 1024, 1e-6);
        assert_close(dd, tu_load(f2, &d), 1024, 1e-6);
        tensor_free(&c);
        tensor_free(&d);
    }
    tensor_free(&a);
    tensor_free(&b);
}

int main(void)
{
    const struct CMUnitTest tests[] = { cmocka_unit_test(motion_losses), cmocka_unit_test(kl_mse_san) };
    return cmocka_run_group_tests_name("losses", tests, NULL, NULL);
}
