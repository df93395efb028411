/* test_optim.c — AdamW and the LR schedules against torch.optim (vectors/ref/optim/,
 * made by tools/make_optim_vectors.py). */
#include "testutil.h"
#include "train/optim.h"

static void adamw_matches_torch(void **state)
{
    tensor tp0, tg, tp, tm, tv;
    float *p0 = tu_load("ref/optim/adamw_p0.npy", &tp0);   // (3, 17)
    float *g = tu_load("ref/optim/adamw_grads.npy", &tg);  // (5, 3, 17)
    float *pe = tu_load("ref/optim/adamw_params.npy", &tp); // (5, 3, 17) after each step
    float *me = tu_load("ref/optim/adamw_m.npy", &tm);
    float *ve = tu_load("ref/optim/adamw_v.npy", &tv);
    size_t n = 3 * 17;
    float w[51];
    memcpy(w, p0, sizeof w);
    param_set s = { 0 };
    int64_t shape[2] = { 3, 17 };
    assert_int_equal(param_set_add(&s, "w", w, 2, shape), 0);
    assert_int_equal(param_set_add(&s, "w", w, 2, shape), -1); /* duplicate names are refused */
    adamw o;
    adamw_init(&o, 2e-4, 0.9, 0.99, 1e-8, 0.01);
    for (int i = 0; i < 5; i++) {
        memcpy(s.p[0].grad, g + i * n, n * sizeof(float));
        adamw_step(&o, &s);
        assert_close(s.p[0].m, me + i * n, n, 1e-6);
        assert_close(s.p[0].v, ve + i * n, n, 1e-6);
        /* the update is ~2e-4 of a unit-size value: compare the step itself */
        float step_c[51], step_t[51];
        for (size_t k = 0; k < n; k++) {
            float prev = i ? pe[(i - 1) * n + k] : p0[k];
            step_c[k] = w[k] - prev;
            step_t[k] = pe[i * n + k] - prev;
        }
        assert_close(step_c, step_t, n, 1e-3);
        assert_close(w, pe + i * n, n, 1e-6);
    }
    assert_int_equal(o.step, 5);
    param_set_free(&s);
    tensor_free(&tp0); tensor_free(&tg); tensor_free(&tp); tensor_free(&tm); tensor_free(&tv);
}

static void schedules_match_torch(void **state)
{
    tensor ti, tl;
    assert_int_equal(npy_read("vectors/ref/optim/lr_multistep_its.npy", &ti), 0);
    assert_int_equal(npy_read("vectors/ref/optim/lr_multistep.npy", &tl), 0);
    long milestones[1] = { 10000 };
    for (int64_t i = 0; i < ti.size; i++) {
        long it = (long)((int64_t *)ti.data)[i];
        double want = ((double *)tl.data)[i];
        double got = lr_multistep(it, 1e-4, 10, milestones, 1, 0.1);
        assert_true(fabs(got - want) <= 1e-9 * want);
    }
    tensor_free(&ti);
    tensor_free(&tl);
    assert_int_equal(npy_read("vectors/ref/optim/lr_cosine_its.npy", &ti), 0);
    assert_int_equal(npy_read("vectors/ref/optim/lr_cosine.npy", &tl), 0);
    for (int64_t i = 0; i < ti.size; i++) {
        long it = (long)((int64_t *)ti.data)[i];
        double want = ((double *)tl.data)[i];
        double got = lr_cosine(it, 1e-4, 100, 100000, 1e-8, 1e-6);
        assert_true(fabs(got - want) <= 1e-6 * want);
    }
    tensor_free(&ti);
    tensor_free(&tl);
}

static void clipping(void **state)
{
    float w[4] = { 0 };
    param_set s = { 0 };
    int64_t shape[1] = { 4 };
    assert_int_equal(param_set_add(&s, "w", w, 1, shape), 0);
    float g[4] = { 3, 4, 0, 0 };
    memcpy(s.p[0].grad, g, sizeof g);
    double norm = clip_grad_norm(&s, 1.0);
    assert_true(fabs(norm - 5.0) < 1e-9);
    assert_true(fabs(s.p[0].grad[0] - 0.6f) < 1e-5 && fabs(s.p[0].grad[1] - 0.8f) < 1e-5);
    param_set_free(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(adamw_matches_torch),
        cmocka_unit_test(schedules_match_torch),
        cmocka_unit_test(clipping),
    };
    return cmocka_run_group_tests_name("optim", tests, NULL, NULL);
}
