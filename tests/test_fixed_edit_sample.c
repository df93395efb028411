/* test_fixed_edit_sample.c — the integer guided sampler of editing
 * (fixed/edit_sample.c, Algorithm 1 with time travel in integers):
 *   - edit scale 0 with r = 1 is fxq_sample bit for bit (the invariant);
 *   - 10 guided steps from the PyTorch oracle's initial latent against the
 *     oracle's result (vectors/ref/edit/steps_*, tools/make_edit_vectors.py)
 *     and against ref/infer/edit.c on the same inputs, for the quadratic, constant
 *     and r = 2 schedules;
 *   - the time-travel noise is the shared generator's, in the float's order:
 *     after a run the generator has advanced by exactly (r - 1) Z L draws per
 *     step, and the integer r = 2 run follows the float r = 2 run;
 *   - a bad repeat entry, a negative scale, a small arena return -1.
 * With MOLA_EDIT_MODEL set it prints the accuracy report of
 * tools/fixed_edit_accuracy.sh instead (report_main).
 * The .q8 (VAE and denoiser) is made in process by the quantiser. */
#include <stdint.h>
#include <unistd.h>

#include "../fixed/edit.h"
#include "../fixed/model.h"
#include "infer/edit.h"
#include "infer/model.h"
#include "../quant/quantize.h"
#include "data/synth.h"
#include "testutil.h"

static char g_dir[256];
static uint8_t *g_img;
static size_t g_n;
static mola_model g_m;
static fxq_model g_q;

static int setup(void **state)
{
    (void)state;
    mola_quiet = 1;
    snprintf(g_dir, sizeof g_dir, "/tmp/mola_test_fixed_edit_sample.%d", (int)getpid());
    synth_summary sum;
    if (synth_corpus(g_dir, 24, 7, SYNTH_V1, 1, &sum)) return -1;
    if (mola_model_load(&g_m, "vectors/ref/small/model.safetensors", 0)) return -1;
    mola_quantize_opts o = { 0 };
    o.calib_dir = g_dir;
    if (mola_quantize(&g_m, &o, &g_img, &g_n)) return -1;
    if (fxq_model_parse(&g_q, g_img, g_n)) return -1;
    return (g_q.parts & MOLA_PART_DENOISER) ? 0 : -1;
}

static int teardown(void **state)
{
    (void)state;
    free(g_img);
    mola_model_free(&g_m);
    char cmd[400];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
    return system(cmd) == 0 ? 0 : -1;
}

static int32_t q16(float x)
{
    double v = floor((double)x * 65536.0 + 0.5);
    if (x != 0.0f && v == 0.0) v = x > 0 ? 1 : -1;
    return (int32_t)(v > 2147483647.0 ? 2147483647.0 : v < -2147483648.0 ? -2147483648.0 : v);
}

static void *arena_for(size_t n) { return aligned_alloc(16, (n + 15) / 16 * 16); }

/* relative L2 error of a (Q16) against r (float) */
static double rel_l2(const int32_t *a, const float *r, size_t n)
{
    double e = 0, s = 0;
    for (size_t i = 0; i < n; i++) {
        const double d = a[i] / 65536.0 - r[i];
        e += d * d;
        s += (double)r[i] * r[i];
    }
    return sqrt(e / (s + 1e-300));
}

typedef struct {
    tensor ti, tt, tc;
    const float *init, *text, *control;
    int Z, L, N, D;
    int32_t *zq, *tq, *cq;
} inputs;

static void load_inputs(inputs *in)
{
    in->init = tu_load("ref/edit/steps_init.npy", &in->ti);
    in->text = tu_load("ref/edit/steps_text.npy", &in->tt);
    in->control = tu_load("ref/edit/steps_control.npy", &in->tc);
    in->Z = (int)in->ti.shape[0], in->L = (int)in->ti.shape[1], in->N = (int)in->tc.shape[0];
    in->D = (int)in->tt.shape[0];
    in->zq = malloc(sizeof(int32_t) * in->Z * in->L);
    in->tq = malloc(sizeof(int32_t) * in->D);
    in->cq = malloc(sizeof(int32_t) * in->N * 22 * 3);
    for (int i = 0; i < in->Z * in->L; i++) in->zq[i] = q16(in->init[i]);
    for (int i = 0; i < in->D; i++) in->tq[i] = q16(in->text[i]);
    for (int i = 0; i < in->N * 22 * 3; i++) in->cq[i] = q16(in->control[i]);
}

static void free_inputs(inputs *in)
{
    free(in->zq), free(in->tq), free(in->cq);
    tensor_free(&in->ti), tensor_free(&in->tt), tensor_free(&in->tc);
}

/* Edit scale 0, r = 1: fxq_sample exactly; a non-zero scale moves it. */
static void scale0_is_sample(void **state)
{
    (void)state;
    inputs in;
    load_inputs(&in);
    const size_t n = (size_t)in.Z * in.L;
    int32_t *a = malloc(sizeof(int32_t) * n), *b = malloc(sizeof(int32_t) * n);
    size_t asz = fxq_edit_arena_size(&g_q, in.L, in.N), ssz = fxq_sample_arena_size(&g_q, in.L);
    assert_true(asz > 0);
    void *arena = arena_for(asz > ssz ? asz : ssz);
    mola_rng rng;
    mola_rng_seed(&rng, 1);
    memcpy(a, in.zq, sizeof(int32_t) * n);
    memcpy(b, in.zq, sizeof(int32_t) * n);
    assert_int_equal(fxq_edit_sample(&g_q, a, in.tq, in.L, in.cq, in.N, 7, 11 << 16, 0, 0, NULL, &rng, arena, asz), 0);
    assert_int_equal(fxq_sample(&g_q, b, in.tq, in.L, 7, 11 << 16, arena, ssz), 0);
    assert_memory_equal(a, b, sizeof(int32_t) * n);
    const uint64_t s0 = rng.s;
    mola_rng_seed(&rng, 1);
    assert_true(rng.s == s0); /* r = 1 draws no noise */
    memcpy(a, in.zq, sizeof(int32_t) * n);
    assert_int_equal(
        fxq_edit_sample(&g_q, a, in.tq, in.L, in.cq, in.N, 7, 11 << 16, 1 << 15, 0, NULL, &rng, arena, asz), 0);
    assert_true(memcmp(a, b, sizeof(int32_t) * n) != 0);
    /* bad inputs */
    int rep[7] = { 1, 1, 0, 1, 1, 1, 1 };
    assert_int_equal(fxq_edit_sample(&g_q, a, in.tq, in.L, in.cq, in.N, 7, 11 << 16, 1 << 15, 0, rep, &rng, arena, asz),
                     -1);
    assert_int_equal(fxq_edit_sample(&g_q, a, in.tq, in.L, in.cq, in.N, 7, 11 << 16, -1, 0, NULL, &rng, arena, asz), -1);
    assert_int_equal(
        fxq_edit_sample(&g_q, a, in.tq, in.L, in.cq, in.N, 7, 11 << 16, 1 << 15, 0, NULL, &rng, arena, asz - 16), -1);
    assert_int_equal(fxq_edit_sample(&g_q, a, in.tq, in.L, in.cq, 4 * in.L + 1, 7, 11 << 16, 1 << 15, 0, NULL, &rng,
                                     arena, asz),
                     -1);
    assert_true(fxq_edit_arena_size(&g_q, in.L, 4 * in.L + 1) == 0);
    free(a), free(b), free(arena);
    free_inputs(&in);
}

/* 10 guided steps against torch and ref/infer/edit.c. */
static void run_steps(const char *tag, int mode, float s, int r, uint64_t seed, double tol)
{
    inputs in;
    load_inputs(&in);
    tensor tl;
    char p[128];
    snprintf(p, sizeof p, "ref/edit/steps_%s_latents.npy", tag);
    const float *lat = tu_load(p, &tl);
    const size_t n = (size_t)in.Z * in.L;
    int rep[10];
    for (int i = 0; i < 10; i++) rep[i] = r;
    int32_t *a = malloc(sizeof(int32_t) * n);
    memcpy(a, in.zq, sizeof(int32_t) * n);
    size_t asz = fxq_edit_arena_size(&g_q, in.L, in.N);
    void *arena = arena_for(asz);
    mola_rng rng, rf;
    mola_rng_seed(&rng, seed);
    assert_int_equal(fxq_edit_sample(&g_q, a, in.tq, in.L, in.cq, in.N, 10, 11 << 16, (int32_t)lrint(s * 65536.0), mode,
                                     rep, &rng, arena, asz),
                     0);
    /* the generator advanced by exactly (r - 1) Z L draws per step */
    mola_rng_seed(&rf, seed);
    for (size_t k = 0; k < (size_t)10 * (r - 1) * n; k++) mola_randn_q16(&rf);
    assert_true(rf.s == rng.s);
    /* the float reference on the same Q16 inputs */
    float *zf = malloc(sizeof(float) * n), *tf = malloc(sizeof(float) * in.D), *cf = malloc(sizeof(float) * in.N * 66);
    for (size_t i = 0; i < n; i++) zf[i] = (float)(in.zq[i] / 65536.0);
    for (int i = 0; i < in.D; i++) tf[i] = (float)(in.tq[i] / 65536.0);
    for (int i = 0; i < in.N * 66; i++) cf[i] = (float)(in.cq[i] / 65536.0);
    mola_edit_opts o = { 10, 11.0f, s, mode, rep };
    mola_rng_seed(&rf, seed);
    assert_int_equal(mola_edit_sample(&g_m, zf, tf, in.L, cf, in.N, &o, &rf, NULL), 0);
    const double e_t = rel_l2(a, lat + (size_t)10 * n, n), e_f = rel_l2(a, zf, n);
    uint32_t sum = 2166136261u; /* FNV-1a of the integer result (tools/fixed_edit_accuracy.sh compares builds) */
    for (size_t i = 0; i < n; i++)
        for (int k = 0; k < 4; k++) sum = (sum ^ (((uint32_t)a[i] >> (8 * k)) & 0xffu)) * 16777619u;
    print_message("integer edit sampler %s checksum %08x\n", tag, sum);
    /* how well posed the comparison is: the float run from an initial latent
     * changed by 1e-3 (a fixed pattern) against the float run */
    {
        float *zp = malloc(sizeof(float) * n);
        int32_t *zi = calloc(n, sizeof(int32_t));
        for (size_t i = 0; i < n; i++) zp[i] = (float)(in.zq[i] / 65536.0) + 1e-3f * (float)((int)(i * 7919 % 13) - 6) / 6.0f;
        mola_rng_seed(&rf, seed);
        assert_int_equal(mola_edit_sample(&g_m, zp, tf, in.L, cf, in.N, &o, &rf, NULL), 0);
        for (size_t i = 0; i < n; i++) zi[i] = (int32_t)lrint(zp[i] * 65536.0);
        print_message("  float sensitivity (%s, scale %g): initial latent +-1e-3 moves the result by rel L2 %.4f\n", tag,
                      (double)s, rel_l2(zi, zf, n));
        free(zp), free(zi);
    }
    /* the control loss of both results, measured by the float loss */
    mola_edit_ws ws;
    assert_int_equal(mola_edit_ws_init(&ws, &g_m, in.L, in.N), 0);
    float *za = malloc(sizeof(float) * n);
    for (size_t i = 0; i < n; i++) za[i] = (float)(a[i] / 65536.0);
    double loss_i, loss_f, loss_0;
    mola_edit_loss_grad(&ws, &g_m, NULL, &loss_i, za, cf);
    mola_edit_loss_grad(&ws, &g_m, NULL, &loss_f, zf, cf);
    /* and of the unguided generation from the same start */
    memcpy(a, in.zq, sizeof(int32_t) * n);
    assert_int_equal(fxq_edit_sample(&g_q, a, in.tq, in.L, in.cq, in.N, 10, 11 << 16, 0, mode, NULL, &rng, arena, asz), 0);
    for (size_t i = 0; i < n; i++) za[i] = (float)(a[i] / 65536.0);
    mola_edit_loss_grad(&ws, &g_m, NULL, &loss_0, za, cf);
    mola_edit_ws_free(&ws);
    free(za);
    print_message("integer edit, 10 guided steps (%s, scale %g): latent rel L2 vs torch %.4f, vs ref/infer/edit.c %.4f; "
                  "control loss integer %.3f, float %.3f, unguided %.3f m\n",
                  tag, (double)s, e_t, e_f, loss_i, loss_f, loss_0);
    if (tol > 0) {
        assert_true(e_t <= tol);
        assert_true(e_f <= tol);
    }
    /* the editing objective: the integer run is guided (below the unguided
     * loss) and within the target's 1.5x of the float run's loss */
    assert_true(loss_i < loss_0);
    assert_true(loss_i <= 1.5 * loss_f);
    free(a), free(zf), free(tf), free(cf), free(arena);
    tensor_free(&tl);
    free_inputs(&in);
}

/* Tolerances.  The float sampler itself is chaotic at large step sizes: a
 * 1e-3 change of the initial latent moves its 10-step result by 3 % at
 * constant 0.3, 49 % at quadratic 2 and 62 % at quadratic 2 with r = 2 (the
 * "float sensitivity" lines above), so the latent is compared only where
 * the problem is well conditioned (constant 0.3: integer vs float 8 %);
 * elsewhere the editing objective is (the control loss, within the 1.5x target of doc/fixed-point.md). */
static void steps_quadratic(void **state) { (void)state; run_steps("q", 0, 2.0f, 1, 0, -1); }
static void steps_constant(void **state) { (void)state; run_steps("c", 1, 0.3f, 1, 0, 0.15); }
static void steps_time_travel(void **state) { (void)state; run_steps("r2", 0, 2.0f, 2, 5, -1); }

/* cosine similarity and relative L2 error of a against the reference r */
static void agree(const double *a, const double *r, size_t n, double *cos, double *rel)
{
    double ar = 0, aa = 0, rr = 0, ee = 0;
    for (size_t i = 0; i < n; i++) {
        ar += a[i] * r[i];
        aa += a[i] * a[i];
        rr += r[i] * r[i];
        ee += (a[i] - r[i]) * (a[i] - r[i]);
    }
    *cos = ar / sqrt(aa * rr + 1e-300);
    *rel = sqrt(ee / (rr + 1e-300));
}

/* ---- accuracy report on any model (tools/fixed_edit_accuracy.sh) ----------
 * MOLA_EDIT_MODEL=M.safetensors MOLA_EDIT_Q8=M.q8 [MOLA_EDIT_CONTROL=C.npy]:
 * instead of the unit tests, print the agreement of the integer gradient
 * with ref/infer/edit.c on that model (the q8 made from it) for z0 ~ N(0, I) from
 * the shared generator (seeds 1..4) and the control of vectors/ref/edit
 * (37 frames) and, when given, C (N, 22, 3); and the editing arena for
 * L = 50, N = 196.  One "grad ..." line per case, "arena ..." at the end. */
static int report_main(void)
{
    mola_quiet = 1;
    const char *mp = getenv("MOLA_EDIT_MODEL"), *qp = getenv("MOLA_EDIT_Q8"), *cp = getenv("MOLA_EDIT_CONTROL");
    mola_model m;
    fxq_model q;
    uint8_t *buf = NULL;
    if (!qp || mola_model_load(&m, mp, 0) || mola_q8_load(qp, &q, &buf)) {
        fprintf(stderr, "report: %s\n", qp ? mola_last_error() : "MOLA_EDIT_Q8 not set");
        return 2;
    }
    const int Z = m.cfg.latent_dim, J = m.cfg.n_joints;
    for (int which = 0; which < (cp ? 2 : 1); which++) {
        tensor tc;
        if (npy_read(which ? cp : "vectors/ref/edit/grad_control.npy", &tc) || tc.dtype != NPY_F32) {
            fprintf(stderr, "report: bad control\n");
            return 2;
        }
        const int N = (int)tc.shape[0], L = mola_latent_frames(&m.cfg, N);
        const size_t nz = (size_t)Z * L, nc = (size_t)N * J * 3;
        int32_t *zq = malloc(sizeof(int32_t) * nz), *cq = malloc(sizeof(int32_t) * nc), *gq = malloc(sizeof(int32_t) * nz);
        float *zf = malloc(sizeof(float) * nz), *cf = malloc(sizeof(float) * nc), *gf = malloc(sizeof(float) * nz);
        double *a = malloc(sizeof(double) * nz), *r = malloc(sizeof(double) * nz);
        for (size_t i = 0; i < nc; i++) cq[i] = q16(((float *)tc.data)[i]), cf[i] = (float)(cq[i] / 65536.0);
        size_t asz = fxq_edit_grad_arena_size(&q, L, N);
        void *arena = arena_for(asz);
        mola_edit_ws ws;
        if (!asz || mola_edit_ws_init(&ws, &m, L, N)) return 2;
        for (int seed = 1; seed <= 4; seed++) {
            mola_rng rng;
            mola_rng_seed(&rng, (uint64_t)seed);
            for (size_t i = 0; i < nz; i++) zq[i] = mola_randn_q16(&rng), zf[i] = (float)(zq[i] / 65536.0);
            int64_t lq;
            double lf, cs, rel;
            double t0 = mola_now();
            if (fxq_edit_loss_grad(&q, gq, &lq, zq, cq, L, N, arena, asz)) return 2;
            double t1 = mola_now();
            mola_edit_loss_grad(&ws, &m, gf, &lf, zf, cf);
            double t2 = mola_now();
            for (size_t i = 0; i < nz; i++) a[i] = gq[i] / 65536.0, r[i] = gf[i];
            agree(a, r, nz, &cs, &rel);
            printf("grad %s seed %d N %d: cos %.4f rel %.4f loss_int %.4f loss_float %.4f ms_int %.1f ms_float %.1f\n",
                   which ? "control-file" : "grad_control", seed, N, cs, rel, lq / 65536.0, lf, 1e3 * (t1 - t0),
                   1e3 * (t2 - t1));
        }
        mola_edit_ws_free(&ws);
        free(arena), free(zq), free(cq), free(gq), free(zf), free(cf), free(gf), free(a), free(r);
        tensor_free(&tc);
    }
    const int Lmax = m.cfg.max_frames / mola_latent_factor(&m.cfg), Nmax = m.cfg.max_frames - 4;
    printf("arena grad L %d N %d: %zu bytes; edit (with the guided denoiser): %zu bytes; denoiser alone %zu\n", Lmax,
           Nmax, fxq_edit_grad_arena_size(&q, Lmax, Nmax), fxq_edit_arena_size(&q, Lmax, Nmax),
           (q.parts & MOLA_PART_DENOISER) ? fxq_dit_arena_size(&q, Lmax) : (size_t)0);
    mola_model_free(&m);
    free(buf);
    return 0;
}

int main(void)
{
    if (getenv("MOLA_EDIT_MODEL")) return report_main();
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(scale0_is_sample),
        cmocka_unit_test(steps_quadratic),
        cmocka_unit_test(steps_constant),
        cmocka_unit_test(steps_time_travel),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
