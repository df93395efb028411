/* test_kernels_backward.c — the backward passes of ref/grad/kernels_backward.h.
 *
 * (a) Against PyTorch autograd: vectors/ref/kernels/<case>_d<name>.npy are
 *     d/d<name> of sum(out * dout) for the forward of <case>, written by
 *     tools/make_kernel_vectors.py; every naive and sgemm backward must match
 *     them to 1e-4 relative, and must accumulate (a second call doubles).
 * (b) Against central finite differences of double-precision naive forwards
 *     written here (independent of kernels.c), for small random problems.
 */
#include "testutil.h"

#include "kernels/kernels.h"
#include "grad/kernels_backward.h"

#define TOL 1e-4

static double worst;

static void report(const char *what)
{
    print_message("%-26s max relative error %.3g\n", what, worst);
    worst = 0;
}

static void check(const char *cas, const char *what, const float *got, const float *ref, size_t n, double tol)
{
    double e = tu_rel_err(got, ref, n);
    if (e > worst) worst = e;
    if (!(e <= tol)) fail_msg("%s %s: relative error %.3g above %.3g", cas, what, e, tol);
}

static float *load(const char *cas, const char *name, tensor *t)
{
    char rel[256];
    snprintf(rel, sizeof rel, "ref/kernels/%s_%s.npy", cas, name);
    return tu_load(rel, t);
}

static int has(const char *cas, const char *name)
{
    char path[256];
    snprintf(path, sizeof path, "vectors/ref/kernels/%s_%s.npy", cas, name);
    return tu_exists(path);
}

static float *fzeros(size_t n)
{
    float *p = calloc(n ? n : 1, sizeof(float));
    assert_non_null(p);
    return p;
}

/* got == 2 * ref within tol: the second call of an accumulating backward. */
static void check_twice(const char *cas, const char *what, const float *got, const float *ref, size_t n)
{
    float *r2 = fzeros(n);
    for (size_t i = 0; i < n; i++) r2[i] = 2.0f * ref[i];
    check(cas, what, got, r2, n, TOL);
    free(r2);
}

/* ===================== (a) PyTorch autograd vectors ===================== */

static const char *CONV_CASES[] = {"conv1d_k3p1", "conv1d_s2p1k4", "conv1d_s2p1k4_odd", "conv1d_d9p9",
                                   "conv1d_d3p3", "conv1d_k1",     "conv1d_k1_nobias",  "conv1d_len1",
                                   "conv1d_s2p2", "conv1d_s3p0d2", "conv1d_wide"};

static void test_conv1d_backward(void **state)
{
    (void)state;
    for (size_t c = 0; c < sizeof CONV_CASES / sizeof *CONV_CASES; c++) {
        const char *cas = CONV_CASES[c];
        tensor ti, tw, tc, tg, tdi, tdw, tdb = {0};
        float *inp = load(cas, "inp", &ti), *w = load(cas, "weight", &tw), *cfg = load(cas, "cfg", &tc);
        float *dout = load(cas, "dout", &tg), *rdi = load(cas, "dinp", &tdi), *rdw = load(cas, "dweight", &tdw);
        int hb = has(cas, "bias");
        float *rdb = hb ? load(cas, "dbias", &tdb) : NULL;
        int Cin = (int)ti.shape[0], T = (int)ti.shape[1], Cout = (int)tw.shape[0], K = (int)tw.shape[2];
        int s = (int)cfg[0], p = (int)cfg[1], d = (int)cfg[2];
        size_t ni = (size_t)ti.size, nw = (size_t)tw.size;
        float *scratch = fzeros(conv1d_buffer_size(Cin, 1, T, K, s, p, d));
        for (int fast = 0; fast < 2; fast++) {
            const char *what = fast ? "fast" : "naive";
            float *di = fzeros(ni), *dw = fzeros(nw), *db = fzeros(Cout);
            for (int rep = 0; rep < 2; rep++) {
                if (fast)
                    conv1d_backward(di, dw, hb ? db : NULL, dout, inp, w, Cin, 1, T, Cout, K, s, p, d, scratch);
                else
                    conv1d_backward_naive(di, dw, hb ? db : NULL, dout, inp, w, Cin, 1, T, Cout, K, s, p, d);
                if (rep == 0) {
                    check(cas, what, di, rdi, ni, TOL);
                    check(cas, what, dw, rdw, nw, TOL);
                    if (hb) check(cas, what, db, rdb, Cout, TOL);
                }
            }
            check_twice(cas, "dinp accumulates", di, rdi, ni);
            check_twice(cas, "dweight accumulates", dw, rdw, nw);
            if (hb) check_twice(cas, "dbias accumulates", db, rdb, Cout);
            /* NULL gradients are skipped; the others are unchanged */
            memset(dw, 0, nw * sizeof(float));
            if (fast)
                conv1d_backward(NULL, dw, NULL, dout, inp, w, Cin, 1, T, Cout, K, s, p, d, scratch);
            else
                conv1d_backward_naive(NULL, dw, NULL, dout, inp, w, Cin, 1, T, Cout, K, s, p, d);
            check(cas, "dweight alone", dw, rdw, nw, TOL);
            memset(di, 0, ni * sizeof(float));
            if (fast)
                conv1d_backward(di, NULL, NULL, dout, inp, w, Cin, 1, T, Cout, K, s, p, d, scratch);
            else
                conv1d_backward_naive(di, NULL, NULL, dout, inp, w, Cin, 1, T, Cout, K, s, p, d);
            check(cas, "dinp alone", di, rdi, ni, TOL);
            free(di), free(dw), free(db);
        }
        free(scratch);
        tensor_free(&ti), tensor_free(&tw), tensor_free(&tc), tensor_free(&tg), tensor_free(&tdi),
            tensor_free(&tdw), tensor_free(&tdb);
    }
    report("conv1d_backward");
}

static void test_upsample2_backward(void **state)
{
    (void)state;
    const char *cases[] = {"upsample2", "upsample2_len1"};
    for (int c = 0; c < 2; c++) {
        tensor ti, tg, tdi;
        load(cases[c], "inp", &ti);
        float *dout = load(cases[c], "dout", &tg), *rdi = load(cases[c], "dinp", &tdi);
        float *di = fzeros((size_t)ti.size);
        upsample2_backward(di, dout, (int)ti.shape[0], (int)ti.shape[1]);
        check(cases[c], "dinp", di, rdi, (size_t)ti.size, TOL);
        free(di);
        tensor_free(&ti), tensor_free(&tg), tensor_free(&tdi);
    }
    report("upsample2_backward");
}

static void test_linear_backward(void **state)
{
    (void)state;
    const char *cases[] = {"linear_bias", "linear_nobias", "linear_n1", "linear_wide"};
    for (int c = 0; c < 4; c++) {
        const char *cas = cases[c];
        tensor ti, tw, tg, tdi, tdw, tdb = {0};
        float *inp = load(cas, "inp", &ti), *w = load(cas, "weight", &tw), *dout = load(cas, "dout", &tg);
        float *rdi = load(cas, "dinp", &tdi), *rdw = load(cas, "dweight", &tdw);
        int hb = has(cas, "bias");
        float *rdb = hb ? load(cas, "dbias", &tdb) : NULL;
        int N = (int)ti.shape[0], Din = (int)ti.shape[1], Dout = (int)tw.shape[0];
        size_t ni = (size_t)ti.size, nw = (size_t)tw.size;
        for (int fast = 0; fast < 2; fast++) {
            const char *what = fast ? "fast" : "naive";
            float *di = fzeros(ni), *dw = fzeros(nw), *db = fzeros(Dout);
            for (int rep = 0; rep < 2; rep++) {
                (fast ? linear_backward : linear_backward_naive)(di, dw, hb ? db : NULL, dout, inp, w, N, Din, Dout);
                if (rep == 0) {
                    check(cas, what, di, rdi, ni, TOL);
                    check(cas, what, dw, rdw, nw, TOL);
                    if (hb) check(cas, what, db, rdb, Dout, TOL);
                }
            }
            check_twice(cas, "dinp accumulates", di, rdi, ni);
            check_twice(cas, "dweight accumulates", dw, rdw, nw);
            if (hb) check_twice(cas, "dbias accumulates", db, rdb, Dout);
            memset(dw, 0, nw * sizeof(float));
            (fast ? linear_backward : linear_backward_naive)(NULL, dw, NULL, dout, inp, w, N, Din, Dout);
            check(cas, "dweight alone", dw, rdw, nw, TOL);
            free(di), free(dw), free(db);
        }
        tensor_free(&ti), tensor_free(&tw), tensor_free(&tg), tensor_free(&tdi), tensor_free(&tdw),
            tensor_free(&tdb);
    }
    report("linear_backward");
}

static void test_layernorm_backward(void **state)
{
    (void)state;
    const char *cases[] = {"layernorm_nobeta", "layernorm_beta", "layernorm_n1", "layernorm_offset"};
    for (int c = 0; c < 4; c++) {
        const char *cas = cases[c];
        tensor ti, tga, tg, tdi, tdg, tdb = {0};
        float *inp = load(cas, "inp", &ti), *gamma = load(cas, "gamma", &tga), *dout = load(cas, "dout", &tg);
        float *rdi = load(cas, "dinp", &tdi), *rdg = load(cas, "dgamma", &tdg);
        int hb = has(cas, "beta");
        float *rdb = hb ? load(cas, "dbeta", &tdb) : NULL;
        int N = (int)ti.shape[0], D = (int)ti.shape[1];
        size_t n = (size_t)ti.size;
        float *di = fzeros(n), *dg = fzeros(D), *db = fzeros(D);
        for (int rep = 0; rep < 2; rep++) {
            layernorm_backward(di, dg, hb ? db : NULL, dout, inp, gamma, N, D, 1e-5f);
            if (rep == 0) {
                check(cas, "dinp", di, rdi, n, TOL);
                check(cas, "dgamma", dg, rdg, D, TOL);
                if (hb) check(cas, "dbeta", db, rdb, D, TOL);
            }
        }
        check_twice(cas, "dinp accumulates", di, rdi, n);
        check_twice(cas, "dgamma accumulates", dg, rdg, D);
        free(di), free(dg), free(db);
        tensor_free(&ti), tensor_free(&tga), tensor_free(&tg), tensor_free(&tdi), tensor_free(&tdg),
            tensor_free(&tdb);
    }
    report("layernorm_backward");
}

static void test_activation_backward(void **state)
{
    (void)state;
    const char *cases[] = {"relu", "leaky_relu", "leaky_relu02", "silu", "sigmoid"};
    for (int c = 0; c < 5; c++) {
        const char *cas = cases[c];
        tensor ti, tg, tdi;
        float *inp = load(cas, "inp", &ti), *dout = load(cas, "dout", &tg), *rdi = load(cas, "dinp", &tdi);
        size_t n = (size_t)ti.size;
        float *di = fzeros(n);
        for (int rep = 0; rep < 2; rep++) {
            switch (c) {
            case 0: relu_backward(di, dout, inp, n); break;
            case 1: leaky_relu_backward(di, dout, inp, n, 0.01f); break;
            case 2: leaky_relu_backward(di, dout, inp, n, 0.2f); break;
            case 3: silu_backward(di, dout, inp, n); break;
            default: sigmoid_backward(di, dout, inp, n); break;
            }
            if (rep == 0) {
                check(cas, "dinp", di, rdi, n, TOL);
                /* per element as well: the test inputs include 0, -0 and +-90 */
                for (size_t i = 0; i < n; i++)
                    if (!(fabs(di[i] - rdi[i]) <= 1e-5 * fabs(rdi[i]) + 1e-30))
                        fail_msg("%s[%zu] (x = %g): %.9g vs torch %.9g", cas, i, inp[i], di[i], rdi[i]);
            }
        }
        check_twice(cas, "dinp accumulates", di, rdi, n);
        free(di);
        tensor_free(&ti), tensor_free(&tg), tensor_free(&tdi);
    }
    report("activation backward");
}

static void test_swiglu_backward(void **state)
{
    (void)state;
    const char *cases[] = {"swiglu", "swiglu_n1"};
    for (int c = 0; c < 2; c++) {
        tensor ti, tg, tdi;
        float *inp = load(cases[c], "inp", &ti), *dout = load(cases[c], "dout", &tg);
        float *rdi = load(cases[c], "dinp", &tdi);
        int N = (int)ti.shape[0], H = (int)ti.shape[1] / 2;
        float *di = fzeros((size_t)ti.size);
        swiglu_backward(di, dout, inp, N, H);
        check(cases[c], "dinp", di, rdi, (size_t)ti.size, TOL);
        free(di);
        tensor_free(&ti), tensor_free(&tg), tensor_free(&tdi);
    }
    report("swiglu_backward");
}

static void test_fourier_backward(void **state)
{
    (void)state;
    const char *cases[] = {"fourier_t0", "fourier_t1", "fourier_t500", "fourier_t999"};
    for (int c = 0; c < 4; c++) {
        tensor tw, tc, tg, tdw;
        float *w = load(cases[c], "weight", &tw), *cfg = load(cases[c], "cfg", &tc);
        float *dout = load(cases[c], "dout", &tg), *rdw = load(cases[c], "dweight", &tdw);
        int F = (int)tw.size;
        float *dw = fzeros(F);
        fourier_features_backward(dw, dout, cfg[0], w, F);
        if (cfg[0] == 0.0f) { /* t = 0: no gradient at all */
            for (int i = 0; i < F; i++) assert_true(dw[i] == 0.0f && rdw[i] == 0.0f);
        } else {
            check(cases[c], "dweight", dw, rdw, F, TOL);
        }
        free(dw);
        tensor_free(&tw), tensor_free(&tc), tensor_free(&tg), tensor_free(&tdw);
    }
    report("fourier_features_backward");
}

static void test_rotary_backward(void **state)
{
    (void)state;
    const char *cases[] = {"rotary_rhalf", "rotary_rfull", "rotary_official"};
    for (int c = 0; c < 3; c++) {
        const char *cas = cases[c];
        tensor ti, tf, tc, tg, tdi;
        load(cas, "inp", &ti);
        float *inv = load(cas, "inv_freq", &tf), *cfg = load(cas, "cfg", &tc);
        float *dout = load(cas, "dout", &tg), *rdi = load(cas, "dinp", &tdi);
        int N = (int)ti.shape[0], heads = (int)ti.shape[1], hd = (int)ti.shape[2], R = (int)cfg[0];
        float *ct = fzeros((size_t)N * R / 2), *st = fzeros((size_t)N * R / 2), *dx = fzeros((size_t)ti.size);
        rotary_tables(ct, st, inv, N, R);
        memcpy(dx, dout, (size_t)ti.size * sizeof(float));
        rotary_apply_backward(dx, ct, st, N, heads, hd, R);
        check(cas, "dinp", dx, rdi, (size_t)ti.size, TOL);
        /* the backward undoes the forward (a rotation's transpose is its inverse) */
        rotary_apply(dx, ct, st, N, heads, hd, R);
        check(cas, "inverse", dx, dout, (size_t)ti.size, 1e-6);
        free(ct), free(st), free(dx);
        tensor_free(&ti), tensor_free(&tf), tensor_free(&tc), tensor_free(&tg), tensor_free(&tdi);
    }
    report("rotary_apply_backward");
}

static const char *ATT_CASES[] = {"attention_h4_rhalf", "attention_h4_rfull", "attention_h1", "attention_n1",
                                  "attention_h2_r0"};

static void test_attention_backward(void **state)
{
    (void)state;
    for (size_t c = 0; c < sizeof ATT_CASES / sizeof *ATT_CASES; c++) {
        const char *cas = ATT_CASES[c];
        tensor tq, tf = {0}, tc, tg, tdq;
        float *qkv = load(cas, "qkv", &tq), *cfg = load(cas, "cfg", &tc), *dout = load(cas, "dout", &tg);
        float *rdq = load(cas, "dqkv", &tdq);
        int N = (int)tq.shape[0], D = (int)tq.shape[1] / 3, heads = (int)cfg[0], R = (int)cfg[1];
        float *inv = R > 0 ? load(cas, "inv_freq", &tf) : NULL;
        float *ct = fzeros((size_t)N * (R / 2)), *st = fzeros((size_t)N * (R / 2));
        if (R > 0) rotary_tables(ct, st, inv, N, R);
        size_t nq = (size_t)N * 3 * D;
        /* the forward, as a model would run it: rotated qkv and att are saved */
        float *qrot = fzeros(nq), *out = fzeros((size_t)N * D), *att = fzeros(attention_buffer_size(N, D, heads));
        memcpy(qrot, qkv, nq * sizeof(float));
        attention(out, qrot, ct, st, N, D, heads, R, att);
        float *scratch = fzeros(attention_backward_buffer_size(N, D, heads));
        for (int fast = 0; fast < 2; fast++) {
            float *dq = fzeros(nq);
            for (int rep = 0; rep < 2; rep++) {
                (fast ? attention_backward : attention_backward_naive)(dq, dout, qrot, att, ct, st, N, D, heads, R,
                                                                      scratch);
                if (rep == 0) check(cas, fast ? "fast" : "naive", dq, rdq, nq, TOL);
            }
            check_twice(cas, "dqkv accumulates", dq, rdq, nq);
            free(dq);
        }
        free(ct), free(st), free(qrot), free(out), free(att), free(scratch);
        tensor_free(&tq), tensor_free(&tf), tensor_free(&tc), tensor_free(&tg), tensor_free(&tdq);
    }
    report("attention_backward");
}

/* ===================== (b) finite differences in double ===================== */

/* A small deterministic generator (xorshift64*), uniform in [-1, 1). */
static uint64_t rng_state = 0x9E3779B97F4A7C15ull;
static double urand(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (double)((rng_state * 0x2545F4914F6CDD1Dull) >> 11) / 9007199254740992.0 * 2.0 - 1.0;
}

/* Random values exactly representable in float, so that the float kernels
 * and the double forwards see the same numbers. */
static void fill(float *f, double *d, size_t n, double scale)
{
    for (size_t i = 0; i < n; i++) {
        f[i] = (float)(urand() * scale);
        d[i] = f[i];
    }
}

/* The scalar the finite differences differentiate: loss = sum(out * dout). */
typedef double (*loss_fn)(void *ctx);

/* d loss / d p[i] by central differences (step h relative to |p[i]|) for
 * every element of p (n values, a double copy inside ctx), compared with the
 * float gradient `grad` to `tol` relative. */
static void fd_check(const char *what, loss_fn loss, void *ctx, double *p, const float *grad, size_t n,
                     double tol)
{
    float *num = fzeros(n);
    for (size_t i = 0; i < n; i++) {
        double save = p[i], h = 1e-6 * (fabs(save) > 1 ? fabs(save) : 1);
        p[i] = save + h;
        double lp = loss(ctx);
        p[i] = save - h;
        double lm = loss(ctx);
        p[i] = save;
        num[i] = (float)((lp - lm) / (2 * h));
    }
    check("finite differences", what, grad, num, n, tol);
    free(num);
}

static double dot(const double *a, const double *b, size_t n)
{
    double s = 0;
    for (size_t i = 0; i < n; i++) s += a[i] * b[i];
    return s;
}

/* ---- conv1d and upsample ---- */
typedef struct {
    int Cin, T, Cout, K, s, p, d, Tout;
    double *x, *w, *b, *g, *y;
} conv_ctx;

static double conv_loss(void *vc)
{
    conv_ctx *c = vc;
    for (int o = 0; o < c->Cout; o++)
        for (int t = 0; t < c->Tout; t++) {
            double acc = c->b[o];
            for (int i = 0; i < c->Cin; i++)
                for (int k = 0; k < c->K; k++) {
                    int ti = t * c->s - c->p + k * c->d;
                    if (ti >= 0 && ti < c->T) acc += c->w[(o * c->Cin + i) * c->K + k] * c->x[i * c->T + ti];
                }
            c->y[o * c->Tout + t] = acc;
        }
    return dot(c->y, c->g, (size_t)c->Cout * c->Tout);
}

static void test_fd_conv1d(void **state)
{
    (void)state;
    /* Cin, T, Cout, K, stride, pad, dilation */
    const int cfgs[][7] = {{3, 9, 4, 3, 1, 1, 1}, {2, 10, 3, 4, 2, 1, 1}, {2, 12, 2, 3, 1, 4, 4}, {3, 5, 2, 1, 1, 0, 1},
                           {2, 7, 3, 3, 2, 2, 2}};
    for (size_t k = 0; k < sizeof cfgs / sizeof *cfgs; k++) {
        conv_ctx c = {cfgs[k][0], cfgs[k][1], cfgs[k][2], cfgs[k][3], cfgs[k][4], cfgs[k][5], cfgs[k][6], 0, 0, 0, 0, 0, 0};
        c.Tout = conv1d_out_len(c.T, c.K, c.s, c.p, c.d);
        size_t ni = (size_t)c.Cin * c.T, nw = (size_t)c.Cout * c.Cin * c.K, no = (size_t)c.Cout * c.Tout;
        float *x = fzeros(ni), *w = fzeros(nw), *b = fzeros(c.Cout), *g = fzeros(no);
        c.x = calloc(ni, sizeof(double)), c.w = calloc(nw, sizeof(double)), c.b = calloc(c.Cout, sizeof(double));
        c.g = calloc(no, sizeof(double)), c.y = calloc(no, sizeof(double));
        fill(x, c.x, ni, 1), fill(w, c.w, nw, 0.5), fill(b, c.b, c.Cout, 1), fill(g, c.g, no, 1);
        float *dx = fzeros(ni), *dw = fzeros(nw), *db = fzeros(c.Cout);
        float *scratch = fzeros(conv1d_buffer_size(c.Cin, 1, c.T, c.K, c.s, c.p, c.d));
        conv1d_backward(dx, dw, db, g, x, w, c.Cin, 1, c.T, c.Cout, c.K, c.s, c.p, c.d, scratch);
        fd_check("conv1d dinp", conv_loss, &c, c.x, dx, ni, TOL);
        fd_check("conv1d dweight", conv_loss, &c, c.w, dw, nw, TOL);
        fd_check("conv1d dbias", conv_loss, &c, c.b, db, c.Cout, TOL);
        free(x), free(w), free(b), free(g), free(dx), free(dw), free(db), free(scratch);
        free(c.x), free(c.w), free(c.b), free(c.g), free(c.y);
    }
    report("fd conv1d");
}

typedef struct {
    int C, T;
    double *x, *g;
} up_ctx;

static double up_loss(void *vc)
{
    up_ctx *c = vc;
    double s = 0;
    for (int i = 0; i < c->C; i++)
        for (int t = 0; t < 2 * c->T; t++) s += c->x[i * c->T + t / 2] * c->g[i * 2 * c->T + t];
    return s;
}

static void test_fd_upsample2(void **state)
{
    (void)state;
    enum { C = 3, T = 4 };
    float x[C * T], g[C * 2 * T], dx[C * T] = {0};
    double xd[C * T], gd[C * 2 * T];
    fill(x, xd, C * T, 1), fill(g, gd, C * 2 * T, 1);
    up_ctx c = {C, T, xd, gd};
    upsample2_backward(dx, g, C, T);
    fd_check("upsample2 dinp", up_loss, &c, xd, dx, C * T, TOL);
    report("fd upsample2");
}

/* ---- linear ---- */
typedef struct {
    int N, Din, Dout;
    double *x, *w, *b, *g;
} lin_ctx;

static double lin_loss(void *vc)
{
    lin_ctx *c = vc;
    double s = 0;
    for (int n = 0; n < c->N; n++)
        for (int o = 0; o < c->Dout; o++)
            s += (c->b[o] + dot(c->x + n * c->Din, c->w + o * c->Din, c->Din)) * c->g[n * c->Dout + o];
    return s;
}

static void test_fd_linear(void **state)
{
    (void)state;
    enum { N = 4, Din = 6, Dout = 5 };
    float x[N * Din], w[Dout * Din], b[Dout], g[N * Dout];
    double xd[N * Din], wd[Dout * Din], bd[Dout], gd[N * Dout];
    fill(x, xd, N * Din, 1), fill(w, wd, Dout * Din, 1), fill(b, bd, Dout, 1), fill(g, gd, N * Dout, 1);
    lin_ctx c = {N, Din, Dout, xd, wd, bd, gd};
    for (int fast = 0; fast < 2; fast++) {
        float dx[N * Din] = {0}, dw[Dout * Din] = {0}, db[Dout] = {0};
        (fast ? linear_backward : linear_backward_naive)(dx, dw, db, g, x, w, N, Din, Dout);
        fd_check("linear dinp", lin_loss, &c, xd, dx, N * Din, TOL);
        fd_check("linear dweight", lin_loss, &c, wd, dw, Dout * Din, TOL);
        fd_check("linear dbias", lin_loss, &c, bd, db, Dout, TOL);
    }
    report("fd linear");
}

/* ---- layernorm ---- */
typedef struct {
    int N, D;
    double *x, *gamma, *beta, *g;
} ln_ctx;

static double ln_loss(void *vc)
{
    ln_ctx *c = vc;
    double s = 0;
    for (int n = 0; n < c->N; n++) {
        const double *x = c->x + n * c->D;
        double m = 0, v = 0;
        for (int i = 0; i < c->D; i++) m += x[i];
        m /= c->D;
        for (int i = 0; i < c->D; i++) v += (x[i] - m) * (x[i] - m);
        v /= c->D;
        for (int i = 0; i < c->D; i++)
            s += ((x[i] - m) / sqrt(v + 1e-5) * c->gamma[i] + c->beta[i]) * c->g[n * c->D + i];
    }
    return s;
}

static void test_fd_layernorm(void **state)
{
    (void)state;
    enum { N = 3, D = 7 };
    float x[N * D], ga[D], be[D], g[N * D], dx[N * D] = {0}, dga[D] = {0}, dbe[D] = {0};
    double xd[N * D], gad[D], bed[D], gd[N * D];
    fill(x, xd, N * D, 2), fill(ga, gad, D, 1), fill(be, bed, D, 1), fill(g, gd, N * D, 1);
    ln_ctx c = {N, D, xd, gad, bed, gd};
    layernorm_backward(dx, dga, dbe, g, x, ga, N, D, 1e-5f);
    fd_check("layernorm dinp", ln_loss, &c, xd, dx, N * D, TOL);
    fd_check("layernorm dgamma", ln_loss, &c, gad, dga, D, TOL);
    fd_check("layernorm dbeta", ln_loss, &c, bed, dbe, D, TOL);
    report("fd layernorm");
}

/* ---- activations and swiglu ---- */
typedef struct {
    int kind; /* 0 relu, 1 leaky 0.01, 2 silu, 3 sigmoid, 4 swiglu */
    int n, H;
    double *x, *g;
} act_ctx;

static double sig_d(double x) { return 1.0 / (1.0 + exp(-x)); }

static double act_loss(void *vc)
{
    act_ctx *c = vc;
    double s = 0;
    if (c->kind == 4) {
        int N = c->n / (2 * c->H);
        for (int r = 0; r < N; r++)
            for (int i = 0; i < c->H; i++) {
                double a = c->x[r * 2 * c->H + i], gt = c->x[r * 2 * c->H + c->H + i];
                s += a * gt * sig_d(gt) * c->g[r * c->H + i];
            }
        return s;
    }
    for (int i = 0; i < c->n; i++) {
        double x = c->x[i], y;
        switch (c->kind) {
        case 0: y = x > 0 ? x : 0; break;
        case 1: y = x > 0 ? x : 0.01 * x; break;
        case 2: y = x * sig_d(x); break;
        default: y = sig_d(x); break;
        }
        s += y * c->g[i];
    }
    return s;
}

static void test_fd_activations(void **state)
{
    (void)state;
    enum { n = 24, H = 4 };
    const char *names[] = {"relu", "leaky_relu", "silu", "sigmoid", "swiglu"};
    for (int kind = 0; kind < 5; kind++) {
        float x[n], g[n], dx[n] = {0};
        double xd[n], gd[n];
        fill(x, xd, n, 4), fill(g, gd, n, 1);
        for (int i = 0; i < n; i++) /* keep away from the kinks of relu / leaky relu */
            if (fabs(x[i]) < 1e-3) x[i] = 0.5f, xd[i] = 0.5;
        act_ctx c = {kind, n, H, xd, gd};
        switch (kind) {
        case 0: relu_backward(dx, g, x, n); break;
        case 1: leaky_relu_backward(dx, g, x, n, 0.01f); break;
        case 2: silu_backward(dx, g, x, n); break;
        case 3: sigmoid_backward(dx, g, x, n); break;
        default: swiglu_backward(dx, g, x, n / (2 * H), H); break;
        }
        fd_check(names[kind], act_loss, &c, xd, dx, n, TOL);
    }
    report("fd activations + swiglu");
}

/* ---- Fourier features ---- */
typedef struct {
    int F;
    double t, *w, *g;
} ff_ctx;

static double ff_loss(void *vc)
{
    ff_ctx *c = vc;
    double s = 0;
    for (int i = 0; i < c->F; i++) {
        double f = 2 * M_PI * c->t * c->w[i];
        s += cos(f) * c->g[i] + sin(f) * c->g[c->F + i];
    }
    return s;
}

static void test_fd_fourier(void **state)
{
    (void)state;
    enum { F = 6 };
    float w[F], g[2 * F], dw[F] = {0};
    double wd[F], gd[2 * F];
    fill(w, wd, F, 1), fill(g, gd, 2 * F, 1);
    ff_ctx c = {F, 3.0, wd, gd};
    fourier_features_backward(dw, g, 3.0f, w, F);
    fd_check("fourier dweight", ff_loss, &c, wd, dw, F, TOL);
    report("fd fourier_features");
}

/* ---- attention with rotary (double forward written from doc/model.md
 * "Forward", steps 6-7: rotate_half on the first R dims, softmax(q k^T / sqrt(hd)) v) ---- */
typedef struct {
    int N, D, heads, R;
    double *qkv, *g, *inv; /* inv (R/2) */
} att_ctx;

static double att_loss(void *vc)
{
    att_ctx *c = vc;
    int N = c->N, D = c->D, hd = D / c->heads, R = c->R, H = R / 2;
    double *q = calloc((size_t)N * 2 * D, sizeof(double)); /* rotated q | k */
    for (int p = 0; p < N; p++)
        for (int part = 0; part < 2; part++)
            for (int h = 0; h < c->heads; h++) {
                const double *x = c->qkv + p * 3 * D + part * D + h * hd;
                double *y = q + p * 2 * D + part * D + h * hd;
                for (int i = 0; i < hd; i++) {
                    if (i >= R) {
                        y[i] = x[i];
                        continue;
                    }
                    double a = p * c->inv[i % H];
                    double rh = i < H ? -x[i + H] : x[i - H]; /* rotate_half */
                    y[i] = x[i] * cos(a) + rh * sin(a);
                }
            }
    double s = 0, *sc = calloc((size_t)N, sizeof(double));
    for (int h = 0; h < c->heads; h++)
        for (int i = 0; i < N; i++) {
            double mx = -INFINITY, sum = 0;
            for (int j = 0; j < N; j++) {
                sc[j] = dot(q + i * 2 * D + h * hd, q + j * 2 * D + D + h * hd, hd) / sqrt((double)hd);
                if (sc[j] > mx) mx = sc[j];
            }
            for (int j = 0; j < N; j++) sum += sc[j] = exp(sc[j] - mx);
            for (int d = 0; d < hd; d++) {
                double o = 0;
                for (int j = 0; j < N; j++) o += sc[j] / sum * c->qkv[j * 3 * D + 2 * D + h * hd + d];
                s += o * c->g[i * D + h * hd + d];
            }
        }
    free(q), free(sc);
    return s;
}

static void test_fd_attention(void **state)
{
    (void)state;
    /* N, D, heads, R */
    const int cfgs[][4] = {{4, 16, 2, 4}, {3, 8, 1, 8}, {5, 12, 3, 2}, {1, 8, 2, 4}};
    for (size_t k = 0; k < sizeof cfgs / sizeof *cfgs; k++) {
        int N = cfgs[k][0], D = cfgs[k][1], heads = cfgs[k][2], R = cfgs[k][3];
        size_t nq = (size_t)N * 3 * D, no = (size_t)N * D;
        float *qkv = fzeros(nq), *g = fzeros(no), *inv = fzeros(R / 2);
        double *qd = calloc(nq, sizeof(double)), *gd = calloc(no, sizeof(double)), *invd = calloc(R / 2, sizeof(double));
        fill(qkv, qd, nq, 1.5), fill(g, gd, no, 1);
        for (int i = 0; i < R / 2; i++) inv[i] = (float)pow(10000.0, -2.0 * i / R), invd[i] = inv[i];
        float *ct = fzeros((size_t)N * R / 2), *st = fzeros((size_t)N * R / 2);
        rotary_tables(ct, st, inv, N, R);
        float *qrot = fzeros(nq), *out = fzeros(no), *att = fzeros(attention_buffer_size(N, D, heads));
        float *scratch = fzeros(attention_backward_buffer_size(N, D, heads));
        memcpy(qrot, qkv, nq * sizeof(float));
        attention(out, qrot, ct, st, N, D, heads, R, att);
        att_ctx c = {N, D, heads, R, qd, gd, invd};
        for (int fast = 0; fast < 2; fast++) {
            float *dq = fzeros(nq);
            (fast ? attention_backward : attention_backward_naive)(dq, g, qrot, att, ct, st, N, D, heads, R, scratch);
            fd_check(fast ? "attention dqkv (fast)" : "attention dqkv (naive)", att_loss, &c, qd, dq, nq, TOL);
            free(dq);
        }
        free(qkv), free(g), free(inv), free(qd), free(gd), free(invd), free(ct), free(st), free(qrot), free(out),
            free(att), free(scratch);
    }
    report("fd attention + rotary");
}

/* ===================== (c) larger sizes: sgemm against naive ===================== */

static void test_backward_large(void **state)
{
    (void)state;
    /* conv1d 128 -> 128 at the VAE's kernel shapes, 64 frames */
    const int convs[][4] = {{3, 1, 1, 1}, {3, 1, 9, 9}, {4, 2, 1, 1}, {1, 1, 0, 1}};
    enum { C = 128, T = 64 };
    for (int k = 0; k < 4; k++) {
        int K = convs[k][0], s = convs[k][1], p = convs[k][2], d = convs[k][3];
        int Tout = conv1d_out_len(T, K, s, p, d);
        size_t ni = (size_t)C * T, nw = (size_t)C * C * K, no = (size_t)C * Tout;
        float *x = fzeros(ni), *w = fzeros(nw), *g = fzeros(no);
        double *tmp = calloc(ni + nw + no, sizeof(double));
        fill(x, tmp, ni, 1), fill(w, tmp, nw, 0.1), fill(g, tmp, no, 1);
        float *dx1 = fzeros(ni), *dw1 = fzeros(nw), *db1 = fzeros(C), *dx2 = fzeros(ni), *dw2 = fzeros(nw),
              *db2 = fzeros(C), *scratch = fzeros(conv1d_buffer_size(C, 1, T, K, s, p, d));
        conv1d_backward_naive(dx1, dw1, db1, g, x, w, C, 1, T, C, K, s, p, d);
        conv1d_backward(dx2, dw2, db2, g, x, w, C, 1, T, C, K, s, p, d, scratch);
        check("conv1d 128", "dinp fast vs naive", dx2, dx1, ni, 1e-5);
        check("conv1d 128", "dweight fast vs naive", dw2, dw1, nw, 1e-5);
        check("conv1d 128", "dbias fast vs naive", db2, db1, C, 1e-5);
        free(x), free(w), free(g), free(tmp), free(dx1), free(dw1), free(db1), free(dx2), free(dw2), free(db2),
            free(scratch);
    }
    /* linear 512 -> 1536 on 51 tokens */
    {
        int N = 51, Din = 512, Dout = 1536;
        size_t ni = (size_t)N * Din, nw = (size_t)Dout * Din, no = (size_t)N * Dout;
        float *x = fzeros(ni), *w = fzeros(nw), *g = fzeros(no);
        double *tmp = calloc(nw, sizeof(double));
        fill(x, tmp, ni, 1), fill(w, tmp, nw, 0.05), fill(g, tmp, no, 1);
        float *dx1 = fzeros(ni), *dw1 = fzeros(nw), *db1 = fzeros(Dout), *dx2 = fzeros(ni), *dw2 = fzeros(nw),
              *db2 = fzeros(Dout);
        linear_backward_naive(dx1, dw1, db1, g, x, w, N, Din, Dout);
        linear_backward(dx2, dw2, db2, g, x, w, N, Din, Dout);
        check("linear 512x1536", "dinp fast vs naive", dx2, dx1, ni, 1e-5);
        check("linear 512x1536", "dweight fast vs naive", dw2, dw1, nw, 1e-5);
        check("linear 512x1536", "dbias fast vs naive", db2, db1, Dout, 1e-5);
        free(x), free(w), free(g), free(tmp), free(dx1), free(dw1), free(db1), free(dx2), free(dw2), free(db2);
    }
    /* attention at the official head shape: 51 tokens, width 512, 4 heads, 64 rotary dims */
    {
        int N = 51, D = 512, heads = 4, R = 64;
        size_t nq = (size_t)N * 3 * D, no = (size_t)N * D;
        float inv[32], *ct = fzeros((size_t)N * 32), *st = fzeros((size_t)N * 32);
        for (int i = 0; i < 32; i++) inv[i] = (float)pow(10000.0, -2.0 * i / 64);
        rotary_tables(ct, st, inv, N, R);
        float *qkv = fzeros(nq), *g = fzeros(no), *out = fzeros(no), *att = fzeros(attention_buffer_size(N, D, heads));
        double *tmp = calloc(nq, sizeof(double));
        fill(qkv, tmp, nq, 0.5), fill(g, tmp, no, 1);
        attention(out, qkv, ct, st, N, D, heads, R, att);
        float *d1 = fzeros(nq), *d2 = fzeros(nq), *scratch = fzeros(attention_backward_buffer_size(N, D, heads));
        attention_backward_naive(d1, g, qkv, att, ct, st, N, D, heads, R, scratch);
        attention_backward(d2, g, qkv, att, ct, st, N, D, heads, R, scratch);
        check("attention official", "dqkv fast vs naive", d2, d1, nq, 1e-5);
        free(ct), free(st), free(qkv), free(g), free(out), free(att), free(tmp), free(d1), free(d2), free(scratch);
    }
    report("large: fast vs naive");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_conv1d_backward),    cmocka_unit_test(test_upsample2_backward),
        cmocka_unit_test(test_linear_backward),    cmocka_unit_test(test_layernorm_backward),
        cmocka_unit_test(test_activation_backward), cmocka_unit_test(test_swiglu_backward),
        cmocka_unit_test(test_fourier_backward),   cmocka_unit_test(test_rotary_backward),
        cmocka_unit_test(test_attention_backward), cmocka_unit_test(test_fd_conv1d),
        cmocka_unit_test(test_fd_upsample2),       cmocka_unit_test(test_fd_linear),
        cmocka_unit_test(test_fd_layernorm),       cmocka_unit_test(test_fd_activations),
        cmocka_unit_test(test_fd_fourier),         cmocka_unit_test(test_fd_attention),
        cmocka_unit_test(test_backward_large),
    };
    return cmocka_run_group_tests_name("kernels_backward", tests, NULL, NULL);
}
