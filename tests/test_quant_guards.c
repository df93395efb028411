/* test_quant_guards.c — numerical guards of the quantiser
 * (doc/reliability.md "Numerical guards"), through quant/quantize.h only.
 *
 * The small HumanML3D model of vectors/ref/small is modified in memory and
 * quantised on a synthetic corpus (synth_corpus); the integer VAE of the
 * image is compared with the float VAE of the same modified model:
 *  - an all-zero weight channel (weights and bias 0) of the decoder's output
 *    conv and of the encoder's mu head: quantised weights and bias 0, a
 *    defined multiplier and output scale, and that output channel exactly 0;
 *  - an all-zero activation tensor (calibration range [0, 0]: a whole conv
 *    zeroed, so its output is 0 on every calibration clip): the tensor gets
 *    the documented scale 1, the image parses, and the integer encoder /
 *    decoder still follow the float ones (>= 30 dB);
 *  - a calibration set with an outlier (one value of one clip 1e3 m): no
 *    clipping, the input scale covers the outlier (S = 2 max|x| / 32767), and
 *    the price is resolution on ordinary motion (measured, printed);
 *  - a calibration value so large that the float forward overflows (1e30):
 *    refused with a message naming the folder (calib_overflow_refused;
 *    doc/reliability.md).
 */
#include <unistd.h>

#include "../fixed/model.h"
#include "infer/model.h"
#include "../quant/quantize.h"
#include "data/synth.h"
#include "testutil.h"

static char g_dir[200];
static const int g_c_out = 7;  /* the decoder output channel zeroed */
static const int g_k_mu = 1;   /* the mu channel zeroed */

static int setup(void **state)
{
    (void)state;
    snprintf(g_dir, sizeof g_dir, "/tmp/mola_test_quant_guards.%d", (int)getpid());
    synth_summary sum;
    return synth_corpus(g_dir, 12, 7, SYNTH_V1, 1, &sum);
}

static int teardown(void **state)
{
    (void)state;
    char cmd[800];
    snprintf(cmd, sizeof cmd, "rm -rf '%s' '%s.outlier' '%s.huge'", g_dir, g_dir, g_dir);
    return system(cmd) == 0 ? 0 : -1;
}

static double sqnr(const float *ref, const float *x, size_t n)
{
    double s = 0, e = 0;
    for (size_t i = 0; i < n; i++) {
        s += (double)ref[i] * ref[i];
        e += ((double)ref[i] - x[i]) * ((double)ref[i] - x[i]);
    }
    return 10 * log10((s > 1e-30 ? s : 1e-30) / (e > 1e-30 ? e : 1e-30));
}

/* quantise m on dir into a parsed model (*img owns the bytes) */
static void quantise(const mola_model *m, const char *dir, fxq_model *q, uint8_t **img)
{
    size_t n;
    mola_quantize_opts o = { .calib_dir = dir };
    if (mola_quantize(m, &o, img, &n)) fail_msg("%s", mola_last_error());
    const char *err = fxq_model_parse(q, *img, n);
    if (err) fail_msg("the quantiser's image does not parse: %s", err);
}

/* Integer decode of dec_latent.npy -> dequantised motion (T, C) into mf,
 * the float decode (raw flag) into ref.  Returns T * C. */
static size_t decode_both(const mola_model *m, const fxq_model *q, float **mf, float **ref, int16_t **mq)
{
    tensor tz;
    const float *z = tu_load("ref/small/dec_latent.npy", &tz);
    const int Z = (int)tz.shape[0], L = (int)tz.shape[1], C = mola_motion_channels(&m->cfg);
    const int T = L * mola_latent_factor(&m->cfg);
    int32_t *zq = malloc(sizeof(int32_t) * Z * L); // latent (Z, L) Q16
    *mq = malloc(sizeof(int16_t) * T * C);         // motion (T, C) s16
    *mf = malloc(sizeof(float) * T * C);
    *ref = malloc(sizeof(float) * T * C);
    for (int i = 0; i < Z * L; i++) zq[i] = (int32_t)lrint(z[i] * 65536.0);
    size_t asz = fxq_decode_arena_size(q, L);
    void *arena = aligned_alloc(16, (asz + 15) / 16 * 16);
    assert_int_equal(fxq_vae_decode(q, *mq, zq, L, arena, asz), 0);
    for (int i = 0; i < T * C; i++)
        (*mf)[i] = (float)((*mq)[i] * mola_q8_scale(q->dec_out.scale_m[i % C], q->dec_out.scale_e[i % C]));
    assert_int_equal(mola_vae_decode(m, *ref, z, L, 0), 0);
    free(zq);
    free(arena);
    tensor_free(&tz);
    return (size_t)T * C;
}

/* Integer encode of enc_motion.npy -> mu (Z, Lz) Q16 into muq, as float into
 * muf, the float mu into ref.  Returns Z * Lz. */
static size_t encode_both(const mola_model *m, const fxq_model *q, int32_t **muq, float **muf, float **ref)
{
    tensor tx;
    const float *x = tu_load("ref/small/enc_motion.npy", &tx);
    const int T = (int)tx.shape[0], C = (int)tx.shape[1];
    const int n = m->cfg.latent_dim * mola_vae_latent_len(&m->cfg, T);
    int16_t *xq = malloc(sizeof(int16_t) * T * C); // motion (T, C) s16 at the input scale
    *muq = malloc(sizeof(int32_t) * n);
    *muf = malloc(sizeof(float) * n);
    *ref = malloc(sizeof(float) * n);
    const double S = mola_q8_scale(q->enc_in_scale.m, q->enc_in_scale.e);
    assert_true(S > 0 && isfinite(S));
    for (int i = 0; i < T * C; i++) {
        long v = lrint(x[i] / S);
        xq[i] = (int16_t)(v > 32767 ? 32767 : v < -32768 ? -32768 : v);
    }
    size_t asz = fxq_encode_arena_size(q, T);
    void *arena = aligned_alloc(16, (asz + 15) / 16 * 16);
    assert_int_equal(fxq_vae_encode(q, *muq, NULL, xq, T, arena, asz), 0);
    for (int i = 0; i < n; i++) (*muf)[i] = (float)((*muq)[i] / 65536.0);
    assert_int_equal(mola_vae_encode(m, *ref, NULL, x, T), 0);
    free(xq);
    free(arena);
    tensor_free(&tx);
    return (size_t)n;
}

/* zero output channel o of a conv layer: weights (o, :, :) and bias[o] */
static void zero_channel(mola_layer *l, int o)
{
    const int per = l->op.in_ch * l->op.kernel;
    float *w = (float *)l->w, *b = (float *)l->b;
    for (int i = 0; i < per; i++) w[(size_t)o * per + i] = 0;
    if (b) b[o] = 0;
}

static void zero_layer(mola_layer *l)
{
    for (int o = 0; o < l->op.out_ch; o++) zero_channel(l, o);
}

/* An all-zero weight channel: q = 0, bias 0, a defined multiplier, the
 * output channel's scale 2^-16 (the degenerate rule), the channel exactly 0,
 * the other channels as the float model's. */
static void zero_weight_channel(void **state)
{
    (void)state;
    mola_model m;
    assert_int_equal(mola_model_load(&m, "vectors/ref/small/model.safetensors", 0), 0);
    mola_layer *last = &m.dec[m.n_dec - 1];
    zero_channel(last, g_c_out);
    zero_channel(&m.enc_mu, g_k_mu);
    fxq_model q;
    uint8_t *img;
    quantise(&m, g_dir, &q, &img);

    const fxq_conv *dc = &q.dec_out.l.conv;
    const int per = last->op.in_ch * last->op.kernel, C = last->op.out_ch;
    for (int i = 0; i < per; i++) assert_int_equal(dc->w[(size_t)g_c_out * per + i], 0);
    assert_true(dc->bias[g_c_out] == 0);
    assert_true(dc->mult[g_c_out] >= 0 && dc->shift[g_c_out] >= -31 && dc->shift[g_c_out] <= 30);
    assert_true(mola_q8_scale(q.dec_out.scale_m[g_c_out], q.dec_out.scale_e[g_c_out]) == 1.0 / 65536);
    const fxq_conv *mc = &q.enc_mu.l.conv;
    const int per_mu = m.enc_mu.op.in_ch * m.enc_mu.op.kernel;
    for (int i = 0; i < per_mu; i++) assert_int_equal(mc->w[(size_t)g_k_mu * per_mu + i], 0);
    assert_true(mc->bias[g_k_mu] == 0);

    float *mf, *ref;
    int16_t *mq;
    size_t n = decode_both(&m, &q, &mf, &ref, &mq);
    for (size_t i = g_c_out; i < n; i += C) {
        assert_int_equal(mq[i], 0);
        assert_true(ref[i] == 0.0f); /* the float model agrees: a zero channel is 0 */
    }
    double s = sqnr(ref, mf, n);
    print_message("decoder with a zero output channel: SQNR %.1f dB vs the float model\n", s);
    assert_true(s >= 30.0);
    free(mf);
    free(ref);
    free(mq);

    int32_t *muq;
    float *muf, *mur;
    n = encode_both(&m, &q, &muq, &muf, &mur);
    const int Lz = (int)n / m.cfg.latent_dim;
    for (int t = 0; t < Lz; t++) assert_int_equal(muq[(size_t)g_k_mu * Lz + t], 0);
    s = sqnr(mur, muf, n);
    print_message("encoder with a zero mu channel: SQNR %.1f dB vs the float model\n", s);
    assert_true(s >= 30.0);
    free(muq);
    free(muf);
    free(mur);
    free(img);
    mola_model_free(&m);
}

/* An all-zero activation tensor: the first conv of the encoder and of the
 * decoder zeroed entirely, so their outputs are 0 on every calibration clip
 * (range [0, 0], scale 1 by the degenerate rule: every q = 0, exactly 0).
 * Everything after it is bias-driven; the integer VAE follows the float one. */
static void zero_activation_tensor(void **state)
{
    (void)state;
    mola_model m;
    assert_int_equal(mola_model_load(&m, "vectors/ref/small/model.safetensors", 0), 0);
    assert_int_equal(m.enc[0].op.kind, MOLA_OP_CONV1D);
    assert_int_equal(m.dec[0].op.kind, MOLA_OP_CONV1D);
    zero_layer(&m.enc[0]);
    zero_layer(&m.dec[0]);
    fxq_model q;
    uint8_t *img;
    quantise(&m, g_dir, &q, &img);
    /* the zeroed convs: q = 0, bias 0, multipliers defined (the parser checked the ranges) */
    const fxq_conv *e0 = &q.enc[0].conv, *d0 = &q.dec[0].conv;
    for (int o = 0; o < m.enc[0].op.out_ch; o++) {
        assert_true(e0->bias[o] == 0);
        assert_true(e0->mult[o] >= 0);
    }
    for (int i = 0; i < m.dec[0].op.out_ch * m.dec[0].op.in_ch * m.dec[0].op.kernel; i++)
        assert_int_equal(d0->w[i], 0);

    float *mf, *ref;
    int16_t *mq;
    size_t n = decode_both(&m, &q, &mf, &ref, &mq);
    double s = sqnr(ref, mf, n);
    print_message("decoder after an all-zero tensor: SQNR %.1f dB vs the float model\n", s);
    assert_true(s >= 30.0);
    /* the output no longer depends on the latent: an all-zero latent decodes the same */
    {
        const int L = (int)n / mola_motion_channels(&m.cfg) / mola_latent_factor(&m.cfg);
        int32_t *z0 = calloc((size_t)m.cfg.latent_dim * L, sizeof(int32_t)); // latent (Z, L) Q16, all 0
        int16_t *m0 = malloc(sizeof(int16_t) * n);
        size_t asz = fxq_decode_arena_size(&q, L);
        void *arena = aligned_alloc(16, (asz + 15) / 16 * 16);
        assert_int_equal(fxq_vae_decode(&q, m0, z0, L, arena, asz), 0);
        assert_memory_equal(m0, mq, sizeof(int16_t) * n);
        free(z0);
        free(m0);
        free(arena);
    }
    free(mf);
    free(ref);
    free(mq);

    int32_t *muq;
    float *muf, *mur;
    n = encode_both(&m, &q, &muq, &muf, &mur);
    s = sqnr(mur, muf, n);
    print_message("encoder after an all-zero tensor: SQNR %.1f dB vs the float model\n", s);
    assert_true(s >= 30.0);
    free(muq);
    free(muf);
    free(mur);
    free(img);
    mola_model_free(&m);
}

/* A copy of the calibration folder whose first clip (in all.txt order) has
 * feature ch of frame 5 set to value.  Returns the normalised value. */
static double plant_outlier(const char *dst, const mola_model *m, int ch, float value)
{
    char cmd[1200], path[800], name[128] = { 0 };
    snprintf(cmd, sizeof cmd, "rm -rf '%s' && cp -r '%s' '%s'", dst, g_dir, dst);
    assert_int_equal(system(cmd), 0);
    snprintf(path, sizeof path, "%s/all.txt", g_dir);
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    assert_int_equal(fscanf(f, "%127s", name), 1);
    fclose(f);
    snprintf(path, sizeof path, "%s/new_joint_vecs/%s.npy", dst, name);
    tensor t;
    assert_int_equal(npy_read_f32(path, &t, 2, 2), 0);
    assert_true(t.shape[0] > 5 && t.shape[1] == m->cfg.n_feats);
    ((float *)t.data)[5 * t.shape[1] + ch] = value;
    assert_int_equal(npy_write_f32(path, t.data, 2, t.shape), 0);
    tensor_free(&t);
    return ((double)value - m->mean[ch]) / m->std[ch];
}

/* Outliers: the quantiser does not clip.  Each tensor's range is the plain
 * min / max over the calibration (quant/quantize.c), so one clip with a
 * root-height of 1000 m sets the encoder's input scale to exactly
 * 2 |x| / 32767 of that value (x normalised); ordinary motion then loses
 * resolution, measured here as the encoder's SQNR. */
static void calib_outlier_not_clipped(void **state)
{
    (void)state;
    mola_model m;
    assert_int_equal(mola_model_load(&m, "vectors/ref/small/model.safetensors", 0), 0);
    fxq_model q0, q1;
    uint8_t *img0, *img1;
    quantise(&m, g_dir, &q0, &img0);
    char dir[300];
    snprintf(dir, sizeof dir, "%s.outlier", g_dir);
    const int ch = 3; /* root height (feature 3), an encoder input of every encoder_input */
    const double x = plant_outlier(dir, &m, ch, 1000.0f);
    quantise(&m, dir, &q1, &img1);
    const double S0 = mola_q8_scale(q0.enc_in_scale.m, q0.enc_in_scale.e);
    const double S1 = mola_q8_scale(q1.enc_in_scale.m, q1.enc_in_scale.e);
    const double want = 2 * fabs(x) / 32767.0;
    print_message("outlier |x| = %.4g (normalised): input scale %.4g -> %.4g (want %.4g)\n", fabs(x), S0, S1, want);
    assert_true(fabs(S1 / want - 1) < 1e-6); /* no clipping: the range is the outlier's */
    assert_true(S1 > 100 * S0);
    /* the cost: the clean clip of the oracle through both images */
    int32_t *muq;
    float *muf, *mur;
    size_t n = encode_both(&m, &q0, &muq, &muf, &mur);
    const double s0 = sqnr(mur, muf, n);
    free(muq);
    free(muf);
    free(mur);
    n = encode_both(&m, &q1, &muq, &muf, &mur);
    const double s1 = sqnr(mur, muf, n);
    for (size_t i = 0; i < n; i++) assert_true(isfinite(muf[i]));
    print_message("encoder SQNR on ordinary motion: %.1f dB (clean calibration), %.1f dB (one outlier)\n", s0, s1);
    assert_true(s0 >= 30.0);
    assert_true(s1 < s0 - 10); /* the outlier costs resolution: documented, not hidden */
    free(muq);
    free(muf);
    free(mur);
    free(img0);
    free(img1);
    mola_model_free(&m);
}

/* A calibration value whose float forward overflows (1e30 m; finite as a
 * float, so ds_load accepts it): before the fix the ranges became Inf, the
 * degenerate rule turned them into scale 1 and the input scale saturated at
 * 2^30 in (q, e), so the image parsed but encoded everything to 0.  Now:
 * refused, -1 with a message naming the calibration folder (quant/quantize.c:
 * normalised features beyond 1e4 are not motion). */
static void calib_overflow_refused(void **state)
{
    (void)state;
    mola_model m;
    assert_int_equal(mola_model_load(&m, "vectors/ref/small/model.safetensors", 0), 0);
    char dir[300];
    snprintf(dir, sizeof dir, "%s.huge", g_dir);
    plant_outlier(dir, &m, 3, 1e30f);
    uint8_t *img = NULL;
    size_t n;
    mola_quantize_opts o = { .calib_dir = dir };
    mola_clear_error();
    int rc = mola_quantize(&m, &o, &img, &n);
    free(img);
    assert_int_equal(rc, -1);
    assert_non_null(strstr(mola_last_error(), dir));
    mola_model_free(&m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(zero_weight_channel),
        cmocka_unit_test(zero_activation_tensor),
        cmocka_unit_test(calib_outlier_not_clipped),
        cmocka_unit_test(calib_overflow_refused),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
