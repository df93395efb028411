/* test_convnet.c — the batched training forward/backward of ref/infer/convnet.c:
 * batched conv1d against the naive loops and the per-sequence kernels; the
 * walker that keeps every activation against ref/infer/vae.c (the same walker
 * forward-only, its buffers shared in turn); every gradient of the encoder (+ heads),
 * decoder and SAN discriminator against PyTorch autograd
 * (vectors/ref/train/, tools/make_train_vectors.py) to 1e-4; finite
 * differences on a tiny net. */
#include "testutil.h"

#include "infer/convnet.h"
#include "kernels/kernels.h"
#include "grad/kernels_backward.h"
#include "infer/model.h"

static float frand(mola_rng *r) { return (float)((double)(mola_rng_next(r) >> 40) / (double)(1 << 24) - 0.5); }

static void fill(float *x, size_t n, mola_rng *r, float s)
{
    for (size_t i = 0; i < n; i++) x[i] = s * frand(r);
}

/* (B, C, T) <-> (C, B, T) */
static void bct_to_cbt(float *out, const float *in, int B, int C, int T)
{
    for (int b = 0; b < B; b++)
        for (int c = 0; c < C; c++)
            memcpy(out + ((size_t)c * B + b) * T, in + ((size_t)b * C + c) * T, sizeof(float) * T);
}

/* ---- conv1d on a batch (kernels.h), against each sequence alone -------------------------------------------------- */

static void test_conv1d_batch(void **state)
{
    (void)state;
    mola_rng r;
    mola_rng_seed(&r, 1);
    struct { int Cin, B, T, Cout, K, s, p, d; } cases[] = {
        { 5, 3, 11, 4, 3, 1, 1, 1 }, { 6, 2, 16, 7, 4, 2, 1, 1 }, { 4, 3, 9, 4, 3, 1, 3, 3 },
        { 8, 2, 7, 5, 1, 1, 0, 1 }, { 3, 1, 12, 2, 3, 1, 9, 9 },
    };
    for (size_t ci = 0; ci < sizeof cases / sizeof cases[0]; ci++) {
        int Cin = cases[ci].Cin, B = cases[ci].B, T = cases[ci].T, Cout = cases[ci].Cout, K = cases[ci].K;
        int s = cases[ci].s, p = cases[ci].p, d = cases[ci].d;
        int To = conv1d_out_len(T, K, s, p, d);
        size_t ni = (size_t)Cin * B * T, no = (size_t)Cout * B * To, nw = (size_t)Cout * Cin * K;
        float *x = malloc(ni * 4), *w = malloc(nw * 4), *bias = malloc(Cout * 4), *y1 = malloc(no * 4),
              *y2 = malloc(no * 4), *y3 = malloc(no * 4), *dy = malloc(no * 4);
        float *scr = malloc(conv1d_buffer_size(Cin, B, T, K, s, p, d) * 4 + 64);
        float *scr1 = malloc((conv1d_buffer_size(Cin, 1, T, K, s, p, d) + 16) * 4);
        fill(x, ni, &r, 2);
        fill(w, nw, &r, 1);
        fill(bias, Cout, &r, 1);
        fill(dy, no, &r, 2);
        conv1d_naive(y1, x, w, bias, Cin, B, T, Cout, K, s, p, d);
        conv1d(y2, x, w, bias, Cin, B, T, Cout, K, s, p, d, scr);
        assert_close(y2, y1, no, 1e-6);
        /* each sequence alone through kernels.h's conv1d */
        float *xs = malloc((size_t)Cin * T * 4), *ys = malloc((size_t)Cout * To * 4);
        for (int b = 0; b < B; b++) {
            for (int c = 0; c < Cin; c++) memcpy(xs + (size_t)c * T, x + ((size_t)c * B + b) * T, T * 4);
            conv1d(ys, xs, w, bias, Cin, 1, T, Cout, K, s, p, d, scr1);
            for (int o = 0; o < Cout; o++) memcpy(y3 + ((size_t)o * B + b) * To, ys + (size_t)o * To, To * 4);
        }
        assert_close(y3, y1, no, 1e-6);
        /* backward: fast vs naive, both accumulating onto a non-zero start */
        float *dx1 = calloc(ni, 4), *dx2 = calloc(ni, 4), *dw1 = calloc(nw, 4), *dw2 = calloc(nw, 4),
              *db1 = calloc(Cout, 4), *db2 = calloc(Cout, 4);
        for (size_t i = 0; i < ni; i++) dx1[i] = dx2[i] = 0.25f;
        conv1d_backward_naive(dx1, dw1, db1, dy, x, w, Cin, B, T, Cout, K, s, p, d);
        conv1d_backward(dx2, dw2, db2, dy, x, w, Cin, B, T, Cout, K, s, p, d, scr);
        assert_close(dx2, dx1, ni, 1e-6);
        assert_close(dw2, dw1, nw, 1e-6);
        assert_close(db2, db1, Cout, 1e-6);
        /* and against kernels_backward.h per sequence (weight gradient summed over the batch) */
        float *dw3 = calloc(nw, 4), *db3 = calloc(Cout, 4);
        float *dys = malloc((size_t)Cout * To * 4), *dxs = malloc((size_t)Cin * T * 4);
        float *scrb = malloc((conv1d_buffer_size(Cin, 1, T, K, s, p, d) + 16) * 4);
        for (int b = 0; b < B; b++) {
            for (int c = 0; c < Cin; c++) memcpy(xs + (size_t)c * T, x + ((size_t)c * B + b) * T, T * 4);
            for (int o = 0; o < Cout; o++) memcpy(dys + (size_t)o * To, dy + ((size_t)o * B + b) * To, To * 4);
            memset(dxs, 0, (size_t)Cin * T * 4);
            conv1d_backward(dxs, dw3, db3, dys, xs, w, Cin, 1, T, Cout, K, s, p, d, scrb);
            for (int c = 0; c < Cin; c++)
                for (int t = 0; t < T; t++)
                    assert_true(fabsf(dxs[(size_t)c * T + t] + 0.25f - dx1[((size_t)c * B + b) * T + t]) < 1e-4f);
        }
        assert_close(dw3, dw1, nw, 1e-5);
        assert_close(db3, db1, Cout, 1e-5);
        free(x); free(w); free(bias); free(y1); free(y2); free(y3); free(dy); free(scr); free(scr1); free(xs);
        free(ys); free(dx1); free(dx2); free(dw1); free(dw2); free(db1); free(db2); free(dw3); free(db3);
        free(dys); free(dxs); free(scrb);
    }
}

/* ---- layers from a loaded model, with gradient buffers ----------------------- */

typedef struct {
    cn_layer l[MOLA_MAX_OPS];
    int n;
} layers;

static void from_model(layers *L, const mola_layer *ml, int n)
{
    L->n = n;
    for (int i = 0; i < n; i++) {
        cn_layer *l = &L->l[i];
        memset(l, 0, sizeof *l);
        l->op = ml[i].op;
        l->w = (float *)ml[i].w;
        l->b = (float *)ml[i].b;
        l->w2 = (float *)ml[i].w2;
        l->b2 = (float *)ml[i].b2;
        cn_param_desc d[4];
        int k = cn_op_params(&l->op, d);
        for (int j = 0; j < k; j++) *cn_grad_slot(l, d[j].slot) = calloc(d[j].n, sizeof(float));
    }
}

static void free_grads(layers *L)
{
    for (int i = 0; i < L->n; i++)
        for (int s = 0; s < 4; s++) free(*cn_grad_slot(&L->l[i], s));
}

/* Compare every gradient of L with grad.<name> of the vectors file. */
static double check_grads(layers *L, const safetensors *st)
{
    double worst = 0;
    char name[256];
    for (int i = 0; i < L->n; i++) {
        cn_param_desc d[4];
        int k = cn_op_params(&L->l[i].op, d);
        for (int j = 0; j < k; j++) {
            snprintf(name, sizeof name, "grad.%s%s", L->l[i].op.name, d[j].suffix);
            float *ref = NULL;
            if (st_get_f32(st, name, d[j].ndim, d[j].shape, &ref)) fail_msg("%s", mola_last_error());
            double e = tu_rel_err(*cn_grad_slot(&L->l[i], d[j].slot), ref, d[j].n);
            if (e > worst) worst = e;
            if (!(e <= 1e-4)) fail_msg("%s: relative error %.3g", name, e);
            free(ref);
        }
    }
    return worst;
}

static float *get(const safetensors *st, const char *name, int ndim, int64_t a, int64_t b, int64_t c)
{
    int64_t shape[3] = { a, b, c };
    float *out = NULL;
    if (st_get_f32(st, name, ndim, shape, &out)) fail_msg("%s", mola_last_error());
    return out;
}

static void test_grads_vs_torch(void **state)
{
    (void)state;
    mola_model m;
    if (mola_model_load(&m, "vectors/ref/train/model.safetensors", MOLA_LOAD_DISC)) fail_msg("%s", mola_last_error());
    safetensors st;
    if (st_open(&st, "vectors/ref/train/grads.safetensors")) fail_msg("%s", mola_last_error());
    const mola_config *c = &m.cfg;
    int B = 2, T = 16, L = T / 4, Z = c->latent_dim, W = c->width, Cm = mola_motion_channels(c);
    int Ce = mola_enc_in_channels(c);

    /* encoder: trunk + two single-layer head nets reading the trunk output */
    layers tr, hmu, hlv;
    from_model(&tr, m.enc, m.n_enc);
    from_model(&hmu, &m.enc_mu, 1);
    from_model(&hlv, &m.enc_logvar, 1);
    convnet ct, cmu, clv;
    assert_int_equal(convnet_init(&ct, tr.l, tr.n, Ce, B, T), 0);
    assert_int_equal(convnet_init(&cmu, hmu.l, 1, W, B, L), 0);
    assert_int_equal(convnet_init(&clv, hlv.l, 1, W, B, L), 0);
    float *x = get(&st, "enc_x", 3, B, Ce, T), *xc = malloc(sizeof(float) * Ce * B * T);
    bct_to_cbt(xc, x, B, Ce, T);
    const float *h = convnet_forward(&ct, xc, B, T);
    assert_int_equal(ct.T[ct.n], L);
    const float *mu = convnet_forward(&cmu, h, B, L), *lv = convnet_forward(&clv, h, B, L);
    float *ref = get(&st, "enc_mu", 3, B, Z, L), *refc = malloc(sizeof(float) * Cm * B * T);
    bct_to_cbt(refc, ref, B, Z, L);
    assert_close(mu, refc, (size_t)Z * B * L, 1e-5);
    free(ref);
    ref = get(&st, "enc_logvar", 3, B, Z, L);
    bct_to_cbt(refc, ref, B, Z, L);
    assert_close(lv, refc, (size_t)Z * B * L, 1e-5);
    free(ref);
    float *r1 = get(&st, "enc_r_mu", 3, B, Z, L), *r2 = get(&st, "enc_r_logvar", 3, B, Z, L);
    float *r1c = malloc(sizeof(float) * Z * B * L), *r2c = malloc(sizeof(float) * Z * B * L);
    bct_to_cbt(r1c, r1, B, Z, L);
    bct_to_cbt(r2c, r2, B, Z, L);
    float *dh = calloc((size_t)W * B * L, sizeof(float)), *dx = calloc((size_t)Ce * B * T, sizeof(float));
    convnet_backward(&cmu, dh, r1c, NULL, 1);
    convnet_backward(&clv, dh, r2c, NULL, 1);
    convnet_backward(&ct, dx, dh, NULL, 1);
    ref = get(&st, "enc_dx", 3, B, Ce, T);
    bct_to_cbt(refc, ref, B, Ce, T);
    double e = tu_rel_err(dx, refc, (size_t)Ce * B * T);
    printf("# encoder: dx rel err %.3g\n", e);
    assert_true(e <= 1e-4);
    free(ref);
    double ge = check_grads(&tr, &st);
    double g2 = check_grads(&hmu, &st), g3 = check_grads(&hlv, &st);
    printf("# encoder: worst weight-gradient rel err %.3g (trunk), %.3g / %.3g (heads)\n", ge, g2, g3);

    /* decoder */
    layers dl;
    from_model(&dl, m.dec, m.n_dec);
    convnet cd;
    assert_int_equal(convnet_init(&cd, dl.l, dl.n, Z, B, L), 0);
    float *z = get(&st, "dec_z", 3, B, Z, L), *zc = malloc(sizeof(float) * Z * B * L);
    bct_to_cbt(zc, z, B, Z, L);
    const float *y = convnet_forward(&cd, zc, B, L);
    ref = get(&st, "dec_out", 3, B, Cm, T);
    bct_to_cbt(refc, ref, B, Cm, T);
    assert_close(y, refc, (size_t)Cm * B * T, 1e-5);
    free(ref);
    float *r = get(&st, "dec_r", 3, B, Cm, T), *rc = malloc(sizeof(float) * Cm * B * T);
    bct_to_cbt(rc, r, B, Cm, T);
    float *dz = calloc((size_t)Z * B * L, sizeof(float));
    convnet_backward(&cd, dz, rc, NULL, 1);
    ref = get(&st, "dec_dz", 3, B, Z, L);
    bct_to_cbt(refc, ref, B, Z, L);
    e = tu_rel_err(dz, refc, (size_t)Z * B * L);
    printf("# decoder: dz rel err %.3g\n", e);
    assert_true(e <= 1e-4);
    free(ref);
    ge = check_grads(&dl, &st);
    printf("# decoder: worst weight-gradient rel err %.3g\n", ge);

    /* discriminator with the SAN split */
    layers sl;
    from_model(&sl, m.disc, m.n_disc);
    convnet cs;
    assert_int_equal(convnet_init(&cs, sl.l, sl.n, Cm, B, T), 0);
    float *xd = get(&st, "disc_x", 3, B, Cm, T), *xdc = malloc(sizeof(float) * Cm * B * T);
    bct_to_cbt(xdc, xd, B, Cm, T);
    const float *f = convnet_forward(&cs, xdc, B, T);
    ref = get(&st, "disc_out", 3, B, W, L);
    bct_to_cbt(refc, ref, B, W, L);
    assert_close(f, refc, (size_t)W * B * L, 1e-5);
    free(ref);
    float *rf = get(&st, "disc_r_fun", 3, B, W, L), *rd = get(&st, "disc_r_dir", 3, B, W, L);
    float *rfc = malloc(sizeof(float) * W * B * L), *rdc = malloc(sizeof(float) * W * B * L);
    bct_to_cbt(rfc, rf, B, W, L);
    bct_to_cbt(rdc, rd, B, W, L);
    float *dxd = calloc((size_t)Cm * B * T, sizeof(float));
    convnet_backward(&cs, dxd, rfc, rdc, 1);
    ref = get(&st, "disc_dx", 3, B, Cm, T);
    bct_to_cbt(refc, ref, B, Cm, T);
    e = tu_rel_err(dxd, refc, (size_t)Cm * B * T);
    printf("# discriminator: dx rel err %.3g\n", e);
    assert_true(e <= 1e-4);
    free(ref);
    ge = check_grads(&sl, &st);
    printf("# discriminator: worst weight-gradient rel err %.3g\n", ge);

    /* weight_grads = 0 leaves the gradients alone and gives the same input gradient */
    float *dxd2 = calloc((size_t)Cm * B * T, sizeof(float));
    float g0 = sl.l[0].gw[0];
    convnet_backward(&cs, dxd2, rfc, rdc, 0);
    assert_true(sl.l[0].gw[0] == g0);
    assert_close(dxd2, dxd, (size_t)Cm * B * T, 1e-7);

    free(x); free(xc); free(refc); free(r1); free(r2); free(r1c); free(r2c); free(dh); free(dx); free(z); free(zc);
    free(r); free(rc); free(dz); free(xd); free(xdc); free(rf); free(rd); free(rfc); free(rdc); free(dxd);
    free(dxd2);
    convnet_free(&ct); convnet_free(&cmu); convnet_free(&clv); convnet_free(&cd); convnet_free(&cs);
    free_grads(&tr); free_grads(&hmu); free_grads(&hlv); free_grads(&dl); free_grads(&sl);
    st_close(&st);
    mola_model_free(&m);
}

/* ---- inference equals ref/infer/vae.c -------------------------------------------------- */

static void test_matches_vae(void **state)
{
    (void)state;
    mola_model m;
    if (mola_model_load(&m, "vectors/ref/small/model.safetensors", 0)) fail_msg("%s", mola_last_error());
    const mola_config *c = &m.cfg;
    int B = 3, T = 24, L = T / 4, Z = c->latent_dim, Cm = mola_motion_channels(c), Ce = mola_enc_in_channels(c);
    mola_rng r;
    mola_rng_seed(&r, 5);
    float *motion = malloc(sizeof(float) * B * T * Cm); /* (B, T, Cm) */
    fill(motion, (size_t)B * T * Cm, &r, 3);
    layers tr, hmu, dl;
    from_model(&tr, m.enc, m.n_enc);
    from_model(&hmu, &m.enc_mu, 1);
    from_model(&dl, m.dec, m.n_dec);
    convnet ct, cmu, cd;
    assert_int_equal(convnet_init(&ct, tr.l, tr.n, Ce, B, T), 0);
    assert_int_equal(convnet_init(&cmu, hmu.l, 1, c->width, B, L), 0);
    assert_int_equal(convnet_init(&cd, dl.l, dl.n, Z, B, L), 0);
    float *xin = malloc(sizeof(float) * Ce * B * T);
    for (int i = 0; i < Ce; i++)
        for (int b = 0; b < B; b++)
            for (int t = 0; t < T; t++)
                xin[((size_t)i * B + b) * T + t] = motion[((size_t)b * T + t) * Cm + mola_enc_channel(c, i)];
    const float *mu = convnet_forward(&cmu, convnet_forward(&ct, xin, B, T), B, L);
    const float *y = convnet_forward(&cd, mu, B, L);
    float *mu1 = malloc(sizeof(float) * Z * L), *y1 = malloc(sizeof(float) * T * Cm);
    for (int b = 0; b < B; b++) {
        assert_int_equal(mola_vae_encode(&m, mu1, NULL, motion + (size_t)b * T * Cm, T), 0);
        double worst = 0;
        for (int zc = 0; zc < Z; zc++)
            for (int t = 0; t < L; t++) {
                double d = fabs(mu1[zc * L + t] - mu[((size_t)zc * B + b) * L + t]);
                if (d > worst) worst = d;
            }
        assert_true(worst <= 1e-5 * (1 + fabs(mu1[0])));
        /* decoder of convnet's own mu vs vae.c on the same latent */
        float *zb = malloc(sizeof(float) * Z * L);
        for (int zc = 0; zc < Z; zc++) memcpy(zb + zc * L, mu + ((size_t)zc * B + b) * L, L * 4);
        assert_int_equal(mola_vae_decode(&m, y1, zb, L, 0), 0);
        worst = 0;
        double big = 0;
        for (int ch = 0; ch < Cm; ch++)
            for (int t = 0; t < T; t++) {
                double d = fabs(y1[(size_t)t * Cm + ch] - y[((size_t)ch * B + b) * T + t]);
                if (d > worst) worst = d;
                if (fabs(y1[(size_t)t * Cm + ch]) > big) big = fabs(y1[(size_t)t * Cm + ch]);
            }
        assert_true(worst <= 1e-5 * big);
        free(zb);
    }
    free(motion); free(xin); free(mu1); free(y1);
    convnet_free(&ct); convnet_free(&cmu); convnet_free(&cd);
    free_grads(&tr); free_grads(&hmu); free_grads(&dl);
    mola_model_free(&m);
}

/* ---- finite differences on a tiny net ------------------------------------------------ */

static double tiny_loss(convnet *cn, const float *x, const float *rf, const float *rd, int B, int T)
{
    const float *y = convnet_forward(cn, x, B, T);
    size_t n = (size_t)cn->C[cn->n] * B * cn->T[cn->n];
    double s = 0;
    for (size_t i = 0; i < n; i++) s += (double)y[i] * (rf[i] + rd[i]); /* fun == dir in value */
    return s;
}

static void test_finite_differences(void **state)
{
    (void)state;
    mola_rng r;
    mola_rng_seed(&r, 9);
    /* conv k3 -> leaky -> resblock(d2) -> conv k4 s2 -> upsample -> relu-resblock -> SANconv k3 */
    mola_op ops[7];
    memset(ops, 0, sizeof ops);
    int C0 = 3, C = 4, B = 2, T = 8;
    ops[0] = (mola_op){ MOLA_OP_CONV1D, C0, C, 3, 1, 1, 1, 0, "c0" };
    ops[1] = (mola_op){ MOLA_OP_ACT, C, C, 0, 0, 0, 0, MOLA_ACT_LEAKY, "" };
    ops[2] = (mola_op){ MOLA_OP_RESBLOCK, C, C, 3, 1, 2, 2, MOLA_ACT_LEAKY, "r2" };
    ops[3] = (mola_op){ MOLA_OP_CONV1D, C, C, 4, 2, 1, 1, 0, "c3" };
    ops[4] = (mola_op){ MOLA_OP_UPSAMPLE, C, C, 0, 0, 0, 0, 0, "" };
    ops[5] = (mola_op){ MOLA_OP_RESBLOCK, C, C, 3, 1, 1, 1, MOLA_ACT_RELU, "r5" };
    ops[6] = (mola_op){ MOLA_OP_SANCONV, C, C, 3, 1, 1, 1, 0, "san" };
    layers L;
    L.n = 7;
    for (int i = 0; i < 7; i++) {
        cn_layer *l = &L.l[i];
        memset(l, 0, sizeof *l);
        l->op = ops[i];
        cn_param_desc d[4];
        int k = cn_op_params(&ops[i], d);
        for (int j = 0; j < k; j++) {
            float *p = malloc(d[j].n * sizeof(float));
            fill(p, d[j].n, &r, 1.2f);
            if (ops[i].kind == MOLA_OP_SANCONV && d[j].slot == 2)
                for (size_t q = 0; q < d[j].n; q++) p[q] += 1.0f; /* scale around 1 */
            *cn_param_slot(l, d[j].slot) = p;
            *cn_grad_slot(l, d[j].slot) = calloc(d[j].n, sizeof(float));
        }
    }
    convnet cn;
    assert_int_equal(convnet_init(&cn, L.l, L.n, C0, B, T), 0);
    size_t ni = (size_t)C0 * B * T, no = (size_t)C * B * T;
    float *x = malloc(ni * 4), *rf = malloc(no * 4), *rd = malloc(no * 4), *dx = calloc(ni, 4);
    fill(x, ni, &r, 2);
    fill(rf, no, &r, 2);
    fill(rd, no, &r, 2);
    tiny_loss(&cn, x, rf, rd, B, T);
    convnet_backward(&cn, dx, rf, rd, 1);
    /* loss = sum(fun*rf) + sum(dir*rd); the stop-gradients make the x, b,
     * scale gradients see only rf and W see only rd.  FD of the full loss
     * therefore checks the SUM of both paths: compare against a second
     * backward with swapped roles where each path's gradient is complete:
     * for x, b, scale (fun only) use rd = rf... simpler: check FD of the
     * loss built from rf alone against the x/b/scale gradients, and of rd
     * alone against the W gradient of the SAN layer; every other layer sees
     * only the fun path. */
    const float eps = 1e-3f;
    double worst = 0;
    float *zero = calloc(no, 4);
    /* fun path only: rd = 0 in the loss, recompute gradients */
    for (int i = 0; i < L.n; i++)
        for (int s = 0; s < 4; s++) {
            cn_param_desc d[4];
            int k = cn_op_params(&L.l[i].op, d);
            for (int j = 0; j < k; j++) memset(*cn_grad_slot(&L.l[i], d[j].slot), 0, d[j].n * 4);
        }
    memset(dx, 0, ni * 4);
    tiny_loss(&cn, x, rf, zero, B, T);
    convnet_backward(&cn, dx, rf, zero, 1);
    /* input gradient */
    for (size_t q = 0; q < ni; q += 3) {
        float keep = x[q];
        x[q] = keep + eps;
        double lp = tiny_loss(&cn, x, rf, zero, B, T);
        x[q] = keep - eps;
        double lm = tiny_loss(&cn, x, rf, zero, B, T);
        x[q] = keep;
        double fd = (lp - lm) / (2 * eps), e = fabs(fd - dx[q]) / (1 + fabs(fd));
        if (e > worst) worst = e;
    }
    /* every parameter of every layer except the SAN weight (fun path: no W gradient) */
    for (int i = 0; i < L.n; i++) {
        cn_param_desc d[4];
        int k = cn_op_params(&L.l[i].op, d);
        for (int j = 0; j < k; j++) {
            float *p = *cn_param_slot(&L.l[i], d[j].slot), *g = *cn_grad_slot(&L.l[i], d[j].slot);
            int san_w = L.l[i].op.kind == MOLA_OP_SANCONV && d[j].slot == 0;
            for (size_t q = 0; q < d[j].n; q += 2) {
                float keep = p[q];
                p[q] = keep + eps;
                double lp = tiny_loss(&cn, x, rf, zero, B, T);
                p[q] = keep - eps;
                double lm = tiny_loss(&cn, x, rf, zero, B, T);
                p[q] = keep;
                double fd = (lp - lm) / (2 * eps);
                if (san_w) { /* no gradient through stopgrad(W_hat) */
                    assert_true(g[q] == 0.0f);
                    continue;
                }
                double e = fabs(fd - g[q]) / (1 + fabs(fd));
                if (e > worst) worst = e;
                if (!(e < 2e-2)) fail_msg("layer %d slot %d [%zu]: fd %.6g analytic %.6g", i, d[j].slot, q, fd, g[q]);
            }
        }
    }
    /* dir path: only the SAN weight gets a gradient, from rd */
    cn_layer *san = &L.l[6];
    memset(san->gw, 0, sizeof(float) * C * C * 3);
    tiny_loss(&cn, x, zero, rd, B, T);
    convnet_backward(&cn, NULL, zero, rd, 1);
    for (int q = 0; q < C * C * 3; q++) {
        float keep = san->w[q];
        san->w[q] = keep + eps;
        double lp = tiny_loss(&cn, x, zero, rd, B, T);
        san->w[q] = keep - eps;
        double lm = tiny_loss(&cn, x, zero, rd, B, T);
        san->w[q] = keep;
        double fd = (lp - lm) / (2 * eps), e = fabs(fd - san->gw[q]) / (1 + fabs(fd));
        if (e > worst) worst = e;
        if (!(e < 2e-2)) fail_msg("SAN W[%d]: fd %.6g analytic %.6g", q, fd, san->gw[q]);
    }
    printf("# finite differences: worst relative error %.3g (eps %g)\n", worst, eps);
    assert_true(worst < 2e-2);
    for (int i = 0; i < L.n; i++)
        for (int s = 0; s < 4; s++) {
            free(*cn_param_slot(&L.l[i], s));
            free(*cn_grad_slot(&L.l[i], s));
        }
    free(x); free(rf); free(rd); free(dx); free(zero);
    convnet_free(&cn);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_conv1d_batch),
        cmocka_unit_test(test_grads_vs_torch),
        cmocka_unit_test(test_matches_vae),
        cmocka_unit_test(test_finite_differences),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
