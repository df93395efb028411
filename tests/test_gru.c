/* test_gru.c — ref/text/gru.c: the bidirectional GRU's forward and backward
 * against torch.nn.GRU autograd (tools/make_gru_vectors.py, bigru.safetensors:
 * lengths 6, 3, 1 with pack_padded_sequence) to 1e-4 relative, and against
 * central finite differences of the C forward itself. */
#include "testutil.h"

#include "text/gru.h"

#define FILE_ "vectors/ref/gru/bigru.safetensors"

static safetensors st;

static float *get(const char *name, size_t n)
{
    const st_tensor *t = st_find(&st, name);
    if (!t) fail_msg("%s: no tensor %s", FILE_, name);
    if ((size_t)t->size != n) fail_msg("%s: %s has %lld values, expected %zu", FILE_, name, (long long)t->size, n);
    float *p = malloc(n * sizeof(float));
    memcpy(p, t->data, n * sizeof(float));
    return p;
}

enum { In = 5, H = 4, B = 3, S = 6 };
static const char *names[8] = { "weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0",
                                "weight_ih_l0_reverse", "weight_hh_l0_reverse", "bias_ih_l0_reverse",
                                "bias_hh_l0_reverse" };
static const size_t sizes[4] = { 3 * H * In, 3 * H * H, 3 * H, 3 * H };

typedef struct {
    float *x, *h0, *dcat, *cat_ref, *gx_ref, *gh0_ref;
    float *wt[8], *gw_ref[8];
    int steps[B];
    evaluator_gru w[2];
    evaluator_gru_acts g[2];
} fixture;

static void gacts(evaluator_gru_acts *g)
{
    g->xg = calloc((size_t)B * S * 3 * H, sizeof(float));
    g->hg = calloc((size_t)S * B * 3 * H, sizeof(float));
    g->gates = calloc((size_t)S * B * 3 * H, sizeof(float));
    g->h = calloc((size_t)(S + 1) * B * H, sizeof(float));
    g->hbuf = calloc((size_t)B * H, sizeof(float));
    g->gbuf = calloc((size_t)B * 3 * H, sizeof(float));
}

static void gacts_free(evaluator_gru_acts *g)
{
    free(g->xg);
    free(g->hg);
    free(g->gates);
    free(g->h);
    free(g->hbuf);
    free(g->gbuf);
}

static void load(fixture *f)
{
    memset(f, 0, sizeof *f);
    if (st_open(&st, FILE_)) fail_msg("%s", mola_last_error());
    f->x = get("x", B * S * In);
    f->h0 = get("h0", 2 * H);
    f->dcat = get("dcat", B * 2 * H);
    f->cat_ref = get("cat", B * 2 * H);
    f->gx_ref = get("grad.x", B * S * In);
    f->gh0_ref = get("grad.h0", 2 * H);
    float *lens = get("lens", B);
    for (int b = 0; b < B; b++) f->steps[b] = (int)lens[b];
    free(lens);
    char n[80];
    for (int i = 0; i < 8; i++) {
        snprintf(n, sizeof n, "gru.%s", names[i]);
        f->wt[i] = get(n, sizes[i % 4]);
        snprintf(n, sizeof n, "grad.gru.%s", names[i]);
        f->gw_ref[i] = get(n, sizes[i % 4]);
    }
    for (int d = 0; d < 2; d++) {
        f->w[d].w_ih = f->wt[4 * d];
        f->w[d].w_hh = f->wt[4 * d + 1];
        f->w[d].b_ih = f->wt[4 * d + 2];
        f->w[d].b_hh = f->wt[4 * d + 3];
        gacts(&f->g[d]);
    }
    st_close(&st);
}

static void unload(fixture *f)
{
    free(f->x);
    free(f->h0);
    free(f->dcat);
    free(f->cat_ref);
    free(f->gx_ref);
    free(f->gh0_ref);
    for (int i = 0; i < 8; i++) {
        free(f->wt[i]);
        free(f->gw_ref[i]);
    }
    gacts_free(&f->g[0]);
    gacts_free(&f->g[1]);
}

static double loss_of(fixture *f)
{
    float cat[B * 2 * H];
    gru_bi_forward(f->g, cat, f->w, f->h0, f->x, f->steps, B, S, In, H);
    double l = 0;
    for (int i = 0; i < B * 2 * H; i++) l += (double)cat[i] * f->dcat[i];
    return l;
}

static void test_forward_backward_vs_torch(void **state)
{
    (void)state;
    fixture f;
    load(&f);
    float cat[B * 2 * H];
    gru_bi_forward(f.g, cat, f.w, f.h0, f.x, f.steps, B, S, In, H);
    assert_close(cat, f.cat_ref, B * 2 * H, 1e-5);
    float *gw[8], gx[B * S * In], gh0[2 * H];
    memset(gx, 0, sizeof gx);
    memset(gh0, 0, sizeof gh0);
    evaluator_gru dw[2];
    for (int i = 0; i < 8; i++) gw[i] = calloc(sizes[i % 4], sizeof(float));
    for (int d = 0; d < 2; d++) {
        dw[d].w_ih = gw[4 * d];
        dw[d].w_hh = gw[4 * d + 1];
        dw[d].b_ih = gw[4 * d + 2];
        dw[d].b_hh = gw[4 * d + 3];
    }
    assert_int_equal(gru_bi_backward(gx, dw, gh0, f.dcat, f.g, f.w, f.x, f.steps, B, S, In, H), 0);
    double worst = 0;
    for (int i = 0; i < 8; i++) {
        double e = tu_rel_err(gw[i], f.gw_ref[i], sizes[i % 4]);
        if (!(e <= 1e-4)) fail_msg("grad %s: relative error %.3g", names[i], e);
        if (e > worst) worst = e;
    }
    assert_close(gx, f.gx_ref, B * S * In, 1e-4);
    assert_close(gh0, f.gh0_ref, 2 * H, 1e-4);
    printf("# bigru vs torch autograd: cat %.3g, weights' gradients worst %.3g, dx %.3g, dh0 %.3g\n",
           tu_rel_err(cat, f.cat_ref, B * 2 * H), worst, tu_rel_err(gx, f.gx_ref, B * S * In),
           tu_rel_err(gh0, f.gh0_ref, 2 * H));
    /* padding positions get no gradient (row 2 has one step) */
    for (int t = 1; t < S; t++)
        for (int k = 0; k < In; k++) assert_true(gx[(2 * S + t) * In + k] == 0.0f);
    /* accumulation: a second backward doubles every gradient */
    float gx2[B * S * In];
    memcpy(gx2, gx, sizeof gx);
    assert_int_equal(gru_bi_backward(gx2, dw, gh0, f.dcat, f.g, f.w, f.x, f.steps, B, S, In, H), 0);
    for (int i = 0; i < B * S * In; i++) assert_true(fabsf(gx2[i] - 2 * gx[i]) <= 1e-6f * (1 + fabsf(gx[i])));
    for (int i = 0; i < 8; i++) free(gw[i]);
    unload(&f);
}

/* central differences of the float forward (step 1e-2: the loss is smooth
 * and O(1), float rounding ~1e-7 / 1e-2) against the analytic gradient */
static void test_finite_differences(void **state)
{
    (void)state;
    fixture f;
    load(&f);
    float *gw[8], gx[B * S * In], gh0[2 * H];
    memset(gx, 0, sizeof gx);
    memset(gh0, 0, sizeof gh0);
    evaluator_gru dw[2];
    for (int i = 0; i < 8; i++) gw[i] = calloc(sizes[i % 4], sizeof(float));
    for (int d = 0; d < 2; d++) {
        dw[d].w_ih = gw[4 * d];
        dw[d].w_hh = gw[4 * d + 1];
        dw[d].b_ih = gw[4 * d + 2];
        dw[d].b_hh = gw[4 * d + 3];
    }
    loss_of(&f);
    assert_int_equal(gru_bi_backward(gx, dw, gh0, f.dcat, f.g, f.w, f.x, f.steps, B, S, In, H), 0);
    const float eps = 1e-2f;
    double maxerr = 0;
    struct {
        float *p, *g;
        size_t n;
    } list[] = { { f.x, gx, B * S * In }, { f.h0, gh0, 2 * H }, { f.wt[1], gw[1], sizes[1] },
                 { f.wt[3], gw[3], sizes[3] }, { f.wt[4], gw[4], sizes[0] }, { f.wt[6], gw[6], sizes[2] } };
    for (size_t k = 0; k < sizeof list / sizeof list[0]; k++)
        for (size_t i = 0; i < list[k].n; i += 3) {
            float keep = list[k].p[i];
            list[k].p[i] = keep + eps;
            double lp = loss_of(&f);
            list[k].p[i] = keep - eps;
            double lm = loss_of(&f);
            list[k].p[i] = keep;
            double fd = (lp - lm) / (2 * eps), e = fabs(fd - list[k].g[i]) / (1e-2 + fabs(fd));
            if (e > maxerr) maxerr = e;
        }
    printf("# bigru finite differences (float, step %g): worst relative error %.3g\n", eps, maxerr);
    if (!(maxerr < 2e-2)) fail_msg("finite differences: worst relative error %.3g", maxerr);
    for (int i = 0; i < 8; i++) free(gw[i]);
    unload(&f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_forward_backward_vs_torch),
        cmocka_unit_test(test_finite_differences),
    };
    return cmocka_run_group_tests_name("gru", tests, NULL, NULL);
}
