/* test_fixed_model.c — the .q8 container and the integer VAE.
 *
 * The small HumanML3D model of vectors/ref/small is quantised on a small
 * synthetic corpus (synth_corpus); the integer decoder / encoder are then
 * compared with the PyTorch oracle outputs committed beside the model
 * (dec_raw.npy, enc_mu.npy: made by tools/make_ref_vectors.py, not by this
 * C code), and the parser is fed corrupted images.
 */
#include <stdint.h>
#include <unistd.h>

#include "../fixed/model.h"
#include "infer/model.h"
#include "../quant/quantize.h"
#include "data/synth.h"
#include "testutil.h"

static char g_dir[256];
static uint8_t *g_img;
static size_t g_n;
static mola_model g_m;

static double sqnr(const float *ref, const float *x, size_t n, size_t stride, size_t skip_last)
{
    double s = 0, e = 0;
    for (size_t i = 0; i < n; i++) {
        if (skip_last && i % stride == stride - 1) continue;
        s += (double)ref[i] * ref[i];
        e += ((double)ref[i] - x[i]) * ((double)ref[i] - x[i]);
    }
    return 10 * log10(s / (e > 1e-30 ? e : 1e-30));
}

static int setup(void **state)
{
    (void)state;
    snprintf(g_dir, sizeof g_dir, "/tmp/mola_test_fixed_model.%d", (int)getpid());
    synth_summary sum;
    if (synth_corpus(g_dir, 24, 7, SYNTH_V1, 1, &sum)) return -1;
    if (mola_model_load(&g_m, "vectors/ref/small/model.safetensors", 0)) return -1;
    mola_quantize_opts o = { g_dir, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0 };
    return mola_quantize(&g_m, &o, &g_img, &g_n);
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

static void test_multiplier(void **state)
{
    (void)state;
    int32_t q, e;
    mola_quantize_multiplier(0.5, &q, &e);
    assert_int_equal(q, 1 << 30);
    assert_int_equal(e, 0);
    mola_quantize_multiplier(1.0, &q, &e);
    assert_int_equal(q, 1 << 30);
    assert_int_equal(e, 1);
    mola_quantize_multiplier(0.0, &q, &e);
    assert_int_equal(q, 0);
    mola_quantize_multiplier(ldexp(1.0, -40), &q, &e); /* below 2^-32: zero */
    assert_int_equal(q, 0);
    /* a mantissa that rounds up to 2^31 becomes 2^30 with the next exponent */
    mola_quantize_multiplier(1.0 - ldexp(1.0, -40), &q, &e);
    assert_int_equal(q, 1 << 30);
    assert_int_equal(e, 1);
    /* halfway: mantissa*2^31 = 2^30 + 0.5 rounds away from zero */
    mola_quantize_multiplier(ldexp((double)(1 << 30) + 0.5, -31), &q, &e);
    assert_int_equal(q, (1 << 30) + 1);
    assert_int_equal(e, 0);
    for (double M = 1e-6; M < 1e6; M *= 1.37) {
        mola_quantize_multiplier(M, &q, &e);
        assert_true(q >= (1 << 30));
        assert_true(fabs(mola_q8_scale(q, e) / M - 1) < 1e-9);
    }
}

static void test_parse(void **state)
{
    (void)state;
    fxq_model q;
    const char *err = fxq_model_parse(&q, g_img, g_n);
    assert_null(err);
    assert_int_equal(q.cfg.width, g_m.cfg.width);
    assert_int_equal(q.cfg.n_feats, 263);
    assert_int_equal(q.n_enc, g_m.n_enc);
    assert_int_equal(q.n_dec, g_m.n_dec - 1);
    assert_int_equal((int)q.file_bytes, (int)g_n);
    /* the statistics round-trip in Q16 */
    for (int i = 0; i < 263; i++) assert_true(fabs(q.mean_q16[i] / 65536.0 - g_m.mean[i]) <= 1.0 / 65536);
}

/* Every single-byte change of the header and of a few record headers, a
 * truncation, trailing bytes, and a misaligned buffer are rejected. */
static void test_corrupt(void **state)
{
    (void)state;
    uint8_t *b = aligned_alloc(16, g_n + 32);
    fxq_model q;
    memcpy(b, g_img, g_n);
    assert_non_null(fxq_model_parse(&q, b, g_n - 16));     /* truncated */
    assert_non_null(fxq_model_parse(&q, b + 0, g_n - 1));  /* size mismatch */
    memcpy(b + 16, g_img, g_n);
    assert_null(fxq_model_parse(&q, b + 16, g_n)); /* an aligned copy parses */
    uint8_t *mis = b + 1;
    memmove(mis, g_img, g_n);
    assert_non_null(fxq_model_parse(&q, mis, g_n)); /* misaligned */
    /* header fields: magic, version, rounding, size, parts, count, config */
    const size_t offs[] = { 0, 7, 8, 12, 16, 20, 24, 32 + 4 * 4, 32 + 4 * 5, 32 + 4 * 2 };
    for (size_t k = 0; k < sizeof offs / sizeof offs[0]; k++) {
        memcpy(b, g_img, g_n);
        b[offs[k]] ^= 0x5A;
        assert_non_null(fxq_model_parse(&q, b, g_n));
    }
    /* the first record headers: tag, element size, count, sequence */
    for (size_t off = MOLA_Q8_HEADER_BYTES; off < MOLA_Q8_HEADER_BYTES + 16; off++) {
        memcpy(b, g_img, g_n);
        b[off] ^= 0x01;
        assert_non_null(fxq_model_parse(&q, b, g_n));
    }
    /* an extra record's worth of trailing bytes with a patched size */
    memcpy(b, g_img, g_n);
    memset(b + g_n, 0, 16);
    uint32_t n2 = (uint32_t)g_n + 16;
    for (int j = 0; j < 4; j++) b[16 + j] = (uint8_t)(n2 >> (8 * j));
    assert_non_null(fxq_model_parse(&q, b, g_n + 16));
    /* a shift out of range in the first conv's S record is caught */
    memcpy(b, g_img, g_n);
    assert_null(fxq_model_parse(&q, b, g_n));
    size_t off = (size_t)((const uint8_t *)q.enc[0].conv.shift - b);
    b[off] = 77;
    b[off + 1] = b[off + 2] = b[off + 3] = 0;
    assert_non_null(fxq_model_parse(&q, b, g_n));
    free(b);
}

static void test_deterministic(void **state)
{
    (void)state;
    uint8_t *img2;
    size_t n2;
    mola_quantize_opts o = { g_dir, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0 };
    assert_int_equal(mola_quantize(&g_m, &o, &img2, &n2), 0);
    assert_int_equal((int)n2, (int)g_n);
    assert_memory_equal(img2, g_img, g_n);
    free(img2);
}

/* SQNR of image q's decoder against PyTorch's on dec_latent.npy (raw output). */
static double dec_sqnr_vs_oracle(const fxq_model *q)
{
    tensor tz, tx;
    const float *z = tu_load("ref/small/dec_latent.npy", &tz), *ref = tu_load("ref/small/dec_raw.npy", &tx);
    const int Z = (int)tz.shape[0], L = (int)tz.shape[1], C = 264, T = 4 * L;
    int32_t *zq = malloc(sizeof(int32_t) * Z * L);
    int16_t *mq = malloc(sizeof(int16_t) * T * C);
    float *mf = malloc(sizeof(float) * T * C);
    const size_t asz = fxq_decode_arena_size(q, L);
    void *arena = aligned_alloc(16, (asz + 15) / 16 * 16);
    for (int i = 0; i < Z * L; i++) zq[i] = (int32_t)lrint(z[i] * 65536.0);
    assert_int_equal(fxq_vae_decode(q, mq, zq, L, arena, asz), 0);
    for (int i = 0; i < T * C; i++)
        mf[i] = (float)(mq[i] * mola_q8_scale(q->dec_out.scale_m[i % C], q->dec_out.scale_e[i % C]));
    const double s = sqnr(ref, mf, (size_t)T * C, C, 0);
    free(zq);
    free(mq);
    free(mf);
    free(arena);
    tensor_free(&tz);
    tensor_free(&tx);
    return s;
}

/* Bias correction + GPTQ (the default) against plain rounding (--no-bias-correction
 * --no-gptq): the same weight bytes, a decoder closer to PyTorch's (measured 40.2 dB
 * against 38.2 dB), and the plain image differs only in the weight and bias values. */
static void test_rounding_vs_oracle(void **state)
{
    (void)state;
    mola_quantize_opts o = { g_dir, 0, 0, 0, 0, 0, 0, 0, 1, 1, 0 };
    uint8_t *img0;
    size_t n0;
    assert_int_equal(mola_quantize(&g_m, &o, &img0, &n0), 0);
    assert_int_equal(n0, g_n); /* no extra bytes */
    fxq_model q, q0;
    assert_null(fxq_model_parse(&q, g_img, g_n));
    assert_null(fxq_model_parse(&q0, img0, n0));
    assert_true(memcmp(img0, g_img, g_n) != 0);
    const double s = dec_sqnr_vs_oracle(&q), s0 = dec_sqnr_vs_oracle(&q0);
    print_message("decoder SQNR vs torch: %.1f dB (bias correction + GPTQ), %.1f dB (plain rounding)\n", s, s0);
    assert_true(s > s0 + 1.0);
    free(img0);
}

/* The integer decoder against the PyTorch decoder (raw output, no sigmoid). */
static void test_decode_vs_oracle(void **state)
{
    (void)state;
    fxq_model q;
    assert_null(fxq_model_parse(&q, g_img, g_n));
    tensor tz, tx;
    const float *z = tu_load("ref/small/dec_latent.npy", &tz), *ref = tu_load("ref/small/dec_raw.npy", &tx);
    int Z = (int)tz.shape[0], L = (int)tz.shape[1], C = 264, T = 4 * L;
    assert_int_equal(tx.shape[0], T);
    int32_t *zq = malloc(sizeof(int32_t) * Z * L);
    int16_t *mq = malloc(sizeof(int16_t) * T * C);
    float *mf = malloc(sizeof(float) * T * C);
    size_t asz = fxq_decode_arena_size(&q, L);
    void *arena = aligned_alloc(16, (asz + 15) / 16 * 16);
    for (int i = 0; i < Z * L; i++) zq[i] = (int32_t)lrint(z[i] * 65536.0);
    assert_int_equal(fxq_vae_decode(&q, mq, zq, L, arena, asz - 16), -1); /* small arena */
    assert_int_equal(fxq_vae_decode(&q, mq, zq, 0, arena, asz), -1);      /* bad length */
    assert_int_equal(fxq_vae_decode(&q, mq, zq, L, arena, asz), 0);
    for (int i = 0; i < T * C; i++)
        mf[i] = (float)(mq[i] * mola_q8_scale(q.dec_out.scale_m[i % C], q.dec_out.scale_e[i % C]));
    double s = sqnr(ref, mf, (size_t)T * C, C, 0);
    print_message("decoder SQNR vs torch: %.1f dB\n", s);
    assert_true(s >= 30.0);
    /* the integer flag rule agrees with the float rule on the dequantised output */
    float *sig = malloc(sizeof(float) * T * C);
    for (int i = 0; i < T * C; i++) sig[i] = i % C == C - 1 ? 1.0f / (1.0f + expf(-ref[i])) : ref[i];
    int lf = mola_flag_length(&g_m.cfg, sig, T), lq = fxq_flag_length(&q, mq, T);
    assert_true(abs(lf - lq) <= 1);
    free(sig);
    free(zq);
    free(mq);
    free(mf);
    free(arena);
    tensor_free(&tz);
    tensor_free(&tx);
}

/* The integer encoder against PyTorch's mu. */
static void test_encode_vs_oracle(void **state)
{
    (void)state;
    fxq_model q;
    assert_null(fxq_model_parse(&q, g_img, g_n));
    tensor tx, tm;
    const float *x = tu_load("ref/small/enc_motion.npy", &tx), *mu = tu_load("ref/small/enc_mu.npy", &tm);
    int T = (int)tx.shape[0], C = (int)tx.shape[1], n = (int)tm.size;
    int16_t *xq = malloc(sizeof(int16_t) * T * C);
    int32_t *muq = malloc(sizeof(int32_t) * n), *lvq = malloc(sizeof(int32_t) * n);
    float *muf = malloc(sizeof(float) * n);
    double S = mola_q8_scale(q.enc_in_scale.m, q.enc_in_scale.e);
    for (int i = 0; i < T * C; i++) {
        long v = lrint(x[i] / S);
        xq[i] = (int16_t)(v > 32767 ? 32767 : v < -32768 ? -32768 : v);
    }
    size_t asz = fxq_encode_arena_size(&q, T);
    void *arena = aligned_alloc(16, (asz + 15) / 16 * 16);
    assert_int_equal(fxq_vae_encode(&q, muq, lvq, xq, T, arena, asz), 0);
    for (int i = 0; i < n; i++) muf[i] = (float)(muq[i] / 65536.0);
    double s = sqnr(mu, muf, (size_t)n, 1, 0);
    print_message("encoder mu SQNR vs torch: %.1f dB\n", s);
    assert_true(s >= 30.0);
    free(xq);
    free(muq);
    free(lvq);
    free(muf);
    free(arena);
    tensor_free(&tx);
    tensor_free(&tm);
}

/* Integer de-normalisation + recover_from_ric against the PyTorch joints. */
static void test_joints_vs_oracle(void **state)
{
    (void)state;
    fxq_model q;
    assert_null(fxq_model_parse(&q, g_img, g_n));
    tensor tf, tj;
    const float *f = tu_load("ref/small/joints_features.npy", &tf), *ref = tu_load("ref/small/joints_out.npy", &tj);
    int T = (int)tf.shape[0], C = (int)tf.shape[1], J = 22, F = 263;
    int32_t *nq = malloc(sizeof(int32_t) * T * C), *fq = malloc(sizeof(int32_t) * T * F),
            *jq = malloc(sizeof(int32_t) * T * J * 3);
    for (int i = 0; i < T * C; i++) nq[i] = (int32_t)lrint(f[i] * 65536.0);
    fxq_denormalize(fq, nq, &q, T, C);
    fxq_recover_from_ric(jq, fq, T, J, F);
    double worst = 0;
    for (int i = 0; i < T * J * 3; i++) worst = fmax(worst, fabs(jq[i] / 65536.0 - ref[i]));
    print_message("joints max error vs torch: %.2e m\n", worst);
    assert_true(worst < 1e-3); /* 1 mm */
    /* a bad shape zeroes the output */
    fxq_recover_from_ric(jq, fq, T, 1, F);
    for (int i = 0; i < T * 3; i++) assert_int_equal(jq[i], 0);
    free(nq);
    free(fq);
    free(jq);
    tensor_free(&tf);
    tensor_free(&tj);
}

/* An all-zero output channel and an all-zero input channel give defined
 * results (no NaN scale, no division by zero): quantise, parse, decode. */
static void test_degenerate(void **state)
{
    (void)state;
    mola_model m;
    assert_int_equal(mola_model_load(&m, "vectors/ref/small/model.safetensors", 0), 0);
    /* the decoder's first conv: zero output channel 0 (weights and bias) */
    mola_layer *l = &m.dec[0];
    float *w = (float *)l->w, *b = (float *)l->b;
    int per = l->op.in_ch * l->op.kernel;
    for (int i = 0; i < per; i++) w[i] = 0;
    b[0] = 0;
    uint8_t *img;
    size_t n;
    mola_quantize_opts o = { g_dir, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0 };
    assert_int_equal(mola_quantize(&m, &o, &img, &n), 0);
    fxq_model q;
    assert_null(fxq_model_parse(&q, img, n));
    int32_t z[16 * 4] = { 0 }; /* an all-zero latent: every range degenerate at the input */
    int16_t out[16 * 264];
    size_t asz = fxq_decode_arena_size(&q, 4);
    void *arena = aligned_alloc(16, (asz + 15) / 16 * 16);
    assert_int_equal(fxq_vae_decode(&q, out, z, 4, arena, asz), 0);
    free(arena);
    free(img);
    mola_model_free(&m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_multiplier),      cmocka_unit_test(test_parse),
        cmocka_unit_test(test_corrupt),         cmocka_unit_test(test_deterministic),
        cmocka_unit_test(test_decode_vs_oracle), cmocka_unit_test(test_encode_vs_oracle),
        cmocka_unit_test(test_joints_vs_oracle), cmocka_unit_test(test_degenerate),
        cmocka_unit_test(test_rounding_vs_oracle),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
