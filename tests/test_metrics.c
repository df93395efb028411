/* test_metrics.c — ref/eval/metrics.c against numpy/scipy values written by
 * tools/metrics_oracle.py (tests/data/metrics/), plus invariants that hold
 * whatever the data: exact ties, identities of FID, error paths. */
#include "testutil.h"

#include "eval/metrics.h"

#define DIR "tests/data/metrics/"

static const char *cases[] = { "small", "partial", "large", "illcond", "extreme", "collinear", "rankdef", "same" };
#define NCASES (int)(sizeof cases / sizeof cases[0])

/* Load tests/data/metrics/<c>/<f> with the given dtype, or fail. */
static void *load(const char *c, const char *f, npy_dtype dt, tensor *t)
{
    char path[512];
    snprintf(path, sizeof path, DIR "%s/%s", c, f);
    if (npy_read(path, t) != 0) fail_msg("%s", mola_last_error());
    if (t->dtype != dt) fail_msg("%s: unexpected dtype", path);
    return t->data;
}

static int exists(const char *c, const char *f)
{
    char path[512];
    snprintf(path, sizeof path, DIR "%s/%s", c, f);
    return tu_exists(path);
}

static double rel(double a, double b) { return fabs(a - b) / fmax(fabs(b), 1e-300); }

static void test_rng_replay(void **state)
{
    (void)state;
    tensor t;
    if (npy_read(DIR "rng.npy", &t) != 0) fail_msg("%s", mola_last_error());
    assert_int_equal(t.dtype, NPY_I64);
    assert_int_equal(t.size, 32);
    const int64_t *v = t.data;
    uint64_t seeds[2] = { 0, 12345 };
    for (int s = 0; s < 2; s++) {
        mola_rng r;
        mola_rng_seed(&r, seeds[s]);
        for (int i = 0; i < 16; i++) assert_true(mola_rng_next(&r) == (uint64_t)v[s * 16 + i]);
    }
    tensor_free(&t);
}

static void test_distance_matrix(void **state)
{
    (void)state;
    double worst = 0;
    for (int c = 0; c < NCASES; c++) {
        if (!exists(cases[c], "dist0.npy")) continue;
        tensor tt, tg, td;
        const float *text = load(cases[c], "text.npy", NPY_F32, &tt);
        const float *gen = load(cases[c], "gen.npy", NPY_F32, &tg);
        const double *want = load(cases[c], "dist0.npy", NPY_F64, &td);
        int D = (int)tt.shape[1];
        double got[32 * 32];
        metrics_distance_matrix(got, text, gen, 32, 32, D);
        for (int i = 0; i < 32 * 32; i++) {
            double e = rel(got[i], want[i]);
            if (e > worst) worst = e;
        }
        /* the direct difference agrees with the expanded formula */
        for (int i = 0; i < 32; i++) {
            double d = metrics_distance(text + (size_t)i * D, gen + (size_t)i * D, D);
            assert_true(rel(d, want[i * 32 + i]) < 1e-6);
        }
        tensor_free(&tt);
        tensor_free(&tg);
        tensor_free(&td);
    }
    print_message("distance matrix: max relative error %.3g\n", worst);
    assert_true(worst < 1e-5);
}

static void check_rp(const char *c, const char *motion_file, const char *want_file, double *worst)
{
    tensor tt, tm, tw;
    const float *text = load(c, "text.npy", NPY_F32, &tt);
    const float *motion = load(c, motion_file, NPY_F32, &tm);
    const double *want = load(c, want_file, NPY_F64, &tw); // [top1, top2, top3, mm_dist, n_used]
    double top[3], mm;
    int used;
    assert_int_equal(metrics_r_precision(top, &mm, &used, text, motion, (int)tt.shape[0], (int)tt.shape[1], 32),
                     0);
    assert_int_equal(used, (int)want[4]);
    for (int k = 0; k < 3; k++) assert_true(top[k] == want[k]); /* fractions of hits: exact */
    assert_true(top[0] <= top[1] && top[1] <= top[2]);
    double e = rel(mm, want[3]);
    if (e > *worst) *worst = e;
    tensor_free(&tt);
    tensor_free(&tm);
    tensor_free(&tw);
}

static void test_r_precision(void **state)
{
    (void)state;
    double worst = 0;
    int n = 0;
    for (int c = 0; c < NCASES; c++) {
        if (!exists(cases[c], "rp_gen.npy")) continue;
        check_rp(cases[c], "gen.npy", "rp_gen.npy", &worst);
        check_rp(cases[c], "real.npy", "rp_real.npy", &worst);
        n++;
    }
    assert_true(n >= 5);
    print_message("mm_dist: max relative error %.3g over %d cases\n", worst, n);
    assert_true(worst < 1e-5);
}

static void test_fid(void **state)
{
    (void)state;
    double worst = 0;
    for (int c = 0; c < NCASES; c++) {
        tensor tr, tg, tw;
        const float *real = load(cases[c], "real.npy", NPY_F32, &tr);
        const float *gen = load(cases[c], "gen.npy", NPY_F32, &tg);
        const double *want = load(cases[c], "fid.npy", NPY_F64, &tw); // [sqrtm, eigh]
        double fid;
        int D = (int)tr.shape[1];
        assert_int_equal(metrics_fid(&fid, real, (int)tr.shape[0], gen, (int)tg.shape[0], D), 0);
        if (!strcmp(cases[c], "same")) {
            /* identical sets: 0 up to rounding of a trace of about D * var */
            print_message("fid %-9s C %.3g, scipy %.3g (both ~0)\n", cases[c], fid, want[0]);
            assert_true(fabs(fid) < 1e-9);
        } else {
            double e = rel(fid, want[0]);
            print_message("fid %-9s C %.10g, scipy.sqrtm %.10g, rel %.2g\n", cases[c], fid, want[0], e);
            if (e > worst) worst = e;
        }
        tensor_free(&tr);
        tensor_free(&tg);
        tensor_free(&tw);
    }
    assert_true(worst < 1e-4);
}

/* FID identities: symmetric in its arguments; a pure shift c gives |c|^2. */
static void test_fid_identities(void **state)
{
    (void)state;
    tensor tr, tg;
    const float *real = load("partial", "real.npy", NPY_F32, &tr);
    const float *gen = load("partial", "gen.npy", NPY_F32, &tg);
    int N = (int)tr.shape[0], D = (int)tr.shape[1];
    double ab, ba;
    assert_int_equal(metrics_fid(&ab, real, N, gen, N, D), 0);
    assert_int_equal(metrics_fid(&ba, gen, N, real, N, D), 0);
    assert_true(rel(ab, ba) < 1e-10);
    float *shifted = malloc((size_t)N * D * sizeof(float));
    double c2 = 0;
    for (int k = 0; k < D; k++) c2 += 0.25 * 0.25;
    for (int i = 0; i < N * D; i++) shifted[i] = real[i] + 0.25f;
    double f;
    assert_int_equal(metrics_fid(&f, real, N, shifted, N, D), 0);
    /* float32 rounding of the shifted features changes the covariance by ~1e-7 */
    assert_true(fabs(f - c2) < 1e-4 * c2);
    free(shifted);
    tensor_free(&tr);
    tensor_free(&tg);
}

static void check_pairs(const char *c, const char *file, const int *first, const int *second, int S)
{
    tensor t;
    const int64_t *idx = load(c, file, NPY_I64, &t); // (2, S)
    assert_int_equal(t.size, 2 * S);
    for (int i = 0; i < S; i++) {
        assert_int_equal(first[i], (int)idx[i]);
        assert_int_equal(second[i], (int)idx[S + i]);
    }
    tensor_free(&t);
}

/* The oracle draws, from one generator per case: diversity(gen),
 * diversity(real), then MModality (the order `mola metrics` uses). */
static void test_diversity_mmodality(void **state)
{
    (void)state;
    double worst = 0;
    int nmm = 0;
    for (int c = 0; c < NCASES; c++) {
        tensor tp, tr, tg, tw1, tw2;
        const int64_t *params = load(cases[c], "params.npy", NPY_I64, &tp); // [seed, S_d, S_l]
        const float *real = load(cases[c], "real.npy", NPY_F32, &tr);
        const float *gen = load(cases[c], "gen.npy", NPY_F32, &tg);
        int N = (int)tr.shape[0], D = (int)tr.shape[1];
        int S = metrics_diversity_pairs(N);
        assert_int_equal(S, (int)params[1]);
        int *first = malloc((size_t)S * sizeof(int)), *second = malloc((size_t)S * sizeof(int));
        mola_rng r;
        mola_rng_seed(&r, (uint64_t)params[0]);
        double dg, dr;
        assert_int_equal(metrics_diversity(&dg, gen, N, D, S, &r, first, second), 0);
        check_pairs(cases[c], "div_gen_idx.npy", first, second, S);
        assert_int_equal(metrics_diversity(&dr, real, N, D, S, &r, first, second), 0);
        check_pairs(cases[c], "div_real_idx.npy", first, second, S);
        const double *wg = load(cases[c], "div_gen.npy", NPY_F64, &tw1);
        const double *wr = load(cases[c], "div_real.npy", NPY_F64, &tw2);
        worst = fmax(worst, fmax(rel(dg, wg[0]), rel(dr, wr[0])));
        tensor_free(&tw1);
        tensor_free(&tw2);
        if (exists(cases[c], "mm.npy")) {
            tensor tm, tw;
            const float *mm = load(cases[c], "mm.npy", NPY_F32, &tm); // (K, 30, D)
            const double *want = load(cases[c], "mmod.npy", NPY_F64, &tw);
            int a[10], b[10];
            double v;
            assert_int_equal(metrics_mmodality(&v, mm, (int)tm.shape[0], (int)tm.shape[1], (int)tm.shape[2], 10, &r,
                                               a, b),
                             0);
            check_pairs(cases[c], "mmod_idx.npy", a, b, 10);
            worst = fmax(worst, rel(v, want[0]));
            nmm++;
            tensor_free(&tm);
            tensor_free(&tw);
        }
        free(first);
        free(second);
        tensor_free(&tp);
        tensor_free(&tr);
        tensor_free(&tg);
    }
    assert_true(nmm >= 2);
    print_message("diversity/mmodality: max relative error %.3g\n", worst);
    assert_true(worst < 1e-5);
}

/* The one-repetition helper (what `mola metrics` runs) against every oracle figure. */
static void test_compute(void **state)
{
    (void)state;
    for (int c = 0; c < NCASES; c++) {
        tensor tp, tr, tg, tt, tm = { 0 }, w[6];
        const int64_t *params = load(cases[c], "params.npy", NPY_I64, &tp);
        const float *real = load(cases[c], "real.npy", NPY_F32, &tr);
        const float *gen = load(cases[c], "gen.npy", NPY_F32, &tg);
        const float *text = load(cases[c], "text.npy", NPY_F32, &tt);
        int has_mm = exists(cases[c], "mm.npy");
        const float *mm = has_mm ? load(cases[c], "mm.npy", NPY_F32, &tm) : NULL;
        const double *rg = load(cases[c], "rp_gen.npy", NPY_F64, &w[0]);
        const double *rr = load(cases[c], "rp_real.npy", NPY_F64, &w[1]);
        const double *fid = load(cases[c], "fid.npy", NPY_F64, &w[2]);
        const double *dg = load(cases[c], "div_gen.npy", NPY_F64, &w[3]);
        const double *dr = load(cases[c], "div_real.npy", NPY_F64, &w[4]);
        const double *mo = has_mm ? load(cases[c], "mmod.npy", NPY_F64, &w[5]) : NULL;
        metrics_set g, r;
        int used;
        mola_rng rng;
        mola_rng_seed(&rng, (uint64_t)params[0]);
        int N = (int)tr.shape[0], D = (int)tr.shape[1];
        assert_int_equal(metrics_compute(&g, &r, &used, real, gen, text, N, D, mm, has_mm ? (int)tm.shape[0] : 0,
                                         has_mm ? (int)tm.shape[1] : 0, &rng),
                         0);
        assert_int_equal(used, (int)rg[4]);
        for (int k = 0; k < 3; k++) assert_true(g.r_precision[k] == rg[k] && r.r_precision[k] == rr[k]);
        assert_true(rel(g.mm_dist, rg[3]) < 1e-5 && rel(r.mm_dist, rr[3]) < 1e-5);
        if (strcmp(cases[c], "same") != 0) assert_true(rel(g.fid, fid[0]) < 1e-4);
        assert_true(rel(g.diversity, dg[0]) < 1e-5 && rel(r.diversity, dr[0]) < 1e-5);
        if (has_mm)
            assert_true(rel(g.mmodality, mo[0]) < 1e-5);
        else
            assert_true(isnan(g.mmodality));
        assert_true(isnan(r.fid) && isnan(r.mmodality));
        for (int i = 0; i < 5 + has_mm; i++) tensor_free(&w[i]);
        tensor_free(&tp);
        tensor_free(&tr);
        tensor_free(&tg);
        tensor_free(&tt);
        tensor_free(&tm);
    }
}

static void test_choice(void **state)
{
    (void)state;
    mola_rng r;
    mola_rng_seed(&r, 42);
    int idx[300], scratch[301], seen[301];
    for (int rep = 0; rep < 20; rep++) {
        metrics_choice(idx, scratch, 301, 300, &r);
        memset(seen, 0, sizeof seen);
        for (int i = 0; i < 300; i++) {
            assert_in_range(idx[i], 0, 300);
            assert_int_equal(seen[idx[i]], 0);
            seen[idx[i]] = 1;
        }
    }
    /* k = n is a permutation; seeds matter */
    mola_rng a, b;
    mola_rng_seed(&a, 1);
    mola_rng_seed(&b, 2);
    int ia[30], ib[30], s[30];
    metrics_choice(ia, s, 30, 30, &a);
    metrics_choice(ib, s, 30, 30, &b);
    assert_true(memcmp(ia, ib, sizeof ia) != 0);
    assert_int_equal(metrics_diversity_pairs(4000), 300);
    assert_int_equal(metrics_diversity_pairs(301), 300);
    assert_int_equal(metrics_diversity_pairs(300), 100);
    assert_int_equal(metrics_diversity_pairs(101), 100);
    assert_int_equal(metrics_diversity_pairs(100), 99);
    assert_int_equal(metrics_diversity_pairs(1), 0);
}

/* Exact ties and perfect matches, whose answers are known without an oracle. */
static void test_r_precision_invariants(void **state)
{
    (void)state;
    enum { N = 70, D = 5 };
    float text[N * D], motion[N * D];
    mola_rng r;
    mola_rng_seed(&r, 9);
    for (int i = 0; i < N * D; i++) text[i] = (float)mola_randn_q16(&r) / 65536.0f;
    double top[3], mm;
    int used;
    /* motion == text: every true pair at distance 0, rank 0 */
    assert_int_equal(metrics_r_precision(top, &mm, &used, text, text, N, D, 32), 0);
    assert_int_equal(used, 64);
    assert_true(top[0] == 1.0 && top[2] == 1.0);
    assert_true(fabs(mm) < 1e-6);
    /* all motions identical: every row ties; the stable order ranks text i's
     * own motion at position i of its batch -> 1/32, 2/32, 3/32 */
    for (int i = 0; i < N; i++) memcpy(motion + i * D, text, D * sizeof(float));
    assert_int_equal(metrics_r_precision(top, &mm, &used, text, motion, N, D, 32), 0);
    assert_true(top[0] == 1.0 / 32 && top[1] == 2.0 / 32 && top[2] == 3.0 / 32);
    /* errors: fewer rows than a batch */
    mola_clear_error();
    assert_int_equal(metrics_r_precision(top, &mm, &used, text, motion, 31, D, 32), -1);
    assert_non_null(strstr(mola_last_error(), "31 rows"));
}

static void test_errors(void **state)
{
    (void)state;
    float x[3 * 30 * 2] = { 0 };
    double v;
    mola_rng r;
    mola_rng_seed(&r, 1);
    assert_int_equal(metrics_diversity(&v, x, 10, 2, 11, &r, NULL, NULL), -1);
    assert_int_equal(metrics_diversity(&v, x, 10, 2, 0, &r, NULL, NULL), -1);
    assert_int_equal(metrics_mmodality(&v, x, 3, 10, 2, 10, &r, NULL, NULL), -1); /* S must be < R */
    assert_int_equal(metrics_mmodality(&v, x, 3, 30, 2, 10, &r, NULL, NULL), 0);
    assert_true(v == 0.0);
    assert_int_equal(metrics_fid(&v, x, 1, x, 5, 2), -1);
    assert_non_null(strstr(mola_last_error(), "2 rows"));
}

static void test_interval(void **state)
{
    (void)state;
    double vals[20], mean, conf;
    for (int i = 0; i < 20; i++) vals[i] = i + 1;
    metrics_interval(&mean, &conf, vals, 20);
    assert_true(fabs(mean - 10.5) < 1e-12);
    /* population variance of 1..n is (n^2 - 1) / 12 */
    assert_true(fabs(conf - 1.96 * sqrt(399.0 / 12.0) / sqrt(20.0)) < 1e-12);
    metrics_set reps[20], m, c;
    for (int i = 0; i < 20; i++) {
        reps[i] = (metrics_set){ .fid = vals[i], .r_precision = { 0.5, 0.6, vals[i] }, .mm_dist = 3,
                                 .diversity = -vals[i], .mmodality = 2 * vals[i] };
    }
    metrics_summarize(&m, &c, reps, 20);
    assert_true(m.fid == mean && c.fid == conf);
    assert_true(m.r_precision[0] == 0.5 && c.r_precision[0] == 0);
    assert_true(m.r_precision[2] == mean && c.r_precision[2] == conf);
    assert_true(m.diversity == -mean && fabs(c.diversity - conf) < 1e-12);
    assert_true(fabs(m.mmodality - 2 * mean) < 1e-12 && fabs(c.mmodality - 2 * conf) < 1e-12);
}

/* PA-MPJPE: zero for a similar copy, unchanged by a similarity of the
 * prediction, a mirror image not aligned away, and for planar poses the
 * closed-form 2-D Procrustes optimum (a rotation in the plane, or a turn
 * about an in-plane axis, which mirrors the plane). */
static void pa_similar(float *out, const float *in, int J, double s, const double q[4], const double t[3])
{
    double w = q[0], x = q[1], y = q[2], z = q[3], n = sqrt(w * w + x * x + y * y + z * z);
    w /= n, x /= n, y /= n, z /= n;
    double R[3][3] = { { 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y) },
                       { 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x) },
                       { 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y) } };
    for (int j = 0; j < J; j++)
        for (int r = 0; r < 3; r++)
            out[3 * j + r] = (float)(s * (R[r][0] * in[3 * j] + R[r][1] * in[3 * j + 1] + R[r][2] * in[3 * j + 2]) + t[r]);
}

/* 2-D Procrustes of (x, z) points (proper, or mirrored first): mean error */
static double pa_planar(const float *p, const float *g, int J, int mirror)
{
    double cp[2] = { 0, 0 }, cg[2] = { 0, 0 }, C = 0, S = 0, var = 0;
    for (int j = 0; j < J; j++) {
        cp[0] += p[3 * j] / J, cp[1] += (mirror ? -1 : 1) * p[3 * j + 2] / J;
        cg[0] += g[3 * j] / J, cg[1] += g[3 * j + 2] / J;
    }
    for (int j = 0; j < J; j++) {
        double ax = p[3 * j] - cp[0], az = (mirror ? -1 : 1) * p[3 * j + 2] - cp[1], bx = g[3 * j] - cg[0], bz = g[3 * j + 2] - cg[1];
        C += ax * bx + az * bz, S += ax * bz - az * bx, var += ax * ax + az * az;
    }
    double th = atan2(S, C), sc = sqrt(C * C + S * S) / var, e = 0;
    for (int j = 0; j < J; j++) {
        double ax = p[3 * j] - cp[0], az = (mirror ? -1 : 1) * p[3 * j + 2] - cp[1];
        double rx = sc * (cos(th) * ax - sin(th) * az) + cg[0], rz = sc * (sin(th) * ax + cos(th) * az) + cg[1];
        e += hypot(rx - g[3 * j], rz - g[3 * j + 2]);
    }
    return e / J;
}

static void test_pa_mpjpe(void **state)
{
    (void)state;
    enum { J = 22 };
    float g[J * 3], p[J * 3], p2[J * 3];
    mola_rng r;
    mola_rng_seed(&r, 99);
    for (int trial = 0; trial < 20; trial++) {
        for (int i = 0; i < J * 3; i++) g[i] = (float)(mola_randn_q16(&r) / 65536.0 * 0.4);
        double q[4], t[3] = { 0.5, -1.0, 2.0 };
        for (int k = 0; k < 4; k++) q[k] = mola_randn_q16(&r) / 65536.0;
        pa_similar(p, g, J, 1.3, q, t);
        assert_true(metrics_pa_mpjpe_frame(p, g, J) < 1e-5); /* a similar copy */
        assert_true(metrics_pa_mpjpe_frame(g, g, J) < 1e-6);
        for (int i = 0; i < J * 3; i++) p[i] = g[i] + (float)(mola_randn_q16(&r) / 65536.0 * 0.05);
        double e = metrics_pa_mpjpe_frame(p, g, J);
        pa_similar(p2, p, J, 0.7, q, t); /* any similarity of the prediction changes nothing */
        if (!(fabs(metrics_pa_mpjpe_frame(p2, g, J) - e) < 1e-5 && e > 0.005 && e < 0.1))
            fail_msg("noisy: %.6f, after a similarity %.6f", e, metrics_pa_mpjpe_frame(p2, g, J));
        for (int j = 0; j < J; j++) p[3 * j] = -g[3 * j]; /* a mirror image stays wrong */
        for (int j = 0; j < J; j++) p[3 * j + 1] = g[3 * j + 1], p[3 * j + 2] = g[3 * j + 2];
        assert_true(metrics_pa_mpjpe_frame(p, g, J) > 0.02);
        /* planar poses: the better of the two 2-D optima */
        for (int j = 0; j < J; j++) {
            g[3 * j + 1] = 0, p[3 * j + 1] = 0;
            p[3 * j] = g[3 * j] * 0.8f + (float)(mola_randn_q16(&r) / 65536.0 * 0.1);
            p[3 * j + 2] = g[3 * j + 2] + (float)(mola_randn_q16(&r) / 65536.0 * 0.1);
        }
        /* (the 3-D optimum is one of the two 2-D ones: a rotation out of the plane only adds error) */
        double e0 = pa_planar(p, g, J, 0), e1 = pa_planar(p, g, J, 1), got = metrics_pa_mpjpe_frame(p, g, J);
        if (fabs(got - e0) > 1e-5 && fabs(got - e1) > 1e-5) fail_msg("planar: got %.6f, 2-D optima %.6f / %.6f", got, e0, e1);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_rng_replay),     cmocka_unit_test(test_distance_matrix),
        cmocka_unit_test(test_r_precision),    cmocka_unit_test(test_fid),
        cmocka_unit_test(test_fid_identities), cmocka_unit_test(test_diversity_mmodality),
        cmocka_unit_test(test_choice),         cmocka_unit_test(test_r_precision_invariants),
        cmocka_unit_test(test_errors),         cmocka_unit_test(test_interval),
        cmocka_unit_test(test_compute),       cmocka_unit_test(test_pa_mpjpe),
    };
    return cmocka_run_group_tests_name("metrics", tests, NULL, NULL);
}
