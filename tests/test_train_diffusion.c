/* test_train_diffusion.c — stage-2 training (ref/train/train_diffusion.c):
 *   - a short run of the small config on a small corpus lowers the
 *     epsilon-prediction loss clearly (a fresh model predicts zeros: loss ~1);
 *   - the output is one model file with the input's VAE (bit for bit), its
 *     statistics and the trained denoiser, and `mola_generate` runs on it;
 *   - a run stopped at a checkpoint and resumed twice gives the same loss log
 *     and model file, byte for byte, as an uninterrupted run (2 OpenBLAS
 *     threads: run-to-run determinism too);
 *   - bad inputs: no text embeddings, embeddings of the wrong width, a config
 *     whose VAE sizes differ, resuming with other options or other data.
 * The corpus (random-walk motions, 3 text embeddings per clip that depend on
 * the clip's "kind") and the VAE model file (an initialised small VAE) are
 * made here.  `test_train_diffusion --make-corpus DIR` writes the same for
 * tests/cli_train_diffusion.sh: DIR/corpus, DIR/corpus/emb, DIR/vae.safetensors. */
#include "testutil.h"

#include <unistd.h>

#include "infer/model.h"
#include "train/model_init.h"
#include "train/train_common.h"
#include "train/train_diffusion.h"

#define NF 263
#define SMALL_CONFIG "models/configs/small.json"

/* n clips of smooth random walks (T in 40..239: some longer than 200 frames),
 * emb/NAME.npy (3, D) per clip, Mean/Std, train.txt; and vae.safetensors. */
static int make_corpus(const char *root, int n, uint64_t seed)
{
    char dir[1024], path[1200];
    snprintf(dir, sizeof dir, "%s/corpus", root);
    snprintf(path, sizeof path, "%s/new_joint_vecs", dir);
    if (mola_mkdir_p(path)) return -1;
    snprintf(path, sizeof path, "%s/emb", dir);
    if (mola_mkdir_p(path)) return -1;
    mola_config c;
    if (train_read_config(&c, SMALL_CONFIG)) return -1;
    const int D = c.dit_dim;
    mola_rng r;
    mola_rng_seed(&r, seed);
    double *sum = calloc(NF, sizeof(double)), *sq = calloc(NF, sizeof(double));
    float *emb = malloc(sizeof(float) * 3 * D);
    long frames = 0;
    strbuf names = { 0 };
    for (int i = 0; i < n; i++) {
        int T = 40 + (int)(mola_rng_next(&r) % 200), kind = i % 3;
        float *x = malloc(sizeof(float) * T * NF);
        for (int f = 0; f < NF; f++) {
            double v = (double)mola_randn_q16(&r) / 65536.0, vel = 0.2 * (kind - 1);
            double scale = 0.05 + 0.02 * (f % 7);
            for (int t = 0; t < T; t++) {
                vel = 0.9 * vel + 0.1 * (double)mola_randn_q16(&r) / 65536.0 + 0.02 * (kind - 1);
                v += scale * vel;
                x[(size_t)t * NF + f] = (float)v;
                sum[f] += v;
                sq[f] += v * v;
            }
        }
        frames += T;
        snprintf(path, sizeof path, "%s/new_joint_vecs/c%03d.npy", dir, i);
        int64_t shape[2] = { T, NF };
        int rc = npy_write_f32(path, x, 2, shape);
        free(x);
        if (rc) return -1;
        /* three "captions": the kind's direction plus a little noise */
        for (int k = 0; k < 3; k++)
            for (int d = 0; d < D; d++)
                emb[k * D + d] = (d % 3 == kind ? 1.0f : 0.0f) + 0.1f * (float)mola_randn_q16(&r) / 65536.0f;
        snprintf(path, sizeof path, "%s/emb/c%03d.npy", dir, i);
        int64_t es[2] = { 3, D };
        if (npy_write_f32(path, emb, 2, es)) return -1;
        sb_printf(&names, "c%03d\n", i);
    }
    free(emb);
    float mean[NF], std[NF];
    for (int f = 0; f < NF; f++) {
        mean[f] = (float)(sum[f] / frames);
        double var = sq[f] / frames - (sum[f] / frames) * (sum[f] / frames);
        std[f] = (float)sqrt(var > 1e-8 ? var : 1e-8);
    }
    free(sum);
    free(sq);
    snprintf(path, sizeof path, "%s/train.txt", dir);
    int rc = mola_write_file(path, names.buf, names.len);
    sb_free(&names);
    if (rc) return -1;
    /* the "trained" VAE: an initialised one with the corpus statistics */
    mola_model m;
    if (mola_model_init(&m, &c, MOLA_PART_VAE | MOLA_PART_DISC, 4)) return -1;
    memcpy(m.mean, mean, sizeof mean);
    memcpy(m.std, std, sizeof std);
    snprintf(path, sizeof path, "%s/vae.safetensors", root);
    rc = mola_model_save(&m, path, 0, NULL, 0);
    mola_model_free(&m);
    return rc;
}

static char tmpdir[256];

static int setup(void **state)
{
    (void)state;
    snprintf(tmpdir, sizeof tmpdir, "/tmp/mola_test_tdiff.%d", (int)getpid());
    return make_corpus(tmpdir, 24, 12);
}

static int teardown(void **state)
{
    (void)state;
    char cmd[600];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
    return system(cmd) == 0 ? 0 : -1;
}

static void small_opts(tdiff_options *o, const char *out, const char *log)
{
    static char corpus[512], vae[512], emb[512];
    tdiff_defaults(o);
    snprintf(corpus, sizeof corpus, "%s/corpus", tmpdir);
    snprintf(vae, sizeof vae, "%s/vae.safetensors", tmpdir);
    snprintf(emb, sizeof emb, "%s/corpus/emb", tmpdir);
    o->data_dir = corpus;
    o->vae_path = vae;
    o->text_emb_dir = emb;
    o->out_path = out;
    o->log_path = log;
    o->batch = 16;
    o->iters = 150;
    o->lr = 1e-3;
    o->threads = 2;
    o->seed = 3;
}

static int read_all(const char *path, uint8_t **buf, size_t *n) { return mola_read_file(path, 1 << 30, buf, n); }

static void test_loss_falls(void **state)
{
    (void)state;
    tdiff_options o;
    char out[600], log[600];
    snprintf(out, sizeof out, "%s/a.safetensors", tmpdir);
    snprintf(log, sizeof log, "%s/a.tsv", tmpdir);
    small_opts(&o, out, log);
    tdiff_result r;
    if (train_diffusion(&o, &r)) fail_msg("%s", mola_last_error());
    printf("# %ld iterations (small config, batch 16, lr 1e-3): loss %.4f -> %.4f (x %.3f), %.1f s (%.0f samples/s), "
           "%d clips\n",
           r.iters_done, r.loss_first, r.loss_last, r.loss_last / r.loss_first, r.seconds,
           r.seconds > 0 ? r.iters_done * 16.0 / r.seconds : 0.0, r.clips);
    assert_int_equal(r.iters_done, 150);
    assert_int_equal(r.clips, 24);
    assert_true(r.loss_first > 0.7 && r.loss_first < 1.5); /* zero-initialised output layers: eps_pred ~ 0, loss ~ E[n^2] = 1 */
    assert_true(r.loss_last < 0.6 * r.loss_first);
    /* M2: the VAE of the input, bit for bit, and a denoiser; generation runs */
    mola_model m, v;
    if (mola_model_load(&m, out, 0)) fail_msg("%s", mola_last_error());
    if (mola_model_load(&v, o.vae_path, 0)) fail_msg("%s", mola_last_error());
    assert_int_equal(m.parts, MOLA_PART_VAE | MOLA_PART_DENOISER);
    assert_memory_equal(m.mean, v.mean, sizeof(float) * NF);
    assert_memory_equal(m.std, v.std, sizeof(float) * NF);
    int nt = mola_arch_tensors(&m.cfg, MOLA_PART_VAE, NULL, 0);
    mola_tensor_desc *d = calloc(nt, sizeof *d);
    mola_arch_tensors(&m.cfg, MOLA_PART_VAE, d, nt);
    for (int i = 0; i < nt; i++) {
        size_t e = (size_t)d[i].shape[0] * (d[i].ndim > 1 ? d[i].shape[1] : 1) * (d[i].ndim > 2 ? d[i].shape[2] : 1);
        assert_memory_equal(mola_model_tensor(&m, d[i].name), mola_model_tensor(&v, d[i].name), e * 4);
    }
    free(d);
    /* the trained denoiser is no longer the zero-output initial one */
    const float *pw = mola_model_tensor(&m, "denoiser.postprocess_conv.weight");
    double s = 0;
    for (int i = 0; i < m.cfg.latent_dim * m.cfg.latent_dim; i++) s += fabs(pw[i]);
    assert_true(s > 0);
    int L = mola_latent_frames(&m.cfg, 0), Cm = NF + 1;
    float *text = calloc(m.cfg.dit_dim, 4), *lat = malloc(sizeof(float) * m.cfg.latent_dim * L);
    float *mot = malloc(sizeof(float) * 4 * L * Cm);
    int len = 0;
    text[0] = 1;
    assert_int_equal(mola_generate(&m, lat, mot, &len, text, 1, 0, 5, 3.0f, NULL, 1), 0);
    assert_true(len >= 10 && len <= 200);
    free(text);
    free(lat);
    free(mot);
    mola_model_free(&m);
    mola_model_free(&v);
    /* the log has a header and one line per iteration */
    uint8_t *lg;
    size_t nl;
    assert_int_equal(read_all(log, &lg, &nl), 0);
    int lines = 0;
    for (size_t i = 0; i < nl; i++) lines += lg[i] == '\n';
    assert_int_equal(lines, 151);
    free(lg);
}

static void test_resume_identical(void **state)
{
    (void)state;
    tdiff_options o;
    char outa[600], loga[600], outb[600], logb[600];
    snprintf(outa, sizeof outa, "%s/ra.safetensors", tmpdir);
    snprintf(loga, sizeof loga, "%s/ra.tsv", tmpdir);
    snprintf(outb, sizeof outb, "%s/rb.safetensors", tmpdir);
    snprintf(logb, sizeof logb, "%s/rb.tsv", tmpdir);
    small_opts(&o, outa, loga);
    o.iters = 30;
    o.checkpoint_every = 7;
    tdiff_result r;
    if (train_diffusion(&o, &r)) fail_msg("%s", mola_last_error());
    small_opts(&o, outb, logb);
    o.iters = 30;
    o.checkpoint_every = 7;
    o.stop_after = 13;
    if (train_diffusion(&o, &r)) fail_msg("%s", mola_last_error());
    assert_true(r.interrupted);
    assert_int_equal(access(outb, F_OK), -1); /* no model file before the end */
    o.resume = 1;
    o.stop_after = 22;
    if (train_diffusion(&o, &r)) fail_msg("%s", mola_last_error());
    assert_int_equal(r.first_iter, 13);
    o.stop_after = 0;
    if (train_diffusion(&o, &r)) fail_msg("%s", mola_last_error());
    assert_int_equal(r.first_iter, 22);
    assert_int_equal(r.iters_done, 8);
    uint8_t *a, *b;
    size_t na, nb;
    assert_int_equal(read_all(loga, &a, &na), 0);
    assert_int_equal(read_all(logb, &b, &nb), 0);
    assert_true(na > 100);
    assert_int_equal(na, nb);
    assert_memory_equal(a, b, na); /* the loss curve, byte for byte */
    free(a);
    free(b);
    assert_int_equal(read_all(outa, &a, &na), 0);
    assert_int_equal(read_all(outb, &b, &nb), 0);
    assert_int_equal(na, nb);
    assert_memory_equal(a, b, na); /* the trained model, byte for byte */
    free(a);
    free(b);
    /* resuming with other options, or on other data, is refused */
    o.batch = 8;
    assert_int_equal(train_diffusion(&o, &r), -1);
    assert_non_null(strstr(mola_last_error(), "other training options"));
    small_opts(&o, outb, logb);
    o.iters = 30;
    o.checkpoint_every = 7;
    o.resume = 1;
    o.max_clips = 20;
    assert_int_equal(train_diffusion(&o, &r), -1);
    assert_non_null(strstr(mola_last_error(), "other data"));
}

static void test_bad_inputs(void **state)
{
    (void)state;
    tdiff_options o;
    char out[600], dir[600], path[700];
    snprintf(out, sizeof out, "%s/bad.safetensors", tmpdir);
    /* no embeddings: the built-in text encoder is not available */
    small_opts(&o, out, NULL);
    o.text_emb_dir = NULL;
    assert_int_equal(train_diffusion(&o, NULL), -1);
    assert_non_null(strstr(mola_last_error(), "--text-emb-dir"));
    /* a folder without any embedding file */
    small_opts(&o, out, NULL);
    snprintf(dir, sizeof dir, "%s/empty_emb", tmpdir);
    assert_int_equal(mola_mkdir_p(dir), 0);
    o.text_emb_dir = dir;
    assert_int_equal(train_diffusion(&o, NULL), -1);
    assert_non_null(strstr(mola_last_error(), "no usable clip"));
    /* embeddings of the wrong width are skipped (and counted) */
    float e[2 * 10] = { 0 };
    int64_t es[2] = { 2, 10 };
    snprintf(path, sizeof path, "%s/c000.npy", dir);
    assert_int_equal(npy_write_f32(path, e, 2, es), 0);
    assert_int_equal(train_diffusion(&o, NULL), -1);
    assert_non_null(strstr(mola_last_error(), "24 skipped"));
    /* a config whose VAE differs from the model's */
    small_opts(&o, out, NULL);
    o.config_path = "models/configs/bundled.json";
    assert_int_equal(train_diffusion(&o, NULL), -1);
    assert_non_null(strstr(mola_last_error(), "VAE sizes differ"));
    /* a missing VAE model, a missing corpus, resume without a checkpoint */
    small_opts(&o, out, NULL);
    o.vae_path = "/nonexistent/vae.safetensors";
    assert_int_equal(train_diffusion(&o, NULL), -1);
    assert_non_null(strstr(mola_last_error(), "/nonexistent/vae.safetensors"));
    small_opts(&o, out, NULL);
    o.data_dir = "/nonexistent/corpus";
    assert_int_equal(train_diffusion(&o, NULL), -1);
    assert_non_null(strstr(mola_last_error(), "/nonexistent/corpus"));
    small_opts(&o, out, NULL);
    o.resume = 1;
    assert_int_equal(train_diffusion(&o, NULL), -1);
    assert_int_equal(access(out, F_OK), -1);
}

int main(int argc, char **argv)
{
    if (argc == 3 && !strcmp(argv[1], "--make-corpus")) return make_corpus(argv[2], 24, 12) ? 2 : 0;
    mola_quiet = 1;
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_loss_falls),
        cmocka_unit_test(test_resume_identical),
        cmocka_unit_test(test_bad_inputs),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
